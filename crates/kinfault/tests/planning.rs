//! Mission planning: the CKPI threshold from single-aspect requirements and the
//! failure-tolerance map, checked against hand-computed tables and the coping strategy.

use kinfault::criterion::Criterion;
use kinfault::model::load;
use kinfault::planning::{derive_ckpi_threshold, qualifying_minimum, tolerance_map, Condition, FailureKind, ToleranceMap};
use kinfault::settings::{Mode, PreventionSettings, Settings, Task};
use kinfault::strategy::{cope, FailureEvent, Scenario};
use kinfault::JointNumber;

fn cond(joint: usize, angle: f64, ckpi: f64, values: &[f64]) -> Condition {
    Condition {
        joint: JointNumber(joint),
        angle: angle.to_radians(),
        ckpi,
        normalized_ckpi: ckpi * 4.0,
        ckpi_standard_error: f64::NAN,
        values: values.to_vec(),
        standard_errors: vec![f64::NAN; values.len()],
        within_noise: false,
        singular: false,
        full_orientation_unresolved: false,
    }
}

#[test]
fn derived_threshold_is_the_minimum_over_qualifying_conditions() {
    // Requirements: volume ≥ 1000 and condition_number_mean ≤ 50 (a cost).
    let reqs = [Criterion::parse("volume:1000").unwrap(), Criterion::parse("condition_number_mean:50").unwrap()];
    let t = [1000.0, 50.0];
    let table = [
        cond(2, -90.0, 0.010, &[900.0, 40.0]),  // volume fails
        cond(2, 0.0, 0.030, &[1500.0, 45.0]),   // qualifies
        cond(2, 90.0, 0.012, &[1200.0, 49.0]),  // qualifies: the minimum
        cond(4, -90.0, 0.002, &[2000.0, 60.0]), // k̄ fails, though its CKPI is lowest
        cond(4, 0.0, 0.020, &[1000.0, 50.0]),   // qualifies (both on the boundary)
    ];
    let (best, count) = qualifying_minimum(&table, &reqs, &t, false).unwrap();
    assert_eq!((best, count), (2, 3));
    assert!(qualifying_minimum(&table, &[Criterion::parse("volume:5000").unwrap()], &[5000.0], false).is_none());
    // A condition in a structural-singularity band never attains the threshold, however low
    // its CKPI; the next lowest qualifying one does.
    let mut marked = table.to_vec();
    marked[2].singular = true;
    assert_eq!(qualifying_minimum(&marked, &reqs, &t, false).unwrap(), (4, 2));
    assert_eq!(qualifying_minimum(&marked, &reqs, &t, true).unwrap(), (2, 3));
    // Nor does one whose W_OF is not resolved in K.
    let mut unresolved = table.to_vec();
    unresolved[2].full_orientation_unresolved = true;
    assert!(unresolved[2].flagged() && !table[2].flagged());
    assert_eq!(qualifying_minimum(&unresolved, &reqs, &t, false).unwrap(), (4, 2));
}

/// On ssrms-5m the lowest CKPI of every condition that keeps W_P ≥ 1500 m³ is J6 locked at
/// ±90°, a structurally singular lock (four parallel pitch axes): it is reported as excluded,
/// and the threshold comes from the other conditions.
#[test]
fn a_structurally_singular_lock_never_attains_the_threshold() {
    let m = load("ssrms-5m", None).unwrap();
    let r = derive_ckpi_threshold(&m, &[Criterion::parse("volume:1500").unwrap()], &settings(3000, 3.0)).unwrap();
    let x = r.excluded_minimum.as_ref().expect("the unconstrained minimum is J6 at ±90°");
    assert!(x.singular && x.joint == JointNumber(6) && (x.angle.to_degrees().abs() - 90.0).abs() < 1e-9, "{x:?}");
    assert!(!r.attained_at.singular && r.attained_at.ckpi > x.ckpi);
    // Pitch joints at ±90° leave four parallel pitch axes, the elbow J4 at ±180° folds the
    // forearm back: every mark lies beside one of those.
    assert!(r.table.iter().any(|c| c.singular));
    let beside = |c: &Condition| [90.0, 180.0].iter().any(|s| (c.angle.to_degrees().abs() - s).abs() < 7.0);
    assert!(
        r.table.iter().filter(|c| c.singular).all(beside),
        "{:?}",
        r.table.iter().filter(|c| c.singular && !beside(c)).map(|c| (c.joint, c.angle.to_degrees())).collect::<Vec<_>>()
    );
    // At Δq = 3° the sweeps of J2 and J4 cross 1500 m³ between angles a few standard errors
    // apart: some verdicts are within noise, a few of the 840.
    assert_eq!(r.within_noise, r.table.iter().filter(|c| c.within_noise).count());
    assert!(r.within_noise > 0 && r.within_noise < r.conditions / 10, "{}", r.within_noise);
    let v = serde_json::to_value(&r).unwrap();
    assert_eq!(v["attained_at"]["singular"], false);
    assert!(v["excluded_minimum"]["angle_deg"].is_number());
}

/// With W_OF decided by IK and not resolved in K at some conditions (many, at this small N),
/// the threshold is derived again with W_OF at 0 there: the minimum over the qualifying
/// conditions of the CKPI of sweeps reweighed so, computed here from each sweep's lower bound.
#[test]
fn the_threshold_is_bracketed_where_full_orientation_is_not_resolved() {
    use kinfault::workspace::EvalOptions;
    let m = load("ssrms-5m", None).unwrap();
    let s = Settings { eval: EvalOptions { orientation_ik: true, ..EvalOptions::default() }, ..settings(3000, 60.0) };
    let reqs = [Criterion::parse("volume:1500").unwrap()];
    let r = derive_ckpi_threshold(&m, &reqs, &s).unwrap();
    assert_eq!(r.full_orientation_unresolved, r.table.iter().filter(|c| c.full_orientation_unresolved).count());
    assert!(r.full_orientation_unresolved > 0);
    let mut lowest = f64::INFINITY;
    for joint in m.joints() {
        let sw = s.sweep(&m, &m.physical_limits(), joint.number, &Criterion::CKPI).unwrap();
        let ckpi = sw
            .values_at_full_orientation_lower_bound(&Criterion::CKPI, s.ckpi_definition())
            .map_or_else(|| sw.values(&Criterion::CKPI, s.ckpi_definition()), |(v, _)| v);
        for (j, c) in r.table.iter().filter(|c| c.joint == joint.number).enumerate() {
            if c.values[0] >= 1500.0 && !c.flagged() {
                lowest = lowest.min(ckpi[j]);
            }
        }
    }
    assert_eq!(r.lower_bound_ckpi_threshold, Some(lowest));
    let at = r.lower_bound_attained_at.as_ref().unwrap();
    assert!(at.ckpi == lowest && !at.flagged() && at.values[0] >= 1500.0, "{at:?}");
    // The bracket moves the threshold here.
    assert_ne!(lowest, r.ckpi_threshold);
}

fn settings(samples: usize, step_deg: f64) -> Settings {
    Settings { samples, seed: 5, step: step_deg.to_radians(), ..Default::default() }
}

#[test]
fn threshold_command_matches_its_sweeps_and_refuses_impossible_requirements() {
    let m = load("ssrms-5m", None).unwrap();
    let s = settings(3000, 30.0);
    let reqs = [Criterion::parse("volume:1500").unwrap()];
    let r = derive_ckpi_threshold(&m, &reqs, &s).unwrap();
    assert_eq!(r.conditions, 7 * 12);
    // The closing's W_OF (the library's default) has no resolution check: nothing to bracket.
    assert_eq!((r.full_orientation_unresolved, r.lower_bound_ckpi_threshold), (0, None));
    // Conditions in a structural-singularity band never attain it (docs/DEFINITIONS.md §18).
    let qualifying: Vec<&Condition> = r.table.iter().filter(|c| c.values[0] >= 1500.0 && !c.singular).collect();
    assert_eq!(r.qualified, qualifying.len());
    let min = qualifying.iter().map(|c| c.ckpi).fold(f64::INFINITY, f64::min);
    assert_eq!(r.ckpi_threshold, min);
    assert!(r.attained_at.values[0] >= 1500.0);
    // Error bars: the threshold's is CI_j's at the condition that attains it, each
    // requirement's value has its own, and the verdicts within noise are counted.
    assert!(r.ckpi_threshold_standard_error > 0.0 && r.ckpi_threshold_standard_error == r.attained_at.ckpi_standard_error);
    let sw = s.sweep(&m, &m.physical_limits(), r.attained_at.joint, &Criterion::CKPI).unwrap();
    let (values, replicates) = sw.values_with_replicates(&Criterion::CKPI, s.ckpi_definition());
    let j = sw.angles.iter().position(|&a| a == r.attained_at.angle).unwrap();
    assert_eq!(values[j], r.ckpi_threshold);
    assert_eq!(kinfault::workspace::jackknife::column_error(&replicates.unwrap(), j), r.ckpi_threshold_standard_error);
    for c in &r.table {
        assert!(c.standard_errors[0] > 0.0, "{c:?}");
        assert_eq!(c.within_noise, (c.values[0] - 1500.0).abs() <= 2.0 * c.standard_errors[0], "{c:?}");
    }
    assert_eq!(r.within_noise, r.table.iter().filter(|c| c.within_noise).count());
    let err = derive_ckpi_threshold(&m, &[Criterion::parse("volume:1e9").unwrap()], &s).unwrap_err().to_string();
    assert!(err.contains("volume:1000000000"), "{err}");
}

fn prevention() -> PreventionSettings {
    PreventionSettings { tolerance: 30f64.to_radians(), ..Default::default() }
}

fn map(criterion: &str, depth: usize, samples: usize) -> ToleranceMap {
    let m = load("ssrms-5m", None).unwrap();
    let task = Task::new(Criterion::parse(criterion).unwrap(), Mode::Release);
    tolerance_map(&m, &task, &prevention(), depth, &settings(samples, 30.0)).unwrap()
}

#[test]
fn depth_one_map_agrees_with_the_coping_strategy() {
    let m = load("ssrms-5m", None).unwrap();
    let t = map("volume:1500", 1, 3000);
    assert_eq!(t.with_limits.sequences.len(), 14);
    for sq in &t.with_limits.sequences {
        let f = &sq.failures[0];
        let angle = f.lock_angle;
        let event = match f.kind {
            FailureKind::Locked => FailureEvent::Locked { joint: f.joint, angle },
            FailureKind::FreeSwinging => FailureEvent::FreeSwinging { joint: f.joint, stop: 0.0 },
        };
        let sc = Scenario {
            task: Task::new(Criterion::parse("volume:1500").unwrap(), Mode::Release),
            prevention: prevention(),
            step: 30f64.to_radians(),
            tie_tolerance: kinfault::settings::DEFAULT_TIE_TOLERANCE,
            events: vec![event],
        };
        // One coping step serves both: the same lock, value and verdict, bit for bit.
        let rep = cope(&m, &sc, &settings(3000, 30.0)).unwrap();
        let step = &rep.events[0].outcome;
        assert_eq!(step.lock_angle, angle, "J{} {:?}", f.joint, f.kind);
        assert_eq!(step.value.to_bits(), f.value.to_bits(), "J{} {:?}: map {} vs cope {}", f.joint, f.kind, f.value, step.value);
        assert_eq!(step.pass, f.pass);
    }
    // J1 only rotates the workspace: its worst lock and its best lock are worth the same.
    let j1: Vec<f64> =
        t.with_limits.sequences.iter().filter(|s| s.failures[0].joint == JointNumber(1)).map(|s| s.failures[0].value).collect();
    assert_eq!(j1.len(), 2);
    assert!((j1[0] - j1[1]).abs() <= 1e-12 * j1[0]);
    // Artificial limits never make a locked failure at its worst angle worse.
    for (a, b) in t.with_limits.sequences.iter().zip(&t.without_limits.sequences) {
        assert_eq!(a.failures[0].joint, b.failures[0].joint);
        if a.failures[0].kind == FailureKind::Locked {
            assert!(a.failures[0].value >= b.failures[0].value, "J{}", a.failures[0].joint);
        }
    }
}

#[test]
fn impossible_and_trivial_criteria() {
    let none = map("volume:1e9", 2, 2000);
    assert!(none.with_limits.prevention_error.is_some());
    assert!(none.with_limits.sequences.iter().all(|s| !s.survives));
    assert_eq!(none.with_limits.double_survival, Some(0.0));
    let all = map("volume:0", 2, 2000);
    assert!(all.with_limits.sequences.iter().all(|s| s.survives));
    assert_eq!(all.with_limits.single_survival, 1.0);
    // Every ordered pair of distinct joints, every combination of kinds.
    assert_eq!(all.with_limits.sequences.len(), 14 + 14 * 12);
    assert!(all.sweeps_reused > 0, "sequences that reach the same state share sweeps");
}

/// Where the prevention strategy cannot be solved, `cope` runs on physical limits and says
/// why (as the map does), instead of stopping with an error.
#[test]
fn an_unsolvable_prevention_falls_back_to_physical_limits_with_a_warning() {
    let m = load("ssrms-5m", None).unwrap();
    let sc = Scenario {
        task: Task::new(Criterion::parse("volume:1e9").unwrap(), Mode::Release),
        prevention: prevention(),
        step: 30f64.to_radians(),
        tie_tolerance: 0.0,
        events: vec![FailureEvent::Locked { joint: JointNumber(2), angle: 0.0 }],
    };
    let r = cope(&m, &sc, &settings(2000, 30.0)).unwrap();
    assert!(!r.initial.artificial_limits);
    assert!(r.initial.note.as_deref().is_some_and(|n| n.contains("no lock angle meets")), "{:?}", r.initial.note);
    assert!(!r.events[0].outcome.pass);
    assert_eq!(r.initial.limits.iter().map(|l| l.limits).collect::<Vec<_>>(), m.physical_limits());
}

/// A cancelled run stops with `Error::Cancelled`, whichever analysis it is in.
#[test]
fn a_cancelled_run_stops() {
    let m = load("ssrms-5m", None).unwrap();
    let s = settings(2000, 30.0);
    s.cancel.cancel();
    let task = Task::new(Criterion::parse("ckpi:0.006").unwrap(), Mode::Release);
    assert!(matches!(tolerance_map(&m, &task, &prevention(), 1, &s), Err(kinfault::Error::Cancelled)));
    assert!(matches!(kinfault::limits::artificial_limits(&m, &task, &prevention(), &s), Err(kinfault::Error::Cancelled)));
}

/// The map counts its coping steps (`states`) to the number of sequences it reports, its
/// prevention passes report their sweeps' angles but not their steps, and listening changes
/// nothing in the map.
#[test]
fn the_map_reports_every_state_and_is_the_same_with_a_sink() {
    use kinfault::control::{Event, Progress};
    use std::sync::{Arc, Mutex};
    let m = load("ssrms-5m", None).unwrap();
    let task = Task::new(Criterion::parse("volume:1500").unwrap(), Mode::Release);
    let seen = Arc::new(Mutex::new(Vec::new()));
    let s = seen.clone();
    let progress = Progress::with_events(move |_, e| match e {
        Event::Step(step) => s.lock().unwrap().push(format!("step {step}")),
        Event::Work { unit, done, total } => s.lock().unwrap().push(format!("{unit} {done}/{total}")),
        _ => {}
    });
    let heard = tolerance_map(&m, &task, &prevention(), 1, &Settings { progress, ..settings(3000, 30.0) }).unwrap();
    let silent = map("volume:1500", 1, 3000);
    assert_eq!(serde_json::to_string(&heard).unwrap(), serde_json::to_string(&silent).unwrap());
    let seen = seen.lock().unwrap();
    let states: Vec<&String> = seen.iter().filter(|e| e.starts_with("states")).collect();
    let n = heard.with_limits.sequences.len() + heard.without_limits.sequences.len();
    assert_eq!(n, 28);
    assert_eq!(states.len(), n + 1);
    assert_eq!(states.last().unwrap().as_str(), format!("states {n}/{n}"));
    assert!(seen.iter().any(|e| e.starts_with("angles ")), "the map's sweeps report their angles");
    assert!(seen.iter().filter(|e| e.starts_with("step")).all(|e| e.contains("limits J")), "only the map's own steps: {seen:?}");
}

/// Every verdict of a CKPI map carries the jackknife error of its value (for a locked failure
/// the CKPI's own error at that angle of the joint's sweep) and is marked within noise exactly
/// when it lies within two of them of its threshold; the survival ranges span the fractions
/// those verdicts allow, recounted here.
#[test]
fn map_verdicts_carry_their_noise() {
    let m = load("ssrms-5m", None).unwrap();
    let s = settings(3000, 30.0);
    let task = Task::new(Criterion::parse("ckpi:0.006").unwrap(), Mode::Release);
    let t = tolerance_map(&m, &task, &prevention(), 2, &s).unwrap();
    assert_eq!(t.error_leaves_out, ["W_OF"]);
    let mut noisy = 0;
    for run in [&t.with_limits, &t.without_limits] {
        for sq in &run.sequences {
            for f in &sq.failures {
                assert!(f.standard_error.is_finite() && f.standard_error >= 0.0, "{f:?}");
                assert_eq!(f.within_noise, (f.value - f.threshold).abs() <= 2.0 * f.standard_error, "{f:?}");
                noisy += usize::from(f.within_noise);
            }
            assert_eq!(sq.within_noise, sq.failures.iter().any(|f| f.within_noise));
        }
        for (k, fraction, range) in
            [(1, run.single_survival, run.single_survival_range), (2, run.double_survival.unwrap(), run.double_survival_range.unwrap())]
        {
            let of: Vec<_> = run.sequences.iter().filter(|s| s.failures.len() == k).collect();
            let share = |f: &dyn Fn(&kinfault::planning::FailureOutcome) -> bool| {
                of.iter().filter(|s| s.failures.iter().all(f)).count() as f64 / of.len() as f64
            };
            assert_eq!(range, [share(&|f| f.pass && !f.within_noise), share(&|f| f.pass || f.within_noise)]);
            assert!(range[0] <= fraction && fraction <= range[1]);
        }
    }
    // At N = 3000 some verdicts are that close to 0.006.
    assert!(noisy > 0);
    let crit = &task.criterion;
    for sq in t.without_limits.sequences.iter().filter(|s| s.failures.len() == 1 && s.failures[0].kind == FailureKind::Locked) {
        let f = &sq.failures[0];
        let sw = s.sweep(&m, &m.physical_limits(), f.joint, crit).unwrap();
        let (values, replicates) = sw.values_with_replicates(crit, s.ckpi_definition());
        let j = sw.angles.iter().position(|&a| a == f.lock_angle).unwrap();
        // The jackknife's standard error, √((G−1)/G · Σ_g (θ_g − θ̄)²), over the G replicates.
        let reps: Vec<f64> = replicates.unwrap().iter().map(|r| r[j]).collect();
        let (g, mean) = (reps.len() as f64, reps.iter().sum::<f64>() / reps.len() as f64);
        let se = ((g - 1.0) / g * reps.iter().map(|x| (x - mean).powi(2)).sum::<f64>()).sqrt();
        assert_eq!(values[j], f.value, "J{}", f.joint);
        assert!((se - f.standard_error).abs() <= 1e-12 * se.max(1e-300), "J{}: {se} vs {}", f.joint, f.standard_error);
    }
}
