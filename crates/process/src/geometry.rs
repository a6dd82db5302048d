//! The switch blade's top edge as a curve in the world frame, with its cross-section.
//!
//! Coordinates: the pass coordinate `s` (m, 0 at the pass start) and the blade coordinate
//! σ = s + blade_start (m, 0 at the blade tip). `s` is the arc length of the edge's plan view;
//! the 3-D arc length differs from it by less than 3·10⁻⁴ (the lowering slope is < 0.025).
//!
//! Cross-section (in the plane normal to the tangent t): the machined side face leaves the
//! edge corner downward, leaning `side_lean` from vertical toward the outside (+y side); the
//! top face leaves it at the included angle α from the side face, toward the head. The
//! in-material normal n is the bisector of the wedge, b = t × n. In (n, b) coordinates the
//! side face is at b > 0, the top face at b < 0; the top face ends at width w (the head's far
//! side), so no material lies at b < −w·sin(α/2).

use nalgebra::Vector3;

use crate::config::{BladeConfig, NormalConvention, PassConfig, PlacementConfig};
use crate::error::ProcessError;

/// The local cross-section of the blade at an arc length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrossSection {
    /// Top width w, m (0 before the tip).
    pub width: f64,
    /// Lowering of the blade top below the stock-rail top, m.
    pub lowering: f64,
    /// Included angle of the edge wedge, rad.
    pub included_angle: f64,
    /// Lean of the machined side face from vertical, rad.
    pub side_lean: f64,
}

/// The edge at an arc length, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeFrame {
    /// Pass coordinate, m.
    pub s: f64,
    /// Blade coordinate (from the tip), m.
    pub sigma: f64,
    /// The nominal edge corner, m.
    pub point: Vector3<f64>,
    /// Unit tangent (feed direction).
    pub t: Vector3<f64>,
    /// Unit in-material normal (bisector of the wedge, into the material).
    pub n: Vector3<f64>,
    /// Unit binormal b = t × n.
    pub b: Vector3<f64>,
    pub section: CrossSection,
}

/// The rail edge model (immutable).
#[derive(Debug, Clone, PartialEq)]
pub struct RailEdge {
    slope: f64,
    sigma1: f64,
    sigma2: f64,
    w1: f64,
    quad: f64,
    w_head: f64,
    low_amp: f64,
    low_scale: f64,
    angle_tip: f64,
    angle_head: f64,
    lean: f64,
    radius: f64,
    origin: Vector3<f64>,
    blade_start: f64,
    length: f64,
    horizontal: bool,
}

impl RailEdge {
    pub fn new(blade: &BladeConfig, pass: &PassConfig, placement: &PlacementConfig) -> Self {
        let slope = blade.taper_slope_mm_per_m * 1.0e-3;
        let sigma1 = blade.taper_end_m;
        let sigma2 = blade.head_start_m;
        let w1 = slope * sigma1;
        let w_head = blade.head_width_mm * 1.0e-3;
        let d = sigma2 - sigma1;
        let quad = if d > 0.0 {
            (w_head - w1 - slope * d) / (d * d)
        } else {
            0.0
        };
        Self {
            slope,
            sigma1,
            sigma2,
            w1,
            quad,
            w_head,
            low_amp: blade.lowering_amp_mm * 1.0e-3,
            low_scale: blade.lowering_scale_mm * 1.0e-3,
            angle_tip: blade.angle_tip_deg.to_radians(),
            angle_head: blade.angle_head_deg.to_radians(),
            lean: blade.side_lean_deg.to_radians(),
            radius: blade.lead_radius_m,
            origin: Vector3::from(placement.origin_m),
            blade_start: pass.blade_start_mm * 1.0e-3,
            length: pass.length_mm * 1.0e-3,
            horizontal: placement.normal == NormalConvention::Horizontal,
        }
    }

    /// Pass length, m.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Blade coordinate at pass coordinate s, m.
    #[inline]
    pub fn sigma(&self, s: f64) -> f64 {
        s + self.blade_start
    }

    /// Top width w(σ) and dw/dσ.
    #[inline]
    fn width_sigma(&self, sigma: f64) -> (f64, f64) {
        if sigma <= 0.0 {
            (0.0, 0.0)
        } else if sigma <= self.sigma1 {
            (self.slope * sigma, self.slope)
        } else if sigma < self.sigma2 {
            let x = sigma - self.sigma1;
            (
                self.w1 + self.slope * x + self.quad * x * x,
                self.slope + 2.0 * self.quad * x,
            )
        } else {
            (self.w_head, 0.0)
        }
    }

    /// The cross-section at pass coordinate s (any s; before the tip the width is 0).
    pub fn section(&self, s: f64) -> CrossSection {
        let (w, _) = self.width_sigma(self.sigma(s));
        self.section_of_width(w)
    }

    #[inline]
    fn section_of_width(&self, w: f64) -> CrossSection {
        let f = (w / self.w_head).clamp(0.0, 1.0);
        CrossSection {
            width: w,
            lowering: self.low_amp * (-w / self.low_scale).exp(),
            included_angle: self.angle_tip + (self.angle_head - self.angle_tip) * f,
            side_lean: self.lean,
        }
    }

    /// Plan view at σ: position (x, y) and the heading's (cos, sin) (the heading is −σ/R about
    /// +z: the curve bends toward −y).
    #[inline]
    fn plan(&self, sigma: f64) -> (f64, f64, f64, f64) {
        if self.radius == 0.0 {
            (sigma, 0.0, 1.0, 0.0)
        } else {
            let (sp, cp) = (sigma / self.radius).sin_cos();
            (self.radius * sp, -self.radius * (1.0 - cp), cp, -sp)
        }
    }

    /// The edge frame at pass coordinate s. Defined for every finite s (the curve is
    /// extended smoothly beyond the pass); allocation-free. Use [`RailEdge::frame_checked`]
    /// for user input.
    #[inline]
    pub fn frame_at(&self, s: f64) -> EdgeFrame {
        let sigma = self.sigma(s);
        let (w, dw) = self.width_sigma(sigma);
        let section = self.section_of_width(w);
        let (x, y, ch, sh) = self.plan(sigma);
        let point = self.origin + Vector3::new(x, y, -section.lowering);
        // dz/dσ = −dh/dσ = (h/λ)·dw/dσ
        let dz = section.lowering / self.low_scale * dw;
        let th = Vector3::new(ch, sh, 0.0);
        let y_out = Vector3::new(-sh, ch, 0.0); // ẑ × th: horizontal, toward the machined (outer) side
        if self.horizontal {
            // the section turned about the plan tangent: t horizontal (the lowering's slope, at
            // most 0.025 and with a kink at the blade tip, is left out of the frame so that the
            // cutter axis b = ẑ stays fixed along the pass), n = ẑ × t, b = t × n = ẑ
            return EdgeFrame {
                s,
                sigma,
                point,
                t: th,
                n: y_out,
                b: Vector3::z(),
                section,
            };
        }
        let t = (th + Vector3::new(0.0, 0.0, dz)).normalize();
        let n = {
            let e_y = (y_out - t * y_out.dot(&t)).normalize();
            let e_z = t.cross(&e_y);
            let theta_side = -std::f64::consts::FRAC_PI_2 + section.side_lean;
            let theta_n = theta_side - 0.5 * section.included_angle;
            let (sn, cn) = theta_n.sin_cos();
            (e_y * cn + e_z * sn).normalize()
        };
        let b = t.cross(&n);
        EdgeFrame {
            s,
            sigma,
            point,
            t,
            n,
            b,
            section,
        }
    }

    /// The edge frame at s, or an error when s is outside the pass.
    pub fn frame_checked(&self, s: f64) -> Result<EdgeFrame, ProcessError> {
        if !(s.is_finite() && (-1.0e-12..=self.length + 1.0e-12).contains(&s)) {
            return Err(ProcessError::OutOfPass {
                s_mm: s * 1.0e3,
                length_mm: self.length * 1.0e3,
            });
        }
        Ok(self.frame_at(s))
    }

    /// The pass coordinate of the edge point nearest to `p`, by Newton iteration from
    /// `guess` (allocation-free; the plan curvature is small so 3 iterations suffice).
    pub fn project(&self, p: &Vector3<f64>, guess: f64) -> f64 {
        self.project_frame(p, guess).0
    }

    /// [`RailEdge::project`] with the frame at the returned s (the last Newton evaluation: it
    /// stops once the correction is below 1 nm, so the frame is not evaluated twice there).
    pub fn project_frame(&self, p: &Vector3<f64>, guess: f64) -> (f64, EdgeFrame) {
        let mut s = if guess.is_finite() { guess } else { 0.0 };
        for _ in 0..4 {
            let f = self.frame_at(s);
            let ds = (p - f.point).dot(&f.t);
            if ds.abs() < 1.0e-9 {
                return (s, f);
            }
            s += ds;
        }
        (s, self.frame_at(s))
    }
}

/// Local material surface depth ξ (m, along n from the nominal corner) at binormal coordinate
/// `b` of an intact wedge whose real corner sits at ξ = −e, with a triangular burr fin of
/// height `hb` (above the corner) and root thickness `tb` (where its flanks meet the wedge
/// faces) on the corner. `f64::INFINITY` where there is no
/// material at that b.
#[inline]
pub fn surface_depth(b: f64, e: f64, section: &CrossSection, hb: f64, tb: f64) -> f64 {
    let half = 0.5 * section.included_angle;
    surface_depth_cot(b, e, section, hb, tb, 1.0 / half.tan(), half.sin())
}

/// [`surface_depth`] with cot(α/2) and sin(α/2) given (the engagement computes them once for
/// all its slices instead of a tangent per slice).
#[inline]
pub fn surface_depth_cot(
    b: f64,
    e: f64,
    section: &CrossSection,
    hb: f64,
    tb: f64,
    cot_half: f64,
    sin_half: f64,
) -> f64 {
    let wedge = if section.width <= 0.0 || b < -section.width * sin_half {
        f64::INFINITY
    } else {
        -e + b.abs() * cot_half
    };
    // the fin's flanks run from its tip (b = 0, ξ = −e − hb) down to the wedge faces at
    // |b| = tb/2, so the outline is continuous in b; the fin stands on the section, so on the
    // top face's side it ends where the top face ends (a thin tip carries a narrow fin)
    let fin = if hb > 0.0
        && tb > 0.0
        && b.abs() < 0.5 * tb
        && b >= -section.width * sin_half
        && section.width > 0.0
    {
        let foot = -e + 0.5 * tb * cot_half;
        -e - hb + (b.abs() / (0.5 * tb)) * (foot + e + hb)
    } else {
        f64::INFINITY
    };
    wedge.min(fin)
}
