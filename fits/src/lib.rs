//! Cohort data, error metrics and error models (see issue 4).
#![deny(missing_docs)]

pub mod cohort;
pub mod error;
pub mod features;
pub mod metrics;
pub mod number;
pub mod prior;
pub mod regression;
pub mod stats;
pub mod student_t;

pub use error::{FitsError, Result};
pub use features::{Feature, Joint, PatientFeatures};
