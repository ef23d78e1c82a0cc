//! The training cycle as an OpenSim motion file (`.mot`, OpenSim's "Storage" text format).
//!
//! The file: a header (`name`, `version=1`, `nRows=` data rows, `nColumns=` columns counting
//! `time`, `inDegrees=yes`, free comment lines, `endheader`), a tab-separated column line, then
//! one tab-separated row per sample point (N + 1 rows for N steps, both ends of the cycle).
//!
//! # Coordinates (right leg, sagittal plane)
//!
//! rehabplan and OpenSim share the ground frame: x forward, y up, z to the subject's right, so
//! a counter-clockwise rotation seen from the right (our positive angle) is a positive rotation
//! about +z, the axis of OpenSim's `hip_flexion_r` and `knee_angle_r` in gait2392.
//!
//! | column | value | from rehabplan |
//! |---|---|---|
//! | `time` | t [s] | `Sample::t_s` |
//! | `hip_flexion_r` | thigh from the downward vertical, flexion (thigh forward) positive [deg] | hip = 90° + θ₁, unchanged |
//! | `knee_angle_r` | 0 straight, negative in flexion [deg] | wrap(ψ₂ − θ₁) = knee − 180° |
//! | `shank_pedal_link_angle_r` | rehabplan's "ankle" [deg] | ankle, unchanged |
//!
//! - **Hip.** OpenSim's `hip_flexion_r` is the femur's rotation about the pelvis frame's z axis,
//!   0 with the thigh along the pelvis's vertical (standing). rehabplan's hip is the thigh's
//!   angle from the downward vertical (DESIGN.md §3), positive with the thigh forward: the same
//!   number, no offset and no sign change, *if* the pelvis is upright (`pelvis_tilt` 0). The
//!   model does not know the seat's backrest; a reclined patient's hip flexion is larger by the
//!   recline angle. No pelvis column is written, so OpenSim keeps the model's default pelvis.
//! - **Knee.** gait2392's `knee_angle_r` turns the tibia about +z, range [−120°, 10°]: 0
//!   straight, negative in flexion (`gait2392_simbody.osim`, coordinate `knee_angle_r`, range
//!   `-2.094395102393 0.174532925199`; the same in gait2354). We write the shank's signed
//!   rotation from the thigh, wrap(ψ₂ − θ₁), which equals the interior knee angle − 180° for a
//!   knee that bends the anatomical way (the knee-up closure) and would show a hyperextension
//!   as positive instead of hiding it. **Rajagopal2015 differs**: its `knee_angle_r` range is
//!   [0, 2.0944] rad, positive in flexion; negate the column for that model.
//! - **Ankle.** rehabplan's "ankle" is the interior angle at the ankle between the shank and
//!   the foot *link*, the straight line from the ankle to the pedal joint (180° = collinear). It
//!   is not the anatomical ankle: OpenSim's `ankle_angle_r` (dorsiflexion positive, about an
//!   oblique talocrural axis) is measured against the foot's own frame, and where the pedal
//!   joint sits under the foot (so the offset between the link and the foot) is not in the
//!   model. No defensible `ankle_angle_r` follows, so none is written (OpenSim keeps the
//!   model's default, 0); the link angle is exported under its own name, which matches no
//!   OpenSim coordinate and so drives none.

use rehabplan_model::cycle::Sample;
use rehabplan_model::kinematics::{wrap, ANKLE, HIP, SHANK, THIGH};

/// The columns of the file, `time` first.
pub const COLUMNS: [&str; 4] = [
    "time",
    "hip_flexion_r",
    "knee_angle_r",
    "shank_pedal_link_angle_r",
];

/// The comment lines of the header (no `=` in them: readers take `key=value` lines as keys).
const COMMENTS: [&str; 5] = [
    "rehabplan training cycle: right leg, sagittal plane; angles in degrees, time in seconds",
    "hip_flexion_r: thigh from the downward vertical, flexion positive (pelvis assumed upright)",
    "knee_angle_r: gait2392 convention, 0 straight and negative in flexion (Rajagopal2015: negate)",
    "shank_pedal_link_angle_r: rehabplan's ankle, the interior angle between the shank and the ankle-to-pedal-joint link (180 collinear), not the anatomical ankle",
    "ankle_angle_r is not written: the link's offset from the foot's frame is not known",
];

/// The exported values of one sample, in [`COLUMNS`] order: time [s], hip flexion, knee angle
/// (gait2392) and the shank–pedal-link angle [deg].
pub fn coordinates(s: &Sample) -> [f64; 4] {
    let a = &s.pose.angles;
    [
        s.t_s,
        s.joints.angle[HIP].to_degrees(),
        wrap(a[SHANK] - a[THIGH]).to_degrees(),
        s.joints.angle[ANKLE].to_degrees(),
    ]
}

/// The motion file of `samples` (in time order) named `name`: its first line, with control
/// characters and `=` replaced (an empty name, or one a reader would take for the header's
/// end, becomes `rehabplan`).
pub fn mot_file(name: &str, samples: &[Sample]) -> String {
    let mut out = String::new();
    let mut line = |l: &str| {
        out.push_str(l);
        out.push('\n');
    };
    line(&header_name(name));
    line("version=1");
    line(&format!("nRows={}", samples.len()));
    line(&format!("nColumns={}", COLUMNS.len()));
    line("inDegrees=yes");
    line(&format!("rehabplan {}", env!("CARGO_PKG_VERSION")));
    for c in COMMENTS {
        line(c);
    }
    line("endheader");
    line(&COLUMNS.join("\t"));
    for s in samples {
        let [t, hip, knee, link] = coordinates(s);
        // time in its shortest exact form: rows stay strictly increasing for any step
        line(&format!("{t}\t{hip:.6}\t{knee:.6}\t{link:.6}"));
    }
    out
}

fn header_name(name: &str) -> String {
    let clean: String = name
        .chars()
        .map(|c| match c {
            '=' => '-',
            c if c.is_control() => ' ',
            c => c,
        })
        .collect();
    let clean = clean.trim();
    if clean.is_empty() || clean.to_ascii_lowercase().contains("endheader") {
        "rehabplan".to_string()
    } else {
        clean.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rehabplan_model::cycle::simulate;
    use rehabplan_model::kinematics::{Linkage, KNEE};
    use rehabplan_model::{CycleParams, DeviceParams, SubjectParams};

    fn reference_cycle(samples: usize) -> Vec<Sample> {
        let subject = SubjectParams::default().build().unwrap();
        let device = DeviceParams::default().build().unwrap();
        let cycle = CycleParams {
            n_deg: 10.0,
            period_s: 5.0,
            samples,
        }
        .build()
        .unwrap();
        simulate(&Linkage::new(&subject, &device), &cycle).unwrap()
    }

    /// (header lines up to `endheader`, column names, rows as numbers).
    fn parse(text: &str) -> (Vec<&str>, Vec<&str>, Vec<Vec<f64>>) {
        let mut lines = text.lines();
        let header: Vec<&str> = lines.by_ref().take_while(|l| *l != "endheader").collect();
        let columns = lines.next().unwrap().split('\t').collect();
        let rows = lines
            .map(|l| l.split('\t').map(|v| v.parse().unwrap()).collect())
            .collect();
        (header, columns, rows)
    }

    fn key<'a>(header: &[&'a str], k: &str) -> &'a str {
        header
            .iter()
            .find_map(|l| l.strip_prefix(k)?.strip_prefix('='))
            .unwrap_or_else(|| panic!("no {k}= in {header:?}"))
    }

    #[test]
    fn header_counts_match_the_rows_and_columns() {
        let samples = reference_cycle(50);
        let text = mot_file("cycle", &samples);
        let (header, columns, rows) = parse(&text);
        assert_eq!(header[0], "cycle");
        assert_eq!(key(&header, "version"), "1");
        assert_eq!(key(&header, "inDegrees"), "yes");
        assert_eq!(key(&header, "nRows").parse::<usize>().unwrap(), rows.len());
        assert_eq!(rows.len(), 51);
        assert_eq!(key(&header, "nColumns").parse::<usize>().unwrap(), 4);
        assert_eq!(columns, COLUMNS);
        assert!(rows.iter().all(|r| r.len() == columns.len()));
        // only the four keys carry `=`: the comments cannot be read as keys
        assert_eq!(header.iter().filter(|l| l.contains('=')).count(), 4);
        assert!(text.ends_with('\n'));
    }

    #[test]
    fn a_row_is_the_mapping_of_its_sample() {
        let samples = reference_cycle(50);
        let (_, _, rows) = parse(&mot_file("cycle", &samples));
        for k in [0, 13, 37] {
            let (s, r) = (&samples[k], &rows[k]);
            let j = s.joints.angle.map(f64::to_degrees);
            assert!((r[0] - s.t_s).abs() < 1e-12);
            // hip: the same angle from the downward vertical
            assert!((r[1] - j[HIP]).abs() < 1e-6, "{} vs {}", r[1], j[HIP]);
            // knee: interior − 180°, i.e. 0 straight and negative in flexion (gait2392)
            assert!(
                (r[2] - (j[KNEE] - 180.0)).abs() < 1e-6,
                "{} vs {}",
                r[2],
                j[KNEE]
            );
            assert!(r[2] < 0.0);
            // the link angle as rehabplan reports it
            assert!((r[3] - j[ANKLE]).abs() < 1e-6);
        }
        // t = 0: the thigh is horizontal (hip 90°), θ₁ = n·sin 0
        assert!((rows[0][1] - 90.0).abs() < 1e-9);
        // a quarter cycle later the thigh is n = 10° higher: more hip flexion
        assert!((rows[50 / 4 + 1][1] - 90.0) > 9.0);
    }

    #[test]
    fn time_strictly_increases() {
        for steps in [1, 3, 50, 1000] {
            let (_, _, rows) = parse(&mot_file("cycle", &reference_cycle(steps)));
            assert_eq!(rows.len(), steps + 1);
            assert!(rows.windows(2).all(|w| w[0][0] < w[1][0]), "{steps} steps");
            assert!((rows[steps][0] - 5.0).abs() < 1e-12);
        }
    }

    #[test]
    fn names_cannot_break_the_header() {
        assert_eq!(header_name("a\tb\nnRows=3"), "a b nRows-3");
        assert_eq!(header_name("  "), "rehabplan");
        assert_eq!(header_name("x EndHeader"), "rehabplan");
        let text = mot_file("two\nlines", &reference_cycle(2));
        assert!(text.starts_with("two lines\nversion=1\n"));
    }
}
