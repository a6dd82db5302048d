//! Position-based impedance (admittance) of Eq. 18, M ẍ_c + C ẋ_c + K x_c = E, discretised
//! with the implicit (backward) Euler rule:
//!
//! v⁺ = (E + M v/dt − K x) / D,  D = M/dt + C + K·dt,  x⁺ = x + dt·v⁺,  a⁺ = (v⁺ − v)/dt.
//!
//! The map (x, v) → (x⁺, v⁺) has the eigenvalues 1/(1 − λ·dt) of the continuous poles λ; for
//! every M > 0, C ≥ 0, K > 0 they lie inside the unit circle, so the filter is stable at any
//! sampling rate for the whole range the adaptation may reach (A-stable). Its parameter
//! sensitivities are exactly the paper's regressor: ∂x⁺/∂[K, C, M] = −(dt/D)·[x⁺, v⁺, a⁺]
//! (= −(dt/D)·[e_K, e_C, e_M] of Eq. 24), used by the gradient law of Eq. 27.
//! The state is clamped to [x_min, x_max] with the velocity zeroed there (anti-windup).
//! [`Admittance::step_limited`] also bounds the velocity to [v_lo, v_hi] (the guarded approach
//! out of contact): the stored state is the limited motion (v = the bound, x integrated with it),
//! so the filter continues from where the tool really is, with no jump when the limit lifts.

/// Admittance state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Admittance {
    pub x: f64,
    pub v: f64,
    pub a: f64,
}

impl Admittance {
    /// One step with the velocity bounded to `v_lim = (v_lo, v_hi)` (v_lo ≤ 0 ≤ v_hi) and x to
    /// `x_lim`; `mck = [M, C, K]`. Returns true when x was clamped.
    pub fn step_limited(
        &mut self,
        e: f64,
        mck: [f64; 3],
        dt: f64,
        x_lim: (f64, f64),
        v_lim: (f64, f64),
    ) -> bool {
        let [m, c, k] = mck;
        let (x_min, x_max) = x_lim;
        let d = m / dt + c + k * dt;
        // max/min, not clamp: never panics on a NaN bound (a NaN input is caught by the safety layer).
        let v_new = ((e + m * self.v / dt - k * self.x) / d)
            .max(v_lim.0)
            .min(v_lim.1);
        let mut x_new = self.x + dt * v_new;
        let mut v_new = v_new;
        let clamped = x_new < x_min || x_new > x_max;
        if clamped {
            x_new = x_new.clamp(x_min, x_max);
            v_new = (x_new - self.x) / dt;
            if (x_new >= x_max && v_new > 0.0) || (x_new <= x_min && v_new < 0.0) {
                v_new = 0.0;
            }
        }
        self.a = (v_new - self.v) / dt;
        self.v = v_new;
        self.x = x_new;
        clamped
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::NormalParams;
    use approx::assert_relative_eq;

    /// The discrete transition matrix of [`Admittance::step_limited`] without its limits.
    fn transition(m: f64, c: f64, k: f64, dt: f64) -> nalgebra::Matrix2<f64> {
        let d = m / dt + c + k * dt;
        // v⁺ = (-K x + M/dt v)/D ; x⁺ = x + dt v⁺
        let vx = -k / d;
        let vv = m / dt / d;
        nalgebra::Matrix2::new(1.0 + dt * vx, dt * vv, vx, vv)
    }

    #[test]
    fn eq18_free_space_degenerates_to_position_control() {
        let (m, c, k) = (64.0, 1500.0, 3158.0);
        let mut a = Admittance::default();
        for _ in 0..20_000 {
            a.step_limited(
                50.0,
                [m, c, k],
                1e-3,
                (-1.0, 1.0),
                (f64::NEG_INFINITY, f64::INFINITY),
            );
        }
        assert_relative_eq!(a.x, 50.0 / k, max_relative = 1e-6);
    }

    #[test]
    fn eq18_discretisation_stable_over_whole_parameter_range() {
        let n = NormalParams::default();
        let mut worst: f64 = 0.0;
        for &m in &[n.m_min_kg, n.m_d_kg, n.m_max_kg, 1e-3, 1e4] {
            for &c in &[0.0, n.c_min_ns_per_m, n.c_max_ns_per_m, 1e5] {
                for &k in &[n.k_min_n_per_m, n.k_max_n_per_m, 1e7] {
                    let t = transition(m, c, k, 1e-3);
                    let r = t
                        .complex_eigenvalues()
                        .iter()
                        .map(|z| z.norm())
                        .fold(0.0, f64::max);
                    worst = worst.max(r);
                    assert!(r < 1.0, "spectral radius {r} at M={m} C={c} K={k}");
                }
            }
        }
        println!("worst spectral radius over the grid: {worst}");
        // Contrast: explicit Euler is unstable at a light-inertia corner (M=1e-3, K=1e7 at 1 kHz).
        let (m, c, k, dt) = (1e-3f64, 0.0f64, 1e7f64, 1e-3f64);
        let expl = nalgebra::Matrix2::new(1.0, dt, -k / m * dt, 1.0 - c / m * dt);
        assert!(expl.complex_eigenvalues().iter().any(|z| z.norm() > 1.0));
    }
}
