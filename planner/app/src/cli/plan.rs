//! `rehabplan plan` and `rehabplan evaluate`: one patient's plan, or a what-if at one setting.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use rehabplan_fits::Joint;
use rehabplan_planner::explain::warnings;
use rehabplan_planner::plane::PlaneGrid;
use rehabplan_planner::problem::{Evaluation, Problem};
use rehabplan_planner::report::{peak_entries, shown_prediction, EvaluateReport, PlanReport};
use rehabplan_planner::{
    advice_for, evaluate, plan, Advice, Explain, Plan, PlanRequest, PlanStatus, Sense,
};

use rehabplan_model::input_range::{check_distance_mm, AMPLITUDE_DEG};

use super::args::PlanArgs;
use super::output::Files;
use super::plots::draw_plane;
use super::report::json_document;

/// Flags of `rehabplan plan`.
#[derive(Debug, Args)]
pub struct PlanCmdArgs {
    #[command(flatten)]
    plan: PlanArgs,
    /// Print one JSON document instead of the report.
    #[arg(long)]
    json: bool,
    /// Also draw the (n, d) plane to this SVG file: feasible region, objective contours, the
    /// binding limits and the plan (refused if it exists, unless --force).
    #[arg(long, value_name = "FILE")]
    svg: Option<PathBuf>,
    /// Replace the --svg file if it exists.
    #[arg(long)]
    force: bool,
    /// How each binding limit's "relaxing it by 1 unit would ..." is found: nearby (the
    /// default: a few SQP steps from the plan with the limit relaxed) or exact (a whole new
    /// plan per binding limit).
    #[arg(long, value_name = "nearby|exact")]
    explain: Option<String>,
}

/// Grid of the --svg figure (n values × distances).
const PLANE_POINTS: (usize, usize) = (33, 51);

/// Flags of `rehabplan evaluate`.
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    #[command(flatten)]
    plan: PlanArgs,
    /// Hip swing amplitude n [deg] to evaluate.
    #[arg(long, value_name = "DEG")]
    n: f64,
    /// Man-machine distance [mm] to evaluate.
    #[arg(long, value_name = "MM")]
    distance_mm: f64,
    /// Print one JSON document instead of the report.
    #[arg(long)]
    json: bool,
}

/// Runs `plan`: exit 0 when solved, 1 when infeasible or not converged.
pub fn run_plan(a: &PlanCmdArgs, out: &mut String) -> anyhow::Result<ExitCode> {
    let mut files = Files::new(a.force, &[("--model", a.plan.model.as_deref())]);
    if let Some(path) = &a.svg {
        files.output("--svg", path)?;
    }
    a.plan.require_patient()?;
    let explain: Explain = match a.explain.as_deref() {
        None => Explain::default(),
        Some(s) => s.parse().map_err(|_| {
            super::BadInput(format!(
                "--explain \"{s}\" is not allowed: must be nearby or exact"
            ))
        })?,
    };
    let mut req = a.plan.fields()?.request(a.plan.error_model()?)?;
    req.params.explain = explain;
    let p = plan(&req)?;
    let advice = advice_for(&req, &p)?;
    if let Some(path) = &a.svg {
        let grid = PlaneGrid::sample(&req, &p.bounds, PLANE_POINTS);
        let s = &req.subject;
        let title = format!(
            "plan for {:.0} cm, {:.0} kg (focus {})",
            s.height_m * 100.0,
            s.weight_kg,
            req.params.focus.as_str()
        );
        files.write(path, draw_plane(&grid, &p, &title)?.as_bytes())?;
        files.commit()?;
    }
    if a.json {
        say!(
            out,
            "{}",
            json_document(&PlanReport::of(&req, &p, &advice))?
        );
    } else {
        print_plan(out, &req, &p, &advice);
    }
    Ok(match p.status {
        PlanStatus::Solved => ExitCode::SUCCESS,
        _ => ExitCode::from(1),
    })
}

/// The patient and the device's fixed geometry.
fn print_patient(out: &mut String, req: &PlanRequest) {
    let s = &req.subject;
    say!(
        out,
        "patient  {:.1} cm, {:.1} kg, thigh {:.0} mm, shank {:.0} mm, foot {:.0} mm ({}), focus {}",
        s.height_m * 100.0,
        s.weight_kg,
        s.thigh_m * 1000.0,
        s.shank_m * 1000.0,
        s.foot_m * 1000.0,
        s.scaling.as_str(),
        req.params.focus.as_str()
    );
    let d = &req.device;
    say!(
        out,
        "device   crank {:.0} mm, crank height {:.1} mm, phase {:.2} deg, {}, seat travel {:.0}-{:.0} mm",
        d.crank_m * 1000.0,
        d.crank_height_m * 1000.0,
        d.crank_phase_rad.to_degrees(),
        d.direction.as_str(),
        d.travel_m.0 * 1000.0,
        d.travel_m.1 * 1000.0
    );
}

/// Decimals that show a value on a scale of resolution `step`.
fn decimals(step: f64) -> usize {
    (0..4)
        .find(|&k| (step * 10f64.powi(k as i32)).fract().abs() < 1e-9)
        .unwrap_or(4)
}

/// What to set on the machine, in a therapist's words: the opening of a plan with a setting.
fn print_dial(out: &mut String, req: &PlanRequest, p: &Plan) {
    let [n, d] = p.evaluation.x;
    let (nd, dd) = (
        decimals(req.params.n_step_deg),
        decimals(req.params.distance_step_mm),
    );
    let period = req.params.period_s;
    say!(out, "set on the machine");
    say!(
        out,
        "  seat distance   {d:.dd$} mm (crank axis ahead of the hip joint, horizontally)"
    );
    say!(
        out,
        "  hip swing n     {n:.nd$} deg (the thigh swings {n:.nd$} deg either way: a {:.nd$} deg hip range)",
        2.0 * n
    );
    say!(
        out,
        "  cadence         one pedal revolution every {period} s ({:.1} per minute)",
        60.0 / period
    );
    if let Some(t) = &p.tolerance {
        say!(
            out,
            "  safe as dialled: every limit holds for n {:.nd2$}-{:.nd2$} deg and distance {:.dd2$}-{:.dd2$} mm (half a step either way)",
            t.n.lo,
            t.n.hi,
            t.distance_mm.lo,
            t.distance_mm.hi,
            nd2 = nd + 1,
            dd2 = dd + 1
        );
    }
    say!(
        out,
        "angles   hip: thigh to the downward vertical (90 = thigh horizontal); knee: between thigh and shank (180 = straight); ankle: the model's angle between the shank and the ankle-to-pedal link, not the anatomical foot angle"
    );
}

/// The setting's numbers: predicted errors, targets, ranges, every limit, cautions.
fn print_setting(out: &mut String, req: &PlanRequest, e: &Evaluation, optimum: Option<[f64; 2]>) {
    let optimum = optimum.map_or(String::new(), |[n, d]| {
        format!(", continuous optimum n = {n:.2} deg, distance {d:.1} mm")
    });
    say!(
        out,
        "setting  n = {:.2} deg, distance = {:.1} mm (objective {:.3}{optimum})",
        e.x[0],
        e.x[1],
        e.objective()
    );
    let [h, k] = e.predicted.map(|p| shown_prediction(&p));
    say!(
        out,
        "predicted error  hip {:.2} % (95 % PI {:.2} to {:.2}), knee {:.2} % (95 % PI {:.2} to {:.2})",
        h[0], h[1], h[2], k[0], k[1], k[2]
    );
    if let Some(r) = &e.ranges {
        let rom = |j: usize| (r.max[j] - r.min[j]).to_degrees();
        let knee_target = req
            .params
            .target_knee_rom_deg
            .map_or("no target".to_string(), |t| format!("asked {t:.1}"));
        say!(
            out,
            "targets  hip range {:.1} deg (asked {:.1}), knee range {:.1} deg ({knee_target})",
            rom(0),
            req.target_hip_rom_deg,
            rom(1)
        );
        say!(
            out,
            "ranges [deg]     hip {:.2}-{:.2}, knee {:.2}-{:.2}, ankle {:.2}-{:.2}",
            r.min[0].to_degrees(),
            r.max[0].to_degrees(),
            r.min[1].to_degrees(),
            r.max[1].to_degrees(),
            r.min[2].to_degrees(),
            r.max[2].to_degrees()
        );
    }
    say!(out, "limits");
    for c in &e.constraints {
        let (what, unit) = (c.limit.words(), c.limit.unit());
        let bound = match c.limit.sense() {
            Sense::AtMost => "<=",
            Sense::AtLeast => ">=",
        };
        if !c.value.is_finite() {
            say!(
                out,
                "  BROKEN {what}: not evaluated, the loop does not close ({bound} {:.2} {unit})",
                c.bound
            );
            continue;
        }
        let mark = if c.g() <= 1e-6 * c.scale() {
            "ok "
        } else {
            "BROKEN"
        };
        say!(
            out,
            "  {mark:<6} {what}: {:.2} {unit} ({bound} {:.2})",
            c.value,
            c.bound
        );
    }
    for w in warnings(req, e) {
        say!(out, "note     {w}");
    }
    print_effect_sources(out, req);
}

/// Where the error model's n and d effects came from.
fn print_effect_sources(out: &mut String, req: &PlanRequest) {
    let problem = Problem::new(req);
    for j in [Joint::Hip, Joint::Knee] {
        let s = problem.effect_sources(j);
        say!(
            out,
            "  {} error: effect of n from {}, of distance from {}",
            j.as_str(),
            s[0].1.as_str(),
            s[1].1.as_str()
        );
    }
}

fn print_plan(out: &mut String, req: &PlanRequest, p: &Plan, advice: &[Advice]) {
    say!(out, "plan     {}", p.status.as_str());
    if let PlanStatus::Infeasible { sentence, .. } = &p.status {
        say!(
            out,
            "nothing to set: no setting of this device keeps every limit for this patient"
        );
        print_patient(out, req);
        say!(out, "why      {sentence}");
        if advice.is_empty() {
            say!(out, "advice   none found: no single change of crank height, crank length, period or smallest n plans this patient");
        }
        for a in advice {
            let flags: Vec<String> = a.flags.iter().map(|(k, v)| format!("{k} = {v}")).collect();
            say!(out, "advice   {} [{}]", a.sentence, flags.join(", "));
        }
        print_effect_sources(out, req);
    } else {
        print_dial(out, req, p);
        print_patient(out, req);
        let optimum = p.continuous_optimum.map(|s| [s.n, s.distance_mm]);
        print_setting(out, req, &p.evaluation, optimum);
        if p.binding.is_empty() {
            say!(out, "why      no limit binds: the plan balances the predicted errors against the target range of motion");
        }
        for b in &p.binding {
            say!(out, "why      {}", b.explanation);
        }
        if let Some(peaks) = &p.evaluation.peaks {
            say!(out, "peaks");
            for (name, v) in peak_entries(peaks) {
                say!(out, "  {name:<24} {v:>10.3}");
            }
        }
    }
    for w in &p.warnings {
        say!(out, "note     {w}");
    }
    say!(out, "({} SQP iterations, {} us)", p.iterations, p.solve_us);
}

/// Runs `evaluate`: the metrics at one setting and the limits it breaks (exit 0).
pub fn run_evaluate(a: &EvaluateArgs, out: &mut String) -> anyhow::Result<ExitCode> {
    a.plan.require_patient()?;
    let req = a.plan.fields()?.request(a.plan.error_model()?)?;
    // the model's own ranges: a what-if may break the plan's limits, not the model's
    AMPLITUDE_DEG.check(a.n)?;
    check_distance_mm(a.distance_mm, req.params.distance_mm)?;
    let (e, violations) = evaluate(&req, a.n, a.distance_mm);
    if a.json {
        let report = EvaluateReport::of(&req, &e, &violations);
        say!(out, "{}", json_document(&report)?);
    } else {
        say!(
            out,
            "what-if  {}",
            if violations.is_empty() {
                "feasible"
            } else {
                "NOT feasible"
            }
        );
        print_patient(out, &req);
        print_setting(out, &req, &e, None);
        for v in &violations {
            let (what, unit, amount) = (v.limit.words(), v.limit.unit(), v.amount);
            if amount.is_finite() {
                say!(out, "breaks   {what} by {amount:.3} {unit}");
            } else {
                say!(out, "breaks   {what}: the loop does not close");
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
