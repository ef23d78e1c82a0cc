//! `rehabplan batch PATIENTS.csv --out PLANS.csv`: one plan per patient row, in parallel.
//!
//! Columns (names as the `plan` flags, order free, empty cells take the defaults): `patient`
//! (an id; default the line number), `height_cm`, `weight_kg` (required), `thigh_mm`,
//! `shank_mm`, `foot_mm`, `focus`, `target_knee_rom_deg`, `target_hip_rom_deg`, `period_s`,
//! `distance_min_mm`, `distance_max_mm`, `n_min`, `n_max`, `knee_min_deg`, `knee_max_deg`,
//! `ankle_rom_max_deg`, `crank_mm`, `crank_height_mm`, `crank_phase_deg`, `crank_direction`.
//! Rows that cannot be used go to the rejects file with the reason.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;
use rehabplan_fits::ErrorModel;
use rehabplan_planner::batch::{
    plan_patients, plans_record, BatchCounts, BatchObserver, PatientsHeader, Planned, Rejected,
    Row, PLANS_COLUMNS,
};
use serde::Serialize;

use super::output::{Files, PendingCsv};
use super::report::json_document;
use super::BadInput;

/// Flags of `rehabplan batch`.
#[derive(Debug, Args)]
pub struct BatchArgs {
    /// Patients CSV, one row per patient.
    patients: PathBuf,
    /// Plans CSV to write (refused if it exists, unless --force).
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Rejects CSV for rows that cannot be used (default: beside --out as NAME.rejects.csv).
    #[arg(long, value_name = "FILE")]
    rejects: Option<PathBuf>,
    /// Error model file (default: the embedded fit of the article's cohort).
    #[arg(long, value_name = "FILE")]
    model: Option<PathBuf>,
    /// Replace --out and --rejects if they exist.
    #[arg(long)]
    force: bool,
    /// Print the summary as one JSON document.
    #[arg(long)]
    json: bool,
}

/// The document of `batch --json`.
#[derive(Serialize)]
struct BatchReport {
    #[serde(flatten)]
    counts: BatchCounts,
    out: String,
    rejects: Option<String>,
}

/// Writes the plans and rejects files as the job goes; the rejects file only once a row is
/// rejected.
struct Outputs<'a> {
    files: &'a Files,
    plans: PendingCsv,
    rejects_path: &'a Path,
    rejects: Option<PendingCsv>,
    header: Vec<String>,
    bar: indicatif::ProgressBar,
}

impl BatchObserver for Outputs<'_> {
    type Error = anyhow::Error;

    fn header(&mut self, header: &PatientsHeader) -> anyhow::Result<()> {
        if !header.unknown.is_empty() {
            tell!(
                "note: ignoring unknown columns {}",
                rehabplan_fits::csv_input::first_names(&header.unknown)
            );
        }
        self.header = header.columns.iter().map(str::to_string).collect();
        Ok(())
    }

    fn plan(&mut self, row: &Row, planned: &Planned) -> anyhow::Result<()> {
        self.plans.write(plans_record(&row.id, planned))
    }

    fn reject(&mut self, r: &Rejected) -> anyhow::Result<()> {
        let w = match &mut self.rejects {
            Some(w) => w,
            None => {
                let mut w = self.files.csv(self.rejects_path)?;
                let mut head = vec!["line".to_string(), "reason".to_string()];
                head.extend(self.header.iter().cloned());
                w.write(&head)?;
                self.rejects.insert(w)
            }
        };
        let mut record = vec![r.line.to_string(), r.reason.clone()];
        record.extend(r.cells.iter().map(str::to_string));
        w.write(&record)
    }

    fn progress(&mut self, bytes: u64) {
        self.bar.set_position(bytes);
    }
}

/// Runs `batch`.
pub fn run(a: &BatchArgs, out: &mut String) -> anyhow::Result<ExitCode> {
    let rejects_path = a.rejects.clone().unwrap_or_else(|| {
        let stem = a
            .out
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        a.out.with_file_name(format!("{stem}.rejects.csv"))
    });
    let mut files = Files::new(
        a.force,
        &[
            ("patients", Some(&a.patients)),
            ("--model", a.model.as_deref()),
        ],
    );
    files.output("--out", &a.out)?;
    let rejects_flag = if a.rejects.is_some() {
        "--rejects"
    } else {
        "--rejects (default)"
    };
    files.output_if_needed(rejects_flag, &rejects_path)?;
    let model = match &a.model {
        Some(p) => ErrorModel::load(p).map_err(|e| BadInput(format!("--model {e}")))?,
        None => ErrorModel::embedded(),
    };
    let name = a.patients.display().to_string();
    let file = std::fs::File::open(&a.patients)
        .map_err(|e| BadInput(format!("patients = {name}: {e}")))?;
    let size = file.metadata().map(|m| m.len()).unwrap_or(0);
    let bar = if std::io::stderr().is_terminal() {
        indicatif::ProgressBar::new(size)
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut plans = files.csv(&a.out)?;
    plans.write(PLANS_COLUMNS)?;
    let mut outputs = Outputs {
        files: &files,
        plans,
        rejects_path: &rejects_path,
        rejects: None,
        header: Vec::new(),
        bar,
    };
    let counts = plan_patients(file, &name, &model, &mut outputs)?;
    outputs.bar.finish_and_clear();
    // the rejects first: if an earlier run's file blocks them, no plans appear either
    let Outputs { plans, rejects, .. } = outputs;
    match rejects {
        Some(w) => files.finish_csv(w)?,
        None => files.stale(&rejects_path)?,
    }
    files.finish_csv(plans)?;
    files.commit()?;
    let rejected = counts.rejected;
    if a.json {
        let report = BatchReport {
            counts,
            out: a.out.display().to_string(),
            rejects: (rejected > 0).then(|| rejects_path.display().to_string()),
        };
        say!(out, "{}", json_document(&report)?);
    } else {
        say!(
            out,
            "{} patients: {} solved, {} infeasible, {} not converged, {} rejected -> {}{}",
            counts.rows,
            counts.solved,
            counts.infeasible,
            counts.not_converged,
            rejected,
            a.out.display(),
            if rejected == 0 {
                String::new()
            } else {
                format!(" (rejects: {})", rejects_path.display())
            }
        );
    }
    Ok(ExitCode::SUCCESS)
}
