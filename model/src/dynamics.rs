//! Closed-chain Lagrange dynamics in the two independent coordinates q = (θ₁, φ).
//!
//! With the loop's velocity map ψ̇ = S(q)·q̇ (S = [[1, 0], G, [0, 1]], G from
//! [`velocity_map`]), every body's COM velocity is vᵢ = Jᵢ(q)·q̇ and its angular velocity
//! ωᵢ = Sᵢ·q̇. The constraint forces do no work along q̇, so Lagrange's equations reduce to
//!
//! M(q)·q̈ + h(q, q̇) = τ,   M = Σᵢ mᵢJᵢᵀJᵢ + IᵢSᵢᵀSᵢ,
//! τ = Σᵢ Jᵢᵀ·mᵢ(aᵢ + g·ŷ) + Sᵢᵀ·Iᵢαᵢ,
//!
//! where aᵢ and αᵢ are the exact COM and angular accelerations of the closed loop, and
//! h(q, q̇) = τ(q, q̇, q̈ = 0) holds the velocity-product and gravity terms. τ = (τ_hip, τ_crank)
//! are the torques at the hip on the thigh and at the crank axis on the crank, positive
//! counter-clockwise [N·m]. T = Σ ½(mᵢ|vᵢ|² + Iᵢωᵢ²), V = Σ mᵢ g yᵢ. The article's equations
//! (13)–(26) are not used: they add link lengths to angle rates and are dimensionally wrong.

use nalgebra::{Matrix2, Vector2};

use crate::bodies::{Bodies, GRAVITY_M_S2};
use crate::device::Device;
use crate::kinematics::{
    close_loop, segment_derivatives, velocity_map, InputMotion, Linkage, NoClosure, Pose,
    SegmentDerivatives, CRANK, FOOT, SHANK, THIGH,
};
use crate::subject::Subject;

/// The loop with its mass properties: everything the dynamics needs, immutable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicModel {
    /// Geometry and crank drive.
    pub link: Linkage,
    /// Thigh, shank, foot and crank mass properties.
    pub bodies: Bodies,
    /// Gravitational acceleration [m/s²], acting along −y.
    pub gravity: f64,
}

impl DynamicModel {
    /// The model of `subject` on `device` (bodies per [`Bodies::new`], g = 9.81 m/s²).
    pub fn new(subject: &Subject, device: &Device) -> DynamicModel {
        DynamicModel {
            link: Linkage::new(subject, device),
            bodies: Bodies::new(subject, device),
            gravity: GRAVITY_M_S2,
        }
    }

    /// Lever arms rᵢₖ: body i's COM is Σₖ rᵢₖ e(ψₖ) (+ C for the crank).
    fn arms(&self) -> [[f64; 4]; 4] {
        let [a1, a2, _, _] = self.link.lengths;
        let b = &self.bodies.0;
        [
            [b[THIGH].com_m, 0.0, 0.0, 0.0],
            [a1, b[SHANK].com_m, 0.0, 0.0],
            [a1, a2, b[FOOT].com_m, 0.0],
            [0.0, 0.0, 0.0, b[CRANK].com_m],
        ]
    }
}

#[inline]
fn perp(v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

/// S: segment rates per unit θ̇₁ (column 0) and per unit φ̇ (column 1).
#[inline(always)]
fn segment_map(model: &DynamicModel, pose: &Pose) -> [[f64; 2]; 4] {
    let g = velocity_map(&model.link, pose);
    [[1.0, 0.0], g[0], g[1], [0.0, 1.0]]
}

/// COM Jacobians Jᵢ (columns ∂vᵢ/∂θ̇₁, ∂vᵢ/∂φ̇) and the segment map S.
#[inline(always)]
fn jacobians(model: &DynamicModel, pose: &Pose) -> ([[Vector2<f64>; 2]; 4], [[f64; 2]; 4]) {
    let s = segment_map(model, pose);
    let r = model.arms();
    let mut j = [[Vector2::zeros(); 2]; 4];
    for (i, ji) in j.iter_mut().enumerate() {
        for (k, sk) in s.iter().enumerate() {
            if r[i][k] != 0.0 {
                let col = r[i][k] * perp(pose.dirs[k]);
                ji[0] += col * sk[0];
                ji[1] += col * sk[1];
            }
        }
    }
    (j, s)
}

/// The mass matrix M(q), symmetric positive definite away from the ankle singularity [kg·m²].
pub fn mass_matrix(model: &DynamicModel, pose: &Pose) -> Matrix2<f64> {
    let (j, s) = jacobians(model, pose);
    let mut m = Matrix2::zeros();
    for (i, body) in model.bodies.0.iter().enumerate() {
        for a in 0..2 {
            for b in 0..2 {
                m[(a, b)] +=
                    body.mass_kg * j[i][a].dot(&j[i][b]) + body.inertia_kgm2 * s[i][a] * s[i][b];
            }
        }
    }
    m
}

/// COM velocities and accelerations of the four bodies from the segment motion [m/s, m/s²].
#[inline(always)]
pub fn com_motion(
    model: &DynamicModel,
    pose: &Pose,
    d: &SegmentDerivatives,
) -> ([Vector2<f64>; 4], [Vector2<f64>; 4]) {
    let r = model.arms();
    let mut v = [Vector2::zeros(); 4];
    let mut a = [Vector2::zeros(); 4];
    for (i, arms) in r.iter().enumerate() {
        for (k, &arm) in arms.iter().enumerate() {
            if arm != 0.0 {
                let (e, n) = (pose.dirs[k], perp(pose.dirs[k]));
                v[i] += arm * d.rate[k] * n;
                a[i] += arm * (d.acc[k] * n - d.rate[k] * d.rate[k] * e);
            }
        }
    }
    (v, a)
}

/// The torques, their rates and the energies at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DynamicsSample {
    /// (τ_hip, τ_crank) [N·m], positive counter-clockwise.
    pub torque_nm: [f64; 2],
    /// (dτ_hip/dt, dτ_crank/dt) [N·m/s] along the motion, from the segments' jerks.
    pub torque_rate_nm_s: [f64; 2],
    /// Kinetic energy T [J].
    pub kinetic_j: f64,
    /// Potential energy V = Σ m g y_COM, hip at y = 0 [J].
    pub potential_j: f64,
}

/// Inverse dynamics, its time derivative and the energies for a closed pose whose segment
/// motion `d` is known (from [`segment_derivatives`] with the prescribed q̇, q̈ and q⃛).
#[inline(always)]
pub fn inverse_dynamics(
    model: &DynamicModel,
    pose: &Pose,
    d: &SegmentDerivatives,
) -> DynamicsSample {
    // Written out per body rather than through the Jacobians: each segment angle k gets the
    // generalised force Qₖ = e⊥ₖ·Rₖ + Iₖαₖ, Rₖ = Σᵢ rᵢₖ fᵢ (fᵢ = mᵢ(aᵢ + g ŷ)), and τ = Sᵀ Q.
    // The rates differentiate every line in t, with ėₖ = ωₖe⊥ₖ and ė⊥ₖ = −ωₖeₖ.
    let [a1, a2, a3, a4] = model.link.lengths;
    let [bt, bs, bf, bc] = model.bodies.0;
    let e = &pose.dirs;
    let n = e.map(perp);
    let (w, alpha, jerk) = (d.rate, d.acc, d.jerk);
    // per segment: velocity, acceleration and its rate of a unit arm along it
    let vel: [Vector2<f64>; 4] = std::array::from_fn(|k| n[k] * w[k]);
    let acc: [Vector2<f64>; 4] = std::array::from_fn(|k| n[k] * alpha[k] - e[k] * (w[k] * w[k]));
    let acc_rate: [Vector2<f64>; 4] = std::array::from_fn(|k| {
        n[k] * (jerk[k] - w[k] * w[k] * w[k]) - e[k] * (3.0 * w[k] * alpha[k])
    });
    // the same of each body's COM: its arms along the segments before it
    let com = |u: &[Vector2<f64>; 4]| {
        [
            bt.com_m * u[THIGH],
            a1 * u[THIGH] + bs.com_m * u[SHANK],
            a1 * u[THIGH] + a2 * u[SHANK] + bf.com_m * u[FOOT],
            bc.com_m * u[CRANK],
        ]
    };
    let (v, a, a_rate) = (com(&vel), com(&acc), com(&acc_rate));
    let g = Vector2::new(0.0, model.gravity);
    let mass = model.bodies.0.map(|b| b.mass_kg);
    let f: [Vector2<f64>; 4] = std::array::from_fn(|i| mass[i] * (a[i] + g));
    let f_rate: [Vector2<f64>; 4] = std::array::from_fn(|i| mass[i] * a_rate[i]);
    // Rₖ: the forces of the bodies that segment k carries, by their arms along it
    let resultant = |f: &[Vector2<f64>; 4]| {
        [
            bt.com_m * f[THIGH] + a1 * (f[SHANK] + f[FOOT]),
            bs.com_m * f[SHANK] + a2 * f[FOOT],
            bf.com_m * f[FOOT],
            bc.com_m * f[CRANK],
        ]
    };
    let (r, r_rate) = (resultant(&f), resultant(&f_rate));
    let inertia = model.bodies.0.map(|b| b.inertia_kgm2);
    let q: [f64; 4] = std::array::from_fn(|k| n[k].dot(&r[k]) + inertia[k] * alpha[k]);
    let q_rate: [f64; 4] = std::array::from_fn(|k| {
        n[k].dot(&r_rate[k]) - w[k] * e[k].dot(&r[k]) + inertia[k] * jerk[k]
    });
    // τ = [Q₁, Q₄] + Gᵀ[Q₂, Q₃] with G = −[c₂ c₃]⁻¹[c₁ c₄] (cₖ = sₖaₖe⊥ₖ, s = +,+,+,−):
    // one transposed 2×2 solve [c₂ c₃]ᵀλ = [Q₂, Q₃], then τ = [Q₁ − c₁·λ, Q₄ − c₄·λ]; in t,
    // [c₂ c₃]ᵀλ̇ = [Q̇₂ − ċ₂·λ, Q̇₃ − ċ₃·λ] and τ̇ = [Q̇₁ − ċ₁·λ − c₁·λ̇, Q̇₄ − ċ₄·λ − c₄·λ̇]
    let signed = [a1, a2, a3, -a4];
    let c: [Vector2<f64>; 4] = std::array::from_fn(|k| signed[k] * n[k]);
    let c_rate: [Vector2<f64>; 4] = std::array::from_fn(|k| -(signed[k] * w[k]) * e[k]);
    let (c2, c3) = (c[SHANK], c[FOOT]);
    let inv_det = 1.0 / (c2.x * c3.y - c2.y * c3.x);
    let solve =
        |b2: f64, b3: f64| Vector2::new(c3.y * b2 - c2.y * b3, c2.x * b3 - c3.x * b2) * inv_det;
    let lam = solve(q[SHANK], q[FOOT]);
    let lam_rate = solve(
        q_rate[SHANK] - c_rate[SHANK].dot(&lam),
        q_rate[FOOT] - c_rate[FOOT].dot(&lam),
    );
    let torque_nm = [q[THIGH] - c[THIGH].dot(&lam), q[CRANK] - c[CRANK].dot(&lam)];
    let rate = |k: usize| q_rate[k] - c_rate[k].dot(&lam) - c[k].dot(&lam_rate);
    let torque_rate_nm_s = [rate(THIGH), rate(CRANK)];
    let mut kinetic_j = 0.0;
    for (i, body) in model.bodies.0.iter().enumerate() {
        kinetic_j += 0.5 * (body.mass_kg * v[i].norm_squared() + body.inertia_kgm2 * w[i] * w[i]);
    }
    let y = [
        bt.com_m * e[THIGH].y,
        a1 * e[THIGH].y + bs.com_m * e[SHANK].y,
        a1 * e[THIGH].y + a2 * e[SHANK].y + bf.com_m * e[FOOT].y,
        model.link.crank_axis.y + bc.com_m * e[CRANK].y,
    ];
    let potential_j = (0..4)
        .map(|i| model.bodies.0[i].mass_kg * model.gravity * y[i])
        .sum();
    DynamicsSample {
        torque_nm,
        torque_rate_nm_s,
        kinetic_j,
        potential_j,
    }
}

/// h(q, q̇): the velocity-product and gravity terms, τ at q̈ = 0 [N·m].
pub fn bias(model: &DynamicModel, pose: &Pose, qd: [f64; 2]) -> [f64; 2] {
    let input = InputMotion {
        thigh: [pose.angles[THIGH], qd[0], 0.0, 0.0],
        crank: [pose.angles[CRANK], qd[1], 0.0, 0.0],
    };
    let d = segment_derivatives(&model.link, pose, &input);
    inverse_dynamics(model, pose, &d).torque_nm
}

/// State of the two independent coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Time [s].
    pub t: f64,
    /// (θ₁, φ) [rad].
    pub q: [f64; 2],
    /// (θ̇₁, φ̇) [rad/s].
    pub qd: [f64; 2],
}

/// q̈ = M⁻¹(τ − h) [rad/s²] at q [rad], q̇ [rad/s] under τ [N·m], closing the loop from q (so
/// the closure cannot drift); the error when q does not close.
pub fn acceleration(
    model: &DynamicModel,
    q: [f64; 2],
    qd: [f64; 2],
    tau: [f64; 2],
) -> Result<[f64; 2], NoClosure> {
    let pose = close_loop(&model.link, q[0], q[1])?;
    let m = mass_matrix(model, &pose);
    let h = bias(model, &pose, qd);
    let rhs = Vector2::new(tau[0] - h[0], tau[1] - h[1]);
    let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    Ok([
        (m[(1, 1)] * rhs.x - m[(0, 1)] * rhs.y) / det,
        (m[(0, 0)] * rhs.y - m[(1, 0)] * rhs.x) / det,
    ])
}

/// Total energy T + V at a state [J].
pub fn energy(model: &DynamicModel, state: &State) -> Result<f64, NoClosure> {
    let pose = close_loop(&model.link, state.q[0], state.q[1])?;
    let input = InputMotion {
        thigh: [state.q[0], state.qd[0], 0.0, 0.0],
        crank: [state.q[1], state.qd[1], 0.0, 0.0],
    };
    let d = segment_derivatives(&model.link, &pose, &input);
    let e = inverse_dynamics(model, &pose, &d);
    Ok(e.kinetic_j + e.potential_j)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cycle::{simulate, CycleParams};

    #[test]
    fn static_hip_torque_balances_gravity_of_a_hanging_leg() {
        // thigh horizontal at rest: the hip and crank torques hold the leg's weight; their
        // virtual work along any q̇ equals the change of potential energy
        let model = DynamicModel::new(&Subject::reference(), &Device::reference());
        let pose = close_loop(&model.link, 0.0, 1.0).unwrap();
        let tau = bias(&model, &pose, [0.0, 0.0]);
        let h = 1e-6;
        let v = |q0: f64, q1: f64| {
            energy(
                &model,
                &State {
                    t: 0.0,
                    q: [q0, q1],
                    qd: [0.0, 0.0],
                },
            )
            .unwrap()
        };
        let dv0 = (v(h, 1.0) - v(-h, 1.0)) / (2.0 * h);
        let dv1 = (v(0.0, 1.0 + h) - v(0.0, 1.0 - h)) / (2.0 * h);
        assert!(
            (tau[0] - dv0).abs() < 1e-6 * dv0.abs().max(1.0),
            "{} vs {dv0}",
            tau[0]
        );
        assert!(
            (tau[1] - dv1).abs() < 1e-6 * dv1.abs().max(1.0),
            "{} vs {dv1}",
            tau[1]
        );
    }

    #[test]
    fn torque_rates_are_the_torques_derivative_in_time() {
        // against a fourth-order central difference of τ(t) along the cycle (truncation
        // ~(ωh)⁴, rounding ~ε|τ|/h: both far below the tolerance)
        use crate::cycle::sample_at;
        let model = DynamicModel::new(&Subject::reference(), &Device::reference());
        for params in [
            CycleParams::default(),
            CycleParams {
                n_deg: 12.0,
                period_s: 2.0,
                ..CycleParams::default()
            },
        ] {
            let cycle = params.build().unwrap();
            let at = |t: f64| {
                let s = sample_at(&model.link, &cycle, t).unwrap();
                inverse_dynamics(&model, &s.pose, &s.segments)
            };
            let h = 1e-4 * cycle.period_s;
            for k in 0..40 {
                let t = cycle.period_s * (k as f64 + 0.37) / 40.0;
                let rate = at(t).torque_rate_nm_s;
                let tau = |j: f64| at(t + j * h).torque_nm;
                let scale = (0..200)
                    .map(|m| at(cycle.period_s * m as f64 / 200.0).torque_rate_nm_s)
                    .fold(0.0f64, |acc, r| acc.max(r[0].abs()).max(r[1].abs()));
                for i in 0..2 {
                    let fd = (tau(-2.0)[i] - 8.0 * tau(-1.0)[i] + 8.0 * tau(1.0)[i] - tau(2.0)[i])
                        / (12.0 * h);
                    assert!(
                        (rate[i] - fd).abs() < 1e-8 * scale,
                        "τ{i} at t = {t}: {} vs {fd} (scale {scale})",
                        rate[i]
                    );
                }
            }
        }
    }

    #[test]
    fn cycle_torques_are_finite() {
        let model = DynamicModel::new(&Subject::reference(), &Device::reference());
        let cycle = CycleParams::default().build().unwrap();
        for s in simulate(&model.link, &cycle).unwrap() {
            let d = inverse_dynamics(&model, &s.pose, &s.segments);
            assert!(d.torque_nm.iter().all(|t| t.is_finite()));
        }
    }
}
