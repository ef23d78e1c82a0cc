//! Sequential quadratic programming over x = (n, d) with a trust region and an ℓ₁ merit.
//!
//! In scaled variables u = (n [deg], d [dm]), at the iterate uₖ the residuals r and the scaled
//! constraints ĝ = g/scale are linearised by central differences at each extreme's fixed time
//! (the envelope theorem: [`Problem::evaluate_at_times`]), so a derivative costs a few instants
//! of the cycle, not a cycle; the continuous peaks are smooth in (n, d) away from ties. Each
//! step p solves the convex QP (elastic in the constraints, so it is always feasible)
//!
//! min ‖r + Jp‖² + ½pᵀCp + μ·Σsⱼ  s.t.  ĝ + Ĝp ≤ s, s ≥ 0, bounds on u + p, |pᵢ| ≤ Δᵢ,
//!
//! with clarabel (from an iterate that holds every kept limit, the same QP without the slacks:
//! its optimum is the elastic one's while no multiplier reaches μ), where C estimates μ·∇²ĝ
//! for the limits that no step in the trust region can mend (positive semidefinite; 0 while
//! every limit can be met). A step is taken when the
//! merit φ = F + μ·Σmax(0, ĝ) falls by at least a tenth of what the QP predicted, after a
//! second-order correction when the step was spoiled by a limit's curvature; the trust region
//! halves on a poor step and doubles on a good one that reached its edge. Stopping rules
//! (converged): the predicted merit decrease falls below 1e-8·(1 + φ), the step below 1e-7,
//! the trust region below 1e-6, or the merit fell by less than 1e-7·(1 + φ) over the last five
//! accepted steps (the peaks are maxima over the cycle's samples, so near a kink the SQP
//! creeps); otherwise 60 iterations (not converged). The plan then polishes the end point by a
//! compass search on the feasible set (see `solve`). (With 1e-10, the Gauss–Newton steps'
//! linear convergence took about two more iterations a run for F's last 1e-8; no dialled
//! setting of the 1,000-patient cohort changed.)

use rehabplan_model::smoothness::CycleAnalysis;

use crate::bounds::Bounds;
use crate::check::is_feasible;
use crate::error::{PlanError, Result};
use crate::problem::{Evaluation, Problem, RESIDUALS};
use crate::qp::{csc_from_columns, QpSolver};

/// Settings of the SQP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SqpSettings {
    /// Largest number of iterations; must be ≥ 1. Default 60.
    pub max_iterations: usize,
    /// Initial trust region in (deg, dm), each > 0 and at most `trust_max`. Default (1, 0.5).
    pub trust_initial: [f64; 2],
    /// Largest trust region in (deg, dm), each > 0. Default (2, 1).
    pub trust_max: [f64; 2],
    /// Penalty μ on the scaled constraint violation, finite and > 0; it must exceed the largest
    /// multiplier for the ℓ₁ merit to be exact. Default 1e5.
    pub penalty: f64,
    /// Central-difference steps in (deg, dm), each > 0, of the linearisation at the extremes'
    /// times. Default (0.005, 0.005).
    pub fd_step: [f64; 2],
}

impl SqpSettings {
    /// Checks every setting against the range its doc gives.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, value: f64, allowed: &str| -> PlanError {
            rehabplan_model::ModelError::OutOfRange {
                field,
                value,
                allowed: allowed.to_string(),
            }
            .into()
        };
        if self.max_iterations == 0 {
            return Err(bad("max_iterations", 0.0, "must be at least 1"));
        }
        let positive = |field: &'static str, v: [f64; 2]| -> Result<()> {
            match v.into_iter().find(|x| !(x.is_finite() && *x > 0.0)) {
                Some(x) => Err(bad(field, x, "must be finite and > 0 in both coordinates")),
                None => Ok(()),
            }
        };
        positive("trust_initial", self.trust_initial)?;
        positive("trust_max", self.trust_max)?;
        positive("fd_step", self.fd_step)?;
        if (0..2).any(|k| self.trust_initial[k] > self.trust_max[k]) {
            return Err(bad(
                "trust_initial",
                self.trust_initial[0].max(self.trust_initial[1]),
                "must not exceed trust_max in either coordinate",
            ));
        }
        if !(self.penalty.is_finite() && self.penalty > 0.0) {
            return Err(bad("penalty", self.penalty, "must be finite and > 0"));
        }
        Ok(())
    }
}

impl Default for SqpSettings {
    fn default() -> Self {
        SqpSettings {
            max_iterations: 60,
            trust_initial: [1.0, 0.5],
            trust_max: [2.0, 1.0],
            penalty: 1e5,
            fd_step: [0.005, 0.005],
        }
    }
}

/// How far inside each scaled limit the linearised constraints aim.
const INSIDE: f64 = 1e-7;

/// Scale of d in the QP: u₁ = d / 100 mm.
const D_SCALE_MM: f64 = 100.0;

/// What one SQP run reached.
#[derive(Debug, Clone)]
pub struct SqpOutcome {
    /// The final evaluation (at the last accepted iterate).
    pub eval: Evaluation,
    /// Iterations taken.
    pub iterations: usize,
    /// Whether a stopping rule other than the iteration limit ended the run.
    pub converged: bool,
    /// Whether the run stopped on reaching an end already found (it would end there too).
    pub joined: bool,
}

/// An iterate this close to an end already found (a converged one), in n [deg] and d [mm], and
/// no better than it, joins it: half the distance that makes two starts distinct. A later
/// start that comes this near an end goes on to it: over the first 5,000 patients of the
/// benchmark cohort no dialled setting changed from a radius five times smaller (continuous
/// optima by at most 9e-10 in F), and at the smaller radius the runs that joined took about a
/// fifth of a plan's full evaluations.
pub const JOIN: [f64; 2] = [0.5, 25.0];

/// A converged end of an earlier SQP run, which later runs may join ([`JOIN`]).
#[derive(Debug, Clone, Copy)]
pub struct End {
    /// Where it is.
    pub x: [f64; 2],
    /// Its merit.
    pub merit: f64,
    /// Whether every limit and bound holds there: a feasible iterate never joins an end that
    /// is not (its merit may be higher only by the penalty's rounding).
    pub feasible: bool,
}

/// The merit φ = F + μ·Σmax(0, ĝ); infinite where the loop does not close.
pub fn merit(e: &Evaluation, penalty: f64) -> f64 {
    let finite = e.residuals.iter().all(|r| r.is_finite());
    if !finite || !e.closes() || e.constraints.iter().any(|c| !c.value.is_finite()) {
        return f64::INFINITY;
    }
    e.objective() + penalty * e.violation()
}

fn to_u(x: [f64; 2]) -> [f64; 2] {
    [x[0], x[1] / D_SCALE_MM]
}

fn to_x(u: [f64; 2]) -> [f64; 2] {
    [u[0], u[1] * D_SCALE_MM]
}

/// Shortest accepted step in u whose change of the gradients gives a curvature.
const SECANT_MIN_STEP: f64 = 1e-3;

/// A difference formula: weights of evaluations.
type Stencil<'a> = Vec<(f64, &'a Evaluation)>;

#[derive(Clone)]
struct Linearisation {
    r: [f64; RESIDUALS],
    j: [[f64; 2]; RESIDUALS],
    g: Vec<f64>,
    gj: Vec<[f64; 2]>,
    /// Each scaled constraint's second derivative along u₀ and along u₁ (0 where not known).
    gh: Vec<[f64; 2]>,
    /// What the QP adds to the Gauss–Newton Hessian (c₀₀, c₀₁, c₁₁): the penalty times the
    /// curvature of the limits no step can mend ([`limit_curvature`]; 0 unless set).
    curvature: [f64; 3],
}

fn linearise(
    problem: &Problem,
    e: &Evaluation,
    bounds: &Bounds,
    h: [f64; 2],
    scratch: &mut CycleAnalysis,
) -> Linearisation {
    let u = to_u(e.x);
    let (lo, hi) = (to_u(bounds.lo()), to_u(bounds.hi()));
    let m = e.constraints.len();
    let mut lin = Linearisation {
        r: e.residuals,
        j: [[0.0; 2]; RESIDUALS],
        g: e.constraints.iter().map(|c| c.g() / c.scale()).collect(),
        gj: vec![[0.0; 2]; m],
        gh: vec![[0.0; 2]; m],
        curvature: [0.0; 3],
    };
    // at the extremes' times of e (envelope theorem); a full evaluation where e has none
    let mut at = |x: [f64; 2]| match &e.times {
        Some(t) => problem.evaluate_at_times(x, t),
        None => problem.evaluate_near_limits(x, scratch),
    };
    for k in 0..2 {
        let step = |s: f64| {
            let mut v = u;
            v[k] += s;
            v
        };
        // central differences; at a bound or where one side does not close, the one-sided
        // difference of second order too, (∓3f(x) ± 4f(x ± h) ∓ f(x ± 2h))/2h, where x ± 2h
        // is in the box and closes, else of first order
        let inside = |s: f64| u[k] + s <= hi[k] + 1e-12 && u[k] + s >= lo[k] - 1e-12;
        let mut side = |s: f64| inside(s).then(|| at(to_x(step(s)))).filter(|e| e.closes());
        let (plus, minus) = (side(h[k]), side(-h[k]));
        // (the second differences: of the three points, where there are three)
        let (terms, second): (Stencil, Stencil);
        let (far_plus, far_minus);
        match (&plus, &minus) {
            (Some(p), Some(q)) => {
                terms = vec![(0.5, p), (-0.5, q)];
                second = vec![(1.0, p), (-2.0, e), (1.0, q)];
            }
            (Some(p), None) => {
                far_plus = side(2.0 * h[k]);
                (terms, second) = match &far_plus {
                    Some(p2) => (
                        vec![(-1.5, e), (2.0, p), (-0.5, p2)],
                        vec![(1.0, e), (-2.0, p), (1.0, p2)],
                    ),
                    None => (vec![(-1.0, e), (1.0, p)], Vec::new()),
                };
            }
            (None, Some(q)) => {
                far_minus = side(-2.0 * h[k]);
                (terms, second) = match &far_minus {
                    Some(q2) => (
                        vec![(1.5, e), (-2.0, q), (0.5, q2)],
                        vec![(1.0, e), (-2.0, q), (1.0, q2)],
                    ),
                    None => (vec![(1.0, e), (-1.0, q)], Vec::new()),
                };
            }
            (None, None) => continue,
        }
        for i in 0..RESIDUALS {
            lin.j[i][k] = terms.iter().map(|(w, t)| w * t.residuals[i]).sum::<f64>() / h[k];
        }
        for (j, c) in e.constraints.iter().enumerate() {
            let g: f64 = terms.iter().map(|(w, t)| w * t.constraints[j].g()).sum();
            lin.gj[j][k] = g / (c.scale() * h[k]);
            let g2: f64 = second.iter().map(|(w, t)| w * t.constraints[j].g()).sum();
            lin.gh[j][k] = g2 / (c.scale() * h[k] * h[k]);
        }
    }
    lin
}

/// The merit's curvature that the Gauss–Newton model leaves out where a limit is broken beyond
/// what any step in the trust region can mend: there the merit rises as μ·ĝ does, a smooth
/// function, and without its curvature the model of a point that minimises the violation is
/// linear along the limit, so that every step runs to the trust region's edge and fails (the
/// SQP crept along for 20 iterations on an infeasible patient). Along the last accepted step
/// `secant` = (s, the change of every limit's gradient over it) gives the curvature, the
/// extremes' own motion included; across it, the second differences at the extremes' times.
/// Only what is positive, so that the QP stays convex. A limit that a step can bring back
/// keeps its kink, which the elastic QP models as it is. Returns (c₀₀, c₀₁, c₁₁).
fn limit_curvature(
    lin: &Linearisation,
    trust: [f64; 2],
    penalty: f64,
    secant: Option<&([f64; 2], Vec<[f64; 2]>)>,
) -> [f64; 3] {
    // a limit no step in the trust region can bring back: the merit is μ·ĝ there, smooth
    let weight = |j: usize| {
        if lin.g[j] - reach(lin, j, trust) > 0.0 {
            penalty
        } else {
            0.0
        }
    };
    let weighted = |f: &dyn Fn(usize) -> f64| -> f64 {
        (0..lin.g.len())
            .map(|j| weight(j) * f(j))
            .filter(|v| v.is_finite())
            .sum::<f64>()
    };
    let diagonal = [0, 1].map(|k| weighted(&|j| lin.gh[j][k]).max(0.0));
    // (a step shorter than the differences' own would divide their noise by its length)
    let Some((step, change)) = secant.filter(|(s, _)| s[0].hypot(s[1]) >= SECANT_MIN_STEP) else {
        return [diagonal[0], 0.0, diagonal[1]];
    };
    // along the unit step ŝ: c = ŝᵀΔ∇g / |s|, as c·ŝŝᵀ
    let norm = step[0].hypot(step[1]);
    let dir = [step[0] / norm, step[1] / norm];
    let along = weighted(&|j| (change[j][0] * dir[0] + change[j][1] * dir[1]) / norm).max(0.0);
    // across it, the second differences' diagonal projected on the normal
    let normal = [-dir[1], dir[0]];
    let across = diagonal[0] * normal[0] * normal[0] + diagonal[1] * normal[1] * normal[1];
    let c = |a: usize, b: usize| along * dir[a] * dir[b] + across * normal[a] * normal[b];
    [c(0, 0), c(0, 1), c(1, 1)]
}

/// How far a step within the trust region can move limit `j`'s linearisation.
fn reach(lin: &Linearisation, j: usize, trust: [f64; 2]) -> f64 {
    lin.gj[j][0].abs() * trust[0] + lin.gj[j][1].abs() * trust[1]
}

/// The trust-region QP at a linearisation, elastic or, where that gives the elastic one's
/// answer, plain: returns (step, multipliers of all rows in the elastic QP's layout: the
/// limits', their slacks', the bounds', the trust region's).
fn step_qp(
    lin: &Linearisation,
    u: [f64; 2],
    bounds: &Bounds,
    trust: [f64; 2],
    penalty: f64,
    qp: &mut QpSolver,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let m_all = lin.g.len();
    let kept = far_rows_left_out(lin, trust);
    // where no step is needed to keep the limits (p = 0 holds every row), the elastic QP's
    // optimum is the plain QP's whenever no multiplier reaches the penalty: its slacks are 0
    // (an exact penalty). The plain QP has 2 variables instead of 2 + m, and m + 8 rows
    // instead of 2m + 8: that is most iterations, from a feasible iterate
    if kept.iter().all(|&j| lin.g[j] <= -INSIDE) {
        let plain = step_qp_rows(lin, &kept, Slacks::Plain, u, bounds, trust, penalty, qp);
        if plain.is_ok() {
            return plain;
        }
    }
    let elastic = |rows: &[usize], qp: &mut QpSolver| {
        step_qp_rows(lin, rows, Slacks::Elastic, u, bounds, trust, penalty, qp)
    };
    match elastic(&kept, qp) {
        // the reduced QP is the same problem: if the solver fails on it, it gets the whole one
        Err(_) if kept.len() < m_all => elastic(&(0..m_all).collect::<Vec<_>>(), qp),
        out => out,
    }
}

/// The Gauss–Newton Hessian on (u₀, u₁) with the limits' curvature, as P's columns (upper
/// triangle), and the linear term, both of the step's two variables.
fn objective_model(lin: &Linearisation) -> ([Vec<(usize, f64)>; 2], [f64; 2]) {
    let gn = |a: usize, b: usize| {
        2.0 * (0..RESIDUALS)
            .map(|i| lin.j[i][a] * lin.j[i][b])
            .sum::<f64>()
    };
    let c = lin.curvature;
    let p = [
        vec![(0, gn(0, 0) + c[0] + 1e-9)],
        vec![(0, gn(0, 1) + c[1]), (1, gn(1, 1) + c[2] + 1e-9)],
    ];
    let q = [0, 1].map(|a| 2.0 * (0..RESIDUALS).map(|i| lin.j[i][a] * lin.r[i]).sum::<f64>());
    (p, q)
}

/// The rows of the bounds (n_lo, n_hi, d_lo, d_hi) and of the trust region after `first` rows,
/// as entries of the step's two columns and right-hand sides.
fn box_rows(
    first: usize,
    u: [f64; 2],
    bounds: &Bounds,
    trust: [f64; 2],
    columns: &mut [Vec<(usize, f64)>],
    b: &mut Vec<f64>,
) {
    let (lo, hi) = (to_u(bounds.lo()), to_u(bounds.hi()));
    for k in 0..2 {
        let (bound_row, trust_row) = (first + 2 * k, first + 4 + 2 * k);
        columns[k].extend([
            (bound_row, -1.0),
            (bound_row + 1, 1.0),
            (trust_row, -1.0),
            (trust_row + 1, 1.0),
        ]);
    }
    for k in 0..2 {
        b.extend([(u[k] - lo[k]).max(0.0), (hi[k] - u[k]).max(0.0)]);
    }
    for k in 0..2 {
        b.extend([trust[k], trust[k]]);
    }
}

/// The limits the trust-region QP keeps.
fn far_rows_left_out(lin: &Linearisation, trust: [f64; 2]) -> Vec<usize> {
    // a limit no step in the trust region can bring within INSIDE of its bound is left out:
    // its slack and multiplier are 0 at the optimum, which is the same without it (10 % and
    // 1e-6 of room for the interior-point solver's tolerance on the trust region's rows)
    (0..lin.g.len())
        .filter(|&j| {
            let highest = lin.g[j] + 1.1 * reach(lin, j, trust);
            highest.is_nan() || highest > -INSIDE - 1e-6
        })
        .collect()
}

/// Whether the step's QP has a slack per limit (elastic: it always has a solution) or none
/// (plain: for a linearisation that p = 0 satisfies).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slacks {
    Elastic,
    Plain,
}

/// [`step_qp`] with the limits `kept` only (the others' multipliers are 0). Plain, an error
/// where a limit's multiplier reaches μ (then the elastic QP's optimum is not the plain one's),
/// and each kept slack's multiplier is μ − λ, the elastic QP's at its slack 0.
#[allow(clippy::too_many_arguments)]
fn step_qp_rows(
    lin: &Linearisation,
    kept: &[usize],
    slacks: Slacks,
    u: [f64; 2],
    bounds: &Bounds,
    trust: [f64; 2],
    penalty: f64,
    qp: &mut QpSolver,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let m_all = lin.g.len();
    let m = kept.len();
    let ms = if slacks == Slacks::Elastic { m } else { 0 };
    let nv = 2 + ms;
    // P: the Gauss–Newton Hessian on (u0, u1) only (its upper triangle); the slacks are linear
    let (step_p, step_q) = objective_model(lin);
    let mut p_columns = Vec::from(step_p);
    p_columns.resize(nv, Vec::new());
    let mut q = vec![penalty; nv];
    q[..2].copy_from_slice(&step_q);
    // rows: the limits g + ∇g·p − s ≤ −INSIDE (0..m), the slacks s ≥ 0 (m..m+ms), the bounds
    // n_lo, n_hi, d_lo, d_hi, then the trust region (4 rows each), kept apart so that the
    // bounds' multipliers are the bounds' own
    let mut a_columns: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nv];
    for (k, column) in a_columns.iter_mut().take(2).enumerate() {
        column.reserve(m + 8);
        column.extend(kept.iter().enumerate().map(|(row, &j)| (row, lin.gj[j][k])));
    }
    for j in 0..ms {
        a_columns[2 + j] = vec![(j, -1.0), (m + j, -1.0)];
    }
    // aim a hair inside each limit so that the iterates end feasible, not on the wrong side
    let mut b: Vec<f64> = kept.iter().map(|&j| -lin.g[j] - INSIDE).collect();
    b.extend(std::iter::repeat_n(0.0, ms));
    box_rows(m + ms, u, bounds, trust, &mut a_columns, &mut b);
    let p = csc_from_columns(nv, &p_columns);
    let a = csc_from_columns(b.len(), &a_columns);
    let sol = qp.solve(&p, &q, &a, &b)?;
    if slacks == Slacks::Plain && sol.z[..m].iter().any(|&z| z >= penalty) {
        return Err(PlanError::Qp("a multiplier reaches the penalty".into()));
    }
    // the multipliers in the layout of all the limits: 0 for those left out
    let mut z = vec![0.0; 2 * m_all + 8];
    for (row, &j) in kept.iter().enumerate() {
        z[j] = sol.z[row];
        z[m_all + j] = match slacks {
            Slacks::Elastic => sol.z[m + row],
            Slacks::Plain => penalty - sol.z[row],
        };
    }
    z[2 * m_all..].copy_from_slice(&sol.z[m + ms..]);
    Ok((sol.x, z))
}

fn model_merit(lin: &Linearisation, p: &[f64], penalty: f64) -> f64 {
    let f: f64 = (0..RESIDUALS)
        .map(|i| {
            let v = lin.r[i] + lin.j[i][0] * p[0] + lin.j[i][1] * p[1];
            v * v
        })
        .sum::<f64>()
        + 0.5
            * (lin.curvature[0] * p[0] * p[0]
                + 2.0 * lin.curvature[1] * p[0] * p[1]
                + lin.curvature[2] * p[1] * p[1]);
    let viol: f64 = (0..lin.g.len())
        .map(|j| (lin.g[j] + lin.gj[j][0] * p[0] + lin.gj[j][1] * p[1]).max(0.0))
        .sum();
    f + penalty * viol
}

/// Runs the SQP from `start`, a full evaluation (which should close the loop), within `bounds`.
pub fn run_sqp(
    problem: &Problem,
    start: Evaluation,
    bounds: &Bounds,
    settings: &SqpSettings,
    known_ends: &[End],
    scratch: &mut CycleAnalysis,
    qp: &mut QpSolver,
) -> Result<SqpOutcome> {
    let mu = settings.penalty;
    let mut e = start;
    let mut phi = merit(&e, mu);
    let mut trust = settings.trust_initial;
    let mut converged = false;
    let mut iterations = 0;
    let (lo, hi) = (to_u(bounds.lo()), to_u(bounds.hi()));
    // merit after each accepted step, for the no-progress rule
    let mut accepted = vec![phi];
    // the linearisation at e: a rejected step leaves e, and so it, as they are
    let mut linearised: Option<Linearisation> = None;
    // the last accepted step in u and each limit's gradient where it began
    let mut secant: Option<([f64; 2], Vec<[f64; 2]>)> = None;
    let mut left: Option<([f64; 2], Vec<[f64; 2]>)> = None;
    while iterations < settings.max_iterations && phi.is_finite() {
        iterations += 1;
        let n = accepted.len();
        if n > 5 && accepted[n - 6] - phi <= 1e-7 * (1.0 + phi.abs()) {
            converged = true;
            break;
        }
        let fresh = linearised.is_none();
        let lin = linearised
            .get_or_insert_with(|| linearise(problem, &e, bounds, settings.fd_step, scratch));
        if fresh {
            if let Some((u0, gj0)) = left.take() {
                let u1 = to_u(e.x);
                let change = (lin.gj.iter().zip(&gj0))
                    .map(|(a, b)| [a[0] - b[0], a[1] - b[1]])
                    .collect();
                secant = Some(([u1[0] - u0[0], u1[1] - u0[1]], change));
            }
        }
        lin.curvature = limit_curvature(lin, trust, mu, secant.as_ref());
        let u = to_u(e.x);
        let (z, _) = step_qp(lin, u, bounds, trust, mu, qp)?;
        let pred = phi - model_merit(lin, &z, mu);
        let step = z[0].abs().max(z[1].abs());
        if pred <= 1e-8 * (1.0 + phi.abs()) || step < 1e-7 {
            converged = true;
            break;
        }
        // the interior-point QP may end a rounding error outside the box: clamp into it
        let at = |p: &[f64]| to_x([0, 1].map(|k| (u[k] + p[k]).clamp(lo[k], hi[k])));
        let mut trial = problem.evaluate_near_limits(at(&z), scratch);
        let mut phi_trial = merit(&trial, mu);
        if (phi - phi_trial) / pred <= 0.1 && trial.closes() {
            // second-order correction: the constraints as they are at the trial point, so
            // that a step along a curved limit is not rejected for its curvature (Maratos)
            let mut soc = lin.clone();
            for (j, c) in trial.constraints.iter().enumerate() {
                if c.value.is_finite() {
                    soc.g[j] = c.g() / c.scale() - (lin.gj[j][0] * z[0] + lin.gj[j][1] * z[1]);
                }
            }
            if let Ok((z2, _)) = step_qp(&soc, u, bounds, trust, mu, qp) {
                let t2 = problem.evaluate_near_limits(at(&z2), scratch);
                let phi2 = merit(&t2, mu);
                if phi2 < phi_trial {
                    (trial, phi_trial) = (t2, phi2);
                }
            }
        }
        let ratio = (phi - phi_trial) / pred;
        if ratio > 0.1 {
            left = linearised.take().map(|l| (to_u(e.x), l.gj));
            e = trial;
            phi = phi_trial;
            accepted.push(phi);
            let joins = |end: &End| {
                (0..2).all(|i| (e.x[i] - end.x[i]).abs() <= JOIN[i])
                    && phi >= end.merit
                    && (end.feasible || !is_feasible(&e, bounds))
            };
            if known_ends.iter().any(joins) {
                return Ok(SqpOutcome {
                    eval: e,
                    iterations,
                    converged: false,
                    joined: true,
                });
            }
            if ratio > 0.75 && step >= 0.9 * trust[0].min(trust[1]) {
                trust = [0, 1].map(|k| (2.0 * trust[k]).min(settings.trust_max[k]));
            }
        } else {
            trust = trust.map(|t| 0.5 * t);
            if trust[0] < 1e-6 {
                // no step the QP proposes improves the merit: a stationary point of the
                // merit to this resolution (typically on a kink of a peak)
                converged = true;
                break;
            }
        }
    }
    Ok(SqpOutcome {
        eval: e,
        iterations,
        converged,
        joined: false,
    })
}

/// Multipliers at a point, per natural unit of each constraint (in order), then of the bounds
/// n_lo, n_hi (per deg), d_lo, d_hi (per mm): from the QP there with a wide trust region.
/// Where a bound's two ends coincide only the net multiplier is kept, on its side.
pub fn multipliers_at(
    problem: &Problem,
    e: &Evaluation,
    bounds: &Bounds,
    settings: &SqpSettings,
    scratch: &mut CycleAnalysis,
    qp: &mut QpSolver,
) -> Vec<f64> {
    let m = e.constraints.len();
    let lin = linearise(problem, e, bounds, settings.fd_step, scratch);
    let Ok((_, z)) = step_qp(
        &lin,
        to_u(e.x),
        bounds,
        settings.trust_max,
        settings.penalty,
        qp,
    ) else {
        return vec![0.0; m + 4];
    };
    let mut out: Vec<f64> = (0..m).map(|j| z[j] / e.constraints[j].scale()).collect();
    for (k, unit) in [(0, 1.0), (1, D_SCALE_MM)] {
        let (mut lo, mut hi) = (z[2 * m + 2 * k] / unit, z[2 * m + 2 * k + 1] / unit);
        if (bounds.hi()[k] - bounds.lo()[k]).abs() <= 1e-12 {
            let net = hi - lo;
            (lo, hi) = (net.min(0.0).abs(), net.max(0.0));
        }
        out.push(lo);
        out.push(hi);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Where p = 0 holds every kept limit, the plain QP's step and multipliers are the elastic
    /// QP's (what `step_qp` relies on when it takes the plain one): at the optimum of the
    /// article's subject 6 (190 cm, thigh 550 mm, shank 480 mm), where a limit binds, each
    /// kept limit moved a hair inside so that p = 0 holds it.
    #[test]
    fn the_plain_qp_gives_the_elastic_qps_step_and_multipliers_where_p0_holds() {
        let mut p = crate::PlanParams::default();
        p.subject.height_cm = 190.0;
        p.subject.weight_kg = 77.0;
        p.subject.thigh_mm = Some(550.0);
        p.subject.shank_mm = Some(480.0);
        let req = p.build().expect("valid");
        let (problem, bounds) = (Problem::new(&req), Bounds::of(&req));
        let settings = SqpSettings::default();
        let opt = crate::plan(&req)
            .unwrap()
            .continuous_optimum
            .expect("solved");
        let mut scratch = CycleAnalysis::default();
        let e = problem.evaluate([opt.n, opt.distance_mm], &mut scratch);
        let mut lin = linearise(&problem, &e, &bounds, settings.fd_step, &mut scratch);
        let mut binding = 0;
        for trust in [settings.trust_initial, [0.05, 0.05], settings.trust_max] {
            let kept = far_rows_left_out(&lin, trust);
            for &j in &kept {
                lin.g[j] = lin.g[j].min(-2.0 * INSIDE);
            }
            let mut qp = QpSolver::default();
            let mut step = |slacks| {
                let u = to_u(e.x);
                step_qp_rows(
                    &lin,
                    &kept,
                    slacks,
                    u,
                    &bounds,
                    trust,
                    settings.penalty,
                    &mut qp,
                )
            };
            let (pe, ze) = step(Slacks::Elastic).unwrap();
            let (pp, zp) = step(Slacks::Plain).unwrap();
            for k in 0..2 {
                assert!(
                    (pe[k] - pp[k]).abs() <= 1e-7,
                    "trust {trust:?}: step {pe:?} vs {pp:?}"
                );
            }
            assert_eq!(ze.len(), zp.len());
            for (i, (a, b)) in ze.iter().zip(&zp).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-6 * (1.0 + a.abs()),
                    "trust {trust:?}, row {i}: {a} vs {b}"
                );
            }
            binding += kept.iter().filter(|&&j| ze[j] > 1e-3).count();
        }
        // the comparison covered limits that bind, not only slack ones
        assert!(binding > 0, "no kept limit had a multiplier");
    }

    #[test]
    fn defaults_are_valid_and_each_bad_setting_is_named() {
        assert!(SqpSettings::default().validate().is_ok());
        let d = SqpSettings::default();
        let msg = |s: SqpSettings| s.validate().unwrap_err().to_string();
        assert_eq!(
            msg(SqpSettings {
                max_iterations: 0,
                ..d
            }),
            "max_iterations = 0 is not allowed: must be at least 1"
        );
        assert_eq!(
            msg(SqpSettings {
                fd_step: [0.005, -1.0],
                ..d
            }),
            "fd_step = -1 is not allowed: must be finite and > 0 in both coordinates"
        );
        assert_eq!(
            msg(SqpSettings {
                trust_initial: [3.0, 0.5],
                ..d
            }),
            "trust_initial = 3 is not allowed: must not exceed trust_max in either coordinate"
        );
        assert_eq!(
            msg(SqpSettings {
                penalty: f64::NAN,
                ..d
            }),
            "penalty = NaN is not allowed: must be finite and > 0"
        );
    }
}
