//! Local kinematic indices of one configuration (paper eqs. 1–5, SPEC §1).
//!
//! `s` is the smallest of the min(6, D_f) singular values of the Jacobian, `k = σ₁ / s`
//! (infinite at a singularity), `D = 1 / k` and `w` the product of the singular values
//! (Yoshikawa's manipulability, `sqrt(det(J Jᵀ))` for D_f ≥ 6).
//!
//! Three implementations: [`local_indices`] uses nalgebra's SVD (the reference);
//! [`gram_singular_values`] computes the same values as square roots of the eigenvalues of
//! the smaller Gram matrix (`JᵀJ` for D_f ≤ 6, `JJᵀ` otherwise) with a cyclic Jacobi method
//! on the stack, for hot loops (the Gram route loses relative accuracy in σ_min of about
//! `ε·k²`; the tests bound it against the SVD); and the lane-batched kernel, which does
//! [`LANES`] configurations at once in vectorised, branch-free code, as accurately as the
//! SVD: either σ_max, σ_min and ∏σ only, as the extreme eigenvalues of BᵀB for the
//! bidiagonal form B of the Jacobian ([`batch_singular_value_indices`], the hot path), or
//! every singular value by pivoted QR and Jacobi on R Rᵀ ([`batch_singular_values`]).

// Index loops mirror the matrix formulas; in the batched kernel they must stay index loops
// with constant bounds (see the note above `fma`).
#![allow(clippy::needless_range_loop)]

use crate::simd::select;
use nalgebra::DMatrix;
use serde::Serialize;

/// Local indices of one configuration.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LocalIndices {
    /// Singular values, descending.
    pub singular_values: Vec<f64>,
    pub min_singular_value: f64,
    /// `None` at a singularity (written `null` in JSON).
    pub condition_number: Option<f64>,
    pub dexterity: f64,
    pub manipulability: f64,
}

/// Relative threshold under which the smallest singular value counts as zero: the kernels
/// find σ_min of an exactly singular Jacobian to about 10⁻¹⁵·σ_max, so below this a
/// configuration is singular and s = 0, k = ∞, D = 0, w = 0 exactly.
pub const SINGULAR_TOLERANCE: f64 = 1e-12;

impl LocalIndices {
    /// Indices from singular values in descending order.
    pub fn from_singular_values(sv: Vec<f64>) -> Self {
        let max = sv.first().copied().unwrap_or(0.0);
        let min = sv.last().copied().unwrap_or(0.0);
        // NaN counts as singular.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        let singular = !(min > SINGULAR_TOLERANCE * max);
        let condition_number = if singular { None } else { Some(max / min) };
        LocalIndices {
            manipulability: if singular { 0.0 } else { sv.iter().product() },
            dexterity: if singular { 0.0 } else { min / max },
            condition_number,
            min_singular_value: if singular { 0.0 } else { min },
            singular_values: sv,
        }
    }
}

/// Scales the linear rows of a Jacobian by `1/L` (characteristic length, SPEC §1).
pub fn scale_linear_rows(jac: &mut DMatrix<f64>, length: f64) {
    for c in 0..jac.ncols() {
        for r in 0..3 {
            jac[(r, c)] /= length;
        }
    }
}

/// Reference indices from a 6 × D_f Jacobian by nalgebra's thin SVD.
pub fn local_indices(jac: &DMatrix<f64>) -> LocalIndices {
    let mut sv: Vec<f64> = jac.singular_values().iter().copied().collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    LocalIndices::from_singular_values(sv)
}

/// Singular values (descending) of the 6 × D_f Jacobian given by columns, from the Gram matrix
/// eigenvalues. Writes `min(6, D_f)` values into `out` and returns that count. `inv_length`
/// scales the linear rows (1 for no scaling). Allocation-free.
#[inline]
pub fn gram_singular_values(cols: &[[f64; 6]], inv_length: f64, out: &mut [f64; 6]) -> usize {
    let n = cols.len();
    let mut g = [[0.0f64; 6]; 6];
    let scale = |r: usize| if r < 3 { inv_length } else { 1.0 };
    let m = if n <= 6 {
        // JᵀJ, n × n.
        for a in 0..n {
            for b in a..n {
                let mut acc = 0.0;
                for r in 0..6 {
                    let s = scale(r);
                    acc += cols[a][r] * cols[b][r] * s * s;
                }
                g[a][b] = acc;
                g[b][a] = acc;
            }
        }
        n
    } else {
        // JJᵀ, 6 × 6.
        for a in 0..6 {
            for b in a..6 {
                let mut acc = 0.0;
                for col in cols {
                    acc += col[a] * col[b];
                }
                acc *= scale(a) * scale(b);
                g[a][b] = acc;
                g[b][a] = acc;
            }
        }
        6
    };
    let mut ev = [0.0f64; 6];
    symmetric_eigenvalues(&mut g, m, &mut ev);
    for i in 0..m {
        out[i] = ev[i].max(0.0).sqrt();
    }
    out[..m].sort_unstable_by(|a, b| b.total_cmp(a));
    m
}

/// Eigenvalues of the symmetric leading `m × m` block of `a` (destroyed) by cyclic Jacobi
/// rotations until the off-diagonal part is negligible against the diagonal.
pub(crate) fn symmetric_eigenvalues(a: &mut [[f64; 6]; 6], m: usize, out: &mut [f64; 6]) {
    for _sweep in 0..30 {
        let mut off = 0.0;
        let mut diag = 0.0;
        for p in 0..m {
            diag += a[p][p] * a[p][p];
            for q in p + 1..m {
                off += a[p][q] * a[p][q];
            }
        }
        if off <= 1e-32 * diag || off == 0.0 {
            break;
        }
        for p in 0..m {
            for q in p + 1..m {
                let apq = a[p][q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..m {
                    let akp = a[k][p];
                    let akq = a[k][q];
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for k in 0..m {
                    let apk = a[p][k];
                    let aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
            }
        }
    }
    for i in 0..m {
        out[i] = a[i][i];
    }
}

// ---------------------------------------------------------------------------------------------
// Lane-batched kernel.
// ---------------------------------------------------------------------------------------------

/// Configurations processed together by [`batch_singular_value_indices`].
pub const LANES: usize = 8;

/// One value per lane.
pub type Lanes = [f64; LANES];

/// Upper bound on the Jacobi sweeps of the batched kernel.
pub const MAX_SWEEPS: usize = 30;

/// Jacobian columns of [`LANES`] configurations in structure-of-arrays layout:
/// `cols[j][row][lane]` is row `row` (linear rows 0–2 first, as in
/// [`crate::kinematics::Data::jac`]) of column `j` of the Jacobian of configuration `lane`.
/// Columns `dof..7` are ignored. All lanes share `dof`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct JacobianBatch {
    pub cols: [[Lanes; 6]; 7],
    /// Number of columns D_f, 1..=7.
    pub dof: usize,
}

impl JacobianBatch {
    /// All-zero batch of `dof` columns.
    pub fn new(dof: usize) -> Self {
        assert!((1..=7).contains(&dof), "JacobianBatch: dof {dof} not in 1..=7");
        JacobianBatch { cols: [[[0.0; LANES]; 6]; 7], dof }
    }

    /// Stores the Jacobian columns `cols` (as in [`crate::kinematics::Data::jac`]) in `lane`.
    #[inline]
    pub fn set_lane(&mut self, lane: usize, cols: &[[f64; 6]]) {
        assert_eq!(cols.len(), self.dof);
        for (j, col) in cols.iter().enumerate() {
            for r in 0..6 {
                self.cols[j][r][lane] = col[r];
            }
        }
    }
}

/// Indices of [`LANES`] configurations from [`batch_singular_value_indices`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BatchIndices {
    /// Smallest of the min(6, D_f) singular values.
    pub smin: Lanes,
    /// Largest singular value.
    pub smax: Lanes,
    /// Product of the min(6, D_f) singular values (manipulability).
    pub product: Lanes,
}

/// σ_min, σ_max and ∏σ of the [`LANES`] Jacobians in `jac`, linear rows scaled by `inv_length`.
///
/// Method, branch-free across lanes: A = J (D_f ≤ 6) or Jᵀ (D_f = 7), with m = min(6, D_f)
/// columns; Householder bidiagonalisation (Golub–Kahan), B = Uᵀ A V upper bidiagonal (scaled
/// by a power of 2); ∏σ = ∏ |B_kk|; then σ_max² = λ_max(BᵀB) by Laguerre's method down from
/// an upper bound and σ_min² = λ_min(BᵀB) up from 0, both on the characteristic polynomial
/// as the differential qd transform of B gives it (see `laguerre_step`). Laguerre's method
/// converges to the extreme eigenvalue monotonically (cubically, linearly for a multiple
/// one); each iteration stops when a bracket around its eigenvalue that each step certifies
/// is 10⁻¹² wide (relative). No other singular value is computed.
///
/// Accuracy: the bidiagonalisation is backward stable (B is exactly bidiagonal for A + E,
/// ‖E‖ ≲ ε‖A‖), so σ_min is as accurate as from an SVD, to about ε·κ relative, and σ_max to
/// ε; the qd form keeps the small eigenvalue of BᵀB to a relative accuracy set by B's
/// entries (not ε·σ_max², as BᵀB's own entries would). The tests see σ_max to ≤ 2·10⁻¹⁵
/// against nalgebra's SVD and σ_min to ≤ 1.6·10⁻¹⁰ at condition numbers up to 10⁶ (the
/// Jacobi route: 1.3·10⁻¹⁰). Where σ_min² is at or below (m·ε)²·‖A‖_F², rounding noise,
/// σ_min = ∏σ = 0.
///
/// Every lane is computed as if alone: its result is bit-identical whatever the other lanes
/// hold. On which copy of the kernel runs, see [`batch_singular_values`].
#[inline]
pub fn batch_singular_value_indices(jac: &JacobianBatch, inv_length: f64, out: &mut BatchIndices) {
    select_indices::<1>(std::array::from_ref(jac), inv_length, std::array::from_mut(out));
}

/// [`batch_singular_value_indices`] of two batches with the same D_f at once, with the same
/// results: the method is a chain of dependent steps, and two batches' chains interleave.
#[inline]
pub fn batch_singular_value_indices_pair(jac: &[JacobianBatch; 2], inv_length: f64, out: &mut [BatchIndices; 2]) {
    select_indices::<2>(jac, inv_length, out);
}

/// The min(6, D_f) singular values of each lane's Jacobian (linear rows scaled by
/// `inv_length`), descending: `out[i][lane]` is σ_{i+1}. Returns min(6, D_f).
///
/// Method, branch-free across lanes: A = J (D_f ≤ 6) or Jᵀ (D_f = 7), with m = min(6, D_f)
/// columns; QR with column pivoting by modified Gram–Schmidt, A P = Q R (only R is formed,
/// as accurately as by Householder QR); the Gram matrix G = R Rᵀ (m × m,
/// scaled by a power of 4); two-sided Jacobi sweeps on G in a round-robin order, rotating a
/// pair until it passes the stopping test `needs_rotation` (its off-diagonal entry small
/// against the diagonal, or against the gap between the two diagonal entries) and no pair
/// of any lane needs it (at most [`MAX_SWEEPS`]; 4 for arm Jacobians), skipping in the
/// later sweeps a rotation that no lane of the batch needs; σ_i = √λ_i.
///
/// Accuracy: the pivoting grades the rows of R, so G = D H D with H well conditioned, and
/// Jacobi with a relative stopping test then finds every eigenvalue to a relative accuracy
/// of order ε·κ(H) (Demmel–Veselić), not ε·κ(J)² as the plain Gram route of
/// [`gram_singular_values`]: σ_min comes out about as accurately as from an SVD (relative
/// error ≲ ε·σ_max/σ_min; the tests see ≤ 2·10⁻¹⁰ against nalgebra's SVD at condition
/// numbers up to 10⁶). The rotation angles come from a rational approximation (no square
/// root; one division) with a relative error O(θ²) for small angles, so the residual it
/// leaves is O(g_pq³) and convergence stays quadratic; the rotations themselves are
/// orthogonal to rounding.
///
/// Each lane's matrices are worked on as scalar code in a `for lane in 0..LANES` loop that
/// LLVM vectorises (stable Rust, no intrinsics). On x86-64 builds without AVX2 and FMA
/// enabled at compile time, a copy compiled for AVX2 + FMA is chosen at run time when the CPU
/// has them, and with the `avx512` cargo feature a copy for AVX-512 before that; results
/// then differ from the portable copy in the last bits (fused multiply–adds), but are the
/// same for every lane and call on one machine.
#[inline]
pub fn batch_singular_values(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> usize {
    batch_singular_values_sweeps(jac, inv_length, out).0
}

/// [`batch_singular_values`], also returning the number of Jacobi sweeps run (the largest
/// over the lanes): `(min(6, D_f), sweeps)`.
pub fn batch_singular_values_sweeps(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> (usize, usize) {
    select_full(jac, inv_length, out)
}

/// `$copy::$f::<$g..>(..)` for the best copy of the kernel this CPU runs: an instruction-set
/// copy (runtime detection) or `portable`.
macro_rules! best_copy {
    ($f:ident [$($g:tt),*] ($($arg:expr),*)) => {{
        #[cfg(all(target_arch = "x86_64", feature = "avx512"))]
        {
            if avx512::available() {
                // SAFETY: the CPU has the features the copy is compiled for.
                return unsafe { avx512::$f::<$($g),*>($($arg),*) };
            }
        }
        #[cfg(all(target_arch = "x86_64", not(all(target_feature = "avx2", target_feature = "fma"))))]
        {
            if avx2_fma::available() {
                // SAFETY: as above.
                return unsafe { avx2_fma::$f::<$($g),*>($($arg),*) };
            }
        }
        portable::$f::<$($g),*>($($arg),*)
    }};
}

/// Every singular value, descending (the Jacobi route). Returns (min(6, D_f), sweeps).
#[inline(always)]
fn select_full(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> (usize, usize) {
    best_copy!(full[](jac, inv_length, out))
}

/// σ_max, σ_min and ∏σ of `B` batches of the same D_f (the [`Extremes`] route). Returns
/// (min(6, D_f), Laguerre steps).
#[inline(always)]
fn select_indices<const B: usize>(jac: &[JacobianBatch; B], inv_length: f64, out: &mut [BatchIndices; B]) -> (usize, usize) {
    best_copy!(indices[B](jac, inv_length, out))
}

/// `$run!(M, L)` for the batch's D_f (M = min(6, D_f) columns of length L, see [`load`]),
/// with min(6, D_f).
macro_rules! by_dof {
    ($dof:expr, $run:ident) => {
        match $dof {
            1 => (1, $run!(1, 6)),
            2 => (2, $run!(2, 6)),
            3 => (3, $run!(3, 6)),
            4 => (4, $run!(4, 6)),
            5 => (5, $run!(5, 6)),
            6 => (6, $run!(6, 6)),
            7 => (6, $run!(6, 7)),
            d => panic!("JacobianBatch: dof {d} not in 1..=7"),
        }
    };
}

/// The Jacobi route for each D_f, instantiated with `FMA` (fused multiply–adds) and `SPLIT`
/// (work on lanes l and l + LANES/2 in one loop iteration: two independent instruction
/// streams when a vector holds LANES/2 values, which hides the latency of the dependency
/// chains; with 8-wide vectors it would halve the vector width instead).
#[inline(always)]
fn dispatch_full<const FMA: bool, const SPLIT: bool>(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> (usize, usize) {
    macro_rules! run {
        ($m:literal, $l:literal) => {
            jacobi::<$m, $l, FMA, SPLIT>(jac, inv_length, out)
        };
    }
    by_dof!(jac.dof, run)
}

/// The indices route for each D_f, as [`dispatch_full`].
#[inline(always)]
fn dispatch_indices<const FMA: bool, const SPLIT: bool, const B: usize>(
    jac: &[JacobianBatch; B],
    inv_length: f64,
    out: &mut [BatchIndices; B],
) -> (usize, usize) {
    let dof = jac[0].dof;
    assert!(jac.iter().all(|j| j.dof == dof), "JacobianBatch: batches of different D_f");
    // With SPLIT (two interleaved halves of the lanes) a pair of batches makes four streams of
    // Laguerre steps; with the paired bidiagonalisation that is still faster on AVX2 (a pair
    // 74 against 96 ns per configuration for D_f = 7), though four streams of the earlier
    // QR-based indices kernel were slower there.
    macro_rules! run {
        ($m:literal, $l:literal) => {
            extremes::<$m, $l, FMA, SPLIT, B>(jac, inv_length, out)
        };
    }
    by_dof!(dof, run)
}

/// The kernel compiled for the build's target features.
mod portable {
    use super::{BatchIndices, JacobianBatch, Lanes};

    const FMA: bool = cfg!(target_feature = "fma");

    #[inline(never)]
    pub(super) fn full(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> (usize, usize) {
        super::dispatch_full::<FMA, true>(jac, inv_length, out)
    }

    #[inline(never)]
    pub(super) fn indices<const B: usize>(jac: &[JacobianBatch; B], inv_length: f64, out: &mut [BatchIndices; B]) -> (usize, usize) {
        super::dispatch_indices::<FMA, true, B>(jac, inv_length, out)
    }
}

/// Copies of the kernel compiled for an instruction-set extension (runtime detection).
#[cfg(target_arch = "x86_64")]
macro_rules! isa_copy {
    ($(#[$attr:meta])* $name:ident, $features:literal, [$($detect:tt),*], split = $split:literal) => {
        $(#[$attr])*
        mod $name {
            use super::{BatchIndices, JacobianBatch, Lanes};

            pub(super) fn available() -> bool {
                $(std::is_x86_feature_detected!($detect))&&*
            }

            /// [`super::dispatch_full`] compiled for these features. Safety: the CPU must have
            /// them ([`available`]).
            #[target_feature(enable = $features)]
            #[inline(never)]
            pub(super) unsafe fn full(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> (usize, usize) {
                super::dispatch_full::<true, $split>(jac, inv_length, out)
            }

            /// [`super::dispatch_indices`] compiled for these features. Safety: as [`full`].
            #[target_feature(enable = $features)]
            #[inline(never)]
            pub(super) unsafe fn indices<const B: usize>(
                jac: &[JacobianBatch; B],
                inv_length: f64,
                out: &mut [BatchIndices; B],
            ) -> (usize, usize) {
                super::dispatch_indices::<true, $split, B>(jac, inv_length, out)
            }
        }
    };
}

#[cfg(target_arch = "x86_64")]
isa_copy!(
    #[cfg(not(all(target_feature = "avx2", target_feature = "fma")))]
    avx2_fma,
    "avx2,fma",
    ["avx2", "fma"],
    split = true
);

// AVX-512 target features need Rust ≥ 1.89 (the crate's MSRV is 1.80), hence the opt-in
// feature. Under a generic `target-cpu` LLVM then uses 512-bit vectors (with
// `-C target-cpu=native` it prefers 256-bit ones on this CPU and the AVX2 path is as good).
#[cfg(target_arch = "x86_64")]
isa_copy!(
    #[cfg(feature = "avx512")]
    avx512,
    "avx512f,avx512dq,avx512vl,avx2,fma",
    ["avx512f", "avx512dq", "avx512vl", "avx2", "fma"],
    split = false
);

// How the kernel vectorises: every step is written as scalar code for one lane on local
// arrays, with all loops over matrix indices fully unrolled (constant bounds, or spelled out
// by `each_pair_parallel!`) and every data-dependent choice a select, and is called in a
// `for l in 0..LANES` loop. That loop is then the innermost loop, with a straight-line body
// and unit-stride accesses `x[..][..][l]`, which LLVM's loop vectoriser turns into one or a
// few vector iterations; a lane's matrices stay in registers inside the body. (The opposite
// nesting, lane loops innermost, is left to the SLP vectoriser, which scalarises the selects
// and, with AVX-512, vectorises the rolled matrix loops with gathers instead.) A loop inside
// the lane loop's body (even over sweeps) stops it from vectorising.

/// `a·b + c`, fused when `FMA` (only where the target has FMA: elsewhere `mul_add` is a
/// library call).
#[inline(always)]
fn fma<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// Expands `$m!(P, Q)` for every pair 0 ≤ P < Q < 6 in a round-robin order: five rounds of
/// three disjoint pairs. The rotations of a round are independent, so their dependency
/// chains (division included) overlap; in row order each rotation waits for the previous
/// one, which costs more than the slightly slower convergence of this order.
macro_rules! each_pair_parallel {
    ($m:ident) => {
        $m!(0, 5);
        $m!(1, 4);
        $m!(2, 3);
        $m!(0, 4);
        $m!(1, 2);
        $m!(3, 5);
        $m!(0, 3);
        $m!(1, 5);
        $m!(2, 4);
        $m!(0, 2);
        $m!(1, 3);
        $m!(4, 5);
        $m!(0, 1);
        $m!(2, 5);
        $m!(3, 4);
    };
}

#[inline(always)]
fn row_scale(r: usize, inv_length: f64) -> f64 {
    if r < 3 {
        inv_length
    } else {
        1.0
    }
}

/// `$step!(K)` for K = 0, …, 5 in order: the steps of a factorisation, each with its column
/// index K a constant (the step's loops then unroll; `$step!` skips K ≥ M).
macro_rules! each_column {
    ($step:ident) => {
        $step!(0);
        $step!(1);
        $step!(2);
        $step!(3);
        $step!(4);
        $step!(5);
    };
}

/// `$body` for every lane `$l`, in the order `SPLIT` asks for (see [`dispatch_full`]).
macro_rules! each_lane {
    ($split:expr, |$l:ident| $body:block) => {
        if $split {
            for l in 0..LANES / 2 {
                {
                    let $l = l;
                    $body
                }
                {
                    let $l = l + LANES / 2;
                    $body
                }
            }
        } else {
            for $l in 0..LANES {
                $body
            }
        }
    };
}

/// Lane `l`'s matrix A, L × M with σ(A) = σ(J) and L ≥ M: J with its linear rows scaled, as
/// columns (L = 6, D_f = M ≤ 6), or Jᵀ as columns (L = 7 = D_f, M = 6).
#[inline(always)]
fn load<const M: usize, const L: usize>(jac: &JacobianBatch, inv_length: f64, l: usize) -> [[f64; L]; M] {
    let mut a = [[0.0; L]; M];
    for x in 0..M {
        for y in 0..L {
            a[x][y] = if L == 7 { jac.cols[y][x][l] * row_scale(x, inv_length) } else { jac.cols[x][y][l] * row_scale(y, inv_length) };
        }
    }
    a
}

/// Every singular value by Jacobi ([`State`]), into `out`; returns the sweeps.
#[inline(always)]
fn jacobi<const M: usize, const L: usize, const FMA: bool, const SPLIT: bool>(
    jac: &JacobianBatch,
    inv_length: f64,
    out: &mut [Lanes; 6],
) -> usize {
    let mut st = State::<M>::new();
    each_lane!(SPLIT, |l| {
        st.start_lane::<L, FMA>(l, load::<M, L>(jac, inv_length, l));
    });
    st.finish::<FMA, SPLIT>(out)
}

/// σ_max, σ_min and ∏σ of `B` batches ([`Extremes`]), into `out[b]`; returns the
/// Laguerre steps. The batches go through each step together, in one lane loop.
#[inline(always)]
fn extremes<const M: usize, const L: usize, const FMA: bool, const SPLIT: bool, const B: usize>(
    jac: &[JacobianBatch; B],
    inv_length: f64,
    out: &mut [BatchIndices; B],
) -> usize {
    let mut st = Extremes::<M, B>::new();
    let (first, last) = (&jac[0], &jac[B - 1]);
    // Batch by batch in the loop body, written out: an inner loop over batches would be the
    // innermost loop, and the lane loop would not vectorise. Two batches' bidiagonalisations go
    // step by step in turn (one after the other, their chains hardly overlapped: 10 % slower).
    for l in 0..LANES {
        if B == 2 {
            let (b0, b1) = bidiagonal_pair::<M, L, FMA>(load::<M, L>(first, inv_length, l), load::<M, L>(last, inv_length, l));
            st.start_lane::<FMA>(0, l, b0);
            st.start_lane::<FMA>(1, l, b1);
        } else {
            st.start_lane::<FMA>(0, l, bidiagonal::<M, L, FMA>(load::<M, L>(first, inv_length, l)));
        }
    }
    st.finish::<FMA, SPLIT>(out)
}

/// τ, the relative accuracy the stopping test of [`needs_rotation`] asks of each pair: with
/// every pair passing it, every eigenvalue is within a relative (m − 1)·τ of a diagonal
/// entry (5·10⁻¹¹ for m = 6, half that for σ). Convergence is quadratic, so the sweep that
/// brings a lane below τ usually brings it to ε anyway; stopping at τ rather than ε saves the
/// sweep that would only confirm it.
const STOP_RHO: f64 = 1e-11;

/// The second branch of the stopping test applies where |g_pq| is below this fraction of the
/// gap |g_pp − g_qq|, so that the second-order term of the perturbation series bounds the
/// shift of the eigenvalues to within 0.1 %.
const GAP_RATIO: f64 = 1e-3;

/// Sweeps in which (nearly) every pair of every lane needs its rotation, run without the
/// per-pair check of [`State::finish`]. For arm Jacobians (m = 6) the next sweep rotates 2–4
/// of a batch's 15 pairs and the one after that usually none (with 2 fixed sweeps the third
/// would rotate 13–17 pairs per batch, counting repeats).
const fn first_sweeps(m: usize) -> usize {
    match m {
        0 | 1 => 0,
        2 => 2,
        _ => 3,
    }
}

/// The lanes' Gram matrices during the Jacobi iteration.
struct State<const M: usize> {
    /// Upper triangles, scaled by 4^−j (see `unscale`).
    g: [[Lanes; M]; M],
    /// Per lane: 2^j, so that σ = 2^j √λ(g).
    unscale: Lanes,
    /// Per lane: diagonal entries at or below this are rounding noise (see `start_lane`).
    noise: Lanes,
}

impl<const M: usize> State<M> {
    #[inline(always)]
    fn new() -> Self {
        State { g: [[[0.0; LANES]; M]; M], unscale: [1.0; LANES], noise: [0.0; LANES] }
    }

    /// The rotation in the (P, Q) plane of every lane, if some lane needs it (the others get
    /// exactly the identity). Returns whether it was applied.
    #[inline(always)]
    fn rotate_if_needed<const P: usize, const Q: usize, const FMA: bool, const SPLIT: bool>(&mut self) -> bool {
        let mut any = false;
        for l in 0..LANES {
            any |= needs_rotation(self.g[P][P][l], self.g[Q][Q][l], self.g[P][Q][l], self.noise[l]);
        }
        if any {
            if SPLIT {
                for l in 0..LANES / 2 {
                    self.rotate_lane::<P, Q, FMA>(l);
                    self.rotate_lane::<P, Q, FMA>(l + LANES / 2);
                }
            } else {
                for l in 0..LANES {
                    self.rotate_lane::<P, Q, FMA>(l);
                }
            }
        }
        any
    }

    /// [`rotate`] on lane `l` (on its own, from and to memory: with a vector of lanes per
    /// entry the rotation only touches rows and columns P and Q).
    #[inline(always)]
    fn rotate_lane<const P: usize, const Q: usize, const FMA: bool>(&mut self, l: usize) {
        let mut g = load_lane(&self.g, l);
        rotate::<M, P, Q, FMA, true>(&mut g, self.noise[l]);
        store_lane(&mut self.g, l, &g);
    }
}

impl<const M: usize> State<M> {
    /// Lane `l`: the Gram matrix of the L × M matrix with columns `a` (see
    /// [`pivoted_r`]), scaled by a power of 4 to a trace in [1, 4), and the sweeps every
    /// lane needs.
    #[inline(always)]
    fn start_lane<const L: usize, const FMA: bool>(&mut self, l: usize, a: [[f64; L]; M]) {
        let mut g = upper_gram::<M, FMA>(&pivoted_r::<M, L, FMA>(a));
        // The rotation formula takes 4th powers of the entries, which must neither overflow
        // nor underflow.
        let (j, trace) = scale_to_unit_trace(&mut g);
        self.unscale[l] = pow2(j);
        let noise = noise_level::<M>(trace);
        // Written out: a loop here would stop the lane loop from vectorising.
        if first_sweeps(M) > 0 {
            sweep::<M, FMA>(&mut g);
        }
        if first_sweeps(M) > 1 {
            sweep::<M, FMA>(&mut g);
        }
        if first_sweeps(M) > 2 {
            sweep::<M, FMA>(&mut g);
        }
        self.noise[l] = noise;
        store_lane(&mut self.g, l, &g);
    }

    /// Sweeps until every lane has converged (or [`MAX_SWEEPS`]), then the singular values,
    /// descending, into `out`. Returns the sweeps run.
    ///
    /// After the first sweeps few pairs still fail the stopping test in any lane, so these
    /// sweeps go pair by pair and skip a rotation no lane needs; a sweep that rotates nothing
    /// is the convergence check. (Tried: a second QR, of Rᵀ, as preconditioner (Drmač–Veselić)
    /// lets most lanes converge a sweep earlier, ~46 instead of ~54 rotations per batch, but
    /// its chain of square roots and divisions costs more than the rotations saved; τ = 10⁻¹⁰
    /// would save only ~3 % of the rotations.)
    #[inline(always)]
    fn finish<const FMA: bool, const SPLIT: bool>(&mut self, out: &mut [Lanes; 6]) -> usize {
        let mut sweeps = first_sweeps(M);
        while sweeps < MAX_SWEEPS {
            let mut rotated = false;
            macro_rules! rot {
                ($p:literal, $q:literal) => {
                    if $q < M {
                        rotated |= self.rotate_if_needed::<$p, $q, FMA, SPLIT>();
                    }
                };
            }
            each_pair_parallel!(rot);
            if !rotated {
                break;
            }
            sweeps += 1;
        }
        for l in 0..LANES {
            let mut sv = [0.0; 6];
            for i in 0..M {
                sv[i] = non_negative(self.g[i][i][l]).sqrt() * self.unscale[l];
            }
            sort_descending::<M>(&mut sv);
            for i in 0..M {
                out[i][l] = sv[i];
            }
        }
        sweeps
    }
}

/// `x`, or 0 for negative rounding noise; NaN stays NaN.
#[inline(always)]
fn non_negative(x: f64) -> f64 {
    if x > 0.0 || x.is_nan() {
        x
    } else {
        0.0
    }
}

/// j with 4^−j·x in [1, 4): x = 2^e·(1 + f), j = ⌊e / 2⌋ (0 for a zero, subnormal or
/// non-finite x). Scaling by powers of two is exact.
#[inline(always)]
fn half_exponent(x: f64) -> i64 {
    let e = ((x.to_bits() >> 52) & 0x7ff) as i64 - 1023;
    if (f64::MIN_POSITIVE..=f64::MAX).contains(&x) {
        e >> 1
    } else {
        0
    }
}

/// Scales the upper triangle of the Gram matrix `g` by 4^−j, exactly, to a trace in [1, 4)
/// (see [`half_exponent`]): σ of its factor are then 2^−j times the original ones. Returns j
/// and the scaled trace.
#[inline(always)]
fn scale_to_unit_trace<const M: usize>(g: &mut [[f64; M]; M]) -> (i64, f64) {
    let mut trace = 0.0;
    for i in 0..M {
        trace += g[i][i];
    }
    let j = half_exponent(trace);
    let down = pow2(-2 * j);
    for i in 0..M {
        for k in i..M {
            g[i][k] *= down;
        }
    }
    (j, trace * down)
}

/// 2^k for −1022 ≤ k ≤ 1023.
#[inline(always)]
fn pow2(k: i64) -> f64 {
    f64::from_bits(((1023 + k) as u64) << 52)
}

/// Eigenvalues of an M × M Gram matrix of trace `trace` at or below (M·ε)²·trace are
/// rounding noise (a rank-deficient matrix): they count as 0.
#[inline(always)]
fn noise_level<const M: usize>(trace: f64) -> f64 {
    let eps = M as f64 * f64::EPSILON;
    eps * eps * trace
}

#[inline(always)]
fn load_lane<const M: usize>(g: &[[Lanes; M]; M], l: usize) -> [[f64; M]; M] {
    let mut x = [[0.0; M]; M];
    for i in 0..M {
        for j in i..M {
            x[i][j] = g[i][j][l];
        }
    }
    x
}

#[inline(always)]
fn store_lane<const M: usize>(g: &mut [[Lanes; M]; M], l: usize, x: &[[f64; M]; M]) {
    for i in 0..M {
        for j in i..M {
            g[i][j][l] = x[i][j];
        }
    }
}

/// R of A P = Q R for the L × M matrix A with columns `a` (L ≥ M), by modified Gram–Schmidt
/// with column pivoting, as columns (`rt[j][i]` = R[i][j], i ≤ j). One lane, branch-free.
///
/// Modified Gram–Schmidt gives an R as good as Householder QR's (it is Householder QR of A
/// stacked under zeros, Björck–Paige: A + E = Q̂ R with Q̂ orthonormal, ‖E e_j‖ ≲ ε‖A e_j‖);
/// only its Q loses orthogonality, and Q is not needed. It is used for its shorter chain of
/// dependent long-latency operations: a step waits for one division (1/‖a_K‖²), while the
/// square root for R's row K is off that chain (Householder needs √ then ÷ in sequence).
#[inline(always)]
fn pivoted_r<const M: usize, const L: usize, const FMA: bool>(mut a: [[f64; L]; M]) -> [[f64; M]; M] {
    // Squared norms of the columns' projected parts, downdated after each step; they only
    // steer the pivoting.
    let mut rem = [0.0; M];
    for j in 0..M {
        for r in 0..L {
            rem[j] = fma::<FMA>(a[j][r], a[j][r], rem[j]);
        }
    }
    let mut rt = [[0.0; M]; M];
    macro_rules! step {
        ($k:literal) => {
            if $k < M {
                gram_schmidt_step::<M, L, $k, FMA>(&mut a, &mut rem, &mut rt);
            }
        };
    }
    each_column!(step);
    rt
}

/// The upper triangle of T Tᵀ for the upper-triangular T given by columns (`tc[j][i]` =
/// T[i][j]): g[i][j] = Σ_{c ≥ j} T[i][c] T[j][c].
#[inline(always)]
fn upper_gram<const M: usize, const FMA: bool>(tc: &[[f64; M]; M]) -> [[f64; M]; M] {
    let mut g = [[0.0; M]; M];
    for i in 0..M {
        for j in i..M {
            let mut acc = 0.0;
            for c in j..M {
                acc = fma::<FMA>(tc[c][i], tc[c][j], acc);
            }
            g[i][j] = acc;
        }
    }
    g
}

/// Step K of the pivoted modified Gram–Schmidt: bring the column of largest remaining norm
/// to K (a tournament of selects, moving the columns' R entries too), then R[K][K] = ‖a_K‖,
/// R[K][j] = a_Kᵀa_j / ‖a_K‖ and a_j ← a_j − (a_Kᵀa_j / ‖a_K‖²) a_K for j > K (nothing for
/// a_K = 0).
#[inline(always)]
fn gram_schmidt_step<const M: usize, const L: usize, const K: usize, const FMA: bool>(
    a: &mut [[f64; L]; M],
    rem: &mut [f64; M],
    rt: &mut [[f64; M]; M],
) {
    for j in K + 1..M {
        let swap = rem[j] > rem[K];
        let (u, v) = (rem[K], rem[j]);
        rem[K] = if swap { v } else { u };
        rem[j] = if swap { u } else { v };
        for r in 0..L {
            let (u, v) = (a[K][r], a[j][r]);
            a[K][r] = if swap { v } else { u };
            a[j][r] = if swap { u } else { v };
        }
        for i in 0..K {
            let (u, v) = (rt[K][i], rt[j][i]);
            rt[K][i] = if swap { v } else { u };
            rt[j][i] = if swap { u } else { v };
        }
    }
    let norm2 = dot::<L, FMA>(&a[K], &a[K]);
    let inv = if norm2 > 0.0 { 1.0 / norm2 } else { 0.0 };
    let nrm = norm2.sqrt();
    rt[K][K] = nrm;
    for j in K + 1..M {
        let d = dot::<L, FMA>(&a[K], &a[j]);
        let w = d * inv;
        rt[j][K] = w * nrm;
        rem[j] = fma::<FMA>(-w, d, rem[j]);
        for r in 0..L {
            a[j][r] = fma::<FMA>(-w, a[K][r], a[j][r]);
        }
    }
}

/// xᵀy in two interleaved partial sums (half the dependency chain).
#[inline(always)]
fn dot<const L: usize, const FMA: bool>(x: &[f64; L], y: &[f64; L]) -> f64 {
    let (mut s0, mut s1) = (0.0, 0.0);
    for r in 0..L / 2 {
        s0 = fma::<FMA>(x[2 * r], y[2 * r], s0);
        s1 = fma::<FMA>(x[2 * r + 1], y[2 * r + 1], s1);
    }
    if L % 2 == 1 {
        s0 = fma::<FMA>(x[L - 1], y[L - 1], s0);
    }
    s0 + s1
}

/// The pair fails the stopping test: both diagonal entries are above the noise level and
/// neither of its two branches holds.
///
/// - |g_pq| ≤ τ·√(g_pp g_qq): if every pair is so, G = D (I + E) D with ‖E‖₂ ≤ (m − 1)·τ
///   and every eigenvalue is within a relative (m − 1)·τ of its diagonal entry (first-order
///   relative perturbation theory, Demmel–Veselić).
/// - g_pq² ≤ τ·min(g_pp, g_qq)·|g_pp − g_qq| and |g_pq| ≤ [`GAP_RATIO`]·|g_pp − g_qq|: the
///   pair's diagonal entries are far apart against g_pq, so g_pq moves them only at second
///   order, by g_pq² / |g_pp − g_qq| (the 2 × 2 case is exact up to the 0.1 %), a relative τ
///   of the smaller one at most.
///
/// The second branch is what convergence looks like for well-separated singular values: a
/// pair whose off-diagonal entry is still 10⁻⁸ of its diagonal after the first sweeps passes
/// it and needs no fourth sweep (measured on `ssrms-5m` Jacobians: 1.6–3.5 rotations per
/// batch after the three fixed sweeps, against about 9 with the first branch alone).
#[inline(always)]
fn needs_rotation(app: f64, aqq: f64, apq: f64, noise: f64) -> bool {
    let a2 = apq * apq;
    let gap = (app - aqq).abs();
    let first_order = a2 > (STOP_RHO * STOP_RHO) * (app * aqq);
    let second_order = (a2 > STOP_RHO * (app.min(aqq) * gap)) | (a2 > (GAP_RATIO * GAP_RATIO) * (gap * gap));
    (app > noise) & (aqq > noise) & first_order & second_order
}

/// One of the first sweeps of two-sided Jacobi rotations on one lane's Gram matrix (upper
/// triangle): every pair is rotated, without the stopping test (nearly every pair needs its
/// rotation there, and one that does not gets a rotation by about its own tiny angle).
#[inline(always)]
fn sweep<const M: usize, const FMA: bool>(g: &mut [[f64; M]; M]) {
    macro_rules! rot {
        ($p:literal, $q:literal) => {
            if $q < M {
                rotate::<M, $p, $q, FMA, false>(g, 0.0);
            }
        };
    }
    each_pair_parallel!(rot);
}

/// The rotation in the (P, Q) plane, if the pair fails the stopping test.
///
/// The angle: tan 2θ = f / e with e = |g_qq − g_pp|, f = sign(g_qq − g_pp)·2g_pq, |θ| ≤ π/4.
/// Instead of the exact cos θ, sin θ (two square roots and a division), u = P / Q ≈
/// tan(θ / 2) with P = f (e + β|f|), Q = 4e² + 4β e|f| + δ f²: u = x/4 − δx³/16 + O(x⁴) for
/// x = f/e → 0 (relative error ≈ 0.08·x², so the last sweeps still converge fast) and exactly
/// tan(π/8) at e = 0 (δ = β / tan(π/8)); within 6 % in between, which only the first sweeps
/// see (β = 0.65 needs the fewest rotations on arm Jacobians). Then cos θ = (Q² − P²) / (Q² +
/// P²), sin θ = 2PQ / (Q² + P²): one division, and orthogonal to rounding whatever the error
/// in θ. The small residual g_pq' of the approximate angle is kept, not zeroed.
///
/// The sweeps are bound by the latency of each round's rotations as much as by their
/// operation count: this quadratic P/Q has a shorter dependency chain to the division than
/// a more accurate cubic one (0.17 % error), which outweighs the ~15 % more rotations of the
/// fourth sweep.
///
/// With `CHECK`, a pair that passes the stopping test ([`needs_rotation`], `noise` the
/// lane's noise level) gets exactly the identity, so a converged lane is left bit-for-bit
/// unchanged however many sweeps the other lanes need. Without it every pair is rotated,
/// which saves the test and its selects (a quarter of the operations): Q is raised by
/// 10⁻¹⁵⁰, far below any entry that is not rounding noise, so that a pair with g_pq = 0 and
/// g_pp = g_qq gets the identity instead of 0/0.
#[inline(always)]
fn rotate<const M: usize, const P: usize, const Q: usize, const FMA: bool, const CHECK: bool>(g: &mut [[f64; M]; M], noise: f64) {
    // With f = 2a', a' = sign(g_qq − g_pp)·g_pq and t = e + 2β|a'|, P/Q = a't / (2(e t + δa'²)).
    const BETA: f64 = 0.65;
    const DELTA: f64 = BETA * (std::f64::consts::SQRT_2 + 1.0);
    let (app, aqq, a) = (g[P][P], g[Q][Q], g[P][Q]);
    let need = !CHECK || needs_rotation(app, aqq, a, noise);
    let d = aqq - app;
    let e = d.abs();
    let t = fma::<FMA>(2.0 * BETA, a.abs(), e);
    let pn = flip_sign(a, d) * t;
    let qn = fma::<FMA>(e + e, t, (2.0 * DELTA) * (a * a));
    let qn = if CHECK { qn } else { qn + 1e-150 };
    let a2 = a + a;
    let p2 = pn * pn;
    let (cn, sn) = (fma::<FMA>(qn, qn, -p2), (pn + pn) * qn);
    let r = 1.0 / fma::<FMA>(qn, qn, p2);
    let (c, s) = (cn * r, sn * r);
    // g_pp' = g_pp − s·x and g_qq' = g_qq + s·x with x = 2a·c − s·d (any θ), its numerator
    // formed while the division is pending; g_pq' = (c² − s²)·a − cs·d = c·x − a (as c² + s² = 1).
    let x = fma::<FMA>(a2, cn, -(sn * d)) * r;
    let npp = fma::<FMA>(-s, x, app);
    let nqq = fma::<FMA>(s, x, aqq);
    let npq = fma::<FMA>(c, x, -a);
    g[P][P] = if need { npp } else { app };
    g[Q][Q] = if need { nqq } else { aqq };
    g[P][Q] = if need { npq } else { a };
    let c = if need { c } else { 1.0 };
    let s = if need { s } else { 0.0 };
    // Rows/columns k ≠ P, Q: (g_kp, g_kq) ← (c g_kp − s g_kq, s g_kp + c g_kq), upper triangle.
    for k in 0..P {
        let (u, v) = (g[k][P], g[k][Q]);
        g[k][P] = fma::<FMA>(-s, v, c * u);
        g[k][Q] = fma::<FMA>(s, u, c * v);
    }
    for k in P + 1..Q {
        let (u, v) = (g[P][k], g[k][Q]);
        g[P][k] = fma::<FMA>(-s, v, c * u);
        g[k][Q] = fma::<FMA>(s, u, c * v);
    }
    for k in Q + 1..M {
        let (u, v) = (g[P][k], g[Q][k]);
        g[P][k] = fma::<FMA>(-s, v, c * u);
        g[Q][k] = fma::<FMA>(s, u, c * v);
    }
}

/// `x` with its sign flipped where `s` is negative (bitwise, so −0 counts as negative).
#[inline(always)]
fn flip_sign(x: f64, s: f64) -> f64 {
    f64::from_bits(x.to_bits() ^ (s.to_bits() & (1 << 63)))
}

/// Sorts `v[..M]` descending (odd–even transposition network of selects).
#[inline(always)]
fn sort_descending<const M: usize>(v: &mut [f64; 6]) {
    for round in 0..M {
        let mut i = round % 2;
        while i + 1 < M {
            let (a, b) = (v[i], v[i + 1]);
            let gt = a > b;
            v[i] = if gt { a } else { b };
            v[i + 1] = if gt { b } else { a };
            i += 2;
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The indices path: σ_max, σ_min and ∏σ without the other singular values.
// ---------------------------------------------------------------------------------------------

/// Relative width of the bracket around an extreme eigenvalue at which [`laguerre_step`]
/// stops (σ then has at most half this relative error).
const BRACKET_TOL: f64 = 1e-12;

/// Upper bound on the Laguerre iterations of [`batch_singular_value_indices`] (a batch of arm
/// Jacobians needs 3–5; a multiple extreme eigenvalue, where convergence is linear, up to
/// about 32).
pub const MAX_ITERATIONS: usize = 64;

/// The lanes' bidiagonal matrices during the Laguerre iterations for σ_max and σ_min of A
/// (see [`batch_singular_value_indices`]), for `B` batches (`[b]`): iteration 0 goes down to
/// λ_max(BᵀB) = σ_max², iteration 1 up to λ_min(BᵀB) = σ_min².
struct Extremes<const M: usize, const B: usize> {
    /// Squared diagonal of B, scaled by a power of 4 (see `up`).
    q: [[Lanes; M]; B],
    /// Squared superdiagonal: `e[..][k]` = B[k][k + 1]², `e[..][M − 1]` = 0.
    e: [[Lanes; M]; B],
    /// Iterates: an upper bound decreasing to λ_max, a lower bound increasing to λ_min.
    x: [[Lanes; 2]; B],
    /// 1 while the lane's iteration goes on, then 0.
    active: [[Lanes; 2]; B],
    /// Per lane: 2^j with σ(A) = 2^j σ(B') (trace of B'ᵀB' in [1, 4)).
    up: [Lanes; B],
    /// Per lane: ∏ |B'[k][k]| = ∏σ(B').
    prod: [Lanes; B],
    /// Per lane: [`noise_level`] of B'ᵀB'.
    noise: [Lanes; B],
}

impl<const M: usize, const B: usize> Extremes<M, B> {
    #[inline(always)]
    fn new() -> Self {
        let (z, one) = ([0.0; LANES], [1.0; LANES]);
        Extremes { q: [[z; M]; B], e: [[z; M]; B], x: [[z; 2]; B], active: [[one; 2]; B], up: [one; B], prod: [z; B], noise: [z; B] }
    }

    /// Lane `l` of batch `b`, from the diagonal and superdiagonal of A's bidiagonal form
    /// ([`bidiagonal`]): B scaled, and the starting bounds min(trace, Gershgorin bound) ≥ λ_max
    /// and 0 ≤ λ_min (BᵀB is positive semidefinite).
    #[inline(always)]
    fn start_lane<const FMA: bool>(&mut self, b: usize, l: usize, (mut d, mut f): Bidiagonal<M>) {
        let mut trace = 0.0;
        for k in 0..M {
            trace = fma::<FMA>(d[k], d[k], fma::<FMA>(f[k], f[k], trace));
        }
        let j = half_exponent(trace);
        let (down, up) = (pow2(-j), pow2(j));
        let mut prod = 1.0;
        for k in 0..M {
            d[k] *= down;
            f[k] *= down;
            prod *= d[k].abs();
        }
        let trace = trace * (down * down);
        // Gershgorin on BᵀB: diagonal d_k² + f_{k−1}², off-diagonal entries d_{k−1} f_{k−1}
        // and d_k f_k.
        let mut gersh = 0.0;
        for k in 0..M {
            let (left, left_off) = if k > 0 { (f[k - 1] * f[k - 1], (d[k - 1] * f[k - 1]).abs()) } else { (0.0, 0.0) };
            let row = fma::<FMA>(d[k], d[k], left) + left_off + (d[k] * f[k]).abs();
            gersh = if row > gersh || row.is_nan() { row } else { gersh };
            self.q[b][k][l] = d[k] * d[k];
            self.e[b][k][l] = f[k] * f[k];
        }
        self.x[b][0][l] = if trace < gersh { trace } else { gersh };
        self.x[b][1][l] = 0.0;
        self.up[b][l] = up;
        self.prod[b][l] = prod;
        self.noise[b][l] = noise_level::<M>(trace);
    }

    /// Lane `l` of batch `b`: one Laguerre step of iteration T where still active.
    #[inline(always)]
    fn step_lane<const T: usize, const FMA: bool>(&mut self, b: usize, l: usize) {
        let mut q = [0.0; M];
        let mut e = [0.0; M];
        for k in 0..M {
            q[k] = self.q[b][k][l];
            e[k] = self.e[b][k][l];
        }
        let x = self.x[b][T][l];
        let (next, done) = laguerre_step::<M, FMA>(&q, &e, x);
        let on = self.active[b][T][l] > 0.0;
        self.x[b][T][l] = if on { next } else { x };
        self.active[b][T][l] = if on && !done { 1.0 } else { 0.0 };
    }

    /// One Laguerre step of iteration T of every lane, if some lane is still active; returns
    /// whether one was.
    #[inline(always)]
    fn step<const T: usize, const FMA: bool, const SPLIT: bool>(&mut self) -> bool {
        let mut any = false;
        for b in 0..B {
            for l in 0..LANES {
                any |= self.active[b][T][l] > 0.0;
            }
        }
        if any {
            // Batch by batch in the loop body, written out (see `extremes`).
            each_lane!(SPLIT, |l| {
                self.step_lane::<T, FMA>(0, l);
                if B == 2 {
                    self.step_lane::<T, FMA>(1, l);
                }
            });
        }
        any
    }

    /// Laguerre steps until every lane's bracket is narrow enough (or [`MAX_ITERATIONS`]), then
    /// σ_max, σ_min and ∏σ into `out[b]`. Returns the steps run. The two iterations step
    /// separately: one whose lanes have all converged is left alone.
    #[inline(always)]
    fn finish<const FMA: bool, const SPLIT: bool>(&mut self, out: &mut [BatchIndices; B]) -> usize {
        let mut steps = 0;
        while steps < MAX_ITERATIONS {
            let g = self.step::<0, FMA, SPLIT>();
            let h = self.step::<1, FMA, SPLIT>();
            if !(g | h) {
                break;
            }
            steps += 1;
        }
        for b in 0..B {
            for l in 0..LANES {
                let up = self.up[b][l];
                let smax = non_negative(self.x[b][0][l]).sqrt();
                let smin2 = non_negative(self.x[b][1][l]);
                let prod = self.prod[b][l];
                // Singular, or σ_min² at the noise level: σ_min = ∏σ = 0 (NaN stays NaN).
                let zero = (prod == 0.0) | (smin2 <= self.noise[b][l]);
                let mut um = up;
                for _ in 1..M {
                    um *= up;
                }
                out[b].smax[l] = smax * up;
                out[b].smin[l] = select(zero, 0.0, smin2.sqrt() * up);
                out[b].product[l] = select(zero, 0.0, prod * um);
            }
        }
        steps
    }
}

/// The diagonal and superdiagonal of an upper bidiagonal M × M matrix (see [`bidiagonal`]).
type Bidiagonal<const M: usize> = ([f64; M], [f64; M]);

/// Householder bidiagonalisation of the L × M matrix A with columns `a` (L ≥ M): the
/// diagonal d and superdiagonal f (`f[k]` = B[k][k + 1], `f[M − 1]` = 0) of the upper
/// bidiagonal B = Uᵀ A V, U and V orthogonal (Golub–Kahan). One lane, branch-free.
#[inline(always)]
fn bidiagonal<const M: usize, const L: usize, const FMA: bool>(mut a: [[f64; L]; M]) -> Bidiagonal<M> {
    let mut d = [0.0; M];
    let mut f = [0.0; M];
    macro_rules! step {
        ($k:literal) => {
            if $k < M {
                bidiagonal_step::<M, L, $k, FMA>(&mut a, &mut d, &mut f);
            }
        };
    }
    each_column!(step);
    (d, f)
}

/// [`bidiagonal`] of two matrices, step by step in turn, so that their chains of dependent
/// operations overlap.
#[inline(always)]
fn bidiagonal_pair<const M: usize, const L: usize, const FMA: bool>(
    mut a0: [[f64; L]; M],
    mut a1: [[f64; L]; M],
) -> (Bidiagonal<M>, Bidiagonal<M>) {
    let (mut d0, mut f0, mut d1, mut f1) = ([0.0; M], [0.0; M], [0.0; M], [0.0; M]);
    macro_rules! step {
        ($k:literal) => {
            if $k < M {
                bidiagonal_step::<M, L, $k, FMA>(&mut a0, &mut d0, &mut f0);
                bidiagonal_step::<M, L, $k, FMA>(&mut a1, &mut d1, &mut f1);
            }
        };
    }
    each_column!(step);
    ((d0, f0), (d1, f1))
}

/// The reflector I − β v vᵀ that maps x to α e₁: α = −sign(x₀)‖x‖, v = x − α e₁ (only v₀
/// differs from x), β = 2 / vᵀv = 1 / (‖x‖(‖x‖ + |x₀|)) (0 for x = 0, the identity), from
/// x₀ and ‖x‖². Returns (α, v₀, β).
#[inline(always)]
fn reflector(x0: f64, norm2: f64) -> (f64, f64, f64) {
    let nx = norm2.sqrt();
    let alpha = -flip_sign(nx, x0);
    let den = nx * (nx + x0.abs());
    (alpha, x0 - alpha, if den > 0.0 { 1.0 / den } else { 0.0 })
}

/// Step K of [`bidiagonal`]: a reflector from the left maps column K's rows K.. to d_K e₁,
/// and one from the right maps row K's columns K + 1.. to f_K e₁; each is applied to the rest
/// of the matrix, A ← A − v (β vᵀA) and A ← A − (β A v) vᵀ. Where only one entry is left
/// (the last column of a square A, the last superdiagonal entry) it is B's entry as it is:
/// its sign does not matter, and a square root and a division are saved.
#[inline(always)]
fn bidiagonal_step<const M: usize, const L: usize, const K: usize, const FMA: bool>(
    a: &mut [[f64; L]; M],
    d: &mut [f64; M],
    f: &mut [f64; M],
) {
    if K + 1 == L {
        // K = M − 1 = L − 1: no column to the right either.
        d[K] = a[K][K];
        return;
    }
    let mut s2 = 0.0;
    for r in K..L {
        s2 = fma::<FMA>(a[K][r], a[K][r], s2);
    }
    let (alpha, v0, beta) = reflector(a[K][K], s2);
    a[K][K] = v0;
    for j in K + 1..M {
        let mut acc = 0.0;
        for r in K..L {
            acc = fma::<FMA>(a[K][r], a[j][r], acc);
        }
        let w = acc * beta;
        for r in K..L {
            a[j][r] = fma::<FMA>(-w, a[K][r], a[j][r]);
        }
    }
    d[K] = alpha;
    if K + 2 == M {
        f[K] = a[K + 1][K];
    } else if K + 2 < M {
        let mut s2 = 0.0;
        for j in K + 1..M {
            s2 = fma::<FMA>(a[j][K], a[j][K], s2);
        }
        let (alpha, v0, beta) = reflector(a[K + 1][K], s2);
        a[K + 1][K] = v0;
        for r in K + 1..L {
            let mut acc = 0.0;
            for j in K + 1..M {
                acc = fma::<FMA>(a[j][r], a[j][K], acc);
            }
            let w = acc * beta;
            for j in K + 1..M {
                a[j][r] = fma::<FMA>(-w, a[j][K], a[j][r]);
            }
        }
        f[K] = alpha;
    }
}

/// One Laguerre step for an extreme eigenvalue of BᵀB, B upper bidiagonal with squared
/// diagonal `q` and superdiagonal `e`, from a bound `x` outside the spectrum (above λ_max or
/// below λ_min): the next bound, and whether that eigenvalue is known to a relative
/// [`BRACKET_TOL`].
///
/// p(x) = det(BᵀB − xI) and its first two derivatives come from the differential form of the
/// LDLᵀ factorisation of BᵀB − xI (the stationary qd transform, dstqds: pivots
/// D_k = q_k + s_k, s_{k+1} = e_k s_k / D_k − x, s₀ = −x), multiplied through by the leading
/// minors P_k = D_0⋯D_k so that no step divides: P_k = q_k P_{k−1} + σ_k,
/// σ_{k+1} = e_k σ_k − x P_k (σ_k = s_k P_{k−1}), differentiated twice. Unlike the three-term
/// recurrence of BᵀB's entries it never subtracts the large entries from each other near a
/// tiny λ_min, so λ_min comes out to a relative accuracy set by the data (Dhillon–Parlett:
/// dstqds is mixed relatively stable), not to ε·λ_max.
///
/// With G = p'/p = Σ 1/(x − λ_i) and H = G² − p''/p = Σ 1/(x − λ_i)², for x outside the
/// spectrum and λ the nearest eigenvalue, |x − λ| ≥ n / |G ± √((n − 1)(nH − G²))| (the
/// Laguerre step, by Cauchy–Schwarz on the other n − 1 roots; it never passes λ and converges
/// to it cubically, linearly for a multiple one) and |x − λ| ≤ |G| / H (as H ≤ |G| / |x − λ|).
/// The step stops when that bracket is narrow.
#[inline(always)]
fn laguerre_step<const M: usize, const FMA: bool>(q: &[f64; M], e: &[f64; M], x: f64) -> (f64, bool) {
    let (p0, p1, p2) = characteristic::<M, FMA>(q, e, x);
    let n = M as f64;
    // h = p²H, and the Laguerre step n·p / (p' + sign(p')·√((n − 1)(n h − p'²))).
    let h = fma::<FMA>(p1, p1, -(p0 * p2));
    let disc = (n - 1.0) * fma::<FMA>(n, h, -(p1 * p1));
    let root = if disc > 0.0 { disc.sqrt() } else { 0.0 };
    let den = p1 + flip_sign(root, p1);
    let next = x - n * p0 / den;
    // At an exact root (p = 0, and p' = 0 for a zero matrix) the step is 0/0: stay; NaN data
    // stays NaN.
    let next = if next.is_finite() || p0.is_nan() { next } else { x };
    // Bracket width |G/H − step| = |p (p' den − n h)| / |h den|, relative to λ ≈ next.
    let width = (p0 * fma::<FMA>(p1, den, -(n * h))).abs();
    // NaN (a NaN lane) counts as done.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    let done = !(width > BRACKET_TOL * next.abs() * (h * den).abs());
    (next, done)
}

/// p(x) = det(BᵀB − xI), p'(x) and p''(x) for the upper bidiagonal B with squared diagonal
/// `q` and superdiagonal `e`, by the recurrence of [`laguerre_step`].
#[inline(always)]
fn characteristic<const M: usize, const FMA: bool>(q: &[f64; M], e: &[f64; M], x: f64) -> (f64, f64, f64) {
    // (P, P', P'') and (σ, σ', σ''), from P_{−1} = 1 and σ_0 = −x.
    let (mut p0, mut p1, mut p2) = (1.0, 0.0, 0.0);
    let (mut s0, mut s1, mut s2) = (-x, -1.0, 0.0);
    for k in 0..M {
        p0 = fma::<FMA>(q[k], p0, s0);
        p1 = fma::<FMA>(q[k], p1, s1);
        p2 = fma::<FMA>(q[k], p2, s2);
        // The P_k just computed enter last: each link of the chain P_{k−1} → σ_k → P_k is one
        // fused multiply–add.
        if k + 1 < M {
            s2 = fma::<FMA>(-x, p2, fma::<FMA>(e[k], s2, -(p1 + p1)));
            s1 = fma::<FMA>(-x, p1, fma::<FMA>(e[k], s1, -p0));
            s0 = fma::<FMA>(-x, p0, e[k] * s0);
        }
    }
    (p0, p1, p2)
}

#[cfg(test)]
mod batch_tests {
    use super::*;
    use crate::kinematics::{Chain, Data, Pose};
    use crate::model::preset;
    use crate::Model;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    type Path = fn(&JacobianBatch, f64, &mut [Lanes; 6]) -> (usize, usize);

    /// An indices route's output as rows: σ_max, σ_min, ∏σ.
    fn rows(o: &mut [Lanes; 6], run: impl FnOnce(&mut [BatchIndices; 1]) -> (usize, usize)) -> (usize, usize) {
        let mut x = [BatchIndices::default()];
        let r = run(&mut x);
        (o[0], o[1], o[2]) = (x[0].smax, x[0].smin, x[0].product);
        r
    }

    /// The public entry points and every compiled copy of the kernel this CPU can run: each
    /// one's full output (every singular value) and its indices output (σ_max, σ_min, ∏σ).
    fn paths() -> Vec<(&'static str, Path, Path)> {
        let mut p: Vec<(&'static str, Path, Path)> = vec![
            ("public", batch_singular_values_sweeps, |j, i, o| {
                rows(o, |x| {
                    batch_singular_value_indices(j, i, &mut x[0]);
                    (j.dof.min(6), 0)
                })
            }),
            ("portable", portable::full, |j, i, o| rows(o, |x| portable::indices::<1>(std::array::from_ref(j), i, x))),
        ];
        #[cfg(all(target_arch = "x86_64", not(all(target_feature = "avx2", target_feature = "fma"))))]
        if avx2_fma::available() {
            p.push((
                "avx2_fma",
                |j, i, o| unsafe { avx2_fma::full(j, i, o) },
                |j, i, o| rows(o, |x| unsafe { avx2_fma::indices::<1>(std::array::from_ref(j), i, x) }),
            ));
        }
        #[cfg(all(target_arch = "x86_64", feature = "avx512"))]
        if avx512::available() {
            p.push((
                "avx512",
                |j, i, o| unsafe { avx512::full(j, i, o) },
                |j, i, o| rows(o, |x| unsafe { avx512::indices::<1>(std::array::from_ref(j), i, x) }),
            ));
        }
        p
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
        let (m, sweeps) = path(&pack(mats), inv_length, &mut sv);
        (sv, m, sweeps)
    }

    fn rel(a: f64, b: f64) -> f64 {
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
                for (what, (bmax, bmin, bprod)) in
                    [("full", (sv[0][l], sv[m - 1][l], bprod)), ("indices", (ind[0][l], ind[1][l], ind[2][l]))]
                {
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
                ("ssrms-5m, joint 3 locked", arm.locked_at(3, 0.4).unwrap()),
                ("ssrms-5m, joints 2, 6 locked", arm.locked_at(2, 1.0).unwrap().locked_at(6, -0.5).unwrap()),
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
        mats.extend(arm_jacobians(&arm.locked_at(3, -0.7).unwrap(), LANES * 300, &mut rng));
        for d in [3, 5, 6, 7] {
            mats.extend((0..LANES * 100).map(|_| random_matrix(d, 0, &mut rng)));
        }
        let (mut compared, mut worst) = (0, 0.0f64);
        for chunk in mats.chunk_by(|a, b| a.ncols() == b.ncols()).flat_map(|c| c.chunks(LANES)) {
            let (sv, m, _) = run(batch_singular_values_sweeps, chunk, 1.0 / 10.6);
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

    #[test]
    fn rotation_is_orthogonal_and_nearly_annihilating() {
        // One rotation of [[g_pp, g_pq], [g_pq, g_qq]] over tan 2θ = x from 10⁻⁶ to 10⁶ (both
        // signs, both orders of the diagonal): trace and determinant are kept to rounding (an
        // orthogonal similarity), and the residual g_pq' of the approximate angle is below
        // 8 % of g_pq, and below 0.1·x²·g_pq for small x (so convergence stays quadratic).
        let mut worst = (0.0f64, 0.0f64);
        for i in 0..=240 {
            let x = 10f64.powf(-6.0 + 0.05 * i as f64);
            for (sign, swap) in [(1.0, false), (-1.0, false), (1.0, true), (-1.0, true)] {
                let (lo, hi) = (0.3, 0.3 + 1.0 / x);
                let (app, aqq) = if swap { (hi, lo) } else { (lo, hi) };
                let a = sign * 0.5;
                let mut g = [[app, a], [0.0, aqq]];
                let mut unchecked = g;
                rotate::<2, 0, 1, true, true>(&mut g, 0.0);
                // The first sweeps' rotation (no stopping test) is the same rotation.
                rotate::<2, 0, 1, true, false>(&mut unchecked, 0.0);
                for (u, c) in unchecked.as_flattened().iter().zip(g.as_flattened()) {
                    assert!((u - c).abs() <= 1e-15 * trace_of(&g), "x = {x}: unchecked {u} vs {c}");
                }
                let trace = app + aqq;
                let det = app * aqq - a * a;
                let ndet = g[0][0] * g[1][1] - g[0][1] * g[0][1];
                assert!(rel(g[0][0] + g[1][1], trace) <= 4.0 * f64::EPSILON, "x = {x}: trace");
                assert!((ndet - det).abs() <= 16.0 * f64::EPSILON * trace * trace, "x = {x}: det {ndet} vs {det}");
                let resid = (g[0][1] / a).abs();
                assert!(resid <= 0.08, "x = {x}: residual {resid}");
                assert!(x > 0.1 || resid <= 0.1 * x * x, "x = {x}: residual {resid}");
                worst = (worst.0.max(resid), worst.1.max(if x <= 0.1 { resid / (x * x) } else { 0.0 }));
            }
        }
        eprintln!("rotation residual |g_pq'/g_pq| ≤ {:.3}, ≤ {:.3}·x² for x ≤ 0.1", worst.0, worst.1);
        // A diagonal pair with equal entries (0/0 for the angle): the identity, and no NaN.
        for v in [0.0, 1e-30, 1.0, 3.5] {
            let mut g = [[v, 0.0], [0.0, v]];
            rotate::<2, 0, 1, true, false>(&mut g, 0.0);
            assert_eq!(g, [[v, 0.0], [0.0, v]]);
        }
    }

    #[test]
    fn stopping_test_bounds_the_eigenvalue_error() {
        // A 2 × 2 pair that passes the stopping test has eigenvalues within a relative τ of
        // its diagonal entries (closed form: λ = g_pp − g_pq² / (h + √(h² + g_pq²)) with
        // h = (g_qq − g_pp) / 2 > 0, written without cancellation). Off-diagonal entries just
        // below the test's boundary, gaps from 10⁻¹⁴ to 10⁶ of the diagonal.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let (mut worst, mut second_order_passes) = (0.0f64, 0);
        for _ in 0..200_000 {
            let app = 10f64.powf(rng.gen_range(-6.0..2.0));
            let aqq = app * (1.0 + 10f64.powf(rng.gen_range(-14.0..6.0)));
            // Larger than either branch alone allows, then halved until the pair passes.
            let mut a = aqq.sqrt() * app.sqrt() * rng.gen_range(0.5..1.0);
            while needs_rotation(app, aqq, a, 0.0) {
                a *= 0.5;
            }
            second_order_passes += usize::from(a * a > STOP_RHO * STOP_RHO * app * aqq);
            let h = 0.5 * (aqq - app);
            let shift = a * a / (h + (h * h + a * a).sqrt());
            let err = (shift / app).max(shift / aqq);
            assert!(err <= STOP_RHO * (1.0 + 2.0 * GAP_RATIO), "g = [{app}, {a}; {a}, {aqq}]: relative shift {err}");
            worst = worst.max(err);
            assert!(!needs_rotation(app, aqq, 0.0, 0.0), "a diagonal pair is never rotated");
        }
        eprintln!("stopping test: relative eigenvalue shift ≤ {worst:.2e} (τ = {STOP_RHO:e}); {second_order_passes} passes by the second-order branch");
        assert!(second_order_passes > 10_000);
    }

    fn trace_of(g: &[[f64; 2]; 2]) -> f64 {
        g[0][0].abs() + g[1][1].abs()
    }

    /// U Σ Vᵀ, 6 × d, with singular values `sig` and random orthogonal U then V.
    fn with_singular_values(sig: &[f64], d: usize, rng: &mut impl Rng) -> DMatrix<f64> {
        let s = DMatrix::from_fn(6, d, |r, c| if r == c { sig[r] } else { 0.0 });
        random_orthogonal(6, rng) * s * random_orthogonal(d, rng).transpose()
    }

    /// The upper bidiagonal matrix with diagonal `d` and superdiagonal `f` (`f[k]` = B[k][k + 1]).
    fn upper_bidiagonal(d: &[f64], f: &[f64]) -> DMatrix<f64> {
        let m = d.len();
        DMatrix::from_fn(m, m, |r, c| {
            if r == c {
                d[r]
            } else if c == r + 1 {
                f[r]
            } else {
                0.0
            }
        })
    }

    /// B from `bidiagonal` has A's singular values (nalgebra's SVD of both), for tall and
    /// square A.
    #[test]
    fn bidiagonal_keeps_the_singular_values() {
        fn check<const M: usize, const L: usize>(rng: &mut ChaCha8Rng) -> f64 {
            let mut worst = 0.0f64;
            for _ in 0..200 {
                let a: [[f64; L]; M] = std::array::from_fn(|_| std::array::from_fn(|_| rng.gen_range(-1.0..1.0)));
                let (d, f) = bidiagonal::<M, L, true>(a);
                assert_eq!(f[M - 1], 0.0);
                let am = DMatrix::from_fn(L, M, |r, c| a[c][r]);
                let bm = upper_bidiagonal(&d, &f);
                let (sa, sb) = (am.singular_values(), bm.singular_values());
                let (mut sa, mut sb): (Vec<f64>, Vec<f64>) = (sa.iter().copied().collect(), sb.iter().copied().collect());
                sa.sort_by(f64::total_cmp);
                sb.sort_by(f64::total_cmp);
                for (x, y) in sa.iter().zip(&sb) {
                    worst = worst.max((x - y).abs() / sa[M - 1]);
                }
            }
            worst
        }
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        for (shape, worst) in [("7 × 6", check::<6, 7>(&mut rng)), ("6 × 6", check::<6, 6>(&mut rng)), ("6 × 3", check::<3, 6>(&mut rng))]
        {
            eprintln!("bidiagonal {shape}: σ within {worst:.1e} of σ_max");
            assert!(worst < 1e-14, "{shape}: {worst}");
        }
    }

    /// The recurrence of `laguerre_step` is p(x) = det(BᵀB − xI) = ∏(λᵢ − x) and its first two
    /// derivatives, p' = p S₁ and p'' = p (S₁² − S₂) with S_k = Σ (x − λᵢ)^−k, from the
    /// eigenvalues λᵢ by nalgebra, at points below, inside and above the spectrum.
    #[test]
    fn characteristic_polynomial_of_the_bidiagonal() {
        const M: usize = 6;
        let mut rng = ChaCha8Rng::seed_from_u64(29);
        let mut checked = 0;
        for _ in 0..300 {
            let d: [f64; M] = std::array::from_fn(|_| rng.gen_range(0.1..1.5));
            let f: [f64; M] = std::array::from_fn(|k| if k + 1 < M { rng.gen_range(-1.0..1.0) } else { 0.0 });
            let bm = upper_bidiagonal(&d, &f);
            let lambda = (bm.transpose() * &bm).symmetric_eigenvalues();
            let (q, e) = (d.map(|x| x * x), f.map(|x| x * x));
            for x in [-0.5, rng.gen_range(0.0..4.0), 9.0] {
                if lambda.iter().any(|l| (l - x).abs() < 1e-2) {
                    continue;
                }
                let p: f64 = lambda.iter().map(|l| l - x).product();
                let s1: f64 = lambda.iter().map(|l| 1.0 / (x - l)).sum();
                let s2: f64 = lambda.iter().map(|l| (x - l).powi(-2)).sum();
                let (dp, ddp) = (p * s1, p * (s1 * s1 - s2));
                let got = characteristic::<M, false>(&q, &e, x);
                let scale = p.abs().max(dp.abs()).max(ddp.abs());
                for (what, g, want) in [("p", got.0, p), ("p'", got.1, dp), ("p''", got.2, ddp)] {
                    assert!((g - want).abs() <= 1e-11 * scale, "{what}({x}) = {g} vs {want}");
                }
                checked += 1;
            }
        }
        assert!(checked > 600);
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
                        for (what, (bmax, bmin), tol) in [("indices", (x[0][l], x[1][l]), 1e-13), ("full", (sv[0][l], sv[m - 1][l]), 1e-9)]
                        {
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
        // (public entry points, the portable and AVX2 copies), whatever the other batch holds.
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
            let mut pair = [BatchIndices::default(); 2];
            batch_singular_value_indices_pair(&batches, 0.4, &mut pair);
            let mut portable_pair = [BatchIndices::default(); 2];
            portable::indices::<2>(&batches, 0.4, &mut portable_pair);
            let bits = |x: &BatchIndices| [x.smax, x.smin, x.product].map(|v| v.map(f64::to_bits));
            // The AVX2 copy (two interleaved halves of the lanes, as `portable`) against itself.
            #[cfg(all(target_arch = "x86_64", not(all(target_feature = "avx2", target_feature = "fma"))))]
            if avx2_fma::available() {
                let (mut two, mut one) = ([BatchIndices::default(); 2], [BatchIndices::default()]);
                // SAFETY: the CPU has the copy's features.
                unsafe { avx2_fma::indices::<2>(&batches, 0.4, &mut two) };
                for b in 0..2 {
                    unsafe { avx2_fma::indices::<1>(std::array::from_ref(&batches[b]), 0.4, &mut one) };
                    assert_eq!(bits(&two[b]), bits(&one[0]), "avx2_fma: trial {trial}, batch {b}");
                }
            }
            for b in 0..2 {
                let mut single = BatchIndices::default();
                batch_singular_value_indices(&batches[b], 0.4, &mut single);
                assert_eq!(bits(&pair[b]), bits(&single), "trial {trial}, batch {b}");
                let mut portable_single = [BatchIndices::default()];
                portable::indices::<1>(std::array::from_ref(&batches[b]), 0.4, &mut portable_single);
                assert_eq!(bits(&portable_pair[b]), bits(&portable_single[0]), "portable: trial {trial}, batch {b}");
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
        for q in [[0.0; 7], [0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.5, -0.4, 0.0, 0.0, 0.2, 0.1], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]]
        {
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
}
