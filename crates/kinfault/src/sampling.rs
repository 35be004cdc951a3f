//! Seeded joint-space samples shared by every evaluation (common random numbers).
//!
//! Samples are stored as uniform numbers `u ∈ [0, 1)` per chain joint (by joint number), and
//! mapped to angles `q = min + u·(max − min)` over whatever ranges are in force. So the same
//! samples serve every lock angle of a sweep and every pass of the artificial-limit iteration,
//! and the differences between evaluations come from the arm, not from sampling noise.
//! Each joint's column comes from its own ChaCha8 stream: the numbers do not depend on the
//! thread count, on which joints are locked, or on N (the first N/2 samples of a run with N
//! are the samples of a run with N/2).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `n` samples for every joint of a chain of `chain_len` joints.
#[derive(Clone, Debug)]
pub struct JointSamples {
    n: usize,
    seed: u64,
    /// Column-major: joint number j (1-based) occupies `u[(j-1)*n .. j*n]`.
    u: Vec<f64>,
}

impl JointSamples {
    /// Draws `n` samples per joint of a chain of `chain_len` joints from `seed`.
    pub fn new(chain_len: usize, n: usize, seed: u64) -> Self {
        let mut u = vec![0.0; chain_len * n];
        for (j, col) in u.chunks_mut(n.max(1)).enumerate() {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(j as u64 + 1);
            for x in col.iter_mut() {
                *x = rng.gen::<f64>();
            }
        }
        JointSamples { n, seed, u }
    }

    /// N.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether N = 0.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The seed they were drawn from.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The uniform numbers of joint `number` (1-based).
    pub fn column(&self, number: crate::JointNumber) -> &[f64] {
        let j = number.get();
        &self.u[(j - 1) * self.n..j * self.n]
    }

    /// The first `n` samples (a prefix keeps every column's first values).
    pub fn prefix(&self, n: usize) -> JointSamples {
        let n = n.min(self.n);
        let joints = self.u.len() / self.n.max(1);
        let mut u = Vec::with_capacity(joints * n);
        for j in 0..joints {
            u.extend_from_slice(&self.u[j * self.n..j * self.n + n]);
        }
        JointSamples { n, seed: self.seed, u }
    }
}
