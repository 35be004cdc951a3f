//! Local kinematic indices of one configuration (paper eqs. 1–5, SPEC §1).
//!
//! `s` is the smallest of the min(6, D_f) singular values of the Jacobian, `k = σ₁ / s`
//! (infinite at a singularity), `D = 1 / k` and `w` the product of the singular values
//! (Yoshikawa's manipulability, `sqrt(det(J Jᵀ))` for D_f ≥ 6).
//!
//! Two implementations: [`local_indices`] uses nalgebra's SVD (the reference), and
//! [`gram_singular_values`] computes the same values as square roots of the eigenvalues of
//! the smaller Gram matrix (`JᵀJ` for D_f ≤ 6, `JJᵀ` otherwise) with a cyclic Jacobi method
//! on the stack, for hot loops. The Gram route loses relative accuracy in σ_min of about
//! `ε·k²`; the tests bound it against the SVD.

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

/// Relative threshold under which the smallest singular value counts as zero.
pub const SINGULAR_TOLERANCE: f64 = 1e-12;

impl LocalIndices {
    /// Indices from singular values in descending order.
    pub fn from_singular_values(sv: Vec<f64>) -> Self {
        let max = sv.first().copied().unwrap_or(0.0);
        let min = sv.last().copied().unwrap_or(0.0);
        let singular = !(min > SINGULAR_TOLERANCE * max);
        let condition_number = if singular { None } else { Some(max / min) };
        LocalIndices {
            manipulability: sv.iter().product(),
            dexterity: if singular { 0.0 } else { min / max },
            condition_number,
            min_singular_value: if singular && min < 0.0 { 0.0 } else { min },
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
/// Every lane is computed as if alone: its result is bit-identical whatever the other lanes
/// hold. See [`batch_singular_values`] for the method and its accuracy.
#[inline]
pub fn batch_singular_value_indices(jac: &JacobianBatch, inv_length: f64, out: &mut BatchIndices) {
    let mut sv = [[0.0; LANES]; 6];
    let m = batch_singular_values(jac, inv_length, &mut sv);
    out.smax = sv[0];
    out.smin = sv[m - 1];
    out.product = sv[0];
    for s in &sv[1..m] {
        for l in 0..LANES {
            out.product[l] *= s[l];
        }
    }
}

/// The min(6, D_f) singular values of each lane's Jacobian (linear rows scaled by
/// `inv_length`), descending: `out[i][lane]` is σ_{i+1}. Returns min(6, D_f).
///
/// Method, branch-free across lanes: A = J (D_f ≤ 6) or Jᵀ (D_f = 7), with m = min(6, D_f)
/// columns; Householder QR with column pivoting, A P = Q R; the Gram matrix G = R Rᵀ (m × m,
/// scaled by a power of two); cyclic two-sided Jacobi on G in a round-robin order, rotating
/// a pair while |g_pq| > 10⁻¹¹·√(g_pp g_qq); σ_i = √λ_i.
///
/// Accuracy: the pivoting grades the rows of R, so G = D H D with H well conditioned, and
/// Jacobi with a relative stopping test then finds every eigenvalue to a relative accuracy
/// of order ε·κ(H) (Demmel–Veselić), not ε·κ(J)² as the plain Gram route of
/// [`gram_singular_values`]: σ_min comes out about as accurately as from an SVD (relative
/// error ≲ ε·σ_max/σ_min; the tests see ≤ 2·10⁻¹⁰ against nalgebra's SVD at condition
/// numbers up to 10⁶). The rotation angles come from a rational approximation (no square
/// root; one division), exact to third order for small angles, so convergence stays
/// quadratic; the rotations themselves are orthogonal to rounding.
///
/// Each lane's matrices are worked on as scalar code in a `for lane in 0..LANES` loop that
/// LLVM vectorises (see the note above [`each_pair`]). On x86-64 builds without AVX2 and FMA
/// enabled at compile time, a copy compiled for AVX2 + FMA is chosen at run time when the CPU
/// has them; results then differ from the portable copy in the last bits (fused
/// multiply–adds), but are the same for every lane and call on one machine.
#[inline]
pub fn batch_singular_values(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> usize {
    batch_singular_values_sweeps(jac, inv_length, out).0
}

/// [`batch_singular_values`], also returning the number of Jacobi sweeps run (the largest
/// over the lanes): `(min(6, D_f), sweeps)`.
pub fn batch_singular_values_sweeps(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> (usize, usize) {
    #[cfg(all(target_arch = "x86_64", not(all(target_feature = "avx2", target_feature = "fma"))))]
    {
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has the features `avx2_fma::dispatch` is compiled for.
            return unsafe { avx2_fma::dispatch(jac, inv_length, out) };
        }
    }
    dispatch::<{ cfg!(target_feature = "fma") }>(jac, inv_length, out)
}

#[cfg(all(target_arch = "x86_64", not(all(target_feature = "avx2", target_feature = "fma"))))]
mod avx2_fma {
    use super::{kernel_cols, kernel_rows, JacobianBatch, Lanes};

    macro_rules! kernels {
        ($($name:ident: $body:expr;)*) => {
            $(
                #[target_feature(enable = "avx2,fma")]
                #[inline(never)]
                unsafe fn $name(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> usize {
                    $body(jac, inv_length, out)
                }
            )*
        };
    }
    kernels! {
        cols1: kernel_cols::<1, true>;
        cols2: kernel_cols::<2, true>;
        cols3: kernel_cols::<3, true>;
        cols4: kernel_cols::<4, true>;
        cols5: kernel_cols::<5, true>;
        cols6: kernel_cols::<6, true>;
        rows: kernel_rows::<true>;
    }

    /// [`super::dispatch`] compiled for AVX2 + FMA. Safety: the CPU must have both.
    pub(super) unsafe fn dispatch(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> (usize, usize) {
        match jac.dof {
            1 => (1, cols1(jac, inv_length, out)),
            2 => (2, cols2(jac, inv_length, out)),
            3 => (3, cols3(jac, inv_length, out)),
            4 => (4, cols4(jac, inv_length, out)),
            5 => (5, cols5(jac, inv_length, out)),
            6 => (6, cols6(jac, inv_length, out)),
            7 => (6, rows(jac, inv_length, out)),
            d => panic!("JacobianBatch: dof {d} not in 1..=7"),
        }
    }
}

fn dispatch<const FMA: bool>(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> (usize, usize) {
    #[inline(never)]
    fn cols<const M: usize, const FMA: bool>(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> usize {
        kernel_cols::<M, FMA>(jac, inv_length, out)
    }
    #[inline(never)]
    fn rows<const FMA: bool>(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> usize {
        kernel_rows::<FMA>(jac, inv_length, out)
    }
    match jac.dof {
        1 => (1, cols::<1, FMA>(jac, inv_length, out)),
        2 => (2, cols::<2, FMA>(jac, inv_length, out)),
        3 => (3, cols::<3, FMA>(jac, inv_length, out)),
        4 => (4, cols::<4, FMA>(jac, inv_length, out)),
        5 => (5, cols::<5, FMA>(jac, inv_length, out)),
        6 => (6, cols::<6, FMA>(jac, inv_length, out)),
        7 => (6, rows::<FMA>(jac, inv_length, out)),
        d => panic!("JacobianBatch: dof {d} not in 1..=7"),
    }
}

// How the kernel vectorises: every step is written as scalar code for one lane on local
// arrays, with all loops over matrix indices fully unrolled (constant bounds, or spelled out
// by `each_pair!`) and every data-dependent choice a select, and is called in a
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

/// Expands `$m!(P, Q)` for every pair 0 ≤ P < Q < 6, in row order.
macro_rules! each_pair {
    ($m:ident) => {
        $m!(0, 1);
        $m!(0, 2);
        $m!(0, 3);
        $m!(0, 4);
        $m!(0, 5);
        $m!(1, 2);
        $m!(1, 3);
        $m!(1, 4);
        $m!(1, 5);
        $m!(2, 3);
        $m!(2, 4);
        $m!(2, 5);
        $m!(3, 4);
        $m!(3, 5);
        $m!(4, 5);
    };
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

/// D_f ≤ 6: A = J, 6 × M.
#[inline(always)]
fn kernel_cols<const M: usize, const FMA: bool>(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> usize {
    let mut st = State::<M>::new();
    let load = |l: usize| {
        let mut a = [[0.0; 6]; M];
        for j in 0..M {
            for r in 0..6 {
                a[j][r] = jac.cols[j][r][l] * row_scale(r, inv_length);
            }
        }
        a
    };
    for l in 0..LANES / 2 {
        st.start_lane::<6, FMA>(l, load(l));
        st.start_lane::<6, FMA>(l + LANES / 2, load(l + LANES / 2));
    }
    st.finish::<FMA>(out)
}

/// D_f = 7: A = Jᵀ, 7 × 6 (σ(J) = σ(Jᵀ)).
#[inline(always)]
fn kernel_rows<const FMA: bool>(jac: &JacobianBatch, inv_length: f64, out: &mut [Lanes; 6]) -> usize {
    let mut st = State::<6>::new();
    let load = |l: usize| {
        let mut a = [[0.0; 7]; 6];
        for r in 0..6 {
            let s = row_scale(r, inv_length);
            for j in 0..7 {
                a[r][j] = jac.cols[j][r][l] * s;
            }
        }
        a
    };
    for l in 0..LANES / 2 {
        st.start_lane::<7, FMA>(l, load(l));
        st.start_lane::<7, FMA>(l + LANES / 2, load(l + LANES / 2));
    }
    st.finish::<FMA>(out)
}

/// Relative off-diagonal level |g_pq| / √(g_pp g_qq) above which a pair is rotated; a lane
/// has converged when no pair is above it. Then G = D (I + E) D with ‖E‖₂ ≤ (m − 1)·τ, so
/// every eigenvalue is within a relative (m − 1)·τ of its diagonal entry (Demmel–Veselić):
/// 5·10⁻¹¹ for m = 6, half that for σ. Convergence is quadratic, so the sweep that brings a
/// lane below τ usually brings it to ε anyway; stopping at τ rather than ε saves the sweep
/// that would only confirm it.
const STOP_RHO: f64 = 1e-11;

/// Sweeps that (nearly) every lane needs, run before the first convergence check.
const fn first_sweeps(m: usize) -> usize {
    match m {
        0 | 1 => 0,
        2 => 1,
        3 => 2,
        _ => 4,
    }
}

/// The lanes' Gram matrices during the Jacobi iteration.
struct State<const M: usize> {
    /// Upper triangles, scaled by 4^−j (see `unscale`).
    g: [[Lanes; M]; M],
    /// Per lane: 2^j, so that σ = 2^j √λ(g).
    unscale: Lanes,
    /// Per lane: some pair still fails the stopping test.
    open: [bool; LANES],
}

impl<const M: usize> State<M> {
    #[inline(always)]
    fn new() -> Self {
        State { g: [[[0.0; LANES]; M]; M], unscale: [1.0; LANES], open: [false; LANES] }
    }

    /// Lane `l`: the Gram matrix of the L × M matrix with columns `a` (see
    /// [`gram_of_pivoted_r`]), scaled by a power of 4 to a trace in [1, 4), the sweeps every
    /// lane needs and the first convergence check.
    #[inline(always)]
    fn start_lane<const L: usize, const FMA: bool>(&mut self, l: usize, a: [[f64; L]; M]) {
        let mut g = gram_of_pivoted_r::<M, L, FMA>(a);
        let mut trace = 0.0;
        for i in 0..M {
            trace += g[i][i];
        }
        // trace = 2^e·(1 + f): scale by 4^−j with j = ⌊e / 2⌋ (exactly; none for a zero or
        // subnormal trace). The rational rotation formula takes 6th powers of the entries,
        // which must neither overflow nor underflow.
        let e = ((trace.to_bits() >> 52) & 0x7ff) as i64 - 1023;
        let j = if trace >= f64::MIN_POSITIVE { e >> 1 } else { 0 };
        let down = f64::from_bits(((1023 - 2 * j) as u64) << 52);
        for i in 0..M {
            for k in i..M {
                g[i][k] *= down;
            }
        }
        self.unscale[l] = f64::from_bits(((1023 + j) as u64) << 52);
        // Diagonal entries below (m·ε)²·trace are rounding noise (a rank-deficient matrix).
        let eps = M as f64 * f64::EPSILON;
        let noise = eps * eps * (trace * down);
        // Written out: a loop here would stop the lane loop from vectorising.
        if first_sweeps(M) > 0 {
            sweep::<M, FMA>(&mut g, noise);
        }
        if first_sweeps(M) > 1 {
            sweep::<M, FMA>(&mut g, noise);
        }
        if first_sweeps(M) > 2 {
            sweep::<M, FMA>(&mut g, noise);
        }
        if first_sweeps(M) > 3 {
            sweep::<M, FMA>(&mut g, noise);
        }
        self.open[l] = !converged::<M>(&g, noise);
        store_lane(&mut self.g, l, &g);
    }

    /// One more sweep and convergence check of lane `l`.
    #[inline(always)]
    fn sweep_lane<const FMA: bool>(&mut self, l: usize) {
        let mut g = load_lane(&self.g, l);
        let mut trace = 0.0;
        for i in 0..M {
            trace += g[i][i];
        }
        let eps = M as f64 * f64::EPSILON;
        let noise = eps * eps * trace;
        sweep::<M, FMA>(&mut g, noise);
        self.open[l] = !converged::<M>(&g, noise);
        store_lane(&mut self.g, l, &g);
    }

    /// Sweeps until every lane has converged (or [`MAX_SWEEPS`]), then the singular values,
    /// descending, into `out`. Returns the sweeps run.
    #[inline(always)]
    fn finish<const FMA: bool>(&mut self, out: &mut [Lanes; 6]) -> usize {
        let mut sweeps = first_sweeps(M);
        while self.open.iter().any(|&o| o) && sweeps < MAX_SWEEPS {
            sweeps += 1;
            for l in 0..LANES / 2 {
                self.sweep_lane::<FMA>(l);
                self.sweep_lane::<FMA>(l + LANES / 2);
            }
        }
        for l in 0..LANES {
            let mut sv = [0.0; 6];
            for i in 0..M {
                let x = self.g[i][i][l];
                sv[i] = if x > 0.0 { x.sqrt() * self.unscale[l] } else { 0.0 };
            }
            sort_descending::<M>(&mut sv);
            for i in 0..M {
                out[i][l] = sv[i];
            }
        }
        sweeps
    }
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

/// G = R Rᵀ (upper triangle) of A P = Q R for the L × M matrix A with columns `a` (L ≥ M),
/// by Householder QR with column pivoting. One lane, branch-free.
#[inline(always)]
fn gram_of_pivoted_r<const M: usize, const L: usize, const FMA: bool>(mut a: [[f64; L]; M]) -> [[f64; M]; M] {
    // Squared norms of the columns' remaining parts (rows k..L), downdated after each step;
    // they only steer the pivoting.
    let mut rem = [0.0; M];
    for j in 0..M {
        for r in 0..L {
            rem[j] = fma::<FMA>(a[j][r], a[j][r], rem[j]);
        }
    }
    macro_rules! step {
        ($k:literal) => {
            if $k < M {
                householder_step::<M, L, $k, FMA>(&mut a, &mut rem);
            }
        };
    }
    step!(0);
    step!(1);
    step!(2);
    step!(3);
    step!(4);
    step!(5);
    // R[i][c] = a[c][i] for c ≥ i; g[i][j] = Σ_{c ≥ j} R[i][c] R[j][c].
    let mut g = [[0.0; M]; M];
    for i in 0..M {
        for j in i..M {
            let mut acc = 0.0;
            for c in j..M {
                acc = fma::<FMA>(a[c][i], a[c][j], acc);
            }
            g[i][j] = acc;
        }
    }
    g
}

/// Step K of the pivoted Householder QR: bring the column of largest remaining norm to K (a
/// tournament of selects), reflect x = a[K][K..L] onto α e₁ with α = −sign(x₀)‖x‖ (H = I − τ v
/// vᵀ, v = x − α e₁, τ = 1 / (‖x‖ (‖x‖ + |x₀|)), the identity for x = 0) and apply H to the
/// columns after K. Leaves R[K][j] in a[j][K].
#[inline(always)]
fn householder_step<const M: usize, const L: usize, const K: usize, const FMA: bool>(a: &mut [[f64; L]; M], rem: &mut [f64; M]) {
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
    }
    let mut norm2 = 0.0;
    for r in K..L {
        norm2 = fma::<FMA>(a[K][r], a[K][r], norm2);
    }
    let nrm = norm2.sqrt();
    let x0 = a[K][K];
    let alpha = -nrm.copysign(x0);
    let v0 = x0 - alpha;
    let den = nrm * (nrm + x0.abs());
    let tau = if den > 0.0 { 1.0 / den } else { 0.0 };
    a[K][K] = alpha;
    for j in K + 1..M {
        let mut w = v0 * a[j][K];
        for r in K + 1..L {
            w = fma::<FMA>(a[K][r], a[j][r], w);
        }
        w *= tau;
        a[j][K] = fma::<FMA>(-w, v0, a[j][K]);
        rem[j] -= a[j][K] * a[j][K];
        for r in K + 1..L {
            a[j][r] = fma::<FMA>(-w, a[K][r], a[j][r]);
        }
    }
}

/// The pair fails the stopping test: |g_pq| > τ·√(g_pp g_qq), both diagonal entries above
/// the noise level.
#[inline(always)]
fn needs_rotation(app: f64, aqq: f64, apq: f64, noise: f64) -> bool {
    (app > noise) & (aqq > noise) & (apq * apq > (STOP_RHO * STOP_RHO) * (app * aqq))
}

/// Every pair of the lane's Gram matrix passes the stopping test.
#[inline(always)]
fn converged<const M: usize>(g: &[[f64; M]; M], noise: f64) -> bool {
    let mut open = false;
    macro_rules! check {
        ($p:literal, $q:literal) => {
            if $q < M {
                open |= needs_rotation(g[$p][$p], g[$q][$q], g[$p][$q], noise);
            }
        };
    }
    each_pair!(check);
    !open
}

/// One sweep of two-sided Jacobi rotations on one lane's Gram matrix (upper triangle). A
/// pair that passes the stopping test gets exactly the identity, so a converged lane is
/// left bit-for-bit unchanged however many sweeps the other lanes need.
#[inline(always)]
fn sweep<const M: usize, const FMA: bool>(g: &mut [[f64; M]; M], noise: f64) {
    macro_rules! rot {
        ($p:literal, $q:literal) => {
            if $q < M {
                rotate::<M, $p, $q, FMA>(g, noise);
            }
        };
    }
    each_pair_parallel!(rot);
}

/// The rotation in the (P, Q) plane, if the pair fails the stopping test.
///
/// The angle: tan 2θ = f / e with e = |g_qq − g_pp|, f = sign(g_qq − g_pp)·2g_pq, |θ| ≤ π/4.
/// Instead of the exact cos θ, sin θ (two square roots and a division), u = P / Q ≈
/// tan(θ / 2) with P = f (e²/4 + B e|f| + K f²), Q = e³ + G e²|f| + D e f² + U |f|³, exact
/// at f = 0 (to O((f/e)³)) and at e = 0, within 0.17 % elsewhere; then cos θ = (Q² − P²) /
/// (Q² + P²), sin θ = 2PQ / (Q² + P²): one division, and orthogonal to rounding whatever the
/// error in θ. The small residual g_pq' of the approximate angle is kept, not zeroed.
#[inline(always)]
fn rotate<const M: usize, const P: usize, const Q: usize, const FMA: bool>(g: &mut [[f64; M]; M], noise: f64) {
    // G and D fitted for the smallest maximum relative error of u (0.17 %); B, K and U follow
    // from the constraints u = x/4 − 5x³/64 + O(x⁴) (x = f/e) and u → tan(π/8) as e → 0.
    const G: f64 = 1.125;
    const D: f64 = 0.98515625;
    const B: f64 = 0.25 * G;
    const K: f64 = 0.25 * D - 5.0 / 64.0;
    const U: f64 = K * (std::f64::consts::SQRT_2 + 1.0);
    let (app, aqq, a) = (g[P][P], g[Q][Q], g[P][Q]);
    let need = needs_rotation(app, aqq, a, noise);
    let d = aqq - app;
    let e = d.abs();
    let a2 = a + a;
    let f = flip_sign(a2, d);
    let af = a2.abs();
    let f2 = af * af;
    let pn = f * fma::<FMA>(e, fma::<FMA>(0.25, e, B * af), K * f2);
    let qn = fma::<FMA>(e, fma::<FMA>(e, e + G * af, D * f2), U * af * f2);
    let (p2, q2) = (pn * pn, qn * qn);
    let r = 1.0 / (q2 + p2);
    let c = (q2 - p2) * r;
    let s = ((pn + pn) * qn) * r;
    // g_pp' = g_pp − s·x and g_qq' = g_qq + s·x with x = 2a·c − s·d (any θ);
    // g_pq' = (c² − s²)·a − cs·d.
    let x = fma::<FMA>(-s, d, a2 * c);
    let npp = fma::<FMA>(-s, x, app);
    let nqq = fma::<FMA>(s, x, aqq);
    let npq = fma::<FMA>((c - s) * (c + s), a, -(c * s) * d);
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

#[cfg(test)]
mod batch_tests {
    use super::*;
    use crate::kinematics::{Chain, Data, Pose};
    use crate::model::preset;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Columns of a 6 × D matrix.
    fn columns(j: &DMatrix<f64>) -> Vec<[f64; 6]> {
        (0..j.ncols()).map(|c| std::array::from_fn(|r| j[(r, c)])).collect()
    }

    fn svd_desc(j: &DMatrix<f64>) -> Vec<f64> {
        let mut sv: Vec<f64> = j.singular_values().iter().copied().collect();
        sv.sort_by(|a, b| b.total_cmp(a));
        sv
    }

    fn random_orthogonal(n: usize, rng: &mut impl Rng) -> DMatrix<f64> {
        let a = DMatrix::from_fn(n, n, |_, _| rng.gen_range(-1.0..1.0));
        a.qr().q()
    }

    /// Random 6 × d matrix of one of several kinds.
    fn random_matrix(d: usize, kind: usize, rng: &mut impl Rng) -> DMatrix<f64> {
        let scale = 10f64.powf(rng.gen_range(-3.0..3.0));
        let m = d.min(6);
        match kind {
            // Plain random entries.
            0 => DMatrix::from_fn(6, d, |_, _| rng.gen_range(-1.0..1.0)) * scale,
            // U diag Vᵀ with log-uniform singular values, condition up to 1e6.
            1 | 2 => {
                let u = random_orthogonal(6, rng);
                let v = random_orthogonal(d, rng);
                let logk = rng.gen_range(0.0..6.0);
                let mut sig: Vec<f64> = (0..m).map(|i| if i == 0 { 1.0 } else { 10f64.powf(-rng.gen_range(0.0..logk)) }).collect();
                if kind == 2 {
                    sig[m - 1] = 10f64.powf(-logk);
                    // A near-multiple value.
                    if m > 2 {
                        sig[1] = sig[m - 1] * (1.0 + 1e-9 * rng.gen_range(0.0..1.0));
                    }
                }
                let s = DMatrix::from_fn(6, d, |r, c| if r == c { sig[r] * scale } else { 0.0 });
                u * s * v.transpose()
            }
            // Graded rows and columns.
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
                        for _ in 0..(7 - m.min(6)).max(1) + (d == 7) as usize {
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

    struct Stats {
        name: String,
        max_smin: f64,
        max_smax: f64,
        max_prod: f64,
        max_all: f64,
        count: usize,
        max_sweeps: usize,
        sweep_hist: [usize; MAX_SWEEPS + 1],
    }

    impl Stats {
        fn new(name: &str) -> Self {
            Stats {
                name: name.to_string(),
                max_smin: 0.0,
                max_smax: 0.0,
                max_prod: 0.0,
                max_all: 0.0,
                count: 0,
                max_sweeps: 0,
                sweep_hist: [0; MAX_SWEEPS + 1],
            }
        }
        fn print(&self) {
            eprintln!(
                "{:<28} n={:6} rel err: smin {:.2e} smax {:.2e} prod {:.2e} all {:.2e}; sweeps max {} hist {:?}",
                self.name,
                self.count,
                self.max_smin,
                self.max_smax,
                self.max_prod,
                self.max_all,
                self.max_sweeps,
                &self.sweep_hist[..=self.max_sweeps]
            );
        }
    }

    fn rel(a: f64, b: f64) -> f64 {
        if a == b {
            0.0
        } else {
            (a - b).abs() / b.abs()
        }
    }

    /// Runs the batch kernel on groups of LANES matrices and checks against `reference`.
    fn check_batches(mats: &[DMatrix<f64>], inv_length: f64, stats: &mut Stats, tol: f64) {
        for chunk in mats.chunks(LANES) {
            let d = chunk[0].ncols();
            let mut batch = JacobianBatch::new(d);
            for (l, j) in chunk.iter().enumerate() {
                batch.set_lane(l, &columns(j));
            }
            let mut sv = [[0.0; LANES]; 6];
            let (m, sweeps) = batch_singular_values_sweeps(&batch, inv_length, &mut sv);
            let mut ind = BatchIndices::default();
            batch_singular_value_indices(&batch, inv_length, &mut ind);
            stats.max_sweeps = stats.max_sweeps.max(sweeps);
            stats.sweep_hist[sweeps] += 1;
            for (l, j) in chunk.iter().enumerate() {
                let mut js = j.clone();
                for r in 0..3 {
                    for c in 0..d {
                        js[(r, c)] *= inv_length;
                    }
                }
                let reference = svd_desc(&js);
                assert_eq!(reference.len(), m);
                let (smax, smin) = (reference[0], reference[m - 1]);
                let prod: f64 = reference.iter().product();
                stats.count += 1;
                for i in 0..m {
                    let x = sv[i][l];
                    assert!(x.is_finite() && x >= 0.0);
                    if reference[i] >= 1e-6 * smax {
                        stats.max_all = stats.max_all.max(rel(x, reference[i]));
                    } else {
                        assert!(x <= 1e-5 * smax, "tiny singular value {x} vs {} (σmax {smax})", reference[i]);
                    }
                }
                assert_eq!(ind.smax[l], sv[0][l]);
                assert_eq!(ind.smin[l], sv[m - 1][l]);
                assert!(ind.product[l].is_finite() && ind.product[l] >= 0.0);
                let e = rel(ind.smax[l], smax);
                stats.max_smax = stats.max_smax.max(e);
                assert!(e <= tol, "{}: σmax {} vs {smax}", stats.name, ind.smax[l]);
                if smin >= 1e-6 * smax {
                    let e = rel(ind.smin[l], smin);
                    stats.max_smin = stats.max_smin.max(e);
                    assert!(e <= tol, "{}: σmin {} vs {smin} (k = {})", stats.name, ind.smin[l], smax / smin);
                    let e = rel(ind.product[l], prod);
                    stats.max_prod = stats.max_prod.max(e);
                    assert!(e <= tol, "{}: product {} vs {prod}", stats.name, ind.product[l]);
                } else {
                    assert!(ind.smin[l] <= 1e-5 * smax);
                    assert!(ind.product[l] <= 1e-5 * smax.powi(m as i32));
                }
            }
        }
    }

    #[test]
    fn batch_matches_svd_on_random_matrices() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        for d in 1..=7 {
            for kind in 0..5 {
                let mats: Vec<_> = (0..LANES * 250).map(|_| random_matrix(d, kind, &mut rng)).collect();
                let mut stats = Stats::new(&format!("D={d} kind={kind}"));
                check_batches(&mats, 1.0, &mut stats, 1e-9);
                stats.print();
            }
        }
    }

    fn arm_jacobians(model: &crate::Model, n: usize, rng: &mut impl Rng) -> Vec<DMatrix<f64>> {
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

    #[test]
    fn batch_matches_svd_on_arm_jacobians() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let arm = preset("ssrms-5m").unwrap();
        for (name, model) in [
            ("ssrms-5m", arm.clone()),
            ("ssrms-5m, joint 3 locked", arm.locked_at(3, 0.4).unwrap()),
            ("ssrms-5m, joints 2, 6 locked", arm.locked_at(2, 1.0).unwrap().locked_at(6, -0.5).unwrap()),
        ] {
            let mats = arm_jacobians(&model, LANES * 500, &mut rng);
            for inv_length in [1.0, 1.0 / 10.6, 0.37] {
                let mut stats = Stats::new(&format!("{name} 1/L={inv_length:.3}"));
                check_batches(&mats, inv_length, &mut stats, 1e-9);
                stats.print();
            }
        }
    }
}

#[cfg(test)]
mod timing_probe {
    use super::*;
    use crate::kinematics::{Chain, Data, Pose};
    use crate::model::preset;
    use rand::{Rng, SeedableRng};
    use std::hint::black_box;
    use std::time::Instant;

    #[test]
    #[ignore]
    fn timing() {
        let arm = preset("ssrms-5m").unwrap();
        for (name, m) in [("dof7", arm.clone()), ("dof6", arm.locked_at(3, 0.4).unwrap())] {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
            let chain = Chain::new(&m);
            let mut data = Data::new(&chain);
            let jacs: Vec<Vec<[f64; 6]>> = (0..4096)
                .map(|_| {
                    let q: Vec<f64> = m.joints.iter().map(|j| rng.gen_range(j.limits.min..j.limits.max)).collect();
                    chain.jacobian_from(&Pose::IDENTITY, &q, &mut data);
                    data.jac.clone()
                })
                .collect();
            let batches: Vec<JacobianBatch> = jacs
                .chunks(LANES)
                .map(|c| {
                    let mut b = JacobianBatch::new(m.dof());
                    for (l, j) in c.iter().enumerate() {
                        b.set_lane(l, j);
                    }
                    b
                })
                .collect();
            let inv = 1.0 / 10.6;
            let mut best_b = f64::INFINITY;
            let mut best_s = f64::INFINITY;
            for rep in 0..60 {
                let t = Instant::now();
                let mut out = BatchIndices::default();
                let mut acc = 0.0;
                for b in &batches {
                    batch_singular_value_indices(black_box(b), inv, &mut out);
                    acc += out.smin[0];
                }
                black_box(acc);
                best_b = best_b.min(t.elapsed().as_secs_f64() / 4096.0);
                if rep % 6 == 0 {
                    let t = Instant::now();
                    let mut acc = 0.0;
                    for j in &jacs {
                        let mut sv = [0.0; 6];
                        let n = gram_singular_values(black_box(j), inv, &mut sv);
                        acc += sv[n - 1];
                    }
                    black_box(acc);
                    best_s = best_s.min(t.elapsed().as_secs_f64() / 4096.0);
                }
            }
            eprintln!("{name}: batch {:.1} ns/config, scalar {:.1} ns/config (min over reps)", best_b * 1e9, best_s * 1e9);
        }
    }
}
