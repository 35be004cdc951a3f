//! How long a run will take, said before it starts: the configuration evaluations it will make
//! (one joint sample of an arm locked at one lock angle), each at a cost measured once on the
//! project's 2-core machine (docs/PERFORMANCE.md, "Estimated run times"). A rough figure —
//! the machine's load alone moves it by ±30 %, and how many passes an iteration takes or how
//! many sweeps a cache serves is guessed — meant for a note such as "this run will take about
//! 12 min", never for refusing a run (compare [`Settings::validate`]'s memory check).
//!
//! Counted: the sweeps of joints that are not invariant (an invariant sweep is one
//! evaluation of N samples) at the criterion's cost; what the caches serve is left out where
//! it is known (release-mode passes after the first, the study's shared sweeps).

use crate::criterion::{Criterion, Measure};
use crate::model::Model;
use crate::paper::PaperOptions;
use crate::settings::{Method, Mode, PreventionSettings, Settings, Task};
use crate::strategy::Scenario;
use crate::sweep::{invariance, sweep_angles, Invariance};
use crate::workspace::EvalOptions;

/// Core time of one evaluation inside a sweep with every index, nanoseconds, for an arm of 6
/// moving joints once the swept joint is locked (6 × 6 Jacobians); it scales with the square
/// of that number (the singular values dominate). Measured: `kinfault limits --criterion
/// ckpi:0.006 --mode release --step 3` at N = 200,000 (5 sweeps of 120 angles) takes 7.7 s on
/// 2 cores, 128 ns of core time per evaluation; the depth-2 map's 6 × 5 Jacobians ≈ 85 ns.
pub const NS_PER_INDEXED_EVALUATION: f64 = 130.0;
/// Core time of one evaluation for a volume (positions and their estimate), nanoseconds:
/// `kinfault limits --criterion volume:1500 --mode release` at N = 200,000 (5 sweeps of 360
/// angles) takes 2.7 s on 2 cores, 15 ns per evaluation.
pub const NS_PER_POSITION_EVALUATION: f64 = 15.0;
/// What the orientation bins add to an evaluation without indices, nanoseconds.
pub const NS_PER_ORIENTATION_EVALUATION: f64 = 15.0;
/// How much longer an evaluation with W_OP's and W_OF's jackknife replicates
/// (`EvalOptions::orientation_replicates`) takes: `sweep --joint 4 --step 6` took 4.2 s of
/// user time without and 9.2 s with them (docs/PERFORMANCE.md).
pub const ORIENTATION_REPLICATES_FACTOR: f64 = 2.2;
/// What deciding W_OF's boundary by IK (`EvalOptions::orientation_ik`) adds to an
/// evaluation, nanoseconds: Fig. 8's CKPI limits (`limits --criterion ckpi:0.006 --mode
/// release --step 3 --orientation-ik`, sweeps of J2–J6, 600 lock angles) took 797 s on 2 cores
/// at N = 200,000 once a trial step's pose and Jacobian were computed once (2026-12-18; 1,032 s
/// inside `paper --orientation-ik` before; 8 s without IK; docs/PERFORMANCE.md),
/// 2 × 797 s / (600 × 200,000) ≈ 13,300, less the rest of the evaluation. The locks differ:
/// `sweep --joint 4 --step 9 --orientation-ik` took 32.7 s before the change, 8,200 per
/// evaluation.
pub const NS_PER_IK_EVALUATION: f64 = 13_200.0;
/// What deciding W_OP's boundary by IK too (`EvalOptions::partial_orientation_ik`) adds,
/// nanoseconds: `sweep --joint 4 --step 9` with both decided at N = 200,000 took 846 s on 2
/// cores, 2 × 846 s / (40 × 200,000) = 211,000, less W_OF's part (measured before a trial
/// step's pose and Jacobian were computed once, which took a fifth of IK's instructions off).
pub const NS_PER_PARTIAL_IK_EVALUATION: f64 = 207_000.0;
/// The N at which the IK figures above were measured. IK decides cells, not samples: the grid
/// keeps about 2.5·N^(2/3) cells occupied (docs/ESTIMATORS.md, "Reachable volume"), so IK's
/// work per sample scales as (N₀/N)^(1/3). Measured 2026-12-25: `sweep --joint J --step 45
/// --samples 20000` for J = 2…6 took 22.2 s of CPU, 27.8 µs per evaluation (2 quiet cores);
/// at N₀ the same sweeps took 84.2 s, 10.5 µs per evaluation: 2.6 times less (10^(1/3) =
/// 2.15).
pub const IK_REFERENCE_SAMPLES: f64 = 200_000.0;
/// Passes' worth of sweeps a maintain-mode iteration is assumed to take (the paper's Fig. 7
/// takes 3 passes, Fig. 6 stops in its second; both take about two passes' time, their later
/// sweeps over narrower ranges).
const MAINTAIN_PASSES: usize = 2;

/// Work a run will do.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Work {
    /// Configuration evaluations.
    pub evaluations: f64,
    /// Their core time, nanoseconds.
    pub core_ns: f64,
}

impl std::ops::Add for Work {
    type Output = Work;
    fn add(self, o: Work) -> Work {
        Work { evaluations: self.evaluations + o.evaluations, core_ns: self.core_ns + o.core_ns }
    }
}

impl std::ops::Sub for Work {
    type Output = Work;
    fn sub(self, o: Work) -> Work {
        Work { evaluations: self.evaluations - o.evaluations, core_ns: self.core_ns - o.core_ns }
    }
}

impl std::ops::Mul<f64> for Work {
    type Output = Work;
    fn mul(self, k: f64) -> Work {
        Work { evaluations: self.evaluations * k, core_ns: self.core_ns * k }
    }
}

impl Work {
    /// `evaluations` evaluations, on `samples` joint samples each, of an arm of `dof` moving
    /// joints computing what `eval` asks.
    pub fn evaluations(evaluations: f64, samples: usize, dof: usize, eval: &EvalOptions) -> Work {
        let ns = if eval.indices {
            NS_PER_INDEXED_EVALUATION * (dof as f64 / 6.0).powi(2)
        } else {
            NS_PER_POSITION_EVALUATION + if eval.orientation { NS_PER_ORIENTATION_EVALUATION } else { 0.0 }
        };
        let ns = if eval.orientation && eval.orientation_replicates { ns * ORIENTATION_REPLICATES_FACTOR } else { ns };
        let ik = eval.orientation && eval.orientation_ik && dof >= 6;
        let ik_per_sample = (IK_REFERENCE_SAMPLES / samples.max(1) as f64).cbrt();
        let ns = if ik { ns + ik_per_sample * NS_PER_IK_EVALUATION } else { ns };
        let ns = if ik && eval.partial_orientation_ik { ns + ik_per_sample * NS_PER_PARTIAL_IK_EVALUATION } else { ns };
        Work { evaluations, core_ns: evaluations * ns }
    }

    /// Wall time on `threads` worker threads, seconds (perfect scaling).
    pub fn seconds(&self, threads: usize) -> f64 {
        self.core_ns * 1e-9 / threads.max(1) as f64
    }
}

/// The sweep of moving joint `i` of `model` over its physical range at the settings' Δq,
/// computing what `criterion` needs.
pub fn sweep(model: &Model, i: usize, settings: &Settings, criterion: &Criterion) -> Work {
    let angles = sweep_angles(model.joints[i].limits, settings.step).len();
    let angles = if invariance(model, i) == Invariance::None { angles } else { 1 };
    let eval = criterion.eval_options(&settings.eval);
    Work::evaluations((angles * settings.samples) as f64, settings.samples, model.dof().saturating_sub(1), &eval)
}

/// `kinfault workspace`: one evaluation at N, N/4 and N/2 (its convergence record), computing
/// what [`crate::document::WorkspaceReport::eval_options`] asks (W_OP decided by IK too when
/// W_OF is).
pub fn workspace(model: &Model, settings: &Settings) -> Work {
    Work::evaluations(
        1.75 * settings.samples as f64,
        settings.samples,
        model.dof(),
        &crate::document::WorkspaceReport::eval_options(settings),
    )
}

/// One sweep of every moving joint of `model` that is not invariant; with `locked` > 0, of an
/// arm made from `model` by locking `locked` more of those joints (as many sweeps fewer, of
/// `model`'s mean length, each with a Jacobian of as many columns fewer).
fn all_sweeps(model: &Model, settings: &Settings, criterion: &Criterion, locked: usize) -> Work {
    let swept: Vec<usize> = (0..model.dof()).filter(|&i| invariance(model, i) == Invariance::None).collect();
    if locked == 0 || swept.is_empty() {
        return swept.iter().fold(Work::default(), |w, &i| w + sweep(model, i, settings, criterion));
    }
    let angles = swept.iter().map(|&i| sweep_angles(model.joints[i].limits, settings.step).len()).sum::<usize>() / swept.len();
    let dof = model.dof().saturating_sub(1 + locked);
    let one = Work::evaluations((angles * settings.samples) as f64, settings.samples, dof, &criterion.eval_options(&settings.eval));
    one * swept.len().saturating_sub(locked) as f64
}

/// How many passes of sweeps a prevention solve evaluates (the caches serve release mode's
/// later passes).
fn passes(task: &Task, prevention: &PreventionSettings) -> f64 {
    match (prevention.method.resolve(task.mode, &task.criterion), task.mode) {
        (Method::SinglePass, _) | (_, Mode::Release) => 1.0,
        _ => MAINTAIN_PASSES.min(prevention.max_iterations) as f64,
    }
}

/// `kinfault limits`: the artificial limits of `model` for `task`.
pub fn limits(model: &Model, task: &Task, prevention: &PreventionSettings, settings: &Settings) -> Work {
    all_sweeps(model, settings, &task.criterion, 0) * passes(task, prevention)
}

/// `kinfault threshold`: one sweep of every moving joint with every index.
pub fn threshold(model: &Model, settings: &Settings) -> Work {
    all_sweeps(model, settings, &Criterion::CKPI, 0)
}

/// `kinfault cope`: the limits, then per event the new arm's limits (the failed joint's
/// sweep is the last solve's).
pub fn cope(model: &Model, scenario: &Scenario, settings: &Settings) -> Work {
    let s = scenario.settings(settings);
    let solve = |locked| all_sweeps(model, &s, &scenario.task.criterion, locked) * passes(&scenario.task, &scenario.prevention);
    (0..=scenario.events.len()).fold(Work::default(), |w, k| w + solve(k))
}

/// `kinfault tolerance`: the healthy arm's sweeps, and at depth 2 those of every state one
/// failure leaves, each run of the map; the cache shares release mode's. The map runs twice,
/// with and without artificial limits: their free-swinging states are the same (the lock
/// angle is the optimum over the physical range either way), their locked ones differ (the
/// worst angle inside the limits in force, or over the whole range), so three states per
/// joint. Counted so, the paper's map evaluates 89 sweeps; it reports 101 (the states whose
/// failed joint was invariant keep one sweep more).
pub fn tolerance(model: &Model, task: &Task, prevention: &PreventionSettings, depth: usize, settings: &Settings) -> Work {
    let crit = &task.criterion;
    let first = all_sweeps(model, settings, crit, 0);
    let second = if depth >= 2 { all_sweeps(model, settings, crit, 1) * (3 * model.dof()) as f64 } else { Work::default() };
    let runs = if task.mode == Mode::Release { 1.0 } else { 2.0 };
    (first + second) * (runs * passes(task, prevention))
}

/// `kinfault paper`: the study's limit cases (the paper's Fig. 5 sweeps are its Fig. 4's), the
/// coping scenario, Fig. 10's sweep (with W_OP's and W_OF's replicates, serving the first CKPI
/// case's sweep of its joint) and the map. Absolute
/// volume thresholds scaled to the arm do not change the count.
pub fn paper(model: &Model, o: &PaperOptions) -> Work {
    let ckpi = o.settings.with_step(o.ckpi_step);
    let mut w = Work::evaluations(o.settings.samples as f64, o.settings.samples, model.dof(), &o.settings.eval);
    let mut release = Vec::new();
    for &Task { criterion, mode } in &o.study.limit_cases {
        let settings = if criterion.measure == Measure::Ckpi { &ckpi } else { &o.settings };
        // In release mode a constant and a ratio of one measure share their sweeps.
        if mode == Mode::Release {
            if release.contains(&criterion.measure) {
                continue;
            }
            release.push(criterion.measure);
        }
        w = w + limits(model, &Task::new(criterion, mode), &o.prevention, settings);
    }
    let task = o.study.scenario;
    let scenario = if task.criterion.measure == Measure::Ckpi { &ckpi } else { &o.settings };
    // The scenario: the limits after each of its events (its first limits are a case's).
    for k in 1..=o.study.events.len() {
        w = w + all_sweeps(model, scenario, &task.criterion, k);
    }
    if let Some(i) = model.moving_index(o.study.analysis_joint) {
        let mut analysis = ckpi.clone();
        analysis.eval.orientation_replicates = analysis.eval.replicates;
        w = w + sweep(model, i, &analysis, &Criterion::CKPI);
        // It serves the first CKPI case's sweep of that joint (`paper::run`).
        if o.study.limit_cases.iter().any(|t| t.criterion.measure == Measure::Ckpi) {
            w = w - sweep(model, i, &ckpi, &Criterion::CKPI);
        }
    }
    if o.tolerance_depth > 0 {
        // Its first level is the case's with the scenario's task.
        w = w + tolerance(model, &task, &o.prevention, o.tolerance_depth, scenario) - all_sweeps(model, scenario, &task.criterion, 0);
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::preset;

    /// The estimates of the measured runs of docs/PERFORMANCE.md land near their times.
    #[test]
    fn estimates_of_measured_runs_are_near_their_times() {
        let m = preset("ssrms-5m").unwrap();
        let ckpi = Settings { step: 3f64.to_radians(), ..Default::default() };
        let t = |w: Work| w.seconds(2);
        let release = |spec: &str| Task::new(Criterion::parse(spec).unwrap(), Mode::Release);
        let p = PreventionSettings::default();
        assert!((6.0..10.0).contains(&t(limits(&m, &release("ckpi:0.006"), &p, &ckpi))));
        assert!((2.0..3.5).contains(&t(limits(&m, &release("volume:1500"), &p, &Settings::default()))));
        // The depth-2 map: measured 131–143 s on a quiet VM (2026-12-17; 184–197 s under
        // load), the whole job 160–172 s (248–265 s under load); estimated 99 and 121 s,
        // within the module's ±30 % of the quiet runs.
        let map = t(tolerance(&m, &release("ckpi:0.006"), &p, 2, &ckpi));
        assert!((0.7 * 131.0..143.0).contains(&map), "{map}");
        let closing =
            PaperOptions { settings: Settings { eval: EvalOptions::default(), ..PaperOptions::default().settings }, ..Default::default() };
        assert!(!closing.settings.eval.orientation_ik);
        let all = t(paper(&m, &closing));
        assert!((0.7 * 160.0..172.0).contains(&all), "{all}");
        let study = t(paper(&m, &PaperOptions { tolerance_depth: 0, ..closing.clone() }));
        assert!((10.0..35.0).contains(&study), "{study}");
        // The default job, W_OF by IK: measured 970 s (2026-12-18) and 755 s (2026-12-25).
        let by_ik = t(paper(&m, &PaperOptions::default()));
        assert!((0.7 * 755.0..1.3 * 970.0).contains(&by_ik), "{by_ik}");
        // Fig. 8's CKPI limits with W_OF decided by IK: measured 797 s (2026-12-18; J4's
        // sweep, the cheapest lock, 32.7 s at Δq = 9° before); with W_OP too (a criterion on
        // W_OP), J4 at Δq = 9°: 846 s before W_OF's misses were confirmed.
        let ik = Settings { eval: EvalOptions { orientation_ik: true, ..ckpi.eval.clone() }, ..ckpi.clone() };
        let ik_limits = t(limits(&m, &release("ckpi:0.006"), &p, &ik));
        assert!((0.7 * 797.0..1.3 * 797.0).contains(&ik_limits), "{ik_limits}");
        let wop = Criterion::parse("partial-orientation-volume:1000").unwrap();
        let ik9 = Settings { step: 9f64.to_radians(), ..ik.clone() };
        let wop_sweep = t(sweep(&m, 3, &ik9, &wop));
        assert!((600.0..1200.0).contains(&wop_sweep), "{wop_sweep}");
        // `workspace`, IK its default: measured 13.1 s healthy and 32.2 s with J4 locked at
        // 90° (2026-12-18); the closing 0.1 s.
        let ws = |eval: EvalOptions| t(workspace(&m, &Settings { eval, ..Default::default() }));
        let by_ik = ws(EvalOptions { orientation_ik: true, ..Default::default() });
        assert!((0.7 * 13.1..1.3 * 32.2).contains(&by_ik), "{by_ik}");
        assert!(ws(EvalOptions::default()) < 0.5);
        // IK's cost per sample grows as N falls: `sweep --joint J --step 45` for J = 2…6 took
        // 22.2 s of CPU at N = 20,000 and 84.2 s at 200,000 (2026-12-25).
        let ik45 = |samples: usize| {
            let s = Settings {
                samples,
                step: 45f64.to_radians(),
                eval: EvalOptions { orientation_ik: true, ..Default::default() },
                ..Default::default()
            };
            (1..6).map(|i| sweep(&m, i, &s, &Criterion::CKPI).seconds(1)).sum::<f64>()
        };
        for (samples, cpu) in [(20_000, 22.2), (200_000, 84.2)] {
            let e = ik45(samples);
            assert!((0.7 * cpu..1.3 * cpu).contains(&e), "N {samples}: {e} s against {cpu} s");
        }
        // Linear in N.
        let big = PaperOptions { settings: Settings { samples: 2_000_000, ..closing.settings.clone() }, ..closing };
        assert!((t(paper(&m, &big)) / all - 10.0).abs() < 0.1);
    }
}
