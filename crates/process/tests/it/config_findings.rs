//! Configurations whose values are each in range but do not fit together: each is refused by
//! `ProcessConfig::validate` with the key, the value and the allowed range (and the other key
//! that sets the bound), and the configuration just inside the bound builds and runs.

use railmill_process::config::{MAX_HARD_SPOTS_PER_LENGTH, MAX_PASS_TIME_S, SegmentConfig};
use railmill_process::{LawKind, MillingProcess, OpenLoopOptions, ProcessConfig, open_loop};

fn base() -> ProcessConfig {
    let mut c = ProcessConfig::preset("paper-experiment").unwrap();
    c.pass.length_mm = 30.0;
    c.pass.segments.clear();
    c
}

fn refused(c: &ProcessConfig) -> String {
    match c.validate("f.toml") {
        Ok(()) => panic!("accepted: {c:#?}"),
        Err(e) => e.to_string(),
    }
}

fn has_all(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "`{p}` is not in: {msg}");
    }
}

/// The force statistics of a short open-loop pass are finite.
fn runs_finite(c: &ProcessConfig) {
    let m = MillingProcess::new(c.clone()).unwrap();
    let r = open_loop(&m, &OpenLoopOptions::new(LawKind::Mechanistic));
    for s in &r.segments {
        assert!(s.samples > 0, "{}: no sample", s.name);
        for v in [s.mean_n, s.sd_n, s.p2p_n, s.mean_ft_n, s.mean_fn_n] {
            assert!(v.is_finite(), "{}: {v}", s.name);
        }
    }
}

/// Overlapping hard spots multiply: 1000 spots per metre of 1 m each at a factor of 3 gave
/// forces of 1e277 N and a NaN mean in `process forces` (each value within its own range).
#[test]
fn hard_spots_that_overlap_by_hundreds_are_refused() {
    let mut c = base();
    c.burr.hard_spot_rate_per_m = 1000.0;
    c.burr.hard_spot_length_mm = 1000.0;
    c.burr.hard_spot_factor = 3.0;
    let msg = refused(&c);
    has_all(
        &msg,
        &[
            "f.toml",
            "burr.hard_spot_rate_per_m",
            "= 1000",
            "0..=0.5",
            "burr.hard_spot_length_mm = 1000",
        ],
    );
    // at the bound: accepted and finite (a 30 mm pass with 30 spots per metre of 16.7 mm)
    c.burr.hard_spot_length_mm = 16.0;
    c.burr.hard_spot_rate_per_m = MAX_HARD_SPOTS_PER_LENGTH / 16.0e-3;
    c.validate("f.toml").unwrap();
    runs_finite(&c);
    // a factor of 1 (no hard spots) does not need the bound
    c.burr.hard_spot_factor = 1.0;
    c.burr.hard_spot_rate_per_m = 1000.0;
    c.validate("f.toml").unwrap();
}

/// The named stretches: an empty one, one that overlaps the one before, a duplicated or empty
/// name were accepted (the open-loop report then had a 0-sample segment with mean 0 N, or two
/// rows under one name).
#[test]
fn segments_must_follow_each_other_be_nonempty_and_named_once() {
    let seg = |name: &str, from_mm: f64, to_mm: f64| SegmentConfig {
        name: name.into(),
        from_mm,
        to_mm,
        what: String::new(),
    };
    let mut c = base();
    c.pass.segments = vec![seg("X", 5.0, 5.0)];
    has_all(
        &refused(&c),
        &["pass.segments[0] (X).to_mm", "= 5", "5 < x ≤ 30"],
    );
    c.pass.segments = vec![seg("X", 0.0, 20.0), seg("Y", 10.0, 30.0)];
    has_all(
        &refused(&c),
        &[
            "pass.segments[1] (Y).from_mm",
            "= 10",
            "20..=30",
            "pass.segments[0].to_mm = 20",
        ],
    );
    c.pass.segments = vec![seg("X", 0.0, 10.0), seg("X", 10.0, 30.0)];
    has_all(
        &refused(&c),
        &["pass.segments[1].name", "`X`", "pass.segments[0]"],
    );
    c.pass.segments = vec![seg(" ", 0.0, 10.0)];
    has_all(&refused(&c), &["pass.segments[0].name", "empty"]);
    // touching stretches in order, and gaps between them, are fine
    c.pass.segments = vec![
        seg("X", 0.0, 10.0),
        seg("Y", 10.0, 20.0),
        seg("Z", 25.0, 30.0),
    ];
    c.validate("f.toml").unwrap();
    runs_finite(&c);
}

/// The removed-material record: a cell coarser than a third of the cutter's diameter or half
/// the correlation length of the fields the cut follows.
#[test]
fn a_grid_coarser_than_the_cutter_or_the_fields_allow_is_refused() {
    let mut c = base();
    c.pass.grid_mm = 10.0;
    has_all(
        &refused(&c),
        &["pass.grid_mm", "= 10", "0.01..=2", "cutter.diameter_mm / 3"],
    );
    let mut c = base();
    c.burr.corr_length_mm = 0.1;
    has_all(
        &refused(&c),
        &[
            "pass.grid_mm",
            "= 0.1",
            "0.01..=0.05",
            "burr.corr_length_mm / 2",
        ],
    );
    c.pass.grid_mm = 0.05;
    c.validate("f.toml").unwrap();
    // the edge error's correlation counts only when there is an edge error
    let mut c = base();
    c.edge_error.corr_length_mm = 0.1;
    has_all(
        &refused(&c),
        &["pass.grid_mm", "edge_error.corr_length_mm / 2"],
    );
    c.edge_error.sd_mm = 0.0;
    c.validate("f.toml").unwrap();
}

/// A 40 m pass at 0.01 mm/s is 4·10⁶ s of machining: the open loop would take 4·10⁹ steps of
/// 1 ms (hours of wall time) and the simulator could never finish it (its duration cap is 1e5 s).
#[test]
fn a_pass_longer_than_the_time_cap_at_its_feed_is_refused() {
    let mut c = base();
    c.pass.length_mm = 40_000.0;
    c.cut.feed_mm_s = 0.01;
    has_all(
        &refused(&c),
        &[
            "cut.feed_mm_s",
            "= 0.01",
            "0.4..=500",
            "pass.length_mm = 40000",
        ],
    );
    c.cut.feed_mm_s = 40_000.0 / MAX_PASS_TIME_S;
    c.validate("f.toml").unwrap();
}

/// The reduced (co-simulation) model's engagement must lie on the cutter.
#[test]
fn the_cosim_depths_must_fit_the_cutter() {
    let mut c = base();
    c.cosim.radial_depth_mm = 8.0; // a 6 mm cutter
    has_all(
        &refused(&c),
        &[
            "cosim.radial_depth_mm",
            "= 8",
            "0..=6",
            "cutter.diameter_mm = 6",
        ],
    );
    let mut c = base();
    c.cosim.axial_depth_mm = 20.0; // 16 mm of flutes
    has_all(
        &refused(&c),
        &[
            "cosim.axial_depth_mm",
            "= 20",
            "0.01..=16",
            "cutter.flute_length_mm = 16",
        ],
    );
}

/// Errors of the `Invalid` kind name their key too (the scenario loader maps
/// the key to `process.*`).
#[test]
fn inconsistent_values_are_named_by_key() {
    let mut c = base();
    c.cut.chamfer_leg_mm = 4.0;
    has_all(
        &refused(&c),
        &["`cut.chamfer_leg_mm`", "4", "cutter.diameter_mm = 6"],
    );
    let mut c = base();
    c.empirical.c_t = 0.2;
    has_all(&refused(&c), &["empirical.c_t", "0.2"]);
    let mut c = base();
    c.blade.head_width_mm = 10.0;
    has_all(
        &refused(&c),
        &["`blade.head_width_mm`", "10", "blade.taper_end_m"],
    );
}
