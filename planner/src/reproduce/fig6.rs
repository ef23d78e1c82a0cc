//! §4.2, Fig. 6: the reference cycle's joint ranges after calibrating the device to the
//! article's knee and ankle ranges.
//!
//! The hip is the prescribed input 90 ± n·sin(2πt/T), so its row holds by construction; the
//! knee and ankle agree when both ends are within [`RANGE_TOLERANCE_DEG`].

use rehabplan_model::calibration::{
    calibrate, CalibrationReport, CalibrationSettings, RangeTarget,
};
use rehabplan_model::kinematics::{ANKLE, HIP, KNEE};
use rehabplan_model::{CycleParams, Device, DeviceParams, Subject};

use super::claims::{Fig6, Interval};
use super::compare::RANGE_TOLERANCE_DEG;
use super::report::{Check, Verdict};
use super::text::range;
use crate::Result;

/// The hip, knee and ankle rows, in that order.
pub(super) fn checks(c: &Fig6) -> Result<Vec<Check>> {
    let cal = calibrate_to(c)?;
    let joints = [
        (
            "hip",
            HIP,
            c.hip_deg,
            format!(
                "the hip is the prescribed input 90 ± n·sin(2πt/T), sampled at the article's {} \
                 steps: exact by construction",
                c.steps
            ),
        ),
        ("knee", KNEE, c.knee_deg, calibration_reason(&cal)),
        (
            "ankle",
            ANKLE,
            c.ankle_deg,
            "fitted together with the knee (same calibration)".to_string(),
        ),
    ];
    Ok(joints
        .into_iter()
        .map(|(name, joint, want, reason)| {
            let got = (
                cal.ranges.min[joint].to_degrees(),
                cal.ranges.max[joint].to_degrees(),
            );
            check(c, name, joint, want, got, reason)
        })
        .collect())
}

/// The device calibrated to Fig. 6's knee and ankle ranges, for the reference subject.
fn calibrate_to(c: &Fig6) -> Result<CalibrationReport> {
    let cycle = CycleParams {
        n_deg: c.n_deg,
        period_s: c.period_s,
        samples: c.steps,
    }
    .build()?;
    let target = RangeTarget {
        knee_deg: c.knee_deg.pair(),
        ankle_deg: c.ankle_deg.pair(),
    };
    Ok(calibrate(
        &Subject::reference(),
        &DeviceParams::default(),
        &cycle,
        &target,
        &CalibrationSettings::default(),
    )?)
}

/// Why the knee cannot be exact: the fitted device, and how far the stored one is from it.
fn calibration_reason(cal: &CalibrationReport) -> String {
    let stored = Device::reference();
    let drift_mm = (cal.device.distance_mm - stored.distance_m * 1000.0)
        .abs()
        .max((cal.device.crank_height_mm - stored.crank_height_m * 1000.0).abs());
    format!(
        "three unknowns of the device (d = {:.1} mm, h = {:.1} mm, phase {:.2} deg) fitted to \
         four range ends; the residual is what no geometry reaches with Table I's leg \
         (condition number {:.2}, {} distinct solution(s); the stored device is {:.2} mm from it)",
        cal.device.distance_mm,
        cal.device.crank_height_mm,
        cal.device.crank_phase_deg,
        cal.condition_number,
        cal.solutions_found,
        drift_mm
    )
}

/// One joint's row: the article's range `want` against the model's `got` [deg].
fn check(
    c: &Fig6,
    name: &str,
    joint: usize,
    want: Interval,
    got: (f64, f64),
    reason: String,
) -> Check {
    let diff = (got.0 - want.min, got.1 - want.max);
    Check {
        section: c.section.clone(),
        claim: format!(
            "{name} range at n = {}, T = {} s, {} steps [deg]",
            c.n_deg, c.period_s, c.steps
        ),
        article: range(want.pair()),
        model: range(got),
        difference: format!("{:+.2} / {:+.2}", diff.0, diff.1),
        verdict: if joint == HIP {
            Verdict::ByConstruction
        } else {
            Verdict::of(diff.0.abs() <= RANGE_TOLERANCE_DEG && diff.1.abs() <= RANGE_TOLERANCE_DEG)
        },
        reason,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::Claims;

    #[test]
    fn the_calibrated_knee_and_ankle_agree_and_the_hip_is_the_input() {
        let rows = checks(&Claims::embedded().fig6).unwrap();
        let verdicts: Vec<Verdict> = rows.iter().map(|r| r.verdict).collect();
        assert_eq!(
            verdicts,
            [Verdict::ByConstruction, Verdict::Agrees, Verdict::Agrees]
        );
        assert_eq!(rows[0].model, "80.02-99.98");
        assert_eq!(rows[1].article, "62.62-109.05");
        assert_eq!(rows[1].model, "62.95-108.85");
        assert_eq!(rows[1].difference, "+0.33 / -0.20");
        assert_eq!(rows[2].model, "51.42-101.29");
    }

    #[test]
    fn an_end_beyond_the_tolerance_differs() {
        let c = Claims::embedded().fig6;
        let want = c.knee_deg;
        let off = (want.min + RANGE_TOLERANCE_DEG + 0.01, want.max);
        let row = check(&c, "knee", KNEE, want, off, String::new());
        assert_eq!(row.verdict, Verdict::Differs);
        assert_eq!(row.difference, "+0.51 / +0.00");
        // the hip's row holds by construction whatever the numbers
        let row = check(&c, "hip", HIP, c.hip_deg, off, String::new());
        assert_eq!(row.verdict, Verdict::ByConstruction);
    }
}
