//! # rehabplan-model
//!
//! The leg on a seated pedal trainer as a closed planar five-bar linkage
//! hip–thigh–shank–foot–crank–frame (DESIGN.md §3–§4): parameters, D-H forward kinematics,
//! closed-form loop closure with analytic rates, accelerations and jerks, inverse kinematics,
//! the workspace, the article's training cycle and the calibration of the device geometry.
//!
//! SI units inside (m, kg, s, rad); clinical units only in the `*Params` inputs.
//!
//! ```
//! use rehabplan_model::{cycle, kinematics::Linkage, Device, Subject, CycleParams};
//! let link = Linkage::new(&Subject::reference(), &Device::reference());
//! let samples = cycle::simulate(&link, &CycleParams::default().build()?)?;
//! assert_eq!(samples.len(), 51);
//! # Ok::<(), rehabplan_model::ModelError>(())
//! ```
#![deny(missing_docs)]

pub mod bodies;
pub mod calibration;
pub mod cycle;
pub mod device;
pub mod dh;
pub mod dynamics;
pub mod error;
pub mod kinematics;
pub mod smoothness;
pub mod subject;
pub mod workspace;

pub use cycle::{Cycle, CycleParams};
pub use device::{CrankDirection, Device, DeviceParams};
pub use error::{ModelError, Result};
pub use subject::{Scaling, Subject, SubjectParams};
