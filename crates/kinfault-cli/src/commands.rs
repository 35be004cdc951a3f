//! One function per subcommand.

use crate::args::{parse_degrees, parse_limits, parse_lock, Cli, Command, FkArgs, IndicesArgs, ModelAction, ModelArgs, SampleArgs, WorkspaceArgs};
use crate::output::{num, print_json, Progress};
use kinfault::model::JointRange;
use kinfault::sampling::JointSamples;
use kinfault::workspace::{convergence, ConvergencePoint, EvalOptions, Evaluator};
use std::time::Instant;
use kinfault::error::{Error, Result};
use kinfault::indices::{local_indices, scale_linear_rows};
use kinfault::kinematics::{forward_kinematics, jacobian};
use kinfault::model::{self, Model};
use serde_json::json;
use std::io::BufRead;

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Model { action: ModelAction::Show { model, json } } => model_show(&model, json),
        Command::Fk(a) => fk(&a),
        Command::Indices(a) => indices(&a),
        Command::Workspace(a) => workspace(&a),
    }
}

/// Checks the sampling options and turns them into estimator options.
pub fn eval_options(s: &SampleArgs) -> Result<EvalOptions> {
    if s.samples < 100 {
        return Err(Error::invalid("--samples", "N", s.samples, "use at least 100 samples"));
    }
    if let Some(l) = s.length {
        if !(l.is_finite() && l > 0.0) {
            return Err(Error::invalid("--length", "L", l, "must be a positive length in metres"));
        }
    }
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
        if b == 0.0 { (a - b).abs() } else { ((b - a) / b).abs() }
    };
    let v_change = settled(|c| c.reachable_volume_m3);
    let of_change = settled(|c| c.full_orientation_volume_m3);
    if args.json {
        let mut v = serde_json::to_value(&r).map_err(|e| Error::Unreachable(e.to_string()))?;
        let o = v.as_object_mut().unwrap();
        o.insert("seed".into(), json!(args.sampling.seed));
        o.insert("model".into(), json!(m.name));
        o.insert("limits_deg".into(), json!(ranges.iter().zip(&m.joints).map(|(r, j)| json!({"joint": j.number, "min": r.degrees()[0], "max": r.degrees()[1]})).collect::<Vec<_>>()));
        o.insert("convergence".into(), json!(conv));
        o.insert("reachable_volume_relative_change".into(), json!(v_change));
        o.insert("full_orientation_volume_relative_change".into(), json!(of_change));
        o.insert("seconds".into(), json!(elapsed));
        return print_json(&v);
    }
    println!("model {} ({} moving joints), N = {}, seed {}, {} grid", m.name, m.dof(), r.samples, args.sampling.seed, if r.axisymmetric { "axisymmetric (r, h)" } else { "3-D" });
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
    println!("  volume grid: cell {} m, {} occupied cells ({:.1} % boundary); orientation grid: cell {} m, {} bins", num(r.cell_size_m), r.occupied_cells, 100.0 * r.boundary_cell_fraction, num(r.orientation_cell_size_m), r.orientation_bins);
    println!("  convergence (N: W_P, W_OF, s̄_G, k̄_G):");
    for c in &conv {
        println!("    {:>9}: {:>12} {:>12} {:>10} {:>10}", c.samples, num(c.reachable_volume_m3), num(c.full_orientation_volume_m3), num(c.min_singular_value_mean), num(c.condition_number_mean));
    }
    println!("  W_P changed {:.2} % and W_OF {:.2} % from N/2 to N; evaluation took {:.3} s", 100.0 * v_change, 100.0 * of_change, elapsed);
    Ok(())
}

/// Loads the model and applies `--lock`.
pub fn load_model(args: &ModelArgs) -> Result<Model> {
    let mut m = model::load(&args.model, args.tip.as_deref())?;
    for spec in &args.locks {
        let (j, deg) = parse_lock(spec)?;
        m.check_moving(j, &format!("--lock {spec}"))?;
        let range = m.joints[m.moving_index(j).unwrap()].limits;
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
        return Err(Error::invalid(
            what,
            "joint values",
            q.len(),
            format!("the model `{}` has {} moving joints", m.name, m.dof()),
        ));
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
    let locked: Vec<_> =
        m.locked.iter().map(|l| json!({"joint": l.number, "name": l.name, "angle_deg": l.angle.to_degrees()})).collect();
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
    if let Some(l) = args.length {
        if !(l.is_finite() && l > 0.0) {
            return Err(Error::invalid("--length", "L", l, "must be a positive length in metres"));
        }
    }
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
