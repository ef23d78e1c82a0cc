//! Planning every patient of a patients file: read in batches of whole records (memory stays
//! bounded whatever the file's size), each batch planned in parallel, results handed to an
//! observer in file order.

use std::io::Read;

use rayon::prelude::*;
use rehabplan_fits::stream::{SplitError, Splitter};
use rehabplan_fits::ErrorModel;

use super::schema::{empty_file, parse_header, read_batch, PatientsHeader, Rejected, Row};
use crate::advice::{advice_for, Advice};
use crate::error::PlanError;
use crate::explain::plan_warnings;
use crate::outcome::{Plan, PlanStatus};
use crate::plan::plan;

/// Bytes read per batch of the patients file.
pub const BATCH_BYTES: usize = 1 << 20;

/// What a batch job reports as it goes. Errors of the observer (its outputs) end the job.
pub trait BatchObserver {
    /// The observer's error; planning errors convert into it.
    type Error: From<PlanError>;
    /// The checked header, before any row.
    fn header(&mut self, _header: &PatientsHeader) -> Result<(), Self::Error> {
        Ok(())
    }
    /// A planned row, in file order.
    fn plan(&mut self, row: &Row, planned: &Planned) -> Result<(), Self::Error>;
    /// A row that cannot be used, in file order within each batch.
    fn reject(&mut self, reject: &Rejected) -> Result<(), Self::Error>;
    /// Bytes of the input read so far, after each batch.
    fn progress(&mut self, _bytes: u64) {}
}

/// One row's plan with its cautions and, when nothing works, the advice found.
#[derive(Debug, Clone)]
pub struct Planned {
    /// The plan.
    pub plan: Plan,
    /// Its cautions.
    pub cautions: Vec<String>,
    /// Changes that make a plan possible (infeasible plans only).
    pub advice: Vec<Advice>,
}

/// How many rows ended how.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct BatchCounts {
    /// Every row.
    pub rows: usize,
    /// Plans solved.
    pub solved: usize,
    /// Plans infeasible.
    pub infeasible: usize,
    /// Plans not converged.
    pub not_converged: usize,
    /// Rows rejected.
    pub rejected: usize,
}

/// The reading error of the patients file `source`.
pub fn split_error(source: &str, e: SplitError) -> PlanError {
    PlanError::Patients(format!("patients = {}", e.into_fits(source)))
}

/// Plans every row of the patients file `reader` (named `source` in messages) with `model`.
pub fn plan_patients<R: Read, O: BatchObserver>(
    reader: R,
    source: &str,
    model: &ErrorModel,
    observer: &mut O,
) -> Result<BatchCounts, O::Error> {
    let mut split = Splitter::new(reader, BATCH_BYTES, BATCH_BYTES);
    let header = match split.header().map_err(|e| split_error(source, e))? {
        Some((bytes, _)) => parse_header(&bytes, source)?,
        None => return Err(empty_file(source).into()),
    };
    observer.header(&header)?;
    let mut counts = BatchCounts::default();
    while let Some(batch) = split.next_batch().map_err(|e| split_error(source, e))? {
        let (rows, mut rejected) = read_batch(&batch, &header).map_err(|q| q.in_file(source))?;
        split.recycle(batch);
        let results: Vec<Result<Planned, String>> =
            rows.par_iter().map(|row| plan_row(row, model)).collect();
        for (row, result) in rows.into_iter().zip(results) {
            match result {
                Ok(planned) => {
                    match planned.plan.status {
                        PlanStatus::Solved => counts.solved += 1,
                        PlanStatus::Infeasible { .. } => counts.infeasible += 1,
                        PlanStatus::NotConverged => counts.not_converged += 1,
                    }
                    observer.plan(&row, &planned)?;
                }
                Err(reason) => rejected.push(Rejected {
                    line: row.line,
                    reason,
                    cells: row.cells,
                }),
            }
        }
        rejected.sort_by_key(|r| r.line);
        for r in &rejected {
            observer.reject(r)?;
        }
        counts.rejected += rejected.len();
        observer.progress(split.bytes_read());
    }
    counts.rows = counts.solved + counts.infeasible + counts.not_converged + counts.rejected;
    Ok(counts)
}

/// One row's plan, or why it cannot be planned (naming its line).
fn plan_row(row: &Row, model: &ErrorModel) -> Result<Planned, String> {
    let at = |e: &dyn std::fmt::Display| format!("line {}: {e}", row.line);
    let req = row.fields.request(model.clone()).map_err(|e| at(&e))?;
    let plan = plan(&req).map_err(|e| at(&e))?;
    let advice = advice_for(&req, &plan).map_err(|e| at(&e))?;
    Ok(Planned {
        cautions: plan_warnings(&req, &plan),
        plan,
        advice,
    })
}
