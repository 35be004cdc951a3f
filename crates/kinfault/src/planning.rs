//! Mission planning beyond the paper: the CKPI threshold a task's single-aspect requirements
//! imply (paper §IV.B, first paragraph), and the failure-tolerance map (which failure
//! sequences the arm survives under the coping strategy).
//!
//! Both are built from locked-joint sweeps. A sweep depends only on the arm's state (which
//! joints are locked where), the ranges of the other joints and the swept joint, so sweeps are
//! kept in a [`SweepCache`] and shared by every sequence that reaches the same state (and with
//! the rest of a study that passes the same cache).

use crate::ckpi::CostTransform;
use crate::error::{Error, Result};
use crate::freeswing::choose_lock_angle;
use crate::limits::{artificial_limits, reference_value, Criterion, LimitsOptions, Measure, Method, Mode};
use crate::model::{JointRange, Model};
use crate::sampling::JointSamples;
use crate::sweep::{Sweep, SweepCache};
use crate::workspace::EvalOptions;
use serde::Serialize;
use std::collections::HashMap;
use std::sync::Arc;

/// What every sweep of a study shares.
pub struct SweepSettings<'a> {
    pub samples: &'a JointSamples,
    pub step: f64,
    pub eval: EvalOptions,
    pub transform: CostTransform,
}

impl SweepSettings<'_> {
    /// The sweep of joint `joint` of `model` over its physical range at `self.step`, the
    /// others over `ranges`, computing what `eval` asks for.
    fn sweep(&self, cache: &SweepCache, model: &Model, ranges: &[JointRange], joint: usize, eval: &EvalOptions) -> Result<Arc<Sweep>> {
        let i = model.check_moving(joint, "sweep")?;
        cache.sweep(model, ranges, joint, model.joints[i].limits, self.step, self.samples, eval)
    }
}

// ---------------------------------------------------------------------------------------------
// The CKPI threshold from single-aspect requirements.

/// One locked-failure condition: a joint locked at an angle, with the others at their
/// physical limits.
#[derive(Clone, Debug, Serialize)]
pub struct Condition {
    pub joint: usize,
    pub angle_deg: f64,
    /// CI_j within the joint's sweep, and m·CI_j.
    pub ckpi: f64,
    pub normalized_ckpi: f64,
    /// Each requirement's value, in the order given.
    pub values: Vec<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ThresholdResult {
    pub requirements: Vec<String>,
    /// The requirements' thresholds in the units of their values (ratios resolved against the
    /// healthy arm).
    pub thresholds: Vec<f64>,
    /// The derived thresholds: the minimum CKPI over the qualifying conditions.
    pub ckpi_threshold: f64,
    pub normalized_threshold: f64,
    /// The condition that attains the minimum.
    pub attained_at: Condition,
    pub qualified: usize,
    pub conditions: usize,
    /// Lock angles per sweep (the CKPI of a sweep sums to 1 over them).
    pub angles_per_sweep: Vec<(usize, usize)>,
    #[serde(skip)]
    pub table: Vec<Condition>,
}

/// The minimum CKPI over the conditions that meet every requirement: `(index, count)`.
pub fn qualifying_minimum(table: &[Condition], requirements: &[Criterion], thresholds: &[f64]) -> Option<(usize, usize)> {
    let ok = |c: &Condition| requirements.iter().zip(thresholds).zip(&c.values).all(|((r, t), v)| r.satisfied(*v, *t));
    let qualified: Vec<usize> = (0..table.len()).filter(|&j| ok(&table[j])).collect();
    let best = qualified.iter().copied().min_by(|&a, &b| table[a].ckpi.total_cmp(&table[b].ckpi))?;
    Some((best, qualified.len()))
}

/// Derives the CKPI threshold implied by `requirements` (each with a threshold) from every
/// locked-failure condition of `model` at `step`.
pub fn derive_ckpi_threshold(
    model: &Model,
    requirements: &[Criterion],
    s: &SweepSettings,
    cache: &SweepCache,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<ThresholdResult> {
    if requirements.is_empty() {
        return Err(Error::invalid("threshold", "--require", "none", "give at least one requirement, e.g. --require volume:1500"));
    }
    if let Some(r) = requirements.iter().find(|r| r.threshold.is_none() || r.measure == Measure::Ckpi) {
        return Err(Error::invalid("--require", "value", r, "a requirement is a single-aspect index with a threshold, e.g. volume:1500"));
    }
    let physical = model.physical_limits();
    let thresholds: Vec<f64> = requirements
        .iter()
        .map(|r| r.threshold_value(|| reference_value(model, &physical, s.samples, r, &s.eval)).expect("checked above"))
        .collect();
    let ckpi = Criterion::CKPI;
    // The CKPI needs every index: one sweep per joint serves it and every requirement.
    let all = ckpi.eval_options(&s.eval);
    let mut table = Vec::new();
    let mut per_sweep = Vec::new();
    for joint in &model.joints {
        progress(&format!("J{}", joint.number));
        let sw = s.sweep(cache, model, &physical, joint.number, &all)?;
        let c = ckpi.sweep_values(&sw, s.transform);
        let req: Vec<Vec<f64>> = requirements.iter().map(|r| r.sweep_values(&sw, s.transform)).collect();
        let m = sw.angles.len();
        per_sweep.push((joint.number, m));
        for j in 0..m {
            table.push(Condition {
                joint: joint.number,
                angle_deg: sw.angles[j].to_degrees(),
                ckpi: c[j],
                normalized_ckpi: c[j] * m as f64,
                values: req.iter().map(|r| r[j]).collect(),
            });
        }
    }
    let (best, qualified) = qualifying_minimum(&table, requirements, &thresholds).ok_or_else(|| {
        let worst: Vec<String> = requirements
            .iter()
            .enumerate()
            .map(|(h, r)| {
                let best = table.iter().map(|c| c.values[h]).fold(if r.is_cost() { f64::INFINITY } else { f64::NEG_INFINITY }, |a, v| {
                    if r.better(v, a) {
                        v
                    } else {
                        a
                    }
                });
                format!("{r} (threshold {:.6}, best condition {:.6})", thresholds[h], best)
            })
            .collect();
        Error::Unreachable(format!("no locked-failure condition meets every requirement: {}", worst.join("; ")))
    })?;
    Ok(ThresholdResult {
        requirements: requirements.iter().map(|r| r.to_string()).collect(),
        thresholds,
        ckpi_threshold: table[best].ckpi,
        normalized_threshold: table[best].normalized_ckpi,
        attained_at: table[best].clone(),
        qualified,
        conditions: table.len(),
        angles_per_sweep: per_sweep,
        table,
    })
}

// ---------------------------------------------------------------------------------------------
// The failure-tolerance map.

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FailureKind {
    /// Locked at the worst angle inside the limits in force.
    Locked,
    /// Free-swinging, locked at its optimal angle.
    FreeSwinging,
}

/// One failure of a sequence and the state it leaves.
#[derive(Clone, Debug, Serialize)]
pub struct FailureOutcome {
    pub joint: usize,
    pub kind: FailureKind,
    pub lock_angle_deg: f64,
    pub value: f64,
    pub threshold: f64,
    pub pass: bool,
    /// Whether the limits in force after the failure are artificial (maintained/solved
    /// again, D_f > 6) or physical (released).
    pub artificial_after: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct Sequence {
    pub failures: Vec<FailureOutcome>,
    /// Every failure of the sequence passed.
    pub survives: bool,
}

/// The map of one way of running the arm (with or without the prevention strategy).
#[derive(Clone, Debug, Serialize)]
pub struct MapRun {
    pub artificial_limits: bool,
    pub initial_limits_deg: Vec<(usize, [f64; 2])>,
    /// Why the artificial limits could not be solved (the map then runs on physical limits).
    pub prevention_error: Option<String>,
    pub sequences: Vec<Sequence>,
    pub single_survival: f64,
    pub double_survival: Option<f64>,
    /// Joints ordered by how many sequences fail at a failure of theirs: (joint, count).
    pub weakest_joints: Vec<(usize, usize)>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ToleranceMap {
    pub criterion: String,
    pub mode: Mode,
    pub depth: usize,
    pub step_deg: f64,
    pub with_limits: MapRun,
    pub without_limits: MapRun,
    pub sweeps_evaluated: usize,
    pub sweeps_reused: usize,
}

/// Settings of the map.
pub struct ToleranceOptions {
    pub criterion: Criterion,
    pub mode: Mode,
    pub depth: usize,
    pub tolerance: f64,
    pub max_iterations: usize,
    pub tie_tolerance: f64,
}

/// The limits in force for a state: artificial when D_f > 6 and prevention is used, else
/// physical. An unsolvable prevention falls back to physical limits and says why.
fn limits_in_force(
    model: &Model,
    prevent: bool,
    o: &ToleranceOptions,
    s: &SweepSettings,
    cache: &SweepCache,
) -> (Vec<JointRange>, bool, Option<String>) {
    if !(prevent && model.dof() > 6) {
        return (model.physical_limits(), false, None);
    }
    let lo = LimitsOptions {
        criterion: o.criterion,
        mode: o.mode,
        method: Method::Auto,
        step: s.step,
        tolerance: o.tolerance,
        max_iterations: o.max_iterations,
        transform: s.transform,
        eval: s.eval.clone(),
    };
    match artificial_limits(model, s.samples, &lo, cache, &|_| {}) {
        Ok(r) => (r.limits, true, None),
        Err(e) => (model.physical_limits(), false, Some(e.to_string())),
    }
}

/// One failure judged from a state: (kind, lock angle, value, threshold, pass).
type Judged = (FailureKind, f64, f64, f64, bool);

/// The criterion's threshold in a state (a ratio is resolved against the arm of that state
/// under its limits in force); the same for every joint that may fail next.
fn state_threshold(model: &Model, limits: &[JointRange], o: &ToleranceOptions, s: &SweepSettings) -> f64 {
    let crit = &o.criterion;
    crit.threshold_value(|| reference_value(model, limits, s.samples, crit, &s.eval)).expect("the map's criterion has a threshold")
}

/// Both failures of `joint` from a state whose threshold is `threshold`.
fn failures_of(
    model: &Model,
    limits: &[JointRange],
    threshold: f64,
    joint: usize,
    o: &ToleranceOptions,
    s: &SweepSettings,
    cache: &SweepCache,
) -> Result<Vec<Judged>> {
    let crit = &o.criterion;
    let i = model.check_moving(joint, "failure")?;
    let judged = match o.mode {
        Mode::Release => model.physical_limits(),
        Mode::Maintain => limits.to_vec(),
    };
    let sw = s.sweep(cache, model, &judged, joint, &crit.eval_options(&s.eval))?;
    let values = crit.sweep_values(&sw, s.transform);
    let (angles, values) = (&sw.angles, &values);
    let worst = crit.worst_inside(angles, values, limits[i]).unwrap_or(0);
    // Free swinging: stopped at the joint's zero position (the map has no stop angle).
    let (best, _) = choose_lock_angle(angles, values, 0.0, crit.is_cost(), o.tie_tolerance);
    Ok([(FailureKind::Locked, worst), (FailureKind::FreeSwinging, best)]
        .into_iter()
        .map(|(k, j)| (k, angles[j], values[j], threshold, crit.satisfied(values[j], threshold)))
        .collect())
}

fn map_run(
    model: &Model,
    prevent: bool,
    o: &ToleranceOptions,
    s: &SweepSettings,
    cache: &SweepCache,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<MapRun> {
    let (limits, artificial, prevention_error) = limits_in_force(model, prevent, o, s, cache);
    let threshold = state_threshold(model, &limits, o, s);
    let mut sequences = Vec::new();
    let mut singles = (0usize, 0usize);
    let mut doubles = (0usize, 0usize);
    for a in model.joints.iter().map(|j| j.number) {
        progress(&format!("{} J{a}", if prevent { "with limits" } else { "without limits" }));
        for (kind, angle, value, threshold, pass) in failures_of(model, &limits, threshold, a, o, s, cache)? {
            let state = model.locked_at(a, angle)?;
            let (next, next_artificial, _) = limits_in_force(&state, prevent, o, s, cache);
            let first = FailureOutcome {
                joint: a,
                kind,
                lock_angle_deg: angle.to_degrees(),
                value,
                threshold,
                pass,
                artificial_after: next_artificial,
            };
            singles = (singles.0 + pass as usize, singles.1 + 1);
            sequences.push(Sequence { failures: vec![first.clone()], survives: pass });
            if o.depth < 2 {
                continue;
            }
            let next_threshold = state_threshold(&state, &next, o, s);
            for b in state.joints.iter().map(|j| j.number) {
                let state_b: Vec<_> = failures_of(&state, &next, next_threshold, b, o, s, cache)?;
                for (kind_b, angle_b, value_b, threshold_b, pass_b) in state_b {
                    let after = state.locked_at(b, angle_b)?;
                    let second = FailureOutcome {
                        joint: b,
                        kind: kind_b,
                        lock_angle_deg: angle_b.to_degrees(),
                        value: value_b,
                        threshold: threshold_b,
                        pass: pass_b,
                        artificial_after: prevent && after.dof() > 6,
                    };
                    let survives = pass && pass_b;
                    doubles = (doubles.0 + survives as usize, doubles.1 + 1);
                    sequences.push(Sequence { failures: vec![first.clone(), second], survives });
                }
            }
        }
    }
    let mut weak: HashMap<usize, usize> = HashMap::new();
    for sq in sequences.iter().filter(|s| !s.survives) {
        if let Some(f) = sq.failures.iter().find(|f| !f.pass) {
            *weak.entry(f.joint).or_default() += 1;
        }
    }
    let mut weakest_joints: Vec<(usize, usize)> = weak.into_iter().collect();
    weakest_joints.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    Ok(MapRun {
        artificial_limits: artificial,
        initial_limits_deg: model.joints.iter().zip(&limits).map(|(j, r)| (j.number, r.degrees())).collect(),
        prevention_error,
        sequences,
        single_survival: singles.0 as f64 / singles.1.max(1) as f64,
        double_survival: (o.depth >= 2).then(|| doubles.0 as f64 / doubles.1.max(1) as f64),
        weakest_joints,
    })
}

/// The failure-tolerance map of `model` for `o.criterion`: every single failure (depth 1) or
/// every ordered pair of failures of distinct joints and every combination of kinds (depth 2),
/// each handled by the coping strategy, with and without artificial limits.
pub fn tolerance_map(
    model: &Model,
    o: &ToleranceOptions,
    s: &SweepSettings,
    cache: &SweepCache,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<ToleranceMap> {
    if o.criterion.threshold.is_none() {
        return Err(Error::invalid("tolerance", "--criterion", o.criterion, "the map needs a threshold, e.g. ckpi:0.006"));
    }
    if !(1..=2).contains(&o.depth) {
        return Err(Error::invalid("tolerance", "--depth", o.depth, "the depth is 1 or 2"));
    }
    if o.depth == 2 && model.dof() < 2 {
        return Err(Error::invalid("tolerance", "--depth", o.depth, "depth 2 needs at least two moving joints"));
    }
    let before = cache.counts();
    let with_limits = map_run(model, true, o, s, cache, progress)?;
    let without_limits = map_run(model, false, o, s, cache, progress)?;
    let after = cache.counts();
    let (sweeps_evaluated, sweeps_reused) = (after.0 - before.0, after.1 - before.1);
    Ok(ToleranceMap {
        criterion: o.criterion.to_string(),
        mode: o.mode,
        depth: o.depth,
        step_deg: s.step.to_degrees(),
        with_limits,
        without_limits,
        sweeps_evaluated,
        sweeps_reused,
    })
}
