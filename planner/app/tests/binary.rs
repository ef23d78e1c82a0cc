//! The binary starts and answers `--version`. Declaring this integration test also makes
//! `cargo test --workspace` build `target/<profile>/rehabplan` for the end-to-end tests.

#[test]
fn version_and_help() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rehabplan"))
        .arg("--version")
        .output()
        .expect("rehabplan runs");
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("rehabplan "));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rehabplan"))
        .output()
        .expect("rehabplan runs");
    assert_eq!(out.status.code(), Some(2), "no subcommand is a usage error");
}
