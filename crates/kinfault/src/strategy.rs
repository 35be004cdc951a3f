//! The coping strategy for multi-joint multi-type asynchronous failure (paper §III.C, Fig. 2,
//! eqs. 33–34, SPEC §5): a state machine over an ordered list of failure events.
//!
//! Start: with D_f > 6 the prevention strategy's artificial limits apply (eq. 33), otherwise
//! the physical limits. A `Locked` event locks the joint where it is (a warning is recorded
//! when that lies outside its range in force); a `FreeSwinging` event is treated by locking
//! the joint at its optimal lock angle. After every event, D_f > 6 solves the artificial
//! limits again for the healthy joints, D_f ≤ 6 releases them to their physical limits
//! (eq. 34). The degraded arm is judged like the prevention strategy judges it: healthy
//! joints at physical limits in release mode, at the limits in force in maintain mode; a CKPI
//! value is the CI of the lock angle within the sweep of the failed joint over its physical
//! range (the lock angle replaces the nearest sweep angle, so m stays the same).

use crate::ckpi::CostTransform;
use crate::error::{Error, Result};
use crate::freeswing::optimal_lock_angle;
use crate::limits::{artificial_limits, reference_value, Criterion, LimitsOptions, LimitsResult, Measure, Method, Mode};
use crate::model::{JointRange, Model};
use crate::sampling::JointSamples;
use crate::sweep::{sweep_angles, SweepCache};
use crate::workspace::{EvalOptions, Evaluator};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A failure of one joint.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum FailureEvent {
    /// The joint loses its motion and stays at `angle` (radians).
    Locked { joint: usize, angle: f64 },
    /// The joint loses its drive but keeps its brake; it came to rest at `stop` (radians).
    FreeSwinging { joint: usize, stop: f64 },
}

impl FailureEvent {
    pub fn joint(&self) -> usize {
        match *self {
            FailureEvent::Locked { joint, .. } | FailureEvent::FreeSwinging { joint, .. } => joint,
        }
    }
}

/// A coping scenario: the task requirement, the prevention settings and the failures.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub criterion: Criterion,
    pub mode: Mode,
    pub step: f64,
    pub tolerance: f64,
    pub max_iterations: usize,
    pub tie_tolerance: f64,
    pub events: Vec<FailureEvent>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    criterion: String,
    mode: String,
    step: f64,
    tolerance: Option<f64>,
    max_iterations: Option<usize>,
    tie_tolerance: Option<f64>,
    #[serde(default)]
    events: Vec<RawEvent>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEvent {
    kind: String,
    joint: usize,
    angle: Option<f64>,
    stop: Option<f64>,
}

impl Scenario {
    /// Parses and validates a scenario file against `model` (degrees in the file).
    pub fn from_toml(text: &str, path: &Path, model: &Model) -> Result<Scenario> {
        let file = path.display().to_string();
        let raw: RawScenario = toml::from_str(text)
            .map_err(|e| Error::Parse { path: path.to_path_buf(), message: e.to_string().trim_end().replace('\n', " ") })?;
        let criterion = Criterion::parse(&raw.criterion).map_err(|e| Error::invalid(&file, "criterion", &raw.criterion, e.to_string()))?;
        if criterion.threshold.is_none() {
            return Err(Error::invalid(&file, "criterion", &raw.criterion, "the task requirement needs a threshold, e.g. ckpi:0.006"));
        }
        let mode = Mode::parse(&raw.mode).map_err(|_| Error::invalid(&file, "mode", &raw.mode, "expected \"release\" or \"maintain\""))?;
        if !(raw.step.is_finite() && raw.step > 0.0) {
            return Err(Error::invalid(&file, "step", raw.step, "must be a positive number of degrees"));
        }
        let tolerance = raw.tolerance.unwrap_or(1.0);
        if !(tolerance.is_finite() && tolerance >= 0.0) {
            return Err(Error::invalid(&file, "tolerance", tolerance, "must be a non-negative number of degrees"));
        }
        let mut seen = Vec::new();
        let mut events = Vec::new();
        for (k, e) in raw.events.iter().enumerate() {
            let ctx = format!("{file}: events[{}] ({} joint {})", k + 1, e.kind, e.joint);
            if e.joint == 0 || e.joint > model.chain_len {
                return Err(Error::invalid(
                    ctx,
                    "joint",
                    e.joint,
                    format!("the model `{}` has joints 1 to {}", model.name, model.chain_len),
                ));
            }
            if seen.contains(&e.joint) {
                return Err(Error::invalid(ctx, "joint", e.joint, "this joint already failed in an earlier event"));
            }
            let i = model.check_moving(e.joint, &ctx)?;
            seen.push(e.joint);
            let limits = model.joints[i].limits;
            let angle_field = |name: &str, v: Option<f64>, other: Option<f64>, other_name: &str| -> Result<f64> {
                if let Some(other) = other {
                    return Err(Error::invalid(&ctx, other_name, other, format!("a {} event takes `{name}`, not `{other_name}`", e.kind)));
                }
                let v =
                    v.ok_or_else(|| Error::invalid(&ctx, name, "(missing)", format!("a {} event needs `{name}` in degrees", e.kind)))?;
                if !v.is_finite() || !limits.contains(v.to_radians()) {
                    return Err(Error::invalid(&ctx, name, v, format!("outside the joint's physical range {:?}", limits.degrees())));
                }
                Ok(v.to_radians())
            };
            events.push(match e.kind.as_str() {
                "locked" => FailureEvent::Locked { joint: e.joint, angle: angle_field("angle", e.angle, e.stop, "stop")? },
                "free-swinging" => FailureEvent::FreeSwinging { joint: e.joint, stop: angle_field("stop", e.stop, e.angle, "angle")? },
                other => return Err(Error::invalid(ctx, "kind", format!("\"{other}\""), "expected \"locked\" or \"free-swinging\"")),
            });
        }
        Ok(Scenario {
            criterion,
            mode,
            step: raw.step.to_radians(),
            tolerance: tolerance.to_radians(),
            max_iterations: raw.max_iterations.unwrap_or(10),
            tie_tolerance: raw.tie_tolerance.unwrap_or(crate::freeswing::TIE_TOLERANCE),
            events,
        })
    }
}

/// Limits of one joint at some state.
#[derive(Clone, Debug, Serialize)]
pub struct JointState {
    pub joint: usize,
    pub limits: JointRange,
}

/// The state after the start or after one event.
#[derive(Clone, Debug, Serialize)]
pub struct CopingStep {
    pub event: Option<FailureEvent>,
    /// D_f after the event.
    pub moving_joints: usize,
    pub limits: Vec<JointState>,
    /// Whether the limits in force are artificial (D_f > 6) or physical.
    pub artificial: bool,
    /// The angle the failed joint is locked at (radians).
    pub lock_angle: Option<f64>,
    pub value: Option<f64>,
    pub threshold: Option<f64>,
    pub pass: Option<bool>,
    /// Locked events with a CKPI criterion: the worst value inside the range in force, and
    /// over the whole physical range (what the arm would risk without artificial limits).
    pub worst_within_limits: Option<f64>,
    pub worst_without_limits: Option<f64>,
    pub warnings: Vec<String>,
    #[serde(skip)]
    pub prevention: Option<LimitsResult>,
    /// The failed joint's sweep (angles, values) that judged the event.
    pub curve: Option<(Vec<f64>, Vec<f64>)>,
}

/// The whole run of the coping strategy.
#[derive(Clone, Debug, Serialize)]
pub struct CopingReport {
    pub initial: CopingStep,
    pub events: Vec<CopingStep>,
}

/// Settings shared by every step.
#[derive(Clone, Debug)]
pub struct CopingOptions {
    pub eval: EvalOptions,
    pub transform: CostTransform,
}

fn limits_in_force(
    model: &Model,
    sc: &Scenario,
    samples: &JointSamples,
    o: &CopingOptions,
    cache: &SweepCache,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<(Vec<JointRange>, Option<LimitsResult>)> {
    if model.dof() > 6 {
        let lo = LimitsOptions {
            criterion: sc.criterion,
            mode: sc.mode,
            method: Method::Auto,
            step: sc.step,
            tolerance: sc.tolerance,
            max_iterations: sc.max_iterations,
            transform: o.transform,
            eval: o.eval.clone(),
        };
        let r = artificial_limits(model, samples, &lo, cache, progress)?;
        Ok((r.limits.clone(), Some(r)))
    } else {
        Ok((model.physical_limits(), None))
    }
}

fn states(model: &Model, limits: &[JointRange]) -> Vec<JointState> {
    model.joints.iter().zip(limits).map(|(j, r)| JointState { joint: j.number, limits: *r }).collect()
}

/// Runs the coping strategy over `scenario` from the healthy `model`, with sweeps from
/// `cache`.
pub fn cope(
    model: &Model,
    scenario: &Scenario,
    samples: &JointSamples,
    o: &CopingOptions,
    cache: &SweepCache,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<CopingReport> {
    cope_from(model, scenario, samples, o, None, cache, progress)
}

/// Like [`cope`], starting from artificial limits already solved for the healthy arm with the
/// scenario's criterion and mode (used only when D_f > 6, as the strategy prescribes).
pub fn cope_from(
    model: &Model,
    scenario: &Scenario,
    samples: &JointSamples,
    o: &CopingOptions,
    initial: Option<LimitsResult>,
    cache: &SweepCache,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<CopingReport> {
    let crit = &scenario.criterion;
    let eval = crit.eval_options(&o.eval);
    let (mut limits, prevention) = match initial {
        Some(r) if model.dof() > 6 => (r.limits.clone(), Some(r)),
        _ => limits_in_force(model, scenario, samples, o, cache, progress)?,
    };
    let initial = CopingStep {
        event: None,
        moving_joints: model.dof(),
        limits: states(model, &limits),
        artificial: prevention.is_some(),
        lock_angle: None,
        value: None,
        threshold: None,
        pass: None,
        worst_within_limits: None,
        worst_without_limits: None,
        warnings: vec![],
        prevention,
        curve: None,
    };
    let mut current = model.clone();
    let mut steps = Vec::new();
    for ev in &scenario.events {
        progress(&format!("event: J{}", ev.joint()));
        let i = current.check_moving(ev.joint(), "event")?;
        let joint = &current.joints[i];
        // Ranges of the healthy joints while judging the degraded arm.
        let judged: Vec<JointRange> = match scenario.mode {
            Mode::Release => current.physical_limits(),
            Mode::Maintain => limits.clone(),
        };
        let reference = if crit.is_ratio() { reference_value(&current, &limits, samples, crit, &o.eval) } else { f64::NAN };
        let threshold = crit.threshold_value(|| reference).expect("scenario criteria have thresholds");
        let mut warnings = Vec::new();
        let (lock_angle, value, worst_in, worst_all, curve) = match *ev {
            FailureEvent::Locked { angle, .. } => {
                let range = limits[i];
                if !range.contains(angle) {
                    warnings.push(format!(
                        "J{} locked at {:.2}°, outside its limits in force [{:.2}°, {:.2}°]",
                        joint.number,
                        angle.to_degrees(),
                        range.degrees()[0],
                        range.degrees()[1]
                    ));
                }
                match crit.measure {
                    Measure::Index(s) => {
                        let others: Vec<JointRange> = judged.iter().enumerate().filter(|(k, _)| *k != i).map(|(_, r)| *r).collect();
                        let degraded = current.locked_at(joint.number, angle)?;
                        let v = s.value(&Evaluator::new().evaluate(&degraded, &others, samples, &eval));
                        (angle, v, None, None, None)
                    }
                    Measure::Ckpi => {
                        let mut angles = sweep_angles(joint.limits, scenario.step);
                        let near =
                            (0..angles.len()).min_by(|&a, &b| (angles[a] - angle).abs().total_cmp(&(angles[b] - angle).abs())).unwrap();
                        angles[near] = angle;
                        let sw = cache.sweep_at(&current, &judged, joint.number, angles, samples, &eval)?;
                        let values = crit.sweep_values(&sw, o.transform);
                        let worst = |r: JointRange| crit.worst_inside(&sw.angles, &values, r).map(|j| values[j]);
                        // Without limits: every angle, the lock angle too (it may lie outside the physical range).
                        let (w_in, w_all) = (worst(range), worst(JointRange { min: f64::NEG_INFINITY, max: f64::INFINITY }));
                        (angle, values[near], w_in, w_all, Some((sw.angles.clone(), values)))
                    }
                }
            }
            FailureEvent::FreeSwinging { stop, .. } => {
                let r = optimal_lock_angle(
                    &current,
                    &judged,
                    joint.number,
                    stop,
                    crit,
                    scenario.step,
                    samples,
                    &o.eval,
                    o.transform,
                    scenario.tie_tolerance,
                    cache,
                )?;
                (r.lock_angle, r.value, None, None, Some((r.angles, r.values)))
            }
        };
        current = current.locked_at(ev.joint(), lock_angle)?;
        let (next, prevention) = limits_in_force(&current, scenario, samples, o, cache, progress)?;
        limits = next;
        steps.push(CopingStep {
            event: Some(*ev),
            moving_joints: current.dof(),
            limits: states(&current, &limits),
            artificial: prevention.is_some(),
            lock_angle: Some(lock_angle),
            value: Some(value),
            threshold: Some(threshold),
            pass: Some(crit.satisfied(value, threshold)),
            worst_within_limits: worst_in,
            worst_without_limits: worst_all,
            warnings,
            prevention,
            curve,
        });
    }
    Ok(CopingReport { initial, events: steps })
}
