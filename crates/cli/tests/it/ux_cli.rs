//! A user's walk through the CLI: what the README and `--help` promise, bad input named
//! clearly, output that other tools can take. Each test guards one such promise.

use std::io::Read;
use std::process::{Command, Output, Stdio};

use crate::common;
use common::{railmill, short_scenario};

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A failed command: non-zero exit, no panic, an `error:` line naming each of `names`.
fn assert_named_error(o: &Output, names: &[&str]) {
    let e = stderr(o);
    assert!(!o.status.success(), "succeeded: {e}");
    assert_eq!(
        o.status.code(),
        Some(1),
        "exit code (2 = clap, 101 = panic): {e}"
    );
    assert!(!e.contains("panicked"), "{e}");
    assert!(e.starts_with("error: "), "{e}");
    for n in names {
        assert!(e.contains(n), "`{n}` not in: {e}");
    }
}

fn tmpdir(name: &str) -> std::path::PathBuf {
    common::tmpdir("ux", name)
}

/// Runs railmill with its stdout a pipe whose reader reads `keep` bytes and then closes it
/// (`railmill … | head -c KEEP`); returns the exit status and stderr.
fn into_closed_pipe(args: &[&str], keep: usize) -> (std::process::ExitStatus, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_railmill"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("railmill starts");
    let mut out = child.stdout.take().unwrap();
    let mut buf = vec![0u8; keep];
    if keep > 0 {
        out.read_exact(&mut buf).expect("the first bytes");
    }
    drop(out);
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    (child.wait().unwrap(), err)
}

#[test]
fn text_output_into_a_closed_pipe_ends_quietly() {
    // 21 000 lines, far more than a pipe holds: the writes after `head` left fail with EPIPE
    let (status, err) = into_closed_pipe(&["rail", "show", "--step-mm", "0.1"], 100);
    assert!(!err.contains("panicked"), "{err}");
    assert!(status.success(), "{status}: {err}");
    assert!(err.is_empty(), "{err}");
}

#[test]
fn json_of_the_cell_commands_into_a_closed_pipe_ends_quietly() {
    // the cell commands printed their JSON with println!: a closed stdout was a panic (101)
    let (status, err) = into_closed_pipe(
        &[
            "--json",
            "emulate",
            "ft-sensor",
            "--force",
            "0,0,1",
            "--seconds",
            "0.2",
            "--rdt-port",
            "0",
            "--calib-port",
            "0",
            "--http-port",
            "0",
        ],
        0,
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(status.success(), "{status}: {err}");
}

#[test]
fn negative_values_reach_the_range_checks() {
    // a negative force is a force: it was refused as "unexpected argument '-5'"
    let o = railmill(&[
        "--json",
        "emulate",
        "ft-sensor",
        "--force",
        "-5,0,30",
        "--seconds",
        "0.2",
        "--rdt-port",
        "0",
        "--calib-port",
        "0",
        "--http-port",
        "0",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON document");
    assert!(v["ft_sensor"].is_object(), "{v}");
    // a negative duration or position is named with its allowed range
    assert_named_error(
        &railmill(&["bench", "rt", "--seconds", "-1"]),
        &["--seconds -1", "allowed 0 < s ≤ 3600"],
    );
    // the real-time keys as flags: a spin margin longer than the period, a CPU that does
    // not exist, a priority outside SCHED_FIFO's range
    assert_named_error(
        &railmill(&["bench", "rt", "--spin-margin-us", "1500"]),
        &["--spin-margin-us = 1500", "1000 µs"],
    );
    assert_named_error(
        &railmill(&["check-rt", "--cpu", "4096"]),
        &["--cpu = 4096 outside", "no such CPU"],
    );
    assert_named_error(
        &railmill(&["check-rt", "--priority", "0"]),
        &["--priority = 0 outside 1..=99"],
    );
    assert_named_error(
        &railmill(&["rail", "show", "--at", "-5"]),
        &["-5.000 mm", "outside the pass [0, 2098.000] mm"],
    );
    assert_named_error(
        &railmill(&["process", "forces", "--feed-mm-s", "-1"]),
        &["--feed-mm-s", "(0, 500]", "-1"],
    );
    assert_named_error(
        &railmill(&["sweep", "--vary", "duration_s=1:2:2", "--length-mm", "-3"]),
        &["length_mm = -3 outside 1..=2098"],
    );
}

#[test]
fn emulator_durations_and_forces_are_checked() {
    // Duration::from_secs_f64 panicked on these
    for s in ["-1", "nan", "inf"] {
        assert_named_error(
            &railmill(&["emulate", "cell", "--seconds", s]),
            &["--seconds", "allowed 0 < s ≤ 1e6"],
        );
        assert_named_error(
            &railmill(&["emulate", "robot-rsi", "--seconds", s]),
            &["--seconds", "allowed 0 < s ≤ 1e6"],
        );
    }
    // a NaN force was served
    assert_named_error(
        &railmill(&[
            "emulate",
            "ft-sensor",
            "--force",
            "1,nan,3",
            "--seconds",
            "0.1",
        ]),
        &["--force", "value 2 is NaN", "finite"],
    );
    // a scenario next to a constant force would be ignored: refused
    let o = railmill(&[
        "emulate",
        "ft-sensor",
        "--force",
        "1,2,3",
        "--scenario",
        "x",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("cannot be used with"), "{}", stderr(&o));
}

#[test]
fn the_readmes_preset_print_gives_the_toml_robot() {
    // README: `railmill presets print robot/paper-7dof > my-robot.toml` (it was ambiguous
    // with the URDF twin and printed nothing)
    let o = railmill(&["presets", "print", "robot/paper-7dof"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    assert_eq!(
        text,
        String::from_utf8(railmill(&["presets", "print", "robot/paper-7dof.toml"]).stdout).unwrap()
    );
    let d = tmpdir("preset");
    let f = d.join("my-robot.toml");
    std::fs::write(&f, &text).unwrap();
    let o = railmill(&["--json", "robot", "show", "--robot", f.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["joints"].as_array().map(Vec::len), Some(7), "{v}");
    // the URDF is there with its extension
    let o = railmill(&["presets", "print", "robot/paper-7dof.urdf"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("<robot"));
}

#[test]
fn an_error_cause_is_said_once() {
    let o = railmill(&["robot", "show", "--robot", "/nonexistent/robot.toml"]);
    assert_named_error(
        &o,
        &["/nonexistent/robot.toml", "No such file or directory"],
    );
    assert_eq!(
        stderr(&o).matches("No such file or directory").count(),
        1,
        "{}",
        stderr(&o)
    );
    let d = tmpdir("cause");
    let f = d.join("cell.toml");
    std::fs::write(&f, "[cell]\nname = \"x\"\nperiod_s = 0.004\nbogus = 1\n").unwrap();
    let o = railmill(&["run", f.to_str().unwrap()]);
    assert_named_error(&o, &["cell.toml", "unknown field `bogus`"]);
    assert_eq!(
        stderr(&o).matches("unknown field `bogus`").count(),
        1,
        "{}",
        stderr(&o)
    );
}

#[test]
fn an_unwritable_out_fails_before_the_simulation() {
    // a path under a regular file can never be a directory (root can write anywhere else)
    let d = tmpdir("out");
    let file = d.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let bad = file.join("report");
    let bad = bad.to_str().unwrap();
    // reproduce simulated both scenarios with every controller first, then failed
    let o = railmill(&["--json", "reproduce", "--out", bad]);
    assert_named_error(
        &o,
        &[&format!("--out {bad}"), "cannot create the directory"],
    );
    assert!(o.stdout.is_empty());
    let o = railmill(&["simulate", "--out", bad]);
    assert_named_error(
        &o,
        &[&format!("--out {bad}"), "cannot create the directory"],
    );
}

#[test]
fn a_half_written_out_directory_says_so() {
    let d = tmpdir("half");
    let sc = short_scenario(&d);
    let sc = sc.to_str().unwrap();
    let good = d.join("good");
    let o = railmill(&[
        "simulate",
        "--scenario",
        sc,
        "--out",
        good.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(good.join("summary.json").is_file());
    assert!(!good.join("INCOMPLETE").exists(), "marker left on success");
    // metrics.csv cannot be written (a directory is in its place): the trace CSV already is
    let half = d.join("half");
    std::fs::create_dir_all(half.join("metrics.csv")).unwrap();
    let o = railmill(&[
        "simulate",
        "--scenario",
        sc,
        "--out",
        half.to_str().unwrap(),
    ]);
    assert_named_error(&o, &["the directory is incomplete", "metrics.csv"]);
    assert!(half.join("INCOMPLETE").is_file());
    assert!(half.join("paper-sim-fdafc.csv").is_file());
}

/// `reproduce` as the README runs it, on a machine without fonts: the figures (200 dpi PNG
/// and SVG), the JSON's verdicts, version, seeds and scenario hashes, `--check`'s exit code;
/// then `--no-figures` into the same folder: the CSV its help names, and the earlier run's
/// figures removed.
#[test]
fn reproduce_checks_its_verdicts_and_without_figures_writes_the_csv_its_help_names() {
    let d = tmpdir("repro");
    let out = d.join("report");
    let o = common::railmill_without_fonts(
        &[
            "--json",
            "reproduce",
            "--check",
            "--out",
            out.to_str().unwrap(),
        ],
        &d.join("no-fonts"),
    );
    let err = stderr(&o);
    assert!(!err.contains("panicked"), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON document");
    // the earlier keys stay
    assert!(v["simulation"]["A"]["fdafc"].is_object(), "{v}");
    assert!(v["experiment"]["X"]["none"]["sd_n"].is_number(), "{v}");
    // what was run
    assert_eq!(v["railmill"]["version"], env!("CARGO_PKG_VERSION"));
    assert!(v["railmill"]["git_revision"].is_string(), "{v}");
    for sc in ["paper-sim", "paper-experiment"] {
        let s = &v["scenarios"][sc];
        assert!(s["seed"].is_u64(), "{s}");
        let h = s["resolved_toml_sha256"].as_str().unwrap_or("");
        assert!(
            h.len() == 64 && h.bytes().all(|b| b.is_ascii_hexdigit()),
            "{s}"
        );
    }
    assert_eq!(v["paper"]["experiment"]["X"]["compound"]["sd_n"], 7.57);
    // the verdicts: each with the paper's figure (or the baseline's) beside railmill's
    let verdicts = v["verdicts"].as_array().expect("verdicts");
    assert!(verdicts.len() >= 30, "{}", verdicts.len());
    for x in verdicts {
        assert!(x["id"].is_string() && x["pass"].is_boolean(), "{x}");
        assert!(
            x["railmill"].is_number() && x["reference"].is_number(),
            "{x}"
        );
        assert!(x["rule"].is_string(), "{x}");
        if x["group"] != "baseline" {
            assert!(x["paper"].is_number(), "{x}");
        }
    }
    let failed: Vec<&str> = verdicts
        .iter()
        .filter(|x| x["pass"] == false)
        .map(|x| x["id"].as_str().unwrap())
        .collect();
    assert_eq!(
        v["verdicts_summary"]["failed"].as_array().unwrap().len(),
        failed.len()
    );
    // --check: non-zero exactly when a verdict fails, naming them
    assert_eq!(o.status.success(), failed.is_empty(), "{err}");
    if !failed.is_empty() {
        assert!(err.contains("--check") && err.contains(failed[0]), "{err}");
    }
    // the figures were drawn without any system font, print-sized
    assert!(v["figures"]["failed"].as_array().unwrap().is_empty(), "{v}");
    assert_eq!(v["figures"]["written"].as_array().unwrap().len(), 7, "{v}");
    for f in ["fig5-segment-A-normal-only", "fig12-resultant-force"] {
        let png = std::fs::read(out.join("figures").join(format!("{f}.png"))).unwrap();
        let (dpi, width) = common::png_dpi_and_width(&png);
        assert!(
            dpi.is_some_and(|d| (d - 200.0).abs() < 0.5) && width >= 1800,
            "{f}: {dpi:?} {width}"
        );
        let svg = std::fs::read_to_string(out.join("figures").join(format!("{f}.svg"))).unwrap();
        assert!(
            svg.contains("(N)") && svg.contains("(mm)"),
            "{f}: axis units"
        );
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("what they are") && md.contains("verdicts hold"),
        "{md}"
    );
    assert!(out.join("traces").join("paper-sim-fdafc.mcap").is_file());
    // Tables 2–4's error split: |constant| ≤ mean |error| ≤ |constant| + varying (the varying
    // part is an SD, which bounds the mean absolute deviation), in the JSON and the report
    for seg in ["A", "B", "C"] {
        for c in ["none", "fdafc"] {
            let m = &v["simulation"][seg][c];
            for (total, bias, vary) in [
                (
                    "tangential_error_n",
                    "tangential_error_bias_n",
                    "tangential_error_varying_n",
                ),
                (
                    "normal_error_n",
                    "normal_error_bias_n",
                    "normal_error_varying_n",
                ),
            ] {
                let (t, b, s) = (
                    m[total].as_f64().unwrap(),
                    m[bias].as_f64().unwrap().abs(),
                    m[vary].as_f64().unwrap(),
                );
                assert!(b <= t + 1e-9 && t <= b + s + 1e-9, "{seg} {c} {total}: {m}");
            }
        }
        assert!(
            md.contains(&format!("The error of segment {seg} split")),
            "{md}"
        );
    }

    // `--no-figures`: "report.md, metrics.csv and traces/*.csv only"; it wrote report.md only
    let o = railmill(&[
        "--json",
        "reproduce",
        "--no-figures",
        "--seeds",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON document");
    assert!(v["simulation"]["A"]["fdafc"].is_object(), "{v}");
    // the contest on held-out seeds: intervals and verdicts per scenario, in the JSON and the report
    for sc in ["paper-sim", "paper-experiment"] {
        let c = &v["contest"][sc];
        assert_eq!(c["seeds"], serde_json::json!([1000, 1001]), "{c}");
        let e = &c["controllers"]["none"]["segments"];
        let seg = if sc == "paper-sim" { "A" } else { "X" };
        let ci = e[seg]["sd_n"]["ci95"].as_array().expect("an interval");
        assert!(ci[0].as_f64().unwrap() <= ci[1].as_f64().unwrap(), "{e}");
        assert!(!c["verdicts"].as_array().unwrap().is_empty());
    }
    let report = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(report.contains("95 % intervals and verdicts"), "{report}");
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    let header = metrics.lines().next().unwrap();
    assert!(
        header.starts_with("scenario,controller,") && header.contains("tangential_error_n"),
        "{header}"
    );
    // 8 controllers × (3 + 3 segments) rows and the header
    assert_eq!(metrics.lines().count(), 1 + 8 * 6, "{metrics}");
    for sc in ["paper-sim", "paper-experiment"] {
        let trace = std::fs::read_to_string(out.join("traces").join(format!("{sc}-fdafc.csv")))
            .expect("trace");
        assert!(trace.starts_with("t_s,s_mm,f_t_n,"), "{}", &trace[..80]);
        assert!(trace.lines().count() > 100);
    }
    assert!(out.join("report.md").is_file());
    // the first run's figures are gone (they were not drawn this time)
    assert!(!out.join("figures").exists());
    assert!(!out.join("INCOMPLETE").exists());
}

/// `simulate --out` without fonts: the trace as CSV and MCAP and a figure; the independent
/// Python `mcap` reader finds the channels, a message per CSV row and the CSV's values;
/// `plot` draws the CSV and the MCAP trace.
#[test]
fn simulate_out_writes_mcap_the_python_reader_agrees_with_and_plot_draws() {
    let d = tmpdir("simout");
    let sc = short_scenario(&d);
    let out = d.join("run");
    let no_fonts = d.join("no-fonts");
    let o = common::railmill_without_fonts(
        &[
            "simulate",
            "--scenario",
            sc.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &no_fonts,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let stem = out.join("paper-sim-fdafc");
    let (csv, mcap) = (stem.with_extension("csv"), stem.with_extension("mcap"));
    let png = std::fs::read(out.join("paper-sim-fdafc-forces.png")).expect("the run's figure");
    assert!(common::png_dpi_and_width(&png).1 >= 1800);
    assert!(out.join("paper-sim-fdafc-forces.svg").is_file());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["trace_rate_hz"], 100.0, "{summary}");
    let header = std::fs::read_to_string(&csv).unwrap();
    let header = header.lines().next().unwrap();
    for c in [
        "m_d_kg",
        "c_d_n_s_per_m",
        "k_d_n_per_m",
        "k_hat_n_per_mm",
        "feed_correction",
    ] {
        assert!(header.contains(c), "{header}");
    }
    // plot: the CSV to a named stem, the MCAP beside itself
    let o = common::railmill_without_fonts(
        &[
            "plot",
            csv.to_str().unwrap(),
            "--out",
            d.join("from-csv").to_str().unwrap(),
        ],
        &no_fonts,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(d.join("from-csv.png").is_file() && d.join("from-csv.svg").is_file());
    let o = common::railmill_without_fonts(&["--json", "plot", mcap.to_str().unwrap()], &no_fonts);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["kind"], "trace", "{v}");
    assert!(out.join("paper-sim-fdafc-plot.png").is_file());
    // not a trace nor a log: said so
    let o = railmill(&["plot", out.join("summary.json").to_str().unwrap()]);
    assert_named_error(&o, &["not a railmill cell log"]);
    // the independent reader
    let Some(py) = common::peers_python() else {
        return;
    };
    let script = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scripts/peers/mcap_check.py");
    let o = Command::new(py)
        .arg(script)
        .arg(&mcap)
        .arg(&csv)
        .arg("/controller,/pass,/references,/tool,/wrench,/wrench/true")
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&o.stdout);
    eprintln!("mcap_check: {report}");
    assert!(o.status.success(), "{report}{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_str(report.trim()).unwrap();
    assert!(r["rows"].as_u64().unwrap() > 100, "{r}");
}

#[test]
fn rail_show_refuses_what_it_would_ignore_or_not_survive() {
    // --step-mm was ignored next to --at
    let o = railmill(&["rail", "show", "--at", "5", "--step-mm", "3"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("cannot be used with"), "{}", stderr(&o));
    // a tiny step asked for 2·10⁹ samples (tens of GB) before printing any
    assert_named_error(
        &railmill(&["rail", "show", "--step-mm", "0.000001"]),
        &["--step-mm 0.000001", "at most 1000000"],
    );
}

#[test]
fn a_bad_rail_in_a_cell_file_names_the_cell_file() {
    let d = tmpdir("cellrail");
    let text = String::from_utf8(railmill(&["presets", "print", "cell/loopback-emulators"]).stdout)
        .unwrap()
        .replace("edge = \"paper-sim-cosim\"", "edge = \"no-such-rail\"");
    let f = d.join("my-cell.toml");
    std::fs::write(&f, text).unwrap();
    assert_named_error(
        &railmill(&["run", f.to_str().unwrap(), "--seconds", "1"]),
        &["my-cell.toml", "rail.edge", "no-such-rail", "paper-sim"],
    );
}

#[test]
fn a_log_into_a_missing_folder_is_refused_before_connecting() {
    // it was found only after the sensor and robot links were opened (here: no emulator
    // running, so the user saw "calibration query … Connection refused" instead)
    let o = railmill(&[
        "run",
        "loopback-emulators",
        "--seconds",
        "1",
        "--log",
        "/nonexistent-railmill-dir/pass.bin",
    ]);
    assert_named_error(
        &o,
        &["--log /nonexistent-railmill-dir/pass.bin", "does not exist"],
    );
    assert!(!stderr(&o).contains("calibration"), "{}", stderr(&o));
}

#[test]
fn an_emulator_port_in_use_is_named() {
    // "Address already in use (os error 98)" named no address
    let taken = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let o = railmill(&[
        "emulate",
        "ft-sensor",
        "--force",
        "0,0,1",
        "--rdt-port",
        &port,
        "--calib-port",
        "0",
        "--http-port",
        "0",
        "--seconds",
        "0.2",
    ]);
    assert_named_error(&o, &[&format!("RDT udp 127.0.0.1:{port}"), "--rdt-port"]);
    let bind = format!("127.0.0.1:{port}");
    let o = railmill(&["emulate", "robot-rsi", "--bind", &bind, "--seconds", "0.2"]);
    assert_named_error(&o, &[&format!("udp {bind} (--bind)")]);
}

#[test]
fn a_sweep_grid_is_checked_before_it_is_built() {
    // 10^9 points were built in memory (the command never answered); a key varied twice
    // ran the later grid twice over, the earlier one silently lost
    assert_named_error(
        &railmill(&[
            "sweep",
            "--vary",
            "duration_s=1:2:1000",
            "--vary",
            "sensor.noise_sd_n=0:1:1000",
            "--vary",
            "plant.servo_damping_ratio=0.5:1:1000",
        ]),
        &["1000000000 points", "duration_s × 1000", "at most 10000"],
    );
    assert_named_error(
        &railmill(&[
            "sweep",
            "--vary",
            "duration_s=1:2:2",
            "--vary",
            "duration_s*=3:4:2",
        ]),
        &["`duration_s` is varied twice"],
    );
}

#[test]
fn rail_plot_into_a_folder_writes_inside_it() {
    // `--out FOLDER` wrote FOLDER.png and FOLDER.svg beside the folder
    let d = tmpdir("plot");
    let folder = d.join("plots");
    std::fs::create_dir_all(&folder).unwrap();
    let o = railmill(&[
        "--json",
        "rail",
        "plot",
        "--samples",
        "50",
        "--out",
        folder.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let png = std::fs::read(folder.join("rail.png")).expect("rail.png in the folder");
    assert_eq!(&png[1..4], b"PNG");
    assert!(
        std::fs::read_to_string(folder.join("rail.svg"))
            .unwrap()
            .contains("<svg")
    );
    assert_eq!(v["png"], folder.join("rail.png").to_str().unwrap());
    assert!(!d.join("plots.png").exists());
    // a missing folder is named before anything is drawn
    let missing = d.join("no-such-folder").join("rail");
    assert_named_error(
        &railmill(&["rail", "plot", "--out", missing.to_str().unwrap()]),
        &["no-such-folder", "does not exist"],
    );
}
