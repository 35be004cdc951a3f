//! The point-wise reference volumes of docs/ESTIMATORS.md ("Inverse kinematics at the cells'
//! centres"): W_P, W_OP and W_OF from random points and random orientations, no grid.
//!
//! `cargo run --release -p kinfault --example pointwise_reference -- MODEL [J=DEG] HALF_WIDTH POINTS K`
//! e.g. `-- ssrms-5m 4=90 11.2 8000 100` (J4 locked at 90°; W_OP too, all K orientations tried).

use kinfault::workspace::pointwise::{pointwise_volumes, PointwiseOptions};
use kinfault::JointNumber;

const USAGE: &str = "usage: pointwise_reference MODEL [J=DEG] HALF_WIDTH POINTS K";

/// A lock: joint number, degrees.
type Lock = (usize, f64);

/// The model, the lock and the options from the arguments, or None.
fn parse(args: &[String]) -> Option<(String, Option<Lock>, PointwiseOptions)> {
    let (spec, mut rest) = args.split_first()?;
    let lock = match rest.first().and_then(|a| a.split_once('=')) {
        Some((j, deg)) => {
            rest = &rest[1..];
            Some((j.parse().ok()?, deg.parse().ok()?))
        }
        None => None,
    };
    match rest {
        [h, n, k] => {
            let opts = PointwiseOptions {
                half_width: h.parse().ok()?,
                points: n.parse().ok()?,
                orientations: k.parse().ok()?,
                partial: true,
                ..Default::default()
            };
            Some((spec.clone(), lock, opts))
        }
        _ => None,
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some((spec, lock, opts)) = parse(&args) else {
        eprintln!("{USAGE}");
        std::process::exit(2);
    };
    if let Err(e) = run(&spec, lock, &opts) {
        eprintln!("error: {e}");
        std::process::exit(2);
    }
}

fn run(spec: &str, lock: Option<Lock>, opts: &PointwiseOptions) -> kinfault::Result<()> {
    let mut model = kinfault::model::load(spec, None)?;
    if let Some((j, deg)) = lock {
        model = model.locked_at(JointNumber(j), deg.to_radians())?;
    }
    let r = pointwise_volumes(&model, opts)?;
    println!("{} of {} points in W_P", r.in_reach, opts.points);
    println!("W_P  = {:.4} ± {:.4} m³", r.reachable_m3, r.reachable_se_m3);
    println!("W_OP = {:.4} ± {:.4} m³ (at least half of K = {} orientations)", r.partial_m3, r.partial_se_m3, opts.orientations);
    println!("W_OF = {:.4} ± {:.4} m³ (all of them)", r.full_m3, r.full_se_m3);
    Ok(())
}
