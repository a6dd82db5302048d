//! railmill-core: the seam every railmill world shares, at the bottom of the crate graph.
//!
//! - [`hw`]: the hardware traits, [`ForceTorqueSource`] and [`RobotLink`], with the samples
//!   and the command they carry;
//! - [`path`]: the task path the controller follows, [`TaskPath`], and its one edge sample,
//!   [`PathSample`];
//! - [`cycle`]: one control cycle's input and output, [`CycleInput`] and [`CycleOutput`]
//!   (the force controller's [`ControllerOutput`] and its [`Diagnostics`], the contact-frame
//!   wrench, the [`SafetyState`]), and [`CycleStep`], the one `step` every world calls;
//! - [`facts`]: the cell facts, [`CellFacts`] (control and sensor periods, cutter, spindle,
//!   feed), set once by whoever builds a cell;
//! - [`spec`]: the configuration kernel: [`SpecError`] (origin, key, value, allowed range),
//!   the [`spec::Checker`] that produces it, and [`spec::load_named_or_file`], the one rule
//!   for "a preset name or a file".
//!
//! Depends on nalgebra, serde and thiserror only, so that the rail model (`railmill-process`),
//! the controller (`railmill-control`), the simulator and the real cell implement and use the
//! same types without importing each other.

pub mod cycle;
pub mod facts;
pub mod hw;
pub mod path;
pub mod spec;

pub use cycle::{
    ContactWrench, ControllerOutput, CycleInput, CycleOutput, CycleStep, Diagnostics, SafetyState,
};
pub use facts::CellFacts;
pub use hw::{ForceTorqueSource, JointCommand, JointState, RobotLink, WrenchSample};
pub use path::{PathSample, TaskPath};
pub use spec::SpecError;
