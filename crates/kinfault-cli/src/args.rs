//! Command-line grammar (clap derive). Joints are numbered from 1, angles are degrees.

use clap::{Args, Parser, Subcommand};
use kinfault::error::{Error, Result};
use kinfault::settings::{DEFAULT_MAX_ITERATIONS, DEFAULT_SAMPLES, DEFAULT_TIE_TOLERANCE, DEFAULT_TOLERANCE_DEG};
use kinfault::JointNumber;

#[derive(Parser)]
#[command(
    name = "kinfault",
    version = concat!(env!("CARGO_PKG_VERSION"), " (", env!("KINFAULT_GIT_REVISION"), ")"),
    about = "Joint-failure analysis of redundant serial arms (space manipulators first)",
    long_about = "Joint-failure analysis of redundant serial arms. Implements the prevention \
(artificial joint limits), treatment (free-swinging lock angle) and coping strategies of \
\"Coping Strategy for Multi-Joint Multi-Type Asynchronous Failure of a Space Manipulator\". \
Joints are numbered from 1; angles are in degrees; lengths in metres."
)]
pub struct Cli {
    /// No progress and no notes on stderr (warnings and errors are still printed). Progress
    /// is drawn only on a terminal anyway, and never with --json.
    #[arg(long, short, global = true)]
    pub quiet: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// The main job: reproduce the paper's Section IV and write results.json, CSV files and report.html.
    Paper(PaperArgs),
    /// Describe a model.
    Model {
        #[command(subcommand)]
        action: ModelAction,
    },
    /// Tool pose at one configuration.
    Fk(FkArgs),
    /// Inverse kinematics: joint angles that reach a tool pose (as `fk` prints it).
    Ik(IkArgs),
    /// Local indices (singular values, s, k, D, w) of configurations.
    Indices(IndicesArgs),
    /// Monte Carlo workspace volumes (W_P, W_OP, W_OF) and global indices.
    Workspace(WorkspaceArgs),
    /// Lock one joint at every angle of its range: every sub-index, CI and m·CI per angle.
    Sweep(SweepArgs),
    /// Prevention strategy: artificial joint limits for a criterion.
    Limits(LimitsArgs),
    /// Treatment strategy: the optimal lock angle of a free-swinging joint.
    Freeswing(FreeswingArgs),
    /// Coping strategy over a scenario of failure events (TOML).
    Cope(CopeArgs),
    /// The CKPI threshold a task's single-aspect requirements imply (paper §IV.B).
    Threshold(ThresholdArgs),
    /// Failure-tolerance map: every single (and double) failure under the coping strategy.
    Tolerance(ToleranceArgs),
    /// Print a shell completion script, e.g. `kinfault completions bash > /etc/bash_completion.d/kinfault`.
    Completions {
        /// bash, zsh, fish, elvish or powershell.
        shell: clap_complete::Shell,
    },
    /// Print the man page (roff), e.g. `kinfault man > kinfault.1`.
    Man,
}

impl AnalysisArgs {
    /// `--cost-transform` and `--fluctuation`, the CKPI definition.
    pub fn ckpi(&self) -> (&str, &str) {
        (&self.cost_transform, &self.fluctuation)
    }
}

/// Options of the failure-analysis commands.
#[derive(Args, Clone)]
pub struct AnalysisArgs {
    /// Sweep step Δq in degrees [default: 3 when the CKPI is computed (sweep, threshold, a ckpi
    /// criterion: the paper's m = 120 angles over a turn), 1 for volume and single sub-index
    /// criteria]. Lock angles are the multiples of Δq inside a joint's range.
    #[arg(long, value_name = "DEG")]
    pub step: Option<f64>,
    /// How cost-type sub-indices (ŝ_G, k̄_G, k̂_G) become benefits in the CKPI: reciprocal or flip.
    #[arg(long, default_value = "reciprocal")]
    pub cost_transform: String,
    /// The CKPI's fluctuation sub-indices: cv (the coefficients of variation ŝ_G/s̄_G,
    /// k̂_G/k̄_G, which favour angles beside a singularity less than the spreads do;
    /// docs/REPRODUCTION.md) or spread (the paper's ŝ_G, k̂_G; docs/DEFINITIONS.md §8).
    #[arg(long, default_value = "cv", value_name = "spread|cv")]
    pub fluctuation: String,
}

#[derive(Args)]
pub struct SweepArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// The joint to lock (1-based).
    #[arg(long)]
    pub joint: JointNumber,
    /// Range of joint J in degrees instead of its physical limits (repeatable).
    #[arg(long = "limits", value_name = "J=MIN:MAX", allow_hyphen_values = true)]
    pub limits: Vec<String>,
    #[command(flatten)]
    pub analysis: AnalysisArgs,
    #[command(flatten)]
    pub sampling: SampleArgs,
    /// Print JSON.
    #[arg(long, conflicts_with = "csv")]
    pub json: bool,
    /// Print CSV.
    #[arg(long)]
    pub csv: bool,
}

/// A task's criterion and what happens to the healthy joints' limits after a lock.
#[derive(Args)]
pub struct TaskArgs {
    /// `volume:1500` (m³), `volume-ratio:0.4`, `ckpi:0.006`, `<sub-index>:<value>` or
    /// `<sub-index>-ratio:<value>`.
    #[arg(long)]
    pub criterion: String,
    /// release: healthy joints return to physical limits after a lock; maintain: they keep
    /// their artificial limits.
    #[arg(long)]
    pub mode: String,
}

#[derive(Args)]
pub struct LimitsArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    #[command(flatten)]
    pub task: TaskArgs,
    /// auto (the paper's Table 3), single-pass or iterative.
    #[arg(long, default_value = "auto")]
    pub method: String,
    /// Convergence tolerance ν in degrees.
    #[arg(long, default_value_t = DEFAULT_TOLERANCE_DEG)]
    pub tolerance: f64,
    /// Largest number of passes K_max.
    #[arg(long, default_value_t = DEFAULT_MAX_ITERATIONS)]
    pub max_iterations: usize,
    #[command(flatten)]
    pub analysis: AnalysisArgs,
    #[command(flatten)]
    pub sampling: SampleArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct FreeswingArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// The free-swinging joint (1-based).
    #[arg(long)]
    pub joint: JointNumber,
    /// Angle where the joint came to rest, degrees.
    #[arg(long, allow_hyphen_values = true)]
    pub stop: f64,
    /// What to maximise (`volume`, `ckpi`, a sub-index), optionally with a threshold to judge.
    #[arg(long, default_value = "ckpi")]
    pub criterion: String,
    /// Relative tolerance within which values tie with the best.
    #[arg(long, default_value_t = DEFAULT_TIE_TOLERANCE)]
    pub tie_tolerance: f64,
    #[command(flatten)]
    pub analysis: AnalysisArgs,
    #[command(flatten)]
    pub sampling: SampleArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct CopeArgs {
    /// A preset, DH table or URDF file.
    #[arg(long, default_value = "ssrms-5m")]
    pub model: String,
    /// URDF only: the chain's end link.
    #[arg(long)]
    pub tip: Option<String>,
    /// Scenario file (TOML): criterion, mode, step and [[events]].
    #[arg(long)]
    pub scenario: String,
    /// How cost-type sub-indices become benefits in the CKPI: reciprocal or flip.
    #[arg(long, default_value = "reciprocal")]
    pub cost_transform: String,
    /// The CKPI's fluctuation sub-indices: cv (the coefficients of variation ŝ_G/s̄_G,
    /// k̂_G/k̄_G, which favour angles beside a singularity less than the spreads do;
    /// docs/REPRODUCTION.md) or spread (the paper's ŝ_G, k̂_G; docs/DEFINITIONS.md §8).
    #[arg(long, default_value = "cv", value_name = "spread|cv")]
    pub fluctuation: String,
    #[command(flatten)]
    pub sampling: SampleArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct PaperArgs {
    /// A study file (TOML: cases, scenario, analysis joint, settings; examples/studies/) [default:
    /// the paper's Section IV]. Without one, on an arm other than ssrms-5m, absolute volume
    /// thresholds are read as the same fraction of the arm's healthy W_P as on ssrms-5m.
    #[arg(long, value_name = "FILE")]
    pub study: Option<String>,
    /// A preset, DH table or URDF file (a redundant arm: 7 or more moving joints) [default: the
    /// study file's model, else ssrms-5m].
    #[arg(long)]
    pub model: Option<String>,
    /// URDF only: the chain's end link.
    #[arg(long)]
    pub tip: Option<String>,
    /// Small settings (N = 20,000, Δq = 5°, CKPI Δq = 3°) and W_OF from the forward samples' closing unless `--orientation-estimator` or the study file says otherwise: a preview of the pipeline in seconds (11 s here; 3 min with IK).
    #[arg(long)]
    pub quick: bool,
    /// Monte Carlo samples N [default: 200000, or 20000 with --quick].
    #[arg(long)]
    pub samples: Option<usize>,
    /// Seed of the joint samples [default: 1].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Δq of the cases not judged by the CKPI (the paper's volume cases, Figs. 4–7), degrees
    /// [default: 1, or 5 with --quick].
    #[arg(long)]
    pub step: Option<f64>,
    /// Δq of the cases judged by the CKPI, the coping scenario, the lock-angle analysis and the
    /// map (the paper's Figs. 8–10), degrees [default: 3].
    #[arg(long)]
    pub ckpi_step: Option<f64>,
    /// How cost-type sub-indices (ŝ_G, k̄_G, k̂_G) become benefits in the CKPI: reciprocal or
    /// flip [default: the study file's, else reciprocal].
    #[arg(long)]
    pub cost_transform: Option<String>,
    /// The CKPI's fluctuation sub-indices: spread (the paper's ŝ_G, k̂_G, so that the study
    /// reproduces the paper) or cv (the coefficients of variation ŝ_G/s̄_G, k̂_G/k̄_G, the
    /// other commands' default; docs/DEFINITIONS.md §8) [default: the study file's, else
    /// spread].
    #[arg(long, value_name = "spread|cv")]
    pub fluctuation: Option<String>,
    /// Error bars on W_OP and W_OF in every sweep, so in every CKPI error bar: Figs. 8 and 9
    /// and the map then include W_OF's noise, as Fig. 10 always does (Fig. 8 takes about a
    /// third longer) [default: the study file's, else off].
    #[arg(long)]
    pub orientation_error_bars: bool,
    /// The same as `--orientation-estimator ik`.
    #[arg(long, conflicts_with = "orientation_estimator")]
    pub orientation_ik: bool,
    /// How W_OF is estimated in every evaluation (docs/ESTIMATORS.md). `ik`: its boundary decided by inverse kinematics, the figures to trust for a locked arm's dexterous volume (13–16 min at the default settings on 2 cores; announced before it starts). `closing`: the forward samples' estimate alone (about 3 min), which on a locked arm can lie far above the volume reached in every orientation [default: the study file's `orientation_estimator`, else ik, or closing with --quick].
    #[arg(long, value_enum, value_name = "ESTIMATOR")]
    pub orientation_estimator: Option<OrientationEstimator>,
    /// Depth of the failure-tolerance map of the scenario's criterion (0: none, 1: single
    /// failures, 2: every ordered pair) [default: 2].
    #[arg(long)]
    pub tolerance_depth: Option<usize>,
    /// Output folder for results.json, the CSV files and report.html (replaced whole; a folder
    /// with other content is refused).
    #[arg(long, default_value = "out/paper")]
    pub out: String,
    /// Memory the run may use, GB (default: 80 % of the machine's).
    #[arg(long, value_name = "GB")]
    pub max_memory: Option<f64>,
    /// Print the summary as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct ThresholdArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// A single-aspect requirement (repeatable), e.g. `volume:1500`,
    /// `min_singular_value_mean:0.2`, `condition_number_mean:150`, `volume-ratio:0.4`.
    #[arg(long = "require", value_name = "SPEC", required = true)]
    pub requirements: Vec<String>,
    #[command(flatten)]
    pub analysis: AnalysisArgs,
    #[command(flatten)]
    pub sampling: SampleArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct ToleranceArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    #[command(flatten)]
    pub task: TaskArgs,
    /// 1: every single failure; 2: every ordered pair of failures of distinct joints.
    #[arg(long, default_value_t = 1)]
    pub depth: usize,
    /// Convergence tolerance ν of the artificial limits, degrees.
    #[arg(long, default_value_t = DEFAULT_TOLERANCE_DEG)]
    pub tolerance: f64,
    /// Largest number of passes K_max of the artificial limits.
    #[arg(long, default_value_t = DEFAULT_MAX_ITERATIONS)]
    pub max_iterations: usize,
    #[command(flatten)]
    pub analysis: AnalysisArgs,
    #[command(flatten)]
    pub sampling: SampleArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Write tolerance.json, tolerance.csv and tolerance.html into this folder.
    #[arg(long)]
    pub out: Option<String>,
}

#[derive(Subcommand)]
pub enum ModelAction {
    /// Name, joints (name, axis, limits), tool and reach of a model.
    Show {
        #[command(flatten)]
        model: ModelArgs,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
}

/// How to pick the arm.
#[derive(Args, Clone)]
pub struct ModelArgs {
    /// A preset (`ssrms`, `ssrms-5m`), a DH table (`*.toml`) or a URDF file (`*.urdf`).
    #[arg(long, default_value = "ssrms-5m")]
    pub model: String,
    /// URDF only: the link that ends the chain (default: the single leaf link).
    #[arg(long)]
    pub tip: Option<String>,
    /// Lock joint J at DEG degrees before anything else (repeatable), e.g. `--lock 2=-15`.
    #[arg(long = "lock", value_name = "J=DEG")]
    pub locks: Vec<String>,
}

#[derive(Args)]
pub struct FkArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Joint values of the moving joints in chain order, degrees (comma-separated).
    #[arg(long, allow_hyphen_values = true)]
    pub q: String,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct IkArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Target tool pose x,y,z,roll,pitch,yaw: metres and degrees, roll-pitch-yaw as `fk` prints it.
    #[arg(long, allow_hyphen_values = true)]
    pub pose: String,
    /// First start (degrees, one per moving joint, inside the limits); the other starts are random.
    #[arg(long, allow_hyphen_values = true)]
    pub q0: Option<String>,
    /// Number of starts (up to this many distinct solutions).
    #[arg(long, default_value_t = kinfault::document::DEFAULT_IK_STARTS)]
    pub starts: usize,
    /// Seed of the random starts (same seed, same solutions).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Two solutions are distinct when their joint-space distance exceeds this (degrees).
    #[arg(long, default_value_t = kinfault::document::DEFAULT_IK_DISTINCT_DEG)]
    pub distinct: f64,
    /// Solve for the position only (needed by arms with fewer than 6 moving joints).
    #[arg(long)]
    pub position_only: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct IndicesArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// One configuration (degrees, comma-separated). Without it, one configuration per line
    /// is read from standard input (comma- or space-separated) and one result per line written.
    #[arg(long, allow_hyphen_values = true)]
    pub q: Option<String>,
    /// Characteristic length L (m): linear Jacobian rows are divided by L before the SVD.
    #[arg(long, value_name = "L")]
    pub length: Option<f64>,
    /// One JSON object per line: position, rotation, singular_values, min_singular_value,
    /// condition_number (null when singular), dexterity, manipulability.
    #[arg(long)]
    pub json: bool,
}

/// Monte Carlo settings shared by every sampling command.
#[derive(Args, Clone)]
pub struct SampleArgs {
    /// Number of joint-space samples N.
    #[arg(long, default_value_t = DEFAULT_SAMPLES)]
    pub samples: usize,
    /// Seed of the sample generator (same seed, same result, whatever the thread count).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Characteristic length L (m): linear Jacobian rows are divided by L (default: none).
    #[arg(long, value_name = "L")]
    pub length: Option<f64>,
    /// Condition numbers above this are clamped before averaging.
    #[arg(long, default_value_t = 1000.0)]
    pub condition_cap: f64,
    /// Full-orientation coverage threshold τ_F, relative to a fully dexterous cell.
    #[arg(long, default_value_t = 0.95)]
    pub tau_full: f64,
    /// Partial-orientation coverage threshold τ_P (< τ_F).
    #[arg(long, default_value_t = 0.5)]
    pub tau_partial: f64,
    /// Memory the run may use, GB (default: 80 % of the machine's); a run that needs more is refused before it starts.
    #[arg(long, value_name = "GB")]
    pub max_memory: Option<f64>,
    /// Error bars on W_OP and W_OF at every lock angle of a sweep too (their jackknife doubles to triples a sweep's time); single evaluations always have them, and every other figure has them everywhere.
    #[arg(long)]
    pub orientation_error_bars: bool,
    /// How W_OP and W_OF are estimated (docs/ESTIMATORS.md). `ik`: their boundaries decided cell by cell by inverse kinematics, each cell's centre against M test orientations: within 1 % of closed forms, at 0.5–2.5 s per evaluation of `ssrms-5m` at N = 200,000 on 2 cores for W_OF, 10–25 s with W_OP (decided where the answer uses it: `workspace`, a criterion on W_OP); W_OF's resolution is checked on twice the test orientations, and W_OF is marked unresolved where they drop more than its 3 % bias bound (its bias bound is then the whole estimate); limits and lock angles judged on W_OF are chosen again with W_OF at 0 there, and say whether they hold. `closing`: the forward samples' window coverage alone (the paper's kind of estimate, 0.1 s per evaluation), which on a locked arm can lie well above the volume reached in every orientation; a sweep with it takes 1/26 to 1/90 of IK's time [default: ik]
    #[arg(long, value_enum, value_name = "ESTIMATOR")]
    pub orientation_estimator: Option<OrientationEstimator>,
    /// The same as `--orientation-estimator ik`.
    #[arg(long, conflicts_with = "orientation_estimator")]
    pub orientation_ik: bool,
}

/// How W_OP and W_OF are estimated (`--orientation-estimator`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum OrientationEstimator {
    /// The forward samples' window coverage alone.
    Closing,
    /// Boundaries decided by inverse kinematics.
    Ik,
}

impl OrientationEstimator {
    /// Whether `--orientation-estimator` (`estimator`) or `--orientation-ik` (`ik`, the two
    /// conflicting) ask for IK: `None` when neither was given.
    pub fn asked(estimator: Option<OrientationEstimator>, ik: bool) -> Option<bool> {
        estimator.map(|e| e == OrientationEstimator::Ik).or(ik.then_some(true))
    }
}

impl SampleArgs {
    /// Whether W_OP's and W_OF's boundaries are decided by IK: as asked, else by default.
    pub fn orientation_ik(&self) -> bool {
        OrientationEstimator::asked(self.orientation_estimator, self.orientation_ik).unwrap_or(kinfault::settings::DEFAULT_ORIENTATION_IK)
    }
}

#[derive(Args)]
pub struct WorkspaceArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Range of joint J in degrees instead of its physical limits (repeatable), e.g. `2=-79:79`.
    #[arg(long = "limits", value_name = "J=MIN:MAX", allow_hyphen_values = true)]
    pub limits: Vec<String>,
    #[command(flatten)]
    pub sampling: SampleArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Parses `J=MIN:MAX` (degrees).
pub fn parse_limits(spec: &str) -> Result<(JointNumber, f64, f64)> {
    let bad = |why: &str| Error::invalid("--limits", "value", format!("`{spec}`"), why.to_string());
    let (j, r) = spec.split_once('=').ok_or_else(|| bad("expected J=MIN:MAX, e.g. 2=-79:79"))?;
    let joint: JointNumber = j.trim().parse().map_err(|_| bad("the joint must be a number from 1"))?;
    let (a, b) = r.split_once(':').ok_or_else(|| bad("expected MIN:MAX in degrees"))?;
    let min: f64 = a.trim().parse().map_err(|_| bad("MIN must be a number of degrees"))?;
    let max: f64 = b.trim().parse().map_err(|_| bad("MAX must be a number of degrees"))?;
    if !(min.is_finite() && max.is_finite()) {
        return Err(bad("the limits must be finite"));
    }
    if min > max {
        return Err(bad("min > max"));
    }
    Ok((joint, min, max))
}

/// Parses `J=DEG`.
pub fn parse_lock(spec: &str) -> Result<(JointNumber, f64)> {
    let bad = |why: &str| Error::invalid("--lock", "value", format!("`{spec}`"), why.to_string());
    let (j, a) = spec.split_once('=').ok_or_else(|| bad("expected J=DEG, e.g. 2=-15"))?;
    let joint: JointNumber = j.trim().parse().map_err(|_| bad("the joint must be a number from 1"))?;
    let deg: f64 = a.trim().parse().map_err(|_| bad("the angle must be a number of degrees"))?;
    if !deg.is_finite() {
        return Err(bad("the angle must be finite"));
    }
    Ok((joint, deg))
}

/// Parses a list of degrees separated by commas and/or white space.
pub fn parse_degrees(text: &str, what: &str) -> Result<Vec<f64>> {
    text.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .map(|s| {
            let v: f64 = s.parse().map_err(|_| Error::invalid(what, "value", format!("`{s}`"), "not a number"))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(Error::invalid(what, "value", s, "must be finite"))
            }
        })
        .collect()
}

impl AnalysisArgs {
    /// `--step`, or the default Δq of a sweep judged by `criterion`.
    pub fn step_deg(&self, criterion: &kinfault::criterion::Criterion) -> f64 {
        self.step.unwrap_or_else(|| kinfault::settings::default_step_deg(criterion))
    }
}

#[cfg(test)]
mod tests {
    use super::OrientationEstimator;
    use clap::ValueEnum;

    /// The flag's values are the library's names, which study files and JSON use.
    #[test]
    fn the_estimators_flag_values_are_the_librarys_names() {
        for e in OrientationEstimator::value_variants() {
            let ik = *e == OrientationEstimator::Ik;
            assert_eq!(e.to_possible_value().unwrap().get_name(), kinfault::settings::orientation_estimator_name(ik));
            assert_eq!(kinfault::settings::parse_orientation_estimator(kinfault::settings::orientation_estimator_name(ik)), Some(ik));
        }
        assert_eq!(kinfault::settings::parse_orientation_estimator("IK"), None);
    }
}
