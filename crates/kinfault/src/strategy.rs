//! The coping strategy for multi-joint multi-type asynchronous failure (paper §III.C, Fig. 2,
//! eqs. 33–34, docs/DEFINITIONS.md §13): a state machine over an ordered list of failure events.
//!
//! A [`CopingState`] is the arm as it is (failed joints locked) with the limits in force:
//! with D_f > 6 the prevention strategy's artificial limits (eq. 33), otherwise the physical
//! limits (eq. 34). [`coping_step`] takes a state and one failure event to the outcome of
//! that event and the next state: a `Locked` event locks the joint where it is (a warning is
//! recorded when that lies outside its range in force); a `FreeSwinging` event is treated by
//! locking the joint at its optimal lock angle; then the limits in force are solved again for
//! the healthy joints. [`cope`] folds the step over a scenario, and the failure-tolerance map
//! ([`crate::planning::tolerance_map`]) enumerates it over every failure.
//!
//! The degraded arm is judged like the prevention strategy judges it: healthy joints at
//! physical limits in release mode, at the limits in force in maintain mode. The value of a
//! locked joint is read from the sweep of that joint over its physical range, with the lock
//! angle in place of the nearest sweep angle (so a CKPI keeps its m). When the artificial
//! limits a state calls for cannot be solved, the state runs on physical limits and says why.

use crate::criterion::Criterion;
use crate::error::{Error, Result};
use crate::freeswing::optimal_lock_angle;
use crate::limits::{artificial_limits, LimitsResult};
use crate::model::{JointNumber, JointRange, Model};
use crate::settings::{Mode, PreventionSettings, Settings, Task, DEFAULT_MAX_ITERATIONS, DEFAULT_TOLERANCE_DEG};
use crate::singular::SingularBand;
use crate::sweep::sweep_angles;
use crate::units::{deg, deg_opt, deg_vec, range_deg, AngleUnit};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::OnceLock;

/// A failure of one joint.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum FailureEvent {
    /// The joint loses its motion and stays at `angle` (radians).
    Locked {
        /// Chain number.
        joint: JointNumber,
        /// Where it stays, radians.
        #[serde(rename = "angle_deg", serialize_with = "deg")]
        angle: f64,
    },
    /// The joint loses its drive but keeps its brake; it came to rest at `stop` (radians).
    FreeSwinging {
        /// Chain number.
        joint: JointNumber,
        /// Where it came to rest, radians.
        #[serde(rename = "stop_deg", serialize_with = "deg")]
        stop: f64,
    },
}

impl FailureEvent {
    /// Chain number of the failed joint.
    pub fn joint(&self) -> JointNumber {
        match *self {
            FailureEvent::Locked { joint, .. } | FailureEvent::FreeSwinging { joint, .. } => joint,
        }
    }

    /// `locked` or `free-swinging`.
    pub fn kind(&self) -> &'static str {
        match self {
            FailureEvent::Locked { .. } => "locked",
            FailureEvent::FreeSwinging { .. } => "free-swinging",
        }
    }

    /// The given lock angle, or the free-swinging joint's stop angle (radians).
    pub fn angle(&self) -> f64 {
        match *self {
            FailureEvent::Locked { angle, .. } => angle,
            FailureEvent::FreeSwinging { stop, .. } => stop,
        }
    }
}

/// A coping scenario: the task, the prevention settings, the sweep step and the failures.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The task requirement and mode.
    pub task: Task,
    /// How the artificial limits are solved.
    pub prevention: PreventionSettings,
    /// Δq of the scenario's sweeps, radians.
    pub step: f64,
    /// Relative tie tolerance of the treatment strategy.
    pub tie_tolerance: f64,
    /// The failures, in the order they happen.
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
        let raw: RawScenario = toml::from_str(text)
            .map_err(|e| Error::Parse { path: path.to_path_buf(), message: e.to_string().trim_end().replace('\n', " ") })?;
        Scenario::from_raw(&raw, &path.display().to_string(), model, AngleUnit::Degrees)
    }

    /// Parses and validates a scenario given as JSON with the fields of the TOML file, its
    /// angles (`step`, `tolerance`, the events' `angle` and `stop`) in `unit`: how the Python
    /// package hands over a scenario dict. `context` names the scenario in errors.
    pub fn from_json(text: &str, context: &str, model: &Model, unit: AngleUnit) -> Result<Scenario> {
        let raw: RawScenario = serde_json::from_str(text).map_err(|e| Error::Parse { path: context.into(), message: e.to_string() })?;
        Scenario::from_raw(&raw, context, model, unit)
    }

    fn from_raw(raw: &RawScenario, file: &str, model: &Model, unit: AngleUnit) -> Result<Scenario> {
        let file = file.to_string();
        let criterion = Criterion::parse(&raw.criterion).map_err(|e| Error::invalid(&file, "criterion", &raw.criterion, e.to_string()))?;
        let mode = Mode::parse(&raw.mode).map_err(|_| Error::invalid(&file, "mode", &raw.mode, "expected \"release\" or \"maintain\""))?;
        let task = Task::new(criterion, mode);
        task.validate().map_err(|e| e.in_context(&file))?;
        let prevention = PreventionSettings {
            tolerance: raw.tolerance.map_or(DEFAULT_TOLERANCE_DEG.to_radians(), |t| unit.to_radians(t)),
            max_iterations: raw.max_iterations.unwrap_or(DEFAULT_MAX_ITERATIONS),
            ..Default::default()
        };
        prevention.validate().map_err(|e| e.in_context(&file))?;
        let tie_tolerance = raw.tie_tolerance.unwrap_or(crate::settings::DEFAULT_TIE_TOLERANCE);
        // The scenario's own settings are checked as every setting is.
        let step = unit.to_radians(raw.step);
        Settings { step, tie_tolerance, ..Default::default() }.validate().map_err(|e| e.in_context(&file))?;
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
            let i = model.check_moving(JointNumber(e.joint), &ctx)?;
            seen.push(e.joint);
            let limits = model.joints[i].limits;
            let angle_field = |name: &str, v: Option<f64>, other: Option<f64>, other_name: &str| -> Result<f64> {
                if let Some(other) = other {
                    return Err(Error::invalid(&ctx, other_name, other, format!("a {} event takes `{name}`, not `{other_name}`", e.kind)));
                }
                let v = v.ok_or_else(|| {
                    Error::invalid(&ctx, name, "(missing)", format!("a {} event needs `{name}` in {}", e.kind, unit.name()))
                })?;
                if !v.is_finite() || !limits.contains(unit.to_radians(v)) {
                    let range = [limits.min, limits.max].map(|a| unit.from_radians(a));
                    return Err(Error::invalid(&ctx, name, v, format!("outside the joint's physical range {range:?} ({})", unit.name())));
                }
                Ok(unit.to_radians(v))
            };
            events.push(match e.kind.as_str() {
                "locked" => FailureEvent::Locked { joint: JointNumber(e.joint), angle: angle_field("angle", e.angle, e.stop, "stop")? },
                "free-swinging" => {
                    FailureEvent::FreeSwinging { joint: JointNumber(e.joint), stop: angle_field("stop", e.stop, e.angle, "angle")? }
                }
                other => return Err(Error::invalid(ctx, "kind", format!("\"{other}\""), "expected \"locked\" or \"free-swinging\"")),
            });
        }
        Ok(Scenario { task, prevention, step, tie_tolerance, events })
    }

    /// `base` with the scenario's Δq and tie tolerance.
    pub fn settings(&self, base: &Settings) -> Settings {
        Settings { step: self.step, tie_tolerance: self.tie_tolerance, ..base.clone() }
    }
}

/// The arm as it is after the failures so far, with the limits in force.
#[derive(Clone, Debug)]
pub struct CopingState {
    /// The arm with its failed joints locked.
    pub model: Model,
    /// The limits in force of its moving joints (in `model.joints` order).
    pub limits: Vec<JointRange>,
    /// The solved artificial limits, when they are in force.
    pub prevention: Option<LimitsResult>,
    /// Why the artificial limits the strategy calls for are not in force.
    pub note: Option<String>,
    /// How this run solves artificial limits; `None` runs on physical limits throughout.
    pub strategy: Option<PreventionSettings>,
    threshold: OnceLock<f64>,
}

impl CopingState {
    /// The state of `model` (healthy or with joints already locked): artificial limits for
    /// `task` when `strategy` is given and D_f > 6, physical limits otherwise, or when the
    /// artificial limits cannot be solved (then `note` says why).
    pub fn new(model: Model, task: &Task, strategy: Option<PreventionSettings>, settings: &Settings) -> Result<CopingState> {
        let (mut limits, mut prevention, mut note) = (model.physical_limits(), None, None);
        if let Some(p) = strategy.filter(|_| model.dof() > 6) {
            match artificial_limits(&model, task, &p, settings) {
                Ok(r) => {
                    limits = r.limits.clone();
                    prevention = Some(r);
                }
                Err(Error::Cancelled) => return Err(Error::Cancelled),
                Err(e) => note = Some(e.to_string()),
            }
        }
        Ok(CopingState { model, limits, prevention, note, strategy, threshold: OnceLock::new() })
    }

    /// Whether artificial limits are in force.
    pub fn artificial(&self) -> bool {
        self.prevention.is_some()
    }

    /// The task's threshold in this state (a ratio is resolved against this arm under its
    /// limits in force); the same for every joint that may fail next.
    pub fn threshold(&self, task: &Task, settings: &Settings) -> Result<f64> {
        if let Some(t) = self.threshold.get() {
            return Ok(*t);
        }
        let t = settings.threshold(&self.model, &self.limits, &task.criterion)?;
        Ok(*self.threshold.get_or_init(|| t))
    }

    /// The ranges the healthy joints are judged over after a failure: physical limits in
    /// release mode, the limits in force in maintain mode.
    pub fn judged_ranges(&self, mode: Mode) -> Vec<JointRange> {
        match mode {
            Mode::Release => self.model.physical_limits(),
            Mode::Maintain => self.limits.clone(),
        }
    }

    /// What the state looks like in a report.
    pub fn summary(&self) -> StateSummary {
        StateSummary {
            moving_joints: self.model.dof(),
            limits: self.model.joints.iter().zip(&self.limits).map(|(j, r)| JointState { joint: j.number, limits: *r }).collect(),
            artificial_limits: self.artificial(),
            note: self.note.clone(),
        }
    }
}

/// Limits of one joint in some state.
#[derive(Clone, Debug, Serialize)]
pub struct JointState {
    /// Chain number.
    pub joint: JointNumber,
    /// Its range in force.
    #[serde(rename = "limits_deg", serialize_with = "range_deg")]
    pub limits: JointRange,
}

/// A state as reported.
#[derive(Clone, Debug, Serialize)]
pub struct StateSummary {
    /// D_f.
    pub moving_joints: usize,
    /// The limits in force.
    pub limits: Vec<JointState>,
    /// Whether they are artificial (D_f > 6 and solved) or physical.
    pub artificial_limits: bool,
    /// Why artificial limits the strategy calls for are not in force.
    pub note: Option<String>,
}

/// The outcome of one failure event.
#[derive(Clone, Debug, Serialize)]
pub struct StepOutcome {
    /// The event.
    pub event: FailureEvent,
    /// The angle the failed joint is locked at, radians.
    #[serde(rename = "lock_angle_deg", serialize_with = "deg")]
    pub lock_angle: f64,
    /// The criterion's value of the degraded arm…
    pub value: f64,
    /// …its jackknife standard error (NaN, written null, without replicates)…
    pub standard_error: f64,
    /// The threshold in force.
    pub threshold: f64,
    /// Whether the value meets the threshold…
    pub pass: bool,
    /// …and whether it lies within two standard errors of it: a verdict this N cannot be sure
    /// of (another seed may give the other one).
    pub within_noise: bool,
    /// Locked events: the worst value over lock angles inside the range in force.
    pub worst_within_limits: Option<f64>,
    /// Locked events: the worst value over the whole sweep, what the arm would risk without
    /// artificial limits, and where.
    pub worst_without_limits: Option<f64>,
    /// Where `worst_without_limits` lies, radians.
    #[serde(rename = "worst_without_limits_angle_deg", serialize_with = "deg_opt")]
    pub worst_without_limits_angle: Option<f64>,
    /// Free-swinging events: the angles tied with the best.
    #[serde(rename = "tied_deg", serialize_with = "deg_vec")]
    pub tied: Vec<f64>,
    /// Anything the operator should know.
    pub warnings: Vec<String>,
    /// The failed joint's sweep that judged the event: lock angles (radians)…
    #[serde(rename = "angles_deg", serialize_with = "deg_vec")]
    pub angles: Vec<f64>,
    /// …and the criterion's value at each…
    pub values: Vec<f64>,
    /// …and whether it lies in the band of a structural singularity (docs/DEFINITIONS.md §18).
    pub singular: Vec<bool>,
    /// The sweep's structural-singularity bands.
    pub singular_bands: Vec<SingularBand>,
}

/// One failure event of a coping run: its outcome and the state it leaves.
#[derive(Clone, Debug, Serialize)]
pub struct CopingStep {
    /// What the event did.
    #[serde(flatten)]
    pub outcome: StepOutcome,
    /// The state after it.
    pub after: StateSummary,
}

/// The whole run of the coping strategy.
#[derive(Clone, Debug, Serialize)]
pub struct CopingReport {
    /// The task requirement.
    pub criterion: String,
    /// Release or maintain.
    pub mode: Mode,
    /// Δq of the sweeps, radians.
    #[serde(rename = "step_deg", serialize_with = "deg")]
    pub step: f64,
    /// The state before the first failure.
    pub initial: StateSummary,
    /// One entry per event.
    pub events: Vec<CopingStep>,
}

/// The coping step: the outcome of `event` in `state` and the state it leaves.
pub fn coping_step(state: &CopingState, event: &FailureEvent, task: &Task, settings: &Settings) -> Result<(StepOutcome, CopingState)> {
    settings.cancel.check()?;
    let crit = &task.criterion;
    let current = &state.model;
    let i = current.check_moving(event.joint(), "event")?;
    let joint = &current.joints[i];
    let judged = state.judged_ranges(task.mode);
    let threshold = state.threshold(task, settings)?;
    let mut outcome = StepOutcome {
        event: *event,
        lock_angle: event.angle(),
        value: f64::NAN,
        standard_error: f64::NAN,
        threshold,
        pass: false,
        within_noise: false,
        worst_within_limits: None,
        worst_without_limits: None,
        worst_without_limits_angle: None,
        tied: vec![],
        warnings: vec![],
        angles: vec![],
        values: vec![],
        singular: vec![],
        singular_bands: vec![],
    };
    match *event {
        FailureEvent::Locked { angle, .. } => {
            let range = state.limits[i];
            if !range.contains(angle) {
                outcome.warnings.push(format!(
                    "J{} locked at {:.2}°, outside its limits in force [{:.2}°, {:.2}°]",
                    joint.number,
                    angle.to_degrees(),
                    range.degrees()[0],
                    range.degrees()[1]
                ));
            }
            let mut angles = sweep_angles(joint.limits, settings.step);
            let near = (0..angles.len())
                .min_by(|&a, &b| (angles[a] - angle).abs().total_cmp(&(angles[b] - angle).abs()))
                .ok_or_else(|| Error::invalid("event", "joint", joint.number, "the joint's sweep has no lock angle"))?;
            angles[near] = angle;
            let sw = settings.sweep_at(current, &judged, joint.number, angles, crit)?;
            let (values, replicates) = sw.values_with_replicates(crit, settings.ckpi_definition());
            outcome.standard_error = replicates.as_deref().map_or(f64::NAN, |r| crate::workspace::jackknife::column_error(r, near));
            // Without limits: every angle, the lock angle too (it may lie outside the physical range).
            let everywhere = JointRange { min: f64::NEG_INFINITY, max: f64::INFINITY };
            let worst_all = crit.worst_inside(&sw.angles, &values, everywhere);
            outcome.worst_within_limits = crit.worst_inside(&sw.angles, &values, range).map(|j| values[j]);
            outcome.worst_without_limits = worst_all.map(|j| values[j]);
            outcome.worst_without_limits_angle = worst_all.map(|j| sw.angles[j]);
            outcome.value = values[near];
            if let Some(b) = sw.singularities.is_marked(near).then(|| sw.singularities.band_of(angle)).flatten() {
                outcome.warnings.push(format!(
                    "J{} locked at {:.2}°, in a structural-singularity band: {}",
                    joint.number,
                    angle.to_degrees(),
                    b.describe()
                ));
            }
            if crit.uses_full_orientation() {
                outcome.warnings.extend(sw.describe_unresolved(None));
            }
            outcome.angles = sw.angles.clone();
            outcome.values = values;
            outcome.singular = sw.singularities.marked.clone();
            outcome.singular_bands = sw.singularities.bands.clone();
        }
        FailureEvent::FreeSwinging { stop, .. } => {
            let r = optimal_lock_angle(current, &judged, joint.number, stop, crit, settings)?;
            let unresolved = r.describe_unresolved();
            outcome.lock_angle = r.lock_angle;
            outcome.value = r.value;
            outcome.standard_error = r.standard_error;
            outcome.tied = r.tied;
            if let Some(x) = &r.excluded_optimum {
                outcome.warnings.push(format!(
                    "the best value, {:.6} at {:.1}°, was not chosen: {}",
                    x.value,
                    x.lock_angle.to_degrees(),
                    x.reason
                ));
            }
            if r.singular_everywhere {
                outcome.warnings.extend(r.sweep.singularities.describe().map(|d| format!("J{}: {d}", joint.number)));
            }
            outcome.warnings.extend(unresolved);
            outcome.angles = r.angles;
            outcome.values = r.values;
            outcome.singular = r.singular;
            outcome.singular_bands = r.sweep.singularities.bands.clone();
        }
    }
    outcome.pass = crit.satisfied(outcome.value, threshold);
    outcome.within_noise = Criterion::within_noise(outcome.value, threshold, outcome.standard_error);
    let next = CopingState::new(current.locked_at(joint.number, outcome.lock_angle)?, task, state.strategy, settings)?;
    if let Some(n) = &next.note {
        outcome.warnings.push(format!("the artificial limits could not be solved; the arm runs on its physical limits: {n}"));
    }
    Ok((outcome, next))
}

/// Runs the coping strategy over `scenario` from `model`, with the scenario's Δq and tie
/// tolerance on top of `settings`.
pub fn cope(model: &Model, scenario: &Scenario, settings: &Settings) -> Result<CopingReport> {
    let settings = scenario.settings(settings);
    settings.validate()?;
    scenario.task.validate()?;
    let mut state = CopingState::new(model.clone(), &scenario.task, Some(scenario.prevention), &settings)?;
    let initial = state.summary();
    let mut events = Vec::new();
    for ev in &scenario.events {
        settings.progress.step(&format!("event: J{}", ev.joint()));
        let (outcome, next) = coping_step(&state, ev, &scenario.task, &settings)?;
        events.push(CopingStep { outcome, after: next.summary() });
        state = next;
    }
    Ok(CopingReport { criterion: scenario.task.criterion.to_string(), mode: scenario.task.mode, step: settings.step, initial, events })
}
