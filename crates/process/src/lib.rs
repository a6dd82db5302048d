//! railmill-process: the physics of milling a switch blade's thin top edge.
//!
//! - [`geometry`]: the blade's top edge along its length (width taper, lowering, included
//!   angle, lead curve), as a curve in the world frame with its contact frame (t, n, b).
//! - [`field`]: seeded random fields (burr height and root thickness, hard spots, edge error).
//! - [`law`]: the two cutting-force laws behind [`law::ForceLaw`]: the paper's empirical Eq. 11
//!   (in its own units, N with mm inputs) and a mechanistic tooth-by-tooth law integrated over
//!   the time step.
//! - [`process`]: the model ([`MillingProcess`], immutable) and its state ([`ProcessState`],
//!   preallocated): engagement from geometry, penalty contact with edge yield and friction,
//!   material removal; [`MillingProcess::step`] is allocation-free and deterministic.
//! - [`profile`]: deterministic knot profiles along s (the rail's registration / straightness
//!   error along n, the thin edge's stiffness factor).
//! - [`sensor`]: the six-axis force/torque sensor model.
//! - [`probe`]: the effective contact stiffness (Section 5.2's figures) and the calibration of
//!   the empirical law to the mechanistic one, shared by tests, examples and the CLI.
//! - [`cosim`]: the co-simulation contact of Section 5.2 (penalty normal force, Eq. 11 feed
//!   resistance) on the same rail, burrs and cutter: the simulated cell's per-sub-step model.
//! - [`teeth`]: the co-simulation contact's tooth-level content (tooth passing, run-out,
//!   regeneration from the tool's displacement one tooth period ago), for the plant's tool step.
//! - [`openloop`]: the process-only check (rigid tool on the nominal path, no force control).
//! - [`path`]: the rail as the controller's task path ([`RailPath`], and [`MillingProcess`]
//!   itself), railmill-core's [`railmill_core::TaskPath`] with its one edge sample.
//!
//! SI units inside (m, s, N, rad). Forces are those the workpiece exerts on the tool.

pub mod config;
pub mod cosim;
pub mod error;
pub mod field;
pub mod geometry;
pub mod law;
pub mod openloop;
pub mod path;
pub mod probe;
pub mod process;
pub mod profile;
pub mod sensor;
pub mod teeth;

pub use config::{LawKind, NormalConvention, ProcessConfig};
pub use cosim::{CosimConfig, CosimContact, CosimForce, CosimFrame};
pub use error::ProcessError;
pub use geometry::{CrossSection, EdgeFrame, RailEdge};
pub use law::{CutForce, CutKinematics, EmpiricalLaw, Engagement, ForceLaw, MechanisticLaw};
pub use openloop::{
    OpenLoopOptions, OpenLoopReport, OpenLoopSample, SeedSpread, SegmentStats, open_loop,
    open_loop_observed, open_loop_seeds,
};
pub use path::RailPath;
pub use process::{Milling, MillingProcess, ProcessOutput, ProcessState, ToolState};
pub use profile::Profile;
pub use railmill_core::PathSample;
pub use sensor::{ForceSensor, SensorInput, SensorSample};
pub use teeth::{ToothForces, ToothState};
