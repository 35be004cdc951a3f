//! Every singular value of each lane's Jacobian (see
//! [`batch_singular_values`](super::batch_singular_values)): pivoted QR by modified
//! Gram–Schmidt, then two-sided Jacobi sweeps on the Gram matrix R Rᵀ.

use super::batch::{each_column, each_lane, flip_sign, fma, half_exponent, load, noise_level, non_negative, pow2, JacobianBatch};
use crate::simd::{Lanes, LANES};

/// Upper bound on the Jacobi sweeps of the batched kernel.
pub const MAX_SWEEPS: usize = 30;

/// Every singular value by Jacobi ([`State`]), into `out`; returns the sweeps.
#[inline(always)]
pub(super) fn jacobi<const M: usize, const L: usize, const FMA: bool, const SPLIT: bool>(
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
mod tests {
    use super::*;
    use crate::indices::tests::rel;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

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
}
