//! The samples mapped through the arm to points: tool positions and orientation bins in the
//! first moving joint's frame, σ_min, k and w.

use super::orientation::{rotate_about_lanes, OrientationPartition};
use super::EvalOptions;
use crate::indices::{
    batch_singular_value_indices, batch_singular_value_indices_pair, gram_singular_values, BatchIndices, JacobianBatch, SINGULAR_TOLERANCE,
};
use crate::kinematics::{cross, dot, mat_vec, perpendicular, rodrigues, sin_cos_lanes, Chain, Pose, PoseLanes, V3};
use crate::model::{JointRange, Model};
use crate::sampling::JointSamples;
use crate::simd::{self, Lanes, LANES};
use rayon::prelude::*;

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
    /// Orientation bin per sample.
    pub bins: Vec<u32>,
    /// σ_min per sample.
    pub s: Vec<f64>,
    /// k per sample (∞ when singular).
    pub k: Vec<f64>,
    /// w per sample.
    pub w: Vec<f64>,
    /// Whether `coords` are (r, h).
    pub axisymmetric: bool,
    /// Bins of the partition the samples were binned in.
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

    /// Samples.
    pub fn len(&self) -> usize {
        self.bins.len()
    }

    /// Whether there is none.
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

/// How points are expressed: relative to the first moving joint's frame, and for an
/// axisymmetric arm reduced to (r, h) with orientations turned back by the azimuth.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    /// Whether points are reduced to (r, h).
    pub axisymmetric: bool,
    /// First moving joint's axis in its own frame, and two perpendiculars.
    pub axis: V3,
    e1: V3,
    e2: V3,
    /// The partition orientations are binned in.
    pub partition: OrientationPartition,
}

impl Frame {
    /// The frame of `model` over `ranges` for `n` samples.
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

impl Frame {
    /// The point (in the first moving joint's frame) with coordinates `coords`: the inverse of
    /// [`Frame::point_of`]'s coordinates, at azimuth 0 for an axisymmetric frame.
    pub(crate) fn position_of(&self, coords: [f64; 3]) -> V3 {
        if self.axisymmetric {
            std::array::from_fn(|i| coords[0] * self.e1[i] + coords[1] * self.axis[i])
        } else {
            coords
        }
    }

    /// The azimuth of point `p` (in the first moving joint's frame) about the first joint's
    /// axis, from `e1` towards `e2`; 0 for a frame that is not axisymmetric.
    pub(crate) fn azimuth(&self, p: &V3) -> f64 {
        if self.axisymmetric {
            dot(p, &self.e2).atan2(dot(p, &self.e1))
        } else {
            0.0
        }
    }

    /// The coordinates and the orientation bin of the point of tool pose `tool` (in the first
    /// moving joint's frame), as [`fill_points`] computes them.
    pub(crate) fn point_of(&self, tool: &Pose) -> ([f64; 3], u32) {
        let lanes = PoseLanes::splat(tool);
        let (d, w) = (lanes.rotate_vector(&self.partition.roll), lanes.rotate_vector(&self.partition.perp));
        let mut block = PointBlock::default();
        let mut bins = [0u32; 1];
        self.put_lanes(&lanes.p, Some((&d, &w)), &mut block, &mut bins);
        (std::array::from_fn(|a| block.0[a][0]), bins[0])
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
