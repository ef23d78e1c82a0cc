//! The patients file and the plans file: columns, the header's checks, rows → plan fields, a
//! plan → a plans-file record. Numeric columns are named as the plan's fields, with units.

use rehabplan_fits::csv_input::{unclosed_quote, UNCLOSED_QUOTE};
use rehabplan_fits::stream::{count_byte, Batch};

use super::fields::PlanFields;
use super::job::Planned;
use crate::error::{PlanError, Result};
use crate::outcome::PlanStatus;
use crate::report::shown_prediction;

/// The numeric columns of the patients file.
pub const NUMERIC_COLUMNS: [&str; 20] = [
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
    "distance_step_mm",
    "n_step_deg",
];

/// The word columns of the patients file.
pub const WORD_COLUMNS: [&str; 4] = ["patient", "focus", "crank_direction", "limits"];

/// Columns every patients file must have.
pub const REQUIRED_COLUMNS: [&str; 2] = ["height_cm", "weight_kg"];

/// Columns of the plans file.
pub const PLANS_COLUMNS: [&str; 21] = [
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
    "advice",
];

/// A checked header of a patients file.
#[derive(Debug, Clone)]
pub struct PatientsHeader {
    /// The column names (BOM and spaces trimmed).
    pub columns: csv::StringRecord,
    /// Columns that are no field of a plan: ignored.
    pub unknown: Vec<String>,
}

/// A usable row of the patients file.
#[derive(Debug, Clone)]
pub struct Row {
    /// Its physical line.
    pub line: u64,
    /// The patient id (or "line N").
    pub id: String,
    /// Its cells as read.
    pub cells: csv::StringRecord,
    /// What it asks for.
    pub fields: PlanFields,
}

/// A row that cannot be used.
#[derive(Debug, Clone)]
pub struct Rejected {
    /// Its physical line.
    pub line: u64,
    /// Why, naming the line and the column.
    pub reason: String,
    /// Its cells as read (none if the row could not be read at all).
    pub cells: csv::StringRecord,
}

fn bad(source: &str, what: String) -> PlanError {
    PlanError::Patients(format!("patients = {source}: {what}"))
}

/// Reads and checks the header record of the patients file `source`: no duplicate column,
/// the required columns present; unknown columns are listed.
pub fn parse_header(bytes: &[u8], source: &str) -> Result<PatientsHeader> {
    if let Some(at) = unclosed_quote(bytes) {
        let line = 1 + count_byte(&bytes[..at], b'\n');
        return Err(bad(source, format!("line {line}: {UNCLOSED_QUOTE}")));
    }
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(bytes);
    let raw = match reader.records().next() {
        Some(Ok(r)) => r,
        Some(Err(e)) => return Err(bad(source, format!("line 1: {e}"))),
        None => return Err(empty_file(source)),
    };
    let columns = csv::StringRecord::from(
        raw.iter()
            .map(|h| h.trim_start_matches('\u{feff}').trim())
            .collect::<Vec<_>>(),
    );
    let mut seen = std::collections::HashSet::new();
    if let Some(h) = columns.iter().find(|h| !seen.insert(*h)) {
        let what = if h.is_empty() {
            "line 1: an empty column name appears twice".to_string()
        } else {
            format!("line 1, column {h}: the column appears twice")
        };
        return Err(bad(source, what));
    }
    if let Some(col) = REQUIRED_COLUMNS
        .iter()
        .find(|c| !columns.iter().any(|h| h == **c))
    {
        return Err(bad(
            source,
            format!("line 1: the required column {col} is missing"),
        ));
    }
    let known = |h: &str| NUMERIC_COLUMNS.contains(&h) || WORD_COLUMNS.contains(&h);
    let unknown = columns
        .iter()
        .filter(|h| !known(h))
        .map(str::to_string)
        .collect();
    Ok(PatientsHeader { columns, unknown })
}

/// The error of a patients file with no header.
pub fn empty_file(source: &str) -> PlanError {
    bad(source, "the file is empty".to_string())
}

/// A field that cannot be read: its name and why (the caller says where: a line, a form).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// The field's name, as in the patients file.
    pub field: String,
    /// Why it cannot be used.
    pub reason: String,
}

/// Reads plan fields from `(name, text)` pairs in the patients file's names: empty values are
/// left to their defaults, names that are no field are skipped (the caller decides whether
/// that is a note or an error), and the required fields must have a value.
pub fn plan_fields<'a>(
    cells: impl IntoIterator<Item = (&'a str, &'a str)>,
) -> std::result::Result<PlanFields, FieldError> {
    let mut f = PlanFields::default();
    let mut have = [false; 2];
    for (name, cell) in cells {
        let cell = cell.trim();
        if cell.is_empty() {
            continue;
        }
        let bad = |reason: String| FieldError {
            field: name.to_string(),
            reason,
        };
        if NUMERIC_COLUMNS.contains(&name) {
            let v: f64 = cell
                .parse()
                .map_err(|_| bad(format!("{cell:?} is not a number")))?;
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
                "distance_step_mm" => f.distance_step_mm = Some(v),
                "n_step_deg" => f.n_step_deg = Some(v),
                _ => f.ankle_rom_max_deg = Some(v),
            }
        } else if name == "focus" {
            f.focus = Some(cell.to_string());
        } else if name == "limits" {
            f.limit_set = Some(cell.to_string());
        } else if name == "crank_direction" {
            f.device.crank_direction = cell.parse().map_err(|e| bad(format!("{e}")))?;
        }
    }
    for (i, col) in REQUIRED_COLUMNS.iter().enumerate() {
        if !have[i] {
            return Err(FieldError {
                field: col.to_string(),
                reason: "a value is required".to_string(),
            });
        }
    }
    Ok(f)
}

/// Reads a row's plan fields; the error names the line and the column.
fn parse_row(
    header: &csv::StringRecord,
    rec: &csv::StringRecord,
    line: u64,
) -> std::result::Result<PlanFields, String> {
    plan_fields(header.iter().zip(rec.iter()))
        .map_err(|e| format!("line {line}, column {}: {}", e.field, e.reason))
}

/// A quote that opens on `line` and is never closed: the rest of the file would be one cell,
/// so the file, not a row, is refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnclosedQuote {
    /// The physical line where the quote opens.
    pub line: u64,
}

impl UnclosedQuote {
    /// The error of the patients file `source`.
    pub fn in_file(self, source: &str) -> PlanError {
        PlanError::Patients(format!(
            "patients = {source}: line {}: {UNCLOSED_QUOTE}",
            self.line
        ))
    }
}

/// Parses the records of a batch: the usable rows, and the others with the reason.
pub fn read_batch(
    batch: &Batch,
    header: &PatientsHeader,
) -> std::result::Result<(Vec<Row>, Vec<Rejected>), UnclosedQuote> {
    let (mut rows, mut bad) = (Vec::new(), Vec::new());
    for piece in &batch.pieces {
        let bytes = &batch.bytes[piece.range.clone()];
        read_piece(
            bytes,
            piece.first_line,
            &header.columns,
            &mut rows,
            &mut bad,
        )?;
    }
    Ok((rows, bad))
}

/// Parses the records of one piece (whole records starting on physical line `first_line`).
fn read_piece(
    bytes: &[u8],
    first_line: u64,
    header: &csv::StringRecord,
    rows: &mut Vec<Row>,
    bad: &mut Vec<Rejected>,
) -> std::result::Result<(), UnclosedQuote> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(bytes);
    // a record's physical line: the newlines before its first byte (the csv crate's own line
    // counter skips blank lines and lags after CRLF)
    let line_of = |pos: &csv::Position| {
        let mut start = pos.byte() as usize;
        while bytes.get(start).is_some_and(|b| *b == b'\n' || *b == b'\r') {
            start += 1;
        }
        first_line + count_byte(&bytes[..start.min(bytes.len())], b'\n') as u64
    };
    let id_column = header.iter().position(|h| h == "patient");
    let mut record = csv::StringRecord::new();
    loop {
        let pos = reader.position().clone();
        let read = reader.read_record(&mut record);
        let line = line_of(&pos);
        match read {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => {
                let why = match e.kind() {
                    csv::ErrorKind::Utf8 { .. } => "the row is not valid UTF-8 text".to_string(),
                    _ => e.to_string(),
                };
                bad.push(Rejected {
                    line,
                    reason: format!("line {line}: {why}"),
                    cells: csv::StringRecord::new(),
                });
                continue;
            }
        }
        let start = pos.byte() as usize;
        let open_quote = (reader.position().byte() as usize >= bytes.len())
            .then(|| unclosed_quote(&bytes[start.min(bytes.len())..]))
            .flatten();
        if let Some(offset) = open_quote {
            return Err(UnclosedQuote {
                line: first_line + count_byte(&bytes[..start + offset], b'\n') as u64,
            });
        }
        let cells = std::mem::take(&mut record);
        if cells.len() != header.len() {
            let reason = format!(
                "line {line}: the row has {} fields, the header has {}",
                cells.len(),
                header.len()
            );
            bad.push(Rejected {
                line,
                reason,
                cells,
            });
            continue;
        }
        let id = id_column
            .and_then(|p| cells.get(p))
            .filter(|s| !s.trim().is_empty())
            .map_or_else(|| format!("line {line}"), |s| s.trim().to_string());
        match parse_row(header, &cells, line) {
            Ok(fields) => rows.push(Row {
                line,
                id,
                cells,
                fields,
            }),
            Err(reason) => bad.push(Rejected {
                line,
                reason,
                cells,
            }),
        }
    }
    Ok(())
}

/// One plans-file record (in [`PLANS_COLUMNS`]' order) for patient `id`. A plan with no
/// setting has empty numeric cells: nothing that looks like a setting.
pub fn plans_record(id: &str, planned: &Planned) -> Vec<String> {
    let p = &planned.plan;
    let e = &p.evaluation;
    let num = |v: f64| format!("{v:.6}");
    let mut r = vec![id.to_string(), p.status.as_str().to_string()];
    let has_setting = !matches!(p.status, PlanStatus::Infeasible { .. });
    if has_setting {
        let [h, k] = e.predicted.map(|p| shown_prediction(&p));
        r.extend([e.x[0], e.x[1], e.objective()].map(num));
        r.extend(h.into_iter().chain(k).map(num));
    } else {
        r.extend(std::iter::repeat_n(String::new(), 9));
    }
    match e.ranges.as_ref().filter(|_| has_setting) {
        Some(rg) => {
            for j in 0..3 {
                r.push(num(rg.min[j].to_degrees()));
                r.push(num(rg.max[j].to_degrees()));
            }
        }
        None => r.extend(std::iter::repeat_n(String::new(), 6)),
    }
    let binding: Vec<&str> = p.binding.iter().map(|b| b.limit.name()).collect();
    r.push(binding.join(";"));
    r.push(match &p.status {
        PlanStatus::Infeasible { sentence, .. } => sentence.clone(),
        _ => p
            .binding
            .iter()
            .map(|b| b.explanation.as_str())
            .collect::<Vec<_>>()
            .join("; "),
    });
    r.push(planned.cautions.join("; "));
    let advice: Vec<String> = planned
        .advice
        .iter()
        .map(|a| {
            let flags: Vec<String> = a.flags.iter().map(|(k, v)| format!("{k}={v}")).collect();
            format!("{}: {}", flags.join(" "), a.sentence)
        })
        .collect();
    r.push(advice.join("; "));
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use rehabplan_fits::stream::Splitter;

    #[test]
    fn patients_lines_are_physical_lines_across_batches_crlf_and_quotes() {
        let text = b"patient,height_cm,weight_kg\r\nA,180,78\r\n\r\n\"B\nwith a line end\",170,65\r\nC,abc,60\r\nD,158\r\n";
        let mut split = Splitter::new(&text[..], 8, 4);
        let (h, _) = split.header().unwrap().unwrap();
        let header = parse_header(&h, "t.csv").unwrap();
        let (mut rows, mut bad) = (Vec::new(), Vec::new());
        while let Some(batch) = split.next_batch().unwrap() {
            let (r, b) = read_batch(&batch, &header).unwrap();
            rows.extend(r);
            bad.extend(b);
            split.recycle(batch);
        }
        let ids: Vec<(&str, u64)> = rows.iter().map(|r| (r.id.as_str(), r.line)).collect();
        assert_eq!(ids, [("A", 2), ("B\nwith a line end", 4)]);
        let bad: Vec<(u64, &str)> = bad.iter().map(|r| (r.line, r.reason.as_str())).collect();
        assert_eq!(bad.len(), 2, "{bad:?}");
        assert_eq!(bad[0].0, 6);
        assert!(
            bad[0].1.starts_with("line 6, column height_cm"),
            "{}",
            bad[0].1
        );
        assert_eq!(
            bad[1],
            (7, "line 7: the row has 2 fields, the header has 3")
        );
    }

    #[test]
    fn the_header_is_checked_and_unknown_columns_are_listed() {
        let h = parse_header(
            b"\xef\xbb\xbfpatient, height_cm,weight_kg,colour\n",
            "p.csv",
        )
        .unwrap();
        assert_eq!(h.columns.get(1), Some("height_cm"));
        assert_eq!(h.unknown, ["colour"]);
        let msg = |b: &[u8]| parse_header(b, "p.csv").unwrap_err().to_string();
        assert_eq!(
            msg(b"height_cm,height_cm,weight_kg\n"),
            "patients = p.csv: line 1, column height_cm: the column appears twice"
        );
        assert_eq!(
            msg(b"patient,height_cm\n"),
            "patients = p.csv: line 1: the required column weight_kg is missing"
        );
    }
}
