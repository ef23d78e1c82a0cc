//! Batch planning over a patients file: the schema of the patients and plans files, and a
//! streaming planner that hands each row's plan (or why it cannot be used) to an observer.

mod fields;
mod job;
mod schema;

pub use fields::PlanFields;
pub use job::{plan_patients, split_error, BatchCounts, BatchObserver, Planned, BATCH_BYTES};
pub use schema::{
    empty_file, parse_header, plan_fields, plans_record, read_batch, FieldError, PatientsHeader,
    Rejected, Row, NUMERIC_COLUMNS, PLANS_COLUMNS, REQUIRED_COLUMNS, WORD_COLUMNS,
};
