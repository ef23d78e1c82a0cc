//! Why a plan is what it is: binding limits in words, with what relaxing them would do, and
//! the limit that makes a request infeasible.

use rehabplan_model::smoothness::{CycleAnalysis, CLINICAL_N_CAP_DEG};

use rehabplan_fits::{Feature, PatientFeatures};

use crate::bounds::{Bounds, Interval};
use crate::check::{is_feasible, violations};
use crate::error::Result;
use crate::limit::{Limit, Sense};
use crate::outcome::{Binding, Plan, PlanStatus, Setting};
use crate::problem::{Evaluation, Problem};
use crate::qp::QpSolver;
use crate::request::{Explain, PlanRequest};
use crate::solve::{grid_points, screened, solve, SEARCH_GRID};
use crate::sqp::{multipliers_at, run_sqp, SqpSettings};

/// Cautions about a setting's numbers that a therapist should read with them: a patient
/// outside the cohort the error model learnt from, a predicted error below 0.
pub fn warnings(req: &PlanRequest, e: &Evaluation) -> Vec<String> {
    let mut out = Vec::new();
    let model = &req.params.model;
    let s = &req.subject;
    let patient = PatientFeatures {
        height_cm: s.height_m * 100.0,
        weight_kg: s.weight_kg,
        n: e.x[0],
        distance_mm: e.x[1],
    };
    // only the features whose effect the data taught: the others are the prior's anyway
    for (f, name, unit) in [
        (Feature::HeightCm, "height", "cm"),
        (Feature::WeightKg, "weight", "kg"),
        (Feature::Bmi, "BMI", "kg/m2"),
    ] {
        let (Some((lo, hi)), true) = (model.cohort_range(f), model.learnt_from_data(f)) else {
            continue;
        };
        let v = patient.value(f);
        if v < lo || v > hi {
            out.push(format!(
                "{name} {v:.1} {unit} is outside the cohort's {lo:.1}-{hi:.1} {unit} ({} rows): the predicted errors extrapolate the fit",
                model.rows()
            ));
        }
    }
    for (joint, p) in ["hip", "knee"].iter().zip(&e.predicted) {
        if p.mean_pct < 0.0 {
            out.push(format!(
                "the linear error model predicts less than 0 % for the {joint} here (it extrapolates), so the {joint} error is shown as 0 %: read it as 'small', not as a value"
            ));
        }
    }
    out
}

/// Every caution about a plan: [`warnings`] at its setting and the planner's own.
pub fn plan_warnings(req: &PlanRequest, p: &Plan) -> Vec<String> {
    let mut out = warnings(req, &p.evaluation);
    out.extend(p.warnings.iter().cloned());
    out
}

/// A number for a sentence: one decimal from 10 up, three significant figures below.
fn short(v: f64) -> String {
    if v.abs() >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.3}")
    }
}

/// A positive amount in words: three decimals, or two significant digits below 0.001
/// (0.00031, not a 0.000 that reads as nothing).
fn amount(v: f64) -> String {
    if v >= 0.001 || v <= 0.0 || !v.is_finite() {
        format!("{v:.3}")
    } else {
        let decimals = (-v.log10()).floor() as usize + 2;
        format!("{v:.decimals$}")
    }
}

/// Points a change of the predicted errors, in words.
fn change_words(dh: f64, dk: f64) -> String {
    let one = |joint: &str, v: f64| {
        if v.abs() < 0.005 {
            format!("leave the predicted {joint} error unchanged (within 0.01 points)")
        } else if v < 0.0 {
            format!("lower the predicted {joint} error by {:.2} points", -v)
        } else {
            format!("raise the predicted {joint} error by {:.2} points", v)
        }
    };
    format!("{} and {}", one("knee", dk), one("hip", dh))
}

/// The binding limits at a feasible plan: active limits with a positive multiplier (from the
/// QP at the plan, through `qp`), each explained by what relaxing it by one unit would do
/// (see [`Explain`]).
pub fn binding_constraints(
    req: &PlanRequest,
    eval: &Evaluation,
    bounds: &Bounds,
    settings: &SqpSettings,
    qp: &mut QpSolver,
) -> Result<Vec<Binding>> {
    let problem = Problem::new(req);
    let multipliers = multipliers_at(
        &problem,
        eval,
        bounds,
        settings,
        &mut CycleAnalysis::default(),
        qp,
    );
    let mut out = Vec::new();
    for (limit, multiplier, bound) in active_limits(eval, bounds, &multipliers) {
        let explanation = explain_binding(req, eval, settings, limit, multiplier, bound)?;
        out.push(Binding {
            limit,
            multiplier,
            explanation,
        });
    }
    Ok(out)
}

/// The limits active at `eval` with a positive multiplier: (limit, multiplier, its value).
/// `multipliers` are the constraints' in order, then n_lo, n_hi, d_lo, d_hi's.
fn active_limits(
    eval: &Evaluation,
    bounds: &Bounds,
    multipliers: &[f64],
) -> Vec<(Limit, f64, f64)> {
    let m = eval.constraints.len();
    let mut active = Vec::new();
    for (j, c) in eval.constraints.iter().enumerate() {
        let lam = multipliers.get(j).copied().unwrap_or(0.0);
        if c.g().abs() <= 1e-3 * c.scale() && lam > 1e-6 {
            active.push((c.limit, lam, c.bound));
        }
    }
    let [n, d] = eval.x;
    let side = |i: &Interval, v: f64, lo: Limit, hi: Limit| {
        [(lo, (v - i.lo).abs(), i.lo), (hi, (v - i.hi).abs(), i.hi)]
    };
    let bound_rows = side(&bounds.n, n, Limit::NMin, Limit::NMax)
        .into_iter()
        .chain(side(
            &bounds.distance_mm,
            d,
            Limit::DistanceMin,
            Limit::DistanceMax,
        ));
    for (k, (limit, gap, value)) in bound_rows.enumerate() {
        let lam = multipliers.get(m + k).copied().unwrap_or(0.0);
        // as near as a limit's row must be (the SQP stops once the predicted gain is below
        // 1e-8 relative: under a small multiplier, thousandths of a degree short of a bound)
        if gap <= 1e-3 * value.abs().max(1.0) && lam > 1e-6 {
            active.push((limit, lam, value));
        }
    }
    active
}

/// SQP iterations from the plan that find where relaxing a limit moves it ([`Explain::Nearby`]).
const NEARBY_ITERATIONS: usize = 4;

/// One binding limit in words: what relaxing it by one unit would do to the predicted errors
/// and the objective, found by planning again, from the plan ([`Explain::Nearby`]) or from
/// scratch ([`Explain::Exact`]).
fn explain_binding(
    req: &PlanRequest,
    eval: &Evaluation,
    settings: &SqpSettings,
    limit: Limit,
    multiplier: f64,
    bound: f64,
) -> Result<String> {
    let (what, unit) = (limit.words(), limit.unit());
    if limit == Limit::NMax && bound >= CLINICAL_N_CAP_DEG {
        return Ok(format!(
            "n sits at the clinical cap of {CLINICAL_N_CAP_DEG} deg, which no plan may exceed; each degree above it would lower the objective by about {} (linearised)",
            amount(multiplier)
        ));
    }
    let binds = format!("{what} binds at {bound} {unit}");
    let Some(relaxed) = limit.relaxed(req).and_then(|p| p.build().ok()) else {
        return Ok(binds);
    };
    let (problem, bounds) = (Problem::new(&relaxed), Bounds::of(&relaxed));
    // a solver of its own: the plan's warnings count the plan's QPs
    let qp = &mut QpSolver::default();
    let after = match req.params.explain {
        Explain::Nearby => {
            let nearby = SqpSettings {
                max_iterations: NEARBY_ITERATIONS,
                ..*settings
            };
            let mut scratch = CycleAnalysis::default();
            let start = problem.evaluate_near_limits(eval.x, &mut scratch);
            run_sqp(&problem, start, &bounds, &nearby, &[], &mut scratch, qp)?.eval
        }
        Explain::Exact => solve(&problem, &bounds, settings, Some(eval.x), qp)?.evaluation,
    };
    // (a relaxed plan no better than this one says nothing about the limit)
    if !is_feasible(&after, &bounds) || after.objective() >= eval.objective() {
        return Ok(binds);
    }
    let dh = after.predicted[0].mean_pct - eval.predicted[0].mean_pct;
    let dk = after.predicted[1].mean_pct - eval.predicted[1].mean_pct;
    Ok(format!(
        "{binds}; relaxing it by 1 {unit} would {} (objective {} lower)",
        change_words(dh, dk),
        amount(eval.objective() - after.objective())
    ))
}

/// Why no setting in the box works, and the nearest one that would, in words, from the search
/// grid over the box and `best`, the solver's least-violating end.
pub fn infeasibility(problem: &Problem, best: &Evaluation, bounds: &Bounds) -> PlanStatus {
    // the limit named is the one whose least value over the grid and `best` is furthest past
    // it: a limit that holds at `best` cannot be, and needs no search (most hold there; one
    // without a value there is searched); the total violation is searched only if no limit is
    // past everywhere
    let past_at_best: Vec<Option<usize>> = (0..best.constraints.len())
        .filter(|&j| !(best.closes() && best.constraints[j].g() <= 0.0))
        .map(Some)
        .collect();
    // (with none past at `best`, the total violation is searched: the whole screens)
    let kinematic = !past_at_best.is_empty()
        && past_at_best
            .iter()
            .all(|k| k.is_some_and(|j| !matches!(best.constraints[j].limit, Limit::Peak(_))));
    let mut scratch = CycleAnalysis::default();
    let screens = closing_screens(problem, bounds, kinematic, &mut scratch);
    let mut grid = needed_in_full(problem, &screens, &past_at_best);
    let (n, d) = (bounds.n, bounds.distance_mm);
    let setting = format!(
        "n in [{:.1}, {:.1}] deg and distance in [{:.0}, {:.0}] mm",
        n.lo, n.hi, d.lo, d.hi
    );
    let nearest = nearest_feasible(problem, bounds);
    let nearest_words = match nearest {
        Some(s) => format!(
            "; the nearest setting that works is n = {:.1} deg, distance {:.0} mm",
            s.n, s.distance_mm
        ),
        None => format!(
            "; no setting with n <= {CLINICAL_N_CAP_DEG} deg and distance in [200, 1200] mm works"
        ),
    };
    let nothing_past = {
        let c = closing(&grid, best);
        !c.is_empty() && furthest_past(&c).is_none()
    };
    if nothing_past {
        // (the total violation reads every limit)
        let whole = if kinematic {
            closing_screens(problem, bounds, false, &mut scratch)
        } else {
            screens
        };
        grid.extend(needed_in_full(problem, &whole, &[None]));
    }
    let closing = closing(&grid, best);
    let (limit, sentence) = if closing.is_empty() {
        (
            Some(Limit::ClosureMargin),
            format!(
                "the leg and the crank cannot form a closed loop for this patient at any {setting}"
            ),
        )
    } else if let Some((e, j)) = furthest_past(&closing) {
        let c = &e.constraints[j];
        let (what, unit) = (c.limit.words(), c.limit.unit());
        let sense = match c.limit.sense() {
            Sense::AtMost => "at most",
            Sense::AtLeast => "at least",
        };
        (
            Some(c.limit),
            format!(
                "no setting with {setting} keeps {what} {sense} {} {unit}: the best reaches {} {unit} (n = {:.1} deg, distance {:.0} mm)",
                short(c.bound),
                short(c.value),
                e.x[0],
                e.x[1]
            ),
        )
    } else {
        let least = closing
            .iter()
            .min_by(|a, b| a.violation().total_cmp(&b.violation()))
            .expect("non-empty");
        let broken = violations(least, bounds);
        let words: Vec<&str> = broken.iter().map(|v| v.limit.words()).collect();
        (
            broken.first().map(|v| v.limit),
            format!(
                "each limit can be met somewhere with {setting}, but not all at once: the closest setting still breaks {}",
                words.join(" and ")
            ),
        )
    };
    PlanStatus::Infeasible {
        limit,
        sentence: format!("{sentence}{nearest_words}"),
        nearest,
    }
}

/// The search grid's screens that close, in grid order, as [`needed_in_full`] reads them: if
/// `kinematic`, only the limits that need no dynamics are read, and the kinematic screens
/// ([`Problem::screen_kinematics`]) give their values at a fraction of a screen's cost.
fn closing_screens(
    problem: &Problem,
    bounds: &Bounds,
    kinematic: bool,
    scratch: &mut CycleAnalysis,
) -> Vec<Evaluation> {
    if kinematic {
        grid_points(bounds, SEARCH_GRID)
            .filter_map(|x| problem.screen_kinematics(x, scratch))
            .collect()
    } else {
        let mut grid = screened(problem, bounds, SEARCH_GRID, scratch);
        grid.retain(Evaluation::closes);
        grid
    }
}

/// The evaluations that close, of `grid` and of `best`.
fn closing<'e>(grid: &'e [Evaluation], best: &'e Evaluation) -> Vec<&'e Evaluation> {
    grid.iter()
        .chain(std::iter::once(best))
        .filter(|e| e.closes())
        .collect()
}

/// The points of the screened `grid` that [`infeasibility`] reads, evaluated in full: for each
/// of `keys` (a limit by its index, or `None`, the total violation), the grid point of least
/// value in full. The screen's value is a lower bound of the coarse one, and that of the full
/// one (their samples are subsets of the full ones), so each least point is found by
/// evaluating in the screen's order until no bound can beat the best found, coarsely first: a
/// few full evaluations instead of the whole grid, the same answer. The full ones refine only
/// the peaks near their limits ([`Problem::evaluate_near_limits`]): a value shown is past its
/// limit, so refined, and one left sampled is below its limit either way.
fn needed_in_full(
    problem: &Problem,
    grid: &[Evaluation],
    keys: &[Option<usize>],
) -> Vec<Evaluation> {
    let mut coarse: Vec<Option<Evaluation>> = vec![None; grid.len()];
    let mut full: Vec<Option<Evaluation>> = vec![None; grid.len()];
    let mut scratch = CycleAnalysis::default();
    for &key in keys {
        let value = |e: &Evaluation| match key {
            Some(j) => e.constraints[j].g(),
            None => e.violation(),
        };
        // (each point's value once, not at every comparison)
        let mut order: Vec<(f64, usize)> = (0..grid.len())
            .filter(|&i| grid[i].closes())
            .map(|i| (value(&grid[i]), i))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut least = f64::INFINITY;
        for (bound, i) in order {
            if bound > least {
                break;
            }
            let c =
                coarse[i].get_or_insert_with(|| problem.evaluate_coarse(grid[i].x, &mut scratch));
            // where the coarse cycle does not close, the full one does not either
            if !c.closes() || value(c) > least {
                continue;
            }
            let e = full[i]
                .get_or_insert_with(|| problem.evaluate_near_limits(grid[i].x, &mut scratch));
            if e.closes() {
                least = least.min(value(e));
            }
        }
    }
    full.into_iter().flatten().collect()
}

/// The limit whose best value over `closing` is furthest past it (scaled), with the
/// evaluation that reaches that best: (evaluation, constraint index); `None` if each limit
/// holds somewhere.
fn furthest_past<'e>(closing: &[&'e Evaluation]) -> Option<(&'e Evaluation, usize)> {
    let mut worst: Option<(usize, f64, &Evaluation)> = None;
    for j in 0..closing[0].constraints.len() {
        let best = closing
            .iter()
            .min_by(|a, b| a.constraints[j].g().total_cmp(&b.constraints[j].g()))
            .expect("non-empty");
        let g = best.constraints[j].g() / best.constraints[j].scale();
        if g > 0.0 && worst.is_none_or(|(_, w, _)| g > w) {
            worst = Some((j, g, best));
        }
    }
    worst.map(|(j, _, e)| (e, j))
}

/// The feasible setting nearest to the box in a wider one (n in [1, cap], d in [200, 1200] mm).
fn nearest_feasible(problem: &Problem, bounds: &Bounds) -> Option<Setting> {
    let wide = Bounds {
        n: Interval {
            lo: 1.0,
            hi: CLINICAL_N_CAP_DEG,
        },
        distance_mm: Interval {
            lo: 200.0,
            hi: 1200.0,
        },
    };
    let (lo, hi) = (bounds.lo(), bounds.hi());
    // the grid by distance from the box in (deg, dm), nearest first (ties in grid order)
    let mut points: Vec<(f64, [f64; 2])> = (0..=12)
        .flat_map(|i| {
            let n = 1.0 + (CLINICAL_N_CAP_DEG - 1.0) * i as f64 / 12.0;
            (0..=40).map(move |k| [n, 200.0 + 25.0 * k as f64])
        })
        .map(|[n, d]| {
            let dn = (lo[0] - n).max(n - hi[0]).max(0.0);
            let dd = ((lo[1] - d).max(d - hi[1]).max(0.0)) / 100.0;
            (dn.hypot(dd), [n, d])
        })
        .collect();
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut scratch = CycleAnalysis::default();
    points
        .into_iter()
        // the coarse evaluation errs only towards feasible: what it rejects needs no full one
        .find(|&(_, x)| {
            problem.may_be_feasible(x, &wide, &mut scratch)
                && is_feasible(&problem.evaluate_coarse(x, &mut scratch), &wide)
                && is_feasible(&problem.evaluate_near_limits(x, &mut scratch), &wide)
        })
        .map(|(_, [n, d])| Setting { n, distance_mm: d })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::request::PlanParams;

    #[test]
    fn a_bound_the_sqp_stopped_short_of_binds_when_its_multiplier_says_so() {
        // the SQP stops once its predicted gain is below 1e-8 relative: with a multiplier of
        // 3e-4 per degree, up to thousandths of a degree below the cap (a patient of the
        // 10,000-row batch ended 8e-6 below it, past the old 1e-6 relative tolerance)
        let req = PlanParams::default().build().expect("valid");
        let (problem, bounds) = (Problem::new(&req), Bounds::of(&req));
        let cap = bounds.n.hi;
        let at = |n: f64| problem.evaluate_near_limits([n, 600.0], &mut CycleAnalysis::default());
        let m = at(cap).constraints.len();
        // the multipliers of the limits (none), then of n_lo, n_hi, d_lo, d_hi
        let mut multipliers = vec![0.0; m + 4];
        multipliers[m + 1] = 3e-4;
        let binds = |n: f64, multipliers: &[f64]| {
            active_limits(&at(n), &bounds, multipliers)
                .iter()
                .any(|(l, _, _)| *l == Limit::NMax)
        };
        assert!(binds(cap - 8e-6, &multipliers) && binds(cap - 5e-3, &multipliers));
        // a tenth of a degree away it does not, nor without a multiplier
        assert!(!binds(cap - 0.1, &multipliers));
        multipliers[m + 1] = 0.0;
        assert!(!binds(cap - 8e-6, &multipliers));
    }

    #[test]
    fn the_kinematic_screens_are_the_screens_where_they_close_with_the_same_kinematic_limits() {
        // what lets `infeasibility` search the kinematic limits over the kinematic screens:
        // the same points close, with those limits' values to the bit
        let mut compared = 0;
        for height_cm in [150.0, 165.0, 175.0, 190.0, 200.0] {
            let mut p = PlanParams::default();
            p.subject.height_cm = height_cm;
            let req = p.build().expect("valid");
            let (problem, bounds) = (Problem::new(&req), Bounds::of(&req));
            let mut scratch = CycleAnalysis::default();
            let kinematic = closing_screens(&problem, &bounds, true, &mut scratch);
            let whole = closing_screens(&problem, &bounds, false, &mut scratch);
            assert_eq!(kinematic.len(), whole.len(), "{height_cm} cm");
            for (k, w) in kinematic.iter().zip(&whole) {
                assert_eq!(k.x.map(f64::to_bits), w.x.map(f64::to_bits));
                for (a, b) in k.constraints.iter().zip(&w.constraints) {
                    assert_eq!(a.limit, b.limit);
                    if !matches!(a.limit, Limit::Peak(_)) {
                        assert_eq!(a.value.to_bits(), b.value.to_bits(), "{:?}", a.limit);
                        compared += 1;
                    }
                }
            }
        }
        assert!(compared > 100, "{compared} values compared");
    }

    #[test]
    fn an_amount_below_a_thousandth_keeps_two_significant_digits() {
        assert_eq!(amount(5.808), "5.808");
        assert_eq!(amount(0.001), "0.001");
        assert_eq!(amount(0.00031), "0.00031");
        assert_eq!(amount(0.000_031_4), "0.000031");
        assert_eq!(amount(0.000_999), "0.00100");
    }
}
