//! Flags shared by several commands, and their conversion into model parameters.

use clap::Args;
use rehabplan_model::{CrankDirection, CycleParams, DeviceParams, SubjectParams};
use rehabplan_planner::batch::PlanFields;

/// The patient. Every flag defaults to the article's reference subject (Table I).
#[derive(Debug, Clone, Args)]
pub struct SubjectArgs {
    /// Stature [cm], 100–230 (required by plan and evaluate; elsewhere default 177.5, Table I).
    #[arg(long, value_name = "CM")]
    pub height_cm: Option<f64>,
    /// Body weight [kg], 20–250 (required by plan and evaluate; elsewhere default 75, Table I).
    #[arg(long, value_name = "KG")]
    pub weight_kg: Option<f64>,
    /// Measured thigh length hip→knee [mm], 200–800 (default: scaled from height).
    #[arg(long, value_name = "MM")]
    pub thigh_mm: Option<f64>,
    /// Measured shank length knee→ankle [mm], 200–700 (default: scaled from height).
    #[arg(long, value_name = "MM")]
    pub shank_mm: Option<f64>,
    /// Measured foot link ankle→pedal joint [mm], 50–300 (default: scaled from height).
    #[arg(long, value_name = "MM")]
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

/// The crank's geometry. Every flag defaults to the embedded calibrated device.
#[derive(Debug, Clone, Args)]
pub struct CrankArgs {
    /// Crank length [mm], 50–300 (default 131, the article's prototype).
    #[arg(long, value_name = "MM")]
    pub crank_mm: Option<f64>,
    /// Crank axis height relative to the hip, negative below [mm] (default: calibrated).
    #[arg(long, value_name = "MM")]
    pub crank_height_mm: Option<f64>,
    /// Crank angle from the forward horizontal at t = 0 [deg] (default: calibrated).
    #[arg(long, value_name = "DEG")]
    pub crank_phase_deg: Option<f64>,
    /// Sense of the crank rotation: ccw or cw (default ccw).
    #[arg(long, value_name = "ccw|cw")]
    pub crank_direction: Option<String>,
}

impl CrankArgs {
    /// The device parameters with these crank flags (not yet validated except the direction).
    pub fn params(&self) -> rehabplan_model::Result<DeviceParams> {
        let d = DeviceParams::default();
        Ok(DeviceParams {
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

/// The device geometry: the crank and the man-machine distance.
#[derive(Debug, Clone, Args)]
pub struct DeviceArgs {
    #[command(flatten)]
    pub crank: CrankArgs,
    /// Man-machine distance: crank axis ahead of the hip [mm], within the seat travel
    /// (default: the calibrated device).
    #[arg(long, value_name = "MM")]
    pub distance_mm: Option<f64>,
    /// Near end of the seat travel [mm], 100-2000 (default 400).
    #[arg(long, value_name = "MM")]
    pub distance_min_mm: Option<f64>,
    /// Far end of the seat travel [mm], 100-2000 (default 900).
    #[arg(long, value_name = "MM")]
    pub distance_max_mm: Option<f64>,
}

impl DeviceArgs {
    /// The device parameters (not yet validated except the direction word). A seat travel
    /// that leaves out the default distance is refused by the end the user gave: the default
    /// is no value the user typed.
    pub fn params(&self) -> rehabplan_model::Result<DeviceParams> {
        let p = self.crank.params()?;
        let (lo, hi) = (
            self.distance_min_mm.unwrap_or(p.travel_min_mm),
            self.distance_max_mm.unwrap_or(p.travel_max_mm),
        );
        if self.distance_mm.is_none() {
            let d = p.distance_mm;
            let refused = match (self.distance_min_mm, self.distance_max_mm) {
                (Some(min), _) if min > d => Some(("distance_min_mm", min, "at most")),
                (_, Some(max)) if max < d => Some(("distance_max_mm", max, "at least")),
                _ => None,
            };
            if let Some((field, value, side)) = refused {
                return Err(rehabplan_model::ModelError::OutOfRange {
                    field,
                    value,
                    allowed: format!(
                        "must be {side} the default man-machine distance, {d:.2} mm, or give distance_mm = D within the travel"
                    ),
                });
            }
        }
        Ok(DeviceParams {
            distance_mm: self.distance_mm.unwrap_or(p.distance_mm),
            travel_min_mm: lo,
            travel_max_mm: hi,
            ..p
        })
    }
}

/// The training cycle (the article's protocol by default).
#[derive(Debug, Clone, Args)]
pub struct CycleArgs {
    /// Hip swing amplitude n [deg], in (0, 45] (default 10, the article's Fig. 6).
    #[arg(long, value_name = "DEG")]
    pub n: Option<f64>,
    /// Cycle period T [s], 0.5-600 (default 5).
    #[arg(long, value_name = "S")]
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

/// The plan flags shared by `plan` and `evaluate` (the patient fields of `batch` rows too).
#[derive(Debug, Clone, Args)]
pub struct PlanArgs {
    #[command(flatten)]
    pub subject: SubjectArgs,
    #[command(flatten)]
    pub crank: CrankArgs,
    /// Training focus: hip, knee or balanced (default balanced; weights hip/knee 1/0.25,
    /// 0.25/1, 1/1 on the squared predicted errors).
    #[arg(long, value_name = "hip|knee|balanced")]
    pub focus: Option<String>,
    /// Target knee range of motion [deg] (default none).
    #[arg(long, value_name = "DEG")]
    pub target_knee_rom_deg: Option<f64>,
    /// Target hip range of motion [deg] (default 14: the swing at the clinical cap n = 7).
    #[arg(long, value_name = "DEG")]
    pub target_hip_rom_deg: Option<f64>,
    /// Cycle period T [s], 0.5-600 (default 5).
    #[arg(long, value_name = "S")]
    pub period_s: Option<f64>,
    /// Near end of the seat travel [mm] (default 400).
    #[arg(long, value_name = "MM")]
    pub distance_min_mm: Option<f64>,
    /// Far end of the seat travel [mm] (default 900).
    #[arg(long, value_name = "MM")]
    pub distance_max_mm: Option<f64>,
    /// Smallest hip swing amplitude n [deg] (default 3).
    #[arg(long, value_name = "DEG")]
    pub n_min: Option<f64>,
    /// Largest hip swing amplitude n [deg] (default 7; above 7 is refused: the clinical cap).
    #[arg(long, value_name = "DEG")]
    pub n_max: Option<f64>,
    /// Smallest knee angle [deg] (default 45: knee flexion 135°, AAOS normal range).
    #[arg(long, value_name = "DEG")]
    pub knee_min_deg: Option<f64>,
    /// Largest knee angle [deg] (default 180: no hyperextension).
    #[arg(long, value_name = "DEG")]
    pub knee_max_deg: Option<f64>,
    /// Largest ankle excursion over the cycle [deg] (default none; the AAOS normal arc is 70:
    /// dorsiflexion 20° + plantarflexion 50°).
    #[arg(long, value_name = "DEG")]
    pub ankle_rom_max_deg: Option<f64>,
    /// The smoothness limit set: reference (default: the model's peaks at the article's
    /// accepted motion x an envelope factor), article (Fig. 9 as angular rates) or
    /// article-linear (Fig. 9 as centre-of-mass speeds).
    #[arg(long = "limits", value_name = "reference|article|article-linear")]
    pub limit_set: Option<String>,
    /// Set one limit, NAME=VALUE, repeatable: any constraint name of `plan --json` that is a
    /// smoothness limit (e.g. foot_acc_dps2, shank_com_speed_mm_s), or closure_margin_mm.
    #[arg(long = "limit", value_name = "NAME=VALUE")]
    pub limits: Vec<String>,
    /// Resolution of the seat's distance scale [mm] (default 5): the plan is given on it and
    /// is safe over half a step either way.
    #[arg(long, value_name = "MM")]
    pub distance_step_mm: Option<f64>,
    /// Resolution of the hip amplitude's setting [deg] (default 0.1): the plan is given on it
    /// and is safe over half a step either way.
    #[arg(long, value_name = "DEG")]
    pub n_step_deg: Option<f64>,
    /// Error model file written by `rehabplan fit --out` (default: the embedded fit of the
    /// article's cohort).
    #[arg(long, value_name = "FILE")]
    pub model: Option<std::path::PathBuf>,
}

impl PlanArgs {
    /// Refuses a plan or what-if without the patient's height and weight: the predicted
    /// errors depend on both, and a default patient would silently stand in.
    pub fn require_patient(&self) -> anyhow::Result<()> {
        for (flag, given, what) in [
            (
                "--height-cm",
                self.subject.height_cm,
                "stature in cm, 100-230",
            ),
            (
                "--weight-kg",
                self.subject.weight_kg,
                "body weight in kg, 20-250",
            ),
        ] {
            if given.is_none() {
                return Err(super::BadInput(format!(
                    "{flag} is required: the patient's {what} (the predicted errors depend on it)"
                ))
                .into());
            }
        }
        Ok(())
    }

    /// The fields these flags set.
    pub fn fields(&self) -> rehabplan_model::Result<PlanFields> {
        Ok(PlanFields {
            subject: self.subject.params(),
            device: self.crank.params()?,
            focus: self.focus.clone(),
            target_knee_rom_deg: self.target_knee_rom_deg,
            target_hip_rom_deg: self.target_hip_rom_deg,
            period_s: self.period_s,
            distance_min_mm: self.distance_min_mm,
            distance_max_mm: self.distance_max_mm,
            n_min: self.n_min,
            n_max: self.n_max,
            knee_min_deg: self.knee_min_deg,
            knee_max_deg: self.knee_max_deg,
            ankle_rom_max_deg: self.ankle_rom_max_deg,
            limit_set: self.limit_set.clone(),
            limits: self.limits.clone(),
            distance_step_mm: self.distance_step_mm,
            n_step_deg: self.n_step_deg,
        })
    }

    /// The error model these flags name (or the embedded one).
    pub fn error_model(&self) -> anyhow::Result<rehabplan_fits::ErrorModel> {
        match &self.model {
            Some(path) => rehabplan_fits::ErrorModel::load(path)
                .map_err(|e| super::BadInput(format!("--model {e}")).into()),
            None => Ok(rehabplan_fits::ErrorModel::embedded()),
        }
    }
}
