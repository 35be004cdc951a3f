//! Inverse kinematics decides W_OF's boundary cell by cell (docs/DEFINITIONS.md §6;
//! docs/ESTIMATORS.md, "Orientation workspaces").
//!
//! The closing judges a cell by the samples of a window around it: the window sets the
//! statistics, but its verdict is about the window, and a bin counts as reached when any
//! orientation in it is, so near W_OF's boundary a cell passes that misses a cap of
//! orientations smaller than a bin (+8.7 % on the 6R shell). A cell's own samples are far too
//! few to judge it (a few dozen against M ≈ √N / 3 bins), so inverse kinematics does: a cell
//! reaches a *test orientation* (a bin's centre) when some configuration inside the limits
//! puts the tool point in the cell with its orientation within a tenth of a bin's radius of
//! it. IK only proposes: its solution's point is computed as [`super::fill_points`] computes
//! a sample's, and checked. A cell is in W_OF when it reaches every test orientation.
//!
//! Only the cells where the closing's verdict can be wrong are decided this way: starting
//! from the closing's boundary (its cells with a neighbour in W_OP outside it, and those
//! neighbours), each decided cell whose verdict differs from the closing's puts its
//! neighbours on the boundary in turn, until it holds. Cells are decided in waves, in
//! parallel, each from random numbers seeded by the cell and the orientation, so the result
//! does not depend on the thread count.

use super::points::Frame;
use crate::ik::{self, IkOptions, IkScratch};
use crate::kinematics::{Chain, Pose};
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
    /// W_OF by the closing alone, m³, for comparison.
    pub closing_m3: f64,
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
        self.closing_m3 += o.closing_m3;
        self.seconds += o.seconds;
    }
}

/// Samples of the window whose orientation lies in the pair's bin, nearest the cell first,
/// that seed its solves: each is a configuration a few cells away with an orientation within
/// a bin's width of the target, so the solve is a short, local one on a branch of solutions
/// the arm is known to reach.
pub(super) const SEEDS: usize = 3;

/// Random configurations inside the limits that start further solves to the pair's target:
/// the branch that reaches it may not be the seeds' (measured on `ssrms-5m` with J4 locked,
/// where about a third of the pairs the seeds miss are reached from random starts).
const RANDOM_STARTS: usize = 6;

/// Targets at random points of the cell (with the test orientation), from the seeds in turn
/// or random configurations: a cell that reaches the orientation only in part of it may be
/// missed from its centre, the solver converging to the pose nearest the target.
const RANDOM_TARGETS: usize = 3;

/// Iterations per solve (rejected steps included): a reachable target within the tolerances
/// is met in 5–20 from a seed; 40 left a fifth of the pairs that 500 random starts reach
/// unreached on `ssrms-5m` with J4 locked.
const ITERATIONS: usize = 100;

/// A pair is reached when the tool's orientation is within this share of a bin's radius of
/// the test orientation.
const ORIENTATION_SHARE: f64 = 0.1;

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
    /// Radius of the ball of SO(3) with a bin's volume, rad.
    bin_radius: f64,
    pub(super) stats: CompletionStats,
}

/// One thread's scratch for [`Completion::cell_is_full`].
pub(super) struct Solver {
    scratch: IkScratch,
    q0: Vec<f64>,
}

impl<'a> Completion<'a> {
    /// The completion of an evaluation of `model` over `ranges` on `samples`, whose points are
    /// in `frame`.
    pub(crate) fn new(model: &Model, ranges: &'a [JointRange], samples: &'a JointSamples, frame: Frame) -> Self {
        let chain = Chain::new(model);
        let base = Pose::from_isometry(&model.joints[0].origin);
        // (θ − sin θ)/π is the share of SO(3) within angle θ of a rotation (Haar measure).
        let m = frame.partition.bins() as f64;
        let bin_radius = bisect(|t| (t - t.sin()) / PI - 1.0 / m, 0.0, PI);
        Completion {
            chain,
            base,
            base_inv: base.inverse(),
            frame,
            ranges,
            cols: model.joints.iter().map(|j| samples.column(j.number)).collect(),
            seed: samples.seed(),
            bin_radius,
            stats: CompletionStats::default(),
        }
    }

    /// Bins of the partition.
    pub(super) fn bins(&self) -> usize {
        self.frame.partition.bins()
    }

    /// Scratch for one thread.
    pub(super) fn solver(&self) -> Solver {
        Solver { scratch: IkScratch::new(&self.chain), q0: vec![0.0; self.chain.dof()] }
    }

    /// Whether the cell `center ± half` (m, along each axis of the points' coordinates)
    /// reaches every test orientation (each bin's centre), in bin order, until one is not
    /// reached ([`Completion::reaches`]). `seeds(b, out)` writes the samples that seed bin b's
    /// solves ([`SEEDS`]) and returns how many; `cell` is the cell's index, which seeds the
    /// random numbers.
    pub(super) fn cell_is_full(
        &self,
        s: &mut Solver,
        (center, half, cell): ([f64; 3], f64, u32),
        seeds: impl Fn(u32, &mut [usize; SEEDS]) -> usize,
    ) -> (bool, CompletionStats) {
        let mut st = CompletionStats { cells: 1, ..Default::default() };
        for b in 0..self.bins() as u32 {
            st.pairs += 1;
            let key = ((cell as u64) << 32) | b as u64;
            let mut from = [0; SEEDS];
            let found = seeds(b, &mut from);
            if !self.reaches(s, (center, half), b, &from[..found], key, &mut st.solves) {
                return (false, st);
            }
            st.reached += 1;
        }
        st.cells_full = 1;
        (true, st)
    }

    /// Whether IK finds a configuration whose point lies in the box `center ± half` with its
    /// orientation within [`ORIENTATION_SHARE`] of a bin's radius of `bin`'s centre: towards
    /// the box's centre from each seed sample in `seeds` and from [`RANDOM_STARTS`] random
    /// configurations, then towards [`RANDOM_TARGETS`] random points of the box, all random
    /// numbers seeded by `key`. Counts its solves in `solves`.
    fn reaches(&self, s: &mut Solver, (center, half): ([f64; 3], f64), bin: u32, seeds: &[usize], key: u64, solves: &mut usize) -> bool {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ key.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let dim = if self.frame.axisymmetric { 2 } else { 3 };
        let tolerance = ORIENTATION_SHARE * self.bin_radius;
        let centre_attempts = seeds.len() + RANDOM_STARTS;
        for attempt in 0..centre_attempts + RANDOM_TARGETS {
            let seed = match attempt {
                a if a < seeds.len() => Some(seeds[a]),
                a if a < centre_attempts || seeds.is_empty() => None,
                a => Some(seeds[(a - centre_attempts) % seeds.len()]),
            };
            for (j, (q, r)) in s.q0.iter_mut().zip(self.ranges).enumerate() {
                *q = match seed {
                    // An axisymmetric arm's samples hold the first joint at zero.
                    Some(_) if j == 0 && self.frame.axisymmetric => 0.0,
                    Some(i) => r.min + self.cols[j][i] * r.width(),
                    None => r.min + rng.gen::<f64>() * r.width(),
                };
            }
            if seed.is_some() && self.frame.axisymmetric {
                // The first joint (a full turn: the arm is axisymmetric) turns the seed back to
                // azimuth 0, where the targets are, so its orientation is the one binned.
                let p = self.base_inv.compose(&self.chain.forward(&s.q0)).p;
                s.q0[0] = -self.frame.azimuth(&p);
            }
            // About the box's centre, a ball inside the box (a 2-D (r, h) box holds the 3-D ball
            // about its point at azimuth 0: |Δr| ≤ |Δp|); about a random point, nearly the
            // point itself. The point is checked after.
            let (point, tp) = if attempt < centre_attempts {
                (center, 0.9 * half)
            } else {
                (std::array::from_fn(|a| if a < dim { center[a] + rng.gen_range(-1.0..1.0) * half } else { 0.0 }), 0.1 * half)
            };
            let target_local = self.frame.pose_of(point, bin);
            let opts =
                IkOptions { max_iterations: ITERATIONS, position_tolerance: tp, orientation_tolerance: tolerance, ..IkOptions::default() };
            *solves += 1;
            let mut res = ik::solve(&self.chain, &self.base.compose(&target_local), &s.q0, self.ranges, &opts, &mut s.scratch);
            if self.frame.axisymmetric {
                // Judged at azimuth 0, as a sample's point and orientation are.
                let p = self.base_inv.compose(&self.chain.forward(&res.q)).p;
                res.q[0] -= self.frame.azimuth(&p);
            }
            let tool = self.base_inv.compose(&self.chain.forward(&res.q));
            let (p, _) = self.frame.point_of(&tool);
            if ik::orientation_error(&target_local.r, &tool.r) <= tolerance && (0..dim).all(|a| (p[a] - center[a]).abs() <= half) {
                return true;
            }
        }
        false
    }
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
