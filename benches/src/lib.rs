//! Benchmarks live in `benches/`; this library holds what they and the cohort reporter
//! (`src/bin/plan_cohort.rs`) share.

pub mod cohort;
pub mod distribution;
