//! `rehabplan plan`, `evaluate` and `batch` end to end.

use rehabplan_tests::{run, run_error, run_json, run_ok};

#[test]
fn plan_json_has_the_documented_keys_and_respects_the_cap() {
    let doc = run_json(&["plan", "--height-cm", "180", "--weight-kg", "78", "--json"]);
    for k in [
        "status",
        "n",
        "distance_mm",
        "objective",
        "bounds",
        "predicted_error_pct",
        "prediction_interval_pct",
        "ranges",
        "peaks",
        "binding",
        "effects_source",
        "iterations",
        "solve_us",
    ] {
        assert!(doc.get(k).is_some(), "missing {k}");
    }
    assert_eq!(doc["status"], "solved");
    assert!((doc["device"]["crank_mm"].as_f64().unwrap() - 131.0).abs() < 1e-9);
    let n = doc["n"].as_f64().unwrap();
    assert!((3.0..=7.0).contains(&n));
    assert!((doc["bounds"]["n"][1].as_f64().unwrap() - 7.0).abs() < 1e-12);
    for j in ["hip", "knee"] {
        let m = doc["predicted_error_pct"][j].as_f64().unwrap();
        let pi = &doc["prediction_interval_pct"][j];
        assert!(pi[0].as_f64().unwrap() < m && m < pi[1].as_f64().unwrap());
        // the article's cohort does not vary n or d: those effects come from the priors
        assert_eq!(doc["effects_source"][j]["distance_mm"], "prior");
    }
}

#[test]
fn evaluate_at_the_plan_gives_the_plan_objective() {
    let plan = run_json(&[
        "plan",
        "--height-cm",
        "177.5",
        "--weight-kg",
        "75",
        "--json",
    ]);
    let n = plan["n"].as_f64().unwrap().to_string();
    let d = plan["distance_mm"].as_f64().unwrap().to_string();
    let e = run_json(&[
        "evaluate",
        "--height-cm",
        "177.5",
        "--weight-kg",
        "75",
        "--n",
        &n,
        "--distance-mm",
        &d,
        "--json",
    ]);
    let (a, b) = (
        plan["objective"].as_f64().unwrap(),
        e["objective"].as_f64().unwrap(),
    );
    assert!((a - b).abs() <= 1e-9 * (1.0 + a), "plan {a}, evaluate {b}");
    assert_eq!(e["feasible"], true);
    assert_eq!(e["violations"].as_array().unwrap().len(), 0);
}

#[test]
fn evaluate_reports_broken_limits_by_how_much() {
    let e = run_json(&[
        "evaluate",
        "--height-cm",
        "177.5",
        "--weight-kg",
        "75",
        "--n",
        "8",
        "--distance-mm",
        "600",
        "--json",
    ]);
    assert_eq!(e["feasible"], false);
    let v = e["violations"].as_array().unwrap();
    let cap = v
        .iter()
        .find(|x| x["constraint"] == "n_max")
        .expect("the cap is broken");
    assert!((cap["amount"].as_f64().unwrap() - 1.0).abs() < 1e-9);
}

#[test]
fn plan_refuses_n_max_above_the_clinical_cap() {
    let err = run_error(
        &[
            "plan",
            "--height-cm",
            "177.5",
            "--weight-kg",
            "75",
            "--n-max",
            "8",
        ],
        2,
    );
    assert!(
        err.contains("--n-max 8 is not allowed") && err.contains("clinical cap"),
        "{err}"
    );
}

#[test]
fn an_infeasible_plan_exits_1_with_the_reason() {
    let out = run(&[
        "plan",
        "--height-cm",
        "177.5",
        "--weight-kg",
        "75",
        "--limit",
        "foot_acc_dps2=20",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["status"], "infeasible");
    assert_eq!(doc["reason"]["limit"], "foot_acc_dps2");
    assert!(doc["reason"]["sentence"]
        .as_str()
        .unwrap()
        .contains("foot's peak angular acceleration"));
}

#[test]
fn bad_plan_input_gives_one_line_and_exit_code_2() {
    for (args, want) in [
        (
            vec![
                "plan",
                "--height-cm",
                "177.5",
                "--weight-kg",
                "75",
                "--focus",
                "sideways",
            ],
            "--focus \"sideways\" is not allowed",
        ),
        (
            vec![
                "plan",
                "--height-cm",
                "177.5",
                "--weight-kg",
                "75",
                "--n-min",
                "0",
            ],
            "--n-min 0 is not allowed",
        ),
        (
            vec![
                "plan",
                "--height-cm",
                "177.5",
                "--weight-kg",
                "75",
                "--crank-direction",
                "up",
            ],
            "--crank-direction \"up\" is not allowed",
        ),
        (
            vec![
                "plan",
                "--height-cm",
                "177.5",
                "--weight-kg",
                "75",
                "--crank-height-mm",
                "-2000",
            ],
            "--crank-height-mm -2000 is not allowed",
        ),
        (
            vec![
                "plan",
                "--height-cm",
                "177.5",
                "--weight-kg",
                "75",
                "--limit",
                "foot_acc_dps2",
            ],
            "--limit \"foot_acc_dps2\" is not allowed",
        ),
        (
            vec![
                "plan",
                "--height-cm",
                "177.5",
                "--weight-kg",
                "75",
                "--distance-min-mm",
                "800",
                "--distance-max-mm",
                "700",
            ],
            "--distance-max-mm 700 is not allowed",
        ),
        (
            vec![
                "plan",
                "--height-cm",
                "177.5",
                "--weight-kg",
                "75",
                "--model",
                "/nonexistent/model.json",
            ],
            "/nonexistent/model.json",
        ),
        (
            vec![
                "evaluate",
                "--height-cm",
                "177.5",
                "--weight-kg",
                "75",
                "--n",
                "5",
            ],
            "--distance-mm",
        ),
        (
            vec![
                "evaluate",
                "--height-cm",
                "177.5",
                "--weight-kg",
                "75",
                "--n",
                "50",
                "--distance-mm",
                "600",
            ],
            "--n 50 is not allowed",
        ),
        (
            vec![
                "plan",
                "--height-cm",
                "177.5",
                "--weight-kg",
                "75",
                "--limit",
                "thigh_zzz_vel_dps=3",
            ],
            "--limit \"thigh_zzz_vel_dps=3\" is not allowed",
        ),
        (
            vec!["simulate", "--sweep-n", "6:8", "--csv", "sweep.csv"],
            "--csv is not allowed with --sweep-n",
        ),
    ] {
        let err = run_error(&args, 2);
        assert!(err.contains(want), "{args:?}: {err}");
    }
}

#[test]
fn batch_plans_every_row_keeps_rejects_and_never_overwrites() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("patients.csv");
    std::fs::write(
        &input,
        "patient,height_cm,weight_kg,focus,note\nA,180,78,balanced,x\nB,abc,60,,x\nC,190,77,knee,x\nD,175,64,sideways,x\n\nE,170\n",
    )
    .unwrap();
    let out = dir.path().join("plans.csv");
    let (i, o) = (input.to_str().unwrap(), out.to_str().unwrap());
    run_ok(&["batch", i, "--out", o]);
    let plans = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = plans.lines().collect();
    assert_eq!(lines.len(), 3, "{plans}");
    assert!(lines[0].starts_with("patient,status,n,distance_mm,objective,"));
    assert!(
        lines[1].starts_with("A,solved,") && lines[2].starts_with("C,solved,"),
        "{plans}"
    );
    let rejects = std::fs::read_to_string(dir.path().join("plans.rejects.csv")).unwrap();
    assert!(
        rejects.contains("line 3, column height_cm")
            && rejects.contains("focus = \"\"sideways\"\""),
        "{rejects}"
    );
    // a ragged row keeps its cells and its physical line (after a blank line)
    assert!(
        rejects.contains("7,\"line 7: the row has 2 fields, the header has 5\",E,170"),
        "{rejects}"
    );
    // nothing is overwritten: not the output, not the input
    let err = run_error(&["batch", i, "--out", o], 2);
    assert!(err.contains("already exists"), "{err}");
    let err = run_error(&["batch", i, "--out", o, "--rejects", o, "--force"], 2);
    assert!(err.contains("is also the --out file"), "{err}");
    let err = run_error(&["batch", i, "--out", i, "--force"], 2);
    assert!(err.contains("is the patients file"), "{err}");
    assert!(std::fs::read_to_string(&input)
        .unwrap()
        .starts_with("patient,height_cm"));
}

#[test]
fn reproduce_lists_the_article_checks() {
    let doc = run_json(&["reproduce", "--json"]);
    let checks = doc["checks"].as_array().unwrap();
    assert!(checks.len() >= 20, "{} checks", checks.len());
    for c in checks {
        for key in [
            "section",
            "claim",
            "article",
            "model",
            "difference",
            "reason",
        ] {
            assert!(!c[key].as_str().unwrap().is_empty(), "{key} empty in {c}");
        }
    }
    // the summary counts every row once, by its verdict
    let summary = doc["summary"].as_object().unwrap();
    let mut total = 0;
    for (verdict, n) in summary {
        let rows = checks
            .iter()
            .filter(|c| c["verdict"] == verdict.as_str())
            .count();
        assert_eq!(n.as_u64().unwrap() as usize, rows, "{verdict}");
        total += rows;
    }
    assert_eq!(total, checks.len());
    let find = |claim: &str| {
        checks
            .iter()
            .find(|c| c["claim"].as_str().unwrap().starts_with(claim))
            .unwrap_or_else(|| panic!("no check {claim}"))
    };
    // every group the issue names
    for section in [
        "Fig. 6",
        "Table V",
        "Figs 14-15",
        "Fig. 7",
        "Fig. 8",
        "Fig. 9",
        "Fig. 12",
        "Fig. 16",
    ] {
        assert!(
            checks
                .iter()
                .any(|c| c["section"].as_str().unwrap().contains(section)),
            "no {section} row"
        );
    }
    // the prescribed hip and the prior's restatement of Fig. 16 are no evidence either way
    assert_eq!(find("hip range at n = 10")["verdict"], "by construction");
    assert_eq!(
        find("hip error change when the seat moves")["verdict"],
        "by construction"
    );
    assert_eq!(find("hip error vs BMI")["verdict"], "no claim");
    assert_eq!(find("hip errors")["verdict"], "agrees");
    let knee = find("knee errors");
    assert_eq!(knee["verdict"], "differs");
    assert!(knee["model"]
        .as_str()
        .unwrap()
        .contains("subject 5: 5.98 vs 5.60"));
    // the model's own verdict on n <= 7, computed from the sweep
    let smooth = find("the amplitudes n whose motion is smooth");
    assert_eq!(smooth["article"], "n <= 7");
    assert!(smooth["model"]
        .as_str()
        .unwrap()
        .starts_with("every limit holds for n = "));
    // Fig. 7 names the amplitudes its velocities belong to: the first n whose loop closes
    let fig7 = find("the hip's angular velocity");
    // (on the reference setup the loop opens below n = 2)
    assert!(smooth["difference"]
        .as_str()
        .unwrap()
        .contains("n = 1-1.5: the loop does not close"));
    assert!(
        fig7["model"].as_str().unwrap().contains("for n = 2 -> 12"),
        "{fig7}"
    );
    // the Fig. 16 effect comes from the prior, and the row says so
    let hip16 = find("hip error change when the seat moves 50 mm");
    assert!(hip16["model"].as_str().unwrap().contains("from the prior"));
}

#[test]
fn reproduce_reads_the_article_numbers_from_the_embedded_claims_file() {
    let claims: serde_json::Value =
        serde_json::from_str(include_str!("../../planner/data/article_claims.json")).unwrap();
    let doc = run_json(&["reproduce", "--json"]);
    let checks = doc["checks"].as_array().unwrap();
    let article_of = |claim: &str| {
        checks
            .iter()
            .find(|c| c["claim"].as_str().unwrap().starts_with(claim))
            .unwrap_or_else(|| panic!("no check {claim}"))["article"]
            .as_str()
            .unwrap()
            .to_string()
    };
    let knee = &claims["fig6"]["knee_deg"];
    assert_eq!(
        article_of("knee range"),
        format!(
            "{:.2}-{:.2}",
            knee[0].as_f64().unwrap(),
            knee[1].as_f64().unwrap()
        )
    );
    let ring = &claims["fig12"]["ring_mm"];
    assert_eq!(
        article_of("workspace ring"),
        format!(
            "{:.0} / {:.0}",
            ring[0].as_f64().unwrap(),
            ring[1].as_f64().unwrap()
        )
    );
    let v = &claims["fig9"]["max_velocity"];
    assert_eq!(
        article_of("thigh / shank / foot peak angular velocity"),
        format!(
            "{:.1} / {:.1} / {:.1}",
            v[0].as_f64().unwrap(),
            v[1].as_f64().unwrap(),
            v[2].as_f64().unwrap()
        )
    );
}

#[test]
fn reproduce_prints_markdown_by_default() {
    let out = run_ok(&["reproduce"]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.starts_with("# The article next to the model"));
    assert!(text.contains("| claim | article | model | difference | verdict | reason |"));
    // every table row has the header's six cells
    for line in text
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| claim"))
    {
        assert_eq!(line.matches(" | ").count(), 5, "{line}");
    }
}

#[test]
fn a_fitted_model_file_drives_the_plan() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("model.json");
    let m = model.to_str().unwrap();
    run_ok(&["fit", "--out", m]);
    // the fit of the embedded cohort with the defaults is the embedded model: same plan
    let with_file = run_json(&[
        "plan",
        "--height-cm",
        "177.5",
        "--weight-kg",
        "75",
        "--model",
        m,
        "--json",
    ]);
    let embedded = run_json(&[
        "plan",
        "--height-cm",
        "177.5",
        "--weight-kg",
        "75",
        "--json",
    ]);
    for k in ["n", "distance_mm", "objective"] {
        let (a, b) = (
            with_file[k].as_f64().unwrap(),
            embedded[k].as_f64().unwrap(),
        );
        assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{k}: {a} vs {b}");
    }
    // an OLS model cannot see n or d (the cohort does not vary them): the effects are absent
    let ols = dir.path().join("ols.json");
    let o = ols.to_str().unwrap();
    run_ok(&[
        "fit",
        "--prior",
        "none",
        "--features",
        "height_cm,weight_kg",
        "--out",
        o,
    ]);
    let doc = run_json(&[
        "plan",
        "--height-cm",
        "177.5",
        "--weight-kg",
        "75",
        "--model",
        o,
        "--json",
    ]);
    assert_eq!(doc["effects_source"]["knee"]["distance_mm"], "absent");
}

#[test]
fn a_broken_model_file_is_one_line_of_bad_input_for_plan_and_batch() {
    let dir = tempfile::tempdir().unwrap();
    let good = include_str!("../../fits/data/paper_model.json");
    let patients = dir.path().join("patients.csv");
    std::fs::write(&patients, "height_cm,weight_kg\n180,78\n").unwrap();
    let cases = [
        ("missing.json", None),
        ("empty.json", Some(String::new())),
        ("not_json.json", Some("height_cm,weight_kg\n".to_string())),
        ("cut.json", Some(good[..good.len() / 2].to_string())),
        ("version.json", Some(with_version(good, 99))),
    ];
    for (name, text) in cases {
        let path = dir.path().join(name);
        if let Some(t) = &text {
            std::fs::write(&path, t).unwrap();
        }
        let m = path.to_str().unwrap();
        let line = run_error(
            &[
                "plan",
                "--height-cm",
                "177.5",
                "--weight-kg",
                "75",
                "--model",
                m,
            ],
            2,
        );
        assert!(line.contains(name), "{line}");
        let plans = dir.path().join("plans.csv");
        let line = run_error(
            &[
                "batch",
                patients.to_str().unwrap(),
                "--out",
                plans.to_str().unwrap(),
                "--model",
                m,
            ],
            2,
        );
        assert!(line.contains(name), "{line}");
        assert!(!plans.exists());
    }
}

#[test]
fn a_patient_outside_the_cohort_is_warned_that_the_errors_extrapolate() {
    // the article's cohort spans 167-190 cm and 54-77 kg
    let inside = run_json(&["plan", "--height-cm", "175", "--weight-kg", "65", "--json"]);
    let warned = |doc: &serde_json::Value, what: &str| {
        doc["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().starts_with(what))
    };
    assert!(
        !warned(&inside, "height") && !warned(&inside, "weight"),
        "{inside}"
    );
    // (on a 120 mm crank: with the default 131 mm one her ankle's arc stays above its limit)
    let short = run_json(&[
        "plan",
        "--height-cm",
        "158",
        "--weight-kg",
        "60",
        "--crank-mm",
        "120",
        "--json",
    ]);
    assert!(
        warned(
            &short,
            "height 158.0 cm is outside the cohort's 167.0-190.0 cm (6 rows)"
        ),
        "{short}"
    );
    assert!(!warned(&short, "weight"), "{short}");
    // batch carries the same warnings in its last column
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("p.csv");
    std::fs::write(&input, "patient,height_cm,weight_kg\nX,192,90\n").unwrap();
    let out = dir.path().join("plans.csv");
    run_ok(&[
        "batch",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let mut r = csv_rows(&out);
    let row = r.pop().unwrap();
    let w = &row["warnings"];
    assert!(
        w.contains("height 192.0 cm is outside") && w.contains("weight 90.0 kg is outside"),
        "{w}"
    );
}

/// A model file's text with another version number.
fn with_version(text: &str, version: u64) -> String {
    let mut v: serde_json::Value = serde_json::from_str(text).unwrap();
    v["version"] = serde_json::json!(version);
    v.to_string()
}

/// The rows of a CSV file as column → cell maps.
fn csv_rows(path: &std::path::Path) -> Vec<std::collections::HashMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header = r.headers().unwrap().clone();
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            header
                .iter()
                .zip(rec.iter())
                .map(|(h, c)| (h.to_string(), c.to_string()))
                .collect()
        })
        .collect()
}

#[test]
fn outputs_spelled_two_ways_are_one_file_and_stale_rejects_go_with_force() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("p.csv");
    std::fs::write(&input, "patient,height_cm,weight_kg\nA,180,78\nB,x,60\n").unwrap();
    let out = dir.path().join("x.csv");
    let same = dir.path().join(".").join("x.csv");
    let (i, o, s) = (
        input.to_str().unwrap(),
        out.to_str().unwrap(),
        same.to_str().unwrap(),
    );
    let line = run_error(&["batch", i, "--out", o, "--rejects", s], 2);
    assert!(line.contains("is also the --out file"), "{line}");
    assert!(!out.exists());
    let line = run_error(&["fit", "--out", o, "--svg", s], 2);
    assert!(line.contains("is also the --out file"), "{line}");
    assert!(!out.exists());
    // a run with a reject, then a clean one with --force: the old rejects must not stay
    run_ok(&["batch", i, "--out", o]);
    let rejects = dir.path().join("x.rejects.csv");
    assert!(rejects.exists());
    std::fs::write(&input, "patient,height_cm,weight_kg\nA,180,78\n").unwrap();
    run_ok(&["batch", i, "--out", o, "--force"]);
    assert!(!rejects.exists());
}

/// The plan's n and distance as given, and its tolerance box's corners.
fn dialled_and_corners(doc: &serde_json::Value) -> Vec<[f64; 2]> {
    let f = |v: &serde_json::Value| v.as_f64().expect("a number");
    let t = &doc["tolerance"];
    let mut points = vec![[f(&doc["n"]), f(&doc["distance_mm"])]];
    for n in [&t["n"][0], &t["n"][1]] {
        for d in [&t["distance_mm"][0], &t["distance_mm"][1]] {
            points.push([f(n), f(d)]);
        }
    }
    points
}

#[test]
fn a_plan_is_safe_as_dialled_over_its_whole_tolerance_box() {
    // the example: the continuous optimum sat on the foot's acceleration limit, and
    // the setting typed back as printed broke it
    for patient in [
        ["--height-cm", "200", "--weight-kg", "120", "--focus", "hip"],
        ["--height-cm", "172", "--weight-kg", "60", "--focus", "hip"],
        ["--height-cm", "190", "--weight-kg", "77", "--focus", "knee"],
    ] {
        let mut args = vec!["plan"];
        args.extend(patient);
        args.push("--json");
        let doc = run_json(&args);
        assert_eq!(doc["status"], "solved", "{patient:?}");
        let n = doc["n"].as_f64().unwrap();
        let d = doc["distance_mm"].as_f64().unwrap();
        // on the device's scales: 0.1 deg and 5 mm
        assert!(((n * 10.0).round() - n * 10.0).abs() < 1e-9, "n = {n}");
        assert!(((d / 5.0).round() - d / 5.0).abs() < 1e-9, "d = {d}");
        assert!(
            n + 0.05 <= 7.0 + 1e-9,
            "the box stays under the clinical cap"
        );
        let opt = &doc["continuous_optimum"];
        assert!((opt["n"].as_f64().unwrap() - n).abs() <= 2.0);
        for [n, d] in dialled_and_corners(&doc) {
            let (n, d) = (n.to_string(), d.to_string());
            let mut e = vec!["evaluate"];
            e.extend(patient);
            e.extend(["--n", &n, "--distance-mm", &d, "--json"]);
            let ev = run_json(&e);
            assert_eq!(
                ev["feasible"], true,
                "{patient:?} at n = {n}, d = {d}: {}",
                ev["violations"]
            );
        }
    }
}

/// Whether a text holds a non-finite number (`NaN`, `inf`) as a word.
fn non_finite(text: &str) -> bool {
    text.split(|c: char| !c.is_ascii_alphanumeric())
        .any(|w| matches!(w, "NaN" | "nan" | "inf" | "Infinity"))
}

#[test]
fn an_infeasible_patient_gets_advice_that_plans_when_applied_and_no_nan() {
    let args = ["plan", "--height-cm", "150", "--weight-kg", "48"];
    let out = run(&[&args[..], &["--json"]].concat());
    assert_eq!(out.status.code(), Some(1));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(!non_finite(&text) && !text.contains("null"), "{text}");
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(doc["status"], "infeasible");
    assert!(
        doc.get("n").is_none() && doc.get("distance_mm").is_none(),
        "no setting is shown"
    );
    let advice = doc["advice"].as_array().unwrap();
    assert!(!advice.is_empty(), "{text}");
    for a in advice {
        let mut applied: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        for (k, v) in a["flags"].as_object().unwrap() {
            applied.push(format!("--{}", k.replace('_', "-")));
            applied.push(v.as_f64().unwrap().to_string());
        }
        applied.push("--json".to_string());
        let refs: Vec<&str> = applied.iter().map(String::as_str).collect();
        let again = run_json(&refs);
        assert_eq!(again["status"], "solved", "{}: {refs:?}", a["sentence"]);
    }
    let plain = run(&args);
    let report = String::from_utf8(plain.stdout).unwrap();
    assert!(
        report.contains("nothing to set") && report.contains("advice"),
        "{report}"
    );
    assert!(!non_finite(&report), "{report}");
}

#[test]
fn plan_and_evaluate_require_the_patients_height_and_weight() {
    let err = run_error(&["plan", "--height-cm", "160"], 2);
    assert!(err.contains("--weight-kg is required"), "{err}");
    let err = run_error(
        &[
            "evaluate",
            "--weight-kg",
            "60",
            "--n",
            "5",
            "--distance-mm",
            "600",
        ],
        2,
    );
    assert!(err.contains("--height-cm is required"), "{err}");
}

#[test]
fn a_plans_limits_hold_on_a_densely_sampled_cycle_at_its_setting() {
    let patient = ["--height-cm", "172", "--weight-kg", "80"];
    let doc = run_json(&[&["plan"][..], &patient, &["--json"]].concat());
    assert_eq!(doc["status"], "solved");
    let (n, d) = (doc["n"].to_string(), doc["distance_mm"].to_string());
    let sim = run_json(
        &[
            &["simulate"][..],
            &patient,
            &[
                "--n",
                &n,
                "--distance-mm",
                &d,
                "--samples",
                "5000",
                "--json",
            ],
        ]
        .concat(),
    );
    let peaks = &sim["peaks"];
    let mut checked = 0;
    for c in doc["constraints"].as_array().unwrap() {
        let name = c["constraint"].as_str().unwrap();
        let Some(peak) = peaks.get(name).and_then(|v| v.as_f64()) else {
            continue;
        };
        let limit = c["limit"].as_f64().unwrap();
        match c["kind"].as_str().unwrap() {
            "max" => assert!(peak <= limit * (1.0 + 1e-9), "{name}: {peak} > {limit}"),
            _ => assert!(peak >= limit * (1.0 - 1e-9), "{name}: {peak} < {limit}"),
        }
        checked += 1;
    }
    assert!(checked >= 28, "only {checked} limits had a peak to compare");
}
