//! Planning one patient: scan, SQP from three starts, re-check and explanations.
#![allow(missing_docs)] // criterion_group! generates undocumented public items

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use rehabplan_planner::{plan, PlanParams};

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

criterion_group!(benches, plan_one);
criterion_main!(benches);
