//! What a therapist asks for: the patient, the training focus, targets and limits.

use rehabplan_fits::ErrorModel;
use rehabplan_model::smoothness::{PeakQuantity, SmoothnessLimits, CLINICAL_N_CAP_DEG};
use rehabplan_model::{Device, DeviceParams, ModelError, Subject, SubjectParams};

use rehabplan_model::error::check_ordered;
use rehabplan_model::input_range::{DISTANCE_MAX_MM, DISTANCE_MIN_MM, PERIOD_S};

use crate::error::{PlanError, Result};
use crate::input_range::{
    ANKLE_ROM_MAX_DEG, CLOSURE_MARGIN_MM, DISTANCE_STEP_MM, KNEE_MAX_DEG, KNEE_MIN_DEG, N_MAX_DEG,
    N_MIN_DEG, N_STEP_DEG, TARGET_HIP_ROM_DEG, TARGET_KNEE_ROM_DEG,
};
use crate::limit_set::{limits_of, margin_only, LimitSetName, DEFAULT_ANKLE_ROM_DEG};

/// The training focus: how the predicted hip and knee errors are weighted in the objective.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Focus {
    /// Hip-based training: hip error weight 1, knee 0.25.
    Hip,
    /// Knee-based training: hip error weight 0.25, knee 1.
    Knee,
    /// Both joints alike: weights 1 and 1 (the default).
    #[default]
    Balanced,
}

impl Focus {
    /// Weights (hip, knee) of the squared predicted errors [1/%²].
    pub fn weights(self) -> (f64, f64) {
        match self {
            Focus::Hip => (1.0, 0.25),
            Focus::Knee => (0.25, 1.0),
            Focus::Balanced => (1.0, 1.0),
        }
    }

    /// Stable word for reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Focus::Hip => "hip",
            Focus::Knee => "knee",
            Focus::Balanced => "balanced",
        }
    }
}

impl std::str::FromStr for Focus {
    type Err = PlanError;
    fn from_str(s: &str) -> Result<Focus> {
        match s {
            "hip" => Ok(Focus::Hip),
            "knee" => Ok(Focus::Knee),
            "balanced" => Ok(Focus::Balanced),
            _ => Err(ModelError::Invalid {
                field: "focus",
                value: s.to_string(),
                allowed: "must be hip, knee or balanced".to_string(),
            }
            .into()),
        }
    }
}

/// How a plan finds what relaxing each binding limit by one unit would do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Explain {
    /// A few SQP steps from the plan with the limit relaxed: the optimum nearby, where a
    /// relaxation of one unit moves it (the default).
    #[default]
    Nearby,
    /// A whole new plan with the limit relaxed (scan, SQP from several starts, polish), seeded
    /// with the plan: one more plan for each binding limit.
    Exact,
}

impl Explain {
    /// Stable word (`nearby`, `exact`).
    pub fn as_str(self) -> &'static str {
        match self {
            Explain::Nearby => "nearby",
            Explain::Exact => "exact",
        }
    }
}

impl std::str::FromStr for Explain {
    type Err = PlanError;
    fn from_str(s: &str) -> Result<Explain> {
        match s {
            "nearby" => Ok(Explain::Nearby),
            "exact" => Ok(Explain::Exact),
            _ => Err(ModelError::Invalid {
                field: "explain",
                value: s.to_string(),
                allowed: "must be nearby or exact".to_string(),
            }
            .into()),
        }
    }
}

/// Patient range-of-motion limits. The knee defaults are the normal range of motion of the
/// American Academy of Orthopaedic Surgeons (Joint Motion: Method of Measuring and Recording,
/// 1965): knee flexion 0–135°. The ankle's normal arc there is dorsiflexion 20° + plantarflexion
/// 50° = 70°; the model's ankle (shank to the ankle→pedal link of a rigid foot) is not the
/// anatomical one and sweeps more than 70° at every setting for some of the article's
/// subjects, who trained on the device all the same. So the default ankle limit is the limit
/// set's rule: the smallest whole degree ≥ 70 that leaves each of them a setting (see
/// `limit_set`); an arc beyond 70° also costs in the objective.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RomLimits {
    /// Smallest knee interior angle [deg] (180° − largest flexion). Default 45.
    pub knee_min_deg: f64,
    /// Largest knee interior angle [deg] (no hyperextension). Default 180.
    pub knee_max_deg: f64,
    /// Largest ankle excursion over the cycle [deg], in [1, 180]. Default none: the limit
    /// set's rule (see above).
    pub ankle_excursion_deg: Option<f64>,
}

impl Default for RomLimits {
    fn default() -> Self {
        RomLimits {
            knee_min_deg: 45.0,
            knee_max_deg: 180.0,
            ankle_excursion_deg: None,
        }
    }
}

/// Default smallest hip swing amplitude a plan may use [deg].
pub const DEFAULT_N_MIN_DEG: f64 = 3.0;
/// Default smallest closure margin over the cycle [mm]: the knee–pedal distance stays this far
/// inside [|a₂ − a₃|, a₂ + a₃].
pub const DEFAULT_CLOSURE_MARGIN_MM: f64 = 2.0;

/// Default resolution of the seat's distance scale [mm].
pub const DEFAULT_DISTANCE_STEP_MM: f64 = 5.0;
/// Default resolution of the hip amplitude's setting [deg].
pub const DEFAULT_N_STEP_DEG: f64 = 0.1;

/// A plan request in clinical units, with the defaults written next to each field.
#[derive(Debug, Clone)]
pub struct PlanParams {
    /// The patient (default: the article's reference subject).
    pub subject: SubjectParams,
    /// The device's crank geometry (default: the embedded calibrated device); its distance is
    /// the reference setting the objective pulls towards, its travel is replaced by
    /// `distance_mm`.
    pub device: DeviceParams,
    /// Training focus (default balanced).
    pub focus: Focus,
    /// Target knee range of motion [deg], in [1, 135] (default none).
    pub target_knee_rom_deg: Option<f64>,
    /// Target hip range of motion [deg], in [1, 14] (default 14, the swing at the cap).
    pub target_hip_rom_deg: Option<f64>,
    /// Cycle period [s], in [0.5, 600] (default 5).
    pub period_s: f64,
    /// Seat travel: smallest and largest man-machine distance [mm], each in [100, 2000], the
    /// smallest below the largest (default 400, 900).
    pub distance_mm: (f64, f64),
    /// Smallest hip swing amplitude [deg], in [0.5, n_max] (default 3).
    pub n_min: f64,
    /// Largest hip swing amplitude [deg], in (0, 7]: the clinical cap (default 7).
    pub n_max: f64,
    /// Patient ROM limits (defaults: normal ranges, see [`RomLimits`]).
    pub rom: RomLimits,
    /// Where the smoothness limits come from (default the `reference` set; `None`: only
    /// `limit_overrides` and the singularity margin, for computing the sets themselves).
    pub limit_set: Option<LimitSetName>,
    /// Smoothness limits set one by one, over the set's (`limit NAME=VALUE`).
    pub limit_overrides: Vec<(PeakQuantity, f64)>,
    /// Smallest closure margin [mm], in [0, 100] (default 2).
    pub closure_margin_mm: f64,
    /// Resolution of the seat's distance scale [mm], in [0.1, 50] (default 5): the plan is
    /// given on it, safe over ± half a step.
    pub distance_step_mm: f64,
    /// Resolution of the hip amplitude's setting [deg], in [0.01, 1] (default 0.1): the plan
    /// is given on it, safe over ± half a step.
    pub n_step_deg: f64,
    /// The error model (default: the fit of the article's cohort).
    pub model: ErrorModel,
    /// How the binding limits are explained (default from the plan: [`Explain::Nearby`]).
    pub explain: Explain,
}

impl PlanParams {
    /// The defaults without a limit set: no smoothness limit but the singularity margin and
    /// no ankle limit (what the limit sets' own rules start from).
    pub fn unlimited() -> PlanParams {
        PlanParams {
            limit_set: None,
            ..PlanParams::default()
        }
    }
}

impl Default for PlanParams {
    fn default() -> Self {
        let device = DeviceParams::default();
        PlanParams {
            subject: SubjectParams::default(),
            device,
            focus: Focus::Balanced,
            target_knee_rom_deg: None,
            target_hip_rom_deg: None,
            period_s: 5.0,
            distance_mm: (device.travel_min_mm, device.travel_max_mm),
            n_min: DEFAULT_N_MIN_DEG,
            n_max: CLINICAL_N_CAP_DEG,
            rom: RomLimits::default(),
            limit_set: Some(LimitSetName::Reference),
            limit_overrides: Vec::new(),
            closure_margin_mm: DEFAULT_CLOSURE_MARGIN_MM,
            distance_step_mm: DEFAULT_DISTANCE_STEP_MM,
            n_step_deg: DEFAULT_N_STEP_DEG,
            model: ErrorModel::embedded(),
            explain: Explain::Nearby,
        }
    }
}

/// A validated plan request.
#[derive(Debug, Clone)]
pub struct PlanRequest {
    /// The patient.
    pub subject: Subject,
    /// The inputs it was built from.
    pub params: PlanParams,
    /// The device: the requested crank geometry with the request's seat travel.
    pub device: Device,
    /// Target hip ROM [deg] (explicit or the swing at the cap).
    pub target_hip_rom_deg: f64,
    /// The smoothness limits: the set's for this patient, with the overrides.
    pub smoothness: SmoothnessLimits,
    /// The ankle-arc limit [deg]: the request's, or the set's default rule (none without a
    /// set).
    pub ankle_rom_deg: Option<f64>,
}

impl PlanParams {
    /// Validates every field. An `n_max` above the clinical cap is refused.
    pub fn build(self) -> Result<PlanRequest> {
        if !N_MAX_DEG.contains(self.n_max) {
            return Err(ModelError::OutOfRange {
                field: "n_max",
                value: self.n_max,
                allowed: format!(
                    "must be in [{}, {CLINICAL_N_CAP_DEG}] deg: the clinical cap n <= {CLINICAL_N_CAP_DEG} deg (the article's limit for smooth motion) holds for every plan",
                    N_MAX_DEG.min
                ),
            }
            .into());
        }
        N_MIN_DEG.check(self.n_min)?;
        if self.n_min > self.n_max {
            return Err(ModelError::OutOfRange {
                field: "n_max",
                value: self.n_max,
                allowed: format!("must be at least n_min = {}", self.n_min),
            }
            .into());
        }
        let subject = self.subject.build()?;
        PERIOD_S.check(self.period_s)?;
        let (lo, hi) = self.distance_mm;
        DISTANCE_MIN_MM.check(lo)?;
        DISTANCE_MAX_MM.check(hi)?;
        check_ordered(("distance_min_mm", lo), ("distance_max_mm", hi))?;
        if let Some(t) = self.target_knee_rom_deg {
            TARGET_KNEE_ROM_DEG.check(t)?;
        }
        let target_hip = match self.target_hip_rom_deg {
            Some(t) => TARGET_HIP_ROM_DEG.check(t)?,
            None => 2.0 * CLINICAL_N_CAP_DEG,
        };
        KNEE_MIN_DEG.check(self.rom.knee_min_deg)?;
        KNEE_MAX_DEG.check(self.rom.knee_max_deg)?;
        check_ordered(
            ("knee_min_deg", self.rom.knee_min_deg),
            ("knee_max_deg", self.rom.knee_max_deg),
        )?;
        if let Some(a) = self.rom.ankle_excursion_deg {
            ANKLE_ROM_MAX_DEG.check(a)?;
        }
        CLOSURE_MARGIN_MM.check(self.closure_margin_mm)?;
        let mut smoothness = match self.limit_set {
            Some(set) => limits_of(set, subject.weight_kg),
            None => margin_only(),
        };
        for &(q, v) in &self.limit_overrides {
            smoothness.set(q, v);
        }
        smoothness.validate()?;
        let ankle_rom_deg = self
            .rom
            .ankle_excursion_deg
            .or_else(|| self.limit_set.map(|_| DEFAULT_ANKLE_ROM_DEG));
        DISTANCE_STEP_MM.check(self.distance_step_mm)?;
        N_STEP_DEG.check(self.n_step_deg)?;
        let device = DeviceParams {
            distance_mm: self.device.distance_mm.clamp(lo, hi),
            travel_min_mm: lo,
            travel_max_mm: hi,
            ..self.device
        }
        .build()?;
        Ok(PlanRequest {
            subject,
            device,
            target_hip_rom_deg: target_hip,
            smoothness,
            ankle_rom_deg,
            params: self,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn n_max_above_the_clinical_cap_is_refused_with_a_sentence() {
        let err = PlanParams {
            n_max: 8.0,
            ..PlanParams::default()
        }
        .build()
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "n_max = 8 is not allowed: must be in [0.5, 7] deg: the clinical cap n <= 7 deg (the article's limit for smooth motion) holds for every plan"
        );
    }

    #[test]
    fn defaults_are_valid() {
        let r = PlanParams::default().build().unwrap();
        assert!((r.target_hip_rom_deg - 14.0).abs() < 1e-12);
        assert_eq!(r.params.focus, Focus::Balanced);
        assert!("sideways".parse::<Focus>().is_err());
    }
}
