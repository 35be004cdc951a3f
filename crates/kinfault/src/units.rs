//! The one boundary between radians and degrees: serde adapters that write an angle kept in
//! radians inside the library as degrees in JSON (fields so written carry `_deg` in their
//! name), and the schema version every document carries.

use crate::model::JointRange;
use serde::ser::{SerializeSeq, Serializer};

/// Version of the JSON schema of `results.json`, `tolerance.json` and every `--json` output
/// (docs/RESULTS.md). Raised when a field changes meaning or disappears.
pub const SCHEMA_VERSION: u32 = 2;

/// The unit of the angles of an input: degrees in files and on the command line, radians in
/// the Python package (as in Robotics Toolbox and Pinocchio).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AngleUnit {
    /// Degrees.
    Degrees,
    /// Radians.
    Radians,
}

impl AngleUnit {
    /// `v` of this unit in radians.
    pub fn to_radians(self, v: f64) -> f64 {
        match self {
            AngleUnit::Degrees => v.to_radians(),
            AngleUnit::Radians => v,
        }
    }

    /// `radians` in this unit.
    pub fn from_radians(self, radians: f64) -> f64 {
        match self {
            AngleUnit::Degrees => radians.to_degrees(),
            AngleUnit::Radians => radians,
        }
    }

    /// `degrees` or `radians`, as messages name the unit.
    pub fn name(self) -> &'static str {
        match self {
            AngleUnit::Degrees => "degrees",
            AngleUnit::Radians => "radians",
        }
    }
}

/// An angle given in radians, shown in degrees and radians for a message: the CLI takes
/// degrees, Python radians, and the library's messages serve both.
pub fn degrees_and_radians(radians: f64) -> String {
    format!("{}° ({radians} rad)", degrees(radians))
}

/// Radians in degrees as JSON writes them: rounded to 1e-9° (an angle of a 3° grid is 60, not
/// 59.999999999999986; 1e-9° is 2·10⁻¹¹ rad, far below any figure's precision), −0 as 0.
pub fn degrees(radians: f64) -> f64 {
    let d = radians.to_degrees();
    if !d.is_finite() || d.abs() >= 1e6 {
        return d;
    }
    let r = (d * 1e9).round() / 1e9;
    if r == 0.0 {
        0.0
    } else {
        r
    }
}

/// An angle in radians, written in degrees.
pub fn deg<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_f64(degrees(*v))
}

/// An optional angle in radians, written in degrees (or null).
pub fn deg_opt<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match v {
        Some(x) => s.serialize_some(&degrees(*x)),
        None => s.serialize_none(),
    }
}

/// Angles in radians, written in degrees.
pub fn deg_vec<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
    let mut seq = s.serialize_seq(Some(v.len()))?;
    for x in v {
        seq.serialize_element(&degrees(*x))?;
    }
    seq.end()
}

/// Intervals `[first, last]` in radians, written in degrees.
pub fn intervals_deg<S: Serializer>(v: &[[f64; 2]], s: S) -> Result<S::Ok, S::Error> {
    let mut seq = s.serialize_seq(Some(v.len()))?;
    for r in v {
        seq.serialize_element(&[degrees(r[0]), degrees(r[1])])?;
    }
    seq.end()
}

/// A joint range, written as `[min, max]` in degrees.
pub fn range_deg<S: Serializer>(r: &JointRange, s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&[degrees(r.min), degrees(r.max)], s)
}

/// An angle in radians or none, written in degrees or `null`.
pub fn option_deg<S: Serializer>(x: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&x.map(degrees), s)
}

/// A joint range or none, written as `[min, max]` in degrees or `null`.
pub fn option_range_deg<S: Serializer>(r: &Option<JointRange>, s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&r.map(|r| [degrees(r.min), degrees(r.max)]), s)
}

/// Joint ranges, each written as `[min, max]` in degrees.
pub fn ranges_deg<S: Serializer>(v: &[JointRange], s: S) -> Result<S::Ok, S::Error> {
    let mut seq = s.serialize_seq(Some(v.len()))?;
    for r in v {
        seq.serialize_element(&[degrees(r.min), degrees(r.max)])?;
    }
    seq.end()
}

/// Limits after every pass, each written as a list of `[min, max]` in degrees.
pub fn history_deg<S: Serializer>(v: &[Vec<JointRange>], s: S) -> Result<S::Ok, S::Error> {
    let mut seq = s.serialize_seq(Some(v.len()))?;
    for pass in v {
        seq.serialize_element(&pass.iter().map(|r| [degrees(r.min), degrees(r.max)]).collect::<Vec<_>>())?;
    }
    seq.end()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Serialize;

    #[derive(Serialize)]
    struct Angles {
        #[serde(rename = "a_deg", serialize_with = "deg")]
        a: f64,
        #[serde(rename = "b_deg", serialize_with = "deg_opt")]
        b: Option<f64>,
        #[serde(rename = "c_deg", serialize_with = "deg_vec")]
        c: Vec<f64>,
        #[serde(rename = "r_deg", serialize_with = "range_deg")]
        r: JointRange,
    }

    /// The adapters write degrees rounded to 1e-9°: a grid angle as the grid's number, any
    /// other angle within 5·10⁻¹⁰° of `to_degrees`, −0 as 0.
    #[test]
    fn angles_are_written_in_degrees_on_their_grid() {
        let x = 0.123_456_789_f64;
        let sixty = -std::f64::consts::PI + 4.0 * (60f64.to_radians());
        let v = Angles { a: x, b: Some(sixty), c: vec![std::f64::consts::PI, -1e-17], r: JointRange::new(-x, x) };
        let j = serde_json::to_value(&v).unwrap();
        assert!((j["a_deg"].as_f64().unwrap() - x.to_degrees()).abs() <= 5e-10);
        assert_ne!(sixty.to_degrees(), 60.0, "the unrounded value is off the grid");
        assert_eq!(j["b_deg"].as_f64().unwrap(), 60.0);
        assert_eq!(j["c_deg"][0].as_f64().unwrap(), 180.0);
        assert_eq!(serde_json::to_string(&j["c_deg"][1]).unwrap(), "0.0");
        assert_eq!(j["r_deg"][1].as_f64().unwrap(), -j["r_deg"][0].as_f64().unwrap());
        assert_eq!(degrees(f64::INFINITY), f64::INFINITY);
    }
}
