//! The files of a kinfault study, each written whole or not at all: the study's
//! `results.json` (the library's result types serialised as they are), a CSV file per curve
//! and the self-contained `report.html` ([`html`]), and the failure-tolerance map's
//! `tolerance.json`, `tolerance.csv` and `tolerance.html` ([`tolerance`]). The science crate
//! knows nothing of plotting; this crate depends on it and on plotters.

#![warn(missing_docs)]

use kinfault::error::{Error, Result};
use kinfault::paper::PaperResults;
use kinfault::planning::ToleranceMap;
use kinfault::units::degrees;
use std::path::PathBuf;

pub mod html;
mod output;
pub mod tolerance;

pub use output::{OutputDir, MARKER};

/// A CSV table: a header and rows of numbers (`NaN` and infinities written as empty cells).
fn csv(header: &[&str], rows: impl Iterator<Item = Vec<f64>>) -> String {
    let mut out = header.join(",");
    out.push('\n');
    for row in rows {
        let cells: Vec<String> = row.iter().map(|v| if v.is_finite() { format!("{v}") } else { String::new() }).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

/// 1 when angle `j` lies in a structural-singularity band, else 0 (a CSV column of numbers).
fn flag(marks: &[bool], j: usize) -> f64 {
    f64::from(u8::from(marks.get(j).copied().unwrap_or(false)))
}

/// The CSV files of a study: (file name, contents).
pub fn paper_csv_files(r: &PaperResults) -> Vec<(String, String)> {
    let mut files = Vec::new();
    for case in &r.limit_cases {
        let Some(res) = case.outcome.ok() else { continue };
        for j in &res.joints {
            let [lo, hi] = j.limits.degrees();
            let rows = j.angles.iter().zip(&j.values).enumerate().map(|(k, (&a, &v))| {
                let a = degrees(a);
                let inside = (a >= lo - 1e-9 && a <= hi + 1e-9) as u8 as f64;
                vec![a, v, j.threshold, inside, flag(&j.singular, k)]
            });
            let header = ["angle_deg", "value", "threshold", "inside_limits", "singular"];
            files.push((format!("fig{}_J{}.csv", case.figure, j.joint), csv(&header, rows)));
        }
    }
    if let Some(c) = r.coping.ok() {
        for (k, e) in c.events.iter().map(|e| &e.outcome).enumerate() {
            let rows =
                e.angles.iter().zip(&e.values).enumerate().map(|(j, (&a, &v))| vec![degrees(a), v, e.threshold, flag(&e.singular, j)]);
            let header = ["angle_deg", "value", "threshold", "singular"];
            files.push((format!("fig9_event{}_J{}.csv", k + 1, e.event.joint()), csv(&header, rows)));
        }
    }
    if let Some(a) = r.lock_analysis.ok() {
        let mut header = vec!["angle_deg"];
        header.extend(a.names.iter());
        header.extend(["ckpi", "normalized_ckpi", "singular"]);
        let rows = (0..a.angles.len()).map(|j| {
            let mut row = vec![degrees(a.angles[j])];
            row.extend(a.sub_indices[j]);
            row.extend([a.ckpi[j], a.normalized[j], flag(&a.singular, j)]);
            row
        });
        files.push((format!("fig10_J{}.csv", a.joint), csv(&header, rows)));
    }
    files
}

/// Writes `results.json`, the CSV files and `report.html` into `out`, replacing its earlier
/// contents whole. The list of written paths is returned.
pub fn write_paper(r: &PaperResults, out: OutputDir) -> Result<Vec<PathBuf>> {
    let json = serde_json::to_string_pretty(r).map_err(|e| Error::encoding("results.json", e))?;
    let mut files = vec![("results.json".to_string(), json)];
    files.extend(paper_csv_files(r));
    if let Some(t) = r.tolerance.as_ref().and_then(|t| t.ok()) {
        files.push(("tolerance.csv".to_string(), tolerance::tolerance_csv(t)));
    }
    files.push(("report.html".to_string(), html::paper_report(r)));
    out.commit(files)
}

/// Writes `tolerance.json`, `tolerance.csv` and `tolerance.html` into `out`, whole.
pub fn write_tolerance(r: &ToleranceMap, model: &str, out: OutputDir) -> Result<Vec<PathBuf>> {
    let json = serde_json::to_string_pretty(r).map_err(|e| Error::encoding("tolerance.json", e))?;
    let files =
        [("tolerance.json", json), ("tolerance.csv", tolerance::tolerance_csv(r)), ("tolerance.html", tolerance::tolerance_page(r, model))];
    out.commit(files.into_iter().map(|(n, t)| (n.to_string(), t)))
}

/// Escapes text for HTML.
fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '&' => out.push_str("&amp;"),
            '"' => out.push_str("&quot;"),
            c => out.push(c),
        }
    }
    out
}
