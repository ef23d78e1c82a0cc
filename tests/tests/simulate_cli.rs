//! `rehabplan simulate` and `rehabplan calibrate` end to end.

use rehabplan_tests::{run, run_error, run_json};

fn range(doc: &serde_json::Value, key: &str, joint: &str) -> (f64, f64) {
    let r = &doc[key][joint];
    (
        r["min_deg"].as_f64().unwrap(),
        r["max_deg"].as_f64().unwrap(),
    )
}

#[test]
fn reference_cycle_reproduces_the_article_fig6_ranges() {
    let doc = run_json(&["simulate", "--n", "10", "--samples", "50", "--json"]);
    let hip = range(&doc, "ranges", "hip");
    assert!(
        (hip.0 - 80.02).abs() < 0.005 && (hip.1 - 99.98).abs() < 0.005,
        "{hip:?}"
    );
    for (joint, want) in [("knee", (62.62, 109.05)), ("ankle", (51.24, 101.47))] {
        let got = range(&doc, "ranges", joint);
        assert!(
            (got.0 - want.0).abs() <= 0.5 && (got.1 - want.1).abs() <= 0.5,
            "{joint}: {got:?} vs Fig. 6 {want:?}"
        );
    }
    let cont = range(&doc, "continuous_ranges", "hip");
    assert!((cont.0 - 80.0).abs() < 1e-9 && (cont.1 - 100.0).abs() < 1e-9);
    let samples = doc["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 51);
    for s in samples {
        assert!(s["closure_mm"].as_f64().unwrap() <= 1e-9);
    }
}

#[test]
fn simulate_json_has_the_documented_keys() {
    let doc = run_json(&["simulate", "--json", "--samples", "4"]);
    for k in [
        "height_cm",
        "weight_kg",
        "thigh_mm",
        "shank_mm",
        "foot_mm",
        "scaling",
    ] {
        assert!(doc["subject"].get(k).is_some(), "subject.{k}");
    }
    for k in [
        "distance_mm",
        "crank_height_mm",
        "crank_mm",
        "crank_phase_deg",
        "crank_direction",
    ] {
        assert!(doc["device"].get(k).is_some(), "device.{k}");
    }
    let keys = [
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
    for k in keys {
        assert!(doc["samples"][0][k].is_number(), "samples[0].{k}");
    }
    for k in ["masses_kg", "com_mm", "inertia_kgm2"] {
        assert_eq!(doc["bodies"][k].as_array().unwrap().len(), 4, "bodies.{k}");
    }
    assert!((doc["bodies"]["masses_kg"][0].as_f64().unwrap() - 10.59).abs() < 1e-12);
    for k in [
        "thigh_vel_dps",
        "foot_acc_dps2",
        "hip_torque_nm",
        "crank_torque_rate_nm_s",
        "singularity_margin_deg",
    ] {
        assert!(doc["peaks"][k].is_number(), "peaks.{k}");
    }
    assert_eq!(doc["samples"].as_array().unwrap().len(), 5);
}

#[test]
fn sweep_gives_one_row_per_n() {
    let doc = run_json(&["simulate", "--sweep-n", "6:11", "--json"]);
    let rows = doc["sweep"].as_array().unwrap();
    let ns: Vec<f64> = rows.iter().map(|r| r["n"].as_f64().unwrap()).collect();
    assert_eq!(ns, vec![6.0, 7.0, 8.0, 9.0, 10.0, 11.0]);
    // the hip's peak rate is 2πn/T exactly on the sampled cycle's crests only when sampled
    // there; the thigh's is bounded by it and grows with n
    let thigh: Vec<f64> = rows
        .iter()
        .map(|r| r["peaks"]["thigh_vel_dps"].as_f64().unwrap())
        .collect();
    assert!(thigh.windows(2).all(|w| w[0] < w[1]), "{thigh:?}");
    for (n, v) in ns.iter().zip(&thigh) {
        assert!(*v <= std::f64::consts::TAU * n / 5.0 + 1e-9);
    }
}

#[test]
fn csv_has_one_row_per_point_and_is_never_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cycle.csv");
    let p = path.to_str().unwrap();
    let out = run(&["simulate", "--samples", "10", "--csv", p]);
    assert!(out.status.success());
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(text.lines().count(), 12);
    assert!(text.starts_with("t_s,hip_deg,knee_deg,ankle_deg,crank_deg,"));
    let err = run_error(&["simulate", "--csv", p], 2);
    assert!(err.contains("already exists"), "{err}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
    assert!(run(&["simulate", "--samples", "20", "--csv", p, "--force"])
        .status
        .success());
    assert_eq!(std::fs::read_to_string(&path).unwrap().lines().count(), 22);
}

#[test]
fn mot_is_an_opensim_motion_file_of_the_cycle() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cycle.mot");
    let p = path.to_str().unwrap();
    let steps = 10;
    let out = run(&["simulate", "--samples", "10", "--mot", p]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let end = lines.iter().position(|l| *l == "endheader").unwrap();
    let header = &lines[..end];
    assert_eq!(header[0], "cycle", "the name is the file's stem");
    for key in ["version=1", "nRows=11", "nColumns=4", "inDegrees=yes"] {
        assert!(header.contains(&key), "{key} missing from {header:?}");
    }
    assert_eq!(
        lines[end + 1],
        "time\thip_flexion_r\tknee_angle_r\tshank_pedal_link_angle_r"
    );
    let rows: Vec<Vec<f64>> = lines[end + 2..]
        .iter()
        .map(|l| l.split('\t').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), steps + 1);
    assert!(rows.iter().all(|r| r.len() == 4));
    // the first row is the first sample of `simulate --json`, mapped
    let doc = run_json(&["simulate", "--samples", "10", "--json"]);
    let s = &doc["samples"][0];
    let want = [
        s["t_s"].as_f64().unwrap(),
        s["hip_deg"].as_f64().unwrap(),
        s["knee_deg"].as_f64().unwrap() - 180.0,
        s["ankle_deg"].as_f64().unwrap(),
    ];
    for (got, want) in rows[0].iter().zip(want) {
        assert!((got - want).abs() < 1e-6, "{:?} vs {want:?}", rows[0]);
    }
    assert!((rows[0][1] - 90.0).abs() < 1e-9 && rows[0][2] < 0.0);
    assert!(rows.windows(2).all(|w| w[0][0] < w[1][0]));
    // like --csv: never overwritten without --force, refused with a sweep
    let err = run_error(&["simulate", "--mot", p], 2);
    assert!(
        err.contains("--mot") && err.contains("already exists"),
        "{err}"
    );
    let err = run_error(&["simulate", "--sweep-n", "6:8", "--mot", p], 2);
    assert!(err.contains("--mot is not allowed with --sweep-n"), "{err}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
}

#[test]
fn bad_input_gives_one_line_and_exit_code_2() {
    let cases: &[(&[&str], &str)] = &[
        (
            &["--thigh-mm", "-3"],
            "--thigh-mm -3 is not allowed: must be a finite number in [200, 800]",
        ),
        (&["--shank-mm", "0"], "--shank-mm 0 is not allowed"),
        (&["--foot-mm", "NaN"], "--foot-mm NaN is not allowed"),
        (&["--crank-mm", "inf"], "--crank-mm inf is not allowed"),
        (
            &["--height-cm", "300"],
            "--height-cm 300 is not allowed: must be a finite number in [100, 230] cm",
        ),
        (&["--weight-kg", "5"], "--weight-kg 5 is not allowed"),
        (
            &["--n", "0"],
            "--n 0 is not allowed: must be a finite number in (0, 45] deg",
        ),
        (&["--n", "-2"], "--n -2 is not allowed"),
        (&["--period-s", "0"], "--period-s 0 is not allowed"),
        (&["--samples", "0"], "--samples 0 is not allowed"),
        (
            &["--crank-direction", "up"],
            "--crank-direction \"up\" is not allowed: must be ccw or cw",
        ),
        (
            &["--distance-mm", "950"],
            "--distance-mm 950 is not allowed: must be within the seat travel, from --distance-min-mm 400 to --distance-max-mm 900",
        ),
        (&["--sweep-n", "9:6"], "--sweep-n \"9:6\" is not allowed"),
        (&["--bogus"], "unexpected argument '--bogus'"),
    ];
    for (args, want) in cases {
        let mut full = vec!["simulate"];
        full.extend_from_slice(args);
        let err = run_error(&full, 2);
        assert!(err.contains(want), "{full:?}: {err}");
    }
}

#[test]
fn a_loop_that_cannot_close_names_the_crank_angle_and_the_distances_that_close() {
    let err = run_error(
        &["simulate", "--height-cm", "150", "--distance-mm", "900"],
        2,
    );
    assert!(
        err.contains("the loop cannot close at crank angle"),
        "{err}"
    );
    assert!(err.contains("a man-machine distance in ["), "{err}");
}

#[test]
fn calibrate_reaches_fig6_within_half_a_degree() {
    let doc = run_json(&["calibrate", "--json"]);
    for k in [
        "distance_mm",
        "crank_height_mm",
        "crank_phase_deg",
        "crank_direction",
        "max_residual_deg",
        "residuals_deg",
        "condition_number",
        "solutions_found",
        "ranges",
    ] {
        assert!(doc.get(k).is_some(), "{k}");
    }
    assert!(doc["max_residual_deg"].as_f64().unwrap() <= 0.5);
    assert!(doc["solutions_found"].as_u64().unwrap() >= 1);
    // the embedded device is this calibration's result
    let sim = run_json(&["simulate", "--json", "--samples", "1"]);
    for k in ["distance_mm", "crank_height_mm", "crank_phase_deg"] {
        let (a, b) = (doc[k].as_f64().unwrap(), sim["device"][k].as_f64().unwrap());
        assert!((a - b).abs() < 0.01, "{k}: calibrated {a}, embedded {b}");
    }
}
