//! §4.3, Fig. 7: the hip's peak angular velocity and acceleration increase with n.
//!
//! The hip is prescribed (peak velocity 2πn/T, peak acceleration n(2π/T)²), so on the model
//! the claim holds by construction; the check only confirms the sweep is monotonic.

use super::claims::Fig7;
use super::report::{Check, Verdict};
use super::sweep::Sweep;

/// The one row of Fig. 7, over the amplitudes of `sweep` whose loop closes.
pub(super) fn check(c: &Fig7, sweep: &Sweep) -> Check {
    // (n [deg], hip peak velocity [deg/s])
    let hip: Vec<(f64, f64)> = sweep
        .points
        .iter()
        .filter_map(|p| {
            p.analysis
                .as_ref()
                .map(|a| (p.n_deg, a.peaks.joint_vel_dps[0]))
        })
        .collect();
    from_peaks(c, &hip)
}

/// The row from the hip's peak velocity [deg/s] at each amplitude n [deg], increasing n.
fn from_peaks(c: &Fig7, hip: &[(f64, f64)]) -> Check {
    let rising = hip.windows(2).all(|w| w[1].1 > w[0].1);
    let none = (f64::NAN, f64::NAN);
    let (first, last) = (
        hip.first().copied().unwrap_or(none),
        hip.last().copied().unwrap_or(none),
    );
    Check {
        section: c.section.clone(),
        claim: c.claim.clone(),
        article: c.trend.clone(),
        model: format!(
            "hip peak velocity {:.1} -> {:.1} deg/s for n = {} -> {} (where the loop closes)",
            first.1, last.1, first.0, last.0
        ),
        difference: if rising { "none" } else { "not monotonic" }.to_string(),
        verdict: if rising {
            Verdict::ByConstruction
        } else {
            Verdict::Differs
        },
        reason: "the hip is prescribed: its peak velocity is 2πn/T and its peak acceleration \
                 n(2π/T)², so this holds by construction"
            .to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::Claims;

    #[test]
    fn the_swept_hip_rises_from_n_2_to_12() {
        let c = Claims::embedded();
        let row = check(&c.fig7, &Sweep::reference(c.fig6.period_s));
        assert_eq!(row.verdict, Verdict::ByConstruction);
        assert_eq!(
            row.model,
            "hip peak velocity 2.5 -> 15.1 deg/s for n = 2 -> 12 (where the loop closes)"
        );
    }

    #[test]
    fn a_sweep_that_is_not_monotonic_differs() {
        let c = Claims::embedded().fig7;
        let row = from_peaks(&c, &[(2.0, 2.5), (2.5, 2.4), (3.0, 3.8)]);
        assert_eq!(row.verdict, Verdict::Differs);
        assert_eq!(row.difference, "not monotonic");
    }
}
