//! Redundancy resolution at velocity level (Eq. 3) and acceleration level (Eq. 4) with the
//! weighted least-norm objective of Eq. 5, damping that grows near singularities, the joint
//! damping T·q̇ and the gradient of a secondary objective H(q).
//!
//! With W = diag(w) (Eq. 5) and A = J W⁻¹ Jᵀ + λ² I, the weighted damped pseudo-inverse is
//! J# = W⁻¹ Jᵀ A⁻¹, and
//!   q̇ = J# ẋ + (I − J# J) q̇₀                       (Eq. 3, q̇₀ = −K_v ∇H)
//!   q̈ = J# (ẍ − J̇ q̇) + (I − J# J)(−T q̇ − K ∇H)      (Eq. 4)
//! both evaluated as `u + J# (task − J u)`, which is the same expression without forming the
//! projector. λ² = λ_min² + λ_max² (1 − w/w₀)² when the manipulability w = √det(J W⁻¹ Jᵀ) is
//! below w₀ (Nakamura & Hanafusa), λ_min² otherwise.

use nalgebra::{SMatrix, Vector6};
use serde::{Deserialize, Serialize};

use crate::error::RobotError;
use crate::kinematics::{
    RobotWorkspace, jacobian_from_ws, jdot_qdot_from_ws, update_frames, update_frames_lanes,
};
use crate::lanes::Lanes;
use crate::linalg::{Col, Spd6System};
use crate::model::{JointVec, RobotModel};
use railmill_core::spec::{Checker, Range};

/// Parameters of the redundancy resolution. Vectors have one entry per joint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RedundancyParams {
    /// Eq. 5 weights w_i (> 0): a larger weight makes joint i move less. Default: the linear
    /// axis 0.05 (it does the travel along the rail), the third joint 3 (the paper weights the
    /// frequently moving third joint), the others 1.
    pub weights: Vec<f64>,
    /// Joint damping T (Eq. 4), diagonal, 1/s.
    pub joint_damping: Vec<f64>,
    /// Gain K on ∇H at acceleration level (Eq. 4), 1/s².
    pub gradient_gain: f64,
    /// Gain K_v on ∇H at velocity level (q̇₀ = −K_v ∇H in Eq. 3), 1/s.
    pub velocity_gradient_gain: f64,
    /// DLS damping always applied (λ_min).
    pub damping_min: f64,
    /// DLS damping added at a singularity (λ_max).
    pub damping_max: f64,
    /// Manipulability w₀ below which the damping grows.
    pub manipulability_threshold: f64,
    /// H(q) term: keep joints away from their limits (weight of the quadratic barrier that acts
    /// within `limit_margin` of a limit: H = Σ ((q − (q_min + b)) / b)² below q_min + b, etc.).
    pub limit_weight: f64,
    /// Per joint, the band b at each end of the range in which the limit term acts, in joint
    /// units (m, rad); at most half the range.
    pub limit_margin: Vec<f64>,
    /// H(q) term: keep the linear axis (joint 0, if prismatic) under the tool: weight on the
    /// squared offset, along the axis, of the tool point from the carriage (m⁻²).
    pub under_tool_weight: f64,
    /// Target offset of the tool point from the carriage along the linear axis (m).
    pub under_tool_offset: f64,
    /// H(q) term: stay near the home posture (weight on Σ ((q − home)/range)²).
    pub posture_weight: f64,
}

impl Default for RedundancyParams {
    fn default() -> Self {
        Self {
            weights: vec![0.05, 1.0, 3.0, 1.0, 1.0, 1.0, 1.0],
            joint_damping: vec![10.0; 7],
            gradient_gain: 25.0,
            velocity_gradient_gain: 5.0,
            damping_min: 1.0e-3,
            damping_max: 0.08,
            manipulability_threshold: 0.02,
            limit_weight: 1.0,
            limit_margin: vec![0.3, 0.35, 0.35, 0.35, 0.35, 0.35, 0.35],
            under_tool_weight: 1.0,
            under_tool_offset: 0.0,
            posture_weight: 0.1,
        }
    }
}

impl RedundancyParams {
    /// Check the parameters against a robot with `n` joints; the error names the key.
    pub fn validate(&self, n: usize) -> Result<(), RobotError> {
        let c = Checker::new("redundancy parameters");
        for (key, v) in [
            ("weights", &self.weights),
            ("joint_damping", &self.joint_damping),
            ("limit_margin", &self.limit_margin),
        ] {
            if v.len() != n {
                let values = format!("{} values", v.len());
                return Err(c
                    .outside(key, values, format_args!("exactly {n} values"))
                    .into());
            }
        }
        for (i, w) in self.weights.iter().enumerate() {
            c.check(&format!("weights[{i}]"), *w, Range::AboveTo(0.0, 1e6))?;
        }
        for (i, t) in self.joint_damping.iter().enumerate() {
            c.range(&format!("joint_damping[{i}]"), *t, 0.0, 1e4)?;
        }
        c.range("gradient_gain", self.gradient_gain, 0.0, 1e6)?;
        c.range(
            "velocity_gradient_gain",
            self.velocity_gradient_gain,
            0.0,
            1e4,
        )?;
        c.range("damping_min", self.damping_min, 0.0, 10.0)?;
        c.range("damping_max", self.damping_max, 0.0, 10.0)?;
        c.range(
            "manipulability_threshold",
            self.manipulability_threshold,
            0.0,
            1e3,
        )?;
        c.range("limit_weight", self.limit_weight, 0.0, 1e6)?;
        c.range("under_tool_weight", self.under_tool_weight, 0.0, 1e6)?;
        c.range("under_tool_offset", self.under_tool_offset, -100.0, 100.0)?;
        c.range("posture_weight", self.posture_weight, 0.0, 1e6)?;
        Ok(())
    }
}

/// Diagnostics of the last solve.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ResolverStatus {
    /// Weighted manipulability √det(J W⁻¹ Jᵀ).
    pub manipulability: f64,
    /// Damping λ used.
    pub damping: f64,
    /// Secondary objective H(q).
    pub h: f64,
}

/// Redundancy resolver (Eqs. 3–5). Holds its parameters as fixed-size vectors; allocation-free.
#[derive(Clone, Debug)]
pub struct RedundancyResolver<const N: usize> {
    params: RedundancyParams,
    w_inv: JointVec<N>,
    t: JointVec<N>,
    home: JointVec<N>,
    /// Limit term: the band edges q_min + b, q_max − b and 1/b, per joint.
    lim_lo: JointVec<N>,
    lim_hi: JointVec<N>,
    inv_b: JointVec<N>,
    /// The gradient factors 2·limit_weight/b and 2·posture_weight/range² per joint (the
    /// posture factor is 0 for a linear axis kept under the tool).
    lim_g: JointVec<N>,
    post_g: JointVec<N>,
    under_tool: bool,
    /// Last solve: det(J W⁻¹ Jᵀ + λ_min² I), λ² (square roots taken in `status()`), and q
    /// and the under-tool error that give H (evaluated in `status()`).
    det: f64,
    lambda2: f64,
    last_q: JointVec<N>,
    last_e_under: f64,
    solved: bool,
}

impl<const N: usize> RedundancyResolver<N> {
    /// A resolver for `model`; the parameters are checked (weights and damping need N values).
    pub fn new(model: &RobotModel<N>, params: RedundancyParams) -> Result<Self, RobotError> {
        params.validate(N)?;
        for (i, b) in params.limit_margin.iter().enumerate() {
            let half = 0.5 * (model.q_max()[i] - model.q_min()[i]);
            Checker::new("redundancy parameters").check_because(
                &format!("limit_margin[{i}]"),
                *b,
                Range::AboveTo(0.0, half),
                format_args!("half the range of joint {i}"),
            )?;
        }
        let b = JointVec::<N>::from_column_slice(&params.limit_margin);
        let (q_min, q_max) = (*model.q_min(), *model.q_max());
        let under_tool = N > 0 && model.is_prismatic(0);
        Ok(Self {
            w_inv: JointVec::from_iterator(params.weights.iter().map(|w| 1.0 / w)),
            t: JointVec::from_column_slice(&params.joint_damping),
            home: model.home(),
            lim_lo: q_min + b,
            lim_hi: q_max - b,
            inv_b: b.map(|b| 1.0 / b),
            lim_g: b.map(|b| 2.0 * params.limit_weight / b),
            post_g: JointVec::from_fn(|i, _| {
                if i == 0 && under_tool {
                    0.0
                } else {
                    let r = q_max[i] - q_min[i];
                    2.0 * params.posture_weight / (r * r)
                }
            }),
            under_tool,
            params,
            det: 0.0,
            lambda2: 0.0,
            last_q: JointVec::zeros(),
            last_e_under: 0.0,
            solved: false,
        })
    }

    pub fn params(&self) -> &RedundancyParams {
        &self.params
    }

    /// Diagnostics of the last call.
    pub fn status(&self) -> ResolverStatus {
        ResolverStatus {
            manipulability: self.det.max(0.0).sqrt(),
            damping: self.lambda2.sqrt(),
            // Before the first solve: 0, as the other two.
            h: if self.solved {
                self.h_at(&self.last_q, self.last_e_under)
            } else {
                0.0
            },
        }
    }

    /// Distance of joint i into the band at either end of its range (at most one of the two
    /// is non-zero, the bands do not overlap: b ≤ half the range), in band widths.
    #[inline(always)]
    fn band(&self, q: &JointVec<N>, i: usize) -> f64 {
        let below = (q[i] - self.lim_lo[i]).min(0.0);
        let above = (q[i] - self.lim_hi[i]).max(0.0);
        (below + above) * self.inv_b[i]
    }

    /// ∇H(q), from the frames and Jacobian in `ws` / `j`, and the under-tool offset error e
    /// (0 when that term is off), which with q gives H ([`Self::h_at`]).
    #[inline(always)]
    fn gradient(
        &self,
        ws: &RobotWorkspace<N>,
        j: &SMatrix<f64, 6, N>,
        q: &JointVec<N>,
    ) -> (JointVec<N>, f64) {
        let p = &self.params;
        let mut g = JointVec::<N>::zeros();
        for i in 0..N {
            let e = self.band(q, i);
            let d = q[i] - self.home[i];
            g[i] = self.lim_g[i] * e + self.post_g[i] * d;
        }
        let mut e_under = 0.0;
        if self.under_tool && p.under_tool_weight > 0.0 {
            // e = z₀·(p_tool − p₀) − offset; p₀ moves with q₀ along z₀, z₀ is constant.
            let z0 = ws.r_w[0].column(2);
            let e = z0.dot(&(ws.tool_p - ws.p_w[0])) - p.under_tool_offset;
            for k in 0..N {
                let de = z0.dot(&j.fixed_view::<3, 1>(0, k)) - if k == 0 { 1.0 } else { 0.0 };
                g[k] += p.under_tool_weight * 2.0 * e * de;
            }
            e_under = e;
        }
        (g, e_under)
    }

    /// H(q) for the under-tool error `e_under` of [`Self::gradient`] (not on the hot path: the
    /// solves keep q and e, and `status()` evaluates H from them).
    fn h_at(&self, q: &JointVec<N>, e_under: f64) -> f64 {
        let p = &self.params;
        let mut h = 0.0;
        for i in 0..N {
            let e = self.band(q, i);
            let d = q[i] - self.home[i];
            h += p.limit_weight * e * e + self.post_g[i] * 0.5 * d * d;
        }
        if self.under_tool && p.under_tool_weight > 0.0 {
            h += p.under_tool_weight * e_under * e_under;
        }
        h
    }

    /// The system [J W⁻¹ Jᵀ | task − J u] (columns, on the lanes `l`).
    #[inline(always)]
    fn system<L: Lanes>(
        &self,
        l: L,
        j: &SMatrix<f64, 6, N>,
        task: &Vector6<f64>,
        u: &JointVec<N>,
    ) -> Spd6System<L> {
        // One pass over the columns j_k of J: the right-hand side task − J u, and A₀ = J W⁻¹ Jᵀ = Σ_k w_k⁻¹ j_k j_kᵀ by rank-one updates of its
        // blocks (t = w_k⁻¹ j_k): rows 0–3 of columns 0–3 (four 4-lane updates), rows 4 and 5
        // of columns 0–3 (two 4-lane updates, which by symmetry are also rows 0–3 of columns
        // 4 and 5) and rows 4–5 of columns 4 and 5 (two 2-lane updates).
        let zero = Col::new(l, [0.0; 6]);
        let mut blk = [zero.lo; 4];
        let (mut b4, mut b5) = (zero.lo, zero.lo);
        let (mut t4, mut t5) = (zero.hi, zero.hi);
        let mut rhs = Col::new(l, (*task).into());
        for k in 0..N {
            let jk: [f64; 6] = j.fixed_view::<6, 1>(0, k).into_owned().into();
            let col = Col::new(l, jk);
            let t = col.scale(l, self.w_inv[k]);
            for (c, bc) in blk.iter_mut().enumerate() {
                *bc = l.add4(*bc, l.mul4(t.lo, l.splat4(jk[c])));
            }
            let [t_4, t_5] = l.a2(t.hi);
            b4 = l.add4(b4, l.mul4(col.lo, l.splat4(t_4)));
            b5 = l.add4(b5, l.mul4(col.lo, l.splat4(t_5)));
            t4 = l.add2(t4, l.mul2(t.hi, l.splat2(jk[4])));
            t5 = l.add2(t5, l.mul2(t.hi, l.splat2(jk[5])));
            rhs = rhs.sub_scaled(l, col, u[k]);
        }
        let (r4, r5) = (l.a4(b4), l.a4(b5));
        let c = |i: usize| Col {
            lo: blk[i],
            hi: l.v2([r4[i], r5[i]]),
        };
        let (c4, c5) = (Col { lo: b4, hi: t4 }, Col { lo: b5, hi: t5 });
        Spd6System::new(l, [c(0), c(1), c(2), c(3), c4, c5, rhs])
    }

    /// `u + J# (task − J u)` with the damping schedule, on the lanes `l` (AVX2 in the AVX2
    /// copy: the same arithmetic either way, `lanes`).
    #[inline(always)]
    fn solve<L: Lanes>(
        &mut self,
        l: L,
        j: &SMatrix<f64, 6, N>,
        task: &Vector6<f64>,
        u: &JointVec<N>,
    ) -> JointVec<N> {
        let p = &self.params;
        // The system is formed again (not copied) on the rare branch where the damping grows,
        // so that no copy of it is kept across the first elimination.
        let mut f = self.system(l, j, task, u);
        let lmin2 = p.damping_min * p.damping_min;
        let mut lambda2 = lmin2;
        f.add_diagonal(lmin2);
        // Manipulability w = √det(J W⁻¹ Jᵀ + λ_min² I) from the same elimination (det = the
        // product of its pivots); w < w₀ is tested as det < w₀² (no square root unless the
        // damping has to grow).
        let first = f.eliminate();
        let det = first.unwrap_or(0.0);
        let w0 = p.manipulability_threshold;
        let mut ok = first.is_some();
        if det < w0 * w0 {
            let r = 1.0 - det.sqrt() / w0;
            lambda2 = lmin2 + p.damping_max * p.damping_max * r * r;
            f = self.system(l, j, task, u);
            f.add_diagonal(lambda2);
            ok = f.eliminate().is_some();
        }
        self.det = det;
        self.lambda2 = lambda2;
        if !ok {
            return *u;
        }
        let y = f.solution();
        let mut qd = *u;
        // q̇ = u + W⁻¹ Jᵀ y.
        for k in 0..N {
            let jk: [f64; 6] = j.fixed_view::<6, 1>(0, k).into_owned().into();
            qd[k] += self.w_inv[k] * Col::new(l, jk).dot(l, y);
        }
        qd
    }

    crate::simd::simd_entry! {
        /// Eq. 3 (+ Eq. 5): joint velocities for the tool twist `[v; ω]` (world-aligned, at
        /// the tool point), with q̇₀ = −K_v ∇H(q) in the null space. Updates the workspace
        /// frames.
        pub fn velocity(
            &mut self,
            m: &RobotModel<N>,
            ws: &mut RobotWorkspace<N>,
            q: &JointVec<N>,
            twist: &Vector6<f64>,
        ) -> JointVec<N> => velocity_impl(lanes) in RedundancyResolver<N> {
            update_frames_lanes(lanes, m, ws, q);
            let j = jacobian_from_ws(m, ws);
            let (g, e_under) = self.gradient(ws, &j, q);
            (self.last_q, self.last_e_under, self.solved) = (*q, e_under, true);
            let u = g * (-self.params.velocity_gradient_gain);
            self.solve(lanes, &j, twist, &u)
        }
    }

    crate::simd::simd_entry! {
        /// Eq. 4 (+ Eq. 5): joint accelerations for the tool acceleration `[p̈; ω̇]`
        /// (world-aligned, at the tool point), with −T q̇ − K ∇H(q) in the null space. Updates
        /// the workspace frames.
        pub fn acceleration(
            &mut self,
            m: &RobotModel<N>,
            ws: &mut RobotWorkspace<N>,
            q: &JointVec<N>,
            qd: &JointVec<N>,
            acc: &Vector6<f64>,
        ) -> JointVec<N> => acceleration_impl(lanes) in RedundancyResolver<N> {
            update_frames_lanes(lanes, m, ws, q);
            let j = jacobian_from_ws(m, ws);
            let jdqd = jdot_qdot_from_ws(m, ws, qd);
            let (g, e_under) = self.gradient(ws, &j, q);
            (self.last_q, self.last_e_under, self.solved) = (*q, e_under, true);
            let u = -self.t.component_mul(qd) - g * self.params.gradient_gain;
            self.solve(lanes, &j, &(acc - jdqd), &u)
        }
    }

    /// H(q) and its gradient at `q` (updates the workspace frames).
    pub fn objective_at(
        &self,
        m: &RobotModel<N>,
        ws: &mut RobotWorkspace<N>,
        q: &JointVec<N>,
    ) -> (f64, JointVec<N>) {
        update_frames(m, ws, q);
        let j = jacobian_from_ws(m, ws);
        let (g, e_under) = self.gradient(ws, &j, q);
        (self.h_at(q, e_under), g)
    }
}
