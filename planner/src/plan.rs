//! Planning one patient, in one direction: solve (scan, SQP, polish) → check at the setting →
//! explain (binding limits, or why nothing works) → the plan.

use std::time::Instant;

use rehabplan_model::smoothness::CycleAnalysis;

use crate::bounds::Bounds;
use crate::check::{violations, Violation};
use crate::error::Result;
use crate::explain::{binding_constraints, infeasibility};
use crate::outcome::{Plan, PlanStatus};
use crate::problem::{Evaluation, Problem};
use crate::qp::QpSolver;
use crate::request::PlanRequest;
use crate::solve::solve;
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
    let solution = solve(&problem, &bounds, settings, None, &mut qp)?;
    let evaluation = solution.evaluation;
    let (status, binding) = if solution.feasible {
        let binding = binding_constraints(req, &evaluation, &bounds, settings, &mut qp)?;
        let status = if solution.converged {
            PlanStatus::Solved
        } else {
            PlanStatus::NotConverged
        };
        (status, binding)
    } else {
        let status = infeasibility(&problem, &solution.grid, &evaluation, &bounds);
        (status, Vec::new())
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
        bounds,
        binding,
        iterations: solution.iterations,
        warnings,
        solve_us: t0.elapsed().as_micros(),
    })
}

/// A what-if: every metric at (n [deg], d [mm]) and which limits it breaks, by how much.
/// Bounds are the request's box (n above the clinical cap is reported as breaking `n_max`).
pub fn evaluate(req: &PlanRequest, n: f64, d: f64) -> (Evaluation, Vec<Violation>) {
    let problem = Problem::new(req);
    let e = problem.evaluate([n, d], &mut CycleAnalysis::default());
    let v = violations(&e, &Bounds::of(req));
    (e, v)
}
