//! The `hold` controller: commands the posture the robot had at start, every cycle. For
//! bringing up a cell's links (the robot answered in time, the sensor streaming, the log
//! written) before any motion; it does no force control.

use crate::cell::{CellController, CycleResult, DIAG};
use nalgebra::SVector;
use railmill_control::hw::{JointCommand, JointState, WrenchSample};

#[derive(Debug, Clone, Default)]
pub struct HoldController<const N: usize> {
    q: Option<SVector<f64, N>>,
}

impl<const N: usize> CellController<N> for HoldController<N> {
    fn step(
        &mut self,
        _t: f64,
        _dt: f64,
        sample: Option<&WrenchSample>,
        state: &JointState<N>,
    ) -> CycleResult<N> {
        let q = *self.q.get_or_insert(state.q);
        let mut w = [0.0; 6];
        if let Some(s) = sample {
            w = [
                s.force.x, s.force.y, s.force.z, s.torque.x, s.torque.y, s.torque.z,
            ];
        }
        CycleResult {
            command: JointCommand::hold(q),
            feed_speed: 0.0,
            x_c: 0.0,
            f_t_ref: 0.0,
            f_n_ref: 0.0,
            s: 0.0,
            wrench_contact: w,
            done: false,
            diag: [0.0; DIAG],
        }
    }
    /// Hold does not know the material: no retract motion.
    fn retract_direction(&mut self, _state: &JointState<N>) -> SVector<f64, N> {
        SVector::zeros()
    }
    fn diag_names(&self) -> [&'static str; DIAG] {
        ["0", "1", "2", "3", "4", "5", "6", "7"]
    }
}
