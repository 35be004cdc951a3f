//! The Monte Carlo workspace engine (paper eqs. 6–15, SPEC §2).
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
//! * **W_OP, W_OF** (partial and full orientation workspaces): on a coarser grid of about
//!   `√N / 2` occupied cells, the orientation coverage ρ of a cell is the fraction of an
//!   equal-volume partition of SO(3) hit by the cell's samples. The partition has `4b³` bins:
//!   `b` equal-area bands × `2b` longitudes of the tool's roll axis direction on S², times `2b`
//!   roll angles about it, with the largest `b` that leaves about 6 samples per bin. Coverage
//!   is judged against what a cell that reaches every orientation would show with the same
//!   number of samples, `ρ_ref(n) = 1 − (1 − 1/M)^n`: full when `ρ ≥ τ_F·ρ_ref` (τ_F = 0.95),
//!   partial when `ρ ≥ τ_P·ρ_ref` (τ_P = 0.5); cells with fewer than `2M` samples cannot be
//!   judged and count as neither. Boundary cells again count half. An arm with fewer than six
//!   moving joints reaches, at any position, only a (D_f − 3)-dimensional set of
//!   orientations, of zero measure: its W_OP and W_OF are zero by definition, not by estimate.
//! * **Global indices** (eqs. 7–15): integrals over the workspace volume. Each sample weighs
//!   (its cell's volume) / (samples in the cell), so the means are volume averages rather than
//!   joint-space averages. The condition number is clamped at `condition_cap` (default 1000)
//!   before averaging: near a singular set of codimension one, `P(k > K) ~ 1/K`, so the mean
//!   of k diverges logarithmically and its variance linearly; unclamped Monte Carlo figures
//!   would be decided by the few samples nearest a singularity. The clamped fraction is
//!   reported. Plain joint-space means are reported beside the volume-weighted ones.
//!
//! Positions and orientations are expressed in the first moving joint's frame, so locking
//! the base joint at any angle changes no figure (SPEC §2).

// Lane loops (`for l in 0..LANES`) stay index loops over several arrays: that is the form
// LLVM vectorises (see `simd`).
#![allow(clippy::needless_range_loop)]

use crate::indices::{
    batch_singular_value_indices, batch_singular_value_indices_pair, gram_singular_values, BatchIndices, JacobianBatch, Lanes, LANES,
    SINGULAR_TOLERANCE,
};
use crate::kinematics::{cross, dot, mat_vec, normalize, perpendicular, rodrigues, sin_cos_lanes, Chain, Pose, PoseLanes, V3};
use crate::model::{JointRange, Model};
use crate::sampling::JointSamples;
use crate::simd;
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::PI;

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
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions { indices: true, orientation: true, inv_length: 1.0, condition_cap: 1000.0, tau_full: 0.95, tau_partial: 0.5 }
    }
}

impl EvalOptions {
    /// Positions only: the reachable volume.
    pub fn volume_only() -> Self {
        EvalOptions { indices: false, orientation: false, ..Default::default() }
    }
}

/// Everything one evaluation yields. Volumes in m³.
#[derive(Clone, Debug, Default, Serialize)]
pub struct WorkspaceResult {
    pub samples: usize,
    pub axisymmetric: bool,
    pub reachable_volume_m3: f64,
    pub partial_orientation_volume_m3: f64,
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
    /// Estimator figures: cell size (m), occupied cells, fraction of boundary cells.
    pub cell_size_m: f64,
    pub occupied_cells: usize,
    pub boundary_cell_fraction: f64,
    pub orientation_cell_size_m: f64,
    pub orientation_bins: usize,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct JointSpaceMeans {
    pub min_singular_value_mean: f64,
    pub min_singular_value_std: f64,
    pub condition_number_mean: f64,
    pub condition_number_std: f64,
}

/// The positions of [`LANES`] consecutive samples, axis by axis: lane loops store and load
/// them as whole vectors, and a 2-D grid reads x and y and not z. (Aligned to 64 bytes, z
/// would have cache lines of its own, but glibc keeps aligned allocations of this size on
/// its heap: peak memory of `paper` 290 → 550 MB, for no measurable speed.)
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PointBlock(pub [Lanes; 3]);

/// Per-sample points in structure-of-arrays layout, reused across evaluations.
#[derive(Default, Clone)]
pub struct Points {
    /// 2-D: (r, h, 0); 3-D: (x, y, z), in the first moving joint's frame; sample i is lane
    /// i mod [`LANES`] of block i / [`LANES`] (see [`Points::point`]). Lanes past the last
    /// sample are not part of the points.
    pub coords: Vec<PointBlock>,
    pub bins: Vec<u32>,
    pub s: Vec<f64>,
    pub k: Vec<f64>,
    pub w: Vec<f64>,
    pub axisymmetric: bool,
    pub orientation_bins: usize,
    /// Moving joints of the arm that made the points.
    pub dof: usize,
}

impl Points {
    /// Sizes every column for `n` samples (unused columns are simply not written).
    pub fn resize(&mut self, n: usize) {
        self.coords.resize(n.div_ceil(LANES), PointBlock::default());
        self.bins.resize(n, 0);
        self.s.resize(n, 0.0);
        self.k.resize(n, 0.0);
        self.w.resize(n, 0.0);
    }

    pub fn len(&self) -> usize {
        self.bins.len()
    }

    pub fn is_empty(&self) -> bool {
        self.bins.is_empty()
    }

    /// The coordinates of sample `i`.
    pub fn point(&self, i: usize) -> [f64; 3] {
        let b = &self.coords[i / LANES].0;
        let l = i % LANES;
        [b[0][l], b[1][l], b[2][l]]
    }

    /// Sets the coordinates of sample `i` (for points made by hand, as in the tests).
    pub fn set_point(&mut self, i: usize, p: [f64; 3]) {
        let b = &mut self.coords[i / LANES].0;
        for a in 0..3 {
            b[a][i % LANES] = p[a];
        }
    }
}

/// The equal-volume orientation partition of SO(3) (see the module docs).
#[derive(Clone, Copy, Debug)]
pub struct OrientationPartition {
    pub b: usize,
    lon: Sectors,
    spin: Sectors,
    /// Roll axis and a perpendicular, in the tool frame.
    pub(crate) roll: V3,
    pub(crate) perp: V3,
}

impl OrientationPartition {
    /// The partition used for `n` samples: about 6 samples per bin in cells of `2√N` samples.
    pub fn for_samples(n: usize, roll_axis: V3) -> Self {
        let per_cell = 2.0 * (n as f64).sqrt();
        let b = ((per_cell / 6.0 / 2.0).cbrt().floor() as usize).clamp(1, MAX_BANDS);
        let perp = perpendicular(&roll_axis);
        OrientationPartition { b, roll: roll_axis, perp, lon: Sectors::new(2 * b), spin: Sectors::new(b) }
    }

    pub fn bins(&self) -> usize {
        2 * self.b * self.b * self.b
    }

    /// Bins of the [`LANES`] orientations whose roll axes point along `d` with the
    /// perpendiculars at `w` (both already in the reference frame).
    #[inline(always)]
    fn bins_lanes(&self, d: &[Lanes; 3], w: &[Lanes; 3]) -> [u32; LANES] {
        let b = self.b as u32;
        let lon = self.lon.of_lanes(&d[1], &d[0]);
        let (mut y, mut x, mut band) = ([0.0; LANES], [0.0; LANES], [0u32; LANES]);
        for l in 0..LANES {
            let d = [d[0][l], d[1][l], d[2][l]];
            let w = [w[0][l], w[1][l], w[2][l]];
            band[l] = (((d[2] + 1.0) * 0.5 * b as f64) as u32).min(b - 1);
            // f1 = k × d normalised, with k the z axis away from the poles, else the x axis.
            let pole = d[2].abs() >= 0.9;
            let f1 = normalize([if pole { 0.0 } else { -d[1] }, if pole { -d[2] } else { d[0] }, if pole { d[1] } else { 0.0 }]);
            let f2 = cross(&d, &f1);
            (y[l], x[l]) = (dot(&w, &f2), dot(&w, &f1));
        }
        let roll = self.spin.of_lanes(&y, &x);
        std::array::from_fn(|l| ((band[l] * 2 * b) + lon[l]) * b + roll[l])
    }
}

/// Largest number of bands `b` of the orientation partition (N ≈ 10¹¹ samples).
const MAX_BANDS: usize = 32;

/// `n` equal sectors of the circle starting at −π: `of(y, x)` is
/// `⌊(atan2(y, x) + π)·n / 2π⌋` without the arctangent. Angle θ lies past the boundary φ
/// when, on the upper half (y ≥ 0, θ ∈ [0, π]), `x ≤ r cos φ` for φ ≥ 0, and on the lower half
/// (θ = −acos(x/r)) when `x ≥ r cos φ` for φ < 0; the boundaries' cosines are computed once.
#[derive(Clone, Copy, Debug)]
struct Sectors {
    n: usize,
    cos: [f64; 2 * MAX_BANDS],
}

impl Sectors {
    fn new(n: usize) -> Sectors {
        let mut cos = [0.0; 2 * MAX_BANDS];
        for (k, c) in cos.iter_mut().enumerate().take(n).skip(1) {
            *c = (-PI + 2.0 * PI * k as f64 / n as f64).cos();
        }
        Sectors { n, cos }
    }

    /// The sectors of [`LANES`] points `(x, y)`.
    #[inline(always)]
    fn of_lanes(&self, y: &Lanes, x: &Lanes) -> [u32; LANES] {
        let r: Lanes = std::array::from_fn(|l| (x[l] * x[l] + y[l] * y[l]).sqrt());
        let mut idx = [0; LANES];
        for k in 1..self.n {
            // Boundary k lies at φ = −π + 2πk/n, non-negative from k = n/2 on.
            let (upper, cos) = (2 * k >= self.n, self.cos[k]);
            for l in 0..LANES {
                let (above, left, right) = (y[l] >= 0.0, x[l] <= r[l] * cos, x[l] >= r[l] * cos);
                idx[l] += if upper { above & left } else { above | right } as u32;
            }
        }
        idx
    }
}

/// Rotates `v` about unit `a` by the angle with cosine `c` and sine `s`, per lane.
#[inline(always)]
fn rotate_about_lanes(a: &V3, v: &[Lanes; 3], c: &Lanes, s: &Lanes) -> [Lanes; 3] {
    let mut out = [[0.0; LANES]; 3];
    for l in 0..LANES {
        let v = [v[0][l], v[1][l], v[2][l]];
        let par = dot(a, &v);
        let x = cross(a, &v);
        for i in 0..3 {
            out[i][l] = v[i] * c[l] + x[i] * s[l] + a[i] * par * (1.0 - c[l]);
        }
    }
    out
}

/// How points are expressed: relative to the first moving joint's frame, and for an
/// axisymmetric arm reduced to (r, h) with orientations turned back by the azimuth.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub axisymmetric: bool,
    /// First moving joint's axis in its own frame, and two perpendiculars.
    pub axis: V3,
    e1: V3,
    e2: V3,
    pub partition: OrientationPartition,
}

impl Frame {
    pub fn new(model: &Model, ranges: &[JointRange], n: usize) -> Self {
        let a = model.joints[0].axis;
        let axis = [a.x, a.y, a.z];
        let e1 = perpendicular(&axis);
        let e2 = cross(&axis, &e1);
        let r = model.roll_axis;
        let mut partition = OrientationPartition::for_samples(n, [r.x, r.y, r.z]);
        // A tool roll locked at θ turns the tool by θ about the roll axis: the perpendicular
        // turned back by θ is the one the arm locked at 0 would see.
        let roll_lock = model.tool_roll_lock();
        if roll_lock != 0.0 {
            let (s, c) = (-roll_lock).sin_cos();
            partition.perp = mat_vec(&rodrigues(&partition.roll, c, s), &partition.perp);
        }
        Frame { axisymmetric: model.is_axisymmetric(ranges), axis, e1, e2, partition }
    }

    /// Writes the coordinates of [`LANES`] tool positions `p` into `block`, and with
    /// `orientation = Some((d, w))` (the tool's roll axis and the partition's perpendicular)
    /// their orientation bins into the first (up to) [`LANES`] entries of `bins`; all in the
    /// first moving joint's frame. An axisymmetric frame reduces positions to (r, h) and turns the
    /// orientations back by the azimuth.
    #[inline(always)]
    pub(crate) fn put_lanes(
        &self,
        p: &[Lanes; 3],
        orientation: Option<(&[Lanes; 3], &[Lanes; 3])>,
        block: &mut PointBlock,
        bins: &mut [u32],
    ) {
        let n = LANES.min(bins.len());
        let (mut c, mut s) = ([1.0; LANES], [0.0; LANES]);
        if self.axisymmetric {
            let mut out = [[0.0; LANES]; 3];
            for l in 0..LANES {
                let p = [p[0][l], p[1][l], p[2][l]];
                let (h, x1, x2) = (dot(&p, &self.axis), dot(&p, &self.e1), dot(&p, &self.e2));
                let r = (x1 * x1 + x2 * x2).sqrt();
                // Whether orientations are wanted or not (a test on `orientation` here would be
                // a branch in the loop where it is not known at compile time, and keep the loop
                // scalar); unused, the azimuth's cosine and sine are optimised away.
                let off_axis = r > 0.0;
                (c[l], s[l]) = (simd::select(off_axis, x1 / r, 1.0), simd::select(off_axis, -x2 / r, 0.0));
                (out[0][l], out[1][l]) = (r, h);
            }
            block.0 = out;
        } else {
            block.0 = *p;
        }
        if let Some((d, w)) = orientation {
            let b = if self.axisymmetric {
                self.partition.bins_lanes(&rotate_about_lanes(&self.axis, d, &c, &s), &rotate_about_lanes(&self.axis, w, &c, &s))
            } else {
                self.partition.bins_lanes(d, w)
            };
            bins[..n].copy_from_slice(&b[..n]);
        }
    }
}

pub(crate) const CHUNK: usize = 2048;

/// σ_min, k and w of the samples of one chunk (`s.len()` of them). `jacobians(g, cols)` writes
/// the Jacobian columns of samples `g..g + LANES` in lane layout (`cols[j][row][l]`, one entry
/// per moving joint; lanes past the chunk's end repeat its last sample) and records whatever
/// else the caller needs of them. Samples go through the lane-batched kernel; each lane is
/// computed as if alone, so the grouping changes no result. Arms of more than 7 moving joints
/// take the scalar Gram route.
#[inline(always)]
pub(crate) fn chunk_indices(
    dof: usize,
    inv_length: f64,
    s: &mut [f64],
    k: &mut [f64],
    w: &mut [f64],
    mut jacobians: impl FnMut(usize, &mut [[Lanes; 6]]),
) {
    let n = s.len();
    // A numerically singular sample is exactly singular (as in `LocalIndices`): rounding must
    // not hand a structurally singular arm tiny non-zero s and ŝ_G, which a reciprocal cost
    // transform would turn into the best values of a sweep.
    #[inline(always)]
    fn put(s: &mut f64, k: &mut f64, w: &mut f64, smin: f64, smax: f64, prod: f64) {
        let regular = smin > SINGULAR_TOLERANCE * smax;
        *s = simd::select(regular, smin, 0.0);
        *k = simd::select(regular, smax / smin, f64::INFINITY);
        *w = simd::select(regular, prod, 0.0);
    }
    if dof > 7 {
        let mut lanes = vec![[[0.0; LANES]; 6]; dof];
        let mut big = vec![[0.0; 6]; dof];
        for g in (0..n).step_by(LANES) {
            jacobians(g, &mut lanes);
            for l in 0..LANES.min(n - g) {
                for (col, lane_col) in big.iter_mut().zip(&lanes) {
                    *col = lane_col.map(|row| row[l]);
                }
                let mut sv = [0.0; 6];
                let m = gram_singular_values(&big, inv_length, &mut sv);
                let i = g + l;
                put(&mut s[i], &mut k[i], &mut w[i], sv[m - 1], sv[0], sv[..m].iter().product());
            }
        }
        return;
    }
    // Two batches at a time through the kernel (their dependency chains interleave), the last
    // one alone if the chunk has an odd number. `jacobians` has one call site, so that it is
    // inlined once (twice, it was not inlined into the AVX2 copy's code any more).
    let mut batches = [JacobianBatch::new(dof); 2];
    let mut out = [BatchIndices::default(); 2];
    let groups = n.div_ceil(LANES);
    for first in (0..groups).step_by(2) {
        let count = (groups - first).min(2);
        for (h, batch) in batches[..count].iter_mut().enumerate() {
            jacobians((first + h) * LANES, &mut batch.cols[..dof]);
        }
        if count == 2 {
            batch_singular_value_indices_pair(&batches, inv_length, &mut out);
        } else {
            batch_singular_value_indices(&batches[0], inv_length, &mut out[0]);
        }
        let range = first * LANES..n.min((first + count) * LANES);
        let (s, k, w) = (&mut s[range.clone()], &mut k[range.clone()], &mut w[range]);
        type Pair = [f64; 2 * LANES];
        if let (Ok(s), Ok(k), Ok(w)) = (<&mut Pair>::try_from(&mut *s), <&mut Pair>::try_from(&mut *k), <&mut Pair>::try_from(&mut *w)) {
            // A whole pair: one vector loop (the divisions k = σ_max / σ_min included), over
            // the two batches' results laid end to end.
            let (smin, smax, prod): (Pair, Pair, Pair) = (
                std::array::from_fn(|l| out[l / LANES].smin[l % LANES]),
                std::array::from_fn(|l| out[l / LANES].smax[l % LANES]),
                std::array::from_fn(|l| out[l / LANES].product[l % LANES]),
            );
            for l in 0..2 * LANES {
                put(&mut s[l], &mut k[l], &mut w[l], smin[l], smax[l], prod[l]);
            }
        } else {
            for l in 0..s.len() {
                let o = &out[l / LANES];
                let i = l % LANES;
                put(&mut s[l], &mut k[l], &mut w[l], o.smin[i], o.smax[i], o.product[i]);
            }
        }
    }
}

/// Maps the samples through `model` with the moving joints over `ranges`, into `points`.
/// Parallel over fixed chunks, so the result does not depend on the thread count; inside a
/// chunk, [`LANES`] samples go through the chain at once.
pub fn fill_points(model: &Model, ranges: &[JointRange], samples: &JointSamples, opts: &EvalOptions, points: &mut Points) -> Frame {
    let n = samples.len();
    let frame = Frame::new(model, ranges, n);
    points.resize(n);
    points.axisymmetric = frame.axisymmetric;
    points.orientation_bins = frame.partition.bins();
    points.dof = model.dof();
    let fill = Fill {
        chain: Chain::new(model),
        start: Pose::from_isometry(&model.joints[0].origin).inverse(),
        frame,
        ranges,
        cols: model.joints.iter().map(|j| samples.column(j.number)).collect(),
        // Below six moving joints W_OP = W_OF = 0 by definition: no orientation bins needed.
        orientation: opts.orientation && model.dof() >= 6,
        opts,
    };
    let dof = model.dof();
    let Points { coords, bins, s, k, w, .. } = points;
    coords
        .par_chunks_mut(CHUNK / LANES)
        .zip(bins.par_chunks_mut(CHUNK))
        .zip(s.par_chunks_mut(CHUNK).zip(k.par_chunks_mut(CHUNK)).zip(w.par_chunks_mut(CHUNK)))
        .enumerate()
        .for_each_init(
            || (vec![[0.0; LANES]; dof], vec![[0.0; LANES]; dof]),
            |(sin, cos), (c, ((coords, bins), ((s, k), w)))| {
                simd::run(
                    #[inline(always)]
                    || fill.chunk(c * CHUNK, coords, bins, [s, k, w], sin, cos),
                )
            },
        );
    frame
}

/// What every chunk of [`fill_points`] shares.
struct Fill<'a> {
    chain: Chain,
    start: Pose,
    frame: Frame,
    ranges: &'a [JointRange],
    /// Each moving joint's uniform numbers.
    cols: Vec<&'a [f64]>,
    orientation: bool,
    opts: &'a EvalOptions,
}

impl Fill<'_> {
    /// The chunk of samples `base..base + bins.len()`; `sin`, `cos` are scratch.
    #[inline(always)]
    fn chunk(
        &self,
        base: usize,
        coords: &mut [PointBlock],
        bins: &mut [u32],
        [s, k, w]: [&mut [f64]; 3],
        sin: &mut [Lanes],
        cos: &mut [Lanes],
    ) {
        let len = bins.len();
        if self.opts.indices {
            chunk_indices(
                self.chain.dof(),
                self.opts.inv_length,
                s,
                k,
                w,
                #[inline(always)]
                |g, jac| {
                    self.trig(base + g, base + len - 1, sin, cos);
                    let tool = self.chain.jacobian_lanes(&self.start, sin, cos, jac);
                    self.put(&tool, &mut coords[g / LANES], &mut bins[g..]);
                },
            );
        } else {
            for g in (0..len).step_by(LANES) {
                self.trig(base + g, base + len - 1, sin, cos);
                let tool = self.chain.forward_lanes(&self.start, sin, cos);
                self.put(&tool, &mut coords[g / LANES], &mut bins[g..]);
            }
        }
    }

    /// Sines and cosines of samples `first..first + LANES` (`last` repeated past it).
    #[inline(always)]
    fn trig(&self, first: usize, last: usize, sin: &mut [Lanes], cos: &mut [Lanes]) {
        for (jj, r) in self.ranges.iter().enumerate() {
            let mut x = [0.0; LANES];
            // An axisymmetric arm's first joint only turns the workspace: it stays at zero.
            if !(jj == 0 && self.frame.axisymmetric) {
                for (l, x) in x.iter_mut().enumerate() {
                    *x = r.min + self.cols[jj][(first + l).min(last)] * r.width();
                }
            }
            (sin[jj], cos[jj]) = sin_cos_lanes(&x);
        }
    }

    /// The points of the tool poses `tool`, into `block` and the first (up to) [`LANES`] bins.
    #[inline(always)]
    fn put(&self, tool: &PoseLanes, block: &mut PointBlock, bins: &mut [u32]) {
        let part = &self.frame.partition;
        let orientation = self.orientation.then(|| (tool.rotate_vector(&part.roll), tool.rotate_vector(&part.perp)));
        self.frame.put_lanes(&tool.p, orientation.as_ref().map(|(d, w)| (d, w)), block, bins);
    }
}

/// Reusable scratch of the grid estimators.
#[derive(Default, Clone)]
pub struct GridScratch {
    counts: Vec<u32>,
    cell_of: Vec<u32>,
    occupied: Vec<u32>,
    weight: Vec<f64>,
    bits: Vec<u64>,
    ocounts: Vec<u32>,
    ooccupied: Vec<u32>,
}

/// A regular grid over the points' bounding box.
#[derive(Clone, Copy, Debug)]
struct Grid {
    dim: usize,
    delta: f64,
    lo: [f64; 3],
    dims: [usize; 3],
}

impl Grid {
    fn new(dim: usize, delta: f64, lo: [f64; 3], hi: [f64; 3]) -> Grid {
        let mut dims = [1usize; 3];
        for a in 0..dim {
            dims[a] = ((hi[a] - lo[a]) / delta).floor() as usize + 1;
        }
        Grid { dim, delta, lo, dims }
    }

    fn cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Cell of `p` on a `D`-dimensional grid (`D == self.dim`), last axis slowest.
    #[inline(always)]
    fn cell<const D: usize>(&self, p: &[f64; 3]) -> u32 {
        let inv = 1.0 / self.delta;
        let mut idx = 0usize;
        for a in (0..D).rev() {
            let i = (((p[a] - self.lo[a]) * inv) as usize).min(self.dims[a] - 1);
            idx = idx * self.dims[a] + i;
        }
        idx as u32
    }

    /// [`Grid::cell`] of the [`LANES`] points of a block, as one lane loop.
    #[inline(always)]
    fn cells_lanes<const D: usize>(&self, b: &PointBlock) -> [u32; LANES] {
        // In floating point (exact: integers below 2⁵³), one conversion per point: the same
        // cell as `cell`, the coordinates being ≥ lo.
        let inv = 1.0 / self.delta;
        let mut idx = [0.0f64; LANES];
        for a in (0..D).rev() {
            let (top, dim) = ((self.dims[a] - 1) as f64, self.dims[a] as f64);
            for l in 0..LANES {
                let i = ((b.0[a][l] - self.lo[a]) * inv).trunc();
                let i = if i < top { i } else { top };
                idx[l] = idx[l] * dim + i;
            }
        }
        // An integer below 2³² plus 2⁵² has it in the low bits of its representation (a
        // saturating `as u32` costs more than the rest of the loop).
        idx.map(|i| (i + 4_503_599_627_370_496.0).to_bits() as u32)
    }

    fn coords_of(&self, cell: u32) -> [usize; 3] {
        let mut c = cell as usize;
        let mut out = [0; 3];
        for a in 0..self.dim {
            out[a] = c % self.dims[a];
            c /= self.dims[a];
        }
        out
    }

    fn index(&self, ijk: [usize; 3]) -> usize {
        (ijk[2] * self.dims[1] + ijk[1]) * self.dims[0] + ijk[0]
    }

    /// Volume of a cell: a ring for the axisymmetric (r, h) grid, a cube otherwise.
    fn volume(&self, ijk: [usize; 3], axisymmetric: bool) -> f64 {
        let d = self.delta;
        if axisymmetric {
            PI * (2.0 * (ijk[0] as f64 + self.lo[0] / d) + 1.0) * d * d * d
        } else {
            d * d * d
        }
    }

    /// Is any face neighbour of `ijk` unoccupied? The (r = 0) side of a 2-D grid is the axis,
    /// not a boundary.
    fn is_boundary(&self, ijk: [usize; 3], axisymmetric: bool, occupied: impl Fn(usize) -> bool) -> bool {
        for a in 0..self.dim {
            for step in [-1i64, 1] {
                let v = ijk[a] as i64 + step;
                if v < 0 {
                    if axisymmetric && a == 0 && self.lo[0] == 0.0 {
                        continue;
                    }
                    return true;
                }
                if v as usize >= self.dims[a] {
                    return true;
                }
                let mut n = ijk;
                n[a] = v as usize;
                if !occupied(self.index(n)) {
                    return true;
                }
            }
        }
        false
    }
}

fn bounding_box(points: &Points, dim: usize, axisymmetric: bool) -> ([f64; 3], [f64; 3]) {
    let n = points.len();
    let full = &points.coords[..n / LANES];
    let (mut lo, mut hi) = simd::run(
        #[inline(always)]
        || {
            let (mut lo, mut hi) = ([[f64::INFINITY; LANES]; 3], [[f64::NEG_INFINITY; LANES]; 3]);
            for b in full {
                for a in 0..3 {
                    for l in 0..LANES {
                        let x = b.0[a][l];
                        lo[a][l] = if x < lo[a][l] { x } else { lo[a][l] };
                        hi[a][l] = if x > hi[a][l] { x } else { hi[a][l] };
                    }
                }
            }
            let (mut out_lo, mut out_hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
            for a in 0..3 {
                for l in 0..LANES {
                    out_lo[a] = out_lo[a].min(lo[a][l]);
                    out_hi[a] = out_hi[a].max(hi[a][l]);
                }
            }
            (out_lo, out_hi)
        },
    );
    for i in full.len() * LANES..n {
        let p = points.point(i);
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    if axisymmetric {
        lo[0] = 0.0;
    }
    for a in dim..3 {
        lo[a] = 0.0;
        hi[a] = 0.0;
    }
    (lo, hi)
}

/// Counts points per cell of `grid` into `counts` (must be zero), listing occupied cells.
fn count_cells(grid: &Grid, points: &Points, counts: &mut Vec<u32>, cell_of: &mut [u32], occupied: &mut Vec<u32>) {
    if counts.len() < grid.cells() {
        counts.resize(grid.cells(), 0);
    }
    occupied.clear();
    #[inline(always)]
    fn tally(counts: &mut [u32], occupied: &mut Vec<u32>, c: u32) {
        let n = &mut counts[c as usize];
        if *n == 0 {
            occupied.push(c);
        }
        *n += 1;
    }
    // Cells of LANES points at a time (vectorised), then the counts one by one. The dimension
    // as a constant lets the cell computation unroll.
    fn run<const D: usize>(grid: &Grid, points: &Points, counts: &mut [u32], cell_of: &mut [u32], occupied: &mut Vec<u32>) {
        let n = points.len();
        let full = n / LANES;
        simd::run(
            #[inline(always)]
            || {
                for (b, slot) in points.coords[..full].iter().zip(cell_of.chunks_exact_mut(LANES)) {
                    let cells = grid.cells_lanes::<D>(b);
                    slot.copy_from_slice(&cells);
                    for c in cells {
                        tally(counts, occupied, c);
                    }
                }
            },
        );
        for i in full * LANES..n {
            cell_of[i] = grid.cell::<D>(&points.point(i));
            tally(counts, occupied, cell_of[i]);
        }
    }
    if grid.dim == 2 {
        run::<2>(grid, points, counts, cell_of, occupied)
    } else {
        run::<3>(grid, points, counts, cell_of, occupied)
    }
}

fn clear_cells(counts: &mut [u32], occupied: &[u32]) {
    for &c in occupied {
        counts[c as usize] = 0;
    }
}

/// Chooses the cell size so that about `target` cells are occupied (fixed-point iteration),
/// leaving the counts of the final grid in `counts`.
fn fit_grid(
    points: &Points,
    (lo, hi): ([f64; 3], [f64; 3]),
    dim: usize,
    target: f64,
    counts: &mut Vec<u32>,
    cell_of: &mut [u32],
    occupied: &mut Vec<u32>,
) -> Grid {
    let extent: f64 = (0..dim).map(|a| (hi[a] - lo[a]).max(1e-9)).product();
    let max_cells = (16 * points.len()).max(1024) as f64;
    let min_delta = (extent / max_cells).powf(1.0 / dim as f64);
    let mut delta = (extent / target).powf(1.0 / dim as f64).max(min_delta);
    let mut grid = Grid::new(dim, delta, lo, hi);
    for iter in 0..8 {
        count_cells(&grid, points, counts, cell_of, occupied);
        let ratio = occupied.len() as f64 / target;
        if (ratio - 1.0).abs() < 0.05 || iter == 7 {
            break;
        }
        let next = (delta * ratio.powf(1.0 / dim as f64)).max(min_delta);
        if next == delta {
            break;
        }
        clear_cells(counts, occupied);
        delta = next;
        grid = Grid::new(dim, delta, lo, hi);
    }
    grid
}

/// Target number of occupied cells for the volume grid.
pub fn volume_cells(n: usize, dim: usize) -> f64 {
    let n = n as f64;
    if dim == 2 {
        2.5 * n.powf(2.0 / 3.0)
    } else {
        n.powf(0.75)
    }
}

/// Estimates every figure from `points`.
pub fn estimate(points: &Points, opts: &EvalOptions, scratch: &mut GridScratch) -> WorkspaceResult {
    let n = points.len();
    let axisym = points.axisymmetric;
    let dim = if axisym { 2 } else { 3 };
    let mut out = WorkspaceResult { samples: n, axisymmetric: axisym, ..Default::default() };
    if n == 0 {
        return out;
    }
    let GridScratch { counts, cell_of, occupied, weight, bits, ocounts, ooccupied } = scratch;
    cell_of.resize(n, 0);
    let bbox = bounding_box(points, dim, axisym);
    let grid = fit_grid(points, bbox, dim, volume_cells(n, dim), counts, cell_of, occupied);
    // Cell weights: volume, halved on the boundary.
    if weight.len() < grid.cells() {
        weight.resize(grid.cells(), 0.0);
    }
    let mut volume = 0.0;
    let mut boundary = 0usize;
    for &c in occupied.iter() {
        let ijk = grid.coords_of(c);
        let mut v = grid.volume(ijk, axisym);
        if grid.is_boundary(ijk, axisym, |i| counts[i] > 0) {
            v *= 0.5;
            boundary += 1;
        }
        weight[c as usize] = v / counts[c as usize] as f64;
        volume += v;
    }
    out.reachable_volume_m3 = volume;
    out.cell_size_m = grid.delta;
    out.occupied_cells = occupied.len();
    out.boundary_cell_fraction = boundary as f64 / occupied.len() as f64;

    if opts.indices {
        // Two passes (means, then squared deviations), both about the first sample's value:
        // the one-pass E[x²] − E[x]² cancels catastrophically when every k sits at the cap,
        // and even a mean rounded off the common value leaves a spread of ~1e-11, whose
        // reciprocal would dominate a CKPI. About a sample's value, equal values give exactly 0.
        let cap = opts.condition_cap;
        let clampk = |i: usize| points.k[i].min(cap);
        let (s0, k0) = (points.s[0], clampk(0));
        let (mut sw, mut ss, mut sk, mut sd, mut sm, mut js, mut jk) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let mut clamped = 0usize;
        for i in 0..n {
            let wgt = weight[cell_of[i] as usize];
            let (s, k) = (points.s[i] - s0, clampk(i) - k0);
            // NaN counts as clamped.
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            let over = !(points.k[i] <= cap);
            clamped += usize::from(over);
            sw += wgt;
            ss += wgt * s;
            sk += wgt * k;
            sd += wgt / points.k[i];
            sm += wgt * points.w[i];
            js += s;
            jk += k;
        }
        let nf = n as f64;
        let (ds, dk, jds, jdk) = (ss / sw, sk / sw, js / nf, jk / nf);
        let (mut vs, mut vk, mut jvs, mut jvk) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let wgt = weight[cell_of[i] as usize];
            let (s, k) = (points.s[i] - s0, clampk(i) - k0);
            vs += wgt * (s - ds) * (s - ds);
            vk += wgt * (k - dk) * (k - dk);
            jvs += (s - jds) * (s - jds);
            jvk += (k - jdk) * (k - jdk);
        }
        let (ms, mk, jms, jmk) = (s0 + ds, k0 + dk, s0 + jds, k0 + jdk);
        (out.min_singular_value_mean, out.min_singular_value_std) = (ms, (vs / sw).sqrt());
        (out.condition_number_mean, out.condition_number_std) = (mk, (vk / sw).sqrt());
        out.dexterity_mean = sd / sw;
        out.manipulability_mean = sm / sw;
        out.joint_space = JointSpaceMeans {
            min_singular_value_mean: jms,
            min_singular_value_std: (jvs / nf).sqrt(),
            condition_number_mean: jmk,
            condition_number_std: (jvk / nf).sqrt(),
        };
        out.condition_clamped_fraction = clamped as f64 / nf;
    }
    for &c in occupied.iter() {
        weight[c as usize] = 0.0;
    }
    clear_cells(counts, occupied);

    if opts.orientation && points.dof >= 6 {
        let m = points.orientation_bins;
        let words = m.div_ceil(64);
        let target = 0.5 * (n as f64).sqrt();
        let og = fit_grid(points, bbox, dim, target, ocounts, cell_of, ooccupied);
        if bits.len() < og.cells() * words {
            bits.resize(og.cells() * words, 0);
        }
        for i in 0..n {
            let c = cell_of[i] as usize;
            let b = points.bins[i] as usize;
            bits[c * words + b / 64] |= 1u64 << (b % 64);
        }
        // Classify cells: 2 = full, 1 = partial, 0 = neither (kept in the low bits of counts).
        let min_samples = 2 * m as u32;
        let q = 1.0 - 1.0 / m as f64;
        for &c in ooccupied.iter() {
            let nc = ocounts[c as usize];
            let hit: u32 = bits[c as usize * words..(c as usize + 1) * words].iter().map(|w| w.count_ones()).sum();
            let rho = hit as f64 / m as f64;
            let rho_ref = 1.0 - q.powi(nc as i32);
            let class = if nc < min_samples {
                0
            } else if rho >= opts.tau_full * rho_ref {
                2
            } else if rho >= opts.tau_partial * rho_ref {
                1
            } else {
                0
            };
            // From here on `ocounts` holds class + 1 for neighbour look-ups (0 = empty cell).
            ocounts[c as usize] = class + 1;
        }
        let (mut full, mut partial) = (0.0, 0.0);
        for &c in ooccupied.iter() {
            let cls = ocounts[c as usize] - 1;
            if cls == 0 {
                continue;
            }
            let ijk = og.coords_of(c);
            let v = og.volume(ijk, axisym);
            let full_edge = og.is_boundary(ijk, axisym, |i| ocounts[i] == 3);
            let partial_edge = og.is_boundary(ijk, axisym, |i| ocounts[i] >= 2);
            if cls == 2 {
                full += if full_edge { 0.5 * v } else { v };
            }
            partial += if partial_edge { 0.5 * v } else { v };
        }
        out.full_orientation_volume_m3 = full;
        out.partial_orientation_volume_m3 = partial;
        out.orientation_cell_size_m = og.delta;
        out.orientation_bins = m;
        for &c in ooccupied.iter() {
            bits[c as usize * words..(c as usize + 1) * words].fill(0);
        }
        clear_cells(ocounts, ooccupied);
    }
    out
}

/// Points and grid scratch for repeated evaluations without allocation.
#[derive(Default, Clone)]
pub struct Evaluator {
    pub points: Points,
    pub scratch: GridScratch,
}

impl Evaluator {
    pub fn new() -> Self {
        Self::default()
    }

    /// Evaluates `model` with its moving joints over `ranges` on `samples`.
    pub fn evaluate(&mut self, model: &Model, ranges: &[JointRange], samples: &JointSamples, opts: &EvalOptions) -> WorkspaceResult {
        fill_points(model, ranges, samples, opts, &mut self.points);
        estimate(&self.points, opts, &mut self.scratch)
    }
}

/// One-shot evaluation over the model's physical limits.
pub fn evaluate(model: &Model, samples: &JointSamples, opts: &EvalOptions) -> WorkspaceResult {
    Evaluator::new().evaluate(model, &model.physical_limits(), samples, opts)
}

/// Convergence record: the figures at N/4, N/2 and N samples.
#[derive(Clone, Debug, Serialize)]
pub struct ConvergencePoint {
    pub samples: usize,
    pub reachable_volume_m3: f64,
    pub full_orientation_volume_m3: f64,
    pub min_singular_value_mean: f64,
    pub condition_number_mean: f64,
}

/// The estimates at N/4, N/2 and N (same seed: nested sample sets).
pub fn convergence(model: &Model, ranges: &[JointRange], samples: &JointSamples, opts: &EvalOptions) -> Vec<ConvergencePoint> {
    let n = samples.len();
    let mut ev = Evaluator::new();
    [n / 4, n / 2, n]
        .iter()
        .filter(|&&m| m > 0)
        .map(|&m| {
            let r = ev.evaluate(model, ranges, &samples.prefix(m), opts);
            ConvergencePoint {
                samples: m,
                reachable_volume_m3: r.reachable_volume_m3,
                full_orientation_volume_m3: r.full_orientation_volume_m3,
                min_singular_value_mean: r.min_singular_value_mean,
                condition_number_mean: r.condition_number_mean,
            }
        })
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Equal values have exactly zero spread, however the volume weights round.
    #[test]
    fn spread_of_equal_values_is_exactly_zero() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let n = 5000;
        let mut p = Points { dof: 7, ..Default::default() };
        p.resize(n);
        for i in 0..n {
            p.set_point(i, [rng.gen_range(0.0..3.0), rng.gen_range(-2.0..2.0), rng.gen_range(-1.0..1.0)]);
            p.s[i] = 0.125;
            p.k[i] = if i % 2 == 0 { f64::INFINITY } else { 2e3 };
            p.w[i] = 0.0;
        }
        let opts = EvalOptions { orientation: false, ..Default::default() };
        let r = estimate(&p, &opts, &mut GridScratch::default());
        assert_eq!(r.condition_number_mean, 1000.0);
        assert_eq!(r.condition_number_std, 0.0);
        assert_eq!(r.min_singular_value_mean, 0.125);
        assert_eq!(r.min_singular_value_std, 0.0);
        assert_eq!(r.joint_space.condition_number_std, 0.0);
        assert_eq!(r.condition_clamped_fraction, 1.0);
    }

    #[test]
    fn lane_cells_agree_with_the_scalar_cell() {
        // Blocks of random points, some on the box's faces and cell edges, on 2-D and 3-D
        // grids whose last cells are clamped (hi beyond the last whole cell).
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let (lo, hi) = ([0.0, -2.0, -1.0], [3.0, 2.0, 1.0]);
        for dim in [2, 3] {
            for delta in [0.07, 0.25, 0.5, 1.3] {
                let grid = Grid::new(dim, delta, lo, hi);
                for _ in 0..2000 {
                    let mut b = PointBlock::default();
                    for a in 0..3 {
                        for l in 0..LANES {
                            b.0[a][l] = match rng.gen_range(0..4) {
                                0 => lo[a],
                                1 => hi[a],
                                2 => lo[a] + delta * rng.gen_range(0..8) as f64,
                                _ => rng.gen_range(lo[a]..hi[a]),
                            }
                            .min(hi[a]);
                        }
                    }
                    let cells = if dim == 2 { grid.cells_lanes::<2>(&b) } else { grid.cells_lanes::<3>(&b) };
                    for l in 0..LANES {
                        let p = [b.0[0][l], b.0[1][l], b.0[2][l]];
                        let one = if dim == 2 { grid.cell::<2>(&p) } else { grid.cell::<3>(&p) };
                        assert_eq!(cells[l], one, "dim {dim}, Δ {delta}, {p:?}");
                        assert!((one as usize) < grid.cells());
                    }
                }
            }
        }
    }

    /// `bins_lanes` against the bins from the spherical angles by arctangents.
    #[test]
    fn orientation_bins_agree_with_the_angles() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for n in [100usize, 50_000, 10_000_000] {
            let part = OrientationPartition::for_samples(n, [0.0, 0.0, 1.0]);
            let b = part.b;
            let sector = |y: f64, x: f64, m: usize| {
                let t = (y.atan2(x) + PI) / (2.0 * PI) * m as f64;
                ((t as usize).min(m - 1), (t - t.round()).abs())
            };
            for _ in 0..5_000 {
                let mut unit = || normalize(std::array::from_fn(|_| rng.gen_range(-1.0..1.0)));
                let d = unit();
                let w = normalize(cross(&d, &unit()));
                let t = (d[2] + 1.0) * 0.5 * b as f64;
                let band = (t as usize).min(b - 1);
                let (lon, lon_edge) = sector(d[1], d[0], 2 * b);
                let k = if d[2].abs() >= 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 0.0, 1.0] };
                let f1 = normalize(cross(&k, &d));
                let (roll, roll_edge) = sector(dot(&w, &cross(&d, &f1)), dot(&w, &f1), b);
                // Rounding may differ right on a boundary.
                if (t - t.round()).abs() < 1e-9 || lon_edge < 1e-9 || roll_edge < 1e-9 {
                    continue;
                }
                let lanes = |v: V3| v.map(|x| [x; LANES]);
                let got = part.bins_lanes(&lanes(d), &lanes(w));
                assert_eq!(got[LANES - 1] as usize, (band * 2 * b + lon) * b + roll, "N {n}, d {d:?}, w {w:?}");
                assert!((got[0] as usize) < part.bins());
            }
        }
    }

    #[test]
    fn sectors_agree_with_the_arctangent() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for n in [1usize, 2, 3, 4, 5, 8, 13, 24, 64] {
            let s = Sectors::new(n);
            for _ in 0..20_000 {
                let (x, y): (f64, f64) = (rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
                let t = (y.atan2(x) + PI) / (2.0 * PI) * n as f64;
                // Rounding may differ right on a boundary.
                if (t - t.round()).abs() < 1e-9 {
                    continue;
                }
                assert_eq!(s.of_lanes(&[y; LANES], &[x; LANES])[3] as usize, (t as usize).min(n - 1), "n {n}, ({x}, {y})");
            }
            // The axes and the boundary at ±π.
            for (y, x) in [(0.0f64, 1.0f64), (1.0, 0.0), (-1.0, 0.0), (0.0, -1.0), (-1e-300, -1.0)] {
                let t = ((y.atan2(x) + PI) / (2.0 * PI) * n as f64) as usize;
                let got = s.of_lanes(&[y; LANES], &[x; LANES])[5] as usize;
                assert!(
                    got == t.min(n - 1) || (t as i64 - got as i64).abs() == 1 || (got == 0 && t >= n - 1),
                    "n {n}, ({x}, {y}): {got} vs {t}"
                );
            }
        }
    }
}
