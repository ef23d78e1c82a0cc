//! `rehabplan`: personalised plans for active lower-limb training on a seated pedal trainer.
//!
//! Exit codes: 0 success, 1 plan not possible / not solved or a failed write, 2 bad input,
//! 128 + the signal when SIGINT, SIGTERM or SIGHUP ended it (its temporary files removed).

/// Appends one formatted line to a `String` report (writing to a `String` cannot fail).
macro_rules! say {
    ($out:expr) => {{
        $out.push('\n');
    }};
    ($out:expr, $($fmt:tt)*) => {{
        use std::fmt::Write as _;
        let _ = writeln!($out, $($fmt)*);
    }};
}

/// Writes one line to stderr. A stderr that cannot be written (a full disk, a closed pipe)
/// loses the line; it is no reason to panic.
macro_rules! tell {
    ($($fmt:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($fmt)*);
    }};
}

mod cli;
mod exports;
mod server;

use std::io::Write;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = match cli::parse() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    if let Err(e) = cli
        .writes_files()
        .then(cli::output::remove_temporaries_on_signals)
        .transpose()
    {
        let _ = writeln!(std::io::stderr(), "error: cannot watch for signals: {e}");
        return ExitCode::from(1);
    }
    match cli::run(cli) {
        Ok(code) => code,
        Err(err) => {
            // a stderr that cannot be written loses the line, never panics
            let _ = writeln!(std::io::stderr(), "error: {}", cli::one_line(&err));
            ExitCode::from(cli::exit_code_of(&err))
        }
    }
}
