//! railmill-sim: the simulated milling world ([`run::SimWorld`], the replacement for the paper's ADAMS–Simulink
//! co-simulation, Section 5), its scenarios, and the metrics of Tables 2–5.

pub mod contest;
pub mod interface;
pub mod metrics;
pub mod plant;
pub mod result;
pub mod run;
pub mod scenario;
pub mod sensor;
pub mod sweep;
pub mod workpiece;

pub use metrics::{CycleRecord, SegmentAccumulator, SegmentMetrics};
pub use result::{RunResult, Trace};
pub use scenario::{Scenario, ScenarioError};
pub use sensor::SimSensor;
pub use workpiece::{MillingForce, Workpiece};
