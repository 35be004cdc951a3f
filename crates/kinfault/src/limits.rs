//! The prevention strategy: artificial joint limits (paper §III.A, eqs. 21–28, docs/DEFINITIONS.md §11).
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

use crate::criterion::Criterion;
use crate::error::{Error, Result};
use crate::model::{JointNumber, JointRange, Model};
use crate::settings::{Method, Mode, PreventionSettings, Settings, Task};
use crate::singular::{SingularBand, Singularities};
use crate::sweep::Invariance;
use crate::units::{deg, deg_vec, history_deg, intervals_deg, range_deg, ranges_deg};
use serde::Serialize;
use std::f64::consts::TAU;

/// Limits as a reader sets them: the whole range, an interval, or, for a run that wraps
/// around ±180° (a run the library splits in two inside the physical range), the angles it
/// leaves out. Every front end writes limits through it, each with its own number format.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LimitText {
    /// The physical range.
    Full,
    /// [lo, hi], degrees.
    Interval(f64, f64),
    /// Every angle but those of (a, b), degrees.
    AllBut(f64, f64),
}

impl LimitText {
    /// The text of limits `[lo, hi]` (degrees; a wrapping run is unwrapped past ±180°, so
    /// `hi > 180` or `lo < -180`).
    pub fn of([lo, hi]: [f64; 2], full: bool, wraps: bool) -> Self {
        if full {
            LimitText::Full
        } else if wraps {
            let (a, b) = if hi > 180.0 { (hi - 360.0, lo) } else { (hi, lo + 360.0) };
            LimitText::AllBut(a, b)
        } else {
            LimitText::Interval(lo, hi)
        }
    }

    /// Written with `num` for each angle: "full", "[lo, hi]" (or "±hi" with `symmetric` when
    /// lo = −hi) and "all but (a, b)".
    pub fn write(self, num: impl Fn(f64) -> String, symmetric: bool) -> String {
        match self {
            LimitText::Full => "full".into(),
            LimitText::Interval(lo, hi) if symmetric && (lo + hi).abs() < 1e-9 => format!("±{}", num(hi)),
            LimitText::Interval(lo, hi) => format!("[{}, {}]", num(lo), num(hi)),
            LimitText::AllBut(a, b) => format!("all but ({}, {})", num(a), num(b)),
        }
    }
}

/// One joint's outcome of the last pass.
#[derive(Clone, Debug, Serialize)]
pub struct JointLimits {
    /// Chain number.
    pub joint: JointNumber,
    /// Joint name.
    pub name: String,
    /// The artificial limit chosen.
    #[serde(rename = "limits_deg", serialize_with = "range_deg")]
    pub limits: JointRange,
    /// Every lock angle met the criterion: the joint keeps its physical range.
    pub full_range: bool,
    /// Every admissible run found, as [first, last] angle (radians; a run of a one-turn joint
    /// across ±180° is unwrapped past the physical range).
    #[serde(rename = "runs_deg", serialize_with = "intervals_deg")]
    pub runs: Vec<[f64; 2]>,
    /// The chosen limit as intervals inside the physical range: one, or two for a limit that
    /// wraps across ±180° (radians, ascending).
    #[serde(rename = "admissible_deg", serialize_with = "intervals_deg")]
    pub admissible: Vec<[f64; 2]>,
    /// The threshold the joint's sweep was judged against.
    pub threshold: f64,
    /// The sweep's lock angles, radians.
    #[serde(rename = "angles_deg", serialize_with = "deg_vec")]
    pub angles: Vec<f64>,
    /// The criterion's value at each angle.
    pub values: Vec<f64>,
    /// The jackknife standard error of each value (NaN, written null, where the sweep has no
    /// replicates of the criterion).
    pub standard_errors: Vec<f64>,
    /// Per angle: the value is within two standard errors of the threshold, so its verdict is
    /// not settled by this N.
    pub within_noise: Vec<bool>,
    /// The angles about each end of the limit whose verdict is within noise (docs/DEFINITIONS.md
    /// §11): the run of within-noise angles that holds the end or the first angle past it;
    /// none for an end the sweep settles.
    #[serde(rename = "ends_within_noise_deg", serialize_with = "intervals_deg")]
    pub ends_within_noise: Vec<[f64; 2]>,
    /// Why the sweep was evaluated at one angle, if it was.
    pub invariance: Invariance,
    /// Per angle of `angles`: in the band of a structural singularity (docs/DEFINITIONS.md §18).
    pub singular: Vec<bool>,
    /// The structural-singularity bands of the sweep.
    pub singular_bands: Vec<SingularBand>,
    /// When the chosen limit reaches into a band, or every lock angle is singular: what and where.
    pub singular_note: Option<String>,
    /// When the criterion uses W_OF and IK's W_OF is not resolved in K at some angles
    /// ([`crate::sweep::Sweep::describe_unresolved`]): which, and the limit with W_OF at its
    /// lower bound there.
    pub resolution_note: Option<String>,
    /// With W_OF at its lower bound, 0, at the angles where it is not resolved
    /// ([`crate::sweep::Sweep::with_unresolved_full_orientation_at_zero`]): the limit the pass
    /// would choose (`None`: no angle would meet the criterion, or no angle is unresolved).
    #[serde(rename = "lower_bound_limits_deg", serialize_with = "crate::units::option_range_deg")]
    pub lower_bound_limits: Option<JointRange>,
    /// The criterion's value at each angle with W_OF at 0 there (empty when no angle is
    /// unresolved or the criterion does not use W_OF).
    pub lower_bound_values: Vec<f64>,
    /// Whether that limit is the one chosen: `None` where the criterion does not use W_OF or
    /// W_OF is resolved at every angle; `false` means the limit rests on W_OF figures whose
    /// bias is not known.
    pub robust_to_unresolved_full_orientation: Option<bool>,
}

/// Outcome of the prevention strategy.
#[derive(Clone, Debug, Serialize)]
pub struct LimitsResult {
    /// The method that ran (`auto` resolved).
    pub method: Method,
    /// `None` for a single pass (nothing to converge).
    pub converged: Option<bool>,
    /// Passes run.
    pub iterations: usize,
    /// Limits per moving joint of the model.
    #[serde(rename = "limits_deg", serialize_with = "ranges_deg")]
    pub limits: Vec<JointRange>,
    /// Each joint's last pass.
    pub joints: Vec<JointLimits>,
    /// Limits after every pass.
    #[serde(rename = "history_deg", serialize_with = "history_deg")]
    pub history: Vec<Vec<JointRange>>,
    /// Reference value of the normal arm per pass (ratio criteria only; NaN, written null,
    /// otherwise).
    pub reference: Vec<f64>,
}

/// The artificial limit a sweep's `values` at `angles` give against `threshold` for a joint
/// of physical range `physical`: the admissible runs, whether every angle is admissible, and
/// the limit (the physical range when every angle is, the widest run otherwise; `None` when
/// no angle is admissible).
fn choose_limit(
    criterion: &Criterion,
    threshold: f64,
    angles: &[f64],
    values: &[f64],
    physical: JointRange,
) -> (Vec<[f64; 2]>, bool, Option<JointRange>) {
    let ok: Vec<bool> = values.iter().map(|&v| criterion.satisfied(v, threshold)).collect();
    let runs: Vec<[f64; 2]> = admissible_runs(&ok, physical.is_one_turn()).into_iter().map(|r| run_interval(angles, r)).collect();
    let full_range = ok.iter().all(|&b| b);
    let chosen = if full_range { Some(physical) } else { widest_run(&runs, physical).map(|r| JointRange::new(r[0], r[1])) };
    (runs, full_range, chosen)
}

/// What a case that could not be solved had computed when it stopped: the pass it stopped in,
/// with every joint's curve, so that a report can still draw the case.
#[derive(Clone, Debug, Serialize)]
pub struct UnsolvedLimits {
    /// The method that ran (`auto` resolved).
    pub method: Method,
    /// The pass that stopped (1 = the first).
    pub pass: usize,
    /// Every joint's sweep in that pass. A joint no lock angle of which meets the criterion
    /// keeps the limits it had before the pass and has no runs; it is listed in `unreachable`.
    pub joints: Vec<JointLimits>,
    /// The joints no lock angle of which meets the criterion, with their best lock.
    pub unreachable: Vec<BestLock>,
    /// Limits after every pass that finished.
    #[serde(rename = "history_deg", serialize_with = "history_deg")]
    pub history: Vec<Vec<JointRange>>,
}

/// The best lock of a joint no lock angle of which meets the criterion.
#[derive(Clone, Debug, Serialize)]
pub struct BestLock {
    /// Chain number.
    pub joint: JointNumber,
    /// The best lock angle, radians.
    #[serde(rename = "angle_deg", serialize_with = "deg")]
    pub angle: f64,
    /// The criterion's value there.
    pub value: f64,
    /// The threshold it misses.
    pub threshold: f64,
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

/// The angle interval of a run (unwrapped past the end for a circular run: one turn on, since
/// a grid of multiples of Δq need not close the turn in whole steps).
fn run_interval(angles: &[f64], run: (usize, usize)) -> [f64; 2] {
    let m = angles.len();
    let (s, len) = run;
    let end = s + len - 1;
    let last = if end < m { angles[end] } else { angles[end - m] + TAU };
    [angles[s], last]
}

/// The noise bands about the two ends of `limit` (radians, in the sweep's angles): for each end,
/// the contiguous run of `noisy` angles that holds the end's angle or the first angle past it
/// (cyclic for a one-turn joint), as [first, last] (once when both ends share it); an end
/// with neither noisy has none.
fn ends_within_noise(angles: &[f64], noisy: &[bool], limit: JointRange, one_turn: bool) -> Vec<[f64; 2]> {
    let m = angles.len();
    if m == 0 {
        return Vec::new();
    }
    let nearest = |a: f64| {
        let d = |x: f64| if one_turn { (x - a).rem_euclid(TAU).min((a - x).rem_euclid(TAU)) } else { (x - a).abs() };
        (0..m).min_by(|&i, &j| d(angles[i]).total_cmp(&d(angles[j]))).unwrap_or(0)
    };
    let step = |j: usize, up: bool| -> Option<usize> {
        match (up, one_turn) {
            (true, _) if j + 1 < m => Some(j + 1),
            (false, _) if j > 0 => Some(j - 1),
            (true, true) => Some(0),
            (false, true) => Some(m - 1),
            _ => None,
        }
    };
    let mut bands = Vec::new();
    for (end, outward) in [(limit.min, false), (limit.max, true)] {
        let at = nearest(end);
        let Some(seed) = [Some(at), step(at, outward)].into_iter().flatten().find(|&j| noisy[j]) else { continue };
        let (mut lo, mut hi) = (seed, seed);
        for _ in 0..m {
            match step(lo, false) {
                Some(j) if noisy[j] && j != hi => lo = j,
                _ => break,
            }
        }
        for _ in 0..m {
            match step(hi, true) {
                Some(j) if noisy[j] && j != lo => hi = j,
                _ => break,
            }
        }
        // Both ends in one band (a short limit, or a wrapped one) give it once.
        if bands.last() != Some(&[angles[lo], angles[hi]]) {
            bands.push([angles[lo], angles[hi]]);
        }
    }
    bands
}

/// `limit` as intervals inside `physical`: itself, or its two pieces when it wraps past an end.
pub fn inside(limit: JointRange, physical: JointRange) -> Vec<[f64; 2]> {
    if limit.max > physical.max + 1e-9 {
        vec![[physical.min, limit.max - TAU], [limit.min, physical.max]]
    } else if limit.min < physical.min - 1e-9 {
        vec![[physical.min, limit.max], [limit.min + TAU, physical.max]]
    } else {
        vec![[limit.min, limit.max]]
    }
}

/// Chooses the widest run; ties go to the run containing 0, else the one nearest the middle
/// of the physical range, else the first. Widths and distances are compared to 10⁻⁹ rad, so
/// mirrored runs tie whatever the rounding of their angles (it decided before: ±[54°, 87°]
/// differ by 4·10⁻¹⁶ rad in their middles' distance).
fn widest_run(runs: &[[f64; 2]], physical: JointRange) -> Option<[f64; 2]> {
    let mid = 0.5 * (physical.min + physical.max);
    let contains_zero = |r: &[f64; 2]| (r[0] - 1e-9..=r[1] + 1e-9).contains(&0.0) || (r[0] - TAU - 1e-9..=r[1] - TAU + 1e-9).contains(&0.0);
    let key = |r: &[f64; 2]| (r[1] - r[0], contains_zero(r), -((0.5 * (r[0] + r[1]) - mid).abs()));
    let better = |kr: (f64, bool, f64), kb: (f64, bool, f64)| {
        if (kr.0 - kb.0).abs() > 1e-9 {
            kr.0 > kb.0
        } else if kr.1 != kb.1 {
            kr.1
        } else {
            kr.2 > kb.2 + 1e-9
        }
    };
    runs.iter().copied().fold(None, |best: Option<[f64; 2]>, r| match best {
        Some(b) if !better(key(&r), key(&b)) => Some(b),
        _ => Some(r),
    })
}

/// What a limit `chosen` of joint `joint` has to do with the sweep's structural singularities:
/// every band it reaches into (a lock there leaves an arm singular at every configuration, or
/// next to it), or that every lock angle does.
fn singular_note(s: &Singularities, chosen: JointRange, joint: JointNumber) -> Option<String> {
    if s.everywhere() {
        return s.describe().map(|d| format!("J{joint}: {d}"));
    }
    // A limit of a full-turn joint may be written a turn away from the swept angles.
    let mut bands: Vec<&SingularBand> = Vec::new();
    for k in [0.0, -TAU, TAU] {
        for b in s.touching(chosen.min + k, chosen.max + k) {
            if !bands.contains(&b) {
                bands.push(b);
            }
        }
    }
    if bands.is_empty() {
        return None;
    }
    bands.sort_by(|a, b| a.from.total_cmp(&b.from));
    Some(format!(
        "J{joint}'s limit [{:.1}°, {:.1}°] reaches into {}: {}",
        chosen.degrees()[0],
        chosen.degrees()[1],
        if bands.len() == 1 { "a structural-singularity band" } else { "structural-singularity bands" },
        bands.iter().map(|b| b.describe()).collect::<Vec<_>>().join(", ")
    ))
}

/// Solves the artificial limits of every moving joint of `model` for `task` (paper Steps 1–5).
/// Sweeps come from the settings' cache; every joint sweep is reported to its progress sink.
pub fn artificial_limits(model: &Model, task: &Task, prevention: &PreventionSettings, settings: &Settings) -> Result<LimitsResult> {
    solve(model, task, prevention, settings, false).map_err(|(e, _)| e)
}

/// [`artificial_limits`], and when the limits cannot be solved (no lock angle of a joint meets
/// the criterion, or the passes do not settle) also what the pass that stopped computed. A
/// pass in which a joint has no admissible lock angle still sweeps the joints after it (their
/// sweeps do not depend on it), so that every joint's curve is known; the error names the
/// first such joint.
pub fn artificial_limits_traced(
    model: &Model,
    task: &Task,
    prevention: &PreventionSettings,
    settings: &Settings,
) -> std::result::Result<LimitsResult, (Error, Option<Box<UnsolvedLimits>>)> {
    solve(model, task, prevention, settings, true)
}

/// The passes; `keep_going`: a joint without an admissible lock angle does not end the pass.
fn solve(
    model: &Model,
    task: &Task,
    prevention: &PreventionSettings,
    settings: &Settings,
    keep_going: bool,
) -> std::result::Result<LimitsResult, (Error, Option<Box<UnsolvedLimits>>)> {
    task.validate().map_err(|e| (e, None))?;
    prevention.validate().map_err(|e| (e, None))?;
    let criterion = &task.criterion;
    let method = prevention.method.resolve(task.mode, criterion);
    let physical = model.physical_limits();
    let mut limits = physical.clone();
    let mut history = Vec::new();
    let mut reference = Vec::new();
    let max_passes = if method == Method::SinglePass { 1 } else { prevention.max_iterations.max(2) };
    let mut joints_out = Vec::new();
    for pass in 1..=max_passes {
        let previous = limits.clone();
        let ref_value = if criterion.is_ratio() { settings.reference_value(model, &previous, criterion) } else { f64::NAN };
        reference.push(ref_value);
        let threshold = criterion.threshold_value(|| ref_value).expect("validated: the task has a threshold");
        joints_out.clear();
        let mut unreachable = Vec::new();
        let mut first_error = None;
        for (i, joint) in model.joints.iter().enumerate() {
            settings.progress.step(&format!("pass {pass}: J{}", joint.number));
            let others = match task.mode {
                Mode::Release => &physical,
                Mode::Maintain => &previous,
            };
            // Release-mode sweeps do not depend on the limits: the cache serves passes 2, 3, ….
            let sw = settings.sweep(model, others, joint.number, criterion).map_err(|e| (e, None))?;
            let (values, replicates) = sw.values_with_replicates(criterion, settings.ckpi_definition());
            let (runs, full_range, choice) = choose_limit(criterion, threshold, &sw.angles, &values, joint.limits);
            let chosen = match choice {
                Some(r) => r,
                None => {
                    let (bj, bv) = values
                        .iter()
                        .enumerate()
                        .fold((0, values[0]), |(bj, bv), (j, &v)| if criterion.better(v, bv) { (j, v) } else { (bj, bv) });
                    unreachable.push(BestLock { joint: joint.number, angle: sw.angles[bj], value: bv, threshold });
                    let e = Error::Unreachable(format!(
                            "joint {} ({}): no lock angle meets {} (threshold {:.6}); the best value is {:.6} at {:.1}°; suggested threshold: {} {:.6}",
                            joint.number,
                            joint.name,
                            criterion,
                            threshold,
                            bv,
                            sw.angles[bj].to_degrees(),
                            if criterion.is_cost() { "at least" } else { "at most" },
                            bv
                        ));
                    if !keep_going {
                        return Err((e, None));
                    }
                    first_error.get_or_insert(e);
                    limits[i]
                }
            };
            limits[i] = chosen;
            let standard_errors = match replicates {
                Some(r) => crate::workspace::jackknife::column_errors(&r, values.len()),
                None => vec![f64::NAN; values.len()],
            };
            let within_noise: Vec<bool> =
                values.iter().zip(&standard_errors).map(|(&v, &e)| Criterion::within_noise(v, threshold, e)).collect();
            let ends_within_noise =
                if full_range { Vec::new() } else { ends_within_noise(&sw.angles, &within_noise, chosen, joint.limits.is_one_turn()) };
            // The same choice with W_OF at its lower bound where it is not resolved.
            let lower_bound_values = sw.values_at_full_orientation_lower_bound(criterion, settings.ckpi_definition()).map(|(v, _)| v);
            let lower = lower_bound_values.as_ref().map(|v| choose_limit(criterion, threshold, &sw.angles, v, joint.limits).2);
            let (lower_bound_limits, robust) = (lower.flatten(), lower.map(|l| l == Some(chosen)));
            let resolution_note = lower.and_then(|_| sw.describe_unresolved(None)).map(|t| {
                let then = match (robust, lower_bound_limits) {
                    (Some(true), _) => "the same limit".to_string(),
                    (_, Some(r)) => {
                        let text = if r == joint.limits {
                            "the physical range".to_string()
                        } else {
                            LimitText::of(r.degrees(), false, inside(r, joint.limits).len() > 1).write(|x| format!("{x:.0}°"), false)
                        };
                        format!("{text} instead: this limit rests on W_OF figures whose bias is not known")
                    }
                    (_, None) => {
                        "no lock angle meeting the criterion: this limit rests on W_OF figures whose bias is not known".to_string()
                    }
                };
                format!("{t}; with W_OF at its lower bound, 0, at those angles the sweep gives {then}")
            });
            joints_out.push(JointLimits {
                joint: joint.number,
                name: joint.name.clone(),
                limits: chosen,
                full_range,
                admissible: inside(chosen, joint.limits),
                runs,
                threshold,
                angles: sw.angles.clone(),
                values,
                standard_errors,
                within_noise,
                ends_within_noise,
                invariance: sw.invariance,
                singular: sw.singularities.marked.clone(),
                singular_bands: sw.singularities.bands.clone(),
                singular_note: singular_note(&sw.singularities, chosen, joint.number),
                resolution_note,
                lower_bound_limits,
                lower_bound_values: lower_bound_values.unwrap_or_default(),
                robust_to_unresolved_full_orientation: robust,
            });
        }
        if let Some(e) = first_error {
            let unsolved = UnsolvedLimits { method, pass, joints: joints_out, unreachable, history };
            return Err((e, Some(Box::new(unsolved))));
        }
        history.push(limits.clone());
        if method == Method::SinglePass {
            return Ok(LimitsResult { method, converged: None, iterations: 1, limits, joints: joints_out, history, reference });
        }
        let moved = limits.iter().zip(&previous).map(|(a, b)| (a.min - b.min).abs().max((a.max - b.max).abs())).fold(0.0f64, f64::max);
        if pass >= 2 && moved <= prevention.tolerance + 1e-9 {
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
    let e = Error::NotConverged(format!(
        "the artificial limits for {} did not settle within ν = {:.3}° after {} passes; revise the threshold. History: {}",
        criterion,
        prevention.tolerance.to_degrees(),
        max_passes,
        text.join("; ")
    ));
    Err((e, Some(Box::new(UnsolvedLimits { method, pass: max_passes, joints: joints_out, unreachable: Vec::new(), history }))))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// The widest run wins; then the one holding 0; then the one whose middle is nearest the
    /// range's; mirrored runs, whose middles' distances differ by rounding only, go to the first.
    #[test]
    fn widest_run_ties() {
        let turn = JointRange::new(-PI, PI);
        let step = 3f64.to_radians();
        let at = |j: usize| -PI + j as f64 * step;
        let run = |a: usize, b: usize| [at(a), at(b)];
        // ±[54°, 87°] and ±[93°, 126°], as a sweep of Δq = 3° from −180° gives them.
        let mirrored = [run(18, 29), run(31, 42), run(78, 89), run(91, 102)];
        assert_eq!(widest_run(&mirrored, turn), Some(run(31, 42)));
        assert_eq!(widest_run(&[run(78, 89), run(31, 42)], turn), Some(run(78, 89)));
        assert_eq!(widest_run(&[run(0, 20), run(50, 69)], turn), Some(run(0, 20)));
        assert_eq!(widest_run(&[run(30, 49), run(55, 74)], turn), Some(run(55, 74)), "holds 0");
        assert_eq!(widest_run(&[], turn), None);
    }

    /// A run unwrapped past +180° or below −180° reads as the angles it leaves out, the same
    /// pair either way round; the others as intervals, symmetric ones as ± when asked.
    #[test]
    fn limits_read_as_a_reader_sets_them() {
        let text = |l: [f64; 2], full: bool, wraps: bool, sym: bool| LimitText::of(l, full, wraps).write(|x| format!("{x}"), sym);
        assert_eq!(text([96.0, 447.0], false, true, true), "all but (87, 96)");
        assert_eq!(text([-264.0, -87.0], false, true, true), "all but (-87, 96)");
        assert_eq!(text([-36.0, 42.0], false, false, true), "[-36, 42]");
        assert_eq!(text([-79.0, 79.0], false, false, true), "±79");
        assert_eq!(text([-79.0, 79.0], false, false, false), "[-79, 79]");
        assert_eq!(text([-180.0, 180.0], true, false, true), "full");
    }

    #[test]
    fn a_wrapped_limit_is_two_intervals_inside_the_physical_range() {
        let turn = JointRange::from_degrees(-180.0, 180.0);
        let deg = |v: Vec<[f64; 2]>| v.iter().map(|i| i.map(|a| (a.to_degrees() * 1e9).round() / 1e9)).collect::<Vec<_>>();
        assert_eq!(deg(inside(JointRange::from_degrees(96.0, 447.0), turn)), vec![[-180.0, 87.0], [96.0, 180.0]]);
        assert_eq!(deg(inside(JointRange::from_degrees(-267.0, 90.0), turn)), vec![[-180.0, 90.0], [93.0, 180.0]]);
        assert_eq!(deg(inside(JointRange::from_degrees(-69.0, 66.0), turn)), vec![[-69.0, 66.0]]);
        // A joint whose own range reaches past 180° keeps its interval.
        assert_eq!(deg(inside(JointRange::from_degrees(12.0, 215.0), JointRange::from_degrees(-1.0, 215.0))), vec![[12.0, 215.0]]);
    }

    #[test]
    fn a_circular_run_ends_one_turn_on_even_when_the_grid_does_not_close_it() {
        // Δq = 7° over one turn: −175°…175°, 51 angles, a 10° step across ±180°.
        let angles: Vec<f64> = (-25..=25).map(|k| (7.0 * k as f64).to_radians()).collect();
        let ok: Vec<bool> = (0..51).map(|j| !(3..49).contains(&j)).collect();
        let runs = admissible_runs(&ok, true);
        assert_eq!(runs, vec![(49, 5)]);
        let [lo, hi] = run_interval(&angles, runs[0]);
        assert!((lo.to_degrees() - 168.0).abs() < 1e-9);
        // −161° one turn on, not 49·7° + 5·7° past the start.
        assert!((hi.to_degrees() - 199.0).abs() < 1e-9, "{}", hi.to_degrees());
    }

    /// The noise band of each end is the run of noisy angles holding the end or the first
    /// angle past it; a settled end has none; a one-turn joint's run wraps.
    #[test]
    fn the_noise_bands_hold_the_ends_of_the_limit() {
        let angles: Vec<f64> = (-6..=6).map(|k| (10.0 * k as f64).to_radians()).collect();
        let deg = |v: Vec<[f64; 2]>| v.iter().map(|i| i.map(|a| (a.to_degrees() * 1e9).round() / 1e9)).collect::<Vec<_>>();
        // Limit [−30°, 30°]; noisy at −40°, −30° (the lower end) and at 40°, 50° (past the upper end).
        let noisy: Vec<bool> = (-6..=6).map(|k| [-4, -3, 4, 5].contains(&k)).collect();
        let limit = JointRange::from_degrees(-30.0, 30.0);
        assert_eq!(deg(ends_within_noise(&angles, &noisy, limit, false)), vec![[-40.0, -30.0], [40.0, 50.0]]);
        // Noise only inside the limit, away from its ends: both ends are settled.
        let inner: Vec<bool> = (-6..=6).map(|k| k == 0).collect();
        assert!(ends_within_noise(&angles, &inner, limit, false).is_empty());
        // A one-turn grid: the band past 180° continues at −180°.
        let turn: Vec<f64> = (-18..18).map(|k| (10.0 * k as f64).to_radians()).collect();
        let wrap: Vec<bool> = (-18..18).map(|k| k >= 16 || k <= -17).collect();
        let b = ends_within_noise(&turn, &wrap, JointRange::from_degrees(-160.0, 150.0), true);
        assert_eq!(deg(b), vec![[160.0, -170.0]]);
    }
}
