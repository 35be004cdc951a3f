//! Kinematics and local indices of many configurations at once, given as one row-major array
//! of joint values (n rows of D_f radians, one per moving joint): what the Python package's
//! NumPy arrays hand over. Parallel over fixed chunks of rows; each row's result is the same
//! whatever the chunking and the thread count.
//!
//! The poses and Jacobians are the scalar [`Chain`]'s (as the CLI's `fk` computes them); the
//! indices go through the lane-batched kernel of the workspace estimator (FK and Jacobian of
//! [`LANES`] rows at once, then σ_min, σ_max and ∏σ), with the same singular rule as
//! [`crate::indices::LocalIndices`].

use crate::error::{Error, Result};
use crate::kinematics::{sin_cos_lanes, Chain, Data, Pose};
use crate::model::Model;
use crate::simd::{self, Lanes, LANES};
use crate::workspace::{chunk_indices, CHUNK};
use rayon::prelude::*;

/// Checks that `q` holds whole rows of `model`'s D_f finite joint values; returns the rows.
pub fn rows(model: &Model, q: &[f64]) -> Result<usize> {
    let dof = model.dof();
    if !q.len().is_multiple_of(dof) {
        return Err(Error::invalid("q", "values", q.len(), format!("not a whole number of rows of the model's {dof} moving joints")));
    }
    if let Some(i) = q.iter().position(|x| !x.is_finite()) {
        return Err(Error::invalid("q", format!("row {}, joint column {}", i / dof, i % dof), q[i], "joint values must be finite"));
    }
    Ok(q.len() / dof)
}

/// The tool poses of the rows of `q` as 4 × 4 homogeneous transforms in the base frame,
/// row-major: n × 16 values.
pub fn poses(model: &Model, q: &[f64]) -> Result<Vec<f64>> {
    rows(model, q)?;
    let (chain, dof) = (Chain::new(model), model.dof());
    let mut out = vec![0.0; q.len() / dof * 16];
    out.par_chunks_mut(CHUNK * 16).zip(q.par_chunks(CHUNK * dof)).for_each(|(out, q)| {
        for (t, q) in out.chunks_exact_mut(16).zip(q.chunks_exact(dof)) {
            let pose = chain.forward(q);
            for r in 0..3 {
                t[4 * r..4 * r + 3].copy_from_slice(&pose.r[r]);
                t[4 * r + 3] = pose.p[r];
            }
            t[15] = 1.0;
        }
    });
    Ok(out)
}

/// The geometric Jacobians of the rows of `q` (base frame, tool point, linear rows first,
/// one column per moving joint), row-major: n × 6 × D_f values.
pub fn jacobians(model: &Model, q: &[f64]) -> Result<Vec<f64>> {
    rows(model, q)?;
    let (chain, dof) = (Chain::new(model), model.dof());
    let mut out = vec![0.0; q.len() * 6];
    out.par_chunks_mut(CHUNK * 6 * dof).zip(q.par_chunks(CHUNK * dof)).for_each_init(
        || Data::new(&chain),
        |data, (out, q)| {
            for (j, q) in out.chunks_exact_mut(6 * dof).zip(q.chunks_exact(dof)) {
                chain.jacobian_from(&Pose::IDENTITY, q, data);
                for (c, col) in data.jac.iter().enumerate() {
                    for (r, v) in col.iter().enumerate() {
                        j[r * dof + c] = *v;
                    }
                }
            }
        },
    );
    Ok(out)
}

/// The local indices of many configurations, one entry per row.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IndexColumns {
    /// σ_min, the paper's s (0 at a singularity).
    pub min_singular_value: Vec<f64>,
    /// k = σ_max/σ_min (∞ at a singularity).
    pub condition_number: Vec<f64>,
    /// D = 1/k (0 at a singularity).
    pub dexterity: Vec<f64>,
    /// w = ∏σ_i (0 at a singularity).
    pub manipulability: Vec<f64>,
}

/// σ_min, k, D and w of the rows of `q`, the Jacobians' linear rows scaled by `inv_length`
/// (1/L; 1 for none).
pub fn indices(model: &Model, q: &[f64], inv_length: f64) -> Result<IndexColumns> {
    let n = rows(model, q)?;
    if !(inv_length.is_finite() && inv_length > 0.0) {
        return Err(Error::invalid("settings", "length", 1.0 / inv_length, "must be a positive length in metres"));
    }
    let (chain, dof) = (Chain::new(model), model.dof());
    let mut out = IndexColumns {
        min_singular_value: vec![0.0; n],
        condition_number: vec![0.0; n],
        dexterity: vec![0.0; n],
        manipulability: vec![0.0; n],
    };
    let IndexColumns { min_singular_value: s, condition_number: k, dexterity: d, manipulability: w } = &mut out;
    s.par_chunks_mut(CHUNK)
        .zip(k.par_chunks_mut(CHUNK))
        .zip(w.par_chunks_mut(CHUNK).zip(d.par_chunks_mut(CHUNK)))
        .zip(q.par_chunks(CHUNK * dof))
        .for_each_init(
            || (vec![[0.0; LANES]; dof], vec![[0.0; LANES]; dof]),
            |(sin, cos), (((s, k), (w, d)), q)| {
                simd::run(
                    #[inline(always)]
                    || {
                        let last = s.len() - 1;
                        chunk_indices(
                            dof,
                            inv_length,
                            s,
                            k,
                            w,
                            #[inline(always)]
                            |g, jac| {
                                // Lanes past the chunk's end repeat its last row.
                                for i in 0..dof {
                                    let x: Lanes = std::array::from_fn(|l| q[(g + l).min(last) * dof + i]);
                                    (sin[i], cos[i]) = sin_cos_lanes(&x);
                                }
                                chain.jacobian_lanes(&Pose::IDENTITY, sin, cos, jac);
                            },
                        )
                    },
                );
                for (d, k) in d.iter_mut().zip(k.iter()) {
                    *d = 1.0 / *k;
                }
            },
        );
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::indices::{local_indices, scale_linear_rows};
    use crate::kinematics::{forward_kinematics, jacobian};
    use crate::model::{preset, JointNumber};

    /// Rows of joint values spread over ±π, with a few singular rows (a stretched elbow).
    fn configurations(dof: usize, n: usize) -> Vec<f64> {
        let mut q: Vec<f64> = (0..n * dof).map(|i| ((i as f64 * 0.618_033_988_75).fract() - 0.5) * std::f64::consts::TAU).collect();
        q[..dof].fill(0.0);
        q
    }

    /// Every row of every batch routine against the one-configuration routines the CLI
    /// uses (nalgebra's SVD for the indices), on the healthy arm, one and two joints locked
    /// and more rows than a chunk (so chunk and lane edges are crossed).
    #[test]
    fn batches_match_the_one_configuration_routines() {
        let healthy = preset("ssrms-5m").unwrap();
        let one = healthy.locked_at(JointNumber(3), 0.4).unwrap();
        let two = one.locked_at(JointNumber(5), -1.1).unwrap();
        for (m, n) in [(&healthy, CHUNK + 13), (&one, 37), (&two, 5)] {
            let dof = m.dof();
            let q = configurations(dof, n);
            let (t, j) = (poses(m, &q).unwrap(), jacobians(m, &q).unwrap());
            let length = 7.5;
            let ix = indices(m, &q, 1.0 / length).unwrap();
            for row in 0..n {
                let qr = &q[row * dof..(row + 1) * dof];
                let iso = forward_kinematics(m, qr).to_homogeneous();
                for (a, b) in t[row * 16..(row + 1) * 16].iter().zip(iso.transpose().iter()) {
                    assert!((a - b).abs() < 1e-13, "pose of row {row}: {a} vs {b}");
                }
                let mut jac = jacobian(m, qr);
                for r in 0..6 {
                    for c in 0..dof {
                        assert_eq!(j[row * 6 * dof + r * dof + c], jac[(r, c)], "Jacobian of row {row}");
                    }
                }
                scale_linear_rows(&mut jac, length);
                let want = local_indices(&jac);
                let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1e-300) || a == b;
                assert!(close(ix.min_singular_value[row], want.min_singular_value), "s of row {row}");
                assert!(close(ix.manipulability[row], want.manipulability), "w of row {row}");
                assert!(close(ix.dexterity[row], want.dexterity), "D of row {row}");
                assert!(close(ix.condition_number[row], want.condition_number.unwrap_or(f64::INFINITY)), "k of row {row}");
            }
        }
    }

    #[test]
    fn bad_arrays_are_refused_by_row_and_column() {
        let m = preset("ssrms-5m").unwrap();
        let e = poses(&m, &[0.0; 8]).unwrap_err().to_string();
        assert!(e.contains("q: values = 8") && e.contains("7 moving joints"), "{e}");
        let mut q = vec![0.0; 14];
        q[9] = f64::NAN;
        let e = indices(&m, &q, 1.0).unwrap_err().to_string();
        assert!(e.contains("row 1, joint column 2 = NaN"), "{e}");
        let e = indices(&m, &[0.0; 7], 0.0).unwrap_err().to_string();
        assert!(e.contains("length = inf"), "{e}");
        assert!(jacobians(&m, &[]).unwrap().is_empty());
    }
}
