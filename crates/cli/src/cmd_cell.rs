//! `railmill run|emulate|replay` and `railmill bench rt`: the real cell, its protocol
//! emulators, offline replay of a cell log, and the real-time loop's jitter.
use crate::Ctx;
use anyhow::{Context, bail};
use clap::{Args, Subcommand};
use nalgebra::{SVector, Vector3};
use railmill_cell::cell::{LoopConfig, NoSensor, log_columns, run_cell};
use railmill_cell::config::{CellConfig, RobotSection, SensorSection};
use railmill_cell::emulator::{
    EmulatedPlant, FtEmulator, FtEmulatorConfig, PlantFeed, RecordedFeed, RsiEmulator,
    RsiEmulatorConfig, SpringPlant,
};
use railmill_cell::hold::HoldController;
use railmill_cell::netft::NetFtDriver;
use railmill_cell::recorder::{Log, LogFormat, Recorder};
use railmill_cell::rsi_driver::RsiDriver;
use railmill_cell::rt::{self, RtOptions};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

#[derive(Args)]
pub struct RunArgs {
    /// Cell file (TOML) or preset name (`railmill presets list`): loopback-emulators, kuka-netft.
    pub cell: String,
    /// Stop after this many seconds (overrides cell.max_seconds).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Log file (overrides recorder.path; .csv = CSV, else binary).
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Normal scheduling, no memory locking (overrides [rt]).
    #[arg(long)]
    pub no_rt: bool,
}

#[derive(Subcommand)]
pub enum EmulateCmd {
    /// ATI Net F/T: RDT (UDP), calibration (TCP) and netftapi2.xml (HTTP).
    FtSensor(FtArgs),
    /// KUKA controller side of RSI over a plain joint-servo plant (no sensor).
    RobotRsi(RsiArgs),
    /// Both on ONE plant: the robot moves it over RSI, the sensor reads its wrench.
    Cell(CellEmuArgs),
}

#[derive(Args, Clone)]
pub struct FtArgs {
    /// Address to serve on (loopback by default).
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    #[arg(long, default_value_t = 49152)]
    pub rdt_port: u16,
    #[arg(long, default_value_t = 49151)]
    pub calib_port: u16,
    /// HTTP port of netftapi2.xml (0 = any free port).
    #[arg(long, default_value_t = 8080)]
    pub http_port: u16,
    /// Records per second while streaming.
    #[arg(long, default_value_t = 1000.0)]
    pub rate_hz: f64,
    /// Play the sensor columns of a cell log instead of a constant wrench.
    #[arg(long)]
    pub replay: Option<PathBuf>,
    /// Constant force when not replaying, N (sensor frame).
    #[arg(long, value_delimiter = ',', default_values_t = [0.0, 0.0, -20.0])]
    pub force: Vec<f64>,
    /// Stop after this many seconds (default: until SIGINT/SIGTERM).
    #[arg(long)]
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
    /// Interpolation cycle, ms.
    #[arg(long, default_value_t = 4.0)]
    pub cycle_ms: f64,
    /// Late or invalid answers tolerated before RSI breaks off.
    #[arg(long, default_value_t = 100)]
    pub timeout_packets: u64,
    #[arg(long)]
    pub seconds: Option<f64>,
}

#[derive(Args, Clone)]
pub struct CellEmuArgs {
    #[command(flatten)]
    pub rsi: RsiArgs,
    #[arg(long, default_value = "127.0.0.1")]
    pub ft_host: String,
    #[arg(long, default_value_t = 49152)]
    pub rdt_port: u16,
    #[arg(long, default_value_t = 49151)]
    pub calib_port: u16,
    #[arg(long, default_value_t = 8080)]
    pub http_port: u16,
    #[arg(long, default_value_t = 1000.0)]
    pub rate_hz: f64,
}

#[derive(Args)]
pub struct ReplayArgs {
    /// A cell log (binary or CSV) written by `railmill run`.
    pub log: PathBuf,
}

#[derive(Args)]
pub struct BenchRtArgs {
    /// Seconds per run.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Loop period, µs.
    #[arg(long, default_value_t = 1000)]
    pub period_us: u64,
    /// Pin the loop to this CPU in the real-time run.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority of the real-time run.
    #[arg(long, default_value_t = 80)]
    pub priority: i32,
}

fn print_json(v: &serde_json::Value) {
    println!("{}", serde_json::to_string_pretty(v).unwrap_or_default());
}

/// The joint posture the emulated plant starts in (the paper robot's working posture;
/// joint 1 is the linear track).
fn start_posture() -> SVector<f64, 7> {
    SVector::<f64, 7>::from_column_slice(&[0.5, 0.0, -0.6, 1.4, 0.0, 0.8, 0.0])
}

pub fn run(ctx: Ctx, a: RunArgs) -> anyhow::Result<()> {
    let (cfg, text) = CellConfig::load(&a.cell)?;
    let stop =
        railmill_cell::signals::stop_on_signals().context("installing SIGINT/SIGTERM handlers")?;
    let seconds = a.seconds.or(cfg.cell.max_seconds);
    if let Some(s) = seconds {
        if !(s.is_finite() && s > 0.0) {
            bail!("--seconds {s}: must be > 0");
        }
    }
    let lc = LoopConfig {
        period_s: cfg.cell.period_s,
        watchdogs: cfg.watchdogs.clone(),
        rt: if a.no_rt {
            RtOptions::none()
        } else {
            cfg.rt.clone()
        },
        max_cycles: seconds.map(|s| (s / cfg.cell.period_s).round() as u64),
        sensor_watchdog: !matches!(cfg.sensor, SensorSection::None),
    };
    let RobotSection::Rsi(rc) = &cfg.robot;
    let mut robot = RsiDriver::bind(rc)?;
    let epoch = Instant::now();
    robot.set_epoch(epoch);
    let mut ctrl = HoldController::<7>::default();
    let log_path = a
        .log
        .clone()
        .or(cfg.recorder.path.clone().map(PathBuf::from));
    let mut rec = match &log_path {
        Some(p) => {
            let fmt = cfg
                .recorder
                .format
                .unwrap_or_else(|| LogFormat::from_path(p));
            let cols =
                log_columns::<7>(&railmill_cell::cell::CellController::<7>::diag_names(&ctrl));
            Some(Recorder::create(
                p,
                fmt,
                7,
                &text,
                &cols,
                cfg.recorder.flush_every,
            )?)
        }
        None => None,
    };
    let (report, sensor_stats) = match &cfg.sensor {
        SensorSection::Netft(nc) => {
            let mut s = NetFtDriver::connect(nc)?;
            s.set_epoch(epoch);
            let r = run_cell(&mut s, &mut robot, &mut ctrl, &lc, rec.as_mut(), &stop)?;
            (r, Some(*s.stats()))
        }
        SensorSection::None => (
            run_cell(
                &mut NoSensor,
                &mut robot,
                &mut ctrl,
                &lc,
                rec.as_mut(),
                &stop,
            )?,
            None,
        ),
    };
    let rs = *robot.stats();
    if ctx.json {
        print_json(&serde_json::json!({
            "cell": cfg.cell.name, "report": report, "rdt": sensor_stats, "rsi": rs,
            "log": log_path.map(|p| p.display().to_string()),
        }));
    } else {
        for w in &report.granted.warnings {
            eprintln!("warning: {w}");
        }
        println!(
            "cell {}: {:?} after {} cycles ({:.2} s)",
            cfg.cell.name, report.reason, report.cycles, report.seconds
        );
        println!(
            "  exec p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs; period p50 {:.1} µs, max {:.1} µs",
            report.exec.p50_us,
            report.exec.p99_us,
            report.exec.max_us,
            report.period.p50_us,
            report.period.max_us
        );
        println!(
            "  RSI: {} telegrams, {} replies, {} malformed, {} foreign, {} unanswered, robot Delay {}",
            rs.telegrams, rs.replies, rs.malformed, rs.foreign, rs.unanswered, rs.robot_delay
        );
        if let Some(s) = sensor_stats {
            println!(
                "  RDT: {} records, {} lost, {} malformed, {} foreign, {} non-zero status",
                s.records, s.lost, s.malformed, s.foreign, s.status_nonzero
            );
        }
        println!(
            "  stale-sensor events {}, recovered {}",
            report.stale_events, report.stale_recovered
        );
        if let Some(p) = &log_path {
            println!(
                "  log {} ({} rows; a crash loses at most {} rows)",
                p.display(),
                report.log_rows,
                report.log_max_rows_lost_on_crash
            );
        }
    }
    match report.reason {
        railmill_cell::cell::EndReason::SensorStale => {
            bail!("stopped: sensor stale (held, ramped, retracted)")
        }
        railmill_cell::cell::EndReason::RobotLate => {
            bail!(
                "stopped: robot telegrams late past {} ms",
                cfg.watchdogs.robot_late_budget_ms
            )
        }
        _ => Ok(()),
    }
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

fn rsi_config(a: &RsiArgs) -> anyhow::Result<RsiEmulatorConfig> {
    if !(a.cycle_ms.is_finite() && (0.5..=100.0).contains(&a.cycle_ms)) {
        bail!("--cycle-ms {}: allowed 0.5..=100", a.cycle_ms);
    }
    let mut c = RsiEmulatorConfig::loopback(parse_addr("--sensor", &a.sensor)?);
    c.bind = parse_addr("--bind", &a.bind)?;
    c.cycle_s = a.cycle_ms * 1e-3;
    c.ipoc_step = a.cycle_ms.round().max(1.0) as u64;
    c.timeout_packets = a.timeout_packets;
    Ok(c)
}

pub fn emulate(ctx: Ctx, c: EmulateCmd) -> anyhow::Result<()> {
    let stop =
        railmill_cell::signals::stop_on_signals().context("installing SIGINT/SIGTERM handlers")?;
    match c {
        EmulateCmd::FtSensor(a) => {
            let cfg = ft_config(&a.host, a.rdt_port, a.calib_port, a.http_port, a.rate_hz)?;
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
                    FtEmulator::spawn(cfg, RecordedFeed { samples })?
                }
                None => {
                    if a.force.len() != 3 {
                        bail!("--force takes 3 values FX,FY,FZ (got {})", a.force.len());
                    }
                    let f = Vector3::new(a.force[0], a.force[1], a.force[2]);
                    FtEmulator::spawn(
                        cfg,
                        railmill_cell::emulator::FnFeed(move |_t| (f, Vector3::zeros())),
                    )?
                }
            };
            eprintln!(
                "Net F/T emulator: RDT udp {}, calibration tcp {}, netftapi2.xml http {}",
                emu.rdt_addr,
                emu.calib_addr.map(|a| a.to_string()).unwrap_or_default(),
                emu.http_addr.map(|a| a.to_string()).unwrap_or_default()
            );
            wait_until(a.seconds, &stop, || false);
            let s = emu.shutdown();
            if ctx.json {
                print_json(&serde_json::json!({ "ft_sensor": s }));
            } else {
                println!(
                    "served {} records, {} starts, {} stops, {} calibration, {} http",
                    s.records_sent, s.starts, s.stops, s.calib_served, s.http_served
                );
            }
        }
        EmulateCmd::RobotRsi(a) => {
            let cfg = rsi_config(&a)?;
            let plant = Arc::new(Mutex::new(SpringPlant::new(
                start_posture(),
                2,
                f64::INFINITY,
                0.0,
            )));
            let mut emu = RsiEmulator::spawn::<7, _>(cfg, plant)?;
            eprintln!(
                "RSI robot emulator on {}, sending to {}",
                emu.addr, a.sensor
            );
            wait_until(a.seconds, &stop, || emu.is_finished());
            emu.stop_flag().store(true, Ordering::SeqCst);
            let s = emu.join();
            if ctx.json {
                print_json(&serde_json::json!({ "robot_rsi": s }));
            } else {
                println!(
                    "{} cycles, {} accepted, {} late, {} invalid, broke off: {}",
                    s.cycles, s.accepted, s.late, s.invalid, s.broke_off
                );
            }
        }
        EmulateCmd::Cell(a) => {
            // One plant behind both protocols: the robot moves it, the sensor reads it.
            // A spring contact on joint 3 at the start posture (20 N per mrad) until the
            // simulated cell of railmill-sim is wired in here.
            let cfg = rsi_config(&a.rsi)?;
            let q0 = start_posture();
            let plant = Arc::new(Mutex::new(SpringPlant::new(q0, 2, q0[2], 2e4)));
            let ft = FtEmulator::spawn(
                ft_config(&a.ft_host, a.rdt_port, a.calib_port, a.http_port, a.rate_hz)?,
                PlantFeed::<7, _>(plant.clone()),
            )?;
            let mut emu = RsiEmulator::spawn::<7, _>(cfg, plant.clone())?;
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
                );
            } else {
                println!(
                    "RSI: {} cycles, {} accepted, {} late, {} invalid; RDT: {} records",
                    rs.cycles, rs.accepted, rs.late, rs.invalid, fs.records_sent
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
    let mut ctrl = match cfg.controller.kind.as_str() {
        "hold" => HoldController::<7>::default(),
        k => bail!("replay: controller kind {k:?} not supported"),
    };
    let r = railmill_cell::replay::replay::<7, _>(&log, &mut ctrl)?;
    if ctx.json {
        print_json(&serde_json::json!({ "replay": r }));
    } else {
        println!(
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
            println!(
                "  first difference: row {} column {}: recorded {:e}, replayed {:e}",
                m.row, m.column, m.recorded, m.replayed
            );
        }
    }
    if !r.bit_identical {
        bail!("replay did not reproduce the log");
    }
    Ok(())
}

pub fn bench_rt(ctx: Ctx, a: BenchRtArgs) -> anyhow::Result<()> {
    if !(a.seconds.is_finite() && a.seconds > 0.0 && a.seconds <= 3600.0) {
        bail!("--seconds {}: allowed 0 < s ≤ 3600", a.seconds);
    }
    if !(50..=100_000).contains(&a.period_us) {
        bail!("--period-us {}: allowed 50..=100000", a.period_us);
    }
    let period = Duration::from_micros(a.period_us);
    // Each run on its own thread so the scheduling class does not leak into the process.
    let normal = std::thread::spawn(move || rt::bench_loop(period, a.seconds, &RtOptions::none()))
        .join()
        .map_err(|_| anyhow::anyhow!("bench thread panicked"))?;
    let opts = RtOptions {
        lock_memory: true,
        fifo_priority: Some(a.priority),
        cpu: a.cpu,
    };
    let realtime = std::thread::spawn(move || rt::bench_loop(period, a.seconds, &opts))
        .join()
        .map_err(|_| anyhow::anyhow!("bench thread panicked"))?;
    if ctx.json {
        print_json(&serde_json::json!({
            "period_us": a.period_us, "seconds": a.seconds,
            "without_rt": normal, "with_rt": realtime,
            "measure": "wake-up latency after the absolute deadline (clock_nanosleep TIMER_ABSTIME), µs",
        }));
    } else {
        for w in &realtime.granted.warnings {
            eprintln!("warning: {w}");
        }
        println!(
            "loop period {} µs, {} s each (wake-up latency after the deadline):",
            a.period_us, a.seconds
        );
        for r in [&normal, &realtime] {
            println!(
                "  {:<16} p50 {:>7.1} µs  p99 {:>7.1} µs  max {:>8.1} µs  ({} cycles, {} overruns)",
                r.scheduling, r.p50_us, r.p99_us, r.max_us, r.cycles, r.overruns
            );
        }
    }
    Ok(())
}
