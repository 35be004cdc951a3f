//! One function per subcommand.

use crate::args::{
    parse_degrees, parse_limits, parse_lock, Cli, Command, CopeArgs, FkArgs, FreeswingArgs, IndicesArgs, LimitsArgs, ModelAction,
    ModelArgs, PaperArgs, PlanningArgs, SampleArgs, SweepArgs, ThresholdArgs, ToleranceArgs, WorkspaceArgs,
};
use crate::output::{num, print_json, Progress};
use kinfault::ckpi::{CostTransform, ALL_SUB_INDICES, CKPI_SUB_INDICES};
use kinfault::error::{Error, Result};
use kinfault::freeswing::optimal_lock_angle;
use kinfault::indices::{local_indices, scale_linear_rows};
use kinfault::kinematics::{forward_kinematics, jacobian};
use kinfault::limits::{artificial_limits, Criterion, LimitsOptions, LimitsResult, Method, Mode};
use kinfault::model::JointRange;
use kinfault::model::{self, Model};
use kinfault::paper::{self, PaperOptions, PaperResults};
use kinfault::planning::{derive_ckpi_threshold, tolerance_map, FailureKind, SweepSettings, ToleranceMap, ToleranceOptions};
use kinfault::report;
use kinfault::sampling::JointSamples;
use kinfault::strategy::{cope, CopingOptions, CopingStep, FailureEvent, Scenario};
use kinfault::sweep::{sweep, Invariance, SweepCache};
use kinfault::workspace::{convergence, ConvergencePoint, EvalOptions, Evaluator};
use serde_json::json;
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
    }
}

fn step_radians(step: f64) -> Result<f64> {
    if !(step.is_finite() && step > 0.0 && step <= 360.0) {
        return Err(Error::invalid("--step", "DEG", step, "must be a positive number of degrees up to 360"));
    }
    Ok(step.to_radians())
}

fn deg(r: f64) -> f64 {
    (r.to_degrees() * 1e9).round() / 1e9
}

fn sweep_cmd(a: &SweepArgs) -> Result<()> {
    let m = load_model(&a.model)?;
    let ranges = joint_ranges(&m, &a.limits)?;
    let i = m.check_moving(a.joint, "--joint")?;
    let step = step_radians(a.analysis.step)?;
    let transform = CostTransform::parse(&a.analysis.cost_transform)?;
    let opts = eval_options(&a.sampling)?;
    let samples = JointSamples::new(m.chain_len, a.sampling.samples, a.sampling.seed);
    let started = Instant::now();
    let sw = sweep(&m, &ranges, a.joint, ranges[i], step, &samples, &opts)?;
    let c = sw.ckpi(transform);
    if sw.invariance != Invariance::None {
        eprintln!("note: J{} is invariant ({:?}): evaluated once for all {} angles", a.joint, sw.invariance, sw.angles.len());
    }
    let rows: Vec<serde_json::Value> = sw
        .angles
        .iter()
        .zip(&sw.results)
        .enumerate()
        .map(|(j, (ang, r))| {
            let mut o = serde_json::Map::new();
            o.insert("angle".into(), json!(deg(*ang)));
            for sub in ALL_SUB_INDICES {
                o.insert(sub.field().into(), json!(sub.value(r)));
            }
            o.insert("ckpi".into(), json!(c.ci[j]));
            o.insert("ckpi_normalized".into(), json!(c.normalized[j]));
            serde_json::Value::Object(o)
        })
        .collect();
    let weights: serde_json::Map<String, serde_json::Value> =
        CKPI_SUB_INDICES.iter().zip(c.weights).map(|(s, w)| (s.field().to_string(), json!(w))).collect();
    if a.json {
        return print_json(&json!({"joint": a.joint, "step": a.analysis.step, "samples": a.sampling.samples, "seed": a.sampling.seed,
            "model": m.name, "invariance": sw.invariance, "rows": rows, "weights": weights, "entropy": c.entropy, "seconds": started.elapsed().as_secs_f64()}));
    }
    let mut head: Vec<&str> = vec!["angle"];
    head.extend(ALL_SUB_INDICES.iter().map(|s| s.field()));
    head.extend(["ckpi", "ckpi_normalized"]);
    if a.csv {
        println!("{}", head.join(","));
        for r in &rows {
            println!("{}", head.iter().map(|h| r[*h].to_string()).collect::<Vec<_>>().join(","));
        }
        return Ok(());
    }
    println!("sweep of J{} on {} (step {}°, N = {}, seed {})", a.joint, m.name, num(a.analysis.step), a.sampling.samples, a.sampling.seed);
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

fn limits_json(m: &Model, r: &LimitsResult, criterion: &Criterion, mode: &str) -> serde_json::Value {
    let joints: Vec<_> = r
        .joints
        .iter()
        .map(|j| {
            json!({"joint": j.joint, "name": j.name, "min": deg(j.limits.min), "max": deg(j.limits.max),
        "full_range": j.full_range, "threshold": j.threshold, "invariance": j.invariance,
        "runs": j.runs.iter().map(|x| [deg(x[0]), deg(x[1])]).collect::<Vec<_>>(),
        "curve": j.angles.iter().zip(&j.values).map(|(a, v)| json!([deg(*a), v])).collect::<Vec<_>>()})
        })
        .collect();
    let history: Vec<_> = r
        .history
        .iter()
        .map(|h| h.iter().zip(&m.joints).map(|(x, j)| json!({"joint": j.number, "min": deg(x.min), "max": deg(x.max)})).collect::<Vec<_>>())
        .collect();
    json!({"criterion": criterion.to_string(), "mode": mode, "method": r.method, "converged": r.converged.unwrap_or(true),
        "iterations": r.iterations, "joints": joints, "history": history, "reference": r.reference.iter().filter(|v| v.is_finite()).collect::<Vec<_>>()})
}

fn progress_fn(p: &Progress) -> impl Fn(&str) + Sync + '_ {
    move |msg: &str| {
        p.set_message(msg);
        p.inc();
    }
}

fn limits_cmd(a: &LimitsArgs) -> Result<()> {
    let m = load_model(&a.model)?;
    let criterion = Criterion::parse(&a.task.criterion)?;
    let mode = Mode::parse(&a.task.mode)?;
    let method = Method::parse(&a.method)?;
    if !(a.tolerance.is_finite() && a.tolerance >= 0.0) {
        return Err(Error::invalid("--tolerance", "DEG", a.tolerance, "must be a non-negative number of degrees"));
    }
    if a.max_iterations == 0 {
        return Err(Error::invalid("--max-iterations", "K", 0, "must be at least 1"));
    }
    let opts = LimitsOptions {
        criterion,
        mode,
        method,
        step: step_radians(a.analysis.step)?,
        tolerance: a.tolerance.to_radians(),
        max_iterations: a.max_iterations,
        transform: CostTransform::parse(&a.analysis.cost_transform)?,
        eval: eval_options(&a.sampling)?,
    };
    let samples = JointSamples::new(m.chain_len, a.sampling.samples, a.sampling.seed);
    let progress = Progress::new("limits", (m.dof() * a.max_iterations) as u64);
    let started = Instant::now();
    let r = artificial_limits(&m, &samples, &opts, &SweepCache::new(), &progress_fn(&progress));
    progress.finish();
    let r = r?;
    if a.json {
        let mut v = limits_json(&m, &r, &criterion, &a.task.mode);
        v["seconds"] = json!(started.elapsed().as_secs_f64());
        v["samples"] = json!(a.sampling.samples);
        v["seed"] = json!(a.sampling.seed);
        v["step"] = json!(a.analysis.step);
        return print_json(&v);
    }
    println!(
        "artificial limits of {} for {} ({} mode, {:?} method, {} pass(es){}), N = {}, Δq = {}°",
        m.name,
        criterion,
        a.task.mode,
        r.method,
        r.iterations,
        match r.converged {
            Some(true) => ", converged",
            Some(false) => ", not converged",
            None => "",
        },
        a.sampling.samples,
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
            if j.full_range { " (full range)" } else { "" },
            if runs.is_empty() { "-".into() } else { runs.join(" ") }
        );
    }
    for j in r.joints.iter().filter(|j| j.invariance != Invariance::None) {
        let why = if j.invariance == Invariance::FirstJoint { "first moving joint" } else { "tool roll" };
        eprintln!("note: J{} is structurally invariant ({why}): its sweep was evaluated at one angle", j.joint);
    }
    println!("took {:.1} s", started.elapsed().as_secs_f64());
    Ok(())
}

fn freeswing_cmd(a: &FreeswingArgs) -> Result<()> {
    let m = load_model(&a.model)?;
    let criterion = Criterion::parse(&a.criterion)?;
    let i = m.check_moving(a.joint, "--joint")?;
    if !m.joints[i].limits.contains(a.stop.to_radians()) {
        return Err(Error::invalid(
            "--stop",
            "DEG",
            a.stop,
            format!("outside joint {}'s physical range {:?}", a.joint, m.joints[i].limits.degrees()),
        ));
    }
    if !(a.tie_tolerance.is_finite() && a.tie_tolerance >= 0.0) {
        return Err(Error::invalid("--tie-tolerance", "value", a.tie_tolerance, "must be a non-negative number"));
    }
    let samples = JointSamples::new(m.chain_len, a.sampling.samples, a.sampling.seed);
    let eval = eval_options(&a.sampling)?;
    let r = optimal_lock_angle(
        &m,
        &m.physical_limits(),
        a.joint,
        a.stop.to_radians(),
        &criterion,
        step_radians(a.analysis.step)?,
        &samples,
        &eval,
        CostTransform::parse(&a.analysis.cost_transform)?,
        a.tie_tolerance,
        &SweepCache::new(),
    )?;
    let threshold = criterion.threshold_value(|| kinfault::limits::reference_value(&m, &m.physical_limits(), &samples, &criterion, &eval));
    let pass = threshold.map(|t| criterion.satisfied(r.value, t));
    if a.json {
        return print_json(&json!({"joint": a.joint, "stop": a.stop, "lock_angle": deg(r.lock_angle), "value": r.value,
            "tied": r.tied.iter().map(|x| deg(*x)).collect::<Vec<_>>(), "criterion": criterion.to_string(), "threshold": threshold, "pass": pass,
            "curve": r.angles.iter().zip(&r.values).map(|(x, v)| json!([deg(*x), v])).collect::<Vec<_>>()}));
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
    let samples = JointSamples::new(m.chain_len, a.sampling.samples, a.sampling.seed);
    let o = CopingOptions { eval: eval_options(&a.sampling)?, transform: CostTransform::parse(&a.cost_transform)? };
    let progress = Progress::new("cope", 100);
    let r = cope(&m, &sc, &samples, &o, &SweepCache::new(), &progress_fn(&progress));
    progress.finish();
    let r = r?;
    let step_json = |s: &CopingStep| {
        json!({"event": s.event.map(|e| match e {
                FailureEvent::Locked { joint, angle } => json!({"kind": "locked", "joint": joint, "angle": deg(angle)}),
                FailureEvent::FreeSwinging { joint, stop } => json!({"kind": "free-swinging", "joint": joint, "stop": deg(stop)}),
            }),
            "moving_joints": s.moving_joints, "artificial_limits": s.artificial,
            "limits": s.limits.iter().map(|l| json!({"joint": l.joint, "min": deg(l.limits.min), "max": deg(l.limits.max)})).collect::<Vec<_>>(),
            "lock_angle": s.lock_angle.map(deg), "value": s.value, "threshold": s.threshold, "pass": s.pass,
            "worst_within_limits": s.worst_within_limits, "worst_without_limits": s.worst_without_limits, "warnings": s.warnings})
    };
    if a.json {
        return print_json(&json!({"criterion": sc.criterion.to_string(), "mode": sc.mode, "initial": step_json(&r.initial),
            "events": r.events.iter().map(step_json).collect::<Vec<_>>()}));
    }
    let show_limits = |s: &CopingStep| {
        s.limits
            .iter()
            .map(|l| format!("J{} [{}, {}]", l.joint, num(deg(l.limits.min)), num(deg(l.limits.max))))
            .collect::<Vec<_>>()
            .join(" ")
    };
    println!("coping with {} events on {} for {} ({:?} mode)", r.events.len(), m.name, sc.criterion, sc.mode);
    println!(
        "start: D_f = {}, {} limits: {}",
        r.initial.moving_joints,
        if r.initial.artificial { "artificial" } else { "physical" },
        show_limits(&r.initial)
    );
    for s in &r.events {
        let e = s.event.unwrap();
        let what = match e {
            FailureEvent::Locked { joint, angle } => format!("J{joint} locked at {}°", num(deg(angle))),
            FailureEvent::FreeSwinging { joint, stop } => {
                format!("J{joint} free-swinging (stopped at {}°), locked at {}°", num(deg(stop)), num(deg(s.lock_angle.unwrap())))
            }
        };
        println!(
            "{what}: value {} vs threshold {} -> {}",
            num(s.value.unwrap()),
            num(s.threshold.unwrap()),
            if s.pass.unwrap() { "pass" } else { "FAIL" }
        );
        if let (Some(wi), Some(wa)) = (s.worst_within_limits, s.worst_without_limits) {
            println!("  worst case inside the limits in force {}; without artificial limits {}", num(wi), num(wa));
        }
        for w in &s.warnings {
            println!("  warning: {w}");
        }
        println!("  now D_f = {}, {} limits: {}", s.moving_joints, if s.artificial { "artificial" } else { "physical" }, show_limits(s));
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

/// Checks the sampling options and turns them into estimator options.
pub fn eval_options(s: &SampleArgs) -> Result<EvalOptions> {
    if s.samples < 100 {
        return Err(Error::invalid("--samples", "N", s.samples, "use at least 100 samples"));
    }
    check_length(s.length)?;
    if !(s.condition_cap.is_finite() && s.condition_cap >= 1.0) {
        return Err(Error::invalid("--condition-cap", "value", s.condition_cap, "must be a finite number ≥ 1"));
    }
    if !(s.tau_partial > 0.0 && s.tau_partial < s.tau_full && s.tau_full <= 1.0) {
        return Err(Error::invalid(
            "--tau-partial/--tau-full",
            "value",
            format!("{}/{}", s.tau_partial, s.tau_full),
            "need 0 < τ_P < τ_F ≤ 1",
        ));
    }
    Ok(EvalOptions {
        inv_length: s.length.map_or(1.0, |l| 1.0 / l),
        condition_cap: s.condition_cap,
        tau_full: s.tau_full,
        tau_partial: s.tau_partial,
        ..Default::default()
    })
}

/// The ranges of the moving joints: physical limits overridden by `--limits`.
pub fn joint_ranges(m: &Model, specs: &[String]) -> Result<Vec<JointRange>> {
    let mut ranges = m.physical_limits();
    for spec in specs {
        let (j, min, max) = parse_limits(spec)?;
        let i = m.check_moving(j, &format!("--limits {spec}"))?;
        let phys = m.joints[i].limits;
        let r = JointRange::from_degrees(min, max);
        if r.min < phys.min - 1e-9 || r.max > phys.max + 1e-9 {
            eprintln!("warning: --limits {spec}: outside joint {j}'s physical limits {:?}", phys.degrees());
        }
        ranges[i] = r;
    }
    Ok(ranges)
}

fn workspace(args: &WorkspaceArgs) -> Result<()> {
    let m = load_model(&args.model)?;
    let ranges = joint_ranges(&m, &args.limits)?;
    let opts = eval_options(&args.sampling)?;
    let progress = Progress::new("workspace", 3);
    let samples = JointSamples::new(m.chain_len, args.sampling.samples, args.sampling.seed);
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
        let mut v = serde_json::to_value(&r).map_err(|e| Error::Unreachable(e.to_string()))?;
        let o = v.as_object_mut().unwrap();
        o.insert("seed".into(), json!(args.sampling.seed));
        o.insert("model".into(), json!(m.name));
        o.insert(
            "limits_deg".into(),
            json!(ranges
                .iter()
                .zip(&m.joints)
                .map(|(r, j)| json!({"joint": j.number, "min": r.degrees()[0], "max": r.degrees()[1]}))
                .collect::<Vec<_>>()),
        );
        o.insert("convergence".into(), json!(conv));
        o.insert("reachable_volume_relative_change".into(), json!(v_change));
        o.insert("full_orientation_volume_relative_change".into(), json!(of_change));
        o.insert("seconds".into(), json!(elapsed));
        return print_json(&v);
    }
    println!(
        "model {} ({} moving joints), N = {}, seed {}, {} grid",
        m.name,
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
        let range = m.joints[m.check_moving(j, &format!("--lock {spec}"))?].limits;
        if !range.contains(deg.to_radians()) {
            eprintln!("warning: --lock {spec}: {deg}° lies outside joint {j}'s limits {:?}", range.degrees());
        }
        m = m.locked_at(j, deg.to_radians())?;
    }
    Ok(m)
}

/// Parses joint values for the moving joints of `m`.
fn joint_values(m: &Model, text: &str, what: &str) -> Result<Vec<f64>> {
    let q = parse_degrees(text, what)?;
    if q.len() != m.dof() {
        return Err(Error::invalid(what, "joint values", q.len(), format!("the model `{}` has {} moving joints", m.name, m.dof())));
    }
    Ok(q.iter().map(|d| d.to_radians()).collect())
}

fn rpy_degrees(iso: &kinfault::nalgebra::Isometry3<f64>) -> [f64; 3] {
    let (r, p, y) = iso.rotation.euler_angles();
    [r.to_degrees(), p.to_degrees(), y.to_degrees()]
}

fn model_show(args: &ModelArgs, as_json: bool) -> Result<()> {
    let m = load_model(args)?;
    let reach = kinfault::workspace::sampled_reach(&m, 20_000, 0);
    let joints: Vec<_> = m
        .joints
        .iter()
        .map(|j| {
            json!({"joint": j.number, "name": j.name, "axis": [j.axis.x, j.axis.y, j.axis.z],
                   "origin_xyz": j.origin.translation.vector.as_slice(),
                   "origin_rpy_deg": rpy_degrees(&j.origin),
                   "limits_deg": j.limits.degrees()})
        })
        .collect();
    let locked: Vec<_> = m.locked.iter().map(|l| json!({"joint": l.number, "name": l.name, "angle_deg": l.angle.to_degrees()})).collect();
    if as_json {
        return print_json(&json!({
            "name": m.name, "dof": m.dof(), "joints": joints, "locked": locked,
            "tool": {"xyz": m.tool.translation.vector.as_slice(), "rpy_deg": rpy_degrees(&m.tool)},
            "reach_m": reach, "link_length_sum_m": m.link_length_sum(),
        }));
    }
    println!("model {}  ({} moving joints)", m.name, m.dof());
    println!("{:>3}  {:<16} {:>22}  {:>24}  {:>18}", "J", "name", "axis", "origin xyz (m)", "limits (deg)");
    for j in &m.joints {
        let t = j.origin.translation.vector;
        println!(
            "{:>3}  {:<16} {:>22}  {:>24}  {:>18}",
            j.number,
            j.name,
            format!("[{}, {}, {}]", num(j.axis.x), num(j.axis.y), num(j.axis.z)),
            format!("[{}, {}, {}]", num(t.x), num(t.y), num(t.z)),
            format!("[{}, {}]", num(j.limits.degrees()[0]), num(j.limits.degrees()[1]))
        );
    }
    for l in &m.locked {
        println!("  J{} ({}) locked at {}°", l.number, l.name, num(l.angle.to_degrees()));
    }
    let t = m.tool.translation.vector;
    let rpy = rpy_degrees(&m.tool);
    println!("tool: xyz [{}, {}, {}] m, rpy [{}, {}, {}] deg", num(t.x), num(t.y), num(t.z), num(rpy[0]), num(rpy[1]), num(rpy[2]));
    println!("reach: {} m (largest of 20,000 random configurations; link-length sum {} m)", num(reach), num(m.link_length_sum()));
    Ok(())
}

fn fk(args: &FkArgs) -> Result<()> {
    let m = load_model(&args.model)?;
    let q = joint_values(&m, &args.q, "--q")?;
    let pose = forward_kinematics(&m, &q);
    let p = pose.translation.vector;
    let r = pose.rotation.to_rotation_matrix();
    let rows: Vec<[f64; 3]> = (0..3).map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]).collect();
    if args.json {
        return print_json(&json!({"position": [p.x, p.y, p.z], "rotation": rows, "rpy_deg": rpy_degrees(&pose)}));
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
            print_json(&json!({
                "position": [p.x, p.y, p.z],
                "rotation": (0..3).map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]).collect::<Vec<_>>(),
                "singular_values": ix.singular_values,
                "min_singular_value": ix.min_singular_value,
                "condition_number": ix.condition_number,
                "dexterity": ix.dexterity,
                "manipulability": ix.manipulability,
            }))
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
    let m = model::load(&a.model, a.tip.as_deref())?;
    let mut o = if a.quick { PaperOptions::quick() } else { PaperOptions::paper() };
    if let Some(n) = a.samples {
        if n < 100 {
            return Err(Error::invalid("--samples", "N", n, "use at least 100 samples"));
        }
        o.samples = n;
    }
    o.seed = a.seed;
    for (flag, value, slot) in [("--step", a.step, &mut o.step), ("--ckpi-step", Some(a.ckpi_step), &mut o.ckpi_step)] {
        if let Some(v) = value {
            if !(v.is_finite() && v > 0.0 && v <= 90.0) {
                return Err(Error::invalid(flag, "DEG", v, "must be a positive number of degrees up to 90"));
            }
            *slot = v.to_radians();
        }
    }
    o.transform = CostTransform::parse(&a.cost_transform)?;
    if a.tolerance_depth > 2 {
        return Err(Error::invalid("--tolerance-depth", "value", a.tolerance_depth, "the depth is 0, 1 or 2"));
    }
    o.tolerance_depth = a.tolerance_depth;
    let dir = std::path::Path::new(&a.out);
    if dir.exists() && !dir.is_dir() {
        return Err(Error::invalid("--out", "DIR", dir.display(), "exists and is not a folder"));
    }
    let progress = Progress::new("paper", 8);
    let phase = std::sync::Mutex::new(String::new());
    let r = paper::run(&m, &o, &|p: &str, step: &str| {
        let mut last = phase.lock().expect("progress lock");
        if *last != p {
            if !last.is_empty() {
                progress.inc();
            }
            *last = p.to_string();
        }
        progress.set_message(&format!("{p} ({step})"));
    });
    progress.finish();
    let r = r?;
    let written = report::write_paper(&r, dir)?;
    if a.json {
        return print_json(&paper_summary_json(&r, dir));
    }
    println!(
        "{} on {}: N = {}, Δq = {}° (CKPI {}°), seed {}, {} threads",
        if o.quick { "paper --quick" } else { "paper" },
        m.name,
        o.samples,
        num(o.step.to_degrees()),
        num(o.ckpi_step.to_degrees()),
        o.seed,
        r.settings.threads
    );
    println!(
        "{:<34} {:<10} {}",
        "case",
        "time (s)",
        m.joints.iter().map(|j| format!("{:>12}", format!("J{}", j.number))).collect::<String>()
    );
    for c in &r.limit_cases {
        let label = format!("Fig. {} {} {}", c.figure, c.criterion, format!("{:?}", c.mode).to_lowercase());
        match c.outcome.ok() {
            Some(res) => {
                let cells: String = res.joints.iter().map(|j| format!("{:>12}", show_range(j.limits_deg, j.full_range))).collect();
                println!("{label:<34} {:<10.1} {cells}", c.outcome.seconds);
                if let Some(p) =
                    res.joints.first().and_then(|j| j.paper_limits_deg).map(|_| res.joints.iter().map(|j| j.paper_limits_deg.unwrap()))
                {
                    let cells: String = p.map(|l| format!("{:>12}", show_range(l, l == [-180.0, 180.0]))).collect();
                    println!("{:<34} {:<10} {cells}", "  paper", "");
                }
            }
            None => println!("{label:<34} {:<10.1} error: {}", c.outcome.seconds, c.outcome.error.as_deref().unwrap_or("")),
        }
    }
    match (r.coping.ok(), &r.coping.error) {
        (Some(c), _) => {
            for e in &c.events {
                let extra = match e.worst_without_limits {
                    Some(w) => format!(" (without artificial limits: {})", num(w)),
                    None => String::new(),
                };
                let what = if e.kind == "locked" {
                    format!("J{} locks at {}° (its worst angle inside the limits in force)", e.joint, num(e.lock_angle_deg))
                } else {
                    format!("J{} swings free (stopped at {}°), locked at {}°", e.joint, num(e.event_angle_deg), num(e.lock_angle_deg))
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
            l.peak_angles_deg.iter().map(|a| num(*a)).collect::<Vec<_>>().join("°, ")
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

fn show_range(l: [f64; 2], full: bool) -> String {
    if full {
        "full".into()
    } else if (l[0] + l[1]).abs() < 1e-9 {
        format!("±{}", num(l[1]))
    } else {
        format!("[{},{}]", num(l[0]), num(l[1]))
    }
}

fn paper_summary_json(r: &PaperResults, dir: &std::path::Path) -> serde_json::Value {
    json!({
        "out": dir.display().to_string(),
        "settings": r.settings,
        "limit_cases": r.limit_cases.iter().map(|c| json!({
            "figure": c.figure, "criterion": c.criterion, "mode": c.mode, "status": c.outcome.status, "error": c.outcome.error,
            "seconds": c.outcome.seconds,
            "limits_deg": c.outcome.ok().map(|res| res.joints.iter().map(|j| json!({"joint": j.joint, "limits": j.limits_deg, "full_range": j.full_range, "paper": j.paper_limits_deg})).collect::<Vec<_>>()),
        })).collect::<Vec<_>>(),
        "coping": r.coping.ok().map(|c| c.events.iter().map(|e| json!({"joint": e.joint, "kind": e.kind, "lock_angle_deg": e.lock_angle_deg,
            "value": e.value, "threshold": e.threshold, "pass": e.pass, "worst_without_limits": e.worst_without_limits})).collect::<Vec<_>>()),
        "tolerance": r.tolerance.as_ref().and_then(|t| t.ok()).map(|m| json!({"criterion": m.criterion, "depth": m.depth,
            "single_survival_with_limits": m.with_limits.single_survival, "single_survival_without_limits": m.without_limits.single_survival,
            "double_survival_with_limits": m.with_limits.double_survival, "double_survival_without_limits": m.without_limits.double_survival})),
        "lock_analysis": r.lock_analysis.ok().map(|l| json!({"joint": l.joint, "peak_ckpi": l.peak_ckpi, "peak_angles_deg": l.peak_angles_deg})),
        "total_seconds": r.total_seconds,
    })
}

fn planning_settings<'a>(p: &PlanningArgs, samples: &'a JointSamples, sampling: &SampleArgs) -> Result<SweepSettings<'a>> {
    Ok(SweepSettings {
        samples,
        step: step_radians(p.step)?,
        eval: eval_options(sampling)?,
        transform: CostTransform::parse(&p.cost_transform)?,
    })
}

fn threshold_cmd(a: &ThresholdArgs) -> Result<()> {
    let m = load_model(&a.model)?;
    let reqs: Vec<Criterion> = a.requirements.iter().map(|r| Criterion::parse(r)).collect::<Result<_>>()?;
    let samples = JointSamples::new(m.chain_len, a.sampling.samples, a.sampling.seed);
    let s = planning_settings(&a.planning, &samples, &a.sampling)?;
    let progress = Progress::new("threshold", m.dof() as u64);
    let r = derive_ckpi_threshold(&m, &reqs, &s, &SweepCache::new(), &progress_fn(&progress));
    progress.finish();
    let r = r?;
    if a.json {
        return print_json(&r);
    }
    println!(
        "CKPI threshold implied by {} on {} (Δq = {}°, N = {})",
        r.requirements.join(" and "),
        m.name,
        num(a.planning.step),
        samples.len()
    );
    println!("  raw CI_j ≥ {}   normalised m·CI_j ≥ {}", num(r.ckpi_threshold), num(r.normalized_threshold));
    println!(
        "  attained with J{} locked at {}° ({} of {} locked-failure conditions meet every requirement)",
        r.attained_at.joint,
        num(r.attained_at.angle_deg),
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
    let criterion = Criterion::parse(&a.task.criterion)?;
    let mode = Mode::parse(&a.task.mode)?;
    if !(a.tolerance.is_finite() && a.tolerance >= 0.0) {
        return Err(Error::invalid("--tolerance", "DEG", a.tolerance, "must be a non-negative number of degrees"));
    }
    let samples = JointSamples::new(m.chain_len, a.sampling.samples, a.sampling.seed);
    let s = planning_settings(&a.planning, &samples, &a.sampling)?;
    let o = ToleranceOptions {
        criterion,
        mode,
        depth: a.depth,
        tolerance: a.tolerance.to_radians(),
        max_iterations: 10,
        tie_tolerance: kinfault::freeswing::TIE_TOLERANCE,
    };
    let progress = Progress::new("tolerance", 2 * m.dof() as u64);
    let t0 = Instant::now();
    let r = tolerance_map(&m, &o, &s, &SweepCache::new(), &progress_fn(&progress));
    progress.finish();
    let r = r?;
    if let Some(dir) = &a.out {
        let written = report::write_tolerance(&r, &m.name, std::path::Path::new(dir))?;
        eprintln!("wrote {} files to {dir}", written.len());
    }
    if a.json {
        return print_json(&r);
    }
    print_tolerance(&r, &m.name, t0.elapsed().as_secs_f64());
    Ok(())
}

fn print_tolerance(r: &ToleranceMap, model: &str, seconds: f64) {
    let kind = |k: FailureKind| if k == FailureKind::Locked { "locked" } else { "free" };
    let mode = format!("{:?}", r.mode).to_lowercase();
    println!("failure-tolerance map of {model} for {} ({mode} mode, depth {}, Δq = {}°)", r.criterion, r.depth, num(r.step_deg));
    for (label, run) in [("with artificial limits", &r.with_limits), ("without artificial limits", &r.without_limits)] {
        let double = run.double_survival.map(|d| format!(", double failures {:.1} %", 100.0 * d)).unwrap_or_default();
        println!("{label}: single failures survived {:.1} %{double}", 100.0 * run.single_survival);
        if let Some(e) = &run.prevention_error {
            println!("  prevention could not be solved (physical limits used): {e}");
        }
        let weakest: Vec<String> = run.weakest_joints.iter().take(3).map(|(j, n)| format!("J{j} ({n} failing sequences)")).collect();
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
            num(f.lock_angle_deg),
            num(f.value),
            if f.pass { "pass" } else { "FAIL" }
        );
    }
    println!("{} sweeps evaluated, {} reused; {seconds:.1} s", r.sweeps_evaluated, r.sweeps_reused);
}
