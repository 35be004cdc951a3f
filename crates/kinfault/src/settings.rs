//! One set of settings for every analysis, validated in one place, that the CLI and the
//! Python package both map their options onto.
//!
//! * [`Settings`]: how every evaluation is made — N and the seed of the joint samples, the
//!   estimator options, the CKPI's cost transform, the sweep step Δq, the treatment's tie
//!   tolerance — and the run's handles: the sweep cache shared by the whole study, the
//!   progress sink and the cancellation token.
//! * [`Task`]: what the task requires (the criterion) and what happens to the healthy joints'
//!   limits after a lock (the mode).
//! * [`PreventionSettings`]: how the artificial limits are solved (method, ν, K_max).
//!
//! Angles are radians. Each type has one `Default` (the paper's settings) and one
//! `validate()`, which names the field and the value at fault.

use crate::ckpi::{CkpiDefinition, CostTransform, Fluctuation};
use crate::control::{CancelToken, Progress};
use crate::criterion::{Criterion, Measure};
use crate::error::{Error, Result};
use crate::model::{JointNumber, JointRange, Model};
use crate::sampling::JointSamples;
use crate::sweep::{Sweep, SweepCache, SweepQuery};
use crate::workspace::{EvalOptions, Evaluator, WorkspaceResult};
use serde::Serialize;
use std::sync::Arc;

/// The paper's N.
pub const DEFAULT_SAMPLES: usize = 200_000;
/// Fewer samples than this leave the estimators' grids meaningless.
pub const MIN_SAMPLES: usize = 100;
/// The finest sweep step, degrees: 36,000 lock angles a turn, already hours of work at N = 200,000.
pub const MIN_STEP_DEG: f64 = 0.01;
/// Memory a run needs per joint sample, bytes: the samples, a block of a sweep's points, the
/// sweep basis and the estimators' grids (measured: `paper` at N = 200,000 peaks at 290 MB).
pub const BYTES_PER_SAMPLE: f64 = 1500.0;
/// What a run needs besides its samples, bytes.
const BASE_BYTES: f64 = 64e6;

/// The paper's Δq of the volume criteria, degrees.
pub const DEFAULT_STEP_DEG: f64 = 1.0;
/// The paper's Δq of the CKPI (m = 120 lock angles over a full turn), degrees.
pub const DEFAULT_CKPI_STEP_DEG: f64 = 3.0;
/// The default Δq of a sweep judged by `criterion`, degrees: the paper's 3° when it computes
/// the CKPI (m = 120 angles a turn), its 1° for volume and single sub-index criteria.
pub fn default_step_deg(criterion: &Criterion) -> f64 {
    if criterion.measure == Measure::Ckpi {
        DEFAULT_CKPI_STEP_DEG
    } else {
        DEFAULT_STEP_DEG
    }
}

/// The paper's ν, degrees.
pub const DEFAULT_TOLERANCE_DEG: f64 = 1.0;
/// K_max.
pub const DEFAULT_MAX_ITERATIONS: usize = 10;
/// Relative tolerance within which a lock angle's value ties with the best (eq. 32).
pub const DEFAULT_TIE_TOLERANCE: f64 = 1e-3;

/// Whether W_OF's boundary (and W_OP's, where the answer uses it) is decided by inverse
/// kinematics unless the user says otherwise: in every command and Python function, and in
/// `paper` but for `--quick` (the front ends' default, [`SamplingOptions::default`]; the library's
/// [`EvalOptions::default`] keeps the forward samples' closing, which its tests choose).
/// Accuracy was chosen over time (issue 19): the closing is far off on locked arms
/// (`ssrms-5m` with J4 locked: W_OF 188 m³ where IK and a point-wise reference find none;
/// W_OP +24 %) and on 3-D grids, while IK is within 1 % of closed forms. It costs: `paper`
/// 13–16 min against 3 on 2 cores, a sweep 26–90 times the closing's (docs/PERFORMANCE.md);
/// `--orientation-estimator closing` (Python `orientation_ik=False`, a study file's
/// `orientation_estimator = "closing"`) gives the fast estimate.
pub const DEFAULT_ORIENTATION_IK: bool = true;

/// The name of W_OF's estimator as study files (`orientation_estimator`), JSON documents and
/// `--orientation-estimator` spell it: `"ik"` for inverse kinematics (`ik` true), `"closing"`
/// for the forward samples' closing alone.
pub fn orientation_estimator_name(ik: bool) -> &'static str {
    if ik {
        "ik"
    } else {
        "closing"
    }
}

/// Whether `name` ([`orientation_estimator_name`]) asks for inverse kinematics; `None` for a
/// name of neither estimator.
pub fn parse_orientation_estimator(name: &str) -> Option<bool> {
    [true, false].into_iter().find(|&ik| orientation_estimator_name(ik) == name)
}

/// How every evaluation of a study is made, and the handles of the run.
#[derive(Clone, Debug)]
pub struct Settings {
    /// Monte Carlo samples N.
    pub samples: usize,
    /// Seed of the joint samples (same seed, same result, whatever the thread count).
    pub seed: u64,
    /// Estimator options; what to compute (`indices`, `orientation`) is set per criterion.
    pub eval: EvalOptions,
    /// How cost-type sub-indices become benefits in the CKPI.
    pub transform: CostTransform,
    /// The CKPI's fluctuation sub-indices: the paper's absolute spreads or the coefficients
    /// of variation.
    pub fluctuation: Fluctuation,
    /// Sweep step Δq, radians.
    pub step: f64,
    /// Relative tolerance within which lock angles tie with the best (treatment strategy).
    pub tie_tolerance: f64,
    /// Sweeps (and joint samples) already evaluated, shared by every step of the study.
    pub cache: Arc<SweepCache>,
    /// Where the run reports what it is doing.
    pub progress: Progress,
    /// Checked between chunks of work; a cancelled run returns [`Error::Cancelled`].
    pub cancel: CancelToken,
    /// The memory a run may use, bytes; `None`: 80 % of the machine's memory.
    pub max_memory: Option<u64>,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            samples: DEFAULT_SAMPLES,
            seed: 1,
            eval: EvalOptions::default(),
            transform: CostTransform::Reciprocal,
            fluctuation: Fluctuation::Spread,
            step: DEFAULT_STEP_DEG.to_radians(),
            tie_tolerance: DEFAULT_TIE_TOLERANCE,
            cache: Arc::new(SweepCache::new()),
            progress: Progress::default(),
            cancel: CancelToken::new(),
            max_memory: None,
        }
    }
}

/// The machine's memory in bytes (`/proc/meminfo`; 8 GiB where it cannot be read).
fn machine_memory() -> f64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| t.lines().find(|l| l.starts_with("MemTotal:"))?.split_whitespace().nth(1)?.parse::<f64>().ok())
        .map_or(8.0 * 1024f64.powi(3), |kb| kb * 1024.0)
}

fn gigabytes(b: f64) -> String {
    format!("{:.1} GB", b / 1e9)
}

fn invalid(field: &str, value: impl std::fmt::Display, reason: &str) -> Error {
    Error::invalid("settings", field, value, reason)
}

impl Settings {
    /// Checks every field; the error names the field (`samples`, `step`, …) and its value.
    pub fn validate(&self) -> Result<()> {
        if self.samples < MIN_SAMPLES {
            return Err(invalid("samples", self.samples, &format!("use at least {MIN_SAMPLES} samples")));
        }
        let (need, budget) = (self.estimated_memory(), self.memory_budget());
        if need > budget {
            let whose = if self.max_memory.is_some() { "the memory allowed" } else { "80 % of this machine's memory" };
            return Err(invalid(
                "samples",
                self.samples,
                &format!("needs about {} of memory, more than {whose} ({}); use fewer samples", gigabytes(need), gigabytes(budget)),
            ));
        }
        let step = self.step.to_degrees();
        if !(step.is_finite() && (MIN_STEP_DEG..=360.0).contains(&step)) {
            // Both units: the CLI takes degrees, Python radians.
            let min = MIN_STEP_DEG.to_radians();
            return Err(invalid(
                "step",
                crate::units::degrees_and_radians(self.step),
                &format!("must be from {MIN_STEP_DEG}° to 360° ({min:.3e} to 2π rad)"),
            ));
        }
        if !(self.tie_tolerance.is_finite() && self.tie_tolerance >= 0.0) {
            return Err(invalid("tie_tolerance", self.tie_tolerance, "must be a non-negative number"));
        }
        let e = &self.eval;
        if !(e.inv_length.is_finite() && e.inv_length > 0.0) {
            return Err(invalid("length", 1.0 / e.inv_length, "must be a positive length in metres"));
        }
        if !(e.condition_cap.is_finite() && e.condition_cap >= 1.0) {
            return Err(invalid("condition_cap", e.condition_cap, "must be a finite number ≥ 1"));
        }
        if !(e.tau_partial > 0.0 && e.tau_partial < e.tau_full && e.tau_full <= 1.0) {
            return Err(invalid("tau_partial/tau_full", format!("{}/{}", e.tau_partial, e.tau_full), "need 0 < τ_P < τ_F ≤ 1"));
        }
        Ok(())
    }

    /// The CKPI definition in force: the cost transform and the fluctuation sub-indices.
    pub fn ckpi_definition(&self) -> CkpiDefinition {
        CkpiDefinition { transform: self.transform, fluctuation: self.fluctuation }
    }

    /// About how much memory a run with these settings needs, bytes.
    pub fn estimated_memory(&self) -> f64 {
        BASE_BYTES + BYTES_PER_SAMPLE * self.samples as f64
    }

    /// The memory a run may use, bytes.
    pub fn memory_budget(&self) -> f64 {
        self.max_memory.map_or_else(|| 0.8 * machine_memory(), |m| m as f64)
    }

    /// The same settings with Δq = `step` radians (the cache and handles are shared).
    pub fn with_step(&self, step: f64) -> Settings {
        Settings { step, ..self.clone() }
    }

    /// The same settings reporting progress under `phase`.
    pub fn in_phase(&self, phase: &str) -> Settings {
        Settings { progress: self.progress.phase(phase), ..self.clone() }
    }

    /// The joint samples of `model`'s chain (drawn once per study).
    pub fn joint_samples(&self, model: &Model) -> Arc<JointSamples> {
        self.cache.samples(model.chain_len, self.samples, self.seed)
    }

    /// One evaluation of `model` with its moving joints over `ranges`, computing what
    /// `criterion` needs.
    pub fn evaluate(&self, model: &Model, ranges: &[JointRange], criterion: &Criterion) -> WorkspaceResult {
        Evaluator::new().evaluate(model, ranges, &self.joint_samples(model), &criterion.eval_options(&self.eval).single())
    }

    /// The sweep of joint `joint` of `model` over its physical range at Δq, the others over
    /// `ranges`, computing what `criterion` needs; served from the cache when already made.
    pub fn sweep(&self, model: &Model, ranges: &[JointRange], joint: JointNumber, criterion: &Criterion) -> Result<Arc<Sweep>> {
        let i = model.check_moving(joint, "sweep")?;
        self.sweep_at(model, ranges, joint, crate::sweep::checked_angles(model.joints[i].limits, self.step)?, criterion)
    }

    /// Like [`Settings::sweep`], at explicit lock angles (radians).
    pub fn sweep_at(
        &self,
        model: &Model,
        ranges: &[JointRange],
        joint: JointNumber,
        angles: Vec<f64>,
        criterion: &Criterion,
    ) -> Result<Arc<Sweep>> {
        self.cancel.check()?;
        let samples = self.joint_samples(model);
        let eval = criterion.eval_options(&self.eval);
        self.cache.sweep_at_reporting(
            &SweepQuery { model, ranges, joint, samples: &samples, eval: &eval },
            angles,
            &self.cancel,
            &self.progress,
        )
    }

    /// The reference value of `criterion` for the normal arm (`model` as it is) over
    /// `ranges`: what a ratio threshold is a ratio of (1 for the CKPI, whose ratios apply to
    /// m·CI_j).
    pub fn reference_value(&self, model: &Model, ranges: &[JointRange], criterion: &Criterion) -> f64 {
        match criterion.measure {
            Measure::Index(s) => s.value(&self.evaluate(model, ranges, criterion)),
            Measure::Ckpi => 1.0,
        }
    }

    /// `criterion`'s threshold in the units of its values for `model` over `ranges` (a ratio
    /// resolved against that arm); an error when the criterion has none.
    pub fn threshold(&self, model: &Model, ranges: &[JointRange], criterion: &Criterion) -> Result<f64> {
        // `threshold_value` asks for the reference only where it needs one (an index ratio).
        criterion
            .threshold_value(|| self.reference_value(model, ranges, criterion))
            .ok_or_else(|| Error::invalid("criterion", "threshold", criterion, "this analysis needs a threshold, e.g. ckpi:0.006"))
    }
}

/// The sampling and estimator options as a front end takes them from its user (the CLI's
/// flags, the Python package's keyword arguments), in the user's units: mapped onto
/// [`Settings`] and validated here, so that both front ends share the defaults and the checks.
#[derive(Clone, Debug, PartialEq)]
pub struct SamplingOptions {
    /// Monte Carlo samples N.
    pub samples: usize,
    /// Seed of the joint samples.
    pub seed: u64,
    /// Characteristic length L of the indices, metres; `None`: none (L = 1).
    pub length: Option<f64>,
    /// Cap on the condition number k.
    pub condition_cap: f64,
    /// Orientation coverage τ_F of a fully orientable cell.
    pub tau_full: f64,
    /// Orientation coverage τ_P of a partially orientable cell.
    pub tau_partial: f64,
    /// The memory a run may use, gigabytes; `None`: 80 % of the machine's memory.
    pub max_memory_gb: Option<f64>,
    /// Jackknife W_OP and W_OF inside sweeps too ([`EvalOptions::orientation_replicates`]).
    pub orientation_error_bars: bool,
    /// Decide W_OF's boundary, and W_OP's where the answer uses it, by inverse kinematics
    /// ([`EvalOptions::orientation_ik`], [`EvalOptions::partial_orientation_ik`]).
    pub orientation_ik: bool,
}

impl Default for SamplingOptions {
    fn default() -> Self {
        let e = EvalOptions::default();
        SamplingOptions {
            samples: DEFAULT_SAMPLES,
            seed: 1,
            length: None,
            condition_cap: e.condition_cap,
            tau_full: e.tau_full,
            tau_partial: e.tau_partial,
            max_memory_gb: None,
            orientation_error_bars: e.orientation_replicates,
            orientation_ik: DEFAULT_ORIENTATION_IK,
        }
    }
}

impl SamplingOptions {
    /// Validated settings with these options, Δq = `step` (radians), the cost transform
    /// named `transform` and the progress sink `progress`.
    pub fn settings(&self, step: f64, (transform, fluctuation): (&str, &str), progress: Progress) -> Result<Settings> {
        let settings = Settings {
            samples: self.samples,
            seed: self.seed,
            eval: EvalOptions {
                inv_length: self.length.map_or(1.0, |l| 1.0 / l),
                condition_cap: self.condition_cap,
                tau_full: self.tau_full,
                tau_partial: self.tau_partial,
                orientation_replicates: self.orientation_error_bars,
                orientation_ik: self.orientation_ik,
                ..Default::default()
            },
            transform: CostTransform::parse(transform)?,
            fluctuation: Fluctuation::parse(fluctuation)?,
            step,
            progress,
            max_memory: max_memory_bytes(self.max_memory_gb)?,
            ..Default::default()
        };
        settings.validate()?;
        Ok(settings)
    }
}

/// A memory budget in gigabytes as bytes; it must be a positive number.
pub fn max_memory_bytes(gb: Option<f64>) -> Result<Option<u64>> {
    match gb {
        Some(g) if !(g.is_finite() && g > 0.0) => Err(invalid("max_memory", g, "must be a positive number of gigabytes")),
        g => Ok(g.map(|g| (g * 1e9) as u64)),
    }
}

/// After a lock, what happens to the healthy joints' artificial limits (paper §III.A).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// After a lock, healthy joints return to their physical limits.
    Release,
    /// After a lock, healthy joints keep their artificial limits.
    Maintain,
}

impl Mode {
    /// Parses `release` or `maintain`.
    pub fn parse(s: &str) -> Result<Mode> {
        match s {
            "release" => Ok(Mode::Release),
            "maintain" => Ok(Mode::Maintain),
            _ => Err(Error::invalid("mode", "value", format!("`{s}`"), "expected `release` or `maintain`")),
        }
    }

    /// The name as written in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Release => "release",
            Mode::Maintain => "maintain",
        }
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How the artificial limits are solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// The paper's Table 3: a single pass where it is exact, else the iteration.
    Auto,
    /// One pass of Steps 1–4 (the paper's "analytical method").
    SinglePass,
    /// Passes until no limit moves by more than ν (the paper's "Newton–Raphson method").
    Iterative,
}

impl Method {
    /// Parses `auto`, `single-pass` or `iterative`.
    pub fn parse(s: &str) -> Result<Method> {
        match s {
            "auto" => Ok(Method::Auto),
            "single-pass" => Ok(Method::SinglePass),
            "iterative" => Ok(Method::Iterative),
            _ => Err(Error::invalid("method", "value", format!("`{s}`"), "expected auto, single-pass or iterative")),
        }
    }

    /// The paper's Table 3: a single pass is exact only for release mode with a constant
    /// criterion.
    pub fn resolve(self, mode: Mode, criterion: &Criterion) -> Method {
        match self {
            Method::Auto if mode == Mode::Release && !criterion.is_ratio() => Method::SinglePass,
            Method::Auto => Method::Iterative,
            m => m,
        }
    }

    /// The name as written on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Auto => "auto",
            Method::SinglePass => "single-pass",
            Method::Iterative => "iterative",
        }
    }
}

/// What the task requires and what the healthy joints' limits do after a lock.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Task {
    /// The task requirement, e.g. `ckpi:0.006` or `volume-ratio:0.4`.
    pub criterion: Criterion,
    /// Release or maintain.
    pub mode: Mode,
}

impl Task {
    /// A task; see [`Task::validate`].
    pub fn new(criterion: Criterion, mode: Mode) -> Self {
        Task { criterion, mode }
    }

    /// A task must carry a threshold to judge against.
    pub fn validate(&self) -> Result<()> {
        if self.criterion.threshold.is_none() {
            return Err(Error::invalid("task", "criterion", self.criterion, "a task requirement needs a threshold, e.g. ckpi:0.006"));
        }
        Ok(())
    }
}

/// How the prevention strategy solves the artificial limits (eqs. 27–28).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PreventionSettings {
    /// Single pass, iteration, or the paper's rule.
    pub method: Method,
    /// ν, radians: the iteration stops when no limit moves by more.
    pub tolerance: f64,
    /// K_max: the largest number of passes.
    pub max_iterations: usize,
}

impl Default for PreventionSettings {
    fn default() -> Self {
        PreventionSettings { method: Method::Auto, tolerance: DEFAULT_TOLERANCE_DEG.to_radians(), max_iterations: DEFAULT_MAX_ITERATIONS }
    }
}

impl PreventionSettings {
    /// ν must be a non-negative angle and K_max at least 1.
    pub fn validate(&self) -> Result<()> {
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(Error::invalid(
                "prevention",
                "tolerance",
                crate::units::degrees_and_radians(self.tolerance),
                "must be a non-negative angle",
            ));
        }
        if self.max_iterations == 0 {
            return Err(Error::invalid("prevention", "max_iterations", 0, "must be at least 1"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        Settings::default().validate().unwrap();
        PreventionSettings::default().validate().unwrap();
        let bad = [
            (Settings { samples: 10, ..Default::default() }, "samples = 10"),
            (Settings { step: 0.0, ..Default::default() }, "step = 0"),
            (Settings { step: 1e-9f64.to_radians(), ..Default::default() }, "from 0.01° to 360° (1.745e-4 to 2π rad)"),
            (Settings { samples: 1_000_000_000, ..Default::default() }, "GB of memory"),
            (Settings { samples: usize::MAX, ..Default::default() }, "use fewer samples"),
            (Settings { samples: 2_000_000, max_memory: Some(1_000_000_000), ..Default::default() }, "the memory allowed"),
            (Settings { step: f64::NAN, ..Default::default() }, "step = NaN"),
            (Settings { tie_tolerance: -1.0, ..Default::default() }, "tie_tolerance = -1"),
            (Settings { eval: EvalOptions { condition_cap: 0.5, ..Default::default() }, ..Default::default() }, "condition_cap = 0.5"),
            (Settings { eval: EvalOptions { tau_partial: 0.99, ..Default::default() }, ..Default::default() }, "0.99/0.95"),
        ];
        for (s, needle) in bad {
            let e = s.validate().unwrap_err().to_string();
            assert!(e.contains(needle), "{e}");
        }
        let sampling = [
            (SamplingOptions { length: Some(0.0), ..Default::default() }, "length = 0"),
            (SamplingOptions { length: Some(-2.0), ..Default::default() }, "length = -2"),
            (SamplingOptions { max_memory_gb: Some(0.0), ..Default::default() }, "max_memory = 0"),
            (SamplingOptions { max_memory_gb: Some(f64::NAN), ..Default::default() }, "max_memory = NaN"),
            (SamplingOptions { tau_full: 0.4, ..Default::default() }, "0.5/0.4"),
        ];
        for (o, needle) in sampling {
            let e = o.settings(0.1, ("reciprocal", "spread"), Progress::default()).unwrap_err().to_string();
            assert!(e.contains(needle), "{e}");
        }
        let e = SamplingOptions::default().settings(0.1, ("cube", "spread"), Progress::default()).unwrap_err().to_string();
        assert!(e.contains("cube"), "{e}");
        let e = SamplingOptions::default().settings(0.1, ("reciprocal", "variance"), Progress::default()).unwrap_err().to_string();
        assert!(e.contains("fluctuation") && e.contains("variance"), "{e}");
        // The defaults are the paper's settings, as `Settings::default` has them, but for W_OF
        // by IK, the front ends' default and not the library's.
        let s = SamplingOptions::default().settings(DEFAULT_STEP_DEG.to_radians(), ("reciprocal", "spread"), Progress::default()).unwrap();
        let d = Settings::default();
        assert_eq!(
            (s.samples, s.seed, s.step, s.transform, s.fluctuation, s.max_memory),
            (d.samples, d.seed, d.step, d.transform, d.fluctuation, d.max_memory)
        );
        assert!(s.eval.orientation_ik == DEFAULT_ORIENTATION_IK && !d.eval.orientation_ik);
        assert_eq!(format!("{:?}", EvalOptions { orientation_ik: false, ..s.eval }), format!("{:?}", d.eval));
        assert_eq!(max_memory_bytes(Some(1.5)).unwrap(), Some(1_500_000_000));
        let e = PreventionSettings { max_iterations: 0, ..Default::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("max_iterations = 0"), "{e}");
        let e = Task::new(Criterion::parse("ckpi").unwrap(), Mode::Release).validate().unwrap_err().to_string();
        assert!(e.contains("threshold"), "{e}");
    }
}
