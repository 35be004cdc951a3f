#![allow(dead_code)]
//! Shared fixtures: the example arms of `examples/models`.

use kinfault::model::{load_dh_str, Model};
use std::path::Path;

pub fn example(name: &str) -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/models").join(name);
    let text = std::fs::read_to_string(&path).unwrap();
    load_dh_str(&text, &path).unwrap()
}

pub fn shell(r1: f64, r2: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * (r2.powi(3) - r1.max(0.0).powi(3))
}
