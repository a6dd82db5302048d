//! railmill-control: the FDAFC controller, the baseline controllers, signal conditioning and
//! the safety monitor. Depends on `railmill-core` and `railmill-robot` only, so it can be
//! embedded in any cell software. Nothing here allocates, locks, does I/O or reads a clock
//! inside a control cycle.
//!
//! The public API is the crate root: the cycle ([`ControlCycle`], stepped through core's
//! [`CycleStep`]), its parameters ([`ControlParams`] with its sections, the presets
//! [`PRESETS`], the named [`switches`]), the controller kinds ([`ControllerKind`]), the safety
//! state ([`SafetyState`]) and core's hardware traits ([`hw`]) and task path ([`path`]). The
//! modules are private; the benchmark fixture is `bench`, behind the `bench` feature.
//!
//! The paper's equations and the readings taken are listed in `docs/paper-mapping.md` (control
//! chapter); the mechanisms beyond the paper, with their arguments, in `docs/fdafc.md`.

mod admittance;
#[cfg(any(test, feature = "bench"))]
pub mod bench;
mod conditioning;
mod cycle;
mod fdafc;
mod fdafc_paper;
mod force_controller;
mod laws;
mod params;
mod provenance;
mod railmill;
mod rbf;
mod safety;
mod switches;
mod tangential;
mod tuning;

#[cfg(test)]
mod tests;

/// The hardware traits and the task path live in `railmill-core`; these paths are theirs.
pub use railmill_core::{hw, path};

pub use cycle::{ControlCycle, CycleBuildError};
pub use force_controller::{ControllerKind, UnknownController};
pub use params::{
    ConditioningParams, ControlParams, CouplingParams, DampingCondition, FdafcPaperParams,
    FeedUpdate, GradientSign, ImpedanceParams, LoopParams, MotionParams, NormalParams, PRESETS,
    ParamError, PiAdmittanceParams, RailmillParams, RbfParams, ReferenceLaw, SafetyParams,
    SlewParams, TangentialParams, TuningParams,
};
pub use provenance::TunedBy;
pub use railmill_core::CellFacts;
pub use railmill_core::cycle::{ControllerOutput, CycleInput, CycleOutput, CycleStep, SafetyState};
pub use switches::{SwitchInfo, switches};
