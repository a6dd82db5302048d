//! Signal conditioning between the sensor and the controller: bias/tare → tool-weight removal
//! (tool mass and centre of mass, orientation from forward kinematics) → second-order
//! Butterworth low-pass → rotation into the contact frame (t, n, b) → deadband → contact
//! detection with hysteresis and debounce.

use nalgebra::{Rotation3, Vector3, Vector6};

use crate::params::ConditioningParams;
use railmill_core::cycle::ContactWrench;

/// Second-order Butterworth low-pass on six channels (bilinear transform with pre-warping,
/// direct form II transposed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Butterworth6 {
    cutoff_hz: f64,
    dt: f64,
    b: [f64; 3],
    a: [f64; 2],
    z1: Vector6<f64>,
    z2: Vector6<f64>,
    primed: bool,
}

/// Coefficients (b, a) of a second-order Butterworth low-pass at `cutoff_hz` sampled every `dt`
/// s: bilinear transform with pre-warping, for direct form II transposed (a₀ = 1 left out); a
/// cutoff ≤ 0 is the identity.
pub(crate) fn butterworth2(cutoff_hz: f64, dt: f64) -> ([f64; 3], [f64; 2]) {
    if cutoff_hz <= 0.0 {
        return ([1.0, 0.0, 0.0], [0.0, 0.0]);
    }
    let k = (std::f64::consts::PI * cutoff_hz * dt).tan();
    let s2 = std::f64::consts::SQRT_2;
    let norm = 1.0 / (1.0 + s2 * k + k * k);
    let b0 = k * k * norm;
    (
        [b0, 2.0 * b0, b0],
        [2.0 * (k * k - 1.0) * norm, (1.0 - s2 * k + k * k) * norm],
    )
}

impl Butterworth6 {
    pub fn new(cutoff_hz: f64, dt: f64) -> Self {
        let mut f = Self {
            cutoff_hz,
            dt: 0.0,
            b: [1.0, 0.0, 0.0],
            a: [0.0, 0.0],
            z1: Vector6::zeros(),
            z2: Vector6::zeros(),
            primed: false,
        };
        f.design(dt);
        f
    }
    /// Coefficients for the sampling period `dt` (no-op when unchanged).
    pub fn design(&mut self, dt: f64) {
        if dt == self.dt {
            return;
        }
        self.dt = dt;
        (self.b, self.a) = butterworth2(self.cutoff_hz, dt);
    }
    pub fn reset(&mut self) {
        self.primed = false;
    }
    /// Filter one sample; the first sample initialises the state to its steady state.
    pub fn step(&mut self, x: &Vector6<f64>, dt: f64) -> Vector6<f64> {
        self.design(dt);
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        if !self.primed {
            // Steady state for a constant input x: y = x.
            self.z2 = x * b2 - x * a2;
            self.z1 = x * b1 - x * a1 + self.z2;
            self.primed = true;
        }
        let y = x * b0 + self.z1;
        self.z1 = x * b1 - y * a1 + self.z2;
        self.z2 = x * b2 - y * a2;
        y
    }
}

/// Continuous deadband: 0 inside ±d, shifted by d outside (no jump at the edge).
pub(crate) fn deadband(x: f64, d: f64) -> f64 {
    if x > d {
        x - d
    } else if x < -d {
        x + d
    } else {
        0.0
    }
}

/// Inverse of [`deadband`] outside the band: the input `x` that gave the output `y ≠ 0`
/// (y + d·sign y); inside the band (y = 0) the input is unknown within ±d and 0 is returned.
pub(crate) fn deadband_inverse(y: f64, d: f64) -> f64 {
    if y > 0.0 {
        y + d
    } else if y < 0.0 {
        y - d
    } else {
        0.0
    }
}

/// Contact detection on the normal force with hysteresis (on > off) and debounce.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ContactDetector {
    pub on: f64,
    pub off: f64,
    pub debounce: u32,
    state: bool,
    count: u32,
}

impl ContactDetector {
    pub fn new(on: f64, off: f64, debounce: u32) -> Self {
        Self {
            on,
            off,
            debounce,
            state: false,
            count: 0,
        }
    }
    pub fn update(&mut self, f_n: f64) -> bool {
        let wants_change = if self.state {
            f_n < self.off
        } else {
            f_n > self.on
        };
        if wants_change {
            self.count += 1;
            if self.count > self.debounce {
                self.state = !self.state;
                self.count = 0;
            }
        } else {
            self.count = 0;
        }
        self.state
    }
}

/// The tool as the gravity compensation needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ToolLoad {
    /// Mass below the sensor's measuring side, kg.
    pub mass: f64,
    /// Its centre of mass in the sensor frame, m.
    pub com_sensor: Vector3<f64>,
    /// Gravity in the world frame, m/s² (e.g. [0, 0, −9.81]).
    pub gravity: Vector3<f64>,
}

/// The contact frame: t, n, b in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ContactFrame {
    pub t: Vector3<f64>,
    pub n: Vector3<f64>,
    pub b: Vector3<f64>,
}

/// Conditioned output of one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Conditioned {
    /// Wrench in (t, n, b), after the deadband.
    pub wrench: ContactWrench,
    /// Force in the world frame after tare, gravity removal and low-pass, N.
    pub force_world: Vector3<f64>,
    pub in_contact: bool,
    /// |F| after tare and gravity removal but before the low-pass (for the hard force limit,
    /// which must not wait for the filter), N.
    pub force_raw_norm: f64,
    /// Still collecting the tare samples (output is zero, contact false).
    pub taring: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Conditioner {
    pub load: ToolLoad,
    pub gravity_compensation: bool,
    pub deadband: f64,
    pub filter: Butterworth6,
    pub contact: ContactDetector,
    bias: Vector6<f64>,
    tare_sum: Vector6<f64>,
    tare_count: u32,
    tare_target: u32,
}

impl Conditioner {
    pub fn new(p: &ConditioningParams, load: ToolLoad, dt: f64) -> Self {
        Self {
            load,
            gravity_compensation: p.gravity_compensation,
            deadband: p.deadband_n,
            filter: Butterworth6::new(p.lowpass_hz, dt),
            contact: ContactDetector::new(p.contact_on_n, p.contact_off_n, p.debounce_cycles),
            bias: Vector6::zeros(),
            tare_sum: Vector6::zeros(),
            tare_count: 0,
            tare_target: p.tare_samples,
        }
    }
    /// Start a new tare over `samples` samples (0: clear the bias).
    pub fn tare(&mut self, samples: u32) {
        self.tare_target = samples;
        self.tare_count = 0;
        self.tare_sum = Vector6::zeros();
        if samples == 0 {
            self.bias = Vector6::zeros();
        }
    }
    /// The tool weight as the sensor sees it at orientation `r_ws` (sensor → world):
    /// [force; torque about the sensor origin], sensor frame.
    pub fn tool_weight(&self, r_ws: &Rotation3<f64>) -> Vector6<f64> {
        if !self.gravity_compensation {
            return Vector6::zeros();
        }
        let g_s = r_ws.inverse_transform_vector(&(self.load.gravity * self.load.mass));
        let t = self.load.com_sensor.cross(&g_s);
        Vector6::new(g_s.x, g_s.y, g_s.z, t.x, t.y, t.z)
    }
    /// One cycle: `raw` = [force; torque] in the sensor frame (held sample), `r_ws` the sensor
    /// orientation in the world (from FK), `frame` the contact frame, `new_sample` whether `raw`
    /// is a sample that arrived this cycle.
    pub fn process(
        &mut self,
        raw: &Vector6<f64>,
        r_ws: &Rotation3<f64>,
        frame: &ContactFrame,
        new_sample: bool,
        dt: f64,
    ) -> Conditioned {
        let compensated = raw - self.tool_weight(r_ws);
        if self.tare_count < self.tare_target {
            // The bias is the mean over distinct sensor samples (held copies do not count).
            if new_sample {
                self.tare_sum += compensated;
                self.tare_count += 1;
            }
            if self.tare_count == self.tare_target {
                self.bias = self.tare_sum / self.tare_target as f64;
                self.filter.reset();
            }
            return Conditioned {
                taring: true,
                ..Conditioned::default()
            };
        }
        let unfiltered = compensated - self.bias;
        let force_raw_norm = Vector3::new(unfiltered[0], unfiltered[1], unfiltered[2]).norm();
        let y = self.filter.step(&unfiltered, dt);
        let f_w = r_ws * Vector3::new(y[0], y[1], y[2]);
        let t_w = r_ws * Vector3::new(y[3], y[4], y[5]);
        let d = self.deadband;
        let force = Vector3::new(
            deadband(frame.t.dot(&f_w), d),
            deadband(frame.n.dot(&f_w), d),
            deadband(frame.b.dot(&f_w), d),
        );
        let torque = Vector3::new(frame.t.dot(&t_w), frame.n.dot(&t_w), frame.b.dot(&t_w));
        let wrench = ContactWrench { force, torque };
        let in_contact = self.contact.update(wrench.normal());
        Conditioned {
            wrench,
            force_world: f_w,
            in_contact,
            force_raw_norm,
            taring: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    proptest! {
        /// deadband_inverse undoes deadband outside the band, and returns 0 inside it.
        #[test]
        fn deadband_inverse_undoes_the_shift(x in -100.0f64..100.0, d in 0.0f64..2.0) {
            let y = deadband(x, d);
            let back = deadband_inverse(y, d);
            if x.abs() > d {
                prop_assert!((back - x).abs() < 1e-9 * (1.0 + x.abs()));
            } else {
                prop_assert_eq!(back, 0.0);
            }
        }
    }

    #[test]
    fn butterworth_dc_gain_and_cutoff() {
        let dt = 1e-3;
        let mut f = Butterworth6::new(40.0, dt);
        let x = Vector6::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0);
        let mut y = Vector6::zeros();
        for _ in 0..100 {
            y = f.step(&x, dt);
        }
        assert_relative_eq!(y, x, epsilon = 1e-9);
        // Amplitude at the cut-off ≈ 1/√2.
        let mut f = Butterworth6::new(40.0, dt);
        let mut peak: f64 = 0.0;
        for k in 0..4000 {
            let s = (2.0 * std::f64::consts::PI * 40.0 * k as f64 * dt).sin();
            let y = f.step(&Vector6::new(s, 0.0, 0.0, 0.0, 0.0, 0.0), dt);
            if k > 2000 {
                peak = peak.max(y[0].abs());
            }
        }
        assert!(
            (peak - std::f64::consts::FRAC_1_SQRT_2).abs() < 0.02,
            "gain at cut-off {peak}"
        );
    }

    #[test]
    fn deadband_is_continuous() {
        assert_eq!(deadband(0.1, 0.2), 0.0);
        assert_relative_eq!(deadband(0.5, 0.2), 0.3);
        assert_relative_eq!(deadband(-0.5, 0.2), -0.3);
    }

    #[test]
    fn contact_hysteresis_and_debounce() {
        let mut d = ContactDetector::new(5.0, 2.0, 3);
        for _ in 0..3 {
            assert!(!d.update(6.0), "debounced");
        }
        assert!(d.update(6.0));
        // Between off and on: stays in contact (hysteresis).
        for _ in 0..10 {
            assert!(d.update(3.0));
        }
        // A short dip below off is ignored.
        d.update(1.0);
        d.update(1.0);
        assert!(d.update(3.0));
        for _ in 0..3 {
            d.update(1.0);
        }
        assert!(!d.update(1.0));
    }

    #[test]
    fn gravity_removal_makes_reading_orientation_independent() {
        let p = ConditioningParams {
            lowpass_hz: 0.0,
            deadband_n: 0.0,
            tare_samples: 0,
            ..Default::default()
        };
        let load = ToolLoad {
            mass: 8.0,
            com_sensor: Vector3::new(0.01, 0.0, 0.12),
            gravity: Vector3::new(0.0, 0.0, -9.81),
        };
        let mut c = Conditioner::new(&p, load, 1e-3);
        let frame = ContactFrame {
            t: Vector3::x(),
            n: Vector3::y(),
            b: Vector3::z(),
        };
        let contact_world = Vector3::new(-20.0, -50.0, 3.0);
        for (i, ax) in [
            (0.0, 0.0, 0.0),
            (0.4, 0.0, 0.0),
            (0.0, -0.7, 0.2),
            (1.2, 0.3, -0.5),
        ]
        .into_iter()
        .enumerate()
        {
            let r = Rotation3::from_euler_angles(ax.0, ax.1, ax.2);
            // What the sensor reads: (contact + weight) in the sensor frame; torque of the weight.
            let w = load.gravity * load.mass;
            let f_s = r.inverse() * (contact_world + w);
            let t_s = load.com_sensor.cross(&(r.inverse() * w));
            let raw = Vector6::new(f_s.x, f_s.y, f_s.z, t_s.x, t_s.y, t_s.z);
            let out = c.process(&raw, &r, &frame, true, 1e-3);
            assert_relative_eq!(out.wrench.force, contact_world, epsilon = 1e-9);
            assert!(
                out.wrench.torque.norm() < 1e-9,
                "pose {i}: torque {}",
                out.wrench.torque
            );
        }
    }

    #[test]
    fn tare_removes_bias_and_rotation_into_contact_frame() {
        let p = ConditioningParams {
            lowpass_hz: 0.0,
            deadband_n: 0.0,
            tare_samples: 10,
            gravity_compensation: false,
            ..Default::default()
        };
        let load = ToolLoad {
            mass: 0.0,
            com_sensor: Vector3::zeros(),
            gravity: Vector3::zeros(),
        };
        let mut c = Conditioner::new(&p, load, 1e-3);
        let bias = Vector6::new(3.0, -2.0, 1.0, 0.1, 0.2, 0.3);
        let r = Rotation3::identity();
        // Contact frame rotated 90° about z: t = y_world, n = −x_world.
        let frame = ContactFrame {
            t: Vector3::y(),
            n: -Vector3::x(),
            b: Vector3::z(),
        };
        for _ in 0..10 {
            // Held copies between samples do not count toward the tare.
            assert!(c.process(&(bias * 5.0), &r, &frame, false, 1e-3).taring);
            assert!(c.process(&bias, &r, &frame, true, 1e-3).taring);
        }
        let f = Vector3::new(40.0, -10.0, 0.0); // world: pushes the tool along +x = −n.
        let raw = bias + Vector6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0);
        let out = c.process(&raw, &r, &frame, true, 1e-3);
        assert_relative_eq!(out.wrench.normal(), 40.0, epsilon = 1e-9);
        assert_relative_eq!(out.wrench.tangential(), 10.0, epsilon = 1e-9);
    }
}
