//! Recursive Newton–Euler inverse dynamics (Eqs. 6–9), gravity torques, the mass matrix (CRBA)
//! and forward dynamics.
//!
//! The recursion runs in the joint frames (as Eqs. 6–9) with the links' mass properties about
//! the frame origins (mass m, first moment h = m·c, inertia I_o), which gives the same result
//! as the centre-of-mass form of the paper with fewer operations. Gravity enters as the base
//! acceleration `v̇_0 = −g` (the paper's `⁰v̇_0 = G`).

use nalgebra::{Matrix3, SMatrix, Vector3};

use crate::kinematics::{RobotWorkspace, update_local_lanes, update_world};
use crate::lanes::Lanes;
use crate::linalg::Ldlt;
use crate::localrot::{LocalRot, with_local_rot};
use crate::model::{JointVec, RobotModel};

/// A wrench: force (N) and torque (N·m).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wrench {
    pub force: Vector3<f64>,
    pub torque: Vector3<f64>,
}

impl Wrench {
    pub fn new(force: Vector3<f64>, torque: Vector3<f64>) -> Self {
        Self { force, torque }
    }
    pub fn zero() -> Self {
        Self::default()
    }
}

const EZ: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);

/// Newton–Euler on the local transforms already in `ws`. `gravity_on` selects whether the base
/// acceleration includes −g. `f_tool` is the wrench the environment exerts on the tool (world
/// frame, torque about the tool point); it needs the world frames (`update_world`) in `ws`.
#[inline(always)]
pub(crate) fn rnea_local<const N: usize>(
    m: &RobotModel<N>,
    ws: &mut RobotWorkspace<N>,
    qd: &JointVec<N>,
    qdd: &JointVec<N>,
    f_tool: Option<&crate::Wrench>,
    gravity_on: bool,
) -> JointVec<N> {
    let mut w = Vector3::zeros();
    let mut wd = Vector3::zeros();
    let mut vd = if gravity_on {
        m.base_rot.tr_mul(&(-m.gravity))
    } else {
        Vector3::zeros()
    };
    // Forward recursion (Eqs. 6 and 8). The base is at rest (ω = ω̇ = 0): the first joint's
    // terms in ω and ω̇ vanish and are not computed (for a prismatic first joint, the linear
    // axis, its link also has ω = ω̇ = 0).
    for i in 0..N {
        if i == 0 {
            vd = with_local_rot!(m, ws, 0, |r| r.rot_t(&vd));
            let h = &m.first_moment[0];
            if m.prismatic[0] {
                vd.z += qdd[0];
                ws.f[0] = vd * m.mass[0];
                ws.n[0] = h.cross(&vd);
            } else {
                w = Vector3::new(0.0, 0.0, qd[0]);
                wd = Vector3::new(0.0, 0.0, qdd[0]);
                let io = &m.inertia_o[0];
                ws.f[0] = vd * m.mass[0] + wd.cross(h) + w.cross(&w.cross(h));
                ws.n[0] = io * wd + w.cross(&(io * w)) + h.cross(&vd);
            }
            continue;
        }
        with_local_rot!(m, ws, i, |r| {
            let p = &ws.p_loc[i];
            let vd_o = vd + r.v_cross_p(&wd, p) + w.cross(&r.v_cross_p(&w, p));
            let wp = r.rot_t(&w);
            let wdp = r.rot_t(&wd);
            vd = r.rot_t(&vd_o);
            if m.prismatic[i] {
                w = wp;
                wd = wdp;
                // 2 ω × ḋ ẑ + d̈ ẑ
                vd += Vector3::new(w.y, -w.x, 0.0) * (2.0 * qd[i]);
                vd.z += qdd[i];
            } else {
                w = wp;
                w.z += qd[i];
                // ω_p × θ̇ ẑ + θ̈ ẑ
                wd = wdp + Vector3::new(wp.y, -wp.x, 0.0) * qd[i];
                wd.z += qdd[i];
            }
        });
        let h = &m.first_moment[i];
        let io = &m.inertia_o[i];
        ws.f[i] = vd * m.mass[i] + wd.cross(h) + w.cross(&w.cross(h));
        ws.n[i] = io * wd + w.cross(&(io * w)) + h.cross(&vd);
    }
    if let Some(fe) = f_tool {
        let rl = &ws.r_w[N - 1];
        let fl = rl.tr_mul(&fe.force);
        let nl = rl.tr_mul(&fe.torque) + m.last_to_tool_pos.cross(&fl);
        ws.f[N - 1] -= fl;
        ws.n[N - 1] -= nl;
    }
    // Backward recursion (Eqs. 7 and 9).
    backward(m, ws)
}

/// The inward recursion (Eqs. 7 and 9) on the link wrenches `ws.f`, `ws.n`: each link passes
/// its wrench to its parent; the joint force/torque is the component along the joint axis.
#[inline(always)]
fn backward<const N: usize>(m: &RobotModel<N>, ws: &mut RobotWorkspace<N>) -> JointVec<N> {
    let mut tau = JointVec::<N>::zeros();
    for i in (0..N).rev() {
        tau[i] = if m.prismatic[i] { ws.f[i].z } else { ws.n[i].z };
        if i > 0 {
            with_local_rot!(m, ws, i, |r| {
                let fr = r.rot(&ws.f[i]);
                let nr = r.rot(&ws.n[i]) + r.p_cross_v(&ws.p_loc[i], &fr);
                ws.f[i - 1] += fr;
                ws.n[i - 1] += nr;
            });
        }
    }
    tau
}

crate::simd::simd_entry! {
    /// Inverse dynamics: the joint torques/forces that produce `qdd` at `(q, qd)` under gravity,
    /// with the environment exerting `f_tool` on the tool (world frame, torque about the tool
    /// point): τ = M q̈ + C q̇ + g − Jᵀ f_tool.
    pub fn rnea(
        m: &RobotModel<N>,
        ws: &mut RobotWorkspace<N>,
        q: &JointVec<N>,
        qd: &JointVec<N>,
        qdd: &JointVec<N>,
        f_tool: Option<&crate::Wrench>,
    ) -> JointVec<N> => (lanes) {
        update_local_lanes(lanes, m, ws, q);
        if f_tool.is_some() {
            update_world(m, ws, q);
        }
        rnea_local(m, ws, qd, qdd, f_tool, true)
    }
}

crate::simd::simd_entry! {
    /// Gravity torques g(q).
    pub fn gravity_torques(
        m: &RobotModel<N>,
        ws: &mut RobotWorkspace<N>,
        q: &JointVec<N>,
    ) -> JointVec<N> => (lanes) {
        update_local_lanes(lanes, m, ws, q);
        let mut vd = m.base_rot.tr_mul(&(-m.gravity));
        for i in 0..N {
            vd = with_local_rot!(m, ws, i, |r| r.rot_t(&vd));
            ws.f[i] = vd * m.mass[i];
            ws.n[i] = m.first_moment[i].cross(&vd);
        }
        backward(m, ws)
    }
}

/// Mass matrix on the local transforms already in `ws` (composite rigid bodies).
#[inline(always)]
pub(crate) fn crba_local<const N: usize>(
    m: &RobotModel<N>,
    ws: &mut RobotWorkspace<N>,
) -> SMatrix<f64, N, N> {
    // Composite bodies from the tip inward: c_{i−1} = link i−1 + c_i moved to frame i−1 (each
    // written once, no copy of the model's arrays first).
    ws.c_m[N - 1] = m.mass[N - 1];
    ws.c_h[N - 1] = m.first_moment[N - 1];
    ws.c_i[N - 1] = m.inertia_o[N - 1];
    for i in (1..N).rev() {
        let p = ws.p_loc[i];
        let mi = ws.c_m[i];
        let (hr, ir) = with_local_rot!(m, ws, i, |r| (r.rot(&ws.c_h[i]), r.rot_sym(&ws.c_i[i])));
        // Inertia about the parent origin: R I Rᵀ + (2 p·h + m|p|²) 1 − (p hᵀ + h pᵀ + m p pᵀ),
        // its six distinct entries.
        let k = 2.0 * p.dot(&hr) + mi * p.dot(&p);
        let mp = p * mi;
        let e = |a: usize, b: usize| p[a] * hr[b] + hr[a] * p[b] + mp[a] * p[b];
        let (xy, xz, yz) = (e(0, 1), e(0, 2), e(1, 2));
        let shift = Matrix3::new(
            k - e(0, 0),
            -xy,
            -xz,
            -xy,
            k - e(1, 1),
            -yz,
            -xz,
            -yz,
            k - e(2, 2),
        );
        ws.c_m[i - 1] = m.mass[i - 1] + mi;
        ws.c_h[i - 1] = m.first_moment[i - 1] + (hr + mp);
        ws.c_i[i - 1] = m.inertia_o[i - 1] + (ir + shift);
    }
    let mut mm = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        let h = ws.c_h[j];
        let (mut f, mut n) = if m.prismatic[j] {
            (EZ * ws.c_m[j], Vector3::new(h.y, -h.x, 0.0))
        } else {
            (
                Vector3::new(-h.y, h.x, 0.0),
                ws.c_i[j].column(2).into_owned(),
            )
        };
        mm[(j, j)] = if m.prismatic[j] { f.z } else { n.z };
        for i in (0..j).rev() {
            with_local_rot!(m, ws, i + 1, |r| {
                let fr = r.rot(&f);
                n = r.rot(&n) + r.p_cross_v(&ws.p_loc[i + 1], &fr);
                f = fr;
            });
            let v = if m.prismatic[i] { f.z } else { n.z };
            mm[(i, j)] = v;
            mm[(j, i)] = v;
        }
    }
    mm
}

crate::simd::simd_entry! {
    /// Joint-space mass matrix M(q) (composite rigid body algorithm).
    pub fn crba(
        m: &RobotModel<N>,
        ws: &mut RobotWorkspace<N>,
        q: &JointVec<N>,
    ) -> SMatrix<f64, N, N> => (lanes) {
        update_local_lanes(lanes, m, ws, q);
        crba_local(m, ws)
    }
}

/// The bias torques b(q, q̇) − Jᵀ f_tool (RNEA at q̈ = 0) and the mass matrix M(q) (CRBA) of
/// the forward dynamics, on one set of link transforms.
#[inline(always)]
fn bias_and_mass_matrix<L: Lanes, const N: usize>(
    lanes: L,
    m: &RobotModel<N>,
    ws: &mut RobotWorkspace<N>,
    q: &JointVec<N>,
    qd: &JointVec<N>,
    f_tool: Option<&crate::Wrench>,
) -> (JointVec<N>, SMatrix<f64, N, N>) {
    update_local_lanes(lanes, m, ws, q);
    if f_tool.is_some() {
        update_world(m, ws, q);
    }
    let bias = rnea_local(m, ws, qd, &JointVec::zeros(), f_tool, true);
    (bias, crba_local(m, ws))
}

crate::simd::simd_entry! {
    /// Forward dynamics: q̈ = M(q)⁻¹ (τ − C q̇ − g + Jᵀ f_tool), by CRBA and an LDLᵀ solve.
    /// `f_tool` as in [`rnea`]. (The simulator's arm step, whose implicit servo adds to the
    /// diagonal of M, uses [`forward_dynamics_with_armature`].)
    pub fn forward_dynamics(
        m: &RobotModel<N>,
        ws: &mut RobotWorkspace<N>,
        q: &JointVec<N>,
        qd: &JointVec<N>,
        tau: &JointVec<N>,
        f_tool: Option<&crate::Wrench>,
    ) -> JointVec<N> => (lanes) {
        let (bias, mm) = bias_and_mass_matrix(lanes, m, ws, q, qd, f_tool);
        let rhs = tau - bias;
        match Ldlt::from_matrix(&mm) {
            Some(f) => f.solve(&rhs),
            // M is checked positive definite when the model is built; NaN marks a breakdown.
            None => JointVec::from_element(f64::NAN),
        }
    }
}

crate::simd::simd_entry! {
    /// Forward dynamics with a joint-space armature: q̈ = (M(q) + diag(a))⁻¹ (τ − C q̇ − g +
    /// Jᵀ f_tool), by the bias RNEA and CRBA of [`forward_dynamics`] on one set of link
    /// transforms and a Cholesky solve (bit for bit what `crba`, `rnea` and nalgebra's
    /// `cholesky()` and `solve()` give when called one by one, as the simulator's plant did).
    /// `armature` a ≥ 0 is the standard armature term of rigid-body dynamics (the reflected
    /// rotor inertia of each joint's drive, added to the diagonal of M); a linearly implicit
    /// ("stable PD") servo integrated over a step h adds h K_d + h² K_p there. NaN when
    /// M + diag(a) is not positive definite (a negative armature). Allocation-free.
    // (forward_dynamics' arguments and the armature: 7, and the body's lanes make 8; the
    // triangular recurrences index rows and columns as the textbook does)
    #[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
    pub fn forward_dynamics_with_armature(
        m: &RobotModel<N>,
        ws: &mut RobotWorkspace<N>,
        q: &JointVec<N>,
        qd: &JointVec<N>,
        tau: &JointVec<N>,
        f_tool: Option<&crate::Wrench>,
        armature: &JointVec<N>,
    ) -> JointVec<N> => (lanes) {
        let (bias, mut mm) = bias_and_mass_matrix(lanes, m, ws, q, qd, f_tool);
        for i in 0..N {
            mm[(i, i)] += armature[i];
        }
        let rhs = tau - bias;
        // Cholesky M + diag(a) = L Lᵀ and the two triangular solves on plain arrays, each
        // operation in the order of nalgebra's `cholesky()` and `solve()` (column j less the
        // earlier columns k < j one at a time as y += (−L_jk)·L_ik, then √ and a division;
        // forward substitution by columns, back substitution by dot products from 0): bit for
        // bit nalgebra's result, with the loops unrolled for the constant N (its generic loops
        // over dynamic views cost more than the arithmetic at N = 7).
        let mut l = [[0.0f64; N]; N];
        for (r, row) in l.iter_mut().enumerate() {
            for (c, x) in row.iter_mut().enumerate().take(r + 1) {
                *x = mm[(r, c)];
            }
        }
        for j in 0..N {
            for k in 0..j {
                let factor = -l[j][k];
                for r in j..N {
                    l[r][j] += factor * l[r][k];
                }
            }
            let diag = l[j][j];
            // as nalgebra: a zero, negative or NaN pivot is not positive definite (NaN marks it;
            // M itself is checked positive definite when the model is built, a ≥ 0 keeps it so)
            if diag == 0.0 || diag.is_nan() || diag < 0.0 {
                return JointVec::from_element(f64::NAN);
            }
            let denom = diag.sqrt();
            l[j][j] = denom;
            for row in l.iter_mut().skip(j + 1) {
                row[j] /= denom;
            }
        }
        let mut x = [0.0f64; N];
        for (r, v) in x.iter_mut().enumerate() {
            *v = rhs[r];
        }
        for c in 0..N {
            let coeff = x[c] / l[c][c];
            x[c] = coeff;
            for r in c + 1..N {
                x[r] += -coeff * l[r][c];
            }
        }
        for c in (0..N).rev() {
            let mut dot = 0.0;
            for r in c + 1..N {
                dot += l[r][c] * x[r];
            }
            x[c] = (x[c] - dot) / l[c][c];
        }
        JointVec::from(x)
    }
}
