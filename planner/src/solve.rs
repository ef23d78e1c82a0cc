//! Finding the best setting in a box: a scan (the cheapest evaluation on a grid) seeds SQP
//! runs from the best distinct starts (a run that reaches an earlier end stops there, and so
//! do the starts: two that agree leave the rest unrun); the
//! winner, a full evaluation as every candidate is, is checked and, if its SQP did not
//! converge, polished on the feasible set. Solving knows nothing of explanations; `explain`
//! re-solves relaxed requests through it.

use rehabplan_model::smoothness::CycleAnalysis;

use crate::bounds::Bounds;
use crate::check::{holds_where_known, is_feasible};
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
    let mu = settings.penalty;
    let points: Vec<[f64; 2]> = grid_points(bounds, SEED_GRID).collect();
    // starts: the seed, then the best feasible points, else the least violating ones that close
    let mut ranked = Ranking::new(problem, bounds, &points, mu, &mut scratch).peekable();
    let scan_best = ranked.peek().copied();
    let starts = distinct_starts(seed, ranked);

    // every SQP end and the scan's best compete: feasible first, then the lower merit
    let mut candidates: Vec<(Evaluation, usize, bool)> = Vec::new();
    // a later start that reaches an earlier converged end, no better than it, stops there: it
    // would end there too
    let mut ends: Vec<End> = Vec::new();
    // the scan's best, evaluated in full: a start (the first unless there is a seed) and a
    // candidate of its own
    let scan_best = scan_best.map(|x| problem.evaluate_near_limits(x, &mut scratch));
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
                problem.evaluate_near_limits(points[0], &mut scratch),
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

/// The seed, then the `ranked` points that lie apart from every start taken, up to
/// [`STARTS`] (taking no more of `ranked` than that needs).
fn distinct_starts(
    seed: Option<[f64; 2]>,
    ranked: impl Iterator<Item = [f64; 2]>,
) -> Vec<[f64; 2]> {
    let mut starts: Vec<[f64; 2]> = seed.into_iter().collect();
    let wanted = STARTS + usize::from(seed.is_some());
    if starts.len() == wanted {
        return starts;
    }
    for x in ranked {
        let apart =
            |s: &[f64; 2]| (s[0] - x[0]).abs() >= APART[0] || (s[1] - x[1]).abs() >= APART[1];
        if starts.iter().all(apart) {
            starts.push(x);
            // (not one point more: the next may be the whole grid's screens)
            if starts.len() == wanted {
                break;
            }
        }
    }
    starts
}

/// The seeding scan's points that close, as starts are taken from them: the feasible ones
/// first, then the others, each group by the screen's merit (among equals in grid order).
/// Lazily: every point's kinematics first (its objective, the limits they decide, and so a
/// lower bound of its merit), its dynamics only when no feasible point known has a lower
/// merit than that bound. A few screens instead of the grid's, the same order; the grid in
/// full only once the feasible points are used up.
struct Ranking<'a, 'p> {
    problem: &'a Problem<'p>,
    bounds: &'a Bounds,
    points: &'a [[f64; 2]],
    penalty: f64,
    scratch: &'a mut CycleAnalysis,
    /// The points whose kinematics keep their limits, not screened yet: (lower bound of the
    /// merit, index), the highest first.
    pending: Vec<(f64, usize)>,
    /// The feasible points screened and not yet taken: (merit, index).
    feasible: Vec<(f64, usize)>,
    /// The infeasible points that close among those screened: (merit, index); once the
    /// feasible points are taken, every one of the grid's, the highest merit first.
    infeasible: Vec<(f64, usize)>,
    /// Which points were screened.
    screened: Vec<bool>,
    /// Whether the feasible points are taken and `infeasible` holds the grid's.
    feasible_taken: bool,
    /// Points screened (with their dynamics) so far.
    screens: usize,
}

impl<'a, 'p> Ranking<'a, 'p> {
    fn new(
        problem: &'a Problem<'p>,
        bounds: &'a Bounds,
        points: &'a [[f64; 2]],
        penalty: f64,
        scratch: &'a mut CycleAnalysis,
    ) -> Self {
        let mut pending: Vec<(f64, usize)> = (points.iter().enumerate())
            .filter_map(|(i, &x)| {
                let k = problem.screen_kinematics(x, scratch)?;
                // (merit's penalty on the limits known: the peaks' add to it)
                let bound = k.objective() + penalty * k.violation();
                holds_where_known(&k, bounds).then_some((bound, i))
            })
            .collect();
        pending.sort_by(|a, b| by_value_then_index(b, a));
        Ranking {
            problem,
            bounds,
            points,
            penalty,
            scratch,
            pending,
            feasible: Vec::new(),
            infeasible: Vec::new(),
            screened: vec![false; points.len()],
            feasible_taken: false,
            screens: 0,
        }
    }

    /// Screens point `i` into `feasible` or, if it closes, `infeasible`.
    fn screen(&mut self, i: usize) {
        self.screens += 1;
        self.screened[i] = true;
        let e = self.problem.evaluate_screen(self.points[i], self.scratch);
        let keyed = (merit(&e, self.penalty), i);
        if is_feasible(&e, self.bounds) {
            self.feasible.push(keyed);
        } else if e.closes() {
            self.infeasible.push(keyed);
        }
    }
}

/// (value, index) pairs in order of value, then of index.
fn by_value_then_index(a: &(f64, usize), b: &(f64, usize)) -> std::cmp::Ordering {
    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
}

impl Iterator for Ranking<'_, '_> {
    type Item = [f64; 2];

    fn next(&mut self) -> Option<[f64; 2]> {
        while !self.feasible_taken {
            let lowest = (0..self.feasible.len())
                .min_by(|&a, &b| by_value_then_index(&self.feasible[a], &self.feasible[b]));
            if let Some(l) = lowest {
                let below_every_bound = self.pending.last().is_none_or(|p| {
                    by_value_then_index(&self.feasible[l], p) == std::cmp::Ordering::Less
                });
                if below_every_bound {
                    return Some(self.points[self.feasible.swap_remove(l).1]);
                }
            }
            match self.pending.pop() {
                Some((_, i)) => self.screen(i),
                None => {
                    // the points not screened yet: feasible ones are not among them
                    for i in 0..self.points.len() {
                        if !self.screened[i] {
                            self.screen(i);
                        }
                    }
                    self.infeasible.sort_by(|a, b| by_value_then_index(b, a));
                    self.feasible_taken = true;
                }
            }
        }
        let (_, i) = self.infeasible.pop()?;
        Some(self.points[i])
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::request::PlanParams;
    use rehabplan_model::smoothness::PeakQuantity;

    /// The order of the whole grid screened and sorted, as the scan once took it.
    fn sorted_grid(problem: &Problem, bounds: &Bounds, penalty: f64) -> Vec<[f64; 2]> {
        let grid = screened(problem, bounds, SEED_GRID, &mut CycleAnalysis::default());
        let mut keyed: Vec<(bool, f64, [f64; 2])> = (grid.iter().filter(|e| e.closes()))
            .map(|e| (!is_feasible(e, bounds), merit(e, penalty), e.x))
            .collect();
        keyed.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
        keyed.into_iter().map(|k| k.2).collect()
    }

    #[test]
    fn the_lazy_ranking_is_the_sorted_grid_and_screens_a_few_points_for_the_starts() {
        // 150-195 cm on each limit set: grids without a feasible point, with a few and with
        // many, in full and as far as the starts take them
        // (lazy_starts: the starts taken before every point whose kinematics hold was screened)
        let (mut without, mut lazy_starts) = (0, 0);
        for height_cm in (150..=195).step_by(5) {
            for limits in crate::LimitSetName::ALL {
                let mut p = PlanParams::default();
                (p.subject.height_cm, p.limit_set) = (height_cm as f64, Some(limits));
                let req = p.build().expect("valid");
                let (problem, bounds) = (Problem::new(&req), Bounds::of(&req));
                let penalty = SqpSettings::default().penalty;
                let points: Vec<[f64; 2]> = grid_points(&bounds, SEED_GRID).collect();
                let sorted = sorted_grid(&problem, &bounds, penalty);
                let mut scratch = CycleAnalysis::default();
                let ranking = Ranking::new(&problem, &bounds, &points, penalty, &mut scratch);
                assert_eq!(
                    ranking.collect::<Vec<_>>(),
                    sorted,
                    "{height_cm} cm, {limits:?}"
                );

                let mut scratch = CycleAnalysis::default();
                let mut ranking = Ranking::new(&problem, &bounds, &points, penalty, &mut scratch);
                let kinematic = ranking.pending.len();
                let starts = distinct_starts(None, ranking.by_ref());
                assert_eq!(starts, distinct_starts(None, sorted.into_iter()));
                if !ranking.feasible_taken {
                    // (the points whose kinematics hold, not all of them)
                    assert!(ranking.screens <= kinematic);
                    lazy_starts += usize::from(ranking.screens < kinematic);
                } else {
                    without += usize::from(starts.is_empty());
                }
            }
        }
        assert!(without > 0 && lazy_starts >= 8, "{without} {lazy_starts}");
    }

    #[test]
    fn a_feasible_point_inside_the_tolerance_waits_for_the_lower_merits() {
        // (a review's case) at 180.785 cm with the shank's rate limited a hair below its
        // value at [7°, 600 mm], that point is feasible within the tolerance (0.9e-6 past the
        // limit), with the lowest bound of its merit (47.784) but a merit (47.874) above that
        // of [7°, 650 mm] (47.850): taken as soon as it is screened, it would come first
        let mut p = PlanParams::default();
        p.subject.height_cm = 180.785;
        let shank_rate = PeakQuantity::SegmentVel(rehabplan_model::smoothness::Segment::Shank);
        p.limit_overrides = vec![(shank_rate, 31.752333033713015)];
        let req = p.build().expect("valid");
        let (problem, bounds) = (Problem::new(&req), Bounds::of(&req));
        let penalty = SqpSettings::default().penalty;
        let points: Vec<[f64; 2]> = grid_points(&bounds, SEED_GRID).collect();
        let mut scratch = CycleAnalysis::default();
        let within_tolerance = problem.evaluate_screen([7.0, 600.0], &mut scratch);
        assert!(is_feasible(&within_tolerance, &bounds) && within_tolerance.violation() > 0.0);
        let lazy: Vec<[f64; 2]> =
            Ranking::new(&problem, &bounds, &points, penalty, &mut scratch).collect();
        assert_eq!(lazy, sorted_grid(&problem, &bounds, penalty));
        assert_eq!(lazy[..2], [[7.0, 650.0], [7.0, 600.0]]);
    }
}
