//! One control cycle: conditioning → safety check → controller → safety supervision → path
//! advance → desired pose → closed-loop inverse kinematics of the command → joint position
//! set-points. The same `step` runs in the simulator, on a real cell and in the FMU: each
//! world reads its sensor and robot into a [`CycleInput`], calls [`ControlCycle::step`] and
//! writes the [`CycleOutput`]'s command.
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

use railmill_core::CellFacts;
use railmill_core::cycle::{ControllerOutput, CycleInput, CycleOutput, CycleStep, SafetyState};

use crate::conditioning::{Conditioned, Conditioner, ContactFrame, ToolLoad};
use crate::force_controller::{
    Controller, ControllerInput, ControllerKind, ForceController, PathState, ToolOffset,
};
use crate::hw::JointCommand;
use crate::params::{ControlParams, MotionParams};
use crate::path::{PathSample, TaskPath};
use crate::safety::{SafetyCfg, SafetyInput, SafetyMonitor};

/// Largest distance between the tool at `q0` and the path start that `ControlCycle::new`
/// accepts, m.
pub(crate) const START_TOLERANCE: f64 = 0.005;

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
    /// The world's stale-sensor window, s ([`CellFacts::stale_after_s`]).
    stale_after: Option<f64>,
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
            stale_after: None,
            out: CycleOutput::hold(*q0, tool),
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
        self.safety.cfg = self.safety_cfg(params);
        self.motion = params.motion.clone();
        self.feed_nominal = params.tangential.feed_nominal_mm_s / 1000.0;
        Ok(())
    }
    /// Who owns the stale-sensor window, from the world's facts: with
    /// [`CellFacts::stale_after_s`] set (a cell: its watchdog's window) the safety monitor
    /// counts a sensor stale after that long without a sample; unset, after the controller's
    /// `safety.stale_periods` sensor periods. Kept through [`Self::set_params`].
    pub fn set_stale_owner(&mut self, facts: &CellFacts) {
        self.stale_after = facts.stale_after_s;
        if let Some(s) = self.stale_after {
            self.safety.cfg.stale_time = s;
        }
    }
    fn safety_cfg(&self, params: &ControlParams) -> SafetyCfg {
        let mut cfg = SafetyCfg::from_params(params);
        if let Some(s) = self.stale_after {
            cfg.stale_time = s;
        }
        cfg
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

    /// One cycle: `read` the input, `sense` the tool and the contact, `decide` the controller's
    /// output under the safety supervision, `advance` along the path, `reference` the desired
    /// motion, and `track` it with the command (each a stage of its own). Allocation-free.
    pub fn step(&mut self, input: &CycleInput<N>) -> &CycleOutput<N> {
        let dt = input.dt;
        let read = self.read(input);
        if !read.computable {
            return self.hold(read.new_sample, dt);
        }
        let sensed = self.sense(input, read.new_sample);
        let mut c = self.decide(&sensed, &read, dt);
        let feed_acc = self.advance(&mut c, dt);
        let reference = self.reference(&c, feed_acc, dt);
        let command = self.track(&reference, dt);
        self.out = CycleOutput {
            command,
            controller: c,
            s: self.s,
            wrench: sensed.cond.wrench,
            in_contact: sensed.cond.in_contact,
            taring: sensed.cond.taring,
            done: self.s >= self.path.length(),
            safety: self.safety.state(),
            pose_desired: Isometry3::from_parts(
                reference.p.into(),
                UnitQuaternion::from_rotation_matrix(&reference.r),
            ),
            pose_measured: sensed.tool,
        };
        &self.out
    }

    /// Read stage: a finite new sample replaces the held raw wrench; says whether anything
    /// can be computed from this input (a finite state and a positive finite `dt`).
    fn read(&mut self, input: &CycleInput<N>) -> Read {
        let dt = input.dt;
        let sample_finite = input
            .sample
            .as_ref()
            .is_none_or(|w| w.force.iter().chain(w.torque.iter()).all(|v| v.is_finite()));
        let state = &input.state;
        let state_finite = state.q.iter().chain(state.qd.iter()).all(|v| v.is_finite());
        let mut new_sample = false;
        if let Some(w) = &input.sample
            && sample_finite
        {
            self.raw = Vector6::new(
                w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z,
            );
            new_sample = true;
        }
        let dt_ok = dt.is_finite() && dt > 0.0;
        Read {
            new_sample,
            finite: sample_finite && state_finite && dt_ok,
            computable: state_finite && dt_ok,
        }
    }

    /// Nothing can be computed from this input: the monitor sees a non-finite input and the
    /// last command is held at rest.
    fn hold(&mut self, new_sample: bool, dt: f64) -> &CycleOutput<N> {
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
        &self.out
    }

    /// Sense stage: the measured tool pose and speeds (one kinematics pass), the conditioned
    /// wrench in the contact frame at `s`, and the controller's input.
    fn sense(&mut self, input: &CycleInput<N>, new_sample: bool) -> Sensed {
        let state = &input.state;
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
            .process(&self.raw, &r_ws, &frame, new_sample, input.dt);
        let twist = j * state.qd;
        let v_lin = Vector3::new(twist[0], twist[1], twist[2]);
        let p_meas = tool.translation.vector;
        let controller = ControllerInput {
            t: input.t,
            wrench: cond.wrench,
            in_contact: cond.in_contact,
            new_sample,
            path: PathState {
                s: self.s,
                feed_nominal: self.feed_nominal,
                f_t_ref: ps.f_t_ref,
                f_n_ref: ps.f_n_ref,
            },
            tool: ToolOffset {
                x_n: ps.n.dot(&(p_meas - ps.p)),
                v_n: ps.n.dot(&v_lin),
                v_t: ps.t.dot(&v_lin),
            },
        };
        Sensed {
            cond,
            tool,
            controller,
        }
    }

    /// Decide stage: the monitor checks the input, the controller proposes (standing still
    /// while taring), the monitor supervises, and the feed changes no faster than
    /// `safety.feed_decel_mm_s2` (a start from rest or a feed step must not jolt the arm),
    /// except that the hard force limit stops it at once.
    fn decide(&mut self, sensed: &Sensed, read: &Read, dt: f64) -> ControllerOutput {
        let cond = &sensed.cond;
        let force_norm = cond.wrench.force.norm().max(cond.force_raw_norm);
        let ok = self.safety.check(
            &SafetyInput {
                finite: read.finite,
                new_sample: read.new_sample,
                force_norm,
            },
            dt,
        );
        let proposed: Option<ControllerOutput> = if ok && !cond.taring {
            Some(self.controller.update(&sensed.controller, dt))
        } else if ok {
            Some(ControllerOutput {
                f_t_ref: self.at_s.f_t_ref,
                f_n_ref: self.at_s.f_n_ref,
                ..ControllerOutput::default()
            })
        } else {
            None
        };
        let mut c = self.safety.supervise(proposed.as_ref(), dt);
        if self.safety.state() != SafetyState::ForceRetract {
            let dv = self.safety.cfg.feed_decel * dt;
            c.feed_speed = c.feed_speed.clamp(self.last_feed - dv, self.last_feed + dv);
        }
        c
    }

    /// Advance stage: `s` moves on by the corrected feed; the feed stops at the end of the
    /// edge (the caller sees `done`). Returns the feed's acceleration.
    fn advance(&mut self, c: &mut ControllerOutput, dt: f64) -> f64 {
        let len = self.path.length();
        let s_new = (self.s + c.feed_speed * dt).min(len);
        if s_new >= len {
            c.feed_speed = 0.0;
        }
        let feed_acc = (c.feed_speed - self.last_feed) / dt;
        self.last_feed = c.feed_speed;
        self.s = s_new;
        self.at_s = self.path.sample(s_new);
        feed_acc
    }

    /// Reference stage: the desired tool pose at the new `s` (x_c along n), its velocity and
    /// acceleration (feed along t, x_c along n), and the rate at which the contact frame
    /// turns at this feed.
    fn reference(&self, c: &ControllerOutput, feed_acc: f64, dt: f64) -> Reference {
        let len = self.path.length();
        let s_new = self.s;
        let pn = self.at_s;
        let r = frame_rotation(&pn) * self.r_rel;
        let ds = (c.feed_speed * dt).max(1e-9);
        let ahead = self.path.sample((s_new + ds).min(len));
        let w = if s_new + ds <= len {
            let r_ahead = frame_rotation(&ahead) * self.r_rel;
            (r_ahead * r.inverse()).scaled_axis() * (c.feed_speed / ds)
        } else {
            Vector3::zeros()
        };
        Reference {
            r,
            p: pn.p + pn.n * c.x_c,
            v: pn.t * c.feed_speed + pn.n * c.x_c_rate,
            a: pn.t * feed_acc + pn.n * c.x_c_acc,
            w,
        }
    }

    /// Track stage: closed-loop inverse kinematics of the command. The task-space PD acts on
    /// the pose and twist of the commanded joint state; the redundancy resolution turns it
    /// into joint accelerations that move the command.
    fn track(&mut self, d: &Reference, dt: f64) -> JointCommand<N> {
        let m = &self.motion;
        let j_c = railmill_robot::tool_jacobian(&self.model, &mut self.ws, &self.q_c);
        let p_c = *self.ws.tool_position();
        let r_c = Rotation3::from_matrix_unchecked(*self.ws.tool_rotation());
        let twist_c = j_c * self.qd_c;
        let v_c = Vector3::new(twist_c[0], twist_c[1], twist_c[2]);
        let w_c = Vector3::new(twist_c[3], twist_c[4], twist_c[5]);
        let e_rot = (d.r * r_c.inverse()).scaled_axis();
        let acc_lin = d.a + (d.v - v_c) * m.kd_pos_per_s + (d.p - p_c) * m.kp_pos_per_s2;
        let acc_ang = (d.w - w_c) * m.kd_rot_per_s + e_rot * m.kp_rot_per_s2;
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
        self.q_c = self.q_c + self.qd_c * dt + qdd * (0.5 * dt * dt);
        self.qd_c += qdd * dt;
        JointCommand {
            q: self.q_c,
            qd: self.qd_c,
        }
    }
}

impl<const N: usize, P: TaskPath> CycleStep<N> for ControlCycle<N, P> {
    #[inline]
    fn step(&mut self, input: &CycleInput<N>) -> &CycleOutput<N> {
        ControlCycle::step(self, input)
    }
}

/// What the read stage found.
struct Read {
    /// A finite new sample entered this cycle.
    new_sample: bool,
    /// Sample, state and `dt` are all finite.
    finite: bool,
    /// The state and `dt` allow computing a cycle.
    computable: bool,
}

/// What the sense stage measured.
struct Sensed {
    cond: Conditioned,
    /// Measured tool pose (world).
    tool: Isometry3<f64>,
    controller: ControllerInput,
}

/// The desired motion of the tool (world).
struct Reference {
    r: Rotation3<f64>,
    p: Vector3<f64>,
    v: Vector3<f64>,
    a: Vector3<f64>,
    w: Vector3<f64>,
}
