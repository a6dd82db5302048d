//! Forward kinematics, the tool Jacobian and J̇·q̇ (Eqs. 1–2).

use nalgebra::{Isometry3, Matrix3, SMatrix, Vector3, Vector6};

use crate::lanes::Lanes;
use crate::model::{JointFrame, JointVec, RobotModel, Twist, iso};
use crate::sincos::sin_cos;

/// Preallocated scratch for every algorithm of this crate. One per thread / control loop.
#[derive(Clone, Debug)]
pub struct RobotWorkspace<const N: usize> {
    /// Rotation of joint frame i in frame i−1 (frame −1 = base); kept for `JointFrame::General`
    /// joints only (DH joints use `sc` and the model's twist).
    pub(crate) r_loc: [Matrix3<f64>; N],
    /// Origin of joint frame i in frame i−1.
    pub(crate) p_loc: [Vector3<f64>; N],
    /// Rotation / origin of joint frame i in the world.
    pub(crate) r_w: [Matrix3<f64>; N],
    pub(crate) p_w: [Vector3<f64>; N],
    /// (sin, cos) of each revolute joint's angle (unused for prismatic joints).
    pub(crate) sc: [(f64, f64); N],
    pub(crate) tool_r: Matrix3<f64>,
    pub(crate) tool_p: Vector3<f64>,
    // Newton–Euler scratch (link wrenches, joint frames).
    pub(crate) f: [Vector3<f64>; N],
    pub(crate) n: [Vector3<f64>; N],
    // Composite rigid bodies.
    pub(crate) c_m: [f64; N],
    pub(crate) c_h: [Vector3<f64>; N],
    pub(crate) c_i: [Matrix3<f64>; N],
}

impl<const N: usize> RobotWorkspace<N> {
    pub fn new(_model: &RobotModel<N>) -> Self {
        let z3 = Vector3::zeros();
        let zm = Matrix3::zeros();
        Self {
            r_loc: [Matrix3::identity(); N],
            p_loc: [z3; N],
            r_w: [Matrix3::identity(); N],
            p_w: [z3; N],
            sc: [(0.0, 1.0); N],
            tool_r: Matrix3::identity(),
            tool_p: z3,
            f: [z3; N],
            n: [z3; N],
            c_m: [0.0; N],
            c_h: [z3; N],
            c_i: [zm; N],
        }
    }
    /// World pose of joint frame `i` (0-based; frame i moves with joint i) after the last
    /// kinematics call.
    pub fn frame(&self, i: usize) -> Isometry3<f64> {
        iso(&self.r_w[i], &self.p_w[i])
    }
    /// World rotation / origin of joint frame `i` after the last kinematics call.
    pub fn frame_rotation(&self, i: usize) -> &Matrix3<f64> {
        &self.r_w[i]
    }
    pub fn frame_origin(&self, i: usize) -> &Vector3<f64> {
        &self.p_w[i]
    }
    /// Tool rotation (columns = tool axes in the world) after the last kinematics call.
    pub fn tool_rotation(&self) -> &Matrix3<f64> {
        &self.tool_r
    }
    /// Tool point in the world after the last kinematics call.
    pub fn tool_position(&self) -> &Vector3<f64> {
        &self.tool_p
    }
}

/// Joint-local transforms for `q` (Eq. 1 in the general fixed-transform-then-z-motion form).
#[inline(always)]
pub(crate) fn update_local<const N: usize>(
    m: &RobotModel<N>,
    ws: &mut RobotWorkspace<N>,
    q: &JointVec<N>,
) {
    update_local_with(m, ws, q, |x, _| sin_cos(x));
}

/// [`update_local`] with the sines and cosines four at a time where the lanes `l` do that
/// (`Lanes::sin_cos4`, the same values bit for bit).
#[inline(always)]
pub(crate) fn update_local_lanes<L: Lanes, const N: usize>(
    l: L,
    m: &RobotModel<N>,
    ws: &mut RobotWorkspace<N>,
    q: &JointVec<N>,
) {
    if !L::WIDE_SIN_COS {
        return update_local(m, ws, q);
    }
    update_sc_lanes(l, m, ws, q);
    update_local_with(m, ws, q, |_, sc| sc);
}

/// [`update_local`] with `sc(x, ws.sc[i])` giving (sin, cos) of revolute joint i's angle x.
#[inline(always)]
fn update_local_with<const N: usize>(
    m: &RobotModel<N>,
    ws: &mut RobotWorkspace<N>,
    q: &JointVec<N>,
    sc: impl Fn(f64, (f64, f64)) -> (f64, f64),
) {
    for i in 0..N {
        let fr = &m.fixed_rot[i];
        let x = q[i] + m.offset[i];
        // DH joints are applied without their matrix (`localrot`); only general ones need it.
        let general = matches!(m.frame[i], JointFrame::General);
        if m.prismatic[i] {
            ws.sc[i] = (0.0, 1.0);
            if general {
                ws.r_loc[i] = *fr;
            }
            ws.p_loc[i] = m.fixed_pos[i] + fr.column(2) * x;
        } else {
            let (s, c) = sc(x, ws.sc[i]);
            ws.sc[i] = (s, c);
            if general {
                let c0 = fr.column(0);
                let c1 = fr.column(1);
                let r = &mut ws.r_loc[i];
                r.set_column(0, &(c0 * c + c1 * s));
                r.set_column(1, &(c1 * c - c0 * s));
                r.set_column(2, &fr.column(2));
            }
            ws.p_loc[i] = m.fixed_pos[i];
        }
    }
}

/// (sin, cos) of every revolute joint angle into `ws.sc` (all the kinematics needs of `q`
/// besides the prismatic coordinates).
#[inline(always)]
pub(crate) fn update_sc<const N: usize>(
    m: &RobotModel<N>,
    ws: &mut RobotWorkspace<N>,
    q: &JointVec<N>,
) {
    for i in 0..N {
        if !m.prismatic[i] {
            ws.sc[i] = sin_cos(q[i] + m.offset[i]);
        }
    }
}

/// [`update_sc`] four angles at a time on the lanes `l` (`Lanes::sin_cos4`: the same values
/// bit for bit, whatever the lanes).
#[inline(always)]
pub(crate) fn update_sc_lanes<L: Lanes, const N: usize>(
    l: L,
    m: &RobotModel<N>,
    ws: &mut RobotWorkspace<N>,
    q: &JointVec<N>,
) {
    if !L::WIDE_SIN_COS {
        // One angle at a time: no work for prismatic joints and unused lanes.
        return update_sc(m, ws, q);
    }
    let mut i = 0;
    while i < N {
        let revolute = |k: usize| i + k < N && !m.prismatic[i + k];
        let mut x = [0.0; 4];
        for (k, x) in x.iter_mut().enumerate() {
            if revolute(k) {
                *x = q[i + k] + m.offset[i + k];
            }
        }
        let (s, c) = l.sin_cos4(x);
        for k in 0..4 {
            if revolute(k) {
                ws.sc[i + k] = (s[k], c[k]);
            }
        }
        i += 4;
    }
}

/// [`update_frames`] with the sines and cosines from [`update_sc_lanes`].
#[inline(always)]
pub(crate) fn update_frames_lanes<L: Lanes, const N: usize>(
    l: L,
    m: &RobotModel<N>,
    ws: &mut RobotWorkspace<N>,
    q: &JointVec<N>,
) {
    update_sc_lanes(l, m, ws, q);
    update_world(m, ws, q);
}

/// World frames (Eq. 2) from `ws.sc` (see [`update_sc`]) and the prismatic coordinates of `q`.
/// A DH joint (`JointFrame::Dh`) is applied to the parent's rotation R by column combinations:
/// R·Rx(α) mixes columns 1 and 2 with (cos α, sin α) — for α = 0, ±90° a swap and a sign flip,
/// no arithmetic — then ·Rz(θ) mixes columns 0 and 1 with (cos θ, sin θ) (12 multiplications),
/// and the origin moves by a along the parent's x column and by d (+ q) along the new z column.
#[inline(always)]
pub(crate) fn update_world<const N: usize>(
    m: &RobotModel<N>,
    ws: &mut RobotWorkspace<N>,
    q: &JointVec<N>,
) {
    let mut r = m.base_rot;
    let mut p = m.base_pos;
    for i in 0..N {
        match m.frame[i] {
            JointFrame::Dh { twist, a, d } => {
                let c0 = r.column(0).into_owned();
                let c1 = r.column(1).into_owned();
                let c2 = r.column(2).into_owned();
                let (d1, d2) = match twist {
                    Twist::Zero => (c1, c2),
                    Twist::Pos90 => (c2, -c1),
                    Twist::Neg90 => (-c2, c1),
                    Twist::Gen { ca, sa } => (c1 * ca + c2 * sa, c2 * ca - c1 * sa),
                };
                if a != 0.0 {
                    p += c0 * a;
                }
                if m.prismatic[i] {
                    p += d2 * (q[i] + m.offset[i]);
                    r.set_column(1, &d1);
                    r.set_column(2, &d2);
                } else {
                    if d != 0.0 {
                        p += d2 * d;
                    }
                    let (s, c) = ws.sc[i];
                    r.set_column(0, &(c0 * c + d1 * s));
                    r.set_column(1, &(d1 * c - c0 * s));
                    r.set_column(2, &d2);
                }
            }
            JointFrame::General => {
                let fr = &m.fixed_rot[i];
                let rf = r * fr;
                if m.prismatic[i] {
                    p += r * (m.fixed_pos[i] + fr.column(2) * (q[i] + m.offset[i]));
                    r = rf;
                } else {
                    p += r * m.fixed_pos[i];
                    let (s, c) = ws.sc[i];
                    let c0 = rf.column(0).into_owned();
                    let c1 = rf.column(1).into_owned();
                    r.set_column(0, &(c0 * c + c1 * s));
                    r.set_column(1, &(c1 * c - c0 * s));
                    r.set_column(2, &rf.column(2));
                }
            }
        }
        ws.r_w[i] = r;
        ws.p_w[i] = p;
    }
    ws.tool_p = p + r * m.last_to_tool_pos;
    ws.tool_r = r * m.last_to_tool_rot;
}

/// The world frames for `q`: [`update_sc`] then [`update_world`].
#[inline(always)]
pub(crate) fn update_frames<const N: usize>(
    m: &RobotModel<N>,
    ws: &mut RobotWorkspace<N>,
    q: &JointVec<N>,
) {
    update_sc(m, ws, q);
    update_world(m, ws, q);
}

crate::simd::simd_entry! {
    /// Forward kinematics: the tool pose in the world. The workspace keeps every joint frame.
    pub fn forward_kinematics(
        m: &RobotModel<N>,
        ws: &mut RobotWorkspace<N>,
        q: &JointVec<N>,
    ) -> Isometry3<f64> => (lanes) {
        update_frames_lanes(lanes, m, ws, q);
        iso(&ws.tool_r, &ws.tool_p)
    }
}

/// Jacobian of the current workspace frames (after `update_world`).
#[inline(always)]
pub(crate) fn jacobian_from_ws<const N: usize>(
    m: &RobotModel<N>,
    ws: &RobotWorkspace<N>,
) -> SMatrix<f64, 6, N> {
    let mut j = SMatrix::<f64, 6, N>::zeros();
    for i in 0..N {
        let z = ws.r_w[i].column(2).into_owned();
        if m.prismatic[i] {
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&z);
        } else {
            let lin = z.cross(&(ws.tool_p - ws.p_w[i]));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
    }
    j
}

crate::simd::simd_entry! {
    /// Geometric Jacobian of the tool point, world-aligned axes, linear rows first:
    /// `[ṗ_tool; ω] = J q̇`. Also updates the workspace frames (as `forward_kinematics`).
    pub fn tool_jacobian(
        m: &RobotModel<N>,
        ws: &mut RobotWorkspace<N>,
        q: &JointVec<N>,
    ) -> SMatrix<f64, 6, N> => (lanes) {
        update_frames_lanes(lanes, m, ws, q);
        jacobian_from_ws(m, ws)
    }
}

crate::simd::simd_entry! {
    /// `J̇(q, q̇)·q̇`: the classical acceleration of the tool point and the angular acceleration
    /// of the tool when q̈ = 0, world-aligned, `[linear; angular]`, so that
    /// `[p̈_tool; ω̇] = J q̈ + J̇ q̇`. Updates the workspace frames.
    pub fn jdot_qdot(
        m: &RobotModel<N>,
        ws: &mut RobotWorkspace<N>,
        q: &JointVec<N>,
        qd: &JointVec<N>,
    ) -> Vector6<f64> => (lanes) {
        update_frames_lanes(lanes, m, ws, q);
        jdot_qdot_from_ws(m, ws, qd)
    }
}

#[inline(always)]
pub(crate) fn jdot_qdot_from_ws<const N: usize>(
    m: &RobotModel<N>,
    ws: &RobotWorkspace<N>,
    qd: &JointVec<N>,
) -> Vector6<f64> {
    // World-frame recursion with q̈ = 0: ω, α (angular acc.), a (acc. of the frame origin).
    let mut w = Vector3::zeros();
    let mut al = Vector3::zeros();
    let mut a = Vector3::zeros();
    let mut p_prev = m.base_pos;
    for i in 0..N {
        let z = ws.r_w[i].column(2).into_owned();
        let r = ws.p_w[i] - p_prev;
        a += al.cross(&r) + w.cross(&w.cross(&r));
        if m.prismatic[i] {
            a += w.cross(&z) * (2.0 * qd[i]);
        } else {
            al += w.cross(&z) * qd[i];
            w += z * qd[i];
        }
        p_prev = ws.p_w[i];
    }
    let r = ws.tool_p - p_prev;
    a += al.cross(&r) + w.cross(&w.cross(&r));
    Vector6::new(a.x, a.y, a.z, al.x, al.y, al.z)
}
