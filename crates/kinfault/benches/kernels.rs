//! Criterion benchmarks of the hot kernels on `ssrms-5m` (see docs/PERFORMANCE.md).
//!
//! Throughput is in configurations (or (sample, angle) pairs), so criterion's per-element
//! time is the figure the performance targets are written in. Run one-thread figures with
//! `RAYON_NUM_THREADS=1`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use kinfault::control::CancelToken;
use kinfault::model::load;
use kinfault::sampling::JointSamples;
use kinfault::sweep::{sweep_at, SweepBasis, SweepQuery, ANGLE_BLOCK};
use kinfault::workspace::{estimate, fill_points, EvalOptions, Evaluator, GridScratch, Points};
use kinfault::JointNumber;

const N: usize = 200_000;

fn per_config(c: &mut Criterion) {
    let model = load("ssrms-5m", None).unwrap();
    let ranges = model.physical_limits();
    let samples = JointSamples::new(model.chain_len(), 8192, 1);
    let mut g = c.benchmark_group("per_config");
    g.throughput(Throughput::Elements(samples.len() as u64));
    let mut points = Points::default();
    let all = EvalOptions { orientation: false, ..Default::default() };
    g.bench_function("fk_jacobian_indices", |b| b.iter(|| fill_points(&model, &ranges, &samples, &all, &mut points)));
    let pos = EvalOptions::volume_only();
    g.bench_function("fk_positions", |b| b.iter(|| fill_points(&model, &ranges, &samples, &pos, &mut points)));
    g.finish();
}

fn workspace(c: &mut Criterion) {
    let model = load("ssrms-5m", None).unwrap();
    let ranges = model.physical_limits();
    let samples = JointSamples::new(model.chain_len(), N, 1);
    let mut g = c.benchmark_group("workspace");
    g.sample_size(10);
    g.throughput(Throughput::Elements(N as u64));
    let mut ev = Evaluator::new();
    let all = EvalOptions::default();
    g.bench_function("evaluate_all_indices", |b| b.iter(|| ev.evaluate(&model, &ranges, &samples, &all)));
    let vol = EvalOptions::volume_only();
    g.bench_function("evaluate_volume", |b| b.iter(|| ev.evaluate(&model, &ranges, &samples, &vol)));
    let mut points = Points::default();
    fill_points(&model, &ranges, &samples, &vol, &mut points);
    let mut scratch = GridScratch::default();
    g.bench_function("estimate_volume", |b| b.iter(|| estimate(&points, &vol, &mut scratch)));
    g.finish();
}

fn sweep(c: &mut Criterion) {
    let model = load("ssrms-5m", None).unwrap();
    let ranges = model.physical_limits();
    let samples = JointSamples::new(model.chain_len(), N, 1);
    let mut g = c.benchmark_group("sweep");
    g.sample_size(10);
    for (name, opts, count) in [("volume", EvalOptions::volume_only(), 36usize), ("all_indices", EvalOptions::default(), 8)] {
        let angles: Vec<f64> = (0..count).map(|j| -3.0 + 6.0 * j as f64 / count as f64).collect();
        g.throughput(Throughput::Elements((N * count) as u64));
        g.bench_with_input(BenchmarkId::new(name, "J4"), &angles, |b, a| {
            let q = SweepQuery { model: &model, ranges: &ranges, joint: JointNumber(4), samples: &samples, eval: &opts };
            b.iter(|| sweep_at(&q, a.clone(), &CancelToken::new()).unwrap())
        });
    }
    // The per-angle part alone: points of every sample from the shared basis at one block of
    // lock angles (as a sweep fills them), no estimate.
    let block: Vec<f64> = (0..ANGLE_BLOCK).map(|j| -3.0 + 0.5 * j as f64).collect();
    let mut points: Vec<Points> = block.iter().map(|_| Points::default()).collect();
    for (name, opts) in [("positions_fill", EvalOptions::volume_only()), ("all_indices_fill", EvalOptions::default())] {
        let basis = SweepBasis::new(&model, &ranges, 3, &samples, &opts).unwrap();
        g.throughput(Throughput::Elements((N * block.len()) as u64));
        g.bench_function(BenchmarkId::new(name, "J4"), |b| b.iter(|| basis.fill_many(&block, &mut points)));
    }
    g.finish();
}

criterion_group!(benches, per_config, workspace, sweep);
criterion_main!(benches);
