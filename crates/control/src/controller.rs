//! The one trait every force controller implements, its input/output, and the controller kinds.

use nalgebra::Vector3;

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

/// Where the task is along the path.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PathState {
    /// Arc length, m.
    pub s: f64,
    /// Nominal (expected) feed speed v_d, m/s.
    pub feed_nominal: f64,
    /// Desired tangential force at the nominal feed (f_dt), N.
    pub f_t_ref: f64,
    /// Desired normal force at the nominal feed (f_dn), N.
    pub f_n_ref: f64,
}

/// The measured tool state relative to the path (from forward kinematics).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ToolState {
    /// Measured tool offset along n from the nominal path point, m.
    pub x_n: f64,
    /// Measured tool velocity along n, m/s.
    pub v_n: f64,
    /// Measured tool velocity along t, m/s.
    pub v_t: f64,
}

/// Everything a controller sees in one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerInput {
    /// Time, s (caller's time base; controllers use only `dt`).
    pub t: f64,
    /// Conditioned wrench in the contact frame.
    pub wrench: ContactWrench,
    /// Contact detector output (hysteresis + debounce).
    pub in_contact: bool,
    /// A new sensor sample entered the conditioning this cycle (false while the last sample
    /// is held: the sensor runs slower than the control cycle).
    pub new_sample: bool,
    pub path: PathState,
    pub tool: ToolState,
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

/// What a controller commands.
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

/// One trait for every force controller. Implementations are deterministic, never allocate,
/// never do I/O and never read a clock.
pub trait ForceController {
    fn update(&mut self, input: &ControllerInput, dt: f64) -> ControllerOutput;
    /// Back to the initial state (x_c = 0, adapted parameters to their initial values).
    fn reset(&mut self);
}

/// The controllers to compare.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Nominal path, constant feed ("without force control").
    None,
    /// Fixed-gain position-based impedance on the normal channel (Hogan).
    Impedance,
    /// PI force control through an admittance.
    PiAdmittance,
    /// PI-admittance with its gains scheduled on FDAFC's contact-stiffness estimate.
    PiAdmittanceGs,
    /// FDAFC normal loop only ("normal force control only").
    FdafcNormal,
    /// FDAFC: both loops and the reference coupling ("compound force control").
    Fdafc,
    /// FDAFC as the paper prints it (Eqs. 12–29, three typos corrected, nothing added).
    FdafcPaper,
    /// railmill's controller: gain-scheduled PI-admittance with a Smith predictor on the loop
    /// latency (`crate::railmill`).
    Railmill,
}

impl ControllerKind {
    pub const ALL: [ControllerKind; 8] = [
        ControllerKind::None,
        ControllerKind::Impedance,
        ControllerKind::PiAdmittance,
        ControllerKind::PiAdmittanceGs,
        ControllerKind::FdafcNormal,
        ControllerKind::Fdafc,
        ControllerKind::FdafcPaper,
        ControllerKind::Railmill,
    ];
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::None => "none",
            ControllerKind::Impedance => "impedance",
            ControllerKind::PiAdmittance => "pi-admittance",
            ControllerKind::PiAdmittanceGs => "pi-admittance-gs",
            ControllerKind::FdafcNormal => "fdafc-normal",
            ControllerKind::Fdafc => "fdafc",
            ControllerKind::FdafcPaper => "fdafc-paper",
            ControllerKind::Railmill => "railmill",
        }
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown controller name.
#[derive(Debug, Clone, thiserror::Error)]
#[error(
    "unknown controller `{0}` (known: none, impedance, pi-admittance, pi-admittance-gs, fdafc-normal, fdafc, fdafc-paper, railmill)"
)]
pub struct UnknownController(pub String);

impl std::str::FromStr for ControllerKind {
    type Err = UnknownController;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ControllerKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownController(s.to_string()))
    }
}
