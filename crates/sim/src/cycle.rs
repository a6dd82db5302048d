//! The control cycle the simulator runs: conditioning → controller → path advance → redundancy
//! resolution → RNEA feed-forward, built from railmill-control's public pieces
//! (`Conditioner`, `Controller`) and railmill-robot's (`RedundancyResolver`, `rnea`).
//!
//! This is a stand-in with the contract's shape (`step(t, dt, sample, state) -> &CycleOutput`)
//! until `railmill_control::ControlCycle` is on main; the run loop only calls `step`, so the
//! swap is one line. Allocation-free per step.

use nalgebra::{Rotation3, Vector3, Vector6};
use railmill_control::conditioning::{Conditioner, ContactFrame, ToolLoad};
use railmill_control::hw::{JointCommand, JointState, WrenchSample};
use railmill_control::path::TaskPath;
use railmill_control::{
    ContactWrench, ControlParams, Controller, ControllerInput, ControllerKind, ControllerOutput,
    ForceController, PathState, ToolState,
};
use railmill_robot::{
    JointVec, RedundancyParams, RedundancyResolver, Robot7, RobotWorkspace, forward_kinematics,
    rnea, tool_jacobian,
};

/// What one cycle produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleOutput {
    pub command: JointCommand<7>,
    pub controller: ControllerOutput,
    /// Path arc length after this cycle's advance, m.
    pub s: f64,
    /// Conditioned contact-frame wrench the controller saw.
    pub wrench: ContactWrench,
    pub in_contact: bool,
    pub done: bool,
}

/// The cycle.
pub struct SimCycle<P: TaskPath> {
    model: Robot7,
    ws: RobotWorkspace<7>,
    resolver: RedundancyResolver<7>,
    controller: Controller,
    cond: Conditioner,
    path: P,
    params: ControlParams,
    s: f64,
    raw: Option<Vector6<f64>>,
    q_d: JointVec<7>,
    qd_d: JointVec<7>,
    r_hold: nalgebra::Matrix3<f64>,
    r_flange_sensor: Rotation3<f64>,
    r_flange_tool: Rotation3<f64>,
    out: CycleOutput,
}

impl<P: TaskPath> SimCycle<P> {
    /// A cycle that starts at the path's start with the robot at `q0` (whose tool orientation
    /// it then holds).
    pub fn new(
        model: Robot7,
        params: ControlParams,
        kind: ControllerKind,
        path: P,
        q0: JointVec<7>,
    ) -> Result<Self, String> {
        let mut ws = RobotWorkspace::new(&model);
        let resolver = RedundancyResolver::new(&model, RedundancyParams::default())
            .map_err(|e| e.to_string())?;
        let pose = forward_kinematics(&model, &mut ws, &q0);
        let f2s = model.flange_to_sensor();
        let f2t = model.flange_to_tool();
        let com_flange = model.tool_com_flange();
        let com_sensor = f2s.inverse_transform_point(&com_flange.into()).coords;
        let load = ToolLoad {
            mass: model.tool_mass(),
            com_sensor,
            gravity: model.gravity(),
        };
        let cond = Conditioner::new(&params.conditioning, load, params.loop_.dt_s);
        let controller = Controller::new(kind, &params);
        Ok(Self {
            ws,
            resolver,
            controller,
            cond,
            path,
            s: 0.0,
            raw: None,
            q_d: q0,
            qd_d: JointVec::zeros(),
            r_hold: *pose.rotation.to_rotation_matrix().matrix(),
            r_flange_sensor: f2s.rotation.to_rotation_matrix(),
            r_flange_tool: f2t.rotation.to_rotation_matrix(),
            out: CycleOutput {
                command: JointCommand::hold(q0),
                controller: ControllerOutput::default(),
                s: 0.0,
                wrench: ContactWrench::default(),
                in_contact: false,
                done: false,
            },
            params,
            model,
        })
    }

    /// One control cycle.
    pub fn step(
        &mut self,
        t: f64,
        dt: f64,
        sample: Option<&WrenchSample>,
        state: &JointState<7>,
    ) -> &CycleOutput {
        if let Some(w) = sample {
            self.raw = Some(Vector6::new(
                w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z,
            ));
        }
        // measured tool state
        let jac = tool_jacobian(&self.model, &mut self.ws, &state.q);
        let p_tool = *self.ws.tool_position();
        let r_tool = Rotation3::from_matrix_unchecked(*self.ws.tool_rotation());
        let r_ws = r_tool * self.r_flange_tool.inverse() * self.r_flange_sensor;
        let tw = jac * state.qd;
        let v_tool = Vector3::new(tw[0], tw[1], tw[2]);
        let ps = self.path.sample(self.s);
        let frame = ContactFrame {
            t: ps.t,
            n: ps.n,
            b: ps.b,
        };
        let (wrench, in_contact) = match &self.raw {
            Some(raw) => {
                let c = self.cond.process(raw, &r_ws, &frame, sample.is_some(), dt);
                (c.wrench, c.in_contact)
            }
            None => (ContactWrench::default(), false),
        };
        let input = ControllerInput {
            t,
            wrench,
            in_contact,
            path: PathState {
                s: self.s,
                feed_nominal: self.params.tangential.feed_nominal_mm_s * 1e-3,
                f_t_ref: ps.f_t_ref,
                f_n_ref: ps.f_n_ref,
            },
            tool: ToolState {
                x_n: (p_tool - ps.p).dot(&ps.n),
                v_n: v_tool.dot(&ps.n),
                v_t: v_tool.dot(&ps.t),
            },
        };
        let co = self.controller.update(&input, dt);
        // path advance
        let len = self.path.length();
        self.s = (self.s + co.feed_speed.max(0.0) * dt).min(len);
        let ps = self.path.sample(self.s);
        // desired tool motion: the edge point plus x_c along n, orientation held
        let p_d = ps.p + ps.n * co.x_c;
        let v_d = ps.t * co.feed_speed + ps.n * co.x_c_rate;
        let a_d = ps.n * co.x_c_acc;
        // reference trajectory: acceleration-level resolution (Eq. 4) with a task-space PD on
        // the reference's own pose error, integrated semi-implicitly
        let m = &self.params.motion;
        let jd = tool_jacobian(&self.model, &mut self.ws, &self.q_d);
        let twd = jd * self.qd_d;
        let e_p = p_d - self.ws.tool_position();
        // orientation error of the reference: ½ Σ r_i × r_hold,i (columns), the small-angle
        // rotation vector that takes the reference's tool axes onto the held ones
        let r_d = self.ws.tool_rotation();
        let e_r = (r_d.column(0).cross(&self.r_hold.column(0))
            + r_d.column(1).cross(&self.r_hold.column(1))
            + r_d.column(2).cross(&self.r_hold.column(2)))
            * 0.5;
        let lin = a_d
            + e_p * m.kp_pos_per_s2
            + (v_d - Vector3::new(twd[0], twd[1], twd[2])) * m.kd_pos_per_s;
        let ang = e_r * m.kp_rot_per_s2 - Vector3::new(twd[3], twd[4], twd[5]) * m.kd_rot_per_s;
        let acc = Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z);
        let qdd =
            self.resolver
                .acceleration(&self.model, &mut self.ws, &self.q_d, &self.qd_d, &acc);
        self.qd_d += qdd * dt;
        self.q_d += self.qd_d * dt;
        let tau_ff = rnea(&self.model, &mut self.ws, &self.q_d, &self.qd_d, &qdd, None);
        self.out = CycleOutput {
            command: JointCommand {
                q: self.q_d,
                qd: self.qd_d,
                qdd,
                tau_ff,
            },
            controller: co,
            s: self.s,
            wrench,
            in_contact,
            done: self.s >= len,
        };
        &self.out
    }
}
