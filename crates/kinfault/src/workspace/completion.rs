//! Inverse kinematics decides W_OP's and W_OF's boundaries cell by cell (docs/DEFINITIONS.md
//! §6; docs/ESTIMATORS.md, "Orientation workspaces").
//!
//! The closing judges a cell by the samples of a window around it: the window sets the
//! statistics, but its verdict is about the window, and a bin counts as reached when any
//! orientation in it is, so near W_OF's boundary a cell passes that misses a set of
//! orientations smaller than a bin (+8.7 % on the 6R shell; on `ssrms-5m` with J4 locked,
//! whose dexterous set is empty, 180–220 m³), and a window pools the orientations of all its
//! positions, which together reach half of SO(3) where no single one does (W_OP +4.4 % on the
//! 6R arm, +24 % on `ssrms-5m` with J4 locked). A cell's own samples are far too few to judge
//! it (a few dozen against M ≈ √N / 3 bins), so inverse kinematics does, at the cell's
//! centre: the centre reaches a *test orientation* (one of K = M rotations of a
//! super-Fibonacci spiral, the same at every cell) when some configuration inside the limits
//! puts the tool point within a hundredth of half a cell of it with its orientation within a
//! hundredth of r_K of the test orientation (r_K: the radius of a ball holding 1/K of SO(3)). IK
//! only proposes: its solution's point is computed as [`super::fill_points`] computes a
//! sample's, and checked. A W_OF pair IK misses is tried again from further random starts
//! before it counts ([`CONFIRM_STARTS`]): on a locked arm many first misses are IK's. A cell
//! is in W_OF when its centre reaches every test orientation, in W_OP when it reaches at
//! least τ_P of them (decided from a random share of them when
//! that settles it, [`Completion::cell_is_partial`]). Judging the centre, not "some point of
//! the cell", matters: where the orientations reached change fast with the position (a
//! locked arm), the points of a cell together reach every test orientation although none of
//! them does (judged so, the locked `ssrms-5m` kept 113 m³ at N = 200,000 and 62 m³ at 3.2 M,
//! falling with every refinement).
//!
//! Only the cells where the closing's verdict can be wrong are decided this way: starting
//! from the closing's boundary of the set (its cells with a neighbour with samples outside
//! it, and those neighbours), each decided cell whose verdict differs from the closing's puts
//! its neighbours on the boundary in turn, until it holds; W_OP first where the answer uses
//! it (`EvalOptions::partial_orientation_ik`), then W_OF inside the W_OP that results. Cells are decided in waves, in parallel, each from random numbers
//! seeded by the cell and the orientation, so the result does not depend on the thread count.

use super::points::Frame;
use crate::ik::{self, IkOptions, IkScratch};
use crate::kinematics::{Chain, Pose, M3, V3};
use crate::model::{JointRange, Model};
use crate::sampling::JointSamples;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::f64::consts::PI;
use std::ops::AddAssign;

/// What the completion of one evaluation did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct CompletionStats {
    /// Cells decided by IK.
    pub cells: usize,
    /// Of them, cells in W_OF.
    pub cells_full: usize,
    /// (cell, test orientation) pairs IK was asked to decide (a cell's decision stops at its
    /// first pair without a solution).
    pub pairs: usize,
    /// Of them, shown reachable.
    pub reached: usize,
    /// IK solves run.
    pub solves: usize,
    /// W_OF's pairs missed and tried again (with 15 more random starts) in deciding W_OF (not
    /// in its resolution check), and of them those reached then: misses of the first try that
    /// were IK's, not the arm's.
    pub confirmations: usize,
    /// See `confirmations`.
    pub overturned: usize,
    /// W_OF by the closing alone, m³, for comparison.
    pub closing_m3: f64,
    /// Cells whose membership of W_OP IK decided.
    pub partial_cells: usize,
    /// Of them, cells in W_OP.
    pub partial_cells_in: usize,
    /// W_OP by the closing alone, m³, for comparison.
    pub closing_partial_m3: f64,
    /// W_OF's cells re-decided on 2K test orientations ([`Resolution`]).
    pub resolution_cells: usize,
    /// Of them, cells that missed one.
    pub resolution_missed: usize,
    /// IK solves those re-decisions ran (counted in `solves` too).
    pub resolution_solves: usize,
    /// Their wall time, s (counted in `seconds` too).
    pub resolution_seconds: f64,
    /// Wall time of the completion, s.
    pub seconds: f64,
}

impl AddAssign for CompletionStats {
    fn add_assign(&mut self, o: Self) {
        self.cells += o.cells;
        self.cells_full += o.cells_full;
        self.pairs += o.pairs;
        self.reached += o.reached;
        self.solves += o.solves;
        self.confirmations += o.confirmations;
        self.overturned += o.overturned;
        self.closing_m3 += o.closing_m3;
        self.partial_cells += o.partial_cells;
        self.partial_cells_in += o.partial_cells_in;
        self.closing_partial_m3 += o.closing_partial_m3;
        self.resolution_cells += o.resolution_cells;
        self.resolution_missed += o.resolution_missed;
        self.resolution_solves += o.resolution_solves;
        self.resolution_seconds += o.resolution_seconds;
        self.seconds += o.seconds;
    }
}

/// How much of W_OF decided at K test orientations a finer test set would drop: its cells (or
/// 256 of them, `RESOLUTION_CELLS`, drawn with probability proportional to their volume)
/// re-decided on the 2K rotations of a super-Fibonacci spiral of twice the size. W_OF by IK
/// converges from above as K grows (a cell that misses a set of orientations smaller than the
/// tests' spacing passes at K); where the dexterous set nearly vanishes it converges slowly
/// (`ssrms-5m` with J6 locked at 0°: 677 m³ at K = 144, a point-wise reference 275 m³ at
/// K = 300), and the share lost from K to 2K is the measure of it (docs/ESTIMATORS.md,
/// "Resolution in K").
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Resolution {
    /// The finer test set's size, 2K.
    pub test_orientations: usize,
    /// W_OF's lattice cells.
    pub full_cells: usize,
    /// Of them, re-decided on the finer set (all, or 256 drawn by volume).
    pub cells: usize,
    /// Of those, cells that missed one of its orientations.
    pub missed: usize,
    /// The share of W_OF's volume they stand for: the volume share of the cells missed when
    /// all were re-decided (exact), else `missed / cells`.
    pub loss: f64,
    /// Its 95 % interval (Wilson; the share itself when every cell was re-decided).
    pub loss_interval: [f64; 2],
    /// Whether W_OF is resolved at K: the interval's lower end is within
    /// [`crate::ckpi::FULL_ORIENTATION_IK_BIAS_BOUND`]. When it is not, W_OF at K is an upper
    /// bound whose bias is not known, and its bias bound is the whole estimate.
    pub resolved: bool,
}

impl Resolution {
    /// The check in words: "W_OF resolved in K = 144: 1 of 256 of its 6446 cells miss one of
    /// 2K = 288 test orientations (a volume share of 0.4 %, 95 % interval 0.1–2.2 %)".
    pub fn describe(&self) -> String {
        let of = if self.cells == self.full_cells {
            format!("{} of its {} cells", self.missed, self.full_cells)
        } else {
            format!("{} of {} of its {} cells", self.missed, self.cells, self.full_cells)
        };
        let [lo, hi] = self.loss_interval.map(|x| 100.0 * x);
        // Every cell re-decided: the share is exact.
        let share = if self.cells == self.full_cells {
            format!("a volume share of {:.1} %", 100.0 * self.loss)
        } else {
            format!("a volume share of {:.1} %, 95 % interval {lo:.1}–{hi:.1} %", 100.0 * self.loss)
        };
        let verdict = if self.resolved { "resolved" } else { "NOT resolved" };
        let mut t = format!(
            "W_OF {verdict} in K = {}: {of} miss one of 2K = {} test orientations ({share})",
            self.test_orientations / 2,
            self.test_orientations
        );
        if !self.resolved {
            t += &format!(
                "; more than W_OF's bias bound of {:.0} %: W_OF at K is an upper bound whose bias is not known (its bias bound is \
                 the whole estimate)",
                100.0 * crate::ckpi::FULL_ORIENTATION_IK_BIAS_BOUND
            );
        }
        t
    }
}

/// W_OF's cells [`Resolution`] re-decides at most: enough that a share of 8 % lost is told
/// from 3 % (the Wilson interval of 0 missed of 256 reaches 1.5 %, of 20 missed 5.1–11.8 %);
/// the cells that stay reach their pairs from seeds in a solve or two, so it costs 1–3 % of
/// the completion (docs/PERFORMANCE.md).
pub(super) const RESOLUTION_CELLS: usize = 256;

/// Samples of the window whose orientation lies in the pair's bin, nearest the cell first,
/// that seed its solves: each is a configuration a few cells away with an orientation within
/// a bin's width of the target, so the solve is a short, local one on a branch of solutions
/// the arm is known to reach.
pub(super) const SEEDS: usize = 3;

/// Random configurations inside the limits that start further solves to the pair's target:
/// the branch that reaches it may not be the seeds' (measured on `ssrms-5m` with J4 locked,
/// where about a third of the pairs the seeds miss are reached from random starts).
const RANDOM_STARTS: usize = 6;

/// Random starts with which a pair of W_OF missed by the first try ([`RANDOM_STARTS`]) is tried
/// again (not from its seeds: a solve is deterministic) before W_OF loses the cell: the first
/// try's misses were IK's, not the arm's, often enough on a locked arm to matter. Measured on `ssrms-5m` at
/// N = 200,000 (2026-12-17; docs/ESTIMATORS.md, "Resolution in K"): 40 starts without giving
/// up for every pair put W_OF at 3,672 m³ with J3 locked at −45° (3,518 without) and at
/// 1,111 with J5 at −45° (931). Confirming the misses with 15 starts gives the same figures
/// (3,670.5; 1,110.2, giving up or not) at 1.0–1.1× the IK time of one evaluation, against
/// 1.6–2× with 40 starts without giving up.
const CONFIRM_STARTS: usize = 15;

/// A pair is reached when the tool point is within this share of the cell's half-width of
/// the cell's centre: the centre, to a tolerance far below the cell.
const POSITION_SHARE: f64 = 0.01;

/// Iterations per solve (rejected steps included): a reachable target within the tolerances
/// is met in 5–20 from a seed; 40 left a fifth of the pairs that 500 random starts reach
/// unreached on `ssrms-5m` with J4 locked.
const ITERATIONS: usize = 100;

/// A solve gives up when its error's energy has not fallen below [`PROGRESS_RATIO`] of its
/// value [`PROGRESS_WINDOW`] iterations before: a start that has settled in a local minimum
/// away from the target. Nine in ten solves fail (most pairs a cell misses are unreachable,
/// and each is tried from every start), and without this they ran 65 iterations on average,
/// 97 % of the iterations. Measured on `ssrms-5m` at N = 50,000 (2026-12-17): IK time 17.5 →
/// 6.5 s with J4 locked at 90° (W_OP 1,138.04 m³ both), 5.9 → 2.1 s healthy (W_OF 4,016 →
/// 4,012 m³, two cells of 1,227 lost; W_OP the same within 0.1 %); a ratio of 0.5 lost more.
const PROGRESS_WINDOW: usize = 10;

/// See [`PROGRESS_WINDOW`].
const PROGRESS_RATIO: f64 = 0.8;

/// A pair is reached when the tool's orientation is within this share of r_K of the test
/// orientation (0.1 gave the same figures on the 6R shell and the locked `ssrms-5m`, judged
/// against the bins' centres).
const ORIENTATION_SHARE: f64 = 0.01;

/// The model, limits and samples an evaluation's completion solves over: shared by the
/// threads, each with its own [`Solver`].
pub(crate) struct Completion<'a> {
    chain: Chain,
    /// The first moving joint's origin: points are in its frame, the solver in the base's.
    base: Pose,
    base_inv: Pose,
    frame: Frame,
    ranges: &'a [JointRange],
    cols: Vec<&'a [f64]>,
    seed: u64,
    /// The test orientations (in the points' frame) and each one's bin.
    tests: Vec<(M3, u32)>,
    /// The 2K test orientations of [`Resolution`], in the same form (tried by index).
    finer: Vec<(M3, u32)>,
    /// Radius of the ball of SO(3) with 1/K of its volume (K test orientations), rad.
    test_radius: f64,
    /// The order the test orientations are tried in: those missed most often by the cells of
    /// the waves so far first ([`Completion::count_misses`]), so a cell outside W_OF meets its
    /// miss after few solves. The verdicts do not depend on it, only the cost: 40 % less IK
    /// time on `ssrms-5m` with J4 locked (1.65 → 1.01 s at N = 200,000), the same within the
    /// noise of the timings elsewhere.
    order: Vec<u32>,
    misses: Vec<u32>,
    pub(super) stats: CompletionStats,
    /// The resolution check of the last W_OF decided ([`Resolution`]).
    pub(super) resolution: Option<Resolution>,
}

/// Keys the random numbers of [`Resolution`]'s test orientations apart from the K's (an
/// index's top bit: K < 2³⁰).
const FINER_KEY: u32 = 1 << 31;

/// Test orientations a cell's share is judged on before [`Completion::cell_is_partial`] may
/// decide it from a confidence interval.
const MIN_PARTIAL_TESTS: usize = 20;

/// z of the Wilson interval on a cell's share that decides its membership of W_OP before
/// every test orientation is tried: a cell whose share of K lies a few hundredths from τ_P or
/// more is decided right with probability ≳ 99.7 % at each look.
const PARTIAL_Z: f64 = 3.0;

/// One thread's scratch for [`Completion::cell_is_full`] and [`Completion::cell_is_partial`].
pub(super) struct Solver {
    scratch: IkScratch,
    q0: Vec<f64>,
    /// A cell's order of the test orientations.
    order: Vec<u32>,
}

impl<'a> Completion<'a> {
    /// The completion of an evaluation of `model` over `ranges` on `samples`, whose points are
    /// in `frame`.
    pub(crate) fn new(model: &Model, ranges: &'a [JointRange], samples: &'a JointSamples, frame: Frame) -> Self {
        let chain = Chain::new(model);
        let base = Pose::from_isometry(&model.joints[0].origin);
        // (θ − sin θ)/π is the share of SO(3) within angle θ of a rotation (Haar measure).
        // As many test orientations as bins: both refine as N grows.
        let k = frame.partition.bins();
        let test_radius = bisect(|t| (t - t.sin()) / PI - 1.0 / k as f64, 0.0, PI);
        let binned = |n| -> Vec<(M3, u32)> {
            super_fibonacci(n)
                .into_iter()
                .map(|r| {
                    let pose = Pose { r, p: [0.0; 3] };
                    (r, frame.point_of(&pose).1)
                })
                .collect()
        };
        let (tests, finer) = (binned(k), binned(2 * k));
        Completion {
            chain,
            base,
            base_inv: base.inverse(),
            frame,
            ranges,
            cols: model.joints.iter().map(|j| samples.column(j.number)).collect(),
            seed: samples.seed(),
            order: (0..k as u32).collect(),
            misses: vec![0; k],
            tests,
            finer,
            test_radius,
            stats: CompletionStats::default(),
            resolution: None,
        }
    }

    /// Scratch for one thread.
    pub(super) fn solver(&self) -> Solver {
        Solver { scratch: IkScratch::new(&self.chain), q0: vec![0.0; self.chain.dof()], order: Vec::new() }
    }

    /// Whether the centre of the cell `center ± half` reaches at least τ_P (`tau`) of the test
    /// orientations ([`Completion::reaches`]), the cell being in W_OP then. The tests are tried
    /// in an order of the cell's own (a shuffle seeded by `cell`), so after n of them the share
    /// reached is that of a sample drawn without replacement from the K; the cell is decided
    /// as soon as the count settles it (τ_P·K reached, or more than (1 − τ_P)·K missed) or,
    /// from [`MIN_PARTIAL_TESTS`] tests on, as soon as the Wilson interval of z = [`PARTIAL_Z`]
    /// (widened by nothing for sampling without replacement, so conservative) lies on one side
    /// of τ_P. Cells far from τ_P are decided after a few dozen tests; those whose share is
    /// within a few hundredths of it may go either way, which moves W_OP by a part of the
    /// volume where the share is that close to τ_P (docs/ESTIMATORS.md). `seeds` as for
    /// [`Completion::cell_is_full`]; a pair's solves are the same in both.
    pub(super) fn cell_is_partial(
        &self,
        s: &mut Solver,
        (center, half, cell): ([f64; 3], f64, u32),
        tau: f64,
        seeds: impl Fn(u32, &mut [usize; SEEDS]) -> usize,
    ) -> (bool, CompletionStats) {
        use rand::seq::SliceRandom;
        let k = self.tests.len();
        let need = ((tau * k as f64).ceil() as usize).clamp(1, k);
        let mut st = CompletionStats { partial_cells: 1, ..Default::default() };
        let point = self.frame.position_of(center);
        let mut order = std::mem::take(&mut s.order);
        order.clear();
        order.extend(0..k as u32);
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(self.seed ^ (u64::from(cell) + 1).wrapping_mul(0xD1B5_4A32_D192_ED03)));
        let mut hit = 0;
        let mut verdict = None;
        for &t in &order {
            hit += usize::from(self.pair_reached(s, (center, half, point, cell), (&self.tests, t, 0, false), &seeds, &mut st));
            let tried = st.pairs;
            verdict = if hit >= need {
                Some(true)
            } else if tried - hit > k - need {
                Some(false)
            } else if tried >= MIN_PARTIAL_TESTS {
                let (lo, hi) = wilson_interval(hit, tried, PARTIAL_Z);
                (lo > tau).then_some(true).or((hi < tau).then_some(false))
            } else {
                None
            };
            if verdict.is_some() {
                break;
            }
        }
        s.order = order;
        st.reached = hit;
        let is_in = verdict.unwrap_or(hit >= need);
        st.partial_cells_in = usize::from(is_in);
        (is_in, st)
    }

    /// Whether the centre of the cell `center ± half` (m, along each axis of the points'
    /// coordinates) reaches every test orientation, tried in [`Completion::order`], until one
    /// is not reached ([`Completion::reaches`]): `None` when it reaches all, else the one
    /// missed. `seeds(b, out)` writes the samples that seed the solves of a test orientation in
    /// bin b ([`SEEDS`]) and returns how many; `cell` is the cell's index, which seeds the
    /// random numbers (with the test orientation's index, so a pair's verdict does not depend
    /// on the order). A miss is tried again before it counts ([`CONFIRM_STARTS`]): confirming
    /// only the cells the closing puts in W_OF cost as much on a sweep of J4 and lost 1–5 % of
    /// W_OF with J3 or J5 locked.
    pub(super) fn cell_is_full(
        &self,
        s: &mut Solver,
        cell: ([f64; 3], f64, u32),
        seeds: impl Fn(u32, &mut [usize; SEEDS]) -> usize,
    ) -> (Option<u32>, CompletionStats) {
        self.first_miss(s, cell, (&self.tests, self.order.iter().copied(), 0), seeds)
    }

    /// [`Completion::cell_is_full`] on the 2K test orientations of [`Resolution`], by index:
    /// whether the cell stays in W_OF when its test orientations double.
    pub(super) fn cell_is_full_finer(
        &self,
        s: &mut Solver,
        cell: ([f64; 3], f64, u32),
        seeds: impl Fn(u32, &mut [usize; SEEDS]) -> usize,
    ) -> (bool, CompletionStats) {
        let (missed, st) = self.first_miss(s, cell, (&self.finer, 0..self.finer.len() as u32, FINER_KEY), seeds);
        (missed.is_none(), st)
    }

    /// The size of [`Resolution`]'s test set, 2K.
    pub(super) fn finer_tests(&self) -> usize {
        self.finer.len()
    }

    /// The seed of the evaluation's samples, which seeds the completion's random numbers.
    pub(super) fn seed(&self) -> u64 {
        self.seed
    }

    /// The first of `tests` (in `order`; `tag` keys their random numbers apart from another
    /// set's) the cell misses, as [`Completion::cell_is_full`] says.
    fn first_miss(
        &self,
        s: &mut Solver,
        (center, half, cell): ([f64; 3], f64, u32),
        (tests, order, tag): (&[(M3, u32)], impl IntoIterator<Item = u32>, u32),
        seeds: impl Fn(u32, &mut [usize; SEEDS]) -> usize,
    ) -> (Option<u32>, CompletionStats) {
        let mut st = CompletionStats { cells: 1, ..Default::default() };
        let point = self.frame.position_of(center);
        for t in order {
            if !self.pair_reached(s, (center, half, point, cell), (tests, t, tag, true), &seeds, &mut st) {
                return (Some(t), st);
            }
            st.reached += 1;
        }
        st.cells_full = 1;
        (None, st)
    }

    /// Whether the cell (`center`, `half`, its point, its index) reaches test orientation `t`
    /// of `tests` ([`Completion::reaches`], seeded by `seeds` from its bin and keyed by the
    /// cell, `t` and `tag`, so a pair's solves are the same whichever set asks); counts the
    /// pair and its solves in `st`.
    fn pair_reached(
        &self,
        s: &mut Solver,
        (center, half, point, cell): ([f64; 3], f64, V3, u32),
        (tests, t, tag, confirm): (&[(M3, u32)], u32, u32, bool),
        seeds: &impl Fn(u32, &mut [usize; SEEDS]) -> usize,
        st: &mut CompletionStats,
    ) -> bool {
        let (r, b) = tests[t as usize];
        st.pairs += 1;
        let mut from = [0; SEEDS];
        let found = seeds(b, &mut from);
        let key = ((cell as u64) << 32) | (t | tag) as u64;
        self.reaches(s, (center, half, point), &r, (&from[..found], key, confirm), st)
    }

    /// Counts the test orientations a wave's cells missed and re-orders the tests, most missed
    /// first (ties by index): called between waves, so the order is the same for any thread
    /// count.
    pub(super) fn count_misses(&mut self, missed: impl Iterator<Item = u32>) {
        for t in missed {
            self.misses[t as usize] += 1;
        }
        let misses = &self.misses;
        self.order.sort_by_key(|&t| (std::cmp::Reverse(misses[t as usize]), t));
    }

    /// Whether IK finds a configuration whose point lies within [`POSITION_SHARE`]·`half` of
    /// `center` (whose point is `point`, [`Frame::position_of`]) with its orientation within
    /// [`ORIENTATION_SHARE`]·r_K of the test orientation `r` (in the points' frame): from each
    /// seed sample in `seeds`, then from [`RANDOM_STARTS`] random configurations seeded by
    /// `key`, each giving up in a local minimum ([`PROGRESS_WINDOW`]); with `confirm`, a miss is
    /// tried again, with [`CONFIRM_STARTS`] further random starts. Counts its solves, and the
    /// misses a confirmation overturned, in `st`.
    fn reaches(
        &self,
        s: &mut Solver,
        (center, half, point): ([f64; 3], f64, V3),
        r: &M3,
        (seeds, key, confirm): (&[usize], u64, bool),
        st: &mut CompletionStats,
    ) -> bool {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ key.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let dim = if self.frame.axisymmetric { 2 } else { 3 };
        let tolerance = ORIENTATION_SHARE * self.test_radius;
        let tp = POSITION_SHARE * half;
        let target_local = Pose { r: *r, p: point };
        let target = self.base.compose(&target_local);
        let opts = IkOptions {
            max_iterations: ITERATIONS,
            position_tolerance: tp,
            orientation_tolerance: tolerance,
            progress_window: PROGRESS_WINDOW,
            progress_ratio: PROGRESS_RATIO,
            ..IkOptions::default()
        };
        let mut attempts = |s: &mut Solver, seeds: &[usize], starts: usize, solves: &mut usize| {
            for attempt in 0..seeds.len() + starts {
                let seed = seeds.get(attempt).copied();
                for (j, (q, r)) in s.q0.iter_mut().zip(self.ranges).enumerate() {
                    *q = match seed {
                        // An axisymmetric arm's samples hold the first joint at zero.
                        Some(_) if j == 0 && self.frame.axisymmetric => 0.0,
                        Some(i) => r.min + self.cols[j][i] * r.width(),
                        None => r.min + rng.gen::<f64>() * r.width(),
                    };
                }
                if seed.is_some() && self.frame.axisymmetric {
                    // The first joint (a full turn: the arm is axisymmetric) turns the seed back
                    // to azimuth 0, where the target is, so its orientation is the one binned.
                    let p = self.base_inv.compose(&self.chain.forward(&s.q0)).p;
                    s.q0[0] = -self.frame.azimuth(&p);
                }
                *solves += 1;
                let mut res = ik::solve(&self.chain, &target, &s.q0, self.ranges, &opts, &mut s.scratch);
                if self.frame.axisymmetric {
                    // Judged at azimuth 0, as a sample's point and orientation are.
                    let p = self.base_inv.compose(&self.chain.forward(&res.q)).p;
                    res.q[0] -= self.frame.azimuth(&p);
                }
                let tool = self.base_inv.compose(&self.chain.forward(&res.q));
                let (p, _) = self.frame.point_of(&tool);
                let dp2: f64 = (0..dim).map(|a| (p[a] - center[a]).powi(2)).sum();
                if ik::orientation_error(&target_local.r, &tool.r) <= tolerance && dp2 <= tp * tp {
                    return true;
                }
            }
            false
        };
        if attempts(s, seeds, RANDOM_STARTS, &mut st.solves) {
            return true;
        }
        if !confirm {
            return false;
        }
        st.confirmations += 1;
        // Not from the seeds again: a solve is deterministic, so they would miss again.
        let overturned = attempts(s, &[], CONFIRM_STARTS, &mut st.solves);
        st.overturned += usize::from(overturned);
        overturned
    }
}

/// The first `n` rotations of the super-Fibonacci spiral (Alexa, "Super-Fibonacci spirals:
/// fast, low-discrepancy sampling of SO(3)", CVPR 2022): unit quaternions
/// (r sin α, r cos α, R sin β, R cos β) with s = i + ½, r = √(s/n), R = √(1 − s/n),
/// α = 2πs/√2, β = 2πs/ψ (ψ⁴ = ψ + 4), as rotation matrices.
fn super_fibonacci(n: usize) -> Vec<M3> {
    const PSI: f64 = 1.533_751_168_755_204_3;
    (0..n)
        .map(|i| {
            let s = i as f64 + 0.5;
            let (r, big_r) = ((s / n as f64).sqrt(), (1.0 - s / n as f64).sqrt());
            let (alpha, beta) = (std::f64::consts::TAU * s / std::f64::consts::SQRT_2, std::f64::consts::TAU * s / PSI);
            let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                r * alpha.sin(),
                r * alpha.cos(),
                big_r * beta.sin(),
                big_r * beta.cos(),
            ));
            let m = q.to_rotation_matrix();
            std::array::from_fn(|a| std::array::from_fn(|b| m[(a, b)]))
        })
        .collect()
}

/// The Wilson score interval of a share from `hit` of `n` trials, `z` standard errors wide on
/// either side.
pub(super) fn wilson_interval(hit: usize, n: usize, z: f64) -> (f64, f64) {
    let (p, n) = (hit as f64 / n as f64, n as f64);
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let center = (p + z2 / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((center - half).max(0.0), (center + half).min(1.0))
}

/// The root of increasing `f` in [lo, hi] to 10⁻¹².
fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    while hi - lo > 1e-12 {
        let mid = 0.5 * (lo + hi);
        if f(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn angle(a: &M3, b: &M3) -> f64 {
        let tr: f64 = (0..3).map(|i| (0..3).map(|k| a[k][i] * b[k][i]).sum::<f64>()).sum();
        ((tr - 1.0) / 2.0).clamp(-1.0, 1.0).acos()
    }

    /// A pair out of reach is tried from its seeds and the random starts, then confirmed from
    /// further random starts only: the seeds' solves are deterministic and would miss again.
    #[test]
    fn a_miss_is_confirmed_from_new_starts_only() {
        let model = crate::model::preset("ssrms-5m").unwrap();
        let ranges = model.physical_limits();
        let samples = JointSamples::new(model.joints.len(), 1000, 7);
        let frame = Frame::new(&model, &ranges, samples.len());
        let completion = Completion::new(&model, &ranges, &samples, frame);
        let mut solver = completion.solver();
        // 100 m from the base: no configuration reaches it.
        let seeds = |_, out: &mut [usize; SEEDS]| {
            *out = std::array::from_fn(|i| i);
            SEEDS
        };
        let (missed, st) = completion.cell_is_full(&mut solver, ([100.0, 0.0, 0.0], 0.1, 5), seeds);
        assert_eq!(missed, Some(completion.order[0]));
        assert_eq!((st.pairs, st.reached, st.cells_full), (1, 0, 0));
        assert_eq!((st.confirmations, st.overturned), (1, 0));
        assert_eq!(st.solves, SEEDS + RANDOM_STARTS + CONFIRM_STARTS);
    }

    /// The Wilson interval: at 0 of n its upper end is z²/(n + z²) (closed form); it mirrors
    /// under hit ↔ n − hit; it holds the share; and it narrows as n grows.
    #[test]
    fn wilson_interval_closed_forms() {
        let (lo, hi) = wilson_interval(0, 20, 3.0);
        assert!(lo.abs() < 1e-15 && (hi - 9.0 / 29.0).abs() < 1e-15, "{lo} {hi}");
        for (hit, n) in [(3, 20), (10, 20), (37, 90), (144, 144)] {
            let (lo, hi) = wilson_interval(hit, n, 3.0);
            let (mlo, mhi) = wilson_interval(n - hit, n, 3.0);
            assert!((lo - (1.0 - mhi)).abs() < 1e-12 && (hi - (1.0 - mlo)).abs() < 1e-12);
            let p = hit as f64 / n as f64;
            assert!(lo <= p && p <= hi && (0.0..=1.0).contains(&lo) && hi <= 1.0 + 1e-12);
            let (wlo, whi) = wilson_interval(4 * hit, 4 * n, 3.0);
            assert!(whi - wlo < hi - lo);
        }
    }

    /// Rotations; spread evenly (the mean of Haar-uniform rotations is 0); every random
    /// rotation within 1.6·r_K of one of them (measured: 1.45–1.47·r_K at K = 144 and 500).
    #[test]
    fn super_fibonacci_rotations_cover_so3() {
        let k = 500;
        let set = super_fibonacci(k);
        let mut mean = [[0.0; 3]; 3];
        for r in &set {
            for i in 0..3 {
                for j in 0..3 {
                    let dot: f64 = (0..3).map(|a| r[a][i] * r[a][j]).sum();
                    assert!((dot - f64::from(u8::from(i == j))).abs() < 1e-12);
                    mean[i][j] += r[i][j] / k as f64;
                }
            }
            let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1]) - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
                + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
            assert!((det - 1.0).abs() < 1e-12);
        }
        assert!(mean.iter().flatten().all(|m| m.abs() < 0.01), "{mean:?}");
        let r_k = bisect(|t| (t - t.sin()) / PI - 1.0 / k as f64, 0.0, PI);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let probes = (0..5000).map(|_| super::super::pointwise::uniform_rotation(&mut rng));
        let worst = probes.map(|p: M3| set.iter().map(|r| angle(&p, r)).fold(f64::INFINITY, f64::min)).fold(0.0, f64::max);
        assert!(worst < 1.6 * r_k, "covering radius {worst} against r_K = {r_k}");
    }
}
