//! `rehabplan db` and `rehabplan user`: the clinic server's records from the command line —
//! an online backup, an integrity check, and accounts.

use std::io::{BufRead, IsTerminal};
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Subcommand};

use super::BadInput;
use crate::server::{check_new_password, check_user_name, hash_password, records, DbArg};

/// Flags of `rehabplan db`.
#[derive(Debug, Args)]
pub struct DbArgs {
    #[command(subcommand)]
    action: DbAction,
    #[command(flatten)]
    db: DbArg,
}

#[derive(Debug, Subcommand)]
enum DbAction {
    /// Copy the records to FILE with SQLite's online backup (safe while the server runs;
    /// FILE must not exist).
    Backup {
        /// Where to write the copy.
        #[arg(value_name = "FILE")]
        file: PathBuf,
    },
    /// Check the records: SQLite's integrity and foreign-key checks (exit 1 on a problem).
    Check,
}

/// Flags of `rehabplan user`.
#[derive(Debug, Args)]
pub struct UserArgs {
    #[command(subcommand)]
    action: UserAction,
    #[command(flatten)]
    db: DbArg,
}

#[derive(Debug, Subcommand)]
enum UserAction {
    /// Add an account; the password is read from standard input (not echoed on a terminal).
    /// Once an account exists the server asks everyone to sign in.
    Add {
        /// Account name: letters, digits, '.', '-' or '_'.
        #[arg(value_name = "NAME")]
        name: String,
    },
}

/// Runs `db`.
pub fn run_db(a: &DbArgs, out: &mut String) -> anyhow::Result<ExitCode> {
    let path = a.db.path()?;
    if !path.is_file() {
        return Err(BadInput(format!(
            "--db {}: no records file there (the server creates it on its first start)",
            path.display()
        ))
        .into());
    }
    match &a.action {
        DbAction::Backup { file } => {
            if std::fs::symlink_metadata(file).is_ok() {
                return Err(BadInput(format!(
                    "{} exists: a backup never replaces a file; give a new name",
                    file.display()
                ))
                .into());
            }
            let db = a.db.open()?;
            db.backup(file)?;
            let copy = records::Db::open(file)?;
            let problems = copy.check()?;
            if !problems.is_empty() {
                return Err(anyhow::anyhow!(
                    "the backup {} fails its check: {}",
                    file.display(),
                    problems.join("; ")
                ));
            }
            say!(
                out,
                "backup   {} → {} (checked: ok)",
                db.path().display(),
                file.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        DbAction::Check => {
            let db = a.db.open()?;
            let problems = db.check()?;
            if problems.is_empty() {
                say!(
                    out,
                    "check    {}: ok (integrity and foreign keys)",
                    db.path().display()
                );
                Ok(ExitCode::SUCCESS)
            } else {
                for p in &problems {
                    say!(out, "problem  {p}");
                }
                Ok(ExitCode::from(1))
            }
        }
    }
}

/// Reads one line from standard input without echo when it is a terminal.
fn read_password() -> anyhow::Result<String> {
    let stdin = std::io::stdin();
    let terminal = stdin.is_terminal();
    if terminal {
        tell!("password (12 to 256 characters, not shown): ");
    }
    let _echo = terminal.then(EchoOff::new).flatten();
    let mut line = String::new();
    stdin.lock().read_line(&mut line)?;
    Ok(line.trim_end_matches(['\n', '\r']).to_string())
}

/// Terminal echo switched off for as long as it lives.
struct EchoOff(libc::termios);

impl EchoOff {
    fn new() -> Option<EchoOff> {
        // SAFETY: tcgetattr/tcsetattr on fd 0 with a termios we own; failure leaves echo on
        unsafe {
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(0, &mut t) != 0 {
                return None;
            }
            let saved = t;
            t.c_lflag &= !libc::ECHO;
            (libc::tcsetattr(0, libc::TCSANOW, &t) == 0).then_some(EchoOff(saved))
        }
    }
}

impl Drop for EchoOff {
    fn drop(&mut self) {
        // SAFETY: restores the settings read in `new`
        unsafe {
            libc::tcsetattr(0, libc::TCSANOW, &self.0);
        }
    }
}

/// Runs `user add`.
pub fn run_user(a: &UserArgs, out: &mut String) -> anyhow::Result<ExitCode> {
    let UserAction::Add { name } = &a.action;
    check_user_name(name).map_err(BadInput)?;
    let db = a.db.open()?;
    let password = read_password()?;
    check_new_password(&password).map_err(BadInput)?;
    let hash = hash_password(&password)?;
    db.write(|c| records::add_user(c, name, &hash))
        .map_err(|e| BadInput(e.to_string()))?;
    say!(
        out,
        "user     {name} added: the server now asks everyone to sign in"
    );
    Ok(ExitCode::SUCCESS)
}
