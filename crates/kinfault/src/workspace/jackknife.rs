//! Error bars from the samples already drawn: the grouped jackknife (docs/ESTIMATORS.md,
//! "Error bars").
//!
//! The N samples are cut into [`BLOCKS`] contiguous blocks (the samples are independent, so
//! any fixed partition will do). Replicate g is every figure estimated with block g left out,
//! on the grid, the orientation lattice and the window of the full estimate; the standard
//! error of a figure θ is `√((G−1)/G · Σ_g (θ_g − θ̄)²)`. The blocks are the same at every
//! lock angle of a sweep (common random numbers), so the replicates of two angles, and of
//! anything computed from a whole sweep (the CKPI), are paired: the error of a difference is
//! the jackknife of the differences. Each replicate is computed exactly, not refitted:
//!
//! * W_P: a cell leaves W_P in replicate g only when all its samples are in block g, and a
//!   cell's boundary status changes only beside such a cell, so the replicates are W_P minus a
//!   few local changes (`volume_changes`).
//! * The global indices: per cell and block sums of the samples' values, so a replicate is a
//!   pass over the occupied cells (`index_replicates`).
//! * W_OP and W_OF: the closing run again without the block's samples (the caller).

use super::grid::Grid;
use super::Points;
use std::ops::Range;

/// Blocks of the jackknife, G. Ten replicates give the standard error with G − 1 = 9 degrees
/// of freedom, so a 95 % interval is ±[`T_95`] standard errors.
pub const BLOCKS: usize = 10;

/// The 97.5 % quantile of Student's t with G − 1 = 9 degrees of freedom: the half-width of a
/// 95 % interval in standard errors.
pub const T_95: f64 = 2.262;

/// The samples of block `g` of `n`: sample i is in block ⌊i·G/n⌋.
pub fn block_range(g: usize, n: usize) -> Range<usize> {
    (g * n).div_ceil(BLOCKS)..((g + 1) * n).div_ceil(BLOCKS)
}

/// The jackknife standard error of each figure from its replicates (NaN without replicates).
pub fn standard_errors<const K: usize>(replicates: &[[f64; K]]) -> [f64; K] {
    std::array::from_fn(|f| standard_error(replicates.iter().map(|r| r[f])))
}

/// The jackknife standard error `√((G−1)/G · Σ (θ_g − θ̄)²)` of one figure's replicates (NaN
/// for fewer than two).
pub fn standard_error(replicates: impl Iterator<Item = f64> + Clone) -> f64 {
    let g = replicates.clone().count();
    if g < 2 {
        return f64::NAN;
    }
    let mean = replicates.clone().sum::<f64>() / g as f64;
    let ss: f64 = replicates.map(|x| (x - mean) * (x - mean)).sum();
    ((g - 1) as f64 / g as f64 * ss).sqrt()
}

/// The standard error of value `j` from replicates laid out `[g][j]`.
pub fn column_error(replicates: &[Vec<f64>], j: usize) -> f64 {
    standard_error(replicates.iter().map(|r| r[j]))
}

/// The standard error of each of `columns` values from replicates laid out `[g][j]`.
pub fn column_errors(replicates: &[Vec<f64>], columns: usize) -> Vec<f64> {
    (0..columns).map(|j| column_error(replicates, j)).collect()
}

/// Each sample's block in a bit of its volume cell's `mask` (zero before, for every cell).
pub(super) fn block_masks(cell_of: &[u32], mask: &mut [u16]) {
    let n = cell_of.len();
    for g in 0..BLOCKS {
        for &c in &cell_of[block_range(g, n)] {
            mask[c as usize] |= 1 << g;
        }
    }
}

/// For each block g, `changes[g]` lists the W_P cells (by their index in `occupied`) whose
/// counted volume differs when block g is left out, with that volume: the cells all of whose
/// samples are in block g (volume 0), and their occupied face neighbours that become boundary
/// cells (counted half). `volumes` are the full estimate's counted volumes, `mask` each cell's
/// blocks ([`block_masks`]), `slot` each occupied cell's index in `occupied`; `stamp` and
/// `epoch` mark the cells already looked at.
#[allow(clippy::too_many_arguments)]
pub(super) fn volume_changes(
    grid: &Grid,
    axisymmetric: bool,
    occupied: &[u32],
    volumes: &[f64],
    mask: &[u16],
    slot: &[u32],
    (stamp, epoch): (&mut [u32], &mut u32),
    changes: &mut [Vec<(u32, f64)>],
) {
    for c in changes.iter_mut() {
        c.clear();
    }
    for (o, &c) in occupied.iter().enumerate() {
        let m = mask[c as usize];
        if m.count_ones() == 1 {
            changes[m.trailing_zeros() as usize].push((o as u32, 0.0));
        }
    }
    for (g, list) in changes.iter_mut().enumerate() {
        let keep = !(1u16 << g);
        if *epoch == u32::MAX {
            stamp.fill(0);
            *epoch = 0;
        }
        *epoch += 1;
        let tag = *epoch;
        for k in 0..list.len() {
            let ijk = grid.coords_of(occupied[list[k].0 as usize]);
            for nb in grid.face_neighbours(ijk) {
                if mask[nb] & keep == 0 || stamp[nb] == tag {
                    continue;
                }
                stamp[nb] = tag;
                let nijk = grid.coords_of(nb as u32);
                let mut v = grid.volume(nijk, axisymmetric);
                if grid.is_boundary(nijk, axisymmetric, |i| mask[i] & keep != 0) {
                    v *= 0.5;
                }
                let o = slot[nb];
                if v != volumes[o as usize] {
                    list.push((o, v));
                }
            }
        }
    }
}

/// Per-sample values the global indices sum: the count, σ_min and its square, the clamped k
/// and its square (both about the first sample's value, as the estimate takes them), 1/k, w.
const STATS: usize = 7;

/// The global indices of each replicate: `out[g][3..]` gets s̄_G, ŝ_G, k̄_G, k̂_G, the mean
/// dexterity and manipulability (the order of `FIGURES`) with block g left out, each replicate cell
/// weighing its counted volume in that replicate (`volumes`, corrected by `changes[g]`) over
/// its samples left. `slot[cell_of[i]]` is sample i's cell among the `cells` occupied ones;
/// `sums` is scratch.
#[allow(clippy::too_many_arguments)]
pub(super) fn index_replicates(
    points: &Points,
    cap: f64,
    cell_of: &[u32],
    slot: &[u32],
    volumes: &[f64],
    changes: &[Vec<(u32, f64)>],
    sums: &mut Vec<f64>,
    out: &mut [[f64; super::FIGURES]; BLOCKS],
) {
    let n = points.len();
    let cells = volumes.len();
    sums.clear();
    sums.resize(cells * BLOCKS * STATS, 0.0);
    let clampk = |i: usize| points.k[i].min(cap);
    let (s0, k0) = (points.s[0], clampk(0));
    for g in 0..BLOCKS {
        for i in block_range(g, n) {
            let at = (slot[cell_of[i] as usize] as usize * BLOCKS + g) * STATS;
            let (s, k) = (points.s[i] - s0, clampk(i) - k0);
            let x = [1.0, s, s * s, k, k * k, 1.0 / points.k[i], points.w[i]];
            for (acc, v) in sums[at..at + STATS].iter_mut().zip(x) {
                *acc += v;
            }
        }
    }
    // acc[g]: the volume, then the volume-weighted cell means of stats 1..7.
    let mut acc = [[0.0f64; STATS]; BLOCKS];
    // Each cell's totals over its blocks (a cell's stats with block g left out are its totals
    // less block g's).
    let total = |o: usize| -> [f64; STATS] {
        let mut t = [0.0; STATS];
        for block in sums[o * BLOCKS * STATS..(o + 1) * BLOCKS * STATS].chunks_exact(STATS) {
            for s in 0..STATS {
                t[s] += block[s];
            }
        }
        t
    };
    // The cell's means with block g left out, and whether any sample is left.
    let left = |o: usize, g: usize, t: &[f64; STATS]| -> Option<[f64; STATS]> {
        let block = &sums[(o * BLOCKS + g) * STATS..(o * BLOCKS + g + 1) * STATS];
        let count = t[0] - block[0];
        (count > 0.0).then(|| std::array::from_fn(|s| (t[s] - block[s]) / count))
    };
    for o in 0..cells {
        let t = total(o);
        for (g, a) in acc.iter_mut().enumerate() {
            if let Some(mean) = left(o, g, &t) {
                let v = volumes[o];
                a[0] += v;
                for s in 1..STATS {
                    a[s] += v * mean[s];
                }
            }
        }
    }
    for (g, list) in changes.iter().enumerate() {
        for &(o, v) in list {
            if let Some(mean) = left(o as usize, g, &total(o as usize)) {
                let dv = v - volumes[o as usize];
                acc[g][0] += dv;
                for s in 1..STATS {
                    acc[g][s] += dv * mean[s];
                }
            }
        }
    }
    for (a, r) in acc.iter().zip(out.iter_mut()) {
        let m = a.map(|x| x / a[0]);
        let spread = |mean: f64, square: f64| (square - mean * mean).max(0.0).sqrt();
        r[3..].copy_from_slice(&[s0 + m[1], spread(m[1], m[2]), k0 + m[3], spread(m[3], m[4]), m[5], m[6]]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_blocks_partition_the_samples_in_order() {
        for n in [1usize, 9, 10, 11, 99, 1000, 12345] {
            let mut next = 0;
            for g in 0..BLOCKS {
                let r = block_range(g, n);
                assert_eq!(r.start, next);
                for i in r.clone() {
                    assert_eq!(i * BLOCKS / n, g);
                }
                next = r.end;
            }
            assert_eq!(next, n);
        }
    }

    /// The jackknife of a sample mean is the textbook standard error s/√N, exactly, for
    /// blocks of equal size.
    #[test]
    fn the_jackknife_of_a_mean_is_its_standard_error() {
        let x: Vec<f64> = (0..1000).map(|i| ((i * 7919) % 1000) as f64 / 1000.0).collect();
        let n = x.len();
        let total: f64 = x.iter().sum();
        let reps: Vec<[f64; 1]> = (0..BLOCKS)
            .map(|g| {
                let r = block_range(g, n);
                [(total - x[r.clone()].iter().sum::<f64>()) / (n - r.len()) as f64]
            })
            .collect();
        let se = standard_errors(&reps)[0];
        // The grouped jackknife of a mean equals the standard error of the mean of the block
        // means: √(Σ (m_g − m̄)² / (G (G − 1))).
        let means: Vec<f64> = (0..BLOCKS).map(|g| x[block_range(g, n)].iter().sum::<f64>() / (n / BLOCKS) as f64).collect();
        let mbar = means.iter().sum::<f64>() / BLOCKS as f64;
        let expect = (means.iter().map(|m| (m - mbar).powi(2)).sum::<f64>() / (BLOCKS * (BLOCKS - 1)) as f64).sqrt();
        assert!((se / expect - 1.0).abs() < 1e-12, "{se} vs {expect}");
    }
}
