//! One training cycle: kinematics (closure, rates, accelerations, jerks at every point) and
//! kinematics + inverse dynamics + peaks.

#![allow(missing_docs)] // criterion_group! generates undocumented public items

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion};
use rehabplan_model::cycle::simulate_into;
use rehabplan_model::dynamics::DynamicModel;
use rehabplan_model::kinematics::Linkage;
use rehabplan_model::smoothness::{analyse_into, CycleAnalysis};
use rehabplan_model::{CycleParams, Device, Subject};

fn cycle_kinematics(c: &mut Criterion) {
    let link = Linkage::new(&Subject::reference(), &Device::reference());
    let mut group = c.benchmark_group("kinematics_cycle");
    for samples in [50usize, 200] {
        let cycle = CycleParams {
            samples,
            ..CycleParams::default()
        }
        .build()
        .expect("valid cycle");
        let mut buf = Vec::with_capacity(samples + 1);
        group.bench_with_input(BenchmarkId::from_parameter(samples), &cycle, |b, cycle| {
            b.iter(|| {
                simulate_into(black_box(&link), black_box(cycle), &mut buf).expect("closes");
                black_box(buf.len())
            })
        });
    }
    group.finish();
}

fn cycle_dynamics(c: &mut Criterion) {
    let model = DynamicModel::new(&Subject::reference(), &Device::reference());
    let mut group = c.benchmark_group("dynamics_cycle");
    for samples in [50usize, 200] {
        let cycle = CycleParams {
            samples,
            ..CycleParams::default()
        }
        .build()
        .expect("valid cycle");
        let mut buf = CycleAnalysis::default();
        group.bench_with_input(BenchmarkId::from_parameter(samples), &cycle, |b, cycle| {
            b.iter(|| {
                analyse_into(black_box(&model), black_box(cycle), &mut buf).expect("closes");
                black_box(buf.peaks.hip_torque_nm)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, cycle_kinematics, cycle_dynamics);
criterion_main!(benches);
