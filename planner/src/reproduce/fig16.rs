//! §5.2, Fig. 16: the error change when the seat moves 5 cm, as the embedded error model
//! predicts it for the reference subject: Δe = e(d0 ± Δd) − e(d0), d0 the stored device's
//! distance. The cohort never varies the distance, so the effect is the prior taken from
//! Fig. 16 itself: such a row holds by construction; a learnt effect agrees within
//! [`EFFECT_TOLERANCE_PCT`].

use rehabplan_fits::{EffectSource, ErrorModel, Feature, Joint, PatientFeatures};
use rehabplan_model::{Device, Subject};

use super::claims::{Fig16, SeatMove};
use super::compare::EFFECT_TOLERANCE_PCT;
use super::report::{Check, Verdict};

/// The hip row, then the knee row; `n_deg`: the amplitude the cohort was measured at [deg].
pub(super) fn checks(c: &Fig16, n_deg: f64) -> Vec<Check> {
    let model = ErrorModel::embedded();
    [
        (Joint::Hip, c.hip_reduction_pct, c.hip_moves),
        (Joint::Knee, c.knee_reduction_pct, c.knee_moves),
    ]
    .into_iter()
    .map(|(joint, want, moves)| {
        let change = predicted_change(&model, joint, n_deg, moves.signed(c.distance_change_mm));
        let source = model.effect_source(joint, Feature::DistanceMm);
        check(c, joint, want, moves, change, source)
    })
    .collect()
}

/// Predicted change of `joint`'s mean error [%-points] for the reference subject at `n_deg`
/// when the distance changes by `step_mm` [mm] from the stored device's.
fn predicted_change(model: &ErrorModel, joint: Joint, n_deg: f64, step_mm: f64) -> f64 {
    let s = Subject::reference();
    let d0 = Device::reference().distance_m * 1000.0;
    let at = |distance_mm: f64| {
        model
            .predict(
                joint,
                &PatientFeatures {
                    height_cm: s.height_m * 100.0,
                    weight_kg: s.weight_kg,
                    n: n_deg,
                    distance_mm,
                },
            )
            .mean_pct
    };
    at(d0 + step_mm) - at(d0)
}

/// One joint's row: the article's reduction `want` [%-points] against the model's `change`.
fn check(
    c: &Fig16,
    joint: Joint,
    want: f64,
    moves: SeatMove,
    change: f64,
    source: EffectSource,
) -> Check {
    let prior = source == EffectSource::Prior;
    Check {
        section: c.section.clone(),
        claim: format!(
            "{} error change when the seat moves {:.0} mm {} [points]",
            joint.as_str(),
            c.distance_change_mm,
            moves.as_str()
        ),
        article: format!("-{want}"),
        model: format!(
            "{change:+.2} (distance effect from the {})",
            source.as_str()
        ),
        difference: format!("{:+.2}", change + want),
        verdict: if prior {
            Verdict::ByConstruction
        } else {
            Verdict::of((change + want).abs() <= EFFECT_TOLERANCE_PCT)
        },
        reason: if prior {
            "the cohort never varies the distance, so this effect is the prior, which was taken \
             from Fig. 16 itself: a restatement, not an independent check (the article's text \
             also contradicts itself on the direction; DESIGN §5)"
                .to_string()
        } else {
            "the effect was learnt from the cohort's distances".to_string()
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::Claims;

    #[test]
    fn the_embedded_effect_is_the_prior_and_restates_fig16() {
        let c = Claims::embedded();
        let rows = checks(&c.fig16, c.fig6.n_deg);
        assert_eq!(rows.len(), 2);
        for r in &rows {
            assert_eq!(r.verdict, Verdict::ByConstruction);
            assert!(r.model.contains("from the prior"), "{}", r.model);
        }
        assert_eq!(rows[0].article, "-1.2");
        assert!(rows[1]
            .claim
            .starts_with("knee error change when the seat moves 50 mm farther"));
    }

    #[test]
    fn a_learnt_effect_agrees_within_the_tolerance() {
        let c = Claims::embedded().fig16;
        let source = EffectSource::Data;
        let row = check(&c, Joint::Knee, 4.6, SeatMove::Farther, -4.62, source);
        assert_eq!(row.verdict, Verdict::Agrees);
        assert_eq!(row.difference, "-0.02");
        let row = check(&c, Joint::Knee, 4.6, SeatMove::Farther, -4.5, source);
        assert_eq!(row.verdict, Verdict::Differs);
    }
}
