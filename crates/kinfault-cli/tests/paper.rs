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
    for key in ["model", "samples", "seed", "step_deg", "ckpi_step_deg", "tolerance_deg", "cost_transform", "threads", "kinfault_version"] {
        assert!(r["settings"].get(key).is_some(), "settings lack `{key}`");
    }
    assert_eq!(r["model"]["dof"], 7);
    assert!(num(&r["normal"]["reachable_volume_m3"]) > 4000.0);
    let cases = r["limit_cases"].as_array().unwrap();
    let figures: Vec<u64> = cases.iter().map(|c| c["figure"].as_u64().unwrap()).collect();
    assert_eq!(figures, [4, 5, 6, 7, 8]);

    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    for f in 4..=10 {
        assert_eq!(html.matches(&format!("<section class=\"figure\" id=\"fig{f}\"")).count(), 1, "one section for Fig. {f}");
    }

    for c in cases {
        let fig = c["figure"].as_u64().unwrap();
        let outcome = &c["outcome"];
        if outcome["status"] == "error" {
            // A case may be unsolvable at quick settings; it must say why.
            assert!(outcome["error"].as_str().is_some_and(|e| !e.is_empty()), "Fig. {fig}: an error needs its message");
            continue;
        }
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
