//! The one error type of the fits crate.
//!
//! Every message is one line. Cohort errors name the file, the line and (where there is one)
//! the column, then the field, the value and what is allowed.

/// What can go wrong when reading cohort data, fitting the error models or loading a model.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FitsError {
    /// A cohort file, or one of its rows, that cannot be used.
    #[error("{}", csv_message(file, *line, *column, reason))]
    Csv {
        /// The file's name as the user gave it (`paper_cohort.csv (embedded)` for the default).
        file: String,
        /// 1-based physical line of the file.
        line: u64,
        /// 1-based column, when the problem is in one cell or one header field.
        column: Option<usize>,
        /// What is wrong, naming the field, the value and what is allowed.
        reason: String,
    },
    /// The input or an output could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file concerned.
        path: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A setting (metric, features, prior, policy) that is not one of the allowed values.
    #[error("{field} = {value:?} is not allowed: {allowed}")]
    Invalid {
        /// The setting, as the command line names it (`metric`).
        field: &'static str,
        /// The value given.
        value: String,
        /// What is allowed, in words.
        allowed: String,
    },
    /// A numeric setting outside its range.
    #[error("{field} = {value} is not allowed: {}", range_words(*min, *max))]
    OutOfRange {
        /// The setting, by the library's field name (`batch_bytes`).
        field: &'static str,
        /// The value given.
        value: f64,
        /// Smallest value allowed.
        min: f64,
        /// Largest value allowed (`f64::INFINITY`: no upper bound).
        max: f64,
    },
    /// The data and the prior together do not determine the model's coefficients.
    #[error("{joint} error model: {reason}")]
    NotIdentifiable {
        /// `hip` or `knee`.
        joint: &'static str,
        /// Why, and what to do about it.
        reason: String,
    },
    /// The file has no row that can be used.
    #[error("{file}: {reason}")]
    NoRows {
        /// The file's name.
        file: String,
        /// Why there are no rows.
        reason: String,
    },
    /// A model file that cannot be loaded (wrong format, wrong version, inconsistent content).
    #[error("{path}: {reason}")]
    ModelFile {
        /// The model file.
        path: String,
        /// What is wrong and what to do about it.
        reason: String,
    },
    /// A fit-statistics file (`fit --stats`) that cannot be used: the reason names the field.
    #[error("{path}: {reason}")]
    StatsFile {
        /// The statistics file.
        path: String,
        /// What is wrong, naming the field.
        reason: String,
    },
    /// A numerical failure that the input does not explain (a bug, or extreme data).
    #[error("numerical failure: {0}")]
    Numerical(String),
}

impl FitsError {
    /// True when the error is caused by what the user gave (a file, a row, a setting), i.e. the
    /// command-line tool should exit with code 2; false for internal numerical failures.
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, FitsError::Numerical(_))
    }
}

fn range_words(min: f64, max: f64) -> String {
    if max.is_infinite() {
        format!("must be at least {min}")
    } else {
        format!("must be in [{min}, {max}]")
    }
}

fn csv_message(file: &str, line: u64, column: Option<usize>, reason: &str) -> String {
    match column {
        Some(c) => format!("{file}: line {line}, column {c}: {reason}"),
        None => format!("{file}: line {line}: {reason}"),
    }
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, FitsError>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_errors_name_file_line_and_column() {
        let e = FitsError::Csv {
            file: "c.csv".into(),
            line: 3,
            column: Some(4),
            reason: "height_cm = \"abc\" is not allowed: must be a number".into(),
        };
        assert_eq!(
            e.to_string(),
            "c.csv: line 3, column 4: height_cm = \"abc\" is not allowed: must be a number"
        );
        let e = FitsError::Csv {
            file: "c.csv".into(),
            line: 1,
            column: None,
            reason: "the file is empty".into(),
        };
        assert_eq!(e.to_string(), "c.csv: line 1: the file is empty");
        assert!(e.is_bad_input());
        assert!(!FitsError::Numerical("x".into()).is_bad_input());
    }

    #[test]
    fn invalid_setting_message() {
        let e = FitsError::Invalid {
            field: "prior",
            value: "flat".into(),
            allowed: "must be paper or none".into(),
        };
        assert_eq!(
            e.to_string(),
            "prior = \"flat\" is not allowed: must be paper or none"
        );
    }
}
