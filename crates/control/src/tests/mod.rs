//! The tests that span modules (the closed loop, the cycle, the guarded approach) with their test
//! plants, and the tests of `fdafc.rs` and `params.rs` (kept out of those two long files).

mod cell;
mod closed_loop;
mod closed_loop_tools;
mod cycle;
mod guarded_approach;
mod normal_loop;
mod params;
pub(crate) mod plant;
mod stiffness_estimator;
