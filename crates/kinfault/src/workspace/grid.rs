//! The estimators' grids: a regular grid over the points' bounding box, fitted to a target
//! number of occupied cells.

use super::{PointBlock, Points};
use crate::simd::{self, LANES};
use std::f64::consts::PI;

/// Reusable scratch of the grid estimators.
#[derive(Default, Clone)]
pub struct GridScratch {
    pub(super) counts: Vec<u32>,
    pub(super) cell_of: Vec<u32>,
    pub(super) occupied: Vec<u32>,
    /// Volume of each occupied cell of the volume grid (halved on the boundary), in the order
    /// of `occupied`.
    pub(super) volume: Vec<f64>,
    pub(super) weight: Vec<f64>,
    /// The orientation lattice's bitsets of orientation bins, per cell, and a second buffer.
    pub(super) bits: Vec<u64>,
    pub(super) bits_tmp: Vec<u64>,
    /// Samples per lattice cell.
    pub(super) ocounts: Vec<u32>,
    /// Samples per window, then each cell's shares of W_OP and W_OF (and a second buffer).
    pub(super) wcounts: Vec<u32>,
    pub(super) wcounts_tmp: Vec<u32>,
    /// Each lattice cell's orientation class (and a second buffer).
    pub(super) class: Vec<u8>,
    pub(super) class_tmp: Vec<u8>,
    /// The jackknife's scratch: each volume cell's blocks (a bit each) and its index among
    /// the occupied cells, the marks of [`super::jackknife::volume_changes`], each block's
    /// changed W_P cells, the per cell and block sums of the global indices, and the W_P
    /// volumes of one replicate.
    pub(super) mask: Vec<u16>,
    pub(super) slot: Vec<u32>,
    pub(super) stamp: Vec<u32>,
    pub(super) epoch: u32,
    pub(super) changes: Vec<Vec<(u32, f64)>>,
    pub(super) sums: Vec<f64>,
    pub(super) replicate_volume: Vec<f64>,
    /// The completion's scratch and results ([`super::completion`]): each lattice cell's
    /// samples (a counting sort: `cell_start`, `cell_samples`), and the estimate's classes
    /// once IK decided them (2 in W_OF, 1 in W_OP only, 0 neither), which its replicates keep.
    pub(super) cell_start: Vec<u32>,
    pub(super) cell_samples: Vec<u32>,
    pub(super) completed: Vec<u8>,
}

/// Longest padded line [`Grid::box_filter`] folds on the stack.
const LINE_STACK: usize = 512;

/// A regular grid over the points' bounding box.
#[derive(Clone, Copy, Debug)]
pub(super) struct Grid {
    pub(super) dim: usize,
    pub(super) delta: f64,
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

    /// The most cells along an axis.
    pub(super) fn max_dim(&self) -> usize {
        self.dims[0].max(self.dims[1]).max(self.dims[2])
    }

    pub(super) fn cells(&self) -> usize {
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

    pub(super) fn coords_of(&self, cell: u32) -> [usize; 3] {
        let mut c = cell as usize;
        let mut out = [0; 3];
        for a in 0..self.dim {
            out[a] = c % self.dims[a];
            c /= self.dims[a];
        }
        out
    }

    /// The centre of `cell` (0 along the axes past `dim`).
    pub(super) fn center(&self, cell: u32) -> [f64; 3] {
        let ijk = self.coords_of(cell);
        std::array::from_fn(|a| if a < self.dim { self.lo[a] + (ijk[a] as f64 + 0.5) * self.delta } else { 0.0 })
    }

    /// Calls `f` with the index of every cell of the grid at Chebyshev distance exactly `d`
    /// from `ijk`, in index order.
    pub(super) fn for_each_at(&self, ijk: [usize; 3], d: usize, mut f: impl FnMut(usize)) {
        let span = |a: usize| if a < self.dim { ijk[a].saturating_sub(d)..(ijk[a] + d + 1).min(self.dims[a]) } else { 0..1 };
        for k in span(2) {
            for j in span(1) {
                for i in span(0) {
                    let far = [i, j, k].iter().zip(ijk).take(self.dim).any(|(&x, y)| x.abs_diff(y) == d);
                    if far || d == 0 {
                        f(self.index([i, j, k]));
                    }
                }
            }
        }
    }

    pub(super) fn index(&self, ijk: [usize; 3]) -> usize {
        (ijk[2] * self.dims[1] + ijk[1]) * self.dims[0] + ijk[0]
    }

    /// Volume of a cell: a ring for the axisymmetric (r, h) grid, a cube otherwise.
    pub(super) fn volume(&self, ijk: [usize; 3], axisymmetric: bool) -> f64 {
        let d = self.delta;
        if axisymmetric {
            PI * (2.0 * (ijk[0] as f64 + self.lo[0] / d) + 1.0) * d * d * d
        } else {
            d * d * d
        }
    }

    /// The grid whose cells are blocks of `k`×`k`(×`k`) cells of this one, on the same
    /// lattice origin: its cell edge is `k·Δ`, and cell `(i, j, l)` of this grid lies in cell
    /// `(i / k, j / k, l / k)` of it ([`Grid::coarse_cell`]). The last block along an axis may
    /// stick out past this grid's last cell.
    pub(super) fn coarsened(&self, k: usize) -> Grid {
        let mut dims = [1usize; 3];
        for a in 0..self.dim {
            dims[a] = self.dims[a].div_ceil(k);
        }
        Grid { dim: self.dim, delta: k as f64 * self.delta, lo: self.lo, dims }
    }

    /// The cell of `coarse` (this grid [`Grid::coarsened`] by `k`) that holds this grid's
    /// `cell`: integer division of the cell's coordinates, so that every point of a cell of
    /// this grid lies in one cell of the coarser grid, with no rounding of positions.
    #[inline]
    pub(super) fn coarse_cell(&self, coarse: &Grid, k: usize, cell: u32) -> u32 {
        let ijk = self.coords_of(cell);
        coarse.index([ijk[0] / k, ijk[1] / k, ijk[2] / k]) as u32
    }

    /// Replaces each cell's value (`words` values per cell in `data`) by the fold with `op` of
    /// the values of the (2h+1)^dim cells around it, cells outside the grid left out (they
    /// count as `identity`, which `op` must leave unchanged): one pass per axis (the box is
    /// separable), through `tmp` (of the same length). Each pass is the van Herk–Gil–Werman
    /// algorithm: along a line padded by h identities at either end and cut into blocks of
    /// 2h + 1, a window is the suffix fold of its first cell's block and the prefix fold of
    /// its last cell's, the same three `op`s per cell whatever h (the direct fold takes 2h).
    /// The two parts are disjoint, so it serves sums as well as unions and minima.
    pub(super) fn box_filter<T: Copy>(&self, h: usize, words: usize, data: &mut [T], tmp: &mut [T], identity: T, op: impl Fn(T, T) -> T) {
        let cells = self.cells();
        let (mut src, mut dst) = (&mut *data, &mut *tmp);
        let w = 2 * h + 1;
        let mut stride = 1;
        for a in 0..self.dim {
            let dim = self.dims[a];
            let padded = (dim + 2 * h).div_ceil(w) * w;
            // The prefix and suffix folds of one line, on the stack unless the line is long.
            let mut stack = [[identity; LINE_STACK]; 2];
            let mut heap = Vec::new();
            let (prefix, suffix) = if padded <= LINE_STACK {
                let [p, s] = &mut stack;
                (&mut p[..padded], &mut s[..padded])
            } else {
                heap.resize(2 * padded, identity);
                heap.split_at_mut(padded)
            };
            for line in 0..cells / dim {
                let base = (line / stride) * stride * dim + line % stride;
                for word in 0..words {
                    let at = |i: usize| (base + i * stride) * words + word;
                    // Padded position j holds cell j − h of the line.
                    let x = |j: usize| if j >= h && j < h + dim { src[at(j - h)] } else { identity };
                    for block in (0..padded).step_by(w) {
                        let mut acc = identity;
                        for j in block..block + w {
                            acc = op(acc, x(j));
                            prefix[j] = acc;
                        }
                        let mut acc = identity;
                        for j in (block..block + w).rev() {
                            acc = op(x(j), acc);
                            suffix[j] = acc;
                        }
                    }
                    // Cell i's window is padded positions i..=i + 2h.
                    // (A block's first cell needs its suffix alone.)
                    for (i, d) in (0..dim).zip((0..w).cycle()) {
                        dst[at(i)] = if d == 0 { suffix[i] } else { op(suffix[i], prefix[i + w - 1]) };
                    }
                }
            }
            std::mem::swap(&mut src, &mut dst);
            stride *= dim;
        }
        // After an odd number of passes the result is in `tmp`.
        if self.dim % 2 == 1 {
            data[..cells * words].copy_from_slice(&tmp[..cells * words]);
        }
    }

    /// Whether a face neighbour of `ijk` inside the grid satisfies `pred` (cells outside the
    /// grid do not count).
    pub(super) fn any_neighbour(&self, ijk: [usize; 3], pred: impl Fn(usize) -> bool) -> bool {
        self.face_neighbours(ijk).any(pred)
    }

    /// The face neighbours of `ijk` inside the grid.
    pub(super) fn face_neighbours(&self, ijk: [usize; 3]) -> impl Iterator<Item = usize> + '_ {
        (0..self.dim).flat_map(move |a| {
            [-1i64, 1].into_iter().filter_map(move |step| {
                let v = ijk[a] as i64 + step;
                (v >= 0 && (v as usize) < self.dims[a]).then(|| {
                    let mut n = ijk;
                    n[a] = v as usize;
                    self.index(n)
                })
            })
        })
    }

    /// Is any face neighbour of `ijk` unoccupied? The (r = 0) side of a 2-D grid is the axis,
    /// not a boundary.
    pub(super) fn is_boundary(&self, ijk: [usize; 3], axisymmetric: bool, occupied: impl Fn(usize) -> bool) -> bool {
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

pub(super) fn bounding_box(points: &Points, dim: usize, axisymmetric: bool) -> ([f64; 3], [f64; 3]) {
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

pub(super) fn clear_cells(counts: &mut [u32], occupied: &[u32]) {
    for &c in occupied {
        counts[c as usize] = 0;
    }
}

/// Chooses the cell size so that about `target` cells are occupied (fixed-point iteration),
/// leaving the counts of the final grid in `counts`.
pub(super) fn fit_grid(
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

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

    /// The separable box filter against the fold over every cell of the box, on 2-D and 3-D
    /// grids, with sums, unions of bits and minima, boxes from one cell to wider than the grid,
    /// and lines longer than the stack's buffer.
    #[test]
    fn box_filter_agrees_with_the_direct_fold() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for (dim, delta, hi) in [(2, 0.25, [3.3, 1.7, 0.0]), (3, 0.25, [1.2, 0.9, 0.7]), (2, 0.01, [6.0, 0.02, 0.0])] {
            let grid = Grid::new(dim, delta, [0.0; 3], hi);
            assert_eq!(dim == 2 && delta == 0.01, grid.max_dim() > LINE_STACK);
            let cells = grid.cells();
            for h in [0usize, 1, 2, 3, 7] {
                let direct = |c: usize, f: &dyn Fn(usize)| {
                    let ijk = grid.coords_of(c as u32);
                    for other in 0..cells {
                        let o = grid.coords_of(other as u32);
                        if (0..dim).all(|a| o[a].abs_diff(ijk[a]) <= h) {
                            f(other);
                        }
                    }
                };
                let counts: Vec<u32> = (0..cells).map(|_| rng.gen_range(0..5)).collect();
                let mut sum = counts.clone();
                grid.box_filter(h, 1, &mut sum, &mut vec![0; cells], 0, |a, b| a + b);
                let words = 2;
                let bits: Vec<u64> = (0..cells * words).map(|_| rng.gen::<u64>() & rng.gen::<u64>() & rng.gen::<u64>()).collect();
                let mut union = bits.clone();
                grid.box_filter(h, words, &mut union, &mut vec![0; cells * words], 0, |a, b| a | b);
                let class: Vec<u8> = (0..cells).map(|_| rng.gen_range(0..3)).collect();
                let mut lowest = class.clone();
                grid.box_filter(h, 1, &mut lowest, &mut vec![0; cells], u8::MAX, |a, b| a.min(b));
                for c in 0..cells {
                    let (s, u, l) = (std::cell::Cell::new(0), std::cell::Cell::new([0u64; 2]), std::cell::Cell::new(u8::MAX));
                    direct(c, &|o| {
                        s.set(s.get() + counts[o]);
                        u.set([u.get()[0] | bits[o * words], u.get()[1] | bits[o * words + 1]]);
                        l.set(l.get().min(class[o]));
                    });
                    assert_eq!(sum[c], s.get(), "dim {dim}, h {h}, cell {c}");
                    assert_eq!(union[c * words..(c + 1) * words], u.get(), "dim {dim}, h {h}, cell {c}");
                    assert_eq!(lowest[c], l.get(), "dim {dim}, h {h}, cell {c}");
                }
            }
        }
    }
}
