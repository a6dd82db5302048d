//! Measurements on the process model shared by the tests, the examples and the CLI: the
//! effective contact stiffness the paper's Section 5.2 figures imply, and the calibration of
//! the empirical law to the mechanistic one. Each allocates nothing per step but is not for a
//! control cycle (a probe runs hundreds of steps).

use crate::config::{LawKind, ProcessConfig};
use crate::law::{CutKinematics, Engagement, ForceLaw};
use crate::process::MillingProcess;

/// Physics step of the probes, s (the open-loop check's).
pub const PROBE_DT: f64 = 1.0e-3;
/// Run-in before a probe averages (the removed-material record and the edge yield settle), m.
pub const PROBE_RUN_IN: f64 = 1.0e-3;
/// Length of cut a probe averages over, m.
pub const PROBE_LENGTH: f64 = 2.0e-3;

/// One of the paper's Section 5.2 figures: under compound force control the normal-force error
/// `force_n` corresponds to the displacement error `displacement_m` "based on the estimated
/// environmental stiffness", so that stiffness is their ratio.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperStiffness {
    pub segment: &'static str,
    /// Where in `paper-sim` the segment lies (pass coordinate, m).
    pub from_m: f64,
    pub to_m: f64,
    pub force_n: f64,
    pub displacement_m: f64,
    /// Where the probes of the segment's stiffness sit (pass coordinates, m): spread over the
    /// segment's contact, so that the figure is the segment's and not one realisation of the
    /// burr and edge-error fields at one point.
    pub probes_m: &'static [f64],
}

impl PaperStiffness {
    /// The stiffness the paper's figures imply, N/m.
    pub fn stiffness(&self) -> f64 {
        self.force_n / self.displacement_m
    }
}

/// Tables 2–4 (normal-force error, compound control) and Section 5.2 (displacement errors):
/// 1.67 N ↔ 42 µm (A, 0–60 mm), 2.92 N ↔ 42 µm (B, 60–250 mm), 4.90 N ↔ 54 µm (C, 250–2098 mm).
pub const PAPER_STIFFNESS: [PaperStiffness; 3] = [
    PaperStiffness {
        segment: "A",
        from_m: 0.0,
        to_m: 0.060,
        force_n: 1.67,
        displacement_m: 42.0e-6,
        probes_m: &[0.040, 0.045, 0.050, 0.055],
    },
    PaperStiffness {
        segment: "B",
        from_m: 0.060,
        to_m: 0.250,
        force_n: 2.92,
        displacement_m: 42.0e-6,
        probes_m: &[0.070, 0.100, 0.130, 0.160, 0.190, 0.220, 0.245],
    },
    PaperStiffness {
        segment: "C",
        from_m: 0.250,
        to_m: 2.098,
        force_n: 4.90,
        displacement_m: 54.0e-6,
        probes_m: &[0.300, 0.600, 0.900, 1.174, 1.500, 1.800, 2.050],
    },
];

/// Table 5, "without force control": (segment, mean, SD, peak-to-peak of the resultant force,
/// N), the copy in `presets/paper/tables.toml` (a test checks they agree).
pub const TABLE5_OPEN_LOOP: [(&str, f64, f64, f64); 3] = [
    ("X", 63.00, 18.88, 81.13),
    ("Y", 64.00, 20.95, 84.91),
    ("Z", 66.50, 21.85, 91.29),
];

/// Means over a probe's cut: normal force (N), radial depth of cut and edge yield (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CutMeans {
    pub f_n: f64,
    pub a_e: f64,
    pub deflection: f64,
}

/// The rigid tool on the nominal path shifted `extra` (m) further along n, fed at the nominal
/// feed from `s − PROBE_RUN_IN`, averaged over the next `PROBE_LENGTH` of cut.
pub fn mean_cut(m: &MillingProcess, s: f64, extra: f64) -> CutMeans {
    let feed = m.nominal_feed();
    let ds = feed * PROBE_DT;
    let run_in = (PROBE_RUN_IN / ds).round() as usize;
    let n = (PROBE_LENGTH / ds).round() as usize;
    let mut st = m.new_state();
    let mut acc = CutMeans {
        f_n: 0.0,
        a_e: 0.0,
        deflection: 0.0,
    };
    for i in 0..(run_in + n) {
        let si = s - PROBE_RUN_IN + i as f64 * ds;
        let mut tool = m.nominal_tool(si, feed);
        tool.pose.translation.vector += m.task_sample(si).n * extra;
        let o = m.step(&mut st, &tool, PROBE_DT);
        if i >= run_in {
            acc.f_n += o.f_n;
            acc.a_e += o.a_e;
            acc.deflection += o.deflection;
        }
    }
    let k = n.max(1) as f64;
    CutMeans {
        f_n: acc.f_n / k,
        a_e: acc.a_e / k,
        deflection: acc.deflection / k,
    }
}

/// The effective contact stiffness at s: the tool pushed `extra` further into the edge than
/// the nominal path, the increment of the mean normal force over the increment of position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StiffnessProbe {
    pub s: f64,
    pub extra: f64,
    pub nominal: CutMeans,
    pub pushed: CutMeans,
}

impl StiffnessProbe {
    pub fn at(m: &MillingProcess, s: f64, extra: f64) -> Self {
        Self {
            s,
            extra,
            nominal: mean_cut(m, s, 0.0),
            pushed: mean_cut(m, s, extra),
        }
    }

    /// ΔF_n / Δx, N/m.
    pub fn stiffness(&self) -> f64 {
        (self.pushed.f_n - self.nominal.f_n) / self.extra
    }

    /// ΔF_n / Δa_e: the cutting part alone (the edge yield taken out), N/m.
    pub fn cutting_stiffness(&self) -> f64 {
        (self.pushed.f_n - self.nominal.f_n) / (self.pushed.a_e - self.nominal.a_e)
    }
}

/// The effective stiffness of a segment: the mean of [`StiffnessProbe::stiffness`] over the
/// segment's probe points, each pushed by the paper's displacement.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentStiffness {
    pub paper: PaperStiffness,
    pub probes: Vec<StiffnessProbe>,
}

impl SegmentStiffness {
    pub fn measure(m: &MillingProcess, paper: &PaperStiffness) -> Self {
        Self {
            paper: *paper,
            probes: paper
                .probes_m
                .iter()
                .map(|&s| StiffnessProbe::at(m, s, paper.displacement_m))
                .collect(),
        }
    }

    /// Mean of the probes' ΔF_n/Δx, N/m.
    pub fn stiffness(&self) -> f64 {
        self.probes
            .iter()
            .map(StiffnessProbe::stiffness)
            .sum::<f64>()
            / self.probes.len().max(1) as f64
    }

    /// Mean normal force of the nominal cut at the probes, N.
    pub fn mean_force(&self) -> f64 {
        self.probes.iter().map(|p| p.nominal.f_n).sum::<f64>() / self.probes.len().max(1) as f64
    }
}

/// The direction (shares) and K_F of the empirical law that make it agree with the mechanistic
/// law: shares from the mechanistic force on a 1.4 × 1.2 mm rectangle at the nominal feed per
/// tooth, K_F so that both give the same reference resultant at `s_ref` (docs/process.md,
/// "Calibration to Table 5", item 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmpiricalCalibration {
    pub c_t: f64,
    pub c_n: f64,
    pub c_b: f64,
    pub k_f: f64,
}

impl EmpiricalCalibration {
    pub fn suggest(cfg: &ProcessConfig, s_ref: f64) -> Result<Self, crate::ProcessError> {
        let model = MillingProcess::new(cfg.clone())?;
        let omega = model.nominal_rpm() / 60.0 * std::f64::consts::TAU;
        let kin = CutKinematics {
            feed_per_tooth: model.feed_per_tooth(model.nominal_feed(), model.nominal_rpm()),
            plunge_per_tooth: 0.0,
            angle: 0.0,
            omega,
            dt: std::f64::consts::TAU / omega,
        };
        let e = Engagement::rectangle(1.4e-3, 1.2e-3, 16);
        let fm = model.mechanistic_law().force(&e, &kin).tnb;
        let d = fm / fm.norm();
        let mut ce = cfg.clone();
        ce.empirical.c_t = -d.x;
        ce.empirical.c_n = -d.y;
        ce.empirical.c_b = -d.z;
        let emp = MillingProcess::new(ce.clone())?.with_law(LawKind::Empirical);
        let mech = model.with_law(LawKind::Mechanistic);
        let m = mech.task_sample(s_ref);
        let q = emp.task_sample(s_ref);
        Ok(Self {
            c_t: -d.x,
            c_n: -d.y,
            c_b: -d.z,
            k_f: ce.empirical.k_f * m.f_t_ref.hypot(m.f_n_ref) / q.f_t_ref.hypot(q.f_n_ref),
        })
    }

    /// Write the calibration into a configuration.
    pub fn apply(&self, cfg: &mut ProcessConfig) {
        cfg.empirical.c_t = self.c_t;
        cfg.empirical.c_n = self.c_n;
        cfg.empirical.c_b = self.c_b;
        cfg.empirical.k_f = self.k_f;
    }
}
