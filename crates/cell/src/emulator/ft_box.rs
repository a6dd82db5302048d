//! The Net F/T box's side: RDT over UDP, the TCP calibration service, the HTTP calibration page.

use crate::rdt::{
    CALIB_REQUEST_LEN, Calibration, MAX_RECORDS_PER_DATAGRAM, RECORD_LEN, RdtCommand, RdtRecord,
    RdtRequest,
};
use serde::Serialize;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::WrenchFeed;

/// Faults the F/T emulator can inject.
#[derive(Debug, Clone, Default)]
pub struct FtFaults {
    /// Stop sending records this many seconds after the stream started (a stale sensor).
    pub stall_after_s: Option<f64>,
    /// Skip every k-th record (the client sees RDT sequence gaps).
    pub drop_every: Option<u64>,
    /// Status word to report in every record.
    pub status: u32,
}

/// F/T emulator settings.
#[derive(Debug, Clone)]
pub struct FtEmulatorConfig {
    pub rdt_bind: SocketAddr,
    /// TCP calibration service (None: not served).
    pub calib_bind: Option<SocketAddr>,
    /// HTTP `netftapi2.xml` (None: not served).
    pub http_bind: Option<SocketAddr>,
    pub calibration: Calibration,
    pub product_name: String,
    /// Records per second while streaming.
    pub rate_hz: f64,
    /// Records per datagram in buffered mode.
    pub buffer_records: usize,
    pub faults: FtFaults,
}

impl FtEmulatorConfig {
    /// Everything on 127.0.0.1 with free ports.
    pub fn loopback(rate_hz: f64) -> Self {
        let any = SocketAddr::from(([127, 0, 0, 1], 0));
        Self {
            rdt_bind: any,
            calib_bind: Some(any),
            http_bind: Some(any),
            calibration: Calibration::emulator_default(),
            product_name: "railmill emulated Net F/T".into(),
            rate_hz,
            buffer_records: 10,
            faults: FtFaults::default(),
        }
    }
}

/// Counters of the F/T emulator.
#[derive(Debug, Default)]
pub struct FtEmuCounters {
    pub requests: AtomicU64,
    pub malformed: AtomicU64,
    pub records_sent: AtomicU64,
    pub starts: AtomicU64,
    pub stops: AtomicU64,
    pub biases: AtomicU64,
    pub calib_served: AtomicU64,
    pub http_served: AtomicU64,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct FtEmuStats {
    pub requests: u64,
    pub malformed: u64,
    pub records_sent: u64,
    pub starts: u64,
    pub stops: u64,
    pub biases: u64,
    pub calib_served: u64,
    pub http_served: u64,
}

/// A running F/T emulator; stops and joins its threads on drop.
pub struct FtEmulator {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    counters: Arc<FtEmuCounters>,
    pub rdt_addr: SocketAddr,
    pub calib_addr: Option<SocketAddr>,
    pub http_addr: Option<SocketAddr>,
}

impl FtEmulator {
    pub fn spawn(cfg: FtEmulatorConfig, feed: impl WrenchFeed) -> std::io::Result<Self> {
        if !(cfg.rate_hz.is_finite() && cfg.rate_hz > 0.0 && cfg.rate_hz <= 10_000.0) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "F/T emulator rate {} Hz outside 0 < rate ≤ 10000",
                    cfg.rate_hz
                ),
            ));
        }
        let stop = Arc::new(AtomicBool::new(false));
        let counters = Arc::new(FtEmuCounters::default());
        let udp = UdpSocket::bind(cfg.rdt_bind)?;
        let rdt_addr = udp.local_addr()?;
        let mut threads = Vec::new();
        let mut calib_addr = None;
        let mut http_addr = None;
        if let Some(b) = cfg.calib_bind {
            let l = TcpListener::bind(b)?;
            calib_addr = Some(l.local_addr()?);
            let reply = cfg.calibration.encode();
            let (stop, c) = (stop.clone(), counters.clone());
            threads.push(std::thread::spawn(move || {
                serve_tcp(l, &stop, |mut s| {
                    let mut req = [0u8; CALIB_REQUEST_LEN];
                    if s.read_exact(&mut req).is_ok() && Calibration::check_request(&req).is_ok() {
                        let _ = s.write_all(&reply);
                        c.calib_served.fetch_add(1, Ordering::Relaxed);
                    }
                })
            }));
        }
        if let Some(b) = cfg.http_bind {
            let l = TcpListener::bind(b)?;
            http_addr = Some(l.local_addr()?);
            let xml = cfg.calibration.netftapi2_xml(&cfg.product_name);
            let (stop, c) = (stop.clone(), counters.clone());
            threads.push(std::thread::spawn(move || {
                serve_tcp(l, &stop, |s| {
                    if serve_http(s, &xml) {
                        c.http_served.fetch_add(1, Ordering::Relaxed);
                    }
                })
            }));
        }
        {
            let (stop, c) = (stop.clone(), counters.clone());
            threads.push(std::thread::spawn(move || {
                rdt_server(udp, cfg, feed, &stop, &c)
            }));
        }
        Ok(Self {
            stop,
            threads,
            counters,
            rdt_addr,
            calib_addr,
            http_addr,
        })
    }

    pub fn stats(&self) -> FtEmuStats {
        let c = &self.counters;
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        FtEmuStats {
            requests: g(&c.requests),
            malformed: g(&c.malformed),
            records_sent: g(&c.records_sent),
            starts: g(&c.starts),
            stops: g(&c.stops),
            biases: g(&c.biases),
            calib_served: g(&c.calib_served),
            http_served: g(&c.http_served),
        }
    }

    /// A flag that stops the emulator when set.
    pub fn stop_flag(&self) -> Arc<AtomicBool> {
        self.stop.clone()
    }

    pub fn shutdown(mut self) -> FtEmuStats {
        self.stop_threads();
        self.stats()
    }

    fn stop_threads(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for FtEmulator {
    fn drop(&mut self) {
        self.stop_threads();
    }
}

fn serve_tcp(l: TcpListener, stop: &AtomicBool, mut f: impl FnMut(TcpStream)) {
    let _ = l.set_nonblocking(true);
    while !stop.load(Ordering::Relaxed) {
        match l.accept() {
            Ok((s, _)) => {
                let _ = s.set_nonblocking(false);
                let _ = s.set_read_timeout(Some(Duration::from_secs(1)));
                let _ = s.set_write_timeout(Some(Duration::from_secs(1)));
                f(s);
            }
            Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
    }
}

fn serve_http(mut s: TcpStream, xml: &str) -> bool {
    let mut req = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    while !req.windows(4).any(|w| w == b"\r\n\r\n") && req.len() < 8192 {
        match s.read(&mut chunk) {
            Ok(0) | Err(_) => break,
            Ok(n) => req.extend_from_slice(&chunk[..n]),
        }
    }
    let line = req.split(|&b| b == b'\r').next().unwrap_or(&[]);
    let ok = line.starts_with(b"GET /netftapi2.xml ") || line.starts_with(b"GET /netftapi2.xml?");
    let resp = if ok {
        format!(
            "HTTP/1.1 200 OK\r\nContent-Type: text/xml\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{}",
            xml.len(),
            xml
        )
    } else {
        "HTTP/1.1 404 Not Found\r\nContent-Length: 0\r\nConnection: close\r\n\r\n".to_string()
    };
    let _ = s.write_all(resp.as_bytes());
    ok
}

fn rdt_server(
    udp: UdpSocket,
    cfg: FtEmulatorConfig,
    mut feed: impl WrenchFeed,
    stop: &AtomicBool,
    c: &FtEmuCounters,
) {
    let period = Duration::from_secs_f64(1.0 / cfg.rate_hz);
    let mut client: Option<SocketAddr> = None;
    let mut streaming = false;
    let mut buffered = false;
    let mut remaining: Option<u32> = None;
    let mut rdt_seq: u32 = 0;
    let mut ft_seq: u32 = 1000;
    let mut record_index: u64 = 0;
    let mut started_at = Instant::now();
    let mut next = Instant::now();
    let mut bias = [0i32; 6];
    let mut buf = [0u8; 64];
    let mut out = vec![0u8; RECORD_LEN * MAX_RECORDS_PER_DATAGRAM];
    let mut pending = 0usize;
    let per_dgram = cfg.buffer_records.clamp(1, MAX_RECORDS_PER_DATAGRAM);
    // A sensor box streams in real time: SCHED_FIFO where permitted (else as is).
    let _ = crate::rt::apply(&crate::rt::RtOptions {
        fifo_priority: Some(40),
        ..crate::rt::RtOptions::none()
    });
    let _ = udp.set_nonblocking(true);
    while !stop.load(Ordering::Relaxed) {
        // SO_RCVTIMEO is jiffy-grained; poll the socket and sleep with nanosleep instead
        let now = Instant::now();
        let until = if streaming {
            next.min(now + Duration::from_millis(1))
        } else {
            now + Duration::from_millis(2)
        };
        if until > now {
            std::thread::sleep(until - now);
        }
        while let Ok((n, from)) = udp.recv_from(&mut buf) {
            {
                c.requests.fetch_add(1, Ordering::Relaxed);
                match RdtRequest::decode(&buf[..n]) {
                    Ok(req) => match req.command {
                        RdtCommand::StartRealtime | RdtCommand::StartBuffered => {
                            c.starts.fetch_add(1, Ordering::Relaxed);
                            client = Some(from);
                            if !streaming {
                                started_at = Instant::now();
                                next = started_at;
                            }
                            streaming = true;
                            buffered = req.command == RdtCommand::StartBuffered;
                            remaining = if req.sample_count == 0 {
                                None
                            } else {
                                Some(req.sample_count)
                            };
                            pending = 0;
                        }
                        RdtCommand::Stop => {
                            c.stops.fetch_add(1, Ordering::Relaxed);
                            streaming = false;
                        }
                        RdtCommand::Bias => {
                            c.biases.fetch_add(1, Ordering::Relaxed);
                            let (f, t) = feed.wrench(started_at.elapsed().as_secs_f64());
                            bias = cfg.calibration.to_counts(&f, &t).0;
                        }
                    },
                    Err(_) => {
                        c.malformed.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
        }
        if !streaming || Instant::now() < next {
            continue;
        }
        // one record per period (catch up at most a few periods if we fell behind)
        let mut budget = 16;
        while streaming && Instant::now() >= next && budget > 0 {
            budget -= 1;
            next += period;
            let t = started_at.elapsed().as_secs_f64();
            if let Some(s) = cfg.faults.stall_after_s {
                if t >= s {
                    continue;
                }
            }
            rdt_seq = rdt_seq.wrapping_add(1);
            ft_seq = ft_seq.wrapping_add(1);
            record_index += 1;
            if let Some(k) = cfg.faults.drop_every {
                if k > 0 && record_index % k == 0 {
                    continue;
                }
            }
            let (f, tq) = feed.wrench(t);
            let (mut counts, _) = cfg.calibration.to_counts(&f, &tq);
            for (x, b) in counts.iter_mut().zip(bias) {
                *x = x.wrapping_sub(b);
            }
            let rec = RdtRecord {
                rdt_sequence: rdt_seq,
                ft_sequence: ft_seq,
                status: cfg.faults.status,
                counts,
            };
            rec.encode_into(&mut out[pending * RECORD_LEN..(pending + 1) * RECORD_LEN]);
            pending += 1;
            let want = if buffered { per_dgram } else { 1 };
            if pending >= want {
                if let Some(to) = client {
                    let _ = udp.send_to(&out[..pending * RECORD_LEN], to);
                    c.records_sent.fetch_add(pending as u64, Ordering::Relaxed);
                }
                pending = 0;
            }
            if let Some(r) = remaining.as_mut() {
                *r -= 1;
                if *r == 0 {
                    if pending > 0 {
                        if let Some(to) = client {
                            let _ = udp.send_to(&out[..pending * RECORD_LEN], to);
                            c.records_sent.fetch_add(pending as u64, Ordering::Relaxed);
                        }
                        pending = 0;
                    }
                    streaming = false;
                }
            }
        }
        if Instant::now() > next + period * 8 {
            next = Instant::now(); // fell far behind (suspended): resynchronise
        }
    }
}
