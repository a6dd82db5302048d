//! What a run produces: per-segment metrics and a decimated trace.

use serde::Serialize;

use crate::metrics::SegmentMetrics;

/// Columns of the trace, at the scenario's trace rate ([`Trace::rate_hz`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Trace {
    /// Rows per simulated second (the scenario's `trace.rate_hz`, rounded to a divisor of the
    /// control rate); 0 for a run without a trace.
    pub rate_hz: f64,
    /// Time, s.
    pub t: Vec<f64>,
    /// Edge arc length of the path state, mm.
    pub s_mm: Vec<f64>,
    /// Measured tangential / normal / resultant milling force (last sensor sample), N.
    pub f_t: Vec<f64>,
    pub f_n: Vec<f64>,
    pub f_res: Vec<f64>,
    /// True contact force on the tool (plant truth), tangential / normal, N.
    pub f_t_true: Vec<f64>,
    pub f_n_true: Vec<f64>,
    /// References: f_dt and the (updated) normal reference F_dd, N.
    pub f_t_ref: Vec<f64>,
    pub f_n_ref: Vec<f64>,
    /// Commanded feed speed, mm/s.
    pub feed_mm_s: Vec<f64>,
    /// Controller's normal offset x_c, µm.
    pub x_c_um: Vec<f64>,
    /// Tool deflection along n (tool body − rigid tool point), µm.
    pub deflection_um: Vec<f64>,
    /// Depth into the uncut material, µm.
    pub depth_um: Vec<f64>,
    /// The impedance the normal loop uses (adapted under FDAFC): M_d, kg; C_d, N·s/m;
    /// K_d, N/m.
    pub m_d_kg: Vec<f64>,
    pub c_d_n_s_per_m: Vec<f64>,
    pub k_d_n_per_m: Vec<f64>,
    /// The controller's estimate of the contact stiffness ∂F_n/∂x_c, N/mm (0 out of contact
    /// and for controllers without one).
    pub k_hat_n_per_mm: Vec<f64>,
    /// The feed-per-tooth correction f_z/f̄_z − 1.
    pub feed_correction: Vec<f64>,
}

impl Trace {
    /// Column names in CSV order.
    pub const COLUMNS: [&'static str; 18] = [
        "t_s",
        "s_mm",
        "f_t_n",
        "f_n_n",
        "f_res_n",
        "f_t_true_n",
        "f_n_true_n",
        "f_t_ref_n",
        "f_n_ref_n",
        "feed_mm_s",
        "x_c_um",
        "deflection_um",
        "depth_um",
        "m_d_kg",
        "c_d_n_s_per_m",
        "k_d_n_per_m",
        "k_hat_n_per_mm",
        "feed_correction",
    ];

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Row `i` in [`Trace::COLUMNS`] order.
    pub fn row(&self, i: usize) -> [f64; 18] {
        [
            self.t[i],
            self.s_mm[i],
            self.f_t[i],
            self.f_n[i],
            self.f_res[i],
            self.f_t_true[i],
            self.f_n_true[i],
            self.f_t_ref[i],
            self.f_n_ref[i],
            self.feed_mm_s[i],
            self.x_c_um[i],
            self.deflection_um[i],
            self.depth_um[i],
            self.m_d_kg[i],
            self.c_d_n_s_per_m[i],
            self.k_d_n_per_m[i],
            self.k_hat_n_per_mm[i],
            self.feed_correction[i],
        ]
    }

    /// Reserve room for `n` rows.
    pub fn reserve(&mut self, n: usize) {
        for c in [
            &mut self.t,
            &mut self.s_mm,
            &mut self.f_t,
            &mut self.f_n,
            &mut self.f_res,
            &mut self.f_t_true,
            &mut self.f_n_true,
            &mut self.f_t_ref,
            &mut self.f_n_ref,
            &mut self.feed_mm_s,
            &mut self.x_c_um,
            &mut self.deflection_um,
            &mut self.depth_um,
            &mut self.m_d_kg,
            &mut self.c_d_n_s_per_m,
            &mut self.k_d_n_per_m,
            &mut self.k_hat_n_per_mm,
            &mut self.feed_correction,
        ] {
            c.reserve(n);
        }
    }
}

/// A safety fault that ended a run: which, when, where, and how it ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SafetyStop {
    /// The safety state that latched (`hold`, `stale-retract`, `oscillation-retract`,
    /// `force-retract`).
    pub reason: railmill_control::SafetyState,
    /// When it latched, s, and where (edge arc length), mm.
    pub t_s: f64,
    pub s_mm: f64,
    /// The controlled reaction finished (feed zero; for a retract, x_c at its lower limit with
    /// the tool out of contact) before the run ended.
    pub reaction_complete: bool,
    /// The tool still touched the workpiece when the run ended.
    pub in_contact_at_end: bool,
    /// The simulated plant diverged after the stop latched, at this time, s: a self-excited
    /// vibration of the structure and the contact that the reaction did not quench; the run
    /// ended there with the trace up to it. `None` for a plant that stayed finite.
    pub plant_diverged_at_s: Option<f64>,
}

impl SafetyStop {
    /// The reason's name (`force-retract`, …).
    pub fn reason_name(&self) -> &'static str {
        match self.reason {
            railmill_control::SafetyState::Normal => "normal",
            railmill_control::SafetyState::Hold => "hold",
            railmill_control::SafetyState::StaleRetract => "stale-retract",
            railmill_control::SafetyState::OscillationRetract => "oscillation-retract",
            railmill_control::SafetyState::ForceRetract => "force-retract",
        }
    }
}

/// The result of one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunResult {
    pub scenario: String,
    pub controller: railmill_control::ControllerKind,
    pub segments: Vec<SegmentMetrics>,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Edge length reached, mm.
    pub reached_mm: f64,
    /// True when the path was completed (not cut off by `duration_s`).
    pub completed: bool,
    pub control_cycles: u64,
    pub physics_steps: u64,
    /// The safety fault that ended the run, if one did.
    pub safety_stop: Option<SafetyStop>,
    #[serde(skip)]
    pub trace: Trace,
}

impl RunResult {
    /// The segment called `name`.
    pub fn segment(&self, name: &str) -> Option<&SegmentMetrics> {
        self.segments.iter().find(|s| s.name == name)
    }
}
