//! `railmill simulate|scenarios|sweep` from the outside: JSON shape and errors.

use crate::common;
use common::{railmill, short_scenario};

fn tmpdir(name: &str) -> std::path::PathBuf {
    common::tmpdir("sim-cli", name)
}

#[test]
fn simulate_json_has_the_segment_keys() {
    let d = tmpdir("json");
    let sc = short_scenario(&d);
    let out = railmill(&[
        "simulate",
        "--scenario",
        sc.to_str().unwrap(),
        "--controller",
        "fdafc",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["controller"], "fdafc");
    let a = &v["segments"]["A"];
    for k in [
        "tangential_error_n",
        "normal_error_n",
        "max_tangential_error_n",
        "max_normal_error_n",
        "mean_n",
        "sd_n",
        "p2p_n",
    ] {
        assert!(
            a[k].as_f64().is_some_and(|x| x.is_finite() && x >= 0.0),
            "{k}: {a}"
        );
    }
    assert!(v["completed"].as_bool().unwrap());
}

#[test]
fn simulate_rejects_bad_input_with_a_clear_message() {
    let out = railmill(&["simulate", "--scenario", "no-such-scenario"]);
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("no-such-scenario") && e.contains("paper-sim"),
        "{e}"
    );

    let out = railmill(&["simulate", "--controller", "pid"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("pid"));

    let d = tmpdir("bad");
    let sc = short_scenario(&d);
    let text = std::fs::read_to_string(&sc)
        .unwrap()
        .replace("feed_mm_s = 5.0", "feed_mm_s = 900.0");
    let bad = d.join("bad.toml");
    std::fs::write(&bad, text).unwrap();
    let out = railmill(&["simulate", "--scenario", bad.to_str().unwrap()]);
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("bad.toml") && e.contains("process.cut.feed_mm_s") && e.contains("900"),
        "{e}"
    );
}

#[test]
fn scenarios_lists_the_presets() {
    let out = railmill(&["scenarios", "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let names: Vec<&str> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["paper-sim", "paper-experiment", "full-blade"]);
}

#[test]
fn sweep_names_a_bad_key() {
    let out = railmill(&["sweep", "--vary", "process.stiffness=1:2:2"]);
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("process.stiffness") && e.contains("process.cosim.normal_stiffness_n_per_um"),
        "{e}"
    );
}

/// `compare --json` has the structure the README documents, key for key:
/// `{"scenario", "seeds", "controllers": {NAME: {"segments": {SEG: {METRIC: {"mean", "ci95"}}},
/// "stops"}}, "verdicts"}`, every segment reporting the six metrics, and one verdict per pair,
/// segment and metric; the table output carries the same verdicts.
#[test]
fn compare_json_has_the_issues_structure_and_verdicts() {
    let d = tmpdir("compare");
    let sc = short_scenario(&d);
    let args = [
        "compare",
        "--scenario",
        sc.to_str().unwrap(),
        "--seeds",
        "2",
        "--controllers",
        "none,pi-admittance",
    ];
    let mut json_args = vec!["--json"];
    json_args.extend(args);
    let out = railmill(&json_args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let keys = |x: &serde_json::Value| -> Vec<String> {
        x.as_object()
            .unwrap_or_else(|| panic!("an object: {x}"))
            .keys()
            .cloned()
            .collect()
    };
    assert_eq!(keys(&v), ["controllers", "scenario", "seeds", "verdicts"]);
    assert_eq!(v["scenario"], "paper-sim");
    assert_eq!(v["seeds"], serde_json::json!([1000, 1001]));
    assert_eq!(keys(&v["controllers"]), ["none", "pi-admittance"]);
    let metrics = [
        "mean_n",
        "normal_error_n",
        "overcut_max_mm",
        "p2p_n",
        "sd_n",
        "tangential_error_n",
    ];
    for c in ["none", "pi-admittance"] {
        let s = &v["controllers"][c];
        assert_eq!(keys(s), ["segments", "stops"], "{c}");
        assert_eq!(
            s["stops"],
            serde_json::json!([]),
            "{c} finished both passes"
        );
        assert_eq!(keys(&s["segments"]), ["A"], "{c}");
        assert_eq!(keys(&s["segments"]["A"]), metrics, "{c}");
        for m in metrics {
            let e = &s["segments"]["A"][m];
            assert_eq!(keys(e), ["ci95", "mean"], "{c} {m}");
            let mean = e["mean"].as_f64().unwrap();
            let ci: Vec<f64> = e["ci95"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            assert!(
                ci.len() == 2 && ci[0] <= mean && mean <= ci[1],
                "{c} {m}: {e}"
            );
        }
    }
    // one pair × one segment × six metrics; each verdict names its sides and says it in words
    let verdicts = v["verdicts"].as_array().unwrap();
    assert_eq!(verdicts.len(), metrics.len(), "{verdicts:?}");
    for x in verdicts {
        assert_eq!(
            keys(x),
            ["a", "b", "metric", "outcome", "segment", "text"],
            "{x}"
        );
        assert_eq!(
            (x["a"].as_str(), x["b"].as_str()),
            (Some("none"), Some("pi-admittance"))
        );
        assert_eq!(x["segment"], "A");
        let o = x["outcome"].as_str().unwrap();
        assert!(
            [
                "a-beats-b",
                "b-beats-a",
                "a-lower",
                "a-higher",
                "no-difference-shown"
            ]
            .contains(&o),
            "{x}"
        );
        assert!(
            x["text"]
                .as_str()
                .unwrap()
                .contains(x["metric"].as_str().unwrap())
        );
    }
    // the table prints the means with their intervals and the separated verdicts
    let out = railmill(&args);
    assert!(out.status.success());
    let t = String::from_utf8_lossy(&out.stdout);
    assert!(
        t.contains("| `pi-admittance` |") && t.contains("Verdicts"),
        "{t}"
    );
    for x in verdicts
        .iter()
        .filter(|x| x["outcome"] != "no-difference-shown")
    {
        assert!(t.contains(x["text"].as_str().unwrap()), "{t}");
    }

    // fewer than two seeds: no interval, a clear error
    let mut bad = args;
    bad[4] = "1";
    let out = railmill(&bad);
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("seeds") && e.contains("2 ..= 1000"), "{e}");
}
