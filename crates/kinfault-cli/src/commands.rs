//! One function per subcommand.

use crate::args::{
    parse_degrees, parse_limits, parse_lock, Cli, Command, CopeArgs, FkArgs, FreeswingArgs, IndicesArgs, LimitsArgs, ModelAction,
    ModelArgs, PaperArgs, SampleArgs, SweepArgs, ThresholdArgs, ToleranceArgs, WorkspaceArgs,
};
use crate::output::{num, print_json, Progress};
use kinfault::ckpi::{Ckpi, CostTransform, ALL_SUB_INDICES, CKPI_SUB_INDICES};
use kinfault::control;
use kinfault::criterion::Criterion;
use kinfault::error::{Error, Result};
use kinfault::freeswing::{optimal_lock_angle, FreeSwingResult};
use kinfault::indices::{local_indices, scale_linear_rows, LocalIndices};
use kinfault::kinematics::{forward_kinematics, jacobian};
use kinfault::limits::{artificial_limits, LimitsResult};
use kinfault::model::{self, rpy_degrees, JointRange, Model, ModelSummary};
use kinfault::paper::{self, PaperOptions};
use kinfault::planning::{derive_ckpi_threshold, tolerance_map, FailureKind, ThresholdResult, ToleranceMap};
use kinfault::settings::{Method, Mode, PreventionSettings, Settings, Task};
use kinfault::strategy::{cope, CopingReport, Scenario, StateSummary};
use kinfault::sweep::{Invariance, Sweep};
use kinfault::units::SCHEMA_VERSION;
use kinfault::workspace::{convergence, ConvergencePoint, EvalOptions, Evaluator, WorkspaceResult};
use kinfault_report::OutputDir;
use serde::Serialize;
use std::io::BufRead;
use std::time::Instant;

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Paper(a) => paper_cmd(&a),
        Command::Model { action: ModelAction::Show { model, json } } => model_show(&model, json),
        Command::Fk(a) => fk(&a),
        Command::Indices(a) => indices(&a),
        Command::Workspace(a) => workspace(&a),
        Command::Sweep(a) => sweep_cmd(&a),
        Command::Limits(a) => limits_cmd(&a),
        Command::Freeswing(a) => freeswing_cmd(&a),
        Command::Cope(a) => cope_cmd(&a),
        Command::Threshold(a) => threshold_cmd(&a),
        Command::Tolerance(a) => tolerance_cmd(&a),
        Command::Completions { shell } => {
            clap_complete::generate(shell, &mut <Cli as clap::CommandFactory>::command(), "kinfault", &mut std::io::stdout());
            Ok(())
        }
        Command::Man => {
            let mut page = Vec::new();
            clap_mangen::Man::new(<Cli as clap::CommandFactory>::command())
                .render(&mut page)
                .map_err(|e| Error::Write { path: "stdout".into(), source: e })?;
            std::io::Write::write_all(&mut std::io::stdout(), &page).map_err(|e| Error::Write { path: "stdout".into(), source: e })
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
        ("output folder", _) => "--out".into(),
        ("threshold", _) => "--require".into(),
        ("mode", _) => "--mode".into(),
        ("method", _) => "--method".into(),
        _ => return Error::Invalid { context, field, value, reason },
    };
    Error::Invalid { context: flag, field: "value".into(), value, reason }
}

/// Every `--json` document: what was asked and the library's result as it serialises itself
/// (the same structures `results.json` holds).
#[derive(Serialize)]
struct Document<'a, T: Serialize> {
    schema_version: u32,
    command: &'static str,
    model: &'a str,
    samples: Option<usize>,
    seed: Option<u64>,
    seconds: f64,
    result: &'a T,
}

fn print_document<T: Serialize>(command: &'static str, m: &Model, s: Option<&Settings>, started: Instant, result: &T) -> Result<()> {
    print_json(&Document {
        schema_version: SCHEMA_VERSION,
        command,
        model: m.name(),
        samples: s.map(|s| s.samples),
        seed: s.map(|s| s.seed),
        seconds: started.elapsed().as_secs_f64(),
        result,
    })
}

/// Maps the sampling flags, Δq and the cost transform onto the library's settings.
fn settings(s: &SampleArgs, step_deg: f64, transform: &str, progress: control::Progress) -> Result<Settings> {
    let settings = Settings {
        samples: s.samples,
        seed: s.seed,
        eval: EvalOptions {
            inv_length: s.length.map_or(1.0, |l| 1.0 / l),
            condition_cap: s.condition_cap,
            tau_full: s.tau_full,
            tau_partial: s.tau_partial,
            ..Default::default()
        },
        transform: CostTransform::parse(transform)?,
        step: step_deg.to_radians(),
        progress,
        max_memory: max_memory(s.max_memory)?,
        ..Default::default()
    };
    settings.validate()?;
    Ok(settings)
}

/// `--max-memory` in bytes.
fn max_memory(gb: Option<f64>) -> Result<Option<u64>> {
    match gb {
        Some(g) if !(g.is_finite() && g > 0.0) => Err(Error::invalid("--max-memory", "GB", g, "must be a positive number of gigabytes")),
        g => Ok(g.map(|g| (g * 1e9) as u64)),
    }
}

/// A progress sink that moves `bar` one step per report.
fn progress_of(bar: &std::sync::Arc<Progress>) -> control::Progress {
    let bar = bar.clone();
    control::Progress::new(move |_, step| {
        bar.set_message(step);
        bar.inc();
    })
}

/// Angles for text output: rounded to 1e-9°, so a grid angle prints as it was meant.
fn deg(r: f64) -> f64 {
    (r.to_degrees() * 1e9).round() / 1e9
}

/// A sweep and its CKPI, as `sweep --json` prints them.
#[derive(Serialize)]
struct SweepDocument<'a> {
    sweep: &'a Sweep,
    ckpi: &'a Ckpi,
}

fn sweep_cmd(a: &SweepArgs) -> Result<()> {
    let m = load_model(&a.model)?;
    let ranges = joint_ranges(&m, &a.limits)?;
    let s = settings(&a.sampling, a.analysis.step, &a.analysis.cost_transform, control::Progress::default())?;
    let i = m.check_moving(a.joint, "--joint")?;
    let started = Instant::now();
    let sw = s.sweep_at(&m, &ranges, a.joint, kinfault::sweep::sweep_angles(ranges[i], s.step), &Criterion::CKPI)?;
    let c = sw.ckpi(s.transform);
    if sw.invariance != Invariance::None {
        eprintln!("note: J{} is invariant ({}): evaluated once for all {} angles", a.joint, sw.invariance.describe(), sw.angles.len());
    }
    if a.json {
        return print_document("sweep", &m, Some(&s), started, &SweepDocument { sweep: &sw, ckpi: &c });
    }
    if a.csv {
        let mut head: Vec<&str> = vec!["angle_deg"];
        head.extend(ALL_SUB_INDICES.iter().map(|s| s.field()));
        head.extend(["ckpi", "ckpi_normalized"]);
        println!("{}", head.join(","));
        for (j, r) in sw.results.iter().enumerate() {
            let mut row = vec![deg(sw.angles[j]).to_string()];
            row.extend(ALL_SUB_INDICES.iter().map(|s| s.value(r).to_string()));
            row.extend([c.ci[j].to_string(), c.normalized[j].to_string()]);
            println!("{}", row.join(","));
        }
        return Ok(());
    }
    println!("sweep of J{} on {} (step {}°, N = {}, seed {})", a.joint, m.name(), num(a.analysis.step), s.samples, s.seed);
    println!(
        "{:>8} {:>11} {:>11} {:>11} {:>9} {:>9} {:>9} {:>9} {:>10} {:>8}",
        "angle", "W_P", "W_OP", "W_OF", "s̄_G", "ŝ_G", "k̄_G", "k̂_G", "CI", "m·CI"
    );
    for (j, r) in sw.results.iter().enumerate() {
        println!(
            "{:>8} {:>11} {:>11} {:>11} {:>9} {:>9} {:>9} {:>9} {:>10.6} {:>8.4}",
            num(deg(sw.angles[j])),
            num(r.reachable_volume_m3),
            num(r.partial_orientation_volume_m3),
            num(r.full_orientation_volume_m3),
            num(r.min_singular_value_mean),
            num(r.min_singular_value_std),
            num(r.condition_number_mean),
            num(r.condition_number_std),
            c.ci[j],
            c.normalized[j]
        );
    }
    println!(
        "weights: {}",
        CKPI_SUB_INDICES.iter().zip(c.weights).map(|(s, w)| format!("{} {:.4}", s.symbol(), w)).collect::<Vec<_>>().join(", ")
    );
    Ok(())
}

fn limits_cmd(a: &LimitsArgs) -> Result<()> {
    let m = load_model(&a.model)?;
    let task = Task::new(Criterion::parse(&a.task.criterion)?, Mode::parse(&a.task.mode)?);
    let prevention =
        PreventionSettings { method: Method::parse(&a.method)?, tolerance: a.tolerance.to_radians(), max_iterations: a.max_iterations };
    let bar = std::sync::Arc::new(Progress::new("limits", (m.dof() * a.max_iterations) as u64));
    let s = settings(&a.sampling, a.analysis.step, &a.analysis.cost_transform, progress_of(&bar))?;
    let started = Instant::now();
    let r = artificial_limits(&m, &task, &prevention, &s);
    bar.finish();
    let r: LimitsResult = r?;
    if a.json {
        return print_document("limits", &m, Some(&s), started, &r);
    }
    println!(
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
        num(a.analysis.step)
    );
    for j in &r.joints {
        let runs: Vec<String> = j.runs.iter().map(|x| format!("[{}, {}]", num(deg(x[0])), num(deg(x[1])))).collect();
        println!(
            "  J{} {:<16} [{:>8}, {:>8}]{}  admissible runs: {}",
            j.joint,
            j.name,
            num(deg(j.limits.min)),
            num(deg(j.limits.max)),
            match show_range([deg(j.limits.min), deg(j.limits.max)], j.full_range) {
                r if r == "full" => " (full range)".to_string(),
                r if r.starts_with("all but") => format!(" ({r})"),
                _ => String::new(),
            },
            if runs.is_empty() { "-".into() } else { runs.join(" ") }
        );
    }
    for j in r.joints.iter().filter(|j| j.invariance != Invariance::None) {
        eprintln!("note: J{} is structurally invariant ({}): its sweep was evaluated at one angle", j.joint, j.invariance.describe());
    }
    println!("took {:.1} s", started.elapsed().as_secs_f64());
    Ok(())
}

/// The treatment and how its value is judged, as `freeswing --json` prints them.
#[derive(Serialize)]
struct FreeswingDocument<'a> {
    criterion: String,
    #[serde(flatten)]
    treatment: &'a FreeSwingResult,
    threshold: Option<f64>,
    pass: Option<bool>,
}

fn freeswing_cmd(a: &FreeswingArgs) -> Result<()> {
    let m = load_model(&a.model)?;
    let criterion = Criterion::parse(&a.criterion)?;
    let i = m.check_moving(a.joint, "--joint")?;
    if !m.joints()[i].limits.contains(a.stop.to_radians()) {
        return Err(Error::invalid(
            "--stop",
            "DEG",
            a.stop,
            format!("outside joint {}'s physical range {:?}", a.joint, m.joints()[i].limits.degrees()),
        ));
    }
    let s = Settings {
        tie_tolerance: a.tie_tolerance,
        ..settings(&a.sampling, a.analysis.step, &a.analysis.cost_transform, control::Progress::default())?
    };
    s.validate()?;
    let started = Instant::now();
    let r = optimal_lock_angle(&m, &m.physical_limits(), a.joint, a.stop.to_radians(), &criterion, &s)?;
    let threshold = criterion.threshold.is_some().then(|| s.threshold(&m, &m.physical_limits(), &criterion)).transpose()?;
    let pass = threshold.map(|t| criterion.satisfied(r.value, t));
    if a.json {
        let doc = FreeswingDocument { criterion: criterion.to_string(), treatment: &r, threshold, pass };
        return print_document("freeswing", &m, Some(&s), started, &doc);
    }
    println!(
        "J{} free-swinging, stopped at {}°: lock at {}° ({} = {})",
        a.joint,
        num(a.stop),
        num(deg(r.lock_angle)),
        criterion,
        num(r.value)
    );
    println!("  tied angles: {}", r.tied.iter().map(|x| format!("{}°", num(deg(*x)))).collect::<Vec<_>>().join(", "));
    if let (Some(t), Some(p)) = (threshold, pass) {
        println!("  threshold {}: {}", num(t), if p { "pass" } else { "FAIL" });
    }
    Ok(())
}

fn cope_cmd(a: &CopeArgs) -> Result<()> {
    let m = model::load(&a.model, a.tip.as_deref())?;
    let path = std::path::Path::new(&a.scenario);
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    let sc = Scenario::from_toml(&text, path, &m)?;
    let bar = std::sync::Arc::new(Progress::new("cope", 100));
    let s = settings(&a.sampling, sc.step.to_degrees(), &a.cost_transform, progress_of(&bar))?;
    let started = Instant::now();
    let r = cope(&m, &sc, &s);
    bar.finish();
    let r: CopingReport = r?;
    if a.json {
        return print_document("cope", &m, Some(&s), started, &r);
    }
    let show_limits = |s: &StateSummary| {
        s.limits
            .iter()
            .map(|l| format!("J{} [{}, {}]", l.joint, num(deg(l.limits.min)), num(deg(l.limits.max))))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let kind = |s: &StateSummary| if s.artificial_limits { "artificial" } else { "physical" };
    println!("coping with {} events on {} for {} ({} mode)", r.events.len(), m.name(), sc.task.criterion, sc.task.mode);
    println!("start: D_f = {}, {} limits: {}", r.initial.moving_joints, kind(&r.initial), show_limits(&r.initial));
    if let Some(n) = &r.initial.note {
        println!("  warning: the artificial limits could not be solved; the arm runs on its physical limits: {n}");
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
        println!("{what}: value {} vs threshold {} -> {}", num(o.value), num(o.threshold), if o.pass { "pass" } else { "FAIL" });
        if let (Some(wi), Some(wa)) = (o.worst_within_limits, o.worst_without_limits) {
            println!("  worst case inside the limits in force {}; without artificial limits {}", num(wi), num(wa));
        }
        for w in &o.warnings {
            println!("  warning: {w}");
        }
        println!("  now D_f = {}, {} limits: {}", step.after.moving_joints, kind(&step.after), show_limits(&step.after));
    }
    Ok(())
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
        let i = m.check_moving(j, &format!("--limits {spec}"))?;
        let phys = m.joints()[i].limits;
        let r = JointRange::from_degrees(min, max);
        if r.min < phys.min - 1e-9 || r.max > phys.max + 1e-9 {
            eprintln!("warning: --limits {spec}: outside joint {j}'s physical limits {:?}", phys.degrees());
        }
        ranges[i] = r;
    }
    Ok(ranges)
}

/// A workspace evaluation with its convergence record, as `workspace --json` prints it.
#[derive(Serialize)]
struct WorkspaceDocument<'a> {
    #[serde(flatten)]
    workspace: &'a WorkspaceResult,
    limits: Vec<kinfault::strategy::JointState>,
    convergence: &'a [ConvergencePoint],
    reachable_volume_relative_change: f64,
    full_orientation_volume_relative_change: f64,
}

fn workspace(args: &WorkspaceArgs) -> Result<()> {
    let m = load_model(&args.model)?;
    let ranges = joint_ranges(&m, &args.limits)?;
    let s = settings(&args.sampling, kinfault::settings::DEFAULT_STEP_DEG, "reciprocal", control::Progress::default())?;
    let opts = Criterion::CKPI.eval_options(&s.eval);
    let progress = Progress::new("workspace", 3);
    let samples = s.joint_samples(&m);
    let started = Instant::now();
    let mut ev = Evaluator::new();
    let r = ev.evaluate(&m, &ranges, &samples, &opts);
    let elapsed = started.elapsed().as_secs_f64();
    progress.inc();
    let conv = convergence(&m, &ranges, &samples, &opts);
    progress.finish();
    let settled = |f: fn(&ConvergencePoint) -> f64| {
        let (a, b) = (f(&conv[conv.len() - 2]), f(&conv[conv.len() - 1]));
        if b == 0.0 {
            (a - b).abs()
        } else {
            ((b - a) / b).abs()
        }
    };
    let v_change = settled(|c| c.reachable_volume_m3);
    let of_change = settled(|c| c.full_orientation_volume_m3);
    if args.json {
        let limits = ranges.iter().zip(m.joints()).map(|(r, j)| kinfault::strategy::JointState { joint: j.number, limits: *r }).collect();
        let doc = WorkspaceDocument {
            workspace: &r,
            limits,
            convergence: &conv,
            reachable_volume_relative_change: v_change,
            full_orientation_volume_relative_change: of_change,
        };
        return print_document("workspace", &m, Some(&s), started, &doc);
    }
    println!(
        "model {} ({} moving joints), N = {}, seed {}, {} grid",
        m.name(),
        m.dof(),
        r.samples,
        args.sampling.seed,
        if r.axisymmetric { "axisymmetric (r, h)" } else { "3-D" }
    );
    let rows: [(&str, f64, &str); 11] = [
        ("reachable volume W_P", r.reachable_volume_m3, "m³"),
        ("partial orientation volume W_OP", r.partial_orientation_volume_m3, "m³"),
        ("full orientation volume W_OF", r.full_orientation_volume_m3, "m³"),
        ("global min singular value s̄_G", r.min_singular_value_mean, ""),
        ("min singular value fluctuation ŝ_G", r.min_singular_value_std, ""),
        ("global condition number k̄_G", r.condition_number_mean, ""),
        ("condition number fluctuation k̂_G", r.condition_number_std, ""),
        ("global dexterity", r.dexterity_mean, ""),
        ("global manipulability", r.manipulability_mean, ""),
        ("joint-space mean s", r.joint_space.min_singular_value_mean, ""),
        ("joint-space mean k", r.joint_space.condition_number_mean, ""),
    ];
    for (name, v, unit) in rows {
        println!("  {:<38} {:>14} {}", name, num(v), unit);
    }
    println!("  k clamped at {} for {:.3} % of samples", num(opts.condition_cap), 100.0 * r.condition_clamped_fraction);
    if let Some(why) = &r.degenerate {
        println!("  degenerate: {why}; W_P = W_OP = W_OF = 0");
    }
    println!(
        "  volume grid: cell {} m, {} occupied cells ({:.1} % boundary); orientation grid: cell {} m, {} bins",
        num(r.cell_size_m),
        r.occupied_cells,
        100.0 * r.boundary_cell_fraction,
        num(r.orientation_cell_size_m),
        r.orientation_bins
    );
    println!("  convergence (N: W_P, W_OF, s̄_G, k̄_G):");
    for c in &conv {
        println!(
            "    {:>9}: {:>12} {:>12} {:>10} {:>10}",
            c.samples,
            num(c.reachable_volume_m3),
            num(c.full_orientation_volume_m3),
            num(c.min_singular_value_mean),
            num(c.condition_number_mean)
        );
    }
    println!("  W_P changed {:.2} % and W_OF {:.2} % from N/2 to N; evaluation took {:.3} s", 100.0 * v_change, 100.0 * of_change, elapsed);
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
    println!("model {}  ({} moving joints)", m.name(), m.dof());
    println!("{:>3}  {:<16} {:>22}  {:>24}  {:>24}  {:>18}", "J", "name", "axis", "origin xyz (m)", "origin rpy (deg)", "limits (deg)");
    for j in m.joints() {
        let t = j.origin.translation.vector;
        let rpy = rpy_degrees(&j.origin);
        println!(
            "{:>3}  {:<16} {:>22}  {:>24}  {:>24}  {:>18}",
            j.number,
            j.name,
            format!("[{}, {}, {}]", num(j.axis.x), num(j.axis.y), num(j.axis.z)),
            format!("[{}, {}, {}]", num(t.x), num(t.y), num(t.z)),
            format!("[{}, {}, {}]", num(rpy[0]), num(rpy[1]), num(rpy[2])),
            format!("[{}, {}]", num(j.limits.degrees()[0]), num(j.limits.degrees()[1]))
        );
    }
    for l in m.locked() {
        println!("  J{} ({}) locked at {}°", l.number, l.name, num(l.angle.to_degrees()));
    }
    let t = m.tool().translation.vector;
    let rpy = rpy_degrees(m.tool());
    println!("tool: xyz [{}, {}, {}] m, rpy [{}, {}, {}] deg", num(t.x), num(t.y), num(t.z), num(rpy[0]), num(rpy[1]), num(rpy[2]));
    println!("reach: {} m (largest of 20,000 random configurations; link-length sum {} m)", num(reach), num(m.link_length_sum()));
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
    println!("position (m): [{}, {}, {}]", num(p.x), num(p.y), num(p.z));
    println!("rotation:");
    for row in &rows {
        println!("  [{:>10.6}, {:>10.6}, {:>10.6}]", row[0], row[1], row[2]);
    }
    let rpy = rpy_degrees(&pose);
    println!("rpy (deg, fixed axes x-y-z): [{}, {}, {}]", num(rpy[0]), num(rpy[1]), num(rpy[2]));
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
            println!(
                "p=[{}, {}, {}] s={} k={} D={} w={} sv=[{}]",
                num(p.x),
                num(p.y),
                num(p.z),
                num(ix.min_singular_value),
                ix.condition_number.map_or("inf".to_string(), num),
                num(ix.dexterity),
                num(ix.manipulability),
                sv.join(", ")
            );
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
    let m = model::load(&a.model, a.tip.as_deref())?;
    let mut o = if a.quick { PaperOptions::quick() } else { PaperOptions::default() };
    if let Some(n) = a.samples {
        o.settings.samples = n;
    }
    o.settings.seed = a.seed;
    if let Some(step) = a.step {
        o.settings.step = step.to_radians();
    }
    o.ckpi_step = a.ckpi_step.to_radians();
    o.settings.transform = CostTransform::parse(&a.cost_transform)?;
    o.tolerance_depth = a.tolerance_depth;
    o.settings.max_memory = max_memory(a.max_memory)?;
    o.validate()?;
    // Checked (and locked) before the computation, not after it.
    let out = OutputDir::prepare(std::path::Path::new(&a.out))?;
    let dir = out.path().to_path_buf();
    o.settings.cancel = crate::signals::cancel_token();
    let bar = std::sync::Arc::new(Progress::new("paper", 8));
    let phase = std::sync::Mutex::new(String::new());
    let b = bar.clone();
    o.settings.progress = control::Progress::new(move |p: &str, step: &str| {
        let mut last = phase.lock().expect("progress lock");
        if *last != p {
            if !last.is_empty() {
                b.inc();
            }
            *last = p.to_string();
        }
        b.set_message(&format!("{p} ({step})"));
    });
    let r = paper::run(&m, &o);
    bar.finish();
    let mut r = r?;
    r.settings.invocation = Some(crate::provenance::invocation(started));
    let written = kinfault_report::write_paper(&r, out)?;
    if a.json {
        return print_json(&r);
    }
    println!(
        "{} on {}: N = {}, Δq = {}° (CKPI {}°), seed {}, {} threads",
        if o.quick { "paper --quick" } else { "paper" },
        m.name(),
        o.settings.samples,
        num(o.settings.step.to_degrees()),
        num(o.ckpi_step.to_degrees()),
        o.settings.seed,
        r.settings.threads
    );
    // Columns as wide as the widest cell, so that they never run into each other.
    let width = 2 + r
        .limit_cases
        .iter()
        .flat_map(|c| {
            let ours = c.outcome.ok().into_iter().flat_map(|res| res.joints.iter().map(|j| show_range(j.limits.degrees(), j.full_range)));
            let paper = c.paper_limits_deg.iter().flatten().map(|&l| show_range(l, l == [-180.0, 180.0]));
            ours.chain(paper).collect::<Vec<_>>()
        })
        .map(|c| c.chars().count())
        .max()
        .unwrap_or(10)
        .max(10);
    println!(
        "{:<34} {:<10} {}",
        "case",
        "time (s)",
        m.joints().iter().map(|j| format!("{:>w$}", format!("J{}", j.number), w = width)).collect::<String>()
    );
    for c in &r.limit_cases {
        let label = format!("Fig. {} {} {}", c.figure, c.criterion, c.mode);
        match c.outcome.ok() {
            Some(res) => {
                let cells: String =
                    res.joints.iter().map(|j| format!("{:>w$}", show_range(j.limits.degrees(), j.full_range), w = width)).collect();
                println!("{label:<34} {:<10.1} {cells}", c.outcome.seconds);
                if let Some(p) = &c.paper_limits_deg {
                    let cells: String = p.iter().map(|&l| format!("{:>w$}", show_range(l, l == [-180.0, 180.0]), w = width)).collect();
                    println!("{:<34} {:<10} {cells}", "  paper", "");
                }
            }
            None => println!("{label:<34} {:<10.1} error: {}", c.outcome.seconds, c.outcome.error.as_deref().unwrap_or("")),
        }
    }
    match (r.coping.ok(), &r.coping.error) {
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
                println!(
                    "coping: {what}: CKPI {} vs {} -> {}{extra}",
                    num(e.value),
                    num(e.threshold),
                    if e.pass { "pass" } else { "FAIL" }
                );
            }
        }
        (None, err) => println!("coping: error: {}", err.as_deref().unwrap_or("")),
    }
    match (r.lock_analysis.ok(), &r.lock_analysis.error) {
        (Some(l), _) => println!(
            "J{} analysis: CKPI peaks at {} with J{} at {}°",
            l.joint,
            num(l.peak_ckpi),
            l.joint,
            l.peak_angles.iter().map(|a| num(deg(*a))).collect::<Vec<_>>().join("°, ")
        ),
        (None, err) => println!("J4 analysis: error: {}", err.as_deref().unwrap_or("")),
    }
    println!(
        "total {:.1} s; wrote {} files to {} (open {})",
        r.total_seconds,
        written.len(),
        dir.display(),
        dir.join("report.html").display()
    );
    Ok(())
}

/// A range a person can read: `full`, `±79`, `[-36, 42]`, or, for limits that reach past ±180°
/// (a run of angles that wraps around), the angles they leave out: `all but (87, 93)`.
fn show_range(l: [f64; 2], full: bool) -> String {
    let wraps = l[1] - l[0] < 360.0 - 1e-9 && (l[1] > 180.0 + 1e-9 || l[0] < -180.0 - 1e-9);
    if full {
        "full".into()
    } else if (l[0] + l[1]).abs() < 1e-9 {
        format!("±{}", num(l[1]))
    } else if wraps {
        let (a, b) = if l[1] > 180.0 { (l[1] - 360.0, l[0]) } else { (l[1], l[0] + 360.0) };
        format!("all but ({}, {})", num(a), num(b))
    } else {
        format!("[{}, {}]", num(l[0]), num(l[1]))
    }
}

fn threshold_cmd(a: &ThresholdArgs) -> Result<()> {
    let m = load_model(&a.model)?;
    let reqs: Vec<Criterion> = a.requirements.iter().map(|r| Criterion::parse(r)).collect::<Result<_>>()?;
    let bar = std::sync::Arc::new(Progress::new("threshold", m.dof() as u64));
    let s = settings(&a.sampling, a.planning.step, &a.planning.cost_transform, progress_of(&bar))?;
    let started = Instant::now();
    let r = derive_ckpi_threshold(&m, &reqs, &s);
    bar.finish();
    let r: ThresholdResult = r?;
    if a.json {
        return print_document("threshold", &m, Some(&s), started, &r);
    }
    println!(
        "CKPI threshold implied by {} on {} (Δq = {}°, N = {})",
        r.requirements.join(" and "),
        m.name(),
        num(a.planning.step),
        s.samples
    );
    println!("  raw CI_j ≥ {}   normalised m·CI_j ≥ {}", num(r.ckpi_threshold), num(r.normalized_threshold));
    println!(
        "  attained with J{} locked at {}° ({} of {} locked-failure conditions meet every requirement)",
        r.attained_at.joint,
        num(deg(r.attained_at.angle)),
        r.qualified,
        r.conditions
    );
    for (req, (t, v)) in r.requirements.iter().zip(r.thresholds.iter().zip(&r.attained_at.values)) {
        println!("  {req}: threshold {}, value there {}", num(*t), num(*v));
    }
    Ok(())
}

fn tolerance_cmd(a: &ToleranceArgs) -> Result<()> {
    let m = load_model(&a.model)?;
    let task = Task::new(Criterion::parse(&a.task.criterion)?, Mode::parse(&a.task.mode)?);
    let prevention = PreventionSettings { tolerance: a.tolerance.to_radians(), max_iterations: a.max_iterations, ..Default::default() };
    let bar = std::sync::Arc::new(Progress::new("tolerance", 2 * m.dof() as u64));
    let s = Settings {
        cancel: crate::signals::cancel_token(),
        ..settings(&a.sampling, a.planning.step, &a.planning.cost_transform, progress_of(&bar))?
    };
    let out = a.out.as_deref().map(|d| OutputDir::prepare(std::path::Path::new(d))).transpose()?;
    let started = Instant::now();
    let r = tolerance_map(&m, &task, &prevention, a.depth, &s);
    bar.finish();
    let r: ToleranceMap = r?;
    if let Some(out) = out {
        let dir = out.path().display().to_string();
        let written = kinfault_report::write_tolerance(&r, m.name(), out)?;
        eprintln!("wrote {} files to {dir}", written.len());
    }
    if a.json {
        return print_document("tolerance", &m, Some(&s), started, &r);
    }
    print_tolerance(&r, m.name(), started.elapsed().as_secs_f64());
    Ok(())
}

fn print_tolerance(r: &ToleranceMap, model: &str, seconds: f64) {
    let kind = |k: FailureKind| if k == FailureKind::Locked { "locked" } else { "free" };
    println!("failure-tolerance map of {model} for {} ({} mode, depth {}, Δq = {}°)", r.criterion, r.mode, r.depth, num(deg(r.step)));
    for (label, run) in [("with artificial limits", &r.with_limits), ("without artificial limits", &r.without_limits)] {
        let double = run.double_survival.map(|d| format!(", double failures {:.1} %", 100.0 * d)).unwrap_or_default();
        println!("{label}: single failures survived {:.1} %{double}", 100.0 * run.single_survival);
        if let Some(e) = &run.prevention_error {
            println!("  prevention could not be solved (physical limits used): {e}");
        }
        let weakest: Vec<String> =
            run.weakest_joints.iter().map(|w| format!("J{} ({} failing sequences)", w.joint, w.failing_sequences)).collect();
        if !weakest.is_empty() {
            println!("  weakest joints: {}", weakest.join(", "));
        }
    }
    println!("{:<22} {:>10} {:>12} {:>6}", "single failure", "lock (°)", "value", "");
    for sq in r.with_limits.sequences.iter().filter(|s| s.failures.len() == 1) {
        let f = &sq.failures[0];
        println!(
            "J{} {:<19} {:>10} {:>12} {:>6}",
            f.joint,
            kind(f.kind),
            num(deg(f.lock_angle)),
            num(f.value),
            if f.pass { "pass" } else { "FAIL" }
        );
    }
    println!("{} sweeps evaluated, {} reused; {seconds:.1} s", r.sweeps_evaluated, r.sweeps_reused);
}

#[cfg(test)]
mod tests {
    use super::{num, show_range};

    /// Limits past ±180° read as the angles they leave out; −0 reads as 0.
    #[test]
    fn ranges_read_as_a_person_would_write_them() {
        assert_eq!(show_range([93.0, 447.0], false), "all but (87, 93)");
        assert_eq!(show_range([-200.0, 100.0], false), "all but (100, 160)");
        assert_eq!(show_range([-36.0, 42.0], false), "[-36, 42]");
        assert_eq!(show_range([-79.0, 79.0], false), "±79");
        assert_eq!(show_range([-180.0, 180.0], true), "full");
        assert_eq!(num(-0.0), "0");
        assert_eq!(num(3.0000000000000004), "3");
    }
}
