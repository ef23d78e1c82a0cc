//! The output layer end to end: inputs are never replaced, two outputs never share a path,
//! only regular files are replaced, signals leave no temporary file, a failed standard output
//! is an error, and stale rejects files neither block nor mislead.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rehabplan_tests::{binary, run_ok};

const PATIENT: [&str; 4] = ["--height-cm", "170", "--weight-kg", "70"];

/// `rehabplan ARGS…` run in `dir`.
fn in_dir(dir: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(binary());
    c.current_dir(dir).args(args);
    c
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// The one line on stderr and the exit code of a command run in `dir`.
fn error_in(dir: &Path, args: &[&str]) -> (Option<i32>, String) {
    let o = in_dir(dir, args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).trim_end().to_string();
    assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
    (o.status.code(), err)
}

/// `args` followed by the patient's height and weight.
fn with_patient<'a>(args: &[&'a str]) -> Vec<&'a str> {
    let mut v = args.to_vec();
    v.extend(PATIENT);
    v
}

#[test]
fn no_input_is_replaced_even_with_force() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run_ok(&["fit", "--out", d.join("m.json").to_str().unwrap()]);
    std::fs::write(d.join("p.csv"), "patient,height_cm,weight_kg\nA,180,78\n").unwrap();
    let model = std::fs::read(d.join("m.json")).unwrap();
    for args in [
        with_patient(&["plan", "--model", "m.json", "--svg", "m.json", "--force"]),
        with_patient(&["plan", "--model", "m.json", "--svg", "./m.json", "--force"]),
        vec![
            "batch", "p.csv", "--model", "m.json", "--out", "m.json", "--force",
        ],
        vec![
            "batch",
            "p.csv",
            "--model",
            "m.json",
            "--out",
            "o.csv",
            "--rejects",
            "m.json",
            "--force",
        ],
        vec!["batch", "p.csv", "--out", "p.csv", "--force"],
        vec!["fit", "p.csv", "--out", "p.csv", "--force"],
    ] {
        let (code, err) = error_in(d, &args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains("an input is never overwritten"), "{err}");
    }
    assert_eq!(std::fs::read(d.join("m.json")).unwrap(), model);
    assert_eq!(names(d), ["m.json", "p.csv"]);
}

#[test]
fn two_outputs_on_one_path_are_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let (code, err) = error_in(
        dir.path(),
        &["simulate", "--csv", "s.csv", "--svg", "s.csv"],
    );
    assert_eq!(code, Some(2));
    assert_eq!(
        err,
        "error: --svg s.csv is also the --csv file: choose another path"
    );
    assert!(names(dir.path()).is_empty());
}

#[test]
fn with_force_only_a_regular_file_is_replaced() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("old.svg"), "old").unwrap();
    std::os::unix::fs::symlink("old.svg", d.join("link.svg")).unwrap();
    let (code, err) = error_in(d, &with_patient(&["plan", "--svg", "link.svg", "--force"]));
    assert_eq!(code, Some(2));
    assert!(err.contains("--svg link.svg is a symbolic link"), "{err}");
    let (code, err) = error_in(d, &with_patient(&["plan", "--svg", "/dev/null", "--force"]));
    assert_eq!(code, Some(2));
    assert!(err.contains("not a regular file"), "{err}");
    assert_eq!(std::fs::read_to_string(d.join("old.svg")).unwrap(), "old");
    assert!(std::fs::symlink_metadata(d.join("link.svg"))
        .unwrap()
        .file_type()
        .is_symlink());
    // a regular file is replaced with --force, and keeps the usual permissions
    run_ok(&with_patient(&[
        "plan",
        "--svg",
        d.join("old.svg").to_str().unwrap(),
        "--force",
    ]));
    assert!(std::fs::read_to_string(d.join("old.svg"))
        .unwrap()
        .starts_with("<svg"));
}

#[test]
fn a_standard_output_that_cannot_be_written_is_an_error_for_every_command() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("p.csv"),
        "patient,height_cm,weight_kg\nA,180,78\n",
    )
    .unwrap();
    for args in [
        with_patient(&["plan"]),
        with_patient(&["evaluate", "--n", "6", "--distance-mm", "600"]),
        vec!["simulate"],
        vec!["fit"],
        vec!["reproduce"],
        vec!["batch", "p.csv", "--out", "o.csv"],
        vec!["calibrate", "--starts", "2"],
    ] {
        let o = in_dir(dir.path(), &args)
            .stdout(std::fs::File::create("/dev/full").unwrap())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        // notes on the input may come first; the error is the one other line
        let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with("note: ")).collect();
        assert_eq!(
            lines,
            ["error: cannot write standard output: No space left on device (os error 28)"],
            "{args:?}"
        );
        let _ = std::fs::remove_file(dir.path().join("o.csv"));
    }
}

#[test]
fn a_signal_during_batch_removes_its_temporary_files_and_exits_128_plus_the_signal() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut rows = String::from("patient,height_cm,weight_kg\n");
    for i in 0..400 {
        rows.push_str(&format!("p{i},{},70\n", 160 + i % 30));
    }
    std::fs::write(d.join("p.csv"), rows).unwrap();
    for (signal, code) in [("INT", 130), ("TERM", 143), ("HUP", 129)] {
        let mut child = in_dir(d, &["batch", "p.csv", "--out", "o.csv"])
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // the plans' temporary file exists as soon as the job starts
        let start = Instant::now();
        while !names(d).iter().any(|n| n.starts_with(".o.csv.tmp-")) {
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "no temporary file"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        let killed = Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status()
            .unwrap();
        assert!(killed.success());
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(code), "SIG{signal}");
        assert_eq!(names(d), ["p.csv"], "SIG{signal}");
    }
}

#[test]
fn a_stale_rejects_file_blocks_no_run_that_does_not_write_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("good.csv"),
        "patient,height_cm,weight_kg\nA,180,78\n",
    )
    .unwrap();
    std::fs::write(
        d.join("bad.csv"),
        "patient,height_cm,weight_kg\nA,180,78\nB,x,1\n",
    )
    .unwrap();
    std::fs::write(d.join("o.rejects.csv"), "stale").unwrap();
    // a clean run without --force plans, keeps the stale file and says so
    let o = in_dir(d, &["batch", "good.csv", "--out", "o.csv"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&o.stderr).contains("o.rejects.csv is from an earlier run"));
    assert_eq!(
        std::fs::read_to_string(d.join("o.rejects.csv")).unwrap(),
        "stale"
    );
    // a run that rejects a row without --force writes nothing at all
    let (code, err) = error_in(
        d,
        &[
            "batch",
            "bad.csv",
            "--out",
            "o2.csv",
            "--rejects",
            "o.rejects.csv",
        ],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--rejects o.rejects.csv already exists"),
        "{err}"
    );
    assert!(!d.join("o2.csv").exists());
    assert_eq!(
        std::fs::read_to_string(d.join("o.rejects.csv")).unwrap(),
        "stale"
    );
    // with --force it is replaced by this run's rejects
    in_dir(d, &["batch", "bad.csv", "--out", "o.csv", "--force"])
        .output()
        .unwrap();
    let rejects = std::fs::read_to_string(d.join("o.rejects.csv")).unwrap();
    assert!(rejects.starts_with("line,reason"), "{rejects}");
    // fit without --out: a stale rejects file in the folder does not block it
    std::fs::write(d.join("cohort.csv"), rehabplan_fits::job::PAPER_COHORT_CSV).unwrap();
    std::fs::write(d.join("cohort.rejects.csv"), "stale").unwrap();
    let o = in_dir(d, &["fit", "cohort.csv", "--on-bad-row", "skip"])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(
        std::fs::read_to_string(d.join("cohort.rejects.csv")).unwrap(),
        "stale"
    );
}

#[test]
fn a_cell_a_spreadsheet_would_run_as_a_formula_is_written_quoted() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("p.csv"),
        "patient,height_cm,weight_kg\n=1+2,180,78\n@SUM(A1),x,78\n",
    )
    .unwrap();
    run_ok(&[
        "batch",
        d.join("p.csv").to_str().unwrap(),
        "--out",
        d.join("o.csv").to_str().unwrap(),
    ]);
    let plans = std::fs::read_to_string(d.join("o.csv")).unwrap();
    assert!(
        plans.lines().nth(1).unwrap().starts_with("'=1+2,"),
        "{plans}"
    );
    let rejects = std::fs::read_to_string(d.join("o.rejects.csv")).unwrap();
    assert!(rejects.contains(",'@SUM(A1),x,78"), "{rejects}");
}

/// Runs one command line of `case` in a folder holding an input of every kind, and checks
/// what the output layer promises whatever the flags: no input changes, nothing but a
/// regular file is replaced, no temporary file stays, an error is one line with code 2.
fn outputs_hold_their_promises(command: usize, paths: [usize; 3], force: bool) {
    const NAMES: [&str; 7] = [
        "a.out",
        "b.out",
        "./a.out",
        "p.csv",
        "m.json",
        "link",
        "/dev/null",
    ];
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("p.csv"),
        "patient,height_cm,weight_kg\nA,180,78\nB,x,1\n",
    )
    .unwrap();
    std::fs::write(
        d.join("m.json"),
        rehabplan_fits::ErrorModel::embedded().to_json(),
    )
    .unwrap();
    std::fs::write(d.join("a.out"), "old").unwrap();
    std::os::unix::fs::symlink("a.out", d.join("link")).unwrap();
    let [x, y, z] = paths.map(|i| NAMES[i]);
    let (mut args, inputs): (Vec<&str>, &[&str]) = match command {
        0 => (vec!["simulate", "--csv", x, "--svg", y], &[]),
        1 => (
            vec![
                "fit",
                "p.csv",
                "--on-bad-row",
                "skip",
                "--out",
                x,
                "--svg",
                y,
                "--rejects",
                z,
            ],
            &["p.csv"],
        ),
        2 => (
            with_patient(&["plan", "--model", "m.json", "--svg", x]),
            &["m.json"],
        ),
        _ => (
            vec![
                "batch",
                "p.csv",
                "--model",
                "m.json",
                "--out",
                x,
                "--rejects",
                y,
            ],
            &["p.csv", "m.json"],
        ),
    };
    let before: Vec<(&str, Vec<u8>)> = inputs
        .iter()
        .map(|n| (*n, std::fs::read(d.join(n)).unwrap()))
        .collect();
    if force {
        args.push("--force");
    }
    let o = in_dir(d, &args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    let code = o.status.code();
    assert!(matches!(code, Some(0..=2)), "{args:?}: {code:?} {err}");
    if code == Some(0) {
        assert!(!err.contains("error"), "{args:?}: {err}");
    }
    if code == Some(2) {
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    }
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    for (name, bytes) in &before {
        let now = std::fs::read(d.join(name)).unwrap();
        assert!(now == *bytes, "{args:?} changed the input {name}");
    }
    assert!(std::fs::symlink_metadata(d.join("link"))
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(
        !names(d).iter().any(|n| n.contains(".tmp-")),
        "{args:?}: {:?}",
        names(d)
    );
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]

    #[test]
    fn every_writing_command_keeps_the_output_promises(
        command in 0usize..4,
        paths in proptest::array::uniform3(0usize..7),
        force in proptest::bool::ANY,
    ) {
        outputs_hold_their_promises(command, paths, force);
    }
}

#[test]
fn a_run_that_fails_part_way_leaves_no_output_and_a_stale_link_blocks_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = in_dir(d, &["simulate", "--csv", "ok.csv", "--svg", "/proc/x.svg"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(!d.join("ok.csv").exists(), "{:?}", names(d));
    // a stale rejects file that is a link is left alone by a run that rejects nothing
    std::fs::write(
        d.join("good.csv"),
        "patient,height_cm,weight_kg\nA,180,78\n",
    )
    .unwrap();
    std::os::unix::fs::symlink("elsewhere", d.join("o.rejects.csv")).unwrap();
    let o = in_dir(d, &["batch", "good.csv", "--out", "o.csv"])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(std::fs::symlink_metadata(d.join("o.rejects.csv"))
        .unwrap()
        .file_type()
        .is_symlink());
}
