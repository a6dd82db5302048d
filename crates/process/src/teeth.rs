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
//! * the regenerative term (`process.cosim.tooth_regeneration`) is the time-domain model of
//!   regenerative milling (Altintas, Manufacturing Automation, machine tool vibrations; Tlusty and
//!   Ismail 1981):
//!   the instantaneous chip of tooth j at immersion φ is
//!   h = (x − x_s)·(sin φ t + cos φ n) + ρ_j − ρ_s, with (x_s, ρ_s) the tool position and tooth
//!   run-out of the last pass that cut at that angle (the previous tooth's one tooth period
//!   ago, or, where that tooth was out of the cut, the surface it found), clamped at 0: a tooth
//!   with no chip gives no force and leaves the surface as it was. Its forces (cutting and edge
//!   terms over the arc where h > 0, in closed form over the step) replace the forced
//!   content's; their departure from it enters less its mean over the last revolution, so the
//!   mean stays the contact's. The plant gives the chip, and the mean contact, the spindle's
//!   (the flange's) feed per tooth: the tool's own vibration enters the chip through this term
//!   only;
//! * the force is the mean contact force plus the mechanistic force's departure from its own
//!   mean: F = F̄_cosim + s·(F_mech(f_z, ωt) − F̄_mech + ΔF_regen), with F̄_mech the
//!   mechanistic force averaged over a revolution and s = |F̄_cosim| / |F̄_mech| (resultants in
//!   the t–n plane), so that the mean stays the calibrated co-simulation contact and the tooth
//!   content has the mechanistic law's shape at the contact's force level; the forced part
//!   averages to zero over a revolution, and so does the regenerative departure.
//!
//! The displacement history is a fixed ring of [`TOOTH_HISTORY`] positions, one per physics
//! step, read at t − τ by linear interpolation; a step whose revolution does not fit in it,
//! or that is too coarse to resolve the tooth frequency, is refused by [`ToothForces::new`].
//! Allocation-free after construction.
//!
//! (One model in one file: the tooth law's general form, its per-step form and the regenerative
//! surface memory share the arc geometry; about 450 lines are the tests that hold the per-step
//! form to the general one.)

use nalgebra::Vector3;

use crate::config::ProcessConfig;
use crate::cosim::{CosimForce, CosimFrame};
use crate::error::ProcessError;
use crate::law::{MAX_SLICES, MechanisticLaw, prims_sc};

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
    /// Angle the tooth sweeps in one physics step, ω·h, rad.
    sweep: f64,
    /// Angular offset of tooth j in slice k from the spindle angle, 2πj/Z − helix lag of the
    /// slice, wrapped to [0, 2π) (`offset[k][j]`).
    offset: [[f64; 16]; MAX_SLICES],
    /// Sine and cosine of each offset.
    offset_trig: [[(f64, f64); 16]; MAX_SLICES],
    /// Sine and cosine of the sweep.
    sweep_trig: (f64, f64),
}

/// What every tooth and slice of one step's rectangular engagement shares: the cutting
/// coefficients at the step's mean chip and, per tooth, its arcs (computed once per step).
#[derive(Debug, Clone, Copy)]
struct StepCut {
    k_tc: f64,
    k_rc: f64,
    k_ac: f64,
    teeth: [ToothArc; 16],
}

/// One tooth's arcs in one step: the geometric arc [0, φ_ex] of its depth with run-out (the
/// dynamic chip's), and inside it the arc [lo, hi] where its static chip is positive, each with
/// the antiderivatives at its ends.
#[derive(Debug, Clone, Copy)]
struct ToothArc {
    /// The tooth reaches the material (its depth with run-out is positive).
    engaged: bool,
    /// Its static chip is positive somewhere on the arc.
    cuts: bool,
    /// Run-out step ρ_j − ρ_{j−1}, m.
    dr: f64,
    phi_ex: f64,
    p_ex: [f64; 6],
    lo: f64,
    hi: f64,
    p_lo: [f64; 6],
    p_hi: [f64; 6],
}

impl ToothArc {
    const NONE: ToothArc = ToothArc {
        engaged: false,
        cuts: false,
        dr: 0.0,
        phi_ex: 0.0,
        p_ex: [0.0; 6],
        lo: 0.0,
        hi: 0.0,
        p_lo: [0.0; 6],
        p_hi: [0.0; 6],
    };
}

/// Antiderivatives at 0 of [1, sin, cos, sin·cos, sin², cos²].
const P_ZERO: [f64; 6] = [0.0, -1.0, 0.0, 0.0, 0.0, 0.0];

/// Integrals of [1, sin, cos, sin·cos, sin², cos²] over the part of the swept range [a, b]
/// (b − a < 2π, a ∈ [−2π − (b − a), 2π)) inside the arc [lo, hi] ⊂ [0, π] repeated every 2π,
/// with the antiderivatives at the arc's ends given (`p_lo`, `p_hi`); an end of the step inside
/// the arc takes its sine and cosine from `trig_a` / `trig_b` (called only then). The same sum
/// as [`crate::law::swept_integrals`].
#[inline]
fn arc_integrals(
    (a, b): (f64, f64),
    trig_a: impl Fn() -> (f64, f64),
    trig_b: impl Fn() -> (f64, f64),
    (lo, hi): (f64, f64),
    p_lo: &[f64; 6],
    p_hi: &[f64; 6],
) -> Option<[f64; 6]> {
    let mut out = [0.0; 6];
    let mut any = false;
    for off in [-TWO_PI, 0.0, TWO_PI] {
        let (l_arc, h_arc) = (lo + off, hi + off);
        if !(h_arc > a && l_arc < b) {
            continue;
        }
        let l = l_arc.max(a);
        let h = h_arc.min(b);
        if h > l {
            any = true;
            let pl = if l == l_arc {
                *p_lo
            } else {
                let (s, c) = trig_a();
                prims_sc(l - off, s, c)
            };
            let ph = if h == h_arc {
                *p_hi
            } else {
                let (s, c) = trig_b();
                prims_sc(h - off, s, c)
            };
            for i in 0..6 {
                out[i] += ph[i] - pl[i];
            }
        }
    }
    any.then_some(out)
}

/// The tool's displacement history and the cut surface's memory (preallocated by
/// [`ToothForces::state`]; one per plant).
#[derive(Debug, Clone)]
pub struct ToothState {
    ring: [Vector3<f64>; TOOTH_HISTORY],
    /// Where the next position is written.
    head: usize,
    len: usize,
    /// The surface each tooth and slice left, per physics step: `surface[(step % rows) * slots
    /// + k * Z + j]` for slice k, tooth j.
    surface: Vec<Surface>,
    /// Rows of `surface` (steps it holds).
    rows: usize,
    /// Slots of a row (slices × teeth).
    slots: usize,
    /// Physics steps taken.
    steps: usize,
    /// The nonlinear chip's departure from the forced content over the last revolution, one
    /// per step, and its sum.
    departure: Vec<Vector3<f64>>,
    departure_sum: Vector3<f64>,
}

/// The surface a tooth left where it passed in one step: the tool position and the tooth's
/// run-out of the pass that cut it last (`valid` false: the tooth was outside the material).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Surface {
    x: Vector3<f64>,
    rho: f64,
    valid: bool,
}

impl Surface {
    const NONE: Surface = Surface {
        x: Vector3::new(0.0, 0.0, 0.0),
        rho: 0.0,
        valid: false,
    };
}

impl ToothState {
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

    /// The surface slot `slot` `back` steps ago (0 = the step being taken).
    #[inline]
    fn surface(&self, back: usize, slot: usize) -> Surface {
        let row = (self.steps + self.rows - back % self.rows) % self.rows;
        self.surface[row * self.slots + slot]
    }

    #[inline]
    fn set_surface(&mut self, slot: usize, v: Surface) {
        let row = self.steps % self.rows;
        self.surface[row * self.slots + slot] = v;
    }

    /// Ends the step: records the departure of its force and advances the surface rows.
    #[inline]
    fn end_step(&mut self, departure: Vector3<f64>) {
        let n = self.departure.len();
        let i = self.steps % n;
        self.departure_sum += departure - self.departure[i];
        self.departure[i] = departure;
        if i + 1 == n {
            // the running sum's rounding does not accumulate over a pass
            self.departure_sum = self.departure.iter().sum();
        }
        self.steps += 1;
        let row = self.steps % self.rows;
        self.surface[row * self.slots..(row + 1) * self.slots].fill(Surface::NONE);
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
        let law = MechanisticLaw::new(&cfg.mechanistic, &cfg.cutter);
        let a_p = cfg.cosim.axial_depth_mm * 1e-3;
        let slices = (cfg.cosim.tooth_slices as usize).clamp(1, MAX_SLICES);
        // the slices of Engagement::rectangle(·, a_p, slices): centres at −a_p/2 + (k + ½)·db
        let db = a_p / slices as f64;
        let mut offset = [[0.0; 16]; MAX_SLICES];
        for (k, row) in offset.iter_mut().enumerate().take(slices) {
            let z = -0.5 * a_p + (k as f64 + 0.5) * db;
            let lag = law.lag_per_m * z;
            for (j, o) in row.iter_mut().enumerate().take(law.teeth) {
                *o = (TWO_PI * j as f64 / law.teeth as f64 - lag).rem_euclid(TWO_PI);
            }
        }
        Ok(Self {
            law,
            omega,
            tau,
            h,
            lag_steps,
            a_p,
            slices,
            regenerate: cfg.cosim.tooth_regeneration,
            sweep: (omega * h).abs(),
            offset,
            offset_trig: offset.map(|row| row.map(f64::sin_cos)),
            sweep_trig: (omega * h).abs().sin_cos(),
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

    /// The tool's position one tooth period before `x` (interpolated in the history); `None`
    /// while the history is shorter than a period.
    #[inline]
    fn position_lagged(&self, st: &ToothState, x: &Vector3<f64>) -> Option<Vector3<f64>> {
        let m = self.lag_steps.floor();
        let f = self.lag_steps - m;
        let m = m as usize;
        if st.len < m + 1 {
            return None;
        }
        let at = |b: usize| if b == 0 { *x } else { st.back(b) };
        Some(at(m) * (1.0 - f) + at(m + 1) * f)
    }

    /// The forced content over a step at spindle angle `angle`: the nominal chip's tooth
    /// passing and run-out on the mean contact `mean`, without the regenerative term (what
    /// [`ToothForces::step`] gives with `process.cosim.tooth_regeneration` off).
    pub fn force(&self, depth: f64, fz: f64, angle: f64, mean: CosimForce) -> CosimForce {
        let m = tnb(&mean);
        let m_tn = (m.x * m.x + m.y * m.y).sqrt();
        if depth <= 0.0 || fz <= 0.0 || m_tn <= 0.0 {
            return mean;
        }
        let cut = self.step_cut(depth, fz);
        // the mechanistic force averaged over a revolution at the nominal chip
        let bar = self.revolution_mean(&cut, fz);
        let bar_tn = (bar.x * bar.x + bar.y * bar.y).sqrt();
        if bar_tn <= 0.0 {
            return mean;
        }
        let now = self.step_force(&cut, fz, angle);
        let f = m + (now - bar) * (m_tn / bar_tn);
        CosimForce {
            f_t: -f.x,
            f_n: -f.y,
            f_b: f.z,
        }
    }

    /// A history for this model (allocated here, once).
    pub fn state(&self) -> ToothState {
        let slots = self.slices * self.law.teeth;
        let rows = self.lag_steps.floor() as usize + 3;
        let per_rev = ((self.law.teeth as f64 * self.lag_steps).round() as usize).max(1);
        ToothState {
            ring: [Vector3::zeros(); TOOTH_HISTORY],
            head: 0,
            len: 0,
            surface: vec![Surface::NONE; rows * slots],
            rows,
            slots,
            steps: 0,
            departure: vec![Vector3::zeros(); per_rev],
            departure_sum: Vector3::zeros(),
        }
    }

    /// The contact force over the physics step that starts at time `t` with the tool at `x`
    /// (world), the contact frame `fr` and the mean cut there (`cut`: the engagement, the feed
    /// per tooth and the mean contact force, [`crate::CosimContact::force`]); records `x` and
    /// the surface the teeth leave in the history. Call it once per physics step, in order.
    /// Allocation-free.
    #[inline]
    pub fn step(
        &self,
        st: &mut ToothState,
        t: f64,
        x: &Vector3<f64>,
        fr: &CosimFrame,
        cut: MeanCut,
    ) -> CosimForce {
        let angle = self.spindle_angle(t);
        let f = self.step_at(st, angle, x, fr, cut);
        st.push(x);
        f
    }

    fn step_at(
        &self,
        st: &mut ToothState,
        angle: f64,
        x: &Vector3<f64>,
        fr: &CosimFrame,
        cut: MeanCut,
    ) -> CosimForce {
        let mean = cut.mean;
        let m = tnb(&mean);
        let m_tn = (m.x * m.x + m.y * m.y).sqrt();
        let (depth, fz) = (cut.depth, cut.fz);
        if depth <= 0.0 || fz <= 0.0 || m_tn <= 0.0 {
            if self.regenerate {
                st.end_step(Vector3::zeros());
            }
            return mean;
        }
        let sc = self.step_cut(depth, fz);
        let bar = self.revolution_mean(&sc, fz);
        let bar_tn = (bar.x * bar.x + bar.y * bar.y).sqrt();
        if bar_tn <= 0.0 {
            if self.regenerate {
                st.end_step(Vector3::zeros());
            }
            return mean;
        }
        let forced = self.step_force(&sc, fz, angle);
        let mut content = forced - bar;
        if self.regenerate {
            // the nonlinear chip's departure from the forced content, less its mean over the
            // last revolution
            let nl = self.nonlinear_step(st, &sc, angle, x, fr);
            let dep = nl.map_or(Vector3::zeros(), |nl| nl - forced);
            st.end_step(dep);
            content += dep - st.departure_sum / st.departure.len() as f64;
        }
        let f = m + content * (m_tn / bar_tn);
        CosimForce {
            f_t: -f.x,
            f_n: -f.y,
            f_b: f.z,
        }
    }

    /// The force of the step's cut, per unit of the engagement as [`ToothForces::step_force`],
    /// with each tooth's instantaneous chip against the surface the teeth before it left:
    /// h = (x − x_s)·(sin φ t + cos φ n) + ρ_j − ρ_s, clamped at 0, with (x_s, ρ_s) the tool
    /// position and tooth run-out of the last pass that cut at this angle (the previous tooth's,
    /// one tooth period ago, or, where that tooth was out of the cut, the surface it found
    /// there). Records the surface each tooth leaves. `None` while the history is shorter
    /// than a tooth period (the nominal chip).
    fn nonlinear_step(
        &self,
        st: &mut ToothState,
        cut: &StepCut,
        angle: f64,
        x: &Vector3<f64>,
        fr: &CosimFrame,
    ) -> Option<Vector3<f64>> {
        let law = &self.law;
        let zt = law.teeth;
        let lag = self.lag_steps;
        let m0 = lag.floor();
        let frac = lag - m0;
        let m0 = m0 as usize;
        // the nominal reference: the tool one tooth period ago
        let lagged = self.position_lagged(st, x);
        let have = lagged.is_some();
        let x_prev = lagged.unwrap_or(*x);
        let sweep = self.sweep;
        let mut acc = Vector3::zeros();
        for (k, row) in self.offset.iter().enumerate().take(self.slices) {
            for (j, (arc, off)) in cut.teeth.iter().zip(row).enumerate().take(zt) {
                let slot = k * zt + j;
                if !arc.engaged {
                    continue;
                }
                let mut base = angle + off;
                if base >= TWO_PI {
                    base -= TWO_PI;
                }
                let (a, b) = if law.up {
                    (base, base + sweep)
                } else {
                    (-(base + sweep), -base)
                };
                let (trig_a, trig_b) = (|| a.sin_cos(), || b.sin_cos());
                let Some(ig) = arc_integrals(
                    (a, b),
                    trig_a,
                    trig_b,
                    (0.0, arc.phi_ex),
                    &P_ZERO,
                    &arc.p_ex,
                ) else {
                    continue;
                };
                let rho = law.runout[j];
                if !have {
                    st.set_surface(
                        slot,
                        Surface {
                            x: *x,
                            rho,
                            valid: true,
                        },
                    );
                    continue;
                }
                // the surface at this angle: what the previous tooth left one period ago
                let prev = k * zt + (j + zt - 1) % zt;
                let (s0, s1) = (st.surface(m0, prev), st.surface(m0 + 1, prev));
                let (x_s, rho_s) = if s0.valid && s1.valid {
                    (
                        s0.x * (1.0 - frac) + s1.x * frac,
                        s0.rho * (1.0 - frac) + s1.rho * frac,
                    )
                } else {
                    (x_prev, law.runout[(j + zt - 1) % zt])
                };
                let d = x - x_s;
                let (d_t, d_n, dr) = (d.dot(&fr.t), d.dot(&fr.n), rho - rho_s);
                // the mean chip over the step's part of the geometric arc decides whether the
                // tooth cut there (and left its own surface) or passed above it
                let h_mean = (d_t * ig[1] + d_n * ig[2] + dr * ig[0]) / ig[0];
                st.set_surface(
                    slot,
                    if h_mean > 0.0 {
                        Surface {
                            x: *x,
                            rho,
                            valid: true,
                        }
                    } else {
                        Surface {
                            x: x_s,
                            rho: rho_s,
                            valid: true,
                        }
                    },
                );
                if let Some((lo, hi, p_lo, p_hi)) = chip_arc(d_t, d_n, dr, arc) {
                    if let Some(ii) = arc_integrals((a, b), trig_a, trig_b, (lo, hi), &p_lo, &p_hi)
                    {
                        acc += self.chip_terms(cut, (d_t, d_n, dr), &ii);
                    }
                }
            }
        }
        have.then_some(acc * (self.a_p / self.slices as f64 / sweep))
    }

    /// The step's shared cut of a rectangular engagement `depth` × a_p at the feed per tooth
    /// `fz` > 0: the Kienzle coefficient at the mean chip of the arc, and each tooth's arcs
    /// (the mechanistic law's, [`MechanisticLaw`]): the same for every slice.
    #[inline]
    fn step_cut(&self, depth: f64, fz: f64) -> StepCut {
        let law = &self.law;
        let r = law.radius;
        let zt = law.teeth;
        let a_mean = depth.clamp(1.0e-7, 2.0 * r);
        let c_m = (1.0 - a_mean / r).clamp(-1.0, 1.0);
        let phi_m = c_m.acos();
        let h_m = (fz * (1.0 - c_m) / phi_m.max(1.0e-9)).max(1.0e-7);
        let k_tc = law.kc11 * (h_m / 1.0e-3).powf(-law.mc);
        let mut teeth = [ToothArc::NONE; 16];
        for (j, arc) in teeth.iter_mut().enumerate().take(zt) {
            let d = depth + law.runout[j];
            if d <= 0.0 {
                continue;
            }
            let c = (1.0 - d / r).clamp(-1.0, 1.0);
            let phi_ex = c.acos();
            let s_ex = (1.0 - c * c).max(0.0).sqrt();
            let p_ex = prims_sc(phi_ex, s_ex, c);
            // the static chip h = f_z·sin φ + dr is positive on asin(−dr/f_z) < φ < π − that
            let dr = law.runout[j] - law.runout[(j + zt - 1) % zt];
            let q = -dr / fz;
            *arc = ToothArc {
                engaged: true,
                dr,
                phi_ex,
                p_ex,
                ..ToothArc::NONE
            };
            if q >= 1.0 {
                continue;
            }
            let (lo, p_lo, hi0, s_hi0, c_hi0) = if q <= -1.0 {
                (0.0, P_ZERO, std::f64::consts::PI, 0.0, -1.0)
            } else {
                let a0 = q.asin();
                let cq = (1.0 - q * q).sqrt();
                let lo = if a0 > 0.0 {
                    (a0, prims_sc(a0, q, cq))
                } else {
                    (0.0, P_ZERO)
                };
                (lo.0, lo.1, std::f64::consts::PI - a0, q, -cq)
            };
            let (hi, p_hi) = if phi_ex <= hi0 {
                (phi_ex, p_ex)
            } else {
                (hi0, prims_sc(hi0, s_hi0, c_hi0))
            };
            if hi <= lo {
                continue;
            }
            arc.cuts = true;
            arc.lo = lo;
            arc.hi = hi;
            arc.p_lo = p_lo;
            arc.p_hi = p_hi;
        }
        StepCut {
            k_tc,
            k_rc: k_tc * law.radial_ratio,
            k_ac: k_tc * law.axial_ratio,
            teeth,
        }
    }

    /// The force of a tooth's chip h = f_t·sin φ + f_n·cos φ + dr (`chip` = (f_t, f_n, dr))
    /// from the integrals `ii` over the part of its sweep where it cuts, angle-summed, per unit
    /// width (components along t, n, b): cutting terms K·h and edge terms.
    #[inline]
    fn chip_terms(
        &self,
        cut: &StepCut,
        (ft, fnp, dr): (f64, f64, f64),
        ii: &[f64; 6],
    ) -> Vector3<f64> {
        let law = &self.law;
        // ∫h, ∫h·sin, ∫h·cos
        let ih = ft * ii[1] + fnp * ii[2] + dr * ii[0];
        let ihs = ft * ii[4] + fnp * ii[3] + dr * ii[1];
        let ihc = ft * ii[3] + fnp * ii[5] + dr * ii[2];
        let ft_c = cut.k_tc * ihc + law.k_te * ii[2];
        let ft_s = cut.k_tc * ihs + law.k_te * ii[1];
        let fr_c = cut.k_rc * ihc + law.k_re * ii[2];
        let fr_s = cut.k_rc * ihs + law.k_re * ii[1];
        let fa = cut.k_ac * ih + law.k_ae * ii[0];
        if law.up {
            // on the tool: t: −F_t cos φ − F_r sin φ; n: F_t sin φ − F_r cos φ
            Vector3::new(-ft_c - fr_s, ft_s - fr_c, -fa)
        } else {
            // climb: the tooth velocity is reversed
            Vector3::new(ft_c - fr_s, -ft_s - fr_c, -fa)
        }
    }

    /// The mechanistic force averaged over a revolution at the nominal chip (every tooth's
    /// whole arc once; the helix only shifts the phases).
    #[inline]
    fn revolution_mean(&self, cut: &StepCut, fz: f64) -> Vector3<f64> {
        let mut acc = Vector3::zeros();
        for arc in cut.teeth.iter().take(self.law.teeth) {
            if arc.cuts {
                let mut ii = [0.0; 6];
                for (i, v) in ii.iter_mut().enumerate() {
                    *v = arc.p_hi[i] - arc.p_lo[i];
                }
                acc += self.chip_terms(cut, (fz, 0.0, arc.dr), &ii);
            }
        }
        acc * (self.a_p / TWO_PI)
    }

    /// The static chip's force over the step at spindle angle `angle` (in [0, 2π)), per unit
    /// of the engagement's width (components along t, n, b); only the teeth inside their arc
    /// are integrated.
    #[inline]
    fn step_force(&self, cut: &StepCut, fz: f64, angle: f64) -> Vector3<f64> {
        let law = &self.law;
        let sweep = self.sweep;
        // the step's ends by rotation: the spindle angle's sine and cosine once, the slices'
        // and teeth's offsets and the sweep precomputed
        let (s_th, c_th) = angle.sin_cos();
        let (s_sw, c_sw) = self.sweep_trig;
        let mut stat = Vector3::zeros();
        for (row, trig_row) in self.offset.iter().zip(&self.offset_trig).take(self.slices) {
            for ((arc, off), &(s_o, c_o)) in cut.teeth.iter().zip(row).zip(trig_row).take(law.teeth)
            {
                if !arc.cuts {
                    continue;
                }
                let mut base = angle + off;
                if base >= TWO_PI {
                    base -= TWO_PI;
                }
                let start = || (s_th * c_o + c_th * s_o, c_th * c_o - s_th * s_o);
                let end = || {
                    let (s, c) = start();
                    (s * c_sw + c * s_sw, c * c_sw - s * s_sw)
                };
                let ii = if law.up {
                    arc_integrals(
                        (base, base + sweep),
                        start,
                        end,
                        (arc.lo, arc.hi),
                        &arc.p_lo,
                        &arc.p_hi,
                    )
                } else {
                    // climb: the tooth travels φ downward; mirror the sweep
                    let neg = |(s, c): (f64, f64)| (-s, c);
                    arc_integrals(
                        (-(base + sweep), -base),
                        || neg(end()),
                        || neg(start()),
                        (arc.lo, arc.hi),
                        &arc.p_lo,
                        &arc.p_hi,
                    )
                };
                if let Some(ii) = ii {
                    stat += self.chip_terms(cut, (fz, 0.0, arc.dr), &ii);
                }
            }
        }
        stat * (self.a_p / self.slices as f64 / sweep)
    }
}

/// The arc of the geometric arc [0, φ_ex] of `arc` where the chip h = f_t·sin φ + f_n·cos φ + dr
/// is positive (the main lobe of A·sin(φ + γ) > −dr, as the mechanistic law takes it), with the
/// antiderivatives at its ends; `None` where the tooth takes no chip.
#[inline]
fn chip_arc(ft: f64, fnp: f64, dr: f64, arc: &ToothArc) -> Option<(f64, f64, [f64; 6], [f64; 6])> {
    let amp = ft.hypot(fnp);
    let (lo, hi) = if amp <= 0.0 {
        if dr > 0.0 {
            (0.0, std::f64::consts::PI)
        } else {
            return None;
        }
    } else {
        let q = -dr / amp;
        if q >= 1.0 {
            return None;
        } else if q <= -1.0 {
            (0.0, std::f64::consts::PI)
        } else {
            let gamma = fnp.atan2(ft);
            let a0 = q.asin();
            ((a0 - gamma).max(0.0), std::f64::consts::PI - a0 - gamma)
        }
    };
    let (hi, p_hi) = if arc.phi_ex <= hi {
        (arc.phi_ex, arc.p_ex)
    } else {
        let (s, c) = hi.sin_cos();
        (hi, prims_sc(hi, s, c))
    };
    if hi <= lo {
        return None;
    }
    let p_lo = if lo == 0.0 {
        P_ZERO
    } else {
        let (s, c) = lo.sin_cos();
        prims_sc(lo, s, c)
    };
    Some((lo, hi, p_lo, p_hi))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::{CutKinematics, Engagement, ForceLaw};

    /// The force of [`ToothForces::force`] in the mechanistic law's general form: the law over
    /// the rectangle's slices at the step, its revolution average, its dynamic-chip term.
    fn reference(t: &ToothForces, depth: f64, fz: f64, angle: f64, mean: CosimForce) -> CosimForce {
        let m = tnb(&mean);
        let m_tn = (m.x * m.x + m.y * m.y).sqrt();
        let kin = |angle: f64, dt: f64| CutKinematics {
            feed_per_tooth: fz,
            plunge_per_tooth: 0.0,
            angle,
            omega: t.omega,
            dt,
        };
        let bar = t.law.force(
            &Engagement::rectangle(depth, t.a_p, 1),
            &kin(0.0, TWO_PI / t.omega),
        );
        let bar_tn = bar.tnb.x.hypot(bar.tnb.y);
        let eng = Engagement::rectangle(depth, t.a_p, t.slices);
        let now = t.law.force(&eng, &kin(angle, t.h));
        let f = m + (now.tnb - bar.tnb) * (m_tn / bar_tn);
        CosimForce {
            f_t: -f.x,
            f_n: -f.y,
            f_b: f.z,
        }
    }

    /// The per-step form of the forced content (each tooth's arcs once per step, the slices' phases precomputed, only
    /// the teeth in the cut integrated) is the general law's to rounding, in up and climb
    /// milling, with and without run-out, at depths where the run-out takes a tooth out of the
    /// cut, over every spindle phase of a revolution.
    #[test]
    fn the_per_step_form_is_the_general_law() {
        let mut worst = 0.0f64;
        for (mode, runout, slices) in [
            (crate::config::MillingMode::Up, 2.0, 4),
            (crate::config::MillingMode::Up, 0.0, 1),
            (crate::config::MillingMode::Down, 5.0, 7),
        ] {
            let mut c = cfg();
            c.cutter.mode = mode;
            c.cutter.runout_um = runout;
            c.cutter.runout_phase_deg = 17.0;
            c.cosim.tooth_slices = slices;
            let h = 2.5e-5;
            let t = ToothForces::new(&c, h, "h").unwrap();
            for depth in [0.3e-3, 1.0e-3, 3.5e-6] {
                for fz in [3.125e-6, 12.5e-6] {
                    for k in 0..200 {
                        let angle = t.spindle_angle(k as f64 * h * 0.53);
                        let a = t.force(depth, fz, angle, MEAN);
                        let b = reference(&t, depth, fz, angle, MEAN);
                        for (u, v) in [(a.f_t, b.f_t), (a.f_n, b.f_n), (a.f_b, b.f_b)] {
                            let e = (u - v).abs() / MEAN.f_n;
                            worst = worst.max(e);
                            assert!(e < 1e-9, "{mode:?} {depth} {fz} {angle}: {u} vs {v}");
                        }
                    }
                }
            }
        }
        println!("largest difference {worst:.2e} of the mean normal force");
    }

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
                .map(|k| t.force(depth, fz, t.spindle_angle(k as f64 * h), MEAN).f_n)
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
            let a = coarse.force(1e-3, fz, coarse.spindle_angle(t0), MEAN);
            let b: f64 = (0..10)
                .map(|i| {
                    let t = t0 + i as f64 * 7.5e-6;
                    fine.force(1e-3, fz, fine.spindle_angle(t), MEAN).f_n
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
        let mut st = t.state();
        // feed along t at 5 mm/s and a ramp into the material along n at 1 mm/s
        let x = |k: usize| Vector3::new(5e-3 * k as f64 * h, 1e-3 * k as f64 * h, 0.0);
        let mut seen = None;
        for k in 0..200 {
            let d = t
                .position_lagged(&st, &x(k))
                .map(|p| (x(k) - p).dot(&fr.t))
                .zip(t.position_lagged(&st, &x(k)).map(|p| (x(k) - p).dot(&fr.n)));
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

    /// The nonlinear chip: a tooth that has left the cut takes no chip and gives no force,
    /// and the surface memory keeps what the tooth before it left. The tool cuts at the nominal
    /// feed for a revolution, is pulled 20 µm out of the material (−n) for one tooth period
    /// (every tooth's chip is negative: no force at all), and comes back: the first tooth back
    /// cuts against the surface the teeth left before the retreat, two tooth periods of feed.
    #[test]
    fn a_tooth_out_of_the_cut_takes_no_chip_and_the_surface_remembers() {
        let mut c = cfg();
        c.cutter.runout_um = 0.0;
        c.cutter.helix_deg = 0.0;
        c.cosim.tooth_slices = 1;
        let h = 2.5e-5;
        let t = ToothForces::new(&c, h, "h").unwrap();
        let fr = frame();
        let fz = 5e-3 / 1600.0;
        let v = 5e-3;
        let mut st = t.state();
        let lag = t.lag_steps.round() as usize; // 25
        let cut = |depth| {
            let sc = t.step_cut(depth, fz);
            (sc, depth)
        };
        let (sc, _) = cut(1e-3);
        let mut out_max = 0.0f64;
        let mut back_sum = Vector3::zeros();
        let mut nominal_sum = Vector3::zeros();
        for k in 0..(8 * lag) {
            let time = k as f64 * h;
            let away = if (4 * lag..5 * lag).contains(&k) {
                -20e-6
            } else {
                0.0
            };
            let x = Vector3::new(v * time, away, 0.0);
            let angle = t.spindle_angle(time);
            let nl = t.nonlinear_step(&mut st, &sc, angle, &x, &fr);
            st.end_step(Vector3::zeros());
            st.push(&x);
            let f = nl.unwrap_or(Vector3::zeros());
            if (4 * lag..5 * lag).contains(&k) {
                out_max = out_max.max(f.norm());
            } else if (5 * lag..6 * lag).contains(&k) {
                back_sum += f;
            } else if (3 * lag..4 * lag).contains(&k) {
                nominal_sum += f;
            }
        }
        println!(
            "out of the cut: |F| ≤ {out_max:e} N; the tooth period after: {:?} N vs a nominal              one {:?} N",
            back_sum / lag as f64,
            nominal_sum / lag as f64
        );
        assert_eq!(out_max, 0.0, "a tooth out of the cut gave force");
        // twice the chip's cutting term on the same edge term: well above the nominal force
        // along the feed
        let (b, n) = (back_sum.x.abs(), nominal_sum.x.abs());
        assert!(b > 1.5 * n, "{b} vs {n}");
    }

    /// One second of the twin's tool mode (10 N/µm on 1 kg, ζ = 0.05: 503 Hz, along t and n,
    /// started 0.1 µm off) under the cut at `level` N of normal force, the tooth forces at step
    /// `h`, with (`regenerate`) or without the nonlinear regenerative chip: the largest |y| over
    /// the last quarter and the smallest normal force there.
    fn twins_tool_mode(
        t: &ToothForces,
        h: f64,
        fz: f64,
        fr: &CosimFrame,
        level: f64,
        regenerate: bool,
    ) -> (f64, f64) {
        let (k, zeta, m) = (1e7f64, 0.05, 1.0);
        let c_d = 2.0 * zeta * (k * m).sqrt();
        let mean = CosimForce {
            f_t: 0.4 * level,
            f_n: level,
            f_b: 0.0,
        };
        let mut st = t.state();
        let (mut x, mut v) = (Vector3::new(0.0, 1e-7, 0.0), Vector3::zeros());
        let n = 40_000;
        let (mut amp, mut f_min) = (0.0f64, f64::INFINITY);
        for step in 0..n {
            let time = step as f64 * h;
            let pos = Vector3::new(5e-3 * time + x.x, x.y, 0.0);
            let cut = MeanCut {
                depth: 1e-3,
                fz,
                mean,
            };
            let f = if regenerate {
                t.step(&mut st, time, &pos, fr, cut)
            } else {
                t.force(1e-3, fz, t.spindle_angle(time), mean)
            };
            let load = Vector3::new(-(f.f_t - mean.f_t), -(f.f_n - mean.f_n), 0.0);
            v += (load - x * k - v * c_d) / m * h;
            x += v * h;
            if step >= 3 * n / 4 {
                amp = amp.max(x.y.abs());
                f_min = f_min.min(f.f_n);
            }
        }
        (amp, f_min)
    }

    /// Run-out larger than the chip (5 µm against a largest static chip of 1.5 µm) on the twin's
    /// tool mode at a large force: one tooth takes most of the cut, the others none, and the
    /// vibration stays bounded (no tooth's chip is negative, so no force pulls the tool into
    /// the material): the largest displacement over the last quarter of a second is within a
    /// few times the forced one's, and the normal force on the tool never pulls it in.
    #[test]
    fn runout_larger_than_the_chip_keeps_the_dynamic_chip_bounded() {
        let h = 2.5e-5;
        let fz = 5e-3 / 1600.0;
        let fr = frame();
        let mut c = cfg();
        c.cutter.runout_um = 5.0;
        let t = ToothForces::new(&c, h, "h").unwrap();
        let level = 120.0;
        let run = |regenerate: bool| twins_tool_mode(&t, h, fz, &fr, level, regenerate);
        let ((regen, f_min), (forced, _)) = (run(true), run(false));
        println!(
            "5 µm run-out, {level} N: |y| last quarter {regen:.3e} m nonlinear chip, {forced:.3e} m forced; smallest normal contact force {f_min:.1} N"
        );
        assert!(
            regen.is_finite() && regen < 3.0 * forced,
            "{regen:e} vs {forced:e}"
        );
        assert!(f_min > 0.0, "the contact pulled the tool in: {f_min}");
    }

    /// Regeneration is in the model: a light, flexible mode along n, started 1 µm off, without
    /// run-out, vibrates far more than the tooth forces alone make it (chatter, bounded by the
    /// teeth leaving the cut) at a large cutting-force level, and no more than they do at a
    /// small one; "alone" is the same run with the forced content only. (The 1.3 kHz mode,
    /// a stability pocket of the linear lobes, is printed: at 600 N its forced vibration is
    /// many times the chip, where the lobes of the linear model do not apply.)
    #[test]
    fn a_flexible_mode_chatters_at_a_large_force_level_and_not_at_a_small_one() {
        // no run-out: without vibration the nonlinear chip is the forced one
        let mut c = cfg();
        c.cutter.runout_um = 0.0;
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
            let mut st = t.state();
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
                    t.force(1e-3, fz, t.spindle_angle(time), mean)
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
        assert!(big > 3.0 * big_forced, "no chatter at 600 N");
        assert!(small < 1.2 * small_forced + 1e-9, "chatter at 0.5 N");
        assert!(pocket.is_finite() && big.is_finite());
    }

    /// The twin's cut on the twin's tool mode (`paper-experiment`: 4 flutes at 24 000 r/min,
    /// f_z 3.125 µm, a_p 2 mm, 1 mm radial depth; `plant.tool_stiffness_n_per_um` 10,
    /// `tool_modal_mass_kg` 1, `tool_damping_ratio` 0.05: 503 Hz) with the nonlinear chip: the
    /// vibration stays bounded at every force level the passes reach (20–120 N), with and
    /// without the 2 µm run-out, within ten times the forced one (printed: without run-out the
    /// regenerative response is 3–5× the forced one, the edge terms switching where the chip
    /// crosses zero at up milling's entry; with it, below the forced one).
    #[test]
    fn the_twins_tool_mode_stays_bounded_at_the_twins_cut() {
        let h = 2.5e-5;
        let fz = 5e-3 / 1600.0;
        let fr = frame();
        for runout in [0.0, 2.0] {
            let mut c = cfg();
            c.cutter.runout_um = runout;
            let t = ToothForces::new(&c, h, "h").unwrap();
            for level in [20.0, 60.0, 120.0] {
                let run = |regenerate: bool| twins_tool_mode(&t, h, fz, &fr, level, regenerate).0;
                let (regen, forced) = (run(true), run(false));
                println!(
                    "run-out {runout} µm, {level} N: |y| last quarter {regen:.3e} m with the \
                     regenerative term, {forced:.3e} m forced"
                );
                assert!(
                    regen.is_finite() && regen <= 10.0 * forced,
                    "run-out {runout} µm, {level} N: {regen:e} vs {forced:e}"
                );
            }
        }
    }
}
