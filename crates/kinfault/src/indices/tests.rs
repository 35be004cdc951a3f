//! The batched kernel against nalgebra's SVD and the scalar Gram route, through the public
//! entry points and every compiled copy this CPU runs.

use super::batch::{Full, Indices};
use super::*;
use crate::kinematics::{Chain, Data, Pose};
use crate::model::preset;
use crate::simd::Isa;
use crate::Model;
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A way into the kernel, the public entry points (`copy: None`) or a compiled copy, and one
/// of its outputs: every singular value, or the indices as rows σ_max, σ_min, ∏σ.
#[derive(Clone, Copy)]
struct Path {
    copy: Option<Isa>,
    indices: bool,
}

impl Path {
    /// The output into `out`; returns min(6, D_f) and the sweeps or Laguerre steps (0 for the
    /// public indices).
    fn call(self, jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> (usize, usize) {
        if !self.indices {
            return match self.copy {
                None => batch_singular_values_sweeps(jac, inv_length, out),
                Some(isa) => isa.run(Full { jac, inv_length, out }),
            };
        }
        let mut x = [BatchIndices::default()];
        let r = match self.copy {
            None => {
                batch_singular_value_indices(jac, inv_length, &mut x[0]);
                (jac.dof.min(6), 0)
            }
            Some(isa) => isa.run(Indices::<1> { jac: std::array::from_ref(jac), inv_length, out: &mut x }),
        };
        (out[0], out[1], out[2]) = (x[0].smax, x[0].smin, x[0].product);
        r
    }
}

/// The public entry points and every compiled copy of the kernel this CPU can run: each
/// one's full output (every singular value) and its indices output (σ_max, σ_min, ∏σ).
fn paths() -> Vec<(&'static str, Path, Path)> {
    std::iter::once(("public", None))
        .chain(Isa::available().into_iter().map(|isa| (isa.name(), Some(isa))))
        .map(|(name, copy)| (name, Path { copy, indices: false }, Path { copy, indices: true }))
        .collect()
}

/// Columns of a 6 × D matrix.
fn columns(j: &DMatrix<f64>) -> Vec<[f64; 6]> {
    (0..j.ncols()).map(|c| std::array::from_fn(|r| j[(r, c)])).collect()
}

/// Singular values, descending, of `j` with its linear rows scaled by `inv_length`.
fn svd_desc(j: &DMatrix<f64>, inv_length: f64) -> Vec<f64> {
    let mut js = j.clone();
    for r in 0..3 {
        for c in 0..j.ncols() {
            js[(r, c)] *= inv_length;
        }
    }
    let mut sv: Vec<f64> = js.singular_values().iter().copied().collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    sv
}

fn random_orthogonal(n: usize, rng: &mut impl Rng) -> DMatrix<f64> {
    DMatrix::from_fn(n, n, |_, _| rng.gen_range(-1.0..1.0)).qr().q()
}

/// Random 6 × d matrices of several kinds, at a random overall scale in [10⁻³, 10³].
fn random_matrix(d: usize, kind: usize, rng: &mut impl Rng) -> DMatrix<f64> {
    let scale = 10f64.powf(rng.gen_range(-3.0..3.0));
    let m = d.min(6);
    match kind {
        // Uniform entries.
        0 => DMatrix::from_fn(6, d, |_, _| rng.gen_range(-1.0..1.0)) * scale,
        // U Σ Vᵀ with log-uniform singular values, condition number up to 10⁶; kind 2 pins
        // it at the chosen value and adds a pair of singular values equal to 10⁻⁹.
        1 | 2 => {
            let u = random_orthogonal(6, rng);
            let v = random_orthogonal(d, rng);
            let logk = rng.gen_range(0.0..6.0);
            let mut sig: Vec<f64> = (0..m).map(|i| if i == 0 { 1.0 } else { 10f64.powf(-rng.gen_range(0.0..logk)) }).collect();
            if kind == 2 {
                sig[m - 1] = 10f64.powf(-logk);
                if m > 2 {
                    sig[1] = sig[m - 1] * (1.0 + 1e-9 * rng.gen_range(0.0..1.0));
                }
            }
            let s = DMatrix::from_fn(6, d, |r, c| if r == c { sig[r] * scale } else { 0.0 });
            u * s * v.transpose()
        }
        // Entries of widely varying size (graded rows and columns).
        3 => DMatrix::from_fn(6, d, |_, _| rng.gen_range(-1.0..1.0) * 10f64.powf(rng.gen_range(-2.0..2.0))) * scale,
        // Exactly rank deficient: a repeated column, a zero column or zero rows.
        _ => {
            let mut j = DMatrix::from_fn(6, d, |_, _| rng.gen_range(-1.0..1.0)) * scale;
            match rng.gen_range(0..3) {
                0 if d >= 2 => {
                    let c = j.column(0).clone_owned();
                    j.set_column(d - 1, &c);
                }
                1 => j.set_column(rng.gen_range(0..d), &DVector::zeros(6)),
                _ => {
                    for _ in 0..if d >= 6 { 2 } else { 1 } {
                        let r = rng.gen_range(0..6);
                        for c in 0..d {
                            j[(r, c)] = 0.0;
                        }
                    }
                }
            }
            j
        }
    }
}

fn arm_jacobians(model: &Model, n: usize, rng: &mut impl Rng) -> Vec<DMatrix<f64>> {
    let chain = Chain::new(model);
    let mut data = Data::new(&chain);
    (0..n)
        .map(|_| {
            let q: Vec<f64> = model.joints.iter().map(|j| rng.gen_range(j.limits.min..j.limits.max)).collect();
            chain.jacobian_from(&Pose::IDENTITY, &q, &mut data);
            DMatrix::from_fn(6, chain.dof(), |r, c| data.jac[c][r])
        })
        .collect()
}

fn pack(mats: &[DMatrix<f64>]) -> JacobianBatch {
    let mut batch = JacobianBatch::new(mats[0].ncols());
    for (l, j) in mats.iter().enumerate() {
        batch.set_lane(l, &columns(j));
    }
    batch
}

/// Singular values and indices of up to LANES matrices (same D) through `path`.
fn run(path: Path, mats: &[DMatrix<f64>], inv_length: f64) -> ([Lanes; 6], usize, usize) {
    let mut sv = [[0.0; LANES]; 6];
    let (m, sweeps) = path.call(&pack(mats), inv_length, &mut sv);
    (sv, m, sweeps)
}

pub(super) fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / b.abs()
    }
}

/// Largest relative errors seen: σ_min, σ_max, ∏σ, any σ ≥ 10⁻⁶ σ_max of the full output,
/// and σ_min, σ_max, ∏σ of the indices output.
#[derive(Default)]
struct MaxErr {
    smin: f64,
    smax: f64,
    prod: f64,
    all: f64,
    sweeps: usize,
    indices: [f64; 3],
    steps: usize,
    count: usize,
}

impl MaxErr {
    fn merge(&mut self, o: &MaxErr) {
        self.smin = self.smin.max(o.smin);
        self.smax = self.smax.max(o.smax);
        self.prod = self.prod.max(o.prod);
        self.all = self.all.max(o.all);
        self.sweeps = self.sweeps.max(o.sweeps);
        for i in 0..3 {
            self.indices[i] = self.indices[i].max(o.indices[i]);
        }
        self.steps = self.steps.max(o.steps);
        self.count += o.count;
    }
}

impl std::fmt::Display for MaxErr {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "n = {:6}, max rel. error σ_min {:.1e}, σ_max {:.1e}, ∏σ {:.1e}, any σ {:.1e}, ≤ {} sweeps; indices {:.1e}, {:.1e}, {:.1e}, ≤ {} steps",
            self.count, self.smin, self.smax, self.prod, self.all, self.sweeps, self.indices[0], self.indices[1], self.indices[2], self.steps
        )
    }
}

/// Runs both outputs of a path on `mats` (batches of LANES) and checks every singular value
/// of the full output, and σ_min, σ_max and ∏σ of both, against nalgebra's SVD: relative
/// error ≤ `tol` where σ_min / σ_max ≥ 10⁻⁶, and at or near a singularity finite,
/// non-negative, σ_min ≈ 0.
fn check_against_svd(name: &str, (full, indices): (Path, Path), mats: &[DMatrix<f64>], inv_length: f64, tol: f64) -> MaxErr {
    let mut e = MaxErr::default();
    for chunk in mats.chunks(LANES) {
        let (sv, m, sweeps) = run(full, chunk, inv_length);
        let (ind, mi, steps) = run(indices, chunk, inv_length);
        assert_eq!(m, mi);
        e.sweeps = e.sweeps.max(sweeps);
        e.steps = e.steps.max(steps);
        for (l, j) in chunk.iter().enumerate() {
            let reference = svd_desc(j, inv_length);
            assert_eq!(reference.len(), m);
            let (smax, smin) = (reference[0], reference[m - 1]);
            let prod: f64 = reference.iter().product();
            e.count += 1;
            for i in 0..m {
                let x = sv[i][l];
                assert!(x.is_finite() && x >= 0.0, "{name}: σ_{i} = {x}");
                assert!(i == 0 || x <= sv[i - 1][l], "{name}: not descending");
                if reference[i] >= 1e-6 * smax {
                    e.all = e.all.max(rel(x, reference[i]));
                } else {
                    assert!(x <= 1e-5 * smax, "{name}: tiny σ {x} vs {} (σ_max {smax})", reference[i]);
                }
            }
            let bprod: f64 = (0..m).map(|i| sv[i][l]).product();
            for (what, (bmax, bmin, bprod)) in [("full", (sv[0][l], sv[m - 1][l], bprod)), ("indices", (ind[0][l], ind[1][l], ind[2][l]))] {
                let name = format!("{name} ({what})");
                assert!([bmax, bmin, bprod].iter().all(|x| x.is_finite() && *x >= 0.0), "{name}: {bmax}, {bmin}, {bprod}");
                assert!(rel(bmax, smax) <= tol, "{name}: σ_max {bmax} vs {smax}");
                let errs = if smin >= 1e-6 * smax {
                    assert!(rel(bmin, smin) <= tol, "{name}: σ_min {bmin} vs {smin} (k = {:.1e})", smax / smin);
                    assert!(rel(bprod, prod) <= tol, "{name}: ∏σ {bprod} vs {prod}");
                    [rel(bmax, smax), rel(bmin, smin), rel(bprod, prod)]
                } else {
                    assert!(bmin <= 1e-5 * smax, "{name}: σ_min {bmin} at a singularity (σ_max {smax})");
                    assert!(bprod <= 1e-5 * smax.powi(m as i32));
                    [rel(bmax, smax), 0.0, 0.0]
                };
                if what == "full" {
                    (e.smax, e.smin, e.prod) = (e.smax.max(errs[0]), e.smin.max(errs[1]), e.prod.max(errs[2]));
                } else {
                    for i in 0..3 {
                        e.indices[i] = e.indices[i].max(errs[i]);
                    }
                }
            }
        }
    }
    e
}

#[test]
fn batch_matches_svd_on_random_matrices() {
    for (pname, full, indices) in paths() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let mut total = MaxErr::default();
        for d in 1..=7 {
            for kind in 0..5 {
                let mats: Vec<_> = (0..LANES * 250).map(|_| random_matrix(d, kind, &mut rng)).collect();
                let e = check_against_svd(&format!("{pname} D={d} kind={kind}"), (full, indices), &mats, 1.0, 1e-9);
                if d >= 6 {
                    eprintln!("{pname:8} D = {d}, kind {kind}: {e}");
                }
                total.merge(&e);
            }
        }
        eprintln!("{pname:8} random 6 × D, D = 1..7: {total}");
    }
}

#[test]
fn batch_matches_svd_on_arm_jacobians() {
    let arm = preset("ssrms-5m").unwrap();
    let inv_l = 1.0 / arm.link_length_sum();
    for (pname, full, indices) in paths() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for (name, model) in [
            ("ssrms-5m", arm.clone()),
            ("ssrms-5m, joint 3 locked", arm.locked_at(crate::JointNumber(3), 0.4).unwrap()),
            (
                "ssrms-5m, joints 2, 6 locked",
                arm.locked_at(crate::JointNumber(2), 1.0).unwrap().locked_at(crate::JointNumber(6), -0.5).unwrap(),
            ),
        ] {
            let mats = arm_jacobians(&model, LANES * 500, &mut rng);
            for inv_length in [1.0, inv_l, 0.37] {
                let e = check_against_svd(&format!("{pname} {name}"), (full, indices), &mats, inv_length, 1e-9);
                eprintln!("{pname:8} {name:28} 1/L = {inv_length:.3}: {e}");
                assert!(e.sweeps <= 8, "{name}: {} sweeps", e.sweeps);
                assert!(e.steps <= 8, "{name}: {} Laguerre steps", e.steps);
            }
        }
    }
}

#[test]
fn batch_matches_scalar_gram_route() {
    // Where the scalar Gram route is itself accurate (its σ_min error grows like ε·k²),
    // both agree to 1e-9; elsewhere the batched kernel is the accurate one (see above).
    let arm = preset("ssrms-5m").unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut mats = arm_jacobians(&arm, LANES * 300, &mut rng);
    mats.extend(arm_jacobians(&arm.locked_at(crate::JointNumber(3), -0.7).unwrap(), LANES * 300, &mut rng));
    for d in [3, 5, 6, 7] {
        mats.extend((0..LANES * 100).map(|_| random_matrix(d, 0, &mut rng)));
    }
    let (mut compared, mut worst) = (0, 0.0f64);
    for chunk in mats.chunk_by(|a, b| a.ncols() == b.ncols()).flat_map(|c| c.chunks(LANES)) {
        let (sv, m, _) = run(Path { copy: None, indices: false }, chunk, 1.0 / 10.6);
        for (l, j) in chunk.iter().enumerate() {
            let mut scalar = [0.0; 6];
            assert_eq!(gram_singular_values(&columns(j), 1.0 / 10.6, &mut scalar), m);
            if scalar[0] > 100.0 * scalar[m - 1] {
                continue;
            }
            compared += 1;
            for i in 0..m {
                worst = worst.max(rel(sv[i][l], scalar[i]));
                assert!(rel(sv[i][l], scalar[i]) <= 1e-9, "σ_{i}: {} vs scalar {}", sv[i][l], scalar[i]);
            }
        }
    }
    eprintln!("batch vs scalar gram_singular_values (k ≤ 100): n = {compared}, max rel. difference {worst:.1e}");
    assert!(compared > mats.len() / 2);
}

/// U Σ Vᵀ, 6 × d, with singular values `sig` and random orthogonal U then V.
fn with_singular_values(sig: &[f64], d: usize, rng: &mut impl Rng) -> DMatrix<f64> {
    let s = DMatrix::from_fn(6, d, |r, c| if r == c { sig[r] } else { 0.0 });
    random_orthogonal(6, rng) * s * random_orthogonal(d, rng).transpose()
}

/// Matrices with one to m − 1 singular values between 10⁻⁶⁰ and 10⁻¹⁴ of σ_max (far below
/// rounding): σ_max stays exact and σ_min stays below the singularity threshold in both
/// outputs, however the iterations meet the underflowing products of tiny eigenvalues.
#[test]
fn numerically_singular_lanes_stay_singular() {
    let mut rng = ChaCha8Rng::seed_from_u64(43);
    for (pname, full, indices) in paths() {
        let mut worst = 0.0f64;
        for d in [7, 6, 5, 3] {
            let m = d.min(6);
            let mats: Vec<_> = (0..LANES * 200)
                .map(|t| {
                    let tiny = 1 + t % (m - 1);
                    let mut sig: Vec<f64> = (0..m).map(|_| 10f64.powf(-rng.gen_range(0.0..2.0))).collect();
                    sig.sort_by(|a, b| b.total_cmp(a));
                    for i in 0..tiny {
                        sig[m - 1 - i] = 10f64.powf(-rng.gen_range(14.0..60.0));
                    }
                    with_singular_values(&sig, d, &mut rng)
                })
                .collect();
            for chunk in mats.chunks(LANES) {
                let (x, _, _) = run(indices, chunk, 1.0);
                let (sv, _, _) = run(full, chunk, 1.0);
                for (l, j) in chunk.iter().enumerate() {
                    let smax = svd_desc(j, 1.0)[0];
                    // (Jacobi's σ_max is good to about 10⁻¹², the indices kernel's to ε.)
                    for (what, (bmax, bmin), tol) in [("indices", (x[0][l], x[1][l]), 1e-13), ("full", (sv[0][l], sv[m - 1][l]), 1e-9)] {
                        assert!(rel(bmax, smax) < tol, "{pname} {what} D={d}: σ_max {bmax} vs {smax}");
                        assert!(bmin.is_finite() && bmin >= 0.0 && bmin <= 1e-12 * smax, "{pname} {what} D={d}: σ_min {bmin}");
                        worst = worst.max(bmin / smax);
                    }
                }
            }
        }
        eprintln!("{pname:8} numerically singular: largest σ_min / σ_max {worst:.1e}");
    }
}

#[test]
fn indices_on_clustered_extremes() {
    // Where the largest or smallest eigenvalue of BᵀB is multiple or nearly so, the Laguerre iteration
    // converges only linearly; it must still stop at the stated accuracy, before
    // MAX_ITERATIONS. U Σ Vᵀ with σ_max and/or σ_min repeated (exactly, or 10⁻¹² or 10⁻⁶
    // apart), up to all singular values equal.
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    for (pname, full, indices) in paths() {
        let mut total = MaxErr::default();
        for d in [7, 6, 5, 3, 2] {
            let m = d.min(6);
            let mut mats = Vec::new();
            for trial in 0..LANES * 40 {
                let split = [0.0, 1e-12, 1e-6][trial % 3];
                let mut sig: Vec<f64> = (0..m).map(|_| 10f64.powf(-rng.gen_range(0.0..3.0))).collect();
                sig.sort_by(|a, b| b.total_cmp(a));
                let reps = 2 + (trial / 3) % (m - 1).max(1);
                match (trial / 6) % 4 {
                    0 => (1..reps.min(m)).for_each(|i| sig[i] = sig[0] * (1.0 - split * i as f64)),
                    1 => (1..reps.min(m)).for_each(|i| sig[m - 1 - i] = sig[m - 1] * (1.0 + split * i as f64)),
                    2 => (0..m).for_each(|i| sig[i] = sig[0] * (1.0 - split * i as f64)),
                    _ => {
                        sig[1] = sig[0];
                        sig[m - 2] = sig[m - 1];
                    }
                }
                mats.push(with_singular_values(&sig, d, &mut rng));
            }
            let e = check_against_svd(&format!("{pname} clustered D={d}"), (full, indices), &mats, 1.0, 1e-9);
            assert!(e.steps < MAX_ITERATIONS, "{pname} D = {d}: {} Laguerre steps", e.steps);
            total.merge(&e);
        }
        eprintln!("{pname:8} clustered extremes: {total}");
    }
}

#[test]
fn lanes_are_independent() {
    // The same Jacobian gives bit-identical results in any lane, whatever the other lanes
    // hold: slow or fast convergers, zeros, rank-deficient, huge, NaN.
    let arm = preset("ssrms-5m").unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    for (pname, full, indices) in paths() {
        for trial in 0..200 {
            let d = [7, 6, 5, 3][trial % 4];
            let subject = match trial % 3 {
                0 if d == 7 => arm_jacobians(&arm, 1, &mut rng).pop().unwrap(),
                0 | 1 => random_matrix(d, 1 + trial % 4, &mut rng),
                _ => random_matrix(d, 0, &mut rng),
            };
            let mut reference = None;
            for variant in 0..8 {
                let mut mats: Vec<DMatrix<f64>> = (0..LANES)
                    .map(|l| match (variant + l) % 5 {
                        0 => DMatrix::zeros(6, d),
                        1 => random_matrix(d, 2, &mut rng) * 1e12,
                        2 => DMatrix::from_element(6, d, f64::NAN),
                        _ => random_matrix(d, rng.gen_range(0..5), &mut rng),
                    })
                    .collect();
                let lane = [0, 5, 3, 7][variant % 4];
                mats[lane] = subject.clone();
                // Variants 0–3 the full output, 4–7 the indices.
                let (sv, m, _) = run(if variant < 4 { full } else { indices }, &mats, 0.2);
                let bits: Vec<u64> = (0..if variant < 4 { m } else { 3 }).map(|i| sv[i][lane].to_bits()).collect();
                if variant == 4 {
                    reference = None;
                }
                match &reference {
                    None => reference = Some(bits),
                    Some(r) => assert_eq!(r, &bits, "{pname}: trial {trial}, lane {lane}, variant {variant}"),
                }
            }
        }
    }
}

#[test]
fn batch_pairs_match_single_batches() {
    // Two batches through the kernel together give, bit for bit, what each gives alone
    // (public entry points, and every copy this CPU runs), whatever the other batch holds.
    let arm = preset("ssrms-5m").unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(43);
    for trial in 0..100 {
        let d = [7, 6, 5, 2][trial % 4];
        let mut make = |kind: usize| -> Vec<DMatrix<f64>> {
            (0..LANES)
                .map(|_| match kind {
                    0 if d == 7 => arm_jacobians(&arm, 1, &mut rng).pop().unwrap(),
                    1 => DMatrix::from_element(6, d, f64::NAN),
                    2 => DMatrix::zeros(6, d),
                    _ => random_matrix(d, rng.gen_range(0..5), &mut rng),
                })
                .collect()
        };
        let batches = [pack(&make(trial % 5)), pack(&make((trial / 5) % 5))];
        let bits = |x: &BatchIndices| [x.smax, x.smin, x.product].map(|v| v.map(f64::to_bits));
        let mut pair = [BatchIndices::default(); 2];
        batch_singular_value_indices_pair(&batches, 0.4, &mut pair);
        for b in 0..2 {
            let mut single = BatchIndices::default();
            batch_singular_value_indices(&batches[b], 0.4, &mut single);
            assert_eq!(bits(&pair[b]), bits(&single), "trial {trial}, batch {b}");
        }
        for isa in Isa::available() {
            let mut pair = [BatchIndices::default(); 2];
            isa.run(Indices { jac: &batches, inv_length: 0.4, out: &mut pair });
            for b in 0..2 {
                let mut single = [BatchIndices::default()];
                isa.run(Indices { jac: std::array::from_ref(&batches[b]), inv_length: 0.4, out: &mut single });
                assert_eq!(bits(&pair[b]), bits(&single[0]), "{}: trial {trial}, batch {b}", isa.name());
            }
        }
    }
}

#[test]
fn exact_singularities_and_special_inputs() {
    let arm = preset("ssrms-5m").unwrap();
    let chain = Chain::new(&arm);
    let mut data = Data::new(&chain);
    let mut mats = Vec::new();
    // Stretched arm (q = 0) and other boundary/interior singular poses.
    for q in [[0.0; 7], [0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.5, -0.4, 0.0, 0.0, 0.2, 0.1], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]] {
        chain.jacobian_from(&Pose::IDENTITY, &q, &mut data);
        mats.push(DMatrix::from_fn(6, 7, |r, c| data.jac[c][r]));
    }
    mats.push(DMatrix::zeros(6, 7));
    let mut one_col = DMatrix::zeros(6, 7);
    one_col[(4, 2)] = 1.0;
    mats.push(one_col);
    for (pname, full, indices) in paths() {
        check_against_svd(&format!("{pname} singular poses"), (full, indices), &mats, 1.0 / 10.6, 1e-9);
        let (sv, m, _) = run(full, &mats, 1.0 / 10.6);
        // q = 0: the tool lies on the first axis and the three pitch axes are parallel.
        assert!(sv[m - 1][0] <= 1e-14 * sv[0][0], "{pname}: σ_min {} at q = 0", sv[m - 1][0]);
        assert!((0..m).all(|i| sv[i][4] == 0.0), "{pname}: zero Jacobian");
        assert_eq!(sv[0][5], 1.0);
        assert!((1..m).all(|i| sv[i][5] == 0.0));
        // The indices: σ_max, σ_min, ∏σ.
        let (x, _, _) = run(indices, &mats, 1.0 / 10.6);
        assert!(x[1][0] <= 1e-14 * x[0][0] && x[2][0] == 0.0, "{pname}: σ_min {} at q = 0", x[1][0]);
        assert!((0..3).all(|i| x[i][4] == 0.0), "{pname}: zero Jacobian");
        assert_eq!((x[0][5], x[1][5], x[2][5]), (1.0, 0.0, 0.0));
    }
    let mut nan = JacobianBatch::new(7);
    nan.cols[2][1][3] = f64::NAN;
    let mut out = BatchIndices::default();
    batch_singular_value_indices(&nan, 1.0, &mut out);
    assert!(out.product[3].is_nan() && out.smax[0] == 0.0);
}

#[test]
fn scale_equivariance() {
    // Scaling by a power of two scales the singular values exactly; by 10^±30 (rounding
    // the input, so up to ε·κ relative), within the accuracy bound: no overflow, no underflow.
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    for (pname, full, indices) in paths() {
        for d in [7, 6, 4] {
            let mats: Vec<_> = (0..LANES).map(|i| random_matrix(d, i % 5, &mut rng)).collect();
            // The full output's singular values; the indices' σ_max and σ_min (∏σ scales by
            // factor^m, which overflows).
            for (path, outputs) in [(full, d.min(6)), (indices, 2)] {
                let (base, _, _) = run(path, &mats, 0.5);
                for (factor, tol) in [(2f64.powi(200), 0.0), (2f64.powi(-150), 0.0), (1e30, 1e-9), (1e-30, 1e-9)] {
                    let scaled: Vec<_> = mats.iter().map(|j| j * factor).collect();
                    let (sv, _, _) = run(path, &scaled, 0.5);
                    for i in 0..outputs {
                        for l in 0..LANES {
                            let expect = base[i][l] * factor;
                            assert!(
                                rel(sv[i][l], expect) <= tol || (base[i][l] <= 1e-12 * base[0][l]),
                                "{pname}: output {i}: {} vs {expect}",
                                sv[i][l]
                            );
                        }
                    }
                }
            }
        }
    }
}
