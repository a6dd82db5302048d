//! KUKA RSI telegram codec (XML over UDP), both directions.
//!
//! Robot → sensor (`<Rob Type="KUKA">`): `RIst`/`RSol` (X Y Z in mm, A B C in deg),
//! `AIPos`/`ASPos` (A1..A6 in deg), `EIPos` (E1..E6; the linear track is E1, mm), `Delay D=`
//! (the robot's count of late packets) and `IPOC` (the robot's clock, ms).
//! Sensor → robot (`<Sen Type="...">`): `RKorr` (Cartesian) or `AKorr` + `EKorr` (axis)
//! corrections and the echoed `IPOC`.
//!
//! Tag names come from [`RsiTags`] (the robot's RSI configuration defines them). Parsing never
//! allocates and never panics; writing goes into a caller-owned, pre-sized buffer.

use crate::xml::{self, Attrs, XmlError};
use serde::{Deserialize, Serialize};
use std::io::Write;

/// The element and type names of the RSI configuration (`RSI_EthernetConfig.xml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RsiTags {
    /// `Type` of the robot's `<Rob>` root.
    pub rob_type: String,
    /// `Type` of our `<Sen>` root (the configuration's SENTYPE).
    pub sen_type: String,
    /// Cartesian actual pose element (X Y Z A B C).
    pub cart_actual: String,
    /// Cartesian set-point element.
    pub cart_setpoint: String,
    /// Robot axes actual (A1..A6).
    pub axis_actual: String,
    /// Robot axes set-point.
    pub axis_setpoint: String,
    /// External axes actual (E1..E6).
    pub ext_actual: String,
    /// The robot's late-packet counter element (attribute `D`).
    pub delay: String,
    /// Clock element.
    pub ipoc: String,
    /// Cartesian correction element.
    pub cart_corr: String,
    /// Axis correction element.
    pub axis_corr: String,
    /// External-axis correction element.
    pub ext_corr: String,
}

impl Default for RsiTags {
    fn default() -> Self {
        Self {
            rob_type: "KUKA".into(),
            sen_type: "ImFree".into(),
            cart_actual: "RIst".into(),
            cart_setpoint: "RSol".into(),
            axis_actual: "AIPos".into(),
            axis_setpoint: "ASPos".into(),
            ext_actual: "EIPos".into(),
            delay: "Delay".into(),
            ipoc: "IPOC".into(),
            cart_corr: "RKorr".into(),
            axis_corr: "AKorr".into(),
            ext_corr: "EKorr".into(),
        }
    }
}

/// A malformed RSI telegram.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RsiDecodeError {
    #[error("RSI telegram is not well-formed: {0}")]
    Xml(#[from] XmlError),
    #[error("RSI telegram: root element is not the expected one")]
    WrongRoot,
    #[error("RSI telegram: root Type attribute does not match the configured type")]
    WrongType,
    #[error("RSI telegram: no IPOC")]
    NoIpoc,
    #[error("RSI telegram: a number does not parse")]
    BadNumber,
    #[error("RSI telegram: element appears twice")]
    Duplicate,
}

/// Six values and which of them were present (bit i = value i).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Six {
    pub v: [f64; 6],
    pub present: u8,
}

impl Six {
    pub fn all(v: [f64; 6]) -> Self {
        Self { v, present: 0x3f }
    }
    pub fn complete(&self) -> bool {
        self.present == 0x3f
    }
    pub fn has(&self, i: usize) -> bool {
        self.present & (1 << i) != 0
    }
}

const CART_NAMES: [&[u8]; 6] = [b"X", b"Y", b"Z", b"A", b"B", b"C"];
const AXIS_NAMES: [&[u8]; 6] = [b"A1", b"A2", b"A3", b"A4", b"A5", b"A6"];
const EXT_NAMES: [&[u8]; 6] = [b"E1", b"E2", b"E3", b"E4", b"E5", b"E6"];

/// One robot telegram.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobFrame {
    pub ipoc: u64,
    pub cart_actual: Option<Six>,
    pub cart_setpoint: Option<Six>,
    pub axis_actual: Option<Six>,
    pub axis_setpoint: Option<Six>,
    pub ext_actual: Option<Six>,
    /// The robot's count of late packets (`Delay D=`).
    pub delay: Option<u64>,
}

/// One sensor telegram (corrections).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SenFrame {
    pub ipoc: u64,
    pub cart_corr: Option<Six>,
    pub axis_corr: Option<Six>,
    pub ext_corr: Option<Six>,
}

fn parse_f64(v: &[u8]) -> Result<f64, RsiDecodeError> {
    let s = std::str::from_utf8(v).map_err(|_| RsiDecodeError::BadNumber)?;
    let x: f64 = s.trim().parse().map_err(|_| RsiDecodeError::BadNumber)?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(RsiDecodeError::BadNumber)
    }
}

fn parse_u64(v: &[u8]) -> Result<u64, RsiDecodeError> {
    let s = std::str::from_utf8(v).map_err(|_| RsiDecodeError::BadNumber)?;
    s.trim().parse().map_err(|_| RsiDecodeError::BadNumber)
}

fn parse_six(attrs: &[u8], names: &[&[u8]; 6]) -> Result<Six, RsiDecodeError> {
    let mut six = Six::default();
    for a in Attrs::new(attrs) {
        let (k, v) = a?;
        if let Some(i) = names.iter().position(|n| *n == k) {
            six.v[i] = parse_f64(v)?;
            six.present |= 1 << i;
        }
    }
    Ok(six)
}

fn root_type_matches(attrs: &[u8], want: &str) -> Result<bool, RsiDecodeError> {
    for a in Attrs::new(attrs) {
        let (k, v) = a?;
        if k == b"Type" {
            return Ok(v == want.as_bytes());
        }
    }
    Ok(false)
}

fn set_once(slot: &mut Option<Six>, v: Six) -> Result<(), RsiDecodeError> {
    if slot.is_some() {
        return Err(RsiDecodeError::Duplicate);
    }
    *slot = Some(v);
    Ok(())
}

/// Walks one telegram: checks the root element's name and `Type`, reads the `IPOC` (exactly
/// once), and hands every other top-level element's name and attributes to `on_elem`.
/// Returns the IPOC. Shared by both sides of the protocol.
fn walk_telegram<'a>(
    buf: &'a [u8],
    root_name: &[u8],
    root_type: &str,
    ipoc_tag: &str,
    mut on_elem: impl FnMut(&'a [u8], &'a [u8]) -> Result<(), RsiDecodeError>,
) -> Result<u64, RsiDecodeError> {
    let mut ipoc: Option<u64> = None;
    let mut type_ok = false;
    let mut inner: Result<(), RsiDecodeError> = Ok(());
    let root = xml::walk(buf, |depth, name, attrs, text| {
        let r = (|| {
            if depth == 0 {
                type_ok = name == root_name && root_type_matches(attrs, root_type)?;
                return Ok(());
            }
            if depth != 1 {
                return Ok(());
            }
            if name == ipoc_tag.as_bytes() {
                if ipoc.is_some() {
                    return Err(RsiDecodeError::Duplicate);
                }
                ipoc = Some(parse_u64(text)?);
                Ok(())
            } else {
                on_elem(name, attrs)
            }
        })();
        if let Err(e) = r {
            inner = Err(e);
            return Err(XmlError::Malformed(0));
        }
        Ok(())
    });
    inner?;
    let root = root?;
    if root != root_name {
        return Err(RsiDecodeError::WrongRoot);
    }
    if !type_ok {
        return Err(RsiDecodeError::WrongType);
    }
    ipoc.ok_or(RsiDecodeError::NoIpoc)
}

/// Parses a robot telegram.
pub fn parse_rob(buf: &[u8], tags: &RsiTags) -> Result<RobFrame, RsiDecodeError> {
    let mut f = RobFrame::default();
    f.ipoc = walk_telegram(buf, b"Rob", &tags.rob_type, &tags.ipoc, |n, attrs| {
        if n == tags.cart_actual.as_bytes() {
            set_once(&mut f.cart_actual, parse_six(attrs, &CART_NAMES)?)?;
        } else if n == tags.cart_setpoint.as_bytes() {
            set_once(&mut f.cart_setpoint, parse_six(attrs, &CART_NAMES)?)?;
        } else if n == tags.axis_actual.as_bytes() {
            set_once(&mut f.axis_actual, parse_six(attrs, &AXIS_NAMES)?)?;
        } else if n == tags.axis_setpoint.as_bytes() {
            set_once(&mut f.axis_setpoint, parse_six(attrs, &AXIS_NAMES)?)?;
        } else if n == tags.ext_actual.as_bytes() {
            set_once(&mut f.ext_actual, parse_six(attrs, &EXT_NAMES)?)?;
        } else if n == tags.delay.as_bytes() {
            for a in Attrs::new(attrs) {
                let (k, v) = a?;
                if k == b"D" {
                    f.delay = Some(parse_f64(v)?.max(0.0) as u64);
                }
            }
        }
        Ok(())
    })?;
    Ok(f)
}

/// Parses a sensor telegram (the emulator's side).
pub fn parse_sen(buf: &[u8], tags: &RsiTags) -> Result<SenFrame, RsiDecodeError> {
    let mut f = SenFrame::default();
    f.ipoc = walk_telegram(buf, b"Sen", &tags.sen_type, &tags.ipoc, |n, attrs| {
        if n == tags.cart_corr.as_bytes() {
            set_once(&mut f.cart_corr, parse_six(attrs, &CART_NAMES)?)?;
        } else if n == tags.axis_corr.as_bytes() {
            set_once(&mut f.axis_corr, parse_six(attrs, &AXIS_NAMES)?)?;
        } else if n == tags.ext_corr.as_bytes() {
            set_once(&mut f.ext_corr, parse_six(attrs, &EXT_NAMES)?)?;
        }
        Ok(())
    })?;
    Ok(f)
}

fn write_six(out: &mut Vec<u8>, tag: &str, names: &[&[u8]; 6], six: &Six, decimals: usize) {
    // io::Write for Vec<u8> cannot fail; it only allocates past the capacity.
    let _ = write!(out, "<{tag}");
    for (i, n) in names.iter().enumerate() {
        if six.has(i) {
            out.push(b' ');
            out.extend_from_slice(n);
            let _ = write!(out, "=\"{:.*}\"", decimals, six.v[i]);
        }
    }
    out.extend_from_slice(b" />");
}

/// Buffer capacity that holds any telegram these writers produce (with margin).
pub const TELEGRAM_CAPACITY: usize = 2048;

/// Writes a sensor telegram into `out` (cleared first; no allocation while `out` has
/// [`TELEGRAM_CAPACITY`]).
pub fn write_sen(out: &mut Vec<u8>, tags: &RsiTags, f: &SenFrame) {
    out.clear();
    let _ = write!(out, "<Sen Type=\"{}\">", tags.sen_type);
    if let Some(s) = &f.cart_corr {
        write_six(out, &tags.cart_corr, &CART_NAMES, s, 6);
    }
    if let Some(s) = &f.axis_corr {
        write_six(out, &tags.axis_corr, &AXIS_NAMES, s, 6);
    }
    if let Some(s) = &f.ext_corr {
        write_six(out, &tags.ext_corr, &EXT_NAMES, s, 6);
    }
    let _ = write!(out, "<{0}>{1}</{0}></Sen>", tags.ipoc, f.ipoc);
}

/// Writes a robot telegram into `out` (the emulator's side).
pub fn write_rob(out: &mut Vec<u8>, tags: &RsiTags, f: &RobFrame) {
    out.clear();
    let _ = write!(out, "<Rob Type=\"{}\">", tags.rob_type);
    let d = 6;
    if let Some(s) = &f.cart_actual {
        write_six(out, &tags.cart_actual, &CART_NAMES, s, d);
    }
    if let Some(s) = &f.cart_setpoint {
        write_six(out, &tags.cart_setpoint, &CART_NAMES, s, d);
    }
    if let Some(s) = &f.axis_actual {
        write_six(out, &tags.axis_actual, &AXIS_NAMES, s, d);
    }
    if let Some(s) = &f.axis_setpoint {
        write_six(out, &tags.axis_setpoint, &AXIS_NAMES, s, d);
    }
    if let Some(s) = &f.ext_actual {
        write_six(out, &tags.ext_actual, &EXT_NAMES, s, d);
    }
    if let Some(dl) = f.delay {
        let _ = write!(out, "<{} D=\"{}\" />", tags.delay, dl);
    }
    let _ = write!(out, "<{0}>{1}</{0}></Rob>", tags.ipoc, f.ipoc);
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const KUKA_SAMPLE: &str = r#"<Rob Type="KUKA">
<RIst X="445.0" Y="-12.5" Z="870.1" A="180.0" B="0.0" C="180.0"/>
<RSol X="445.0" Y="-12.5" Z="870.1" A="180.0" B="0.0" C="180.0"/>
<AIPos A1="0.0" A2="-90.0" A3="90.0" A4="0.0" A5="45.0" A6="0.0"/>
<ASPos A1="0.0" A2="-90.0" A3="90.0" A4="0.0" A5="45.0" A6="0.0"/>
<EIPos E1="1250.5" E2="0.0" E3="0.0" E4="0.0" E5="0.0" E6="0.0"/>
<Delay D="3"/>
<Digout o1="0" o2="1"/>
<Tech C11="0" C12="0"/>
<IPOC>4208836</IPOC>
</Rob>"#;

    #[test]
    fn parses_a_kuka_telegram() {
        let f = parse_rob(KUKA_SAMPLE.as_bytes(), &RsiTags::default()).unwrap();
        assert_eq!(f.ipoc, 4208836);
        assert_eq!(f.delay, Some(3));
        let a = f.axis_actual.unwrap();
        assert!(a.complete());
        assert_eq!(a.v[1], -90.0);
        assert_eq!(f.ext_actual.unwrap().v[0], 1250.5);
        assert_eq!(f.cart_actual.unwrap().v[2], 870.1);
    }

    #[test]
    fn sen_roundtrip_and_configured_tags() {
        let tags = RsiTags {
            sen_type: "railmill".into(),
            ..RsiTags::default()
        };
        let f = SenFrame {
            ipoc: 99,
            cart_corr: None,
            axis_corr: Some(Six::all([0.1, -0.2, 0.3, 0.0, 1e-6, -5.5])),
            ext_corr: Some(Six {
                v: [12.25, 0.0, 0.0, 0.0, 0.0, 0.0],
                present: 1,
            }),
        };
        let mut out = Vec::with_capacity(TELEGRAM_CAPACITY);
        write_sen(&mut out, &tags, &f);
        let s = std::str::from_utf8(&out).unwrap();
        assert!(
            s.starts_with("<Sen Type=\"railmill\"><AKorr A1=\"0.100000\""),
            "{s}"
        );
        let back = parse_sen(&out, &tags).unwrap();
        assert_eq!(back.ipoc, 99);
        assert_eq!(back.ext_corr.unwrap().present, 1);
        assert!((back.axis_corr.unwrap().v[5] + 5.5).abs() < 1e-12);
        // wrong SENTYPE is rejected
        assert_eq!(
            parse_sen(&out, &RsiTags::default()),
            Err(RsiDecodeError::WrongType)
        );
    }

    #[test]
    fn rob_writer_output_parses_with_quick_xml_too() {
        // Differential check of our tokenizer against quick-xml on the emulator's output.
        let f = RobFrame {
            ipoc: 123456,
            cart_actual: Some(Six::all([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])),
            cart_setpoint: None,
            axis_actual: Some(Six::all([10.0, -20.0, 30.0, -40.0, 50.0, -60.0])),
            axis_setpoint: Some(Six::all([10.0, -20.0, 30.0, -40.0, 50.0, -60.0])),
            ext_actual: Some(Six::all([1500.0, 0.0, 0.0, 0.0, 0.0, 0.0])),
            delay: Some(7),
        };
        let tags = RsiTags::default();
        let mut out = Vec::with_capacity(TELEGRAM_CAPACITY);
        write_rob(&mut out, &tags, &f);
        assert_eq!(parse_rob(&out, &tags).unwrap(), f);
        let mut r = quick_xml::Reader::from_reader(&out[..]);
        let mut aipos = Vec::new();
        let mut ipoc = String::new();
        let mut in_ipoc = false;
        loop {
            match r.read_event().unwrap() {
                quick_xml::events::Event::Empty(e) if e.name().as_ref() == b"AIPos" => {
                    for a in e.attributes() {
                        let a = a.unwrap();
                        aipos.push(
                            std::str::from_utf8(&a.value)
                                .unwrap()
                                .parse::<f64>()
                                .unwrap(),
                        );
                    }
                }
                quick_xml::events::Event::Start(e) if e.name().as_ref() == b"IPOC" => {
                    in_ipoc = true
                }
                quick_xml::events::Event::Text(t) if in_ipoc => {
                    ipoc = String::from_utf8(t.to_vec()).unwrap();
                    in_ipoc = false;
                }
                quick_xml::events::Event::Eof => break,
                _ => {}
            }
        }
        assert_eq!(aipos, f.axis_actual.unwrap().v.to_vec());
        assert_eq!(ipoc.parse::<u64>().unwrap(), f.ipoc);
    }

    #[test]
    fn rejects_malformed_telegrams() {
        let tags = RsiTags::default();
        let ok = KUKA_SAMPLE.as_bytes();
        for n in 0..ok.len() - 1 {
            // every truncation is an error (the last byte is '>', so cutting it breaks the end tag)
            assert!(parse_rob(&ok[..n], &tags).is_err(), "truncated at {n}");
        }
        assert_eq!(
            parse_rob(
                b"<Rob Type=\"KUKA\"><AIPos A1=\"x\"/><IPOC>1</IPOC></Rob>",
                &tags
            ),
            Err(RsiDecodeError::BadNumber)
        );
        assert_eq!(
            parse_rob(b"<Rob Type=\"KUKA\"></Rob>", &tags),
            Err(RsiDecodeError::NoIpoc)
        );
        assert_eq!(
            parse_rob(b"<Rob Type=\"ABB\"><IPOC>1</IPOC></Rob>", &tags),
            Err(RsiDecodeError::WrongType)
        );
        assert_eq!(
            parse_rob(b"<Sen Type=\"KUKA\"><IPOC>1</IPOC></Sen>", &tags),
            Err(RsiDecodeError::WrongRoot)
        );
        assert_eq!(
            parse_rob(
                b"<Rob Type=\"KUKA\"><IPOC>1</IPOC><IPOC>2</IPOC></Rob>",
                &tags
            ),
            Err(RsiDecodeError::Duplicate)
        );
        assert!(
            parse_rob(
                b"<Rob Type=\"KUKA\"><AIPos A1=\"inf\"/><IPOC>1</IPOC></Rob>",
                &tags
            )
            .is_err()
        );
    }

    #[test]
    fn parse_and_write_do_not_allocate() {
        let tags = RsiTags::default();
        let mut out = Vec::with_capacity(TELEGRAM_CAPACITY);
        let f = parse_rob(KUKA_SAMPLE.as_bytes(), &tags).unwrap();
        let sen = SenFrame {
            ipoc: f.ipoc,
            axis_corr: Some(Six::all([0.5; 6])),
            ..Default::default()
        };
        assert_no_alloc::assert_no_alloc(|| {
            let f2 = parse_rob(KUKA_SAMPLE.as_bytes(), &tags).unwrap();
            write_sen(&mut out, &tags, &sen);
            write_rob(&mut out, &tags, &f2);
            let _ = parse_rob(b"<Rob Type=\"KUKA\"><IPOC>x</IPOC></Rob>", &tags);
        });
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(3000))]
        #[test]
        fn parsers_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let tags = RsiTags::default();
            let _ = parse_rob(&bytes, &tags);
            let _ = parse_sen(&bytes, &tags);
        }

        #[test]
        fn mutated_telegrams_never_panic(pos in 0usize..400, byte in any::<u8>(), cut in 0usize..420) {
            let tags = RsiTags::default();
            let mut b = KUKA_SAMPLE.as_bytes().to_vec();
            let p = pos % b.len();
            b[p] = byte;
            b.truncate(cut.min(b.len()));
            let _ = parse_rob(&b, &tags);
        }

        #[test]
        fn rob_roundtrip(ipoc in any::<u64>(), a in proptest::array::uniform6(-1e4f64..1e4), e1 in -1e5f64..1e5) {
            let tags = RsiTags::default();
            let f = RobFrame { ipoc, axis_actual: Some(Six::all(a)), ext_actual: Some(Six { v: [e1, 0.0, 0.0, 0.0, 0.0, 0.0], present: 1 }), ..Default::default() };
            let mut out = Vec::with_capacity(TELEGRAM_CAPACITY);
            write_rob(&mut out, &tags, &f);
            let g = parse_rob(&out, &tags).unwrap();
            prop_assert_eq!(g.ipoc, ipoc);
            for i in 0..6 { prop_assert!((g.axis_actual.unwrap().v[i] - a[i]).abs() <= 5.1e-7, "6 decimals written"); }
        }
    }
}
