//! Tooth-level forces of the co-simulation contact: tooth passing, run-out and regeneration.
//!
//! [`crate::CosimContact`] gives the force a cutter sees averaged over its teeth (Section 5.2:
//! a penalty normal force and Eq. 11 resisting the feed), which is what the paper's ADAMS
//! model cut. A real cutter cuts tooth by tooth: 4 flutes at 24 000 r/min load the tool at
//! 1.6 kHz, a radial run-out of the tooth tips adds a once-per-revolution (400 Hz) component,
//! and the chip each tooth takes depends on where the tool is now and where it was one tooth
//! period ago, so that a vibrating tool can regenerate its own vibration (chatter).
//! [`ToothForces`] adds that content to the mean force:
//!
//! * the static chip of tooth j at immersion φ (measured from n toward the feed t) is
//!   h_j = f_z·sin φ + (ρ_j − ρ_{j−1}), f_z the feed per tooth and ρ the run-out of the tooth
//!   tips; its forces are the mechanistic law's (railmill-process [`MechanisticLaw`]: Kienzle
//!   cutting term and edge terms, a tooth out of the cut where its chip is negative, helix lag
//!   over axial slices), integrated in closed form over the physics step, so the result is the
//!   exact time average over the step at the spindle angle ω·t: tooth passing and run-out;
//! * the dynamic chip is dh_j = δ_t·sin φ + δ_n·cos φ over each tooth's geometric arc, with
//!   δ = x(t) − x(t − τ) − (f_z, 0) the tool's displacement over one tooth period
//!   τ = 2π/(Z·ω) in the contact frame less the spindle's feed per tooth f_z (the plant gives
//!   it, and the mean contact, the flange's feed speed over Z·n: the tool's own vibration
//!   enters the chip through this term only); it acts through the
//!   cutting coefficients only (the edge terms do not depend on the chip): the linear
//!   regenerative term of the classical chatter model (Altintas and Budak's), so a flexible
//!   enough structure chatters. Linear: a tooth that vibrates out of the cut is not taken out
//!   of it by the dynamic chip (the model holds while the vibration is smaller than the chip;
//!   past the stability limit its amplitude grows without the bound a real cut's tooth jumps
//!   give). Switching the large edge (ploughing) force on and off with the sign of a vibrating
//!   chip near the zero-chip entry of up milling made the mean force depend on sub-micron
//!   vibration and on the step (uncontrolled segment SD 17.8 → 14.9 N from 8 to 16 kHz);
//! * the force is the mean contact force plus the mechanistic force's departure from its own
//!   mean: F = F̄_cosim + s·(F_mech(f_z, ωt) − F̄_mech + F_dyn(δ, ωt)), with F̄_mech the
//!   mechanistic force averaged over a revolution and s = |F̄_cosim| / |F̄_mech| (resultants in
//!   the t–n plane), so that the mean stays the calibrated co-simulation contact and the tooth
//!   content has the mechanistic law's shape at the contact's force level; the forced part
//!   averages to zero over a revolution, the dynamic part to zero when the tool does not
//!   vibrate.
//!
//! The displacement history is a fixed ring of [`TOOTH_HISTORY`] positions, one per physics
//! step, read at t − τ by linear interpolation; a step whose revolution does not fit in it,
//! or that is too coarse to resolve the tooth frequency, is refused by [`ToothForces::new`].
//! Allocation-free after construction.

use nalgebra::Vector3;

use crate::config::ProcessConfig;
use crate::cosim::{CosimForce, CosimFrame};
use crate::error::ProcessError;
use crate::law::{CutKinematics, Engagement, ForceLaw, MechanisticLaw};

/// Positions the displacement history holds (physics steps per revolution + 2 at most).
pub const TOOTH_HISTORY: usize = 512;

/// Fewest physics steps per tooth period the model accepts. The force over a step is its exact
/// average, but the tool's dynamics and the regenerative term sample it. Measured on
/// `paper-experiment` (docs/plant.md, "Tooth-level forces"): from 5 to 10 steps per period the
/// segments' SD moved by 2.4 % (`none`) and 2.6 % (`fdafc`), from 10 to 20 by 0.2 % and 2 %.
pub const MIN_STEPS_PER_TOOTH: f64 = 8.0;

const TWO_PI: f64 = 2.0 * std::f64::consts::PI;

/// The tooth-force model (immutable; one per cutter, spindle speed and physics step).
#[derive(Debug, Clone)]
pub struct ToothForces {
    law: MechanisticLaw,
    /// Spindle speed, rad/s.
    omega: f64,
    /// Tooth period τ, s.
    tau: f64,
    /// Physics step h, s.
    h: f64,
    /// τ / h.
    lag_steps: f64,
    /// Axial depth of cut a_p, m.
    a_p: f64,
    /// Axial slices for the helix lag.
    slices: usize,
    /// The dynamic-chip term on.
    regenerate: bool,
}

/// The tool's displacement history (preallocated; one per plant).
#[derive(Debug, Clone)]
pub struct ToothState {
    ring: [Vector3<f64>; TOOTH_HISTORY],
    /// Where the next position is written.
    head: usize,
    len: usize,
}

impl ToothState {
    /// An empty history (the first tooth period cuts the nominal chip).
    pub fn new() -> Self {
        Self {
            ring: [Vector3::zeros(); TOOTH_HISTORY],
            head: 0,
            len: 0,
        }
    }

    /// The position `back` steps ago (1 = the last one pushed).
    #[inline]
    fn back(&self, back: usize) -> Vector3<f64> {
        self.ring[(self.head + TOOTH_HISTORY - back) % TOOTH_HISTORY]
    }

    #[inline]
    fn push(&mut self, x: &Vector3<f64>) {
        self.ring[self.head] = *x;
        self.head = (self.head + 1) % TOOTH_HISTORY;
        self.len = (self.len + 1).min(TOOTH_HISTORY);
    }
}

impl Default for ToothState {
    fn default() -> Self {
        Self::new()
    }
}

/// The mean cut at the tool in one physics step: what the tooth content is laid over.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeanCut {
    /// The radial depth the contact cuts (x_n + stock), m.
    pub depth: f64,
    /// The spindle's feed per tooth, the one the mean contact was given, m.
    pub fz: f64,
    /// The mean contact force there ([`crate::CosimContact::force`]).
    pub mean: CosimForce,
}

/// A force magnitude triple of the contact as a (t, n, b) vector of the force on the tool.
#[inline]
fn tnb(f: &CosimForce) -> Vector3<f64> {
    Vector3::new(-f.f_t, -f.f_n, f.f_b)
}

impl ToothForces {
    /// The model of `cfg`'s cutter (flutes, diameter, helix, run-out, milling mode), its
    /// mechanistic coefficients, its spindle speed (`cut.spindle_rpm`), the co-simulation's
    /// axial depth (`cosim.axial_depth_mm`) in `cosim.tooth_slices` slices, for a physics step
    /// `h` s. Refuses a step that resolves the tooth period with fewer than
    /// [`MIN_STEPS_PER_TOOTH`] steps, or whose tooth period spans more steps than the history
    /// holds; the error names `key_of_step` (the key that sets the step) and says why.
    pub fn new(cfg: &ProcessConfig, h: f64, key_of_step: &str) -> Result<Self, ProcessError> {
        let omega = cfg.cut.spindle_rpm / 60.0 * TWO_PI;
        let teeth = f64::from(cfg.cutter.flutes);
        let tau = TWO_PI / (teeth * omega);
        let lag_steps = tau / h;
        let inconsistent = |message: String| ProcessError::Inconsistent {
            origin: String::new(),
            key: key_of_step.to_string(),
            message,
        };
        if !(h > 0.0 && h.is_finite() && tau.is_finite()) {
            return Err(inconsistent(format!(
                "a physics step of {h:e} s and a tooth period of {tau:e} s cannot resolve \
                 tooth forces"
            )));
        }
        if lag_steps < MIN_STEPS_PER_TOOTH {
            return Err(inconsistent(format!(
                "a physics step of {h:.3e} s is too coarse for the tooth forces \
                 (process.cosim.tooth_forces): {} flutes at {} r/min pass a tooth every {:.3e} s \
                 ({:.0} Hz), {lag_steps:.2} steps per tooth period; at least \
                 {MIN_STEPS_PER_TOOTH} are needed, a step of at most {:.3e} s",
                cfg.cutter.flutes,
                cfg.cut.spindle_rpm,
                tau,
                1.0 / tau,
                tau / MIN_STEPS_PER_TOOTH
            )));
        }
        if lag_steps * teeth > (TOOTH_HISTORY - 2) as f64 {
            return Err(inconsistent(format!(
                "a revolution of {:.3e} s spans {:.0} physics steps of {h:.3e} s; the tool's \
                 displacement history holds {} (process.cosim.tooth_forces needs a coarser \
                 step or a faster spindle)",
                tau * teeth,
                lag_steps * teeth,
                TOOTH_HISTORY - 2
            )));
        }
        Ok(Self {
            law: MechanisticLaw::new(&cfg.mechanistic, &cfg.cutter),
            omega,
            tau,
            h,
            lag_steps,
            a_p: cfg.cosim.axial_depth_mm * 1e-3,
            slices: cfg.cosim.tooth_slices as usize,
            regenerate: cfg.cosim.tooth_regeneration,
        })
    }

    /// Tooth period τ = 2π/(Z·ω), s.
    pub fn tooth_period(&self) -> f64 {
        self.tau
    }

    /// The physics step it was built for, s.
    pub fn step_length(&self) -> f64 {
        self.h
    }

    /// Spindle angle at time t, rad (in [0, 2π)).
    #[inline]
    pub fn spindle_angle(&self, t: f64) -> f64 {
        (self.omega * t).rem_euclid(TWO_PI)
    }

    /// The tool's displacement over the last tooth period, (Δ_t, Δ_n) in the frame `fr`, from
    /// the history and the position now; `None` while the history is shorter than a period.
    #[inline]
    fn delta(&self, st: &ToothState, x: &Vector3<f64>, fr: &CosimFrame) -> Option<(f64, f64)> {
        self.delta_over(st, x, fr, self.lag_steps)
    }

    /// The tool's displacement over the last `lag_steps` physics steps (interpolated).
    #[inline]
    fn delta_over(
        &self,
        st: &ToothState,
        x: &Vector3<f64>,
        fr: &CosimFrame,
        lag_steps: f64,
    ) -> Option<(f64, f64)> {
        let m = lag_steps.floor();
        let f = lag_steps - m;
        let m = m as usize;
        if st.len < m + 1 {
            return None;
        }
        let at = |b: usize| if b == 0 { *x } else { st.back(b) };
        let x_prev = at(m) * (1.0 - f) + at(m + 1) * f;
        let d = x - x_prev;
        Some((d.dot(&fr.t), d.dot(&fr.n)))
    }

    /// The contact force over the physics step that starts at time `t` with the tool at `x`
    /// (world), the contact frame `fr` and the mean cut there (`cut`: the engagement, the feed
    /// per tooth and the mean contact force, [`crate::CosimContact::force`]); records `x` in the
    /// history. Call it once per physics step, in order. Allocation-free.
    #[inline]
    pub fn step(
        &self,
        st: &mut ToothState,
        t: f64,
        x: &Vector3<f64>,
        fr: &CosimFrame,
        cut: MeanCut,
    ) -> CosimForce {
        let delta = self.delta(st, x, fr);
        st.push(x);
        let (d_t, d_n) = delta.unwrap_or((cut.fz, 0.0));
        self.force(
            cut.depth,
            cut.fz,
            (d_t, d_n),
            self.spindle_angle(t),
            cut.mean,
        )
    }

    /// The force over a step at spindle angle `angle` with the displacement `(d_t, d_n)` over
    /// the last tooth period (see [`ToothForces::step`]; `(fz, 0)` when the tool does not
    /// vibrate).
    pub fn force(
        &self,
        depth: f64,
        fz: f64,
        (d_t, d_n): (f64, f64),
        angle: f64,
        mean: CosimForce,
    ) -> CosimForce {
        let m = tnb(&mean);
        let m_tn = m.x.hypot(m.y);
        if depth <= 0.0 || fz <= 0.0 || m_tn <= 0.0 {
            return mean;
        }
        // the mechanistic force averaged over a revolution at the nominal chip (one slice: the
        // helix only shifts the phases, not the revolution's average)
        let bar = self.law.force(
            &Engagement::rectangle(depth, self.a_p, 1),
            &CutKinematics {
                feed_per_tooth: fz,
                plunge_per_tooth: 0.0,
                angle: 0.0,
                omega: self.omega,
                dt: TWO_PI / self.omega,
            },
        );
        let bar_tn = bar.tnb.x.hypot(bar.tnb.y);
        if bar_tn <= 0.0 {
            return mean;
        }
        let eng = Engagement::rectangle(depth, self.a_p, self.slices);
        let kin = CutKinematics {
            feed_per_tooth: fz,
            plunge_per_tooth: 0.0,
            angle,
            omega: self.omega,
            dt: self.h,
        };
        // the forced part: the nominal chip's tooth passing and run-out over this step
        let now = self.law.force(&eng, &kin);
        // the regenerative part: the dynamic chip, linear in the displacement's departure
        // from the nominal feed per tooth
        let dynamic = if self.regenerate {
            self.law.dynamic_chip_force(&eng, &kin, fz, (d_t - fz, d_n))
        } else {
            Vector3::zeros()
        };
        let f = m + (now.tnb - bar.tnb + dynamic) * (m_tn / bar_tn);
        CosimForce {
            f_t: -f.x,
            f_n: -f.y,
            f_b: f.z,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> ProcessConfig {
        let mut c = ProcessConfig::preset("paper-experiment").unwrap();
        c.cosim.tooth_forces = true;
        c
    }

    fn frame() -> CosimFrame {
        CosimFrame {
            p: Vector3::zeros(),
            t: Vector3::x(),
            n: Vector3::y(),
            b: Vector3::z(),
        }
    }

    const MEAN: CosimForce = CosimForce {
        f_t: 30.0,
        f_n: 60.0,
        f_b: 0.0,
    };

    #[test]
    fn a_step_too_coarse_for_the_teeth_is_refused_with_the_reason() {
        let c = cfg();
        // 4 flutes at 24 000 r/min: τ = 0.625 ms; 5 kHz gives 3.1 steps per tooth period
        let e = ToothForces::new(&c, 2e-4, "plant.substeps")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("plant.substeps") && e.contains("too coarse") && e.contains("1600 Hz"),
            "{e}"
        );
        let t = ToothForces::new(&c, 6.25e-5, "plant.substeps").unwrap();
        assert!((t.tooth_period() - 6.25e-4).abs() < 1e-15);
        // a history too short for a revolution
        let e = ToothForces::new(&c, 2e-6, "plant.substeps")
            .unwrap_err()
            .to_string();
        assert!(e.contains("history"), "{e}");
    }

    /// Without vibration the added content averages to zero over a revolution (the mean is the
    /// contact's), its fundamental is the tooth-passing frequency, and run-out adds a
    /// once-per-revolution component that a run-out-free cutter does not have.
    #[test]
    fn tooth_passing_and_runout_average_to_the_mean_and_sit_at_their_frequencies() {
        let fz = 5e-3 / 400.0;
        let depth = 1.0e-3;
        let h = 1e-5;
        let run = |runout_um: f64| {
            let mut c = cfg();
            c.cutter.runout_um = runout_um;
            let t = ToothForces::new(&c, h, "h").unwrap();
            let n = (t.tooth_period() * 4.0 / h).round() as usize; // one revolution
            let f: Vec<f64> = (0..n)
                .map(|k| {
                    t.force(depth, fz, (fz, 0.0), t.spindle_angle(k as f64 * h), MEAN)
                        .f_n
                })
                .collect();
            (t, f)
        };
        let dft = |f: &[f64], harmonic: usize| {
            let n = f.len() as f64;
            let (mut re, mut im) = (0.0, 0.0);
            for (k, v) in f.iter().enumerate() {
                let a = TWO_PI * harmonic as f64 * k as f64 / n;
                re += v * a.cos();
                im += v * a.sin();
            }
            2.0 * (re * re + im * im).sqrt() / n
        };
        let (_, f0) = run(0.0);
        let mean0 = f0.iter().sum::<f64>() / f0.len() as f64;
        assert!((mean0 - MEAN.f_n).abs() < 1e-6 * MEAN.f_n, "mean {mean0}");
        // per revolution: harmonic 4 = tooth passing; 1 = run-out
        let (tooth, once) = (dft(&f0, 4), dft(&f0, 1));
        println!(
            "f_n over a revolution: mean {mean0:.3} N, tooth passing {tooth:.2} N, once per rev \
             {once:.2e} N; with 10 µm run-out {:.2} N",
            dft(&run(10.0).1, 1)
        );
        assert!(tooth > 0.1 * MEAN.f_n, "tooth-passing amplitude {tooth}");
        assert!(once < 1e-6 * tooth, "once-per-rev without run-out {once}");
        let (_, f10) = run(10.0);
        let mean10 = f10.iter().sum::<f64>() / f10.len() as f64;
        assert!(
            (mean10 - MEAN.f_n).abs() < 1e-6 * MEAN.f_n,
            "mean with run-out {mean10}"
        );
        assert!(
            dft(&f10, 1) > 0.05 * tooth,
            "run-out component {}",
            dft(&f10, 1)
        );
    }

    /// The step average is the average of finer steps (the closed-form integral): one step of
    /// h equals the mean of ten steps of h/10 over the same angles.
    #[test]
    fn the_force_over_a_step_is_the_average_over_it() {
        let c = cfg();
        let fz = 12.5e-6;
        let coarse = ToothForces::new(&c, 7.5e-5, "h").unwrap();
        let fine = ToothForces::new(&c, 7.5e-6, "h").unwrap();
        for k in 0..7 {
            let t0 = k as f64 * 1.3e-4;
            let a = coarse.force(1e-3, fz, (fz, 2e-6), coarse.spindle_angle(t0), MEAN);
            let b: f64 = (0..10)
                .map(|i| {
                    let t = t0 + i as f64 * 7.5e-6;
                    fine.force(1e-3, fz, (fz, 2e-6), fine.spindle_angle(t), MEAN)
                        .f_n
                })
                .sum::<f64>()
                / 10.0;
            assert!((a.f_n - b).abs() < 1e-9 * MEAN.f_n, "{} vs {b}", a.f_n);
        }
    }

    /// The chip reads the displacement one tooth period back from the history: a tool that
    /// stood still (no feed) takes no chip, one that moved into the material by δ takes it.
    #[test]
    fn the_history_gives_the_displacement_over_one_tooth_period() {
        let c = cfg();
        let h = 1e-5;
        let t = ToothForces::new(&c, h, "h").unwrap();
        let fr = frame();
        let mut st = ToothState::new();
        // feed along t at 5 mm/s and a ramp into the material along n at 1 mm/s
        let x = |k: usize| Vector3::new(5e-3 * k as f64 * h, 1e-3 * k as f64 * h, 0.0);
        let mut seen = None;
        for k in 0..200 {
            let d = t.delta(&st, &x(k), &fr);
            if k as f64 > t.lag_steps + 1.0 {
                seen = d;
            } else if (k as f64) < t.lag_steps {
                assert!(d.is_none());
            }
            st.push(&x(k));
        }
        let (dt, dn) = seen.unwrap();
        assert!((dt - 5e-3 * t.tooth_period()).abs() < 1e-12, "{dt}");
        assert!((dn - 1e-3 * t.tooth_period()).abs() < 1e-12, "{dn}");
    }

    /// Regeneration is in the model: a light, flexible mode along n, started 1 µm off,
    /// vibrates far more than the tooth forces alone make it (chatter) at a large cutting-force
    /// level, and no more than they do at a small one, or at the large one when its frequency
    /// sits in a stability pocket of the lobes (tooth frequency 1.6 kHz a little above the
    /// mode's); "alone" is the same run with the dynamic chip left out.
    #[test]
    fn a_flexible_mode_chatters_at_a_large_force_level_and_not_at_a_small_one() {
        let c = cfg();
        let h = 2e-5;
        let t = ToothForces::new(&c, h, "h").unwrap();
        let fr = frame();
        let fz = 12.5e-6;
        // the largest |y| over the last quarter of 0.4 s, for one mode along n of frequency
        // `f_mode`, 2 % damping, 5 N/µm
        let run = |f_mode: f64, level: f64, regenerate: bool| {
            let (k, zeta) = (5e6, 0.02);
            let w = TWO_PI * f_mode;
            let m = k / (w * w);
            let c_d = 2.0 * zeta * (k * m).sqrt();
            let mean = CosimForce {
                f_t: 0.5 * level,
                f_n: level,
                f_b: 0.0,
            };
            let mut st = ToothState::new();
            let (mut y, mut v) = (1e-6f64, 0.0f64);
            let mut x_t = 0.0;
            let mut amp = 0.0f64;
            let n = 20_000;
            for step in 0..n {
                let time = step as f64 * h;
                let x = Vector3::new(x_t, y, 0.0);
                let f = if regenerate {
                    t.step(
                        &mut st,
                        time,
                        &x,
                        &fr,
                        MeanCut {
                            depth: 1e-3,
                            fz,
                            mean,
                        },
                    )
                } else {
                    t.force(1e-3, fz, (fz, 0.0), t.spindle_angle(time), mean)
                };
                // the contact pushes the tool out of the material (−n) by f_n
                let f_y = -(f.f_n - level);
                v += (f_y - k * y - c_d * v) / m * h;
                y += v * h;
                x_t += 5e-3 * h;
                if step >= 3 * n / 4 {
                    amp = amp.max(y.abs());
                }
            }
            amp
        };
        let (big, big_forced) = (run(1100.0, 600.0, true), run(1100.0, 600.0, false));
        let (small, small_forced) = (run(1100.0, 0.5, true), run(1100.0, 0.5, false));
        let (pocket, pocket_forced) = (run(1300.0, 600.0, true), run(1300.0, 600.0, false));
        println!(
            "|y| last quarter, 1.1 kHz mode: 600 N {big:.3e} m (forced {big_forced:.3e}), 0.5 N \
             {small:.3e} (forced {small_forced:.3e}); 1.3 kHz mode, 600 N {pocket:.3e} (forced \
             {pocket_forced:.3e})"
        );
        assert!(big > 10.0 * big_forced, "no chatter at 600 N");
        assert!(small < 1.2 * small_forced + 1e-9, "chatter at 0.5 N");
        assert!(pocket < 1.2 * pocket_forced, "chatter in the pocket");
    }

    /// The twin's cut on the twin's tool mode (`paper-experiment`: 4 flutes at 24 000 r/min,
    /// f_z 3.125 µm, a_p 2 mm, 1 mm radial depth; `plant.tool_stiffness_n_per_um` 10,
    /// `tool_modal_mass_kg` 1, `tool_damping_ratio` 0.05: 503 Hz) is inside the linear model's
    /// stability limit at every force level the passes reach: with the regenerative term the
    /// vibration settles to no more than the forced one, with and without the 2 µm run-out.
    /// (The tooth-passing response is τ-periodic and leaves no dynamic chip; the run-out
    /// forces a 400 Hz vibration of 5–31 µm at 20–120 N, near the 503 Hz mode: several times
    /// the largest static chip, 1.5–2.3 µm, so the linear model is outside its validity there.)
    #[test]
    fn the_twins_tool_mode_does_not_chatter_at_the_twins_cut() {
        let h = 2.5e-5;
        let fz = 5e-3 / 1600.0;
        let fr = frame();
        for runout in [0.0, 2.0] {
            let mut c = cfg();
            c.cutter.runout_um = runout;
            let t = ToothForces::new(&c, h, "h").unwrap();
            for level in [20.0, 60.0, 120.0] {
                let run = |regenerate: bool| {
                    let (k, zeta, m) = (1e7f64, 0.05, 1.0);
                    let c_d = 2.0 * zeta * (k * m).sqrt();
                    let mean = CosimForce {
                        f_t: 0.4 * level,
                        f_n: level,
                        f_b: 0.0,
                    };
                    let mut st = ToothState::new();
                    let (mut x, mut v) = (Vector3::new(0.0, 1e-7, 0.0), Vector3::zeros());
                    let n = 40_000; // 1 s
                    let mut amp = 0.0f64;
                    for step in 0..n {
                        let time = step as f64 * h;
                        let pos = Vector3::new(5e-3 * time + x.x, x.y, 0.0);
                        let cut = MeanCut {
                            depth: 1e-3,
                            fz,
                            mean,
                        };
                        let f = if regenerate {
                            t.step(&mut st, time, &pos, &fr, cut)
                        } else {
                            t.force(1e-3, fz, (fz, 0.0), t.spindle_angle(time), mean)
                        };
                        let load = Vector3::new(-(f.f_t - mean.f_t), -(f.f_n - mean.f_n), 0.0);
                        v += (load - x * k - v * c_d) / m * h;
                        x += v * h;
                        if step >= 3 * n / 4 {
                            amp = amp.max(x.y.abs());
                        }
                    }
                    amp
                };
                let (regen, forced) = (run(true), run(false));
                println!(
                    "run-out {runout} µm, {level} N: |y| last quarter {regen:.3e} m with the \
                     regenerative term, {forced:.3e} m forced"
                );
                assert!(
                    regen <= 1.05 * forced,
                    "run-out {runout} µm, {level} N: {regen:e} vs {forced:e}"
                );
            }
        }
    }
}
