//! The files of a kinfault study, each written whole or not at all: the study's
//! `results.json` (the library's result types serialised as they are), a CSV file per curve
//! and the self-contained `report.html` ([`html`]), and the failure-tolerance map's
//! `tolerance.json`, `tolerance.csv` and `tolerance.html` ([`tolerance`]). The science crate
//! knows nothing of plotting; this crate depends on it and on plotters.

use kinfault::error::{Error, Result};
use kinfault::paper::PaperResults;
use kinfault::planning::ToleranceMap;
use std::path::{Path, PathBuf};

pub mod html;
pub mod tolerance;

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let io = |source| Error::Write { path: path.to_path_buf(), source };
    std::fs::write(&tmp, bytes).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(e)
    })
}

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

/// The CSV files of a study: (file name, contents).
pub fn paper_csv_files(r: &PaperResults) -> Vec<(String, String)> {
    let mut files = Vec::new();
    for case in &r.limit_cases {
        let Some(res) = case.outcome.ok() else { continue };
        for j in &res.joints {
            let [lo, hi] = j.limits.degrees();
            let rows = j.angles.iter().zip(&j.values).map(|(&a, &v)| {
                let a = a.to_degrees();
                let inside = (a >= lo - 1e-9 && a <= hi + 1e-9) as u8 as f64;
                vec![a, v, j.threshold, inside]
            });
            files.push((format!("fig{}_J{}.csv", case.figure, j.joint), csv(&["angle_deg", "value", "threshold", "inside_limits"], rows)));
        }
    }
    if let Some(c) = r.coping.ok() {
        for (k, e) in c.events.iter().map(|e| &e.outcome).enumerate() {
            let rows = e.angles.iter().zip(&e.values).map(|(&a, &v)| vec![a.to_degrees(), v, e.threshold]);
            files.push((format!("fig9_event{}_J{}.csv", k + 1, e.event.joint()), csv(&["angle_deg", "value", "threshold"], rows)));
        }
    }
    if let Some(a) = r.lock_analysis.ok() {
        let mut header = vec!["angle_deg"];
        header.extend(a.names.iter());
        header.extend(["ckpi", "normalized_ckpi"]);
        let rows = (0..a.angles.len()).map(|j| {
            let mut row = vec![a.angles[j].to_degrees()];
            row.extend(a.sub_indices[j]);
            row.extend([a.ckpi[j], a.normalized[j]]);
            row
        });
        files.push((format!("fig10_J{}.csv", a.joint), csv(&header, rows)));
    }
    files
}

/// Writes `results.json`, the CSV files and `report.html` into `dir` (created if needed).
/// Every file is written atomically; the list of written paths is returned.
pub fn write_paper(r: &PaperResults, dir: &Path) -> Result<Vec<PathBuf>> {
    let json = serde_json::to_string_pretty(r).map_err(|e| Error::encoding("results.json", e))?;
    let mut files = vec![("results.json".to_string(), json)];
    files.extend(paper_csv_files(r));
    if let Some(t) = r.tolerance.as_ref().and_then(|t| t.ok()) {
        files.push(("tolerance.csv".to_string(), tolerance::tolerance_csv(t)));
    }
    files.push(("report.html".to_string(), html::paper_report(r)));
    write_files(dir, files.into_iter())
}

/// Writes `tolerance.json`, `tolerance.csv` and `tolerance.html` into `dir`, atomically.
pub fn write_tolerance(r: &ToleranceMap, model: &str, dir: &Path) -> Result<Vec<PathBuf>> {
    let json = serde_json::to_string_pretty(r).map_err(|e| Error::encoding("tolerance.json", e))?;
    let files =
        [("tolerance.json", json), ("tolerance.csv", tolerance::tolerance_csv(r)), ("tolerance.html", tolerance::tolerance_page(r, model))];
    write_files(dir, files.into_iter().map(|(n, t)| (n.to_string(), t)))
}

fn write_files(dir: &Path, files: impl Iterator<Item = (String, String)>) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Write { path: dir.to_path_buf(), source })?;
    let mut written = Vec::new();
    for (name, text) in files {
        let path = dir.join(name);
        write_atomic(&path, text.as_bytes())?;
        written.push(path);
    }
    Ok(written)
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
