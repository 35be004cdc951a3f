//! The estimators (see the module docs of `workspace`): W_P on a grid fitted to the points,
//! the global indices weighted by its cells, and W_OP and W_OF on its cells, each judged by a
//! window of cells around it.

use super::completion::{wilson_interval, Completion, CompletionStats, Resolution, RESOLUTION_CELLS, SEEDS};
use super::grid::{bounding_box, clear_cells, fit_grid, volume_cells, Grid, GridScratch};
use super::jackknife::{self, block_range, BLOCKS};
use super::{EvalOptions, JointSpaceMeans, Points, WorkspaceResult, FIGURES};

/// Estimates every figure from `points`: W_P, the global indices weighted by its grid's cells,
/// then W_OP and W_OF; with `opts.replicates`, each also with every jackknife block left out
/// (`jackknife`), and from those their standard errors.
pub fn estimate(points: &Points, opts: &EvalOptions, scratch: &mut GridScratch) -> WorkspaceResult {
    estimate_completed(points, opts, scratch, None)
}

/// [`estimate`], with W_OP's and W_OF's boundaries decided by `completion`
/// ([`super::completion`]) when there is one. Its replicates keep the estimate's classes, so
/// their jackknife sees the noise of the cells' volumes, not of the verdicts (which depend on the samples only through
/// the grid and the solves' seeds); measured over seeds (docs/ESTIMATORS.md, "Error bars").
pub(crate) fn estimate_completed(
    points: &Points,
    opts: &EvalOptions,
    scratch: &mut GridScratch,
    completion: Option<&mut Completion>,
) -> WorkspaceResult {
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
    // The replicates' figures in the order of `FIGURES`; those not computed stay NaN (W_OP and
    // W_OF without `orientation_replicates`).
    let jack = opts.replicates && n >= BLOCKS;
    let mut reps = [[f64::NAN; FIGURES]; BLOCKS];
    if jack {
        volume_replicates(&grid, axisym, scratch, out.reachable_volume_m3, &mut reps);
    }
    if opts.indices {
        let GridScratch { cell_of, weight, slot, volume, changes, sums, .. } = &mut *scratch;
        global_indices(points, opts, cell_of, weight, &mut out);
        if jack {
            jackknife::index_replicates(points, opts.condition_cap, cell_of, slot, volume, changes, sums, &mut reps);
        }
    }
    // The variances of W_OP's and W_OF's midpoint rule, with a completion
    // ([`midpoint_variance`]).
    let mut midpoint_var = (0.0, 0.0);
    if opts.orientation {
        if points.dof >= 6 {
            let lattice = orientation_lattice(points, &grid, scratch);
            let mut completion = completion;
            let (partial_alone, full_alone);
            (out.partial_orientation_volume_m3, out.full_orientation_volume_m3, partial_alone, full_alone) =
                closing(points, opts, &lattice, scratch, None, completion.as_deref_mut());
            out.full_orientation_resolution = completion.as_ref().and_then(|c| c.resolution);
            out.orientation_completion =
                completion.map(|c| CompletionStats { closing_m3: full_alone, closing_partial_m3: partial_alone, ..c.stats });
            if out.orientation_completion.is_some() {
                midpoint_var = midpoint_variance(&lattice.grid, scratch, opts.partial_orientation_ik);
            }
            out.orientation_cell_size_m = lattice.grid.delta;
            out.orientation_window_m = (2 * lattice.h + 1) as f64 * lattice.grid.delta;
            out.orientation_bins = points.orientation_bins;
            if jack && opts.orientation_replicates {
                for (g, r) in reps.iter_mut().enumerate() {
                    (r[1], r[2], ..) = closing(points, opts, &lattice, scratch, Some(g), None);
                }
            }
        } else {
            // Zero by definition (module docs), in every replicate too.
            for r in reps.iter_mut() {
                (r[1], r[2]) = (0.0, 0.0);
            }
        }
    }
    if jack {
        out.replicates = reps.to_vec();
        out.standard_error = jackknife::standard_errors(&reps);
        out.standard_error[1] = (out.standard_error[1].powi(2) + midpoint_var.0).sqrt();
        out.standard_error[2] = (out.standard_error[2].powi(2) + midpoint_var.1).sqrt();
    } else {
        out.standard_error = [f64::NAN; FIGURES];
    }
    out.bias_bound = super::bias_bounds(&out);
    // An empty volume grid for the next estimate (`scratch` is reused).
    let GridScratch { counts, occupied, weight, mask, .. } = scratch;
    for &c in occupied.iter() {
        weight[c as usize] = 0.0;
        if jack {
            mask[c as usize] = 0;
        }
    }
    clear_cells(counts, occupied);
    out
}

/// The figures of an arm whose reachable set has no volume (see
/// [`super::structural_degeneracy`], which gives `why`): no grid is fitted (a surface's cells
/// would shrink without end), the volumes are 0, and the global indices are the plain
/// joint-space means, there being no volume to integrate over (their replicates those of one
/// cell).
pub fn estimate_degenerate(points: &Points, opts: &EvalOptions, why: String) -> WorkspaceResult {
    let n = points.len();
    let mut out = WorkspaceResult { samples: n, axisymmetric: points.axisymmetric, degenerate: Some(why), ..Default::default() };
    out.standard_error = [f64::NAN; FIGURES];
    // The volumes are 0 by definition and the indices plain means over the samples (no cells
    // to fill in): no bias, so every bound is 0.
    out.bias_bound = [0.0; FIGURES];
    if n == 0 {
        return out;
    }
    let cell_of = vec![0; n];
    let mut reps = [[0.0; FIGURES]; BLOCKS];
    if opts.indices {
        global_indices(points, opts, &cell_of, &[1.0], &mut out);
        let changes = vec![Vec::new(); BLOCKS];
        jackknife::index_replicates(points, opts.condition_cap, &cell_of, &[0], &[1.0], &changes, &mut Vec::new(), &mut reps);
    } else {
        for r in reps.iter_mut() {
            r[3..].fill(f64::NAN);
        }
    }
    if opts.replicates && n >= BLOCKS {
        out.replicates = reps.to_vec();
        out.standard_error = jackknife::standard_errors(&reps);
    }
    out
}

/// W_P with each jackknife block left out, into `reps[g][0]`: the full estimate `volume` less
/// the changes of [`jackknife::volume_changes`]. Leaves in `scratch` each occupied cell's
/// blocks and index, and the changes, for the other figures' replicates.
fn volume_replicates(grid: &Grid, axisym: bool, scratch: &mut GridScratch, volume: f64, reps: &mut [[f64; FIGURES]; BLOCKS]) {
    let GridScratch { cell_of, occupied, volume: volumes, mask, slot, stamp, epoch, changes, .. } = scratch;
    let cells = grid.cells();
    if mask.len() < cells {
        mask.resize(cells, 0);
        slot.resize(cells, 0);
        stamp.resize(cells, 0);
    }
    changes.resize(BLOCKS, Vec::new());
    for (o, &c) in occupied.iter().enumerate() {
        slot[c as usize] = o as u32;
    }
    jackknife::block_masks(cell_of, mask);
    jackknife::volume_changes(grid, axisym, occupied, volumes, mask, slot, (stamp, epoch), changes);
    for (r, list) in reps.iter_mut().zip(changes.iter()) {
        r[0] = volume - list.iter().map(|&(o, v)| volumes[o as usize] - v).sum::<f64>();
    }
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

/// The orientation lattice of an estimate and its window (see [`closing`]).
struct Lattice {
    /// The lattice: the volume grid, or blocks of `k_c` volume cells.
    grid: Grid,
    /// The window's half-width, in lattice cells.
    h: usize,
}

/// The orientation lattice of `grid` and the window's half-width h, chosen from the full
/// sample: the volume grid itself, or blocks of `k_c`×`k_c`(×`k_c`) of its cells when its dense
/// orientation bitsets would exceed [`LATTICE_WORDS_PER_SAMPLE`] words per sample
/// ([`lattice_factor`]; k_c = 1 on every solid workspace we know), and h such that (2h+1)^dim
/// cells of the mean occupancy hold about [`WINDOW_SAMPLES_PER_BIN`] samples per orientation
/// bin. Overwrites the volume grid's `counts` in `scratch` with each volume cell's lattice cell.
fn orientation_lattice(points: &Points, grid: &Grid, scratch: &mut GridScratch) -> Lattice {
    let GridScratch { counts, occupied, ocounts, .. } = scratch;
    let m = points.orientation_bins;
    let kc = lattice_factor(grid, m.div_ceil(64), points.len());
    let og = grid.coarsened(kc);
    ocounts.clear();
    ocounts.resize(og.cells(), 0);
    let mut lattice_occupied = 0usize;
    for &c in occupied.iter() {
        let oc = grid.coarse_cell(&og, kc, c);
        lattice_occupied += usize::from(ocounts[oc as usize] == 0);
        ocounts[oc as usize] = 1;
        counts[c as usize] = oc;
    }
    let per_cell = points.len() as f64 / lattice_occupied as f64;
    let edge = (WINDOW_SAMPLES_PER_BIN * m as f64 / per_cell).powf(1.0 / og.dim as f64);
    let h = (((edge - 1.0) / 2.0).ceil().max(0.0) as usize).min(og.max_dim());
    Lattice { grid: og, h }
}

/// (W_OP, W_OF) by a morphological closing of window coverages (docs/ESTIMATORS.md,
/// "Orientation workspaces"), from every sample or, for jackknife replicate g
/// (`replicate = Some(g)`), from all but block g's, on the same lattice and window.
///
/// Each lattice cell is judged from the samples of the window of (2h+1)^dim cells centred on
/// it, by the coverage test: full (`D_F`) or partial (`D_P`). A window covers every orientation
/// as soon as it overlaps W_OF, so `D_F` is W_OF dilated by the window; eroding by the same
/// window (a cell stays when its whole window is in `D_F`) gives the closing of W_OF, which is
/// W_OF itself up to features smaller than the window: the window sets the statistics, the
/// cell sets the resolution. A cell's volume is the volume its occupied volume cells count in
/// W_P (in the replicate: W_P's of that replicate), halved when a face neighbour with samples
/// is not in the set, so every figure is a sum over W_P's cells of each cell's volume times 0,
/// ½ or 1, never more for W_OF than for W_OP: W_OF ≤ W_OP ≤ W_P exactly, in floating point
/// too (rounded addition is monotone). Reads the lattice cell of each volume cell from
/// `scratch.counts` ([`orientation_lattice`]).
///
/// With a `completion` (the estimate itself, not a replicate), the cells of W_OP's boundary
/// (with `opts.partial_orientation_ik`) and then of W_OF's are decided cell by cell by
/// inverse kinematics ([`peel`]), and counted whole or not at all (the midpoint rule,
/// [`shares`]). The classes that result are kept in `scratch` and are each replicate's (W_OF's
/// only, when W_OP is the closing's): the replicates measure the noise of the cells' volumes,
/// not of the verdicts. Returns (W_OP, W_OF, W_OP and W_OF by the closing alone,
/// before any verdict).
fn closing(
    points: &Points,
    opts: &EvalOptions,
    lattice: &Lattice,
    scratch: &mut GridScratch,
    replicate: Option<usize>,
    completion: Option<&mut Completion>,
) -> (f64, f64, f64, f64) {
    let GridScratch {
        counts,
        cell_of,
        occupied,
        volume: volumes,
        bits,
        bits_tmp,
        ocounts,
        wcounts,
        wcounts_tmp,
        class,
        class_tmp,
        changes,
        replicate_volume,
        cell_start,
        cell_samples,
        completed,
        ..
    } = scratch;
    let (og, h) = (&lattice.grid, lattice.h);
    let n = points.len();
    let m = points.orientation_bins;
    let words = m.div_ceil(64);
    let cells = og.cells();
    // The W_P volumes the sets are carved from: the estimate's, or the replicate's.
    let volumes: &[f64] = match replicate {
        None => volumes,
        Some(g) => {
            replicate_volume.clear();
            replicate_volume.extend_from_slice(volumes);
            for &(o, v) in &changes[g] {
                replicate_volume[o as usize] = v;
            }
            replicate_volume
        }
    };
    let partial_ik = opts.partial_orientation_ik;
    if replicate.is_some() && !completed.is_empty() && partial_ik {
        // A replicate of an estimate IK completed keeps its classes: it varies by the cells'
        // volumes only, as re-judging the boundaries by its own closing would add the
        // closing's noise, which IK removed.
        let (partial, full) = shares(og, counts, occupied, ocounts, completed, volumes, wcounts, (true, true));
        return (partial, full, partial, full);
    }
    // `ocounts` and `bits` are accumulated into, so they start at zero; the filters' second
    // buffers are overwritten whole, so they only need the length.
    ocounts.clear();
    ocounts.resize(cells, 0);
    bits.clear();
    bits.resize(cells * words, 0);
    wcounts_tmp.resize(cells, 0);
    bits_tmp.resize(cells * words, 0);
    let left_out = replicate.map_or(0..0, |g| block_range(g, n));
    for i in (0..left_out.start).chain(left_out.end..n) {
        let c = counts[cell_of[i] as usize] as usize;
        let b = points.bins[i] as usize;
        ocounts[c] += 1;
        bits[c * words + b / 64] |= 1u64 << (b % 64);
    }
    if completion.is_some() {
        // Each cell's samples, in sample order (a counting sort), for the solves' seeds.
        cell_start.clear();
        cell_start.push(0);
        let mut total = 0;
        cell_start.extend(ocounts.iter().map(|&k| {
            total += k;
            total
        }));
        cell_samples.resize(n, 0);
        let mut fill = cell_start[..cells].to_vec();
        for i in 0..n {
            let c = counts[cell_of[i] as usize] as usize;
            cell_samples[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
    }
    if replicate.is_none() {
        completed.clear();
    }

    // Dilation: each cell's window count and the union of its window's orientation bins.
    wcounts.clear();
    wcounts.extend_from_slice(ocounts);
    og.box_filter(h, 1, wcounts, wcounts_tmp, 0, |a, b| a + b);
    og.box_filter(h, words, bits, bits_tmp, 0, |a, b| a | b);
    // Classes 2 = full, 1 = partial, 0 = neither; windows with fewer than 2M samples cannot be
    // judged and count as neither.
    class.clear();
    class.resize(cells, 0);
    class_tmp.resize(cells, 0);
    let min_samples = 2 * m as u32;
    let q = 1.0 - 1.0 / m as f64;
    for c in 0..cells {
        let nc = wcounts[c];
        if ocounts[c] == 0 {
            // Outside W_P (or a hole in its sampling): no evidence against the cells around
            // it, so it does not erode them (below). Else a set that reaches W_P's boundary
            // would lose a window's width there.
            class[c] = 2;
            continue;
        }
        if nc < min_samples {
            continue;
        }
        let hit: u32 = bits[c * words..(c + 1) * words].iter().map(|w| w.count_ones()).sum();
        // Every bin hit meets any τ_F ≤ 1 without the reference (ρ_ref < 1).
        if hit as usize == m && opts.tau_full <= 1.0 {
            class[c] = 2;
            continue;
        }
        let (rho, rho_ref) = (hit as f64 / m as f64, 1.0 - q.powi(nc as i32));
        class[c] = if rho >= opts.tau_full * rho_ref {
            2
        } else if rho >= opts.tau_partial * rho_ref {
            1
        } else {
            0
        };
    }
    // Erosion by the same window: a cell's class becomes the lowest in its window (cells
    // outside the grid or without samples do not erode).
    og.box_filter(h, 1, class, class_tmp, u8::MAX, |a, b| a.min(b));
    // The closing's own verdict, before IK's: W_OP and W_OF by the closing alone.
    let mut alone = None;
    if let Some(comp) = completion {
        alone = Some(shares(og, counts, occupied, ocounts, class, volumes, wcounts, (false, false)));
        let seeds = Seeds { grid: og, h, cell_start, cell_samples, bins: &points.bins };
        // W_OP first when asked for, then W_OF (inside it: a cell decided out of W_OP is out
        // of W_OF; a cell IK puts in W_OF reaches every test orientation, so it is in W_OP by
        // IK's rule too).
        if partial_ik {
            for (c, is_in) in peel(comp, og, ocounts, &seeds, class, 1, opts.tau_partial) {
                let k = &mut class[c as usize];
                *k = if is_in { (*k).max(1) } else { 0 };
            }
        }
        for (c, full) in peel(comp, og, ocounts, &seeds, class, 2, opts.tau_partial) {
            let k = &mut class[c as usize];
            *k = if full { 2 } else { (*k).min(1) };
        }
        comp.resolution = Some(resolution(comp, og, ocounts, &seeds, class, &lattice_volumes(og, counts, occupied, volumes)));
        completed.clear();
        completed.extend_from_slice(class);
    } else if replicate.is_some() && !completed.is_empty() {
        // W_OF decided by IK, W_OP by the closing: the replicate's W_OP is its own closing's,
        // its W_OF the estimate's (and in W_OP, as there).
        for (k, &done) in class.iter_mut().zip(completed.iter()) {
            *k = if done == 2 { 2 } else { (*k).min(1) };
        }
    }
    let decided = !completed.is_empty();
    let (partial, full) = shares(og, counts, occupied, ocounts, class, volumes, wcounts, (decided && partial_ik, decided));
    let (partial_alone, full_alone) = alone.unwrap_or((partial, full));
    (partial, full, partial_alone, full_alone)
}

/// The variances of the midpoint rule by which IK's verdicts count the cells of W_OP's and
/// W_OF's boundaries (`scratch.completed`): where a boundary crosses a cell, the cell counts
/// whole or not at all by its centre, an error uniform over ± half its volume v for a
/// boundary at a random place in it, so Σ v²/12 over the set's boundary cells, taken as
/// independent. It is the part of the sets' seed-to-seed variation that the jackknife, whose
/// replicates keep the estimate's classes, does not see (the grid's placement moves with the
/// samples); docs/ESTIMATORS.md, "Error bars". Returns (W_OP's, W_OF's); W_OP's is 0 unless
/// IK decided W_OP (`partial`), its boundary being the closing's then.
fn midpoint_variance(og: &Grid, scratch: &GridScratch, partial: bool) -> (f64, f64) {
    let GridScratch { counts, occupied, volume, ocounts, completed, .. } = scratch;
    let cell_volume = lattice_volumes(og, counts, occupied, volume);
    let of_boundary = |level: u8| -> f64 {
        (0..og.cells())
            .filter(|&c| {
                completed.get(c).is_some_and(|&k| k >= level)
                    && ocounts[c] > 0
                    && og.any_neighbour(og.coords_of(c as u32), |n| ocounts[n] > 0 && completed[n] < level)
            })
            .map(|c| cell_volume[c].powi(2) / 12.0)
            .sum()
    };
    (if partial { of_boundary(1) } else { 0.0 }, of_boundary(2))
}

/// Each lattice cell's volume in W_P: the sum of its occupied volume cells' `volumes` (in the
/// order of `occupied`; their lattice cells in `counts`).
fn lattice_volumes(og: &Grid, counts: &[u32], occupied: &[u32], volumes: &[f64]) -> Vec<f64> {
    let mut cell_volume = vec![0.0; og.cells()];
    for (&c, &v) in occupied.iter().zip(volumes.iter()) {
        cell_volume[counts[c as usize] as usize] += v;
    }
    cell_volume
}

/// (W_OP, W_OF) of the lattice cells' classes `class`: each occupied volume cell's volume
/// (`volumes`, in the order of `occupied`) times its lattice cell's share, in halves (0, 1, 2),
/// W_OP's in bits 0–1 and W_OF's in bits 2–3 of `codes`. A cell of a set with a face neighbour
/// that has samples but is not in the set lies on the set's boundary inside W_P and counts
/// half; a neighbour without samples is outside W_P, whose boundary the volume cells already
/// resolve. A cell never counts more in W_OF than in W_OP (without IK a W_OP boundary cell is
/// a W_OF boundary cell anyway). With `midpoint` = (W_OP's, W_OF's), a set decided at the
/// cells' centres by IK, a cell of it counts whole: its boundary needs no halving.
#[allow(clippy::too_many_arguments)]
fn shares(
    og: &Grid,
    counts: &[u32],
    occupied: &[u32],
    ocounts: &[u32],
    class: &[u8],
    volumes: &[f64],
    codes: &mut [u32],
    midpoint: (bool, bool),
) -> (f64, f64) {
    for &c in occupied.iter() {
        let oc = counts[c as usize] as usize;
        let cls = class[oc];
        let ijk = og.coords_of(oc as u32);
        let share = |level: u8, midpoint: bool| match (cls >= level, midpoint) {
            (false, _) => 0,
            (true, true) => 2,
            (true, false) if og.any_neighbour(ijk, |i| ocounts[i] > 0 && class[i] < level) => 1,
            (true, false) => 2,
        };
        let partial = share(1, midpoint.0);
        codes[oc] = partial | (share(2, midpoint.1).min(partial) << 2);
    }
    let (mut full, mut partial) = (0.0, 0.0);
    for (&c, &v) in occupied.iter().zip(volumes.iter()) {
        let code = codes[counts[c as usize] as usize];
        partial += v * 0.5 * (code & 3) as f64;
        full += v * 0.5 * ((code >> 2) & 3) as f64;
    }
    (partial, full)
}

/// The stride of the lattice of the closing's W_OF cells [`peel`] decides besides its
/// boundary: every hole at least this many cells wide holds one of them. On the 6R shell at
/// N = 100,000 (seed 3) the closing filled the inner hole, 0.5 m³, which no boundary reached;
/// the lattice costs about a ninth (2-D) or 27th (3-D) of deciding every cell.
const INTERIOR_STRIDE: usize = 3;

/// The boundary of W_OP (`level` 1: class ≥ 1) or of W_OF (`level` 2: class 2) decided by
/// inverse kinematics ([`super::completion`]): the closing's cells of the set (`class` ≥
/// `level`) with a neighbour with samples outside it, its cells on W_P's boundary and on a
/// lattice of stride [`INTERIOR_STRIDE`], and the cells with samples outside it beside it,
/// are decided cell by cell ([`Completion::cell_is_partial`] or
/// [`Completion::cell_is_full`], seeded by `seeds`), in waves; a cell whose verdict differs
/// from the closing's exposes its undecided neighbours with samples whose membership is the
/// one it lost or gained (by the closing's class), the next wave.
/// Returns each decided cell's verdict (in the set or not), in cell order within each wave.
fn peel(comp: &mut Completion, og: &Grid, ocounts: &[u32], seeds: &Seeds, class: &[u8], level: u8, tau: f64) -> Vec<(u32, bool)> {
    use rayon::prelude::*;
    let started = std::time::Instant::now();
    let cells = og.cells();
    let mut verdicts = Vec::new();
    // 0 untested, 1 decided out, 2 decided in.
    let mut decided = vec![0u8; cells];
    let member = |c: usize, decided: &[u8]| if decided[c] == 0 { class[c] >= level } else { decided[c] == 2 };
    // Any cell with samples: W_OF's include those outside W_OP (for the closing, a window too
    // sparse to judge, near W_P's boundary); one that reaches every test orientation is in
    // W_OP too.
    let candidate = |c: usize| ocounts[c] > 0;
    // The closing's boundary of the set inside W_P (a cell beside a cell with samples
    // outside it, which for W_OF may be outside W_OP too: a window too sparse to judge), its
    // cells on W_P's boundary (which it does not erode: at small N the set may be all of
    // W_P) and its cells on a lattice of stride INTERIOR_STRIDE (the closing fills holes
    // narrower than its window, which have no boundary to start from); and the cells of the
    // class below beside the set.
    let axisymmetric = og.dim == 2;
    let mut wave: Vec<u32> = (0..cells)
        .filter(|&c| {
            let ijk = og.coords_of(c as u32);
            candidate(c)
                && if class[c] >= level {
                    og.any_neighbour(ijk, |n| ocounts[n] > 0 && class[n] < level)
                        || og.is_boundary(ijk, axisymmetric, |n| ocounts[n] > 0)
                        || ijk.iter().all(|&i| i % INTERIOR_STRIDE == 0)
                } else {
                    og.any_neighbour(ijk, |n| candidate(n) && class[n] >= level)
                }
        })
        .map(|c| c as u32)
        .collect();
    let half = 0.5 * og.delta;
    while !wave.is_empty() {
        let shared = &*comp;
        let results: Vec<(bool, Option<u32>, super::CompletionStats)> = wave
            .par_iter()
            .map_init(
                || shared.solver(),
                |s, &c| {
                    let cell = (og.center(c), half, c);
                    let seeds = |b, out: &mut [usize; SEEDS]| seeds.nearest(c, b, out);
                    if level == 2 {
                        let (missed, st) = shared.cell_is_full(s, cell, seeds);
                        (missed.is_none(), missed, st)
                    } else {
                        let (is_in, st) = shared.cell_is_partial(s, cell, tau, seeds);
                        (is_in, None, st)
                    }
                },
            )
            .collect();
        if level == 2 {
            comp.count_misses(results.iter().filter_map(|r| r.1));
        }
        let mut next = Vec::new();
        for (&c, (is_in, _, st)) in wave.iter().zip(results) {
            comp.stats += st;
            let was_in = member(c as usize, &decided);
            decided[c as usize] = 1 + u8::from(is_in);
            verdicts.push((c, is_in));
            if is_in != was_in {
                for n in og.face_neighbours(og.coords_of(c)) {
                    if candidate(n) && decided[n] == 0 && member(n, &decided) == was_in {
                        next.push(n as u32);
                    }
                }
            }
        }
        next.sort_unstable();
        next.dedup();
        wave = next;
    }
    comp.stats.seconds += started.elapsed().as_secs_f64();
    verdicts
}

/// W_OF's resolution in K ([`Resolution`]): its lattice cells with samples (`class` 2), all
/// of them or [`RESOLUTION_CELLS`] drawn with probability proportional to their volume
/// `cell_volume` (the largest keys u^(1/v), u uniform and seeded by the cell: Efraimidis and
/// Spirakis's weighted sampling without replacement, so the share missed estimates the volume
/// share), re-decided on 2K test orientations ([`Completion::cell_is_full_finer`]). Its solves
/// and time count in the completion's.
fn resolution(comp: &mut Completion, og: &Grid, ocounts: &[u32], seeds: &Seeds, class: &[u8], cell_volume: &[f64]) -> Resolution {
    use rand::{Rng, SeedableRng};
    use rayon::prelude::*;
    let started = std::time::Instant::now();
    let mut cells: Vec<u32> = (0..og.cells()).filter(|&c| class[c] == 2 && ocounts[c] > 0).map(|c| c as u32).collect();
    let full_cells = cells.len();
    let exhaustive = full_cells <= RESOLUTION_CELLS;
    if !exhaustive {
        let key = |c: u32| {
            let u: f64 = rand_chacha::ChaCha8Rng::seed_from_u64(comp.seed() ^ (u64::from(c) + 1).wrapping_mul(0xA24B_AED4_963E_E407)).gen();
            u.ln() / cell_volume[c as usize]
        };
        let mut keyed: Vec<(f64, u32)> = cells.iter().map(|&c| (key(c), c)).collect();
        keyed.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        cells = keyed.into_iter().take(RESOLUTION_CELLS).map(|(_, c)| c).collect();
    }
    let half = 0.5 * og.delta;
    let shared = &*comp;
    let kept: Vec<(bool, CompletionStats)> = cells
        .par_iter()
        .map_init(|| shared.solver(), |s, &c| shared.cell_is_full_finer(s, (og.center(c), half, c), |b, out| seeds.nearest(c, b, out)))
        .collect();
    let missed = kept.iter().filter(|k| !k.0).count();
    let (loss, loss_interval) = if exhaustive {
        let total: f64 = cells.iter().map(|&c| cell_volume[c as usize]).sum();
        let lost: f64 = cells.iter().zip(&kept).filter(|(_, k)| !k.0).map(|(&c, _)| cell_volume[c as usize]).sum();
        let share = if total > 0.0 { lost / total } else { 0.0 };
        (share, [share, share])
    } else {
        let (lo, hi) = wilson_interval(missed, cells.len(), RESOLUTION_Z);
        (missed as f64 / cells.len() as f64, [lo, hi])
    };
    let (solves, seconds) = (kept.iter().map(|k| k.1.solves).sum::<usize>(), started.elapsed().as_secs_f64());
    comp.stats.solves += solves;
    comp.stats.resolution_solves += solves;
    comp.stats.resolution_cells += cells.len();
    comp.stats.resolution_missed += missed;
    comp.stats.seconds += seconds;
    comp.stats.resolution_seconds += seconds;
    Resolution {
        test_orientations: comp.finer_tests(),
        full_cells,
        cells: cells.len(),
        missed,
        loss,
        loss_interval,
        resolved: loss_interval[0] <= crate::ckpi::FULL_ORIENTATION_IK_BIAS_BOUND,
    }
}

/// z of the 95 % Wilson interval of [`Resolution::loss`].
const RESOLUTION_Z: f64 = 1.96;

/// The samples of each lattice cell, to seed the solves of [`peel`].
struct Seeds<'a> {
    grid: &'a Grid,
    h: usize,
    /// Cell c's samples are `cell_samples[cell_start[c]..cell_start[c + 1]]`, in sample order.
    cell_start: &'a [u32],
    cell_samples: &'a [u32],
    bins: &'a [u32],
}

impl Seeds<'_> {
    /// The first [`SEEDS`] samples of bin `b` in cell `c`'s window, nearest the cell first
    /// (by rings of Chebyshev distance, cells in index order, samples in sample order), into
    /// `out`; returns how many.
    fn nearest(&self, c: u32, b: u32, out: &mut [usize; SEEDS]) -> usize {
        let ijk = self.grid.coords_of(c);
        let mut found = 0;
        for ring in 0..=self.h {
            self.grid.for_each_at(ijk, ring, |cell| {
                for &i in &self.cell_samples[self.cell_start[cell] as usize..self.cell_start[cell + 1] as usize] {
                    if found < SEEDS && self.bins[i as usize] == b {
                        out[found] = i as usize;
                        found += 1;
                    }
                }
            });
            if found == SEEDS {
                break;
            }
        }
        found
    }
}

/// Samples per orientation bin in a window of the mean occupancy (about 4√N samples with the
/// partition's √N / 3 bins): enough that a fully dexterous window misses few bins by chance
/// (e^−12 each at uniform density; densities vary by bin), few enough to keep the window,
/// and with it the features the closing fills, small. Measured: 8 samples per bin gave
/// estimates that moved 3–12 % more between N/2 and N (docs/ESTIMATORS.md).
const WINDOW_SAMPLES_PER_BIN: f64 = 12.0;

/// Most words of orientation bitsets per sample the dense lattice may hold (32 bytes per
/// buffer): beyond it the lattice's cells become blocks of volume cells.
const LATTICE_WORDS_PER_SAMPLE: usize = 4;

/// The block edge `k_c` (in volume cells) of the orientation lattice: 1, unless the grid is so
/// much larger than its occupied part (a thin set on a fine grid) that the dense bitsets of
/// `words` words per cell would exceed [`LATTICE_WORDS_PER_SAMPLE`] words per sample.
fn lattice_factor(grid: &Grid, words: usize, n: usize) -> usize {
    let budget = LATTICE_WORDS_PER_SAMPLE * n.max(1024);
    (1..=grid.max_dim()).find(|&k| grid.coarsened(k).cells() * words <= budget).unwrap_or(grid.max_dim())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::f64::consts::PI;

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

    /// Replicate g, computed directly: the figures of the samples outside block g on the full
    /// estimate's grid, lattice and window, as the jackknife defines them.
    fn replicate_directly(points: &Points, opts: &EvalOptions, g: usize) -> [f64; FIGURES] {
        let n = points.len();
        let axisym = points.axisymmetric;
        let dim = if axisym { 2 } else { 3 };
        let mut full = GridScratch::default();
        full.cell_of.resize(n, 0);
        let mut out = WorkspaceResult::default();
        let grid = reachable_volume(points, bounding_box(points, dim, axisym), dim, &mut full, &mut out);
        let lattice = orientation_lattice(points, &grid, &mut full);
        let keep: Vec<usize> = (0..n).filter(|i| !block_range(g, n).contains(i)).collect();
        let mut sub = Points { dof: points.dof, orientation_bins: points.orientation_bins, axisymmetric: axisym, ..Default::default() };
        sub.resize(keep.len());
        for (j, &i) in keep.iter().enumerate() {
            sub.set_point(j, points.point(i));
            (sub.s[j], sub.k[j], sub.w[j], sub.bins[j]) = (points.s[i], points.k[i], points.w[i], points.bins[i]);
        }
        let cell_of: Vec<u32> = keep.iter().map(|&i| full.cell_of[i]).collect();
        let mut counts = vec![0u32; grid.cells()];
        for &c in &cell_of {
            counts[c as usize] += 1;
        }
        let occupied: Vec<u32> = (0..grid.cells() as u32).filter(|&c| counts[c as usize] > 0).collect();
        let (mut volume, mut weight) = (Vec::new(), vec![0.0; grid.cells()]);
        for &c in &occupied {
            let ijk = grid.coords_of(c);
            let mut v = grid.volume(ijk, axisym);
            if grid.is_boundary(ijk, axisym, |i| counts[i] > 0) {
                v *= 0.5;
            }
            weight[c as usize] = v / counts[c as usize] as f64;
            volume.push(v);
        }
        global_indices(&sub, opts, &cell_of, &weight, &mut out);
        let mut lattice_scratch =
            GridScratch { counts: full.counts.clone(), cell_of, occupied, volume: volume.clone(), ..Default::default() };
        let (op, of, ..) = closing(&sub, opts, &lattice, &mut lattice_scratch, None, None);
        [
            volume.iter().sum(),
            op,
            of,
            out.min_singular_value_mean,
            out.min_singular_value_std,
            out.condition_number_mean,
            out.condition_number_std,
            out.dexterity_mean,
            out.manipulability_mean,
        ]
    }

    /// The jackknife's replicates, computed from local changes and per-block sums, equal each
    /// replicate computed from its samples directly: on a solid of revolution (the 2-D grid of
    /// `ssrms-5m` with J4 locked) and on a 3-D point set.
    #[test]
    fn every_replicate_equals_its_direct_computation() {
        let model = crate::model::load("ssrms-5m", None).unwrap().locked_at(crate::JointNumber(4), 1.2).unwrap();
        let samples = crate::sampling::JointSamples::new(model.chain_len(), 30_000, 3);
        let opts = EvalOptions::default().single();
        let mut arm = Points::default();
        super::super::fill_points(&model, &model.physical_limits(), &samples, &opts, &mut arm);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let n = 20_000;
        let m = super::super::OrientationPartition::for_samples(n, [0.0, 0.0, 1.0]).bins();
        let mut cloud = Points { dof: 7, orientation_bins: m, ..Default::default() };
        cloud.resize(n);
        for i in 0..n {
            let q: [f64; 3] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
            cloud.set_point(i, [q[0], q[1] * (1.0 + q[0]), q[2]]);
            let reach = if q[0] < 0.0 { m } else { m / 2 };
            cloud.bins[i] = rng.gen_range(0..reach) as u32;
            (cloud.s[i], cloud.k[i], cloud.w[i]) = (rng.gen_range(0.0..1.0), rng.gen_range(1.0..2000.0), rng.gen_range(0.0..3.0));
        }
        for (what, p) in [("ssrms-5m, J4 locked", &arm), ("3-D cloud", &cloud)] {
            let r = estimate(p, &opts, &mut GridScratch::default());
            assert_eq!(r.replicates.len(), BLOCKS);
            assert!(r.full_orientation_volume_m3 > 0.0, "{what}: W_OF {}", r.full_orientation_volume_m3);
            for (g, rep) in r.replicates.iter().enumerate() {
                let direct = replicate_directly(p, &opts, g);
                for (f, (a, b)) in rep.iter().zip(direct).enumerate() {
                    assert!((a - b).abs() <= 1e-9 * b.abs().max(1e-12), "{what}, block {g}, figure {f}: {a} vs {b}");
                }
                assert!(rep[2] <= rep[1] && rep[1] <= rep[0], "{what}, block {g}: nesting {rep:?}");
            }
            for (f, se) in r.standard_error.iter().enumerate() {
                assert!(se.is_finite() && *se > 0.0, "{what}: standard error of figure {f} is {se}");
            }
        }
    }

    /// A ball of uniform positions (radius 1.5 m) whose part x < 0.2 reaches every orientation
    /// bin and whose other part reaches 60 % of them: W_OF is the first part and W_OP the
    /// whole ball. Positions and orientations are synthetic, so the answer is known exactly;
    /// W_OF reaches W_P's boundary, where cells without samples must not erode it.
    #[test]
    fn closing_recovers_a_known_dexterous_half() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for (n, bound) in [(50_000usize, -0.20), (200_000, -0.09), (800_000, -0.06)] {
            let m = super::super::OrientationPartition::for_samples(n, [0.0, 0.0, 1.0]).bins();
            let mut p = Points { dof: 7, orientation_bins: m, ..Default::default() };
            p.resize(n);
            for i in 0..n {
                let q = loop {
                    let q: [f64; 3] = std::array::from_fn(|_| rng.gen_range(-1.5..1.5));
                    if q.iter().map(|x| x * x).sum::<f64>() < 2.25 {
                        break q;
                    }
                };
                p.set_point(i, q);
                let reach = if q[0] < 0.2 { m } else { m * 6 / 10 };
                p.bins[i] = rng.gen_range(0..reach) as u32;
                (p.s[i], p.k[i], p.w[i]) = (0.5, 2.0, 1.0);
            }
            let r = estimate(&p, &EvalOptions::default(), &mut GridScratch::default());
            let ball = 4.0 / 3.0 * PI * 1.5f64.powi(3);
            // The part of the ball with x < 0.2: a ball minus a cap of height 1.3.
            let part = ball - PI * 1.3f64.powi(2) * (3.0 * 1.5 - 1.3) / 3.0;
            assert!((r.reachable_volume_m3 / ball - 1.0).abs() < 0.03, "N {n}: W_P {} vs {ball}", r.reachable_volume_m3);
            let (of, op) = (r.full_orientation_volume_m3, r.partial_orientation_volume_m3);
            // The stated accuracy (docs/ESTIMATORS.md): a window that straddles the set's
            // boundary inside W_P needs a sliver of the set holding enough samples to show the
            // missing 40 % of the bins, so the closing falls short by a fraction of the window,
            // which shrinks with N.
            let rel = of / part - 1.0;
            assert!(rel < 0.0 && rel > bound, "N {n}: W_OF {of} vs {part} ({:+.1} %, window {} m)", 100.0 * rel, r.orientation_window_m);
            assert!((op / r.reachable_volume_m3 - 1.0).abs() < 1e-12, "N {n}: W_OP {op} vs W_P {}", r.reachable_volume_m3);
        }
    }
}
