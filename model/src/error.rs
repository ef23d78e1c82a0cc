//! The one error type of the model crate.

use std::fmt;

use crate::input_range::InputRange;
use crate::integrator::IntegrationFailure;

/// What can go wrong when building or evaluating the model.
///
/// Every message is one line naming the field, the value and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A parameter outside its allowed range (also NaN and infinities).
    #[error("{field} = {} is not allowed: {allowed}", short_number(*.value))]
    OutOfRange {
        /// Boundary name of the parameter, with its unit (`thigh_mm`).
        field: &'static str,
        /// The value given, in the unit of `field`.
        value: f64,
        /// What is allowed, in words (`must be in [250, 700]`).
        allowed: String,
    },
    /// A parameter that is not one of the allowed words.
    #[error("{field} = {value:?} is not allowed: {allowed}")]
    Invalid {
        /// Boundary name of the parameter.
        field: &'static str,
        /// The value given.
        value: String,
        /// What is allowed, in words.
        allowed: String,
    },
    /// The leg and the crank cannot form a closed loop somewhere on the cycle.
    #[error("{0}")]
    Closure(ClosureFailure),
    /// Calibration found no geometry at all that closes the loop.
    #[error("calibration failed: {0}")]
    Calibration(String),
    /// Forward dynamics stopped before its end time (the motion left the closable set).
    #[error("{0}")]
    Integration(IntegrationFailure),
}

/// Where and why the loop failed to close.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosureFailure {
    /// Time on the cycle [s].
    pub t_s: f64,
    /// Crank angle from +x at that time [deg].
    pub crank_deg: f64,
    /// Knee-to-pedal distance |K − P| [mm].
    pub knee_pedal_mm: f64,
    /// The interval |K − P| must lie in: [|a2 − a3|, a2 + a3] [mm].
    pub allowed_mm: (f64, f64),
    /// Man-machine distances within the device travel that close the whole cycle [mm], if any.
    pub closing_distances_mm: Option<(f64, f64)>,
    /// Whether the travel was searched for `closing_distances_mm` (else nothing is claimed).
    pub searched: bool,
}

impl fmt::Display for ClosureFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "the loop cannot close at crank angle {:.1} deg (t = {:.3} s): knee-pedal distance {:.1} mm is outside [{:.1}, {:.1}] mm",
            self.crank_deg, self.t_s, self.knee_pedal_mm, self.allowed_mm.0, self.allowed_mm.1
        )?;
        match self.closing_distances_mm {
            Some((lo, hi)) => write!(
                f,
                "; a man-machine distance in [{lo:.0}, {hi:.0}] mm would close the loop"
            ),
            None => write!(
                f,
                "; no man-machine distance in the seat travel closes the loop"
            ),
        }
    }
}

/// A number as a message shows it: as typed for everyday magnitudes, in exponent form when
/// it would take many digits (`1e300`, not 301 of them).
pub fn short_number(x: f64) -> String {
    let plain = x.to_string();
    if plain.len() <= 16 {
        plain
    } else {
        format!("{x:e}")
    }
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, ModelError>;

/// Checks that `value` is finite and in `[min, max]`; the error names `field` (a range of
/// the settings, not one of the input-range tables).
pub fn check_range(field: &'static str, value: f64, min: f64, max: f64) -> Result<f64> {
    InputRange::closed(field, min, max, "").check(value)
}

/// Checks that `value` is finite and strictly positive and at most `max`.
pub(crate) fn check_positive(field: &'static str, value: f64, max: f64) -> Result<f64> {
    InputRange::positive(field, max, "").check(value)
}

/// Checks that `value` is finite and in the open interval `(min, max)`.
pub(crate) fn check_open(field: &'static str, value: f64, min: f64, max: f64) -> Result<f64> {
    if value.is_finite() && min < value && value < max {
        Ok(value)
    } else {
        Err(ModelError::OutOfRange {
            field,
            value,
            allowed: format!("must be a finite number in ({min}, {max})"),
        })
    }
}

/// Checks that an interval's upper end `hi` lies above its lower end `lo` (both already checked).
pub fn check_ordered(
    (lo_field, lo): (&'static str, f64),
    (hi_field, hi): (&'static str, f64),
) -> Result<()> {
    if lo < hi {
        Ok(())
    } else {
        Err(ModelError::OutOfRange {
            field: hi_field,
            value: hi,
            allowed: format!("must be greater than {lo_field} = {lo}"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_message_names_field_value_and_range() {
        let e = check_range("height_cm", f64::NAN, 100.0, 230.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "height_cm = NaN is not allowed: must be a finite number in [100, 230]"
        );
        let e = check_positive("period_s", 0.0, 600.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "period_s = 0 is not allowed: must be a finite number in (0, 600]"
        );
    }
}
