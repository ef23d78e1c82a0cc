//! The reporters' flags (`src/bin`): `--name N` whole numbers with defaults.

/// The whole number after the flag `name` on the command line, else `default`. Panics on a value
/// that is not a whole number (the reporters are tools for engineers, run by hand).
pub fn whole_number(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map_or(default, |v| v.parse().expect("a whole number"))
}
