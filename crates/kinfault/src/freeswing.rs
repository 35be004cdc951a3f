//! The treatment strategy: the optimal lock angle of a free-swinging joint (paper §III.B,
//! eqs. 29–32, docs/DEFINITIONS.md §12).
//!
//! The joint is swept over its physical range; the optimal lock angle maximises the chosen
//! measure (minimises a cost-type sub-index). Angles whose value lies within
//! `tie_tolerance` (relative, default 1e-3) of the best count as tied, and so do those whose
//! difference from the best is within two jackknife standard errors of that difference
//! (docs/ESTIMATORS.md, "Error bars": with common random numbers it is far smaller than
//! either value's own error): the sweep cannot tell them apart. Among the tied angles the one
//! nearest the stop angle in joint travel `|q − q_stop|` wins (eq. 32): it costs the least time
//! and energy to drive the joint there. Exact ties are common thanks to common random
//! numbers (an invariant joint ties everywhere).
//!
//! A lock angle in the band of a structural singularity (docs/DEFINITIONS.md §18) is never
//! chosen: the cost-type spreads are smallest where the arm is uniformly bad, so the CKPI's
//! reciprocals spike beside such angles. The choice comes from the other angles, and the
//! result says when the unconstrained optimum was excluded.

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
    /// The measure at the lock angle…
    pub value: f64,
    /// …and its jackknife standard error (NaN, written null, without replicates).
    pub standard_error: f64,
    /// All angles tied with the best (radians): within the tie tolerance, or within two
    /// standard errors of their difference from it.
    #[serde(rename = "tied_deg", serialize_with = "deg_vec")]
    pub tied: Vec<f64>,
    /// Whether the ties were judged against the noise too (the sweep had the criterion's
    /// replicates).
    pub ties_within_noise: bool,
    /// The sweep's lock angles (radians).
    #[serde(rename = "angles_deg", serialize_with = "deg_vec")]
    pub angles: Vec<f64>,
    /// The measure at each of `angles`.
    pub values: Vec<f64>,
    /// Per angle of `angles`: in the band of a structural singularity, never chosen.
    pub singular: Vec<bool>,
    /// The optimum over every angle, when it lies in a band and was therefore not chosen.
    pub excluded_optimum: Option<ExcludedOptimum>,
    /// Every lock angle is marked (the arm is singular at every configuration whatever the
    /// angle): the choice is then made over every angle outside the bands, or over all.
    pub singular_everywhere: bool,
    /// With W_OF at its lower bound, 0, at the angles where it is not resolved
    /// ([`Sweep::with_unresolved_full_orientation_at_zero`]): the lock angle the same rule
    /// chooses (radians; `None` where the criterion does not use W_OF or W_OF is resolved at
    /// every angle).
    #[serde(rename = "lower_bound_lock_angle_deg", serialize_with = "crate::units::option_deg")]
    pub lower_bound_lock_angle: Option<f64>,
    /// Whether the lock angle is among the angles tied there, and they are not every angle
    /// the choice was made from (while the angles tied on the estimates are not): `false`
    /// means the choice rests on W_OF figures whose bias is not known.
    pub robust_to_unresolved_full_orientation: Option<bool>,
    /// With W_OF at its lower bound every angle ties (as when the criterion is W_OF itself
    /// and every W_OF that is not 0 is unresolved): the lower bound cannot confirm the choice.
    #[serde(skip)]
    pub lower_bound_ties_everywhere: bool,
    /// The sweep the choice was made from.
    #[serde(skip)]
    pub sweep: Sweep,
}

impl FreeSwingResult {
    /// Where the criterion uses W_OF and W_OF is not resolved at some angles: which
    /// ([`Sweep::describe_unresolved`]), and whether the choice holds with W_OF at its lower
    /// bound there.
    pub fn describe_unresolved(&self) -> Option<String> {
        let robust = self.robust_to_unresolved_full_orientation?;
        let then = match (robust, self.lower_bound_lock_angle) {
            (true, _) => format!("{:.1}° ties with the best there too", self.lock_angle.to_degrees()),
            (false, _) if self.lower_bound_ties_everywhere => {
                "every angle ties, so nothing confirms this lock angle: it rests on W_OF figures whose bias is not known".to_string()
            }
            (false, Some(a)) => {
                format!("the rule chooses {:.1}° instead: this lock angle rests on W_OF figures whose bias is not known", a.to_degrees())
            }
            (false, None) => "no angle is left to choose".to_string(),
        };
        Some(format!("{}; with W_OF at its lower bound, 0, at those angles {then}", self.sweep.describe_unresolved(None)?))
    }
}

/// The unconstrained optimum of a free-swing sweep, left out because it lies in the band of a
/// structural singularity.
#[derive(Clone, Debug, Serialize)]
pub struct ExcludedOptimum {
    /// Where it lies, radians.
    #[serde(rename = "lock_angle_deg", serialize_with = "deg")]
    pub lock_angle: f64,
    /// The measure there.
    pub value: f64,
    /// Why it was left out.
    pub reason: String,
}

/// Picks the optimal lock angle from a sweep's values (eqs. 31–32) among the angles not
/// `excluded` (indexed like `angles`; an empty mask excludes none): `(chosen, tied)` indices,
/// `None` when no angle is left. With the values' jackknife `replicates` (`[g][j]`), an angle
/// also ties when its difference from the best is within two standard errors of that
/// difference.
pub fn choose_lock_angle(
    angles: &[f64],
    (values, replicates): (&[f64], Option<&[Vec<f64>]>),
    stop: f64,
    cost: bool,
    tie_tolerance: f64,
    excluded: &[bool],
) -> Option<(usize, Vec<usize>)> {
    let open: Vec<usize> = (0..values.len()).filter(|&j| !excluded.get(j).copied().unwrap_or(false)).collect();
    let better = |a: f64, b: f64| if cost { a < b } else { a > b };
    let top = open.iter().copied().reduce(|b, j| if better(values[j], values[b]) { j } else { b })?;
    let best = values[top];
    let tol = tie_tolerance * best.abs();
    let noise = |j: usize| replicates.map_or(0.0, |r| 2.0 * crate::workspace::jackknife::standard_error(r.iter().map(|x| x[j] - x[top])));
    let tied: Vec<usize> = open.into_iter().filter(|&j| (values[j] - best).abs() <= tol.max(noise(j))).collect();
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
    let (values, replicates) = sw.values_with_replicates(criterion, settings.ckpi_definition());
    let sing = &sw.singularities;
    let singular = sing.marked.clone();
    // Every angle marked: choose among those outside the bands (or all), and say so.
    let everywhere = sing.everywhere();
    let mask = sing.closed(&sw.angles);
    let choose = |mask: &[bool]| {
        choose_lock_angle(&sw.angles, (&values, replicates.as_deref()), stop, criterion.is_cost(), settings.tie_tolerance, mask)
    };
    let (chosen, tied) =
        choose(&mask).ok_or_else(|| Error::invalid("free-swinging", "joint", joint, "the joint's sweep has no lock angle"))?;
    let excluded_optimum = choose(&[]).filter(|&(free, _)| free != chosen && mask.get(free).copied().unwrap_or(false)).map(|(free, _)| {
        let band = sing.band_of(sw.angles[free]).map_or_else(|| "a structural singularity".to_string(), |b| b.describe());
        ExcludedOptimum {
            lock_angle: sw.angles[free],
            value: values[free],
            reason: format!("the arm locked there is singular at every configuration or next to it: J{joint} {band}"),
        }
    });
    // The same rule with W_OF at its lower bound where it is not resolved. Where every angle
    // left to choose from ties there, the bound says nothing about the choice.
    let open = if mask.is_empty() { sw.angles.len() } else { mask.iter().filter(|&&m| !m).count() };
    let everything = |set: &[usize]| set.len() == open;
    let lower = sw.values_at_full_orientation_lower_bound(criterion, settings.ckpi_definition()).and_then(|(v, reps)| {
        choose_lock_angle(&sw.angles, (&v, reps.as_deref()), stop, criterion.is_cost(), settings.tie_tolerance, &mask)
    });
    Ok(FreeSwingResult {
        joint,
        stop,
        lock_angle: sw.angles[chosen],
        value: values[chosen],
        standard_error: replicates.as_deref().map_or(f64::NAN, |r| crate::workspace::jackknife::column_error(r, chosen)),
        tied: tied.iter().map(|&j| sw.angles[j]).collect(),
        ties_within_noise: replicates.is_some(),
        angles: sw.angles.clone(),
        values,
        singular,
        excluded_optimum,
        singular_everywhere: everywhere,
        lower_bound_lock_angle: lower.as_ref().map(|(j, _)| sw.angles[*j]),
        robust_to_unresolved_full_orientation: lower
            .as_ref()
            .map(|(_, low)| low.contains(&chosen) && (!everything(low) || everything(&tied))),
        lower_bound_ties_everywhere: lower.as_ref().is_some_and(|(_, low)| everything(low)),
        sweep: (*sw).clone(),
    })
}
