//! The milling process: model (immutable) + state (mutable, preallocated) + one step.
//!
//! (Over 600 lines as one model: the step's stages read most of the model's private fields and
//! the state's, which a split would have to open to the crate.)

use nalgebra::{Isometry3, Vector3};

use crate::config::{LawKind, ProcessConfig};
use crate::error::ProcessError;
use crate::field::Field1D;
use crate::geometry::{EdgeFrame, RailEdge, surface_depth_cot};
use crate::law::{CutForce, CutKinematics, EmpiricalLaw, Engagement, ForceLaw, MechanisticLaw};
use crate::profile::Profile;
use railmill_core::PathSample;

/// What the simulator knows about the tool each physics sub-step (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolState {
    /// Tool pose: the origin is the tool point (on the cutter axis, mid flute length); the
    /// local z axis is the cutter axis (it should be aligned with the edge binormal b).
    pub pose: Isometry3<f64>,
    /// Linear velocity of the tool point, m/s.
    pub velocity: Vector3<f64>,
    /// Spindle speed, rpm (0: the cutter does not turn and cannot cut).
    pub spindle_rpm: f64,
}

/// What one step returns (all Copy; the force is the one the workpiece exerts on the tool).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcessOutput {
    /// The cutter touches material.
    pub in_contact: bool,
    /// Pass coordinate of the tool (projection of the tool point on the edge), m.
    pub s: f64,
    /// Force on the tool, world frame, N.
    pub force_world: Vector3<f64>,
    /// Torque on the tool about the tool point, world frame, N·m.
    pub torque_world: Vector3<f64>,
    /// Force components along (t, n, b) at s, N.
    pub force_tnb: Vector3<f64>,
    /// Feed resistance −F·t, N (≥ 0 in up milling).
    pub f_t: f64,
    /// Normal push-back −F·n, N (≥ 0 in contact).
    pub f_n: f64,
    /// Radial depth of cut a_e (after the edge yielded), m.
    pub a_e: f64,
    /// Axial depth of cut a_p (engaged width along the cutter axis), m.
    pub a_p: f64,
    /// Feed per tooth along t this step, m.
    pub feed_per_tooth: f64,
    /// Elastic yield of the edge (penalty deflection), m.
    pub deflection: f64,
    /// Local stiffness of the normal force against the tool's position along n, N/m: the
    /// cutting stiffness ∂F_n/∂a_e (the solver's secant) in series with the edge yield k_edge;
    /// 0 out of contact. A caller that evaluates the process once per control period can
    /// carry the force to its sub-steps as F + stiffness_n·Δx_n.
    pub stiffness_n: f64,
    /// Geometric interference of the cutter periphery with the intact surface at b = 0
    /// (burr included), m; > 0 means the periphery is inside the material outline.
    pub interference: f64,
    /// Depth of the chamfer cut at s from the real edge corner, m (along n; NaN if uncut).
    pub cut_depth: f64,
    /// Burr height at s, m.
    pub burr_height: f64,
    /// Contact frame at s.
    pub t: Vector3<f64>,
    pub n: Vector3<f64>,
    pub b: Vector3<f64>,
}

impl ProcessOutput {
    fn free(s: f64, f: &EdgeFrame, burr: f64) -> Self {
        Self {
            in_contact: false,
            s,
            force_world: Vector3::zeros(),
            torque_world: Vector3::zeros(),
            force_tnb: Vector3::zeros(),
            f_t: 0.0,
            f_n: 0.0,
            a_e: 0.0,
            a_p: 0.0,
            feed_per_tooth: 0.0,
            deflection: 0.0,
            stiffness_n: 0.0,
            interference: f64::NEG_INFINITY,
            cut_depth: f64::NAN,
            burr_height: burr,
            t: f.t,
            n: f.n,
            b: f.b,
        }
    }
}

/// The random fields and profiles of a process model, for the reduced models built on it
/// ([`crate::CosimContact`]).
pub(crate) struct Fields<'a> {
    pub burr_h: &'a Field1D,
    pub hard: &'a Field1D,
    pub edge_err: &'a Field1D,
    pub edge_knots: &'a Profile,
    pub k_factor: &'a Profile,
}

/// The immutable process model.
#[derive(Debug, Clone)]
pub struct MillingProcess {
    cfg: ProcessConfig,
    edge: RailEdge,
    burr_h: Field1D,
    burr_t: Field1D,
    hard: Field1D,
    edge_err: Field1D,
    edge_knots: Profile,
    k_factor: Profile,
    empirical: EmpiricalLaw,
    mechanistic: MechanisticLaw,
    law: LawKind,
    radius: f64,
    teeth: f64,
    hardness_factor: f64,
    flute_half: f64,
    slices: usize,
    grid: f64,
    ref_ds: f64,
    ref_t: Vec<f64>,
    ref_n: Vec<f64>,
}

/// The mutable state of one pass (preallocated).
#[derive(Debug, Clone)]
pub struct ProcessState {
    /// Simulated time, s.
    pub time: f64,
    /// Spindle angle, rad.
    pub angle: f64,
    /// Last projected s.
    pub s: f64,
    /// Elastic yield of the edge, m.
    pub deflection: f64,
    k_cut_est: f64,
    /// Deepest cut per grid cell from the nominal corner, m (−1 = untouched).
    removed: Vec<f64>,
    was_engaged: bool,
}

impl ProcessState {
    /// Removed depth record (from the nominal corner, m; −1 = untouched), one value per grid cell.
    pub fn removed(&self) -> &[f64] {
        &self.removed
    }
}

const UNTOUCHED: f64 = -1.0;

impl MillingProcess {
    /// Build from a validated configuration.
    pub fn new(cfg: ProcessConfig) -> Result<Self, ProcessError> {
        Self::build(cfg, true)
    }

    /// Build, with or without the nominal reference-force table (which runs the force law
    /// along the whole pass). Without it the model serves only as the source of the rail and
    /// its fields for a reduced model ([`crate::CosimContact::from_config`]) and is dropped.
    pub(crate) fn build(cfg: ProcessConfig, with_reference: bool) -> Result<Self, ProcessError> {
        cfg.validate(&cfg.name.clone())?;
        let edge = RailEdge::new(&cfg.blade, &cfg.pass, &cfg.placement);
        let len = edge.length();
        let (x0, x1) = (-0.05, len + 0.05);
        let b = &cfg.burr;
        let seed = cfg.seed;
        let burr_h = Field1D::gaussian(
            seed,
            1,
            x0,
            x1,
            b.corr_length_mm * 1e-3,
            b.height_mean_mm * 1e-3,
            b.height_sd_mm * 1e-3,
            b.height_min_mm * 1e-3,
            b.height_max_mm * 1e-3,
        );
        let burr_t = Field1D::gaussian(
            seed,
            2,
            x0,
            x1,
            b.corr_length_mm * 1e-3,
            b.root_mean_mm * 1e-3,
            b.root_sd_mm * 1e-3,
            b.root_min_mm * 1e-3,
            b.root_max_mm * 1e-3,
        );
        let hard = Field1D::hard_spots(
            seed,
            3,
            x0,
            x1,
            b.hard_spot_rate_per_m,
            b.hard_spot_length_mm * 1e-3,
            b.hard_spot_factor,
        );
        let ee = &cfg.edge_error;
        let edge_err = if ee.sd_mm > 0.0 {
            let field = match ee.kernel {
                crate::config::FieldKernel::Exponential => Field1D::gaussian,
                crate::config::FieldKernel::Smooth => Field1D::gaussian_smooth,
            };
            field(
                seed,
                4,
                x0,
                x1,
                ee.corr_length_mm * 1e-3,
                0.0,
                ee.sd_mm * 1e-3,
                -4.0 * ee.sd_mm * 1e-3,
                4.0 * ee.sd_mm * 1e-3,
            )
        } else {
            Field1D::constant(0.0)
        };
        let grid = cfg.pass.grid_mm * 1e-3;
        let edge_knots = Profile::from_knots_mm(&cfg.edge_error.knots_mm, 1e-3, 0.0);
        let k_factor = Profile::from_knots_mm(&cfg.contact.k_edge_factor, 1.0, 1.0);
        let mut m = Self {
            edge_knots,
            k_factor,
            empirical: EmpiricalLaw::new(&cfg.empirical, &cfg.cutter),
            mechanistic: MechanisticLaw::new(&cfg.mechanistic, &cfg.cutter),
            law: cfg.cut.law,
            radius: 0.5 * cfg.cutter.diameter_mm * 1e-3,
            teeth: f64::from(cfg.cutter.flutes),
            hardness_factor: cfg.material.hardness_hb / 280.0,
            flute_half: 0.5 * cfg.cutter.flute_length_mm * 1e-3,
            slices: cfg.mechanistic.slices as usize,
            grid,
            ref_ds: (len / 2500.0)
                .clamp(1.0e-4, 0.02)
                .max(if len > 0.5 { 2.0e-3 } else { 0.0 }),
            ref_t: Vec::new(),
            ref_n: Vec::new(),
            edge,
            burr_h,
            burr_t,
            hard,
            edge_err,
            cfg,
        };
        if with_reference {
            m.build_reference();
        }
        Ok(m)
    }

    /// A built-in preset by name.
    pub fn preset(name: &str) -> Result<Self, ProcessError> {
        Self::new(ProcessConfig::preset(name)?)
    }

    /// A preset name or a TOML file.
    pub fn load(name_or_path: &str) -> Result<Self, ProcessError> {
        Self::new(ProcessConfig::load(name_or_path)?)
    }

    pub fn config(&self) -> &ProcessConfig {
        &self.cfg
    }

    pub(crate) fn fields(&self) -> Fields<'_> {
        Fields {
            burr_h: &self.burr_h,
            hard: &self.hard,
            edge_err: &self.edge_err,
            edge_knots: &self.edge_knots,
            k_factor: &self.k_factor,
        }
    }

    pub fn edge(&self) -> &RailEdge {
        &self.edge
    }

    /// Pass length, m.
    pub fn length(&self) -> f64 {
        self.edge.length()
    }

    /// The force law in use.
    pub fn law(&self) -> LawKind {
        self.law
    }

    /// The same model with another force law (the reference forces are recomputed).
    pub fn with_law(mut self, law: LawKind) -> Self {
        self.law = law;
        self.build_reference();
        self
    }

    pub fn empirical_law(&self) -> &EmpiricalLaw {
        &self.empirical
    }

    pub fn mechanistic_law(&self) -> &MechanisticLaw {
        &self.mechanistic
    }

    /// Cutter radius, m.
    pub fn cutter_radius(&self) -> f64 {
        self.radius
    }

    /// Nominal feed speed, m/s.
    pub fn nominal_feed(&self) -> f64 {
        self.cfg.cut.feed_mm_s * 1e-3
    }

    /// Nominal spindle speed, rpm.
    pub fn nominal_rpm(&self) -> f64 {
        self.cfg.cut.spindle_rpm
    }

    /// Feed per tooth of Eq. 10, f_z = V/(Z′·n), m (V in m/s, n in rpm).
    pub fn feed_per_tooth(&self, v: f64, rpm: f64) -> f64 {
        if rpm <= 0.0 {
            0.0
        } else {
            v / (self.teeth * rpm / 60.0)
        }
    }

    /// Burr height at s, m.
    pub fn burr_height(&self, s: f64) -> f64 {
        if self.edge.section(s).width > 0.0 {
            self.burr_h.at(s)
        } else {
            0.0
        }
    }

    /// Burr root thickness at s, m.
    pub fn burr_root(&self, s: f64) -> f64 {
        self.burr_t.at(s)
    }

    /// Hard-spot factor on the cutting coefficients at s (1 = none).
    pub fn hard_spot_factor(&self, s: f64) -> f64 {
        self.hard.at(s)
    }

    /// Real edge's offset toward the tool from the nominal corner at s, m: the stationary
    /// random part plus the deterministic knots (`edge_error.knots_mm`).
    #[inline]
    pub fn edge_error(&self, s: f64) -> f64 {
        self.edge_err.at(s) + self.edge_knots.at(s)
    }

    /// Nominal depth of the chamfer from the corner along n, m (legs of chamfer_leg on both faces).
    pub fn nominal_depth(&self, s: f64) -> f64 {
        let a = self.edge.section(s).included_angle;
        self.cfg.cut.chamfer_leg_mm * 1e-3 * (0.5 * a).cos()
    }

    /// Edge stiffness at s, N/m: (k₀ + k₁·w(s))·factor(s) (`contact.k_edge_factor`).
    pub fn edge_stiffness(&self, s: f64) -> f64 {
        let w_mm = self.edge.section(s).width * 1e3;
        self.edge_stiffness_of_width(s, w_mm)
    }

    #[inline]
    fn edge_stiffness_of_width(&self, s: f64, w_mm: f64) -> f64 {
        (self.cfg.contact.k_edge_n_mm + self.cfg.contact.k_edge_per_width_n_mm2 * w_mm)
            * 1e3
            * self.k_factor.at(s)
    }

    /// The nominal tool point, tangent, normal, binormal and reference forces at s (checked).
    pub fn task_sample_checked(&self, s: f64) -> Result<PathSample, ProcessError> {
        self.edge.frame_checked(s)?;
        Ok(self.task_sample(s))
    }

    /// The nominal task at s (clamped into the pass; allocation-free).
    pub fn task_sample(&self, s: f64) -> PathSample {
        let s = s.clamp(0.0, self.length());
        let f = self.edge.frame_at(s);
        let p = f.point + f.n * (self.nominal_depth(s) - self.radius);
        let u = s / self.ref_ds;
        let i = (u.floor() as usize).min(self.ref_t.len() - 2);
        let w = (u - i as f64).clamp(0.0, 1.0);
        let f_t_ref = self.ref_t[i] * (1.0 - w) + self.ref_t[i + 1] * w;
        let f_n_ref = self.ref_n[i] * (1.0 - w) + self.ref_n[i + 1] * w;
        PathSample {
            p,
            t: f.t,
            n: f.n,
            b: f.b,
            f_t_ref,
            f_n_ref,
        }
    }

    /// The rigid tool on the nominal path at s, fed at `feed` (m/s) along t.
    pub fn nominal_tool(&self, s: f64, feed: f64) -> ToolState {
        let ts = self.task_sample(s);
        let rot = nalgebra::Rotation3::from_basis_unchecked(&[ts.t, ts.n, ts.b]);
        // local z axis = b (cutter axis), local x = t
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&rot);
        ToolState {
            pose: Isometry3::from_parts(ts.p.into(), q),
            velocity: ts.t * feed,
            spindle_rpm: self.nominal_rpm(),
        }
    }

    /// Expected (f_t, f_n) at s at the nominal engagement (nominal chamfer, mean burr, no edge
    /// error or hard spot, quasi-static edge yield) and feed `feed` (m/s), averaged over one
    /// spindle revolution. Allocation-free but solves a small equilibrium: use `task_sample`
    /// in hot code.
    pub fn reference_forces(&self, s: f64, feed: f64) -> (f64, f64) {
        let f = self.edge.frame_at(s);
        let b = &self.cfg.burr;
        let loc = Local {
            frame: f,
            e: 0.0,
            hb: if f.section.width > 0.0 {
                b.height_mean_mm * 1e-3
            } else {
                0.0
            },
            tb: b.root_mean_mm * 1e-3,
            factor: self.hardness_factor,
        };
        let p = f.point + f.n * (self.nominal_depth(s) - self.radius);
        let (eng, _, _) = self.engagement(&loc, &p, &f.b, UNTOUCHED);
        if eng.slices == 0 {
            return (0.0, 0.0);
        }
        let rpm = self.nominal_rpm();
        let omega = rpm / 60.0 * 2.0 * std::f64::consts::PI;
        let kin = CutKinematics {
            feed_per_tooth: self.feed_per_tooth(feed, rpm),
            plunge_per_tooth: 0.0,
            angle: 0.0,
            omega,
            dt: 2.0 * std::f64::consts::PI / omega,
        };
        let k = self.edge_stiffness(s);
        // quasi-static: F_n(u) = k·u, by bisection
        let dmax = eng.a_e();
        let (mut lo, mut hi) = (0.0, dmax);
        for _ in 0..32 {
            let mid = 0.5 * (lo + hi);
            let fnv = -self.law_force(&eng.shifted(mid), &kin).tnb.y;
            if fnv - k * mid > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let cf = self.law_force(&eng.shifted(0.5 * (lo + hi)), &kin);
        (-cf.tnb.x, -cf.tnb.y)
    }

    fn build_reference(&mut self) {
        let len = self.length();
        let n = (len / self.ref_ds).ceil() as usize + 2;
        let feed = self.nominal_feed();
        let mut rt = Vec::with_capacity(n);
        let mut rn = Vec::with_capacity(n);
        for i in 0..n {
            let s = (i as f64 * self.ref_ds).min(len);
            let (ft, fnv) = self.reference_forces(s, feed);
            rt.push(ft);
            rn.push(fnv);
        }
        self.ref_t = rt;
        self.ref_n = rn;
    }

    #[inline]
    fn law_force(&self, eng: &Engagement, kin: &CutKinematics) -> CutForce {
        match self.law {
            LawKind::Empirical => self.empirical.force(eng, kin),
            LawKind::Mechanistic => self.mechanistic.force(eng, kin),
        }
    }

    fn local(&self, s: f64) -> Local {
        self.local_at(self.edge.frame_at(s))
    }

    #[inline]
    fn local_at(&self, frame: EdgeFrame) -> Local {
        let s = frame.s;
        let present = frame.section.width > 0.0;
        Local {
            frame,
            e: self.edge_error(s),
            hb: if present { self.burr_h.at(s) } else { 0.0 },
            tb: self.burr_t.at(s),
            factor: self.hardness_factor * self.hard.at(s),
        }
    }

    /// Engagement of a cutter with tool point `p` and axis `axis` with the material at `loc`
    /// (removed down to `r_cut` from the nominal corner). Returns the engagement (slices), the
    /// periphery depth at b = 0 and the interference at b = 0.
    fn engagement(
        &self,
        loc: &Local,
        p: &Vector3<f64>,
        axis: &Vector3<f64>,
        r_cut: f64,
    ) -> (Engagement, f64, f64) {
        let f = &loc.frame;
        let sec = &f.section;
        let mut eng = Engagement::empty();
        eng.factor = loc.factor;
        let d = p - f.point;
        let xi_axis = d.dot(&f.n);
        let b_axis = d.dot(&f.b);
        let an = axis.dot(&f.n);
        let mut ab = axis.dot(&f.b);
        if ab.abs() < 0.3 {
            ab = 0.3_f64.copysign(if ab == 0.0 { 1.0 } else { ab });
        }
        let m = an / ab;
        let c0 = xi_axis + self.radius * (1.0 - an * an).max(0.0).sqrt() - m * b_axis;
        let xi0 = c0; // periphery depth at b = 0
        let half = 0.5 * sec.included_angle;
        let (sin_h, cos_h) = half.sin_cos();
        let inv_t = cos_h / sin_h;
        let surf0 = surface_depth_cot(0.0, loc.e, sec, loc.hb, loc.tb, inv_t, sin_h).max(r_cut);
        let interference = xi0 - surf0;
        if sec.width <= 0.0 {
            return (eng, xi0, interference);
        }
        let reach = c0 + loc.e;
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        if reach > 0.0 {
            let up = if inv_t > m { reach / (inv_t - m) } else { 1.0 };
            let dn = if inv_t + m > 0.0 {
                -reach / (inv_t + m)
            } else {
                -1.0
            };
            let cap = -sec.width * sin_h;
            let dn = dn.max(cap);
            if up > dn {
                lo = lo.min(dn);
                hi = hi.max(up);
            }
        }
        if loc.hb > 0.0 && reach + loc.hb > 0.0 {
            // the fin ends with the top face on its side (see `surface_depth_cot`)
            lo = lo.min((-0.5 * loc.tb).max(-sec.width * sin_h));
            hi = hi.max(0.5 * loc.tb);
        }
        // flute extent along the axis
        let z_a = b_axis - self.flute_half * ab.abs();
        let z_b = b_axis + self.flute_half * ab.abs();
        lo = lo.max(z_a);
        hi = hi.min(z_b);
        if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
            return (eng, xi0, interference);
        }
        let n = self.slices;
        let db = (hi - lo) / n as f64;
        eng.slices = n;
        eng.db = db;
        for k in 0..n {
            let beta = lo + (k as f64 + 0.5) * db;
            let xi_p = c0 + m * beta;
            let surf = surface_depth_cot(beta, loc.e, sec, loc.hb, loc.tb, inv_t, sin_h).max(r_cut);
            eng.depth[k] = (xi_p - surf).min(2.0 * self.radius);
            eng.z[k] = (beta - b_axis) / ab;
        }
        (eng, xi0, interference)
    }

    /// A fresh state for one pass (allocates the removed-material record once).
    pub fn new_state(&self) -> ProcessState {
        let cells = (self.length() / self.grid).ceil() as usize + 1;
        ProcessState {
            time: 0.0,
            angle: 0.0,
            s: 0.0,
            deflection: 0.0,
            k_cut_est: 1.0e5,
            removed: vec![UNTOUCHED; cells],
            was_engaged: false,
        }
    }

    fn cell(&self, s: f64) -> Option<usize> {
        if s < 0.0 || !s.is_finite() {
            return None;
        }
        Some((s / self.grid) as usize)
    }

    /// Depth of the chamfer cut at s from the real corner, m (NaN where uncut).
    pub fn cut_depth(&self, state: &ProcessState, s: f64) -> f64 {
        match self.cell(s) {
            Some(i) if i < state.removed.len() && state.removed[i] > UNTOUCHED => {
                state.removed[i] + self.edge_error(s)
            }
            _ => f64::NAN,
        }
    }

    /// One physics sub-step: the wrench on the tool, the engagement, and the material removed.
    /// Allocation-free and deterministic. The stages: place the tool on the edge, the chip
    /// ahead of it, the edge's elastic yield under the cut (`yield_under_cut`), the flank
    /// friction, the record of the material removed, the output.
    pub fn step(&self, state: &mut ProcessState, tool: &ToolState, dt: f64) -> ProcessOutput {
        let p = tool.pose.translation.vector;
        let axis = tool.pose.rotation * Vector3::z();
        let (s, frame) = self.edge.project_frame(&p, state.s);
        let omega = tool.spindle_rpm.max(0.0) / 60.0 * 2.0 * std::f64::consts::PI;
        let dt = dt.max(0.0);
        let s_prev = state.s;
        state.s = s;
        state.time += dt;
        let angle0 = state.angle;
        state.angle = (state.angle + omega * dt) % (2.0 * std::f64::consts::PI);
        let len = self.length();
        let in_pass = (0.0..=len).contains(&s);
        let loc = if in_pass {
            self.local_at(frame)
        } else {
            self.local(s.clamp(0.0, len))
        };
        if !in_pass || dt <= 0.0 {
            state.was_engaged = false;
            return ProcessOutput::free(s, &loc.frame, loc.hb);
        }
        let f = loc.frame;
        let (eng0, xi0, interference) = self.chip_ahead(state, &loc, &p, &axis, s, len);

        let k = self.edge_stiffness_of_width(s, f.section.width * 1e3);
        let c = self.cfg.contact.c_edge_n_s_mm * 1e3;
        let cdt = if dt > 0.0 { c / dt } else { 0.0 };
        let u_prev = state.deflection;
        let spring = EdgeSpring {
            k,
            cdt,
            u_prev,
            u_relax: cdt * u_prev / (k + cdt),
        };
        let dmax = eng0.a_e();
        let mut out = ProcessOutput::free(s, &f, loc.hb);
        out.interference = interference;
        out.cut_depth = self.cut_depth(state, s);
        if dmax <= spring.u_relax || eng0.slices == 0 {
            state.deflection = spring.u_relax;
            state.was_engaged = false;
            return out;
        }
        let v = tool.velocity;
        let n_rps = tool.spindle_rpm.max(0.0) / 60.0;
        let ft = if n_rps > 0.0 {
            (v.dot(&f.t)).max(0.0) / (self.teeth * n_rps)
        } else {
            0.0
        };
        let fnp = if n_rps > 0.0 {
            v.dot(&f.n) / (self.teeth * n_rps)
        } else {
            0.0
        };
        let kin = CutKinematics {
            feed_per_tooth: ft,
            plunge_per_tooth: fnp,
            angle: angle0,
            omega,
            dt,
        };
        let (u, cf, fn_contact) = if omega <= 0.0 {
            // A cutter that does not turn cannot cut: pure penalty contact.
            let u = dmax;
            let fnv = k * u + cdt * (u - u_prev);
            (
                u,
                CutForce {
                    tnb: Vector3::new(0.0, -fnv.max(0.0), 0.0),
                    z_c: 0.0,
                },
                fnv.max(0.0),
            )
        } else {
            self.yield_under_cut(state, &eng0, &kin, &spring, dmax)
        };
        state.deflection = u;
        let eng = eng0.shifted(u);
        let engaged = eng.a_e() > 0.0;
        let force = self.with_flank_friction(&f, &cf, &v, fn_contact);
        let n_perp = {
            let q = f.n - axis * axis.dot(&f.n);
            let qn = q.norm();
            if qn > 1e-9 { q / qn } else { f.n }
        };
        let arm = axis * cf.z_c + n_perp * self.radius;
        let torque = arm.cross(&force);
        if engaged {
            // the material removed under the cutter's deepest point (after spring-back)
            self.record_cut(state, s_prev, s, len, xi0 - u);
        }
        state.was_engaged = engaged;
        out.in_contact = engaged || fn_contact > 0.0;
        out.force_world = force;
        out.torque_world = torque;
        out.force_tnb = Vector3::new(force.dot(&f.t), force.dot(&f.n), force.dot(&f.b));
        out.f_t = -out.force_tnb.x;
        out.f_n = -out.force_tnb.y;
        out.a_e = eng.a_e();
        out.a_p = eng.a_p();
        out.feed_per_tooth = ft;
        out.deflection = u;
        out.stiffness_n = if out.in_contact {
            let kc = state.k_cut_est;
            if omega > 0.0 {
                kc * k / (kc + k).max(1e-9)
            } else {
                k
            }
        } else {
            0.0
        };
        out.cut_depth = self.cut_depth(state, s);
        out
    }

    /// The engagement with the material just ahead of the cutter's deepest point (the cells at
    /// and behind it were cut in earlier steps): the record there, or the free engagement where
    /// it is untouched. Returns the engagement, the periphery depth and the interference.
    fn chip_ahead(
        &self,
        state: &ProcessState,
        loc: &Local,
        p: &Vector3<f64>,
        axis: &Vector3<f64>,
        s: f64,
        len: f64,
    ) -> (Engagement, f64, f64) {
        let (eng_free, xi_free, interference_free) = self.engagement(loc, p, axis, UNTOUCHED);
        let look = {
            let a = eng_free.a_e().clamp(0.0, 2.0 * self.radius);
            (0.5 * (a * (2.0 * self.radius - a)).sqrt()).max(1.5 * self.grid)
        };
        let r_look = self.removed_at(state, (s + look).min(len));
        if r_look > UNTOUCHED {
            self.engagement(loc, p, axis, r_look)
        } else {
            (eng_free, xi_free, interference_free)
        }
    }

    /// The edge's yield u under the cut: the root of the normal balance
    /// F_n,cut(u) = k·u + c·(u − u_prev)/dt between the relaxed yield and the full depth, by at
    /// most three evaluations of the law (a Newton step on the last cut stiffness, then a
    /// secant step; the best of the three is kept). Returns u, the law's force there and the
    /// normal contact force.
    fn yield_under_cut(
        &self,
        state: &mut ProcessState,
        eng0: &Engagement,
        kin: &CutKinematics,
        spring: &EdgeSpring,
        dmax: f64,
    ) -> (f64, CutForce, f64) {
        let EdgeSpring {
            k,
            cdt,
            u_prev,
            u_relax,
        } = *spring;
        let kk = k + cdt;
        let g = |u: f64| -> (f64, CutForce) {
            let cf = self.law_force(&eng0.shifted(u), kin);
            (-cf.tnb.y - kk * u + cdt * u_prev, cf)
        };
        let (mut lo, mut hi) = (u_relax, dmax);
        let x0 = u_prev.clamp(lo, hi);
        let (g0, cf0) = g(x0);
        if g0 >= 0.0 {
            lo = x0
        } else {
            hi = x0
        }
        let slope0 = -(kk + state.k_cut_est);
        let mut x1 = x0 - g0 / slope0;
        if !(x1 > lo && x1 < hi) {
            x1 = 0.5 * (lo + hi);
        }
        let (g1, cf1) = g(x1);
        if g1 >= 0.0 {
            lo = x1
        } else {
            hi = x1
        }
        let sec = if (x1 - x0).abs() > 1e-12 {
            (g1 - g0) / (x1 - x0)
        } else {
            slope0
        };
        if sec < 0.0 {
            state.k_cut_est = (-sec - kk).clamp(0.0, 1.0e8);
        }
        let mut x2 = if sec < 0.0 {
            x1 - g1 / sec
        } else {
            0.5 * (lo + hi)
        };
        if !(x2 >= lo && x2 <= hi) {
            x2 = 0.5 * (lo + hi);
        }
        if (x2 - x1).abs() < 1.0e-9 {
            // converged: the secant step is below a nanometre
            return (x1, cf1, (-cf1.tnb.y).max(0.0));
        }
        let (g2, cf2) = g(x2);
        // keep the best of the three evaluations
        let (u, cf) = if g2.abs() <= g1.abs() && g2.abs() <= g0.abs() {
            (x2, cf2)
        } else if g1.abs() <= g0.abs() {
            (x1, cf1)
        } else {
            (x0, cf0)
        };
        (u, cf, (-cf.tnb.y).max(0.0))
    }

    /// The law's force in the world frame with the flank friction added: regularised Coulomb
    /// plus viscous, against the slip velocity.
    fn with_flank_friction(
        &self,
        f: &EdgeFrame,
        cf: &CutForce,
        v: &Vector3<f64>,
        fn_contact: f64,
    ) -> Vector3<f64> {
        let slip = v - f.n * v.dot(&f.n);
        let vs = slip.norm();
        let mut force = f.t * cf.tnb.x + f.n * cf.tnb.y + f.b * cf.tnb.z;
        if vs > 0.0 && fn_contact > 0.0 {
            let cc = &self.cfg.contact;
            let mag = cc.mu * fn_contact * (vs / (cc.v_reg_mm_s * 1e-3)).tanh()
                + cc.viscous_n_s_mm * 1e3 * vs;
            force -= slip * (mag / vs);
        }
        force
    }

    /// Records a cut to depth `xi_cut` over the cells the cutter swept since the last step.
    fn record_cut(&self, state: &mut ProcessState, s_prev: f64, s: f64, len: f64, xi_cut: f64) {
        let (a, b) = if state.was_engaged {
            (s_prev.min(s), s_prev.max(s))
        } else {
            (s, s)
        };
        if b - a >= 0.05 {
            return;
        }
        if let (Some(i0), Some(i1)) = (self.cell(a.max(0.0)), self.cell(b.min(len))) {
            let i1 = i1.min(state.removed.len() - 1);
            for r in state.removed[i0.min(i1)..=i1].iter_mut() {
                if xi_cut > *r {
                    *r = xi_cut;
                }
            }
        }
    }

    fn removed_at(&self, state: &ProcessState, s: f64) -> f64 {
        match self.cell(s) {
            Some(i) if i < state.removed.len() => state.removed[i],
            _ => UNTOUCHED,
        }
    }
}

/// The edge's spring–damper under the cutter for one step: stiffness k, damping over the step
/// c/dt, the last step's yield and the yield it relaxes to without a cut.
#[derive(Debug, Clone, Copy)]
struct EdgeSpring {
    k: f64,
    cdt: f64,
    u_prev: f64,
    u_relax: f64,
}

#[derive(Debug, Clone, Copy)]
struct Local {
    frame: EdgeFrame,
    e: f64,
    hb: f64,
    tb: f64,
    factor: f64,
}

/// A model and its state together, for callers that run one pass.
#[derive(Debug, Clone)]
pub struct Milling<'a> {
    pub model: &'a MillingProcess,
    pub state: ProcessState,
}

impl<'a> Milling<'a> {
    pub fn new(model: &'a MillingProcess) -> Self {
        Self {
            model,
            state: model.new_state(),
        }
    }

    /// One physics sub-step (allocation-free).
    pub fn step(&mut self, tool: &ToolState, dt: f64) -> ProcessOutput {
        self.model.step(&mut self.state, tool, dt)
    }
}
