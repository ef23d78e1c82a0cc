//! §4.3, Fig. 8: the knee's peak angular acceleration at three amplitudes.
//!
//! The article's absolute values come from a setup it does not state, so the check compares
//! the shape of the three peaks (rises, then falls; falls steadily; …), not their values.

use super::claims::Fig8;
use super::compare::shape;
use super::report::{Check, Verdict};
use super::sweep::Sweep;
use super::text::ratios;
use crate::Result;

/// The one row of Fig. 8, on the sweep's setup at Fig. 8's amplitudes.
pub(super) fn check(c: &Fig8, sweep: &Sweep) -> Result<Check> {
    let at_n = c.n_deg.map(|n| sweep.analyse(n));
    let mut knee_acc_dps2 = [0.0; 3];
    let mut margin_deg = [0.0; 3];
    for (k, a) in at_n.into_iter().enumerate() {
        let peaks = a?.peaks;
        knee_acc_dps2[k] = peaks.joint_acc_dps2[1];
        margin_deg[k] = peaks.singularity_margin_deg;
    }
    Ok(from_peaks(c, knee_acc_dps2, margin_deg))
}

/// The row from the model's knee peaks [deg/s²] and the ankle's distance from its singular
/// pose [deg], at each of Fig. 8's amplitudes.
fn from_peaks(c: &Fig8, knee_acc_dps2: [f64; 3], margin_deg: [f64; 3]) -> Check {
    let (theirs, ours) = (shape(c.knee_acc_dps2), shape(knee_acc_dps2));
    let [k0, k1, k2] = knee_acc_dps2;
    let [m0, m1, m2] = margin_deg;
    Check {
        section: c.section.clone(),
        claim: format!(
            "knee peak angular acceleration at n = {} / {} / {} [deg/s²]",
            c.n_deg[0], c.n_deg[1], c.n_deg[2]
        ),
        article: format!(
            "{} -> {} -> {}",
            c.knee_acc_dps2[0], c.knee_acc_dps2[1], c.knee_acc_dps2[2]
        ),
        model: format!("{k0:.1} -> {k1:.1} -> {k2:.1}"),
        difference: ratios(knee_acc_dps2, c.knee_acc_dps2),
        verdict: Verdict::of(theirs == ours),
        reason: format!(
            "the article's peak {theirs}, the model's {ours}; the model's ankle stays {m0:.1} -> \
             {m1:.1} -> {m2:.1} deg from its singular pose{}",
            // a steadily smoother knee as the ankle moves away from its singular pose
            if ours == "falls steadily" && m2 > m0 {
                " (a larger margin, a smoother knee)"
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
    fn the_models_knee_falls_steadily_where_the_articles_rises_then_falls() {
        let c = Claims::embedded();
        let row = check(&c.fig8, &Sweep::reference(c.fig6.period_s)).unwrap();
        assert_eq!(row.verdict, Verdict::Differs);
        assert_eq!(row.article, "40 -> 93 -> 32");
        assert_eq!(row.model, "60.2 -> 51.8 -> 48.8");
        assert_eq!(row.difference, "x1.50 / x0.56 / x1.53");
        assert!(row
            .reason
            .starts_with("the article's peak rises, then falls, the model's falls steadily"));
    }

    #[test]
    fn the_same_shape_agrees_whatever_the_values() {
        let c = Claims::embedded().fig8;
        let row = from_peaks(&c, [1.0, 2.0, 1.5], [30.0, 40.0, 50.0]);
        assert_eq!(row.verdict, Verdict::Agrees);
        assert!(!row.reason.contains("a smoother knee"));
    }
}
