//! One training cycle: kinematics (closure, rates, accelerations, jerks at every point; the
//! loop closed four points at a time), the closure alone one point and four points at a
//! time, and kinematics + inverse dynamics + peaks.

#![allow(missing_docs)] // criterion_group! generates undocumented public items

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion};
use rehabplan_model::cycle::simulate_into;
use rehabplan_model::dynamics::DynamicModel;
use rehabplan_model::kinematics::{close_loop_with, close_loops, unit, Linkage, LoopInput, Pose};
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

/// The loop closure alone at the 201 points of a 200-step cycle.
fn closure_only(c: &mut Criterion) {
    let link = Linkage::new(&Subject::reference(), &Device::reference());
    let cycle = CycleParams {
        samples: 200,
        ..CycleParams::default()
    }
    .build()
    .expect("valid cycle");
    let inputs: Vec<LoopInput> = (0..=cycle.steps)
        .map(|k| {
            let q = cycle.input(&link, cycle.time(k));
            LoopInput {
                thigh: q.thigh[0],
                crank: q.crank[0],
                e_crank: unit(q.crank[0]),
            }
        })
        .collect();
    let mut poses = vec![Pose::default(); inputs.len()];
    let mut group = c.benchmark_group("closure_201_points");
    group.bench_function("scalar", |b| {
        b.iter(|| {
            for (inp, pose) in black_box(&inputs).iter().zip(poses.iter_mut()) {
                *pose = close_loop_with(&link, inp.thigh, unit(inp.thigh), inp.crank, inp.e_crank)
                    .expect("closes");
            }
            black_box(poses[0].angles[1])
        })
    });
    group.bench_function("batched", |b| {
        b.iter(|| {
            close_loops(&link, black_box(&inputs), &mut poses).expect("closes");
            black_box(poses[0].angles[1])
        })
    });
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

criterion_group!(benches, cycle_kinematics, closure_only, cycle_dynamics);
criterion_main!(benches);
