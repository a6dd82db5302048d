//! The one trait every force controller implements ([`ForceController`]), its input, the
//! controller kinds, and [`Controller`]: the enum that builds a kind's law and dispatches to it
//! without allocation. The laws themselves are in `laws.rs` (none, impedance, PI-admittance,
//! FDAFC), `fdafc_paper.rs` and `railmill.rs`; the controller's output ([`ControllerOutput`])
//! is part of the cycle's output in `railmill-core`.

use railmill_core::cycle::{ContactWrench, ControllerOutput};

use crate::fdafc_paper::FdafcPaper;
use crate::laws::{Common, Fdafc, ImpedanceControl, NoForceControl, PiAdmittanceControl};
use crate::params::ControlParams;
use crate::railmill::RailmillControl;

/// Where the task is along the path.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct PathState {
    /// Arc length, m.
    pub s: f64,
    /// Nominal (expected) feed speed v_d, m/s.
    pub feed_nominal: f64,
    /// Desired tangential force at the nominal feed (f_dt), N.
    pub f_t_ref: f64,
    /// Desired normal force at the nominal feed (f_dn), N.
    pub f_n_ref: f64,
}

/// The measured tool relative to the path (from forward kinematics): its offset and speeds
/// in the contact frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct ToolOffset {
    /// Measured tool offset along n from the nominal path point, m.
    pub x_n: f64,
    /// Measured tool velocity along n, m/s.
    pub v_n: f64,
    /// Measured tool velocity along t, m/s.
    pub v_t: f64,
}

/// Everything a controller sees in one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct ControllerInput {
    /// Time, s (caller's time base; controllers use only `dt`).
    pub t: f64,
    /// Conditioned wrench in the contact frame.
    pub wrench: ContactWrench,
    /// Contact detector output (hysteresis + debounce).
    pub in_contact: bool,
    /// A new sensor sample entered the conditioning this cycle (false while the last sample
    /// is held: the sensor runs slower than the control cycle).
    pub new_sample: bool,
    pub path: PathState,
    pub tool: ToolOffset,
}

/// One trait for every force controller. Implementations are deterministic, never allocate,
/// never do I/O and never read a clock.
pub(crate) trait ForceController {
    fn update(&mut self, input: &ControllerInput, dt: f64) -> ControllerOutput;
    /// Back to the initial state (x_c = 0, adapted parameters to their initial values).
    fn reset(&mut self);
}

/// The controllers to compare.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Nominal path, constant feed ("without force control").
    None,
    /// Fixed-gain position-based impedance on the normal channel (Hogan).
    Impedance,
    /// PI force control through an admittance.
    PiAdmittance,
    /// PI-admittance with its gains scheduled on FDAFC's contact-stiffness estimate.
    PiAdmittanceGs,
    /// FDAFC normal loop only ("normal force control only").
    FdafcNormal,
    /// FDAFC: both loops and the reference coupling ("compound force control").
    Fdafc,
    /// FDAFC as the paper prints it (Eqs. 12–29, three typos corrected, nothing added).
    FdafcPaper,
    /// railmill's controller: gain-scheduled PI-admittance with a Smith predictor on the loop
    /// latency (`crate::railmill`).
    Railmill,
}

impl ControllerKind {
    pub const ALL: [ControllerKind; 8] = [
        ControllerKind::None,
        ControllerKind::Impedance,
        ControllerKind::PiAdmittance,
        ControllerKind::PiAdmittanceGs,
        ControllerKind::FdafcNormal,
        ControllerKind::Fdafc,
        ControllerKind::FdafcPaper,
        ControllerKind::Railmill,
    ];
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::None => "none",
            ControllerKind::Impedance => "impedance",
            ControllerKind::PiAdmittance => "pi-admittance",
            ControllerKind::PiAdmittanceGs => "pi-admittance-gs",
            ControllerKind::FdafcNormal => "fdafc-normal",
            ControllerKind::Fdafc => "fdafc",
            ControllerKind::FdafcPaper => "fdafc-paper",
            ControllerKind::Railmill => "railmill",
        }
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown controller name.
#[derive(Debug, Clone, thiserror::Error)]
#[error(
    "unknown controller `{0}` (known: none, impedance, pi-admittance, pi-admittance-gs, fdafc-normal, fdafc, fdafc-paper, railmill)"
)]
pub struct UnknownController(pub String);

impl std::str::FromStr for ControllerKind {
    type Err = UnknownController;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ControllerKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownController(s.to_string()))
    }
}

/// Any of the controllers (static dispatch, `Copy`, no allocation; the size difference
/// between variants is intended: no boxing in the control cycle).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Controller {
    None(NoForceControl),
    Impedance(ImpedanceControl),
    PiAdmittance(PiAdmittanceControl),
    Fdafc(Fdafc),
    FdafcPaper(FdafcPaper),
    Railmill(RailmillControl),
}

impl Controller {
    pub fn new(kind: ControllerKind, p: &ControlParams) -> Self {
        match kind {
            ControllerKind::None => Controller::None(NoForceControl {
                common: Common::from(p),
            }),
            ControllerKind::Impedance => Controller::Impedance(ImpedanceControl::new(p)),
            ControllerKind::PiAdmittance => {
                Controller::PiAdmittance(PiAdmittanceControl::new(p, false))
            }
            ControllerKind::PiAdmittanceGs => {
                Controller::PiAdmittance(PiAdmittanceControl::new(p, true))
            }
            ControllerKind::FdafcNormal => Controller::Fdafc(Fdafc::new(p, false)),
            ControllerKind::Fdafc => Controller::Fdafc(Fdafc::new(p, true)),
            ControllerKind::FdafcPaper => Controller::FdafcPaper(FdafcPaper::new(p)),
            ControllerKind::Railmill => Controller::Railmill(RailmillControl::new(p)),
        }
    }
    pub fn kind(&self) -> ControllerKind {
        match self {
            Controller::None(_) => ControllerKind::None,
            Controller::Impedance(_) => ControllerKind::Impedance,
            Controller::PiAdmittance(c) if c.scheduled => ControllerKind::PiAdmittanceGs,
            Controller::PiAdmittance(_) => ControllerKind::PiAdmittance,
            Controller::Fdafc(f) if f.compound => ControllerKind::Fdafc,
            Controller::Fdafc(_) => ControllerKind::FdafcNormal,
            Controller::FdafcPaper(_) => ControllerKind::FdafcPaper,
            Controller::Railmill(_) => ControllerKind::Railmill,
        }
    }
    /// Bumpless parameter change: gains move toward `p` with `slew.time_constant_s`
    /// (the slew time constant itself is taken from `p` at once).
    pub fn set_params(&mut self, p: &ControlParams) {
        match self {
            Controller::None(c) => c.common = Common::from(p),
            Controller::Impedance(c) => c.set_target(p),
            Controller::PiAdmittance(c) => c.set_target(p),
            Controller::Fdafc(c) => c.set_target(p),
            Controller::FdafcPaper(c) => c.set_target(p),
            Controller::Railmill(c) => c.set_target(p),
        }
    }
}

impl ForceController for Controller {
    fn update(&mut self, input: &ControllerInput, dt: f64) -> ControllerOutput {
        match self {
            Controller::None(c) => c.update(input, dt),
            Controller::Impedance(c) => c.update(input, dt),
            Controller::PiAdmittance(c) => c.update(input, dt),
            Controller::Fdafc(c) => c.update(input, dt),
            Controller::FdafcPaper(c) => c.update(input, dt),
            Controller::Railmill(c) => c.update(input, dt),
        }
    }
    fn reset(&mut self) {
        match self {
            Controller::None(c) => c.reset(),
            Controller::Impedance(c) => c.reset(),
            Controller::PiAdmittance(c) => c.reset(),
            Controller::Fdafc(c) => c.reset(),
            Controller::FdafcPaper(c) => c.reset(),
            Controller::Railmill(c) => c.reset(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tests::plant;

    /// Per-cycle change of the command (Δx_c, Δfeed) for cycles 1000..3000, with a parameter
    /// change to `q` at cycle 1000 (q = p: no change).
    fn steps_after_change(
        kind: ControllerKind,
        p: &ControlParams,
        q: &ControlParams,
    ) -> (Vec<(f64, f64)>, ControllerOutput) {
        let mut c = Controller::new(kind, p);
        let input = plant::steady_cut_input();
        let mut last = c.update(&input, 1e-3);
        let mut steps = Vec::new();
        for i in 0..3000 {
            if i == 1000 {
                c.set_params(q);
            }
            let o = c.update(&input, 1e-3);
            if i >= 1000 {
                steps.push((o.x_c - last.x_c, o.feed_speed - last.feed_speed));
            }
            last = o;
        }
        (steps, last)
    }

    /// Max per-cycle command step caused by the change: |Δx_c − Δx_c⁰| + |Δfeed − Δfeed⁰| against
    /// the same run without a change (the input is a fixed force that does not respond to x_c, so
    /// an integrating controller moves steadily on its own; that motion is not the bump).
    fn max_bump(
        kind: ControllerKind,
        p: &ControlParams,
        q: &ControlParams,
    ) -> (f64, ControllerOutput) {
        let (base, _) = steps_after_change(kind, p, p);
        let (st, last) = steps_after_change(kind, p, q);
        let bump = st
            .iter()
            .zip(&base)
            .map(|(a, b)| (a.0 - b.0).abs() + (a.1 - b.1).abs())
            .fold(0.0, f64::max);
        (bump, last)
    }

    #[test]
    fn parameter_change_is_bumpless() {
        let p = ControlParams::default();
        let mut q = p.clone();
        q.impedance.k_d_n_per_m *= 3.0;
        q.impedance.c_d_ns_per_m *= 0.5;
        q.pi_admittance.kp_m_per_s_n *= 3.0;
        q.tangential.time_constant_s *= 0.3;
        q.normal.eta_k_per_s *= 2.0;
        q.normal.bandwidth_min_hz *= 0.5;
        q.normal.bandwidth_max_hz *= 0.5;
        let mut abrupt = q.clone();
        abrupt.slew.time_constant_s = 0.0;
        for kind in ControllerKind::ALL {
            let (slewed, last) = max_bump(kind, &p, &q);
            let (jump, _) = max_bump(kind, &p, &abrupt);
            println!(
                "{kind}: max command step after the change {slewed:.3e} (abrupt switch: {jump:.3e})"
            );
            // Never faster than 10 mm/s of command motion per cycle, and never worse than switching.
            assert!(slewed <= 1e-5 + 1e-12, "{kind}: {slewed}");
            assert!(slewed <= jump + 1e-12, "{kind}: {slewed} vs {jump}");
            if kind == ControllerKind::Impedance {
                // The gains did reach the new values.
                assert!(
                    (last.diag.k_d - q.impedance.k_d_n_per_m).abs()
                        < 1e-3 * q.impedance.k_d_n_per_m
                );
            }
        }
    }

    /// The at-rest rule and the re-placement (`normal.estimator_rest_decrease`, `normal.reschedule_on_estimate`)
    /// turned off, and on again, while running in a steady cut: the switch itself changes nothing
    /// (the command is the one of the run without the change, to the bit here: no state is reset;
    /// the rule starts from the estimate it finds and the re-placement scales only on a later
    /// at-rest softening).
    #[test]
    fn estimator_rest_switches_change_bumplessly() {
        let p = ControlParams::default();
        let mut off = p.clone();
        off.normal.estimator_rest_decrease = false;
        off.normal.reschedule_on_estimate = false;
        for kind in [ControllerKind::FdafcNormal, ControllerKind::Fdafc] {
            for (from, to) in [(&p, &off), (&off, &p)] {
                let (step, _) = max_bump(kind, from, to);
                println!("{kind}: command difference after switching {step:.3e} m");
                assert!(step <= 1e-12, "{kind}: {step}");
            }
        }
    }

    /// The shared switch `conditioning.deadband_compensation` turned off, and on again, while
    /// running in a steady cut. The compensation is the inverse of the conditioning's map, not a
    /// gain, so it changes at once (it must match the conditioning's deadband in every cycle;
    /// `ControlCycle::set_params` changes both together, tested in
    /// `cycle::deadband_change_leaves_every_controller_unmoved`). Switching it alone is a step of
    /// d = 0.2 N in the force the loops regulate, which they answer smoothly: in the 0.2 s after the
    /// switch (the fixed input makes the loops drift toward their limits, and where a limit is met
    /// later the difference of two runs is the drift itself, not a bump) the command moves by less
    /// than the bumpless bound of 10 µm per cycle.
    #[test]
    fn deadband_switch_changes_bumplessly() {
        let p = ControlParams::default();
        let mut off = p.clone();
        off.conditioning.deadband_compensation = false;
        let bump = |kind, from: &ControlParams, to: &ControlParams| {
            let (base, _) = steps_after_change(kind, from, from);
            let (st, _) = steps_after_change(kind, from, to);
            st.iter()
                .zip(&base)
                .take(200)
                .map(|(a, b)| (a.0 - b.0).abs() + (a.1 - b.1).abs())
                .fold(0.0, f64::max)
        };
        for kind in ControllerKind::ALL {
            if kind == ControllerKind::None {
                continue;
            }
            for (from, to) in [(&p, &off), (&off, &p)] {
                let step = bump(kind, from, to);
                println!("{kind}: command step after switching {step:.3e} m");
                // (the PI-admittances, railmill's among them, run on their velocity limit under
                // this fixed input, which the 0.2 N change does not move them off)
                let saturated = matches!(
                    kind,
                    ControllerKind::PiAdmittance
                        | ControllerKind::PiAdmittanceGs
                        | ControllerKind::Railmill
                );
                assert!(
                    saturated || step > 0.0,
                    "{kind}: the switch changed nothing"
                );
                // fdafc-paper's feed law is Eq. 13's static v_c = z·e: it answers the step of d in
                // F_t with z·d in the same cycle (z = g·v_d/(κ·F_dt), no dynamics to smooth it).
                let bound = if kind == ControllerKind::FdafcPaper {
                    let (f, d) = (&p.fdafc_paper, p.conditioning.deadband_n);
                    let z = f.feed_gain * 0.005 / (p.tangential.force_exponent * 30.0);
                    1e-5 + z * d * (1.0 + 1e-9)
                } else {
                    1e-5
                };
                assert!(step <= bound, "{kind}: {step} > {bound}");
            }
        }
    }
}
