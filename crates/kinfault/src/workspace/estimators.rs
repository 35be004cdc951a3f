//! The estimators (see the module docs of `workspace`): W_P on a grid fitted to the points,
//! the global indices weighted by its cells, and W_OP and W_OF on a coarser grid whose cells
//! are blocks of its cells.

use super::grid::{bounding_box, clear_cells, fit_grid, volume_cells, Grid, GridScratch};
use super::{EvalOptions, JointSpaceMeans, Points, WorkspaceResult};

/// Estimates every figure from `points`: W_P, the global indices weighted by its grid's cells,
/// then W_OP and W_OF.
pub fn estimate(points: &Points, opts: &EvalOptions, scratch: &mut GridScratch) -> WorkspaceResult {
    let n = points.len();
    let axisym = points.axisymmetric;
    let dim = if axisym { 2 } else { 3 };
    let mut out = WorkspaceResult { samples: n, axisymmetric: axisym, ..Default::default() };
    if n == 0 {
        return out;
    }
    scratch.cell_of.resize(n, 0);
    let bbox = bounding_box(points, dim, axisym);
    let grid = reachable_volume(points, bbox, dim, scratch, &mut out);
    if opts.indices {
        let GridScratch { cell_of, weight, .. } = &*scratch;
        global_indices(points, opts, cell_of, weight, &mut out);
    }
    if opts.orientation && points.dof >= 6 {
        orientation_volumes(points, opts, &grid, scratch, &mut out);
    }
    // An empty volume grid for the next estimate (`scratch` is reused).
    let GridScratch { counts, occupied, weight, .. } = scratch;
    for &c in occupied.iter() {
        weight[c as usize] = 0.0;
    }
    clear_cells(counts, occupied);
    out
}

/// The figures of an arm whose reachable set has no volume (see
/// [`super::structural_degeneracy`], which gives `why`): no grid is fitted (a surface's cells
/// would shrink without end), the volumes are 0, and the global indices are the plain
/// joint-space means, there being no volume to integrate over.
pub fn estimate_degenerate(points: &Points, opts: &EvalOptions, why: String) -> WorkspaceResult {
    let n = points.len();
    let mut out = WorkspaceResult { samples: n, axisymmetric: points.axisymmetric, degenerate: Some(why), ..Default::default() };
    if n > 0 && opts.indices {
        global_indices(points, opts, &vec![0; n], &[1.0], &mut out);
    }
    out
}

/// W_P on a grid of about [`volume_cells`] occupied cells, with the grid's figures. Leaves in
/// `scratch` the grid's counts, each sample's cell, each occupied cell's volume and its
/// weight for [`global_indices`], and returns the grid.
fn reachable_volume(points: &Points, bbox: ([f64; 3], [f64; 3]), dim: usize, scratch: &mut GridScratch, out: &mut WorkspaceResult) -> Grid {
    let GridScratch { counts, cell_of, occupied, volume: volumes, weight, .. } = scratch;
    let axisym = points.axisymmetric;
    let grid = fit_grid(points, bbox, dim, volume_cells(points.len(), dim), counts, cell_of, occupied);
    // Cell weights: volume, halved on the boundary.
    if weight.len() < grid.cells() {
        weight.resize(grid.cells(), 0.0);
    }
    let mut volume = 0.0;
    let mut boundary = 0usize;
    volumes.clear();
    for &c in occupied.iter() {
        let ijk = grid.coords_of(c);
        let mut v = grid.volume(ijk, axisym);
        if grid.is_boundary(ijk, axisym, |i| counts[i] > 0) {
            v *= 0.5;
            boundary += 1;
        }
        weight[c as usize] = v / counts[c as usize] as f64;
        volumes.push(v);
        volume += v;
    }
    out.reachable_volume_m3 = volume;
    out.cell_size_m = grid.delta;
    out.occupied_cells = occupied.len();
    out.boundary_cell_fraction = boundary as f64 / occupied.len() as f64;
    grid
}

/// The global indices (eqs. 9–15) and their joint-space means, from each sample's weight
/// `weight[cell_of[i]]` (its cell's volume per sample, see [`reachable_volume`]).
fn global_indices(points: &Points, opts: &EvalOptions, cell_of: &[u32], weight: &[f64], out: &mut WorkspaceResult) {
    let n = points.len();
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

/// W_OP and W_OF on a coarser grid whose cells are blocks of `k`×`k`(×`k`) cells of the
/// volume grid `grid` (same lattice origin; `k` chosen by [`orientation_factor`] for about
/// √N / 2 occupied cells). A coarse cell's coverage pools the orientation bins of all its
/// samples; its volume is the volume its *occupied* volume cells count in W_P (halved on
/// W_P's boundary). So every figure is a sum over W_P's cells, in W_P's order, of each cell's
/// volume times a factor 0, ½ or 1 that is never larger for W_OF than for W_OP: W_OF ≤ W_OP
/// ≤ W_P exactly, in floating point too (rounded addition is monotone). Reads the volume
/// grid's cells from `scratch` (its counts are overwritten with each cell's coarse cell) and
/// leaves the coarse counts and orientation bits cleared.
fn orientation_volumes(points: &Points, opts: &EvalOptions, grid: &Grid, scratch: &mut GridScratch, out: &mut WorkspaceResult) {
    let GridScratch { counts, cell_of, occupied, volume: volumes, bits, ocounts, ooccupied, .. } = scratch;
    let n = points.len();
    let m = points.orientation_bins;
    let words = m.div_ceil(64);
    let k = orientation_factor(grid, occupied, 0.5 * (n as f64).sqrt(), ocounts, ooccupied);
    let og = grid.coarsened(k);
    if ocounts.len() < og.cells() {
        ocounts.resize(og.cells(), 0);
    }
    if bits.len() < og.cells() * words {
        bits.resize(og.cells() * words, 0);
    }
    // Samples per coarse cell; from here on `counts` maps a volume cell to its coarse cell.
    ooccupied.clear();
    for &c in occupied.iter() {
        let oc = grid.coarse_cell(&og, k, c);
        if ocounts[oc as usize] == 0 {
            ooccupied.push(oc);
        }
        ocounts[oc as usize] += counts[c as usize];
        counts[c as usize] = oc;
    }
    for i in 0..n {
        let c = counts[cell_of[i] as usize] as usize;
        let b = points.bins[i] as usize;
        bits[c * words + b / 64] |= 1u64 << (b % 64);
    }
    // Classify cells: 2 = full, 1 = partial, 0 = neither; `ocounts` holds class + 1 (0 = no
    // sample) for the neighbour look-ups.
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
        ocounts[c as usize] = class + 1;
    }
    // The share of a cell's volume each set counts, in halves (0, 1, 2), kept in bits 4–5
    // (W_OP) and 6–7 (W_OF) of `ocounts`. A cell of a set with a face neighbour that has
    // samples but is not in the set lies on the set's boundary inside W_P and counts half; a
    // neighbour without samples is outside W_P, whose boundary the volume cells already
    // resolve. A W_OP boundary cell (a neighbour in neither set) is a W_OF boundary cell too.
    const CLASS: u32 = 0xf;
    for &c in ooccupied.iter() {
        let cls = ocounts[c as usize] - 1;
        if cls == 0 {
            continue;
        }
        let ijk = og.coords_of(c);
        let partial = if og.any_neighbour(ijk, |i| ocounts[i] & CLASS == 1) { 1 } else { 2 };
        let full = match cls {
            2 if og.any_neighbour(ijk, |i| matches!(ocounts[i] & CLASS, 1 | 2)) => 1,
            2 => 2,
            _ => 0,
        };
        ocounts[c as usize] |= (partial << 4) | (full << 6);
    }
    let (mut full, mut partial) = (0.0, 0.0);
    for (&c, &v) in occupied.iter().zip(volumes.iter()) {
        let code = ocounts[counts[c as usize] as usize];
        partial += v * 0.5 * ((code >> 4) & 3) as f64;
        full += v * 0.5 * ((code >> 6) & 3) as f64;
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

/// The block edge `k` (in volume cells) of the orientation grid: the one whose number of
/// occupied blocks is nearest `target` (in ratio), searched from the estimate
/// `(occupied / target)^(1/dim)` in steps of one. Works on the occupied volume cells only,
/// with `marks` and `list` as scratch (left cleared).
fn orientation_factor(grid: &Grid, occupied: &[u32], target: f64, marks: &mut Vec<u32>, list: &mut Vec<u32>) -> usize {
    let dim = grid.dim as f64;
    let mut count = |k: usize| {
        let og = grid.coarsened(k);
        if marks.len() < og.cells() {
            marks.resize(og.cells(), 0);
        }
        list.clear();
        for &c in occupied {
            let oc = grid.coarse_cell(&og, k, c);
            if marks[oc as usize] == 0 {
                marks[oc as usize] = 1;
                list.push(oc);
            }
        }
        clear_cells(marks, list);
        (list.len() as f64 / target).ln().abs()
    };
    let mut k = ((occupied.len() as f64 / target).powf(1.0 / dim).round() as usize).max(1);
    let mut err = count(k);
    for step in [1isize, -1] {
        loop {
            let next = k as isize + step;
            if next < 1 || next as usize > grid.max_dim() {
                break;
            }
            let e = count(next as usize);
            if e >= err {
                break;
            }
            (k, err) = (next as usize, e);
        }
    }
    k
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
}
