//! Built-in arms (docs/MODELS.md §4): URDF-style chains of pure offsets and axes.

use super::{Joint, JointRange, Model};
use crate::error::{Error, Result};
use nalgebra::{Isometry3, Vector3};

/// Names accepted by `--model`.
pub const PRESETS: &[&str] = &["ssrms", "ssrms-5m"];

const NAMES: [&str; 7] = ["shoulder roll", "shoulder yaw", "shoulder pitch", "elbow pitch", "wrist pitch", "wrist yaw", "wrist roll"];

/// (offset, axis) per joint, then the tool offset, then the symmetric limit in degrees.
type Layout = ([([f64; 3], char); 7], [f64; 3], f64);

const SSRMS: Layout = (
    [
        ([1.3589, 0.0, 0.0], 'x'),
        ([0.0, 0.0, 0.7026], 'z'),
        ([0.0, -0.5692, 0.0], 'y'),
        ([7.11, -0.475, 0.0], 'y'),
        ([7.11, 0.0, 0.0], 'y'),
        ([0.0, -0.5692, 0.0], 'z'),
        ([0.0, 0.0, -0.7026], 'x'),
    ],
    [1.3589, 0.0, 0.0],
    270.0,
);

const SSRMS_5M: Layout = (
    [
        ([0.0, 0.0, 0.0], 'x'),
        ([0.0, 0.0, 0.5], 'z'),
        ([0.0, -0.5, 0.0], 'y'),
        ([5.0, 0.0, 0.0], 'y'),
        ([5.0, 0.0, 0.0], 'y'),
        ([0.0, -0.5, 0.0], 'z'),
        ([0.0, 0.0, -0.5], 'x'),
    ],
    [0.6, 0.0, 0.0],
    180.0,
);

/// The preset called `name`.
pub fn preset(name: &str) -> Result<Model> {
    let layout = match name {
        "ssrms" => &SSRMS,
        "ssrms-5m" => &SSRMS_5M,
        _ => return Err(Error::UnknownPreset { name: name.to_string(), available: PRESETS.join(", ") }),
    };
    let (rows, tool, limit) = layout;
    let joints = rows
        .iter()
        .enumerate()
        .map(|(i, (xyz, axis))| Joint {
            name: NAMES[i].to_string(),
            number: super::JointNumber(i + 1),
            origin: Isometry3::translation(xyz[0], xyz[1], xyz[2]),
            axis: match axis {
                'x' => Vector3::x_axis(),
                'y' => Vector3::y_axis(),
                _ => Vector3::z_axis(),
            },
            limits: JointRange::from_degrees(-limit, *limit),
        })
        .collect();
    Model::new(name, joints, Isometry3::translation(tool[0], tool[1], tool[2]))
}
