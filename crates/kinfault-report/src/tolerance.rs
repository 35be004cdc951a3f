//! Files of the failure-tolerance map: a CSV row per sequence and an HTML page of heatmaps.

use super::escape;
use kinfault::planning::{FailureKind, MapRun, Sequence, ToleranceMap};
use kinfault::JointNumber;

const KINDS: [FailureKind; 2] = [FailureKind::Locked, FailureKind::FreeSwinging];

fn kind_name(k: FailureKind) -> &'static str {
    match k {
        FailureKind::Locked => "locked",
        FailureKind::FreeSwinging => "free-swinging",
    }
}

/// One row per sequence and run: `run,first_joint,first_kind,first_angle_deg,first_value,
/// first_pass,second_joint,…,survives`.
pub fn tolerance_csv(r: &ToleranceMap) -> String {
    let mut out = String::from(
        "run,first_joint,first_kind,first_lock_deg,first_value,first_pass,second_joint,second_kind,second_lock_deg,second_value,second_pass,threshold,survives\n",
    );
    for (name, run) in [("with_limits", &r.with_limits), ("without_limits", &r.without_limits)] {
        for sq in &run.sequences {
            let f = &sq.failures[0];
            let second = sq
                .failures
                .get(1)
                .map(|s| format!("{},{},{},{},{}", s.joint, kind_name(s.kind), s.lock_angle.to_degrees(), s.value, s.pass))
                .unwrap_or_else(|| ",,,,".into());
            let threshold = sq.failures.last().map(|f| f.threshold).unwrap_or(f64::NAN);
            out.push_str(&format!(
                "{name},{},{},{},{},{},{second},{threshold},{}\n",
                f.joint,
                kind_name(f.kind),
                f.lock_angle.to_degrees(),
                f.value,
                f.pass,
                sq.survives
            ));
        }
    }
    out
}

/// A table cell coloured by pass (green) or fail (red).
fn cell(value: f64, pass: bool, title: &str) -> String {
    let class = if pass { "pass" } else { "fail" };
    format!("<td class=\"{class}\" title=\"{}\">{}</td>", escape(title), fmt(value))
}

fn fmt(v: f64) -> String {
    if !v.is_finite() {
        "—".into()
    } else if v != 0.0 && (v.abs() < 1e-2 || v.abs() >= 1e5) {
        format!("{v:.3e}")
    } else {
        format!("{}", (v * 1e4).round() / 1e4)
    }
}

fn singles_table(run: &MapRun, joints: &[JointNumber]) -> String {
    let mut out = String::from(
        "<table class=\"map\"><tr><th>failed joint</th><th>locked (worst angle)</th><th>free-swinging (optimal lock)</th></tr>",
    );
    for &j in joints {
        out.push_str(&format!("<tr><th>J{j}</th>"));
        for k in KINDS {
            match run.sequences.iter().find(|s| s.failures.len() == 1 && s.failures[0].joint == j && s.failures[0].kind == k) {
                Some(s) => {
                    let f = &s.failures[0];
                    out.push_str(&cell(f.value, f.pass, &format!("J{j} {} at {:.1}°", kind_name(k), f.lock_angle.to_degrees())));
                }
                None => out.push_str("<td></td>"),
            }
        }
        out.push_str("</tr>");
    }
    out.push_str("</table>");
    out
}

/// First failure (rows) × second failure (columns) for one combination of kinds: the value
/// after the second failure; a sequence whose first failure already failed is marked.
fn pairs_table(run: &MapRun, joints: &[JointNumber], k1: FailureKind, k2: FailureKind) -> String {
    let find = |a: JointNumber, b: JointNumber| -> Option<&Sequence> {
        run.sequences.iter().find(|s| {
            s.failures.len() == 2
                && s.failures[0].joint == a
                && s.failures[0].kind == k1
                && s.failures[1].joint == b
                && s.failures[1].kind == k2
        })
    };
    let mut out = format!("<h4>first {} × then {}</h4><table class=\"map\"><tr><th>first \\ second</th>", kind_name(k1), kind_name(k2));
    for &b in joints {
        out.push_str(&format!("<th>J{b}</th>"));
    }
    out.push_str("</tr>");
    for &a in joints {
        out.push_str(&format!("<tr><th>J{a}</th>"));
        for &b in joints {
            match find(a, b) {
                Some(s) => {
                    let (f, g) = (&s.failures[0], &s.failures[1]);
                    let title = format!(
                        "J{a} {} at {:.1}° ({}), then J{b} {} at {:.1}°",
                        kind_name(k1),
                        f.lock_angle.to_degrees(),
                        fmt(f.value),
                        kind_name(k2),
                        g.lock_angle.to_degrees()
                    );
                    out.push_str(&cell(g.value, s.survives, &title));
                }
                None => out.push_str("<td class=\"none\"></td>"),
            }
        }
        out.push_str("</tr>");
    }
    out.push_str("</table>");
    out
}

/// The map's section: summary, single failures and (depth 2) the four heatmaps per run. Used
/// by the tolerance page and by the paper report.
pub fn tolerance_section(r: &ToleranceMap) -> String {
    let mut joints: Vec<JointNumber> = r.with_limits.sequences.iter().map(|s| s.failures[0].joint).collect();
    joints.dedup();
    let mut out = format!(
        "<p>Criterion <code>{}</code>, {} mode, depth {}, Δq = {}°. Green: the task survives (every failure meets the criterion); red: it does not. Cells show the criterion's value after the last failure; hover for the lock angles. {} sweeps evaluated, {} served from the cache.</p>",
        escape(&r.criterion), format!("{:?}", r.mode).to_lowercase(), r.depth, fmt(r.step.to_degrees()), r.sweeps_evaluated, r.sweeps_reused
    );
    for (label, run) in [("With artificial limits (prevention strategy)", &r.with_limits), ("Without artificial limits", &r.without_limits)]
    {
        out.push_str(&format!("<h3>{label}</h3><p>Single failures survived: {:.1} %", 100.0 * run.single_survival));
        if let Some(d) = run.double_survival {
            out.push_str(&format!("; double failures survived: {:.1} %", 100.0 * d));
        }
        let weak: Vec<String> = run.weakest_joints.iter().map(|w| format!("J{} ({})", w.joint, w.failing_sequences)).collect();
        if !weak.is_empty() {
            out.push_str(&format!(". Weakest joints (failing sequences): {}", weak.join(", ")));
        }
        out.push_str(".</p>");
        if let Some(e) = &run.prevention_error {
            out.push_str(&format!("<p class=\"error\">Artificial limits could not be solved; physical limits used: {}</p>", escape(e)));
        }
        out.push_str(&singles_table(run, &joints));
        if r.depth >= 2 {
            out.push_str("<div class=\"maps\">");
            for k1 in KINDS {
                for k2 in KINDS {
                    out.push_str(&format!("<div>{}</div>", pairs_table(run, &joints, k1, k2)));
                }
            }
            out.push_str("</div>");
        }
    }
    out
}

/// Styles of the map tables (shared with the paper report).
pub const MAP_STYLE: &str = "table.map{border-collapse:collapse;margin:.5em 0;font-size:12px}table.map td,table.map th{border:1px solid #ccc;padding:2px 6px;text-align:right}td.pass{background:#d6f5d6}td.fail{background:#f8d0d0}td.none{background:#eee}.maps{display:grid;grid-template-columns:repeat(2,1fr);gap:1em}.error{color:#a00}";

/// The standalone page of `kinfault tolerance --out`.
pub fn tolerance_page(r: &ToleranceMap, model: &str) -> String {
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>kinfault failure-tolerance map: {m}</title><style>body{{font-family:sans-serif;max-width:1200px;margin:auto;padding:1em}}{MAP_STYLE}</style></head><body><h1>Failure-tolerance map: {m}</h1>{}</body></html>\n",
        tolerance_section(r),
        m = escape(model)
    )
}
