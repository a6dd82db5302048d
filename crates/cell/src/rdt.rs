//! ATI Net F/T Raw Data Transfer (RDT) codec: requests, records, and the calibration
//! services (the TCP 49151 calibration reply and the HTTP `netftapi2.xml` page).
//!
//! Every decoder takes arbitrary bytes and returns a typed error on anything that is not
//! exactly the packet it expects: nothing here panics (see the proptests in this module).
//! All wire integers are big-endian.

use nalgebra::Vector3;

/// The RDT UDP port of a Net F/T box.
pub const RDT_PORT: u16 = 49152;
/// The TCP port of the Net F/T calibration service.
pub const CALIB_PORT: u16 = 49151;
/// The header every RDT request and calibration reply starts with.
pub const RDT_HEADER: u16 = 0x1234;
/// Length of an RDT request.
pub const REQUEST_LEN: usize = 8;
/// Length of one RDT record.
pub const RECORD_LEN: usize = 36;
/// Most records one buffered-mode datagram may carry (the Net F/T's own limit is 40).
pub const MAX_RECORDS_PER_DATAGRAM: usize = 40;
/// Length of a calibration request (0x01, then 19 zero bytes).
pub const CALIB_REQUEST_LEN: usize = 20;
/// Length of a calibration reply.
pub const CALIB_REPLY_LEN: usize = 24;

/// A malformed RDT or calibration packet.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RdtDecodeError {
    #[error("{what}: {got} bytes, expected {expected}")]
    WrongLength {
        what: &'static str,
        got: usize,
        expected: &'static str,
    },
    #[error("{what}: header 0x{got:04x}, expected 0x1234")]
    BadHeader { what: &'static str, got: u16 },
    #[error("RDT request: unknown command 0x{0:04x} (allowed 0x0000, 0x0002, 0x0003, 0x0042)")]
    UnknownCommand(u16),
    #[error("calibration request: first byte 0x{0:02x}, expected 0x01 followed by zeros")]
    BadCalibrationRequest(u8),
    #[error("calibration: {0} is zero (counts per unit must be > 0)")]
    ZeroCounts(&'static str),
    #[error("calibration: unknown {what} unit code {code} (allowed 1..=6)")]
    UnknownUnit { what: &'static str, code: u8 },
}

/// An RDT command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RdtCommand {
    /// 0x0000: stop streaming.
    Stop,
    /// 0x0002: start high-speed real-time streaming (one record per datagram).
    StartRealtime,
    /// 0x0003: start buffered streaming (several records per datagram).
    StartBuffered,
    /// 0x0042: set the software bias (tare) from the current reading.
    Bias,
}

impl RdtCommand {
    pub fn code(self) -> u16 {
        match self {
            RdtCommand::Stop => 0x0000,
            RdtCommand::StartRealtime => 0x0002,
            RdtCommand::StartBuffered => 0x0003,
            RdtCommand::Bias => 0x0042,
        }
    }
    pub fn from_code(code: u16) -> Result<Self, RdtDecodeError> {
        Ok(match code {
            0x0000 => RdtCommand::Stop,
            0x0002 => RdtCommand::StartRealtime,
            0x0003 => RdtCommand::StartBuffered,
            0x0042 => RdtCommand::Bias,
            c => return Err(RdtDecodeError::UnknownCommand(c)),
        })
    }
}

/// An RDT request: header, command, sample count (0 = endless).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RdtRequest {
    pub command: RdtCommand,
    pub sample_count: u32,
}

impl RdtRequest {
    pub fn new(command: RdtCommand, sample_count: u32) -> Self {
        Self {
            command,
            sample_count,
        }
    }
    pub fn encode(&self) -> [u8; REQUEST_LEN] {
        let mut b = [0u8; REQUEST_LEN];
        b[0..2].copy_from_slice(&RDT_HEADER.to_be_bytes());
        b[2..4].copy_from_slice(&self.command.code().to_be_bytes());
        b[4..8].copy_from_slice(&self.sample_count.to_be_bytes());
        b
    }
    pub fn decode(buf: &[u8]) -> Result<Self, RdtDecodeError> {
        if buf.len() != REQUEST_LEN {
            return Err(RdtDecodeError::WrongLength {
                what: "RDT request",
                got: buf.len(),
                expected: "8",
            });
        }
        let header = be_u16(&buf[0..2]);
        if header != RDT_HEADER {
            return Err(RdtDecodeError::BadHeader {
                what: "RDT request",
                got: header,
            });
        }
        let command = RdtCommand::from_code(be_u16(&buf[2..4]))?;
        Ok(Self {
            command,
            sample_count: be_u32(&buf[4..8]),
        })
    }
}

/// One RDT record: sequence numbers, status word and the six gauge channels in counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RdtRecord {
    /// Counts RDT datagram records sent since streaming started.
    pub rdt_sequence: u32,
    /// The sensor's internal sample counter.
    pub ft_sequence: u32,
    /// System status word; non-zero means the sensor reports a condition.
    pub status: u32,
    /// Fx, Fy, Fz, Tx, Ty, Tz in counts.
    pub counts: [i32; 6],
}

impl RdtRecord {
    pub fn encode(&self) -> [u8; RECORD_LEN] {
        let mut b = [0u8; RECORD_LEN];
        self.encode_into(&mut b);
        b
    }
    /// Writes the record into the first 36 bytes of `out` (which must be that long).
    pub fn encode_into(&self, out: &mut [u8]) {
        out[0..4].copy_from_slice(&self.rdt_sequence.to_be_bytes());
        out[4..8].copy_from_slice(&self.ft_sequence.to_be_bytes());
        out[8..12].copy_from_slice(&self.status.to_be_bytes());
        for (i, c) in self.counts.iter().enumerate() {
            out[12 + 4 * i..16 + 4 * i].copy_from_slice(&c.to_be_bytes());
        }
    }
    /// Decodes exactly one 36-byte record.
    pub fn decode(buf: &[u8]) -> Result<Self, RdtDecodeError> {
        if buf.len() != RECORD_LEN {
            return Err(RdtDecodeError::WrongLength {
                what: "RDT record",
                got: buf.len(),
                expected: "36",
            });
        }
        let mut counts = [0i32; 6];
        for (i, c) in counts.iter_mut().enumerate() {
            *c = be_u32(&buf[12 + 4 * i..16 + 4 * i]) as i32;
        }
        Ok(Self {
            rdt_sequence: be_u32(&buf[0..4]),
            ft_sequence: be_u32(&buf[4..8]),
            status: be_u32(&buf[8..12]),
            counts,
        })
    }
    /// Checks a datagram: 1..=40 whole records (real-time mode sends one, buffered mode
    /// several). Returns the number of records.
    pub fn datagram_records(buf: &[u8]) -> Result<usize, RdtDecodeError> {
        let n = buf.len() / RECORD_LEN;
        if buf.len() % RECORD_LEN != 0 || n == 0 || n > MAX_RECORDS_PER_DATAGRAM {
            return Err(RdtDecodeError::WrongLength {
                what: "RDT datagram",
                got: buf.len(),
                expected: "a multiple of 36, 36..=1440",
            });
        }
        Ok(n)
    }
}

/// Force unit codes of the Net F/T calibration reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ForceUnit {
    Lbf = 1,
    N = 2,
    Klbf = 3,
    KN = 4,
    Kgf = 5,
    Gf = 6,
}

/// Torque unit codes of the Net F/T calibration reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TorqueUnit {
    LbfIn = 1,
    LbfFt = 2,
    Nm = 3,
    Nmm = 4,
    KgfCm = 5,
    KNm = 6,
}

const LBF_N: f64 = 4.448_221_615_260_5;
const KGF_N: f64 = 9.806_65;
const IN_M: f64 = 0.0254;
const FT_M: f64 = 0.3048;

impl ForceUnit {
    pub fn from_code(code: u8) -> Result<Self, RdtDecodeError> {
        Ok(match code {
            1 => Self::Lbf,
            2 => Self::N,
            3 => Self::Klbf,
            4 => Self::KN,
            5 => Self::Kgf,
            6 => Self::Gf,
            c => {
                return Err(RdtDecodeError::UnknownUnit {
                    what: "force",
                    code: c,
                });
            }
        })
    }
    /// Newtons per unit.
    pub fn to_newton(self) -> f64 {
        match self {
            Self::Lbf => LBF_N,
            Self::N => 1.0,
            Self::Klbf => 1000.0 * LBF_N,
            Self::KN => 1000.0,
            Self::Kgf => KGF_N,
            Self::Gf => KGF_N / 1000.0,
        }
    }
    /// The unit's name as `netftapi2.xml` writes it.
    pub fn xml_name(self) -> &'static str {
        match self {
            Self::Lbf => "lbf",
            Self::N => "N",
            Self::Klbf => "klbf",
            Self::KN => "kN",
            Self::Kgf => "kgf",
            Self::Gf => "gf",
        }
    }
}

impl TorqueUnit {
    pub fn from_code(code: u8) -> Result<Self, RdtDecodeError> {
        Ok(match code {
            1 => Self::LbfIn,
            2 => Self::LbfFt,
            3 => Self::Nm,
            4 => Self::Nmm,
            5 => Self::KgfCm,
            6 => Self::KNm,
            c => {
                return Err(RdtDecodeError::UnknownUnit {
                    what: "torque",
                    code: c,
                });
            }
        })
    }
    /// N·m per unit.
    pub fn to_newton_metre(self) -> f64 {
        match self {
            Self::LbfIn => LBF_N * IN_M,
            Self::LbfFt => LBF_N * FT_M,
            Self::Nm => 1.0,
            Self::Nmm => 1e-3,
            Self::KgfCm => KGF_N * 0.01,
            Self::KNm => 1000.0,
        }
    }
    pub fn xml_name(self) -> &'static str {
        match self {
            Self::LbfIn => "lbf-in",
            Self::LbfFt => "lbf-ft",
            Self::Nm => "Nm",
            Self::Nmm => "Nmm",
            Self::KgfCm => "kgf-cm",
            Self::KNm => "kNm",
        }
    }
}

/// The sensor's calibration as the TCP 49151 service reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    pub force_unit: ForceUnit,
    pub torque_unit: TorqueUnit,
    /// Counts per force unit.
    pub counts_per_force: u32,
    /// Counts per torque unit.
    pub counts_per_torque: u32,
    /// Per-channel scale factors (reported, not applied: the counts are already scaled).
    pub scale_factors: [u16; 6],
}

impl Calibration {
    /// The calibration the emulator reports by default (1e6 counts per N and per N·m, as
    /// the Net F/T's factory "counts per unit" are of that order).
    pub fn emulator_default() -> Self {
        Self {
            force_unit: ForceUnit::N,
            torque_unit: TorqueUnit::Nm,
            counts_per_force: 1_000_000,
            counts_per_torque: 1_000_000,
            scale_factors: [1; 6],
        }
    }

    /// The 20-byte calibration request.
    pub fn request() -> [u8; CALIB_REQUEST_LEN] {
        let mut b = [0u8; CALIB_REQUEST_LEN];
        b[0] = 0x01;
        b
    }

    /// Checks a calibration request (server side).
    pub fn check_request(buf: &[u8]) -> Result<(), RdtDecodeError> {
        if buf.len() != CALIB_REQUEST_LEN {
            return Err(RdtDecodeError::WrongLength {
                what: "calibration request",
                got: buf.len(),
                expected: "20",
            });
        }
        if buf[0] != 0x01 || buf[1..].iter().any(|&b| b != 0) {
            return Err(RdtDecodeError::BadCalibrationRequest(buf[0]));
        }
        Ok(())
    }

    pub fn encode(&self) -> [u8; CALIB_REPLY_LEN] {
        let mut b = [0u8; CALIB_REPLY_LEN];
        b[0..2].copy_from_slice(&RDT_HEADER.to_be_bytes());
        b[2] = self.force_unit as u8;
        b[3] = self.torque_unit as u8;
        b[4..8].copy_from_slice(&self.counts_per_force.to_be_bytes());
        b[8..12].copy_from_slice(&self.counts_per_torque.to_be_bytes());
        for (i, s) in self.scale_factors.iter().enumerate() {
            b[12 + 2 * i..14 + 2 * i].copy_from_slice(&s.to_be_bytes());
        }
        b
    }

    pub fn decode(buf: &[u8]) -> Result<Self, RdtDecodeError> {
        if buf.len() != CALIB_REPLY_LEN {
            return Err(RdtDecodeError::WrongLength {
                what: "calibration reply",
                got: buf.len(),
                expected: "24",
            });
        }
        let header = be_u16(&buf[0..2]);
        if header != RDT_HEADER {
            return Err(RdtDecodeError::BadHeader {
                what: "calibration reply",
                got: header,
            });
        }
        let force_unit = ForceUnit::from_code(buf[2])?;
        let torque_unit = TorqueUnit::from_code(buf[3])?;
        let counts_per_force = be_u32(&buf[4..8]);
        let counts_per_torque = be_u32(&buf[8..12]);
        if counts_per_force == 0 {
            return Err(RdtDecodeError::ZeroCounts("counts per force"));
        }
        if counts_per_torque == 0 {
            return Err(RdtDecodeError::ZeroCounts("counts per torque"));
        }
        let mut scale_factors = [0u16; 6];
        for (i, s) in scale_factors.iter_mut().enumerate() {
            *s = be_u16(&buf[12 + 2 * i..14 + 2 * i]);
        }
        Ok(Self {
            force_unit,
            torque_unit,
            counts_per_force,
            counts_per_torque,
            scale_factors,
        })
    }

    /// Newtons per count.
    pub fn newton_per_count(&self) -> f64 {
        self.force_unit.to_newton() / self.counts_per_force as f64
    }
    /// N·m per count.
    pub fn newton_metre_per_count(&self) -> f64 {
        self.torque_unit.to_newton_metre() / self.counts_per_torque as f64
    }

    /// Record counts → SI force (N) and torque (N·m).
    pub fn to_si(&self, counts: &[i32; 6]) -> (Vector3<f64>, Vector3<f64>) {
        let kf = self.newton_per_count();
        let kt = self.newton_metre_per_count();
        (
            Vector3::new(
                counts[0] as f64 * kf,
                counts[1] as f64 * kf,
                counts[2] as f64 * kf,
            ),
            Vector3::new(
                counts[3] as f64 * kt,
                counts[4] as f64 * kt,
                counts[5] as f64 * kt,
            ),
        )
    }

    /// SI force and torque → counts (rounded; saturates at the i32 range, and says so).
    pub fn to_counts(&self, force: &Vector3<f64>, torque: &Vector3<f64>) -> ([i32; 6], bool) {
        let kf = self.counts_per_force as f64 / self.force_unit.to_newton();
        let kt = self.counts_per_torque as f64 / self.torque_unit.to_newton_metre();
        let mut out = [0i32; 6];
        let mut saturated = false;
        for i in 0..3 {
            let (a, sa) = sat_i32(force[i] * kf);
            let (b, sb) = sat_i32(torque[i] * kt);
            out[i] = a;
            out[3 + i] = b;
            saturated |= sa | sb;
        }
        (out, saturated)
    }

    /// The Net F/T's `netftapi2.xml` configuration page (the fields HTTP clients such as
    /// pynetft read: product name, counts per unit and the unit names).
    pub fn netftapi2_xml(&self, product_name: &str) -> String {
        format!(
            "<?xml version=\"1.0\" encoding=\"ISO-8859-1\"?>\n<netft>\n<prodname>{}</prodname>\n\
             <cfgcpf>{}</cfgcpf>\n<cfgcpt>{}</cfgcpt>\n<scfgfu>{}</scfgfu>\n<scfgtu>{}</scfgtu>\n</netft>\n",
            xml_text(product_name),
            self.counts_per_force,
            self.counts_per_torque,
            self.force_unit.xml_name(),
            self.torque_unit.xml_name()
        )
    }
}

fn xml_text(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn sat_i32(x: f64) -> (i32, bool) {
    let r = x.round();
    if r.is_nan() {
        (0, true)
    } else if r > i32::MAX as f64 {
        (i32::MAX, true)
    } else if r < i32::MIN as f64 {
        (i32::MIN, true)
    } else {
        (r as i32, false)
    }
}

fn be_u16(b: &[u8]) -> u16 {
    u16::from_be_bytes([b[0], b[1]])
}
fn be_u32(b: &[u8]) -> u32 {
    u32::from_be_bytes([b[0], b[1], b[2], b[3]])
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn request_bytes_match_the_rdt_layout() {
        let r = RdtRequest::new(RdtCommand::StartRealtime, 0);
        assert_eq!(r.encode(), [0x12, 0x34, 0x00, 0x02, 0, 0, 0, 0]);
        let b = RdtRequest::new(RdtCommand::Bias, 7).encode();
        assert_eq!(b, [0x12, 0x34, 0x00, 0x42, 0, 0, 0, 7]);
        assert_eq!(
            RdtRequest::decode(&b).unwrap(),
            RdtRequest::new(RdtCommand::Bias, 7)
        );
    }

    #[test]
    fn record_roundtrip_and_byte_order() {
        let rec = RdtRecord {
            rdt_sequence: 1,
            ft_sequence: 0x0102_0304,
            status: 0x8000_0000,
            counts: [-1, 2, -3, 4, i32::MIN, i32::MAX],
        };
        let b = rec.encode();
        assert_eq!(&b[4..8], &[1, 2, 3, 4]);
        assert_eq!(&b[12..16], &[0xff, 0xff, 0xff, 0xff]);
        assert_eq!(RdtRecord::decode(&b).unwrap(), rec);
    }

    #[test]
    fn calibration_roundtrip_and_units() {
        let c = Calibration {
            force_unit: ForceUnit::Lbf,
            torque_unit: TorqueUnit::Nmm,
            counts_per_force: 1_000_000,
            counts_per_torque: 1000,
            scale_factors: [1, 2, 3, 4, 5, 6],
        };
        let b = c.encode();
        assert_eq!(&b[0..4], &[0x12, 0x34, 1, 4]);
        let d = Calibration::decode(&b).unwrap();
        assert_eq!(d, c);
        let (f, t) = d.to_si(&[1_000_000, 0, 0, 1000, 0, 0]);
        assert!((f.x - 4.448_221_615_260_5).abs() < 1e-12);
        assert!((t.x - 1e-3).abs() < 1e-15);
        assert!(Calibration::check_request(&Calibration::request()).is_ok());
    }

    #[test]
    fn counts_conversion_is_inverse_within_a_count() {
        let c = Calibration::emulator_default();
        let f = Vector3::new(12.345_678, -0.5, 300.0);
        let t = Vector3::new(0.1, -0.2, 0.3);
        let (counts, sat) = c.to_counts(&f, &t);
        assert!(!sat);
        let (f2, t2) = c.to_si(&counts);
        assert!((f - f2).amax() <= 0.5e-6 && (t - t2).amax() <= 0.5e-6);
        let (_, sat) = c.to_counts(&Vector3::new(1e9, 0.0, 0.0), &t);
        assert!(
            sat,
            "a force beyond the count range is reported as saturated"
        );
    }

    #[test]
    fn truncated_and_oversized_are_errors() {
        let rec = RdtRecord::default().encode();
        for n in 0..RECORD_LEN {
            assert!(RdtRecord::decode(&rec[..n]).is_err());
        }
        let mut big = rec.to_vec();
        big.push(0);
        assert!(RdtRecord::decode(&big).is_err());
        assert!(RdtRecord::datagram_records(&big).is_err());
        assert_eq!(RdtRecord::datagram_records(&[0u8; 72]).unwrap(), 2);
        assert!(RdtRecord::datagram_records(&[0u8; 36 * 41]).is_err());
        assert!(RdtRequest::decode(&[0x12, 0x34, 0, 2, 0, 0, 0]).is_err());
        assert!(matches!(
            RdtRequest::decode(&[0x12, 0x35, 0, 2, 0, 0, 0, 0]),
            Err(RdtDecodeError::BadHeader { .. })
        ));
        assert!(matches!(
            RdtRequest::decode(&[0x12, 0x34, 0, 9, 0, 0, 0, 0]),
            Err(RdtDecodeError::UnknownCommand(9))
        ));
        let mut cal = Calibration::emulator_default().encode();
        cal[2] = 9;
        assert!(matches!(
            Calibration::decode(&cal),
            Err(RdtDecodeError::UnknownUnit { .. })
        ));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        #[test]
        fn decoders_never_panic_on_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = RdtRequest::decode(&bytes);
            let _ = RdtRecord::decode(&bytes);
            let _ = RdtRecord::datagram_records(&bytes);
            let _ = Calibration::decode(&bytes);
            let _ = Calibration::check_request(&bytes);
        }

        #[test]
        fn record_roundtrips(a in any::<u32>(), b in any::<u32>(), s in any::<u32>(), c in any::<[i32; 6]>()) {
            let r = RdtRecord { rdt_sequence: a, ft_sequence: b, status: s, counts: c };
            prop_assert_eq!(RdtRecord::decode(&r.encode()).unwrap(), r);
        }
    }
}
