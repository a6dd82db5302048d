//! railmill-control: the FDAFC controller, the baseline controllers, signal conditioning and
//! the safety monitor. Depends on `railmill-robot` only, so it can be embedded in any cell
//! software. Nothing here allocates, locks, does I/O or reads a clock inside a control cycle.

pub mod hw;
pub mod path;
