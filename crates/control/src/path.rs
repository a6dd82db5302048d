//! The task path the controller follows: the rail edge as the controller needs to know it.
//!
//! `railmill-control` does not know the rail model (that lives in `railmill-process`); whoever
//! builds a cell (the simulator, the real cell, a user's own software) implements [`TaskPath`].

use nalgebra::Vector3;

/// The task at arc length `s` along the edge, in the `world` frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSample {
    /// Nominal tool-centre point on the edge (where the cutter should be with x_c = 0), m.
    pub p: Vector3<f64>,
    /// Unit tangent: the feed direction.
    pub t: Vector3<f64>,
    /// Unit normal into the material.
    pub n: Vector3<f64>,
    /// Unit binormal, b = t × n.
    pub b: Vector3<f64>,
    /// Desired tangential force at the nominal feed, N (f_dt of Eq. 12), ≥ 0.
    pub f_t_ref: f64,
    /// Desired normal force at the nominal feed, N (f_dn of Eq. 14), ≥ 0.
    pub f_n_ref: f64,
}

/// A task path parametrised by arc length.
pub trait TaskPath {
    /// Path length, m.
    fn length(&self) -> f64;
    /// The task at arc length `s` (callers keep `0 ≤ s ≤ length()`). Must not allocate.
    fn sample(&self, s: f64) -> PathSample;
}
