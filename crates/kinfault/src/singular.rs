//! Structural singularities of a locked joint (docs/DEFINITIONS.md §18): lock angles at which
//! the remaining arm is singular at *every* configuration (ssrms-5m J6 = ±90°: four parallel
//! pitch axes; KUKA iiwa J4 or J6 = 0: two collinear axes), and the band of lock angles
//! around them where every index is dominated by that singularity.
//!
//! The rank measure of lock angle θ is `f(θ) = max_c σ_min/σ_max` of the locked arm's Jacobian
//! (linear rows divided by the arm's link-length sum, so that f has no unit) over a fixed,
//! seeded set of configurations c of the other joints inside their ranges. The Jacobian is
//! analytic in the configuration, so its rank drops below the generic rank either on a set of
//! measure zero or everywhere: f(θ) = 0 exactly when the locked arm is singular everywhere,
//! and near such an angle f grows with the distance to it. f does not depend on the Monte
//! Carlo samples, so the marks are the same at any N and seed.

use crate::error::Result;
use crate::indices::scale_linear_rows;
use crate::kinematics::{Chain, Data, Pose};
use crate::model::{JointNumber, JointRange, Model};
use crate::units::deg;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::f64::consts::TAU;

/// Configurations of the other joints at which f takes its maximum.
pub const RANK_CONFIGURATIONS: usize = 24;
/// f(θ*) at most this fraction of the sweep's median f: the arm locked at θ* is singular at
/// every configuration (rounding leaves ~10⁻¹⁶ there; a generic lock angle stays near 1).
pub const SINGULAR_RANK: f64 = 1e-6;
/// β: a lock angle whose f is at most this fraction of the sweep's median f lies in the band
/// of a structural singularity (docs/DEFINITIONS.md §18 says why 0.25).
pub const BAND_FRACTION: f64 = 0.25;

/// Where the rank measure is evaluated: a lock of `joint` of `model` with the other moving
/// joints over `ranges` (indexed like `model.joints`; the joint's own entry is ignored).
struct RankProbe {
    model: Model,
    joint: JointNumber,
    /// The configurations of the other joints, radians.
    configurations: Vec<Vec<f64>>,
    length: f64,
    /// The sweep's generic rank r: f is σ_r/σ_max.
    rank: usize,
}

impl RankProbe {
    fn new(model: &Model, ranges: &[JointRange], joint: JointNumber) -> Result<RankProbe> {
        let i = model.check_moving(joint, "singularity scan")?;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x51_6e_67);
        let configurations = (0..RANK_CONFIGURATIONS)
            .map(|_| ranges.iter().enumerate().filter(|(k, _)| *k != i).map(|(_, r)| r.min + rng.gen::<f64>() * r.width()).collect())
            .collect();
        let length = model.link_length_sum().max(f64::MIN_POSITIVE);
        Ok(RankProbe { model: model.clone(), joint, configurations, length, rank: (model.dof() - 1).min(6) })
    }

    /// The singular values (descending, relative to σ_max) of the arm locked at θ, at every
    /// configuration; none when the lock fails.
    fn relative_singular_values(&self, theta: f64) -> Vec<Vec<f64>> {
        let Ok(locked) = self.model.locked_at(self.joint, theta) else { return Vec::new() };
        let chain = Chain::new(&locked);
        let mut data = Data::new(&chain);
        self.configurations
            .iter()
            .map(|q| {
                chain.jacobian_from(&Pose::IDENTITY, q, &mut data);
                let mut jac = nalgebra::DMatrix::from_fn(6, chain.dof(), |r, c| data.jac[c][r]);
                scale_linear_rows(&mut jac, self.length);
                let mut sv: Vec<f64> = jac.singular_values().iter().copied().collect();
                sv.sort_by(|a, b| b.total_cmp(a));
                let top = sv[0];
                sv.iter().map(|s| if top > 0.0 { s / top } else { 0.0 }).collect()
            })
            .collect()
    }

    /// f(θ) = max over the configurations of σ_r/σ_max (a NaN counts as 0).
    fn rank(&self, theta: f64) -> f64 {
        rank_of(&self.relative_singular_values(theta), self.rank)
    }

    /// The minimum of f on [a, b] by golden-section search (f is |linear| near a zero, so the
    /// bracket shrinks to rounding in ~60 steps).
    fn minimum(&self, mut a: f64, mut b: f64) -> (f64, f64) {
        const G: f64 = 0.618_033_988_749_894_8;
        let (mut c, mut d) = (b - G * (b - a), a + G * (b - a));
        let (mut fc, mut fd) = (self.rank(c), self.rank(d));
        for _ in 0..60 {
            if fc <= fd {
                (b, d, fd) = (d, c, fc);
                c = b - G * (b - a);
                fc = self.rank(c);
            } else {
                (a, c, fc) = (c, d, fd);
                d = a + G * (b - a);
                fd = self.rank(d);
            }
        }
        let ends = [(a, self.rank(a)), (b, self.rank(b)), (c, fc), (d, fd)];
        ends.into_iter().fold((c, fc), |m, e| if e.1 < m.1 { e } else { m })
    }

    /// Where f crosses `level` between `inside` (f ≤ level) and `outside` (f > level), by
    /// bisection to 10⁻⁶ rad.
    fn crossing(&self, mut inside: f64, mut outside: f64, level: f64) -> f64 {
        while (outside - inside).abs() > 1e-6 {
            let mid = 0.5 * (inside + outside);
            if self.rank(mid) <= level {
                inside = mid;
            } else {
                outside = mid;
            }
        }
        inside
    }
}

/// One structural singularity of a sweep and the band of lock angles it dominates.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SingularBand {
    /// The lock angle θ* at which the remaining arm is singular at every configuration
    /// (radians; the unwrapped angle inside the swept range nearest the zero of f). `None`
    /// when the zero lies just past an end of the range and only the band reaches into it.
    #[serde(rename = "singular_angle_deg", serialize_with = "crate::units::deg_opt")]
    pub singular_angle: Option<f64>,
    /// First angle of the band, radians.
    #[serde(rename = "from_deg", serialize_with = "deg")]
    pub from: f64,
    /// Last angle of the band, radians.
    #[serde(rename = "to_deg", serialize_with = "deg")]
    pub to: f64,
    /// f at θ* (at the band's end on the range boundary when θ* lies outside).
    pub rank_measure: f64,
}

impl SingularBand {
    /// Whether lock angle `a` (radians, unwrapped) lies in the band.
    pub fn contains(&self, a: f64) -> bool {
        a >= self.from - 1e-9 && a <= self.to + 1e-9
    }

    /// The band in words, degrees: "J6 = 90° (band 84°…96°)".
    pub fn describe(&self) -> String {
        let band = format!("{:.4}°…{:.4}°", self.from.to_degrees(), self.to.to_degrees());
        match self.singular_angle {
            Some(s) => format!("{:.4}° (band {band})", s.to_degrees()),
            None => format!("past the range end (band {band})"),
        }
    }
}

/// The sweep angle (its index) of the largest of `values` outside `closed`
/// ([`Singularities::closed`]: empty for none), the last of equal maxima; `None` without
/// angles.
pub fn peak_outside(closed: &[bool], values: &[f64]) -> Option<usize> {
    (0..values.len()).filter(|&j| !closed.get(j).copied().unwrap_or(false)).max_by(|&a, &b| values[a].total_cmp(&values[b]))
}

/// The structural singularities of one sweep (docs/DEFINITIONS.md §18).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Singularities {
    /// The bands, in sweep order.
    pub bands: Vec<SingularBand>,
    /// Per sweep angle: whether it lies in a band.
    pub marked: Vec<bool>,
    /// f at every sweep angle.
    pub rank_measure: Vec<f64>,
    /// The sweep's median f, what β and the zero test are relative to.
    pub reference: f64,
    /// r, the sweep's generic rank: the largest rank of the locked arm's Jacobian over the
    /// sweep angles and the configurations.
    pub generic_rank: usize,
    /// min(6, D_f) of the locked arm. When `generic_rank` is below it, the arm is singular at
    /// every configuration at *every* lock angle (the iiwa with J4 locked: spherical shoulder
    /// and wrist leave the wrist centre on a sphere), and every angle is marked.
    pub full_rank: usize,
}

impl Singularities {
    /// No scan (an invariant sweep: every angle leaves the same arm up to a rotation).
    pub fn none(angles: usize) -> Singularities {
        Singularities { marked: vec![false; angles], ..Default::default() }
    }

    /// Whether every lock angle leaves an arm singular at every configuration.
    pub fn everywhere(&self) -> bool {
        self.generic_rank < self.full_rank
    }

    /// Whether any sweep angle is marked.
    pub fn any(&self) -> bool {
        self.marked.iter().any(|&m| m)
    }

    /// What was found, in words (`None`: nothing).
    pub fn describe(&self) -> Option<String> {
        let bands: Vec<String> = self.bands.iter().map(|b| b.describe()).collect();
        if self.everywhere() {
            let mut t = format!(
                "every lock angle leaves an arm singular at every configuration (Jacobian rank {} < {})",
                self.generic_rank, self.full_rank
            );
            if !bands.is_empty() {
                t += &format!("; rank drops further at {}", bands.join(", "));
            }
            Some(t)
        } else if bands.is_empty() {
            None
        } else {
            Some(format!("structurally singular lock at {}", bands.join(", ")))
        }
    }

    /// Whether sweep angle `j` is marked.
    pub fn is_marked(&self, j: usize) -> bool {
        self.marked.get(j).copied().unwrap_or(false)
    }

    /// The sweep angles (`angles`, the sweep's) a lock angle or a peak is not chosen from
    /// (docs/DEFINITIONS.md §18): those in a band; where every lock angle leaves an arm
    /// singular at every configuration ([`Singularities::everywhere`]), those where the rank
    /// drops further (the bands). Empty when that would leave nothing to choose from.
    pub fn closed(&self, angles: &[f64]) -> Vec<bool> {
        let closed: Vec<bool> =
            if self.everywhere() { angles.iter().map(|&a| self.band_of(a).is_some()).collect() } else { self.marked.clone() };
        if closed.iter().all(|&c| c) {
            Vec::new()
        } else {
            closed
        }
    }

    /// The band holding sweep angle `a`, if any.
    pub fn band_of(&self, a: f64) -> Option<&SingularBand> {
        self.bands.iter().find(|b| b.contains(a))
    }

    /// The bands an angle of `[from, to]` (radians) lies in, in sweep order.
    pub fn touching(&self, from: f64, to: f64) -> impl Iterator<Item = &SingularBand> {
        self.bands.iter().filter(move |b| b.from <= to + 1e-9 && b.to >= from - 1e-9)
    }
}

/// max over the configurations of σ_r/σ_max, from their relative singular values (a NaN
/// counts as 0).
fn rank_of(values: &[Vec<f64>], r: usize) -> f64 {
    values.iter().map(|sv| sv.get(r - 1).copied().unwrap_or(0.0)).filter(|x| !x.is_nan()).fold(0.0, f64::max)
}

/// A singular value below this fraction of σ_max does not count towards a Jacobian's rank
/// (a structurally singular one leaves ~10⁻¹⁶ there).
const RANK_TOLERANCE: f64 = 1e-9;

/// Scans the sweep of `joint` of `model` at `angles` (radians, ascending, inside `range`, the
/// joint's swept range), the other moving joints over `ranges`. Rule (docs/DEFINITIONS.md §18):
/// r is the sweep's generic rank (the largest rank of the locked arm's Jacobian over the sweep
/// angles and configurations) and f(θ) = max over the configurations of σ_r/σ_max; with f_ref
/// the median of f over the sweep angles, every local minimum of f on the grid at most β·f_ref
/// is refined between its neighbours, and a refined minimum with f ≤ 10⁻⁶·f_ref is a
/// structural singular angle θ*. Its band is the interval around θ* on which f ≤ β·f_ref
/// (β = 0.25), clipped to the range. A minimum at a range end whose zero lies past the end, no
/// farther than the band reaches inside, bounds a band too (the Panda's elbow: straight at 0,
/// its range ends at −4°).
pub fn scan(model: &Model, ranges: &[JointRange], joint: JointNumber, angles: &[f64], range: JointRange) -> Result<Singularities> {
    let mut order: Vec<usize> = (0..angles.len()).collect();
    order.sort_by(|&a, &b| angles[a].total_cmp(&angles[b]));
    let sorted: Vec<f64> = order.iter().map(|&j| angles[j]).collect();
    let lo = sorted.first().map_or(range.min, |a| a.min(range.min));
    let hi = sorted.last().map_or(range.max, |a| a.max(range.max));
    let mut s = scan_sorted(model, ranges, joint, &sorted, JointRange::new(lo, hi))?;
    let (mut marked, mut rank_measure) = (vec![false; angles.len()], vec![0.0; angles.len()]);
    for (k, &j) in order.iter().enumerate() {
        marked[j] = s.marked[k] || s.everywhere();
        rank_measure[j] = s.rank_measure.get(k).copied().unwrap_or(0.0);
    }
    (s.marked, s.rank_measure) = (marked, rank_measure);
    Ok(s)
}

fn scan_sorted(model: &Model, ranges: &[JointRange], joint: JointNumber, angles: &[f64], range: JointRange) -> Result<Singularities> {
    let mut probe = RankProbe::new(model, ranges, joint)?;
    let values: Vec<Vec<Vec<f64>>> = angles.iter().map(|&a| probe.relative_singular_values(a)).collect();
    probe.rank = values.iter().flatten().map(|sv| sv.iter().filter(|&&s| s > RANK_TOLERANCE).count()).max().unwrap_or(0);
    let full_rank = (model.dof() - 1).min(6);
    if probe.rank == 0 {
        return Ok(Singularities { full_rank, ..Singularities::none(angles.len()) });
    }
    let r = probe.rank;
    let f: Vec<f64> = values.iter().map(|v| rank_of(v, r)).collect();
    let mut sorted = f.clone();
    sorted.sort_by(f64::total_cmp);
    let reference = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    let none = Singularities { rank_measure: f.clone(), reference, generic_rank: r, full_rank, ..Singularities::none(angles.len()) };
    if angles.len() < 2 || reference <= 0.0 {
        return Ok(none);
    }
    let level = BAND_FRACTION * reference;
    let n = angles.len();
    let mut bands: Vec<SingularBand> = Vec::new();
    for j in 0..n {
        let (prev, next) = (j.checked_sub(1), (j + 1 < n).then_some(j + 1));
        if prev.is_some_and(|p| f[p] < f[j]) || next.is_some_and(|q| f[q] < f[j]) || f[j] > level {
            continue;
        }
        let a = prev.map_or(range.min, |p| angles[p]);
        let b = next.map_or(range.max, |q| angles[q]);
        let (theta, f_min) = probe.minimum(a, b);
        if bands.iter().any(|b| b.contains(theta)) {
            continue;
        }
        let lo = grow(&probe, theta, range.min, angles, level);
        let hi = grow(&probe, theta, range.max, angles, level);
        let singular = f_min <= SINGULAR_RANK * reference;
        // At a range end, look past it for the zero, as far as the band reaches inside.
        let past_end = !singular && !range.is_one_turn() && {
            let outward = if (theta - range.max).abs() < 1e-9 {
                hi - lo
            } else if (theta - range.min).abs() < 1e-9 {
                lo - hi
            } else {
                0.0
            };
            outward != 0.0 && {
                let (x, y) = if outward > 0.0 { (theta, theta + outward) } else { (theta + outward, theta) };
                probe.minimum(x, y).1 <= SINGULAR_RANK * reference
            }
        };
        if singular || past_end {
            bands.push(SingularBand { singular_angle: singular.then_some(theta), from: lo, to: hi, rank_measure: f_min });
        }
    }
    // A one-turn range's two ends are one physical angle: a band at one end continues at the other.
    let wraps = range.is_one_turn();
    let marked =
        angles.iter().map(|&a| bands.iter().any(|b| b.contains(a) || (wraps && (b.contains(a + TAU) || b.contains(a - TAU))))).collect();
    Ok(Singularities { bands, marked, ..none })
}

/// The end of the band from θ* towards `limit`: the last angle with f ≤ `level`, by bisection
/// between the first sweep angle past the crossing and the one before it.
fn grow(probe: &RankProbe, theta: f64, limit: f64, angles: &[f64], level: f64) -> f64 {
    let dir = if limit > theta { 1.0 } else { -1.0 };
    let mut ahead: Vec<f64> = angles.iter().copied().filter(|&a| (a - theta) * dir > 1e-12).collect();
    ahead.sort_by(|x, y| ((x - theta) * dir).total_cmp(&((y - theta) * dir)));
    let mut inside = theta;
    for a in ahead.into_iter().chain(std::iter::once(limit)) {
        if probe.rank(a) > level {
            return probe.crossing(inside, a, level);
        }
        inside = a;
    }
    inside
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{load, preset, Joint};
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

    /// The peak skips marked angles, unless every angle is marked; on an arm singular at every
    /// lock angle, it skips the bands where the rank drops further.
    #[test]
    fn the_peak_lies_outside_the_bands() {
        let (angles, values) = ([0.0, 1.0, 2.0, 3.0], [1.0, 5.0, 2.0, 2.0]);
        let peak = |s: &Singularities, angles: &[f64], values: &[f64]| peak_outside(&s.closed(angles), values);
        let marked = |m: Vec<bool>| Singularities { marked: m, ..Default::default() };
        assert_eq!(peak(&marked(vec![false, true, false, false]), &angles, &values), Some(3), "the last of equal maxima");
        assert_eq!(peak(&marked(vec![false; 4]), &angles, &values), Some(1));
        assert_eq!(peak(&marked(vec![true; 4]), &angles, &values), Some(1));
        assert_eq!(peak(&marked(Vec::new()), &[], &[]), None);
        let band = SingularBand { singular_angle: Some(1.0), from: 0.5, to: 1.5, rank_measure: 0.0 };
        let everywhere = Singularities { bands: vec![band], marked: vec![true; 4], generic_rank: 5, full_rank: 6, ..Default::default() };
        assert_eq!(everywhere.closed(&angles), [false, true, false, false]);
        assert_eq!(peak(&everywhere, &angles, &values), Some(3));
    }

    fn scan_joint(m: &Model, j: usize, step_deg: f64, offset_deg: f64) -> (Vec<f64>, Singularities) {
        let r = m.joints[j - 1].limits;
        let angles: Vec<f64> =
            crate::sweep::sweep_angles(r, step_deg.to_radians()).into_iter().map(|a| (a + offset_deg.to_radians()).min(r.max)).collect();
        let s = scan(m, &m.physical_limits(), JointNumber(j), &angles, r).unwrap();
        (angles, s)
    }

    fn singular_degrees(s: &Singularities) -> Vec<f64> {
        s.bands.iter().filter_map(|b| b.singular_angle).map(|a| a.to_degrees()).collect()
    }

    #[test]
    fn ssrms_5m_j6_is_singular_at_plus_minus_90_even_off_the_grid() {
        let m = preset("ssrms-5m").unwrap();
        // On the grid, and with every angle 0.011° away from it (the exact-zero rule misses that).
        for offset in [0.0, 0.011] {
            let (angles, s) = scan_joint(&m, 6, 3.0, offset);
            let found = singular_degrees(&s);
            assert_eq!(found.len(), 2, "{offset}: {found:?}");
            assert!((found[0] + 90.0).abs() < 1e-4 && (found[1] - 90.0).abs() < 1e-4, "{found:?}");
            assert!(!s.everywhere());
            // The band holds the needles of Fig. 8 (±87°, ±93°) and their neighbours, not the generic angles.
            for (a, &m) in angles.iter().zip(&s.marked) {
                let d = a.to_degrees();
                assert_eq!(m, (d.abs() - 90.0).abs() < 6.1, "{d}° marked {m}");
            }
        }
    }

    #[test]
    fn iiwa_j6_is_singular_at_0_and_every_j4_lock_is_singular() {
        let m = load("../../examples/models/kuka-iiwa14.toml", None).unwrap();
        let (_, s6) = scan_joint(&m, 6, 3.0, 0.011);
        assert_eq!(singular_degrees(&s6).len(), 1);
        assert!(singular_degrees(&s6)[0].abs() < 1e-4, "{:?}", singular_degrees(&s6));
        // J4 locked anywhere: spherical shoulder (J1–J3) and wrist (J5–J7) keep the wrist centre
        // on a sphere about the shoulder, so the 6 × 6 Jacobian has rank 5 at every configuration.
        let (_, s4) = scan_joint(&m, 4, 3.0, 0.0);
        assert_eq!((s4.generic_rank, s4.full_rank), (5, 6));
        assert!(s4.everywhere() && s4.marked.iter().all(|&b| b));
        let j = crate::kinematics::jacobian(&m.locked_at(JointNumber(4), 0.7).unwrap(), &[0.3, -0.5, 1.1, 0.2, -0.9, 0.4]);
        let sv = j.singular_values();
        assert!(sv.min() < 1e-12 * sv.max(), "{sv}");
    }

    #[test]
    fn panda_elbow_straight_past_the_range_end_bounds_a_band() {
        let m = load("../../examples/models/franka-panda.toml", None).unwrap();
        let (angles, s) = scan_joint(&m, 4, 3.0, 0.0);
        assert_eq!(s.bands.len(), 1, "{:?}", s.bands);
        let b = &s.bands[0];
        assert!(b.singular_angle.is_none() && (b.to.to_degrees() + 4.0).abs() < 1e-9, "{b:?}");
        assert!(s.marked[angles.len() - 1] && !s.marked[0]);
    }

    /// J1 about z at the base; J2 about x, 1 m up; J3 is placed so that locking J2 at θ* makes
    /// its axis the z axis (collinear with J1): origin Rot_x(−θ*)·(0, 0, 1 m). J4 and the tool
    /// are generic. Locked at θ* (and at θ* ± 180°, where J3's axis is −z through the base),
    /// J1 and J3 give equal or opposite Jacobian columns at every configuration.
    fn collinear_at(theta: f64) -> Model {
        let joint = |n: usize, origin: Isometry3<f64>, axis: Vector3<f64>| Joint {
            name: format!("j{n}"),
            number: JointNumber(n),
            origin,
            axis: nalgebra::Unit::new_normalize(axis),
            limits: JointRange::from_degrees(-170.0, 170.0),
        };
        let rot_x = |a: f64| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a);
        let joints = vec![
            joint(1, Isometry3::identity(), Vector3::z()),
            joint(2, Isometry3::from_parts(Translation3::new(0.0, 0.0, 1.0), UnitQuaternion::identity()), Vector3::x()),
            joint(3, Isometry3::from_parts(Translation3::from(rot_x(-theta) * Vector3::z()), rot_x(-theta)), Vector3::z()),
            joint(4, Isometry3::from_parts(Translation3::new(0.4, 0.1, 0.3), rot_x(0.7)), Vector3::new(0.2, 1.0, 0.1)),
        ];
        Model::new("collinear", joints, Isometry3::translation(0.3, -0.2, 0.5)).unwrap()
    }

    #[test]
    fn a_constructed_arm_is_singular_at_its_closed_form_lock_angle() {
        for (theta, other) in [(40.0f64, -140.0), (-123.4, 56.6)] {
            let m = collinear_at(theta.to_radians());
            let (_, s) = scan_joint(&m, 2, 3.0, 0.0);
            let mut found = singular_degrees(&s);
            found.sort_by(f64::total_cmp);
            let mut expected = [theta, other];
            expected.sort_by(f64::total_cmp);
            assert_eq!(found.len(), 2, "{theta}: {found:?}");
            assert!(found.iter().zip(expected).all(|(f, e)| (f - e).abs() < 1e-4), "{theta}: {found:?}");
        }
    }

    #[test]
    fn a_generic_arm_has_no_structural_singularity() {
        // Seeded random offsets, axes and origin rotations: nothing lines up.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut u = || rng.gen::<f64>() - 0.5;
        let joints: Vec<Joint> = (1..=7)
            .map(|n| Joint {
                name: format!("j{n}"),
                number: JointNumber(n),
                origin: Isometry3::from_parts(
                    Translation3::new(u(), u(), u()),
                    UnitQuaternion::from_euler_angles(3.0 * u(), 3.0 * u(), 3.0 * u()),
                ),
                axis: nalgebra::Unit::new_normalize(Vector3::new(u(), u(), 1.0)),
                limits: JointRange::from_degrees(-180.0, 180.0),
            })
            .collect();
        let m = Model::new("generic", joints, Isometry3::translation(0.1, 0.2, 0.3)).unwrap();
        for j in 2..=6 {
            let (_, s) = scan_joint(&m, j, 3.0, 0.0);
            assert!(s.bands.is_empty() && !s.any() && !s.everywhere(), "J{j}: {:?}", s.bands);
            assert_eq!(s.generic_rank, 6);
        }
    }
}
