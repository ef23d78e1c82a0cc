//! Smoothness of a training cycle (DESIGN.md §4.5): the peaks the planner limits.
//!
//! Quantities ([`PeakQuantity`]): peak |rate|, |acceleration| and |jerk| of each clinical joint
//! and each leg segment (analytic, from the closed loop's derivatives), peak speed and
//! acceleration magnitude of each segment's centre of mass ([`com_motion`]), peak |τ_hip| and
//! |τ_crank| from the inverse dynamics and the peaks of their rates, and the smallest distance
//! of the ankle from its singular poses.
//!
//! **Continuous peaks.** [`analyse_into`] reports the maxima over the whole cycle t ∈ [0, T),
//! not only over its N + 1 samples, so a limit that holds for [`CycleAnalysis::peaks`] holds
//! between the samples too. Each quantity is sampled first; every sampled peak that could be
//! the largest is then refined by a bracketed 1-D maximisation ([`crate::peaks`]) of the
//! quantity evaluated by the model itself at any t ([`sample_at`], [`inverse_dynamics`],
//! [`com_motion`]):
//! - where the next time derivative is analytic (angle → rate → acceleration → jerk; COM
//!   speed, whose slope is v·a/|v|; the singularity margin, whose slope is the ankle rate; the
//!   torques, whose slope is their rate), the root of the slope, bracketed by a sign change
//!   between two samples, by Newton or secant steps to [`ROOT_XTOL`]·T;
//! - otherwise (jerks, COM acceleration, torque rates) Brent's method on the values over
//!   [t_{k−1}, t_{k+1}] around a sampled local maximum.
//!
//! Candidates are refined branch-and-bound: each has a bound, those within
//! [`CANDIDATE_SLACK`] (20 %) of the sampled peak are kept, and they are refined largest bound
//! first until the next bound is below a value already found. The bound of a slope bracket is
//! where the tangents at its ends meet, an upper bound of f when f is concave between the two
//! samples; that of a sampled local maximum f_k is f_k + 8 × the rise of the parabola through
//! it and its neighbours (≤ curvature/8). So the global maximum's bracket is never skipped
//! unless f is under-resolved (two extrema of one quantity within one step), which sampling
//! cannot rule out. [`CycleAnalysis::sampled_peaks`] keeps the maxima over the samples.
//!
//! Torque rates are the inverse dynamics differentiated in time ([`inverse_dynamics`], from the
//! segments' jerks): exact at every instant, samples included, so that the sampled peaks are
//! at most the continuous ones for them too. (They were fourth-order differences of τ(t), four
//! instants each.)
//!
//! The default limits are the article's peaks for its accepted protocol at n = 7 (§4.3, Fig. 9):
//! segment angular velocity thigh 52, shank 130, foot 150 °/s and angular acceleration thigh 68,
//! shank 163, foot 219 °/s² — "no rougher than the protocol the article accepts" — and an ankle
//! at least 10° from its singular poses. The clinical cap n ≤ 7 is [`CLINICAL_N_CAP_DEG`];
//! nothing may raise it.

use crate::cycle::{sample_at_phase, simulate_into, Cycle, Sample};
use crate::dynamics::{com_motion, inverse_dynamics, DynamicModel, DynamicsSample};
use crate::error::{ClosureFailure, ModelError, Result};
use crate::kinematics::{unit, wrap, ANKLE, FOOT, HIP, KNEE, SHANK, THIGH};
use crate::peaks::{maximise_by_slope, maximise_by_value, Slope};
use nalgebra::Vector2;

/// The article's clinical cap on the hip swing amplitude n [deg] (§4.3: smooth motion for
/// n ≤ 7). A hard limit: no plan may exceed it, whatever the model allows.
pub const CLINICAL_N_CAP_DEG: f64 = 7.0;

/// A sampled peak is refined when its bound is at least (1 − this) × the sampled maximum.
pub const CANDIDATE_SLACK: f64 = 0.2;

/// Root tolerance of the slope searches, as a fraction of the period T.
pub const ROOT_XTOL: f64 = 1e-10;

/// Absolute tolerance of the value searches (Brent), as a fraction of the period T.
pub const VALUE_XTOL: f64 = 1e-9;

/// Most candidates refined per quantity (the largest bounds first).
const MAX_CANDIDATES: usize = 8;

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
    /// Peak speed of each segment's centre of mass [mm/s].
    pub com_speed_mm_s: [f64; 3],
    /// Peak acceleration magnitude of each segment's centre of mass [mm/s²].
    pub com_acc_mm_s2: [f64; 3],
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

/// A simulated cycle with its dynamics and peaks: also the scratch of [`analyse_into`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CycleAnalysis {
    /// The N + 1 kinematic samples.
    pub samples: Vec<Sample>,
    /// Torques, their rates and energies at each sample.
    pub dynamics: Vec<DynamicsSample>,
    /// The continuous peaks: maxima (the singularity margin: minimum) over the whole cycle.
    pub peaks: Peaks,
    /// The maxima over the N + 1 samples only. At most [`CycleAnalysis::peaks`] (at least, for
    /// the singularity margin).
    pub sampled_peaks: Peaks,
    /// The time [s] at which each quantity of [`CycleAnalysis::peaks`] is reached, by
    /// [`PeakQuantity::index`]: where [`peaks_at_times`] differentiates a peak in the setting.
    pub peak_times: [f64; PeakQuantity::COUNT],
    /// One quantity at the N distinct samples (scratch).
    values: Vec<Slope>,
    /// One quantity's values alone at the N distinct samples (scratch).
    sampled_values: Vec<f64>,
    /// The COM velocities and accelerations at each sample (scratch: six quantities read them).
    coms: Vec<ComMotion>,
}

/// COM velocities and accelerations of the four bodies [m/s, m/s²] ([`com_motion`]).
type ComMotion = ([nalgebra::Vector2<f64>; 4], [nalgebra::Vector2<f64>; 4]);

/// Simulates `cycle` on `model` into `out` (buffers reused) and computes its continuous and
/// sampled peaks. Fails if the loop does not close at a sample, or at a time the refinement
/// visits.
pub fn analyse_into(model: &DynamicModel, cycle: &Cycle, out: &mut CycleAnalysis) -> Result<()> {
    analyse_with(model, cycle, out, Some(&Refine::EVERY_PEAK))
}

/// [`analyse_into`] refining only the peaks `refine` names: each of the others is its sampled
/// peak (at most the continuous one), which `refine` says stays clear of its limit. For a
/// planner's decisions, at a fraction of the refinement's cost; a figure shown comes from
/// [`analyse_into`].
pub fn analyse_refining_into(
    model: &DynamicModel,
    cycle: &Cycle,
    refine: &Refine,
    out: &mut CycleAnalysis,
) -> Result<()> {
    analyse_with(model, cycle, out, Some(refine))
}

/// The hip's rates, each with the thigh's that it equals (the hip's angle is the thigh's plus
/// 90°): analysed once, as the thigh's, which come first in [`PeakQuantity::ALL`].
const HIP_AS_THIGH: [(PeakQuantity, PeakQuantity); 3] = [
    (
        PeakQuantity::JointVel(Joint::Hip),
        PeakQuantity::SegmentVel(Segment::Thigh),
    ),
    (
        PeakQuantity::JointAcc(Joint::Hip),
        PeakQuantity::SegmentAcc(Segment::Thigh),
    ),
    (
        PeakQuantity::JointJerk(Joint::Hip),
        PeakQuantity::SegmentJerk(Segment::Thigh),
    ),
];

/// Which peaks an analysis refines between the samples: each quantity's wherever one of its
/// candidates' bounds passes a value, in the quantity's unit (above it; below it for the
/// singularity margin, a smallest value). A peak whose bounds all stay short of it is the
/// sampled one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refine {
    /// The value past which each quantity is refined, by [`PeakQuantity::index`], internal
    /// (SI, the margin negated: refined where a bound is above it).
    past_si: [f64; PeakQuantity::COUNT],
}

impl Refine {
    /// Every peak, as [`analyse_into`] does.
    pub const EVERY_PEAK: Refine = Refine {
        past_si: [f64::NEG_INFINITY; PeakQuantity::COUNT],
    };

    /// The peaks that may come within `fraction` of their limit in `limits` (past
    /// (1 − fraction) × the limit; the margin's below (1 + fraction) × its limit); a
    /// quantity without a limit is not refined.
    pub fn near(limits: &SmoothnessLimits, fraction: f64) -> Refine {
        let mut past_si = [f64::INFINITY; PeakQuantity::COUNT];
        for q in PeakQuantity::all() {
            if let Some(limit) = limits.get(q) {
                let factor = if q.is_lower_limit() {
                    1.0 + fraction
                } else {
                    1.0 - fraction
                };
                past_si[q.index()] = to_si(q, factor * limit);
            }
        }
        // the hip's rates are the thigh's, refined once: where either's limit asks
        for (hip, thigh) in HIP_AS_THIGH {
            let past = past_si[hip.index()].min(past_si[thigh.index()]);
            past_si[thigh.index()] = past;
        }
        Refine { past_si }
    }

    /// These and `q`'s peak, wherever it is.
    pub fn and(mut self, q: PeakQuantity) -> Refine {
        self.past_si[q.index()] = f64::NEG_INFINITY;
        self
    }
}

/// [`analyse_into`] without the continuous refinement: `peaks` are the sampled peaks (at most
/// the continuous ones). Several times cheaper; for rankings that a full analysis confirms.
pub fn analyse_sampled_into(
    model: &DynamicModel,
    cycle: &Cycle,
    out: &mut CycleAnalysis,
) -> Result<()> {
    analyse_with(model, cycle, out, None)
}

/// [`analyse_sampled_into`] of `out.samples` that already are the cycle's samples
/// ([`simulate_into`] of `cycle` on `model.link`, as for a caller that checked the kinematics
/// before the dynamics): the same result without simulating the cycle again.
pub fn analyse_sampled_simulated(
    model: &DynamicModel,
    cycle: &Cycle,
    out: &mut CycleAnalysis,
) -> Result<()> {
    debug_assert_eq!(
        out.samples.len(),
        cycle.steps + 1,
        "not this cycle's samples"
    );
    analyse_simulated(model, cycle, out, None)
}

fn analyse_with(
    model: &DynamicModel,
    cycle: &Cycle,
    out: &mut CycleAnalysis,
    which: Option<&Refine>,
) -> Result<()> {
    simulate_into(&model.link, cycle, &mut out.samples)?;
    analyse_simulated(model, cycle, out, which)
}

/// The dynamics and peaks of the simulated `out.samples`, the peaks `which` names refined
/// (none without it).
fn analyse_simulated(
    model: &DynamicModel,
    cycle: &Cycle,
    out: &mut CycleAnalysis,
    which: Option<&Refine>,
) -> Result<()> {
    out.dynamics.clear();
    out.dynamics.extend(
        out.samples
            .iter()
            .map(|s| inverse_dynamics(model, &s.pose, &s.segments)),
    );
    let CycleAnalysis {
        samples,
        dynamics,
        peaks,
        sampled_peaks,
        peak_times,
        values,
        sampled_values,
        coms,
    } = out;
    coms.clear();
    coms.extend(
        samples
            .iter()
            .map(|s| com_motion(model, &s.pose, &s.segments)),
    );
    let mut sampled = [0.0; PeakQuantity::COUNT];
    let mut continuous = [0.0; PeakQuantity::COUNT];
    for q in PeakQuantity::all() {
        // the hip's rates are the thigh's (its angle is the thigh's plus 90°), found before
        let thigh = HIP_AS_THIGH
            .iter()
            .find(|(hip, _)| *hip == q)
            .map(|(_, t)| *t);
        let (s, c, t) = match thigh {
            Some(t) => (
                sampled[t.index()],
                continuous[t.index()],
                peak_times[t.index()],
            ),
            None => match which {
                Some(w) => refine(model, cycle, samples, dynamics, coms, q, w, values)?,
                None => {
                    let values_only = (|v: Slope| v.f, |&f: &f64| f);
                    let (s, t) = sampled_peak(
                        model,
                        cycle,
                        samples,
                        dynamics,
                        coms,
                        q,
                        sampled_values,
                        values_only,
                    );
                    (s, s, t)
                }
            },
        };
        sampled[q.index()] = s;
        continuous[q.index()] = c;
        peak_times[q.index()] = t;
    }
    *sampled_peaks = Peaks::from_si(&sampled);
    *peaks = Peaks::from_si(&continuous);
    Ok(())
}

/// [`analyse_into`] with fresh buffers.
pub fn analyse(model: &DynamicModel, cycle: &Cycle) -> Result<CycleAnalysis> {
    let mut out = CycleAnalysis::default();
    analyse_into(model, cycle, &mut out)?;
    Ok(out)
}

/// `q`'s internal value (SI, a maximum; the margin negated) of `v` in its unit.
fn to_si(q: PeakQuantity, v: f64) -> f64 {
    match q.family() {
        Family::Angular => v.to_radians(),
        Family::Linear => v / 1000.0,
        Family::Torque => v,
        Family::Margin => -v.to_radians(),
    }
}

impl Peaks {
    /// From each quantity's internal value (SI, a maximum; the margin negated), in index order.
    fn from_si(v: &[f64; PeakQuantity::COUNT]) -> Peaks {
        let mut p = Peaks::default();
        for q in PeakQuantity::all() {
            let x = v[q.index()];
            *p.slot(q) = match q.family() {
                Family::Angular => x.to_degrees(),
                Family::Linear => x * 1000.0,
                Family::Torque => x,
                Family::Margin => (-x).to_degrees(),
            };
        }
        p
    }

    /// Every quantity's value, by [`PeakQuantity::index`].
    pub fn to_array(&self) -> [f64; PeakQuantity::COUNT] {
        let mut p = *self;
        PeakQuantity::ALL.map(|q| *p.slot(q))
    }

    fn slot(&mut self, q: PeakQuantity) -> &mut f64 {
        match q {
            PeakQuantity::SegmentVel(s) => &mut self.segment_vel_dps[s.index()],
            PeakQuantity::SegmentAcc(s) => &mut self.segment_acc_dps2[s.index()],
            PeakQuantity::SegmentJerk(s) => &mut self.segment_jerk_dps3[s.index()],
            PeakQuantity::HipTorque => &mut self.hip_torque_nm,
            PeakQuantity::CrankTorque => &mut self.crank_torque_nm,
            PeakQuantity::SingularityMargin => &mut self.singularity_margin_deg,
            PeakQuantity::JointVel(j) => &mut self.joint_vel_dps[j.index()],
            PeakQuantity::JointAcc(j) => &mut self.joint_acc_dps2[j.index()],
            PeakQuantity::JointJerk(j) => &mut self.joint_jerk_dps3[j.index()],
            PeakQuantity::ComSpeed(s) => &mut self.com_speed_mm_s[s.index()],
            PeakQuantity::ComAcc(s) => &mut self.com_acc_mm_s2[s.index()],
            PeakQuantity::HipTorqueRate => &mut self.hip_torque_rate_nm_s,
            PeakQuantity::CrankTorqueRate => &mut self.crank_torque_rate_nm_s,
        }
    }
}

/// How a quantity's internal value maps to its clinical unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Family {
    /// rad-based → degrees.
    Angular,
    /// m-based → mm.
    Linear,
    /// N·m-based, unchanged.
    Torque,
    /// −margin [rad] → margin [deg].
    Margin,
}

/// f = |x| with slope sign(x)·x′ (and curvature sign(x)·x″).
#[inline]
fn abs_slope(x: f64, dx: f64, d2x: Option<f64>) -> Slope {
    let s = if x < 0.0 { -1.0 } else { 1.0 };
    Slope {
        f: x.abs(),
        df: s * dx,
        d2f: d2x.map(|v| s * v),
    }
}

/// The kinds of [`PeakQuantity`], as the const parameter of [`at_sample_of`]: a loop over the
/// samples of one kind then has its match decided at compile time (a plain match on `q` around
/// identical loops does not: LLVM merges them back into one loop with the match inside).
mod kind {
    pub const SEGMENT_VEL: u8 = 0;
    pub const SEGMENT_ACC: u8 = 1;
    pub const SEGMENT_JERK: u8 = 2;
    pub const JOINT_VEL: u8 = 3;
    pub const JOINT_ACC: u8 = 4;
    pub const JOINT_JERK: u8 = 5;
    pub const COM_SPEED: u8 = 6;
    pub const COM_ACC: u8 = 7;
    pub const HIP_TORQUE: u8 = 8;
    pub const CRANK_TORQUE: u8 = 9;
    pub const HIP_TORQUE_RATE: u8 = 10;
    pub const CRANK_TORQUE_RATE: u8 = 11;
    pub const SINGULARITY_MARGIN: u8 = 12;
}

/// `$m!` applied to every kind of quantity.
macro_rules! each_kind {
    ($m:ident) => {
        $m!(
            kind::SEGMENT_VEL,
            kind::SEGMENT_ACC,
            kind::SEGMENT_JERK,
            kind::JOINT_VEL,
            kind::JOINT_ACC,
            kind::JOINT_JERK,
            kind::COM_SPEED,
            kind::COM_ACC,
            kind::HIP_TORQUE,
            kind::CRANK_TORQUE,
            kind::HIP_TORQUE_RATE,
            kind::CRANK_TORQUE_RATE,
            kind::SINGULARITY_MARGIN
        )
    };
}

/// `q`'s kind and the index of its segment or joint in the loop's arrays (0 for the others).
fn kind_of(q: PeakQuantity) -> (u8, usize) {
    match q {
        PeakQuantity::SegmentVel(g) => (kind::SEGMENT_VEL, g.segment()),
        PeakQuantity::SegmentAcc(g) => (kind::SEGMENT_ACC, g.segment()),
        PeakQuantity::SegmentJerk(g) => (kind::SEGMENT_JERK, g.segment()),
        PeakQuantity::JointVel(j) => (kind::JOINT_VEL, j.index()),
        PeakQuantity::JointAcc(j) => (kind::JOINT_ACC, j.index()),
        PeakQuantity::JointJerk(j) => (kind::JOINT_JERK, j.index()),
        PeakQuantity::ComSpeed(g) => (kind::COM_SPEED, g.segment()),
        PeakQuantity::ComAcc(g) => (kind::COM_ACC, g.segment()),
        PeakQuantity::HipTorque => (kind::HIP_TORQUE, 0),
        PeakQuantity::CrankTorque => (kind::CRANK_TORQUE, 0),
        PeakQuantity::HipTorqueRate => (kind::HIP_TORQUE_RATE, 0),
        PeakQuantity::CrankTorqueRate => (kind::CRANK_TORQUE_RATE, 0),
        PeakQuantity::SingularityMargin => (kind::SINGULARITY_MARGIN, 0),
    }
}

/// A quantity at one instant, in the maximised sense (SI; the singularity margin negated),
/// with its slope where analytic (`df` is NaN where it is not). `com`: the COM motion at the
/// instant if known (else computed where needed).
#[inline(always)]
fn at_sample(
    model: &DynamicModel,
    q: PeakQuantity,
    s: &Sample,
    d: &DynamicsSample,
    com: Option<&ComMotion>,
) -> Slope {
    let (kind, i) = kind_of(q);
    macro_rules! dispatch {
        ($($k:path),*) => {
            match kind {
                $($k => at_sample_of::<{ $k }>(model, i, s, d, com),)*
                _ => unreachable!("a kind of quantity without a case: {kind}"),
            }
        };
    }
    each_kind!(dispatch)
}

/// [`at_sample`] of the quantity of kind `K` and segment or joint `i`.
#[inline(always)]
fn at_sample_of<const K: u8>(
    model: &DynamicModel,
    i: usize,
    s: &Sample,
    d: &DynamicsSample,
    com: Option<&ComMotion>,
) -> Slope {
    // the COM's velocity and acceleration
    #[inline(always)]
    fn com_of(
        model: &DynamicModel,
        s: &Sample,
        com: Option<&ComMotion>,
        i: usize,
    ) -> (nalgebra::Vector2<f64>, nalgebra::Vector2<f64>) {
        match com {
            Some(c) => (c.0[i], c.1[i]),
            None => {
                let c = com_motion(model, &s.pose, &s.segments);
                (c.0[i], c.1[i])
            }
        }
    }
    let value = |f: f64| Slope {
        f,
        df: f64::NAN,
        d2f: None,
    };
    let (seg, jm) = (&s.segments, &s.joints);
    match K {
        kind::SEGMENT_VEL => abs_slope(seg.rate[i], seg.acc[i], Some(seg.jerk[i])),
        kind::SEGMENT_ACC => abs_slope(seg.acc[i], seg.jerk[i], None),
        kind::SEGMENT_JERK => value(seg.jerk[i].abs()),
        kind::JOINT_VEL => abs_slope(jm.rate[i], jm.acc[i], Some(jm.jerk[i])),
        kind::JOINT_ACC => abs_slope(jm.acc[i], jm.jerk[i], None),
        kind::JOINT_JERK => value(jm.jerk[i].abs()),
        kind::COM_SPEED => {
            let (v, a) = com_of(model, s, com, i);
            let speed = v.norm();
            Slope {
                f: speed,
                df: if speed > 0.0 {
                    v.dot(&a) / speed
                } else {
                    a.norm()
                },
                d2f: None,
            }
        }
        kind::COM_ACC => value(com_of(model, s, com, i).1.norm()),
        kind::HIP_TORQUE => abs_slope(d.torque_nm[0], d.torque_rate_nm_s[0], None),
        kind::CRANK_TORQUE => abs_slope(d.torque_nm[1], d.torque_rate_nm_s[1], None),
        kind::HIP_TORQUE_RATE => value(d.torque_rate_nm_s[0].abs()),
        kind::CRANK_TORQUE_RATE => value(d.torque_rate_nm_s[1].abs()),
        kind::SINGULARITY_MARGIN => {
            // the singularity margin = min(a, π − a); maximise −margin
            let (a, r, acc) = (jm.angle[ANKLE], jm.rate[ANKLE], jm.acc[ANKLE]);
            if a <= std::f64::consts::FRAC_PI_2 {
                Slope {
                    f: -a,
                    df: -r,
                    d2f: Some(-acc),
                }
            } else {
                Slope {
                    f: a - std::f64::consts::PI,
                    df: r,
                    d2f: Some(acc),
                }
            }
        }
        _ => unreachable!("a kind of quantity without a case: {K}"),
    }
}

/// The closure failure of a time the refinement visited.
fn closure_failure(model: &DynamicModel, cycle: &Cycle, t: f64, knee_pedal_m: f64) -> ModelError {
    let (lo, hi) = model.link.closable_interval();
    let crank = cycle.input(&model.link, t).crank[0];
    ModelError::Closure(ClosureFailure {
        t_s: t,
        crank_deg: wrap(crank).to_degrees(),
        knee_pedal_mm: knee_pedal_m * 1000.0,
        allowed_mm: (lo * 1000.0, hi * 1000.0),
        closing_distances_mm: None,
        searched: false,
    })
}

/// `q` at any time t [s] through the model, given e(φ₀), the crank's direction at t = 0
/// (computed once for the many instants of a search).
fn at_time(
    model: &DynamicModel,
    cycle: &Cycle,
    e_phase: Vector2<f64>,
    q: PeakQuantity,
    t: f64,
) -> Result<Slope> {
    let s = sample_at_phase(&model.link, cycle, t, e_phase, reads_knee_or_ankle(q))
        .map_err(|l| closure_failure(model, cycle, t, l))?;
    let torques = matches!(
        q,
        PeakQuantity::HipTorque
            | PeakQuantity::CrankTorque
            | PeakQuantity::HipTorqueRate
            | PeakQuantity::CrankTorqueRate
    );
    let d = if torques {
        inverse_dynamics(model, &s.pose, &s.segments)
    } else {
        DynamicsSample::default()
    };
    Ok(at_sample(model, q, &s, &d, None))
}

/// Whether [`at_sample`] reads the knee's or the ankle's joint motion for `q` (which needs the
/// shank's and the foot's angles).
fn reads_knee_or_ankle(q: PeakQuantity) -> bool {
    use PeakQuantity::*;
    match q {
        JointVel(j) | JointAcc(j) | JointJerk(j) => j != Joint::Hip,
        SingularityMargin => true,
        SegmentVel(_) | SegmentAcc(_) | SegmentJerk(_) | ComSpeed(_) | ComAcc(_) | HipTorque
        | CrankTorque | HipTorqueRate | CrankTorqueRate => false,
    }
}

/// Whether the model gives `q`'s slope analytically (then it is refined by its root).
fn has_slope(q: PeakQuantity) -> bool {
    matches!(
        q,
        PeakQuantity::SegmentVel(_)
            | PeakQuantity::SegmentAcc(_)
            | PeakQuantity::JointVel(_)
            | PeakQuantity::JointAcc(_)
            | PeakQuantity::ComSpeed(_)
            | PeakQuantity::SingularityMargin
            | PeakQuantity::HipTorque
            | PeakQuantity::CrankTorque
    )
}

/// The sampled peak of `q` (internal sense and units) and its time [s], with `pick` of `q` at
/// each of the N distinct samples in `values` (the cycle is periodic: point N is point 0) and
/// `f` its value: one loop per kind of quantity, `q`'s kind known in each (at_sample's match
/// decided once, not at every sample, and what `pick` drops not computed).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn sampled_peak<T>(
    model: &DynamicModel,
    cycle: &Cycle,
    samples: &[Sample],
    dynamics: &[DynamicsSample],
    coms: &[ComMotion],
    q: PeakQuantity,
    values: &mut Vec<T>,
    (pick, f): (impl Fn(Slope) -> T, impl Fn(&T) -> f64),
) -> (f64, f64) {
    let n = cycle.steps;
    let (samples, dynamics, coms) = (&samples[..n], &dynamics[..n], &coms[..n]);
    let (kind, i) = kind_of(q);
    macro_rules! per_kind {
        ($($k:path),*) => {
            match kind {
                $($k => values.extend(
                    (samples.iter().zip(dynamics).zip(coms))
                        .map(|((s, d), c)| pick(at_sample_of::<{ $k }>(model, i, s, d, Some(c)))),
                ),)*
                _ => unreachable!("a kind of quantity without a case: {kind}"),
            }
        };
    }
    values.clear();
    each_kind!(per_kind);
    let (best, at) = first_maximum(values, f);
    (best, cycle.period_s * at as f64 / n as f64)
}

/// The largest `f` of `values` and the first index that reaches it. Four interleaved running
/// maxima, merged at the end (the smallest index among equals): one running maximum is a chain
/// of dependent compares, which took a quarter of the sampled peaks' time.
fn first_maximum<T>(values: &[T], f: impl Fn(&T) -> f64) -> (f64, usize) {
    let mut lanes = [(f64::NEG_INFINITY, 0usize); 4];
    let chunks = values.chunks_exact(4);
    let rest = chunks.remainder();
    for (c, chunk) in chunks.enumerate() {
        for (l, v) in chunk.iter().enumerate() {
            if f(v) > lanes[l].0 {
                lanes[l] = (f(v), 4 * c + l);
            }
        }
    }
    let mut best = (f64::NEG_INFINITY, 0);
    for (k, v) in rest.iter().enumerate() {
        if f(v) > best.0 {
            best = (f(v), values.len() - rest.len() + k);
        }
    }
    for lane in lanes {
        if lane.0 > best.0 || (lane.0 >= best.0 && lane.1 < best.1) {
            best = lane;
        }
    }
    best
}

/// The sampled and the continuous peak of `q` (internal sense and units) and the time [s] of
/// the continuous one, `values` scratch. Only candidates whose bound passes `which`'s value for
/// `q` are refined: where none does, the "continuous" peak is the sampled one.
#[allow(clippy::too_many_arguments)]
fn refine(
    model: &DynamicModel,
    cycle: &Cycle,
    samples: &[Sample],
    dynamics: &[DynamicsSample],
    coms: &[ComMotion],
    q: PeakQuantity,
    which: &Refine,
    values: &mut Vec<Slope>,
) -> Result<(f64, f64, f64)> {
    // the cycle is periodic: point N is point 0, so the N distinct points wrap around
    let n = cycle.steps;
    let dt = cycle.period_s / n as f64;
    let time = |k: isize| cycle.period_s * k as f64 / n as f64;
    let with_slopes = (|v: Slope| v, |v: &Slope| v.f);
    let (sampled, t_sampled) = sampled_peak(
        model,
        cycle,
        samples,
        dynamics,
        coms,
        q,
        values,
        with_slopes,
    );
    let threshold = sampled - CANDIDATE_SLACK * sampled.abs();
    let at = |k: usize| &values[k % n];

    // the candidates: (bound, k), the largest bounds kept
    let mut cands = [(f64::NEG_INFINITY, 0usize); MAX_CANDIDATES];
    let mut keep = |bound: f64, k: usize| {
        if bound >= threshold {
            let low = (0..MAX_CANDIDATES)
                .min_by(|&a, &b| cands[a].0.total_cmp(&cands[b].0))
                .expect("non-empty");
            if bound > cands[low].0 {
                cands[low] = (bound, k);
            }
        }
    };
    let slope = has_slope(q);
    let mut consider = |k: usize, prev: &Slope, here: &Slope, next: &Slope| {
        if slope {
            // a maximum of f in [t_k, t_{k+1}]: f′ falls through 0; bound: the tangents' meet
            if here.df > 0.0 && next.df <= 0.0 {
                let bound = here.f.max(next.f) + dt * here.df.max(-next.df);
                keep(bound, k);
            }
        } else if here.f >= prev.f && here.f >= next.f {
            // the parabola through the three points rises at most curv/8 above f_k: take 8
            // times that
            let curv = 2.0 * here.f - prev.f - next.f;
            keep(here.f + curv, k);
        }
    };
    // each sample with its neighbours, the cycle wrapping around at both ends: by windows,
    // not by indices wrapped with `%` (an integer division per look was ~10 µs of a full
    // evaluation's 67)
    debug_assert!(
        n >= 1,
        "a cycle of {n} steps (CycleParams::build refuses fewer than 1)"
    );
    consider(0, at(n - 1), at(0), at(1));
    for (k, w) in values[..n].windows(3).enumerate() {
        consider(k + 1, &w[0], &w[1], &w[2]);
    }
    if n > 1 {
        consider(n - 1, at(n - 2), at(n - 1), at(0));
    }

    // branch and bound: the largest bounds first, and none that cannot beat a value found
    cands.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
    let mut best = sampled;
    let mut t_best = t_sampled;
    let e_phase = unit(model.link.crank_phase);
    let eval = |t: f64| at_time(model, cycle, e_phase, q, t);
    let past = which.past_si[q.index()];
    for &(bound, k) in &cands {
        if bound == f64::NEG_INFINITY || bound < best || bound <= past {
            break;
        }
        let ki = k as isize;
        let found = if slope {
            maximise_by_slope(
                eval,
                (time(ki), *at(k)),
                (time(ki + 1), *at(k + 1)),
                ROOT_XTOL * cycle.period_s,
            )?
        } else {
            let (t0, t1, t2) = (time(ki - 1), time(ki), time(ki + 1));
            let (f0, f1, f2) = (at(k + n - 1).f, at(k).f, at(k + 1).f);
            // Brent wants the best seed as x
            let mut pts = [(t1, f1), (t2, f2), (t0, f0)];
            pts.sort_by(|a, b| b.1.total_cmp(&a.1));
            maximise_by_value(
                |t| eval(t).map(|s| s.f),
                (t0, t2),
                pts[0],
                pts[1],
                pts[2],
                VALUE_XTOL * cycle.period_s,
            )?
        };
        if found.1 > best {
            (t_best, best) = found;
        }
    }
    Ok((sampled, best, t_best))
}

/// The peaks of `cycle` on `model` evaluated at given times (one a quantity, by
/// [`PeakQuantity::index`], as in [`CycleAnalysis::peak_times`]) for the quantities `wanted`
/// (the others are 0). By the envelope theorem (Danskin), a peak max_t f(t, x) changes with a
/// parameter x, away from ties, as f(t*, x) does at its fixed maximiser t*: so the peaks of a
/// nearby setting at the times of this one's differentiate the peaks at the cost of one
/// instant each, not of a cycle. Fails if the loop does not close at one of the times.
pub fn peaks_at_times(
    model: &DynamicModel,
    cycle: &Cycle,
    times: &[f64; PeakQuantity::COUNT],
    wanted: impl Fn(PeakQuantity) -> bool,
) -> Result<Peaks> {
    let mut v = [0.0; PeakQuantity::COUNT];
    let e_phase = unit(model.link.crank_phase);
    for q in PeakQuantity::all().filter(|&q| wanted(q)) {
        v[q.index()] = at_time(model, cycle, e_phase, q, times[q.index()])?.f;
    }
    Ok(Peaks::from_si(&v))
}

/// Limits on the peaks of a cycle: at most one per [`PeakQuantity`]; a quantity without a
/// limit is not checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothnessLimits {
    /// The limit of each quantity, indexed by [`PeakQuantity::index`], in its unit.
    limits: [Option<f64>; PeakQuantity::COUNT],
}

impl Default for SmoothnessLimits {
    /// The article's Fig. 9 peaks as segment limits (velocity thigh 52, shank 130, foot 150 °/s;
    /// acceleration thigh 68, shank 163, foot 219 °/s²) and a singularity margin of 10°; no
    /// other limit.
    fn default() -> Self {
        let mut l = SmoothnessLimits::none();
        for (s, vel, acc) in [
            (Segment::Thigh, 52.0, 68.0),
            (Segment::Shank, 130.0, 163.0),
            (Segment::Foot, 150.0, 219.0),
        ] {
            l.set(PeakQuantity::SegmentVel(s), vel);
            l.set(PeakQuantity::SegmentAcc(s), acc);
        }
        l.set(PeakQuantity::SingularityMargin, 10.0);
        l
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
    /// Thigh, shank, foot: the order of the segment arrays of [`Peaks`].
    pub const ALL: [Segment; 3] = [Segment::Thigh, Segment::Shank, Segment::Foot];

    /// Index into the segment arrays.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Lower-case name (`thigh`).
    pub fn name(self) -> &'static str {
        ["thigh", "shank", "foot"][self.index()]
    }

    /// The segment's index in the loop's arrays (`kinematics::THIGH`, …).
    fn segment(self) -> usize {
        [THIGH, SHANK, FOOT][self.index()]
    }
}

/// A clinical joint whose peak rates are limited.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Joint {
    /// The hip (its motion is prescribed: θ₁ = n·sin(2πt/T)).
    Hip,
    /// The knee.
    Knee,
    /// The model's ankle: shank to the ankle→pedal link (not the anatomical foot).
    Ankle,
}

impl Joint {
    /// Hip, knee, ankle: the order of the joint arrays of [`Peaks`].
    pub const ALL: [Joint; 3] = [Joint::Hip, Joint::Knee, Joint::Ankle];

    /// Index into the joint arrays (`kinematics::HIP`, `KNEE`, `ANKLE`).
    pub fn index(self) -> usize {
        [HIP, KNEE, ANKLE][self as usize]
    }

    /// Lower-case name (`knee`).
    pub fn name(self) -> &'static str {
        ["hip", "knee", "ankle"][self as usize]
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
    /// Peak |angular velocity| of a joint [°/s].
    JointVel(Joint),
    /// Peak |angular acceleration| of a joint [°/s²].
    JointAcc(Joint),
    /// Peak |angular jerk| of a joint [°/s³].
    JointJerk(Joint),
    /// Peak speed of a segment's centre of mass [mm/s].
    ComSpeed(Segment),
    /// Peak acceleration magnitude of a segment's centre of mass [mm/s²].
    ComAcc(Segment),
    /// Peak |dτ_hip/dt| [N·m/s].
    HipTorqueRate,
    /// Peak |dτ_crank/dt| [N·m/s].
    CrankTorqueRate,
}

impl PeakQuantity {
    /// How many quantities there are.
    pub const COUNT: usize = 29;

    /// Every quantity in a stable order, [`PeakQuantity::index`] its position: per segment its
    /// angular velocity, acceleration and jerk; the hip and crank torques; the singularity
    /// margin (the first version's quantities); then per joint its angular velocity,
    /// acceleration and jerk; per segment its COM speed and acceleration; the torque rates.
    pub const ALL: [PeakQuantity; PeakQuantity::COUNT] = {
        use PeakQuantity::*;
        use Segment::{Foot, Shank, Thigh};
        [
            SegmentVel(Thigh),
            SegmentAcc(Thigh),
            SegmentJerk(Thigh),
            SegmentVel(Shank),
            SegmentAcc(Shank),
            SegmentJerk(Shank),
            SegmentVel(Foot),
            SegmentAcc(Foot),
            SegmentJerk(Foot),
            HipTorque,
            CrankTorque,
            SingularityMargin,
            JointVel(Joint::Hip),
            JointAcc(Joint::Hip),
            JointJerk(Joint::Hip),
            JointVel(Joint::Knee),
            JointAcc(Joint::Knee),
            JointJerk(Joint::Knee),
            JointVel(Joint::Ankle),
            JointAcc(Joint::Ankle),
            JointJerk(Joint::Ankle),
            ComSpeed(Thigh),
            ComAcc(Thigh),
            ComSpeed(Shank),
            ComAcc(Shank),
            ComSpeed(Foot),
            ComAcc(Foot),
            HipTorqueRate,
            CrankTorqueRate,
        ]
    };

    /// Every quantity, in [`PeakQuantity::ALL`]'s order (the order of
    /// [`SmoothnessLimits::checks`]).
    pub fn all() -> impl Iterator<Item = PeakQuantity> {
        PeakQuantity::ALL.into_iter()
    }

    /// Position in [`PeakQuantity::ALL`].
    pub fn index(self) -> usize {
        use PeakQuantity::*;
        match self {
            SegmentVel(s) => 3 * s.index(),
            SegmentAcc(s) => 3 * s.index() + 1,
            SegmentJerk(s) => 3 * s.index() + 2,
            HipTorque => 9,
            CrankTorque => 10,
            SingularityMargin => 11,
            JointVel(j) => 12 + 3 * (j as usize),
            JointAcc(j) => 13 + 3 * (j as usize),
            JointJerk(j) => 14 + 3 * (j as usize),
            ComSpeed(s) => 21 + 2 * s.index(),
            ComAcc(s) => 22 + 2 * s.index(),
            HipTorqueRate => 27,
            CrankTorqueRate => 28,
        }
    }

    fn family(self) -> Family {
        use PeakQuantity::*;
        match self {
            SegmentVel(_) | SegmentAcc(_) | SegmentJerk(_) | JointVel(_) | JointAcc(_)
            | JointJerk(_) => Family::Angular,
            ComSpeed(_) | ComAcc(_) => Family::Linear,
            HipTorque | CrankTorque | HipTorqueRate | CrankTorqueRate => Family::Torque,
            SingularityMargin => Family::Margin,
        }
    }

    /// Stable name with unit (`thigh_vel_dps`, `knee_acc_dps2`, `shank_com_speed_mm_s`), as in
    /// reports and `limit NAME=VALUE`.
    pub fn name(self) -> &'static str {
        const VEL: [&str; 3] = ["thigh_vel_dps", "shank_vel_dps", "foot_vel_dps"];
        const ACC: [&str; 3] = ["thigh_acc_dps2", "shank_acc_dps2", "foot_acc_dps2"];
        const JERK: [&str; 3] = ["thigh_jerk_dps3", "shank_jerk_dps3", "foot_jerk_dps3"];
        const JVEL: [&str; 3] = ["hip_vel_dps", "knee_vel_dps", "ankle_vel_dps"];
        const JACC: [&str; 3] = ["hip_acc_dps2", "knee_acc_dps2", "ankle_acc_dps2"];
        const JJERK: [&str; 3] = ["hip_jerk_dps3", "knee_jerk_dps3", "ankle_jerk_dps3"];
        const SPEED: [&str; 3] = [
            "thigh_com_speed_mm_s",
            "shank_com_speed_mm_s",
            "foot_com_speed_mm_s",
        ];
        const CACC: [&str; 3] = [
            "thigh_com_acc_mm_s2",
            "shank_com_acc_mm_s2",
            "foot_com_acc_mm_s2",
        ];
        match self {
            PeakQuantity::SegmentVel(s) => VEL[s.index()],
            PeakQuantity::SegmentAcc(s) => ACC[s.index()],
            PeakQuantity::SegmentJerk(s) => JERK[s.index()],
            PeakQuantity::HipTorque => "hip_torque_nm",
            PeakQuantity::CrankTorque => "crank_torque_nm",
            PeakQuantity::SingularityMargin => "singularity_margin_deg",
            PeakQuantity::JointVel(j) => JVEL[j as usize],
            PeakQuantity::JointAcc(j) => JACC[j as usize],
            PeakQuantity::JointJerk(j) => JJERK[j as usize],
            PeakQuantity::ComSpeed(s) => SPEED[s.index()],
            PeakQuantity::ComAcc(s) => CACC[s.index()],
            PeakQuantity::HipTorqueRate => "hip_torque_rate_nm_s",
            PeakQuantity::CrankTorqueRate => "crank_torque_rate_nm_s",
        }
    }

    /// The unit as printed (`deg/s2`, `mm/s`, `N m/s`).
    pub fn unit(self) -> &'static str {
        match self {
            PeakQuantity::SegmentVel(_) | PeakQuantity::JointVel(_) => "deg/s",
            PeakQuantity::SegmentAcc(_) | PeakQuantity::JointAcc(_) => "deg/s2",
            PeakQuantity::SegmentJerk(_) | PeakQuantity::JointJerk(_) => "deg/s3",
            PeakQuantity::ComSpeed(_) => "mm/s",
            PeakQuantity::ComAcc(_) => "mm/s2",
            PeakQuantity::HipTorque | PeakQuantity::CrankTorque => "N m",
            PeakQuantity::HipTorqueRate | PeakQuantity::CrankTorqueRate => "N m/s",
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
        const JVEL: [&str; 3] = [
            "the hip's peak angular velocity",
            "the knee's peak angular velocity",
            "the ankle's peak angular velocity",
        ];
        const JACC: [&str; 3] = [
            "the hip's peak angular acceleration",
            "the knee's peak angular acceleration",
            "the ankle's peak angular acceleration",
        ];
        const JJERK: [&str; 3] = [
            "the hip's peak angular jerk",
            "the knee's peak angular jerk",
            "the ankle's peak angular jerk",
        ];
        const SPEED: [&str; 3] = [
            "the thigh's peak centre-of-mass speed",
            "the shank's peak centre-of-mass speed",
            "the foot's peak centre-of-mass speed",
        ];
        const CACC: [&str; 3] = [
            "the thigh's peak centre-of-mass acceleration",
            "the shank's peak centre-of-mass acceleration",
            "the foot's peak centre-of-mass acceleration",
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
            PeakQuantity::JointVel(j) => JVEL[j as usize],
            PeakQuantity::JointAcc(j) => JACC[j as usize],
            PeakQuantity::JointJerk(j) => JJERK[j as usize],
            PeakQuantity::ComSpeed(s) => SPEED[s.index()],
            PeakQuantity::ComAcc(s) => CACC[s.index()],
            PeakQuantity::HipTorqueRate => "the peak rate of change of the hip torque",
            PeakQuantity::CrankTorqueRate => "the peak rate of change of the crank torque",
        }
    }

    /// Whether the limit is a lower one (value ≥ limit): only the singularity margin.
    pub fn is_lower_limit(self) -> bool {
        self == PeakQuantity::SingularityMargin
    }

    /// The quantity's value in `peaks`.
    pub fn of(self, peaks: &Peaks) -> f64 {
        let mut p = *peaks;
        *p.slot(self)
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
    /// No limit at all.
    pub fn none() -> SmoothnessLimits {
        SmoothnessLimits {
            limits: [None; PeakQuantity::COUNT],
        }
    }

    /// Checks every limit: finite and > 0, the singularity margin in [0, 90] [deg]. The
    /// error names the quantity (`hip_torque_nm = -1 is not allowed: …`).
    pub fn validate(&self) -> Result<()> {
        for q in PeakQuantity::all() {
            let Some(v) = self.get(q) else { continue };
            if q == PeakQuantity::SingularityMargin {
                crate::error::check_range(q.name(), v, 0.0, 90.0)?;
            } else if !(v.is_finite() && v > 0.0) {
                return Err(ModelError::OutOfRange {
                    field: q.name(),
                    value: v,
                    allowed: "must be a finite number > 0".to_string(),
                });
            }
        }
        Ok(())
    }

    /// The limit on `q`, if any, in its unit.
    pub fn get(&self, q: PeakQuantity) -> Option<f64> {
        self.limits[q.index()]
    }

    /// Sets the limit on `q` in its unit (not validated: call [`SmoothnessLimits::validate`]).
    pub fn set(&mut self, q: PeakQuantity, limit: f64) {
        self.limits[q.index()] = Some(limit);
    }

    /// Removes the limit on `q`.
    pub fn clear(&mut self, q: PeakQuantity) {
        self.limits[q.index()] = None;
    }

    /// Every limited figure of `peaks` against its limit, in [`PeakQuantity::all`]'s order.
    pub fn checks(&self, peaks: &Peaks) -> Vec<LimitCheck> {
        let values = peaks.to_array();
        let mut out = Vec::with_capacity(PeakQuantity::COUNT);
        for quantity in PeakQuantity::all() {
            if let Some(limit) = self.get(quantity) {
                out.push(LimitCheck {
                    quantity,
                    value: values[quantity.index()],
                    limit,
                });
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cycle::{sample_at, CycleParams};
    use crate::{Device, Subject};
    use proptest::prelude::*;

    #[test]
    fn first_maximum_is_the_running_maximum_ties_to_the_first() {
        let slope = |f: f64| Slope {
            f,
            df: 0.0,
            d2f: None,
        };
        let running = |v: &[Slope]| {
            let (mut best, mut at) = (f64::NEG_INFINITY, 0);
            for (k, s) in v.iter().enumerate() {
                if s.f > best {
                    (best, at) = (s.f, k);
                }
            }
            (best, at)
        };
        // ties across the four interleaved maxima and in the remainder, every length to 12,
        // and a NaN (never a maximum)
        let nan = f64::NAN;
        let f = [3.0, 1.0, 5.0, 5.0, 2.0, 5.0, 0.0, nan, 4.0, 5.0, 5.0, 1.0];
        for len in 1..=f.len() {
            for rot in 0..len {
                let v: Vec<Slope> = (0..len).map(|k| slope(f[(k + rot) % len])).collect();
                let (a, b) = (first_maximum(&v, |s| s.f), running(&v));
                assert!(
                    a.0.to_bits() == b.0.to_bits() && a.1 == b.1,
                    "{len} {rot}: {a:?} {b:?}"
                );
            }
        }
    }

    fn reference(n_deg: f64, period_s: f64, samples: usize) -> (DynamicModel, Cycle) {
        let model = DynamicModel::new(&Subject::reference(), &Device::reference());
        let cycle = CycleParams {
            n_deg,
            period_s,
            samples,
        }
        .build()
        .unwrap();
        (model, cycle)
    }

    /// A quantity that reads neither the knee's nor the ankle's joint motion is the same, bit
    /// for bit, at an instant sampled without the shank's and the foot's angles; and one that
    /// does reads them (it is NaN there), so the rule names every such quantity.
    #[test]
    fn the_instants_without_angles_change_no_quantity_that_skips_them() {
        let model = model_at(0.02);
        let cycle = CycleParams::default().build().unwrap();
        let e_phase = unit(model.link.crank_phase);
        for k in 0..40 {
            let t = cycle.period_s * (k as f64 + 0.37) / 40.0;
            let with = sample_at_phase(&model.link, &cycle, t, e_phase, true).unwrap();
            let without = sample_at_phase(&model.link, &cycle, t, e_phase, false).unwrap();
            // (the torques as at_time computes them, each from its own sample)
            let dynamics = |s: &Sample| inverse_dynamics(&model, &s.pose, &s.segments);
            let (dw, dn) = (dynamics(&with), dynamics(&without));
            for q in PeakQuantity::all() {
                let (a, b) = (
                    at_sample(&model, q, &with, &dw, None),
                    at_sample(&model, q, &without, &dn, None),
                );
                if reads_knee_or_ankle(q) {
                    assert!(b.f.is_nan(), "{q} at {t}: {} without the angles", b.f);
                } else {
                    assert_eq!(a.f.to_bits(), b.f.to_bits(), "{q} at {t}");
                    assert_eq!(a.df.to_bits(), b.df.to_bits(), "{q}' at {t}");
                    assert_eq!(
                        a.d2f.map(f64::to_bits),
                        b.d2f.map(f64::to_bits),
                        "{q}'' at {t}"
                    );
                }
            }
        }
    }

    #[test]
    fn peaks_of_the_reference_cycle_are_consistent() {
        let (model, cycle) = reference(10.0, 5.0, 200);
        let a = analyse(&model, &cycle).unwrap();
        // hip: θ = 10°·sin(ωt): peak rate 10ω, acceleration 10ω², jerk 10ω³ (in deg)
        let omega = std::f64::consts::TAU / 5.0;
        let p = &a.peaks;
        assert!((p.joint_vel_dps[0] - 10.0 * omega).abs() < 1e-12 * p.joint_vel_dps[0]);
        assert!((p.joint_acc_dps2[0] - 10.0 * omega.powi(2)).abs() < 1e-12 * p.joint_acc_dps2[0]);
        assert!((p.joint_jerk_dps3[0] - 10.0 * omega.powi(3)).abs() < 1e-12 * p.joint_jerk_dps3[0]);
        assert!(p.singularity_margin_deg > 0.0 && p.singularity_margin_deg < 90.0);
        assert!(p.hip_torque_nm > 0.0);
        // the hip is the thigh
        assert_eq!(p.joint_vel_dps[0].to_bits(), p.segment_vel_dps[0].to_bits());
    }

    #[test]
    fn hip_velocity_peak_is_the_prescribed_2_pi_n_over_t() {
        // at 7 steps the samples miss the peak of cos(ωt) at t = T/2 (7 is odd) and more
        for (n_deg, period_s, samples) in [(7.0, 5.0, 7), (3.3, 2.7, 13), (10.0, 9.0, 50)] {
            let (model, cycle) = reference(n_deg, period_s, samples);
            let a = analyse(&model, &cycle).unwrap();
            let want = std::f64::consts::TAU * n_deg / period_s;
            let got = PeakQuantity::JointVel(Joint::Hip).of(&a.peaks);
            assert!((got - want).abs() <= 1e-13 * want, "{got} vs {want}");
        }
    }

    /// Position of each segment's centre of mass, from the pose alone [m].
    fn com_positions(model: &DynamicModel, t: f64, cycle: &Cycle) -> [nalgebra::Vector2<f64>; 3] {
        let s = sample_at(&model.link, cycle, t).unwrap();
        let b = &model.bodies.0;
        let p = &s.pose;
        [
            b[THIGH].com_m * p.dirs[THIGH],
            p.knee + b[SHANK].com_m * p.dirs[SHANK],
            p.ankle + b[FOOT].com_m * p.dirs[FOOT],
        ]
    }

    #[test]
    fn new_quantities_match_finite_differences_of_the_pose() {
        let (model, cycle) = reference(7.0, 5.0, 50);
        let e_phase = unit(model.link.crank_phase);
        let at = |q: PeakQuantity, t: f64| at_time(&model, &cycle, e_phase, q, t).unwrap().f;
        let h = 1e-4;
        for t in [0.3, 1.7, 2.9, 4.4] {
            let pos = |t: f64| com_positions(&model, t, &cycle);
            let (m, z, p) = (pos(t - h), pos(t), pos(t + h));
            for s in Segment::ALL {
                let i = s.index();
                let v = (p[i] - m[i]) / (2.0 * h);
                let a = (p[i] - 2.0 * z[i] + m[i]) / (h * h);
                let speed = at(PeakQuantity::ComSpeed(s), t);
                let acc = at(PeakQuantity::ComAcc(s), t);
                assert!((speed - v.norm()).abs() < 1e-7 * speed, "{s:?} {speed} {v}");
                assert!((acc - a.norm()).abs() < 1e-5 * acc, "{s:?} {acc} {a}");
            }
            // joint rates by differences of the joint angles and of each other
            let joints = |t: f64| sample_at(&model.link, &cycle, t).unwrap().joints;
            let (jm, jp) = (joints(t - h), joints(t + h));
            for j in Joint::ALL {
                let k = j.index();
                let fd = [
                    (jp.angle[k] - jm.angle[k]) / (2.0 * h),
                    (jp.rate[k] - jm.rate[k]) / (2.0 * h),
                    (jp.acc[k] - jm.acc[k]) / (2.0 * h),
                ];
                let got = [
                    at(PeakQuantity::JointVel(j), t),
                    at(PeakQuantity::JointAcc(j), t),
                    at(PeakQuantity::JointJerk(j), t),
                ];
                for (g, f) in got.iter().zip(fd) {
                    assert!((g - f.abs()).abs() < 1e-6 * g.max(1e-3), "{j:?} {g} {f}");
                }
            }
            // torque rates: Richardson extrapolation of two coarser differences
            let tau = |t: f64| {
                let s = sample_at(&model.link, &cycle, t).unwrap();
                inverse_dynamics(&model, &s.pose, &s.segments).torque_nm
            };
            for (i, q) in [PeakQuantity::HipTorqueRate, PeakQuantity::CrankTorqueRate]
                .into_iter()
                .enumerate()
            {
                let d = |h: f64| (tau(t + h)[i] - tau(t - h)[i]) / (2.0 * h);
                let rich = (4.0 * d(1e-3) - d(2e-3)) / 3.0;
                let got = at(q, t);
                // rounding of τ (~1e-15 relative) over the step 2h: an absolute floor
                assert!(
                    (got - rich.abs()).abs() < 1e-7 * got.max(1.0),
                    "{q} {got} {rich}"
                );
            }
        }
    }

    /// The ratio (continuous − reference) / |reference|, per quantity, in the sense of the
    /// limit (> 0: the continuous peak is the more extreme).
    fn relative_gap(p: &Peaks, reference: &Peaks) -> [f64; PeakQuantity::COUNT] {
        let mut out = [0.0; PeakQuantity::COUNT];
        for q in PeakQuantity::all() {
            let (c, r) = (q.of(p), q.of(reference));
            let gap = if q.is_lower_limit() { r - c } else { c - r };
            out[q.index()] = gap / r.abs().max(1e-9);
        }
        out
    }

    /// The dense samples' maxima, raw and corrected by the parabola through the sampled
    /// maximum and its neighbours (error O(Δt³) instead of O(Δt²)); torque rates by
    /// fourth-order differences of the dense torques.
    fn dense_reference(model: &DynamicModel, cycle: &Cycle) -> (Peaks, Peaks) {
        let a = analyse(model, cycle).unwrap();
        let n = cycle.steps;
        let dt = cycle.period_s / n as f64;
        let (mut raw, mut corrected) = ([0.0; PeakQuantity::COUNT], [0.0; PeakQuantity::COUNT]);
        for q in PeakQuantity::all() {
            let f: Vec<f64> = (0..n)
                .map(|k| match q {
                    PeakQuantity::HipTorqueRate | PeakQuantity::CrankTorqueRate => {
                        let i = usize::from(q == PeakQuantity::CrankTorqueRate);
                        // fourth-order central difference: error O(Δt⁴), not the
                        // samples' O(Δt²)
                        let tau = |j: usize| a.dynamics[(k + n + j - 2) % n].torque_nm[i];
                        ((tau(0) - 8.0 * tau(1) + 8.0 * tau(3) - tau(4)) / (12.0 * dt)).abs()
                    }
                    _ => at_sample(model, q, &a.samples[k], &a.dynamics[k], None).f,
                })
                .collect();
            let k = (0..n).max_by(|&i, &j| f[i].total_cmp(&f[j])).unwrap();
            let (m, z, p) = (f[(k + n - 1) % n], f[k], f[(k + 1) % n]);
            let curv = 2.0 * z - m - p;
            raw[q.index()] = z;
            corrected[q.index()] = if curv > 0.0 {
                z + (p - m).powi(2) / (8.0 * curv)
            } else {
                z
            };
        }
        (Peaks::from_si(&raw), Peaks::from_si(&corrected))
    }

    fn model_at(dd_m: f64) -> DynamicModel {
        let device = Device::reference();
        DynamicModel::new(
            &Subject::reference(),
            &device.at_distance(device.distance_m + dd_m),
        )
    }

    #[test]
    #[ignore = "prints the accuracy against dense sampling; run by hand"]
    fn accuracy_against_dense_sampling_report() {
        let mut worst = [[0.0_f64; 2]; PeakQuantity::COUNT];
        for (n_deg, period_s, samples, dd) in [
            (7.0, 5.0, 200, 0.0),
            (10.0, 5.0, 50, 0.0),
            (4.2, 2.0, 40, 0.0),
            (4.0, 3.0, 80, 0.03),
            (7.0, 8.0, 120, -0.03),
        ] {
            let model = model_at(dd);
            let cycle = CycleParams {
                n_deg,
                period_s,
                samples,
            }
            .build()
            .unwrap();
            let c = analyse(&model, &cycle).unwrap();
            let (raw, corrected) = dense_reference(
                &model,
                &Cycle {
                    steps: 20_000,
                    ..cycle
                },
            );
            let gaps = [
                relative_gap(&c.peaks, &raw),
                relative_gap(&c.peaks, &corrected),
            ];
            for q in 0..PeakQuantity::COUNT {
                for r in 0..2 {
                    if gaps[r][q].abs() > worst[q][r].abs() {
                        worst[q][r] = gaps[r][q];
                    }
                }
            }
        }
        println!("quantity                     vs dense max  vs dense + parabola");
        for q in PeakQuantity::all() {
            let [r, c] = worst[q.index()];
            println!("{:28} {r:+.2e}     {c:+.2e}", q.name());
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

        #[test]
        fn continuous_peaks_bound_the_samples_and_equal_dense_sampling(
            n_deg in 2.0..10.0_f64,
            period_s in 2.0..8.0_f64,
            samples in 40usize..240,
            dd_m in -0.04..0.04_f64,
        ) {
            let model = model_at(dd_m);
            let cycle = CycleParams { n_deg, period_s, samples }.build().unwrap();
            let Ok(a) = analyse(&model, &cycle) else { return Ok(()) };
            // nearer its singular pose the ankle's jerk peaks within one step of 40 (measured:
            // margin 4.5°, two humps of the shank jerk within T/40), which no sampling resolves;
            // the default limit keeps plans 10° away
            prop_assume!(a.peaks.singularity_margin_deg >= 10.0);
            for (q, g) in PeakQuantity::all().zip(relative_gap(&a.peaks, &a.sampled_peaks)) {
                prop_assert!(g >= -1e-12, "{q}: continuous below sampled by {g:e}");
            }
            let (raw, corrected) = dense_reference(&model, &Cycle { steps: 20_000, ..cycle });
            let raw = relative_gap(&a.peaks, &raw);
            let corrected = relative_gap(&a.peaks, &corrected);
            for q in PeakQuantity::all() {
                let (r, c) = (raw[q.index()], corrected[q.index()]);
                // torque rates: differences on both sides
                let rate = matches!(q, PeakQuantity::HipTorqueRate | PeakQuantity::CrankTorqueRate);
                let floor = if rate { -1e-9 } else { -1e-12 };
                prop_assert!(r >= floor, "{q}: continuous below the dense maximum by {r:e}");
                // (above it, by up to ~1e-6 at sharp peaks of short cycles: the dense grid's own
                // error, which the parabola through its top removes)
                prop_assert!(c.abs() <= 1e-8, "{q}: continuous vs dense + parabola {c:e}");
            }
        }
    }

    #[test]
    fn peaks_near_their_limits_are_refined_and_the_others_sampled() {
        const NEAR: f64 = 0.05;
        // (70 and 90 steps: the hip's acceleration peaks at T/4, between two samples)
        for (n_deg, samples) in [(7.0, 100), (3.0, 70), (5.0, 90)] {
            let (model, cycle) = reference(n_deg, 5.0, samples);
            let full = analyse(&model, &cycle).unwrap();
            let (c, sampled) = (full.peaks.to_array(), full.sampled_peaks.to_array());
            // each quantity's limit a factor of its continuous peak: some just past it, some
            // within NEAR of it, some far (the margin's factors mirrored: a lower limit); the
            // hip's velocity and acceleration limited alone (the acceleration near), their
            // thigh's unlimited
            let factors = [0.97, 1.02, 1.2, 3.0, 1.0 / (1.0 - NEAR) - 1e-3];
            let mut limits = SmoothnessLimits::none();
            for q in PeakQuantity::all() {
                let f = factors[q.index() % factors.len()];
                let f = if q.is_lower_limit() { 1.0 / f } else { f };
                limits.set(q, f * c[q.index()]);
            }
            let (hip_acc, thigh_acc) = HIP_AS_THIGH[1];
            limits.clear(PeakQuantity::SegmentVel(Segment::Thigh));
            limits.clear(thigh_acc);
            limits.set(hip_acc, 1.02 * c[hip_acc.index()]);
            let mut near = CycleAnalysis::default();
            analyse_refining_into(&model, &cycle, &Refine::near(&limits, NEAR), &mut near).unwrap();
            let got = near.peaks.to_array();
            let (mut refined, mut left) = (0, 0);
            for q in PeakQuantity::all() {
                let i = q.index();
                // the value of q's own limit, or of the one it shares with the hip
                let limit = limits.get(q).or_else(|| {
                    HIP_AS_THIGH
                        .iter()
                        .find(|(h, t)| *h == q || *t == q)
                        .and_then(|(h, t)| limits.get(*h).or(limits.get(*t)))
                });
                let Some(limit) = limit else { continue };
                let within = if q.is_lower_limit() {
                    c[i] <= (1.0 + NEAR) * limit
                } else {
                    c[i] >= (1.0 - NEAR) * limit
                };
                if within {
                    // refined: the continuous peak, to the bit
                    assert_eq!(got[i].to_bits(), c[i].to_bits(), "{q} (n = {n_deg})");
                    refined += 1;
                } else {
                    // clear of its limit either way: the sampled peak, or a refined one
                    assert!(
                        got[i].to_bits() == sampled[i].to_bits()
                            || got[i].to_bits() == c[i].to_bits(),
                        "{q}: {} vs sampled {} and continuous {}",
                        got[i],
                        sampled[i],
                        c[i]
                    );
                    left += usize::from(got[i].to_bits() != c[i].to_bits());
                }
            }
            // the thigh's acceleration, refined for the hip's limit, is not its sampled peak
            if samples % 4 != 0 {
                let i = thigh_acc.index();
                assert_ne!(sampled[i].to_bits(), c[i].to_bits(), "n = {n_deg}");
                assert_eq!(got[i].to_bits(), c[i].to_bits(), "n = {n_deg}");
            }
            // both kinds were there (the test would be empty otherwise)
            assert!(
                refined >= 8 && left >= 5,
                "{refined} refined, {left} left sampled"
            );
            // every peak, as analyse_into (the peaks, their times, the sampled ones)
            let mut every = CycleAnalysis::default();
            analyse_refining_into(&model, &cycle, &Refine::EVERY_PEAK, &mut every).unwrap();
            let bits = |a: &CycleAnalysis| {
                let p = a.peaks.to_array().into_iter().chain(a.peak_times);
                p.chain(a.sampled_peaks.to_array())
                    .map(f64::to_bits)
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&every), bits(&full));
        }
    }

    #[test]
    fn default_limits_are_the_article_fig9_peaks() {
        let l = SmoothnessLimits::default();
        let seg = |q: fn(Segment) -> PeakQuantity| Segment::ALL.map(|s| l.get(q(s)));
        assert_eq!(
            seg(PeakQuantity::SegmentVel),
            [Some(52.0), Some(130.0), Some(150.0)]
        );
        assert_eq!(
            seg(PeakQuantity::SegmentAcc),
            [Some(68.0), Some(163.0), Some(219.0)]
        );
        assert_eq!(l.get(PeakQuantity::SingularityMargin), Some(10.0));
        let checks = l.checks(&Peaks::default());
        assert_eq!(checks.len(), 7);
        let names: Vec<&str> = checks.iter().map(|c| c.quantity.name()).collect();
        assert_eq!(
            names,
            [
                "thigh_vel_dps",
                "thigh_acc_dps2",
                "shank_vel_dps",
                "shank_acc_dps2",
                "foot_vel_dps",
                "foot_acc_dps2",
                "singularity_margin_deg"
            ]
        );
        assert!(l.validate().is_ok());
        assert_eq!(SmoothnessLimits::none().checks(&Peaks::default()), []);
    }

    #[test]
    fn every_limit_is_validated_with_its_name() {
        let bad = |q: PeakQuantity, v: f64| {
            let mut l = SmoothnessLimits::default();
            l.set(q, v);
            l.validate().unwrap_err().to_string()
        };
        assert_eq!(
            bad(PeakQuantity::HipTorque, -1.0),
            "hip_torque_nm = -1 is not allowed: must be a finite number > 0"
        );
        assert_eq!(
            bad(PeakQuantity::JointVel(Joint::Knee), 0.0),
            "knee_vel_dps = 0 is not allowed: must be a finite number > 0"
        );
        assert_eq!(
            bad(PeakQuantity::ComAcc(Segment::Foot), f64::NAN),
            "foot_com_acc_mm_s2 = NaN is not allowed: must be a finite number > 0"
        );
        assert_eq!(
            bad(PeakQuantity::CrankTorqueRate, f64::INFINITY),
            "crank_torque_rate_nm_s = inf is not allowed: must be a finite number > 0"
        );
        assert_eq!(
            bad(PeakQuantity::SingularityMargin, 95.0),
            "singularity_margin_deg = 95 is not allowed: must be a finite number in [0, 90]"
        );
        let mut l = SmoothnessLimits::default();
        l.set(PeakQuantity::SingularityMargin, 0.0);
        l.set(PeakQuantity::ComSpeed(Segment::Shank), 900.0);
        assert!(l.validate().is_ok());
        l.clear(PeakQuantity::SingularityMargin);
        assert_eq!(l.get(PeakQuantity::SingularityMargin), None);
    }

    #[test]
    fn quantities_keep_the_old_order_first_and_their_names() {
        let names: Vec<&str> = PeakQuantity::all().map(PeakQuantity::name).collect();
        assert_eq!(
            names,
            [
                "thigh_vel_dps",
                "thigh_acc_dps2",
                "thigh_jerk_dps3",
                "shank_vel_dps",
                "shank_acc_dps2",
                "shank_jerk_dps3",
                "foot_vel_dps",
                "foot_acc_dps2",
                "foot_jerk_dps3",
                "hip_torque_nm",
                "crank_torque_nm",
                "singularity_margin_deg",
                "hip_vel_dps",
                "hip_acc_dps2",
                "hip_jerk_dps3",
                "knee_vel_dps",
                "knee_acc_dps2",
                "knee_jerk_dps3",
                "ankle_vel_dps",
                "ankle_acc_dps2",
                "ankle_jerk_dps3",
                "thigh_com_speed_mm_s",
                "thigh_com_acc_mm_s2",
                "shank_com_speed_mm_s",
                "shank_com_acc_mm_s2",
                "foot_com_speed_mm_s",
                "foot_com_acc_mm_s2",
                "hip_torque_rate_nm_s",
                "crank_torque_rate_nm_s",
            ]
        );
        for (i, q) in PeakQuantity::all().enumerate() {
            assert_eq!(q.index(), i);
            assert_eq!(q.name().parse::<PeakQuantity>(), Ok(q));
        }
        assert_eq!("knee".parse::<PeakQuantity>(), Err(()));
    }

    #[test]
    fn new_quantities_have_units_words_and_values() {
        use PeakQuantity::*;
        let cases = [
            (
                JointVel(Joint::Knee),
                "deg/s",
                "the knee's peak angular velocity",
            ),
            (
                JointAcc(Joint::Ankle),
                "deg/s2",
                "the ankle's peak angular acceleration",
            ),
            (
                JointJerk(Joint::Hip),
                "deg/s3",
                "the hip's peak angular jerk",
            ),
            (
                ComSpeed(Segment::Shank),
                "mm/s",
                "the shank's peak centre-of-mass speed",
            ),
            (
                ComAcc(Segment::Thigh),
                "mm/s2",
                "the thigh's peak centre-of-mass acceleration",
            ),
            (
                HipTorqueRate,
                "N m/s",
                "the peak rate of change of the hip torque",
            ),
            (
                CrankTorqueRate,
                "N m/s",
                "the peak rate of change of the crank torque",
            ),
        ];
        for (q, unit, words) in cases {
            assert_eq!((q.unit(), q.words()), (unit, words), "{q}");
            assert!(!q.is_lower_limit());
        }
        let p = Peaks {
            joint_acc_dps2: [1.0, 2.0, 3.0],
            com_speed_mm_s: [4.0, 5.0, 6.0],
            com_acc_mm_s2: [7.0, 8.0, 9.0],
            crank_torque_rate_nm_s: 10.0,
            ..Peaks::default()
        };
        let got = [
            JointAcc(Joint::Knee),
            ComSpeed(Segment::Foot),
            ComAcc(Segment::Thigh),
            CrankTorqueRate,
        ]
        .map(|q| q.of(&p));
        assert_eq!(
            got.map(f64::to_bits),
            [2.0, 6.0, 7.0, 10.0].map(f64::to_bits)
        );
    }
}
