//! Planning one patient: scan, SQP from three starts, re-check and explanations; and 20
//! patients of the fixed cohort in a row. Criterion gives means; the cohort's per-plan median
//! and tail come from `cargo run --release -p rehabplan-benches --bin plan_cohort`.
#![allow(missing_docs)] // criterion_group! generates undocumented public items

use criterion::{black_box, criterion_group, criterion_main, Criterion, SamplingMode, Throughput};
use rehabplan_benches::cohort::{cohort, COHORT_SIZE};
use rehabplan_planner::{plan, PlanParams};
use std::time::Duration;

fn plan_one(c: &mut Criterion) {
    let mut group = c.benchmark_group("plan");
    group.sample_size(20);
    for (name, h, w, thigh, shank) in [
        ("reference_177cm", 177.5, 75.0, None, None),
        (
            "subject6_190cm_binding",
            190.0,
            77.0,
            Some(550.0),
            Some(480.0),
        ),
    ] {
        let mut p = PlanParams::default();
        p.subject.height_cm = h;
        p.subject.weight_kg = w;
        p.subject.thigh_mm = thigh;
        p.subject.shank_mm = shank;
        let req = p.build().expect("valid request");
        group.bench_function(name, |b| {
            b.iter(|| black_box(plan(black_box(&req)).expect("plans")))
        });
    }
    group.finish();
}

/// Patients of the cohort in the criterion group (every 50th: a fixed sample of it).
const FIXED: usize = 20;

fn plan_cohort20(c: &mut Criterion) {
    let requests: Vec<_> = cohort(COHORT_SIZE)
        .iter()
        .step_by(COHORT_SIZE / FIXED)
        .map(|p| p.request())
        .collect();
    assert_eq!(requests.len(), FIXED);
    let mut group = c.benchmark_group("plan_cohort");
    // an iteration takes seconds: ten of them, not criterion's 1 + 2 + … + 10
    group.sample_size(10);
    group.sampling_mode(SamplingMode::Flat);
    group.measurement_time(Duration::from_secs(60));
    // one iteration plans all 20: criterion's time is 20 plans, its throughput plans/s
    group.throughput(Throughput::Elements(FIXED as u64));
    group.bench_function("20_fixed_patients", |b| {
        b.iter(|| {
            for req in &requests {
                black_box(plan(black_box(req)).expect("plans"));
            }
        })
    });
    group.finish();
}

criterion_group!(benches, plan_one, plan_cohort20);
criterion_main!(benches);
