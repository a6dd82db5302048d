//! The figures drawn from simulated traces: equivalents of the paper's Figs. 5–10 and 12
//! (`reproduce`), the figure of one run (`simulate --out`), and their captions.

use std::path::Path;

use plotters::style::RGBColor;
use railmill_control::ControllerKind;
use railmill_sim::{RunResult, Trace};

use super::figures::{self, C_CTRL, C_NONE, C_REF, Panel, Series};
use super::find;

/// Indices of the trace rows whose s lies in [from, to) mm.
fn window(trace: &Trace, from_mm: f64, to_mm: f64) -> std::ops::Range<usize> {
    let a = trace
        .s_mm
        .iter()
        .position(|&s| s >= from_mm)
        .unwrap_or(trace.len());
    let b = trace
        .s_mm
        .iter()
        .position(|&s| s >= to_mm)
        .unwrap_or(trace.len());
    a..b.max(a)
}

/// One curve of a figure: `y` against the trace's arc length, over the window `w`.
fn series<'a>(
    label: &'a str,
    trace: &'a Trace,
    y: &'a [f64],
    w: &std::ops::Range<usize>,
    color: RGBColor,
) -> Series<'a> {
    Series {
        label,
        x: &trace.s_mm[w.clone()],
        y: &y[w.clone()],
        color,
    }
}

/// A force channel of a trace: its measured and reference series and axis label.
#[derive(Clone, Copy)]
enum Channel {
    Tangential,
    Normal,
}

/// A panel of one channel's measured force (in `color`) and its reference, over the window
/// `w` of run `r`.
fn tracking<'a>(
    title: String,
    (r, w, color): (&'a RunResult, &std::ops::Range<usize>, RGBColor),
    channel: Channel,
    reference_label: &'a str,
) -> Panel<'a> {
    let t = &r.trace;
    let (measured, reference, y_label, group) = match channel {
        Channel::Tangential => (&t.f_t, &t.f_t_ref, "tangential force F_t (N)", 1),
        Channel::Normal => (&t.f_n, &t.f_n_ref, "normal force F_n (N)", 2),
    };
    Panel {
        title,
        x_label: X_LABEL,
        y_label,
        series: vec![
            series("measured", t, measured, w, color),
            series(reference_label, t, reference, w, C_REF),
        ],
        y_group: Some(group),
    }
}

/// The x axis of every trace figure.
const X_LABEL: &str = "arc length s along the pass (mm)";

/// The entry transient's window, mm of arc length: the force settles within about 6 mm of
/// first contact in every preset scenario, drawn in a panel of its own so that it can be
/// read (on the whole segment's axis it is a spike at the left edge).
pub const ENTRY_MM: f64 = 8.0;

/// The rows of the entry: from `lead` before the first sample where either force exceeds
/// 1 N, for `span` (the units of `x`). `None` without contact, or when the entry would be a
/// fifth of `x`'s range or more (the whole-run panels show it well enough then).
pub fn entry_window(
    x: &[f64],
    f_t: &[f64],
    f_n: &[f64],
    lead: f64,
    span: f64,
) -> Option<std::ops::Range<usize>> {
    let (&first, &last) = (x.first()?, x.last()?);
    // (NaN bounds give no entry either)
    if (last - first <= 5.0 * span) || (last - first).is_nan() {
        return None;
    }
    let i = f_t
        .iter()
        .zip(f_n)
        .position(|(t, n)| t.abs() > 1.0 || n.abs() > 1.0)?;
    let from = x[i] - lead;
    let a = x.iter().position(|&v| v >= from).unwrap_or(i);
    let b = x.iter().position(|&v| v >= from + span).unwrap_or(x.len());
    (b > a + 1).then_some(a..b)
}

/// What [`write_figures`] drew: the stems written (`stem.png` and `stem.svg`) and, for each
/// figure that could not be drawn, its stem and the reason.
#[derive(Debug, Default)]
pub struct FiguresWritten {
    pub written: Vec<String>,
    pub failed: Vec<(String, String)>,
}

impl FiguresWritten {
    fn record(&mut self, stem: String, drawn: anyhow::Result<()>) {
        match drawn {
            Ok(()) => self.written.push(stem),
            Err(e) => self.failed.push((stem, format!("{e:#}"))),
        }
    }
}

/// The stems of every figure [`write_figures`] can draw (to remove stale ones).
pub const FIGURE_STEMS: &[&str] = &[
    "fig5-segment-A-normal-only",
    "fig6-segment-A-compound",
    "fig7-segment-B-normal-only",
    "fig8-segment-B-compound",
    "fig9-segment-C-normal-only",
    "fig10-segment-C-compound",
    "fig12-resultant-force",
];

/// Figures 5–10 (simulation) and 12 (experiment). A figure that cannot be drawn is listed
/// with its reason in the result; the others are still drawn.
pub fn write_figures(dir: &Path, sim: &[RunResult], exp: &[RunResult]) -> FiguresWritten {
    let mut written = FiguresWritten::default();
    let none = find(sim, ControllerKind::None);
    let normal = find(sim, ControllerKind::FdafcNormal);
    let comp = find(sim, ControllerKind::Fdafc);
    let segs = [("A", 5, 6), ("B", 7, 8), ("C", 9, 10)];
    for (seg, fig_n, fig_c) in segs {
        let Some(bounds) = none
            .and_then(|r| r.segment(seg))
            .map(|m| (m.from_mm, m.to_mm))
        else {
            continue;
        };
        fn cut(r: &RunResult, b: (f64, f64)) -> (std::ops::Range<usize>, &RunResult) {
            (window(&r.trace, b.0, b.1), r)
        }
        fn entry(r: &RunResult, from_mm: f64) -> std::ops::Range<usize> {
            window(&r.trace, from_mm, from_mm + ENTRY_MM)
        }
        if let (Some(n), Some(c)) = (none, normal) {
            let (wn, n) = cut(n, bounds);
            let (wc, c) = cut(c, bounds);
            let mut panels = vec![
                tracking(
                    format!("(a) without force control: normal force, segment {seg}"),
                    (n, &wn, C_NONE),
                    Channel::Normal,
                    "reference",
                ),
                tracking(
                    format!("(b) normal force control (fdafc-normal): normal force, segment {seg}"),
                    (c, &wc, C_CTRL),
                    Channel::Normal,
                    "reference",
                ),
            ];
            let (en, ec) = (entry(n, bounds.0), entry(c, bounds.0));
            if seg == "A" {
                panels.push(Panel {
                    title: format!(
                        "(c) the entry: normal force over the first {ENTRY_MM} mm of segment A"
                    ),
                    x_label: X_LABEL,
                    y_label: "normal force F_n (N)",
                    series: vec![
                        series("without force control", &n.trace, &n.trace.f_n, &en, C_NONE),
                        series("fdafc-normal", &c.trace, &c.trace.f_n, &ec, C_CTRL),
                        series("reference", &c.trace, &c.trace.f_n_ref, &ec, C_REF),
                    ],
                    y_group: Some(2),
                });
            }
            let stem = format!("fig{fig_n}-segment-{seg}-normal-only");
            let drawn = figures::write_figure(
                dir,
                &stem,
                &format!("Fig. {fig_n} equivalent: segment {seg}, normal-force control only"),
                &panels,
                1,
            );
            written.record(stem, drawn);
        }
        if let (Some(n), Some(c)) = (none, comp) {
            let (wn, n) = cut(n, bounds);
            let (wc, c) = cut(c, bounds);
            let mut panels = vec![
                tracking(
                    "(a) without force control: tangential force".into(),
                    (n, &wn, C_NONE),
                    Channel::Tangential,
                    "reference",
                ),
                tracking(
                    "(b) force control (fdafc): tangential force".into(),
                    (c, &wc, C_CTRL),
                    Channel::Tangential,
                    "reference",
                ),
                Panel {
                    title: "(c) tangential force control: expected normal force F_dd".into(),
                    x_label: X_LABEL,
                    y_label: "normal force F_dd (N)",
                    series: vec![series("F_dd", &c.trace, &c.trace.f_n_ref, &wc, C_REF)],
                    y_group: Some(2),
                },
                tracking(
                    "(d) force control (fdafc): normal force".into(),
                    (c, &wc, C_CTRL),
                    Channel::Normal,
                    "reference F_dd",
                ),
            ];
            let (en, ec) = (entry(n, bounds.0), entry(c, bounds.0));
            if seg == "A" {
                panels.push(Panel {
                    title: format!("(e) the entry, first {ENTRY_MM} mm: tangential force"),
                    x_label: X_LABEL,
                    y_label: "tangential force F_t (N)",
                    series: vec![
                        series("none", &n.trace, &n.trace.f_t, &en, C_NONE),
                        series("fdafc", &c.trace, &c.trace.f_t, &ec, C_CTRL),
                        series("reference", &c.trace, &c.trace.f_t_ref, &ec, C_REF),
                    ],
                    y_group: Some(1),
                });
                panels.push(Panel {
                    title: format!("(f) the entry, first {ENTRY_MM} mm: normal force (fdafc)"),
                    x_label: X_LABEL,
                    y_label: "normal force F_n (N)",
                    series: vec![
                        series("measured", &c.trace, &c.trace.f_n, &ec, C_CTRL),
                        series("reference F_dd", &c.trace, &c.trace.f_n_ref, &ec, C_REF),
                    ],
                    y_group: Some(2),
                });
            }
            let stem = format!("fig{fig_c}-segment-{seg}-compound");
            let drawn = figures::write_figure(
                dir,
                &stem,
                &format!("Fig. {fig_c} equivalent: segment {seg}, compound force control"),
                &panels,
                2,
            );
            written.record(stem, drawn);
        }
    }
    if let (Some(n), Some(c)) = (
        find(exp, ControllerKind::None),
        find(exp, ControllerKind::Fdafc),
    ) {
        let mut panels = Vec::new();
        for (i, seg) in ["X", "Y", "Z"].iter().enumerate() {
            let Some(m) = n.segment(seg) else { continue };
            let wn = window(&n.trace, m.from_mm, m.to_mm);
            let wc = window(&c.trace, m.from_mm, m.to_mm);
            panels.push(Panel {
                title: format!(
                    "({}) segment {seg}: resultant milling force",
                    ["a", "b", "c"][i]
                ),
                x_label: X_LABEL,
                y_label: "resultant force |F| (N)",
                y_group: Some(3),
                series: vec![
                    series(
                        "without force control",
                        &n.trace,
                        &n.trace.f_res,
                        &wn,
                        C_NONE,
                    ),
                    series(
                        "compound force control (fdafc)",
                        &c.trace,
                        &c.trace.f_res,
                        &wc,
                        C_CTRL,
                    ),
                ],
            });
        }
        let stem = "fig12-resultant-force".to_string();
        let drawn = figures::write_figure(
            dir,
            &stem,
            "Fig. 12 equivalent: resultant milling force with and without compound control",
            &panels,
            1,
        );
        written.record(stem, drawn);
    }
    written
}

/// The figure of one run (`simulate --out`): tangential and normal force with their
/// references, the feed and the controller's normal offset x_c along the pass, and the entry
/// transient on an axis of its own ([`entry_window`]), as `SCENARIO-CONTROLLER-forces.png|svg`.
pub fn write_run_figures(dir: &Path, r: &RunResult) -> FiguresWritten {
    let mut written = FiguresWritten::default();
    let t = &r.trace;
    let all = 0..t.len();
    let mut panels = vec![
        tracking(
            "(a) tangential force".into(),
            (r, &all, C_CTRL),
            Channel::Tangential,
            "reference f_dt",
        ),
        tracking(
            "(b) normal force".into(),
            (r, &all, C_CTRL),
            Channel::Normal,
            "reference F_dd",
        ),
    ];
    panels.push(Panel {
        title: "(c) feed speed".into(),
        x_label: X_LABEL,
        y_label: "feed speed v_t (mm/s)",
        series: vec![series("commanded feed", t, &t.feed_mm_s, &all, C_CTRL)],
        y_group: None,
    });
    panels.push(Panel {
        title: "(d) normal offset x_c".into(),
        x_label: X_LABEL,
        y_label: "x_c (µm)",
        series: vec![series("x_c", t, &t.x_c_um, &all, C_CTRL)],
        y_group: None,
    });
    if let Some(e) = entry_window(&t.s_mm, &t.f_t, &t.f_n, 1.0, ENTRY_MM) {
        panels.push(Panel {
            title: format!(
                "(e) the entry: both forces, {ENTRY_MM} mm from just before first contact"
            ),
            x_label: X_LABEL,
            y_label: "force (N)",
            series: vec![
                series("F_t", t, &t.f_t, &e, C_CTRL),
                series("reference f_dt", t, &t.f_t_ref, &e, C_REF),
                series("F_n", t, &t.f_n, &e, figures::C_ALT),
                series("reference F_dd", t, &t.f_n_ref, &e, figures::C_REF_ALT),
            ],
            y_group: None,
        });
    }
    let stem = format!("{}-{}-forces", r.scenario, r.controller);
    let drawn = figures::write_figure(
        dir,
        &stem,
        &format!(
            "{} with {}: forces, feed and normal offset along the pass",
            r.scenario, r.controller
        ),
        &panels,
        1,
    );
    written.record(stem, drawn);
    written
}

/// The caption report.md puts under a figure of [`write_figures`]: what it shows, from which
/// plant, and how to read it.
pub fn caption(stem: &str) -> Option<String> {
    let entry = if stem.contains("segment-A") {
        " The last row draws the entry (first contact and the loop settling, the first 8 mm of the segment) on an axis of its own."
    } else {
        ""
    };
    let text = if stem.ends_with("-normal-only") {
        "The normal force along the segment on `paper-sim` (the co-simulation replica, not a real cell): (a) the robot following its program (`none`), (b) the normal loop alone (`fdafc-normal`), each against its reference; the panels share the force axis."
    } else if stem.ends_with("-compound") {
        "Compound control on `paper-sim`: (a, b) the tangential force without control and under `fdafc` against the reference f_dt; (c) the expected normal force F_dd the tangential loop hands the normal loop; (d) the normal force under `fdafc` against F_dd. Panels of one force share their axis."
    } else if stem == "fig12-resultant-force" {
        "The resultant milling force along segments X, Y and Z of `paper-experiment` (the simulated plant set to the paper's experiment, not a real cell), without control and under `fdafc`, on one force axis. The flat tops and bottoms of the uncontrolled force are not a clipped signal: they are where the burr field reaches its bounds (the scenario's `process.burr.height_min_mm` and `height_max_mm`). Without control the robot follows its program, so the depth of cut, and with it the force, is then constant apart from the edge's small error."
    } else {
        return None;
    };
    Some(format!("{text}{entry}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_entry_window_starts_before_first_contact_and_spans_what_it_is_asked() {
        // 0..100 mm in 0.1 mm steps, contact from 20 mm
        let x: Vec<f64> = (0..1000).map(|i| i as f64 * 0.1).collect();
        let f: Vec<f64> = x
            .iter()
            .map(|&s| if s >= 20.0 { 10.0 } else { 0.0 })
            .collect();
        let zero = vec![0.0; x.len()];
        let e = entry_window(&x, &zero, &f, 1.0, ENTRY_MM).unwrap();
        assert!((x[e.start] - 19.0).abs() < 0.05, "{}", x[e.start]);
        assert!((x[e.end - 1] - 26.9).abs() < 0.05, "{}", x[e.end - 1]);
        // the same through F_t, and a negative force counts as contact too
        let neg: Vec<f64> = f.iter().map(|v| -v).collect();
        assert_eq!(entry_window(&x, &neg, &zero, 1.0, ENTRY_MM), Some(e));
        // no contact, or a run too short for an entry panel: none
        assert_eq!(entry_window(&x, &zero, &zero, 1.0, ENTRY_MM), None);
        assert_eq!(
            entry_window(&x[..300], &zero, &f[..300], 1.0, ENTRY_MM),
            None
        );
    }

    #[test]
    fn every_paper_figure_has_a_caption() {
        for stem in FIGURE_STEMS {
            assert!(caption(stem).is_some_and(|c| c.len() > 80), "{stem}");
        }
        assert!(caption("paper-sim-fdafc-forces").is_none());
        assert!(
            caption("fig12-resultant-force")
                .unwrap()
                .contains("burr field")
        );
    }
}
