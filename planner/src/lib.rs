#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod advice;
pub mod batch;
pub mod bounds;
pub mod check;
pub mod closure_margin;
pub mod dial;
pub mod error;
pub mod explain;
pub mod input_range;
pub mod limit;
pub mod limit_set;
pub mod outcome;
pub mod plan;
pub mod plane;
pub mod problem;
pub mod qp;
pub mod report;
pub mod reproduce;
pub mod request;
pub mod solve;
pub mod sqp;

pub use advice::{advice_for, advise, Advice};
pub use bounds::{Bounds, Interval};
pub use check::Violation;
pub use error::{PlanError, Result};
pub use limit::{Limit, LimitOverride, Sense};
pub use limit_set::LimitSetName;
pub use outcome::{Binding, Plan, PlanStatus, Setting};
pub use plan::{evaluate, plan};
pub use request::{Explain, Focus, PlanParams, PlanRequest, RomLimits};
