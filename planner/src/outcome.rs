//! What a plan is: its status, the setting, its binding limits and their explanations.

use crate::bounds::Bounds;
use crate::check::Violation;
use crate::limit::Limit;
use crate::problem::Evaluation;

/// A setting of the device: n [deg] and d [mm].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Setting {
    /// Hip swing amplitude [deg].
    pub n: f64,
    /// Man-machine distance [mm].
    pub distance_mm: f64,
}

/// The outcome of a plan.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanStatus {
    /// A setting that meets every limit and that the SQP or the polish left with no feasible
    /// improvement to their resolution (a local minimum; the scan seeds make it the box's best).
    Solved,
    /// No setting meets every limit.
    Infeasible {
        /// The limit that makes it so (`None`: each holds somewhere, but not all at once and no
        /// single one is broken at the closest setting).
        limit: Option<Limit>,
        /// What a therapist reads.
        sentence: String,
        /// The nearest setting that would work beyond the request's box, if any.
        nearest: Option<Setting>,
    },
    /// Neither the SQP's stopping rules nor the polish's resolution was reached within their
    /// budgets; the best feasible point found is returned.
    NotConverged,
}

impl PlanStatus {
    /// Stable word for reports and JSON.
    pub fn as_str(&self) -> &'static str {
        match self {
            PlanStatus::Solved => "solved",
            PlanStatus::Infeasible { .. } => "infeasible",
            PlanStatus::NotConverged => "not_converged",
        }
    }
}

/// A binding limit at the plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Binding {
    /// The limit.
    pub limit: Limit,
    /// Its multiplier: how much the objective F would fall per unit the limit is relaxed
    /// (from the QP at the plan, linearised).
    pub multiplier: f64,
    /// The explanation a therapist reads.
    pub explanation: String,
}

/// A plan: the setting, everything known about it, and why it is what it is.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Solved, infeasible or not converged.
    pub status: PlanStatus,
    /// The dialled setting's full evaluation (for an infeasible plan: the least-violating
    /// setting found, which is no setting to use and is never reported as one).
    pub evaluation: Evaluation,
    /// The continuous optimum the dialled setting was rounded from (feasible plans only).
    pub continuous_optimum: Option<Setting>,
    /// The box around the dialled setting over which every limit holds (dialled plans only).
    pub tolerance: Option<Bounds>,
    /// The box searched.
    pub bounds: Bounds,
    /// The binding limits with their multipliers and explanations.
    pub binding: Vec<Binding>,
    /// Limits broken at the returned setting.
    pub violations: Vec<Violation>,
    /// SQP iterations of the winning start.
    pub iterations: usize,
    /// Cautions about how the plan was found (e.g. QPs solved to reduced accuracy).
    pub warnings: Vec<String>,
    /// Wall time of the plan (scan, SQP, checks, explanation) [µs].
    pub solve_us: u128,
}
