//! The self-contained HTML report of a study: one page with a `<style>` block, no scripts and
//! inline SVG figures drawn with plotters. Without its `ttf` feature plotters uses a font-free
//! text layout and its SVG backend writes text as `<text>` elements (and escapes it), so no
//! font files are needed; the browser picks the sans-serif face.
//!
//! Every chart goes through one helper (`Chart` → `svg`): a failure to draw becomes a
//! visible note in the page, and non-finite values are skipped (a curve breaks there).

use super::escape;
use super::tolerance::{tolerance_section, MAP_STYLE};
use kinfault::ckpi::Fluctuation;
use kinfault::limits::{JointLimits, LimitsResult};
use kinfault::paper::{LimitsCase, LockAnalysis, Outcome, PaperResults};
use kinfault::planning::{FailureKind, FailureOutcome, MapRun};
use kinfault::singular::SingularBand;
use kinfault::strategy::{CopingReport, CopingStep, JointState};
use kinfault::sweep::Invariance;
use kinfault::JointNumber;
use plotters::backend::SVGBackend;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;
use std::borrow::Cow;

const CSS: &str = "\
body{font-family:system-ui,-apple-system,'Segoe UI',Helvetica,Arial,sans-serif;margin:0;background:#f4f5f7;color:#1f2328;line-height:1.4}
main{max-width:1200px;margin:0 auto;padding:12px 24px 40px}
h1{font-size:1.7em;margin:.6em 0 .2em}h2{font-size:1.3em;margin:.2em 0 .3em}h3{font-size:1.05em;margin:1em 0 .3em}
section{background:#fff;border:1px solid #d8dce2;border-radius:6px;padding:10px 20px 16px;margin:18px 0}
table{border-collapse:collapse;margin:6px 0 10px;font-size:.88em}
th,td{border:1px solid #cfd4da;padding:3px 8px;text-align:left;vertical-align:top}
th{background:#eef1f5}
.meta{margin:.2em 0 .6em;color:#444}.meta span{display:inline-block;margin-right:16px}
.grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(370px,1fr));gap:10px 14px}
.grid.wide{grid-template-columns:repeat(auto-fill,minmax(540px,1fr))}
.chart h4{margin:6px 0 2px;font-size:.92em;font-weight:600}.chart svg{display:block;max-width:100%;height:auto}
.note{color:#5f6670;font-size:.85em;margin:2px 0}.invariant{color:#8a5a00}.singular{color:#6a3d9a}.unresolved{color:#6b6b00}
.error-box{border:2px solid #c62828;background:#fdecea;color:#6d1313;padding:8px 14px;border-radius:4px;white-space:pre-wrap;overflow-wrap:anywhere}
.pass{color:#1b7d2f;font-weight:700}.fail{color:#c62828;font-weight:700}.big{background:#fff3cd}
.key{font-size:.85em;color:#3d434a;margin:2px 0}.key span{display:inline-block;margin-right:16px}
.sw{display:inline-block;width:26px;height:0;vertical-align:middle;margin-right:5px;border-top:2px solid}
.sw.dash{border-top-style:dashed}.sw.band{height:10px;border:0}.sw.dot{width:10px;height:10px;border:0;border-radius:5px}
.lead{margin:.3em 0 .7em;max-width:62em}
.def{border-left:4px solid #4a7ab5;background:#f1f5fb;padding:4px 14px;margin:8px 0 12px;font-size:.92em}.def p{margin:.4em 0}
.run dl{display:grid;grid-template-columns:max-content 1fr;gap:3px 16px;margin:6px 0;font-size:.92em}.run dt{font-weight:600;color:#3d434a}.run dd{margin:0;overflow-wrap:anywhere}
.contents{font-size:.9em;margin:6px 0 0}.contents a{color:#1f5fa8;text-decoration:none}
section.recommend{border:2px solid #1b7d2f;background:#f3fbf4}table.recommend td{max-width:34em}
";

const CURVE: RGBColor = RGBColor(31, 119, 180);
const THRESHOLD: RGBColor = RGBColor(214, 39, 40);
const BAND: RGBColor = RGBColor(44, 160, 44);
const OURS: RGBColor = RGBColor(34, 34, 34);
const PAPER: RGBColor = RGBColor(255, 127, 14);
const GRAY: RGBColor = RGBColor(130, 130, 130);
const SINGULAR: RGBColor = RGBColor(148, 103, 189);
/// A criterion with W_OF at its lower bound where it is not resolved in K.
const LOWER_BOUND: RGBColor = RGBColor(188, 189, 34);
const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

// ---------------------------------------------------------------------------------------------
// Numbers and names

/// A number for people: an integer when whole, else 4 significant digits (exponent form when
/// very small or large); `n/a` when not finite.
fn num(v: f64) -> String {
    if !v.is_finite() {
        return "n/a".into();
    }
    let r = v.round();
    if (v - r).abs() <= 1e-9 * v.abs().max(1.0) && r.abs() < 1e15 {
        return format!("{}", r as i64);
    }
    let mag = v.abs().log10().floor() as i32;
    if !(-3..6).contains(&mag) {
        let s = format!("{v:.3e}");
        let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
        return format!("{}e{e}", trim_zeros(m));
    }
    trim_zeros(&format!("{:.*}", (3 - mag).max(0) as usize, v)).to_string()
}

fn trim_zeros(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

fn deg(v: f64) -> String {
    if v.is_finite() {
        format!("{}°", num(v))
    } else {
        "n/a".into()
    }
}

fn interval([lo, hi]: [f64; 2]) -> String {
    format!("[{}, {}]", deg(lo), deg(hi))
}

fn opt(v: Option<f64>, f: fn(f64) -> String) -> String {
    v.map(f).unwrap_or_else(|| "—".into())
}

fn signed_deg(v: f64) -> String {
    if v.is_finite() && v > 0.0 && num(v) != "0" {
        format!("+{}", deg(v))
    } else {
        deg(v)
    }
}

/// Angles in radians as degrees, for an axis.
fn degrees(v: &[f64]) -> Vec<f64> {
    v.iter().map(|a| a.to_degrees()).collect()
}

fn seconds(s: f64) -> String {
    format!("{} s", num(s))
}

/// The name serde gives a value (`single-pass`, `release`, ...), so the page matches the JSON.
fn name_of<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v).ok().and_then(|j| j.as_str().map(str::to_string)).unwrap_or_else(|| "?".into())
}

/// The CKPI's fluctuation sub-indices in words.
fn fluctuation_name(f: Fluctuation) -> &'static str {
    match f {
        Fluctuation::Spread => "spread: ŝ_G and k̂_G (the paper)",
        Fluctuation::Cv => "cv: ŝ_G/s̄_G and k̂_G/k̄_G (coefficients of variation)",
    }
}

fn yes_no(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

/// The y-axis name of a criterion string (`volume-ratio:0.4` → `V_P (m³)`, `ckpi:0.006` → `CI`).
fn criterion_axis(criterion: &str) -> String {
    let measure = criterion.split(':').next().unwrap_or(criterion).trim_end_matches("-ratio");
    match measure {
        "ckpi" => "CI".into(),
        "volume" => "V_P (m³)".into(),
        other => other.into(),
    }
}

fn invariance_note(inv: Invariance) -> Option<&'static str> {
    match inv {
        Invariance::None => None,
        Invariance::FirstJoint => Some("invariant (first joint: locking it only rotates the workspace), evaluated once"),
        Invariance::ToolRoll => Some("invariant (tool roll: its axis passes through the tool origin), evaluated once"),
    }
}

// ---------------------------------------------------------------------------------------------
// HTML pieces

fn esc(s: impl AsRef<str>) -> String {
    escape(s.as_ref())
}

/// A table: header cells and rows of cells (already HTML).
fn table(class: &str, header: &[&str], rows: &[Vec<String>]) -> String {
    let mut out = format!("<table class=\"{class}\"><tr>");
    for h in header {
        out.push_str(&format!("<th>{}</th>", esc(h)));
    }
    out.push_str("</tr>\n");
    for row in rows {
        out.push_str("<tr>");
        for cell in row {
            out.push_str(&format!("<td>{cell}</td>"));
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table>\n");
    out
}

/// A two-column table of labelled values (escaped here).
fn kv_table(rows: &[(&str, String)]) -> String {
    let rows: Vec<Vec<String>> = rows.iter().map(|(k, v)| vec![esc(k), esc(v)]).collect();
    table("kv", &["quantity", "value"], &rows)
}

/// A line of labelled facts (escaped here).
fn meta(items: &[(&str, String)]) -> String {
    let spans: String = items.iter().map(|(k, v)| format!("<span><b>{}</b> {}</span>", esc(k), esc(v))).collect();
    format!("<p class=\"meta\">{spans}</p>\n")
}

/// A figure's section: title, facts, the lead (what the figure shows and how to read it,
/// HTML) and the body.
fn figure_section(n: u32, title: &str, facts: &[(&str, String)], lead_html: &str, body: &str) -> String {
    format!(
        "<section class=\"figure\" id=\"fig{n}\">\n<h2>Fig. {n}: {}</h2>\n{}{}{body}</section>\n",
        esc(title),
        meta(facts),
        lead(lead_html)
    )
}

/// The prose that opens a section (HTML).
fn lead(html: &str) -> String {
    format!("<p class=\"lead\">{html}</p>\n")
}

fn error_box(message: &str) -> String {
    format!("<div class=\"error-box\"><b>This case could not be solved:</b> {}</div>\n", esc(message))
}

/// The body of a figure: `ok` on the result, or the error box.
fn outcome_body<T>(o: &Outcome<T>, ok: impl FnOnce(&T) -> String) -> String {
    match (&o.result, o.status) {
        (Some(v), "ok") => ok(v),
        _ => error_box(o.error.as_deref().unwrap_or("the study recorded no result and no error message")),
    }
}

fn chart_cell(title: &str, notes: &[String], svg_html: String) -> String {
    let notes: String = notes.iter().map(|n| format!("<p class=\"note\">{n}</p>")).collect();
    format!("<div class=\"chart\"><h4>{}</h4>{svg_html}{notes}</div>\n", esc(title))
}

/// Sweep angles `members` of `angles` (radians) as runs in degrees, "-48°…30°, 36°" (not
/// escaped).
fn angle_runs_text(members: &[f64], angles: &[f64]) -> String {
    kinfault::sweep::angle_runs_text(members, angles, deg)
}

/// A verdict's value and its noise, "0.006244 ± 4.1e-5": ± two jackknife standard errors
/// (the value alone without one).
fn with_noise(value: f64, standard_error: f64) -> String {
    if standard_error.is_finite() {
        format!("{} ± {}", num(value), num(2.0 * standard_error))
    } else {
        num(value)
    }
}

fn pass_fail(pass: bool) -> &'static str {
    if pass {
        "<span class=\"pass\">pass</span>"
    } else {
        "<span class=\"fail\">FAIL</span>"
    }
}

// ---------------------------------------------------------------------------------------------
// Charts

/// One curve: y against x (the shorter of the two decides the length).
struct Curve<'a> {
    label: String,
    xs: Cow<'a, [f64]>,
    ys: Cow<'a, [f64]>,
    color: RGBColor,
}

/// A dashed horizontal line (a threshold).
struct HLine {
    y: f64,
    label: String,
    color: RGBColor,
}

/// A shaded x-interval (limits). Angle charts wrap it into the axis by multiples of 360°; a
/// zero-width interval is drawn as a vertical line.
struct Band {
    x: [f64; 2],
    opacity: f64,
    label: String,
    color: RGBColor,
}

/// A labelled point.
struct Marker {
    x: f64,
    y: f64,
    label: String,
    color: RGBColor,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Scale {
    Linear,
    /// Logarithmic when every value is positive and they span three decades or more.
    Auto,
}

struct Chart<'a> {
    size: (u32, u32),
    x_desc: &'static str,
    y_desc: String,
    /// The x-axis at least covers this (a joint's physical range).
    x_range: Option<[f64; 2]>,
    scale: Scale,
    curves: Vec<Curve<'a>>,
    hlines: Vec<HLine>,
    bands: Vec<Band>,
    markers: Vec<Marker>,
    /// Whether a key (legend) follows the chart; small multiples share one key instead.
    legend: bool,
}

impl<'a> Chart<'a> {
    fn angles(size: (u32, u32), y_desc: impl Into<String>, x_range: Option<[f64; 2]>) -> Self {
        Chart {
            size,
            x_desc: "lock angle (°)",
            y_desc: y_desc.into(),
            x_range,
            scale: Scale::Auto,
            curves: Vec::new(),
            hlines: Vec::new(),
            bands: Vec::new(),
            markers: Vec::new(),
            legend: false,
        }
    }

    fn curve(mut self, label: impl Into<String>, xs: impl Into<Cow<'a, [f64]>>, ys: impl Into<Cow<'a, [f64]>>, color: RGBColor) -> Self {
        self.curves.push(Curve { label: label.into(), xs: xs.into(), ys: ys.into(), color });
        self
    }

    fn threshold(mut self, y: f64) -> Self {
        self.hlines.push(HLine { y, label: format!("threshold {}", num(y)), color: THRESHOLD });
        self
    }

    fn marker(mut self, x: f64, y: f64, label: impl Into<String>, color: RGBColor) -> Self {
        self.markers.push(Marker { x, y, label: label.into(), color });
        self
    }

    fn band(mut self, x: [f64; 2], opacity: f64, label: impl Into<String>) -> Self {
        self.bands.push(Band { x, opacity, label: label.into(), color: BAND });
        self
    }

    /// Shades the structural-singularity bands of a sweep (docs/DEFINITIONS.md §18), the first
    /// one labelled.
    fn singular(mut self, bands: &[SingularBand]) -> Self {
        for (k, b) in bands.iter().enumerate() {
            let label = if k == 0 { "structural singularity: never chosen" } else { "" };
            self.bands.push(Band { x: [b.from.to_degrees(), b.to.to_degrees()], opacity: 0.3, label: label.into(), color: SINGULAR });
        }
        self
    }

    /// Every y value the chart shows.
    fn y_values(&self) -> impl Iterator<Item = f64> + '_ {
        let curves = self.curves.iter().flat_map(|c| c.xs.iter().zip(c.ys.iter()).map(|(_, &y)| y));
        curves.chain(self.hlines.iter().map(|h| h.y)).chain(self.markers.iter().map(|m| m.y)).filter(|v| v.is_finite())
    }

    fn wants_log(&self) -> bool {
        if self.scale != Scale::Auto {
            return false;
        }
        let (lo, hi) = min_max(self.y_values());
        lo > 0.0 && hi / lo >= 1000.0
    }

    fn x_bounds(&self) -> (f64, f64) {
        let data = self.curves.iter().flat_map(|c| c.xs.iter().copied()).chain(self.markers.iter().map(|m| m.x));
        let given = self.x_range.into_iter().flatten();
        let (lo, hi) = min_max(data.chain(given).filter(|v| v.is_finite()));
        padded(lo, hi, 0.0)
    }

    /// A linear axis always spans zero, and starts there when no value is negative (a volume
    /// or a CI is read from zero; a log axis says so in its label).
    fn y_bounds(&self, log: bool) -> (f64, f64) {
        let (lo, hi) = min_max(self.y_values().filter(|&v| !log || v > 0.0));
        if !log {
            if !(lo.is_finite() && hi.is_finite()) {
                return (0.0, 1.0);
            }
            let (lo, hi) = (lo.min(0.0), hi.max(0.0));
            let (a, b) = padded(lo, hi, 0.06);
            return (if lo >= 0.0 { 0.0 } else { a }, if hi <= 0.0 && lo < 0.0 { 0.0 } else { b });
        }
        if !(lo > 0.0 && hi.is_finite()) {
            return (0.1, 10.0);
        }
        let pad = (hi / lo).max(4.0).powf(0.06);
        (lo / pad, hi * pad)
    }
}

/// (min, max) of the values; (+∞, −∞) when there are none.
fn min_max(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)))
}

/// A range plotters can draw: (0, 1) when empty, widened when degenerate, padded by `frac`.
fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-9 * lo.abs().max(hi.abs()) || span <= f64::MIN_POSITIVE {
        let pad = if hi != 0.0 { hi.abs() * 0.1 } else { 1.0 };
        return (lo - pad, hi + pad);
    }
    (lo - span * frac, hi + span * frac)
}

/// The pieces of `[lo, hi]`, shifted by multiples of 360°, inside `[a, b]`.
fn wrap_band([lo, hi]: [f64; 2], (a, b): (f64, f64)) -> Vec<[f64; 2]> {
    if !(lo.is_finite() && hi.is_finite()) || hi < lo {
        return Vec::new();
    }
    if hi - lo >= 360.0 - 1e-9 {
        return vec![[a, b]];
    }
    (-3..=3)
        .map(|k| [lo + 360.0 * k as f64, hi + 360.0 * k as f64])
        .filter(|[l, h]| *h >= a - 1e-9 && *l <= b + 1e-9)
        .map(|[l, h]| [l.max(a), h.min(b)])
        .collect()
}

/// Runs of usable points (finite; positive on a log axis).
fn segments(xs: &[f64], ys: &[f64], log: bool) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut run = Vec::new();
    for (&x, &y) in xs.iter().zip(ys) {
        if x.is_finite() && y.is_finite() && (!log || y > 0.0) {
            run.push((x, y));
        } else if !run.is_empty() {
            out.push(std::mem::take(&mut run));
        }
    }
    if !run.is_empty() {
        out.push(run);
    }
    out
}

/// The chart as an inline `<svg>`, or a note saying why it could not be drawn.
fn svg(c: &Chart) -> String {
    let mut buf = String::new();
    let drawn = {
        let root = SVGBackend::with_string(&mut buf, c.size).into_drawing_area();
        draw(&root, c).and_then(|_| root.present().map_err(|e| e.to_string()))
    };
    match drawn {
        Ok(()) => buf,
        Err(e) => format!("<p class=\"error-box\">chart not drawn: {}</p>", esc(e)),
    }
}

fn draw(root: &DrawingArea<SVGBackend<'_>, Shift>, c: &Chart) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let x = c.x_bounds();
    let log = c.wants_log();
    let y = c.y_bounds(log);
    if log {
        plot(root, c, x, y, (y.0..y.1).log_scale(), true)
    } else {
        plot(root, c, x, y, y.0..y.1, false)
    }
}

/// Draws `c` on a linear x-axis over `x` and the y-axis `y_axis` spanning `y`.
fn plot<Y>(root: &DrawingArea<SVGBackend<'_>, Shift>, c: &Chart, x: (f64, f64), y: (f64, f64), y_axis: Y, log: bool) -> Result<(), String>
where
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let e = |e: DrawingAreaErrorKind<std::io::Error>| e.to_string();
    let mut chart = ChartBuilder::on(root)
        .margin(8)
        .margin_right(16)
        .x_label_area_size(40)
        .y_label_area_size(66)
        .build_cartesian_2d(x.0..x.1, y_axis)
        .map_err(e)?;
    let y_desc = if log { format!("{} (log scale)", c.y_desc) } else { c.y_desc.clone() };
    chart
        .configure_mesh()
        .x_desc(c.x_desc)
        .y_desc(y_desc)
        .x_labels(9)
        .y_labels(6)
        .x_label_formatter(&|v| num(*v))
        .y_label_formatter(&|v| num(*v))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .bold_line_style(BLACK.mix(0.1))
        .light_line_style(TRANSPARENT)
        .draw()
        .map_err(e)?;

    for b in &c.bands {
        let style = b.color.mix(b.opacity);
        for [l, h] in wrap_band(b.x, x) {
            if h - l > 1e-9 {
                chart.draw_series(std::iter::once(Rectangle::new([(l, y.0), (h, y.1)], style.filled()))).map_err(e)?;
            } else {
                let line = PathElement::new(vec![(l, y.0), (l, y.1)], b.color.mix(0.8).stroke_width(3));
                chart.draw_series(std::iter::once(line)).map_err(e)?;
            }
        }
    }
    for h in c.hlines.iter().filter(|h| h.y.is_finite() && (!log || h.y > 0.0)) {
        let line = DashedLineSeries::new(vec![(x.0, h.y), (x.1, h.y)], 7, 4, h.color.stroke_width(2));
        chart.draw_series(line).map_err(e)?;
    }
    for cv in &c.curves {
        let style = cv.color.stroke_width(2);
        for seg in segments(&cv.xs, &cv.ys, log) {
            if seg.len() == 1 {
                chart.draw_series(seg.into_iter().map(|p| Circle::new(p, 3, style.filled()))).map_err(e)?;
            } else {
                chart.draw_series(LineSeries::new(seg, style)).map_err(e)?;
            }
        }
    }
    for m in c.markers.iter().filter(|m| m.x.is_finite() && m.y.is_finite() && (!log || m.y > 0.0)) {
        let dot = EmptyElement::at((m.x, m.y)) + Circle::new((0, 0), 5, m.color.filled()) + Circle::new((0, 0), 8, m.color.stroke_width(2));
        chart.draw_series(std::iter::once(dot)).map_err(e)?;
    }
    Ok(())
}

fn css_color(c: RGBColor) -> String {
    format!("rgb({},{},{})", c.0, c.1, c.2)
}

/// The key of a chart, from what it draws.
fn key(c: &Chart) -> String {
    let entry =
        |class: &str, style: String, label: &str| format!("<span><i class=\"sw {class}\" style=\"{style}\"></i>{}</span>", esc(label));
    let mut out: Vec<String> = c
        .curves
        .iter()
        .filter(|cv| !cv.label.is_empty())
        .map(|cv| entry("", format!("border-color:{}", css_color(cv.color)), &cv.label))
        .collect();
    out.extend(c.hlines.iter().map(|h| entry("dash", format!("border-color:{}", css_color(h.color)), &h.label)));
    out.extend(
        c.bands
            .iter()
            .filter(|b| !b.label.is_empty())
            .map(|b| entry("band", format!("background:{}", band_css(b.color, b.opacity)), &b.label)),
    );
    out.extend(c.markers.iter().map(|m| entry("dot", format!("background:{}", css_color(m.color)), &m.label)));
    format!("<p class=\"key\">{}</p>", out.concat())
}

fn band_css(c: RGBColor, opacity: f64) -> String {
    format!("rgba({},{},{},{})", c.0, c.1, c.2, opacity)
}

/// The chart and, when it has one, its key.
fn chart_html(c: &Chart) -> String {
    if c.legend {
        svg(c) + &key(c)
    } else {
        svg(c)
    }
}

// ---------------------------------------------------------------------------------------------
// Sections

fn physical_limits(r: &PaperResults, joint: JointNumber) -> Option<[f64; 2]> {
    r.model.joints.iter().find(|j| j.number == joint).map(|j| j.limits.degrees())
}

fn is_physical(r: &PaperResults, joint: JointNumber, l: [f64; 2]) -> bool {
    physical_limits(r, joint).is_some_and(|p| (p[0] - l[0]).abs() < 1e-6 && (p[1] - l[1]).abs() < 1e-6)
}

/// `J2 [-90°, -90°], J3 all but (87°, 96°); J1, J5, J7 physical`.
fn limits_list(r: &PaperResults, limits: &[JointState]) -> String {
    let limits: Vec<(JointNumber, [f64; 2])> = limits.iter().map(|s| (s.joint, s.limits.degrees())).collect();
    // A limit past the joint's physical range wraps across ±180° (a one-turn joint's run).
    let text = |j: JointNumber, l: [f64; 2]| {
        let wrapped = physical_limits(r, j).is_some_and(|p| l[0] < p[0] - 1e-9 || l[1] > p[1] + 1e-9);
        interval_text(l, wrapped)
    };
    let set: Vec<String> = limits.iter().filter(|(j, l)| !is_physical(r, *j, *l)).map(|(j, l)| format!("J{j} {}", text(*j, *l))).collect();
    let physical: Vec<String> = limits.iter().filter(|(j, l)| is_physical(r, *j, *l)).map(|(j, _)| format!("J{j}")).collect();
    let mut parts = Vec::new();
    if !set.is_empty() {
        parts.push(set.join(", "));
    }
    if !physical.is_empty() {
        parts.push(format!("{} physical", physical.join(", ")));
    }
    if parts.is_empty() {
        "—".into()
    } else {
        parts.join("; ")
    }
}

fn head(r: &PaperResults) -> String {
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>kinfault report: {}</title>\n<style>\n{CSS}{MAP_STYLE}</style></head>\n<body><main>\n\
         <h1>kinfault: joint-failure study of {}</h1>\n\
         <p class=\"lead\">A reproduction of Section IV of “Coping Strategy for Multi-Joint Multi-Type Asynchronous Failure \
         of a Space Manipulator”: how the arm degrades when a joint locks or swings free, the artificial joint limits that keep a task \
         feasible after one failure (Figs. 4–8), the coping strategy over two failures (Fig. 9), how the CKPI of a lock angle is made (Fig. 10) \
         and, beyond the paper, the failure-tolerance map of every single and double failure. It closes with recommendations. \
         Angles are in degrees, volumes in m³.</p>\n{}{}",
        esc(&r.model.name),
        esc(&r.model.name),
        run_box(r),
        contents(r)
    )
}

/// The header's record of the run: command line, version, date, seed, N and machine.
fn run_box(r: &PaperResults) -> String {
    let s = &r.settings;
    let mut rows: Vec<(&str, String)> = Vec::new();
    match &s.invocation {
        Some(i) => {
            rows.push(("command line", format!("<code>{}</code>", esc(&i.command_line))));
            rows.push(("kinfault", esc(&i.version)));
            rows.push(("started (UTC)", esc(&i.started_utc)));
        }
        None => {
            rows.push(("kinfault", esc(s.kinfault_version)));
            rows.push((
                "command line, date, machine",
                "not recorded: the study was run through the library, not the <code>kinfault</code> binary".into(),
            ));
        }
    }
    rows.push(("model", esc(&s.model)));
    rows.push(("seed", s.seed.to_string()));
    rows.push(("samples N", s.samples.to_string()));
    rows.push(("W_OF estimate", esc(orientation_estimator_description(s.orientation_ik))));
    rows.push((
        "Δq",
        esc(format!(
            "{} (volume cases), {} (CKPI cases, Figs. 9–10, map){}",
            deg(s.step.to_degrees()),
            deg(s.ckpi_step.to_degrees()),
            if s.quick { "; --quick settings" } else { "" }
        )),
    ));
    if let Some(i) = &s.invocation {
        let m = &i.machine;
        let mut parts = Vec::new();
        if let Some(cpu) = &m.cpu {
            parts.push(cpu.clone());
        }
        match (m.cores, m.hardware_threads) {
            (Some(c), Some(t)) => parts.push(format!("{c} cores, {t} hardware threads")),
            (Some(c), None) => parts.push(format!("{c} cores")),
            (None, Some(t)) => parts.push(format!("{t} hardware threads")),
            (None, None) => {}
        }
        parts.push(format!("{} ({})", m.os, m.arch));
        rows.push(("machine", esc(parts.join("; "))));
    }
    rows.push(("worker threads", s.threads.to_string()));
    rows.push(("study time", esc(seconds(r.total_seconds))));
    let items: String = rows.iter().map(|(k, v)| format!("<dt>{}</dt><dd>{v}</dd>", esc(k))).collect();
    format!("<section id=\"run\" class=\"run\"><h2>This run</h2>\n<dl>{items}</dl></section>\n")
}

/// Links to every section.
fn contents(r: &PaperResults) -> String {
    let mut links = vec![("model", "Model".to_string()), ("normal", "Healthy arm".to_string())];
    for c in &r.limit_cases {
        links.push(("", format!("Fig. {}", c.figure)));
    }
    links.push(("fig9", "Fig. 9".into()));
    links.push(("fig10", "Fig. 10".into()));
    links.push(("other-definition", "Other CKPI definition".into()));
    if r.tolerance.is_some() {
        links.push(("tolerance", "Failure-tolerance map".into()));
    }
    links.push(("recommendations", "Recommendations".into()));
    links.push(("settings", "Settings and timing".into()));
    let mut figures = r.limit_cases.iter().map(|c| c.figure);
    let items: Vec<String> = links
        .iter()
        .map(|(id, label)| {
            let id = if id.is_empty() { format!("fig{}", figures.next().unwrap_or(0)) } else { id.to_string() };
            format!("<a href=\"#{id}\">{}</a>", esc(label))
        })
        .collect();
    format!("<nav class=\"contents\">{}</nav>\n", items.join(" · "))
}

fn xyz(v: [f64; 3]) -> String {
    format!("({}, {}, {})", num(v[0]), num(v[1]), num(v[2]))
}

fn model_section(r: &PaperResults) -> String {
    let m = &r.model;
    let rows: Vec<Vec<String>> = m
        .joints
        .iter()
        .map(|j| {
            vec![format!("J{}", j.number), esc(&j.name), esc(xyz(j.axis)), esc(xyz(j.origin_xyz_m)), esc(interval(j.limits.degrees()))]
        })
        .collect();
    format!(
        "<section id=\"model\"><h2>Model</h2>\n{}{}{}</section>\n",
        lead(&format!(
            "The arm every case is computed on: {} moving joints, numbered from the base. \
             Each row gives a joint's axis, its origin offset and its physical limits: the range it moves over when healthy, \
             which is also the range of lock angles every sweep covers.",
            m.dof
        )),
        meta(&[("name", m.name.clone()), ("D_f (moving joints)", m.dof.to_string()), ("tool offset (m)", xyz(m.tool_xyz_m))]),
        table("joints", &["joint", "name", "axis", "origin offset (m)", "physical limits"], &rows)
    )
}

fn normal_section(r: &PaperResults) -> String {
    use kinfault::ckpi::{SubIndex, ALL_SUB_INDICES};
    let n = &r.normal;
    let label = |s: SubIndex| match s {
        SubIndex::ReachableVolume => "reachable volume V_P (m³)",
        SubIndex::PartialOrientationVolume => "partial-orientation volume (m³)",
        SubIndex::FullOrientationVolume => "full-orientation volume W_OF (m³)",
        SubIndex::MinSingularValueMean => "mean minimum singular value s̄_G",
        SubIndex::MinSingularValueStd => "its fluctuation ŝ_G",
        SubIndex::ConditionNumberMean => "mean condition number k̄_G",
        SubIndex::ConditionNumberStd => "its fluctuation k̂_G",
        SubIndex::DexterityMean => "mean dexterity 1/k",
        SubIndex::ManipulabilityMean => "mean manipulability w",
    };
    let or_dash = |x: f64, text: String| if x.is_finite() { text } else { "—".to_string() };
    let mut rows: Vec<Vec<String>> = ALL_SUB_INDICES
        .iter()
        .map(|&s| {
            let (se, [lo, hi]) = (s.standard_error(n), s.interval_95(n));
            vec![esc(label(s)), num(s.value(n)), or_dash(se, num(se)), or_dash(lo, format!("[{}, {}]", num(lo), num(hi)))]
        })
        .collect();
    let capped = format!("{} %", num(100.0 * n.condition_clamped_fraction));
    rows.push(vec!["samples whose k was capped".to_string(), capped, String::new(), String::new()]);
    let scale = kinfault::ckpi::bias_bound_scale(n.samples);
    let scaled = if scale > 1.0 { format!(", {} times the default N's at this N", num(scale)) } else { String::new() };
    let errors = format!(
        "<p class=\"note\">Standard errors: jackknife over {} sample blocks. A 95 % interval is ±{} of them, widened by the \
         figure's bias bound, measured against closed forms and longer runs{scaled} (docs/ESTIMATORS.md, \"Error bars\" and \"Bias\").</p>\n",
        kinfault::workspace::jackknife::BLOCKS,
        kinfault::workspace::jackknife::T_95
    );
    format!(
        "<section id=\"normal\"><h2>The healthy arm</h2>\n{}{}{errors}</section>\n",
        lead(&format!(
            "The arm before any failure, every joint free over its physical limits, estimated from N = {} random joint configurations. \
             V_P is the volume the tool point reaches, W_OF the part of it reached in (almost) every orientation; s̄_G, k̄_G and their \
             fluctuations are the global means of the smallest singular value and the condition number of the Jacobian. \
             These six are the sub-indices of the CKPI; each failure case below compares the degraded arm with them.",
            n.samples
        )),
        table("kv", &["quantity", "value", "standard error", "95 % interval"], &rows)
    )
}

fn limits_figure(r: &PaperResults, case: &LimitsCase) -> String {
    let mode = name_of(&case.mode);
    let verb = if mode == "maintain" { "Maintain" } else { "Release" };
    let title = format!("{verb} the artificial limits of healthy joints; criterion {}", case.criterion);
    let mut facts = vec![("criterion", case.criterion.clone()), ("mode", mode), ("Δq", deg(case.step.to_degrees()))];
    if let Some(res) = case.outcome.ok() {
        facts.push(("method", name_of(&res.method)));
        facts.push(("iterations", res.iterations.to_string()));
        facts.push(("converged", res.converged.map(yes_no).unwrap_or("— (single pass)").to_string()));
    }
    facts.push(("time", seconds(case.outcome.seconds)));
    let body = match (&case.outcome.result, &case.unsolved) {
        (None, Some(u)) => {
            error_box(case.outcome.error.as_deref().unwrap_or("the study recorded no error message")) + &unsolved_body(r, case, u)
        }
        _ => outcome_body(&case.outcome, |res| limits_body(r, case, res)),
    };
    figure_section(case.figure, &title, &facts, &limits_lead(case), &definitions_if_first(r, case, body))
}

/// The number m of lock angles of a sweep at Δq = `step` (radians) over one turn.
fn angles_per_turn(step: f64) -> f64 {
    (std::f64::consts::TAU / step).round()
}

/// The definitions of CI and m·CI (HTML), given m and a CI threshold.
fn ckpi_definitions(m: f64, threshold: Option<f64>) -> String {
    let at = match threshold {
        Some(t) if t.is_finite() && m.is_finite() => {
            format!(
                " Here m = {}, so the average CI is {} and the threshold CI ≥ {} is m·CI ≥ {}.",
                num(m),
                num(1.0 / m),
                num(t),
                num(m * t)
            )
        }
        _ => String::new(),
    };
    format!(
        "<div class=\"def\"><p><b>CI, the CKPI</b> (comprehensive kinematic performance index, eqs. 16–20 of the paper). \
         Lock one joint at each of the m angles of its sweep; X<sub>jh</sub> is sub-index h of the arm locked at the j-th angle \
         (h = 1…6: W_P, W_OF, s̄_G, ŝ_G, k̄_G, k̂_G; the costs ŝ_G, k̄_G, k̂_G turned into benefits first). \
         P<sub>jh</sub> = X<sub>jh</sub> / Σ<sub>j</sub> X<sub>jh</sub> (eq. 17); \
         e<sub>h</sub> = −(1/ln m) Σ<sub>j</sub> P<sub>jh</sub> ln P<sub>jh</sub> (eq. 18); \
         ω<sub>h</sub> = (1 − e<sub>h</sub>) / Σ<sub>h</sub> (1 − e<sub>h</sub>) (eqs. 19–20); \
         CI<sub>j</sub> = Σ<sub>h</sub> ω<sub>h</sub> P<sub>jh</sub> (eq. 16). \
         A sub-index that varies more over the sweep weighs more. The CI of one sweep sums to 1: it ranks the lock angles of one joint \
         against each other, and a raw threshold such as the paper's 0.006 means something only at the paper's m = 120 (Δq = 3°).</p>\
         <p><b>m·CI, the normalised CKPI</b>: CI<sub>j</sub> times the number m of lock angles in the sweep. 1 is the sweep's average, \
         whatever Δq.{at}</p></div>\n"
    )
}

/// The definitions of CI and m·CI open the first CKPI case's body (where CI first appears).
fn definitions_if_first(r: &PaperResults, case: &LimitsCase, body: String) -> String {
    let first = r.limit_cases.iter().find(|c| c.criterion.starts_with("ckpi")).map(|c| c.figure);
    if first != Some(case.figure) {
        return body;
    }
    let joints = case.outcome.ok().map(|res| res.joints.as_slice()).or(case.unsolved.as_ref().map(|u| u.joints.as_slice())).unwrap_or(&[]);
    let threshold = joints.first().map(|j| j.threshold);
    let m = joints.iter().map(|j| j.angles.len()).max().map(|m| m as f64).unwrap_or_else(|| angles_per_turn(case.step));
    ckpi_definitions(m, threshold) + &body
}

/// Whether a criterion string is a volume (`volume:1500`, `volume-ratio:0.4`, `*-volume:…`).
fn is_volume(criterion: &str) -> bool {
    criterion.split(':').next().unwrap_or("").trim_end_matches("-ratio").ends_with("volume")
}

/// What a limits figure shows and how to read it.
fn limits_lead(case: &LimitsCase) -> String {
    let spec = case.criterion.as_str();
    let (name, value) = spec.split_once(':').unwrap_or((spec, ""));
    let measure = if name.starts_with("volume") {
        "V_P, the reachable volume of the arm with the joint locked at that angle (y, from zero)".to_string()
    } else if name.starts_with("ckpi") {
        "CI, the CKPI of that lock angle among the joint's sweep (y; defined below)".to_string()
    } else {
        format!("{}, with the joint locked at that angle (y)", esc(criterion_axis(spec)))
    };
    let threshold = if name.ends_with("-ratio") {
        format!(
            "{} × V̂, the same measure of the unfailed arm under the limits of the previous pass (it moves from pass to pass)",
            esc(value)
        )
    } else {
        format!("{} {}", esc(value), if name.starts_with("volume") { "m³" } else { "" })
    };
    let others = if name_of(&case.mode) == "maintain" {
        "the other joints keep the artificial limits of the previous pass, and passes repeat until no limit moves by more than ν"
    } else {
        "the other joints move over their physical limits"
    };
    let step = deg(case.step.to_degrees());
    format!(
        "Each chart locks one joint at every angle of its sweep (x, Δq = {step}) and plots {measure}; {others}. \
         The dashed red line is the threshold, {}. The green band is the joint's artificial limit: the widest run of lock angles \
         that meet the threshold, so that the joint locking anywhere inside it leaves the task feasible (light: it keeps its full range).",
        threshold.trim_end()
    )
}

/// The charts of a case that could not be solved: every joint's curve of the pass that
/// stopped, the threshold, and the best lock of each joint that has no admissible angle.
fn unsolved_body(r: &PaperResults, case: &LimitsCase, u: &kinfault::limits::UnsolvedLimits) -> String {
    let y_desc = criterion_axis(&case.criterion);
    let linear = is_volume(&case.criterion);
    let threshold = u.joints.first().map(|j| num(j.threshold)).unwrap_or_default();
    let mut out = format!(
        "<p class=\"note\">What pass {} computed before it stopped: every joint's curve, with the best lock of each joint that has no admissible angle.</p>\n\
         <p class=\"key\"><span><i class=\"sw\" style=\"border-color:{}\"></i>{} of the arm with the joint locked at the angle</span>\
         <span><i class=\"sw dash\" style=\"border-color:{}\"></i>threshold {}</span>\
         <span><i class=\"sw band\" style=\"background:{}\"></i>limits this pass would set</span>\
         <span><i class=\"sw dot\" style=\"background:{}\"></i>best lock of a joint no angle of which meets the threshold</span></p>\n<div class=\"grid\">\n",
        u.pass,
        css_color(CURVE),
        esc(&y_desc),
        css_color(THRESHOLD),
        esc(&threshold),
        band_css(BAND, 0.22),
        css_color(THRESHOLD)
    );
    for j in &u.joints {
        let best = u.unreachable.iter().find(|b| b.joint == j.joint);
        let (title, band) = match best {
            Some(_) => (format!("J{} {}: no admissible lock angle", j.joint, j.name), None),
            None if j.full_range => (format!("J{} {}: full range", j.joint, j.name), Some((j.limits.degrees(), 0.08))),
            None => (format!("J{} {}: {}", j.joint, j.name, limit_text(j)), Some((j.limits.degrees(), 0.22))),
        };
        let mut chart = Chart::angles((380, 250), y_desc.as_str(), physical_limits(r, j.joint))
            .curve("", degrees(&j.angles), j.values.as_slice(), CURVE)
            .threshold(j.threshold);
        if linear {
            chart.scale = Scale::Linear;
        }
        if let Some((l, o)) = band {
            chart = chart.band(l, o, "");
        }
        let mut notes = Vec::new();
        if let Some(b) = best {
            chart = chart.marker(b.angle.to_degrees(), b.value, "", THRESHOLD);
            let short = if b.threshold != 0.0 {
                format!(", {:.1} % short", 100.0 * (b.threshold - b.value).abs() / b.threshold.abs())
            } else {
                String::new()
            };
            notes.push(esc(format!(
                "best: {} at {} against the threshold {}{short}",
                num(b.value),
                deg(b.angle.to_degrees()),
                num(b.threshold)
            )));
        }
        if let Some(n) = invariance_note(j.invariance) {
            notes.push(format!("<span class=\"invariant\">{}</span>", esc(n)));
        }
        out.push_str(&chart_cell(&title, &notes, chart_html(&chart)));
    }
    out.push_str("</div>\n");
    if !u.history.is_empty() {
        let joints: Vec<String> = u.joints.iter().map(|j| format!("J{}", j.joint)).collect();
        let mut header = vec!["pass"];
        header.extend(joints.iter().map(String::as_str));
        let rows: Vec<Vec<String>> = u
            .history
            .iter()
            .enumerate()
            .map(|(k, pass)| std::iter::once((k + 1).to_string()).chain(pass.iter().map(|l| esc(interval(l.degrees())))).collect())
            .collect();
        out.push_str(&format!(
            "<details><summary>Limits after each finished pass ({})</summary>\n{}</details>\n",
            u.history.len(),
            table("history", &header, &rows)
        ));
    }
    out
}

fn limits_body(r: &PaperResults, case: &LimitsCase, res: &LimitsResult) -> String {
    let y_desc = criterion_axis(&case.criterion);
    let threshold = res.joints.first().map(|j| num(j.threshold)).unwrap_or_default();
    let mut out = format!(
        "<p class=\"key\"><span><i class=\"sw\" style=\"border-color:{}\"></i>{} of the arm with the joint locked at the angle</span>\
         <span><i class=\"sw dash\" style=\"border-color:{}\"></i>threshold {}</span>\
         <span><i class=\"sw\" style=\"border-color:{}\"></i>± 2 jackknife standard errors</span>\
         <span><i class=\"sw band\" style=\"background:{}\"></i>chosen limits (lighter: full range)</span>{}</p>\n<div class=\"grid\">\n",
        css_color(CURVE),
        esc(&y_desc),
        css_color(THRESHOLD),
        esc(&threshold),
        css_color(GRAY),
        band_css(BAND, 0.22),
        if res.joints.iter().any(|j| !j.lower_bound_values.is_empty()) {
            format!(
                "<span><i class=\"sw\" style=\"border-color:{}\"></i>the same with W_OF at 0 where it is not resolved in K</span>",
                css_color(LOWER_BOUND)
            )
        } else {
            String::new()
        }
    );
    for j in &res.joints {
        out.push_str(&joint_chart(r, j, &y_desc, is_volume(&case.criterion)));
    }
    out.push_str("</div>\n<h3>Limits: ours and the paper's</h3>\n");
    out.push_str(&limits_table(case, res));
    out.push_str(&history(res));
    out
}

/// One joint's chart of a limits case; a volume (`linear`) is always drawn on a linear axis
/// from zero.
fn joint_chart(r: &PaperResults, j: &JointLimits, y_desc: &str, linear: bool) -> String {
    let limits = if j.full_range { "full range".to_string() } else { limit_text(j) };
    let title = format!("J{} {}: {limits}", j.joint, j.name);
    let mut chart = Chart::angles((380, 250), y_desc, physical_limits(r, j.joint));
    // The noise about each value, under the curve: an angle whose band holds the threshold is
    // `within_noise`.
    if j.standard_errors.len() == j.values.len() && j.standard_errors.iter().any(|e| e.is_finite()) {
        for sign in [1.0, -1.0] {
            let off: Vec<f64> = j.values.iter().zip(&j.standard_errors).map(|(v, e)| v + sign * 2.0 * e).collect();
            chart = chart.curve("", degrees(&j.angles), off, GRAY);
        }
    }
    // With W_OF at 0 where it is not resolved in K: the other end of what its bias leaves open.
    if j.lower_bound_values.len() == j.values.len() {
        chart = chart.curve("", degrees(&j.angles), j.lower_bound_values.as_slice(), LOWER_BOUND);
    }
    let mut chart = chart
        .curve("", degrees(&j.angles), j.values.as_slice(), CURVE)
        .threshold(j.threshold)
        .band(j.limits.degrees(), if j.full_range { 0.08 } else { 0.22 }, "")
        .singular(&j.singular_bands);
    if linear {
        chart.scale = Scale::Linear;
    }
    let mut notes = Vec::new();
    if let Some(n) = invariance_note(j.invariance) {
        notes.push(format!("<span class=\"invariant\">{}</span>", esc(n)));
    }
    if j.values.iter().all(|v| !v.is_finite()) {
        notes.push("no finite values to draw".into());
    }
    if let Some(n) = &j.singular_note {
        notes.push(format!("<span class=\"singular\">{}</span>", esc(n)));
    }
    if let Some(n) = &j.resolution_note {
        notes.push(format!("<span class=\"unresolved\">{}</span>", esc(n)));
    }
    chart_cell(&title, &notes, chart_html(&chart))
}

fn limits_table(case: &LimitsCase, res: &LimitsResult) -> String {
    let paper = case.paper_limits_deg.is_some();
    let step = case.step.to_degrees();
    let mut header = vec!["joint", "name", "ours"];
    if paper {
        header.extend(["paper", "Δ lower", "Δ upper"]);
    }
    header.extend(["angles meeting the criterion", "sweep"]);
    let rows: Vec<Vec<String>> = res
        .joints
        .iter()
        .map(|j| {
            let mut row = vec![format!("J{}", j.joint), esc(&j.name), esc(limit_text(j))];
            if paper {
                row.extend(paper_cells(step, case.paper_limits_deg.as_ref().and_then(|p| p.get(j.joint.get() - 1)).copied(), j));
            }
            let (first, last) = min_max(j.angles.iter().map(|a| a.to_degrees()));
            let run = |r: &[f64; 2]| {
                let r = [r[0].to_degrees(), r[1].to_degrees()];
                interval_text(r, r[0] < first - 1e-9 || r[1] > last + 1e-9)
            };
            let runs: Vec<String> = j.runs.iter().map(run).collect();
            row.push(esc(if runs.is_empty() { "none".into() } else { runs.join(" ∪ ") }));
            row.push(esc(if j.invariance == Invariance::None {
                "swept".into()
            } else {
                format!("invariant ({})", name_of(&j.invariance).replace('_', " "))
            }));
            row
        })
        .collect();
    let mut out = table(if paper { "compare paper-compare" } else { "compare" }, &header, &rows);
    if let Some(j) = res.joints.iter().find(|j| wraps(j)) {
        let [lo, hi] = j.limits.degrees();
        let (a, b) = if hi > 180.0 { (lo, hi - 360.0) } else { (lo + 360.0, hi) };
        out.push_str(&format!(
            "<p class=\"note\">Limits that wrap around ±180°: J{}'s {} run from {} up to 180° and on from −180° to {}.</p>\n",
            j.joint,
            esc(limit_text(j)),
            esc(deg(a)),
            esc(deg(b))
        ));
    }
    if paper {
        out.push_str(&format!("<p class=\"note\">Δ = ours − paper; highlighted when larger than Δq = {}.</p>\n", esc(deg(step))));
    } else {
        out.push_str("<p class=\"note\">The paper reports limits only for its own arm (ssrms-5m).</p>\n");
    }
    out
}

/// Limits that wrap around: a run of a one-turn joint's lock angles across ±180°, which the
/// library splits into two intervals inside the physical range (`admissible`). A joint whose
/// physical range itself reaches past 180° (the Panda's J6, [−1°, 215°]) does not wrap.
fn wraps(j: &JointLimits) -> bool {
    j.admissible.len() > 1
}

fn paper_cells(step: f64, paper: Option<[f64; 2]>, j: &JointLimits) -> Vec<String> {
    let Some(p) = paper else { return vec!["—".into(), "—".into(), "—".into()] };
    let cell = |d: f64| {
        let class = if d.abs() > step + 1e-9 { " class=\"big\"" } else { "" };
        format!("<span{class}>{}</span>", esc(signed_deg(d)))
    };
    let l = j.limits.degrees();
    vec![esc(interval(p)), cell(l[0] - p[0]), cell(l[1] - p[1])]
}

fn history(res: &LimitsResult) -> String {
    if res.history.len() < 2 {
        return String::new();
    }
    let joints: Vec<String> = res.joints.iter().map(|j| format!("J{}", j.joint)).collect();
    let mut header = vec!["pass"];
    header.extend(joints.iter().map(String::as_str));
    let rows: Vec<Vec<String>> = res
        .history
        .iter()
        .enumerate()
        .map(|(k, pass)| std::iter::once((k + 1).to_string()).chain(pass.iter().map(|l| esc(interval(l.degrees())))).collect())
        .collect();
    format!("<details><summary>Limits after each pass ({})</summary>\n{}</details>\n", res.history.len(), table("history", &header, &rows))
}

fn coping_figure(r: &PaperResults) -> String {
    let o = &r.coping;
    let mut facts = Vec::new();
    if let Some(c) = o.ok() {
        facts.push(("criterion", c.criterion.clone()));
        facts.push(("mode", name_of(&c.mode)));
        facts.push(("events", c.events.len().to_string()));
    }
    facts.push(("Δq", deg(r.settings.ckpi_step.to_degrees())));
    facts.push(("free-swinging stop", opt(r.settings.free_swing_stop.map(f64::to_degrees), deg)));
    facts.push(("time", seconds(o.seconds)));
    let body = outcome_body(o, |c| coping_body(r, c));
    let events: Vec<String> = o.ok().map_or_else(Vec::new, |c| {
        c.events
            .iter()
            .map(|e| match e.outcome.event.kind() {
                "locked" => format!("a J{} lock", e.outcome.event.joint()),
                _ => format!("a J{} free-swinging failure", e.outcome.event.joint()),
            })
            .collect()
    });
    let start = recommended_case(r).map_or_else(
        || "the artificial limits of the scenario's task".to_string(),
        |c| format!("the artificial limits of Fig. {}", c.figure),
    );
    let title = if events.is_empty() { "The coping scenario".to_string() } else { format!("Coping with {}", events.join(", then ")) };
    let lead_html = format!(
        "The coping strategy over the study's scenario (the paper's: J2 locks at its worst angle inside its limits, then J6 fails \
         free-swinging): the arm starts under {start}. The timeline gives, per event, the lock angle, the CI it leaves against the threshold and \
         the limits in force afterwards (release mode: the healthy joints go back to their physical limits once the arm has only six). \
         Each chart is the failed joint's CI against its lock angle, with the other joints over the limits in force before the event: \
         a locked joint is judged where it locked; a free-swinging joint is driven to the angle of highest CI (among ties, the nearest to where it stopped)."
    );
    figure_section(9, &title, &facts, &lead_html, &body)
}

fn coping_body(r: &PaperResults, c: &CopingReport) -> String {
    let mut out = String::from("<h3>Timeline</h3>\n");
    out.push_str(&timeline(r, c));
    if let Some(p) = paper_coping_table(r, c) {
        out.push_str("<h3>Ours and the paper's</h3>\n");
        out.push_str(&p);
    }
    out.push_str("<div class=\"grid wide\">\n");
    let mut before = c.initial.limits.as_slice();
    for (k, e) in c.events.iter().enumerate() {
        out.push_str(&event_chart(r, k + 1, e, before));
        before = e.after.limits.as_slice();
    }
    out.push_str("</div>\n");
    out
}

fn event_title(k: usize, e: &CopingStep) -> String {
    let (ev, o) = (&e.outcome.event, &e.outcome);
    if ev.kind() == "free-swinging" {
        format!(
            "Event {k}: J{} free-swinging (stopped at {}), locked at {}",
            ev.joint(),
            deg(ev.angle().to_degrees()),
            deg(o.lock_angle.to_degrees())
        )
    } else {
        format!("Event {k}: J{} {} at {}", ev.joint(), ev.kind(), deg(o.lock_angle.to_degrees()))
    }
}

fn timeline(r: &PaperResults, c: &CopingReport) -> String {
    let header = [
        "step",
        "event",
        "joint",
        "event angle",
        "lock angle",
        "value (± 2 s.e.) vs threshold",
        "result",
        "D_f after",
        "limits after",
        "worst within limits",
        "worst without limits (at)",
        "warnings",
    ];
    let mut rows = vec![vec![
        "start".into(),
        "initial artificial limits".into(),
        "—".into(),
        "—".into(),
        "—".into(),
        "—".into(),
        "—".into(),
        r.model.dof.to_string(),
        format!(
            "<b>{}</b> (Fig. 8)<br>{}",
            if c.initial.artificial_limits { "artificial" } else { "physical" },
            esc(limits_list(r, &c.initial.limits))
        ),
        "—".into(),
        "—".into(),
        String::new(),
    ]];
    for (k, step) in c.events.iter().enumerate() {
        let e = &step.outcome;
        let cmp = if e.value >= e.threshold {
            "≥"
        } else if e.value < e.threshold {
            "<"
        } else {
            "vs"
        };
        let worst_without = match (e.worst_without_limits, e.worst_without_limits_angle) {
            (Some(w), Some(a)) => format!("{} (at {})", num(w), deg(a.to_degrees())),
            (w, _) => opt(w, num),
        };
        let kind_of_limits = if step.after.artificial_limits { "artificial" } else { "physical" };
        rows.push(vec![
            (k + 1).to_string(),
            esc(e.event.kind()),
            format!("J{}", e.event.joint()),
            esc(deg(e.event.angle().to_degrees())),
            esc(deg(e.lock_angle.to_degrees())),
            esc(format!("{} {cmp} {}", with_noise(e.value, e.standard_error), num(e.threshold))),
            if e.within_noise {
                format!("{}<br><span class=\"note\">within two standard errors of the threshold</span>", pass_fail(e.pass))
            } else {
                pass_fail(e.pass).into()
            },
            step.after.moving_joints.to_string(),
            format!("<b>{kind_of_limits}</b><br>{}", esc(limits_list(r, &step.after.limits))),
            esc(opt(e.worst_within_limits, num)),
            esc(worst_without),
            e.warnings.iter().map(esc).collect::<Vec<_>>().join("<br>"),
        ]);
    }
    table("timeline", &header, &rows)
}

fn event_of<'a>(c: &'a CopingReport, kind: &str, joint: usize) -> Option<&'a kinfault::strategy::StepOutcome> {
    c.events.iter().map(|e| &e.outcome).find(|e| e.event.kind() == kind && e.event.joint().get() == joint)
}

fn paper_coping_table(r: &PaperResults, c: &CopingReport) -> Option<String> {
    let p = r.paper.as_ref()?;
    let j2 = event_of(c, "locked", 2);
    let j6 = event_of(c, "free-swinging", 6);
    let pm = |a: [f64; 2]| format!("{} / {}", deg(a[0]), deg(a[1]));
    let rows = [
        ("J2 lock angle (its worst inside the limits)", opt(j2.map(|e| e.lock_angle.to_degrees()), deg), deg(p.j2_lock_angle_deg)),
        ("CI with J2 locked there", opt(j2.map(|e| e.value), num), num(p.j2_ckpi)),
        ("CI without artificial limits (worst J2 lock)", opt(j2.and_then(|e| e.worst_without_limits), num), num(p.j2_ckpi_without_limits)),
        ("J6 optimal lock angle", opt(j6.map(|e| e.lock_angle.to_degrees()), deg), pm(p.j6_lock_angle_deg)),
        ("CI with J6 locked there", opt(j6.map(|e| e.value), num), num(p.j6_ckpi)),
        ("threshold", opt(c.events.first().map(|e| e.outcome.threshold), num), num(p.threshold)),
    ];
    let rows: Vec<Vec<String>> = rows.iter().map(|(k, ours, paper)| vec![esc(k), esc(ours), esc(paper)]).collect();
    Some(table("compare paper-compare", &["quantity", "ours", "paper"], &rows))
}

/// The paper's points for an event of its scenario.
fn paper_points(r: &PaperResults, e: &CopingStep) -> Vec<(f64, f64)> {
    let Some(p) = &r.paper else { return Vec::new() };
    match (e.outcome.event.kind(), e.outcome.event.joint().get()) {
        ("locked", 2) => vec![(p.j2_lock_angle_deg, p.j2_ckpi)],
        ("free-swinging", 6) => p.j6_lock_angle_deg.iter().map(|&a| (a, p.j6_ckpi)).collect(),
        _ => Vec::new(),
    }
}

fn event_chart(r: &PaperResults, k: usize, step: &CopingStep, before: &[JointState]) -> String {
    let e = &step.outcome;
    let joint = e.event.joint();
    let curve = format!("CI of the arm with J{joint} locked at the angle");
    let ours = format!("our lock: {}, CI {}", deg(e.lock_angle.to_degrees()), num(e.value));
    let mut chart = Chart::angles((560, 320), "CI", physical_limits(r, joint))
        .curve(curve, degrees(&e.angles), e.values.as_slice(), CURVE)
        .threshold(e.threshold)
        .marker(e.lock_angle.to_degrees(), e.value, ours, OURS);
    chart.legend = true;
    if let (Some(w), Some(a)) = (e.worst_without_limits, e.worst_without_limits_angle.map(f64::to_degrees)) {
        chart = chart.marker(a, w, format!("worst lock without limits: {}, CI {}", deg(a), num(w)), GRAY);
    }
    for (a, v) in paper_points(r, step) {
        chart = chart.marker(a, v, format!("paper: {}, CI {}", deg(a), num(v)), PAPER);
    }
    if let Some(l) = before.iter().find(|s| s.joint == joint).map(|s| s.limits.degrees()) {
        let full = l[1] - l[0] >= 360.0 - 1e-9 || is_physical(r, joint, l);
        chart = chart.band(l, if full { 0.08 } else { 0.22 }, format!("J{joint}'s limits before the event: {}", interval(l)));
    }
    chart = chart.singular(&e.singular_bands);
    let mut notes = Vec::new();
    if e.angles.is_empty() {
        notes.push("no curve recorded for this event".into());
    }
    chart_cell(&event_title(k, step), &notes, chart_html(&chart))
}

fn lock_figure(r: &PaperResults) -> String {
    let o = &r.lock_analysis;
    let mut facts = Vec::new();
    if let Some(a) = o.ok() {
        facts.push(("joint", format!("J{}", a.joint)));
        facts.push(("angles", a.angles.len().to_string()));
        let at: Vec<String> = a.peak_angles.iter().map(|&x| deg(x.to_degrees())).collect();
        facts.push(("peak CI", format!("{} at {}", with_noise(a.peak_ckpi, a.peak_ckpi_se), at.join(", "))));
        facts.push(("peak m·CI", num(a.peak_ckpi * a.angles.len() as f64)));
        if a.peak_within_noise.len() > 1 {
            facts.push(("within noise of the peak", angle_runs_text(&a.peak_within_noise, &a.angles)));
        }
    }
    facts.push(("Δq", deg(r.settings.ckpi_step.to_degrees())));
    facts.push(("time", seconds(o.seconds)));
    let joint = o.ok().map(|a| a.joint).unwrap_or(JointNumber(4));
    let title = format!("CKPI and its sub-indices against J{joint}'s lock angle");
    let w_of = if r.settings.orientation_ik {
        "W_OF is decided by inverse kinematics at the cells' centres in this run (the default), not by a forward-sampling estimate \
         (<code>--orientation-estimator closing</code>)."
            .to_string()
    } else {
        format!(
            "W_OF is estimated from the forward samples (the closing), which for a locked arm can lie well above the volume it reaches in \
             every orientation; <code>kinfault sweep --joint {joint}</code> (and <code>paper</code> without <code>--quick</code>) \
             decides W_OF's boundary by inverse kinematics instead (about 0.5 s per angle)."
        )
    };
    let lead_html = format!(
        "How the CI of one joint's lock angle is made. Left: the six sub-indices of eq. 16 of the arm with J{joint} locked at the angle \
         (the other joints over their physical limits), each divided by its largest value over the sweep so that they share one axis. \
         Right: the CI they combine into, with the entropy weights in the table below; a sub-index that varies more over the sweep weighs more. \
         The peak is where the treatment strategy locks J{joint} should it swing free as the arm's first failure (release mode). \
         {w_of}"
    );
    figure_section(10, &title, &facts, &lead_html, &outcome_body(o, |a| lock_body(r, a)))
}

/// Column `k` of the sub-index table divided by its largest finite value (as is when that is
/// not positive).
fn normalised_column(a: &LockAnalysis, k: usize) -> Vec<f64> {
    let column: Vec<f64> = a.sub_indices.iter().map(|row| row[k]).collect();
    let (_, max) = min_max(column.iter().copied().filter(|v| v.is_finite()));
    if max > 0.0 && max.is_finite() {
        column.iter().map(|v| v / max).collect()
    } else {
        column
    }
}

fn symbol(a: &LockAnalysis, k: usize) -> String {
    a.symbols.get(k).or(a.names.get(k)).map(|s| s.to_string()).unwrap_or_else(|| format!("index {}", k + 1))
}

fn lock_body(r: &PaperResults, a: &LockAnalysis) -> String {
    let range = physical_limits(r, a.joint);
    let mut subs = Chart::angles((560, 340), "sub-index / its maximum", range);
    subs.scale = Scale::Linear;
    subs.legend = true;
    for (k, &colour) in PALETTE.iter().enumerate() {
        subs = subs.curve(symbol(a, k), degrees(&a.angles), normalised_column(a, k), colour);
    }
    let mut ckpi = Chart::angles((560, 340), "CI", range).curve(
        format!("CI of the arm with J{} locked at the angle", a.joint),
        degrees(&a.angles),
        a.ckpi.as_slice(),
        CURVE,
    );
    if a.ckpi_standard_error.len() == a.ckpi.len() {
        let off = |sign: f64| -> Vec<f64> { a.ckpi.iter().zip(&a.ckpi_standard_error).map(|(c, e)| c + sign * 2.0 * e).collect() };
        let left_out = if a.ckpi_error_leaves_out.is_empty() {
            String::new()
        } else {
            format!(" ({}'s noise left out)", a.ckpi_error_leaves_out.join(", "))
        };
        ckpi = ckpi.curve(format!("CI ± 2 jackknife standard errors{left_out}"), degrees(&a.angles), off(1.0), GRAY).curve(
            "",
            degrees(&a.angles),
            off(-1.0),
            GRAY,
        );
    }
    ckpi.legend = true;
    subs = subs.singular(&a.singular_bands);
    ckpi = ckpi.singular(&a.singular_bands);
    for x in degrees(&a.peak_angles) {
        ckpi = ckpi.marker(x, a.peak_ckpi, format!("our peak: {}, CI {}", deg(x), num(a.peak_ckpi)), OURS);
    }
    if let Some(p) = &r.paper {
        for &x in &p.j4_peak_angle_deg {
            ckpi = ckpi.marker(x, p.j4_peak_ckpi, format!("paper's peak: {}, CI {}", deg(x), num(p.j4_peak_ckpi)), PAPER);
        }
    }
    let mut out = String::from("<div class=\"grid wide\">\n");
    if let Some(x) = a.excluded_peak_ckpi {
        out = format!(
            "<p class=\"singular\">The largest CI over every angle, {}, lies in a structural-singularity band (the arm locked there is \
             singular at every configuration, or next to it): the peak is taken over the other angles.</p>\n{out}",
            esc(num(x))
        );
    }
    out.push_str(&chart_cell("The six sub-indices, each divided by its maximum", &[], chart_html(&subs)));
    // The bias bound is a fraction of CI at every angle; not drawn (a bias smooth in the angle
    // moves neighbouring angles together, and decisions use the noise of differences).
    let bias_note = match a.ckpi_bias_bound.first() {
        Some(b) if b.is_finite() => Some(format!(
            "CI also carries a bias bound of {} % of its value at every angle (not drawn): docs/ESTIMATORS.md, \"The CKPI's bias\".",
            num(100.0 * kinfault::ckpi::ckpi_relative_bias_bound(r.settings.samples))
        )),
        Some(_) => Some("CI carries no bias bound: the closing's W_OF has none (docs/ESTIMATORS.md, \"The CKPI's bias\").".to_string()),
        None => None,
    };
    out.push_str(&chart_cell(&format!("CI against J{}'s lock angle", a.joint), bias_note.as_slice(), chart_html(&ckpi)));
    out.push_str("</div>\n<h3>Entropy weights</h3>\n");
    let rows: Vec<Vec<String>> = (0..6)
        .map(|k| {
            let (_, max) = min_max(a.sub_indices.iter().map(|row| row[k]).filter(|v| v.is_finite()));
            vec![esc(symbol(a, k)), esc(a.names.get(k).copied().unwrap_or("")), esc(num(a.weights[k])), esc(num(max))]
        })
        .collect();
    out.push_str(&table("weights", &["symbol", "sub-index", "weight", "maximum over the sweep"], &rows));
    if let Some(p) = &r.paper {
        let ours: Vec<String> = a.peak_angles.iter().map(|&x| deg(x.to_degrees())).collect();
        let rows = vec![
            vec!["peak CI".into(), esc(num(a.peak_ckpi)), esc(num(p.j4_peak_ckpi))],
            vec!["at".into(), esc(ours.join(" / ")), esc(format!("{} / {}", deg(p.j4_peak_angle_deg[0]), deg(p.j4_peak_angle_deg[1])))],
        ];
        out.push_str("<h3>Ours and the paper's</h3>\n");
        out.push_str(&table("compare paper-compare", &["quantity", "ours", "paper"], &rows));
    }
    out
}

/// How the run estimated W_OF (and W_OP), as the record and the settings table name it.
fn orientation_estimator_description(ik: bool) -> &'static str {
    if ik {
        "its boundary decided by inverse kinematics at the cells' centres"
    } else {
        "the forward samples' closing (--orientation-estimator closing)"
    }
}

fn settings_section(r: &PaperResults) -> String {
    let s = &r.settings;
    let rows = [
        ("model", s.model.clone()),
        ("samples N", s.samples.to_string()),
        ("seed", s.seed.to_string()),
        ("Δq of the volume cases", deg(s.step.to_degrees())),
        ("Δq of the CKPI case, Fig. 9 and Fig. 10", deg(s.ckpi_step.to_degrees())),
        ("tolerance ν", deg(s.tolerance.to_degrees())),
        ("most passes", s.max_iterations.to_string()),
        ("cost transform", name_of(&s.cost_transform)),
        ("fluctuation sub-indices", fluctuation_name(s.fluctuation).into()),
        ("condition-number cap", num(s.condition_cap)),
        ("τ_F (full orientation)", num(s.tau_full)),
        ("τ_P (partial orientation)", num(s.tau_partial)),
        (
            "W_OP's and W_OF's error bars",
            if s.orientation_error_bars {
                "in every sweep"
            } else {
                "in Fig. 10's sweep, which also serves the CKPI case's sweep of that joint; elsewhere W_OF's noise is left out"
            }
            .into(),
        ),
        ("W_OF estimate", orientation_estimator_description(s.orientation_ik).into()),
        ("free-swinging stop", opt(s.free_swing_stop.map(f64::to_degrees), deg)),
        ("quick settings", yes_no(s.quick).to_string()),
        ("threads", s.threads.to_string()),
        ("kinfault version", s.kinfault_version.to_string()),
    ];
    let status = |s: &str| if s == "ok" { esc(s) } else { format!("<span class=\"fail\">{}</span>", esc(s)) };
    let mut timing: Vec<Vec<String>> = r
        .limit_cases
        .iter()
        .map(|c| vec![format!("Fig. {}", c.figure), esc(&c.criterion), status(c.outcome.status), esc(seconds(c.outcome.seconds))])
        .collect();
    timing.push(vec!["Fig. 9".into(), "coping scenario".into(), status(r.coping.status), esc(seconds(r.coping.seconds))]);
    let analysis = r.lock_analysis.ok().map_or_else(|| "lock-angle analysis".to_string(), |a| format!("J{} lock analysis", a.joint));
    timing.push(vec!["Fig. 10".into(), esc(analysis), status(r.lock_analysis.status), esc(seconds(r.lock_analysis.seconds))]);
    let other = format!("the CKPI answers under {}", r.other_definition.fluctuation.name());
    timing.push(vec!["beside".into(), esc(other), String::new(), esc(seconds(r.other_definition.seconds))]);
    if let Some(t) = &r.tolerance {
        timing.push(vec!["map".into(), "failure-tolerance map".into(), status(t.status), esc(seconds(t.seconds))]);
    }
    timing.push(vec!["total".into(), "whole study".into(), String::new(), esc(seconds(r.total_seconds))]);
    format!(
        "<section id=\"settings\"><h2>Settings and timing</h2>\n{}{}<h3>Timing</h3>\n{}</section>\n",
        lead(
            "Every setting the study ran with (all of them are in <code>results.json</code> too), and the wall time of each case. \
              A case marked error could not be solved; its figure says why."
        ),
        kv_table(&rows),
        table("timing", &["figure", "case", "status", "time"], &timing)
    )
}

/// The CKPI-judged answers under the other fluctuation definition: the sentences where they
/// differ, and Fig. 10's CI under both definitions on one chart.
fn other_definition_section(r: &PaperResults) -> String {
    let o = &r.other_definition;
    let (ours, other) = (r.settings.fluctuation, o.fluctuation);
    let mut body = lead(&format!(
        "The CKPI's fluctuation sub-indices can be the paper's absolute spreads or the coefficients of variation (docs/DEFINITIONS.md §8). \
         This study ran under <b>{}</b>; below, what changes under <b>{}</b>: the artificial limits of the CKPI cases, the coping \
         scenario's lock angles and verdicts, and Fig. 10's peak, computed again from the same samples.",
        esc(fluctuation_name(ours)),
        esc(fluctuation_name(other))
    ));
    if o.differences.is_empty() {
        body.push_str("<p>Every one of these answers is the same under both definitions.</p>\n");
    } else {
        let items: String = o.differences.iter().map(|d| format!("<li>{}</li>", esc(d))).collect();
        body.push_str(&format!("<ul class=\"differences\">{items}</ul>\n"));
    }
    if let (Some(a), Some(b)) = (r.lock_analysis.ok(), o.lock_analysis.ok()) {
        let mut chart = Chart::angles((560, 340), "CI", physical_limits(r, a.joint))
            .curve(format!("CI, {} (in force)", ours.name()), degrees(&a.angles), a.ckpi.as_slice(), CURVE)
            .curve(format!("CI, {}", other.name()), degrees(&b.angles), b.ckpi.as_slice(), GRAY)
            .singular(&a.singular_bands);
        chart.legend = true;
        for x in degrees(&b.peak_angles) {
            chart = chart.marker(x, b.peak_ckpi, format!("peak under {}: {}, CI {}", other.name(), deg(x), num(b.peak_ckpi)), PAPER);
        }
        for x in degrees(&a.peak_angles) {
            chart = chart.marker(x, a.peak_ckpi, format!("peak under {}: {}, CI {}", ours.name(), deg(x), num(a.peak_ckpi)), OURS);
        }
        body.push_str("<div class=\"grid wide\">\n");
        body.push_str(&chart_cell(
            &format!("Fig. 10's CI against J{}'s lock angle under both definitions", a.joint),
            &[],
            chart_html(&chart),
        ));
        body.push_str("</div>\n");
    }
    format!(
        "<section id=\"other-definition\"><h2>The other CKPI definition ({})</h2>\n{body}<p class=\"note\">Time: {}.</p></section>\n",
        esc(other.name()),
        seconds(o.seconds)
    )
}

/// Beyond the paper: the failure-tolerance map of the scenario's criterion.
fn tolerance_part(r: &PaperResults) -> String {
    let Some(t) = &r.tolerance else { return String::new() };
    let body = match (t.ok(), &t.error) {
        (Some(m), _) => tolerance_section(m),
        (None, e) => {
            lead("Every single and double failure under the coping strategy, with and without artificial limits.")
                + &error_box(e.as_deref().unwrap_or("the study recorded no error message"))
        }
    };
    format!(
        "<section id=\"tolerance\"><h2>Beyond the paper: failure-tolerance map</h2>{body}<p class=\"note\">Time: {}.</p></section>\n",
        seconds(t.seconds)
    )
}

// ---------------------------------------------------------------------------------------------
// Recommendations

/// The limits case of the task the coping scenario and the map run (its criterion and mode).
fn recommended_case(r: &PaperResults) -> Option<&LimitsCase> {
    let task = r
        .coping
        .ok()
        .map(|c| (c.criterion.clone(), name_of(&c.mode)))
        .or_else(|| r.tolerance.as_ref().and_then(|t| t.ok()).map(|t| (t.criterion.clone(), name_of(&t.mode))))?;
    r.limit_cases.iter().find(|c| c.criterion == task.0 && name_of(&c.mode) == task.1)
}

/// `0.0123 > 0.006 ✓` (HTML), in the criterion's direction.
/// A verdict in words (HTML): the value ± 2 standard errors against the threshold, and
/// whether it lies within noise of it.
fn meets(value: f64, standard_error: f64, threshold: f64, pass: bool, within_noise: bool) -> String {
    let op = if value < threshold {
        "&lt;"
    } else if value > threshold {
        "&gt;"
    } else {
        "="
    };
    let verdict = if pass { "<span class=\"pass\">✓ meets it</span>" } else { "<span class=\"fail\">✗ misses it</span>" };
    let noise = if within_noise { " (within two standard errors of it: another sample may say otherwise)" } else { "" };
    format!("CI {} {op} {} {verdict}{noise}", esc(with_noise(value, standard_error)), esc(num(threshold)))
}

/// A joint's limits as a reader sets them: `[-69°, 66°]`, or `all but (87°, 96°)` for limits
/// that wrap around ([`wraps`]).
fn limit_text(j: &JointLimits) -> String {
    interval_text(j.limits.degrees(), wraps(j))
}

/// `[lo, hi]` (degrees) as [`limit_text`] writes it, `wrapped` or not.
fn interval_text(l: [f64; 2], wrapped: bool) -> String {
    kinfault::limits::LimitText::of(l, false, wrapped).write(deg, false)
}

/// Of the map's double failures that start with `first`, how many survive: (survived, all).
fn seconds_survived(run: &MapRun, first: &FailureOutcome) -> (usize, usize) {
    let pairs =
        run.sequences.iter().filter(|s| s.failures.len() == 2 && s.failures[0].joint == first.joint && s.failures[0].kind == first.kind);
    pairs.fold((0, 0), |(ok, all), s| (ok + s.survives as usize, all + 1))
}

/// What to do if `joint` fails in one way, from what the results hold (HTML); `None` when
/// they do not cover it.
fn if_it_fails(r: &PaperResults, joint: JointNumber, kind: FailureKind) -> Option<String> {
    let mut parts = Vec::new();
    if let Some(map) = r.tolerance.as_ref().and_then(|t| t.ok()) {
        let run = &map.with_limits;
        let single = run.sequences.iter().find(|s| s.failures.len() == 1 && s.failures[0].joint == joint && s.failures[0].kind == kind);
        if let Some(f) = single.map(|s| &s.failures[0]) {
            let angle = esc(deg(f.lock_angle.to_degrees()));
            let mut text = match kind {
                FailureKind::Locked => {
                    format!(
                        "Worst lock inside its limits: {angle}, {}.",
                        meets(f.value, f.standard_error, f.threshold, f.pass, f.within_noise)
                    )
                }
                FailureKind::FreeSwinging => {
                    format!("Lock it at {angle}: {}.", meets(f.value, f.standard_error, f.threshold, f.pass, f.within_noise))
                }
            };
            let left = r.model.dof.saturating_sub(1);
            let limits = if f.artificial_after { "artificial limits solved again" } else { "the others on their physical limits" };
            text.push_str(&format!(" Left: {left} joints, {limits}."));
            let (ok, all) = seconds_survived(run, f);
            if all > 0 {
                text.push_str(&format!(" Then a second failure: {ok} of {all} survive."));
            }
            if !f.pass {
                text.push_str(" The coping strategy cannot keep the task.");
            }
            parts.push(text);
        }
    }
    if let Some(c) = r.coping.ok() {
        for (k, step) in c.events.iter().enumerate() {
            let e = &step.outcome;
            if e.event.joint() != joint || (e.event.kind() == "locked") != (kind == FailureKind::Locked) {
                continue;
            }
            let context = if k == 0 {
                "as the first failure".to_string()
            } else {
                let before: Vec<String> =
                    c.events[..k].iter().map(|s| format!("J{} {}", s.outcome.event.joint(), s.outcome.event.kind())).collect();
                format!("after {}", before.join(", "))
            };
            let what = if kind == FailureKind::Locked { "locked at" } else { "lock it at" };
            let tied = if e.tied.len() > 1 { format!(" (tied: {})", angle_runs_text(&e.tied, &e.angles)) } else { String::new() };
            parts.push(format!(
                "Fig. 9, {}: {what} {}{}, {}. Left: {} joints.",
                esc(context),
                esc(deg(e.lock_angle.to_degrees())),
                esc(tied),
                meets(e.value, e.standard_error, e.threshold, e.pass, e.within_noise),
                step.after.moving_joints
            ));
        }
    }
    if kind == FailureKind::FreeSwinging {
        if let Some(a) = r.lock_analysis.ok().filter(|a| a.joint == joint) {
            let at: Vec<String> = a.peak_angles.iter().map(|x| deg(x.to_degrees())).collect();
            parts.push(format!("Fig. 10: its CI peaks at {} (CI {}).", esc(at.join(", ")), esc(with_noise(a.peak_ckpi, a.peak_ckpi_se))));
        }
    }
    (!parts.is_empty()).then(|| parts.join("<br>"))
}

/// The closing box: the artificial limits to set and, per joint, what to do if it fails.
fn recommendations(r: &PaperResults) -> String {
    let mut out = String::from("<section id=\"recommendations\" class=\"recommend\"><h2>Recommendations</h2>\n");
    let case = recommended_case(r);
    let task = case.map(|c| format!("<code>{}</code>, {} mode (Fig. {})", esc(&c.criterion), esc(name_of(&c.mode)), c.figure));
    out.push_str(&lead(&format!(
        "What the results above support, for the task of the coping scenario and the map{}: set the artificial limits before any failure, \
         and if a joint then fails, lock it as the table says. A locked joint is judged at its worst angle inside its limits (the map) \
         or where it locked (Fig. 9); a free-swinging joint is driven to the angle of highest CI or, among the angles whose CI the \
         samples cannot tell from it (within two standard errors of the difference), the one nearest to where it stopped (the map \
         assumes 0°). Where this run's results do not cover a failure, the cell says so.",
        task.as_deref().map(|t| format!(", {t}")).unwrap_or_default()
    )));
    let limits: Option<&LimitsResult> = case.and_then(|c| c.outcome.ok());
    match (case, limits) {
        (Some(_), Some(res)) => {
            let set: Vec<String> = res.joints.iter().filter(|j| !j.full_range).map(|j| format!("J{} {}", j.joint, limit_text(j))).collect();
            let full: Vec<String> = res.joints.iter().filter(|j| j.full_range).map(|j| format!("J{}", j.joint)).collect();
            let mut text = if set.is_empty() { "No joint needs an artificial limit".to_string() } else { format!("Set the artificial limits {}", set.join(", ")) };
            if !full.is_empty() {
                text.push_str(&format!("; {} keep their full range", full.join(", ")));
            }
            let noisy: Vec<String> = res
                .joints
                .iter()
                .filter(|j| !j.ends_within_noise.is_empty())
                .map(|j| {
                    let bands: Vec<String> = j
                        .ends_within_noise
                        .iter()
                        .map(|b| if b[0] == b[1] { deg(b[0].to_degrees()) } else { interval([b[0].to_degrees(), b[1].to_degrees()]) })
                        .collect();
                    format!("J{} at {}", j.joint, bands.join(" and "))
                })
                .collect();
            if !noisy.is_empty() {
                text.push_str(&format!(
                    ". Within noise (the value there is within two standard errors of the threshold, so another sample could move the end by a step): {}",
                    noisy.join(", ")
                ));
            }
            out.push_str(&format!("<h3>Before a failure</h3>\n<p>{}.</p>\n", esc(text)));
        }
        (Some(c), None) => out.push_str(&format!(
            "<h3>Before a failure</h3>\n<p>The artificial limits of Fig. {} could not be solved, so this run has none to recommend: {}</p>\n",
            c.figure,
            esc(c.outcome.error.as_deref().unwrap_or("no message"))
        )),
        (None, _) => out.push_str("<h3>Before a failure</h3>\n<p>No limits case of this run has the scenario's task, so it has no artificial limits to recommend.</p>\n"),
    }
    let not_covered = if r.tolerance.is_none() {
        "not covered by this run (the failure-tolerance map was not computed: <code>--tolerance-depth 0</code>)"
    } else {
        "not covered by this run's results"
    };
    let rows: Vec<Vec<String>> = r
        .model
        .joints
        .iter()
        .map(|j| {
            let limit = limits.and_then(|res| res.joints.iter().find(|l| l.joint == j.number)).map(|l| {
                if l.full_range {
                    "full range".to_string()
                } else {
                    limit_text(l)
                }
            });
            vec![
                format!("J{}", j.number),
                esc(limit.unwrap_or_else(|| "—".into())),
                if_it_fails(r, j.number, FailureKind::Locked).unwrap_or_else(|| not_covered.into()),
                if_it_fails(r, j.number, FailureKind::FreeSwinging).unwrap_or_else(|| not_covered.into()),
            ]
        })
        .collect();
    out.push_str("<h3>If a joint fails</h3>\n");
    out.push_str(&table("recommend", &["joint", "artificial limit", "if it locks", "if it swings free"], &rows));
    if let Some(map) = r.tolerance.as_ref().and_then(|t| t.ok()) {
        let weak: Vec<String> = map.with_limits.weakest_joints.iter().map(|w| format!("J{} ({})", w.joint, w.failing_sequences)).collect();
        if !weak.is_empty() {
            out.push_str(&format!(
                "<p>Watch most closely the joints whose failure breaks the most sequences of the map (with artificial limits): {}.</p>\n",
                esc(weak.join(", "))
            ));
        }
    }
    out.push_str("</section>\n");
    out
}

/// The whole page: one self-contained HTML document with every figure of the study.
pub fn paper_report(r: &PaperResults) -> String {
    let mut out = head(r);
    out.push_str(&model_section(r));
    out.push_str(&normal_section(r));
    for case in &r.limit_cases {
        out.push_str(&limits_figure(r, case));
    }
    out.push_str(&coping_figure(r));
    out.push_str(&lock_figure(r));
    out.push_str(&other_definition_section(r));
    out.push_str(&tolerance_part(r));
    out.push_str(&recommendations(r));
    out.push_str(&settings_section(r));
    out.push_str("</main></body></html>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinfault::paper::{run, Invocation, Machine, PaperOptions};
    use kinfault::settings::{PreventionSettings, Settings};
    use std::sync::OnceLock;

    /// A tiny study of the paper's arm, run once for every test.
    fn tiny() -> &'static PaperResults {
        static R: OnceLock<PaperResults> = OnceLock::new();
        R.get_or_init(|| {
            let model = kinfault::model::load("ssrms-5m", None).expect("the paper's arm loads");
            let step = 30f64.to_radians();
            let q = PaperOptions::quick();
            let o = PaperOptions {
                settings: Settings { samples: 2000, step, ..q.settings.clone() },
                ckpi_step: step,
                prevention: PreventionSettings { tolerance: step, ..q.prevention },
                ..q
            };
            run(&model, &o).expect("the tiny study runs")
        })
    }

    /// The text of `<section class="figure" id="figN">` up to its end.
    fn sections(page: &str, n: u32) -> Vec<&str> {
        let open = format!("<section class=\"figure\" id=\"fig{n}\">");
        page.match_indices(&open).map(|(i, _)| &page[i..i + page[i..].find("</section>").expect("sections close")]).collect()
    }

    /// Every `<svg>…</svg>` of the page.
    fn svgs(page: &str) -> Vec<&str> {
        page.match_indices("<svg").map(|(i, _)| &page[i..i + page[i..].find("</svg>").expect("svg closes")]).collect()
    }

    /// Only a run of a one-turn joint across ±180° wraps; a joint whose range reaches past 180°
    /// (the Panda's J6, [−1°, 215°]) keeps its interval.
    #[test]
    fn limits_wrap_only_past_the_joints_own_lock_angles() {
        let joint = |range: [f64; 2], limits: [f64; 2]| JointLimits {
            joint: JointNumber(6),
            name: "j".into(),
            limits: kinfault::JointRange::from_degrees(limits[0], limits[1]),
            full_range: false,
            runs: vec![],
            admissible: kinfault::limits::inside(
                kinfault::JointRange::from_degrees(limits[0], limits[1]),
                kinfault::JointRange::from_degrees(range[0], range[1]),
            ),
            threshold: 0.0,
            angles: kinfault::sweep::sweep_angles(kinfault::JointRange::from_degrees(range[0], range[1]), 3f64.to_radians()),
            values: vec![],
            standard_errors: vec![],
            within_noise: vec![],
            ends_within_noise: vec![],
            invariance: Invariance::None,
            singular: vec![],
            singular_bands: vec![],
            singular_note: None,
            resolution_note: None,
            lower_bound_limits: None,
            lower_bound_values: vec![],
            robust_to_unresolved_full_orientation: None,
        };
        assert_eq!(limit_text(&joint([-1.0, 215.0], [12.0, 215.0])), "[12°, 215°]");
        assert_eq!(limit_text(&joint([-1.0, 215.0], [-1.0, 215.0])), "[-1°, 215°]");
        assert_eq!(limit_text(&joint([-180.0, 180.0], [96.0, 447.0])), "all but (87°, 96°)");
        assert_eq!(limit_text(&joint([-180.0, 180.0], [-69.0, 66.0])), "[-69°, 66°]");
    }

    #[test]
    fn numbers_read_well() {
        assert_eq!(num(75.00000000000001), "75");
        assert_eq!(num(-89.99999999999999), "-90");
        assert_eq!(num(5426.412344526386), "5426");
        assert_eq!(num(0.5616828060018076), "0.5617");
        assert_eq!(num(123.46658278705564), "123.5");
        assert_eq!(num(0.006), "0.006");
        assert_eq!(num(8.058315313481749e-5), "8.058e-5");
        assert_eq!(num(1e-4), "1e-4");
        assert_eq!(num(f64::NAN), "n/a");
        assert_eq!(deg(3.0000000000000004), "3°");
        assert_eq!(signed_deg(4.0), "+4°");
        assert_eq!(criterion_axis("volume-ratio:0.4"), "V_P (m³)");
        assert_eq!(criterion_axis("ckpi:0.006"), "CI");
        assert_eq!(interval_text([96.0, 447.0], true), "all but (87°, 96°)");
        assert_eq!(interval_text([-267.0, 90.0], true), "all but (90°, 93°)");
        assert_eq!(interval_text([-69.0, 66.0], false), "[-69°, 66°]");
    }

    #[test]
    fn bands_wrap_into_the_axis() {
        let axis = (-180.0, 180.0);
        assert_eq!(wrap_band([-79.0, 79.0], axis), vec![[-79.0, 79.0]]);
        assert_eq!(wrap_band([96.0, 447.0], axis), vec![[-180.0, 87.0], [96.0, 180.0]]);
        assert_eq!(wrap_band([-180.0, -180.0], axis), vec![[-180.0, -180.0], [180.0, 180.0]]);
        assert_eq!(wrap_band([-180.0, 180.0], axis), vec![[-180.0, 180.0]]);
        assert!(wrap_band([f64::NAN, 1.0], axis).is_empty());
    }

    #[test]
    fn every_figure_has_one_section_with_a_chart_or_an_error() {
        let r = tiny();
        let page = paper_report(r);
        for n in 4..=10 {
            let s = sections(&page, n);
            assert_eq!(s.len(), 1, "Fig. {n} appears once");
            assert!(s[0].contains("<svg") || s[0].contains("class=\"error-box\""), "Fig. {n} has a chart or an error box");
        }
        for case in &r.limit_cases {
            let s = sections(&page, case.figure)[0];
            match case.outcome.ok() {
                Some(res) => assert_eq!(s.matches("<svg").count(), res.joints.len(), "Fig. {}: one chart per joint", case.figure),
                None => assert!(s.contains("error-box")),
            }
        }
        assert!(page.starts_with("<!DOCTYPE html>") && page.ends_with("</html>\n"));
        assert!(page.contains("<style>") && !page.contains("<script"));
    }

    /// Fig. 9's timeline gives each verdict's value with ± 2 standard errors, and says when it
    /// lies within noise of the threshold.
    #[test]
    fn the_coping_timeline_carries_each_verdicts_noise() {
        let mut r = tiny().clone();
        let c = r.coping.result.as_mut().expect("the tiny study's coping");
        let e = &mut c.events[0].outcome;
        assert!(e.standard_error.is_finite() && e.standard_error > 0.0, "{}", e.standard_error);
        let shown = format!("{} ± {}", num(e.value), num(2.0 * e.standard_error));
        e.within_noise = true;
        let fig9 = sections(&paper_report(&r), 9)[0].to_string();
        assert!(fig9.contains("<th>value (± 2 s.e.) vs threshold</th>") && fig9.contains(&shown), "{shown} not in {fig9}");
        assert!(fig9.contains("within two standard errors of the threshold"), "{fig9}");
    }

    /// Fig. 10 gives its peak CI ± 2 standard errors and the angles within noise of it as runs.
    #[test]
    fn fig10_gives_the_peak_with_its_noise_and_its_ties_as_runs() {
        let mut r = tiny().clone();
        let a = r.lock_analysis.result.as_mut().expect("the tiny study's lock analysis");
        assert!(a.peak_ckpi_se.is_finite() && a.angles.len() >= 5, "{} angles", a.angles.len());
        a.peak_within_noise = vec![a.angles[0], a.angles[1], a.angles[2], a.angles[4]];
        let (first, third, fifth) = (deg(a.angles[0].to_degrees()), deg(a.angles[2].to_degrees()), deg(a.angles[4].to_degrees()));
        let peak = format!("{} ± {}", num(a.peak_ckpi), num(2.0 * a.peak_ckpi_se));
        let fig10 = sections(&paper_report(&r), 10)[0].to_string();
        assert!(fig10.contains(&peak), "{peak} not in {fig10}");
        assert!(fig10.contains(&format!("{first}…{third}, {fifth}")), "{fig10}");
    }

    /// The healthy arm's figures carry their standard errors and 95 % intervals (bias bound
    /// included, scaled at the tiny study's small N).
    #[test]
    fn the_healthy_arm_carries_its_error_bars() {
        use kinfault::ckpi::SubIndex;
        let r = tiny();
        let page = paper_report(r);
        let at = page.find("<section id=\"normal\">").unwrap();
        let section = &page[at..at + page[at..].find("</section>").unwrap()];
        assert!(section.contains("<th>standard error</th><th>95 % interval</th>"), "{section}");
        for s in [SubIndex::ReachableVolume, SubIndex::ConditionNumberStd] {
            let [lo, hi] = s.interval_95(&r.normal);
            let row = format!(
                "<td>{}</td><td>{}</td><td>[{}, {}]</td>",
                num(s.value(&r.normal)),
                num(s.standard_error(&r.normal)),
                num(lo),
                num(hi)
            );
            assert!(section.contains(&row), "{row} not in {section}");
        }
        let scale = kinfault::ckpi::bias_bound_scale(r.normal.samples);
        assert!(scale > 1.0 && section.contains(&format!("{} times the default N's at this N", num(scale))), "{section}");
    }

    /// Fig. 10 says whether CI carries a bias bound: none with the closing's W_OF (the tiny
    /// study's), the library's fraction at the study's N with IK's (larger than at the
    /// default N, the tiny study's N being smaller).
    #[test]
    fn fig10_says_whether_ci_carries_a_bias_bound() {
        use kinfault::ckpi::{ckpi_relative_bias_bound, CKPI_RELATIVE_BIAS_BOUND};
        let fig10 = |r: &PaperResults| sections(&paper_report(r), 10)[0].to_string();
        assert!(fig10(tiny()).contains("CI carries no bias bound"));
        let mut ik = tiny().clone();
        let relative = ckpi_relative_bias_bound(ik.settings.samples);
        assert!(relative > CKPI_RELATIVE_BIAS_BOUND, "N = {}", ik.settings.samples);
        let a = ik.lock_analysis.result.as_mut().expect("the tiny study's lock analysis");
        a.ckpi_bias_bound = a.ckpi.iter().map(|c| relative * c).collect();
        assert!(fig10(&ik).contains(&format!("a bias bound of {} % of its value", num(100.0 * relative))));
    }

    #[test]
    fn the_paper_arm_gets_the_comparison_tables() {
        let r = tiny();
        assert!(r.paper.is_some());
        let page = paper_report(r);
        let solved = r.limit_cases.iter().filter(|c| c.outcome.ok().is_some());
        for case in solved {
            let s = sections(&page, case.figure)[0];
            assert!(s.contains("class=\"compare paper-compare\""), "Fig. {} compares with the paper", case.figure);
            assert!(s.contains("<th>paper</th>"));
        }
        if r.coping.ok().is_some() {
            assert!(sections(&page, 9)[0].contains("paper-compare"));
        }
        if r.lock_analysis.ok().is_some() {
            assert!(sections(&page, 10)[0].contains("paper-compare"));
        }
    }

    #[test]
    fn failed_cases_show_their_message() {
        let mut r = tiny().clone();
        fn failed<T>(msg: &str) -> Outcome<T> {
            Outcome { status: "error", error: Some(msg.to_string()), result: None, seconds: 0.5 }
        }
        r.limit_cases[0].outcome = failed("no lock angle meets <volume> & more");
        r.coping = failed("coping went wrong");
        r.lock_analysis = failed("analysis went wrong");
        let page = paper_report(&r);
        let fig = r.limit_cases[0].figure;
        let s = sections(&page, fig)[0];
        assert!(s.contains("error-box") && s.contains("no lock angle meets &lt;volume&gt; &amp; more"));
        assert!(!s.contains("<svg"));
        assert!(sections(&page, 9)[0].contains("coping went wrong"));
        assert!(sections(&page, 10)[0].contains("analysis went wrong"));
        for n in 4..=10 {
            assert_eq!(sections(&page, n).len(), 1);
        }
    }

    #[test]
    fn odd_values_never_reach_the_svg() {
        let mut r = tiny().clone();
        let res = r.limit_cases[1].outcome.result.as_mut().expect("Fig. 5 is solved on the paper's arm");
        let n = res.joints[0].values.len();
        res.joints[0].values = (0..n).map(|k| [f64::NAN, f64::INFINITY, 1.0, f64::NEG_INFINITY][k % 4]).collect();
        res.joints[1].values = vec![f64::NAN; n];
        res.joints[1].threshold = f64::NAN;
        res.joints[2].angles.clear();
        res.joints[2].values.clear();
        res.joints[3].values = vec![0.0; n];
        res.joints[3].threshold = 0.0;
        res.joints[4].limits = kinfault::JointRange { min: f64::NAN, max: f64::INFINITY };
        if let Some(c) = r.coping.result.as_mut() {
            let e = &mut c.events[0].outcome;
            e.values = vec![f64::NAN; e.values.len()];
            e.value = f64::NAN;
            e.worst_without_limits = Some(f64::INFINITY);
        }
        if let Some(a) = r.lock_analysis.result.as_mut() {
            a.sub_indices.iter_mut().for_each(|row| row[0] = f64::NAN);
            a.sub_indices.iter_mut().for_each(|row| row[1] = 0.0);
            a.peak_ckpi = f64::NAN;
        }
        let page = paper_report(&r);
        let all = svgs(&page);
        assert!(all.len() > 10);
        for s in all {
            assert!(!s.contains("NaN") && !s.contains("inf"), "no NaN or infinity in SVG");
        }
        assert!(!paper_report(tiny()).contains("NaN"));
    }

    /// Limits judged on an unresolved W_OF draw the criterion with W_OF at 0 there beside it,
    /// with its key; cases without it have neither.
    #[test]
    fn limits_draw_the_lower_bound_of_an_unresolved_full_orientation_volume() {
        let key = "the same with W_OF at 0 where it is not resolved in K";
        let plain = paper_report(tiny());
        assert!(!plain.contains(key));
        let mut r = tiny().clone();
        let case = r.limit_cases.iter_mut().find(|c| c.figure == 8).expect("Fig. 8");
        let j = &mut case.outcome.result.as_mut().expect("Fig. 8 is solved on the paper's arm").joints[4];
        j.lower_bound_values = j.values.iter().map(|v| 0.5 * v).collect();
        let page = paper_report(&r);
        let fig8 = sections(&page, 8)[0];
        assert!(fig8.contains(key));
        let color = format!("#{:02X}{:02X}{:02X}", LOWER_BOUND.0, LOWER_BOUND.1, LOWER_BOUND.2);
        assert_eq!(svgs(fig8).iter().filter(|s| s.to_uppercase().contains(&color)).count(), 1, "one chart draws it");
        assert!(!sections(&page, 4)[0].contains(key));
    }

    /// A resolution note has its own class, not the singular notes'.
    #[test]
    fn resolution_notes_have_their_own_class() {
        let mut r = tiny().clone();
        let case = r.limit_cases.iter_mut().find(|c| c.figure == 8).expect("Fig. 8");
        case.outcome.result.as_mut().expect("solved").joints[4].resolution_note = Some("W_OF is not resolved".into());
        let fig8 = sections(&paper_report(&r), 8)[0].to_string();
        assert!(fig8.contains("<span class=\"unresolved\">W_OF is not resolved</span>"));
    }

    /// The other definition's section names it, lists each difference the study found (or
    /// says there are none) and charts Fig. 10 under both.
    #[test]
    fn the_other_definition_is_shown_beside() {
        let page = paper_report(tiny());
        let other = &tiny().other_definition;
        let part = section(&page, "other-definition");
        assert!(part.contains(&format!("The other CKPI definition ({})", other.fluctuation.name())));
        for d in &other.differences {
            assert!(part.contains(&format!("<li>{}</li>", esc(d))), "{d}");
        }
        assert_eq!(part.contains("the same under both definitions"), other.differences.is_empty());
        assert_eq!(svgs(part).len(), 1);
        assert!(page.contains("href=\"#other-definition\""));
    }

    #[test]
    fn a_chart_of_nothing_still_draws() {
        let empty: [f64; 0] = [];
        let c = Chart::angles((300, 200), "y", None).curve("", &empty, &empty[..], CURVE);
        assert!(svg(&c).starts_with("<svg"));
        let c = Chart::angles((300, 200), "y", Some([f64::NAN, f64::NAN])).threshold(f64::NAN).marker(f64::NAN, 1.0, "x", OURS);
        assert!(svg(&c).starts_with("<svg"));
    }

    /// The text of `<section … id="ID" …>` up to its end.
    fn section<'a>(page: &'a str, id: &str) -> &'a str {
        let i = page.find(&format!("id=\"{id}\"")).unwrap_or_else(|| panic!("section {id} exists"));
        let i = page[..i].rfind("<section").expect("an id inside a section tag");
        &page[i..i + page[i..].find("</section>").expect("sections close")]
    }

    #[test]
    fn the_header_records_the_run() {
        let mut r = tiny().clone();
        r.settings.seed = 4242;
        let page = paper_report(&r);
        let run = section(&page, "run");
        assert!(run.contains("<dd>4242</dd>") && run.contains(&format!("<dd>{}</dd>", r.settings.samples)), "seed and N");
        assert!(run.contains("not recorded"), "the library alone records no command line");
        let estimate =
            |r: &PaperResults| section(&paper_report(r), "run").contains(orientation_estimator_description(r.settings.orientation_ik));
        r.settings.orientation_ik = true;
        assert!(estimate(&r) && run.contains(orientation_estimator_description(false)), "the W_OF estimate is named");
        r.settings.orientation_ik = false;
        r.settings.invocation = Some(Invocation {
            command_line: "kinfault paper --seed 4242 --out '/tmp/a b'".into(),
            version: "0.1.0 (abc123def456)".into(),
            started_utc: "2025-01-31T12:34:56Z".into(),
            machine: Machine {
                cpu: Some("Test CPU @ 3 GHz".into()),
                cores: Some(2),
                hardware_threads: Some(4),
                os: "Linux 6.8".into(),
                arch: "x86_64".into(),
            },
        });
        let page = paper_report(&r);
        let run = section(&page, "run");
        for want in [
            "kinfault paper --seed 4242 --out '/tmp/a b'",
            "0.1.0 (abc123def456)",
            "2025-01-31T12:34:56Z",
            "Test CPU @ 3 GHz",
            "2 cores, 4 hardware threads",
            "Linux 6.8 (x86_64)",
        ] {
            assert!(run.contains(&esc(want)), "the header shows {want}");
        }
        assert!(run.contains("<dd>4242</dd>") && !run.contains("not recorded"));
        assert!(page.find("id=\"run\"") < page.find("id=\"model\""), "the record opens the page");
    }

    #[test]
    fn every_section_says_what_it_shows() {
        let page = paper_report(tiny());
        let sections: Vec<&str> =
            page.match_indices("<section").map(|(i, _)| &page[i..i + page[i..].find("</section>").expect("sections close")]).collect();
        assert!(sections.len() >= 12, "run, model, normal arm, Figs. 4–10, map, recommendations, settings");
        for s in sections.iter().filter(|s| !s.contains("id=\"run\"")) {
            let lead = s.find("<p class=\"lead\">").unwrap_or_else(|| panic!("no prose in {}", &s[..s.len().min(80)]));
            let text = &s[lead..lead + s[lead..].find("</p>").expect("the lead closes")];
            let sentences = text.matches(". ").count() + 1;
            assert!((2..=6).contains(&sentences), "two or three sentences, got {sentences}: {text}");
        }
    }

    #[test]
    fn ci_and_mci_are_defined_where_ci_first_appears() {
        let r = tiny();
        let page = paper_report(r);
        assert_eq!(page.matches("class=\"def\"").count(), 1);
        let fig8 = sections(&page, 8)[0];
        assert!(fig8.contains("<b>CI, the CKPI</b>") && fig8.contains("eqs. 16–20") && fig8.contains("<b>m·CI, the normalised CKPI</b>"));
        let m = 360.0 / r.settings.ckpi_step.to_degrees();
        assert!(fig8.contains(&format!("Here m = {}", num(m))), "m of this run's sweeps");
        let first_ci = page.find("CI").expect("CI appears");
        assert!(first_ci > page.find("id=\"normal\"").unwrap(), "CI is not used before the figures");
    }

    #[test]
    fn linear_axes_start_at_zero() {
        let xs = [-90.0, 0.0, 90.0];
        let c = Chart::angles((300, 200), "V_P (m³)", None).curve("", &xs[..], &[1000.0, 1500.0, 1200.0][..], CURVE).threshold(1400.0);
        assert!(!c.wants_log());
        let (lo, hi) = c.y_bounds(false);
        assert_eq!(lo, 0.0);
        assert!(hi > 1500.0);
        let c = Chart::angles((300, 200), "y", None).curve("", &xs[..], &[-1.0, 2.0, 3.0][..], CURVE);
        assert!(c.y_bounds(false).0 < -1.0, "negative values are not cut");
        let c = Chart::angles((300, 200), "y", None).curve("", &xs[..], &[-3.0, -2.0, -1.0][..], CURVE);
        assert_eq!(c.y_bounds(false).1, 0.0);
        // Every volume chart of the page is linear, so it starts at zero.
        let page = paper_report(tiny());
        for n in 4..=7 {
            assert!(!sections(&page, n)[0].contains("(log scale)"), "Fig. {n}");
        }
        assert!(
            is_volume("volume:1500")
                && is_volume("volume-ratio:0.4")
                && is_volume("full-orientation-volume:300")
                && !is_volume("ckpi:0.006")
        );
    }

    /// Fig. 5 made unsolvable: its section keeps the error and still draws every joint, with
    /// the best lock of the joint that has no admissible angle and the threshold.
    #[test]
    fn an_unsolved_case_still_draws_its_curves() {
        let mut r = tiny().clone();
        let case = &mut r.limit_cases[1];
        let res = case.outcome.result.take().expect("Fig. 5 is solved on the paper's arm");
        let j3 = &res.joints[2];
        let (k, best) = j3.values.iter().copied().enumerate().fold((0, f64::NEG_INFINITY), |b, (k, v)| if v > b.1 { (k, v) } else { b });
        let threshold = best * 1.25;
        case.outcome.status = "error";
        case.outcome.error = Some("joint 3 (shoulder pitch): no lock angle meets volume:1500".into());
        case.unsolved = Some(kinfault::limits::UnsolvedLimits {
            method: res.method,
            pass: 1,
            joints: res.joints.clone(),
            unreachable: vec![kinfault::limits::BestLock { joint: j3.joint, angle: j3.angles[k], value: best, threshold }],
            history: Vec::new(),
        });
        let page = paper_report(&r);
        let s = sections(&page, 5)[0];
        assert!(s.contains("error-box") && s.contains("no lock angle meets volume:1500"));
        assert_eq!(s.matches("<svg").count(), res.joints.len(), "every joint is drawn");
        assert!(s.contains("J3 ") && s.contains("no admissible lock angle"));
        assert!(s.contains(&esc(format!(
            "best: {} at {} against the threshold {}",
            num(best),
            deg(j3.angles[k].to_degrees()),
            num(threshold)
        ))));
        assert!(s.contains("20.0 % short"), "1 − 1/1.25");
        assert!(s.contains(&format!("threshold {}", num(res.joints[0].threshold))), "the threshold is in the key");
        // A case the tiny study could not solve itself is drawn the same way.
        for case in tiny().limit_cases.iter().filter(|c| c.unsolved.is_some()) {
            let u = case.unsolved.as_ref().unwrap();
            assert_eq!(sections(&paper_report(tiny()), case.figure)[0].matches("<svg").count(), u.joints.len());
        }
    }

    #[test]
    fn map_cells_have_three_digits_and_red_cells_name_the_failure_that_broke_them() {
        use crate::tolerance::fmt;
        assert_eq!(fmt(0.0123456), "0.0123");
        assert_eq!(fmt(0.00412345), "0.00412");
        assert_eq!(fmt(0.0099996), "0.01");
        assert_eq!(fmt(1523.4), "1520");
        assert_eq!(fmt(0.006), "0.006");
        assert_eq!(fmt(1.23456e-5), "1.23e-5");
        assert_eq!(fmt(-0.00004), "-4e-5");
        assert_eq!(fmt(f64::NAN), "—");
        assert!(MAP_STYLE.contains("white-space:nowrap"));

        let mut map = tiny().tolerance.as_ref().and_then(|t| t.ok()).expect("the tiny study has a map").clone();
        assert_eq!(map.depth, 2);
        // A sequence whose first failure broke it and whose second passed with a high value.
        let sq = map.with_limits.sequences.iter_mut().find(|s| s.failures.len() == 2).expect("pairs");
        let joint = sq.failures[0].joint;
        sq.failures[0].value = 0.000123;
        sq.failures[0].pass = false;
        sq.failures[1].value = 0.0987;
        sq.failures[1].pass = true;
        sq.survives = false;
        let html = crate::tolerance::tolerance_section(&map);
        let cells: Vec<&str> =
            html.match_indices("<td class=\"fail\"").map(|(i, _)| &html[i..i + html[i..].find("</td>").unwrap()]).collect();
        assert!(!cells.is_empty());
        let ours = cells.iter().find(|c| c.contains("1.23e-4")).expect("the broken sequence's cell shows the breaking value");
        let text = &ours[ours.find('>').unwrap() + 1..];
        assert!(text.starts_with(&format!("<b>J{joint}</b> ")) && text.contains("&lt; 0.006") && !text.contains("0.0987"), "{text}");
        // In the real map every red cell shows a value below the threshold, never above it.
        let page = paper_report(tiny());
        let map_html = section(&page, "tolerance");
        for c in map_html.match_indices("<td class=\"fail\"").map(|(i, _)| &map_html[i..i + map_html[i..].find("</td>").unwrap()]) {
            assert!(c.contains("&lt;"), "a red cell shows a value below the threshold: {c}");
        }
        // The weakest joints: every joint, failing or not.
        let weakest = &map_html[map_html.find("class=\"map weakest\"").unwrap()..];
        let weakest = &weakest[..weakest.find("</table>").unwrap()];
        assert_eq!(weakest.matches("<tr><th>J").count(), tiny().model.dof);
    }

    #[test]
    fn the_recommendations_cover_every_joint() {
        let r = tiny();
        let page = paper_report(r);
        let rec = section(&page, "recommendations");
        assert!(page.find("id=\"recommendations\"") > page.find("id=\"tolerance\""), "it closes the study");
        for j in &r.model.joints {
            let row = format!("<tr><td>J{}</td>", j.number);
            assert_eq!(rec.matches(&row).count(), 1, "J{} has one row", j.number);
        }
        let fig8 = r.limit_cases.iter().find(|c| c.figure == 8).and_then(|c| c.outcome.ok()).expect("Fig. 8 is solved");
        for j in fig8.joints.iter().filter(|j| !j.full_range) {
            assert!(rec.contains(&esc(format!("J{} {}", j.joint, limit_text(j)))), "J{}'s limit is recommended", j.joint);
        }
        assert!(!rec.contains("not covered"), "the map covers every single failure");
        // The J6 free-swinging lock of Fig. 9 is the answer for J6 after J2.
        let c = r.coping.ok().expect("the scenario runs");
        let j6 = &c.events[1].outcome;
        assert!(rec.contains(&format!("after J2 locked: lock it at {}", esc(deg(j6.lock_angle.to_degrees())))));
        // Without the map, only what the scenario and Fig. 10 cover is said; the rest says so.
        let mut r = r.clone();
        r.tolerance = None;
        let page = paper_report(&r);
        let rec = section(&page, "recommendations");
        let row = |n: usize| {
            let i = rec.find(&format!("<tr><td>J{n}</td>")).unwrap();
            &rec[i..i + rec[i..].find("</tr>").unwrap()]
        };
        assert_eq!(row(1).matches("not covered").count(), 2);
        assert_eq!(row(2).matches("not covered").count(), 1, "J2's lock is the scenario's first event");
        assert_eq!(row(4).matches("not covered").count(), 1, "J4 swinging free is Fig. 10's peak");
        assert!(row(4).contains("Fig. 10"));
        let a = r.lock_analysis.ok().unwrap();
        assert!(row(4).contains(&esc(with_noise(a.peak_ckpi, a.peak_ckpi_se))), "{}", row(4));
        // An end of a recommended limit within noise is said beside the limits.
        let mut r = r.clone();
        let case = r.limit_cases.iter_mut().find(|c| c.figure == 8).and_then(|c| c.outcome.result.as_mut()).unwrap();
        let j = case.joints.iter_mut().find(|j| !j.full_range).unwrap();
        j.ends_within_noise = vec![[j.limits.min, j.limits.min]];
        let (joint, at) = (j.joint, deg(j.limits.min.to_degrees()));
        let rec = section(&paper_report(&r), "recommendations").to_string();
        assert!(rec.contains("Within noise") && rec.contains(&esc(format!("J{joint} at {at}"))), "{rec}");
        // Each verdict gives its value ± 2 standard errors and says when it is within noise.
        let said = |r: &PaperResults| {
            section(&paper_report(r), "recommendations")
                .matches("within two standard errors of it: another sample may say otherwise")
                .count()
        };
        let mut r = tiny().clone();
        let before = said(&r);
        let map = r.tolerance.as_mut().and_then(|t| t.result.as_mut()).expect("the tiny study's map");
        let single = map.with_limits.sequences.iter_mut().filter(|s| s.failures.len() == 1);
        let f = &mut single.flat_map(|s| s.failures.iter_mut()).find(|f| !f.within_noise).expect("a verdict outside noise");
        assert!(f.standard_error.is_finite());
        f.within_noise = true;
        let shown = esc(with_noise(f.value, f.standard_error));
        let rec = section(&paper_report(&r), "recommendations").to_string();
        assert!(rec.contains(&format!("CI {shown} ")), "{shown} not in {rec}");
        assert_eq!(said(&r), before + 1, "{rec}");
    }

    /// Writes the page of a `--quick` study for a person to look at:
    /// `cargo test --release -p kinfault-report --lib html -- --ignored`.
    #[test]
    #[ignore]
    fn write_quick_report_for_review() {
        let model = kinfault::model::load("ssrms-5m", None).expect("the paper's arm loads");
        let r = run(&model, &PaperOptions::quick()).expect("the quick study runs");
        let path = std::env::var("KINFAULT_REPORT").unwrap_or_else(|_| "/tmp/report-test.html".into());
        std::fs::write(&path, paper_report(&r)).expect("the page is written");
        std::fs::write(format!("{path}.tiny.html"), paper_report(tiny())).expect("the page is written");
    }
}
