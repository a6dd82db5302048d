//! railmill-sim: the simulated milling cell (the replacement for the paper's ADAMS–Simulink
//! co-simulation, Section 5), its scenarios, and the metrics of Tables 2–5.

pub mod metrics;
pub mod scenario;

pub use metrics::{CycleRecord, SegmentAccumulator, SegmentMetrics};
pub use scenario::{Scenario, ScenarioError};
