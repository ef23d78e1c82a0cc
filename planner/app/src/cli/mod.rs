//! The command line: raw flags → domain requests → reports. The libraries never see clap types.

mod args;
mod batch;
mod calibrate;
mod fit;
#[cfg(test)]
mod input_fuzz;
mod messages;
pub mod output;
mod plan;
pub(crate) mod plots;
mod records;
pub(crate) mod report;
mod reproduce;
mod simulate;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Input the user gave that cannot be used (exit code 2). The message names field, value, range.
#[derive(Debug)]
pub struct BadInput(pub String);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// Personalised plans for active lower-limb training on a seated pedal trainer.
#[derive(Debug, Parser)]
#[command(name = "rehabplan", version, about, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Plan one patient: the hip swing amplitude n and the man-machine distance.
    Plan(plan::PlanCmdArgs),
    /// What-if: every metric at a given n and distance, and which limits it breaks.
    Evaluate(plan::EvaluateArgs),
    /// Plan every patient of a CSV file, in parallel (batch job).
    Batch(batch::BatchArgs),
    /// Simulate the training cycle of one subject on one device geometry.
    Simulate(simulate::SimulateArgs),
    /// Fit the unknown device geometry (distance, crank height, crank phase) to joint ranges.
    Calibrate(calibrate::CalibrateArgs),
    /// The article's checkable claims next to what the model gives.
    Reproduce(reproduce::ReproduceArgs),
    /// Fit the error models to cohort data (batch job; default: the article's cohort).
    Fit(fit::FitArgs),
    /// The clinic server: pages for therapists, a JSON API and patient records (SQLite).
    Serve(crate::server::ServeArgs),
    /// The server's records: online backup and integrity check.
    Db(records::DbArgs),
    /// Accounts of the server (once one exists, everyone signs in).
    User(records::UserArgs),
}

impl Cli {
    /// Whether the run writes files through the output layer, whose temporaries a signal
    /// must remove (the server stops on its own signals, gracefully).
    pub fn writes_files(&self) -> bool {
        !matches!(self.command, Command::Serve(_))
    }
}

/// Whether an argument is a negative value (`-3`, `-.5`, `-inf`, `-nan`, `-5:10`), never a flag.
fn negative_value(arg: &str) -> bool {
    let Some(rest) = arg.strip_prefix('-') else {
        return false;
    };
    let lower = rest.to_ascii_lowercase();
    rest.starts_with(|c: char| c.is_ascii_digit() || c == '.')
        || lower.starts_with("inf")
        || lower.starts_with("nan")
}

/// The command line with every negative value joined to its flag (`--n -3` → `--n=-3`,
/// `--knee-deg -5:10` → `--knee-deg=-5:10`): clap would take `-3` or `-inf` for a flag.
fn negative_numbers_joined(
    args: impl Iterator<Item = std::ffi::OsString>,
) -> Vec<std::ffi::OsString> {
    let mut out: Vec<std::ffi::OsString> = Vec::new();
    for arg in args {
        let number = arg.to_str().is_some_and(negative_value);
        match out.last_mut() {
            Some(flag)
                if number
                    && flag.to_str().is_some_and(|f| {
                        f.starts_with("--") && f.len() > 2 && !f.contains('=')
                    }) =>
            {
                flag.push("=");
                flag.push(&arg);
            }
            _ => out.push(arg),
        }
    }
    out
}

/// Parses the command line; usage errors print one line and give exit code 2.
pub fn parse() -> Result<Cli, ExitCode> {
    Cli::try_parse_from(negative_numbers_joined(std::env::args_os())).map_err(|e| {
        use clap::error::ErrorKind;
        match e.kind() {
            ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
                if let Err(failed) = e.print() {
                    tell!("error: cannot write standard output: {failed}");
                    return ExitCode::from(1);
                }
                if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                    ExitCode::from(2)
                } else {
                    ExitCode::SUCCESS
                }
            }
            ErrorKind::InvalidValue | ErrorKind::ValueValidation => {
                use clap::error::{ContextKind, ContextValue};
                match (
                    e.get(ContextKind::InvalidArg),
                    e.get(ContextKind::InvalidValue),
                ) {
                    // (an empty value is a missing one: clap's words say so)
                    (Some(ContextValue::String(arg)), Some(ContextValue::String(value)))
                        if !value.is_empty() =>
                    {
                        let flag = arg.split([' ', '=']).next().unwrap_or(arg);
                        tell!("error: {}", messages::unparsed_in_flags(flag, value));
                    }
                    _ => tell!("{}", first_lines(&e)),
                }
                ExitCode::from(2)
            }
            _ => {
                tell!("{}", first_lines(&e));
                ExitCode::from(2)
            }
        }
    })
}

/// A clap error as one line: the message and its details, without the usage block.
fn first_lines(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let lines: Vec<&str> = text
        .lines()
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    lines.join(" ")
}

/// Runs the chosen command; its report goes to stdout once it is complete.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    let mut out = String::new();
    let code = match cli.command {
        Command::Plan(a) => plan::run_plan(&a, &mut out),
        Command::Evaluate(a) => plan::run_evaluate(&a, &mut out),
        Command::Batch(a) => batch::run(&a, &mut out),
        Command::Simulate(a) => simulate::run(&a, &mut out),
        Command::Calibrate(a) => calibrate::run(&a, &mut out),
        Command::Fit(a) => fit::run(&a, &mut out),
        Command::Reproduce(a) => reproduce::run(&a, &mut out),
        Command::Serve(a) => crate::server::run(&a),
        Command::Db(a) => records::run_db(&a, &mut out),
        Command::User(a) => records::run_user(&a, &mut out),
    }?;
    emit(&out)?;
    Ok(code)
}

/// Writes a report to stdout and flushes it: a failed write (a full disk) is an error; a
/// reader that closed the pipe (`| head`) took what it wanted, and is not.
fn emit(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    match stdout
        .write_all(text.as_bytes())
        .and_then(|_| stdout.flush())
    {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(StdoutFailed(e).into()),
        _ => Ok(()),
    }
}

/// Standard output could not be written (exit code 1: not the user's input).
#[derive(Debug)]
struct StdoutFailed(std::io::Error);

impl std::fmt::Display for StdoutFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot write standard output: {}", self.0)
    }
}

impl std::error::Error for StdoutFailed {}

/// The error as one line in the words of the command line (causes joined with ": ").
pub fn one_line(err: &anyhow::Error) -> String {
    let mut parts: Vec<String> = Vec::new();
    for cause in err.chain() {
        let s = messages::in_flags(cause);
        if !parts.last().is_some_and(|p| p.contains(&s)) {
            parts.push(s);
        }
    }
    parts.join(": ").replace('\n', " ")
}

/// 2 for anything the user gave that cannot be used, 1 otherwise.
pub fn exit_code_of(err: &anyhow::Error) -> u8 {
    if err.is::<StdoutFailed>() {
        return 1;
    }
    let bad_input = err.chain().any(|c| {
        c.is::<BadInput>()
            // a calibration that finds no closing geometry is an outcome, as in `calibrate`'s
            // own failure
            || c.downcast_ref::<rehabplan_model::ModelError>()
                .is_some_and(|e| !matches!(e, rehabplan_model::ModelError::Calibration(_)))
            || c.downcast_ref::<rehabplan_planner::PlanError>()
                .is_some_and(|e| e.is_bad_input())
            || c.downcast_ref::<rehabplan_fits::FitsError>()
                .is_some_and(|e| e.is_bad_input())
            || c.is::<std::io::Error>()
    });
    if bad_input {
        2
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_values_are_joined_to_their_flags_and_nothing_else_is() {
        let args = [
            "rehabplan",
            "simulate",
            "--n",
            "-3",
            "--knee-deg",
            "-5:10",
            "--crank-height-mm",
            "-inf",
            "--json",
            "--out",
            "-x.csv",
            "--crank-phase-deg=-7",
        ];
        let joined = negative_numbers_joined(args.iter().map(std::ffi::OsString::from));
        let joined: Vec<&str> = joined.iter().map(|a| a.to_str().unwrap()).collect();
        assert_eq!(
            joined,
            [
                "rehabplan",
                "simulate",
                "--n=-3",
                "--knee-deg=-5:10",
                "--crank-height-mm=-inf",
                "--json",
                "--out",
                "-x.csv",
                "--crank-phase-deg=-7",
            ]
        );
    }
}
