//! Files of the failure-tolerance map: a CSV row per sequence and an HTML page of heatmaps.

use super::escape;
use kinfault::planning::{survival_text, FailureKind, FailureOutcome, MapRun, Sequence, ToleranceMap};
use kinfault::units::degrees;
use kinfault::JointNumber;

const KINDS: [FailureKind; 2] = [FailureKind::Locked, FailureKind::FreeSwinging];

fn kind_name(k: FailureKind) -> &'static str {
    match k {
        FailureKind::Locked => "locked",
        FailureKind::FreeSwinging => "free-swinging",
    }
}

/// One row per sequence and run: `run,first_joint,first_kind,first_lock_deg,first_value,
/// first_standard_error,first_pass,first_within_noise,second_joint,…,threshold,survives,
/// within_noise` (a standard error without replicates is empty).
pub fn tolerance_csv(r: &ToleranceMap) -> String {
    let mut out = String::from(
        "run,first_joint,first_kind,first_lock_deg,first_value,first_standard_error,first_pass,first_within_noise,\
         second_joint,second_kind,second_lock_deg,second_value,second_standard_error,second_pass,second_within_noise,threshold,survives,within_noise\n",
    );
    let failure = |f: &FailureOutcome| {
        let se = if f.standard_error.is_finite() { f.standard_error.to_string() } else { String::new() };
        format!("{},{},{},{},{se},{},{}", f.joint, kind_name(f.kind), degrees(f.lock_angle), f.value, f.pass, f.within_noise)
    };
    for (name, run) in [("with_limits", &r.with_limits), ("without_limits", &r.without_limits)] {
        for sq in &run.sequences {
            let second = sq.failures.get(1).map(failure).unwrap_or_else(|| ",,,,,,".into());
            let threshold = sq.failures.last().map(|f| f.threshold).unwrap_or(f64::NAN);
            out.push_str(&format!("{name},{},{second},{threshold},{},{}\n", failure(&sq.failures[0]), sq.survives, sq.within_noise));
        }
    }
    out
}

/// A table cell coloured by pass (green) or fail (red), outlined and marked ≈ when a verdict
/// in it lies within two standard errors of its threshold; `text` is HTML.
fn cell(text: &str, pass: bool, noisy: bool, title: &str) -> String {
    let class = if pass { "pass" } else { "fail" };
    if noisy {
        let title = format!("{title} (within 2 standard errors of the threshold: another seed may give the other verdict)");
        format!("<td class=\"{class} noisy\" title=\"{}\">≈ {text}</td>", escape(&title))
    } else {
        format!("<td class=\"{class}\" title=\"{}\">{text}</td>", escape(title))
    }
}

/// A number to three significant digits (trailing zeros dropped; exponent form below 10⁻³
/// and from 10⁵); `—` when not finite.
pub(crate) fn fmt(v: f64) -> String {
    if !v.is_finite() {
        return "—".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let mag = |x: f64| x.abs().log10().floor() as i32;
    let scale = 10f64.powi(mag(v) - 2);
    let r = (v / scale).round() * scale;
    let m = mag(r);
    if !(-3..5).contains(&m) {
        let s = format!("{r:.2e}");
        let (mant, e) = s.split_once('e').unwrap_or((&s, "0"));
        return format!("{}e{e}", trim_zeros(mant));
    }
    trim_zeros(&format!("{:.*}", (2 - m).max(0) as usize, r)).to_string()
}

fn trim_zeros(s: &str) -> String {
    let t = if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.') } else { s };
    if t == "-0" {
        "0".into()
    } else {
        t.to_string()
    }
}

/// `value < threshold` (or `>` for a cost criterion's failure), HTML.
fn versus(f: &FailureOutcome) -> String {
    let op = if f.value < f.threshold {
        "&lt;"
    } else if f.value > f.threshold {
        "&gt;"
    } else if f.value == f.threshold {
        "="
    } else {
        "vs"
    };
    format!("{} {op} {}", fmt(f.value), fmt(f.threshold))
}

/// The failure that broke a sequence: the first one that did not pass.
pub fn breaking(s: &Sequence) -> Option<&FailureOutcome> {
    s.failures.iter().find(|f| !f.pass)
}

/// `J3 locked at -90°`.
fn describe(f: &FailureOutcome) -> String {
    format!("J{} {} at {}°", f.joint, kind_name(f.kind), fmt(f.lock_angle.to_degrees()))
}

/// The cell of a sequence: the value after its last failure when it survives; else the
/// failure that broke it (joint, kind, value against the threshold).
fn sequence_cell(s: &Sequence) -> String {
    let title: Vec<String> =
        s.failures.iter().map(|f| format!("{}: {}", describe(f), versus(f).replace("&lt;", "<").replace("&gt;", ">"))).collect();
    let title = title.join(", then ");
    match breaking(s) {
        None => cell(&fmt(s.failures.last().map(|f| f.value).unwrap_or(f64::NAN)), true, s.within_noise, &title),
        Some(f) => {
            let kind = match f.kind {
                FailureKind::Locked => "locked",
                FailureKind::FreeSwinging => "free",
            };
            cell(
                &format!("<b>J{}</b> {kind} {}", f.joint, versus(f)),
                false,
                s.within_noise,
                &format!("broken by {}; {title}", describe(f)),
            )
        }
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
                    let text = if f.pass { fmt(f.value) } else { versus(f) };
                    out.push_str(&cell(
                        &format!("{text} <small>at {}°</small>", fmt(f.lock_angle.to_degrees())),
                        f.pass,
                        f.within_noise,
                        &describe(f),
                    ));
                }
                None => out.push_str("<td class=\"none\"></td>"),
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
                Some(s) => out.push_str(&sequence_cell(s)),
                None => out.push_str("<td class=\"none\"></td>"),
            }
        }
        out.push_str("</tr>");
    }
    out.push_str("</table>");
    out
}

/// The threshold every failure of the map was judged against, when there is one.
fn common_threshold(r: &ToleranceMap) -> Option<f64> {
    let mut all = [&r.with_limits, &r.without_limits].into_iter().flat_map(|run| run.sequences.iter()).flat_map(|s| s.failures.iter());
    let first = all.next()?.threshold;
    all.all(|f| f.threshold == first).then_some(first)
}

/// Every joint of the map with the number of sequences its failure breaks (0 included), most
/// first: the full list of `weakest_joints`.
fn weakest_table(run: &MapRun, joints: &[JointNumber]) -> String {
    let mut rows: Vec<(JointNumber, usize)> =
        joints.iter().map(|&j| (j, run.weakest_joints.iter().find(|w| w.joint == j).map(|w| w.failing_sequences).unwrap_or(0))).collect();
    rows.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let total = run.sequences.len();
    let mut out = String::from("<table class=\"map weakest\"><tr><th>joint</th><th>sequences its failure breaks</th></tr>");
    for (j, n) in rows {
        out.push_str(&format!("<tr><th>J{j}</th><td>{n} of {total}</td></tr>"));
    }
    out.push_str("</table>");
    out
}

/// The map's section: how to read it, then per run the survival, the weakest joints, the
/// single failures and (depth 2) the four heatmaps. Used by the tolerance page and by the
/// paper report.
pub fn tolerance_section(r: &ToleranceMap) -> String {
    let mut joints: Vec<JointNumber> = r.with_limits.sequences.iter().map(|s| s.failures[0].joint).collect();
    joints.dedup();
    let threshold = match common_threshold(r) {
        Some(t) => format!("the threshold {}", fmt(t)),
        None => "the threshold in force before each failure".into(),
    };
    let pairs = if r.depth >= 2 {
        " At depth 2 each heatmap holds one combination of kinds: the row is the first failed joint, the column the second."
    } else {
        ""
    };
    let mut out = format!(
        "<p class=\"lead\">Every single failure{} of a joint, locked at its worst angle inside the limits in force or free-swinging and locked at its optimal angle, handled by the coping strategy, with criterion <code>{}</code> ({} mode, depth {}, Δq = {}°). \
         A green cell survives: every failure of the sequence meets {threshold}, and it shows the criterion's value after the last failure. \
         A red cell does not, and shows the failure that broke the sequence (the first that missed the threshold): its joint, its kind and its value against the threshold.{pairs} \
         A cell outlined and marked ≈ holds a verdict within two jackknife standard errors of its threshold: this N cannot tell pass from fail there, and another seed may give the other one; \
         the survival fractions give the range those verdicts span{}. Hover over a cell for the lock angles.</p><p class=\"note\">{} sweeps evaluated, {} served from the cache.</p>",
        if r.depth >= 2 { " and every ordered pair of failures" } else { "" },
        escape(&r.criterion),
        format!("{:?}", r.mode).to_lowercase(),
        r.depth,
        fmt(r.step.to_degrees()),
        if r.error_leaves_out.is_empty() {
            String::new()
        } else {
            format!(" (the errors leave out {}'s noise, which <code>--orientation-error-bars</code> (of <code>kinfault tolerance</code> or <code>kinfault paper</code>) includes: a verdict may be noisier than marked)", escape(&r.error_leaves_out.join(", ")))
        },
        r.sweeps_evaluated,
        r.sweeps_reused
    );
    for (label, run) in [("With artificial limits (prevention strategy)", &r.with_limits), ("Without artificial limits", &r.without_limits)]
    {
        out.push_str(&format!(
            "<h3>{label}</h3><p>Single failures survived: {}",
            survival_text(run.single_survival, run.single_survival_range)
        ));
        if let (Some(d), Some(range)) = (run.double_survival, run.double_survival_range) {
            out.push_str(&format!("; double failures survived: {}", survival_text(d, range)));
        }
        out.push_str(".</p>");
        if let Some(e) = &run.prevention_error {
            out.push_str(&format!("<p class=\"error\">Artificial limits could not be solved; physical limits used: {}</p>", escape(e)));
        }
        out.push_str("<div class=\"maps-row\"><div><h4>Single failures</h4>");
        out.push_str(&singles_table(run, &joints));
        out.push_str("</div><div><h4>Weakest joints</h4>");
        out.push_str(&weakest_table(run, &joints));
        out.push_str("</div></div>");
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
pub const MAP_STYLE: &str = "table.map{border-collapse:collapse;margin:.5em 0;font-size:12px}table.map td,table.map th{border:1px solid #ccc;padding:2px 6px;text-align:right;white-space:nowrap}table.map td.pass{background:#d6f5d6;color:inherit;font-weight:normal}table.map td.fail{background:#f8d0d0;color:#5c0b0b;font-weight:normal}table.map td.none{background:#eee}table.map td.noisy{outline:2px dashed #8a6d00;outline-offset:-3px}table.map small{color:#555}.maps{display:grid;grid-template-columns:minmax(0,1fr);gap:.2em;overflow-x:auto}.maps>*{min-width:0;overflow-x:auto}.maps-row{display:flex;flex-wrap:wrap;gap:0 2em}.error{color:#a00}";

/// The standalone page of `kinfault tolerance --out`.
pub fn tolerance_page(r: &ToleranceMap, model: &str) -> String {
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>kinfault failure-tolerance map: {m}</title><style>body{{font-family:sans-serif;max-width:1200px;margin:auto;padding:1em}}{MAP_STYLE}</style></head><body><h1>Failure-tolerance map: {m}</h1>{}</body></html>\n",
        tolerance_section(r),
        m = escape(model)
    )
}
