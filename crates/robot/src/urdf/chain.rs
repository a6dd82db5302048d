//! Building the model's joints and tool from a URDF chain, in stages: the tree (each link's
//! parent and child joints), the chain from base to tip, the walk down the chain (movable joints
//! become model joints in their own z-aligned frames, fixed joints fold their links into the
//! moving link they hang on, or past the flange into the tool), and the railmill extension.

use std::collections::{HashMap, HashSet};

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::read::{Doc, UJoint, err};
use crate::error::RobotError;
use crate::model::{Inertial, Joint, JointType, ModelParts, Tool};

/// The model parts of the chain from link `base` to link `tip`.
pub(super) fn build(
    doc: &Doc,
    base: &str,
    tip: &str,
    origin: &str,
) -> Result<ModelParts, RobotError> {
    let tree = Tree::new(doc, base, tip, origin)?;
    let chain = tree.chain(base, tip, origin)?;
    let Some(last_movable) = chain.iter().rposition(|j| j.kind != "fixed") else {
        return Err(err(
            origin,
            format!("no movable joint between `{base}` and `{tip}`"),
        ));
    };
    let mut walk = Walk::new(&tree, base, &chain);
    for (ci, j) in chain.iter().enumerate() {
        let o = walk.t * j.origin; // joint frame before motion, in F_k
        match j.kind.as_str() {
            "fixed" => walk.fixed(j, o),
            "revolute" | "continuous" | "prismatic" => {
                walk.movable(j, o, ci == last_movable, origin)?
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
        if walk.after_flange && j.child == tip {
            walk.flange_to_tool = walk.flange_pose;
        }
    }
    let mut joints = walk.joints;
    let (home, gravity) = extension(doc, &mut joints, origin)?;
    Ok(ModelParts {
        name: if doc.name.is_empty() {
            "urdf".into()
        } else {
            doc.name.clone()
        },
        origin: origin.into(),
        joints,
        world_from_base: Isometry3::identity(),
        last_to_flange: walk.last_to_flange,
        tool: Tool {
            inertial: walk.tool_inertial,
            flange_to_tool: walk.flange_to_tool,
            flange_to_sensor: walk.flange_to_sensor.unwrap_or_else(Isometry3::identity),
        },
        gravity,
        home,
    })
}

/// Each link's parent joint and child joints, checked: every named link exists, no link has
/// two parents.
struct Tree<'a> {
    doc: &'a Doc,
    parent_joint: HashMap<&'a str, &'a UJoint>,
    children: HashMap<&'a str, Vec<&'a UJoint>>,
}

impl<'a> Tree<'a> {
    fn new(doc: &'a Doc, base: &str, tip: &str, origin: &str) -> Result<Self, RobotError> {
        for l in [base, tip] {
            if !doc.links.contains_key(l) {
                return Err(err(origin, format!("no link named `{l}`")));
            }
        }
        let mut parent_joint = HashMap::new();
        let mut children: HashMap<&str, Vec<&UJoint>> = HashMap::new();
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
            children.entry(j.parent.as_str()).or_default().push(j);
        }
        Ok(Tree {
            doc,
            parent_joint,
            children,
        })
    }

    /// The joints from `base` down to `tip`, in that order.
    fn chain(&self, base: &str, tip: &str, origin: &str) -> Result<Vec<&'a UJoint>, RobotError> {
        let mut chain = Vec::new();
        let mut l = tip;
        while l != base {
            let j = self
                .parent_joint
                .get(l)
                .ok_or_else(|| err(origin, format!("link `{tip}` is not below link `{base}`")))?;
            chain.push(*j);
            l = j.parent.as_str();
            if chain.len() > self.doc.joints.len() {
                return Err(err(origin, "the joint tree has a cycle"));
            }
        }
        chain.reverse();
        Ok(chain)
    }

    fn inertial(&self, name: &str) -> Inertial {
        self.doc
            .links
            .get(name)
            .and_then(|l| l.inertial)
            .unwrap_or_else(Inertial::zero)
    }

    /// The links rigidly attached (by fixed joints, off the chain) below `link`, with their
    /// poses relative to the frame `link` has pose `pose` in.
    fn rigid_branch(
        &self,
        link: &'a str,
        pose: Isometry3<f64>,
        on_chain: &HashSet<&str>,
        out: &mut Vec<(&'a str, Isometry3<f64>)>,
    ) {
        for j in self.children.get(link).into_iter().flatten() {
            if j.kind == "fixed" && !on_chain.contains(j.child.as_str()) {
                let p = pose * j.origin;
                out.push((j.child.as_str(), p));
                self.rigid_branch(j.child.as_str(), p, on_chain, out);
            }
        }
    }
}

/// The walk down the chain: the model's joints so far, the pose of the current link in the
/// current joint frame F_k (F_0 = the base link frame) and, past the flange, the tool.
struct Walk<'t, 'a> {
    tree: &'t Tree<'a>,
    on_chain: HashSet<&'a str>,
    joints: Vec<Joint>,
    t: Isometry3<f64>,
    after_flange: bool,
    /// Pose of the current link in the flange frame.
    flange_pose: Isometry3<f64>,
    tool_inertial: Inertial,
    flange_to_tool: Isometry3<f64>,
    flange_to_sensor: Option<Isometry3<f64>>,
    last_to_flange: Isometry3<f64>,
}

impl<'t, 'a> Walk<'t, 'a> {
    fn new(tree: &'t Tree<'a>, base: &'a str, chain: &[&'a UJoint]) -> Self {
        Walk {
            tree,
            on_chain: std::iter::once(base)
                .chain(chain.iter().map(|j| j.child.as_str()))
                .collect(),
            joints: Vec::new(),
            t: Isometry3::identity(),
            after_flange: false,
            flange_pose: Isometry3::identity(),
            tool_inertial: Inertial::zero(),
            flange_to_tool: Isometry3::identity(),
            flange_to_sensor: None,
            last_to_flange: Isometry3::identity(),
        }
    }

    fn branch(&self, link: &'a str, pose: Isometry3<f64>) -> Vec<(&'a str, Isometry3<f64>)> {
        let mut out = Vec::new();
        self.tree.rigid_branch(link, pose, &self.on_chain, &mut out);
        out
    }

    /// A link at `pose` in the flange frame joins the tool (the link named `sensor` also
    /// places the force sensor).
    fn add_to_tool(&mut self, name: &str, pose: &Isometry3<f64>) {
        self.tool_inertial = self
            .tool_inertial
            .combined(&self.tree.inertial(name).transformed(pose));
        if name == "sensor" {
            self.flange_to_sensor = Some(*pose);
        }
    }

    /// A fixed joint on the chain: its child link (and what hangs on it) joins the tool past
    /// the flange, else the last moving link.
    fn fixed(&mut self, j: &'a UJoint, o: Isometry3<f64>) {
        self.t = o;
        if self.after_flange {
            self.flange_pose *= j.origin;
            let pose = self.flange_pose;
            self.add_to_tool(&j.child, &pose);
            for (name, p) in self.branch(&j.child, pose) {
                self.add_to_tool(name, &p);
            }
        } else if !self.joints.is_empty() {
            let mut body = self.tree.inertial(&j.child).transformed(&self.t);
            for (name, p) in self.branch(&j.child, self.t) {
                body = body.combined(&self.tree.inertial(name).transformed(&p));
            }
            let last = self.joints.last_mut().expect("not empty");
            last.link = last.link.combined(&body);
        }
    }

    /// A movable joint: a model joint about / along the z axis of F_k = L_k·A_k.
    fn movable(
        &mut self,
        j: &'a UJoint,
        o: Isometry3<f64>,
        is_flange: bool,
        origin: &str,
    ) -> Result<(), RobotError> {
        let n = j.axis.norm();
        if n.is_nan() || n <= 1e-12 {
            return Err(err(origin, format!("joint `{}` has a zero axis", j.name)));
        }
        let a = align_z(&(j.axis / n));
        let ai = iso_from(&a, &Vector3::zeros());
        let fixed = o * ai;
        let (kind, q_min, q_max) = limits(j, origin)?;
        let qd_max = j.velocity.filter(|v| *v > 0.0).unwrap_or(f64::INFINITY);
        let tau_max = j.effort.filter(|v| *v > 0.0).unwrap_or(f64::INFINITY);
        // The child link frame in the new joint frame: Aᵀ.
        self.t = ai.inverse();
        let mut body = self.tree.inertial(&j.child).transformed(&self.t);
        for (name, p) in self.branch(&j.child, Isometry3::identity()) {
            if is_flange {
                self.add_to_tool(name, &p);
            } else {
                body = body.combined(&self.tree.inertial(name).transformed(&(self.t * p)));
            }
        }
        self.joints.push(Joint {
            name: j.name.clone(),
            kind,
            fixed_rot: fixed.rotation.to_rotation_matrix().into_inner(),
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
            self.after_flange = true;
            self.last_to_flange = self.t;
            self.flange_pose = Isometry3::identity();
        }
        Ok(())
    }
}

/// A movable joint's type and position limits (a continuous joint has none).
fn limits(j: &UJoint, origin: &str) -> Result<(JointType, f64, f64), RobotError> {
    let kind = if j.kind == "prismatic" {
        JointType::Prismatic
    } else {
        JointType::Revolute
    };
    if j.kind == "continuous" {
        return Ok((kind, f64::NEG_INFINITY, f64::INFINITY));
    }
    match (j.lower, j.upper) {
        (Some(lo), Some(hi)) if hi > lo => Ok((kind, lo, hi)),
        _ => Err(err(
            origin,
            format!(
                "joint `{}`: <limit lower upper> with upper > lower is required",
                j.name
            ),
        )),
    }
}

/// The railmill extension element: acceleration limits (set on `joints`), the home posture
/// and gravity, or their defaults.
fn extension(
    doc: &Doc,
    joints: &mut [Joint],
    origin: &str,
) -> Result<(Vec<f64>, Vector3<f64>), RobotError> {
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
        Some(h) if h.len() != n => {
            return Err(err(
                origin,
                format!("railmill home: expected {n} values, got {}", h.len()),
            ));
        }
        Some(h) => h.clone(),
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
    Ok((home, gravity))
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

pub(super) fn iso_from(r: &Matrix3<f64>, p: &Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(*p),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r)),
    )
}
