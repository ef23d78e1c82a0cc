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
    // what a plan shows and explains: every peak refined (the planner decided on those near
    // their limits)
    let mut scratch = CycleAnalysis::default();
    let optimum = complete(&problem, solution.evaluation, &bounds, &mut scratch);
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
            let evaluation = complete(&problem, d.evaluation, &bounds, &mut scratch);
            (status, binding, evaluation, Some(d.tolerance))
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

/// `decided`, an evaluation the planner decided on, as it is shown: every peak refined. Its
/// limits hold and break as they did (what [`Problem::evaluate_near_limits`] promises).
fn complete(
    problem: &Problem,
    decided: Evaluation,
    bounds: &Bounds,
    scratch: &mut CycleAnalysis,
) -> Evaluation {
    if decided.complete {
        return decided;
    }
    let shown = problem.evaluate(decided.x, scratch);
    debug_assert_eq!(
        violations(&shown, bounds),
        violations(&decided, bounds),
        "a peak left unrefined as clear of its limit breaks it"
    );
    shown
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::limit::Limit;
    use crate::request::PlanParams;

    #[test]
    fn a_plan_is_shown_and_explained_from_full_evaluations() {
        // patients where limits bind: what a plan shows is a full evaluation, and its binding
        // limits and their multipliers are those of a full evaluation at the continuous
        // optimum
        let mut explained = 0;
        let sets = [None, Some(crate::LimitSetName::Article)];
        for (height_cm, limit_set) in [150.0, 165.0, 175.0, 190.0]
            .into_iter()
            .flat_map(|h| sets.map(|s| (h, s)))
        {
            let mut p = PlanParams::default();
            (p.subject.height_cm, p.limit_set) = (height_cm, limit_set.or(p.limit_set));
            let req = p.build().expect("valid");
            let plan = plan(&req).expect("plans");
            assert!(plan.evaluation.complete);
            let Some(opt) = plan.continuous_optimum else {
                continue;
            };
            let problem = Problem::new(&req);
            let full = problem.evaluate([opt.n, opt.distance_mm], &mut CycleAnalysis::default());
            let settings = SqpSettings::default();
            let again = binding_constraints(
                &req,
                &full,
                &plan.bounds,
                &settings,
                &mut QpSolver::default(),
            )
            .expect("explains");
            let limits = |b: &[crate::outcome::Binding]| -> Vec<Limit> {
                b.iter().map(|b| b.limit).collect()
            };
            assert_eq!(limits(&plan.binding), limits(&again), "{height_cm} cm");
            // (to the QP's rounding: the plan's solver is reused, updated with new data)
            for (a, b) in plan.binding.iter().zip(&again) {
                let gap = (a.multiplier - b.multiplier).abs() / b.multiplier.abs();
                assert!(gap <= 1e-11, "{height_cm} cm, {:?}: {gap:e}", a.limit);
            }
            explained += plan.binding.len();
        }
        assert!(explained > 0, "no limit binds: the test says nothing");
    }
}
