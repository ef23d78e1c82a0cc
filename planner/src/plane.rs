//! The (n, d) plane of one request sampled on a grid: what a picture of the planning problem
//! shows (feasible region, objective, each limit's margin).

use rayon::prelude::*;
use rehabplan_model::smoothness::CycleAnalysis;

use crate::bounds::Bounds;
use crate::check::is_feasible;
use crate::limit::Limit;
use crate::problem::{Evaluation, Problem};
use crate::PlanRequest;

/// Evaluations on a regular grid over a box.
#[derive(Debug, Clone)]
pub struct PlaneGrid {
    /// Grid values of n [deg].
    pub ns: Vec<f64>,
    /// Grid values of the distance [mm].
    pub ds: Vec<f64>,
    /// `evaluations[i][j]` at (`ns[i]`, `ds[j]`).
    pub evaluations: Vec<Vec<Evaluation>>,
    /// Whether each grid point keeps every limit and bound.
    pub feasible: Vec<Vec<bool>>,
}

impl PlaneGrid {
    /// Samples `bounds` with `points.0` values of n and `points.1` distances (at least 2 each).
    pub fn sample(req: &PlanRequest, bounds: &Bounds, points: (usize, usize)) -> PlaneGrid {
        let grid = |lo: f64, hi: f64, k: usize| -> Vec<f64> {
            let k = k.max(2);
            (0..k)
                .map(|i| lo + (hi - lo) * i as f64 / (k - 1) as f64)
                .collect()
        };
        let ns = grid(bounds.n.lo, bounds.n.hi, points.0);
        let ds = grid(bounds.distance_mm.lo, bounds.distance_mm.hi, points.1);
        let problem = Problem::new(req);
        let evaluations: Vec<Vec<Evaluation>> = ns
            .par_iter()
            .map_init(CycleAnalysis::default, |scratch, &n| {
                ds.iter()
                    .map(|&d| problem.evaluate([n, d], scratch))
                    .collect()
            })
            .collect();
        let feasible = evaluations
            .iter()
            .map(|row| row.iter().map(|e| is_feasible(e, bounds)).collect())
            .collect();
        PlaneGrid {
            ns,
            ds,
            evaluations,
            feasible,
        }
    }

    /// `f` of every grid point, as `[i][j]`.
    pub fn map(&self, f: impl Fn(&Evaluation) -> f64) -> Vec<Vec<f64>> {
        self.evaluations
            .iter()
            .map(|row| row.iter().map(&f).collect())
            .collect()
    }

    /// The scaled margin g/scale of `limit` (≤ 0 holds it; NaN where the loop does not
    /// close or the request has no such limit).
    pub fn margin(&self, limit: Limit) -> Vec<Vec<f64>> {
        self.map(|e| {
            e.constraints
                .iter()
                .find(|c| c.limit == limit)
                .map_or(f64::NAN, |c| c.g() / c.scale())
        })
    }
}
