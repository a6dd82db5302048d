//! `railmill bench rt` and `railmill check-rt`: how late the loop wakes on this machine, per
//! wait strategy and scheduling, how late the RSI answer leaves over a loopback pass against
//! `railmill emulate cell`, and whether the machine is fit to run the cell.
use crate::Ctx;
use crate::cmd_cell::{Pass, loop_config, pass};
use crate::output::print_json;
use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use railmill_cell::config::{CellConfig, RobotSection, SensorSection};
use railmill_cell::rt::{self, DEFAULT_SPIN_MARGIN_US, Percentiles, RtOptions, WaitStrategy};
use railmill_cell::rt_bench::{TimerRun, suggest_margin_us, timer_run};
use railmill_cell::rt_check::{Fitness, MachineFacts, judge, limits_us};
use serde::Serialize;
use std::net::{TcpStream, UdpSocket};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Which scheduling the timer runs use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Scheduling {
    /// Normal scheduling (SCHED_OTHER), nothing locked.
    Other,
    /// SCHED_FIFO at `--priority`, memory locked.
    Fifo,
    /// Both, one after the other.
    Both,
}

#[derive(Args)]
pub struct BenchRtArgs {
    /// Seconds per run (0 < s ≤ 3600).
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true)]
    pub seconds: f64,
    /// Runs of every strategy (1..=100); the report gives each figure's worst run.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    pub runs: u32,
    /// Loop period, µs (50..=100000).
    #[arg(long, default_value_t = 1000, allow_negative_numbers = true)]
    pub period_us: u64,
    /// Pin the loop to this CPU in every run.
    #[arg(long, allow_negative_numbers = true)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority of the real-time runs (1..=99).
    #[arg(long, default_value_t = 80, allow_negative_numbers = true)]
    pub priority: i32,
    /// The hybrid wait's spin margin, µs (0 ≤ margin < the period; default the cell's).
    #[arg(long, default_value_t = DEFAULT_SPIN_MARGIN_US, allow_negative_numbers = true)]
    pub spin_margin_us: f64,
    /// Scheduling of the timer runs; the RSI passes run with SCHED_FIFO unless `other`.
    #[arg(long, value_enum, default_value_t = Scheduling::Both)]
    pub scheduling: Scheduling,
    /// Seconds of each RSI loopback pass (one with the sleeping wait, one with the hybrid
    /// busy-poll window), against a `railmill emulate cell` this command starts; 0 = none.
    #[arg(long, allow_negative_numbers = true)]
    pub rsi_seconds: Option<f64>,
}

#[derive(Args)]
pub struct CheckRtArgs {
    /// Seconds of the measured run (0 < s ≤ 600).
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
    pub seconds: f64,
    /// The loop period it is judged for, µs (50..=100000).
    #[arg(long, default_value_t = 1000, allow_negative_numbers = true)]
    pub period_us: u64,
    /// Pin the measured loop to this CPU (as `rt.cpu`).
    #[arg(long, allow_negative_numbers = true)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority asked for (as `rt.fifo_priority`, 1..=99).
    #[arg(long, default_value_t = 80, allow_negative_numbers = true)]
    pub priority: i32,
    /// The hybrid wait's spin margin, µs (as `rt.spin_margin_us`).
    #[arg(long, default_value_t = DEFAULT_SPIN_MARGIN_US, allow_negative_numbers = true)]
    pub spin_margin_us: f64,
}

/// The load on the machine (`/proc/loadavg`: 1, 5, 15 minutes).
fn loadavg() -> [f64; 3] {
    let s = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut v = s.split_whitespace().map(|x| x.parse().unwrap_or(f64::NAN));
    [
        v.next().unwrap_or(f64::NAN),
        v.next().unwrap_or(f64::NAN),
        v.next().unwrap_or(f64::NAN),
    ]
}

/// The options of one run: `fifo` or normal scheduling, the wait and its margin, the CPU.
fn run_opts(
    fifo: bool,
    priority: i32,
    cpu: Option<usize>,
    wait: WaitStrategy,
    m: f64,
) -> RtOptions {
    RtOptions {
        lock_memory: fifo,
        fifo_priority: fifo.then_some(priority),
        cpu,
        require: false,
        wait,
        spin_margin_us: m,
        min_timerslack: true,
    }
}

fn check_common(seconds: f64, max_s: f64, period_us: u64, o: &RtOptions) -> anyhow::Result<()> {
    if !(seconds.is_finite() && seconds > 0.0 && seconds <= max_s) {
        bail!("--seconds {seconds}: allowed 0 < s ≤ {max_s}");
    }
    if !(50..=100_000).contains(&period_us) {
        bail!("--period-us {period_us}: allowed 50..=100000");
    }
    // the option names of the cell file, told as the flags that set them here
    let c = railmill_core::spec::Checker::new("command line");
    o.validate(&c, period_us as f64 * 1e-6).map_err(|e| {
        anyhow::anyhow!(
            "{}",
            e.to_string()
                .replace("rt.spin_margin_us", "--spin-margin-us")
                .replace("rt.cpu", "--cpu")
                .replace("rt.fifo_priority", "--priority")
        )
    })
}

/// A timer run on a thread of its own, so that its scheduling does not leak into the process.
fn timer_thread(period: Duration, seconds: f64, o: RtOptions) -> anyhow::Result<TimerRun> {
    std::thread::spawn(move || timer_run(period, seconds, &o))
        .join()
        .map_err(|_| anyhow::anyhow!("bench thread panicked"))
}

/// The worst of several runs of one strategy: each figure the worst any run had.
#[derive(Debug, Clone, Serialize)]
struct Worst {
    wait: WaitStrategy,
    fifo: bool,
    scheduling: String,
    margin_us: f64,
    runs: usize,
    latency: Percentiles,
    overruns: u64,
    cpu_percent: f64,
}

fn worst(runs: &[&TimerRun], fifo: bool) -> Worst {
    let f = |g: fn(&TimerRun) -> f64| runs.iter().map(|r| g(r)).fold(f64::MIN, f64::max);
    Worst {
        wait: runs[0].wait,
        fifo,
        scheduling: runs[0].scheduling.clone(),
        margin_us: runs[0].margin_us,
        runs: runs.len(),
        latency: Percentiles {
            p50_us: f(|r| r.latency.p50_us),
            p99_us: f(|r| r.latency.p99_us),
            p999_us: f(|r| r.latency.p999_us),
            max_us: f(|r| r.latency.max_us),
            count: runs.iter().map(|r| r.latency.count).sum(),
        },
        overruns: runs.iter().map(|r| r.overruns).max().unwrap_or(0),
        cpu_percent: f(|r| r.cpu_percent),
    }
}

/// One RSI loopback pass's figures.
#[derive(Debug, Clone, Serialize)]
struct RsiPass {
    wait: WaitStrategy,
    scheduling: String,
    margin_us: f64,
    seconds: f64,
    cycles: u64,
    /// Robot telegram arrival → read by the driver.
    wake: Percentiles,
    /// Robot telegram arrival → answer sent.
    answer: Percentiles,
    exec: Percentiles,
    cpu_percent: f64,
    replies: u64,
    /// Telegrams superseded before they were answered.
    unanswered: u64,
    ipoc_gaps: u64,
    end: String,
}

fn free_udp_port() -> anyhow::Result<u16> {
    Ok(UdpSocket::bind("127.0.0.1:0")?.local_addr()?.port())
}
fn free_tcp_port() -> anyhow::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// A child process this command started, killed (by its own handle) when dropped.
struct Emulator(Child);
impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// One loopback pass of the `loopback-emulators` cell (FDAFC on the paper-sim rail, RSI
/// 4 ms) against `railmill emulate cell` started on free ports for it, the loop waiting as
/// `o` says.
fn rsi_pass(seconds: f64, o: &RtOptions) -> anyhow::Result<RsiPass> {
    let (mut cfg, text) = CellConfig::load("loopback-emulators")?;
    let (rsi, rdt, calib, http) = (
        free_udp_port()?,
        free_udp_port()?,
        free_tcp_port()?,
        free_tcp_port()?,
    );
    let RobotSection::Rsi(rc) = &mut cfg.robot;
    rc.listen = format!("127.0.0.1:{rsi}");
    if let SensorSection::Netft(nc) = &mut cfg.sensor {
        nc.rdt_port = rdt;
        nc.calib_port = calib;
    }
    cfg.rt = o.clone();
    cfg.recorder.path = None;
    cfg.validate("the bench's cell")?;
    let exe = std::env::current_exe().context("finding the railmill executable")?;
    let child = Command::new(exe)
        .args(["emulate", "cell", "--sensor"])
        .arg(format!("127.0.0.1:{rsi}"))
        .args(["--rdt-port", &rdt.to_string()])
        .args(["--calib-port", &calib.to_string()])
        .args(["--http-port", &http.to_string()])
        .args(["--seconds", &format!("{}", seconds + 30.0)])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .context("starting `railmill emulate cell`")?;
    let mut emu = Emulator(child);
    // ready when its calibration port answers
    let t0 = Instant::now();
    while TcpStream::connect(("127.0.0.1", calib)).is_err() {
        if let Some(st) = emu.0.try_wait()? {
            bail!("`railmill emulate cell` ended before it served ({st})");
        }
        if t0.elapsed() > Duration::from_secs(30) {
            bail!("`railmill emulate cell` did not serve within 30 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let lc = loop_config(&cfg, Some(seconds), false);
    let stop = std::sync::atomic::AtomicBool::new(false);
    // the pass on a thread of its own: its scheduling does not leak into the process
    let Pass {
        report, rsi: rs, ..
    } = std::thread::scope(|s| {
        s.spawn(|| {
            pass(
                &cfg,
                &text,
                "the bench's loopback-emulators cell",
                &lc,
                None,
                &stop,
                true,
            )
        })
        .join()
        .map_err(|_| anyhow::anyhow!("the RSI pass panicked"))?
    })?;
    drop(emu);
    Ok(RsiPass {
        wait: o.wait,
        scheduling: report.granted.summary(),
        margin_us: o.spin_margin_us,
        seconds: report.seconds,
        cycles: report.cycles,
        wake: report.latency,
        answer: report.answer,
        exec: report.exec,
        cpu_percent: report.cpu_percent,
        replies: rs.replies,
        unanswered: rs.unanswered,
        ipoc_gaps: rs.ipoc_gaps,
        end: format!("{:?}", report.reason),
    })
}

pub fn bench_rt(ctx: Ctx, a: BenchRtArgs) -> anyhow::Result<()> {
    let probe_opts = run_opts(
        true,
        a.priority,
        a.cpu,
        WaitStrategy::Hybrid,
        a.spin_margin_us,
    );
    check_common(a.seconds, 3600.0, a.period_us, &probe_opts)?;
    if !(1..=100).contains(&a.runs) {
        bail!("--runs {}: allowed 1..=100", a.runs);
    }
    let rsi_seconds = a.rsi_seconds.unwrap_or(a.seconds);
    if !(rsi_seconds.is_finite() && (0.0..=3600.0).contains(&rsi_seconds)) {
        bail!("--rsi-seconds {rsi_seconds}: allowed 0 ≤ s ≤ 3600 (0: no RSI pass)");
    }
    let period = Duration::from_micros(a.period_us);
    let fifos: &[bool] = match a.scheduling {
        Scheduling::Other => &[false],
        Scheduling::Fifo => &[true],
        Scheduling::Both => &[false, true],
    };
    let load_before = loadavg();
    let started = Instant::now();
    let mut runs: Vec<(bool, TimerRun)> = Vec::new();
    for _ in 0..a.runs {
        for &fifo in fifos {
            for wait in WaitStrategy::ALL {
                let o = run_opts(fifo, a.priority, a.cpu, wait, a.spin_margin_us);
                runs.push((fifo, timer_thread(period, a.seconds, o)?));
            }
        }
    }
    let mut worsts = Vec::new();
    let mut suggested = Vec::new();
    for &fifo in fifos {
        for wait in WaitStrategy::ALL {
            let group: Vec<&TimerRun> = runs
                .iter()
                .filter(|(f, r)| *f == fifo && r.wait == wait)
                .map(|(_, r)| r)
                .collect();
            let w = worst(&group, fifo);
            if wait == WaitStrategy::Sleep {
                suggested.push((fifo, suggest_margin_us(&w.latency, a.period_us as f64)));
            }
            worsts.push(w);
        }
    }
    let rsi_fifo = a.scheduling != Scheduling::Other;
    let mut rsi = Vec::new();
    if rsi_seconds > 0.0 {
        for _ in 0..a.runs {
            for wait in [WaitStrategy::Sleep, WaitStrategy::Hybrid] {
                let o = run_opts(rsi_fifo, a.priority, a.cpu, wait, a.spin_margin_us);
                rsi.push(rsi_pass(rsi_seconds, &o)?);
            }
        }
    }
    let load_after = loadavg();
    let granted_warnings: Vec<String> = {
        let mut w: Vec<String> = runs
            .iter()
            .flat_map(|(_, r)| r.granted.warnings.iter().cloned())
            .collect();
        w.sort();
        w.dedup();
        w
    };
    if ctx.json {
        let sug: serde_json::Map<String, serde_json::Value> = suggested
            .iter()
            .map(|(f, m)| {
                let k = if *f { "sched_fifo" } else { "sched_other" };
                (k.to_string(), serde_json::json!(m))
            })
            .collect();
        print_json(&serde_json::json!({
            "period_us": a.period_us, "seconds": a.seconds, "runs": a.runs,
            "spin_margin_us": a.spin_margin_us,
            "measure": "wake-up latency after the absolute deadline (CLOCK_MONOTONIC), µs; worst = each figure's worst run",
            "load_average_before": load_before, "load_average_after": load_after,
            "wall_s": started.elapsed().as_secs_f64(),
            "refused": granted_warnings,
            "worst": worsts,
            "suggested_spin_margin_us": sug,
            "timer_runs": runs.iter().map(|(_, r)| r).collect::<Vec<_>>(),
            "rsi_measure": "RSI loopback pass (loopback-emulators cell, FDAFC, 4 ms) against railmill emulate cell: wake = telegram arrival (kernel stamp) → read; answer = arrival → answer sent, µs",
            "rsi": rsi,
        }))?;
        return Ok(());
    }
    for w in &granted_warnings {
        eprintln!("warning: {w}");
    }
    outln!(
        "wake-up latency after the deadline, loop period {} µs, {} run(s) of {} s each (worst run per figure); load average {:.2} → {:.2}",
        a.period_us,
        a.runs,
        a.seconds,
        load_before[0],
        load_after[0]
    );
    for w in &worsts {
        let wait = match w.wait {
            WaitStrategy::Hybrid => format!("hybrid {} µs", w.margin_us),
            other => other.name().to_string(),
        };
        outln!(
            "  {:<11} {:<15} p50 {:>7.1}  p99 {:>7.1}  p99.9 {:>7.1}  max {:>8.1} µs  overruns {:>3}  CPU {:>5.1} %",
            if w.fifo { "SCHED_FIFO" } else { "SCHED_OTHER" },
            wait,
            w.latency.p50_us,
            w.latency.p99_us,
            w.latency.p999_us,
            w.latency.max_us,
            w.overruns,
            w.cpu_percent
        );
    }
    for (f, m) in &suggested {
        outln!(
            "  suggested rt.spin_margin_us with {}: {m} (the sleep's p99.9 plus a quarter)",
            if *f { "SCHED_FIFO" } else { "SCHED_OTHER" }
        );
    }
    if !rsi.is_empty() {
        outln!(
            "RSI loopback pass against `railmill emulate cell` (loopback-emulators, FDAFC, 4 ms):"
        );
        for r in &rsi {
            outln!(
                "  {:<7} {} cycles: telegram → read p50 {:.1} p99 {:.1} max {:.1} µs; telegram → answer p50 {:.1} p99 {:.1} p99.9 {:.1} max {:.1} µs; cycle exec p50 {:.1} p99 {:.1} µs; CPU {:.1} %, {} unanswered, {}",
                r.wait.name(),
                r.cycles,
                r.wake.p50_us,
                r.wake.p99_us,
                r.wake.max_us,
                r.answer.p50_us,
                r.answer.p99_us,
                r.answer.p999_us,
                r.answer.max_us,
                r.exec.p50_us,
                r.exec.p99_us,
                r.cpu_percent,
                r.unanswered,
                r.end
            );
        }
    }
    Ok(())
}

pub fn check_rt(ctx: Ctx, a: CheckRtArgs) -> anyhow::Result<()> {
    let opts = run_opts(
        true,
        a.priority,
        a.cpu,
        WaitStrategy::Hybrid,
        a.spin_margin_us,
    );
    check_common(a.seconds, 600.0, a.period_us, &opts)?;
    let facts = MachineFacts::read();
    let period = Duration::from_micros(a.period_us);
    let granted = rt::probe(&opts);
    let hybrid = timer_thread(period, a.seconds, opts.clone())?;
    let sleep = timer_thread(
        period,
        a.seconds,
        RtOptions {
            wait: WaitStrategy::Sleep,
            ..opts
        },
    )?;
    let verdict = judge(&facts, &granted, &hybrid);
    let (p99_lim, max_lim) = limits_us(a.period_us as f64);
    if ctx.json {
        print_json(&serde_json::json!({
            "machine": facts, "preemption": facts.preemption(), "granted": granted,
            "load_average": loadavg(),
            "measured": { "hybrid": hybrid, "sleep": sleep },
            "limits_us": { "p99": p99_lim, "max": max_lim },
            "verdict": verdict,
        }))?;
    } else {
        outln!(
            "kernel      {} ({}), preemption {}; mode {}",
            facts.kernel_release,
            facts.kernel_version,
            facts.preemption(),
            facts
                .preempt_mode
                .as_deref()
                .unwrap_or("unknown (mount debugfs to read /sys/kernel/debug/sched/preempt)")
        );
        outln!(
            "isolation   {}",
            if facts.cmdline_rt.is_empty() {
                "none on the kernel command line (isolcpus=, nohz_full=, rcu_nocbs=, irqaffinity=, idle=)".to_string()
            } else {
                facts.cmdline_rt.join(" ")
            }
        );
        outln!(
            "cpus        {} online; cpuidle driver {}; governor {}",
            facts.cpus_online,
            facts.cpuidle_driver.as_deref().unwrap_or("none"),
            if facts.governors.is_empty() {
                "none (no cpufreq)".to_string()
            } else {
                facts.governors.join(",")
            }
        );
        let lim = |v: Option<u64>| v.map_or("unlimited".to_string(), |v| v.to_string());
        outln!(
            "limits      sched_rt_runtime_us {}; RLIMIT_RTPRIO {}; RLIMIT_MEMLOCK {}",
            facts
                .sched_rt_runtime_us
                .map_or("?".to_string(), |v| v.to_string()),
            lim(facts.rlimit_rtprio),
            lim(facts.rlimit_memlock)
        );
        outln!("granted     {}", granted.summary());
        for w in &granted.warnings {
            outln!("            refused: {w}");
        }
        for r in [&hybrid, &sleep] {
            outln!(
                "measured    {:<6} {} s at {} µs: wake-up p50 {:.1} p99 {:.1} p99.9 {:.1} max {:.1} µs, {} {}, CPU {:.1} %",
                r.wait.name(),
                a.seconds,
                a.period_us,
                r.latency.p50_us,
                r.latency.p99_us,
                r.latency.p999_us,
                r.latency.max_us,
                r.overruns,
                if r.overruns == 1 {
                    "overrun"
                } else {
                    "overruns"
                },
                r.cpu_percent
            );
        }
        let l = loadavg();
        outln!(
            "load        {:.2} {:.2} {:.2} (other work on the machine disturbs the figures)",
            l[0],
            l[1],
            l[2]
        );
        outln!(
            "verdict     {} for a {} µs loop (limits: hybrid wake-up p99 ≤ {p99_lim} µs, max ≤ {max_lim} µs, no overrun)",
            match verdict.fitness {
                Fitness::Fit => "FIT",
                Fitness::Marginal => "MARGINAL (fit for trials)",
                Fitness::Unfit => "NOT FIT",
            },
            a.period_us
        );
        for r in &verdict.reasons {
            outln!("            {r}");
        }
    }
    if verdict.fitness == Fitness::Unfit {
        bail!(
            "this machine is not fit for a {} µs loop: {}",
            a.period_us,
            verdict.reasons.join("; ")
        );
    }
    Ok(())
}
