//! The robot controller's position interface, as the simulated robot presents it: what
//! happens to a joint position set-point between the force controller and the joint servos.
//!
//! A real interface (KUKA RSI, ROKAE xCore, ABB EGM, UR RTDE) takes joint positions on its own
//! cycle, passes them through the robot controller's queue and a set-point filter or
//! interpolator, and hands the servos a smooth reference. Modelled here, in order:
//!
//! 1. **Cycle.** The interface samples the newest set-point the controller has written once per
//!    interface cycle (`plant.interface.cycle_ms`: 4 ms for RSI, 1 ms for a 1 kHz interface such
//!    as the paper's robot's); set-points written in between are not seen.
//! 2. **Transport delay**, in whole interface cycles (`plant.interface.delay_cycles`): the
//!    sampled set-point enters a first-in first-out queue.
//! 3. **Set-point filter** (`plant.interface.filter`): none, a first-order low-pass of time
//!    constant `filter_ms` (discretised exactly at the cycle), or a moving average over
//!    `filter_ms` (a whole number of cycles), as robot controllers smooth streamed set-points.
//! 4. **Interpolation** to the servo rate: linear between consecutive filtered set-points over
//!    one cycle (the fine interpolator), with the velocity of that segment as the velocity
//!    reference.
//!
//! The robot's own model-based feed-forward (gravity and RNEA of the commanded motion) is
//! computed by the plant from this interface's output, once per cycle; never from a measured
//! force. Everything is fixed-size and allocation-free.

use railmill_robot::JointVec;

/// Most interface cycles of transport delay the queue holds.
pub const MAX_DELAY_CYCLES: usize = 63;
/// Most interface cycles a moving-average filter spans.
pub const MAX_AVERAGE_CYCLES: usize = 64;

/// The interface's set-point filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SetpointFilter {
    /// The set-points pass unchanged.
    None,
    /// First-order low-pass, time constant in s.
    FirstOrder { tau: f64 },
    /// Moving average over this many cycles (1..=MAX_AVERAGE_CYCLES).
    MovingAverage { cycles: usize },
}

/// Interface parameters (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InterfaceParams {
    /// Interface cycle, in physics steps (≥ 1).
    pub cycle_steps: u64,
    /// Interface cycle, s.
    pub cycle: f64,
    /// Transport delay, in interface cycles (0..=MAX_DELAY_CYCLES).
    pub delay_cycles: usize,
    pub filter: SetpointFilter,
}

/// The interface's state for `N` joints: the delay queue, the filter's memory and the
/// segment being interpolated.
#[derive(Debug, Clone)]
pub struct RobotInterface<const N: usize> {
    p: InterfaceParams,
    queue: [JointVec<N>; MAX_DELAY_CYCLES + 1],
    head: usize,
    avg: [JointVec<N>; MAX_AVERAGE_CYCLES],
    avg_sum: JointVec<N>,
    avg_head: usize,
    lp: JointVec<N>,
    lp_alpha: f64,
    from: JointVec<N>,
    to: JointVec<N>,
    vel: JointVec<N>,
    vel_prev: JointVec<N>,
    /// Physics steps since the last cycle tick.
    since_tick: u64,
    ticks: u64,
}

impl<const N: usize> RobotInterface<N> {
    /// An interface at rest at `q0` (every queue and filter state filled with it).
    pub fn new(p: InterfaceParams, q0: JointVec<N>) -> Self {
        let n_avg = match p.filter {
            SetpointFilter::MovingAverage { cycles } => cycles.max(1),
            _ => 1,
        };
        let lp_alpha = match p.filter {
            SetpointFilter::FirstOrder { tau } if tau > 0.0 => 1.0 - (-p.cycle / tau).exp(),
            _ => 1.0,
        };
        Self {
            p,
            queue: [q0; MAX_DELAY_CYCLES + 1],
            head: 0,
            avg: [q0; MAX_AVERAGE_CYCLES],
            avg_sum: q0 * n_avg as f64,
            avg_head: 0,
            lp: q0,
            lp_alpha,
            from: q0,
            to: q0,
            vel: JointVec::zeros(),
            vel_prev: JointVec::zeros(),
            since_tick: 0,
            ticks: 0,
        }
    }

    /// Whether the next physics step starts a new interface cycle.
    #[inline]
    pub fn tick_due(&self) -> bool {
        self.since_tick % self.p.cycle_steps == 0
    }

    /// A cycle tick: take the controller's newest set-point `q_cmd`, pass it through the queue
    /// and the filter, and start interpolating towards the result. Returns the new segment's
    /// end point, velocity and acceleration (for the robot's feed-forward).
    pub fn tick(&mut self, q_cmd: &JointVec<N>) -> (JointVec<N>, JointVec<N>, JointVec<N>) {
        // the queue: write at head, read delay_cycles behind it
        let n = self.queue.len();
        self.queue[self.head] = *q_cmd;
        let out = self.queue[(self.head + n - self.p.delay_cycles) % n];
        self.head = (self.head + 1) % n;
        let filtered = match self.p.filter {
            SetpointFilter::None => out,
            SetpointFilter::FirstOrder { .. } => {
                self.lp += (out - self.lp) * self.lp_alpha;
                self.lp
            }
            SetpointFilter::MovingAverage { cycles } => {
                let c = cycles.max(1);
                self.avg_sum += out - self.avg[self.avg_head];
                self.avg[self.avg_head] = out;
                self.avg_head = (self.avg_head + 1) % c;
                self.avg_sum / c as f64
            }
        };
        self.from = self.to;
        self.to = filtered;
        self.vel_prev = self.vel;
        self.vel = (self.to - self.from) / self.p.cycle;
        self.since_tick = 0;
        self.ticks += 1;
        let acc = if self.ticks > 1 {
            (self.vel - self.vel_prev) / self.p.cycle
        } else {
            JointVec::zeros()
        };
        (self.to, self.vel, acc)
    }

    /// The servo reference after `steps` more physics steps into the current cycle, and
    /// advance the cycle clock by one physics step.
    #[inline]
    pub fn reference_and_advance(&mut self) -> (JointVec<N>, JointVec<N>) {
        self.since_tick += 1;
        let frac = (self.since_tick as f64 / self.p.cycle_steps as f64).min(1.0);
        (self.from + (self.to - self.from) * frac, self.vel)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // The interface works joint by joint: three joints show it for any number.

    fn params(cycle_steps: u64, delay: usize, filter: SetpointFilter) -> InterfaceParams {
        InterfaceParams {
            cycle_steps,
            cycle: cycle_steps as f64 * 1e-4,
            delay_cycles: delay,
            filter,
        }
    }

    #[test]
    fn delay_is_whole_cycles() {
        let q0 = JointVec::<3>::zeros();
        let mut itf = RobotInterface::new(params(10, 3, SetpointFilter::None), q0);
        let step = JointVec::repeat(1.0);
        let mut seen = vec![];
        for k in 0..6 {
            let (to, _, _) = itf.tick(if k >= 1 { &step } else { &q0 });
            seen.push(to[0]);
        }
        // the step written at tick 1 comes out at tick 1 + 3
        assert_eq!(seen, vec![0.0, 0.0, 0.0, 0.0, 1.0, 1.0]);
    }

    #[test]
    fn reference_interpolates_linearly_over_the_cycle() {
        let q0 = JointVec::<3>::zeros();
        let mut itf = RobotInterface::new(params(4, 0, SetpointFilter::None), q0);
        let (_, vel, _) = itf.tick(&JointVec::repeat(4.0));
        assert!((vel[0] - 4.0 / 4e-4).abs() < 1e-9);
        let r: Vec<f64> = (0..5).map(|_| itf.reference_and_advance().0[2]).collect();
        assert_eq!(r, vec![1.0, 2.0, 3.0, 4.0, 4.0]);
    }

    #[test]
    fn first_order_filter_has_its_time_constant() {
        let q0 = JointVec::<3>::zeros();
        let tau = 8e-3;
        let mut itf = RobotInterface::new(params(10, 0, SetpointFilter::FirstOrder { tau }), q0);
        let one = JointVec::repeat(1.0);
        let cycles = (tau / 1e-3).round() as usize; // 1 ms cycles
        let mut y = 0.0;
        for _ in 0..cycles {
            y = itf.tick(&one).0[0];
        }
        assert!((y - (1.0 - (-1.0f64).exp())).abs() < 1e-12, "{y}");
    }

    #[test]
    fn moving_average_reaches_the_step_after_its_window() {
        let q0 = JointVec::<3>::zeros();
        let mut itf = RobotInterface::new(
            params(10, 0, SetpointFilter::MovingAverage { cycles: 4 }),
            q0,
        );
        let one = JointVec::repeat(1.0);
        let ys: Vec<f64> = (0..5).map(|_| itf.tick(&one).0[0]).collect();
        assert_eq!(ys, vec![0.25, 0.5, 0.75, 1.0, 1.0]);
    }
}
