//! What the `jacobi` and `best_of` benches share: the arms of the singular-value kernel's
//! benchmarks and their Jacobians at random configurations.

use kinfault::indices::{JacobianBatch, LANES};
use kinfault::kinematics::{Chain, Data, Pose};
use kinfault::Model;
use rand::{Rng, SeedableRng};

/// `arm` healthy (D_f = 7), with J3 locked (D_f = 6) and with J3 and J5 locked (D_f = 5, the
/// arms a depth-2 failure-tolerance map evaluates), named by their D_f.
pub fn kernel_arms(arm: &Model) -> [(usize, Model); 3] {
    let dof6 = arm.locked_at(kinfault::JointNumber(3), 0.4).unwrap();
    let dof5 = dof6.locked_at(kinfault::JointNumber(5), -0.7).unwrap();
    [(7, arm.clone()), (6, dof6), (5, dof5)]
}

/// Jacobians of `model` at `n` random configurations (a fixed seed).
pub fn jacobians(model: &Model, n: usize) -> Vec<Vec<[f64; 6]>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    let chain = Chain::new(model);
    let mut data = Data::new(&chain);
    (0..n)
        .map(|_| {
            let q: Vec<f64> = model.joints().iter().map(|j| rng.gen_range(j.limits.min..j.limits.max)).collect();
            chain.jacobian_from(&Pose::IDENTITY, &q, &mut data);
            data.jac.clone()
        })
        .collect()
}

/// The Jacobians packed in lanes, [`LANES`] to a batch.
pub fn pack(jacs: &[Vec<[f64; 6]>]) -> Vec<JacobianBatch> {
    jacs.chunks(LANES)
        .map(|chunk| {
            let mut b = JacobianBatch::new(chunk[0].len());
            for (l, j) in chunk.iter().enumerate() {
                b.set_lane(l, j);
            }
            b
        })
        .collect()
}
