//! The safety monitor: it sits between the controller and the motion, and it is the last word
//! on the feed speed and the normal offset.
//!
//! * non-finite input (wrench or joint state) → `Hold`: the controller is not called, the feed
//!   ramps to zero at `feed_decel_mm_s2`, x_c stays where it was;
//! * stale sensor (no new sample for `stale_periods` sensor periods after the first one, or
//!   no first sample within `first_sample_timeout_s`) → `StaleRetract`: the feed ramps to zero
//!   and x_c moves out along −n at `retract_speed_mm_s` down to `x_c_min_mm`. The wait for the
//!   first sample is the sensor chain's latency (transport delay, filter start), not a gap in
//!   the stream, so it has its own limit; the cycle stands still meanwhile (it is taring);
//! * |F| above `max_force_n` → `ForceRetract`: feed zero at once and retract as above;
//! * a sustained force oscillation (a limit cycle of the force loop: too much delay, too
//!   narrow a filter, too high a gain) → `OscillationRetract`: feed ramps to zero and retract
//!   as for a stale sensor. [`OscillationDetector`] says what counts as one;
//! * always: 0 ≤ feed ≤ `max_feed_mm_s` and `x_c_min_mm` ≤ x_c ≤ `x_c_max_mm`.
//!
//! Faults latch until [`SafetyMonitor::reset`]; the most severe one wins.

use crate::params::ControlParams;
use railmill_core::cycle::{ControllerOutput, SafetyState};

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SafetyCfg {
    pub max_force: f64,
    pub stale_time: f64,
    /// The longest wait for the first sensor sample, s.
    pub first_sample_timeout: f64,
    pub retract_speed: f64,
    pub feed_decel: f64,
    pub x_min: f64,
    pub x_max: f64,
    pub max_feed: f64,
    /// The oscillation detector's settings.
    pub oscillation: OscillationCfg,
}

impl SafetyCfg {
    pub fn from_params(p: &ControlParams) -> Self {
        let s = &p.safety;
        Self {
            max_force: s.max_force_n,
            stale_time: s.stale_periods as f64 * p.loop_.sensor_period_s,
            first_sample_timeout: s.first_sample_timeout_s,
            retract_speed: s.retract_speed_mm_s / 1000.0,
            feed_decel: s.feed_decel_mm_s2 / 1000.0,
            x_min: s.x_c_min_mm / 1000.0,
            x_max: s.x_c_max_mm / 1000.0,
            max_feed: s.max_feed_mm_s / 1000.0,
            oscillation: OscillationCfg {
                rms_limit: s.oscillation_rms_n,
                window: s.oscillation_window_s,
                min_hz: s.oscillation_min_hz,
                sample_period: p.loop_.sensor_period_s,
            },
        }
    }
}

/// Settings of [`OscillationDetector`] (`safety.oscillation_*`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct OscillationCfg {
    /// RMS of the high-passed force above which an oscillation trips, N (0 = detector off).
    pub rms_limit: f64,
    /// Averaging window of the RMS and of the reversal count, s.
    pub window: f64,
    /// Lowest oscillation frequency detected, Hz: the high-pass corner is half of it and a
    /// trip needs at least 2·`min_hz`·`window` force reversals within the window.
    pub min_hz: f64,
    /// Sensor sample period, s (the detector runs once per new sample).
    pub sample_period: f64,
}

/// Detects a sustained force oscillation (a limit cycle) on the sensor samples of |F|.
///
/// Model: the force is high-passed by subtracting a first-order running mean (corner at
/// `min_hz / 2`, so the slow force changes of a normal pass, the burr field below 1 Hz,
/// are not counted), the mean square of the rest is averaged with time constant `window`,
/// and the reversals of its sign are counted with a hysteresis of ±`rms_limit` in a leaky
/// count of the same time constant (a sustained oscillation at f Hz holds ≈ 2·f·window
/// reversals). It trips when both the RMS exceeds `rms_limit` and the count reaches
/// 2·`min_hz`·`window`: a single step (contact onset, a hard spot) gives a large transient
/// RMS but at most one reversal, noise below the limit never crosses the hysteresis, and a
/// limit cycle of amplitude above √2·`rms_limit` at `min_hz` or faster trips within about
/// one window. Allocation-free, `Copy`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct OscillationDetector {
    cfg: OscillationCfg,
    a_mean: f64,
    a_win: f64,
    min_reversals: f64,
    mean: f64,
    power: f64,
    reversals: f64,
    /// Sign of the last hysteresis crossing (0 before the first).
    side: i8,
    started: bool,
}

impl OscillationDetector {
    pub fn new(cfg: OscillationCfg) -> Self {
        let ts = cfg.sample_period;
        let tau_mean = 1.0 / (std::f64::consts::TAU * 0.5 * cfg.min_hz);
        Self {
            cfg,
            a_mean: ts / (tau_mean + ts),
            a_win: ts / (cfg.window + ts),
            min_reversals: 2.0 * cfg.min_hz * cfg.window,
            mean: 0.0,
            power: 0.0,
            reversals: 0.0,
            side: 0,
            started: false,
        }
    }
    /// Back to the initial state.
    pub fn reset(&mut self) {
        *self = Self::new(self.cfg);
    }
    /// Add one sensor sample of |F| (N); true when an oscillation is detected.
    pub fn push(&mut self, force: f64) -> bool {
        if self.cfg.rms_limit <= 0.0 || !force.is_finite() {
            return false;
        }
        if !self.started {
            self.started = true;
            self.mean = force;
        }
        self.mean += self.a_mean * (force - self.mean);
        let d = force - self.mean;
        self.power += self.a_win * (d * d - self.power);
        self.reversals *= 1.0 - self.a_win;
        let h = self.cfg.rms_limit;
        let side = if d > h {
            1
        } else if d < -h {
            -1
        } else {
            0
        };
        if side != 0 && side != self.side {
            if self.side != 0 {
                self.reversals += 1.0;
            }
            self.side = side;
        }
        self.power > h * h && self.reversals >= self.min_reversals
    }
}

/// What the monitor checks besides the controller's proposal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SafetyInput {
    /// Wrench and joint state are all finite.
    pub finite: bool,
    /// A new sensor sample arrived this cycle.
    pub new_sample: bool,
    /// |F| of the conditioned wrench, N.
    pub force_norm: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SafetyMonitor {
    pub cfg: SafetyCfg,
    state: SafetyState,
    since_sample: f64,
    last: ControllerOutput,
    /// A sensor sample has arrived since the start or the last reset.
    sampled: bool,
    oscillation: OscillationDetector,
}

fn severity(s: SafetyState) -> u8 {
    match s {
        SafetyState::Normal => 0,
        SafetyState::Hold => 1,
        SafetyState::StaleRetract => 2,
        SafetyState::OscillationRetract => 3,
        SafetyState::ForceRetract => 4,
    }
}

impl SafetyMonitor {
    pub fn new(cfg: SafetyCfg) -> Self {
        Self {
            cfg,
            state: SafetyState::Normal,
            since_sample: 0.0,
            last: ControllerOutput::default(),
            sampled: false,
            oscillation: OscillationDetector::new(cfg.oscillation),
        }
    }
    pub fn state(&self) -> SafetyState {
        self.state
    }
    /// Clear a latched fault (the caller also resets the controller).
    pub fn reset(&mut self) {
        self.state = SafetyState::Normal;
        self.since_sample = 0.0;
        self.sampled = false;
        self.oscillation.reset();
    }
    /// Update the fault state from this cycle's checks (before the controller runs); returns
    /// whether the controller may run.
    pub fn check(&mut self, si: &SafetyInput, dt: f64) -> bool {
        if si.new_sample {
            self.since_sample = 0.0;
            self.sampled = true;
        } else {
            self.since_sample += dt;
        }
        let mut s = SafetyState::Normal;
        if !si.finite {
            s = SafetyState::Hold;
        }
        let limit = if self.sampled {
            self.cfg.stale_time
        } else {
            self.cfg.first_sample_timeout
        };
        if self.since_sample > limit + 1e-12 {
            s = SafetyState::StaleRetract;
        }
        if si.finite && si.new_sample && self.oscillation.push(si.force_norm) {
            s = SafetyState::OscillationRetract;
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
            (SafetyState::StaleRetract | SafetyState::OscillationRetract, _) => {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn detector() -> OscillationDetector {
        let p = ControlParams::default();
        OscillationDetector::new(
            SafetyCfg::from_params(&ControlParams {
                loop_: crate::params::LoopParams {
                    sensor_period_s: 0.01,
                    ..p.loop_.clone()
                },
                ..p
            })
            .oscillation,
        )
    }

    /// A deterministic pseudo-noise in [-1, 1] (no rand dependency in this crate).
    fn noise(k: usize) -> f64 {
        let x = (k as f64 * 12.9898).sin() * 43_758.545_3;
        2.0 * (x - x.floor()) - 1.0
    }

    /// First sample index at which `force(k)` (100 Hz samples, 20 s) trips the detector.
    fn trips_at(force: impl Fn(f64, usize) -> f64) -> Option<usize> {
        let mut d = detector();
        (0..2000).find(|&k| d.push(force(k as f64 * 0.01, k)))
    }

    #[test]
    fn a_sustained_limit_cycle_trips_within_about_a_window() {
        // the limit cycle of a delayed force loop: 60 N mean, ±30 N at 5 Hz, from t = 5 s
        let at = trips_at(|t, k| {
            60.0 + 2.0 * noise(k)
                + if t >= 5.0 {
                    30.0 * (std::f64::consts::TAU * 5.0 * t).sin()
                } else {
                    0.0
                }
        })
        .expect("a ±30 N 5 Hz limit cycle trips");
        let t = at as f64 * 0.01;
        let window = detector().cfg.window;
        assert!((5.0..5.0 + window).contains(&t), "tripped at {t} s");
        // a slower one (3.5 Hz, ±25 N) trips too
        assert!(trips_at(|t, _| 60.0 + 25.0 * (std::f64::consts::TAU * 3.5 * t).sin()).is_some());
        // the slow bounce of a loop that loses contact each cycle (fdafc-paper's tuned preset
        // on the twin: |F| between 0 and 232 N about 1.3 times a second) trips within a window
        let bounce = |t: f64, _| (116.0 - 116.0 * (std::f64::consts::TAU * 1.3 * t).cos()).max(0.0);
        let at = trips_at(bounce).expect("a 1.3 Hz bounce trips") as f64 * 0.01;
        assert!(at < 2.0 * window, "tripped at {at} s");
        // one bump up and down (a single cycle of ±40 N) is not sustained: no trip
        let bump = |t: f64| match t {
            t if (5.0..5.2).contains(&t) => 40.0,
            t if (5.2..5.4).contains(&t) => -40.0,
            _ => 0.0,
        };
        assert_eq!(trips_at(|t, _| 60.0 + bump(t)), None);
    }

    #[test]
    fn a_normal_pass_does_not_trip() {
        // contact onset 0 → 60 N, a hard spot (a +40 N step for 0.5 s), the burr field's
        // slow variation (±20 N at 0.3 Hz, ±8 N at 0.8 Hz) and sensor noise of 3 N
        let pass = |t: f64, k: usize| {
            if t < 1.0 {
                return 0.0;
            }
            let w = std::f64::consts::TAU;
            60.0 + 20.0 * (w * 0.3 * t).sin()
                + 8.0 * (w * 0.8 * t).sin()
                + if (8.0..8.5).contains(&t) { 40.0 } else { 0.0 }
                + 3.0 * noise(k)
        };
        assert_eq!(trips_at(pass), None);
        // and a small oscillation (±8 N at 5 Hz, RMS 5.7 N, below the 15 N limit) is
        // degradation, not a runaway: no trip
        assert_eq!(
            trips_at(|t, k| pass(t, k) + 8.0 * (std::f64::consts::TAU * 5.0 * t).sin()),
            None
        );
        // off: nothing trips
        let mut d = OscillationDetector::new(OscillationCfg {
            rms_limit: 0.0,
            ..detector().cfg
        });
        assert!((0..2000).all(|k| !d.push(100.0 * (k as f64 * 0.3).sin())));
    }

    #[test]
    fn the_monitor_retracts_on_an_oscillation_and_latches() {
        let mut m = monitor();
        let dt = 1e-3;
        let mut tripped = None;
        for k in 0..10_000 {
            let t = k as f64 * dt;
            // a new sample every 10 cycles (the default sensor period)
            let si = SafetyInput {
                finite: true,
                new_sample: k % 10 == 0,
                force_norm: 60.0 + 40.0 * (std::f64::consts::TAU * 4.0 * t).sin(),
            };
            m.check(&si, dt);
            let o = m.supervise(
                Some(&ControllerOutput {
                    feed_speed: 0.005,
                    x_c: 0.001,
                    ..Default::default()
                }),
                dt,
            );
            if o.diag.safety != SafetyState::Normal && tripped.is_none() {
                tripped = Some((k, o));
            }
        }
        let (k, o) = tripped.expect("the oscillation trips the monitor");
        assert_eq!(o.diag.safety, SafetyState::OscillationRetract);
        assert!(k < 2500, "tripped after {k} cycles");
        // latched, and retracting: x_c went down from 1 mm
        assert_eq!(m.state(), SafetyState::OscillationRetract);
        assert!(m.last.x_c < 0.001 - 1e-4);
        assert!(m.last.feed_speed < 0.005);
    }

    fn monitor() -> SafetyMonitor {
        SafetyMonitor::new(SafetyCfg::from_params(&ControlParams::default()))
    }

    const OK: SafetyInput = SafetyInput {
        finite: true,
        new_sample: true,
        force_norm: 10.0,
    };

    #[test]
    fn max_offset_and_max_feed_never_exceeded() {
        let mut s = monitor();
        let c = s.cfg;
        for (feed, x) in [
            (1.0, 1.0),
            (-1.0, -1.0),
            (0.004, 0.001),
            (f64::MAX, f64::MAX),
        ] {
            assert!(s.check(&OK, 1e-3));
            let p = ControllerOutput {
                feed_speed: feed,
                x_c: x,
                ..Default::default()
            };
            let o = s.supervise(Some(&p), 1e-3);
            assert!(
                o.feed_speed >= 0.0 && o.feed_speed <= c.max_feed,
                "feed {}",
                o.feed_speed
            );
            assert!(o.x_c >= c.x_min && o.x_c <= c.x_max, "x_c {}", o.x_c);
            assert_eq!(o.diag.x_c_saturated, x != 0.001);
        }
    }

    #[test]
    fn nan_holds_and_latches() {
        let mut s = monitor();
        s.check(&OK, 1e-3);
        s.supervise(
            Some(&ControllerOutput {
                feed_speed: 0.005,
                x_c: 0.001,
                ..Default::default()
            }),
            1e-3,
        );
        assert!(!s.check(
            &SafetyInput {
                finite: false,
                ..OK
            },
            1e-3
        ));
        let o = s.supervise(None, 1e-3);
        assert_eq!(o.diag.safety, SafetyState::Hold);
        assert_eq!(o.x_c, 0.001);
        assert!(
            o.feed_speed < 0.005 && o.feed_speed > 0.0,
            "feed ramps: {}",
            o.feed_speed
        );
        // Latched even when the input is fine again, until reset.
        assert!(!s.check(&OK, 1e-3));
        s.reset();
        assert!(s.check(&OK, 1e-3));
        // A non-finite controller output is caught too.
        let o = s.supervise(
            Some(&ControllerOutput {
                x_c: f64::NAN,
                ..Default::default()
            }),
            1e-3,
        );
        assert_eq!(o.diag.safety, SafetyState::Hold);
        assert!(o.x_c.is_finite());
    }

    #[test]
    fn stale_and_force_limit() {
        let mut s = monitor();
        let stale = s.cfg.stale_time;
        s.check(&OK, 1e-3);
        s.supervise(
            Some(&ControllerOutput {
                feed_speed: 0.005,
                x_c: 0.002,
                ..Default::default()
            }),
            1e-3,
        );
        let mut k = 0;
        while s.check(
            &SafetyInput {
                new_sample: false,
                ..OK
            },
            1e-3,
        ) {
            k += 1;
            s.supervise(
                Some(&ControllerOutput {
                    feed_speed: 0.005,
                    x_c: 0.002,
                    ..Default::default()
                }),
                1e-3,
            );
        }
        assert_eq!(k, (stale / 1e-3).round() as usize);
        let o = s.supervise(None, 1e-3);
        assert_eq!(o.diag.safety, SafetyState::StaleRetract);
        assert!(o.x_c < 0.002 && o.feed_speed > 0.0 && o.feed_speed < 0.005);
        // Force limit wins over stale and stops the feed at once.
        let mut s = monitor();
        s.check(&OK, 1e-3);
        s.supervise(
            Some(&ControllerOutput {
                feed_speed: 0.005,
                x_c: 0.002,
                ..Default::default()
            }),
            1e-3,
        );
        assert!(!s.check(
            &SafetyInput {
                force_norm: 1e4,
                ..OK
            },
            1e-3
        ));
        let o = s.supervise(None, 1e-3);
        assert_eq!(
            (o.diag.safety, o.feed_speed),
            (SafetyState::ForceRetract, 0.0)
        );
        assert!(o.x_c < 0.002);
    }

    /// The wait for the first sample is the sensor chain's latency, not a stale stream: a first
    /// sample later than `stale_periods` sensor periods but within `first_sample_timeout_s` does
    /// not trip, one that never comes trips at that timeout, and after the first sample the
    /// stale limit is the stream's again.
    #[test]
    fn the_first_sample_has_its_own_timeout() {
        let none = SafetyInput {
            new_sample: false,
            ..OK
        };
        let dt = 1e-3;
        let mut s = monitor();
        let (stale, first) = (s.cfg.stale_time, s.cfg.first_sample_timeout);
        assert!(first > 4.0 * stale, "{first} vs {stale}");
        // 4 stale times without a sample, then the first one: no fault
        let wait = (4.0 * stale / dt).round() as usize;
        assert!((0..wait).all(|_| s.check(&none, dt)));
        assert!(s.check(&OK, dt));
        // then a gap of the stream's stale time trips
        let k = (0..100_000).take_while(|_| s.check(&none, dt)).count();
        assert_eq!(k, (stale / dt).round() as usize);
        assert_eq!(s.state(), SafetyState::StaleRetract);
        // a sensor that never delivers trips at the first-sample timeout
        let mut s = monitor();
        let k = (0..100_000).take_while(|_| s.check(&none, dt)).count();
        assert_eq!(k, (first / dt).round() as usize);
        assert_eq!(s.state(), SafetyState::StaleRetract);
    }
}
