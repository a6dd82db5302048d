//! The named boolean switches of the controller TOML: every mechanism of railmill's controllers
//! that the paper does not have (and the one conditioning option all controllers share), so
//! that each one's contribution can be measured by turning it off (`railmill ablate`).
//!
//! A switch's name is its TOML key (`section.key`). Two switches select between a railmill
//! form and the paper's form of the same law rather than add a mechanism: `tangential.update`
//! (on = the incremental law, off = Eq. 13's proportional law as printed) and `coupling.law`
//! (on = the exact power law of Eq. 14, off = Eq. 17's first-order schedule); they are stored
//! as the enum values of those keys.
//!
//! API: [`switches`] lists a controller's switches; [`ControlParams::switch`] reads one and
//! [`ControlParams::set_switch`] sets one; both name the switch and the controller in their
//! error.

use crate::force_controller::ControllerKind;
use crate::params::{ControlParams, FeedUpdate, ParamError, ReferenceLaw};

/// One switch: its TOML key, what it does, and whether it is shared by every controller (a
/// conditioning option) rather than a mechanism of this controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SwitchInfo {
    pub name: &'static str,
    pub doc: &'static str,
    pub shared: bool,
}

const fn sw(name: &'static str, doc: &'static str) -> SwitchInfo {
    SwitchInfo {
        name,
        doc,
        shared: false,
    }
}

const DEADBAND: SwitchInfo = SwitchInfo {
    name: "conditioning.deadband_compensation",
    doc: "every controller receives the force with the deadband's shift undone outside ±d",
    shared: true,
};
const ESTIMATOR: SwitchInfo = sw(
    "normal.stiffness_estimator",
    "online least-squares estimate of the contact stiffness ∂F_n/∂x_c (off: the prior)",
);
const REST_DECREASE: SwitchInfo = sw(
    "normal.estimator_rest_decrease",
    "the estimator lowers k̂ from the force at rest (a softer contact found without motion)",
);
const FALL_LIMIT: SwitchInfo = sw(
    "normal.estimator_fall_limit",
    "the estimate may fall only at the forgetting rate (off in the preset)",
);

/// Switches of FDAFC's normal loop (fdafc-normal and fdafc).
const NORMAL: [SwitchInfo; 15] = [
    ESTIMATOR,
    sw(
        "normal.gain_schedule",
        "M_d and C_d projected on bandwidth and damping bands placed on k̂ (off: on the prior)",
    ),
    REST_DECREASE,
    FALL_LIMIT,
    sw(
        "normal.reschedule_on_estimate",
        "M_d, C_d rescaled by (K_d + k̂)/(K_d + k̂_prev) when the at-rest rule changes k̂",
    ),
    sw(
        "normal.feedforward",
        "reference feed-forward: a change of F_dd moves x_c by ΔF_dd/k̂ through a prefilter",
    ),
    sw(
        "normal.feedforward_direct",
        "the part of a feed-forward change slower than the approach speed bypasses the prefilter",
    ),
    sw(
        "normal.lag_compensation",
        "the reference is delayed like the filtered measurement on smooth changes",
    ),
    sw(
        "normal.anchor_at_contact",
        "at contact onset the admittance offset is handed to the feed-forward offset",
    ),
    sw(
        "normal.anchor_continuous",
        "in contact the admittance offset is handed over continuously at anchor_rate_per_s",
    ),
    sw(
        "normal.force_rate",
        "force-rate feedback: the admittance is driven by E − T_d·Ḟ_n",
    ),
    sw(
        "normal.gradient_normalisation",
        "the Eq. 27 step is divided by 1 + ξᵀξ",
    ),
    sw(
        "normal.gradient_error_limit",
        "the force error enters Eq. 27 saturated at ±gradient_error_limit_n",
    ),
    sw(
        "normal.leakage",
        "σ-modification: K_d leaks back to its tuned value at leakage_per_s",
    ),
    sw(
        "normal.adaptation_dead_zone",
        "no Eq. 27 step while |E| ≤ adaptation_dead_zone_n (off in the preset)",
    ),
];

/// Switches of FDAFC's tangential loop and reference coupling (fdafc only).
const FEED: [SwitchInfo; 3] = [
    sw(
        "tangential.update",
        "on: incremental (integrating) feed law; off: Eq. 13's proportional law as printed",
    ),
    sw(
        "tangential.rate_limit",
        "the relative feed correction changes no faster than rate_limit_per_s",
    ),
    sw(
        "coupling.law",
        "on: F_dd by the exact power law of Eq. 14; off: Eq. 17's first-order schedule",
    ),
];

const fn concat<const N: usize>(parts: &[&[SwitchInfo]]) -> [SwitchInfo; N] {
    let mut out = [DEADBAND; N];
    let mut n = 0;
    let mut i = 0;
    while i < parts.len() {
        let mut j = 0;
        while j < parts[i].len() {
            out[n] = parts[i][j];
            n += 1;
            j += 1;
        }
        i += 1;
    }
    assert!(n == N, "switch table length");
    out
}

static FDAFC: [SwitchInfo; 19] = concat(&[&FEED, &NORMAL, &[DEADBAND]]);
static FDAFC_NORMAL: [SwitchInfo; 16] = concat(&[&NORMAL, &[DEADBAND]]);
static PI_GS: [SwitchInfo; 4] = [ESTIMATOR, REST_DECREASE, FALL_LIMIT, DEADBAND];
const PREDICTOR: SwitchInfo = sw(
    "railmill.predictor",
    "Smith predictor: the loop acts on F_n + k̂·(x_c − M(x_c)), M the modelled loop latency",
);
const SAMPLE_HOLD: SwitchInfo = sw(
    "railmill.sample_hold",
    "the latency model holds its response between sensor samples, as the measurement is held",
);
static RAILMILL: [SwitchInfo; 6] = [
    PREDICTOR,
    SAMPLE_HOLD,
    ESTIMATOR,
    REST_DECREASE,
    FALL_LIMIT,
    DEADBAND,
];
static SHARED_ONLY: [SwitchInfo; 1] = [DEADBAND];

/// The switches of controller `kind` (the shared conditioning switch included, marked
/// `shared`). `none` has none (it regulates nothing); `fdafc-paper` only the shared one.
pub fn switches(kind: ControllerKind) -> &'static [SwitchInfo] {
    match kind {
        ControllerKind::None => &[],
        ControllerKind::Impedance | ControllerKind::PiAdmittance | ControllerKind::FdafcPaper => {
            &SHARED_ONLY
        }
        ControllerKind::PiAdmittanceGs => &PI_GS,
        ControllerKind::FdafcNormal => &FDAFC_NORMAL,
        ControllerKind::Fdafc => &FDAFC,
        ControllerKind::Railmill => &RAILMILL,
    }
}

impl ControlParams {
    fn unknown_switch(kind: ControllerKind, name: &str) -> ParamError {
        let known: Vec<&str> = switches(kind).iter().map(|s| s.name).collect();
        ParamError::UnknownSwitch {
            name: name.to_string(),
            controller: kind.to_string(),
            known: if known.is_empty() {
                "none".to_string()
            } else {
                known.join(", ")
            },
        }
    }

    /// The boolean field behind a switch name (the two enum-valued switches are handled by the
    /// callers).
    fn switch_field(&mut self, name: &str) -> Option<&mut bool> {
        let n = &mut self.normal;
        Some(match name {
            "conditioning.deadband_compensation" => &mut self.conditioning.deadband_compensation,
            "tangential.rate_limit" => &mut self.tangential.rate_limit,
            "railmill.predictor" => &mut self.railmill.predictor,
            "railmill.sample_hold" => &mut self.railmill.sample_hold,
            "normal.stiffness_estimator" => &mut n.stiffness_estimator,
            "normal.gain_schedule" => &mut n.gain_schedule,
            "normal.estimator_rest_decrease" => &mut n.estimator_rest_decrease,
            "normal.estimator_fall_limit" => &mut n.estimator_fall_limit,
            "normal.reschedule_on_estimate" => &mut n.reschedule_on_estimate,
            "normal.feedforward" => &mut n.feedforward,
            "normal.feedforward_direct" => &mut n.feedforward_direct,
            "normal.lag_compensation" => &mut n.lag_compensation,
            "normal.anchor_at_contact" => &mut n.anchor_at_contact,
            "normal.anchor_continuous" => &mut n.anchor_continuous,
            "normal.force_rate" => &mut n.force_rate,
            "normal.gradient_normalisation" => &mut n.gradient_normalisation,
            "normal.gradient_error_limit" => &mut n.gradient_error_limit,
            "normal.leakage" => &mut n.leakage,
            "normal.adaptation_dead_zone" => &mut n.adaptation_dead_zone,
            _ => return None,
        })
    }

    /// Whether switch `name` of controller `kind` is on.
    pub fn switch(&self, kind: ControllerKind, name: &str) -> Result<bool, ParamError> {
        if !switches(kind).iter().any(|s| s.name == name) {
            return Err(Self::unknown_switch(kind, name));
        }
        match name {
            "tangential.update" => Ok(self.tangential.update == FeedUpdate::Incremental),
            "coupling.law" => Ok(self.coupling.law == ReferenceLaw::Power),
            _ => {
                let mut p = self.clone();
                p.switch_field(name)
                    .map(|b| *b)
                    .ok_or_else(|| Self::unknown_switch(kind, name))
            }
        }
    }

    /// Turn switch `name` of controller `kind` on or off. The result is still a valid
    /// parameter set (a switch changes no numeric value).
    pub fn set_switch(
        &mut self,
        kind: ControllerKind,
        name: &str,
        on: bool,
    ) -> Result<(), ParamError> {
        if !switches(kind).iter().any(|s| s.name == name) {
            return Err(Self::unknown_switch(kind, name));
        }
        match name {
            "tangential.update" => {
                self.tangential.update = if on {
                    FeedUpdate::Incremental
                } else {
                    FeedUpdate::Proportional
                };
            }
            "coupling.law" => {
                self.coupling.law = if on {
                    ReferenceLaw::Power
                } else {
                    ReferenceLaw::Scheduled
                };
            }
            _ => match self.switch_field(name) {
                Some(b) => *b = on,
                None => return Err(Self::unknown_switch(kind, name)),
            },
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every listed switch can be read and set on every controller that lists it, and setting it
    /// changes exactly that value; an unknown name is an error naming it and the controller.
    #[test]
    fn every_switch_reads_and_sets_and_unknown_names_are_errors() {
        for kind in ControllerKind::ALL {
            for s in switches(kind) {
                let mut p = ControlParams::default();
                let was = p.switch(kind, s.name).unwrap();
                p.set_switch(kind, s.name, !was).unwrap();
                assert_eq!(p.switch(kind, s.name).unwrap(), !was, "{kind} {}", s.name);
                assert_ne!(p, ControlParams::default(), "{kind} {}", s.name);
                p.validate("switch test").unwrap();
                p.set_switch(kind, s.name, was).unwrap();
                assert_eq!(p, ControlParams::default(), "{kind} {}", s.name);
            }
        }
        let mut p = ControlParams::default();
        let e = p
            .set_switch(ControllerKind::Fdafc, "normal.no_such", false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("normal.no_such") && e.contains("fdafc"), "{e}");
        // A switch of another controller is not one of this controller's.
        let e = p
            .set_switch(ControllerKind::PiAdmittance, "normal.feedforward", false)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("normal.feedforward") && e.contains("pi-admittance"),
            "{e}"
        );
    }

    /// In the preset every fdafc switch is on except the two documented as off.
    #[test]
    fn preset_switches_are_on_except_the_two_documented_off() {
        let p = ControlParams::preset("paper").unwrap();
        for s in switches(ControllerKind::Fdafc) {
            let on = p.switch(ControllerKind::Fdafc, s.name).unwrap();
            let off_in_preset = matches!(
                s.name,
                "normal.estimator_fall_limit" | "normal.adaptation_dead_zone"
            );
            assert_eq!(on, !off_in_preset, "{}", s.name);
        }
    }
}
