//! The documents of the single-analysis commands' `--json` output (docs/RESULTS.md), built
//! here so that the CLI and the Python package's `to_dict()` write one schema from one code
//! path: [`Document`] (what was asked, and the result) and the results that are more than one
//! library value ([`WorkspaceReport`], [`SweepReport`], [`FreeswingReport`]).

use crate::ckpi::{Ckpi, CkpiDefinition};
use crate::criterion::Criterion;
use crate::error::Result;
use crate::freeswing::{optimal_lock_angle, FreeSwingResult};
use crate::model::{JointRange, Model};
use crate::settings::Settings;
use crate::strategy::JointState;
use crate::sweep::Sweep;
use crate::units::SCHEMA_VERSION;
use crate::workspace::{convergence, ConvergencePoint, EvalOptions, Evaluator, WorkspaceResult};
use serde::Serialize;
use std::sync::Arc;

/// Every `--json` document: what was asked and the library's result as it serialises itself.
#[derive(Clone, Debug, Serialize)]
pub struct Document<T: Serialize> {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The command (`workspace`, `sweep`, …).
    pub command: &'static str,
    /// The model's name.
    pub model: String,
    /// N, for the analyses that sample.
    pub samples: Option<usize>,
    /// The seed of the samples, for the analyses that sample.
    pub seed: Option<u64>,
    /// The CKPI definition in force (cost transform, fluctuation sub-indices).
    pub ckpi_definition: Option<CkpiDefinition>,
    /// How W_OP and W_OF were estimated: `"ik"` (their boundaries decided by inverse
    /// kinematics) or `"closing"` (the forward samples' alone).
    pub orientation_estimator: Option<&'static str>,
    /// Wall time of the analysis.
    pub seconds: f64,
    /// The result.
    pub result: T,
}

impl<T: Serialize> Document<T> {
    /// The document of `result`, computed by `command` on `model` with `settings` in `seconds`.
    pub fn new(command: &'static str, model: &Model, settings: Option<&Settings>, seconds: f64, result: T) -> Self {
        Document {
            schema_version: SCHEMA_VERSION,
            command,
            model: model.name().to_string(),
            samples: settings.map(|s| s.samples),
            seed: settings.map(|s| s.seed),
            ckpi_definition: settings.map(|s| s.ckpi_definition()),
            orientation_estimator: settings.map(|s| crate::settings::orientation_estimator_name(s.eval.orientation_ik)),
            seconds,
            result,
        }
    }
}

/// A workspace evaluation computing every index, with its convergence record.
#[derive(Clone, Debug, Serialize)]
pub struct WorkspaceReport {
    /// The evaluation at N.
    #[serde(flatten)]
    pub workspace: WorkspaceResult,
    /// The ranges of the moving joints.
    pub limits: Vec<JointState>,
    /// The figures at N/4, N/2 and N.
    pub convergence: Vec<ConvergencePoint>,
    /// |ΔW_P / W_P| from N/2 to N (the absolute change when W_P = 0).
    pub reachable_volume_relative_change: f64,
    /// |ΔW_OF / W_OF| from N/2 to N (the absolute change when W_OF = 0).
    pub full_orientation_volume_relative_change: f64,
    /// Seconds of the evaluation at N alone.
    #[serde(skip)]
    pub evaluation_seconds: f64,
}

impl WorkspaceReport {
    /// What each of its evaluations computes: every index, and every figure reported, so W_OP
    /// decided by IK too with `orientation_ik` (also what [`crate::estimate::workspace`] costs).
    pub fn eval_options(settings: &Settings) -> EvalOptions {
        EvalOptions { partial_orientation_ik: true, ..Criterion::CKPI.eval_options(&settings.eval).single() }
    }

    /// Evaluates `model` with its moving joints over `ranges`, every index computed (as the
    /// CKPI needs them), then at N/4, N/2 and N.
    pub fn evaluate(model: &Model, ranges: &[JointRange], settings: &Settings) -> WorkspaceReport {
        let opts = Self::eval_options(settings);
        let samples = settings.joint_samples(model);
        let started = std::time::Instant::now();
        let workspace = Evaluator::new().evaluate(model, ranges, &samples, &opts);
        let evaluation_seconds = started.elapsed().as_secs_f64();
        settings.progress.step("convergence at N/4, N/2, N");
        let convergence = convergence(model, ranges, &samples, &opts, &workspace);
        let settled = |f: fn(&ConvergencePoint) -> f64| {
            let (a, b) = (f(&convergence[convergence.len() - 2]), f(&convergence[convergence.len() - 1]));
            if b == 0.0 {
                (a - b).abs()
            } else {
                ((b - a) / b).abs()
            }
        };
        WorkspaceReport {
            limits: ranges.iter().zip(model.joints()).map(|(r, j)| JointState { joint: j.number, limits: *r }).collect(),
            reachable_volume_relative_change: settled(|c| c.reachable_volume_m3),
            full_orientation_volume_relative_change: settled(|c| c.full_orientation_volume_m3),
            workspace,
            convergence,
            evaluation_seconds,
        }
    }
}

/// A sweep and its CKPI.
#[derive(Clone, Debug, Serialize)]
pub struct SweepReport {
    /// Every sub-index at every lock angle (shared with the sweep cache).
    #[serde(serialize_with = "shared")]
    pub sweep: Arc<Sweep>,
    /// CI and m·CI per angle, and the entropy weights.
    pub ckpi: Ckpi,
    /// The same with W_OF at its lower bound, 0, where it is not resolved in K
    /// ([`Sweep::with_unresolved_full_orientation_at_zero`]): with `ckpi`, the two ends of
    /// what W_OF's unknown bias leaves open. `None` (null) where W_OF is resolved at every angle
    /// or was not decided by IK.
    pub ckpi_at_full_orientation_lower_bound: Option<Ckpi>,
}

impl SweepReport {
    /// Locks joint `joint` of `model` at the multiples of the settings' Δq inside its entry
    /// of `ranges` (the other moving joints over theirs), computing every index, and weighs
    /// the sub-indices into the CKPI under the settings' cost transform.
    pub fn evaluate(model: &Model, ranges: &[JointRange], joint: crate::JointNumber, settings: &Settings) -> Result<SweepReport> {
        let i = model.check_moving(joint, "sweep")?;
        let angles = crate::sweep::sweep_angles(ranges[i], settings.step);
        let sweep = settings.sweep_at(model, ranges, joint, angles, &Criterion::CKPI)?;
        let ckpi = sweep.ckpi(settings.transform);
        let ckpi_at_full_orientation_lower_bound = sweep.with_unresolved_full_orientation_at_zero().map(|l| l.ckpi(settings.transform));
        Ok(SweepReport { sweep, ckpi, ckpi_at_full_orientation_lower_bound })
    }
}

/// A value the cache shares, written as the value.
fn shared<T: Serialize, S: serde::Serializer>(v: &Arc<T>, s: S) -> std::result::Result<S::Ok, S::Error> {
    T::serialize(v, s)
}

/// The treatment of a free-swinging joint and how its value is judged.
#[derive(Clone, Debug, Serialize)]
pub struct FreeswingReport {
    /// The criterion, as written.
    pub criterion: String,
    /// The optimal lock angle and the sweep it was chosen from.
    #[serde(flatten)]
    pub treatment: FreeSwingResult,
    /// The criterion's threshold for the arm, when it has one.
    pub threshold: Option<f64>,
    /// Whether the value at the lock angle meets it…
    pub pass: Option<bool>,
    /// …and whether that verdict is within noise ([`Criterion::within_noise`]).
    pub within_noise: Option<bool>,
}

impl FreeswingReport {
    /// Treats joint `joint` of `model`, free-swinging and stopped at `stop` (radians), the
    /// other joints over their physical limits, by `criterion`.
    pub fn treat(
        model: &Model,
        joint: crate::JointNumber,
        stop: f64,
        criterion: &Criterion,
        settings: &Settings,
    ) -> Result<FreeswingReport> {
        let physical = model.physical_limits();
        let treatment = optimal_lock_angle(model, &physical, joint, stop, criterion, settings)?;
        let threshold = criterion.threshold.is_some().then(|| settings.threshold(model, &physical, criterion)).transpose()?;
        let pass = threshold.map(|t| criterion.satisfied(treatment.value, t));
        let within_noise = threshold.map(|t| Criterion::within_noise(treatment.value, t, treatment.standard_error));
        Ok(FreeswingReport { criterion: criterion.to_string(), treatment, threshold, pass, within_noise })
    }
}

/// What `ik` is asked, in metres and radians (docs/DEFINITIONS.md §17): the CLI's flags and
/// Python's `Model.ik` map onto it, and [`IkRequest::solve`] validates it before it solves.
#[derive(Clone, Debug, PartialEq)]
pub struct IkRequest {
    /// The target tool point in the base frame, m.
    pub position: [f64; 3],
    /// The target orientation, URDF roll-pitch-yaw (as `fk` gives it), rad.
    pub rpy: [f64; 3],
    /// The first start, one angle per moving joint inside its limits (rad); the other starts
    /// are random.
    pub q0: Option<Vec<f64>>,
    /// Solve for the position only (arms with fewer than 6 moving joints).
    pub position_only: bool,
    /// Starts, 1 to [`MAX_IK_STARTS`].
    pub starts: usize,
    /// Seed of the random starts.
    pub seed: u64,
    /// Two solutions are distinct when their joint-space distance exceeds this, rad.
    pub distinct: f64,
}

/// Starts of an `ik` request unless told (the CLI's `--starts`, Python's `starts`).
pub const DEFAULT_IK_STARTS: usize = 8;

/// The distinctness threshold of an `ik` request unless told, degrees.
pub const DEFAULT_IK_DISTINCT_DEG: f64 = 1.0;

/// Most starts an `ik` request may ask for: each is a solve of up to 200 iterations, so this
/// bounds a request to seconds.
pub const MAX_IK_STARTS: usize = 10_000;

impl IkRequest {
    /// The position and roll-pitch-yaw (rad) of a homogeneous transform given as its rows (as
    /// `fk` returns it): an error when it is not a rigid transform (finite, its last row
    /// [0, 0, 0, 1], its rotation orthonormal with determinant +1 to 10⁻⁶).
    pub fn target_of(t: &[[f64; 4]; 4]) -> Result<([f64; 3], [f64; 3])> {
        let bad = |why: &str| Err(crate::Error::invalid("ik", "pose", format!("{t:?}"), why.to_string()));
        if !t.iter().flatten().all(|x| x.is_finite()) {
            return bad("must be finite");
        }
        if t[3] != [0.0, 0.0, 0.0, 1.0] {
            return bad("the last row of a homogeneous transform is [0, 0, 0, 1]");
        }
        let r = nalgebra::Matrix3::from_fn(|i, j| t[i][j]);
        if (r.transpose() * r - nalgebra::Matrix3::identity()).amax() > 1e-6 || (r.determinant() - 1.0).abs() > 1e-6 {
            return bad("its upper-left 3×3 block must be a rotation (orthonormal, determinant +1)");
        }
        let (roll, pitch, yaw) = nalgebra::Rotation3::from_matrix(&r).euler_angles();
        Ok(([t[0][3], t[1][3], t[2][3]], [roll, pitch, yaw]))
    }

    /// The solves of the request on `model`'s moving joints over their physical limits:
    /// an error naming the field when the request is not valid (an unreachable pose is an
    /// answer, `success: false`, not an error).
    pub fn solve(&self, model: &Model) -> Result<IkReport> {
        use crate::ik::{solve_many, IkOptions, IkScratch, Restarts};
        use crate::kinematics::{Chain, Pose};
        let bad = |field: &str, value: String, why: String| Err(crate::Error::invalid("ik", field, value, why));
        for (&x, name) in self.position.iter().zip(["x", "y", "z"]) {
            if !(x.is_finite() && x.abs() <= crate::model::MAX_LENGTH_M) {
                return bad(name, format!("{x} m"), format!("must be a finite length within ±{} m", crate::model::MAX_LENGTH_M));
            }
        }
        for (&a, name) in self.rpy.iter().zip(["roll", "pitch", "yaw"]) {
            if !a.is_finite() {
                return bad(name, crate::units::degrees_and_radians(a), "must be a finite angle".into());
            }
        }
        let ranges = model.physical_limits();
        if let Some(q) = &self.q0 {
            if q.len() != ranges.len() {
                return bad("q0", q.len().to_string(), format!("the model `{}` has {} moving joints", model.name(), ranges.len()));
            }
            for (j, (&x, r)) in q.iter().zip(&ranges).enumerate() {
                if !(x.is_finite() && r.contains(x)) {
                    let joint = model.joints()[j].number;
                    return bad(
                        "q0",
                        format!("J{joint} = {}", crate::units::degrees_and_radians(x)),
                        format!("outside the limits {:?}°", r.degrees()),
                    );
                }
            }
        }
        if !(1..=MAX_IK_STARTS).contains(&self.starts) {
            return bad("starts", self.starts.to_string(), format!("must be from 1 to {MAX_IK_STARTS}"));
        }
        if !(self.distinct.is_finite() && self.distinct > 0.0) {
            return bad("distinct", crate::units::degrees_and_radians(self.distinct), "must be a positive angle".into());
        }
        let target = crate::model::isometry_xyz_rpy(self.position, self.rpy);
        let chain = Chain::new(model);
        let opts = IkOptions { position_only: self.position_only, distinct_threshold: self.distinct, ..Default::default() };
        let mut scratch = IkScratch::new(&chain);
        let restarts = Restarts { starts: self.starts, seed: self.seed };
        let r = solve_many(&chain, &Pose::from_isometry(&target), self.q0.as_deref(), &ranges, &opts, restarts, &mut scratch);
        let to_deg = |q: &[f64]| q.iter().map(|x| crate::units::degrees(*x)).collect::<Vec<f64>>();
        Ok(IkReport {
            target: IkTarget { position_m: self.position, rpy_deg: self.rpy.map(crate::units::degrees) },
            position_only: self.position_only,
            success: r.best.success,
            position_error_m: r.best.position_error,
            orientation_error_deg: r.best.orientation_error.to_degrees(),
            best_q_deg: to_deg(&r.best.q),
            stop: r.best.stop,
            starts: r.starts,
            converged: r.converged,
            seed: self.seed,
            distinct_deg: crate::units::degrees(self.distinct),
            position_tolerance_m: opts.position_tolerance,
            orientation_tolerance_deg: opts.orientation_tolerance.to_degrees(),
            solutions: r
                .solutions
                .iter()
                .map(|s| IkSolutionRecord {
                    q_deg: to_deg(&s.q),
                    position_error_m: s.position_error,
                    orientation_error_deg: s.orientation_error.to_degrees(),
                    iterations: s.iterations,
                })
                .collect(),
        })
    }
}

/// `ik`'s result (docs/RESULTS.md): the best attempt, and the distinct converged solutions.
#[derive(Clone, Debug, Serialize)]
pub struct IkReport {
    /// The pose asked for.
    pub target: IkTarget,
    /// Whether only the position was solved for.
    pub position_only: bool,
    /// Whether the best attempt converged.
    pub success: bool,
    /// The best attempt's position error, m.
    pub position_error_m: f64,
    /// Its orientation error, degrees.
    pub orientation_error_deg: f64,
    /// Its joint angles, degrees.
    pub best_q_deg: Vec<f64>,
    /// Why it stopped.
    pub stop: crate::ik::Stop,
    /// Starts tried.
    pub starts: usize,
    /// Starts that converged (distinct or not).
    pub converged: usize,
    /// Seed of the random starts.
    pub seed: u64,
    /// The distinctness threshold, degrees.
    pub distinct_deg: f64,
    /// The solver's tolerances.
    pub position_tolerance_m: f64,
    /// See `position_tolerance_m`, degrees.
    pub orientation_tolerance_deg: f64,
    /// The distinct converged solutions, in the order of their starts.
    pub solutions: Vec<IkSolutionRecord>,
}

/// The pose an `ik` request asked for.
#[derive(Clone, Debug, Serialize)]
pub struct IkTarget {
    /// Tool point, m.
    pub position_m: [f64; 3],
    /// Roll-pitch-yaw, degrees.
    pub rpy_deg: [f64; 3],
}

/// One distinct solution of an `ik` request.
#[derive(Clone, Debug, Serialize)]
pub struct IkSolutionRecord {
    /// Joint angles of the moving joints, degrees.
    pub q_deg: Vec<f64>,
    /// Position error, m.
    pub position_error_m: f64,
    /// Orientation error, degrees.
    pub orientation_error_deg: f64,
    /// Iterations the solve took.
    pub iterations: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A transform built from a position and roll-pitch-yaw gives them back (away from
    /// pitch ±90°, where roll and yaw share one axis); transforms that are not rigid are refused.
    #[test]
    fn ik_target_of_a_transform() {
        for (xyz, rpy) in [([1.0, -2.0, 0.5], [0.3, -0.7, 2.9]), ([0.0, 0.0, 0.0], [-3.0, 1.2, -0.1])] {
            let iso = crate::model::isometry_xyz_rpy(xyz, rpy);
            let m = iso.to_homogeneous();
            let t: [[f64; 4]; 4] = std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]));
            let (p, r) = IkRequest::target_of(&t).unwrap();
            assert!((0..3).all(|i| (p[i] - xyz[i]).abs() < 1e-12 && (r[i] - rpy[i]).abs() < 1e-12), "{p:?} {r:?}");
            let mut scaled = t;
            scaled[0][0] *= 1.01;
            let mut mirrored = t;
            (0..3).for_each(|i| mirrored[i][2] = -mirrored[i][2]);
            let mut last = t;
            last[3][0] = 1e-3;
            for bad in [scaled, mirrored, last] {
                assert!(IkRequest::target_of(&bad).is_err(), "{bad:?}");
            }
        }
    }
}
