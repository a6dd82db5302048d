//! The simulated six-axis force/torque sensor: the electronics' first-order anti-alias low-pass
//! on the transmitted wrench, sampling at its own rate (held by the controller between samples),
//! white noise per axis from a seeded ChaCha generator (deterministic per scenario seed).

use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use railmill_control::hw::{ForceTorqueSource, WrenchSample};

/// The sensor's side of the plant: implements [`ForceTorqueSource`].
#[derive(Debug, Clone)]
pub struct SimSensor {
    pending: Option<WrenchSample>,
    last: Option<WrenchSample>,
    seq: u64,
    period: f64,
    next_t: f64,
    alpha_per_s: f64,
    filt: Vector3<f64>,
    noise: Normal<f64>,
    noise_sd: f64,
    rng: ChaCha8Rng,
}

/// The error type of the simulated sensor (it never fails).
#[derive(Debug, thiserror::Error)]
#[error("simulated sensor: {0}")]
pub struct SimSensorError(pub String);

impl SimSensor {
    /// A sensor sampling at `rate_hz` with a first-order low-pass at `bandwidth_hz` and white
    /// noise of SD `noise_sd` N per force axis.
    pub fn new(rate_hz: f64, bandwidth_hz: f64, noise_sd: f64, seed: u64) -> Self {
        Self {
            pending: None,
            last: None,
            seq: 0,
            period: 1.0 / rate_hz,
            next_t: 0.0,
            alpha_per_s: std::f64::consts::TAU * bandwidth_hz,
            filt: Vector3::zeros(),
            noise: Normal::new(0.0, noise_sd.max(0.0)).expect("SD is checked ≥ 0"),
            noise_sd,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5e75_0f0c_e5e5),
        }
    }

    /// Start the filter at `f` (the transmitted force at t = 0, world frame).
    pub fn reset_to(&mut self, f: Vector3<f64>) {
        self.filt = f;
    }

    /// Low-pass the transmitted force (world frame, N) over a physics step `h`.
    #[inline]
    pub fn filter(&mut self, f: &Vector3<f64>, h: f64) {
        // exact discretisation of the first-order lag for a held input
        let a = 1.0 - (-self.alpha_per_s * h).exp();
        self.filt += (f - self.filt) * a;
    }

    /// The filtered (noise-free) force, world frame.
    pub fn filtered(&self) -> Vector3<f64> {
        self.filt
    }

    /// True when a sample is due at time `t`.
    #[inline]
    pub fn due(&self, t: f64) -> bool {
        t + 1e-12 >= self.next_t
    }

    /// Take a sample at time `t`: the filtered force plus tool weight, noise, expressed in the
    /// sensor frame (`r_ws` = sensor axes in world), with the torque about the sensor origin
    /// of the force acting at `r_force` and the weight acting at `r_com` (both from the sensor
    /// origin, world axes). Returns the noisy measured milling force in world axes
    /// (weight excluded) for the metrics.
    pub fn sample(
        &mut self,
        t: f64,
        weight: &Vector3<f64>,
        r_ws: &Matrix3<f64>,
        r_force: &Vector3<f64>,
        r_com: &Vector3<f64>,
    ) -> Vector3<f64> {
        let n = if self.noise_sd > 0.0 {
            Vector3::new(
                self.noise.sample(&mut self.rng),
                self.noise.sample(&mut self.rng),
                self.noise.sample(&mut self.rng),
            )
        } else {
            Vector3::zeros()
        };
        let f_meas = self.filt + n;
        let f_world = f_meas + weight;
        let tau_world = r_force.cross(&f_meas) + r_com.cross(weight);
        let s = WrenchSample {
            force: r_ws.transpose() * f_world,
            torque: r_ws.transpose() * tau_world,
            seq: self.seq,
            t,
        };
        self.seq += 1;
        self.pending = Some(s);
        self.last = Some(s);
        // schedule on a fixed grid: no drift, no dependence on the step size
        self.next_t = self.seq as f64 * self.period;
        f_meas
    }

    /// The newest sample taken (polled or not).
    pub fn last(&self) -> Option<&WrenchSample> {
        self.last.as_ref()
    }
}

impl ForceTorqueSource for SimSensor {
    type Error = SimSensorError;
    fn poll(&mut self) -> Result<Option<WrenchSample>, Self::Error> {
        Ok(self.pending.take())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_on_its_own_grid_and_holds_between() {
        let mut s = SimSensor::new(100.0, 1e4, 0.0, 1);
        let f = Vector3::new(0.0, -50.0, 0.0);
        s.reset_to(f);
        let eye = Matrix3::identity();
        let z = Vector3::zeros();
        let mut taken = 0;
        for k in 0..1000 {
            let t = k as f64 * 1e-3;
            if s.due(t) {
                s.sample(t, &z, &eye, &z, &z);
                taken += 1;
            }
            let p = s.poll().unwrap();
            assert_eq!(p.is_some(), k % 10 == 0, "k={k}");
        }
        assert_eq!(taken, 100);
        assert_eq!(s.last().unwrap().force, f);
    }

    #[test]
    fn lowpass_reaches_63_percent_after_one_time_constant() {
        let mut s = SimSensor::new(1000.0, 10.0, 0.0, 1);
        let tau = 1.0 / (std::f64::consts::TAU * 10.0);
        let h = 1e-5;
        let steps = (tau / h).round() as usize;
        for _ in 0..steps {
            s.filter(&Vector3::new(1.0, 0.0, 0.0), h);
        }
        assert!((s.filtered().x - (1.0 - (-1.0f64).exp())).abs() < 1e-3);
    }

    #[test]
    fn same_seed_same_noise() {
        let run = |seed| {
            let mut s = SimSensor::new(1000.0, 100.0, 1.0, seed);
            let eye = Matrix3::identity();
            let z = Vector3::zeros();
            (0..5)
                .map(|k| s.sample(k as f64 * 1e-3, &z, &eye, &z, &z).x)
                .collect::<Vec<_>>()
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }
}
