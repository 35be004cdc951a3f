//! Sub-indices and the comprehensive kinematics performance index (CKPI) by the entropy
//! method (paper eqs. 16–20, as corrected in docs/DEFINITIONS.md §8).
//!
//! For m lock angles and the six sub-indices h (W_P, W_OF, s̄_G, ŝ_G, k̄_G, k̂_G), cost-type
//! sub-indices are first turned into benefits, then
//! `P_jh = X_jh / Σ_j X_jh`, `e_h = −(1/ln m) Σ_j P_jh ln P_jh`, `g_h = 1 − e_h`,
//! `ω_h = g_h / Σ g`, `CI_j = Σ_h ω_h P_jh`. The paper divides by ln 6, which leaves
//! `e_h ∈ [0, 1]` only for m ≤ 6; dividing by ln m keeps it there for any sweep. A sub-index
//! constant over the sweep carries no information and weighs 0; when all are constant,
//! `CI_j = 1/m`. Since `Σ_j CI_j = 1`, the normalised `m·CI_j` (1 = sweep average) is
//! reported beside it.

use crate::error::{Error, Result};
use crate::workspace::WorkspaceResult;
use serde::Serialize;

/// A scalar figure of one workspace evaluation that criteria and the CKPI can use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SubIndex {
    /// W_P, m³.
    ReachableVolume,
    /// W_OP, m³ (not part of the CKPI).
    PartialOrientationVolume,
    /// W_OF, m³.
    FullOrientationVolume,
    /// s̄_G.
    MinSingularValueMean,
    /// ŝ_G (cost).
    MinSingularValueStd,
    /// k̄_G (cost).
    ConditionNumberMean,
    /// k̂_G (cost).
    ConditionNumberStd,
    /// Workspace mean of D = 1/k (not part of the CKPI).
    DexterityMean,
    /// Workspace mean of w (not part of the CKPI).
    ManipulabilityMean,
}

/// Writes one value per sub-index (in the order of [`ALL_SUB_INDICES`]) as an object keyed by
/// their field names.
pub fn by_field<S: serde::Serializer>(values: &[f64; 9], s: S) -> std::result::Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut map = s.serialize_map(Some(9))?;
    for (sub, v) in ALL_SUB_INDICES.iter().zip(values) {
        map.serialize_entry(sub.field(), v)?;
    }
    map.end()
}

/// The six sub-indices of eq. 16, in the paper's order.
pub const CKPI_SUB_INDICES: [SubIndex; 6] = [
    SubIndex::ReachableVolume,
    SubIndex::FullOrientationVolume,
    SubIndex::MinSingularValueMean,
    SubIndex::MinSingularValueStd,
    SubIndex::ConditionNumberMean,
    SubIndex::ConditionNumberStd,
];

/// Every sub-index a criterion may name, the CKPI's six and the three beside them.
pub const ALL_SUB_INDICES: [SubIndex; 9] = [
    SubIndex::ReachableVolume,
    SubIndex::PartialOrientationVolume,
    SubIndex::FullOrientationVolume,
    SubIndex::MinSingularValueMean,
    SubIndex::MinSingularValueStd,
    SubIndex::ConditionNumberMean,
    SubIndex::ConditionNumberStd,
    SubIndex::DexterityMean,
    SubIndex::ManipulabilityMean,
];

/// The bias bound of W_OF when inverse kinematics decided its boundary
/// (`EvalOptions::orientation_ik`), as a fraction of the estimate: measured +0.8 % on the 6R
/// shell, −1.0 ± 2.1 % against the point-wise reference on `ssrms-5m` (and within 0.1 % of
/// its 4× run), and exactly zero with its J4 locked, at the default N (docs/ESTIMATORS.md).
/// Not a bound where the dexterous set is empty or nearly and the K test orientations'
/// resolution is all the estimate holds (the Panda; `ssrms-5m` with J6 locked at 0°: 677 m³
/// where the point-wise reference falls to 5.6 m³ at K = 1,000): W_OF by IK converges from
/// above as K grows.
pub const FULL_ORIENTATION_IK_BIAS_BOUND: f64 = 0.03;

/// The bias bound of W_OP when inverse kinematics decided its boundary, as a fraction of the
/// estimate: measured −0.1 % on the 6R arm's closed form, and against the point-wise reference
/// −0.7 ± 1.6 % on `ssrms-5m` and +0.9 ± 3.4 % with its J4 locked at 90°, at the default N
/// (docs/ESTIMATORS.md); the bound takes in the references' noise.
pub const PARTIAL_ORIENTATION_IK_BIAS_BOUND: f64 = 0.05;

impl SubIndex {
    /// The field name used in JSON (as in `workspace --json`).
    pub fn field(self) -> &'static str {
        match self {
            SubIndex::ReachableVolume => "reachable_volume_m3",
            SubIndex::PartialOrientationVolume => "partial_orientation_volume_m3",
            SubIndex::FullOrientationVolume => "full_orientation_volume_m3",
            SubIndex::MinSingularValueMean => "min_singular_value_mean",
            SubIndex::MinSingularValueStd => "min_singular_value_std",
            SubIndex::ConditionNumberMean => "condition_number_mean",
            SubIndex::ConditionNumberStd => "condition_number_std",
            SubIndex::DexterityMean => "dexterity_mean",
            SubIndex::ManipulabilityMean => "manipulability_mean",
        }
    }

    /// The paper's symbol.
    pub fn symbol(self) -> &'static str {
        match self {
            SubIndex::ReachableVolume => "W_P",
            SubIndex::PartialOrientationVolume => "W_OP",
            SubIndex::FullOrientationVolume => "W_OF",
            SubIndex::MinSingularValueMean => "s̄_G",
            SubIndex::MinSingularValueStd => "ŝ_G",
            SubIndex::ConditionNumberMean => "k̄_G",
            SubIndex::ConditionNumberStd => "k̂_G",
            SubIndex::DexterityMean => "D̄_G",
            SubIndex::ManipulabilityMean => "w̄_G",
        }
    }

    /// Names accepted in criteria: the JSON field, or a short alias.
    pub fn parse(name: &str) -> Option<SubIndex> {
        let aliases: [(&str, SubIndex); 9] = [
            ("volume", SubIndex::ReachableVolume),
            ("partial-orientation-volume", SubIndex::PartialOrientationVolume),
            ("full-orientation-volume", SubIndex::FullOrientationVolume),
            ("min-singular-value-mean", SubIndex::MinSingularValueMean),
            ("min-singular-value-std", SubIndex::MinSingularValueStd),
            ("condition-number-mean", SubIndex::ConditionNumberMean),
            ("condition-number-std", SubIndex::ConditionNumberStd),
            ("dexterity-mean", SubIndex::DexterityMean),
            ("manipulability-mean", SubIndex::ManipulabilityMean),
        ];
        let n = name.replace('_', "-");
        aliases.iter().find(|(a, s)| *a == n || s.field().replace('_', "-") == n).map(|(_, s)| *s)
    }

    /// Larger is worse: ŝ_G, k̄_G, k̂_G.
    pub fn is_cost(self) -> bool {
        matches!(self, SubIndex::MinSingularValueStd | SubIndex::ConditionNumberMean | SubIndex::ConditionNumberStd)
    }

    /// Its value in one workspace evaluation.
    pub fn value(self, r: &WorkspaceResult) -> f64 {
        match self {
            SubIndex::ReachableVolume => r.reachable_volume_m3,
            SubIndex::PartialOrientationVolume => r.partial_orientation_volume_m3,
            SubIndex::FullOrientationVolume => r.full_orientation_volume_m3,
            SubIndex::MinSingularValueMean => r.min_singular_value_mean,
            SubIndex::MinSingularValueStd => r.min_singular_value_std,
            SubIndex::ConditionNumberMean => r.condition_number_mean,
            SubIndex::ConditionNumberStd => r.condition_number_std,
            SubIndex::DexterityMean => r.dexterity_mean,
            SubIndex::ManipulabilityMean => r.manipulability_mean,
        }
    }

    /// Its place in [`ALL_SUB_INDICES`], the order of [`WorkspaceResult::standard_error`] and
    /// [`WorkspaceResult::replicates`].
    pub fn position(self) -> usize {
        ALL_SUB_INDICES.iter().position(|&s| s == self).expect("every sub-index is listed")
    }

    /// Its jackknife standard error in one workspace evaluation (NaN without replicates).
    pub fn standard_error(self, r: &WorkspaceResult) -> f64 {
        r.standard_error[self.position()]
    }

    /// A bound on its estimator's bias at the default N, [`BIAS_BOUND_SAMPLES`], as a fraction
    /// of the estimate (docs/ESTIMATORS.md, "Bias"; each figure's bias was measured larger than
    /// its noise there on some arm): the largest |bias| measured against closed forms,
    /// point-wise references and 16× or 64× reference runs, rounded up. At other N it is
    /// scaled by [`bias_bound_scale`] ([`SubIndex::relative_bias_bound_in`]). W_P: +0.1 to
    /// +0.8 % on closed-form shells, but −3.4 ± 0.7 % (`ssrms-5m`), −3.1 ± 1.9 % (KUKA iiwa
    /// 14) and −5.2 ± 1.9 % (Franka Panda) against the point-wise IK reference on arms with
    /// joint limits, converging from below, and −6.4 % (`ssrms`) and −6.3 % (the Panda)
    /// against 64× N with the tail extrapolated; W_OP: +24 ± 4 % (`ssrms-5m`
    /// with J4 at 90°, against a point-wise IK reference; +18.5 % against 16× N); W_OF: +9.2 % (the 6R
    /// shell), +11 % (`ssrms-5m` with J4 at 9°, against 16× N), −9 % (a synthetic ball).
    /// The global indices, against 64× N with the tail beyond it extrapolated from the last
    /// two quadruplings (nine arms and locks, 2026-12-25; their bias is 2–20 standard errors):
    /// s̄_G up to 4.1 %, ŝ_G 2.8 %, k̄_G 12.8 %, k̂_G 15.8 %, the mean dexterity 3.9 % and the
    /// mean manipulability 3.7 %: cells near W_P's boundary, where the joint-space density is
    /// low and the arm near singular, fill in as N grows, as W_P does. A bound from those
    /// cases, not a guarantee for every arm. W_OP and W_OF decided by inverse kinematics have
    /// their own, [`PARTIAL_ORIENTATION_IK_BIAS_BOUND`] and [`FULL_ORIENTATION_IK_BIAS_BOUND`].
    pub fn relative_bias_bound(self) -> f64 {
        match self {
            SubIndex::ReachableVolume => 0.07,
            SubIndex::PartialOrientationVolume => 0.30,
            SubIndex::FullOrientationVolume => 0.12,
            SubIndex::MinSingularValueMean | SubIndex::DexterityMean | SubIndex::ManipulabilityMean => 0.05,
            SubIndex::MinSingularValueStd => 0.03,
            SubIndex::ConditionNumberMean => 0.15,
            SubIndex::ConditionNumberStd => 0.20,
        }
    }

    /// Its bias bound in `r` ([`SubIndex::relative_bias_bound`], or
    /// [`PARTIAL_ORIENTATION_IK_BIAS_BOUND`] and [`FULL_ORIENTATION_IK_BIAS_BOUND`] for W_OP
    /// and W_OF decided by IK), scaled to `r`'s N by [`bias_bound_scale`], as a fraction of
    /// the estimate.
    pub fn relative_bias_bound_in(self, r: &WorkspaceResult) -> f64 {
        let scale = bias_bound_scale(r.samples);
        match self {
            SubIndex::PartialOrientationVolume if r.orientation_completion.is_some() => scale * PARTIAL_ORIENTATION_IK_BIAS_BOUND,
            SubIndex::FullOrientationVolume if r.orientation_completion.is_some() => match r.full_orientation_resolution {
                // Not resolved in K: an upper bound whose bias is not known.
                Some(res) if !res.resolved => 1.0,
                // The share lost at 2K is measured at this N; the constant is not.
                Some(res) => res.loss.max(scale * FULL_ORIENTATION_IK_BIAS_BOUND),
                None => scale * FULL_ORIENTATION_IK_BIAS_BOUND,
            },
            _ => scale * self.relative_bias_bound(),
        }
    }

    /// Its 95 % interval in one evaluation: the estimate ± (t₉,0.975 standard errors + the
    /// bias bound, [`WorkspaceResult::bias_bound`]), its lower end at least 0 (every figure
    /// is non-negative); NaN bounds without a standard error.
    pub fn interval_95(self, r: &WorkspaceResult) -> [f64; 2] {
        let k = self.position();
        let bias = if r.bias_bound[k].is_nan() { 0.0 } else { r.bias_bound[k] };
        let half = crate::workspace::jackknife::T_95 * r.standard_error[k] + bias;
        let lo = self.value(r) - half;
        // NaN stays NaN.
        [if lo < 0.0 { 0.0 } else { lo }, self.value(r) + half]
    }

    /// Whether evaluating it needs the Jacobian / the orientation bins.
    pub fn needs(self) -> (bool, bool) {
        match self {
            SubIndex::ReachableVolume => (false, false),
            SubIndex::PartialOrientationVolume | SubIndex::FullOrientationVolume => (false, true),
            _ => (true, false),
        }
    }
}

/// How a cost-type sub-index becomes a benefit before weighting.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CostTransform {
    /// `1 / x` (default); an exact 0 (every configuration singular) becomes 0, not ∞.
    Reciprocal,
    /// `max + min − x`: a mirror image with the same spread.
    Flip,
}

impl CostTransform {
    /// Parses `reciprocal` or `flip`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "reciprocal" => Ok(CostTransform::Reciprocal),
            "flip" => Ok(CostTransform::Flip),
            _ => Err(Error::invalid("settings", "cost_transform", s, "expected `reciprocal` or `flip`")),
        }
    }

    /// The name as written on the command line.
    pub fn name(self) -> &'static str {
        match self {
            CostTransform::Reciprocal => "reciprocal",
            CostTransform::Flip => "flip",
        }
    }
}

/// What the CKPI's two fluctuation sub-indices are (docs/DEFINITIONS.md §8).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Fluctuation {
    /// The paper's absolute spreads ŝ_G and k̂_G (eq. 16's fourth and sixth sub-indices).
    Spread,
    /// The coefficients of variation ŝ_G/s̄_G and k̂_G/k̄_G: scale-free, so an arm that is
    /// uniformly bad (small s̄_G, small ŝ_G) no longer scores a small, "good" spread.
    Cv,
}

impl Fluctuation {
    /// Parses `spread` or `cv`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "spread" => Ok(Fluctuation::Spread),
            "cv" => Ok(Fluctuation::Cv),
            _ => Err(Error::invalid("settings", "fluctuation", s, "expected `spread` or `cv`")),
        }
    }

    /// The definition that is not this one.
    pub fn other(self) -> Self {
        match self {
            Fluctuation::Spread => Fluctuation::Cv,
            Fluctuation::Cv => Fluctuation::Spread,
        }
    }

    /// The name as written on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Fluctuation::Spread => "spread",
            Fluctuation::Cv => "cv",
        }
    }

    /// A row of [`CKPI_SUB_INDICES`] with its fluctuation sub-indices under this definition: for
    /// `Cv`, ŝ_G/s̄_G and k̂_G/k̄_G, 0 where the mean is 0 (every configuration singular: no
    /// fluctuation to speak of, and the reciprocal then gives no benefit, as for ŝ_G = 0).
    pub fn apply(self, mut row: [f64; 6]) -> [f64; 6] {
        if self == Fluctuation::Cv {
            for (spread, mean) in [(3, 2), (5, 4)] {
                row[spread] = if row[mean] > 0.0 { row[spread] / row[mean] } else { 0.0 };
            }
        }
        row
    }
}

/// How the CKPI is defined: the cost transform and the fluctuation sub-indices.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct CkpiDefinition {
    /// How cost-type sub-indices become benefits.
    pub transform: CostTransform,
    /// Absolute spreads (the paper) or coefficients of variation.
    pub fluctuation: Fluctuation,
}

/// The paper's definition with `transform`.
impl From<CostTransform> for CkpiDefinition {
    fn from(transform: CostTransform) -> Self {
        CkpiDefinition { transform, fluctuation: Fluctuation::Spread }
    }
}

/// The entropy-method table of one sweep.
#[derive(Clone, Debug, Serialize)]
pub struct Ckpi {
    /// Entropies e_h (eq. 18, with ln m).
    pub entropy: [f64; 6],
    /// Difference coefficients g_h (eq. 19).
    pub difference: [f64; 6],
    /// Weights ω_h (eq. 20); zero for constant sub-indices.
    pub weights: [f64; 6],
    /// Proportions P_jh (eq. 17), one row per angle.
    pub proportions: Vec<[f64; 6]>,
    /// CI_j (eq. 16).
    pub ci: Vec<f64>,
    /// m·CI_j.
    pub normalized: Vec<f64>,
    /// m·CI_j / 120: CI_j on the scale of the paper's m = 120 angles (Δq = 3° over a turn),
    /// which a constant threshold `ckpi:X` is compared with. Equal to CI_j when m = 120.
    pub paper_scale: Vec<f64>,
    /// The jackknife standard error of each CI_j: the whole table (weights, normalisation and
    /// all) recomputed from each replicate's sub-indices (empty when the evaluations have no
    /// replicates; scale by m, or m/120, for `normalized` and `paper_scale`).
    pub standard_error: Vec<f64>,
    /// A bound on each CI_j's bias, [`ckpi_relative_bias_bound`] × CI_j (scale like
    /// `standard_error`): what the sub-indices' biases that vary with the lock angle can do to
    /// it (a bias common to every angle cancels in P_jh). A 95 % interval is CI_j ±
    /// (t₉,0.975 standard errors + this). NaN (written null) where the closing estimated W_OF,
    /// whose bias is not bounded; empty for a table not computed from evaluations.
    pub bias_bound: Vec<f64>,
    /// The CKPI sub-indices whose noise the error bars leave out, the evaluations having no
    /// replicates of them (W_OF without `--orientation-error-bars`): held at their estimates.
    pub error_leaves_out: Vec<&'static str>,
    /// CI_j of each jackknife replicate (for the errors of differences between angles).
    #[serde(skip)]
    pub replicates: Vec<Vec<f64>>,
}

/// The N at which the bias bounds were measured: the default N.
pub const BIAS_BOUND_SAMPLES: usize = crate::settings::DEFAULT_SAMPLES;

/// The factor that carries a bias bound measured at N₀ = [`BIAS_BOUND_SAMPLES`] to a run of
/// `samples` = N (docs/ESTIMATORS.md, "Bias"): (N₀/N)^(1/3) below N₀, as the cells' size
/// grows (the 2-D grid's cells, N^(−1/3); the 3-D grid's grow more slowly), 1 above, where
/// a bias that converges more slowly than the cells shrink (some tails fall by only 10 % per
/// quadrupling of N) is not bounded by a smaller figure. Measured 2026-12-25 on nine arms and
/// locks: at N₀/10 the bias is up to 2.2 times its value at N₀ for W_P (`ssrms`, −13.0 %
/// against −6.4 %), up to 1.2 times the N₀ bound for the global indices.
pub fn bias_bound_scale(samples: usize) -> f64 {
    let ratio = BIAS_BOUND_SAMPLES as f64 / samples.max(1) as f64;
    ratio.cbrt().max(1.0)
}

/// CI_j's bias bound in a sweep of `samples` per angle, as a fraction of CI_j:
/// [`CKPI_RELATIVE_BIAS_BOUND`] scaled by [`bias_bound_scale`].
pub fn ckpi_relative_bias_bound(samples: usize) -> f64 {
    bias_bound_scale(samples) * CKPI_RELATIVE_BIAS_BOUND
}

/// A bound on CI_j's bias at the default N, as a fraction of CI_j, with W_OF decided by IK
/// (docs/ESTIMATORS.md, "Bias"). A bias common to every lock angle cancels in the proportions
/// P_jh (eq. 17), so only the part that varies with the angle moves CI_j. Measured 2026-12-25
/// on `ssrms-5m`'s sweeps of J2 and J4 (Δq = 15°) from N = 200,000 to 16 N: CI_j moved by up
/// to 0.43 % (J2) and 0.72 % (J4), up to 4.7 standard errors; twice the largest, for the part
/// beyond 16 N, rounded up. Where W_OF is not resolved in K, the CKPI with W_OF at 0 there
/// brackets CI_j instead (docs/DEFINITIONS.md §6).
pub const CKPI_RELATIVE_BIAS_BOUND: f64 = 0.015;

/// The paper's number of lock angles per sweep (Δq = 3° over one turn). Σ_j CI_j = 1, so a
/// raw CKPI threshold only means something at the m it was set for: `ckpi:X` is read as
/// m·CI_j ≥ 120·X, which is the paper's CI_j ≥ X at its own m and the same demand at any other.
pub const PAPER_ANGLES: f64 = 120.0;

/// Relative spread below which a sub-index counts as constant over a sweep.
pub const CONSTANT_TOLERANCE: f64 = 1e-12;

/// The CKPI of a sweep from raw sub-index values `x[j][h]` (order of [`CKPI_SUB_INDICES`]).
pub fn ckpi(x: &[[f64; 6]], transform: CostTransform) -> Ckpi {
    let m = x.len();
    let mut benefit = x.to_vec();
    for (h, sub) in CKPI_SUB_INDICES.iter().enumerate() {
        if !sub.is_cost() {
            continue;
        }
        let (lo, hi) = x.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| (a.min(r[h]), b.max(r[h])));
        for row in benefit.iter_mut() {
            row[h] = match transform {
                CostTransform::Reciprocal => {
                    if row[h] > 0.0 {
                        1.0 / row[h]
                    } else {
                        0.0
                    }
                }
                CostTransform::Flip => hi + lo - row[h],
            };
        }
    }
    let mut proportions = vec![[0.0; 6]; m];
    let mut entropy = [1.0; 6];
    let mut difference = [0.0; 6];
    for h in 0..6 {
        let col: Vec<f64> = benefit.iter().map(|r| r[h].max(0.0)).collect();
        let sum: f64 = col.iter().sum();
        let (lo, hi) = col.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        let constant = sum <= 0.0 || m < 2 || (hi - lo) <= CONSTANT_TOLERANCE * hi.abs();
        for j in 0..m {
            proportions[j][h] = if sum > 0.0 { col[j] / sum } else { 1.0 / m as f64 };
        }
        if constant {
            continue;
        }
        let e: f64 = -proportions.iter().map(|p| if p[h] > 0.0 { p[h] * p[h].ln() } else { 0.0 }).sum::<f64>() / (m as f64).ln();
        entropy[h] = e;
        difference[h] = 1.0 - e;
    }
    let total: f64 = difference.iter().sum();
    let weights = if total > 0.0 { difference.map(|g| g / total) } else { [0.0; 6] };
    let ci: Vec<f64> =
        if total > 0.0 { proportions.iter().map(|p| (0..6).map(|h| weights[h] * p[h]).sum()).collect() } else { vec![1.0 / m as f64; m] };
    let normalized = ci.iter().map(|c| c * m as f64).collect();
    // m/120 is exactly 1 at the paper's m: its CI_j pass through bit for bit.
    let paper_scale = ci.iter().map(|c| c * (m as f64 / PAPER_ANGLES)).collect();
    Ckpi {
        entropy,
        difference,
        weights,
        proportions,
        ci,
        normalized,
        paper_scale,
        bias_bound: Vec::new(),
        standard_error: Vec::new(),
        error_leaves_out: Vec::new(),
        replicates: Vec::new(),
    }
}

/// The CKPI of a sweep's evaluations `results` under `definition`, with the jackknife of
/// CI_j: the table of each replicate's sub-indices weighed again (eqs. 16–20), since the
/// entropy weights and the normalisation depend on every angle's values. The replicates of
/// every angle share the blocks (common random numbers), so differences between angles have
/// far smaller errors than the values. A sub-index without replicates (W_OF in a sweep without
/// `orientation_replicates`) is held at its estimate, and named in `error_leaves_out`.
pub fn ckpi_of(results: &[WorkspaceResult], definition: CkpiDefinition) -> Ckpi {
    let table = |value: &dyn Fn(&WorkspaceResult, SubIndex) -> f64| -> Vec<[f64; 6]> {
        results.iter().map(|r| definition.fluctuation.apply(CKPI_SUB_INDICES.map(|s| value(r, s)))).collect()
    };
    let mut c = ckpi(&table(&|r, s| s.value(r)), definition.transform);
    // The closing's W_OF has a bias that varies with the angle by up to its whole value.
    let closing = results.iter().any(|r| r.orientation_bins > 0 && r.orientation_completion.is_none());
    let relative = ckpi_relative_bias_bound(results.first().map_or(BIAS_BOUND_SAMPLES, |r| r.samples));
    c.bias_bound = c.ci.iter().map(|x| if closing { f64::NAN } else { relative * x }).collect();
    let blocks = results.iter().map(|r| r.replicates.len()).min().unwrap_or(0);
    if blocks < 2 {
        return c;
    }
    c.replicates = (0..blocks)
        .map(|g| {
            let rows = table(&|r, s| {
                let v = r.replicates[g][s.position()];
                if v.is_nan() {
                    s.value(r)
                } else {
                    v
                }
            });
            ckpi(&rows, definition.transform).ci
        })
        .collect();
    let missing = CKPI_SUB_INDICES.map(|s| results.iter().any(|r| r.replicates.iter().any(|x| x[s.position()].is_nan())));
    c.standard_error = crate::workspace::jackknife::column_errors(&c.replicates, results.len());
    c.error_leaves_out = CKPI_SUB_INDICES.iter().zip(missing).filter(|(_, m)| *m).map(|(s, _)| s.symbol()).collect();
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows of a 4-angle sweep: W_P, W_OF, s̄_G, ŝ_G, k̄_G, k̂_G.
    const ROWS: [[f64; 6]; 4] = [
        [10.0, 4.0, 0.30, 0.24, 120.0, 210.0],
        [9.0, 3.0, 0.20, 0.11, 150.0, 230.0],
        [8.0, 1.0, 0.05, 0.03, 500.0, 280.0],
        [9.5, 3.5, 0.25, 0.19, 130.0, 220.0],
    ];

    #[test]
    fn the_coefficient_of_variation_is_spread_over_mean_and_zero_without_a_mean() {
        let cv = Fluctuation::Cv.apply(ROWS[1]);
        assert_eq!(cv[..3], ROWS[1][..3]);
        assert!((cv[3] - 0.55).abs() < 1e-15 && (cv[5] - 230.0 / 150.0).abs() < 1e-15, "{cv:?}");
        assert_eq!(Fluctuation::Spread.apply(ROWS[1]), ROWS[1]);
        // Every configuration singular: s̄_G = ŝ_G = 0 gives no fluctuation, not NaN.
        assert_eq!(Fluctuation::Cv.apply([1.0, 1.0, 0.0, 0.0, 1000.0, 0.0])[3], 0.0);
        assert!(Fluctuation::parse("cv").is_ok() && Fluctuation::parse("CV").unwrap_err().to_string().contains("fluctuation"));
    }

    /// Scaling s̄_G and ŝ_G of one angle by the same factor (an arm uniformly better or worse
    /// there) leaves the CV CKPI unchanged and changes the paper's: the CV is scale-free.
    #[test]
    fn the_cv_ckpi_is_invariant_under_a_common_scale_of_mean_and_spread() {
        let cv = |rows: &[[f64; 6]]| ckpi(&rows.iter().map(|r| Fluctuation::Cv.apply(*r)).collect::<Vec<_>>(), CostTransform::Reciprocal);
        let spread = |rows: &[[f64; 6]]| ckpi(rows, CostTransform::Reciprocal);
        let mut scaled = ROWS;
        for (j, c) in [(0, 1.0), (1, 0.3), (2, 4.0), (3, 1.7)] {
            scaled[j][2] *= c;
            scaled[j][3] *= c;
            // k̄_G and k̂_G too, by another factor.
            scaled[j][4] *= 1.0 + c;
            scaled[j][5] *= 1.0 + c;
        }
        let (a, b) = (cv(&ROWS), cv(&scaled));
        // s̄_G and k̄_G changed (they are sub-indices of their own), so compare the CV columns'
        // proportions, which only the fluctuations feed.
        for j in 0..4 {
            for h in [3, 5] {
                assert!((a.proportions[j][h] - b.proportions[j][h]).abs() < 1e-14, "{j} {h}");
            }
        }
        let (p, q) = (spread(&ROWS), spread(&scaled));
        assert!((0..4).any(|j| (p.proportions[j][3] - q.proportions[j][3]).abs() > 1e-3));
    }

    /// The uniformly bad angle (row 2: smallest s̄_G, largest k̄_G) has the smallest spreads, so
    /// the paper's reciprocal turns them into its largest benefits; its CVs are not the smallest.
    #[test]
    fn the_uniformly_bad_angle_scores_the_best_spread_but_not_the_best_cv() {
        let spread = ckpi(&ROWS, CostTransform::Reciprocal);
        let cv = ckpi(&ROWS.map(|r| Fluctuation::Cv.apply(r)), CostTransform::Reciprocal);
        let argmax = |c: &Ckpi, h: usize| (0..4).max_by(|&a, &b| c.proportions[a][h].total_cmp(&c.proportions[b][h])).unwrap();
        assert_eq!(argmax(&spread, 3), 2);
        assert_ne!(argmax(&cv, 3), 2);
        // The ŝ column's proportions by hand: ŝ/s̄ = 0.8, 0.55, 0.6, 0.76, through 1/x and Σ.
        let inv = [1.0 / 0.8, 1.0 / 0.55, 1.0 / 0.6, 1.0 / 0.76];
        let sum: f64 = inv.iter().sum();
        for (p, x) in cv.proportions.iter().zip(inv) {
            assert!((p[3] - x / sum).abs() < 1e-12);
        }
    }
}
