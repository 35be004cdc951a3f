//! Sweeps, CKPI, artificial limits, free-swinging treatment and the coping strategy.

mod common;
use common::{example, shell};
use kinfault::ckpi::{ckpi, CostTransform};
use kinfault::criterion::Criterion;
use kinfault::freeswing::{choose_lock_angle, optimal_lock_angle};
use kinfault::limits::{admissible_runs, artificial_limits, artificial_limits_traced};
use kinfault::model::{preset, Model};
use kinfault::sampling::JointSamples;
use kinfault::settings::{Method, Mode, PreventionSettings, Settings, Task};
use kinfault::strategy::{cope, Scenario};
use kinfault::sweep::{sweep, sweep_angles, Invariance, SweepQuery};
use kinfault::workspace::{EvalOptions, Evaluator};
use kinfault::JointNumber;
use kinfault::JointRange;
use std::path::Path;

#[test]
fn sweep_angles_cover_one_turn_once() {
    let a = sweep_angles(JointRange::from_degrees(-180.0, 180.0), 1f64.to_radians());
    assert_eq!(a.len(), 360);
    let b = sweep_angles(JointRange::from_degrees(-79.0, 79.0), 1f64.to_radians());
    assert_eq!(b.len(), 159);
    assert!((b[158].to_degrees() - 79.0).abs() < 1e-9);
    // The zero position is exactly zero (not −π plus 180 rounded steps).
    for step in [1.0f64, 3.0, 7.5] {
        let c = sweep_angles(JointRange::from_degrees(-180.0, 180.0), step.to_radians());
        assert!(c.contains(&0.0), "step {step}°");
        assert!(c.iter().all(|a| *a == 0.0 || a.abs() > 1e-9));
    }
}

/// Degrees of a sweep's angles, rounded to 1e-9°.
fn grid_deg(range: JointRange, step_deg: f64) -> Vec<f64> {
    sweep_angles(range, step_deg.to_radians()).iter().map(|a| (a.to_degrees() * 1e9).round() / 1e9).collect()
}

#[test]
fn sweep_grids_are_the_multiples_of_the_step_inside_the_range() {
    // A URDF limit of ±2.9667 rad (±169.98°): round angles, 0 among them, no endpoint.
    let urdf = JointRange { min: -2.9667, max: 2.9667 };
    let g = grid_deg(urdf, 3.0);
    assert_eq!(g.len(), 113);
    assert_eq!((g[0], g[112]), (-168.0, 168.0));
    assert!(g.contains(&0.0) && g.iter().all(|a| (a / 3.0 - (a / 3.0).round()).abs() < 1e-9), "{g:?}");
    assert!(g.windows(2).all(|w| (w[1] - w[0] - 3.0).abs() < 1e-9));
    // A range that starts on the grid keeps q_min + j·Δq, and stops at the last multiple.
    assert_eq!(grid_deg(JointRange::from_degrees(0.0, 100.0), 3.0).last(), Some(&99.0));
    assert_eq!(grid_deg(JointRange::from_degrees(-101.0, 101.0), 3.0)[..2], [-99.0, -96.0]);
    // A range holding no multiple is swept at its ends; a single angle once.
    assert_eq!(grid_deg(JointRange::from_degrees(0.2, 0.8), 1.0), vec![0.2, 0.8]);
    assert_eq!(grid_deg(JointRange::from_degrees(0.5, 0.5), 1.0), vec![0.5]);
    // One turn: the end that repeats the start is dropped only when both are on the grid.
    let turn = JointRange::from_degrees(-180.0, 180.0);
    assert_eq!(grid_deg(turn, 7.5).len(), 48);
    let g7 = grid_deg(turn, 7.0);
    assert_eq!((g7.len(), g7[0], g7[50]), (51, -175.0, 175.0));
}

#[test]
fn a_constant_ckpi_threshold_reads_on_the_papers_scale_at_any_step() {
    use kinfault::ckpi::{ckpi, CostTransform, PAPER_ANGLES};
    let table = |m: usize| (0..m).map(|j| [1.0 + j as f64, 2.0, 0.5 + (j % 7) as f64, 1.0, 3.0, 1.0 + (j % 3) as f64]).collect::<Vec<_>>();
    // At the paper's m = 120 the value a `ckpi:X` is compared with is CI_j itself, bit for bit…
    let c = ckpi(&table(120), CostTransform::Reciprocal);
    assert_eq!(c.paper_scale, c.ci);
    // …and at any other m it is m·CI_j/120, whose mean is 1/120 whatever m is.
    for m in [40, 360] {
        let c = ckpi(&table(m), CostTransform::Reciprocal);
        for j in 0..m {
            assert!((c.paper_scale[j] - c.normalized[j] / PAPER_ANGLES).abs() < 1e-15);
        }
        let mean = c.paper_scale.iter().sum::<f64>() / m as f64;
        assert!((mean - 1.0 / PAPER_ANGLES).abs() < 1e-12, "m = {m}: mean {mean}");
    }
}

#[test]
fn sweep_follows_the_locked_elbow_thin_shell() {
    let m = example("spherical-6r.toml");
    let s = JointSamples::new(6, 100_000, 1);
    let sw = sweep(&query(&m, 3, &s, &EvalOptions::volume_only()), JointRange::from_degrees(-90.0, 90.0), 30f64.to_radians()).unwrap();
    for (a, r) in sw.angles.iter().zip(&sw.results) {
        let rho = (1.64 + 1.6 * a.sin()).sqrt();
        let exact = shell(rho - 0.3, rho + 0.3);
        assert!((r.reachable_volume_m3 / exact - 1.0).abs() < 0.05, "{}°: {} vs {exact}", a.to_degrees(), r.reachable_volume_m3);
    }
}

#[test]
fn entropy_method_on_a_hand_computed_table() {
    // Two angles, sub-indices: W_P varies, the others constant except k̄_G (a cost).
    let x = [[1.0, 2.0, 0.5, 0.1, 10.0, 3.0], [3.0, 2.0, 0.5, 0.1, 20.0, 3.0]];
    let c = ckpi(&x, CostTransform::Reciprocal);
    // W_P: P = (1/4, 3/4); e = -(1/4 ln 1/4 + 3/4 ln 3/4)/ln 2.
    let e0 = -(0.25f64 * 0.25f64.ln() + 0.75 * 0.75f64.ln()) / 2f64.ln();
    assert!((c.entropy[0] - e0).abs() < 1e-12);
    // k̄_G reciprocal: (0.1, 0.05) -> P = (2/3, 1/3).
    let e4 = -((2.0f64 / 3.0) * (2.0f64 / 3.0).ln() + (1.0 / 3.0) * (1.0f64 / 3.0).ln()) / 2f64.ln();
    assert!((c.entropy[4] - e4).abs() < 1e-12);
    let (g0, g4) = (1.0 - e0, 1.0 - e4);
    assert!((c.weights[0] - g0 / (g0 + g4)).abs() < 1e-12);
    assert!((c.weights[4] - g4 / (g0 + g4)).abs() < 1e-12);
    for h in [1, 2, 3, 5] {
        assert_eq!(c.weights[h], 0.0, "constant sub-index {h} must weigh 0");
    }
    let ci0 = c.weights[0] * 0.25 + c.weights[4] * (2.0 / 3.0);
    assert!((c.ci[0] - ci0).abs() < 1e-12);
    assert!((c.weights.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    assert!((c.ci.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    assert!((c.normalized[0] - 2.0 * ci0).abs() < 1e-12);
    // All constant: CI = 1/m.
    let flat = ckpi(&[[1.0; 6], [1.0; 6], [1.0; 6]], CostTransform::Reciprocal);
    assert!(flat.ci.iter().all(|&v| (v - 1.0 / 3.0).abs() < 1e-15));
}

#[test]
fn ckpi_of_a_real_sweep_sums_to_one() {
    let m = preset("ssrms-5m").unwrap();
    let s = JointSamples::new(7, 5_000, 2);
    let sw = sweep(&query(&m, 4, &s, &EvalOptions::default()), JointRange::from_degrees(-180.0, 180.0), 30f64.to_radians()).unwrap();
    for t in [CostTransform::Reciprocal, CostTransform::Flip] {
        let c = sw.ckpi(t);
        assert!((c.weights.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!((c.ci.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn runs_wrap_only_for_one_turn() {
    let ok = [true, true, false, true, true, true, false, true];
    assert_eq!(admissible_runs(&ok, false), vec![(0, 2), (3, 3), (7, 1)]);
    assert_eq!(admissible_runs(&ok, true), vec![(3, 3), (7, 3)]);
}

#[test]
fn worst_inside_respects_the_range_the_direction_and_ties() {
    let angles = [-2.0, -1.0, 0.0, 1.0, 2.0];
    let values = [0.1, 0.5, 0.3, 0.3, 0.9];
    let inner = JointRange::new(-1.5, 1.5);
    let benefit = Criterion::parse("volume:1").unwrap();
    let cost = Criterion::parse("condition_number_mean:10").unwrap();
    assert!(cost.is_cost() && !benefit.is_cost());
    // Lowest benefit inside: −2 (0.1) is outside; of the two 0.3s the first.
    assert_eq!(benefit.worst_inside(&angles, &values, inner), Some(2));
    assert_eq!(benefit.worst_inside(&angles, &values, JointRange::new(-3.0, 3.0)), Some(0));
    // Highest cost inside.
    assert_eq!(cost.worst_inside(&angles, &values, inner), Some(1));
    assert_eq!(cost.worst_inside(&angles, &values, JointRange::new(5.0, 6.0)), None);
}

/// A sweep of `joint` over the physical limits of the others.
fn query<'a>(m: &'a Model, joint: usize, samples: &'a JointSamples, eval: &'a EvalOptions) -> SweepQuery<'a> {
    // The ranges live as long as the model: a leaked vector is fine in a test.
    let ranges: &'a [JointRange] = Box::leak(m.physical_limits().into_boxed_slice());
    SweepQuery { model: m, ranges, joint: JointNumber(joint), samples, eval }
}

/// The artificial limits of `m` for `spec` at Δq = ν = `step` degrees, on `n` samples of `seed`.
fn limits(
    m: &Model,
    spec: &str,
    mode: Mode,
    method: Method,
    step: f64,
    n: usize,
    seed: u64,
) -> kinfault::Result<kinfault::limits::LimitsResult> {
    let task = Task::new(Criterion::parse(spec).unwrap(), mode);
    let prevention = PreventionSettings { method, tolerance: step.to_radians(), max_iterations: 10 };
    artificial_limits(m, &task, &prevention, &Settings { samples: n, seed, step: step.to_radians(), ..Default::default() })
}

#[test]
fn volume_limits_on_ssrms_5m() {
    let m = preset("ssrms-5m").unwrap();
    let r = limits(&m, "volume:1500", Mode::Release, Method::Auto, 3.0, 30_000, 3).unwrap();
    assert_eq!(r.method, Method::SinglePass);
    for j in &r.joints {
        if j.joint == JointNumber(1) || j.joint == JointNumber(7) {
            assert!(j.full_range, "J{} must keep its full range", j.joint);
            assert_ne!(j.invariance, Invariance::None);
        }
        // Inside the limits every angle meets the threshold; the next step outside fails.
        for (a, v) in j.angles.iter().zip(&j.values) {
            if j.limits.contains(*a) {
                assert!(*v >= 1500.0, "J{} at {}°: {v}", j.joint, a.to_degrees());
            }
        }
        if !j.full_range {
            let step = 3f64.to_radians();
            for edge in [j.limits.min - step, j.limits.max + step] {
                if let Some(k) = j.angles.iter().position(|a| (a - edge).abs() < 1e-9) {
                    assert!(j.values[k] < 1500.0);
                }
            }
        }
    }
    // J2 and J4 are limited, symmetrically about zero.
    for n in [2usize, 4] {
        let l = r.limits[n - 1];
        assert!(l.width() < std::f64::consts::TAU * 0.9);
        assert!((l.min + l.max).abs() <= 2.0 * 3f64.to_radians() + 1e-9, "J{n}: {:?}", l.degrees());
    }
    // J6 keeps its full range, which holds both of its structurally singular locks (±90°,
    // four parallel pitch axes): the note names both bands. J2's and J4's limits stop short
    // of theirs.
    let note = |n: usize| r.joints[n - 1].singular_note.clone();
    let j6 = note(6).expect("J6's note");
    assert!(j6.contains("bands") && j6.contains("-90.0000°") && j6.contains(" 90.0000°"), "{j6}");
    assert_eq!((note(2), note(4)), (None, None));
    // Where Table 3 says one pass is exact, the iteration agrees with it.
    let it = limits(&m, "volume:1500", Mode::Release, Method::Iterative, 3.0, 30_000, 3).unwrap();
    assert_eq!(it.limits, r.limits);
    assert_eq!(it.converged, Some(true));
    assert_eq!(it.iterations, 2);
    // Ratio and maintain cases converge in a few passes.
    for (spec, mode) in [("volume-ratio:0.4", Mode::Release), ("volume:1500", Mode::Maintain)] {
        let r = limits(&m, spec, mode, Method::Auto, 3.0, 30_000, 3).unwrap();
        assert_eq!(r.method, Method::Iterative);
        // The ratio case oscillates with shrinking amplitude (V̂ moves with the limits).
        assert!(r.iterations <= 8, "{spec} {mode:?}: {} passes", r.iterations);
    }
}

/// On this preset, maintaining the limits of J2 and J4 leaves no lock angle of J3 with 40 % of
/// the normal volume: the iteration must stop with the joint, its best value and a suggestion.
#[test]
fn maintain_ratio_reports_the_infeasible_joint() {
    let m = preset("ssrms-5m").unwrap();
    match limits(&m, "volume-ratio:0.4", Mode::Maintain, Method::Auto, 3.0, 30_000, 3) {
        Ok(r) => assert!(r.iterations <= 8),
        Err(e) => {
            let e = e.to_string();
            assert!(e.contains("joint 3") && e.contains("best value") && e.contains("suggested threshold"), "{e}");
        }
    }
}

#[test]
fn unreachable_threshold_is_a_clear_error() {
    let m = preset("ssrms-5m").unwrap();
    let e = limits(&m, "volume:1e9", Mode::Release, Method::Auto, 10.0, 5_000, 3).unwrap_err().to_string();
    assert!(e.contains("best value") && e.contains("suggested threshold"), "{e}");
}

/// An unsolvable case still gives every joint's curve of the pass that stopped, with the best
/// lock of each joint no angle of which meets the criterion; the error is the untraced one.
#[test]
fn unsolved_limits_keep_every_joint_curve() {
    let m = preset("ssrms-5m").unwrap();
    let task = Task::new(Criterion::parse("volume:1e9").unwrap(), Mode::Release);
    let prevention = PreventionSettings { method: Method::Auto, tolerance: 10f64.to_radians(), max_iterations: 10 };
    let s = Settings { samples: 5_000, seed: 3, step: 10f64.to_radians(), ..Default::default() };
    let (e, unsolved) = artificial_limits_traced(&m, &task, &prevention, &s).unwrap_err();
    assert_eq!(e.to_string(), artificial_limits(&m, &task, &prevention, &s).unwrap_err().to_string());
    let u = unsolved.expect("an unreachable threshold leaves a trace");
    assert_eq!(u.pass, 1);
    assert_eq!(u.joints.len(), m.dof(), "every joint is swept");
    assert_eq!(u.unreachable.len(), m.dof(), "no joint reaches 1e9 m³");
    for (j, b) in u.joints.iter().zip(&u.unreachable) {
        assert_eq!(j.joint, b.joint);
        assert!(j.runs.is_empty() && !j.full_range);
        let best = j.values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(b.value, best, "J{}: the best value of its curve", j.joint);
        assert!(b.value < b.threshold && b.threshold == 1e9);
    }
}

#[test]
fn invariant_joint_ties_everywhere_and_keeps_its_stop_angle() {
    let m = preset("ssrms-5m").unwrap();
    let stop = 37f64.to_radians();
    let c = Criterion::parse("volume").unwrap();
    let s = Settings { samples: 5_000, seed: 4, tie_tolerance: 1e-9, ..Default::default() };
    let r = optimal_lock_angle(&m, &m.physical_limits(), JointNumber(1), stop, &c, &s).unwrap();
    assert_eq!(r.tied.len(), 360);
    assert!((r.lock_angle - stop).abs() < 1e-9);
    // Nearest in travel among ties.
    let (k, _) = choose_lock_angle(&[-1.0, 0.5, 2.0], (&[3.0, 3.0, 3.0], None), 1.9, false, 0.0, &[]).unwrap();
    assert_eq!(k, 2);
    // An excluded angle (a structural-singularity band) is never chosen, even as the best.
    let (k, tied) = choose_lock_angle(&[-1.0, 0.5, 2.0], (&[3.0, 9.0, 3.0], None), 0.5, false, 0.0, &[false, true, false]).unwrap();
    assert_eq!((k, tied), (0, vec![0, 2]));
    // An empty sweep, or one with every angle excluded, has no choice, rather than a panic.
    assert!(choose_lock_angle(&[], (&[], None), 0.0, false, 0.0, &[]).is_none());
    assert!(choose_lock_angle(&[0.0], (&[1.0], None), 0.0, false, 0.0, &[true]).is_none());
}

/// Two angles tie when the difference of their values is within two jackknife standard errors
/// of that difference, and then the one nearer the stop wins; replicates that move together
/// (common random numbers) make even a small difference significant.
#[test]
fn angles_tie_within_the_noise_of_their_difference() {
    let angles = [-1.0, 0.5, 2.0];
    let values = [3.0, 3.1, 2.0];
    // Replicates: angle 0 and 1 move independently by ±0.2 (their difference's error ≈ 0.2).
    let loose: Vec<Vec<f64>> = (0..10).map(|g| vec![3.0 + if g % 2 == 0 { 0.2 } else { -0.2 }, 3.1, 2.0]).collect();
    let (k, tied) = choose_lock_angle(&angles, (&values, Some(&loose)), -0.9, false, 0.0, &[]).unwrap();
    assert_eq!((k, tied), (0, vec![0, 1]));
    // The same spread, shared by both angles: the difference is exact, and 3.1 wins alone.
    let paired: Vec<Vec<f64>> = (0..10).map(|g| [3.0, 3.1, 2.0].map(|v| v + if g % 2 == 0 { 0.2 } else { -0.2 }).to_vec()).collect();
    let (k, tied) = choose_lock_angle(&angles, (&values, Some(&paired)), -0.9, false, 0.0, &[]).unwrap();
    assert_eq!((k, tied), (1, vec![1]));
}

/// ŝ_G is smallest where the arm is uniformly bad: minimised as a cost over ssrms-5m's J6, its
/// unconstrained optimum is the structurally singular lock at ±90° (four parallel pitch axes).
/// The treatment leaves the band out and says so.
#[test]
fn a_free_swinging_joint_is_never_locked_in_a_structural_singularity_band() {
    let m = preset("ssrms-5m").unwrap();
    let s = Settings { samples: 3000, seed: 3, step: 3f64.to_radians(), ..Default::default() };
    for spec in ["min-singular-value-std", "ckpi"] {
        let c = Criterion::parse(spec).unwrap();
        let r = optimal_lock_angle(&m, &m.physical_limits(), JointNumber(6), 30f64.to_radians(), &c, &s).unwrap();
        let x = r.excluded_optimum.as_ref().expect("the unconstrained optimum lies in the band");
        assert!((x.lock_angle.to_degrees().abs() - 90.0).abs() < 6.6, "{spec}: {x:?}");
        let index = |a: f64| r.angles.iter().position(|&b| b == a).unwrap();
        assert!(!r.singular[index(r.lock_angle)] && r.tied.iter().all(|&t| !r.singular[index(t)]), "{spec}");
        assert!(r.singular.iter().any(|&b| b) && !r.singular_everywhere);
        let v = serde_json::to_value(&r).unwrap();
        assert!(v["singular"].is_array() && v["excluded_optimum"]["lock_angle_deg"].is_number(), "{spec}");
    }
}

#[test]
fn paper_scenario_runs_end_to_end() {
    let m = preset("ssrms-5m").unwrap();
    let text = "criterion = \"ckpi:0.006\"\nmode = \"release\"\nstep = 15.0\n[[events]]\nkind = \"locked\"\njoint = 2\nangle = -15.0\n[[events]]\nkind = \"free-swinging\"\njoint = 6\nstop = 30.0\n";
    let sc = Scenario::from_toml(text, Path::new("s.toml"), &m).unwrap();
    let r = cope(&m, &sc, &Settings { samples: 4_000, seed: 5, ..Default::default() }).unwrap();
    assert!(r.initial.artificial_limits);
    assert_eq!(r.events.len(), 2);
    assert_eq!(r.events[0].after.moving_joints, 6);
    assert!(!r.events[0].after.artificial_limits, "D_f = 6 releases the limits");
    assert_eq!(r.events[1].after.moving_joints, 5);
    assert!(r.events[1].outcome.value.is_finite());
    let first = &r.events[0].outcome;
    assert!(first.worst_without_limits.unwrap() <= first.worst_within_limits.unwrap());
}

#[test]
fn scenario_validation_names_the_event() {
    let m = preset("ssrms-5m").unwrap();
    let head = "criterion = \"volume:1500\"\nmode = \"release\"\nstep = 3.0\n";
    let cases = [
        ("[[events]]\nkind = \"locked\"\njoint = 2\nangle = 0.0\ncolour = 1\n", "colour"),
        (
            "[[events]]\nkind = \"locked\"\njoint = 2\nangle = 0.0\n[[events]]\nkind = \"free-swinging\"\njoint = 2\nstop = 1.0\n",
            "already failed",
        ),
        ("[[events]]\nkind = \"locked\"\njoint = 9\nangle = 0.0\n", "joints 1 to 7"),
        ("[[events]]\nkind = \"locked\"\njoint = 3\nangle = 200.0\n", "events[1]"),
        ("[[events]]\nkind = \"jammed\"\njoint = 3\nangle = 2.0\n", "kind"),
    ];
    for (body, needle) in cases {
        let e = Scenario::from_toml(&format!("{head}{body}"), Path::new("bad.toml"), &m).unwrap_err().to_string();
        assert!(e.contains(needle) && e.contains("bad.toml"), "{e}");
    }
}

/// The tool-roll joint is treated as invariant even for orientation volumes: evaluating the
/// arm with J7 locked at different angles gives the same positions and singular values
/// exactly, and orientation volumes that differ only by estimator noise.
#[test]
fn tool_roll_lock_changes_only_orientation_estimator_noise() {
    let m = preset("ssrms-5m").unwrap();
    let samples = JointSamples::new(m.chain_len(), 20_000, 2);
    let opts = EvalOptions::default();
    let sw = sweep(&query(&m, 7, &samples, &opts), m.joints()[6].limits, 60f64.to_radians()).unwrap();
    assert_eq!(sw.invariance, Invariance::ToolRoll);
    let others = &m.physical_limits()[..6];
    let at = |deg: f64| Evaluator::new().evaluate(&m.locked_at(JointNumber(7), deg.to_radians()).unwrap(), others, &samples, &opts);
    let (a, b) = (at(0.0), at(130.0));
    let rel = |x: f64, y: f64| (x - y).abs() / y.abs();
    assert!(rel(a.reachable_volume_m3, b.reachable_volume_m3) < 1e-9);
    assert!(rel(a.min_singular_value_mean, b.min_singular_value_mean) < 1e-9);
    assert!(rel(a.condition_number_mean, b.condition_number_mean) < 1e-9);
    assert!(
        rel(a.full_orientation_volume_m3, b.full_orientation_volume_m3) < 0.15,
        "{} vs {}",
        a.full_orientation_volume_m3,
        b.full_orientation_volume_m3
    );
    assert_eq!(sw.results[0].full_orientation_volume_m3, sw.results[3].full_orientation_volume_m3);
}

/// With the elbow folded (J4 at ±180°) `ssrms-5m` is singular at every configuration: its
/// s̄_G and ŝ_G are exactly zero, and the CKPI ranks that lock last, not first.
#[test]
fn structurally_singular_lock_ranks_last_in_the_ckpi() {
    let m = preset("ssrms-5m").unwrap();
    let samples = JointSamples::new(m.chain_len(), 5000, 3);
    let sw = sweep(&query(&m, 4, &samples, &EvalOptions::default()), m.joints()[3].limits, 30f64.to_radians()).unwrap();
    assert_eq!(sw.angles[0], -std::f64::consts::PI);
    let folded = &sw.results[0];
    assert_eq!(folded.min_singular_value_mean, 0.0);
    assert_eq!(folded.min_singular_value_std, 0.0);
    assert_eq!(folded.manipulability_mean, 0.0);
    assert_eq!(folded.condition_clamped_fraction, 1.0);
    // The default reciprocal transform; `flip` still rewards the vanishing spreads
    // (docs/ESTIMATORS.md).
    let c = sw.ckpi(CostTransform::Reciprocal);
    let lowest = c.ci.iter().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(c.ci[0], lowest, "the folded arm must rank last: {:?}", c.ci);
}

/// A scenario handed over as JSON in radians (the Python package's scenario dicts) is the
/// TOML file's scenario in degrees; its errors give the range in radians.
#[test]
fn a_scenario_in_radians_is_the_toml_scenario_in_degrees() {
    use kinfault::units::AngleUnit;
    let m = preset("ssrms-5m").unwrap();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/scenarios/paper.toml");
    let toml = Scenario::from_toml(&std::fs::read_to_string(&path).unwrap(), &path, &m).unwrap();
    let r = |d: f64| d.to_radians();
    let json = format!(
        r#"{{"criterion": "ckpi:0.006", "mode": "release", "step": {}, "tolerance": {},
            "events": [{{"kind": "locked", "joint": 2, "angle": {}}}, {{"kind": "free-swinging", "joint": 6, "stop": {}}}]}}"#,
        r(3.0),
        r(1.0),
        r(-15.0),
        r(30.0)
    );
    let from_json = Scenario::from_json(&json, "scenario", &m, AngleUnit::Radians).unwrap();
    assert_eq!(format!("{from_json:?}"), format!("{toml:?}"));
    let e = Scenario::from_json(&json.replace(&r(30.0).to_string(), "4.0"), "scenario", &m, AngleUnit::Radians).unwrap_err().to_string();
    assert!(e.contains("scenario: events[2] (free-swinging joint 6): stop = 4: outside the joint's physical range"), "{e}");
    assert!(e.contains("(radians)"), "{e}");
}
