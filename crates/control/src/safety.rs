//! The safety monitor: it sits between the controller and the motion, and it is the last word
//! on the feed speed and the normal offset.
//!
//! * non-finite input (wrench or joint state) → `Hold`: the controller is not called, the feed
//!   ramps to zero at `feed_decel_mm_s2`, x_c stays where it was;
//! * stale sensor (no new sample for `stale_periods` sensor periods) → `StaleRetract`: the feed
//!   ramps to zero and x_c moves out along −n at `retract_speed_mm_s` down to `x_c_min_mm`;
//! * |F| above `max_force_n` → `ForceRetract`: feed zero at once and retract as above;
//! * always: 0 ≤ feed ≤ `max_feed_mm_s` and `x_c_min_mm` ≤ x_c ≤ `x_c_max_mm`.
//!
//! Faults latch until [`SafetyMonitor::reset`]; the most severe one wins.

use crate::controller::{ControllerOutput, SafetyState};
use crate::params::ControlParams;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyCfg {
    pub max_force: f64,
    pub stale_time: f64,
    pub retract_speed: f64,
    pub feed_decel: f64,
    pub x_min: f64,
    pub x_max: f64,
    pub max_feed: f64,
}

impl SafetyCfg {
    pub fn from_params(p: &ControlParams) -> Self {
        let s = &p.safety;
        Self {
            max_force: s.max_force_n,
            stale_time: s.stale_periods as f64 * p.loop_.sensor_period_s,
            retract_speed: s.retract_speed_mm_s / 1000.0,
            feed_decel: s.feed_decel_mm_s2 / 1000.0,
            x_min: s.x_c_min_mm / 1000.0,
            x_max: s.x_c_max_mm / 1000.0,
            max_feed: s.max_feed_mm_s / 1000.0,
        }
    }
}

/// What the monitor checks besides the controller's proposal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyInput {
    /// Wrench and joint state are all finite.
    pub finite: bool,
    /// A new sensor sample arrived this cycle.
    pub new_sample: bool,
    /// |F| of the conditioned wrench, N.
    pub force_norm: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyMonitor {
    pub cfg: SafetyCfg,
    state: SafetyState,
    since_sample: f64,
    last: ControllerOutput,
    started: bool,
}

fn severity(s: SafetyState) -> u8 {
    match s {
        SafetyState::Normal => 0,
        SafetyState::Hold => 1,
        SafetyState::StaleRetract => 2,
        SafetyState::ForceRetract => 3,
    }
}

impl SafetyMonitor {
    pub fn new(cfg: SafetyCfg) -> Self {
        Self {
            cfg,
            state: SafetyState::Normal,
            since_sample: 0.0,
            last: ControllerOutput::default(),
            started: false,
        }
    }
    pub fn state(&self) -> SafetyState {
        self.state
    }
    /// Clear a latched fault (the caller also resets the controller).
    pub fn reset(&mut self) {
        self.state = SafetyState::Normal;
        self.since_sample = 0.0;
    }
    /// Update the fault state from this cycle's checks (before the controller runs); returns
    /// whether the controller may run.
    pub fn check(&mut self, si: &SafetyInput, dt: f64) -> bool {
        if si.new_sample {
            self.since_sample = 0.0;
        } else if self.started {
            self.since_sample += dt;
        }
        self.started = true;
        let mut s = SafetyState::Normal;
        if !si.finite {
            s = SafetyState::Hold;
        }
        if self.since_sample > self.cfg.stale_time + 1e-12 {
            s = SafetyState::StaleRetract;
        }
        if si.finite && si.force_norm > self.cfg.max_force {
            s = SafetyState::ForceRetract;
        }
        if severity(s) > severity(self.state) {
            self.state = s;
        }
        self.state == SafetyState::Normal
    }
    /// The output to apply: the controller's proposal (limited) in `Normal`, the safe reaction
    /// otherwise. `proposed` is ignored unless the state is `Normal`.
    pub fn supervise(&mut self, proposed: Option<&ControllerOutput>, dt: f64) -> ControllerOutput {
        let c = self.cfg;
        let mut out = match (self.state, proposed) {
            (SafetyState::Normal, Some(p)) if output_finite(p) => *p,
            (SafetyState::Normal, _) => {
                // A non-finite controller output is a fault too.
                self.state = SafetyState::Hold;
                self.hold(dt)
            }
            (SafetyState::Hold, _) => self.hold(dt),
            (SafetyState::StaleRetract, _) => {
                let mut o = self.hold(dt);
                self.retract(&mut o, dt);
                o
            }
            (SafetyState::ForceRetract, _) => {
                let mut o = self.hold(dt);
                o.feed_speed = 0.0;
                self.retract(&mut o, dt);
                o
            }
        };
        if out.feed_speed > c.max_feed || out.feed_speed < 0.0 {
            out.feed_speed = out.feed_speed.clamp(0.0, c.max_feed);
            out.diag.feed_saturated = true;
        }
        if out.x_c > c.x_max || out.x_c < c.x_min {
            out.x_c = out.x_c.clamp(c.x_min, c.x_max);
            out.x_c_rate = 0.0;
            out.x_c_acc = 0.0;
            out.diag.x_c_saturated = true;
        }
        out.diag.safety = self.state;
        self.last = out;
        out
    }
    fn hold(&self, dt: f64) -> ControllerOutput {
        let mut o = self.last;
        o.feed_speed = (o.feed_speed - self.cfg.feed_decel * dt).max(0.0);
        o.x_c_rate = 0.0;
        o.x_c_acc = 0.0;
        o
    }
    fn retract(&self, o: &mut ControllerOutput, dt: f64) {
        let x = (o.x_c - self.cfg.retract_speed * dt).max(self.cfg.x_min);
        o.x_c_rate = (x - o.x_c) / dt;
        o.x_c = x;
    }
}

fn output_finite(o: &ControllerOutput) -> bool {
    o.feed_speed.is_finite() && o.x_c.is_finite() && o.x_c_rate.is_finite() && o.x_c_acc.is_finite()
}
