//! Forward kinematics, Jacobian and local indices against independent references.

mod common;
use kinfault::indices::{gram_singular_values, local_indices};
use kinfault::kinematics::{forward_kinematics, jacobian, Chain, Data, Pose};
use kinfault::model::{load_dh_str, load_urdf_str, preset};
use kinfault::nalgebra::{DMatrix, Isometry3, UnitQuaternion, Vector3};
use kinfault::JointNumber;
use kinfault::Model;
use rand::{Rng, SeedableRng};
use std::path::Path;

fn random_q(m: &Model, rng: &mut impl Rng) -> Vec<f64> {
    m.joints().iter().map(|j| rng.gen_range(j.limits.min..j.limits.max)).collect()
}

#[test]
fn planar_two_link_closed_form() {
    let text = "name='p'\nconvention='standard'\n[[joints]]\na=1.0\nalpha=0.0\nd=0.0\nlimits=[-180.0,180.0]\n[[joints]]\na=0.5\nalpha=0.0\nd=0.0\nlimits=[-180.0,180.0]\n";
    let m = load_dh_str(text, Path::new("p.toml")).unwrap();
    for (q1, q2) in [(0.3, -1.1), (2.0, 0.7), (-2.5, 3.0)] {
        let p = forward_kinematics(&m, &[q1, q2]).translation.vector;
        assert!((p.x - (q1.cos() + 0.5 * (q1 + q2).cos())).abs() < 1e-12);
        assert!((p.y - (q1.sin() + 0.5 * (q1 + q2).sin())).abs() < 1e-12);
        assert!(p.z.abs() < 1e-12);
    }
}

#[test]
fn ssrms_5m_stretched_pose() {
    let m = preset("ssrms-5m").unwrap();
    let p = forward_kinematics(&m, &[0.0; 7]).translation.vector;
    assert!((p - Vector3::new(10.6, -1.0, 0.0)).norm() < 1e-12);
    // Elbow at 90° about y: the forearm offsets (5, 0, 0), (0, 0, -0.5), tool (0.6, 0, 0)
    // turn into (0, 0, -5), (-0.5, 0, 0), (0, 0, -0.6), added to the elbow at (5, -0.5, 0.5).
    let q = [0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0];
    let p = forward_kinematics(&m, &q).translation.vector;
    assert!((p - Vector3::new(4.5, -1.0, -5.1)).norm() < 1e-12, "{p}");
}

fn finite_difference_check(m: &Model, q: &[f64]) {
    let j = jacobian(m, q);
    let h = 1e-6;
    for c in 0..m.dof() {
        let mut qp = q.to_vec();
        let mut qm = q.to_vec();
        qp[c] += h;
        qm[c] -= h;
        let (tp, tm) = (forward_kinematics(m, &qp), forward_kinematics(m, &qm));
        let dp = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
        // Angular velocity from the rotation difference: log(R+ R-ᵀ) / 2h.
        let dr = (tp.rotation * tm.rotation.inverse()).scaled_axis() / (2.0 * h);
        for r in 0..3 {
            assert!((j[(r, c)] - dp[r]).abs() < 1e-6 * (1.0 + dp.norm()), "linear row {r} col {c}: {} vs {}", j[(r, c)], dp[r]);
            assert!((j[(r + 3, c)] - dr[r]).abs() < 1e-6, "angular row {r} col {c}");
        }
    }
}

#[test]
fn jacobian_matches_finite_differences() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let modified = "name='m'\nconvention='modified'\n[[joints]]\na=0.0\nalpha=0.0\nd=0.3\nlimits=[-180.0,180.0]\n[[joints]]\na=0.1\nalpha=-90.0\nd=0.0\ntheta=-90.0\nlimits=[-180.0,180.0]\n[[joints]]\na=0.7\nalpha=0.0\nd=0.05\nlimits=[-180.0,180.0]\n[[joints]]\na=0.1\nalpha=-90.0\nd=0.6\nlimits=[-180.0,180.0]\n[[joints]]\na=0.0\nalpha=90.0\nd=0.0\nlimits=[-180.0,180.0]\n[[joints]]\na=0.0\nalpha=-90.0\nd=0.0\nlimits=[-180.0,180.0]\n[tool]\nxyz=[0.0,0.0,0.12]\nrpy=[10.0,20.0,30.0]\n";
    let models = vec![
        preset("ssrms").unwrap(),
        preset("ssrms-5m").unwrap(),
        load_dh_str(modified, Path::new("m.toml")).unwrap(),
        common::example("spherical-6r.toml"),
    ];
    for m in &models {
        for _ in 0..20 {
            let q = random_q(m, &mut rng);
            finite_difference_check(m, &q);
        }
    }
}

/// The same 3-joint arm as standard DH, modified DH and URDF.
#[test]
fn three_descriptions_of_one_arm_agree() {
    let std_dh = "name='a'\nconvention='standard'\n[[joints]]\na=0.0\nalpha=90.0\nd=0.4\nlimits=[-180.0,180.0]\n[[joints]]\na=1.0\nalpha=0.0\nd=0.0\nlimits=[-180.0,180.0]\n[[joints]]\na=0.8\nalpha=0.0\nd=0.0\nlimits=[-180.0,180.0]\n";
    // Craig: row i holds α_{i-1}, a_{i-1}; the last link's a goes into the tool.
    let mod_dh = "name='a'\nconvention='modified'\n[[joints]]\na=0.0\nalpha=0.0\nd=0.4\nlimits=[-180.0,180.0]\n[[joints]]\na=0.0\nalpha=90.0\nd=0.0\nlimits=[-180.0,180.0]\n[[joints]]\na=1.0\nalpha=0.0\nd=0.0\nlimits=[-180.0,180.0]\n[tool]\nxyz=[0.8,0.0,0.0]\n";
    let urdf = r#"<robot name="a">
      <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="tool"/>
      <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.4"/><axis xyz="0 0 1"/><limit lower="-3.14159265358979" upper="3.14159265358979" effort="1" velocity="1"/></joint>
      <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/><limit lower="-3.14159265358979" upper="3.14159265358979" effort="1" velocity="1"/></joint>
      <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="1.0 0 0"/><axis xyz="0 0 1"/><limit lower="-3.14159265358979" upper="3.14159265358979" effort="1" velocity="1"/></joint>
      <joint name="t" type="fixed"><parent link="l3"/><child link="tool"/><origin xyz="0.8 0 0"/></joint>
    </robot>"#;
    let a = load_dh_str(std_dh, Path::new("s.toml")).unwrap();
    let b = load_dh_str(mod_dh, Path::new("m.toml")).unwrap();
    let c = load_urdf_str(urdf, Path::new("a.urdf"), None).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for _ in 0..50 {
        let q = random_q(&a, &mut rng);
        let (pa, pb, pc) = (forward_kinematics(&a, &q), forward_kinematics(&b, &q), forward_kinematics(&c, &q));
        assert!((pa.translation.vector - pb.translation.vector).norm() < 1e-12);
        assert!((pa.translation.vector - pc.translation.vector).norm() < 1e-9);
        assert!(pa.rotation.angle_to(&pb.rotation) < 1e-9);
        assert!(pa.rotation.angle_to(&pc.rotation) < 1e-7);
        let (ia, ib, ic) = (local_indices(&jacobian(&a, &q)), local_indices(&jacobian(&b, &q)), local_indices(&jacobian(&c, &q)));
        for k in 0..3 {
            assert!((ia.singular_values[k] - ib.singular_values[k]).abs() < 1e-9);
            assert!((ia.singular_values[k] - ic.singular_values[k]).abs() < 1e-7);
        }
    }
}

#[test]
fn singular_values_invariant_under_base_rotation_and_w_is_sqrt_det() {
    let m = preset("ssrms-5m").unwrap();
    let rot = Isometry3::from_parts(Default::default(), UnitQuaternion::from_euler_angles(0.3, -1.2, 2.0));
    let mut joints = m.joints().to_vec();
    joints[0].origin = rot * joints[0].origin;
    let rotated = kinfault::Model::new(m.name(), joints, *m.tool()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for _ in 0..50 {
        let q = random_q(&m, &mut rng);
        let j = jacobian(&m, &q);
        let (a, b) = (local_indices(&j), local_indices(&jacobian(&rotated, &q)));
        for (x, y) in a.singular_values.iter().zip(&b.singular_values) {
            assert!((x - y).abs() < 1e-9 * (1.0 + x));
        }
        let det = (&j * j.transpose()).determinant();
        assert!((a.manipulability - det.sqrt()).abs() < 1e-8 * a.manipulability.max(1.0));
        assert!((a.dexterity - 1.0 / a.condition_number.unwrap()).abs() < 1e-12);
    }
}

#[test]
fn locking_removes_the_column() {
    let m = preset("ssrms").unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for c in 1..=7 {
        let q = random_q(&m, &mut rng);
        let locked = m.locked_at(JointNumber(c), q[c - 1]).unwrap();
        let q_rest: Vec<f64> = q.iter().enumerate().filter(|(i, _)| *i != c - 1).map(|(_, v)| *v).collect();
        let full = jacobian(&m, &q);
        let cols: Vec<usize> = (0..7).filter(|&i| i != c - 1).collect();
        let expected = DMatrix::from_fn(6, 6, |r, k| full[(r, cols[k])]);
        assert!((jacobian(&locked, &q_rest) - expected).norm() < 1e-9);
        let a = forward_kinematics(&m, &q);
        let b = forward_kinematics(&locked, &q_rest);
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-9);
    }
}

#[test]
fn gram_route_matches_svd() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    for m in [
        preset("ssrms-5m").unwrap(),
        preset("ssrms-5m").unwrap().locked_at(JointNumber(3), 0.4).unwrap(),
        preset("ssrms").unwrap().locked_at(JointNumber(2), 1.0).unwrap().locked_at(JointNumber(6), -0.5).unwrap(),
    ] {
        let chain = Chain::new(&m);
        let mut data = Data::new(&chain);
        for _ in 0..500 {
            let q = random_q(&m, &mut rng);
            chain.jacobian_from(&Pose::IDENTITY, &q, &mut data);
            let mut sv = [0.0; 6];
            let n = gram_singular_values(&data.jac, 1.0, &mut sv);
            let reference = local_indices(&jacobian(&m, &q));
            assert_eq!(n, reference.singular_values.len());
            let k = reference.condition_number.unwrap();
            for (a, b) in sv[..n].iter().zip(&reference.singular_values) {
                // Relative accuracy of the Gram route degrades like ε·k².
                assert!((a - b).abs() <= 1e-12 * reference.singular_values[0] + 1e-14 * k * k * b, "{a} vs {b} (k = {k})");
            }
        }
    }
}

/// A DH table handed over as JSON in radians (the Python package's `Model.from_dh`) is the
/// same model as the TOML file in degrees; its errors name radians.
#[test]
fn a_dh_table_in_radians_is_the_toml_table_in_degrees() {
    use kinfault::model::load_dh_json;
    use kinfault::units::AngleUnit;
    let toml = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/models/elbow-3r.toml")).unwrap();
    let from_toml = load_dh_str(&toml, Path::new("elbow-3r.toml")).unwrap();
    let r = |d: f64| d.to_radians();
    let json = format!(
        r#"{{"name": "elbow-3r", "convention": "standard", "tool": {{"xyz": [0, 0, 0], "rpy": [0, 0, 0]}}, "joints": [
            {{"name": "base", "a": 0.0, "alpha": {}, "d": 0.0, "limits": [{}, {}]}},
            {{"name": "shoulder", "a": 1.0, "alpha": 0.0, "d": 0.0, "limits": [{}, {}]}},
            {{"name": "elbow", "a": 0.6, "alpha": 0.0, "d": 0.0, "limits": [{}, {}]}}]}}"#,
        r(90.0),
        r(-180.0),
        r(180.0),
        r(-180.0),
        r(180.0),
        r(-180.0),
        r(180.0)
    );
    let from_json = load_dh_json(&json, "rows", AngleUnit::Radians).unwrap();
    assert_eq!(format!("{from_json:?}"), format!("{from_toml:?}"));
    let bad = json.replacen(&format!("[{}, {}]", r(-180.0), r(180.0)), "[1.0]", 1);
    let e = load_dh_json(&bad, "rows", AngleUnit::Radians).unwrap_err().to_string();
    assert!(e.contains("rows: joints[1]: limits = [1.0]: expected [min, max] in radians"), "{e}");
    let e = load_dh_json("{\"name\": 1}", "rows", AngleUnit::Radians).unwrap_err().to_string();
    assert!(e.starts_with("rows: invalid type"), "{e}");
}
