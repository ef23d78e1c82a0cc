//! The one error type of the planner library.

use rehabplan_fits::FitsError;
use rehabplan_model::ModelError;

/// What can go wrong when a plan is requested (bad input); "infeasible" is an outcome, not this.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    /// A parameter outside its range or not an allowed word (the model's variants and messages).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The error model could not be used.
    #[error(transparent)]
    Fits(#[from] FitsError),
    /// The patients file cannot be read (names the file, the line and the column).
    #[error("{0}")]
    Patients(String),
    /// The QP solver failed on a subproblem (not an outcome of the plan: a numerical failure).
    #[error("QP subproblem failed: {0}")]
    Qp(String),
}

impl PlanError {
    /// Whether the error is the user's input (exit code 2) rather than a numerical failure.
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, PlanError::Qp(_))
    }
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, PlanError>;
