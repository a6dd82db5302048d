//! The tests that span modules (the closed loop, the cycle, the guarded approach), their test
//! plants, and the tests of `fdafc.rs` and `params.rs`, whose code is kept apart from them.

mod cell;
mod closed_loop;
mod closed_loop_tools;
mod cycle;
mod guarded_approach;
mod normal_loop;
mod params;
pub(crate) mod plant;
mod stiffness_estimator;
