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
//! * Sensor stale for more than `sensor_stale_periods` cycles: **hold** the feed (the joint
//!   motion continues unchanged, the controller is not fed stale force), **ramp** it to zero,
//!   **retract** along the controller's out-of-material direction, stop, report. Fresh samples
//!   during the hold resume normal control (counted).
//! * Robot telegrams late past `robot_late_budget_ms`: stop commanding, report.
//! * SIGINT/SIGTERM (the `stop` flag): finish the cycle, ramp the motion to a safe stop, hold,
//!   send RDT stop, close the recorder (it is closed on every end: [`run_cell`]).
//!
//! Everything is allocated before the first cycle; the loop body does not allocate (tested
//! with a counting allocator in `tests/it/loop_faults.rs`).

use crate::recorder::{LogError, Recorder};
use crate::rt::{
    self, CycleTiming, DeadlineTimer, Percentiles, RtGranted, RtOptions, WaitStrategy,
};
use nalgebra::SVector;
use railmill_control::hw::{ForceTorqueSource, JointCommand, JointState, RobotLink, WrenchSample};
use railmill_core::SpecError;
use railmill_core::spec::Checker;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Number of controller diagnostic slots in a log row.
pub const DIAG: usize = 8;

/// What one control cycle produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleResult<const N: usize> {
    pub command: JointCommand<N>,
    pub feed_speed: f64,
    pub x_c: f64,
    pub f_t_ref: f64,
    pub f_n_ref: f64,
    pub s: f64,
    /// Conditioned contact-frame wrench [f_t, f_n, f_b, τ_t, τ_n, τ_b].
    pub wrench_contact: [f64; 6],
    pub done: bool,
    pub diag: [f64; DIAG],
}

/// The controller as the cell sees it (the adapter of `railmill_control::ControlCycle`
/// implements this in the CLI; tests use small ones).
pub trait CellController<const N: usize> {
    fn step(
        &mut self,
        t: f64,
        dt: f64,
        sample: Option<&WrenchSample>,
        state: &JointState<N>,
    ) -> CycleResult<N>;
    /// One read → update → write: poll `sensor`, read `robot`, step, write the command. The
    /// default is railmill-control's one loop body, `railmill_control::run_step`, over
    /// [`CellController::step`]; the adapter of railmill-control's `ControlCycle` runs
    /// `railmill_control::run_cycle` (the same body, the same one the simulator runs).
    /// `sensor` and `robot` are the loop's views of the hardware (they record what was read
    /// for the supervisor and the log).
    fn run_cycle<S: ForceTorqueSource, R: RobotLink<N>>(
        &mut self,
        sensor: &mut S,
        robot: &mut R,
        t: f64,
        dt: f64,
    ) -> Result<CycleResult<N>, CellError>
    where
        Self: Sized,
    {
        Ok(railmill_control::run_step(
            &mut Stepping(self),
            sensor,
            robot,
            t,
            dt,
        )?)
    }
    /// Joint velocity that moves the tool out of the material at 1 m/s (used to retract).
    fn retract_direction(&mut self, state: &JointState<N>) -> SVector<f64, N>;
    /// Names of the diagnostic slots.
    fn diag_names(&self) -> [&'static str; DIAG];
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

/// Any [`RobotLink`] paced by the loop's own timer.
pub struct Timed<R>(pub R);
impl<const N: usize, R: RobotLink<N>> RobotLink<N> for Timed<R> {
    type Error = R::Error;
    fn read_state(&mut self) -> Result<JointState<N>, R::Error> {
        self.0.read_state()
    }
    fn write_command(&mut self, cmd: &JointCommand<N>) -> Result<(), R::Error> {
        self.0.write_command(cmd)
    }
}
impl<const N: usize, R: RobotLink<N>> CellRobot<N> for Timed<R> {}

/// No sensor at all (robot-link bring-up).
pub struct NoSensor;
impl ForceTorqueSource for NoSensor {
    type Error = std::convert::Infallible;
    fn poll(&mut self) -> Result<Option<WrenchSample>, Self::Error> {
        Ok(None)
    }
}
impl CellSensor for NoSensor {}

/// Any [`ForceTorqueSource`] with nothing to start or stop.
pub struct Plain<S>(pub S);
impl<S: ForceTorqueSource> ForceTorqueSource for Plain<S> {
    type Error = S::Error;
    fn poll(&mut self) -> Result<Option<WrenchSample>, S::Error> {
        self.0.poll()
    }
}
impl<S: ForceTorqueSource> CellSensor for Plain<S> {}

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

/// The sample the loop polled this cycle, as the sensor the control cycle reads: the
/// supervisor has to see whether a sample came (staleness) before it decides who commands,
/// so the loop polls the hardware once and hands the result on.
struct Polled(Option<WrenchSample>);
impl ForceTorqueSource for Polled {
    type Error = std::convert::Infallible;
    fn poll(&mut self) -> Result<Option<WrenchSample>, Self::Error> {
        Ok(self.0.take())
    }
}

/// The loop's view of the robot inside a control cycle: forwards both calls, keeps the
/// state that was read.
struct RobotTap<'a, R, const N: usize> {
    inner: &'a mut R,
    state: Option<JointState<N>>,
}
impl<const N: usize, R: RobotLink<N>> RobotLink<N> for RobotTap<'_, R, N> {
    type Error = R::Error;
    fn read_state(&mut self) -> Result<JointState<N>, R::Error> {
        let s = self.inner.read_state()?;
        self.state = Some(s);
        Ok(s)
    }
    fn write_command(&mut self, cmd: &JointCommand<N>) -> Result<(), R::Error> {
        self.inner.write_command(cmd)
    }
}

/// Watchdog thresholds and fault reactions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Watchdogs {
    /// Cycles without a new sensor sample before the sensor counts as stale (a 100 Hz
    /// sensor in a 1 kHz loop is normally 10 cycles old at worst).
    pub sensor_stale_periods: u32,
    /// Hold the feed this long before ramping it down, s.
    pub hold_s: f64,
    /// Ramp the feed to zero over this long, s.
    pub ramp_s: f64,
    /// Retract this far out of the material, m.
    pub retract_m: f64,
    /// At this speed, m/s.
    pub retract_speed_m_s: f64,
    /// Robot silent for longer than this: stop commanding, ms.
    pub robot_late_budget_ms: f64,
    /// Safe stop on SIGINT/SIGTERM or at the end of the path: ramp the motion down over, s.
    pub stop_ramp_s: f64,
}

impl Default for Watchdogs {
    fn default() -> Self {
        Self {
            sensor_stale_periods: 30,
            hold_s: 0.05,
            ramp_s: 0.25,
            retract_m: 0.002,
            retract_speed_m_s: 0.01,
            robot_late_budget_ms: 20.0,
            stop_ramp_s: 0.1,
        }
    }
}

impl Watchdogs {
    /// Range checks; the error names the key, the value and the allowed range.
    pub fn validate(&self, c: &Checker) -> Result<(), SpecError> {
        let w = "watchdogs.";
        let k = |key: &str| format!("{w}{key}");
        c.range_int(
            &k("sensor_stale_periods"),
            self.sensor_stale_periods,
            1,
            100_000,
        )?;
        c.range(&k("hold_s"), self.hold_s, 0.0, 10.0)?;
        c.range(&k("ramp_s"), self.ramp_s, 0.0, 10.0)?;
        c.range(&k("retract_m"), self.retract_m, 0.0, 0.1)?;
        c.range(&k("retract_speed_m_s"), self.retract_speed_m_s, 1e-4, 0.5)?;
        c.range(
            &k("robot_late_budget_ms"),
            self.robot_late_budget_ms,
            0.1,
            10_000.0,
        )?;
        c.range(&k("stop_ramp_s"), self.stop_ramp_s, 0.0, 10.0)?;
        Ok(())
    }
}

/// Supervisor mode (recorded per cycle as its code).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Mode {
    Run = 0,
    Hold = 1,
    Ramp = 2,
    Retract = 3,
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
    /// Stale sensor: held, ramped, retracted.
    SensorStale,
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
    pub stale_recovered: u64,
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

impl From<railmill_control::CycleError> for CellError {
    fn from(e: railmill_control::CycleError) -> Self {
        match e {
            railmill_control::CycleError::Sensor(e) => CellError::Sensor(e.to_string()),
            railmill_control::CycleError::Robot(e) => CellError::Robot(e.to_string()),
        }
    }
}

/// A [`CellController`] seen as railmill-control's [`railmill_control::CycleStep`], so the
/// default `run_cycle` is the one loop body.
struct Stepping<'a, C>(&'a mut C);

impl<const N: usize, C: CellController<N>> railmill_control::CycleStep<N> for Stepping<'_, C> {
    type Out = CycleResult<N>;
    fn step_cycle(
        &mut self,
        t: f64,
        dt: f64,
        sample: Option<&WrenchSample>,
        state: &JointState<N>,
    ) -> CycleResult<N> {
        self.0.step(t, dt, sample, state)
    }
    fn command_of(out: &CycleResult<N>) -> &JointCommand<N> {
        &out.command
    }
}

/// Column names of a log row for `N` joints and the controller's diagnostic names.
pub fn log_columns<const N: usize>(diag: &[&'static str; DIAG]) -> Vec<String> {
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
    for d in diag {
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

/// Writes a row (allocation-free).
#[allow(clippy::too_many_arguments)]
pub fn fill_row<const N: usize>(
    row: &mut [f64],
    cycle: u64,
    t: f64,
    dt: f64,
    mode: Mode,
    stepped: bool,
    sample: Option<&WrenchSample>,
    state: &JointState<N>,
    out: &CycleResult<N>,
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
    put(t);
    put(dt);
    put(mode as i32 as f64);
    put(if stepped { 1.0 } else { 0.0 });
    put(if sample.is_some() { 1.0 } else { 0.0 });
    let s = sample.copied().unwrap_or(WrenchSample {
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
    for v in [out.feed_speed, out.x_c, out.f_t_ref, out.f_n_ref, out.s] {
        put(v);
    }
    for v in out.wrench_contact {
        put(v);
    }
    put(if out.done { 1.0 } else { 0.0 });
    for v in out.diag {
        put(v);
    }
    put(latency_ns as f64);
    put(exec_ns as f64);
    put(answer_ns as f64);
}

fn hold_result<const N: usize>(
    q: SVector<f64, N>,
    qd: SVector<f64, N>,
    prev: &CycleResult<N>,
) -> CycleResult<N> {
    CycleResult {
        command: JointCommand { q, qd },
        ..*prev
    }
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
    C: CellController<N>,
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
    C: CellController<N>,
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

/// The loop itself, from the first robot state to the last cycle.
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
    C: CellController<N>,
{
    let wd = &cfg.watchdogs;
    let dt = cfg.period_s;
    let period = Duration::from_secs_f64(dt);
    let late_budget = Duration::from_secs_f64(wd.robot_late_budget_ms * 1e-3);
    let diag_names = ctrl.diag_names();
    let mut row = vec![0.0; row_len(N)];
    debug_assert_eq!(log_columns::<N>(&diag_names).len(), row.len());
    let mut timing = CycleTiming::new();
    let margin = Duration::from_nanos(cfg.rt.margin_ns());
    robot.set_wait(cfg.rt.wait, margin, period);
    // first robot state: the initial hold position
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
    let mut prev = CycleResult {
        command: JointCommand::hold(state0.q),
        feed_speed: 0.0,
        x_c: 0.0,
        f_t_ref: 0.0,
        f_n_ref: 0.0,
        s: 0.0,
        wrench_contact: [0.0; 6],
        done: false,
        diag: [0.0; DIAG],
    };
    let mut timer = DeadlineTimer::with_wait(period, cfg.rt.wait, margin);
    let start = Instant::now();
    let (cpu0, wall0) = (rt::thread_cpu_ns(), rt::monotonic_ns());
    // With a sensor, hold the start posture until its first sample arrives: the stream only
    // starts now (RDT start above), and the robot may have queued telegrams while the
    // controller was being built; a controller whose first cycles see no sample would count
    // them as a stale sensor.
    let mut mode = if cfg.sensor_watchdog {
        Mode::Start
    } else {
        Mode::Run
    };
    let mut start_cycles: u64 = 0;
    let mut reason: Option<EndReason> = None;
    let mut mode_t0 = 0.0;
    let mut stale: u64 = 0;
    let mut max_stale: u64 = 0;
    let mut stale_events = 0;
    let mut recovered = 0;
    let mut sensor_errors = 0;
    let mut retracted = 0.0;
    let mut hold_qd = SVector::<f64, N>::zeros();
    let mut cycles: u64 = 0;
    let mut run_cycles: u64 = 0;
    let mut robot_silent = Duration::ZERO;
    let mut first = robot_clocked; // the first telegram was already waited for
    loop {
        // ---- pace
        let latency_ns = if robot_clocked {
            if !first {
                let ok = robot
                    .wait_cycle(late_budget)
                    .map_err(|e| CellError::Robot(e.to_string()))?;
                if !ok {
                    robot_silent = robot.silent_for().unwrap_or(late_budget);
                    reason = Some(EndReason::RobotLate);
                    mode = Mode::Stopped;
                    break; // stop commanding: the robot is not there to answer
                }
            }
            first = false;
            robot.wake_latency_ns()
        } else {
            timer.wait()
        };
        let wake = rt::monotonic_ns();
        timing.record_wake(latency_ns, wake);
        let t = start.elapsed().as_secs_f64();
        cycles += 1;

        // ---- read (the sensor once; the robot state inside the control cycle when it runs)
        let sample = match sensor.poll() {
            Ok(s) => s,
            Err(_) => {
                sensor_errors += 1;
                None
            }
        };
        if sample.is_some() {
            stale = 0;
        } else {
            stale += 1;
        }
        max_stale = max_stale.max(stale);
        if let Some(s) = robot.silent_for() {
            if s > late_budget && !robot_clocked {
                robot_silent = s;
                reason = Some(EndReason::RobotLate);
                mode = Mode::Stopped;
                break;
            }
        }

        // ---- supervise
        let interrupted = stop.load(Ordering::Relaxed);
        if interrupted && reason.is_none() {
            reason = Some(EndReason::Interrupted);
            mode = Mode::SafeStop;
            mode_t0 = t;
            hold_qd = prev.command.qd;
        }
        if cfg.sensor_watchdog && mode == Mode::Run && stale > u64::from(wd.sensor_stale_periods) {
            stale_events += 1;
            mode = Mode::Hold;
            mode_t0 = t;
            hold_qd = prev.command.qd;
        }
        if mode == Mode::Hold && stale == 0 {
            recovered += 1;
            mode = Mode::Run;
        }
        if mode == Mode::Start {
            if sample.is_some() {
                mode = Mode::Run;
            } else {
                start_cycles += 1;
                if stale > u64::from(wd.sensor_stale_periods) {
                    // never started: nothing moved, nothing to retract
                    stale_events += 1;
                    reason = Some(EndReason::SensorStale);
                    mode = Mode::Stopped;
                }
            }
        }
        let stepped = mode == Mode::Run;
        // ---- update + write
        let (out, state) = if stepped {
            // the controller's own read → update → write (railmill_control::run_cycle for
            // the paper's controllers)
            run_cycles += 1;
            let mut tap = RobotTap {
                inner: &mut *robot,
                state: None,
            };
            let o = ctrl.run_cycle(&mut Polled(sample), &mut tap, t, dt)?;
            let state = tap.state.ok_or_else(|| {
                CellError::Robot("the control cycle did not read the robot state".into())
            })?;
            if o.done && reason.is_none() {
                reason = Some(EndReason::PathDone);
                mode = Mode::SafeStop;
                mode_t0 = t;
                hold_qd = o.command.qd;
            }
            (o, state)
        } else {
            let state = robot
                .read_state()
                .map_err(|e| CellError::Robot(e.to_string()))?;
            let o = match mode {
                Mode::Hold => {
                    if t - mode_t0 >= wd.hold_s {
                        mode = Mode::Ramp;
                        mode_t0 = t;
                    }
                    hold_result(prev.command.q + hold_qd * dt, hold_qd, &prev)
                }
                Mode::Ramp | Mode::SafeStop => {
                    let span = if mode == Mode::Ramp {
                        wd.ramp_s
                    } else {
                        wd.stop_ramp_s
                    };
                    let k = if span > 0.0 {
                        (1.0 - (t - mode_t0) / span).max(0.0)
                    } else {
                        0.0
                    };
                    let qd = hold_qd * k;
                    if k == 0.0 {
                        if mode == Mode::Ramp {
                            mode = Mode::Retract;
                            retracted = 0.0;
                        } else {
                            mode = Mode::Stopped;
                        }
                    }
                    hold_result(prev.command.q + qd * dt, qd, &prev)
                }
                Mode::Retract => {
                    let step = (wd.retract_speed_m_s * dt)
                        .min(wd.retract_m - retracted)
                        .max(0.0);
                    let dir = ctrl.retract_direction(&state);
                    retracted += step;
                    if retracted >= wd.retract_m - 1e-12 {
                        reason = reason.or(Some(EndReason::SensorStale));
                        mode = Mode::Stopped;
                    }
                    hold_result(
                        prev.command.q + dir * step,
                        dir * wd.retract_speed_m_s,
                        &prev,
                    )
                }
                Mode::Run | Mode::Stopped | Mode::Start => {
                    hold_result(prev.command.q, SVector::zeros(), &prev)
                }
            };
            robot
                .write_command(&o.command)
                .map_err(|e| CellError::Robot(e.to_string()))?;
            (o, state)
        };
        let exec_ns = rt::monotonic_ns().saturating_sub(wake);
        timing.record_exec(exec_ns);
        let answer_ns = robot.answer_latency_ns();
        if answer_ns > 0 {
            timing.record_answer(answer_ns);
        }
        if let Some(r) = recorder.as_deref_mut() {
            fill_row(
                &mut row,
                cycles,
                t,
                dt,
                mode,
                stepped,
                sample.as_ref(),
                &state,
                &out,
                latency_ns,
                exec_ns,
                answer_ns,
            );
            r.write(&row)?;
        }
        prev = out;
        if mode == Mode::Stopped {
            break;
        }
        if cfg.max_cycles.is_some_and(|m| cycles - start_cycles >= m) && reason.is_none() {
            reason = Some(EndReason::CycleLimit);
            mode = Mode::SafeStop;
            mode_t0 = t;
            hold_qd = prev.command.qd;
        }
    }
    // (the shut-down, RDT stop and the recorder's close, is the callers')
    let cpu_percent =
        100.0 * (rt::thread_cpu_ns() - cpu0) as f64 / (rt::monotonic_ns() - wall0).max(1) as f64;
    Ok(RunReport {
        reason: reason.unwrap_or(EndReason::CycleLimit),
        cycles,
        run_cycles,
        seconds: start.elapsed().as_secs_f64(),
        granted: granted.clone(),
        wait: cfg.rt.wait,
        spin_margin_us: cfg.rt.spin_margin_us,
        latency: timing.latency_us(),
        period: timing.period_us(),
        exec: timing.exec_us(),
        answer: timing.answer_us(),
        cpu_percent,
        overruns: timer.overruns,
        stale_events,
        stale_recovered: recovered,
        sensor_errors,
        max_stale_cycles: max_stale,
        robot_silent_ms: robot_silent.as_secs_f64() * 1e3,
        // filled in by run_cell once the recorder is closed
        log_rows: 0,
        log_rows_dropped: 0,
        log_max_rows_lost_on_crash: 0,
        final_mode: mode,
    })
}
