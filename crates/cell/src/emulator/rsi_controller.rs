//! A KUKA controller's RSI side: the IPOC clock, `<Rob>` every cycle, the `<Sen>` answers applied to the plant.

use crate::rsi::{self, RobFrame, RsiTags, Six, TELEGRAM_CAPACITY};
use crate::rsi_driver::CorrectionMode;
use railmill_control::hw::JointCommand;
use serde::Serialize;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::EmulatedPlant;

/// Faults the RSI emulator can inject.
#[derive(Debug, Clone, Default)]
pub struct RsiFaults {
    /// Stop sending telegrams at this time since start, for `pause_for_s` (a late robot).
    pub pause_after_s: Option<f64>,
    pub pause_for_s: f64,
}

/// RSI emulator settings.
#[derive(Debug, Clone)]
pub struct RsiEmulatorConfig {
    /// The robot's own socket.
    pub bind: SocketAddr,
    /// Where the sensor (the PC running the driver) listens.
    pub sensor: SocketAddr,
    pub tags: RsiTags,
    /// Interpolation cycle, s (4 ms).
    pub cycle_s: f64,
    pub ipoc_start: u64,
    /// IPOC increment per cycle (4 for a 4 ms cycle in ms ticks).
    pub ipoc_step: u64,
    pub mode: CorrectionMode,
    /// Late or invalid answers tolerated before RSI breaks off.
    pub timeout_packets: u64,
    /// Stop after this many cycles (None: until stopped).
    pub max_cycles: Option<u64>,
    pub faults: RsiFaults,
    /// Scheduling of the robot thread (a robot controller is a real-time system): by default
    /// SCHED_FIFO 40 where permitted, below a loop at 50; its `wait` keeps the interpolation
    /// clock (by default a plain sleep). Tests on one machine put it above the loop on the
    /// loop's CPU (see `tests/it/common::colocated_rt`).
    pub rt: crate::rt::RtOptions,
}

impl RsiEmulatorConfig {
    pub fn loopback(sensor: SocketAddr) -> Self {
        Self {
            bind: SocketAddr::from(([127, 0, 0, 1], 0)),
            sensor,
            tags: RsiTags::default(),
            cycle_s: 0.004,
            ipoc_start: 123_456,
            ipoc_step: 4,
            mode: CorrectionMode::Absolute,
            timeout_packets: 100,
            max_cycles: None,
            faults: RsiFaults::default(),
            rt: crate::rt::RtOptions {
                fifo_priority: Some(40),
                ..crate::rt::RtOptions::none()
            },
        }
    }
}

/// Counters of the RSI emulator.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq, Eq)]
pub struct RsiEmuStats {
    pub cycles: u64,
    pub accepted: u64,
    /// Cycles without a valid answer in time.
    pub late: u64,
    /// Answers that did not parse, had the wrong type or a wrong IPOC.
    pub invalid: u64,
    /// Datagrams from an address other than the sensor.
    pub foreign: u64,
    /// Answers to an earlier telegram (arrived after their cycle).
    pub stale_answers: u64,
    /// Times this thread fell more than a cycle behind its grid and re-anchored it.
    pub resync: u64,
    pub broke_off: bool,
}

/// A running RSI emulator; stops and joins on drop.
pub struct RsiEmulator {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<RsiEmuStats>>,
    live: Arc<Mutex<RsiEmuStats>>,
    pub addr: SocketAddr,
}

impl RsiEmulator {
    pub fn spawn<const N: usize, P: EmulatedPlant<N> + 'static>(
        cfg: RsiEmulatorConfig,
        plant: Arc<Mutex<P>>,
    ) -> std::io::Result<Self> {
        if N != 7 {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "the RSI emulator maps 7 joints (E1 + A1..A6)",
            ));
        }
        if !(cfg.cycle_s.is_finite() && cfg.cycle_s >= 0.0005 && cfg.cycle_s <= 0.1) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("RSI cycle {} s outside 0.0005..=0.1", cfg.cycle_s),
            ));
        }
        let sock = UdpSocket::bind(cfg.bind)?;
        let addr = sock.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let live = Arc::new(Mutex::new(RsiEmuStats::default()));
        let (s2, l2) = (stop.clone(), live.clone());
        let thread = std::thread::spawn(move || rsi_robot::<N, P>(sock, cfg, plant, &s2, &l2));
        Ok(Self {
            stop,
            thread: Some(thread),
            live,
            addr,
        })
    }

    pub fn stats(&self) -> RsiEmuStats {
        *self.live.lock().unwrap_or_else(|p| p.into_inner())
    }
    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(|t| t.is_finished())
    }
    pub fn stop_flag(&self) -> Arc<AtomicBool> {
        self.stop.clone()
    }
    pub fn shutdown(mut self) -> RsiEmuStats {
        self.join()
    }
    /// Waits for the emulator to end by itself (max_cycles, break-off or the stop flag).
    pub fn join(&mut self) -> RsiEmuStats {
        if let Some(t) = self.thread.take() {
            if let Ok(s) = t.join() {
                return s;
            }
        }
        self.stats()
    }
    fn stop_and_join(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        self.join();
    }
}

impl Drop for RsiEmulator {
    fn drop(&mut self) {
        self.stop_and_join();
    }
}

fn lock<P>(p: &Mutex<P>) -> std::sync::MutexGuard<'_, P> {
    p.lock().unwrap_or_else(|e| e.into_inner())
}

fn rsi_robot<const N: usize, P: EmulatedPlant<N>>(
    sock: UdpSocket,
    cfg: RsiEmulatorConfig,
    plant: Arc<Mutex<P>>,
    stop: &AtomicBool,
    live: &Mutex<RsiEmuStats>,
) -> RsiEmuStats {
    // A robot controller is a real-time system: SCHED_FIFO where permitted (else as is).
    let _ = crate::rt::apply(&cfg.rt);
    let mut st = RsiEmuStats::default();
    let cycle = Duration::from_secs_f64(cfg.cycle_s);
    let mut out = Vec::with_capacity(TELEGRAM_CAPACITY);
    let mut buf = [0u8; 8192];
    let mut ipoc = cfg.ipoc_start;
    let q_base = lock(&plant).joint_state().q;
    let mut q_cmd = q_base;
    let t0 = Instant::now();
    let mut next = t0;
    let mut faulty = 0u64;
    let mut cycles = 0u64;
    let mut attached = false;
    'run: while !stop.load(Ordering::Relaxed) {
        if cfg.max_cycles.is_some_and(|m| cycles >= m) {
            break;
        }
        let now_t = t0.elapsed().as_secs_f64();
        let paused = cfg
            .faults
            .pause_after_s
            .is_some_and(|a| now_t >= a && now_t < a + cfg.faults.pause_for_s);
        // the robot side: advance the plant one cycle and report it
        let js = {
            let mut p = lock(&plant);
            p.advance(cfg.cycle_s);
            p.joint_state()
        };
        cycles += 1;
        st.cycles = cycles;
        let deadline = next + cycle;
        if !paused {
            let mut a = [0.0; 6];
            let mut s = [0.0; 6];
            for i in 0..6 {
                a[i] = js.q[1 + i].to_degrees();
                s[i] = q_cmd[1 + i].to_degrees();
            }
            let frame = RobFrame {
                ipoc,
                cart_actual: None,
                cart_setpoint: None,
                axis_actual: Some(Six::all(a)),
                axis_setpoint: Some(Six::all(s)),
                ext_actual: Some(Six::all([js.q[0] * 1e3, 0.0, 0.0, 0.0, 0.0, 0.0])),
                delay: Some(faulty),
            };
            rsi::write_rob(&mut out, &cfg.tags, &frame);
            let _ = sock.send_to(&out, cfg.sensor);
            // The answer is due one cycle after the telegram left (if this thread was
            // scheduled late, the sensor still gets its cycle; the grid re-anchors below).
            let deadline = deadline.max(Instant::now() + cycle.mul_f64(0.9));
            // wait for the answer within this cycle
            let mut accepted = false;
            loop {
                let now = Instant::now();
                if now >= deadline {
                    break;
                }
                let _ =
                    sock.set_read_timeout(Some((deadline - now).max(Duration::from_micros(20))));
                if let Ok((n, from)) = sock.recv_from(&mut buf) {
                    {
                        if from != cfg.sensor {
                            st.foreign += 1;
                            continue;
                        }
                        match rsi::parse_sen(&buf[..n], &cfg.tags) {
                            Ok(sen) if sen.ipoc == ipoc => {
                                if let (Some(ac), Some(ec)) = (sen.axis_corr, sen.ext_corr) {
                                    let base = match cfg.mode {
                                        CorrectionMode::Absolute => q_base,
                                        CorrectionMode::Relative => q_cmd,
                                    };
                                    let mut q = base;
                                    q[0] += ec.v[0] * 1e-3;
                                    for i in 0..6 {
                                        q[1 + i] += ac.v[i].to_radians();
                                    }
                                    let qd = (q - q_cmd) / cfg.cycle_s;
                                    q_cmd = q;
                                    let cmd = JointCommand { q, qd };
                                    lock(&plant).command(&cmd);
                                }
                                st.accepted += 1;
                                accepted = true;
                                break;
                            }
                            Ok(sen)
                                if sen.ipoc < ipoc
                                    && (ipoc - sen.ipoc) % cfg.ipoc_step.max(1) == 0 =>
                            {
                                st.stale_answers += 1;
                            }
                            _ => {
                                st.invalid += 1;
                                faulty += 1;
                            }
                        }
                    }
                }
            }
            if accepted {
                attached = true;
            } else if attached {
                // Deliberate divergence from a controller: cycles before the first valid
                // answer are not counted (the emulator starts before the sensor does; a real
                // controller only starts RSI when its program switches it on).
                st.late += 1;
                faulty += 1;
                // HOLDON: the last valid correction stays applied (absolute mode: q_cmd holds)
            }
            if faulty > cfg.timeout_packets {
                st.broke_off = true;
                *live.lock().unwrap_or_else(|e| e.into_inner()) = st;
                break 'run;
            }
            ipoc += cfg.ipoc_step;
        }
        *live.lock().unwrap_or_else(|e| e.into_inner()) = st;
        next = deadline;
        let now = Instant::now();
        if next > now {
            // the robot's interpolation clock, kept with the wait its `rt` names
            let until = crate::rt::monotonic_ns() + (next - now).as_nanos() as u64;
            crate::rt::wait_until_ns(until, cfg.rt.wait, cfg.rt.margin_ns());
        } else if now > next + cycle {
            // This thread was held up by more than a cycle (a shared machine). A robot's
            // interpolation clock does not burst to catch up, and the plant has advanced one
            // cycle per telegram regardless: re-anchor the grid instead of sending the missed
            // telegrams back to back (which would squeeze several plant cycles into one
            // sensor period).
            st.resync += 1;
            next = now;
        }
    }
    st
}
