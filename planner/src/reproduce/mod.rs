//! The article's checkable claims next to what the model computes, now (`rehabplan
//! reproduce`).
//!
//! The article's numbers are data: [`Claims`] (the embedded `planner/data/article_claims.json`)
//! and the Table IV/V values of the embedded cohort. Every other number is computed when the
//! report is made: the calibration of Fig. 6, the cohort's fits, the amplitude sweep of the
//! reference setup, a workspace, the embedded error model's predictions. Each claim becomes one
//! [`Check`] with a [`Verdict`]; a disagreement is a finding, not an error.
//!
//! How numbers compare: range ends within [`RANGE_TOLERANCE_DEG`], figures' peaks and radii
//! within a relative [`FIGURE_TOLERANCE`] (|model − article| ≤ 0.10·|article|), predicted
//! effects within [`EFFECT_TOLERANCE_PCT`]; trends compare directions or shapes, not values.
//!
//! ```no_run
//! use rehabplan_planner::reproduce::{reproduce, Claims, Verdict};
//!
//! let report = reproduce(&Claims::embedded())?;
//! println!("{} of {} checks differ", report.summary.count(Verdict::Differs), report.checks.len());
//! # Ok::<(), rehabplan_planner::PlanError>(())
//! ```

mod claims;
mod compare;
mod fig12;
mod fig16;
mod fig6;
mod fig7;
mod fig8;
mod fig9;
mod figs14_15;
mod report;
mod smooth;
mod sweep;
mod table_v;
mod text;

use rehabplan_fits::{fit_paper_cohort, FitOptions};

pub use claims::{
    Claims, Direction, Directions, Fig12, Fig16, Fig6, Fig7, Fig8, Fig9, Interval, SeatMove,
    Trends, CLAIMS_JSON,
};
pub use compare::{EFFECT_TOLERANCE_PCT, FIGURE_TOLERANCE, RANGE_TOLERANCE_DEG};
pub use report::{Check, ReproduceReport, Summary, Verdict};

use crate::Result;
use sweep::Sweep;

/// Every check of `claims`, in the article's order of the report: Fig. 6, Table V,
/// Figs 14–15, Figs 7, 8 and 9, the smooth amplitudes, Fig. 12, Fig. 16.
///
/// Errors only when the embedded data cannot be used (a bug, not a finding).
pub fn reproduce(claims: &Claims) -> Result<ReproduceReport> {
    let fit = fit_paper_cohort(&FitOptions::default())?;
    // Figs 7-9 share one sweep of the reference setup, at Fig. 6's period
    let sweep = Sweep::reference(claims.fig6.period_s);
    let mut checks = fig6::checks(&claims.fig6)?;
    checks.extend(table_v::checks(&fit));
    checks.extend(figs14_15::checks(&fit, &claims.figs14_15));
    checks.push(fig7::check(&claims.fig7, &sweep));
    checks.push(fig8::check(&claims.fig8, &sweep)?);
    checks.extend(fig9::checks(&claims.fig9, &sweep)?);
    checks.push(smooth::check(&claims.fig8, &claims.fig9, &sweep));
    checks.push(fig12::check(&claims.fig12, claims.fig6.ankle_deg)?);
    checks.extend(fig16::checks(&claims.fig16, claims.fig6.n_deg));
    Ok(ReproduceReport::new(checks))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_report_counts_22_checks_by_verdict() {
        let r = reproduce(&Claims::embedded()).unwrap();
        assert_eq!(r.checks.len(), 22);
        assert_eq!(
            r.summary,
            Summary {
                agrees: 7,
                differs: 9,
                by_construction: 4,
                no_claim: 2,
            }
        );
        assert_eq!(r.summary, Summary::of(&r.checks));
        let sections: Vec<&str> = r.checks.iter().map(|c| c.section.as_str()).collect();
        assert_eq!(sections[0], "§4.2, Fig. 6");
        assert_eq!(sections[21], "§5.2, Fig. 16");
    }
}
