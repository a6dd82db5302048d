//! The simulated world's plant: the robot as a real cell presents it to a force
//! controller, the milling contact, and the force sensor.
//!
//! * **Position interface** ([`crate::interface`]): the controller writes joint position
//!   set-points; the interface samples them on its cycle, delays them by whole cycles, filters
//!   and interpolates them into the servo reference.
//! * **Joint servos** turn that reference into torques with the robot controller's own
//!   model-based feed-forward: τ = τ_ff + K_p (q_ref − q) + K_d (q̇_ref − q̇) + K_i ∫(q_ref − q),
//!   τ_ff = RNEA(q_ref, q̇_ref, q̈_ref) with gravity: the *commanded* motion, never the measured
//!   contact force (no position interface receives it). K_p = M_ii ω², K_d = 2ζ M_ii ω from the
//!   diagonal of the mass matrix at the start posture (plus `servo_stiffness`·|J_i|² on K_p);
//!   K_i = K_p ω_i. The linear axis (joint 1) has a servo of its own bandwidth, Coulomb and
//!   viscous friction, linear-motor force ripple at its pole pitch, and a guide whose
//!   straightness error moves the carriage sideways (seen by the tool, not by the encoder).
//! * The arm (`N` joints; the scenarios' robot is the paper's 7) moves by its forward
//!   dynamics (railmill-robot `forward_dynamics_with_armature`: bias RNEA, CRBA on one set of
//!   link transforms and a Cholesky solve, the full model with gravity), integrated
//!   semi-implicitly.
//! * **Structure.** The joints' elasticity (stiffness K_θ per joint) gives the tool point a
//!   posture-dependent compliance J_v K_θ⁻¹ J_vᵀ; with a modal mass it is the arm's lowest
//!   mode (tens of Hz), a 3-D body between the servo-positioned rigid-arm tool point and the
//!   flange. Without `[plant.structure]` the flange is the rigid-arm tool point.
//! * **Spindle/tool mode**: a Cartesian spring–damper (stiffness k_tool) joins the flange to a
//!   tool body of modal mass m_tool; the milling contact ([`Workpiece::force`]) acts on the tool
//!   body; the force sensor (between the flange and the spindle) measures the force that spring
//!   transmits plus the tool's weight.
//!
//! Integration is multirate and fixed-step: each physics step h = control period / substeps
//! integrates the tool body, the structural body and the contact at h, and the arm at
//! `arm_every`·h with the load averaged over its sub-steps. Everything is deterministic: no
//! clocks, no threads, the only randomness comes from seeded generators.
//!
//! The plant is an immutable [`PlantModel`] (the robot, the parameters, the gains and
//! geometry derived once at the start posture; shared by `Arc` between plants) and a
//! [`PlantState`] (everything a step changes), as the robot crate splits `RobotModel` from
//! `RobotWorkspace`; the step's stages are `PlantState`'s methods over the model.
//!
//! (Over 600 lines as one body of physics: the arm, the structure, the tool body and the
//! sensor advance in one step that reads all their state.)

use std::sync::Arc;

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use railmill_control::hw::{JointCommand, JointState, RobotLink};
use railmill_robot::{
    JointVec, RobotModel, RobotWorkspace, Wrench, crba, forward_dynamics_with_armature, rnea,
    tool_jacobian,
};

use crate::interface::{InterfaceParams, RobotInterface};
use crate::sensor::SimSensor;
use crate::workpiece::{MillingForce, Workpiece};
use railmill_process::CosimFrame;
use railmill_process::teeth::MeanCut;
use railmill_process::{SensorInput, ToothForces, ToothState};

/// The linear axis as a real axis (joint 1 of the model, where it is prismatic; SI).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisParams {
    /// Servo bandwidth of the axis, rad/s (0 = the arm's `servo_omega`).
    pub servo_omega: f64,
    /// Coulomb friction, N (smoothed over ±`friction_v_eps`).
    pub coulomb: f64,
    /// Viscous friction, N·s/m.
    pub viscous: f64,
    /// Velocity over which the Coulomb friction changes sign, m/s.
    pub friction_v_eps: f64,
    /// Linear-motor force ripple amplitude, N, at the pole pitch.
    pub ripple: f64,
    /// Pole pitch of the motor, m.
    pub pole_pitch: f64,
    /// Guide straightness error amplitude (sideways, horizontal), m, sinusoidal along the axis.
    pub straightness: f64,
    /// Wavelength of the straightness error, m.
    pub straightness_wavelength: f64,
}

/// The arm's structural compliance (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StructureParams<const N: usize> {
    /// Joint stiffness K_θ per joint (N/m for a prismatic joint, N·m/rad for a revolute one).
    pub joint_stiffness: JointVec<N>,
    /// Modal mass of the structural mode at the tool point, kg.
    pub modal_mass: f64,
    /// Damping ratio of the structural mode.
    pub zeta: f64,
}

/// Plant parameters (SI).
#[derive(Debug, Clone, PartialEq)]
pub struct PlantParams<const N: usize> {
    /// Physics step, s.
    pub h: f64,
    /// Arm dynamics every this many physics steps.
    pub arm_every: u32,
    pub servo_omega: f64,
    pub servo_zeta: f64,
    /// Stiffness each joint servo gives at the tool point, N/m (K_p,i += k·|J_i|²).
    pub servo_stiffness: f64,
    /// Integral corner of the joint servos, rad/s (K_i = K_p · this; 0 = no integral action).
    pub servo_integral: f64,
    pub tool_stiffness: f64,
    pub tool_mass: f64,
    pub tool_zeta: f64,
    /// Spindle speed, rev/s, and flutes (for the feed per tooth the cut sees).
    pub spindle_rps: f64,
    pub flutes: u32,
    /// Offset from path arc length to edge arc length: s_edge = s_path − approach.
    pub approach: f64,
    /// The robot's position interface.
    pub interface: InterfaceParams,
    pub axis: AxisParams,
    /// `None`: a rigid arm (the flange is the rigid-arm tool point).
    pub structure: Option<StructureParams<N>>,
}

/// The arm's side of the plant: implements [`RobotLink<N>`] (what a real robot controller
/// would be to the control cycle).
#[derive(Debug, Clone)]
pub struct SimArm<const N: usize> {
    state: JointState<N>,
    command: JointCommand<N>,
    commands: u64,
}

/// The simulated arm never fails.
impl<const N: usize> RobotLink<N> for SimArm<N> {
    type Error = std::convert::Infallible;
    fn read_state(&mut self) -> Result<JointState<N>, Self::Error> {
        Ok(self.state)
    }
    fn write_command(&mut self, cmd: &JointCommand<N>) -> Result<(), Self::Error> {
        self.command = *cmd;
        self.commands += 1;
        Ok(())
    }
}

/// What the plant knows about the tool and the cut after a step (for metrics and traces).
#[derive(Debug, Clone, Copy, Default)]
pub struct ToolReport {
    /// Edge arc length of the tool, m.
    pub s_edge: f64,
    /// True contact force on the tool (magnitudes), N.
    pub contact: MillingForce,
    /// Tool offset along n from the nominal edge point (x_n), m, + = into the material.
    pub x_n: f64,
    /// Rigid-arm tool point's offset along n, m.
    pub x_n_arm: f64,
    /// Depth of the cutter into the uncut material, m.
    pub depth: f64,
    /// Feed speed of the tool along t, m/s.
    pub v_t: f64,
    /// Feed per tooth the cut sees, m.
    pub fz: f64,
    pub in_contact: bool,
}

/// The structural mode's body and its posture-dependent spring.
#[derive(Debug, Clone, Copy)]
struct StructureState {
    /// Tool-point stiffness and damping at the current arm step's posture, N/m and N·s/m.
    k: Matrix3<f64>,
    c: Matrix3<f64>,
    x: Vector3<f64>,
    v: Vector3<f64>,
}

/// Translational tool-point stiffness (J_v K_θ⁻¹ J_vᵀ)⁻¹ of joint stiffnesses `k_theta` at the
/// posture of Jacobian `j`, and the damping 2ζ √m K^{1/2} of a mode of modal mass `m`.
/// Allocation-free (fixed-size eigen-decomposition).
pub fn structural_stiffness<const N: usize>(
    j: &nalgebra::SMatrix<f64, 6, N>,
    k_theta: &JointVec<N>,
    m: f64,
    zeta: f64,
) -> (Matrix3<f64>, Matrix3<f64>) {
    let jv = j.fixed_view::<3, N>(0, 0);
    let mut compliance = Matrix3::zeros();
    for i in 0..N {
        let col = jv.column(i);
        compliance += col * col.transpose() / k_theta[i];
    }
    let eig = SymmetricEigen::new(compliance);
    let mut k = Matrix3::zeros();
    let mut c = Matrix3::zeros();
    for i in 0..3 {
        let v = eig.eigenvectors.column(i);
        let ki = 1.0 / eig.eigenvalues[i].max(1e-15);
        let vvt = v * v.transpose();
        k += vvt * ki;
        c += vvt * (2.0 * zeta * (ki * m).sqrt());
    }
    (k, c)
}

/// The joint servos' position gains at the posture of mass matrix `m` and tool Jacobian
/// `jac`: K_p,i = M_ii ω_i² + servo_stiffness·|J_i|², ω_1 the axis's own bandwidth when it has
/// one. The plant builds its servos and the step check ([`crate::run::check_numerics`]) judges
/// their modes from this one formula.
pub fn servo_kp<const N: usize>(
    p: &PlantParams<N>,
    m: &nalgebra::SMatrix<f64, N, N>,
    jac: &nalgebra::SMatrix<f64, 6, N>,
) -> JointVec<N> {
    JointVec::from_fn(|i, _| {
        let w = if i == 0 && p.axis.servo_omega > 0.0 {
            p.axis.servo_omega
        } else {
            p.servo_omega
        };
        let lever2 = jac.fixed_view::<3, 1>(0, i).norm_squared();
        m[(i, i)] * w * w + p.servo_stiffness * lever2
    })
}

/// The plant's immutable model, as [`RobotModel`] is the robot's: the robot, the plant
/// parameters, the start posture and what is derived from them once (the servo gains at the
/// start posture, the guide's sideways direction, the tool mode's damping, the tool and
/// sensor geometry in the flange). Built once from a scenario; plants share it by [`Arc`],
/// across runs and threads.
#[derive(Debug, Clone)]
pub struct PlantModel<const N: usize> {
    robot: RobotModel<N>,
    p: PlantParams<N>,
    q0: JointVec<N>,
    kp: JointVec<N>,
    kd: JointVec<N>,
    ki: JointVec<N>,
    /// h_a K_d + h_a² K_p: the stable-PD servo's share of the arm step's effective inertia
    /// (added to M's diagonal as an armature), h_a = arm_every·h.
    servo_armature: JointVec<N>,
    /// Unit sideways direction of the guide's straightness error (horizontal, ⟂ the axis).
    e_lateral: Vector3<f64>,
    c_tool: f64,
    // sensor geometry (flange frame)
    tool_in_flange: nalgebra::Isometry3<f64>,
    sensor_in_flange: nalgebra::Isometry3<f64>,
    com_in_flange: Vector3<f64>,
    weight: Vector3<f64>,
    tool_mass_total: f64,
    gravity: Vector3<f64>,
}

impl<const N: usize> PlantModel<N> {
    /// The model of a plant of robot `robot` with parameters `p`, starting at rest at `q0`.
    pub fn new(robot: RobotModel<N>, p: PlantParams<N>, q0: JointVec<N>) -> Self {
        let mut ws = RobotWorkspace::new(&robot);
        let m = crba(&robot, &mut ws, &q0);
        let jac = tool_jacobian(&robot, &mut ws, &q0);
        let kp = servo_kp(&p, &m, &jac);
        let kd = JointVec::from_fn(|i, _| 2.0 * p.servo_zeta * (kp[i] * m[(i, i)]).sqrt());
        let ki = kp * p.servo_integral;
        let ha = p.arm_every as f64 * p.h;
        let servo_armature = JointVec::from_fn(|i, _| ha * kd[i] + ha * ha * kp[i]);
        // the guide's sideways direction: horizontal, perpendicular to the axis's motion
        let axis_dir = jac.fixed_view::<3, 1>(0, 0).into_owned();
        let up = -robot.gravity().normalize();
        let lat = up.cross(&axis_dir);
        let e_lateral = if lat.norm() > 1e-9 {
            lat.normalize()
        } else {
            Vector3::zeros()
        };
        Self {
            c_tool: 2.0 * p.tool_zeta * (p.tool_stiffness * p.tool_mass).sqrt(),
            tool_in_flange: robot.flange_to_tool(),
            sensor_in_flange: robot.flange_to_sensor(),
            com_in_flange: robot.tool_com_flange(),
            weight: robot.gravity() * robot.tool_mass(),
            tool_mass_total: robot.tool_mass(),
            gravity: robot.gravity(),
            robot,
            p,
            q0,
            kp,
            kd,
            ki,
            servo_armature,
            e_lateral,
        }
    }

    /// The robot model.
    pub fn robot(&self) -> &RobotModel<N> {
        &self.robot
    }
}

/// The plant's mutable state, as [`RobotWorkspace`] is the robot's scratch: the arm, the
/// structure and the tool body, the interface and the servo reference, the edge frame the
/// tool is at, the sensor's pose, and the robot workspace the stages compute in.
/// Preallocated; the stages ([`PlantState`]'s private methods) read the [`PlantModel`].
#[derive(Debug, Clone)]
pub struct PlantState<const N: usize> {
    ws: RobotWorkspace<N>,
    q: JointVec<N>,
    qd: JointVec<N>,
    /// ∫(q_ref − q) dt of the servos' integral action.
    e_int: JointVec<N>,
    t: f64,
    steps: u64,
    /// Physics steps taken in the current arm step (steps mod arm_every, kept as a counter).
    arm_sub: u64,
    // rigid-arm tool point (at the start of the current arm step) and its velocity
    x_arm: Vector3<f64>,
    v_arm: Vector3<f64>,
    r_tool: Matrix3<f64>,
    structure: Option<StructureState>,
    // tool body
    x: Vector3<f64>,
    v: Vector3<f64>,
    // load on the arm's tool point, summed over the arm step's sub-steps
    f_arm_sum: Vector3<f64>,
    f_arm_n: u32,
    f_arm: Vector3<f64>,
    // tool's place along the edge, and the edge frame there
    s_edge: f64,
    frame_at_s: CosimFrame,
    report: ToolReport,
    // sensor pose and tool COM (world) at the start of the current arm step
    sensor_pose: nalgebra::Isometry3<f64>,
    tool_com_world: Vector3<f64>,
    sensor_sample: Option<Vector3<f64>>,
    /// Tooth-level forces on the mean contact and the tool's displacement history (None: the
    /// tooth-averaged contact).
    teeth: Option<(ToothForces, ToothState)>,
    /// The robot's position interface and the servo reference it gives.
    interface: RobotInterface<N>,
    q_ref: JointVec<N>,
    qd_ref: JointVec<N>,
    /// The robot controller's own feed-forward of the commanded motion (gravity and RNEA of
    /// the interpolated set-points); never the measured contact force.
    tau_ff: JointVec<N>,
}

/// The plant: its shared model, its state, the workpiece it cuts and its two ports.
pub struct Plant<W: Workpiece, const N: usize> {
    model: Arc<PlantModel<N>>,
    state: PlantState<N>,
    wp: W,
    /// The sensor port.
    pub sensor: SimSensor,
    /// The arm port.
    pub arm: SimArm<N>,
}

impl<W: Workpiece, const N: usize> Plant<W, N> {
    /// A plant of `model` at rest at its start posture, the tool body at the rigid tool point
    /// (no load), cutting `wp`.
    pub fn new(model: Arc<PlantModel<N>>, wp: W, sensor: SimSensor) -> Self {
        let state = PlantState::new(&model, &wp);
        let q0 = model.q0;
        let arm = SimArm {
            state: JointState {
                q: q0,
                qd: JointVec::zeros(),
                t: 0.0,
            },
            command: JointCommand::hold(q0),
            commands: 0,
        };
        Self {
            model,
            state,
            wp,
            sensor,
            arm,
        }
    }

    /// Cut with tooth-level forces ([`ToothForces`], built for this plant's physics step): each
    /// physics step's contact force gets the tooth passing, run-out and regeneration content
    /// on top of the workpiece's mean force.
    pub fn set_tooth_forces(&mut self, teeth: ToothForces) {
        let history = teeth.state();
        self.state.teeth = Some((teeth, history));
    }

    /// The plant's model (shared: a clone of the `Arc` builds another plant of it).
    pub fn model(&self) -> &Arc<PlantModel<N>> {
        &self.model
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.state.t
    }

    /// Joint positions and velocities.
    pub fn joints(&self) -> (&JointVec<N>, &JointVec<N>) {
        (&self.state.q, &self.state.qd)
    }

    /// The tool body's position (world), m.
    pub fn tool_position(&self) -> &Vector3<f64> {
        &self.state.x
    }

    /// The flange's position (world), m: the structural body, or the rigid-arm tool point.
    pub fn flange_position(&self) -> Vector3<f64> {
        let s = &self.state;
        s.structure.as_ref().map_or(s.x_arm, |st| st.x)
    }

    /// The translational tool-point stiffness of the structure at the current arm step's
    /// posture, N/m (`None` for a rigid arm).
    pub fn structural_stiffness(&self) -> Option<&Matrix3<f64>> {
        self.state.structure.as_ref().map(|s| &s.k)
    }

    /// The latest tool report.
    pub fn report(&self) -> &ToolReport {
        &self.state.report
    }

    /// The edge frame at the report's `s_edge` (the one the last physics step computed:
    /// `workpiece().frame(report().s_edge)`, without computing it again).
    pub fn edge_frame(&self) -> &CosimFrame {
        &self.state.frame_at_s
    }

    /// The noisy measured milling force of the newest sensor sample taken in the last
    /// `advance` (world, weight excluded), if one was taken.
    pub fn new_sample_force(&self) -> Option<Vector3<f64>> {
        self.state.sensor_sample
    }

    /// The workpiece.
    pub fn workpiece(&self) -> &W {
        &self.wp
    }

    /// Advance the plant by `dt` (a multiple of the physics step, normally one control
    /// period) under the command last written to [`Plant::arm`]. Allocation-free.
    pub fn advance(&mut self, dt: f64) {
        let n = (dt / self.model.p.h).round().max(1.0) as u64;
        self.state.sensor_sample = None;
        for _ in 0..n {
            self.physics_step();
        }
        let s = &self.state;
        self.arm.state = JointState {
            q: s.q,
            qd: s.qd,
            t: s.t,
        };
    }

    /// One physics step: the named stages in order.
    fn physics_step(&mut self) {
        let (m, s) = (&*self.model, &mut self.state);
        if s.interface.tick_due() {
            s.interface_tick(m, &self.arm.command.q);
        }
        (s.q_ref, s.qd_ref) = s.interface.reference_and_advance();
        if s.arm_sub == 0 {
            s.begin_arm_step(m);
        }
        let f_sensor = s.tool_and_structure_step(m, &self.wp);
        s.steps += 1;
        s.t = s.steps as f64 * m.p.h;
        // (the counter wraps where steps % arm_every would: no integer division per step)
        s.arm_sub += 1;
        if s.arm_sub == m.p.arm_every as u64 {
            s.arm_sub = 0;
            s.arm_dynamics_step(m);
        }
        s.sensor_step(m, &mut self.sensor, f_sensor);
    }
}

impl<const N: usize> PlantState<N> {
    /// The state of a plant of `m` at rest at its start posture on workpiece `wp`.
    fn new<W: Workpiece>(m: &PlantModel<N>, wp: &W) -> Self {
        let q0 = m.q0;
        let frame0 = wp.frame(0.0); // replaced by the frame at the projected start below
        let mut ws = RobotWorkspace::new(&m.robot);
        let jac = tool_jacobian(&m.robot, &mut ws, &q0);
        let x_arm = *ws.tool_position();
        let r_tool = *ws.tool_rotation();
        let structure = m.p.structure.map(|sp| {
            let (k, c) = structural_stiffness(&jac, &sp.joint_stiffness, sp.modal_mass, sp.zeta);
            StructureState {
                k,
                c,
                x: x_arm,
                v: Vector3::zeros(),
            }
        });
        let zero = JointVec::zeros();
        let tau_ff = rnea(&m.robot, &mut ws, &q0, &zero, &zero, None);
        let mut s = Self {
            ws,
            q: q0,
            qd: JointVec::zeros(),
            e_int: JointVec::zeros(),
            t: 0.0,
            steps: 0,
            arm_sub: 0,
            x_arm,
            v_arm: Vector3::zeros(),
            r_tool,
            structure,
            x: x_arm,
            v: Vector3::zeros(),
            f_arm_sum: Vector3::zeros(),
            f_arm_n: 0,
            f_arm: Vector3::zeros(),
            s_edge: 0.0,
            frame_at_s: frame0,
            report: ToolReport::default(),
            sensor_pose: nalgebra::Isometry3::identity(),
            tool_com_world: Vector3::zeros(),
            sensor_sample: None,
            teeth: None,
            interface: RobotInterface::new(m.p.interface, q0),
            q_ref: q0,
            qd_ref: JointVec::zeros(),
            tau_ff,
        };
        s.update_sensor_pose(m);
        s.s_edge = s.project_s(wp, -m.p.approach);
        s.frame_at_s = wp.frame(s.s_edge);
        s.report.s_edge = s.s_edge;
        s
    }

    /// Sensor frame = flange · flange_to_sensor, flange = tool · (flange_to_tool)⁻¹, from the
    /// rigid arm's tool pose; and the tool's COM in the world.
    fn update_sensor_pose(&mut self, m: &PlantModel<N>) {
        let r_ft = m.tool_in_flange.rotation.to_rotation_matrix();
        let r_flange = self.r_tool * r_ft.matrix().transpose();
        let p_flange = self.x_arm - r_flange * m.tool_in_flange.translation.vector;
        let r_ws = r_flange * m.sensor_in_flange.rotation.to_rotation_matrix().matrix();
        let p_sensor = p_flange + r_flange * m.sensor_in_flange.translation.vector;
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(
            &nalgebra::Rotation3::from_matrix_unchecked(r_ws),
        );
        self.sensor_pose = nalgebra::Isometry3::from_parts(p_sensor.into(), q);
        self.tool_com_world = p_flange + r_flange * m.com_in_flange;
    }

    /// Gauss–Newton projection of the tool onto the edge of `wp` starting from `s`.
    fn project_s<W: Workpiece>(&self, wp: &W, s0: f64) -> f64 {
        let mut s = s0;
        for _ in 0..3 {
            let f = wp.frame(s);
            s += (self.x - f.p).dot(&f.t);
        }
        s
    }

    /// The interface takes the controller's newest set-point `q_cmd`; the robot controller
    /// computes its feed-forward of the commanded motion (RNEA with gravity at the segment's
    /// end).
    fn interface_tick(&mut self, m: &PlantModel<N>, q_cmd: &JointVec<N>) {
        let (q, qd, qdd) = self.interface.tick(q_cmd);
        self.tau_ff = rnea(&m.robot, &mut self.ws, &q, &qd, &qdd, None);
    }

    /// (Re)start an arm step: the rigid-arm tool point (with the guide's straightness error)
    /// and its velocity from the arm state; the structure's stiffness at this posture.
    fn begin_arm_step(&mut self, m: &PlantModel<N>) {
        let j = tool_jacobian(&m.robot, &mut self.ws, &self.q);
        let ax = &m.p.axis;
        let lateral = if ax.straightness != 0.0 && ax.straightness_wavelength > 0.0 {
            let k = std::f64::consts::TAU / ax.straightness_wavelength;
            let phase = k * self.q[0];
            (
                ax.straightness * phase.sin(),
                ax.straightness * k * phase.cos() * self.qd[0],
            )
        } else {
            (0.0, 0.0)
        };
        self.x_arm = *self.ws.tool_position() + m.e_lateral * lateral.0;
        self.r_tool = *self.ws.tool_rotation();
        let tw = j * self.qd;
        self.v_arm = Vector3::new(tw[0], tw[1], tw[2]) + m.e_lateral * lateral.1;
        if let (Some(st), Some(sp)) = (self.structure.as_mut(), m.p.structure.as_ref()) {
            (st.k, st.c) = structural_stiffness(&j, &sp.joint_stiffness, sp.modal_mass, sp.zeta);
        }
        self.update_sensor_pose(m);
        self.f_arm_sum = Vector3::zeros();
        self.f_arm_n = 0;
    }

    /// The tool body, the structural body and the contact at h. Returns the force the spindle
    /// passes to the flange (what the sensor measures, weight aside).
    fn tool_and_structure_step<W: Workpiece>(&mut self, m: &PlantModel<N>, wp: &W) -> Vector3<f64> {
        let h = m.p.h;
        let tau_in_arm = self.arm_sub as f64 * h;
        let x_arm_now = self.x_arm + self.v_arm * tau_in_arm;
        let (x_fl, v_fl) = match &self.structure {
            Some(st) => (st.x, st.v),
            None => (x_arm_now, self.v_arm),
        };
        // spindle/tool spring: force on the tool body from the flange
        let f_spring = (x_fl - self.x) * m.p.tool_stiffness + (v_fl - self.v) * m.c_tool;
        // the frame at the last step's s (kept from that step: the same call, computed once)
        let fr = self.frame_at_s;
        let s_edge = self.s_edge + (self.x - fr.p).dot(&fr.t);
        let fr = wp.frame(s_edge);
        self.frame_at_s = fr;
        let x_n = (self.x - fr.p).dot(&fr.n);
        let depth = x_n + wp.stock(s_edge);
        let v_t = self.v.dot(&fr.t);
        // The feed per tooth the mean law (Eq. 11) is given. Tooth-averaged contact: the tool's
        // own feed speed, as the paper's co-simulation had it. With tooth forces: the
        // spindle's (the flange's) feed speed. The tool's vibration on its spindle mode
        // (tooth passing, run-out, chatter) changes the chip through the dynamic-chip term
        // only; fed into Eq. 11's f_z^0.75 as well, it would count twice, and the law's slope
        // (≈ 0.75·F_t/v, some 4 kN·s/m on a 1 kg tool) seen through the revolution's delay
        // destabilises the tool (docs/plant.md, "Tooth-level forces").
        let v_feed = if self.teeth.is_some() {
            v_fl.dot(&fr.t)
        } else {
            v_t
        };
        let fz = (v_feed / (m.p.flutes as f64 * m.p.spindle_rps)).max(0.0);
        let mut mf = wp.force(s_edge, depth, self.v.dot(&fr.n), fz);
        if let Some((teeth, history)) = self.teeth.as_mut() {
            let cut = MeanCut {
                depth,
                fz,
                mean: mf,
            };
            mf = teeth.step(history, self.t, &self.x, &fr, cut);
        }
        let f_contact = -fr.t * mf.f_t - fr.n * mf.f_n + fr.b * mf.f_b;
        let a = (f_contact + f_spring) / m.p.tool_mass;
        self.v += a * h;
        self.x += self.v * h;
        self.s_edge = s_edge;
        // the load the arm's tool point carries
        // The structural mode is a base-excited modal body: the servo-positioned arm moves
        // its base, the spindle loads it. The arm's joints carry the process load the spindle
        // passes on (−f_spring), not the modal spring's force: a stiff spring force fed back
        // into the light links at the arm step made the free arm unstable.
        if let (Some(st), Some(sp)) = (self.structure.as_mut(), m.p.structure.as_ref()) {
            let f_s = st.k * (x_arm_now - st.x) + st.c * (self.v_arm - st.v);
            st.v += (f_s - f_spring) * (h / sp.modal_mass);
            st.x += st.v * h;
        }
        let f_arm = -f_spring;
        self.f_arm_sum += f_arm;
        self.f_arm_n += 1;
        self.report = ToolReport {
            s_edge,
            contact: mf,
            x_n,
            x_n_arm: (x_arm_now - fr.p).dot(&fr.n),
            depth,
            v_t,
            fz,
            in_contact: depth > 0.0 && mf.f_n > 0.0,
        };
        -f_spring
    }

    /// The arm's forward dynamics at arm_every·h under the servo, the axis's friction and
    /// ripple, and the load averaged over the step.
    fn arm_dynamics_step(&mut self, m: &PlantModel<N>) {
        let ha = m.p.arm_every as f64 * m.p.h;
        self.f_arm = self.f_arm_sum / self.f_arm_n as f64;
        // Forward dynamics M q̈ = τ − b(q, q̇) − (−Jᵀ f) with the servo's PD taken at the end of
        // the step (linearly implicit: "stable PD"), so stiff servo gains on light joints stay
        // stable at the arm step: (M + h K_d + h² K_p) q̈ = τ_ff + K_p (q_ref − q − h q̇)
        // + K_d (q̇_ref − q̇) + K_i ∫e − b. b from RNEA with q̈ = 0 (Coriolis, gravity, load).
        let w = Wrench {
            force: self.f_arm,
            torque: Vector3::zeros(),
        };
        let e = self.q_ref - self.q;
        self.e_int += e * ha;
        let mut tau = self.tau_ff
            + m.kp.component_mul(&(e - self.qd * ha))
            + m.kd.component_mul(&(self.qd_ref - self.qd))
            + m.ki.component_mul(&self.e_int);
        let ax = &m.p.axis;
        if m.robot.is_prismatic(0) {
            let v = self.qd[0];
            let mut f = -ax.viscous * v;
            if ax.coulomb > 0.0 {
                f -= ax.coulomb * (v / ax.friction_v_eps.max(1e-9)).tanh();
            }
            if ax.ripple > 0.0 && ax.pole_pitch > 0.0 {
                f += ax.ripple * (std::f64::consts::TAU * self.q[0] / ax.pole_pitch).sin();
            }
            tau[0] += f;
        }
        let qdd = forward_dynamics_with_armature(
            &m.robot,
            &mut self.ws,
            &self.q,
            &self.qd,
            &tau,
            Some(&w),
            &m.servo_armature,
        );
        self.qd += qdd * ha;
        self.q += self.qd * ha;
    }

    /// The force sensor (railmill-process's model) sees the load the spindle passes to the
    /// flange, at the tool point, plus the tool's weight, at every physics step.
    fn sensor_step(&mut self, m: &PlantModel<N>, sensor: &mut SimSensor, f_sensor: Vector3<f64>) {
        let input = SensorInput {
            force_world: f_sensor,
            torque_world: Vector3::zeros(),
            tool_point: self.x_arm,
            sensor_pose: self.sensor_pose,
            tool_mass: m.tool_mass_total,
            tool_com: self.tool_com_world,
            gravity: m.gravity,
        };
        if let Some(w) = sensor.step(&input, m.p.h) {
            // the measured milling force (world, weight removed) for the metrics
            self.sensor_sample = Some(self.sensor_pose.rotation * w.force - m.weight);
        }
    }
}
