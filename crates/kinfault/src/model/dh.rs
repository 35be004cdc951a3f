//! Denavit–Hartenberg tables in TOML, standard (Denavit–Hartenberg) or modified (Craig).
//!
//! Standard: `A_i = Rz(θ_i + q_i) Tz(d_i) Tx(a_i) Rx(α_i)`; the joint rotates about z of the
//! previous frame, so joint i's origin is the fixed part of link i−1 and the last link's
//! fixed part goes into the tool. Modified: `A_i = Rx(α_i) Tx(a_i) Rz(θ_i) Tz(d_i) Rz(q_i)`
//! (row i holds Craig's α_{i−1}, a_{i−1}, d_i, θ_i), already of the form `origin · Rot(z, q)`.

use super::{finite, isometry_xyz_rpy, unit_axis, Joint, JointRange, Model};
use crate::error::{Error, Result};
use crate::units::AngleUnit;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;
use std::path::Path;

/// Which Denavit–Hartenberg convention a table uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DhConvention {
    /// Standard (distal) DH: Rot_z(θ) Trans_z(d) Trans_x(a) Rot_x(α).
    Standard,
    /// Modified (proximal, Craig) DH: Rot_x(α) Trans_x(a) Rot_z(θ) Trans_z(d).
    Modified,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DhFile {
    name: String,
    convention: String,
    joints: Vec<DhRow>,
    tool: Option<ToolRow>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DhRow {
    name: Option<String>,
    a: f64,
    alpha: f64,
    d: f64,
    #[serde(default)]
    theta: f64,
    limits: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ToolRow {
    #[serde(default)]
    xyz: [f64; 3],
    #[serde(default)]
    rpy: [f64; 3],
}

fn rot_z(t: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&Vector3::z_axis(), t))
}
fn rot_x(t: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&Vector3::x_axis(), t))
}
fn trans(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::translation(x, y, z)
}

/// Parses a DH table; `path` only names the file in errors.
pub fn load_dh_str(text: &str, path: &Path) -> Result<Model> {
    let file: DhFile = toml::from_str(text)
        .map_err(|e| Error::Parse { path: path.to_path_buf(), message: e.to_string().trim_end().replace('\n', " ") })?;
    dh_model(&file, &path.display().to_string(), AngleUnit::Degrees)
}

/// Parses a DH table given as JSON with the fields of the TOML file (`name`, `convention`,
/// `joints`, `tool`) and its angles (α, θ, limits, the tool's rpy) in `unit`: how the Python
/// package hands over `Model.from_dh`. `context` names the table in errors.
pub fn load_dh_json(text: &str, context: &str, unit: AngleUnit) -> Result<Model> {
    let file: DhFile = serde_json::from_str(text).map_err(|e| Error::Parse { path: context.into(), message: e.to_string() })?;
    dh_model(&file, context, unit)
}

fn dh_model(file: &DhFile, ctx_file: &str, unit: AngleUnit) -> Result<Model> {
    let ctx_file = ctx_file.to_string();
    let convention = match file.convention.as_str() {
        "standard" => DhConvention::Standard,
        "modified" => DhConvention::Modified,
        other => return Err(Error::invalid(ctx_file, "convention", format!("\"{other}\""), "expected \"standard\" or \"modified\"")),
    };
    if file.joints.is_empty() {
        return Err(Error::invalid(ctx_file, "joints", "[]", "a model needs at least one [[joints]] entry"));
    }
    let z = unit_axis([0.0, 0.0, 1.0], &ctx_file)?;
    let mut joints = Vec::with_capacity(file.joints.len());
    // Standard DH: the fixed part of the previous row becomes this joint's origin.
    let mut carry = Isometry3::identity();
    for (i, row) in file.joints.iter().enumerate() {
        let number = i + 1;
        let ctx = format!("{ctx_file}: joints[{number}]");
        finite(&[row.a, row.alpha, row.d, row.theta], &ctx, "a/alpha/d/theta")?;
        if row.limits.len() != 2 {
            return Err(Error::invalid(ctx, "limits", format!("{:?}", row.limits), format!("expected [min, max] in {}", unit.name())));
        }
        finite(&row.limits, &ctx, "limits")?;
        if row.limits[0] > row.limits[1] {
            return Err(Error::invalid(ctx, "limits", format!("{:?}", row.limits), "min > max"));
        }
        let (alpha, theta) = (unit.to_radians(row.alpha), unit.to_radians(row.theta));
        let fixed_link = rot_z(theta) * trans(0.0, 0.0, row.d) * trans(row.a, 0.0, 0.0) * rot_x(alpha);
        let origin = match convention {
            DhConvention::Standard => std::mem::replace(&mut carry, fixed_link),
            DhConvention::Modified => rot_x(alpha) * trans(row.a, 0.0, 0.0) * rot_z(theta) * trans(0.0, 0.0, row.d),
        };
        joints.push(Joint {
            name: row.name.clone().unwrap_or_else(|| format!("joint{number}")),
            number: super::JointNumber(number),
            origin,
            axis: z,
            limits: JointRange::new(unit.to_radians(row.limits[0]), unit.to_radians(row.limits[1])),
        });
    }
    let tool = match &file.tool {
        Some(t) => {
            finite(&t.xyz, &format!("{ctx_file}: tool"), "xyz")?;
            finite(&t.rpy, &format!("{ctx_file}: tool"), "rpy")?;
            isometry_xyz_rpy(t.xyz, t.rpy.map(|a| unit.to_radians(a)))
        }
        None => Isometry3::identity(),
    };
    let tool = match convention {
        DhConvention::Standard => carry * tool,
        DhConvention::Modified => tool,
    };
    Model::new(file.name.clone(), joints, tool).map_err(|e| e.in_file(&ctx_file))
}
