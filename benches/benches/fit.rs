//! The batch fit (`rehabplan fit`'s library path), grouped by cohort size.
//!
//! The side-by-side comparison with the pandas + NumPy peer is run with hyperfine on the
//! binary (see fits/README.md): this bench tracks our own throughput over time.
#![allow(missing_docs)] // criterion_group! generates undocumented public items

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rehabplan_fits::job::Quiet;
use rehabplan_fits::stats::Moments;
use rehabplan_fits::{fit_reader, Feature, FitOptions, PriorKind};

/// A synthetic cohort in the schema of the team's cohort generator (same columns and
/// ranges, a deterministic xorshift generator instead of NumPy's).
fn cohort(rows: usize) -> Vec<u8> {
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut uniform = |lo: f64, hi: f64| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        lo + (hi - lo) * ((state >> 11) as f64 / (1u64 << 53) as f64)
    };
    let mut out = String::from("subject,height_cm,weight_kg,n,distance_mm,hip_sim_min,hip_sim_max,hip_exp_min,hip_exp_max,knee_sim_min,knee_sim_max,knee_exp_min,knee_exp_max\n");
    for i in 1..=rows {
        let (h, w) = (uniform(150.0, 195.0), uniform(45.0, 100.0));
        let n = [5.0, 6.0, 7.0, 8.0, 10.0][(uniform(0.0, 5.0) as usize).min(4)];
        let d = uniform(480.0, 680.0);
        let (hs0, hs1) = (90.0 - n, 90.0 + n);
        let (ks0, ks1) = (uniform(60.0, 72.0), uniform(104.0, 111.0));
        let eh = ((20.0 - 0.08 * h + 0.03 * w + 0.4 * n + uniform(-0.8, 0.8)).max(0.2)) / 100.0;
        let ek = ((-8.0 + 0.06 * h + 0.02 * w + 0.3 * n + uniform(-0.8, 0.8)).max(0.2)) / 100.0;
        out.push_str(&format!(
            "{i},{h:.6},{w:.6},{n:.6},{d:.6},{hs0:.6},{hs1:.6},{:.6},{:.6},{ks0:.6},{ks1:.6},{:.6},{:.6}\n",
            hs0 * (1.0 - eh),
            hs1 * (1.0 + eh),
            ks0 * 1.05,
            ks1 * (1.0 - ek)
        ));
    }
    out.into_bytes()
}

fn batch_fit(c: &mut Criterion) {
    let mut group = c.benchmark_group("fit_reader");
    group.sample_size(10);
    let opts = FitOptions {
        prior: PriorKind::None,
        features: vec![
            Feature::HeightCm,
            Feature::WeightKg,
            Feature::N,
            Feature::DistanceMm,
        ],
        ..FitOptions::default()
    };
    for rows in [1_000usize, 100_000, 1_000_000] {
        let data = cohort(rows);
        group.throughput(Throughput::Bytes(data.len() as u64));
        group.bench_with_input(BenchmarkId::from_parameter(rows), &data, |b, data| {
            b.iter(|| fit_reader(black_box(&data[..]), "bench.csv", &opts, &mut Quiet).unwrap())
        });
    }
    group.finish();
}

fn merge(c: &mut Criterion) {
    let rows: Vec<[f64; 7]> = (0..4096)
        .map(|i| {
            let x = i as f64;
            [
                170.0 + x % 20.0,
                60.0 + x % 30.0,
                21.0,
                7.0,
                580.0 + x % 50.0,
                5.0,
                4.0,
            ]
        })
        .collect();
    let shard = Moments::from_rows(&rows);
    let mut group = c.benchmark_group("moments");
    group.bench_function("from_rows_4096", |b| {
        b.iter(|| Moments::from_rows(black_box(&rows)))
    });
    group.bench_function("merge", |b| {
        b.iter(|| {
            let mut m = shard.clone();
            m.merge(black_box(&shard));
            m
        })
    });
    group.finish();
}

criterion_group!(benches, batch_fit, merge);
criterion_main!(benches);
