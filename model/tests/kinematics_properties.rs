//! Physics consistency of the kinematics over random valid geometries and motions.

mod common;

use common::{cases, pose_at, well_posed};
use nalgebra::Vector2;
use proptest::prelude::*;
use rehabplan_model::dh::forward_points;
use rehabplan_model::kinematics::{
    inverse_kinematics, joint_motion, segment_derivatives, wrap, FOOT, SHANK,
};

fn close(a: f64, b: f64, rel: f64, abs: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()) + abs
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 512,
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn closure_residual_is_below_a_nanometre(case in cases()) {
        prop_assume!(well_posed(&case, 1e-5));
        let (pose, _) = pose_at(&case, 0.0).unwrap();
        prop_assert!(pose.closure_residual(&case.link) * 1000.0 <= 1e-9);
    }

    #[test]
    fn analytic_derivatives_equal_central_differences(case in cases()) {
        let h = 1e-5;
        prop_assume!(well_posed(&case, h));
        let deriv = |t: f64| {
            let (p, i) = pose_at(&case, t).unwrap();
            let d = segment_derivatives(&case.link, &p, &i);
            (p, d, joint_motion(&p, &d))
        };
        // five-point central differences: error O(h⁴)
        let (_, d0, j0) = deriv(0.0);
        let st: Vec<_> = [-2.0, -1.0, 1.0, 2.0].iter().map(|&k| deriv(k * h)).collect();
        let fd = |f: &dyn Fn(usize) -> f64| (f(0) - 8.0 * f(1) + 8.0 * f(2) - f(3)) / (12.0 * h);
        for k in [SHANK, FOOT] {
            let base = st[1].0.angles[k];
            let fd_rate = fd(&|i| base + wrap(st[i].0.angles[k] - base));
            prop_assert!(close(d0.rate[k], fd_rate, 1e-7, 1e-8), "rate {k}: {} vs {fd_rate}", d0.rate[k]);
            let fd_acc = fd(&|i| st[i].1.rate[k]);
            prop_assert!(close(d0.acc[k], fd_acc, 1e-7, 1e-7), "acc {k}: {} vs {fd_acc}", d0.acc[k]);
            let fd_jerk = fd(&|i| st[i].1.acc[k]);
            prop_assert!(close(d0.jerk[k], fd_jerk, 1e-6, 1e-6), "jerk {k}: {} vs {fd_jerk}", d0.jerk[k]);
        }
        for joint in 0..3 {
            let fd_rate = fd(&|i| st[i].2.angle[joint]);
            prop_assert!(close(j0.rate[joint], fd_rate, 1e-7, 1e-8), "joint {joint}: {} vs {fd_rate}", j0.rate[joint]);
            let fd_acc = fd(&|i| st[i].2.rate[joint]);
            prop_assert!(close(j0.acc[joint], fd_acc, 1e-7, 1e-7), "joint acc {joint}: {} vs {fd_acc}", j0.acc[joint]);
            let fd_jerk = fd(&|i| st[i].2.acc[joint]);
            prop_assert!(close(j0.jerk[joint], fd_jerk, 1e-6, 1e-6), "joint jerk {joint}: {} vs {fd_jerk}", j0.jerk[joint]);
        }
    }

    #[test]
    fn forward_of_inverse_kinematics_is_the_identity(case in cases()) {
        prop_assume!(well_posed(&case, 1e-5));
        let (pose, _) = pose_at(&case, 0.0).unwrap();
        let l = [case.link.lengths[0], case.link.lengths[1], case.link.lengths[2]];
        let solutions = inverse_kinematics(l, pose.pedal, pose.angles[FOOT]);
        // the loop's own leg is one of the two inverse solutions
        let own = solutions.iter().flatten().any(|s| {
            (0..3).all(|i| wrap(s.angles[i] - pose.angles[i]).abs() < 1e-9)
        });
        prop_assert!(own);
        for s in solutions.iter().flatten() {
            let pts = forward_points(l, s.dh_angles);
            prop_assert!((pts[1] - (pose.pedal - l[2] * Vector2::new(pose.angles[FOOT].cos(), pose.angles[FOOT].sin()))).norm() < 1e-12);
            prop_assert!((pts[2] - pose.pedal).norm() < 1e-12);
        }
    }
}
