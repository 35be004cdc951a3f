//! The jackknife's error bars, validated (docs/ESTIMATORS.md, "Error bars"): over many seeds at
//! small N, how often each figure's nominal 95 % interval (±t₉ jackknife standard errors)
//! covers the mean of the seeds' estimates, and how the standard errors compare with the
//! seeds' spread.

use kinfault::ckpi::{Ckpi, CkpiDefinition, CostTransform, Fluctuation, SubIndex, ALL_SUB_INDICES};
use kinfault::control::CancelToken;
use kinfault::model::{load, Model};
use kinfault::sampling::JointSamples;
use kinfault::sweep::{sweep_at, SweepQuery};
use kinfault::workspace::jackknife::T_95;
use kinfault::workspace::{EvalOptions, Evaluator};
use kinfault::JointNumber;

const SEEDS: u64 = 200;

/// Coverage (fraction) of the seeds' mean by `value ± T_95·error`, and the mean standard
/// error over the seeds' standard deviation.
fn coverage(values: &[f64], errors: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let covered = values.iter().zip(errors).filter(|(v, e)| (*v - mean).abs() <= T_95 * *e).count();
    (covered as f64 / n, errors.iter().sum::<f64>() / n / sd)
}

fn arm() -> Model {
    load("ssrms-5m", None).unwrap().locked_at(JointNumber(4), 90f64.to_radians()).unwrap()
}

/// The CKPI under `definition` of the healthy `ssrms-5m`'s sweep of `joint` at `angles`
/// (degrees), on `n` samples of `seed`.
fn sweep_ckpi(joint: usize, angles: &[f64], (n, seed): (usize, u64), eval: &EvalOptions, definition: CkpiDefinition) -> Ckpi {
    let model = load("ssrms-5m", None).unwrap();
    let ranges = model.physical_limits();
    let samples = JointSamples::new(model.chain_len(), n, seed);
    let q = SweepQuery { model: &model, ranges: &ranges, joint: JointNumber(joint), samples: &samples, eval };
    sweep_at(&q, angles.iter().map(|a| a.to_radians()).collect(), &CancelToken::new()).unwrap().ckpi(definition)
}

/// Every CI_j's interval of `ckpis` (one per seed) covers the seeds' mean at least 92 % of the
/// time, with a mean standard error between 0.9 and `ratio_hi` times the seeds' spread.
fn assert_ckpi_covers(ckpis: &[Ckpi], ratio_hi: f64) {
    for j in 0..ckpis[0].ci.len() {
        let values: Vec<f64> = ckpis.iter().map(|c| c.ci[j]).collect();
        let errors: Vec<f64> = ckpis.iter().map(|c| c.standard_error[j]).collect();
        let (cov, ratio) = coverage(&values, &errors);
        assert!(
            cov >= 0.92 && ratio > 0.9 && ratio < ratio_hi,
            "CI_{j}: coverage {:.1} %, standard error / spread {ratio:.2}",
            100.0 * cov
        );
    }
}

/// Every figure of one evaluation. The global indices' intervals are calibrated (92–98 %).
/// The volumes' are conservative: a cell is in W_P when at least one sample falls in it, and
/// for such a statistic the jackknife overestimates the variance (Efron–Stein), here by a
/// factor of 1.2–2.0 in standard error, so their intervals cover more often; the bounds
/// below are that measurement's.
#[test]
fn the_intervals_of_every_figure_cover_the_mean_of_many_seeds() {
    let model = arm();
    let ranges = model.physical_limits();
    let opts = EvalOptions::default().single();
    let mut ev = Evaluator::new();
    let runs: Vec<_> =
        (0..SEEDS).map(|s| ev.evaluate(&model, &ranges, &JointSamples::new(model.chain_len(), 5000, 1000 + s), &opts)).collect();
    for sub in ALL_SUB_INDICES {
        let values: Vec<f64> = runs.iter().map(|r| sub.value(r)).collect();
        let errors: Vec<f64> = runs.iter().map(|r| sub.standard_error(r)).collect();
        let (cov, ratio) = coverage(&values, &errors);
        let volume = !sub.needs().0;
        let (lo, hi, ratio_hi) = if volume { (0.92, 1.0, 2.2) } else { (0.92, 0.98, 1.3) };
        assert!(cov >= lo && cov <= hi, "{}: coverage {:.1} %", sub.symbol(), 100.0 * cov);
        assert!(ratio > 0.9 && ratio < ratio_hi, "{}: mean standard error / spread {ratio:.2}", sub.symbol());
    }
}

/// Each CI_j of a sweep, and the difference of two angles' CI: the jackknife of the whole
/// entropy table, paired across the angles by the shared blocks. Conservative as the volumes
/// are (W_OF weighs most in this sweep): measured coverage 98–100 %, standard errors 1.5–2.0
/// times the seeds' spread.
#[test]
fn the_intervals_of_the_ckpi_cover_the_mean_of_many_seeds() {
    let opts = EvalOptions { orientation_replicates: true, ..Default::default() };
    let angles: Vec<f64> = (0..8).map(|j| -180.0 + 45.0 * j as f64).collect();
    let definition = CkpiDefinition { transform: CostTransform::Reciprocal, fluctuation: Fluctuation::Cv };
    let ckpis: Vec<_> = (0..SEEDS).map(|s| sweep_ckpi(4, &angles, (3000, 2000 + s), &opts, definition)).collect();
    assert_ckpi_covers(&ckpis, 2.2);
    let (a, b) = (1, 2);
    let values: Vec<f64> = ckpis.iter().map(|c| c.ci[a] - c.ci[b]).collect();
    let errors: Vec<f64> =
        ckpis.iter().map(|c| kinfault::workspace::jackknife::standard_error(c.replicates.iter().map(|r| r[a] - r[b]))).collect();
    let (cov, ratio) = coverage(&values, &errors);
    assert!(
        cov >= 0.92 && ratio > 0.9 && ratio < 2.2,
        "CI_{a} − CI_{b}: coverage {:.1} %, standard error / spread {ratio:.2}",
        100.0 * cov
    );
    // Paired: the difference's error is well below the two values' errors added in quadrature.
    let apart: f64 = ckpis.iter().map(|c| (c.standard_error[a].powi(2) + c.standard_error[b].powi(2)).sqrt()).sum();
    assert!(errors.iter().sum::<f64>() < apart, "the difference's error is not below the unpaired one");
    assert!(ckpis.iter().all(|c| c.error_leaves_out.is_empty()));
    // The closing's W_OF has no bias bound, so neither has its CKPI.
    assert!(ckpis.iter().all(|c| c.bias_bound.len() == angles.len() && c.bias_bound.iter().all(|b| b.is_nan())));
}

/// W_OP and W_OF decided by IK, the front ends' default: their standard errors (the closing's
/// jackknife with the variance of the midpoint rule at IK's boundary cells) against the spread
/// of the seeds, on the healthy arm, whose dexterous set is not empty (with J4 locked IK's
/// W_OF is 0 at every seed). Conservative as the closing's: measured coverage 99.5–100 %,
/// standard errors 1.45–1.60 times the seeds' spread (docs/ESTIMATORS.md, "Error bars").
#[test]
fn the_intervals_of_the_volumes_by_ik_cover_the_mean_of_many_seeds() {
    let model = load("ssrms-5m", None).unwrap();
    let ranges = model.physical_limits();
    let opts = EvalOptions { orientation_ik: true, partial_orientation_ik: true, ..EvalOptions::default().single() };
    let mut ev = Evaluator::new();
    let runs: Vec<_> =
        (0..SEEDS).map(|s| ev.evaluate(&model, &ranges, &JointSamples::new(model.chain_len(), 5000, 3000 + s), &opts)).collect();
    assert!(runs.iter().all(|r| r.orientation_completion.is_some_and(|c| c.cells > 0)), "IK decided every seed's W_OF");
    assert!(runs.iter().all(
        |r| r.full_orientation_volume_m3 <= r.partial_orientation_volume_m3 && r.partial_orientation_volume_m3 <= r.reachable_volume_m3
    ));
    for sub in [SubIndex::ReachableVolume, SubIndex::PartialOrientationVolume, SubIndex::FullOrientationVolume] {
        let values: Vec<f64> = runs.iter().map(|r| sub.value(r)).collect();
        let errors: Vec<f64> = runs.iter().map(|r| sub.standard_error(r)).collect();
        let (cov, ratio) = coverage(&values, &errors);
        assert!(
            cov >= 0.92 && ratio > 0.9 && ratio < 2.2,
            "{}: coverage {:.1} %, standard error / spread {ratio:.2}",
            sub.symbol(),
            100.0 * cov
        );
    }
}

/// The CKPI's bias bound (docs/ESTIMATORS.md, "Bias"): on the way from the default N to 16 N,
/// CI_j of `ssrms-5m`'s J4 sweep moves by less than the bound at every angle (by up to 0.7 %,
/// 2.3 standard errors, measured). Without orientation figures, as under IK on this sweep
/// (W_OF is 0 at every angle there, so W_P and the indices are all the CKPI has).
#[test]
fn the_ckpi_bias_bound_covers_its_change_to_sixteen_times_n() {
    use kinfault::ckpi::CKPI_RELATIVE_BIAS_BOUND;
    let opts = EvalOptions { orientation: false, ..Default::default() };
    let angles: Vec<f64> = (0..24).map(|j| -180.0 + 15.0 * j as f64).collect();
    let ckpi_at = |n: usize| sweep_ckpi(4, &angles, (n, 1), &opts, CkpiDefinition::from(CostTransform::Reciprocal));
    let reference = ckpi_at(3_200_000);
    // At N/10 the bound is scaled by (10)^(1/3) (`bias_bound_scale`) and covers the change to
    // 160 N.
    for (n, scale) in [(200_000, 1.0), (20_000, 10f64.cbrt())] {
        let c = ckpi_at(n);
        for j in 0..angles.len() {
            let change = (c.ci[j] - reference.ci[j]).abs();
            assert!((c.bias_bound[j] / (scale * CKPI_RELATIVE_BIAS_BOUND * c.ci[j]) - 1.0).abs() < 1e-12, "N {n}: {}", c.bias_bound[j]);
            assert!(change <= c.bias_bound[j], "CI_{j}: {} at {n}, {} at 3.2 M, bias bound {}", c.ci[j], reference.ci[j], c.bias_bound[j]);
        }
    }
}

/// CI_j with W_OF decided by IK, the front ends' default, on a sweep where W_OF weighs (J2
/// of the healthy arm; with J4 locked IK's W_OF is 0): conservative as the closing's.
/// Measured on 8 angles and 200 seeds: coverage 99.5–100 %, standard errors 1.8–2.0 times
/// the seeds' spread (docs/ESTIMATORS.md, "Error bars"); here 4 of those angles, 100 seeds.
#[test]
fn the_intervals_of_the_ckpi_by_ik_cover_the_mean_of_many_seeds() {
    let opts = EvalOptions { orientation_replicates: true, orientation_ik: true, ..Default::default() };
    let angles = [-157.5, -67.5, 22.5, 112.5];
    let definition = CkpiDefinition::from(CostTransform::Reciprocal);
    let ckpis: Vec<_> = (0..SEEDS / 2).map(|s| sweep_ckpi(2, &angles, (3000, 2000 + s), &opts, definition)).collect();
    assert!(ckpis.iter().all(|c| c.error_leaves_out.is_empty() && c.bias_bound.iter().all(|b| b.is_finite())));
    assert_ckpi_covers(&ckpis, 2.6);
}
