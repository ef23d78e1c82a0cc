//! The dialled setting (DESIGN §6.1): the plan as the therapist sets it. A seat scale and an
//! amplitude setting have a resolution; a setting on them is safe only if every limit holds
//! over its whole tolerance box (± half a step each way), not just at its centre. The
//! continuous optimum usually sits on a limit, so its rounded value often breaks it.

use std::collections::{HashMap, HashSet};

use rehabplan_model::smoothness::CycleAnalysis;

use crate::bounds::{Bounds, Interval};
use crate::check::is_feasible;
use crate::problem::{Evaluation, Problem, KNEE_ROM_RESIDUAL, RESIDUALS};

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
    let mut seen = HashSet::new();
    // the box points judged so far: neighbouring boxes share their edges
    let mut judged = Judged::new();
    for (r, ring) in RINGS.into_iter().enumerate() {
        // the ring's new points with a lower bound of F: the terms that need no cycle, then,
        // as the point comes up, the screen's and the coarse evaluation's, tighter in turn
        let mut pending: Vec<(f64, [f64; 2], Bound)> = Vec::new();
        for i in (centre[0] - ring).max(ranges[0].0)..=(centre[0] + ring).min(ranges[0].1) {
            for j in (centre[1] - ring).max(ranges[1].0)..=(centre[1] + ring).min(ranges[1].1) {
                if seen.insert((i, j)) {
                    let x = [on_scale(i, steps[0]), on_scale(j, steps[1])];
                    let bound = objective_lower_bound(&problem.cycle_free_residuals(x));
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
                    if box_holds(problem, &tolerance, &mut judged, scratch) {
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
                        // beyond the first ring, where nothing could be dialled, the feasible
                        // region is most likely narrow: a box corner the screen rejects
                        // rejects up to four candidates for one screen
                        if r > 0 && !corners_may_hold(problem, x, steps, &mut judged, scratch) {
                            continue;
                        }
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
                        let e = problem.evaluate_near_limits(x, scratch);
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
    let bound = objective_lower_bound(&e.residuals);
    let at = pending.partition_point(|p| p.0 > bound);
    pending.insert(at, (bound, e.x, tier));
}

/// A lower bound of the full objective F from the residuals of a partial evaluation (a screen,
/// a coarse one or the cycle-free terms): F without the knee ROM term (≥ 0, and a sampled knee
/// range is no bound of the full one). Every other term is equal or, the ankle arc's cost, no
/// larger (the arc is sampled on a subset of the full samples, so at most the refined one; 0
/// without a cycle); 1e-9 relative below, for the rounding of the two simulations.
fn objective_lower_bound(residuals: &[f64; RESIDUALS]) -> f64 {
    let f: f64 = residuals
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
    decimal(i as f64 * step)
}

/// `v` rounded to 1e-9: a mark of a scale, or a half-mark of a step with at most eight
/// decimals (a multiple of 2e-9, as every real scale's is).
fn decimal(v: f64) -> f64 {
    (v * 1e9).round() / 1e9
}

/// The box ± half a step around `x`, its edges the half-marks' decimals (6.85, not
/// 6.8500000000000005): neighbouring boxes share an edge exactly (for a step of more
/// decimals they may not, and the dial then judges their points once per box).
pub fn tolerance_box(x: [f64; 2], steps: [f64; 2]) -> Bounds {
    let side = |k: usize| Interval {
        lo: decimal(x[k] - steps[k] / 2.0),
        hi: decimal(x[k] + steps[k] / 2.0),
    };
    Bounds {
        n: side(0),
        distance_mm: side(1),
    }
}

/// The points of `tolerance` that are checked: a [`BOX_POINTS`]² grid over it, its ends the
/// box's own edges.
pub fn box_points(tolerance: &Bounds) -> impl Iterator<Item = [f64; 2]> + '_ {
    let at = |i: &Interval, k: usize| match k {
        0 => i.lo,
        k if k == BOX_POINTS - 1 => i.hi,
        k => i.lo + (i.hi - i.lo) * k as f64 / (BOX_POINTS - 1) as f64,
    };
    (0..BOX_POINTS).flat_map(move |a| {
        (0..BOX_POINTS).map(move |b| [at(&tolerance.n, a), at(&tolerance.distance_mm, b)])
    })
}

/// What is known of a box point (by its coordinates' bits: a corner is shared by four boxes,
/// an edge midpoint by two).
type Judged = HashMap<[u64; 2], Known>;

/// What a box point's evaluations found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Known {
    /// A limit breaks there: every box through it fails.
    Breaks,
    /// The screen passed it (it may still break a limit).
    Screened,
    /// Every limit holds there, in full.
    Holds,
}

fn key(x: [f64; 2]) -> [u64; 2] {
    x.map(f64::to_bits)
}

/// Whether every limit holds at every checked point of `tolerance` (the box is its own bound)
/// but its centre, the candidate, which the caller has already found feasible. Points judged
/// for another box are not evaluated again.
fn box_holds(
    problem: &Problem,
    tolerance: &Bounds,
    judged: &mut Judged,
    scratch: &mut CycleAnalysis,
) -> bool {
    const CENTRE: usize = BOX_POINTS * BOX_POINTS / 2;
    box_points(tolerance)
        .enumerate()
        .filter(|(k, _)| *k != CENTRE)
        .all(|(_, x)| match judged.get(&key(x)) {
            Some(Known::Breaks) => false,
            Some(Known::Holds) => true,
            Some(Known::Screened) | None => {
                let holds = is_feasible(&problem.evaluate_near_limits(x, scratch), tolerance);
                let known = if holds { Known::Holds } else { Known::Breaks };
                judged.insert(key(x), known);
                holds
            }
        })
}

/// Whether the box around the lattice point `x` may hold as far as its corners tell: false if
/// one is known to break a limit, or if the screen rejects its [`shared_corner`] (the box is
/// the screen's bound; the screen errs only towards feasible). Where nothing can be dialled,
/// one screen then rejects four boxes.
fn corners_may_hold(
    problem: &Problem,
    x: [f64; 2],
    steps: [f64; 2],
    judged: &mut Judged,
    scratch: &mut CycleAnalysis,
) -> bool {
    let tolerance = &tolerance_box(x, steps);
    if corners(tolerance)
        .iter()
        .any(|&c| judged.get(&key(c)) == Some(&Known::Breaks))
    {
        return false;
    }
    let corner = shared_corner(x, steps, tolerance);
    if judged.contains_key(&key(corner)) {
        return true;
    }
    let passes = problem.screen(corner, tolerance, scratch).is_some();
    let known = if passes {
        Known::Screened
    } else {
        Known::Breaks
    };
    judged.insert(key(corner), known);
    passes
}

/// The four corners of a box.
fn corners(b: &Bounds) -> [[f64; 2]; 4] {
    let (lo, hi) = (b.lo(), b.hi());
    [lo, [lo[0], hi[1]], [hi[0], lo[1]], hi]
}

/// The corner of the box `tolerance` around the lattice point `x` that the three other boxes
/// through it pick too: on each scale, of the box's edges at half-marks 2i − 1 and 2i + 1
/// (lattice index i), the one ≡ 1 mod 4.
fn shared_corner(x: [f64; 2], steps: [f64; 2], tolerance: &Bounds) -> [f64; 2] {
    let (lo, hi) = (tolerance.lo(), tolerance.hi());
    [0, 1].map(|k| {
        let odd = (x[k] / steps[k]).round() as i64 % 2 != 0;
        if odd {
            lo[k]
        } else {
            hi[k]
        }
    })
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::*;

    /// Steps a device's scales may have (the inputs allow 0.01–1° and 0.1–50 mm).
    const STEPS: [f64; 8] = [0.01, 0.05, 0.1, 0.25, 0.3, 1.0, 5.0, 2.5];

    #[test]
    fn neighbouring_boxes_share_their_edges_bit_for_bit() {
        // what lets the dial judge a box point once for every box through it
        for step in STEPS {
            for i in -50..400 {
                let (a, b) = (on_scale(i, step), on_scale(i + 1, step));
                let (left, right) = (
                    tolerance_box([a, a], [step, step]),
                    tolerance_box([b, b], [step, step]),
                );
                assert_eq!(
                    left.n.hi.to_bits(),
                    right.n.lo.to_bits(),
                    "step {step}, i {i}"
                );
                // and the checked points' ends are the edges themselves
                let ends: Vec<[f64; 2]> = box_points(&left).collect();
                assert_eq!(key(ends[0]), key(left.lo()));
                assert_eq!(key(ends[BOX_POINTS * BOX_POINTS - 1]), key(left.hi()));
            }
        }
    }

    #[test]
    fn each_shared_corner_is_picked_by_the_four_boxes_through_it() {
        for step in STEPS {
            let steps = [step, 2.0 * step];
            let mut picked: HashMap<[u64; 2], usize> = HashMap::new();
            for i in -20..20 {
                for j in -20..20 {
                    let x = [on_scale(i, steps[0]), on_scale(j, steps[1])];
                    let t = tolerance_box(x, steps);
                    let c = shared_corner(x, steps, &t);
                    assert!(
                        corners(&t).contains(&c),
                        "step {step}: {c:?} not a corner of {t:?}"
                    );
                    *picked.entry(key(c)).or_default() += 1;
                }
            }
            // away from the edge of the patch, every corner picked is picked four times
            let inner = picked
                .iter()
                .filter(|(k, _)| {
                    let c = k.map(f64::from_bits);
                    (0..2).all(|m| c[m].abs() < 18.0 * steps[m])
                })
                .map(|(_, n)| *n);
            assert!(inner.clone().count() > 0);
            assert!(inner.into_iter().all(|n| n == 4), "step {step}");
        }
    }
}
