//! The one boundary between radians and degrees: serde adapters that write an angle kept in
//! radians inside the library as degrees in JSON (fields so written carry `_deg` in their
//! name), and the schema version every document carries.

use crate::model::JointRange;
use serde::ser::{SerializeSeq, Serializer};

/// Version of the JSON schema of `results.json`, `tolerance.json` and every `--json` output
/// (docs/RESULTS.md). Raised when a field changes meaning or disappears.
pub const SCHEMA_VERSION: u32 = 2;

/// An angle in radians, written in degrees.
pub fn deg<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_f64(v.to_degrees())
}

/// An optional angle in radians, written in degrees (or null).
pub fn deg_opt<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match v {
        Some(x) => s.serialize_some(&x.to_degrees()),
        None => s.serialize_none(),
    }
}

/// Angles in radians, written in degrees.
pub fn deg_vec<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
    let mut seq = s.serialize_seq(Some(v.len()))?;
    for x in v {
        seq.serialize_element(&x.to_degrees())?;
    }
    seq.end()
}

/// Intervals `[first, last]` in radians, written in degrees.
pub fn intervals_deg<S: Serializer>(v: &[[f64; 2]], s: S) -> Result<S::Ok, S::Error> {
    let mut seq = s.serialize_seq(Some(v.len()))?;
    for r in v {
        seq.serialize_element(&[r[0].to_degrees(), r[1].to_degrees()])?;
    }
    seq.end()
}

/// A joint range, written as `[min, max]` in degrees.
pub fn range_deg<S: Serializer>(r: &JointRange, s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&r.degrees(), s)
}

/// Joint ranges, each written as `[min, max]` in degrees.
pub fn ranges_deg<S: Serializer>(v: &[JointRange], s: S) -> Result<S::Ok, S::Error> {
    let mut seq = s.serialize_seq(Some(v.len()))?;
    for r in v {
        seq.serialize_element(&r.degrees())?;
    }
    seq.end()
}

/// Limits after every pass, each written as a list of `[min, max]` in degrees.
pub fn history_deg<S: Serializer>(v: &[Vec<JointRange>], s: S) -> Result<S::Ok, S::Error> {
    let mut seq = s.serialize_seq(Some(v.len()))?;
    for pass in v {
        seq.serialize_element(&pass.iter().map(JointRange::degrees).collect::<Vec<_>>())?;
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

    /// The adapters write exactly `to_degrees` of the value kept (no rounding of their own).
    #[test]
    fn angles_are_written_in_degrees_bit_for_bit() {
        let x = 0.123_456_789_f64;
        let v = Angles { a: x, b: None, c: vec![std::f64::consts::PI, -x], r: JointRange::new(-x, x) };
        let j = serde_json::to_value(&v).unwrap();
        assert_eq!(j["a_deg"].as_f64().unwrap().to_bits(), x.to_degrees().to_bits());
        assert!(j["b_deg"].is_null());
        assert_eq!(j["c_deg"][0].as_f64().unwrap(), 180.0);
        assert_eq!(j["r_deg"][1].as_f64().unwrap().to_bits(), x.to_degrees().to_bits());
    }
}
