//! `rehabplan simulate`: the training cycle of one subject on one device, or a sweep over n.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use rehabplan_model::cycle::{continuous_ranges, sampled_ranges, with_closing_distances, Ranges};
use rehabplan_model::dynamics::DynamicModel;
use rehabplan_model::kinematics::{wrap, ANKLE, CRANK, HIP, KNEE};
use rehabplan_model::smoothness::{analyse, CycleAnalysis};
use rehabplan_model::{Cycle, CycleParams, Device, ModelError, Subject};
use rehabplan_planner::report::{
    peak_entries, BodiesReport, DeviceReport, PeaksReport, RangesReport, SubjectReport,
};
use serde::Serialize;

use crate::exports::mot::mot_file;

use super::args::{CycleArgs, DeviceArgs, SubjectArgs};
use super::output::{deg, Files};
use super::plots::draw_cycle;
use super::report::json_document;
use super::BadInput;

/// Flags of `rehabplan simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    subject: SubjectArgs,
    #[command(flatten)]
    device: DeviceArgs,
    #[command(flatten)]
    cycle: CycleArgs,
    /// Sweep the hip swing amplitude: START:END[:STEP] in degrees (e.g. 6:11), one row of
    /// peaks per n (the article's Figs 7–9 analysis).
    #[arg(long, value_name = "START:END[:STEP]")]
    sweep_n: Option<String>,
    /// Print one JSON document instead of the table.
    #[arg(long)]
    json: bool,
    /// Also write the samples to this CSV file (refused if it exists, unless --force).
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Also draw the cycle to this SVG file: joint angles, velocities, accelerations and the
    /// linkage at 8 poses (refused if it exists, unless --force).
    #[arg(long, value_name = "FILE")]
    svg: Option<PathBuf>,
    /// Also write the cycle to this OpenSim motion file (.mot): hip_flexion_r and
    /// knee_angle_r in gait2392's convention, and the shank-to-pedal-link angle (refused if it
    /// exists, unless --force).
    #[arg(long, value_name = "FILE")]
    mot: Option<PathBuf>,
    /// Replace the --csv, --svg and --mot files if they exist.
    #[arg(long)]
    force: bool,
}

/// A validated simulation request.
pub(super) struct SimulationRequest {
    pub(super) subject: Subject,
    pub(super) device: Device,
    pub(super) cycle: Cycle,
    sweep: Option<Vec<f64>>,
}

impl SimulationRequest {
    pub(super) fn from_args(a: &SimulateArgs) -> rehabplan_model::Result<Self> {
        Ok(SimulationRequest {
            subject: a.subject.params().build()?,
            device: a.device.params()?.build()?,
            cycle: a.cycle.params().build()?,
            sweep: a.sweep_n.as_deref().map(parse_sweep).transpose()?,
        })
    }
}

/// "START:END[:STEP]" → the amplitudes START, START + STEP, … ≤ END (at most 1000).
fn parse_sweep(text: &str) -> rehabplan_model::Result<Vec<f64>> {
    let bad = |why: &str| ModelError::Invalid {
        field: "sweep_n",
        value: text.to_string(),
        allowed: format!("must be START:END[:STEP] in degrees with {why}"),
    };
    let parts: Vec<f64> = text
        .split(':')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad("numbers"))?;
    let (start, end, step) = match parts[..] {
        [a, b] => (a, b, 1.0),
        [a, b, c] => (a, b, c),
        _ => return Err(bad("two or three numbers")),
    };
    // the amplitudes are values of --n: the same range
    let n = rehabplan_model::input_range::AMPLITUDE_DEG;
    if !(n.contains(start) && n.contains(end)) || end < start {
        return Err(bad(&format!(
            "START <= END, both {}",
            n.describe().trim_start_matches("a finite number ")
        )));
    }
    if step <= 0.0 || (end - start) / step > 999.0 {
        return Err(bad("STEP > 0 and at most 1000 rows"));
    }
    let count = ((end - start) / step + 1e-9).floor() as usize + 1;
    Ok((0..count).map(|i| start + step * i as f64).collect())
}

/// The columns of one sample, in JSON key order (also the CSV header).
const SAMPLE_KEYS: [&str; 17] = [
    "t_s",
    "hip_deg",
    "knee_deg",
    "ankle_deg",
    "crank_deg",
    "hip_vel_dps",
    "knee_vel_dps",
    "ankle_vel_dps",
    "crank_vel_dps",
    "hip_acc_dps2",
    "knee_acc_dps2",
    "ankle_acc_dps2",
    "closure_mm",
    "hip_torque_nm",
    "crank_torque_nm",
    "kinetic_j",
    "potential_j",
];

fn sample_rows(model: &DynamicModel, a: &CycleAnalysis) -> Vec<[f64; 17]> {
    a.samples
        .iter()
        .zip(&a.dynamics)
        .map(|(s, d)| {
            let j = &s.joints;
            [
                s.t_s,
                j.angle[HIP].to_degrees(),
                j.angle[KNEE].to_degrees(),
                j.angle[ANKLE].to_degrees(),
                wrap(s.pose.angles[CRANK]).to_degrees(),
                j.rate[HIP].to_degrees(),
                j.rate[KNEE].to_degrees(),
                j.rate[ANKLE].to_degrees(),
                s.segments.rate[CRANK].to_degrees(),
                j.acc[HIP].to_degrees(),
                j.acc[KNEE].to_degrees(),
                j.acc[ANKLE].to_degrees(),
                s.pose.closure_residual(&model.link) * 1000.0,
                d.torque_nm[0],
                d.torque_nm[1],
                d.kinetic_j,
                d.potential_j,
            ]
        })
        .collect()
}

/// Simulates and analyses, naming the distances that would close the loop on failure.
pub(super) fn analyse_checked(
    model: &DynamicModel,
    cycle: &Cycle,
    device: &Device,
) -> rehabplan_model::Result<CycleAnalysis> {
    analyse(model, cycle)
        .map_err(|e| with_closing_distances(e, &model.link, cycle, device.travel_m))
}

/// Runs `simulate`.
pub fn run(a: &SimulateArgs, out: &mut String) -> anyhow::Result<ExitCode> {
    if a.sweep_n.is_some() && a.cycle.n.is_some() {
        return Err(BadInput(
            "--n is not allowed with --sweep-n: the sweep gives the amplitudes".to_string(),
        )
        .into());
    }
    let mut files = Files::new(a.force, &[]);
    for (flag, path) in [("--csv", &a.csv), ("--svg", &a.svg), ("--mot", &a.mot)] {
        if let Some(path) = path {
            if a.sweep_n.is_some() {
                return Err(BadInput(format!(
                    "{flag} is not allowed with --sweep-n: a sweep has one row of peaks per n (use --json)"
                ))
                .into());
            }
            files.output(flag, path)?;
        }
    }
    let req = SimulationRequest::from_args(a)?;
    let model = DynamicModel::new(&req.subject, &req.device);
    if let Some(ns) = &req.sweep {
        return sweep(&req, &model, ns, a.json, out);
    }
    let analysis = analyse_checked(&model, &req.cycle, &req.device)?;
    let sampled = sampled_ranges(&analysis.samples);
    let continuous = continuous_ranges(&model.link, &req.cycle)?;
    let rows = sample_rows(&model, &analysis);

    if let Some(path) = &a.csv {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(SAMPLE_KEYS)?;
        for r in &rows {
            w.write_record(r.iter().map(|v| format!("{v:.9}")))?;
        }
        files.write(path, &w.into_inner()?)?;
    }
    if let Some(path) = &a.svg {
        let s = &req.subject;
        let title = format!(
            "{:.1} cm, {:.1} kg; n = {} deg, T = {} s; d = {:.1} mm",
            s.height_m * 100.0,
            s.weight_kg,
            req.cycle.amplitude_rad.to_degrees(),
            req.cycle.period_s,
            req.device.distance_m * 1000.0
        );
        let svg = draw_cycle(&model.link, &analysis.samples, &title)?;
        files.write(path, svg.as_bytes())?;
    }
    if let Some(path) = &a.mot {
        let name = path.file_stem().map(|s| s.to_string_lossy());
        let mot = mot_file(name.as_deref().unwrap_or(""), &analysis.samples);
        files.write(path, mot.as_bytes())?;
    }
    files.commit()?;

    if a.json {
        let report = SimulateReport {
            setup: SetupReport::of(&req, &model),
            samples: rows.iter().map(|r| SampleReport(r)).collect(),
            ranges: RangesReport::of(&sampled),
            continuous_ranges: RangesReport::of(&continuous),
            peaks: PeaksReport(analysis.peaks),
        };
        say!(out, "{}", json_document(&report)?);
    } else {
        print_header(out, &req);
        print_table(out, &rows, &sampled, &continuous);
        say!(out);
        say!(out, "peaks");
        for (name, v) in peak_entries(&analysis.peaks) {
            say!(out, "  {name:<24} {v:>10.3}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// What was simulated: subject, device, cycle and the bodies' mass properties.
#[derive(Serialize)]
struct SetupReport {
    subject: SubjectReport,
    device: DeviceReport,
    cycle: CycleReport,
    bodies: BodiesReport,
}

/// The cycle: amplitude [deg], period [s] and steps.
#[derive(Serialize)]
struct CycleReport {
    n_deg: f64,
    period_s: f64,
    steps: usize,
}

impl SetupReport {
    fn of(req: &SimulationRequest, model: &DynamicModel) -> SetupReport {
        let c = &req.cycle;
        SetupReport {
            subject: SubjectReport::of(&req.subject),
            device: DeviceReport::of(&req.device),
            cycle: CycleReport {
                n_deg: c.amplitude_rad.to_degrees(),
                period_s: c.period_s,
                steps: c.steps,
            },
            bodies: BodiesReport::of(&model.bodies),
        }
    }
}

/// One sample: every column of [`SAMPLE_KEYS`] by name.
struct SampleReport<'a>(&'a [f64]);

impl Serialize for SampleReport<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(SAMPLE_KEYS.iter().zip(self.0))
    }
}

/// The document of `simulate --json`.
#[derive(Serialize)]
struct SimulateReport<'a> {
    #[serde(flatten)]
    setup: SetupReport,
    samples: Vec<SampleReport<'a>>,
    ranges: RangesReport,
    continuous_ranges: RangesReport,
    peaks: PeaksReport,
}

/// One n of a sweep: its peaks, or why its loop cannot close.
#[derive(Serialize)]
struct SweepRow {
    n: f64,
    peaks: Option<PeaksReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
}

/// The document of `simulate --sweep-n --json`.
#[derive(Serialize)]
struct SweepReport {
    #[serde(flatten)]
    setup: SetupReport,
    sweep: Vec<SweepRow>,
}

/// The peaks of every n of the sweep; an n whose loop cannot close gets its reason instead.
fn sweep(
    req: &SimulationRequest,
    model: &DynamicModel,
    ns: &[f64],
    json: bool,
    out: &mut String,
) -> anyhow::Result<ExitCode> {
    let rows: Vec<(f64, Result<CycleAnalysis, ModelError>)> = ns
        .iter()
        .map(|&n| {
            let cycle = CycleParams {
                n_deg: n,
                period_s: req.cycle.period_s,
                samples: req.cycle.steps,
            }
            .build()
            .and_then(|c| analyse_checked(model, &c, &req.device));
            (n, cycle)
        })
        .collect();
    if json {
        let sweep = rows
            .iter()
            .map(|(n, r)| SweepRow {
                n: *n,
                peaks: r.as_ref().ok().map(|a| PeaksReport(a.peaks)),
                error: r.as_ref().err().map(ToString::to_string),
            })
            .collect();
        let report = SweepReport {
            setup: SetupReport::of(req, model),
            sweep,
        };
        say!(out, "{}", json_document(&report)?);
        return Ok(ExitCode::SUCCESS);
    }
    print_header(out, req);
    say!(out);
    say!(
        out,
        "{:>6} | {:>7} {:>7} {:>7} | {:>8} {:>8} {:>8} | {:>7} {:>7} | {:>7}",
        "n",
        "thigh",
        "shank",
        "foot",
        "thigh",
        "shank",
        "foot",
        "hip",
        "crank",
        "margin"
    );
    say!(
        out,
        "{:>6} | {:>23} | {:>26} | {:>15} | {:>7}",
        "[deg]",
        "segment vel [deg/s]",
        "segment acc [deg/s2]",
        "torque [N m]",
        "[deg]"
    );
    for (n, r) in &rows {
        match r {
            Ok(a) => {
                let p = &a.peaks;
                say!(
                    out,
                    "{:>6.2} | {:>7.1} {:>7.1} {:>7.1} | {:>8.1} {:>8.1} {:>8.1} | {:>7.2} {:>7.2} | {:>7.1}",
                    n,
                    p.segment_vel_dps[0], p.segment_vel_dps[1], p.segment_vel_dps[2],
                    p.segment_acc_dps2[0], p.segment_acc_dps2[1], p.segment_acc_dps2[2],
                    p.hip_torque_nm, p.crank_torque_nm, p.singularity_margin_deg
                );
            }
            Err(e) => say!(out, "{n:>6.2} | {e}"),
        }
    }
    say!(
        out,
        "(--json for every peak: joint and segment velocity, acceleration, jerk, torque rates)"
    );
    Ok(ExitCode::SUCCESS)
}

fn print_header(out: &mut String, req: &SimulationRequest) {
    let (s, d, c) = (&req.subject, &req.device, &req.cycle);
    say!(
        out,
        "subject  height {:.1} cm, weight {:.1} kg, thigh {:.1} mm, shank {:.1} mm, foot {:.1} mm ({})",
        s.height_m * 100.0,
        s.weight_kg,
        s.thigh_m * 1000.0,
        s.shank_m * 1000.0,
        s.foot_m * 1000.0,
        s.scaling.as_str()
    );
    say!(
        out,
        "device   distance {:.1} mm, crank height {:.1} mm, crank {:.1} mm, phase {:.2} deg, {}",
        d.distance_m * 1000.0,
        d.crank_height_m * 1000.0,
        d.crank_m * 1000.0,
        d.crank_phase_rad.to_degrees(),
        d.direction.as_str()
    );
    say!(
        out,
        "cycle    n = {} deg, T = {} s, {} steps ({} points)",
        c.amplitude_rad.to_degrees(),
        c.period_s,
        c.steps,
        c.steps + 1
    );
}

fn print_table(out: &mut String, rows: &[[f64; 17]], sampled: &Ranges, cont: &Ranges) {
    say!(out);
    say!(
        out,
        "{:<8}{:>22}{:>22}",
        "range",
        "sampled [deg]",
        "continuous [deg]"
    );
    for (name, i) in [("hip", HIP), ("knee", KNEE), ("ankle", ANKLE)] {
        say!(
            out,
            "{:<8}{:>22}{:>22}",
            name,
            format!("{} - {}", deg(sampled.min[i]), deg(sampled.max[i])),
            format!("{} - {}", deg(cont.min[i]), deg(cont.max[i]))
        );
    }
    say!(out);
    say!(
        out,
        "{:>7} {:>8} {:>8} {:>8} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "t_s",
        "hip",
        "knee",
        "ankle",
        "crank",
        "hip/s",
        "knee/s",
        "ankle/s",
        "tau_hip",
        "tau_crank"
    );
    for r in rows {
        say!(
            out,
            "{:>7.3} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.3}",
            r[0],
            r[1],
            r[2],
            r[3],
            r[4],
            r[5],
            r[6],
            r[7],
            r[13],
            r[14]
        );
    }
    say!(
        out,
        "(angles in deg, rates in deg/s, torques in N m; --json or --csv for every column)"
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweeps_parse_with_and_without_step() {
        assert_eq!(
            parse_sweep("6:11").unwrap(),
            vec![6.0, 7.0, 8.0, 9.0, 10.0, 11.0]
        );
        assert_eq!(parse_sweep("2:3:0.5").unwrap(), vec![2.0, 2.5, 3.0]);
        assert_eq!(
            parse_sweep("6").unwrap_err().to_string(),
            "sweep_n = \"6\" is not allowed: must be START:END[:STEP] in degrees with two or three numbers"
        );
        assert!(parse_sweep("8:6").is_err());
        assert!(parse_sweep("1:2:0").is_err());
    }
}
