//! railmill-control: the FDAFC controller, the baseline controllers, signal conditioning and
//! the safety monitor. Depends on `railmill-core` and `railmill-robot` only, so it can be embedded in any cell
//! software. Nothing here allocates, locks, does I/O or reads a clock inside a control cycle.
//!
//! The paper's equations and the readings taken are listed in `docs/paper-mapping.md` (control
//! chapter); the mechanisms beyond the paper, with their arguments, in `docs/fdafc.md`.

pub mod admittance;
#[cfg(feature = "bench")]
pub mod bench;
pub mod conditioning;
pub mod controller;
mod controllers;
mod cycle;
pub mod fdafc;
mod fdafc_paper;
pub mod params;
pub mod provenance;
mod railmill;
pub mod rbf;
pub mod safety;
pub mod switches;
pub mod tangential;
pub mod tuning;

pub use railmill_core::CellFacts;
/// The hardware traits and the task path live in `railmill-core`; these paths are theirs.
pub use railmill_core::{hw, path};

pub use controller::{
    ContactWrench, ControllerInput, ControllerKind, ControllerOutput, Diagnostics, ForceController,
    PathState, SafetyState, ToolOffset, UnknownController,
};
pub use controllers::Controller;
pub use cycle::{ControlCycle, CycleBuildError};
pub use params::{ControlParams, ParamError};
pub use railmill_core::cycle::{CycleInput, CycleOutput, CycleStep};
pub use switches::{SwitchInfo, switches};
