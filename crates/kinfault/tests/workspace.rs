//! The workspace engine against closed forms, invariances and determinism.

mod common;
use common::{example, shell};
use kinfault::model::preset;
use kinfault::sampling::JointSamples;
use kinfault::workspace::{evaluate, EvalOptions, Evaluator};
use kinfault::JointNumber;

#[test]
fn elbow_3r_shell_within_3_percent() {
    let m = example("elbow-3r.toml");
    let s = JointSamples::new(3, 200_000, 1);
    let r = evaluate(&m, &s, &EvalOptions::volume_only());
    let exact = shell(0.4, 1.6);
    assert!(r.axisymmetric);
    assert!((r.reachable_volume_m3 / exact - 1.0).abs() < 0.03, "{} vs {exact}", r.reachable_volume_m3);
}

#[test]
fn elbow_3r_locked_elbow_is_a_surface() {
    let m = example("elbow-3r.toml");
    let s = JointSamples::new(3, 200_000, 2);
    let full = shell(0.4, 1.6);
    for deg in [0.0f64, 45.0, 120.0, 179.0] {
        let locked = m.locked_at(JointNumber(3), deg.to_radians()).unwrap();
        let r = evaluate(&locked, &s, &EvalOptions::volume_only());
        assert!(r.reachable_volume_m3 < 0.01 * full, "elbow {deg}°: {} m³", r.reachable_volume_m3);
    }
}

#[test]
fn spherical_wrist_6r_volumes() {
    let m = example("spherical-6r.toml");
    let s = JointSamples::new(6, 200_000, 3);
    let r = evaluate(&m, &s, &EvalOptions::default().single());
    let wp = shell(0.0, 2.1);
    let wof = shell(0.5, 1.5);
    // The 95 % intervals, which carry the bias bounds, cover the closed forms; without the
    // bound W_OF's would not (its bias is several standard errors).
    use kinfault::ckpi::SubIndex::{FullOrientationVolume, ReachableVolume};
    for (sub, exact) in [(ReachableVolume, wp), (FullOrientationVolume, wof)] {
        let [lo, hi] = sub.interval_95(&r);
        assert!(lo <= exact && exact <= hi, "{sub:?}: {exact} outside [{lo}, {hi}]");
    }
    let se = FullOrientationVolume.standard_error(&r);
    assert!((r.full_orientation_volume_m3 - wof).abs() > kinfault::workspace::jackknife::T_95 * se, "W_OF's s.e. {se}");
    assert!((r.reachable_volume_m3 / wp - 1.0).abs() < 0.02, "W_P {} vs {wp}", r.reachable_volume_m3);
    // Stated accuracy of the orientation estimator at N = 200,000 (docs/ESTIMATORS.md):
    // W_OF is overestimated by about 8-9 % (the coverage test's τ_F = 0.95 passes positions
    // just outside the shell that miss a small cap of orientations), and it moves by < 3 %
    // from N/2 to N.
    let rel = r.full_orientation_volume_m3 / wof - 1.0;
    assert!(rel > -0.03 && rel < 0.13, "W_OF {} vs {wof} ({:+.1} %)", r.full_orientation_volume_m3, 100.0 * rel);
    let half = evaluate(&m, &s.prefix(100_000), &EvalOptions::default()).full_orientation_volume_m3;
    let change = r.full_orientation_volume_m3 / half - 1.0;
    assert!(change.abs() < 0.03, "W_OF {half} at N/2, {} at N ({:+.1} %)", r.full_orientation_volume_m3, 100.0 * change);
    assert!(r.full_orientation_volume_m3 <= r.partial_orientation_volume_m3);
    assert!(r.partial_orientation_volume_m3 <= r.reachable_volume_m3);
}

/// W_OP's and W_OF's boundaries decided by inverse kinematics (`EvalOptions::orientation_ik`):
/// W_OF within 2 % of the closed form at N = 200,000 (measured +0.8 %, against +8.7 % by the
/// closing alone; docs/ESTIMATORS.md), moving < 3 % from N/2 to N, and still inside W_OP; W_OP
/// within 1 % of its closed form (measured −0.1 %, the closing +4.4 %). With a full-range
/// spherical wrist the tool's orientations at p are those whose last axis u puts the wrist
/// centre p − d·u in the shell [r1, r2]; u is uniform on the sphere for Haar-uniform
/// orientations, so |p − d·u|² is uniform on [(ρ − d)², (ρ + d)²] (ρ = |p|) and the share of
/// orientations reached is the share of that interval inside [r1², r2²]. It is at least ½
/// exactly for ρ² ≤ r2² − d² (inside, the interval reaches below r1² only for ρ < r1 + d,
/// where its share above r1² is ((ρ + d)² − r1²)/(4ρd) ≥ ½ always): W_OP is the ball of radius
/// √(r2² − d²) = √3.15 m.
#[test]
fn spherical_wrist_6r_orientation_volumes_by_ik() {
    let m = example("spherical-6r.toml");
    let wof = shell(0.5, 1.5);
    let opts = EvalOptions { orientation_ik: true, partial_orientation_ik: true, ..EvalOptions::default() }.single();
    let s = JointSamples::new(6, 200_000, 3);
    let mut ev = Evaluator::new();
    let at = |ev: &mut Evaluator, n: usize| ev.evaluate(&m, &m.physical_limits(), &s.prefix(n), &opts);
    let (half, full) = (at(&mut ev, 100_000), at(&mut ev, 200_000));
    let closing = evaluate(&m, &s, &EvalOptions::default()).full_orientation_volume_m3;
    let rel = full.full_orientation_volume_m3 / wof - 1.0;
    assert!(rel.abs() < 0.02, "W_OF {} vs {wof} ({:+.1} %)", full.full_orientation_volume_m3, 100.0 * rel);
    assert!((closing / wof - 1.0) > 2.0 * rel.abs(), "IK {} vs the closing's {closing}", full.full_orientation_volume_m3);
    let change = full.full_orientation_volume_m3 / half.full_orientation_volume_m3 - 1.0;
    assert!(change.abs() < 0.03, "{} at N/2 ({:+.1} %)", half.full_orientation_volume_m3, 100.0 * change);
    assert!(full.full_orientation_volume_m3 <= full.partial_orientation_volume_m3);
    let wop = shell(0.0, 3.15f64.sqrt());
    let rel = full.partial_orientation_volume_m3 / wop - 1.0;
    assert!(rel.abs() < 0.01, "W_OP {} vs {wop} ({:+.1} %)", full.partial_orientation_volume_m3, 100.0 * rel);
    let closing = full.orientation_completion.unwrap().closing_partial_m3;
    assert!(closing / wop - 1.0 > 2.0 * rel.abs(), "IK {} vs the closing's {closing}", full.partial_orientation_volume_m3);
    // W_OF decided alone (as in a CKPI sweep): the same W_OF within 0.5 %, W_OP the closing's
    // with the cells IK put in W_OF, no W_OP cell decided.
    let alone = evaluate(&m, &s, &EvalOptions { partial_orientation_ik: false, ..opts.clone() });
    let st = alone.orientation_completion.unwrap();
    assert!(
        (alone.full_orientation_volume_m3 / full.full_orientation_volume_m3 - 1.0).abs() < 0.005,
        "{}",
        alone.full_orientation_volume_m3
    );
    assert!(st.partial_cells == 0 && alone.partial_orientation_volume_m3 >= st.closing_partial_m3, "{st:?}");
    // Its error bar: the cells' volumes' jackknife and the midpoint rule's variance; the 95 %
    // interval, with IK's 3 % bias bound, covers the closed form.
    use kinfault::ckpi::SubIndex::{FullOrientationVolume, PartialOrientationVolume};
    for (sub, exact) in [(FullOrientationVolume, wof), (PartialOrientationVolume, wop)] {
        assert!(sub.standard_error(&full) > 0.0);
        let [lo, hi] = sub.interval_95(&full);
        assert!(lo <= exact && exact <= hi, "{sub:?}: {exact} outside [{lo}, {hi}]");
    }
    // Resolved in K: twice the test orientations drop a few per cent at most of a W_OF that
    // is within 2 % of the closed form; its bias bound is then IK's 3 %, or the share dropped.
    let q = full.full_orientation_resolution.expect("W_OF's resolution in K");
    assert!(q.resolved && q.cells == 256 && q.full_cells > 1000 && q.loss < 0.05, "{q:?}");
    assert_eq!(q.test_orientations, 2 * full.orientation_bins);
    let bias = full.bias_bound[FullOrientationVolume.position()];
    assert_eq!(bias, q.loss.max(kinfault::ckpi::FULL_ORIENTATION_IK_BIAS_BOUND) * full.full_orientation_volume_m3);
    let stats = full.orientation_completion.expect("the completion's statistics");
    assert!(stats.resolution_cells == 256 && stats.resolution_missed == q.missed, "{stats:?}");
    assert!(stats.cells > 100 && stats.cells_full > 0 && stats.cells_full < stats.cells, "{stats:?}");
    assert!(stats.reached <= stats.pairs && stats.pairs <= stats.solves, "{stats:?}");
    assert!(evaluate(&m, &s, &EvalOptions::default()).orientation_completion.is_none());
}

/// W_OF's resolution in K (`workspace::Resolution`) where the answer is known independently:
/// `ssrms-5m`, whose W_OF by IK agrees with the point-wise reference (below), is resolved;
/// with its J6 locked at 0° the dexterous set is about empty: W_OF by IK at N = 50,000
/// (K = 72 test orientations) is about 1,900 m³, and the point-wise reference, 300 random
/// orientations at each of 500 random points, with no grid, window or partition, finds less
/// than half of it. There the check says unresolved, the bias bound is the whole estimate and
/// the 95 % interval reaches 0.
#[test]
fn full_orientation_resolution_in_k() {
    use kinfault::ckpi::SubIndex::FullOrientationVolume;
    use kinfault::workspace::pointwise::{pointwise_volumes, PointwiseOptions};
    let healthy = preset("ssrms-5m").unwrap();
    let locked = healthy.locked_at(JointNumber(6), 0.0).unwrap();
    let opts = EvalOptions { orientation_ik: true, ..EvalOptions::default() }.single();
    let s = JointSamples::new(7, 50_000, 1);
    let (h, l) = (evaluate(&healthy, &s, &opts), evaluate(&locked, &s, &opts));
    let of = FullOrientationVolume.position();
    let qh = h.full_orientation_resolution.expect("healthy: W_OF's resolution");
    assert!(qh.resolved && qh.cells == 256 && qh.loss < 0.1, "{qh:?}");
    assert!(h.bias_bound[of] < 0.1 * h.full_orientation_volume_m3);
    let ql = l.full_orientation_resolution.expect("J6 locked: W_OF's resolution");
    assert!(!ql.resolved && ql.loss > 0.5 && ql.loss_interval[0] > 0.03, "{ql:?}");
    assert_eq!(l.bias_bound[of], l.full_orientation_volume_m3);
    assert_eq!(FullOrientationVolume.interval_95(&l)[0], 0.0);
    let o = PointwiseOptions { half_width: 11.5, points: 500, orientations: 300, ..Default::default() };
    let r = pointwise_volumes(&locked, &o).unwrap();
    assert!(
        r.full_m3 + 3.0 * r.full_se_m3 < 0.5 * l.full_orientation_volume_m3,
        "reference {} ± {} against W_OF by IK {}",
        r.full_m3,
        r.full_se_m3,
        l.full_orientation_volume_m3
    );
}

/// `ssrms-5m` with W_OP and W_OF by IK against `workspace::pointwise`, which judges random
/// points against random orientations with no grid, window or partition: healthy, the two
/// W_OF agree within their errors; with J4 locked at 90° (docs/ESTIMATORS.md), no random point
/// of W_P reaches 300 random orientations, and W_OF by IK is zero where the closing says about
/// 200 m³, and W_OP's share of W_P agrees with the reference's where the closing's is 0.94
/// against 0.77.
#[test]
fn ssrms_full_orientation_by_ik_against_pointwise_reference() {
    let healthy = preset("ssrms-5m").unwrap();
    let locked = healthy.locked_at(JointNumber(4), 90f64.to_radians()).unwrap();
    let opts = EvalOptions { orientation_ik: true, partial_orientation_ik: true, ..EvalOptions::default() };
    let s = JointSamples::new(7, 100_000, 1);
    let (h, l) = (evaluate(&healthy, &s, &opts), evaluate(&locked, &s, &opts));
    use kinfault::workspace::pointwise::{pointwise_volumes, PointwiseOptions};
    let o = PointwiseOptions { half_width: 11.5, points: 600, orientations: 300, ..Default::default() };
    let r = pointwise_volumes(&healthy, &o).unwrap();
    let (wp, wof, se) = (r.reachable_m3, r.full_m3, r.full_se_m3);
    assert!((h.reachable_volume_m3 - wp).abs() < 0.12 * wp, "W_P {} vs {wp}", h.reachable_volume_m3);
    assert!((h.full_orientation_volume_m3 - wof).abs() < 3.0 * se + 0.03 * wof, "W_OF {} vs {wof} ± {se}", h.full_orientation_volume_m3);
    let r = pointwise_volumes(&locked, &PointwiseOptions { points: 1500, ..o }).unwrap();
    assert!(r.reachable_m3 > 1000.0 && r.full_m3 == 0.0, "locked: {r:?}");
    // W_OP by IK: the share of W_P in it against the share of the reference's points of W_P
    // that reach at least half of K orientations (the ratio cancels W_P's binomial noise),
    // within three binomial standard errors and 3 %; the closing's is 0.18 too high.
    let r = pointwise_volumes(&locked, &PointwiseOptions { points: 2000, orientations: 100, partial: true, ..o }).unwrap();
    assert!(r.full_m3 <= r.partial_m3 && r.partial_m3 <= r.reachable_m3 && r.partial_m3 > 0.0, "{r:?}");
    let reference = r.partial_m3 / r.reachable_m3;
    let se = (reference * (1.0 - reference) / r.in_reach as f64).sqrt();
    let share = l.partial_orientation_volume_m3 / l.reachable_volume_m3;
    assert!((share - reference).abs() < 3.0 * se + 0.03, "W_OP/W_P {share:.3} vs the reference's {reference:.3} ± {se:.3}");
    let stats = l.orientation_completion.unwrap();
    let closing_share = stats.closing_partial_m3 / l.reachable_volume_m3;
    assert!(closing_share - reference > 2.0 * (share - reference).abs(), "the closing's {closing_share:.3}, IK's {share:.3}");
    assert!(stats.partial_cells > 100 && stats.partial_cells_in > 0 && stats.partial_cells_in < stats.partial_cells, "{stats:?}");
    // Refused, not a panic.
    for bad in [PointwiseOptions { half_width: 0.0, ..o }, PointwiseOptions { points: 0, ..o }, PointwiseOptions { tau_partial: 1.5, ..o }]
    {
        assert!(pointwise_volumes(&locked, &bad).is_err(), "{bad:?}");
    }
    let closing = l.orientation_completion.unwrap().closing_m3;
    assert!(
        closing > 100.0 && l.full_orientation_volume_m3 < 0.01 * closing,
        "IK {} vs the closing's {closing}",
        l.full_orientation_volume_m3
    );
}

/// Elbow locked at θ: the wrist centre lies on the sphere of radius ρ(θ) = |a2 + a3·e^{iθ}|
/// and the full wrist fills the shell [ρ − d, ρ + d].
#[test]
fn spherical_wrist_6r_locked_elbow_thin_shell() {
    let m = example("spherical-6r.toml");
    let s = JointSamples::new(6, 200_000, 4);
    for deg in [0.0f64, 60.0, 90.0, 150.0] {
        let t = deg.to_radians();
        // The forearm (d4 = 0.8 along z3) is perpendicular to the upper arm (a2 = 1) at θ = 0
        // and stretched at θ = 90°: ρ² = a2² + d4² + 2·a2·d4·sin θ.
        let rho = (1.0f64 + 0.64 + 2.0 * 0.8 * t.sin()).sqrt();
        let exact = shell(rho - 0.3, rho + 0.3);
        let r = evaluate(&m.locked_at(JointNumber(3), t).unwrap(), &s, &EvalOptions::volume_only());
        assert!((r.reachable_volume_m3 / exact - 1.0).abs() < 0.05, "elbow {deg}°: {} vs {exact}", r.reachable_volume_m3);
        assert_eq!(r.full_orientation_volume_m3, 0.0);
    }
}

#[test]
fn base_lock_changes_nothing() {
    let m = preset("ssrms-5m").unwrap();
    let s = JointSamples::new(7, 20_000, 5);
    let mut ev = Evaluator::new();
    let opts = EvalOptions::default();
    let reference = ev.evaluate(&m.locked_at(JointNumber(1), 0.0).unwrap(), &m.physical_limits()[1..], &s, &opts);
    for deg in [-170.0f64, -33.0, 90.0, 179.0] {
        let r = ev.evaluate(&m.locked_at(JointNumber(1), deg.to_radians()).unwrap(), &m.physical_limits()[1..], &s, &opts);
        let (a, b) = (serde_json::to_value(&r).unwrap(), serde_json::to_value(&reference).unwrap());
        assert_eq!(a, b, "base locked at {deg}°");
    }
}

#[test]
fn same_seed_same_result_any_thread_count() {
    let m = preset("ssrms").unwrap();
    let s = JointSamples::new(7, 30_000, 9);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| serde_json::to_value(evaluate(&m, &s, &EvalOptions::default())).unwrap())
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(5));
    let again = JointSamples::new(7, 30_000, 9);
    assert_eq!(one, serde_json::to_value(evaluate(&m, &again, &EvalOptions::default())).unwrap());
}

/// The IK completion's solves run in parallel waves, seeded per cell and test orientation: the same
/// result for any thread count (its wall time aside). Both arms: the locked one's W_OF
/// resolution check re-decides every W_OF cell, the healthy one's a weighted draw of them.
#[test]
fn ik_completion_same_result_any_thread_count() {
    let healthy = preset("ssrms-5m").unwrap();
    let locked = healthy.locked_at(JointNumber(4), 90f64.to_radians()).unwrap();
    let s = JointSamples::new(7, 20_000, 9);
    let both = EvalOptions { orientation_ik: true, partial_orientation_ik: true, ..EvalOptions::default() };
    let run = |m: &kinfault::Model, opts: &EvalOptions, threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut r = pool.install(|| evaluate(m, &s, opts));
        let c = r.orientation_completion.as_mut().expect("statistics");
        (c.seconds, c.resolution_seconds) = (0.0, 0.0);
        serde_json::to_value(r).unwrap()
    };
    for (m, opts) in [(&locked, &both), (&healthy, &EvalOptions { partial_orientation_ik: false, ..both.clone() })] {
        let one = run(m, opts, 1);
        assert!(one["orientation_completion"]["cells"].as_u64().unwrap() > 0, "{}", one["orientation_completion"]);
        assert_eq!(one, run(m, opts, 2));
        assert_eq!(one, run(m, opts, 3));
    }
    let q = &run(&healthy, &both, 2)["full_orientation_resolution"];
    assert!(q["cells"].as_u64().unwrap() < q["full_cells"].as_u64().unwrap(), "{q}");
}

#[test]
fn volume_converges_with_samples() {
    let m = example("elbow-3r.toml");
    let exact = shell(0.4, 1.6);
    let errs: Vec<f64> = [20_000, 400_000]
        .iter()
        .map(|&n| (evaluate(&m, &JointSamples::new(3, n, 6), &EvalOptions::volume_only()).reachable_volume_m3 / exact - 1.0).abs())
        .collect();
    assert!(errs[1] < errs[0].max(0.004), "{errs:?}");
}

fn planar(n: usize, a: f64) -> kinfault::Model {
    let rows: String = (0..n).map(|_| format!("[[joints]]\na = {a}\nalpha = 0.0\nd = 0.0\nlimits = [-170.0, 170.0]\n")).collect();
    kinfault::model::load_dh_str(&format!("name = \"planar\"\nconvention = \"standard\"\n{rows}"), std::path::Path::new("planar.toml"))
        .unwrap()
}

/// An arm whose tool point cannot leave a plane (every axis parallel), or a point (every
/// length zero), has no reachable volume: 0 and the reason, never a positive noise volume,
/// in an evaluation and at every angle of a sweep; a real arm is not flagged.
#[test]
fn structurally_degenerate_arms_have_no_volume() {
    let s = JointSamples::new(7, 20_000, 1);
    for (m, what) in [(planar(7, 1.0), "surface"), (planar(3, 0.0), "point")] {
        let r = evaluate(&m, &s, &EvalOptions::default());
        assert_eq!((r.reachable_volume_m3, r.full_orientation_volume_m3), (0.0, 0.0));
        assert!(r.degenerate.as_deref().is_some_and(|d| d.contains(what)), "{:?}", r.degenerate);
    }
    let m = planar(7, 1.0);
    let q = kinfault::sweep::SweepQuery {
        model: &m,
        ranges: &m.physical_limits(),
        joint: JointNumber(4),
        samples: &s,
        eval: &EvalOptions::volume_only(),
    };
    let sw = kinfault::sweep::sweep(&q, m.joints()[3].limits, 60f64.to_radians()).unwrap();
    assert!(sw.results.iter().all(|r| r.reachable_volume_m3 == 0.0 && r.degenerate.is_some()));
    let real = evaluate(&kinfault::model::preset("ssrms-5m").unwrap(), &s, &EvalOptions::volume_only());
    assert!(real.degenerate.is_none() && real.reachable_volume_m3 > 0.0);
}

/// W_OF ⊆ W_OP ⊆ W_P by construction (the orientation cells are blocks of W_P cells and count
/// the volume of their occupied W_P cells): W_OF ≤ W_OP ≤ W_P exactly, for every arm, lock,
/// seed and N, down to tiny N, and at every angle of a sweep.
#[test]
fn orientation_volumes_nest_in_the_reachable_volume() {
    let nested = |r: &kinfault::workspace::WorkspaceResult, what: &str| {
        let (p, op, of) = (r.reachable_volume_m3, r.partial_orientation_volume_m3, r.full_orientation_volume_m3);
        assert!(of <= op && op <= p, "{what}: W_OF {of} ≤ W_OP {op} ≤ W_P {p} fails");
    };
    let arms = [
        ("ssrms-5m", preset("ssrms-5m").unwrap()),
        ("ssrms", preset("ssrms").unwrap()),
        ("spherical-6r", example("spherical-6r.toml")),
        ("elbow-3r", example("elbow-3r.toml")),
        ("kuka-iiwa14", example("kuka-iiwa14.toml")),
        ("franka-panda", example("franka-panda.toml")),
    ];
    let opts = EvalOptions::default();
    let mut ev = Evaluator::new();
    let mut some_positive = 0;
    for (name, m) in &arms {
        let dof = m.dof();
        let mut variants = vec![(name.to_string(), m.clone())];
        // Locks of a middle and a wrist joint at a few angles inside their ranges.
        for j in [dof / 2 + 1, dof] {
            let lim = m.joints()[j - 1].limits;
            for t in [0.15, 0.5, 0.85] {
                let a = lim.min + t * lim.width();
                variants.push((format!("{name} J{j} at {:.1}°", a.to_degrees()), m.locked_at(JointNumber(j), a).unwrap()));
            }
        }
        for (what, arm) in &variants {
            for n in [100usize, 300, 2000] {
                for seed in [1u64, 2, 3] {
                    let s = JointSamples::new(m.chain_len(), n, seed);
                    let r = ev.evaluate(arm, &arm.physical_limits(), &s, &opts);
                    nested(&r, &format!("{what}, N {n}, seed {seed}"));
                    some_positive += usize::from(r.full_orientation_volume_m3 > 0.0);
                }
            }
        }
    }
    assert!(some_positive > 50, "only {some_positive} evaluations with W_OF > 0");
    // With W_OF's (and W_OP's) boundary decided by IK, on the arms of six and seven joints,
    // and at every angle of a sweep (each angle's locked arm solved on its own).
    let ik = EvalOptions { orientation_ik: true, ..EvalOptions::default() };
    for (name, m) in arms.iter().filter(|(_, m)| m.dof() >= 6) {
        for n in [300usize, 2000] {
            for partial in [false, true] {
                let o = EvalOptions { partial_orientation_ik: partial, ..ik.clone() };
                let r = ev.evaluate(m, &m.physical_limits(), &JointSamples::new(m.chain_len(), n, 4), &o);
                nested(&r, &format!("{name} with IK (W_OP too: {partial}), N {n}"));
            }
        }
    }
    let (m, s) = (&arms[0].1, JointSamples::new(7, 5000, 4));
    let q = kinfault::sweep::SweepQuery { model: m, ranges: &m.physical_limits(), joint: JointNumber(4), samples: &s, eval: &ik };
    let sw = kinfault::sweep::sweep(&q, m.joints()[3].limits, 60f64.to_radians()).unwrap();
    let plain =
        kinfault::sweep::sweep(&kinfault::sweep::SweepQuery { eval: &opts, ..q }, m.joints()[3].limits, 60f64.to_radians()).unwrap();
    for ((a, r), p) in sw.angles.iter().zip(&sw.results).zip(&plain.results) {
        nested(r, &format!("ssrms-5m sweep J4 with IK at {:.0}°", a.to_degrees()));
        assert!(r.orientation_completion.is_some(), "{:.0}°: no completion", a.to_degrees());
        assert_eq!(r.reachable_volume_m3, p.reachable_volume_m3, "IK changes W_OP and W_OF only");
    }
    // Every angle of sweeps (the shared-basis path), where the old estimator broke most often.
    for (name, m, joint) in [("franka-panda", &arms[5].1, 4), ("ssrms-5m", &arms[0].1, 4), ("kuka-iiwa14", &arms[4].1, 2)] {
        for n in [300usize, 2000, 20_000] {
            let s = JointSamples::new(m.chain_len(), n, 7);
            let q =
                kinfault::sweep::SweepQuery { model: m, ranges: &m.physical_limits(), joint: JointNumber(joint), samples: &s, eval: &opts };
            let sw = kinfault::sweep::sweep(&q, m.joints()[joint - 1].limits, 9f64.to_radians()).unwrap();
            for (a, r) in sw.angles.iter().zip(&sw.results) {
                nested(r, &format!("{name} sweep J{joint} at {:.0}°, N {n}", a.to_degrees()));
            }
        }
    }
}

/// The global indices' bias bounds (docs/ESTIMATORS.md, "Bias"): at the default N their
/// estimates are still moving, by several standard errors, on the way to 16 N, and only the
/// bounds cover that. Each bound is about twice the largest change to 64 N measured, the tail
/// beyond 64 N being about as large again, so half of it must cover the change to 16 N.
#[test]
fn the_global_indices_bias_bounds_cover_their_change_to_sixteen_times_n() {
    use kinfault::ckpi::ALL_SUB_INDICES;
    use kinfault::workspace::jackknife::T_95;
    for m in [preset("ssrms-5m").unwrap(), example("franka-panda.toml")] {
        let opts = EvalOptions { orientation: false, ..EvalOptions::default() };
        let r = evaluate(&m, &JointSamples::new(m.chain_len(), 200_000, 1), &opts);
        let reference = evaluate(&m, &JointSamples::new(m.chain_len(), 3_200_000, 1), &opts);
        let mut beyond_noise = false;
        for sub in ALL_SUB_INDICES.into_iter().filter(|s| s.needs().0) {
            let k = sub.position();
            let change = (sub.value(&r) - sub.value(&reference)).abs();
            assert!(
                change <= 0.5 * r.bias_bound[k],
                "{}: {} at 200,000, {} at 3,200,000, bias bound {}",
                sub.symbol(),
                sub.value(&r),
                sub.value(&reference),
                r.bias_bound[k]
            );
            beyond_noise |= change > T_95 * r.standard_error[k];
        }
        assert!(beyond_noise, "{}: every index within its noise of 16 N", m.name());
    }
}

/// Below the default N the bias bounds grow as the cells do (`bias_bound_scale`): at N/10
/// the change of W_P and of every global index from N/10 to 160 N is within the scaled bound,
/// where on `ssrms` W_P's change exceeds the default N's bound (−13 % to the extrapolated
/// limit at 20,000 samples, docs/ESTIMATORS.md, "Bias"). Above the default N they are not
/// scaled.
#[test]
fn the_bias_bounds_grow_below_the_default_n() {
    use kinfault::ckpi::{bias_bound_scale, SubIndex, ALL_SUB_INDICES, BIAS_BOUND_SAMPLES};
    assert_eq!(bias_bound_scale(BIAS_BOUND_SAMPLES), 1.0);
    assert_eq!(bias_bound_scale(16 * BIAS_BOUND_SAMPLES), 1.0);
    assert!((bias_bound_scale(BIAS_BOUND_SAMPLES / 8) - 2.0).abs() < 1e-12);
    assert!(bias_bound_scale(0).is_finite());
    let opts = EvalOptions { orientation: false, ..EvalOptions::default() };
    for (m, beyond) in [(preset("ssrms").unwrap(), true), (example("franka-panda.toml"), false)] {
        let r = evaluate(&m, &JointSamples::new(m.chain_len(), 20_000, 1), &opts);
        let reference = evaluate(&m, &JointSamples::new(m.chain_len(), 3_200_000, 1), &opts);
        for sub in ALL_SUB_INDICES.into_iter().filter(|s| *s == SubIndex::ReachableVolume || s.needs().0) {
            let k = sub.position();
            let unscaled = sub.relative_bias_bound() * sub.value(&r).abs();
            assert!((r.bias_bound[k] / (10f64.cbrt() * unscaled) - 1.0).abs() < 1e-12, "{}: {}", sub.symbol(), r.bias_bound[k]);
            let change = (sub.value(&r) - sub.value(&reference)).abs();
            assert!(
                change <= r.bias_bound[k],
                "{} on {}: {} at 20,000, {} at 3,200,000, bias bound {}",
                sub.symbol(),
                m.name(),
                sub.value(&r),
                sub.value(&reference),
                r.bias_bound[k]
            );
            if beyond && sub == SubIndex::ReachableVolume {
                assert!(change > unscaled, "W_P on {}: change {change}, unscaled bound {unscaled}", m.name());
            }
        }
    }
}
