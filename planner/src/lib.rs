//! # rehabplan-planner
//!
//! The personalised planner (DESIGN.md §6): for one patient, the hip swing amplitude n and the
//! man-machine distance d that minimise the predicted joint-angle errors within every limit,
//! by SQP — each subproblem a convex QP in Gauss–Newton form solved by clarabel — seeded from a
//! coarse scan of the box, with a trust region and an ℓ₁ merit function. The plan is
//! re-simulated and every constraint checked at the plan itself.
//!
//! ```
//! use rehabplan_planner::{plan, PlanParams, PlanStatus};
//! let req = PlanParams::default().build()?;
//! let p = plan(&req)?;
//! assert!(matches!(p.status, PlanStatus::Solved | PlanStatus::Infeasible { .. } | PlanStatus::NotConverged));
//! assert!(p.evaluation.x[0] <= 7.0);
//! # Ok::<(), rehabplan_planner::PlanError>(())
//! ```
#![deny(missing_docs)]

pub mod error;
pub mod explain;
pub mod plan;
pub mod problem;
pub mod qp;
pub mod request;
pub mod sqp;

pub use error::{PlanError, Result};
pub use plan::{evaluate, plan, Plan, PlanStatus};
pub use request::{Focus, PlanParams, PlanRequest, RomLimits};
