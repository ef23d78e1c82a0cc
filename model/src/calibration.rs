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
use crate::error::{check_open, check_ordered, check_positive, check_range, ModelError, Result};
use crate::kinematics::{wrap, Linkage, ANKLE, KNEE};
use crate::subject::Subject;

/// Cost of a geometry that does not close somewhere on the cycle (larger than any real cost).
const NO_CLOSURE_COST: f64 = 1e6;

/// Target joint ranges [deg]: knee and ankle (min, max). Default: the article's Fig. 6.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeTarget {
    /// Knee interior angle range (min, max) [deg]; each end in (0, 180), min < max.
    /// Default (62.62, 109.05).
    pub knee_deg: (f64, f64),
    /// Ankle interior angle range (min, max) [deg]; each end in (0, 180), min < max.
    /// Default (51.24, 101.47).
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
    /// Checks every field against the range its doc gives.
    pub fn validate(&self) -> Result<()> {
        for (lo_field, hi_field, (lo, hi)) in [
            ("knee_deg.0", "knee_deg.1", self.knee_deg),
            ("ankle_deg.0", "ankle_deg.1", self.ankle_deg),
        ] {
            check_open(lo_field, lo, 0.0, 180.0)?;
            check_open(hi_field, hi, 0.0, 180.0)?;
            check_ordered((lo_field, lo), (hi_field, hi))?;
        }
        Ok(())
    }

    /// The four range ends in the residuals' order: knee min, knee max, ankle min, ankle max.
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
    /// Box of man-machine distances searched (min, max) [mm]; each end in [100, 2000] (the
    /// device's travel limits), min < max. Default (400, 900), the device travel.
    pub distance_mm: (f64, f64),
    /// Box of crank heights searched (min, max) [mm]; each end in [-1000, 1000], min < max.
    /// Default (-700, 100).
    pub crank_height_mm: (f64, f64),
    /// Crank direction (not identifiable from ranges: (cw, φ₀ + 180°) gives the ranges of
    /// (ccw, φ₀)). Default ccw.
    pub direction: CrankDirection,
    /// Number of Nelder–Mead starts taken from the best points of the scan; must be in
    /// [1, 200]. Default 12.
    pub starts: usize,
    /// Largest residual [deg] for a solution to count as matching; must be in (0, 180].
    /// Default 1 (the calibration fails above it).
    pub tolerance_deg: f64,
}

impl Default for CalibrationSettings {
    fn default() -> Self {
        CalibrationSettings {
            distance_mm: (400.0, 900.0),
            crank_height_mm: (-700.0, 100.0),
            direction: CrankDirection::Ccw,
            starts: 12,
            tolerance_deg: 1.0,
        }
    }
}

impl CalibrationSettings {
    /// Checks every field against the range its doc gives.
    pub fn validate(&self) -> Result<()> {
        for (lo_field, hi_field, (lo, hi), (min, max)) in [
            (
                "distance_mm.0",
                "distance_mm.1",
                self.distance_mm,
                (100.0, 2000.0),
            ),
            (
                "crank_height_mm.0",
                "crank_height_mm.1",
                self.crank_height_mm,
                (-1000.0, 1000.0),
            ),
        ] {
            check_range(lo_field, lo, min, max)?;
            check_range(hi_field, hi, min, max)?;
            check_ordered((lo_field, lo), (hi_field, hi))?;
        }
        if !(1..=200).contains(&self.starts) {
            return Err(ModelError::OutOfRange {
                field: "starts",
                value: self.starts as f64,
                allowed: "must be a whole number in [1, 200]".to_string(),
            });
        }
        check_positive("tolerance_deg", self.tolerance_deg, 180.0)?;
        Ok(())
    }
}

/// The three device unknowns calibration fits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    /// Man-machine distance d: crank axis ahead of the hip [mm].
    pub distance_mm: f64,
    /// Crank axis height h relative to the hip (negative = below) [mm].
    pub crank_height_mm: f64,
    /// Crank angle φ₀ from +x at the start of the cycle, in (−180, 180] [deg].
    pub crank_phase_deg: f64,
}

impl Geometry {
    /// The optimiser's point x = (d, h, φ₀), phase wrapped.
    fn from_point(x: &[f64]) -> Geometry {
        Geometry {
            distance_mm: x[0],
            crank_height_mm: x[1],
            crank_phase_deg: wrap(x[2].to_radians()).to_degrees(),
        }
    }

    /// `base` with this geometry; the travel widened to include the distance.
    fn device(&self, base: &DeviceParams) -> DeviceParams {
        DeviceParams {
            distance_mm: self.distance_mm,
            crank_height_mm: self.crank_height_mm,
            crank_phase_deg: self.crank_phase_deg,
            travel_min_mm: base.travel_min_mm.min(self.distance_mm),
            travel_max_mm: base.travel_max_mm.max(self.distance_mm),
            ..*base
        }
    }
}

/// Simulated minus target range ends [deg].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeResiduals {
    /// Smallest knee angle, simulated − target [deg].
    pub knee_min_deg: f64,
    /// Largest knee angle, simulated − target [deg].
    pub knee_max_deg: f64,
    /// Smallest ankle angle, simulated − target [deg].
    pub ankle_min_deg: f64,
    /// Largest ankle angle, simulated − target [deg].
    pub ankle_max_deg: f64,
}

impl RangeResiduals {
    fn from_array([knee_min_deg, knee_max_deg, ankle_min_deg, ankle_max_deg]: [f64; 4]) -> Self {
        RangeResiduals {
            knee_min_deg,
            knee_max_deg,
            ankle_min_deg,
            ankle_max_deg,
        }
    }

    /// The four residuals in the order knee min, knee max, ankle min, ankle max [deg].
    pub fn to_array(&self) -> [f64; 4] {
        [
            self.knee_min_deg,
            self.knee_max_deg,
            self.ankle_min_deg,
            self.ankle_max_deg,
        ]
    }
}

/// One converged start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    /// The fitted geometry.
    pub geometry: Geometry,
    /// Simulated minus target range ends [deg].
    pub residuals: RangeResiduals,
}

impl Solution {
    /// Largest absolute residual [deg].
    pub fn max_residual(&self) -> f64 {
        self.residuals
            .to_array()
            .iter()
            .fold(0.0, |m, r| m.max(r.abs()))
    }
}

/// What calibration found.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationReport {
    /// The best geometry as device parameters (crank length kept; the travel widened, if need
    /// be, to include the distance).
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
    /// The starts run: `settings.starts`, or fewer when the scan has fewer points 50 mm or
    /// 30° apart.
    pub starts_run: usize,
    /// Whether the best solution matches the target within `settings.tolerance_deg` (if not,
    /// no geometry in the box reproduces the ranges: the calibration failed).
    pub matched: bool,
}

/// The least-squares problem on x = (d [mm], h [mm], φ₀ [deg]), argmin's parameter.
#[derive(Clone, Copy)]
struct RangeFit<'a> {
    subject: &'a Subject,
    base: DeviceParams,
    cycle: &'a Cycle,
    target: [f64; 4],
}

impl RangeFit<'_> {
    /// Residuals at x (knee min, knee max, ankle min, ankle max [deg]); `None` when the
    /// geometry is invalid or the loop does not close somewhere on the cycle.
    fn residuals(&self, x: &[f64], buf: &mut Vec<Sample>) -> Option<[f64; 4]> {
        let device = Geometry::from_point(x).device(&self.base).build().ok()?;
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

/// Fits (d, h, φ₀) so that `subject` on the device `base` (its crank length and travel kept,
/// its distance, height and phase replaced) sees the `target` ranges over `cycle`.
///
/// Steps: a coarse scan of the settings' box, starts spread over the best scan points,
/// Nelder–Mead from each, then the report at the best solution. Errors: invalid `settings`,
/// `target` or `base` ([`ModelError::OutOfRange`]); no closing geometry in the box or no start
/// converging ([`ModelError::Calibration`]).
pub fn calibrate(
    subject: &Subject,
    base: &DeviceParams,
    cycle: &Cycle,
    target: &RangeTarget,
    settings: &CalibrationSettings,
) -> Result<CalibrationReport> {
    settings.validate()?;
    target.validate()?;
    base.build()?;
    let fit = RangeFit {
        subject,
        base: DeviceParams {
            crank_direction: settings.direction,
            ..*base
        },
        cycle,
        target: target.as_array(),
    };
    let scan = scan_box(&fit, settings)?;
    let mut solutions = Vec::new();
    let starts = spread_starts(&scan, settings.starts);
    for x in &starts {
        if let Some(s) = refine(&fit, x)? {
            solutions.push(s);
        }
    }
    solutions.sort_by(|a, b| a.max_residual().total_cmp(&b.max_residual()));
    let best = *solutions.first().ok_or_else(|| {
        ModelError::Calibration("no start converged to a closing geometry".to_string())
    })?;
    let device = best.geometry.device(&fit.base);
    let link = Linkage::new(subject, &device.build()?);
    let mut buf = Vec::new();
    simulate_into(&link, cycle, &mut buf)?;
    let g = best.geometry;
    Ok(CalibrationReport {
        device,
        best,
        ranges: sampled_ranges(&buf),
        condition_number: condition_number(
            &fit,
            &[g.distance_mm, g.crank_height_mm, g.crank_phase_deg],
        ),
        solutions_found: count_distinct(&solutions, settings.tolerance_deg),
        solutions,
        starts_run: starts.len(),
        matched: best.max_residual() <= settings.tolerance_deg,
    })
}

/// Step 1: the costs on a 25 mm × 25 mm × 15° grid over the box, best first, without the
/// points whose loop does not close.
fn scan_box(fit: &RangeFit, settings: &CalibrationSettings) -> Result<Vec<(f64, [f64; 3])>> {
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
    Ok(scan)
}

/// Step 2: up to `n` of the best scan points, each at least 50 mm or 30° away from those
/// already taken, so that the starts explore different basins rather than one.
fn spread_starts(scan: &[(f64, [f64; 3])], n: usize) -> Vec<[f64; 3]> {
    let mut starts: Vec<[f64; 3]> = Vec::new();
    for (_, x) in scan {
        if starts.len() == n {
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
    starts
}

/// Step 3: Nelder–Mead from `x` (a simplex of 12 mm, 12 mm, 7° edges); `None` when the best
/// point found does not close the loop.
fn refine(fit: &RangeFit, x: &[f64; 3]) -> Result<Option<Solution>> {
    let simplex = vec![
        x.to_vec(),
        vec![x[0] + 12.0, x[1], x[2]],
        vec![x[0], x[1] + 12.0, x[2]],
        vec![x[0], x[1], x[2] + 7.0],
    ];
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(1e-9)
        .map_err(|e| ModelError::Calibration(e.to_string()))?;
    let run = Executor::new(*fit, solver)
        .configure(|s| s.max_iters(3000))
        .run()
        .map_err(|e| ModelError::Calibration(e.to_string()))?;
    let Some(best) = run.state().get_best_param() else {
        return Ok(None);
    };
    let geometry = Geometry::from_point(best);
    let x = [
        geometry.distance_mm,
        geometry.crank_height_mm,
        geometry.crank_phase_deg,
    ];
    Ok(fit.residuals(&x, &mut Vec::new()).map(|r| Solution {
        geometry,
        residuals: RangeResiduals::from_array(r),
    }))
}

/// Step 4: how many geometries within `tolerance_deg` are more than 2 mm or 1° apart.
fn count_distinct(solutions: &[Solution], tolerance_deg: f64) -> usize {
    let mut distinct: Vec<Geometry> = Vec::new();
    for s in solutions
        .iter()
        .filter(|s| s.max_residual() <= tolerance_deg)
    {
        let g = &s.geometry;
        let far = |o: &Geometry| {
            (g.distance_mm - o.distance_mm).abs() > 2.0
                || (g.crank_height_mm - o.crank_height_mm).abs() > 2.0
                || wrap((g.crank_phase_deg - o.crank_phase_deg).to_radians())
                    .abs()
                    .to_degrees()
                    > 1.0
        };
        if distinct.iter().all(far) {
            distinct.push(*g);
        }
    }
    distinct.len()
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

    fn message(s: CalibrationSettings) -> String {
        s.validate().unwrap_err().to_string()
    }

    #[test]
    fn defaults_are_valid() {
        assert_eq!(CalibrationSettings::default().validate(), Ok(()));
        assert_eq!(RangeTarget::default().validate(), Ok(()));
        let d = CalibrationSettings::default();
        assert_eq!(d.starts, 12);
        assert_eq!(d.direction, CrankDirection::Ccw);
    }

    #[test]
    fn each_bad_setting_is_refused_by_name() {
        let d = CalibrationSettings::default();
        assert_eq!(
            message(CalibrationSettings {
                distance_mm: (50.0, 900.0),
                ..d
            }),
            "distance_mm.0 = 50 is not allowed: must be a finite number in [100, 2000]"
        );
        assert_eq!(
            message(CalibrationSettings {
                distance_mm: (400.0, 400.0),
                ..d
            }),
            "distance_mm.1 = 400 is not allowed: must be greater than distance_mm.0 = 400"
        );
        assert_eq!(
            message(CalibrationSettings {
                crank_height_mm: (-700.0, f64::INFINITY),
                ..d
            }),
            "crank_height_mm.1 = inf is not allowed: must be a finite number in [-1000, 1000]"
        );
        assert_eq!(
            message(CalibrationSettings { starts: 0, ..d }),
            "starts = 0 is not allowed: must be a whole number in [1, 200]"
        );
        assert_eq!(
            message(CalibrationSettings {
                tolerance_deg: 0.0,
                ..d
            }),
            "tolerance_deg = 0 is not allowed: must be a finite number in (0, 180]"
        );
    }

    #[test]
    fn each_bad_target_is_refused_by_name() {
        let d = RangeTarget::default();
        let e = RangeTarget {
            knee_deg: (0.0, 100.0),
            ..d
        };
        assert_eq!(
            e.validate().unwrap_err().to_string(),
            "knee_deg.0 = 0 is not allowed: must be a finite number in (0, 180)"
        );
        let e = RangeTarget {
            ankle_deg: (101.0, 51.0),
            ..d
        };
        assert_eq!(
            e.validate().unwrap_err().to_string(),
            "ankle_deg.1 = 51 is not allowed: must be greater than ankle_deg.0 = 101"
        );
    }

    #[test]
    fn calibrate_checks_its_inputs_before_searching() {
        let run = |target: &RangeTarget, settings: &CalibrationSettings| {
            calibrate(
                &Subject::reference(),
                &DeviceParams::default(),
                &CycleParams::default().build().unwrap(),
                target,
                settings,
            )
            .unwrap_err()
            .to_string()
        };
        let bad_settings = CalibrationSettings {
            starts: 201,
            ..CalibrationSettings::default()
        };
        assert_eq!(
            run(&RangeTarget::default(), &bad_settings),
            "starts = 201 is not allowed: must be a whole number in [1, 200]"
        );
        let bad_target = RangeTarget {
            knee_deg: (62.0, 190.0),
            ..RangeTarget::default()
        };
        assert_eq!(
            run(&bad_target, &CalibrationSettings::default()),
            "knee_deg.1 = 190 is not allowed: must be a finite number in (0, 180)"
        );
    }
}
