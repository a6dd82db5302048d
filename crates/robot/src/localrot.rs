//! A joint's local rotation R_i (joint frame i in frame i−1) applied to vectors and inertia
//! tensors without forming the matrix. For a DH joint R = Rx(α) Rz(θ): Rz costs 4
//! multiplications per vector, and Rx(α) for α = 0, ±90° is a swap and a sign flip, so `R v`
//! costs 4 multiplications instead of the 9 of a general 3×3 product. The dynamics loops pick
//! the implementation per joint with [`with_local_rot!`], which hoists the choice out of the
//! arithmetic (each arm is a separately compiled copy of the loop body).

use nalgebra::{Matrix3, Vector3};

pub(crate) trait LocalRot {
    /// R v.
    fn rot(&self, v: &Vector3<f64>) -> Vector3<f64>;
    /// Rᵀ v.
    fn rot_t(&self, v: &Vector3<f64>) -> Vector3<f64>;
    /// R I Rᵀ for a symmetric I (the result is exactly symmetric).
    fn rot_sym(&self, i: &Matrix3<f64>) -> Matrix3<f64>;
    /// v × p for the joint's local origin p (`RobotWorkspace::p_loc`), using the zero component
    /// a DH origin has: p = (a, −sin α·d, cos α·d) has p_y = 0 for α = 0 and p_z = 0 for
    /// α = ±90° (exactly: the twist is stored exactly, see `model::JointFrame::classify`).
    fn v_cross_p(&self, v: &Vector3<f64>, p: &Vector3<f64>) -> Vector3<f64>;
    /// p × v (as [`LocalRot::v_cross_p`]).
    #[inline(always)]
    fn p_cross_v(&self, p: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        -self.v_cross_p(v, p)
    }
}

/// Rx(α) Rz(θ) with (cos θ, sin θ) = (c, s) (a prismatic joint has c = 1, s = 0). `T` selects
/// α: 0 → 0, 1 → +90°, 2 → −90°, 3 → general (cos α, sin α) = (ca, sa).
#[derive(Clone, Copy, Debug)]
pub(crate) struct DhRot<const T: u8> {
    pub c: f64,
    pub s: f64,
    pub ca: f64,
    pub sa: f64,
}

/// A general local rotation matrix.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FullRot(pub Matrix3<f64>);

/// Symmetric 3×3 from its six entries.
#[inline(always)]
fn sym(xx: f64, yy: f64, zz: f64, xy: f64, xz: f64, yz: f64) -> Matrix3<f64> {
    Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
}

impl<const T: u8> LocalRot for DhRot<T> {
    #[inline(always)]
    fn v_cross_p(&self, v: &Vector3<f64>, p: &Vector3<f64>) -> Vector3<f64> {
        match T {
            // p_y = 0.
            0 => Vector3::new(v.y * p.z, v.z * p.x - v.x * p.z, -v.y * p.x),
            // p_z = 0.
            1 | 2 => Vector3::new(-v.z * p.y, v.z * p.x, v.x * p.y - v.y * p.x),
            _ => v.cross(p),
        }
    }
    #[inline(always)]
    fn rot(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let (c, s) = (self.c, self.s);
        let (ux, uy, uz) = (c * v.x - s * v.y, s * v.x + c * v.y, v.z);
        match T {
            0 => Vector3::new(ux, uy, uz),
            1 => Vector3::new(ux, -uz, uy),
            2 => Vector3::new(ux, uz, -uy),
            _ => Vector3::new(ux, self.ca * uy - self.sa * uz, self.sa * uy + self.ca * uz),
        }
    }

    #[inline(always)]
    fn rot_t(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let (ux, uy, uz) = match T {
            0 => (v.x, v.y, v.z),
            1 => (v.x, v.z, -v.y),
            2 => (v.x, -v.z, v.y),
            _ => (
                v.x,
                self.ca * v.y + self.sa * v.z,
                self.ca * v.z - self.sa * v.y,
            ),
        };
        let (c, s) = (self.c, self.s);
        Vector3::new(c * ux + s * uy, c * uy - s * ux, uz)
    }

    #[inline(always)]
    fn rot_sym(&self, i: &Matrix3<f64>) -> Matrix3<f64> {
        let (c, s) = (self.c, self.s);
        let (xx, yy, zz) = (i[(0, 0)], i[(1, 1)], i[(2, 2)]);
        let (xy, xz, yz) = (i[(0, 1)], i[(0, 2)], i[(1, 2)]);
        // B = Rz I Rzᵀ.
        let (cc, ss, cs) = (c * c, s * s, c * s);
        let cs_xy2 = 2.0 * cs * xy;
        let bxx = cc * xx - cs_xy2 + ss * yy;
        let byy = ss * xx + cs_xy2 + cc * yy;
        let bxy = cs * (xx - yy) + (cc - ss) * xy;
        let bxz = c * xz - s * yz;
        let byz = s * xz + c * yz;
        let bzz = zz;
        // Rx B Rxᵀ: entry (i, j) is (Rxᵀ eᵢ)ᵀ B (Rxᵀ eⱼ).
        match T {
            0 => sym(bxx, byy, bzz, bxy, bxz, byz),
            // Rxᵀ e_y = −e_z, Rxᵀ e_z = e_y.
            1 => sym(bxx, bzz, byy, -bxz, bxy, -byz),
            // Rxᵀ e_y = e_z, Rxᵀ e_z = −e_y.
            2 => sym(bxx, bzz, byy, bxz, -bxy, -byz),
            _ => {
                // Rxᵀ e_y = (0, ca, −sa), Rxᵀ e_z = (0, sa, ca).
                let (ca, sa) = (self.ca, self.sa);
                let (c2, s2, csa) = (ca * ca, sa * sa, ca * sa);
                sym(
                    bxx,
                    c2 * byy - 2.0 * csa * byz + s2 * bzz,
                    s2 * byy + 2.0 * csa * byz + c2 * bzz,
                    ca * bxy - sa * bxz,
                    sa * bxy + ca * bxz,
                    csa * (byy - bzz) + (c2 - s2) * byz,
                )
            }
        }
    }
}

impl LocalRot for FullRot {
    #[inline(always)]
    fn v_cross_p(&self, v: &Vector3<f64>, p: &Vector3<f64>) -> Vector3<f64> {
        v.cross(p)
    }
    #[inline(always)]
    fn rot(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.0 * v
    }
    #[inline(always)]
    fn rot_t(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.0.tr_mul(v)
    }
    #[inline(always)]
    fn rot_sym(&self, i: &Matrix3<f64>) -> Matrix3<f64> {
        let r = &self.0;
        let a = r * i;
        let e = |p: usize, q: usize| {
            a[(p, 0)] * r[(q, 0)] + a[(p, 1)] * r[(q, 1)] + a[(p, 2)] * r[(q, 2)]
        };
        sym(e(0, 0), e(1, 1), e(2, 2), e(0, 1), e(0, 2), e(1, 2))
    }
}

/// `with_local_rot!(model, ws, i, |r| body)`: runs `body` with `r` bound to joint `i`'s local
/// rotation as a [`LocalRot`] of the concrete type for its frame kind.
macro_rules! with_local_rot {
    ($m:expr, $ws:expr, $i:expr, |$r:ident| $body:expr) => {{
        let (s, c) = $ws.sc[$i];
        match $m.frame[$i] {
            $crate::model::JointFrame::Dh {
                twist: $crate::model::Twist::Zero,
                ..
            } => {
                let $r = $crate::localrot::DhRot::<0> {
                    c,
                    s,
                    ca: 1.0,
                    sa: 0.0,
                };
                $body
            }
            $crate::model::JointFrame::Dh {
                twist: $crate::model::Twist::Pos90,
                ..
            } => {
                let $r = $crate::localrot::DhRot::<1> {
                    c,
                    s,
                    ca: 0.0,
                    sa: 1.0,
                };
                $body
            }
            $crate::model::JointFrame::Dh {
                twist: $crate::model::Twist::Neg90,
                ..
            } => {
                let $r = $crate::localrot::DhRot::<2> {
                    c,
                    s,
                    ca: 0.0,
                    sa: -1.0,
                };
                $body
            }
            $crate::model::JointFrame::Dh {
                twist: $crate::model::Twist::Gen { ca, sa },
                ..
            } => {
                let $r = $crate::localrot::DhRot::<3> { c, s, ca, sa };
                $body
            }
            $crate::model::JointFrame::General => {
                let $r = $crate::localrot::FullRot($ws.r_loc[$i]);
                $body
            }
        }
    }};
}
pub(crate) use with_local_rot;

#[cfg(test)]
mod tests {
    use super::*;

    fn rx(a: f64) -> Matrix3<f64> {
        let (s, c) = a.sin_cos();
        Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
    }
    fn rz(t: f64) -> Matrix3<f64> {
        let (s, c) = t.sin_cos();
        Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
    }

    fn check<R: LocalRot>(r: &R, m: &Matrix3<f64>) {
        let v = Vector3::new(0.3, -1.2, 0.7);
        let i = Matrix3::new(2.0, 0.1, -0.3, 0.1, 1.5, 0.2, -0.3, 0.2, 0.9);
        assert!((r.rot(&v) - m * v).amax() < 1e-14);
        assert!((r.rot_t(&v) - m.transpose() * v).amax() < 1e-14);
        let b = r.rot_sym(&i);
        assert!(
            (b - m * i * m.transpose()).amax() < 1e-14,
            "{b} vs {}",
            m * i * m.transpose()
        );
        assert_eq!(b, b.transpose());
    }

    #[test]
    fn sparse_cross_products_equal_the_general_ones_on_dh_origins() {
        let v = Vector3::new(0.3, -1.2, 0.7);
        let (c, s) = (0.6, 0.8);
        // DH origins (a, −sin α·d, cos α·d) for α = 0, +90°, −90°.
        let (a, d) = (0.15, 0.66);
        let dh = |sa: f64, ca: f64| Vector3::new(a, -sa * d, ca * d);
        let (p0, p1, p2) = (dh(0.0, 1.0), dh(1.0, 0.0), dh(-1.0, 0.0));
        let r0 = DhRot::<0> {
            c,
            s,
            ca: 1.0,
            sa: 0.0,
        };
        let r1 = DhRot::<1> {
            c,
            s,
            ca: 0.0,
            sa: 1.0,
        };
        let r2 = DhRot::<2> {
            c,
            s,
            ca: 0.0,
            sa: -1.0,
        };
        assert_eq!(r0.v_cross_p(&v, &p0), v.cross(&p0));
        assert_eq!(r1.v_cross_p(&v, &p1), v.cross(&p1));
        assert_eq!(r2.v_cross_p(&v, &p2), v.cross(&p2));
        assert_eq!(r1.p_cross_v(&p1, &v), p1.cross(&v));
        let g = DhRot::<3> {
            c,
            s,
            ca: 0.3,
            sa: 0.9,
        };
        let pg = Vector3::new(0.1, 0.2, 0.3);
        assert_eq!(g.v_cross_p(&v, &pg), v.cross(&pg));
        assert_eq!(
            FullRot(Matrix3::identity()).v_cross_p(&v, &pg),
            v.cross(&pg)
        );
    }

    #[test]
    fn structured_rotations_equal_the_matrices() {
        use std::f64::consts::FRAC_PI_2;
        for t in [0.0, 0.4, -2.1, 3.0] {
            let (s, c) = f64::sin_cos(t);
            // Quarter twists: the matrices with the exact 0/±1 entries.
            let exact = |sa: f64| Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -sa, 0.0, sa, 0.0);
            check(
                &DhRot::<0> {
                    c,
                    s,
                    ca: 1.0,
                    sa: 0.0,
                },
                &rz(t),
            );
            check(
                &DhRot::<1> {
                    c,
                    s,
                    ca: 0.0,
                    sa: 1.0,
                },
                &(exact(1.0) * rz(t)),
            );
            check(
                &DhRot::<2> {
                    c,
                    s,
                    ca: 0.0,
                    sa: -1.0,
                },
                &(exact(-1.0) * rz(t)),
            );
            assert!((exact(1.0) - rx(FRAC_PI_2)).amax() < 1e-15);
            assert!((exact(-1.0) - rx(-FRAC_PI_2)).amax() < 1e-15);
            for a in [0.3, -1.0, 2.5] {
                let (sa, ca) = f64::sin_cos(a);
                check(&DhRot::<3> { c, s, ca, sa }, &(rx(a) * rz(t)));
            }
            let m = rx(0.7) * rz(t) * rx(-0.2);
            check(&FullRot(m), &m);
        }
    }
}
