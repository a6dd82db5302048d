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

use crate::rsi::{self, RobFrame, RsiTags, SenFrame, Six, TELEGRAM_CAPACITY};
use nalgebra::SVector;
use railmill_control::hw::{JointCommand, JointState, RobotLink};
use serde::{Deserialize, Serialize};
use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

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
    blocking: bool,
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
            blocking: false,
        })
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

    fn ingest(&mut self, n: usize, from: SocketAddr) {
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
    }

    fn set_blocking(&mut self, blocking: bool) -> Result<(), RsiError> {
        if self.blocking != blocking {
            self.sock.set_nonblocking(!blocking).map_err(RsiError::Io)?;
            self.blocking = blocking;
        }
        Ok(())
    }

    /// Reads every telegram that is queued, without waiting. Returns true if a fresh
    /// (unanswered) one is there.
    pub fn drain(&mut self) -> Result<bool, RsiError> {
        self.set_blocking(false)?;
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
    /// loop). Returns false on timeout. Does not allocate.
    pub fn wait_frame(&mut self, timeout: Duration) -> Result<bool, RsiError> {
        if self.drain()? {
            return Ok(true);
        }
        let deadline = Instant::now() + timeout;
        self.set_blocking(true)?;
        loop {
            let now = Instant::now();
            if now >= deadline {
                return Ok(false);
            }
            let left = (deadline - now).max(Duration::from_micros(20));
            self.sock
                .set_read_timeout(Some(left))
                .map_err(RsiError::Io)?;
            match self.sock.recv_from(&mut self.buf[..]) {
                Ok((n, from)) => {
                    self.ingest(n, from);
                    if self.has_unanswered() {
                        // take anything else already queued, keep the newest
                        return self.drain();
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(false);
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::Interrupted | std::io::ErrorKind::ConnectionRefused
                    ) => {}
                Err(e) => return Err(RsiError::Io(e)),
            }
        }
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
