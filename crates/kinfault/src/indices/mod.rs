//! Local kinematic indices of one configuration (paper eqs. 1–5, docs/DEFINITIONS.md §4).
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
//!
//! Layout: the scalar routes are here; `batch` has the batched kernel's types, entry points,
//! its dispatch to the compiled copies (see `simd`) and the lane helpers both of its routes
//! share; `extremes` the route to σ_max, σ_min and ∏σ (bidiagonalisation and Laguerre
//! steps), `jacobi` the route to every singular value; `tests` checks the batched kernel
//! against the SVD.

// Index loops mirror the matrix formulas; in the batched kernel they must stay index loops
// with constant bounds (see the note above `fma` in `batch`).
#![allow(clippy::needless_range_loop)]

mod batch;
mod extremes;
mod jacobi;
#[cfg(test)]
mod tests;

// The lane-batched kernels are the engine's internals, public for the benchmarks.
#[doc(hidden)]
pub use crate::simd::{Lanes, LANES};
#[doc(hidden)]
pub use batch::{
    batch_singular_value_indices, batch_singular_value_indices_pair, batch_singular_values, batch_singular_values_sweeps, BatchIndices,
    JacobianBatch,
};
#[doc(hidden)]
pub use extremes::MAX_ITERATIONS;
#[doc(hidden)]
pub use jacobi::MAX_SWEEPS;

use nalgebra::DMatrix;
use serde::Serialize;

/// Local indices of one configuration.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LocalIndices {
    /// Singular values, descending.
    pub singular_values: Vec<f64>,
    /// σ_min, the paper's s (eq. 2).
    pub min_singular_value: f64,
    /// k = σ_max/σ_min (eq. 3); `None` at a singularity (written `null` in JSON).
    pub condition_number: Option<f64>,
    /// D = 1/k (0 at a singularity).
    pub dexterity: f64,
    /// w = ∏σ_i = √det(J Jᵀ) (eq. 4).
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

/// Scales the linear rows of a Jacobian by `1/L` (characteristic length, docs/DEFINITIONS.md §3).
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

#[doc(hidden)]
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
