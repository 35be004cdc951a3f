//! kinfault: how a redundant serial arm degrades when joints fail, and what to do about it.
//!
//! An implementation of "Coping Strategy for Multi-Joint Multi-Type Asynchronous Failure of a
//! Space Manipulator" (the paper), with the definitions its lost tables left open fixed in
//! `docs/DEFINITIONS.md`. The modules follow the pipeline:
//!
//! [`model`] → [`kinematics`] → [`indices`] → [`sampling`] / [`workspace`] → [`ckpi`] /
//! [`criterion`] → [`sweep`] → [`settings`] → [`limits`] (prevention) → [`freeswing`]
//! (treatment) → [`strategy`] (coping) → [`planning`] (thresholds, the failure-tolerance map)
//! → [`paper`] (the Section IV study); [`document`] holds the `--json` documents of the single
//! analyses and [`configurations`] the kinematics and indices of many configurations at once.
//!
//! Angles are radians inside the library and degrees at the edges (files, CLI, JSON: see
//! [`units`]).
//!
//! ```
//! use kinfault::{criterion::Criterion, model, settings::Settings, JointNumber};
//!
//! let arm = model::preset("ssrms-5m")?;
//! let settings = Settings { samples: 2_000, step: 30f64.to_radians(), ..Default::default() };
//! // The healthy arm's reachable volume, then J4 locked at every 30° of its range.
//! let volume = Criterion::parse("volume")?;
//! let healthy = settings.evaluate(&arm, &arm.physical_limits(), &volume);
//! let sweep = settings.sweep(&arm, &arm.physical_limits(), JointNumber(4), &volume)?;
//! assert_eq!(sweep.angles.len(), 12);
//! assert!(sweep.results.iter().all(|r| r.reachable_volume_m3 <= 1.2 * healthy.reachable_volume_m3));
//! # Ok::<(), kinfault::Error>(())
//! ```

#![warn(missing_docs)]

pub mod ckpi;
pub mod configurations;
pub mod control;
pub mod criterion;
pub mod document;
pub mod error;
pub mod estimate;
pub mod freeswing;
pub mod ik;
pub mod indices;
pub mod kinematics;
pub mod limits;
pub mod model;
pub mod paper;
pub mod planning;
pub mod sampling;
pub mod settings;
mod simd;
pub mod singular;
pub mod strategy;
pub mod sweep;
pub mod units;
pub mod workspace;

pub use error::{Error, Result};
pub use model::{JointNumber, JointRange, Model};
pub use nalgebra;
