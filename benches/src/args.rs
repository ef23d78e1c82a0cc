//! The reporters' flags (`src/bin`): `--name N` numbers with defaults.

/// The whole number after the flag `name` on the command line, else `default`. Panics on a value
/// that is not a whole number (the reporters are tools for engineers, run by hand).
pub fn whole_number(name: &str, default: usize) -> usize {
    value(name).map_or(default, |v| v.parse().expect("a whole number"))
}

/// The number after the flag `name`, else `default`; panics as [`whole_number`] does.
pub fn number(name: &str, default: f64) -> f64 {
    value(name).map_or(default, |v| v.parse().expect("a number"))
}

/// The word after the flag `name` on the command line.
fn value(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    let i = args.iter().position(|a| a == name)?;
    args.get(i + 1).cloned()
}
