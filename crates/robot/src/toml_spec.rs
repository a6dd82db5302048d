//! The TOML robot description: serde types, unknown keys rejected, every value range-checked.
//!
//! Units: lengths in m, masses in kg, inertia in kg·m², angles in degrees (`*_deg` keys and the
//! joint values of revolute joints: `offset`, limits, `home`), prismatic joint values in m.

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use railmill_core::SpecError;
use railmill_core::spec::{Checker, Range};

use crate::error::RobotError;
use crate::model::{DhRow, Inertial, Joint, JointType, ModelParts, Tool, rpy_matrix};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    name: String,
    /// Gravity in the world frame, m/s².
    gravity: [f64; 3],
    /// Working posture, joint units (m / deg).
    home: Vec<f64>,
    base: BaseFile,
    #[serde(rename = "joint")]
    joints: Vec<JointFile>,
    tool: ToolFile,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BaseFile {
    /// Pose of DH frame 0 in the world.
    xyz: [f64; 3],
    rpy_deg: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JointFile {
    name: String,
    #[serde(rename = "type")]
    kind: JointType,
    /// Modified DH: a_{i-1} (m), α_{i-1} (deg), d_i (m), θ_i (deg).
    a: f64,
    alpha_deg: f64,
    d: f64,
    theta_deg: f64,
    /// Added to the joint value (deg for revolute, m for prismatic).
    #[serde(default)]
    offset: f64,
    q_min: f64,
    q_max: f64,
    qd_max: f64,
    qdd_max: f64,
    tau_max: f64,
    mass: f64,
    com: [f64; 3],
    /// About the centre of mass, joint-frame axes: [ixx, iyy, izz, ixy, ixz, iyz].
    inertia: [f64; 6],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ToolFile {
    mass: f64,
    /// Flange frame.
    com: [f64; 3],
    inertia: [f64; 6],
    tool_xyz: [f64; 3],
    tool_rpy_deg: [f64; 3],
    sensor_xyz: [f64; 3],
    sensor_rpy_deg: [f64; 3],
}

fn vec3(c: &Checker, key: &str, v: &[f64; 3], lim: f64) -> Result<Vector3<f64>, SpecError> {
    for (k, x) in v.iter().enumerate() {
        c.range(&format!("{key}[{k}]"), *x, -lim, lim)?;
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

fn inertia(c: &Checker, key: &str, v: &[f64; 6]) -> Result<Matrix3<f64>, SpecError> {
    for (k, x) in v.iter().enumerate() {
        c.range(&format!("{key}[{k}]"), *x, -1.0e4, 1.0e4)?;
    }
    let [ixx, iyy, izz, ixy, ixz, iyz] = *v;
    let m = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
    let e = m.symmetric_eigenvalues();
    let tol = 1e-9 * (ixx.abs() + iyy.abs() + izz.abs()).max(1e-12);
    let tri = ixx + iyy + tol >= izz && iyy + izz + tol >= ixx && izz + ixx + tol >= iyy;
    if e.min() < -tol || !tri {
        return Err(c.outside(
            key,
            format_args!("{v:?}"),
            "a physical inertia tensor [ixx, iyy, izz, ixy, ixz, iyz]: positive semi-definite, \
             each principal moment at most the sum of the other two",
        ));
    }
    Ok(m)
}

fn pose(
    c: &Checker,
    key: &str,
    xyz: &[f64; 3],
    rpy: &[f64; 3],
    lim: f64,
) -> Result<Isometry3<f64>, SpecError> {
    let p = vec3(c, &format!("{key}xyz"), xyz, lim)?;
    let r = vec3(c, &format!("{key}rpy_deg"), rpy, 360.0)?;
    let rm = rpy_matrix(r.x.to_radians(), r.y.to_radians(), r.z.to_radians());
    Ok(Isometry3::from_parts(
        Translation3::from(p),
        UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(rm)),
    ))
}

pub(crate) fn parse(text: &str, origin: &str) -> Result<ModelParts, RobotError> {
    let f: RobotFile = toml::from_str(text).map_err(|e| RobotError::Parse {
        origin: origin.into(),
        message: e.to_string(),
    })?;
    let c = Checker::new(origin);
    if f.name.trim().is_empty() {
        return Err(c.outside("name", "\"\"", "a non-empty name").into());
    }
    let gravity = vec3(&c, "gravity", &f.gravity, 100.0)?;
    let world_from_base = pose(&c, "base.", &f.base.xyz, &f.base.rpy_deg, 1.0e4)?;
    if f.joints.is_empty() {
        return Err(c
            .outside("joint", "none", "at least one [[joint]] table")
            .into());
    }
    let mut joints = Vec::with_capacity(f.joints.len());
    let mut home = Vec::with_capacity(f.home.len());
    if f.home.len() != f.joints.len() {
        return Err(c
            .outside(
                "home",
                format_args!("{} values", f.home.len()),
                format_args!("one value per joint ({})", f.joints.len()),
            )
            .into());
    }
    for (i, j) in f.joints.iter().enumerate() {
        let k = |s: &str| format!("joint[{i}].{s}");
        let a = c.range(&k("a"), j.a, -100.0, 100.0)?;
        let alpha = c
            .range(&k("alpha_deg"), j.alpha_deg, -360.0, 360.0)?
            .to_radians();
        let d = c.range(&k("d"), j.d, -100.0, 100.0)?;
        let theta = c
            .range(&k("theta_deg"), j.theta_deg, -360.0, 360.0)?
            .to_radians();
        let rev = j.kind == JointType::Revolute;
        // Joint values: deg for revolute joints, m for prismatic joints.
        let (scale, qlim, qdlim, qddlim, taulim) = if rev {
            (1f64.to_radians(), 3600.0, 3600.0, 1.0e5, 1.0e5)
        } else {
            (1.0, 1000.0, 100.0, 1000.0, 1.0e6)
        };
        let offset = c.range(&k("offset"), j.offset, -qlim, qlim)? * scale;
        let q_min = c.range(&k("q_min"), j.q_min, -qlim, qlim)?;
        let q_max = c.range(&k("q_max"), j.q_max, -qlim, qlim)?;
        if q_max <= q_min {
            return Err(c
                .outside(
                    &k("q_max"),
                    q_max,
                    format_args!("greater than q_min = {q_min}"),
                )
                .into());
        }
        let qd_max = c.check(&k("qd_max"), j.qd_max, Range::AboveTo(0.0, qdlim))?;
        let qdd_max = c.check(&k("qdd_max"), j.qdd_max, Range::AboveTo(0.0, qddlim))?;
        let tau_max = c.check(&k("tau_max"), j.tau_max, Range::AboveTo(0.0, taulim))?;
        let mass = c.range(&k("mass"), j.mass, 0.0, 1.0e4)?;
        let com = vec3(&c, &k("com"), &j.com, 100.0)?;
        let inertia = inertia(&c, &k("inertia"), &j.inertia)?;
        let hv = c.range(&format!("home[{i}]"), f.home[i], q_min, q_max)?;
        home.push(hv * scale);
        let (sa, ca) = sin_cos_deg(j.alpha_deg);
        let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, ca, -sa, 0.0, sa, ca);
        let (fixed_rot, fixed_pos, joint_offset) = if rev {
            (rx, Vector3::new(a, -sa * d, ca * d), theta + offset)
        } else {
            let (st, ct) = sin_cos_deg(j.theta_deg);
            let rz = Matrix3::new(ct, -st, 0.0, st, ct, 0.0, 0.0, 0.0, 1.0);
            (rx * rz, Vector3::new(a, 0.0, 0.0), d + offset)
        };
        joints.push(Joint {
            name: j.name.clone(),
            kind: j.kind,
            fixed_rot,
            fixed_pos,
            offset: joint_offset,
            dh: Some(DhRow { a, alpha, d, theta }),
            link: Inertial { mass, com, inertia },
            q_min: q_min * scale,
            q_max: q_max * scale,
            qd_max: qd_max * scale,
            qdd_max: qdd_max * scale,
            tau_max,
        });
    }
    let t = &f.tool;
    let tool = Tool {
        inertial: Inertial {
            mass: c.range("tool.mass", t.mass, 0.0, 1.0e3)?,
            com: vec3(&c, "tool.com", &t.com, 10.0)?,
            inertia: inertia(&c, "tool.inertia", &t.inertia)?,
        },
        flange_to_tool: pose(&c, "tool.tool_", &t.tool_xyz, &t.tool_rpy_deg, 10.0)?,
        flange_to_sensor: pose(&c, "tool.sensor_", &t.sensor_xyz, &t.sensor_rpy_deg, 10.0)?,
    };
    Ok(ModelParts {
        name: f.name,
        origin: origin.into(),
        joints,
        world_from_base,
        last_to_flange: Isometry3::identity(),
        tool,
        gravity,
        home,
    })
}

/// `(sin, cos)` of an angle given in degrees, exact for multiples of 90° (the file states the
/// angle in degrees, so −90 means exactly a quarter turn: cos is 0, not the 6e-17 of
/// `cos(−π/2)` in floating point).
fn sin_cos_deg(deg: f64) -> (f64, f64) {
    if deg.rem_euclid(90.0) == 0.0 {
        match (deg / 90.0).rem_euclid(4.0) as i64 {
            0 => (0.0, 1.0),
            1 => (1.0, 0.0),
            2 => (0.0, -1.0),
            _ => (-1.0, 0.0),
        }
    } else {
        deg.to_radians().sin_cos()
    }
}

#[cfg(test)]
mod tests {
    use super::sin_cos_deg;

    #[test]
    fn sin_cos_deg_is_exact_on_quarter_turns_and_matches_std_elsewhere() {
        for (deg, s, c) in [
            (0.0, 0.0, 1.0),
            (90.0, 1.0, 0.0),
            (-90.0, -1.0, 0.0),
            (180.0, 0.0, -1.0),
            (-180.0, 0.0, -1.0),
            (270.0, -1.0, 0.0),
            (360.0, 0.0, 1.0),
        ] {
            assert_eq!(sin_cos_deg(deg), (s, c), "{deg}");
        }
        for deg in [1.0, -37.5, 45.0, 123.456, -359.0] {
            let (s, c) = sin_cos_deg(deg);
            let (s0, c0) = f64::to_radians(deg).sin_cos();
            assert_eq!((s, c), (s0, c0), "{deg}");
        }
    }
}
