//! The `hold` controller: commands the posture the robot had at start, every cycle. For
//! bringing up a cell's links (the robot answered in time, the sensor streaming, the log
//! written) before any motion; it does no force control. Its output's wrench is the raw
//! sensor reading (it has no contact frame).

use nalgebra::{Isometry3, Vector3};
use railmill_core::{CycleInput, CycleOutput, CycleStep};

#[derive(Debug, Clone, Default)]
pub struct HoldController<const N: usize> {
    out: Option<CycleOutput<N>>,
}

impl<const N: usize> CycleStep<N> for HoldController<N> {
    fn step(&mut self, input: &CycleInput<N>) -> &CycleOutput<N> {
        let out = self
            .out
            .get_or_insert_with(|| CycleOutput::hold(input.state.q, Isometry3::identity()));
        let (force, torque) = match &input.sample {
            Some(s) => (s.force, s.torque),
            None => (Vector3::zeros(), Vector3::zeros()),
        };
        out.wrench.force = force;
        out.wrench.torque = torque;
        out
    }
}
