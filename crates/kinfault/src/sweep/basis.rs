//! The per-sample structure of a sweep (docs/DEFINITIONS.md §10): with joint c locked at θ and every other
//! joint at its sampled angle, the transforms before c (the *prefix*) and after it (the
//! *suffix*) do not depend on θ. They are computed once per sample; each lock angle then costs
//! a few multiply-adds per sample instead of a forward-kinematics pass.
//!
//! * The tool position `p = p_pre + R_pre Rot(θ) p_suf` and the orientation vectors of the
//!   partition, in the first moving joint's frame (as [`fill_points`](crate::workspace::fill_points)
//!   writes them), are stored as the three parts of
//!   `Rot(a, θ)·v = a(a·v) + cos θ (v − a(a·v)) + sin θ (a × v)` (`Turning`).
//! * The Jacobian is kept in the frame after joint c, turned so that c's axis is z: there the
//!   suffix columns are constant and each prefix column `[z × (p_e − p_k); z]` turns by
//!   `Rot(z, −θ)`; its axis z and its moment `z × p_k` are stored (six numbers), and the
//!   column is `[z × p_suf − m; z]`. A rotation applied to both halves of the Jacobian changes
//!   no singular value.
//!
//! Everything is stored by groups of [`LANES`] samples, in the layout the lane-batched
//! kernels read.

// Lane loops (`for l in 0..LANES`) stay index loops over several arrays: that is the form
// LLVM vectorises (see `simd`).
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};
use crate::kinematics::{cross, dot, mat_mul, mat_vec, perpendicular, Chain, Pose, M3, V3};
use crate::model::{JointRange, Model};
use crate::sampling::JointSamples;
use crate::simd::{self, Lanes, LANES};
use crate::sweep::{invariance, Invariance};
use crate::workspace::{chunk_indices, EvalOptions, Frame, PointBlock, Points, CHUNK};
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
}

/// [`Turning`] vectors of [`LANES`] samples, structure of arrays.
#[derive(Clone, Copy, Debug)]
struct TurningLanes {
    par: [Lanes; 3],
    perp: [Lanes; 3],
    cr: [Lanes; 3],
}

impl Default for TurningLanes {
    fn default() -> Self {
        TurningLanes { par: [[0.0; LANES]; 3], perp: [[0.0; LANES]; 3], cr: [[0.0; LANES]; 3] }
    }
}

impl TurningLanes {
    fn set(&mut self, l: usize, t: &Turning) {
        for i in 0..3 {
            (self.par[i][l], self.perp[i][l], self.cr[i][l]) = (t.par[i], t.perp[i], t.cr[i]);
        }
    }

    #[inline(always)]
    fn at(&self, c: f64, s: f64) -> [Lanes; 3] {
        let mut v = [[0.0; LANES]; 3];
        for i in 0..3 {
            for l in 0..LANES {
                v[i][l] = self.par[i][l] + c * self.perp[i][l] + s * self.cr[i][l];
            }
        }
        v
    }
}

/// The θ-independent part of every sample of a sweep of one joint, by groups of [`LANES`]
/// samples (the last group of each chunk of 2,048 samples padded with its last sample).
pub struct SweepBasis {
    frame: Frame,
    samples: usize,
    indices: bool,
    orientation: bool,
    inv_length: f64,
    /// Moving joints of the locked arm, and how many of them come before the swept joint.
    dof: usize,
    prefix: usize,
    position: Vec<TurningLanes>,
    /// Roll axis and perpendicular of the tool (orientation only).
    roll: Vec<[TurningLanes; 2]>,
    /// Tool position after the swept joint (indices only).
    tool: Vec<[Lanes; 3]>,
    /// Per group, `prefix` columns as (axis, moment), turning by −θ about z (indices only).
    prefix_columns: Vec<[[Lanes; 3]; 2]>,
    /// Per group, `dof − prefix` constant columns (indices only).
    suffix_columns: Vec<[Lanes; 6]>,
}

/// Lock angles filled together by [`SweepBasis::fill_many`]: each chunk's part of the basis
/// is read from memory once for all of them.
pub const ANGLE_BLOCK: usize = 12;

/// Groups of [`LANES`] samples in a chunk of `len` samples.
fn groups(len: usize) -> usize {
    len.div_ceil(LANES)
}

/// Groups of [`LANES`] samples in `n` samples cut into chunks of [`CHUNK`].
fn total_groups(n: usize) -> usize {
    (n / CHUNK) * (CHUNK / LANES) + groups(n % CHUNK)
}

impl SweepBasis {
    /// The basis of sweeping moving joint `i` (> 0) of `model`, with the other moving joints
    /// over `ranges` (indexed like `model.joints`; entry `i` is ignored).
    /// Invariant joints ([`invariance`]) are refused: locking the first moving joint only
    /// rotates the workspace, and the locked arm's frame is that of the next joint; a tool roll
    /// turns the orientation partition with it. Evaluate them directly instead.
    pub fn new(model: &Model, ranges: &[JointRange], i: usize, samples: &JointSamples, opts: &EvalOptions) -> Result<SweepBasis> {
        if i >= model.dof() || ranges.len() != model.dof() || invariance(model, i) != Invariance::None {
            return Err(Error::invalid(
                "sweep basis",
                "joint",
                i,
                format!("needs the index of a moving joint that is not invariant (1..{}) and one range per moving joint", model.dof()),
            ));
        }
        let n = samples.len();
        let others: Vec<JointRange> = ranges.iter().enumerate().filter(|(k, _)| *k != i).map(|(_, r)| *r).collect();
        let frame = Frame::new(model, &others, n);
        let chain = Chain::new(model);
        let dof = chain.dof();
        let cols: Vec<&[f64]> = model.joints.iter().map(|j| samples.column(j.number)).collect();
        let a = chain.joints[i].axis.vector();
        // The Jacobian is expressed in joint i's frame turned so that its axis is z: a prefix
        // column then turns by Rot(z, −θ), two products per coordinate pair.
        let e1 = perpendicular(&a);
        let to_axis: M3 = [e1, cross(&a, &e1), a];
        let start = Pose::from_isometry(&model.joints[0].origin).inverse();
        let (roll_ref, perp_ref) = (frame.partition.roll, frame.partition.perp);
        let (suffix, prefix) = (dof - 1 - i, i);
        // Fewer than six moving joints reach no open set of orientations (W_OP = W_OF = 0 by
        // definition): their orientation bins are not computed.
        let orientation = opts.orientation && dof > 6;
        let ng = total_groups(n);
        let mut b = SweepBasis {
            frame,
            samples: n,
            indices: opts.indices,
            orientation,
            inv_length: opts.inv_length,
            dof: dof - 1,
            prefix,
            position: vec![TurningLanes::default(); ng],
            roll: vec![[TurningLanes::default(); 2]; if orientation { ng } else { 0 }],
            tool: vec![[[0.0; LANES]; 3]; if opts.indices { ng } else { 0 }],
            prefix_columns: vec![[[[0.0; LANES]; 3]; 2]; if opts.indices { ng * prefix } else { 0 }],
            suffix_columns: vec![[[0.0; LANES]; 6]; if opts.indices { ng * suffix } else { 0 }],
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
        let per = CHUNK / LANES;
        let roll_chunk = if orientation { per } else { 0 };
        let ind_chunk = if opts.indices { per } else { 0 };
        let mut roll_parts: Vec<&mut [[TurningLanes; 2]]> = chunks(&mut b.roll, roll_chunk, n);
        let mut tool_parts: Vec<&mut [[Lanes; 3]]> = chunks(&mut b.tool, ind_chunk, n);
        let mut pre_parts: Vec<&mut [[[Lanes; 3]; 2]]> = chunks(&mut b.prefix_columns, ind_chunk * prefix, n);
        let mut suf_parts: Vec<&mut [[Lanes; 6]]> = chunks(&mut b.suffix_columns, ind_chunk * suffix, n);
        let work: Vec<_> = b
            .position
            .chunks_mut(per)
            .zip(roll_parts.iter_mut())
            .zip(tool_parts.iter_mut().zip(pre_parts.iter_mut().zip(suf_parts.iter_mut())))
            .enumerate()
            .collect();
        work.into_par_iter().for_each_init(
            || (vec![[0.0; 3]; prefix], vec![[0.0; 3]; prefix], vec![[0.0; 6]; suffix]),
            |(zs, ps, suffix_points), (c, ((pos, roll), (tool, (pre_cols, suf))))| {
                let len = CHUNK.min(n - c * CHUNK);
                for (g, slot) in pos.iter_mut().enumerate() {
                    for l in 0..LANES {
                        let idx = c * CHUNK + (g * LANES + l).min(len - 1);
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
                                suffix_points[m] = [f.p[0], f.p[1], f.p[2], z[0], z[1], z[2]];
                            }
                            let (s, co) = angle(k, idx).sin_cos();
                            t = Pose { r: chain.joints[k].axis.rotate_right(&f.r, co, s), p: f.p };
                        }
                        let end = t.compose(&chain.tool);
                        slot.set(l, &Turning::new(&a, &end.p).mapped(&pre.r, &pre.p));
                        if orientation {
                            let d = mat_vec(&end.r, &roll_ref);
                            let w = mat_vec(&end.r, &perp_ref);
                            roll[g][0].set(l, &Turning::new(&a, &d).mapped(&pre.r, &[0.0; 3]));
                            roll[g][1].set(l, &Turning::new(&a, &w).mapped(&pre.r, &[0.0; 3]));
                        }
                        if opts.indices {
                            let tool_p = mat_vec(&to_axis, &end.p);
                            for r in 0..3 {
                                tool[g][r][l] = tool_p[r];
                            }
                            for (m, col) in suffix_points.iter().enumerate() {
                                let z = mat_vec(&to_axis, &[col[3], col[4], col[5]]);
                                let p = mat_vec(&to_axis, &[col[0], col[1], col[2]]);
                                let v = cross(&z, &[tool_p[0] - p[0], tool_p[1] - p[1], tool_p[2] - p[2]]);
                                for (r, x) in [v[0], v[1], v[2], z[0], z[1], z[2]].into_iter().enumerate() {
                                    suf[g * suffix + m][r][l] = x;
                                }
                            }
                            // Prefix joints seen from joint i's frame: axis z and moment z × p.
                            let rt = mat_mul(&to_axis, &transpose(&pre.r));
                            for k in 0..prefix {
                                let z = mat_vec(&rt, &zs[k]);
                                let p = mat_vec(&rt, &[ps[k][0] - pre.p[0], ps[k][1] - pre.p[1], ps[k][2] - pre.p[2]]);
                                let m = cross(&z, &p);
                                let col = &mut pre_cols[g * prefix + k];
                                for r in 0..3 {
                                    (col[0][r][l], col[1][r][l]) = (z[r], m[r]);
                                }
                            }
                        }
                    }
                }
            },
        );
        Ok(b)
    }

    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Writes the points of the arm locked at `angle` (radians).
    pub fn fill(&self, angle: f64, points: &mut Points) {
        self.fill_many(&[angle], std::slice::from_mut(points));
    }

    /// Writes the points of the arm locked at each of `angles` (radians) into the matching
    /// entry of `points`. Parallel over chunks of samples, each chunk going through every
    /// angle while its part of the basis is in cache (best with [`ANGLE_BLOCK`] angles).
    pub fn fill_many(&self, angles: &[f64], points: &mut [Points]) {
        assert_eq!(angles.len(), points.len(), "one set of points per angle");
        let n = self.samples();
        let trig: Vec<(f64, f64)> = angles.iter().map(|a| a.sin_cos()).collect();
        // Per chunk, its slices of every angle's points.
        let mut work: Vec<Vec<ChunkOut>> = (0..n.div_ceil(CHUNK)).map(|_| Vec::with_capacity(angles.len())).collect();
        for p in points.iter_mut() {
            p.resize(n);
            p.axisymmetric = self.frame.axisymmetric;
            p.orientation_bins = self.frame.partition.bins();
            p.dof = self.dof;
            let Points { coords, bins, s, k, w, .. } = p;
            let parts = coords
                .chunks_mut(CHUNK / LANES)
                .zip(bins.chunks_mut(CHUNK))
                .zip(s.chunks_mut(CHUNK).zip(k.chunks_mut(CHUNK)).zip(w.chunks_mut(CHUNK)));
            for (list, ((coords, bins), ((s, k), w))) in work.iter_mut().zip(parts) {
                list.push(ChunkOut { coords, bins, s, k, w });
            }
        }
        work.into_par_iter().enumerate().for_each(|(ch, outs)| {
            simd::run(
                #[inline(always)]
                || {
                    for (&(s, c), out) in trig.iter().zip(outs) {
                        self.fill_chunk(ch * (CHUNK / LANES), c, s, out);
                    }
                },
            )
        });
    }

    /// One chunk of [`SweepBasis::fill_many`], from group `first` on, at the angle of cosine
    /// `c` and sine `s`.
    #[inline(always)]
    fn fill_chunk(&self, first: usize, c: f64, s: f64, out: ChunkOut) {
        let ChunkOut { coords, bins, s: smin, k, w } = out;
        if !self.indices {
            for g in 0..groups(bins.len()) {
                self.put(first + g, c, s, &mut coords[g], &mut bins[g * LANES..]);
            }
            return;
        }
        let (prefix, suffix) = (self.prefix, self.dof - self.prefix);
        chunk_indices(
            self.dof,
            self.inv_length,
            smin,
            k,
            w,
            #[inline(always)]
            |i, jac| {
                let g = i / LANES;
                self.put(first + g, c, s, &mut coords[g], &mut bins[i..]);
                // Copies in and out of locals: LLVM cannot tell that `jac` and the basis do not
                // overlap, and left the lane loop scalar when it read and wrote them directly.
                let t = self.tool[first + g];
                let pre = &self.prefix_columns[(first + g) * prefix..(first + g + 1) * prefix];
                for (col, &[z0, m0]) in jac.iter_mut().zip(pre) {
                    let mut out = [[0.0; LANES]; 6];
                    for l in 0..LANES {
                        // Rot(z, −θ) of the axis and the moment, then [z × tool − moment; z].
                        let z = [c * z0[0][l] + s * z0[1][l], c * z0[1][l] - s * z0[0][l], z0[2][l]];
                        let m = [c * m0[0][l] + s * m0[1][l], c * m0[1][l] - s * m0[0][l], m0[2][l]];
                        out[0][l] = z[1] * t[2][l] - z[2] * t[1][l] - m[0];
                        out[1][l] = z[2] * t[0][l] - z[0] * t[2][l] - m[1];
                        out[2][l] = z[0] * t[1][l] - z[1] * t[0][l] - m[2];
                        (out[3][l], out[4][l], out[5][l]) = (z[0], z[1], z[2]);
                    }
                    *col = out;
                }
                // Column by column: fixed-size copies stay in vector registers (a slice copy
                // calls memmove).
                for (col, src) in jac[prefix..].iter_mut().zip(&self.suffix_columns[(first + g) * suffix..(first + g + 1) * suffix]) {
                    *col = *src;
                }
            },
        );
    }

    /// Positions of group `g` into `block` (and orientation bins into the first, up to
    /// [`LANES`], slots of `bins`).
    #[inline(always)]
    fn put(&self, g: usize, c: f64, s: f64, block: &mut PointBlock, bins: &mut [u32]) {
        let p = self.position[g].at(c, s);
        if self.orientation {
            let [d, w] = &self.roll[g];
            self.frame.put_lanes(&p, Some((&d.at(c, s), &w.at(c, s))), block, bins);
        } else {
            self.frame.put_lanes(&p, None, block, bins);
        }
    }
}

/// One chunk of one angle's points.
struct ChunkOut<'a> {
    coords: &'a mut [PointBlock],
    bins: &'a mut [u32],
    s: &'a mut [f64],
    k: &'a mut [f64],
    w: &'a mut [f64],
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
        for i in (1..model.dof()).filter(|&i| invariance(model, i) == Invariance::None) {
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
                        assert!((fast.point(j)[a] - slow.point(j)[a]).abs() < 1e-9, "joint {i} angle {angle} sample {j}");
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

    /// More than eight joints: up to eight after the swept one, and the locked arm's indices by
    /// the scalar route.
    #[test]
    fn basis_matches_locked_forward_kinematics_long_arm() {
        use crate::model::{isometry_xyz_rpy, Joint};
        use nalgebra::{Unit, Vector3};
        let joints = (0..10)
            .map(|i| Joint {
                name: format!("j{}", i + 1),
                number: crate::JointNumber(i + 1),
                origin: isometry_xyz_rpy([0.3, 0.1 * (i % 3) as f64, 0.2], [std::f64::consts::FRAC_PI_2 * (i % 2) as f64, 0.0, 0.0]),
                axis: Unit::new_normalize(Vector3::new(0.0, 0.0, 1.0)),
                limits: JointRange::from_degrees(-170.0, 170.0),
            })
            .collect();
        let m = Model::new("long", joints, isometry_xyz_rpy([0.1, 0.0, 0.0], [0.0; 3])).unwrap();
        check(&m, &m.physical_limits());
    }
}
