//! The typed documents of `plan --json` and `evaluate --json` (and of the server's API): every
//! key is a field, so the keys are a compile-time promise. Serialised through
//! `serde_json::Value`, whose maps sort keys, the documents list their keys alphabetically.

use rehabplan_fits::{Joint, Prediction};
use rehabplan_model::bodies::{Bodies, GRAVITY_M_S2};
use rehabplan_model::cycle::Ranges;
use rehabplan_model::kinematics::{ANKLE, HIP, KNEE};
use rehabplan_model::smoothness::Peaks;
use rehabplan_model::subject::SCALING_TABLE;
use rehabplan_model::{Device, Subject};
use serde::{Serialize, Serializer};

use crate::advice::Advice;
use crate::bounds::Bounds;
use crate::check::Violation;
use crate::explain::{plan_warnings, warnings};
use crate::limit::Limit;
use crate::limit_set::source_of;
use crate::outcome::{Plan, PlanStatus, Setting};
use crate::problem::{Evaluation, Problem, NORMAL_ANKLE_ARC_DEG};
use crate::request::PlanRequest;

/// A subject in clinical units.
#[derive(Debug, Clone, Serialize)]
pub struct SubjectReport {
    /// Stature [cm].
    pub height_cm: f64,
    /// Body weight [kg].
    pub weight_kg: f64,
    /// Thigh length [mm].
    pub thigh_mm: f64,
    /// Shank length [mm].
    pub shank_mm: f64,
    /// Foot link length [mm].
    pub foot_mm: f64,
    /// How the lengths were found (`measured`, `scaled_from_height`, …).
    pub scaling: &'static str,
    /// The anthropometric table scaled from.
    pub scaling_table: &'static str,
}

impl SubjectReport {
    /// The report of `s`.
    pub fn of(s: &Subject) -> SubjectReport {
        SubjectReport {
            height_cm: s.height_m * 100.0,
            weight_kg: s.weight_kg,
            thigh_mm: s.thigh_m * 1000.0,
            shank_mm: s.shank_m * 1000.0,
            foot_mm: s.foot_m * 1000.0,
            scaling: s.scaling.as_str(),
            scaling_table: SCALING_TABLE,
        }
    }
}

/// A device geometry in clinical units.
#[derive(Debug, Clone, Serialize)]
pub struct DeviceReport {
    /// Man-machine distance [mm] (absent for a plan with no setting).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance_mm: Option<f64>,
    /// Crank axis height relative to the hip [mm] (negative below).
    pub crank_height_mm: f64,
    /// Crank length [mm].
    pub crank_mm: f64,
    /// Crank angle at t = 0 [deg].
    pub crank_phase_deg: f64,
    /// `ccw` or `cw`.
    pub crank_direction: &'static str,
}

impl DeviceReport {
    /// The report of `d`.
    pub fn of(d: &Device) -> DeviceReport {
        DeviceReport {
            distance_mm: Some(d.distance_m * 1000.0),
            crank_height_mm: d.crank_height_m * 1000.0,
            crank_mm: d.crank_m * 1000.0,
            crank_phase_deg: d.crank_phase_rad.to_degrees(),
            crank_direction: d.direction.as_str(),
        }
    }
}

/// One joint's range [deg].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct JointRange {
    /// Smallest angle [deg].
    pub min_deg: f64,
    /// Largest angle [deg].
    pub max_deg: f64,
}

/// The three joints' ranges.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RangesReport {
    /// Hip.
    pub hip: JointRange,
    /// Knee.
    pub knee: JointRange,
    /// Ankle (the model's: shank to the ankle→pedal link).
    pub ankle: JointRange,
}

impl RangesReport {
    /// The report of `r`.
    pub fn of(r: &Ranges) -> RangesReport {
        let joint = |i: usize| JointRange {
            min_deg: r.min[i].to_degrees(),
            max_deg: r.max[i].to_degrees(),
        };
        RangesReport {
            hip: joint(HIP),
            knee: joint(KNEE),
            ankle: joint(ANKLE),
        }
    }
}

/// Every peak of a cycle under a name with its unit, in a fixed order: joint then segment
/// rates, accelerations and jerks, centre-of-mass speeds and accelerations, torques, torque
/// rates, the singularity margin. The names are the limits' names.
pub fn peak_entries(p: &Peaks) -> Vec<(String, f64)> {
    const JOINTS: [&str; 3] = ["hip", "knee", "ankle"];
    const SEGMENTS: [&str; 3] = ["thigh", "shank", "foot"];
    let mut out = Vec::new();
    for (names, values, unit) in [
        (JOINTS, &p.joint_vel_dps, "vel_dps"),
        (JOINTS, &p.joint_acc_dps2, "acc_dps2"),
        (JOINTS, &p.joint_jerk_dps3, "jerk_dps3"),
        (SEGMENTS, &p.segment_vel_dps, "vel_dps"),
        (SEGMENTS, &p.segment_acc_dps2, "acc_dps2"),
        (SEGMENTS, &p.segment_jerk_dps3, "jerk_dps3"),
    ] {
        for (n, v) in names.iter().zip(values) {
            out.push((format!("{n}_{unit}"), *v));
        }
    }
    for (k, n) in SEGMENTS.iter().enumerate() {
        out.push((format!("{n}_com_speed_mm_s"), p.com_speed_mm_s[k]));
        out.push((format!("{n}_com_acc_mm_s2"), p.com_acc_mm_s2[k]));
    }
    for (n, v) in [
        ("hip_torque_nm", p.hip_torque_nm),
        ("crank_torque_nm", p.crank_torque_nm),
        ("hip_torque_rate_nm_s", p.hip_torque_rate_nm_s),
        ("crank_torque_rate_nm_s", p.crank_torque_rate_nm_s),
        ("singularity_margin_deg", p.singularity_margin_deg),
    ] {
        out.push((n.to_string(), v));
    }
    out
}

/// The peaks as one object keyed by [`peak_entries`]' names.
#[derive(Debug, Clone, Copy)]
pub struct PeaksReport(pub Peaks);

impl Serialize for PeaksReport {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(peak_entries(&self.0))
    }
}

/// Mass properties: thigh, shank, foot, crank.
#[derive(Debug, Clone, Serialize)]
pub struct BodiesReport {
    /// The bodies' order.
    pub order: [&'static str; 4],
    /// Masses [kg].
    pub masses_kg: [f64; 4],
    /// Centre of mass from the proximal joint [mm].
    pub com_mm: [f64; 4],
    /// Inertia about the centre of mass [kg m²].
    pub inertia_kgm2: [f64; 4],
    /// Gravity [m/s²].
    pub gravity_m_s2: f64,
}

impl BodiesReport {
    /// The report of `b`.
    pub fn of(b: &Bodies) -> BodiesReport {
        BodiesReport {
            order: ["thigh", "shank", "foot", "crank"],
            masses_kg: b.0.map(|x| x.mass_kg),
            com_mm: b.0.map(|x| x.com_m * 1000.0),
            inertia_kgm2: b.0.map(|x| x.inertia_kgm2),
            gravity_m_s2: GRAVITY_M_S2,
        }
    }
}

/// A value per joint of the error model.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PerJoint<T> {
    /// Hip.
    pub hip: T,
    /// Knee.
    pub knee: T,
}

/// Where the effects of n and d on a joint's error came from (`data` or `prior`).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct EffectsSource {
    /// The effect of n.
    pub n: &'static str,
    /// The effect of the distance.
    pub distance_mm: &'static str,
}

/// One constraint at a setting.
#[derive(Debug, Clone, Serialize)]
pub struct ConstraintReport {
    /// The limit.
    pub constraint: Limit,
    /// `max` (value ≤ limit) or `min`.
    pub kind: &'static str,
    /// The limit's value.
    pub limit: f64,
    /// The value at the setting (absent where the loop does not close).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    /// Where the limit comes from.
    pub source: String,
}

/// How far a broken limit is past: a number, or why it could not be evaluated.
#[derive(Debug, Clone, Copy, Serialize)]
#[serde(untagged)]
pub enum Amount {
    /// In the limit's unit.
    Past(f64),
    /// Not evaluated.
    NotEvaluated(&'static str),
}

/// A broken limit.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ViolationReport {
    /// The limit.
    pub constraint: Limit,
    /// How far past it.
    pub amount: Amount,
}

impl ViolationReport {
    /// The reports of `v`.
    pub fn all(v: &[Violation]) -> Vec<ViolationReport> {
        v.iter()
            .map(|v| ViolationReport {
                constraint: v.limit,
                amount: if v.amount.is_finite() {
                    Amount::Past(v.amount)
                } else {
                    Amount::NotEvaluated("not evaluated: the loop does not close")
                },
            })
            .collect()
    }
}

/// Everything about one setting, shared by `plan` and `evaluate` (same keys, same meaning).
#[derive(Debug, Clone, Serialize)]
pub struct SettingReport {
    /// Hip swing amplitude [deg].
    pub n: f64,
    /// Man-machine distance [mm].
    pub distance_mm: f64,
    /// The objective F.
    pub objective: f64,
    /// Predicted errors [%], never below 0 (a linear model's negative prediction is shown as
    /// 0, with a warning).
    pub predicted_error_pct: PerJoint<f64>,
    /// Their 95 % prediction intervals [%], cut at 0 the same way.
    pub prediction_interval_pct: PerJoint<[f64; 2]>,
    /// Sampled joint ranges (absent where the loop does not close).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ranges: Option<RangesReport>,
    /// Peaks (absent where the loop does not close).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peaks: Option<PeaksReport>,
    /// Every constraint of the request at the setting.
    pub constraints: Vec<ConstraintReport>,
    /// The requested ranges of motion beside what the setting gives.
    pub targets: TargetsReport,
}

/// A requested range of motion and what the setting achieves [deg].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TargetReport {
    /// What was asked for (absent: no target).
    pub requested: Option<f64>,
    /// What the setting's cycle gives (absent where the loop does not close).
    pub achieved: Option<f64>,
}

/// The hip and knee targets.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TargetsReport {
    /// Hip range of motion [deg].
    pub hip_rom_deg: TargetReport,
    /// Knee range of motion [deg].
    pub knee_rom_deg: TargetReport,
}

/// A prediction as shown: mean, 95 % interval low and high [%], each never below 0 % (a
/// linear model's negative prediction is shown as 0, with a warning).
pub fn shown_prediction(p: &Prediction) -> [f64; 3] {
    [p.mean_pct, p.interval95_pct.0, p.interval95_pct.1].map(|v| v.max(0.0))
}

impl SettingReport {
    /// The report of `e` for `req`.
    pub fn of(req: &PlanRequest, e: &Evaluation) -> SettingReport {
        let [h, k] = e.predicted.map(|p| shown_prediction(&p));
        let rom = |j: usize| {
            e.ranges
                .as_ref()
                .map(|r| (r.max[j] - r.min[j]).to_degrees())
        };
        SettingReport {
            n: e.x[0],
            distance_mm: e.x[1],
            objective: e.objective(),
            predicted_error_pct: PerJoint {
                hip: h[0],
                knee: k[0],
            },
            prediction_interval_pct: PerJoint {
                hip: [h[1], h[2]],
                knee: [k[1], k[2]],
            },
            ranges: e.ranges.as_ref().map(RangesReport::of),
            peaks: e.peaks.map(PeaksReport),
            constraints: e
                .constraints
                .iter()
                .map(|c| ConstraintReport {
                    constraint: c.limit,
                    kind: c.limit.sense().kind(),
                    limit: c.bound,
                    value: c.value.is_finite().then_some(c.value),
                    source: limit_source(req, c.limit),
                })
                .collect(),
            targets: TargetsReport {
                hip_rom_deg: TargetReport {
                    requested: Some(req.target_hip_rom_deg),
                    achieved: rom(HIP),
                },
                knee_rom_deg: TargetReport {
                    requested: req.params.target_knee_rom_deg,
                    achieved: rom(KNEE),
                },
            },
        }
    }
}

/// What a plan or a what-if was asked for: the box, the patient, the device, the error model.
#[derive(Debug, Clone, Serialize)]
pub struct RequestReport {
    /// The limit set (`reference`, `article`, `article-linear`; `none`).
    pub limit_set: &'static str,
    /// The box of the request.
    pub bounds: Bounds,
    /// Where the n and d effects came from.
    pub effects_source: PerJoint<EffectsSource>,
    /// The patient.
    pub subject: SubjectReport,
    /// The device (its distance: the setting's, absent when there is no setting).
    pub device: DeviceReport,
}

impl RequestReport {
    /// The report of `req`, with the device at `distance_mm` if there is a setting.
    pub fn of(req: &PlanRequest, distance_mm: Option<f64>) -> RequestReport {
        let problem = Problem::new(req);
        let sources = |j: Joint| {
            let s = problem.effect_sources(j);
            EffectsSource {
                n: s[0].1.as_str(),
                distance_mm: s[1].1.as_str(),
            }
        };
        let mut device = DeviceReport::of(&req.device);
        device.distance_mm = distance_mm;
        RequestReport {
            limit_set: req.params.limit_set.map_or("none", |s| s.as_str()),
            bounds: Bounds::of(req),
            effects_source: PerJoint {
                hip: sources(Joint::Hip),
                knee: sources(Joint::Knee),
            },
            subject: SubjectReport::of(&req.subject),
            device,
        }
    }
}

/// A binding limit.
#[derive(Debug, Clone, Serialize)]
pub struct BindingReport {
    /// The limit.
    pub constraint: Limit,
    /// Its multiplier.
    pub multiplier: f64,
    /// In words.
    pub explanation: String,
}

/// Why a plan is infeasible.
#[derive(Debug, Clone, Serialize)]
pub struct ReasonReport {
    /// The limit that makes it so (`limits` when no single one does).
    #[serde(serialize_with = "limit_or_limits")]
    pub limit: Option<Limit>,
    /// In words.
    pub sentence: String,
    /// The nearest setting beyond the box that works (absent: none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nearest: Option<Setting>,
}

fn limit_or_limits<S: Serializer>(l: &Option<Limit>, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(l.map_or("limits", Limit::name))
}

/// The document of `plan --json`.
#[derive(Debug, Clone, Serialize)]
pub struct PlanReport {
    /// `solved`, `infeasible` or `not_converged`.
    pub status: &'static str,
    /// What was asked for.
    #[serde(flatten)]
    pub request: RequestReport,
    /// The dialled setting (absent when no setting works: nothing that looks like one is
    /// shown).
    #[serde(flatten)]
    pub setting: Option<SettingReport>,
    /// The continuous optimum the dialled setting was rounded from.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub continuous_optimum: Option<Setting>,
    /// The box around the dialled setting over which every limit holds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<Bounds>,
    /// The binding limits (at the continuous optimum).
    pub binding: Vec<BindingReport>,
    /// Why the plan is infeasible (infeasible plans only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<ReasonReport>,
    /// Changes of the device or protocol that make a plan possible, each found by planning
    /// with it (infeasible plans; empty otherwise).
    pub advice: Vec<Advice>,
    /// Limits broken at the setting (a plan with a setting breaks none).
    pub violations: Vec<ViolationReport>,
    /// Cautions.
    pub warnings: Vec<String>,
    /// SQP iterations of the winning start.
    pub iterations: usize,
    /// Wall time [µs].
    pub solve_us: u64,
}

impl PlanReport {
    /// The report of plan `p` of `req`, with the advice found for it.
    pub fn of(req: &PlanRequest, p: &Plan, advice: &[Advice]) -> PlanReport {
        let (reason, setting) = match &p.status {
            PlanStatus::Infeasible {
                limit,
                sentence,
                nearest,
            } => (
                Some(ReasonReport {
                    limit: *limit,
                    sentence: sentence.clone(),
                    nearest: *nearest,
                }),
                None,
            ),
            _ => (None, Some(SettingReport::of(req, &p.evaluation))),
        };
        let violations = match setting {
            Some(_) => ViolationReport::all(&p.violations),
            None => Vec::new(),
        };
        PlanReport {
            status: p.status.as_str(),
            request: RequestReport::of(req, setting.as_ref().map(|s| s.distance_mm)),
            setting,
            continuous_optimum: p.continuous_optimum,
            tolerance: p.tolerance,
            binding: p
                .binding
                .iter()
                .map(|b| BindingReport {
                    constraint: b.limit,
                    multiplier: b.multiplier,
                    explanation: b.explanation.clone(),
                })
                .collect(),
            reason,
            advice: advice.to_vec(),
            // an infeasible plan's least-violating point is no setting: its numbers stay out
            violations,
            warnings: plan_warnings(req, p),
            iterations: p.iterations,
            solve_us: p.solve_us as u64,
        }
    }
}

/// The document of `evaluate --json`.
#[derive(Debug, Clone, Serialize)]
pub struct EvaluateReport {
    /// What was asked for.
    #[serde(flatten)]
    pub request: RequestReport,
    /// The setting.
    #[serde(flatten)]
    pub setting: SettingReport,
    /// Whether every limit holds.
    pub feasible: bool,
    /// Limits broken at the setting.
    pub violations: Vec<ViolationReport>,
    /// Cautions.
    pub warnings: Vec<String>,
}

impl EvaluateReport {
    /// The report of evaluation `e` of `req`, which breaks `violations`.
    pub fn of(req: &PlanRequest, e: &Evaluation, violations: &[Violation]) -> EvaluateReport {
        EvaluateReport {
            request: RequestReport::of(req, Some(e.x[1])),
            setting: SettingReport::of(req, e),
            feasible: violations.is_empty(),
            violations: ViolationReport::all(violations),
            warnings: warnings(req, e),
        }
    }
}

/// Where `limit` of `req` comes from, in words: the request, the set, or the design's rule.
fn limit_source(req: &PlanRequest, limit: Limit) -> String {
    let p = &req.params;
    match limit {
        Limit::Peak(q) if p.limit_overrides.iter().any(|(o, _)| *o == q) => {
            "the request (limit NAME=VALUE)".to_string()
        }
        Limit::Peak(q) => match p.limit_set {
            Some(set) => source_of(set, q),
            None => "design default".to_string(),
        },
        Limit::AnkleRom if p.rom.ankle_excursion_deg.is_none() => format!(
            "the ankle rule: the smallest whole degree >= {NORMAL_ANKLE_ARC_DEG} (AAOS normal arc) that leaves each of the article's six subjects a setting"
        ),
        Limit::ClosureMargin => {
            "design: the knee-pedal distance kept inside the loop's closable range".to_string()
        }
        Limit::KneeMin if (p.rom.knee_min_deg - 45.0).abs() < 1e-12 => {
            "AAOS normal range: knee flexion 135 deg".to_string()
        }
        Limit::KneeMax if (p.rom.knee_max_deg - 180.0).abs() < 1e-12 => {
            "no hyperextension".to_string()
        }
        Limit::NMax => "the clinical cap n <= 7 deg, or the request".to_string(),
        _ => "the request".to_string(),
    }
}
