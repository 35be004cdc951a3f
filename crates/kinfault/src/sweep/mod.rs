//! Locked-joint sweeps (paper eqs. 25 and 29, SPEC §3): lock joint c at
//! `q_c,j = q_min + j·Δq` across its range and evaluate the degraded arm at every angle on the
//! same joint samples (common random numbers).
//!
//! A range of exactly one turn yields `360°/Δq` distinct angles (the end that repeats the
//! start is dropped); a wider range keeps its unwrapped angles but evaluates each physical
//! angle once. The first moving joint is invariant (everything is expressed in its frame),
//! and so is a last joint whose axis passes through the tool origin: it moves neither the
//! tool point nor any other joint's Jacobian column, and it turns the orientations reached at
//! every position by one fixed rotation, which changes no orientation volume. Such sweeps are
//! evaluated once and the result is repeated (the orientation estimate of the other angles
//! would differ only by how the fixed partition of SO(3) happens to cut the turned set).

use crate::ckpi::{ckpi, Ckpi, CostTransform, CKPI_SUB_INDICES};
use crate::error::{Error, Result};
use crate::kinematics::{cross, Pose};
use crate::model::{JointRange, Model};
use crate::sampling::JointSamples;
use crate::workspace::{estimate, EvalOptions, Evaluator, WorkspaceResult};
pub use basis::SweepBasis;

pub mod basis;
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::TAU;

/// The lock angles of a sweep over `range` at `step` (radians).
pub fn sweep_angles(range: JointRange, step: f64) -> Vec<f64> {
    let width = range.width();
    let m = (width / step - 1e-9).ceil().max(0.0) as usize;
    let mut angles: Vec<f64> = (0..=m).map(|j| (range.min + j as f64 * step).min(range.max)).collect();
    angles.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    if (width - TAU).abs() < 1e-9 && angles.len() > 1 {
        angles.pop();
    }
    angles
}

/// Why a sweep was evaluated once.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Invariance {
    /// Every angle evaluated.
    None,
    /// The first moving joint: locking it only rotates the workspace.
    FirstJoint,
    /// A last joint whose axis passes through the tool origin (positions, the Jacobian of the
    /// other joints and the measure of the reachable orientations do not depend on it).
    ToolRoll,
}

/// One sweep: the angles and the workspace figures of the arm locked at each.
#[derive(Clone, Debug, Serialize)]
pub struct Sweep {
    /// Chain number of the swept joint.
    pub joint: usize,
    pub step: f64,
    pub angles: Vec<f64>,
    pub results: Vec<WorkspaceResult>,
    pub invariance: Invariance,
}

impl Sweep {
    /// The six CKPI sub-indices per angle.
    pub fn sub_index_table(&self) -> Vec<[f64; 6]> {
        self.results.iter().map(|r| CKPI_SUB_INDICES.map(|s| s.value(r))).collect()
    }

    pub fn ckpi(&self, transform: CostTransform) -> Ckpi {
        ckpi(&self.sub_index_table(), transform)
    }
}

/// Detects the structural invariance of joint `i` (moving index) of `model`.
pub fn invariance(model: &Model, i: usize) -> Invariance {
    if i == 0 {
        return Invariance::FirstJoint;
    }
    if i + 1 == model.dof() {
        let tool = Pose::from_isometry(&model.tool);
        let a = model.joints[i].axis;
        let c = cross(&[a.x, a.y, a.z], &tool.p);
        let scale = 1.0 + tool.p.iter().map(|v| v.abs()).sum::<f64>();
        if c.iter().all(|v| v.abs() <= 1e-12 * scale) {
            return Invariance::ToolRoll;
        }
    }
    Invariance::None
}

/// Sweeps joint `joint` (chain number) of `model` over `range` at `step` radians, with the
/// other moving joints over `ranges` (indexed like `model.joints`; the swept joint's entry is
/// ignored). Parallel over angles; the result does not depend on the thread count.
pub fn sweep(
    model: &Model,
    ranges: &[JointRange],
    joint: usize,
    range: JointRange,
    step: f64,
    samples: &JointSamples,
    opts: &EvalOptions,
) -> Result<Sweep> {
    if !(step.is_finite() && step > 0.0) {
        return Err(Error::invalid("sweep", "step", step.to_degrees(), "the step must be a positive number of degrees"));
    }
    let mut s = sweep_at(model, ranges, joint, sweep_angles(range, step), samples, opts)?;
    s.step = step;
    Ok(s)
}

/// Like [`sweep`], at explicit lock angles (radians).
pub fn sweep_at(
    model: &Model,
    ranges: &[JointRange],
    joint: usize,
    angles: Vec<f64>,
    samples: &JointSamples,
    opts: &EvalOptions,
) -> Result<Sweep> {
    let i = model.check_moving(joint, "sweep")?;
    let step = if angles.len() > 1 { angles[1] - angles[0] } else { 0.0 };
    let others: Vec<JointRange> = ranges.iter().enumerate().filter(|(k, _)| *k != i).map(|(_, r)| *r).collect();
    let inv = invariance(model, i);
    // Physical angles to evaluate: each distinct one once (or a single one if invariant).
    let key = |a: f64| ((a.rem_euclid(TAU) / 1e-9).round() as i64) % ((TAU / 1e-9).round() as i64);
    let mut distinct: Vec<f64> = Vec::new();
    let mut slot_of = Vec::with_capacity(angles.len());
    for &a in &angles {
        let pos = if inv != Invariance::None && !distinct.is_empty() { Some(0) } else { distinct.iter().position(|&d| key(d) == key(a)) };
        slot_of.push(pos.unwrap_or_else(|| {
            distinct.push(a);
            distinct.len() - 1
        }));
    }
    let evaluated: Vec<WorkspaceResult> = if inv == Invariance::None {
        let basis = SweepBasis::new(model, ranges, i, samples, opts)?;
        distinct
            .par_iter()
            .map_init(Evaluator::new, |ev, &a| {
                basis.fill(a, &mut ev.points);
                estimate(&ev.points, opts, &mut ev.scratch)
            })
            .collect()
    } else {
        let locked = model.locked_at(joint, distinct[0])?;
        vec![Evaluator::new().evaluate(&locked, &others, samples, opts)]
    };
    let results = slot_of.iter().map(|&s| evaluated[s].clone()).collect();
    Ok(Sweep { joint, step, angles, results, invariance: inv })
}
