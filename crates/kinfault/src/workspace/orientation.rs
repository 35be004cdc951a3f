//! The equal-volume partition of SO(3) that the orientation bins index (see the module docs
//! of `workspace`).

use crate::kinematics::{cross, dot, normalize, perpendicular, V3};
use crate::simd::{Lanes, LANES};
use std::f64::consts::PI;

/// The equal-volume orientation partition of SO(3) (see the [module docs](super)).
#[derive(Clone, Copy, Debug)]
pub struct OrientationPartition {
    /// Equal-area bands of the roll axis direction's height.
    pub bands: usize,
    lon: Sectors,
    spin: Sectors,
    /// Roll axis and a perpendicular, in the tool frame.
    pub(crate) roll: V3,
    pub(crate) perp: V3,
}

impl OrientationPartition {
    /// The partition used for `n` samples: about `√N / 3` bins, as `b` bands × `n_lon` longitudes × `n_roll` roll angles with `b` the largest
    /// integer with `2b³` bins at most that, and the other two as near `2b` and `b` as makes the
    /// product nearest the target. The bin count then grows with N in steps of a few per cent
    /// rather than by the factors of 2b³ (54, 128, 250, …), which W_OF follows (its coverage
    /// test resolves caps of orientations about a bin wide).
    pub fn for_samples(n: usize, roll_axis: V3) -> Self {
        let target = (2.0 * (n as f64).sqrt() / 6.0).max(2.0);
        let b = ((target / 2.0).cbrt().floor() as usize).clamp(1, MAX_BANDS);
        let rest = target / b as f64;
        let n_roll = ((rest / 2.0).sqrt().round() as usize).clamp(1, 2 * MAX_BANDS);
        let n_lon = ((rest / n_roll as f64).round() as usize).clamp(1, 2 * MAX_BANDS);
        Self::new(b, n_lon, n_roll, roll_axis)
    }

    /// The partition into `bands` × `n_lon` × `n_roll` bins (each at most 2·[`MAX_BANDS`]).
    pub fn new(bands: usize, n_lon: usize, n_roll: usize, roll_axis: V3) -> Self {
        let perp = perpendicular(&roll_axis);
        OrientationPartition { bands, roll: roll_axis, perp, lon: Sectors::new(n_lon), spin: Sectors::new(n_roll) }
    }

    /// Number of bins.
    pub fn bins(&self) -> usize {
        self.bands * self.lon.n * self.spin.n
    }

    /// Bins of the [`LANES`] orientations whose roll axes point along `d` with the
    /// perpendiculars at `w` (both already in the reference frame).
    #[inline(always)]
    pub(super) fn bins_lanes(&self, d: &[Lanes; 3], w: &[Lanes; 3]) -> [u32; LANES] {
        let (b, n_lon, n_roll) = (self.bands as u32, self.lon.n as u32, self.spin.n as u32);
        let lon = self.lon.of_lanes(&d[1], &d[0]);
        let (mut y, mut x, mut band) = ([0.0; LANES], [0.0; LANES], [0u32; LANES]);
        for l in 0..LANES {
            let d = [d[0][l], d[1][l], d[2][l]];
            let w = [w[0][l], w[1][l], w[2][l]];
            band[l] = (((d[2] + 1.0) * 0.5 * b as f64) as u32).min(b - 1);
            let f1 = roll_reference(&d);
            let f2 = cross(&d, &f1);
            (y[l], x[l]) = (dot(&w, &f2), dot(&w, &f1));
        }
        let roll = self.spin.of_lanes(&y, &x);
        std::array::from_fn(|l| ((band[l] * n_lon) + lon[l]) * n_roll + roll[l])
    }
}

impl OrientationPartition {
    /// The centre of `bin` in the reference frame, as the roll axis's direction `d` and the
    /// perpendicular's `w` (the tool's roll axis and perpendicular carried there): the middle
    /// of its band's height, of its longitude sector and of its roll sector. The oracle of the
    /// test that every bin holds its centre.
    #[cfg(test)]
    pub(crate) fn center(&self, bin: u32) -> (V3, V3) {
        let (n_lon, n_roll) = (self.lon.n as u32, self.spin.n as u32);
        let (band, lon, roll) = (bin / (n_lon * n_roll), (bin / n_roll) % n_lon, bin % n_roll);
        let mid = |k: u32, n: u32| -PI + 2.0 * PI * (k as f64 + 0.5) / n as f64;
        let z = -1.0 + 2.0 * (band as f64 + 0.5) / self.bands as f64;
        let (s, c) = mid(lon, n_lon).sin_cos();
        let rho = (1.0 - z * z).max(0.0).sqrt();
        let d = [rho * c, rho * s, z];
        let f1 = roll_reference(&d);
        let f2 = cross(&d, &f1);
        let (s, c) = mid(roll, n_roll).sin_cos();
        (d, std::array::from_fn(|i| c * f1[i] + s * f2[i]))
    }
}

/// The direction roll angles about unit `d` are measured from: k × d normalised, with k the
/// z axis away from the poles, else the x axis.
#[inline(always)]
fn roll_reference(d: &V3) -> V3 {
    let pole = d[2].abs() >= 0.9;
    normalize([if pole { 0.0 } else { -d[1] }, if pole { -d[2] } else { d[0] }, if pole { d[1] } else { 0.0 }])
}

/// Largest number of bands `b` of the orientation partition (N ≈ 10¹¹ samples); longitudes
/// and roll angles have at most twice as many sectors.
const MAX_BANDS: usize = 32;

/// `n` equal sectors of the circle starting at −π: `of(y, x)` is
/// `⌊(atan2(y, x) + π)·n / 2π⌋` without the arctangent. Angle θ lies past the boundary φ
/// when, on the upper half (y ≥ 0, θ ∈ [0, π]), `x ≤ r cos φ` for φ ≥ 0, and on the lower half
/// (θ = −acos(x/r)) when `x ≥ r cos φ` for φ < 0; the boundaries' cosines are computed once.
#[derive(Clone, Copy, Debug)]
struct Sectors {
    n: usize,
    cos: [f64; 2 * MAX_BANDS],
}

impl Sectors {
    fn new(n: usize) -> Sectors {
        let mut cos = [0.0; 2 * MAX_BANDS];
        for (k, c) in cos.iter_mut().enumerate().take(n).skip(1) {
            *c = (-PI + 2.0 * PI * k as f64 / n as f64).cos();
        }
        Sectors { n, cos }
    }

    /// The sectors of [`LANES`] points `(x, y)`.
    #[inline(always)]
    fn of_lanes(&self, y: &Lanes, x: &Lanes) -> [u32; LANES] {
        let r: Lanes = std::array::from_fn(|l| (x[l] * x[l] + y[l] * y[l]).sqrt());
        let mut idx = [0; LANES];
        for k in 1..self.n {
            // Boundary k lies at φ = −π + 2πk/n, non-negative from k = n/2 on.
            let (upper, cos) = (2 * k >= self.n, self.cos[k]);
            for l in 0..LANES {
                let (above, left, right) = (y[l] >= 0.0, x[l] <= r[l] * cos, x[l] >= r[l] * cos);
                idx[l] += if upper { above & left } else { above | right } as u32;
            }
        }
        idx
    }
}

/// Rotates `v` about unit `a` by the angle with cosine `c` and sine `s`, per lane.
#[inline(always)]
pub(super) fn rotate_about_lanes(a: &V3, v: &[Lanes; 3], c: &Lanes, s: &Lanes) -> [Lanes; 3] {
    let mut out = [[0.0; LANES]; 3];
    for l in 0..LANES {
        let v = [v[0][l], v[1][l], v[2][l]];
        let par = dot(a, &v);
        let x = cross(a, &v);
        for i in 0..3 {
            out[i][l] = v[i] * c[l] + x[i] * s[l] + a[i] * par * (1.0 - c[l]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// `bins_lanes` against the bins from the spherical angles by arctangents.
    #[test]
    fn orientation_bins_agree_with_the_angles() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let parts = [100usize, 50_000, 10_000_000].map(|n| OrientationPartition::for_samples(n, [0.0, 0.0, 1.0]));
        for part in parts.into_iter().chain([OrientationPartition::new(3, 7, 5, [0.0, 0.0, 1.0])]) {
            let (b, n_lon, n_roll) = (part.bands, part.lon.n, part.spin.n);
            let sector = |y: f64, x: f64, m: usize| {
                let t = (y.atan2(x) + PI) / (2.0 * PI) * m as f64;
                ((t as usize).min(m - 1), (t - t.round()).abs())
            };
            for _ in 0..5_000 {
                let mut unit = || normalize(std::array::from_fn(|_| rng.gen_range(-1.0..1.0)));
                let d = unit();
                let w = normalize(cross(&d, &unit()));
                let t = (d[2] + 1.0) * 0.5 * b as f64;
                let band = (t as usize).min(b - 1);
                let (lon, lon_edge) = sector(d[1], d[0], n_lon);
                let k = if d[2].abs() >= 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 0.0, 1.0] };
                let f1 = normalize(cross(&k, &d));
                let (roll, roll_edge) = sector(dot(&w, &cross(&d, &f1)), dot(&w, &f1), n_roll);
                // Rounding may differ right on a boundary.
                if (t - t.round()).abs() < 1e-9 || lon_edge < 1e-9 || roll_edge < 1e-9 {
                    continue;
                }
                let lanes = |v: V3| v.map(|x| [x; LANES]);
                let got = part.bins_lanes(&lanes(d), &lanes(w));
                assert_eq!(got[LANES - 1] as usize, (band * n_lon + lon) * n_roll + roll, "{part:?}, d {d:?}, w {w:?}");
                assert!((got[0] as usize) < part.bins());
            }
        }
    }

    /// Every bin holds its centre, a rotation (unit, perpendicular axes).
    #[test]
    fn each_bin_holds_its_centre() {
        for part in [100usize, 50_000, 200_000, 10_000_000].map(|n| OrientationPartition::for_samples(n, [0.0, 0.0, 1.0])) {
            for bin in 0..part.bins() as u32 {
                let (d, w) = part.center(bin);
                assert!((dot(&d, &d) - 1.0).abs() < 1e-12 && (dot(&w, &w) - 1.0).abs() < 1e-12 && dot(&d, &w).abs() < 1e-12);
                let lanes = |v: V3| v.map(|x| [x; LANES]);
                assert_eq!(part.bins_lanes(&lanes(d), &lanes(w))[0], bin, "{part:?}");
            }
        }
    }

    #[test]
    fn sectors_agree_with_the_arctangent() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for n in [1usize, 2, 3, 4, 5, 8, 13, 24, 64] {
            let s = Sectors::new(n);
            for _ in 0..20_000 {
                let (x, y): (f64, f64) = (rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
                let t = (y.atan2(x) + PI) / (2.0 * PI) * n as f64;
                // Rounding may differ right on a boundary.
                if (t - t.round()).abs() < 1e-9 {
                    continue;
                }
                assert_eq!(s.of_lanes(&[y; LANES], &[x; LANES])[3] as usize, (t as usize).min(n - 1), "n {n}, ({x}, {y})");
            }
            // The axes and the boundary at ±π.
            for (y, x) in [(0.0f64, 1.0f64), (1.0, 0.0), (-1.0, 0.0), (0.0, -1.0), (-1e-300, -1.0)] {
                let t = ((y.atan2(x) + PI) / (2.0 * PI) * n as f64) as usize;
                let got = s.of_lanes(&[y; LANES], &[x; LANES])[5] as usize;
                assert!(
                    got == t.min(n - 1) || (t as i64 - got as i64).abs() == 1 || (got == 0 && t >= n - 1),
                    "n {n}, ({x}, {y}): {got} vs {t}"
                );
            }
        }
    }
}
