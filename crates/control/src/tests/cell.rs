//! A kinematic test cell for the ControlCycle: the paper robot, a straight edge along world x
//! starting at the tool point of the home posture, a perfectly tracking joint servo and a
//! spring contact along n. (A check of the cycle's plumbing, not a process model.)

use crate::bench::StraightEdge;
use crate::hw::{JointState, WrenchSample};
use nalgebra::Vector3;
use railmill_robot::{Robot7, RobotWorkspace, forward_kinematics};

pub fn robot() -> Robot7 {
    Robot7::preset("paper-7dof").unwrap()
}

/// The benchmark fixture's straight edge from the home tool point, 50 mm long.
pub fn line(m: &Robot7) -> StraightEdge {
    let mut ws = RobotWorkspace::new(m);
    let tool = forward_kinematics(m, &mut ws, &m.home());
    StraightEdge {
        p0: tool.translation.vector,
        length: 0.05,
    }
}

/// The sensor reading for a contact force `f_world` on the tool at posture q (tool weight
/// included, in the sensor frame).
pub fn sensor_reading(
    m: &Robot7,
    ws: &mut RobotWorkspace<7>,
    q: &nalgebra::SVector<f64, 7>,
    f_world: Vector3<f64>,
    seq: u64,
    t: f64,
) -> WrenchSample {
    let tool = forward_kinematics(m, ws, q);
    let flange = tool * m.flange_to_tool().inverse();
    let sensor = flange * m.flange_to_sensor();
    let w = m.gravity() * m.tool_mass();
    let f_s = sensor.rotation.inverse() * (f_world + w);
    let com_s = m
        .flange_to_sensor()
        .inverse_transform_point(&m.tool_com_flange().into())
        .coords;
    let t_s = com_s.cross(&(sensor.rotation.inverse() * w));
    WrenchSample {
        force: f_s,
        torque: t_s,
        seq,
        t,
    }
}

pub fn state(q: nalgebra::SVector<f64, 7>, qd: nalgebra::SVector<f64, 7>, t: f64) -> JointState<7> {
    JointState { q, qd, t }
}

/// A cycle's input from the old four arguments.
pub fn input(
    t: f64,
    dt: f64,
    sample: Option<&crate::hw::WrenchSample>,
    state: &JointState<7>,
) -> crate::CycleInput<7> {
    crate::CycleInput {
        t,
        dt,
        sample: sample.copied(),
        state: *state,
    }
}
