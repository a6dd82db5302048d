//! The small hardware traits ("one controller, two worlds"), in embedded-hal's style: one
//! trait per capability with an associated error type, blanket impls for `&mut T`, and
//! [`core::convert::Infallible`] as the error of a port that cannot fail (the simulator's).
//!
//! The simulator (`railmill-sim`), every protocol driver and every emulator (`railmill-cell`)
//! implement these; the control cycle only ever sees these types.
//! Units are SI; frames are named in the field docs.

use nalgebra::{SVector, Vector3};

/// One reading of a six-axis force/torque sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WrenchSample {
    /// Force in the `sensor` frame, N (the wrench the workpiece and the tool's weight exert
    /// on the sensor's measuring side, as the sensor reports it; not yet tared).
    pub force: Vector3<f64>,
    /// Torque in the `sensor` frame about the sensor origin, N·m.
    pub torque: Vector3<f64>,
    /// Sample sequence number as the source counts it (gaps mean lost samples).
    pub seq: u64,
    /// Time of the sample on the caller's time base, s.
    pub t: f64,
}

/// A source of force/torque samples (a simulated sensor, an ATI Net F/T driver, a replay).
pub trait ForceTorqueSource {
    type Error: std::error::Error + Send + Sync + 'static;
    /// Non-blocking: the newest sample that arrived since the last call, or `None` when no new
    /// sample is there (the controller then holds the last one and counts staleness).
    fn poll(&mut self) -> Result<Option<WrenchSample>, Self::Error>;
}

/// Measured joint state of an N-joint robot (joint 1 is the linear axis in the paper's cell).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointState<const N: usize> {
    /// Joint positions (m for prismatic, rad for revolute).
    pub q: SVector<f64, N>,
    /// Joint velocities.
    pub qd: SVector<f64, N>,
    /// Time of the state on the caller's time base, s.
    pub t: f64,
}

/// What a control cycle commands a robot: what a real position interface (KUKA RSI, ROKAE
/// xCore, ABB EGM, UR RTDE) accepts, joint position set-points with an optional velocity
/// feed-forward, the linear axis included. No torque and no force feed-forward: the robot
/// controller computes its own model-based feed-forward of the commanded motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointCommand<const N: usize> {
    /// Joint position set-point (m for prismatic, rad for revolute).
    pub q: SVector<f64, N>,
    /// Joint velocity set-point (m/s, rad/s); an interface that takes positions only ignores it.
    pub qd: SVector<f64, N>,
}

impl<const N: usize> JointCommand<N> {
    /// A command that holds `q` at rest.
    pub fn hold(q: SVector<f64, N>) -> Self {
        Self {
            q,
            qd: SVector::zeros(),
        }
    }
}

/// The link to a robot (the simulated arm, a KUKA RSI session, …).
pub trait RobotLink<const N: usize> {
    type Error: std::error::Error + Send + Sync + 'static;
    /// The newest measured joint state.
    fn read_state(&mut self) -> Result<JointState<N>, Self::Error>;
    /// Send this cycle's command.
    fn write_command(&mut self, cmd: &JointCommand<N>) -> Result<(), Self::Error>;
}

impl<T: ForceTorqueSource + ?Sized> ForceTorqueSource for &mut T {
    type Error = T::Error;
    #[inline]
    fn poll(&mut self) -> Result<Option<WrenchSample>, Self::Error> {
        (**self).poll()
    }
}

impl<const N: usize, T: RobotLink<N> + ?Sized> RobotLink<N> for &mut T {
    type Error = T::Error;
    #[inline]
    fn read_state(&mut self) -> Result<JointState<N>, Self::Error> {
        (**self).read_state()
    }
    #[inline]
    fn write_command(&mut self, cmd: &JointCommand<N>) -> Result<(), Self::Error> {
        (**self).write_command(cmd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::convert::Infallible;

    struct Held(Option<WrenchSample>);
    impl ForceTorqueSource for Held {
        type Error = Infallible;
        fn poll(&mut self) -> Result<Option<WrenchSample>, Infallible> {
            Ok(self.0.take())
        }
    }

    struct Echo(JointState<2>);
    impl RobotLink<2> for Echo {
        type Error = Infallible;
        fn read_state(&mut self) -> Result<JointState<2>, Infallible> {
            Ok(self.0)
        }
        fn write_command(&mut self, cmd: &JointCommand<2>) -> Result<(), Infallible> {
            self.0.q = cmd.q;
            Ok(())
        }
    }

    fn poll_twice(mut src: impl ForceTorqueSource) -> (bool, bool) {
        let a = src.poll().ok().flatten().is_some();
        let b = src.poll().ok().flatten().is_some();
        (a, b)
    }

    #[test]
    fn a_mutable_reference_is_the_port_it_borrows() {
        let w = WrenchSample {
            force: Vector3::new(1.0, 2.0, 3.0),
            torque: Vector3::zeros(),
            seq: 7,
            t: 0.5,
        };
        let mut s = Held(Some(w));
        // through the reference: the first poll takes the sample, the second finds none
        assert_eq!(poll_twice(&mut s), (true, false));
        assert!(s.0.is_none());

        let mut r = Echo(JointState {
            q: SVector::zeros(),
            qd: SVector::zeros(),
            t: 0.0,
        });
        // a generic caller that takes the link by value, given `&mut r`
        fn drive(mut link: impl RobotLink<2>) -> JointState<2> {
            link.write_command(&JointCommand::hold(SVector::from([0.1, -0.2])))
                .unwrap();
            link.read_state().unwrap()
        }
        assert_eq!(drive(&mut r).q, SVector::from([0.1, -0.2]));
        assert_eq!(r.0.q, SVector::from([0.1, -0.2]));
    }
}
