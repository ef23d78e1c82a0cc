//! Inverse dynamics along the article's cycle (n = 10°, T = 5 s, 50 steps): the hip and crank
//! torques τ = M(q)·q̈ + h(q, q̇) that make the reference leg follow the cycle, at each sample,
//! and the power balance τ·q̇ = d(T + V)/dt (DESIGN.md §4.3), the energy rate taken by a central
//! difference over ±1 µs.
//!
//! Run: `cargo run -p rehabplan-model --example torques`

use rehabplan_model::cycle::sample_at;
use rehabplan_model::dynamics::{inverse_dynamics, DynamicModel};
use rehabplan_model::kinematics::{CRANK, THIGH};
use rehabplan_model::{Cycle, CycleParams, Device, ModelError, Subject};

/// Time offset of the central difference of the energy [s].
const DT_S: f64 = 1e-6;

/// Total energy T + V along the cycle at time `t` [J].
fn energy_j(model: &DynamicModel, cycle: &Cycle, t: f64) -> f64 {
    let s = sample_at(&model.link, cycle, t).expect("the reference cycle closes");
    let d = inverse_dynamics(model, &s.pose, &s.segments);
    d.kinetic_j + d.potential_j
}

fn main() -> Result<(), ModelError> {
    let model = DynamicModel::new(&Subject::reference(), &Device::reference());
    let cycle = CycleParams::default().build()?; // n = 10°, T = 5 s, 50 steps
    println!("   t [s]  tau_hip [N m]  tau_crank [N m]  tau.qd [W]  d(T+V)/dt [W]");
    let (mut worst_w, mut scale_w) = (0.0_f64, 0.0_f64);
    for k in 0..=cycle.steps {
        let t = cycle.time(k);
        let s = sample_at(&model.link, &cycle, t).expect("the reference cycle closes");
        let d = inverse_dynamics(&model, &s.pose, &s.segments);
        let [hip, crank] = d.torque_nm;
        let power_w = hip * s.segments.rate[THIGH] + crank * s.segments.rate[CRANK];
        let rate_w = (energy_j(&model, &cycle, t + DT_S) - energy_j(&model, &cycle, t - DT_S))
            / (2.0 * DT_S);
        worst_w = worst_w.max((power_w - rate_w).abs());
        scale_w = scale_w.max(power_w.abs());
        println!("{t:>8.2} {hip:>14.3} {crank:>16.3} {power_w:>11.4} {rate_w:>14.4}");
    }
    // relative to the cycle's largest power, so that zero crossings do not inflate it
    println!(
        "power balance: largest |tau.qd - d(T+V)/dt| = {worst_w:.2e} W, {:.1e} of the peak power",
        worst_w / scale_w
    );
    Ok(())
}
