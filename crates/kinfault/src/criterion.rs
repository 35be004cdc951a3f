//! Task criteria: what a requirement measures (a sub-index or the CKPI), its threshold, and
//! which way is better (paper §III.A: benefit-type indices must stay above a threshold,
//! cost-type ones below). Parsed from `MEASURE[:VALUE]` or `MEASURE-ratio:VALUE`.

use crate::ckpi::SubIndex;
use crate::error::{Error, Result};
use crate::model::JointRange;
use crate::workspace::EvalOptions;
use serde::Serialize;

/// What a criterion measures.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Measure {
    /// One sub-index of a workspace evaluation.
    Index(SubIndex),
    /// CI_j of the sweep (eq. 16).
    Ckpi,
}

/// A constant threshold, or a ratio to the normal arm under the current artificial limits.
/// For the CKPI, which is relative by construction, the ratio is to the sweep average: it
/// applies to the normalised CKPI m·CI_j.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Threshold {
    /// The value itself must meet it.
    Constant(f64),
    /// A fraction of the normal arm's value (of the sweep average, for the CKPI).
    Ratio(f64),
}

/// A task requirement such as `volume:1500`, `volume-ratio:0.4` or `ckpi:0.006`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Criterion {
    /// What is measured.
    pub measure: Measure,
    /// Optional only where a command just maximises (`freeswing`).
    pub threshold: Option<Threshold>,
}

impl Criterion {
    /// The CKPI without a threshold: what a sweep needs to compute every sub-index.
    pub const CKPI: Criterion = Criterion { measure: Measure::Ckpi, threshold: None };

    /// Parses `MEASURE[:VALUE]` or `MEASURE-ratio:VALUE`; MEASURE is `volume`, `ckpi` or a
    /// sub-index name (`full-orientation-volume`, `condition_number_mean`, …).
    pub fn parse(spec: &str) -> Result<Criterion> {
        let bad = |why: String| Error::invalid("criterion", "value", format!("`{spec}`"), why);
        let (name, value) = match spec.split_once(':') {
            Some((n, v)) => {
                let x: f64 = v.trim().parse().map_err(|_| bad("the threshold must be a number".into()))?;
                if !x.is_finite() {
                    return Err(bad("the threshold must be finite".into()));
                }
                if x < 0.0 {
                    return Err(bad(
                        "every sub-index and the CKPI are non-negative: a negative threshold is met by every arm, or by none".into()
                    ));
                }
                (n.trim(), Some(x))
            }
            None => (spec.trim(), None),
        };
        let (base, ratio) = match name.strip_suffix("-ratio").or_else(|| name.strip_suffix("_ratio")) {
            Some(b) => (b, true),
            None => (name, false),
        };
        let measure = if base == "ckpi" {
            Measure::Ckpi
        } else {
            Measure::Index(SubIndex::parse(base).ok_or_else(|| {
                bad(format!(
                    "unknown measure `{base}` (use volume, ckpi or one of: {})",
                    crate::ckpi::ALL_SUB_INDICES.iter().map(|s| s.field()).collect::<Vec<_>>().join(", ")
                ))
            })?)
        };
        let threshold = match (value, ratio) {
            (None, true) => return Err(bad("a ratio criterion needs a value, e.g. volume-ratio:0.4".into())),
            (None, false) => None,
            (Some(x), true) => {
                if x <= 0.0 {
                    return Err(bad("a ratio must be positive".into()));
                }
                Some(Threshold::Ratio(x))
            }
            (Some(x), false) => Some(Threshold::Constant(x)),
        };
        Ok(Criterion { measure, threshold })
    }

    /// Larger is better, except for the cost-type sub-indices.
    pub fn is_cost(&self) -> bool {
        matches!(self.measure, Measure::Index(s) if s.is_cost())
    }

    /// Whether a verdict on `value` against `threshold` is within noise: the value lies within
    /// two of its jackknife standard errors of the threshold, so another seed may give the
    /// other verdict (docs/DEFINITIONS.md §11). False without a standard error (NaN).
    pub fn within_noise(value: f64, threshold: f64, standard_error: f64) -> bool {
        (value - threshold).abs() <= 2.0 * standard_error
    }

    /// Does `value` meet `threshold`?
    pub fn satisfied(&self, value: f64, threshold: f64) -> bool {
        if self.is_cost() {
            value <= threshold
        } else {
            value >= threshold
        }
    }

    /// Is `a` better than `b`?
    pub fn better(&self, a: f64, b: f64) -> bool {
        if self.is_cost() {
            a < b
        } else {
            a > b
        }
    }

    /// Where a joint locking inside `range` hurts most (the paper's "even if J2 locks at
    /// −15°"): the index of the worst of `values` over the `angles` inside `range`, the first
    /// of equal ones; `None` when no angle lies inside.
    pub fn worst_inside(&self, angles: &[f64], values: &[f64], range: JointRange) -> Option<usize> {
        (0..angles.len()).filter(|&j| range.contains(angles[j])).fold(None, |w, j| match w {
            Some(b) if !self.better(values[b], values[j]) => Some(b),
            _ => Some(j),
        })
    }

    /// Estimator options that compute what this criterion needs, on top of `base`.
    pub fn eval_options(&self, base: &EvalOptions) -> EvalOptions {
        let (indices, orientation) = match self.measure {
            Measure::Ckpi => (true, true),
            Measure::Index(s) => s.needs(),
        };
        // W_OP decided by IK (with `orientation_ik`) only where it is the measure.
        let partial_orientation_ik = self.measure == Measure::Index(SubIndex::PartialOrientationVolume);
        EvalOptions { indices, orientation, partial_orientation_ik, ..base.clone() }
    }

    /// Whether its value depends on W_OF (the CKPI, or W_OF itself), so an unresolved W_OF
    /// ([`crate::workspace::Resolution`]) concerns it.
    pub fn uses_full_orientation(&self) -> bool {
        matches!(self.measure, Measure::Ckpi | Measure::Index(SubIndex::FullOrientationVolume))
    }

    /// Whether the threshold is a ratio.
    pub fn is_ratio(&self) -> bool {
        matches!(self.threshold, Some(Threshold::Ratio(_)))
    }

    /// The threshold in the units of [`crate::sweep::Sweep::values`], given the reference value of
    /// the normal arm (used by index ratios only).
    pub fn threshold_value(&self, reference: impl FnOnce() -> f64) -> Option<f64> {
        match (self.threshold?, self.measure) {
            (Threshold::Constant(x), _) => Some(x),
            (Threshold::Ratio(r), Measure::Ckpi) => Some(r),
            (Threshold::Ratio(r), Measure::Index(_)) => Some(r * reference()),
        }
    }
}

impl std::fmt::Display for Criterion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let name = match self.measure {
            Measure::Ckpi => "ckpi".to_string(),
            Measure::Index(SubIndex::ReachableVolume) => "volume".to_string(),
            Measure::Index(s) => s.field().replace('_', "-"),
        };
        match self.threshold {
            None => write!(f, "{name}"),
            Some(Threshold::Constant(x)) => write!(f, "{name}:{x}"),
            Some(Threshold::Ratio(x)) => write!(f, "{name}-ratio:{x}"),
        }
    }
}
