//! Limit sets (DESIGN §4.5): where the smoothness limits come from, each limit with its
//! source.
//!
//! - `reference` (the default): every limit is the Lagrange model's own continuous peak over
//!   the motion the article accepts — its reference subject (Table I), n = 7°, T = 5 s, on the
//!   calibrated device at its calibrated distance — times one envelope factor. The peaks are
//!   computed when first needed, never typed in. Torques and torque rates scale with body
//!   weight (every segment's mass does, §4.6), so that a heavier leg is not refused for its
//!   weight: the limit bounds how rough the motion is, not how heavy the patient.
//! - `article`: the article's Fig. 9 numbers as segment angular rates (°/s, °/s²), the first
//!   version's default.
//! - `article-linear`: the same numbers as centre-of-mass speeds and accelerations (mm/s,
//!   mm/s²), the reading its panels support.
//!
//! The envelope factor and the default ankle-arc limit follow one rule each: the ankle limit
//! is the smallest whole degree ≥ 70 (AAOS's normal arc) that leaves each of the article's six
//! subjects (Table IV measured lengths) a plan (solved, so a setting safe as dialled); the
//! factor is the smallest multiple of 0.1 (≥ 1) that then keeps each of them planned under
//! every reference limit. They take a few dozen plans to find, too many for every start, so
//! they are constants that this module's tests re-derive by planning: a change of the model
//! that moves them fails CI with the values the rule now gives (`search_the_rules`).

use std::sync::OnceLock;

use rehabplan_model::smoothness::{analyse, PeakQuantity, Peaks, SmoothnessLimits};
use rehabplan_model::{CycleParams, Device, Subject, SubjectParams};

/// The article's accepted protocol: the reference motion of the `reference` set.
const REFERENCE_N_DEG: f64 = 7.0;
const REFERENCE_PERIOD_S: f64 = 5.0;
/// The reference subject's weight [kg] (Table I), the scale of the torque limits.
const REFERENCE_WEIGHT_KG: f64 = 75.0;
/// The article's Fig. 9 peaks at n = 7: thigh, shank, foot velocity and acceleration.
const FIG9_VEL: [f64; 3] = [52.0, 130.0, 150.0];
const FIG9_ACC: [f64; 3] = [68.0, 163.0, 219.0];
/// The smallest distance of the ankle from its singular poses in every set [deg].
const SINGULARITY_MARGIN_DEG: f64 = 10.0;

/// Which limit set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LimitSetName {
    /// The Lagrange model's peaks at the accepted motion × the envelope factor (default).
    #[default]
    Reference,
    /// Fig. 9 as segment angular rates.
    Article,
    /// Fig. 9 as centre-of-mass speeds and accelerations.
    ArticleLinear,
}

impl LimitSetName {
    /// Every set.
    pub const ALL: [LimitSetName; 3] = [
        LimitSetName::Reference,
        LimitSetName::Article,
        LimitSetName::ArticleLinear,
    ];

    /// Stable word (`article-linear`).
    pub fn as_str(self) -> &'static str {
        match self {
            LimitSetName::Reference => "reference",
            LimitSetName::Article => "article",
            LimitSetName::ArticleLinear => "article-linear",
        }
    }
}

impl std::str::FromStr for LimitSetName {
    type Err = crate::PlanError;
    fn from_str(s: &str) -> crate::Result<LimitSetName> {
        LimitSetName::ALL
            .into_iter()
            .find(|n| n.as_str() == s)
            .ok_or_else(|| {
                rehabplan_model::ModelError::Invalid {
                    field: "limits",
                    value: s.to_string(),
                    allowed: "must be reference, article or article-linear".to_string(),
                }
                .into()
            })
    }
}

/// The envelope factor of the `reference` set, chosen by the rule of the module doc and
/// re-derived by planning the six subjects in this module's tests (which fail, naming the
/// values the rule gives, if the model changes).
pub const REFERENCE_FACTOR: f64 = 2.5;
/// The default ankle-arc limit [deg], chosen and re-derived the same way.
pub const DEFAULT_ANKLE_ROM_DEG: f64 = 81.0;

/// The model's continuous peaks at the accepted motion, computed once per process.
pub fn reference_peaks() -> &'static Peaks {
    static PEAKS: OnceLock<Peaks> = OnceLock::new();
    PEAKS.get_or_init(accepted_motion_peaks)
}

/// No smoothness limit but the ankle's distance from its singular pose: what every set starts
/// from, and a request without a set keeps.
pub fn margin_only() -> SmoothnessLimits {
    let mut l = SmoothnessLimits::none();
    l.set(PeakQuantity::SingularityMargin, SINGULARITY_MARGIN_DEG);
    l
}

/// The smoothness limits of a set for a patient of `weight_kg`.
pub fn limits_of(set: LimitSetName, weight_kg: f64) -> SmoothnessLimits {
    let mut l = margin_only();
    match set {
        LimitSetName::Reference => return reference_limits(REFERENCE_FACTOR, weight_kg),
        LimitSetName::Article | LimitSetName::ArticleLinear => {
            use rehabplan_model::smoothness::Segment;
            for (k, s) in Segment::ALL.into_iter().enumerate() {
                let (vel, acc) = if set == LimitSetName::Article {
                    (PeakQuantity::SegmentVel(s), PeakQuantity::SegmentAcc(s))
                } else {
                    (PeakQuantity::ComSpeed(s), PeakQuantity::ComAcc(s))
                };
                l.set(vel, FIG9_VEL[k]);
                l.set(acc, FIG9_ACC[k]);
            }
        }
    }
    l
}

/// The `reference` limits with envelope `factor` for a patient of `weight_kg`.
pub fn reference_limits(factor: f64, weight_kg: f64) -> SmoothnessLimits {
    let mut l = margin_only();
    for q in PeakQuantity::all().filter(|q| !q.is_lower_limit()) {
        l.set(q, factor * reference_peak(reference_peaks(), q, weight_kg));
    }
    l
}

/// Where a smoothness limit of `set` comes from, in words.
pub fn source_of(set: LimitSetName, q: PeakQuantity) -> String {
    if q.is_lower_limit() {
        return format!(
            "design: the ankle kept {SINGULARITY_MARGIN_DEG} deg from its singular (straight) pose"
        );
    }
    match set {
        LimitSetName::Reference => {
            let weight = if is_torque(q) {
                ", scaled by body weight / 75 kg"
            } else {
                ""
            };
            format!(
                "reference: the model's peak at the article's accepted motion (Table I subject, n = 7 deg, T = 5 s, calibrated device) x {REFERENCE_FACTOR:.1}{weight}"
            )
        }
        LimitSetName::Article => "article Fig. 9 read as segment angular rates".to_string(),
        LimitSetName::ArticleLinear => {
            "article Fig. 9 read as centre-of-mass speed and acceleration".to_string()
        }
    }
}

fn is_torque(q: PeakQuantity) -> bool {
    matches!(
        q,
        PeakQuantity::HipTorque
            | PeakQuantity::CrankTorque
            | PeakQuantity::HipTorqueRate
            | PeakQuantity::CrankTorqueRate
    )
}

/// The reference peak of `q` for a patient of `weight_kg` (torques scale with weight).
fn reference_peak(peaks: &Peaks, q: PeakQuantity, weight_kg: f64) -> f64 {
    let v = q.of(peaks);
    if is_torque(q) {
        v * weight_kg / REFERENCE_WEIGHT_KG
    } else {
        v
    }
}

/// The model's continuous peaks at the accepted motion.
fn accepted_motion_peaks() -> Peaks {
    let model =
        rehabplan_model::dynamics::DynamicModel::new(&Subject::reference(), &Device::reference());
    let cycle = CycleParams {
        n_deg: REFERENCE_N_DEG,
        period_s: REFERENCE_PERIOD_S,
        samples: crate::problem::PLAN_SAMPLES,
    }
    .build()
    .expect("the accepted protocol is a valid cycle");
    analyse(&model, &cycle)
        .expect("the reference subject's loop closes at the accepted motion")
        .peaks
}

/// The article's six subjects with their measured lengths (Table IV; the foot scaled).
pub fn article_subjects() -> Vec<SubjectParams> {
    let mut rows = csv::Reader::from_reader(rehabplan_fits::job::PAPER_COHORT_CSV.as_bytes());
    let header = rows
        .headers()
        .expect("the embedded cohort has a header")
        .clone();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .expect("a cohort column")
    };
    let (h, w, t, s) = (
        col("height_cm"),
        col("weight_kg"),
        col("thigh_mm"),
        col("shank_mm"),
    );
    rows.records()
        .map(|r| {
            let r = r.expect("the embedded cohort reads");
            let num = |i: usize| r[i].parse::<f64>().expect("a number");
            SubjectParams {
                height_cm: num(h),
                weight_kg: num(w),
                thigh_mm: Some(num(t)),
                shank_mm: Some(num(s)),
                foot_mm: None,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::outcome::PlanStatus;
    use crate::plan::plan;
    use crate::problem::NORMAL_ANKLE_ARC_DEG;
    use crate::request::PlanParams;

    /// Prints what the rules give, searching by planning (run by hand with --ignored).
    #[test]
    #[ignore]
    fn search_the_rules() {
        let ankle = (70..=100)
            .map(f64::from)
            .find(|a| all_six_solve(*a, None).is_ok())
            .unwrap();
        let factor = (10..=60)
            .map(|k| k as f64 / 10.0)
            .find(|f| all_six_solve(ankle, Some(*f)).is_ok())
            .unwrap();
        eprintln!("rules: ankle {ankle} factor {factor}");
    }

    /// Whether every article subject plans `solved` with the ankle limit `ankle` and the
    /// reference limits of envelope `factor` (`None`: no smoothness limit but the margin).
    fn all_six_solve(ankle: f64, factor: Option<f64>) -> Result<(), String> {
        for (k, s) in article_subjects().into_iter().enumerate() {
            let mut p = PlanParams::unlimited();
            p.subject = s;
            p.rom.ankle_excursion_deg = Some(ankle);
            if let Some(f) = factor {
                let l = reference_limits(f, s.weight_kg);
                p.limit_overrides = PeakQuantity::all()
                    .filter_map(|q| l.get(q).map(|v| (q, v)))
                    .collect();
            }
            let status = plan(&p.build().unwrap()).unwrap().status;
            if status != PlanStatus::Solved {
                return Err(format!("subject {}: {status:?}", k + 1));
            }
        }
        Ok(())
    }

    #[test]
    fn the_rules_choose_the_ankle_limit_and_the_factor_from_the_six_subjects() {
        // the ankle: the smallest whole degree >= 70 that leaves each subject a plan
        all_six_solve(DEFAULT_ANKLE_ROM_DEG, None).expect("every subject plans at the ankle limit");
        if DEFAULT_ANKLE_ROM_DEG > NORMAL_ANKLE_ARC_DEG {
            assert!(
                all_six_solve(DEFAULT_ANKLE_ROM_DEG - 1.0, None).is_err(),
                "one degree less would do: the rule gives a smaller ankle limit"
            );
        }
        // the factor: the smallest multiple of 0.1 (>= 1) that then keeps them all
        all_six_solve(DEFAULT_ANKLE_ROM_DEG, Some(REFERENCE_FACTOR)).expect("every subject plans");
        if REFERENCE_FACTOR > 1.0 + 1e-9 {
            assert!(
                all_six_solve(DEFAULT_ANKLE_ROM_DEG, Some(REFERENCE_FACTOR - 0.1)).is_err(),
                "0.1 less would do: the rule gives a smaller factor"
            );
        }
    }

    #[test]
    fn the_reference_peaks_are_the_accepted_motion() {
        // the prescribed hip: peak speed 2 pi n / T
        let hip =
            PeakQuantity::JointVel(rehabplan_model::smoothness::Joint::Hip).of(reference_peaks());
        assert!(
            (hip - std::f64::consts::TAU * 7.0 / 5.0).abs() < 1e-6,
            "{hip}"
        );
        // the accepted motion keeps the ankle far enough from its singular poses for one cycle
        // of PLAN_SAMPLES steps to resolve its peaks (accepted_motion_peaks takes no finer one)
        let margin = reference_peaks().singularity_margin_deg;
        assert!(
            margin >= crate::problem::RESOLVED_MARGIN_DEG,
            "margin {margin}"
        );
        // torques scale with body weight, the rest does not
        let l = limits_of(LimitSetName::Reference, 150.0);
        let r = limits_of(LimitSetName::Reference, 75.0);
        let q = PeakQuantity::HipTorque;
        assert!((l.get(q).unwrap() / r.get(q).unwrap() - 2.0).abs() < 1e-12);
        let v = PeakQuantity::SegmentVel(rehabplan_model::smoothness::Segment::Foot);
        assert!((l.get(v).unwrap() - r.get(v).unwrap()).abs() < 1e-12);
        assert_eq!(
            "article-linear".parse::<LimitSetName>().unwrap(),
            LimitSetName::ArticleLinear
        );
        assert_eq!(
            "fig9".parse::<LimitSetName>().unwrap_err().to_string(),
            "limits = \"fig9\" is not allowed: must be reference, article or article-linear"
        );
    }
}
