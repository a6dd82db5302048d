//! `railmill run|emulate|replay`: the real cell, its protocol emulators, offline replay of a
//! cell log.
//!
//! One file per command (`run.rs`, `emulate.rs`, `replay.rs`); here their arguments and the
//! controller a cell file names, which `run` and `replay` both build.
mod emulate;
mod replay;
mod run;

pub use emulate::emulate;
pub use replay::replay;
pub use run::run;
pub(crate) use run::{Pass, loop_config, pass};

use clap::{Args, Subcommand};
use railmill_cell::assemble::CellRail;
use railmill_cell::hold::HoldController;
use railmill_cell::registration::PlacedPath;
use railmill_control::ControlCycle;
use railmill_process::RailPath;
use railmill_robot::JointVec;
use std::path::PathBuf;

#[derive(Args)]
pub struct RunArgs {
    /// Cell file (TOML) or preset name (`railmill presets list`): loopback-emulators, kuka-netft.
    pub cell: String,
    /// Stop after this many seconds, > 0 (overrides cell.max_seconds).
    #[arg(long, allow_negative_numbers = true)]
    pub seconds: Option<f64>,
    /// Log file (overrides recorder.path; .csv = CSV, else binary).
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Normal scheduling, no memory locking, no pinning (overrides [rt]; rt.wait is kept).
    #[arg(long)]
    pub no_rt: bool,
}

#[derive(Subcommand)]
pub enum EmulateCmd {
    /// ATI Net F/T: RDT (UDP), calibration (TCP) and netftapi2.xml (HTTP).
    FtSensor(FtArgs),
    /// KUKA controller side of RSI moving the simulated cell (no sensor served).
    RobotRsi(RsiArgs),
    /// Both on ONE plant: the robot moves it over RSI, the sensor reads its wrench.
    Cell(CellEmuArgs),
}

#[derive(Args, Clone)]
pub struct FtArgs {
    /// Address to serve on (loopback by default).
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// UDP port of the RDT stream (0 = any free port).
    #[arg(long, default_value_t = 49152, allow_negative_numbers = true)]
    pub rdt_port: u16,
    /// TCP port of the calibration query (0 = any free port).
    #[arg(long, default_value_t = 49151, allow_negative_numbers = true)]
    pub calib_port: u16,
    /// HTTP port of netftapi2.xml (0 = any free port).
    #[arg(long, default_value_t = 8080, allow_negative_numbers = true)]
    pub http_port: u16,
    /// Records per second while streaming, Hz (0 < rate ≤ 10000).
    #[arg(long, default_value_t = 1000.0, allow_negative_numbers = true)]
    pub rate_hz: f64,
    /// Play the sensor columns of a cell log instead of the simulated plant.
    #[arg(long)]
    pub replay: Option<PathBuf>,
    /// A constant force FX,FY,FZ (N, sensor frame) instead of the simulated plant.
    #[arg(
        long,
        value_delimiter = ',',
        conflicts_with = "replay",
        allow_hyphen_values = true
    )]
    pub force: Option<Vec<f64>>,
    /// The simulated cell whose sensor is served (railmill scenario preset or file): the
    /// plant stands at the robot's home posture, advanced in real time every `--cycle-ms`.
    #[arg(long, default_value = "paper-sim", conflicts_with_all = ["replay", "force"])]
    pub scenario: String,
    /// Period the plant is advanced with, ms, 0.5..=100 (its control period in the scenario).
    #[arg(
        long,
        default_value_t = 4.0,
        allow_negative_numbers = true,
        conflicts_with_all = ["replay", "force"]
    )]
    pub cycle_ms: f64,
    /// Stop after this many seconds, 0 < s ≤ 1e6 (default: until SIGINT/SIGTERM).
    #[arg(long, allow_negative_numbers = true)]
    pub seconds: Option<f64>,
}

#[derive(Args, Clone)]
pub struct RsiArgs {
    /// The robot's own socket.
    #[arg(long, default_value = "127.0.0.1:0")]
    pub bind: String,
    /// Where the PC (railmill run) listens: the robot's IP_NUMBER:PORT.
    #[arg(long, default_value = "127.0.0.1:49001")]
    pub sensor: String,
    /// Interpolation cycle, ms (0.5..=100).
    #[arg(long, default_value_t = 4.0, allow_negative_numbers = true)]
    pub cycle_ms: f64,
    /// Late or invalid answers tolerated before RSI breaks off.
    #[arg(long, default_value_t = 100, allow_negative_numbers = true)]
    pub timeout_packets: u64,
    /// The simulated cell the robot moves (railmill scenario preset or file): its robot
    /// model, rail edge, plant and sensor; run with the interpolation cycle as the control
    /// period (sub-steps scaled to keep the scenario's physics step).
    #[arg(long, default_value = "paper-sim")]
    pub scenario: String,
    /// Stop after this many seconds, 0 < s ≤ 1e6 (default: until SIGINT/SIGTERM, or until
    /// RSI breaks off).
    #[arg(long, allow_negative_numbers = true)]
    pub seconds: Option<f64>,
}

#[derive(Args, Clone)]
pub struct CellEmuArgs {
    #[command(flatten)]
    pub rsi: RsiArgs,
    /// Address the Net F/T sensor is served on.
    #[arg(long, default_value = "127.0.0.1")]
    pub ft_host: String,
    /// UDP port of the RDT stream (0 = any free port).
    #[arg(long, default_value_t = 49152, allow_negative_numbers = true)]
    pub rdt_port: u16,
    /// TCP port of the calibration query (0 = any free port).
    #[arg(long, default_value_t = 49151, allow_negative_numbers = true)]
    pub calib_port: u16,
    /// HTTP port of netftapi2.xml (0 = any free port).
    #[arg(long, default_value_t = 8080, allow_negative_numbers = true)]
    pub http_port: u16,
    /// RDT records per second while streaming, Hz (0 < rate ≤ 10000).
    #[arg(long, default_value_t = 1000.0, allow_negative_numbers = true)]
    pub rate_hz: f64,
}

#[derive(Args)]
pub struct ReplayArgs {
    /// A cell log (binary or CSV) written by `railmill run`.
    pub log: PathBuf,
}

/// The controller a cell file names, built at the robot's start posture `q0`.
pub(super) enum CellCtrl {
    Hold(Box<HoldController<7>>),
    Cycle(Box<ControlCycle<7, PlacedPath<RailPath>>>),
}

/// Builds the cell's controller at the posture `q0` ([`CellRail::controller`]); the `hold`
/// controller where the cell file has no rail controller.
pub(super) fn build_controller(
    rail: Option<&CellRail>,
    q0: &JointVec<7>,
) -> anyhow::Result<CellCtrl> {
    Ok(match rail {
        None => CellCtrl::Hold(Box::default()),
        Some(rail) => CellCtrl::Cycle(Box::new(rail.controller(q0)?)),
    })
}
