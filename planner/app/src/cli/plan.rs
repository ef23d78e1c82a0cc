//! `rehabplan plan` and `rehabplan evaluate`: one patient's plan, or a what-if at one setting.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use rehabplan_fits::Joint;
use rehabplan_planner::explain::warnings;
use rehabplan_planner::plane::PlaneGrid;
use rehabplan_planner::problem::{Evaluation, Problem};
use rehabplan_planner::report::{peak_entries, EvaluateReport, PlanReport};
use rehabplan_planner::{evaluate, plan, Plan, PlanRequest, PlanStatus, Sense};

use super::args::PlanArgs;
use super::output::{check_new_output, write_atomic};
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
}

/// Grid of the --svg figure (n values × distances).
const PLANE_POINTS: (usize, usize) = (33, 51);

/// Flags of `rehabplan evaluate`.
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    #[command(flatten)]
    plan: PlanArgs,
    /// Hip swing amplitude n [deg] to evaluate.
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    n: f64,
    /// Man-machine distance [mm] to evaluate.
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    distance_mm: f64,
    /// Print one JSON document instead of the report.
    #[arg(long)]
    json: bool,
}

/// Runs `plan`: exit 0 when solved, 1 when infeasible or not converged.
pub fn run_plan(a: &PlanCmdArgs, out: &mut String) -> anyhow::Result<ExitCode> {
    if let Some(path) = &a.svg {
        check_new_output("svg", path, a.force)?;
    }
    let req = a.plan.fields()?.request(a.plan.error_model()?)?;
    let p = plan(&req)?;
    if let Some(path) = &a.svg {
        let grid = PlaneGrid::sample(&req, &p.bounds, PLANE_POINTS);
        let s = &req.subject;
        let title = format!(
            "plan for {:.0} cm, {:.0} kg (focus {})",
            s.height_m * 100.0,
            s.weight_kg,
            req.params.focus.as_str()
        );
        write_atomic(path, draw_plane(&grid, &p, &title)?.as_bytes(), a.force)?;
    }
    if a.json {
        say!(out, "{}", json_document(&PlanReport::of(&req, &p))?);
    } else {
        print_plan(out, &req, &p);
    }
    Ok(match p.status {
        PlanStatus::Solved => ExitCode::SUCCESS,
        _ => ExitCode::from(1),
    })
}

fn print_setting(out: &mut String, req: &PlanRequest, e: &Evaluation) {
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
    say!(
        out,
        "setting  n = {:.2} deg, distance = {:.1} mm (objective {:.3})",
        e.x[0],
        e.x[1],
        e.objective()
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
    let [h, k] = e.predicted;
    say!(
        out,
        "predicted error  hip {:.2} % (95 % PI {:.2} to {:.2}), knee {:.2} % (95 % PI {:.2} to {:.2})",
        h.mean_pct, h.interval95_pct.0, h.interval95_pct.1, k.mean_pct, k.interval95_pct.0, k.interval95_pct.1
    );
    if let Some(r) = &e.ranges {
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
        let mark = if c.value.is_finite() && c.g() <= 1e-6 * c.scale() {
            "ok "
        } else {
            "BROKEN"
        };
        let bound = match c.limit.sense() {
            Sense::AtMost => "<=",
            Sense::AtLeast => ">=",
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

fn print_plan(out: &mut String, req: &PlanRequest, p: &Plan) {
    say!(out, "plan     {}", p.status.as_str());
    print_setting(out, req, &p.evaluation);
    match &p.status {
        PlanStatus::Infeasible { sentence, .. } => say!(out, "why      {sentence}"),
        _ if p.binding.is_empty() => say!(out, "why      no limit binds: the plan balances the predicted errors against the target range of motion"),
        _ => {
            for b in &p.binding {
                say!(out, "why      {}", b.explanation);
            }
        }
    }
    if let Some(peaks) = &p.evaluation.peaks {
        say!(out, "peaks");
        for (name, v) in peak_entries(peaks) {
            say!(out, "  {name:<24} {v:>10.3}");
        }
    }
    for w in &p.warnings {
        say!(out, "note     {w}");
    }
    say!(out, "({} SQP iterations, {} us)", p.iterations, p.solve_us);
}

/// Runs `evaluate`: the metrics at one setting and the limits it breaks (exit 0).
pub fn run_evaluate(a: &EvaluateArgs, out: &mut String) -> anyhow::Result<ExitCode> {
    let req = a.plan.fields()?.request(a.plan.error_model()?)?;
    // the model's own ranges (a what-if may break the plan's limits, not the model's)
    for (field, v, max) in [
        ("n", a.n, rehabplan_model::cycle::MAX_AMPLITUDE_DEG),
        ("distance_mm", a.distance_mm, 2000.0),
    ] {
        if !(v.is_finite() && v > 0.0 && v <= max) {
            return Err(super::BadInput(format!(
                "{field} = {v} is not allowed: must be a finite number in (0, {max}]"
            ))
            .into());
        }
    }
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
        print_setting(out, &req, &e);
        for v in &violations {
            let (what, unit, amount) = (v.limit.words(), v.limit.unit(), v.amount);
            say!(out, "breaks   {what} by {amount:.3} {unit}");
        }
    }
    Ok(ExitCode::SUCCESS)
}
