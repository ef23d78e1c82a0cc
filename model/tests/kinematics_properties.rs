//! Physics consistency of the kinematics over random valid geometries and motions.

mod common;

use common::{cases, knee_off_full_extension, pose_at, well_posed};
use nalgebra::Vector2;
use proptest::prelude::*;
use rehabplan_model::dh::forward_points;
use rehabplan_model::kinematics::{
    inverse_kinematics, joint_motion, segment_derivatives, wrap, JointMotion, Pose,
    SegmentDerivatives, FOOT, SHANK,
};

/// One point of a difference stencil: the pose and its segment and joint derivatives.
type Stencil = (Pose, SegmentDerivatives, JointMotion);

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
        // the stencils reach ±4h
        prop_assume!(well_posed(&case, 2.0 * h) && knee_off_full_extension(&case, 2.0 * h));
        let deriv = |t: f64| {
            let (p, i) = pose_at(&case, t).unwrap();
            let d = segment_derivatives(&case.link, &p, &i);
            (p, d, joint_motion(&p, &d))
        };
        // five-point central differences (error O(h⁴)) with steps h and 2h: where the motion is
        // violent the difference of the two bounds the error of the first (Richardson: about
        // 15 times it), so an analytic value within that is as right as the check can tell
        let (_, d0, j0) = deriv(0.0);
        let st: Vec<_> = [-2.0, -1.0, 1.0, 2.0].iter().map(|&k| deriv(k * h)).collect();
        let st2: Vec<_> = [-4.0, -2.0, 2.0, 4.0].iter().map(|&k| deriv(k * h)).collect();
        let fd = |f: &dyn Fn(&[Stencil], usize) -> f64| {
            let five = |s: &[_], step: f64| (f(s, 0) - 8.0 * f(s, 1) + 8.0 * f(s, 2) - f(s, 3)) / (12.0 * step);
            (five(&st, h), five(&st2, 2.0 * h))
        };
        let agree = |a: f64, (f1, f2): (f64, f64), rel: f64, abs: f64| close(a, f1, rel, abs) || (a - f1).abs() <= (f1 - f2).abs();
        for k in [SHANK, FOOT] {
            let base = st[1].0.angles[k];
            let fd_rate = fd(&|s, i| base + wrap(s[i].0.angles[k] - base));
            prop_assert!(agree(d0.rate[k], fd_rate, 1e-7, 1e-8), "rate {k}: {} vs {fd_rate:?}", d0.rate[k]);
            let fd_acc = fd(&|s, i| s[i].1.rate[k]);
            prop_assert!(agree(d0.acc[k], fd_acc, 1e-7, 1e-7), "acc {k}: {} vs {fd_acc:?}", d0.acc[k]);
            let fd_jerk = fd(&|s, i| s[i].1.acc[k]);
            prop_assert!(agree(d0.jerk[k], fd_jerk, 1e-6, 1e-6), "jerk {k}: {} vs {fd_jerk:?}", d0.jerk[k]);
        }
        for joint in 0..3 {
            let fd_rate = fd(&|s, i| s[i].2.angle[joint]);
            prop_assert!(agree(j0.rate[joint], fd_rate, 1e-7, 1e-8), "joint {joint}: {} vs {fd_rate:?}", j0.rate[joint]);
            let fd_acc = fd(&|s, i| s[i].2.rate[joint]);
            prop_assert!(agree(j0.acc[joint], fd_acc, 1e-7, 1e-7), "joint acc {joint}: {} vs {fd_acc:?}", j0.acc[joint]);
            let fd_jerk = fd(&|s, i| s[i].2.acc[joint]);
            prop_assert!(agree(j0.jerk[joint], fd_jerk, 1e-6, 1e-6), "joint jerk {joint}: {} vs {fd_jerk:?}", j0.jerk[joint]);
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
