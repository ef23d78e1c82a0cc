//! Advice when no setting works (DESIGN §6.1): the smallest change of an adjustable part of
//! the device or the protocol — the crank axis height, the crank length (from the lengths a
//! trainer is fitted with), the period, the smallest hip amplitude — that makes a plan
//! possible, each found by planning with it. Advice is data: plan fields in the patients
//! file's spelling, with their values, so that a program can apply it.

use std::collections::BTreeMap;

use rehabplan_model::smoothness::CLINICAL_N_CAP_DEG;

use crate::bounds::Bounds;
use crate::check::is_feasible;
use crate::error::Result;
use crate::outcome::{Plan, PlanStatus};
use crate::plan::solved_setting;
use crate::problem::Problem;
use crate::request::{PlanParams, PlanRequest};
use crate::solve::{grid_points, SEARCH_GRID};

/// Crank-height changes tried [mm], smallest first, each way.
const HEIGHT_STEPS_MM: [f64; 10] = [10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0];
/// Crank lengths a trainer is commonly fitted with [mm].
const CRANK_LENGTHS_MM: [f64; 7] = [90.0, 100.0, 110.0, 120.0, 131.0, 140.0, 150.0];
/// Periods tried [s] (a slower cycle lowers every rate, acceleration and jerk).
const PERIODS_S: [f64; 5] = [6.0, 7.0, 8.0, 10.0, 12.0];
/// Smallest hip amplitudes tried [deg].
const N_MINS_DEG: [f64; 3] = [2.0, 1.5, 1.0];

/// One change that makes a plan possible.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Advice {
    /// The plan fields to set, in the patients file's names (`crank_height_mm`), with values.
    pub flags: BTreeMap<&'static str, f64>,
    /// What to change and what the plan then is, in words.
    pub sentence: String,
}

/// A change to try: the field, its value, and the words for it.
struct Change {
    field: &'static str,
    value: f64,
    words: String,
}

/// Advice for a request that no setting satisfies: at most one change per adjustable part,
/// the smallest that plans `solved`. Empty if none of them does.
pub fn advise(req: &PlanRequest) -> Result<Vec<Advice>> {
    let mut out = Vec::new();
    for part in candidates(&req.params) {
        for change in part {
            if let Some(a) = try_change(req, &change)? {
                out.push(a);
                break;
            }
        }
    }
    Ok(out)
}

/// The advice a plan needs: for a request no setting satisfies, [`advise`]; none otherwise.
pub fn advice_for(req: &PlanRequest, plan: &Plan) -> Result<Vec<Advice>> {
    match plan.status {
        PlanStatus::Infeasible { .. } => advise(req),
        _ => Ok(Vec::new()),
    }
}

/// The changes of each part, smallest first.
fn candidates(p: &PlanParams) -> Vec<Vec<Change>> {
    let h = p.device.crank_height_mm;
    let heights = HEIGHT_STEPS_MM
        .iter()
        .flat_map(|s| {
            [
                Change {
                    field: "crank_height_mm",
                    value: h + s,
                    words: format!("raise the crank axis by {s:.0} mm (to {:.1} mm)", h + s),
                },
                Change {
                    field: "crank_height_mm",
                    value: h - s,
                    words: format!("lower the crank axis by {s:.0} mm (to {:.1} mm)", h - s),
                },
            ]
        })
        .collect();
    let c = p.device.crank_mm;
    let mut lengths: Vec<f64> = CRANK_LENGTHS_MM
        .into_iter()
        .filter(|l| (l - c).abs() > 0.5)
        .collect();
    lengths.sort_by(|a, b| (a - c).abs().total_cmp(&(b - c).abs()));
    let lengths = lengths
        .into_iter()
        .map(|l| Change {
            field: "crank_mm",
            value: l,
            words: format!("fit a {l:.0} mm crank (now {c:.0} mm)"),
        })
        .collect();
    let periods = PERIODS_S
        .into_iter()
        .filter(|t| *t > p.period_s)
        .map(|t| Change {
            field: "period_s",
            value: t,
            words: format!(
                "slow the cycle to one revolution every {t} s (now {} s)",
                p.period_s
            ),
        })
        .collect();
    let n_mins = N_MINS_DEG
        .into_iter()
        .filter(|n| *n < p.n_min)
        .map(|n| Change {
            field: "n_min",
            value: n,
            words: format!(
                "allow a hip swing down to n = {n} deg (now {} deg)",
                p.n_min
            ),
        })
        .collect();
    vec![heights, lengths, periods, n_mins]
}

/// `params` with one change applied.
fn apply(params: &PlanParams, change: &Change) -> PlanParams {
    let mut p = params.clone();
    match change.field {
        "crank_height_mm" => p.device.crank_height_mm = change.value,
        "crank_mm" => p.device.crank_mm = change.value,
        "period_s" => p.period_s = change.value,
        _ => p.n_min = change.value,
    }
    p
}

/// The advice of one change if the changed request plans `solved`. A cheap screen first: a
/// point of the search grid must be judged feasible by the screen and then by a coarse
/// evaluation (both optimistic: sampled peaks are at most the continuous ones); only then is
/// the request planned, without the explanations (only whether it plans solved is needed).
fn try_change(req: &PlanRequest, change: &Change) -> Result<Option<Advice>> {
    let Ok(changed) = apply(&req.params, change).build() else {
        return Ok(None);
    };
    let problem = Problem::new(&changed);
    let bounds = Bounds::of(&changed);
    let mut scratch = rehabplan_model::smoothness::CycleAnalysis::default();
    // (stopping at the first point it judges feasible; the screen rejects most points first)
    if !grid_points(&bounds, SEARCH_GRID).any(|x| {
        problem.may_be_feasible(x, &bounds, &mut scratch)
            && is_feasible(&problem.evaluate_coarse(x, &mut scratch), &bounds)
    }) {
        return Ok(None);
    }
    let Some([n, d]) = solved_setting(&changed)? else {
        return Ok(None);
    };
    debug_assert!(n <= CLINICAL_N_CAP_DEG);
    Ok(Some(Advice {
        flags: BTreeMap::from([(change.field, change.value)]),
        sentence: format!(
            "{}: then n = {n:.1} deg at a seat distance of {d:.0} mm plans solved",
            change.words
        ),
    }))
}
