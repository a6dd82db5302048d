//! Per-thread CPU time for benchmarks (`railmill bench robot`, `cargo bench`): on a shared
//! machine wall-clock batches include time the thread spent descheduled; the thread's own CPU
//! clock does not.

/// The states the benchmarks cycle through (`cargo bench`, `railmill bench robot`, the
/// instruction-count probe): 16 `(q, q̇, x)` near the home posture, x a joint vector used as
/// q̈ or τ, varied so that no call sees the inputs of the previous one.
pub fn bench_states<const N: usize>(
    m: &crate::RobotModel<N>,
) -> Vec<(crate::JointVec<N>, crate::JointVec<N>, crate::JointVec<N>)> {
    use crate::JointVec;
    (0..16)
        .map(|k| {
            let s = k as f64 / 16.0;
            let q = m.home() + JointVec::from_fn(|i, _| 0.05 * (s * 6.0 + i as f64).sin());
            let qd = JointVec::from_fn(|i, _| 0.3 * (s * 5.0 + 2.0 * i as f64).cos());
            let x = JointVec::from_fn(|i, _| 2.0 * (s * 3.0 + 0.7 * i as f64).sin());
            (q, qd, x)
        })
        .collect()
}

/// CPU time consumed by the calling thread, ns (falls back to a monotonic wall clock where the
/// thread CPU clock is unavailable).
pub fn thread_cpu_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable `timespec` owned by this frame, which is all
    // `clock_gettime` writes; the clock id is a constant the kernel either supports (returns 0)
    // or rejects with -1 without touching `ts`.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        use std::sync::OnceLock;
        static T0: OnceLock<std::time::Instant> = OnceLock::new();
        return T0.get_or_init(std::time::Instant::now).elapsed().as_nanos() as u64;
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}
