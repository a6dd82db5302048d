//! The immutable robot model: a serial chain of revolute and prismatic joints, each moving
//! about / along the z axis of its own frame, with per-link mass properties, a tool and gravity.
//!
//! Every joint `i` is stored as a constant transform from the previous joint frame (`fixed_rot`,
//! `fixed_pos`) followed by the joint motion: a rotation `Rz(q + offset)` (revolute) or a
//! translation `Tz(q + offset)` (prismatic). Modified (Craig) DH rows map onto this exactly:
//! `Rx(α) Tx(a) Rz(θ) Tz(d)` = fixed `(Rx(α), [a, −sin α·d, cos α·d])` then `Rz(θ)` for a
//! revolute joint, fixed `(Rx(α) Rz(θ), [a, 0, 0])` then `Tz(d)` for a prismatic one. URDF
//! joints are converted into the same form (see the `urdf` module), so both sources run the same code.

use nalgebra::{Isometry3, Matrix3, SVector, Translation3, UnitQuaternion, Vector3};

use railmill_core::spec::{Loaded, Presets};

use crate::error::RobotError;

/// A vector with one entry per joint.
pub type JointVec<const N: usize> = SVector<f64, N>;

/// Joint type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointType {
    /// Rotation about the joint frame's z axis (rad).
    Revolute,
    /// Translation along the joint frame's z axis (m).
    Prismatic,
}

/// A modified (Craig) DH row, SI units: `a_{i-1}` (m), `α_{i-1}` (rad), `d_i` (m), `θ_i` (rad).
/// For a revolute joint `theta` is the constant part of θ (the variable is `q + offset`); for a
/// prismatic joint `d` is the constant part of d.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DhRow {
    pub a: f64,
    pub alpha: f64,
    pub d: f64,
    pub theta: f64,
}

/// Mass properties of a rigid body: mass (kg), centre of mass (m) and inertia tensor about the
/// centre of mass (kg·m²), both in the body's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertial {
    pub mass: f64,
    pub com: Vector3<f64>,
    pub inertia: Matrix3<f64>,
}

impl Inertial {
    /// A body with no mass.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }

    /// The same body seen from another frame: `x` is the pose of this body's frame in the
    /// other frame.
    pub fn transformed(&self, x: &Isometry3<f64>) -> Self {
        let r = x.rotation.to_rotation_matrix().into_inner();
        Self {
            mass: self.mass,
            com: x.transform_point(&self.com.into()).coords,
            inertia: r * self.inertia * r.transpose(),
        }
    }

    /// Two bodies rigidly joined (same frame).
    pub fn combined(&self, other: &Inertial) -> Self {
        let m = self.mass + other.mass;
        if m <= 0.0 {
            return Self::zero();
        }
        let c = (self.com * self.mass + other.com * other.mass) / m;
        let shift = |b: &Inertial| {
            let d = b.com - c;
            b.inertia + (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * b.mass
        };
        Self {
            mass: m,
            com: c,
            inertia: shift(self) + shift(other),
        }
    }

    /// First moment of mass `m·c`.
    pub fn first_moment(&self) -> Vector3<f64> {
        self.com * self.mass
    }

    /// Rotational inertia about the frame origin.
    pub fn inertia_about_origin(&self) -> Matrix3<f64> {
        let c = self.com;
        self.inertia + (Matrix3::identity() * c.dot(&c) - c * c.transpose()) * self.mass
    }
}

/// One joint with the link it moves.
#[derive(Clone, Debug)]
pub struct Joint {
    pub name: String,
    pub kind: JointType,
    /// Constant rotation from the previous joint frame (before the joint motion).
    pub fixed_rot: Matrix3<f64>,
    /// Constant translation from the previous joint frame (before the joint motion).
    pub fixed_pos: Vector3<f64>,
    /// Added to the joint coordinate: θ = q + offset, or d = q + offset.
    pub offset: f64,
    /// The DH row this joint was built from, if it was.
    pub dh: Option<DhRow>,
    /// The link's own mass properties in the joint frame (without the tool).
    pub link: Inertial,
    pub q_min: f64,
    pub q_max: f64,
    pub qd_max: f64,
    pub qdd_max: f64,
    pub tau_max: f64,
}

/// The tool: spindle + cutter + force sensor, rigidly mounted on the flange.
#[derive(Clone, Copy, Debug)]
pub struct Tool {
    /// Mass properties in the flange frame.
    pub inertial: Inertial,
    /// Tool point (cutter) frame in the flange frame.
    pub flange_to_tool: Isometry3<f64>,
    /// Force-sensor frame in the flange frame.
    pub flange_to_sensor: Isometry3<f64>,
}

/// Everything needed to build a model; both loaders produce one.
#[derive(Clone, Debug)]
pub struct ModelParts {
    pub name: String,
    pub origin: String,
    pub joints: Vec<Joint>,
    /// Pose of joint frame 0 (the base, before joint 1) in the world.
    pub world_from_base: Isometry3<f64>,
    /// Pose of the flange frame in the last joint frame (identity for DH models).
    pub last_to_flange: Isometry3<f64>,
    pub tool: Tool,
    pub gravity: Vector3<f64>,
    pub home: Vec<f64>,
}

/// The immutable robot model. Build it with [`RobotModel::preset`], [`RobotModel::load`],
/// [`RobotModel::from_toml_str`] or [`RobotModel::from_urdf_str`].
#[derive(Clone, Debug)]
pub struct RobotModel<const N: usize> {
    pub(crate) name: String,
    pub(crate) joints: Vec<Joint>,
    pub(crate) prismatic: [bool; N],
    pub(crate) fixed_rot: [Matrix3<f64>; N],
    pub(crate) fixed_pos: [Vector3<f64>; N],
    pub(crate) offset: [f64; N],
    /// The joint's fixed transform in the structured form the hot loops specialise on
    /// (`Dh` when the fixed rotation is a pure Rx(α): every DH joint, with θ = 0 for prismatic
    /// ones; the kinematics then skip the general 3×3 products).
    pub(crate) frame: [JointFrame; N],
    /// Link mass properties used by the dynamics (the tool is added to the last link).
    pub(crate) mass: [f64; N],
    pub(crate) first_moment: [Vector3<f64>; N],
    pub(crate) inertia_o: [Matrix3<f64>; N],
    pub(crate) world_from_base: Isometry3<f64>,
    pub(crate) base_rot: Matrix3<f64>,
    pub(crate) base_pos: Vector3<f64>,
    pub(crate) last_to_flange: Isometry3<f64>,
    /// Tool point in the last joint frame.
    pub(crate) last_to_tool_rot: Matrix3<f64>,
    pub(crate) last_to_tool_pos: Vector3<f64>,
    pub(crate) tool: Tool,
    pub(crate) gravity: Vector3<f64>,
    pub(crate) q_min: JointVec<N>,
    pub(crate) q_max: JointVec<N>,
    pub(crate) qd_max: JointVec<N>,
    pub(crate) qdd_max: JointVec<N>,
    pub(crate) tau_max: JointVec<N>,
    pub(crate) home: JointVec<N>,
}

/// The DH twist Rx(α) of a joint's fixed rotation. Quarter turns (α = 0, ±90°, the common
/// case) are column swaps and sign flips in the hot loops, no multiplications.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Twist {
    /// α = 0: identity.
    Zero,
    /// α = +90°: (cos, sin) = (0, 1).
    Pos90,
    /// α = −90°: (cos, sin) = (0, −1).
    Neg90,
    /// Any other α.
    Gen { ca: f64, sa: f64 },
}

/// A joint's constant transform, as the hot loops see it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum JointFrame {
    /// Modified DH: fixed rotation Rx(α) and fixed translation `a·x̂ + d·(Rx(α) ẑ)` (for a
    /// prismatic joint d is 0 and the joint moves along Rx(α) ẑ), so the frame origin moves by
    /// `a` along the previous x axis and by `d` (+ q for a prismatic joint) along the new z axis.
    Dh { twist: Twist, a: f64, d: f64 },
    /// Anything else (URDF joints with general axes): full matrices.
    General,
}

impl JointFrame {
    /// The structured form of a fixed transform whose rotation is Rx(α) with
    /// (cos α, sin α) = (ca, sa), if its translation has the DH form exactly; else `General`.
    pub(crate) fn classify(ca: f64, sa: f64, pos: &Vector3<f64>, prismatic: bool) -> Self {
        let twist = if ca == 1.0 && sa == 0.0 {
            Twist::Zero
        } else if ca == 0.0 && sa == 1.0 {
            Twist::Pos90
        } else if ca == 0.0 && sa == -1.0 {
            Twist::Neg90
        } else {
            Twist::Gen { ca, sa }
        };
        let a = pos.x;
        let d = -sa * pos.y + ca * pos.z;
        let exact = if prismatic {
            pos.y == 0.0 && pos.z == 0.0
        } else {
            pos.y == -sa * d && pos.z == ca * d
        };
        if exact {
            JointFrame::Dh { twist, a, d }
        } else {
            JointFrame::General
        }
    }
}

/// The robot of the paper.
pub type Robot7 = RobotModel<7>;

/// Built-in presets: the robot TOML files under `presets/robot/`.
pub const PRESETS: Presets = Presets {
    kind: "robot",
    ext: "toml",
    list: &[(
        "paper-7dof",
        include_str!("../../../presets/robot/paper-7dof.toml"),
    )],
};

/// The paper robot as URDF (same robot as the `paper-7dof` TOML preset).
pub const PAPER_URDF: &str = include_str!("../../../presets/robot/paper-7dof.urdf");

fn rot(x: &Isometry3<f64>) -> Matrix3<f64> {
    x.rotation.to_rotation_matrix().into_inner()
}

impl<const N: usize> RobotModel<N> {
    /// A built-in preset by name (`paper-7dof`).
    pub fn preset(name: &str) -> Result<Self, RobotError> {
        match PRESETS.get(name) {
            Some(text) => Self::from_toml_str(text, &format!("preset {name}")),
            None => Err(RobotError::UnknownPreset {
                name: name.to_string(),
                known: PRESETS.names().join(", "),
            }),
        }
    }

    /// A preset name, or a path to a robot file (railmill-core's one rule,
    /// [`Presets::load`]): a `.urdf` or `.xml` file is read as URDF, the chain from its root
    /// link to the link `tool` (or, if there is none, its single leaf link); any other file as
    /// the TOML description.
    pub fn load(name_or_path: &str) -> Result<Self, RobotError> {
        let text = match PRESETS.load(name_or_path) {
            Ok(Loaded::Preset(n, _)) => return Self::preset(n),
            Ok(Loaded::File(text)) => text,
            Err(e) if e.is_unknown_name() => {
                return Err(RobotError::UnknownPreset {
                    name: e.name,
                    known: e.presets,
                });
            }
            Err(e) => {
                return Err(RobotError::Io {
                    origin: e.name,
                    source: e.source,
                });
            }
        };
        let ext = std::path::Path::new(name_or_path)
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("urdf") | Some("xml") => crate::urdf::from_urdf_auto(&text, name_or_path),
            _ => Self::from_toml_str(&text, name_or_path),
        }
    }

    /// Parse a TOML robot description (see `presets/robot/paper-7dof.toml` for the format).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, RobotError> {
        let parts = crate::toml_spec::parse(text, origin)?;
        Self::from_parts(parts)
    }

    /// Parse a URDF: the serial chain from link `base` to link `tip`. `base` is the world frame;
    /// the last movable joint's child link is the flange; `tip` is the tool point; the links
    /// after the flange are the tool (their mass is the tool mass); a link named `sensor` on the
    /// chain after the flange, if any, is the force-sensor frame.
    pub fn from_urdf_str(
        text: &str,
        base: &str,
        tip: &str,
        origin: &str,
    ) -> Result<Self, RobotError> {
        let parts = crate::urdf::parse(text, base, tip, origin)?;
        Self::from_parts(parts)
    }

    /// Build the model from its parts (checks the joint count and the mass matrix).
    pub fn from_parts(p: ModelParts) -> Result<Self, RobotError> {
        if p.joints.len() != N {
            return Err(RobotError::JointCount {
                origin: p.origin,
                expected: N,
                found: p.joints.len(),
            });
        }
        if p.home.len() != N {
            return Err(RobotError::Spec(railmill_core::SpecError {
                origin: p.origin,
                key: "home".into(),
                value: format!("{} values", p.home.len()),
                range: format!("exactly {N} values"),
            }));
        }
        let last_to_tool = p.last_to_flange * p.tool.flange_to_tool;
        let mut m = Self {
            name: p.name.clone(),
            joints: p.joints.clone(),
            prismatic: [false; N],
            fixed_rot: [Matrix3::identity(); N],
            fixed_pos: [Vector3::zeros(); N],
            offset: [0.0; N],
            frame: [JointFrame::General; N],
            mass: [0.0; N],
            first_moment: [Vector3::zeros(); N],
            inertia_o: [Matrix3::zeros(); N],
            world_from_base: p.world_from_base,
            base_rot: rot(&p.world_from_base),
            base_pos: p.world_from_base.translation.vector,
            last_to_flange: p.last_to_flange,
            last_to_tool_rot: rot(&last_to_tool),
            last_to_tool_pos: last_to_tool.translation.vector,
            tool: p.tool,
            gravity: p.gravity,
            q_min: JointVec::zeros(),
            q_max: JointVec::zeros(),
            qd_max: JointVec::zeros(),
            qdd_max: JointVec::zeros(),
            tau_max: JointVec::zeros(),
            home: JointVec::from_column_slice(&p.home),
        };
        for (i, j) in p.joints.iter().enumerate() {
            m.prismatic[i] = j.kind == JointType::Prismatic;
            m.fixed_rot[i] = j.fixed_rot;
            m.fixed_pos[i] = j.fixed_pos;
            m.offset[i] = j.offset;
            let f = &j.fixed_rot;
            let is_rx = f[(0, 0)] == 1.0
                && f[(0, 1)] == 0.0
                && f[(0, 2)] == 0.0
                && f[(1, 0)] == 0.0
                && f[(2, 0)] == 0.0
                && f[(1, 1)] == f[(2, 2)]
                && f[(1, 2)] == -f[(2, 1)];
            if is_rx {
                m.frame[i] =
                    JointFrame::classify(f[(1, 1)], f[(2, 1)], &j.fixed_pos, m.prismatic[i]);
            }
            let mut body = j.link;
            if i == N - 1 {
                body = body.combined(&p.tool.inertial.transformed(&p.last_to_flange));
            }
            m.mass[i] = body.mass;
            m.first_moment[i] = body.first_moment();
            m.inertia_o[i] = body.inertia_about_origin();
            m.q_min[i] = j.q_min;
            m.q_max[i] = j.q_max;
            m.qd_max[i] = j.qd_max;
            m.qdd_max[i] = j.qdd_max;
            m.tau_max[i] = j.tau_max;
        }
        for i in 0..N {
            if !(m.q_min[i] <= m.home[i] && m.home[i] <= m.q_max[i]) {
                return Err(RobotError::Spec(railmill_core::SpecError {
                    origin: p.origin,
                    key: format!("home[{i}]"),
                    value: format!("{}", m.home[i]),
                    range: format!(
                        "within the limits of joint `{}`: {}..={}",
                        m.joints[i].name, m.q_min[i], m.q_max[i]
                    ),
                }));
            }
        }
        // The mass matrix must be positive definite (every joint must move some mass/inertia).
        let mut ws = crate::RobotWorkspace::new(&m);
        let mm = crate::crba(&m, &mut ws, &m.home);
        if mm.cholesky().is_none() {
            return Err(RobotError::Spec(railmill_core::SpecError {
                origin: p.origin,
                key: "mass / inertia".into(),
                value: "mass matrix at home".into(),
                range: "positive definite (every joint must move some mass or inertia)".into(),
            }));
        }
        Ok(m)
    }

    /// Model name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// The joints (names, types, DH rows, limits, link inertial data).
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }
    /// Gravity vector in the world frame (m/s²).
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }
    pub fn q_min(&self) -> &JointVec<N> {
        &self.q_min
    }
    pub fn q_max(&self) -> &JointVec<N> {
        &self.q_max
    }
    pub fn qd_max(&self) -> &JointVec<N> {
        &self.qd_max
    }
    pub fn qdd_max(&self) -> &JointVec<N> {
        &self.qdd_max
    }
    pub fn tau_max(&self) -> &JointVec<N> {
        &self.tau_max
    }
    /// The working posture (for `paper-7dof` the tool points down
    /// over the rail edge in front of the robot).
    pub fn home(&self) -> JointVec<N> {
        self.home
    }
    /// True for a prismatic joint.
    pub fn is_prismatic(&self, i: usize) -> bool {
        self.prismatic[i]
    }
    /// Tool mass (spindle + cutter + sensor), kg.
    pub fn tool_mass(&self) -> f64 {
        self.tool.inertial.mass
    }
    /// Tool centre of mass in the flange frame.
    pub fn tool_com_flange(&self) -> Vector3<f64> {
        self.tool.inertial.com
    }
    /// Tool inertia about its centre of mass, flange axes.
    pub fn tool_inertia_flange(&self) -> Matrix3<f64> {
        self.tool.inertial.inertia
    }
    /// Tool point frame in the flange frame.
    pub fn flange_to_tool(&self) -> Isometry3<f64> {
        self.tool.flange_to_tool
    }
    /// Sensor frame pose in the flange frame.
    pub fn flange_to_sensor(&self) -> Isometry3<f64> {
        self.tool.flange_to_sensor
    }
    /// Pose of joint frame 0 (the base before the first joint) in the world.
    pub fn world_from_base(&self) -> Isometry3<f64> {
        self.world_from_base
    }
    /// Pose of the flange in the last joint frame (identity for DH models).
    pub fn last_to_flange(&self) -> Isometry3<f64> {
        self.last_to_flange
    }
    /// True if `q` is finite and inside the position limits.
    pub fn within_limits(&self, q: &JointVec<N>) -> bool {
        (0..N).all(|i| q[i].is_finite() && q[i] >= self.q_min[i] && q[i] <= self.q_max[i])
    }
}

/// An isometry from a translation and a rotation matrix (which must be orthonormal).
pub(crate) fn iso(r: &Matrix3<f64>, p: &Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(*p),
        UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(*r)),
    )
}

/// Rotation from roll-pitch-yaw (URDF convention: `Rz(yaw) Ry(pitch) Rx(roll)`).
pub fn rpy_matrix(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    nalgebra::Rotation3::from_euler_angles(roll, pitch, yaw).into_inner()
}

#[cfg(test)]
mod frame_kind_tests {
    use super::*;

    /// The TOML preset runs the quarter-turn DH paths and the URDF of the same robot the
    /// general ones, so the tests that compare the two (and both with Pinocchio) cover both.
    #[test]
    fn toml_preset_is_quarter_turn_dh_and_its_urdf_is_not() {
        let t = Robot7::preset("paper-7dof").unwrap();
        for f in &t.frame {
            assert!(
                matches!(
                    f,
                    JointFrame::Dh {
                        twist: Twist::Zero | Twist::Pos90 | Twist::Neg90,
                        ..
                    }
                ),
                "{f:?}"
            );
        }
        let u: Robot7 = crate::urdf::from_urdf_auto(PAPER_URDF, "paper urdf").unwrap();
        // rpy = −π/2 in the URDF gives cos α ≈ 2e-16, not 0: general twists, and general frames
        // where the translation is not exactly of DH form.
        assert!(
            u.frame.iter().any(|f| matches!(f, JointFrame::General)),
            "{:?}",
            u.frame
        );
        assert!(
            u.frame.iter().any(|f| matches!(
                f,
                JointFrame::Dh {
                    twist: Twist::Gen { .. },
                    ..
                }
            )),
            "{:?}",
            u.frame
        );
    }
}
