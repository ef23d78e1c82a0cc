#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod cohort;
pub mod csv_input;
pub mod error;
pub mod error_model;
pub mod features;
pub mod job;
pub mod metrics;
pub mod model_check;
pub mod model_file;
pub mod number;
pub mod prior;
pub mod regression;
pub mod stats;
pub mod stats_file;
pub mod stream;
pub mod student_t;
pub mod text_file;

pub use error::{FitsError, Result};
pub use error_model::{ErrorModel, Prediction};
pub use features::{Feature, Joint, PatientFeatures};
pub use job::{
    fit_paper_cohort, fit_reader, BadRowPolicy, CohortFit, FitObserver, FitOptions, Reject,
    StatedCheck,
};
pub use metrics::{EndRule, Metric};
pub use prior::{EffectSource, PriorKind};
pub use stream::MAX_RECORD_BYTES;
