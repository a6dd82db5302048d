//! Protocol emulators: the other side of both drivers, for testing without hardware.
//!
//! * [`FtEmulator`]: a Net F/T box. RDT over UDP (start real-time / buffered, sample count,
//!   stop, bias), the TCP calibration service, and the HTTP `netftapi2.xml` page that HTTP
//!   clients (pynetft) read the calibration from.
//! * [`RsiEmulator`]: a KUKA controller's RSI side. Owns the IPOC clock, sends `<Rob>` every
//!   cycle, takes the `<Sen>` answer that echoes the IPOC within the cycle, applies the axis
//!   corrections to the plant, counts late and invalid answers and breaks off past its budget
//!   (the ETHERNET object's Timeout), as the controller does.
//!
//! Both serve an [`EmulatedPlant`]. Two emulator processes cannot share one plant, so
//! `railmill emulate cell` runs both servers on one plant in one process (the RSI thread
//! advances the plant, the RDT thread reads its wrench).

mod ft_box;
mod rsi_controller;

pub use ft_box::{FtEmuCounters, FtEmuStats, FtEmulator, FtEmulatorConfig, FtFaults};
pub use rsi_controller::{RsiEmuStats, RsiEmulator, RsiEmulatorConfig, RsiFaults};

use nalgebra::{SVector, Vector3};
use railmill_control::hw::{JointCommand, JointState};
use std::sync::{Arc, Mutex};

/// A plant behind the emulators: the simulated cell, or anything else that moves and pushes.
pub trait EmulatedPlant<const N: usize>: Send {
    /// Sets the joint reference the robot's servo follows.
    fn command(&mut self, cmd: &JointCommand<N>);
    /// Advances the plant by `dt` seconds.
    fn advance(&mut self, dt: f64);
    /// The measured joint state.
    fn joint_state(&self) -> JointState<N>;
    /// What the force sensor reads now (sensor frame): force N, torque N·m.
    fn wrench(&self) -> (Vector3<f64>, Vector3<f64>);
}

/// A plain plant for protocol tests: every joint follows its reference with a first-order
/// lag, and the sensor reads a spring: `F_z = −k · max(0, q[j] − contact)` on one joint.
#[derive(Debug, Clone)]
pub struct SpringPlant<const N: usize> {
    pub q: SVector<f64, N>,
    pub qd: SVector<f64, N>,
    pub target: SVector<f64, N>,
    pub time_constant_s: f64,
    pub contact_joint: usize,
    pub contact_at: f64,
    pub stiffness: f64,
    pub t: f64,
}

impl<const N: usize> SpringPlant<N> {
    pub fn new(q0: SVector<f64, N>, contact_joint: usize, contact_at: f64, stiffness: f64) -> Self {
        Self {
            q: q0,
            qd: SVector::zeros(),
            target: q0,
            time_constant_s: 0.01,
            contact_joint,
            contact_at,
            stiffness,
            t: 0.0,
        }
    }
}

impl<const N: usize> EmulatedPlant<N> for SpringPlant<N> {
    fn command(&mut self, cmd: &JointCommand<N>) {
        self.target = cmd.q;
    }
    fn advance(&mut self, dt: f64) {
        let a = (dt / self.time_constant_s).min(1.0);
        let q_new = self.q + (self.target - self.q) * a;
        self.qd = (q_new - self.q) / dt.max(1e-9);
        self.q = q_new;
        self.t += dt;
    }
    fn joint_state(&self) -> JointState<N> {
        JointState {
            q: self.q,
            qd: self.qd,
            t: self.t,
        }
    }
    fn wrench(&self) -> (Vector3<f64>, Vector3<f64>) {
        let pen = (self.q[self.contact_joint] - self.contact_at).max(0.0);
        (
            Vector3::new(0.0, 0.0, -self.stiffness * pen),
            Vector3::zeros(),
        )
    }
}

/// Where the F/T emulator's wrench comes from.
pub trait WrenchFeed: Send + 'static {
    /// The wrench at `t` seconds since the stream started.
    fn wrench(&mut self, t: f64) -> (Vector3<f64>, Vector3<f64>);
}

/// A shared plant as a feed (the plant is advanced by someone else, e.g. the RSI emulator).
pub struct PlantFeed<const N: usize, P>(pub Arc<Mutex<P>>);

impl<const N: usize, P: EmulatedPlant<N> + 'static> WrenchFeed for PlantFeed<N, P> {
    fn wrench(&mut self, _t: f64) -> (Vector3<f64>, Vector3<f64>) {
        match self.0.lock() {
            Ok(p) => p.wrench(),
            Err(poisoned) => poisoned.into_inner().wrench(),
        }
    }
}

/// A recorded wrench played back (looping), e.g. the sensor columns of a cell log.
pub struct RecordedFeed {
    /// (t, force, torque), t ascending.
    pub samples: Vec<(f64, Vector3<f64>, Vector3<f64>)>,
}
impl WrenchFeed for RecordedFeed {
    fn wrench(&mut self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let Some(last) = self.samples.last() else {
            return (Vector3::zeros(), Vector3::zeros());
        };
        let span = last.0.max(1e-9);
        let tt = t % span;
        let i = self
            .samples
            .partition_point(|s| s.0 <= tt)
            .saturating_sub(1);
        let s = &self.samples[i];
        (s.1, s.2)
    }
}

/// A closure as a feed.
pub struct FnFeed<F>(pub F);
impl<F: FnMut(f64) -> (Vector3<f64>, Vector3<f64>) + Send + 'static> WrenchFeed for FnFeed<F> {
    fn wrench(&mut self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        (self.0)(t)
    }
}
