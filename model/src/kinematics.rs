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
    let [a1, a2, a3, a4] = link.lengths;
    let knee = a1 * e1;
    let pedal = link.crank_axis + a4 * e4;
    let kp = pedal - knee;
    let l2 = kp.norm_squared();
    let (lo, hi) = link.closable_interval();
    if !(lo * lo..=hi * hi).contains(&l2) || l2 == 0.0 {
        return Err(NoClosure {
            knee_pedal_m: l2.sqrt(),
        });
    }
    // circle(K, a2) ∩ circle(P, a3): the ankle sits a fraction xr of the way along K→P and yr
    // across it (both relative to |K − P|, so no square root of l² is needed)
    let inv_l2 = 1.0 / l2;
    let xr = 0.5 * (l2 + a2 * a2 - a3 * a3) * inv_l2;
    let yr = (a2 * a2 * inv_l2 - xr * xr).max(0.0).sqrt();
    let side = match link.branch {
        Branch::KneeUp => -1.0,
        Branch::KneeDown => 1.0,
    };
    let across = side * yr * perp(kp);
    let to_ankle = xr * kp + across;
    let ankle = knee + to_ankle;
    let e2 = to_ankle * (1.0 / a2);
    let e3 = (kp - to_ankle) * (1.0 / a3);
    Ok(Pose {
        angles: [thigh, e2.y.atan2(e2.x), e3.y.atan2(e3.x), crank],
        dirs: [e1, e2, e3, e4],
        knee,
        ankle,
        pedal,
    })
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

    #[test]
    fn wrap_is_in_half_open_interval() {
        assert!((wrap(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap(-0.5) + 0.5).abs() < 1e-15);
    }
}
