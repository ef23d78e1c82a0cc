//! §5.2, Figs 14–15: the direction of each joint's error against height and weight, from the
//! univariate least-squares fits of the cohort (error = a + b·feature, direction = sign b).
//!
//! The article also plots BMI but claims no direction for it; that row is shown as
//! [`Verdict::NoClaim`]. A direction that agrees but whose slope's 95 % interval includes 0 is
//! said to be unestablished (six subjects).

use rehabplan_fits::regression::Univariate;
use rehabplan_fits::{CohortFit, Feature, Joint};

use super::claims::{Direction, Trends};
use super::report::{Check, Verdict};

/// Hip then knee, each against height, weight and BMI (rows the fit has a slope for).
pub(super) fn checks(fit: &CohortFit, c: &Trends) -> Vec<Check> {
    let mut rows = Vec::new();
    for (joint, dirs) in [(Joint::Hip, &c.hip), (Joint::Knee, &c.knee)] {
        // in the order of `UNIVARIATE_FEATURES`: height, weight, BMI
        let claims = [Some(dirs.height_cm), Some(dirs.weight_kg), None];
        for (u, claim) in fit.univariate[joint.index()].iter().zip(claims) {
            rows.extend(check(&c.section, joint, u, claim));
        }
    }
    rows
}

/// One fit's row; `None` when the feature does not vary (no slope to compare).
fn check(section: &str, joint: Joint, u: &Univariate, claim: Option<Direction>) -> Option<Check> {
    let (Some(slope), Some(r2)) = (u.slope, u.r2) else {
        return None;
    };
    let (name, unit) = match u.feature {
        Feature::HeightCm => ("height", "cm"),
        Feature::WeightKg => ("weight", "kg"),
        _ => ("BMI", "(kg/m²)"),
    };
    let ci = u.ci95.map_or(String::new(), |(lo, hi)| {
        format!(", 95 % CI {lo:+.3} to {hi:+.3}")
    });
    let model = format!(
        "{slope:+.3} %/{unit}, R² = {r2:.2}, p = {:.3}{ci}",
        u.p_value.unwrap_or(f64::NAN)
    );
    let ci_spans_zero = u.ci95.is_some_and(|(lo, hi)| lo < 0.0 && hi > 0.0);
    let ours = Direction::of_slope(slope);
    let (article, difference, verdict, reason) = match claim {
        Some(want) => (
            want.as_str().to_string(),
            format!("model: {}", ours.as_str()),
            Verdict::of(want == ours),
            claimed_reason(want == ours, ci_spans_zero, u.rows),
        ),
        None => (
            "no direction claimed (\"different under the same BMI\")".to_string(),
            "-".to_string(),
            Verdict::NoClaim,
            unclaimed_reason(r2, ci_spans_zero),
        ),
    };
    Some(Check {
        section: section.to_string(),
        claim: format!("{} error vs {name}", joint.as_str()),
        article,
        model,
        difference,
        verdict,
        reason,
    })
}

/// Why a claimed direction agrees (and whether `rows` subjects can establish it), or not.
fn claimed_reason(agrees: bool, ci_spans_zero: bool, rows: u64) -> String {
    match (agrees, ci_spans_zero) {
        (true, false) => format!("same direction; {rows} subjects"),
        (true, true) => format!(
            "same direction, but the 95 % interval includes 0: {rows} subjects cannot establish it"
        ),
        (false, _) => "opposite direction".to_string(),
    }
}

/// What the fit says where the article claims nothing (`r2` as a fraction).
fn unclaimed_reason(r2: f64, ci_spans_zero: bool) -> String {
    format!(
        "shown for completeness: BMI explains {:.0} % of the variance{}",
        100.0 * r2,
        if ci_spans_zero {
            ", and the slope's 95 % interval includes 0"
        } else {
            ""
        }
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::Claims;
    use rehabplan_fits::{fit_paper_cohort, FitOptions};

    fn fit(feature: Feature, slope: f64, ci95: (f64, f64)) -> Univariate {
        Univariate {
            joint: Joint::Hip,
            feature,
            rows: 6,
            slope: Some(slope),
            intercept: Some(0.0),
            r2: Some(0.5),
            p_value: Some(0.1),
            ci95: Some(ci95),
        }
    }

    #[test]
    fn the_cohort_agrees_on_every_claimed_direction() {
        let fit = fit_paper_cohort(&FitOptions::default()).unwrap();
        let rows = checks(&fit, &Claims::embedded().figs14_15);
        let verdicts: Vec<(&str, Verdict)> =
            rows.iter().map(|r| (r.claim.as_str(), r.verdict)).collect();
        use Verdict::*;
        assert_eq!(
            verdicts,
            [
                ("hip error vs height", Agrees),
                ("hip error vs weight", Agrees),
                ("hip error vs BMI", NoClaim),
                ("knee error vs height", Agrees),
                ("knee error vs weight", Agrees),
                ("knee error vs BMI", NoClaim),
            ]
        );
        assert_eq!(
            rows[0].model,
            "-0.320 %/cm, R² = 0.78, p = 0.019, 95 % CI -0.555 to -0.086"
        );
        assert_eq!(rows[0].reason, "same direction; 6 subjects");
        // the hip's weight slope is not established by six subjects
        assert!(rows[1].reason.contains("the 95 % interval includes 0"));
    }

    #[test]
    fn an_opposite_direction_differs_and_no_slope_no_row() {
        let u = fit(Feature::HeightCm, 0.2, (0.1, 0.3));
        let row = check("§", Joint::Hip, &u, Some(Direction::Falls)).unwrap();
        assert_eq!(row.verdict, Verdict::Differs);
        assert_eq!(row.difference, "model: rises");
        assert_eq!(row.reason, "opposite direction");
        let flat = Univariate { slope: None, ..u };
        assert_eq!(check("§", Joint::Hip, &flat, Some(Direction::Rises)), None);
    }

    #[test]
    fn bmi_is_shown_without_a_claim() {
        let u = fit(Feature::Bmi, -0.34, (-4.1, 3.4));
        let row = check("§", Joint::Knee, &u, None).unwrap();
        assert_eq!(row.verdict, Verdict::NoClaim);
        assert_eq!(row.difference, "-");
        assert_eq!(
            row.reason,
            "shown for completeness: BMI explains 50 % of the variance, and the slope's 95 % \
             interval includes 0"
        );
    }
}
