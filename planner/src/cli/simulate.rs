//! `rehabplan simulate`: the training cycle of one subject on one device.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use rehabplan_model::cycle::{continuous_ranges, sampled_ranges, simulate_checked, Ranges, Sample};
use rehabplan_model::kinematics::{Linkage, ANKLE, CRANK, HIP, KNEE};
use rehabplan_model::{Cycle, Device, Subject};
use serde_json::{json, Value};

use super::args::{CycleArgs, DeviceArgs, SubjectArgs};
use super::output::{check_new_output, deg, write_atomic};

/// Flags of `rehabplan simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    subject: SubjectArgs,
    #[command(flatten)]
    device: DeviceArgs,
    #[command(flatten)]
    cycle: CycleArgs,
    /// Print one JSON document instead of the table.
    #[arg(long)]
    json: bool,
    /// Also write the samples to this CSV file (refused if it exists, unless --force).
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Replace the --csv file if it exists.
    #[arg(long)]
    force: bool,
}

/// A validated simulation request.
struct SimulationRequest {
    subject: Subject,
    device: Device,
    cycle: Cycle,
}

impl SimulationRequest {
    fn from_args(a: &SimulateArgs) -> rehabplan_model::Result<Self> {
        Ok(SimulationRequest {
            subject: a.subject.params().build()?,
            device: a.device.params()?.build()?,
            cycle: a.cycle.params().build()?,
        })
    }
}

/// The columns of one sample, in JSON key order (also the CSV header).
const SAMPLE_KEYS: [&str; 13] = [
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
];

fn sample_values(s: &Sample, link: &Linkage) -> [f64; 13] {
    let j = &s.joints;
    [
        s.t_s,
        j.angle[HIP].to_degrees(),
        j.angle[KNEE].to_degrees(),
        j.angle[ANKLE].to_degrees(),
        rehabplan_model::kinematics::wrap(s.pose.angles[CRANK]).to_degrees(),
        j.rate[HIP].to_degrees(),
        j.rate[KNEE].to_degrees(),
        j.rate[ANKLE].to_degrees(),
        s.segments.rate[CRANK].to_degrees(),
        j.acc[HIP].to_degrees(),
        j.acc[KNEE].to_degrees(),
        j.acc[ANKLE].to_degrees(),
        s.pose.closure_residual(link) * 1000.0,
    ]
}

/// Ranges as `{"hip": {"min_deg", "max_deg"}, …}`.
pub fn ranges_json(r: &Ranges) -> Value {
    let joint =
        |i: usize| json!({"min_deg": r.min[i].to_degrees(), "max_deg": r.max[i].to_degrees()});
    json!({"hip": joint(HIP), "knee": joint(KNEE), "ankle": joint(ANKLE)})
}

/// The subject as JSON (clinical units).
pub fn subject_json(s: &Subject) -> Value {
    json!({
        "height_cm": s.height_m * 100.0,
        "weight_kg": s.weight_kg,
        "thigh_mm": s.thigh_m * 1000.0,
        "shank_mm": s.shank_m * 1000.0,
        "foot_mm": s.foot_m * 1000.0,
        "scaling": s.scaling.as_str(),
        "scaling_table": rehabplan_model::subject::SCALING_TABLE,
    })
}

/// The device as JSON (clinical units).
pub fn device_json(d: &Device) -> Value {
    json!({
        "distance_mm": d.distance_m * 1000.0,
        "crank_height_mm": d.crank_height_m * 1000.0,
        "crank_mm": d.crank_m * 1000.0,
        "crank_phase_deg": d.crank_phase_rad.to_degrees(),
        "crank_direction": d.direction.as_str(),
    })
}

/// Runs `simulate`.
pub fn run(a: &SimulateArgs, out: &mut String) -> anyhow::Result<ExitCode> {
    if let Some(path) = &a.csv {
        check_new_output("csv", path, a.force)?;
    }
    let req = SimulationRequest::from_args(a)?;
    let link = Linkage::new(&req.subject, &req.device);
    let samples = simulate_checked(&link, &req.cycle, req.device.travel_m)?;
    let sampled = sampled_ranges(&samples);
    let continuous = continuous_ranges(&link, &req.cycle)?;
    let rows: Vec<[f64; 13]> = samples.iter().map(|s| sample_values(s, &link)).collect();

    if let Some(path) = &a.csv {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(SAMPLE_KEYS)?;
        for r in &rows {
            w.write_record(r.iter().map(|v| format!("{v:.9}")))?;
        }
        write_atomic(path, &w.into_inner()?)?;
    }

    if a.json {
        let samples_json: Vec<Value> = rows
            .iter()
            .map(|r| {
                Value::Object(
                    SAMPLE_KEYS
                        .iter()
                        .zip(r)
                        .map(|(k, v)| (k.to_string(), json!(v)))
                        .collect(),
                )
            })
            .collect();
        let doc = json!({
            "subject": subject_json(&req.subject),
            "device": device_json(&req.device),
            "cycle": {"n_deg": req.cycle.amplitude_rad.to_degrees(), "period_s": req.cycle.period_s, "steps": req.cycle.steps},
            "samples": samples_json,
            "ranges": ranges_json(&sampled),
            "continuous_ranges": ranges_json(&continuous),
        });
        say!(out, "{}", serde_json::to_string_pretty(&doc)?);
    } else {
        print_table(out, &req, &rows, &sampled, &continuous);
    }
    Ok(ExitCode::SUCCESS)
}

fn print_table(
    out: &mut String,
    req: &SimulationRequest,
    rows: &[[f64; 13]],
    sampled: &Ranges,
    cont: &Ranges,
) {
    let (s, d, c) = (&req.subject, &req.device, &req.cycle);
    say!(out,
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
        "{:>7} {:>8} {:>8} {:>8} {:>8} {:>9} {:>9} {:>9}",
        "t_s",
        "hip",
        "knee",
        "ankle",
        "crank",
        "hip/s",
        "knee/s",
        "ankle/s"
    );
    for r in rows {
        say!(
            out,
            "{:>7.3} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>9.2} {:>9.2} {:>9.2}",
            r[0],
            r[1],
            r[2],
            r[3],
            r[4],
            r[5],
            r[6],
            r[7]
        );
    }
    say!(
        out,
        "(angles in deg, rates in deg/s; --json or --csv for every column)"
    );
}
