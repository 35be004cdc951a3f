//! The lane-batched kernel: its types and entry points, its two routes
//! ([`extremes`](super::extremes), [`jacobi`](super::jacobi)) as [`Kernel`]s that `simd` runs
//! from the copy compiled for the CPU, and the lane helpers both routes share.

use super::extremes::extremes;
use super::jacobi::jacobi;
use crate::simd::{self, Kernel, Lanes, LANES};

/// Jacobian columns of [`LANES`] configurations in structure-of-arrays layout:
/// `cols[j][row][lane]` is row `row` (linear rows 0–2 first, as in
/// [`crate::kinematics::Data::jac`]) of column `j` of the Jacobian of configuration `lane`.
/// Columns `dof..7` are ignored. All lanes share `dof`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct JacobianBatch {
    /// `cols[j][row][lane]`.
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
    simd::dispatch(Indices::<1> { jac: std::array::from_ref(jac), inv_length, out: std::array::from_mut(out) });
}

/// [`batch_singular_value_indices`] of two batches with the same D_f at once, with the same
/// results: the method is a chain of dependent steps, and two batches' chains interleave.
#[inline]
pub fn batch_singular_value_indices_pair(jac: &[JacobianBatch; 2], inv_length: f64, out: &mut [BatchIndices; 2]) {
    simd::dispatch(Indices::<2> { jac, inv_length, out });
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
///
/// [`MAX_SWEEPS`]: super::MAX_SWEEPS
/// [`gram_singular_values`]: super::gram_singular_values
#[inline]
pub fn batch_singular_values(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> usize {
    batch_singular_values_sweeps(jac, inv_length, out).0
}

/// [`batch_singular_values`], also returning the number of Jacobi sweeps run (the largest
/// over the lanes): `(min(6, D_f), sweeps)`.
pub fn batch_singular_values_sweeps(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> (usize, usize) {
    simd::dispatch(Full { jac, inv_length, out })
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

/// Every singular value, descending (the Jacobi route, [`jacobi`]), as each compiled copy
/// runs it (a [`Kernel`], given the copy's `FMA` and `SPLIT`). Returns (min(6, D_f), sweeps).
pub(super) struct Full<'a> {
    pub(super) jac: &'a JacobianBatch,
    pub(super) inv_length: f64,
    pub(super) out: &'a mut [Lanes; 6],
}

impl Kernel for Full<'_> {
    type Output = (usize, usize);

    #[inline(always)]
    fn run<const FMA: bool, const SPLIT: bool>(self) -> (usize, usize) {
        let Full { jac, inv_length, out } = self;
        macro_rules! run {
            ($m:literal, $l:literal) => {
                jacobi::<$m, $l, FMA, SPLIT>(jac, inv_length, out)
            };
        }
        by_dof!(jac.dof, run)
    }
}

/// σ_max, σ_min and ∏σ of `B` batches of the same D_f (the route of [`extremes`]), as
/// [`Full`]. Returns (min(6, D_f), Laguerre steps).
pub(super) struct Indices<'a, const B: usize> {
    pub(super) jac: &'a [JacobianBatch; B],
    pub(super) inv_length: f64,
    pub(super) out: &'a mut [BatchIndices; B],
}

impl<const B: usize> Kernel for Indices<'_, B> {
    type Output = (usize, usize);

    #[inline(always)]
    fn run<const FMA: bool, const SPLIT: bool>(self) -> (usize, usize) {
        let Indices { jac, inv_length, out } = self;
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
}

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
pub(super) fn fma<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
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
pub(super) use each_column;

/// `$body` for every lane `$l`, in the order `SPLIT` asks for (see `simd::Kernel`).
macro_rules! each_lane {
    ($split:expr, |$l:ident| $body:block) => {
        if $split {
            for l in 0..$crate::simd::LANES / 2 {
                {
                    let $l = l;
                    $body
                }
                {
                    let $l = l + $crate::simd::LANES / 2;
                    $body
                }
            }
        } else {
            for $l in 0..$crate::simd::LANES {
                $body
            }
        }
    };
}
pub(super) use each_lane;

/// Lane `l`'s matrix A, L × M with σ(A) = σ(J) and L ≥ M: J with its linear rows scaled, as
/// columns (L = 6, D_f = M ≤ 6), or Jᵀ as columns (L = 7 = D_f, M = 6).
#[inline(always)]
pub(super) fn load<const M: usize, const L: usize>(jac: &JacobianBatch, inv_length: f64, l: usize) -> [[f64; L]; M] {
    let mut a = [[0.0; L]; M];
    for x in 0..M {
        for y in 0..L {
            a[x][y] = if L == 7 { jac.cols[y][x][l] * row_scale(x, inv_length) } else { jac.cols[x][y][l] * row_scale(y, inv_length) };
        }
    }
    a
}

/// `x`, or 0 for negative rounding noise; NaN stays NaN.
#[inline(always)]
pub(super) fn non_negative(x: f64) -> f64 {
    if x > 0.0 || x.is_nan() {
        x
    } else {
        0.0
    }
}

/// j with 4^−j·x in [1, 4): x = 2^e·(1 + f), j = ⌊e / 2⌋ (0 for a zero, subnormal or
/// non-finite x). Scaling by powers of two is exact.
#[inline(always)]
pub(super) fn half_exponent(x: f64) -> i64 {
    let e = ((x.to_bits() >> 52) & 0x7ff) as i64 - 1023;
    if (f64::MIN_POSITIVE..=f64::MAX).contains(&x) {
        e >> 1
    } else {
        0
    }
}

/// 2^k for −1022 ≤ k ≤ 1023.
#[inline(always)]
pub(super) fn pow2(k: i64) -> f64 {
    f64::from_bits(((1023 + k) as u64) << 52)
}

/// Eigenvalues of an M × M Gram matrix of trace `trace` at or below (M·ε)²·trace are
/// rounding noise (a rank-deficient matrix): they count as 0.
#[inline(always)]
pub(super) fn noise_level<const M: usize>(trace: f64) -> f64 {
    let eps = M as f64 * f64::EPSILON;
    eps * eps * trace
}

/// `x` with its sign flipped where `s` is negative (bitwise, so −0 counts as negative).
#[inline(always)]
pub(super) fn flip_sign(x: f64, s: f64) -> f64 {
    f64::from_bits(x.to_bits() ^ (s.to_bits() & (1 << 63)))
}
