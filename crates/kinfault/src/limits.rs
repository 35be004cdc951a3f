//! The prevention strategy: artificial joint limits (paper §III.A, eqs. 21–28, SPEC §4).
//!
//! One *pass* (the paper's Steps 1–4, its "analytical method"): for every healthy joint c,
//! sweep q_c over its physical range with the other joints at their physical limits (release
//! mode) or at the current artificial limits (maintain mode); the admissible lock angles meet
//! the criterion, and c's new limit is the widest contiguous run of them (eq. 27).
//!
//! The paper calls the repetition of passes a "Newton–Raphson method"; it is a fixed-point
//! iteration: each pass uses the previous pass's limits, until no limit moves by more than ν
//! (eq. 28), at least two passes, at most K_max. A single pass is exact only in release mode
//! with a constant criterion (the paper's Table 3); `Method::Auto` follows that rule.

use crate::ckpi::{CostTransform, SubIndex};
use crate::error::{Error, Result};
use crate::model::{JointRange, Model};
use crate::sampling::JointSamples;
use crate::sweep::{Invariance, Sweep, SweepCache};
use crate::workspace::{EvalOptions, Evaluator};
use serde::Serialize;
use std::f64::consts::TAU;

/// What a criterion measures.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Measure {
    Index(SubIndex),
    /// CI_j of the sweep (eq. 16).
    Ckpi,
}

/// A constant threshold, or a ratio to the normal arm under the current artificial limits.
/// For the CKPI, which is relative by construction, the ratio is to the sweep average: it
/// applies to the normalised CKPI m·CI_j.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Threshold {
    Constant(f64),
    Ratio(f64),
}

/// A task requirement such as `volume:1500`, `volume-ratio:0.4` or `ckpi:0.006`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Criterion {
    pub measure: Measure,
    /// Optional only where a command just maximises (`freeswing`).
    pub threshold: Option<Threshold>,
}

impl Criterion {
    /// The CKPI without a threshold: what a sweep needs to compute every sub-index.
    pub const CKPI: Criterion = Criterion { measure: Measure::Ckpi, threshold: None };

    /// Parses `MEASURE[:VALUE]` or `MEASURE-ratio:VALUE`; MEASURE is `volume`, `ckpi` or a
    /// sub-index name (`full-orientation-volume`, `condition_number_mean`, …).
    pub fn parse(spec: &str) -> Result<Criterion> {
        let bad = |why: String| Error::invalid("criterion", "value", format!("`{spec}`"), why);
        let (name, value) = match spec.split_once(':') {
            Some((n, v)) => {
                let x: f64 = v.trim().parse().map_err(|_| bad("the threshold must be a number".into()))?;
                if !x.is_finite() {
                    return Err(bad("the threshold must be finite".into()));
                }
                (n.trim(), Some(x))
            }
            None => (spec.trim(), None),
        };
        let (base, ratio) = match name.strip_suffix("-ratio").or_else(|| name.strip_suffix("_ratio")) {
            Some(b) => (b, true),
            None => (name, false),
        };
        let measure = if base == "ckpi" {
            Measure::Ckpi
        } else {
            Measure::Index(SubIndex::parse(base).ok_or_else(|| {
                bad(format!(
                    "unknown measure `{base}` (use volume, ckpi or one of: {})",
                    crate::ckpi::ALL_SUB_INDICES.iter().map(|s| s.field()).collect::<Vec<_>>().join(", ")
                ))
            })?)
        };
        let threshold = match (value, ratio) {
            (None, true) => return Err(bad("a ratio criterion needs a value, e.g. volume-ratio:0.4".into())),
            (None, false) => None,
            (Some(x), true) => {
                if x <= 0.0 {
                    return Err(bad("a ratio must be positive".into()));
                }
                Some(Threshold::Ratio(x))
            }
            (Some(x), false) => Some(Threshold::Constant(x)),
        };
        Ok(Criterion { measure, threshold })
    }

    /// Larger is better, except for the cost-type sub-indices.
    pub fn is_cost(&self) -> bool {
        matches!(self.measure, Measure::Index(s) if s.is_cost())
    }

    /// Does `value` meet `threshold`?
    pub fn satisfied(&self, value: f64, threshold: f64) -> bool {
        if self.is_cost() {
            value <= threshold
        } else {
            value >= threshold
        }
    }

    /// Is `a` better than `b`?
    pub fn better(&self, a: f64, b: f64) -> bool {
        if self.is_cost() {
            a < b
        } else {
            a > b
        }
    }

    /// Where a joint locking inside `range` hurts most (the paper's "even if J2 locks at
    /// −15°"): the index of the worst of `values` over the `angles` inside `range`, the first
    /// of equal ones; `None` when no angle lies inside.
    pub fn worst_inside(&self, angles: &[f64], values: &[f64], range: JointRange) -> Option<usize> {
        (0..angles.len()).filter(|&j| range.contains(angles[j])).fold(None, |w, j| match w {
            Some(b) if !self.better(values[b], values[j]) => Some(b),
            _ => Some(j),
        })
    }

    /// Estimator options that compute what this criterion needs, on top of `base`.
    pub fn eval_options(&self, base: &EvalOptions) -> EvalOptions {
        let (indices, orientation) = match self.measure {
            Measure::Ckpi => (true, true),
            Measure::Index(s) => s.needs(),
        };
        EvalOptions { indices, orientation, ..base.clone() }
    }

    /// The criterion's value at every angle of a sweep (raw CI_j for a constant CKPI
    /// threshold, m·CI_j for a ratio).
    pub fn sweep_values(&self, sweep: &Sweep, transform: CostTransform) -> Vec<f64> {
        match self.measure {
            Measure::Index(s) => sweep.results.iter().map(|r| s.value(r)).collect(),
            Measure::Ckpi => {
                let c = sweep.ckpi(transform);
                if matches!(self.threshold, Some(Threshold::Ratio(_))) {
                    c.normalized
                } else {
                    c.ci
                }
            }
        }
    }

    pub fn is_ratio(&self) -> bool {
        matches!(self.threshold, Some(Threshold::Ratio(_)))
    }

    /// The threshold in the units of [`Criterion::sweep_values`], given the reference value of
    /// the normal arm (used by index ratios only).
    pub fn threshold_value(&self, reference: impl FnOnce() -> f64) -> Option<f64> {
        match (self.threshold?, self.measure) {
            (Threshold::Constant(x), _) => Some(x),
            (Threshold::Ratio(r), Measure::Ckpi) => Some(r),
            (Threshold::Ratio(r), Measure::Index(_)) => Some(r * reference()),
        }
    }
}

impl std::fmt::Display for Criterion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let name = match self.measure {
            Measure::Ckpi => "ckpi".to_string(),
            Measure::Index(SubIndex::ReachableVolume) => "volume".to_string(),
            Measure::Index(s) => s.field().replace('_', "-"),
        };
        match self.threshold {
            None => write!(f, "{name}"),
            Some(Threshold::Constant(x)) => write!(f, "{name}:{x}"),
            Some(Threshold::Ratio(x)) => write!(f, "{name}-ratio:{x}"),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// After a lock, healthy joints return to their physical limits.
    Release,
    /// After a lock, healthy joints keep their artificial limits.
    Maintain,
}

impl Mode {
    pub fn parse(s: &str) -> Result<Mode> {
        match s {
            "release" => Ok(Mode::Release),
            "maintain" => Ok(Mode::Maintain),
            _ => Err(Error::invalid("mode", "value", format!("`{s}`"), "expected `release` or `maintain`")),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    Auto,
    SinglePass,
    Iterative,
}

impl Method {
    pub fn parse(s: &str) -> Result<Method> {
        match s {
            "auto" => Ok(Method::Auto),
            "single-pass" => Ok(Method::SinglePass),
            "iterative" => Ok(Method::Iterative),
            _ => Err(Error::invalid("--method", "value", format!("`{s}`"), "expected auto, single-pass or iterative")),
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
}

/// Settings of the prevention strategy.
#[derive(Clone, Debug)]
pub struct LimitsOptions {
    pub criterion: Criterion,
    pub mode: Mode,
    pub method: Method,
    /// Δq, radians.
    pub step: f64,
    /// ν, radians.
    pub tolerance: f64,
    /// K_max.
    pub max_iterations: usize,
    pub transform: CostTransform,
    pub eval: EvalOptions,
}

/// One joint's outcome of the last pass.
#[derive(Clone, Debug, Serialize)]
pub struct JointLimits {
    pub joint: usize,
    pub name: String,
    pub limits: JointRange,
    pub full_range: bool,
    /// Every admissible run found, as [first, last] angle (radians).
    pub runs: Vec<[f64; 2]>,
    /// The threshold the joint's sweep was judged against.
    pub threshold: f64,
    pub angles: Vec<f64>,
    pub values: Vec<f64>,
    pub invariance: Invariance,
}

/// Outcome of the prevention strategy.
#[derive(Clone, Debug, Serialize)]
pub struct LimitsResult {
    pub method: Method,
    /// `None` for a single pass (nothing to converge).
    pub converged: Option<bool>,
    pub iterations: usize,
    /// Limits per moving joint of the model.
    pub limits: Vec<JointRange>,
    pub joints: Vec<JointLimits>,
    /// Limits after every pass.
    pub history: Vec<Vec<JointRange>>,
    /// Reference value of the normal arm per pass (index ratios only).
    pub reference: Vec<f64>,
}

/// Admissible runs of a sweep: `(first index, length)`; circular when `wrap`.
pub fn admissible_runs(ok: &[bool], wrap: bool) -> Vec<(usize, usize)> {
    let m = ok.len();
    if m == 0 {
        return vec![];
    }
    if ok.iter().all(|&b| b) {
        return vec![(0, m)];
    }
    let mut runs = Vec::new();
    let mut j = 0;
    while j < m {
        if ok[j] {
            let start = j;
            while j < m && ok[j] {
                j += 1;
            }
            runs.push((start, j - start));
        } else {
            j += 1;
        }
    }
    if wrap && runs.len() > 1 && ok[0] && ok[m - 1] {
        let first = runs.remove(0);
        let last = runs.last_mut().unwrap();
        last.1 += first.1;
    }
    runs
}

/// The angle interval of a run (unwrapped past the end for a circular run).
fn run_interval(angles: &[f64], run: (usize, usize), step: f64) -> [f64; 2] {
    let m = angles.len();
    let (s, len) = run;
    let end = s + len - 1;
    let last = if end < m { angles[end] } else { angles[end - m] + (m as f64) * step };
    [angles[s], last]
}

/// Chooses the widest run; ties go to the run containing 0, else the one nearest the middle
/// of the physical range.
fn widest_run(runs: &[[f64; 2]], physical: JointRange) -> Option<[f64; 2]> {
    let mid = 0.5 * (physical.min + physical.max);
    let contains_zero = |r: &[f64; 2]| (r[0] - 1e-9..=r[1] + 1e-9).contains(&0.0) || (r[0] - TAU - 1e-9..=r[1] - TAU + 1e-9).contains(&0.0);
    let key = |r: &[f64; 2]| (r[1] - r[0], contains_zero(r), -((0.5 * (r[0] + r[1]) - mid).abs()));
    runs.iter().copied().fold(None, |best: Option<[f64; 2]>, r| match best {
        None => Some(r),
        Some(b) => {
            let (kr, kb) = (key(&r), key(&b));
            let wider = kr.0 > kb.0 + 1e-9;
            let same = (kr.0 - kb.0).abs() <= 1e-9;
            if wider || (same && (kr.1, kr.2) > (kb.1, kb.2)) {
                Some(r)
            } else {
                Some(b)
            }
        }
    })
}

/// Reference value of `measure` for the normal arm (`model` as it is) over `ranges`.
pub fn reference_value(model: &Model, ranges: &[JointRange], samples: &JointSamples, criterion: &Criterion, eval: &EvalOptions) -> f64 {
    match criterion.measure {
        Measure::Index(s) => s.value(&Evaluator::new().evaluate(model, ranges, samples, &criterion.eval_options(eval))),
        Measure::Ckpi => 1.0,
    }
}

/// Solves the artificial limits of every moving joint of `model` (paper Steps 1–5).
/// Sweeps come from `cache`. `progress` is told about every joint sweep.
pub fn artificial_limits(
    model: &Model,
    samples: &JointSamples,
    opts: &LimitsOptions,
    cache: &SweepCache,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<LimitsResult> {
    if opts.criterion.threshold.is_none() {
        return Err(Error::invalid("criterion", "threshold", opts.criterion, "artificial limits need a threshold, e.g. volume:1500"));
    }
    let method = opts.method.resolve(opts.mode, &opts.criterion);
    let eval = opts.criterion.eval_options(&opts.eval);
    let physical = model.physical_limits();
    let mut limits = physical.clone();
    let mut history = Vec::new();
    let mut reference = Vec::new();
    let max_passes = if method == Method::SinglePass { 1 } else { opts.max_iterations.max(2) };
    let mut joints_out = Vec::new();
    for pass in 1..=max_passes {
        let previous = limits.clone();
        let ref_value =
            if opts.criterion.is_ratio() { reference_value(model, &previous, samples, &opts.criterion, &opts.eval) } else { f64::NAN };
        reference.push(ref_value);
        let threshold = opts.criterion.threshold_value(|| ref_value).expect("checked above");
        joints_out.clear();
        for (i, joint) in model.joints.iter().enumerate() {
            progress(&format!("pass {pass}: J{}", joint.number));
            let others = match opts.mode {
                Mode::Release => &physical,
                Mode::Maintain => &previous,
            };
            // Release-mode sweeps do not depend on the limits: the cache serves passes 2, 3, ….
            let sw = cache.sweep(model, others, joint.number, joint.limits, opts.step, samples, &eval)?;
            let values = opts.criterion.sweep_values(&sw, opts.transform);
            let ok: Vec<bool> = values.iter().map(|&v| opts.criterion.satisfied(v, threshold)).collect();
            let wrap = (joint.limits.width() - TAU).abs() < 1e-9;
            let runs: Vec<[f64; 2]> = admissible_runs(&ok, wrap).into_iter().map(|r| run_interval(&sw.angles, r, opts.step)).collect();
            let full_range = ok.iter().all(|&b| b);
            let chosen = if full_range {
                joint.limits
            } else {
                match widest_run(&runs, joint.limits) {
                    Some(r) => JointRange::new(r[0], r[1]),
                    None => {
                        let (bj, bv) =
                            values
                                .iter()
                                .enumerate()
                                .fold((0, values[0]), |(bj, bv), (j, &v)| if opts.criterion.better(v, bv) { (j, v) } else { (bj, bv) });
                        return Err(Error::Unreachable(format!(
                            "joint {} ({}): no lock angle meets {} (threshold {:.6}); the best value is {:.6} at {:.1}°; suggested threshold: {} {:.6}",
                            joint.number,
                            joint.name,
                            opts.criterion,
                            threshold,
                            bv,
                            sw.angles[bj].to_degrees(),
                            if opts.criterion.is_cost() { "at least" } else { "at most" },
                            bv
                        )));
                    }
                }
            };
            limits[i] = chosen;
            joints_out.push(JointLimits {
                joint: joint.number,
                name: joint.name.clone(),
                limits: chosen,
                full_range,
                runs,
                threshold,
                angles: sw.angles.clone(),
                values,
                invariance: sw.invariance,
            });
        }
        history.push(limits.clone());
        if method == Method::SinglePass {
            return Ok(LimitsResult { method, converged: None, iterations: 1, limits, joints: joints_out, history, reference });
        }
        let moved = limits.iter().zip(&previous).map(|(a, b)| (a.min - b.min).abs().max((a.max - b.max).abs())).fold(0.0f64, f64::max);
        if pass >= 2 && moved <= opts.tolerance + 1e-9 {
            return Ok(LimitsResult { method, converged: Some(true), iterations: pass, limits, joints: joints_out, history, reference });
        }
    }
    let text: Vec<String> = history
        .iter()
        .enumerate()
        .map(|(k, l)| {
            format!(
                "pass {}: {}",
                k + 1,
                l.iter()
                    .zip(&model.joints)
                    .map(|(r, j)| format!("J{} [{:.0}, {:.0}]", j.number, r.degrees()[0], r.degrees()[1]))
                    .collect::<Vec<_>>()
                    .join(" ")
            )
        })
        .collect();
    Err(Error::NotConverged(format!(
        "the artificial limits for {} did not settle within ν = {:.3}° after {} passes; revise the threshold. History: {}",
        opts.criterion,
        opts.tolerance.to_degrees(),
        max_passes,
        text.join("; ")
    )))
}
