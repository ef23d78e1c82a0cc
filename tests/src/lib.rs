//! Helpers for the end-to-end tests in `tests/`: run the built `rehabplan` binary.
#![deny(missing_docs)]

pub mod server;

use std::path::PathBuf;
use std::process::{Command, Output};

/// Path of the `rehabplan` binary built beside the test executable (`cargo test --workspace`
/// builds it into the same target directory).
pub fn binary() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("target/<profile>/deps");
    let bin = dir.join(format!("rehabplan{}", std::env::consts::EXE_SUFFIX));
    assert!(
        bin.exists(),
        "{} is missing: run the tests with `cargo test --workspace`, which builds it",
        bin.display()
    );
    bin
}

/// Runs `rehabplan ARGS…` and returns its output.
pub fn run(args: &[&str]) -> Output {
    Command::new(binary())
        .args(args)
        .output()
        .expect("rehabplan runs")
}

/// Runs `rehabplan ARGS…` and expects exit code 0 (the failure shows stderr).
pub fn run_ok(args: &[&str]) -> Output {
    let out = run(args);
    assert!(
        out.status.success(),
        "rehabplan {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs `rehabplan ARGS…`, expects exit code 0 and parses stdout as JSON.
pub fn run_json(args: &[&str]) -> serde_json::Value {
    let out = run_ok(args);
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "rehabplan {args:?}: stdout is not JSON ({e}):\n{}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// Runs `rehabplan ARGS…`, expects exit code `code` and exactly one line on stderr; returns it.
pub fn run_error(args: &[&str], code: i32) -> String {
    let out = run(args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(code),
        "rehabplan {args:?}: expected exit {code}, stderr: {stderr}"
    );
    assert_eq!(
        stderr.trim_end().lines().count(),
        1,
        "rehabplan {args:?}: expected one line on stderr, got:\n{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr.trim_end().to_string()
}
