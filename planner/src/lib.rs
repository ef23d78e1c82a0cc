#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod error;
pub mod explain;
pub mod plan;
pub mod plane;
pub mod problem;
pub mod qp;
pub mod request;
pub mod sqp;

pub use error::{PlanError, Result};
pub use plan::{evaluate, plan, Plan, PlanStatus};
pub use request::{Focus, PlanParams, PlanRequest, RomLimits};
