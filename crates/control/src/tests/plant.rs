//! A simple test plant (NOT the paper scenario): the tool's normal position x follows the
//! commanded offset x_c through a first-order position servo (τ = 5 ms) and meets a surface at
//! x_s through a spring–damper whose stiffness jumps 3× (30 → 90 N/mm) half-way; the tangential
//! force follows Eq. 11's feed law F_t = F_t0·(v/v_d)^0.75 while in contact. The sensor
//! sample is held at the sensor period with uniform noise and conditioned as the control cycle
//! does it: second-order low-pass, deadband, contact detection.

use crate::conditioning::{Butterworth6, ContactDetector, deadband};
use crate::force_controller::{
    Controller, ControllerInput, ControllerKind, ForceController, PathState,
};
use crate::{ControlParams, ControllerOutput};
use railmill_core::cycle::ContactWrench;

pub struct Scenario {
    pub duration: f64,
    pub sensor_period: f64,
    /// Reference normal force at the nominal feed, N, as a function of t.
    pub f_ref: fn(f64) -> f64,
    /// Contact stiffness N/m as a function of t.
    pub k_env: fn(f64) -> f64,
    /// Tangential force at the nominal feed (while cutting), N, as a function of t.
    pub f_t0: fn(f64) -> f64,
    pub f_t_ref: f64,
    pub c_env: f64,
    pub x_surface: f64,
    pub noise_n: f64,
    /// Disturbance times after which the Lyapunov diagnostic must decay within 1 s.
    pub events: &'static [f64],
    /// Stretches with constant reference and plant (the diagnostic must not grow there).
    pub quiet: &'static [(f64, f64)],
}

pub fn standard(sensor_period: f64) -> Scenario {
    Scenario {
        duration: 10.0,
        sensor_period,
        // step 50 N at t=0, step to 80 N at 4 s, ramp 80 → 40 N over 6–8 s.
        f_ref: |t| {
            if t < 4.0 {
                50.0
            } else if t < 6.0 {
                80.0
            } else if t < 8.0 {
                80.0 - 20.0 * (t - 6.0)
            } else {
                40.0
            }
        },
        // 30 N/mm, jumps 3× to 90 N/mm at 2 s.
        k_env: |t| if t < 2.0 { 30_000.0 } else { 90_000.0 },
        f_t0: |t| if t < 5.0 { 40.0 } else { 55.0 },
        f_t_ref: 45.0,
        c_env: 200.0,
        x_surface: 0.5e-3,
        noise_n: 0.5,
        events: &[2.0, 4.0],
        quiet: &[(3.0, 4.0), (8.5, 10.0)],
    }
}

/// A harder first contact (the entry of a cut): the surface is 3 mm away, so the tool arrives at
/// the free-space approach speed the controller sets instead of having barely started, on the
/// stiff edge (90 N/mm) from the start; the reference steps 50 → 80 N 0.3 s in, right after
/// the impact, and ramps 80 → 40 N over 1–2 s (a falling reference: force above it with
/// x_c > 0, the other direction of the gradient's K_d drift); quiet 2–4 s. Stiffness drops
/// to 45 N/mm at 3 s (a softer stretch). No tangential load step.
pub fn entry(sensor_period: f64) -> Scenario {
    Scenario {
        duration: 4.0,
        sensor_period,
        f_ref: |t| {
            if t < 0.3 {
                50.0
            } else if t < 1.0 {
                80.0
            } else if t < 2.0 {
                80.0 - 40.0 * (t - 1.0)
            } else {
                40.0
            }
        },
        k_env: |t| if t < 3.0 { 90_000.0 } else { 45_000.0 },
        f_t0: |_| 40.0,
        f_t_ref: 45.0,
        c_env: 200.0,
        x_surface: 3.0e-3,
        noise_n: 0.5,
        events: &[0.3, 3.0],
        quiet: &[(0.6, 1.0), (2.3, 3.0)],
    }
}

#[derive(Debug, Default, Clone)]
pub struct Metrics {
    /// Mean |F_dd − F_n| after first contact, N.
    pub mean_normal_error: f64,
    pub mean_tangential_error: f64,
    pub max_abs_x: f64,
    pub final_normal_error: f64,
    pub first_contact: f64,
    pub mck_in_bounds: bool,
    /// (t, V) every cycle.
    pub lyapunov: Vec<(f64, f64)>,
    pub samples: Vec<(f64, f64, f64, ControllerOutput)>, // t, F_n, F_t, output
}

/// Small deterministic noise (xorshift → uniform ±a).
struct Noise(u64);

impl Noise {
    fn next(&mut self, a: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        a * ((self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0)
    }
}

pub fn run(kind: ControllerKind, p: &ControlParams, sc: &Scenario) -> Metrics {
    let mut ctl = Controller::new(kind, p);
    run_with(&mut ctl, p, sc)
}

pub fn run_with(ctl: &mut Controller, p: &ControlParams, sc: &Scenario) -> Metrics {
    let dt = p.loop_.dt_s;
    let n_steps = (sc.duration / dt).round() as usize;
    let mut lp = Butterworth6::new(p.conditioning.lowpass_hz, dt);
    let c = &p.conditioning;
    let mut contact = ContactDetector::new(c.contact_on_n, c.contact_off_n, c.debounce_cycles);
    let mut noise = Noise(0x9E37_79B9_7F4A_7C15);
    let mut x = 0.0f64;
    let mut held = (0.0f64, 0.0f64);
    let mut next_sample = 0.0;
    let mut out = ControllerOutput::default();
    let mut m = Metrics {
        mck_in_bounds: true,
        first_contact: f64::NAN,
        ..Default::default()
    };
    let (mut err_sum, mut terr_sum, mut count) = (0.0, 0.0, 0usize);
    let v_d = p.tangential.feed_nominal_mm_s / 1000.0;
    let n = &p.normal;
    for i in 0..n_steps {
        let t = i as f64 * dt;
        // Plant: first-order servo toward the last command, spring–damper contact.
        let tau = 0.005;
        let x_new = x + (out.x_c - x) * (dt / (tau + dt));
        let xd = (x_new - x) / dt;
        x = x_new;
        let pen = x - sc.x_surface;
        let f_n = if pen > 0.0 {
            ((sc.k_env)(t) * pen + sc.c_env * xd).max(0.0)
        } else {
            0.0
        };
        let f_t = if f_n > 0.0 {
            (sc.f_t0)(t) * (out.feed_speed.max(0.0) / v_d).powf(0.75)
        } else {
            0.0
        };
        if t + 1e-12 >= next_sample {
            held = (f_t + noise.next(sc.noise_n), f_n + noise.next(sc.noise_n));
            next_sample += sc.sensor_period;
        }
        let y = lp.step(
            &nalgebra::Vector6::new(held.0, held.1, 0.0, 0.0, 0.0, 0.0),
            dt,
        );
        // The conditioning's order (conditioning::Conditioner::process): low-pass, then the
        // deadband on each contact-frame component, then contact detection (without the
        // deadband stage the plant would feed the controllers a force d higher than the real
        // cycle does).
        let wrench = ContactWrench::from_magnitudes(
            deadband(y[0], c.deadband_n),
            deadband(y[1], c.deadband_n),
        );
        let in_contact = contact.update(wrench.normal());
        let input = ControllerInput {
            t,
            wrench,
            in_contact,
            new_sample: true,
            path: PathState {
                s: 0.0,
                feed_nominal: v_d,
                f_t_ref: sc.f_t_ref,
                f_n_ref: (sc.f_ref)(t),
            },
            tool: Default::default(),
        };
        out = ctl.update(&input, dt);
        if !out.x_c.is_finite() {
            m.max_abs_x = f64::INFINITY;
            return m;
        }
        if f_n > 0.0 && m.first_contact.is_nan() {
            m.first_contact = t;
        }
        if matches!(ctl, Controller::Fdafc(_)) {
            let d = &out.diag;
            let tol = 1e-9;
            if d.m_d < n.m_min_kg - tol
                || d.m_d > n.m_max_kg + tol
                || d.c_d < n.c_min_ns_per_m - tol
                || d.c_d > n.c_max_ns_per_m + tol
                || d.k_d < n.k_min_n_per_m - tol
                || d.k_d > n.k_max_n_per_m + tol
            {
                m.mck_in_bounds = false;
            }
            m.lyapunov.push((t, d.lyapunov));
        }
        m.max_abs_x = m.max_abs_x.max(x.abs());
        if !m.first_contact.is_nan() {
            err_sum += (out.f_n_ref - f_n).abs();
            terr_sum += (sc.f_t_ref - f_t).abs();
            count += 1;
        }
        m.final_normal_error = out.f_n_ref - f_n;
        if i % 10 == 0 {
            m.samples.push((t, f_n, f_t, out));
        }
    }
    m.mean_normal_error = err_sum / count.max(1) as f64;
    m.mean_tangential_error = terr_sum / count.max(1) as f64;
    m
}

/// A steady cut at the nominal feed, in contact: F_t 30 N against a 30 N reference, F_n 45 N
/// against 50 N (the fixed input of the bumpless and timing tests). The wrench is the
/// conditioned one, i.e. less the conditioning's deadband d (the feed loop undoes that shift,
/// so a conditioned 30 N would be a true 30 + d N and not balanced).
pub fn steady_cut_input() -> ControllerInput {
    let d = crate::params::ConditioningParams::default().deadband_n;
    ControllerInput {
        wrench: ContactWrench::from_magnitudes(30.0 - d, 45.0 - d),
        in_contact: true,
        path: PathState {
            s: 0.0,
            feed_nominal: 0.005,
            f_t_ref: 30.0,
            f_n_ref: 50.0,
        },
        ..Default::default()
    }
}
