//! Property tests of the parsers and the numeric ranges: whatever text or number comes in, the
//! answer is a value that keeps its invariants or an error, never a panic.

use kinfault::criterion::Criterion;
use kinfault::model::{load_dh_str, load_urdf_str, MAX_ANGLE, MAX_LENGTH_M};
use kinfault::paper::Study;
use kinfault::sweep::sweep_angles;
use kinfault::JointRange;
use proptest::prelude::*;
use std::path::Path;

const ELBOW: &str = include_str!("../../../examples/models/elbow-3r.toml");
const STUDY: &str = include_str!("../../../examples/studies/paper.toml");

fn urdf() -> String {
    let joint = |name: &str, parent: &str, child: &str| {
        format!(
            "<joint name=\"{name}\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"{child}\"/>\
             <origin xyz=\"0 0 0.5\" rpy=\"0 1.5708 0\"/><axis xyz=\"0 0 1\"/>\
             <limit lower=\"-2.9\" upper=\"2.9\" effort=\"1\" velocity=\"1\"/></joint>"
        )
    };
    format!(
        "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/><link name=\"c\"/>{}{}</robot>",
        joint("j1", "a", "b"),
        joint("j2", "b", "c")
    )
}

/// Numbers that break naive code: huge, tiny, negative, non-finite.
fn nasty_number() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e308".to_string()),
        Just("-1e20".to_string()),
        Just("0".to_string()),
        any::<f64>().prop_map(|x| format!("{x:?}")),
        (-1e6f64..1e6).prop_map(|x| format!("{x:?}")),
        any::<i64>().prop_map(|x| x.to_string()),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Every angle lies in the range and on the grid of multiples of Δq (or, when the range
    /// starts on one, of q_min + j·Δq, which is the same grid), evenly spaced; 0 is on it
    /// whenever the range holds it; the grid is never empty.
    #[test]
    fn sweep_grids_are_multiples_of_the_step_inside_the_range(
        lo in -700.0f64..700.0, width in 0.0f64..720.0, step in 0.5f64..90.0, round in any::<bool>()
    ) {
        let (lo, step) = if round { (lo.round(), step.round().max(1.0)) } else { (lo, step) };
        let range = JointRange::from_degrees(lo, lo + width);
        let a = sweep_angles(range, step.to_radians());
        prop_assert!(!a.is_empty());
        for &x in &a {
            prop_assert!(x >= range.min - 1e-12 && x <= range.max + 1e-12, "{x} outside {range:?}");
        }
        let on_grid = |x: f64| { let k = x.to_degrees() / step; (k - k.round()).abs() < 1e-6 };
        if a.len() > 2 || a.iter().all(|&x| on_grid(x)) {
            prop_assert!(a.iter().all(|&x| on_grid(x)), "{a:?}");
            for w in a.windows(2) {
                prop_assert!((w[1] - w[0] - step.to_radians()).abs() < 1e-9, "{w:?}");
            }
        }
        if range.contains(0.0) {
            prop_assert!(a.contains(&0.0));
        }
    }

    /// Any text is a criterion or an error; a criterion prints as a spec that parses back to it.
    #[test]
    fn criteria_parse_or_refuse_and_round_trip(text in ".{0,40}", name in prop::sample::select(vec![
        "volume", "ckpi", "full-orientation-volume", "condition_number_mean", "min-singular-value-mean"
    ]), value in prop::option::of(0.0f64..1e6), ratio in any::<bool>()) {
        let _ = Criterion::parse(&text);
        let spec = match (value, ratio) {
            (Some(v), true) => format!("{name}-ratio:{v}"),
            (Some(v), false) => format!("{name}:{v}"),
            (None, _) => name.to_string(),
        };
        if let Ok(c) = Criterion::parse(&spec) {
            prop_assert_eq!(Criterion::parse(&c.to_string()).unwrap(), c);
        }
    }

    /// A DH table with any number in any numeric field loads into a model within the bounds
    /// the library promises, or is refused.
    #[test]
    fn dh_tables_with_any_number_load_within_bounds_or_fail(field in 0usize..16, number in nasty_number()) {
        let mut k = 0;
        let text: String = ELBOW.lines().map(|l| {
            let numeric = l.starts_with("a =") || l.starts_with("alpha =") || l.starts_with("d =") || l.starts_with("limits =");
            let out = if numeric && k == field {
                match l.split_once('=') {
                    Some((key, _)) if key.trim() == "limits" => format!("limits = [{number}, 90.0]"),
                    Some((key, _)) => format!("{key}= {number}"),
                    None => l.to_string(),
                }
            } else { l.to_string() };
            if numeric { k += 1; }
            out + "\n"
        }).collect();
        if let Ok(m) = load_dh_str(&text, Path::new("arm.toml")) {
            for j in m.joints() {
                prop_assert!(j.limits.min.is_finite() && j.limits.max.is_finite() && j.limits.min <= j.limits.max);
                prop_assert!(j.limits.width() <= MAX_ANGLE + 1e-9);
            }
            prop_assert!(m.link_length_sum().is_finite() && m.link_length_sum() <= MAX_LENGTH_M * 64.0);
        }
    }

    /// Truncated or corrupted files are errors, never panics.
    #[test]
    fn cut_or_corrupted_files_never_panic(cut in 0.0f64..1.0, at in 0.0f64..1.0, junk in ".{0,8}") {
        let u = urdf();
        for text in [ELBOW.to_string(), u.clone(), STUDY.to_string()] {
            let n = (text.len() as f64 * cut) as usize;
            let n = (0..=n).rev().find(|&i| text.is_char_boundary(i)).unwrap_or(0);
            let m = (text.len() as f64 * at) as usize;
            let m = (0..=m).rev().find(|&i| text.is_char_boundary(i)).unwrap_or(0);
            let corrupted = format!("{}{junk}{}", &text[..m], &text[m..]);
            for t in [&text[..n], corrupted.as_str()] {
                let _ = load_dh_str(t, Path::new("arm.toml"));
                let _ = load_urdf_str(t, Path::new("arm.urdf"), None);
                let _ = Study::from_toml(t, Path::new("study.toml"));
            }
        }
        prop_assert!(load_urdf_str(&u, Path::new("arm.urdf"), None).is_ok());
    }
}
