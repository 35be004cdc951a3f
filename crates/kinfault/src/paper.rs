//! The reproduction of the paper's Section IV as one study ([`run`]): the four volume cases
//! of artificial limits (Figs. 4–7), the CKPI case (Fig. 8), the coping scenario (Fig. 9) and
//! the J4 lock-angle analysis (Fig. 10). The result is plain data ([`PaperResults`]) with
//! every angle in degrees; [`crate::report`] turns it into files.
//!
//! A case that cannot be solved (a threshold no lock angle meets on another arm, say) is
//! recorded with its error and the study goes on: one failed case must not hide the others.

use crate::ckpi::{CostTransform, CKPI_SUB_INDICES};
use crate::error::{Error, Result};
use crate::limits::{artificial_limits, Criterion, LimitsOptions, LimitsResult, Method, Mode};
use crate::model::{JointRange, Model};
use crate::planning::{tolerance_map, SweepSettings, ToleranceMap, ToleranceOptions};
use crate::sampling::JointSamples;
use crate::strategy::{cope_from, CopingOptions, CopingStep, FailureEvent, Scenario};
use crate::sweep::{Invariance, SweepCache};
use crate::workspace::{evaluate, EvalOptions, WorkspaceResult};
use serde::Serialize;
use std::time::Instant;

/// Settings of the study. Angles in radians.
#[derive(Clone, Debug)]
pub struct PaperOptions {
    pub samples: usize,
    pub seed: u64,
    /// Δq of the volume cases.
    pub step: f64,
    /// Δq of the CKPI case, the coping scenario and the J4 analysis (the paper's 3°).
    pub ckpi_step: f64,
    /// ν.
    pub tolerance: f64,
    pub max_iterations: usize,
    pub transform: CostTransform,
    pub eval: EvalOptions,
    /// Where the free-swinging joint of the scenario stopped (the paper does not say).
    pub free_swing_stop: f64,
    /// Depth of the failure-tolerance map of the scenario's criterion (0: no map).
    pub tolerance_depth: usize,
    /// Recorded only: whether these are the `--quick` settings.
    pub quick: bool,
}

impl PaperOptions {
    /// The paper's settings: N = 200,000, Δq = 1° (3° for the CKPI), ν = 1°.
    pub fn paper() -> Self {
        PaperOptions {
            samples: 200_000,
            seed: 1,
            step: 1f64.to_radians(),
            ckpi_step: 3f64.to_radians(),
            tolerance: 1f64.to_radians(),
            max_iterations: 10,
            transform: CostTransform::Reciprocal,
            eval: EvalOptions::default(),
            free_swing_stop: 30f64.to_radians(),
            tolerance_depth: 2,
            quick: false,
        }
    }

    /// The same pipeline at small settings (N = 20,000, Δq = 5°, CKPI Δq = 3°). Limits move in
    /// steps of Δq, so ν = Δq: a smaller ν could only be met by a limit that does not move.
    pub fn quick() -> Self {
        let step = 5f64.to_radians();
        PaperOptions { samples: 20_000, step, tolerance: step, quick: true, ..Self::paper() }
    }
}

/// The four volume cases and the CKPI case of §IV, in figure order.
pub const LIMIT_CASES: [(u32, &str, &str); 5] = [
    (4, "volume-ratio:0.4", "release"),
    (5, "volume:1500", "release"),
    (6, "volume-ratio:0.4", "maintain"),
    (7, "volume:1500", "maintain"),
    (8, "ckpi:0.006", "release"),
];

/// What the paper reports for its arm (SPEC, `shared/models/README.md`), in degrees per joint.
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
    pub j2_lock_angle_deg: f64,
    pub j2_ckpi: f64,
    pub j2_ckpi_without_limits: f64,
    pub j6_lock_angle_deg: [f64; 2],
    pub j6_ckpi: f64,
    pub threshold: f64,
    pub j4_peak_ckpi: f64,
    pub j4_peak_angle_deg: [f64; 2],
}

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
    pub error: Option<String>,
    pub result: Option<T>,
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

    pub fn ok(&self) -> Option<&T> {
        self.result.as_ref()
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct Settings {
    pub model: String,
    pub samples: usize,
    pub seed: u64,
    pub step_deg: f64,
    pub ckpi_step_deg: f64,
    pub tolerance_deg: f64,
    pub max_iterations: usize,
    pub cost_transform: CostTransform,
    pub condition_cap: f64,
    pub tau_full: f64,
    pub tau_partial: f64,
    pub free_swing_stop_deg: f64,
    pub quick: bool,
    pub threads: usize,
    pub kinfault_version: &'static str,
}

#[derive(Clone, Debug, Serialize)]
pub struct JointSummary {
    pub number: usize,
    pub name: String,
    pub axis: [f64; 3],
    pub origin_xyz: [f64; 3],
    pub limits_deg: [f64; 2],
}

#[derive(Clone, Debug, Serialize)]
pub struct ModelSummary {
    pub name: String,
    pub dof: usize,
    pub joints: Vec<JointSummary>,
    pub tool_xyz: [f64; 3],
}

/// One joint's curve and limit in a limits case.
#[derive(Clone, Debug, Serialize)]
pub struct JointCurve {
    pub joint: usize,
    pub name: String,
    pub limits_deg: [f64; 2],
    pub full_range: bool,
    pub runs_deg: Vec<[f64; 2]>,
    pub threshold: f64,
    pub angles_deg: Vec<f64>,
    pub values: Vec<f64>,
    pub invariance: Invariance,
    /// What the paper reports for this joint, when the model is its arm.
    pub paper_limits_deg: Option<[f64; 2]>,
}

#[derive(Clone, Debug, Serialize)]
pub struct LimitsCaseResult {
    pub method: Method,
    pub iterations: usize,
    pub converged: Option<bool>,
    pub joints: Vec<JointCurve>,
    /// Limits after every pass, degrees.
    pub history_deg: Vec<Vec<[f64; 2]>>,
}

#[derive(Clone, Debug, Serialize)]
pub struct LimitsCase {
    pub figure: u32,
    pub criterion: String,
    pub mode: Mode,
    pub step_deg: f64,
    pub outcome: Outcome<LimitsCaseResult>,
}

/// One step of the coping timeline.
#[derive(Clone, Debug, Serialize)]
pub struct CopingEvent {
    /// `locked` or `free-swinging`.
    pub kind: &'static str,
    pub joint: usize,
    /// The given lock angle, or the free-swinging joint's stop angle.
    pub event_angle_deg: f64,
    pub lock_angle_deg: f64,
    pub value: f64,
    pub threshold: f64,
    pub pass: bool,
    pub moving_joints: usize,
    pub artificial_limits: bool,
    pub limits_deg: Vec<(usize, [f64; 2])>,
    pub worst_within_limits: Option<f64>,
    /// The counterfactual: the worst value over the whole physical range, and where.
    pub worst_without_limits: Option<f64>,
    pub worst_without_limits_angle_deg: Option<f64>,
    pub warnings: Vec<String>,
    pub angles_deg: Vec<f64>,
    pub values: Vec<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct CopingSummary {
    pub criterion: String,
    pub mode: Mode,
    pub initial_limits_deg: Vec<(usize, [f64; 2])>,
    pub events: Vec<CopingEvent>,
}

/// Every sub-index and the CKPI against one joint's lock angle (Fig. 10).
#[derive(Clone, Debug, Serialize)]
pub struct LockAnalysis {
    pub joint: usize,
    pub angles_deg: Vec<f64>,
    /// Sub-index names, in the column order of `sub_indices`.
    pub names: Vec<&'static str>,
    pub symbols: Vec<&'static str>,
    pub sub_indices: Vec<[f64; 6]>,
    pub weights: [f64; 6],
    pub ckpi: Vec<f64>,
    pub normalized: Vec<f64>,
    pub peak_ckpi: f64,
    pub peak_angles_deg: Vec<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct PaperResults {
    pub settings: Settings,
    pub model: ModelSummary,
    /// The healthy arm over its physical limits, every index.
    pub normal: WorkspaceResult,
    pub limit_cases: Vec<LimitsCase>,
    pub coping: Outcome<CopingSummary>,
    pub lock_analysis: Outcome<LockAnalysis>,
    /// The failure-tolerance map of the scenario's criterion (absent when not asked for).
    pub tolerance: Option<Outcome<ToleranceMap>>,
    /// Present when the model is the paper's arm (`ssrms-5m`).
    pub paper: Option<PaperCopingFigures>,
    pub total_seconds: f64,
}

fn deg(r: &JointRange) -> [f64; 2] {
    r.degrees()
}

fn summary(model: &Model) -> ModelSummary {
    let xyz = |v: &nalgebra::Vector3<f64>| [v.x, v.y, v.z];
    ModelSummary {
        name: model.name.clone(),
        dof: model.dof(),
        joints: model
            .joints
            .iter()
            .map(|j| JointSummary {
                number: j.number,
                name: j.name.clone(),
                axis: xyz(&j.axis),
                origin_xyz: xyz(&j.origin.translation.vector),
                limits_deg: deg(&j.limits),
            })
            .collect(),
        tool_xyz: xyz(&model.tool.translation.vector),
    }
}

/// Is this the paper's arm? Its reference figures are shown only then.
fn is_paper_arm(model: &Model) -> bool {
    model.name == "ssrms-5m" && model.dof() == 7
}

fn limits_case(model: &Model, figure: u32, r: &LimitsResult) -> LimitsCaseResult {
    let paper = if is_paper_arm(model) { paper_limits(figure) } else { None };
    LimitsCaseResult {
        method: r.method,
        iterations: r.iterations,
        converged: r.converged,
        joints: r
            .joints
            .iter()
            .map(|j| JointCurve {
                joint: j.joint,
                name: j.name.clone(),
                limits_deg: deg(&j.limits),
                full_range: j.full_range,
                runs_deg: j.runs.iter().map(|r| [r[0].to_degrees(), r[1].to_degrees()]).collect(),
                threshold: j.threshold,
                angles_deg: j.angles.iter().map(|a| a.to_degrees()).collect(),
                values: j.values.clone(),
                invariance: j.invariance,
                paper_limits_deg: paper.map(|p| p[j.joint - 1]),
            })
            .collect(),
        history_deg: r.history.iter().map(|h| h.iter().map(deg).collect()).collect(),
    }
}

fn limits_options(o: &PaperOptions, criterion: Criterion, mode: Mode, step: f64) -> LimitsOptions {
    LimitsOptions {
        criterion,
        mode,
        method: Method::Auto,
        step,
        tolerance: o.tolerance,
        max_iterations: o.max_iterations,
        transform: o.transform,
        eval: o.eval.clone(),
    }
}

fn coping_event(step: &CopingStep) -> CopingEvent {
    let ev = step.event.expect("events have an event");
    let (kind, event_angle) = match ev {
        FailureEvent::Locked { angle, .. } => ("locked", angle),
        FailureEvent::FreeSwinging { stop, .. } => ("free-swinging", stop),
    };
    let (angles, values) = step.curve.clone().unwrap_or_default();
    let worst_at = step.worst_without_limits.and_then(|w| values.iter().position(|&v| v == w).map(|j| angles[j].to_degrees()));
    CopingEvent {
        kind,
        joint: ev.joint(),
        event_angle_deg: event_angle.to_degrees(),
        lock_angle_deg: step.lock_angle.unwrap_or(event_angle).to_degrees(),
        value: step.value.unwrap_or(f64::NAN),
        threshold: step.threshold.unwrap_or(f64::NAN),
        pass: step.pass.unwrap_or(false),
        moving_joints: step.moving_joints,
        artificial_limits: step.artificial,
        limits_deg: step.limits.iter().map(|s| (s.joint, deg(&s.limits))).collect(),
        worst_within_limits: step.worst_within_limits,
        worst_without_limits: step.worst_without_limits,
        worst_without_limits_angle_deg: worst_at,
        warnings: step.warnings.clone(),
        angles_deg: angles.iter().map(|a| a.to_degrees()).collect(),
        values,
    }
}

/// Runs the whole study on `model`. `progress` is told the phase and the current step.
pub fn run(model: &Model, o: &PaperOptions, progress: &(dyn Fn(&str, &str) + Sync)) -> Result<PaperResults> {
    let t0 = Instant::now();
    if model.dof() < 7 {
        return Err(Error::invalid(
            "paper",
            "model",
            &model.name,
            format!("the study needs a redundant arm (at least 7 moving joints); this one has {}", model.dof()),
        ));
    }
    let samples = JointSamples::new(model.chain_len, o.samples, o.seed);
    // Phases share sweeps: Fig. 8's serve the coping scenario, Fig. 10 and the map's first level.
    let cache = SweepCache::new();
    progress("normal arm", "all indices");
    let normal = evaluate(model, &samples, &o.eval);

    let mut limit_cases = Vec::new();
    let mut ckpi_limits: Option<LimitsResult> = None;
    for (figure, spec, mode) in LIMIT_CASES {
        let criterion = Criterion::parse(spec)?;
        let mode = Mode::parse(mode)?;
        let step = if matches!(criterion.measure, crate::limits::Measure::Ckpi) { o.ckpi_step } else { o.step };
        let lo = limits_options(o, criterion, mode, step);
        let phase = format!("Fig. {figure}: {spec}, {mode:?}").to_lowercase();
        let start = Instant::now();
        let r = artificial_limits(model, &samples, &lo, &cache, &|s: &str| progress(&phase, s));
        if figure == 8 {
            ckpi_limits = r.as_ref().ok().cloned();
        }
        let outcome = Outcome::from(r.map(|r| limits_case(model, figure, &r)), start);
        limit_cases.push(LimitsCase { figure, criterion: criterion.to_string(), mode, step_deg: step.to_degrees(), outcome });
    }

    // The coping scenario (§IV.B): J2 locks at its worst angle inside the CKPI limits, then J6
    // fails free-swinging.
    let start = Instant::now();
    let coping = (|| {
        let case = ckpi_limits.as_ref().ok_or_else(|| {
            Error::Unreachable("the coping scenario needs the artificial limits of the CKPI case, which could not be solved".into())
        })?;
        let criterion = Criterion::parse("ckpi:0.006")?;
        let j2 = case.joints.iter().find(|j| j.joint == 2).expect("the CKPI case sweeps J2");
        let angle = j2.angles[criterion.worst_inside(&j2.angles, &j2.values, j2.limits).expect("J2's limits hold a lock angle")];
        let scenario = Scenario {
            criterion,
            mode: Mode::Release,
            step: o.ckpi_step,
            tolerance: o.tolerance,
            max_iterations: o.max_iterations,
            tie_tolerance: crate::freeswing::TIE_TOLERANCE,
            events: vec![FailureEvent::Locked { joint: 2, angle }, FailureEvent::FreeSwinging { joint: 6, stop: o.free_swing_stop }],
        };
        let co = CopingOptions { eval: o.eval.clone(), transform: o.transform };
        let report =
            cope_from(model, &scenario, &samples, &co, ckpi_limits.clone(), &cache, &|s: &str| progress("Fig. 9: coping scenario", s))?;
        Ok(CopingSummary {
            criterion: criterion.to_string(),
            mode: scenario.mode,
            initial_limits_deg: report.initial.limits.iter().map(|s| (s.joint, deg(&s.limits))).collect(),
            events: report.events.iter().map(coping_event).collect(),
        })
    })();
    let coping = Outcome::from(coping, start);

    // Fig. 10: every sub-index and the CKPI against J4's lock angle, the others at their
    // physical limits.
    let start = Instant::now();
    progress("Fig. 10: J4 lock analysis", "sweep");
    let analysis = (|| {
        let j4 = &model.joints[model.check_moving(4, "paper")?];
        // Every sub-index, as the CKPI of Fig. 8 needs: the cache serves Fig. 8's sweep of J4.
        let all = Criterion::CKPI.eval_options(&o.eval);
        let sw = cache.sweep(model, &model.physical_limits(), 4, j4.limits, o.ckpi_step, &samples, &all)?;
        let c = sw.ckpi(o.transform);
        let peak = c.ci.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let peak_angles = sw.angles.iter().zip(&c.ci).filter(|(_, v)| **v >= peak * (1.0 - 1e-9)).map(|(a, _)| a.to_degrees()).collect();
        Ok(LockAnalysis {
            joint: 4,
            angles_deg: sw.angles.iter().map(|a| a.to_degrees()).collect(),
            names: CKPI_SUB_INDICES.iter().map(|s| s.field()).collect(),
            symbols: CKPI_SUB_INDICES.iter().map(|s| s.symbol()).collect(),
            sub_indices: sw.sub_index_table(),
            weights: c.weights,
            ckpi: c.ci,
            normalized: c.normalized,
            peak_ckpi: peak,
            peak_angles_deg: peak_angles,
        })
    })();
    let lock_analysis = Outcome::from(analysis, start);

    // Beyond the paper: every single and double failure under the scenario's criterion.
    let tolerance = (o.tolerance_depth > 0).then(|| {
        let start = Instant::now();
        let map = (|| {
            let to = ToleranceOptions {
                criterion: Criterion::parse("ckpi:0.006")?,
                mode: Mode::Release,
                depth: o.tolerance_depth,
                tolerance: o.tolerance,
                max_iterations: o.max_iterations,
                tie_tolerance: crate::freeswing::TIE_TOLERANCE,
            };
            let s = SweepSettings { samples: &samples, step: o.ckpi_step, eval: o.eval.clone(), transform: o.transform };
            tolerance_map(model, &to, &s, &cache, &|st: &str| progress("failure-tolerance map", st))
        })();
        Outcome::from(map, start)
    });

    Ok(PaperResults {
        settings: Settings {
            model: model.name.clone(),
            samples: o.samples,
            seed: o.seed,
            step_deg: o.step.to_degrees(),
            ckpi_step_deg: o.ckpi_step.to_degrees(),
            tolerance_deg: o.tolerance.to_degrees(),
            max_iterations: o.max_iterations,
            cost_transform: o.transform,
            condition_cap: o.eval.condition_cap,
            tau_full: o.eval.tau_full,
            tau_partial: o.eval.tau_partial,
            free_swing_stop_deg: o.free_swing_stop.to_degrees(),
            quick: o.quick,
            threads: rayon::current_num_threads(),
            kinfault_version: env!("CARGO_PKG_VERSION"),
        },
        model: summary(model),
        normal,
        limit_cases,
        coping,
        lock_analysis,
        tolerance,
        paper: is_paper_arm(model).then_some(PAPER_COPING),
        total_seconds: t0.elapsed().as_secs_f64(),
    })
}
