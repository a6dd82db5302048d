//! The sensor's delay against its queue of samples in flight: `ProcessConfig::validate` allows
//! at most `SENSOR_QUEUE − 2` sample periods of delay, and this holds that limit to the sensor
//! model (a delay at the limit loses no sample; one past the queue loses them (all of them, as the model stands), silently,
//! which is why the configuration refuses it).

use nalgebra::{Isometry3, Vector3};
use railmill_core::SpecError;
use railmill_process::config::SENSOR_QUEUE;
use railmill_process::{ForceSensor, ProcessConfig, ProcessError, SensorInput};

/// Run the sensor for `secs` at a 1 ms physics step; the sequence numbers it delivered.
fn delivered(cfg: &railmill_process::config::SensorConfig, secs: f64) -> Vec<u64> {
    let mut s = ForceSensor::new(cfg, 3);
    let input = SensorInput {
        force_world: Vector3::new(1.0, 2.0, 3.0),
        torque_world: Vector3::zeros(),
        tool_point: Vector3::zeros(),
        sensor_pose: Isometry3::identity(),
        tool_mass: 0.0,
        tool_com: Vector3::zeros(),
        gravity: Vector3::zeros(),
    };
    let steps = (secs / 1e-3).round() as usize;
    (0..steps)
        .filter_map(|_| s.step(&input, 1e-3).map(|x| x.seq))
        .collect()
}

#[test]
fn a_delay_at_the_limit_loses_no_sample_and_one_beyond_the_queue_is_refused() {
    let mut cfg = ProcessConfig::preset("paper-experiment").unwrap();
    cfg.sensor.rate_hz = 500.0;
    let period = 1.0 / cfg.sensor.rate_hz;
    // at the limit: accepted, and every sample arrives, in order
    cfg.sensor.delay_s = (SENSOR_QUEUE - 2) as f64 * period;
    cfg.validate("t").unwrap();
    let seq = delivered(&cfg.sensor, 1.0);
    assert!(!seq.is_empty());
    assert!(
        seq.windows(2).all(|w| w[1] == w[0] + 1) && seq[0] == 0,
        "samples lost at the limit: {seq:?}"
    );
    let expected = ((1.0 - cfg.sensor.delay_s) / period).floor() as u64;
    assert!(
        (seq.len() as u64).abs_diff(expected) <= 1,
        "{} samples delivered, {expected} expected",
        seq.len()
    );
    // past the queue: the model drops samples (so the limit is needed) ...
    cfg.sensor.delay_s = (SENSOR_QUEUE + 1) as f64 * period;
    let seq = delivered(&cfg.sensor, 1.0);
    let would_be = ((1.0 - cfg.sensor.delay_s) / period).floor() as usize;
    assert!(
        seq.len() < would_be / 2,
        "{} of {would_be} samples delivered beyond the queue: the limit in config.rs is out of date",
        seq.len()
    );
    // ... and the configuration refuses it, naming the key, the value and the bound
    match cfg.validate("my-rail.toml") {
        Err(ProcessError::Spec(SpecError {
            origin,
            key,
            value,
            range,
        })) => {
            assert_eq!(origin, "my-rail.toml");
            assert_eq!(key, "sensor.delay_s");
            assert_eq!(value, cfg.sensor.delay_s.to_string());
            assert!(range.contains("sensor.rate_hz = 500"), "{range}");
        }
        other => panic!("not refused as a range: {other:?}"),
    }
}
