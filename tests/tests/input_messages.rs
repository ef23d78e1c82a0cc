//! What the user is told about bad input: the flag as typed, the value short, what is allowed;
//! one range per quantity in every command; unclosed quotes; honest calibration and fits.

use rehabplan_tests::{run, run_error};

const PATIENT: [&str; 4] = ["--height-cm", "170", "--weight-kg", "70"];

fn plan_error(extra: &[&str]) -> String {
    let mut args = vec!["plan"];
    args.extend(PATIENT);
    args.extend(extra);
    run_error(&args, 2)
}

#[test]
fn messages_name_the_flag_and_the_value_as_typed() {
    for (args, want) in [
        (
            vec!["plan", "--height-cm", "-inf", "--weight-kg", "70"],
            "error: --height-cm -inf is not allowed: must be a finite number in [100, 230] cm",
        ),
        (
            vec!["plan", "--height-cm", "1e300", "--weight-kg", "70"],
            "error: --height-cm 1e300 is not allowed: must be a finite number in [100, 230] cm",
        ),
        (
            vec!["simulate", "--crank-height-mm", "-2000"],
            "error: --crank-height-mm -2000 is not allowed: must be a finite number in [-1000, 1000] mm",
        ),
        (
            vec!["simulate", "--sweep-n", "9:6"],
            "error: --sweep-n \"9:6\" is not allowed: must be START:END[:STEP] in degrees with START <= END, both in (0, 45] deg",
        ),
        (
            vec!["plan", "--height-cm"],
            "error: a value is required for '--height-cm <CM>' but none was supplied",
        ),
    ] {
        assert_eq!(run_error(&args, 2), want, "{args:?}");
    }
    assert_eq!(
        plan_error(&["--n-max", "0.3"]),
        "error: --n-max 0.3 is not allowed: must be in [0.5, 7] deg: the clinical cap n <= 7 deg (the article's limit for smooth motion) holds for every plan"
    );
    assert_eq!(
        plan_error(&["--n-min", "5", "--n-max", "4"]),
        "error: --n-max 4 is not allowed: must be at least --n-min 5"
    );
    assert_eq!(
        plan_error(&["--limit", "thigh_vel_dps=-1"]),
        "error: --limit thigh_vel_dps=-1 is not allowed: must be a finite number > 0"
    );
    assert_eq!(
        plan_error(&["--distance-min-mm", "800", "--distance-max-mm", "700"]),
        "error: --distance-max-mm 700 is not allowed: must be greater than --distance-min-mm 800"
    );
    assert_eq!(
        plan_error(&["--explain", "exactly"]),
        "error: --explain \"exactly\" is not allowed: must be nearby or exact"
    );
    // a negative number is a value wherever a number is expected
    let o = run(&["simulate", "--crank-height-mm", "-300", "--json"]);
    assert_eq!(o.status.code(), Some(0));
}

#[test]
fn one_quantity_has_one_range_in_every_command() {
    let period = "--period-s 0.2 is not allowed: must be a finite number in [0.5, 600] s";
    assert!(plan_error(&["--period-s", "0.2"]).ends_with(period));
    assert!(run_error(&["simulate", "--period-s", "0.2"], 2).ends_with(period));
    assert!(run_error(&["calibrate", "--period-s", "0.2"], 2).ends_with(period));
    let distance = "--distance-mm 950 is not allowed: must be within the seat travel, from --distance-min-mm 400 to --distance-max-mm 900";
    assert!(run_error(&["simulate", "--distance-mm", "950"], 2).ends_with(distance));
    let mut evaluate = vec!["evaluate", "--n", "5", "--distance-mm", "950"];
    evaluate.extend(PATIENT);
    assert!(run_error(&evaluate, 2).ends_with(distance));
    // the travel widens the same way for both
    let o = run(&[
        "simulate",
        "--distance-mm",
        "650",
        "--distance-min-mm",
        "300",
        "--distance-max-mm",
        "1000",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0));
}

#[test]
fn an_unclosed_quote_is_reported_where_it_opens() {
    let dir = tempfile::tempdir().unwrap();
    let patients = dir.path().join("p.csv");
    std::fs::write(
        &patients,
        "patient,height_cm,weight_kg\nA,180,78\n\"B,170,65\nC,175,70\nD,160,60\n",
    )
    .unwrap();
    let out = dir.path().join("o.csv");
    // the file is refused, not the row: the rows after the quote would be lost
    let err = run_error(
        &[
            "batch",
            patients.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        2,
    );
    assert!(
        err.contains("p.csv: line 3: a quote opens on this line and is never closed"),
        "{err}"
    );
    assert!(!out.exists() && !dir.path().join("o.rejects.csv").exists());

    let cohort = dir.path().join("c.csv");
    let mut text = rehabplan_fits::job::PAPER_COHORT_CSV.to_string();
    text.push_str("\"7,170");
    std::fs::write(&cohort, text).unwrap();
    let err = run_error(&["fit", cohort.to_str().unwrap()], 2);
    let line = rehabplan_fits::job::PAPER_COHORT_CSV.lines().count() + 1;
    assert!(
        err.contains(&format!(
            "line {line}: a quote opens on this line and is never closed"
        )),
        "{err}"
    );
}

#[test]
fn notes_on_the_input_go_to_stderr_and_stay_short() {
    let dir = tempfile::tempdir().unwrap();
    let cohort = dir.path().join("wide.csv");
    let mut lines = rehabplan_fits::job::PAPER_COHORT_CSV.lines();
    let extra: Vec<String> = (0..5000).map(|i| format!("x{i}")).collect();
    let mut text = format!("{},{}\n", lines.next().unwrap(), extra.join(","));
    let blanks = ",".repeat(5000);
    for l in lines {
        text.push_str(&format!("{l}{blanks}\n"));
    }
    std::fs::write(&cohort, text).unwrap();
    let o = run(&["fit", cohort.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!stdout.contains("x4999") && !stdout.contains("note"));
    let note = stderr
        .lines()
        .find(|l| l.starts_with("note: ignored unknown columns"))
        .expect("a note on stderr");
    assert!(
        note.ends_with("and 4995 more") && note.len() < 200,
        "{note}"
    );
}

#[test]
fn calibrate_fails_when_no_geometry_reproduces_the_ranges() {
    let o = run(&["calibrate", "--knee-deg", "10:170"]);
    assert_eq!(o.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.starts_with("NOT calibrated"), "{stdout}");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.starts_with("error: calibration failed: the largest residual")
            && stderr.contains("exceeds --tolerance-deg 1"),
        "{stderr}"
    );
    // the starts reported are the starts run
    let o = run(&["calibrate", "--starts", "200", "--json"]);
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let run_starts = doc["starts"].as_u64().unwrap();
    assert!(run_starts < 200);
    let text = String::from_utf8_lossy(&run(&["calibrate", "--starts", "200"]).stdout).into_owned();
    assert!(
        text.starts_with(&format!(
            "calibrated geometry ({run_starts} starts run of 200 asked"
        )),
        "{text}"
    );
}

#[test]
fn review_cases_get_one_line_naming_the_flag() {
    for (args, want) in [
        (
            vec!["calibrate", "--knee-deg", "-5:10"],
            "error: --knee-deg \"-5:10\" is not allowed: must be MIN:MAX in degrees with 0 < MIN < MAX < 180",
        ),
        (
            vec!["simulate", "--samples", "1.5"],
            "error: --samples \"1.5\" is not allowed: must be a whole number in [1, 1000000]",
        ),
        (
            vec!["simulate", "--sweep-n", "1:46"],
            "error: --sweep-n \"1:46\" is not allowed: must be START:END[:STEP] in degrees with START <= END, both in (0, 45] deg",
        ),
        (
            vec!["simulate", "--sweep-n", "1:10", "--n", "5"],
            "error: --n is not allowed with --sweep-n: the sweep gives the amplitudes",
        ),
        (
            vec!["simulate", "--distance-min-mm", "700"],
            "error: --distance-min-mm 700 is not allowed: must be at most the default man-machine distance, 581.97 mm, or give --distance-mm D within the travel",
        ),
    ] {
        assert_eq!(run_error(&args, 2), want, "{args:?}");
    }
    assert_eq!(
        plan_error(&["--n-max", "abc"]),
        "error: --n-max \"abc\" is not allowed: must be a finite number in [0.5, 7] deg"
    );
    let long = "x".repeat(3000);
    assert!(plan_error(&["--n-max", &long]).len() < 120);
    assert_eq!(
        plan_error(&["--limit", "foot_acc_dps2=1", "--limit", "foot_acc_dps2=9"]),
        "error: --limit \"foot_acc_dps2=9\" is not allowed: sets foot_acc_dps2 a second time: give each limit once"
    );
    let err = plan_error(&["--model", "/dev/zero"]);
    assert!(
        err.starts_with("error: --model /dev/zero: larger than 1 MiB"),
        "{err}"
    );
}

#[test]
fn a_stderr_that_cannot_be_written_is_no_panic() {
    for args in [vec!["plan", "--bogus"], vec!["fit"]] {
        let o = std::process::Command::new(rehabplan_tests::binary())
            .args(&args)
            .stdout(std::process::Stdio::null())
            .stderr(std::fs::File::create("/dev/full").unwrap())
            .output()
            .unwrap();
        let want = if args[0] == "fit" { 0 } else { 2 };
        assert_eq!(o.status.code(), Some(want), "{args:?}");
    }
}

/// A value of any shape for a number flag: numbers of every size and sign, words, empty,
/// long, unicode.
fn any_value() -> impl proptest::strategy::Strategy<Value = String> {
    use proptest::prelude::*;
    prop_oneof![
        any::<f64>().prop_map(|x| x.to_string()),
        (-1e4f64..1e4).prop_map(|x| format!("{x:.3}")),
        Just("-inf".to_string()),
        Just("NaN".to_string()),
        Just(String::new()),
        "[a-z0-9.:=+-]{1,12}",
        "\\PC{1,60}",
    ]
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(32))]

    /// Any value for any number flag of `simulate` and `evaluate`: exit 0, 1 or 2, never a
    /// panic; an error is one short line.
    #[test]
    fn any_flag_value_gets_a_result_or_one_line(
        command in 0usize..2,
        flag in proptest::sample::select(vec![
            "--height-cm", "--weight-kg", "--thigh-mm", "--crank-mm", "--crank-height-mm",
            "--crank-phase-deg", "--period-s", "--n", "--distance-mm", "--distance-min-mm",
        ]),
        value in any_value(),
    ) {
        let mut args: Vec<&str> = match command {
            0 => vec!["simulate", "--samples", "20"],
            _ => vec!["evaluate", "--height-cm", "170", "--weight-kg", "70", "--n", "6",
                      "--distance-mm", "600"],
        };
        // the flag given once: replace it where the base line has it
        if let Some(i) = args.iter().position(|a| *a == flag) {
            args.drain(i..i + 2);
        }
        args.extend([flag, value.as_str()]);
        let o = run(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        let code = o.status.code();
        proptest::prop_assert!(matches!(code, Some(0..=2)), "{args:?}: {code:?} {err}");
        proptest::prop_assert!(!err.contains("panicked"), "{args:?}: {err}");
        if code == Some(2) {
            proptest::prop_assert_eq!(err.trim_end().lines().count(), 1, "{:?}: {}", args, err);
            proptest::prop_assert!(err.len() < 400, "{:?}: {}", args, err);
        }
    }
}
