//! The patient: stature, weight and the three leg segment lengths (§4.6 of DESIGN.md).
//!
//! Lengths that were not measured are scaled from height with the ratios of the article's
//! Table I (P95 adult male, "Chinese adult human body size", GB 10000-1988): thigh 480 mm,
//! shank 393 mm, foot 131 mm at a stature of 1775 mm and a weight of 75 kg.

use crate::error::Result;
use crate::input_range::{FOOT_MM, HEIGHT_CM, SHANK_MM, THIGH_MM, WEIGHT_KG};

/// Table I: thigh length H→K of the reference subject [m].
pub const TABLE_I_THIGH_M: f64 = 0.480;
/// Table I: shank length K→A of the reference subject [m].
pub const TABLE_I_SHANK_M: f64 = 0.393;
/// Table I: foot link A→P (ankle to pedal joint) of the reference subject [m].
pub const TABLE_I_FOOT_M: f64 = 0.131;
/// P95 stature of GB 10000-1988, the stature Table I belongs to [m].
pub const TABLE_I_HEIGHT_M: f64 = 1.775;
/// P95 weight of GB 10000-1988, the weight Table I's masses belong to [kg].
pub const TABLE_I_WEIGHT_KG: f64 = 75.0;
/// Name of the anthropometric table every scaled quantity comes from.
pub const SCALING_TABLE: &str = "article Table I (P95 adult male, GB 10000-1988)";

/// How the segment lengths of a [`Subject`] were obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scaling {
    /// The article's reference subject itself (Table I).
    Reference,
    /// All three lengths measured.
    Measured,
    /// All three lengths scaled from height with Table I's ratios.
    FromHeight,
    /// Some lengths measured, the others scaled from height.
    PartlyMeasured,
}

impl Scaling {
    /// Stable word for reports and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Scaling::Reference => "reference",
            Scaling::Measured => "measured",
            Scaling::FromHeight => "scaled_from_height",
            Scaling::PartlyMeasured => "partly_measured",
        }
    }
}

/// The inputs a subject is built from, in clinical units; `None` lengths are scaled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubjectParams {
    /// Stature [cm]; must be in [100, 230]. Default 177.5 (Table I).
    pub height_cm: f64,
    /// Body weight [kg]; must be in [20, 250]. Default 75 (Table I).
    pub weight_kg: f64,
    /// Measured thigh length hip→knee [mm]; must be in [200, 800]. Default: scaled.
    pub thigh_mm: Option<f64>,
    /// Measured shank length knee→ankle [mm]; must be in [200, 700]. Default: scaled.
    pub shank_mm: Option<f64>,
    /// Measured foot link ankle→pedal joint [mm]; must be in [50, 300]. Default: scaled.
    pub foot_mm: Option<f64>,
}

impl Default for SubjectParams {
    fn default() -> Self {
        SubjectParams {
            height_cm: TABLE_I_HEIGHT_M * 100.0,
            weight_kg: TABLE_I_WEIGHT_KG,
            thigh_mm: None,
            shank_mm: None,
            foot_mm: None,
        }
    }
}

impl SubjectParams {
    /// Checks every field against the range its doc gives (lengths only when given).
    pub fn validate(&self) -> Result<()> {
        HEIGHT_CM.check(self.height_cm)?;
        WEIGHT_KG.check(self.weight_kg)?;
        for (range, given) in [
            (THIGH_MM, self.thigh_mm),
            (SHANK_MM, self.shank_mm),
            (FOOT_MM, self.foot_mm),
        ] {
            if let Some(mm) = given {
                range.check(mm)?;
            }
        }
        Ok(())
    }

    /// Validates every field ([`SubjectParams::validate`]) and builds the subject, scaling
    /// the lengths not given from height (Table I's ratios).
    pub fn build(&self) -> Result<Subject> {
        self.validate()?;
        let height_m = self.height_cm / 100.0;
        let scale = height_m / TABLE_I_HEIGHT_M;
        let length = |given: Option<f64>, table: f64| given.map_or(table * scale, |mm| mm / 1000.0);
        let measured = [self.thigh_mm, self.shank_mm, self.foot_mm]
            .iter()
            .filter(|l| l.is_some())
            .count();
        let is_reference = *self == SubjectParams::default();
        let scaling = match measured {
            _ if is_reference => Scaling::Reference,
            0 => Scaling::FromHeight,
            3 => Scaling::Measured,
            _ => Scaling::PartlyMeasured,
        };
        Ok(Subject {
            height_m,
            weight_kg: self.weight_kg,
            thigh_m: length(self.thigh_mm, TABLE_I_THIGH_M),
            shank_m: length(self.shank_mm, TABLE_I_SHANK_M),
            foot_m: length(self.foot_mm, TABLE_I_FOOT_M),
            scaling,
        })
    }
}

/// A validated subject in SI units. Build it with [`SubjectParams::build`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Subject {
    /// Stature [m].
    pub height_m: f64,
    /// Body weight [kg].
    pub weight_kg: f64,
    /// Thigh a1, hip→knee [m].
    pub thigh_m: f64,
    /// Shank a2, knee→ankle [m].
    pub shank_m: f64,
    /// Foot link a3, ankle→pedal joint [m].
    pub foot_m: f64,
    /// Where the lengths came from.
    pub scaling: Scaling,
}

impl Subject {
    /// The article's reference subject (Table I: 480/393/131 mm, 177.5 cm, 75 kg).
    pub fn reference() -> Subject {
        SubjectParams::default()
            .build()
            .expect("the reference subject is valid")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_is_table_i() {
        let s = Subject::reference();
        assert!((s.thigh_m - 0.480).abs() < 1e-12);
        assert!((s.shank_m - 0.393).abs() < 1e-12);
        assert!((s.foot_m - 0.131).abs() < 1e-12);
        assert_eq!(s.scaling, Scaling::Reference);
    }

    #[test]
    fn unmeasured_lengths_scale_with_height() {
        let s = SubjectParams {
            height_cm: 159.75,
            thigh_mm: Some(450.0),
            ..SubjectParams::default()
        }
        .build()
        .unwrap();
        assert!((s.thigh_m - 0.450).abs() < 1e-12);
        assert!((s.shank_m - 0.393 * 0.9).abs() < 1e-12);
        assert_eq!(s.scaling, Scaling::PartlyMeasured);
    }

    #[test]
    fn bad_lengths_are_refused_with_field_and_range() {
        for bad in [-1.0, 0.0, f64::NAN, f64::INFINITY] {
            let err = SubjectParams {
                shank_mm: Some(bad),
                ..SubjectParams::default()
            }
            .build()
            .unwrap_err();
            assert_eq!(
                err.to_string(),
                format!(
                    "shank_mm = {bad} is not allowed: must be a finite number in [200, 700] mm"
                )
            );
        }
        let err = SubjectParams {
            weight_kg: 300.0,
            ..SubjectParams::default()
        }
        .build()
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "weight_kg = 300 is not allowed: must be a finite number in [20, 250] kg"
        );
    }
}
