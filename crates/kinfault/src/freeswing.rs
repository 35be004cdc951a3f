//! The treatment strategy: the optimal lock angle of a free-swinging joint (paper §III.B,
//! eqs. 29–32, docs/DEFINITIONS.md §12).
//!
//! The joint is swept over its physical range; the optimal lock angle maximises the chosen
//! measure (minimises a cost-type sub-index). Angles whose value lies within
//! `tie_tolerance` (relative, default 1e-3) of the best count as tied, and among them the one
//! nearest the stop angle in joint travel `|q − q_stop|` wins (eq. 32): it costs the least time
//! and energy to drive the joint there. Exact ties are common thanks to common random
//! numbers (an invariant joint ties everywhere); the tolerance also catches the near-ties of
//! symmetric arms that differ only by sampling noise.

use crate::criterion::Criterion;
use crate::error::{Error, Result};
use crate::model::{JointNumber, JointRange, Model};
use crate::settings::Settings;
use crate::sweep::Sweep;
use crate::units::{deg, deg_vec};
use serde::Serialize;

/// The treatment of one free-swinging joint.
#[derive(Clone, Debug, Serialize)]
pub struct FreeSwingResult {
    /// Chain number of the joint.
    pub joint: JointNumber,
    /// Stop angle, radians.
    #[serde(rename = "stop_deg", serialize_with = "deg")]
    pub stop: f64,
    /// Optimal lock angle, radians.
    #[serde(rename = "lock_angle_deg", serialize_with = "deg")]
    pub lock_angle: f64,
    /// The measure at the lock angle.
    pub value: f64,
    /// All angles tied with the best (radians).
    #[serde(rename = "tied_deg", serialize_with = "deg_vec")]
    pub tied: Vec<f64>,
    /// The sweep's lock angles (radians).
    #[serde(rename = "angles_deg", serialize_with = "deg_vec")]
    pub angles: Vec<f64>,
    /// The measure at each of `angles`.
    pub values: Vec<f64>,
    /// The sweep the choice was made from.
    #[serde(skip)]
    pub sweep: Sweep,
}

/// Picks the optimal lock angle from a sweep's values (eqs. 31–32): `(chosen, tied)`
/// indices, `None` for an empty sweep.
pub fn choose_lock_angle(angles: &[f64], values: &[f64], stop: f64, cost: bool, tie_tolerance: f64) -> Option<(usize, Vec<usize>)> {
    let best =
        values.iter().copied().fold(if cost { f64::INFINITY } else { f64::NEG_INFINITY }, |b, v| if cost { b.min(v) } else { b.max(v) });
    let tol = tie_tolerance * best.abs();
    let tied: Vec<usize> = (0..values.len()).filter(|&j| (values[j] - best).abs() <= tol).collect();
    let chosen = *tied.iter().min_by(|&&a, &&b| (angles[a] - stop).abs().total_cmp(&(angles[b] - stop).abs()).then(a.cmp(&b)))?;
    Some((chosen, tied))
}

/// Treats a free-swinging failure of joint `joint` that stopped at `stop` (radians): the joint
/// is swept over its physical range at the settings' Δq, the other moving joints over
/// `ranges` (indexed like `model.joints`), and the best angle by `criterion` wins.
pub fn optimal_lock_angle(
    model: &Model,
    ranges: &[JointRange],
    joint: JointNumber,
    stop: f64,
    criterion: &Criterion,
    settings: &Settings,
) -> Result<FreeSwingResult> {
    let i = model.check_moving(joint, "free-swinging")?;
    let physical = model.joints[i].limits;
    if !(stop.is_finite() && physical.contains(stop)) {
        let value = format!("{stop} rad ({}°)", crate::units::degrees(stop));
        return Err(Error::invalid(
            "free-swinging",
            "stop",
            value,
            format!("outside joint {joint}'s physical range {:?}°", physical.degrees()),
        ));
    }
    let sw = settings.sweep(model, ranges, joint, criterion)?;
    let values = sw.values(criterion, settings.transform);
    let (chosen, tied) = choose_lock_angle(&sw.angles, &values, stop, criterion.is_cost(), settings.tie_tolerance)
        .ok_or_else(|| Error::invalid("free-swinging", "joint", joint, "the joint's sweep has no lock angle"))?;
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
