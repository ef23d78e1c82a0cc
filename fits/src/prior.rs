//! The Gaussian priors of the multivariate error models — every number in one place.
//!
//! Each coefficient of the model error % = α + Σ β_f x_f has an independent Gaussian prior
//! N(mean, sd²) (`sd = None` is a flat prior, i.e. zero precision). Two profiles:
//!
//! `paper` (the default):
//!
//! | coefficient | hip | knee | source |
//! |---|---|---|---|
//! | distance_mm [%/mm] | +0.024 ± 0.024 | −0.092 ± 0.092 | article Fig. 16: moving d by 5 cm changed the hip error by 1.2 and the knee error by 4.6 points (taken as percentage points per 50 mm); direction from the majority of the article's statements (abstract, §5.2 twice, conclusion: hip error falls as d decreases, knee error falls as d increases; the Fig. 16 paragraph says the opposite, DESIGN.md §5). sd = |mean|: with one dissenting statement in five, we give the sign about 84 % credence rather than certainty (our choice). |
//! | n [%/deg] | +0.25 ± 0.5 | +0.25 ± 0.5 | **assumption**: the article says errors fall as the training speed (n) decreases (abstract, §5.2), so the slopes are positive, but it gives no magnitude; 0.25 %/deg (0.75 points from n = 10 to n = 7) is a modest guess and the sd of 0.5 leaves even the sign open (69 %). |
//! | height_cm, weight_kg, bmi [%/unit] | 0 ± 100 | 0 ± 100 | vague: 100 %/unit is hundreds of times any plausible slope, so the data decide. |
//! | intercept [%] | 0 ± 10⁴ | 0 ± 10⁴ | vague. |
//!
//! `none`: flat priors everywhere, i.e. ordinary least squares.
//!
//! When the cohort does not vary a feature (the article's cohort: n = 10 and one distance for
//! everyone), the data carry no information on its slope and the posterior equals the prior.

use crate::error::{FitsError, Result};
use crate::features::{Feature, Joint};

/// Hip error change per mm of man-machine distance [%/mm]: +1.2 points per 50 mm (Fig. 16, majority direction).
pub const HIP_DISTANCE_SLOPE: f64 = 1.2 / 50.0;
/// Knee error change per mm of man-machine distance [%/mm]: −4.6 points per 50 mm (Fig. 16, majority direction).
pub const KNEE_DISTANCE_SLOPE: f64 = -4.6 / 50.0;
/// Prior sd of the distance slopes as a multiple of their magnitude (our choice, see module doc).
pub const DISTANCE_SD_FACTOR: f64 = 1.0;
/// Assumed error change per degree of hip swing amplitude n [%/deg], both joints (assumption).
pub const N_SLOPE: f64 = 0.25;
/// Prior sd of the n slopes [%/deg] (wide: the magnitude is an assumption).
pub const N_SD: f64 = 0.5;
/// Prior sd of the vague slopes (height, weight, BMI) [%/unit].
pub const VAGUE_SLOPE_SD: f64 = 100.0;
/// Prior sd of the vague intercept [%].
pub const VAGUE_INTERCEPT_SD: f64 = 1e4;

/// Which prior the multivariate model uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PriorKind {
    /// The article's distance effects, the assumed n effect, vague elsewhere (see module doc).
    Paper,
    /// Flat priors: ordinary least squares.
    None,
}

impl PriorKind {
    /// Stable word for flags, reports and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            PriorKind::Paper => "paper",
            PriorKind::None => "none",
        }
    }

    /// Parses `paper` or `none`.
    pub fn parse(s: &str) -> Result<PriorKind> {
        match s.trim() {
            "paper" => Ok(PriorKind::Paper),
            "none" => Ok(PriorKind::None),
            _ => Err(FitsError::Invalid {
                field: "prior",
                value: s.to_string(),
                allowed: "must be paper or none".to_string(),
            }),
        }
    }
}

/// A slope's posterior variance above this fraction of its prior variance means the data
/// added less information than the prior: the effect is reported as coming from the prior.
pub const PRIOR_DOMINATED_FRACTION: f64 = 0.5;

/// Where a coefficient's value comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EffectSource {
    /// The data determine it (the posterior is much narrower than the prior, or the prior is flat).
    Data,
    /// The data did not vary the feature: the posterior ≈ the prior.
    Prior,
    /// The feature is not in the model.
    Absent,
}

impl EffectSource {
    /// The source of a coefficient with prior sd `prior_sd` (`None`: flat) and posterior
    /// variance `posterior_var`: [`EffectSource::Prior`] when the posterior variance exceeds
    /// [`PRIOR_DOMINATED_FRACTION`] of the prior variance, else [`EffectSource::Data`].
    pub fn of(prior_sd: Option<f64>, posterior_var: f64) -> EffectSource {
        match prior_sd {
            Some(sd) if posterior_var > PRIOR_DOMINATED_FRACTION * sd * sd => EffectSource::Prior,
            _ => EffectSource::Data,
        }
    }

    /// Stable word for reports and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            EffectSource::Data => "data",
            EffectSource::Prior => "prior",
            EffectSource::Absent => "absent",
        }
    }
}

/// The prior of one coefficient.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PriorTerm {
    /// Prior mean [% per unit of the feature; % for the intercept].
    pub mean: f64,
    /// Prior standard deviation, same unit; `None` = flat (no information).
    pub sd: Option<f64>,
    /// Where the numbers come from.
    pub source: String,
}

impl PriorTerm {
    /// Prior precision 1/sd² (0 for a flat prior).
    pub fn precision(&self) -> f64 {
        self.sd.map_or(0.0, |s| 1.0 / (s * s))
    }

    fn flat() -> PriorTerm {
        PriorTerm {
            mean: 0.0,
            sd: None,
            source: "flat (--prior none)".to_string(),
        }
    }
}

/// The prior of the intercept of `joint`'s model.
pub fn intercept_prior(kind: PriorKind, _joint: Joint) -> PriorTerm {
    match kind {
        PriorKind::None => PriorTerm::flat(),
        PriorKind::Paper => PriorTerm {
            mean: 0.0,
            sd: Some(VAGUE_INTERCEPT_SD),
            source: "vague".to_string(),
        },
    }
}

/// The prior of the slope of `feature` in `joint`'s model.
pub fn slope_prior(kind: PriorKind, joint: Joint, feature: Feature) -> PriorTerm {
    if kind == PriorKind::None {
        return PriorTerm::flat();
    }
    match feature {
        Feature::DistanceMm => {
            let mean = match joint {
                Joint::Hip => HIP_DISTANCE_SLOPE,
                Joint::Knee => KNEE_DISTANCE_SLOPE,
            };
            PriorTerm {
                mean,
                sd: Some(mean.abs() * DISTANCE_SD_FACTOR),
                source: "article Fig. 16 (1.2 / 4.6 points per 5 cm), majority direction of the article's statements".to_string(),
            }
        }
        Feature::N => PriorTerm {
            mean: N_SLOPE,
            sd: Some(N_SD),
            source: "assumption: errors fall as the training speed falls (article abstract, section 5.2); magnitude not given by the article".to_string(),
        },
        Feature::HeightCm | Feature::WeightKg | Feature::Bmi => PriorTerm {
            mean: 0.0,
            sd: Some(VAGUE_SLOPE_SD),
            source: "vague".to_string(),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_prior_numbers() {
        let d = slope_prior(PriorKind::Paper, Joint::Hip, Feature::DistanceMm);
        assert!((d.mean - 0.024).abs() < 1e-15 && (d.sd.unwrap() - 0.024).abs() < 1e-15);
        let d = slope_prior(PriorKind::Paper, Joint::Knee, Feature::DistanceMm);
        assert!((d.mean + 0.092).abs() < 1e-15);
        let n = slope_prior(PriorKind::Paper, Joint::Knee, Feature::N);
        assert!(n.mean > 0.0 && n.source.starts_with("assumption"));
        assert!((intercept_prior(PriorKind::Paper, Joint::Hip).precision() - 1e-8).abs() < 1e-20);
        assert!(
            slope_prior(PriorKind::None, Joint::Hip, Feature::N)
                .precision()
                .abs()
                < 1e-300
        );
    }

    #[test]
    fn an_effect_comes_from_the_prior_when_the_data_narrow_it_less_than_half() {
        assert_eq!(EffectSource::of(Some(2.0), 2.01), EffectSource::Prior);
        assert_eq!(EffectSource::of(Some(2.0), 2.0), EffectSource::Data);
        assert_eq!(EffectSource::of(None, 1e9), EffectSource::Data);
        assert_eq!(EffectSource::Absent.as_str(), "absent");
    }

    #[test]
    fn prior_flag() {
        assert_eq!(PriorKind::parse("none").unwrap(), PriorKind::None);
        assert_eq!(
            PriorKind::parse("flat").unwrap_err().to_string(),
            "prior = \"flat\" is not allowed: must be paper or none"
        );
    }
}
