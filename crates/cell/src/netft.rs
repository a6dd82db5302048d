//! ATI Net F/T driver (RDT over UDP), behind [`ForceTorqueSource`].
//!
//! `poll()` is non-blocking and allocation-free: it drains every datagram that arrived since
//! the last call, drops and counts the ones from other addresses and the malformed ones,
//! counts sequence gaps, duplicates and non-zero status words, and returns the newest record
//! converted to SI with the sensor's calibration.

use crate::rdt::{
    CALIB_PORT, CALIB_REPLY_LEN, Calibration, ForceUnit, MAX_RECORDS_PER_DATAGRAM, RDT_PORT,
    RECORD_LEN, RdtCommand, RdtDecodeError, RdtRecord, RdtRequest, TorqueUnit,
};
use railmill_control::hw::{ForceTorqueSource, WrenchSample};
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::net::{IpAddr, SocketAddr, TcpStream, UdpSocket};
use std::time::{Duration, Instant};

/// Net F/T driver errors.
#[derive(Debug, thiserror::Error)]
pub enum NetFtError {
    #[error("Net F/T: invalid address {value:?} for `{key}`: {reason}")]
    BadAddress {
        key: &'static str,
        value: String,
        reason: String,
    },
    #[error("Net F/T: cannot bind the local UDP socket {addr}: {source}")]
    Bind {
        addr: String,
        source: std::io::Error,
    },
    #[error("Net F/T: calibration query to {addr} failed: {source}")]
    CalibrationIo {
        addr: SocketAddr,
        source: std::io::Error,
    },
    #[error("Net F/T: calibration reply from {addr} is malformed: {source}")]
    CalibrationReply {
        addr: SocketAddr,
        source: RdtDecodeError,
    },
    #[error(
        "Net F/T: `calibration` must give counts_per_force and counts_per_torque > 0 when query = false (got {cpf}, {cpt})"
    )]
    BadGivenCalibration { cpf: f64, cpt: f64 },
    #[error("Net F/T: sending the {what} request to {addr} failed: {source}")]
    Send {
        what: &'static str,
        addr: SocketAddr,
        source: std::io::Error,
    },
    #[error("Net F/T: receiving from the socket failed: {0}")]
    Recv(std::io::Error),
}

/// Where the driver takes the counts-per-unit from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GivenCalibration {
    /// Counts per newton.
    pub counts_per_newton: f64,
    /// Counts per newton-metre.
    pub counts_per_newton_metre: f64,
}

/// The sensor driver's configuration (`[sensor]` with `driver = "netft"` in a cell file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetFtConfig {
    /// The Net F/T box's IP address.
    pub address: String,
    /// Its RDT port.
    pub rdt_port: u16,
    /// Its TCP calibration port.
    pub calib_port: u16,
    /// Local address to bind the UDP socket to.
    pub bind: String,
    /// Ask the sensor for its calibration over TCP (true), or use `calibration`.
    pub query_calibration: bool,
    /// The calibration when `query_calibration = false`.
    pub calibration: Option<GivenCalibration>,
    /// Use buffered streaming (0x0003) instead of real-time (0x0002).
    pub buffered: bool,
    /// Send a bias (tare) command after starting.
    pub bias_on_start: bool,
    /// Deliver records whose status word has bit 31 (error) set. Default false: they are
    /// counted and not delivered, so the loop sees them as staleness.
    pub deliver_error_status: bool,
    /// Timeout of the calibration query, ms.
    pub timeout_ms: u64,
}

impl Default for NetFtConfig {
    fn default() -> Self {
        Self {
            address: "192.168.1.1".into(),
            rdt_port: RDT_PORT,
            calib_port: CALIB_PORT,
            bind: "0.0.0.0:0".into(),
            query_calibration: true,
            calibration: None,
            buffered: false,
            bias_on_start: false,
            deliver_error_status: false,
            timeout_ms: 1000,
        }
    }
}

/// What the driver counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct RdtStats {
    pub datagrams: u64,
    pub records: u64,
    /// Records missing according to the RDT sequence.
    pub lost: u64,
    pub duplicates: u64,
    pub out_of_order: u64,
    /// Datagrams of the wrong size.
    pub malformed: u64,
    /// Datagrams from an address other than the sensor.
    pub foreign: u64,
    /// Records with a non-zero status word.
    pub status_nonzero: u64,
    /// Records with the error bit (31) set that were not delivered.
    pub status_rejected: u64,
    pub last_status: u32,
}

/// Asks a Net F/T for its calibration (TCP 49151: 20-byte request, 24-byte reply).
pub fn query_calibration(addr: SocketAddr, timeout: Duration) -> Result<Calibration, NetFtError> {
    let io = |source| NetFtError::CalibrationIo { addr, source };
    let mut s = TcpStream::connect_timeout(&addr, timeout).map_err(io)?;
    s.set_read_timeout(Some(timeout)).map_err(io)?;
    s.set_write_timeout(Some(timeout)).map_err(io)?;
    s.write_all(&Calibration::request()).map_err(io)?;
    let mut reply = [0u8; CALIB_REPLY_LEN];
    s.read_exact(&mut reply).map_err(io)?;
    Calibration::decode(&reply).map_err(|source| NetFtError::CalibrationReply { addr, source })
}

/// Net F/T RDT driver.
pub struct NetFtDriver {
    sock: UdpSocket,
    peer: SocketAddr,
    calib: Calibration,
    kf: f64,
    kt: f64,
    buffered: bool,
    bias_on_start: bool,
    deliver_error_status: bool,
    buf: Box<[u8; RECORD_LEN * MAX_RECORDS_PER_DATAGRAM + 1]>,
    last_seq: Option<u32>,
    seq64: u64,
    stats: RdtStats,
    epoch: Instant,
    streaming: bool,
}

fn parse_ip(key: &'static str, s: &str) -> Result<IpAddr, NetFtError> {
    s.parse()
        .map_err(|e: std::net::AddrParseError| NetFtError::BadAddress {
            key,
            value: s.into(),
            reason: e.to_string(),
        })
}

impl NetFtDriver {
    /// Binds the socket and obtains the calibration (query or given). Does not start the
    /// stream: call [`NetFtDriver::start`].
    pub fn connect(cfg: &NetFtConfig) -> Result<Self, NetFtError> {
        let ip = parse_ip("sensor.address", &cfg.address)?;
        let peer = SocketAddr::new(ip, cfg.rdt_port);
        let calib = if cfg.query_calibration {
            query_calibration(
                SocketAddr::new(ip, cfg.calib_port),
                Duration::from_millis(cfg.timeout_ms),
            )?
        } else {
            let g = cfg.calibration.clone().unwrap_or(GivenCalibration {
                counts_per_newton: 0.0,
                counts_per_newton_metre: 0.0,
            });
            given_calibration(&g)?
        };
        let bind: SocketAddr =
            cfg.bind
                .parse()
                .map_err(|e: std::net::AddrParseError| NetFtError::BadAddress {
                    key: "sensor.bind",
                    value: cfg.bind.clone(),
                    reason: e.to_string(),
                })?;
        let sock = UdpSocket::bind(bind).map_err(|source| NetFtError::Bind {
            addr: cfg.bind.clone(),
            source,
        })?;
        let mut d = Self::from_socket(sock, peer, calib)?;
        d.buffered = cfg.buffered;
        d.bias_on_start = cfg.bias_on_start;
        d.deliver_error_status = cfg.deliver_error_status;
        Ok(d)
    }

    /// A driver on an already bound socket (tests, or a caller that binds itself).
    pub fn from_socket(
        sock: UdpSocket,
        peer: SocketAddr,
        calib: Calibration,
    ) -> Result<Self, NetFtError> {
        sock.set_nonblocking(true).map_err(NetFtError::Recv)?;
        let kf = calib.newton_per_count();
        let kt = calib.newton_metre_per_count();
        Ok(Self {
            sock,
            peer,
            calib,
            kf,
            kt,
            buffered: false,
            bias_on_start: false,
            deliver_error_status: false,
            buf: Box::new([0u8; RECORD_LEN * MAX_RECORDS_PER_DATAGRAM + 1]),
            last_seq: None,
            seq64: 0,
            stats: RdtStats::default(),
            epoch: Instant::now(),
            streaming: false,
        })
    }

    /// Sample times are seconds since `epoch`.
    pub fn set_epoch(&mut self, epoch: Instant) {
        self.epoch = epoch;
    }
    pub fn calibration(&self) -> &Calibration {
        &self.calib
    }
    pub fn stats(&self) -> &RdtStats {
        &self.stats
    }
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.sock.local_addr()
    }
    pub fn is_streaming(&self) -> bool {
        self.streaming
    }

    fn send(&self, what: &'static str, cmd: RdtCommand, count: u32) -> Result<(), NetFtError> {
        self.sock
            .send_to(&RdtRequest::new(cmd, count).encode(), self.peer)
            .map(|_| ())
            .map_err(|source| NetFtError::Send {
                what,
                addr: self.peer,
                source,
            })
    }

    /// Starts endless streaming (real-time or buffered per the configuration).
    pub fn start(&mut self) -> Result<(), NetFtError> {
        let cmd = if self.buffered {
            RdtCommand::StartBuffered
        } else {
            RdtCommand::StartRealtime
        };
        self.send("start", cmd, 0)?;
        self.streaming = true;
        if self.bias_on_start {
            self.bias()?;
        }
        self.last_seq = None;
        Ok(())
    }
    /// Sends the RDT stop command.
    pub fn stop(&mut self) -> Result<(), NetFtError> {
        self.streaming = false;
        self.send("stop", RdtCommand::Stop, 0)
    }
    /// Sends the bias (tare) command.
    pub fn bias(&mut self) -> Result<(), NetFtError> {
        self.send("bias", RdtCommand::Bias, 0)
    }

    fn take_record(&mut self, rec: &RdtRecord) -> bool {
        if let Some(last) = self.last_seq {
            let d = rec.rdt_sequence.wrapping_sub(last);
            if d == 0 {
                self.stats.duplicates += 1;
                return false;
            }
            if d >= 0x8000_0000 {
                self.stats.out_of_order += 1;
                return false;
            }
            self.stats.lost += u64::from(d - 1);
            self.seq64 += u64::from(d);
        } else {
            self.seq64 = u64::from(rec.rdt_sequence);
        }
        self.last_seq = Some(rec.rdt_sequence);
        self.stats.records += 1;
        if rec.status != 0 {
            self.stats.status_nonzero += 1;
            self.stats.last_status = rec.status;
            if rec.status & 0x8000_0000 != 0 && !self.deliver_error_status {
                self.stats.status_rejected += 1;
                return false;
            }
        }
        true
    }
}

/// A calibration from counts per SI unit.
pub fn given_calibration(g: &GivenCalibration) -> Result<Calibration, NetFtError> {
    let ok = |x: f64| x.is_finite() && x >= 1.0 && x <= u32::MAX as f64;
    if !ok(g.counts_per_newton) || !ok(g.counts_per_newton_metre) {
        return Err(NetFtError::BadGivenCalibration {
            cpf: g.counts_per_newton,
            cpt: g.counts_per_newton_metre,
        });
    }
    Ok(Calibration {
        force_unit: ForceUnit::N,
        torque_unit: TorqueUnit::Nm,
        counts_per_force: g.counts_per_newton.round() as u32,
        counts_per_torque: g.counts_per_newton_metre.round() as u32,
        scale_factors: [1; 6],
    })
}

impl ForceTorqueSource for NetFtDriver {
    type Error = NetFtError;

    fn poll(&mut self) -> Result<Option<WrenchSample>, NetFtError> {
        let mut newest: Option<(RdtRecord, u64)> = None;
        loop {
            match self.sock.recv_from(&mut self.buf[..]) {
                Ok((n, from)) => {
                    if from != self.peer {
                        self.stats.foreign += 1;
                        continue;
                    }
                    self.stats.datagrams += 1;
                    let Ok(count) = RdtRecord::datagram_records(&self.buf[..n]) else {
                        self.stats.malformed += 1;
                        continue;
                    };
                    for k in 0..count {
                        let Ok(rec) =
                            RdtRecord::decode(&self.buf[k * RECORD_LEN..(k + 1) * RECORD_LEN])
                        else {
                            self.stats.malformed += 1;
                            continue;
                        };
                        if self.take_record(&rec) {
                            newest = Some((rec, self.seq64));
                        }
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                // An ICMP "port unreachable" from an earlier send shows up here; not fatal.
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => continue,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(NetFtError::Recv(e)),
            }
        }
        Ok(newest.map(|(r, seq)| {
            let c = &r.counts;
            WrenchSample {
                force: nalgebra::Vector3::new(
                    c[0] as f64 * self.kf,
                    c[1] as f64 * self.kf,
                    c[2] as f64 * self.kf,
                ),
                torque: nalgebra::Vector3::new(
                    c[3] as f64 * self.kt,
                    c[4] as f64 * self.kt,
                    c[5] as f64 * self.kt,
                ),
                seq,
                t: self.epoch.elapsed().as_secs_f64(),
            }
        }))
    }
}

impl Drop for NetFtDriver {
    fn drop(&mut self) {
        if self.streaming {
            let _ = self.stop();
        }
    }
}
