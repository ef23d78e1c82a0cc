//! The closed five-bar loop hip–thigh–shank–foot–crank–frame and its analytic derivatives.
//!
//! Absolute segment angles from +x: thigh θ₁, shank ψ₂, foot ψ₃ and crank φ. The loop closes
//! when the pedal joint reached through the leg equals the one on the crank:
//!
//! F(θ₁, ψ₂, ψ₃, φ) = a₁e(θ₁) + a₂e(ψ₂) + a₃e(ψ₃) − a₄e(φ) − C = 0,   e(x) = (cos x, sin x).
//!
//! Grübler: 4 moving links, 5 revolute joints → 2 degrees of freedom; the inputs are θ₁ and φ.
//! ψ₂, ψ₃ follow in closed form (circle–circle intersection). Differentiating F once, twice and
//! three times gives linear 2×2 systems for the rates, accelerations and jerks of the shank and
//! the foot, all with the same matrix [a₂e⊥(ψ₂)  a₃e⊥(ψ₃)], whose determinant a₂a₃·sin(ψ₃ − ψ₂)
//! vanishes when shank and foot are collinear (the ankle singularity).

use nalgebra::Vector2;

use crate::device::Device;
use crate::lanes::{self, Lane, LANES, X4};
use crate::subject::Subject;

/// Index of the thigh in per-segment arrays.
pub const THIGH: usize = 0;
/// Index of the shank in per-segment arrays.
pub const SHANK: usize = 1;
/// Index of the foot link in per-segment arrays.
pub const FOOT: usize = 2;
/// Index of the crank in per-segment arrays.
pub const CRANK: usize = 3;

/// Which of the two closures of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Branch {
    /// The ankle lies clockwise of the knee→pedal line: (P−K) × (A−K) < 0 (DESIGN.md §3).
    #[default]
    KneeUp,
    /// The mirror closure: (P−K) × (A−K) > 0.
    KneeDown,
}

/// The geometry of the loop in SI units: the four link lengths, the crank axis and its drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linkage {
    /// Link lengths thigh a₁, shank a₂, foot a₃, crank a₄ [m].
    pub lengths: [f64; 4],
    /// Crank axis C = (d, h) relative to the hip [m].
    pub crank_axis: Vector2<f64>,
    /// Crank angle at t = 0 [rad].
    pub crank_phase: f64,
    /// +1 counter-clockwise, −1 clockwise.
    pub crank_sign: f64,
    /// Which closure.
    pub branch: Branch,
}

impl Linkage {
    /// The loop a subject forms with a device (knee-up branch).
    pub fn new(subject: &Subject, device: &Device) -> Linkage {
        Linkage {
            lengths: [
                subject.thigh_m,
                subject.shank_m,
                subject.foot_m,
                device.crank_m,
            ],
            crank_axis: Vector2::new(device.distance_m, device.crank_height_m),
            crank_phase: device.crank_phase_rad,
            crank_sign: device.direction.sign(),
            branch: Branch::KneeUp,
        }
    }

    /// The interval the knee–pedal distance must lie in for the loop to close [m].
    pub fn closable_interval(&self) -> (f64, f64) {
        let [_, a2, a3, _] = self.lengths;
        ((a2 - a3).abs(), a2 + a3)
    }
}

/// Unit vector at angle `x`.
#[inline]
pub fn unit(x: f64) -> Vector2<f64> {
    let (s, c) = x.sin_cos();
    Vector2::new(c, s)
}

#[inline]
fn perp(v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

#[inline]
fn cross(a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

/// A closed configuration of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// Absolute angles of thigh, shank, foot and crank from +x [rad].
    pub angles: [f64; 4],
    /// Unit vectors along thigh, shank, foot and crank (cached e(angle)).
    pub dirs: [Vector2<f64>; 4],
    /// Knee K [m].
    pub knee: Vector2<f64>,
    /// Ankle A [m].
    pub ankle: Vector2<f64>,
    /// Pedal joint P on the crank, C + a₄e(φ) [m].
    pub pedal: Vector2<f64>,
}

impl Pose {
    /// |P_leg − P_crank|: how far the leg's pedal joint is from the crank's [m].
    pub fn closure_residual(&self, link: &Linkage) -> f64 {
        (self.ankle + link.lengths[FOOT] * self.dirs[FOOT] - self.pedal).norm()
    }
}

/// The loop does not close: the knee–pedal distance [m] is outside the closable interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoClosure {
    /// |K − P| [m].
    pub knee_pedal_m: f64,
}

/// Closes the loop for thigh angle `thigh` and crank angle `crank` [rad] on `link.branch`.
pub fn close_loop(link: &Linkage, thigh: f64, crank: f64) -> Result<Pose, NoClosure> {
    close_loop_with(link, thigh, unit(thigh), crank, unit(crank))
}

/// [`close_loop`] with the unit vectors e(θ₁) and e(φ) already known (saves two sin/cos).
#[inline(always)]
pub fn close_loop_with(
    link: &Linkage,
    thigh: f64,
    e1: Vector2<f64>,
    crank: f64,
    e4: Vector2<f64>,
) -> Result<Pose, NoClosure> {
    close_loop_angled(link, thigh, e1, crank, e4, true)
}

/// [`close_loop_with`], the shank's and the foot's angles NaN unless `angles` (their
/// directions are in `dirs` either way): two `atan2` fewer for a caller that reads neither
/// them nor the knee's and the ankle's joint motion.
#[inline(always)]
pub(crate) fn close_loop_angled(
    link: &Linkage,
    thigh: f64,
    e1: Vector2<f64>,
    crank: f64,
    e4: Vector2<f64>,
    angles: bool,
) -> Result<Pose, NoClosure> {
    let (knee, pedal, kp, l2) = knee_pedal(link, V::from(e1), V::from(e4));
    if !closes(link, l2) {
        return Err(NoClosure {
            knee_pedal_m: l2.sqrt(),
        });
    }
    let (ankle, e2, e3) = ankle(link, knee, kp, l2);
    let (shank, foot) = if angles {
        (e2.y.atan2(e2.x), e3.y.atan2(e3.x))
    } else {
        (f64::NAN, f64::NAN)
    };
    Ok(Pose {
        angles: [thigh, shank, foot, crank],
        dirs: [e1, e2.into(), e3.into(), e4],
        knee: knee.into(),
        ankle: ankle.into(),
        pedal: pedal.into(),
    })
}

/// A plane vector of one point (`f64`) or of four (`X4`: their xs and ys), so that the
/// closure's geometry is written once for [`close_loop_with`] and [`close_loops`].
#[derive(Clone, Copy)]
struct V<T> {
    x: T,
    y: T,
}

impl From<Vector2<f64>> for V<f64> {
    #[inline(always)]
    fn from(v: Vector2<f64>) -> Self {
        V { x: v.x, y: v.y }
    }
}

impl From<V<f64>> for Vector2<f64> {
    #[inline(always)]
    fn from(v: V<f64>) -> Self {
        Vector2::new(v.x, v.y)
    }
}

impl V<X4> {
    /// Point `l` of the four.
    #[inline(always)]
    fn lane(&self, l: usize) -> Vector2<f64> {
        Vector2::new(self.x.as_array_ref()[l], self.y.as_array_ref()[l])
    }
}

/// The knee K = a₁e(θ₁), the pedal joint P = C + a₄e(φ), K→P and |K→P|².
#[inline(always)]
fn knee_pedal<T: Lane>(link: &Linkage, e1: V<T>, e4: V<T>) -> (V<T>, V<T>, V<T>, T) {
    let [a1, _, _, a4] = link.lengths.map(T::splat);
    let knee = V {
        x: a1 * e1.x,
        y: a1 * e1.y,
    };
    let pedal = V {
        x: T::splat(link.crank_axis.x) + a4 * e4.x,
        y: T::splat(link.crank_axis.y) + a4 * e4.y,
    };
    let kp = V {
        x: pedal.x - knee.x,
        y: pedal.y - knee.y,
    };
    (knee, pedal, kp, kp.x * kp.x + kp.y * kp.y)
}

/// Whether a knee–pedal distance² [m²] lets the loop close.
#[inline(always)]
fn closes(link: &Linkage, l2: f64) -> bool {
    let (lo, hi) = link.closable_interval();
    (lo * lo..=hi * hi).contains(&l2) && l2 != 0.0
}

/// circle(K, a₂) ∩ circle(P, a₃) on `link.branch`, given K, K→P and a closing |K→P|²: the
/// ankle and the shank and foot directions e(ψ₂), e(ψ₃).
#[inline(always)]
fn ankle<T: Lane>(link: &Linkage, knee: V<T>, kp: V<T>, l2: T) -> (V<T>, V<T>, V<T>) {
    let [_, a2, a3, _] = link.lengths;
    // the ankle sits a fraction xr of the way along K→P and yr across it (both relative to
    // |K − P|, so no square root of l² is needed)
    let inv_l2 = T::splat(1.0) / l2;
    let xr = T::splat(0.5) * (l2 + T::splat(a2 * a2) - T::splat(a3 * a3)) * inv_l2;
    let yr = (T::splat(a2 * a2) * inv_l2 - xr * xr)
        .max(T::splat(0.0))
        .sqrt();
    let side = match link.branch {
        Branch::KneeUp => -1.0,
        Branch::KneeDown => 1.0,
    };
    let across = T::splat(side) * yr;
    let to_ankle = V {
        x: xr * kp.x + across * -kp.y,
        y: xr * kp.y + across * kp.x,
    };
    let ankle = V {
        x: knee.x + to_ankle.x,
        y: knee.y + to_ankle.y,
    };
    let (inv_a2, inv_a3) = (T::splat(1.0 / a2), T::splat(1.0 / a3));
    let e2 = V {
        x: to_ankle.x * inv_a2,
        y: to_ankle.y * inv_a2,
    };
    let e3 = V {
        x: (kp.x - to_ankle.x) * inv_a3,
        y: (kp.y - to_ankle.y) * inv_a3,
    };
    (ankle, e2, e3)
}

/// What closes the loop at one point: thigh angle θ₁ and crank angle φ [rad], and e(φ).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoopInput {
    /// θ₁ [rad].
    pub thigh: f64,
    /// φ [rad].
    pub crank: f64,
    /// e(φ), the crank's unit vector.
    pub e_crank: Vector2<f64>,
}

/// Whether the loop closes at `input`: [`close_loops`]' verdict there (the same arithmetic,
/// without closing it).
pub fn closes_at(link: &Linkage, input: &LoopInput) -> bool {
    let e1 = unit(input.thigh);
    let (_, _, _, l2) = knee_pedal(link, V::from(e1), V::from(input.e_crank));
    closes(link, l2)
}

/// [`close_loop_with`] at each input into the matching slot of `out`, with e(θ₁) computed from
/// θ₁: four points at a time on four-lane arithmetic, the last `len % 4` one by one through
/// the scalar path.
///
/// Everything but the shank and foot angles equals the scalar path's bit for bit (the same
/// correctly rounded operations in the same order). Those two come from a four-lane atan2
/// that is not correctly rounded: within a few ulp of the scalar ones (see `lanes`). On a
/// failure the error carries the index of the first input that does not close, and `out` is
/// unspecified.
///
/// # Panics
/// If `inputs` and `out` differ in length.
pub fn close_loops(
    link: &Linkage,
    inputs: &[LoopInput],
    out: &mut [Pose],
) -> Result<(), (usize, NoClosure)> {
    assert_eq!(inputs.len(), out.len(), "one pose per input");
    let batched = inputs.len() - inputs.len() % LANES;
    let (head, tail) = inputs.split_at(batched);
    let (head_out, tail_out) = out.split_at_mut(batched);
    for (b, (inp, poses)) in head
        .chunks_exact(LANES)
        .zip(head_out.chunks_exact_mut(LANES))
        .enumerate()
    {
        close_four(link, inp, poses).map_err(|(l, e)| (b * LANES + l, e))?;
    }
    for (k, (inp, pose)) in tail.iter().zip(tail_out).enumerate() {
        *pose = close_loop_with(link, inp.thigh, unit(inp.thigh), inp.crank, inp.e_crank)
            .map_err(|e| (batched + k, e))?;
    }
    Ok(())
}

/// [`close_loops`] for exactly [`LANES`] inputs; the error carries the lane.
#[inline(always)]
fn close_four(
    link: &Linkage,
    inp: &[LoopInput],
    poses: &mut [Pose],
) -> Result<(), (usize, NoClosure)> {
    // std's sin/cos, not wide's: e(θ₁) then equals the scalar path's bit for bit, and so does
    // everything but the two atan2 (wide's would save little, and its few-ulp differences
    // grow near the ankle's singular poses)
    let e1s: [Vector2<f64>; LANES] = std::array::from_fn(|l| unit(inp[l].thigh));
    let e1 = V {
        x: lanes::gather(|l| e1s[l].x),
        y: lanes::gather(|l| e1s[l].y),
    };
    let e4 = V {
        x: lanes::gather(|l| inp[l].e_crank.x),
        y: lanes::gather(|l| inp[l].e_crank.y),
    };
    let (knee, pedal, kp, l2) = knee_pedal(link, e1, e4);
    let l2s = l2.to_array();
    if let Some(l) = (0..LANES).find(|&l| !closes(link, l2s[l])) {
        return Err((
            l,
            NoClosure {
                knee_pedal_m: l2s[l].sqrt(),
            },
        ));
    }
    let (ankle, e2, e3) = ankle(link, knee, kp, l2);
    let (psi2, psi3) = (lanes::atan2(e2.y, e2.x), lanes::atan2(e3.y, e3.x));
    for (l, pose) in poses.iter_mut().enumerate() {
        *pose = Pose {
            angles: [
                inp[l].thigh,
                psi2.as_array_ref()[l],
                psi3.as_array_ref()[l],
                inp[l].crank,
            ],
            dirs: [e1s[l], e2.lane(l), e3.lane(l), inp[l].e_crank],
            knee: knee.lane(l),
            ankle: ankle.lane(l),
            pedal: pedal.lane(l),
        };
    }
    Ok(())
}

/// Time derivatives of the four segment angles (index with [`THIGH`] … [`CRANK`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SegmentDerivatives {
    /// Angular velocities [rad/s].
    pub rate: [f64; 4],
    /// Angular accelerations [rad/s²].
    pub acc: [f64; 4],
    /// Angular jerks [rad/s³].
    pub jerk: [f64; 4],
}

/// The two input motions: value, rate, acceleration and jerk of θ₁ and of φ.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InputMotion {
    /// θ₁ and its first three derivatives [rad, rad/s, rad/s², rad/s³].
    pub thigh: [f64; 4],
    /// φ and its first three derivatives [rad, rad/s, rad/s², rad/s³].
    pub crank: [f64; 4],
}

/// Signed closure columns sᵢaᵢ: +a₁, +a₂, +a₃, −a₄.
#[inline]
fn signed_lengths(link: &Linkage) -> [f64; 4] {
    let [a1, a2, a3, a4] = link.lengths;
    [a1, a2, a3, -a4]
}

/// Solves c₂x₂ + c₃x₃ = b for the shank and foot unknowns (cᵢ = sᵢaᵢe⊥(ψᵢ)) by Cramer's
/// rule, the 2×2 closure matrix [c₂ c₃] factored once per pose.
struct DependentSolver {
    c2: Vector2<f64>,
    c3: Vector2<f64>,
    inv_det: f64,
}

impl DependentSolver {
    #[inline]
    fn new(sa: &[f64; 4], pose: &Pose) -> Self {
        let c2 = sa[SHANK] * perp(pose.dirs[SHANK]);
        let c3 = sa[FOOT] * perp(pose.dirs[FOOT]);
        DependentSolver {
            c2,
            c3,
            inv_det: 1.0 / cross(c2, c3),
        }
    }

    #[inline]
    fn solve(&self, b: Vector2<f64>) -> (f64, f64) {
        (
            cross(b, self.c3) * self.inv_det,
            cross(self.c2, b) * self.inv_det,
        )
    }
}

/// The velocity map of the loop: [ψ̇₂, ψ̇₃]ᵀ = G·[θ̇₁, φ̇]ᵀ. Returns G row-major.
pub fn velocity_map(link: &Linkage, pose: &Pose) -> [[f64; 2]; 2] {
    let sa = signed_lengths(link);
    let c1 = sa[THIGH] * perp(pose.dirs[THIGH]);
    let c4 = sa[CRANK] * perp(pose.dirs[CRANK]);
    let solver = DependentSolver::new(&sa, pose);
    let (g11, g21) = solver.solve(-c1);
    let (g12, g22) = solver.solve(-c4);
    [[g11, g12], [g21, g22]]
}

/// Rates, accelerations and jerks of all four segments from the input motion, analytically.
#[inline(always)]
pub fn segment_derivatives(link: &Linkage, pose: &Pose, input: &InputMotion) -> SegmentDerivatives {
    let sa = signed_lengths(link);
    let e = &pose.dirs;
    let solver = DependentSolver::new(&sa, pose);
    let c1 = sa[THIGH] * perp(e[THIGH]);
    let c4 = sa[CRANK] * perp(e[CRANK]);
    let mut d = SegmentDerivatives::default();
    for (idx, motion) in [(THIGH, &input.thigh), (CRANK, &input.crank)] {
        d.rate[idx] = motion[1];
        d.acc[idx] = motion[2];
        d.jerk[idx] = motion[3];
    }
    // level 1: Σ cᵢωᵢ = 0
    (d.rate[SHANK], d.rate[FOOT]) = solver.solve(-(c1 * d.rate[THIGH] + c4 * d.rate[CRANK]));
    let w = d.rate;
    // level 2: Σ cᵢαᵢ = Σ sᵢaᵢe(ψᵢ)ωᵢ²
    let mut b2 = -(c1 * d.acc[THIGH] + c4 * d.acc[CRANK]);
    for i in 0..4 {
        b2 += (sa[i] * w[i] * w[i]) * e[i];
    }
    (d.acc[SHANK], d.acc[FOOT]) = solver.solve(b2);
    let a = d.acc;
    // level 3: Σ cᵢjᵢ = Σ sᵢaᵢ[e⊥(ψᵢ)ωᵢ³ + 3e(ψᵢ)ωᵢαᵢ]
    let mut b3 = -(c1 * d.jerk[THIGH] + c4 * d.jerk[CRANK]);
    for i in 0..4 {
        b3 += (sa[i] * w[i] * w[i] * w[i]) * perp(e[i]) + (3.0 * sa[i] * w[i] * a[i]) * e[i];
    }
    (d.jerk[SHANK], d.jerk[FOOT]) = solver.solve(b3);
    d
}

/// Wraps an angle to (−π, π].
#[inline]
pub fn wrap(x: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    // fast path: differences of two angles in (−π, π] lie in (−2π, 2π)
    if x > -PI && x <= PI {
        return x;
    }
    if x > PI && x <= PI + TAU {
        return x - TAU;
    }
    if x <= -PI && x > -PI - TAU {
        return x + TAU;
    }
    let y = x.rem_euclid(TAU);
    if y > std::f64::consts::PI {
        y - std::f64::consts::TAU
    } else {
        y
    }
}

/// Clinical joint angles (DESIGN.md §3) and their first two derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointMotion {
    /// Hip, knee, ankle angle [rad]: hip = 90° + θ₁; knee and ankle interior (180° = straight).
    pub angle: [f64; 3],
    /// Their rates [rad/s].
    pub rate: [f64; 3],
    /// Their accelerations [rad/s²].
    pub acc: [f64; 3],
    /// Their jerks [rad/s³].
    pub jerk: [f64; 3],
}

/// Index of the hip in per-joint arrays.
pub const HIP: usize = 0;
/// Index of the knee in per-joint arrays.
pub const KNEE: usize = 1;
/// Index of the ankle in per-joint arrays.
pub const ANKLE: usize = 2;

/// Clinical joint angles from the segment angles and their derivatives.
///
/// An interior angle between segments i and j is π − |wrap(ψⱼ − ψᵢ)|; its derivatives are
/// −sign(wrap(ψⱼ − ψᵢ))·(derivative of ψⱼ − ψᵢ), valid away from 0° and 180°.
#[inline(always)]
pub fn joint_motion(pose: &Pose, d: &SegmentDerivatives) -> JointMotion {
    let mut j = JointMotion {
        angle: [std::f64::consts::FRAC_PI_2 + pose.angles[THIGH], 0.0, 0.0],
        rate: [d.rate[THIGH], 0.0, 0.0],
        acc: [d.acc[THIGH], 0.0, 0.0],
        jerk: [d.jerk[THIGH], 0.0, 0.0],
    };
    for (joint, (i, k)) in [(KNEE, (THIGH, SHANK)), (ANKLE, (SHANK, FOOT))] {
        let rel = wrap(pose.angles[k] - pose.angles[i]);
        let s = -rel.signum();
        j.angle[joint] = std::f64::consts::PI - rel.abs();
        j.rate[joint] = s * (d.rate[k] - d.rate[i]);
        j.acc[joint] = s * (d.acc[k] - d.acc[i]);
        j.jerk[joint] = s * (d.jerk[k] - d.jerk[i]);
    }
    j
}

/// The ankle's distance from its singular poses: min(ankle, 180° − ankle) [rad].
pub fn singularity_margin(joints: &JointMotion) -> f64 {
    let a = joints.angle[ANKLE];
    a.min(std::f64::consts::PI - a)
}

/// A leg configuration found by inverse kinematics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegConfiguration {
    /// Absolute angles of thigh, shank and foot from +x [rad].
    pub angles: [f64; 3],
    /// D-H joint angles: thigh from +x, knee and ankle relative [rad].
    pub dh_angles: [f64; 3],
}

/// Inverse kinematics of the open leg: the pedal joint at `pedal` [m] with the foot link at
/// absolute angle `foot_angle` [rad]. Returns both closures of hip–knee–ankle, knee above the
/// hip→ankle line first; `None` for a closure the leg cannot reach.
pub fn inverse_kinematics(
    lengths: [f64; 3],
    pedal: Vector2<f64>,
    foot_angle: f64,
) -> [Option<LegConfiguration>; 2] {
    let [a1, a2, a3] = lengths;
    let ankle = pedal - a3 * unit(foot_angle);
    let r = ankle.norm();
    if r > a1 + a2 || r < (a1 - a2).abs() || r == 0.0 {
        return [None, None];
    }
    // angle at the hip between H→A and H→K (law of cosines)
    let beta = ((a1 * a1 + r * r - a2 * a2) / (2.0 * a1 * r))
        .clamp(-1.0, 1.0)
        .acos();
    let base = ankle.y.atan2(ankle.x);
    [1.0, -1.0].map(|s| {
        let thigh = base + s * beta;
        let k = a1 * unit(thigh);
        let shank = (ankle.y - k.y).atan2(ankle.x - k.x);
        Some(LegConfiguration {
            angles: [thigh, shank, foot_angle],
            dh_angles: [thigh, wrap(shank - thigh), wrap(foot_angle - shank)],
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dh::forward_points;
    use proptest::prelude::*;

    fn reference() -> Linkage {
        Linkage::new(&Subject::reference(), &Device::reference())
    }

    #[test]
    fn closure_is_exact_and_on_the_chosen_branch() {
        let link = reference();
        let pose = close_loop(&link, 0.05, 1.0).unwrap();
        assert!(pose.closure_residual(&link) < 1e-12);
        let side = cross(pose.pedal - pose.knee, pose.ankle - pose.knee);
        assert!(side < 0.0);
        let down = Linkage {
            branch: Branch::KneeDown,
            ..link
        };
        let pose = close_loop(&down, 0.05, 1.0).unwrap();
        assert!(cross(pose.pedal - pose.knee, pose.ankle - pose.knee) > 0.0);
    }

    #[test]
    fn far_crank_does_not_close() {
        let link = Linkage {
            crank_axis: Vector2::new(2.0, 0.0),
            ..reference()
        };
        let err = close_loop(&link, 0.0, 0.0).unwrap_err();
        assert!((err.knee_pedal_m - (2.131 - 0.48)).abs() < 1e-12);
    }

    #[test]
    fn inverse_then_forward_is_identity() {
        let l = [0.48, 0.393, 0.131];
        let p = Vector2::new(0.55, -0.35);
        for cfg in inverse_kinematics(l, p, -0.3).into_iter().flatten() {
            let pts = forward_points(l, cfg.dh_angles);
            assert!((pts[2] - p).norm() < 1e-12);
        }
    }

    /// Allowed difference of the four-lane atan2 from std's [ulp] (measured: 2; see `lanes`).
    const LANE_ULPS: f64 = 4.0;

    /// The scalar pose at `inp`.
    fn scalar(link: &Linkage, inp: &LoopInput) -> Result<Pose, NoClosure> {
        close_loop_with(link, inp.thigh, unit(inp.thigh), inp.crank, inp.e_crank)
    }

    fn input(thigh: f64, crank: f64) -> LoopInput {
        LoopInput {
            thigh,
            crank,
            e_crank: unit(crank),
        }
    }

    /// The batched pose equals the scalar one but for the shank and foot angles, which are
    /// within LANE_ULPS of theirs; returns the largest angle difference [rad].
    fn assert_agrees(b: &Pose, s: &Pose) -> f64 {
        let mut same = *b;
        let mut worst = 0.0f64;
        for i in [SHANK, FOOT] {
            let d = (b.angles[i] - s.angles[i]).abs();
            let ulp = f64::EPSILON * s.angles[i].abs().max(f64::MIN_POSITIVE);
            assert!(
                d <= LANE_ULPS * ulp,
                "segment {i}: {} vs {}",
                b.angles[i],
                s.angles[i]
            );
            worst = worst.max(d);
            same.angles[i] = s.angles[i];
        }
        assert_eq!(&same, s);
        worst
    }

    fn random_linkage() -> impl Strategy<Value = Linkage> {
        (
            (0.35..0.60f64, 0.30..0.50f64, 0.08..0.20f64, 0.08..0.20f64),
            (0.35..0.90f64, -0.60..0.05f64, any::<bool>()),
        )
            .prop_map(|((a1, a2, a3, a4), (d, h, up))| Linkage {
                lengths: [a1, a2, a3, a4],
                crank_axis: Vector2::new(d, h),
                crank_phase: 0.0,
                crank_sign: 1.0,
                branch: if up { Branch::KneeUp } else { Branch::KneeDown },
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

        /// Up to 13 points that close: three full batches and every length of tail.
        #[test]
        fn batched_closure_agrees_with_the_scalar_one(
            link in random_linkage(),
            points in prop::collection::vec((-1.2..1.2f64, -3.2..3.2f64), 1..14),
        ) {
            let inputs: Vec<LoopInput> = points
                .iter()
                .map(|&(t, c)| input(t, c))
                .filter(|inp| scalar(&link, inp).is_ok())
                .collect();
            prop_assume!(!inputs.is_empty());
            let mut out = vec![Pose::default(); inputs.len()];
            close_loops(&link, &inputs, &mut out).unwrap();
            for (inp, b) in inputs.iter().zip(&out) {
                assert_agrees(b, &scalar(&link, inp).unwrap());
            }
        }
    }

    #[test]
    fn batched_closure_reports_the_first_point_that_does_not_close() {
        let link = reference();
        for (len, bad) in [
            (4, vec![2]),
            (10, vec![6, 2]),
            (10, vec![9]),
            (7, vec![5, 6]),
        ] {
            // points of a cycle that closes, some thighs then turned back to 3 rad, which puts
            // the knee behind the hip, out of the pedal's reach
            let cycle = crate::CycleParams {
                samples: len,
                ..Default::default()
            }
            .build()
            .unwrap();
            let mut inputs: Vec<LoopInput> = (0..len)
                .map(|k| {
                    let q = cycle.input(&link, cycle.time(k));
                    input(q.thigh[0], q.crank[0])
                })
                .collect();
            assert!(inputs.iter().all(|i| scalar(&link, i).is_ok()));
            for &k in &bad {
                inputs[k].thigh = 3.0;
                assert!(scalar(&link, &inputs[k]).is_err());
            }
            let mut out = vec![Pose::default(); len];
            let (at, _) = close_loops(&link, &inputs, &mut out).unwrap_err();
            assert_eq!(at, *bad.iter().min().unwrap());
        }
    }

    /// The deviation that matters: the clinical knee and ankle angles over the cycles a plan
    /// explores (the reference subject, amplitudes up to the 45° the model accepts, the whole
    /// seat travel at 1 cm), near the ankle's singular poses too: a few ulp of π (measured:
    /// 4.4e-16 rad on the segment angles, 8.9e-16 on the joint angles), far below the 1e-13
    /// the model is validated to.
    #[test]
    fn batched_joint_angles_on_cycles_stay_within_a_few_ulps() {
        let subject = Subject::reference();
        let (mut worst_segment, mut worst_joint) = (0.0f64, 0.0f64);
        for d_mm in (400..=900).step_by(10) {
            let device = Device::reference().at_distance(d_mm as f64 / 1e3);
            let link = Linkage::new(&subject, &device);
            for n_deg in [3.0f64, 7.0, 20.0, 45.0] {
                let inputs: Vec<LoopInput> = (0..=200)
                    .map(|k| {
                        let wt = std::f64::consts::TAU * k as f64 / 200.0;
                        input(n_deg.to_radians() * wt.sin(), link.crank_phase + wt)
                    })
                    .filter(|inp| scalar(&link, inp).is_ok())
                    .collect();
                let mut out = vec![Pose::default(); inputs.len()];
                close_loops(&link, &inputs, &mut out).unwrap();
                for (inp, b) in inputs.iter().zip(&out) {
                    let s = scalar(&link, inp).unwrap();
                    worst_segment = worst_segment.max(assert_agrees(b, &s));
                    let none = SegmentDerivatives::default();
                    let (jb, js) = (joint_motion(b, &none), joint_motion(&s, &none));
                    for j in [KNEE, ANKLE] {
                        worst_joint = worst_joint.max((jb.angle[j] - js.angle[j]).abs());
                    }
                }
            }
        }
        eprintln!(
            "batched − scalar: shank/foot {worst_segment:e} rad, knee/ankle {worst_joint:e} rad"
        );
        assert!(worst_joint <= 2.0 * LANE_ULPS * f64::EPSILON * std::f64::consts::PI);
    }

    #[test]
    fn wrap_is_in_half_open_interval() {
        assert!((wrap(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap(-0.5) + 0.5).abs() < 1e-15);
    }
}
