//! The documents of the single-analysis commands' `--json` output (docs/RESULTS.md), built
//! here so that the CLI and the Python package's `to_dict()` write one schema from one code
//! path: [`Document`] (what was asked, and the result) and the results that are more than one
//! library value ([`WorkspaceReport`], [`SweepReport`], [`FreeswingReport`]).

use crate::ckpi::{Ckpi, CkpiDefinition};
use crate::criterion::Criterion;
use crate::error::Result;
use crate::freeswing::{optimal_lock_angle, FreeSwingResult};
use crate::model::{JointRange, Model};
use crate::settings::Settings;
use crate::strategy::JointState;
use crate::sweep::Sweep;
use crate::units::SCHEMA_VERSION;
use crate::workspace::{convergence, ConvergencePoint, EvalOptions, Evaluator, WorkspaceResult};
use serde::Serialize;
use std::sync::Arc;

/// Every `--json` document: what was asked and the library's result as it serialises itself.
#[derive(Clone, Debug, Serialize)]
pub struct Document<T: Serialize> {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The command (`workspace`, `sweep`, …).
    pub command: &'static str,
    /// The model's name.
    pub model: String,
    /// N, for the analyses that sample.
    pub samples: Option<usize>,
    /// The seed of the samples, for the analyses that sample.
    pub seed: Option<u64>,
    /// The CKPI definition in force (cost transform, fluctuation sub-indices).
    pub ckpi_definition: Option<CkpiDefinition>,
    /// Wall time of the analysis.
    pub seconds: f64,
    /// The result.
    pub result: T,
}

impl<T: Serialize> Document<T> {
    /// The document of `result`, computed by `command` on `model` with `settings` in `seconds`.
    pub fn new(command: &'static str, model: &Model, settings: Option<&Settings>, seconds: f64, result: T) -> Self {
        Document {
            schema_version: SCHEMA_VERSION,
            command,
            model: model.name().to_string(),
            samples: settings.map(|s| s.samples),
            seed: settings.map(|s| s.seed),
            ckpi_definition: settings.map(|s| s.ckpi_definition()),
            seconds,
            result,
        }
    }
}

/// A workspace evaluation computing every index, with its convergence record.
#[derive(Clone, Debug, Serialize)]
pub struct WorkspaceReport {
    /// The evaluation at N.
    #[serde(flatten)]
    pub workspace: WorkspaceResult,
    /// The ranges of the moving joints.
    pub limits: Vec<JointState>,
    /// The figures at N/4, N/2 and N.
    pub convergence: Vec<ConvergencePoint>,
    /// |ΔW_P / W_P| from N/2 to N (the absolute change when W_P = 0).
    pub reachable_volume_relative_change: f64,
    /// |ΔW_OF / W_OF| from N/2 to N (the absolute change when W_OF = 0).
    pub full_orientation_volume_relative_change: f64,
    /// Seconds of the evaluation at N alone.
    #[serde(skip)]
    pub evaluation_seconds: f64,
}

impl WorkspaceReport {
    /// Evaluates `model` with its moving joints over `ranges`, every index computed (as the
    /// CKPI needs them), then at N/4, N/2 and N.
    pub fn evaluate(model: &Model, ranges: &[JointRange], settings: &Settings) -> WorkspaceReport {
        // Every figure is reported: W_OP decided by IK too, with `orientation_ik`.
        let opts = EvalOptions { partial_orientation_ik: true, ..Criterion::CKPI.eval_options(&settings.eval).single() };
        let samples = settings.joint_samples(model);
        let started = std::time::Instant::now();
        let workspace = Evaluator::new().evaluate(model, ranges, &samples, &opts);
        let evaluation_seconds = started.elapsed().as_secs_f64();
        settings.progress.step("convergence at N/4, N/2, N");
        let convergence = convergence(model, ranges, &samples, &opts, &workspace);
        let settled = |f: fn(&ConvergencePoint) -> f64| {
            let (a, b) = (f(&convergence[convergence.len() - 2]), f(&convergence[convergence.len() - 1]));
            if b == 0.0 {
                (a - b).abs()
            } else {
                ((b - a) / b).abs()
            }
        };
        WorkspaceReport {
            limits: ranges.iter().zip(model.joints()).map(|(r, j)| JointState { joint: j.number, limits: *r }).collect(),
            reachable_volume_relative_change: settled(|c| c.reachable_volume_m3),
            full_orientation_volume_relative_change: settled(|c| c.full_orientation_volume_m3),
            workspace,
            convergence,
            evaluation_seconds,
        }
    }
}

/// A sweep and its CKPI.
#[derive(Clone, Debug, Serialize)]
pub struct SweepReport {
    /// Every sub-index at every lock angle (shared with the sweep cache).
    #[serde(serialize_with = "shared")]
    pub sweep: Arc<Sweep>,
    /// CI and m·CI per angle, and the entropy weights.
    pub ckpi: Ckpi,
    /// The same with W_OF at its lower bound, 0, where it is not resolved in K
    /// ([`Sweep::with_unresolved_full_orientation_at_zero`]): with `ckpi`, the two ends of
    /// what W_OF's unknown bias leaves open. `None` (null) where W_OF is resolved at every angle
    /// or was not decided by IK.
    pub ckpi_at_full_orientation_lower_bound: Option<Ckpi>,
}

impl SweepReport {
    /// Locks joint `joint` of `model` at the multiples of the settings' Δq inside its entry
    /// of `ranges` (the other moving joints over theirs), computing every index, and weighs
    /// the sub-indices into the CKPI under the settings' cost transform.
    pub fn evaluate(model: &Model, ranges: &[JointRange], joint: crate::JointNumber, settings: &Settings) -> Result<SweepReport> {
        let i = model.check_moving(joint, "sweep")?;
        let angles = crate::sweep::sweep_angles(ranges[i], settings.step);
        let sweep = settings.sweep_at(model, ranges, joint, angles, &Criterion::CKPI)?;
        let ckpi = sweep.ckpi(settings.transform);
        let ckpi_at_full_orientation_lower_bound = sweep.with_unresolved_full_orientation_at_zero().map(|l| l.ckpi(settings.transform));
        Ok(SweepReport { sweep, ckpi, ckpi_at_full_orientation_lower_bound })
    }
}

/// A value the cache shares, written as the value.
fn shared<T: Serialize, S: serde::Serializer>(v: &Arc<T>, s: S) -> std::result::Result<S::Ok, S::Error> {
    T::serialize(v, s)
}

/// The treatment of a free-swinging joint and how its value is judged.
#[derive(Clone, Debug, Serialize)]
pub struct FreeswingReport {
    /// The criterion, as written.
    pub criterion: String,
    /// The optimal lock angle and the sweep it was chosen from.
    #[serde(flatten)]
    pub treatment: FreeSwingResult,
    /// The criterion's threshold for the arm, when it has one.
    pub threshold: Option<f64>,
    /// Whether the value at the lock angle meets it.
    pub pass: Option<bool>,
}

impl FreeswingReport {
    /// Treats joint `joint` of `model`, free-swinging and stopped at `stop` (radians), the
    /// other joints over their physical limits, by `criterion`.
    pub fn treat(
        model: &Model,
        joint: crate::JointNumber,
        stop: f64,
        criterion: &Criterion,
        settings: &Settings,
    ) -> Result<FreeswingReport> {
        let physical = model.physical_limits();
        let treatment = optimal_lock_angle(model, &physical, joint, stop, criterion, settings)?;
        let threshold = criterion.threshold.is_some().then(|| settings.threshold(model, &physical, criterion)).transpose()?;
        let pass = threshold.map(|t| criterion.satisfied(treatment.value, t));
        Ok(FreeswingReport { criterion: criterion.to_string(), treatment, threshold, pass })
    }
}
