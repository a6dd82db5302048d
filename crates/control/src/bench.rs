//! A ready-made full control cycle for benchmarks (`cargo bench -p railmill-control`,
//! `railmill bench control`): the paper robot at its home posture, a straight edge along the
//! world x axis from the tool point, a held sensor sample every tenth cycle.

use nalgebra::{SVector, Vector3};
use railmill_robot::{Robot7, RobotWorkspace, forward_kinematics};

use crate::cycle::ControlCycle;
use crate::hw::{JointState, WrenchSample};
use crate::path::{PathSample, TaskPath};
use crate::{ControlParams, ControllerKind};

/// A straight edge.
#[derive(Debug, Clone, Copy)]
pub struct StraightEdge {
    pub p0: Vector3<f64>,
    pub length: f64,
}

impl TaskPath for StraightEdge {
    fn length(&self) -> f64 {
        self.length
    }
    fn sample(&self, s: f64) -> PathSample {
        PathSample {
            p: self.p0 + Vector3::x() * s,
            t: Vector3::x(),
            n: -Vector3::z(),
            b: Vector3::y(),
            f_t_ref: 30.0,
            f_n_ref: 50.0,
        }
    }
}

/// The benchmark fixture: a cycle plus the inputs it is stepped with.
pub struct BenchCycle {
    pub cycle: ControlCycle<7, StraightEdge>,
    pub sample: WrenchSample,
    pub state: JointState<7>,
    i: u64,
}

impl BenchCycle {
    pub fn new(kind: ControllerKind) -> Result<Self, crate::cycle::CycleBuildError> {
        let m = Robot7::preset("paper-7dof")?;
        let mut ws = RobotWorkspace::new(&m);
        let q = m.home();
        let tool = forward_kinematics(&m, &mut ws, &q);
        let path = StraightEdge {
            p0: tool.translation.vector,
            length: 1.0,
        };
        let p = ControlParams::default();
        let cycle = ControlCycle::new(&m, &p, kind, path, &q)?;
        let sample = WrenchSample {
            force: Vector3::new(-15.0, 3.0, -60.0),
            torque: Vector3::new(0.1, 0.2, 0.0),
            seq: 0,
            t: 0.0,
        };
        Ok(Self {
            cycle,
            sample,
            state: JointState {
                q,
                qd: SVector::zeros(),
                t: 0.0,
            },
            i: 0,
        })
    }
    /// One full cycle (the commanded state is fed back as the measured one).
    #[inline]
    pub fn step(&mut self) -> f64 {
        let t = self.i as f64 * 1e-3;
        let input = crate::CycleInput {
            t,
            dt: 1e-3,
            sample: (self.i % 10 == 0).then_some(self.sample),
            state: self.state,
        };
        let out = self.cycle.step(&input);
        self.state.q = out.command.q;
        self.state.qd = out.command.qd;
        self.i += 1;
        if out.done {
            self.i = 0;
        }
        out.controller.x_c
    }
}
