//! Batch fit benchmarks (issue 4).
fn main() {}
