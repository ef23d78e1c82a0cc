//! Random valid geometries and motions shared by the property tests.
#![allow(dead_code)]

use nalgebra::Vector2;
use proptest::prelude::*;
use rehabplan_model::kinematics::{
    close_loop, wrap, Branch, InputMotion, Linkage, Pose, FOOT, SHANK, THIGH,
};

/// A random geometry and a random cubic input motion q(t) = q0 + q1·t + q2·t²/2 + q3·t³/6.
#[derive(Debug, Clone)]
pub struct Case {
    pub link: Linkage,
    pub thigh: [f64; 4],
    pub crank: [f64; 4],
}

pub fn cases() -> impl Strategy<Value = Case> {
    (
        (0.35..0.60f64, 0.30..0.50f64, 0.08..0.20f64, 0.08..0.20f64),
        (0.35..0.90f64, -0.60..0.05f64, any::<bool>()),
        prop::array::uniform4(-1.0..1.0f64),
        (-3.2..3.2f64, -3.0..3.0f64, -3.0..3.0f64, -5.0..5.0f64),
    )
        .prop_map(|((a1, a2, a3, a4), (d, h, up), t, c)| Case {
            link: Linkage {
                lengths: [a1, a2, a3, a4],
                crank_axis: Vector2::new(d, h),
                crank_phase: 0.0,
                crank_sign: 1.0,
                branch: if up { Branch::KneeUp } else { Branch::KneeDown },
            },
            thigh: [0.5 * t[0], 2.0 * t[1], 5.0 * t[2], 20.0 * t[3]],
            crank: [c.0, c.1, c.2, c.3],
        })
}

pub fn motion_at(q: &[f64; 4], t: f64) -> [f64; 4] {
    [
        q[0] + q[1] * t + q[2] * t * t / 2.0 + q[3] * t * t * t / 6.0,
        q[1] + q[2] * t + q[3] * t * t / 2.0,
        q[2] + q[3] * t,
        q[3],
    ]
}

pub fn pose_at(case: &Case, t: f64) -> Option<(Pose, InputMotion)> {
    let input = InputMotion {
        thigh: motion_at(&case.thigh, t),
        crank: motion_at(&case.crank, t),
    };
    let pose = close_loop(&case.link, input.thigh[0], input.crank[0]).ok()?;
    Some((pose, input))
}

/// Keeps cases whose knee stays off full extension over the finite-difference stencil: there
/// the clinical angle π − |θ₂ − θ₁| has a kink and no derivative.
pub fn knee_off_full_extension(case: &Case, h: f64) -> bool {
    [-2.0 * h, -h, 0.0, h, 2.0 * h].iter().all(|&t| {
        pose_at(case, t).is_some_and(|(p, _)| wrap(p.angles[SHANK] - p.angles[THIGH]).abs() > 1e-3)
    })
}

/// Keeps cases that close, away from the ankle singularity, over the finite-difference stencil.
pub fn well_posed(case: &Case, h: f64) -> bool {
    [-2.0 * h, -h, 0.0, h, 2.0 * h].iter().all(|&t| {
        pose_at(case, t)
            .is_some_and(|(p, _)| wrap(p.angles[FOOT] - p.angles[SHANK]).sin().abs() > 0.1)
    })
}
