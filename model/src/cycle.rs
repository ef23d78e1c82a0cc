//! The article's training cycle (DESIGN.md §4.2) and its simulation.
//!
//! θ₁(t) = θ₁₀ + n·sin(2πt/T) about the horizontal thigh (θ₁₀ = 0), n the hip swing amplitude;
//! the crank turns uniformly, one revolution per cycle: φ(t) = φ₀ ± 2πt/T. "N samples" means N
//! steps of T/N, i.e. N + 1 points including both ends (the article: 50 steps → 51 points).

use crate::error::{ClosureFailure, ModelError, Result};
use crate::input_range::{AMPLITUDE_DEG, PERIOD_S};
use crate::kinematics::{
    close_loop, close_loop_angled, close_loops, closes_at, joint_motion, segment_derivatives, unit,
    InputMotion, JointMotion, Linkage, LoopInput, Pose, SegmentDerivatives,
};
use nalgebra::Vector2;
use std::f64::consts::TAU;

/// Largest hip swing amplitude the model accepts [deg] (the clinical cap is elsewhere and lower).
pub const MAX_AMPLITUDE_DEG: f64 = 45.0;

/// Cycle inputs in clinical units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleParams {
    /// Hip swing amplitude n [deg]; must be in (0, 45]. Default 10 (the article's Fig. 6).
    pub n_deg: f64,
    /// Cycle period T [s]; must be in (0, 600]. Default 5.
    pub period_s: f64,
    /// Number of steps N (N + 1 points); must be in [1, 1000000]. Default 50.
    pub samples: usize,
}

impl Default for CycleParams {
    fn default() -> Self {
        CycleParams {
            n_deg: 10.0,
            period_s: 5.0,
            samples: 50,
        }
    }
}

impl CycleParams {
    /// Checks every field against the range its doc gives.
    ///
    /// The amplitude's errors name it `n`, the article's (and the planner's) symbol.
    pub fn validate(&self) -> Result<()> {
        AMPLITUDE_DEG.check(self.n_deg)?;
        PERIOD_S.check(self.period_s)?;
        if !(1..=1_000_000).contains(&self.samples) {
            return Err(ModelError::OutOfRange {
                field: "samples",
                value: self.samples as f64,
                allowed: "must be a whole number in [1, 1000000]".to_string(),
            });
        }
        Ok(())
    }

    /// Validates every field ([`CycleParams::validate`]) and builds the cycle.
    pub fn build(&self) -> Result<Cycle> {
        self.validate()?;
        Ok(Cycle {
            amplitude_rad: self.n_deg.to_radians(),
            period_s: self.period_s,
            steps: self.samples,
        })
    }
}

/// A validated cycle in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cycle {
    /// Hip swing amplitude n [rad].
    pub amplitude_rad: f64,
    /// Period T [s].
    pub period_s: f64,
    /// Steps N; the cycle is sampled at N + 1 points tₖ = kT/N.
    pub steps: usize,
}

impl Cycle {
    /// The input motion at time `t` [s]: thigh sinusoid and uniform crank, with derivatives.
    pub fn input(&self, link: &Linkage, t: f64) -> InputMotion {
        let (s, c) = (TAU / self.period_s * t).sin_cos();
        self.input_from(link, t, s, c)
    }

    /// [`Cycle::input`] given s = sin(ωt), c = cos(ωt).
    #[inline]
    fn input_from(&self, link: &Linkage, t: f64, s: f64, c: f64) -> InputMotion {
        let w = TAU / self.period_s;
        let n = self.amplitude_rad;
        let wc = link.crank_sign * w;
        InputMotion {
            thigh: [n * s, n * w * c, -n * w * w * s, -n * w * w * w * c],
            crank: [link.crank_phase + wc * t, wc, 0.0, 0.0],
        }
    }

    /// Time of point `k` of the N + 1 sample points [s].
    pub fn time(&self, k: usize) -> f64 {
        self.period_s * k as f64 / self.steps as f64
    }
}

/// The state of the loop at one instant of the cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Time [s].
    pub t_s: f64,
    /// The closed pose.
    pub pose: Pose,
    /// Segment rates, accelerations and jerks.
    pub segments: SegmentDerivatives,
    /// Clinical joint angles and derivatives.
    pub joints: JointMotion,
}

/// Evaluates the cycle at time `t` [s]; the error is the knee–pedal distance |K − P| [m] where
/// the loop failed to close.
pub fn sample_at(link: &Linkage, cycle: &Cycle, t: f64) -> std::result::Result<Sample, f64> {
    sample_at_phase(link, cycle, t, unit(link.crank_phase), true)
}

/// [`sample_at`] given e(φ₀), the crank's direction at t = 0, for callers that evaluate many
/// instants of one linkage (the same sample, one sin/cos fewer: the crank's direction is e(φ₀)
/// turned by ±ωt, so one sin/cos of ωt serves the thigh and the crank). Without `angles`, the
/// shank's and the foot's angles and the knee's and the ankle's joint motion are NaN (two
/// `atan2` fewer): for a quantity that reads none of them.
pub(crate) fn sample_at_phase(
    link: &Linkage,
    cycle: &Cycle,
    t: f64,
    e_phase: Vector2<f64>,
    angles: bool,
) -> std::result::Result<Sample, f64> {
    let mut out = Sample::default();
    let (s, c) = (TAU / cycle.period_s * t).sin_cos();
    let input = cycle.input_from(link, t, s, c);
    let e4 = crank_direction(link, (s, c), e_phase);
    let thigh = input.thigh[0];
    out.t_s = t;
    out.pose = close_loop_angled(link, thigh, unit(thigh), input.crank[0], e4, angles)
        .map_err(|e| e.knee_pedal_m)?;
    out.segments = segment_derivatives(link, &out.pose, &input);
    out.joints = joint_motion(&out.pose, &out.segments);
    Ok(out)
}

/// The crank's direction e(φ₀ ± ωt) from (sin ωt, cos ωt) and e(φ₀).
#[inline(always)]
fn crank_direction(link: &Linkage, (s, c): (f64, f64), e_phase: Vector2<f64>) -> Vector2<f64> {
    let sc = link.crank_sign * s;
    Vector2::new(
        e_phase.x * c - e_phase.y * sc,
        e_phase.y * c + e_phase.x * sc,
    )
}

fn closure_failure(link: &Linkage, cycle: &Cycle, t: f64, knee_pedal_m: f64) -> ModelError {
    let (lo, hi) = link.closable_interval();
    let crank = cycle.input(link, t).crank[0];
    ModelError::Closure(ClosureFailure {
        t_s: t,
        crank_deg: crate::kinematics::wrap(crank).to_degrees(),
        knee_pedal_mm: knee_pedal_m * 1000.0,
        allowed_mm: (lo * 1000.0, hi * 1000.0),
        closing_distances_mm: None,
        searched: false,
    })
}

/// Simulates the N + 1 sample points of the cycle into `out` (resized to N + 1; on an error
/// its contents are unspecified). The loop is closed [`BATCH`] points at a time
/// ([`close_loops`]: four-lane arithmetic, the angles within 2 ulp of [`sample_at`]'s).
pub fn simulate_into(link: &Linkage, cycle: &Cycle, out: &mut Vec<Sample>) -> Result<()> {
    // every slot is overwritten below, so a reused buffer is not cleared first
    out.resize(cycle.steps + 1, Sample::default());
    let e_phase = unit(link.crank_phase);
    // (sin ωtₖ, cos ωtₖ) by rotation through ωT/N, re-anchored on an exact sin/cos every
    // RE_ANCHOR points so that rounding cannot accumulate beyond a few ulps
    let (sd, cd) = (TAU / cycle.steps as f64).sin_cos();
    let (mut s, mut c) = (0.0, 1.0);
    let mut motions = [InputMotion::default(); BATCH];
    let mut inputs = [LoopInput::default(); BATCH];
    let mut poses = [Pose::default(); BATCH];
    for (b, chunk) in out.chunks_mut(BATCH).enumerate() {
        for (l, slot) in chunk.iter_mut().enumerate() {
            let k = b * BATCH + l;
            if k % RE_ANCHOR == 0 {
                (s, c) = (TAU * k as f64 / cycle.steps as f64).sin_cos();
            }
            let t = cycle.time(k);
            (motions[l], inputs[l]) = point_input(link, cycle, t, (s, c), e_phase);
            slot.t_s = t;
            (s, c) = (s * cd + c * sd, c * cd - s * sd);
        }
        let m = chunk.len();
        close_loops(link, &inputs[..m], &mut poses[..m])
            .map_err(|(l, e)| closure_failure(link, cycle, chunk[l].t_s, e.knee_pedal_m))?;
        for (l, slot) in chunk.iter_mut().enumerate() {
            slot.pose = poses[l];
            slot.segments = segment_derivatives(link, &slot.pose, &motions[l]);
            slot.joints = joint_motion(&slot.pose, &slot.segments);
        }
    }
    Ok(())
}

/// The input motion and the loop's input at time `t` of the cycle, given (sin ωt, cos ωt) and
/// e(φ₀).
#[inline(always)]
fn point_input(
    link: &Linkage,
    cycle: &Cycle,
    t: f64,
    (s, c): (f64, f64),
    e_phase: Vector2<f64>,
) -> (InputMotion, LoopInput) {
    let motion = cycle.input_from(link, t, s, c);
    let input = LoopInput {
        thigh: motion.thigh[0],
        crank: motion.crank[0],
        e_crank: crank_direction(link, (s, c), e_phase),
    };
    (motion, input)
}

/// Whether the loop closes at the cycle's first point, t = 0 (the thigh at its mean angle,
/// whatever the amplitude, and the crank at its phase): for a cycle that [`CycleParams::build`]
/// accepts, [`simulate_into`] fails there exactly when this is false (the same input, sin/cos
/// ω·0 being exactly (0, 1)). Most settings whose
/// loop fails, fail there: a caller that needs only whether the cycle closes rejects them
/// without simulating.
pub fn closes_at_start(link: &Linkage, cycle: &Cycle) -> bool {
    let (_, input) = point_input(
        link,
        cycle,
        cycle.time(0),
        (0.0, 1.0),
        unit(link.crank_phase),
    );
    closes_at(link, &input)
}

/// Points whose loops [`simulate_into`] closes together.
const BATCH: usize = 4;

/// Points between exact evaluations of sin/cos ωt in [`simulate_into`].
const RE_ANCHOR: usize = 16;

/// Simulates the N + 1 sample points of the cycle.
pub fn simulate(link: &Linkage, cycle: &Cycle) -> Result<Vec<Sample>> {
    let mut out = Vec::new();
    simulate_into(link, cycle, &mut out)?;
    Ok(out)
}

/// Minimum and maximum of the three clinical joint angles [rad], index with HIP, KNEE, ANKLE.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranges {
    /// Smallest angle of each joint [rad].
    pub min: [f64; 3],
    /// Largest angle of each joint [rad].
    pub max: [f64; 3],
}

impl Ranges {
    fn empty() -> Ranges {
        Ranges {
            min: [f64::INFINITY; 3],
            max: [f64::NEG_INFINITY; 3],
        }
    }

    fn include(&mut self, j: &JointMotion) {
        for i in 0..3 {
            self.min[i] = self.min[i].min(j.angle[i]);
            self.max[i] = self.max[i].max(j.angle[i]);
        }
    }
}

/// The ranges as sampled at the N + 1 points (the article's reporting convention).
pub fn sampled_ranges(samples: &[Sample]) -> Ranges {
    sampled_extremes(samples).ranges
}

/// Joint ranges with the times at which each extreme is reached: what a derivative of a range
/// in the setting needs (envelope theorem: an extreme moves with the setting as the angle does
/// at that fixed time, to first order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extremes {
    /// The ranges [rad].
    pub ranges: Ranges,
    /// Time of each joint's smallest angle [s].
    pub t_min: [f64; 3],
    /// Time of each joint's largest angle [s].
    pub t_max: [f64; 3],
}

/// [`sampled_ranges`] with the sample time of each extreme (the first sample reaching it).
pub fn sampled_extremes(samples: &[Sample]) -> Extremes {
    let mut e = Extremes {
        ranges: Ranges::empty(),
        t_min: [0.0; 3],
        t_max: [0.0; 3],
    };
    for s in samples {
        for i in 0..3 {
            let a = s.joints.angle[i];
            if a < e.ranges.min[i] {
                (e.ranges.min[i], e.t_min[i]) = (a, s.t_s);
            }
            if a > e.ranges.max[i] {
                (e.ranges.max[i], e.t_max[i]) = (a, s.t_s);
            }
        }
    }
    e
}

/// The continuous extremes from a cycle's samples: every local extreme of each joint angle
/// among the samples (the rate changes sign next to it) is refined to the root of the
/// analytic rate by safeguarded Newton steps (the analytic acceleration is the rate's
/// derivative) within its two neighbouring intervals. Cheaper than [`continuous_ranges`]
/// (no fine grid), and never narrower than [`sampled_ranges`].
pub fn refined_ranges(link: &Linkage, cycle: &Cycle, samples: &[Sample]) -> Ranges {
    refined_extremes(link, cycle, samples).ranges
}

/// [`refined_ranges`] with the time of each extreme.
pub fn refined_extremes(link: &Linkage, cycle: &Cycle, samples: &[Sample]) -> Extremes {
    let mut e = sampled_extremes(samples);
    let n = samples.len();
    if n < 3 {
        return e;
    }
    // the cycle is periodic: the last point is the first (indices wrapped by a comparison,
    // cheaper than `%`'s division)
    let wrapped = |i: usize| if i >= n - 1 { i - (n - 1) } else { i };
    for j in 0..3 {
        for k in 0..n {
            let (prev, here, next) = (
                &samples[wrapped(k + n - 2)],
                &samples[k],
                &samples[wrapped(k + 1)],
            );
            let a = here.joints.angle[j];
            let is_max = a >= prev.joints.angle[j] && a >= next.joints.angle[j];
            let is_min = a <= prev.joints.angle[j] && a <= next.joints.angle[j];
            if !(is_max || is_min) {
                continue;
            }
            let (lo, hi) = (
                here.t_s - cycle.period_s / (n - 1) as f64,
                here.t_s + cycle.period_s / (n - 1) as f64,
            );
            let ends = (prev.joints.rate[j], next.joints.rate[j]);
            if let Some((t, angle)) = extreme_near(link, cycle, j, here, (lo, hi), ends) {
                if angle < e.ranges.min[j] {
                    (e.ranges.min[j], e.t_min[j]) = (angle, t);
                }
                if angle > e.ranges.max[j] {
                    (e.ranges.max[j], e.t_max[j]) = (angle, t);
                }
            }
        }
    }
    e
}

/// Joint `j`'s (time, angle) where its rate vanishes near `t0` within `(lo, hi)`, by Newton
/// steps on the rate (bisection when a step leaves the bracket), given the rate at `lo` and at
/// `hi` (the neighbouring samples'); `None` if the loop does not close.
fn extreme_near(
    link: &Linkage,
    cycle: &Cycle,
    j: usize,
    start: &Sample,
    (mut lo, mut hi): (f64, f64),
    (rate_lo, rate_hi): (f64, f64),
) -> Option<(f64, f64)> {
    let at = |t: f64| sample_at(link, cycle, t).ok();
    if rate_lo.signum() == rate_hi.signum() {
        return None;
    }
    let rising = rate_lo < 0.0;
    let mut t = start.t_s;
    let mut best = *start;
    for _ in 0..40 {
        let rate = best.joints.rate[j];
        if rate.abs() < 1e-13 || hi - lo < 1e-12 * cycle.period_s {
            break;
        }
        // keep the bracket: the rate goes from one sign at lo to the other at hi
        if (rate < 0.0) == rising {
            lo = t;
        } else {
            hi = t;
        }
        let newton = t - rate / best.joints.acc[j];
        t = if newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        best = at(t)?;
    }
    Some((t, best.joints.angle[j]))
}

/// Points of the grid that brackets the true extremes before they are refined.
const EXTREMA_GRID: usize = 720;

/// The true (continuous) extremes over the cycle: each sign change of a joint's rate on a
/// fine grid is refined by bisection to 1e-12 of the period.
pub fn continuous_ranges(link: &Linkage, cycle: &Cycle) -> Result<Ranges> {
    let at = |t: f64| sample_at(link, cycle, t).map_err(|l| closure_failure(link, cycle, t, l));
    let dt = cycle.period_s / EXTREMA_GRID as f64;
    let mut r = Ranges::empty();
    let mut prev = at(0.0)?;
    r.include(&prev.joints);
    for k in 1..=EXTREMA_GRID {
        let next = at(k as f64 * dt)?;
        r.include(&next.joints);
        for j in 0..3 {
            let (r0, r1) = (prev.joints.rate[j], next.joints.rate[j]);
            if r0 == 0.0 || r0.signum() == r1.signum() {
                continue;
            }
            let (mut lo, mut hi) = (prev.t_s, next.t_s);
            while hi - lo > 1e-12 * cycle.period_s {
                let mid = 0.5 * (lo + hi);
                if at(mid)?.joints.rate[j].signum() == r0.signum() {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let a = at(0.5 * (lo + hi))?.joints.angle[j];
            r.min[j] = r.min[j].min(a);
            r.max[j] = r.max[j].max(a);
        }
        prev = next;
    }
    Ok(r)
}

/// The interval of man-machine distances within `travel` [m] over which the whole cycle closes,
/// scanned at 1 mm (and sampled at the cycle's points). `None` when no distance closes.
pub fn closing_distances(link: &Linkage, cycle: &Cycle, travel: (f64, f64)) -> Option<(f64, f64)> {
    let steps = ((travel.1 - travel.0) * 1000.0).round().max(1.0) as usize;
    let closes = |d: f64| {
        let l = Linkage {
            crank_axis: nalgebra::Vector2::new(d, link.crank_axis.y),
            ..*link
        };
        (0..=cycle.steps.max(50)).all(|k| {
            let t = cycle.period_s * k as f64 / cycle.steps.max(50) as f64;
            let input = cycle.input(&l, t);
            close_loop(&l, input.thigh[0], input.crank[0]).is_ok()
        })
    };
    let ok: Vec<f64> = (0..=steps)
        .map(|i| travel.0 + (travel.1 - travel.0) * i as f64 / steps as f64)
        .filter(|&d| closes(d))
        .collect();
    Some((*ok.first()?, *ok.last()?))
}

/// Adds to a closure failure the man-machine distances within `travel` [m] that would close
/// the whole cycle; other errors pass unchanged.
pub fn with_closing_distances(
    err: ModelError,
    link: &Linkage,
    cycle: &Cycle,
    travel: (f64, f64),
) -> ModelError {
    match err {
        ModelError::Closure(mut f) => {
            f.closing_distances_mm =
                closing_distances(link, cycle, travel).map(|(a, b)| (a * 1000.0, b * 1000.0));
            f.searched = true;
            ModelError::Closure(f)
        }
        other => other,
    }
}

/// [`simulate`], but a closure failure also names the distances in `travel` [m] that would close.
pub fn simulate_checked(link: &Linkage, cycle: &Cycle, travel: (f64, f64)) -> Result<Vec<Sample>> {
    simulate(link, cycle).map_err(|e| with_closing_distances(e, link, cycle, travel))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_simulated_cycle_is_its_points_evaluated_one_by_one() {
        // simulate_into closes four loops at a time; sample_at one: the same cycle to a few
        // ulps (wide's atan2 is within 2 ulp of std's)
        for (n, d) in [(5.0, 560.0), (10.0, 582.0), (20.0, 620.0)] {
            let device = crate::DeviceParams {
                distance_mm: d,
                ..crate::DeviceParams::default()
            }
            .build()
            .unwrap();
            let link = Linkage::new(&crate::Subject::reference(), &device);
            let cycle = CycleParams {
                n_deg: n,
                samples: 203,
                ..CycleParams::default()
            }
            .build()
            .unwrap();
            for s in simulate(&link, &cycle).unwrap() {
                let one = sample_at(&link, &cycle, s.t_s).unwrap();
                for j in 0..3 {
                    let tol = |x: f64| 1e-14 * x.abs().max(1.0);
                    assert!((s.joints.angle[j] - one.joints.angle[j]).abs() <= 4e-15);
                    assert!(
                        (s.joints.rate[j] - one.joints.rate[j]).abs() <= tol(one.joints.rate[j])
                    );
                    assert!((s.joints.acc[j] - one.joints.acc[j]).abs() <= tol(one.joints.acc[j]));
                }
            }
        }
    }
    use crate::device::{CrankDirection, Device};
    use crate::kinematics::{HIP, KNEE};
    use crate::subject::Subject;

    #[test]
    fn a_cycle_fails_at_its_start_exactly_where_closes_at_start_says() {
        // over distances, crank heights, phases and both directions, and amplitudes (the start
        // is the same for every one): simulate_into fails at t = 0 exactly where the check
        // says the start does not close
        let mut seen = [0; 2];
        for phase_deg in [0.0_f64, 37.0, 180.0, 291.5] {
            for direction in [CrankDirection::Ccw, CrankDirection::Cw] {
                for height_mm in [0.0, 150.0, 420.0] {
                    for d_mm in (150..=1250).step_by(7) {
                        let device = Device {
                            distance_m: d_mm as f64 / 1000.0,
                            crank_height_m: height_mm / 1000.0,
                            crank_phase_rad: phase_deg.to_radians(),
                            direction,
                            ..Device::reference()
                        };
                        let link = Linkage::new(&Subject::reference(), &device);
                        // (2 steps: the first point on close_loops' scalar path)
                        for (n_deg, samples) in [(1.0, 10), (7.0, 50), (20.0, 101), (3.0, 2)] {
                            let cycle = CycleParams {
                                n_deg,
                                samples,
                                ..CycleParams::default()
                            }
                            .build()
                            .unwrap();
                            let fails_at_start = matches!(
                                simulate(&link, &cycle),
                                Err(ModelError::Closure(f)) if f.t_s == 0.0
                            );
                            let closes = closes_at_start(&link, &cycle);
                            assert_eq!(closes, !fails_at_start, "{d_mm} mm, {phase_deg} deg");
                            seen[usize::from(closes)] += 1;
                        }
                    }
                }
            }
        }
        assert!(seen[0] > 100 && seen[1] > 100, "{seen:?}");
    }

    #[test]
    fn fifty_steps_give_51_points_and_the_article_hip_range() {
        let link = Linkage::new(&Subject::reference(), &Device::reference());
        let cycle = CycleParams::default().build().unwrap();
        let s = simulate(&link, &cycle).unwrap();
        assert_eq!(s.len(), 51);
        let r = sampled_ranges(&s);
        assert!((r.min[HIP].to_degrees() - 80.02).abs() < 0.005);
        assert!((r.max[HIP].to_degrees() - 99.98).abs() < 0.005);
        let c = continuous_ranges(&link, &cycle).unwrap();
        assert!((c.min[HIP].to_degrees() - 80.0).abs() < 1e-9);
        assert!((c.max[HIP].to_degrees() - 100.0).abs() < 1e-9);
        assert!(c.min[KNEE] <= r.min[KNEE] && c.max[KNEE] >= r.max[KNEE]);
    }

    #[test]
    fn refined_ranges_equal_the_continuous_ones() {
        let link = Linkage::new(&Subject::reference(), &Device::reference());
        for (n, samples) in [(10.0, 50), (7.0, 200), (3.0, 200), (5.5, 37)] {
            let cycle = CycleParams {
                n_deg: n,
                samples,
                ..CycleParams::default()
            }
            .build()
            .unwrap();
            let s = simulate(&link, &cycle).unwrap();
            let refined = refined_ranges(&link, &cycle, &s);
            let exact = continuous_ranges(&link, &cycle).unwrap();
            for j in 0..3 {
                for (a, b) in [
                    (refined.min[j], exact.min[j]),
                    (refined.max[j], exact.max[j]),
                ] {
                    assert!((a - b).abs() < 1e-10, "n = {n}, joint {j}: {a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn bad_cycle_parameters_are_refused() {
        let p = CycleParams::default();
        let e = CycleParams { n_deg: 0.0, ..p }.build().unwrap_err();
        assert_eq!(
            e.to_string(),
            "n = 0 is not allowed: must be a finite number in (0, 45] deg"
        );
        let e = CycleParams {
            period_s: f64::INFINITY,
            ..p
        }
        .validate()
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "period_s = inf is not allowed: must be a finite number in [0.5, 600] s"
        );
        let e = CycleParams { samples: 0, ..p }.build().unwrap_err();
        assert_eq!(
            e.to_string(),
            "samples = 0 is not allowed: must be a whole number in [1, 1000000]"
        );
    }
}
