//! One control cycle: conditioning → safety check → controller → safety supervision → path
//! advance → desired pose → closed-loop inverse kinematics of the command → joint position
//! set-points. The same `step` runs in the simulator and on a real cell ([`run_cycle`]).
//!
//! The command is what a real position interface accepts: joint positions and velocities. The
//! cycle keeps its own commanded joint state (q_c, q̇_c) and moves it by the redundancy
//! resolution of Eq. 4 applied to the task-space PD of the desired pose against the pose of
//! the *command* (closed-loop inverse kinematics at the acceleration level). The measured
//! joint state serves the sensing (tool pose for the conditioning, the tool's offset and
//! speed for the controllers), never the set-point: the robot's own servo closes the position
//! loop, as it does behind RSI or xCore.

use nalgebra::{Isometry3, Rotation3, UnitQuaternion, Vector3, Vector6};
use railmill_robot::{JointVec, RedundancyParams, RedundancyResolver, RobotModel, RobotWorkspace};

use crate::conditioning::{Conditioner, ContactFrame, ToolLoad};
use crate::controller::{
    ContactWrench, ControllerInput, ControllerKind, ControllerOutput, ForceController, PathState,
    SafetyState, ToolState,
};
use crate::controllers::Controller;
use crate::hw::{ForceTorqueSource, JointCommand, JointState, RobotLink, WrenchSample};
use crate::params::{ControlParams, MotionParams};
use crate::path::{PathSample, TaskPath};
use crate::safety::{SafetyCfg, SafetyInput, SafetyMonitor};

/// Largest distance between the tool at `q0` and the path start that `ControlCycle::new`
/// accepts, m.
pub const START_TOLERANCE: f64 = 0.005;

/// Errors building a cycle.
#[derive(Debug, thiserror::Error)]
pub enum CycleBuildError {
    #[error(transparent)]
    Params(#[from] crate::params::ParamError),
    #[error(transparent)]
    Robot(#[from] railmill_robot::RobotError),
    #[error("q0 puts the tool {distance_mm:.2} mm from the path start (allowed ≤ {} mm)", START_TOLERANCE * 1e3)]
    StartMismatch { distance_mm: f64 },
    #[error("q0 is not finite")]
    NonFiniteStart,
}

/// Errors of [`run_cycle`] (the hardware's own errors, boxed; only on the error path).
#[derive(Debug, thiserror::Error)]
pub enum CycleError {
    #[error("force/torque sensor: {0}")]
    Sensor(Box<dyn std::error::Error + Send + Sync>),
    #[error("robot link: {0}")]
    Robot(Box<dyn std::error::Error + Send + Sync>),
}

/// Everything one cycle produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleOutput<const N: usize> {
    pub command: JointCommand<N>,
    pub controller: ControllerOutput,
    /// Arc length after this cycle's advance, m.
    pub s: f64,
    /// Conditioned wrench in the contact frame.
    pub wrench: ContactWrench,
    pub in_contact: bool,
    /// The bias is still being measured (the cycle holds still).
    pub taring: bool,
    /// The path end is reached.
    pub done: bool,
    pub safety: SafetyState,
    /// Desired tool pose of this cycle (world).
    pub pose_desired: Isometry3<f64>,
    /// Measured tool pose (world).
    pub pose_measured: Isometry3<f64>,
}

/// The control cycle with its preallocated workspace.
pub struct ControlCycle<const N: usize, P: TaskPath> {
    model: RobotModel<N>,
    ws: RobotWorkspace<N>,
    resolver: RedundancyResolver<N>,
    controller: Controller,
    conditioner: Conditioner,
    safety: SafetyMonitor,
    motion: MotionParams,
    path: P,
    feed_nominal: f64,
    /// Sensor orientation in the tool frame (R_ws = R_wt · this).
    r_tool_sensor: Rotation3<f64>,
    /// Tool orientation relative to the contact frame, fixed at the start (the cutter side
    /// stays aligned with the edge as set up at q0).
    r_rel: Rotation3<f64>,
    raw: Vector6<f64>,
    /// The commanded joint state the closed-loop inverse kinematics integrates.
    q_c: JointVec<N>,
    qd_c: JointVec<N>,
    s: f64,
    /// The path sample at `s`. The path is immutable and `s` changes only at the end of a
    /// cycle, where that sample is taken anyway, so the next cycle starts from it.
    at_s: PathSample,
    last_feed: f64,
    dt_nominal: f64,
    out: CycleOutput<N>,
}

fn frame_rotation(ps: &PathSample) -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[ps.t, ps.n, ps.b]))
}

impl<const N: usize, P: TaskPath> ControlCycle<N, P> {
    /// A cycle with the redundancy parameters of `params.redundancy` (default: the robot crate's).
    pub fn new(
        model: &RobotModel<N>,
        params: &ControlParams,
        kind: ControllerKind,
        path: P,
        q0: &JointVec<N>,
    ) -> Result<Self, CycleBuildError> {
        Self::with_redundancy(
            model,
            params,
            kind,
            path,
            q0,
            params.redundancy.clone().unwrap_or_default(),
        )
    }

    pub fn with_redundancy(
        model: &RobotModel<N>,
        params: &ControlParams,
        kind: ControllerKind,
        path: P,
        q0: &JointVec<N>,
        redundancy: RedundancyParams,
    ) -> Result<Self, CycleBuildError> {
        params.validate("controller parameters")?;
        if !q0.iter().all(|v| v.is_finite()) {
            return Err(CycleBuildError::NonFiniteStart);
        }
        let model = model.clone();
        let mut ws = RobotWorkspace::new(&model);
        let resolver = RedundancyResolver::new(&model, redundancy)?;
        let tool = railmill_robot::forward_kinematics(&model, &mut ws, q0);
        let ps = path.sample(0.0);
        let distance = (tool.translation.vector - ps.p).norm();
        if distance > START_TOLERANCE {
            return Err(CycleBuildError::StartMismatch {
                distance_mm: distance * 1e3,
            });
        }
        let r_rel = frame_rotation(&ps).inverse() * tool.rotation.to_rotation_matrix();
        let sensor_in_flange = model.flange_to_sensor();
        let load = ToolLoad {
            mass: model.tool_mass(),
            com_sensor: sensor_in_flange
                .inverse_transform_point(&model.tool_com_flange().into())
                .coords,
            gravity: model.gravity(),
        };
        let dt = params.loop_.dt_s;
        let conditioner = Conditioner::new(&params.conditioning, load, dt);
        let hold = JointCommand::hold(*q0);
        Ok(Self {
            r_tool_sensor: (model.flange_to_tool().inverse() * sensor_in_flange)
                .rotation
                .to_rotation_matrix(),
            ws,
            resolver,
            controller: Controller::new(kind, params),
            conditioner,
            safety: SafetyMonitor::new(SafetyCfg::from_params(params)),
            motion: params.motion.clone(),
            path,
            feed_nominal: params.tangential.feed_nominal_mm_s / 1000.0,
            r_rel,
            raw: Vector6::zeros(),
            q_c: *q0,
            qd_c: JointVec::zeros(),
            s: 0.0,
            at_s: ps,
            last_feed: 0.0,
            dt_nominal: dt,
            out: CycleOutput {
                command: hold,
                controller: ControllerOutput::default(),
                s: 0.0,
                wrench: ContactWrench::default(),
                in_contact: false,
                taring: false,
                done: false,
                safety: SafetyState::Normal,
                pose_desired: tool,
                pose_measured: tool,
            },
            model,
        })
    }

    pub fn kind(&self) -> ControllerKind {
        self.controller.kind()
    }
    pub fn s(&self) -> f64 {
        self.s
    }
    pub fn path(&self) -> &P {
        &self.path
    }
    pub fn output(&self) -> &CycleOutput<N> {
        &self.out
    }
    pub fn model(&self) -> &RobotModel<N> {
        &self.model
    }
    /// Bumpless parameter change (gains slew toward the new values). Safety limits, motion gains
    /// and the conditioning's deadband, contact thresholds and gravity switch take effect at
    /// once (the low-pass cutoff and the tare count keep the values the cycle was built with;
    /// a new tare is `tare`). FDAFC's deadband compensation changes with the deadband in the
    /// same cycle, so its loops see no step.
    pub fn set_params(&mut self, params: &ControlParams) -> Result<(), crate::params::ParamError> {
        params.validate("controller parameters")?;
        let c = &params.conditioning;
        self.conditioner.deadband = c.deadband_n;
        self.conditioner.gravity_compensation = c.gravity_compensation;
        self.conditioner.contact.on = c.contact_on_n;
        self.conditioner.contact.off = c.contact_off_n;
        self.conditioner.contact.debounce = c.debounce_cycles;
        self.controller.set_params(params);
        self.safety.cfg = SafetyCfg::from_params(params);
        self.motion = params.motion.clone();
        self.feed_nominal = params.tangential.feed_nominal_mm_s / 1000.0;
        Ok(())
    }
    /// Start a new tare (bias measurement) over `samples` sensor samples.
    pub fn tare(&mut self, samples: u32) {
        self.conditioner.tare(samples);
    }
    /// Clear a latched safety fault and reset the controller state.
    pub fn reset_safety(&mut self) {
        self.safety.reset();
        self.controller.reset();
    }

    /// One cycle. `sample` is the newest sensor sample if one arrived since the last cycle.
    /// Allocation-free.
    pub fn step(
        &mut self,
        _t: f64,
        dt: f64,
        sample: Option<&WrenchSample>,
        state: &JointState<N>,
    ) -> &CycleOutput<N> {
        let sample_finite =
            sample.is_none_or(|w| w.force.iter().chain(w.torque.iter()).all(|v| v.is_finite()));
        let state_finite = state.q.iter().chain(state.qd.iter()).all(|v| v.is_finite());
        let mut new_sample = false;
        if let Some(w) = sample
            && sample_finite
        {
            self.raw = Vector6::new(
                w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z,
            );
            new_sample = true;
        }
        let finite = sample_finite && state_finite && dt.is_finite() && dt > 0.0;
        if !(state_finite && dt.is_finite() && dt > 0.0) {
            // Nothing below can be computed from this state: hold the last command.
            let dt_safe = if dt.is_finite() && dt > 0.0 {
                dt
            } else {
                self.dt_nominal
            };
            self.safety.check(
                &SafetyInput {
                    finite: false,
                    new_sample,
                    force_norm: 0.0,
                },
                dt_safe,
            );
            let c = self.safety.supervise(None, dt_safe);
            self.out.controller = c;
            self.out.safety = self.safety.state();
            self.out.command.qd = JointVec::zeros();
            self.qd_c = JointVec::zeros();
            return &self.out;
        }

        // Measured tool and sensor poses.
        // One kinematics pass gives the Jacobian and (in the workspace) the tool pose.
        let j = railmill_robot::tool_jacobian(&self.model, &mut self.ws, &state.q);
        let r_meas = Rotation3::from_matrix_unchecked(*self.ws.tool_rotation());
        let tool = Isometry3::from_parts(
            (*self.ws.tool_position()).into(),
            UnitQuaternion::from_rotation_matrix(&r_meas),
        );
        let r_ws = r_meas * self.r_tool_sensor;
        let ps = self.at_s;
        let frame = ContactFrame {
            t: ps.t,
            n: ps.n,
            b: ps.b,
        };
        let cond = self
            .conditioner
            .process(&self.raw, &r_ws, &frame, new_sample, dt);
        let twist = j * state.qd;
        let v_lin = Vector3::new(twist[0], twist[1], twist[2]);
        let p_meas = tool.translation.vector;

        let input = ControllerInput {
            t: _t,
            wrench: cond.wrench,
            in_contact: cond.in_contact,
            new_sample,
            path: PathState {
                s: self.s,
                feed_nominal: self.feed_nominal,
                f_t_ref: ps.f_t_ref,
                f_n_ref: ps.f_n_ref,
            },
            tool: ToolState {
                x_n: ps.n.dot(&(p_meas - ps.p)),
                v_n: ps.n.dot(&v_lin),
                v_t: ps.t.dot(&v_lin),
            },
        };
        let force_norm = cond.wrench.force.norm().max(cond.force_raw_norm);
        let ok = self.safety.check(
            &SafetyInput {
                finite,
                new_sample,
                force_norm,
            },
            dt,
        );
        let proposed: Option<ControllerOutput> = if ok && !cond.taring {
            Some(self.controller.update(&input, dt))
        } else if ok {
            // Taring: stand still.
            Some(ControllerOutput {
                f_t_ref: ps.f_t_ref,
                f_n_ref: ps.f_n_ref,
                ..ControllerOutput::default()
            })
        } else {
            None
        };
        let mut c = self.safety.supervise(proposed.as_ref(), dt);
        // The feed changes no faster than `safety.feed_decel_mm_s2` (a start from rest or a
        // feed step must not jolt the arm), except that the hard force limit stops it at once.
        if self.safety.state() != SafetyState::ForceRetract {
            let dv = self.safety.cfg.feed_decel * dt;
            c.feed_speed = c.feed_speed.clamp(self.last_feed - dv, self.last_feed + dv);
        }

        // Path advance with the corrected feed.
        let len = self.path.length();
        let s_new = (self.s + c.feed_speed * dt).min(len);
        if s_new >= len {
            // The end of the edge: the feed stops there (the caller sees `done`).
            c.feed_speed = 0.0;
        }
        let feed_acc = (c.feed_speed - self.last_feed) / dt;
        self.last_feed = c.feed_speed;
        self.s = s_new;
        let pn = self.path.sample(s_new);
        self.at_s = pn;
        let r_d = frame_rotation(&pn) * self.r_rel;
        let p_d = pn.p + pn.n * c.x_c;
        // Desired velocity/acceleration of the reference (feed along t, x_c along n).
        let v_d = pn.t * c.feed_speed + pn.n * c.x_c_rate;
        let a_d = pn.t * feed_acc + pn.n * c.x_c_acc;
        // Angular reference: the rate at which the contact frame turns at this feed.
        let ds = (c.feed_speed * dt).max(1e-9);
        let ahead = self.path.sample((s_new + ds).min(len));
        let w_d = if s_new + ds <= len {
            let r_ahead = frame_rotation(&ahead) * self.r_rel;
            (r_ahead * r_d.inverse()).scaled_axis() * (c.feed_speed / ds)
        } else {
            Vector3::zeros()
        };
        let m = &self.motion;
        // Closed-loop inverse kinematics of the command: the task-space PD acts on the pose and
        // twist of the commanded joint state.
        let j_c = railmill_robot::tool_jacobian(&self.model, &mut self.ws, &self.q_c);
        let p_c = *self.ws.tool_position();
        let r_c = Rotation3::from_matrix_unchecked(*self.ws.tool_rotation());
        let twist_c = j_c * self.qd_c;
        let v_c = Vector3::new(twist_c[0], twist_c[1], twist_c[2]);
        let w_c = Vector3::new(twist_c[3], twist_c[4], twist_c[5]);
        let e_rot = (r_d * r_c.inverse()).scaled_axis();
        let acc_lin = a_d + (v_d - v_c) * m.kd_pos_per_s + (p_d - p_c) * m.kp_pos_per_s2;
        let acc_ang = (w_d - w_c) * m.kd_rot_per_s + e_rot * m.kp_rot_per_s2;
        let acc = Vector6::new(
            acc_lin.x, acc_lin.y, acc_lin.z, acc_ang.x, acc_ang.y, acc_ang.z,
        );

        let qdd =
            self.resolver
                .acceleration(&self.model, &mut self.ws, &self.q_c, &self.qd_c, &acc);
        let qdd = if qdd.iter().all(|v| v.is_finite()) {
            qdd
        } else {
            JointVec::zeros()
        };
        let q_cmd = self.q_c + self.qd_c * dt + qdd * (0.5 * dt * dt);
        let qd_cmd = self.qd_c + qdd * dt;
        self.q_c = q_cmd;
        self.qd_c = qd_cmd;

        self.out = CycleOutput {
            command: JointCommand {
                q: q_cmd,
                qd: qd_cmd,
            },
            controller: c,
            s: s_new,
            wrench: cond.wrench,
            in_contact: cond.in_contact,
            taring: cond.taring,
            done: s_new >= len,
            safety: self.safety.state(),
            pose_desired: Isometry3::from_parts(
                p_d.into(),
                UnitQuaternion::from_rotation_matrix(&r_d),
            ),
            pose_measured: tool,
        };
        &self.out
    }
}

/// Anything that runs once per control cycle from a sensor sample and the robot state to a
/// joint command: [`ControlCycle`], and the small controllers a cell runs (a hold, test
/// controllers), so that all of them share the one loop body, [`run_step`].
pub trait CycleStep<const N: usize> {
    /// What one step produces (it carries the command).
    type Out;
    /// One step. Must not allocate.
    fn step_cycle(
        &mut self,
        t: f64,
        dt: f64,
        sample: Option<&WrenchSample>,
        state: &JointState<N>,
    ) -> Self::Out;
    /// The joint command in a step's output.
    fn command_of(out: &Self::Out) -> &JointCommand<N>;
}

impl<const N: usize, P: TaskPath> CycleStep<N> for ControlCycle<N, P> {
    type Out = CycleOutput<N>;
    fn step_cycle(
        &mut self,
        t: f64,
        dt: f64,
        sample: Option<&WrenchSample>,
        state: &JointState<N>,
    ) -> CycleOutput<N> {
        *self.step(t, dt, sample, state)
    }
    fn command_of(out: &CycleOutput<N>) -> &JointCommand<N> {
        &out.command
    }
}

/// The one loop body both worlds run: read the sensor and the robot, step, write the command.
pub fn run_step<const N: usize, C: CycleStep<N>>(
    c: &mut C,
    sensor: &mut impl ForceTorqueSource,
    robot: &mut impl RobotLink<N>,
    t: f64,
    dt: f64,
) -> Result<C::Out, CycleError> {
    let sample = sensor.poll().map_err(|e| CycleError::Sensor(Box::new(e)))?;
    let state = robot
        .read_state()
        .map_err(|e| CycleError::Robot(Box::new(e)))?;
    let out = c.step_cycle(t, dt, sample.as_ref(), &state);
    robot
        .write_command(C::command_of(&out))
        .map_err(|e| CycleError::Robot(Box::new(e)))?;
    Ok(out)
}

/// [`run_step`] of a [`ControlCycle`], returning its output by reference.
pub fn run_cycle<'c, const N: usize, P: TaskPath>(
    cycle: &'c mut ControlCycle<N, P>,
    sensor: &mut impl ForceTorqueSource,
    robot: &mut impl RobotLink<N>,
    t: f64,
    dt: f64,
) -> Result<&'c CycleOutput<N>, CycleError> {
    run_step(cycle, sensor, robot, t, dt)?;
    Ok(cycle.output())
}
