//! §5.2, Fig. 12: the workspace ring of one cohort subject's measured ranges.
//!
//! About the hip, the ankle's distance follows from the thigh–shank triangle over the knee
//! range, |A − H| = √(a1² + a2² − 2·a1·a2·cos knee); the check agrees when both radii are within
//! [`FIGURE_TOLERANCE`](super::FIGURE_TOLERANCE) of the article's ring.

use std::collections::HashMap;

use rehabplan_fits::job::{PAPER_COHORT_CSV, PAPER_COHORT_NAME};
use rehabplan_fits::FitsError;
use rehabplan_model::workspace::{workspace, JointRanges, Workspace};
use rehabplan_model::{Device, Subject, SubjectParams};

use super::claims::{Fig12, Interval};
use super::compare::near;
use super::report::{Check, Verdict};
use crate::Result;

/// Grid points per joint range of the workspace.
const GRID: usize = 21;

/// One row of the embedded cohort: its 1-based line and its numeric cells by column name.
struct CohortRecord {
    line: u64,
    values: HashMap<String, f64>,
}

impl CohortRecord {
    /// The embedded cohort's row of `subject`.
    fn of(subject: &str) -> Result<CohortRecord> {
        let csv_error = |e: csv::Error| FitsError::Csv {
            file: PAPER_COHORT_NAME.to_string(),
            line: e.position().map_or(1, |p| p.line()),
            column: None,
            reason: e.to_string(),
        };
        let mut r = csv::Reader::from_reader(PAPER_COHORT_CSV.as_bytes());
        let header = r.headers().map_err(csv_error)?.clone();
        for rec in r.records() {
            let rec = rec.map_err(csv_error)?;
            if rec.get(0) == Some(subject) {
                return Ok(CohortRecord {
                    line: rec.position().map_or(0, |p| p.line()),
                    values: header
                        .iter()
                        .zip(rec.iter())
                        .filter_map(|(k, v)| v.parse().ok().map(|v| (k.to_string(), v)))
                        .collect(),
                });
            }
        }
        Err(FitsError::NoRows {
            file: PAPER_COHORT_NAME.to_string(),
            reason: format!("no subject {subject}"),
        }
        .into())
    }

    /// The number in column `name`.
    fn get(&self, name: &str) -> Result<f64> {
        self.values.get(name).copied().ok_or_else(|| {
            FitsError::Csv {
                file: PAPER_COHORT_NAME.to_string(),
                line: self.line,
                column: None,
                reason: format!("{name} is not given"),
            }
            .into()
        })
    }

    /// Measured (min, max) of a joint from its `<joint>_exp_min/max` columns [rad].
    fn measured_rad(&self, joint: &str) -> Result<(f64, f64)> {
        let min = self.get(&format!("{joint}_exp_min"))?;
        let max = self.get(&format!("{joint}_exp_max"))?;
        Ok((min.to_radians(), max.to_radians()))
    }
}

/// The subject's row, with Fig. 6's `ankle_deg` range standing in for the ankle (the cohort
/// did not measure it).
pub(super) fn check(c: &Fig12, ankle_deg: Interval) -> Result<Check> {
    let row = CohortRecord::of(&c.subject)?;
    let s = SubjectParams {
        height_cm: row.get("height_cm")?,
        weight_kg: row.get("weight_kg")?,
        thigh_mm: Some(row.get("thigh_mm")?),
        shank_mm: Some(row.get("shank_mm")?),
        ..SubjectParams::default()
    }
    .build()?;
    let w = workspace(
        [s.thigh_m, s.shank_m, s.foot_m],
        &JointRanges {
            hip: row.measured_rad("hip")?,
            knee: row.measured_rad("knee")?,
            ankle: (ankle_deg.min.to_radians(), ankle_deg.max.to_radians()),
        },
        GRID,
    );
    Ok(from_workspace(c, &s, &w, ankle_deg))
}

/// The row from the subject's workspace `w`.
fn from_workspace(c: &Fig12, s: &Subject, w: &Workspace, ankle_deg: Interval) -> Check {
    let mm = |(a, b): (f64, f64)| (a * 1000.0, b * 1000.0);
    let (ankle, pedal) = (mm(w.ankle_radius_m), mm(w.pedal_radius_m));
    let reach_mm = (s.foot_m + Device::reference().crank_m) * 1000.0;
    let ring = c.ring_mm;
    Check {
        section: c.section.clone(),
        claim: format!(
            "workspace ring of subject {}'s measured ranges, inner / outer radius [mm]",
            c.subject
        ),
        article: format!("{:.0} / {:.0}", ring.min, ring.max),
        model: format!(
            "ankle about the hip {:.0} / {:.0}; pedal joint {:.0} / {:.0}",
            ankle.0, ankle.1, pedal.0, pedal.1
        ),
        difference: format!(
            "{:+.0} / {:+.0} (ankle)",
            ankle.0 - ring.min,
            ankle.1 - ring.max
        ),
        verdict: Verdict::of(near(&[ankle.0, ankle.1], &[ring.min, ring.max])),
        reason: format!(
            "about the hip the ankle's distance follows from the thigh-shank triangle over the \
             knee range; about the crank axis the ankle stays within foot + crank = {reach_mm:.0} mm, \
             so neither centre gives {:.0} / {:.0}; the pedal radii take Fig. 6's ankle range \
             {:.2}-{:.2} deg (subject {}'s ankle was not measured)",
            ring.min, ring.max, ankle_deg.min, ankle_deg.max, c.subject
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::Claims;
    use crate::PlanError;

    #[test]
    fn subject_4s_ring_differs_from_the_articles() {
        let c = Claims::embedded();
        let row = check(&c.fig12, c.fig6.ankle_deg).unwrap();
        assert_eq!(row.article, "130 / 612");
        assert_eq!(row.verdict, Verdict::Differs);
        assert!(
            row.model.starts_with("ankle about the hip "),
            "{}",
            row.model
        );
    }

    #[test]
    fn a_subject_not_in_the_cohort_is_an_error_naming_the_file() {
        let c = Claims::embedded();
        let fig12 = Fig12 {
            subject: "99".into(),
            ..c.fig12
        };
        let e = check(&fig12, c.fig6.ankle_deg).unwrap_err();
        assert!(matches!(e, PlanError::Fits(FitsError::NoRows { .. })));
        assert_eq!(e.to_string(), "paper_cohort.csv (embedded): no subject 99");
    }
}
