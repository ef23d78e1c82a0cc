//! Planning one patient: scan, SQP from the best starts, re-check at the plan, polish, explain.

use std::time::Instant;

use rehabplan_model::smoothness::{CycleAnalysis, CLINICAL_N_CAP_DEG};

use crate::error::Result;
use crate::explain::{binding_constraints, infeasibility, Binding};
use crate::problem::{Evaluation, Problem};
use crate::qp::QpSolver;
use crate::request::PlanRequest;
use crate::sqp::{merit, multipliers_at, solve, Box2, SqpSettings};

/// Largest violation of a scaled constraint that still counts as met at the plan.
pub const FEASIBILITY_TOL: f64 = 1e-6;
/// Grid of the seeding scan: points in n and largest spacing in d [mm].
const SCAN_N: usize = 9;
const SCAN_D_MM: f64 = 25.0;
/// SQP runs from this many distinct starts.
const STARTS: usize = 3;

/// The outcome of a plan.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanStatus {
    /// A setting that meets every limit and that the SQP or the polish left with no feasible
    /// improvement to their resolution (a local minimum; the scan seeds make it the box's best).
    Solved,
    /// No setting meets every limit.
    Infeasible {
        /// The limit that makes it so (stable name).
        limit: String,
        /// What a therapist reads.
        sentence: String,
        /// The nearest setting (n [deg], d [mm]) that would work beyond the request's box, if any.
        nearest: Option<[f64; 2]>,
    },
    /// Neither the SQP's stopping rules nor the polish's resolution was reached within their
    /// budgets; the best feasible point found is returned.
    NotConverged,
}

impl PlanStatus {
    /// Stable word for reports and JSON.
    pub fn as_str(&self) -> &'static str {
        match self {
            PlanStatus::Solved => "solved",
            PlanStatus::Infeasible { .. } => "infeasible",
            PlanStatus::NotConverged => "not_converged",
        }
    }
}

/// A plan: the setting, everything known about it, and why it is what it is.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Solved, infeasible or not converged.
    pub status: PlanStatus,
    /// The setting's full evaluation (for an infeasible plan: the least-violating setting).
    pub evaluation: Evaluation,
    /// The box searched: ([n_lo, d_lo], [n_hi, d_hi]).
    pub bounds: Box2,
    /// The binding limits with their multipliers and explanations.
    pub binding: Vec<Binding>,
    /// Limits broken at the returned setting (name, amount past the limit).
    pub violations: Vec<(String, f64)>,
    /// SQP iterations of the winning start.
    pub iterations: usize,
    /// Cautions about how the plan was found (e.g. QPs solved to reduced accuracy).
    pub warnings: Vec<String>,
    /// Wall time of the plan (scan, SQP, checks, explanation) [µs].
    pub solve_us: u128,
}

/// The box of a request.
pub fn bounds_of(req: &PlanRequest) -> Box2 {
    let (dlo, dhi) = req.params.distance_mm;
    (
        [req.params.n_min, dlo],
        [req.params.n_max.min(CLINICAL_N_CAP_DEG), dhi],
    )
}

/// Every limit broken at an evaluation, bounds of `bx` included (name, amount).
pub fn violations(e: &Evaluation, bx: &Box2) -> Vec<(String, f64)> {
    let mut out: Vec<(String, f64)> = e
        .constraints
        .iter()
        .filter(|c| !c.value.is_finite() || c.g() > FEASIBILITY_TOL * c.scale())
        .map(|c| {
            (
                c.name.to_string(),
                if c.value.is_finite() {
                    c.g()
                } else {
                    f64::INFINITY
                },
            )
        })
        .collect();
    let [n, d] = e.x;
    let checks = [
        ("n_max", n - bx.1[0]),
        ("n_min", bx.0[0] - n),
        ("distance_max_mm", d - bx.1[1]),
        ("distance_min_mm", bx.0[1] - d),
    ];
    out.extend(
        checks
            .iter()
            .filter(|(_, v)| *v > 1e-9)
            .map(|(k, v)| (k.to_string(), *v)),
    );
    if !e.closes() && !out.iter().any(|(k, _)| k == "closure_margin_mm") {
        out.push(("closure_margin_mm".to_string(), f64::INFINITY));
    }
    out
}

/// The grid of the seeding scan over a box.
pub fn scan(problem: &Problem, bx: &Box2, scratch: &mut CycleAnalysis) -> Vec<Evaluation> {
    let (lo, hi) = *bx;
    let nd = (((hi[1] - lo[1]) / SCAN_D_MM).ceil() as usize).max(1);
    let mut out = Vec::with_capacity(SCAN_N * (nd + 1));
    for i in 0..SCAN_N {
        let n = lo[0] + (hi[0] - lo[0]) * i as f64 / (SCAN_N - 1) as f64;
        for k in 0..=nd {
            let d = lo[1] + (hi[1] - lo[1]) * k as f64 / nd as f64;
            out.push(problem.evaluate([n, d], scratch));
        }
    }
    out
}

/// Whether the loop closes and every limit and bound of `bx` holds at `e`.
pub fn is_feasible(e: &Evaluation, bx: &Box2) -> bool {
    e.closes() && violations(e, bx).is_empty()
}

/// Plans one patient.
pub fn plan(req: &PlanRequest) -> Result<Plan> {
    plan_core(req, &bounds_of(req), &SqpSettings::default(), true, None)
}

/// Compass search on the feasible set from a feasible `e`: steps of (0.05°, 5 mm) in the eight
/// axis and diagonal directions, halved down to (1e-4°, 0.01 mm); a move is taken when it stays
/// feasible and lowers F. Returns the end point and whether it is stationary to that
/// resolution (false if the evaluation budget ran out first).
fn polish(
    problem: &Problem,
    mut e: Evaluation,
    bx: &Box2,
    scratch: &mut CycleAnalysis,
) -> (Evaluation, bool) {
    const BUDGET: usize = 600;
    let mut step = [0.05, 5.0];
    let mut used = 0;
    while step[0] >= 1e-4 {
        let mut moved = false;
        for (dn, dd) in [
            (1.0, 0.0),
            (-1.0, 0.0),
            (0.0, 1.0),
            (0.0, -1.0),
            (1.0, 1.0),
            (1.0, -1.0),
            (-1.0, 1.0),
            (-1.0, -1.0),
        ] {
            if used == BUDGET {
                return (e, false);
            }
            let x = [
                (e.x[0] + dn * step[0]).clamp(bx.0[0], bx.1[0]),
                (e.x[1] + dd * step[1]).clamp(bx.0[1], bx.1[1]),
            ];
            used += 1;
            let t = problem.evaluate(x, scratch);
            if is_feasible(&t, bx) && t.objective() < e.objective() - 1e-12 * (1.0 + e.objective())
            {
                e = t;
                moved = true;
                break;
            }
        }
        if !moved {
            step = step.map(|s| 0.5 * s);
        }
    }
    (e, true)
}

/// Plans within an explicit box; `explain` also finds the binding limits and what relaxing
/// each would do (off when planning those relaxed requests themselves); `seed` is an extra
/// start (the plan being explained, which stays feasible when a limit is relaxed).
pub fn plan_core(
    req: &PlanRequest,
    bx: &Box2,
    settings: &SqpSettings,
    explain: bool,
    seed: Option<[f64; 2]>,
) -> Result<Plan> {
    let t0 = Instant::now();
    let problem = Problem::new(req);
    let mut scratch = CycleAnalysis::default();
    let mut qp = QpSolver::default();
    let grid = scan(&problem, bx, &mut scratch);
    let mu = settings.penalty;

    // starts: the seed, then the best feasible points, else the least violating ones that close
    let mut ranked: Vec<&Evaluation> = grid.iter().filter(|e| e.closes()).collect();
    ranked.sort_by(|a, b| {
        let key = |e: &Evaluation| (!is_feasible(e, bx), merit(e, mu));
        let (ka, kb) = (key(a), key(b));
        ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
    });
    let mut starts: Vec<[f64; 2]> = seed.into_iter().collect();
    for e in &ranked {
        if starts.len() == STARTS + usize::from(seed.is_some()) {
            break;
        }
        let apart = |s: &[f64; 2]| (s[0] - e.x[0]).abs() >= 1.0 || (s[1] - e.x[1]).abs() >= 50.0;
        if starts.iter().all(apart) {
            starts.push(e.x);
        }
    }

    // every SQP end and the scan's best compete: feasible first, then the lower merit
    let mut candidates: Vec<(Evaluation, usize, bool)> = Vec::new();
    for s in &starts {
        let out = solve(&problem, *s, bx, settings, &mut scratch, &mut qp)?;
        candidates.push((out.eval, out.iterations, out.converged));
    }
    if let Some(g) = ranked.first() {
        candidates.push(((*g).clone(), 0, false));
    }
    let better = |a: &Evaluation, b: &Evaluation| {
        let (fa, fb) = (is_feasible(a, bx), is_feasible(b, bx));
        (fa && !fb) || (fa == fb && merit(a, mu) < merit(b, mu))
    };
    let (mut eval, iterations, sqp_converged) =
        match candidates
            .into_iter()
            .reduce(|a, b| if better(&b.0, &a.0) { b } else { a })
        {
            Some(c) => c,
            None => (
                grid.first().cloned().expect("the scan has points"),
                0,
                false,
            ),
        };
    // the plan is re-simulated and checked at the setting itself
    eval = problem.evaluate(eval.x, &mut scratch);
    let ok = is_feasible(&eval, bx);
    let mut stationary = false;
    if ok {
        (eval, stationary) = polish(&problem, eval, bx, &mut scratch);
    }
    let (status, binding) = if !ok {
        let status = if explain {
            infeasibility(&problem, &grid, &eval, bx, &mut scratch)
        } else {
            PlanStatus::Infeasible {
                limit: String::new(),
                sentence: String::new(),
                nearest: None,
            }
        };
        (status, Vec::new())
    } else {
        let binding = if explain {
            let multipliers = multipliers_at(&problem, &eval, bx, settings, &mut scratch, &mut qp);
            binding_constraints(req, &eval, &multipliers, bx, settings)?
        } else {
            Vec::new()
        };
        let status = if stationary || sqp_converged {
            PlanStatus::Solved
        } else {
            PlanStatus::NotConverged
        };
        (status, binding)
    };
    let violations = violations(&eval, bx);
    let mut warnings = Vec::new();
    if qp.reduced_accuracy > 0 {
        warnings.push(format!(
            "{} QP subproblem(s) were solved to reduced accuracy (clarabel AlmostSolved)",
            qp.reduced_accuracy
        ));
    }
    Ok(Plan {
        status,
        evaluation: eval,
        bounds: *bx,
        binding,
        violations,
        iterations,
        warnings,
        solve_us: t0.elapsed().as_micros(),
    })
}

/// A what-if: every metric at (n [deg], d [mm]) and which limits it breaks, by how much.
/// Bounds are the request's box (n above the clinical cap is reported as breaking `n_max`).
pub fn evaluate(req: &PlanRequest, n: f64, d: f64) -> (Evaluation, Vec<(String, f64)>) {
    let problem = Problem::new(req);
    let e = problem.evaluate([n, d], &mut CycleAnalysis::default());
    let v = violations(&e, &bounds_of(req));
    (e, v)
}
