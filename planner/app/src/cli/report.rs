//! JSON and table pieces shared by several commands.

/// A typed report as one pretty JSON document, keys in alphabetical order (through
/// `serde_json::Value`, whose maps sort them): the order every `--json` document has.
pub fn json_document<T: serde::Serialize>(report: &T) -> serde_json::Result<String> {
    serde_json::to_string_pretty(&serde_json::to_value(report)?)
}

use rehabplan_model::bodies::Bodies;
use rehabplan_model::cycle::Ranges;
use rehabplan_model::kinematics::{ANKLE, HIP, KNEE};
use rehabplan_model::smoothness::Peaks;
use rehabplan_model::{Device, Subject};
use serde_json::{json, Map, Value};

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

/// The bodies as `{"masses_kg": [4], "com_mm": [4], "inertia_kgm2": [4]}` (thigh, shank, foot,
/// crank; COM from the proximal joint; inertia about the COM).
pub fn bodies_json(b: &Bodies) -> Value {
    json!({
        "order": ["thigh", "shank", "foot", "crank"],
        "masses_kg": b.0.map(|x| x.mass_kg),
        "com_mm": b.0.map(|x| x.com_m * 1000.0),
        "inertia_kgm2": b.0.map(|x| x.inertia_kgm2),
        "gravity_m_s2": rehabplan_model::bodies::GRAVITY_M_S2,
    })
}

/// Every peak of a cycle under a name with its unit.
pub fn peak_entries(p: &Peaks) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    for (names, values, unit) in [
        (["hip", "knee", "ankle"], &p.joint_vel_dps, "vel_dps"),
        (["hip", "knee", "ankle"], &p.joint_acc_dps2, "acc_dps2"),
        (["hip", "knee", "ankle"], &p.joint_jerk_dps3, "jerk_dps3"),
        (["thigh", "shank", "foot"], &p.segment_vel_dps, "vel_dps"),
        (["thigh", "shank", "foot"], &p.segment_acc_dps2, "acc_dps2"),
        (
            ["thigh", "shank", "foot"],
            &p.segment_jerk_dps3,
            "jerk_dps3",
        ),
    ] {
        for (n, v) in names.iter().zip(values) {
            out.push((format!("{n}_{unit}"), *v));
        }
    }
    for (n, v) in [
        ("hip_torque_nm", p.hip_torque_nm),
        ("crank_torque_nm", p.crank_torque_nm),
        ("hip_torque_rate_nm_s", p.hip_torque_rate_nm_s),
        ("crank_torque_rate_nm_s", p.crank_torque_rate_nm_s),
        ("singularity_margin_deg", p.singularity_margin_deg),
    ] {
        out.push((n.to_string(), v));
    }
    out
}

/// The peaks as one JSON object (see [`peak_entries`]).
pub fn peaks_json(p: &Peaks) -> Value {
    Value::Object(
        peak_entries(p)
            .into_iter()
            .map(|(k, v)| (k, json!(v)))
            .collect::<Map<String, Value>>(),
    )
}
