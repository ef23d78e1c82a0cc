//! The pedal trainer: where its crank axis sits relative to the hip, and the crank itself.
//!
//! The article gives the crank length (131 mm) but neither the man-machine distance d, nor the
//! crank height h, nor the crank phase; the embedded reference device is the geometry that
//! `rehabplan calibrate` fitted to the article's Fig. 6 ranges (DESIGN.md §4.4). It is stored
//! as data with its provenance in `data/reference_device.json`.

use serde::Deserialize;

use crate::error::{check_ordered, ModelError, Result};
use crate::input_range::{
    check_distance_mm, CRANK_HEIGHT_MM, CRANK_MM, CRANK_PHASE_DEG, DISTANCE_MAX_MM, DISTANCE_MIN_MM,
};

/// The embedded reference device, as data (calibrated; see its `provenance` field).
pub const REFERENCE_DEVICE_JSON: &str = include_str!("../data/reference_device.json");

/// Sense of the crank's uniform rotation, seen with x forward and y up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CrankDirection {
    /// Counter-clockwise (the article's "counterclockwise"): the crank angle grows.
    Ccw,
    /// Clockwise: the crank angle falls.
    Cw,
}

impl CrankDirection {
    /// +1 for counter-clockwise, −1 for clockwise.
    pub fn sign(self) -> f64 {
        match self {
            CrankDirection::Ccw => 1.0,
            CrankDirection::Cw => -1.0,
        }
    }

    /// Stable word for reports and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            CrankDirection::Ccw => "ccw",
            CrankDirection::Cw => "cw",
        }
    }
}

impl std::str::FromStr for CrankDirection {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "ccw" => Ok(CrankDirection::Ccw),
            "cw" => Ok(CrankDirection::Cw),
            _ => Err(ModelError::Invalid {
                field: "crank_direction",
                value: s.to_string(),
                allowed: "must be ccw or cw".to_string(),
            }),
        }
    }
}

/// Device inputs in clinical units. `Default` is the embedded reference device
/// (`data/reference_device.json`, calibrated; DESIGN.md §4.4).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct DeviceParams {
    /// Man-machine distance: crank axis ahead of the hip [mm]; must be in
    /// [`travel_min_mm`, `travel_max_mm`]. Default 581.9656 (calibrated).
    pub distance_mm: f64,
    /// Crank axis height relative to the hip (negative = below) [mm]; must be in
    /// [-1000, 1000]. Default -363.2072 (calibrated).
    pub crank_height_mm: f64,
    /// Crank length, axis to pedal joint [mm]; must be in [50, 300]. Default 131 (the article).
    pub crank_mm: f64,
    /// Crank angle from +x at the start of the cycle [deg]; must be in [-360, 360].
    /// Default 7.059 (calibrated).
    pub crank_phase_deg: f64,
    /// Sense of the crank rotation. Default ccw (the article's "counterclockwise").
    pub crank_direction: CrankDirection,
    /// Smallest man-machine distance the seat travel allows [mm]; must be in [100, 2000].
    /// Default 400.
    pub travel_min_mm: f64,
    /// Largest man-machine distance the seat travel allows [mm]; must be in [100, 2000] and
    /// greater than `travel_min_mm`. Default 900.
    pub travel_max_mm: f64,
}

#[derive(Deserialize)]
struct StoredDevice {
    #[serde(flatten)]
    params: DeviceParams,
    #[allow(dead_code)]
    provenance: serde_json::Value,
}

impl Default for DeviceParams {
    fn default() -> Self {
        let stored: StoredDevice =
            serde_json::from_str(REFERENCE_DEVICE_JSON).expect("embedded device data is valid");
        stored.params
    }
}

impl DeviceParams {
    /// Checks every field against the range its doc gives (the travel first: the distance
    /// must lie in it).
    ///
    /// The travel's errors name it `distance_min_mm` / `distance_max_mm`, the planner's words
    /// for the same bounds.
    pub fn validate(&self) -> Result<()> {
        let travel_min = DISTANCE_MIN_MM.check(self.travel_min_mm)?;
        let travel_max = DISTANCE_MAX_MM.check(self.travel_max_mm)?;
        check_ordered(
            ("distance_min_mm", travel_min),
            ("distance_max_mm", travel_max),
        )?;
        check_distance_mm(self.distance_mm, (travel_min, travel_max))?;
        CRANK_HEIGHT_MM.check(self.crank_height_mm)?;
        CRANK_MM.check(self.crank_mm)?;
        CRANK_PHASE_DEG.check(self.crank_phase_deg)?;
        Ok(())
    }

    /// Validates every field ([`DeviceParams::validate`]) and builds the device.
    pub fn build(&self) -> Result<Device> {
        self.validate()?;
        Ok(Device {
            distance_m: self.distance_mm / 1000.0,
            crank_height_m: self.crank_height_mm / 1000.0,
            crank_m: self.crank_mm / 1000.0,
            crank_phase_rad: self.crank_phase_deg.to_radians(),
            direction: self.crank_direction,
            travel_m: (self.travel_min_mm / 1000.0, self.travel_max_mm / 1000.0),
        })
    }
}

/// A validated device in SI units. Build it with [`DeviceParams::build`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Device {
    /// Man-machine distance d: crank axis x relative to the hip [m].
    pub distance_m: f64,
    /// Crank height h: crank axis y relative to the hip [m].
    pub crank_height_m: f64,
    /// Crank length a4 [m].
    pub crank_m: f64,
    /// Crank angle at t = 0 [rad].
    pub crank_phase_rad: f64,
    /// Sense of the crank rotation.
    pub direction: CrankDirection,
    /// Seat travel: the range of d the device allows [m].
    pub travel_m: (f64, f64),
}

impl Device {
    /// The embedded reference (calibrated) device.
    pub fn reference() -> Device {
        DeviceParams::default()
            .build()
            .expect("the embedded device is valid")
    }

    /// The same device moved to man-machine distance `distance_m` [m] (not checked against the travel).
    pub fn at_distance(&self, distance_m: f64) -> Device {
        Device {
            distance_m,
            ..*self
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_device_is_valid_and_in_travel() {
        let d = Device::reference();
        assert!(d.travel_m.0 <= d.distance_m && d.distance_m <= d.travel_m.1);
        assert!((d.crank_m - 0.131).abs() < 1e-12);
        assert!((d.travel_m.0 - 0.4).abs() < 1e-12 && (d.travel_m.1 - 0.9).abs() < 1e-12);
    }

    #[test]
    fn unknown_direction_is_refused() {
        let err = "up".parse::<CrankDirection>().unwrap_err();
        assert_eq!(
            err.to_string(),
            "crank_direction = \"up\" is not allowed: must be ccw or cw"
        );
    }

    #[test]
    fn defaults_are_the_embedded_device() {
        let d = DeviceParams::default();
        assert_eq!(d.validate(), Ok(()));
        assert_eq!(
            (
                d.distance_mm,
                d.crank_height_mm,
                d.crank_mm,
                d.crank_phase_deg
            ),
            (581.9656, -363.2072, 131.0, 7.059)
        );
        assert_eq!((d.travel_min_mm, d.travel_max_mm), (400.0, 900.0));
        assert_eq!(d.crank_direction, CrankDirection::Ccw);
    }

    #[test]
    fn each_bad_field_is_refused_by_name() {
        let d = DeviceParams::default();
        let message = |p: DeviceParams| p.validate().unwrap_err().to_string();
        assert_eq!(
            message(DeviceParams {
                travel_min_mm: 50.0,
                ..d
            }),
            "distance_min_mm = 50 is not allowed: must be a finite number in [100, 2000] mm"
        );
        assert_eq!(
            message(DeviceParams {
                travel_max_mm: 400.0,
                ..d
            }),
            "distance_max_mm = 400 is not allowed: must be greater than distance_min_mm = 400"
        );
        assert_eq!(
            message(DeviceParams {
                crank_height_mm: -1500.0,
                ..d
            }),
            "crank_height_mm = -1500 is not allowed: must be a finite number in [-1000, 1000] mm"
        );
        assert_eq!(
            message(DeviceParams {
                crank_mm: 40.0,
                ..d
            }),
            "crank_mm = 40 is not allowed: must be a finite number in [50, 300] mm"
        );
        assert_eq!(
            message(DeviceParams {
                crank_phase_deg: f64::NAN,
                ..d
            }),
            "crank_phase_deg = NaN is not allowed: must be a finite number in [-360, 360] deg"
        );
    }

    #[test]
    fn distance_outside_travel_is_refused() {
        let err = DeviceParams {
            distance_mm: 1000.0,
            ..DeviceParams::default()
        }
        .build()
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "distance_mm = 1000 is not allowed: must be within the seat travel, from distance_min_mm = 400 to distance_max_mm = 900"
        );
    }
}
