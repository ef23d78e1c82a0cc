//! The plan fields a flag or a patients-file row can set, and the request they make.

use rehabplan_fits::ErrorModel;
use rehabplan_model::{DeviceParams, SubjectParams};

use crate::error::Result;
use crate::limit::LimitOverride;
use crate::request::{PlanParams, PlanRequest};

/// The plan fields that a flag or a patients-file row can set (the error model aside), in
/// the patients file's names; `None` takes the default of [`PlanParams`].
#[derive(Debug, Clone, Default)]
pub struct PlanFields {
    /// The patient (height, weight, measured lengths).
    pub subject: SubjectParams,
    /// The crank geometry.
    pub device: DeviceParams,
    /// `hip`, `knee` or `balanced` (default balanced).
    pub focus: Option<String>,
    /// Target knee ROM [deg].
    pub target_knee_rom_deg: Option<f64>,
    /// Target hip ROM [deg].
    pub target_hip_rom_deg: Option<f64>,
    /// Cycle period [s].
    pub period_s: Option<f64>,
    /// Near end of the seat travel [mm].
    pub distance_min_mm: Option<f64>,
    /// Far end of the seat travel [mm].
    pub distance_max_mm: Option<f64>,
    /// Smallest hip swing amplitude [deg].
    pub n_min: Option<f64>,
    /// Largest hip swing amplitude [deg].
    pub n_max: Option<f64>,
    /// Smallest knee angle [deg].
    pub knee_min_deg: Option<f64>,
    /// Largest knee angle [deg].
    pub knee_max_deg: Option<f64>,
    /// Largest ankle excursion [deg].
    pub ankle_rom_max_deg: Option<f64>,
    /// The limit set: `reference`, `article` or `article-linear` (default reference).
    pub limit_set: Option<String>,
    /// Limit overrides, `NAME=VALUE`.
    pub limits: Vec<String>,
    /// Resolution of the seat's distance scale [mm].
    pub distance_step_mm: Option<f64>,
    /// Resolution of the hip amplitude's setting [deg].
    pub n_step_deg: Option<f64>,
}

impl PlanFields {
    /// The validated plan request, with `model` as the error model.
    pub fn request(&self, model: ErrorModel) -> Result<PlanRequest> {
        let mut p = PlanParams {
            subject: self.subject,
            device: self.device,
            model,
            ..PlanParams::default()
        };
        if let Some(f) = &self.focus {
            p.focus = f.parse()?;
        }
        if let Some(s) = &self.limit_set {
            p.limit_set = Some(s.parse()?);
        }
        p.target_knee_rom_deg = self.target_knee_rom_deg;
        p.target_hip_rom_deg = self.target_hip_rom_deg;
        p.period_s = self.period_s.unwrap_or(p.period_s);
        p.distance_mm = (
            self.distance_min_mm.unwrap_or(p.distance_mm.0),
            self.distance_max_mm.unwrap_or(p.distance_mm.1),
        );
        p.n_max = self.n_max.unwrap_or(p.n_max);
        // the default smallest n yields to a smaller largest n the user asked for
        p.n_min = self.n_min.unwrap_or(p.n_min.min(p.n_max));
        p.rom.knee_min_deg = self.knee_min_deg.unwrap_or(p.rom.knee_min_deg);
        p.rom.knee_max_deg = self.knee_max_deg.unwrap_or(p.rom.knee_max_deg);
        p.rom.ankle_excursion_deg = self.ankle_rom_max_deg.or(p.rom.ankle_excursion_deg);
        p.distance_step_mm = self.distance_step_mm.unwrap_or(p.distance_step_mm);
        p.n_step_deg = self.n_step_deg.unwrap_or(p.n_step_deg);
        let mut set = Vec::new();
        for spec in &self.limits {
            let o: LimitOverride = spec.parse()?;
            if set.contains(&o.limit) {
                return Err(rehabplan_model::ModelError::Invalid {
                    field: "limit",
                    value: spec.clone(),
                    allowed: format!(
                        "sets {} a second time: give each limit once",
                        o.limit.name()
                    ),
                }
                .into());
            }
            set.push(o.limit);
            o.limit.set(&mut p, o.value);
        }
        p.build()
    }
}
