//! The cell loop: pace → read → update → write → record, with the watchdogs and the fault
//! reactions, for any sensor, any robot link and any controller.
//!
//! * Pacing: robot-clocked links (RSI) wait for the robot's telegram; others wait for
//!   absolute deadlines ([`crate::rt::DeadlineTimer`]); both as `rt.wait` says (hybrid by
//!   default: sleep, then spin or busy-poll the last `rt.spin_margin_us`). Each cycle's
//!   wake-up latency (after the deadline, or after the telegram's arrival) and answer
//!   latency (telegram arrival → answer sent) are recorded.
//! * Real time: `rt` is applied to the loop thread; what is refused is reported in
//!   [`RunReport::granted`] (`rt.require`: refused is an error before the first cycle).
//! * One step: each cycle reads the sensor and the robot into a
//!   [`railmill_core::CycleInput`], calls the controller's one [`CycleStep::step`] and writes
//!   the command; the row it logs is that input and the cycle's [`CycleOutput`].
//! * Sensor stale: the control cycle's safety monitor is the one supervisor. The cell tells it
//!   the window through [`railmill_core::CellFacts::stale_after_s`]
//!   (`watchdogs.sensor_stale_periods` cycles); it ramps the feed to zero and retracts along
//!   −n; once its reaction is complete the loop stops safely and reports. The loop itself only
//!   waits for the stream's first sample before the first step ([`Mode::Start`]).
//! * Robot telegrams late past `robot_late_budget_ms`: stop commanding, report.
//! * SIGINT/SIGTERM (the `stop` flag): finish the cycle, ramp the motion to a safe stop, hold,
//!   send RDT stop, close the recorder (it is closed on every end: [`run_cell`]).
//!
//! Everything is allocated before the first cycle; the loop body does not allocate (tested
//! with a counting allocator in `tests/it/loop_faults.rs`).
//!
//! (Over 600 lines as one loop: its stages, the watchdogs and the fault reactions read and
//! write the one loop state.)

use crate::recorder::{LogError, Recorder};
use crate::rt::{
    self, CycleTiming, DeadlineTimer, Percentiles, RtGranted, RtOptions, WaitStrategy,
};
use nalgebra::{Isometry3, SVector};
use railmill_control::hw::{ForceTorqueSource, JointCommand, RobotLink, WrenchSample};
use railmill_core::SpecError;
use railmill_core::spec::Checker;
use railmill_core::{CycleInput, CycleOutput, CycleStep, SafetyState};
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The controller diagnostics of a log row: the names of its `diag_*` columns, taken from
/// the cycle's output ([`diag_values`]).
pub const DIAG_NAMES: [&str; 8] = [
    "m_d",
    "c_d",
    "k_d",
    "lyapunov",
    "dfn_dxc",
    "feed_correction",
    "in_contact",
    "taring",
];
/// Number of controller diagnostic columns in a log row.
pub const DIAG: usize = DIAG_NAMES.len();

/// The values of the [`DIAG_NAMES`] columns of one cycle's output.
pub fn diag_values<const N: usize>(o: &CycleOutput<N>) -> [f64; DIAG] {
    let d = &o.controller.diag;
    [
        d.m_d,
        d.c_d,
        d.k_d,
        d.lyapunov,
        d.jacobian,
        d.feed_correction,
        if o.in_contact { 1.0 } else { 0.0 },
        if o.taring { 1.0 } else { 0.0 },
    ]
}

/// A robot link as the loop drives it.
pub trait CellRobot<const N: usize>: RobotLink<N> {
    /// True when the robot paces the loop.
    fn robot_clocked(&self) -> bool {
        false
    }
    /// Robot-clocked links block here until the robot's next cycle (false on timeout).
    fn wait_cycle(&mut self, _timeout: Duration) -> Result<bool, Self::Error> {
        Ok(true)
    }
    /// Time since the robot was last heard from (None if it has no such notion).
    fn silent_for(&self) -> Option<Duration> {
        None
    }
    /// How a robot-clocked link waits in [`CellRobot::wait_cycle`]: the loop's `rt.wait`
    /// and spin margin, the loop period.
    fn set_wait(&mut self, _wait: WaitStrategy, _margin: Duration, _period: Duration) {}
    /// The wake-up latency of this cycle's robot cycle (its telegram's arrival → read), ns.
    fn wake_latency_ns(&self) -> u64 {
        0
    }
    /// This cycle's answer latency (the robot's telegram's arrival → the answer sent), ns;
    /// 0 when not answered or the link has no such notion.
    fn answer_latency_ns(&self) -> u64 {
        0
    }
}

/// A sensor as the loop drives it.
pub trait CellSensor: ForceTorqueSource {
    /// Starts the stream (RDT start).
    fn begin(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
    /// Ends the stream (RDT stop).
    fn end(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// No sensor at all (robot-link bring-up).
pub struct NoSensor;
impl ForceTorqueSource for NoSensor {
    type Error = std::convert::Infallible;
    fn poll(&mut self) -> Result<Option<WrenchSample>, Self::Error> {
        Ok(None)
    }
}
impl CellSensor for NoSensor {}

impl CellSensor for crate::netft::NetFtDriver {
    fn begin(&mut self) -> Result<(), Self::Error> {
        self.start()
    }
    fn end(&mut self) -> Result<(), Self::Error> {
        self.stop()
    }
}

impl CellRobot<7> for crate::rsi_driver::RsiDriver {
    fn robot_clocked(&self) -> bool {
        true
    }
    fn wait_cycle(&mut self, timeout: Duration) -> Result<bool, Self::Error> {
        self.wait_frame(timeout)
    }
    fn silent_for(&self) -> Option<Duration> {
        self.last_frame_at().map(|t| t.elapsed())
    }
    fn set_wait(&mut self, wait: WaitStrategy, margin: Duration, period: Duration) {
        crate::rsi_driver::RsiDriver::set_wait(self, wait, margin, period)
    }
    fn wake_latency_ns(&self) -> u64 {
        crate::rsi_driver::RsiDriver::wake_latency_ns(self)
    }
    fn answer_latency_ns(&self) -> u64 {
        crate::rsi_driver::RsiDriver::answer_latency_ns(self)
    }
}

railmill_core::params! {
    /// Watchdog thresholds and fault reactions.
    pub struct Watchdogs in "watchdogs", ranges(p: Watchdogs) {
        /// Cycles without a new sensor sample before the sensor counts as stale (a 100 Hz
        /// sensor in a 1 kHz loop is normally 10 cycles old at worst): the window the cell gives
        /// the control cycle's monitor ([`Watchdogs::stale_after_s`]), and the longest wait for
        /// the stream's first sample.
        pub sensor_stale_periods: u32 = 30, "", Range::Closed(1.0, 100_000.0);
        /// Robot silent for longer than this: stop commanding, ms.
        pub robot_late_budget_ms: f64 = 20.0, "ms", Range::Closed(0.1, 10_000.0);
        /// Safe stop on SIGINT/SIGTERM or at the end of the path: ramp the motion down over, s.
        pub stop_ramp_s: f64 = 0.1, "s", Range::Closed(0.0, 10.0);
    }
}

impl Watchdogs {
    /// The stale-sensor window at the loop period `period_s`, s: what the cell's facts tell
    /// the control cycle's monitor ([`railmill_core::CellFacts::stale_after_s`]).
    pub fn stale_after_s(&self, period_s: f64) -> f64 {
        f64::from(self.sensor_stale_periods) * period_s
    }
    /// Range checks (the declaration's); the error names the key, the value and the
    /// allowed range.
    pub fn validate(&self, c: &Checker) -> Result<(), SpecError> {
        self.check(c, self)
    }
}

/// The loop's mode (recorded per cycle as its code).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Mode {
    /// The controller steps, its safety monitor in `Normal`.
    Run = 0,
    /// The controller steps, its monitor holding (a non-finite input: feed ramps to zero,
    /// x_c frozen).
    Hold = 1,
    /// The controller steps, its monitor retracting (stale sensor, force oscillation, force
    /// limit: feed to zero, x_c along −n).
    Retract = 3,
    /// Ramping the joint motion down to a stop (end of path, cycle limit, interrupt, the end
    /// of a safety reaction).
    SafeStop = 4,
    Stopped = 5,
    /// Holding the start posture until the sensor's first sample arrives (the controller's
    /// first cycle gets a sample, as in the simulator).
    Start = 6,
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum EndReason {
    /// The controller reported the path done.
    PathDone,
    /// The cycle limit of the run was reached.
    CycleLimit,
    /// SIGINT/SIGTERM.
    Interrupted,
    /// Stale sensor: the control cycle's monitor ramped the feed down and retracted (or the
    /// stream never started).
    SensorStale,
    /// Another safety fault of the control cycle (non-finite input, force oscillation, force
    /// limit): its reaction completed.
    SafetyFault,
    /// Robot telegrams late past the budget: commanding stopped.
    RobotLate,
}

/// Loop settings.
#[derive(Debug, Clone)]
pub struct LoopConfig {
    /// Nominal period (the dt given to the controller), s.
    pub period_s: f64,
    pub watchdogs: Watchdogs,
    pub rt: RtOptions,
    /// Stop after this many cycles (None: until the path is done or interrupted), counted
    /// from the end of the start phase (holding until the sensor's first sample).
    pub max_cycles: Option<u64>,
    /// False only for a cell without a sensor (link bring-up): no stale-sensor watchdog.
    pub sensor_watchdog: bool,
}

/// What a run did.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    pub reason: EndReason,
    pub cycles: u64,
    pub run_cycles: u64,
    pub seconds: f64,
    pub granted: RtGranted,
    /// How the loop waited (`rt.wait`) and its spin margin, µs.
    pub wait: WaitStrategy,
    pub spin_margin_us: f64,
    /// Wake-up latency: after the deadline (timer-paced) or after the robot's telegram
    /// arrived (robot-paced).
    pub latency: Percentiles,
    pub period: Percentiles,
    pub exec: Percentiles,
    /// Answer latency: the robot's telegram arrived → the answer was sent (robot-paced
    /// links; empty otherwise).
    pub answer: Percentiles,
    /// CPU time of the loop thread, % of one core over the run.
    pub cpu_percent: f64,
    pub overruns: u64,
    pub stale_events: u64,
    pub sensor_errors: u64,
    pub max_stale_cycles: u64,
    pub robot_silent_ms: f64,
    pub log_rows: u64,
    /// Rows the recorder dropped because its ring was full (the writer fell behind).
    pub log_rows_dropped: u64,
    /// A crash of the process loses at most this many rows (the recorder's ring).
    pub log_max_rows_lost_on_crash: u32,
    pub final_mode: Mode,
}

#[derive(Debug, thiserror::Error)]
pub enum CellError {
    #[error("robot link: {0}")]
    Robot(String),
    #[error("sensor: {0}")]
    Sensor(String),
    #[error(transparent)]
    Log(#[from] LogError),
    /// The loop ended in an error, and the log could not be finished either.
    #[error("{cause}; and the log could not be finished: {log}")]
    LogNotClosed {
        cause: Box<CellError>,
        log: LogError,
    },
    #[error("cell configuration: {0}")]
    Config(String),
    #[error("real time refused and rt.require = true: {0}")]
    RealtimeRefused(String),
}

/// Column names of a log row for `N` joints.
pub fn log_columns<const N: usize>() -> Vec<String> {
    let mut c: Vec<String> = ["cycle", "t", "dt", "mode", "stepped", "sample_present"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    for n in ["fx", "fy", "fz", "tx", "ty", "tz", "seq", "sample_t"] {
        c.push(format!("sensor_{n}"));
    }
    for pre in ["q", "qd"] {
        for i in 1..=N {
            c.push(format!("{pre}{i}"));
        }
    }
    c.push("state_t".into());
    for pre in ["cmd_q", "cmd_qd"] {
        for i in 1..=N {
            c.push(format!("{pre}{i}"));
        }
    }
    for n in [
        "feed_speed",
        "x_c",
        "f_t_ref",
        "f_n_ref",
        "s",
        "f_t",
        "f_n",
        "f_b",
        "tau_t",
        "tau_n",
        "tau_b",
        "done",
    ] {
        c.push(n.into());
    }
    for d in DIAG_NAMES {
        c.push(format!("diag_{d}"));
    }
    c.push("latency_ns".into());
    c.push("exec_ns".into());
    c.push("answer_ns".into());
    c
}

/// The timing columns at the end of a row (`latency_ns`, `exec_ns`, `answer_ns`): not
/// outputs of the controller.
pub const TIMING_COLUMNS: usize = 3;

/// Row width for `N` joints.
pub const fn row_len(n: usize) -> usize {
    6 + 8 + 2 * n + 1 + 2 * n + 12 + DIAG + TIMING_COLUMNS
}

/// Writes a row: the cycle's input and output (allocation-free).
#[allow(clippy::too_many_arguments)]
pub fn fill_row<const N: usize>(
    row: &mut [f64],
    cycle: u64,
    mode: Mode,
    stepped: bool,
    input: &CycleInput<N>,
    out: &CycleOutput<N>,
    latency_ns: u64,
    exec_ns: u64,
    answer_ns: u64,
) {
    let mut k = 0;
    let mut put = |v: f64| {
        row[k] = v;
        k += 1;
    };
    put(cycle as f64);
    put(input.t);
    put(input.dt);
    put(mode as i32 as f64);
    put(if stepped { 1.0 } else { 0.0 });
    put(if input.sample.is_some() { 1.0 } else { 0.0 });
    let s = input.sample.unwrap_or(WrenchSample {
        force: Default::default(),
        torque: Default::default(),
        seq: 0,
        t: 0.0,
    });
    for i in 0..3 {
        put(s.force[i]);
    }
    for i in 0..3 {
        put(s.torque[i]);
    }
    put(s.seq as f64);
    put(s.t);
    let state = &input.state;
    for i in 0..N {
        put(state.q[i]);
    }
    for i in 0..N {
        put(state.qd[i]);
    }
    put(state.t);
    for v in [&out.command.q, &out.command.qd] {
        for i in 0..N {
            put(v[i]);
        }
    }
    let c = &out.controller;
    for v in [c.feed_speed, c.x_c, c.f_t_ref, c.f_n_ref, out.s] {
        put(v);
    }
    for v in out.wrench.force.iter().chain(out.wrench.torque.iter()) {
        put(*v);
    }
    put(if out.done { 1.0 } else { 0.0 });
    for v in diag_values(out) {
        put(v);
    }
    put(latency_ns as f64);
    put(exec_ns as f64);
    put(answer_ns as f64);
}

/// Runs the cell until the path is done, the cycle limit, a fault, or `stop`; then ends the
/// sensor stream, restores normal scheduling and closes the recorder ([`Recorder::close`]),
/// whichever way the loop ended. A log that cannot be finished is an error
/// ([`CellError::Log`], or [`CellError::LogNotClosed`] beside the loop's own error).
pub fn run_cell<const N: usize, S, R, C>(
    sensor: &mut S,
    robot: &mut R,
    ctrl: &mut C,
    cfg: &LoopConfig,
    mut recorder: Option<&mut Recorder>,
    stop: &AtomicBool,
) -> Result<RunReport, CellError>
where
    S: CellSensor,
    R: CellRobot<N>,
    C: CycleStep<N>,
{
    let res = run_linked(sensor, robot, ctrl, cfg, recorder.as_deref_mut(), stop);
    let Some(r) = recorder else {
        return res;
    };
    match (res, r.close()) {
        (Ok(mut rep), Ok(())) => {
            rep.log_rows = r.rows();
            rep.log_rows_dropped = r.dropped();
            rep.log_max_rows_lost_on_crash = r.max_rows_lost_on_crash();
            Ok(rep)
        }
        (Ok(_), Err(log)) => Err(CellError::Log(log)),
        (Err(e), Ok(())) => Err(e),
        // the loop's error was the log's own: the close says the same again
        (Err(e @ CellError::Log(_)), Err(_)) => Err(e),
        (Err(e), Err(log)) => Err(CellError::LogNotClosed {
            cause: Box::new(e),
            log,
        }),
    }
}

/// [`run_cell`] short of the recorder's close: starts the sensor stream and real time, runs
/// the loop, and ends both again however the loop ended.
fn run_linked<const N: usize, S, R, C>(
    sensor: &mut S,
    robot: &mut R,
    ctrl: &mut C,
    cfg: &LoopConfig,
    recorder: Option<&mut Recorder>,
    stop: &AtomicBool,
) -> Result<RunReport, CellError>
where
    S: CellSensor,
    R: CellRobot<N>,
    C: CycleStep<N>,
{
    let c = Checker::new("run");
    let config = |e: SpecError| CellError::Config(e.to_string());
    cfg.watchdogs.validate(&c).map_err(config)?;
    c.range("period_s", cfg.period_s, 1e-4, 0.1)
        .map_err(config)?;
    cfg.rt.validate(&c, cfg.period_s).map_err(config)?;
    sensor
        .begin()
        .map_err(|e| CellError::Sensor(e.to_string()))?;
    let granted = rt::apply(&cfg.rt);
    let res = if cfg.rt.require && !granted.complete() {
        Err(CellError::RealtimeRefused(granted.warnings.join("; ")))
    } else {
        cycle_loop(sensor, robot, ctrl, cfg, recorder, stop, &granted)
    };
    let _ = sensor.end();
    if granted.fifo {
        rt::restore_normal_scheduling();
    }
    res
}

/// The loop itself, from the first robot state to the last cycle: pace → read → supervise →
/// update → write → record, each a stage of [`Loop`].
fn cycle_loop<const N: usize, S, R, C>(
    sensor: &mut S,
    robot: &mut R,
    ctrl: &mut C,
    cfg: &LoopConfig,
    mut recorder: Option<&mut Recorder>,
    stop: &AtomicBool,
    granted: &RtGranted,
) -> Result<RunReport, CellError>
where
    S: CellSensor,
    R: CellRobot<N>,
    C: CycleStep<N>,
{
    let mut row = vec![0.0; row_len(N)];
    debug_assert_eq!(log_columns::<N>().len(), row.len());
    let mut lp = Loop::start(robot, cfg)?;
    while let Some(latency_ns) = lp.pace(robot)? {
        let Some(input) = lp.read(sensor, robot)? else {
            break;
        };
        lp.supervise(stop, &input);
        let stepped = lp.mode.steps();
        let out = lp.update(ctrl, &input, stepped);
        robot
            .write_command(&out.command)
            .map_err(|e| CellError::Robot(e.to_string()))?;
        let (exec_ns, answer_ns) = lp.time(robot);
        if let Some(r) = recorder.as_deref_mut() {
            fill_row(
                &mut row, lp.cycles, lp.mode, stepped, &input, &out, latency_ns, exec_ns, answer_ns,
            );
            r.write(&row)?;
        }
        lp.prev = out;
        if lp.finished() {
            break;
        }
    }
    // (the shut-down, RDT stop and the recorder's close, is the callers')
    Ok(lp.report(cfg, granted))
}

/// The loop's state between cycles.
struct Loop<const N: usize> {
    dt: f64,
    late_budget: Duration,
    stale_periods: u64,
    stop_ramp_s: f64,
    max_cycles: Option<u64>,
    robot_clocked: bool,
    /// The first telegram was already waited for.
    first: bool,
    timer: DeadlineTimer,
    timing: CycleTiming,
    start: Instant,
    cpu0: u64,
    wall0: u64,
    wake: u64,
    t: f64,
    mode: Mode,
    mode_t0: f64,
    reason: Option<EndReason>,
    /// The joint velocity a safe stop ramps down from.
    hold_qd: SVector<f64, N>,
    prev: CycleOutput<N>,
    cycles: u64,
    run_cycles: u64,
    start_cycles: u64,
    stale: u64,
    max_stale: u64,
    stale_events: u64,
    sensor_errors: u64,
    robot_silent: Duration,
}

impl Mode {
    /// The controller steps in this mode.
    fn steps(self) -> bool {
        matches!(self, Mode::Run | Mode::Hold | Mode::Retract)
    }
}

impl<const N: usize> Loop<N> {
    /// Start stage: the robot's first state (a robot-clocked link's first telegram within
    /// 2 s), the initial hold, the clocks. With a sensor the loop holds the start posture
    /// until its first sample arrives: the stream only starts now (RDT start), and the robot
    /// may have queued telegrams while the controller was being built.
    fn start<R: CellRobot<N>>(robot: &mut R, cfg: &LoopConfig) -> Result<Self, CellError> {
        let wd = &cfg.watchdogs;
        let dt = cfg.period_s;
        let period = Duration::from_secs_f64(dt);
        let margin = Duration::from_nanos(cfg.rt.margin_ns());
        robot.set_wait(cfg.rt.wait, margin, period);
        let robot_clocked = robot.robot_clocked();
        if robot_clocked
            && !robot
                .wait_cycle(Duration::from_secs(2))
                .map_err(|e| CellError::Robot(e.to_string()))?
        {
            return Err(CellError::Robot(
                "no telegram from the robot within 2 s of start".into(),
            ));
        }
        let state0 = robot
            .read_state()
            .map_err(|e| CellError::Robot(e.to_string()))?;
        Ok(Self {
            dt,
            late_budget: Duration::from_secs_f64(wd.robot_late_budget_ms * 1e-3),
            stale_periods: u64::from(wd.sensor_stale_periods),
            stop_ramp_s: wd.stop_ramp_s,
            max_cycles: cfg.max_cycles,
            robot_clocked,
            first: robot_clocked,
            timer: DeadlineTimer::with_wait(period, cfg.rt.wait, margin),
            timing: CycleTiming::new(),
            start: Instant::now(),
            cpu0: rt::thread_cpu_ns(),
            wall0: rt::monotonic_ns(),
            wake: 0,
            t: 0.0,
            mode: if cfg.sensor_watchdog {
                Mode::Start
            } else {
                Mode::Run
            },
            mode_t0: 0.0,
            reason: None,
            hold_qd: SVector::zeros(),
            prev: CycleOutput::hold(state0.q, Isometry3::identity()),
            cycles: 0,
            run_cycles: 0,
            start_cycles: 0,
            stale: 0,
            max_stale: 0,
            stale_events: 0,
            sensor_errors: 0,
            robot_silent: Duration::ZERO,
        })
    }

    /// Pace stage: the robot's next telegram (robot-clocked) or the next deadline; the
    /// wake-up latency, or `None` when the robot is late past its budget (commanding stops:
    /// the robot is not there to answer).
    fn pace<R: CellRobot<N>>(&mut self, robot: &mut R) -> Result<Option<u64>, CellError> {
        let latency_ns = if self.robot_clocked {
            if !self.first {
                let ok = robot
                    .wait_cycle(self.late_budget)
                    .map_err(|e| CellError::Robot(e.to_string()))?;
                if !ok {
                    self.robot_silent = robot.silent_for().unwrap_or(self.late_budget);
                    self.end_now(EndReason::RobotLate);
                    return Ok(None);
                }
            }
            self.first = false;
            robot.wake_latency_ns()
        } else {
            self.timer.wait()
        };
        self.wake = rt::monotonic_ns();
        self.timing.record_wake(latency_ns, self.wake);
        self.t = self.start.elapsed().as_secs_f64();
        self.cycles += 1;
        Ok(Some(latency_ns))
    }

    /// Read stage: the sensor once (an error counts and reads as no sample), the robot's
    /// silence, the robot state; `None` when a timer-paced robot is silent past its budget.
    fn read<S: CellSensor, R: CellRobot<N>>(
        &mut self,
        sensor: &mut S,
        robot: &mut R,
    ) -> Result<Option<CycleInput<N>>, CellError> {
        let sample = match sensor.poll() {
            Ok(s) => s,
            Err(_) => {
                self.sensor_errors += 1;
                None
            }
        };
        if sample.is_some() {
            self.stale = 0;
        } else {
            self.stale += 1;
        }
        self.max_stale = self.max_stale.max(self.stale);
        if let Some(s) = robot.silent_for() {
            if s > self.late_budget && !self.robot_clocked {
                self.robot_silent = s;
                self.end_now(EndReason::RobotLate);
                return Ok(None);
            }
        }
        let state = robot
            .read_state()
            .map_err(|e| CellError::Robot(e.to_string()))?;
        Ok(Some(CycleInput {
            t: self.t,
            dt: self.dt,
            sample,
            state,
        }))
    }

    /// Supervise stage: an interrupt starts the safe stop; the start phase ends with the
    /// stream's first sample (or, without one within the stale window, the run: nothing moved,
    /// nothing to retract).
    fn supervise(&mut self, stop: &AtomicBool, input: &CycleInput<N>) {
        if stop.load(Ordering::Relaxed) && self.reason.is_none() {
            self.safe_stop(EndReason::Interrupted, self.prev.command.qd);
        }
        if self.mode == Mode::Start {
            if input.sample.is_some() {
                self.mode = Mode::Run;
            } else {
                self.start_cycles += 1;
                if self.stale > self.stale_periods {
                    self.stale_events += 1;
                    self.end_now(EndReason::SensorStale);
                }
            }
        }
    }

    /// Update stage: the controller's one step while it runs (its monitor's state sets the
    /// mode; a completed safety reaction or the path's end starts the safe stop); otherwise
    /// the loop's own hold or ramp of the last command.
    fn update<C: CycleStep<N>>(
        &mut self,
        ctrl: &mut C,
        input: &CycleInput<N>,
        stepped: bool,
    ) -> CycleOutput<N> {
        if stepped {
            self.run_cycles += 1;
            let o = *ctrl.step(input);
            self.react(&o);
            return o;
        }
        let (q, qd) = match self.mode {
            Mode::SafeStop => {
                let k = if self.stop_ramp_s > 0.0 {
                    (1.0 - (self.t - self.mode_t0) / self.stop_ramp_s).max(0.0)
                } else {
                    0.0
                };
                let qd = self.hold_qd * k;
                if k == 0.0 {
                    self.mode = Mode::Stopped;
                }
                (self.prev.command.q + qd * self.dt, qd)
            }
            _ => (self.prev.command.q, SVector::zeros()),
        };
        CycleOutput {
            command: JointCommand { q, qd },
            ..self.prev
        }
    }

    /// The mode from the controller's monitor, and the end of its reaction or of the path.
    fn react(&mut self, o: &CycleOutput<N>) {
        if o.safety == SafetyState::StaleRetract && self.prev.safety != SafetyState::StaleRetract {
            self.stale_events += 1;
        }
        if self.reason.is_some() {
            return;
        }
        self.mode = match o.safety {
            SafetyState::Normal => Mode::Run,
            SafetyState::Hold => Mode::Hold,
            _ => Mode::Retract,
        };
        let c = &o.controller;
        if o.safety != SafetyState::Normal && c.feed_speed == 0.0 && c.x_c_rate == 0.0 {
            let why = if o.safety == SafetyState::StaleRetract {
                EndReason::SensorStale
            } else {
                EndReason::SafetyFault
            };
            self.safe_stop(why, o.command.qd);
        } else if o.done {
            self.safe_stop(EndReason::PathDone, o.command.qd);
        }
    }

    /// Ramp the joint velocity `qd` down to a stop, for `why`.
    fn safe_stop(&mut self, why: EndReason, qd: SVector<f64, N>) {
        self.reason = Some(why);
        self.mode = Mode::SafeStop;
        self.mode_t0 = self.t;
        self.hold_qd = qd;
    }

    /// Stop at once, for `why`.
    fn end_now(&mut self, why: EndReason) {
        self.reason = Some(why);
        self.mode = Mode::Stopped;
    }

    /// The cycle's execution time and the robot's answer latency, ns, recorded.
    fn time<R: CellRobot<N>>(&mut self, robot: &R) -> (u64, u64) {
        let exec_ns = rt::monotonic_ns().saturating_sub(self.wake);
        self.timing.record_exec(exec_ns);
        let answer_ns = robot.answer_latency_ns();
        if answer_ns > 0 {
            self.timing.record_answer(answer_ns);
        }
        (exec_ns, answer_ns)
    }

    /// End check: stopped, or the cycle limit (counted from the end of the start phase)
    /// starts the safe stop.
    fn finished(&mut self) -> bool {
        if self.mode == Mode::Stopped {
            return true;
        }
        if self
            .max_cycles
            .is_some_and(|m| self.cycles - self.start_cycles >= m)
            && self.reason.is_none()
        {
            self.safe_stop(EndReason::CycleLimit, self.prev.command.qd);
        }
        false
    }

    /// What the run did.
    fn report(&self, cfg: &LoopConfig, granted: &RtGranted) -> RunReport {
        let cpu_percent = 100.0 * (rt::thread_cpu_ns() - self.cpu0) as f64
            / (rt::monotonic_ns() - self.wall0).max(1) as f64;
        RunReport {
            reason: self.reason.unwrap_or(EndReason::CycleLimit),
            cycles: self.cycles,
            run_cycles: self.run_cycles,
            seconds: self.start.elapsed().as_secs_f64(),
            granted: granted.clone(),
            wait: cfg.rt.wait,
            spin_margin_us: cfg.rt.spin_margin_us,
            latency: self.timing.latency_us(),
            period: self.timing.period_us(),
            exec: self.timing.exec_us(),
            answer: self.timing.answer_us(),
            cpu_percent,
            overruns: self.timer.overruns,
            stale_events: self.stale_events,
            sensor_errors: self.sensor_errors,
            max_stale_cycles: self.max_stale,
            robot_silent_ms: self.robot_silent.as_secs_f64() * 1e3,
            // filled in by run_cell once the recorder is closed
            log_rows: 0,
            log_rows_dropped: 0,
            log_max_rows_lost_on_crash: 0,
            final_mode: self.mode,
        }
    }
}
