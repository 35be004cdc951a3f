//! The CLI contract: outputs other tools read, and every bad input ends with exit code 2 and
//! a one-line error that names the file, field or value.

use std::io::Write;
use std::process::{Command, Output, Stdio};

fn kinfault(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kinfault")).args(args).output().unwrap()
}

/// `text` in a file of this run's scratch folder, under Cargo's target directory (which
/// `cargo clean` empties), not in the system's temporary folder, where every run left one.
fn tmp(name: &str, text: &str) -> String {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("kinfault-cli-{}", std::process::id()));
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
        &["sweep", "--joint", "4", "--fluctuation", "variance", "--samples", "1000"],
        &["--fluctuation", "variance", "spread or cv"],
    );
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
                "schema_version",
                "singular_values"
            ]
        );
    }
    // The stretched pose is singular: condition number null, dexterity 0.
    let first: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    assert!(first["condition_number"].is_null());
    assert_eq!(first["dexterity"], 0.0);
}

/// `cope` prints each verdict with its noise (± 2 standard errors, as the JSON has them) and
/// says when it lies within noise of the threshold; wrapping limits as `paper` prints them.
#[test]
fn cope_prints_each_verdict_with_its_noise() {
    let scenario = format!("{}/../../examples/scenarios/paper.toml", env!("CARGO_MANIFEST_DIR"));
    let args = ["cope", "--scenario", &scenario, "--samples", "4000", "--orientation-estimator", "closing"];
    let out = kinfault(&args);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let doc: serde_json::Value = serde_json::from_slice(&kinfault(&[&args[..], &["--json"]].concat()).stdout).unwrap();
    let events = doc["result"]["events"].as_array().unwrap();
    assert_eq!(events.len(), 2);
    let lines: Vec<&str> = text.lines().filter(|l| l.contains(" vs threshold ")).collect();
    assert_eq!(lines.len(), 2, "{text}");
    for (line, e) in lines.iter().zip(events) {
        let o = e;
        let two_se = 2.0 * o["standard_error"].as_f64().unwrap();
        let shown: f64 = line.split(" ± ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
        assert!((shown / two_se - 1.0).abs() < 1e-4, "{line}: 2 s.e. {two_se}");
        assert_eq!(line.ends_with("(within noise of the threshold)"), o["within_noise"].as_bool().unwrap(), "{line}");
    }
    assert!(text.contains("J3 all but (") && text.contains("J1 full, J2 ±"), "{text}");
}

/// `freeswing` gives the lock angle's value ± 2 standard errors, and with a threshold at that
/// value says its verdict is within noise (text and JSON `within_noise`).
#[test]
fn freeswing_says_when_its_verdict_is_within_noise() {
    let run = |threshold: &str| {
        let line = format!("freeswing --joint 6 --stop 30 --criterion ckpi:{threshold} --samples 4000 --orientation-estimator closing");
        let args: Vec<&str> = line.split_whitespace().collect();
        let doc: serde_json::Value = serde_json::from_slice(&kinfault(&[&args[..], &["--json"]].concat()).stdout).unwrap();
        (String::from_utf8(kinfault(&args).stdout).unwrap(), doc["result"].clone())
    };
    let (text, r) = run("0.006");
    let (value, se) = (r["value"].as_f64().unwrap(), r["standard_error"].as_f64().unwrap());
    let shown: f64 = text.split(" ± ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!((shown / (2.0 * se) - 1.0).abs() < 1e-4 && text.contains(" (2 s.e.)"), "{text}");
    assert_eq!((r["pass"].as_bool(), r["within_noise"].as_bool()), (Some(true), Some(false)), "{r}");
    assert!(text.contains("threshold 0.006: pass\n"), "{text}");
    let (text, r) = run(&format!("{value}"));
    assert_eq!(r["within_noise"].as_bool(), Some(true), "{r}");
    assert!(text.contains(": pass (within noise of the threshold)"), "{text}");
    // Tied angles come as runs: the base roll ties at every angle of its turn.
    let out = kinfault(&["freeswing", "--joint", "1", "--stop", "37", "--criterion", "volume", "--samples", "2000"]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("difference from the best): -180°…179°\n"), "{text}");
}

/// `workspace --orientation-ik` says what IK decided, in the table and in `--json`; IK is the
/// command's default, and with `--orientation-estimator closing` the field is null.
#[test]
fn workspace_orientation_ik_reports_its_solves() {
    let model = format!("{}/../../examples/models/spherical-6r.toml", env!("CARGO_MANIFEST_DIR"));
    let args = ["workspace", "--model", &model, "--samples", "20000"];
    let out = kinfault(&[&args[..], &["--orientation-ik"]].concat());
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("W_OP's and W_OF's boundaries decided by IK:") && text.contains("the closing alone"), "{text}");
    // Below the default N the bias bounds are scaled, (200,000 / 20,000)^(1/3) = 2.154435.
    assert!(text.contains("longer runs, 2.154435 times the default N's at this N"), "{text}");
    let doc: serde_json::Value = serde_json::from_slice(&kinfault(&[&args[..], &["--orientation-ik", "--json"]].concat()).stdout).unwrap();
    let c = &doc["result"]["orientation_completion"];
    for k in [
        "cells",
        "cells_full",
        "partial_cells",
        "partial_cells_in",
        "pairs",
        "reached",
        "solves",
        "seconds",
        "closing_m3",
        "closing_partial_m3",
        "resolution_cells",
        "resolution_missed",
        "resolution_solves",
        "resolution_seconds",
    ] {
        assert!(c[k].is_number(), "orientation_completion lacks {k}: {c}");
    }
    assert!(
        c["cells"].as_u64().unwrap() > 0
            && c["closing_m3"].as_f64().unwrap() >= doc["result"]["full_orientation_volume_m3"].as_f64().unwrap() * 0.5
    );
    let by_default: serde_json::Value = serde_json::from_slice(&kinfault(&[&args[..], &["--json"]].concat()).stdout).unwrap();
    assert_eq!(without_seconds(&by_default["result"]), without_seconds(&doc["result"]));
    let closing = kinfault(&[&args[..], &["--orientation-estimator", "closing", "--json"]].concat());
    let plain: serde_json::Value = serde_json::from_slice(&closing.stdout).unwrap();
    assert!(plain["result"]["orientation_completion"].is_null());
    assert_eq!(plain["result"]["full_orientation_volume_m3"], c["closing_m3"], "the closing alone is the figure IK started from");
    let both = kinfault(&[&args[..], &["--orientation-estimator", "closing", "--orientation-ik"]].concat());
    assert_eq!(both.status.code(), Some(2), "the two flags conflict");
    // Every command decides by IK unless told otherwise: a sweep decides every angle's arm,
    // and says which estimate its W_OF is.
    let sweep = ["sweep", "--joint", "4", "--step", "90", "--samples", "3000"];
    let sw: serde_json::Value = serde_json::from_slice(&kinfault(&[&sweep[..], &["--json"]].concat()).stdout).unwrap();
    assert!(sw["result"]["sweep"]["results"][0]["orientation_completion"].is_object(), "{sw}");
    assert_eq!(sw["orientation_estimator"], "ik");
    let closing_line = "W_OF estimated from the forward samples (the closing)";
    let out = kinfault(&sweep);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(out.status.success() && text.contains("W_OF: the boundary decided by IK at 4 angles"), "{text}");
    assert!(!text.contains(closing_line), "{text}");
    for closing in [
        &sweep[..],
        &["limits", "--criterion", "ckpi:0.006", "--mode", "release", "--step", "90", "--samples", "3000"],
        &["freeswing", "--joint", "6", "--stop", "30", "--step", "90", "--samples", "3000"],
    ] {
        let out = kinfault(&[closing, &["--orientation-estimator", "closing", "--json"]].concat());
        let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(doc["orientation_estimator"], "closing", "{closing:?}");
        let text = String::from_utf8(kinfault(&[closing, &["--orientation-estimator", "closing"]].concat()).stdout).unwrap();
        assert!(text.contains(closing_line), "{closing:?}: {text}");
    }
    let volume = kinfault(&["freeswing", "--joint", "6", "--stop", "30", "--step", "90", "--samples", "3000", "--criterion", "volume"]);
    assert!(!String::from_utf8(volume.stdout).unwrap().contains(closing_line), "W_P alone: no W_OF to name");
}

/// A JSON value without its wall times (the fields named `…seconds`), which two runs of one
/// analysis may differ in.
fn without_seconds(v: &serde_json::Value) -> serde_json::Value {
    match v {
        serde_json::Value::Object(m) => {
            m.iter().filter(|(k, _)| !k.ends_with("seconds")).map(|(k, x)| (k.clone(), without_seconds(x))).collect()
        }
        serde_json::Value::Array(a) => a.iter().map(without_seconds).collect(),
        x => x.clone(),
    }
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
    // A malformed requirement is the flag's error, not `--criterion`'s.
    for spec in ["volume:abc", "bogus:1", "volume:-1"] {
        let args = ["threshold", "--require", spec, "--samples", "500"];
        fails_with(&args, &["--require", spec]);
        assert!(!String::from_utf8_lossy(&kinfault(&args).stderr).contains("--criterion"));
    }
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

fn urdf_chain(joints: &str, links: &[&str]) -> String {
    let links: String = links.iter().map(|l| format!("<link name=\"{l}\"/>")).collect();
    format!("<robot name=\"r\">{links}{joints}</robot>")
}

fn revolute(name: &str, parent: &str, child: &str, limit: &str) -> String {
    format!("<joint name=\"{name}\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"{child}\"/><axis xyz=\"0 0 1\"/><origin xyz=\"1 0 0\"/>{limit}</joint>")
}

/// Every class of hostile input the issue lists: exit 2, one line, naming what is wrong;
/// never a panic, an abort, a hang or a number for a question that has none.
#[test]
fn hostile_inputs_get_a_clear_error() {
    let limit = "<limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/>";
    let one_joint = tmp("one.toml", ARM);
    let many: String = (0..121).map(|_| "[[joints]]\na = 1.0\nalpha = 0.0\nd = 0.0\nlimits = [-90.0, 90.0]\n").collect();
    let many = tmp("many.toml", &format!("name = \"m\"\nconvention = \"standard\"\n{many}"));
    let huge_range = tmp("range.toml", &ARM.replace("[-90.0, 90.0]", "[-1e20, 1e20]"));
    let long = tmp("long.toml", &ARM.replace("a = 1.0", "a = 1e308"));
    let three = tmp("three.toml", &ARM.replace("[-90.0, 90.0]", "[-90.0, 0.0, 90.0]"));
    let no_limit = tmp("nolimit.urdf", &urdf_chain(&revolute("j", "a", "b", ""), &["a", "b"]));
    let cycle = tmp(
        "cycle.urdf",
        &urdf_chain(
            &format!("{}{}{}", revolute("j0", "a", "d", limit), revolute("j1", "b", "c", limit), revolute("j2", "c", "b", limit)),
            &["a", "b", "c", "d"],
        ),
    );
    let rootless =
        tmp("rootless.urdf", &urdf_chain(&format!("{}{}", revolute("j0", "a", "b", limit), revolute("j1", "b", "a", limit)), &["a", "b"]));
    let full = urdf_chain(&revolute("j", "a", "b", limit), &["a", "b"]);
    let truncated = tmp("cut.urdf", &full[..full.len() / 2]);
    let head = "criterion = \"volume:1500\"\nmode = \"release\"\n";
    let scenario = |name: &str, body: &str| tmp(name, &format!("{head}{body}"));
    let (s720, tie, nan) = (
        scenario("s720.toml", "step = 720.0\n"),
        scenario("tie.toml", "step = 3.0\ntie_tolerance = -1.0\n"),
        scenario("scenario-nan.toml", "step = nan\n"),
    );
    let study_j9 = tmp("j9.toml", "[analysis]\njoint = 9\n");
    let study_typo = tmp("typo.toml", "sample = 1000\n");
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (vec!["paper", "--quick", "--study", &study_j9], vec!["j9.toml", "analysis", "9"]),
        (vec!["paper", "--quick", "--study", &study_typo], vec!["typo.toml", "sample"]),
        (vec!["paper", "--quick", "--study", "/nonexistent/study.toml"], vec!["/nonexistent/study.toml"]),
        (vec!["sweep", "--model", &one_joint, "--joint", "1", "--samples", "1000"], vec!["last moving joint"]),
        (vec!["workspace", "--samples", "1000000000"], vec!["--samples", "GB of memory"]),
        (vec!["workspace", "--samples", "2305843009213693952"], vec!["--samples", "use fewer samples"]),
        (vec!["workspace", "--samples", "300000", "--max-memory", "0.1"], vec!["the memory allowed"]),
        (vec!["sweep", "--joint", "4", "--step", "1e-9", "--samples", "1000"], vec!["--step", "0.01"]),
        (vec!["limits", "--criterion", "volume:1500", "--mode", "release", "--step", "1e-9", "--samples", "1000"], vec!["--step"]),
        (vec!["paper", "--quick", "--ckpi-step", "1e-9"], vec!["--ckpi-step"]),
        (vec!["model", "show", "--model", &many], vec!["at most 64 joints"]),
        (vec!["model", "show", "--model", &huge_range], vec!["range.toml", "limits", "720"]),
        (vec!["model", "show", "--model", &long], vec!["long.toml", "at most 10000 m"]),
        (vec!["model", "show", "--model", &three], vec!["three.toml", "limits", "[min, max]"]),
        (vec!["model", "show", "--model", &no_limit], vec!["nolimit.urdf", "<limit"]),
        (vec!["model", "show", "--model", &cycle, "--tip", "c"], vec!["cycle"]),
        (vec!["model", "show", "--model", &rootless], vec!["rootless.urdf", "root link", "none (the joints form a cycle)"]),
        (vec!["model", "show", "--model", &truncated], vec!["cut.urdf", "truncated"]),
        (vec!["cope", "--scenario", &s720, "--samples", "1000"], vec!["s720.toml", "step"]),
        (vec!["cope", "--scenario", &tie, "--samples", "1000"], vec!["tie.toml", "tie_tolerance"]),
        (vec!["cope", "--scenario", &nan, "--samples", "1000"], vec!["nan.toml", "step"]),
        (vec!["limits", "--criterion", "volume:-1", "--mode", "release", "--samples", "1000"], vec!["volume:-1", "non-negative"]),
        (vec!["paper", "--quick", "--out", ""], vec!["--out", "folder name"]),
        (vec!["paper", "--quick", "--out", "."], vec!["--out", "`.`"]),
    ];
    for (args, needles) in cases {
        fails_with(&args, &needles);
    }
}

/// A planar arm answers W_P = 0 and says why, instead of a positive noise volume.
#[test]
fn a_planar_arm_is_reported_degenerate() {
    let rows: String = (0..7).map(|_| "[[joints]]\na = 1.0\nalpha = 0.0\nd = 0.0\nlimits = [-170.0, 170.0]\n").collect();
    let planar = tmp("planar7.toml", &format!("name = \"p\"\nconvention = \"standard\"\n{rows}"));
    let out = kinfault(&["workspace", "--model", &planar, "--samples", "5000", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["result"]["reachable_volume_m3"], 0.0);
    assert!(v["result"]["degenerate"].as_str().is_some_and(|d| d.contains("surface")));
}

/// `--version` names the git revision; completions and the man page are generated.
#[test]
fn version_completions_and_man_page() {
    let out = kinfault(&["--version"]);
    let v = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && v.starts_with("kinfault 0.") && v.contains('('), "{v}");
    let out = kinfault(&["completions", "bash"]);
    assert!(out.status.success() && String::from_utf8_lossy(&out.stdout).contains("_kinfault"));
    let out = kinfault(&["man"]);
    assert!(out.status.success() && String::from_utf8_lossy(&out.stdout).contains(".TH kinfault"));
}

/// A full disk behind stdout (`> /dev/full`) is an error that says so, never a panic.
#[test]
fn a_full_disk_behind_stdout_is_a_clear_error() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else { return };
    for args in [&["model", "show"][..], &["fk", "--q", "0,0,0,0,0,0,0", "--json"], &["completions", "bash"]] {
        let out = Command::new(env!("CARGO_BIN_EXE_kinfault")).args(args).stdout(full.try_clone().unwrap()).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("stdout: cannot write: the disk is full"), "{args:?}: {err}");
    }
}

/// Notes go to stderr unless `--quiet` (a global flag, before or after the subcommand); a run
/// estimated at more than 3 minutes says so before it starts; a stderr that is not a terminal
/// never gets progress.
#[test]
fn quiet_silences_notes_and_a_long_run_is_announced() {
    let invariant = ["sweep", "--joint", "1", "--step", "60", "--samples", "3000"];
    let out = kinfault(&invariant);
    assert!(out.status.success());
    assert_eq!(
        String::from_utf8_lossy(&out.stderr).trim(),
        "note: J1 is invariant (the first moving joint only turns the workspace): evaluated once for all 6 angles"
    );
    for quiet in [&["--quiet"][..], &["-q"][..]] {
        let out = kinfault(&[quiet, &invariant[..]].concat());
        assert!(out.status.success() && out.stderr.is_empty(), "{}", String::from_utf8_lossy(&out.stderr));
        let out = kinfault(&[&invariant[..], quiet].concat());
        assert!(out.status.success() && out.stderr.is_empty(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    // 7,200 lock angles × 10⁶ samples: the note, then (on a pipe) nothing while it runs.
    let long = ["sweep", "--joint", "4", "--step", "0.05", "--samples", "1000000", "--orientation-estimator", "closing"];
    for (extra, expect_note) in [(&[][..], true), (&["--json"][..], false), (&["--quiet"][..], false)] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_kinfault"))
            .args(long)
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(2500));
        child.kill().unwrap();
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        if expect_note {
            assert!(err.starts_with("note: this run will take about ") && err.contains(" min ("), "{err}");
            assert_eq!(err.lines().count(), 1, "only the note: {err}");
        } else {
            assert_eq!(err, "", "{extra:?}");
        }
    }
}

/// `fk` output pasted into `ik --pose` reaches the same pose; bad `ik` input exits 2.
#[test]
fn ik_round_trips_fk_and_refuses_bad_input() {
    let spherical = format!("{}/../../examples/models/spherical-6r.toml", env!("CARGO_MANIFEST_DIR"));
    // A URDF of the Franka Panda's kinematics (origins, axes and limits of its description).
    let joints = [
        ("0 0 0.333", "0 0 0", "-2.8973 2.8973"),
        ("0 0 0", "-1.5708 0 0", "-1.7628 1.7628"),
        ("0 -0.316 0", "1.5708 0 0", "-2.8973 2.8973"),
        ("0.0825 0 0", "1.5708 0 0", "-3.0718 -0.0698"),
        ("-0.0825 0.384 0", "-1.5708 0 0", "-2.8973 2.8973"),
        ("0 0 0", "1.5708 0 0", "-0.0175 3.7525"),
        ("0.088 0 0", "1.5708 0 0", "-2.8973 2.8973"),
    ];
    let mut body: String = joints
        .iter()
        .enumerate()
        .map(|(i, (xyz, rpy, lim))| {
            let (lo, hi) = lim.split_once(' ').unwrap();
            format!(
                "<joint name=\"j{}\" type=\"revolute\"><parent link=\"l{i}\"/><child link=\"l{}\"/><origin xyz=\"{xyz}\" rpy=\"{rpy}\"/><axis xyz=\"0 0 1\"/><limit lower=\"{lo}\" upper=\"{hi}\" effort=\"1\" velocity=\"1\"/></joint>",
                i + 1,
                i + 1
            )
        })
        .collect();
    body.push_str("<joint name=\"flange\" type=\"fixed\"><parent link=\"l7\"/><child link=\"l8\"/><origin xyz=\"0 0 0.107\"/></joint>");
    let links: Vec<String> = (0..=8).map(|i| format!("l{i}")).collect();
    let panda = tmp("panda-ik.urdf", &urdf_chain(&body, &links.iter().map(String::as_str).collect::<Vec<_>>()));
    for (model, q, extra) in [
        ("ssrms-5m", "10,-20,30,40,-50,60,15", vec![]),
        ("ssrms-5m", "10,-20,30,40,-50,60", vec!["--lock", "3=25"]),
        (spherical.as_str(), "20,30,-40,50,60,-70", vec![]),
        (panda.as_str(), "10,-20,30,-90,-50,60,15", vec![]),
    ] {
        let mut fk_args = vec!["fk", "--model", model, "--q", q, "--json"];
        fk_args.extend(extra.iter().copied());
        let fk = kinfault(&fk_args);
        assert_eq!(fk.status.code(), Some(0), "{}", String::from_utf8_lossy(&fk.stderr));
        let v: serde_json::Value = serde_json::from_slice(&fk.stdout).unwrap();
        let nums = |key: &str| v[key].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect::<Vec<_>>();
        let pose: Vec<String> = nums("position_m").into_iter().chain(nums("rpy_deg")).map(|x| x.to_string()).collect();
        let pose = pose.join(",");
        let mut ik_args = vec!["ik", "--model", model, "--pose", &pose, "--json"];
        ik_args.extend(extra.iter().copied());
        let ik = kinfault(&ik_args);
        assert_eq!(ik.status.code(), Some(0), "{}", String::from_utf8_lossy(&ik.stderr));
        let doc: serde_json::Value = serde_json::from_slice(&ik.stdout).unwrap();
        let r = &doc["result"];
        assert_eq!(doc["command"], "ik");
        assert_eq!(r["success"], true, "{model}: {r}");
        assert!(r["position_error_m"].as_f64().unwrap() <= 1e-6);
        assert!(r["orientation_error_deg"].as_f64().unwrap() <= 1e-6f64.to_degrees());
        let sols = r["solutions"].as_array().unwrap();
        assert!(!sols.is_empty());
        // Every solution's FK is the target.
        for s in sols {
            let q: Vec<String> = s["q_deg"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap().to_string()).collect();
            let q = q.join(",");
            let mut back = vec!["fk", "--model", model, "--q", &q, "--json"];
            back.extend(extra.iter().copied());
            let w: serde_json::Value = serde_json::from_slice(&kinfault(&back).stdout).unwrap();
            for key in ["position_m", "rpy_deg"] {
                let (a, b) = (&v[key], &w[key]);
                for i in 0..3 {
                    let d = (a[i].as_f64().unwrap() - b[i].as_f64().unwrap()).abs();
                    assert!(d < 1e-4, "{model}: {key}[{i}]: {a} vs {b}");
                }
            }
        }
    }
    // Text output: success, residuals, solutions in degrees.
    let text = kinfault(&["ik", "--pose", "6,1,0.5,0,0,0"]);
    let out = String::from_utf8_lossy(&text.stdout);
    assert!(out.contains("residual: position") && (out.contains("solution 1 (deg)") || out.contains("closest (deg)")), "{out}");
    // Unreachable: not an error, success false with the closest attempt.
    let far = kinfault(&["ik", "--pose", "100,0,0,0,0,0", "--starts", "2", "--json"]);
    assert_eq!(far.status.code(), Some(0));
    let doc: serde_json::Value = serde_json::from_slice(&far.stdout).unwrap();
    assert_eq!(doc["result"]["success"], false);
    assert!(doc["result"]["position_error_m"].as_f64().unwrap() > 80.0);
    fails_with(&["ik", "--pose", "1,2,3"], &["--pose", "3", "expected 6"]);
    fails_with(&["ik", "--pose", "1,2,3,0,0,nan"], &["--pose", "nan", "finite"]);
    fails_with(&["ik", "--pose", "1,2,x,0,0,0"], &["--pose", "x", "not a number"]);
    fails_with(&["ik", "--pose", "1e9,0,0,0,0,0"], &["--pose", "x", "1000000000"]);
    fails_with(&["ik", "--pose", "1,0,0,0,0,0", "--q0", "1,2"], &["--q0", "2", "7 moving joints"]);
    fails_with(&["ik", "--pose", "1,0,0,0,0,0", "--q0", "0,0,0,300,0,0,0"], &["--q0", "J4", "300", "limits"]);
    fails_with(&["ik", "--pose", "1,0,0,0,0,0", "--starts", "0"], &["--starts", "0"]);
    fails_with(&["ik", "--pose", "1,0,0,0,0,0", "--distinct=-1"], &["--distinct", "-1"]);
}

/// W_OF's resolution in K reaches every output format: with `ssrms-5m`'s J6 locked at 0° its
/// dexterous set is about empty, and W_OF by IK there is not resolved (docs/ESTIMATORS.md,
/// "Resolution in K"): a JSON field, whose bias bound is the whole W_OF; a CSV column (empty
/// without IK); a row mark and a line in text; and the `workspace` command's line.
#[test]
fn full_orientation_resolution_is_in_json_csv_and_text() {
    let base = ["sweep", "--joint", "6", "--step", "90", "--samples", "20000", "--orientation-ik"];
    let out = kinfault(&[&base[..], &["--json"]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let sw = &v["result"]["sweep"];
    let angles: Vec<f64> = sw["angles_deg"].as_array().unwrap().iter().map(|a| a.as_f64().unwrap()).collect();
    let at0 = angles.iter().position(|&a| a == 0.0).unwrap();
    let r = &sw["results"][at0];
    assert_eq!(r["full_orientation_resolution"]["resolved"], false, "{r}");
    assert!(r["full_orientation_volume_m3"].as_f64().unwrap() > 0.0);
    assert_eq!(r["bias_bound"]["full_orientation_volume_m3"], r["full_orientation_volume_m3"]);
    // The CKPI with W_OF at 0 where it is not resolved: W_OF is then 0 at every angle (a
    // resolved 0 at ±90°, where the arm is singular), so it weighs nothing.
    let lower = &v["result"]["ckpi_at_full_orientation_lower_bound"];
    assert_eq!(lower["ci"].as_array().unwrap().len(), angles.len());
    assert_eq!(lower["weights"][1], 0.0, "{lower}");
    assert_ne!(lower["ci"], v["result"]["ckpi"]["ci"]);
    let csv = String::from_utf8(kinfault(&[&base[..], &["--csv"]].concat()).stdout).unwrap();
    let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let row: Vec<&str> = csv.lines().nth(1 + at0).unwrap().split(',').collect();
    let col = |name: &str| row[head.iter().position(|h| *h == name).unwrap()];
    assert_eq!((row[0], col("full_orientation_resolved")), ("0", "0"), "{row:?}");
    assert_eq!(col("ckpi_lower_bound").parse::<f64>().unwrap(), lower["ci"][at0].as_f64().unwrap());
    let at = &v["result"]["sweep"]["results"][at0];
    let number = |name: &str| col(name).parse::<f64>().unwrap();
    assert_eq!(number("full_orientation_volume_m3_bias_bound"), at["bias_bound"]["full_orientation_volume_m3"].as_f64().unwrap());
    assert_eq!(number("ckpi_bias_bound"), v["result"]["ckpi"]["bias_bound"][at0].as_f64().unwrap());
    let plain = kinfault(&["sweep", "--joint", "6", "--step", "90", "--samples", "2000", "--orientation-estimator", "closing", "--csv"]);
    let plain = String::from_utf8(plain.stdout).unwrap();
    assert!(plain.lines().skip(1).all(|l| l.ends_with(',')), "{plain}");
    let text = String::from_utf8(kinfault(&base).stdout).unwrap();
    let row = text.lines().find(|l| l.trim_start().starts_with("0 ")).unwrap();
    assert!(row.ends_with("W_OF unresolved"), "{row}");
    assert!(text.contains("W_OF is not resolved in K at") && text.contains("the CKPI gives W_OF the weight"), "{text}");
    assert!(text.contains("with W_OF at 0 at those angles the CKPI peaks at"), "{text}");
    let ws = kinfault(&["workspace", "--lock", "6=0", "--samples", "20000", "--orientation-ik"]);
    let text = String::from_utf8_lossy(&ws.stdout);
    assert!(text.contains("W_OF NOT resolved in K = "), "{text}");
    // A free-swinging J6 judged by W_OF: the largest W_OF, at 0°, is not resolved, and the
    // choice says so.
    let fs_args = [
        "freeswing",
        "--joint",
        "6",
        "--stop",
        "30",
        "--criterion",
        "full_orientation_volume_m3",
        "--step",
        "45",
        "--samples",
        "20000",
        "--orientation-ik",
    ];
    let fs = kinfault(&fs_args);
    assert!(fs.status.success(), "{}", String::from_utf8_lossy(&fs.stderr));
    let text = String::from_utf8_lossy(&fs.stdout);
    assert!(text.contains("lock at 0°") && text.contains("W_OF is not resolved in K at 2 of 8 angles"), "{text}");
    // With W_OF at 0 at the two unresolved angles every W_OF is 0: all tie, so the bound
    // cannot confirm 0°, which rests on the unresolved figures alone.
    assert!(text.contains("with W_OF at its lower bound, 0, at those angles every angle ties, so nothing confirms"), "{text}");
    let json = kinfault(&[&fs_args[..], &["--json"]].concat());
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(v["result"]["robust_to_unresolved_full_orientation"], false, "{v}");
    assert_eq!(v["result"]["lower_bound_lock_angle_deg"], 45.0, "the rule's choice when all tie: nearest the stop");
}

/// `threshold` with W_OF not resolved in K at some conditions (many at this small N) derives
/// the threshold again with W_OF at 0 there, and says so.
#[test]
fn threshold_is_bracketed_where_full_orientation_is_not_resolved() {
    let args = ["threshold", "--require", "volume:1500", "--samples", "2000", "--step", "90"];
    let doc: serde_json::Value = serde_json::from_slice(&kinfault(&[&args[..], &["--json"]].concat()).stdout).unwrap();
    let r = &doc["result"];
    assert!(r["full_orientation_unresolved"].as_u64().unwrap() > 0, "{r}");
    let lower = r["lower_bound_ckpi_threshold"].as_f64().unwrap();
    assert_eq!(r["lower_bound_attained_at"]["ckpi"].as_f64(), Some(lower));
    let text = String::from_utf8(kinfault(&args).stdout).unwrap();
    assert!(text.contains("W_OF is not resolved in K at ") && text.contains("with W_OF at 0 there, its lower bound"), "{text}");
}

/// Limits whose criterion uses W_OF say whether they hold with W_OF at its lower bound, 0, at
/// the angles where it is not resolved: checked against the sweep of the same joint.
#[test]
fn limits_with_unresolved_full_orientation_at_its_lower_bound() {
    let common = ["--step", "90", "--samples", "5000", "--orientation-ik", "--json"];
    let out = kinfault(
        &[&["limits", "--criterion", "full_orientation_volume_m3:1", "--mode", "release", "--method", "single-pass"][..], &common].concat(),
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let joints = v["result"]["joints"].as_array().unwrap();
    let mut checked = 0;
    for j in joints {
        let robust = &j["robust_to_unresolved_full_orientation"];
        assert_eq!(robust.is_null(), j["resolution_note"].is_null(), "{j}");
        if robust == false {
            assert_ne!(j["lower_bound_limits_deg"], j["limits_deg"]);
            assert!(j["resolution_note"].as_str().unwrap().contains("rests on W_OF figures whose bias is not known"));
        }
        let Some(lower) = j["lower_bound_limits_deg"].as_array() else { continue };
        // The sweep's angles that meet W_OF ≥ 1 m³ with W_OF resolved are those of the limit.
        let (lo, hi) = (lower[0].as_f64().unwrap(), lower[1].as_f64().unwrap());
        let joint = j["joint"].to_string();
        let sw = kinfault(&[&["sweep", "--joint", &joint][..], &common].concat());
        let sv: serde_json::Value = serde_json::from_slice(&sw.stdout).unwrap();
        let s = &sv["result"]["sweep"];
        for (a, r) in s["angles_deg"].as_array().unwrap().iter().zip(s["results"].as_array().unwrap()) {
            let a = a.as_f64().unwrap();
            let ok = r["full_orientation_volume_m3"].as_f64().unwrap() >= 1.0 && r["full_orientation_resolution"]["resolved"] == true;
            assert_eq!(ok, (lo..=hi).contains(&a), "J{joint} at {a}: {r}");
        }
        checked += 1;
    }
    assert!(checked >= 1, "no joint had a lower-bound limit: {v}");
}

/// The structural-singularity marks and the CKPI definition reach every output format.
#[test]
fn singular_marks_and_the_ckpi_definition_are_in_json_csv_and_text() {
    let base = ["sweep", "--joint", "6", "--step", "30", "--samples", "2000", "--fluctuation", "cv"];
    let out = kinfault(&[&base[..], &["--json"]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["ckpi_definition"]["fluctuation"], "cv");
    let s = &v["result"]["sweep"]["singularities"];
    let angles: Vec<f64> = v["result"]["sweep"]["angles_deg"].as_array().unwrap().iter().map(|a| a.as_f64().unwrap()).collect();
    let marked: Vec<bool> = s["marked"].as_array().unwrap().iter().map(|m| m.as_bool().unwrap()).collect();
    for (a, m) in angles.iter().zip(&marked) {
        assert_eq!(*m, a.abs() == 90.0, "{a}");
    }
    assert_eq!(s["bands"].as_array().unwrap().len(), 2);
    let csv = String::from_utf8(kinfault(&[&base[..], &["--csv"]].concat()).stdout).unwrap();
    let mut lines = csv.lines();
    assert!(lines.next().unwrap().ends_with(",singular,full_orientation_resolved,ckpi_lower_bound,ckpi_bias_bound"));
    let flags: Vec<&str> = lines.map(|l| l.rsplit(',').nth(3).unwrap()).collect();
    assert_eq!(flags.iter().filter(|f| **f == "1").count(), 2);
    let text = String::from_utf8(kinfault(&base).stdout).unwrap();
    assert!(text.contains("CKPI fluctuation cv") && text.contains("structurally singular lock at"), "{text}");
    assert!(text.contains("every figure's standard error and bias bound at every angle: --csv"), "{text}");
    let fs = kinfault(&[
        "freeswing",
        "--joint",
        "6",
        "--stop",
        "30",
        "--samples",
        "2000",
        "--criterion",
        "min-singular-value-std",
        "--step",
        "3",
    ]);
    let text = String::from_utf8_lossy(&fs.stdout);
    assert!(text.contains("not ") && text.contains("singular at every configuration"), "{text}");
}
