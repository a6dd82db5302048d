//! Real-time plumbing: memory locking, SCHED_FIFO, CPU pinning (each tried, each falling
//! back with a warning where the process is not permitted), an absolute-deadline timer
//! (`clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`), and cycle-timing histograms.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// What the loop asks of the OS.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RtOptions {
    /// Lock all current and future pages in RAM (`mlockall`).
    pub lock_memory: bool,
    /// SCHED_FIFO priority (1..=99); `None` keeps the normal scheduler.
    pub fifo_priority: Option<i32>,
    /// Pin the loop thread to this CPU.
    pub cpu: Option<usize>,
}

impl Default for RtOptions {
    fn default() -> Self {
        Self {
            lock_memory: true,
            fifo_priority: Some(80),
            cpu: None,
        }
    }
}

impl RtOptions {
    /// Normal scheduling, nothing locked (the "without real-time" case).
    pub fn none() -> Self {
        Self {
            lock_memory: false,
            fifo_priority: None,
            cpu: None,
        }
    }
}

/// What the OS granted.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RtGranted {
    pub memory_locked: bool,
    pub fifo: bool,
    pub pinned: bool,
    /// One line per thing asked for and not granted.
    pub warnings: Vec<String>,
}

/// Applies `opts` to the calling thread. Never fails: what is not permitted is reported in
/// `warnings` and the loop runs without it.
pub fn apply(opts: &RtOptions) -> RtGranted {
    let mut g = RtGranted::default();
    if opts.lock_memory {
        // SAFETY: mlockall takes flags only and touches no memory of ours.
        let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if r == 0 {
            g.memory_locked = true;
        } else {
            g.warnings.push(format!(
                "mlockall failed ({}); pages may be swapped out (needs CAP_IPC_LOCK or a larger RLIMIT_MEMLOCK)",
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
            } else {
                g.warnings.push(format!(
                    "SCHED_FIFO {prio} not permitted ({}); running with normal scheduling (needs CAP_SYS_NICE or an rtprio limit)",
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
        } else {
            g.warnings.push(format!(
                "pinning to CPU {cpu} failed ({}); thread not pinned",
                std::io::Error::last_os_error()
            ));
        }
    }
    g
}

/// Returns the calling thread to normal scheduling (after a benchmark).
pub fn restore_normal_scheduling() {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: as in `apply`.
    unsafe {
        libc::sched_setscheduler(0, libc::SCHED_OTHER, &param);
    }
}

fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Monotonic clock, ns.
pub fn monotonic_ns() -> u64 {
    now_ns()
}

/// Sleeps to absolute deadlines on CLOCK_MONOTONIC, one period apart.
pub struct DeadlineTimer {
    next_ns: u64,
    period_ns: u64,
    /// Deadlines missed by more than a whole period (the grid was re-anchored).
    pub overruns: u64,
}

impl DeadlineTimer {
    /// First deadline one period from now.
    pub fn new(period: Duration) -> Self {
        let period_ns = period.as_nanos().max(1) as u64;
        Self {
            next_ns: now_ns() + period_ns,
            period_ns,
            overruns: 0,
        }
    }

    pub fn period(&self) -> Duration {
        Duration::from_nanos(self.period_ns)
    }

    /// The next absolute deadline, ns on CLOCK_MONOTONIC.
    pub fn next_deadline_ns(&self) -> u64 {
        self.next_ns
    }

    /// Sleeps until the next deadline; returns how late it woke, ns (the wake-up latency
    /// against the ideal grid). Does not allocate.
    pub fn wait(&mut self) -> u64 {
        let ts = libc::timespec {
            tv_sec: (self.next_ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (self.next_ns % 1_000_000_000) as libc::c_long,
        };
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
        let now = now_ns();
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

/// Cycle timing: wake-up latency against the deadline grid, period (time between wakes) and
/// execution time of the cycle body, all in ns.
pub struct CycleTiming {
    pub latency: Histogram<u64>,
    pub period: Histogram<u64>,
    pub exec: Histogram<u64>,
    last_wake: Option<u64>,
}

/// Percentiles of one histogram, µs.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Percentiles {
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    pub count: u64,
}

fn pct(h: &Histogram<u64>) -> Percentiles {
    Percentiles {
        p50_us: h.value_at_quantile(0.5) as f64 / 1e3,
        p99_us: h.value_at_quantile(0.99) as f64 / 1e3,
        max_us: h.max() as f64 / 1e3,
        count: h.len(),
    }
}

impl Default for CycleTiming {
    fn default() -> Self {
        Self::new()
    }
}

impl CycleTiming {
    /// Histograms from 1 ns to 10 s at 3 significant digits, allocated here, never again.
    pub fn new() -> Self {
        let h = || {
            Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3)
                .expect("static histogram bounds are valid")
        };
        Self {
            latency: h(),
            period: h(),
            exec: h(),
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
    pub fn latency_us(&self) -> Percentiles {
        pct(&self.latency)
    }
    pub fn period_us(&self) -> Percentiles {
        pct(&self.period)
    }
    pub fn exec_us(&self) -> Percentiles {
        pct(&self.exec)
    }
}

/// One `bench rt` run.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRtRun {
    pub scheduling: String,
    pub granted: RtGranted,
    pub period_us: f64,
    pub seconds: f64,
    pub cycles: u64,
    pub overruns: u64,
    /// Wake-up latency against the absolute deadline grid (the loop's period jitter).
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    /// Measured period between wake-ups, µs.
    pub period_measured: Percentiles,
}

/// Runs an empty 1-kHz-style loop on the deadline timer for `seconds` and reports its
/// wake-up latency. The calling thread gets `opts` for the run and normal scheduling after.
pub fn bench_loop(period: Duration, seconds: f64, opts: &RtOptions) -> BenchRtRun {
    let granted = apply(opts);
    let mut timing = CycleTiming::new();
    let cycles = (seconds / period.as_secs_f64()).round().max(1.0) as u64;
    let mut timer = DeadlineTimer::new(period);
    for _ in 0..cycles {
        let late = timer.wait();
        timing.record_wake(late, now_ns());
    }
    if granted.fifo {
        restore_normal_scheduling();
    }
    let l = timing.latency_us();
    BenchRtRun {
        scheduling: if granted.fifo {
            format!("SCHED_FIFO {}", opts.fifo_priority.unwrap_or(0))
        } else {
            "SCHED_OTHER".into()
        },
        granted,
        period_us: period.as_secs_f64() * 1e6,
        seconds,
        cycles,
        overruns: timer.overruns,
        p50_us: l.p50_us,
        p99_us: l.p99_us,
        max_us: l.max_us,
        period_measured: timing.period_us(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadline_timer_keeps_an_absolute_grid() {
        let mut t = DeadlineTimer::new(Duration::from_millis(2));
        let first = t.next_deadline_ns();
        let start = now_ns();
        for _ in 0..10 {
            t.wait();
            // a slow cycle body does not shift the grid (a relative sleep would)
            std::thread::sleep(Duration::from_micros(500));
        }
        assert!(
            now_ns() - start >= 19_000_000,
            "never wakes before its deadlines"
        );
        if t.overruns == 0 {
            assert_eq!(
                t.next_deadline_ns(),
                first + 10 * 2_000_000,
                "deadlines exactly one period apart"
            );
        } else {
            // a loaded machine missed a whole period: the grid was re-anchored later, never earlier
            assert!(t.next_deadline_ns() > first + 10 * 2_000_000);
        }
    }

    #[test]
    fn timing_records_without_allocating() {
        let mut tm = CycleTiming::new();
        assert_no_alloc::assert_no_alloc(|| {
            for i in 0..1000u64 {
                tm.record_wake(i * 10, 1_000_000 * i);
                tm.record_exec(5_000 + i);
            }
        });
        assert_eq!(tm.latency.len(), 1000);
        assert!(tm.period_us().p50_us > 999.0 && tm.period_us().p50_us < 1001.0);
    }

    #[test]
    fn unpermitted_requests_fall_back_with_warnings() {
        let g = apply(&RtOptions {
            lock_memory: false,
            fifo_priority: Some(150),
            cpu: Some(100_000),
        });
        assert!(!g.fifo && !g.pinned);
        assert_eq!(g.warnings.len(), 2, "{:?}", g.warnings);
    }
}
