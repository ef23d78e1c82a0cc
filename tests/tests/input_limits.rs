//! Input size limits of the CSV readers: a 1 MB line is read like any other, a 100 MB single
//! line is refused with one line and exit code 2 after reading about the 16 MiB record limit,
//! and nothing is written for a refused input.

use std::io::Write;
use std::path::Path;

use rehabplan_tests::{run_error, run_ok};

const MB: usize = 1_000_000;

/// Writes `head`, then `fill` repeated `len` times, then `tail`.
fn write_file(path: &Path, head: &str, fill: u8, len: usize, tail: &str) {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    f.write_all(head.as_bytes()).unwrap();
    let chunk = vec![fill; 1 << 16];
    let mut left = len;
    while left > 0 {
        let n = left.min(chunk.len());
        f.write_all(&chunk[..n]).unwrap();
        left -= n;
    }
    f.write_all(tail.as_bytes()).unwrap();
}

#[test]
fn a_one_megabyte_cell_is_read_and_a_hundred_megabyte_line_is_refused_by_fit() {
    let dir = tempfile::tempdir().unwrap();
    let cohort = include_str!("../../fits/data/paper_cohort.csv");
    let (header, rows) = cohort.split_once('\n').unwrap();
    // a 1 MB note in an ignored column of the first row
    let mut lines = rows.lines();
    let first = lines.next().unwrap();
    let rest: String = lines.map(|l| format!("{l},\n")).collect();
    let ok = dir.path().join("long_cell.csv");
    write_file(
        &ok,
        &format!("{header},note\n{first},"),
        b'x',
        MB,
        &format!("\n{rest}"),
    );
    let out = run_ok(&["fit", ok.to_str().unwrap(), "--json"]);
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["rows"], 6);

    let bad = dir.path().join("one_line.csv");
    write_file(&bad, &format!("{header}\n"), b'7', 100 * MB, "\n");
    let model = dir.path().join("model.json");
    let line = run_error(
        &[
            "fit",
            bad.to_str().unwrap(),
            "--out",
            model.to_str().unwrap(),
        ],
        2,
    );
    assert!(line.contains("line 2") && line.contains("16 MiB"), "{line}");
    assert!(!model.exists());
}

#[test]
fn a_one_megabyte_cell_is_read_and_a_hundred_megabyte_line_is_refused_by_batch() {
    let dir = tempfile::tempdir().unwrap();
    let ok = dir.path().join("patients.csv");
    write_file(
        &ok,
        "patient,height_cm,weight_kg,note\nA,180,78,",
        b'x',
        MB,
        "\nB,170,65,short\n",
    );
    let plans = dir.path().join("plans.csv");
    run_ok(&[
        "batch",
        ok.to_str().unwrap(),
        "--out",
        plans.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&plans).unwrap();
    assert!(
        text.contains("\nA,solved,") && text.contains("\nB,solved,"),
        "{text}"
    );

    let bad = dir.path().join("one_line.csv");
    write_file(
        &bad,
        "patient,height_cm,weight_kg\nA,180,78\n",
        b'7',
        100 * MB,
        "\n",
    );
    let plans = dir.path().join("plans2.csv");
    let line = run_error(
        &[
            "batch",
            bad.to_str().unwrap(),
            "--out",
            plans.to_str().unwrap(),
        ],
        2,
    );
    assert!(line.contains("line 3") && line.contains("16 MiB"), "{line}");
    // nothing half-written: neither the plans nor a temporary file
    assert!(!plans.exists());
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn binary_and_empty_patients_files_are_refused_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let plans = dir.path().join("plans.csv");
    for (name, bytes) in [
        ("empty.csv", &b""[..]),
        ("binary.csv", &[0u8, 159, 146, 150, 255, 0, 10, 1, 2][..]),
        ("header_only.csv", &b"height_cm\n"[..]),
    ] {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let line = run_error(
            &[
                "batch",
                p.to_str().unwrap(),
                "--out",
                plans.to_str().unwrap(),
            ],
            2,
        );
        assert!(line.contains(name), "{line}");
        assert!(!plans.exists());
    }
}
