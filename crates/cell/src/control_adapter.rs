//! railmill-control's [`ControlCycle`] (the paper's controllers: conditioning, FDAFC or a
//! baseline, path advance, redundancy resolution, RNEA feed-forward) as a [`CellController`].

use crate::cell::{CellController, CellError, CycleResult, DIAG};
use nalgebra::{Matrix6, SVector, Vector6};
use railmill_control::hw::{ForceTorqueSource, JointState, RobotLink, WrenchSample};
use railmill_control::path::TaskPath;
use railmill_control::{ControlCycle, CycleOutput};
use railmill_robot::{RobotModel, RobotWorkspace, tool_jacobian};

/// The control cycle plus what the retract needs (the model and a workspace of its own).
pub struct CycleController<const N: usize, P: TaskPath> {
    pub cycle: ControlCycle<N, P>,
    model: RobotModel<N>,
    ws: RobotWorkspace<N>,
}

impl<const N: usize, P: TaskPath> CycleController<N, P> {
    pub fn new(cycle: ControlCycle<N, P>, model: &RobotModel<N>) -> Self {
        Self {
            cycle,
            model: model.clone(),
            ws: RobotWorkspace::new(model),
        }
    }
}

/// Damping of the retract's least-squares inverse (m, rad scale).
const RETRACT_DLS: f64 = 0.01;

/// The cell's view of one cycle's output.
fn result<const N: usize>(o: &CycleOutput<N>) -> CycleResult<N> {
    let d = &o.controller.diag;
    CycleResult {
        command: o.command,
        feed_speed: o.controller.feed_speed,
        x_c: o.controller.x_c,
        f_t_ref: o.controller.f_t_ref,
        f_n_ref: o.controller.f_n_ref,
        s: o.s,
        wrench_contact: [
            o.wrench.force.x,
            o.wrench.force.y,
            o.wrench.force.z,
            o.wrench.torque.x,
            o.wrench.torque.y,
            o.wrench.torque.z,
        ],
        done: o.done,
        diag: [
            d.m_d,
            d.c_d,
            d.k_d,
            d.lyapunov,
            d.jacobian,
            d.feed_correction,
            if o.in_contact { 1.0 } else { 0.0 },
            if o.taring { 1.0 } else { 0.0 },
        ],
    }
}

impl<const N: usize, P: TaskPath> CellController<N> for CycleController<N, P> {
    fn step(
        &mut self,
        t: f64,
        dt: f64,
        sample: Option<&WrenchSample>,
        state: &JointState<N>,
    ) -> CycleResult<N> {
        result(self.cycle.step(t, dt, sample, state))
    }

    /// The loop body of both worlds: `railmill_control::run_cycle` (poll → read → step →
    /// write), as `railmill_sim::run::simulate` runs it on the simulated plant.
    fn run_cycle<S: ForceTorqueSource, R: RobotLink<N>>(
        &mut self,
        sensor: &mut S,
        robot: &mut R,
        t: f64,
        dt: f64,
    ) -> Result<CycleResult<N>, CellError> {
        Ok(result(railmill_control::run_cycle(
            &mut self.cycle,
            sensor,
            robot,
            t,
            dt,
        )?))
    }

    /// q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ [−n; 0]: the tool moves out of the material along −n at 1 m/s
    /// without turning (damped least squares, allocation-free fixed-size math).
    fn retract_direction(&mut self, state: &JointState<N>) -> SVector<f64, N> {
        let n = self
            .cycle
            .path()
            .sample(self.cycle.s().clamp(0.0, self.cycle.path().length()))
            .n;
        let j = tool_jacobian(&self.model, &mut self.ws, &state.q);
        let twist = Vector6::new(-n.x, -n.y, -n.z, 0.0, 0.0, 0.0);
        let jjt: Matrix6<f64> =
            j * j.transpose() + Matrix6::identity() * (RETRACT_DLS * RETRACT_DLS);
        match jjt.cholesky() {
            Some(c) => j.transpose() * c.solve(&twist),
            None => SVector::zeros(),
        }
    }

    fn diag_names(&self) -> [&'static str; DIAG] {
        [
            "m_d",
            "c_d",
            "k_d",
            "lyapunov",
            "dfn_dxc",
            "feed_correction",
            "in_contact",
            "taring",
        ]
    }
}
