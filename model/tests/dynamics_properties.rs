//! Physics consistency of the closed-chain dynamics over random geometries, bodies and motions.

mod common;

use common::{cases, pose_at, well_posed, Case};
use proptest::prelude::*;
use rehabplan_model::bodies::{Bodies, Body};
use rehabplan_model::cycle::{closing_distances, sample_at, simulate, Cycle};
use rehabplan_model::dynamics::{
    bias, com_motion, energy, inverse_dynamics, mass_matrix, DynamicModel, State,
};
use rehabplan_model::integrator::{forward_dynamics, IntegratorSettings};
use rehabplan_model::kinematics::{
    close_loop, segment_derivatives, singularity_margin, Linkage, FOOT, SHANK,
};
use rehabplan_model::{CrankDirection, CycleParams, DeviceParams, SubjectParams};

fn bodies() -> impl Strategy<Value = Bodies> {
    prop::array::uniform4((0.1..12.0f64, 0.2..0.8f64, 0.1..0.5f64)).prop_map(|b| {
        Bodies(b.map(|(m, com, k)| Body {
            mass_kg: m,
            com_m: com * 0.4,
            inertia_kgm2: m * (k * 0.4) * (k * 0.4),
        }))
    })
}

fn model(case: &Case, bodies: Bodies) -> DynamicModel {
    DynamicModel {
        link: case.link,
        bodies,
        gravity: 9.81,
    }
}

/// τ and T + V along the case's motion at time t.
fn dynamics_at(m: &DynamicModel, case: &Case, t: f64) -> ([f64; 2], f64, [f64; 2]) {
    let (pose, input) = pose_at(case, t).unwrap();
    let d = segment_derivatives(&m.link, &pose, &input);
    let s = inverse_dynamics(m, &pose, &d);
    (
        s.torque_nm,
        s.kinetic_j + s.potential_j,
        [input.thigh[1], input.crank[1]],
    )
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 256,
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn power_balance_holds(case in cases(), b in bodies()) {
        let h = 1e-4;
        prop_assume!(well_posed(&case, h));
        let m = model(&case, b);
        let (pose, input) = pose_at(&case, 0.0).unwrap();
        let d = segment_derivatives(&m.link, &pose, &input);
        let tau = inverse_dynamics(&m, &pose, &d).torque_nm;
        let power = tau[0] * input.thigh[1] + tau[1] * input.crank[1];
        // dE/dt with analytic derivatives: Σ m v·a + I ω α + m g v_y
        let (v, a) = com_motion(&m, &pose, &d);
        let de_dt: f64 = (0..4).map(|i| {
            let body = &m.bodies.0[i];
            body.mass_kg * (v[i].dot(&a[i]) + m.gravity * v[i].y) + body.inertia_kgm2 * d.rate[i] * d.acc[i]
        }).sum();
        let scale = (tau[0] * input.thigh[1]).abs() + (tau[1] * input.crank[1]).abs() + 1e-3;
        prop_assert!((power - de_dt).abs() <= 1e-6 * scale, "power {power} vs dE/dt {de_dt}");
        // and the analytic dE/dt is the derivative of the energy: five-point differences at h
        // and h/2 (error ∝ h⁴), agreement within the differences' own error estimate
        let fd = |h: f64| {
            let e: Vec<f64> = [-2.0, -1.0, 1.0, 2.0].iter().map(|k| dynamics_at(&m, &case, k * h).1).collect();
            (e[0] - 8.0 * e[1] + 8.0 * e[2] - e[3]) / (12.0 * h)
        };
        let (fd1, fd2) = (fd(h), fd(h / 2.0));
        prop_assert!(
            (fd2 - de_dt).abs() <= 2.0 * (fd1 - fd2).abs() + 1e-7 * scale,
            "FD dE/dt {fd2} (h/2), {fd1} (h) vs analytic {de_dt}"
        );
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite(case in cases(), b in bodies()) {
        prop_assume!(well_posed(&case, 1e-5));
        let m = model(&case, b);
        let (pose, _) = pose_at(&case, 0.0).unwrap();
        let mm = mass_matrix(&m, &pose);
        prop_assert!((mm[(0, 1)] - mm[(1, 0)]).abs() <= 1e-12 * mm.norm());
        let det = mm[(0, 0)] * mm[(1, 1)] - mm[(0, 1)] * mm[(1, 0)];
        prop_assert!(mm[(0, 0)] > 0.0 && det > 0.0, "M = {mm}");
    }

    #[test]
    fn inverse_dynamics_is_mass_matrix_times_acceleration_plus_bias(case in cases(), b in bodies()) {
        prop_assume!(well_posed(&case, 1e-5));
        let m = model(&case, b);
        let (pose, input) = pose_at(&case, 0.0).unwrap();
        let d = segment_derivatives(&m.link, &pose, &input);
        let tau = inverse_dynamics(&m, &pose, &d).torque_nm;
        let mm = mass_matrix(&m, &pose);
        let h = bias(&m, &pose, [input.thigh[1], input.crank[1]]);
        let qdd = [input.thigh[2], input.crank[2]];
        for i in 0..2 {
            let want = mm[(i, 0)] * qdd[0] + mm[(i, 1)] * qdd[1] + h[i];
            prop_assert!((tau[i] - want).abs() <= 1e-9 * (tau[i].abs() + want.abs() + 1.0), "{i}: {} vs {want}", tau[i]);
        }
    }
}

/// The training cycle on a random subject and device geometry, regular over the whole cycle
/// (the ankle never within 10° of a singular pose).
fn cycle_cases() -> impl Strategy<Value = (DynamicModel, Cycle)> {
    cycle_cases_with_margin(10.0)
}

/// [`cycle_cases`] with the ankle at least `margin_deg` from a singular pose all cycle long.
fn cycle_cases_with_margin(margin_deg: f64) -> impl Strategy<Value = (DynamicModel, Cycle)> {
    (
        (150.0..200.0f64, 45.0..110.0f64),
        (
            0.0..1.0f64,
            -420.0..-300.0f64,
            -180.0..180.0f64,
            any::<bool>(),
        ),
        (2.0..12.0f64, 3.0..8.0f64),
    )
        .prop_filter_map(
            "closes and stays regular",
            move |((hcm, kg), (u, h, phase, ccw), (n, period))| {
                let subject = SubjectParams {
                    height_cm: hcm,
                    weight_kg: kg,
                    ..SubjectParams::default()
                }
                .build()
                .ok()?;
                let cycle = CycleParams {
                    n_deg: n,
                    period_s: period,
                    samples: 200,
                }
                .build()
                .ok()?;
                let base = DeviceParams {
                    crank_height_mm: h,
                    crank_phase_deg: phase,
                    crank_direction: if ccw {
                        CrankDirection::Ccw
                    } else {
                        CrankDirection::Cw
                    },
                    ..DeviceParams::default()
                };
                let probe = Linkage::new(&subject, &base.build().ok()?);
                let (lo, hi) = closing_distances(&probe, &cycle, (0.4, 0.9))?;
                let device = DeviceParams {
                    distance_mm: 1000.0 * (lo + u * (hi - lo)),
                    ..base
                }
                .build()
                .ok()?;
                let m = DynamicModel::new(&subject, &device);
                let samples = simulate(&m.link, &cycle).ok()?;
                samples
                    .iter()
                    .all(|s| singularity_margin(&s.joints) > margin_deg.to_radians())
                    .then_some((m, cycle))
            },
        )
}

/// The state (q, q̇) of the prescribed cycle at time t.
fn cycle_state(m: &DynamicModel, cycle: &Cycle, t: f64) -> State {
    let i = cycle.input(&m.link, t);
    State {
        t,
        q: [i.thigh[0], i.crank[0]],
        qd: [i.thigh[1], i.crank[1]],
    }
}

/// Drives the model with the cycle's inverse-dynamics torques, open loop, over `fraction` of
/// the cycle, and returns the largest deviation of q from the prescribed cycle [deg].
fn replay_error_deg(m: &DynamicModel, cycle: &Cycle, fraction: f64) -> Result<f64, String> {
    let torque = |t: f64, _q: [f64; 2], _qd: [f64; 2]| {
        let s = sample_at(&m.link, cycle, t).expect("the cycle closes");
        inverse_dynamics(m, &s.pose, &s.segments).torque_nm
    };
    // errors grow by ~1e7 over a cycle, so the steps must be accurate to ~1e-13
    let settings = IntegratorSettings {
        rtol: 1e-13,
        atol: 1e-14,
        ..IntegratorSettings::default()
    };
    let traj = forward_dynamics(
        m,
        cycle_state(m, cycle, 0.0),
        fraction * cycle.period_s,
        &settings,
        torque,
    )
    .map_err(|e| format!("{e:?}"))?;
    Ok(traj
        .iter()
        .map(|s| {
            let want = cycle_state(m, cycle, s.t);
            (s.q[0] - want.q[0])
                .abs()
                .max((s.q[1] - want.q[1]).abs())
                .to_degrees()
        })
        .fold(0.0, f64::max))
}

#[test]
fn forward_dynamics_reproduces_whole_reference_cycles() {
    // the reference subject on the calibrated device, and a short and a tall patient at a
    // distance that closes their loop (each at least 10° from the ankle singularity)
    let setups = [
        (177.5, None, [4.0, 7.0, 10.0]),
        (158.0, Some(470.0), [7.0, 10.0, 10.0]),
        (192.0, Some(820.0), [10.0; 3]),
    ];
    for (height_cm, distance_mm, ns) in setups {
        let subject = SubjectParams {
            height_cm,
            ..SubjectParams::default()
        }
        .build()
        .unwrap();
        let mut device = DeviceParams::default();
        if let Some(d) = distance_mm {
            device.distance_mm = d;
        }
        let m = DynamicModel::new(&subject, &device.build().unwrap());
        for n in ns {
            let cycle = CycleParams {
                n_deg: n,
                ..CycleParams::default()
            }
            .build()
            .unwrap();
            let err = replay_error_deg(&m, &cycle, 1.0).unwrap();
            assert!(err <= 0.01, "{height_cm} cm, n = {n}: {err} deg");
        }
    }
}

/// The lowest-energy closed configuration on a 0.02-rad grid, away from singular poses.
fn rest_pose(m: &DynamicModel) -> Option<[f64; 2]> {
    let mut best: Option<(f64, [f64; 2])> = None;
    for i in 0..=90 {
        for k in 0..315 {
            let q = [
                -1.2 + 0.02 * i as f64,
                -std::f64::consts::PI + 0.02 * k as f64,
            ];
            let Ok(p) = close_loop(&m.link, q[0], q[1]) else {
                continue;
            };
            if (p.angles[FOOT] - p.angles[SHANK]).sin().abs() < 0.5 {
                continue;
            }
            let e = energy(
                m,
                &State {
                    t: 0.0,
                    q,
                    qd: [0.0, 0.0],
                },
            )
            .ok()?;
            if best.is_none_or(|(b, _)| e < b) {
                best = Some((e, q));
            }
        }
    }
    best.map(|(_, q)| q)
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 32,
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn forward_dynamics_reproduces_the_first_second_of_a_cycle((m, cycle) in cycle_cases()) {
        // Over random geometries, the first second: the open-loop replay is unstable (errors
        // grow by ~1e7 or more over a whole cycle), so whole cycles are checked on the
        // product's own setups in `forward_dynamics_reproduces_whole_reference_cycles`.
        let err = replay_error_deg(&m, &cycle, 1.0 / cycle.period_s).map_err(TestCaseError::fail)?;
        prop_assert!(err <= 0.01, "{err} deg");
    }

    #[test]
    fn free_motion_conserves_energy_over_a_cycle(
        (m, _) in cycle_cases(),
        dq in prop::array::uniform2(-0.15..0.15f64),
        qd in prop::array::uniform2(-0.5..0.5f64),
    ) {
        // free swing about the rest pose, zero torque, no damping, one 5-s cycle
        let rest = rest_pose(&m).expect("a regular rest pose exists");
        let start = State { t: 0.0, q: [rest[0] + dq[0], rest[1] + dq[1]], qd };
        let traj = forward_dynamics(&m, start, 5.0, &IntegratorSettings::default(), |_, _, _| [0.0, 0.0]);
        let regular = traj.as_ref().is_ok_and(|t| t.iter().all(|s| {
            close_loop(&m.link, s.q[0], s.q[1])
                .is_ok_and(|p| (p.angles[FOOT] - p.angles[SHANK]).sin().abs() > 0.2)
        }));
        prop_assume!(regular, "the swing ran near a singular pose");
        let traj = traj.unwrap();
        let e0 = energy(&m, &start).unwrap();
        let e_rest = energy(&m, &State { t: 0.0, q: rest, qd: [0.0, 0.0] }).unwrap();
        let e1 = energy(&m, traj.last().unwrap()).unwrap();
        // relative to the swing's own energy above rest and to the potential scale
        let scale = (e0 - e_rest).abs().max(e_rest.abs());
        prop_assert!((e1 - e0).abs() <= 1e-6 * scale, "E0 {e0} E1 {e1} (rest {e_rest})");
    }
}
