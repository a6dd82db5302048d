//! The workpiece side of the plant: what the plant needs of the rail edge the tool follows,
//! the material the cutter meets there, and the milling contact force.
//!
//! The plant talks to the workpiece only through [`Workpiece`]; the edge frame it reads is
//! railmill-process's [`CosimFrame`] (nominal tool point, tangent, normal, binormal). The
//! scenarios' workpiece is railmill-process's [`railmill_process::CosimContact`] (the
//! co-simulation contact of Section 5.2 on the scenario's rail: a penalty normal contact as
//! in the paper's ADAMS model, and the cutting law of Eq. 11 resisting the feed, so that the
//! feed per tooth, the tangential loop's actuator, sets the tangential force, as Section 4.2
//! assumes).

use railmill_process::CosimFrame;

/// Milling force magnitudes: `f_t` resists the feed, `f_n` pushes the tool out of the
/// material, `f_b` along the binormal (signed), N (railmill-process's type).
pub type MillingForce = railmill_process::CosimForce;

/// What the plant needs of a workpiece. Every method must be allocation-free.
pub trait Workpiece: Send + Sync {
    /// Edge length, m (material exists for 0 ≤ s ≤ length).
    fn length(&self) -> f64;
    /// The edge frame at s; outside [0, length] the edge is continued along its end tangents.
    fn frame(&self, s: f64) -> CosimFrame;
    /// Material to remove beyond the intended surface at s, m (0 where there is no material):
    /// the uncut face lies at x_n = −stock(s) from the nominal tool point along n.
    fn stock(&self, s: f64) -> f64;
    /// The contact force at s for a cutter that is `depth` m into the material (≤ 0: no
    /// contact), moving into it at `depth_rate` m/s, with feed per tooth `fz` m.
    fn force(&self, s: f64, depth: f64, depth_rate: f64, fz: f64) -> MillingForce;
    /// The desired (reference) forces at s at the nominal feed: (f_dt, f_dn), N.
    fn reference(&self, s: f64) -> (f64, f64);
    /// Where the intended finished surface lies along n at s (x_n from the programmed path
    /// point), m: cutting beyond it is overcut. Default: at the programmed point.
    fn intended_surface(&self, _s: f64) -> f64 {
        0.0
    }
}

/// The plant's workpiece: railmill-process's co-simulation contact (Section 5.2) on the
/// scenario's rail.
impl Workpiece for railmill_process::CosimContact {
    fn length(&self) -> f64 {
        railmill_process::CosimContact::length(self)
    }

    #[inline]
    fn frame(&self, s: f64) -> CosimFrame {
        railmill_process::CosimContact::frame(self, s)
    }

    #[inline]
    fn stock(&self, s: f64) -> f64 {
        railmill_process::CosimContact::stock(self, s)
    }

    #[inline]
    fn force(&self, s: f64, depth: f64, depth_rate: f64, fz: f64) -> MillingForce {
        railmill_process::CosimContact::force(self, s, depth, depth_rate, fz)
    }

    fn reference(&self, s: f64) -> (f64, f64) {
        railmill_process::CosimContact::reference(self, s)
    }

    fn intended_surface(&self, s: f64) -> f64 {
        railmill_process::CosimContact::intended_surface(self, s)
    }
}
