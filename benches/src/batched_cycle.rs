//! `rehabplan_model::cycle::simulate_into` with the loop closed four points at a time by
//! `kinematics::close_loops`: what `model/src/cycle.rs` would do with the batched closure,
//! kept here (out of the model) so its speed can be measured until the cycle adopts it.
//! It mirrors `simulate_into` step by step: the same points, (sin ωt, cos ωt) by rotation
//! re-anchored every 16 points, the crank direction turned from e(φ₀).

use nalgebra::Vector2;
use rehabplan_model::cycle::{Cycle, Sample};
use rehabplan_model::kinematics::{
    close_loops, joint_motion, segment_derivatives, unit, InputMotion, Linkage, LoopInput, Pose,
};
use std::f64::consts::TAU;

/// `simulate_into`'s re-anchoring period.
const RE_ANCHOR: usize = 16;

/// Points closed together.
const BATCH: usize = 4;

/// Simulates the N + 1 points of the cycle into `out`; the error is the first point that does
/// not close.
pub fn simulate_batched_into(
    link: &Linkage,
    cycle: &Cycle,
    out: &mut Vec<Sample>,
) -> Result<(), usize> {
    out.resize(cycle.steps + 1, Sample::default());
    let e_phase = unit(link.crank_phase);
    let (w, n) = (TAU / cycle.period_s, cycle.amplitude_rad);
    let wc = link.crank_sign * w;
    let (sd, cd) = (TAU / cycle.steps as f64).sin_cos();
    let (mut s, mut c) = (0.0, 1.0);
    let mut motions = [InputMotion::default(); BATCH];
    let mut inputs = [LoopInput::default(); BATCH];
    let mut poses = [Pose::default(); BATCH];
    for (b, chunk) in out.chunks_mut(BATCH).enumerate() {
        for (l, slot) in chunk.iter_mut().enumerate() {
            let k = b * BATCH + l;
            if k % RE_ANCHOR == 0 {
                (s, c) = (TAU * k as f64 / cycle.steps as f64).sin_cos();
            }
            let t = cycle.time(k);
            motions[l] = InputMotion {
                thigh: [n * s, n * w * c, -n * w * w * s, -n * w * w * w * c],
                crank: [link.crank_phase + wc * t, wc, 0.0, 0.0],
            };
            let sc = link.crank_sign * s;
            inputs[l] = LoopInput {
                thigh: motions[l].thigh[0],
                crank: motions[l].crank[0],
                e_crank: Vector2::new(
                    e_phase.x * c - e_phase.y * sc,
                    e_phase.y * c + e_phase.x * sc,
                ),
            };
            slot.t_s = t;
            (s, c) = (s * cd + c * sd, c * cd - s * sd);
        }
        let m = chunk.len();
        close_loops(link, &inputs[..m], &mut poses[..m]).map_err(|(l, _)| b * BATCH + l)?;
        for (l, slot) in chunk.iter_mut().enumerate() {
            slot.pose = poses[l];
            slot.segments = segment_derivatives(link, &slot.pose, &motions[l]);
            slot.joints = joint_motion(&slot.pose, &slot.segments);
        }
    }
    Ok(())
}

/// Largest |batched − scalar| over the samples of two simulations of the same cycle: of the
/// joint angles [rad], and of their rates, accelerations and jerks relative to each one's
/// largest magnitude over the cycle.
pub fn largest_difference(batched: &[Sample], scalar: &[Sample]) -> (f64, f64) {
    assert_eq!(batched.len(), scalar.len());
    let (mut angle, mut derivative) = (0.0f64, 0.0f64);
    let scale = |f: fn(&Sample, usize) -> f64, j| {
        scalar
            .iter()
            .map(|s| f(s, j).abs())
            .fold(f64::MIN_POSITIVE, f64::max)
    };
    type Field = fn(&Sample, usize) -> f64;
    let fields: [Field; 3] = [
        |s, j| s.joints.rate[j],
        |s, j| s.joints.acc[j],
        |s, j| s.joints.jerk[j],
    ];
    for j in 0..3 {
        for (b, s) in batched.iter().zip(scalar) {
            angle = angle.max((b.joints.angle[j] - s.joints.angle[j]).abs());
        }
        for f in fields {
            let sc = scale(f, j);
            for (b, s) in batched.iter().zip(scalar) {
                derivative = derivative.max((f(b, j) - f(s, j)).abs() / sc);
            }
        }
    }
    (angle, derivative)
}
