//! Finding the best setting in a box: a scan (the cheapest evaluation on a grid) seeds SQP
//! runs from the best distinct starts (a run that reaches an earlier end stops there, and so
//! do the starts: two that agree leave the rest unrun); the
//! winner, a full evaluation as every candidate is, is checked and, if its SQP did not
//! converge, polished on the feasible set. Solving knows nothing of explanations; `explain`
//! re-solves relaxed requests through it.

use rehabplan_model::smoothness::CycleAnalysis;

use crate::bounds::Bounds;
use crate::check::is_feasible;
use crate::error::Result;
use crate::problem::{Evaluation, Problem};
use crate::qp::QpSolver;
use crate::sqp::{merit, run_sqp, End, SqpSettings};

/// A grid over a box: `n` values of n (its ends included, n ≥ 2) by distances at most `d_mm`
/// apart; the two below are the only ones.
#[derive(Debug, Clone, Copy)]
pub struct Grid {
    n: usize,
    d_mm: f64,
}

/// The seeding scan's grid: a ranking of SQP starts.
pub const SEED_GRID: Grid = Grid { n: 5, d_mm: 50.0 };
/// The grid that the advice's screens and an infeasible plan's reasons search, finer.
pub const SEARCH_GRID: Grid = Grid { n: 9, d_mm: 25.0 };
/// SQP runs from at most this many distinct starts.
const STARTS: usize = 3;
/// Starts closer than this in n [deg] and in d [mm] are one start.
const APART: [f64; 2] = [1.0, 50.0];

/// The best setting found in a box.
#[derive(Debug, Clone)]
pub struct Solution {
    /// The setting's evaluation, a full one at the setting itself.
    pub evaluation: Evaluation,
    /// SQP iterations of the winning start.
    pub iterations: usize,
    /// Whether every limit and bound holds at the setting.
    pub feasible: bool,
    /// Whether the SQP's stopping rules or the polish's resolution were reached.
    pub converged: bool,
}

/// `grid` over a box, screened ([`Problem::evaluate_screen`]): a ranking or a bound, never a
/// result.
pub fn screened(
    problem: &Problem,
    bounds: &Bounds,
    grid: Grid,
    scratch: &mut CycleAnalysis,
) -> Vec<Evaluation> {
    grid_points(bounds, grid)
        .map(|x| problem.evaluate_screen(x, scratch))
        .collect()
}

/// The points of `grid` over a box.
pub fn grid_points(bounds: &Bounds, grid: Grid) -> impl Iterator<Item = [f64; 2]> {
    let (lo, hi) = (bounds.lo(), bounds.hi());
    let nd = (((hi[1] - lo[1]) / grid.d_mm).ceil() as usize).max(1);
    (0..grid.n).flat_map(move |i| {
        let n = lo[0] + (hi[0] - lo[0]) * i as f64 / (grid.n - 1) as f64;
        (0..=nd).map(move |k| [n, lo[1] + (hi[1] - lo[1]) * k as f64 / nd as f64])
    })
}

/// Solves `problem` within `bounds`; `seed` is an extra first start (a plan being explained,
/// which stays feasible when one of its limits is relaxed). `qp` is reused across the runs.
pub fn solve(
    problem: &Problem,
    bounds: &Bounds,
    settings: &SqpSettings,
    seed: Option<[f64; 2]>,
    qp: &mut QpSolver,
) -> Result<Solution> {
    settings.validate()?;
    let mut scratch = CycleAnalysis::default();
    let grid = screened(problem, bounds, SEED_GRID, &mut scratch);
    let mu = settings.penalty;

    // starts: the seed, then the best feasible points, else the least violating ones that close
    // (each point's key once, not at every comparison)
    let mut keyed: Vec<(bool, f64, &Evaluation)> = (grid.iter().filter(|e| e.closes()))
        .map(|e| (!is_feasible(e, bounds), merit(e, mu), e))
        .collect();
    keyed.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let ranked: Vec<&Evaluation> = keyed.into_iter().map(|(_, _, e)| e).collect();
    let starts = distinct_starts(seed, &ranked);

    // every SQP end and the scan's best compete: feasible first, then the lower merit
    let mut candidates: Vec<(Evaluation, usize, bool)> = Vec::new();
    // a later start that reaches an earlier converged end, no better than it, stops there: it
    // would end there too
    let mut ends: Vec<End> = Vec::new();
    // the scan's best, evaluated in full: a start (the first unless there is a seed) and a
    // candidate of its own
    let scan_best = ranked
        .first()
        .map(|g| problem.evaluate_near_limits(g.x, &mut scratch));
    for s in &starts {
        let start = match &scan_best {
            Some(b) if b.x.map(f64::to_bits) == s.map(f64::to_bits) => b.clone(),
            _ => problem.evaluate_near_limits(*s, &mut scratch),
        };
        let out = run_sqp(problem, start, bounds, settings, &ends, &mut scratch, qp)?;
        if out.joined {
            // two starts agree on an end: the scan's next-best start would most likely end
            // there too. A heuristic, checked only on the 1,000-patient cohort (where even one
            // start gives the same plans): a third basin would go unseen. Safety does not rest
            // on it: every candidate is a full evaluation, checked as it is
            break;
        }
        if out.converged {
            ends.push(End {
                x: out.eval.x,
                merit: merit(&out.eval, mu),
                feasible: is_feasible(&out.eval, bounds),
            });
        }
        candidates.push((out.eval, out.iterations, out.converged));
    }
    if let Some(b) = scan_best {
        candidates.push((b, 0, false));
    }
    let better = |a: &Evaluation, b: &Evaluation| {
        let (fa, fb) = (is_feasible(a, bounds), is_feasible(b, bounds));
        (fa && !fb) || (fa == fb && merit(a, mu) < merit(b, mu))
    };
    let (best, iterations, sqp_converged) = candidates
        .into_iter()
        .reduce(|a, b| if better(&b.0, &a.0) { b } else { a })
        .unwrap_or_else(|| {
            (
                problem.evaluate_near_limits(grid[0].x, &mut scratch),
                0,
                false,
            )
        });
    // every candidate is a full evaluation at its own setting: checked as it is
    let mut evaluation = best;
    let feasible = is_feasible(&evaluation, bounds);
    let mut stationary = false;
    // the polish is for an SQP that ran out of iterations (or a start the scan gave)
    if feasible && !sqp_converged {
        (evaluation, stationary) = polish(problem, evaluation, bounds, &mut scratch);
    }
    Ok(Solution {
        evaluation,
        iterations,
        feasible,
        converged: stationary || sqp_converged,
    })
}

/// The seed, then the ranked points that lie apart from every start taken, up to [`STARTS`].
fn distinct_starts(seed: Option<[f64; 2]>, ranked: &[&Evaluation]) -> Vec<[f64; 2]> {
    let mut starts: Vec<[f64; 2]> = seed.into_iter().collect();
    let wanted = STARTS + usize::from(seed.is_some());
    for e in ranked {
        if starts.len() == wanted {
            break;
        }
        let apart =
            |s: &[f64; 2]| (s[0] - e.x[0]).abs() >= APART[0] || (s[1] - e.x[1]).abs() >= APART[1];
        if starts.iter().all(apart) {
            starts.push(e.x);
        }
    }
    starts
}

/// Compass search on the feasible set from a feasible `e`: steps of (0.05°, 5 mm) in the eight
/// axis and diagonal directions, halved down to (1e-4°, 0.01 mm); a move is taken when it stays
/// feasible and lowers F. Returns the end point and whether it is stationary to that
/// resolution (false if the evaluation budget ran out first).
fn polish(
    problem: &Problem,
    mut e: Evaluation,
    bounds: &Bounds,
    scratch: &mut CycleAnalysis,
) -> (Evaluation, bool) {
    const BUDGET: usize = 600;
    const DIRECTIONS: [(f64, f64); 8] = [
        (1.0, 0.0),
        (-1.0, 0.0),
        (0.0, 1.0),
        (0.0, -1.0),
        (1.0, 1.0),
        (1.0, -1.0),
        (-1.0, 1.0),
        (-1.0, -1.0),
    ];
    let (lo, hi) = (bounds.lo(), bounds.hi());
    let mut step = [0.05, 5.0];
    let mut used = 0;
    while step[0] >= 1e-4 {
        let mut moved = false;
        for (dn, dd) in DIRECTIONS {
            if used == BUDGET {
                return (e, false);
            }
            let x = [
                (e.x[0] + dn * step[0]).clamp(lo[0], hi[0]),
                (e.x[1] + dd * step[1]).clamp(lo[1], hi[1]),
            ];
            used += 1;
            let t = problem.evaluate_near_limits(x, scratch);
            if is_feasible(&t, bounds)
                && t.objective() < e.objective() - 1e-12 * (1.0 + e.objective())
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
