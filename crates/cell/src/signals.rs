//! SIGINT/SIGTERM → a stop flag the loop polls once per cycle (it then finishes the cycle,
//! safe-stops, sends RDT stop and flushes the log).

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Registers SIGINT and SIGTERM to set the returned flag.
pub fn stop_on_signals() -> std::io::Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGINT, flag.clone())?;
    signal_hook::flag::register(signal_hook::consts::SIGTERM, flag.clone())?;
    Ok(flag)
}
