//! Inverse kinematics of a tool pose: iterative damped least squares from a seed, inside the
//! joint limits.

use nalgebra::{Isometry3, Rotation3, SMatrix, UnitQuaternion, Vector6};

use crate::error::RobotError;
use crate::kinematics::{RobotWorkspace, jacobian_from_ws, update_frames};
use crate::model::{JointVec, RobotModel};

/// Options of [`inverse_kinematics`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkOptions {
    pub max_iterations: usize,
    /// Position tolerance (m).
    pub tol_position: f64,
    /// Orientation tolerance (rad).
    pub tol_orientation: f64,
    /// DLS damping λ.
    pub damping: f64,
    /// Largest joint step per iteration (rad or m, ∞-norm).
    pub max_step: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        Self {
            max_iterations: 500,
            tol_position: 1e-9,
            tol_orientation: 1e-9,
            damping: 1e-3,
            max_step: 0.2,
        }
    }
}

/// Tool pose error `[p_target − p; log(R_target Rᵀ)]` in the world, from the frames in `ws`.
/// The rotation log is taken from the quaternion with `2·atan2(|v|, w)`, accurate for small
/// angles (unlike `acos` of the trace).
fn pose_error<const N: usize>(ws: &RobotWorkspace<N>, target: &Isometry3<f64>) -> Vector6<f64> {
    let ep = target.translation.vector - ws.tool_p;
    let cur = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(ws.tool_r));
    let d = target.rotation * cur.inverse();
    let (mut w, mut v) = (d.w, d.imag());
    if w < 0.0 {
        w = -w;
        v = -v;
    }
    let n = v.norm();
    let er = if n < 1e-300 {
        v * 2.0
    } else {
        v * (2.0 * n.atan2(w) / n)
    };
    Vector6::new(ep.x, ep.y, ep.z, er.x, er.y, er.z)
}

/// Joint values that put the tool at `target` (world), found by damped least squares from
/// `seed` with every iterate kept inside the joint limits. Errors: a seed or target that is not
/// finite, a seed outside the limits, no convergence.
pub fn inverse_kinematics<const N: usize>(
    m: &RobotModel<N>,
    ws: &mut RobotWorkspace<N>,
    target: &Isometry3<f64>,
    seed: &JointVec<N>,
    opts: &IkOptions,
) -> Result<JointVec<N>, RobotError> {
    if !seed.iter().all(|v| v.is_finite()) {
        return Err(RobotError::Input("IK seed is not finite".into()));
    }
    if !m.within_limits(seed) {
        return Err(RobotError::Input(format!(
            "IK seed {:?} is outside the joint limits",
            seed.as_slice()
        )));
    }
    let t = target.translation.vector;
    let qv = target.rotation.coords;
    if !(t.iter().all(|v| v.is_finite()) && qv.iter().all(|v| v.is_finite())) {
        return Err(RobotError::Input("IK target pose is not finite".into()));
    }
    let mut q = *seed;
    let lambda2 = opts.damping * opts.damping;
    let mut e = Vector6::zeros();
    for _ in 0..opts.max_iterations {
        update_frames(m, ws, &q);
        e = pose_error(ws, target);
        let ep = e.fixed_rows::<3>(0).norm();
        let er = e.fixed_rows::<3>(3).norm();
        if ep <= opts.tol_position && er <= opts.tol_orientation {
            return Ok(q);
        }
        let j: SMatrix<f64, 6, N> = jacobian_from_ws(m, ws);
        let mut a = j * j.transpose();
        for k in 0..6 {
            a[(k, k)] += lambda2;
        }
        let Some(ch) = a.cholesky() else { break };
        let mut dq = j.transpose() * ch.solve(&e);
        let big = dq.amax();
        if big > opts.max_step {
            dq *= opts.max_step / big;
        }
        q += dq;
        for i in 0..N {
            q[i] = q[i].clamp(m.q_min[i], m.q_max[i]);
        }
    }
    Err(RobotError::IkNoConvergence {
        iterations: opts.max_iterations,
        pos_err: e.fixed_rows::<3>(0).norm(),
        rot_err: e.fixed_rows::<3>(3).norm(),
    })
}
