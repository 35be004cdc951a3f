//! The robot model: an immutable serial chain of revolute joints.
//!
//! Every importer (DH tables, URDF, the built-in presets) produces this one representation.
//! Each moving joint carries a fixed `origin` transform from the previous joint frame and a
//! unit `axis` in its own frame; the joint transform is `origin · Rot(axis, q)`. Locking a
//! joint folds `origin · Rot(axis, angle)` into the next joint's origin (or the tool), so a
//! locked model is just a shorter chain. Joint numbers (1-based, as in the paper's J1…Jn)
//! always refer to the chain as it was imported.

mod dh;
mod presets;
mod urdf;

pub use dh::{load_dh_json, load_dh_str, DhConvention};
pub use presets::{preset, PRESETS};
pub use urdf::load_urdf_str;

use crate::error::{Error, Result};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};
use serde::Serialize;
use std::path::Path;

/// How far (radians) a range's width may be from a whole turn and still count as one: a
/// micro-radian, so that ±π written with seven digits in a URDF still closes the circle.
pub const FULL_TURN_TOLERANCE: f64 = 1e-6;

/// A joint's number in the chain as imported: 1-based, the paper's J1…Jn, and kept across
/// locking. (A position in [`Model::joints`], the moving joints, is a plain `usize` index.)
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(transparent)]
pub struct JointNumber(pub usize);

impl JointNumber {
    /// The number, 1-based.
    pub fn get(self) -> usize {
        self.0
    }
}

impl std::str::FromStr for JointNumber {
    type Err = String;

    /// Parses a joint number: an integer from 1.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim().parse::<usize>() {
            Ok(n) if n >= 1 => Ok(JointNumber(n)),
            _ => Err(format!("`{s}` is not a joint number (joints are numbered from 1)")),
        }
    }
}

impl std::fmt::Display for JointNumber {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// The most joints a model may have: far more than any arm, few enough that every per-joint
/// table stays small.
pub const MAX_JOINTS: usize = 64;
/// The largest offset (m) a model may hold: a million times a space arm's links would make the
/// grids' and kernels' arithmetic meaningless long before.
pub const MAX_LENGTH_M: f64 = 1e4;
/// The largest joint-limit magnitude (radians, two turns): the lane sine and cosine are exact
/// only for moderate arguments.
pub const MAX_ANGLE: f64 = 2.0 * std::f64::consts::TAU;

/// A closed interval of joint travel in radians. Unwrapped: a range may exceed one turn.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct JointRange {
    /// Lower bound, radians.
    pub min: f64,
    /// Upper bound, radians.
    pub max: f64,
}

impl JointRange {
    /// A range in radians; `min > max` or non-finite bounds are rejected by the callers that
    /// parse user input, so this constructor only asserts in debug builds.
    pub fn new(min: f64, max: f64) -> Self {
        debug_assert!(min <= max && min.is_finite() && max.is_finite());
        JointRange { min, max }
    }

    /// A range given in degrees.
    pub fn from_degrees(min: f64, max: f64) -> Self {
        JointRange::new(min.to_radians(), max.to_radians())
    }

    /// max − min, radians.
    pub fn width(&self) -> f64 {
        self.max - self.min
    }

    /// True when the range covers at least one full turn (within [`FULL_TURN_TOLERANCE`]).
    pub fn is_full_turn(&self) -> bool {
        self.width() >= std::f64::consts::TAU - FULL_TURN_TOLERANCE
    }

    /// True when the range is exactly one turn (within [`FULL_TURN_TOLERANCE`]): its ends are
    /// the same physical angle, so a sweep drops the end that repeats the start and a run of
    /// admissible angles may wrap around.
    pub fn is_one_turn(&self) -> bool {
        (self.width() - std::f64::consts::TAU).abs() <= FULL_TURN_TOLERANCE
    }

    /// Whether `q` lies inside, to 1e-12 rad.
    pub fn contains(&self, q: f64) -> bool {
        q >= self.min - 1e-12 && q <= self.max + 1e-12
    }

    /// `[min, max]` in degrees.
    pub fn degrees(&self) -> [f64; 2] {
        [self.min.to_degrees(), self.max.to_degrees()]
    }
}

/// One moving revolute joint of a chain.
#[derive(Clone, Debug)]
pub struct Joint {
    /// Name, from the file (a DH row without one is `joint{n}`).
    pub name: String,
    /// Position in the chain as imported (J1…Jn), kept across locking.
    pub number: JointNumber,
    /// Fixed transform from the previous joint frame (or the base) to this joint's frame.
    pub origin: Isometry3<f64>,
    /// Rotation axis in this joint's frame.
    pub axis: Unit<Vector3<f64>>,
    /// Physical limits.
    pub limits: JointRange,
}

/// A joint that has been locked and folded into the fixed transforms.
#[derive(Clone, Debug, Serialize)]
pub struct LockedJoint {
    /// Chain number.
    pub number: JointNumber,
    /// Name.
    pub name: String,
    /// Lock angle in radians.
    pub angle: f64,
    /// The chain's last joint, locked with its axis through the tool origin (a tool roll): the
    /// lock only turns the tool about its roll axis, which moves no position, no Jacobian
    /// column and no orientation measure (see [`Model::tool_roll_lock`]).
    #[serde(skip)]
    pub tool_roll: bool,
}

/// An immutable serial chain. Cheap to clone, `Send + Sync`, shared by all threads.
#[derive(Clone, Debug)]
pub struct Model {
    /// Name (the preset's, or from the file).
    pub(crate) name: String,
    /// Moving joints in chain order.
    pub(crate) joints: Vec<Joint>,
    /// Fixed transform from the last moving joint's frame to the tool frame.
    pub(crate) tool: Isometry3<f64>,
    /// Joints locked so far, in the order they were locked.
    pub(crate) locked: Vec<LockedJoint>,
    /// Number of joints of the chain as imported (moving + locked).
    pub(crate) chain_len: usize,
    /// The imported chain's last joint axis in the tool frame: the tool's roll axis, used to
    /// lay out the orientation partition (docs/DEFINITIONS.md §6). Unchanged by locking.
    pub(crate) roll_axis: Unit<Vector3<f64>>,
}

impl Model {
    /// Builds a model and checks it: at least one joint, unit axes, ordered finite limits.
    pub fn new(name: impl Into<String>, joints: Vec<Joint>, tool: Isometry3<f64>) -> Result<Self> {
        let name = name.into();
        if joints.is_empty() {
            return Err(Error::invalid(&name, "joints", "[]", "a model needs at least one joint"));
        }
        if joints.len() > MAX_JOINTS {
            return Err(Error::invalid(&name, "joints", joints.len(), format!("a model has at most {MAX_JOINTS} joints")));
        }
        let length = |ctx: &str, field: &str, v: &Vector3<f64>| {
            if v.iter().all(|x| x.is_finite() && x.abs() <= MAX_LENGTH_M) {
                Ok(())
            } else {
                Err(Error::invalid(
                    ctx,
                    field,
                    format!("[{}, {}, {}]", v.x, v.y, v.z),
                    format!("offsets must be finite and at most {MAX_LENGTH_M} m"),
                ))
            }
        };
        for j in &joints {
            let ctx = format!("{}: joint {} ({})", name, j.number, j.name);
            let deg = format!("{:?}", j.limits.degrees());
            if !(j.limits.min.is_finite() && j.limits.max.is_finite()) {
                return Err(Error::invalid(ctx, "limits", deg, "limits must be finite"));
            }
            if j.limits.min > j.limits.max {
                return Err(Error::invalid(ctx, "limits", deg, "min > max"));
            }
            if j.limits.min.abs().max(j.limits.max.abs()) > MAX_ANGLE {
                return Err(Error::invalid(ctx, "limits", deg, format!("joint limits lie within ±{}°", MAX_ANGLE.to_degrees())));
            }
            length(&ctx, "origin", &j.origin.translation.vector)?;
        }
        length(&format!("{name}: tool"), "xyz", &tool.translation.vector)?;
        let chain_len = joints.len();
        let last = joints.last().expect("checked non-empty");
        let roll_axis = Unit::new_normalize(tool.rotation.inverse() * last.axis.into_inner());
        Ok(Model { name, joints, tool, locked: Vec::new(), chain_len, roll_axis })
    }

    /// The model's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The moving joints, in chain order.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// The fixed transform from the last moving joint's frame to the tool frame.
    pub fn tool(&self) -> &Isometry3<f64> {
        &self.tool
    }

    /// The joints locked so far, in the order they were locked.
    pub fn locked(&self) -> &[LockedJoint] {
        &self.locked
    }

    /// Number of joints of the chain as imported (moving and locked): joint numbers run from
    /// 1 to this.
    pub fn chain_len(&self) -> usize {
        self.chain_len
    }

    /// The moving joint with chain number `number`, if it still moves.
    pub fn joint(&self, number: JointNumber) -> Option<&Joint> {
        self.joints.iter().find(|j| j.number == number)
    }

    /// Number of moving joints, the paper's D_f.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Position in `joints` of the moving joint with chain number `number`.
    pub fn moving_index(&self, number: JointNumber) -> Option<usize> {
        self.joints.iter().position(|j| j.number == number)
    }

    /// Physical limits of the moving joints, in chain order.
    pub fn physical_limits(&self) -> Vec<JointRange> {
        self.joints.iter().map(|j| j.limits).collect()
    }

    /// Checks that `number` names a joint of the chain that still moves.
    pub fn check_moving(&self, number: JointNumber, context: &str) -> Result<usize> {
        if let Some(i) = self.moving_index(number) {
            return Ok(i);
        }
        let reason = if number == JointNumber(0) || number > JointNumber(self.chain_len) {
            format!("the model `{}` has joints 1 to {}", self.name, self.chain_len)
        } else {
            format!("joint {number} is already locked")
        };
        Err(Error::invalid(context, "joint", number, reason))
    }

    /// A new model with joint `number` locked at `angle` (radians), folded into the fixed
    /// transforms. The angle need not lie inside the joint's limits (a failure may happen
    /// anywhere); callers warn about that.
    pub fn locked_at(&self, number: JointNumber, angle: f64) -> Result<Model> {
        let i = self.check_moving(number, "lock")?;
        if !angle.is_finite() {
            return Err(Error::invalid("lock", "angle", angle, "the lock angle must be finite"));
        }
        if self.dof() == 1 {
            return Err(Error::invalid(
                "lock",
                "joint",
                number,
                "it is the last moving joint: an arm with no moving joint has no workspace to analyse",
            ));
        }
        let tool_roll = number == JointNumber(self.chain_len) && self.is_tool_roll(i);
        let mut m = self.clone();
        let j = m.joints.remove(i);
        let fixed = j.origin * UnitQuaternion::from_axis_angle(&j.axis, angle);
        match m.joints.get_mut(i) {
            Some(next) => next.origin = fixed * next.origin,
            None => m.tool = fixed * m.tool,
        }
        m.locked.push(LockedJoint { number, name: j.name, angle, tool_roll });
        Ok(m)
    }

    /// Whether moving joint `i` is a tool roll: the last moving joint, with its axis through
    /// the tool origin. It then moves neither the tool point nor any other joint's Jacobian
    /// column, and turns the reachable orientations by one fixed rotation.
    pub fn is_tool_roll(&self, i: usize) -> bool {
        if i + 1 != self.dof() {
            return false;
        }
        let p = self.tool.translation.vector;
        let scale = 1.0 + p.abs().sum();
        self.joints[i].axis.into_inner().cross(&p).iter().all(|v| v.abs() <= 1e-12 * scale)
    }

    /// The angle of a tool-roll lock (0 without one). The orientation partition turns with it
    /// (workspace::Frame), so that a tool roll locked at any angle gives the same figures as
    /// at 0 to rounding, not only in the limit of many samples.
    pub fn tool_roll_lock(&self) -> f64 {
        self.locked.iter().find(|l| l.tool_roll).map_or(0.0, |l| l.angle)
    }

    /// Puts `[min, max]` (radians) in place of moving joint `number`'s entry of `ranges` (the
    /// ranges of the moving joints, e.g. [`Model::physical_limits`]); `context` names the
    /// override in errors. Returns whether the range lies inside the joint's physical limits
    /// (a front end warns when it does not).
    pub fn set_range(&self, ranges: &mut [JointRange], number: JointNumber, min: f64, max: f64, context: &str) -> Result<bool> {
        let i = self.check_moving(number, context)?;
        if !(min.is_finite() && max.is_finite() && min <= max) {
            return Err(Error::invalid(context, "limits", format!("[{min}, {max}]"), "need finite min ≤ max"));
        }
        let phys = self.joints[i].limits;
        ranges[i] = JointRange::new(min, max);
        Ok(min >= phys.min - 1e-9 && max <= phys.max + 1e-9)
    }

    /// Locks several joints, given as (number, radians).
    pub fn locked_all(&self, locks: &[(JointNumber, f64)]) -> Result<Model> {
        let mut m = self.clone();
        for &(n, a) in locks {
            m = m.locked_at(n, a)?;
        }
        Ok(m)
    }

    /// Sum of the fixed offsets after the first joint's origin: an upper bound of the distance
    /// from the first joint to the tool.
    pub fn link_length_sum(&self) -> f64 {
        self.joints.iter().skip(1).map(|j| j.origin.translation.vector.norm()).sum::<f64>() + self.tool.translation.vector.norm()
    }

    /// True when the first moving joint is a full turn of rotation with nothing moving before
    /// it, so every workspace is a solid of revolution about its axis (docs/DEFINITIONS.md §6).
    pub fn is_axisymmetric(&self, ranges: &[JointRange]) -> bool {
        ranges.first().is_some_and(|r| r.is_full_turn())
    }
}

/// One moving joint as reported.
#[derive(Clone, Debug, Serialize)]
pub struct JointSummary {
    /// Chain number.
    pub number: JointNumber,
    /// Name.
    pub name: String,
    /// Rotation axis in the joint frame.
    pub axis: [f64; 3],
    /// Origin offset from the previous frame, metres.
    pub origin_xyz_m: [f64; 3],
    /// Origin rotation from the previous frame, URDF roll-pitch-yaw in degrees.
    pub origin_rpy_deg: [f64; 3],
    /// Physical limits.
    #[serde(rename = "limits_deg", serialize_with = "crate::units::range_deg")]
    pub limits: JointRange,
}

/// A locked joint as reported.
#[derive(Clone, Debug, Serialize)]
pub struct LockSummary {
    /// Chain number.
    pub number: JointNumber,
    /// Name.
    pub name: String,
    /// Lock angle.
    #[serde(rename = "angle_deg", serialize_with = "crate::units::deg")]
    pub angle: f64,
}

/// A model's whole geometry as reported (`model show`, `results.json`).
#[derive(Clone, Debug, Serialize)]
pub struct ModelSummary {
    /// Name.
    pub name: String,
    /// D_f.
    pub dof: usize,
    /// The moving joints.
    pub joints: Vec<JointSummary>,
    /// The locked joints, in the order they were locked.
    pub locked: Vec<LockSummary>,
    /// Tool offset from the last moving joint's frame, metres.
    pub tool_xyz_m: [f64; 3],
    /// Tool rotation, roll-pitch-yaw in degrees.
    pub tool_rpy_deg: [f64; 3],
}

/// URDF roll-pitch-yaw of an isometry's rotation, degrees.
pub fn rpy_degrees(iso: &Isometry3<f64>) -> [f64; 3] {
    let (r, p, y) = iso.rotation.euler_angles();
    [r.to_degrees(), p.to_degrees(), y.to_degrees()]
}

impl ModelSummary {
    /// The summary of `model`.
    pub fn of(model: &Model) -> Self {
        let xyz = |v: &Vector3<f64>| [v.x, v.y, v.z];
        ModelSummary {
            name: model.name.clone(),
            dof: model.dof(),
            joints: model
                .joints
                .iter()
                .map(|j| JointSummary {
                    number: j.number,
                    name: j.name.clone(),
                    axis: xyz(&j.axis),
                    origin_xyz_m: xyz(&j.origin.translation.vector),
                    origin_rpy_deg: rpy_degrees(&j.origin),
                    limits: j.limits,
                })
                .collect(),
            locked: model.locked.iter().map(|l| LockSummary { number: l.number, name: l.name.clone(), angle: l.angle }).collect(),
            tool_xyz_m: xyz(&model.tool.translation.vector),
            tool_rpy_deg: rpy_degrees(&model.tool),
        }
    }
}

/// Builds an isometry from a translation and URDF roll-pitch-yaw (fixed axes x, y, z; radians).
pub fn isometry_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    let rot = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
    Isometry3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), UnitQuaternion::from_rotation_matrix(&rot))
}

/// Checks a 3-vector axis from a file and normalises it.
pub(crate) fn unit_axis(v: [f64; 3], context: &str) -> Result<Unit<Vector3<f64>>> {
    let vec = Vector3::from(v);
    if !vec.iter().all(|x| x.is_finite()) {
        return Err(Error::invalid(context, "axis", format!("{v:?}"), "must be finite"));
    }
    let n = vec.norm();
    if n < 1e-9 {
        return Err(Error::invalid(context, "axis", format!("{v:?}"), "the axis must not be zero"));
    }
    Ok(Unit::new_normalize(vec))
}

/// Rotation part of an isometry as a matrix.
pub fn rotation_matrix(iso: &Isometry3<f64>) -> Matrix3<f64> {
    *iso.rotation.to_rotation_matrix().matrix()
}

/// Loads a model from `--model`: a preset name, a `.toml` DH table or a `.urdf` file
/// (`tip` selects the URDF chain's end link).
pub fn load(spec: &str, tip: Option<&str>) -> Result<Model> {
    let lower = spec.to_ascii_lowercase();
    let is_urdf = lower.ends_with(".urdf");
    if let Some(t) = tip.filter(|_| !is_urdf) {
        return Err(Error::invalid("model", "tip", t, "a tip link only applies to URDF models"));
    }
    if !is_urdf && !lower.ends_with(".toml") {
        return preset(spec);
    }
    let path = Path::new(spec);
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    if is_urdf {
        load_urdf_str(&text, path, tip)
    } else {
        load_dh_str(&text, path)
    }
}

/// Checks that every number of a file field is finite.
pub(crate) fn finite(values: &[f64], context: &str, field: &str) -> Result<()> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::invalid(context, field, format!("{values:?}"), "must be finite"))
    }
}
