//! Registering the real rail: where the programmed path lies in the robot's world frame.
//!
//! The controller's path is laid as the simulator lays it (from the robot model's home tool
//! point, along world x). On a real cell the blade lies wherever it was clamped. The user
//! measures two points of the real edge with the robot — the tool-centre point with the cutter
//! touching the edge at its start, and again at a point at least [`MIN_CHORD_M`] further
//! along — and gives them in `[rail.registration]`. [`register`] finds the rigid motion that
//! takes the programmed edge start onto the first point and the programmed chord of the same
//! length onto the measured one (the smallest rotation doing so, about the axis normal to
//! both chords), and [`PlacedPath`] lays any [`TaskPath`] there. Without a registration the
//! motion is the identity and every sample is bit-identical to the unplaced path.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use railmill_control::path::{PathSample, TaskPath};
use serde::{Deserialize, Serialize};

/// Shortest accepted distance between the two registration points, m (a shorter chord makes
/// the direction too sensitive to the touch-off error: 0.1 mm at 100 mm is 0.06°).
pub const MIN_CHORD_M: f64 = 0.1;
/// Largest accepted turn of the measured chord away from the programmed one, degrees. A real
/// blade clamped on the cell's fixture lies within a few degrees of the program; more means
/// the points were mistyped or taken in another frame.
pub const MAX_TURN_DEG: f64 = 20.0;

/// `[rail.registration]`: two measured points of the real edge in the robot's world frame
/// (the linear track's frame: x along the track, z up), metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Registration {
    /// Tool-centre point with the cutter touching the edge at its start (s = 0 of the edge).
    pub edge_start_m: [f64; 3],
    /// Tool-centre point touching the edge further along (≥ 0.1 m from the start).
    pub edge_point_m: [f64; 3],
}

/// A registration that cannot be used, naming the key and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RegistrationError {
    #[error("rail.registration.{key} = {value:?} must be three finite numbers (m)")]
    NotFinite { key: &'static str, value: [f64; 3] },
    #[error(
        "rail.registration: the two points are {chord_m:.4} m apart; allowed {MIN_CHORD_M}..={max_m:.3} m (the edge's length from its start)"
    )]
    Chord { chord_m: f64, max_m: f64 },
    #[error(
        "rail.registration: the measured edge turns {turn_deg:.2}° from the programmed one (allowed ≤ {MAX_TURN_DEG}°); check that both points are in the robot's world frame, in metres"
    )]
    Turn { turn_deg: f64 },
}

/// The rigid motion taking the programmed edge onto the measured one. `edge_s0` is the arc
/// length on `path` where the edge starts (after the free-space approach).
pub fn register<P: TaskPath>(
    path: &P,
    edge_s0: f64,
    reg: &Registration,
) -> Result<Isometry3<f64>, RegistrationError> {
    let finite = |key, v: [f64; 3]| {
        if v.iter().all(|x| x.is_finite()) {
            Ok(Vector3::from(v))
        } else {
            Err(RegistrationError::NotFinite { key, value: v })
        }
    };
    let a = finite("edge_start_m", reg.edge_start_m)?;
    let b = finite("edge_point_m", reg.edge_point_m)?;
    let chord = b - a;
    let d = chord.norm();
    let max_m = (path.length() - edge_s0).max(0.0);
    if !(MIN_CHORD_M..=max_m).contains(&d) {
        return Err(RegistrationError::Chord { chord_m: d, max_m });
    }
    let p0 = path.sample(edge_s0).p;
    // the programmed point at the same arc length: on a curved edge the chord of the same
    // length, which is what the two touch-offs measure
    let p1 = path.sample(edge_s0 + d).p;
    let nominal = p1 - p0;
    let rot = UnitQuaternion::rotation_between(&nominal, &chord)
        .ok_or(RegistrationError::Turn { turn_deg: 180.0 })?;
    let turn_deg = rot.angle().to_degrees();
    if turn_deg > MAX_TURN_DEG {
        return Err(RegistrationError::Turn { turn_deg });
    }
    // x ↦ R·(x − p0) + a
    let t = a - rot * p0;
    Ok(Isometry3::from_parts(Translation3::from(t), rot))
}

/// A task path laid in the world by a rigid motion (the registration). Allocation-free.
#[derive(Debug, Clone)]
pub struct PlacedPath<P> {
    inner: P,
    placement: Option<Isometry3<f64>>,
}

impl<P: TaskPath> PlacedPath<P> {
    /// The path where it was programmed (no motion applied: samples bit-identical).
    pub fn unplaced(inner: P) -> Self {
        Self {
            inner,
            placement: None,
        }
    }
    /// The path moved by `placement`.
    pub fn placed(inner: P, placement: Isometry3<f64>) -> Self {
        Self {
            inner,
            placement: Some(placement),
        }
    }
    /// The motion applied (`None`: none).
    pub fn placement(&self) -> Option<&Isometry3<f64>> {
        self.placement.as_ref()
    }
}

impl<P: TaskPath> TaskPath for PlacedPath<P> {
    fn length(&self) -> f64 {
        self.inner.length()
    }
    fn sample(&self, s: f64) -> PathSample {
        let x = self.inner.sample(s);
        let Some(m) = &self.placement else {
            return x;
        };
        let r = &m.rotation;
        PathSample {
            p: r * x.p + m.translation.vector,
            t: r * x.t,
            n: r * x.n,
            b: r * x.b,
            ..x
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight edge along x from `p0`, or (radius > 0) an arc curving toward +y.
    #[derive(Clone)]
    struct Edge {
        p0: Vector3<f64>,
        radius: f64,
        len: f64,
    }
    impl TaskPath for Edge {
        fn length(&self) -> f64 {
            self.len
        }
        fn sample(&self, s: f64) -> PathSample {
            let (p, t) = if self.radius > 0.0 {
                let a = s / self.radius;
                (
                    Vector3::new(self.radius * a.sin(), self.radius * (1.0 - a.cos()), 0.0),
                    Vector3::new(a.cos(), a.sin(), 0.0),
                )
            } else {
                (Vector3::new(s, 0.0, 0.0), Vector3::x())
            };
            let n = Vector3::z().cross(&t); // horizontal, left of the feed
            PathSample {
                p: self.p0 + p,
                t,
                n,
                b: t.cross(&n),
                f_t_ref: 30.0 + s,
                f_n_ref: 60.0,
            }
        }
    }

    fn edge(radius: f64) -> Edge {
        Edge {
            p0: Vector3::new(1.2, -0.3, 0.9),
            radius,
            len: 2.0,
        }
    }

    fn truth() -> Isometry3<f64> {
        // 3° of yaw, 0.4° of pitch about the horizontal normal of the chord, and an offset
        let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 3f64.to_radians())
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.4f64.to_radians());
        Isometry3::from_parts(Translation3::new(0.012, -0.034, 0.002), r)
    }

    fn measured(path: &Edge, s0: f64, d: f64, m: &Isometry3<f64>) -> Registration {
        let at = |s: f64| {
            let p = path.sample(s).p;
            let q = m.rotation * p + m.translation.vector;
            [q.x, q.y, q.z]
        };
        Registration {
            edge_start_m: at(s0),
            edge_point_m: at(s0 + d),
        }
    }

    #[test]
    fn unplaced_path_is_bit_identical() {
        let e = edge(180.0);
        let p = PlacedPath::unplaced(e.clone());
        for s in [0.0, 0.3, 1.7, 2.0] {
            assert_eq!(p.sample(s), e.sample(s));
        }
        assert_eq!(p.length(), e.length());
    }

    #[test]
    fn two_touch_offs_recover_a_yawed_pitched_and_shifted_rail() {
        for radius in [0.0, 180.0] {
            let e = edge(radius);
            let s0 = 0.05; // the approach before the edge starts
            let m_true = truth();
            // touch-offs: the edge start and 0.8 m further on the real (moved) edge
            let reg = measured(&e, s0, 0.8, &m_true);
            let m = register(&e, s0, &reg).unwrap();
            let placed = PlacedPath::placed(e.clone(), m);
            for s in [0.0, s0, 0.4, 0.85, 1.5, 2.0] {
                let got = placed.sample(s);
                let x = e.sample(s);
                let want_p = m_true.rotation * x.p + m_true.translation.vector;
                let err = (got.p - want_p).norm();
                // exact for the rotation about an axis normal to the chord (this one, up to
                // the 0.4° pitch being about y rather than about the chord's normal: a
                // rotation about the chord itself is not observable from two points)
                assert!(err < 2e-6, "r {radius} s {s}: {err} m");
                assert!((got.t - m_true.rotation * x.t).norm() < 1e-5);
                assert!((got.t.cross(&got.n) - got.b).norm() < 1e-12);
                assert!((got.n.norm() - 1.0).abs() < 1e-12);
                assert_eq!((got.f_t_ref, got.f_n_ref), (x.f_t_ref, x.f_n_ref));
            }
            // the measured points themselves are met exactly
            let a = placed.sample(s0).p;
            assert!((a - Vector3::from(reg.edge_start_m)).norm() < 1e-12);
        }
    }

    #[test]
    fn identity_touch_offs_give_the_identity() {
        let e = edge(180.0);
        let reg = measured(&e, 0.05, 0.5, &Isometry3::identity());
        let m = register(&e, 0.05, &reg).unwrap();
        assert!(m.rotation.angle() < 1e-12);
        assert!(m.translation.vector.norm() < 1e-12);
    }

    #[test]
    fn bad_registrations_are_named_errors() {
        let e = edge(0.0);
        let good = measured(&e, 0.05, 0.5, &truth());
        let mut nan = good.clone();
        nan.edge_point_m[1] = f64::NAN;
        let msg = register(&e, 0.05, &nan).unwrap_err().to_string();
        assert!(msg.contains("rail.registration.edge_point_m"), "{msg}");
        let mut short = good.clone();
        short.edge_point_m = [
            good.edge_start_m[0] + 0.05,
            good.edge_start_m[1],
            good.edge_start_m[2],
        ];
        let msg = register(&e, 0.05, &short).unwrap_err().to_string();
        assert!(
            msg.contains("0.0500 m apart") && msg.contains("0.1..="),
            "{msg}"
        );
        // the second point measured along y instead of x: a 90° turn
        let mut turned = good.clone();
        turned.edge_point_m = [
            good.edge_start_m[0],
            good.edge_start_m[1] + 0.5,
            good.edge_start_m[2],
        ];
        let msg = register(&e, 0.05, &turned).unwrap_err().to_string();
        assert!(msg.contains("turns 9") && msg.contains("≤ 20°"), "{msg}");
        // longer than the edge
        let mut long = good.clone();
        long.edge_point_m[0] += 5.0;
        assert!(matches!(
            register(&e, 0.05, &long),
            Err(RegistrationError::Chord { .. })
        ));
    }

    #[test]
    fn placed_sampling_does_not_allocate() {
        let e = edge(180.0);
        let m = register(&e, 0.05, &measured(&e, 0.05, 0.5, &truth())).unwrap();
        let p = PlacedPath::placed(e, m);
        let mut acc = 0.0;
        assert_no_alloc::assert_no_alloc(|| {
            for i in 0..100 {
                acc += p.sample(i as f64 * 0.02).p.x;
            }
        });
        assert!(acc.is_finite());
    }
}
