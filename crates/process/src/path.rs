//! The rail as the controller's task path ([`railmill_core::TaskPath`]).
//!
//! [`RailPath`] is the path a cell follows along this crate's rail: the co-simulation
//! contact's nominal tool point and contact frame ([`CosimContact::frame`]) and its desired
//! forces ([`CosimContact::reference`]), with the arc length counted from the start of a
//! free-space approach before the edge (s_path = s_edge + approach; before the edge the rail
//! is continued along its start tangent). The simulator's controller and the real cell's
//! follow this same path. [`MillingProcess`] is a task path too: the full model's nominal
//! tool point and its reference-force table, with no approach.

use std::sync::Arc;

use railmill_core::{PathSample, TaskPath};

use crate::cosim::CosimContact;
use crate::process::MillingProcess;

/// The rail edge as a task path: arc length from the start of the approach.
#[derive(Debug, Clone)]
pub struct RailPath {
    contact: Arc<CosimContact>,
    approach: f64,
}

impl RailPath {
    /// The path along `contact`'s rail after `approach` m of free space (≥ 0).
    pub fn new(contact: Arc<CosimContact>, approach: f64) -> Self {
        Self { contact, approach }
    }

    /// The contact whose rail this path follows.
    pub fn contact(&self) -> &Arc<CosimContact> {
        &self.contact
    }

    /// Free-space approach before the edge, m (s_edge = s_path − approach).
    pub fn approach(&self) -> f64 {
        self.approach
    }
}

impl TaskPath for RailPath {
    fn length(&self) -> f64 {
        self.contact.length() + self.approach
    }

    #[inline]
    fn sample(&self, s: f64) -> PathSample {
        let se = s - self.approach;
        let f = self.contact.frame(se);
        let (f_t_ref, f_n_ref) = self.contact.reference(se);
        PathSample {
            p: f.p,
            t: f.t,
            n: f.n,
            b: f.b,
            f_t_ref,
            f_n_ref,
        }
    }
}

impl TaskPath for MillingProcess {
    fn length(&self) -> f64 {
        MillingProcess::length(self)
    }

    #[inline]
    fn sample(&self, s: f64) -> PathSample {
        self.task_sample(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ProcessConfig;
    use nalgebra::Vector3;

    #[test]
    fn the_path_is_the_contact_shifted_by_the_approach() {
        let cfg = ProcessConfig::preset("paper-sim").unwrap();
        let start = Vector3::new(0.1, 0.2, 0.3);
        let c = Arc::new(CosimContact::placed_at(cfg, start).unwrap());
        let path = RailPath::new(c.clone(), 2e-3);
        assert_eq!(path.length(), c.length() + 2e-3);
        // at the start of the edge, the contact's own frame and references
        let at = path.sample(2e-3);
        let f = c.frame(0.0);
        assert_eq!((at.p, at.t, at.n, at.b), (f.p, f.t, f.n, f.b));
        assert_eq!((at.f_t_ref, at.f_n_ref), c.reference(0.0));
        assert!((at.p - start).norm() < 1e-12);
        // before the edge (the approach): free space, 2 mm back along the rail's continuation
        let before = path.sample(0.0);
        assert_eq!((before.f_t_ref, before.f_n_ref), (0.0, 0.0));
        assert!(((before.p - at.p).norm() - 2e-3).abs() < 2e-5);
        // in the middle of the pass, the references of the engaged edge
        let mid = path.sample(2e-3 + 1.0);
        assert!(mid.f_n_ref > 0.0 && mid.f_t_ref > 0.0);
    }
}
