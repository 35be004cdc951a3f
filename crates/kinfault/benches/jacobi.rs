//! Singular-value indices per configuration: scalar Gram + Jacobi (`gram_singular_values`)
//! against the lane-batched kernel (`batch_singular_value_indices`, and
//! `batch_singular_value_indices_pair` as the workspace and sweep fills call it), on Jacobians of
//! `ssrms-5m` at random configurations (D_f = 7, D_f = 6 with joint 3 locked, and D_f = 5 with
//! joint 5 locked too).
//!
//! `cargo bench -p kinfault --bench jacobi`; throughput is in configurations. The Jacobians
//! are computed (and, for `batch`, packed into `JacobianBatch`es) outside the timed loop;
//! `batch_with_packing` includes the packing. Variants worth comparing: `--features avx512`
//! (the AVX-512 copy of the kernel), and `RUSTFLAGS="-C target-cpu=native"` with its own
//! `CARGO_TARGET_DIR`.

mod common;

use common::{jacobians, kernel_arms, pack};
use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use kinfault::indices::{
    batch_singular_value_indices, batch_singular_value_indices_pair, gram_singular_values, BatchIndices, JacobianBatch, LANES,
};
use kinfault::model::preset;

const N: usize = 4096;

fn bench(c: &mut Criterion) {
    let arm = preset("ssrms-5m").unwrap();
    let inv_length = 1.0 / arm.link_length_sum();
    for (dof, model) in kernel_arms(&arm) {
        let name = format!("dof{dof}");
        let jacs = jacobians(&model, N);
        let batches = pack(&jacs);
        let mut group = c.benchmark_group(format!("indices/{name}"));
        group.throughput(Throughput::Elements(N as u64));
        group.bench_function(BenchmarkId::from_parameter("scalar_gram"), |b| {
            b.iter(|| {
                let mut acc = 0.0;
                for j in &jacs {
                    let mut sv = [0.0; 6];
                    let m = gram_singular_values(black_box(j), inv_length, &mut sv);
                    acc += sv[m - 1] + sv[0] + sv[..m].iter().product::<f64>();
                }
                acc
            })
        });
        group.bench_function(BenchmarkId::from_parameter("batch"), |b| {
            b.iter(|| {
                let mut acc = 0.0;
                let mut out = BatchIndices::default();
                for batch in &batches {
                    batch_singular_value_indices(black_box(batch), inv_length, &mut out);
                    acc += out.smin[0] + out.smax[LANES - 1] + out.product[3];
                }
                acc
            })
        });
        group.bench_function(BenchmarkId::from_parameter("batch_pairs"), |b| {
            b.iter(|| {
                let mut acc = 0.0;
                let mut out = [BatchIndices::default(); 2];
                for pair in batches.chunks_exact(2) {
                    batch_singular_value_indices_pair(black_box(pair.try_into().unwrap()), inv_length, &mut out);
                    acc += out[0].smin[0] + out[1].smax[LANES - 1] + out[1].product[3];
                }
                acc
            })
        });
        group.bench_function(BenchmarkId::from_parameter("batch_with_packing"), |b| {
            b.iter(|| {
                let mut acc = 0.0;
                let mut out = BatchIndices::default();
                let mut batch = JacobianBatch::new(model.dof());
                for chunk in jacs.chunks(LANES) {
                    for (l, j) in chunk.iter().enumerate() {
                        batch.set_lane(l, black_box(j));
                    }
                    batch_singular_value_indices(&batch, inv_length, &mut out);
                    acc += out.smin[0] + out.smax[LANES - 1] + out.product[3];
                }
                acc
            })
        });
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
