//! FDAFC as the paper prints it (Sections 4.2–4.3, Eqs. 12–29): the `fdafc-paper` controller.
//! Three typos are corrected, each with a test named after its equation (`eq12_*`, `eq15_*`,
//! `eq28_*`); nothing is added.
//!
//! * Tangential loop (Eqs. 12–13): the proportional law v_c = z·(F_t − F_dt) (Eq. 12's sign
//!   corrected: the feed slows when the force is above its reference), v_t = v_d − v_c, with
//!   the feed-per-tooth normalisation of Section 4.1, z = g·v_d/(κ·max(F_dt, F_floor)). The
//!   correction is bounded as Section 4.2 states it, (f̄_z − f_z)/f_z ∈ [−δ_f, δ_f]. Out of
//!   contact (F_t = 0) the feed is the nominal one ("only speed control").
//! * Reference update (Eqs. 14–17): F_dd = f_dn·(f_z/f̄_z)·[1 + γ(f_z − f̄_z)/f̄_z], Eq. 17 with
//!   the ratio of Eq. 15 turned the right way up ([`crate::tangential::normal_reference`],
//!   `Scheduled`), evaluated on the saturated correction.
//! * Normal loop (Eqs. 18–29): the admittance M_d ẍ_c + C_d ẋ_c + K_d x_c = E, E = F_dd − F_n
//!   (Eq. 18, position-based); the RBF network of Eqs. 19–22 identifies the normalised measured
//!   force y = F_n/F_s online as a function of E_net = [e_K, e_C, e_M] = [x_c, ẋ_c, ẍ_c]
//!   normalised (Eqs. 23–24), its weights updated by the normalised LMS rule (the reading of
//!   Eq. 28 whose printed shapes do not compose); its Jacobian ∂y/∂e_K (Eq. 25) drives the
//!   gradient law of Eq. 27 on M_d, C_d, K_d every cycle on E(k) = ½e(k)² (Eq. 26); the
//!   parameters are kept in their bounds and on the paper's condition M_d²K_dC_d⁻¹ > M_dC_d
//!   (C_d ≤ 2ζ_max√(M_dK_d), ζ_max < ½). Eq. 29 is computed as a diagnostic on e = x_c (Eq. 23).
//!
//! What the scheme relies on: the network learns the slope ∂F_n/∂x_c only from the motion of
//! the impedance state itself; with the paper's learning rate the normalised update fits the
//! current force every cycle, and in a steady cut x_c hardly moves, so the slope is identified
//! only while the state is excited (contact onset, reference steps, stiffness changes).
//! [`railmill_core::cycle::Diagnostics::jacobian`] reports the Jacobian the law uses (N/m), so
//! its identification can be measured against the true contact stiffness.

use nalgebra::Vector3;

use crate::admittance::Admittance;
use railmill_core::cycle::ControllerOutput;

use crate::fdafc::lyapunov;
use crate::force_controller::{ControllerInput, ForceController};
use crate::laws::Common;
use crate::params::{ControlParams, FdafcPaperParams, GradientSign, ReferenceLaw};
use crate::rbf::Rbf;
use crate::tangential::normal_reference;

railmill_core::slewed! {
    /// The numeric settings of the paper's loops (from `fdafc_paper`; `kappa`, `force_floor`,
    /// `bound` and `gamma` from the shared `tangential` and `coupling` keys): on a parameter
    /// change each `slew` field moves toward its new value with the slew time constant, each
    /// `snap` field takes it at once.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub(crate) struct PaperCfg from(q: FdafcPaperParams, p: &ControlParams) {
        /// g of z = g·v_d/(κ·max(F_dt, F_floor)).
        slew pub feed_gain: f64 [feed_gain],
        slew pub kappa: f64 = p.tangential.force_exponent,
        slew pub force_floor: f64 = p.tangential.force_floor_n,
        /// δ_f.
        slew pub bound: f64 = p.tangential.feed_bound,
        /// γ of Eqs. 16–17.
        slew pub gamma: f64 = p.coupling.gamma,
        slew pub m0: f64 [m_d_kg],
        slew pub c0: f64 [c_d_ns_per_m],
        slew pub k0: f64 [k_d_n_per_m],
        slew pub m_lo: f64 [m_min_kg],
        slew pub m_hi: f64 [m_max_kg],
        slew pub c_lo: f64 [c_min_ns_per_m],
        slew pub c_hi: f64 [c_max_ns_per_m],
        slew pub k_lo: f64 [k_min_n_per_m],
        slew pub k_hi: f64 [k_max_n_per_m],
        slew pub zeta_max: f64 [zeta_max],
        slew pub eta_m: f64 [eta_m_per_s],
        slew pub eta_c: f64 [eta_c_per_s],
        slew pub eta_k: f64 [eta_k_per_s],
        snap pub sign: GradientSign [gradient_sign],
        slew pub x_s: f64 [x_scale_mm],
        slew pub v_s: f64 [v_scale_mm_s],
        slew pub a_s: f64 [a_scale_mm_s2],
        slew pub f_s: f64 [force_scale_n],
    }
}

/// Eqs. 12–13 (sign of Eq. 12 corrected) with Section 4.2's bound: the corrected feed speed
/// v_t, m/s, from the tangential force F_t and its reference F_dt at the nominal feed v_d.
/// `active` = in contact; out of contact the feed is v_d.
pub(crate) fn paper_feed(
    f_t: f64,
    f_t_ref: f64,
    v_d: f64,
    active: bool,
    c: &PaperCfg,
) -> (f64, bool) {
    if !active {
        return (v_d, false);
    }
    // z = g·v_d/(κ·max(F_dt, F_floor)); v_c = z·(F_t − F_dt) (Eq. 12, sign corrected).
    let z = c.feed_gain * v_d / (c.kappa * f_t_ref.max(c.force_floor));
    let v_c = z * (f_t - f_t_ref);
    let v_t = v_d - v_c;
    // (f̄_z − f_z)/f_z = (v_d − v_t)/v_t ∈ [−δ_f, δ_f]: v_t ∈ [v_d/(1 + δ_f), v_d/(1 − δ_f)].
    let (lo, hi) = (v_d / (1.0 + c.bound), v_d / (1.0 - c.bound));
    let v = v_t.max(lo).min(hi);
    (v, v != v_t)
}

/// The paper's normal loop: admittance (Eq. 18), RBF identifier (Eqs. 19–24, 28), its
/// Jacobian (Eq. 25) and the gradient law (Eqs. 26–27) under the condition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PaperNormal {
    pub cfg: PaperCfg,
    pub adm: Admittance,
    pub rbf: Rbf,
    pub m: f64,
    pub c: f64,
    pub k: f64,
}

/// Output of one update of [`PaperNormal`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct PaperNormalOut {
    pub x: f64,
    pub v: f64,
    pub a: f64,
    pub x_clamped: bool,
    pub constrained: bool,
    /// Eq. 25's Jacobian in SI, N/m.
    pub jacobian: f64,
    /// Identification error y − y_m (normalised).
    pub id_error: f64,
    pub lyapunov: f64,
}

impl PaperNormal {
    pub fn new(cfg: PaperCfg, rbf: Rbf) -> Self {
        Self {
            cfg,
            adm: Admittance::default(),
            rbf,
            m: cfg.m0,
            c: cfg.c0,
            k: cfg.k0,
        }
    }
    pub fn reset(&mut self) {
        self.adm = Admittance::default();
        self.rbf.reset();
        self.m = self.cfg.m0;
        self.c = self.cfg.c0;
        self.k = self.cfg.k0;
    }
    /// E_net = [e_K, e_C, e_M] normalised (Eq. 24).
    pub fn regressor(&self) -> Vector3<f64> {
        Vector3::new(
            self.adm.x / self.cfg.x_s,
            self.adm.v / self.cfg.v_s,
            self.adm.a / self.cfg.a_s,
        )
    }
    /// M_d, C_d, K_d into their bounds, then C_d onto the condition
    /// M_d²K_dC_d⁻¹ > M_dC_d ⇔ C_d < √(M_dK_d), kept as C_d ≤ 2ζ_max√(M_dK_d) (ζ_max < ½; the
    /// condition wins over C_d's lower bound). Returns true when something was moved.
    pub fn project(&mut self) -> bool {
        let c = &self.cfg;
        let before = (self.m, self.c, self.k);
        self.m = self.m.clamp(c.m_lo, c.m_hi);
        self.k = self.k.clamp(c.k_lo, c.k_hi);
        let c_cond = 2.0 * c.zeta_max * (self.m * self.k).sqrt();
        self.c = self.c.max(c.c_lo).min(c.c_hi).min(c_cond);
        before != (self.m, self.c, self.k)
    }
    /// One cycle: `f_dd` = F_dd, `f_n` = measured F_n; x_c within `x_lim`, ẋ_c within `v_lim`.
    pub fn update(
        &mut self,
        f_dd: f64,
        f_n: f64,
        dt: f64,
        x_lim: (f64, f64),
        v_lim: (f64, f64),
    ) -> PaperNormalOut {
        let cfg = self.cfg;
        let e = f_dd - f_n;
        // The state that produced the force now measured (Eqs. 23–24).
        let xi = self.regressor();
        self.rbf.forward(&xi);
        let id_error = self.rbf.learn(f_n / cfg.f_s);
        // Eq. 25: ∂y/∂e_K in normalised units.
        let j_n = self.rbf.jacobian_at_last(&xi);
        // Eq. 27 on E(k) = ½e(k)² (Eq. 26), e the force error normalised by F_s; the rates are
        // fractions of each parameter's range per second, so Δθ = ±η_θ·dt·Δθ_range·e·J·ξ_θ.
        let s = match cfg.sign {
            GradientSign::Printed => 1.0,
            GradientSign::Descent => -1.0,
        };
        let g = s * (e / cfg.f_s) * j_n * dt;
        self.k += cfg.eta_k * (cfg.k_hi - cfg.k_lo) * g * xi.x;
        self.c += cfg.eta_c * (cfg.c_hi - cfg.c_lo) * g * xi.y;
        self.m += cfg.eta_m * (cfg.m_hi - cfg.m_lo) * g * xi.z;
        let constrained = self.project();
        let x_clamped = self
            .adm
            .step_limited(e, [self.m, self.c, self.k], dt, x_lim, v_lim);
        let v =
            lyapunov(self.m, self.c, self.k, self.adm.x, self.adm.v) + 0.5 * id_error * id_error;
        PaperNormalOut {
            x: self.adm.x,
            v: self.adm.v,
            a: self.adm.a,
            x_clamped,
            constrained,
            jacobian: j_n * cfg.f_s / cfg.x_s,
            id_error,
            lyapunov: v,
        }
    }
}

/// `fdafc-paper`: both loops and the reference update, as printed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FdafcPaper {
    pub common: Common,
    pub normal: PaperNormal,
    target: (Common, PaperCfg),
    slewing: f64,
}

impl FdafcPaper {
    pub fn new(p: &ControlParams) -> Self {
        let common = Common::from(p);
        let cfg = PaperCfg::from_params(&p.fdafc_paper, p);
        let q = &p.fdafc_paper;
        let rbf = Rbf::new(q.rbf_centre_radius, q.rbf_learning_rate);
        Self {
            common,
            normal: PaperNormal::new(cfg, rbf),
            target: (common, cfg),
            slewing: 0.0,
        }
    }
    pub(crate) fn set_target(&mut self, p: &ControlParams) {
        self.common.slew_tau = p.slew.time_constant_s;
        let t = Self::new(p);
        self.target = (t.common, t.normal.cfg);
        self.normal.rbf.eta = t.normal.rbf.eta;
        self.slewing = 20.0 * self.common.slew_tau + 1e-12;
    }
    fn slew(&mut self, dt: f64) {
        let Some(a) = self.common.slew_step(&mut self.slewing, dt) else {
            return;
        };
        let (tc, tn) = self.target;
        self.common.slew(&tc, a);
        self.normal.cfg.slew_toward(&tn, a);
    }
}

impl ForceController for FdafcPaper {
    fn update(&mut self, input: &ControllerInput, dt: f64) -> ControllerOutput {
        self.slew(dt);
        let (f_t, f_n) = self.common.forces(input);
        let v_d = input.path.feed_nominal;
        let cfg = self.normal.cfg;
        let (feed, saturated) = paper_feed(f_t, input.path.f_t_ref, v_d, input.in_contact, &cfg);
        let u = if v_d > 0.0 { feed / v_d - 1.0 } else { 0.0 };
        // Eq. 17 (ratio of Eq. 15 corrected) on the already saturated correction.
        let f_dd = normal_reference(
            input.path.f_n_ref,
            u,
            ReferenceLaw::Scheduled,
            cfg.kappa,
            cfg.gamma,
            f64::INFINITY,
        );
        let v_lim = self
            .common
            .rate_bounds(input.in_contact, self.normal.adm.x, dt);
        let n = self
            .normal
            .update(f_dd, f_n, dt, (self.common.x_min, self.common.x_max), v_lim);
        let mut out = self.common.base_output(input, feed);
        out.x_c = n.x;
        out.x_c_rate = n.v;
        out.x_c_acc = n.a;
        out.f_n_ref = f_dd;
        out.diag.m_d = self.normal.m;
        out.diag.c_d = self.normal.c;
        out.diag.k_d = self.normal.k;
        out.diag.lyapunov = n.lyapunov;
        out.diag.jacobian = n.jacobian;
        out.diag.jacobian_rbf = n.jacobian;
        out.diag.feed_correction = u;
        out.diag.feed_saturated = saturated;
        out.diag.x_c_saturated = n.x_clamped;
        out.diag.mck_constrained = n.constrained;
        out
    }
    fn reset(&mut self) {
        self.normal.reset();
        self.common.x_touch = f64::NEG_INFINITY;
        self.common.was_in_contact = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::force_controller::PathState;
    use railmill_core::cycle::ContactWrench;

    fn params() -> ControlParams {
        ControlParams::preset("paper").unwrap()
    }

    fn input(f_t: f64, f_n: f64, in_contact: bool) -> ControllerInput {
        ControllerInput {
            wrench: ContactWrench::from_magnitudes(f_t, f_n),
            in_contact,
            path: PathState {
                s: 0.0,
                feed_nominal: 0.005,
                f_t_ref: 30.0,
                f_n_ref: 50.0,
            },
            ..Default::default()
        }
    }

    /// Eq. 12 printed, (V_d − V) = z(F_dt − F_t) with v_t = v_d − v_c, raises the feed when the
    /// force is above its reference; the corrected sign slows it, by z·(F_t − F_dt) with
    /// z = g·v_d/(κ·F_dt), and the bound holds (f̄_z − f_z)/f_z within ±δ_f as Section 4.2
    /// states it.
    #[test]
    fn eq12_sign_corrected_slows_the_feed_when_the_force_is_high() {
        let p = params();
        let c = PaperCfg::from_params(&p.fdafc_paper, &p);
        let v_d = 0.005;
        let (f_t, f_ref) = (33.0, 30.0);
        let z = c.feed_gain * v_d / (c.kappa * f_ref);
        let (v, sat) = paper_feed(f_t, f_ref, v_d, true, &c);
        assert!(!sat);
        assert!((v - (v_d - z * (f_t - f_ref))).abs() < 1e-15);
        assert!(v < v_d, "corrected: slower ({v})");
        let printed = v_d - z * (f_ref - f_t);
        assert!(printed > v_d, "as printed: faster ({printed})");
        // Far too heavy / far too light: the bound on (f̄_z − f_z)/f_z = (v_d − v)/v.
        for (f_t, rho) in [(300.0, c.bound), (0.1, -c.bound)] {
            let (v, sat) = paper_feed(f_t, f_ref, v_d, true, &c);
            assert!(sat);
            assert!(((v_d - v) / v - rho).abs() < 1e-12, "{f_t}: {v}");
        }
        // Out of contact: only speed control.
        assert_eq!(paper_feed(0.0, f_ref, v_d, false, &c), (v_d, false));
    }

    /// Eq. 15 as printed, f_dd/f_dn = f̄_z k(f̄_z)/(f_z k(f_z)), raises the expected normal force
    /// when the feed slows; Eq. 14 (F ∝ f_z^0.75) lowers it. The controller's F_dd after a heavy
    /// tangential force (feed slowed) is below f_dn, and equals Eq. 17 with the ratio corrected.
    #[test]
    fn eq15_ratio_corrected_a_slower_feed_lowers_the_normal_reference() {
        let p = params();
        let mut c = FdafcPaper::new(&p);
        let o = c.update(&input(36.0, 50.0, true), 1e-3);
        let u = o.feed_speed / 0.005 - 1.0;
        assert!(u < 0.0, "feed slowed: {u}");
        assert!(o.f_n_ref < 50.0, "corrected: lower F_dd ({})", o.f_n_ref);
        let gamma = p.coupling.gamma;
        assert!((o.f_n_ref - 50.0 * (1.0 + u) * (1.0 + gamma * u)).abs() < 1e-12);
        // As printed the ratio is f̄_z/f_z (> 1 here) times the schedule.
        let printed = 50.0 / (1.0 + u) * (1.0 + gamma * (-u / (1.0 + u)));
        assert!(printed > 50.0, "as printed: higher ({printed})");
    }

    /// Eq. 28 as printed, dW̃/dt = ½e²W̃PR with W̃ = W* − W, needs the unknown optimal weights and
    /// mixes a 6×1, a 1×6 and a 6×1 factor into a 6×1 rate only by reading PR as a scalar. The
    /// reading implemented is the standard identifier update of the 6-vector W, Δw_j =
    /// η(y − y_m)r_j/(ε + RᵀR): each step moves W along R only, and at a fixed input it removes
    /// the fraction η·RᵀR/(ε + RᵀR) of the identification error.
    #[test]
    fn eq28_dimensions_corrected_weights_move_along_r_and_the_error_contracts() {
        let eta = 0.5;
        let mut n = crate::rbf::Rbf::new(0.5, eta);
        let xi = Vector3::new(0.3, -0.2, 0.1);
        let y = 0.7;
        let mut err_prev = f64::NAN;
        for k in 0..5 {
            let w0 = *n.weights();
            n.forward(&xi);
            let err = n.learn(y);
            let dw: Vec<f64> = n.weights().iter().zip(w0).map(|(a, b)| a - b).collect();
            // Δw ∥ R: every component is the same multiple of r_j.
            let r: Vec<f64> = n
                .centres()
                .iter()
                .map(|c| (-(xi - c).norm_squared() / (2.0 * n.width().powi(2))).exp())
                .collect();
            let rr: f64 = r.iter().map(|r| r * r).sum();
            for (d, rj) in dw.iter().zip(&r) {
                assert!((d - eta * err * rj / (1e-6 + rr)).abs() < 1e-12);
            }
            if k > 0 {
                let expect = 1.0 - eta * rr / (1e-6 + rr);
                assert!((err / err_prev - expect).abs() < 1e-9, "{}", err / err_prev);
            }
            err_prev = err;
        }
    }

    /// Eq. 27 as printed: with a positive force error, a positive Jacobian and x_c > 0 the
    /// stiffness K_d rises (ΔK_d = η_k·e·J·e_K); the descent reading lowers it. Both keep the
    /// bounds and the paper's condition C_d ≤ 2ζ_max√(M_dK_d) after every step.
    #[test]
    fn eq27_printed_sign_and_the_condition_kept() {
        let p = params();
        for (sign, rises) in [
            (GradientSign::Printed, true),
            (GradientSign::Descent, false),
        ] {
            let mut cfg = PaperCfg::from_params(&p.fdafc_paper, &p);
            cfg.sign = sign;
            let mut rbf = Rbf::new(0.5, 0.5);
            // Teach the network a positive slope y = 0.6·e_K around the origin.
            for i in 0..4000 {
                let s = (i as f64 * 0.37).sin();
                let xi = Vector3::new(s, 0.0, 0.0);
                rbf.forward(&xi);
                rbf.learn(0.6 * s);
            }
            let mut n = PaperNormal::new(cfg, rbf);
            n.adm.x = 0.5 * cfg.x_s;
            let k0 = n.k;
            let j = n.rbf.jacobian(&n.regressor());
            assert!(j > 0.0, "taught slope {j}");
            // F_n below F_dd: e > 0. The learning step moves the network too (it identifies
            // y = F_n/F_s at this state), so use the force the taught network predicts.
            let f_n = 0.6 * 0.5 * cfg.f_s;
            n.update(f_n + 5.0, f_n, 1e-3, (-0.01, 0.02), (-1.0, 1.0));
            assert_eq!(n.k > k0, rises, "{sign:?}: K_d {k0} → {}", n.k);
        }
        // The condition after arbitrary steps.
        let mut n = PaperNormal::new(
            PaperCfg::from_params(&p.fdafc_paper, &p),
            Rbf::new(0.5, 0.5),
        );
        for i in 0..20_000 {
            let t = i as f64 * 1e-3;
            let f_n = 50.0 + 40.0 * (7.0 * t).sin() + 30.0 * (0.3 + 23.0 * t).cos();
            n.update(50.0, f_n, 1e-3, (-0.01, 0.02), (-1.0, 1.0));
            let c = &n.cfg;
            assert!(n.m >= c.m_lo && n.m <= c.m_hi && n.k >= c.k_lo && n.k <= c.k_hi);
            assert!(n.c <= 2.0 * c.zeta_max * (n.m * n.k).sqrt() * (1.0 + 1e-12));
            assert!(n.m * n.m * n.k / n.c > n.m * n.c, "M²K/C > MC at step {i}");
        }
    }
}
