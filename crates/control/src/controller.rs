//! The one trait every force controller implements, its input, and the controller kinds (its
//! output, [`ControllerOutput`], is part of the cycle's output in `railmill-core`).

pub use railmill_core::cycle::{ContactWrench, ControllerOutput, Diagnostics, SafetyState};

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

/// The measured tool relative to the path (from forward kinematics): its offset and speeds
/// in the contact frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ToolOffset {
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
    pub tool: ToolOffset,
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
