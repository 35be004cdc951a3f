//! The fastest of many repetitions of the hot kernels on `ssrms-5m`, one thread
//! (`RAYON_NUM_THREADS=1 cargo bench -p kinfault --bench best_of`).
//!
//! Criterion's means on this VM move by 15–50 % from run to run with its neighbours' load;
//! the fastest repetition is what the code costs when nothing else runs, and moves by a few
//! per cent. docs/PERFORMANCE.md gives both.

mod common;

use common::{jacobians, kernel_arms, pack};
use kinfault::indices::{batch_singular_value_indices, batch_singular_value_indices_pair, BatchIndices, LANES};
use kinfault::model::{load, Model};
use kinfault::sampling::JointSamples;
use kinfault::sweep::{SweepBasis, ANGLE_BLOCK};
use kinfault::workspace::{estimate, fill_points, EvalOptions, GridScratch, Points};
use kinfault::JointNumber;
use std::hint::black_box;
use std::time::Instant;

/// Seconds of the fastest of `reps` calls of `f`.
fn best<R>(reps: usize, mut f: impl FnMut() -> R) -> f64 {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            black_box(f());
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn report(what: &str, seconds: f64, elements: usize) {
    println!("{what:<64} {:>8.1} ns", seconds / elements as f64 * 1e9);
}

fn main() {
    let model = load("ssrms-5m", None).unwrap();
    println!("best of many repetitions, {} rayon thread(s), ns per element", rayon::current_num_threads());

    let ranges = model.physical_limits();
    let samples = JointSamples::new(model.chain_len(), 8192, 1);
    let mut points = Points::default();
    let all = EvalOptions { orientation: false, ..Default::default() };
    for (what, opts) in
        [("per configuration: FK + Jacobian + σ_min, k, w", all), ("per configuration: tool positions", EvalOptions::volume_only())]
    {
        report(what, best(2000, || fill_points(&model, &ranges, &samples, &opts, &mut points)), samples.len());
    }

    // The singular-value kernel alone, on prepacked batches of Jacobians at random
    // configurations (as `benches/jacobi.rs`): the healthy arm, J3 locked, J3 and J5 locked.
    for (dof, m) in kernel_arms(&model) {
        let name = format!("D_f = {dof}");
        let batches = pack(&jacobians(&m, 4096));
        let inv_length = 1.0 / m.link_length_sum();
        let t = best(2000, || {
            let mut out = BatchIndices::default();
            for b in &batches {
                batch_singular_value_indices(b, inv_length, &mut out);
                black_box(&out);
            }
        });
        report(&format!("per configuration: σ_min, σ_max, ∏σ alone, {name}"), t, batches.len() * LANES);
        let t = best(2000, || {
            let mut out = [BatchIndices::default(); 2];
            for b in batches.chunks_exact(2) {
                batch_singular_value_indices_pair(b.try_into().unwrap(), inv_length, &mut out);
                black_box(&out);
            }
        });
        report(&format!("per configuration: σ_min, σ_max, ∏σ alone, {name}, batch pairs"), t, batches.len() / 2 * 2 * LANES);
    }

    // Sweeps of J4 (chain number 4) at one block of lock angles, on the healthy arm (the
    // locked arms have 6 joints, with orientation bins) and with J2 locked (5 joints, as in
    // the second failures of a depth-2 map).
    let n = 50_000;
    let samples = JointSamples::new(model.chain_len(), n, 1);
    let block: Vec<f64> = (0..ANGLE_BLOCK).map(|j| -3.0 + 0.5 * j as f64).collect();
    let opts = EvalOptions::default();
    let arms: [(&str, Model); 2] = [("7 joints", model.clone()), ("J2 locked", model.locked_at(JointNumber(2), 0.4).unwrap())];
    for (arm, m) in arms {
        let ranges = m.physical_limits();
        let i = m.moving_index(JointNumber(4)).unwrap();
        let mut points: Vec<Points> = block.iter().map(|_| Points::default()).collect();
        let per = n * block.len();
        for (what, o) in [("positions", EvalOptions::volume_only()), ("every index", opts.clone())] {
            let basis = SweepBasis::new(&m, &ranges, i, &samples, &o).unwrap();
            report(&format!("per (sample, angle), {arm}, J4 sweep fill: {what}"), best(30, || basis.fill_many(&block, &mut points)), per);
        }
        let mut scratch = GridScratch::default();
        let t = best(30, || {
            for p in &points {
                black_box(estimate(p, &opts, &mut scratch));
            }
        });
        report(&format!("per (sample, angle), {arm}, J4 sweep estimates: every index"), t, per);
    }
}
