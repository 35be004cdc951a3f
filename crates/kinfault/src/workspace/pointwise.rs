//! A reference estimator of W_P, W_OP and W_OF that shares nothing with the engine but the IK
//! solver (docs/ESTIMATORS.md, "Inverse kinematics at the cells' centres"): no joint samples,
//! grid, window, partition or cell. Points are drawn uniformly in a cube about the first
//! moving joint's origin; a point is in W_P when a position-only solve reaches it, and it is
//! tested against K uniformly random orientations (the same at every point). Its volumes are
//! the cube's times the share of points, with binomial standard errors; as K grows, W_OF
//! approaches the positions that reach every orientation from above. Slow (K solves per
//! point of W_OF), so it is a check, not part of any command.

use crate::error::{Error, Result};
use crate::ik::{solve, IkOptions, IkScratch};
use crate::kinematics::{Chain, Pose, M3};
use crate::model::{JointRange, Model};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::f64::consts::TAU;

/// What to draw and how hard to try.
#[derive(Clone, Copy, Debug)]
pub struct PointwiseOptions {
    /// Half the cube's edge, m (it must hold W_P).
    pub half_width: f64,
    /// Points drawn.
    pub points: usize,
    /// Test orientations K.
    pub orientations: usize,
    /// Random starts of a full solve after the 3 earlier solutions of the point nearest in
    /// orientation.
    pub random_starts: usize,
    /// Also count every orientation a point of W_P reaches, for W_OP (share ≥ `tau_partial`);
    /// otherwise a point stops at its first miss.
    pub partial: bool,
    /// τ_P.
    pub tau_partial: f64,
    /// Seed of the points, the orientations and the starts.
    pub seed: u64,
}

impl Default for PointwiseOptions {
    fn default() -> Self {
        PointwiseOptions { half_width: 1.0, points: 1000, orientations: 300, random_starts: 10, partial: false, tau_partial: 0.5, seed: 11 }
    }
}

/// Volumes (m³) and their binomial standard errors; W_OP is NaN without `partial`.
#[derive(Clone, Copy, Debug)]
pub struct PointwiseVolumes {
    /// W_P.
    pub reachable_m3: f64,
    /// Its standard error.
    pub reachable_se_m3: f64,
    /// W_OP: the points of W_P that reach at least τ_P of the orientations.
    pub partial_m3: f64,
    /// Its standard error.
    pub partial_se_m3: f64,
    /// W_OF: the points that reach every one of them.
    pub full_m3: f64,
    /// Its standard error.
    pub full_se_m3: f64,
    /// Points of W_P.
    pub in_reach: usize,
}

/// Shoemake's uniform unit quaternion, as a rotation matrix.
pub(crate) fn uniform_rotation(rng: &mut ChaCha8Rng) -> M3 {
    let (u, a, b): (f64, f64, f64) = (rng.gen(), TAU * rng.gen::<f64>(), TAU * rng.gen::<f64>());
    let (s, c) = ((1.0 - u).sqrt(), u.sqrt());
    let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(c * b.cos(), s * a.sin(), s * a.cos(), c * b.sin()));
    let m = q.to_rotation_matrix();
    std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
}

impl PointwiseOptions {
    /// Refuses a cube without volume, no points or orientations, and τ_P outside (0, 1].
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, value: f64, why: &str| Err(Error::invalid("pointwise reference", field, value, why));
        if !(self.half_width.is_finite() && self.half_width > 0.0) {
            return bad("half_width", self.half_width, "the cube's half width must be a positive length (m)");
        }
        if self.points == 0 || self.orientations == 0 {
            return bad(
                "points/orientations",
                self.points.min(self.orientations) as f64,
                "at least one point and one orientation are needed",
            );
        }
        if !(self.tau_partial > 0.0 && self.tau_partial <= 1.0) {
            return bad("tau_partial", self.tau_partial, "τ_P must lie in (0, 1]");
        }
        Ok(())
    }
}

/// The reference volumes of `model` over its physical limits. Each point draws its own random
/// numbers (seeded by `seed` and its index): the same result for any thread count.
pub fn pointwise_volumes(model: &Model, opts: &PointwiseOptions) -> Result<PointwiseVolumes> {
    opts.validate()?;
    let chain = Chain::new(model);
    let ranges = model.physical_limits();
    let base = Pose::from_isometry(&model.joints()[0].origin);
    let mut orng = ChaCha8Rng::seed_from_u64(opts.seed);
    let turns: Vec<M3> = (0..opts.orientations).map(|_| uniform_rotation(&mut orng)).collect();
    let random_q =
        |rng: &mut ChaCha8Rng, ranges: &[JointRange]| ranges.iter().map(|r| r.min + rng.gen::<f64>() * r.width()).collect::<Vec<f64>>();
    let position = IkOptions { position_only: true, position_tolerance: 1e-5, ..IkOptions::default() };
    let pose = IkOptions { max_iterations: 100, position_tolerance: 1e-4, orientation_tolerance: 1e-3, ..IkOptions::default() };
    // Per point: (in W_P, orientations reached, reached all).
    let per_point: Vec<(bool, usize, bool)> = (0..opts.points)
        .into_par_iter()
        .map_init(
            || IkScratch::new(&chain),
            |scratch, i| {
                let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
                let h = opts.half_width;
                let local = [rng.gen_range(-h..h), rng.gen_range(-h..h), rng.gen_range(-h..h)];
                let p = base.compose(&Pose { p: local, ..Pose::IDENTITY }).p;
                let Some(q) = (0..20).find_map(|_| {
                    let r = solve(&chain, &Pose { p, ..Pose::IDENTITY }, &random_q(&mut rng, &ranges), &ranges, &position, scratch);
                    r.success.then_some(r.q)
                }) else {
                    return (false, 0, false);
                };
                // The point's solutions, each with its orientation (computed once).
                let mut known = vec![(chain.forward(&q).r, q)];
                let mut reached = 0;
                for r in &turns {
                    // Nearest in orientation first: the largest trace of R_known^T R.
                    let closeness = |f: &M3| -(0..3).map(|a| (0..3).map(|b| f[a][b] * r[a][b]).sum::<f64>()).sum::<f64>();
                    known.sort_by(|a, b| closeness(&a.0).total_cmp(&closeness(&b.0)));
                    let target = Pose { r: *r, p };
                    let starts: Vec<Vec<f64>> = known
                        .iter()
                        .take(3)
                        .map(|k| k.1.clone())
                        .chain((0..opts.random_starts).map(|_| random_q(&mut rng, &ranges)))
                        .collect();
                    match starts.iter().map(|q0| solve(&chain, &target, q0, &ranges, &pose, scratch)).find(|r| r.success) {
                        Some(s) => {
                            reached += 1;
                            if known.len() < 32 {
                                known.push((chain.forward(&s.q).r, s.q));
                            }
                        }
                        None if !opts.partial => return (true, reached, false),
                        None => {}
                    }
                }
                (true, reached, reached == turns.len())
            },
        )
        .collect();
    let cube = (2.0 * opts.half_width).powi(3);
    let n = opts.points as f64;
    let share = |k: usize| {
        let f = k as f64 / n;
        (cube * f, cube * (f * (1.0 - f) / n).sqrt())
    };
    let in_reach = per_point.iter().filter(|p| p.0).count();
    let (reachable_m3, reachable_se_m3) = share(in_reach);
    let (full_m3, full_se_m3) = share(per_point.iter().filter(|p| p.2).count());
    let need = (opts.tau_partial * opts.orientations as f64).ceil() as usize;
    let (partial_m3, partial_se_m3) =
        if opts.partial { share(per_point.iter().filter(|p| p.0 && p.1 >= need).count()) } else { (f64::NAN, f64::NAN) };
    Ok(PointwiseVolumes { reachable_m3, reachable_se_m3, partial_m3, partial_se_m3, full_m3, full_se_m3, in_reach })
}
