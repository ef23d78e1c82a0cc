//! Benchmarks live in `benches/`; this library holds what they and the reporters
//! (`src/bin/`) share.

pub mod args;
pub mod cohort;
pub mod distribution;
