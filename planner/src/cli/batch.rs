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
use rayon::prelude::*;
use rehabplan_fits::ErrorModel;
use rehabplan_planner::{plan, Plan, PlanStatus};

use super::args::PlanFields;
use super::output::{check_new_output, write_atomic};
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

const NUMERIC: [&str; 18] = [
    "height_cm",
    "weight_kg",
    "thigh_mm",
    "shank_mm",
    "foot_mm",
    "target_knee_rom_deg",
    "target_hip_rom_deg",
    "period_s",
    "distance_min_mm",
    "distance_max_mm",
    "n_min",
    "n_max",
    "knee_min_deg",
    "knee_max_deg",
    "ankle_rom_max_deg",
    "crank_mm",
    "crank_height_mm",
    "crank_phase_deg",
];

/// Output columns of the plans file.
const OUT_COLUMNS: [&str; 19] = [
    "patient",
    "status",
    "n",
    "distance_mm",
    "objective",
    "hip_err_pct",
    "hip_pi_lo_pct",
    "hip_pi_hi_pct",
    "knee_err_pct",
    "knee_pi_lo_pct",
    "knee_pi_hi_pct",
    "hip_min_deg",
    "hip_max_deg",
    "knee_min_deg",
    "knee_max_deg",
    "ankle_min_deg",
    "ankle_max_deg",
    "binding",
    "reason",
];

struct Row {
    line: u64,
    id: String,
    raw: csv::StringRecord,
    fields: PlanFields,
}

/// Reads a row's plan fields; the error names the line and the column.
fn parse_row(
    header: &csv::StringRecord,
    rec: &csv::StringRecord,
    line: u64,
) -> Result<PlanFields, String> {
    let mut f = PlanFields::default();
    let mut have = [false; 2];
    for (name, cell) in header.iter().zip(rec.iter()) {
        let cell = cell.trim();
        if cell.is_empty() {
            continue;
        }
        if NUMERIC.contains(&name) {
            let v: f64 = cell
                .parse()
                .map_err(|_| format!("line {line}, column {name}: {cell:?} is not a number"))?;
            match name {
                "height_cm" => {
                    f.subject.height_cm = v;
                    have[0] = true;
                }
                "weight_kg" => {
                    f.subject.weight_kg = v;
                    have[1] = true;
                }
                "thigh_mm" => f.subject.thigh_mm = Some(v),
                "shank_mm" => f.subject.shank_mm = Some(v),
                "foot_mm" => f.subject.foot_mm = Some(v),
                "target_knee_rom_deg" => f.target_knee_rom_deg = Some(v),
                "target_hip_rom_deg" => f.target_hip_rom_deg = Some(v),
                "period_s" => f.period_s = Some(v),
                "distance_min_mm" => f.distance_min_mm = Some(v),
                "distance_max_mm" => f.distance_max_mm = Some(v),
                "n_min" => f.n_min = Some(v),
                "n_max" => f.n_max = Some(v),
                "knee_min_deg" => f.knee_min_deg = Some(v),
                "knee_max_deg" => f.knee_max_deg = Some(v),
                "crank_mm" => f.device.crank_mm = v,
                "crank_height_mm" => f.device.crank_height_mm = v,
                "crank_phase_deg" => f.device.crank_phase_deg = v,
                _ => f.ankle_rom_max_deg = Some(v),
            }
        } else if name == "focus" {
            f.focus = Some(cell.to_string());
        } else if name == "crank_direction" {
            f.device.crank_direction = cell
                .parse()
                .map_err(|e| format!("line {line}, column crank_direction: {e}"))?;
        }
    }
    for (i, col) in ["height_cm", "weight_kg"].iter().enumerate() {
        if !have[i] {
            return Err(format!("line {line}, column {col}: a value is required"));
        }
    }
    Ok(f)
}

/// One plans-file record for a plan.
fn plan_record(id: &str, p: &Plan) -> Vec<String> {
    let e = &p.evaluation;
    let [h, k] = e.predicted;
    let num = |v: f64| format!("{v:.6}");
    let mut r = vec![id.to_string(), p.status.as_str().to_string()];
    r.extend([e.x[0], e.x[1], e.objective()].map(num));
    r.extend(
        [
            h.mean_pct,
            h.interval95_pct.0,
            h.interval95_pct.1,
            k.mean_pct,
            k.interval95_pct.0,
            k.interval95_pct.1,
        ]
        .map(num),
    );
    match &e.ranges {
        Some(rg) => {
            for j in 0..3 {
                r.push(num(rg.min[j].to_degrees()));
                r.push(num(rg.max[j].to_degrees()));
            }
        }
        None => r.extend(std::iter::repeat_n(String::new(), 6)),
    }
    r.push(
        p.binding
            .iter()
            .map(|b| b.constraint.as_str())
            .collect::<Vec<_>>()
            .join(";"),
    );
    r.push(match &p.status {
        PlanStatus::Infeasible { sentence, .. } => sentence.clone(),
        _ => p
            .binding
            .iter()
            .map(|b| b.explanation.as_str())
            .collect::<Vec<_>>()
            .join("; "),
    });
    r
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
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
    if a.out == rejects_path || same_file(&a.out, &rejects_path) {
        return Err(BadInput(format!(
            "rejects = {} is the plans file: choose another path",
            rejects_path.display()
        ))
        .into());
    }
    for (flag, path) in [("out", &a.out), ("rejects", &rejects_path)] {
        if same_file(path, &a.patients) {
            return Err(BadInput(format!(
                "{flag} = {} is the patients file: choose another path, the input is never overwritten",
                path.display()
            ))
            .into());
        }
        check_new_output(flag, path, a.force)?;
    }
    let model = match &a.model {
        Some(p) => ErrorModel::load(p).map_err(|e| BadInput(e.to_string()))?,
        None => ErrorModel::embedded(),
    };
    let name = a.patients.display().to_string();
    // patient files are small: read whole, so that a record's byte offset gives its physical
    // line (the csv crate's own line counter skips blank lines and lags after CRLF)
    let bytes =
        std::fs::read(&a.patients).map_err(|e| BadInput(format!("patients = {name}: {e}")))?;
    let newlines: Vec<usize> = bytes
        .iter()
        .enumerate()
        .filter(|(_, &b)| b == b'\n')
        .map(|(i, _)| i)
        .collect();
    let line_of = |pos: Option<&csv::Position>| {
        pos.map_or(0, |p| {
            // a record's position is where reading resumed, before any blank lines it skipped
            let mut start = p.byte() as usize;
            while bytes.get(start).is_some_and(|b| *b == b'\n' || *b == b'\r') {
                start += 1;
            }
            newlines.partition_point(|&i| i < start) as u64 + 1
        })
    };
    let mut reader = csv::ReaderBuilder::new()
        .flexible(true)
        .from_reader(bytes.as_slice());
    let header = reader
        .headers()
        .map_err(|e| BadInput(format!("patients = {name}: {e}")))?
        .clone();
    let header = csv::StringRecord::from(
        header
            .iter()
            .map(|h| h.trim_start_matches('\u{feff}').trim())
            .collect::<Vec<_>>(),
    );
    let mut seen = std::collections::HashSet::new();
    for h in header.iter() {
        if !seen.insert(h) {
            return Err(BadInput(format!(
                "patients = {name}: line 1, column {h}: the column appears twice"
            ))
            .into());
        }
    }
    for col in ["height_cm", "weight_kg"] {
        if !header.iter().any(|h| h == col) {
            return Err(BadInput(format!(
                "patients = {name}: line 1: the required column {col} is missing"
            ))
            .into());
        }
    }
    let known: Vec<&str> = NUMERIC
        .iter()
        .copied()
        .chain(["patient", "focus"])
        .collect();
    let unknown: Vec<&str> = header.iter().filter(|h| !known.contains(h)).collect();
    if !unknown.is_empty() {
        eprintln!("note: ignoring unknown columns {}", unknown.join(", "));
    }

    let mut rows = Vec::new();
    let mut rejects: Vec<(u64, String, csv::StringRecord)> = Vec::new();
    for rec in reader.records() {
        let rec = match rec {
            Ok(r) => r,
            Err(e) => {
                let line = line_of(e.position());
                rejects.push((line, format!("line {line}: {e}"), csv::StringRecord::new()));
                continue;
            }
        };
        let line = line_of(rec.position());
        if rec.len() != header.len() {
            let reason = format!(
                "line {line}: the row has {} fields, the header has {}",
                rec.len(),
                header.len()
            );
            rejects.push((line, reason, rec));
            continue;
        }
        let id = header
            .iter()
            .position(|h| h == "patient")
            .and_then(|p| rec.get(p))
            .filter(|s| !s.trim().is_empty())
            .map_or_else(|| format!("line {line}"), |s| s.trim().to_string());
        match parse_row(&header, &rec, line) {
            Ok(fields) => rows.push(Row {
                line,
                id,
                raw: rec,
                fields,
            }),
            Err(reason) => rejects.push((line, reason, rec)),
        }
    }

    let bar = if std::io::stderr().is_terminal() {
        indicatif::ProgressBar::new(rows.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    let results: Vec<Result<Plan, String>> = rows
        .par_iter()
        .map(|row| {
            let r = row
                .fields
                .request(model.clone())
                .map_err(|e| format!("line {}: {e}", row.line))
                .and_then(|req| plan(&req).map_err(|e| format!("line {}: {e}", row.line)));
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();

    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(OUT_COLUMNS)?;
    let mut counts = [0usize; 3];
    for (row, r) in rows.iter().zip(results) {
        match r {
            Ok(p) => {
                counts[match p.status {
                    PlanStatus::Solved => 0,
                    PlanStatus::Infeasible { .. } => 1,
                    PlanStatus::NotConverged => 2,
                }] += 1;
                w.write_record(plan_record(&row.id, &p))?;
            }
            Err(reason) => rejects.push((row.line, reason, row.raw.clone())),
        }
    }
    write_atomic(&a.out, &w.into_inner()?)?;
    if !rejects.is_empty() {
        rejects.sort_by_key(|r| r.0);
        let mut rw = csv::WriterBuilder::new()
            .flexible(true)
            .from_writer(Vec::new());
        let mut head = vec!["line", "reason"];
        head.extend(header.iter());
        rw.write_record(&head)?;
        for (line, reason, rec) in &rejects {
            let mut r = vec![line.to_string(), reason.clone()];
            r.extend(rec.iter().map(str::to_string));
            rw.write_record(&r)?;
        }
        write_atomic(&rejects_path, &rw.into_inner()?)?;
    }
    let total = counts.iter().sum::<usize>() + rejects.len();
    if a.json {
        let doc = serde_json::json!({
            "rows": total,
            "solved": counts[0],
            "infeasible": counts[1],
            "not_converged": counts[2],
            "rejected": rejects.len(),
            "out": a.out.display().to_string(),
            "rejects": (!rejects.is_empty()).then(|| rejects_path.display().to_string()),
        });
        say!(out, "{}", serde_json::to_string_pretty(&doc)?);
    } else {
        say!(
            out,
            "{total} patients: {} solved, {} infeasible, {} not converged, {} rejected -> {}{}",
            counts[0],
            counts[1],
            counts[2],
            rejects.len(),
            a.out.display(),
            if rejects.is_empty() {
                String::new()
            } else {
                format!(" (rejects: {})", rejects_path.display())
            }
        );
    }
    Ok(ExitCode::SUCCESS)
}
