//! §5.2, Table V: the errors recomputed from Table IV's ranges under the article's metric
//! (hip: mean of |Δmin|/min and |Δmax|/max; knee: |Δmax|/max, DESIGN §5), against the values
//! Table V states. A joint agrees when every stated value is reproduced to 0.01
//! ([`rehabplan_fits::metrics::disagrees`]).

use rehabplan_fits::metrics::disagrees;
use rehabplan_fits::{CohortFit, Joint};

use super::report::{Check, Verdict};

/// One stated error next to the recomputed one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct StatedError<'a> {
    /// The cohort subject.
    subject: &'a str,
    /// Table V's value [%].
    article_pct: f64,
    /// The value recomputed from Table IV's ranges [%].
    model_pct: f64,
}

/// The hip row, then the knee row.
pub(super) fn checks(fit: &CohortFit) -> Vec<Check> {
    Joint::ALL
        .map(|joint| check(joint, &stated_errors(fit, joint)))
        .to_vec()
}

/// Every subject of the cohort for which Table V states `joint`'s error.
fn stated_errors(fit: &CohortFit, joint: Joint) -> Vec<StatedError<'_>> {
    let j = joint.index();
    fit.subjects
        .iter()
        .filter_map(|s| {
            s.stated_pct[j].map(|article_pct| StatedError {
                subject: s.subject.as_str(),
                article_pct,
                model_pct: s.err_pct[j],
            })
        })
        .collect()
}

/// One joint's row over its stated errors.
fn check(joint: Joint, stated: &[StatedError<'_>]) -> Check {
    let off: Vec<String> = stated
        .iter()
        .filter(|e| disagrees(e.article_pct, e.model_pct))
        .map(|e| {
            format!(
                "subject {}: {:.2} vs {:.2}",
                e.subject, e.model_pct, e.article_pct
            )
        })
        .collect();
    // the signed difference of largest magnitude (0 when nothing is stated)
    let worst = stated
        .iter()
        .map(|e| e.model_pct - e.article_pct)
        .fold(0.0_f64, |a, d| if d.abs() > a.abs() { d } else { a });
    let metric = match joint {
        Joint::Hip => "mean of |delta min|/min and |delta max|/max",
        Joint::Knee => "|delta max|/max",
    };
    let n = stated.len();
    Check {
        section: "§5.2, Table V".to_string(),
        claim: format!(
            "{} errors from Table IV's ranges ({metric}) [%]",
            joint.as_str()
        ),
        article: format!("{n} stated values"),
        model: if off.is_empty() {
            format!("all {n} reproduced to 0.01")
        } else {
            format!("{} of {n} reproduced; {}", n - off.len(), off.join(", "))
        },
        difference: format!("largest {worst:+.2} points"),
        verdict: Verdict::of(off.is_empty()),
        reason: if off.is_empty() {
            "the article's metric, recovered from its own tables (DESIGN §5)".to_string()
        } else {
            "Table V's value does not follow from Table IV's ranges under the metric that \
             reproduces every other entry; a typo or another rule for this subject"
                .to_string()
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rehabplan_fits::{fit_paper_cohort, FitOptions};

    #[test]
    fn the_hip_reproduces_and_the_knee_of_subject_5_differs() {
        let fit = fit_paper_cohort(&FitOptions::default()).unwrap();
        let [hip, knee]: [Check; 2] = checks(&fit).try_into().unwrap();
        assert_eq!(hip.verdict, Verdict::Agrees);
        assert_eq!(hip.model, "all 6 reproduced to 0.01");
        assert_eq!(knee.verdict, Verdict::Differs);
        assert_eq!(knee.article, "6 stated values");
        assert_eq!(knee.model, "5 of 6 reproduced; subject 5: 5.98 vs 5.60");
        assert_eq!(knee.difference, "largest +0.38 points");
    }

    #[test]
    fn the_largest_difference_keeps_its_sign() {
        let e = |subject, article_pct, model_pct| StatedError {
            subject,
            article_pct,
            model_pct,
        };
        let row = check(Joint::Hip, &[e("1", 7.25, 7.25), e("2", 9.84, 9.5)]);
        assert_eq!(row.verdict, Verdict::Differs);
        assert_eq!(row.model, "1 of 2 reproduced; subject 2: 9.50 vs 9.84");
        assert_eq!(row.difference, "largest -0.34 points");
        let row = check(Joint::Knee, &[]);
        assert_eq!(row.verdict, Verdict::Agrees);
        assert_eq!(row.model, "all 0 reproduced to 0.01");
    }
}
