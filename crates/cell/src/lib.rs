//! railmill-cell: the real milling cell. The real-time loop, the ATI Net F/T RDT force-sensor
//! driver, the KUKA RSI robot driver, the protocol emulators (the other side of both), the
//! watchdogs and fault reactions, the cycle recorder and offline replay.
//!
//! Depends on `railmill-control` for the hardware traits and the control cycle; the
//! simulated plant (`railmill-sim`) is wired in by the CLI through [`emulator::EmulatedPlant`].

// Index loops over joints and axes read like the math they implement.
#![allow(clippy::needless_range_loop)]

pub mod assemble;
pub mod cell;
pub mod config;
pub mod emulator;
pub mod hold;
pub mod mcap_log;
pub mod netft;
pub mod rdt;
pub mod recorder;
pub mod registration;
pub mod replay;
pub mod rsi;
pub mod rsi_driver;
pub mod rt;
pub mod rt_bench;
pub mod rt_check;
pub mod signals;
pub mod xml;

#[cfg(test)]
#[global_allocator]
static ALLOC: assert_no_alloc::AllocDisabler = assert_no_alloc::AllocDisabler;
