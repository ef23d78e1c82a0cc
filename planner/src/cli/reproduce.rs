//! `rehabplan reproduce`: the article's checkable claims next to what our model gives.

use std::process::ExitCode;

use clap::Args;
use rehabplan_fits::{fit_paper_cohort, FitOptions};
use rehabplan_model::cycle::{sampled_ranges, simulate};
use rehabplan_model::dynamics::DynamicModel;
use rehabplan_model::kinematics::{Linkage, ANKLE, HIP, KNEE};
use rehabplan_model::smoothness::analyse;
use rehabplan_model::workspace::{workspace, JointRanges};
use rehabplan_model::{CycleParams, Device, Subject, SubjectParams};
use serde_json::json;

/// Flags of `rehabplan reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Print one JSON document instead of the table.
    #[arg(long)]
    json: bool,
}

/// Peaks and radii count as agreeing within this relative distance of the article's figure
/// (the article's setup is not stated well enough to expect more).
const FIGURE_TOLERANCE: f64 = 0.10;

fn near(ours: &[f64], article: &[f64]) -> bool {
    ours.iter()
        .zip(article)
        .all(|(o, a)| (o - a).abs() <= FIGURE_TOLERANCE * a.abs())
}

/// One claim of the article and our number.
struct Check {
    source: &'static str,
    claim: &'static str,
    article: String,
    ours: String,
    agrees: bool,
}

fn pair(a: f64, b: f64) -> String {
    format!("{a:.2}-{b:.2}")
}

fn checks() -> anyhow::Result<Vec<Check>> {
    let mut out = Vec::new();
    let subject = Subject::reference();
    let device = Device::reference();
    let link = Linkage::new(&subject, &device);
    let r = sampled_ranges(&simulate(&link, &CycleParams::default().build()?)?);
    let deg = |i: usize| (r.min[i].to_degrees(), r.max[i].to_degrees());
    for (claim, i, want, tol) in [
        (
            "hip range at n = 10, T = 5 s, 50 steps [deg]",
            HIP,
            (80.02, 99.98),
            0.005,
        ),
        (
            "knee range (calibration target) [deg]",
            KNEE,
            (62.62, 109.05),
            0.5,
        ),
        (
            "ankle range (calibration target) [deg]",
            ANKLE,
            (51.24, 101.47),
            0.5,
        ),
    ] {
        let got = deg(i);
        out.push(Check {
            source: "Fig. 6",
            claim,
            article: pair(want.0, want.1),
            ours: pair(got.0, got.1),
            agrees: (got.0 - want.0).abs() <= tol && (got.1 - want.1).abs() <= tol,
        });
    }

    let fit = fit_paper_cohort(&FitOptions::default())?;
    for j in 0..2 {
        let stated: Vec<(String, f64, f64)> = fit
            .subjects
            .iter()
            .filter_map(|s| s.stated_pct[j].map(|st| (s.subject.clone(), st, s.err_pct[j])))
            .collect();
        let off: Vec<String> = stated
            .iter()
            .filter(|(_, st, got)| (st - got).abs() > 0.005)
            .map(|(s, st, got)| format!("subject {s}: {got:.2} vs {st:.2}"))
            .collect();
        out.push(Check {
            source: "Table V",
            claim: if j == 0 {
                "hip errors |delta max| from the ranges [%]"
            } else {
                "knee errors |delta max| from the ranges [%]"
            },
            article: format!("{} stated values", stated.len()),
            ours: if off.is_empty() {
                format!("all {} reproduced to 0.01", stated.len())
            } else {
                format!(
                    "{} of {} reproduced; {}",
                    stated.len() - off.len(),
                    stated.len(),
                    off.join(", ")
                )
            },
            agrees: off.is_empty(),
        });
        for (k, feat, want) in [
            (0, "height", if j == 0 { -1.0 } else { 1.0 }),
            (1, "weight", if j == 0 { -1.0 } else { 1.0 }),
        ] {
            let u = &fit.univariate[j][k];
            let slope = u.slope.unwrap_or(f64::NAN);
            out.push(Check {
                source: "Figs 14-15",
                claim: match (j, k) {
                    (0, 0) => "hip error vs height: sign of the slope",
                    (0, _) => "hip error vs weight: sign of the slope",
                    (_, 0) => "knee error vs height: sign of the slope",
                    _ => "knee error vs weight: sign of the slope",
                },
                article: (if want < 0.0 { "falls" } else { "rises" }).to_string(),
                ours: format!(
                    "{slope:+.3} %/unit ({feat}), p = {:.3}",
                    u.p_value.unwrap_or(f64::NAN)
                ),
                agrees: slope * want > 0.0,
            });
        }
    }

    let model = DynamicModel::new(&subject, &device);
    let peaks = |n: f64| -> anyhow::Result<_> {
        let c = CycleParams {
            n_deg: n,
            samples: 200,
            ..CycleParams::default()
        }
        .build()?;
        Ok(analyse(&model, &c)?.peaks)
    };
    let p7 = peaks(7.0)?;
    for (claim, article, ours) in [
        (
            "thigh/shank/foot peak angular velocity at n = 7 [deg/s]",
            [52.0, 130.0, 150.0],
            p7.segment_vel_dps,
        ),
        (
            "thigh/shank/foot peak angular acceleration at n = 7 [deg/s2]",
            [68.0, 163.0, 219.0],
            p7.segment_acc_dps2,
        ),
    ] {
        out.push(Check {
            source: "§4.3, Fig. 9",
            claim,
            article: format!("{} / {} / {}", article[0], article[1], article[2]),
            ours: format!("{:.1} / {:.1} / {:.1}", ours[0], ours[1], ours[2]),
            agrees: near(&ours, &article),
        });
    }
    let (k6, k9, k11) = (
        peaks(6.0)?.joint_acc_dps2[1],
        peaks(9.0)?.joint_acc_dps2[1],
        peaks(11.0)?.joint_acc_dps2[1],
    );
    out.push(Check {
        source: "§4.3, Fig. 8",
        claim: "knee peak angular acceleration for n = 6, 9, 11 [deg/s2]",
        article: "40 -> 93 -> 32 (rises to n = 9, then falls)".to_string(),
        ours: format!("{k6:.1} -> {k9:.1} -> {k11:.1}"),
        agrees: k9 > k6 && k11 < k9,
    });

    let s4 = SubjectParams {
        height_cm: 175.0,
        weight_kg: 64.0,
        thigh_mm: Some(480.0),
        shank_mm: Some(400.0),
        ..SubjectParams::default()
    }
    .build()?;
    let rad = |d: f64| d.to_radians();
    let w = workspace(
        [s4.thigh_m, s4.shank_m, s4.foot_m],
        &JointRanges {
            hip: (rad(76.32), rad(108.54)),
            knee: (rad(79.61), rad(102.37)),
            ankle: (rad(51.24), rad(101.47)),
        },
        21,
    );
    out.push(Check {
        source: "Fig. 12",
        claim: "workspace ring of subject 4's measured ranges, inner/outer radius [mm]",
        article: "130 / 612".to_string(),
        ours: format!(
            "ankle about the hip {:.0} / {:.0}",
            w.ankle_radius_m.0 * 1000.0,
            w.ankle_radius_m.1 * 1000.0
        ),
        agrees: near(
            &[w.ankle_radius_m.0 * 1000.0, w.ankle_radius_m.1 * 1000.0],
            &[130.0, 612.0],
        ),
    });
    Ok(out)
}

/// Runs `reproduce` (exit 0: disagreements are findings, not failures).
pub fn run(a: &ReproduceArgs, out: &mut String) -> anyhow::Result<ExitCode> {
    let all = checks()?;
    if a.json {
        let doc = json!({"checks": all.iter().map(|c| json!({
            "source": c.source, "claim": c.claim, "article": c.article, "ours": c.ours, "agrees": c.agrees,
        })).collect::<Vec<_>>()});
        say!(out, "{}", serde_json::to_string_pretty(&doc)?);
        return Ok(ExitCode::SUCCESS);
    }
    for c in &all {
        say!(
            out,
            "{} {:<13} {}",
            if c.agrees { "agrees   " } else { "DIFFERS  " },
            c.source,
            c.claim
        );
        say!(out, "{:>24} article: {}", "", c.article);
        say!(out, "{:>24} ours:    {}", "", c.ours);
    }
    say!(
        out,
        "(the calibrated device, the reference subject, the embedded cohort; see DESIGN.md)"
    );
    Ok(ExitCode::SUCCESS)
}
