//! Smoothness of a training cycle (DESIGN.md §4.5): the peaks the planner limits.
//!
//! Over the N + 1 sample points of a cycle: peak |rate|, |acceleration| and |jerk| of each
//! clinical joint and of each leg segment (all analytic), peak |τ_hip| and |τ_crank| from the
//! inverse dynamics and the peaks of their rates (central differences over the periodic cycle,
//! error O((T/N)²)), and the smallest distance of the ankle from its singular poses.
//!
//! The default limits are the article's peaks for its accepted protocol at n = 7 (§4.3, Fig. 9):
//! segment angular velocity thigh 52, shank 130, foot 150 °/s and angular acceleration thigh 68,
//! shank 163, foot 219 °/s² — "no rougher than the protocol the article accepts". The clinical
//! cap n ≤ 7 is [`CLINICAL_N_CAP_DEG`]; nothing may raise it.

use crate::cycle::{simulate_into, Cycle, Sample};
use crate::dynamics::{inverse_dynamics, DynamicModel, DynamicsSample};
use crate::error::{ModelError, Result};
use crate::kinematics::{singularity_margin, FOOT, SHANK, THIGH};

/// The article's clinical cap on the hip swing amplitude n [deg] (§4.3: smooth motion for
/// n ≤ 7). A hard limit: no plan may exceed it, whatever the model allows.
pub const CLINICAL_N_CAP_DEG: f64 = 7.0;

/// Peaks of one cycle, in clinical units. Joint arrays: hip, knee, ankle; segment arrays:
/// thigh, shank, foot.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Peaks {
    /// Peak |joint angular velocity| [°/s].
    pub joint_vel_dps: [f64; 3],
    /// Peak |joint angular acceleration| [°/s²].
    pub joint_acc_dps2: [f64; 3],
    /// Peak |joint angular jerk| [°/s³].
    pub joint_jerk_dps3: [f64; 3],
    /// Peak |segment angular velocity| [°/s].
    pub segment_vel_dps: [f64; 3],
    /// Peak |segment angular acceleration| [°/s²].
    pub segment_acc_dps2: [f64; 3],
    /// Peak |segment angular jerk| [°/s³].
    pub segment_jerk_dps3: [f64; 3],
    /// Peak |τ_hip| [N·m].
    pub hip_torque_nm: f64,
    /// Peak |τ_crank| [N·m].
    pub crank_torque_nm: f64,
    /// Peak |dτ_hip/dt| [N·m/s].
    pub hip_torque_rate_nm_s: f64,
    /// Peak |dτ_crank/dt| [N·m/s].
    pub crank_torque_rate_nm_s: f64,
    /// Smallest min(ankle, 180° − ankle) over the cycle [°].
    pub singularity_margin_deg: f64,
}

/// A simulated cycle with its dynamics and peaks.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CycleAnalysis {
    /// The N + 1 kinematic samples.
    pub samples: Vec<Sample>,
    /// Torques and energies at each sample.
    pub dynamics: Vec<DynamicsSample>,
    /// The peaks.
    pub peaks: Peaks,
}

/// Simulates `cycle` on `model` into `out` (buffers reused) and computes its peaks.
pub fn analyse_into(model: &DynamicModel, cycle: &Cycle, out: &mut CycleAnalysis) -> Result<()> {
    simulate_into(&model.link, cycle, &mut out.samples)?;
    out.dynamics.clear();
    out.dynamics.extend(
        out.samples
            .iter()
            .map(|s| inverse_dynamics(model, &s.pose, &s.segments)),
    );
    out.peaks = peaks(&out.samples, &out.dynamics, cycle);
    Ok(())
}

/// [`analyse_into`] with fresh buffers.
pub fn analyse(model: &DynamicModel, cycle: &Cycle) -> Result<CycleAnalysis> {
    let mut out = CycleAnalysis::default();
    analyse_into(model, cycle, &mut out)?;
    Ok(out)
}

fn peaks(samples: &[Sample], dynamics: &[DynamicsSample], cycle: &Cycle) -> Peaks {
    let mut p = Peaks {
        singularity_margin_deg: f64::INFINITY,
        ..Peaks::default()
    };
    let up = |m: &mut f64, v: f64| *m = m.max(v.abs().to_degrees());
    for s in samples {
        for j in 0..3 {
            up(&mut p.joint_vel_dps[j], s.joints.rate[j]);
            up(&mut p.joint_acc_dps2[j], s.joints.acc[j]);
            up(&mut p.joint_jerk_dps3[j], s.joints.jerk[j]);
        }
        for (k, seg) in [THIGH, SHANK, FOOT].into_iter().enumerate() {
            up(&mut p.segment_vel_dps[k], s.segments.rate[seg]);
            up(&mut p.segment_acc_dps2[k], s.segments.acc[seg]);
            up(&mut p.segment_jerk_dps3[k], s.segments.jerk[seg]);
        }
        p.singularity_margin_deg = p
            .singularity_margin_deg
            .min(singularity_margin(&s.joints).to_degrees());
    }
    // the cycle is periodic: point N is point 0, so differences wrap over the N distinct points
    let n = cycle.steps;
    let dt = cycle.period_s / n as f64;
    for k in 0..n {
        let (prev, next) = (&dynamics[(k + n - 1) % n], &dynamics[k + 1]);
        let here = &dynamics[k];
        p.hip_torque_nm = p.hip_torque_nm.max(here.torque_nm[0].abs());
        p.crank_torque_nm = p.crank_torque_nm.max(here.torque_nm[1].abs());
        if n >= 2 {
            let rate = |i: usize| ((next.torque_nm[i] - prev.torque_nm[i]) / (2.0 * dt)).abs();
            p.hip_torque_rate_nm_s = p.hip_torque_rate_nm_s.max(rate(0));
            p.crank_torque_rate_nm_s = p.crank_torque_rate_nm_s.max(rate(1));
        }
    }
    p
}

/// Limits on the peaks of a cycle. `None` means no limit on that figure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothnessLimits {
    /// Peak segment angular velocity thigh, shank, foot [°/s]. Default 52, 130, 150 (Fig. 9).
    pub segment_vel_dps: [Option<f64>; 3],
    /// Peak segment angular acceleration thigh, shank, foot [°/s²]. Default 68, 163, 219 (Fig. 9).
    pub segment_acc_dps2: [Option<f64>; 3],
    /// Peak segment angular jerk thigh, shank, foot [°/s³]. Default none.
    pub segment_jerk_dps3: [Option<f64>; 3],
    /// Peak |τ_hip| [N·m]. Default none.
    pub hip_torque_nm: Option<f64>,
    /// Peak |τ_crank| [N·m]. Default none.
    pub crank_torque_nm: Option<f64>,
    /// Smallest allowed ankle distance from a singular pose [°]. Default 10.
    pub singularity_margin_deg: f64,
}

impl Default for SmoothnessLimits {
    fn default() -> Self {
        SmoothnessLimits {
            segment_vel_dps: [Some(52.0), Some(130.0), Some(150.0)],
            segment_acc_dps2: [Some(68.0), Some(163.0), Some(219.0)],
            segment_jerk_dps3: [None; 3],
            hip_torque_nm: None,
            crank_torque_nm: None,
            singularity_margin_deg: 10.0,
        }
    }
}

/// A leg segment whose peak rates are limited.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Segment {
    /// Hip to knee.
    Thigh,
    /// Knee to ankle.
    Shank,
    /// Ankle to pedal joint.
    Foot,
}

impl Segment {
    /// Thigh, shank, foot: the order of the segment arrays of [`Peaks`] and [`SmoothnessLimits`].
    pub const ALL: [Segment; 3] = [Segment::Thigh, Segment::Shank, Segment::Foot];

    /// Index into the segment arrays.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Lower-case name (`thigh`).
    pub fn name(self) -> &'static str {
        ["thigh", "shank", "foot"][self.index()]
    }
}

/// A peak figure of a cycle that a smoothness limit can bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PeakQuantity {
    /// Peak |angular velocity| of a segment [°/s].
    SegmentVel(Segment),
    /// Peak |angular acceleration| of a segment [°/s²].
    SegmentAcc(Segment),
    /// Peak |angular jerk| of a segment [°/s³].
    SegmentJerk(Segment),
    /// Peak |τ_hip| [N·m].
    HipTorque,
    /// Peak |τ_crank| [N·m].
    CrankTorque,
    /// Smallest distance of the ankle from a singular pose [°] (a lower limit).
    SingularityMargin,
}

impl PeakQuantity {
    /// Every quantity, in the order [`SmoothnessLimits::checks`] reports them.
    pub fn all() -> impl Iterator<Item = PeakQuantity> {
        Segment::ALL
            .into_iter()
            .flat_map(|s| {
                [
                    PeakQuantity::SegmentVel(s),
                    PeakQuantity::SegmentAcc(s),
                    PeakQuantity::SegmentJerk(s),
                ]
            })
            .chain([
                PeakQuantity::HipTorque,
                PeakQuantity::CrankTorque,
                PeakQuantity::SingularityMargin,
            ])
    }

    /// Stable name with unit (`thigh_vel_dps`), as in reports and `limit NAME=VALUE`.
    pub fn name(self) -> &'static str {
        const VEL: [&str; 3] = ["thigh_vel_dps", "shank_vel_dps", "foot_vel_dps"];
        const ACC: [&str; 3] = ["thigh_acc_dps2", "shank_acc_dps2", "foot_acc_dps2"];
        const JERK: [&str; 3] = ["thigh_jerk_dps3", "shank_jerk_dps3", "foot_jerk_dps3"];
        match self {
            PeakQuantity::SegmentVel(s) => VEL[s.index()],
            PeakQuantity::SegmentAcc(s) => ACC[s.index()],
            PeakQuantity::SegmentJerk(s) => JERK[s.index()],
            PeakQuantity::HipTorque => "hip_torque_nm",
            PeakQuantity::CrankTorque => "crank_torque_nm",
            PeakQuantity::SingularityMargin => "singularity_margin_deg",
        }
    }

    /// The unit as printed (`deg/s2`).
    pub fn unit(self) -> &'static str {
        match self {
            PeakQuantity::SegmentVel(_) => "deg/s",
            PeakQuantity::SegmentAcc(_) => "deg/s2",
            PeakQuantity::SegmentJerk(_) => "deg/s3",
            PeakQuantity::HipTorque | PeakQuantity::CrankTorque => "N m",
            PeakQuantity::SingularityMargin => "deg",
        }
    }

    /// What a therapist reads (`the thigh's peak angular velocity`).
    pub fn words(self) -> &'static str {
        const VEL: [&str; 3] = [
            "the thigh's peak angular velocity",
            "the shank's peak angular velocity",
            "the foot's peak angular velocity",
        ];
        const ACC: [&str; 3] = [
            "the thigh's peak angular acceleration",
            "the shank's peak angular acceleration",
            "the foot's peak angular acceleration",
        ];
        const JERK: [&str; 3] = [
            "the thigh's peak angular jerk",
            "the shank's peak angular jerk",
            "the foot's peak angular jerk",
        ];
        match self {
            PeakQuantity::SegmentVel(s) => VEL[s.index()],
            PeakQuantity::SegmentAcc(s) => ACC[s.index()],
            PeakQuantity::SegmentJerk(s) => JERK[s.index()],
            PeakQuantity::HipTorque => "the peak hip torque",
            PeakQuantity::CrankTorque => "the peak crank torque",
            PeakQuantity::SingularityMargin => {
                "the ankle's distance from its straight (singular) pose"
            }
        }
    }

    /// Whether the limit is a lower one (value ≥ limit): only the singularity margin.
    pub fn is_lower_limit(self) -> bool {
        self == PeakQuantity::SingularityMargin
    }

    /// The quantity's value in `peaks`.
    pub fn of(self, peaks: &Peaks) -> f64 {
        match self {
            PeakQuantity::SegmentVel(s) => peaks.segment_vel_dps[s.index()],
            PeakQuantity::SegmentAcc(s) => peaks.segment_acc_dps2[s.index()],
            PeakQuantity::SegmentJerk(s) => peaks.segment_jerk_dps3[s.index()],
            PeakQuantity::HipTorque => peaks.hip_torque_nm,
            PeakQuantity::CrankTorque => peaks.crank_torque_nm,
            PeakQuantity::SingularityMargin => peaks.singularity_margin_deg,
        }
    }
}

impl std::fmt::Display for PeakQuantity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for PeakQuantity {
    type Err = ();
    /// The quantity of a stable name (`thigh_vel_dps`).
    fn from_str(s: &str) -> std::result::Result<PeakQuantity, ()> {
        PeakQuantity::all().find(|q| q.name() == s).ok_or(())
    }
}

/// One limit of a cycle's peaks: the quantity, its value and its limit, in natural sense
/// (value ≤ limit, or value ≥ limit for the singularity margin).
#[derive(Debug, Clone, PartialEq)]
pub struct LimitCheck {
    /// What is limited.
    pub quantity: PeakQuantity,
    /// The cycle's value.
    pub value: f64,
    /// The limit.
    pub limit: f64,
}

impl LimitCheck {
    /// How far the value is past the limit (> 0 means violated).
    pub fn excess(&self) -> f64 {
        if self.quantity.is_lower_limit() {
            self.limit - self.value
        } else {
            self.value - self.limit
        }
    }
}

impl SmoothnessLimits {
    /// Checks every finite limit is positive.
    pub fn validate(&self) -> Result<()> {
        let all = self
            .segment_vel_dps
            .iter()
            .chain(&self.segment_acc_dps2)
            .chain(&self.segment_jerk_dps3)
            .chain([&self.hip_torque_nm, &self.crank_torque_nm])
            .flatten();
        for &v in all {
            if !(v.is_finite() && v > 0.0) {
                return Err(ModelError::OutOfRange {
                    field: "smoothness limit",
                    value: v,
                    allowed: "must be a finite number > 0".to_string(),
                });
            }
        }
        crate::error::check_range(
            "singularity_margin_deg",
            self.singularity_margin_deg,
            0.0,
            90.0,
        )?;
        Ok(())
    }

    /// The limit on `q`, if any.
    pub fn get(&self, q: PeakQuantity) -> Option<f64> {
        match q {
            PeakQuantity::SegmentVel(s) => self.segment_vel_dps[s.index()],
            PeakQuantity::SegmentAcc(s) => self.segment_acc_dps2[s.index()],
            PeakQuantity::SegmentJerk(s) => self.segment_jerk_dps3[s.index()],
            PeakQuantity::HipTorque => self.hip_torque_nm,
            PeakQuantity::CrankTorque => self.crank_torque_nm,
            PeakQuantity::SingularityMargin => Some(self.singularity_margin_deg),
        }
    }

    /// Sets the limit on `q` (not validated: call [`SmoothnessLimits::validate`]).
    pub fn set(&mut self, q: PeakQuantity, limit: f64) {
        match q {
            PeakQuantity::SegmentVel(s) => self.segment_vel_dps[s.index()] = Some(limit),
            PeakQuantity::SegmentAcc(s) => self.segment_acc_dps2[s.index()] = Some(limit),
            PeakQuantity::SegmentJerk(s) => self.segment_jerk_dps3[s.index()] = Some(limit),
            PeakQuantity::HipTorque => self.hip_torque_nm = Some(limit),
            PeakQuantity::CrankTorque => self.crank_torque_nm = Some(limit),
            PeakQuantity::SingularityMargin => self.singularity_margin_deg = limit,
        }
    }

    /// Every limited figure of `peaks` against its limit, in [`PeakQuantity::all`]'s order.
    pub fn checks(&self, peaks: &Peaks) -> Vec<LimitCheck> {
        PeakQuantity::all()
            .filter_map(|quantity| {
                self.get(quantity).map(|limit| LimitCheck {
                    quantity,
                    value: quantity.of(peaks),
                    limit,
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cycle::CycleParams;
    use crate::{Device, Subject};

    #[test]
    fn peaks_of_the_reference_cycle_are_consistent() {
        let model = DynamicModel::new(&Subject::reference(), &Device::reference());
        let cycle = CycleParams {
            samples: 200,
            ..CycleParams::default()
        }
        .build()
        .unwrap();
        let a = analyse(&model, &cycle).unwrap();
        // hip: θ = 10°·sin(ωt): peak rate 10ω, peak acceleration 10ω² (in deg)
        let omega = std::f64::consts::TAU / 5.0;
        assert!((a.peaks.joint_vel_dps[0] - 10.0 * omega).abs() < 1e-9);
        assert!((a.peaks.joint_acc_dps2[0] - 10.0 * omega * omega).abs() < 1e-2);
        assert!(a.peaks.singularity_margin_deg > 0.0 && a.peaks.singularity_margin_deg < 90.0);
        assert!(a.peaks.hip_torque_nm > 0.0);
    }

    #[test]
    fn default_limits_are_the_article_fig9_peaks() {
        let l = SmoothnessLimits::default();
        assert_eq!(l.segment_vel_dps, [Some(52.0), Some(130.0), Some(150.0)]);
        assert_eq!(l.segment_acc_dps2, [Some(68.0), Some(163.0), Some(219.0)]);
        let checks = l.checks(&Peaks::default());
        assert_eq!(checks.len(), 7);
        assert!(l.validate().is_ok());
        let bad = SmoothnessLimits {
            hip_torque_nm: Some(-1.0),
            ..l
        };
        assert_eq!(
            bad.validate().unwrap_err().to_string(),
            "smoothness limit = -1 is not allowed: must be a finite number > 0"
        );
    }
}
