//! Test fixtures: a small force controller for protocol-level loop tests, and helpers.
#![allow(dead_code)]

use nalgebra::SVector;
use railmill_cell::cell::{CellController, CycleResult, DIAG};
use railmill_control::hw::{JointCommand, JointState, WrenchSample};

/// A one-axis integral force controller: pushes joint `j` into a spring until the sensor
/// reads `f_ref` (the force is −F_z), while joint 0 feeds at `feed` m/s. Enough to exercise
/// the loop and the protocols; the paper's controller is `railmill-control`'s.
#[derive(Clone)]
pub struct TestForceController {
    pub j: usize,
    pub f_ref: f64,
    pub ki: f64,
    pub feed: f64,
    pub q0: SVector<f64, 7>,
    pub x_c: f64,
    pub s: f64,
    pub last_f: f64,
    pub steps: u64,
    pub on_step: Option<fn(u64)>,
}

impl TestForceController {
    pub fn new(q0: SVector<f64, 7>, j: usize) -> Self {
        Self {
            j,
            f_ref: 20.0,
            ki: 2e-5,
            feed: 0.005,
            q0,
            x_c: 0.0,
            s: 0.0,
            last_f: 0.0,
            steps: 0,
            on_step: None,
        }
    }
}

impl CellController<7> for TestForceController {
    fn step(
        &mut self,
        t: f64,
        dt: f64,
        sample: Option<&WrenchSample>,
        _state: &JointState<7>,
    ) -> CycleResult<7> {
        if let Some(s) = sample {
            self.last_f = -s.force.z;
        }
        if let Some(f) = self.on_step {
            f(self.steps);
        }
        self.steps += 1;
        let e = self.f_ref - self.last_f;
        // a nonlinear, rounding-sensitive update, so replay has something to get wrong
        self.x_c += self.ki * e * dt * (1.0 + 0.1 * (t * 3.0).sin());
        self.s += self.feed * dt;
        let mut q = self.q0;
        q[0] += self.s;
        q[self.j] += self.x_c;
        let mut qd = SVector::zeros();
        qd[0] = self.feed;
        CycleResult {
            command: JointCommand {
                q,
                qd,
                qdd: SVector::zeros(),
                tau_ff: SVector::zeros(),
            },
            feed_speed: self.feed,
            x_c: self.x_c,
            f_t_ref: 0.0,
            f_n_ref: self.f_ref,
            s: self.s,
            wrench_contact: [0.0, self.last_f, 0.0, 0.0, 0.0, 0.0],
            done: false,
            diag: [e, e.exp2().ln_1p(), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        }
    }
    fn retract_direction(&mut self, _state: &JointState<7>) -> SVector<f64, 7> {
        let mut d = SVector::zeros();
        d[self.j] = -1.0;
        d
    }
    fn diag_names(&self) -> [&'static str; DIAG] {
        ["e", "g", "d2", "d3", "d4", "d5", "d6", "d7"]
    }
}

pub fn q0() -> SVector<f64, 7> {
    SVector::<f64, 7>::from_column_slice(&[1.0, 0.1, -0.5, 0.8, 0.0, 0.6, 0.0])
}

pub fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("railmill-cell-tests-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}
