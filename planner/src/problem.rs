//! The planning problem of DESIGN.md §6 at one setting x = (n [deg], d [mm]).
//!
//! Objective, a sum of squares F(x) = Σ rᵢ(x)²:
//! - r₀ = √w_hip · e_hip(x), r₁ = √w_knee · e_knee(x): predicted errors [%] (weights by focus);
//! - r₂ = √w_rom · (2n − target hip ROM), r₃ = √w_rom · (knee ROM(x) − target) when a knee
//!   target is given [deg], w_rom = 0.25 (a 2° shortfall costs as much as 1 point of error);
//! - r₄ = √ρ (n − 7°)/1°, r₅ = √ρ (d − d_ref)/50 mm: a small pull (ρ = 0.01) towards the
//!   reference setting (the article's accepted n = 7 on the calibrated device);
//! - r₆ = √w_rom · max(0, ankle arc − 70°): an ankle arc beyond the normal 70° (AAOS) costs
//!   like a ROM shortfall, so that of two settings the one kinder to the ankle wins.
//!
//! Constraints g(x) ≤ 0 from a simulation of the patient's cycle (100 steps, finer near the
//! ankle's singular poses; peaks, joint ranges and the closure margin refined between the
//! samples): the smoothness limits, the ankle's distance from its singular poses, the closure
//! margin, the knee's and the ankle's ROM limits. Bounds n_min ≤ n ≤ n_max ≤ 7 and the seat
//! travel are kept apart.
//!
//! Every constraint and every residual but the predicted errors and the pull is an extreme
//! over the cycle, E(x) = max_t f(t, x) (a minimum: the margins, the ranges' low ends). Away
//! from ties, ∂E/∂x = ∂f/∂x (t*, x) at the fixed extremiser t* (the envelope theorem, Danskin
//! 1967): the time's own motion enters only at second order. So an evaluation keeps each
//! extreme's time ([`ExtremeTimes`]) and [`Problem::evaluate_at_times`] gives every quantity
//! of a nearby setting at those times, a handful of instants instead of a cycle: what the
//! SQP's linearisation differences.

use rehabplan_fits::{Feature, Joint, PatientFeatures, Prediction};
use rehabplan_model::cycle::{
    closes_at_start, refined_extremes, sample_at, sampled_extremes, simulate_into, Ranges,
};
use rehabplan_model::dynamics::DynamicModel;
use rehabplan_model::kinematics::{Linkage, ANKLE, KNEE};
use rehabplan_model::smoothness::{
    analyse_into, analyse_refining_into, analyse_sampled_into, analyse_sampled_simulated,
    peaks_at_times, CycleAnalysis, PeakQuantity, Peaks, Refine, CLINICAL_N_CAP_DEG,
};
use rehabplan_model::{Cycle, CycleParams};

use crate::bounds::Bounds;
use crate::check::{BOUND_TOL, FEASIBILITY_TOL};
use crate::closure_margin;
use crate::limit::{Limit, Sense};
use crate::request::PlanRequest;

/// Steps of the simulated cycle a full evaluation refines its extremes between (0.05 s at
/// T = 5 s), where the ankle keeps [`RESOLVED_MARGIN_DEG`] from its singular poses
/// ([`steps_resolving`] finer ones nearer).
pub const PLAN_SAMPLES: usize = 100;
/// The singularity margin [deg] down to which [`PLAN_SAMPLES`] steps are taken; each halving
/// of the margin below it doubles the steps, up to [`MAX_PLAN_SAMPLES`]. Nearer its singular
/// poses the ankle's jerks, the torques and their rates peak in humps narrower than a step,
/// which the refinement misses between two samples, and the humps narrow with the margin.
/// Measured against 4,000–16,000 steps (the benches' `cycle_resolution`, and a review that
/// bisected settings onto the thresholds): 100 steps missed the crank's torque rate by up to
/// 0.7 % at margins of 10.1–10.6° and by up to 30 % at 5–10°, and no miss was found above
/// 10.6°; 400 steps missed at 2.5°, 800 at 1.26°. So each step count is kept to margins twice
/// the largest at which it was seen to miss.
pub const RESOLVED_MARGIN_DEG: f64 = 20.0;
/// The finest cycle a full evaluation takes: margins down to 0.08° (nearer, only a
/// singularity-margin limit below the default 10° lets a plan go, and its peaks may be
/// under-resolved).
pub const MAX_PLAN_SAMPLES: usize = 256 * PLAN_SAMPLES;
/// How near its limit (a fraction of it) a peak is refined in [`Problem::evaluate_near_limits`]:
/// a peak further inside cannot break its limit, and this far from it the SQP's step, which
/// the peaks' linearisation predicts, is unlikely to reach it.
pub const NEAR_LIMIT: f64 = 0.05;
/// Steps of the cycle a coarse evaluation samples (sampled peaks and ranges only).
pub const COARSE_SAMPLES: usize = 50;
/// Steps of the cycle the seeding scan ranks settings by, and a screen rejects them by before
/// a coarse evaluation does.
pub const SCREEN_SAMPLES: usize = 10;
// the coarse samples are a subset of the full ones, and the screen's of the coarse ones, so
// a coarse check errs only towards feasible, and a screen's more so (tested below)
const _: () = assert!(PLAN_SAMPLES % COARSE_SAMPLES == 0 && COARSE_SAMPLES % SCREEN_SAMPLES == 0);
/// Weight of the squared ROM shortfalls [1/deg²].
pub const ROM_WEIGHT: f64 = 0.25;
/// Weight of the pull towards the reference setting.
pub const REGULARISER: f64 = 0.01;
/// Scale of the pull in d [mm].
pub const REGULARISER_D_MM: f64 = 50.0;
/// Index of the knee ROM residual r₃ (0 without a knee target).
pub const KNEE_ROM_RESIDUAL: usize = 3;
/// Number of residuals of the objective.
pub const RESIDUALS: usize = 7;
/// The normal ankle arc (AAOS: dorsiflexion 20° + plantarflexion 50°) [deg]; beyond it costs.
pub const NORMAL_ANKLE_ARC_DEG: f64 = 70.0;

/// One constraint at one setting: `value` against the limit's `bound`, in the limit's sense.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Constraint {
    /// Which limit.
    pub limit: Limit,
    /// The value at the setting (NaN where the loop does not close).
    pub value: f64,
    /// The limit's value in this request.
    pub bound: f64,
}

impl Constraint {
    /// g = value − bound (at most) or bound − value (at least); g ≤ 0 holds the limit.
    pub fn g(&self) -> f64 {
        match self.limit.sense() {
            Sense::AtMost => self.value - self.bound,
            Sense::AtLeast => self.bound - self.value,
        }
    }

    /// Scale that makes g dimensionless for the merit function and the QP rows.
    pub fn scale(&self) -> f64 {
        self.bound.abs().max(1.0)
    }
}

/// Everything the planner knows about one setting.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// (n [deg], d [mm]).
    pub x: [f64; 2],
    /// Objective residuals; F = Σ r².
    pub residuals: [f64; RESIDUALS],
    /// Predicted hip and knee errors.
    pub predicted: [Prediction; 2],
    /// Constraints, in a fixed order for a request; empty values (NaN) if the loop does not close.
    pub constraints: Vec<Constraint>,
    /// Sampled joint ranges (None if the loop does not close).
    pub ranges: Option<Ranges>,
    /// Peaks (None if the loop does not close).
    pub peaks: Option<Peaks>,
    /// When each extreme is reached (None if the loop does not close, or for an evaluation at
    /// given times).
    pub times: Option<ExtremeTimes>,
    /// Whether every figure is its continuous extreme ([`Problem::evaluate`]'s): an
    /// evaluation fit to be shown. Every other kind is for the planner's decisions only.
    pub complete: bool,
}

/// The times [s] in the cycle at which an evaluation's extremes are reached.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExtremeTimes {
    /// Of each peak, by [`PeakQuantity::index`].
    pub peaks: [f64; PeakQuantity::COUNT],
    /// Of each joint's smallest angle (hip, knee, ankle).
    pub range_min: [f64; 3],
    /// Of each joint's largest angle (hip, knee, ankle).
    pub range_max: [f64; 3],
    /// Of the smallest closure margin (in a full evaluation refined between the samples).
    pub closure: f64,
}

impl Evaluation {
    /// F(x) = Σ rᵢ².
    pub fn objective(&self) -> f64 {
        self.residuals.iter().map(|r| r * r).sum()
    }

    /// Whether the whole cycle closes.
    pub fn closes(&self) -> bool {
        self.ranges.is_some()
    }

    /// Σ max(0, gⱼ)/scaleⱼ: the scaled total violation.
    pub fn violation(&self) -> f64 {
        self.constraints
            .iter()
            .map(|c| (c.g() / c.scale()).max(0.0))
            .sum::<f64>()
    }
}

/// Whether a sampled evaluation's scratch already holds its cycle's samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Simulated {
    Already,
    Not,
}

/// How an evaluation takes its cycle's extremes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Resolution {
    /// At this many steps, refined between them: every peak (a full evaluation), or only
    /// those near their limits.
    Refined(usize, Refining),
    /// At this many steps, sampled only, on the scratch's samples where they are `Already`
    /// this cycle's.
    Sampled(usize, Simulated),
}

/// Which peaks a refined evaluation refines between the samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Refining {
    Every,
    NearLimits,
}

/// The planning problem for one request: immutable, shared across threads.
#[derive(Debug, Clone)]
pub struct Problem<'a> {
    /// The request.
    pub req: &'a PlanRequest,
    /// Weights (hip, knee) of the squared predicted errors.
    pub weights: (f64, f64),
    /// The reference setting's distance: the request's device's [mm].
    pub reference_distance_mm: f64,
    /// The peaks [`Problem::evaluate_near_limits`] refines.
    near_limits: Refine,
}

impl<'a> Problem<'a> {
    /// The problem of `req`.
    pub fn new(req: &'a PlanRequest) -> Problem<'a> {
        Problem {
            req,
            weights: req.params.focus.weights(),
            reference_distance_mm: req.params.device.distance_mm,
            // (the singularity margin in every case: it decides how finely to sample)
            near_limits: Refine::near(&req.smoothness, NEAR_LIMIT)
                .and(PeakQuantity::SingularityMargin),
        }
    }

    /// The predicted errors at a setting.
    pub fn predict(&self, x: [f64; 2]) -> [Prediction; 2] {
        let f = self.features(x);
        let m = &self.req.params.model;
        [m.predict(Joint::Hip, &f), m.predict(Joint::Knee, &f)]
    }

    /// The patient's features at a setting.
    fn features(&self, x: [f64; 2]) -> PatientFeatures {
        let s = &self.req.subject;
        PatientFeatures {
            height_cm: s.height_m * 100.0,
            weight_kg: s.weight_kg,
            n: x[0],
            distance_mm: x[1],
        }
    }

    /// Whether the n and d effects of `joint` came from the data or from the prior.
    pub fn effect_sources(&self, joint: Joint) -> [(Feature, rehabplan_fits::EffectSource); 2] {
        let m = &self.req.params.model;
        [Feature::N, Feature::DistanceMm].map(|f| (f, m.effect_source(joint, f)))
    }

    fn cycle(&self, n: f64, samples: usize) -> Option<Cycle> {
        CycleParams {
            n_deg: n,
            period_s: self.req.params.period_s,
            samples,
        }
        .build()
        .ok()
    }

    /// Evaluates the objective and every constraint at x, reusing `scratch`: the cycle at
    /// [`PLAN_SAMPLES`] steps, or where the ankle comes within [`RESOLVED_MARGIN_DEG`] of its
    /// singular poses at [`steps_resolving`] its margin; peaks, ranges and the closure margin
    /// refined between the samples.
    pub fn evaluate(&self, x: [f64; 2], scratch: &mut CycleAnalysis) -> Evaluation {
        self.evaluate_refined(x, scratch, Refining::Every)
    }

    /// [`Problem::evaluate`] for the planner's decisions (the full evaluation the solver, the
    /// dial and the explanations mean), at a fraction of its cost: a peak is refined only
    /// where it may come within [`NEAR_LIMIT`] of its limit, elsewhere it is the sampled one
    /// (at most the continuous peak, which the candidates' bounds keep further inside the
    /// limit; the refinement trusts them as much when it skips a candidate). So every limit
    /// holds or breaks as in [`Problem::evaluate`], with the same objective, and the limits
    /// near their bounds have the same values; not `complete`, except at the finest cycle
    /// ([`MAX_PLAN_SAMPLES`]), where every peak is refined.
    pub fn evaluate_near_limits(&self, x: [f64; 2], scratch: &mut CycleAnalysis) -> Evaluation {
        self.evaluate_refined(x, scratch, Refining::NearLimits)
    }

    fn evaluate_refined(
        &self,
        x: [f64; 2],
        scratch: &mut CycleAnalysis,
        peaks: Refining,
    ) -> Evaluation {
        let e = self.evaluate_at(x, scratch, Resolution::Refined(PLAN_SAMPLES, peaks));
        let steps = match e.peaks.map(|p| steps_resolving(p.singularity_margin_deg)) {
            Some(steps) if steps > PLAN_SAMPLES => steps,
            _ => return e,
        };
        // at the finest cycle the humps near the singular pose may still be narrower than a
        // step, and the candidates' bounds no bound of them (a review found peaks 20-70 %
        // above their bounds at margins below 0.03°): every peak is refined there
        let peaks = if steps == MAX_PLAN_SAMPLES {
            Refining::Every
        } else {
            peaks
        };
        self.evaluate_at(x, scratch, Resolution::Refined(steps, peaks))
    }

    /// A cheap approximation of [`Problem::evaluate`]: the cycle at [`COARSE_SAMPLES`] steps,
    /// sampled peaks and ranges (never above the refined ones), which tightens the dial's
    /// ranking of its candidates and checks what a screen let pass. A setting it ranks is
    /// evaluated in full before anything is concluded.
    pub fn evaluate_coarse(&self, x: [f64; 2], scratch: &mut CycleAnalysis) -> Evaluation {
        self.evaluate_at(
            x,
            scratch,
            Resolution::Sampled(COARSE_SAMPLES, Simulated::Not),
        )
    }

    /// The cheapest approximation, of the same kind as [`Problem::evaluate_coarse`] at
    /// [`SCREEN_SAMPLES`] steps: what the seeding scan ranks its starts by and the screens
    /// reject settings by. Never above the coarse evaluation's constraints.
    pub fn evaluate_screen(&self, x: [f64; 2], scratch: &mut CycleAnalysis) -> Evaluation {
        self.evaluate_at(
            x,
            scratch,
            Resolution::Sampled(SCREEN_SAMPLES, Simulated::Not),
        )
    }

    /// The objective's residuals that need no cycle: the predicted mean errors and the terms
    /// of F in x alone, the knee ROM and ankle arc terms 0 (their bits [`Problem::evaluate`]'s).
    /// Their sum of squares is a lower bound of F for ranking settings before any is
    /// simulated, never a result.
    pub fn cycle_free_residuals(&self, x: [f64; 2]) -> [f64; RESIDUALS] {
        let f = self.features(x);
        let m = &self.req.params.model;
        let means = [Joint::Hip, Joint::Knee].map(|j| m.predict_mean(j, &f));
        self.residuals(x, means, None)
    }

    /// Whether a setting may be feasible, at a fraction of a coarse evaluation's cost: `false`
    /// only where the coarse evaluation is infeasible too (the screen's [`SCREEN_SAMPLES`] are
    /// a subset of its samples, and it passes rounding's hair more), so a screen in front of a
    /// coarse check changes no answer.
    pub fn may_be_feasible(
        &self,
        x: [f64; 2],
        bounds: &Bounds,
        scratch: &mut CycleAnalysis,
    ) -> bool {
        self.screen(x, bounds, scratch).is_some()
    }

    /// The screen's evaluation ([`Problem::evaluate_screen`]) of a setting that
    /// [`Problem::may_be_feasible`]; `None` where it surely is not.
    pub fn screen(
        &self,
        x: [f64; 2],
        bounds: &Bounds,
        scratch: &mut CycleAnalysis,
    ) -> Option<Evaluation> {
        if !self.kinematic_limits_may_hold(x, scratch) {
            return None;
        }
        // (the kinematic check simulated the screen's cycle into the scratch: not again)
        let e = self.evaluate_at(
            x,
            scratch,
            Resolution::Sampled(SCREEN_SAMPLES, Simulated::Already),
        );
        (e.closes()
            && e.constraints.iter().all(may_hold)
            && bounds.excesses(x).iter().all(|(_, v)| *v <= BOUND_TOL))
        .then_some(e)
    }

    /// Whether the loop closes at the screen's samples and the limits that need only the
    /// kinematics — the closure margin and the knee's and the ankle's ranges — hold there, as
    /// [`Problem::evaluate_screen`] would find them (the same simulation): most settings a
    /// screen refuses are refused before their dynamics and peaks.
    fn kinematic_limits_may_hold(&self, x: [f64; 2], scratch: &mut CycleAnalysis) -> bool {
        self.simulate_screen(x, scratch)
            .is_some_and(|(ranges, margin)| {
                self.kinematic_constraints(Some(ranges), margin)
                    .iter()
                    .flatten()
                    .all(may_hold)
            })
    }

    /// The screen's cycle at x simulated into `scratch`, with its sampled ranges and closure
    /// margin [mm]; `None` where the loop does not close at its samples.
    fn simulate_screen(&self, x: [f64; 2], scratch: &mut CycleAnalysis) -> Option<(Ranges, f64)> {
        let device = self.req.device.at_distance(x[1] / 1000.0);
        let link = Linkage::new(&self.req.subject, &device);
        let cycle = self.cycle(x[0], SCREEN_SAMPLES)?;
        // (most settings whose loop fails, fail at the start: then nothing is simulated)
        if !closes_at_start(&link, &cycle) {
            return None;
        }
        simulate_into(&link, &cycle, &mut scratch.samples).ok()?;
        let ranges = sampled_extremes(&scratch.samples).ranges;
        Some((ranges, closure_margin::sampled(&link, &scratch.samples).0))
    }

    /// [`Problem::evaluate_screen`] without the dynamics: its objective, ranges and the limits
    /// that need only the kinematics (the same simulation, so the same values), the peaks'
    /// unknown (NaN); `None` where the loop does not close at the screen's samples. The
    /// screen's cycle is left in `scratch`.
    pub fn screen_kinematics(
        &self,
        x: [f64; 2],
        scratch: &mut CycleAnalysis,
    ) -> Option<Evaluation> {
        let (ranges, margin) = self.simulate_screen(x, scratch)?;
        Some(self.assemble(x, Some(ranges), None, margin))
    }

    /// The evaluation at one resolution of the cycle.
    fn evaluate_at(
        &self,
        x: [f64; 2],
        scratch: &mut CycleAnalysis,
        resolution: Resolution,
    ) -> Evaluation {
        let (samples, refining, simulated) = match resolution {
            Resolution::Refined(steps, refining) => (steps, Some(refining), Simulated::Not),
            Resolution::Sampled(steps, simulated) => (steps, None, simulated),
        };
        let full = refining.is_some();
        let device = self.req.device.at_distance(x[1] / 1000.0);
        let model = DynamicModel::new(&self.req.subject, &device);
        let cycle = self.cycle(x[0], samples);
        let analysed = cycle.as_ref().is_some_and(|c| {
            match (refining, simulated) {
                (Some(Refining::Every), _) => analyse_into(&model, c, scratch),
                (Some(Refining::NearLimits), _) => {
                    analyse_refining_into(&model, c, &self.near_limits, scratch)
                }
                (None, Simulated::Already) => analyse_sampled_simulated(&model, c, scratch),
                (None, Simulated::Not) => analyse_sampled_into(&model, c, scratch),
            }
            .is_ok()
        });
        let extremes = match (&cycle, analysed) {
            (Some(c), true) if full => Some(refined_extremes(&model.link, c, &scratch.samples)),
            (Some(_), true) => Some(sampled_extremes(&scratch.samples)),
            _ => None,
        };
        let peaks = analysed.then_some(scratch.peaks);
        // (the limits' continuous extreme in full, as the peaks'; the samples' otherwise)
        let margin = cycle.as_ref().map(|c| match (full, analysed) {
            (true, true) => closure_margin::refined(&model.link, c, Some(&scratch.samples)),
            (true, false) => closure_margin::refined(&model.link, c, None),
            (false, true) => closure_margin::sampled(&model.link, &scratch.samples),
            (false, false) => closure_margin::sampled_from_inputs(&model.link, c),
        });
        let times = match (extremes, margin) {
            (Some(e), Some((_, t))) => Some(ExtremeTimes {
                peaks: scratch.peak_times,
                range_min: e.t_min,
                range_max: e.t_max,
                closure: t,
            }),
            _ => None,
        };
        let mut e = self.assemble(
            x,
            extremes.map(|e| e.ranges),
            peaks,
            margin.map_or(f64::NAN, |m| m.0),
        );
        e.times = times;
        e.complete = refining == Some(Refining::Every);
        e
    }

    /// Every quantity of [`Problem::evaluate`] at x, each extreme taken at the time `times`
    /// gives (another setting's extremes): at most the true extremes, and equal to them to
    /// second order in the distance between the settings (see the module doc). For
    /// differentiating, never for a result. Does not close where the loop fails to close at
    /// one of the times; `times` is None in the result.
    pub fn evaluate_at_times(&self, x: [f64; 2], times: &ExtremeTimes) -> Evaluation {
        let device = self.req.device.at_distance(x[1] / 1000.0);
        let model = DynamicModel::new(&self.req.subject, &device);
        let cycle = self.cycle(x[0], PLAN_SAMPLES);
        let limits = &self.req.smoothness;
        let (ranges, peaks, margin) = match &cycle {
            Some(c) => {
                let peaks = peaks_at_times(&model, c, &times.peaks, |q| limits.get(q).is_some());
                let angle =
                    |t: f64, j: usize| sample_at(&model.link, c, t).map(|s| s.joints.angle[j]);
                let mut ranges = Some(Ranges {
                    min: [0.0; 3],
                    max: [0.0; 3],
                });
                for j in 0..3 {
                    match (angle(times.range_min[j], j), angle(times.range_max[j], j)) {
                        (Ok(lo), Ok(hi)) => {
                            if let Some(r) = ranges.as_mut() {
                                (r.min[j], r.max[j]) = (lo, hi);
                            }
                        }
                        _ => ranges = None,
                    }
                }
                let peaks = peaks.ok();
                let ranges = ranges.filter(|_| peaks.is_some());
                (
                    ranges,
                    peaks.filter(|_| ranges.is_some()),
                    closure_margin::at_time(&model.link, c, times.closure),
                )
            }
            None => (None, None, f64::NAN),
        };
        self.assemble(x, ranges, peaks, margin)
    }

    /// The evaluation at x from the cycle's measures: its joint ranges and peaks (None where
    /// the loop does not close) and its closure margin [mm].
    fn assemble(
        &self,
        x: [f64; 2],
        ranges: Option<Ranges>,
        peaks: Option<Peaks>,
        closure_margin_mm: f64,
    ) -> Evaluation {
        let predicted = self.predict(x);
        let residuals = self.residuals(x, [predicted[0].mean_pct, predicted[1].mean_pct], ranges);

        let nan = f64::NAN;
        let values = peaks.map(|p| p.to_array());
        // the smoothness limits, then at most four more
        let mut constraints = Vec::with_capacity(PeakQuantity::COUNT + 4);
        for q in PeakQuantity::all() {
            if let Some(bound) = self.req.smoothness.get(q) {
                constraints.push(Constraint {
                    limit: Limit::Peak(q),
                    value: values.map_or(nan, |v| v[q.index()]),
                    bound,
                });
            }
        }
        constraints.extend(
            self.kinematic_constraints(ranges, closure_margin_mm)
                .into_iter()
                .flatten(),
        );
        Evaluation {
            x,
            residuals,
            predicted,
            constraints,
            ranges,
            peaks,
            times: None,
            complete: false,
        }
    }

    /// The objective's residuals at x of the predicted mean errors (hip, knee) [%] and the
    /// cycle's ranges (without, the knee ROM and ankle arc terms are 0).
    fn residuals(
        &self,
        x: [f64; 2],
        mean_errors_pct: [f64; 2],
        ranges: Option<Ranges>,
    ) -> [f64; RESIDUALS] {
        let p = &self.req.params;
        let (wh, wk) = self.weights;
        let knee_rom = ranges.map(|r| (r.max[KNEE] - r.min[KNEE]).to_degrees());
        let ankle_arc = ranges.map_or(0.0, |r| (r.max[ANKLE] - r.min[ANKLE]).to_degrees());
        let knee_term = match (p.target_knee_rom_deg, knee_rom) {
            (Some(t), Some(rom)) => ROM_WEIGHT.sqrt() * (rom - t),
            _ => 0.0,
        };
        [
            wh.sqrt() * mean_errors_pct[0],
            wk.sqrt() * mean_errors_pct[1],
            ROM_WEIGHT.sqrt() * (2.0 * x[0] - self.req.target_hip_rom_deg),
            knee_term,
            REGULARISER.sqrt() * (x[0] - CLINICAL_N_CAP_DEG),
            REGULARISER.sqrt() * (x[1] - self.reference_distance_mm) / REGULARISER_D_MM,
            ROM_WEIGHT.sqrt() * (ankle_arc - NORMAL_ANKLE_ARC_DEG).max(0.0),
        ]
    }

    /// The limits that need only the kinematics — the closure margin, the knee's range and,
    /// where it is limited, the ankle's arc — of the ranges (NaN without) and the closure
    /// margin [mm]: the constraints [`Problem::assemble`] ends with.
    fn kinematic_constraints(
        &self,
        ranges: Option<Ranges>,
        closure_margin_mm: f64,
    ) -> [Option<Constraint>; 4] {
        let p = &self.req.params;
        let deg = |v: Option<f64>| v.map_or(f64::NAN, f64::to_degrees);
        let constraint = |limit, value, bound| Constraint {
            limit,
            value,
            bound,
        };
        let r = ranges;
        [
            Some(constraint(
                Limit::ClosureMargin,
                closure_margin_mm,
                p.closure_margin_mm,
            )),
            Some(constraint(
                Limit::KneeMin,
                deg(r.map(|r| r.min[KNEE])),
                p.rom.knee_min_deg,
            )),
            Some(constraint(
                Limit::KneeMax,
                deg(r.map(|r| r.max[KNEE])),
                p.rom.knee_max_deg,
            )),
            self.req.ankle_rom_deg.map(|limit| {
                constraint(
                    Limit::AnkleRom,
                    deg(r.map(|r| r.max[ANKLE] - r.min[ANKLE])),
                    limit,
                )
            }),
        ]
    }
}

/// The steps of a full evaluation's cycle at a singularity margin [deg]: [`PLAN_SAMPLES`] at
/// [`RESOLVED_MARGIN_DEG`] or more, twice as many for each halving below it, at most
/// [`MAX_PLAN_SAMPLES`].
pub fn steps_resolving(margin_deg: f64) -> usize {
    let mut steps = PLAN_SAMPLES;
    while steps < MAX_PLAN_SAMPLES
        && margin_deg * ((steps / PLAN_SAMPLES) as f64) < RESOLVED_MARGIN_DEG
    {
        steps *= 2;
    }
    steps
}

/// Whether a screen lets constraint `c` pass: within the feasibility tolerance, and a hair
/// more (1e-9 of its scale or its value), since a screen and a coarse evaluation sample the
/// same instants but round apart (by up to ~1e-12 of the scale near a limit, measured).
fn may_hold(c: &Constraint) -> bool {
    let slack = 1e-9 * c.scale().max(c.value.abs());
    c.value.is_finite() && c.g() <= FEASIBILITY_TOL * c.scale() + slack
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::request::PlanParams;

    #[test]
    fn at_the_finest_cycle_every_peak_is_refined_for_decisions_too() {
        // a review's setting 0.005° from the ankle's singular pose, the margin's limit
        // overridden to 0 and the shank's jerk limited: there the jerk peaks between the
        // samples of even the finest cycle at 3.3 times its candidates' bound (4.67e9 against
        // 1.42e9 °/s³), so that refining only the peaks near their limits called the setting
        // feasible
        let mut p = PlanParams::default();
        p.subject.height_cm = 175.66788764423796;
        p.subject.weight_kg = 80.09651470217885;
        p.device.crank_mm = 129.86027635544087;
        p.device.crank_height_mm = -357.37728028768265;
        (p.closure_margin_mm, p.limit_set) = (0.0, None);
        (p.rom.knee_min_deg, p.rom.knee_max_deg) = (0.0, 180.0);
        (p.distance_mm, p.n_min) = ((100.0, 2000.0), 0.5);
        let jerk = PeakQuantity::SegmentJerk(rehabplan_model::smoothness::Segment::Shank);
        p.limit_overrides = vec![(PeakQuantity::SingularityMargin, 0.0), (jerk, 4.0e9)];
        let req = p.build().expect("valid");
        let (problem, bounds) = (Problem::new(&req), Bounds::of(&req));
        let x = [2.9940932169236123, 393.5328798346578];
        let full = problem.evaluate(x, &mut CycleAnalysis::default());
        let near = problem.evaluate_near_limits(x, &mut CycleAnalysis::default());
        let margin = full.peaks.expect("closes").singularity_margin_deg;
        assert_eq!(steps_resolving(margin), MAX_PLAN_SAMPLES, "margin {margin}");
        let broken = crate::check::violations(&full, &bounds);
        assert!(
            broken.iter().any(|v| v.limit == Limit::Peak(jerk)),
            "{broken:?}"
        );
        assert!(near.complete);
        assert_eq!(crate::check::violations(&near, &bounds), broken);
    }

    /// The default request for a patient of `height_cm`.
    fn of_height(height_cm: f64) -> PlanRequest {
        PlanParams {
            subject: rehabplan_model::SubjectParams {
                height_cm,
                ..Default::default()
            },
            ..PlanParams::default()
        }
        .build()
        .unwrap()
    }

    /// Each constraint and residual of `e` divided by its scale (residuals by 1).
    fn scaled(e: &Evaluation) -> Vec<f64> {
        let mut v: Vec<f64> = e.constraints.iter().map(|c| c.g() / c.scale()).collect();
        v.extend(e.residuals);
        v
    }

    /// d/dx_k of every scaled constraint and residual at x: by the extremes' times
    /// (`danskin`, steps `h`) and by forward and backward differences of full evaluations
    /// (steps `h` too); and the rows without a derivative to compare: the closure margin's if
    /// its minimiser moved more than a step between x and a full evaluation's (to another local
    /// minimum: a tie of two minima crossed within the step), and every
    /// constraint whose full evaluation at x ± h is below its value there at x's times (no
    /// extreme is below a value it is taken over: that evaluation missed a peak between two
    /// samples, under-resolved, as near the loop's closure edge, where lobes narrower than a
    /// step appear).
    #[allow(clippy::type_complexity)]
    fn derivatives(
        problem: &Problem,
        x: [f64; 2],
        k: usize,
        h: f64,
    ) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>, Vec<usize>)> {
        let mut scratch = CycleAnalysis::default();
        let e = problem.evaluate(x, &mut scratch);
        let times = e.times?;
        let at = |s: f64| {
            let mut v = x;
            v[k] += s;
            v
        };
        let (p, m) = (
            problem.evaluate_at_times(at(h), &times),
            problem.evaluate_at_times(at(-h), &times),
        );
        let (fp, fm) = (
            problem.evaluate(at(h), &mut scratch),
            problem.evaluate(at(-h), &mut scratch),
        );
        if !(p.closes() && m.closes() && fp.closes() && fm.closes()) {
            return None;
        }
        // the margin's minimiser moved to another local minimum (more than a step away, on
        // the periodic cycle)
        let period = problem.req.params.period_s;
        let jumped = |f: &Evaluation| match (f.times, e.times) {
            (Some(a), Some(b)) => {
                let d = (a.closure - b.closure).rem_euclid(period);
                d.min(period - d) > period / PLAN_SAMPLES as f64
            }
            _ => true,
        };
        let mut skipped: Vec<usize> = (jumped(&fp) || jumped(&fm))
            .then(|| {
                e.constraints
                    .iter()
                    .position(|c| c.limit == Limit::ClosureMargin)
            })
            .flatten()
            .into_iter()
            .collect();
        let missed = |at: &Evaluation, full: &Evaluation, j: usize| {
            let (a, f) = (&at.constraints[j], &full.constraints[j]);
            a.g() > f.g() + 1e-9 * f.scale().max(f.value.abs())
        };
        skipped
            .extend((0..e.constraints.len()).filter(|&j| missed(&p, &fp, j) || missed(&m, &fm, j)));
        let (p, m, fp, fm, e) = (scaled(&p), scaled(&m), scaled(&fp), scaled(&fm), scaled(&e));
        let danskin = (0..e.len()).map(|i| (p[i] - m[i]) / (2.0 * h)).collect();
        let forward = (0..e.len()).map(|i| (fp[i] - e[i]) / h).collect();
        let backward = (0..e.len()).map(|i| (e[i] - fm[i]) / h).collect();
        Some((danskin, forward, backward, skipped))
    }

    /// Settings near the ankle's singular pose where a peak has a hump that 100 steps miss
    /// (found by `cycle_resolution` and by the review that bisected onto the thresholds): the
    /// shank's jerk 5.04° from it (a short patient, a 150 mm crank set low; 7 % low at 100
    /// steps) and the crank's torque rate 10.2° from it (0.7 % low). The full evaluation takes
    /// a finer cycle (400 and 200 steps) and finds them as a dense one does.
    #[test]
    fn near_the_singular_pose_a_full_evaluation_resolves_the_peaks() {
        let cases = [
            (
                [
                    160.388_453_294_190_07,
                    53.220_755_839_529_524,
                    -304.179_775_859_883,
                ],
                [5.930_317_447_870_648, 606.349_438_149_874_7],
                PeakQuantity::SegmentJerk(rehabplan_model::smoothness::Segment::Shank),
                400,
            ),
            (
                [
                    171.156_976_369_952_13,
                    77.671_299_774_059_58,
                    -295.871_896_245_59,
                ],
                [5.712_240_174_157_803, 688.403_187_840_428_1],
                PeakQuantity::CrankTorqueRate,
                200,
            ),
        ];
        for ([height_cm, weight_kg, crank_height_mm], x, q, steps) in cases {
            let mut p = PlanParams::default();
            p.subject.height_cm = height_cm;
            p.subject.weight_kg = weight_kg;
            p.device.crank_mm = 150.0;
            p.device.crank_height_mm = crank_height_mm;
            let req = p.build().unwrap();
            let peaks = |steps| {
                let model = DynamicModel::new(&req.subject, &req.device.at_distance(x[1] / 1000.0));
                let cycle = CycleParams {
                    n_deg: x[0],
                    period_s: req.params.period_s,
                    samples: steps,
                }
                .build()
                .unwrap();
                rehabplan_model::smoothness::analyse(&model, &cycle)
                    .unwrap()
                    .peaks
            };
            let (dense, coarse) = (peaks(4000), peaks(PLAN_SAMPLES));
            assert_eq!(steps_resolving(dense.singularity_margin_deg), steps);
            let (dense, coarse) = (q.of(&dense), q.of(&coarse));
            assert!(coarse < dense * (1.0 - 5e-3), "{q}: {coarse} vs {dense}");
            let e = Problem::new(&req).evaluate(x, &mut CycleAnalysis::default());
            let full = q.of(&e.peaks.unwrap());
            assert!(
                (full - dense).abs() <= 1e-9 * dense,
                "{q}: {full} vs dense {dense}"
            );
        }
    }

    #[test]
    fn the_steps_double_with_each_halving_of_the_margin() {
        assert_eq!(steps_resolving(45.0), PLAN_SAMPLES);
        assert_eq!(steps_resolving(RESOLVED_MARGIN_DEG), PLAN_SAMPLES);
        assert_eq!(steps_resolving(19.9), 2 * PLAN_SAMPLES);
        assert_eq!(steps_resolving(10.0), 2 * PLAN_SAMPLES);
        assert_eq!(steps_resolving(9.9), 4 * PLAN_SAMPLES);
        assert_eq!(steps_resolving(0.0), MAX_PLAN_SAMPLES);
        // a margin the cycle did not give (the loop failed) takes no finer cycle
        assert_eq!(steps_resolving(f64::NAN), PLAN_SAMPLES);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]

        /// The linearisation's derivatives (each extreme at its fixed time) against central
        /// differences of full evaluations, for every constraint and residual, in n and in d:
        /// equal to 1e-6 relative, plus the full differences' own disagreement between forward
        /// and backward (a tie of two extremes, where no derivative exists, or curvature).
        #[test]
        fn derivatives_at_the_extremes_times_equal_differences_of_full_evaluations(
            height in 150.0f64..195.0,
            n in 3.0f64..7.0,
            d in 400.0f64..900.0,
            k in 0usize..2,
        ) {
            let req = of_height(height);
            let problem = Problem::new(&req);
            let h = [1e-3, 0.1][k];
            let found = derivatives(&problem, [n, d], k, h);
            // settings where the loop does not close have no derivatives
            proptest::prop_assume!(found.is_some());
            let (danskin, forward, backward, skipped) = found.unwrap();
            for i in (0..danskin.len()).filter(|i| !skipped.contains(i)) {
                let central = 0.5 * (forward[i] + backward[i]);
                let tol = 1e-6 * (1.0 + central.abs()) + (forward[i] - backward[i]).abs();
                proptest::prop_assert!(
                    (danskin[i] - central).abs() <= tol,
                    "row {i}, d/dx{k}: at the times {} vs differences {} (fwd {}, bwd {})",
                    danskin[i], central, forward[i], backward[i]
                );
            }
        }

        /// The cycle-free evaluation's residuals are the full one's with the knee ROM and
        /// ankle arc terms 0: its F is a lower bound of the full F (the dial's first ranking).
        #[test]
        fn the_cycle_free_terms_are_the_full_ones_but_the_cycles_own(
            height in 150.0f64..195.0,
            n in 3.0f64..7.0,
            d in 400.0f64..900.0,
        ) {
            let req = of_height(height);
            let problem = Problem::new(&req);
            let full = problem.evaluate([n, d], &mut CycleAnalysis::default());
            let free = problem.cycle_free_residuals([n, d]);
            for (i, (a, b)) in free.iter().zip(&full.residuals).enumerate() {
                // the ankle arc's term is the last
                if i == KNEE_ROM_RESIDUAL || i == RESIDUALS - 1 {
                    proptest::prop_assert_eq!(a.to_bits(), 0.0f64.to_bits(), "residual {}", i);
                } else {
                    proptest::prop_assert_eq!(a.to_bits(), b.to_bits(), "residual {}", i);
                }
            }
            let objective: f64 = free.iter().map(|r| r * r).sum();
            proptest::prop_assert!(objective <= full.objective());
        }

        /// Every constraint of the coarse evaluation is at most the full one's (g ≤ 0 holds),
        /// and the screen's at most the coarse one's and the full one's: what the seeding
        /// scan, the dial's and the advice's screens rely on. Up to 1e-11 relative: the
        /// sample times' rounding moves values by ~1e-14, far inside the screen's slack of
        /// 1e-9 (`may_hold`), so a point the screen rejects breaks a limit in full.
        #[test]
        fn a_coarse_evaluation_errs_only_towards_feasible(
            height in 150.0f64..195.0,
            n in 3.0f64..7.0,
            d in 400.0f64..900.0,
        ) {
            let req = of_height(height);
            let problem = Problem::new(&req);
            let mut scratch = CycleAnalysis::default();
            let full = problem.evaluate([n, d], &mut scratch);
            let coarse = problem.evaluate_coarse([n, d], &mut scratch);
            let screen = problem.evaluate_screen([n, d], &mut scratch);
            // the screen against the coarse evaluation, the coarse one against the full one
            for (lower, upper, names) in [(&coarse, &full, "coarse/full"), (&screen, &coarse, "screen/coarse"), (&screen, &full, "screen/full")] {
                if upper.closes() {
                    proptest::prop_assert!(lower.closes());
                    for (c, f) in lower.constraints.iter().zip(&upper.constraints) {
                        proptest::prop_assert_eq!(c.limit, f.limit);
                        proptest::prop_assert!(
                            c.g() <= f.g() + 1e-11 * f.bound.abs().max(1.0).max(f.value.abs()),
                            "{} {names}: {} vs {}", c.limit.name(), c.value, f.value
                        );
                    }
                }
            }
        }

        /// The evaluation for decisions refines only the peaks near their limits, and decides
        /// as the full one: the same objective and the same limits broken by the same amounts;
        /// a limit within NEAR_LIMIT has the full value to the bit, any other no more than it.
        /// With limits tightened to the setting's own peaks × 1.02 (every fifth quantity's: a
        /// few of them bind) and the request's own.
        #[test]
        fn near_their_limits_the_peaks_are_the_full_ones_and_decide_alike(
            height in 150.0f64..195.0,
            n in 3.0f64..7.0,
            d in 400.0f64..900.0,
            tight in proptest::bool::ANY,
            phase in 0usize..5,
        ) {
            let mut req = of_height(height);
            let x = [n, d];
            let full_of = |req: &PlanRequest| {
                Problem::new(req).evaluate(x, &mut CycleAnalysis::default())
            };
            if tight {
                let Some(peaks) = full_of(&req).peaks else { return Ok(()) };
                // (every fifth: a hip's rate and its thigh's, 12 apart, are not tightened
                // together)
                for (i, q) in PeakQuantity::all().enumerate().filter(|(i, _)| i % 5 == phase) {
                    let f = if q.is_lower_limit() { 1.0 / 1.02 } else { 1.02 };
                    req.smoothness.set(q, f * peaks.to_array()[i]);
                }
            }
            let problem = Problem::new(&req);
            let full = problem.evaluate(x, &mut CycleAnalysis::default());
            let near = problem.evaluate_near_limits(x, &mut CycleAnalysis::default());
            proptest::prop_assert!(full.complete && !near.complete);
            proptest::prop_assert_eq!(full.objective().to_bits(), near.objective().to_bits());
            let bounds = Bounds::of(&req);
            proptest::prop_assert_eq!(
                crate::check::violations(&full, &bounds),
                crate::check::violations(&near, &bounds)
            );
            proptest::prop_assert_eq!(full.closes(), near.closes());
            if !full.closes() {
                return Ok(());
            }
            let mut near_ones = 0;
            for (f, e) in full.constraints.iter().zip(&near.constraints) {
                let within = match f.limit.sense() {
                    Sense::AtMost => f.value >= (1.0 - NEAR_LIMIT) * f.bound,
                    Sense::AtLeast => f.value <= (1.0 + NEAR_LIMIT) * f.bound,
                };
                // (the singularity margin is always refined: it decides the cycle's steps)
                let always = !matches!(f.limit, Limit::Peak(q) if q != PeakQuantity::SingularityMargin);
                if within || always {
                    near_ones += usize::from(within);
                    proptest::prop_assert_eq!(f.value.to_bits(), e.value.to_bits(), "{}", f.limit.name());
                } else {
                    proptest::prop_assert!(e.g() <= f.g(), "{}: {} vs {}", f.limit.name(), e.value, f.value);
                }
            }
            // the tightened limits bind (else the test would say nothing of them)
            proptest::prop_assert!(!tight || near_ones >= 5);
        }
    }
}
