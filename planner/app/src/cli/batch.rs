//! `rehabplan batch PATIENTS.csv --out PLANS.csv`: one plan per patient row, in parallel.
//!
//! Columns (names as the `plan` flags, order free, empty cells take the defaults): `patient`
//! (an id; default the line number), `height_cm`, `weight_kg` (required), `thigh_mm`,
//! `shank_mm`, `foot_mm`, `focus`, `target_knee_rom_deg`, `target_hip_rom_deg`, `period_s`,
//! `distance_min_mm`, `distance_max_mm`, `n_min`, `n_max`, `knee_min_deg`, `knee_max_deg`,
//! `ankle_rom_max_deg`, `crank_mm`, `crank_height_mm`, `crank_phase_deg`, `crank_direction`.
//! Rows that cannot be used go to the rejects file with the reason.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use rayon::prelude::*;
use rehabplan_fits::stream::{Batch, SplitError, Splitter};
use rehabplan_fits::ErrorModel;
use rehabplan_planner::explain::plan_warnings;
use rehabplan_planner::{plan, Plan, PlanStatus};

use super::args::PlanFields;
use super::output::{check_new_output, remove_stale, same_file, PendingCsv};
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
const OUT_COLUMNS: [&str; 20] = [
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
    "warnings",
];

/// A usable row of the patients file.
pub struct Row {
    /// Its physical line.
    pub line: u64,
    /// The patient id (or "line N").
    pub id: String,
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

/// Bytes read per batch of the patients file.
const BATCH_BYTES: usize = 1 << 20;

/// The header's column names (BOM and spaces trimmed), checked: no duplicate, the required
/// columns present; unknown columns are noted on stderr.
pub fn parse_header(bytes: &[u8], name: &str) -> anyhow::Result<csv::StringRecord> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(bytes);
    let raw = match reader.records().next() {
        Some(Ok(r)) => r,
        Some(Err(e)) => return Err(BadInput(format!("patients = {name}: line 1: {e}")).into()),
        None => return Err(BadInput(format!("patients = {name}: the file is empty")).into()),
    };
    let header = csv::StringRecord::from(
        raw.iter()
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
        .chain(["patient", "focus", "crank_direction"])
        .collect();
    let unknown: Vec<&str> = header.iter().filter(|h| !known.contains(h)).collect();
    if !unknown.is_empty() {
        eprintln!("note: ignoring unknown columns {}", unknown.join(", "));
    }
    Ok(header)
}

/// A reading error of the patients file `name` as bad input.
pub fn split_error(name: &str, e: SplitError) -> BadInput {
    BadInput(format!("patients = {}", e.into_fits(name)))
}

/// A row that cannot be used: its physical line, the reason and its cells.
pub type Rejected = (u64, String, csv::StringRecord);

/// Parses the records of a batch: the usable rows, and the others with the reason.
pub fn read_batch(batch: &Batch, header: &csv::StringRecord) -> (Vec<Row>, Vec<Rejected>) {
    let (mut rows, mut bad) = (Vec::new(), Vec::new());
    for piece in &batch.pieces {
        let bytes = &batch.bytes[piece.range.clone()];
        read_piece(bytes, piece.first_line, header, &mut rows, &mut bad);
    }
    (rows, bad)
}

/// Parses the records of one piece (whole records starting on physical line `first_line`):
/// usable rows to `rows`, the others to `bad` with the reason.
fn read_piece(
    bytes: &[u8],
    first_line: u64,
    header: &csv::StringRecord,
    rows: &mut Vec<Row>,
    bad: &mut Vec<Rejected>,
) {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(bytes);
    // a record's physical line: the newlines before its first byte (the csv crate's own line
    // counter skips blank lines and lags after CRLF)
    let line_of = |pos: Option<&csv::Position>| {
        let mut start = pos.map_or(0, |p| p.byte() as usize);
        while bytes.get(start).is_some_and(|b| *b == b'\n' || *b == b'\r') {
            start += 1;
        }
        first_line
            + rehabplan_fits::stream::count_byte(&bytes[..start.min(bytes.len())], b'\n') as u64
    };
    let mut record = csv::StringRecord::new();
    loop {
        let pos = reader.position().clone();
        match reader.read_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => {
                let line = line_of(Some(&pos));
                let why = match e.kind() {
                    csv::ErrorKind::Utf8 { .. } => "the row is not valid UTF-8 text".to_string(),
                    _ => e.to_string(),
                };
                bad.push((
                    line,
                    format!("line {line}: {why}"),
                    csv::StringRecord::new(),
                ));
                continue;
            }
        }
        let line = line_of(Some(&pos));
        let rec = std::mem::take(&mut record);
        if rec.len() != header.len() {
            let reason = format!(
                "line {line}: the row has {} fields, the header has {}",
                rec.len(),
                header.len()
            );
            bad.push((line, reason, rec));
            continue;
        }
        let id = header
            .iter()
            .position(|h| h == "patient")
            .and_then(|p| rec.get(p))
            .filter(|s| !s.trim().is_empty())
            .map_or_else(|| format!("line {line}"), |s| s.trim().to_string());
        match parse_row(header, &rec, line) {
            Ok(fields) => rows.push(Row {
                line,
                id,
                raw: rec,
                fields,
            }),
            Err(reason) => bad.push((line, reason, rec)),
        }
    }
}

/// One plans-file record for a plan.
fn plan_record(id: &str, p: &Plan, cautions: &[String]) -> Vec<String> {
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
            .map(|b| b.limit.name())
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
    r.push(cautions.join("; "));
    r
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
    if same_file(&a.out, &rejects_path) {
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
    let file = std::fs::File::open(&a.patients)
        .map_err(|e| BadInput(format!("patients = {name}: {e}")))?;
    let size = file.metadata().map(|m| m.len()).unwrap_or(0);
    // streamed in batches of whole records: memory stays bounded whatever the file's size, and
    // a record without an end (a binary file, an unclosed quote) is refused at the limit
    let mut split = Splitter::new(file, BATCH_BYTES, BATCH_BYTES);
    let split_error = |e: SplitError| split_error(&name, e);
    let header = match split.header().map_err(split_error)? {
        Some((bytes, _)) => parse_header(&bytes, &name)?,
        None => return Err(BadInput(format!("patients = {name}: the file is empty")).into()),
    };

    let bar = if std::io::stderr().is_terminal() {
        indicatif::ProgressBar::new(size)
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut plans = PendingCsv::create(&a.out)?;
    plans.write(OUT_COLUMNS)?;
    let mut rejects: Option<PendingCsv> = None;
    let mut counts = [0usize; 4];
    while let Some(batch) = split.next_batch().map_err(split_error)? {
        let (rows, mut bad) = read_batch(&batch, &header);
        split.recycle(batch);
        let results: Vec<Result<(Plan, Vec<String>), String>> = rows
            .par_iter()
            .map(|row| {
                let at = |e: &dyn std::fmt::Display| format!("line {}: {e}", row.line);
                let req = row.fields.request(model.clone()).map_err(|e| at(&e))?;
                let p = plan(&req).map_err(|e| at(&e))?;
                let cautions = plan_warnings(&req, &p);
                Ok((p, cautions))
            })
            .collect();
        for (row, r) in rows.into_iter().zip(results) {
            match r {
                Ok((p, cautions)) => {
                    counts[match p.status {
                        PlanStatus::Solved => 0,
                        PlanStatus::Infeasible { .. } => 1,
                        PlanStatus::NotConverged => 2,
                    }] += 1;
                    plans.write(plan_record(&row.id, &p, &cautions))?;
                }
                Err(reason) => bad.push((row.line, reason, row.raw)),
            }
        }
        bad.sort_by_key(|r| r.0);
        for (line, reason, rec) in bad {
            let w = match &mut rejects {
                Some(w) => w,
                None => {
                    let mut w = PendingCsv::create(&rejects_path)?;
                    let mut head = vec!["line", "reason"];
                    head.extend(header.iter());
                    w.write(&head)?;
                    rejects.insert(w)
                }
            };
            let mut r = vec![line.to_string(), reason];
            r.extend(rec.iter().map(str::to_string));
            w.write(&r)?;
            counts[3] += 1;
        }
        bar.set_position(split.bytes_read());
    }
    bar.finish_and_clear();
    plans.commit()?;
    let rejected = counts[3];
    match rejects {
        Some(w) => w.commit()?,
        // --force replaced the plans: a rejects file of an earlier run would now mislead
        None => remove_stale(&rejects_path, a.force)?,
    }
    let total = counts.iter().sum::<usize>();
    if a.json {
        let doc = serde_json::json!({
            "rows": total,
            "solved": counts[0],
            "infeasible": counts[1],
            "not_converged": counts[2],
            "rejected": rejected,
            "out": a.out.display().to_string(),
            "rejects": (rejected > 0).then(|| rejects_path.display().to_string()),
        });
        say!(out, "{}", serde_json::to_string_pretty(&doc)?);
    } else {
        say!(
            out,
            "{total} patients: {} solved, {} infeasible, {} not converged, {} rejected -> {}{}",
            counts[0],
            counts[1],
            counts[2],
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
