//! Inverse kinematics: the joint angles that put the tool at a target pose.
//!
//! [`solve`] is a Levenberg–Marquardt iteration on the 6-D pose error with the damping of
//! Sugihara ("Solvability-unconcerned inverse kinematics by the Levenberg–Marquardt method",
//! IEEE T-RO 27(5), 2011): the step is `Δq = (JᵀJ + λI)⁻¹ Jᵀ e` with `λ = μ·(E + λ̄)`,
//! `E = ½|e|²` the squared error. A damping that shrinks with the error gives the
//! damped-least-squares robustness of Wampler (1986) and Nakamura & Hanafusa (1986) near
//! singularities and far from the target, and the quadratic convergence of Gauss–Newton near
//! a reachable one; an unreachable target still gets the least-squares closest pose instead
//! of a diverging iteration. μ ≥ 1 grows tenfold when a step does not lower E (the step is
//! then rejected) and shrinks back on success, which makes E non-increasing.
//!
//! The step is computed in its 6 × 6 form `Jᵀ(JJᵀ + λI)⁻¹e` (the same vector for any number
//! of joints), so one iteration is a forward-kinematics-and-Jacobian pass, a 6 × 6 Cholesky
//! solve on the stack and no allocation. Joint limits are enforced by projection: an angle
//! that leaves its range is turned by whole turns back into it when that is possible (the
//! same physical angle), otherwise clamped to the nearer bound; a joint resting on a bound
//! whose step points outward is left out of the step (its Jacobian column is dropped) and the
//! step recomputed, so the other joints keep making progress. Locked joints are not moving
//! joints of the model ([`crate::Model::locked_at`]), so they simply are not in the chain.
//!
//! [`solve_many`] restarts from seeded random configurations inside the limits and keeps the
//! distinct solutions. Definitions and stopping rules: docs/DEFINITIONS.md §17.

#![allow(clippy::needless_range_loop)]

use crate::kinematics::{Chain, Data, Pose, M3};
use crate::model::JointRange;
use nalgebra::{Matrix3, Matrix6, Rotation3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::f64::consts::{PI, TAU};

/// Settings of the solver. Lengths in metres, angles in radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkOptions {
    /// Iterations per start, rejected steps included (default 200).
    pub max_iterations: usize,
    /// Success when the position error is at most this (m; default 1e-6).
    pub position_tolerance: f64,
    /// … and the orientation error at most this (rad; default 1e-6).
    pub orientation_tolerance: f64,
    /// Length scale L (m) of the error: the position error is divided by L before it is
    /// combined with the orientation error (rad), so 1 mm weighs like 1e-3/L rad. `None`: the
    /// chain's link-length sum ([`chain_length`]), i.e. a tool-point error relative to the
    /// arm's reach.
    pub length_scale: Option<f64>,
    /// Solve for the position only (the orientation rows of the error and the Jacobian are
    /// dropped). For arms with fewer than 6 moving joints, whose orientation is not free.
    pub position_only: bool,
    /// λ̄ of Sugihara's damping `λ = μ·(E + λ̄)` (default 1e-6, on the scaled error).
    pub base_damping: f64,
    /// Two solutions are distinct when their joint-space distance ([`joint_distance`])
    /// exceeds this (rad; default 1° = 0.01745 rad).
    pub distinct_threshold: f64,
    /// Give up (as [`Stop::Stalled`]) when, over this many iterations, the error's energy has
    /// not fallen below [`IkOptions::progress_ratio`] of what it was (0: never, the default).
    pub progress_window: usize,
    /// See [`IkOptions::progress_window`].
    pub progress_ratio: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            max_iterations: 200,
            position_tolerance: 1e-6,
            orientation_tolerance: 1e-6,
            length_scale: None,
            position_only: false,
            base_damping: 1e-6,
            distinct_threshold: 1f64.to_radians(),
            progress_window: 0,
            progress_ratio: 0.5,
        }
    }
}

/// Why an iteration stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stop {
    /// Both errors within their tolerances.
    Converged,
    /// The iteration bound was reached.
    MaxIterations,
    /// No step lowers the error any more (a local minimum, an unreachable target, or a joint
    /// limit in the way).
    Stalled,
}

/// One solve.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IkResult {
    /// Joint angles of the moving joints (rad), inside the ranges.
    pub q: Vec<f64>,
    /// Position and orientation errors within their tolerances.
    pub success: bool,
    /// |p_target − p(q)|, m.
    pub position_error: f64,
    /// Angle of R_target·R(q)ᵀ, rad.
    pub orientation_error: f64,
    /// Iterations used (rejected steps included).
    pub iterations: usize,
    /// Why it stopped.
    pub stop: Stop,
}

/// Scratch of [`solve`], sized for one chain; reuse it across solves (one per thread).
#[derive(Clone, Debug)]
pub struct IkScratch {
    data: Data,
    /// The trial step's pose and Jacobian, swapped into `data` when the step is accepted.
    trial_data: Data,
    q: Vec<f64>,
    trial: Vec<f64>,
    dq: Vec<f64>,
    frozen: Vec<bool>,
}

impl IkScratch {
    /// Scratch for `chain`.
    pub fn new(chain: &Chain) -> IkScratch {
        let n = chain.dof();
        IkScratch {
            data: Data::new(chain),
            trial_data: Data::new(chain),
            q: vec![0.0; n],
            trial: vec![0.0; n],
            dq: vec![0.0; n],
            frozen: vec![false; n],
        }
    }
}

/// The default length scale: the sum of the chain's joint-origin and tool offsets (m), at
/// least 1e-9.
pub fn chain_length(chain: &Chain) -> f64 {
    let n = |p: &[f64; 3]| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    (chain.joints.iter().map(|j| n(&j.origin.p)).sum::<f64>() + n(&chain.tool.p)).max(1e-9)
}

/// `q` moved into `range`: by whole turns when that lands inside, else clamped.
pub fn project(q: f64, range: &JointRange) -> f64 {
    if range.contains(q) {
        return q.clamp(range.min, range.max);
    }
    let turned = if q > range.max { q - TAU * ((q - range.max) / TAU).ceil() } else { q + TAU * ((range.min - q) / TAU).ceil() };
    if range.contains(turned) {
        turned.clamp(range.min, range.max)
    } else {
        q.clamp(range.min, range.max)
    }
}

/// Joint-space distance (rad): the Euclidean norm of the differences, each wrapped into
/// (−π, π] for a joint whose range is a full turn (two angles a whole turn apart are the same
/// arm shape there) and taken as it is otherwise.
pub fn joint_distance(a: &[f64], b: &[f64], ranges: &[JointRange]) -> f64 {
    a.iter()
        .zip(b)
        .zip(ranges)
        .map(|((x, y), r)| {
            let mut d = x - y;
            if r.is_full_turn() {
                d = (d + PI).rem_euclid(TAU) - PI;
            }
            d * d
        })
        .sum::<f64>()
        .sqrt()
}

/// The rotation vector of `a·bᵀ` (rad, base frame).
fn rotation_error(a: &M3, b: &M3) -> [f64; 3] {
    let ma = Matrix3::from_fn(|i, j| a[i][j]);
    let mb = Matrix3::from_fn(|i, j| b[i][j]);
    let r = ma * mb.transpose();
    // sin θ·axis from the skew part and cos θ from the trace: atan2 keeps full precision near
    // θ = 0, where acos of the trace (nalgebra's `angle`) would stop at ~1e-8 rad.
    let s = [0.5 * (r[(2, 1)] - r[(1, 2)]), 0.5 * (r[(0, 2)] - r[(2, 0)]), 0.5 * (r[(1, 0)] - r[(0, 1)])];
    let cos = 0.5 * (r.trace() - 1.0);
    let sin = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
    if cos > -0.5 {
        let k = if sin < 1e-300 { 1.0 } else { sin.atan2(cos) / sin };
        return [k * s[0], k * s[1], k * s[2]];
    }
    let v = Rotation3::from_matrix_unchecked(r).scaled_axis();
    [v[0], v[1], v[2]]
}

/// The angle of `a·bᵀ`, rad.
pub(crate) fn orientation_error(a: &M3, b: &M3) -> f64 {
    let e = rotation_error(a, b);
    (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()
}

/// Scaled error `[Δp/L; Δθ]` of `pose` against `target`, and its two norms (m, rad).
fn pose_error(target: &Pose, pose: &Pose, inv_l: f64, position_only: bool) -> (Vector6<f64>, f64, f64) {
    let dp = [target.p[0] - pose.p[0], target.p[1] - pose.p[1], target.p[2] - pose.p[2]];
    let dr = rotation_error(&target.r, &pose.r);
    let pe = (dp[0] * dp[0] + dp[1] * dp[1] + dp[2] * dp[2]).sqrt();
    let oe = (dr[0] * dr[0] + dr[1] * dr[1] + dr[2] * dr[2]).sqrt();
    let w = if position_only { 0.0 } else { 1.0 };
    (Vector6::new(dp[0] * inv_l, dp[1] * inv_l, dp[2] * inv_l, w * dr[0], w * dr[1], w * dr[2]), pe, oe)
}

fn converged(pe: f64, oe: f64, opts: &IkOptions) -> bool {
    pe <= opts.position_tolerance && (opts.position_only || oe <= opts.orientation_tolerance)
}

/// Solves for the moving joints of `chain` that put its tool at `target` (base frame),
/// starting from `q0` (rad, one per moving joint; projected into `ranges` first). Bounded by
/// `opts.max_iterations`; deterministic; no allocation but the returned `q`.
pub fn solve(chain: &Chain, target: &Pose, q0: &[f64], ranges: &[JointRange], opts: &IkOptions, scratch: &mut IkScratch) -> IkResult {
    let n = chain.dof();
    assert!(q0.len() == n && ranges.len() == n, "ik::solve: q0 and ranges need one entry per moving joint");
    let inv_l = 1.0 / opts.length_scale.unwrap_or_else(|| chain_length(chain));
    let IkScratch { data, trial_data, q, trial, dq, frozen } = scratch;
    for i in 0..n {
        q[i] = project(q0[i], &ranges[i]);
    }
    let pose = chain.jacobian_from(&Pose::IDENTITY, q, data);
    let (mut e, mut pe, mut oe) = pose_error(target, &pose, inv_l, opts.position_only);
    let mut energy = 0.5 * e.norm_squared();
    let mut mu = 1.0;
    let mut iterations = 0;
    let mut stop = Stop::MaxIterations;
    let orient = if opts.position_only { 0.0 } else { 1.0 };
    let column = |data: &Data, i: usize| -> Vector6<f64> {
        let c = data.jac[i];
        Vector6::new(c[0] * inv_l, c[1] * inv_l, c[2] * inv_l, orient * c[3], orient * c[4], orient * c[5])
    };
    let mut window_start = energy;
    while iterations < opts.max_iterations {
        if converged(pe, oe, opts) {
            stop = Stop::Converged;
            break;
        }
        if opts.progress_window > 0 && iterations > 0 && iterations % opts.progress_window == 0 {
            if energy > opts.progress_ratio * window_start {
                stop = Stop::Stalled;
                break;
            }
            window_start = energy;
        }
        iterations += 1;
        let lambda = mu * (energy + opts.base_damping);
        frozen.iter_mut().for_each(|f| *f = false);
        // The step, recomputed without the joints that rest on a bound and push outward.
        for _ in 0..=n {
            let mut jjt = Matrix6::<f64>::identity() * lambda;
            for i in 0..n {
                if !frozen[i] {
                    let c = column(data, i);
                    jjt += c * c.transpose();
                }
            }
            let Some(ch) = jjt.cholesky() else { break };
            let y = ch.solve(&e);
            let mut newly = false;
            for i in 0..n {
                dq[i] = if frozen[i] { 0.0 } else { column(data, i).dot(&y) };
                let r = &ranges[i];
                let at_max = q[i] >= r.max - 1e-12 && dq[i] > 0.0;
                let at_min = q[i] <= r.min + 1e-12 && dq[i] < 0.0;
                if !frozen[i] && !r.is_full_turn() && (at_max || at_min) {
                    frozen[i] = true;
                    newly = true;
                }
            }
            if !newly {
                break;
            }
        }
        for i in 0..n {
            trial[i] = project(q[i] + dq[i], &ranges[i]);
        }
        // The trial's Jacobian with its pose: most steps are accepted, and the pose is the
        // same arithmetic either way, so computing both once beats the pose now and pose and
        // Jacobian again on acceptance (docs/PERFORMANCE.md).
        let trial_pose = chain.jacobian_from(&Pose::IDENTITY, trial, trial_data);
        let (te, tpe, toe) = pose_error(target, &trial_pose, inv_l, opts.position_only);
        let trial_energy = 0.5 * te.norm_squared();
        if trial_energy < energy {
            q.copy_from_slice(trial);
            std::mem::swap(data, trial_data);
            (e, pe, oe, energy) = (te, tpe, toe, trial_energy);
            mu = (mu * 0.1).max(1.0);
        } else {
            mu *= 10.0;
            if mu > 1e12 {
                stop = Stop::Stalled;
                break;
            }
        }
    }
    if stop == Stop::MaxIterations && converged(pe, oe, opts) {
        stop = Stop::Converged;
    }
    IkResult { q: q.clone(), success: stop == Stop::Converged, position_error: pe, orientation_error: oe, iterations, stop }
}

/// How many starts [`solve_many`] tries, and the seed of the random ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Restarts {
    /// Starts (at least one).
    pub starts: usize,
    /// Seed of the ChaCha8 generator of the random starts.
    pub seed: u64,
}

/// Several solves of one target.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IkSolutions {
    /// The successful solutions that are distinct from every earlier one (joint-space distance
    /// above `opts.distinct_threshold`), in the order of their starts.
    pub solutions: Vec<IkResult>,
    /// The attempt with the smallest scaled error (the first solution when there is one).
    pub best: IkResult,
    /// Starts tried.
    pub starts: usize,
    /// Starts that converged (distinct or not).
    pub converged: usize,
}

/// `starts` solves of `target` (at least one): from `q0` when given, then from configurations
/// drawn uniformly inside `ranges` by a ChaCha8 generator seeded with `seed` (the same seed
/// gives the same starts and, the solver being deterministic, the same solutions). Returns
/// the distinct successful solutions and the best attempt.
pub fn solve_many(
    chain: &Chain,
    target: &Pose,
    q0: Option<&[f64]>,
    ranges: &[JointRange],
    opts: &IkOptions,
    restarts: Restarts,
    scratch: &mut IkScratch,
) -> IkSolutions {
    let starts = restarts.starts.max(1);
    let mut rng = ChaCha8Rng::seed_from_u64(restarts.seed);
    let inv_l = 1.0 / opts.length_scale.unwrap_or_else(|| chain_length(chain));
    let scaled = |r: &IkResult| {
        let o = if opts.position_only { 0.0 } else { r.orientation_error };
        (r.position_error * inv_l).powi(2) + o * o
    };
    let mut start = vec![0.0; chain.dof()];
    let mut solutions: Vec<IkResult> = Vec::new();
    let mut best: Option<IkResult> = None;
    let mut converged = 0;
    for k in 0..starts {
        match (k, q0) {
            (0, Some(q)) => start.copy_from_slice(q),
            _ => start.iter_mut().zip(ranges).for_each(|(s, r)| *s = r.min + rng.gen::<f64>() * r.width()),
        }
        let r = solve(chain, target, &start, ranges, opts, scratch);
        if r.success {
            converged += 1;
            if solutions.iter().all(|s| joint_distance(&s.q, &r.q, ranges) > opts.distinct_threshold) {
                solutions.push(r.clone());
            }
        }
        let better = match &best {
            None => true,
            Some(b) => (r.success && !b.success) || (r.success == b.success && !b.success && scaled(&r) < scaled(b)),
        };
        if better {
            best = Some(r);
        }
    }
    IkSolutions { solutions, best: best.expect("at least one start"), starts, converged }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{self, Model};

    fn examples(name: &str) -> Model {
        let path = format!("{}/../../examples/models/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        model::load(&path, None).unwrap()
    }

    fn random_inside(rng: &mut ChaCha8Rng, ranges: &[JointRange]) -> Vec<f64> {
        ranges.iter().map(|r| r.min + rng.gen::<f64>() * r.width()).collect()
    }

    fn pose_gap(a: &Pose, b: &Pose) -> (f64, f64) {
        let dp = ((a.p[0] - b.p[0]).powi(2) + (a.p[1] - b.p[1]).powi(2) + (a.p[2] - b.p[2]).powi(2)).sqrt();
        let dr = rotation_error(&a.r, &b.r);
        (dp, (dr[0] * dr[0] + dr[1] * dr[1] + dr[2] * dr[2]).sqrt())
    }

    /// Random q inside the limits → FK → IK from other starts → FK of the solution matches.
    fn round_trips(m: &Model, opts: &IkOptions, cases: usize, starts: usize, min_rate: f64) {
        let chain = Chain::new(m);
        let ranges = m.physical_limits();
        let mut scratch = IkScratch::new(&chain);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut ok = 0;
        for case in 0..cases {
            let q = random_inside(&mut rng, &ranges);
            let target = chain.forward(&q);
            let q0 = random_inside(&mut rng, &ranges);
            let s = solve_many(&chain, &target, Some(&q0), &ranges, opts, Restarts { starts, seed: case as u64 }, &mut scratch);
            if s.best.success {
                ok += 1;
                for sol in &s.solutions {
                    let (dp, dr) = pose_gap(&chain.forward(&sol.q), &target);
                    assert!(dp <= opts.position_tolerance * 1.0001, "{}: case {case}: position {dp}", m.name());
                    if !opts.position_only {
                        assert!(dr <= opts.orientation_tolerance * 1.0001, "{}: case {case}: orientation {dr}", m.name());
                    }
                    assert!(sol.q.iter().zip(&ranges).all(|(x, r)| r.contains(*x)), "{}: outside the limits", m.name());
                }
            }
        }
        let rate = ok as f64 / cases as f64;
        assert!(rate >= min_rate, "{}: {ok} of {cases} round trips succeeded", m.name());
    }

    #[test]
    fn round_trips_on_the_presets_and_example_arms() {
        let o = IkOptions::default();
        round_trips(&model::preset("ssrms-5m").unwrap(), &o, 100, 4, 1.0);
        round_trips(&model::preset("ssrms").unwrap(), &o, 50, 4, 1.0);
        round_trips(&examples("spherical-6r"), &o, 100, 4, 1.0);
        round_trips(&examples("kuka-iiwa14"), &o, 50, 8, 0.98);
        round_trips(&examples("franka-panda"), &o, 50, 8, 0.98);
    }

    #[test]
    fn round_trips_with_locked_joints() {
        let o = IkOptions::default();
        let m = model::preset("ssrms-5m").unwrap();
        round_trips(&m.locked_at(crate::JointNumber(2), (-15f64).to_radians()).unwrap(), &o, 50, 8, 0.96);
        let two = m.locked_all(&[(crate::JointNumber(4), 30f64.to_radians()), (crate::JointNumber(7), 0.0)]).unwrap();
        // Five joints left: the full pose is over-determined, so only the position is asked for.
        round_trips(&two, &IkOptions { position_only: true, ..o }, 50, 8, 1.0);
    }

    #[test]
    fn elbow_3r_position_only_and_full_pose() {
        let m = examples("elbow-3r");
        round_trips(&m, &IkOptions { position_only: true, ..Default::default() }, 100, 2, 1.0);
        // The pose of a reachable configuration: some start finds the branch that also has
        // its orientation.
        round_trips(&m, &IkOptions::default(), 50, 16, 1.0);
    }

    #[test]
    fn an_unreachable_target_fails_with_the_closest_pose() {
        let m = examples("spherical-6r");
        let chain = Chain::new(&m);
        let ranges = m.physical_limits();
        let target = Pose { r: crate::kinematics::I3, p: [5.0, 0.0, 0.0] };
        let mut scratch = IkScratch::new(&chain);
        let s = solve_many(&chain, &target, None, &ranges, &IkOptions::default(), Restarts { starts: 4, seed: 1 }, &mut scratch);
        assert!(!s.best.success && s.solutions.is_empty() && s.best.position_error.is_finite());
        // Position only. Reach 2.1 m: the closest point is 2.9 m away.
        let o = IkOptions { position_only: true, ..Default::default() };
        let s = solve_many(&chain, &target, None, &ranges, &o, Restarts { starts: 4, seed: 1 }, &mut scratch);
        assert!(!s.best.success && s.solutions.is_empty());
        assert!((s.best.position_error - 2.9).abs() < 1e-3, "{}", s.best.position_error);
    }

    #[test]
    fn limits_are_respected() {
        // Narrow limits that exclude the target configuration's elbow branch.
        let m = model::preset("ssrms-5m").unwrap();
        let chain = Chain::new(&m);
        let ranges: Vec<JointRange> = m.physical_limits().iter().map(|_| JointRange::from_degrees(-40.0, 40.0)).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut scratch = IkScratch::new(&chain);
        for _ in 0..30 {
            let q = random_inside(&mut rng, &ranges);
            let target = chain.forward(&q);
            let s = solve_many(&chain, &target, None, &ranges, &IkOptions::default(), Restarts { starts: 6, seed: 2 }, &mut scratch);
            assert!(s.best.success);
            assert!(s.best.q.iter().zip(&ranges).all(|(x, r)| r.contains(*x)));
        }
    }

    #[test]
    fn same_seed_same_solutions() {
        let m = model::preset("ssrms-5m").unwrap();
        let chain = Chain::new(&m);
        let ranges = m.physical_limits();
        let target = chain.forward(&[0.3, -0.5, 0.4, 1.0, -0.7, 0.2, 0.1]);
        let run = |seed| {
            solve_many(&chain, &target, None, &ranges, &IkOptions::default(), Restarts { starts: 8, seed }, &mut IkScratch::new(&chain))
        };
        let a = run(5);
        assert_eq!(a, run(5));
        assert!(a.solutions.len() >= 2, "a 7-joint arm: a family of solutions");
        // And from threads: the same bits.
        let b = std::thread::scope(|s| s.spawn(|| run(5)).join().unwrap());
        assert_eq!(a, b);
    }

    #[test]
    fn projection_and_wrapped_distance() {
        let full = JointRange::from_degrees(-180.0, 180.0);
        let part = JointRange::from_degrees(-90.0, 90.0);
        assert!((project(190f64.to_radians(), &full) - (-170f64).to_radians()).abs() < 1e-12);
        assert_eq!(project(2.0, &part), part.max);
        assert_eq!(project(-7.0, &part), part.min.max(-7.0 + TAU).min(part.max));
        let a = [179f64.to_radians()];
        let b = [(-179f64).to_radians()];
        assert!((joint_distance(&a, &b, &[full]) - 2f64.to_radians()).abs() < 1e-12);
    }

    /// Closed-form IK of examples/models/spherical-6r.toml (standard DH, a2 = 1, d4 = 0.8,
    /// d6 = 0.3, α = 90, 0, 90, −90, 90, 0°). The wrist centre c = p − 0.3·z_tool is
    /// (c₁X, s₁X, Y) with X = cos q2 + 0.8 sin(q2+q3), Y = sin q2 − 0.8 cos(q2+q3): q1 from
    /// its azimuth (two choices, X = ±ρ), (q2, q3) from the planar 2R arm of lengths 1 and 0.8
    /// (two elbows), then R₃ᵀR = Rz(q4)·Ry(q5)·Rz(q6) (two wrists): up to 8 solutions.
    fn spherical_6r_closed_form(t: &Pose) -> Vec<[f64; 6]> {
        let z = [t.r[0][2], t.r[1][2], t.r[2][2]];
        let c = [t.p[0] - 0.3 * z[0], t.p[1] - 0.3 * z[1], t.p[2] - 0.3 * z[2]];
        let rho = (c[0] * c[0] + c[1] * c[1]).sqrt();
        let mut out = Vec::new();
        let wrap = |a: f64| (a + PI).rem_euclid(TAU) - PI;
        for (q1, x) in [(c[1].atan2(c[0]), rho), (wrap(c[1].atan2(c[0]) + PI), -rho)] {
            let y = c[2];
            let cos3 = (x * x + y * y - 1.0 - 0.64) / 1.6;
            if cos3.abs() > 1.0 {
                continue;
            }
            for t3 in [cos3.acos(), -cos3.acos()] {
                let q2 = y.atan2(x) - (0.8 * t3.sin()).atan2(1.0 + 0.8 * t3.cos());
                let q3 = t3 + PI / 2.0;
                // R03 = Rz(q1)·Rx(90°)·Rz(q2+q3)·Rx(90°).
                let rz = |a: f64| Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), a);
                let rx = |a: f64| Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), a);
                let r03 = rz(q1) * rx(PI / 2.0) * rz(q2 + q3) * rx(PI / 2.0);
                let rt = Matrix3::from_fn(|i, j| t.r[i][j]);
                let w = r03.matrix().transpose() * rt;
                let c5 = w[(2, 2)].clamp(-1.0, 1.0);
                for sign in [1.0, -1.0] {
                    let q5 = sign * c5.acos();
                    let q4 = (sign * w[(1, 2)]).atan2(sign * w[(0, 2)]);
                    let q6 = (sign * w[(2, 1)]).atan2(-sign * w[(2, 0)]);
                    out.push([wrap(q1), wrap(q2), wrap(q3), wrap(q4), wrap(q5), wrap(q6)]);
                }
            }
        }
        out
    }

    #[test]
    fn spherical_6r_matches_its_closed_form() {
        let m = examples("spherical-6r");
        let chain = Chain::new(&m);
        let ranges = m.physical_limits();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut scratch = IkScratch::new(&chain);
        let opts = IkOptions { position_tolerance: 1e-9, orientation_tolerance: 1e-9, ..Default::default() };
        let mut found_all = 0;
        let cases = 40;
        for case in 0..cases {
            let q = random_inside(&mut rng, &ranges);
            let target = chain.forward(&q);
            let closed = spherical_6r_closed_form(&target);
            // The closed form is right: every branch reproduces the target, and q is one of them.
            assert_eq!(closed.len(), 8, "case {case}");
            for c in &closed {
                let (dp, dr) = pose_gap(&chain.forward(c), &target);
                assert!(dp < 1e-9 && dr < 1e-9, "case {case}: closed form {c:?}: {dp} {dr}");
            }
            assert!(closed.iter().any(|c| joint_distance(c, &q, &ranges) < 1e-6), "case {case}: q not among the closed form");
            // Every numerical solution is one of the closed-form set.
            let s = solve_many(&chain, &target, None, &ranges, &opts, Restarts { starts: 48, seed: case }, &mut scratch);
            assert!(!s.solutions.is_empty(), "case {case}");
            for sol in &s.solutions {
                let d = closed.iter().map(|c| joint_distance(c, &sol.q, &ranges)).fold(f64::INFINITY, f64::min);
                assert!(d < 1e-6, "case {case}: solution {:?} is {d} rad from the closed form", sol.q);
            }
            // And, with enough starts, the whole set is found (the 8 are distinct unless the
            // configuration is close to a singularity).
            if s.solutions.len() == 8 {
                found_all += 1;
            }
        }
        assert!(found_all >= cases * 3 / 4, "all 8 closed-form solutions found in only {found_all} of {cases} cases");
    }
}
