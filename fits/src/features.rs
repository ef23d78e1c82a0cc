//! The joints whose error is modelled and the patient features the models use.

use crate::error::{FitsError, Result};

/// A joint whose angle error is modelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Joint {
    /// The hip (angle between the thigh and the downward vertical).
    Hip,
    /// The knee (interior angle between thigh and shank).
    Knee,
}

impl Joint {
    /// Both joints, in report order.
    pub const ALL: [Joint; 2] = [Joint::Hip, Joint::Knee];

    /// Stable word for reports and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Joint::Hip => "hip",
            Joint::Knee => "knee",
        }
    }

    /// 0 for the hip, 1 for the knee (index into per-joint arrays).
    pub fn index(self) -> usize {
        self as usize
    }
}

/// A patient feature the error models may use, in clinical units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Feature {
    /// Stature [cm].
    HeightCm,
    /// Body weight [kg].
    WeightKg,
    /// Body-mass index weight / height² [kg/m²], derived from height and weight.
    Bmi,
    /// Hip swing amplitude n of the training cycle [deg].
    N,
    /// Man-machine distance d [mm].
    DistanceMm,
}

impl Feature {
    /// Every feature, in the order of the sufficient statistics.
    pub const ALL: [Feature; 5] = [
        Feature::HeightCm,
        Feature::WeightKg,
        Feature::Bmi,
        Feature::N,
        Feature::DistanceMm,
    ];

    /// The default features of the multivariate model: height, weight, n and distance (BMI is
    /// left out because it is a function of the first two).
    pub const DEFAULT: [Feature; 4] = [
        Feature::HeightCm,
        Feature::WeightKg,
        Feature::N,
        Feature::DistanceMm,
    ];

    /// Boundary name, with the unit (`height_cm`).
    pub fn as_str(self) -> &'static str {
        match self {
            Feature::HeightCm => "height_cm",
            Feature::WeightKg => "weight_kg",
            Feature::Bmi => "bmi",
            Feature::N => "n",
            Feature::DistanceMm => "distance_mm",
        }
    }

    /// The unit of the feature, for reports.
    pub fn unit(self) -> &'static str {
        match self {
            Feature::HeightCm => "cm",
            Feature::WeightKg => "kg",
            Feature::Bmi => "kg/m2",
            Feature::N => "deg",
            Feature::DistanceMm => "mm",
        }
    }

    /// Position in [`Feature::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// Parses a comma-separated list (`height_cm,weight_kg,n`): no repeats, at least one.
    pub fn parse_list(s: &str) -> Result<Vec<Feature>> {
        let invalid = |allowed: &str| FitsError::Invalid {
            field: "features",
            value: s.to_string(),
            allowed: allowed.to_string(),
        };
        let mut out = Vec::new();
        for word in s.split(',').map(str::trim) {
            let f = word.parse::<Feature>().map_err(|_| {
                // the word as typed, but short: the whole value is in the message already
                let shown: String = word.chars().take(40).collect();
                let cut = if shown.len() < word.len() { "…" } else { "" };
                invalid(&format!(
                    "\"{shown}{cut}\" is not a feature: must be a comma-separated list of {}",
                    Feature::names()
                ))
            })?;
            if out.contains(&f) {
                return Err(invalid(&format!("{word} is listed twice")));
            }
            out.push(f);
        }
        Ok(out)
    }

    /// `height_cm, weight_kg, bmi, n, distance_mm`.
    pub fn names() -> String {
        Feature::ALL.map(Feature::as_str).join(", ")
    }
}

impl std::str::FromStr for Feature {
    type Err = FitsError;
    fn from_str(s: &str) -> Result<Feature> {
        Feature::ALL
            .into_iter()
            .find(|f| f.as_str() == s)
            .ok_or_else(|| FitsError::Invalid {
                field: "feature",
                value: s.to_string(),
                allowed: format!("must be one of {}", Feature::names()),
            })
    }
}

/// One patient, as the error models see them (clinical units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PatientFeatures {
    /// Stature [cm].
    pub height_cm: f64,
    /// Body weight [kg].
    pub weight_kg: f64,
    /// Hip swing amplitude n [deg].
    pub n: f64,
    /// Man-machine distance d [mm].
    pub distance_mm: f64,
}

impl PatientFeatures {
    /// Body-mass index weight / (height/100)² [kg/m²].
    pub fn bmi(&self) -> f64 {
        bmi(self.height_cm, self.weight_kg)
    }

    /// The same patient with feature `f` set to `value`; `None` for [`Feature::Bmi`], which
    /// follows from height and weight.
    pub fn with_value(&self, f: Feature, value: f64) -> Option<PatientFeatures> {
        let mut p = *self;
        match f {
            Feature::HeightCm => p.height_cm = value,
            Feature::WeightKg => p.weight_kg = value,
            Feature::Bmi => return None,
            Feature::N => p.n = value,
            Feature::DistanceMm => p.distance_mm = value,
        }
        Some(p)
    }

    /// The value of one feature.
    pub fn value(&self, f: Feature) -> f64 {
        match f {
            Feature::HeightCm => self.height_cm,
            Feature::WeightKg => self.weight_kg,
            Feature::Bmi => self.bmi(),
            Feature::N => self.n,
            Feature::DistanceMm => self.distance_mm,
        }
    }
}

/// Body-mass index [kg/m²] from stature [cm] and weight [kg].
pub fn bmi(height_cm: f64, weight_kg: f64) -> f64 {
    let h = height_cm / 100.0;
    weight_kg / (h * h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_bmi_is_derived() {
        for f in Feature::ALL {
            assert_eq!(f.as_str().parse::<Feature>().unwrap(), f);
        }
        let p = PatientFeatures {
            height_cm: 170.0,
            weight_kg: 65.0,
            n: 7.0,
            distance_mm: 580.0,
        };
        assert!((p.value(Feature::Bmi) - 22.491349480968857).abs() < 1e-12);
        assert!((p.value(Feature::DistanceMm) - 580.0).abs() < 1e-12);
    }

    #[test]
    fn feature_lists_are_checked() {
        assert_eq!(
            Feature::parse_list("height_cm, n").unwrap(),
            vec![Feature::HeightCm, Feature::N]
        );
        assert_eq!(
            Feature::parse_list("height_cm,age").unwrap_err().to_string(),
            "features = \"height_cm,age\" is not allowed: \"age\" is not a feature: must be a comma-separated list of height_cm, weight_kg, bmi, n, distance_mm"
        );
        assert_eq!(
            Feature::parse_list("n,n").unwrap_err().to_string(),
            "features = \"n,n\" is not allowed: n is listed twice"
        );
    }
}
