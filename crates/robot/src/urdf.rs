//! URDF: loading a serial chain (revolute, continuous, prismatic and fixed joints) into the
//! model's general form, and writing a model as URDF.
//!
//! URDF joints are not DH: a joint has an origin (xyz, rpy) in its parent link and an axis in
//! its child link. The model wants every joint to move about / along its own frame's z axis, so
//! each movable joint i gets the frame F_i = L_i·A_i, where L_i is the URDF child link frame and
//! A_i a constant rotation with A_i·ẑ = axis_i. Then F_i = F_{i−1}·(A_{i−1}ᵀ·O_i·A_i)·Motion(q),
//! so the fixed transform of joint i is A_{i−1}ᵀ·O_i·A_i (with the origins of fixed joints in
//! between folded in), and link inertias are re-expressed in F_i. Links rigidly attached by fixed
//! joints are merged into the moving link they hang on; those after the last movable joint's
//! child (the flange) are the tool.
//!
//! Optional railmill extension (ignored by other URDF tools): a top-level element
//! `<railmill home="q1 … qN" gravity="gx gy gz" qdd_max="a1 … aN"/>`. Without it: home = the
//! middle of each joint's range (0 for continuous joints), gravity (0, 0, −9.81), and
//! qdd_max = 10 × the velocity limit (URDF has no acceleration limit).

use std::collections::HashMap;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use quick_xml::events::{BytesStart, Event};

use crate::error::RobotError;
use crate::model::{Inertial, Joint, JointType, ModelParts, RobotModel, Tool};

#[derive(Clone, Debug)]
struct ULink {
    inertial: Option<Inertial>,
}

#[derive(Clone, Debug)]
struct UJoint {
    name: String,
    kind: String,
    parent: String,
    child: String,
    origin: Isometry3<f64>,
    axis: Vector3<f64>,
    lower: Option<f64>,
    upper: Option<f64>,
    velocity: Option<f64>,
    effort: Option<f64>,
}

#[derive(Default)]
struct Extension {
    home: Option<Vec<f64>>,
    gravity: Option<Vec<f64>>,
    qdd_max: Option<Vec<f64>>,
}

struct Doc {
    name: String,
    links: HashMap<String, ULink>,
    link_order: Vec<String>,
    joints: Vec<UJoint>,
    ext: Extension,
}

fn err(origin: &str, message: impl Into<String>) -> RobotError {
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

fn parse_doc(text: &str, origin: &str) -> Result<Doc, RobotError> {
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

/// A rotation taking ẑ to the unit vector `axis`.
fn align_z(axis: &Vector3<f64>) -> Matrix3<f64> {
    let z = Vector3::z();
    if (axis - z).norm() < 1e-15 {
        return Matrix3::identity();
    }
    match Rotation3::rotation_between(&z, axis) {
        Some(r) => r.into_inner(),
        None => Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI).into_inner(),
    }
}

fn rot(x: &Isometry3<f64>) -> Matrix3<f64> {
    x.rotation.to_rotation_matrix().into_inner()
}

fn iso_from(r: &Matrix3<f64>, p: &Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(*p),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r)),
    )
}

/// The URDF chain from link `base` to link `tip` as model parts.
pub fn urdf_to_parts(
    text: &str,
    base: &str,
    tip: &str,
    origin: &str,
) -> Result<ModelParts, RobotError> {
    let doc = parse_doc(text, origin)?;
    build(&doc, base, tip, origin)
}

fn build(doc: &Doc, base: &str, tip: &str, origin: &str) -> Result<ModelParts, RobotError> {
    for l in [base, tip] {
        if !doc.links.contains_key(l) {
            return Err(err(origin, format!("no link named `{l}`")));
        }
    }
    let mut parent_joint: HashMap<&str, &UJoint> = HashMap::new();
    for j in &doc.joints {
        for l in [&j.parent, &j.child] {
            if !doc.links.contains_key(l.as_str()) {
                return Err(err(
                    origin,
                    format!("joint `{}` refers to an unknown link `{l}`", j.name),
                ));
            }
        }
        if parent_joint.insert(j.child.as_str(), j).is_some() {
            return Err(err(
                origin,
                format!("link `{}` has two parent joints", j.child),
            ));
        }
    }
    // Walk up from the tip.
    let mut chain: Vec<&UJoint> = Vec::new();
    let mut l = tip;
    while l != base {
        let j = parent_joint
            .get(l)
            .ok_or_else(|| err(origin, format!("link `{tip}` is not below link `{base}`")))?;
        chain.push(j);
        l = j.parent.as_str();
        if chain.len() > doc.joints.len() {
            return Err(err(origin, "the joint tree has a cycle"));
        }
    }
    chain.reverse();
    let on_chain: std::collections::HashSet<&str> = std::iter::once(base)
        .chain(chain.iter().map(|j| j.child.as_str()))
        .collect();
    // Rigid branches: links attached by fixed joints to a link, not on the chain.
    let children: HashMap<&str, Vec<&UJoint>> =
        doc.joints.iter().fold(HashMap::new(), |mut m, j| {
            m.entry(j.parent.as_str()).or_default().push(j);
            m
        });
    // Poses (relative to `link`) of the links rigidly attached to `link` off the chain.
    fn rigid_branch<'a>(
        link: &'a str,
        pose: Isometry3<f64>,
        children: &HashMap<&'a str, Vec<&'a UJoint>>,
        on_chain: &std::collections::HashSet<&str>,
        out: &mut Vec<(&'a str, Isometry3<f64>)>,
    ) {
        if let Some(cs) = children.get(link) {
            for j in cs {
                if j.kind == "fixed" && !on_chain.contains(j.child.as_str()) {
                    let p = pose * j.origin;
                    out.push((j.child.as_str(), p));
                    rigid_branch(j.child.as_str(), p, children, on_chain, out);
                }
            }
        }
    }
    let inertial_of = |name: &str| {
        doc.links
            .get(name)
            .and_then(|l| l.inertial)
            .unwrap_or_else(Inertial::zero)
    };

    let movable: Vec<usize> = chain
        .iter()
        .enumerate()
        .filter(|(_, j)| j.kind != "fixed")
        .map(|(i, _)| i)
        .collect();
    let Some(&last_movable) = movable.last() else {
        return Err(err(
            origin,
            format!("no movable joint between `{base}` and `{tip}`"),
        ));
    };
    let flange = chain[last_movable].child.as_str();

    let mut joints: Vec<Joint> = Vec::new();
    // Pose of the current link in the current joint frame F_k (F_0 = base link frame).
    let mut t = Isometry3::<f64>::identity();
    let mut after_flange = false;
    let mut tool_inertial = Inertial::zero();
    let mut flange_to_tool = Isometry3::identity();
    let mut flange_pose = Isometry3::identity(); // pose of the current link in the flange frame
    let mut flange_to_sensor = None;
    let mut last_to_flange = Isometry3::identity();
    for (ci, j) in chain.iter().enumerate() {
        let o = t * j.origin; // joint frame before motion, in F_k
        match j.kind.as_str() {
            "fixed" => {
                t = o;
                let child_inertial = inertial_of(&j.child);
                if after_flange {
                    flange_pose *= j.origin;
                    tool_inertial =
                        tool_inertial.combined(&child_inertial.transformed(&flange_pose));
                    if j.child == "sensor" {
                        flange_to_sensor = Some(flange_pose);
                    }
                    // Branches off the tool part of the chain.
                    let mut br = Vec::new();
                    rigid_branch(&j.child, flange_pose, &children, &on_chain, &mut br);
                    for (name, p) in br {
                        tool_inertial = tool_inertial.combined(&inertial_of(name).transformed(&p));
                        if name == "sensor" {
                            flange_to_sensor = Some(p);
                        }
                    }
                } else if let Some(last) = joints.last_mut() {
                    let mut body = child_inertial.transformed(&t);
                    let mut br = Vec::new();
                    rigid_branch(&j.child, t, &children, &on_chain, &mut br);
                    for (name, p) in br {
                        body = body.combined(&inertial_of(name).transformed(&p));
                    }
                    last.link = last.link.combined(&body);
                }
            }
            "revolute" | "continuous" | "prismatic" => {
                let n = j.axis.norm();
                if n.is_nan() || n <= 1e-12 {
                    return Err(err(origin, format!("joint `{}` has a zero axis", j.name)));
                }
                let a = align_z(&(j.axis / n));
                let ai = iso_from(&a, &Vector3::zeros());
                let fixed = o * ai;
                let kind = if j.kind == "prismatic" {
                    JointType::Prismatic
                } else {
                    JointType::Revolute
                };
                let (q_min, q_max) = if j.kind == "continuous" {
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else {
                    match (j.lower, j.upper) {
                        (Some(lo), Some(hi)) if hi > lo => (lo, hi),
                        _ => {
                            return Err(err(
                                origin,
                                format!(
                                    "joint `{}`: <limit lower upper> with upper > lower is required",
                                    j.name
                                ),
                            ));
                        }
                    }
                };
                let qd_max = j.velocity.filter(|v| *v > 0.0).unwrap_or(f64::INFINITY);
                let tau_max = j.effort.filter(|v| *v > 0.0).unwrap_or(f64::INFINITY);
                // The child link frame in the new joint frame: Aᵀ.
                t = ai.inverse();
                let mut body = inertial_of(&j.child).transformed(&t);
                let is_flange = ci == last_movable;
                let mut br = Vec::new();
                rigid_branch(
                    &j.child,
                    Isometry3::identity(),
                    &children,
                    &on_chain,
                    &mut br,
                );
                for (name, p) in br {
                    if is_flange {
                        tool_inertial = tool_inertial.combined(&inertial_of(name).transformed(&p));
                        if name == "sensor" {
                            flange_to_sensor = Some(p);
                        }
                    } else {
                        body = body.combined(&inertial_of(name).transformed(&(t * p)));
                    }
                }
                joints.push(Joint {
                    name: j.name.clone(),
                    kind,
                    fixed_rot: rot(&fixed),
                    fixed_pos: fixed.translation.vector,
                    offset: 0.0,
                    dh: None,
                    link: body,
                    q_min,
                    q_max,
                    qd_max,
                    qdd_max: 10.0 * qd_max,
                    tau_max,
                });
                if is_flange {
                    after_flange = true;
                    last_to_flange = t;
                    flange_pose = Isometry3::identity();
                }
            }
            other => {
                return Err(err(
                    origin,
                    format!(
                        "joint `{}` has type `{other}`; only revolute, continuous, prismatic and fixed are supported",
                        j.name
                    ),
                ));
            }
        }
        if after_flange && chain[ci].child == tip {
            flange_to_tool = flange_pose;
        }
    }
    let _ = flange;
    let n = joints.len();
    if let Some(a) = &doc.ext.qdd_max {
        if a.len() != n || a.iter().any(|v| *v <= 0.0) {
            return Err(err(
                origin,
                format!("railmill qdd_max: expected {n} positive values"),
            ));
        }
        for (j, v) in joints.iter_mut().zip(a) {
            j.qdd_max = *v;
        }
    }
    let home = match &doc.ext.home {
        Some(h) => {
            if h.len() != n {
                return Err(err(
                    origin,
                    format!("railmill home: expected {n} values, got {}", h.len()),
                ));
            }
            h.clone()
        }
        None => joints
            .iter()
            .map(|j| {
                if j.q_min.is_finite() && j.q_max.is_finite() {
                    0.5 * (j.q_min + j.q_max)
                } else {
                    0.0
                }
            })
            .collect(),
    };
    let gravity = match &doc.ext.gravity {
        Some(g) => Vector3::new(g[0], g[1], g[2]),
        None => Vector3::new(0.0, 0.0, -9.81),
    };
    Ok(ModelParts {
        name: if doc.name.is_empty() {
            "urdf".into()
        } else {
            doc.name.clone()
        },
        origin: origin.into(),
        joints,
        world_from_base: Isometry3::identity(),
        last_to_flange,
        tool: Tool {
            inertial: tool_inertial,
            flange_to_tool,
            flange_to_sensor: flange_to_sensor.unwrap_or_else(Isometry3::identity),
        },
        gravity,
        home,
    })
}

pub(crate) fn parse(
    text: &str,
    base: &str,
    tip: &str,
    origin: &str,
) -> Result<ModelParts, RobotError> {
    urdf_to_parts(text, base, tip, origin)
}

/// Load a URDF choosing the chain automatically: from the root link (the one that is no joint's
/// child) to the link `tool_tip`, else `tool`, else the single leaf link.
pub(crate) fn from_urdf_auto<const N: usize>(
    text: &str,
    origin: &str,
) -> Result<RobotModel<N>, RobotError> {
    let doc = parse_doc(text, origin)?;
    let children: std::collections::HashSet<&str> =
        doc.joints.iter().map(|j| j.child.as_str()).collect();
    let parents: std::collections::HashSet<&str> =
        doc.joints.iter().map(|j| j.parent.as_str()).collect();
    let roots: Vec<&str> = doc
        .link_order
        .iter()
        .map(String::as_str)
        .filter(|l| !children.contains(l))
        .collect();
    let [root] = roots.as_slice() else {
        return Err(err(
            origin,
            format!("expected one root link, found {}: {roots:?}", roots.len()),
        ));
    };
    let tip = if doc.links.contains_key("tool_tip") {
        "tool_tip".to_string()
    } else if doc.links.contains_key("tool") {
        "tool".to_string()
    } else {
        let leaves: Vec<&str> = doc
            .link_order
            .iter()
            .map(String::as_str)
            .filter(|l| !parents.contains(l))
            .collect();
        match leaves.as_slice() {
            [one] => one.to_string(),
            _ => {
                return Err(err(
                    origin,
                    format!(
                        "cannot tell the tip link among the leaves {leaves:?}; name it `tool_tip`"
                    ),
                ));
            }
        }
    };
    RobotModel::from_parts(build(&doc, root, &tip, origin)?)
}

fn f(v: f64) -> String {
    format!("{v:?}")
}

fn xyz_rpy(x: &Isometry3<f64>) -> String {
    let p = x.translation.vector;
    let (r, pi, y) = x.rotation.euler_angles();
    format!(
        "xyz=\"{} {} {}\" rpy=\"{} {} {}\"",
        f(p.x),
        f(p.y),
        f(p.z),
        f(r),
        f(pi),
        f(y)
    )
}

fn inertial_xml(b: &Inertial, indent: &str) -> String {
    let i = b.inertia;
    format!(
        "{indent}<inertial>\n{indent}  <origin xyz=\"{} {} {}\" rpy=\"0 0 0\"/>\n{indent}  <mass value=\"{}\"/>\n{indent}  <inertia ixx=\"{}\" iyy=\"{}\" izz=\"{}\" ixy=\"{}\" ixz=\"{}\" iyz=\"{}\"/>\n{indent}</inertial>\n",
        f(b.com.x),
        f(b.com.y),
        f(b.com.z),
        f(b.mass),
        f(i[(0, 0)]),
        f(i[(1, 1)]),
        f(i[(2, 2)]),
        f(i[(0, 1)]),
        f(i[(0, 2)]),
        f(i[(1, 2)])
    )
}

impl<const N: usize> RobotModel<N> {
    /// The model as URDF: links `world` → `base` (fixed, the base placement) → one link per
    /// joint (the last is `flange`) → `tool` (fixed at the flange, the tool's mass) →
    /// `tool_tip` (the tool point), and `sensor` (fixed at the flange). Joint zeros equal the
    /// model's (DH offsets are folded into the joint origins), so q means the same in both.
    pub fn to_urdf(&self) -> String {
        let mut s = String::new();
        s.push_str("<?xml version=\"1.0\"?>\n");
        s.push_str(&format!(
            "<!-- Generated by railmill from the `{}` model (RobotModel::to_urdf); same robot, same joint values. -->\n",
            self.name
        ));
        s.push_str(&format!("<robot name=\"{}\">\n", self.name));
        let home: Vec<String> = self.home.iter().map(|v| f(*v)).collect();
        let qdd: Vec<String> = self.qdd_max.iter().map(|v| f(*v)).collect();
        s.push_str(&format!(
            "  <railmill home=\"{}\" gravity=\"{} {} {}\" qdd_max=\"{}\"/>\n",
            home.join(" "),
            f(self.gravity.x),
            f(self.gravity.y),
            f(self.gravity.z),
            qdd.join(" ")
        ));
        s.push_str("  <link name=\"world\"/>\n  <link name=\"base\"/>\n");
        s.push_str(&format!(
            "  <joint name=\"base_mount\" type=\"fixed\">\n    <parent link=\"world\"/>\n    <child link=\"base\"/>\n    <origin {}/>\n  </joint>\n",
            xyz_rpy(&self.world_from_base)
        ));
        let mut parent = "base".to_string();
        for (i, j) in self.joints.iter().enumerate() {
            let child = if i == N - 1 {
                "flange".to_string()
            } else {
                format!("link{}", i + 1)
            };
            let o = if j.kind == JointType::Prismatic {
                iso_from(
                    &j.fixed_rot,
                    &(j.fixed_pos + j.fixed_rot.column(2) * j.offset),
                )
            } else {
                let (sn, c) = j.offset.sin_cos();
                let rz = Matrix3::new(c, -sn, 0.0, sn, c, 0.0, 0.0, 0.0, 1.0);
                iso_from(&(j.fixed_rot * rz), &j.fixed_pos)
            };
            let kind = match j.kind {
                JointType::Prismatic => "prismatic",
                JointType::Revolute if j.q_min.is_finite() && j.q_max.is_finite() => "revolute",
                JointType::Revolute => "continuous",
            };
            s.push_str(&format!(
                "  <link name=\"{child}\">\n{}  </link>\n",
                inertial_xml(&j.link, "    ")
            ));
            s.push_str(&format!(
                "  <joint name=\"{}\" type=\"{kind}\">\n    <parent link=\"{parent}\"/>\n    <child link=\"{child}\"/>\n    <origin {}/>\n    <axis xyz=\"0 0 1\"/>\n    <limit lower=\"{}\" upper=\"{}\" velocity=\"{}\" effort=\"{}\"/>\n  </joint>\n",
                j.name,
                xyz_rpy(&o),
                f(j.q_min),
                f(j.q_max),
                f(j.qd_max),
                f(j.tau_max)
            ));
            parent = child;
        }
        s.push_str(&format!(
            "  <link name=\"tool\">\n{}  </link>\n",
            inertial_xml(&self.tool.inertial, "    ")
        ));
        s.push_str(&format!(
            "  <joint name=\"tool_mount\" type=\"fixed\">\n    <parent link=\"flange\"/>\n    <child link=\"tool\"/>\n    <origin {}/>\n  </joint>\n",
            xyz_rpy(&self.last_to_flange)
        ));
        s.push_str("  <link name=\"tool_tip\"/>\n");
        s.push_str(&format!(
            "  <joint name=\"tool_point\" type=\"fixed\">\n    <parent link=\"tool\"/>\n    <child link=\"tool_tip\"/>\n    <origin {}/>\n  </joint>\n",
            xyz_rpy(&self.tool.flange_to_tool)
        ));
        s.push_str("  <link name=\"sensor\"/>\n");
        s.push_str(&format!(
            "  <joint name=\"sensor_mount\" type=\"fixed\">\n    <parent link=\"flange\"/>\n    <child link=\"sensor\"/>\n    <origin {}/>\n  </joint>\n",
            xyz_rpy(&(self.last_to_flange * self.tool.flange_to_sensor))
        ));
        s.push_str("</robot>\n");
        s
    }
}
