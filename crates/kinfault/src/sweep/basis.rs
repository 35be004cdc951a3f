//! The per-sample structure of a sweep (SPEC §6): with joint c locked at θ and every other
//! joint at its sampled angle, the transforms before c (the *prefix*) and after it (the
//! *suffix*) do not depend on θ. They are computed once per sample; each lock angle then costs
//! a few multiply-adds per sample instead of a forward-kinematics pass.
//!
//! With `Rot(a, θ)·v = a(a·v) + cos θ (v − a(a·v)) + sin θ (a × v)`, every vector that turns
//! with joint c is stored as those three parts ([`Turning`]):
//!
//! * the tool position `p = p_pre + R_pre Rot(θ) p_suf` and the orientation vectors of the
//!   partition, in the first moving joint's frame (as [`fill_points`](crate::workspace::fill_points)
//!   writes them);
//! * the Jacobian in the frame after joint c, where the suffix columns are constant and each
//!   prefix column `[z × (p_e − p_k); z]` turns by `Rot(a, −θ)`: its axis z and its moment
//!   `z × p_k` are stored, and the column is `[z × p_suf − m; z]`. A rotation applied to both
//!   halves of the Jacobian changes no singular value.

use crate::error::{Error, Result};
use crate::kinematics::{cross, dot, mat_vec, Chain, Pose, M3, V3};
use crate::model::{JointRange, Model};
use crate::sampling::JointSamples;
use crate::workspace::{chunk_indices, EvalOptions, Frame, Points, CHUNK};
use rayon::prelude::*;

/// A vector turning with the swept joint: `Rot(a, θ)·v = par + cos θ·perp + sin θ·cr`.
#[derive(Clone, Copy, Debug, Default)]
struct Turning {
    par: V3,
    perp: V3,
    cr: V3,
}

impl Turning {
    fn new(a: &V3, v: &V3) -> Turning {
        let t = dot(a, v);
        let par = [a[0] * t, a[1] * t, a[2] * t];
        Turning { par, perp: [v[0] - par[0], v[1] - par[1], v[2] - par[2]], cr: cross(a, v) }
    }

    /// The same vector seen through `r`, offset by `offset` (which does not turn).
    fn mapped(&self, r: &M3, offset: &V3) -> Turning {
        let par = mat_vec(r, &self.par);
        Turning {
            par: [par[0] + offset[0], par[1] + offset[1], par[2] + offset[2]],
            perp: mat_vec(r, &self.perp),
            cr: mat_vec(r, &self.cr),
        }
    }

    #[inline(always)]
    fn at(&self, c: f64, s: f64) -> V3 {
        [
            self.par[0] + c * self.perp[0] + s * self.cr[0],
            self.par[1] + c * self.perp[1] + s * self.cr[1],
            self.par[2] + c * self.perp[2] + s * self.cr[2],
        ]
    }
}

/// The θ-independent part of every sample of a sweep of one joint.
pub struct SweepBasis {
    frame: Frame,
    indices: bool,
    orientation: bool,
    inv_length: f64,
    /// Moving joints of the locked arm, and how many of them come before the swept joint.
    dof: usize,
    prefix: usize,
    position: Vec<Turning>,
    /// Roll axis and perpendicular of the tool (orientation only).
    roll: Vec<[Turning; 2]>,
    /// Tool position after the swept joint (indices only).
    tool: Vec<V3>,
    /// Per sample, `prefix` columns as (axis, moment), turning by −θ (indices only).
    prefix_columns: Vec<[Turning; 2]>,
    /// Per sample, `dof − prefix` constant columns (indices only).
    suffix_columns: Vec<[f64; 6]>,
}

impl SweepBasis {
    /// The basis of sweeping moving joint `i` (> 0) of `model`, with the other moving joints
    /// over `ranges` (indexed like `model.joints`; entry `i` is ignored).
    /// The first moving joint (`i = 0`) is refused: locking it only rotates the workspace, and
    /// the locked arm's frame is that of the next joint (evaluate it directly instead).
    pub fn new(model: &Model, ranges: &[JointRange], i: usize, samples: &JointSamples, opts: &EvalOptions) -> Result<SweepBasis> {
        if i == 0 || i >= model.dof() || ranges.len() != model.dof() {
            return Err(Error::invalid(
                "sweep basis",
                "joint",
                i,
                format!("needs a moving joint index in 1..{} and one range per moving joint", model.dof()),
            ));
        }
        let n = samples.len();
        let others: Vec<JointRange> = ranges.iter().enumerate().filter(|(k, _)| *k != i).map(|(_, r)| *r).collect();
        let frame = Frame::new(model, &others, n);
        let chain = Chain::new(model);
        let dof = chain.dof();
        let cols: Vec<&[f64]> = model.joints.iter().map(|j| samples.column(j.number)).collect();
        let a = chain.joints[i].axis.vector();
        let minus_a = [-a[0], -a[1], -a[2]];
        let start = Pose::from_isometry(&model.joints[0].origin).inverse();
        let (roll_ref, perp_ref) = (frame.partition.roll, frame.partition.perp);
        let (suffix, prefix) = (dof - 1 - i, i);
        // Fewer than six moving joints reach no open set of orientations (W_OP = W_OF = 0 by
        // definition): their orientation bins are not computed.
        let orientation = opts.orientation && dof > 6;
        let mut b = SweepBasis {
            frame,
            indices: opts.indices,
            orientation,
            inv_length: opts.inv_length,
            dof: dof - 1,
            prefix,
            position: vec![Turning::default(); n],
            roll: vec![[Turning::default(); 2]; if orientation { n } else { 0 }],
            tool: vec![[0.0; 3]; if opts.indices { n } else { 0 }],
            prefix_columns: vec![[Turning::default(); 2]; if opts.indices { n * prefix } else { 0 }],
            suffix_columns: vec![[0.0; 6]; if opts.indices { n * suffix } else { 0 }],
        };
        let angle = |k: usize, idx: usize| {
            if k == 0 && b.frame.axisymmetric {
                0.0
            } else {
                ranges[k].min + cols[k][idx] * ranges[k].width()
            }
        };
        // Chunks of CHUNK samples, each column split alike, so the work is independent of the
        // thread count.
        let roll_chunk = if orientation { CHUNK } else { 0 };
        let ind_chunk = if opts.indices { CHUNK } else { 0 };
        let mut roll_parts: Vec<&mut [[Turning; 2]]> = chunks(&mut b.roll, roll_chunk, n);
        let mut tool_parts: Vec<&mut [V3]> = chunks(&mut b.tool, ind_chunk, n);
        let mut pre_parts: Vec<&mut [[Turning; 2]]> = chunks(&mut b.prefix_columns, ind_chunk * prefix, n);
        let mut suf_parts: Vec<&mut [[f64; 6]]> = chunks(&mut b.suffix_columns, ind_chunk * suffix, n);
        let work: Vec<_> = b
            .position
            .chunks_mut(CHUNK)
            .zip(roll_parts.iter_mut())
            .zip(tool_parts.iter_mut().zip(pre_parts.iter_mut().zip(suf_parts.iter_mut())))
            .enumerate()
            .collect();
        work.into_par_iter().for_each_init(
            || (vec![[0.0; 3]; prefix], vec![[0.0; 3]; prefix]),
            |(zs, ps), (c, ((pos, roll), (tool, (pre_cols, suf))))| {
                for (off, slot) in pos.iter_mut().enumerate() {
                    let idx = c * CHUNK + off;
                    // Prefix: joint frames from the first moving joint's frame up to joint i.
                    let mut t = start;
                    for k in 0..i {
                        let f = chain.joint_frame(k, &t);
                        zs[k] = mat_vec(&f.r, &chain.joints[k].axis.vector());
                        ps[k] = f.p;
                        let (s, co) = angle(k, idx).sin_cos();
                        t = Pose { r: chain.joints[k].axis.rotate_right(&f.r, co, s), p: f.p };
                    }
                    let pre = chain.joint_frame(i, &t);
                    // Suffix: from joint i's (turned) frame to the tool.
                    let mut t = Pose::IDENTITY;
                    for (m, k) in (i + 1..dof).enumerate() {
                        let f = chain.joint_frame(k, &t);
                        if opts.indices {
                            // The tool point is not known yet: keep the joint point for now.
                            let z = mat_vec(&f.r, &chain.joints[k].axis.vector());
                            suf[off * suffix + m] = [f.p[0], f.p[1], f.p[2], z[0], z[1], z[2]];
                        }
                        let (s, co) = angle(k, idx).sin_cos();
                        t = Pose { r: chain.joints[k].axis.rotate_right(&f.r, co, s), p: f.p };
                    }
                    let end = t.compose(&chain.tool);
                    *slot = Turning::new(&a, &end.p).mapped(&pre.r, &pre.p);
                    if orientation {
                        let d = mat_vec(&end.r, &roll_ref);
                        let w = mat_vec(&end.r, &perp_ref);
                        roll[off] = [Turning::new(&a, &d).mapped(&pre.r, &[0.0; 3]), Turning::new(&a, &w).mapped(&pre.r, &[0.0; 3])];
                    }
                    if opts.indices {
                        tool[off] = end.p;
                        for col in &mut suf[off * suffix..(off + 1) * suffix] {
                            let z = [col[3], col[4], col[5]];
                            *col = column(&z, &end.p, &cross(&z, &[col[0], col[1], col[2]]));
                        }
                        let rt = transpose(&pre.r);
                        for k in 0..prefix {
                            let z = mat_vec(&rt, &zs[k]);
                            let p = mat_vec(&rt, &[ps[k][0] - pre.p[0], ps[k][1] - pre.p[1], ps[k][2] - pre.p[2]]);
                            pre_cols[off * prefix + k] = [Turning::new(&minus_a, &z), Turning::new(&minus_a, &cross(&z, &p))];
                        }
                    }
                }
            },
        );
        Ok(b)
    }

    pub fn samples(&self) -> usize {
        self.position.len()
    }

    /// Writes the points of the arm locked at `angle` (radians).
    pub fn fill(&self, angle: f64, points: &mut Points) {
        let n = self.samples();
        points.resize(n);
        points.axisymmetric = self.frame.axisymmetric;
        points.orientation_bins = self.frame.partition.bins();
        points.dof = self.dof;
        let (s, c) = angle.sin_cos();
        let (prefix, suffix) = (self.prefix, self.dof - self.prefix);
        let Points { coords, bins, s: smin, k, w, .. } = points;
        coords
            .par_chunks_mut(CHUNK)
            .zip(bins.par_chunks_mut(CHUNK))
            .zip(smin.par_chunks_mut(CHUNK).zip(k.par_chunks_mut(CHUNK)).zip(w.par_chunks_mut(CHUNK)))
            .enumerate()
            .for_each(|(ch, ((coords, bins), ((smin, k), w)))| {
                let (base, len) = (ch * CHUNK, coords.len());
                let mut point = |i: usize| {
                    let idx = base + i;
                    let p = self.position[idx].at(c, s);
                    (coords[i], bins[i]) = if self.orientation {
                        let [d, wv] = &self.roll[idx];
                        self.frame.point_from(&p, &d.at(c, s), &wv.at(c, s))
                    } else {
                        (self.frame.coords(&p).0, 0)
                    };
                };
                if !self.indices {
                    (0..len).for_each(&mut point);
                    return;
                }
                chunk_indices(self.dof, self.inv_length, smin, k, w, |i, jac| {
                    point(i);
                    let idx = base + i;
                    let tool = &self.tool[idx];
                    for (col, [zt, mt]) in jac.iter_mut().zip(&self.prefix_columns[idx * prefix..(idx + 1) * prefix]) {
                        *col = column(&zt.at(c, s), tool, &mt.at(c, s));
                    }
                    jac[prefix..].copy_from_slice(&self.suffix_columns[idx * suffix..(idx + 1) * suffix]);
                });
            });
    }
}

/// The Jacobian column `[z × tool − moment; z]`.
#[inline(always)]
fn column(z: &V3, tool: &V3, moment: &V3) -> [f64; 6] {
    let v = cross(z, tool);
    [v[0] - moment[0], v[1] - moment[1], v[2] - moment[2], z[0], z[1], z[2]]
}

fn transpose(r: &M3) -> M3 {
    [[r[0][0], r[1][0], r[2][0]], [r[0][1], r[1][1], r[2][1]], [r[0][2], r[1][2], r[2][2]]]
}

/// Splits `v` into the chunks that go with each CHUNK samples (`per` elements each), or into
/// empty slices when the column is not computed.
fn chunks<T>(v: &mut [T], per: usize, n: usize) -> Vec<&mut [T]> {
    let count = n.div_ceil(CHUNK);
    if per == 0 {
        return (0..count).map(|_| Default::default()).collect();
    }
    v.chunks_mut(per).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::load;
    use crate::workspace::fill_points;

    /// The basis must reproduce, sample by sample, what forward kinematics of the locked arm
    /// gives: positions, orientation bins and singular-value indices.
    fn check(model: &Model, ranges: &[JointRange]) {
        let samples = JointSamples::new(model.chain_len, 3000, 11);
        let opts = EvalOptions::default();
        for i in 1..model.dof() {
            let basis = SweepBasis::new(model, ranges, i, &samples, &opts).unwrap();
            let others: Vec<JointRange> = ranges.iter().enumerate().filter(|(k, _)| *k != i).map(|(_, r)| *r).collect();
            for angle in [-2.5f64, -0.3, 0.0, 1.1, 3.0] {
                let locked = model.locked_at(model.joints[i].number, angle).unwrap();
                let (mut fast, mut slow) = (Points::default(), Points::default());
                basis.fill(angle, &mut fast);
                fill_points(&locked, &others, &samples, &opts, &mut slow);
                assert_eq!(fast.axisymmetric, slow.axisymmetric);
                let mut bin_mismatch = 0;
                for j in 0..samples.len() {
                    for a in 0..3 {
                        assert!((fast.coords[j][a] - slow.coords[j][a]).abs() < 1e-9, "joint {i} angle {angle} sample {j}");
                    }
                    let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(1e-300);
                    // Singular values from a Gram matrix carry a relative rounding error of
                    // about ε·k² in σ_min: allow that, and test tightly where k is moderate.
                    if slow.k[j] < 1e6 {
                        let tol = 1e-12 * (1.0 + slow.k[j] * slow.k[j]);
                        assert!(rel(fast.s[j], slow.s[j]) < tol, "s: {} vs {}", fast.s[j], slow.s[j]);
                        assert!(rel(fast.k[j], slow.k[j]) < tol, "k: {} vs {}", fast.k[j], slow.k[j]);
                        assert!(rel(fast.w[j], slow.w[j]) < tol.max(1e-12), "w: {} vs {}", fast.w[j], slow.w[j]);
                    }
                    bin_mismatch += (fast.bins[j] != slow.bins[j]) as usize;
                }
                // A bin can only differ when rounding puts a sample on the other side of a bin edge.
                assert!(bin_mismatch <= 2, "joint {i} angle {angle}: {bin_mismatch} bins differ");
            }
        }
    }

    #[test]
    fn basis_matches_locked_forward_kinematics_axisymmetric() {
        let m = load("ssrms-5m", None).unwrap();
        check(&m, &m.physical_limits());
    }

    #[test]
    fn basis_matches_locked_forward_kinematics_general_frame() {
        // A limited first joint (3-D grid frame) and the ssrms preset's lateral offsets.
        let m = load("ssrms", None).unwrap();
        let mut ranges = m.physical_limits();
        ranges[0] = JointRange::from_degrees(-40.0, 75.0);
        ranges[3] = JointRange::from_degrees(-120.0, 10.0);
        check(&m, &ranges);
    }
}
