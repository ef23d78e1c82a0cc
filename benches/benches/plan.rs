//! Planning one patient: scan, SQP from three starts, re-check and explanations; 20 patients
//! of the fixed cohort in a row; and every patient of the fixed 1,000-patient cohort in turn,
//! with the cohort's median and p99 per plan (`plan_cohort1000`; also, with a shuffled
//! order and a slowest-patients list, `cargo run --release -p rehabplan-benches --bin
//! plan_cohort`).
#![allow(missing_docs)] // criterion_group! generates undocumented public items

use criterion::{black_box, criterion_group, criterion_main, Criterion, SamplingMode, Throughput};
use rehabplan_benches::cohort::{cohort, COHORT_SIZE};
use rehabplan_benches::distribution::{patient_medians, percentile};
use rehabplan_planner::{plan, PlanParams};
use std::time::{Duration, Instant};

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

/// Every patient of the cohort in turn, one plan an iteration: criterion's time is a plan's,
/// averaged over the cohort. Each plan's own time is kept too, and after the group the
/// cohort's median and p99 of the patients' medians are printed (criterion itself reports
/// means and the spread of its samples, not the spread over patients).
fn plan_cohort1000(c: &mut Criterion) {
    let requests: Vec<_> = cohort(COHORT_SIZE).iter().map(|p| p.request()).collect();
    let mut times = vec![Vec::new(); requests.len()];
    let mut next = 0;
    let mut group = c.benchmark_group("plan_cohort1000");
    group.sample_size(10);
    group.sampling_mode(SamplingMode::Flat);
    // about 4 plans per patient at 6 ms a plan
    group.measurement_time(Duration::from_secs(25));
    group.bench_function("each_patient_in_turn", |b| {
        b.iter_custom(|iterations| {
            let mut total = Duration::ZERO;
            for _ in 0..iterations {
                let k = next % requests.len();
                next += 1;
                let t0 = Instant::now();
                black_box(plan(black_box(&requests[k])).expect("plans"));
                let took = t0.elapsed();
                total += took;
                times[k].push(took.as_secs_f64() * 1e3);
            }
            total
        })
    });
    group.finish();
    let plans: usize = times.iter().map(Vec::len).sum();
    let medians = patient_medians(&mut times);
    println!(
        "plan_cohort1000: {plans} plans, {} patients; per plan (each patient's median) median {:.2} ms, p90 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        medians.len(),
        percentile(&medians, 0.5),
        percentile(&medians, 0.9),
        percentile(&medians, 0.99),
        medians[medians.len() - 1],
    );
}

criterion_group!(benches, plan_one, plan_cohort20, plan_cohort1000);
criterion_main!(benches);
