//! Simulates the article's training cycle (n = 10°, T = 5 s, 50 steps; DESIGN.md §4.2) for the
//! reference subject on the calibrated reference device, and prints the joint ranges (sampled as
//! the article samples them, and the continuous extremes) and the smoothness peaks.
//!
//! Run: `cargo run -p rehabplan-model --example simulate_cycle`

use rehabplan_model::cycle::{continuous_ranges, sampled_ranges};
use rehabplan_model::dynamics::DynamicModel;
use rehabplan_model::kinematics::{ANKLE, HIP, KNEE};
use rehabplan_model::smoothness::analyse;
use rehabplan_model::{CycleParams, DeviceParams, ModelError, SubjectParams};

fn main() -> Result<(), ModelError> {
    // Table I's reference subject (lengths scaled from 177.5 cm, 75 kg) and the embedded
    // calibrated device; change any field to simulate another patient or geometry
    let subject = SubjectParams::default().build()?;
    let device = DeviceParams::default().build()?;
    let cycle = CycleParams {
        n_deg: 10.0,
        period_s: 5.0,
        samples: 50,
    }
    .build()?;
    let model = DynamicModel::new(&subject, &device);
    let analysis = analyse(&model, &cycle)?;

    let sampled = sampled_ranges(&analysis.samples);
    let continuous = continuous_ranges(&model.link, &cycle)?;
    println!(
        "reference subject, device at d = {:.1} mm, h = {:.1} mm; n = 10 deg, T = 5 s, {} points",
        device.distance_m * 1000.0,
        device.crank_height_m * 1000.0,
        analysis.samples.len()
    );
    println!("joint   sampled range [deg]   continuous range [deg]");
    for (name, j) in [("hip", HIP), ("knee", KNEE), ("ankle", ANKLE)] {
        println!(
            "{name:<6} {:>7.2} - {:>7.2}       {:>7.2} - {:>7.2}",
            sampled.min[j].to_degrees(),
            sampled.max[j].to_degrees(),
            continuous.min[j].to_degrees(),
            continuous.max[j].to_degrees()
        );
    }

    // peaks over the sample points; joint arrays are hip, knee, ankle
    let p = &analysis.peaks;
    println!("peaks (hip, knee, ankle)");
    println!("  joint velocity     [deg/s]   {:>8.2?}", p.joint_vel_dps);
    println!("  joint acceleration [deg/s^2] {:>8.2?}", p.joint_acc_dps2);
    println!("  hip torque   {:.2} N m", p.hip_torque_nm);
    println!("  crank torque {:.2} N m", p.crank_torque_nm);
    println!(
        "  ankle singularity margin {:.2} deg",
        p.singularity_margin_deg
    );
    Ok(())
}
