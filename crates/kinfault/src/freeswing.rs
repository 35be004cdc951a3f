//! The treatment strategy: the optimal lock angle of a free-swinging joint (paper §III.B,
//! eqs. 29–32, SPEC §5).
//!
//! The joint is swept over its physical range; the optimal lock angle maximises the chosen
//! measure (minimises a cost-type sub-index). Angles whose value lies within
//! `tie_tolerance` (relative, default 1e-3) of the best count as tied, and among them the one
//! nearest the stop angle in joint travel `|q − q_stop|` wins (eq. 32): it costs the least time
//! and energy to drive the joint there. Exact ties are common thanks to common random
//! numbers (an invariant joint ties everywhere); the tolerance also catches the near-ties of
//! symmetric arms that differ only by sampling noise.

use crate::ckpi::CostTransform;
use crate::error::Result;
use crate::limits::Criterion;
use crate::model::{JointRange, Model};
use crate::sampling::JointSamples;
use crate::sweep::{Sweep, SweepCache};
use crate::workspace::EvalOptions;
use serde::Serialize;

/// Default relative tie tolerance.
pub const TIE_TOLERANCE: f64 = 1e-3;

#[derive(Clone, Debug, Serialize)]
pub struct FreeSwingResult {
    pub joint: usize,
    /// Stop angle, radians.
    pub stop: f64,
    /// Optimal lock angle, radians.
    pub lock_angle: f64,
    /// The measure at the lock angle.
    pub value: f64,
    /// All angles tied with the best (radians).
    pub tied: Vec<f64>,
    pub angles: Vec<f64>,
    pub values: Vec<f64>,
    #[serde(skip)]
    pub sweep: Sweep,
}

/// Picks the optimal lock angle from a sweep's values (eqs. 31–32).
pub fn choose_lock_angle(angles: &[f64], values: &[f64], stop: f64, cost: bool, tie_tolerance: f64) -> (usize, Vec<usize>) {
    let best =
        values.iter().copied().fold(if cost { f64::INFINITY } else { f64::NEG_INFINITY }, |b, v| if cost { b.min(v) } else { b.max(v) });
    let tol = tie_tolerance * best.abs();
    let tied: Vec<usize> = (0..values.len()).filter(|&j| (values[j] - best).abs() <= tol).collect();
    let chosen = *tied
        .iter()
        .min_by(|&&a, &&b| (angles[a] - stop).abs().total_cmp(&(angles[b] - stop).abs()).then(a.cmp(&b)))
        .expect("a sweep has at least one angle");
    (chosen, tied)
}

/// Treats a free-swinging failure of joint `joint` that stopped at `stop` (radians): the other
/// moving joints keep `ranges` (indexed like `model.joints`).
#[allow(clippy::too_many_arguments)]
pub fn optimal_lock_angle(
    model: &Model,
    ranges: &[JointRange],
    joint: usize,
    stop: f64,
    criterion: &Criterion,
    step: f64,
    samples: &JointSamples,
    eval: &EvalOptions,
    transform: CostTransform,
    tie_tolerance: f64,
    cache: &SweepCache,
) -> Result<FreeSwingResult> {
    let i = model.check_moving(joint, "free-swinging")?;
    let physical = model.joints[i].limits;
    let sw = cache.sweep(model, ranges, joint, physical, step, samples, &criterion.eval_options(eval))?;
    let values = criterion.sweep_values(&sw, transform);
    let (chosen, tied) = choose_lock_angle(&sw.angles, &values, stop, criterion.is_cost(), tie_tolerance);
    Ok(FreeSwingResult {
        joint,
        stop,
        lock_angle: sw.angles[chosen],
        value: values[chosen],
        tied: tied.iter().map(|&j| sw.angles[j]).collect(),
        angles: sw.angles.clone(),
        values,
        sweep: (*sw).clone(),
    })
}
