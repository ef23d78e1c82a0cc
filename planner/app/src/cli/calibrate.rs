//! `rehabplan calibrate`: fit the unknown device geometry to observed joint ranges.

use std::process::ExitCode;

use clap::Args;
use rehabplan_model::calibration::{calibrate, CalibrationSettings, RangeTarget};
use rehabplan_model::error::short_number;
use rehabplan_model::{DeviceParams, ModelError};
use rehabplan_planner::report::RangesReport;
use serde::Serialize;

use super::args::{CycleArgs, SubjectArgs};
use super::report::json_document;

/// Flags of `rehabplan calibrate`. Defaults: the article's Fig. 6 at n = 10, T = 5 s, 50 steps.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    #[command(flatten)]
    subject: SubjectArgs,
    #[command(flatten)]
    cycle: CycleArgs,
    /// Crank length [mm] (default 131).
    #[arg(long, value_name = "MM")]
    crank_mm: Option<f64>,
    /// Sense of the crank rotation: ccw or cw (default ccw).
    #[arg(long, value_name = "ccw|cw")]
    crank_direction: Option<String>,
    /// Target knee range "MIN:MAX" [deg] (default 62.62:109.05, Fig. 6).
    #[arg(long, value_name = "MIN:MAX")]
    knee_deg: Option<String>,
    /// Target ankle range "MIN:MAX" [deg] (default 51.24:101.47, Fig. 6).
    #[arg(long, value_name = "MIN:MAX")]
    ankle_deg: Option<String>,
    /// Number of starts (default 12), 1–200; fewer are run when the search box has fewer
    /// scan points 50 mm or 30 deg apart (the report says how many).
    #[arg(long, value_name = "N")]
    starts: Option<usize>,
    /// Largest residual [deg] a calibration may leave, in (0, 180] (default 1): above it no
    /// geometry reproduces the ranges, the report says so and the exit code is 1.
    #[arg(long, value_name = "DEG")]
    tolerance_deg: Option<f64>,
    /// Print one JSON document instead of the table.
    #[arg(long)]
    json: bool,
}

fn range(
    field: &'static str,
    text: &Option<String>,
    default: (f64, f64),
) -> Result<(f64, f64), ModelError> {
    let Some(text) = text else { return Ok(default) };
    let bad = || ModelError::Invalid {
        field,
        value: text.clone(),
        allowed: "must be MIN:MAX in degrees with 0 < MIN < MAX < 180".to_string(),
    };
    let (a, b) = text.split_once(':').ok_or_else(bad)?;
    let (a, b): (f64, f64) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if a.is_finite() && b.is_finite() && 0.0 < a && a < b && b < 180.0 {
        Ok((a, b))
    } else {
        Err(bad())
    }
}

/// Runs `calibrate`.
pub fn run(a: &CalibrateArgs, out: &mut String) -> anyhow::Result<ExitCode> {
    let subject = a.subject.params().build()?;
    let cycle = a.cycle.params().build()?;
    let d = RangeTarget::default();
    let target = RangeTarget {
        knee_deg: range("knee_deg", &a.knee_deg, d.knee_deg)?,
        ankle_deg: range("ankle_deg", &a.ankle_deg, d.ankle_deg)?,
    };
    let mut base = DeviceParams::default();
    if let Some(c) = a.crank_mm {
        base.crank_mm = c;
    }
    let mut settings = CalibrationSettings::default();
    if let Some(dir) = &a.crank_direction {
        settings.direction = dir.parse()?;
    }
    if let Some(n) = a.starts {
        if !(1..=200).contains(&n) {
            return Err(ModelError::OutOfRange {
                field: "starts",
                value: n as f64,
                allowed: "must be a whole number in [1, 200]".to_string(),
            }
            .into());
        }
        settings.starts = n;
    }
    if let Some(t) = a.tolerance_deg {
        settings.tolerance_deg = t;
    }
    // validate the crank before the search
    base.build()?;
    let r = calibrate(&subject, &base, &cycle, &target, &settings)?;
    let dev = &r.device;
    if a.json {
        let [knee_min, knee_max, ankle_min, ankle_max] = r.best.residuals.to_array();
        let report = CalibrationReportDoc {
            distance_mm: dev.distance_mm,
            crank_height_mm: dev.crank_height_mm,
            crank_phase_deg: dev.crank_phase_deg,
            crank_direction: dev.crank_direction.as_str(),
            max_residual_deg: r.best.max_residual(),
            residuals_deg: Residuals {
                knee_min,
                knee_max,
                ankle_min,
                ankle_max,
            },
            condition_number: r.condition_number,
            solutions_found: r.solutions_found,
            starts: r.starts_run,
            converged: r.solutions.len(),
            tolerance_deg: settings.tolerance_deg,
            matched: r.matched,
            ranges: RangesReport::of(&r.ranges),
        };
        say!(out, "{}", json_document(&report)?);
    } else {
        say!(
            out,
            "{} ({} starts run{}, {} converged)",
            if r.matched {
                "calibrated geometry"
            } else {
                "NOT calibrated: the closest geometry found, which does not reproduce the ranges"
            },
            r.starts_run,
            if r.starts_run < settings.starts {
                format!(
                    " of {} asked: the box has no more scan points 50 mm or 30 deg apart",
                    settings.starts
                )
            } else {
                String::new()
            },
            r.solutions.len()
        );
        say!(out, "  distance_mm      {:>9.2}", dev.distance_mm);
        say!(out, "  crank_height_mm  {:>9.2}", dev.crank_height_mm);
        say!(out, "  crank_phase_deg  {:>9.3}", dev.crank_phase_deg);
        say!(
            out,
            "  crank_direction  {:>9}",
            dev.crank_direction.as_str()
        );
        say!(out, "residuals [deg] (simulated - target)");
        let names = ["knee min", "knee max", "ankle min", "ankle max"];
        for (n, v) in names.iter().zip(r.best.residuals.to_array()) {
            say!(out, "  {n:<10} {v:>+8.3}");
        }
        say!(out, "max residual     {:.3} deg", r.best.max_residual());
        say!(
            out,
            "condition number {:.2} (residual Jacobian, 4 x 3)",
            r.condition_number
        );
        say!(
            out,
            "solutions found  {} distinct within {} deg",
            r.solutions_found,
            short_number(settings.tolerance_deg)
        );
    }
    if r.matched {
        Ok(ExitCode::SUCCESS)
    } else {
        tell!(
            "error: calibration failed: the largest residual, {:.3} deg, exceeds --tolerance-deg {}: no geometry in the search box reproduces these ranges",
            r.best.max_residual(),
            short_number(settings.tolerance_deg)
        );
        Ok(ExitCode::from(1))
    }
}

/// The document of `calibrate --json`.
#[derive(Serialize)]
struct CalibrationReportDoc {
    distance_mm: f64,
    crank_height_mm: f64,
    crank_phase_deg: f64,
    crank_direction: &'static str,
    max_residual_deg: f64,
    residuals_deg: Residuals,
    condition_number: f64,
    solutions_found: usize,
    /// The starts run (fewer than asked when the box has fewer scan points apart).
    starts: usize,
    /// The starts that converged.
    converged: usize,
    tolerance_deg: f64,
    /// Whether the best geometry is within `tolerance_deg` of every target (else exit 1).
    matched: bool,
    ranges: RangesReport,
}

/// Simulated minus target range ends [deg].
#[derive(Serialize)]
struct Residuals {
    knee_min: f64,
    knee_max: f64,
    ankle_min: f64,
    ankle_max: f64,
}
