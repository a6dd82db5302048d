//! `railmill run` against `railmill emulate cell` on 127.0.0.1 (both real protocols: KUKA RSI
//! and ATI Net F/T RDT, the simulated cell of railmill-sim behind them): a 10 s machining pass
//! whose force tracking matches the same pass in `railmill simulate` (same scenario, same
//! controller, the control period the cell's 4 ms), and whose log replays bit-identically.
//!
//! Every process the test starts is killed when its guard drops (also when an assertion
//! fails), and every wait is bounded.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::common;
use common::BIN;

/// A child process killed and reaped on drop.
struct Guard(Option<Child>);
impl Guard {
    fn spawn(args: &[&str]) -> Self {
        let c = Command::new(BIN)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("railmill starts");
        Self(Some(c))
    }
    /// Waits at most `limit` for the process to end by itself; kills it past that.
    /// Returns (exited in time and successfully, stdout, stderr).
    fn wait(mut self, limit: Duration) -> (bool, String, String) {
        let mut c = self.0.take().expect("child");
        let end = Instant::now() + limit;
        let mut ok = false;
        loop {
            match c.try_wait() {
                Ok(Some(st)) => {
                    ok = st.success();
                    break;
                }
                Ok(None) if Instant::now() < end => std::thread::sleep(Duration::from_millis(50)),
                _ => {
                    let _ = c.kill();
                    let _ = c.wait();
                    break;
                }
            }
        }
        let mut out = String::new();
        let mut err = String::new();
        if let Some(mut o) = c.stdout.take() {
            let _ = o.read_to_string(&mut out);
        }
        if let Some(mut e) = c.stderr.take() {
            let _ = e.read_to_string(&mut err);
        }
        (ok, out, err)
    }
}
impl Drop for Guard {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn tmpdir(name: &str) -> PathBuf {
    common::tmpdir("cell-cli", name)
}

fn free_udp() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}
fn free_tcp() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The paper-sim scenario at the cell's 4 ms control period (250 Hz), the physics step kept
/// (20 sub-steps, the arm at 1 kHz), the sensor at the control rate, cut to 10 s.
fn scenario_250hz(dir: &Path) -> PathBuf {
    let out = Command::new(BIN)
        .args(["presets", "print", "scenario/paper-sim"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let n = text.matches("rate_hz = 1000.0").count();
    assert_eq!(n, 2, "sensor and control rates of the preset");
    let text = text
        .replace("rate_hz = 1000.0", "rate_hz = 250.0")
        .replace("substeps = 5", "substeps = 20")
        .replace("arm_substeps = 1", "arm_substeps = 4")
        .replace("duration_s = 600.0", "duration_s = 10.0")
        // the controller parameters the cell file (loopback-emulators) gives the cell
        .replace("params = \"tuned\"", "params = \"paper\"");
    assert!(text.contains("substeps = 20") && text.contains("arm_substeps = 4"));
    assert!(
        text.contains("params = \"paper\""),
        "the preset's control.params"
    );
    // the part of segment A after the entry transient (the entry is over by ~6 mm)
    let text = format!("{text}\n[[segments]]\nname = \"steady\"\nfrom_mm = 10.0\nto_mm = 60.0\n");
    let p = dir.join("paper-sim-250hz.toml");
    std::fs::write(&p, text).unwrap();
    p
}

struct Ports {
    rsi: u16,
    rdt: u16,
    calib: u16,
}

/// The cell's rail for the scenario of [`scenario_250hz`]: the scenario's calibrated contact
/// (the rail preset `paper-sim-cosim`) with its segment A split into the entry (0-10 mm) and
/// the same "steady" segment (a rail's segments follow each other without overlapping).
fn rail_250hz(dir: &Path) -> PathBuf {
    let out = Command::new(BIN)
        .args(["presets", "print", "rail/paper-sim-cosim"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let a = "  { name = \"A\", from_mm = 0.0, to_mm = 60.0, what = \"entry: free space to contact, minimal force\" },\n";
    assert!(text.contains(a), "the preset's segment A");
    let text = text.replace(
        a,
        "  { name = \"entry\", from_mm = 0.0, to_mm = 10.0 },\n  { name = \"steady\", from_mm = 10.0, to_mm = 60.0 },\n",
    );
    let p = dir.join("paper-sim-cosim-steady.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn cell_file(dir: &Path, sc: &Path, ports: &Ports, kind: &str) -> PathBuf {
    let _ = sc; // the emulator's scenario; the cell names its rail
    let rail = rail_250hz(dir);
    let text = format!(
        r#"[cell]
name = "cell-cli-test"
period_s = 0.004

[rt]
lock_memory = false
fifo_priority = 50

[sensor]
driver = "netft"
address = "127.0.0.1"
rdt_port = {rdt}
calib_port = {calib}
bind = "127.0.0.1:0"
query_calibration = true

[robot]
driver = "rsi"
listen = "127.0.0.1:{rsi}"
robot_address = "127.0.0.1"
mode = "absolute"

[controller]
kind = "{kind}"
params = "paper"

[rail]
edge = "{rail}"

[watchdogs]
sensor_stale_periods = 25
robot_late_budget_ms = 40.0
"#,
        rdt = ports.rdt,
        calib = ports.calib,
        rsi = ports.rsi,
        rail = rail.display(),
    );
    let p = dir.join(format!("cell-{kind}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn emulator(ports: &Ports, sc: &Path, seconds: f64) -> Guard {
    Guard::spawn(&[
        "--json",
        "emulate",
        "cell",
        "--sensor",
        &format!("127.0.0.1:{}", ports.rsi),
        "--rdt-port",
        &ports.rdt.to_string(),
        "--calib-port",
        &ports.calib.to_string(),
        "--http-port",
        "0",
        "--scenario",
        sc.to_str().unwrap(),
        "--seconds",
        &seconds.to_string(),
    ])
}

fn json(s: &str) -> serde_json::Value {
    serde_json::from_str(s).unwrap_or_else(|e| panic!("not JSON ({e}): {s}"))
}

fn f(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64()
        .unwrap_or_else(|| panic!("no number {k} in {v}"))
}

/// One pass through the protocols; returns the run's JSON (None if the run failed) and its
/// stderr.
fn cell_pass(dir: &Path, sc: &Path, kind: &str, log: &Path) -> (Option<serde_json::Value>, String) {
    let ports = Ports {
        rsi: free_udp(),
        rdt: free_udp(),
        calib: free_tcp(),
    };
    let cell = cell_file(dir, sc, &ports, kind);
    // the emulator outlives the run by a margin; both are bounded and killed on drop
    let emu = emulator(&ports, sc, 30.0);
    std::thread::sleep(Duration::from_millis(700));
    let run = Guard::spawn(&[
        "--json",
        "run",
        cell.to_str().unwrap(),
        "--seconds",
        "10",
        "--log",
        log.to_str().unwrap(),
    ]);
    let (ok, out, err) = run.wait(Duration::from_secs(60));
    // stop the emulator now (SIGKILL is fine: it holds no state anyone needs)
    drop(emu);
    let v = if ok { Some(json(&out)) } else { None };
    (v, err)
}

fn simulate(sc: &Path, kind: &str) -> serde_json::Value {
    let sim = Guard::spawn(&[
        "--json",
        "simulate",
        "--scenario",
        sc.to_str().unwrap(),
        "--controller",
        kind,
    ]);
    let (ok, out, err) = sim.wait(Duration::from_secs(120));
    assert!(ok, "simulate failed: {err}");
    json(&out)
}

/// The tolerance of the match (see the test's doc comment), relative to the simulated
/// figure: the tracking errors (sensitive to the extra delay and jitter of the real
/// protocols) within 20 %, the mean resultant force within 5 %; a 0.1 N floor.
const REL_TOL_ERROR: f64 = 0.20;
const REL_TOL_MEAN: f64 = 0.05;
const ABS_TOL_N: f64 = 0.1;

fn tolerance(key: &str, sim: f64) -> f64 {
    let rel = if key == "mean_n" {
        REL_TOL_MEAN
    } else {
        REL_TOL_ERROR
    };
    (rel * sim.abs()).max(ABS_TOL_N)
}

/// `run` + `emulate cell` for a 10 s FDAFC pass (segment A, the entry of the edge) against
/// the same pass in `simulate`. The figures compared are the paper's force-tracking measures
/// (mean |F_t − f_dt|, mean |F_n − F_dd|, mean resultant |F| at the sensor rate), computed by
/// the same accumulator from the same kind of data (the sensor's samples less the tool
/// weight, in the contact frame).
///
/// Tolerance: the errors within 20 %, the mean force within 5 % of the simulated figure
/// (0.1 N floor), on the steady part of segment A; measured at load average 11-12 (three
/// passes): the tangential error −2 … +14 %, the normal −1 … +5 %, the mean force −0.5 … −0.1 %.
/// What differs between the two
/// worlds is timing and what RSI carries, not the controller: (1) the F/T emulator streams on
/// its own 1 kHz wall clock while the plant advances per RSI telegram, so in most cycles the
/// loop sees the wrench one 4 ms cycle later than the simulator does, and on a shared 2-core
/// machine the threads are descheduled now and then (a late answer is a held correction: the
/// robot keeps the last one for that cycle); (2) RSI carries positions only: the robot computes
/// its own feed-forward without the contact force, and the controller's joint velocity is a
/// difference of reported positions instead of the plant's state. Extra delay in a force loop
/// raises the tracking error somewhat, so the error figures are the sensitive ones; the mean
/// force hardly moves. Measured figures are in docs/cell.md.
#[test]
fn a_10_s_pass_through_the_protocols_matches_simulate_and_replays() {
    let _serial = common::serial();
    let dir = tmpdir("pass");
    let sc = scenario_250hz(&dir);
    let log = dir.join("pass.bin");
    let sim = simulate(&sc, "fdafc");
    assert!((f(&sim, "sim_time_s") - 10.0).abs() < 0.01, "{sim}");
    let s = sim["segments"]["steady"].clone();
    let sa = sim["segments"]["A"].clone();
    // the pass really cut: a resultant force of tens of N
    assert!(f(&s, "mean_n") > 10.0, "{s}");
    // Compared: the steady part of segment A (10-60 mm of edge). Segment A as a whole is
    // dominated by the entry transient, and FDAFC's entry is chaotic in the small: in
    // `railmill simulate` itself seeds 3, 6, 7 of 8 end with a normal-force error of 8.5-9.4 N
    // over A against 1.2-1.5 N for the others, and seed 3 changes outcome when the 0.2 N
    // sensor noise is turned off; the cell pass's noise and timing are a different draw, so
    // its entry is too (segment A's figures are printed, not compared).
    // At most two passes: one retry, reported loudly, for a run the machine starved (RSI
    // break-off) or a pass whose figures miss; two misses in a row fail.
    let mut misses = Vec::new();
    for attempt in 1..=2 {
        let (v, err) = cell_pass(&dir, &sc, "fdafc", &log);
        let Some(run) = v else {
            misses.push(format!("attempt {attempt}: the run failed: {err}"));
            eprintln!("!!!!! {}", misses.last().unwrap());
            continue;
        };
        let rep = &run["report"];
        assert_eq!(rep["reason"], "CycleLimit", "{run}");
        assert_eq!(f(rep, "run_cycles"), 2500.0, "{run}");
        assert_eq!(f(rep, "stale_events"), 0.0, "{run}");
        assert_eq!(f(&run["rdt"], "lost"), 0.0, "{run}");
        assert_eq!(f(&run["rsi"], "malformed"), 0.0, "{run}");
        // the default wait is the hybrid one; every answered telegram's wake-up and answer
        // latency were measured (the answer leaves after the telegram was read)
        assert_eq!(rep["wait"], "hybrid", "{run}");
        assert!(f(&rep["answer"], "count") >= 2500.0, "{run}");
        assert!(
            f(&rep["answer"], "p50_us") > f(&rep["latency"], "p50_us"),
            "{run}"
        );
        // the log header says what real time the loop was granted
        let head = std::fs::read(&log).unwrap();
        let head = String::from_utf8_lossy(&head[..head.len().min(16_384)]);
        assert!(
            head.contains("# written by railmill run: real time granted: SCHED_"),
            "{head}"
        );
        let c = run["metrics"]["segments"]["steady"].clone();
        let ce = &run["metrics"]["segments"]["entry"];
        eprintln!("cell entry (0-10 mm): {ce}\nsim  A: {sa}\ncell steady: {c}\nsim  steady: {s}");
        assert!(
            c.is_object(),
            "no steady segment in the run's metrics: {run}"
        );
        assert!(f(&c, "samples") > 1500.0, "{c}");
        // the log replays bit-identically, whatever the figures
        let out = Command::new(BIN)
            .args(["--json", "replay", log.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let r = json(&String::from_utf8_lossy(&out.stdout));
        assert_eq!(r["replay"]["bit_identical"], true, "{r}");
        assert_eq!(f(&r["replay"], "stepped"), 2500.0, "{r}");
        assert_eq!(r["partial_last_row_dropped"], false, "{r}");
        // a log whose writing was cut short inside its last row replays the complete rows
        // and says so
        let cut = log.with_extension("cut.bin");
        let bytes = std::fs::read(&log).unwrap();
        std::fs::write(&cut, &bytes[..bytes.len() - 3]).unwrap();
        let out = Command::new(BIN)
            .args(["--json", "replay", cut.to_str().unwrap()])
            .output()
            .unwrap();
        let rc = json(&String::from_utf8_lossy(&out.stdout));
        assert!(out.status.success(), "{rc}");
        assert_eq!(rc["partial_last_row_dropped"], true, "{rc}");
        assert_eq!(rc["replay"]["bit_identical"], true, "{rc}");
        assert_eq!(
            f(&rc["replay"], "rows") + 1.0,
            f(&r["replay"], "rows"),
            "{rc}"
        );
        let off: Vec<String> = ["tangential_error_n", "normal_error_n", "mean_n"]
            .iter()
            .filter_map(|k| {
                let (cv, sv) = (f(&c, k), f(&s, k));
                ((cv - sv).abs() > tolerance(k, sv)).then(|| {
                    format!(
                        "{k}: cell {cv:.3} vs simulate {sv:.3} (tolerance {:.3} N)",
                        tolerance(k, sv)
                    )
                })
            })
            .collect();
        if off.is_empty() {
            return;
        }
        misses.push(format!("attempt {attempt}: {}", off.join("; ")));
        eprintln!("!!!!! the pass missed simulate: {}", misses.last().unwrap());
    }
    panic!("two passes missed: {misses:#?}");
}

fn run_quick(args: &[&str]) -> (bool, String) {
    let (ok, _out, err) = Guard::spawn(args).wait(Duration::from_secs(30));
    (ok, err)
}

/// Bad cell files and arguments: non-zero exit, an error naming the key and what is allowed,
/// before any link is opened (no emulator runs here).
#[test]
fn bad_cell_files_and_arguments_are_named_errors() {
    let dir = tmpdir("errors");
    let sc = scenario_250hz(&dir);
    let ports = Ports {
        rsi: free_udp(),
        rdt: free_udp(),
        calib: free_tcp(),
    };
    let good = std::fs::read_to_string(cell_file(&dir, &sc, &ports, "fdafc")).unwrap();
    let write = |name: &str, text: String| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let p = write(
        "kind.toml",
        good.replace("kind = \"fdafc\"", "kind = \"pid\""),
    );
    let (ok, err) = run_quick(&["run", p.to_str().unwrap()]);
    assert!(
        !ok && err.contains("controller.kind = \"pid\"") && err.contains("fdafc-normal"),
        "{err}"
    );
    let rail = rail_250hz(&dir);
    let p = write(
        "norail.toml",
        good.replace("[rail]", "")
            .replace(&format!("edge = \"{}\"", rail.display()), ""),
    );
    let (ok, err) = run_quick(&["run", p.to_str().unwrap()]);
    assert!(!ok && err.contains("needs a [rail] section"), "{err}");
    let p = write(
        "badrail.toml",
        good.replace(&rail.display().to_string(), "/nonexistent/rail.toml"),
    );
    let (ok, err) = run_quick(&["run", p.to_str().unwrap()]);
    assert!(!ok && err.contains("rail.edge"), "{err}");
    // a cell names its rail, not a scenario: refused with what to write
    let p = write(
        "scenario.toml",
        good.replace(
            &format!("edge = \"{}\"", rail.display()),
            "scenario = \"paper-sim\"",
        ),
    );
    let (ok, err) = run_quick(&["run", p.to_str().unwrap()]);
    assert!(!ok && err.contains("edge = \"paper-sim-cosim\""), "{err}");
    let p = write("start.toml", format!("{good}\n[start]\nq0 = [0.0]\n"));
    let (ok, err) = run_quick(&["run", p.to_str().unwrap()]);
    assert!(
        !ok && err.contains("[start] is written by railmill run"),
        "{err}"
    );
    let reg = |a: &str, b: &str| {
        good.replace(
            "[rail]",
            &format!("[rail.registration]\nedge_start_m = {a}\nedge_point_m = {b}\n[rail]"),
        )
    };
    // (a sub-table before its parent is valid TOML; the parent's keys follow)
    let p = write("reg_nan.toml", reg("[1.0, 0.0, 1.0]", "[1.5, nan, 1.0]"));
    let (ok, err) = run_quick(&["run", p.to_str().unwrap()]);
    assert!(
        !ok && err.contains("rail.registration.edge_point_m") && err.contains("finite"),
        "{err}"
    );
    let p = write("reg_short.toml", reg("[1.0, 0.0, 1.0]", "[1.02, 0.0, 1.0]"));
    let (ok, err) = run_quick(&["run", p.to_str().unwrap()]);
    assert!(
        !ok && err.contains("0.0200 m apart") && err.contains("allowed 0.1..="),
        "{err}"
    );
    let p = write("reg_turn.toml", reg("[1.0, 0.0, 1.0]", "[1.0, 0.5, 1.0]"));
    let (ok, err) = run_quick(&["run", p.to_str().unwrap()]);
    assert!(
        !ok && err.contains("turns") && err.contains("≤ 20°"),
        "{err}"
    );
    let p = write(
        "reg_key.toml",
        reg("[1.0, 0.0, 1.0]", "[1.5, 0.0, 1.0]\nedge_end_m = [0, 0, 0]"),
    );
    let (ok, err) = run_quick(&["run", p.to_str().unwrap()]);
    assert!(!ok && err.contains("edge_end_m"), "{err}");
    let (ok, err) = run_quick(&["emulate", "robot-rsi", "--cycle-ms", "0", "--seconds", "1"]);
    assert!(!ok && err.contains("--cycle-ms 0"), "{err}");
    let (ok, err) = run_quick(&["emulate", "cell", "--scenario", "nope", "--seconds", "1"]);
    assert!(!ok && err.contains("--scenario \"nope\""), "{err}");
}

/// A rail registered somewhere the robot's tool is not: `run` connects, reads where the robot
/// is, and refuses to build the controller, naming the distance and the registration. (The
/// scenario's rail frame is the model's world frame: its path starts at the origin, where the
/// model's home tool point is; this registration lays the edge 50 mm to the side of it.)
#[test]
fn a_registered_rail_away_from_the_tool_is_refused() {
    let dir = tmpdir("registered");
    let sc = scenario_250hz(&dir);
    let ports = Ports {
        rsi: free_udp(),
        rdt: free_udp(),
        calib: free_tcp(),
    };
    let cell = cell_file(&dir, &sc, &ports, "fdafc");
    let text = std::fs::read_to_string(&cell).unwrap().replace(
        "[watchdogs]",
        "[rail.registration]\nedge_start_m = [0.002, 0.05, 0.0]\nedge_point_m = [0.502, 0.05, 0.0]\n\n[watchdogs]",
    );
    std::fs::write(&cell, text).unwrap();
    let emu = emulator(&ports, &sc, 20.0);
    std::thread::sleep(Duration::from_millis(700));
    let (ok, _out, err) = Guard::spawn(&["run", cell.to_str().unwrap(), "--seconds", "2"])
        .wait(Duration::from_secs(30));
    drop(emu);
    assert!(!ok, "{err}");
    assert!(
        err.contains("50.0")
            && err.contains("mm from the path start")
            && err.contains("[rail.registration]"),
        "{err}"
    );
}

/// `kill -9` of a run in the middle of its pass: the log keeps all but at most 10 of the
/// cycles the loop ran (the cell's promise; the recorder writes what is waiting every
/// `recorder.flush_ms`, 5 ms by default, whatever `flush_every` says: the default 100 for
/// the binary log, 1000, four seconds of cycles, for CSV and MCAP), in all three formats,
/// and the killed log replays bit-identically. The cycles the loop ran are
/// the telegrams the robot emulator got an answer to (in time or late); the log's rows are
/// read back as `replay` reads them (a partial last row does not count).
#[test]
fn a_killed_run_loses_at_most_10_cycles_of_its_log() {
    let _serial = common::serial();
    let dir = tmpdir("kill9");
    let sc = scenario_250hz(&dir);
    for (ext, flush_every) in [("bin", None), ("csv", Some(1000)), ("mcap", Some(1000))] {
        let ports = Ports {
            rsi: free_udp(),
            rdt: free_udp(),
            calib: free_tcp(),
        };
        let cell = cell_file(&dir, &sc, &ports, "fdafc");
        if let Some(n) = flush_every {
            let text = std::fs::read_to_string(&cell).unwrap();
            std::fs::write(&cell, format!("{text}\n[recorder]\nflush_every = {n}\n")).unwrap();
        }
        let log = dir.join(format!("killed.{ext}"));
        let emu = emulator(&ports, &sc, 6.0);
        std::thread::sleep(Duration::from_millis(700));
        let mut run = Guard::spawn(&[
            "--json",
            "run",
            cell.to_str().unwrap(),
            "--seconds",
            "20",
            "--log",
            log.to_str().unwrap(),
        ]);
        // the pass under way: the log growing (its header alone is a few kB)
        let t0 = Instant::now();
        let size = || std::fs::metadata(&log).map(|m| m.len()).unwrap_or(0);
        while size() < 100_000 && t0.elapsed() < Duration::from_secs(15) {
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(size() >= 100_000, "{ext}: the run did not get under way");
        std::thread::sleep(Duration::from_millis(1000));
        let child = run.0.as_mut().expect("run");
        child.kill().expect("SIGKILL"); // Child::kill is SIGKILL on Unix
        let st = child.wait().unwrap();
        assert!(!st.success(), "{st}");
        let (_, out, err) = emu.wait(Duration::from_secs(30));
        let v = json(&out);
        let rsi = &v["robot_rsi"];
        let answered = f(rsi, "accepted") + f(rsi, "stale_answers");
        let l = railmill_cell::recorder::Log::read(&log).expect("the log reads back");
        let rows = l.rows() as f64;
        let lost = answered - rows;
        eprintln!(
            "kill -9 ({ext}): {answered} cycles answered, {rows} rows in the log, {lost} lost (partial last row: {})",
            l.partial_last_row
        );
        assert!(rows > 250.0, "{ext}: {rows} rows: {err}");
        assert!(
            (0.0..=10.0).contains(&lost),
            "{ext}: {lost} cycles lost ({answered} answered, {rows} logged): {v}"
        );
        let out = Command::new(BIN)
            .args(["--json", "replay", log.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let r = json(&String::from_utf8_lossy(&out.stdout));
        assert_eq!(r["replay"]["bit_identical"], true, "{ext}: {r}");
        assert_eq!(f(&r["replay"], "rows"), rows, "{ext}: {r}");
    }
}

/// `rt.require = true` with SCHED_FIFO refused (CAP_SYS_NICE dropped for a root user with
/// `setpriv`; a normal user without an rtprio limit is refused anyway): an error naming the
/// key, before any link is opened.
#[test]
fn refused_real_time_with_rt_require_is_an_error() {
    let dir = tmpdir("require");
    let sc = scenario_250hz(&dir);
    let ports = Ports {
        rsi: free_udp(),
        rdt: free_udp(),
        calib: free_tcp(),
    };
    let text = std::fs::read_to_string(cell_file(&dir, &sc, &ports, "fdafc"))
        .unwrap()
        .replace("[rt]\n", "[rt]\nrequire = true\n");
    let cell = dir.join("require.toml");
    std::fs::write(&cell, text).unwrap();
    let cell = cell.to_str().unwrap();
    // the effective user id, from /proc/self/status ("Uid: real effective saved fs")
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let root = status
        .lines()
        .find_map(|l| l.strip_prefix("Uid:"))
        .and_then(|u| u.split_whitespace().nth(1))
        == Some("0");
    let mut cmd = if root {
        if Command::new("setpriv").arg("--version").output().is_err() {
            eprintln!("SKIPPED: root without setpriv: SCHED_FIFO cannot be refused here");
            return;
        }
        let mut c = Command::new("setpriv");
        c.args(["--bounding-set", "-sys_nice", BIN]);
        c
    } else {
        Command::new(BIN)
    };
    let out = cmd
        .args(["run", cell, "--seconds", "1"])
        .output()
        .expect("runs");
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{e}");
    assert!(
        e.contains("rt.require = true and real time was refused")
            && e.contains("SCHED_FIFO 50 refused"),
        "{e}"
    );
}
