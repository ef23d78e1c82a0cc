//! `rehabplan reproduce`: one report, the article next to the model, with the difference and
//! its reason in each row. The article's numbers are data (`planner/data/article_claims.json`
//! and the embedded cohort); every other number is computed here, now.

use std::process::ExitCode;

use clap::Args;
use rehabplan_fits::metrics::disagrees;
use rehabplan_fits::{
    fit_paper_cohort, CohortFit, EffectSource, ErrorModel, Feature, FitOptions, Joint,
    PatientFeatures,
};
use rehabplan_model::calibration::{calibrate, CalibrationSettings, RangeTarget};
use rehabplan_model::dynamics::{com_motion, DynamicModel};
use rehabplan_model::kinematics::{ANKLE, HIP, KNEE};
use rehabplan_model::smoothness::{analyse, CycleAnalysis, SmoothnessLimits, CLINICAL_N_CAP_DEG};
use rehabplan_model::workspace::{workspace, JointRanges};
use rehabplan_model::{CycleParams, Device, DeviceParams, Subject, SubjectParams};
use serde::Deserialize;
use serde_json::json;

/// Flags of `rehabplan reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Print one JSON document instead of the Markdown report.
    #[arg(long)]
    json: bool,
}

/// The article's numbers (see the file for their sections).
const CLAIMS_JSON: &str = include_str!("../../../data/article_claims.json");

#[derive(Debug, Deserialize)]
struct Claims {
    fig6: Fig6,
    fig7: Fig7,
    fig8: Fig8,
    fig9: Fig9,
    fig12: Fig12,
    figs14_15: Trends,
    fig16: Fig16,
}

#[derive(Debug, Deserialize)]
struct Fig6 {
    section: String,
    n_deg: f64,
    period_s: f64,
    steps: usize,
    hip_deg: (f64, f64),
    knee_deg: (f64, f64),
    ankle_deg: (f64, f64),
}

#[derive(Debug, Deserialize)]
struct Fig7 {
    section: String,
    claim: String,
    trend: String,
}

#[derive(Debug, Deserialize)]
struct Fig8 {
    section: String,
    n_deg: [f64; 3],
    knee_acc_dps2: [f64; 3],
    smooth_n_max_deg: f64,
}

#[derive(Debug, Deserialize)]
struct Fig9 {
    section: String,
    n_deg: f64,
    max_velocity: [f64; 3],
    max_acceleration: [f64; 3],
    max_angular_acceleration_dps2: f64,
}

#[derive(Debug, Deserialize)]
struct Fig12 {
    section: String,
    subject: String,
    ring_mm: (f64, f64),
}

#[derive(Debug, Deserialize)]
struct Direction {
    height_cm: String,
    weight_kg: String,
}

#[derive(Debug, Deserialize)]
struct Trends {
    section: String,
    hip: Direction,
    knee: Direction,
}

#[derive(Debug, Deserialize)]
struct Fig16 {
    section: String,
    distance_change_mm: f64,
    hip_reduction_pct: f64,
    knee_reduction_pct: f64,
    hip_moves: String,
    knee_moves: String,
}

/// Peaks and radii count as agreeing within this relative distance of the article's figure
/// (the article's setup is not stated well enough to expect more).
const FIGURE_TOLERANCE: f64 = 0.10;

/// A predicted effect restates the article's within this [%-points] (it is printed to 0.1).
const EFFECT_TOLERANCE_PCT: f64 = 0.05;

/// Simulated range ends agree within this [deg] (the article prints two decimals; the model's
/// knee and ankle come from a 3-parameter calibration to 4 ends, so they cannot all be exact).
const RANGE_TOLERANCE_DEG: f64 = 0.5;

/// How a claim and the model's number compare.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Verdict {
    /// The model reproduces the claim.
    Agrees,
    /// It does not.
    Differs,
    /// The number is the model's input (or a prior taken from the article): it cannot differ,
    /// so it is no evidence either way.
    ByConstruction,
    /// The article makes no checkable claim; the model's number is shown for completeness.
    NoClaim,
}

impl Verdict {
    fn of(agrees: bool) -> Verdict {
        if agrees {
            Verdict::Agrees
        } else {
            Verdict::Differs
        }
    }

    fn as_str(self) -> &'static str {
        match self {
            Verdict::Agrees => "agrees",
            Verdict::Differs => "differs",
            Verdict::ByConstruction => "by construction",
            Verdict::NoClaim => "no claim",
        }
    }
}

/// One claim of the article next to the model's number.
struct Row {
    section: String,
    claim: String,
    article: String,
    model: String,
    difference: String,
    verdict: Verdict,
    reason: String,
}

fn near(ours: &[f64], article: &[f64]) -> bool {
    ours.iter()
        .zip(article)
        .all(|(o, a)| (o - a).abs() <= FIGURE_TOLERANCE * a.abs())
}

fn range(r: (f64, f64)) -> String {
    format!("{:.2}-{:.2}", r.0, r.1)
}

fn triple(v: [f64; 3]) -> String {
    format!("{:.1} / {:.1} / {:.1}", v[0], v[1], v[2])
}

fn ratios(ours: [f64; 3], article: [f64; 3]) -> String {
    format!(
        "x{:.2} / x{:.2} / x{:.2}",
        ours[0] / article[0],
        ours[1] / article[1],
        ours[2] / article[2]
    )
}

/// Fig. 6: the ranges of the reference cycle after calibrating the device to the knee and
/// ankle ranges.
fn fig6(c: &Fig6) -> anyhow::Result<Vec<Row>> {
    let subject = Subject::reference();
    let cycle = CycleParams {
        n_deg: c.n_deg,
        period_s: c.period_s,
        samples: c.steps,
    }
    .build()?;
    let target = RangeTarget {
        knee_deg: c.knee_deg,
        ankle_deg: c.ankle_deg,
    };
    let cal = calibrate(
        &subject,
        &DeviceParams::default(),
        &cycle,
        &target,
        &CalibrationSettings::default(),
    )?;
    let r = &cal.ranges;
    let deg = |i: usize| (r.min[i].to_degrees(), r.max[i].to_degrees());
    let stored = Device::reference();
    let drift_mm = (cal.device.distance_mm - stored.distance_m * 1000.0)
        .abs()
        .max((cal.device.crank_height_mm - stored.crank_height_m * 1000.0).abs());
    let mut rows = Vec::new();
    for (name, i, want, reason) in [
        (
            "hip",
            HIP,
            c.hip_deg,
            format!(
                "the hip is the prescribed input 90 ± n·sin(2πt/T), sampled at the article's {} \
                 steps: exact by construction",
                c.steps
            ),
        ),
        (
            "knee",
            KNEE,
            c.knee_deg,
            format!(
                "three unknowns of the device (d = {:.1} mm, h = {:.1} mm, phase {:.2} deg) fitted to \
                 four range ends; the residual is what no geometry reaches with Table I's leg \
                 (condition number {:.2}, {} distinct solution(s); the stored device is {:.2} mm from it)",
                cal.device.distance_mm,
                cal.device.crank_height_mm,
                cal.device.crank_phase_deg,
                cal.condition_number,
                cal.solutions_found,
                drift_mm
            ),
        ),
        (
            "ankle",
            ANKLE,
            c.ankle_deg,
            "fitted together with the knee (same calibration)".to_string(),
        ),
    ] {
        let got = deg(i);
        let diff = (got.0 - want.0, got.1 - want.1);
        rows.push(Row {
            section: c.section.clone(),
            claim: format!(
                "{name} range at n = {}, T = {} s, {} steps [deg]",
                c.n_deg, c.period_s, c.steps
            ),
            article: range(want),
            model: range(got),
            difference: format!("{:+.2} / {:+.2}", diff.0, diff.1),
            verdict: if i == HIP {
                Verdict::ByConstruction
            } else {
                Verdict::of(
                    diff.0.abs() <= RANGE_TOLERANCE_DEG && diff.1.abs() <= RANGE_TOLERANCE_DEG,
                )
            },
            reason,
        });
    }
    Ok(rows)
}

/// Table V: the errors computed from Table IV's ranges under the article's metric.
fn table_v(fit: &CohortFit) -> Vec<Row> {
    (0..2)
        .map(|j| {
            let stated: Vec<(&str, f64, f64)> = fit
                .subjects
                .iter()
                .filter_map(|s| s.stated_pct[j].map(|st| (s.subject.as_str(), st, s.err_pct[j])))
                .collect();
            let off: Vec<String> = stated
                .iter()
                .filter(|(_, st, got)| disagrees(*st, *got))
                .map(|(s, st, got)| format!("subject {s}: {got:.2} vs {st:.2}"))
                .collect();
            let worst = stated
                .iter()
                .map(|(_, st, got)| got - st)
                .fold(0.0_f64, |a, d| if d.abs() > a.abs() { d } else { a });
            let (joint, metric) = if j == 0 {
                ("hip", "mean of |delta min|/min and |delta max|/max")
            } else {
                ("knee", "|delta max|/max")
            };
            Row {
                section: "§5.2, Table V".to_string(),
                claim: format!("{joint} errors from Table IV's ranges ({metric}) [%]"),
                article: format!("{} stated values", stated.len()),
                model: if off.is_empty() {
                    format!("all {} reproduced to 0.01", stated.len())
                } else {
                    format!(
                        "{} of {} reproduced; {}",
                        stated.len() - off.len(),
                        stated.len(),
                        off.join(", ")
                    )
                },
                difference: format!("largest {worst:+.2} points"),
                verdict: Verdict::of(off.is_empty()),
                reason: if off.is_empty() {
                    "the article's metric, recovered from its own tables (DESIGN §5)".to_string()
                } else {
                    "Table V's value does not follow from Table IV's ranges under the metric that \
                     reproduces every other entry; a typo or another rule for this subject"
                        .to_string()
                },
            }
        })
        .collect()
}

/// Figs 14–15: the direction of the error against height and weight (and BMI, on which the
/// article makes no directional claim).
fn trends(fit: &CohortFit, c: &Trends) -> Vec<Row> {
    let mut rows = Vec::new();
    for (j, joint, dirs) in [(0, "hip", &c.hip), (1, "knee", &c.knee)] {
        let claims = [Some(&dirs.height_cm), Some(&dirs.weight_kg), None];
        for (u, claim) in fit.univariate[j].iter().zip(claims) {
            let (name, unit) = match u.feature {
                Feature::HeightCm => ("height", "cm"),
                Feature::WeightKg => ("weight", "kg"),
                _ => ("BMI", "(kg/m²)"),
            };
            let (Some(slope), Some(r2)) = (u.slope, u.r2) else {
                continue;
            };
            let ci = u.ci95.map_or(String::new(), |(lo, hi)| {
                format!(", 95 % CI {lo:+.3} to {hi:+.3}")
            });
            let model = format!(
                "{slope:+.3} %/{unit}, R² = {r2:.2}, p = {:.3}{ci}",
                u.p_value.unwrap_or(f64::NAN)
            );
            let ci_spans_zero = u.ci95.is_some_and(|(lo, hi)| lo < 0.0 && hi > 0.0);
            let ours = if slope < 0.0 { "falls" } else { "rises" };
            let (article, verdict, reason) = match claim {
                Some(want) => {
                    let agrees = want == ours;
                    let reason = match (agrees, ci_spans_zero) {
                        (true, false) => format!("same direction; {} subjects", u.rows),
                        (true, true) => format!(
                            "same direction, but the 95 % interval includes 0: {} subjects cannot establish it",
                            u.rows
                        ),
                        (false, _) => "opposite direction".to_string(),
                    };
                    (want.clone(), Verdict::of(agrees), reason)
                }
                None => (
                    "no direction claimed (\"different under the same BMI\")".to_string(),
                    Verdict::NoClaim,
                    format!(
                        "shown for completeness: BMI explains {:.0} % of the variance{}",
                        100.0 * r2,
                        if ci_spans_zero {
                            ", and the slope's 95 % interval includes 0"
                        } else {
                            ""
                        }
                    ),
                ),
            };
            rows.push(Row {
                section: c.section.clone(),
                claim: format!("{joint} error vs {name}"),
                article,
                model,
                difference: if claim.is_some() {
                    format!("model: {ours}")
                } else {
                    "-".to_string()
                },
                verdict,
                reason,
            });
        }
    }
    rows
}

/// The reference subject's cycle at amplitude `n` on the calibrated device.
fn cycle_at(model: &DynamicModel, n: f64, period_s: f64) -> anyhow::Result<CycleAnalysis> {
    let cycle = CycleParams {
        n_deg: n,
        period_s,
        samples: 200,
    }
    .build()?;
    Ok(analyse(model, &cycle)?)
}

/// Figs 7–9: the n sweep and what the model says about n ≤ 7.
fn sweep(c7: &Fig7, c8: &Fig8, c9: &Fig9, period_s: f64) -> anyhow::Result<Vec<Row>> {
    let model = DynamicModel::new(&Subject::reference(), &Device::reference());
    let limits = SmoothnessLimits::default();
    let mut rows = Vec::new();

    // Fig. 7: hip peaks against n
    let ns: Vec<f64> = (2..=24).map(|k| f64::from(k) * 0.5).collect();
    let mut table = Vec::with_capacity(ns.len());
    for &n in &ns {
        table.push((n, cycle_at(&model, n, period_s).ok()));
    }
    let hip: Vec<(f64, f64)> = table
        .iter()
        .filter_map(|(n, a)| a.as_ref().map(|a| (*n, a.peaks.joint_vel_dps[0])))
        .collect();
    let rising = hip.windows(2).all(|w| w[1].1 > w[0].1);
    let (first, last) = (
        hip.first().copied().unwrap_or((f64::NAN, f64::NAN)),
        hip.last().copied().unwrap_or((f64::NAN, f64::NAN)),
    );
    rows.push(Row {
        section: c7.section.clone(),
        claim: c7.claim.clone(),
        article: c7.trend.clone(),
        model: format!(
            "hip peak velocity {:.1} -> {:.1} deg/s for n = {} -> {} (where the loop closes)",
            first.1, last.1, first.0, last.0
        ),
        difference: if rising {
            "none".to_string()
        } else {
            "not monotonic".to_string()
        },
        verdict: if rising {
            Verdict::ByConstruction
        } else {
            Verdict::Differs
        },
        reason: "the hip is prescribed: its peak velocity is 2πn/T and its peak acceleration \
                 n(2π/T)², so this holds by construction"
            .to_string(),
    });

    // Fig. 8: the knee's peak angular acceleration at three n
    let at_n: Vec<CycleAnalysis> = c8
        .n_deg
        .iter()
        .map(|&n| cycle_at(&model, n, period_s))
        .collect::<anyhow::Result<_>>()?;
    let knee = [0, 1, 2].map(|k| at_n[k].peaks.joint_acc_dps2[1]);
    let margin = [0, 1, 2].map(|k| at_n[k].peaks.singularity_margin_deg);
    let (theirs, ours) = (shape(c8.knee_acc_dps2), shape(knee));
    rows.push(Row {
        section: c8.section.clone(),
        claim: format!(
            "knee peak angular acceleration at n = {} / {} / {} [deg/s²]",
            c8.n_deg[0], c8.n_deg[1], c8.n_deg[2]
        ),
        article: format!(
            "{} -> {} -> {}",
            c8.knee_acc_dps2[0], c8.knee_acc_dps2[1], c8.knee_acc_dps2[2]
        ),
        model: format!("{:.1} -> {:.1} -> {:.1}", knee[0], knee[1], knee[2]),
        difference: ratios(knee, c8.knee_acc_dps2),
        verdict: Verdict::of(theirs == ours),
        reason: format!(
            "the article's peak {theirs}, the model's {ours}; the model's ankle stays {:.1} -> \
             {:.1} -> {:.1} deg from its singular pose{}",
            margin[0],
            margin[1],
            margin[2],
            if ours == "falls steadily" && margin[2] > margin[0] {
                " (a larger margin, a smoother knee)"
            } else {
                ""
            }
        ),
    });

    // Fig. 9: the segments' peaks at n = 7, read as angular (as DESIGN's limits do) and as
    // centre-of-mass speeds (the figure's panels a-b plot speeds)
    let a7 = cycle_at(&model, c9.n_deg, period_s)?;
    let p7 = a7.peaks;
    let com = com_peaks(&model, &a7);
    for (claim, article, ours, reason) in [
        (
            "thigh / shank / foot peak angular velocity [deg/s]",
            c9.max_velocity,
            p7.segment_vel_dps,
            "the article's setup (ADAMS, its hip speed \"n/Δt·sin\", an unstated geometry) is not \
             stated well enough to say why; these figures stay the default smoothness limits",
        ),
        (
            "thigh / shank / foot peak angular acceleration [deg/s²]",
            c9.max_acceleration,
            p7.segment_acc_dps2,
            "as above",
        ),
        (
            "the same numbers read as centre-of-mass speed [mm/s]",
            c9.max_velocity,
            com.0,
            "Fig. 9(a) plots speeds: if its °/s is a misprint for mm/s, this is the comparison",
        ),
        (
            "the same numbers read as centre-of-mass acceleration [mm/s²]",
            c9.max_acceleration,
            com.1,
            "Fig. 9(b) plots accelerations, as above",
        ),
    ] {
        rows.push(Row {
            section: c9.section.clone(),
            claim: format!("{claim} at n = {}", c9.n_deg),
            article: triple(article),
            model: triple(ours),
            difference: ratios(ours, article),
            verdict: Verdict::of(near(&ours, &article)),
            reason: reason.to_string(),
        });
    }
    let (largest_at, largest) =
        p7.segment_acc_dps2
            .iter()
            .copied()
            .enumerate()
            .fold(
                (0, 0.0),
                |best, (i, v)| if v > best.1 { (i, v) } else { best },
            );
    let segment = ["thigh", "shank", "foot"];
    let want = c9.max_angular_acceleration_dps2;
    let close: Vec<&str> = (0..3)
        .filter(|&i| near(&[p7.segment_acc_dps2[i]], &[want]))
        .map(|i| segment[i])
        .collect();
    rows.push(Row {
        section: c9.section.clone(),
        claim: format!(
            "largest segment angular acceleration at n = {} [deg/s²]",
            c9.n_deg
        ),
        article: format!("{want}"),
        model: format!(
            "{largest:.1} (the {}); {}",
            segment[largest_at],
            triple(p7.segment_acc_dps2)
        ),
        difference: format!("x{:.2}", largest / want),
        verdict: Verdict::of(near(&[largest], &[want])),
        reason: format!(
            "the article's own numbers disagree: panel (d)'s maximum {want} against panel (b)'s \
             {} / {} / {}; within {:.0} % of {want}: {}",
            c9.max_acceleration[0],
            c9.max_acceleration[1],
            c9.max_acceleration[2],
            100.0 * FIGURE_TOLERANCE,
            if close.is_empty() {
                "no segment of the model".to_string()
            } else {
                format!("the model's {}", close.join(", "))
            }
        ),
    });

    // n ≤ 7: which n keep every Fig. 9 limit on the model, grouped into runs of one verdict
    let verdict = |a: &Option<CycleAnalysis>| -> Option<&'static str> {
        let Some(a) = a else {
            return Some("the loop does not close");
        };
        limits
            .checks(&a.peaks)
            .into_iter()
            .filter(|c| c.excess() > 0.0)
            .max_by(|x, y| (x.excess() / x.limit.abs()).total_cmp(&(y.excess() / y.limit.abs())))
            .map(|c| c.quantity.name())
    };
    let mut runs: Vec<(f64, f64, Option<&str>)> = Vec::new();
    for (n, a) in &table {
        let v = verdict(a);
        match runs.last_mut() {
            Some(last) if last.2 == v => last.1 = *n,
            _ => runs.push((*n, *n, v)),
        }
    }
    let span = |lo: f64, hi: f64| {
        if (hi - lo).abs() < 1e-9 {
            format!("{lo}")
        } else {
            format!("{lo}-{hi}")
        }
    };
    let smooth: Vec<f64> = table
        .iter()
        .filter(|(_, a)| verdict(a).is_none())
        .map(|(n, _)| *n)
        .collect();
    let model = format!(
        "every limit holds for n = {} (swept {}-{} in steps of 0.5)",
        runs.iter()
            .filter(|r| r.2.is_none())
            .map(|r| span(r.0, r.1))
            .collect::<Vec<_>>()
            .join(", "),
        ns[0],
        ns[ns.len() - 1]
    );
    let broken: Vec<String> = runs
        .iter()
        .filter_map(|r| r.2.map(|why| format!("n = {}: {why}", span(r.0, r.1))))
        .collect();
    let agrees = smooth.iter().all(|&n| n <= c8.smooth_n_max_deg) && !smooth.is_empty();
    let rough_small =
        runs.first().is_some_and(|r| r.2.is_some()) && runs.last().is_some_and(|r| r.2.is_none());
    rows.push(Row {
        section: format!("{} and {}", c8.section, c9.section),
        claim: "the amplitudes n whose motion is smooth (the Fig. 9 limits)".to_string(),
        article: format!("n <= {}", c8.smooth_n_max_deg),
        model,
        difference: if broken.is_empty() {
            "-".to_string()
        } else {
            format!("broken at {}", broken.join("; "))
        },
        verdict: Verdict::of(agrees),
        reason: format!(
            "{}the planner keeps n <= {CLINICAL_N_CAP_DEG} as the clinical cap all the same",
            if rough_small {
                "on the model the rough end is small n: a small swing brings the ankle towards \
                 its singular pose and the foot's acceleration grows; "
            } else {
                ""
            }
        ),
    });
    Ok(rows)
}

/// The shape of three values in order: how they change from the first to the last.
fn shape(v: [f64; 3]) -> &'static str {
    match (v[1] > v[0], v[2] > v[1]) {
        (true, true) => "rises steadily",
        (true, false) => "rises, then falls",
        (false, true) => "falls, then rises",
        (false, false) => "falls steadily",
    }
}

/// Peak speed and acceleration of the thigh, shank and foot centres of mass [mm/s, mm/s²].
fn com_peaks(model: &DynamicModel, a: &CycleAnalysis) -> ([f64; 3], [f64; 3]) {
    let (mut v, mut acc) = ([0.0_f64; 3], [0.0_f64; 3]);
    for s in &a.samples {
        let (vel, ac) = com_motion(model, &s.pose, &s.segments);
        for i in 0..3 {
            v[i] = v[i].max(vel[i].norm() * 1000.0);
            acc[i] = acc[i].max(ac[i].norm() * 1000.0);
        }
    }
    (v, acc)
}

/// One row of the embedded cohort as (column → value).
fn cohort_row(subject: &str) -> anyhow::Result<std::collections::HashMap<String, f64>> {
    let mut r = csv::Reader::from_reader(rehabplan_fits::job::PAPER_COHORT_CSV.as_bytes());
    let header = r.headers()?.clone();
    for rec in r.records() {
        let rec = rec?;
        if rec.get(0) == Some(subject) {
            return Ok(header
                .iter()
                .zip(rec.iter())
                .filter_map(|(k, v)| v.parse().ok().map(|v| (k.to_string(), v)))
                .collect());
        }
    }
    anyhow::bail!("the embedded cohort has no subject {subject}")
}

/// Fig. 12: the workspace ring of one subject's measured ranges.
fn fig12(c: &Fig12, ankle_deg: (f64, f64)) -> anyhow::Result<Row> {
    let row = cohort_row(&c.subject)?;
    let get = |k: &str| {
        row.get(k).copied().ok_or_else(|| {
            anyhow::anyhow!("the embedded cohort's subject {} has no {k}", c.subject)
        })
    };
    let s = SubjectParams {
        height_cm: get("height_cm")?,
        weight_kg: get("weight_kg")?,
        thigh_mm: Some(get("thigh_mm")?),
        shank_mm: Some(get("shank_mm")?),
        ..SubjectParams::default()
    }
    .build()?;
    let rad = |(a, b): (f64, f64)| (a.to_radians(), b.to_radians());
    let w = workspace(
        [s.thigh_m, s.shank_m, s.foot_m],
        &JointRanges {
            hip: rad((get("hip_exp_min")?, get("hip_exp_max")?)),
            knee: rad((get("knee_exp_min")?, get("knee_exp_max")?)),
            ankle: rad(ankle_deg),
        },
        21,
    );
    let ankle = (w.ankle_radius_m.0 * 1000.0, w.ankle_radius_m.1 * 1000.0);
    let reach = (s.foot_m + Device::reference().crank_m) * 1000.0;
    let pedal = (w.pedal_radius_m.0 * 1000.0, w.pedal_radius_m.1 * 1000.0);
    Ok(Row {
        section: c.section.clone(),
        claim: format!(
            "workspace ring of subject {}'s measured ranges, inner / outer radius [mm]",
            c.subject
        ),
        article: format!("{:.0} / {:.0}", c.ring_mm.0, c.ring_mm.1),
        model: format!(
            "ankle about the hip {:.0} / {:.0}; pedal joint {:.0} / {:.0}",
            ankle.0, ankle.1, pedal.0, pedal.1
        ),
        difference: format!(
            "{:+.0} / {:+.0} (ankle)",
            ankle.0 - c.ring_mm.0,
            ankle.1 - c.ring_mm.1
        ),
        verdict: Verdict::of(near(&[ankle.0, ankle.1], &[c.ring_mm.0, c.ring_mm.1])),
        reason: format!(
            "about the hip the ankle's distance follows from the thigh-shank triangle over the \
             knee range; about the crank axis the ankle stays within foot + crank = {reach:.0} mm, \
             so neither centre gives {:.0} / {:.0}; the pedal radii take Fig. 6's ankle range \
             {:.2}-{:.2} deg (subject {}'s ankle was not measured)",
            c.ring_mm.0, c.ring_mm.1, ankle_deg.0, ankle_deg.1, c.subject
        ),
    })
}

/// Fig. 16: the ±5 cm move as the embedded error model predicts it, for the reference subject.
/// `n_deg`: the amplitude the article's cohort was measured at.
fn fig16(c: &Fig16, n_deg: f64) -> Vec<Row> {
    let model = ErrorModel::embedded();
    let s = Subject::reference();
    let d0 = Device::reference().distance_m * 1000.0;
    let at = |j: Joint, d: f64| {
        model
            .predict(
                j,
                &PatientFeatures {
                    height_cm: s.height_m * 100.0,
                    weight_kg: s.weight_kg,
                    n: n_deg,
                    distance_mm: d,
                },
            )
            .mean_pct
    };
    [
        (Joint::Hip, "hip", c.hip_reduction_pct, c.hip_moves.as_str()),
        (Joint::Knee, "knee", c.knee_reduction_pct, c.knee_moves.as_str()),
    ]
    .into_iter()
    .map(|(j, name, want, moves)| {
        let step = if moves == "closer" { -c.distance_change_mm } else { c.distance_change_mm };
        let change = at(j, d0 + step) - at(j, d0);
        let source = model.effect_source(j, Feature::DistanceMm);
        Row {
            section: c.section.clone(),
            claim: format!(
                "{name} error change when the seat moves {:.0} mm {moves} [points]",
                c.distance_change_mm
            ),
            article: format!("-{want}"),
            model: format!("{change:+.2} (distance effect from the {})", source.as_str()),
            difference: format!("{:+.2}", change + want),
            verdict: match source {
                EffectSource::Prior => Verdict::ByConstruction,
                _ => Verdict::of((change + want).abs() <= EFFECT_TOLERANCE_PCT),
            },
            reason: if source == EffectSource::Prior {
                "the cohort never varies the distance, so this effect is the prior, which was taken \
                 from Fig. 16 itself: a restatement, not an independent check (the article's text \
                 also contradicts itself on the direction; DESIGN §5)"
                    .to_string()
            } else {
                "the effect was learnt from the cohort's distances".to_string()
            },
        }
    })
    .collect()
}

fn rows() -> anyhow::Result<Vec<Row>> {
    let claims: Claims = serde_json::from_str(CLAIMS_JSON)?;
    let fit = fit_paper_cohort(&FitOptions::default())?;
    let mut rows = fig6(&claims.fig6)?;
    rows.extend(table_v(&fit));
    rows.extend(trends(&fit, &claims.figs14_15));
    rows.extend(sweep(
        &claims.fig7,
        &claims.fig8,
        &claims.fig9,
        claims.fig6.period_s,
    )?);
    rows.push(fig12(&claims.fig12, claims.fig6.ankle_deg)?);
    rows.extend(fig16(&claims.fig16, claims.fig6.n_deg));
    Ok(rows)
}

/// A table cell: pipes escaped, one line.
fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

/// Runs `reproduce` (exit 0: disagreements are findings, not failures).
pub fn run(a: &ReproduceArgs, out: &mut String) -> anyhow::Result<ExitCode> {
    let all = rows()?;
    let verdicts = [
        Verdict::Agrees,
        Verdict::Differs,
        Verdict::ByConstruction,
        Verdict::NoClaim,
    ];
    let count = |v: Verdict| all.iter().filter(|r| r.verdict == v).count();
    if a.json {
        let summary: serde_json::Map<String, serde_json::Value> = verdicts
            .iter()
            .map(|&v| (v.as_str().to_string(), json!(count(v))))
            .collect();
        let doc = json!({
            "summary": summary,
            "checks": all.iter().map(|r| json!({
                "section": r.section, "claim": r.claim, "article": r.article, "model": r.model,
                "difference": r.difference, "verdict": r.verdict.as_str(), "reason": r.reason,
            })).collect::<Vec<_>>(),
        });
        say!(out, "{}", serde_json::to_string_pretty(&doc)?);
        return Ok(ExitCode::SUCCESS);
    }
    say!(out, "# The article next to the model");
    say!(out);
    say!(
        out,
        "Reference subject (Table I), the calibrated device, the embedded cohort and error model; \
         the article's numbers from `planner/data/article_claims.json` and the cohort CSV. \
         Of {} rows: {} agree, {} differ, {} hold by construction (the model's input, or a prior \
         taken from the article), {} show a number where the article claims nothing.",
        all.len(),
        count(Verdict::Agrees),
        count(Verdict::Differs),
        count(Verdict::ByConstruction),
        count(Verdict::NoClaim)
    );
    let mut section = "";
    for r in &all {
        if r.section != section {
            section = &r.section;
            say!(out);
            say!(out, "## {section}");
            say!(out);
            say!(
                out,
                "| claim | article | model | difference | verdict | reason |"
            );
            say!(out, "|---|---|---|---|---|---|");
        }
        let verdict = match r.verdict {
            Verdict::Differs => "**differs**",
            v => v.as_str(),
        };
        say!(
            out,
            "| {} | {} | {} | {} | {} | {} |",
            cell(&r.claim),
            cell(&r.article),
            cell(&r.model),
            cell(&r.difference),
            verdict,
            cell(&r.reason)
        );
    }
    Ok(ExitCode::SUCCESS)
}
