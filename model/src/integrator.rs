//! Forward dynamics: integrating M(q)·q̈ = τ − h(q, q̇) in time.
//!
//! The state y = (θ₁, φ, θ̇₁, φ̇) follows ẏ = (q̇, M⁻¹(τ(t, q, q̇) − h(q, q̇))) (see
//! [`crate::dynamics::acceleration`]), integrated by the adaptive Dormand–Prince 5(4) method:
//! each step is kept when its embedded error estimate e satisfies
//! maxᵢ |eᵢ| / (atol + rtol·|yᵢ|) ≤ 1, and the next step is h·clamp(0.9·err^(−1/5), 0.2, 5).
//! The adaptive step matters: near the ankle singularity M(q) is nearly singular and the motion
//! is stiff. The dependent angles are closed from q at every stage, so the loop stays closed to
//! rounding with no drift.

use std::fmt;

use crate::dynamics::{acceleration, DynamicModel, State};
use crate::error::{check_positive, ModelError, Result};
use crate::kinematics::NoClosure;

/// Settings of the forward-dynamics integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegratorSettings {
    /// Relative error tolerance per step; must be in (0, 1]. Default 1e-10.
    pub rtol: f64,
    /// Absolute error tolerance per step [rad, rad/s]; must be in (0, 1]. Default 1e-12.
    pub atol: f64,
    /// Largest step [s]; must be in (0, 600]. Default 0.01.
    pub max_step: f64,
    /// Smallest step before giving up [s]; must be in (0, `max_step`]. Default 1e-12.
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

impl IntegratorSettings {
    /// Checks every field against the range its doc gives.
    pub fn validate(&self) -> Result<()> {
        check_positive("rtol", self.rtol, 1.0)?;
        check_positive("atol", self.atol, 1.0)?;
        // the period cap of a cycle: a longer step could never be taken
        check_positive("max_step", self.max_step, 600.0)?;
        if !(self.min_step.is_finite() && self.min_step > 0.0 && self.min_step <= self.max_step) {
            return Err(ModelError::OutOfRange {
                field: "min_step",
                value: self.min_step,
                allowed: format!(
                    "must be a finite number in (0, max_step = {}]",
                    self.max_step
                ),
            });
        }
        Ok(())
    }
}

/// Why forward dynamics stopped before the end time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegrationFailure {
    /// The last accepted state.
    pub state: State,
    /// The closure failure that no step size could avoid (the motion left the closable set);
    /// `None` when the steps fell below `min_step` for accuracy alone (e.g. a non-finite torque).
    pub closure: Option<NoClosure>,
}

impl fmt::Display for IntegrationFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "forward dynamics stopped at t = {} s: ", self.state.t)?;
        match self.closure {
            Some(c) => write!(
                f,
                "the loop cannot close (knee-pedal distance {:.1} mm)",
                c.knee_pedal_m * 1000.0
            ),
            None => write!(f, "no step above min_step meets the tolerances"),
        }
    }
}

/// Dormand–Prince 5(4) tableau: nodes c, stages a, 5th-order weights b (the last row of a),
/// error weights b − b*.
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

/// The packed state y = (θ₁, φ, θ̇₁, φ̇).
type Y = [f64; 4];

/// The seven stage derivatives of one step from (t, y) with step h, k₀ given (first same as
/// last); the closure failure of the first stage that does not close.
fn stages(
    rhs: &mut impl FnMut(f64, &Y) -> std::result::Result<Y, NoClosure>,
    t: f64,
    y: &Y,
    h: f64,
    k0: Y,
) -> std::result::Result<[Y; 7], NoClosure> {
    let mut k = [[0.0; 4]; 7];
    k[0] = k0;
    for stage in 1..7 {
        let mut ys = *y;
        for (i, v) in ys.iter_mut().enumerate() {
            *v += h * (0..stage).map(|j| DP_A[stage][j] * k[j][i]).sum::<f64>();
        }
        k[stage] = rhs(t + DP_C[stage] * h, &ys)?;
    }
    Ok(k)
}

/// The 5th-order solution after the step.
fn advance(y: &Y, h: f64, k: &[Y; 7]) -> Y {
    std::array::from_fn(|i| y[i] + h * (0..6).map(|j| DP_A[6][j] * k[j][i]).sum::<f64>())
}

/// The step's error relative to the tolerances (≤ 1 accepts it).
fn error_ratio(settings: &IntegratorSettings, y: &Y, y5: &Y, h: f64, k: &[Y; 7]) -> f64 {
    (0..4)
        .map(|i| {
            let e = h * (0..7).map(|j| DP_E[j] * k[j][i]).sum::<f64>();
            let r = e.abs() / (settings.atol + settings.rtol * y[i].abs().max(y5[i].abs()));
            // a non-finite stage (singular M, a NaN torque) must not pass as error 0
            if r.is_finite() {
                r
            } else {
                f64::INFINITY
            }
        })
        .fold(0.0, f64::max)
}

/// Checks the integration interval: `t_end` finite and not before `start.t`, `start` finite.
fn check_interval(start: &State, t_end: f64) -> Result<()> {
    let finite = |field, v: &[f64]| match v.iter().find(|x| !x.is_finite()) {
        Some(&value) => Err(ModelError::OutOfRange {
            field,
            value,
            allowed: "must be finite".to_string(),
        }),
        None => Ok(()),
    };
    finite("start.t", &[start.t])?;
    finite("start.q", &start.q)?;
    finite("start.qd", &start.qd)?;
    if !(t_end.is_finite() && t_end >= start.t) {
        return Err(ModelError::OutOfRange {
            field: "t_end",
            value: t_end,
            allowed: format!("must be a finite time not before start.t = {}", start.t),
        });
    }
    Ok(())
}

/// Forward dynamics from `start` to `t_end` [s] with torques `torque(t, q, q̇)` [N·m] (q [rad],
/// q̇ [rad/s]), by the adaptive Dormand–Prince 5(4) method (module doc). Returns every accepted
/// state, `start` first and the state at `t_end` last.
///
/// Errors: `settings`, `start` or `t_end` out of range ([`ModelError::OutOfRange`]); the motion
/// leaving the closable set or no step above `min_step` meeting the tolerances
/// ([`ModelError::Integration`], with the last accepted state).
pub fn forward_dynamics(
    model: &DynamicModel,
    start: State,
    t_end: f64,
    settings: &IntegratorSettings,
    mut torque: impl FnMut(f64, [f64; 2], [f64; 2]) -> [f64; 2],
) -> Result<Vec<State>> {
    settings.validate()?;
    check_interval(&start, t_end)?;
    let mut rhs = |t: f64, y: &Y| -> std::result::Result<Y, NoClosure> {
        let (q, qd) = ([y[0], y[1]], [y[2], y[3]]);
        let a = acceleration(model, q, qd, torque(t, q, qd))?;
        Ok([y[2], y[3], a[0], a[1]])
    };
    let stopped = |state: State, closure: Option<NoClosure>| {
        ModelError::Integration(IntegrationFailure { state, closure })
    };
    let mut out = vec![start];
    let (mut t, mut y) = (start.t, [start.q[0], start.q[1], start.qd[0], start.qd[1]]);
    let mut h = settings.max_step.min(t_end - t).max(settings.min_step);
    let mut k0 = rhs(t, &y).map_err(|c| stopped(start, Some(c)))?;
    while t < t_end {
        h = h.min(t_end - t);
        let step = stages(&mut rhs, t, &y, h, k0);
        let err = match &step {
            Ok(k) => error_ratio(settings, &y, &advance(&y, h, k), h, k),
            Err(_) => f64::INFINITY,
        };
        let last = *out.last().expect("start is in");
        if let (Ok(k), true) = (&step, err <= 1.0) {
            y = advance(&y, h, k);
            // land exactly on t_end rather than a rounding short of it
            t = if t_end - (t + h) < 1e-12 * t_end.abs().max(1.0) {
                t_end
            } else {
                t + h
            };
            k0 = k[6]; // first same as last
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
            return Err(stopped(last, step.err()));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Device, Subject};

    fn message(s: IntegratorSettings) -> String {
        s.validate().unwrap_err().to_string()
    }

    #[test]
    fn defaults_are_valid() {
        let d = IntegratorSettings::default();
        assert_eq!(d.validate(), Ok(()));
        assert_eq!(
            (d.rtol, d.atol, d.max_step, d.min_step),
            (1e-10, 1e-12, 0.01, 1e-12)
        );
    }

    #[test]
    fn each_bad_setting_is_refused_by_name() {
        let d = IntegratorSettings::default();
        assert_eq!(
            message(IntegratorSettings { rtol: 0.0, ..d }),
            "rtol = 0 is not allowed: must be a finite number in (0, 1]"
        );
        assert_eq!(
            message(IntegratorSettings {
                atol: f64::NAN,
                ..d
            }),
            "atol = NaN is not allowed: must be a finite number in (0, 1]"
        );
        assert_eq!(
            message(IntegratorSettings {
                max_step: -1.0,
                ..d
            }),
            "max_step = -1 is not allowed: must be a finite number in (0, 600]"
        );
        assert_eq!(
            message(IntegratorSettings { min_step: 0.1, ..d }),
            "min_step = 0.1 is not allowed: must be a finite number in (0, max_step = 0.01]"
        );
    }

    #[test]
    fn forward_dynamics_checks_its_inputs_first() {
        let model = DynamicModel::new(&Subject::reference(), &Device::reference());
        let start = State {
            t: 0.0,
            q: [0.0, 1.0],
            qd: [0.0, 0.0],
        };
        let free = |_, _, _| [0.0, 0.0];
        let bad = IntegratorSettings {
            rtol: 2.0,
            ..IntegratorSettings::default()
        };
        let e = forward_dynamics(&model, start, 1.0, &bad, free).unwrap_err();
        assert_eq!(
            e.to_string(),
            "rtol = 2 is not allowed: must be a finite number in (0, 1]"
        );
        let ok = IntegratorSettings::default();
        let e = forward_dynamics(&model, start, -1.0, &ok, free).unwrap_err();
        assert_eq!(
            e.to_string(),
            "t_end = -1 is not allowed: must be a finite time not before start.t = 0"
        );
        let nan = State {
            qd: [0.0, f64::NAN],
            ..start
        };
        let e = forward_dynamics(&model, nan, 1.0, &ok, free).unwrap_err();
        assert_eq!(
            e.to_string(),
            "start.qd = NaN is not allowed: must be finite"
        );
    }

    #[test]
    fn a_motion_that_leaves_the_closable_set_stops_with_its_last_state() {
        // a large constant crank torque spins the crank until the loop cannot close
        let model = DynamicModel::new(&Subject::reference(), &Device::reference());
        let start = State {
            t: 0.0,
            q: [0.0, 1.0],
            qd: [0.0, 0.0],
        };
        let settings = IntegratorSettings::default();
        let e = forward_dynamics(&model, start, 5.0, &settings, |_, _, _| [500.0, 0.0]);
        match e {
            Err(ModelError::Integration(f)) => {
                assert!(f.state.t > 0.0 && f.state.t < 5.0, "{f:?}");
                assert!(f
                    .to_string()
                    .starts_with("forward dynamics stopped at t = "));
            }
            other => panic!("expected a stop, got {:?}", other.map(|t| t.len())),
        }
    }
}
