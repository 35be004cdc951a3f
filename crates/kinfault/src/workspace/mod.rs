//! The Monte Carlo workspace engine (paper eqs. 6–15, docs/DEFINITIONS.md §6–7).
//!
//! An evaluation maps the shared joint samples through the arm to *points* (tool position,
//! an orientation bin, σ_min and k for each sample) and then estimates, from the points:
//!
//! * **W_P** (reachable volume): occupied cells of a grid, boundary cells (an empty face
//!   neighbour) counted as half. The grid is 2-D (radius, height) with ring volumes when the
//!   arm is axisymmetric (first moving joint a full turn), 3-D voxels otherwise. The cell
//!   size is chosen so that the number of *occupied* cells is `C(N)` (2-D: `2.5·N^(2/3)`,
//!   3-D: `N^(3/4)`), by a fixed-point iteration on the cell size. Occupancy per cell then
//!   grows with N (holes vanish) while the cells shrink (the boundary band vanishes), so the
//!   estimate converges; a surface or curve keeps shrinking its cells and comes out near zero.
//! * **W_OP, W_OF** (partial and full orientation workspaces): each W_P cell is judged by the
//!   samples of the window of (2h+1)^dim cells centred on it, sized to hold about 12 samples
//!   per bin of an equal-volume partition of SO(3) into M ≈ √N / 3 bins (`b` equal-area bands
//!   of the tool's roll axis direction on S² × longitudes × roll angles about it). The window's
//!   orientation coverage ρ (bins hit / M) is judged against what a window that reaches every
//!   orientation would show with the same number n of samples, `ρ_ref(n) = 1 − (1 − 1/M)^n`:
//!   full when `ρ ≥ τ_F·ρ_ref` (τ_F = 0.95), partial when `ρ ≥ τ_P·ρ_ref` (τ_P = 0.5);
//!   windows with fewer than `2M` samples count as neither. A window is full as soon as it
//!   overlaps W_OF, so these classes are W_OF (W_OP) dilated by the window; eroding them by the
//!   same window (a cell keeps the lowest class in its window) gives the closing, which is the
//!   set itself up to features smaller than the window. The window sets the statistics, the
//!   cell the resolution. A cell counts its W_P volume, halved where a face neighbour with
//!   samples is not in the set, so W_OF ≤ W_OP ≤ W_P exactly, by construction. An arm with
//!   fewer than six moving joints reaches, at any position, only a (D_f − 3)-dimensional set
//!   of orientations, of zero measure: its W_OP and W_OF are zero by definition, not by
//!   estimate.
//! * **Global indices** (eqs. 7–15): integrals over the workspace volume. Each sample weighs
//!   (its cell's volume) / (samples in the cell), so the means are volume averages rather than
//!   joint-space averages. The condition number is clamped at `condition_cap` (default 1000)
//!   before averaging: near a singular set of codimension one, `P(k > K) ~ 1/K`, so the mean
//!   of k diverges logarithmically and its variance linearly; unclamped Monte Carlo figures
//!   would be decided by the few samples nearest a singularity. The clamped fraction is
//!   reported. Plain joint-space means are reported beside the volume-weighted ones.
//!
//! Positions and orientations are expressed in the first moving joint's frame, so locking
//! the base joint at any angle changes no figure (docs/DEFINITIONS.md §6).
//!
//! With [`EvalOptions::orientation_ik`], the cells on W_OF's boundary (first W_OP's, with
//! [`EvalOptions::partial_orientation_ik`]) are decided cell by cell by inverse kinematics
//! (`completion`; docs/DEFINITIONS.md §6).
//!
//! Layout: `points` maps the samples to points ([`fill_points`]), `orientation` has the
//! partition of SO(3) the orientation bins come from, `grid` the grids of the estimators,
//! `estimators` the estimates from the points ([`estimate`]: W_P, the global indices, then
//! W_OP and W_OF), and `completion` the IK decisions of W_OP's and W_OF's boundaries.

// Lane loops (`for l in 0..LANES`) stay index loops over several arrays: that is the form
// LLVM vectorises (see `simd`).
#![allow(clippy::needless_range_loop)]

mod completion;
mod estimators;
mod grid;
pub mod jackknife;
mod orientation;
mod points;
pub mod pointwise;

// The engine's stages, public for the benchmarks and the sweeps.
pub use completion::{CompletionStats, Resolution};
#[doc(hidden)]
pub use estimators::{estimate, estimate_degenerate};
#[doc(hidden)]
pub use grid::{volume_cells, GridScratch};
#[doc(hidden)]
pub use orientation::OrientationPartition;
pub(crate) use points::{chunk_indices, CHUNK};
#[doc(hidden)]
pub use points::{fill_points, Frame, PointBlock, Points};

use crate::kinematics::{dot, Chain, Pose};
use crate::model::{JointRange, Model};
use crate::sampling::JointSamples;
use serde::Serialize;

/// What to compute and with which estimator settings.
#[derive(Clone, Debug)]
pub struct EvalOptions {
    /// Compute σ_min and k per sample (the global indices). Volumes alone need positions only.
    pub indices: bool,
    /// Compute the orientation bins (W_OP, W_OF).
    pub orientation: bool,
    /// 1 / characteristic length applied to the linear Jacobian rows (1 = no scaling).
    pub inv_length: f64,
    /// Condition numbers above this are clamped before averaging.
    pub condition_cap: f64,
    /// Full-orientation threshold τ_F (relative to the coverage of a fully dexterous cell).
    pub tau_full: f64,
    /// Partial-orientation threshold τ_P.
    pub tau_partial: f64,
    /// Compute the jackknife replicates of the figures, and from them their standard errors
    /// ([`jackknife`]): W_P's and the global indices' cost next to nothing.
    pub replicates: bool,
    /// Compute W_OP's and W_OF's replicates too: the orientation closing once more per
    /// jackknife block, which doubles to triples a sweep's time (docs/PERFORMANCE.md). On for
    /// single evaluations ([`EvalOptions::single`]); in sweeps only when asked for.
    pub orientation_replicates: bool,
    /// Decide the cells on W_OF's boundary by inverse kinematics, cell by cell against test
    /// orientations (docs/DEFINITIONS.md §6): W_OF without the window's leniency, at 1–2 s
    /// per evaluation of `ssrms-5m` at N = 200,000 on 2 cores (against 0.1 s). Off here, on
    /// in the front ends' defaults ([`crate::settings::DEFAULT_ORIENTATION_IK`]).
    pub orientation_ik: bool,
    /// With `orientation_ik`, decide W_OP's boundary by IK too, first: 10–25 s per
    /// evaluation. On where the answer uses W_OP: a single evaluation's report
    /// ([`crate::document::WorkspaceReport`]) and a criterion on W_OP
    /// ([`crate::criterion::Criterion::eval_options`]); off in a CKPI sweep, whose CKPI does
    /// not use W_OP (it reports the closing's W_OP then, `partial_cells` = 0 in the
    /// completion's statistics).
    pub partial_orientation_ik: bool,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            indices: true,
            orientation: true,
            inv_length: 1.0,
            condition_cap: 1000.0,
            tau_full: 0.95,
            tau_partial: 0.5,
            replicates: true,
            orientation_replicates: false,
            orientation_ik: false,
            partial_orientation_ik: false,
        }
    }
}

impl EvalOptions {
    /// These options for an evaluation reported on its own (not one angle of a sweep): with
    /// every figure's replicates.
    pub fn single(&self) -> Self {
        EvalOptions { orientation_replicates: self.replicates, ..self.clone() }
    }

    /// Positions only: the reachable volume.
    pub fn volume_only() -> Self {
        EvalOptions { indices: false, orientation: false, ..Default::default() }
    }
}

/// Everything one evaluation yields. Volumes in m³.
#[derive(Clone, Debug, Default, Serialize)]
pub struct WorkspaceResult {
    /// N.
    pub samples: usize,
    /// Whether the 2-D (radius, height) grid of a solid of revolution was used.
    pub axisymmetric: bool,
    /// W_P, the reachable volume (eq. 6).
    pub reachable_volume_m3: f64,
    /// W_OP, the partial-orientation volume.
    pub partial_orientation_volume_m3: f64,
    /// W_OF, the full-orientation volume.
    pub full_orientation_volume_m3: f64,
    /// s̄_G, eq. 9.
    pub min_singular_value_mean: f64,
    /// ŝ_G, eq. 14.
    pub min_singular_value_std: f64,
    /// k̄_G, eq. 10.
    pub condition_number_mean: f64,
    /// k̂_G, eq. 15.
    pub condition_number_std: f64,
    /// Workspace mean of the dexterity D = 1/k.
    pub dexterity_mean: f64,
    /// Workspace mean of the manipulability w.
    pub manipulability_mean: f64,
    /// Plain means over the joint samples (not volume-weighted).
    pub joint_space: JointSpaceMeans,
    /// Fraction of samples whose k was clamped at the cap.
    pub condition_clamped_fraction: f64,
    /// Edge of the volume grid's cells.
    pub cell_size_m: f64,
    /// Occupied cells of the volume grid.
    pub occupied_cells: usize,
    /// Fraction of them on the boundary (counted half).
    pub boundary_cell_fraction: f64,
    /// Edge of the orientation lattice's cells (the volume grid's cells, or blocks of them).
    pub orientation_cell_size_m: f64,
    /// Edge of the window of lattice cells whose samples judge a cell's orientations.
    pub orientation_window_m: f64,
    /// Bins of the SO(3) partition.
    pub orientation_bins: usize,
    /// What inverse kinematics decided of W_OF and W_OP (with `EvalOptions::orientation_ik`).
    pub orientation_completion: Option<CompletionStats>,
    /// How much of W_OF a test set of twice the orientations drops, when IK decided it
    /// ([`Resolution`]): W_OF's resolution in K.
    pub full_orientation_resolution: Option<Resolution>,
    /// Why the arm's reachable set has no volume, when it has none (see
    /// [`structural_degeneracy`]); its volumes are then 0, not an estimate of noise.
    pub degenerate: Option<String>,
    /// The jackknife standard error of each figure, by the figures' field names (NaN, written
    /// null, for a figure not computed or without replicates).
    #[serde(serialize_with = "crate::ckpi::by_field")]
    pub standard_error: [f64; FIGURES],
    /// A bound on each figure's bias, in its units ([`crate::ckpi::SubIndex::relative_bias_bound_in`] times
    /// the estimate; NaN, written null, for a figure not computed): the part of the uncertainty
    /// the jackknife cannot see. A 95 % interval is the estimate ± (t₉,0.975 standard errors +
    /// this) ([`crate::ckpi::SubIndex::interval_95`]).
    #[serde(serialize_with = "crate::ckpi::by_field")]
    pub bias_bound: [f64; FIGURES],
    /// The figures with each jackknife block left out, in the order of
    /// [`crate::ckpi::ALL_SUB_INDICES`] (empty without `EvalOptions::replicates`).
    #[serde(skip)]
    pub replicates: Vec<[f64; FIGURES]>,
}

/// The figures of an evaluation that carry replicates and error bars: every
/// [`crate::ckpi::SubIndex`].
pub const FIGURES: usize = 9;

/// [`WorkspaceResult::bias_bound`] of `r`'s figures.
pub(crate) fn bias_bounds(r: &WorkspaceResult) -> [f64; FIGURES] {
    crate::ckpi::ALL_SUB_INDICES.map(|s| s.relative_bias_bound_in(r) * s.value(r).abs())
}

/// Plain means and spreads over the joint samples, beside the workspace-integrated ones.
#[derive(Clone, Debug, Default, Serialize)]
pub struct JointSpaceMeans {
    /// Mean σ_min.
    pub min_singular_value_mean: f64,
    /// Its standard deviation.
    pub min_singular_value_std: f64,
    /// Mean of the clamped k.
    pub condition_number_mean: f64,
    /// Its standard deviation.
    pub condition_number_std: f64,
}

/// Points and grid scratch for repeated evaluations without allocation.
#[derive(Default, Clone)]
pub struct Evaluator {
    #[doc(hidden)]
    pub points: Points,
    #[doc(hidden)]
    pub scratch: GridScratch,
}

impl Evaluator {
    /// Empty scratch; it grows to the first evaluation's size and is reused.
    pub fn new() -> Self {
        Self::default()
    }

    /// Evaluates `model` with its moving joints over `ranges` on `samples`.
    pub fn evaluate(&mut self, model: &Model, ranges: &[JointRange], samples: &JointSamples, opts: &EvalOptions) -> WorkspaceResult {
        let frame = fill_points(model, ranges, samples, opts, &mut self.points);
        estimate_arm(model, ranges, samples, frame, &self.points, opts, &mut self.scratch)
    }
}

/// The figures of `points`, the points of `model` over `ranges` on `samples` in `frame`: zero
/// volumes for a structurally degenerate arm ([`structural_degeneracy`]), else [`estimate`],
/// with W_OF's (and W_OP's) boundary decided by IK when `opts.orientation_ik` (and
/// `opts.partial_orientation_ik`) asks for it.
pub(crate) fn estimate_arm(
    model: &Model,
    ranges: &[JointRange],
    samples: &JointSamples,
    frame: Frame,
    points: &Points,
    opts: &EvalOptions,
    scratch: &mut GridScratch,
) -> WorkspaceResult {
    match structural_degeneracy(model, ranges) {
        Some(why) => estimate_degenerate(points, opts, why),
        None if opts.orientation_ik && opts.orientation && model.dof() >= 6 => {
            let mut completion = completion::Completion::new(model, ranges, samples, frame);
            estimators::estimate_completed(points, opts, scratch, Some(&mut completion))
        }
        None => estimate(points, opts, scratch),
    }
}

/// Configurations the structural rank test looks at.
const RANK_PROBES: usize = 8;

/// Why the tool point of `model` (its moving joints over `ranges`) sweeps no volume, if it
/// does not: the position rows of the Jacobian have rank ≤ 2 at every configuration, so the
/// reachable set is a surface, a curve or a point (a planar arm, every link length zero). The
/// rank of an analytic Jacobian below its generic value holds everywhere or on a set of
/// measure zero, so a few seeded random configurations decide it; a rank counts singular
/// values above 10⁻⁹ of the arm's length scale.
pub fn structural_degeneracy(model: &Model, ranges: &[JointRange]) -> Option<String> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed);
    let scale = 1e-9 * (1.0 + model.link_length_sum());
    let chain = Chain::new(model);
    let mut data = crate::kinematics::Data::new(&chain);
    let mut rank = 0;
    for _ in 0..RANK_PROBES {
        let q: Vec<f64> = ranges.iter().map(|r| r.min + rng.gen::<f64>() * r.width()).collect();
        chain.jacobian_from(&Pose::IDENTITY, &q, &mut data);
        // The linear rows (0–2) of the Jacobian columns.
        let sv = nalgebra::DMatrix::from_fn(3, chain.dof(), |r, c| data.jac[c][r]).singular_values();
        rank = rank.max(sv.iter().filter(|&&s| s > scale).count());
        if rank == 3 {
            return None;
        }
    }
    Some(if rank == 0 {
        "the tool point does not move (every offset along the chain is zero): the reachable set is a point".into()
    } else {
        format!(
            "the tool point moves on a {} (position Jacobian of rank {rank} < 3 at every configuration): the reachable set has no volume",
            if rank == 1 { "curve" } else { "surface" }
        )
    })
}

/// One-shot evaluation over the model's physical limits.
pub fn evaluate(model: &Model, samples: &JointSamples, opts: &EvalOptions) -> WorkspaceResult {
    Evaluator::new().evaluate(model, &model.physical_limits(), samples, opts)
}

/// Convergence record: the figures at N/4, N/2 and N samples.
#[derive(Clone, Debug, Serialize)]
pub struct ConvergencePoint {
    /// The samples used (a prefix of the full set).
    pub samples: usize,
    /// W_P.
    pub reachable_volume_m3: f64,
    /// W_OP.
    pub partial_orientation_volume_m3: f64,
    /// W_OF.
    pub full_orientation_volume_m3: f64,
    /// s̄_G.
    pub min_singular_value_mean: f64,
    /// k̄_G.
    pub condition_number_mean: f64,
}

/// The estimates at N/4, N/2 and N (same seed: nested sample sets), `at_n` being the
/// evaluation at N on `samples` with `opts` (not repeated: with IK it is the costliest).
pub fn convergence(
    model: &Model,
    ranges: &[JointRange],
    samples: &JointSamples,
    opts: &EvalOptions,
    at_n: &WorkspaceResult,
) -> Vec<ConvergencePoint> {
    let n = samples.len();
    let mut ev = Evaluator::new();
    let opts = &EvalOptions { replicates: false, ..opts.clone() };
    let point = |m: usize, r: &WorkspaceResult| ConvergencePoint {
        samples: m,
        reachable_volume_m3: r.reachable_volume_m3,
        partial_orientation_volume_m3: r.partial_orientation_volume_m3,
        full_orientation_volume_m3: r.full_orientation_volume_m3,
        min_singular_value_mean: r.min_singular_value_mean,
        condition_number_mean: r.condition_number_mean,
    };
    [n / 4, n / 2]
        .iter()
        .filter(|&&m| m > 0)
        .map(|&m| point(m, &ev.evaluate(model, ranges, &samples.prefix(m), opts)))
        .chain(std::iter::once(point(n, at_n)))
        .collect()
}

/// Largest distance of the tool from the first joint's frame origin over `n` random
/// configurations within the physical limits.
pub fn sampled_reach(model: &Model, n: usize, seed: u64) -> f64 {
    let samples = JointSamples::new(model.chain_len, n, seed);
    let chain = Chain::new(model);
    let start = Pose::from_isometry(&model.joints[0].origin).inverse();
    let mut q = vec![0.0; model.dof()];
    let mut best: f64 = 0.0;
    for i in 0..n {
        for (jj, j) in model.joints.iter().enumerate() {
            q[jj] = j.limits.min + samples.column(j.number)[i] * j.limits.width();
        }
        let p = chain.forward_from(&start, &q).p;
        best = best.max(dot(&p, &p).sqrt());
    }
    best
}
