//! `rehabplan fit`: the batch fitting job (issue 4; being written).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

/// Flags of `rehabplan fit`.
#[derive(Debug, Args)]
pub struct FitArgs {
    /// Cohort CSV (default: the article's cohort, embedded).
    file: Option<PathBuf>,
}

/// Runs `fit`.
pub fn run(a: &FitArgs, _out: &mut String) -> anyhow::Result<ExitCode> {
    anyhow::bail!("fit is not built yet (file {:?})", a.file)
}
