//! One simulated run: scenario → plant + control cycle → metrics and trace.
//!
//! Each cycle reads the plant's two ports into a [`CycleInput`], calls the control cycle's one
//! `step` (the same one the real cell calls), writes the command to the arm port, then
//! `Plant::advance` over the control period.
//!
//! (Building the world from a scenario and running it share the scenario's derived settings;
//! splitting the two would pass them across a module boundary for no reader's gain.)

use std::sync::Arc;

use nalgebra::Vector3;
use railmill_control::hw::{ForceTorqueSource, RobotLink};
use railmill_control::path::TaskPath;
use railmill_control::{ControllerKind, CycleInput, CycleOutput};
use railmill_robot::{JointVec, RobotModel, RobotWorkspace, forward_kinematics};

use crate::metrics::{CycleRecord, SegmentAccumulator};
use crate::plant::{Plant, PlantModel, PlantParams};
use crate::result::{RunResult, Trace};
use crate::scenario::Scenario;
use crate::sensor::SimSensor;
use crate::workpiece::{MillingForce, Workpiece};
use railmill_process::{CosimContact, CosimFrame};

/// What can go wrong in a run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    #[error("robot model `{name}`: {message}")]
    Robot { name: String, message: String },
    #[error("controller: {0}")]
    Control(String),
    /// The controller parameters (their file, or their values with the scenario's cell facts).
    #[error("controller: {0}")]
    Params(railmill_control::ParamError),
    #[error("workpiece (railmill-process): {0}")]
    Process(String),
    #[error("the simulation diverged at t = {t:.4} s (s = {s_mm:.1} mm): {what}")]
    Diverged { t: f64, s_mm: f64, what: String },
}

impl<W: Workpiece + ?Sized> Workpiece for Arc<W> {
    #[inline]
    fn length(&self) -> f64 {
        (**self).length()
    }
    #[inline]
    fn frame(&self, s: f64) -> CosimFrame {
        (**self).frame(s)
    }
    #[inline]
    fn stock(&self, s: f64) -> f64 {
        (**self).stock(s)
    }
    #[inline]
    fn force(&self, s: f64, depth: f64, depth_rate: f64, fz: f64) -> MillingForce {
        (**self).force(s, depth, depth_rate, fz)
    }
    #[inline]
    fn reference(&self, s: f64) -> (f64, f64) {
        (**self).reference(s)
    }
    #[inline]
    fn intended_surface(&self, s: f64) -> f64 {
        (**self).intended_surface(s)
    }
}

/// The joint count of the scenarios' robot: the paper's arm (a linear axis and six revolute
/// joints, railmill-robot's `Robot7`), whose per-joint values a scenario file holds
/// (`plant.structure.joint_stiffness`). The plant and the control cycle take any count.
pub const DOF: usize = 7;

/// Options of a run.
#[derive(Default)]
pub struct RunOptions<'a> {
    /// Record the trace (at the scenario's trace rate).
    pub trace: bool,
    /// Called now and then with the fraction of the path done.
    pub progress: Option<&'a (dyn Fn(f64) + Sync)>,
}

/// The plant parameters a scenario sets.
pub fn plant_params(sc: &Scenario) -> PlantParams<DOF> {
    use crate::interface::{InterfaceParams, SetpointFilter};
    use crate::plant::{AxisParams, StructureParams};
    use crate::scenario::FilterKind;
    let substeps = sc.plant.substeps;
    let h = sc.physics_dt();
    let cycle = sc.interface_cycle_s();
    let itf = &sc.plant.interface;
    let filter = match itf.filter {
        FilterKind::None => SetpointFilter::None,
        FilterKind::FirstOrder => SetpointFilter::FirstOrder {
            tau: itf.filter_ms * 1e-3,
        },
        FilterKind::MovingAverage => SetpointFilter::MovingAverage {
            cycles: ((itf.filter_ms * 1e-3 / cycle).round() as usize).max(1),
        },
    };
    let ax = &sc.plant.axis;
    PlantParams {
        h,
        arm_every: (substeps / sc.plant.arm_substeps).max(1),
        servo_omega: std::f64::consts::TAU * sc.plant.servo_bandwidth_hz,
        servo_zeta: sc.plant.servo_damping_ratio,
        servo_stiffness: sc.plant.servo_stiffness_n_per_um * 1e6,
        servo_integral: std::f64::consts::TAU * sc.plant.servo_integral_hz,
        tool_stiffness: sc.plant.tool_stiffness_n_per_um * 1e6,
        tool_mass: sc.plant.tool_modal_mass_kg,
        tool_zeta: sc.plant.tool_damping_ratio,
        spindle_rps: sc.process.cut.spindle_rpm / 60.0,
        flutes: sc.process.cutter.flutes,
        approach: sc.rail.approach_mm * 1e-3,
        interface: InterfaceParams {
            cycle_steps: ((cycle / h).round() as u64).max(1),
            cycle,
            delay_cycles: itf.delay_cycles as usize,
            filter,
        },
        axis: AxisParams {
            servo_omega: std::f64::consts::TAU * ax.servo_bandwidth_hz,
            coulomb: ax.coulomb_n,
            viscous: ax.viscous_n_s_per_m,
            friction_v_eps: if ax.friction_speed_mm_s > 0.0 {
                ax.friction_speed_mm_s * 1e-3
            } else {
                1e-3
            },
            ripple: ax.ripple_n,
            pole_pitch: ax.pole_pitch_mm * 1e-3,
            straightness: ax.straightness_um * 1e-6,
            straightness_wavelength: ax.straightness_wavelength_mm * 1e-3,
        },
        structure: sc.plant.structure.as_ref().map(|st| StructureParams {
            joint_stiffness: JointVec::from_fn(|i, _| {
                // the axis in N/µm, the revolute joints in MN·m/rad
                st.joint_stiffness[i] * 1e6
            }),
            modal_mass: st.modal_mass_kg,
            zeta: st.damping_ratio,
        }),
    }
}

/// Whether the physics step resolves the plant's modes at the start posture: the structural
/// mode (ω·h ≤ 0.5 at the tool step) and the joint servos (ω·h ≤ 0.5 at the arm step, ω² =
/// K_p,i / M_ii). A step too coarse is refused naming `plant.substeps` or `plant.arm_substeps`.
pub fn check_numerics(
    sc: &Scenario,
    model: &RobotModel<DOF>,
    q0: &JointVec<DOF>,
) -> Result<(), SimError> {
    use crate::scenario::ScenarioError;
    let pp = plant_params(sc);
    let mut ws = RobotWorkspace::new(model);
    let m = railmill_robot::crba(model, &mut ws, q0);
    let j = railmill_robot::tool_jacobian(model, &mut ws, q0);
    let refuse = |key: &str, what: String, need: f64| {
        SimError::Scenario(ScenarioError::Spec(railmill_core::SpecError {
            origin: sc.name.clone(),
            key: key.to_string(),
            value: format!(
                "{}",
                if key == "plant.substeps" {
                    sc.plant.substeps
                } else {
                    sc.plant.arm_substeps
                }
            ),
            range: format!("too coarse for {what}: need ω·h ≤ 0.5, at least {need:.0}"),
        }))
    };
    if let Some(st) = pp.structure {
        let (k, _) =
            crate::plant::structural_stiffness(&j, &st.joint_stiffness, st.modal_mass, st.zeta);
        let lmax = k.symmetric_eigenvalues().max();
        let k_total = lmax + pp.tool_stiffness;
        let omega = (k_total / st.modal_mass).sqrt();
        if omega * pp.h > 0.5 {
            let need = (omega / (0.5 * sc.control.rate_hz)).ceil();
            return Err(refuse(
                "plant.substeps",
                format!(
                    "the structural mode ({:.0} Hz: plant.structure on plant.structure.modal_mass_kg)",
                    omega / std::f64::consts::TAU
                ),
                need,
            ));
        }
    }
    let ha = pp.arm_every as f64 * pp.h;
    let kp = crate::plant::servo_kp(&pp, &m, &j);
    for i in 0..DOF {
        let omega = (kp[i] / m[(i, i)]).sqrt();
        if omega * ha > 0.5 {
            let need = (omega / (0.5 * sc.control.rate_hz)).ceil();
            return Err(refuse(
                "plant.arm_substeps",
                format!(
                    "the servo of joint {} ({:.0} Hz: plant.servo_bandwidth_hz and \
                     plant.servo_stiffness_n_per_um on the joint's inertia)",
                    i + 1,
                    omega / std::f64::consts::TAU
                ),
                need,
            ));
        }
    }
    Ok(())
}

/// The robot, workpiece and start posture of a scenario. The workpiece is railmill-process's
/// co-simulation contact on the scenario's process configuration, laid so that its nominal tool
/// path starts `rail.approach_mm` ahead of the robot's home tool point (the scenario's
/// `process.placement.origin_m` is replaced by that placement; the rail's heading is its own).
pub fn build(
    sc: &Scenario,
) -> Result<(RobotModel<DOF>, Arc<CosimContact>, JointVec<DOF>), SimError> {
    let model = RobotModel::load(&sc.robot.model).map_err(|e| SimError::Robot {
        name: sc.robot.model.clone(),
        message: e.to_string(),
    })?;
    let q0 = model.home();
    let mut ws = RobotWorkspace::new(&model);
    let pose = forward_kinematics(&model, &mut ws, &q0);
    let approach = sc.rail.approach_mm * 1e-3;
    let start = pose.translation.vector + Vector3::x() * approach;
    let wp = CosimContact::placed_at(sc.process.clone(), start)
        .map_err(|e| SimError::Process(e.to_string()))?;
    let wp = Arc::new(wp);
    Ok((model, wp, q0))
}

/// The workpiece type of the simulated world the scenarios build.
pub type WorldWorkpiece = Arc<CosimContact>;
/// The plant of the simulated world the scenarios build.
pub type WorldPlant = Plant<WorldWorkpiece, DOF>;
/// The controller's path of the simulated world the scenarios build.
pub type WorldPath = railmill_process::RailPath;

/// Everything one simulated world is, built by one call from a [`Scenario`]: the plant (its
/// shared [`PlantModel`] holds the robot model) with its two ports (`plant.sensor`:
/// [`railmill_control::hw::ForceTorqueSource`], `plant.arm`:
/// [`railmill_control::hw::RobotLink<DOF>`]), the controller's [`TaskPath`], the start posture,
/// the controller parameters (with the scenario's cell facts) and the control period.
/// [`simulate`] runs it offline; the real-time emulator drives the same world on a clock.
pub struct SimWorld {
    /// The workpiece the plant cuts (shared with `path`).
    pub workpiece: WorldWorkpiece,
    /// The plant: advance it with [`Plant::advance`] after each control cycle.
    pub plant: WorldPlant,
    /// The path the controller follows (path arc length = edge arc length + approach).
    pub path: WorldPath,
    /// Start posture (the tool at the start of the approach).
    pub q0: JointVec<DOF>,
    /// Controller parameters: the scenario's preset with its cell facts set.
    pub params: railmill_control::ControlParams,
    /// Control period, s.
    pub dt: f64,
    /// Free-space approach before the edge, m (s_edge = s_path − approach).
    pub approach: f64,
}

impl SimWorld {
    /// Build the simulated world of `sc`: robot, workpiece laid from the home tool point, plant at rest
    /// at `q0`, its sensor seeded with the scenario seed, path and controller parameters.
    pub fn build(sc: &Scenario) -> Result<Self, SimError> {
        Self::build_with_params(sc, None)
    }

    /// [`SimWorld::build`] with the controller parameters `params` in place of the file
    /// `control.params` names (the scenario's cell facts are set on them all the same).
    pub fn build_with_params(
        sc: &Scenario,
        params: Option<&railmill_control::ControlParams>,
    ) -> Result<Self, SimError> {
        let (model, workpiece, q0) = build(sc)?;
        check_numerics(sc, &model, &q0)?;
        let pp = plant_params(sc);
        let sensor = SimSensor::with_config(&sc.sensor.config(), sc.seed);
        let plant_model = Arc::new(PlantModel::new(model, pp.clone(), q0));
        let mut plant = Plant::new(plant_model, workpiece.clone(), sensor);
        if sc.process.cosim.tooth_forces {
            let teeth = railmill_process::ToothForces::new(&sc.process, pp.h, "plant.substeps")
                .map_err(|e| SimError::Process(e.to_string()))?;
            plant.set_tooth_forces(teeth);
        }
        let path = railmill_process::RailPath::new(workpiece.clone(), pp.approach);
        let params = match params {
            Some(p) => with_cell_facts(sc, p.clone())?,
            None => control_params(sc)?,
        };
        Ok(Self {
            workpiece,
            plant,
            path,
            q0,
            params,
            dt: sc.control_dt(),
            approach: pp.approach,
        })
    }

    /// A control cycle of controller `kind` on this world's path, starting at `q0`.
    pub fn control_cycle(
        &self,
        kind: ControllerKind,
    ) -> Result<railmill_control::ControlCycle<DOF, WorldPath>, SimError> {
        railmill_control::ControlCycle::new(
            self.plant.model().robot(),
            &self.params,
            kind,
            self.path.clone(),
            &self.q0,
        )
        .map_err(|e| SimError::Control(e.to_string()))
    }
}

/// Run `sc` with `controller`.
pub fn simulate(
    sc: &Scenario,
    controller: ControllerKind,
    opts: &RunOptions,
) -> Result<RunResult, SimError> {
    simulate_with(sc, controller, None, opts)
}

/// Longest time a run goes on after a safety fault latched, s: the controlled reaction (feed
/// to zero, retract) is over well before (a 30 mm retract at 5 mm/s takes 6 s).
pub const SAFETY_STOP_AFTER_S: f64 = 10.0;

/// As [`simulate`], with the controller parameters `params` instead of the scenario's
/// `control.params` (the scenario's cell facts are set on them as [`control_params`] does).
///
/// Each cycle is read → step → write on the plant's two ports ([`read_ports`], the control
/// cycle's one `step`, the arm's command), the plant's advance over the control period, and
/// the run's own stages: the divergence check, the record, the end check.
///
/// A latched safety fault ends the run once its reaction is complete (feed at zero and, for a
/// retract, x_c at `safety.x_c_min_mm` with the tool out of contact), or
/// [`SAFETY_STOP_AFTER_S`] after it latched: the result's `safety_stop` names it.
pub fn simulate_with(
    sc: &Scenario,
    controller: ControllerKind,
    params: Option<&railmill_control::ControlParams>,
    opts: &RunOptions,
) -> Result<RunResult, SimError> {
    let mut run = SimRun::new(sc, controller, params, opts)?;
    while run.k < run.max_cycles {
        let t = run.k as f64 * run.dt;
        // The nominal references of this cycle's path state (the error definition).
        let nominal = run.cycle.path().sample(run.cycle.s());
        let input = read_ports(&mut run.plant, t, run.dt);
        let out = *run.cycle.step(&input);
        let Ok(()) = run.plant.arm.write_command(&out.command);
        run.note_fault(&out, t);
        run.plant.advance(run.dt);
        if run.diverged(&out, t)? {
            break;
        }
        run.record(t, &nominal, &out.controller);
        run.k += 1;
        run.report_progress(&out, opts);
        if run.ended(&out, t) {
            break;
        }
    }
    Ok(run.finish(sc, controller))
}

/// The read stage of the simulated world: the plant's sensor and arm ports (which cannot fail)
/// into one cycle's input.
pub fn read_ports<W: Workpiece, const N: usize>(
    plant: &mut Plant<W, N>,
    t: f64,
    dt: f64,
) -> CycleInput<N> {
    let Ok(sample) = plant.sensor.poll();
    let Ok(state) = plant.arm.read_state();
    CycleInput {
        t,
        dt,
        sample,
        state,
    }
}

/// One simulated run in progress: the world, its control cycle, and what the run records.
struct SimRun {
    cycle: railmill_control::ControlCycle<DOF, WorldPath>,
    plant: WorldPlant,
    wp: WorldWorkpiece,
    dt: f64,
    approach: f64,
    x_c_min: f64,
    length: f64,
    max_cycles: u64,
    progress_every: u64,
    fz_per_speed: f64,
    segs: Vec<SegmentAccumulator>,
    trace: Trace,
    trace_every: u64,
    last_force: [f64; 3],
    stop: Option<crate::result::SafetyStop>,
    completed: bool,
    k: u64,
}

impl SimRun {
    /// Setup stage: the scenario's world with the controller's parameters, its control cycle,
    /// the segment accumulators and the trace.
    fn new(
        sc: &Scenario,
        controller: ControllerKind,
        params: Option<&railmill_control::ControlParams>,
        opts: &RunOptions,
    ) -> Result<Self, SimError> {
        let mut world = SimWorld::build(sc)?;
        world.params = match params {
            Some(p) => with_cell_facts(sc, p.clone())?,
            None => load_params(sc, &params_name(sc, controller))?,
        };
        let x_c_min = world.params.safety.x_c_min_mm * 1e-3;
        let cycle = world.control_cycle(controller)?;
        let SimWorld {
            workpiece: wp,
            plant,
            dt,
            approach,
            ..
        } = world;
        let segs = sc
            .segments
            .iter()
            .map(|g| {
                SegmentAccumulator::new(
                    &g.name,
                    g.from_mm * 1e-3,
                    g.to_mm * 1e-3,
                    sc.process.cutter.diameter_mm * 0.5e-3,
                )
            })
            .collect();
        let mut trace = Trace::default();
        let trace_every = if opts.trace && sc.trace.rate_hz > 0.0 {
            (sc.control.rate_hz / sc.trace.rate_hz).round().max(1.0) as u64
        } else {
            0
        };
        if trace_every > 0 {
            trace.rate_hz = sc.control.rate_hz / trace_every as f64;
            trace.reserve(
                (sc.nominal_time_s().min(sc.duration_s) / dt / trace_every as f64) as usize + 16,
            );
        }
        Ok(Self {
            cycle,
            plant,
            length: wp.length(),
            wp,
            dt,
            approach,
            x_c_min,
            max_cycles: (sc.duration_s / dt).ceil() as u64,
            progress_every: (1.0 / dt) as u64 * 5,
            fz_per_speed: 1.0
                / (f64::from(sc.process.cutter.flutes) * sc.process.cut.spindle_rpm / 60.0),
            segs,
            trace,
            trace_every,
            last_force: [0.0; 3],
            stop: None,
            completed: false,
            k: 0,
        })
    }

    /// The first latched safety fault, with when and where it latched.
    fn note_fault(&mut self, out: &CycleOutput<DOF>, t: f64) {
        if out.safety != railmill_control::SafetyState::Normal && self.stop.is_none() {
            self.stop = Some(crate::result::SafetyStop {
                reason: out.safety,
                t_s: t,
                s_mm: (out.s - self.approach) * 1e3,
                reaction_complete: false,
                in_contact_at_end: true,
                plant_diverged_at_s: None,
            });
        }
    }

    /// Divergence stage. After a latched safety stop the controller's reaction is running and
    /// it is the plant that ran away: the run ends as that stop, named, with what it recorded
    /// (true). Without one, a diverging plant is a failure of the simulation.
    fn diverged(&mut self, out: &CycleOutput<DOF>, t: f64) -> Result<bool, SimError> {
        let rep = self.plant.report();
        // (a NaN force is no divergence; a NaN offset is)
        let diverged = !rep.x_n.is_finite() || rep.contact.f_n.abs() > 1e6;
        if !diverged {
            return Ok(false);
        }
        if let Some(st) = self.stop.as_mut() {
            st.reaction_complete = false;
            st.in_contact_at_end = true;
            st.plant_diverged_at_s = Some(t);
            return Ok(true);
        }
        Err(SimError::Diverged {
            t,
            s_mm: (out.s - self.approach) * 1e3,
            what: format!(
                "tool offset {:.3e} m, normal force {:.3e} N",
                rep.x_n, rep.contact.f_n
            ),
        })
    }

    /// Record stage: the sensor's new sample in the plant's edge frame, the segment figures
    /// against the nominal references, and the trace.
    fn record(
        &mut self,
        t: f64,
        nominal: &railmill_control::path::PathSample,
        ctrl: &railmill_control::ControllerOutput,
    ) {
        let rep = *self.plant.report();
        let s_edge_path = self.cycle.s() - self.approach;
        let fr = *self.plant.edge_frame();
        let new_sample = if let Some(f) = self.plant.new_sample_force() {
            self.last_force = [-f.dot(&fr.t), -f.dot(&fr.n), f.dot(&fr.b)];
            true
        } else {
            false
        };
        let rec = CycleRecord {
            s: s_edge_path,
            new_sample,
            force_tnb: self.last_force,
            f_t_ref: nominal.f_t_ref,
            f_n_ref: nominal.f_n_ref,
            f_n_ref_own: ctrl.f_n_ref,
            jacobian: if rep.in_contact {
                ctrl.diag.jacobian
            } else {
                0.0
            },
            feed_speed: ctrl.feed_speed,
            feed_per_tooth: ctrl.feed_speed * self.fz_per_speed,
            surface_offset: if rep.in_contact {
                rep.x_n - self.wp.intended_surface(rep.s_edge)
            } else {
                0.0
            },
            surface_n: rep.x_n,
            in_contact: rep.in_contact,
            contact_stiffness: self.wp.normal_stiffness(rep.s_edge),
        };
        for g in &mut self.segs {
            g.push(&rec, self.dt);
        }
        if self.trace_every > 0 && self.k % self.trace_every == 0 {
            let [ft, fn_, fb] = self.last_force;
            let trace = &mut self.trace;
            trace.t.push(t);
            trace.s_mm.push(s_edge_path * 1e3);
            trace.f_t.push(ft);
            trace.f_n.push(fn_);
            trace.f_res.push((ft * ft + fn_ * fn_ + fb * fb).sqrt());
            trace.f_t_true.push(rep.contact.f_t);
            trace.f_n_true.push(rep.contact.f_n);
            trace.f_t_ref.push(ctrl.f_t_ref);
            trace.f_n_ref.push(ctrl.f_n_ref);
            trace.feed_mm_s.push(ctrl.feed_speed * 1e3);
            trace.x_c_um.push(ctrl.x_c * 1e6);
            trace.deflection_um.push((rep.x_n - rep.x_n_arm) * 1e6);
            trace.depth_um.push(rep.depth * 1e6);
            trace.m_d_kg.push(ctrl.diag.m_d);
            trace.c_d_n_s_per_m.push(ctrl.diag.c_d);
            trace.k_d_n_per_m.push(ctrl.diag.k_d);
            trace.k_hat_n_per_mm.push(ctrl.diag.jacobian * 1e-3);
            trace.feed_correction.push(ctrl.diag.feed_correction);
        }
    }

    /// Now and then, the fraction of the path done.
    fn report_progress(&self, out: &CycleOutput<DOF>, opts: &RunOptions) {
        if let Some(p) = opts.progress {
            if self.k % self.progress_every == 0 {
                p(((out.s - self.approach) / self.length).clamp(0.0, 1.0));
            }
        }
    }

    /// End stage: a latched fault whose reaction is complete (or ran for
    /// [`SAFETY_STOP_AFTER_S`]), or the end of the edge.
    fn ended(&mut self, out: &CycleOutput<DOF>, t: f64) -> bool {
        let ctrl = &out.controller;
        let in_contact = self.plant.report().in_contact;
        if let Some(st) = self.stop.as_mut() {
            let reacted = ctrl.feed_speed == 0.0
                && (!out.safety.retracts() || (ctrl.x_c <= self.x_c_min + 1e-9 && !in_contact));
            if reacted || t - st.t_s >= SAFETY_STOP_AFTER_S {
                st.reaction_complete = reacted;
                st.in_contact_at_end = in_contact;
                return true;
            }
        }
        if out.done || out.s - self.approach >= self.length {
            self.completed = true;
            return true;
        }
        false
    }

    /// The run's result.
    fn finish(self, sc: &Scenario, controller: ControllerKind) -> RunResult {
        let reached = self.plant.report().s_edge.min(self.length);
        RunResult {
            scenario: sc.name.clone(),
            controller,
            segments: self.segs.into_iter().map(|g| g.finish()).collect(),
            sim_time_s: self.k as f64 * self.dt,
            reached_mm: reached * 1e3,
            completed: self.completed,
            control_cycles: self.k,
            physics_steps: self.k * sc.plant.substeps as u64,
            safety_stop: self.stop,
            trace: self.trace,
        }
    }
}

/// The controller parameters of a scenario: the named preset or file, with the facts of the
/// cell that the scenario owns (control period, sensor period, flutes, spindle speed, nominal
/// feed) set from the scenario. No gain is touched.
pub fn control_params(sc: &Scenario) -> Result<railmill_control::ControlParams, SimError> {
    load_params(sc, &params_name(sc, sc.control.controller))
}

/// The value of `control.params` that gives every controller its own tuned preset.
pub const TUNED_PARAMS: &str = "tuned";

/// The controller parameters (preset name or file) a scenario gives controller `kind`: its
/// `control.params`, except that [`TUNED_PARAMS`] names each controller's tuner output, the
/// preset `tuned-<kind>` (a controller without gains, `none`, has none and gets `paper`, the
/// base every tuned preset starts from).
pub fn params_name(sc: &Scenario, kind: ControllerKind) -> String {
    if sc.control.params == TUNED_PARAMS {
        let tuned = format!("tuned-{kind}");
        if railmill_control::PRESETS.names().contains(&tuned.as_str()) {
            tuned
        } else {
            "paper".to_string()
        }
    } else {
        sc.control.params.clone()
    }
}

fn load_params(sc: &Scenario, name: &str) -> Result<railmill_control::ControlParams, SimError> {
    let p = railmill_control::ControlParams::load(name).map_err(SimError::Params)?;
    with_cell_facts(sc, p)
}

/// The facts of the cell that the scenario owns: control period, sensor period, flutes,
/// spindle speed, nominal feed.
pub fn cell_facts(sc: &Scenario) -> railmill_core::CellFacts {
    railmill_core::CellFacts {
        control_period_s: sc.control_dt(),
        sensor_period_s: 1.0 / sc.sensor.rate_hz,
        flutes: sc.process.cutter.flutes,
        spindle_rpm: sc.process.cut.spindle_rpm,
        feed_mm_s: sc.feed_mm_s(),
        stale_after_s: None,
    }
}

/// `p` with the scenario's cell facts ([`cell_facts`]) set, validated. No gain is touched.
pub fn with_cell_facts(
    sc: &Scenario,
    mut p: railmill_control::ControlParams,
) -> Result<railmill_control::ControlParams, SimError> {
    p.set_cell_facts(&cell_facts(sc));
    p.validate(&format!(
        "{} (controller parameters `{}` with the scenario's cell facts)",
        sc.name, sc.control.params
    ))
    .map_err(SimError::Params)?;
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A twin whose contact is 8× stiffer than the scenario's is unstable for every controller
    /// (a self-excited vibration of the structure on the contact, docs/contest.md
    /// "robustness"): the safety layer latches a fault, and where the plant then runs away the
    /// run still ends as that named stop with what it recorded, not as a failed simulation.
    #[test]
    fn a_plant_that_runs_away_after_a_safety_stop_ends_the_run_as_that_stop() {
        let sc = Scenario::load("paper-experiment").unwrap();
        let mut sc =
            crate::sweep::apply(&sc, crate::contest::robustness::STIFFNESS_KEY, 8.0, true).unwrap();
        sc.set_seed(1000);
        let params = railmill_control::ControlParams::preset("paper").unwrap();
        let opts = RunOptions {
            trace: true,
            progress: None,
        };
        let r = simulate_with(&sc, ControllerKind::PiAdmittance, Some(&params), &opts)
            .expect("a safety stop, not a simulation error");
        let st = r.safety_stop.expect("a safety stop");
        assert!(!r.completed);
        assert!(!r.trace.t.is_empty(), "the trace up to the end is kept");
        match st.plant_diverged_at_s {
            Some(t) => {
                assert!(t >= st.t_s && !st.reaction_complete, "{st:?}");
                assert!(
                    (r.sim_time_s - t).abs() < 1e-2,
                    "{st:?}, ended at {}",
                    r.sim_time_s
                );
            }
            None => assert!(st.reaction_complete, "{st:?}"),
        }
    }
}
