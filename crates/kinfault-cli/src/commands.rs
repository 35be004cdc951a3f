//! One function per subcommand.

use crate::args::{
    parse_degrees, parse_limits, parse_lock, Cli, Command, CopeArgs, FkArgs, FreeswingArgs, IkArgs, IndicesArgs, LimitsArgs, ModelAction,
    ModelArgs, OrientationEstimator, PaperArgs, SampleArgs, SweepArgs, ThresholdArgs, ToleranceArgs, WorkspaceArgs,
};
use crate::output::{announce, note, num, outln, print_json, Progress};
use kinfault::ckpi::{Fluctuation, SubIndex, ALL_SUB_INDICES, CKPI_SUB_INDICES};
use kinfault::control;
use kinfault::criterion::{Criterion, Measure};
use kinfault::document::{Document, FreeswingReport, IkRequest, SweepReport, WorkspaceReport};
use kinfault::error::{Error, Result};
use kinfault::estimate;
use kinfault::indices::{local_indices, scale_linear_rows, LocalIndices};
use kinfault::kinematics::{forward_kinematics, jacobian};
use kinfault::limits::{artificial_limits, JointLimits, LimitsResult};
use kinfault::model::{self, rpy_degrees, JointRange, Model, ModelSummary};
use kinfault::paper::{self, PaperRequest};
use kinfault::planning::{derive_ckpi_threshold, survival_text, tolerance_map, FailureKind, ThresholdResult, ToleranceMap};
use kinfault::settings::{Method, Mode, PreventionSettings, SamplingOptions, Settings, Task};
use kinfault::strategy::{cope, CopingReport, Scenario, StateSummary};
use kinfault::sweep::Invariance;
use kinfault::units::SCHEMA_VERSION;
use kinfault_report::OutputDir;
use serde::Serialize;
use std::io::BufRead;
use std::time::Instant;

pub fn run(cli: Cli) -> Result<()> {
    crate::output::set_quiet(cli.quiet);
    match cli.command {
        Command::Paper(a) => paper_cmd(&a),
        Command::Model { action: ModelAction::Show { model, json } } => model_show(&model, json),
        Command::Fk(a) => fk(&a),
        Command::Ik(a) => ik_cmd(&a),
        Command::Indices(a) => indices(&a),
        Command::Workspace(a) => workspace(&a),
        Command::Sweep(a) => sweep_cmd(&a),
        Command::Limits(a) => limits_cmd(&a),
        Command::Freeswing(a) => freeswing_cmd(&a),
        Command::Cope(a) => cope_cmd(&a),
        Command::Threshold(a) => threshold_cmd(&a),
        Command::Tolerance(a) => tolerance_cmd(&a),
        Command::Completions { shell } => {
            // Generated into memory: `generate` panics on a failed write, a full disk included.
            let mut script = Vec::new();
            clap_complete::generate(shell, &mut <Cli as clap::CommandFactory>::command(), "kinfault", &mut script);
            write_stdout(&script)
        }
        Command::Man => {
            let mut page = Vec::new();
            clap_mangen::Man::new(<Cli as clap::CommandFactory>::command()).render(&mut page).map_err(crate::output::stdout_error)?;
            write_stdout(&page)
        }
    }
}

/// The library names a setting by its field; the user typed a flag.
pub fn for_the_command_line(e: Error) -> Error {
    let Error::Invalid { context, field, value, reason } = e else { return e };
    let flag = match (context.as_str(), field.as_str()) {
        ("settings", "tau_partial/tau_full") => "--tau-partial/--tau-full".to_string(),
        ("settings" | "prevention", f) => format!("--{}", f.replace('_', "-")),
        ("task" | "criterion", _) => "--criterion".into(),
        ("tolerance map", "depth") => "--depth".into(),
        ("model", "tip") => "--tip".into(),
        ("free-swinging", "stop") => "--stop".into(),
        ("output folder", _) => "--out".into(),
        ("threshold", _) => "--require".into(),
        ("mode", _) => "--mode".into(),
        // The pose's six values are one flag's: its field names which.
        ("ik", "x" | "y" | "z" | "roll" | "pitch" | "yaw") => return Error::Invalid { context: "--pose".into(), field, value, reason },
        ("ik", f) => format!("--{f}"),
        ("method", _) => "--method".into(),
        _ => return Error::Invalid { context, field, value, reason },
    };
    Error::Invalid { context: flag, field: "value".into(), value, reason }
}

/// Prints the `--json` document of `result` (the library builds it, as for the Python package).
fn print_document<T: Serialize>(command: &'static str, m: &Model, s: Option<&Settings>, started: Instant, result: T) -> Result<()> {
    print_json(&Document::new(command, m, s, started.elapsed().as_secs_f64(), result))
}

/// Maps the sampling flags, Δq and the CKPI definition (`--cost-transform`, `--fluctuation`)
/// onto the library's settings.
fn settings(s: &SampleArgs, step_deg: f64, ckpi: (&str, &str), progress: control::Progress) -> Result<Settings> {
    let options = SamplingOptions {
        samples: s.samples,
        seed: s.seed,
        length: s.length,
        condition_cap: s.condition_cap,
        tau_full: s.tau_full,
        tau_partial: s.tau_partial,
        max_memory_gb: s.max_memory,
        orientation_error_bars: s.orientation_error_bars,
        orientation_ik: s.orientation_ik(),
    };
    fluctuation_flag(ckpi.1)?;
    options.settings(step_deg.to_radians(), ckpi, progress)
}

/// `--fluctuation`'s value checked, so that a bad one is reported as the flag's.
fn fluctuation_flag(value: &str) -> Result<()> {
    Fluctuation::parse(value)
        .map(|_| ())
        .map_err(|_| Error::invalid("--fluctuation", "value", format!("`{value}`"), "expected spread or cv"))
}

/// The CKPI definition in force, as every output that shows a CKPI names it.
fn ckpi_label(s: &Settings) -> String {
    format!("CKPI fluctuation {}, cost transform {}", s.fluctuation.name(), s.transform.name())
}

/// How W_OF, on which the CKPI's recommendations lean, is estimated in a run, and what that
/// means for them (docs/ESTIMATORS.md, "Orientation workspaces"); `cost`: IK's time against
/// the closing's, as measured for the command (docs/PERFORMANCE.md).
fn full_orientation_label(ik: bool, cost: &str) -> String {
    if ik {
        format!("W_OF decided by inverse kinematics at the cells' centres ({cost} the time of --orientation-estimator closing, the forward samples' estimate)")
    } else {
        format!(
            "W_OF estimated from the forward samples (the closing): on a locked arm it can lie well above the volume reached in every \
             orientation (docs/ESTIMATORS.md); --orientation-estimator ik decides it by inverse kinematics ({cost} the time)"
        )
    }
}

/// What W_OF by IK costs a sweep against the closing (docs/PERFORMANCE.md): `ssrms-5m`,
/// N = 200,000, Δq = 15°, 24 angles in 0.7 s by the closing, 18–62 s by IK (J4 the cheapest,
/// J5 the dearest); at Δq = 3°, J4's 51 s against 3.8 s.
const SWEEP_IK_COST: &str = "10 to 90 times";

/// Writes `bytes` to stdout, a failed write an error.
fn write_stdout(bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(bytes).and_then(|_| out.flush()).map_err(crate::output::stdout_error)
}

/// The joints whose limits do not hold with W_OF at its lower bound, 0, where it is not
/// resolved in K, and their limits then: `None` when every limit holds.
fn lower_bound_limits(m: &Model, joints: &[JointLimits]) -> Option<String> {
    let shaky: Vec<String> = joints
        .iter()
        .filter(|j| j.robust_to_unresolved_full_orientation == Some(false))
        .map(|j| {
            let physical = physical_deg(m, j.joint);
            let lower =
                j.lower_bound_limits.map_or("no admissible angle".into(), |l| show_range(l.degrees(), physical, l.degrees() == physical));
            format!("J{} {lower}", j.joint)
        })
        .collect();
    (!shaky.is_empty()).then(|| {
        format!("rest on W_OF not resolved in K (docs/DEFINITIONS.md §11): with W_OF at 0 there the limits would be {}", shaky.join(", "))
    })
}

/// Joint `joint`'s physical range, degrees (one turn about 0 for a joint the model lacks).
fn physical_deg(m: &Model, joint: kinfault::JointNumber) -> [f64; 2] {
    m.joint(joint).map_or([-180.0, 180.0], |p| p.limits.degrees())
}

/// `j`'s limits as [`show_range`] prints them.
fn shown_limits(m: &Model, j: &JointLimits) -> String {
    show_range(j.limits.degrees(), physical_deg(m, j.joint), j.full_range)
}

/// Angles for text output: rounded to 1e-9°, so a grid angle prints as it was meant.
fn deg(r: f64) -> f64 {
    (r.to_degrees() * 1e9).round() / 1e9
}

fn sweep_cmd(a: &SweepArgs) -> Result<()> {
    let m = load_model(&a.model)?;
    let ranges = joint_ranges(&m, &a.limits)?;
    let bar = Progress::new(&format!("sweep of J{}", a.joint), !a.json);
    let step = a.analysis.step_deg(&Criterion::CKPI);
    let s = settings(&a.sampling, step, a.analysis.ckpi(), bar.sink())?;
    let i = m.check_moving(a.joint, "--joint")?;
    announce(estimate::sweep(&m, i, &s, &Criterion::CKPI), a.json);
    let started = Instant::now();
    let report = SweepReport::evaluate(&m, &ranges, a.joint, &s);
    bar.finish()?;
    let report = report?;
    let (sw, c) = (&report.sweep, &report.ckpi);
    if sw.invariance != Invariance::None {
        note(format!("J{} is invariant ({}): evaluated once for all {} angles", a.joint, sw.invariance.describe(), sw.angles.len()));
    }
    if a.json {
        return print_document("sweep", &m, Some(&s), started, &report);
    }
    if a.csv {
        // Each figure, then its jackknife standard error (empty where it has none), then its
        // bias bound.
        let mut head: Vec<String> = vec!["angle_deg".into()];
        head.extend(ALL_SUB_INDICES.iter().map(|s| s.field().to_string()));
        head.extend(ALL_SUB_INDICES.iter().map(|s| format!("{}_se", s.field())));
        head.extend(ALL_SUB_INDICES.iter().map(|s| format!("{}_bias_bound", s.field())));
        head.extend(
            [
                "ckpi",
                "ckpi_normalized",
                "ckpi_se",
                "ckpi_normalized_se",
                "singular",
                "full_orientation_resolved",
                "ckpi_lower_bound",
                "ckpi_bias_bound",
            ]
            .map(String::from),
        );
        outln!("{}", head.join(","))?;
        let text = |v: f64| if v.is_finite() { v.to_string() } else { String::new() };
        let m = sw.results.len() as f64;
        for (j, r) in sw.results.iter().enumerate() {
            let mut row = vec![deg(sw.angles[j]).to_string()];
            row.extend(ALL_SUB_INDICES.iter().map(|s| s.value(r).to_string()));
            row.extend(ALL_SUB_INDICES.iter().map(|s| text(s.standard_error(r))));
            row.extend(r.bias_bound.iter().map(|&b| text(b)));
            let se = c.standard_error.get(j).copied().unwrap_or(f64::NAN);
            row.extend([c.ci[j].to_string(), c.normalized[j].to_string(), text(se), text(m * se)]);
            row.push(u8::from(sw.singularities.is_marked(j)).to_string());
            // Empty where IK did not decide W_OF.
            row.push(r.full_orientation_resolution.map_or(String::new(), |q| u8::from(q.resolved).to_string()));
            // Empty where W_OF is resolved at every angle.
            row.push(report.ckpi_at_full_orientation_lower_bound.as_ref().map_or(String::new(), |l| l.ci[j].to_string()));
            row.push(text(c.bias_bound[j]));
            outln!("{}", row.join(","))?;
        }
        return Ok(());
    }
    outln!("sweep of J{} on {} (step {}°, N = {}, seed {}, {})", a.joint, m.name(), num(step), s.samples, s.seed, ckpi_label(&s))?;
    outln!(
        "{:>8} {:>11} {:>11} {:>11} {:>9} {:>9} {:>9} {:>9} {:>10} {:>8} {:>8}",
        "angle",
        "W_P",
        "W_OP",
        "W_OF",
        "s̄_G",
        "ŝ_G",
        "k̄_G",
        "k̂_G",
        "CI",
        "m·CI",
        "± s.e."
    )?;
    let m_angles = sw.results.len() as f64;
    for (j, r) in sw.results.iter().enumerate() {
        outln!(
            "{:>8} {:>11} {:>11} {:>11} {:>9} {:>9} {:>9} {:>9} {:>10.6} {:>8.4} {:>8.4}{}",
            num(deg(sw.angles[j])),
            num(r.reachable_volume_m3),
            num(r.partial_orientation_volume_m3),
            num(r.full_orientation_volume_m3),
            num(r.min_singular_value_mean),
            num(r.min_singular_value_std),
            num(r.condition_number_mean),
            num(r.condition_number_std),
            c.ci[j],
            c.normalized[j],
            m_angles * c.standard_error.get(j).copied().unwrap_or(f64::NAN),
            [
                (sw.singularities.is_marked(j), "  singular"),
                (r.full_orientation_resolution.is_some_and(|q| !q.resolved), "  W_OF unresolved")
            ]
            .iter()
            .filter(|m| m.0)
            .map(|m| m.1)
            .collect::<String>()
        )?;
    }
    if !c.standard_error.is_empty() {
        let left_out = if c.error_leaves_out.is_empty() {
            String::new()
        } else {
            format!("; the noise of {} left out (--orientation-error-bars adds it)", c.error_leaves_out.join(", "))
        };
        let t = kinfault::workspace::jackknife::T_95;
        let interval = if c.bias_bound.iter().any(|b| b.is_nan()) {
            format!("±{t} s.e., with no bias bound (the closing's W_OF has none)")
        } else {
            format!("±({t} s.e. + a bias bound of {} % of the value)", num(100.0 * kinfault::ckpi::ckpi_relative_bias_bound(s.samples)))
        };
        outln!(
            "± s.e.: jackknife standard error of m·CI over {} sample blocks{left_out}; a 95 % interval is {interval} (docs/ESTIMATORS.md, \"Bias\")",
            kinfault::workspace::jackknife::BLOCKS,
        )?;
    }
    outln!("every figure's standard error and bias bound at every angle: --csv (<figure>_se, <figure>_bias_bound) or --json")?;
    if let Some(d) = sw.singularities.describe() {
        outln!("J{}: {d} (rows marked `singular`; docs/DEFINITIONS.md §18)", a.joint)?;
    }
    let of_position = CKPI_SUB_INDICES.iter().position(|&s| s == SubIndex::FullOrientationVolume);
    if let Some(d) = sw.describe_unresolved(of_position.map(|k| c.weights[k])) {
        outln!("{d} (rows marked `W_OF unresolved`)")?;
    }
    if let Some(l) = &report.ckpi_at_full_orientation_lower_bound {
        // Where each CKPI peaks, outside the structural-singularity bands as Fig. 10's peak.
        let closed = sw.singularities.closed(&sw.angles);
        let peak = |ci: &[f64]| kinfault::singular::peak_outside(&closed, ci).unwrap_or(0);
        let (a, b) = (peak(&c.ci), peak(&l.ci));
        outln!(
            "with W_OF at 0 at those angles the CKPI peaks at {}° (CI {:.6}; W_OF weighs {:.3}), as estimated at {}° (CI {:.6}); CSV column ckpi_lower_bound",
            num(deg(sw.angles[b])),
            l.ci[b],
            of_position.map_or(0.0, |k| l.weights[k]),
            num(deg(sw.angles[a])),
            c.ci[a]
        )?;
    }
    let completions: Vec<_> = sw.results.iter().filter_map(|r| r.orientation_completion).collect();
    if !completions.is_empty() {
        let (solves, seconds) = completions.iter().fold((0, 0.0), |(n, t), c| (n + c.solves, t + c.seconds));
        outln!(
            "W_OF: the boundary decided by IK at {} angles, {solves} solves ({seconds:.1} s summed over the angles); W_OP is the closing's, the CKPI does not use it (`workspace` decides it too)",
            completions.len()
        )?;
    } else if sw.results.iter().any(|r| r.degenerate.is_none()) {
        outln!("{}", full_orientation_label(false, SWEEP_IK_COST))?;
    }
    outln!(
        "weights: {}",
        CKPI_SUB_INDICES.iter().zip(c.weights).map(|(s, w)| format!("{} {:.4}", s.symbol(), w)).collect::<Vec<_>>().join(", ")
    )?;
    Ok(())
}

fn limits_cmd(a: &LimitsArgs) -> Result<()> {
    let m = load_model(&a.model)?;
    let task = Task::new(Criterion::parse(&a.task.criterion)?, Mode::parse(&a.task.mode)?);
    let prevention =
        PreventionSettings { method: Method::parse(&a.method)?, tolerance: a.tolerance.to_radians(), max_iterations: a.max_iterations };
    let bar = Progress::new("limits", !a.json);
    let s = settings(&a.sampling, a.analysis.step_deg(&task.criterion), a.analysis.ckpi(), bar.sink())?;
    announce(estimate::limits(&m, &task, &prevention, &s), a.json);
    let started = Instant::now();
    let r = artificial_limits(&m, &task, &prevention, &s);
    bar.finish()?;
    let r: LimitsResult = r?;
    if a.json {
        return print_document("limits", &m, Some(&s), started, &r);
    }
    outln!(
        "artificial limits of {} for {} ({} mode, {} method, {} pass(es){}), N = {}, Δq = {}°",
        m.name(),
        task.criterion,
        task.mode,
        r.method.name(),
        r.iterations,
        match r.converged {
            Some(true) => ", converged",
            Some(false) => ", not converged",
            None => "",
        },
        s.samples,
        num(s.step.to_degrees())
    )?;
    if task.criterion.measure == Measure::Ckpi {
        outln!("  {}", ckpi_label(&s))?;
    }
    if task.criterion.uses_full_orientation() && !s.eval.orientation_ik {
        outln!("  {}", full_orientation_label(false, SWEEP_IK_COST))?;
    }
    for j in &r.joints {
        // A run across ±180° reads as the angles it leaves out, never past the physical range.
        let physical = m.joint(j.joint).map_or(TURN, |p| p.limits.degrees());
        let runs: Vec<String> = j.runs.iter().map(|x| show_range([x[0].to_degrees(), x[1].to_degrees()], physical, false)).collect();
        let limits = match shown_limits(&m, j) {
            r if r == "full" => "full range".to_string(),
            r => r,
        };
        outln!(
            "  J{} {:<16} {:<22}  admissible runs: {}",
            j.joint,
            j.name,
            limits,
            if runs.is_empty() { "-".into() } else { runs.join(" ") }
        )?;
        if !j.ends_within_noise.is_empty() {
            let bands: Vec<String> = j
                .ends_within_noise
                .iter()
                .map(|b| if b[0] == b[1] { format!("{}°", num(deg(b[0]))) } else { format!("{}°–{}°", num(deg(b[0])), num(deg(b[1]))) })
                .collect();
            outln!("    within noise (value within two standard errors of the threshold): {}", bands.join(", "))?;
        }
        if let Some(n) = &j.singular_note {
            outln!("    singular: {n}")?;
        }
        if let Some(n) = &j.resolution_note {
            outln!("    {n}")?;
        }
    }
    for j in r.joints.iter().filter(|j| j.invariance != Invariance::None) {
        note(format!("J{} is structurally invariant ({}): its sweep was evaluated at one angle", j.joint, j.invariance.describe()));
    }
    outln!("took {:.1} s", started.elapsed().as_secs_f64())?;
    Ok(())
}

fn freeswing_cmd(a: &FreeswingArgs) -> Result<()> {
    let m = load_model(&a.model)?;
    let criterion = Criterion::parse(&a.criterion)?;
    let i = m.check_moving(a.joint, "--joint")?;
    let bar = Progress::new(&format!("free-swinging J{}", a.joint), !a.json);
    let s = Settings {
        tie_tolerance: a.tie_tolerance,
        ..settings(&a.sampling, a.analysis.step_deg(&criterion), a.analysis.ckpi(), bar.sink())?
    };
    s.validate()?;
    announce(estimate::sweep(&m, i, &s, &criterion), a.json);
    let started = Instant::now();
    let report = FreeswingReport::treat(&m, a.joint, a.stop.to_radians(), &criterion, &s);
    bar.finish()?;
    let report = report?;
    if a.json {
        return print_document("freeswing", &m, Some(&s), started, &report);
    }
    let r = &report.treatment;
    outln!(
        "J{} free-swinging, stopped at {}°: lock at {}° ({} = {}{})",
        a.joint,
        num(a.stop),
        num(deg(r.lock_angle)),
        criterion,
        with_noise(r.value, r.standard_error),
        if criterion.measure == Measure::Ckpi { format!("; {}", ckpi_label(&s)) } else { String::new() }
    )?;
    outln!(
        "  tied angles{}: {}",
        if r.ties_within_noise { " (within two standard errors of their difference from the best)" } else { "" },
        angle_runs_text(&r.tied, &r.angles)
    )?;
    if let Some(x) = &r.excluded_optimum {
        outln!("  not {}° ({} = {}): {}", num(deg(x.lock_angle)), criterion, num(x.value), x.reason)?;
    }
    if r.singular_everywhere {
        outln!("  J{}: {}", a.joint, r.sweep.singularities.describe().unwrap_or_default())?;
    }
    if let Some(d) = r.describe_unresolved() {
        outln!("  {d}")?;
    }
    if criterion.uses_full_orientation() && !s.eval.orientation_ik {
        outln!("  {}", full_orientation_label(false, SWEEP_IK_COST))?;
    }
    if let (Some(t), Some(pass), Some(within_noise)) = (report.threshold, report.pass, report.within_noise) {
        outln!("  threshold {}: {}", num(t), verdict(pass, within_noise))?;
    }
    Ok(())
}

fn cope_cmd(a: &CopeArgs) -> Result<()> {
    let m = model::load(&a.model, a.tip.as_deref())?;
    let path = std::path::Path::new(&a.scenario);
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    let sc = Scenario::from_toml(&text, path, &m)?;
    let bar = Progress::new("cope", !a.json);
    let s = settings(&a.sampling, sc.step.to_degrees(), (&a.cost_transform, &a.fluctuation), bar.sink())?;
    announce(estimate::cope(&m, &sc, &s), a.json);
    let started = Instant::now();
    let r = cope(&m, &sc, &s);
    bar.finish()?;
    let r: CopingReport = r?;
    if a.json {
        return print_document("cope", &m, Some(&s), started, &r);
    }
    let show_limits = |s: &StateSummary| {
        s.limits
            .iter()
            .map(|l| {
                let physical = physical_deg(&m, l.joint);
                format!("J{} {}", l.joint, show_range(l.limits.degrees(), physical, l.limits.degrees() == physical))
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let kind = |s: &StateSummary| if s.artificial_limits { "artificial" } else { "physical" };
    outln!("coping with {} events on {} for {} ({} mode; {})", r.events.len(), m.name(), sc.task.criterion, sc.task.mode, ckpi_label(&s))?;
    outln!("start: D_f = {}, {} limits: {}", r.initial.moving_joints, kind(&r.initial), show_limits(&r.initial))?;
    if let Some(n) = &r.initial.note {
        outln!("  warning: the artificial limits could not be solved; the arm runs on its physical limits: {n}")?;
    }
    for step in &r.events {
        let o = &step.outcome;
        let what = match o.event.kind() {
            "locked" => format!("J{} locked at {}°", o.event.joint(), num(deg(o.event.angle()))),
            _ => format!(
                "J{} free-swinging (stopped at {}°), locked at {}°",
                o.event.joint(),
                num(deg(o.event.angle())),
                num(deg(o.lock_angle))
            ),
        };
        outln!(
            "{what}: value {} vs threshold {} -> {}",
            with_noise(o.value, o.standard_error),
            num(o.threshold),
            verdict(o.pass, o.within_noise)
        )?;
        if let (Some(wi), Some(wa)) = (o.worst_within_limits, o.worst_without_limits) {
            outln!("  worst case inside the limits in force {}; without artificial limits {}", num(wi), num(wa))?;
        }
        for w in &o.warnings {
            outln!("  warning: {w}")?;
        }
        outln!("  now D_f = {}, {} limits: {}", step.after.moving_joints, kind(&step.after), show_limits(&step.after))?;
    }
    Ok(())
}

/// Sweep angles `members` of `angles` (radians) as runs in degrees: "-48°…30°, 36°…42°".
fn angle_runs_text(members: &[f64], angles: &[f64]) -> String {
    kinfault::sweep::angle_runs_text(members, angles, |d| format!("{}°", num(d)))
}

/// A verdict's value and its noise, "0.006244 ± 4.1e-5 (2 s.e.)" (the value alone without a
/// standard error).
fn with_noise(value: f64, standard_error: f64) -> String {
    if standard_error.is_finite() {
        format!("{} ± {} (2 s.e.)", num(value), num(2.0 * standard_error))
    } else {
        num(value)
    }
}

/// "pass" or "FAIL", and whether the value lies within two standard errors of the threshold.
fn verdict(pass: bool, within_noise: bool) -> String {
    let v = if pass { "pass" } else { "FAIL" };
    if within_noise {
        format!("{v} (within noise of the threshold)")
    } else {
        v.to_string()
    }
}

/// Checks `--length`: a characteristic length must be a positive number of metres.
fn check_length(length: Option<f64>) -> Result<()> {
    match length {
        Some(l) if !(l.is_finite() && l > 0.0) => Err(Error::invalid("--length", "L", l, "must be a positive length in metres")),
        _ => Ok(()),
    }
}

/// The ranges of the moving joints: physical limits overridden by `--limits`.
pub fn joint_ranges(m: &Model, specs: &[String]) -> Result<Vec<JointRange>> {
    let mut ranges = m.physical_limits();
    for spec in specs {
        let (j, min, max) = parse_limits(spec)?;
        if !m.set_range(&mut ranges, j, min.to_radians(), max.to_radians(), &format!("--limits {spec}"))? {
            let phys = m.joint(j).map_or([-180.0, 180.0], |p| p.limits.degrees());
            eprintln!("warning: --limits {spec}: outside joint {j}'s physical limits {phys:?}");
        }
    }
    Ok(ranges)
}

fn workspace(args: &WorkspaceArgs) -> Result<()> {
    let m = load_model(&args.model)?;
    let ranges = joint_ranges(&m, &args.limits)?;
    let progress = Progress::new("workspace: every index", !args.json);
    let s = settings(&args.sampling, kinfault::settings::DEFAULT_STEP_DEG, ("reciprocal", "spread"), progress.sink().phase("workspace"))?;
    announce(estimate::workspace(&m, &s), args.json);
    let started = Instant::now();
    let report = WorkspaceReport::evaluate(&m, &ranges, &s);
    progress.finish()?;
    if args.json {
        return print_document("workspace", &m, Some(&s), started, &report);
    }
    let (r, conv, elapsed) = (&report.workspace, &report.convergence, report.evaluation_seconds);
    let (v_change, of_change) = (report.reachable_volume_relative_change, report.full_orientation_volume_relative_change);
    outln!(
        "model {} ({} moving joints), N = {}, seed {}, {} grid",
        m.name(),
        m.dof(),
        r.samples,
        args.sampling.seed,
        if r.axisymmetric { "axisymmetric (r, h)" } else { "3-D" }
    )?;
    let names = [
        "reachable volume W_P",
        "partial orientation volume W_OP",
        "full orientation volume W_OF",
        "global min singular value s̄_G",
        "min singular value fluctuation ŝ_G",
        "global condition number k̄_G",
        "condition number fluctuation k̂_G",
        "global dexterity",
        "global manipulability",
    ];
    outln!("  {:<38} {:>14}   {:>10}   {:<28}", "", "estimate", "std. error", "95 % interval (with bias bound)")?;
    for (name, sub) in names.iter().zip(ALL_SUB_INDICES) {
        let unit = if sub.needs() == (true, false) { "" } else { "m³" };
        let se = sub.standard_error(r);
        let [lo, hi] = sub.interval_95(r);
        let (se, interval) = if se.is_finite() { (num(se), format!("[{}, {}]", num(lo), num(hi))) } else { ("—".into(), "—".into()) };
        outln!("  {:<38} {:>14} ± {:>10}   {:<28} {}", name, num(sub.value(r)), se, interval, unit)?;
    }
    for (name, v) in
        [("joint-space mean s", r.joint_space.min_singular_value_mean), ("joint-space mean k", r.joint_space.condition_number_mean)]
    {
        outln!("  {:<38} {:>14}", name, num(v))?;
    }
    let scale = kinfault::ckpi::bias_bound_scale(r.samples);
    let scaled = if scale > 1.0 { format!(", {} times the default N's at this N", num(scale)) } else { String::new() };
    outln!(
        "  (standard errors: jackknife over {} sample blocks; a 95 % interval is ±{} of them, widened by each figure's bias bound, measured against closed forms and longer runs{scaled}: docs/ESTIMATORS.md)",
        kinfault::workspace::jackknife::BLOCKS,
        kinfault::workspace::jackknife::T_95
    )?;
    outln!("  k clamped at {} for {:.3} % of samples", num(s.eval.condition_cap), 100.0 * r.condition_clamped_fraction)?;
    if let Some(why) = &r.degenerate {
        outln!("  degenerate: {why}; W_P = W_OP = W_OF = 0")?;
    }
    outln!(
        "  volume grid: cell {} m, {} occupied cells ({:.1} % boundary); orientation: cell {} m judged by a window of {} m, {} bins",
        num(r.cell_size_m),
        r.occupied_cells,
        100.0 * r.boundary_cell_fraction,
        num(r.orientation_cell_size_m),
        num(r.orientation_window_m),
        r.orientation_bins
    )?;
    if let Some(c) = &r.orientation_completion {
        outln!(
            "  W_OP's and W_OF's boundaries decided by IK: {} cells for W_OP, {} of them in it, and {} for W_OF, {} of them full; {} (cell, orientation) pairs, {} reached; {} solves in {:.3} s; the closing alone: W_OP = {} m³, W_OF = {} m³",
            c.partial_cells,
            c.partial_cells_in,
            c.cells,
            c.cells_full,
            c.pairs,
            c.reached,
            c.solves,
            c.seconds,
            num(c.closing_partial_m3),
            num(c.closing_m3)
        )?;
    }
    if let Some(q) = &r.full_orientation_resolution {
        outln!("  {}", q.describe())?;
    }
    outln!("  convergence (N: W_P, W_OP, W_OF, s̄_G, k̄_G):")?;
    for c in conv {
        outln!(
            "    {:>9}: {:>12} {:>12} {:>12} {:>10} {:>10}",
            c.samples,
            num(c.reachable_volume_m3),
            num(c.partial_orientation_volume_m3),
            num(c.full_orientation_volume_m3),
            num(c.min_singular_value_mean),
            num(c.condition_number_mean)
        )?;
    }
    outln!("  W_P changed {:.2} % and W_OF {:.2} % from N/2 to N; evaluation took {:.3} s", 100.0 * v_change, 100.0 * of_change, elapsed)?;
    Ok(())
}

/// Loads the model and applies `--lock`.
pub fn load_model(args: &ModelArgs) -> Result<Model> {
    let mut m = model::load(&args.model, args.tip.as_deref())?;
    for spec in &args.locks {
        let (j, deg) = parse_lock(spec)?;
        let range = m.joints()[m.check_moving(j, &format!("--lock {spec}"))?].limits;
        if !range.contains(deg.to_radians()) {
            eprintln!("warning: --lock {spec}: {deg}° lies outside joint {j}'s limits {:?}", range.degrees());
        }
        m = m.locked_at(j, deg.to_radians()).map_err(|e| e.in_context(format!("--lock {spec}")))?;
    }
    Ok(m)
}

/// Parses joint values for the moving joints of `m`.
fn joint_values(m: &Model, text: &str, what: &str) -> Result<Vec<f64>> {
    let q = parse_degrees(text, what)?;
    if q.len() != m.dof() {
        return Err(Error::invalid(what, "joint values", q.len(), format!("the model `{}` has {} moving joints", m.name(), m.dof())));
    }
    Ok(q.iter().map(|d| d.to_radians()).collect())
}

/// The model's geometry and reach, as `model show --json` prints it.
#[derive(Serialize)]
struct ModelDocument {
    #[serde(flatten)]
    model: ModelSummary,
    reach_m: f64,
    link_length_sum_m: f64,
}

fn model_show(args: &ModelArgs, as_json: bool) -> Result<()> {
    let m = load_model(args)?;
    let reach = kinfault::workspace::sampled_reach(&m, 20_000, 0);
    if as_json {
        let doc = ModelDocument { model: ModelSummary::of(&m), reach_m: reach, link_length_sum_m: m.link_length_sum() };
        return print_document("model show", &m, None, Instant::now(), &doc);
    }
    outln!("model {}  ({} moving joints)", m.name(), m.dof())?;
    outln!("{:>3}  {:<16} {:>22}  {:>24}  {:>24}  {:>18}", "J", "name", "axis", "origin xyz (m)", "origin rpy (deg)", "limits (deg)")?;
    for j in m.joints() {
        let t = j.origin.translation.vector;
        let rpy = rpy_degrees(&j.origin);
        outln!(
            "{:>3}  {:<16} {:>22}  {:>24}  {:>24}  {:>18}",
            j.number,
            j.name,
            format!("[{}, {}, {}]", num(j.axis.x), num(j.axis.y), num(j.axis.z)),
            format!("[{}, {}, {}]", num(t.x), num(t.y), num(t.z)),
            format!("[{}, {}, {}]", num(rpy[0]), num(rpy[1]), num(rpy[2])),
            format!("[{}, {}]", num(j.limits.degrees()[0]), num(j.limits.degrees()[1]))
        )?;
    }
    for l in m.locked() {
        outln!("  J{} ({}) locked at {}°", l.number, l.name, num(l.angle.to_degrees()))?;
    }
    let t = m.tool().translation.vector;
    let rpy = rpy_degrees(m.tool());
    outln!("tool: xyz [{}, {}, {}] m, rpy [{}, {}, {}] deg", num(t.x), num(t.y), num(t.z), num(rpy[0]), num(rpy[1]), num(rpy[2]))?;
    outln!("reach: {} m (largest of 20,000 random configurations; link-length sum {} m)", num(reach), num(m.link_length_sum()))?;
    Ok(())
}
/// One configuration's pose (and local indices), as `fk --json` and `indices --json` print it.
#[derive(Serialize)]
struct PoseRecord<'a> {
    schema_version: u32,
    position_m: [f64; 3],
    rotation: Vec<[f64; 3]>,
    rpy_deg: [f64; 3],
    #[serde(flatten)]
    indices: Option<&'a LocalIndices>,
}

fn fk(args: &FkArgs) -> Result<()> {
    let m = load_model(&args.model)?;
    let q = joint_values(&m, &args.q, "--q")?;
    let pose = forward_kinematics(&m, &q);
    let p = pose.translation.vector;
    let r = pose.rotation.to_rotation_matrix();
    let rows: Vec<[f64; 3]> = (0..3).map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]).collect();
    if args.json {
        return print_json(&PoseRecord {
            schema_version: SCHEMA_VERSION,
            position_m: [p.x, p.y, p.z],
            rotation: rows,
            rpy_deg: rpy_degrees(&pose),
            indices: None,
        });
    }
    outln!("position (m): [{}, {}, {}]", num(p.x), num(p.y), num(p.z))?;
    outln!("rotation:")?;
    for row in &rows {
        outln!("  [{:>10.6}, {:>10.6}, {:>10.6}]", row[0], row[1], row[2])?;
    }
    let rpy = rpy_degrees(&pose);
    outln!("rpy (deg, fixed axes x-y-z): [{}, {}, {}]", num(rpy[0]), num(rpy[1]), num(rpy[2]))?;
    Ok(())
}

/// `kinfault ik`: the flags mapped onto the library's request, which validates and solves it.
fn ik_cmd(args: &IkArgs) -> Result<()> {
    let started = Instant::now();
    let m = load_model(&args.model)?;
    let v = parse_degrees(&args.pose, "--pose")?;
    if v.len() != 6 {
        return Err(Error::invalid("--pose", "values", v.len(), "expected 6: x,y,z (m),roll,pitch,yaw (degrees)"));
    }
    let q0 = args.q0.as_deref().map(|text| joint_values(&m, text, "--q0")).transpose()?;
    let request = IkRequest {
        position: [v[0], v[1], v[2]],
        rpy: [v[3].to_radians(), v[4].to_radians(), v[5].to_radians()],
        q0,
        position_only: args.position_only,
        starts: args.starts,
        seed: args.seed,
        distinct: args.distinct.to_radians(),
    };
    let r = request.solve(&m)?;
    if args.json {
        return print_document("ik", &m, None, started, &r);
    }
    let joined = |q: &[f64]| q.iter().map(|&x| num(x)).collect::<Vec<_>>().join(", ");
    let what = if args.position_only { "position" } else { "pose" };
    if r.success {
        outln!("{what} reached: {} distinct solution(s) from {} starts ({} converged)", r.solutions.len(), r.starts, r.converged)?;
    } else {
        outln!("{what} not reached from {} starts: the closest attempt stopped ({:?})", r.starts, r.stop)?;
    }
    outln!("residual: position {} m, orientation {}°", num(r.position_error_m), num(r.orientation_error_deg))?;
    if r.success {
        for (k, s) in r.solutions.iter().enumerate() {
            outln!("solution {} (deg): [{}]", k + 1, joined(&s.q_deg))?;
        }
    } else {
        outln!("closest (deg): [{}]", joined(&r.best_q_deg))?;
    }
    Ok(())
}

fn indices(args: &IndicesArgs) -> Result<()> {
    let m = load_model(&args.model)?;
    check_length(args.length)?;
    let one = |q: &[f64]| -> Result<()> {
        let pose = forward_kinematics(&m, q);
        let mut jac = jacobian(&m, q);
        if let Some(l) = args.length {
            scale_linear_rows(&mut jac, l);
        }
        let ix = local_indices(&jac);
        let p = pose.translation.vector;
        let r = pose.rotation.to_rotation_matrix();
        if args.json {
            let rotation = (0..3).map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]).collect();
            print_json(&PoseRecord {
                schema_version: SCHEMA_VERSION,
                position_m: [p.x, p.y, p.z],
                rotation,
                rpy_deg: rpy_degrees(&pose),
                indices: Some(&ix),
            })
        } else {
            let sv: Vec<String> = ix.singular_values.iter().map(|v| num(*v)).collect();
            outln!(
                "p=[{}, {}, {}] s={} k={} D={} w={} sv=[{}]",
                num(p.x),
                num(p.y),
                num(p.z),
                num(ix.min_singular_value),
                ix.condition_number.map_or("inf".to_string(), num),
                num(ix.dexterity),
                num(ix.manipulability),
                sv.join(", ")
            )?;
            Ok(())
        }
    };
    match &args.q {
        Some(text) => one(&joint_values(&m, text, "--q")?),
        None => {
            for (i, line) in std::io::stdin().lock().lines().enumerate() {
                let line = line.map_err(|e| Error::invalid("stdin", "line", i + 1, e.to_string()))?;
                if line.trim().is_empty() || line.trim_start().starts_with('#') {
                    continue;
                }
                one(&joint_values(&m, &line, &format!("stdin line {}", i + 1))?)?;
            }
            Ok(())
        }
    }
}

fn paper_cmd(a: &PaperArgs) -> Result<()> {
    let started = std::time::SystemTime::now();
    let request = PaperRequest {
        study: a.study.clone(),
        model: a.model.clone(),
        tip: a.tip.clone(),
        quick: a.quick,
        samples: a.samples,
        seed: a.seed,
        step: a.step.map(f64::to_radians),
        ckpi_step: a.ckpi_step.map(f64::to_radians),
        tolerance_depth: a.tolerance_depth,
        cost_transform: a.cost_transform.clone(),
        fluctuation: a.fluctuation.clone(),
        max_memory_gb: a.max_memory,
        orientation_error_bars: a.orientation_error_bars.then_some(true),
        orientation_ik: OrientationEstimator::asked(a.orientation_estimator, a.orientation_ik),
    };
    if let Some(f) = &a.fluctuation {
        fluctuation_flag(f)?;
    }
    let (m, mut o) = request.resolve()?;
    // Checked (and locked) before the computation, not after it.
    let out = OutputDir::prepare(std::path::Path::new(&a.out))?;
    let dir = out.path().to_path_buf();
    o.settings.cancel = crate::signals::cancel_token();
    // The summary's lines as each result is known; with --json, only the document at the end.
    let show = !a.json;
    let summary = show.then(|| PaperSummary::new(&m));
    if show {
        outln!(
            "{} on {}: N = {}, Δq = {}° (CKPI {}°), seed {}, {} threads",
            if o.quick { "paper --quick" } else { "paper" },
            m.name(),
            o.settings.samples,
            num(o.settings.step.to_degrees()),
            num(o.ckpi_step.to_degrees()),
            o.settings.seed,
            crate::output::threads()
        )?;
        if let Some(f) = &o.study_file {
            outln!("study: {f}")?;
        }
        outln!("{}", ckpi_label(&o.settings))?;
        // Measured (docs/PERFORMANCE.md): 970 s against 160–172 s, at --quick 191 s against 11 s.
        outln!("{}", full_orientation_label(o.settings.eval.orientation_ik, if o.quick { "about 18 times" } else { "about 6 times" }))?;
    }
    let bar = Progress::with_results("paper", show, o.phases(), summary.map(|s| move |p: &Progress, r: &dyn std::any::Any| s.line(p, r)));
    o.settings.progress = bar.sink();
    announce(estimate::paper(&m, &o), a.json);
    let r = paper::run(&m, &o);
    bar.finish()?;
    let mut r = r?;
    r.settings.invocation = Some(crate::provenance::invocation(started));
    let written = kinfault_report::write_paper(&r, out)?;
    if a.json {
        return print_json(&r);
    }
    outln!(
        "total {:.1} s; wrote {} files to {} (open {})",
        r.total_seconds,
        written.len(),
        dir.display(),
        dir.join("report.html").display()
    )?;
    Ok(())
}

/// The lines of `paper`'s summary, printed as the library reports each result.
struct PaperSummary {
    /// Width of a joint's column.
    width: usize,
    joints: Vec<String>,
    /// The arm, whose physical ranges tell a wrapped limit from a wide one.
    model: Model,
    /// Whether the header of the limits table is out.
    header: std::sync::atomic::AtomicBool,
}

impl PaperSummary {
    fn new(m: &Model) -> PaperSummary {
        // The columns are set before any result is known: as wide as the paper's widest cell
        // (when the arm is the paper's) and at least 15 characters (`[-164.5, -14.5]`); a
        // wider cell of ours overflows its column but keeps a space before it.
        let paper = (paper::FIRST_LIMITS_FIGURE..).map_while(paper::paper_limits).flatten();
        let widest = paper.map(|l| show_range(l, TURN, l == TURN).chars().count()).max().unwrap_or(0);
        PaperSummary {
            width: 2 + widest.max(15),
            joints: m.joints().iter().map(|j| format!("J{}", j.number)).collect(),
            model: m.clone(),
            header: Default::default(),
        }
    }

    fn cells(&self, cells: impl Iterator<Item = String>) -> String {
        cells.map(|c| format!(" {c:>w$}", w = self.width - 1)).collect()
    }

    /// The line (or lines) of one result of `paper::run`.
    fn line(&self, p: &Progress, r: &dyn std::any::Any) {
        if let Some(c) = r.downcast_ref::<paper::LimitsCase>() {
            if !self.header.swap(true, std::sync::atomic::Ordering::Relaxed) {
                p.println(&format!("{:<34} {:<10}{}", "case", "time (s)", self.cells(self.joints.iter().cloned())));
            }
            let label = format!("Fig. {} {} {}", c.figure, c.criterion, c.mode);
            match c.outcome.ok() {
                Some(res) => {
                    let cells = self.cells(res.joints.iter().map(|j| shown_limits(&self.model, j)));
                    p.println(&format!("{label:<34} {:<10.1}{cells}", c.outcome.seconds));
                    if let Some(l) = &c.paper_limits_deg {
                        let cells = self.cells(l.iter().map(|&l| show_range(l, TURN, l == TURN)));
                        p.println(&format!("{:<34} {:<10}{cells}", "  paper", ""));
                    }
                    if let Some(t) = lower_bound_limits(&self.model, &res.joints) {
                        p.println(&format!("  {t}"));
                    }
                }
                None => p.println(&format!("{label:<34} {:<10.1} error: {}", c.outcome.seconds, c.outcome.error.as_deref().unwrap_or(""))),
            }
        } else if let Some(o) = r.downcast_ref::<paper::Outcome<CopingReport>>() {
            match (o.ok(), &o.error) {
                (Some(c), _) => {
                    for e in c.events.iter().map(|e| &e.outcome) {
                        let extra = match e.worst_without_limits {
                            Some(w) => format!(" (without artificial limits: {})", num(w)),
                            None => String::new(),
                        };
                        let (joint, at, lock) = (e.event.joint(), num(deg(e.event.angle())), num(deg(e.lock_angle)));
                        let what = if e.event.kind() == "locked" {
                            format!("J{joint} locks at {lock}° (its worst angle inside the limits in force)")
                        } else {
                            format!("J{joint} swings free (stopped at {at}°), locked at {lock}°")
                        };
                        p.println(&format!(
                            "coping: {what}: CKPI {} vs {} -> {}{extra}",
                            with_noise(e.value, e.standard_error),
                            num(e.threshold),
                            verdict(e.pass, e.within_noise)
                        ));
                    }
                }
                (None, err) => p.println(&format!("coping: error: {}", err.as_deref().unwrap_or(""))),
            }
        } else if let Some(o) = r.downcast_ref::<paper::Outcome<paper::LockAnalysis>>() {
            match (o.ok(), &o.error) {
                (Some(l), _) => {
                    let angles = |a: &[f64]| a.iter().map(|a| num(deg(*a))).collect::<Vec<_>>().join("°, ");
                    let tied = if l.peak_within_noise.len() > l.peak_angles.len() {
                        format!("; within noise of it: {}", angle_runs_text(&l.peak_within_noise, &l.angles))
                    } else {
                        String::new()
                    };
                    p.println(&format!(
                        "J{} analysis: CKPI peaks at {} with J{} at {}°{tied}",
                        l.joint,
                        with_noise(l.peak_ckpi, l.peak_ckpi_se),
                        l.joint,
                        angles(&l.peak_angles)
                    ))
                }
                (None, err) => p.println(&format!("lock-angle analysis: error: {}", err.as_deref().unwrap_or(""))),
            }
        } else if let Some(o) = r.downcast_ref::<paper::OtherDefinition>() {
            let name = o.fluctuation.name();
            if o.differences.is_empty() {
                p.println(&format!(
                    "under the other CKPI definition ({name}): the same limits, lock angles, verdicts and Fig. 10 peak ({:.1} s)",
                    o.seconds
                ));
            } else {
                p.println(&format!("under the other CKPI definition ({name}), {:.1} s:", o.seconds));
                for d in &o.differences {
                    p.println(&format!("  {d}"));
                }
            }
        } else if let Some(v) = r.downcast_ref::<paper::VolumeScaling>() {
            p.println(&format!(
                "note: absolute volume thresholds are read as the same fraction of the healthy W_P as on {}: multiplied by {} = {} m³ / {} m³ (a study file sets them)",
                v.reference_model,
                num(v.factor),
                num(v.volume_m3),
                num(v.reference_volume_m3)
            ));
        } else if let Some(o) = r.downcast_ref::<paper::Outcome<ToleranceMap>>() {
            let run = |r: &kinfault::planning::MapRun| {
                let double =
                    r.double_survival.zip(r.double_survival_range).map(|(d, range)| format!(", double {}", survival_text(d, range)));
                format!("single {}{}", survival_text(r.single_survival, r.single_survival_range), double.unwrap_or_default())
            };
            match (o.ok(), &o.error) {
                (Some(t), _) => p.println(&format!(
                    "failure-tolerance map (depth {}, {:.1} s): survived with artificial limits {}; without {}",
                    t.depth,
                    o.seconds,
                    run(&t.with_limits),
                    run(&t.without_limits)
                )),
                (None, err) => p.println(&format!("failure-tolerance map: error: {}", err.as_deref().unwrap_or(""))),
            }
        }
    }
}

/// One full turn, degrees: the physical range of the paper's joints.
const TURN: [f64; 2] = [-180.0, 180.0];

/// A range a person can read: `full`, `±79`, `[-36, 42]`, or, for limits that reach past the
/// joint's physical range `physical` (a run of angles of a one-turn joint that wraps around),
/// the angles they leave out: `all but (87, 93)`. Degrees, rounded to the grid's 1e-9°.
fn show_range(l: [f64; 2], physical: [f64; 2], full: bool) -> String {
    let l = l.map(|a| (a * 1e9).round() / 1e9);
    let wraps = l[1] - l[0] < 360.0 - 1e-9 && (l[1] > physical[1] + 1e-9 || l[0] < physical[0] - 1e-9);
    kinfault::limits::LimitText::of(l, full, wraps).write(num, true)
}

fn threshold_cmd(a: &ThresholdArgs) -> Result<()> {
    let m = load_model(&a.model)?;
    // A requirement is parsed as a criterion is, and its errors named by its own flag.
    let as_requirement = |e| match e {
        Error::Invalid { context, field, value, reason } if context == "criterion" => {
            Error::Invalid { context: "threshold".into(), field, value, reason }
        }
        e => e,
    };
    let reqs: Vec<Criterion> = a.requirements.iter().map(|r| Criterion::parse(r).map_err(as_requirement)).collect::<Result<_>>()?;
    let bar = Progress::new("threshold", !a.json);
    let s = settings(&a.sampling, a.analysis.step_deg(&Criterion::CKPI), a.analysis.ckpi(), bar.sink())?;
    announce(estimate::threshold(&m, &s), a.json);
    let started = Instant::now();
    let r = derive_ckpi_threshold(&m, &reqs, &s);
    bar.finish()?;
    let r: ThresholdResult = r?;
    if a.json {
        return print_document("threshold", &m, Some(&s), started, &r);
    }
    outln!(
        "CKPI threshold implied by {} on {} (Δq = {}°, N = {}, {})",
        r.requirements.join(" and "),
        m.name(),
        num(s.step.to_degrees()),
        s.samples,
        ckpi_label(&s)
    )?;
    let left_out = if r.ckpi_error_leaves_out.is_empty() {
        String::new()
    } else {
        format!(", the noise of {} left out (--orientation-error-bars adds it)", r.ckpi_error_leaves_out.join(", "))
    };
    outln!(
        "  --criterion ckpi:{}   (± {} at 2 standard errors{left_out}; normalised m·CI_j ≥ {}; ckpi:X reads as m·CI_j ≥ 120·X, the paper's CI_j ≥ X at its m = 120)",
        num(r.ckpi_threshold),
        num(2.0 * r.ckpi_threshold_standard_error),
        num(r.normalized_threshold)
    )?;
    outln!(
        "  attained with J{} locked at {}° ({} of {} locked-failure conditions meet every requirement; {} verdicts within noise of a requirement)",
        r.attained_at.joint,
        num(deg(r.attained_at.angle)),
        r.qualified,
        r.conditions,
        r.within_noise
    )?;
    if r.full_orientation_unresolved > 0 {
        let then = match &r.lower_bound_attained_at {
            Some(c) if c.joint == r.attained_at.joint && c.angle == r.attained_at.angle => {
                format!("ckpi:{}, attained at the same condition", num(c.ckpi))
            }
            Some(c) => format!("ckpi:{}, attained with J{} locked at {}°", num(c.ckpi), c.joint, num(deg(c.angle))),
            None => "no condition meets every requirement".to_string(),
        };
        outln!(
            "  W_OF is not resolved in K at {} condition{} (left out; docs/ESTIMATORS.md, \"Resolution in K\"); with W_OF at 0 there, its lower bound, which reweighs those sweeps' CKPI: {then}",
            r.full_orientation_unresolved,
            if r.full_orientation_unresolved == 1 { "" } else { "s" }
        )?;
    }
    let there = r.requirements.iter().zip(&r.thresholds).zip(r.attained_at.values.iter().zip(&r.attained_at.standard_errors));
    for ((req, t), (v, se)) in there {
        let noise = if Criterion::within_noise(*v, *t, *se) {
            " (within noise of the threshold)"
        } else if se.is_nan() {
            " (no error bar: --orientation-error-bars adds W_OP's and W_OF's)"
        } else {
            ""
        };
        outln!("  {req}: threshold {}, value there {}{noise}", num(*t), with_noise(*v, *se))?;
    }
    if let Some(x) = &r.excluded_minimum {
        outln!(
            "  not J{} locked at {}° (CKPI {}): {}",
            x.joint,
            num(deg(x.angle)),
            num(x.ckpi),
            if x.singular {
                "in a structural-singularity band, where the arm is singular at every configuration or next to it"
            } else {
                "W_OF there is not resolved in K (twice the test orientations drop more of it than its bias bound), so the CKPI there rests on an upper bound"
            }
        )?;
    }
    Ok(())
}

fn tolerance_cmd(a: &ToleranceArgs) -> Result<()> {
    let m = load_model(&a.model)?;
    let task = Task::new(Criterion::parse(&a.task.criterion)?, Mode::parse(&a.task.mode)?);
    let prevention = PreventionSettings { tolerance: a.tolerance.to_radians(), max_iterations: a.max_iterations, ..Default::default() };
    let bar = Progress::new("tolerance map", !a.json);
    let s = Settings {
        cancel: crate::signals::cancel_token(),
        ..settings(&a.sampling, a.analysis.step_deg(&task.criterion), a.analysis.ckpi(), bar.sink())?
    };
    let out = a.out.as_deref().map(|d| OutputDir::prepare(std::path::Path::new(d))).transpose()?;
    announce(estimate::tolerance(&m, &task, &prevention, a.depth, &s), a.json);
    let started = Instant::now();
    let r = tolerance_map(&m, &task, &prevention, a.depth, &s);
    bar.finish()?;
    let r: ToleranceMap = r?;
    if let Some(out) = out {
        let dir = out.path().display().to_string();
        let written = kinfault_report::write_tolerance(&r, m.name(), out)?;
        note(format!("wrote {} files to {dir}", written.len()));
    }
    if a.json {
        return print_document("tolerance", &m, Some(&s), started, &r);
    }
    print_tolerance(&r, m.name(), started.elapsed().as_secs_f64())
}

fn print_tolerance(r: &ToleranceMap, model: &str, seconds: f64) -> Result<()> {
    let kind = |k: FailureKind| if k == FailureKind::Locked { "locked" } else { "free" };
    outln!("failure-tolerance map of {model} for {} ({} mode, depth {}, Δq = {}°)", r.criterion, r.mode, r.depth, num(deg(r.step)))?;
    if !r.error_leaves_out.is_empty() {
        outln!(
            "(the verdicts' standard errors leave out {}'s noise; --orientation-error-bars includes it)",
            r.error_leaves_out.join(", ")
        )?;
    }
    for (label, run) in [("with artificial limits", &r.with_limits), ("without artificial limits", &r.without_limits)] {
        let double =
            run.double_survival.zip(run.double_survival_range).map(|(d, range)| format!(", double failures {}", survival_text(d, range)));
        outln!(
            "{label}: single failures survived {}{}",
            survival_text(run.single_survival, run.single_survival_range),
            double.unwrap_or_default()
        )?;
        if let Some(e) = &run.prevention_error {
            outln!("  prevention could not be solved (physical limits used): {e}")?;
        }
        let weakest: Vec<String> =
            run.weakest_joints.iter().map(|w| format!("J{} ({} failing sequences)", w.joint, w.failing_sequences)).collect();
        if !weakest.is_empty() {
            outln!("  weakest joints: {}", weakest.join(", "))?;
        }
    }
    outln!("{:<22} {:>10} {:>12} {:>12} {:>6}", "single failure", "lock (°)", "value", "± 2 s.e.", "")?;
    for sq in r.with_limits.sequences.iter().filter(|s| s.failures.len() == 1) {
        let f = &sq.failures[0];
        outln!(
            "J{} {:<19} {:>10} {:>12} {:>12} {}",
            f.joint,
            kind(f.kind),
            num(deg(f.lock_angle)),
            num(f.value),
            if f.standard_error.is_finite() { num(2.0 * f.standard_error) } else { "—".into() },
            verdict(f.pass, f.within_noise)
        )?;
    }
    outln!("{} sweeps evaluated, {} reused; {seconds:.1} s", r.sweeps_evaluated, r.sweeps_reused)
}

#[cfg(test)]
mod tests {
    use super::{num, show_range};

    /// Limits past ±180° read as the angles they leave out; −0 reads as 0.
    #[test]
    fn ranges_read_as_a_person_would_write_them() {
        let turn = [-180.0, 180.0];
        assert_eq!(show_range([93.0, 447.0], turn, false), "all but (87, 93)");
        assert_eq!(show_range([-200.0, 100.0], turn, false), "all but (100, 160)");
        assert_eq!(show_range([-36.0, 42.0], turn, false), "[-36, 42]");
        assert_eq!(show_range([-79.0, 79.0], turn, false), "±79");
        assert_eq!(show_range([-180.0, 180.0], turn, true), "full");
        // A joint whose physical range reaches past 180° (the Panda's J6, [-1°, 215°]) is not
        // wrapped: [10, 215] lies inside it.
        assert_eq!(show_range([10.0, 215.0], [-1.0, 215.0], false), "[10, 215]");
        assert_eq!(show_range([-89.99999999999999, 3.0000000000000004], turn, false), "[-90, 3]");
        assert_eq!(num(-0.0), "0");
        assert_eq!(num(3.0000000000000004), "3");
    }
}
