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
pub struct Admittance {
    pub x: f64,
    pub v: f64,
    pub a: f64,
}

impl Admittance {
    /// One step; returns true when x was clamped.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        e: f64,
        m: f64,
        c: f64,
        k: f64,
        dt: f64,
        x_min: f64,
        x_max: f64,
    ) -> bool {
        self.step_limited(
            e,
            [m, c, k],
            dt,
            (x_min, x_max),
            (f64::NEG_INFINITY, f64::INFINITY),
        )
    }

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

    /// The discrete transition matrix of [`Admittance::step`] (for stability checks).
    pub fn transition(m: f64, c: f64, k: f64, dt: f64) -> nalgebra::Matrix2<f64> {
        let d = m / dt + c + k * dt;
        // v⁺ = (-K x + M/dt v)/D ; x⁺ = x + dt v⁺
        let vx = -k / d;
        let vv = m / dt / d;
        nalgebra::Matrix2::new(1.0 + dt * vx, dt * vv, vx, vv)
    }
}
