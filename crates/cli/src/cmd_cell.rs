//! `railmill run|emulate|replay`: the real cell, its protocol emulators, offline replay of a
//! cell log.
use crate::Ctx;
use crate::output::print_json;
use anyhow::{Context, bail};
use clap::{Args, Subcommand};
use nalgebra::Vector3;
use railmill_cell::assemble::CellRail;
use railmill_cell::cell::{LoopConfig, NoSensor, RunReport, log_columns, run_cell};
use railmill_cell::config::{CellConfig, RobotSection, SensorSection};
use railmill_cell::emulator::{
    EmulatedPlant, FtEmulator, FtEmulatorConfig, PlantFeed, RecordedFeed, RsiEmulator,
    RsiEmulatorConfig,
};
use railmill_cell::hold::HoldController;
use railmill_cell::netft::{NetFtDriver, RdtStats};
use railmill_cell::recorder::{Log, LogFormat, Recorder};
use railmill_cell::registration::PlacedPath;
use railmill_cell::rsi_driver::RsiDriver;
use railmill_cell::rt::{self, RtOptions};
use railmill_control::hw::{JointCommand, JointState, RobotLink};
use railmill_control::path::TaskPath;
use railmill_control::{ControlCycle, CycleStep};
use railmill_process::RailPath;
use railmill_robot::{JointVec, RobotWorkspace, forward_kinematics};
use railmill_sim::run::{SimWorld, WorldPlant};
use railmill_sim::{CycleRecord, Scenario, SegmentAccumulator};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

#[derive(Args)]
pub struct RunArgs {
    /// Cell file (TOML) or preset name (`railmill presets list`): loopback-emulators, kuka-netft.
    pub cell: String,
    /// Stop after this many seconds, > 0 (overrides cell.max_seconds).
    #[arg(long, allow_negative_numbers = true)]
    pub seconds: Option<f64>,
    /// Log file (overrides recorder.path; .csv = CSV, else binary).
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Normal scheduling, no memory locking, no pinning (overrides [rt]; rt.wait is kept).
    #[arg(long)]
    pub no_rt: bool,
}

#[derive(Subcommand)]
pub enum EmulateCmd {
    /// ATI Net F/T: RDT (UDP), calibration (TCP) and netftapi2.xml (HTTP).
    FtSensor(FtArgs),
    /// KUKA controller side of RSI moving the simulated cell (no sensor served).
    RobotRsi(RsiArgs),
    /// Both on ONE plant: the robot moves it over RSI, the sensor reads its wrench.
    Cell(CellEmuArgs),
}

#[derive(Args, Clone)]
pub struct FtArgs {
    /// Address to serve on (loopback by default).
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// UDP port of the RDT stream (0 = any free port).
    #[arg(long, default_value_t = 49152, allow_negative_numbers = true)]
    pub rdt_port: u16,
    /// TCP port of the calibration query (0 = any free port).
    #[arg(long, default_value_t = 49151, allow_negative_numbers = true)]
    pub calib_port: u16,
    /// HTTP port of netftapi2.xml (0 = any free port).
    #[arg(long, default_value_t = 8080, allow_negative_numbers = true)]
    pub http_port: u16,
    /// Records per second while streaming, Hz (0 < rate ≤ 10000).
    #[arg(long, default_value_t = 1000.0, allow_negative_numbers = true)]
    pub rate_hz: f64,
    /// Play the sensor columns of a cell log instead of the simulated plant.
    #[arg(long)]
    pub replay: Option<PathBuf>,
    /// A constant force FX,FY,FZ (N, sensor frame) instead of the simulated plant.
    #[arg(
        long,
        value_delimiter = ',',
        conflicts_with = "replay",
        allow_hyphen_values = true
    )]
    pub force: Option<Vec<f64>>,
    /// The simulated cell whose sensor is served (railmill scenario preset or file): the
    /// plant stands at the robot's home posture, advanced in real time every `--cycle-ms`.
    #[arg(long, default_value = "paper-sim", conflicts_with_all = ["replay", "force"])]
    pub scenario: String,
    /// Period the plant is advanced with, ms, 0.5..=100 (its control period in the scenario).
    #[arg(
        long,
        default_value_t = 4.0,
        allow_negative_numbers = true,
        conflicts_with_all = ["replay", "force"]
    )]
    pub cycle_ms: f64,
    /// Stop after this many seconds, 0 < s ≤ 1e6 (default: until SIGINT/SIGTERM).
    #[arg(long, allow_negative_numbers = true)]
    pub seconds: Option<f64>,
}

#[derive(Args, Clone)]
pub struct RsiArgs {
    /// The robot's own socket.
    #[arg(long, default_value = "127.0.0.1:0")]
    pub bind: String,
    /// Where the PC (railmill run) listens: the robot's IP_NUMBER:PORT.
    #[arg(long, default_value = "127.0.0.1:49001")]
    pub sensor: String,
    /// Interpolation cycle, ms (0.5..=100).
    #[arg(long, default_value_t = 4.0, allow_negative_numbers = true)]
    pub cycle_ms: f64,
    /// Late or invalid answers tolerated before RSI breaks off.
    #[arg(long, default_value_t = 100, allow_negative_numbers = true)]
    pub timeout_packets: u64,
    /// The simulated cell the robot moves (railmill scenario preset or file): its robot
    /// model, rail edge, plant and sensor; run with the interpolation cycle as the control
    /// period (sub-steps scaled to keep the scenario's physics step).
    #[arg(long, default_value = "paper-sim")]
    pub scenario: String,
    /// Stop after this many seconds, 0 < s ≤ 1e6 (default: until SIGINT/SIGTERM, or until
    /// RSI breaks off).
    #[arg(long, allow_negative_numbers = true)]
    pub seconds: Option<f64>,
}

#[derive(Args, Clone)]
pub struct CellEmuArgs {
    #[command(flatten)]
    pub rsi: RsiArgs,
    /// Address the Net F/T sensor is served on.
    #[arg(long, default_value = "127.0.0.1")]
    pub ft_host: String,
    /// UDP port of the RDT stream (0 = any free port).
    #[arg(long, default_value_t = 49152, allow_negative_numbers = true)]
    pub rdt_port: u16,
    /// TCP port of the calibration query (0 = any free port).
    #[arg(long, default_value_t = 49151, allow_negative_numbers = true)]
    pub calib_port: u16,
    /// HTTP port of netftapi2.xml (0 = any free port).
    #[arg(long, default_value_t = 8080, allow_negative_numbers = true)]
    pub http_port: u16,
    /// RDT records per second while streaming, Hz (0 < rate ≤ 10000).
    #[arg(long, default_value_t = 1000.0, allow_negative_numbers = true)]
    pub rate_hz: f64,
}

#[derive(Args)]
pub struct ReplayArgs {
    /// A cell log (binary or CSV) written by `railmill run`.
    pub log: PathBuf,
}

/// The scenario of a cell run at the cell's control period: the control rate set to
/// 1/`period_s`, the physics sub-steps scaled so that the scenario's physics step (and the
/// arm-dynamics rate) stay what they were, the sensor and trace rates capped at the control
/// rate, the robot interface's cycle set to the cell's period. A scenario already at that rate is unchanged. Validated again afterwards.
pub fn cell_scenario(name_or_path: &str, period_s: f64) -> anyhow::Result<Scenario> {
    let mut sc = Scenario::load(name_or_path)?;
    let rate = 1.0 / period_s;
    let old = sc.control.rate_hz;
    if (old - rate).abs() > 1e-9 * rate {
        let scale = old / rate;
        let sub = (sc.plant.substeps as f64 * scale).round().max(1.0) as u32;
        let arm = (sc.plant.arm_substeps as f64 * scale).round().max(1.0) as u32;
        sc.control.rate_hz = rate;
        sc.plant.substeps = sub;
        sc.plant.arm_substeps = arm.min(sub);
        sc.sensor.rate_hz = sc.sensor.rate_hz.min(rate);
        sc.trace.rate_hz = sc.trace.rate_hz.min(rate);
        // the emulated robot's interface runs on the cell's cycle (RSI's IPO cycle): its
        // delay and filter stay as the scenario gives them
        sc.plant.interface.cycle_ms = 0.0;
    }
    sc.validate(&format!(
        "{name_or_path} at the cell's control period {period_s} s"
    ))?;
    Ok(sc)
}

/// The simulated world of railmill-sim (its plant) behind the emulators: the RSI emulator
/// writes the joint set-points to the plant's arm port and advances it one interpolation cycle
/// at a time (the emulator's clock); the F/T emulator streams the newest sample of the plant's
/// sensor port (sensor frame, tool weight and noise included, as a real sensor reads). The
/// plant's robot takes position set-points exactly as in `railmill simulate`: it computes its
/// own feed-forward of the commanded motion, as a robot controller does.
pub struct SimPlant {
    plant: WorldPlant,
}

impl SimPlant {
    /// The scenario's plant at rest at the robot's home posture (the start of the path),
    /// holding it against gravity, advanced one cycle so the sensor has a first sample.
    pub fn new(sc: &Scenario, cycle_s: f64) -> anyhow::Result<Self> {
        let SimWorld { mut plant, q0, .. } = SimWorld::build(sc)?;
        plant
            .arm
            .write_command(&JointCommand::hold(q0))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        plant.advance(cycle_s);
        Ok(Self { plant })
    }
}

impl EmulatedPlant<7> for SimPlant {
    fn command(&mut self, cmd: &JointCommand<7>) {
        // the simulated arm port never fails
        let _ = self.plant.arm.write_command(cmd);
    }
    fn advance(&mut self, dt: f64) {
        self.plant.advance(dt);
    }
    fn joint_state(&self) -> JointState<7> {
        let (q, qd) = self.plant.joints();
        JointState {
            q: *q,
            qd: *qd,
            t: self.plant.time(),
        }
    }
    fn wrench(&self) -> (Vector3<f64>, Vector3<f64>) {
        match self.plant.sensor.last() {
            Some(s) => (s.force, s.torque),
            None => (Vector3::zeros(), Vector3::zeros()),
        }
    }
}

/// The controller a cell file names, built at the robot's start posture `q0`.
enum CellCtrl {
    Hold(Box<HoldController<7>>),
    Cycle(Box<ControlCycle<7, PlacedPath<RailPath>>>),
}

/// Builds the cell's controller at the posture `q0` ([`CellRail::controller`]); the `hold`
/// controller where the cell file has no rail controller.
fn build_controller(rail: Option<&CellRail>, q0: &JointVec<7>) -> anyhow::Result<CellCtrl> {
    Ok(match rail {
        None => CellCtrl::Hold(Box::default()),
        Some(rail) => CellCtrl::Cycle(Box::new(rail.controller(q0)?)),
    })
}

/// The posture the controller of a log was built at (the `[start]` the run appended).
fn log_start(cfg: &CellConfig, origin: &Path) -> anyhow::Result<JointVec<7>> {
    let st = cfg.start.as_ref().with_context(|| {
        format!(
            "{}: the embedded cell file has no [start] (not written by railmill run?)",
            origin.display()
        )
    })?;
    if st.q0.len() != 7 || !st.q0.iter().all(|v| v.is_finite()) {
        bail!(
            "{}: start.q0 must be 7 finite joint values (got {:?})",
            origin.display(),
            st.q0
        );
    }
    Ok(JointVec::from_column_slice(&st.q0))
}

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

fn parse_addr(what: &str, s: &str) -> anyhow::Result<SocketAddr> {
    s.parse()
        .with_context(|| format!("{what} {s:?} is not an IP:port"))
}

fn ft_config(
    host: &str,
    rdt: u16,
    calib: u16,
    http: u16,
    rate: f64,
) -> anyhow::Result<FtEmulatorConfig> {
    let ip: std::net::IpAddr = host
        .parse()
        .with_context(|| format!("host {host:?} is not an IP address"))?;
    let mut c = FtEmulatorConfig::loopback(rate);
    c.rdt_bind = SocketAddr::new(ip, rdt);
    c.calib_bind = Some(SocketAddr::new(ip, calib));
    c.http_bind = Some(SocketAddr::new(ip, http));
    Ok(c)
}

/// `--seconds` of an emulator, checked: `Duration::from_secs_f64` panics on a negative,
/// NaN or too large value.
fn emulator_seconds(seconds: Option<f64>) -> anyhow::Result<Option<f64>> {
    match seconds {
        Some(s) if !(s.is_finite() && s > 0.0 && s <= 1e6) => {
            bail!("--seconds {s}: allowed 0 < s ≤ 1e6 (leave it out to run until SIGINT/SIGTERM)")
        }
        other => Ok(other),
    }
}

/// What an F/T emulator failing to start was binding (an "Address already in use" of its
/// own names no address).
fn ft_spawn_context(c: &FtEmulatorConfig) -> String {
    let opt = |a: Option<SocketAddr>| a.map(|a| a.to_string()).unwrap_or_else(|| "-".into());
    format!(
        "starting the Net F/T emulator on RDT udp {}, calibration tcp {}, netftapi2.xml http {} (--rdt-port, --calib-port, --http-port; 0 = any free port)",
        c.rdt_bind,
        opt(c.calib_bind),
        opt(c.http_bind)
    )
}

/// What an RSI emulator failing to start was binding.
fn rsi_spawn_context(c: &RsiEmulatorConfig) -> String {
    format!("starting the RSI robot emulator on udp {} (--bind)", c.bind)
}

fn wait_until(
    seconds: Option<f64>,
    stop: &std::sync::atomic::AtomicBool,
    mut finished: impl FnMut() -> bool,
) {
    let end = seconds.map(|s| Instant::now() + Duration::from_secs_f64(s));
    while !stop.load(Ordering::Relaxed) && !finished() && end.is_none_or(|e| Instant::now() < e) {
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The simulated world of `--scenario` at the emulator's cycle, shared by its servers.
fn shared_plant(scenario: &str, cycle_s: f64) -> anyhow::Result<Arc<Mutex<SimPlant>>> {
    let sc =
        cell_scenario(scenario, cycle_s).with_context(|| format!("--scenario {scenario:?}"))?;
    Ok(Arc::new(Mutex::new(SimPlant::new(&sc, cycle_s)?)))
}

fn cycle_s(cycle_ms: f64) -> anyhow::Result<f64> {
    if !(cycle_ms.is_finite() && (0.5..=100.0).contains(&cycle_ms)) {
        bail!("--cycle-ms {cycle_ms}: allowed 0.5..=100");
    }
    Ok(cycle_ms * 1e-3)
}

/// Advances a plant nobody commands (the F/T emulator alone) in real time, on absolute
/// deadlines of `cycle_s`.
fn spawn_plant_clock(
    plant: Arc<Mutex<SimPlant>>,
    cycle_s: f64,
) -> (
    Arc<std::sync::atomic::AtomicBool>,
    std::thread::JoinHandle<()>,
) {
    let flag = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let f2 = flag.clone();
    let h = std::thread::spawn(move || {
        let mut timer = rt::DeadlineTimer::new(Duration::from_secs_f64(cycle_s));
        while !f2.load(Ordering::Relaxed) {
            timer.wait();
            plant
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .advance(cycle_s);
        }
    });
    (flag, h)
}

fn rsi_config(a: &RsiArgs) -> anyhow::Result<RsiEmulatorConfig> {
    cycle_s(a.cycle_ms)?;
    let mut c = RsiEmulatorConfig::loopback(parse_addr("--sensor", &a.sensor)?);
    c.bind = parse_addr("--bind", &a.bind)?;
    c.cycle_s = a.cycle_ms * 1e-3;
    c.ipoc_step = a.cycle_ms.round().max(1.0) as u64;
    c.timeout_packets = a.timeout_packets;
    // the robot's interpolation clock does not jitter by this machine's wake-up latency
    c.rt.wait = railmill_cell::rt::WaitStrategy::Hybrid;
    Ok(c)
}

pub fn emulate(ctx: Ctx, c: EmulateCmd) -> anyhow::Result<()> {
    emulator_seconds(match &c {
        EmulateCmd::FtSensor(a) => a.seconds,
        EmulateCmd::RobotRsi(a) => a.seconds,
        EmulateCmd::Cell(a) => a.rsi.seconds,
    })?;
    let stop =
        railmill_cell::signals::stop_on_signals().context("installing SIGINT/SIGTERM handlers")?;
    match c {
        EmulateCmd::FtSensor(a) => {
            let cfg = ft_config(&a.host, a.rdt_port, a.calib_port, a.http_port, a.rate_hz)?;
            let ft_context = ft_spawn_context(&cfg);
            let mut plant_clock = None;
            let emu = match &a.replay {
                Some(p) => {
                    let log = Log::read(p)?;
                    let col = |n: &str| {
                        log.col(n)
                            .with_context(|| format!("{}: no column {n}", p.display()))
                    };
                    let (t, f0, present) = (col("t")?, col("sensor_fx")?, col("sample_present")?);
                    let samples: Vec<_> = (0..log.rows())
                        .map(|i| log.row(i))
                        .filter(|r| r[present] == 1.0)
                        .map(|r| {
                            (
                                r[t],
                                Vector3::new(r[f0], r[f0 + 1], r[f0 + 2]),
                                Vector3::new(r[f0 + 3], r[f0 + 4], r[f0 + 5]),
                            )
                        })
                        .collect();
                    if samples.is_empty() {
                        bail!("{}: the log has no sensor samples", p.display());
                    }
                    FtEmulator::spawn(cfg, RecordedFeed { samples }).context(ft_context)?
                }
                None => match &a.force {
                    Some(force) => {
                        if force.len() != 3 {
                            bail!("--force takes 3 values FX,FY,FZ (got {})", force.len());
                        }
                        if let Some((i, v)) = force.iter().enumerate().find(|(_, v)| !v.is_finite())
                        {
                            bail!(
                                "--force: value {} is {v}; it must be a finite force in N",
                                i + 1
                            );
                        }
                        let f = Vector3::new(force[0], force[1], force[2]);
                        FtEmulator::spawn(
                            cfg,
                            railmill_cell::emulator::FnFeed(move |_t| (f, Vector3::zeros())),
                        )
                        .context(ft_context)?
                    }
                    None => {
                        let cycle_s = cycle_s(a.cycle_ms)?;
                        let plant = shared_plant(&a.scenario, cycle_s)?;
                        plant_clock = Some(spawn_plant_clock(plant.clone(), cycle_s));
                        FtEmulator::spawn(cfg, PlantFeed::<7, _>(plant)).context(ft_context)?
                    }
                },
            };
            eprintln!(
                "Net F/T emulator: RDT udp {}, calibration tcp {}, netftapi2.xml http {}",
                emu.rdt_addr,
                emu.calib_addr.map(|a| a.to_string()).unwrap_or_default(),
                emu.http_addr.map(|a| a.to_string()).unwrap_or_default()
            );
            wait_until(a.seconds, &stop, || false);
            let s = emu.shutdown();
            if let Some((flag, h)) = plant_clock {
                flag.store(true, Ordering::SeqCst);
                let _ = h.join();
            }
            if ctx.json {
                print_json(&serde_json::json!({ "ft_sensor": s }))?;
            } else {
                outln!(
                    "served {} records, {} starts, {} stops, {} calibration, {} http",
                    s.records_sent,
                    s.starts,
                    s.stops,
                    s.calib_served,
                    s.http_served
                );
            }
        }
        EmulateCmd::RobotRsi(a) => {
            let cfg = rsi_config(&a)?;
            let plant = shared_plant(&a.scenario, cfg.cycle_s)?;
            let rsi_context = rsi_spawn_context(&cfg);
            let mut emu = RsiEmulator::spawn::<7, _>(cfg, plant).context(rsi_context)?;
            eprintln!(
                "RSI robot emulator on {}, sending to {}",
                emu.addr, a.sensor
            );
            wait_until(a.seconds, &stop, || emu.is_finished());
            emu.stop_flag().store(true, Ordering::SeqCst);
            let s = emu.join();
            if ctx.json {
                print_json(&serde_json::json!({ "robot_rsi": s }))?;
            } else {
                outln!(
                    "{} cycles, {} accepted, {} late, {} invalid, broke off: {}",
                    s.cycles,
                    s.accepted,
                    s.late,
                    s.invalid,
                    s.broke_off
                );
            }
        }
        EmulateCmd::Cell(a) => {
            // One plant behind both protocols: the robot moves it over RSI (advancing it one
            // interpolation cycle per telegram), the sensor streams its sensor port.
            let cfg = rsi_config(&a.rsi)?;
            let plant = shared_plant(&a.rsi.scenario, cfg.cycle_s)?;
            let ft_cfg = ft_config(&a.ft_host, a.rdt_port, a.calib_port, a.http_port, a.rate_hz)?;
            let ft_context = ft_spawn_context(&ft_cfg);
            let ft =
                FtEmulator::spawn(ft_cfg, PlantFeed::<7, _>(plant.clone())).context(ft_context)?;
            let rsi_context = rsi_spawn_context(&cfg);
            let mut emu = RsiEmulator::spawn::<7, _>(cfg, plant.clone()).context(rsi_context)?;
            eprintln!(
                "cell emulator: RSI robot {} → {}, Net F/T RDT {} (calibration {})",
                emu.addr,
                a.rsi.sensor,
                ft.rdt_addr,
                ft.calib_addr.map(|x| x.to_string()).unwrap_or_default()
            );
            wait_until(a.rsi.seconds, &stop, || emu.is_finished());
            emu.stop_flag().store(true, Ordering::SeqCst);
            let rs = emu.join();
            let fs = ft.shutdown();
            let (force, _) = plant.lock().map(|p| p.wrench()).unwrap_or_default();
            if ctx.json {
                print_json(
                    &serde_json::json!({ "robot_rsi": rs, "ft_sensor": fs, "final_force_n": [force.x, force.y, force.z] }),
                )?;
            } else {
                outln!(
                    "RSI: {} cycles, {} accepted, {} late, {} invalid; RDT: {} records",
                    rs.cycles,
                    rs.accepted,
                    rs.late,
                    rs.invalid,
                    fs.records_sent
                );
            }
        }
    }
    Ok(())
}

pub fn replay(ctx: Ctx, a: ReplayArgs) -> anyhow::Result<()> {
    let log = Log::read(&a.log)?;
    let cfg = CellConfig::from_toml_str(
        &log.config_toml,
        &format!("{} (embedded cell file)", a.log.display()),
    )?;
    let rail = CellRail::from_config(&cfg)?;
    let r = match build_controller(rail.as_ref(), &log_start(&cfg, &a.log)?)? {
        CellCtrl::Hold(mut c) => railmill_cell::replay::replay::<7, _>(&log, c.as_mut())?,
        CellCtrl::Cycle(mut c) => railmill_cell::replay::replay::<7, _>(&log, c.as_mut())?,
    };
    // a failed print (stdout closed) never hides a replay that did not reproduce the log
    let printed = (|| -> anyhow::Result<()> {
        if ctx.json {
            print_json(&serde_json::json!({
                "replay": r,
                "partial_last_row_dropped": log.partial_last_row,
            }))?;
        } else {
            if log.partial_last_row {
                outln!(
                    "{}: the log ends in a partial row (its writing was cut short, e.g. by a crash); replayed the {} complete rows",
                    a.log.display(),
                    log.rows()
                );
            }
            outln!(
                "{}: {} rows, controller re-run on {}, {} values compared, {} differ — {}",
                a.log.display(),
                r.rows,
                r.stepped,
                r.compared,
                r.mismatches,
                if r.bit_identical {
                    "bit-identical"
                } else {
                    "NOT identical"
                }
            );
            if let Some(m) = &r.first_mismatch {
                outln!(
                    "  first difference: row {} column {}: recorded {:e}, replayed {:e}",
                    m.row,
                    m.column,
                    m.recorded,
                    m.replayed
                );
            }
        }
        Ok(())
    })();
    if !r.bit_identical {
        bail!("replay did not reproduce the log");
    }
    printed
}
