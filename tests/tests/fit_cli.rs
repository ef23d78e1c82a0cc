//! `rehabplan fit` end to end: the article's cohort, bad files, rejects and model files.

use std::path::Path;
use std::process::{Command, Output};

use rehabplan_tests::binary;

use rehabplan_fits::job::PAPER_COHORT_CSV;
use rehabplan_fits::{ErrorModel, Feature, Joint};
use serde_json::Value;

fn fit_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(binary())
        .arg("fit")
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run rehabplan")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json_ok(dir: &Path, args: &[&str]) -> Value {
    let mut all = args.to_vec();
    all.push("--json");
    let o = fit_in(dir, &all);
    assert_eq!(o.status.code(), Some(0), "stderr: {}", stderr(&o));
    serde_json::from_slice(&o.stdout).expect("one JSON document on stdout")
}

/// Runs `fit FILE` on `content` and expects exit 2 with exactly `want` on stderr.
fn expect_bad_file(content: &[u8], want: &str) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("c.csv"), content).unwrap();
    let o = fit_in(dir.path(), &["c.csv"]);
    let got = stderr(&o);
    assert_eq!(
        got,
        format!("error: {want}\n"),
        "\n--- stderr ---\n{got}\n--- expected ---\nerror: {want}\n"
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(o.stdout.is_empty(), "nothing on stdout: {}", stdout(&o));
}

const TABLE_V_HIP: [f64; 6] = [7.25, 9.84, 8.20, 6.59, 2.13, 2.35];
const TABLE_V_KNEE: [f64; 6] = [1.70, 4.51, 5.79, 3.07, 5.60, 8.17];

#[test]
fn the_article_cohort_reproduces_table_v_and_flags_subject_5() {
    let dir = tempfile::tempdir().unwrap();
    let doc = json_ok(dir.path(), &[]);
    assert_eq!(doc["rows"], 6);
    assert_eq!(doc["rejected"], 0);
    assert_eq!(doc["metric"]["name"], "paper");
    let subjects = doc["subjects"].as_array().unwrap();
    assert_eq!(subjects.len(), 6);
    for (i, s) in subjects.iter().enumerate() {
        let hip = s["hip_err_pct"].as_f64().unwrap();
        let knee = s["knee_err_pct"].as_f64().unwrap();
        assert!(
            (hip - TABLE_V_HIP[i]).abs() <= 0.01,
            "subject {}: hip {hip}",
            i + 1
        );
        assert!((s["stated_hip_err_pct"].as_f64().unwrap() - TABLE_V_HIP[i]).abs() < 1e-9);
        if i == 4 {
            assert!((knee - 5.98).abs() < 0.005, "subject 5 knee {knee}");
            assert_eq!(s["agrees"], false);
        } else {
            assert!(
                (knee - TABLE_V_KNEE[i]).abs() <= 0.01,
                "subject {}: knee {knee}",
                i + 1
            );
            assert_eq!(s["agrees"], true);
        }
    }
    assert_eq!(doc["disagreement_count"], 1);
    // Figs 14–15: hip error falls with height and weight, knee error rises.
    for on in ["height", "weight"] {
        assert!(doc["univariate"]["hip"][on]["slope"].as_f64().unwrap() < 0.0);
        assert!(doc["univariate"]["knee"][on]["slope"].as_f64().unwrap() > 0.0);
    }
    for joint in ["hip", "knee"] {
        for on in ["height", "weight", "bmi"] {
            let u = &doc["univariate"][joint][on];
            for k in ["slope", "intercept", "r2", "p_value"] {
                assert!(u[k].is_f64(), "univariate.{joint}.{on}.{k}");
            }
            assert_eq!(u["ci95"].as_array().unwrap().len(), 2);
        }
        let m = &doc["model"][joint];
        for k in ["intercept", "height_cm", "weight_kg", "n", "distance_mm"] {
            assert!(
                m["coefficients"][k].is_f64(),
                "model.{joint}.coefficients.{k}"
            );
        }
        assert!(m["sigma_pct"].as_f64().unwrap() > 0.0);
        assert_eq!(m["covariance"].as_array().unwrap().len(), 5);
        assert_eq!(m["effect_source"]["n"], "prior");
        assert_eq!(m["effect_source"]["distance_mm"], "prior");
        assert_eq!(m["effect_source"]["height_cm"], "data");
    }
}

#[test]
fn the_text_report_names_the_disagreement() {
    let dir = tempfile::tempdir().unwrap();
    let o = fit_in(dir.path(), &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("  line 6 subject 5 knee: stated 5.60, computed 5.98\n"),
        "{text}"
    );
    assert!(
        text.contains("not varied by the data (slope = prior): n, distance_mm"),
        "{text}"
    );
}

const HEADER: &str = "subject,height_cm,weight_kg,hip_exp_min,hip_exp_max,knee_exp_min,knee_exp_max,hip_sim_min,hip_sim_max,knee_sim_min,knee_sim_max";
const ROW: &str = "1,170,65,78.2,112.3,76.4,110.9,80.02,99.98,70.54,109.01";

#[test]
fn bad_files_give_one_line_with_line_and_column_and_exit_2() {
    expect_bad_file(
        b"",
        "c.csv: line 1: the file is empty: expected a header naming the columns subject, height_cm, weight_kg, hip_exp_min, hip_exp_max, knee_exp_min, knee_exp_max",
    );
    expect_bad_file(
        format!("{HEADER}\n").as_bytes(),
        "c.csv: line 2: no data rows after the header",
    );
    expect_bad_file(
        b"subject,height_cm,hip_exp_min,hip_exp_max,knee_exp_min,knee_exp_max\n1,170,78,112,76,110\n",
        "c.csv: line 1: missing required column weight_kg (required: subject, height_cm, weight_kg, hip_exp_min, hip_exp_max, knee_exp_min, knee_exp_max)",
    );
    expect_bad_file(
        format!("{HEADER},weight_kg\n{ROW},70\n").as_bytes(),
        "c.csv: line 1, column 12: duplicate column \"weight_kg\" (also column 3)",
    );
    expect_bad_file(
        format!("{HEADER}\n{ROW}\n2,17O,65,78.2,112.3,76.4,110.9,80.02,99.98,70.54,109.01\n")
            .as_bytes(),
        "c.csv: line 3, column 2: height_cm = \"17O\" is not allowed: must be a number",
    );
    expect_bad_file(
        format!("{HEADER}\n{ROW}\n2,170,65,78.2,NaN,76.4,110.9,80.02,99.98,70.54,109.01\n").as_bytes(),
        "c.csv: line 3, column 5: hip_exp_max = NaN is not allowed: must be a finite number in (0, 180]",
    );
    expect_bad_file(
        format!("{HEADER}\n{ROW}\n{ROW}\n2,170,65,78.2,112.3,76.4\n").as_bytes(),
        "c.csv: line 4, column 7: the row has 6 fields but the header has 11 (knee_exp_max is missing)",
    );
    expect_bad_file(
        format!("{HEADER},bmi\n{ROW},30\n").as_bytes(),
        "c.csv: line 2, column 12: bmi = 30 is not allowed: must be within 0.15 of weight_kg / (height_cm/100)^2 = 22.49",
    );
}

#[test]
fn bom_and_crlf_files_are_read_like_the_plain_file() {
    let dir = tempfile::tempdir().unwrap();
    let crlf = PAPER_COHORT_CSV.replace('\n', "\r\n");
    std::fs::write(dir.path().join("plain.csv"), PAPER_COHORT_CSV).unwrap();
    std::fs::write(
        dir.path().join("bom.csv"),
        format!("\u{feff}{PAPER_COHORT_CSV}"),
    )
    .unwrap();
    std::fs::write(dir.path().join("crlf.csv"), format!("\u{feff}{crlf}")).unwrap();
    let plain = json_ok(dir.path(), &["plain.csv"]);
    for name in ["bom.csv", "crlf.csv"] {
        let doc = json_ok(dir.path(), &[name]);
        assert_eq!(doc["subjects"], plain["subjects"], "{name}");
        assert_eq!(doc["univariate"], plain["univariate"], "{name}");
        assert_eq!(
            doc["model"]["hip"]["coefficients"],
            plain["model"]["hip"]["coefficients"]
        );
    }
}

#[test]
fn skipped_rows_go_to_the_rejects_file_beside_the_output() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "{HEADER},colour\n{ROW},red\n2,180,75,78.2,112.3,76.4,110.9,80.02,99.98,70.54,x,blue\n3,175,70,79,111,75,108,80.02,99.98,70.54,109.01,green\n4,165,60,77,113,75,109,80.02,99.98,70.54,109.01,red\n5,185,80,78,112,76,110,80.02,99.98,70.54,109.01,red\n"
    );
    std::fs::write(dir.path().join("c.csv"), text).unwrap();
    let doc = json_ok(
        dir.path(),
        &[
            "c.csv",
            "--on-bad-row",
            "skip",
            "--out",
            "model.json",
            "--features",
            "height_cm,weight_kg",
        ],
    );
    assert_eq!(
        (doc["rows"].as_u64(), doc["rejected"].as_u64()),
        (Some(4), Some(1))
    );
    assert!(doc["notes"][0]
        .as_str()
        .unwrap()
        .contains("\"colour\" (column 12)"));
    let rejects = std::fs::read_to_string(dir.path().join("model.rejects.csv")).unwrap();
    let want = format!(
        "line,column,reason,{HEADER},colour\n3,11,\"knee_sim_max = \"\"x\"\" is not allowed: must be a number\",2,180,75,78.2,112.3,76.4,110.9,80.02,99.98,70.54,x,blue\n"
    );
    assert_eq!(
        rejects, want,
        "\n--- got ---\n{rejects}\n--- expected ---\n{want}"
    );
    let model = ErrorModel::load(&dir.path().join("model.json")).unwrap();
    assert_eq!(model.features(), &[Feature::HeightCm, Feature::WeightKg]);
    assert_eq!(model.rows(), 4);
    // The default is to fail on the bad row.
    let o = fit_in(dir.path(), &["c.csv"]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(
        stderr(&o),
        "error: c.csv: line 3, column 11: knee_sim_max = \"x\" is not allowed: must be a number\n"
    );
}

#[test]
fn model_files_are_never_overwritten_without_force_and_load_back() {
    let dir = tempfile::tempdir().unwrap();
    let o = fit_in(dir.path(), &["--out", "m.json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let model = ErrorModel::load(&dir.path().join("m.json")).unwrap();
    let embedded = ErrorModel::embedded();
    for j in Joint::ALL {
        for f in Feature::DEFAULT {
            let (a, b) = (
                model.coefficient(j, f).unwrap(),
                embedded.coefficient(j, f).unwrap(),
            );
            assert!((a - b).abs() <= 1e-9 * a.abs().max(1.0), "{a} vs {b}");
        }
    }
    let o = fit_in(dir.path(), &["--out", "m.json"]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(
        stderr(&o),
        "error: --out m.json already exists: choose another path or pass --force to replace it\n"
    );
    let o = fit_in(dir.path(), &["--out", "m.json", "--force"]);
    assert_eq!(o.status.code(), Some(0));
    // No temporary file is left behind.
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["m.json".to_string()]);
}

#[test]
fn bad_flags_and_unusable_requests_exit_2_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&[&str], &str); 5] = [
        (
            &["--metric", "best"],
            "--metric \"best\" is not allowed: must be paper, one of mean, max-end, min-end, worst (both joints), or hip=RULE,knee=RULE",
        ),
        (&["--prior", "flat"], "--prior \"flat\" is not allowed: must be paper or none"),
        (&["--on-bad-row", "ignore"], "--on-bad-row \"ignore\" is not allowed: must be fail or skip"),
        (
            &["--features", "height_cm,age"],
            "--features \"height_cm,age\" is not allowed: \"age\" is not a feature: must be a comma-separated list of height_cm, weight_kg, bmi, n, distance_mm",
        ),
        (
            &["--prior", "none"],
            "hip error model: n does not vary in the data (every row has n = 10), so with --prior none its effect cannot be estimated: use --prior paper or leave it out of --features",
        ),
    ];
    for (args, want) in cases {
        let o = fit_in(dir.path(), args);
        assert_eq!(stderr(&o), format!("error: {want}\n"), "{args:?}");
        assert_eq!(o.status.code(), Some(2), "{args:?}");
    }
    let o = fit_in(dir.path(), &["missing.csv"]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.starts_with("error: missing.csv: ") && err.lines().count() == 1,
        "{err}"
    );
}

#[test]
fn other_metrics_and_prior_none_on_varied_data() {
    let dir = tempfile::tempdir().unwrap();
    let worst = json_ok(dir.path(), &["--metric", "worst"]);
    assert_eq!(worst["metric"]["name"], "worst");
    // Subject 1: hip ends 2.21 % and 12.28 %, so the worst end is 12.28 %.
    let hip = worst["subjects"][0]["hip_err_pct"].as_f64().unwrap();
    assert!((hip - 12.28).abs() < 0.01, "{hip}");
    let doc = json_ok(dir.path(), &["--prior", "none", "--features", "height_cm"]);
    let slope = doc["model"]["hip"]["coefficients"]["height_cm"]
        .as_f64()
        .unwrap();
    let uni = doc["univariate"]["hip"]["height"]["slope"]
        .as_f64()
        .unwrap();
    assert!((slope - uni).abs() < 1e-9, "{slope} vs {uni}");
}

#[test]
fn a_cohort_too_small_for_its_features_is_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let cohort = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../fits/data/paper_cohort.csv"
    ))
    .unwrap();
    for rows in [1, 3] {
        let path = dir.path().join(format!("c{rows}.csv"));
        let text: Vec<&str> = cohort.lines().take(rows + 1).collect();
        std::fs::write(&path, text.join("\n")).unwrap();
        let err = rehabplan_tests::run_error(&["fit", path.to_str().unwrap()], 2);
        assert!(
            err.contains("cannot estimate the residual scatter") && err.contains("always suffice"),
            "{err}"
        );
    }
}

/// The Spark job's statistics of `tests/data/spark_cohort.csv` (600 generated rows, half of
/// them without simulated ranges: both tiers; 24 rejected, 6 broken on purpose and 18 whose
/// loop cannot close), made by
/// `python3 fits/spark/tools/gen_cohort.py 600 spark_cohort.csv --sims mixed --bad 97 --seed 7`
/// and `fits/spark/fit-local spark_cohort.csv --out spark_cohort.stats.json` in tests/data.
const SPARK_COHORT: &str = include_str!("../data/spark_cohort.csv");
const SPARK_STATS: &str = include_str!("../data/spark_cohort.stats.json");

fn number_at(v: &Value, path: &[&str]) -> f64 {
    path.iter()
        .fold(v, |v, k| &v[*k])
        .as_f64()
        .unwrap_or_else(|| panic!("{path:?} is a number"))
}

#[test]
fn fit_stats_gives_the_model_of_fitting_the_rows() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("spark_cohort.csv"), SPARK_COHORT).unwrap();
    std::fs::write(dir.path().join("s.json"), SPARK_STATS).unwrap();
    let rows = fit_in(
        dir.path(),
        &[
            "spark_cohort.csv",
            "--on-bad-row",
            "skip",
            "--out",
            "rows.json",
        ],
    );
    assert_eq!(rows.status.code(), Some(0), "{}", stderr(&rows));
    let stats = fit_in(dir.path(), &["--stats", "s.json", "--out", "stats.json"]);
    assert_eq!(stats.status.code(), Some(0), "{}", stderr(&stats));
    let read = |name: &str| -> Value {
        serde_json::from_slice(&std::fs::read(dir.path().join(name)).unwrap()).unwrap()
    };
    let (a, b) = (read("rows.json"), read("stats.json"));
    for key in [
        "rows",
        "rejected",
        "features",
        "metric",
        "prior",
        "input",
        "cohort_ranges",
    ] {
        assert_eq!(a[key], b[key], "{key}");
    }
    assert_eq!(a["rejected"], 24);
    for j in ["hip", "knee"] {
        let names: Vec<String> = a["joints"][j]["coefficients"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect();
        for k in &names {
            let (x, y) = (
                number_at(&a, &["joints", j, "coefficients", k]),
                number_at(&b, &["joints", j, "coefficients", k]),
            );
            assert!((x - y).abs() <= 1e-9 * x.abs(), "{j} {k}: {x} vs {y}");
        }
        for k in ["sigma_pct", "p_eff", "dof"] {
            let (x, y) = (
                number_at(&a, &["joints", j, k]),
                number_at(&b, &["joints", j, k]),
            );
            assert!((x - y).abs() <= 1e-9 * x.abs(), "{j} {k}: {x} vs {y}");
        }
        let (ca, cb) = (&a["joints"][j]["covariance"], &b["joints"][j]["covariance"]);
        for r in 0..names.len() {
            for c in 0..names.len() {
                let (x, y) = (ca[r][c].as_f64().unwrap(), cb[r][c].as_f64().unwrap());
                let scale = (ca[r][r].as_f64().unwrap() * ca[c][c].as_f64().unwrap()).sqrt();
                assert!((x - y).abs() <= 1e-9 * scale, "{j} covariance[{r}][{c}]");
            }
        }
        // 576 rows: `fit` keeps them for the exact leave-one-out RMSE, the statistics cannot
        assert_eq!(a["joints"][j]["diagnostics"]["loo_method"], "exact");
        assert_eq!(b["joints"][j]["diagnostics"]["loo_method"], "gcv");
    }
    // the model file loads and plans like any other
    ErrorModel::load(&dir.path().join("stats.json")).unwrap();
}

#[test]
fn a_bad_statistics_file_gives_one_line_naming_the_field_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let good: Value = serde_json::from_str(SPARK_STATS).unwrap();
    let edited = |edit: &dyn Fn(&mut Value)| {
        let mut v = good.clone();
        edit(&mut v);
        v.to_string()
    };
    let cases: Vec<(String, &[&str], &str)> = vec![
        (
            edited(&|v| v["comoment"][1][1] = serde_json::json!(-2.0)),
            &[],
            "error: s.json: comoment[1][1] = -2 is not allowed: must be at least 0 (a sum of squares, weight_kg)\n",
        ),
        (
            edited(&|v| v["version"] = serde_json::json!(9)),
            &[],
            "error: s.json: version = 9 is not supported: this rehabplan reads version 1\n",
        ),
        (
            "[]".to_string(),
            &[],
            "error: s.json: not a rehabplan fit-statistics file (expected \"format\": \"rehabplan-fit-stats\")\n",
        ),
        (
            SPARK_STATS.to_string(),
            &["--metric", "worst"],
            "error: --metric \"worst\" is not allowed: must be the statistics' own metric, paper: the errors were computed with it\n",
        ),
    ];
    for (text, extra, want) in cases {
        std::fs::write(dir.path().join("s.json"), text).unwrap();
        let mut args = vec!["--stats", "s.json"];
        args.extend_from_slice(extra);
        let o = fit_in(dir.path(), &args);
        assert_eq!(stderr(&o), want);
        assert_eq!(o.status.code(), Some(2));
    }
    let o = fit_in(dir.path(), &["--stats", "s.json", "c.csv"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("cannot be used with"), "{}", stderr(&o));
    let o = fit_in(dir.path(), &["--stats", "missing.json"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).starts_with("error: missing.json: "),
        "{}",
        stderr(&o)
    );
}
