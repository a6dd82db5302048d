//! The task path the controller follows: the rail edge as the controller needs to know it.
//!
//! One edge sample, [`PathSample`], serves the controller, the rail model and the cell:
//! `railmill-process` implements [`TaskPath`] for its rail, the cell lays a path onto the
//! registered rail, and a user's own software may implement it for any other edge.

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
///
/// Implemented for `&P` and `Arc<P>` of any path `P`, so a path may be shared.
pub trait TaskPath {
    /// Path length, m.
    fn length(&self) -> f64;
    /// The task at arc length `s` (callers keep `0 ≤ s ≤ length()`). Must not allocate.
    fn sample(&self, s: f64) -> PathSample;
}

impl<P: TaskPath + ?Sized> TaskPath for &P {
    #[inline]
    fn length(&self) -> f64 {
        (**self).length()
    }
    #[inline]
    fn sample(&self, s: f64) -> PathSample {
        (**self).sample(s)
    }
}

impl<P: TaskPath + ?Sized> TaskPath for std::sync::Arc<P> {
    #[inline]
    fn length(&self) -> f64 {
        (**self).length()
    }
    #[inline]
    fn sample(&self, s: f64) -> PathSample {
        (**self).sample(s)
    }
}
