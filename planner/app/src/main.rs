//! `rehabplan`: personalised plans for active lower-limb training on a seated pedal trainer.
//!
//! Exit codes: 0 success, 1 plan not possible / not solved, 2 bad input.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = match cli::parse() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    match cli::run(cli) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {}", cli::one_line(&err));
            ExitCode::from(cli::exit_code_of(&err))
        }
    }
}
