//! Flags shared by several commands, and their conversion into model parameters.

use clap::Args;
use rehabplan_model::{CrankDirection, CycleParams, DeviceParams, SubjectParams};

/// The patient. Every flag defaults to the article's reference subject (Table I).
#[derive(Debug, Clone, Args)]
pub struct SubjectArgs {
    /// Stature [cm], 100–230 (default 177.5, Table I).
    #[arg(long, value_name = "CM", allow_negative_numbers = true)]
    pub height_cm: Option<f64>,
    /// Body weight [kg], 20–250 (default 75, Table I).
    #[arg(long, value_name = "KG", allow_negative_numbers = true)]
    pub weight_kg: Option<f64>,
    /// Measured thigh length hip→knee [mm], 200–800 (default: scaled from height).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub thigh_mm: Option<f64>,
    /// Measured shank length knee→ankle [mm], 200–700 (default: scaled from height).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub shank_mm: Option<f64>,
    /// Measured foot link ankle→pedal joint [mm], 50–300 (default: scaled from height).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub foot_mm: Option<f64>,
}

impl SubjectArgs {
    /// The subject parameters (not yet validated).
    pub fn params(&self) -> SubjectParams {
        let d = SubjectParams::default();
        SubjectParams {
            height_cm: self.height_cm.unwrap_or(d.height_cm),
            weight_kg: self.weight_kg.unwrap_or(d.weight_kg),
            thigh_mm: self.thigh_mm,
            shank_mm: self.shank_mm,
            foot_mm: self.foot_mm,
        }
    }
}

/// The device geometry. Every flag defaults to the embedded calibrated device.
#[derive(Debug, Clone, Args)]
pub struct DeviceArgs {
    /// Crank length [mm], 50–300 (default 131, the article's prototype).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub crank_mm: Option<f64>,
    /// Man-machine distance: crank axis ahead of the hip [mm], within the seat travel
    /// (default: the calibrated device).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub distance_mm: Option<f64>,
    /// Crank axis height relative to the hip, negative below [mm] (default: calibrated).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub crank_height_mm: Option<f64>,
    /// Crank angle from the forward horizontal at t = 0 [deg] (default: calibrated).
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    pub crank_phase_deg: Option<f64>,
    /// Sense of the crank rotation: ccw or cw (default ccw).
    #[arg(long, value_name = "ccw|cw")]
    pub crank_direction: Option<String>,
}

impl DeviceArgs {
    /// The device parameters (not yet validated except the direction word).
    pub fn params(&self) -> rehabplan_model::Result<DeviceParams> {
        let d = DeviceParams::default();
        Ok(DeviceParams {
            distance_mm: self.distance_mm.unwrap_or(d.distance_mm),
            crank_height_mm: self.crank_height_mm.unwrap_or(d.crank_height_mm),
            crank_mm: self.crank_mm.unwrap_or(d.crank_mm),
            crank_phase_deg: self.crank_phase_deg.unwrap_or(d.crank_phase_deg),
            crank_direction: match &self.crank_direction {
                Some(s) => s.parse::<CrankDirection>()?,
                None => d.crank_direction,
            },
            ..d
        })
    }
}

/// The training cycle (the article's protocol by default).
#[derive(Debug, Clone, Args)]
pub struct CycleArgs {
    /// Hip swing amplitude n [deg], in (0, 45] (default 10, the article's Fig. 6).
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    pub n: Option<f64>,
    /// Cycle period T [s], in (0, 600] (default 5).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub period_s: Option<f64>,
    /// Number of steps N; N + 1 points including both ends (default 50).
    #[arg(long, value_name = "N")]
    pub samples: Option<usize>,
}

impl CycleArgs {
    /// The cycle parameters (not yet validated).
    pub fn params(&self) -> CycleParams {
        let d = CycleParams::default();
        CycleParams {
            n_deg: self.n.unwrap_or(d.n_deg),
            period_s: self.period_s.unwrap_or(d.period_s),
            samples: self.samples.unwrap_or(d.samples),
        }
    }
}
