//! Mission planning beyond the paper: the CKPI threshold a task's single-aspect requirements
//! imply (paper §IV.B, first paragraph), and the failure-tolerance map (which failure
//! sequences the arm survives under the coping strategy).
//!
//! Both are built from locked-joint sweeps. A sweep depends only on the arm's state (which
//! joints are locked where), the ranges of the other joints and the swept joint, so sweeps are
//! kept in the settings' [`crate::sweep::SweepCache`] and shared by every sequence that reaches
//! the same state (and with the rest of a study that shares the settings).

use crate::control::{Counter, Progress};
use crate::criterion::{Criterion, Measure};
use crate::error::{Error, Result};
use crate::model::{JointNumber, Model};
use crate::settings::{Mode, PreventionSettings, Settings, Task};
use crate::strategy::{coping_step, CopingState, FailureEvent, JointState, StepOutcome};
use crate::units::{deg, SCHEMA_VERSION};
use serde::Serialize;
use std::collections::HashMap;

// ---------------------------------------------------------------------------------------------
// The CKPI threshold from single-aspect requirements.

/// One locked-failure condition: a joint locked at an angle, with the others at their
/// physical limits.
#[derive(Clone, Debug, Serialize)]
pub struct Condition {
    /// Chain number of the locked joint.
    pub joint: JointNumber,
    /// Lock angle, radians.
    #[serde(rename = "angle_deg", serialize_with = "deg")]
    pub angle: f64,
    /// CI_j within the joint's sweep, on the paper's scale m·CI_j/120 (what `ckpi:X`
    /// compares with; CI_j itself when m = 120).
    pub ckpi: f64,
    /// m·CI_j.
    pub normalized_ckpi: f64,
    /// The jackknife standard error of `ckpi`, on its scale (NaN, written null, without
    /// replicates).
    pub ckpi_standard_error: f64,
    /// Each requirement's value, in the order given…
    pub values: Vec<f64>,
    /// …its jackknife standard error (NaN, written null, without replicates: W_OP and W_OF
    /// without `--orientation-error-bars`)…
    pub standard_errors: Vec<f64>,
    /// …and whether any of them lies within two standard errors of its requirement's
    /// threshold ([`Criterion::within_noise`]): whether this condition qualifies is not
    /// settled at this N.
    pub within_noise: bool,
    /// In the band of a structural singularity (docs/DEFINITIONS.md §18): never the condition
    /// that attains the threshold.
    pub singular: bool,
    /// W_OF, decided by IK, is not resolved in K there ([`crate::workspace::Resolution`]): the
    /// CKPI, and a requirement on W_OF, rest on an upper bound.
    pub full_orientation_unresolved: bool,
}

/// Lock angles of one joint's sweep.
#[derive(Clone, Debug, Serialize)]
pub struct SweepSize {
    /// Chain number.
    pub joint: JointNumber,
    /// m: the CKPI of the sweep sums to 1 over these angles.
    pub angles: usize,
}

/// The CKPI threshold a task's requirements imply.
#[derive(Clone, Debug, Serialize)]
pub struct ThresholdResult {
    /// See [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The requirements, as given.
    pub requirements: Vec<String>,
    /// The requirements' thresholds in the units of their values (ratios resolved against the
    /// healthy arm).
    pub thresholds: Vec<f64>,
    /// The derived threshold: the minimum CKPI over the qualifying conditions, on the paper's
    /// scale (the X of `ckpi:X`)…
    pub ckpi_threshold: f64,
    /// …its jackknife standard error, that of CI_j at the condition that attains it (NaN,
    /// written null, without replicates)…
    pub ckpi_threshold_standard_error: f64,
    /// …and the sub-indices whose noise that error leaves out ([`crate::ckpi::Ckpi::error_leaves_out`]:
    /// W_OF without `--orientation-error-bars`)…
    pub ckpi_error_leaves_out: Vec<&'static str>,
    /// …and its m·CI_j.
    pub normalized_threshold: f64,
    /// The condition that attains the minimum (outside every structural-singularity band, and
    /// where W_OF is resolved in K).
    pub attained_at: Condition,
    /// The minimum over every qualifying condition, when it is flagged ([`Condition::flagged`])
    /// and was left out.
    pub excluded_minimum: Option<Condition>,
    /// With W_OF decided by IK and not resolved in K at some condition: the threshold derived
    /// again with W_OF at 0 there (its lower bound; the CKPI of those sweeps reweighed), the
    /// other end of what W_OF's unknown bias leaves open; `None` when W_OF is resolved
    /// everywhere, or no condition then qualifies.
    pub lower_bound_ckpi_threshold: Option<f64>,
    /// …and the condition that attains it.
    pub lower_bound_attained_at: Option<Condition>,
    /// Conditions where W_OF, decided by IK, is not resolved in K.
    pub full_orientation_unresolved: usize,
    /// Conditions that meet every requirement…
    pub qualified: usize,
    /// …and the conditions, qualifying or not, whose verdict on some requirement is within
    /// noise ([`Condition::within_noise`]).
    pub within_noise: usize,
    /// Conditions in all.
    pub conditions: usize,
    /// Lock angles per sweep.
    pub angles_per_sweep: Vec<SweepSize>,
    /// Every condition.
    #[serde(skip)]
    pub table: Vec<Condition>,
}

impl Condition {
    /// In a structural-singularity band, or with W_OF not resolved in K: never the condition
    /// that attains a threshold.
    pub fn flagged(&self) -> bool {
        self.singular || self.full_orientation_unresolved
    }
}

/// The minimum CKPI over the conditions that meet every requirement: `(index, count)`;
/// flagged conditions ([`Condition::flagged`]) are left out unless `with_flagged`.
pub fn qualifying_minimum(
    table: &[Condition],
    requirements: &[Criterion],
    thresholds: &[f64],
    with_flagged: bool,
) -> Option<(usize, usize)> {
    let ok = |c: &Condition| {
        (with_flagged || !c.flagged()) && requirements.iter().zip(thresholds).zip(&c.values).all(|((r, t), v)| r.satisfied(*v, *t))
    };
    let qualified: Vec<usize> = (0..table.len()).filter(|&j| ok(&table[j])).collect();
    let best = qualified.iter().copied().min_by(|&a, &b| table[a].ckpi.total_cmp(&table[b].ckpi))?;
    Some((best, qualified.len()))
}

/// Derives the CKPI threshold implied by `requirements` (each with a threshold) from every
/// locked-failure condition of `model` at the settings' Δq.
pub fn derive_ckpi_threshold(model: &Model, requirements: &[Criterion], settings: &Settings) -> Result<ThresholdResult> {
    settings.validate()?;
    if requirements.is_empty() {
        return Err(Error::invalid("threshold", "requirements", "none", "give at least one requirement, e.g. volume:1500"));
    }
    if let Some(r) = requirements.iter().find(|r| r.threshold.is_none() || r.measure == Measure::Ckpi) {
        return Err(Error::invalid(
            "threshold",
            "requirement",
            r,
            "a requirement is a single-aspect index with a threshold, e.g. volume:1500",
        ));
    }
    let physical = model.physical_limits();
    let thresholds: Vec<f64> = requirements.iter().map(|r| settings.threshold(model, &physical, r)).collect::<Result<_>>()?;
    // The CKPI needs every index: one sweep per joint serves it and every requirement.
    let ckpi = Criterion::CKPI;
    let mut table = Vec::new();
    // The same conditions with W_OF at 0 where it is not resolved in K.
    let mut lower_table = Vec::new();
    let mut any_unresolved = false;
    let mut per_sweep = Vec::new();
    let mut leaves_out = Vec::new();
    for joint in &model.joints {
        settings.progress.step(&format!("J{}", joint.number));
        let sw = settings.sweep(model, &physical, joint.number, &ckpi)?;
        let c = sw.ckpi(settings.ckpi_definition());
        let m = sw.angles.len();
        // Each criterion's values at the sweep's angles and their standard errors.
        let with_errors = |r: &Criterion| {
            let (values, replicates) = sw.values_with_replicates(r, settings.ckpi_definition());
            let errors = replicates.map_or(vec![f64::NAN; m], |reps| crate::workspace::jackknife::column_errors(&reps, m));
            (values, errors)
        };
        let (_, ckpi_errors) = with_errors(&ckpi);
        let req: Vec<(Vec<f64>, Vec<f64>)> = requirements.iter().map(with_errors).collect();
        per_sweep.push(SweepSize { joint: joint.number, angles: m });
        leaves_out.push(c.error_leaves_out.clone());
        let lower = |r: &Criterion| sw.values_at_full_orientation_lower_bound(r, settings.ckpi_definition()).map(|(v, _)| v);
        let lower_ckpi = lower(&ckpi);
        any_unresolved |= lower_ckpi.is_some();
        let lower_req: Vec<Option<Vec<f64>>> = requirements.iter().map(lower).collect();
        let first = table.len();
        for (j, &ckpi_standard_error) in ckpi_errors.iter().enumerate() {
            let values: Vec<f64> = req.iter().map(|r| r.0[j]).collect();
            let standard_errors: Vec<f64> = req.iter().map(|r| r.1[j]).collect();
            let within_noise = (0..requirements.len()).any(|h| Criterion::within_noise(values[h], thresholds[h], standard_errors[h]));
            table.push(Condition {
                joint: joint.number,
                angle: sw.angles[j],
                ckpi: c.paper_scale[j],
                normalized_ckpi: c.normalized[j],
                ckpi_standard_error,
                values,
                standard_errors,
                within_noise,
                singular: sw.singularities.is_marked(j),
                full_orientation_unresolved: sw.results[j].full_orientation_resolution.is_some_and(|q| !q.resolved),
            });
        }
        for (j, c) in table[first..].iter().enumerate() {
            let mut low = c.clone();
            if let Some(v) = &lower_ckpi {
                low.ckpi = v[j];
                low.normalized_ckpi = v[j] * crate::ckpi::PAPER_ANGLES;
            }
            for (h, l) in lower_req.iter().enumerate() {
                if let Some(l) = l {
                    low.values[h] = l[j];
                }
            }
            lower_table.push(low);
        }
    }
    let excluded_minimum =
        qualifying_minimum(&table, requirements, &thresholds, true).map(|(j, _)| table[j].clone()).filter(|c| c.flagged());
    let (best, qualified) = qualifying_minimum(&table, requirements, &thresholds, false).ok_or_else(|| {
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
        let singular = if excluded_minimum.is_some() {
            " (conditions in a structural-singularity band, where the arm is singular at every configuration or next to it, and those where W_OF is not resolved in K, are left out)"
        } else {
            ""
        };
        Error::Unreachable(format!("no locked-failure condition meets every requirement{singular}: {}", worst.join("; ")))
    })?;
    let lower_bound = if any_unresolved {
        qualifying_minimum(&lower_table, requirements, &thresholds, false).map(|(j, _)| lower_table[j].clone())
    } else {
        None
    };
    Ok(ThresholdResult {
        schema_version: SCHEMA_VERSION,
        requirements: requirements.iter().map(|r| r.to_string()).collect(),
        thresholds,
        ckpi_threshold: table[best].ckpi,
        ckpi_threshold_standard_error: table[best].ckpi_standard_error,
        ckpi_error_leaves_out: leaves_out[per_sweep.iter().position(|w| w.joint == table[best].joint).unwrap_or(0)].clone(),
        normalized_threshold: table[best].normalized_ckpi,
        attained_at: table[best].clone(),
        excluded_minimum,
        lower_bound_ckpi_threshold: lower_bound.as_ref().map(|c| c.ckpi),
        lower_bound_attained_at: lower_bound,
        full_orientation_unresolved: table.iter().filter(|c| c.full_orientation_unresolved).count(),
        qualified,
        within_noise: table.iter().filter(|c| c.within_noise).count(),
        conditions: table.len(),
        angles_per_sweep: per_sweep,
        table,
    })
}

// ---------------------------------------------------------------------------------------------
// The failure-tolerance map.

/// The kind of a failure of the map.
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
    /// Chain number.
    pub joint: JointNumber,
    /// Locked or free-swinging.
    pub kind: FailureKind,
    /// Where the joint ends up locked, radians.
    #[serde(rename = "lock_angle_deg", serialize_with = "deg")]
    pub lock_angle: f64,
    /// The criterion's value of the degraded arm…
    pub value: f64,
    /// …and its jackknife standard error (NaN, written null, without replicates).
    pub standard_error: f64,
    /// The threshold in force before the failure.
    pub threshold: f64,
    /// Whether the value meets it…
    pub pass: bool,
    /// …and whether it lies within two standard errors of it (the verdict may flip with
    /// another seed).
    pub within_noise: bool,
    /// Whether the limits in force after the failure are artificial (maintained/solved
    /// again, D_f > 6) or physical (released).
    pub artificial_after: bool,
}

impl FailureOutcome {
    fn new(o: &StepOutcome, after: &CopingState) -> Self {
        let kind = match o.event {
            FailureEvent::Locked { .. } => FailureKind::Locked,
            FailureEvent::FreeSwinging { .. } => FailureKind::FreeSwinging,
        };
        FailureOutcome {
            joint: o.event.joint(),
            kind,
            lock_angle: o.lock_angle,
            value: o.value,
            standard_error: o.standard_error,
            threshold: o.threshold,
            pass: o.pass,
            within_noise: o.within_noise,
            artificial_after: after.artificial(),
        }
    }
}

/// One sequence of failures.
#[derive(Clone, Debug, Serialize)]
pub struct Sequence {
    /// The failures in order.
    pub failures: Vec<FailureOutcome>,
    /// Every failure of the sequence passed.
    pub survives: bool,
    /// Some failure's verdict lies within two standard errors of its threshold, so that
    /// `survives` may differ with another seed.
    pub within_noise: bool,
}

impl Sequence {
    fn new(failures: Vec<FailureOutcome>) -> Self {
        let survives = failures.iter().all(|f| f.pass);
        let within_noise = failures.iter().any(|f| f.within_noise);
        Sequence { failures, survives, within_noise }
    }
}

/// A survival fraction as a percentage, with the range its verdicts within noise span:
/// `78.6 %`, or `78.6 % (72.4–81.6 % as the verdicts within noise go)`.
pub fn survival_text(fraction: f64, [lo, hi]: [f64; 2]) -> String {
    if lo == hi {
        format!("{:.1} %", 100.0 * fraction)
    } else {
        format!("{:.1} % ({:.1}–{:.1} % as the verdicts within noise go)", 100.0 * fraction, 100.0 * lo, 100.0 * hi)
    }
}

/// The fraction of `sequences` that survive, and its range when every verdict within noise
/// could go either way: `[fraction surely survived, fraction survived or within noise]`.
fn survival(sequences: &[&Sequence]) -> (f64, [f64; 2]) {
    let n = sequences.len().max(1) as f64;
    let count = |f: &dyn Fn(&Sequence) -> bool| sequences.iter().filter(|s| f(s)).count() as f64 / n;
    let surely = |s: &Sequence| s.failures.iter().all(|f| f.pass && !f.within_noise);
    let maybe = |s: &Sequence| s.failures.iter().all(|f| f.pass || f.within_noise);
    (count(&|s| s.survives), [count(&surely), count(&maybe)])
}

/// How often a joint's failure breaks a sequence.
#[derive(Clone, Debug, Serialize)]
pub struct WeakJoint {
    /// Chain number.
    pub joint: JointNumber,
    /// Sequences that fail at a failure of this joint.
    pub failing_sequences: usize,
}

/// The map of one way of running the arm (with or without the prevention strategy).
#[derive(Clone, Debug, Serialize)]
pub struct MapRun {
    /// Whether artificial limits are in force on the healthy arm.
    pub artificial_limits: bool,
    /// The healthy arm's limits in force.
    pub initial_limits: Vec<JointState>,
    /// Why the artificial limits could not be solved (the map then runs on physical limits).
    pub prevention_error: Option<String>,
    /// Every sequence.
    pub sequences: Vec<Sequence>,
    /// Fraction of single failures survived…
    pub single_survival: f64,
    /// …between these two when the verdicts within noise go either way.
    pub single_survival_range: [f64; 2],
    /// Fraction of double failures survived (depth 2)…
    pub double_survival: Option<f64>,
    /// …between these two when the verdicts within noise go either way.
    pub double_survival_range: Option<[f64; 2]>,
    /// Every joint whose failure breaks a sequence, most often first.
    pub weakest_joints: Vec<WeakJoint>,
}

/// The failure-tolerance map.
#[derive(Clone, Debug, Serialize)]
pub struct ToleranceMap {
    /// See [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The task requirement.
    pub criterion: String,
    /// Release or maintain.
    pub mode: Mode,
    /// 1: single failures; 2: ordered pairs.
    pub depth: usize,
    /// Δq, radians.
    #[serde(rename = "step_deg", serialize_with = "deg")]
    pub step: f64,
    /// Run with the prevention strategy.
    pub with_limits: MapRun,
    /// Run on physical limits throughout.
    pub without_limits: MapRun,
    /// The sub-indices whose noise the verdicts' standard errors leave out: W_OF's for a
    /// CKPI map without orientation replicates (`--orientation-error-bars`), so that a verdict
    /// near the threshold may be noisier than its mark says. (A failure whose sweep the cache
    /// serves from one with those replicates, such as `paper`'s Fig. 10 sweep, has them.)
    pub error_leaves_out: Vec<&'static str>,
    /// Sweeps evaluated for the map.
    pub sweeps_evaluated: usize,
    /// Sweeps served from the cache.
    pub sweeps_reused: usize,
}

/// The two failures of `joint` the map tries from `state`: locked at its worst angle inside
/// the limits in force, and free-swinging from the joint's zero position (the map has no stop
/// angle).
fn failures_of(state: &CopingState, joint: JointNumber, task: &Task, settings: &Settings) -> Result<[FailureEvent; 2]> {
    let crit = &task.criterion;
    let i = state.model.check_moving(joint, "failure")?;
    let sw = settings.sweep(&state.model, &state.judged_ranges(task.mode), joint, crit)?;
    let values = sw.values(crit, settings.ckpi_definition());
    let worst = crit.worst_inside(&sw.angles, &values, state.limits[i]).unwrap_or(0);
    Ok([FailureEvent::Locked { joint, angle: sw.angles[worst] }, FailureEvent::FreeSwinging { joint, stop: 0.0 }])
}

/// One run of the map; its own steps go to `progress`, the prevention passes inside it to
/// `settings`, each coping step it makes to `states`.
fn map_run(
    model: &Model,
    task: &Task,
    strategy: Option<PreventionSettings>,
    depth: usize,
    settings: &Settings,
    progress: &Progress,
    states: &Counter,
) -> Result<MapRun> {
    let start = CopingState::new(model.clone(), task, strategy, settings)?;
    let label = if strategy.is_some() { "with limits" } else { "without limits" };
    let mut sequences = Vec::new();
    for a in model.joints.iter().map(|j| j.number) {
        progress.step(&format!("{label} J{a}"));
        for event in failures_of(&start, a, task, settings)? {
            let (o, state) = coping_step(&start, &event, task, settings)?;
            states.add(1);
            let first = FailureOutcome::new(&o, &state);
            sequences.push(Sequence::new(vec![first.clone()]));
            if depth < 2 {
                continue;
            }
            for b in state.model.joints.iter().map(|j| j.number) {
                for event_b in failures_of(&state, b, task, settings)? {
                    let (o_b, after) = coping_step(&state, &event_b, task, settings)?;
                    states.add(1);
                    sequences.push(Sequence::new(vec![first.clone(), FailureOutcome::new(&o_b, &after)]));
                }
            }
        }
    }
    let of_length = |k: usize| sequences.iter().filter(|s| s.failures.len() == k).collect::<Vec<_>>();
    let (single_survival, single_survival_range) = survival(&of_length(1));
    let double = (depth >= 2).then(|| survival(&of_length(2)));
    let mut weak: HashMap<JointNumber, usize> = HashMap::new();
    for sq in sequences.iter().filter(|s| !s.survives) {
        if let Some(f) = sq.failures.iter().find(|f| !f.pass) {
            *weak.entry(f.joint).or_default() += 1;
        }
    }
    let mut weakest_joints: Vec<WeakJoint> =
        weak.into_iter().map(|(joint, failing_sequences)| WeakJoint { joint, failing_sequences }).collect();
    weakest_joints.sort_by(|a, b| b.failing_sequences.cmp(&a.failing_sequences).then(a.joint.cmp(&b.joint)));
    Ok(MapRun {
        artificial_limits: start.artificial(),
        initial_limits: start.summary().limits,
        prevention_error: start.note.clone(),
        sequences,
        single_survival,
        single_survival_range,
        double_survival: double.map(|d| d.0),
        double_survival_range: double.map(|d| d.1),
        weakest_joints,
    })
}

/// The coping steps of one run of the map of an arm of `dof` moving joints: two failures
/// (locked, free-swinging) of each joint, then, at depth 2, two of each joint left.
pub(crate) fn map_states(dof: usize, depth: usize) -> u64 {
    let (d, singles) = (dof as u64, 2 * dof as u64);
    singles + if depth >= 2 { singles * 2 * d.saturating_sub(1) } else { 0 }
}

/// The failure-tolerance map of `model` for `task`: every single failure (depth 1) or every
/// ordered pair of failures of distinct joints and every combination of kinds (depth 2),
/// each handled by the coping step, with and without artificial limits (solved by
/// `prevention`).
pub fn tolerance_map(
    model: &Model,
    task: &Task,
    prevention: &PreventionSettings,
    depth: usize,
    settings: &Settings,
) -> Result<ToleranceMap> {
    settings.validate()?;
    task.validate()?;
    prevention.validate()?;
    if !(1..=2).contains(&depth) {
        return Err(Error::invalid("tolerance map", "depth", depth, "the depth is 1 or 2"));
    }
    if depth == 2 && model.dof() < 2 {
        return Err(Error::invalid("tolerance map", "depth", depth, "depth 2 needs at least two moving joints"));
    }
    // The map reports per failure and counts its coping steps (`"states"`); the prevention
    // passes inside it report their sweeps' angles but not their steps.
    let quiet = Settings { progress: settings.progress.without_steps(), ..settings.clone() };
    let states = settings.progress.counter("states", 2 * map_states(model.dof(), depth));
    let before = settings.cache.counts();
    let with_limits = map_run(model, task, Some(*prevention), depth, &quiet, &settings.progress, &states)?;
    let without_limits = map_run(model, task, None, depth, &quiet, &settings.progress, &states)?;
    let after = settings.cache.counts();
    Ok(ToleranceMap {
        schema_version: SCHEMA_VERSION,
        criterion: task.criterion.to_string(),
        mode: task.mode,
        depth,
        step: settings.step,
        with_limits,
        without_limits,
        error_leaves_out: if task.criterion.measure == crate::criterion::Measure::Ckpi && !settings.eval.orientation_replicates {
            vec![crate::ckpi::SubIndex::FullOrientationVolume.symbol()]
        } else {
            Vec::new()
        },
        sweeps_evaluated: after.0 - before.0,
        sweeps_reused: after.1 - before.1,
    })
}
