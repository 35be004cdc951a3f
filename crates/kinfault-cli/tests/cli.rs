//! The CLI contract: outputs other tools read, and every bad input ends with exit code 2 and
//! a one-line error that names the file, field or value.

use std::io::Write;
use std::process::{Command, Output, Stdio};

fn kinfault(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kinfault")).args(args).output().unwrap()
}

fn tmp(name: &str, text: &str) -> String {
    let dir = std::env::temp_dir().join(format!("kinfault-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().to_string()
}

fn fails_with(args: &[&str], needles: &[&str]) {
    let out = kinfault(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.trim().lines().count(), 1, "{args:?}: one line expected: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in {err}");
    }
}

const ARM: &str = "name = \"t\"\nconvention = \"standard\"\n[[joints]]\na = 1.0\nalpha = 0.0\nd = 0.0\nlimits = [-90.0, 90.0]\n";

#[test]
fn bad_inputs_exit_2_with_a_named_error() {
    fails_with(&["model", "show", "--model", "/nonexistent/arm.toml"], &["/nonexistent/arm.toml"]);
    fails_with(&["model", "show", "--model", "canadarm9"], &["canadarm9", "ssrms, ssrms-5m"]);
    fails_with(&["model", "show", "--model", &tmp("bad.toml", "name = \"x\"\nconvention = \n")], &["bad.toml", "line 2"]);
    fails_with(&["model", "show", "--model", &tmp("conv.toml", &ARM.replace("standard", "sideways"))], &["convention", "sideways"]);
    fails_with(
        &["model", "show", "--model", &tmp("minmax.toml", &ARM.replace("[-90.0, 90.0]", "[90.0, -90.0]"))],
        &["limits", "min > max"],
    );
    fails_with(&["model", "show", "--model", &tmp("nan.toml", &ARM.replace("a = 1.0", "a = nan"))], &["nan.toml", "finite"]);
    fails_with(&["indices", "--q", "10,20"], &["--q", "2", "7 moving joints"]);
    fails_with(&["indices", "--lock", "9=10", "--q", "1,2,3,4,5,6"], &["joint", "9", "1 to 7"]);
    let urdf_zero = "<robot name=\"z\"><link name=\"a\"/><link name=\"b\"/><joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 0\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint></robot>";
    fails_with(&["model", "show", "--model", &tmp("zero.urdf", urdf_zero)], &["zero.urdf", "axis", "zero"]);
    let branching = "<robot name=\"y\"><link name=\"a\"/><link name=\"b\"/><link name=\"c\"/>\
        <joint name=\"j1\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>\
        <joint name=\"j2\" type=\"revolute\"><parent link=\"a\"/><child link=\"c\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint></robot>";
    let y = tmp("branch.urdf", branching);
    fails_with(&["model", "show", "--model", &y], &["--tip", "b", "c"]);
    fails_with(&["model", "show", "--model", &y, "--tip", "nolink"], &["nolink", "not a link"]);
    let ok = kinfault(&["model", "show", "--model", &y, "--tip", "c", "--json"]);
    assert_eq!(ok.status.code(), Some(0));
    fails_with(&["limits", "--criterion", "speed:3", "--mode", "release", "--samples", "1000"], &["speed"]);
    fails_with(&["limits", "--criterion", "volume:1500", "--mode", "hold", "--samples", "1000"], &["hold"]);
    fails_with(&["workspace", "--limits", "2=10:-10", "--samples", "1000"], &["min > max"]);
    fails_with(&["cope", "--scenario", "/nonexistent/s.toml"], &["/nonexistent/s.toml"]);
    // No moving joint left: a clear error, not a panic.
    let all: Vec<String> = (1..=7).flat_map(|j| ["--lock".to_string(), format!("{j}=0")]).collect();
    let mut args = vec!["workspace", "--samples", "1000"];
    args.extend(all.iter().map(String::as_str));
    fails_with(&args, &["--lock 7=0", "last moving joint"]);
    // Settings the library validates are named by the flag that set them.
    fails_with(&["workspace", "--samples", "10"], &["--samples", "10", "at least 100"]);
    fails_with(&["sweep", "--joint", "4", "--step", "0", "--samples", "1000"], &["--step", "0"]);
    fails_with(
        &["limits", "--criterion", "volume:1500", "--mode", "release", "--max-iterations", "0", "--samples", "1000"],
        &["--max-iterations"],
    );
    fails_with(&["workspace", "--tau-partial", "0.99", "--samples", "1000"], &["--tau-partial/--tau-full", "0.99"]);
}

#[test]
fn indices_json_has_exactly_the_contract_fields() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_kinfault"))
        .args(["indices", "--json"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(b"0 0 0 0 0 0 0\n10,20,30,40,50,60,70\n").unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2);
    for line in lines {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
        keys.sort();
        assert_eq!(
            keys,
            [
                "condition_number",
                "dexterity",
                "manipulability",
                "min_singular_value",
                "position_m",
                "rotation",
                "rpy_deg",
                "singular_values"
            ]
        );
    }
    // The stretched pose is singular: condition number null, dexterity 0.
    let first: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    assert!(first["condition_number"].is_null());
    assert_eq!(first["dexterity"], 0.0);
}

#[test]
fn workspace_and_sweep_json_shapes() {
    let out = kinfault(&["workspace", "--samples", "4000", "--json"]);
    assert!(out.status.success());
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((doc["schema_version"].as_u64(), doc["command"].as_str(), doc["seed"].as_u64()), (Some(2), Some("workspace"), Some(1)));
    let v = &doc["result"];
    for k in [
        "samples",
        "reachable_volume_m3",
        "partial_orientation_volume_m3",
        "full_orientation_volume_m3",
        "min_singular_value_mean",
        "min_singular_value_std",
        "condition_number_mean",
        "condition_number_std",
        "convergence",
    ] {
        assert!(v.get(k).is_some(), "workspace --json lacks {k}");
    }
    let out = kinfault(&["sweep", "--joint", "4", "--step", "60", "--samples", "3000", "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let sweep = &v["result"]["sweep"];
    assert_eq!(sweep["angles_deg"].as_array().unwrap().len(), 6);
    assert_eq!(sweep["angles_deg"][0], -180.0);
    assert!(sweep["results"][0].get("full_orientation_volume_m3").is_some());
    let ci: f64 = v["result"]["ckpi"]["ci"].as_array().unwrap().iter().map(|c| c.as_f64().unwrap()).sum();
    assert!((ci - 1.0).abs() < 1e-9);
    assert_eq!(v["result"]["ckpi"]["weights"].as_array().unwrap().len(), 6);
}

#[test]
fn planning_commands_refuse_bad_requests() {
    fails_with(
        &["threshold", "--require", "volume:1e9", "--samples", "500", "--step", "60"],
        &["no locked-failure condition", "volume:1000000000"],
    );
    fails_with(&["threshold", "--require", "ckpi:0.006", "--samples", "500"], &["--require", "single-aspect"]);
    fails_with(&["tolerance", "--criterion", "volume:1500", "--mode", "release", "--depth", "3", "--samples", "500"], &["--depth", "3"]);
    fails_with(&["tolerance", "--criterion", "volume", "--mode", "release", "--samples", "500"], &["--criterion", "threshold"]);
}

#[test]
fn tolerance_writes_its_files() {
    let dir = std::env::temp_dir().join(format!("kinfault-tolerance-{}", std::process::id()));
    let out = kinfault(&[
        "tolerance",
        "--criterion",
        "volume:1500",
        "--mode",
        "release",
        "--depth",
        "2",
        "--samples",
        "2000",
        "--step",
        "30",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["result"]["depth"], 2);
    assert_eq!(v["result"]["schema_version"], 2);
    let html = std::fs::read_to_string(dir.join("tolerance.html")).unwrap();
    assert_eq!(html.matches("<table class=\"map\">").count(), 2 * (1 + 4), "a single-failure table and four heatmaps per run");
    let csv = std::fs::read_to_string(dir.join("tolerance.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * (14 + 14 * 12));
    assert!(dir.join("tolerance.json").exists());
    std::fs::remove_dir_all(&dir).ok();
}
