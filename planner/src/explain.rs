//! Why a plan is what it is: binding limits in words, with what relaxing them would do, and
//! the limit that makes a request infeasible.

use rehabplan_model::smoothness::{CycleAnalysis, CLINICAL_N_CAP_DEG};

use rehabplan_fits::{EffectSource, Feature, Joint, PatientFeatures};

use crate::error::Result;
use crate::plan::{plan_core, violations, PlanStatus};
use crate::problem::{Evaluation, Problem};
use crate::request::PlanRequest;
use crate::sqp::{Box2, SqpSettings};

/// A binding limit at the plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Binding {
    /// Stable name of the limit.
    pub constraint: String,
    /// Its multiplier: how much the objective F would fall per unit the limit is relaxed
    /// (from the QP at the plan, linearised).
    pub multiplier: f64,
    /// The explanation a therapist reads.
    pub explanation: String,
}

/// Cautions about a setting's numbers that a therapist should read with them: a patient
/// outside the cohort the error model learnt from, a predicted error below 0.
pub fn warnings(req: &PlanRequest, e: &Evaluation) -> Vec<String> {
    let mut out = Vec::new();
    let model = &req.params.model;
    let s = &req.subject;
    let patient = PatientFeatures {
        height_cm: s.height_m * 100.0,
        weight_kg: s.weight_kg,
        n: e.x[0],
        distance_mm: e.x[1],
    };
    // only the features whose effect the data taught: the others are the prior's anyway
    for (f, name, unit) in [
        (Feature::HeightCm, "height", "cm"),
        (Feature::WeightKg, "weight", "kg"),
        (Feature::Bmi, "BMI", "kg/m2"),
    ] {
        let learnt = [Joint::Hip, Joint::Knee]
            .iter()
            .any(|&j| model.effect_source(j, f) == EffectSource::Data);
        let (Some((lo, hi)), true) = (model.cohort_range(f), learnt) else {
            continue;
        };
        let v = patient.value(f);
        if v < lo || v > hi {
            out.push(format!(
                "{name} {v:.1} {unit} is outside the cohort's {lo:.1}-{hi:.1} {unit} ({} rows): the predicted errors extrapolate the fit",
                model.rows()
            ));
        }
    }
    for (joint, p) in ["hip", "knee"].iter().zip(&e.predicted) {
        if p.mean_pct < 0.0 {
            out.push(format!(
                "the predicted {joint} error is below 0 % ({:.2} %): the linear error model extrapolates here; read it as 'small', not as a value",
                p.mean_pct
            ));
        }
    }
    out
}

/// Every caution about a plan: [`warnings`] at its setting and the planner's own.
pub fn plan_warnings(req: &PlanRequest, p: &crate::Plan) -> Vec<String> {
    let mut out = warnings(req, &p.evaluation);
    out.extend(p.warnings.iter().cloned());
    out
}

/// (what, unit) of a limit's name.
pub fn describe(name: &str) -> (&'static str, &'static str) {
    match name {
        "thigh_vel_dps" => ("the thigh's peak angular velocity", "deg/s"),
        "shank_vel_dps" => ("the shank's peak angular velocity", "deg/s"),
        "foot_vel_dps" => ("the foot's peak angular velocity", "deg/s"),
        "thigh_acc_dps2" => ("the thigh's peak angular acceleration", "deg/s2"),
        "shank_acc_dps2" => ("the shank's peak angular acceleration", "deg/s2"),
        "foot_acc_dps2" => ("the foot's peak angular acceleration", "deg/s2"),
        "thigh_jerk_dps3" => ("the thigh's peak angular jerk", "deg/s3"),
        "shank_jerk_dps3" => ("the shank's peak angular jerk", "deg/s3"),
        "foot_jerk_dps3" => ("the foot's peak angular jerk", "deg/s3"),
        "hip_torque_nm" => ("the peak hip torque", "N m"),
        "crank_torque_nm" => ("the peak crank torque", "N m"),
        "singularity_margin_deg" => (
            "the ankle's distance from its straight (singular) pose",
            "deg",
        ),
        "closure_margin_mm" => ("the closure margin of the leg-crank loop", "mm"),
        "knee_min_deg" => ("the knee flexion limit (smallest knee angle)", "deg"),
        "knee_max_deg" => ("the knee extension limit (largest knee angle)", "deg"),
        "ankle_rom_deg" => ("the ankle's range of motion", "deg"),
        "n_max" => ("the largest hip swing amplitude n", "deg"),
        "n_min" => ("the smallest hip swing amplitude n", "deg"),
        "distance_max_mm" => ("the far end of the seat travel", "mm"),
        "distance_min_mm" => ("the near end of the seat travel", "mm"),
        _ => ("a limit", ""),
    }
}

/// A number for a sentence: one decimal from 10 up, three significant figures below.
fn short(v: f64) -> String {
    if v.abs() >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.3}")
    }
}

/// Points a change of the predicted errors, in words.
fn change_words(dh: f64, dk: f64) -> String {
    let one = |joint: &str, v: f64| {
        if v.abs() < 0.005 {
            format!("leave the predicted {joint} error unchanged (within 0.01 points)")
        } else if v < 0.0 {
            format!("lower the predicted {joint} error by {:.2} points", -v)
        } else {
            format!("raise the predicted {joint} error by {:.2} points", v)
        }
    };
    format!("{} and {}", one("knee", dk), one("hip", dh))
}

/// The request and box with one limit relaxed by one of its units; `None` if it cannot be.
fn relaxed(req: &PlanRequest, bx: &Box2, name: &str) -> Option<(PlanRequest, Box2)> {
    let mut p = req.params.clone();
    let mut b = *bx;
    let s = &mut p.smoothness;
    let seg = |n: &str| {
        ["thigh", "shank", "foot"]
            .iter()
            .position(|s| n.starts_with(s))
    };
    match name {
        n if n.ends_with("_vel_dps") => *s.segment_vel_dps[seg(n)?].as_mut()? += 1.0,
        n if n.ends_with("_acc_dps2") => *s.segment_acc_dps2[seg(n)?].as_mut()? += 1.0,
        n if n.ends_with("_jerk_dps3") => *s.segment_jerk_dps3[seg(n)?].as_mut()? += 1.0,
        "hip_torque_nm" => *s.hip_torque_nm.as_mut()? += 1.0,
        "crank_torque_nm" => *s.crank_torque_nm.as_mut()? += 1.0,
        "singularity_margin_deg" => {
            s.singularity_margin_deg = (s.singularity_margin_deg - 1.0).max(0.0)
        }
        "closure_margin_mm" => p.closure_margin_mm = (p.closure_margin_mm - 1.0).max(0.0),
        "knee_min_deg" => p.rom.knee_min_deg = (p.rom.knee_min_deg - 1.0).max(0.0),
        "knee_max_deg" => p.rom.knee_max_deg = (p.rom.knee_max_deg + 1.0).min(180.0),
        "ankle_rom_deg" => *p.rom.ankle_excursion_deg.as_mut()? += 1.0,
        "n_max" if b.1[0] < CLINICAL_N_CAP_DEG => {
            b.1[0] = (b.1[0] + 1.0).min(CLINICAL_N_CAP_DEG);
            p.n_max = b.1[0];
        }
        "n_min" => {
            b.0[0] = (b.0[0] - 1.0).max(0.5);
            p.n_min = b.0[0];
        }
        "distance_max_mm" => {
            b.1[1] += 1.0;
            p.distance_mm.1 = b.1[1];
        }
        "distance_min_mm" => {
            b.0[1] -= 1.0;
            p.distance_mm.0 = b.0[1];
        }
        _ => return None,
    }
    Some((p.build().ok()?, b))
}

/// The binding limits at a feasible plan, each explained by re-planning with it relaxed by one
/// unit. `multipliers` are the SQP's (constraints in order, then n_lo, n_hi, d_lo, d_hi).
pub fn binding_constraints(
    req: &PlanRequest,
    eval: &Evaluation,
    multipliers: &[f64],
    bx: &Box2,
    settings: &SqpSettings,
) -> Result<Vec<Binding>> {
    let m = eval.constraints.len();
    let mut active: Vec<(String, f64, f64)> = Vec::new(); // name, multiplier, limit
    for (j, c) in eval.constraints.iter().enumerate() {
        let lam = multipliers.get(j).copied().unwrap_or(0.0);
        if c.g().abs() <= 1e-3 * c.scale() && lam > 1e-6 {
            active.push((c.name.to_string(), lam, c.limit));
        }
    }
    let [n, d] = eval.x;
    let bound_rows = [
        ("n_min", (n - bx.0[0]).abs(), bx.0[0]),
        ("n_max", (n - bx.1[0]).abs(), bx.1[0]),
        ("distance_min_mm", (d - bx.0[1]).abs(), bx.0[1]),
        ("distance_max_mm", (d - bx.1[1]).abs(), bx.1[1]),
    ];
    for (k, (name, gap, limit)) in bound_rows.into_iter().enumerate() {
        let lam = multipliers.get(m + k).copied().unwrap_or(0.0);
        if gap <= 1e-6 * limit.abs().max(1.0) && lam > 1e-6 {
            active.push((name.to_string(), lam, limit));
        }
    }
    let mut out = Vec::new();
    for (name, lam, limit) in active {
        let (what, unit) = describe(&name);
        let explanation = if name == "n_max" && bx.1[0] >= CLINICAL_N_CAP_DEG {
            format!(
                "n sits at the clinical cap of {CLINICAL_N_CAP_DEG} deg, which no plan may exceed; each degree above it would lower the objective by about {lam:.3} (linearised)"
            )
        } else {
            match relaxed(req, bx, &name) {
                Some((r, b)) => {
                    let again = plan_core(&r, &b, settings, false, Some(eval.x))?;
                    if matches!(again.status, PlanStatus::Solved | PlanStatus::NotConverged) {
                        let dh =
                            again.evaluation.predicted[0].mean_pct - eval.predicted[0].mean_pct;
                        let dk =
                            again.evaluation.predicted[1].mean_pct - eval.predicted[1].mean_pct;
                        let df = eval.objective() - again.evaluation.objective();
                        format!(
                            "{what} binds at {limit} {unit}; relaxing it by 1 {unit} would {} (objective {:.3} lower)",
                            change_words(dh, dk),
                            df
                        )
                    } else {
                        format!("{what} binds at {limit} {unit}")
                    }
                }
                None => format!("{what} binds at {limit} {unit}"),
            }
        };
        out.push(Binding {
            constraint: name,
            multiplier: lam,
            explanation,
        });
    }
    Ok(out)
}

/// Why no setting in the box works, and the nearest one that would, in words.
pub fn infeasibility(
    problem: &Problem,
    grid: &[Evaluation],
    best: &Evaluation,
    bx: &Box2,
    scratch: &mut CycleAnalysis,
) -> PlanStatus {
    let ((n0, d0), (n1, d1)) = ((bx.0[0], bx.0[1]), (bx.1[0], bx.1[1]));
    let setting = format!("n in [{n0:.1}, {n1:.1}] deg and distance in [{d0:.0}, {d1:.0}] mm");
    let nearest = nearest_feasible(problem, bx, scratch);
    let nearest_words = match nearest {
        Some([n, d]) => {
            format!("; the nearest setting that works is n = {n:.1} deg, distance {d:.0} mm")
        }
        None => format!(
            "; no setting with n <= {CLINICAL_N_CAP_DEG} deg and distance in [200, 1200] mm works"
        ),
    };
    // the scan's points and the SQP's least-violating end
    let closing: Vec<&Evaluation> = grid
        .iter()
        .chain(std::iter::once(best))
        .filter(|e| e.closes())
        .collect();
    if closing.is_empty() {
        return PlanStatus::Infeasible {
            limit: "closure_margin_mm".to_string(),
            sentence: format!(
                "the leg and the crank cannot form a closed loop for this patient at any {setting}{nearest_words}"
            ),
            nearest,
        };
    }
    // the limit whose best value over the box is furthest past it
    let m = closing[0].constraints.len();
    let mut worst: Option<(usize, f64, &Evaluation)> = None;
    for j in 0..m {
        let best = closing
            .iter()
            .min_by(|a, b| a.constraints[j].g().total_cmp(&b.constraints[j].g()))
            .expect("non-empty");
        let g = best.constraints[j].g() / best.constraints[j].scale();
        if g > 0.0 && worst.is_none_or(|(_, w, _)| g > w) {
            worst = Some((j, g, best));
        }
    }
    match worst {
        Some((j, _, e)) => {
            let c = &e.constraints[j];
            let (what, unit) = describe(c.name);
            let bound = if c.upper { "at most" } else { "at least" };
            PlanStatus::Infeasible {
                limit: c.name.to_string(),
                sentence: format!(
                    "no setting with {setting} keeps {what} {bound} {} {unit}: the best reaches {} {unit} (n = {:.1} deg, distance {:.0} mm){nearest_words}",
                    short(c.limit),
                    short(c.value),
                    e.x[0],
                    e.x[1]
                ),
                nearest,
            }
        }
        None => {
            let least = closing
                .iter()
                .min_by(|a, b| a.violation().total_cmp(&b.violation()))
                .expect("non-empty");
            let broken: Vec<String> = violations(least, bx)
                .into_iter()
                .map(|(k, _)| describe(&k).0.to_string())
                .collect();
            PlanStatus::Infeasible {
                limit: violations(least, bx).first().map_or("limits".to_string(), |v| v.0.clone()),
                sentence: format!(
                    "each limit can be met somewhere with {setting}, but not all at once: the closest setting still breaks {}{nearest_words}",
                    broken.join(" and ")
                ),
                nearest,
            }
        }
    }
}

/// The feasible setting nearest to the box in a wider one (n in [1, cap], d in [200, 1200] mm).
fn nearest_feasible(problem: &Problem, bx: &Box2, scratch: &mut CycleAnalysis) -> Option<[f64; 2]> {
    let wide: Box2 = ([1.0, 200.0], [CLINICAL_N_CAP_DEG, 1200.0]);
    let mut best: Option<(f64, [f64; 2])> = None;
    for i in 0..=12 {
        let n = 1.0 + (CLINICAL_N_CAP_DEG - 1.0) * i as f64 / 12.0;
        for k in 0..=40 {
            let d = 200.0 + 25.0 * k as f64;
            let e = problem.evaluate([n, d], scratch);
            if !(e.closes() && violations(&e, &wide).is_empty()) {
                continue;
            }
            // distance from the box in (deg, dm)
            let dn = (bx.0[0] - n).max(n - bx.1[0]).max(0.0);
            let dd = ((bx.0[1] - d).max(d - bx.1[1]).max(0.0)) / 100.0;
            let dist = dn.hypot(dd);
            if best.is_none_or(|(b, _)| dist < b) {
                best = Some((dist, [n, d]));
            }
        }
    }
    best.map(|(_, x)| x)
}
