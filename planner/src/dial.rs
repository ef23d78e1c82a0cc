//! The dialled setting (DESIGN §6.1): the plan as the therapist sets it. A seat scale and an
//! amplitude setting have a resolution; a setting on them is safe only if every limit holds
//! over its whole tolerance box (± half a step each way), not just at its centre. The
//! continuous optimum usually sits on a limit, so its rounded value often breaks it.

use rehabplan_model::smoothness::CycleAnalysis;

use crate::bounds::{Bounds, Interval};
use crate::check::is_feasible;
use crate::problem::{Evaluation, Problem, KNEE_ROM_RESIDUAL};

/// Points per side of the tolerance box checked (3: corners, edge midpoints and centre).
const BOX_POINTS: usize = 3;
/// Lattice rings searched around the continuous optimum, in steps, widening in turn.
const RINGS: [i64; 3] = [3, 8, 20];

/// A setting on the device's scales with the box it is safe over.
#[derive(Debug, Clone)]
pub struct Dialled {
    /// The evaluation at the dialled setting.
    pub evaluation: Evaluation,
    /// The tolerance box: the dialled setting ± half a step; every limit holds at its
    /// corners, edge midpoints and centre.
    pub tolerance: Bounds,
}

/// The best dialable setting near `optimum`: on the lattice of `steps` (n [deg], d [mm]),
/// with its tolerance box inside `bounds` and feasible at every checked point, lowest
/// objective first. `None` if no lattice point within [`RINGS`]' widest ring qualifies.
pub fn dial(
    problem: &Problem,
    bounds: &Bounds,
    steps: [f64; 2],
    optimum: [f64; 2],
    scratch: &mut CycleAnalysis,
) -> Option<Dialled> {
    let centre = [0, 1].map(|k| (optimum[k] / steps[k]).round() as i64);
    // lattice indices whose box stays inside the bounds
    let (lo, hi) = (bounds.lo(), bounds.hi());
    let index_range = |k: usize| {
        let first = ((lo[k] + steps[k] / 2.0) / steps[k] - 1e-9).ceil() as i64;
        let last = ((hi[k] - steps[k] / 2.0) / steps[k] + 1e-9).floor() as i64;
        (first, last)
    };
    let ranges = [index_range(0), index_range(1)];
    let mut seen = std::collections::HashSet::new();
    for ring in RINGS {
        // the ring's new points with a lower bound of F: the terms that need no cycle, then,
        // as the point comes up, the screen's and the coarse evaluation's, tighter in turn
        let mut pending: Vec<(f64, [f64; 2], Bound)> = Vec::new();
        for i in (centre[0] - ring).max(ranges[0].0)..=(centre[0] + ring).min(ranges[0].1) {
            for j in (centre[1] - ring).max(ranges[1].0)..=(centre[1] + ring).min(ranges[1].1) {
                if seen.insert((i, j)) {
                    let x = [on_scale(i, steps[0]), on_scale(j, steps[1])];
                    let bound = objective_lower_bound(&problem.evaluate_without_cycle(x));
                    pending.push((bound, x, Bound::CycleFree));
                }
            }
        }
        // the ring's feasible points in order of F, as if all were evaluated in full and
        // sorted: a point is evaluated only when its lower bound is below every F known, and
        // the lowest F known is taken when no bound is below it (the lowest last)
        pending.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut known: Vec<Evaluation> = Vec::new();
        loop {
            let lowest = (0..known.len())
                .min_by(|&a, &b| known[a].objective().total_cmp(&known[b].objective()));
            let next_bound = pending.last().map_or(f64::INFINITY, |p| p.0);
            match lowest {
                Some(l) if known[l].objective() <= next_bound => {
                    let e = known.swap_remove(l);
                    let tolerance = tolerance_box(e.x, steps);
                    if box_holds(problem, &tolerance, scratch) {
                        return Some(Dialled {
                            evaluation: e,
                            tolerance,
                        });
                    }
                }
                _ => match pending.pop() {
                    // the screen and the coarse evaluation err only towards feasible (their
                    // samples are subsets of the full ones): a point they reject is infeasible
                    Some((_, x, Bound::CycleFree)) => {
                        if let Some(screen) = problem.screen(x, bounds, scratch) {
                            insert_by_bound(&mut pending, &screen, Bound::Screen);
                        }
                    }
                    Some((_, x, Bound::Screen)) => {
                        let coarse = problem.evaluate_coarse(x, scratch);
                        if is_feasible(&coarse, bounds) {
                            insert_by_bound(&mut pending, &coarse, Bound::Coarse);
                        }
                    }
                    Some((_, x, Bound::Coarse)) => {
                        let e = problem.evaluate(x, scratch);
                        if is_feasible(&e, bounds) {
                            known.push(e);
                        }
                    }
                    None => break,
                },
            }
        }
    }
    None
}

/// Which evaluation a candidate's lower bound of F comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Bound {
    /// The terms of F that need no cycle: the screen is to come.
    CycleFree,
    /// The screen's: the coarse evaluation is to come.
    Screen,
    /// The coarse evaluation's, a tighter one (more samples of the ankle's arc).
    Coarse,
}

/// Puts a candidate back into `pending` (highest bound first) with the bound of its partial
/// evaluation `e`, the tier after it to come.
fn insert_by_bound(pending: &mut Vec<(f64, [f64; 2], Bound)>, e: &Evaluation, tier: Bound) {
    let bound = objective_lower_bound(e);
    let at = pending.partition_point(|p| p.0 > bound);
    pending.insert(at, (bound, e.x, tier));
}

/// A lower bound of the full objective F from a partial evaluation (a screen, a coarse one or
/// the cycle-free terms): F without the knee ROM term (≥ 0, and a sampled knee range is no
/// bound of the full one). Every other term is equal or, the ankle arc's cost, no larger (the
/// arc is sampled on a subset of the full samples, so at most the refined one; 0 without a
/// cycle); 1e-9 relative below, for the rounding of the two simulations.
fn objective_lower_bound(sampled: &Evaluation) -> f64 {
    let f: f64 = sampled
        .residuals
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != KNEE_ROM_RESIDUAL)
        .map(|(_, r)| r * r)
        .sum();
    f - 1e-9 * (1.0 + f)
}

/// The `i`-th mark of a scale of resolution `step`, as the decimal a therapist reads (6.8,
/// not 6.800000000000001).
fn on_scale(i: i64, step: f64) -> f64 {
    (i as f64 * step * 1e9).round() / 1e9
}

/// The box ± half a step around `x`.
pub fn tolerance_box(x: [f64; 2], steps: [f64; 2]) -> Bounds {
    let side = |k: usize| Interval {
        lo: x[k] - steps[k] / 2.0,
        hi: x[k] + steps[k] / 2.0,
    };
    Bounds {
        n: side(0),
        distance_mm: side(1),
    }
}

/// The points of `tolerance` that are checked: a [`BOX_POINTS`]² grid over it.
pub fn box_points(tolerance: &Bounds) -> impl Iterator<Item = [f64; 2]> + '_ {
    let at = |i: &Interval, k: usize| i.lo + (i.hi - i.lo) * k as f64 / (BOX_POINTS - 1) as f64;
    (0..BOX_POINTS).flat_map(move |a| {
        (0..BOX_POINTS).map(move |b| [at(&tolerance.n, a), at(&tolerance.distance_mm, b)])
    })
}

/// Whether every limit holds at every checked point of `tolerance` (the box is its own bound)
/// but its centre, the candidate, which the caller has already found feasible.
fn box_holds(problem: &Problem, tolerance: &Bounds, scratch: &mut CycleAnalysis) -> bool {
    const CENTRE: usize = BOX_POINTS * BOX_POINTS / 2;
    box_points(tolerance)
        .enumerate()
        .filter(|(k, _)| *k != CENTRE)
        .all(|(_, x)| is_feasible(&problem.evaluate(x, scratch), tolerance))
}
