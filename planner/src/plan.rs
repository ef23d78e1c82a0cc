//! Planning one patient, in one direction: solve (scan, SQP, polish) → check at the setting →
//! explain (binding limits, or why nothing works) → the plan.

use std::time::Instant;

use rehabplan_model::smoothness::CycleAnalysis;

use crate::bounds::Bounds;
use crate::check::{violations, Violation};
use crate::dial::{dial, Dialled};
use crate::error::Result;
use crate::explain::{binding_constraints, infeasibility};
use crate::outcome::{Plan, PlanStatus, Setting};
use crate::problem::{Evaluation, Problem};
use crate::qp::QpSolver;
use crate::request::PlanRequest;
use crate::solve::{solve, Solution};
use crate::sqp::SqpSettings;

/// Plans one patient with the default SQP settings.
pub fn plan(req: &PlanRequest) -> Result<Plan> {
    plan_with(req, &SqpSettings::default())
}

/// Plans one patient.
pub fn plan_with(req: &PlanRequest, settings: &SqpSettings) -> Result<Plan> {
    let t0 = Instant::now();
    let problem = Problem::new(req);
    let bounds = Bounds::of(req);
    let mut qp = QpSolver::default();
    let steps = [req.params.n_step_deg, req.params.distance_step_mm];
    let (solution, dialled) = solve_and_dial(&problem, &bounds, steps, settings, &mut qp)?;
    let optimum = solution.evaluation;
    let continuous_optimum = solution.feasible.then_some(Setting {
        n: optimum.x[0],
        distance_mm: optimum.x[1],
    });
    let (status, binding, evaluation, tolerance) = match dialled {
        Some(d) => {
            // why the plan is where it is: the limits that bind at the continuous optimum
            let binding = binding_constraints(req, &optimum, &bounds, settings, &mut qp)?;
            let status = if solution.converged {
                PlanStatus::Solved
            } else {
                PlanStatus::NotConverged
            };
            (status, binding, d.evaluation, Some(d.tolerance))
        }
        None if solution.feasible => {
            let status = too_narrow_to_dial(&optimum, steps);
            (status, Vec::new(), optimum, None)
        }
        None => {
            let status = infeasibility(&problem, &optimum, &bounds);
            (status, Vec::new(), optimum, None)
        }
    };
    // the figures shown: every peak refined (the planner decided on those near their limits)
    let decided = evaluation;
    let evaluation = problem.evaluate(decided.x, &mut CycleAnalysis::default());
    debug_assert_eq!(
        violations(&evaluation, &bounds),
        violations(&decided, &bounds),
        "a peak left unrefined as clear of its limit breaks it"
    );
    let mut warnings = Vec::new();
    if qp.reduced_accuracy > 0 {
        warnings.push(format!(
            "{} QP subproblem(s) were solved to reduced accuracy (clarabel AlmostSolved)",
            qp.reduced_accuracy
        ));
    }
    Ok(Plan {
        status,
        violations: violations(&evaluation, &bounds),
        evaluation,
        continuous_optimum,
        tolerance,
        bounds,
        binding,
        iterations: solution.iterations,
        warnings,
        solve_us: t0.elapsed().as_micros(),
    })
}

/// The best setting in the box and, if it keeps every limit, the best one near it on the
/// scales of resolution `steps` (n [deg], d [mm]).
fn solve_and_dial(
    problem: &Problem,
    bounds: &Bounds,
    steps: [f64; 2],
    settings: &SqpSettings,
    qp: &mut QpSolver,
) -> Result<(Solution, Option<Dialled>)> {
    let solution = solve(problem, bounds, settings, None, qp)?;
    let dialled = solution
        .feasible
        .then(|| {
            dial(
                problem,
                bounds,
                steps,
                solution.evaluation.x,
                &mut CycleAnalysis::default(),
            )
        })
        .flatten();
    Ok((solution, dialled))
}

/// The dialled setting (n [deg], d [mm]) of a plan that would be [`PlanStatus::Solved`], `None`
/// for any other outcome: [`plan`]'s answer without its explanations, for a caller that only
/// needs to know whether a request plans (advice tries many).
pub fn solved_setting(req: &PlanRequest) -> Result<Option<[f64; 2]>> {
    let (problem, bounds) = (Problem::new(req), Bounds::of(req));
    let steps = [req.params.n_step_deg, req.params.distance_step_mm];
    let settings = SqpSettings::default();
    let (solution, dialled) = solve_and_dial(
        &problem,
        &bounds,
        steps,
        &settings,
        &mut QpSolver::default(),
    )?;
    Ok(dialled
        .filter(|_| solution.converged)
        .map(|d| d.evaluation.x))
}

/// The outcome when settings keep every limit but none can be dialled safely: the feasible
/// region is narrower than the scales' resolution around the optimum.
fn too_narrow_to_dial(optimum: &Evaluation, steps: [f64; 2]) -> PlanStatus {
    let tight = optimum
        .constraints
        .iter()
        .min_by(|a, b| (-a.g() / a.scale()).total_cmp(&(-b.g() / b.scale())))
        .map(|c| c.limit);
    PlanStatus::Infeasible {
        limit: tight,
        sentence: format!(
            "settings that keep every limit exist, but none on the device's scales (n in {} deg, distance in {} mm steps) keeps them over its whole tolerance of half a step{}",
            steps[0],
            steps[1],
            tight.map_or(String::new(), |l| format!(": {} leaves too narrow a band", l.words()))
        ),
        nearest: None,
    }
}

/// A what-if: every metric at (n [deg], d [mm]) and which limits it breaks, by how much.
/// Bounds are the request's box (n above the clinical cap is reported as breaking `n_max`).
pub fn evaluate(req: &PlanRequest, n: f64, d: f64) -> (Evaluation, Vec<Violation>) {
    let problem = Problem::new(req);
    let e = problem.evaluate([n, d], &mut CycleAnalysis::default());
    let v = violations(&e, &Bounds::of(req));
    (e, v)
}
