//! `railmill run`: the real cell, its loop, its log and its report.

use super::{CellCtrl, RunArgs, build_controller};
use crate::Ctx;
use crate::output::print_json;
use anyhow::{Context, bail};
use nalgebra::Vector3;
use railmill_cell::assemble::CellRail;
use railmill_cell::cell::{LoopConfig, NoSensor, RunReport, log_columns, run_cell};
use railmill_cell::config::{CellConfig, RobotSection, SensorSection};
use railmill_cell::netft::{NetFtDriver, RdtStats};
use railmill_cell::recorder::{Log, LogFormat, Recorder};
use railmill_cell::rsi_driver::RsiDriver;
use railmill_cell::rt::{self, RtOptions};
use railmill_control::CycleStep;
use railmill_control::hw::RobotLink;
use railmill_control::path::TaskPath;
use railmill_robot::{JointVec, RobotWorkspace, forward_kinematics};
use railmill_sim::{CycleRecord, SegmentAccumulator};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The paper's force figures of a cell log, computed as `railmill simulate` computes them
/// (railmill_sim's `SegmentAccumulator`): at each new sensor sample, the reading less the
/// tool's weight (sensor orientation from forward kinematics of the recorded joint state),
/// rotated into the rail's contact frame at the controller's arc length, against the
/// controller's references of that cycle. Only cycles in which the controller ran count.
fn log_force_metrics(log: &Log, rail: &CellRail) -> anyhow::Result<serde_json::Value> {
    // the contact frames the controller used (the registered rail's, where registered)
    let CellRail {
        model,
        path,
        approach,
        ..
    } = rail;
    let approach = *approach;
    let col = |n: &str| log.col(n).with_context(|| format!("log: no column {n}"));
    let (stepped, present, f0) = (col("stepped")?, col("sample_present")?, col("sensor_fx")?);
    let (q0c, sc_, ftr, fnr, feed) = (
        col("q1")?,
        col("s")?,
        col("f_t_ref")?,
        col("f_n_ref")?,
        col("feed_speed")?,
    );
    let mut ws = RobotWorkspace::new(model);
    let r_tool_sensor = (model.flange_to_tool().inverse() * model.flange_to_sensor()).rotation;
    let weight = model.gravity() * model.tool_mass();
    let radius = rail.cutter_radius;
    let mut segs: Vec<SegmentAccumulator> = rail
        .segments
        .iter()
        .map(|g| SegmentAccumulator::new(&g.name, g.from_mm * 1e-3, g.to_mm * 1e-3, radius))
        .collect();
    let mut last = [0.0; 3];
    let dt = rail.facts.control_period_s;
    let mut cycles = 0u64;
    for i in 0..log.rows() {
        let r = log.row(i);
        if r[stepped] != 1.0 {
            continue;
        }
        cycles += 1;
        let s_edge = r[sc_] - approach;
        let new_sample = r[present] == 1.0;
        if new_sample {
            let q = JointVec::<7>::from_column_slice(&r[q0c..q0c + 7]);
            let tool = forward_kinematics(model, &mut ws, &q);
            let r_ws = tool.rotation * r_tool_sensor;
            let f_s = Vector3::new(r[f0], r[f0 + 1], r[f0 + 2]);
            let f = r_ws * f_s - weight;
            let fr = path.sample(r[sc_]);
            last = [-f.dot(&fr.t), -f.dot(&fr.n), f.dot(&fr.b)];
        }
        let rec = CycleRecord {
            s: s_edge,
            new_sample,
            force_tnb: last,
            f_t_ref: r[ftr],
            // The error against the path's nominal reference, the recorded one beside it.
            f_n_ref: path.sample(r[sc_]).f_n_ref,
            f_n_ref_own: r[fnr],
            feed_speed: r[feed],
            ..CycleRecord::default()
        };
        for g in &mut segs {
            g.push(&rec, dt);
        }
    }
    let mut m = serde_json::Map::new();
    for g in segs {
        let x = g.finish();
        if x.samples == 0 {
            continue;
        }
        m.insert(
            x.name.clone(),
            serde_json::json!({
                "tangential_error_n": x.tangential_error_n,
                "normal_error_n": x.normal_error_n,
                "max_tangential_error_n": x.max_tangential_error_n,
                "max_normal_error_n": x.max_normal_error_n,
                "mean_n": x.mean_n, "sd_n": x.sd_n, "p2p_n": x.p2p_n,
                "feed_mean_mm_s": x.feed_mean_mm_s,
                "machining_time_s": x.machining_time_s,
                "samples": x.samples,
            }),
        );
    }
    Ok(serde_json::json!({ "control_cycles": cycles, "segments": m }))
}

/// Runs the loop with the sensor the cell names; returns the report and the RDT counters.
fn drive<C: CycleStep<7>>(
    lc: &LoopConfig,
    sensor: Option<&mut NetFtDriver>,
    robot: &mut RsiDriver,
    ctrl: &mut C,
    rec: Option<&mut Recorder>,
    stop: &std::sync::atomic::AtomicBool,
) -> anyhow::Result<(RunReport, Option<RdtStats>)> {
    Ok(match sensor {
        Some(s) => {
            let r = run_cell(s, robot, ctrl, lc, rec, stop)?;
            (r, Some(*s.stats()))
        }
        None => (run_cell(&mut NoSensor, robot, ctrl, lc, rec, stop)?, None),
    })
}

#[allow(clippy::too_many_arguments)]
fn drive_with_log<C: CycleStep<7>>(
    cfg: &CellConfig,
    text: &str,
    lc: &LoopConfig,
    log_path: Option<&Path>,
    sensor: Option<&mut NetFtDriver>,
    robot: &mut RsiDriver,
    ctrl: &mut C,
    stop: &std::sync::atomic::AtomicBool,
) -> anyhow::Result<(RunReport, Option<RdtStats>)> {
    let mut rec = match log_path {
        Some(p) => {
            let fmt = cfg
                .recorder
                .format
                .unwrap_or_else(|| LogFormat::from_path(p));
            let cols = log_columns::<7>();
            let fe = cfg.recorder.flush_every;
            let mut r = Recorder::with_ring(
                p,
                fmt,
                7,
                text,
                &cols,
                fe,
                cfg.recorder
                    .ring_rows
                    .unwrap_or_else(|| railmill_cell::recorder::default_ring_rows(fe)),
            )?;
            r.set_flush_interval(Duration::from_millis(u64::from(cfg.recorder.flush_ms)));
            Some(r)
        }
        None => None,
    };
    drive(lc, sensor, robot, ctrl, rec.as_mut(), stop)
}

/// One pass of a cell file: its controller against its sensor and robot, as `railmill run`
/// makes it (and `railmill bench rt` over the emulators).
pub(crate) struct Pass {
    pub report: RunReport,
    pub rdt: Option<RdtStats>,
    pub rsi: railmill_cell::rsi_driver::RsiStats,
    pub rail: Option<CellRail>,
}

/// The loop settings of a cell file: `seconds` (else `cell.max_seconds`) bounds the run;
/// `no_rt` drops the real-time scheduling (FIFO, pinning, locking), not the wait.
pub(crate) fn loop_config(cfg: &CellConfig, seconds: Option<f64>, no_rt: bool) -> LoopConfig {
    let seconds = seconds.or(cfg.cell.max_seconds);
    LoopConfig {
        period_s: cfg.cell.period_s,
        watchdogs: cfg.watchdogs.clone(),
        rt: if no_rt {
            RtOptions {
                lock_memory: false,
                fifo_priority: None,
                cpu: None,
                require: false,
                ..cfg.rt.clone()
            }
        } else {
            cfg.rt.clone()
        },
        max_cycles: seconds.map(|s| (s / cfg.cell.period_s).round() as u64),
        sensor_watchdog: !matches!(cfg.sensor, SensorSection::None),
    }
}

/// The lines of the log header that say what the loop runs with (TOML comments in the log's
/// copy of the cell file).
fn rt_header(lc: &LoopConfig, g: &railmill_cell::rt::RtGranted) -> String {
    let mut h = format!(
        "# written by railmill run: real time granted: {}; wait {} (spin margin {} µs)\n",
        g.summary(),
        lc.rt.wait.name(),
        lc.rt.spin_margin_us
    );
    for w in &g.warnings {
        h.push_str(&format!("# real time refused: {w}\n"));
    }
    h
}

/// Runs one pass: real time probed (refused + `rt.require` is an error before any link is
/// opened; refusals are printed to stderr unless `quiet`), the rail built, the links opened,
/// the controller built at the robot's first posture, the loop run with the log.
pub(crate) fn pass(
    cfg: &CellConfig,
    text: &str,
    origin: &str,
    lc: &LoopConfig,
    log_path: Option<&Path>,
    stop: &std::sync::atomic::AtomicBool,
    quiet: bool,
) -> anyhow::Result<Pass> {
    let probe = rt::probe(&lc.rt);
    if lc.rt.require && !probe.complete() {
        bail!(
            "{origin}: rt.require = true and real time was refused: {}",
            probe.warnings.join("; ")
        );
    }
    if !quiet {
        for w in &probe.warnings {
            eprintln!("warning: {w}");
        }
    }
    // the rail (and its registration) is checked before any link is opened
    let rail = CellRail::from_config(cfg).with_context(|| format!("cell {origin}"))?;
    let epoch = Instant::now();
    let mut sensor = match &cfg.sensor {
        SensorSection::Netft(nc) => {
            let mut s = NetFtDriver::connect(nc)?;
            s.set_epoch(epoch);
            Some(s)
        }
        SensorSection::None => None,
    };
    let RobotSection::Rsi(rc) = &cfg.robot;
    let mut robot = RsiDriver::bind(rc)?;
    robot.set_epoch(epoch);
    // The controller is built where the robot is: wait for its first telegram (the robot
    // emulator, like a controller before its first answer, does not count this as late).
    if !robot.wait_frame(Duration::from_secs(5))? {
        bail!(
            "no RSI telegram from the robot on {} within 5 s (is the robot program, or `railmill emulate cell`, running?)",
            rc.listen
        );
    }
    let q0 = robot.read_state()?.q;
    let mut ctrl = build_controller(rail.as_ref(), &q0)?;
    // the log's copy of the cell file records where the controller was built (for replay)
    // and what real time the loop was granted
    let q0s: Vec<String> = q0.iter().map(|v| format!("{v:?}")).collect();
    let text = format!(
        "{text}\n{}# written by railmill run: the posture the controller was built at\n[start]\nq0 = [{}]\n",
        rt_header(lc, &probe),
        q0s.join(", ")
    );
    let (report, rdt) = match &mut ctrl {
        CellCtrl::Hold(c) => drive_with_log(
            cfg,
            &text,
            lc,
            log_path,
            sensor.as_mut(),
            &mut robot,
            c.as_mut(),
            stop,
        )?,
        CellCtrl::Cycle(c) => drive_with_log(
            cfg,
            &text,
            lc,
            log_path,
            sensor.as_mut(),
            &mut robot,
            c.as_mut(),
            stop,
        )?,
    };
    if !quiet && report.granted.warnings != probe.warnings {
        for w in &report.granted.warnings {
            eprintln!("warning: the loop thread: {w}");
        }
    }
    Ok(Pass {
        report,
        rdt,
        rsi: *robot.stats(),
        rail,
    })
}

pub fn run(ctx: Ctx, a: RunArgs) -> anyhow::Result<()> {
    let (cfg, text) = CellConfig::load(&a.cell)?;
    if cfg.start.is_some() {
        bail!(
            "{}: [start] is written by railmill run into the log's copy of the cell file; remove it",
            a.cell
        );
    }
    let stop =
        railmill_cell::signals::stop_on_signals().context("installing SIGINT/SIGTERM handlers")?;
    if let Some(s) = a.seconds.or(cfg.cell.max_seconds) {
        if !(s.is_finite() && s > 0.0) {
            bail!("--seconds {s}: must be > 0");
        }
    }
    let lc = loop_config(&cfg, a.seconds, a.no_rt);
    let log_path = a
        .log
        .clone()
        .or(cfg.recorder.path.clone().map(PathBuf::from));
    // the log's folder is checked before any link is opened (the log itself is opened once
    // the controller is built)
    if let Some(p) = &log_path {
        check_log_folder(p, a.log.is_some())?;
    }
    // progress on a terminal: the wall time against --seconds, from a thread of its own that
    // only reads the clock (the loop is not touched)
    let seconds = a.seconds.or(cfg.cell.max_seconds);
    let pb = crate::output::progress(
        ctx,
        seconds.map(|s| (s * 10.0).round() as u64),
        &format!("cell {} (Ctrl-C stops safely)", cfg.cell.name),
    );
    let running = std::sync::atomic::AtomicBool::new(true);
    let passed = std::thread::scope(|scope| {
        scope.spawn(|| {
            let t0 = Instant::now();
            while running.load(std::sync::atomic::Ordering::Relaxed) {
                pb.set_position((t0.elapsed().as_secs_f64() * 10.0) as u64);
                pb.tick();
                std::thread::sleep(Duration::from_millis(100));
            }
            pb.finish_and_clear();
        });
        let r = pass(
            &cfg,
            &text,
            &a.cell,
            &lc,
            log_path.as_deref(),
            &stop,
            ctx.json,
        );
        running.store(false, std::sync::atomic::Ordering::Relaxed);
        r
    });
    let Pass {
        report,
        rdt: sensor_stats,
        rsi: rs,
        rail,
    } = passed?;
    let metrics = match (&rail, &log_path) {
        (Some(r), Some(p)) => Some(log_force_metrics(&Log::read(p)?, r)?),
        _ => None,
    };
    // The report is printed before the end reason is judged, and a failed print (stdout
    // closed) never hides a fault stop: the stop's error wins.
    let run = RunOutcome {
        report,
        rdt: sensor_stats,
        rsi: rs,
        log_path,
        metrics,
    };
    let printed = print_run(ctx, &cfg, &run);
    judge_end(&cfg, &run, printed)
}

/// What one `railmill run` produced, for its report.
struct RunOutcome {
    report: RunReport,
    rdt: Option<RdtStats>,
    rsi: railmill_cell::rsi_driver::RsiStats,
    log_path: Option<PathBuf>,
    metrics: Option<serde_json::Value>,
}

/// Prints the run's report (JSON or text).
fn print_run(ctx: Ctx, cfg: &CellConfig, run: &RunOutcome) -> anyhow::Result<()> {
    let RunOutcome {
        report,
        rdt: sensor_stats,
        rsi: rs,
        log_path,
        metrics,
    } = run;
    if ctx.json {
        print_json(&serde_json::json!({
            "cell": cfg.cell.name, "controller": cfg.controller.kind,
            "report": report, "rdt": sensor_stats, "rsi": rs,
            "log": log_path.as_ref().map(|p| p.display().to_string()),
            "metrics": metrics,
        }))?;
    } else {
        outln!(
            "cell {} ({}): {:?} after {} cycles ({:.2} s)",
            cfg.cell.name,
            cfg.controller.kind,
            report.reason,
            report.cycles,
            report.seconds
        );
        outln!(
            "  real time: {}; wait {} (spin margin {} µs), loop thread CPU {:.1} %",
            report.granted.summary(),
            report.wait.name(),
            report.spin_margin_us,
            report.cpu_percent
        );
        outln!(
            "  wake-up p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs; answer (telegram in → answer out) p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs",
            report.latency.p50_us,
            report.latency.p99_us,
            report.latency.p999_us,
            report.latency.max_us,
            report.answer.p50_us,
            report.answer.p99_us,
            report.answer.p999_us,
            report.answer.max_us
        );
        outln!(
            "  exec p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs; period p50 {:.1} µs, max {:.1} µs",
            report.exec.p50_us,
            report.exec.p99_us,
            report.exec.max_us,
            report.period.p50_us,
            report.period.max_us
        );
        outln!(
            "  RSI: {} telegrams, {} replies, {} malformed, {} foreign, {} unanswered, robot Delay {}",
            rs.telegrams,
            rs.replies,
            rs.malformed,
            rs.foreign,
            rs.unanswered,
            rs.robot_delay
        );
        if let Some(s) = sensor_stats {
            outln!(
                "  RDT: {} records, {} lost, {} malformed, {} foreign, {} non-zero status",
                s.records,
                s.lost,
                s.malformed,
                s.foreign,
                s.status_nonzero
            );
        }
        outln!("  stale-sensor events {}", report.stale_events);
        if let Some(p) = &log_path {
            outln!(
                "  log {} ({} rows, {} dropped; a crash loses at most {} rows)",
                p.display(),
                report.log_rows,
                report.log_rows_dropped,
                report.log_max_rows_lost_on_crash
            );
        }
        if let Some(m) = metrics.as_ref().and_then(|m| m["segments"].as_object()) {
            for (name, v) in m {
                outln!(
                    "  segment {name}: mean |F_t − f_dt| {:.2} N, mean |F_n − F_dd| {:.2} N, mean |F| {:.2} N ({} samples)",
                    v["tangential_error_n"].as_f64().unwrap_or(f64::NAN),
                    v["normal_error_n"].as_f64().unwrap_or(f64::NAN),
                    v["mean_n"].as_f64().unwrap_or(f64::NAN),
                    v["samples"]
                );
            }
        }
    }
    Ok(())
}

/// The run's end: an interrupt or a fault stop is an error (after the report was printed),
/// otherwise the print's result.
fn judge_end(
    cfg: &CellConfig,
    run: &RunOutcome,
    printed: anyhow::Result<()>,
) -> anyhow::Result<()> {
    let (report, log_path) = (&run.report, &run.log_path);
    match report.reason {
        railmill_cell::cell::EndReason::Interrupted => {
            printed?;
            bail!(
                "interrupted (SIGINT/SIGTERM) after {} cycles ({:.2} s): the loop finished its cycle and safe-stopped{}",
                report.cycles,
                report.seconds,
                log_path
                    .as_ref()
                    .map(|p| format!(
                        "; the log {} is kept ({} rows)",
                        p.display(),
                        report.log_rows
                    ))
                    .unwrap_or_default()
            )
        }
        railmill_cell::cell::EndReason::SensorStale => {
            bail!("stopped: sensor stale (the controller ramped the feed down and retracted)")
        }
        railmill_cell::cell::EndReason::SafetyFault => {
            bail!("stopped: a safety fault of the controller (its reaction completed)")
        }
        railmill_cell::cell::EndReason::RobotLate => {
            bail!(
                "stopped: robot telegrams late past {} ms",
                cfg.watchdogs.robot_late_budget_ms
            )
        }
        _ => printed,
    }
}

/// The folder a run's log goes into must exist and be a folder, and the log path must not
/// be one: checked before any link is opened, so a typo does not cost a connection.
fn check_log_folder(p: &Path, from_flag: bool) -> anyhow::Result<()> {
    let what = if from_flag { "--log" } else { "recorder.path" };
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        bail!(
            "{what} {}: the folder {} does not exist or is not a folder",
            p.display(),
            dir.display()
        );
    }
    if p.is_dir() {
        bail!("{what} {}: is a folder, not a log file", p.display());
    }
    Ok(())
}
