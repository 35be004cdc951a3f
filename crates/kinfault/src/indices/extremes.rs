//! σ_max, σ_min and ∏σ of each lane's Jacobian without the other singular values (see
//! [`batch_singular_value_indices`]): Householder bidiagonalisation, then Laguerre steps on
//! the characteristic polynomial of BᵀB from the differential qd transform.
//!
//! [`batch_singular_value_indices`]: super::batch_singular_value_indices

use super::batch::{
    each_column, each_lane, flip_sign, fma, half_exponent, load, noise_level, non_negative, pow2, BatchIndices, JacobianBatch,
};
use crate::simd::{select, Lanes, LANES};

/// Relative width of the bracket around an extreme eigenvalue at which [`laguerre_step`]
/// stops (σ then has at most half this relative error).
const BRACKET_TOL: f64 = 1e-12;

/// Upper bound on the Laguerre iterations of [`batch_singular_value_indices`] (a batch of arm
/// Jacobians needs 3–5; a multiple extreme eigenvalue, where convergence is linear, up to
/// about 32).
///
/// [`batch_singular_value_indices`]: super::batch_singular_value_indices
pub const MAX_ITERATIONS: usize = 64;

/// σ_max, σ_min and ∏σ of `B` batches ([`Extremes`]), into `out[b]`; returns the
/// Laguerre steps. The batches go through each step together, in one lane loop.
#[inline(always)]
pub(super) fn extremes<const M: usize, const L: usize, const FMA: bool, const SPLIT: bool, const B: usize>(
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

/// The lanes' bidiagonal matrices during the Laguerre iterations for σ_max and σ_min of A
/// (see [`batch_singular_value_indices`]), for `B` batches (`[b]`): iteration 0 goes down to
/// λ_max(BᵀB) = σ_max², iteration 1 up to λ_min(BᵀB) = σ_min².
///
/// [`batch_singular_value_indices`]: super::batch_singular_value_indices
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
        // The batches are written out one by one in the lane loops (`extremes`, `step`), for
        // B = 1 or 2: any other B (a third batch would be skipped) must not compile.
        const { assert!(B == 1 || B == 2, "Extremes: B must be 1 or 2") };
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
mod tests {
    use super::*;
    use nalgebra::DMatrix;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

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
}
