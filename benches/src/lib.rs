//! Benchmarks live in `benches/`; this library holds what they share.

pub mod batched_cycle;
