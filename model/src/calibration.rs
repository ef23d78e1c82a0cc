//! Calibration of the unknown device geometry from observed joint ranges (DESIGN.md §4.4).
//!
//! The article gives neither the man-machine distance d, nor the crank height h, nor the crank
//! phase φ₀. We fit x = (d [mm], h [mm], φ₀ [deg]) by least squares on the four range ends of
//! knee and ankle (sampled as the article samples them):
//!
//! min_x Σ rᵢ(x)²,  r = (knee_min, knee_max, ankle_min, ankle_max)(x) − target   [deg]
//!
//! with argmin's Nelder–Mead (the sampled ranges are only piecewise smooth) from several starts
//! chosen by a coarse scan of the box. The family of good geometries is poorly identified, so the
//! report carries the residuals, the condition number of the residual Jacobian (central
//! differences) and how many distinct solutions the starts reached.

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use nalgebra::DMatrix;

use crate::cycle::{sampled_ranges, simulate_into, Cycle, Ranges, Sample};
use crate::device::{CrankDirection, DeviceParams};
use crate::error::{ModelError, Result};
use crate::kinematics::{wrap, Linkage, ANKLE, KNEE};
use crate::subject::Subject;

/// Cost of a geometry that does not close somewhere on the cycle (larger than any real cost).
const NO_CLOSURE_COST: f64 = 1e6;

/// Target joint ranges [deg]: knee and ankle (min, max). Default: the article's Fig. 6.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeTarget {
    /// Knee interior angle range [deg]. Default (62.62, 109.05).
    pub knee_deg: (f64, f64),
    /// Ankle interior angle range [deg]. Default (51.24, 101.47).
    pub ankle_deg: (f64, f64),
}

impl Default for RangeTarget {
    fn default() -> Self {
        RangeTarget {
            knee_deg: (62.62, 109.05),
            ankle_deg: (51.24, 101.47),
        }
    }
}

impl RangeTarget {
    fn as_array(&self) -> [f64; 4] {
        [
            self.knee_deg.0,
            self.knee_deg.1,
            self.ankle_deg.0,
            self.ankle_deg.1,
        ]
    }
}

/// Settings of the calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationSettings {
    /// Box of man-machine distances searched [mm]. Default (400, 900), the device travel.
    pub distance_mm: (f64, f64),
    /// Box of crank heights searched [mm]. Default (−700, 100).
    pub crank_height_mm: (f64, f64),
    /// Crank direction (not identifiable from ranges: (cw, φ₀ + 180°) gives the ranges of (ccw, φ₀)).
    pub direction: CrankDirection,
    /// Number of Nelder–Mead starts taken from the best points of the scan; must be ≥ 1. Default 12.
    pub starts: usize,
    /// Largest residual [deg] for a solution to count as matching. Default 0.5.
    pub tolerance_deg: f64,
}

impl Default for CalibrationSettings {
    fn default() -> Self {
        CalibrationSettings {
            distance_mm: (400.0, 900.0),
            crank_height_mm: (-700.0, 100.0),
            direction: CrankDirection::Ccw,
            starts: 12,
            tolerance_deg: 0.5,
        }
    }
}

/// One converged start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    /// (d [mm], h [mm], φ₀ [deg]).
    pub x: [f64; 3],
    /// Simulated minus target range ends [deg].
    pub residuals_deg: [f64; 4],
}

impl Solution {
    /// Largest absolute residual [deg].
    pub fn max_residual(&self) -> f64 {
        self.residuals_deg.iter().fold(0.0, |m, r| m.max(r.abs()))
    }
}

/// What calibration found.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationReport {
    /// The best geometry as device parameters (crank length and travel as given).
    pub device: DeviceParams,
    /// The best solution.
    pub best: Solution,
    /// Sampled ranges at the best geometry.
    pub ranges: Ranges,
    /// Condition number σmax/σmin of the 4×3 residual Jacobian at the best geometry.
    pub condition_number: f64,
    /// Distinct geometries (more than 2 mm or 1° apart) that match within the tolerance.
    pub solutions_found: usize,
    /// Every converged start, best first.
    pub solutions: Vec<Solution>,
}

struct RangeFit<'a> {
    subject: &'a Subject,
    base: DeviceParams,
    cycle: &'a Cycle,
    target: [f64; 4],
}

impl RangeFit<'_> {
    fn residuals(&self, x: &[f64], buf: &mut Vec<Sample>) -> Option<[f64; 4]> {
        let device = DeviceParams {
            distance_mm: x[0],
            crank_height_mm: x[1],
            crank_phase_deg: wrap(x[2].to_radians()).to_degrees(),
            travel_min_mm: self.base.travel_min_mm.min(x[0]),
            travel_max_mm: self.base.travel_max_mm.max(x[0]),
            ..self.base
        }
        .build()
        .ok()?;
        let link = Linkage::new(self.subject, &device);
        simulate_into(&link, self.cycle, buf).ok()?;
        let r = sampled_ranges(buf);
        let sim = [r.min[KNEE], r.max[KNEE], r.min[ANKLE], r.max[ANKLE]].map(f64::to_degrees);
        Some(std::array::from_fn(|i| sim[i] - self.target[i]))
    }

    fn cost_of(&self, x: &[f64]) -> f64 {
        let mut buf = Vec::new();
        self.residuals(x, &mut buf)
            .map_or(NO_CLOSURE_COST, |r| r.iter().map(|v| v * v).sum())
    }
}

impl CostFunction for RangeFit<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Self::Param) -> std::result::Result<f64, argmin::core::Error> {
        Ok(self.cost_of(x))
    }
}

/// Fits (d, h, φ₀) so that `subject` on the device `base` (its crank length and travel kept)
/// sees the `target` ranges over `cycle`.
pub fn calibrate(
    subject: &Subject,
    base: &DeviceParams,
    cycle: &Cycle,
    target: &RangeTarget,
    settings: &CalibrationSettings,
) -> Result<CalibrationReport> {
    let base = DeviceParams {
        crank_direction: settings.direction,
        ..*base
    };
    let fit = RangeFit {
        subject,
        base,
        cycle,
        target: target.as_array(),
    };
    // coarse scan: 25 mm × 25 mm × 15°
    let (d0, d1) = settings.distance_mm;
    let (h0, h1) = settings.crank_height_mm;
    let grid = |lo: f64, hi: f64, step: f64| {
        let n = ((hi - lo) / step).round() as usize;
        (0..=n).map(move |i| lo + (hi - lo) * i as f64 / n.max(1) as f64)
    };
    let mut scan: Vec<(f64, [f64; 3])> = Vec::new();
    for d in grid(d0, d1, 25.0) {
        for h in grid(h0, h1, 25.0) {
            for p in grid(-180.0, 165.0, 15.0) {
                let c = fit.cost_of(&[d, h, p]);
                if c < NO_CLOSURE_COST {
                    scan.push((c, [d, h, p]));
                }
            }
        }
    }
    if scan.is_empty() {
        return Err(ModelError::Calibration(
            "no geometry in the search box closes the loop over the whole cycle".to_string(),
        ));
    }
    scan.sort_by(|a, b| a.0.total_cmp(&b.0));
    // starts: the best scan points, each at least 50 mm or 30° away from those already taken,
    // so that the starts explore different basins rather than one
    let mut starts: Vec<[f64; 3]> = Vec::new();
    for (_, x) in &scan {
        if starts.len() == settings.starts.max(1) {
            break;
        }
        let apart = |o: &[f64; 3]| {
            (x[0] - o[0]).abs() >= 50.0
                || (x[1] - o[1]).abs() >= 50.0
                || wrap((x[2] - o[2]).to_radians()).abs().to_degrees() >= 30.0
        };
        if starts.iter().all(apart) {
            starts.push(*x);
        }
    }
    let mut solutions = Vec::new();
    for x in &starts {
        let simplex = vec![
            x.to_vec(),
            vec![x[0] + 12.0, x[1], x[2]],
            vec![x[0], x[1] + 12.0, x[2]],
            vec![x[0], x[1], x[2] + 7.0],
        ];
        let solver = NelderMead::new(simplex)
            .with_sd_tolerance(1e-9)
            .map_err(|e| ModelError::Calibration(e.to_string()))?;
        let run = Executor::new(
            RangeFit {
                subject,
                base,
                cycle,
                target: fit.target,
            },
            solver,
        )
        .configure(|s| s.max_iters(3000))
        .run()
        .map_err(|e| ModelError::Calibration(e.to_string()))?;
        let Some(best) = run.state().get_best_param() else {
            continue;
        };
        let x = [best[0], best[1], wrap(best[2].to_radians()).to_degrees()];
        if let Some(r) = fit.residuals(&x, &mut Vec::new()) {
            solutions.push(Solution {
                x,
                residuals_deg: r,
            });
        }
    }
    solutions.sort_by(|a, b| a.max_residual().total_cmp(&b.max_residual()));
    let best = *solutions.first().ok_or_else(|| {
        ModelError::Calibration("no start converged to a closing geometry".to_string())
    })?;
    let mut distinct: Vec<[f64; 3]> = Vec::new();
    for s in solutions
        .iter()
        .filter(|s| s.max_residual() <= settings.tolerance_deg)
    {
        let far = |o: &[f64; 3]| {
            (s.x[0] - o[0]).abs() > 2.0
                || (s.x[1] - o[1]).abs() > 2.0
                || wrap((s.x[2] - o[2]).to_radians()).abs().to_degrees() > 1.0
        };
        if distinct.iter().all(far) {
            distinct.push(s.x);
        }
    }
    let device = DeviceParams {
        distance_mm: best.x[0],
        crank_height_mm: best.x[1],
        crank_phase_deg: best.x[2],
        travel_min_mm: base.travel_min_mm.min(best.x[0]),
        travel_max_mm: base.travel_max_mm.max(best.x[0]),
        ..base
    };
    let link = Linkage::new(subject, &device.build()?);
    let mut buf = Vec::new();
    simulate_into(&link, cycle, &mut buf)?;
    Ok(CalibrationReport {
        device,
        best,
        ranges: sampled_ranges(&buf),
        condition_number: condition_number(&fit, &best.x),
        solutions_found: distinct.len(),
        solutions,
    })
}

/// σmax/σmin of the residual Jacobian by central differences (0.01 mm, 0.01°).
fn condition_number(fit: &RangeFit, x: &[f64; 3]) -> f64 {
    let h = 0.01;
    let mut j = DMatrix::zeros(4, 3);
    let mut buf = Vec::new();
    for k in 0..3 {
        let mut xp = *x;
        let mut xm = *x;
        xp[k] += h;
        xm[k] -= h;
        let (Some(rp), Some(rm)) = (fit.residuals(&xp, &mut buf), fit.residuals(&xm, &mut buf))
        else {
            return f64::INFINITY;
        };
        for i in 0..4 {
            j[(i, k)] = (rp[i] - rm[i]) / (2.0 * h);
        }
    }
    let sv = j.singular_values();
    let (max, min) = (sv.max(), sv.min());
    if min > 0.0 {
        max / min
    } else {
        f64::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cycle::CycleParams;

    #[test]
    fn default_calibration_matches_fig6_within_half_a_degree() {
        let report = calibrate(
            &Subject::reference(),
            &DeviceParams::default(),
            &CycleParams::default().build().unwrap(),
            &RangeTarget::default(),
            &CalibrationSettings::default(),
        )
        .unwrap();
        assert!(report.best.max_residual() <= 0.5, "{:?}", report.best);
        assert!(report.solutions_found >= 1);
        assert!(report.condition_number.is_finite() && report.condition_number >= 1.0);
    }
}
