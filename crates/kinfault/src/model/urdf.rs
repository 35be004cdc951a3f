//! URDF import through `urdf-rs`: the chain from the root link to a tip link.
//!
//! Fixed joints fold into the next joint's origin (or the tool); joints off the root–tip path
//! are ignored. Continuous joints are supported as revolute joints with one turn of travel
//! (−180°…180°), so sweeps and samples see a finite range. Prismatic, planar, floating and
//! spherical joints and mimic joints on the path are refused: the toolkit's indices and
//! sweeps are defined for revolute chains (docs/DEFINITIONS.md §2).

use super::{finite, isometry_xyz_rpy, unit_axis, Joint, JointRange, Model};
use crate::error::{Error, Result};
use nalgebra::Isometry3;
use std::collections::{HashMap, HashSet};
use std::path::Path;
use urdf_rs::JointType;

/// Parses a URDF document; `path` names the file in errors, `tip` picks the end link.
pub fn load_urdf_str(text: &str, path: &Path, tip: Option<&str>) -> Result<Model> {
    let file = path.display().to_string();
    let robot = urdf_rs::read_from_string(text)
        .map_err(|e| Error::Parse { path: path.to_path_buf(), message: urdf_message(&e.to_string(), text) })?;
    let links: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
    let link_set: HashSet<&str> = links.iter().copied().collect();
    let mut parent_of: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    for j in &robot.joints {
        for end in [&j.parent.link, &j.child.link] {
            if !link_set.contains(end.as_str()) {
                return Err(Error::invalid(format!("{file}: joint `{}`", j.name), "parent/child", end, "no link of that name"));
            }
        }
        if parent_of.insert(j.child.link.as_str(), j).is_some() {
            return Err(Error::invalid(file, "link", &j.child.link, "is the child of two joints"));
        }
    }
    let roots: Vec<&str> = links.iter().copied().filter(|l| !parent_of.contains_key(l)).collect();
    if roots.len() != 1 {
        // None: every link is some joint's child, so the joints form a cycle.
        let found = if roots.is_empty() { "none (the joints form a cycle)".to_string() } else { roots.join(", ") };
        return Err(Error::invalid(file, "root link", found, "a URDF must have exactly one root link"));
    }
    let parents: HashSet<&str> = robot.joints.iter().map(|j| j.parent.link.as_str()).collect();
    let tip = match tip {
        Some(t) if link_set.contains(t) => t,
        Some(t) => return Err(Error::invalid(format!("{file}: --tip"), "tip", t, format!("not a link (links: {})", links.join(", ")))),
        None => {
            let leaves: Vec<&str> = links.iter().copied().filter(|l| !parents.contains(l)).collect();
            match leaves.as_slice() {
                [one] => *one,
                _ => {
                    return Err(Error::invalid(
                        file,
                        "tip",
                        "(none given)",
                        format!("the tree branches; choose the chain's end with --tip (leaf links: {})", leaves.join(", ")),
                    ))
                }
            }
        }
    };
    // Walk up from the tip, then turn the path root-first.
    let mut path_joints = Vec::new();
    let mut link = tip;
    while let Some(j) = parent_of.get(link) {
        if path_joints.len() >= robot.joints.len() {
            return Err(Error::invalid(file, "tip", tip, "the joints above this link form a cycle: a URDF must be a tree"));
        }
        path_joints.push(*j);
        link = j.parent.link.as_str();
    }
    path_joints.reverse();

    let mut joints = Vec::new();
    let mut carry = Isometry3::identity();
    for j in path_joints {
        let ctx = format!("{file}: joint `{}`", j.name);
        finite(&j.origin.xyz.0, &ctx, "origin xyz")?;
        finite(&j.origin.rpy.0, &ctx, "origin rpy")?;
        let origin = carry * isometry_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0);
        let limits = match j.joint_type {
            JointType::Fixed => {
                carry = origin;
                continue;
            }
            JointType::Revolute => {
                finite(&[j.limit.lower, j.limit.upper], &ctx, "limit")?;
                if j.limit.lower > j.limit.upper {
                    return Err(Error::invalid(ctx, "limit", format!("[{}, {}]", j.limit.lower, j.limit.upper), "lower > upper"));
                }
                // urdf-rs reads a missing <limit> as [0, 0]: a joint that cannot move is no revolute joint.
                if j.limit.lower == 0.0 && j.limit.upper == 0.0 {
                    return Err(Error::invalid(
                        ctx,
                        "limit",
                        "[0, 0]",
                        "a revolute joint needs <limit lower=… upper=…> with some travel (missing, or zero: make it a fixed joint)",
                    ));
                }
                JointRange::new(j.limit.lower, j.limit.upper)
            }
            JointType::Continuous => JointRange::from_degrees(-180.0, 180.0),
            ref other => {
                return Err(Error::invalid(
                    ctx,
                    "type",
                    format!("{other:?}").to_lowercase(),
                    "only revolute, continuous and fixed joints are supported",
                ))
            }
        };
        if let Some(m) = &j.mimic {
            return Err(Error::invalid(ctx, "mimic", &m.joint, "mimic joints are not supported"));
        }
        joints.push(Joint {
            name: j.name.clone(),
            number: super::JointNumber(joints.len() + 1),
            origin,
            axis: unit_axis(j.axis.xyz.0, &ctx)?,
            limits,
        });
        carry = Isometry3::identity();
    }
    if joints.is_empty() {
        return Err(Error::invalid(file, "tip", tip, "no revolute joint between the root and this link"));
    }
    let name = if robot.name.is_empty() { file.clone() } else { robot.name.clone() };
    Model::new(name, joints, carry).map_err(|e| e.in_file(&file))
}

/// The parser's message, with a hint where it gives none: a document that ends early
/// (truncated) reports no position of its own.
fn urdf_message(e: &str, text: &str) -> String {
    let e = e.trim().replace('\n', " ");
    if e.contains("No elements found") || e.contains("Unexpected end") || e.contains("unexpected end") {
        format!(
            "invalid URDF: the document ends before its elements do (line {}: is the file truncated?): {e}",
            text.lines().count().max(1)
        )
    } else {
        format!("invalid URDF: {e}")
    }
}
