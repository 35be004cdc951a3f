//! Forward kinematics and the geometric Jacobian.
//!
//! [`Chain`] is the model compiled for hot loops (flat arrays, axis kinds resolved once);
//! [`Data`] is the per-thread scratch it writes into, in the spirit of Pinocchio's
//! `Model`/`Data` split. Nothing here allocates after `Data::new`.

// Lane loops (`for l in 0..LANES`) stay index loops over several arrays: that is the form
// LLVM vectorises (see `simd`).
#![allow(clippy::needless_range_loop)]

use crate::model::Model;
use crate::simd::{Lanes, LANES};
use nalgebra::{DMatrix, Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

/// Row-major 3×3 matrix.
/// A 3 × 3 matrix, row-major.
pub type M3 = [[f64; 3]; 3];
/// A 3-vector.
pub type V3 = [f64; 3];

pub(crate) const I3: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

#[inline(always)]
pub(crate) fn mat_mul(a: &M3, b: &M3) -> M3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    c
}

#[inline(always)]
pub(crate) fn mat_vec(a: &M3, v: &V3) -> V3 {
    [
        a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2],
        a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2],
        a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2],
    ]
}

#[inline(always)]
pub(crate) fn cross(a: &V3, b: &V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[inline(always)]
pub(crate) fn dot(a: &V3, b: &V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
pub(crate) fn normalize(v: V3) -> V3 {
    let n = dot(&v, &v).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

/// A unit vector perpendicular to the unit vector `a` (`a × x`, or `a × y` when `a` is near x).
pub(crate) fn perpendicular(a: &V3) -> V3 {
    let helper = if a[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    normalize(cross(a, &helper))
}

#[inline(always)]
pub(crate) fn add(a: &V3, b: &V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// Axis of a compiled joint; coordinate axes get a cheaper rotation.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Axis {
    X,
    Y,
    Z,
    General(V3),
}

impl Axis {
    fn from_vector(v: &Vector3<f64>) -> Axis {
        let exact = |i: usize| (0..3).all(|k| if k == i { v[k] == 1.0 } else { v[k] == 0.0 });
        if exact(0) {
            Axis::X
        } else if exact(1) {
            Axis::Y
        } else if exact(2) {
            Axis::Z
        } else {
            Axis::General([v[0], v[1], v[2]])
        }
    }

    pub(crate) fn vector(&self) -> V3 {
        match *self {
            Axis::X => [1.0, 0.0, 0.0],
            Axis::Y => [0.0, 1.0, 0.0],
            Axis::Z => [0.0, 0.0, 1.0],
            Axis::General(v) => v,
        }
    }

    /// `b · Rot(axis, q)` given `(c, s) = (cos q, sin q)`.
    #[inline(always)]
    pub(crate) fn rotate_right(&self, b: &M3, c: f64, s: f64) -> M3 {
        let col = |m: &M3, j: usize| [m[0][j], m[1][j], m[2][j]];
        let mut out = *b;
        let mut set = |j: usize, v: V3| {
            out[0][j] = v[0];
            out[1][j] = v[1];
            out[2][j] = v[2];
        };
        let (i, j) = match self {
            Axis::X => (1, 2),
            Axis::Y => (2, 0),
            Axis::Z => (0, 1),
            Axis::General(a) => {
                let r = rodrigues(a, c, s);
                return mat_mul(b, &r);
            }
        };
        let (bi, bj) = (col(b, i), col(b, j));
        set(i, [c * bi[0] + s * bj[0], c * bi[1] + s * bj[1], c * bi[2] + s * bj[2]]);
        set(j, [c * bj[0] - s * bi[0], c * bj[1] - s * bi[1], c * bj[2] - s * bi[2]]);
        out
    }
}

/// Rotation matrix about unit axis `a` by the angle with cosine `c` and sine `s`.
#[inline(always)]
pub(crate) fn rodrigues(a: &V3, c: f64, s: f64) -> M3 {
    let t = 1.0 - c;
    [
        [c + t * a[0] * a[0], t * a[0] * a[1] - s * a[2], t * a[0] * a[2] + s * a[1]],
        [t * a[1] * a[0] + s * a[2], c + t * a[1] * a[1], t * a[1] * a[2] - s * a[0]],
        [t * a[2] * a[0] - s * a[1], t * a[2] * a[1] + s * a[0], c + t * a[2] * a[2]],
    ]
}

/// A rigid transform in flat arrays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation.
    pub r: M3,
    /// Translation.
    pub p: V3,
}

impl Pose {
    /// No rotation, no translation.
    pub const IDENTITY: Pose = Pose { r: I3, p: [0.0; 3] };

    /// The same transform as a nalgebra isometry gives it.
    pub fn from_isometry(iso: &Isometry3<f64>) -> Pose {
        let m = iso.rotation.to_rotation_matrix();
        let m = m.matrix();
        let t = iso.translation.vector;
        Pose {
            r: [[m[(0, 0)], m[(0, 1)], m[(0, 2)]], [m[(1, 0)], m[(1, 1)], m[(1, 2)]], [m[(2, 0)], m[(2, 1)], m[(2, 2)]]],
            p: [t[0], t[1], t[2]],
        }
    }

    /// As a nalgebra isometry.
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let r = &self.r;
        let m = Matrix3::new(r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2]);
        Isometry3::from_parts(Translation3::new(self.p[0], self.p[1], self.p[2]), UnitQuaternion::from_matrix(&m))
    }

    /// `self · other`.
    #[inline(always)]
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose { r: mat_mul(&self.r, &other.r), p: add(&self.p, &mat_vec(&self.r, &other.p)) }
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Pose {
        let rt = [
            [self.r[0][0], self.r[1][0], self.r[2][0]],
            [self.r[0][1], self.r[1][1], self.r[2][1]],
            [self.r[0][2], self.r[1][2], self.r[2][2]],
        ];
        let p = mat_vec(&rt, &self.p);
        Pose { r: rt, p: [-p[0], -p[1], -p[2]] }
    }
}

#[derive(Clone, Debug)]
pub(crate) struct ChainJoint {
    pub origin: Pose,
    /// The origin has no rotation, so its matrix product can be skipped.
    pub pure_translation: bool,
    pub axis: Axis,
}

/// A model compiled for evaluation: immutable, shareable across threads.
#[derive(Clone, Debug)]
pub struct Chain {
    pub(crate) joints: Vec<ChainJoint>,
    pub(crate) tool: Pose,
}

impl Chain {
    /// Compiles `model`'s moving joints and tool.
    pub fn new(model: &Model) -> Chain {
        let joints = model
            .joints
            .iter()
            .map(|j| {
                let origin = Pose::from_isometry(&j.origin);
                ChainJoint { pure_translation: origin.r == I3, origin, axis: Axis::from_vector(&j.axis) }
            })
            .collect();
        Chain { joints, tool: Pose::from_isometry(&model.tool) }
    }

    /// Moving joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Frame of joint `i` (after its origin, before its rotation) given the frame before it.
    #[inline(always)]
    pub(crate) fn joint_frame(&self, i: usize, prev: &Pose) -> Pose {
        let j = &self.joints[i];
        let p = add(&prev.p, &mat_vec(&prev.r, &j.origin.p));
        let r = if j.pure_translation { prev.r } else { mat_mul(&prev.r, &j.origin.r) };
        Pose { r, p }
    }

    /// Tool pose at `q` (radians, one per moving joint), starting from `base`.
    #[inline]
    pub fn forward_from(&self, base: &Pose, q: &[f64]) -> Pose {
        let mut t = *base;
        for (i, j) in self.joints.iter().enumerate() {
            let f = self.joint_frame(i, &t);
            let (s, c) = q[i].sin_cos();
            t = Pose { r: j.axis.rotate_right(&f.r, c, s), p: f.p };
        }
        t.compose(&self.tool)
    }

    /// Tool pose at `q` in the base frame.
    #[inline]
    pub fn forward(&self, q: &[f64]) -> Pose {
        self.forward_from(&Pose::IDENTITY, q)
    }

    /// Tool pose and geometric Jacobian at `q`, starting from `base`. Column i of the
    /// Jacobian is `[z_i × (p_e − p_i); z_i]` (linear rows first), written to `jac`.
    #[inline]
    pub fn jacobian_from(&self, base: &Pose, q: &[f64], data: &mut Data) -> Pose {
        let mut t = *base;
        for (i, j) in self.joints.iter().enumerate() {
            let f = self.joint_frame(i, &t);
            data.axes[i] = mat_vec(&f.r, &j.axis.vector());
            data.points[i] = f.p;
            let (s, c) = q[i].sin_cos();
            t = Pose { r: j.axis.rotate_right(&f.r, c, s), p: f.p };
        }
        let tool = t.compose(&self.tool);
        for i in 0..self.joints.len() {
            let z = data.axes[i];
            let d = [tool.p[0] - data.points[i][0], tool.p[1] - data.points[i][1], tool.p[2] - data.points[i][2]];
            let v = cross(&z, &d);
            data.jac[i] = [v[0], v[1], v[2], z[0], z[1], z[2]];
        }
        tool
    }
}

#[doc(hidden)]
/// `(sin x, cos x)` of [`LANES`] angles at once, in code the compiler vectorises: the
/// angle is reduced by the nearest multiple k of π/2 (two-part Cody–Waite constants), the
/// remainder r ∈ [−π/4, π/4] goes through fdlibm's minimax polynomials for sin and cos, and
/// k mod 4 picks signs and order. Within a few ulp of the standard library for |x| ≤ 10⁵.
#[inline(always)]
pub fn sin_cos_lanes(x: &Lanes) -> (Lanes, Lanes) {
    const PIO2_HI: f64 = 1.570_796_326_734_125_6;
    const PIO2_LO: f64 = 6.077_100_506_506_192e-11;
    const ROUND: f64 = 6_755_399_441_055_744.0;
    const S: [f64; 6] = [
        -1.666_666_666_666_663_2e-1,
        8.333_333_333_322_49e-3,
        -1.984_126_982_985_795e-4,
        2.755_731_370_707_006_8e-6,
        -2.505_076_025_340_686_3e-8,
        1.589_690_995_211_55e-10,
    ];
    const C: [f64; 6] = [
        4.166_666_666_666_66e-2,
        -1.388_888_888_887_411e-3,
        2.480_158_728_947_673e-5,
        -2.755_731_435_139_066_3e-7,
        2.087_572_321_298_175e-9,
        -1.135_964_755_778_819_5e-11,
    ];
    let (mut sin, mut cos) = ([0.0; LANES], [0.0; LANES]);
    for l in 0..LANES {
        // k = the nearest integer to 2x/π by the 1.5·2⁵² trick (plain arithmetic, so it
        // vectorises on any x86-64; |2x/π| ≪ 2⁵¹), and its last two bits from the sum's.
        let t = x[l] * std::f64::consts::FRAC_2_PI + ROUND;
        let k = t - ROUND;
        let r = (x[l] - k * PIO2_HI) - k * PIO2_LO;
        let z = r * r;
        let ps = S[0] + z * (S[1] + z * (S[2] + z * (S[3] + z * (S[4] + z * S[5]))));
        let s = r + r * z * ps;
        let pc = C[0] + z * (C[1] + z * (C[2] + z * (C[3] + z * (C[4] + z * C[5]))));
        let c = (1.0 - 0.5 * z) + z * z * pc;
        let q = t.to_bits() & 3;
        let (a, b) = if q & 1 == 0 { (s, c) } else { (c, s) };
        sin[l] = if q == 0 || q == 1 { a } else { -a };
        cos[l] = if q == 0 || q == 3 { b } else { -b };
    }
    (sin, cos)
}

// ---------------------------------------------------------------------------------------------
// Lane-batched chain: LANES configurations at once.
// ---------------------------------------------------------------------------------------------

#[doc(hidden)]
/// Rigid transforms of [`LANES`] configurations in structure-of-arrays layout: `r[i][j][l]`
/// is entry (i, j) of lane l's rotation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseLanes {
    pub r: [[Lanes; 3]; 3],
    pub p: [Lanes; 3],
}

impl PoseLanes {
    /// `pose` in every lane.
    #[inline(always)]
    pub fn splat(pose: &Pose) -> PoseLanes {
        // Index loops, not `array::map`: inside the hot loops of the AVX-512 copy, `map` was
        // once left as a call into code without those features (a `vzeroupper` per call),
        // which made the positions-only fill 17 % slower.
        let mut out = PoseLanes { r: [[[0.0; LANES]; 3]; 3], p: [[0.0; LANES]; 3] };
        for i in 0..3 {
            for j in 0..3 {
                out.r[i][j] = [pose.r[i][j]; LANES];
            }
            out.p[i] = [pose.p[i]; LANES];
        }
        out
    }

    /// Lane `l` as a [`Pose`].
    #[inline(always)]
    pub fn lane(&self, l: usize) -> Pose {
        Pose { r: self.r.map(|row| row.map(|x| x[l])), p: self.p.map(|x| x[l]) }
    }

    /// `self ← self · b` for a transform `b` shared by every lane; `rotate = false` when
    /// `b.r = I`.
    #[inline(always)]
    fn then(&mut self, b: &Pose, rotate: bool) {
        for i in 0..3 {
            let a = self.r[i];
            for l in 0..LANES {
                self.p[i][l] += a[0][l] * b.p[0] + a[1][l] * b.p[1] + a[2][l] * b.p[2];
            }
            if rotate {
                for j in 0..3 {
                    for l in 0..LANES {
                        self.r[i][j][l] = a[0][l] * b.r[0][j] + a[1][l] * b.r[1][j] + a[2][l] * b.r[2][j];
                    }
                }
            }
        }
    }

    /// `r · a` for a unit vector `a` shared by every lane.
    #[inline(always)]
    pub fn rotate_vector(&self, a: &V3) -> [Lanes; 3] {
        let mut out = [[0.0; LANES]; 3];
        for i in 0..3 {
            for l in 0..LANES {
                out[i][l] = self.r[i][0][l] * a[0] + self.r[i][1][l] * a[1] + self.r[i][2][l] * a[2];
            }
        }
        out
    }

    /// `r ← r · Rot(axis, q)` per lane given `(cos q, sin q)`.
    #[inline(always)]
    fn rotate_right(&mut self, axis: &Axis, c: &Lanes, s: &Lanes) {
        let (i, j) = match axis {
            Axis::X => (1, 2),
            Axis::Y => (2, 0),
            Axis::Z => (0, 1),
            Axis::General(a) => {
                let b = self.r;
                for l in 0..LANES {
                    let rot = rodrigues(a, c[l], s[l]);
                    for row in 0..3 {
                        for col in 0..3 {
                            self.r[row][col][l] = b[row][0][l] * rot[0][col] + b[row][1][l] * rot[1][col] + b[row][2][l] * rot[2][col];
                        }
                    }
                }
                return;
            }
        };
        for row in 0..3 {
            // Through copies: with i and j known only at run time, LLVM could not rule out
            // that the two rows overlap, and left the loop scalar.
            let (bi, bj) = (self.r[row][i], self.r[row][j]);
            let (mut ri, mut rj) = ([0.0; LANES], [0.0; LANES]);
            for l in 0..LANES {
                ri[l] = c[l] * bi[l] + s[l] * bj[l];
                rj[l] = c[l] * bj[l] - s[l] * bi[l];
            }
            (self.r[row][i], self.r[row][j]) = (ri, rj);
        }
    }
}

impl Chain {
    /// Walks the chain for [`LANES`] configurations given the sines and cosines of every moving
    /// joint (`sin[i][l]`, `cos[i][l]`), calling `frame(i, f)` with joint i's frame (after its
    /// origin, before its rotation). Returns the tool poses.
    #[inline(always)]
    fn walk_lanes(&self, base: &Pose, sin: &[Lanes], cos: &[Lanes], mut frame: impl FnMut(usize, &PoseLanes)) -> PoseLanes {
        let mut t = PoseLanes::splat(base);
        for (i, j) in self.joints.iter().enumerate() {
            t.then(&j.origin, !j.pure_translation);
            frame(i, &t);
            t.rotate_right(&j.axis, &cos[i], &sin[i]);
        }
        t.then(&self.tool, self.tool.r != I3);
        t
    }

    /// Tool poses of [`LANES`] configurations given the sines and cosines of every moving
    /// joint (`sin[i][l]`, `cos[i][l]`).
    #[inline(always)]
    pub fn forward_lanes(&self, base: &Pose, sin: &[Lanes], cos: &[Lanes]) -> PoseLanes {
        self.walk_lanes(
            base,
            sin,
            cos,
            #[inline(always)]
            |_, _| {},
        )
    }

    /// Tool poses and geometric Jacobians of [`LANES`] configurations: `cols[i][row][l]` is row
    /// `row` (linear rows first) of column i, `[z_i × (p_e − p_i); z_i]`, of lane l. `cols` has
    /// one entry per moving joint.
    #[inline(always)]
    pub fn jacobian_lanes(&self, base: &Pose, sin: &[Lanes], cos: &[Lanes], cols: &mut [[Lanes; 6]]) -> PoseLanes {
        assert_eq!(cols.len(), self.dof(), "one Jacobian column per moving joint");
        // The joint's point waits in the linear rows until the tool position is known.
        let tool = self.walk_lanes(
            base,
            sin,
            cos,
            #[inline(always)]
            |i, f| {
                // A coordinate axis picks a column (the same bits as the product).
                let z = match self.joints[i].axis {
                    Axis::X => [f.r[0][0], f.r[1][0], f.r[2][0]],
                    Axis::Y => [f.r[0][1], f.r[1][1], f.r[2][1]],
                    Axis::Z => [f.r[0][2], f.r[1][2], f.r[2][2]],
                    Axis::General(a) => f.rotate_vector(&a),
                };
                cols[i] = [f.p[0], f.p[1], f.p[2], z[0], z[1], z[2]];
            },
        );
        for col in cols.iter_mut() {
            for l in 0..LANES {
                let d = [tool.p[0][l] - col[0][l], tool.p[1][l] - col[1][l], tool.p[2][l] - col[2][l]];
                let z = [col[3][l], col[4][l], col[5][l]];
                let v = cross(&z, &d);
                (col[0][l], col[1][l], col[2][l]) = (v[0], v[1], v[2]);
            }
        }
        tool
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An arm with general axes, rotated origins and a rotated tool, and the presets: every
    /// lane of the batched chain equals the scalar chain.
    #[test]
    fn lane_chain_matches_the_scalar_chain() {
        use crate::model::{isometry_xyz_rpy, preset, Joint, JointRange, Model};
        use nalgebra::{Unit, Vector3};
        let axes = [[0.0, 0.0, 1.0], [0.3, -0.5, 0.81], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-0.2, 0.9, 0.1]];
        let joints = axes
            .iter()
            .enumerate()
            .map(|(i, a)| Joint {
                name: format!("j{i}"),
                number: crate::JointNumber(i + 1),
                origin: isometry_xyz_rpy([0.1 * i as f64, 0.4, -0.2], [0.3 * i as f64, -0.2, 0.7]),
                axis: Unit::new_normalize(Vector3::new(a[0], a[1], a[2])),
                limits: JointRange::new(-3.0, 3.0),
            })
            .collect();
        let odd = Model::new("odd", joints, isometry_xyz_rpy([0.0, 0.1, 0.5], [0.2, 0.4, -0.3])).unwrap();
        let base = Pose::from_isometry(&isometry_xyz_rpy([0.5, -0.3, 0.2], [0.1, 0.2, 0.3]));
        for model in [odd, preset("ssrms-5m").unwrap(), preset("ssrms-5m").unwrap().locked_at(crate::JointNumber(3), 0.7).unwrap()] {
            let chain = Chain::new(&model);
            let n = chain.dof();
            let q: Vec<Lanes> = (0..n).map(|i| std::array::from_fn(|l| -2.5 + 0.37 * (i * LANES + l) as f64)).collect();
            let (sin, cos): (Vec<Lanes>, Vec<Lanes>) = q.iter().map(sin_cos_lanes).unzip();
            let mut cols = vec![[[0.0; LANES]; 6]; n];
            let tool = chain.jacobian_lanes(&base, &sin, &cos, &mut cols);
            assert_eq!(chain.forward_lanes(&base, &sin, &cos), tool);
            let mut data = Data::new(&chain);
            for l in 0..LANES {
                let qs: Vec<f64> = q.iter().map(|x| x[l]).collect();
                let pose = chain.jacobian_from(&base, &qs, &mut data);
                let lane = tool.lane(l);
                for i in 0..3 {
                    assert!((lane.p[i] - pose.p[i]).abs() < 1e-13, "{}: position", model.name);
                    for j in 0..3 {
                        assert!((lane.r[i][j] - pose.r[i][j]).abs() < 1e-13, "{}: rotation", model.name);
                    }
                }
                for (c, col) in data.jac.iter().enumerate() {
                    for r in 0..6 {
                        assert!((cols[c][r][l] - col[r]).abs() < 1e-13, "{}: J[{r}][{c}]", model.name);
                    }
                }
            }
        }
    }

    #[test]
    fn sin_cos_lanes_match_the_standard_library() {
        let mut worst: f64 = 0.0;
        for i in 0..200_000 {
            let base = -60.0 + i as f64 * 6e-4;
            let x: Lanes = std::array::from_fn(|l| base + l as f64 * 7.3e-5);
            let (s, c) = sin_cos_lanes(&x);
            for l in 0..LANES {
                let (es, ec) = x[l].sin_cos();
                worst = worst.max((s[l] - es).abs()).max((c[l] - ec).abs());
            }
        }
        assert!(worst <= 4.0 * f64::EPSILON, "worst absolute difference {worst:e}");
        let (s, c) = sin_cos_lanes(&[0.0, std::f64::consts::FRAC_PI_2, std::f64::consts::PI, -std::f64::consts::PI, 1e5, -1e5, 3.0, -0.5]);
        assert_eq!((s[0], c[0]), (0.0, 1.0));
        assert!((s[1] - 1.0).abs() < 1e-16 && c[1].abs() < 1e-16);
        assert!((s[4] - 1e5f64.sin()).abs() < 1e-11 && (c[5] - 1e5f64.cos()).abs() < 1e-11);
    }
}

/// Per-thread scratch for [`Chain`]: joint axes and points in the base frame and the Jacobian
/// columns. Allocated once, reused for every configuration.
#[derive(Clone, Debug)]
pub struct Data {
    /// Joint axes in the base frame.
    pub axes: Vec<V3>,
    /// Points on the joint axes in the base frame.
    pub points: Vec<V3>,
    /// Jacobian columns: `jac[i]` is column i, linear part first.
    pub jac: Vec<[f64; 6]>,
}

impl Data {
    /// Scratch sized for `chain`.
    pub fn new(chain: &Chain) -> Data {
        let n = chain.dof();
        Data { axes: vec![[0.0; 3]; n], points: vec![[0.0; 3]; n], jac: vec![[0.0; 6]; n] }
    }
}

/// Tool pose of `model` at `q` (radians).
pub fn forward_kinematics(model: &Model, q: &[f64]) -> Isometry3<f64> {
    Chain::new(model).forward(q).to_isometry()
}

/// The 6 × D_f geometric Jacobian of `model` at `q` (radians), base frame, tool origin.
pub fn jacobian(model: &Model, q: &[f64]) -> DMatrix<f64> {
    let chain = Chain::new(model);
    let mut data = Data::new(&chain);
    chain.jacobian_from(&Pose::IDENTITY, q, &mut data);
    DMatrix::from_fn(6, chain.dof(), |r, c| data.jac[c][r])
}
