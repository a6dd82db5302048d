//! Real-time plumbing: what the loop asks of the OS (memory locking, SCHED_FIFO, CPU pinning,
//! the minimum timer slack: each tried, each reported when refused), how it waits for its
//! next deadline (sleep, hybrid, spin), and the cycle-timing histograms.
//!
//! **Waiting.** `Sleep` is `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)` to the deadline:
//! no CPU burnt, but every wake-up pays the OS's wake-up cost — on a virtual machine whose
//! idle vCPU halts, tens to hundreds of µs. `Hybrid` sleeps to `spin_margin_us` before the
//! deadline and spins from there (reading the vDSO clock, with the CPU's relax hint,
//! `std::hint::spin_loop`) to the deadline: the wake-up cost is paid inside the margin, and
//! the loop starts within the clock read of its deadline whenever the sleep woke within the
//! margin. The trade is explicit: one core's time for `spin_margin_us / period` of every
//! period, for deadline accuracy. `Spin` spins the whole period (a whole core; for
//! measurement). Every spin ends at a deadline the loop computed before it began, so no wait
//! is unbounded.
//!
//! (About 500 lines of code; the unit tests of the waits and histograms below make the file longer.)

use hdrhistogram::Histogram;
use railmill_core::SpecError;
use railmill_core::spec::{Checker, Range};
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// How the loop waits for its next deadline (`rt.wait`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum WaitStrategy {
    /// Sleep to the deadline (absolute `clock_nanosleep`).
    Sleep,
    /// Sleep to `spin_margin_us` before the deadline, spin the rest.
    #[default]
    Hybrid,
    /// Spin the whole period.
    Spin,
}

impl WaitStrategy {
    pub const ALL: [WaitStrategy; 3] = [Self::Sleep, Self::Hybrid, Self::Spin];
    pub fn name(self) -> &'static str {
        match self {
            Self::Sleep => "sleep",
            Self::Hybrid => "hybrid",
            Self::Spin => "spin",
        }
    }
}

/// Default `rt.spin_margin_us`: above the p99 wake-up latency of a SCHED_FIFO sleep on the
/// 2-core development VM (50–100 µs under load), for 15 % of a core at 1 kHz. `railmill
/// bench rt` measures the machine at hand and suggests a margin from the sleep's p99.9
/// (130–500 µs on that VM, depending on its load): docs/cell.md, "Real time".
pub const DEFAULT_SPIN_MARGIN_US: f64 = 150.0;

/// `[rt]` of a cell file: what the loop asks of the OS and how it waits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RtOptions {
    /// Lock all current and future pages in RAM (`mlockall`).
    pub lock_memory: bool,
    /// SCHED_FIFO priority (1..=99); `None` keeps the normal scheduler.
    pub fifo_priority: Option<i32>,
    /// Pin the loop thread to this CPU.
    pub cpu: Option<usize>,
    /// Refuse to run when anything asked for here is not granted (default: run without it
    /// and say so).
    pub require: bool,
    /// How the loop waits for its deadline (`hybrid` by default; `sleep` turns the spin off).
    /// Over RSI, where the robot's telegram paces the loop, `hybrid` busy-polls the socket
    /// from `spin_margin_us` before the telegram is expected to `spin_margin_us` after.
    pub wait: WaitStrategy,
    /// The hybrid wait's spin before each deadline (and the RSI poll window's half-width),
    /// µs, 0 ≤ margin < the period.
    pub spin_margin_us: f64,
    /// Set the loop thread's timer slack to its minimum, 1 ns (`PR_SET_TIMERSLACK`; the
    /// default slack of a normal thread is 50 µs, added to every sleep; SCHED_FIFO threads
    /// have none).
    pub min_timerslack: bool,
}

impl Default for RtOptions {
    fn default() -> Self {
        Self {
            lock_memory: true,
            fifo_priority: Some(80),
            cpu: None,
            require: false,
            wait: WaitStrategy::Hybrid,
            spin_margin_us: DEFAULT_SPIN_MARGIN_US,
            min_timerslack: true,
        }
    }
}

impl RtOptions {
    /// Normal scheduling, nothing locked, plain sleep (the "without real-time" case).
    pub fn none() -> Self {
        Self {
            lock_memory: false,
            fifo_priority: None,
            cpu: None,
            require: false,
            wait: WaitStrategy::Sleep,
            spin_margin_us: DEFAULT_SPIN_MARGIN_US,
            min_timerslack: false,
        }
    }

    /// The spin margin, ns.
    pub fn margin_ns(&self) -> u64 {
        (self.spin_margin_us * 1e3).round().max(0.0) as u64
    }

    /// Range checks against the loop period `period_s`; the error names the key, the value
    /// and what is allowed.
    pub fn validate(&self, c: &Checker, period_s: f64) -> Result<(), SpecError> {
        if let Some(prio) = self.fifo_priority {
            c.range_int("rt.fifo_priority", prio, 1, 99)?;
        }
        let period_us = period_s * 1e6;
        c.check_because(
            "rt.spin_margin_us",
            self.spin_margin_us,
            Range::Below(0.0, period_us),
            format_args!("below the loop period ({period_us} µs)"),
        )?;
        if let Some(cpu) = self.cpu {
            let n = online_cpus();
            c.check_because(
                "rt.cpu",
                cpu,
                Range::Closed(0.0, n.saturating_sub(1) as f64),
                "no such CPU on this machine",
            )?;
        }
        Ok(())
    }
}

/// CPUs online on this machine (CPU numbers 0..n).
pub fn online_cpus() -> usize {
    // SAFETY: sysconf takes a constant and touches no memory of ours.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    if n < 1 { 1 } else { n as usize }
}

/// What the OS granted.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RtGranted {
    pub memory_locked: bool,
    pub fifo: bool,
    /// The SCHED_FIFO priority granted.
    pub fifo_priority: Option<i32>,
    pub pinned: bool,
    /// The CPU the thread was pinned to.
    pub cpu: Option<usize>,
    /// The thread's timer slack after `apply`, ns.
    pub timerslack_ns: u64,
    /// One line per thing asked for and not granted.
    pub warnings: Vec<String>,
}

impl RtGranted {
    /// Everything asked for was granted.
    pub fn complete(&self) -> bool {
        self.warnings.is_empty()
    }
    /// One line: what the loop runs with.
    pub fn summary(&self) -> String {
        let mut s = vec![match self.fifo_priority {
            Some(p) if self.fifo => format!("SCHED_FIFO {p}"),
            _ => "SCHED_OTHER".to_string(),
        }];
        s.push(if self.memory_locked {
            "memory locked".into()
        } else {
            "memory not locked".into()
        });
        s.push(match self.cpu {
            Some(c) if self.pinned => format!("pinned to CPU {c}"),
            _ => "not pinned".into(),
        });
        s.push(format!("timer slack {} ns", self.timerslack_ns));
        s.join(", ")
    }
}

/// Applies `opts` to the calling thread (`mlockall` to the whole process). Never fails: what
/// is not permitted is reported in `warnings`; the caller decides whether to run without it
/// (`opts.require`).
pub fn apply(opts: &RtOptions) -> RtGranted {
    let mut g = RtGranted::default();
    if opts.lock_memory {
        // SAFETY: mlockall takes flags only and touches no memory of ours.
        let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if r == 0 {
            g.memory_locked = true;
        } else {
            g.warnings.push(format!(
                "mlockall refused ({}); pages may be swapped out (needs CAP_IPC_LOCK or a larger RLIMIT_MEMLOCK)",
                std::io::Error::last_os_error()
            ));
        }
    }
    if let Some(prio) = opts.fifo_priority {
        if !(1..=99).contains(&prio) {
            g.warnings.push(format!(
                "SCHED_FIFO priority {prio} outside 1..=99; normal scheduling kept"
            ));
        } else {
            let param = libc::sched_param {
                sched_priority: prio,
            };
            // SAFETY: `param` is a valid sched_param that lives for the call; pid 0 = this thread.
            let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
            if r == 0 {
                g.fifo = true;
                g.fifo_priority = Some(prio);
            } else {
                g.warnings.push(format!(
                    "SCHED_FIFO {prio} refused ({}); running with normal scheduling (needs CAP_SYS_NICE or an rtprio limit)",
                    std::io::Error::last_os_error()
                ));
            }
        }
    }
    if let Some(cpu) = opts.cpu {
        // SAFETY: cpu_set_t is plain data; CPU_ZERO/CPU_SET write only into `set`, which we
        // own; sched_setaffinity reads `size_of::<cpu_set_t>()` bytes from it.
        let r = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_ZERO(&mut set);
            if cpu < libc::CPU_SETSIZE as usize {
                libc::CPU_SET(cpu, &mut set);
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
            } else {
                -1
            }
        };
        if r == 0 {
            g.pinned = true;
            g.cpu = Some(cpu);
        } else {
            g.warnings.push(format!(
                "pinning to CPU {cpu} refused ({}); thread not pinned",
                std::io::Error::last_os_error()
            ));
        }
    }
    if opts.min_timerslack {
        // SAFETY: PR_SET_TIMERSLACK takes an integer argument and touches no memory.
        let r = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) };
        if r != 0 {
            g.warnings.push(format!(
                "PR_SET_TIMERSLACK 1 ns refused ({})",
                std::io::Error::last_os_error()
            ));
        }
    }
    // SAFETY: PR_GET_TIMERSLACK takes no pointer and returns the slack.
    let slack = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0) };
    g.timerslack_ns = slack.max(0) as u64;
    g
}

/// What [`apply`] would grant, found on a throwaway thread: the scheduling class and the CPU
/// affinity die with it, `mlockall` (process-wide) stays, as the loop asks for it anyway.
/// For a decision (`rt.require`) and a log header before the loop thread applies `opts`.
pub fn probe(opts: &RtOptions) -> RtGranted {
    let o = opts.clone();
    std::thread::spawn(move || apply(&o))
        .join()
        .unwrap_or_else(|_| RtGranted {
            warnings: vec!["the real-time probe thread panicked".into()],
            ..RtGranted::default()
        })
}

/// Returns the calling thread to normal scheduling (after a benchmark or a run).
pub fn restore_normal_scheduling() {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: as in `apply`.
    unsafe {
        libc::sched_setscheduler(0, libc::SCHED_OTHER, &param);
    }
}

fn clock_ns(clock: libc::clockid_t) -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec.
    unsafe {
        libc::clock_gettime(clock, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Monotonic clock, ns.
pub fn monotonic_ns() -> u64 {
    clock_ns(libc::CLOCK_MONOTONIC)
}

/// Wall clock (the clock of the kernel's packet time stamps), ns since the epoch.
pub fn realtime_ns() -> u64 {
    clock_ns(libc::CLOCK_REALTIME)
}

/// CPU time the calling thread has used, ns.
pub fn thread_cpu_ns() -> u64 {
    clock_ns(libc::CLOCK_THREAD_CPUTIME_ID)
}

fn timespec(ns: u64) -> libc::timespec {
    libc::timespec {
        tv_sec: (ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (ns % 1_000_000_000) as libc::c_long,
    }
}

/// Sleeps to `t_ns` on CLOCK_MONOTONIC (absolute; interrupted sleeps resume).
pub fn sleep_until_ns(t_ns: u64) {
    let ts = timespec(t_ns);
    loop {
        // SAFETY: `ts` is a valid timespec; the remainder pointer may be null with TIMER_ABSTIME.
        let r = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if r != libc::EINTR {
            break;
        }
    }
}

/// Spins (relax hint) until CLOCK_MONOTONIC reaches `t_ns`; returns the time it read last.
pub fn spin_until_ns(t_ns: u64) -> u64 {
    loop {
        let now = monotonic_ns();
        if now >= t_ns {
            return now;
        }
        std::hint::spin_loop();
    }
}

/// Waits for `deadline_ns` the way `wait` says (`margin_ns`: the hybrid's spin); returns
/// the monotonic time the wait ended at.
pub fn wait_until_ns(deadline_ns: u64, wait: WaitStrategy, margin_ns: u64) -> u64 {
    match wait {
        WaitStrategy::Sleep => {
            sleep_until_ns(deadline_ns);
            monotonic_ns()
        }
        WaitStrategy::Hybrid => {
            let wake = deadline_ns.saturating_sub(margin_ns);
            if monotonic_ns() < wake {
                sleep_until_ns(wake);
            }
            spin_until_ns(deadline_ns)
        }
        WaitStrategy::Spin => spin_until_ns(deadline_ns),
    }
}

/// Waits for absolute deadlines on CLOCK_MONOTONIC, one period apart.
pub struct DeadlineTimer {
    next_ns: u64,
    period_ns: u64,
    wait: WaitStrategy,
    margin_ns: u64,
    /// Deadlines missed by more than a whole period (the grid was re-anchored).
    pub overruns: u64,
}

impl DeadlineTimer {
    /// First deadline one period from now; waits by sleeping.
    pub fn new(period: Duration) -> Self {
        Self::with_wait(period, WaitStrategy::Sleep, Duration::ZERO)
    }

    /// First deadline one period from now; waits as `wait` says, spinning `margin` before
    /// each deadline in the hybrid wait (at most one period).
    pub fn with_wait(period: Duration, wait: WaitStrategy, margin: Duration) -> Self {
        let period_ns = period.as_nanos().max(1) as u64;
        Self {
            next_ns: monotonic_ns() + period_ns,
            period_ns,
            wait,
            margin_ns: (margin.as_nanos() as u64).min(period_ns),
            overruns: 0,
        }
    }

    pub fn period(&self) -> Duration {
        Duration::from_nanos(self.period_ns)
    }

    pub fn strategy(&self) -> WaitStrategy {
        self.wait
    }

    /// The next absolute deadline, ns on CLOCK_MONOTONIC.
    pub fn next_deadline_ns(&self) -> u64 {
        self.next_ns
    }

    /// Waits for the next deadline; returns how late it woke, ns (the wake-up latency
    /// against the ideal grid). Does not allocate.
    pub fn wait(&mut self) -> u64 {
        let now = wait_until_ns(self.next_ns, self.wait, self.margin_ns);
        let late = now.saturating_sub(self.next_ns);
        self.next_ns += self.period_ns;
        if now > self.next_ns {
            // more than a period behind: skip the missed deadlines rather than bursting
            self.overruns += 1;
            self.next_ns = now + self.period_ns;
        }
        late
    }
}

/// Cycle timing: wake-up latency (against the deadline grid, or after the robot's telegram
/// arrived), period (time between wakes), execution time of the cycle body, and answer
/// latency (robot telegram received → answer sent), all in ns.
pub struct CycleTiming {
    pub latency: Histogram<u64>,
    pub period: Histogram<u64>,
    pub exec: Histogram<u64>,
    pub answer: Histogram<u64>,
    last_wake: Option<u64>,
}

/// Percentiles of one histogram, µs.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Percentiles {
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub count: u64,
}

/// Percentiles of a histogram of ns values, µs.
pub fn percentiles(h: &Histogram<u64>) -> Percentiles {
    Percentiles {
        p50_us: h.value_at_quantile(0.5) as f64 / 1e3,
        p99_us: h.value_at_quantile(0.99) as f64 / 1e3,
        p999_us: h.value_at_quantile(0.999) as f64 / 1e3,
        max_us: h.max() as f64 / 1e3,
        count: h.len(),
    }
}

/// A histogram from 1 ns to 10 s at 3 significant digits (allocated here, never again).
pub fn ns_histogram() -> Histogram<u64> {
    Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3)
        .expect("static histogram bounds are valid")
}

impl Default for CycleTiming {
    fn default() -> Self {
        Self::new()
    }
}

impl CycleTiming {
    pub fn new() -> Self {
        Self {
            latency: ns_histogram(),
            period: ns_histogram(),
            exec: ns_histogram(),
            answer: ns_histogram(),
            last_wake: None,
        }
    }
    /// Records a wake-up (`late_ns` after its deadline) at `wake_ns`.
    pub fn record_wake(&mut self, late_ns: u64, wake_ns: u64) {
        self.latency.saturating_record(late_ns.max(1));
        if let Some(prev) = self.last_wake {
            self.period
                .saturating_record(wake_ns.saturating_sub(prev).max(1));
        }
        self.last_wake = Some(wake_ns);
    }
    pub fn record_exec(&mut self, ns: u64) {
        self.exec.saturating_record(ns.max(1));
    }
    pub fn record_answer(&mut self, ns: u64) {
        self.answer.saturating_record(ns.max(1));
    }
    pub fn latency_us(&self) -> Percentiles {
        percentiles(&self.latency)
    }
    pub fn period_us(&self) -> Percentiles {
        percentiles(&self.period)
    }
    pub fn exec_us(&self) -> Percentiles {
        percentiles(&self.exec)
    }
    pub fn answer_us(&self) -> Percentiles {
        percentiles(&self.answer)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadline_timer_keeps_an_absolute_grid() {
        for wait in WaitStrategy::ALL {
            let mut t = DeadlineTimer::with_wait(
                Duration::from_millis(2),
                wait,
                Duration::from_micros(200),
            );
            let first = t.next_deadline_ns();
            let start = monotonic_ns();
            for _ in 0..10 {
                let deadline = t.next_deadline_ns();
                let late = t.wait();
                let woke = monotonic_ns();
                // never wakes before its deadline; the lateness is measured against it
                assert!(woke >= deadline + late, "{wait:?}");
                // a slow cycle body does not shift the grid (a relative sleep would)
                std::thread::sleep(Duration::from_micros(500));
            }
            assert!(
                monotonic_ns() - start >= 19_000_000,
                "{wait:?}: never wakes before its deadlines"
            );
            if t.overruns == 0 {
                assert_eq!(
                    t.next_deadline_ns(),
                    first + 10 * 2_000_000,
                    "{wait:?}: deadlines exactly one period apart"
                );
            } else {
                // a loaded machine missed a whole period: the grid was re-anchored later
                assert!(t.next_deadline_ns() > first + 10 * 2_000_000);
            }
        }
    }

    #[test]
    fn the_hybrid_wait_spins_only_its_margin() {
        // 20 periods of 5 ms with a 500 µs margin: the thread is on CPU for about a tenth of
        // the time (the spin), a sleeping wait for almost none, a spinning one for all of it
        // (unless descheduled). CPU time is only ever less than wall time.
        let run = |wait| {
            let mut t = DeadlineTimer::with_wait(
                Duration::from_millis(5),
                wait,
                Duration::from_micros(500),
            );
            let (c0, w0) = (thread_cpu_ns(), monotonic_ns());
            for _ in 0..20 {
                t.wait();
            }
            (thread_cpu_ns() - c0) as f64 / (monotonic_ns() - w0) as f64
        };
        let sleep = run(WaitStrategy::Sleep);
        let hybrid = run(WaitStrategy::Hybrid);
        assert!(sleep < 0.05, "sleep burnt {sleep}");
        assert!(hybrid < 0.5, "hybrid burnt {hybrid}");
        assert!(
            hybrid > sleep,
            "hybrid {hybrid} spins, sleep {sleep} does not"
        );
    }

    #[test]
    fn timing_records_without_allocating() {
        let mut tm = CycleTiming::new();
        let mut t = DeadlineTimer::with_wait(
            Duration::from_micros(200),
            WaitStrategy::Hybrid,
            Duration::from_micros(50),
        );
        assert_no_alloc::assert_no_alloc(|| {
            for i in 0..1000u64 {
                tm.record_wake(i * 10, 1_000_000 * i);
                tm.record_exec(5_000 + i);
                tm.record_answer(7_000 + i);
            }
            for _ in 0..20 {
                t.wait();
            }
        });
        assert_eq!(tm.latency.len(), 1000);
        assert_eq!(tm.answer.len(), 1000);
        assert!(tm.period_us().p50_us > 999.0 && tm.period_us().p50_us < 1001.0);
        let a = tm.answer_us();
        assert!(a.p50_us < a.p99_us && a.p99_us <= a.p999_us && a.p999_us <= a.max_us);
    }

    #[test]
    fn unpermitted_requests_are_reported() {
        let g = apply(&RtOptions {
            fifo_priority: Some(150),
            cpu: Some(100_000),
            ..RtOptions::none()
        });
        assert!(!g.fifo && !g.pinned && !g.complete());
        assert_eq!(g.warnings.len(), 2, "{:?}", g.warnings);
        assert!(g.summary().contains("SCHED_OTHER") && g.summary().contains("not pinned"));
    }

    #[test]
    fn the_minimum_timer_slack_is_set_on_the_thread() {
        let g = std::thread::spawn(|| {
            apply(&RtOptions {
                min_timerslack: true,
                ..RtOptions::none()
            })
        })
        .join()
        .unwrap();
        assert_eq!(g.timerslack_ns, 1, "{g:?}");
        let d = std::thread::spawn(|| apply(&RtOptions::none()))
            .join()
            .unwrap();
        assert!(
            d.timerslack_ns > 1,
            "a normal thread keeps its slack: {d:?}"
        );
    }

    #[test]
    fn bad_options_name_the_key() {
        let ok = RtOptions::default();
        ok.validate(&Checker::new("t"), 0.001).unwrap();
        let e = RtOptions {
            spin_margin_us: 1000.0,
            ..ok.clone()
        }
        .validate(&Checker::new("t"), 0.001)
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("rt.spin_margin_us = 1000") && e.contains("1000 µs"),
            "{e}"
        );
        let e = RtOptions {
            spin_margin_us: -1.0,
            ..ok.clone()
        }
        .validate(&Checker::new("t"), 0.004)
        .unwrap_err()
        .to_string();
        assert!(e.contains("rt.spin_margin_us = -1"), "{e}");
        let e = RtOptions {
            cpu: Some(online_cpus()),
            ..ok.clone()
        }
        .validate(&Checker::new("t"), 0.004)
        .unwrap_err()
        .to_string();
        assert!(e.contains("rt.cpu") && e.contains("no such CPU"), "{e}");
        let e = RtOptions {
            fifo_priority: Some(0),
            ..ok
        }
        .validate(&Checker::new("t"), 0.004)
        .unwrap_err()
        .to_string();
        assert!(e.contains("rt.fifo_priority = 0"), "{e}");
    }
}
