//! kinfault: how a redundant serial arm degrades when joints fail, and what to do about it.
//!
//! An implementation of "Coping Strategy for Multi-Joint Multi-Type Asynchronous Failure of a
//! Space Manipulator" (the paper) with the definitions fixed in the project's SPEC. The modules
//! follow the pipeline:
//!
//! [`model`] → [`kinematics`] → [`indices`] → [`sampling`] / [`workspace`] → [`sweep`] /
//! [`ckpi`] → [`limits`] (prevention) → [`freeswing`] (treatment) → [`strategy`] (coping)
//! → [`paper`] (the Section IV study) → [`report`].
//!
//! Angles are radians inside the library and degrees at the edges (files, CLI, JSON).

pub mod error;
pub mod indices;
pub mod kinematics;
pub mod model;

pub use error::{Error, Result};
pub use model::{JointRange, Model};
pub mod report;
pub mod sampling;
mod simd;
pub mod workspace;
pub use nalgebra;
pub mod ckpi;
pub mod freeswing;
pub mod limits;
pub mod paper;
pub mod planning;
pub mod strategy;
pub mod sweep;
