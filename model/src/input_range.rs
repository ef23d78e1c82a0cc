//! What each quantity a user sets may be: one range per quantity, used by every command, the
//! patients file and the server alike, so that the same value is never accepted by one and
//! refused by another.

use crate::error::{ModelError, Result};

/// The values one quantity may take: finite, from `min` (excluded when `min_open`) to `max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputRange {
    /// Boundary name of the quantity, with its unit (`height_cm`).
    pub field: &'static str,
    /// Smallest value.
    pub min: f64,
    /// Whether `min` itself is excluded.
    pub min_open: bool,
    /// Largest value.
    pub max: f64,
    /// Unit, for messages (`cm`).
    pub unit: &'static str,
}

impl InputRange {
    /// Finite values in `[min, max]`.
    pub const fn closed(field: &'static str, min: f64, max: f64, unit: &'static str) -> Self {
        InputRange {
            field,
            min,
            min_open: false,
            max,
            unit,
        }
    }

    /// Finite values in `(0, max]`.
    pub const fn positive(field: &'static str, max: f64, unit: &'static str) -> Self {
        InputRange {
            field,
            min: 0.0,
            min_open: true,
            max,
            unit,
        }
    }

    /// Whether `value` is allowed.
    pub fn contains(&self, value: f64) -> bool {
        value.is_finite()
            && value <= self.max
            && if self.min_open {
                value > self.min
            } else {
                value >= self.min
            }
    }

    /// The range in words: `a finite number in [100, 230] cm`.
    pub fn describe(&self) -> String {
        let open = if self.min_open { '(' } else { '[' };
        let range = format!("a finite number in {open}{}, {}]", self.min, self.max);
        if self.unit.is_empty() {
            range
        } else {
            format!("{range} {}", self.unit)
        }
    }

    /// `value` if allowed; otherwise the error naming the field, the value and the range.
    pub fn check(&self, value: f64) -> Result<f64> {
        if self.contains(value) {
            Ok(value)
        } else {
            Err(ModelError::OutOfRange {
                field: self.field,
                value,
                allowed: format!("must be {}", self.describe()),
            })
        }
    }
}

/// Stature.
pub const HEIGHT_CM: InputRange = InputRange::closed("height_cm", 100.0, 230.0, "cm");
/// Body weight.
pub const WEIGHT_KG: InputRange = InputRange::closed("weight_kg", 20.0, 250.0, "kg");
/// A measured thigh, hip to knee.
pub const THIGH_MM: InputRange = InputRange::closed("thigh_mm", 200.0, 800.0, "mm");
/// A measured shank, knee to ankle.
pub const SHANK_MM: InputRange = InputRange::closed("shank_mm", 200.0, 700.0, "mm");
/// A measured foot link, ankle to pedal joint.
pub const FOOT_MM: InputRange = InputRange::closed("foot_mm", 50.0, 300.0, "mm");
/// The near end of the seat travel.
pub const DISTANCE_MIN_MM: InputRange = InputRange::closed("distance_min_mm", 100.0, 2000.0, "mm");
/// The far end of the seat travel.
pub const DISTANCE_MAX_MM: InputRange = InputRange::closed("distance_max_mm", 100.0, 2000.0, "mm");
/// The crank axis height relative to the hip.
pub const CRANK_HEIGHT_MM: InputRange =
    InputRange::closed("crank_height_mm", -1000.0, 1000.0, "mm");
/// The crank length.
pub const CRANK_MM: InputRange = InputRange::closed("crank_mm", 50.0, 300.0, "mm");
/// The crank angle at t = 0.
pub const CRANK_PHASE_DEG: InputRange = InputRange::closed("crank_phase_deg", -360.0, 360.0, "deg");
/// The hip swing amplitude n of a simulated or evaluated cycle (a plan's is capped at 7).
pub const AMPLITUDE_DEG: InputRange =
    InputRange::positive("n", crate::cycle::MAX_AMPLITUDE_DEG, "deg");
/// The cycle period T: from a brisk half second to ten minutes.
pub const PERIOD_S: InputRange = InputRange::closed("period_s", 0.5, 600.0, "s");

/// Every range of this table.
pub const ALL: [InputRange; 12] = [
    HEIGHT_CM,
    WEIGHT_KG,
    THIGH_MM,
    SHANK_MM,
    FOOT_MM,
    DISTANCE_MIN_MM,
    DISTANCE_MAX_MM,
    CRANK_HEIGHT_MM,
    CRANK_MM,
    CRANK_PHASE_DEG,
    AMPLITUDE_DEG,
    PERIOD_S,
];

/// The man-machine distance: within the seat travel `[min_mm, max_mm]` (already checked).
pub fn check_distance_mm(value: f64, (min_mm, max_mm): (f64, f64)) -> Result<f64> {
    if value.is_finite() && (min_mm..=max_mm).contains(&value) {
        Ok(value)
    } else {
        Err(ModelError::OutOfRange {
            field: "distance_mm",
            value,
            allowed: format!(
                "must be within the seat travel, from distance_min_mm = {min_mm} to distance_max_mm = {max_mm}"
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_are_as_described() {
        assert!(HEIGHT_CM.contains(100.0) && HEIGHT_CM.contains(230.0));
        assert!(!HEIGHT_CM.contains(99.99) && !HEIGHT_CM.contains(f64::INFINITY));
        assert!(!AMPLITUDE_DEG.contains(0.0) && AMPLITUDE_DEG.contains(1e-9));
        assert_eq!(PERIOD_S.describe(), "a finite number in [0.5, 600] s");
        assert_eq!(AMPLITUDE_DEG.describe(), "a finite number in (0, 45] deg");
        assert_eq!(
            HEIGHT_CM.check(f64::NEG_INFINITY).unwrap_err().to_string(),
            "height_cm = -inf is not allowed: must be a finite number in [100, 230] cm"
        );
        assert_eq!(
            check_distance_mm(950.0, (400.0, 900.0)).unwrap_err().to_string(),
            "distance_mm = 950 is not allowed: must be within the seat travel, from distance_min_mm = 400 to distance_max_mm = 900"
        );
    }
}
