//! §4.3, Figs 8–9: the article calls the motion smooth for n ≤ 7. On the model, an amplitude is
//! smooth when its cycle keeps every default smoothness limit (Fig. 9's peaks); the check
//! agrees when some n is smooth and every smooth n is at most the article's bound.

use rehabplan_model::smoothness::{CycleAnalysis, SmoothnessLimits, CLINICAL_N_CAP_DEG};

use super::claims::{Fig8, Fig9};
use super::report::{Check, Verdict};
use super::sweep::Sweep;

/// Why an amplitude is not smooth: the name of the limit broken most (relative to the limit),
/// or that the loop does not close.
type Broken = Option<&'static str>;

/// Consecutive amplitudes with one verdict.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Run {
    /// First amplitude of the run [deg].
    from_n_deg: f64,
    /// Last amplitude of the run [deg].
    to_n_deg: f64,
    /// `None` where every limit holds.
    broken: Broken,
}

/// The one row, from every amplitude of `sweep`.
pub(super) fn check(c8: &Fig8, c9: &Fig9, sweep: &Sweep) -> Check {
    let limits = SmoothnessLimits::default();
    let verdicts: Vec<(f64, Broken)> = sweep
        .points
        .iter()
        .map(|p| (p.n_deg, broken_limit(&limits, p.analysis.as_ref())))
        .collect();
    from_verdicts(c8, c9, &verdicts)
}

/// The limit `a` breaks most, relative to the limit (`a` is `None` where the loop is open).
fn broken_limit(limits: &SmoothnessLimits, a: Option<&CycleAnalysis>) -> Broken {
    let Some(a) = a else {
        return Some("the loop does not close");
    };
    limits
        .checks(&a.peaks)
        .into_iter()
        .filter(|c| c.excess() > 0.0)
        .max_by(|x, y| (x.excess() / x.limit.abs()).total_cmp(&(y.excess() / y.limit.abs())))
        .map(|c| c.quantity.name())
}

/// `verdicts` (amplitude [deg], increasing) grouped into runs of one verdict.
fn runs(verdicts: &[(f64, Broken)]) -> Vec<Run> {
    let mut runs: Vec<Run> = Vec::new();
    for &(n, broken) in verdicts {
        match runs.last_mut() {
            Some(last) if last.broken == broken => last.to_n_deg = n,
            _ => runs.push(Run {
                from_n_deg: n,
                to_n_deg: n,
                broken,
            }),
        }
    }
    runs
}

/// A run's amplitudes: `5-12`, or `5` for a run of one.
fn span(r: &Run) -> String {
    if (r.to_n_deg - r.from_n_deg).abs() < 1e-9 {
        format!("{}", r.from_n_deg)
    } else {
        format!("{}-{}", r.from_n_deg, r.to_n_deg)
    }
}

/// The row from each swept amplitude's verdict (amplitudes increasing, at least one).
fn from_verdicts(c8: &Fig8, c9: &Fig9, verdicts: &[(f64, Broken)]) -> Check {
    debug_assert!(!verdicts.is_empty());
    let runs = runs(verdicts);
    let smooth: Vec<f64> = verdicts
        .iter()
        .filter(|(_, broken)| broken.is_none())
        .map(|(n, _)| *n)
        .collect();
    let model = format!(
        "every limit holds for n = {} (swept {}-{} in steps of 0.5)",
        runs.iter()
            .filter(|r| r.broken.is_none())
            .map(span)
            .collect::<Vec<_>>()
            .join(", "),
        verdicts[0].0,
        verdicts[verdicts.len() - 1].0
    );
    let broken: Vec<String> = runs
        .iter()
        .filter_map(|r| r.broken.map(|why| format!("n = {}: {why}", span(r))))
        .collect();
    let agrees = smooth.iter().all(|&n| n <= c8.smooth_n_max_deg) && !smooth.is_empty();
    let rough_small = runs.first().is_some_and(|r| r.broken.is_some())
        && runs.last().is_some_and(|r| r.broken.is_none());
    Check {
        section: format!("{} and {}", c8.section, c9.section),
        claim: "the amplitudes n whose motion is smooth (the Fig. 9 limits)".to_string(),
        article: format!("n <= {}", c8.smooth_n_max_deg),
        model,
        difference: if broken.is_empty() {
            "-".to_string()
        } else {
            format!("broken at {}", broken.join("; "))
        },
        verdict: Verdict::of(agrees),
        reason: format!(
            "{}the planner keeps n <= {CLINICAL_N_CAP_DEG} as the clinical cap all the same",
            if rough_small {
                "on the model the rough end is small n: a small swing brings the ankle towards \
                 its singular pose and the foot's acceleration grows; "
            } else {
                ""
            }
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::Claims;

    #[test]
    fn on_the_model_the_rough_end_is_small_n() {
        let c = Claims::embedded();
        let row = check(&c.fig8, &c.fig9, &Sweep::reference(c.fig6.period_s));
        assert_eq!(row.verdict, Verdict::Differs);
        assert_eq!(
            row.model,
            "every limit holds for n = 5-12 (swept 1-12 in steps of 0.5)"
        );
        assert_eq!(
            row.difference,
            "broken at n = 1-1.5: the loop does not close; n = 2-4.5: foot_acc_dps2"
        );
        assert!(row
            .reason
            .starts_with("on the model the rough end is small n"));
    }

    #[test]
    fn smooth_only_up_to_the_articles_bound_agrees() {
        let c = Claims::embedded();
        let v = [
            (6.0, None),
            (6.5, None),
            (7.0, None),
            (7.5, Some("foot_acc_dps2")),
        ];
        let row = from_verdicts(&c.fig8, &c.fig9, &v);
        assert_eq!(row.verdict, Verdict::Agrees);
        assert_eq!(
            row.model,
            "every limit holds for n = 6-7 (swept 6-7.5 in steps of 0.5)"
        );
        assert_eq!(row.difference, "broken at n = 7.5: foot_acc_dps2");
        assert!(row.reason.starts_with("the planner keeps n <= "));
        // nothing smooth is no agreement
        let row = from_verdicts(&c.fig8, &c.fig9, &[(1.0, Some("the loop does not close"))]);
        assert_eq!(row.verdict, Verdict::Differs);
    }

    #[test]
    fn runs_group_consecutive_verdicts() {
        let v = [
            (1.0, Some("a")),
            (1.5, Some("a")),
            (2.0, None),
            (2.5, Some("a")),
        ];
        let r = runs(&v);
        assert_eq!(r.len(), 3);
        assert_eq!(span(&r[0]), "1-1.5");
        assert_eq!(span(&r[1]), "2");
        assert_eq!(r[2].broken, Some("a"));
    }
}
