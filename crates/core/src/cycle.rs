//! One control cycle's input and output, the seam between a world and the control cycle.
//!
//! A world (the simulator, the real cell, an FMU) reads its sensor and its robot into a
//! [`CycleInput`], calls one [`CycleStep::step`], writes the output's
//! [`CycleOutput::command`] and keeps or logs the rest, as ros2_control's controller manager
//! calls a controller's update between its hardware's read and write. Units are SI; frames
//! are named in the field docs.

use nalgebra::{Isometry3, Vector3};

use crate::hw::{JointCommand, JointState, WrenchSample};

/// What a world read this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleInput<const N: usize> {
    /// Time on the world's time base, s (the cycle uses only `dt`).
    pub t: f64,
    /// Time since the last cycle, s (> 0; a cycle given anything else holds).
    pub dt: f64,
    /// The newest sensor sample, if one arrived since the last cycle.
    pub sample: Option<WrenchSample>,
    /// The measured joint state.
    pub state: JointState<N>,
}

/// Anything that runs once per control cycle from what a world read to a joint command: the
/// control cycle of `railmill-control`, and the small controllers a cell runs (a hold, test
/// controllers). Must not allocate.
pub trait CycleStep<const N: usize> {
    /// One cycle; the output stays readable until the next call.
    fn step(&mut self, input: &CycleInput<N>) -> &CycleOutput<N>;
}

impl<const N: usize, C: CycleStep<N> + ?Sized> CycleStep<N> for &mut C {
    #[inline]
    fn step(&mut self, input: &CycleInput<N>) -> &CycleOutput<N> {
        (**self).step(input)
    }
}

/// The conditioned wrench in the contact frame (t, n, b): components of the force (and torque)
/// the workpiece exerts on the tool along t, n, b. Because n points into the material and the
/// cutting force resists the feed, a loaded cutter reads `force.x < 0` and `force.y < 0`; the
/// controllers use the magnitudes [`ContactWrench::tangential`] = −force.x and
/// [`ContactWrench::normal`] = −force.y.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactWrench {
    pub force: Vector3<f64>,
    pub torque: Vector3<f64>,
}

impl ContactWrench {
    /// F_t of Eq. 12: the cutting force resisting the feed, N (≥ 0 when cutting).
    pub fn tangential(&self) -> f64 {
        -self.force.x
    }
    /// F_n of Eq. 18: the force pushing the tool out of the material, N (≥ 0 in contact).
    pub fn normal(&self) -> f64 {
        -self.force.y
    }
    /// A wrench with the given magnitudes F_t, F_n (for tests and plants).
    pub fn from_magnitudes(f_t: f64, f_n: f64) -> Self {
        Self {
            force: Vector3::new(-f_t, -f_n, 0.0),
            torque: Vector3::zeros(),
        }
    }
}

/// Safety state reported with every output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SafetyState {
    #[default]
    Normal,
    /// Non-finite input: feed ramps to zero, x_c frozen.
    Hold,
    /// Stale sensor: feed ramps to zero, retract along −n.
    StaleRetract,
    /// Sustained force oscillation (a limit cycle of the force loop): feed ramps to zero,
    /// retract along −n.
    OscillationRetract,
    /// Force above the hard limit: feed stops, retract at once.
    ForceRetract,
}

impl SafetyState {
    /// A retract along −n is the reaction (stale sensor, oscillation, force limit).
    pub fn retracts(self) -> bool {
        matches!(
            self,
            SafetyState::StaleRetract | SafetyState::OscillationRetract | SafetyState::ForceRetract
        )
    }
}

/// Diagnostics of one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Diagnostics {
    /// Current impedance parameters (the adapted ones for FDAFC), SI.
    pub m_d: f64,
    pub c_d: f64,
    pub k_d: f64,
    /// Lyapunov function of Eq. 29 (0 for controllers without it).
    pub lyapunov: f64,
    /// Estimate of ∂F_n/∂x_c (Eq. 25's quantity: the contact stiffness) that the FDAFC
    /// gradient law, projection and feed-forward use, N/m (0 out of contact).
    pub jacobian: f64,
    /// The RBF identifier's own Jacobian (Eq. 25 evaluated on the network), N/m.
    pub jacobian_rbf: f64,
    /// FDAFC feed-forward offset ΔF_dd/k̂ accumulated (part of x_c), m.
    pub x_ff: f64,
    /// Relative feed-per-tooth correction f_z/f̄_z − 1.
    pub feed_correction: f64,
    /// Feed per tooth after correction, m (Eq. 10).
    pub feed_per_tooth: f64,
    pub feed_saturated: bool,
    pub feed_rate_limited: bool,
    pub x_c_saturated: bool,
    /// An adapted parameter sits on a bound or on the damping condition.
    pub mck_constrained: bool,
    pub safety: SafetyState,
}

/// What a force controller commands.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerOutput {
    /// Corrected feed speed v_t along t, m/s (≥ 0).
    pub feed_speed: f64,
    /// Normal offset x_c along n, m (+ = into the material).
    pub x_c: f64,
    /// dx_c/dt, m/s.
    pub x_c_rate: f64,
    /// d²x_c/dt², m/s².
    pub x_c_acc: f64,
    /// Tangential force reference in use, N.
    pub f_t_ref: f64,
    /// Normal force reference in use (F_dd of Eq. 14 after the feed coupling), N.
    pub f_n_ref: f64,
    pub diag: Diagnostics,
}

/// Everything one cycle produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleOutput<const N: usize> {
    /// The joint command to write.
    pub command: JointCommand<N>,
    /// The force controller's output after the safety supervision.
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

impl<const N: usize> CycleOutput<N> {
    /// The output of a cycle that holds the posture `q` at rest at the tool pose `pose`, with
    /// nothing measured yet.
    pub fn hold(q: nalgebra::SVector<f64, N>, pose: Isometry3<f64>) -> Self {
        Self {
            command: JointCommand::hold(q),
            controller: ControllerOutput::default(),
            s: 0.0,
            wrench: ContactWrench::default(),
            in_contact: false,
            taring: false,
            done: false,
            safety: SafetyState::Normal,
            pose_desired: pose,
            pose_measured: pose,
        }
    }
}
