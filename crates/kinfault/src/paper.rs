//! The reproduction of the paper's Section IV as one study ([`run`]): the four volume cases
//! of artificial limits (Figs. 4–7), the CKPI case (Fig. 8), the coping scenario (Fig. 9) and
//! the J4 lock-angle analysis (Fig. 10), and beyond the paper the failure-tolerance map of
//! the scenario's task. The result ([`PaperResults`]) is plain data that serialises itself
//! as `results.json` (docs/RESULTS.md); `kinfault-report` turns it into files.
//!
//! A case that cannot be solved (a threshold no lock angle meets on another arm, say) is
//! recorded with its error and the study goes on: one failed case must not hide the others.

use crate::ckpi::{CkpiDefinition, CostTransform, Fluctuation, CKPI_SUB_INDICES};
use crate::criterion::{Criterion, Measure};
use crate::error::{Error, Result};
use crate::limits::{artificial_limits_traced, LimitsResult, UnsolvedLimits};
use crate::model::{JointNumber, Model, ModelSummary};
use crate::planning::{tolerance_map, ToleranceMap};
use crate::settings::{Mode, PreventionSettings, Settings, Task, DEFAULT_CKPI_STEP_DEG, DEFAULT_ORIENTATION_IK, DEFAULT_STEP_DEG};
use crate::singular::SingularBand;
use crate::strategy::{cope, CopingReport, FailureEvent, Scenario};
use crate::sweep::Sweep;
use crate::units::{deg, deg_opt, deg_vec, SCHEMA_VERSION};
use crate::workspace::{EvalOptions, WorkspaceResult};
use serde::Serialize;
use std::time::Instant;
pub use study::{LockAt, Study, StudyEvent, StudySettings};

pub mod study;

/// Settings of the study. Angles in radians.
#[derive(Clone, Debug)]
pub struct PaperOptions {
    /// N, the seed, the estimator options, the cost transform and Δq of the volume cases, and
    /// the run's cache, progress sink and cancellation token.
    pub settings: Settings,
    /// Δq of the CKPI case, the coping scenario, the J4 analysis and the map (the paper's 3°).
    pub ckpi_step: f64,
    /// ν and K_max of the artificial limits.
    pub prevention: PreventionSettings,
    /// Depth of the failure-tolerance map of the scenario's criterion (0: no map).
    pub tolerance_depth: usize,
    /// The cases, the scenario and the analysis joint (the paper's by default).
    pub study: Study,
    /// On an arm other than the paper's, read every absolute volume threshold of the study
    /// as the same fraction of this arm's healthy W_P as it is of the paper arm's (the
    /// default: the paper's 1500 m³ means nothing for a 1 m arm). Off for a study file, whose
    /// thresholds are meant for its arm.
    pub scale_volumes: bool,
    /// Recorded only: the study file, if one was read.
    pub study_file: Option<String>,
    /// Recorded only: whether these are the `--quick` settings.
    pub quick: bool,
}

impl Default for PaperOptions {
    /// The paper's settings: N = 200,000, Δq = 1° (3° for the CKPI), ν = 1°; W_OF decided by IK
    /// ([`DEFAULT_ORIENTATION_IK`]).
    fn default() -> Self {
        PaperOptions {
            settings: Settings {
                step: DEFAULT_STEP_DEG.to_radians(),
                eval: EvalOptions { orientation_ik: DEFAULT_ORIENTATION_IK, ..Default::default() },
                ..Default::default()
            },
            ckpi_step: DEFAULT_CKPI_STEP_DEG.to_radians(),
            prevention: PreventionSettings::default(),
            tolerance_depth: 2,
            study: Study::paper(),
            scale_volumes: true,
            study_file: None,
            quick: false,
        }
    }
}

impl PaperOptions {
    /// The same pipeline at small settings (N = 20,000, Δq = 5°, CKPI Δq = 3°). Limits move in
    /// steps of Δq, so ν = Δq: a smaller ν could only be met by a limit that does not move.
    pub fn quick() -> Self {
        PaperOptions::default().quickened()
    }

    /// These options with the settings a study file sets, the others kept; all but W_OF's
    /// estimator, which [`PaperRequest::resolve`] sets last, so that a file's choice holds
    /// under `--quick` too, whose default is the closing.
    pub fn with_study_settings(mut self, s: &StudySettings) -> Self {
        self.settings.samples = s.samples.unwrap_or(self.settings.samples);
        self.settings.seed = s.seed.unwrap_or(self.settings.seed);
        self.settings.step = s.step.unwrap_or(self.settings.step);
        self.ckpi_step = s.ckpi_step.unwrap_or(self.ckpi_step);
        self.prevention.tolerance = s.tolerance.unwrap_or(self.prevention.tolerance);
        self.prevention.max_iterations = s.max_iterations.unwrap_or(self.prevention.max_iterations);
        self.tolerance_depth = s.tolerance_depth.unwrap_or(self.tolerance_depth);
        self.settings.transform = s.cost_transform.unwrap_or(self.settings.transform);
        self.settings.fluctuation = s.fluctuation.unwrap_or(self.settings.fluctuation);
        self.settings.eval.orientation_replicates = s.orientation_error_bars.unwrap_or(self.settings.eval.orientation_replicates);
        self
    }

    /// These options at the `--quick` settings (N, Δq and ν as [`PaperOptions::quick`]).
    /// A preview, so W_OF from the forward samples' closing (11 s on 2 cores; IK, which a
    /// request may still ask for, takes 3 min at these settings).
    pub fn quickened(self) -> Self {
        let step = 5f64.to_radians();
        let eval = EvalOptions { orientation_ik: false, ..self.settings.eval.clone() };
        PaperOptions {
            settings: Settings { samples: 20_000, step, eval, ..self.settings },
            prevention: PreventionSettings { tolerance: step, ..self.prevention },
            quick: true,
            ..self
        }
    }

    /// The phases [`run`] reports under: the normal arm, the study's limit cases, the coping
    /// scenario, the lock-angle analysis, the other CKPI definition and, with a depth, the map.
    pub fn phases(&self) -> usize {
        1 + self.study.limit_cases.len() + 3 + usize::from(self.tolerance_depth > 0)
    }

    /// Checks every setting and the map's depth.
    pub fn validate(&self) -> Result<()> {
        self.settings.validate()?;
        self.settings.with_step(self.ckpi_step).validate().map_err(|e| match e {
            Error::Invalid { value, reason, .. } => Error::invalid("settings", "ckpi_step", value, reason),
            e => e,
        })?;
        self.prevention.validate()?;
        if self.tolerance_depth > 2 {
            return Err(Error::invalid("settings", "tolerance_depth", self.tolerance_depth, "the depth is 0, 1 or 2"));
        }
        Ok(())
    }
}

/// What a front end asks of the study (the CLI's `paper` flags, the Python package's
/// `paper()` keyword arguments). Each setting left `None` keeps the paper's value, or the
/// study file's, or `--quick`'s, in that order of precedence. Angles in radians.
#[derive(Clone, Debug, Default)]
pub struct PaperRequest {
    /// A study file (cases, scenario, analysis joint, settings); `None`: the paper's study.
    pub study: Option<String>,
    /// The arm (a preset or a model file); `None`: the study file's, else `ssrms-5m`.
    pub model: Option<String>,
    /// The tip link of a URDF model.
    pub tip: Option<String>,
    /// The small settings of [`PaperOptions::quick`].
    pub quick: bool,
    /// N.
    pub samples: Option<usize>,
    /// The seed of the samples.
    pub seed: Option<u64>,
    /// Δq of the volume cases, radians.
    pub step: Option<f64>,
    /// Δq of the CKPI cases, radians.
    pub ckpi_step: Option<f64>,
    /// Depth of the failure-tolerance map.
    pub tolerance_depth: Option<usize>,
    /// The CKPI's cost transform by name; `None`: the study file's, else reciprocal.
    pub cost_transform: Option<String>,
    /// The CKPI's fluctuation sub-indices by name; `None`: the study file's, else the paper's
    /// spreads.
    pub fluctuation: Option<String>,
    /// The memory the run may use, gigabytes.
    pub max_memory_gb: Option<f64>,
    /// W_OP's and W_OF's error bars in every sweep, so in every CKPI error bar (Fig. 8 takes
    /// about a third longer); `None`: the study file's, else only Fig. 10's sweep.
    pub orientation_error_bars: Option<bool>,
    /// W_OF decided by inverse kinematics in every evaluation
    /// ([`crate::workspace::EvalOptions::orientation_ik`]; about 6 times the closing's time);
    /// `None`: the study file's `orientation_estimator`, else IK
    /// ([`DEFAULT_ORIENTATION_IK`]); `Some(false)`: the forward samples' closing alone.
    pub orientation_ik: Option<bool>,
}

impl PaperRequest {
    /// The arm and the validated options of the study asked for.
    pub fn resolve(&self) -> Result<(Model, PaperOptions)> {
        let (study, from_file) = match &self.study {
            Some(path) => Study::load(std::path::Path::new(path))?,
            None => (Study::paper(), StudySettings::default()),
        };
        let spec = self.model.clone().or_else(|| study.model.clone()).unwrap_or_else(|| "ssrms-5m".into());
        let model = crate::model::load(&spec, self.tip.as_deref())?;
        let mut o = PaperOptions::default().with_study_settings(&from_file);
        if self.quick {
            o = o.quickened();
        }
        o.settings.samples = self.samples.unwrap_or(o.settings.samples);
        o.settings.seed = self.seed.unwrap_or(o.settings.seed);
        o.settings.step = self.step.unwrap_or(o.settings.step);
        o.ckpi_step = self.ckpi_step.unwrap_or(o.ckpi_step);
        o.tolerance_depth = self.tolerance_depth.unwrap_or(o.tolerance_depth);
        o.scale_volumes = self.study.is_none();
        o.study_file = self.study.clone();
        o.study = study;
        if let Some(t) = &self.cost_transform {
            o.settings.transform = crate::ckpi::CostTransform::parse(t)?;
        }
        if let Some(f) = &self.fluctuation {
            o.settings.fluctuation = Fluctuation::parse(f)?;
        }
        o.settings.eval.orientation_replicates = self.orientation_error_bars.unwrap_or(o.settings.eval.orientation_replicates);
        // The request's estimator, else the study file's (even under --quick), else the default.
        o.settings.eval.orientation_ik = self.orientation_ik.or(from_file.orientation_ik).unwrap_or(o.settings.eval.orientation_ik);
        o.settings.max_memory = crate::settings::max_memory_bytes(self.max_memory_gb)?;
        o.validate()?;
        // The arm and the study's joints, before anything runs ([`run`] checks them too).
        check_arm(&model, &o)?;
        Ok((model, o))
    }
}

/// The study needs a redundant arm, and its joints must be the arm's (moving, inside their
/// ranges: [`Study::check_against`]).
fn check_arm(model: &Model, o: &PaperOptions) -> Result<()> {
    if model.dof() < 7 {
        return Err(Error::invalid(
            "paper",
            "model",
            &model.name,
            format!("the study needs a redundant arm (at least 7 moving joints); this one has {}", model.dof()),
        ));
    }
    o.study.check_against(model, o.study_file.as_deref().unwrap_or("study"))
}

/// The figure number of a study's first limits case (the paper's Fig. 4); the coping
/// scenario is Fig. 9 and the lock-angle analysis Fig. 10 whatever the number of cases.
pub const FIRST_LIMITS_FIGURE: u32 = 4;

/// What the paper reports for its arm (docs/MODELS.md §4.2, docs/REPRODUCTION.md), in degrees per joint.
pub fn paper_limits(figure: u32) -> Option<[[f64; 2]; 7]> {
    let f = [-180.0, 180.0];
    let s = |x: f64| [-x, x];
    Some(match figure {
        4 => [f, s(79.0), f, s(99.0), f, f, f],
        5 => [f, s(74.0), f, s(87.0), f, f, f],
        6 => [f, s(79.0), f, s(100.0), f, f, f],
        7 => [f, s(73.0), f, s(88.0), f, f, f],
        8 => [f, [-165.0, -15.0], f, s(171.0), s(171.0), [-159.0, -21.0], f],
        _ => return None,
    })
}

/// The paper's figures of the coping scenario and the J4 analysis.
#[derive(Clone, Debug, Serialize)]
pub struct PaperCopingFigures {
    /// Where J2 locks in the scenario.
    pub j2_lock_angle_deg: f64,
    /// Its CKPI inside the artificial limits…
    pub j2_ckpi: f64,
    /// …and the worst without them.
    pub j2_ckpi_without_limits: f64,
    /// The free-swinging J6's optimal lock angles.
    pub j6_lock_angle_deg: [f64; 2],
    /// Its CKPI there.
    pub j6_ckpi: f64,
    /// The task's CKPI threshold.
    pub threshold: f64,
    /// Fig. 10's CKPI peak…
    pub j4_peak_ckpi: f64,
    /// …and where it lies.
    pub j4_peak_angle_deg: [f64; 2],
}

/// The paper's values of [`PaperCopingFigures`].
pub const PAPER_COPING: PaperCopingFigures = PaperCopingFigures {
    j2_lock_angle_deg: -15.0,
    j2_ckpi: 0.0161,
    j2_ckpi_without_limits: 0.0025,
    j6_lock_angle_deg: [-90.0, 90.0],
    j6_ckpi: 0.0067,
    threshold: 0.006,
    j4_peak_ckpi: 0.0089,
    j4_peak_angle_deg: [-135.0, 135.0],
};

/// A result, or the error that stopped it.
#[derive(Clone, Debug, Serialize)]
pub struct Outcome<T> {
    /// `ok` or `error`.
    pub status: &'static str,
    /// What stopped it.
    pub error: Option<String>,
    /// The result.
    pub result: Option<T>,
    /// Wall time.
    pub seconds: f64,
}

impl<T> Outcome<T> {
    fn from(r: Result<T>, start: Instant) -> Self {
        let seconds = start.elapsed().as_secs_f64();
        match r {
            Ok(v) => Outcome { status: "ok", error: None, result: Some(v), seconds },
            Err(e) => Outcome { status: "error", error: Some(e.to_string()), result: None, seconds },
        }
    }

    /// The result, if there is one.
    pub fn ok(&self) -> Option<&T> {
        self.result.as_ref()
    }
}

/// The settings of a study as recorded in `results.json`.
#[derive(Clone, Debug, Serialize)]
pub struct RunRecord {
    /// The model's name.
    pub model: String,
    /// N.
    pub samples: usize,
    /// Seed of the joint samples.
    pub seed: u64,
    /// Δq of the volume cases.
    #[serde(rename = "step_deg", serialize_with = "deg")]
    pub step: f64,
    /// Δq of the CKPI cases.
    #[serde(rename = "ckpi_step_deg", serialize_with = "deg")]
    pub ckpi_step: f64,
    /// ν.
    #[serde(rename = "tolerance_deg", serialize_with = "deg")]
    pub tolerance: f64,
    /// K_max.
    pub max_iterations: usize,
    /// The CKPI's cost transform.
    pub cost_transform: CostTransform,
    /// The CKPI's fluctuation sub-indices (the paper's spreads, or the coefficients of variation).
    pub fluctuation: Fluctuation,
    /// k cap.
    pub condition_cap: f64,
    /// τ_F.
    pub tau_full: f64,
    /// τ_P.
    pub tau_partial: f64,
    /// W_OP's and W_OF's error bars in every sweep (else only in Fig. 10's).
    pub orientation_error_bars: bool,
    /// W_OF decided by inverse kinematics (`--orientation-ik`), else by the closing.
    pub orientation_ik: bool,
    /// The scenario's free-swing stop angle (its first free-swinging event).
    #[serde(rename = "free_swing_stop_deg", serialize_with = "deg_opt")]
    pub free_swing_stop: Option<f64>,
    /// The study file, if one was read (otherwise the paper's study ran).
    pub study_file: Option<String>,
    /// How absolute volume thresholds were scaled to this arm, if they were.
    pub volume_scaling: Option<VolumeScaling>,
    /// Whether these are the `--quick` settings.
    pub quick: bool,
    /// Worker threads.
    pub threads: usize,
    /// The library's version.
    pub kinfault_version: &'static str,
    /// How and where the study was run, as the program that ran it recorded it (the `kinfault`
    /// binary does; `None`, written null, when [`run`] is called on its own).
    pub invocation: Option<Invocation>,
}

/// How and where a study was run: what the library cannot know, recorded by the program that
/// calls it (the CLI) into [`RunRecord::invocation`].
#[derive(Clone, Debug, Default, Serialize)]
pub struct Invocation {
    /// The command line, words quoted where a shell would need it.
    pub command_line: String,
    /// The binary's version and git revision (`0.1.0 (a1b2c3d4e5f6)`).
    pub version: String,
    /// When the run started, UTC, ISO 8601 (`2025-01-31T12:34:56Z`).
    pub started_utc: String,
    /// The machine it ran on.
    pub machine: Machine,
}

/// The machine a study ran on (no host name).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Machine {
    /// CPU model, when the system says (`/proc/cpuinfo` on Linux).
    pub cpu: Option<String>,
    /// Physical cores, when known.
    pub cores: Option<usize>,
    /// Hardware threads available to the process.
    pub hardware_threads: Option<usize>,
    /// Operating system and kernel (`Ubuntu 24.04 LTS, Linux 6.8.0`).
    pub os: String,
    /// CPU architecture (`x86_64`).
    pub arch: String,
}

/// The paper's absolute volume thresholds read on another arm: as the same fraction of its
/// healthy W_P as they are of the paper arm's.
#[derive(Clone, Debug, Serialize)]
pub struct VolumeScaling {
    /// The arm the thresholds were written for.
    pub reference_model: String,
    /// Its healthy W_P at the run's N and seed, m³.
    pub reference_volume_m3: f64,
    /// This arm's healthy W_P, m³.
    pub volume_m3: f64,
    /// volume_m3 / reference_volume_m3: every absolute volume threshold was multiplied by it
    /// (and rounded to 4 significant digits).
    pub factor: f64,
}

/// One artificial-limits case of §IV.
#[derive(Clone, Debug, Serialize)]
pub struct LimitsCase {
    /// The paper's figure number.
    pub figure: u32,
    /// The criterion.
    pub criterion: String,
    /// Release or maintain.
    pub mode: Mode,
    /// Δq.
    #[serde(rename = "step_deg", serialize_with = "deg")]
    pub step: f64,
    /// What the paper reports per joint, when the model is its arm.
    pub paper_limits_deg: Option<Vec<[f64; 2]>>,
    /// The solved limits.
    pub outcome: Outcome<LimitsResult>,
    /// When the limits could not be solved: what the pass that stopped computed (every
    /// joint's curve, the best lock of each joint that has no admissible angle); else `None`.
    pub unsolved: Option<UnsolvedLimits>,
}

/// Every sub-index and the CKPI against one joint's lock angle (Fig. 10).
#[derive(Clone, Debug, Serialize)]
pub struct LockAnalysis {
    /// Chain number.
    pub joint: JointNumber,
    /// Lock angles, radians.
    #[serde(rename = "angles_deg", serialize_with = "deg_vec")]
    pub angles: Vec<f64>,
    /// Sub-index names, in the column order of `sub_indices`.
    pub names: Vec<&'static str>,
    /// The paper's symbols, same order.
    pub symbols: Vec<&'static str>,
    /// The six sub-indices per angle.
    pub sub_indices: Vec<[f64; 6]>,
    /// Entropy weights ω_h.
    pub weights: [f64; 6],
    /// CI_j.
    pub ckpi: Vec<f64>,
    /// m·CI_j.
    pub normalized: Vec<f64>,
    /// The largest CI_j…
    pub peak_ckpi: f64,
    /// …its jackknife standard error (NaN, written null, without replicates)…
    pub peak_ckpi_se: f64,
    /// …and every angle that attains it, radians. Angles in a structural-singularity band
    /// (docs/DEFINITIONS.md §18) are left out, as the treatment strategy leaves them out.
    #[serde(rename = "peak_angles_deg", serialize_with = "deg_vec")]
    pub peak_angles: Vec<f64>,
    /// Per angle: in a structural-singularity band.
    pub singular: Vec<bool>,
    /// The sweep's structural-singularity bands.
    pub singular_bands: Vec<SingularBand>,
    /// The largest CI_j over every angle, when it lies in a band and so is not the peak.
    pub excluded_peak_ckpi: Option<f64>,
    /// The jackknife standard error of each CI_j (docs/ESTIMATORS.md, "Error bars").
    pub ckpi_standard_error: Vec<f64>,
    /// The bound on each CI_j's bias (docs/ESTIMATORS.md, "Bias").
    pub ckpi_bias_bound: Vec<f64>,
    /// The sub-indices whose noise those errors leave out.
    pub ckpi_error_leaves_out: Vec<&'static str>,
    /// Every angle outside the bands whose CI_j is within two standard errors of its difference
    /// from the peak: the angles this N cannot tell from the peak (radians).
    #[serde(rename = "peak_within_noise_deg", serialize_with = "deg_vec")]
    pub peak_within_noise: Vec<f64>,
}

/// Everything the study found: `results.json`.
#[derive(Clone, Debug, Serialize)]
pub struct PaperResults {
    /// See [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// How the study was run.
    pub settings: RunRecord,
    /// The arm.
    pub model: ModelSummary,
    /// The healthy arm over its physical limits, every index.
    pub normal: WorkspaceResult,
    /// Figs. 4–8.
    pub limit_cases: Vec<LimitsCase>,
    /// Fig. 9.
    pub coping: Outcome<CopingReport>,
    /// Fig. 10.
    pub lock_analysis: Outcome<LockAnalysis>,
    /// The CKPI-judged results under the other fluctuation definition, and where they differ.
    pub other_definition: OtherDefinition,
    /// The failure-tolerance map of the scenario's criterion (absent when not asked for).
    pub tolerance: Option<Outcome<ToleranceMap>>,
    /// Present when the model is the paper's arm (`ssrms-5m`).
    pub paper: Option<PaperCopingFigures>,
    /// Wall time of the study.
    pub total_seconds: f64,
}

/// The arm the paper's study was written for.
const PAPER_ARM: &str = "ssrms-5m";

/// Is this the paper's arm? Its reference figures are shown only then.
fn is_paper_arm(model: &Model) -> bool {
    model.name == PAPER_ARM && model.dof() == 7
}

/// `study` with its absolute volumes read on `model` when `o` asks for it: the factor is the
/// ratio of the healthy W_P of `model` (`normal`) to the paper arm's at the same settings.
fn scale_for(model: &Model, normal: &WorkspaceResult, o: &PaperOptions) -> Result<(Study, Option<VolumeScaling>)> {
    if !o.scale_volumes || is_paper_arm(model) || !o.study.has_absolute_volumes() {
        return Ok((o.study.clone(), None));
    }
    let paper_arm = crate::model::preset(PAPER_ARM)?;
    let volume = Criterion::parse("volume")?;
    let reference = o.settings.in_phase("normal arm").evaluate(&paper_arm, &paper_arm.physical_limits(), &volume);
    if normal.reachable_volume_m3.is_nan() || normal.reachable_volume_m3 <= 0.0 {
        return Err(Error::Unreachable(format!(
            "the study's absolute volume thresholds are read as fractions of the healthy W_P, and {} has none{}",
            model.name,
            normal.degenerate.as_deref().map(|d| format!(" ({d})")).unwrap_or_default()
        )));
    }
    let factor = normal.reachable_volume_m3 / reference.reachable_volume_m3;
    let scaling = VolumeScaling {
        reference_model: PAPER_ARM.into(),
        reference_volume_m3: reference.reachable_volume_m3,
        volume_m3: normal.reachable_volume_m3,
        factor,
    };
    Ok((o.study.scaled_volumes(factor), Some(scaling)))
}

/// Runs the whole study on `model`; progress goes to `o.settings.progress`, one phase per
/// figure ([`PaperOptions::phases`] of them, in order: the normal arm, Figs. 4–8, Fig. 9,
/// Fig. 10, the map). Each result is reported as it is known, as an
/// [`Event::Finished`](crate::control::Event::Finished) of its phase: a [`LimitsCase`] per
/// figure 4–8, then an [`Outcome`] of [`CopingReport`], of [`LockAnalysis`] and of
/// [`ToleranceMap`].
pub fn run(model: &Model, o: &PaperOptions) -> Result<PaperResults> {
    let t0 = Instant::now();
    o.validate()?;
    check_arm(model, o)?;
    // The paper's figures are shown beside ours only for its study on its arm.
    let paper_study = is_paper_arm(model) && Study { model: None, ..o.study.clone() } == Study::paper();
    // Phases share the settings' cache: the CKPI case's sweeps serve the coping scenario,
    // the lock-angle analysis and the map's first level.
    let volume = &o.settings;
    let ckpi = volume.with_step(o.ckpi_step);
    volume.in_phase("normal arm").progress.step("all indices");
    let normal = volume.evaluate(model, &model.physical_limits(), &Criterion::CKPI);
    let (study, volume_scaling) = scale_for(model, &normal, o)?;
    if let Some(v) = &volume_scaling {
        volume.progress.finished(v);
    }
    // A case judged by the CKPI sweeps at the CKPI's Δq, any other at the volume cases'.
    let settings_for = |task: &Task| if task.criterion.measure == Measure::Ckpi { &ckpi } else { volume };

    // Fig. 10's sweep: the analysis joint (the paper's J4) at the CKPI's Δq, the others at their
    // physical limits, with W_OP's and W_OF's replicates (W_OF's noise is the largest part of
    // the CKPI's: docs/REPRODUCTION.md).
    let joint = study.analysis_joint;
    let analysis_sweep = |s: &Settings| {
        let mut s = s.clone();
        s.eval.orientation_replicates = s.eval.replicates;
        s.sweep(model, &model.physical_limits(), joint, &Criterion::CKPI)
    };
    let mut limit_cases = Vec::new();
    let (mut first_ckpi_case, mut analysis_seconds) = (true, 0.0);
    for (k, task) in study.limit_cases.iter().enumerate() {
        let figure = FIRST_LIMITS_FIGURE + k as u32;
        let settings = settings_for(task).in_phase(&format!("Fig. {figure}: {}, {}", task.criterion, task.mode));
        if task.criterion.measure == Measure::Ckpi && std::mem::take(&mut first_ckpi_case) {
            // The first CKPI case's first pass sweeps that joint at those limits too: evaluated
            // here, Fig. 10's sweep serves it from the cache (a sweep with more replicates
            // serves one without), instead of the same sweep being evaluated twice. An error
            // is Fig. 10's to report.
            // Its time is Fig. 10's.
            settings.progress.step(&format!("J{joint} sweep with W_OF's error bars (Fig. 10's)"));
            let start = Instant::now();
            let _ = analysis_sweep(&settings);
            analysis_seconds = start.elapsed().as_secs_f64();
            volume.cancel.check()?;
        }
        let case = limits_case(model, figure, task, &o.prevention, &settings, paper_study);
        volume.cancel.check()?;
        limit_cases.push(case);
        settings.progress.finished(limit_cases.last().expect("just pushed"));
    }

    // The coping scenario (§IV.B; the paper's: J2 locks at its worst angle inside the CKPI
    // limits, then J6 fails free-swinging).
    let scenario_settings = settings_for(&study.scenario);
    let coping_phase = scenario_settings.in_phase("Fig. 9: coping scenario");
    let coping = coping_of(model, &study, &limit_cases, &o.prevention, &coping_phase);
    volume.cancel.check()?;
    coping_phase.progress.finished(&coping);

    // Fig. 10: every sub-index and the CKPI against one joint's lock angle (served from the
    // cache when a CKPI case ran).
    let start = Instant::now();
    let analysis_phase = ckpi.in_phase(&format!("Fig. 10: J{joint} lock analysis"));
    analysis_phase.progress.step("sweep");
    let (analysis, analysis_sweep) = match analysis_sweep(&analysis_phase) {
        Ok(sw) => (Ok(lock_analysis_of(&sw, ckpi.ckpi_definition(), joint)), Some(sw)),
        Err(e) => (Err(e), None),
    };
    volume.cancel.check()?;
    let lock_analysis = Outcome { seconds: analysis_seconds + start.elapsed().as_secs_f64(), ..Outcome::from(analysis, start) };
    analysis_phase.progress.finished(&lock_analysis);

    // Beside the paper's definition, the other one (docs/DEFINITIONS.md §8): the CKPI-judged
    // cases, the coping scenario when the CKPI judges it, and Fig. 10 again. The sweeps are
    // the same (only the CKPI's table changes), so the cache serves every sweep at the
    // physical limits; only limits that move differently cost new ones.
    let start = Instant::now();
    let fluctuation = ckpi.fluctuation.other();
    let phase = format!("the other CKPI definition ({})", fluctuation.name());
    let other_phase = |s: &Settings, what: &str| {
        let s = Settings { fluctuation, ..s.in_phase(&phase) };
        s.progress.step(what);
        s
    };
    let mut other_cases = Vec::new();
    for (k, task) in study.limit_cases.iter().enumerate().filter(|(_, t)| t.criterion.measure == Measure::Ckpi) {
        let figure = FIRST_LIMITS_FIGURE + k as u32;
        other_cases.push(limits_case(model, figure, task, &o.prevention, &other_phase(&ckpi, &format!("Fig. {figure}")), paper_study));
        volume.cancel.check()?;
    }
    let other_coping = (study.scenario.criterion.measure == Measure::Ckpi)
        .then(|| coping_of(model, &study, &other_cases, &o.prevention, &other_phase(scenario_settings, "Fig. 9")));
    volume.cancel.check()?;
    let other_analysis = analysis_sweep
        .map(|sw| lock_analysis_of(&sw, CkpiDefinition { fluctuation, ..ckpi.ckpi_definition() }, joint))
        .ok_or_else(|| Error::Unreachable(format!("Fig. 10's sweep failed: {}", lock_analysis.error.as_deref().unwrap_or(""))));
    let mut other = OtherDefinition {
        fluctuation,
        limit_cases: other_cases,
        coping: other_coping,
        lock_analysis: Outcome::from(other_analysis, start),
        differences: Vec::new(),
        seconds: 0.0,
    };
    other.differences = other.differences_from(&limit_cases, &coping, &lock_analysis);
    other.seconds = start.elapsed().as_secs_f64();
    volume.in_phase(&phase).progress.finished(&other);

    // Beyond the paper: every single and double failure under the scenario's criterion.
    let tolerance = if o.tolerance_depth > 0 {
        let start = Instant::now();
        let phase = scenario_settings.in_phase("failure-tolerance map");
        let map = tolerance_map(model, &study.scenario, &o.prevention, o.tolerance_depth, &phase);
        volume.cancel.check()?;
        let map = Outcome::from(map, start);
        phase.progress.finished(&map);
        Some(map)
    } else {
        None
    };

    Ok(PaperResults {
        schema_version: SCHEMA_VERSION,
        settings: RunRecord {
            model: model.name.clone(),
            samples: volume.samples,
            seed: volume.seed,
            step: volume.step,
            ckpi_step: o.ckpi_step,
            tolerance: o.prevention.tolerance,
            max_iterations: o.prevention.max_iterations,
            cost_transform: volume.transform,
            fluctuation: volume.fluctuation,
            condition_cap: volume.eval.condition_cap,
            tau_full: volume.eval.tau_full,
            tau_partial: volume.eval.tau_partial,
            orientation_error_bars: volume.eval.orientation_replicates,
            orientation_ik: volume.eval.orientation_ik,
            free_swing_stop: study.events.iter().find_map(|e| match e {
                StudyEvent::FreeSwinging { stop, .. } => Some(*stop),
                StudyEvent::Locked { .. } => None,
            }),
            study_file: o.study_file.clone(),
            volume_scaling,
            quick: o.quick,
            threads: rayon::current_num_threads(),
            kinfault_version: env!("CARGO_PKG_VERSION"),
            invocation: None,
        },
        model: ModelSummary::of(model),
        normal,
        limit_cases,
        coping,
        lock_analysis,
        other_definition: other,
        tolerance,
        paper: paper_study.then_some(PAPER_COPING),
        total_seconds: t0.elapsed().as_secs_f64(),
    })
}

/// One artificial-limits case of the study, solved under `settings`.
fn limits_case(
    model: &Model,
    figure: u32,
    task: &Task,
    prevention: &PreventionSettings,
    settings: &Settings,
    paper_study: bool,
) -> LimitsCase {
    let start = Instant::now();
    let (r, unsolved) = match artificial_limits_traced(model, task, prevention, settings) {
        Ok(r) => (Ok(r), None),
        Err((e, unsolved)) => (Err(e), unsolved.map(|u| *u)),
    };
    LimitsCase {
        figure,
        criterion: task.criterion.to_string(),
        mode: task.mode,
        step: settings.step,
        paper_limits_deg: paper_limits(figure).filter(|_| paper_study).map(|p| p.to_vec()),
        outcome: Outcome::from(r, start),
        unsolved,
    }
}

/// The study's coping scenario (§IV.B; the paper's: J2 locks at its worst angle inside the
/// CKPI limits, then J6 fails free-swinging), its `worst` angles read from the case of
/// `cases` with the scenario's task (found by its figure).
fn coping_of(
    model: &Model,
    study: &Study,
    cases: &[LimitsCase],
    prevention: &PreventionSettings,
    settings: &Settings,
) -> Outcome<CopingReport> {
    let start = Instant::now();
    let report = (|| {
        let events = study.events.iter().map(|e| scenario_event(study, cases, e)).collect::<Result<Vec<_>>>()?;
        let scenario =
            Scenario { task: study.scenario, prevention: *prevention, step: settings.step, tie_tolerance: settings.tie_tolerance, events };
        cope(model, &scenario, settings)
    })();
    Outcome::from(report, start)
}

/// Fig. 10 from one joint's sweep: every sub-index and the CKPI under `definition`, the peak
/// outside the structural-singularity bands and the angles within noise of it.
fn lock_analysis_of(sw: &Sweep, definition: CkpiDefinition, joint: JointNumber) -> LockAnalysis {
    let c = sw.ckpi(definition);
    let closed = sw.singularities.closed(&sw.angles);
    let open = |j: usize| !closed.get(j).copied().unwrap_or(false);
    let top = crate::singular::peak_outside(&closed, &c.ci);
    let peak = top.map_or(f64::NEG_INFINITY, |j| c.ci[j]);
    let peak_ckpi_se = top.and_then(|j| c.standard_error.get(j).copied()).unwrap_or(f64::NAN);
    let peak_angles = (0..c.ci.len()).filter(|&j| open(j) && c.ci[j] >= peak * (1.0 - 1e-9)).map(|j| sw.angles[j]).collect();
    let overall = c.ci.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let replicates = (!c.replicates.is_empty()).then_some(c.replicates.as_slice());
    let peak_within_noise = crate::freeswing::choose_lock_angle(&sw.angles, (&c.ci, replicates), 0.0, false, 1e-9, &closed)
        .map_or_else(Vec::new, |(_, tied)| tied.iter().map(|&j| sw.angles[j]).collect());
    LockAnalysis {
        joint,
        angles: sw.angles.clone(),
        names: CKPI_SUB_INDICES.iter().map(|s| s.field()).collect(),
        symbols: CKPI_SUB_INDICES.iter().map(|s| s.symbol()).collect(),
        sub_indices: sw.sub_index_table(definition.fluctuation),
        weights: c.weights,
        ckpi: c.ci,
        normalized: c.normalized,
        peak_ckpi: peak,
        peak_ckpi_se,
        peak_angles,
        singular: sw.singularities.marked.clone(),
        singular_bands: sw.singularities.bands.clone(),
        excluded_peak_ckpi: (overall > peak).then_some(overall),
        ckpi_standard_error: c.standard_error.clone(),
        ckpi_bias_bound: c.bias_bound.clone(),
        ckpi_error_leaves_out: c.error_leaves_out.clone(),
        peak_within_noise,
    }
}

/// The study's CKPI-judged results under the fluctuation definition not in force (the
/// paper's spreads beside the coefficients of variation, or the other way round), so that a
/// reader sees which answers depend on the choice (docs/REPRODUCTION.md).
#[derive(Clone, Debug, Serialize)]
pub struct OtherDefinition {
    /// The definition these results use.
    pub fluctuation: Fluctuation,
    /// The study's artificial-limits cases judged by the CKPI, solved again.
    pub limit_cases: Vec<LimitsCase>,
    /// The coping scenario again, when the CKPI judges it (its `worst` angles read from the
    /// limits above).
    pub coping: Option<Outcome<CopingReport>>,
    /// Fig. 10 again, from the same sweep.
    pub lock_analysis: Outcome<LockAnalysis>,
    /// One sentence per answer that differs from the definition in force: a joint's limits,
    /// a lock angle, a verdict, Fig. 10's peak. Empty when every answer agrees.
    pub differences: Vec<String>,
    /// Wall time.
    pub seconds: f64,
}

impl OtherDefinition {
    /// Where these results differ from the ones under the definition in force.
    fn differences_from(&self, cases: &[LimitsCase], coping: &Outcome<CopingReport>, analysis: &Outcome<LockAnalysis>) -> Vec<String> {
        let other = self.fluctuation.name();
        // "full", "[-108°, 105°]", or "all but (-129°, 93°)".
        let range = |j: &crate::limits::JointLimits| {
            crate::limits::LimitText::of([round_deg(j.limits.min), round_deg(j.limits.max)], j.full_range, j.admissible.len() > 1)
                .write(|x| format!("{x}°"), false)
        };
        let mut out = Vec::new();
        for alt in &self.limit_cases {
            let Some(main) = cases.iter().find(|c| c.figure == alt.figure) else { continue };
            let fig = alt.figure;
            match (main.outcome.ok(), alt.outcome.ok()) {
                (Some(a), Some(b)) => {
                    for (ja, jb) in a.joints.iter().zip(&b.joints) {
                        if range(ja) != range(jb) {
                            out.push(format!("Fig. {fig}: J{} limits {} under {other} ({} in force)", ja.joint, range(jb), range(ja)));
                        }
                    }
                }
                (None, Some(_)) => out.push(format!("Fig. {fig}: solved under {other}, not under the definition in force")),
                (Some(_), None) => {
                    out.push(format!("Fig. {fig}: not solved under {other}: {}", alt.outcome.error.as_deref().unwrap_or("")))
                }
                (None, None) => {}
            }
        }
        if let (Some(Some(b)), Some(a)) = (self.coping.as_ref().map(Outcome::ok), coping.ok()) {
            for (ea, eb) in a.events.iter().zip(&b.events).map(|(a, b)| (&a.outcome, &b.outcome)) {
                let joint = ea.event.joint();
                if round_deg(ea.lock_angle) != round_deg(eb.lock_angle) {
                    out.push(format!(
                        "Fig. 9: J{joint} locks at {}° under {other} ({}° in force)",
                        round_deg(eb.lock_angle),
                        round_deg(ea.lock_angle)
                    ));
                }
                if ea.pass != eb.pass {
                    let verdict = |p: bool| if p { "passes" } else { "fails" };
                    out.push(format!(
                        "Fig. 9: after J{joint}'s failure the arm {} under {other} ({} in force)",
                        verdict(eb.pass),
                        verdict(ea.pass)
                    ));
                }
            }
        }
        if let (Some(a), Some(b)) = (analysis.ok(), self.lock_analysis.ok()) {
            if a.peak_angles != b.peak_angles {
                let list = |v: &[f64]| v.iter().map(|&x| format!("{}°", round_deg(x))).collect::<Vec<_>>().join(", ");
                out.push(format!(
                    "Fig. 10: the J{} CKPI peaks at {} under {other} ({} in force)",
                    a.joint,
                    list(&b.peak_angles),
                    list(&a.peak_angles)
                ));
            }
        }
        out
    }
}

/// Radians as degrees to 0.1°, for the sentences of [`OtherDefinition::differences`].
fn round_deg(x: f64) -> f64 {
    (x.to_degrees() * 10.0).round() / 10.0 + 0.0
}

/// A study event as the coping strategy takes it: a `worst` lock angle is the worst angle, for
/// the scenario's criterion, inside the artificial limits of the study's case with the
/// scenario's task (the paper's J2 at −15°).
fn scenario_event(study: &Study, cases: &[LimitsCase], e: &StudyEvent) -> Result<FailureEvent> {
    Ok(match *e {
        StudyEvent::Locked { joint, at: LockAt::Angle(angle) } => FailureEvent::Locked { joint, angle },
        StudyEvent::FreeSwinging { joint, stop } => FailureEvent::FreeSwinging { joint, stop },
        StudyEvent::Locked { joint, at: LockAt::Worst } => {
            let task = &study.scenario;
            let figure = study.scenario_case().map(|k| FIRST_LIMITS_FIGURE + k as u32);
            let case = cases.iter().find(|c| Some(c.figure) == figure).ok_or_else(|| {
                Error::Unreachable(format!(
                    "J{joint} locks at its `worst` angle inside the artificial limits of the study's case {}, {}, and the study has no such [[limits]] case",
                    task.criterion, task.mode
                ))
            })?;
            let limits = case.outcome.ok().ok_or_else(|| {
                Error::Unreachable(format!(
                    "J{joint} locks at its `worst` angle inside the artificial limits of Fig. {} ({}, {}), which could not be solved",
                    case.figure, task.criterion, task.mode
                ))
            })?;
            let j = limits.joints.iter().find(|j| j.joint == joint).ok_or_else(|| {
                Error::Unreachable(format!("J{joint} has no sweep in Fig. {} (it is locked or not a joint of the arm)", case.figure))
            })?;
            let worst = task
                .criterion
                .worst_inside(&j.angles, &j.values, j.limits)
                .ok_or_else(|| Error::Unreachable(format!("J{joint}'s artificial limits in Fig. {} hold no lock angle", case.figure)))?;
            FailureEvent::Locked { joint, angle: j.angles[worst] }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's study on its arm at tiny settings, under `fluctuation`, without the map,
    /// W_OF from the forward samples' closing as `--quick` has it (these tests are of the
    /// pipeline, not of IK).
    fn tiny(fluctuation: Fluctuation) -> PaperResults {
        run(&crate::model::preset(PAPER_ARM).unwrap(), &tiny_options(fluctuation)).unwrap()
    }

    fn tiny_options(fluctuation: Fluctuation) -> PaperOptions {
        let step = 30f64.to_radians();
        let q = PaperOptions::quick();
        PaperOptions {
            settings: Settings { samples: 2000, step, fluctuation, ..q.settings.clone() },
            ckpi_step: step,
            prevention: PreventionSettings { tolerance: step, ..q.prevention },
            tolerance_depth: 0,
            ..q
        }
    }

    /// IK is `paper`'s default (not `--quick`'s) and reaches every evaluation: the request and
    /// a study file set it, the record says so, and Fig. 10's W_OF is IK's (not the closing's) at some angle.
    #[test]
    fn orientation_ik_reaches_the_study() {
        let resolved = |r: PaperRequest| r.resolve().unwrap().1.settings.eval.orientation_ik;
        assert!(resolved(PaperRequest::default()) && !resolved(PaperRequest { quick: true, ..Default::default() }));
        assert!(resolved(PaperRequest { quick: true, orientation_ik: Some(true), ..Default::default() }));
        assert!(!resolved(PaperRequest { orientation_ik: Some(false), ..Default::default() }));
        let dir = std::env::temp_dir().join(format!("kinfault-study-estimator-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("estimator.toml");
        std::fs::write(&file, "orientation_estimator = \"closing\"\n").unwrap();
        let study = Some(file.display().to_string());
        assert!(!resolved(PaperRequest { study: study.clone(), ..Default::default() }));
        std::fs::write(&file, "orientation_estimator = \"ik\"\n").unwrap();
        assert!(resolved(PaperRequest { study: study.clone(), quick: true, ..Default::default() }), "the file wins over --quick");
        assert!(!resolved(PaperRequest { study, orientation_ik: Some(false), ..Default::default() }), "the request wins over the file");
        std::fs::remove_dir_all(&dir).unwrap();
        let mut o = tiny_options(Fluctuation::Spread);
        o.settings.eval.orientation_ik = true;
        let model = crate::model::preset(PAPER_ARM).unwrap();
        let (ik, plain) = (run(&model, &o).unwrap(), tiny(Fluctuation::Spread));
        assert!(ik.settings.orientation_ik && !plain.settings.orientation_ik);
        let w_of = |r: &PaperResults| r.lock_analysis.ok().unwrap().sub_indices.iter().map(|s| s[1]).collect::<Vec<_>>();
        assert_ne!(w_of(&ik), w_of(&plain));
    }

    fn limits(c: &LimitsCase) -> Vec<crate::model::JointRange> {
        c.outcome.ok().map_or_else(Vec::new, |r| r.limits.clone())
    }

    /// What a run shows under the other definition is what a run under that definition
    /// computes itself, and its sentences name exactly the answers that differ.
    #[test]
    fn the_other_definition_is_a_run_under_it() {
        let (spread, cv) = (tiny(Fluctuation::Spread), tiny(Fluctuation::Cv));
        for (a, b) in [(&spread, &cv), (&cv, &spread)] {
            let other = &a.other_definition;
            // At these settings the free-swinging J6 locks elsewhere under the other one.
            assert!(!other.differences.is_empty());
            assert_eq!(other.fluctuation, b.settings.fluctuation);
            let (oa, la) = (other.lock_analysis.ok().unwrap(), b.lock_analysis.ok().unwrap());
            assert_eq!((&oa.ckpi, &oa.peak_angles, &oa.sub_indices), (&la.ckpi, &la.peak_angles, &la.sub_indices));
            let ckpi_cases: Vec<&LimitsCase> = b.limit_cases.iter().filter(|c| c.criterion.starts_with("ckpi")).collect();
            assert_eq!(other.limit_cases.len(), ckpi_cases.len());
            for (o, c) in other.limit_cases.iter().zip(&ckpi_cases) {
                assert_eq!((o.figure, limits(o)), (c.figure, limits(c)));
            }
            let lock = |c: &Outcome<CopingReport>| -> Vec<(f64, bool)> {
                c.ok().unwrap().events.iter().map(|e| (e.outcome.lock_angle, e.outcome.pass)).collect()
            };
            assert_eq!(lock(other.coping.as_ref().unwrap()), lock(&b.coping));

            let said = |what: &str| other.differences.iter().any(|d| d.starts_with(what));
            let peak = a.lock_analysis.ok().unwrap().peak_angles != la.peak_angles;
            assert_eq!(said("Fig. 10"), peak, "{:?}", other.differences);
            let fig8 = a.limit_cases.iter().find(|c| c.figure == 8).unwrap();
            for (k, (x, y)) in limits(fig8).iter().zip(limits(ckpi_cases[0])).enumerate() {
                let moved = (x.min - y.min).abs() > 0.05f64.to_radians() || (x.max - y.max).abs() > 0.05f64.to_radians();
                assert_eq!(said(&format!("Fig. 8: J{} limits", k + 1)), moved, "{:?}", other.differences);
            }
            let locks_differ = lock(&a.coping).iter().zip(lock(&b.coping)).any(|(x, y)| (x.0 - y.0).abs() > 0.05f64.to_radians());
            assert_eq!(said("Fig. 9: J") && other.differences.iter().any(|d| d.contains("locks at")), locks_differ);
        }
    }
}
