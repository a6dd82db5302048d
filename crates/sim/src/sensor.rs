//! The plant's force/torque sensor port: railmill-process's six-axis sensor model
//! ([`railmill_process::ForceSensor`]: anti-alias filter, sampling on its own grid, noise, bias,
//! drift, quantisation, delay, the tool's weight in the sensor frame) behind the control
//! crate's [`ForceTorqueSource`]. One sensor model for the open-loop check and the simulated
//! cell; the scenario configures it.

use railmill_control::hw::{ForceTorqueSource, WrenchSample};
use railmill_process::config::SensorConfig;
use railmill_process::{ForceSensor, SensorInput};

/// The sensor's side of the plant: implements [`ForceTorqueSource`].
#[derive(Debug, Clone)]
pub struct SimSensor {
    inner: ForceSensor,
    pending: Option<WrenchSample>,
    last: Option<WrenchSample>,
}

/// The error type of the simulated sensor (it never fails).
impl SimSensor {
    /// A sensor sampling at `rate_hz` behind a 2nd-order Butterworth anti-alias filter at
    /// `bandwidth_hz`, white noise of SD `noise_sd` N per force axis, and none of the process
    /// model's other imperfections (bias, drift, quantisation, delay).
    pub fn new(rate_hz: f64, bandwidth_hz: f64, noise_sd: f64, seed: u64) -> Self {
        Self::with_delay(rate_hz, bandwidth_hz, noise_sd, 0.0, seed)
    }

    /// As [`SimSensor::new`], each sample delivered `delay_s` after it was taken (a transport
    /// delay: fieldbus, PC).
    pub fn with_delay(
        rate_hz: f64,
        bandwidth_hz: f64,
        noise_sd: f64,
        delay_s: f64,
        seed: u64,
    ) -> Self {
        let cfg = SensorConfig {
            rate_hz,
            noise_force_n: noise_sd,
            noise_torque_nm: 0.0,
            bias_force_n: 0.0,
            bias_torque_nm: 0.0,
            drift_force_n_sqrt_s: 0.0,
            resolution_force_n: 0.0,
            resolution_torque_nm: 0.0,
            delay_s,
            jitter_s: 0.0,
            cutoff_hz: bandwidth_hz,
        };
        Self::with_config(&cfg, seed)
    }

    /// A sensor with every parameter of railmill-process's model.
    pub fn with_config(cfg: &SensorConfig, seed: u64) -> Self {
        Self {
            inner: ForceSensor::new(cfg, seed),
            pending: None,
            last: None,
        }
    }

    /// Advance the sensor by `h` with the wrench the tool exerts on it (`input`); returns the
    /// sample delivered in this step, if one was (sensor frame, weight included).
    /// Allocation-free.
    #[inline]
    pub fn step(&mut self, input: &SensorInput, h: f64) -> Option<WrenchSample> {
        let s = self.inner.step(input, h)?;
        let w = WrenchSample {
            force: s.force,
            torque: s.torque,
            seq: s.seq,
            t: s.t,
        };
        self.pending = Some(w);
        self.last = Some(w);
        Some(w)
    }

    /// The newest sample delivered (polled or not).
    pub fn last(&self) -> Option<&WrenchSample> {
        self.last.as_ref()
    }

    /// The underlying process sensor model.
    pub fn model(&self) -> &ForceSensor {
        &self.inner
    }
}

impl ForceTorqueSource for SimSensor {
    type Error = std::convert::Infallible;
    fn poll(&mut self) -> Result<Option<WrenchSample>, Self::Error> {
        Ok(self.pending.take())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Vector3};

    fn input(f: Vector3<f64>) -> SensorInput {
        SensorInput {
            force_world: f,
            torque_world: Vector3::zeros(),
            tool_point: Vector3::zeros(),
            sensor_pose: Isometry3::identity(),
            tool_mass: 0.0,
            tool_com: Vector3::zeros(),
            gravity: Vector3::zeros(),
        }
    }

    #[test]
    fn samples_on_its_own_grid_and_is_polled_once() {
        // 100 Hz sensor stepped at 0.2 ms for 1 s: the first sample at the first step, then one
        // every 10 ms (every 50 steps) on a fixed grid, each polled once
        let mut s = SimSensor::new(100.0, 500.0, 0.0, 1);
        let f = Vector3::new(0.0, -50.0, 0.0);
        let mut taken = 0;
        for k in 0..5000 {
            let got = s.step(&input(f), 2e-4).is_some();
            let polled = s.poll().unwrap();
            assert_eq!(got, polled.is_some(), "k={k}");
            assert_eq!(got, k == 0 || (k + 1) % 50 == 0, "k={k}");
            taken += got as u32;
        }
        assert_eq!(taken, 101);
        assert!((s.last().unwrap().force - f).norm() < 1e-9);
    }

    #[test]
    fn same_seed_same_noise() {
        let run = |seed| {
            let mut s = SimSensor::new(1000.0, 100.0, 1.0, seed);
            (0..50)
                .filter_map(|_| s.step(&input(Vector3::zeros()), 2e-4))
                .map(|w| w.force.x)
                .collect::<Vec<_>>()
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }
}
