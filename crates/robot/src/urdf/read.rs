//! Reading a URDF document: its links, joints and the railmill extension element, as written.

use std::collections::HashMap;

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use quick_xml::events::{BytesStart, Event};

use crate::error::RobotError;
use crate::model::Inertial;

#[derive(Clone, Debug)]
pub(super) struct ULink {
    pub(super) inertial: Option<Inertial>,
}

#[derive(Clone, Debug)]
pub(super) struct UJoint {
    pub(super) name: String,
    pub(super) kind: String,
    pub(super) parent: String,
    pub(super) child: String,
    pub(super) origin: Isometry3<f64>,
    pub(super) axis: Vector3<f64>,
    pub(super) lower: Option<f64>,
    pub(super) upper: Option<f64>,
    pub(super) velocity: Option<f64>,
    pub(super) effort: Option<f64>,
}

#[derive(Default)]
pub(super) struct Extension {
    pub(super) home: Option<Vec<f64>>,
    pub(super) gravity: Option<Vec<f64>>,
    pub(super) qdd_max: Option<Vec<f64>>,
}

pub(super) struct Doc {
    pub(super) name: String,
    pub(super) links: HashMap<String, ULink>,
    pub(super) link_order: Vec<String>,
    pub(super) joints: Vec<UJoint>,
    pub(super) ext: Extension,
}

pub(super) fn err(origin: &str, message: impl Into<String>) -> RobotError {
    RobotError::Urdf {
        origin: origin.into(),
        message: message.into(),
    }
}

fn attrs(e: &BytesStart, origin: &str) -> Result<HashMap<String, String>, RobotError> {
    let mut m = HashMap::new();
    for a in e.attributes() {
        let a = a.map_err(|x| err(origin, format!("bad attribute: {x}")))?;
        let k = String::from_utf8_lossy(a.key.as_ref()).into_owned();
        let v = a
            .unescape_value()
            .map_err(|x| err(origin, format!("bad attribute value: {x}")))?
            .into_owned();
        m.insert(k, v);
    }
    Ok(m)
}

fn floats(s: &str, n: usize, what: &str, origin: &str) -> Result<Vec<f64>, RobotError> {
    let v: Result<Vec<f64>, _> = s.split_whitespace().map(|t| t.parse::<f64>()).collect();
    match v {
        Ok(v) if (n == 0 || v.len() == n) && v.iter().all(|x| x.is_finite()) => Ok(v),
        _ => Err(err(
            origin,
            format!(
                "{what} = \"{s}\": expected {} finite numbers",
                if n == 0 {
                    "N".to_string()
                } else {
                    n.to_string()
                }
            ),
        )),
    }
}

fn float(
    a: &HashMap<String, String>,
    key: &str,
    what: &str,
    origin: &str,
) -> Result<Option<f64>, RobotError> {
    match a.get(key) {
        None => Ok(None),
        Some(s) => Ok(Some(floats(s, 1, &format!("{what} {key}"), origin)?[0])),
    }
}

fn origin_of(
    a: &HashMap<String, String>,
    what: &str,
    origin: &str,
) -> Result<Isometry3<f64>, RobotError> {
    let xyz = match a.get("xyz") {
        Some(s) => floats(s, 3, &format!("{what} origin xyz"), origin)?,
        None => vec![0.0; 3],
    };
    let rpy = match a.get("rpy") {
        Some(s) => floats(s, 3, &format!("{what} origin rpy"), origin)?,
        None => vec![0.0; 3],
    };
    Ok(Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    ))
}

pub(super) fn parse_doc(text: &str, origin: &str) -> Result<Doc, RobotError> {
    let mut reader = quick_xml::Reader::from_str(text);
    reader.config_mut().trim_text(true);
    let mut doc = Doc {
        name: String::new(),
        links: HashMap::new(),
        link_order: Vec::new(),
        joints: Vec::new(),
        ext: Extension::default(),
    };
    let mut stack: Vec<String> = Vec::new();
    let mut cur_link: Option<(String, ULink)> = None;
    let mut cur_joint: Option<UJoint> = None;
    // Inertial being read: origin, mass, inertia.
    let mut in_origin = Isometry3::identity();
    let mut in_mass = None;
    let mut in_inertia: Option<Matrix3<f64>> = None;
    let mut seen_robot = false;
    loop {
        let ev = reader.read_event().map_err(|e| {
            err(
                origin,
                format!("XML error at byte {}: {e}", reader.buffer_position()),
            )
        })?;
        let (e, empty) = match &ev {
            Event::Start(e) => (Some(e.clone()), false),
            Event::Empty(e) => (Some(e.clone()), true),
            Event::End(_) => {
                let name = stack.pop().unwrap_or_default();
                close(
                    &name,
                    &stack,
                    &mut doc,
                    &mut cur_link,
                    &mut cur_joint,
                    &mut in_origin,
                    &mut in_mass,
                    &mut in_inertia,
                    origin,
                )?;
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let Some(e) = e else { continue };
        let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
        let a = attrs(&e, origin)?;
        let depth = stack.len();
        let parent = stack.last().map(String::as_str).unwrap_or("");
        match (depth, parent, name.as_str()) {
            (0, _, "robot") => {
                seen_robot = true;
                doc.name = a.get("name").cloned().unwrap_or_default();
            }
            (0, _, other) => {
                return Err(err(
                    origin,
                    format!("the root element is <{other}>, expected <robot>"),
                ));
            }
            (1, _, "link") => {
                let n = a
                    .get("name")
                    .cloned()
                    .ok_or_else(|| err(origin, "a <link> without a name"))?;
                cur_link = Some((n, ULink { inertial: None }));
            }
            (1, _, "joint") => {
                let n = a
                    .get("name")
                    .cloned()
                    .ok_or_else(|| err(origin, "a <joint> without a name"))?;
                let kind = a
                    .get("type")
                    .cloned()
                    .ok_or_else(|| err(origin, format!("joint `{n}` has no type")))?;
                cur_joint = Some(UJoint {
                    name: n,
                    kind,
                    parent: String::new(),
                    child: String::new(),
                    origin: Isometry3::identity(),
                    axis: Vector3::x(),
                    lower: None,
                    upper: None,
                    velocity: None,
                    effort: None,
                });
            }
            (1, _, "railmill") => {
                if let Some(s) = a.get("home") {
                    doc.ext.home = Some(floats(s, 0, "railmill home", origin)?);
                }
                if let Some(s) = a.get("gravity") {
                    doc.ext.gravity = Some(floats(s, 3, "railmill gravity", origin)?);
                }
                if let Some(s) = a.get("qdd_max") {
                    doc.ext.qdd_max = Some(floats(s, 0, "railmill qdd_max", origin)?);
                }
            }
            (2, "link", "inertial") => {
                in_origin = Isometry3::identity();
                in_mass = None;
                in_inertia = None;
            }
            (3, "inertial", "origin") => in_origin = origin_of(&a, "inertial", origin)?,
            (3, "inertial", "mass") => in_mass = float(&a, "value", "mass", origin)?,
            (3, "inertial", "inertia") => {
                let mut v = [0.0; 6];
                for (k, key) in ["ixx", "iyy", "izz", "ixy", "ixz", "iyz"]
                    .iter()
                    .enumerate()
                {
                    v[k] = float(&a, key, "inertia", origin)?.unwrap_or(0.0);
                }
                let [ixx, iyy, izz, ixy, ixz, iyz] = v;
                in_inertia = Some(Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz));
            }
            (2, "joint", tag) => {
                if let Some(j) = cur_joint.as_mut() {
                    let what = format!("joint `{}`", j.name);
                    match tag {
                        "origin" => j.origin = origin_of(&a, &what, origin)?,
                        "parent" => j.parent = a.get("link").cloned().unwrap_or_default(),
                        "child" => j.child = a.get("link").cloned().unwrap_or_default(),
                        "axis" => {
                            let v = floats(
                                a.get("xyz").map(String::as_str).unwrap_or("1 0 0"),
                                3,
                                &format!("{what} axis"),
                                origin,
                            )?;
                            j.axis = Vector3::new(v[0], v[1], v[2]);
                        }
                        "limit" => {
                            j.lower = float(&a, "lower", &format!("{what} limit"), origin)?;
                            j.upper = float(&a, "upper", &format!("{what} limit"), origin)?;
                            j.velocity = float(&a, "velocity", &format!("{what} limit"), origin)?;
                            j.effort = float(&a, "effort", &format!("{what} limit"), origin)?;
                        }
                        _ => {}
                    }
                }
            }
            _ => {}
        }
        if empty {
            close(
                &name,
                &stack,
                &mut doc,
                &mut cur_link,
                &mut cur_joint,
                &mut in_origin,
                &mut in_mass,
                &mut in_inertia,
                origin,
            )?;
        } else {
            stack.push(name);
        }
    }
    if !seen_robot {
        return Err(err(origin, "no <robot> element"));
    }
    Ok(doc)
}

#[allow(clippy::too_many_arguments)]
fn close(
    name: &str,
    stack: &[String],
    doc: &mut Doc,
    cur_link: &mut Option<(String, ULink)>,
    cur_joint: &mut Option<UJoint>,
    in_origin: &mut Isometry3<f64>,
    in_mass: &mut Option<f64>,
    in_inertia: &mut Option<Matrix3<f64>>,
    origin: &str,
) -> Result<(), RobotError> {
    let depth = stack.len();
    match (depth, name) {
        (1, "link") => {
            if let Some((n, l)) = cur_link.take() {
                if doc.links.insert(n.clone(), l).is_some() {
                    return Err(err(origin, format!("link `{n}` is defined twice")));
                }
                doc.link_order.push(n);
            }
        }
        (1, "joint") => {
            if let Some(j) = cur_joint.take() {
                doc.joints.push(j);
            }
        }
        (2, "inertial") => {
            if let Some((n, l)) = cur_link.as_mut() {
                let mass = in_mass
                    .ok_or_else(|| err(origin, format!("link `{n}`: <inertial> without <mass>")))?;
                if mass < 0.0 {
                    return Err(err(origin, format!("link `{n}`: mass {mass} is negative")));
                }
                let i = in_inertia.unwrap_or_else(Matrix3::zeros);
                let r = in_origin.rotation.to_rotation_matrix().into_inner();
                l.inertial = Some(Inertial {
                    mass,
                    com: in_origin.translation.vector,
                    inertia: r * i * r.transpose(),
                });
            }
        }
        _ => {}
    }
    Ok(())
}
