//! Every command's whole output — exit code, stdout, stderr and the files it writes — against
//! the pinned transcripts in `tests/transcripts/`, timings masked. A difference shows both
//! sides. After a deliberate change of an output, rewrite the transcripts with
//! `REHABPLAN_BLESS=1 cargo test -p rehabplan-tests --test whole_outputs` and read the diff.

use std::path::{Path, PathBuf};
use std::process::Command;

use rehabplan_tests::binary;

/// The patients file of the README's `batch` example.
const PATIENTS: &str = "patient,height_cm,weight_kg,focus\nP01,180,78,balanced\nP02,158,60,hip\nP03,192,90,knee\nP04,abc,70,\n";

/// One case: a name (its transcript's file name), the arguments, and the files it writes.
struct Case {
    name: &'static str,
    args: &'static [&'static str],
    outputs: &'static [&'static str],
}

const CASES: &[Case] = &[
    Case {
        name: "plan_default",
        args: &["plan"],
        outputs: &[],
    },
    Case {
        name: "plan_quick_start",
        args: &["plan", "--height-cm", "180", "--weight-kg", "78"],
        outputs: &[],
    },
    Case {
        name: "plan_quick_start_json",
        args: &["plan", "--height-cm", "180", "--weight-kg", "78", "--json"],
        outputs: &[],
    },
    Case {
        name: "plan_binding",
        args: &[
            "plan",
            "--height-cm",
            "190",
            "--weight-kg",
            "70",
            "--thigh-mm",
            "550",
            "--shank-mm",
            "480",
        ],
        outputs: &[],
    },
    Case {
        name: "plan_binding_json",
        args: &[
            "plan",
            "--height-cm",
            "158",
            "--weight-kg",
            "60",
            "--focus",
            "hip",
            "--json",
        ],
        outputs: &[],
    },
    Case {
        name: "plan_knee_target",
        args: &[
            "plan",
            "--height-cm",
            "172",
            "--weight-kg",
            "80",
            "--focus",
            "knee",
            "--target-knee-rom-deg",
            "50",
            "--ankle-rom-max-deg",
            "90",
        ],
        outputs: &[],
    },
    Case {
        name: "plan_infeasible",
        args: &[
            "plan",
            "--height-cm",
            "177.5",
            "--weight-kg",
            "75",
            "--limit",
            "foot_acc_dps2=20",
        ],
        outputs: &[],
    },
    Case {
        // each knee limit holds somewhere in the box, never both: the reasons' last branch
        name: "plan_knee_limits_never_both",
        args: &[
            "plan",
            "--height-cm",
            "175",
            "--weight-kg",
            "70",
            "--knee-min-deg",
            "70",
            "--knee-max-deg",
            "95",
        ],
        outputs: &[],
    },
    Case {
        name: "plan_infeasible_json",
        args: &["plan", "--height-cm", "150", "--weight-kg", "48", "--json"],
        outputs: &[],
    },
    Case {
        name: "plan_svg",
        args: &[
            "plan",
            "--height-cm",
            "177.5",
            "--weight-kg",
            "75",
            "--svg",
            "plane.svg",
        ],
        outputs: &["plane.svg"],
    },
    Case {
        name: "plan_article_limits",
        args: &[
            "plan",
            "--height-cm",
            "190",
            "--weight-kg",
            "77",
            "--thigh-mm",
            "550",
            "--shank-mm",
            "480",
            "--limits",
            "article",
        ],
        outputs: &[],
    },
    Case {
        name: "plan_article_linear_json",
        args: &[
            "plan",
            "--height-cm",
            "180",
            "--weight-kg",
            "75",
            "--limits",
            "article-linear",
            "--json",
        ],
        outputs: &[],
    },
    Case {
        name: "plan_bad_input",
        args: &[
            "plan",
            "--height-cm",
            "177.5",
            "--weight-kg",
            "75",
            "--n-max",
            "8",
        ],
        outputs: &[],
    },
    Case {
        name: "evaluate",
        args: &[
            "evaluate",
            "--height-cm",
            "180",
            "--weight-kg",
            "78",
            "--n",
            "7",
            "--distance-mm",
            "560",
        ],
        outputs: &[],
    },
    Case {
        name: "evaluate_broken_json",
        args: &[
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
        ],
        outputs: &[],
    },
    Case {
        name: "batch",
        args: &["batch", "patients.csv", "--out", "plans.csv"],
        outputs: &["plans.csv", "plans.rejects.csv"],
    },
    Case {
        name: "batch_json",
        args: &["batch", "patients.csv", "--out", "plans.csv", "--json"],
        outputs: &["plans.csv", "plans.rejects.csv"],
    },
    Case {
        name: "simulate",
        args: &["simulate", "--samples", "10"],
        outputs: &[],
    },
    Case {
        name: "simulate_json",
        args: &["simulate", "--samples", "4", "--json"],
        outputs: &[],
    },
    Case {
        name: "simulate_files",
        args: &[
            "simulate",
            "--samples",
            "20",
            "--csv",
            "cycle.csv",
            "--svg",
            "cycle.svg",
        ],
        outputs: &["cycle.csv", "cycle.svg"],
    },
    Case {
        name: "simulate_sweep",
        args: &["simulate", "--sweep-n", "4:10:2"],
        outputs: &[],
    },
    Case {
        name: "simulate_sweep_json",
        args: &["simulate", "--sweep-n", "4:10:2", "--json"],
        outputs: &[],
    },
    Case {
        name: "calibrate",
        args: &["calibrate"],
        outputs: &[],
    },
    Case {
        name: "calibrate_json",
        args: &["calibrate", "--json"],
        outputs: &[],
    },
    Case {
        name: "reproduce",
        args: &["reproduce"],
        outputs: &[],
    },
    Case {
        name: "reproduce_json",
        args: &["reproduce", "--json"],
        outputs: &[],
    },
    Case {
        name: "fit",
        args: &["fit"],
        outputs: &[],
    },
    Case {
        name: "fit_json",
        args: &["fit", "--json"],
        outputs: &[],
    },
    Case {
        name: "fit_files",
        args: &["fit", "--out", "model.json", "--svg", "cohort.svg"],
        outputs: &["model.json", "cohort.svg"],
    },
    Case {
        name: "fit_ols_height",
        args: &[
            "fit",
            "--features",
            "height_cm",
            "--prior",
            "none",
            "--metric",
            "worst",
        ],
        outputs: &[],
    },
];

/// Replaces the digits of wall-clock timings with `#`.
fn mask_timings(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for line in text.split_inclusive('\n') {
        out.push_str(&mask_line(line));
    }
    out
}

fn mask_line(line: &str) -> String {
    // `"solve_us": 14795` in JSON, `14795 us)` in text
    let mut s = line.to_string();
    if let Some(at) = s.find("\"solve_us\": ") {
        let start = at + "\"solve_us\": ".len();
        let end = start + s[start..].bytes().take_while(u8::is_ascii_digit).count();
        s.replace_range(start..end, "#");
    }
    if let Some(end) = s.find(" us)") {
        let start = s[..end]
            .trim_end_matches(|c: char| c.is_ascii_digit())
            .len();
        s.replace_range(start..end, "#");
    }
    s
}

/// Runs one case in a fresh folder holding `patients.csv`; returns its transcript.
fn transcript(case: &Case) -> String {
    let dir = tempfile::tempdir().expect("temporary folder");
    std::fs::write(dir.path().join("patients.csv"), PATIENTS).expect("patients file");
    let out = Command::new(binary())
        .args(case.args)
        .current_dir(dir.path())
        .output()
        .expect("rehabplan runs");
    let mut t = format!(
        "$ rehabplan {}\nexit {}\n--- stdout\n{}--- stderr\n{}",
        case.args.join(" "),
        out.status
            .code()
            .map_or("signal".to_string(), |c| c.to_string()),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    for file in case.outputs {
        let body = std::fs::read_to_string(dir.path().join(file))
            .unwrap_or_else(|e| format!("(not written: {e})\n"));
        t.push_str(&format!("--- file {file}\n{body}"));
    }
    mask_timings(&t)
}

fn transcript_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("transcripts")
        .join(format!("{name}.txt"))
}

/// The first line where two texts differ, with a few lines of each side around it.
fn first_difference(expected: &str, actual: &str) -> String {
    let (e, a): (Vec<&str>, Vec<&str>) = (expected.lines().collect(), actual.lines().collect());
    let at = e
        .iter()
        .zip(&a)
        .position(|(x, y)| x != y)
        .unwrap_or(e.len().min(a.len()));
    let window = |v: &[&str]| v[at.saturating_sub(3)..(at + 4).min(v.len())].join("\n");
    format!(
        "first difference at line {}\n--- expected\n{}\n--- actual\n{}",
        at + 1,
        window(&e),
        window(&a)
    )
}

#[test]
fn every_command_prints_what_its_transcript_says() {
    let bless = std::env::var_os("REHABPLAN_BLESS").is_some();
    let mut failures = Vec::new();
    for case in CASES {
        let actual = transcript(case);
        let path = transcript_path(case.name);
        if bless {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, &actual).unwrap();
            continue;
        }
        let expected = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (bless to create it)", path.display()));
        if expected != actual {
            failures.push(format!(
                "{}: {}",
                case.name,
                first_difference(&expected, &actual)
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} transcripts differ:\n\n{}",
        failures.len(),
        CASES.len(),
        failures.join("\n\n")
    );
}

#[test]
fn timings_are_masked_and_nothing_else() {
    assert_eq!(
        mask_line("  \"solve_us\": 14795,\n"),
        "  \"solve_us\": #,\n"
    );
    assert_eq!(
        mask_line("(3 SQP iterations, 14795 us)\n"),
        "(3 SQP iterations, # us)\n"
    );
    assert_eq!(mask_line("n = 4.92 deg\n"), "n = 4.92 deg\n");
}
