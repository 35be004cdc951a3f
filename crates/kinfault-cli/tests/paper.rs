//! `kinfault paper --quick`: the main job end to end. The files exist, `results.json` has the
//! shape documented in docs/RESULTS.md, the report has a figure per case, and the scientific
//! invariants of the study hold.

use serde_json::Value;
use std::process::Command;

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn pair(v: &Value) -> [f64; 2] {
    [num(&v[0]), num(&v[1])]
}

#[test]
fn paper_quick_writes_a_consistent_report() {
    let dir = std::env::temp_dir().join(format!("kinfault-paper-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_kinfault")).args(["paper", "--quick", "--json", "--out"]).arg(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: Value = serde_json::from_slice(&out.stdout).expect("--json prints one JSON document");
    assert_eq!(summary["settings"]["quick"], Value::Bool(true));

    let text = std::fs::read_to_string(dir.join("results.json")).unwrap();
    let r: Value = serde_json::from_str(&text).unwrap();
    // The documented shape.
    assert_eq!(r["schema_version"], 2);
    assert_eq!(summary["schema_version"], 2, "--json prints results.json");
    for key in ["settings", "model", "normal", "limit_cases", "coping", "lock_analysis", "paper", "total_seconds"] {
        assert!(r.get(key).is_some(), "results.json lacks `{key}`");
    }
    for key in [
        "model",
        "samples",
        "seed",
        "step_deg",
        "ckpi_step_deg",
        "tolerance_deg",
        "cost_transform",
        "fluctuation",
        "threads",
        "kinfault_version",
    ] {
        assert!(r["settings"].get(key).is_some(), "settings lack `{key}`");
    }
    // The binary records how and where it ran; the report's header shows it.
    let inv = &r["settings"]["invocation"];
    let command = inv["command_line"].as_str().expect("the command line is recorded");
    assert!(command.starts_with("kinfault paper --quick --json --out "), "{command}");
    let started = inv["started_utc"].as_str().unwrap();
    assert!(started.len() == 20 && started.ends_with('Z') && started.as_bytes()[10] == b'T', "ISO 8601 UTC: {started}");
    assert!(inv["version"].as_str().unwrap().starts_with(env!("CARGO_PKG_VERSION")));
    assert!(!inv["machine"]["os"].as_str().unwrap().is_empty());
    assert_eq!(r["model"]["dof"], 7);
    assert!(num(&r["normal"]["reachable_volume_m3"]) > 4000.0);
    let cases = r["limit_cases"].as_array().unwrap();
    let figures: Vec<u64> = cases.iter().map(|c| c["figure"].as_u64().unwrap()).collect();
    assert_eq!(figures, [4, 5, 6, 7, 8]);

    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(html.contains(&format!("<code>{command}</code>")) && html.contains(started), "the header shows the run");
    assert!(html.contains("id=\"recommendations\""));
    for f in 4..=10 {
        assert_eq!(html.matches(&format!("<section class=\"figure\" id=\"fig{f}\"")).count(), 1, "one section for Fig. {f}");
    }

    for c in cases {
        let fig = c["figure"].as_u64().unwrap();
        let outcome = &c["outcome"];
        if outcome["status"] == "error" {
            // A case may be unsolvable at quick settings; it must say why.
            assert!(outcome["error"].as_str().is_some_and(|e| !e.is_empty()), "Fig. {fig}: an error needs its message");
            // A joint without an admissible angle still leaves every joint's curve.
            let u = &c["unsolved"];
            if let Some(unreachable) = u["unreachable"].as_array() {
                assert_eq!(u["joints"].as_array().unwrap().len(), 7, "Fig. {fig}: every joint's curve");
                for b in unreachable {
                    assert!(num(&b["value"]) < num(&b["threshold"]), "Fig. {fig}: the best lock misses the threshold");
                }
            }
            continue;
        }
        assert!(c["unsolved"].is_null());
        assert_eq!(outcome["status"], "ok");
        let joints = outcome["result"]["joints"].as_array().unwrap();
        assert_eq!(joints.len(), 7);
        for j in joints {
            let n = j["joint"].as_u64().unwrap();
            let [lo, hi] = pair(&j["limits_deg"]);
            let threshold = num(&j["threshold"]);
            let angles: Vec<f64> = j["angles_deg"].as_array().unwrap().iter().map(num).collect();
            let values: Vec<f64> = j["values"].as_array().unwrap().iter().map(num).collect();
            assert_eq!(angles.len(), values.len());
            assert!(std::path::Path::new(&dir.join(format!("fig{fig}_J{n}.csv"))).exists());
            // Limits agree with their curve: every angle inside meets the threshold.
            for (a, v) in angles.iter().zip(&values) {
                if *a >= lo - 1e-9 && *a <= hi + 1e-9 {
                    assert!(*v >= threshold * (1.0 - 1e-12), "Fig. {fig} J{n}: {v} < {threshold} at {a}° inside [{lo}, {hi}]");
                }
            }
            if fig <= 7 {
                // Volume criteria: the base and tool-roll joints only rotate the workspace.
                if n == 1 || n == 7 {
                    assert_eq!(j["full_range"], Value::Bool(true), "Fig. {fig}: J{n} must keep its full range");
                }
                // ssrms-5m's workspace is symmetric in every joint angle: symmetric limits, up
                // to one step of sampling noise at each end.
                let step = num(&c["step_deg"]);
                assert!((lo + hi).abs() <= step + 1e-6, "Fig. {fig} J{n}: [{lo}, {hi}] should be symmetric");
            }
        }
    }
    assert_eq!(r["coping"]["status"], "ok", "{}", r["coping"]["error"]);
    let events = r["coping"]["result"]["events"].as_array().unwrap();
    assert_eq!(events.len(), 2);
    assert_eq!(events[0]["event"]["kind"], "locked");
    assert_eq!(events[1]["event"]["kind"], "free-swinging");
    assert_eq!(events[1]["after"]["moving_joints"], 5);
    // The J2 lock is at the worst angle inside its limits, so it meets the threshold there.
    assert_eq!(events[0]["pass"], Value::Bool(true));
    assert!(num(&events[0]["worst_without_limits"]) <= num(&events[0]["value"]));
    let la = &r["lock_analysis"]["result"];
    assert_eq!(la["sub_indices"].as_array().unwrap().len(), la["angles_deg"].as_array().unwrap().len());
    let sum: f64 = la["ckpi"].as_array().unwrap().iter().map(num).sum();
    assert!((sum - 1.0).abs() < 1e-9, "Σ CI_j = 1, got {sum}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The summary says how W_OF was estimated, and under `--orientation-ik` names exactly the
/// Fig. 8 limits that do not hold with W_OF at its lower bound where it is not resolved (the
/// joints results.json flags), each with its limits then.
#[test]
fn paper_summary_names_the_full_orientation_estimate_and_the_limits_that_rest_on_it() {
    for ik in [false, true] {
        let dir = std::env::temp_dir().join(format!("kinfault-paper-summary-{ik}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut c = tiny_study("3000");
        if ik {
            c.arg("--orientation-ik");
        }
        let out = c.arg("--out").arg(&dir).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8(out.stdout).unwrap();
        let estimate = if ik { "W_OF decided by inverse kinematics" } else { "W_OF estimated from the forward samples (the closing)" };
        assert!(text.lines().nth(2).is_some_and(|l| l.starts_with(estimate)), "{text}");
        let r: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap();
        let fig8 = r["limit_cases"].as_array().unwrap().iter().find(|c| c["figure"] == 8).unwrap();
        let shaky: Vec<(u64, Value)> = fig8["outcome"]["result"]["joints"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|j| j["robust_to_unresolved_full_orientation"] == false)
            .map(|j| (j["joint"].as_u64().unwrap(), j["lower_bound_limits_deg"].clone()))
            .collect();
        let line = text.lines().find(|l| l.contains("rest on W_OF not resolved in K"));
        assert_eq!(line.is_some(), !shaky.is_empty(), "{text}");
        assert!(ik || shaky.is_empty(), "without IK W_OF has no resolution check");
        if let Some(line) = line {
            let named: Vec<&str> = line.split("would be ").nth(1).unwrap().split(", ").collect();
            assert_eq!(named.len(), shaky.len(), "{line}");
            for (said, (joint, limits)) in named.iter().zip(&shaky) {
                let [lo, hi] = pair(limits);
                let shown = if lo == -180.0 && hi == 180.0 {
                    "full".to_string()
                } else if lo == -hi {
                    format!("±{hi}")
                } else {
                    format!("[{lo}, {hi}]")
                };
                assert_eq!(*said, format!("J{joint} {shown}"), "{line}");
            }
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}

/// `paper` at tiny settings: N samples, Δq = 30°, the depth-1 map.
fn tiny_study(samples: &str) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_kinfault"));
    c.args(["paper", "--quick", "--samples", samples, "--step", "30", "--ckpi-step", "30", "--tolerance-depth", "1"]);
    c
}

fn tiny_paper(dir: &std::path::Path, seed: &str) -> Command {
    let mut c = tiny_study("2000");
    c.args(["--seed", seed, "--out"]).arg(dir).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null());
    c
}

fn seed_of(dir: &std::path::Path) -> u64 {
    let r: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap();
    r["settings"]["seed"].as_u64().unwrap()
}

/// A run killed at any moment leaves the previous folder whole (or, after the swap, the new
/// one), never a mix; SIGINT stops it with exit 130 and removes its temporary folder; a
/// later run clears what killed runs left and replaces the folder whole.
#[test]
fn killed_runs_leave_the_old_folder_or_the_new_one() {
    let root = std::env::temp_dir().join(format!("kinfault-kill-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let dir = root.join("out");
    assert!(tiny_paper(&dir, "1").status().unwrap().success());
    let files = |d: &std::path::Path| {
        let mut v: Vec<String> = std::fs::read_dir(d).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    };
    let old = files(&dir);
    for (k, ms) in [50u64, 300, 900, 1600, 2500].into_iter().enumerate() {
        let mut child = tiny_paper(&dir, &(10 + k).to_string()).spawn().unwrap();
        std::thread::sleep(std::time::Duration::from_millis(ms));
        let _ = child.kill();
        let status = child.wait().unwrap();
        let seed = seed_of(&dir);
        assert!(seed == 1 || (status.success() && seed == 10 + k as u64), "after a kill at {ms} ms: seed {seed}");
        assert_eq!(files(&dir), old, "the folder holds one run's files, whole");
    }
    // SIGINT: the run stops at its next chunk of work, cleans up, and exits 130.
    let mut child = tiny_paper(&dir, "7").spawn().unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    send_sigint(child.id());
    let status = child.wait().unwrap();
    if !status.success() {
        assert_eq!(status.code(), Some(130));
    }
    // A later run removes the leftovers of the killed ones and replaces the folder whole.
    assert!(tiny_paper(&dir, "3").status().unwrap().success());
    assert_eq!(seed_of(&dir), 3);
    assert_eq!(files(&root), vec!["out".to_string()], "no temporary folder or lock is left beside it");
    std::fs::remove_dir_all(&root).ok();
}

fn send_sigint(pid: u32) {
    let _ = Command::new("kill").args(["-INT", &pid.to_string()]).status();
}

/// The whole study runs on the real redundant arms of `examples/models` (published
/// parameters). Without a study file the paper's 1500 m³ is read as the same fraction of the
/// arm's healthy W_P; with the arm's study file its own thresholds apply as written.
#[test]
fn paper_runs_on_the_example_arms() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for (arm, volume) in [("kuka-iiwa14", 1.0), ("franka-panda", 0.75)] {
        let model = root.join("examples/models").join(format!("{arm}.toml"));
        let dir = std::env::temp_dir().join(format!("kinfault-arm-{}-{arm}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let out = tiny_study("3000").args(["--json", "--model"]).arg(&model).arg("--out").arg(&dir).output().unwrap();
        assert!(out.status.success(), "{arm}: {}", String::from_utf8_lossy(&out.stderr));
        let r: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(r["model"]["dof"], 7, "{arm}");
        let wp = num(&r["normal"]["reachable_volume_m3"]);
        assert!(wp > 0.5, "{arm}: a 1 m arm reaches more than 0.5 m³");
        assert!(r["normal"]["degenerate"].is_null());
        assert!(dir.join("report.html").exists());
        let scaling = &r["settings"]["volume_scaling"];
        assert_eq!(scaling["reference_model"], "ssrms-5m");
        let factor = num(&scaling["factor"]);
        assert!((factor - wp / num(&scaling["reference_volume_m3"])).abs() < 1e-12 * factor);
        let scaled: f64 = r["limit_cases"][1]["criterion"].as_str().unwrap().strip_prefix("volume:").unwrap().parse().unwrap();
        assert!((scaled / (1500.0 * factor) - 1.0).abs() < 1e-3, "{arm}: volume:{scaled} for a factor {factor}");
        assert!(r["paper"].is_null(), "the paper's figures belong to its arm");

        // The arm's own study file names the model and its thresholds.
        let study = root.join("examples/studies").join(format!("{arm}.toml"));
        let out = tiny_study("3000").args(["--json", "--study"]).arg(&study).arg("--out").arg(&dir).output().unwrap();
        assert!(out.status.success(), "{arm}: {}", String::from_utf8_lossy(&out.stderr));
        let s: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(s["model"]["name"], r["model"]["name"]);
        assert!(s["settings"]["volume_scaling"].is_null());
        assert!(s["settings"]["study_file"].as_str().unwrap().ends_with(&format!("{arm}.toml")));
        assert_eq!(s["limit_cases"][1]["criterion"], format!("volume:{volume}"));
        assert_eq!(s["normal"], r["normal"], "the same arm, N and seed: the same healthy figures");
        std::fs::remove_dir_all(&dir).ok();
    }
}

/// The built-in study and `examples/studies/paper.toml` are the same study: the same
/// results bit for bit but for the timings and the recorded file name.
#[test]
fn the_paper_study_file_is_the_default() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let run = |study: Option<&std::path::Path>| {
        let dir = std::env::temp_dir().join(format!("kinfault-study-{}-{}", std::process::id(), study.is_some()));
        let mut c = tiny_study("2000");
        if let Some(s) = study {
            c.arg("--study").arg(s);
        }
        let out = c.args(["--json", "--out"]).arg(&dir).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        std::fs::remove_dir_all(&dir).ok();
        let mut v: Value = serde_json::from_slice(&out.stdout).unwrap();
        strip_times(&mut v);
        // The file's name and the command line that named it are the only differences.
        v["settings"]["study_file"] = Value::Null;
        v["settings"]["invocation"] = Value::Null;
        v
    };
    let builtin = run(None);
    assert!(builtin["paper"].is_object());
    assert_eq!(builtin, run(Some(&root.join("examples/studies/paper.toml"))));
}

/// Removes every `seconds`/`total_seconds` field (wall times differ between runs).
fn strip_times(v: &mut Value) {
    match v {
        Value::Object(m) => {
            m.retain(|k, _| !k.ends_with("seconds"));
            m.values_mut().for_each(strip_times);
        }
        Value::Array(a) => a.iter_mut().for_each(strip_times),
        _ => {}
    }
}

/// The text summary: its lines in the order the study finds its results (each printed as it
/// is known), and on a stderr that is not a terminal no progress at all.
#[test]
fn the_summary_comes_in_study_order_and_a_pipe_gets_no_progress() {
    let dir = std::env::temp_dir().join(format!("kinfault-summary-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = tiny_study("2000").arg("--out").arg(&dir).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{stderr}");
    assert_eq!(stderr, "", "nothing on a stderr that is not a terminal");
    let starts = [
        "paper --quick on ssrms-5m",
        "case",
        "Fig. 4",
        "Fig. 5",
        "Fig. 6",
        "Fig. 7",
        "Fig. 8",
        "coping:",
        "J4 analysis",
        "failure-tolerance map (depth 1",
        "total",
    ];
    let mut at = 0;
    for s in starts {
        let found = stdout.lines().skip(at).position(|l| l.starts_with(s)).unwrap_or_else(|| panic!("no `{s}` after line {at}:\n{stdout}"));
        at += found + 1;
    }
    // The coping verdicts and Fig. 10's peak carry their noise (± 2 standard errors).
    for prefix in ["coping:", "J4 analysis: CKPI peaks at"] {
        let line = stdout.lines().find(|l| l.starts_with(prefix)).unwrap();
        assert!(line.contains(" ± ") && line.contains(" (2 s.e.)"), "{line}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// `--orientation-error-bars` puts W_OF's noise in every CKPI error bar: the map no longer
/// says it leaves it out, Fig. 8's error bars of a joint other than Fig. 10's widen, and no
/// figure moves.
#[test]
fn orientation_error_bars_reach_every_ckpi_error_bar() {
    let run = |extra: &[&str]| -> Value {
        let dir = std::env::temp_dir().join(format!("kinfault-oeb-{}-{}", std::process::id(), extra.len()));
        let out = tiny_study("2000").args(["--json", "--out"]).arg(&dir).args(extra).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        std::fs::remove_dir_all(&dir).ok();
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let (plain, with) = (run(&[]), run(&["--orientation-error-bars"]));
    assert_eq!(plain["settings"]["orientation_error_bars"], false);
    assert_eq!(with["settings"]["orientation_error_bars"], true);
    assert_eq!(plain["tolerance"]["result"]["error_leaves_out"], serde_json::json!(["W_OF"]));
    assert_eq!(with["tolerance"]["result"]["error_leaves_out"], serde_json::json!([]));
    // Fig. 8 (the CKPI case), J2: the same limits and values, wider error bars.
    let j2 = |r: &Value| r["limit_cases"][4]["outcome"]["result"]["joints"][1].clone();
    let (a, b) = (j2(&plain), j2(&with));
    assert_eq!(a["limits_deg"], b["limits_deg"]);
    assert_eq!(a["values"], b["values"]);
    let total = |v: &Value| v["standard_errors"].as_array().unwrap().iter().map(num).sum::<f64>();
    assert!(total(&b) > total(&a), "J2's CKPI errors {} with W_OF's noise vs {} without", total(&b), total(&a));
}
