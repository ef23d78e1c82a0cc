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

/// The torques and energies at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DynamicsSample {
    /// (τ_hip, τ_crank) [N·m], positive counter-clockwise.
    pub torque_nm: [f64; 2],
    /// Kinetic energy T [J].
    pub kinetic_j: f64,
    /// Potential energy V = Σ m g y_COM, hip at y = 0 [J].
    pub potential_j: f64,
}

/// Inverse dynamics and energies for a closed pose whose segment motion `d` is known
/// (from [`segment_derivatives`] with the prescribed q̇ and q̈).
#[inline(always)]
pub fn inverse_dynamics(
    model: &DynamicModel,
    pose: &Pose,
    d: &SegmentDerivatives,
) -> DynamicsSample {
    // Written out per body rather than through the Jacobians: each segment angle k gets the
    // generalised force Qₖ = e⊥ₖ·Σᵢ rᵢₖ fᵢ + Iₖαₖ (fᵢ = mᵢ(aᵢ + g ŷ)), and τ = Sᵀ Q.
    let [a1, a2, _, _] = model.link.lengths;
    let [bt, bs, bf, bc] = model.bodies.0;
    let e = &pose.dirs;
    let n = e.map(perp);
    let w = d.rate;
    // per segment: velocity and acceleration of a unit arm along it
    let vel: [Vector2<f64>; 4] = std::array::from_fn(|k| n[k] * w[k]);
    let acc: [Vector2<f64>; 4] = std::array::from_fn(|k| n[k] * d.acc[k] - e[k] * (w[k] * w[k]));
    let v = [
        bt.com_m * vel[THIGH],
        a1 * vel[THIGH] + bs.com_m * vel[SHANK],
        a1 * vel[THIGH] + a2 * vel[SHANK] + bf.com_m * vel[FOOT],
        bc.com_m * vel[CRANK],
    ];
    let a = [
        bt.com_m * acc[THIGH],
        a1 * acc[THIGH] + bs.com_m * acc[SHANK],
        a1 * acc[THIGH] + a2 * acc[SHANK] + bf.com_m * acc[FOOT],
        bc.com_m * acc[CRANK],
    ];
    let g = Vector2::new(0.0, model.gravity);
    let f: [Vector2<f64>; 4] = std::array::from_fn(|i| model.bodies.0[i].mass_kg * (a[i] + g));
    let q = [
        n[THIGH].dot(&(bt.com_m * f[THIGH] + a1 * (f[SHANK] + f[FOOT])))
            + bt.inertia_kgm2 * d.acc[THIGH],
        n[SHANK].dot(&(bs.com_m * f[SHANK] + a2 * f[FOOT])) + bs.inertia_kgm2 * d.acc[SHANK],
        n[FOOT].dot(&(bf.com_m * f[FOOT])) + bf.inertia_kgm2 * d.acc[FOOT],
        n[CRANK].dot(&(bc.com_m * f[CRANK])) + bc.inertia_kgm2 * d.acc[CRANK],
    ];
    // τ = [Q₁, Q₄] + Gᵀ[Q₂, Q₃] with G = −[c₂ c₃]⁻¹[c₁ c₄] (cₖ = sₖaₖe⊥ₖ, s = +,+,+,−):
    // one transposed 2×2 solve [c₂ c₃]ᵀλ = [Q₂, Q₃], then τ = [Q₁ − c₁·λ, Q₄ − c₄·λ]
    let [_, _, a3, a4] = model.link.lengths;
    let (c1, c2, c3, c4) = (a1 * n[THIGH], a2 * n[SHANK], a3 * n[FOOT], -a4 * n[CRANK]);
    let inv_det = 1.0 / (c2.x * c3.y - c2.y * c3.x);
    let lam = Vector2::new(
        c3.y * q[SHANK] - c2.y * q[FOOT],
        c2.x * q[FOOT] - c3.x * q[SHANK],
    ) * inv_det;
    let torque_nm = [q[THIGH] - c1.dot(&lam), q[CRANK] - c4.dot(&lam)];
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

/// q̈ = M⁻¹(τ − h) at a state, closing the loop from q (so the closure cannot drift).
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

/// Settings of the forward-dynamics integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegratorSettings {
    /// Relative error tolerance per step; must be > 0. Default 1e-10.
    pub rtol: f64,
    /// Absolute error tolerance per step [rad, rad/s]; must be > 0. Default 1e-12.
    pub atol: f64,
    /// Largest step [s]; must be > 0. Default 0.01.
    pub max_step: f64,
    /// Smallest step before giving up [s]. Default 1e-12.
    pub min_step: f64,
}

impl Default for IntegratorSettings {
    fn default() -> Self {
        IntegratorSettings {
            rtol: 1e-10,
            atol: 1e-12,
            max_step: 0.01,
            min_step: 1e-12,
        }
    }
}

/// Why forward dynamics stopped early.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegrationFailure {
    /// The last accepted state.
    pub state: State,
    /// The closure failure that no step size could avoid (the motion left the closable set).
    pub closure: NoClosure,
}

/// Dormand–Prince 5(4) tableau: nodes c, stages a, 5th-order weights b, error weights b − b*.
const DP_C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
const DP_A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
const DP_E: [f64; 7] = [
    35.0 / 384.0 - 5179.0 / 57600.0,
    0.0,
    500.0 / 1113.0 - 7571.0 / 16695.0,
    125.0 / 192.0 - 393.0 / 640.0,
    -2187.0 / 6784.0 + 92097.0 / 339200.0,
    11.0 / 84.0 - 187.0 / 2100.0,
    -1.0 / 40.0,
];

/// Forward dynamics from `start` to `t_end` [s] with torques `torque(t, q, q̇)` [N·m], by the
/// adaptive Dormand–Prince 5(4) method (error per step below `atol + rtol·|y|`). The adaptive
/// step matters: near the ankle singularity M(q) is nearly singular and the motion is stiff.
/// The dependent angles are closed from q at every stage, so the loop stays closed to rounding
/// with no drift. Returns every accepted state, `start` first and the state at `t_end` last.
pub fn forward_dynamics(
    model: &DynamicModel,
    start: State,
    t_end: f64,
    settings: &IntegratorSettings,
    mut torque: impl FnMut(f64, [f64; 2], [f64; 2]) -> [f64; 2],
) -> Result<Vec<State>, IntegrationFailure> {
    let pack = |s: &State| [s.q[0], s.q[1], s.qd[0], s.qd[1]];
    let mut rhs = |t: f64, y: &[f64; 4]| -> Result<[f64; 4], NoClosure> {
        let (q, qd) = ([y[0], y[1]], [y[2], y[3]]);
        let a = acceleration(model, q, qd, torque(t, q, qd))?;
        Ok([y[2], y[3], a[0], a[1]])
    };
    debug_assert!(
        settings.rtol > 0.0
            && settings.atol > 0.0
            && settings.min_step > 0.0
            && settings.max_step > 0.0,
        "integrator tolerances and steps must be positive"
    );
    let mut out = vec![start];
    let (mut t, mut y) = (start.t, pack(&start));
    let mut h = settings.max_step.min(t_end - t).max(settings.min_step);
    let mut k0 = rhs(t, &y).map_err(|closure| IntegrationFailure {
        state: start,
        closure,
    })?;
    while t < t_end {
        h = h.min(t_end - t);
        let mut k = [[0.0; 4]; 7];
        k[0] = k0;
        let mut failed = None;
        for stage in 1..7 {
            let mut ys = y;
            for (i, v) in ys.iter_mut().enumerate() {
                *v += h * (0..stage).map(|j| DP_A[stage][j] * k[j][i]).sum::<f64>();
            }
            match rhs(t + DP_C[stage] * h, &ys) {
                Ok(v) => k[stage] = v,
                Err(e) => {
                    failed = Some(e);
                    break;
                }
            }
        }
        let last = *out.last().expect("start is in");
        let err = if failed.is_some() {
            f64::INFINITY
        } else {
            (0..4)
                .map(|i| {
                    let y5 = y[i] + h * (0..6).map(|j| DP_A[6][j] * k[j][i]).sum::<f64>();
                    let e = h * (0..7).map(|j| DP_E[j] * k[j][i]).sum::<f64>();
                    let r = e.abs() / (settings.atol + settings.rtol * y[i].abs().max(y5.abs()));
                    // a non-finite stage (singular M, a NaN torque) must not pass as error 0
                    if r.is_finite() {
                        r
                    } else {
                        f64::INFINITY
                    }
                })
                .fold(0.0, f64::max)
        };
        if err <= 1.0 {
            for (i, v) in y.iter_mut().enumerate() {
                *v += h * (0..6).map(|j| DP_A[6][j] * k[j][i]).sum::<f64>();
            }
            t = if t_end - (t + h) < 1e-12 * t_end.abs().max(1.0) {
                t_end
            } else {
                t + h
            };
            k0 = k[6]; // first-same-as-last
            out.push(State {
                t,
                q: [y[0], y[1]],
                qd: [y[2], y[3]],
            });
        }
        let grow = if err == 0.0 {
            5.0
        } else {
            (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
        };
        h = (h * grow).min(settings.max_step);
        if h < settings.min_step {
            let closure = failed.unwrap_or(NoClosure {
                knee_pedal_m: f64::NAN,
            });
            return Err(IntegrationFailure {
                state: last,
                closure,
            });
        }
    }
    Ok(out)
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
    fn cycle_torques_are_finite() {
        let model = DynamicModel::new(&Subject::reference(), &Device::reference());
        let cycle = CycleParams::default().build().unwrap();
        for s in simulate(&model.link, &cycle).unwrap() {
            let d = inverse_dynamics(&model, &s.pose, &s.segments);
            assert!(d.torque_nm.iter().all(|t| t.is_finite()));
        }
    }
}
