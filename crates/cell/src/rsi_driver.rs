//! KUKA RSI driver (the sensor side), behind [`RobotLink<7>`].
//!
//! RSI is robot-clocked: every interpolation cycle (4 ms) the controller sends a `<Rob>`
//! telegram and expects the `<Sen>` answer, carrying the same IPOC, within that cycle. The
//! cell loop therefore waits on [`RsiDriver::wait_frame`] instead of its own timer, runs the
//! control cycle, and answers at once with [`RobotLink::write_command`].
//!
//! Axis mapping of the paper's 7-DOF cell: joint 1 (the linear track, m) = external axis E1
//! (mm); joints 2..7 (rad) = robot axes A1..A6 (deg). Corrections are sent as `AKorr` +
//! `EKorr` (axis corrections): the controller resolves the redundancy of the track + arm
//! itself, so it must command axes; a Cartesian `RKorr` would let the robot controller
//! re-solve the arm's inverse kinematics and drop the null-space choice (the codec reads and
//! writes `RKorr` all the same).
//!
//! **Timing.** The kernel stamps every telegram on arrival (read back with `SIOCGSTAMPNS`
//! after each read). The driver reports two latencies per telegram: the *wake-up latency*
//! (arrival → the driver has it in hand) and the *answer latency* (arrival → the answer is
//! handed to the kernel), the robot's view of how late the PC is. How the driver waits for a
//! telegram is the loop's wait strategy ([`RsiDriver::set_wait`]): `sleep` blocks in `ppoll`
//! until the socket is readable (every telegram then pays the OS's wake-up cost); `hybrid`
//! blocks until `margin` before the telegram is expected (the previous one's arrival plus a
//! cycle) and busy-polls the socket from there to `margin` after, then blocks again; `spin`
//! busy-polls all the time. Every wait ends at the timeout it was given (the late-robot
//! watchdog's budget): a telegram that never comes is reported on time, spinning or not.
//!
//! (About 570 lines of code; the unit tests of the telegram exchange below make the file longer.)

use crate::rsi::{self, RobFrame, RsiTags, SenFrame, Six, TELEGRAM_CAPACITY};
use crate::rt::{self, WaitStrategy};
use nalgebra::SVector;
use railmill_control::hw::{JointCommand, JointState, RobotLink};
use serde::{Deserialize, Serialize};
use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;
use std::time::{Duration, Instant};

/// `SIOCGSTAMPNS` (asm-generic/sockios.h: `SIOCGSTAMPNS_OLD`, the 64-bit-time_t form on
/// 64-bit targets): the kernel's arrival time stamp of the last datagram read from the
/// socket, a `timespec` on CLOCK_REALTIME. The first call turns the stamps on.
const SIOCGSTAMPNS: libc::c_ulong = 0x8907;

/// Joints of the paper's cell.
pub const N: usize = 7;
type Q = SVector<f64, N>;

/// How the corrections are meant (the robot's RSI AXISCORR object `CorrMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum CorrectionMode {
    /// Correction = commanded position − position at RSI start.
    #[default]
    Absolute,
    /// Correction = this cycle's increment of the commanded position.
    Relative,
}

/// `[robot]` with `driver = "rsi"` in a cell file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RsiConfig {
    /// Local address the PC listens on (the robot's RSI_EthernetConfig IP_NUMBER:PORT).
    pub listen: String,
    /// The robot controller's IP (telegrams from elsewhere are ignored and counted);
    /// `None` accepts the first sender and then only it.
    pub robot_address: Option<String>,
    /// Element and type names as the robot's RSI configuration defines them.
    pub tags: RsiTags,
    pub mode: CorrectionMode,
    /// Seconds per IPOC tick (the KUKA IPOC counts milliseconds).
    pub ipoc_tick_s: f64,
    /// Largest joint step one cycle may command, rad (revolute) — beyond it the command is
    /// refused with an error, never clamped.
    pub max_step_rad: f64,
    /// Largest step of the linear track per cycle, m.
    pub max_step_m: f64,
}

impl Default for RsiConfig {
    fn default() -> Self {
        Self {
            listen: "0.0.0.0:49001".into(),
            robot_address: None,
            tags: RsiTags::default(),
            mode: CorrectionMode::Absolute,
            ipoc_tick_s: 0.001,
            max_step_rad: 0.01,
            max_step_m: 0.002,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RsiError {
    #[error("RSI: invalid address {value:?} for `{key}`: {reason}")]
    BadAddress {
        key: &'static str,
        value: String,
        reason: String,
    },
    #[error("RSI: cannot bind {addr}: {source}")]
    Bind {
        addr: String,
        source: std::io::Error,
    },
    #[error("RSI: socket error: {0}")]
    Io(std::io::Error),
    #[error("RSI: no robot telegram received yet")]
    NoFrame,
    #[error(
        "RSI: the robot telegram lacks {0} (check the tags against the robot's RSI configuration)"
    )]
    Incomplete(&'static str),
    #[error(
        "RSI: joint {joint} step {step:.6} exceeds the per-cycle limit {limit:.6} (robot.max_step_*)"
    )]
    StepTooLarge { joint: usize, step: f64, limit: f64 },
    #[error("RSI: non-finite command for joint {0}")]
    NonFinite(usize),
}

/// What the driver counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct RsiStats {
    pub telegrams: u64,
    pub malformed: u64,
    pub foreign: u64,
    /// Telegrams lacking the axes the driver needs.
    pub incomplete: u64,
    pub replies: u64,
    /// Robot telegrams superseded by a newer one before we answered (answered late = never).
    pub unanswered: u64,
    /// IPOC steps that were not one cycle (robot telegrams we never saw).
    pub ipoc_gaps: u64,
    /// write_command calls with no fresh telegram to answer.
    pub nothing_to_answer: u64,
    /// The robot's own late-packet counter (`Delay D`), last value.
    pub robot_delay: u64,
}

/// KUKA RSI driver.
pub struct RsiDriver {
    sock: UdpSocket,
    robot_ip: Option<IpAddr>,
    robot: Option<SocketAddr>,
    tags: RsiTags,
    mode: CorrectionMode,
    tick: f64,
    max_step: Q,
    buf: Box<[u8; 8193]>,
    out: Vec<u8>,
    frame: Option<RobFrame>,
    answered: bool,
    last_frame_at: Option<Instant>,
    q_ref: Option<Q>,
    last_cmd: Q,
    state: JointState<N>,
    prev_ipoc: Option<u64>,
    ipoc_step: Option<u64>,
    stats: RsiStats,
    epoch: Instant,
    wait: WaitStrategy,
    margin_ns: u64,
    period_ns: u64,
    /// The current telegram's arrival (kernel stamp), CLOCK_REALTIME ns.
    rx_real_ns: u64,
    /// When the next telegram is expected, CLOCK_MONOTONIC ns.
    expected_ns: Option<u64>,
    /// The current telegram's wake-up latency, ns.
    wake_ns: u64,
    /// The last answer's latency after its telegram's arrival, ns.
    answer_ns: u64,
}

fn parse_ip(key: &'static str, s: &str) -> Result<IpAddr, RsiError> {
    s.parse()
        .map_err(|e: std::net::AddrParseError| RsiError::BadAddress {
            key,
            value: s.into(),
            reason: e.to_string(),
        })
}

impl RsiDriver {
    pub fn bind(cfg: &RsiConfig) -> Result<Self, RsiError> {
        let listen: SocketAddr =
            cfg.listen
                .parse()
                .map_err(|e: std::net::AddrParseError| RsiError::BadAddress {
                    key: "robot.listen",
                    value: cfg.listen.clone(),
                    reason: e.to_string(),
                })?;
        let robot_ip = match &cfg.robot_address {
            Some(s) => Some(parse_ip("robot.robot_address", s)?),
            None => None,
        };
        let sock = UdpSocket::bind(listen).map_err(|source| RsiError::Bind {
            addr: cfg.listen.clone(),
            source,
        })?;
        Self::from_socket(sock, robot_ip, cfg)
    }

    pub fn from_socket(
        sock: UdpSocket,
        robot_ip: Option<IpAddr>,
        cfg: &RsiConfig,
    ) -> Result<Self, RsiError> {
        sock.set_nonblocking(true).map_err(RsiError::Io)?;
        let mut max_step = Q::repeat(cfg.max_step_rad);
        max_step[0] = cfg.max_step_m;
        Ok(Self {
            sock,
            robot_ip,
            robot: None,
            tags: cfg.tags.clone(),
            mode: cfg.mode,
            tick: cfg.ipoc_tick_s,
            max_step,
            buf: Box::new([0u8; 8193]),
            out: Vec::with_capacity(TELEGRAM_CAPACITY),
            frame: None,
            answered: true,
            last_frame_at: None,
            q_ref: None,
            last_cmd: Q::zeros(),
            state: JointState {
                q: Q::zeros(),
                qd: Q::zeros(),
                t: 0.0,
            },
            prev_ipoc: None,
            ipoc_step: None,
            stats: RsiStats::default(),
            epoch: Instant::now(),
            wait: WaitStrategy::Sleep,
            margin_ns: 0,
            period_ns: 0,
            rx_real_ns: 0,
            expected_ns: None,
            wake_ns: 0,
            answer_ns: 0,
        })
        .inspect(|d| {
            // the first SIOCGSTAMPNS turns the kernel's arrival stamps on (and reports none)
            d.rx_stamp(0);
        })
    }

    /// How [`RsiDriver::wait_frame`] waits: `wait`, with the busy-poll window `margin`
    /// either side of the telegram expected one `cycle` after the last (hybrid).
    pub fn set_wait(&mut self, wait: WaitStrategy, margin: Duration, cycle: Duration) {
        self.wait = wait;
        self.margin_ns = margin.as_nanos() as u64;
        self.period_ns = cycle.as_nanos() as u64;
    }
    /// The current telegram's wake-up latency: its arrival (kernel stamp) → the driver had
    /// read it, ns.
    pub fn wake_latency_ns(&self) -> u64 {
        self.wake_ns
    }
    /// The current telegram's answer latency: its arrival (kernel stamp) → the answer handed
    /// to the kernel, ns (0 while it is unanswered).
    pub fn answer_latency_ns(&self) -> u64 {
        self.answer_ns
    }

    pub fn set_epoch(&mut self, epoch: Instant) {
        self.epoch = epoch;
    }
    pub fn stats(&self) -> &RsiStats {
        &self.stats
    }
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.sock.local_addr()
    }
    /// When the last valid telegram arrived.
    pub fn last_frame_at(&self) -> Option<Instant> {
        self.last_frame_at
    }
    /// The IPOC of the telegram being answered this cycle.
    pub fn ipoc(&self) -> Option<u64> {
        self.frame.map(|f| f.ipoc)
    }
    /// The axis position at RSI start (the reference of absolute corrections).
    pub fn reference(&self) -> Option<Q> {
        self.q_ref
    }
    /// The last commanded joint position sent to the robot.
    pub fn last_command(&self) -> Q {
        self.last_cmd
    }
    /// True when a telegram is waiting for its answer.
    pub fn has_unanswered(&self) -> bool {
        self.frame.is_some() && !self.answered
    }

    fn frame_to_q(&self, f: &RobFrame) -> Result<Q, RsiError> {
        let a = f
            .axis_actual
            .filter(Six::complete)
            .ok_or(RsiError::Incomplete("A1..A6 of the axis-actual element"))?;
        let e = f
            .ext_actual
            .filter(|s| s.has(0))
            .ok_or(RsiError::Incomplete("E1 of the external-axis element"))?;
        let mut q = Q::zeros();
        q[0] = e.v[0] * 1e-3;
        for i in 0..6 {
            q[1 + i] = a.v[i].to_radians();
        }
        Ok(q)
    }

    /// The kernel's arrival stamp of the datagram just read, CLOCK_REALTIME ns (`picked`,
    /// the time it was read, where the kernel has none).
    fn rx_stamp(&self, picked: u64) -> u64 {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: the fd is the socket's own and open; SIOCGSTAMPNS writes one timespec into
        // `ts`, which is valid and writable.
        let r = unsafe { libc::ioctl(self.sock.as_raw_fd(), SIOCGSTAMPNS, &mut ts) };
        if r == 0 {
            (ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64).min(picked)
        } else {
            picked
        }
    }

    fn ingest(&mut self, n: usize, from: SocketAddr) {
        let picked = rt::realtime_ns();
        let stamp = self.rx_stamp(picked);
        if let Some(ip) = self.robot_ip {
            if from.ip() != ip {
                self.stats.foreign += 1;
                return;
            }
        }
        if let Some(r) = self.robot {
            if r != from {
                self.stats.foreign += 1;
                return;
            }
        }
        if n >= self.buf.len() {
            self.stats.malformed += 1; // oversized: truncated by the buffer
            return;
        }
        let f = match rsi::parse_rob(&self.buf[..n], &self.tags) {
            Ok(f) => f,
            Err(_) => {
                self.stats.malformed += 1;
                return;
            }
        };
        let q = match self.frame_to_q(&f) {
            Ok(q) => q,
            Err(_) => {
                self.stats.incomplete += 1;
                return;
            }
        };
        if self.robot.is_none() {
            self.robot = Some(from);
        }
        self.stats.telegrams += 1;
        if self.frame.is_some() && !self.answered {
            self.stats.unanswered += 1;
        }
        let t = self.epoch.elapsed().as_secs_f64();
        let mut qd = Q::zeros();
        if let Some(p) = self.prev_ipoc {
            let d = f.ipoc.wrapping_sub(p);
            if let Some(s) = self.ipoc_step {
                if d > s + s / 2 && d < 1 << 40 {
                    self.stats.ipoc_gaps += d / s - 1;
                }
            }
            if d > 0 && d < 1 << 40 {
                self.ipoc_step = Some(self.ipoc_step.map_or(d, |s| s.min(d)));
            }
            let dt = f.ipoc.wrapping_sub(p) as f64 * self.tick;
            if dt > 0.0 && dt < 1.0 {
                qd = (q - self.state.q) / dt;
            }
        }
        self.prev_ipoc = Some(f.ipoc);
        if self.q_ref.is_none() {
            self.q_ref = Some(q);
            self.last_cmd = q;
        }
        if let Some(d) = f.delay {
            self.stats.robot_delay = d;
        }
        self.state = JointState { q, qd, t };
        self.frame = Some(f);
        self.answered = false;
        self.last_frame_at = Some(Instant::now());
        self.rx_real_ns = stamp;
        self.wake_ns = picked - stamp;
        self.answer_ns = 0;
        let arrived = rt::monotonic_ns().saturating_sub(rt::realtime_ns().saturating_sub(stamp));
        self.expected_ns = (self.period_ns > 0).then(|| arrived + self.period_ns);
    }

    /// Blocks until the socket is readable or CLOCK_MONOTONIC reaches `until_ns` (ppoll: an
    /// hrtimer, not a jiffy-grained socket timeout). True if readable.
    fn readable_by(&self, until_ns: u64) -> Result<bool, RsiError> {
        let left = until_ns.saturating_sub(rt::monotonic_ns());
        let ts = libc::timespec {
            tv_sec: (left / 1_000_000_000) as libc::time_t,
            tv_nsec: (left % 1_000_000_000) as libc::c_long,
        };
        let mut pfd = libc::pollfd {
            fd: self.sock.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: `pfd` is one valid pollfd (count 1) and `ts` a valid timespec, both live
        // for the call; a null sigmask leaves the signal mask alone.
        let r = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
        if r < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::Interrupted {
                return Ok(false);
            }
            return Err(RsiError::Io(e));
        }
        Ok(r > 0)
    }

    /// Busy-polls the socket (relax hint between reads) until a fresh telegram is in or
    /// CLOCK_MONOTONIC reaches `until_ns`.
    fn poll_until(&mut self, until_ns: u64) -> Result<bool, RsiError> {
        loop {
            if self.drain()? {
                return Ok(true);
            }
            if rt::monotonic_ns() >= until_ns {
                return Ok(false);
            }
            std::hint::spin_loop();
        }
    }

    /// Blocks (ppoll) until a fresh telegram is in or CLOCK_MONOTONIC reaches `until_ns`.
    fn block_until(&mut self, until_ns: u64) -> Result<bool, RsiError> {
        loop {
            if rt::monotonic_ns() >= until_ns {
                return Ok(false);
            }
            if self.readable_by(until_ns)? && self.drain()? {
                return Ok(true);
            }
        }
    }

    /// Reads every telegram that is queued, without waiting. Returns true if a fresh
    /// (unanswered) one is there.
    pub fn drain(&mut self) -> Result<bool, RsiError> {
        loop {
            match self.sock.recv_from(&mut self.buf[..]) {
                Ok((n, from)) => self.ingest(n, from),
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::Interrupted | std::io::ErrorKind::ConnectionRefused
                    ) => {}
                Err(e) => return Err(RsiError::Io(e)),
            }
        }
        Ok(self.has_unanswered())
    }

    /// Waits up to `timeout` for the robot's next telegram (the robot's clock paces the
    /// loop), the way [`RsiDriver::set_wait`] says. Returns false on timeout, never later
    /// than the timeout plus one clock read. Does not allocate.
    pub fn wait_frame(&mut self, timeout: Duration) -> Result<bool, RsiError> {
        if self.drain()? {
            return Ok(true);
        }
        let deadline = rt::monotonic_ns() + timeout.as_nanos() as u64;
        match (self.wait, self.expected_ns) {
            (WaitStrategy::Spin, _) => return self.poll_until(deadline),
            (WaitStrategy::Hybrid, Some(e)) => {
                let open = e.saturating_sub(self.margin_ns).min(deadline);
                let close = (e + self.margin_ns).min(deadline);
                if self.block_until(open)? || self.poll_until(close)? {
                    return Ok(true);
                }
            }
            _ => {}
        }
        self.block_until(deadline)
    }

    /// Answers the pending telegram with the last commanded position (a hold).
    pub fn answer_hold(&mut self) -> Result<(), RsiError> {
        let q = self.last_cmd;
        self.answer(&q)
    }

    fn answer(&mut self, q_cmd: &Q) -> Result<(), RsiError> {
        let (Some(f), false) = (self.frame, self.answered) else {
            self.stats.nothing_to_answer += 1;
            return Ok(());
        };
        let Some(robot) = self.robot else {
            return Err(RsiError::NoFrame);
        };
        let q_ref = self.q_ref.unwrap_or(self.state.q);
        for i in 0..N {
            if !q_cmd[i].is_finite() {
                return Err(RsiError::NonFinite(i));
            }
            let step = (q_cmd[i] - self.last_cmd[i]).abs();
            if step > self.max_step[i] {
                return Err(RsiError::StepTooLarge {
                    joint: i + 1,
                    step,
                    limit: self.max_step[i],
                });
            }
        }
        let base = match self.mode {
            CorrectionMode::Absolute => q_ref,
            CorrectionMode::Relative => self.last_cmd,
        };
        let d = q_cmd - base;
        let mut axis = [0.0; 6];
        for i in 0..6 {
            axis[i] = d[1 + i].to_degrees();
        }
        let sen = SenFrame {
            ipoc: f.ipoc,
            cart_corr: None,
            axis_corr: Some(Six::all(axis)),
            ext_corr: Some(Six {
                v: [d[0] * 1e3, 0.0, 0.0, 0.0, 0.0, 0.0],
                present: 1,
            }),
        };
        rsi::write_sen(&mut self.out, &self.tags, &sen);
        match self.sock.send_to(&self.out, robot) {
            Ok(_) => {}
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(e) => return Err(RsiError::Io(e)),
        }
        self.answer_ns = rt::realtime_ns().saturating_sub(self.rx_real_ns);
        self.answered = true;
        self.last_cmd = *q_cmd;
        self.stats.replies += 1;
        Ok(())
    }
}

impl RobotLink<N> for RsiDriver {
    type Error = RsiError;
    fn read_state(&mut self) -> Result<JointState<N>, RsiError> {
        if !self.has_unanswered() {
            self.drain()?;
        }
        if self.frame.is_none() {
            return Err(RsiError::NoFrame);
        }
        Ok(self.state)
    }
    fn write_command(&mut self, cmd: &JointCommand<N>) -> Result<(), RsiError> {
        self.answer(&cmd.q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rob(ipoc: u64) -> Vec<u8> {
        let f = RobFrame {
            ipoc,
            axis_actual: Some(Six::all([0.0, -90.0, 90.0, 0.0, 45.0, 0.0])),
            ext_actual: Some(Six::all([1500.0, 0.0, 0.0, 0.0, 0.0, 0.0])),
            delay: Some(0),
            ..Default::default()
        };
        let mut out = Vec::new();
        rsi::write_rob(&mut out, &RsiTags::default(), &f);
        out
    }

    fn driver(wait: WaitStrategy) -> (RsiDriver, UdpSocket) {
        let robot = UdpSocket::bind("127.0.0.1:0").unwrap();
        let cfg = RsiConfig {
            listen: "127.0.0.1:0".into(),
            ..RsiConfig::default()
        };
        let mut d = RsiDriver::bind(&cfg).unwrap();
        d.set_wait(wait, Duration::from_micros(300), Duration::from_millis(4));
        (d, robot)
    }

    #[test]
    fn a_missing_telegram_is_reported_on_time_by_every_wait() {
        for wait in WaitStrategy::ALL {
            let (mut d, robot) = driver(wait);
            let me = d.local_addr().unwrap();
            robot.send_to(&rob(1000), me).unwrap();
            assert!(d.wait_frame(Duration::from_secs(1)).unwrap(), "{wait:?}");
            d.answer_hold().unwrap();
            // the robot falls silent: the next telegram was expected 4 ms after the first,
            // the busy-poll window passes, the wait ends at its timeout, not before
            let t0 = Instant::now();
            assert!(
                !d.wait_frame(Duration::from_millis(30)).unwrap(),
                "{wait:?}"
            );
            let took = t0.elapsed();
            assert!(took >= Duration::from_millis(30), "{wait:?}: {took:?}");
            // bounded: a loaded machine may add a scheduling delay, never another timeout
            assert!(took < Duration::from_millis(60), "{wait:?}: {took:?}");
        }
    }

    #[test]
    fn each_telegram_carries_its_wake_up_and_answer_latency_without_allocating() {
        for wait in WaitStrategy::ALL {
            let (mut d, robot) = driver(wait);
            let me = d.local_addr().unwrap();
            let sender = std::thread::spawn(move || {
                let mut b = [0u8; 2048];
                robot
                    .set_read_timeout(Some(Duration::from_millis(200)))
                    .unwrap();
                let mut answered = 0;
                for k in 0..20u64 {
                    robot.send_to(&rob(1000 + 4 * k), me).unwrap();
                    if robot.recv_from(&mut b).is_ok() {
                        answered += 1;
                    }
                    std::thread::sleep(Duration::from_millis(3));
                }
                answered
            });
            let mut got = 0;
            let mut lat = Vec::with_capacity(20);
            for _ in 0..20 {
                let mut ok = false;
                assert_no_alloc::assert_no_alloc(|| {
                    ok = d.wait_frame(Duration::from_millis(500)).unwrap();
                    if ok {
                        d.answer_hold().unwrap();
                    }
                });
                if !ok {
                    break;
                }
                got += 1;
                lat.push((d.wake_latency_ns(), d.answer_latency_ns()));
            }
            assert!(sender.join().unwrap() >= 19, "{wait:?}");
            assert_eq!(got, 20, "{wait:?}");
            for (w, a) in lat {
                // the kernel stamped the arrival (without a stamp the wake-up latency would be
                // exactly 0); answered after it was read, within the test's time
                assert!(w > 0, "{wait:?}: no arrival stamp");
                assert!(a >= w && a < 500_000_000, "{wait:?}: wake {w} answer {a}");
            }
        }
    }
}
