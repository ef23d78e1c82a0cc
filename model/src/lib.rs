#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod bodies;
pub mod calibration;
pub mod cycle;
pub mod device;
pub mod dh;
pub mod dynamics;
pub mod error;
pub mod input_range;
pub mod integrator;
pub mod kinematics;
mod lanes;
pub mod peaks;
pub mod smoothness;
pub mod subject;
pub mod workspace;

pub use cycle::{Cycle, CycleParams};
pub use device::{CrankDirection, Device, DeviceParams};
pub use error::{ModelError, Result};
pub use subject::{Scaling, Subject, SubjectParams};
