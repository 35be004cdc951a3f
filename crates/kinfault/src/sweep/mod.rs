//! Locked-joint sweeps (paper eqs. 25 and 29, docs/DEFINITIONS.md §10): lock joint c at
//! the multiples of Δq across its range and evaluate the degraded arm at every angle on the
//! same joint samples (common random numbers).
//!
//! A range of exactly one turn yields `360°/Δq` distinct angles (the end that repeats the
//! start is dropped); a wider range keeps its unwrapped angles but evaluates each physical
//! angle once. The first moving joint is invariant (everything is expressed in its frame),
//! and so is a last joint whose axis passes through the tool origin: it moves neither the
//! tool point nor any other joint's Jacobian column, and it turns the orientations reached at
//! every position by one fixed rotation, which changes no orientation volume. Such sweeps are
//! evaluated once and the result is repeated (the orientation estimate of the other angles
//! would differ only by how the fixed partition of SO(3) happens to cut the turned set).

use crate::ckpi::{Ckpi, CkpiDefinition, Fluctuation, SubIndex, CKPI_SUB_INDICES};
use crate::control::{CancelToken, Progress};
use crate::criterion::{Criterion, Measure};
use crate::error::{Error, Result};
use crate::model::{JointNumber, JointRange, Model};
use crate::sampling::JointSamples;
use crate::singular::{self, Singularities};
use crate::workspace::{estimate, estimate_arm, EvalOptions, Evaluator, Frame, GridScratch, Points, WorkspaceResult};
#[doc(hidden)]
pub use basis::{SweepBasis, ANGLE_BLOCK};

#[doc(hidden)]
pub mod basis;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashMap;
use std::f64::consts::TAU;
use std::sync::{Arc, Mutex};

/// The lock angles of a sweep over `range` at `step` (radians): the multiples of Δq inside the
/// range, so that 0 is on the grid whenever the range holds it and a URDF limit of ±2.9667 rad
/// gives round angles. A range that starts on a multiple is swept as `q_min + j·Δq` (the
/// paper's eqs. 25 and 29, bit for bit). A range holding no multiple is swept at its two ends;
/// a range of exactly one turn drops its last angle when it repeats the first.
pub fn sweep_angles(range: JointRange, step: f64) -> Vec<f64> {
    // Tolerances in units of Δq: a limit given in degrees is a multiple but for rounding.
    const EPS: f64 = 1e-9;
    let k = range.min / step;
    let first = if (k - k.round()).abs() < EPS { range.min } else { k.ceil() * step };
    if first > range.max + EPS * step {
        let mut ends = vec![range.min, range.max];
        ends.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
        return ends;
    }
    let n = ((range.max - first) / step + EPS).floor() as usize + 1;
    // An angle that is zero but for rounding (−π + 60·(π/60) = 4e-16) is the joint's zero
    // position: written as 0, not 2.5e-14°.
    let at = |j: usize| {
        let a = (first + j as f64 * step).min(range.max);
        if a.abs() < 1e-12 {
            0.0
        } else {
            a
        }
    };
    let mut angles: Vec<f64> = (0..n).map(at).collect();
    if range.is_one_turn() && angles.len() > 1 && (angles[angles.len() - 1] - angles[0] - TAU).abs() < EPS * step {
        angles.pop();
    }
    angles
}

/// Why a sweep was evaluated once.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Invariance {
    /// Every angle evaluated.
    None,
    /// The first moving joint: locking it only rotates the workspace.
    FirstJoint,
    /// A last joint whose axis passes through the tool origin (positions, the Jacobian of the
    /// other joints and the measure of the reachable orientations do not depend on it).
    ToolRoll,
}

/// One sweep: the angles and the workspace figures of the arm locked at each.
#[derive(Clone, Debug, Serialize)]
pub struct Sweep {
    /// Chain number of the swept joint.
    pub joint: JointNumber,
    /// Lock angles, radians.
    #[serde(rename = "angles_deg", serialize_with = "crate::units::deg_vec")]
    pub angles: Vec<f64>,
    /// The degraded arm's figures at each angle.
    pub results: Vec<WorkspaceResult>,
    /// Why the sweep was evaluated once, if it was.
    pub invariance: Invariance,
    /// The lock angles at which the remaining arm is singular at every configuration, and the
    /// bands they dominate (docs/DEFINITIONS.md §18); nothing for an invariant sweep.
    pub singularities: Singularities,
}

/// A criterion's value per angle of a sweep, and the same values in each jackknife replicate
/// (`[g][j]`) when the sweep has them ([`Sweep::values_with_replicates`]).
pub type ValuesWithReplicates = (Vec<f64>, Option<Vec<Vec<f64>>>);

impl Sweep {
    /// The six CKPI sub-indices per angle, the fluctuation ones as `fluctuation` defines them.
    pub fn sub_index_table(&self, fluctuation: Fluctuation) -> Vec<[f64; 6]> {
        self.results.iter().map(|r| fluctuation.apply(CKPI_SUB_INDICES.map(|s| s.value(r)))).collect()
    }

    /// The entropy-method table of the sweep (eqs. 16–20) under `definition` (a cost transform
    /// alone is the paper's absolute spreads).
    pub fn ckpi(&self, definition: impl Into<CkpiDefinition>) -> Ckpi {
        crate::ckpi::ckpi_of(&self.results, definition.into())
    }

    /// `criterion`'s value at every angle (for the CKPI: m·CI_j for a ratio, otherwise CI_j on
    /// the paper's scale, m·CI_j/120, see [`crate::ckpi::PAPER_ANGLES`]).
    pub fn values(&self, criterion: &Criterion, definition: impl Into<CkpiDefinition>) -> Vec<f64> {
        self.values_with_replicates(criterion, definition).0
    }

    /// [`Sweep::values`], and the same values in each jackknife replicate (`[g][j]`) when every
    /// evaluation has the replicates they need; `None` otherwise (a volume's replicates
    /// without `orientation_replicates`). The CKPI's are those of [`crate::ckpi::ckpi_of`],
    /// which hold a sub-index without replicates fixed. One CKPI table serves both.
    pub fn values_with_replicates(&self, criterion: &Criterion, definition: impl Into<CkpiDefinition>) -> ValuesWithReplicates {
        let blocks = self.results.iter().map(|r| r.replicates.len()).min().filter(|&b| b >= 2);
        match criterion.measure {
            Measure::Index(s) => {
                let values = self.results.iter().map(|r| s.value(r)).collect();
                let reps = blocks.and_then(|blocks| {
                    let reps: Vec<Vec<f64>> =
                        (0..blocks).map(|g| self.results.iter().map(|r| r.replicates[g][s.position()]).collect()).collect();
                    (!reps.iter().flatten().any(|v| v.is_nan())).then_some(reps)
                });
                (values, reps)
            }
            Measure::Ckpi => {
                let c = self.ckpi(definition);
                let m = self.results.len() as f64;
                let (values, scale) = if criterion.is_ratio() { (c.normalized, m) } else { (c.paper_scale, m / crate::ckpi::PAPER_ANGLES) };
                let reps = blocks.map(|_| c.replicates.iter().map(|r| r.iter().map(|x| x * scale).collect()).collect());
                (values, reps)
            }
        }
    }
}

impl Sweep {
    /// The angles (indices) at which W_OF, decided by IK, is not resolved in K
    /// ([`crate::workspace::Resolution`]).
    pub fn unresolved_full_orientation(&self) -> Vec<usize> {
        (0..self.results.len()).filter(|&j| self.results[j].full_orientation_resolution.is_some_and(|r| !r.resolved)).collect()
    }

    /// The sweep with W_OF at its lower bound, 0, where it is not resolved in K (its
    /// standard error and replicates too), `None` when it is resolved at every angle. There
    /// W_OF at K is an upper bound whose bias is not known, so a recommendation that holds on
    /// both this sweep and the sweep itself does not rest on it (docs/DEFINITIONS.md §11, §12).
    pub fn with_unresolved_full_orientation_at_zero(&self) -> Option<Sweep> {
        let at = self.unresolved_full_orientation();
        if at.is_empty() {
            return None;
        }
        let mut lower = self.clone();
        let h = SubIndex::FullOrientationVolume.position();
        for j in at {
            let r = &mut lower.results[j];
            r.full_orientation_volume_m3 = 0.0;
            r.standard_error[h] = 0.0;
            r.bias_bound[h] = 0.0;
            r.replicates.iter_mut().for_each(|g| g[h] = 0.0);
        }
        Some(lower)
    }

    /// [`Sweep::values_with_replicates`] on [`Sweep::with_unresolved_full_orientation_at_zero`]
    /// where `criterion` uses W_OF: the other end of what W_OF's unknown bias leaves open for a
    /// decision on this sweep. `None` where the criterion does not use W_OF or W_OF is resolved
    /// at every angle.
    pub fn values_at_full_orientation_lower_bound(
        &self,
        criterion: &Criterion,
        definition: impl Into<CkpiDefinition>,
    ) -> Option<ValuesWithReplicates> {
        let lower = criterion.uses_full_orientation().then(|| self.with_unresolved_full_orientation_at_zero())??;
        Some(lower.values_with_replicates(criterion, definition))
    }

    /// [`Sweep::unresolved_full_orientation`] in words (`None`: none), with W_OF's CKPI
    /// weight `weight` when it enters a CKPI.
    pub fn describe_unresolved(&self, weight: Option<f64>) -> Option<String> {
        let at = self.unresolved_full_orientation();
        if at.is_empty() {
            return None;
        }
        let members: Vec<f64> = at.iter().map(|&j| self.angles[j]).collect();
        let mut t = format!(
            "W_OF is not resolved in K at {} of {} angles (J{} = {}): there twice the test orientations drop more of it than its bias \
             bound, and it is an upper bound whose bias is not known (docs/ESTIMATORS.md, \"Resolution in K\")",
            at.len(),
            self.results.len(),
            self.joint,
            angle_runs_text(&members, &self.angles, |d| format!("{d:.1}°"))
        );
        if let Some(w) = weight {
            t += &format!("; the CKPI gives W_OF the weight {w:.3}");
        }
        Some(t)
    }
}

/// The runs of consecutive sweep angles that `members` (radians) hold, as `[first, last]`
/// angle pairs in order of angle: a set of tied angles in a few words. A member that is not
/// one of `angles` (an invariant joint's stop) is a run of its own.
pub fn angle_runs(members: &[f64], angles: &[f64]) -> Vec<[f64; 2]> {
    let held = |a: &f64| members.iter().any(|m| (m - a).abs() < 1e-9);
    let mut runs: Vec<[f64; 2]> = Vec::new();
    let mut open = false;
    for a in angles {
        let now = held(a);
        match runs.last_mut() {
            Some(run) if now && open => run[1] = *a,
            _ if now => runs.push([*a, *a]),
            _ => {}
        }
        open = now;
    }
    runs.extend(members.iter().filter(|m| !angles.iter().any(|a| (*m - a).abs() < 1e-9)).map(|&m| [m, m]));
    runs.sort_by(|a, b| a[0].total_cmp(&b[0]));
    runs
}

/// [`angle_runs`] in words: each run "first…last", or its one angle, in degrees as `write`
/// writes them, joined by ", ".
pub fn angle_runs_text(members: &[f64], angles: &[f64], write: impl Fn(f64) -> String) -> String {
    let run = |r: [f64; 2]| {
        let [a, b] = r.map(f64::to_degrees);
        if r[0] == r[1] {
            write(a)
        } else {
            format!("{}…{}", write(a), write(b))
        }
    };
    angle_runs(members, angles).into_iter().map(run).collect::<Vec<_>>().join(", ")
}

impl Invariance {
    /// Why, in words.
    pub fn describe(self) -> &'static str {
        match self {
            Invariance::None => "swept at every angle",
            Invariance::FirstJoint => "the first moving joint only turns the workspace",
            Invariance::ToolRoll => "a tool roll turns no position and no orientation measure",
        }
    }
}

/// Detects the structural invariance of joint `i` (moving index) of `model`.
pub fn invariance(model: &Model, i: usize) -> Invariance {
    if i == 0 {
        return Invariance::FirstJoint;
    }
    if model.is_tool_roll(i) {
        return Invariance::ToolRoll;
    }
    Invariance::None
}

/// What a sweep is over: joint `joint` (chain number) of `model` is locked at each angle, the
/// other moving joints range over `ranges` (indexed like `model.joints`; the swept joint's
/// entry is ignored), on `samples`, computing what `eval` asks for.
#[derive(Clone, Copy, Debug)]
pub struct SweepQuery<'a> {
    /// The arm before the lock.
    pub model: &'a Model,
    /// Ranges of the moving joints.
    pub ranges: &'a [JointRange],
    /// Chain number of the swept joint.
    pub joint: JointNumber,
    /// The joint samples every angle is evaluated on (common random numbers).
    pub samples: &'a JointSamples,
    /// What to compute.
    pub eval: &'a EvalOptions,
}

/// Sweeps `q.joint` over `range` at `step` radians ([`sweep_angles`]). Parallel over angles;
/// the result does not depend on the thread count.
pub fn sweep(q: &SweepQuery, range: JointRange, step: f64) -> Result<Sweep> {
    sweep_at(q, checked_angles(range, step)?, &CancelToken::new())
}

/// [`sweep_angles`] of a step given by the user.
pub(crate) fn checked_angles(range: JointRange, step: f64) -> Result<Vec<f64>> {
    if !(step.is_finite() && step > 0.0) {
        return Err(Error::invalid("sweep", "step", step.to_degrees(), "the step must be a positive number of degrees"));
    }
    Ok(sweep_angles(range, step))
}

/// Like [`sweep`], at explicit lock angles (radians); `cancel` is checked between blocks of
/// angles.
pub fn sweep_at(q: &SweepQuery, angles: Vec<f64>, cancel: &CancelToken) -> Result<Sweep> {
    sweep_at_reporting(q, angles, cancel, &Progress::default())
}

/// Like [`sweep_at`], reporting to `progress` the lock angles evaluated (`"angles"`: one
/// piece per sweep, as many units as distinct physical angles, one for an invariant sweep),
/// after each block of angles. The result is the same with any sink.
pub fn sweep_at_reporting(q: &SweepQuery, angles: Vec<f64>, cancel: &CancelToken, progress: &Progress) -> Result<Sweep> {
    let SweepQuery { model, ranges, joint, samples, eval: opts } = *q;
    let i = model.check_moving(joint, "sweep")?;
    let others: Vec<JointRange> = ranges.iter().enumerate().filter(|(k, _)| *k != i).map(|(_, r)| *r).collect();
    let inv = invariance(model, i);
    // Physical angles to evaluate: each distinct one once (or a single one if invariant).
    let key = |a: f64| ((a.rem_euclid(TAU) / 1e-9).round() as i64) % ((TAU / 1e-9).round() as i64);
    let mut distinct: Vec<f64> = Vec::new();
    let mut slot_of = Vec::with_capacity(angles.len());
    for &a in &angles {
        let pos = if inv != Invariance::None && !distinct.is_empty() { Some(0) } else { distinct.iter().position(|&d| key(d) == key(a)) };
        slot_of.push(pos.unwrap_or_else(|| {
            distinct.push(a);
            distinct.len() - 1
        }));
    }
    let done = progress.counter("angles", distinct.len() as u64);
    let evaluated: Vec<WorkspaceResult> = if inv == Invariance::None {
        let basis = SweepBasis::new(model, ranges, i, samples, opts)?;
        let mut points: Vec<Points> = (0..ANGLE_BLOCK.min(distinct.len())).map(|_| Points::default()).collect();
        // One estimator scratch per worker thread, kept across blocks (fresh ones would be
        // allocated, and page-faulted in, at every block).
        let scratch: Vec<Mutex<GridScratch>> = (0..rayon::current_num_threads()).map(|_| Mutex::default()).collect();
        let mut results = Vec::with_capacity(distinct.len());
        for block in distinct.chunks(ANGLE_BLOCK) {
            cancel.check()?;
            let points = &mut points[..block.len()];
            basis.fill_many(block, points);
            results.par_extend(points.par_iter().zip(block).map(|(p, &a)| {
                let mut scratch = scratch[rayon::current_thread_index().unwrap_or(0)].lock().expect("estimator scratch");
                match model.locked_at(joint, a) {
                    Ok(m) => estimate_arm(&m, &others, samples, Frame::new(&m, &others, samples.len()), p, opts, &mut scratch),
                    Err(_) => estimate(p, opts, &mut scratch),
                }
            }));
            done.add(block.len() as u64);
        }
        results
    } else {
        let locked = model.locked_at(joint, distinct[0])?;
        let r = vec![Evaluator::new().evaluate(&locked, &others, samples, opts)];
        done.add(1);
        r
    };
    let results = slot_of.iter().map(|&s| evaluated[s].clone()).collect();
    // An invariant sweep leaves the same arm, turned, at every angle: no angle is special.
    let singularities = if inv == Invariance::None {
        singular::scan(model, ranges, joint, &angles, model.joints[i].limits)?
    } else {
        Singularities::none(angles.len())
    };
    Ok(Sweep { joint, angles, results, invariance: inv, singularities })
}

/// What a sweep depends on (for one healthy arm, named): the arm's locks (left out: those of
/// joints before the first moving joint, as everything is expressed in that joint's frame, and
/// a tool-roll lock, which the orientation partition turns with; their angles change nothing),
/// the other joints' ranges, the swept joint and its angles, the samples and what is computed.
#[derive(Clone, PartialEq, Eq, Hash)]
struct CacheKey {
    arm: (String, usize),
    /// Chain numbers of the moving joints (which joints the left-out locks leave moving).
    moving: Vec<JointNumber>,
    locks: Vec<(JointNumber, u64)>,
    ranges: Vec<(u64, u64)>,
    joint: JointNumber,
    angles: Vec<u64>,
    samples: (usize, u64),
    /// The evaluation options, spelled out (every field takes part).
    eval: String,
}

/// Sweeps already evaluated, shared by every step of a study that needs the same sweep: the
/// passes of the prevention strategy, the coping strategy's events, the lock analyses and every
/// sequence of the failure-tolerance map that reaches the same state. One cache serves one
/// healthy arm (and the arms made from it by locking joints). Thread-safe.
#[derive(Default)]
pub struct SweepCache {
    inner: Mutex<CacheInner>,
}

#[derive(Default)]
struct CacheInner {
    sweeps: HashMap<CacheKey, Arc<Sweep>>,
    /// Sweeps evaluated, and sweeps served.
    counts: (usize, usize),
    samples: HashMap<(usize, usize, u64), Arc<JointSamples>>,
}

impl SweepCache {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// [`sweep`], evaluated once per distinct sweep.
    pub fn sweep(&self, q: &SweepQuery, range: JointRange, step: f64, cancel: &CancelToken) -> Result<Arc<Sweep>> {
        self.sweep_at(q, checked_angles(range, step)?, cancel)
    }

    /// [`sweep_at`], evaluated once per distinct sweep.
    pub fn sweep_at(&self, q: &SweepQuery, angles: Vec<f64>, cancel: &CancelToken) -> Result<Arc<Sweep>> {
        self.sweep_at_reporting(q, angles, cancel, &Progress::default())
    }

    /// [`sweep_at_reporting`], evaluated once per distinct sweep (a sweep served from the
    /// cache reports nothing).
    pub fn sweep_at_reporting(&self, q: &SweepQuery, angles: Vec<f64>, cancel: &CancelToken, progress: &Progress) -> Result<Arc<Sweep>> {
        let model = q.model;
        let i = model.check_moving(q.joint, "sweep")?;
        let first = model.joints[0].number;
        let mut locks: Vec<(JointNumber, u64)> =
            model.locked.iter().filter(|l| l.number > first && !l.tool_roll).map(|l| (l.number, l.angle.to_bits())).collect();
        locks.sort_unstable();
        let key = CacheKey {
            arm: (model.name.clone(), model.chain_len),
            moving: model.joints.iter().map(|j| j.number).collect(),
            locks,
            ranges: q.ranges.iter().enumerate().filter(|(k, _)| *k != i).map(|(_, r)| (r.min.to_bits(), r.max.to_bits())).collect(),
            joint: q.joint,
            angles: angles.iter().map(|a| a.to_bits()).collect(),
            samples: (q.samples.len(), q.samples.seed()),
            eval: format!("{:?}", q.eval),
        };
        // A sweep asked for without W_OP's and W_OF's replicates is served as well by one
        // evaluated with them: the same figures, with more of their error bars.
        let with_orientation_replicates = (q.eval.replicates && !q.eval.orientation_replicates)
            .then(|| CacheKey { eval: format!("{:?}", EvalOptions { orientation_replicates: true, ..*q.eval }), ..key.clone() });
        {
            let mut inner = self.inner.lock().expect("sweep cache");
            let cached = inner.sweeps.get(&key).or_else(|| with_orientation_replicates.as_ref().and_then(|k| inner.sweeps.get(k)));
            if let Some(sw) = cached.cloned() {
                inner.counts.1 += 1;
                return Ok(sw);
            }
        }
        // Evaluated without the lock held, so other threads can use the cache meanwhile.
        let sw = Arc::new(sweep_at_reporting(q, angles, cancel, progress)?);
        let mut inner = self.inner.lock().expect("sweep cache");
        inner.counts.0 += 1;
        inner.sweeps.insert(key, sw.clone());
        Ok(sw)
    }

    /// The joint samples of a chain of `chain_len` joints, drawn once per (chain length, N,
    /// seed) and shared by every sweep of the study.
    pub fn samples(&self, chain_len: usize, n: usize, seed: u64) -> Arc<JointSamples> {
        let mut inner = self.inner.lock().expect("sweep cache");
        inner.samples.entry((chain_len, n, seed)).or_insert_with(|| Arc::new(JointSamples::new(chain_len, n, seed))).clone()
    }

    /// Sweeps evaluated, and sweeps served from the cache.
    pub fn counts(&self) -> (usize, usize) {
        self.inner.lock().expect("sweep cache").counts
    }
}

impl std::fmt::Debug for SweepCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (evaluated, served) = self.counts();
        f.debug_struct("SweepCache").field("evaluated", &evaluated).field("served", &served).finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angle_runs_gather_consecutive_sweep_angles() {
        let angles: Vec<f64> = (-3..=3).map(|k| (3.0 * k as f64).to_radians()).collect();
        let at = |d: &[f64]| d.iter().map(|x: &f64| x.to_radians()).collect::<Vec<_>>();
        let runs = angle_runs(&at(&[-9.0, -6.0, -3.0, 3.0, 6.0]), &angles);
        assert_eq!(runs, vec![[angles[0], angles[2]], [angles[4], angles[5]]]);
        assert_eq!(angle_runs(&at(&[9.0]), &angles), vec![[angles[6], angles[6]]]);
        assert!(angle_runs(&[], &angles).is_empty());
        let text = angle_runs_text(&at(&[-9.0, -6.0, -3.0, 3.0]), &angles, |d| format!("{d:.0}°"));
        assert_eq!(text, "-9°…-3°, 3°");
        assert_eq!(angle_runs(&angles, &angles), vec![[angles[0], angles[6]]]);
        // Off the grid: a run of its own, in order.
        let off = 1f64.to_radians();
        assert_eq!(angle_runs(&[angles[3], off, angles[5]], &angles), vec![[angles[3], angles[3]], [off, off], [angles[5], angles[5]]]);
    }
    use crate::model::preset;

    /// The unresolved angles in words: runs of neighbouring angles as ranges, and none when
    /// every W_OF is resolved or was not decided by IK.
    #[test]
    fn unresolved_angles_read_as_runs() {
        use crate::workspace::{Resolution, WorkspaceResult};
        let at = |resolved: Option<bool>| WorkspaceResult {
            full_orientation_resolution: resolved.map(|resolved| Resolution { resolved, ..Default::default() }),
            ..Default::default()
        };
        let flags = [Some(false), Some(false), Some(false), Some(true), None, Some(false), Some(true)];
        let sw = Sweep {
            joint: JointNumber(5),
            angles: (0..flags.len()).map(|j| (10.0 * j as f64).to_radians()).collect(),
            results: flags.iter().map(|&f| at(f)).collect(),
            invariance: Invariance::None,
            singularities: Singularities::default(),
        };
        assert_eq!(sw.unresolved_full_orientation(), vec![0, 1, 2, 5]);
        let text = sw.describe_unresolved(Some(0.5)).unwrap();
        assert!(text.contains("at 4 of 7 angles (J5 = 0.0°…20.0°, 50.0°)") && text.ends_with("weight 0.500"), "{text}");
        let resolved = Sweep { results: vec![at(Some(true)), at(None)], angles: vec![0.0, 1.0], ..sw };
        assert!(resolved.describe_unresolved(None).is_none());
    }

    /// W_OF at its lower bound where it is not resolved: 0 there (value, standard error, bias
    /// bound, replicates), everything else as it was, and the CKPI the entropy method gives the
    /// table with those entries set to 0.
    #[test]
    fn unresolved_full_orientation_at_its_lower_bound() {
        use crate::workspace::{Resolution, WorkspaceResult};
        let h = SubIndex::FullOrientationVolume.position();
        let flags = [Some(false), Some(true), None, Some(false), Some(true), Some(true)];
        let results: Vec<WorkspaceResult> = flags
            .iter()
            .enumerate()
            .map(|(j, &f)| {
                let x = j as f64;
                let mut r = WorkspaceResult {
                    reachable_volume_m3: 100.0 + 7.0 * x,
                    full_orientation_volume_m3: 50.0 - 3.0 * x * x,
                    min_singular_value_mean: 0.5 + 0.01 * x,
                    min_singular_value_std: 0.1 + 0.02 * x,
                    condition_number_mean: 10.0 + x,
                    condition_number_std: 2.0 + 0.3 * x,
                    full_orientation_resolution: f.map(|resolved| Resolution { resolved, ..Default::default() }),
                    ..Default::default()
                };
                r.standard_error[h] = 1.5;
                r.bias_bound[h] = 0.2;
                r.replicates = vec![[x; crate::workspace::FIGURES]; 3];
                r
            })
            .collect();
        let sw = Sweep {
            joint: JointNumber(5),
            angles: (0..flags.len()).map(|j| j as f64).collect(),
            results,
            invariance: Invariance::None,
            singularities: Singularities::default(),
        };
        let lower = sw.with_unresolved_full_orientation_at_zero().unwrap();
        for (j, (a, b)) in sw.results.iter().zip(&lower.results).enumerate() {
            let zeroed = j == 0 || j == 3;
            let w = if zeroed { 0.0 } else { a.full_orientation_volume_m3 };
            assert_eq!(b.full_orientation_volume_m3, w);
            assert_eq!((b.standard_error[h], b.bias_bound[h]), if zeroed { (0.0, 0.0) } else { (1.5, 0.2) });
            for (ga, gb) in a.replicates.iter().zip(&b.replicates) {
                for k in 0..ga.len() {
                    assert_eq!(gb[k], if zeroed && k == h { 0.0 } else { ga[k] });
                }
            }
            assert_eq!(a.reachable_volume_m3, b.reachable_volume_m3);
        }
        let mut table = sw.sub_index_table(Fluctuation::Spread);
        table[0][1] = 0.0;
        table[3][1] = 0.0;
        let expected = crate::ckpi::ckpi(&table, crate::ckpi::CostTransform::Reciprocal);
        let got = lower.ckpi(crate::ckpi::CostTransform::Reciprocal);
        for (e, g) in expected.ci.iter().zip(&got.ci) {
            assert!((e - g).abs() < 1e-15, "{e} {g}");
        }
        let resolved = Sweep { results: vec![lower.results[1].clone(), lower.results[2].clone()], angles: vec![0.0, 1.0], ..lower };
        assert!(resolved.with_unresolved_full_orientation_at_zero().is_none());
    }

    fn same(a: &Sweep, b: &Sweep, tol: f64) {
        assert_eq!(a.angles, b.angles);
        for (x, y) in a.sub_index_table(Fluctuation::Spread).iter().zip(b.sub_index_table(Fluctuation::Spread)) {
            for h in 0..6 {
                assert!((x[h] - y[h]).abs() <= tol * x[h].abs().max(1e-300), "{} vs {}", x[h], y[h]);
            }
        }
    }

    #[test]
    fn the_cache_serves_equal_sweeps_once() {
        let m = preset("ssrms-5m").unwrap();
        let samples = JointSamples::new(m.chain_len, 3000, 5);
        let (opts, step) = (EvalOptions::default(), 45f64.to_radians());
        let (volume, fewer) = (EvalOptions::volume_only(), samples.prefix(2000));
        let cache = SweepCache::new();
        let physical = m.physical_limits();
        let q = |samples, eval| SweepQuery { model: &m, ranges: &physical, joint: crate::JointNumber(4), samples, eval };
        let r = m.joints[3].limits;
        let never = CancelToken::new();
        let a = cache.sweep(&q(&samples, &opts), r, step, &never).unwrap();
        let b = cache.sweep(&q(&samples, &opts), r, step, &never).unwrap();
        assert!(Arc::ptr_eq(&a, &b));
        assert_eq!(cache.counts(), (1, 1));
        // A different step, evaluation or sample set is a different sweep.
        cache.sweep(&q(&samples, &opts), r, 2.0 * step, &never).unwrap();
        cache.sweep(&q(&samples, &volume), r, step, &never).unwrap();
        cache.sweep(&q(&fewer, &opts), r, step, &never).unwrap();
        assert_eq!(cache.counts(), (4, 1));
        // The cached sweep is the sweep.
        same(&a, &sweep(&q(&samples, &opts), r, step).unwrap(), 0.0);
        // A cancelled token stops a sweep that is not cached yet, and serves one that is.
        let cancelled = CancelToken::new();
        cancelled.cancel();
        assert!(matches!(cache.sweep(&q(&samples, &opts), r, 3.0 * step, &cancelled), Err(Error::Cancelled)));
        assert!(cache.sweep(&q(&samples, &opts), r, step, &cancelled).is_ok());
    }

    /// A sweep with W_OP's and W_OF's replicates serves a request without them (the same
    /// figures, with more error bars), not the other way round.
    #[test]
    fn a_sweep_with_orientation_replicates_serves_one_without() {
        let m = preset("ssrms-5m").unwrap();
        let samples = JointSamples::new(m.chain_len, 3000, 5);
        let without = EvalOptions::default();
        let with = EvalOptions { orientation_replicates: true, ..without };
        let physical = m.physical_limits();
        let q = |eval| SweepQuery { model: &m, ranges: &physical, joint: crate::JointNumber(4), samples: &samples, eval };
        let (r, step, never) = (m.joints[3].limits, 60f64.to_radians(), CancelToken::new());
        let cache = SweepCache::new();
        cache.sweep(&q(&without), r, step, &never).unwrap();
        let full = cache.sweep(&q(&with), r, step, &never).unwrap();
        // The other way round it is evaluated.
        assert_eq!(cache.counts(), (2, 0));
        let cache = SweepCache::new();
        let full_first = cache.sweep(&q(&with), r, step, &never).unwrap();
        let served_first = cache.sweep(&q(&without), r, step, &never).unwrap();
        assert_eq!(cache.counts(), (1, 1));
        assert!(Arc::ptr_eq(&full_first, &served_first));
        same(&full, &served_first, 0.0);
        // W_OF's standard error is there, and the figures are those of the sweep without.
        let plain = sweep(&q(&without), r, step).unwrap();
        same(&plain, &served_first, 0.0);
        assert!(served_first.results.iter().all(|w| w.standard_error[2].is_finite()));
        assert!(plain.results.iter().all(|w| w.standard_error[2].is_nan()));
    }

    /// A sweep reports its distinct lock angles, block by block, to the last one; an invariant
    /// sweep one unit; a cached one nothing. Whatever listens and however many threads work,
    /// the sweep is the same to the bit.
    #[test]
    fn a_sweep_reports_its_angles_and_is_the_same_with_any_sink_and_thread_count() {
        let m = preset("ssrms-5m").unwrap();
        let samples = JointSamples::new(m.chain_len, 3000, 5);
        let (opts, physical) = (EvalOptions::default(), m.physical_limits());
        let q = |joint| SweepQuery { model: &m, ranges: &physical, joint: crate::JointNumber(joint), samples: &samples, eval: &opts };
        let step = 10f64.to_radians();
        let angles = sweep_angles(m.joints[3].limits, step);
        assert!(angles.len() > 2 * ANGLE_BLOCK);
        let silent = serde_json::to_string(&sweep(&q(4), m.joints[3].limits, step).unwrap()).unwrap();
        for threads in [1, 2, 3] {
            let seen = Arc::new(Mutex::new(Vec::new()));
            let s = seen.clone();
            let progress = Progress::with_events(move |_, e| {
                if let crate::control::Event::Work { unit: "angles", done, total } = e {
                    s.lock().unwrap().push((*done, *total));
                }
            });
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let sw = pool.install(|| sweep_at_reporting(&q(4), angles.clone(), &CancelToken::new(), &progress)).unwrap();
            assert_eq!(serde_json::to_string(&sw).unwrap(), silent, "{threads} threads, with a sink");
            let taken = || std::mem::take(&mut *seen.lock().unwrap());
            let reports = taken();
            let n = angles.len() as u64;
            assert_eq!(reports.first(), Some(&(0, n)));
            assert_eq!(reports.last(), Some(&(n, n)), "the whole sweep, exactly");
            assert_eq!(reports.len(), 1 + angles.len().div_ceil(ANGLE_BLOCK), "one report per block");
            assert!(reports.windows(2).all(|w| w[1].0 > w[0].0));
            // J1 is invariant: evaluated once, one unit; served from the cache, nothing.
            let cache = SweepCache::new();
            for _ in 0..2 {
                cache.sweep_at_reporting(&q(1), angles.clone(), &CancelToken::new(), &progress).unwrap();
            }
            assert_eq!(taken(), [(0, 1), (1, 1)]);
        }
    }

    /// Locks before the first moving joint only move the frame everything is expressed in:
    /// the cache treats them as equal, and evaluating both agrees to rounding.
    #[test]
    fn locks_before_the_first_moving_joint_share_sweeps() {
        let m = preset("ssrms-5m").unwrap();
        let samples = JointSamples::new(m.chain_len, 3000, 5);
        let (a, b) = (m.locked_at(crate::JointNumber(1), 0.3).unwrap(), m.locked_at(crate::JointNumber(1), -1.2).unwrap());
        let (cache, _) = served_as_one(&a, &b, &samples);
        // A lock after the first moving joint changes the arm.
        let c = a.locked_at(crate::JointNumber(6), 0.5).unwrap();
        j4_sweep(&cache, &c, &samples);
        assert_eq!(cache.counts(), (2, 1));
    }

    /// The sweep of J4 at 45° steps, through `cache`.
    fn j4_sweep(cache: &SweepCache, m: &Model, samples: &JointSamples) -> Arc<Sweep> {
        let r = m.joints[m.moving_index(crate::JointNumber(4)).unwrap()].limits;
        let q = SweepQuery { model: m, ranges: &m.physical_limits(), joint: crate::JointNumber(4), samples, eval: &EvalOptions::default() };
        cache.sweep(&q, r, 45f64.to_radians(), &CancelToken::new()).unwrap()
    }

    /// Sweeps J4 of `a`, then of `b`, through one cache: `b`'s is served by `a`'s and agrees
    /// with evaluating `b` on its own to 1e-9. Returns the cache and the sweep.
    fn served_as_one(a: &Model, b: &Model, samples: &JointSamples) -> (SweepCache, Arc<Sweep>) {
        let cache = SweepCache::new();
        let sa = j4_sweep(&cache, a, samples);
        assert!(Arc::ptr_eq(&sa, &j4_sweep(&cache, b, samples)));
        same(&sa, &j4_sweep(&SweepCache::new(), b, samples), 1e-9);
        (cache, sa)
    }

    /// A tool roll locked at any angle is one arm: same positions, Jacobians and, with the
    /// orientation partition turning with the lock, the same orientation bins to rounding.
    #[test]
    fn tool_roll_locks_share_sweeps() {
        let m = preset("ssrms-5m").unwrap();
        let samples = JointSamples::new(m.chain_len, 3000, 5);
        let opts = EvalOptions::default();
        let (a, b) = (m.locked_at(crate::JointNumber(7), 0.0).unwrap(), m.locked_at(crate::JointNumber(7), 2.1).unwrap());
        assert!(b.locked[0].tool_roll && b.tool_roll_lock() == 2.1);
        let (cache, sa) = served_as_one(&a, &b, &samples);
        // The 6-joint arms themselves, orientation volumes included.
        let eval = |m: &Model| Evaluator::new().evaluate(m, &m.physical_limits(), &samples, &opts);
        let (ea, eb) = (eval(&a), eval(&b));
        assert!(ea.full_orientation_volume_m3 > 0.0);
        for (x, y) in [(ea.reachable_volume_m3, eb.reachable_volume_m3), (ea.full_orientation_volume_m3, eb.full_orientation_volume_m3)] {
            assert!((x - y).abs() <= 1e-9 * x, "{x} vs {y}");
        }
        // Sample by sample the orientation bins agree (but where rounding crosses a bin edge);
        // without the turned partition most differ.
        let bins = |m: &Model| {
            let mut p = Points::default();
            crate::workspace::fill_points(m, &m.physical_limits(), &samples, &opts, &mut p);
            p.bins
        };
        let mut unturned = b.clone();
        unturned.locked[0].tool_roll = false;
        let (ba, bb, bu) = (bins(&a), bins(&b), bins(&unturned));
        let differ = |x: &[u32], y: &[u32]| x.iter().zip(y).filter(|(u, v)| u != v).count();
        assert!(differ(&ba, &bb) <= 2, "{} bins differ", differ(&ba, &bb));
        assert!(differ(&ba, &bu) > samples.len() / 2);
        // J1 locked leaves other joints moving than a locked tool roll, with the same ranges.
        assert!(!Arc::ptr_eq(&sa, &j4_sweep(&cache, &m.locked_at(crate::JointNumber(1), 0.0).unwrap(), &samples)));
        // Another joint locked last is not a tool roll.
        assert!(!m.locked_at(crate::JointNumber(6), 0.5).unwrap().locked[0].tool_roll);
    }

    #[test]
    fn angles_filled_together_equal_angles_filled_alone() {
        let m = preset("ssrms-5m").unwrap();
        let samples = JointSamples::new(m.chain_len, 2 * crate::workspace::CHUNK + 13, 2);
        let basis = SweepBasis::new(&m, &m.physical_limits(), 3, &samples, &EvalOptions::default()).unwrap();
        let angles = [-2.0, -0.4, 0.0, 1.3, 2.9];
        let mut together: Vec<Points> = angles.iter().map(|_| Points::default()).collect();
        basis.fill_many(&angles, &mut together);
        for (a, t) in angles.iter().zip(&together) {
            let mut alone = Points::default();
            basis.fill(*a, &mut alone);
            assert_eq!((&alone.coords, &alone.bins, &alone.s, &alone.k, &alone.w), (&t.coords, &t.bins, &t.s, &t.k, &t.w));
        }
    }
}
