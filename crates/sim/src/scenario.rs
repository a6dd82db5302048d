//! Scenario files: everything one simulated run needs (robot, rail, burrs, cutter, spindle,
//! feed, sensor, controller, plant, segments, seed, duration), as TOML with serde types.
//!
//! Unknown keys are errors (`deny_unknown_fields`); every number is range-checked after
//! parsing and an out-of-range value names the file, the key, the value and the allowed range.
//!
//! (Long because it is the whole scenario file's schema: every section's declaration and the
//! checks that tie sections together, in the one order that decides which error a file with
//! several is told first; about 350 lines are its tests.)

use railmill_control::ControllerKind;
use railmill_core::SpecError;
use railmill_core::spec::{Checker, Loaded, Presets};
use railmill_process::{NormalConvention, ProcessConfig, ProcessError};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The scenario presets embedded in the binary: the files under `presets/scenario/`.
pub const PRESETS: Presets = Presets {
    kind: "scenario",
    ext: "toml",
    list: &[
        (
            "paper-sim",
            include_str!("../../../presets/scenario/paper-sim.toml"),
        ),
        (
            "paper-experiment",
            include_str!("../../../presets/scenario/paper-experiment.toml"),
        ),
        (
            "full-blade",
            include_str!("../../../presets/scenario/full-blade.toml"),
        ),
    ],
};

/// What can be wrong with a scenario.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ScenarioError {
    #[error("unknown scenario `{name}` (built-in: {known}; or give a .toml file)")]
    UnknownPreset { name: String, known: String },
    #[error("{origin}: cannot read: {message}")]
    Io { origin: String, message: String },
    #[error("{origin}: {message}")]
    Parse { origin: String, message: String },
    /// A value outside its allowed range (railmill-core's one configuration error).
    #[error(transparent)]
    Spec(#[from] SpecError),
    #[error("{origin}: `{key}`: {message}")]
    Invalid {
        origin: String,
        key: String,
        message: String,
    },
}

/// One simulated run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name (the preset name for built-ins).
    pub name: String,
    /// One line for people.
    #[serde(default)]
    pub description: String,
    /// Seed of every random draw in the run (burr field, sensor noise).
    pub seed: u64,
    /// Cap on simulated time, s (the run also ends when the path is done).
    pub duration_s: f64,
    pub robot: RobotSection,
    pub rail: RailSection,
    /// The workpiece physics (railmill-process): the configuration `rail.edge` names with
    /// the scenario's `[process]` table merged over it, key by key (any key of a process file:
    /// `pass`, `blade`, `burr`, `edge_error`, `cutter`, `cut`, `contact`, `cosim`, …). The
    /// plant cuts its co-simulation contact (`cosim`, Section 5.2); the controller's cell facts
    /// (flutes, spindle speed, nominal feed `cut.feed_mm_s`) come from it. Its seed is the
    /// scenario's `seed` (a `process.seed` key is refused).
    #[serde(serialize_with = "serialize_process")]
    pub process: ProcessConfig,
    pub sensor: SensorSection,
    pub control: ControlSection,
    pub plant: PlantSection,
    #[serde(default)]
    pub trace: TraceSection,
    /// Named evaluation segments along the machined length.
    pub segments: Vec<Segment>,
}

/// The robot model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    /// Robot preset name or file (railmill-robot `RobotModel::load`).
    pub model: String,
}

railmill_core::params! {
    /// The workpiece: which rail the plant cuts, and where the tool starts.
    required pub struct RailSection in "rail", ranges(p: Scenario), error(ScenarioError) {
        /// The railmill-process configuration the scenario's `[process]` table is laid over: a
        /// rail preset (`paper-sim`, `paper-experiment`, `full-blade`) or a process `.toml` file (a
        /// relative path is looked up beside the scenario file first).
        pub edge: String, "" => |r: &Self, c: &Checker, _| match r.edge.is_empty() {
            true => Err(c.invalid("rail.edge", "must name a rail preset or a process file")),
            false => Ok(()),
        };
        /// Free-space approach before the edge begins, mm (the tool starts this far before it).
        pub approach_mm: f64, "mm", Range::Closed(0.0, 100.0);
    }
}

railmill_core::params! {
    /// Force/torque sensor: railmill-process's sensor chain (anti-alias filter at the physics
    /// step, sampling on its own grid, bias, drift, noise, quantisation, transport delay and its
    /// jitter). The keys after `bandwidth_hz` default to an ideal sensor (0).
    required pub struct SensorSection in "sensor", ranges(p: Scenario), error(ScenarioError) {
        /// Sample rate, Hz (≤ the control rate; samples are held between).
        pub rate_hz: f64, "Hz", Range::Closed(1.0, p.control.rate_hz),
            because "up to control.rate_hz";
        /// White-noise SD per force axis, N (added to each sample after the filter).
        pub noise_sd_n: f64, "N", Range::Closed(0.0, 100.0);
        /// Anti-alias low-pass of the sensor electronics (2nd-order Butterworth), Hz.
        pub bandwidth_hz: f64, "Hz", Range::Closed(1.0, 1.0e5);
        /// Quantisation step of each force axis, N (0: none).
        #[serde(default)]
        pub resolution_n: f64, "N", Range::Closed(0.0, 10.0);
        /// SD of the constant force bias drawn once per axis from the seed, N (the controller
        /// tares it; the metrics see it).
        #[serde(default)]
        pub bias_sd_n: f64, "N", Range::Closed(0.0, 100.0);
        /// Random-walk drift of the force bias, N/√s.
        #[serde(default)]
        pub drift_n_per_sqrt_s: f64, "N/√s", Range::Closed(0.0, 10.0);
        /// Transport delay from measurement to delivery to the controller (fieldbus, PC), ms.
        #[serde(default)]
        pub delay_ms: f64, "ms", Range::Closed(0.0, 1000.0);
        /// Spread of that delay, ms: each sample arrives `delay_ms + u·jitter_ms` after it was
        /// measured, u uniform on [0, 1) per sample (below one sample period).
        #[serde(default)]
        pub jitter_ms: f64, "ms", Range::Closed(0.0, 0.99 * (1e3 / p.sensor.rate_hz)),
            because concat!(
                "below one sample period (1000 / sensor.rate_hz ms), ",
                "so that samples stay in order"
            )
            => SensorSection::check_together;
    }
}

impl SensorSection {
    /// The railmill-process sensor configuration these keys set (torque channels ideal).
    pub fn config(&self) -> railmill_process::config::SensorConfig {
        railmill_process::config::SensorConfig {
            rate_hz: self.rate_hz,
            noise_force_n: self.noise_sd_n,
            noise_torque_nm: 0.0,
            bias_force_n: self.bias_sd_n,
            bias_torque_nm: 0.0,
            drift_force_n_sqrt_s: self.drift_n_per_sqrt_s,
            resolution_force_n: self.resolution_n,
            resolution_torque_nm: 0.0,
            delay_s: self.delay_ms * 1e-3,
            jitter_s: self.jitter_ms * 1e-3,
            cutoff_hz: self.bandwidth_hz,
        }
    }

    /// No combination that would make the sensor lose samples or deliver nothing in the run.
    fn check_together(&self, c: &Checker, sc: &Scenario) -> Result<(), ScenarioError> {
        let s = self;
        let period_ms = 1e3 / s.rate_hz;
        // the samples in flight (measured, not yet delivered) live in a fixed queue
        let in_flight = (railmill_process::config::SENSOR_QUEUE - 2) as f64;
        c.range_because(
            "sensor.delay_ms",
            s.delay_ms,
            (0.0, in_flight * period_ms - s.jitter_ms),
            format!(
                "the sensor holds at most {in_flight} samples in flight (sensor.rate_hz = {}, \
                 sensor.jitter_ms = {}); a longer delay would drop samples",
                s.rate_hz, s.jitter_ms
            ),
        )?;
        let latest_s = (s.delay_ms + s.jitter_ms) * 1e-3;
        if latest_s >= sc.duration_s {
            return Err(c.invalid(
                "sensor.delay_ms",
                format!(
                    "sensor.delay_ms + sensor.jitter_ms = {} ms is not shorter than duration_s = \
                     {} s: the sensor would deliver no sample in the run",
                    s.delay_ms + s.jitter_ms,
                    sc.duration_s
                ),
            ));
        }
        // a 2nd-order Butterworth settles (to 1 %) in about 5 time constants 1/(2π f_c)
        let settle_s = 5.0 / (std::f64::consts::TAU * s.bandwidth_hz);
        if settle_s >= sc.duration_s {
            return Err(c.invalid(
                "sensor.bandwidth_hz",
                format!(
                    "an anti-alias filter at {} Hz takes about {settle_s:.3} s to settle \
                     (5 / (2π·f_c)), not less than duration_s = {} s: the sensor would show \
                     nothing of the cut",
                    s.bandwidth_hz, sc.duration_s
                ),
            ));
        }
        Ok(())
    }
}

/// Controller and control rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlSection {
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// Default controller (in the file, a name of [`ControllerKind::ALL`]; another name is
    /// refused naming `control.controller` when the scenario is read).
    #[serde(deserialize_with = "controller_by_name")]
    pub controller: ControllerKind,
    /// Controller parameter preset name or file (railmill-control); `tuned` gives each
    /// controller its tuner output, the preset `tuned-<kind>` (`crate::run::params_name`).
    pub params: String,
}

railmill_core::params! {
    /// The simulated arm: servo, compliance, integrator. A bound and the keys a step check
    /// reads are checked before the keys they bound (`order`).
    required pub struct PlantSection in "plant", ranges(p: Scenario),
        order(
            substeps, arm_substeps, servo_bandwidth_hz, servo_damping_ratio,
            tool_stiffness_n_per_um, tool_modal_mass_kg, tool_damping_ratio,
            servo_stiffness_n_per_um, servo_integral_hz, interface, axis, structure,
        ),
        error(ScenarioError) {
        /// Physics sub-steps per control period (fixed step = control period / sub-steps): the
        /// tool body, its contact and the sensor filter run at this step.
        pub substeps: u32, "", Range::Closed(1.0, 1000.0);
        /// Arm-dynamics steps per control period (the 7-DOF forward dynamics with the servo);
        /// `substeps` must be a multiple of it.
        pub arm_substeps: u32, "", Range::Closed(1.0, p.plant.substeps as f64),
            because "up to plant.substeps" => |pl: &Self, c: &Checker, _| {
                match pl.substeps % pl.arm_substeps {
                    0 => Ok(()),
                    _ => Err(c.invalid(
                        "plant.arm_substeps",
                        format!(
                            "{} does not divide plant.substeps = {}",
                            pl.arm_substeps, pl.substeps
                        ),
                    )),
                }
            };
        /// Joint-servo bandwidth (PD on top of RNEA feed-forward), Hz.
        pub servo_bandwidth_hz: f64, "Hz", Range::Closed(0.5, 500.0);
        /// Joint-servo damping ratio.
        pub servo_damping_ratio: f64, "", Range::Closed(0.05, 5.0);
        /// Stiffness each joint's servo gives at the tool point, N/µm (K_p,i gets k·|J_i|² on top
        /// of M_ii ω²): the position loops of an industrial arm are stiff; the ~1 N/µm compliance
        /// at the tool is the structure's (`tool_stiffness_n_per_um`).
        pub servo_stiffness_n_per_um: f64, "N/µm", Range::Closed(0.0, 1000.0);
        /// Tool-point compliance of the arm, as a Cartesian spring between the rigid-arm tool point
        /// and the tool, N/µm.
        pub tool_stiffness_n_per_um: f64, "N/µm", Range::Closed(1e-3, 1e3);
        /// Modal mass of the tool on that spring, kg.
        pub tool_modal_mass_kg: f64, "kg", Range::Closed(1e-3, 1e3);
        /// Damping ratio of the tool mode.
        pub tool_damping_ratio: f64, "", Range::Closed(0.0, 5.0) => PlantSection::check_tool_step;
        /// Integral corner of the joint servos, Hz (K_i = K_p · 2π·this; 0 = no integral action).
        #[serde(default)]
        pub servo_integral_hz: f64, "Hz", Range::Closed(0.0, 100.0)
            => PlantSection::check_servo_step;
        /// The robot's position interface (default: one set-point per control period, no delay,
        /// no filter).
        #[serde(default)]
        pub interface: InterfaceSection, "" => |pl: &Self, c: &Checker, p| pl.interface.check(c, p);
        /// The linear axis as a real axis (default: an ideal axis on the arm's servo).
        #[serde(default)]
        pub axis: AxisSection, "" => |pl: &Self, c: &Checker, p| pl.axis.check(c, p);
        /// The arm's joint compliance and its structural mode (absent: a rigid arm).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub structure: Option<StructureSection>, "" => |pl: &Self, c: &Checker, p| {
            pl.structure.as_ref().map_or(Ok(()), |st| st.check(c, p))
        };
    }
}

impl PlantSection {
    /// The fastest mode (tool on its spring against the contact) must be resolved by the
    /// fixed step, and its damping kept accurate.
    fn check_tool_step(&self, c: &Checker, sc: &Scenario) -> Result<(), ScenarioError> {
        let (pl, p) = (self, &sc.process);
        // ω·h < 0.5 keeps the semi-implicit integrator accurate, not just stable.
        let k = (pl.tool_stiffness_n_per_um + p.cosim.normal_stiffness_n_per_um) * 1e6;
        let omega = (k / pl.tool_modal_mass_kg).sqrt();
        let h = 1.0 / (sc.control.rate_hz * pl.substeps as f64);
        if omega * h > 0.5 {
            return Err(c.invalid(
                "plant.substeps",
                format!(
                    "{} sub-steps of control.rate_hz = {} Hz give a step of {:.3e} s, too coarse \
                     for the tool mode ({:.0} Hz: plant.tool_stiffness_n_per_um + \
                     process.cosim.normal_stiffness_n_per_um on plant.tool_modal_mass_kg); need \
                     ω·h ≤ 0.5, i.e. at least {} sub-steps",
                    pl.substeps,
                    sc.control.rate_hz,
                    h,
                    omega / std::f64::consts::TAU,
                    (omega / (0.5 * sc.control.rate_hz)).ceil()
                ),
            ));
        }
        // Its damping is explicit in the symplectic Euler step (the tool's and the contact's):
        // the step is stable only for c·h/m < 2 (and ω²h² + 2c·h/m < 4); c·h/m ≤ 1 keeps it
        // accurate too. A damping ratio of 4 on a 3.5 N/µm tool at 5 kHz (c·h/m = 2.1, every
        // value in range) diverged in free space within 42 ms.
        let c_tool = 2.0
            * pl.tool_damping_ratio
            * (pl.tool_stiffness_n_per_um * 1e6 * pl.tool_modal_mass_kg).sqrt();
        let ch_m = (c_tool + p.cosim.normal_damping_n_s_per_m) * h / pl.tool_modal_mass_kg;
        if ch_m > 1.0 {
            return Err(c.invalid(
                "plant.substeps",
                format!(
                    "{} sub-steps of control.rate_hz = {} Hz give a step of {:.3e} s, too coarse \
                     for the tool's damping (plant.tool_damping_ratio = {} on \
                     plant.tool_stiffness_n_per_um and plant.tool_modal_mass_kg, plus \
                     process.cosim.normal_damping_n_s_per_m: c·h/m = {:.3}); need c·h/m ≤ 1, \
                     i.e. at least {} sub-steps",
                    pl.substeps,
                    sc.control.rate_hz,
                    h,
                    pl.tool_damping_ratio,
                    ch_m,
                    (ch_m * pl.substeps as f64).ceil()
                ),
            ));
        }
        Ok(())
    }

    /// The servo's integral action below half its bandwidth, and the joint servos' own mode
    /// resolved by the arm step (ω·h ≤ 0.5; the part a servo stiffness adds on the joint
    /// inertia is checked when the cell is built).
    fn check_servo_step(&self, c: &Checker, sc: &Scenario) -> Result<(), ScenarioError> {
        let pl = self;
        if pl.servo_integral_hz > 0.5 * pl.servo_bandwidth_hz {
            return Err(c.invalid(
                "plant.servo_integral_hz",
                format!(
                    "{} Hz is above half plant.servo_bandwidth_hz = {} Hz: the servo's \
                     integral action would destabilise its position loop",
                    pl.servo_integral_hz, pl.servo_bandwidth_hz
                ),
            ));
        }
        let h_arm = sc.physics_dt() * (pl.substeps / pl.arm_substeps.max(1)).max(1) as f64;
        let f_servo = pl.servo_bandwidth_hz.max(pl.axis.servo_bandwidth_hz);
        let need = (std::f64::consts::TAU * f_servo * h_arm / 0.5 * pl.arm_substeps as f64).ceil();
        if std::f64::consts::TAU * f_servo * h_arm > 0.5 {
            return Err(c.invalid(
                "plant.arm_substeps",
                format!(
                    "{} arm steps per control period are too coarse for a {f_servo} Hz joint \
                     servo (plant.servo_bandwidth_hz / plant.axis.servo_bandwidth_hz): need \
                     ω·h ≤ 0.5, at least {need} (and plant.substeps a multiple of it)",
                    pl.arm_substeps
                ),
            ));
        }
        Ok(())
    }
}

/// The set-point filter of a robot's position interface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum FilterKind {
    /// Set-points pass unchanged.
    #[default]
    None,
    /// First-order low-pass of time constant `filter_ms`.
    FirstOrder,
    /// Moving average over `filter_ms` (a whole number of interface cycles).
    MovingAverage,
}

railmill_core::params! {
    /// `[plant.interface]`: what happens to a joint set-point between the controller and the
    /// servos (docs/plant.md, "Robot interface"). Its keys are all given when the table is;
    /// without the table, [`InterfaceSection::default`].
    required pub struct InterfaceSection in "plant.interface", ranges(p: Scenario),
        error(ScenarioError) {
        /// Interface cycle, ms (0 = the control period). A whole number of physics steps and at
        /// least the control period.
        pub cycle_ms: f64, "ms", Range::Closed(0.0, 100.0) => InterfaceSection::check_cycle;
        /// Transport delay in whole interface cycles.
        pub delay_cycles: u32, "",
            Range::Closed(0.0, crate::interface::MAX_DELAY_CYCLES as f64);
        /// Set-point filter.
        pub filter: FilterKind, "";
        /// Filter time constant (first-order) or window (moving average), ms.
        pub filter_ms: f64, "ms", Range::Closed(0.0, 1000.0) => InterfaceSection::check_filter;
    }
}

impl Default for InterfaceSection {
    fn default() -> Self {
        Self {
            cycle_ms: 0.0,
            delay_cycles: 0,
            filter: FilterKind::None,
            filter_ms: 0.0,
        }
    }
}

impl InterfaceSection {
    /// The interface cycle is a whole number of physics steps and of control periods.
    fn check_cycle(&self, c: &Checker, sc: &Scenario) -> Result<(), ScenarioError> {
        let (h, dt) = (sc.physics_dt(), sc.control_dt());
        let cycle = sc.interface_cycle_s();
        let steps = cycle / h;
        if (steps - steps.round()).abs() > 1e-6 * steps || cycle < dt * (1.0 - 1e-9) {
            return Err(c.invalid(
                "plant.interface.cycle_ms",
                format!(
                    "{} ms must be a whole number of control periods (control.rate_hz = {} Hz: \
                     {} ms) so that the interface samples the controller's set-points on its grid",
                    cycle * 1e3,
                    sc.control.rate_hz,
                    dt * 1e3
                ),
            ));
        }
        let per_dt = cycle / dt;
        if (per_dt - per_dt.round()).abs() > 1e-6 * per_dt {
            return Err(c.invalid(
                "plant.interface.cycle_ms",
                format!(
                    "{} ms is not a whole number of control periods (control.rate_hz = {} Hz: {} ms)",
                    cycle * 1e3,
                    sc.control.rate_hz,
                    dt * 1e3
                ),
            ));
        }
        Ok(())
    }

    /// The set-point filter is shorter than the pass and fits its kind.
    fn check_filter(&self, c: &Checker, sc: &Scenario) -> Result<(), ScenarioError> {
        let itf = self;
        let cycle = sc.interface_cycle_s();
        let pass_s = sc.nominal_time_s();
        if itf.filter_ms * 1e-3 >= pass_s {
            return Err(c.invalid(
                "plant.interface.filter_ms",
                format!(
                    "a {} ms set-point filter is longer than the {pass_s:.3} s pass: the robot \
                     would never reach the path",
                    itf.filter_ms
                ),
            ));
        }
        match itf.filter {
            FilterKind::None => {}
            FilterKind::FirstOrder => {
                if itf.filter_ms <= 0.0 {
                    return Err(c.invalid(
                        "plant.interface.filter_ms",
                        "a first-order set-point filter needs a time constant above 0 ms",
                    ));
                }
            }
            FilterKind::MovingAverage => {
                let n = itf.filter_ms * 1e-3 / cycle;
                if n < 1.0 - 1e-9
                    || (n - n.round()).abs() > 1e-6 * n
                    || n.round() as usize > crate::interface::MAX_AVERAGE_CYCLES
                {
                    return Err(c.invalid(
                        "plant.interface.filter_ms",
                        format!(
                            "a moving average spans a whole number of interface cycles \
                             ({} ms), 1..={}: {} ms is not",
                            cycle * 1e3,
                            crate::interface::MAX_AVERAGE_CYCLES,
                            itf.filter_ms
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// What a key needs that is above 0 when another one is: `key` above 0 once `on` is.
fn needs_above_zero(
    c: &Checker,
    on: bool,
    v: f64,
    key: &str,
    message: &str,
) -> Result<(), ScenarioError> {
    match on && v <= 0.0 {
        true => Err(c.invalid(key, message)),
        false => Ok(()),
    }
}

railmill_core::params! {
    /// `[plant.axis]`: the linear motor axis (joint 1) as a real axis.
    pub struct AxisSection in "plant.axis", ranges(p: Scenario), error(ScenarioError) {
        /// Position-servo bandwidth of the axis, Hz (0 = `plant.servo_bandwidth_hz`).
        pub servo_bandwidth_hz: f64 = 0.0, "Hz", Range::Closed(0.0, 500.0);
        /// Coulomb friction of the carriage, N.
        pub coulomb_n: f64 = 0.0, "N", Range::Closed(0.0, 5000.0);
        /// Viscous friction, N·s/m.
        pub viscous_n_s_per_m: f64 = 0.0, "N·s/m", Range::Closed(0.0, 1e5);
        /// Speed over which the Coulomb friction changes sign, mm/s (0 = 1 mm/s).
        pub friction_speed_mm_s: f64 = 0.0, "mm/s", Range::Closed(0.0, 100.0);
        /// Linear-motor force ripple amplitude, N.
        pub ripple_n: f64 = 0.0, "N", Range::Closed(0.0, 5000.0);
        /// Pole pitch of the linear motor, mm (the ripple's period).
        pub pole_pitch_mm: f64 = 0.0, "mm", Range::Closed(0.0, 1000.0)
            => |ax: &Self, c: &Checker, _| needs_above_zero(
                c, ax.ripple_n > 0.0, ax.pole_pitch_mm, "plant.axis.pole_pitch_mm",
                "a force ripple (plant.axis.ripple_n > 0) needs the motor's pole pitch above 0",
            );
        /// Guide straightness error amplitude (sideways), µm.
        pub straightness_um: f64 = 0.0, "µm", Range::Closed(0.0, 1000.0);
        /// Wavelength of the straightness error along the axis, mm.
        pub straightness_wavelength_mm: f64 = 0.0, "mm", Range::Closed(0.0, 1e5)
            => |ax: &Self, c: &Checker, _| needs_above_zero(
                c, ax.straightness_um > 0.0, ax.straightness_wavelength_mm,
                "plant.axis.straightness_wavelength_mm",
                "a straightness error (plant.axis.straightness_um > 0) needs a wavelength above 0",
            );
    }
}

railmill_core::params! {
    /// `[plant.structure]`: joint stiffnesses (posture-dependent tool compliance J K_θ⁻¹ Jᵀ) and
    /// the structural mode's modal mass and damping.
    required pub struct StructureSection in "plant.structure", ranges(p: Scenario),
        error(ScenarioError) {
        /// Stiffness of each joint, axis first: N/µm for the linear axis, then MN·m/rad for the
        /// six revolute joints (7 values, each in 0.001..=10000).
        pub joint_stiffness: Vec<f64>, "" => |st: &Self, c: &Checker, _| {
            if st.joint_stiffness.len() != 7 {
                return Err(c.invalid(
                    "plant.structure.joint_stiffness",
                    format!(
                        "needs 7 values (the axis in N/µm, then six joints in MN·m/rad), got {}",
                        st.joint_stiffness.len()
                    ),
                ));
            }
            let range = Range::Closed(1e-3, 1e4);
            Ok(st.joint_stiffness.check_value(c, "plant.structure.joint_stiffness", range, None)?)
        };
        /// Modal mass of the structural mode at the tool point, kg.
        pub modal_mass_kg: f64, "kg", Range::Closed(0.1, 1e4);
        /// Damping ratio of the structural mode.
        pub damping_ratio: f64, "", Range::Closed(0.0, 1.0);
    }
}

railmill_core::params! {
    /// Trace recording for CSV files and figures (without the table: 100 Hz).
    required pub struct TraceSection in "trace", ranges(p: Scenario), error(ScenarioError) {
        /// Trace rate, Hz (0 = no trace), at most [`MAX_TRACE_SAMPLES`] over the run.
        pub rate_hz: f64, "Hz", Range::Closed(0.0, p.control.rate_hz),
            because "up to control.rate_hz" => |t: &Self, c: &Checker, sc: &Scenario| {
                // The run reserves and fills the trace in memory.
                let cap = MAX_TRACE_SAMPLES / sc.duration_s;
                match t.rate_hz > 0.0 && t.rate_hz > cap {
                    true => Err(ScenarioError::Spec(c.outside(
                        "trace.rate_hz",
                        t.rate_hz,
                        format_args!(
                            "0..={cap}: at most {MAX_TRACE_SAMPLES} trace samples over \
                             duration_s = {} s",
                            sc.duration_s
                        ),
                    ))),
                    false => Ok(()),
                }
            };
    }
}

impl Default for TraceSection {
    fn default() -> Self {
        Self { rate_hz: 100.0 }
    }
}

/// A named evaluation window along the machined length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    pub name: String,
    pub from_mm: f64,
    pub to_mm: f64,
}

/// Most trace samples a run may record (`duration_s · trace.rate_hz`): 13 columns of f64, so
/// 5·10⁶ samples are 520 MB (the full-blade preset records 3·10⁵).
pub const MAX_TRACE_SAMPLES: f64 = 5.0e6;

/// `control.controller` from its name (a string, as the scenario file writes it).
fn controller_by_name<'de, D: serde::Deserializer<'de>>(d: D) -> Result<ControllerKind, D::Error> {
    String::deserialize(d)?
        .parse()
        .map_err(serde::de::Error::custom)
}

/// `control.controller` in a scenario's TOML is a controller's name: anything else (a string
/// that names none) is refused naming the key, the value and the names allowed, before the
/// value is parsed into its [`ControllerKind`].
fn check_controller(value: &toml::Value, origin: &str) -> Result<(), ScenarioError> {
    let name = value
        .get("control")
        .and_then(|c| c.get("controller"))
        .and_then(toml::Value::as_str);
    match name {
        Some(n) if n.parse::<ControllerKind>().is_err() => Err(ScenarioError::Invalid {
            origin: origin.to_string(),
            key: "control.controller".into(),
            message: format!(
                "`{n}` is not one of {}",
                ControllerKind::ALL.map(ControllerKind::name).join(", ")
            ),
        }),
        _ => Ok(()),
    }
}

/// The scenario's errors that are not a value outside a range: a key whose value does not fit
/// (an unknown controller, a plant step too coarse for the scenario's rates).
trait Invalid {
    fn invalid(&self, key: &str, message: impl Into<String>) -> ScenarioError;
}

impl Invalid for Checker<'_> {
    fn invalid(&self, key: &str, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            origin: self.origin().to_string(),
            key: key.to_string(),
            message: message.into(),
        }
    }
}

impl Scenario {
    /// A built-in scenario by name.
    pub fn preset(name: &str) -> Result<Self, ScenarioError> {
        match PRESETS.get(name) {
            Some(text) => Self::from_toml_str(text, &PRESETS.path(name)),
            None => Err(ScenarioError::UnknownPreset {
                name: name.to_string(),
                known: PRESETS.names().join(", "),
            }),
        }
    }

    /// A preset name, or a path to a scenario file (railmill-core's one rule,
    /// [`Presets::load`]).
    pub fn load(name_or_path: &str) -> Result<Self, ScenarioError> {
        match PRESETS.load(name_or_path) {
            Ok(Loaded::Preset(n, _)) => Self::preset(n),
            Ok(Loaded::File(text)) => Self::from_toml_str(&text, name_or_path),
            Err(e) if e.is_unknown_name() => Err(ScenarioError::UnknownPreset {
                name: e.name,
                known: e.presets,
            }),
            Err(e) => Err(ScenarioError::Io {
                origin: e.name,
                message: e.source.to_string(),
            }),
        }
    }

    /// Parse and validate; `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let value: toml::Value = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            origin: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        Self::from_toml_value(value, origin)
    }

    /// Parse from an already-edited TOML value (used by `sweep`).
    pub fn from_toml_value(mut value: toml::Value, origin: &str) -> Result<Self, ScenarioError> {
        let cut_stretches = resolve_process(&mut value, origin)?;
        check_controller(&value, origin)?;
        let mut s: Scenario =
            value
                .try_into()
                .map_err(|e: toml::de::Error| ScenarioError::Parse {
                    origin: origin.to_string(),
                    message: e.to_string().trim_end().to_string(),
                })?;
        if cut_stretches {
            let mm = s.length_mm();
            cut_rail_stretches(&mut s.process.pass, mm);
        }
        // a relative controller file is taken from the scenario file's folder when it is there
        // (as rail.edge is)
        if s.control.params.ends_with(".toml")
            && let Some(p) = beside_scenario(origin, &s.control.params)
        {
            s.control.params = p.to_string_lossy().into_owned();
        }
        s.validate(origin)?;
        Ok(s)
    }

    /// The largest seed a scenario file can hold (a TOML integer is an i64).
    pub const MAX_SEED: u64 = i64::MAX as u64;

    /// The scenario with seed `seed` ([`Self::set_seed`]), refused with a range error naming
    /// `seed` and `origin` above [`Self::MAX_SEED`], which no scenario file can hold: for
    /// seeds from outside (the Python package's `seed=`).
    pub fn with_seed(&self, seed: u64, origin: &str) -> Result<Self, ScenarioError> {
        if seed > Self::MAX_SEED {
            return Err(ScenarioError::Spec(railmill_core::SpecError {
                origin: origin.to_string(),
                key: "seed".into(),
                value: seed.to_string(),
                range: format!("0..={}", Self::MAX_SEED),
            }));
        }
        let mut s = self.clone();
        s.set_seed(seed);
        Ok(s)
    }

    /// The scenario as TOML text.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises")
    }

    /// The robot interface's cycle, s (the control period when `plant.interface.cycle_ms` is 0).
    pub fn interface_cycle_s(&self) -> f64 {
        if self.plant.interface.cycle_ms > 0.0 {
            self.plant.interface.cycle_ms * 1e-3
        } else {
            self.control_dt()
        }
    }

    /// Every key against its declared range, section by section in the order a run reads
    /// them (a key that bounds another first), with the checks that tie keys together in
    /// their place; the first error is reported.
    pub fn validate(&self, origin: &str) -> Result<(), ScenarioError> {
        let c = Checker::new(origin);
        c.range("duration_s", self.duration_s, 0.01, 1.0e5)?;
        if self.robot.model.is_empty() {
            return Err(c.invalid("robot.model", "must name a robot preset or file"));
        }
        self.rail.check(&c, self)?;
        self.validate_process(&c)?;
        c.range("control.rate_hz", self.control.rate_hz, 50.0, 20_000.0)?;
        self.sensor.check(&c, self)?;
        self.plant.check(&c, self)?;
        self.validate_physics_step(&c)?;
        self.trace.check(&c, self)?;
        self.validate_segments(&c)?;
        // The controller's parameters with the facts the scenario sets in them: a combination
        // they refuse (a nominal feed above the safety's feed limit, …) is a scenario error at
        // load, not a failure to build the cell.
        crate::run::control_params(self).map_err(|e| {
            c.invalid(
                "control.params",
                format!(
                    "{e} (the scenario sets loop.dt_s from control.rate_hz, loop.sensor_period_s \
                     from sensor.rate_hz, and tangential.flutes, .spindle_rpm and \
                     .feed_nominal_mm_s from process.cutter.flutes, process.cut.spindle_rpm and \
                     process.cut.feed_mm_s)"
                ),
            )
        })?;
        Ok(())
    }

    /// The process configuration as a process file checks it, and what the simulated cell
    /// needs of it: material in the pass, a horizontal edge normal.
    fn validate_process(&self, c: &Checker) -> Result<(), ScenarioError> {
        let (p, origin) = (&self.process, c.origin());
        p.validate(origin).map_err(|e| process_error(origin, e))?;
        if -p.pass.blade_start_mm >= p.pass.length_mm {
            return Err(c.invalid(
                "process.pass.blade_start_mm",
                format!(
                    "the blade tip lies {} mm into a {} mm pass: there is no material to cut",
                    -p.pass.blade_start_mm, p.pass.length_mm
                ),
            ));
        }
        if p.placement.normal != NormalConvention::Horizontal {
            return Err(c.invalid(
                "process.placement.normal",
                "the simulated cell needs `horizontal` (a vertical cutter axis, n horizontal)",
            ));
        }
        Ok(())
    }

    /// What runs at the physics step: the sensor's anti-alias filter below its Nyquist
    /// frequency (at or above it the filter is not built: the signal passed unfiltered,
    /// without a word), and the tooth forces, which resolve the tooth period with the step and
    /// keep the tool's displacement over one period in a fixed history.
    fn validate_physics_step(&self, c: &Checker) -> Result<(), ScenarioError> {
        let (pl, p) = (&self.plant, &self.process);
        let nyquist = 0.5 / self.physics_dt();
        if self.sensor.bandwidth_hz >= nyquist {
            return Err(ScenarioError::Spec(c.outside(
                "sensor.bandwidth_hz",
                self.sensor.bandwidth_hz,
                format_args!(
                    "1 ≤ x < {nyquist}: below the physics step's Nyquist frequency \
                     (control.rate_hz = {} × plant.substeps = {}, halved)",
                    self.control.rate_hz, pl.substeps
                ),
            )));
        }
        if p.cosim.tooth_forces {
            railmill_process::ToothForces::new(p, self.physics_dt(), "plant.substeps").map_err(
                |e| match e {
                    ProcessError::Inconsistent { key, message, .. } => c.invalid(
                        &key,
                        format!(
                            "{message} (control.rate_hz = {} Hz × plant.substeps = {})",
                            self.control.rate_hz, pl.substeps
                        ),
                    ),
                    other => process_error(c.origin(), other),
                },
            )?;
        }
        Ok(())
    }

    /// The evaluation segments: at least one, named uniquely, each within the pass.
    fn validate_segments(&self, c: &Checker) -> Result<(), ScenarioError> {
        if self.segments.is_empty() {
            return Err(c.invalid(
                "segments",
                format!(
                    "at least one segment is needed within the pass (process.pass.length_mm = {})",
                    self.length_mm()
                ),
            ));
        }
        for (i, sg) in self.segments.iter().enumerate() {
            let key = format!("segments[{i}]");
            if sg.name.trim().is_empty() {
                return Err(c.invalid(&format!("{key}.name"), "must not be empty"));
            }
            if let Some(j) = self.segments[..i].iter().position(|g| g.name == sg.name) {
                return Err(c.invalid(
                    &format!("{key}.name"),
                    format!(
                        "`{}` is already the name of segments[{j}] (the results are keyed by \
                         segment name; evaluation windows may overlap, names may not repeat)",
                        sg.name
                    ),
                ));
            }
            c.range_because(
                &format!("{key}.from_mm"),
                sg.from_mm,
                (0.0, self.length_mm()),
                "within the pass, process.pass.length_mm",
            )?;
            c.range_because(
                &format!("{key}.to_mm"),
                sg.to_mm,
                (sg.from_mm, self.length_mm()),
                "from its from_mm to process.pass.length_mm",
            )?;
            if sg.to_mm <= sg.from_mm {
                return Err(c.invalid(&format!("{key}.to_mm"), "must be greater than from_mm"));
            }
        }
        Ok(())
    }

    /// Control period, s.
    pub fn control_dt(&self) -> f64 {
        1.0 / self.control.rate_hz
    }

    /// Physics step, s.
    pub fn physics_dt(&self) -> f64 {
        self.control_dt() / self.plant.substeps as f64
    }

    /// Machining time at the nominal feed, s.
    pub fn nominal_time_s(&self) -> f64 {
        (self.length_mm() + self.rail.approach_mm) / self.feed_mm_s()
    }

    /// Machined length (the process pass), mm.
    pub fn length_mm(&self) -> f64 {
        self.process.pass.length_mm
    }

    /// Set the seed of every random draw of the run: the sensor's and the process's (burr
    /// field, edge error), as a file with this `seed` reads.
    pub fn set_seed(&mut self, seed: u64) {
        self.seed = seed;
        self.process.seed = seed;
    }

    /// Set the machined length, mm: the process pass, with the rail's own named stretches
    /// (`process.pass.segments`) and the scenario's evaluation `segments` cut to it (those
    /// that start beyond it dropped, the others ended at it).
    pub fn set_length_mm(&mut self, mm: f64) {
        self.process.pass.length_mm = mm;
        cut_rail_stretches(&mut self.process.pass, mm);
        self.segments.retain(|g| g.from_mm < mm);
        for g in &mut self.segments {
            g.to_mm = g.to_mm.min(mm);
        }
    }

    /// Nominal (initial) feed speed V, mm/s (`process.cut.feed_mm_s`).
    pub fn feed_mm_s(&self) -> f64 {
        self.process.cut.feed_mm_s
    }
}

/// Lay the scenario's `[process]` table over the process configuration `rail.edge` names
/// (tables merged key by key, every other value replaced), seed it with the scenario's
/// `seed`, and check it as a process configuration, so that errors name `process.*` keys.
/// Returns whether the scenario set the pass length without the rail's named stretches (which
/// are then to be cut to it).
fn resolve_process(value: &mut toml::Value, origin: &str) -> Result<bool, ScenarioError> {
    let parse = |message: String| ScenarioError::Parse {
        origin: origin.to_string(),
        message,
    };
    let table = value
        .as_table_mut()
        .ok_or_else(|| parse("a scenario is a TOML table".into()))?;
    let edge = table
        .get("rail")
        .and_then(|r| r.get("edge"))
        .and_then(|e| e.as_str())
        .ok_or_else(|| parse("missing `rail.edge` (a rail preset or a process file)".into()))?
        .to_string();
    // railmill-core's one rule, with a relative path taken from the scenario file's folder
    // when it is there
    let rails = railmill_process::config::PRESETS;
    let at = match beside_scenario(origin, &edge) {
        Some(p) if rails.get(&edge).is_none() => p.to_string_lossy().into_owned(),
        _ => edge.clone(),
    };
    let base_text = match rails.load(&at) {
        Ok(l) => l.text().to_string(),
        Err(e) if e.is_unknown_name() => {
            return Err(ScenarioError::Invalid {
                origin: origin.to_string(),
                key: "rail.edge".into(),
                message: railmill_process::ProcessError::UnknownPreset {
                    name: e.name,
                    known: e.presets,
                }
                .to_string(),
            });
        }
        Err(e) => {
            return Err(ScenarioError::Io {
                origin: format!("{origin}: rail.edge `{at}`"),
                message: e.source.to_string(),
            });
        }
    };
    let mut base: toml::Value = toml::from_str(&base_text)
        .map_err(|e| parse(format!("rail.edge `{edge}`: {}", e.to_string().trim_end())))?;
    let overlay = match table.remove("process") {
        None => toml::Value::Table(toml::Table::new()),
        Some(v @ toml::Value::Table(_)) => v,
        Some(_) => return Err(parse("`process` must be a table".into())),
    };
    if overlay.get("seed").is_some() {
        return Err(ScenarioError::Invalid {
            origin: origin.to_string(),
            key: "process.seed".into(),
            message: "the scenario's top-level `seed` seeds the process; remove this key".into(),
        });
    }
    // A scenario that sets the pass length and not the rail's named stretches gets them cut to
    // its length (they are the rail's, not the scenario's evaluation segments).
    let cut_stretches = overlay
        .get("pass")
        .is_some_and(|p| p.get("length_mm").is_some() && p.get("segments").is_none());
    // the rail's own values of the keys the simulated cell sets itself (None: a rail that does
    // not parse, which is reported below)
    let rail: Option<ProcessConfig> = base.clone().try_into().ok();
    merge(&mut base, overlay);
    let seed = table
        .get("seed")
        .cloned()
        .ok_or_else(|| parse("missing `seed`".into()))?;
    let base_table = base.as_table_mut().expect("a process file is a table");
    base_table.insert("seed".into(), seed);
    // Check it alone first, so that a wrong key is reported as a process key.
    let merged: ProcessConfig = base.clone().try_into().map_err(|e: toml::de::Error| {
        parse(format!(
            "[process] over rail `{edge}`: {}",
            e.to_string().trim_end()
        ))
    })?;
    // Keys the simulated cell replaces: a scenario that changes them would be ignored without
    // a word (a scenario written back by `to_toml_string` carries the rail's values, which pass).
    if let Some(rail) = rail {
        if merged.sensor != rail.sensor {
            return Err(ScenarioError::Invalid {
                origin: origin.to_string(),
                key: "process.sensor".into(),
                message: "the simulated cell's sensor is the scenario's [sensor] table; \
                          process.sensor (the open-loop check's sensor model) would be ignored: \
                          set it in the rail file for `railmill process forces`"
                    .into(),
            });
        }
        if let Some(key) = full_model_key_changed(&rail, &merged, merged.cosim.tooth_forces) {
            return Err(ScenarioError::Invalid {
                origin: origin.to_string(),
                key: format!("process.{key}"),
                message: if TOOTH_MODEL_KEYS.iter().any(|k| key.starts_with(k)) {
                    "a key the co-simulation contact reads only with its tooth forces on \
                     (process.cosim.tooth_forces = true); without them the simulated cell cuts \
                     the tooth-averaged contact of Section 5.2 and this value would be ignored"
                        .into()
                } else {
                    "a key of the full process model (`railmill process forces`): the \
                     simulated cell cuts the co-simulation contact (Section 5.2: penalty \
                     normal force, Eq. 11 with process.cosim.k_f), which does not use it, so \
                     it would be ignored; set it in a rail file, or use process.cosim.*"
                        .into()
                },
            });
        }
        if merged.placement.origin_m != rail.placement.origin_m {
            return Err(ScenarioError::Invalid {
                origin: origin.to_string(),
                key: "process.placement.origin_m".into(),
                message: "the simulated cell lays the rail from the robot's home tool point \
                          (rail.approach_mm ahead of it); this value would be ignored"
                    .into(),
            });
        }
    }
    table.insert("process".into(), base);
    Ok(cut_stretches)
}

/// The keys of a process file that only the full model (`MillingProcess::step`) reads and the
/// simulated cell's co-simulation contact (`CosimContact`) does not: the law and its
/// coefficients, the fin's root, the cutter's helix and run-out, the hardness, the edge yield
/// and flank friction, the removed-material grid, the nominal chamfer. (A prefix stands for
/// every key under it.) With `process.cosim.tooth_forces` the contact reads those of
/// [`TOOTH_MODEL_KEYS`] as well.
const FULL_MODEL_ONLY: &[&str] = &[
    "cut.law",
    "cut.chamfer_leg_mm",
    "cut.chamfer_min_mm",
    "burr.root_mean_mm",
    "burr.root_sd_mm",
    "burr.root_min_mm",
    "burr.root_max_mm",
    "cutter.helix_deg",
    "cutter.runout_um",
    "cutter.runout_phase_deg",
    "cutter.mode",
    "material",
    "empirical.k_f",
    "empirical.c_t",
    "empirical.c_n",
    "empirical.c_b",
    "mechanistic",
    "contact.k_edge_n_mm",
    "contact.k_edge_per_width_n_mm2",
    "contact.c_edge_n_s_mm",
    "contact.mu",
    "contact.v_reg_mm_s",
    "contact.viscous_n_s_mm",
    "pass.grid_mm",
];

/// The keys of [`FULL_MODEL_ONLY`] the co-simulation contact's tooth forces read
/// (`railmill_process::ToothForces`: the cutter's helix, run-out and milling mode, the
/// mechanistic law's coefficients).
const TOOTH_MODEL_KEYS: &[&str] = &[
    "cutter.helix_deg",
    "cutter.runout_um",
    "cutter.runout_phase_deg",
    "cutter.mode",
    "mechanistic",
];

/// The first key of [`FULL_MODEL_ONLY`] (dotted, down to the value) whose value differs
/// between the rail and the rail with the scenario's `[process]` laid over it; with `teeth`
/// (tooth forces on), the keys of [`TOOTH_MODEL_KEYS`] are read and may change.
fn full_model_key_changed(
    rail: &ProcessConfig,
    merged: &ProcessConfig,
    teeth: bool,
) -> Option<String> {
    fn at<'a>(v: &'a toml::Value, key: &str) -> Option<&'a toml::Value> {
        key.split('.').try_fold(v, |v, part| v.get(part))
    }
    fn first_difference(a: &toml::Value, b: &toml::Value, key: &str) -> Option<String> {
        match (a, b) {
            (toml::Value::Table(ta), toml::Value::Table(tb)) => {
                ta.iter().find_map(|(k, va)| match tb.get(k) {
                    Some(vb) => first_difference(va, vb, &format!("{key}.{k}")),
                    None => Some(format!("{key}.{k}")),
                })
            }
            _ => (a != b).then(|| key.to_string()),
        }
    }
    let (r, m) = (
        toml::Value::try_from(rail).ok()?,
        toml::Value::try_from(merged).ok()?,
    );
    FULL_MODEL_ONLY
        .iter()
        .filter(|key| !(teeth && TOOTH_MODEL_KEYS.contains(key)))
        .find_map(|key| match (at(&r, key), at(&m, key)) {
            (Some(a), Some(b)) => first_difference(a, b, key),
            (None, None) => None,
            _ => Some(key.to_string()),
        })
}

/// A relative file named in the scenario file `origin`, found in that file's folder (None when
/// the name is absolute or no such file is there: it is then taken as given, from the working
/// directory).
fn beside_scenario(origin: &str, name: &str) -> Option<std::path::PathBuf> {
    let name = std::path::Path::new(name);
    std::path::Path::new(origin)
        .parent()
        .map(|d| d.join(name))
        .filter(|p| name.is_relative() && p.is_file())
}

/// Cut the rail's named stretches to a pass of `mm`: those that start beyond it are dropped,
/// the others end at it.
fn cut_rail_stretches(pass: &mut railmill_process::config::PassConfig, mm: f64) {
    pass.segments.retain(|g| g.from_mm < mm);
    for g in &mut pass.segments {
        g.to_mm = g.to_mm.min(mm);
    }
}

/// Merge `over` into `base`: tables key by key, recursively; any other value replaces.
fn merge(base: &mut toml::Value, over: toml::Value) {
    match (base, over) {
        (toml::Value::Table(b), toml::Value::Table(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

/// A process error as a scenario error whose key is the scenario's (`process.*`).
fn process_error(origin: &str, e: ProcessError) -> ScenarioError {
    match e {
        ProcessError::Spec(e) => ScenarioError::Spec(SpecError {
            origin: origin.to_string(),
            key: format!("process.{}", e.key),
            ..e
        }),
        ProcessError::Inconsistent { key, message, .. } => ScenarioError::Invalid {
            origin: origin.to_string(),
            key: format!("process.{key}"),
            message,
        },
        other => ScenarioError::Invalid {
            origin: origin.to_string(),
            key: "process".into(),
            message: other.to_string(),
        },
    }
}

/// The process table as it is written back: everything but the seed (the scenario's own
/// `seed` is the one that counts).
fn serialize_process<S: serde::Serializer>(p: &ProcessConfig, ser: S) -> Result<S::Ok, S::Error> {
    let mut v = toml::Value::try_from(p).map_err(serde::ser::Error::custom)?;
    if let Some(t) = v.as_table_mut() {
        t.remove("seed");
    }
    v.serialize(ser)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seed_set_is_the_scenario_a_file_with_that_seed_reads() {
        for name in ["paper-sim", "paper-experiment"] {
            let s = Scenario::preset(name).unwrap();
            let mut v = toml::Value::try_from(&s).unwrap();
            v.as_table_mut()
                .unwrap()
                .insert("seed".into(), toml::Value::Integer(7));
            let read = Scenario::from_toml_value(v, "test").unwrap();
            let seeded = s.with_seed(7, "test").unwrap();
            assert_eq!(seeded, read, "{name}");
            assert_eq!((seeded.seed, seeded.process.seed), (7, 7));
            assert_ne!(seeded, s);
        }
        let s = Scenario::preset("paper-sim").unwrap();
        assert!(s.with_seed(Scenario::MAX_SEED, "x").is_ok());
        let e = s.with_seed(Scenario::MAX_SEED + 1, "x").unwrap_err();
        assert!(
            matches!(&e, ScenarioError::Spec(railmill_core::SpecError { key, .. }) if key == "seed"),
            "{e}"
        );
    }

    #[test]
    fn presets_parse_and_validate() {
        for (name, _) in PRESETS.list {
            let s = Scenario::preset(name).unwrap();
            assert_eq!(s.name, *name);
        }
        let s = Scenario::preset("paper-sim").unwrap();
        assert_eq!(s.length_mm(), 2098.0);
        assert_eq!(s.feed_mm_s(), 5.0);
        assert_eq!(s.process.seed, s.seed, "the scenario seeds the process");
        assert_eq!(s.control.rate_hz, 1000.0);
        let names: Vec<_> = s
            .segments
            .iter()
            .map(|g| (g.name.as_str(), g.from_mm, g.to_mm))
            .collect();
        assert_eq!(
            names,
            vec![("A", 0.0, 60.0), ("B", 60.0, 250.0), ("C", 250.0, 2098.0)]
        );
        let e = Scenario::preset("paper-experiment").unwrap();
        assert_eq!(e.length_mm(), 1000.0);
        assert_eq!(e.sensor.rate_hz, 100.0);
        let names: Vec<_> = e.segments.iter().map(|g| g.name.as_str()).collect();
        assert_eq!(names, vec!["X", "Y", "Z"]);
    }

    #[test]
    fn unknown_key_is_named() {
        // the paper-sim preset with one edit, and the message it is refused with
        let refused = |from: &str, to: &str| {
            let text = PRESETS.list[0].1.replace(from, to);
            assert_ne!(text, PRESETS.list[0].1, "the edit `{from}` applies");
            Scenario::from_toml_str(&text, "my.toml")
                .unwrap_err()
                .to_string()
        };
        let msg = refused("[sensor]", "[sensor]\nspeed_mm_s = 3");
        assert!(
            msg.contains("my.toml") && msg.contains("speed_mm_s"),
            "{msg}"
        );
        // a wrong key in the process overlay is named as a process key
        let msg = refused("[process.cosim]", "[process.cosim]\nstifness = 3");
        assert!(
            msg.contains("my.toml") && msg.contains("[process]") && msg.contains("stifness"),
            "{msg}"
        );
        let msg = refused("[process.cosim]", "[process]\nseed = 4\n[process.cosim]");
        assert!(msg.contains("process.seed"), "{msg}");
    }

    #[test]
    fn the_process_overlay_is_laid_over_the_rail_preset() {
        let s = Scenario::preset("paper-sim").unwrap();
        let rail = ProcessConfig::preset(&s.rail.edge).unwrap();
        // keys the scenario sets
        assert_eq!(s.process.placement.normal, NormalConvention::Horizontal);
        assert_ne!(rail.placement.normal, s.process.placement.normal);
        // keys it leaves: the rail's own
        assert_eq!(s.process.blade, rail.blade);
        assert_eq!(s.process.mechanistic, rail.mechanistic);
        // a value inside a table is replaced, its siblings kept
        let text = PRESETS.list[0]
            .1
            .replace("friction = 0.05", "friction = 0.5");
        let t = Scenario::from_toml_str(&text, "t").unwrap();
        assert_eq!(t.process.cosim.friction, 0.5);
        assert_eq!(t.process.cosim.k_f, s.process.cosim.k_f);
        let e = Scenario::load("/no/such/rail.toml");
        assert!(e.is_err());
        // a rail file beside the scenario file, named relative to it
        let dir = std::env::temp_dir().join(format!("railmill-scenario-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let rail = railmill_process::config::preset_text("paper-sim")
            .unwrap()
            .replace("length_mm = 2098.0", "length_mm = 2100.0");
        std::fs::write(dir.join("my-rail.toml"), rail).unwrap();
        let text = PRESETS.list[0]
            .1
            .replace("edge = \"paper-sim\"", "edge = \"my-rail.toml\"")
            .replace("length_mm = 2098.0", "length_mm = 2099.0");
        let path = dir.join("sc.toml");
        std::fs::write(&path, text).unwrap();
        let t = Scenario::load(path.to_str().unwrap()).unwrap();
        assert_eq!(t.rail.edge, "my-rail.toml");
        assert_eq!(t.length_mm(), 2099.0);
        let msg = Scenario::from_toml_str(&std::fs::read_to_string(&path).unwrap(), "elsewhere")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("my-rail.toml"), "{msg}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn out_of_range_names_key_value_and_range() {
        let mut s = Scenario::preset("paper-sim").unwrap();
        s.process.cosim.friction = -1.0;
        let err = s.validate("x.toml").unwrap_err();
        assert_eq!(
            err,
            ScenarioError::Spec(railmill_core::SpecError {
                origin: "x.toml".into(),
                key: "process.cosim.friction".into(),
                value: "-1".into(),
                range: "0..=3".into()
            })
        );
        let mut s = Scenario::preset("paper-sim").unwrap();
        s.set_length_mm(800.0);
        s.process.pass.blade_start_mm = -900.0;
        let msg = s.validate("x").unwrap_err().to_string();
        assert!(
            msg.contains("process.pass.blade_start_mm") && msg.contains("no material"),
            "{msg}"
        );
        let mut s = Scenario::preset("paper-sim").unwrap();
        s.process.placement.normal = NormalConvention::Bisector;
        let msg = s.validate("x").unwrap_err().to_string();
        assert!(msg.contains("process.placement.normal"), "{msg}");
        let mut s = Scenario::preset("paper-sim").unwrap();
        s.sensor.rate_hz = 5000.0;
        assert!(
            s.validate("x")
                .unwrap_err()
                .to_string()
                .contains("sensor.rate_hz")
        );
        let mut v: toml::Value =
            toml::from_str(&Scenario::preset("paper-sim").unwrap().to_toml_string()).unwrap();
        v["control"]["controller"] = "pid".into();
        assert_eq!(
            Scenario::from_toml_value(v, "x").unwrap_err().to_string(),
            "x: `control.controller`: `pid` is not one of none, impedance, pi-admittance, \
             pi-admittance-gs, fdafc-normal, fdafc, fdafc-paper, railmill"
        );
        let mut s = Scenario::preset("paper-sim").unwrap();
        s.segments[1].to_mm = 5000.0;
        assert!(
            s.validate("x")
                .unwrap_err()
                .to_string()
                .contains("segments[1].to_mm")
        );
    }

    #[test]
    fn a_full_model_key_in_the_process_overlay_is_refused_by_name() {
        let text = PRESETS.list[0].1;
        // one line added to a table of the preset (appended with its header if it has none)
        let with = |table: &str, line: &str| match text.find(&format!("{table}\n")) {
            Some(i) => {
                let at = i + table.len() + 1;
                format!("{}{line}\n{}", &text[..at], &text[at..])
            }
            None => format!("{text}\n{table}\n{line}\n"),
        };
        for (table, line, key) in [
            (
                "[process.mechanistic]",
                "kc11_n_mm2 = 2000.0",
                "process.mechanistic.kc11_n_mm2",
            ),
            ("[process.cut]", "law = \"empirical\"", "process.cut.law"),
            ("[process.contact]", "mu = 0.3", "process.contact.mu"),
            ("[process.pass]", "grid_mm = 0.2", "process.pass.grid_mm"),
        ] {
            match Scenario::from_toml_str(&with(table, line), "s.toml") {
                Err(ScenarioError::Invalid {
                    key: k, message, ..
                }) => {
                    assert_eq!(k, key);
                    assert!(message.contains("process.cosim"), "{message}");
                }
                other => panic!("{key}: {other:?}"),
            }
        }
        // what the co-simulation contact reads is taken
        let ok = text.replace("friction = 0.05", "friction = 0.07");
        assert_ne!(ok, text);
        assert!(Scenario::from_toml_str(&ok, "s.toml").is_ok());
        // and a sweep over such a key is refused the same way (it ran identical points)
        let sc = Scenario::preset("paper-sim").unwrap();
        let e = crate::sweep::apply(&sc, "process.mechanistic.kc11_n_mm2", 2000.0, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("process.mechanistic.kc11_n_mm2"), "{e}");
    }

    #[test]
    fn a_relative_controller_file_is_found_beside_the_scenario() {
        let dir = std::env::temp_dir().join(format!("railmill-params-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let params = railmill_control::ControlParams::load("paper").unwrap();
        std::fs::write(dir.join("my-ctrl.toml"), params.to_toml_string()).unwrap();
        let text = PRESETS.list[0]
            .1
            .replace("params = \"tuned\"", "params = \"my-ctrl.toml\"");
        assert_ne!(text, PRESETS.list[0].1);
        let path = dir.join("s.toml");
        std::fs::write(&path, &text).unwrap();
        let s = Scenario::load(path.to_str().unwrap()).unwrap();
        assert_eq!(
            std::path::Path::new(&s.control.params),
            dir.join("my-ctrl.toml")
        );
        // a file that is nowhere is named with its key
        let text = text.replace("my-ctrl.toml", "nowhere.toml");
        std::fs::write(&path, &text).unwrap();
        let e = Scenario::load(path.to_str().unwrap())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("control.params") && e.contains("nowhere.toml"),
            "{e}"
        );
    }

    #[test]
    fn the_sensor_chain_keys_are_validated_and_named() {
        let base = Scenario::preset("paper-experiment").unwrap();
        let refused = |edit: &dyn Fn(&mut Scenario)| {
            let mut s = base.clone();
            edit(&mut s);
            s.validate("x.toml").unwrap_err().to_string()
        };
        for (key, edit) in [
            (
                "sensor.resolution_n",
                (|s: &mut Scenario| s.sensor.resolution_n = -0.1) as fn(&mut Scenario),
            ),
            ("sensor.bias_sd_n", |s| s.sensor.bias_sd_n = f64::NAN),
            ("sensor.drift_n_per_sqrt_s", |s| {
                s.sensor.drift_n_per_sqrt_s = 11.0
            }),
            ("sensor.delay_ms", |s| s.sensor.delay_ms = -1.0),
            ("sensor.jitter_ms", |s| s.sensor.jitter_ms = -1.0),
        ] {
            let msg = refused(&edit);
            assert!(msg.contains(key) && msg.contains("x.toml"), "{key}: {msg}");
        }
        // a jitter of a whole sample period would reorder samples
        let msg = refused(&|s| s.sensor.jitter_ms = 10.0);
        assert!(
            msg.contains("sensor.jitter_ms") && msg.contains("in order"),
            "{msg}"
        );
        // a delay beyond the queue of samples in flight would drop samples: 62 periods of 10 ms
        let msg = refused(&|s| s.sensor.delay_ms = 700.0);
        assert!(
            msg.contains("sensor.delay_ms") && msg.contains("drop samples"),
            "{msg}"
        );
        let mut s = base.clone();
        s.sensor.delay_ms = 600.0;
        s.validate("x").unwrap();
        // a delay as long as the run delivers nothing
        let msg = refused(&|s| {
            s.duration_s = 0.5;
            s.sensor.delay_ms = 500.0;
        });
        assert!(
            msg.contains("sensor.delay_ms") && msg.contains("no sample"),
            "{msg}"
        );
        // a filter too slow to show the cut within the run
        let msg = refused(&|s| {
            s.duration_s = 0.5;
            s.sensor.bandwidth_hz = 1.0;
        });
        assert!(
            msg.contains("sensor.bandwidth_hz") && msg.contains("settle"),
            "{msg}"
        );
        // the keys reach the process sensor model
        let mut s = base.clone();
        s.sensor.delay_ms = 1.5;
        s.sensor.jitter_ms = 0.5;
        s.sensor.resolution_n = 0.0625;
        let c = s.sensor.config();
        assert_eq!(
            (c.delay_s, c.jitter_s, c.resolution_force_n),
            (1.5e-3, 0.5e-3, 0.0625)
        );
        // paper-sim's sensor is the ideal one (no bias, drift, quantisation, delay, jitter)
        let c = Scenario::preset("paper-sim").unwrap().sensor.config();
        assert_eq!(
            (
                c.bias_force_n,
                c.drift_force_n_sqrt_s,
                c.resolution_force_n,
                c.delay_s,
                c.jitter_s
            ),
            (0.0, 0.0, 0.0, 0.0, 0.0)
        );
    }

    #[test]
    fn too_coarse_step_is_refused() {
        let mut s = Scenario::preset("paper-sim").unwrap();
        s.plant.substeps = 1;
        let msg = s.validate("x").unwrap_err().to_string();
        assert!(msg.contains("plant.substeps"), "{msg}");
    }

    #[test]
    fn unknown_preset_lists_known() {
        let msg = Scenario::load("nope").unwrap_err().to_string();
        assert!(msg.contains("paper-sim") && msg.contains("nope"), "{msg}");
    }

    #[test]
    fn round_trips_through_toml() {
        let s = Scenario::preset("paper-experiment").unwrap();
        let back = Scenario::from_toml_str(&s.to_toml_string(), "rt").unwrap();
        assert_eq!(s, back);
    }
}
