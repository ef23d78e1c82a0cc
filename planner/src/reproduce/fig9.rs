//! §4.3, Fig. 9: the thigh's, shank's and foot's peaks at n = 7, read as angular rates (as the
//! default smoothness limits do) and as centre-of-mass speeds (panels a–b plot speeds), and
//! panel (d)'s largest angular acceleration. Each agrees within [`FIGURE_TOLERANCE`] of the
//! article's value.

use rehabplan_model::dynamics::{com_motion, DynamicModel};
use rehabplan_model::smoothness::CycleAnalysis;

use super::claims::Fig9;
use super::compare::{near, FIGURE_TOLERANCE};
use super::report::{Check, Verdict};
use super::sweep::Sweep;
use super::text::{ratios, triple};
use crate::Result;

/// Segment names, in the order of the arrays.
const SEGMENTS: [&str; 3] = ["thigh", "shank", "foot"];

/// Thigh / shank / foot peaks of one cycle, in the units of their fields.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SegmentPeaks {
    /// Peak segment angular velocity [deg/s].
    angular_vel_dps: [f64; 3],
    /// Peak segment angular acceleration [deg/s²].
    angular_acc_dps2: [f64; 3],
    /// Peak centre-of-mass speed [mm/s].
    com_speed_mm_s: [f64; 3],
    /// Peak centre-of-mass acceleration [mm/s²].
    com_acc_mm_s2: [f64; 3],
}

/// The four readings of panels (a)–(b), then panel (d)'s largest acceleration.
pub(super) fn checks(c: &Fig9, sweep: &Sweep) -> Result<Vec<Check>> {
    let peaks = segment_peaks(&sweep.model, &sweep.analyse(c.n_deg)?);
    let mut rows = panel_checks(c, &peaks);
    rows.push(largest_check(c, peaks.angular_acc_dps2));
    Ok(rows)
}

fn segment_peaks(model: &DynamicModel, a: &CycleAnalysis) -> SegmentPeaks {
    let (com_speed_mm_s, com_acc_mm_s2) = com_peaks(model, a);
    SegmentPeaks {
        angular_vel_dps: a.peaks.segment_vel_dps,
        angular_acc_dps2: a.peaks.segment_acc_dps2,
        com_speed_mm_s,
        com_acc_mm_s2,
    }
}

/// Peak speed and acceleration of the thigh, shank and foot centres of mass [mm/s, mm/s²].
fn com_peaks(model: &DynamicModel, a: &CycleAnalysis) -> ([f64; 3], [f64; 3]) {
    let (mut v, mut acc) = ([0.0_f64; 3], [0.0_f64; 3]);
    for s in &a.samples {
        let (vel, ac) = com_motion(model, &s.pose, &s.segments);
        for i in 0..3 {
            v[i] = v[i].max(vel[i].norm() * 1000.0);
            acc[i] = acc[i].max(ac[i].norm() * 1000.0);
        }
    }
    (v, acc)
}

/// Panels (a)–(b) read as angular rates and as centre-of-mass motion.
fn panel_checks(c: &Fig9, p: &SegmentPeaks) -> Vec<Check> {
    [
        (
            "thigh / shank / foot peak angular velocity [deg/s]",
            c.max_velocity,
            p.angular_vel_dps,
            "the article's setup (ADAMS, its hip speed \"n/Δt·sin\", an unstated geometry) is not \
             stated well enough to say why; these figures stay the default smoothness limits",
        ),
        (
            "thigh / shank / foot peak angular acceleration [deg/s²]",
            c.max_acceleration,
            p.angular_acc_dps2,
            "as above",
        ),
        (
            "the same numbers read as centre-of-mass speed [mm/s]",
            c.max_velocity,
            p.com_speed_mm_s,
            "Fig. 9(a) plots speeds: if its °/s is a misprint for mm/s, this is the comparison",
        ),
        (
            "the same numbers read as centre-of-mass acceleration [mm/s²]",
            c.max_acceleration,
            p.com_acc_mm_s2,
            "Fig. 9(b) plots accelerations, as above",
        ),
    ]
    .into_iter()
    .map(|(claim, article, model, reason)| Check {
        section: c.section.clone(),
        claim: format!("{claim} at n = {}", c.n_deg),
        article: triple(article),
        model: triple(model),
        difference: ratios(model, article),
        verdict: Verdict::of(near(&model, &article)),
        reason: reason.to_string(),
    })
    .collect()
}

/// Panel (d)'s largest angular acceleration against the model's largest segment's
/// (`acc_dps2`: thigh / shank / foot [deg/s²]).
fn largest_check(c: &Fig9, acc_dps2: [f64; 3]) -> Check {
    let (largest_at, largest) = acc_dps2.iter().copied().enumerate().fold(
        (0, 0.0),
        |best, (i, v)| if v > best.1 { (i, v) } else { best },
    );
    let want = c.max_angular_acceleration_dps2;
    let close: Vec<&str> = (0..3)
        .filter(|&i| near(&[acc_dps2[i]], &[want]))
        .map(|i| SEGMENTS[i])
        .collect();
    Check {
        section: c.section.clone(),
        claim: format!(
            "largest segment angular acceleration at n = {} [deg/s²]",
            c.n_deg
        ),
        article: format!("{want}"),
        model: format!(
            "{largest:.1} (the {}); {}",
            SEGMENTS[largest_at],
            triple(acc_dps2)
        ),
        difference: format!("x{:.2}", largest / want),
        verdict: Verdict::of(near(&[largest], &[want])),
        reason: format!(
            "the article's own numbers disagree: panel (d)'s maximum {want} against panel (b)'s \
             {} / {} / {}; within {:.0} % of {want}: {}",
            c.max_acceleration[0],
            c.max_acceleration[1],
            c.max_acceleration[2],
            100.0 * FIGURE_TOLERANCE,
            if close.is_empty() {
                "no segment of the model".to_string()
            } else {
                format!("the model's {}", close.join(", "))
            }
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::Claims;

    #[test]
    fn every_reading_of_fig9_differs_on_the_reference_setup() {
        let c = Claims::embedded();
        let rows = checks(&c.fig9, &Sweep::reference(c.fig6.period_s)).unwrap();
        assert_eq!(rows.len(), 5);
        assert!(rows.iter().all(|r| r.verdict == Verdict::Differs));
        assert_eq!(rows[0].model, "8.8 / 32.6 / 61.3");
        assert_eq!(rows[2].model, "36.8 / 87.6 / 186.9");
        // continuous peaks (the sampled maximum was 135.2)
        assert_eq!(rows[4].model, "135.3 (the foot); 11.1 / 50.9 / 135.3");
        assert!(rows[4]
            .reason
            .ends_with("within 10 % of 54: the model's shank"));
    }

    #[test]
    fn the_largest_acceleration_agrees_within_the_tolerance() {
        let c = Claims::embedded().fig9;
        let row = largest_check(&c, [10.0, 58.0, 20.0]);
        assert_eq!(row.verdict, Verdict::Agrees);
        assert_eq!(row.model, "58.0 (the shank); 10.0 / 58.0 / 20.0");
        assert_eq!(row.difference, "x1.07");
        let row = largest_check(&c, [10.0, 30.0, 20.0]);
        assert_eq!(row.verdict, Verdict::Differs);
        assert!(row.reason.ends_with("no segment of the model"));
    }
}
