//! FDAFC normal force–displacement loop (Eqs. 18–29): the admittance of Eq. 18 with M_d, C_d,
//! K_d adapted by gradient descent (Eq. 27) on E(k) = ½e_f² (Eq. 26), the plant Jacobian
//! estimated by the RBF identifier (Eq. 25), the damping condition kept by projection, and the
//! Lyapunov function of Eq. 29 computed as a diagnostic.

use nalgebra::Vector3;

use crate::admittance::Admittance;
use crate::params::{DampingCondition, NormalParams};
use crate::rbf::Rbf;

/// The numeric settings of the normal loop (slewed on a parameter change).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalCfg {
    pub m0: f64,
    pub c0: f64,
    pub k0: f64,
    pub m_lo: f64,
    pub m_hi: f64,
    pub c_lo: f64,
    pub c_hi: f64,
    pub k_lo: f64,
    pub k_hi: f64,
    pub condition: DampingCondition,
    pub zeta_max: f64,
    pub k_contact_min: f64,
    pub eta_m: f64,
    pub eta_c: f64,
    pub eta_k: f64,
    pub x_s: f64,
    pub v_s: f64,
    pub a_s: f64,
    pub f_s: f64,
    /// Saturation of the normalised force error in the gradient law.
    pub g_max: f64,
    pub adapt: bool,
}

impl NormalCfg {
    pub fn from_params(n: &NormalParams, adapt: bool) -> Self {
        Self {
            m0: n.m_d_kg,
            c0: n.c_d_ns_per_m,
            k0: n.k_d_n_per_m,
            m_lo: n.m_min_kg,
            m_hi: n.m_max_kg,
            c_lo: n.c_min_ns_per_m,
            c_hi: n.c_max_ns_per_m,
            k_lo: n.k_min_n_per_m,
            k_hi: n.k_max_n_per_m,
            condition: n.damping_condition,
            zeta_max: n.zeta_max,
            k_contact_min: n.k_contact_min_n_per_mm * 1000.0,
            eta_m: n.eta_m_per_s,
            eta_c: n.eta_c_per_s,
            eta_k: n.eta_k_per_s,
            x_s: n.x_scale_mm / 1000.0,
            v_s: n.v_scale_mm_s / 1000.0,
            a_s: n.a_scale_mm_s2 / 1000.0,
            f_s: n.force_scale_n,
            g_max: n.gradient_error_limit_n / n.force_scale_n,
            adapt,
        }
    }
    /// The stiffness the damping condition is kept on for a given K_d.
    pub fn k_condition(&self, k: f64) -> f64 {
        match self.condition {
            DampingCondition::Desired => k,
            DampingCondition::Contact => k + self.k_contact_min,
        }
    }
}

/// Eq. 29 with e the contact error coordinate (see the mapping document):
/// V = ½M/C(Ke + Cė)² + ½(M²K/C − MC)ė² + ½KCe² (+ ½‖W̃‖², reported separately).
/// Positive definite for every M, C, K > 0 (its quadratic form has determinant
/// M³K³/C² > 0); with constant parameters and M ë + C ė + K e = 0, dV/dt = −K²e² (Eq. 31).
pub fn lyapunov(m: f64, c: f64, k: f64, e: f64, e_dot: f64) -> f64 {
    0.5 * m / c * (k * e + c * e_dot).powi(2)
        + 0.5 * (m * m * k / c - m * c) * e_dot * e_dot
        + 0.5 * k * c * e * e
}

/// Output of one normal-loop update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NormalOut {
    pub x: f64,
    pub v: f64,
    pub a: f64,
    pub x_clamped: bool,
    pub constrained: bool,
    pub jacobian: f64,
    pub lyapunov: f64,
    pub id_error: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalLoop {
    pub cfg: NormalCfg,
    pub adm: Admittance,
    pub rbf: Rbf,
    pub m: f64,
    pub c: f64,
    pub k: f64,
}

impl NormalLoop {
    pub fn new(cfg: NormalCfg, rbf: Rbf) -> Self {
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

    /// Normalised impedance state [e_K, e_C, e_M] (Eq. 24).
    pub fn regressor(&self) -> Vector3<f64> {
        Vector3::new(
            self.adm.x / self.cfg.x_s,
            self.adm.v / self.cfg.v_s,
            self.adm.a / self.cfg.a_s,
        )
    }

    /// Keep M, C, K in their bounds and C < 2ζ_max√(M·K_cond) (⇔ M²K C⁻¹ > M C with margin).
    /// Returns true when a constraint was active.
    pub fn project(&mut self) -> bool {
        let c = &self.cfg;
        let (m0, c0, k0) = (self.m, self.c, self.k);
        self.m = self.m.clamp(c.m_lo, c.m_hi);
        self.k = self.k.clamp(c.k_lo, c.k_hi);
        let c_cond = 2.0 * c.zeta_max * (self.m * c.k_condition(self.k)).sqrt();
        self.c = self.c.clamp(c.c_lo, c.c_hi.min(c_cond));
        (m0, c0, k0) != (self.m, self.c, self.k)
    }

    /// One cycle: E = F_dd − F_n, f_n = measured F_n.
    pub fn update(
        &mut self,
        e_f: f64,
        f_n: f64,
        in_contact: bool,
        dt: f64,
        x_min: f64,
        x_max: f64,
    ) -> NormalOut {
        let cfg = self.cfg;
        // The state that produced the force now measured.
        let xi = self.regressor();
        self.rbf.forward(&xi);
        let id_error = self.rbf.learn(f_n / cfg.f_s);
        // Eq. 25, then projected onto the set the physics allows: in contact ∂F_n/∂x_c is at
        // least the lowest contact stiffness expected (k_contact_min); out of contact it is 0.
        // (A projection of the estimate onto the known parameter set, as in standard adaptive
        // control: an identifier fed by a slowly varying operating point is not persistently
        // excited, so its slope alone can have either sign.)
        let j_rbf = self.rbf.jacobian_at_last(&xi) * cfg.f_s / cfg.x_s;
        let jacobian = if in_contact {
            j_rbf.max(cfg.k_contact_min)
        } else {
            0.0
        };
        let j_n = jacobian * cfg.x_s / cfg.f_s;
        let mut constrained = false;
        if cfg.adapt && in_contact {
            // Eq. 27: Δθ = −η ∂E/∂θ, ∂E/∂θ = −e_f·(∂F_n/∂x_c)·(∂x_c/∂θ) and
            // ∂x_c/∂θ = −(dt/D)[e_K, e_C, e_M] (admittance.rs); the positive factor dt/D and the
            // scales are absorbed in η (fraction of the bound range per second).
            // The normalised error is saturated at ±g_max so that a large transient (a stiffness
            // jump) cannot step the parameters faster than the time-scale separation the rates
            // were designed for (a standard robustification of gradient laws).
            let g = (e_f / cfg.f_s).clamp(-cfg.g_max, cfg.g_max) * j_n;
            self.k -= cfg.eta_k * dt * (cfg.k_hi - cfg.k_lo) * g * xi.x;
            self.c -= cfg.eta_c * dt * (cfg.c_hi - cfg.c_lo) * g * xi.y;
            self.m -= cfg.eta_m * dt * (cfg.m_hi - cfg.m_lo) * g * xi.z;
        }
        constrained |= self.project();
        let x_clamped = self.adm.step(e_f, self.m, self.c, self.k, dt, x_min, x_max);
        // Lyapunov diagnostic on the contact error coordinate e = x_c − x_eq = (K x_c − E)/K_eff.
        let k_eff = self.k + if in_contact { jacobian } else { 0.0 };
        let e = (self.k * self.adm.x - e_f) / k_eff;
        let v = lyapunov(self.m, self.c, k_eff, e, self.adm.v) + 0.5 * id_error * id_error;
        NormalOut {
            x: self.adm.x,
            v: self.adm.v,
            a: self.adm.a,
            x_clamped,
            constrained,
            jacobian,
            lyapunov: v,
            id_error,
        }
    }
}
