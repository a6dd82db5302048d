//! The controller parameter file: range errors, and the preset against the tuning procedure.

use crate::params::*;
use crate::tuning;

#[test]
fn eq16_gamma_bound_checked_at_load() {
    let e = ControlParams::from_toml_str("[coupling]\ngamma = 4.0\n", "test.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("coupling.gamma") && e.contains("test.toml"),
        "{e}"
    );
    assert!(ControlParams::from_toml_str("[coupling]\ngamma = 3.0\n", "t").is_ok());
}

#[test]
fn params_errors_name_key_and_range() {
    let e = ControlParams::from_toml_str("[normal]\nzeta_max = 0.6\n", "mine.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("normal.zeta_max") && e.contains("0.6") && e.contains("0 < x < 0.5"),
        "{e}"
    );
    let e = ControlParams::from_toml_str("[safety]\nbogus = 1\n", "mine.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("bogus") && e.contains("mine.toml"), "{e}");
    let e = ControlParams::from_toml_str("[tangential]\nfeed_bound = 1.5\n", "x")
        .unwrap_err()
        .to_string();
    assert!(e.contains("tangential.feed_bound"), "{e}");
    // The damping condition is checked at load too.
    let e = ControlParams::from_toml_str("[normal]\nc_d_ns_per_m = 5000.0\n", "x")
        .unwrap_err()
        .to_string();
    assert!(e.contains("normal.c_d_ns_per_m"), "{e}");
}

/// Regenerate the preset with `RAILMILL_WRITE_PRESET=1 cargo test -p railmill-control --lib tests::params::`.
#[test]
fn preset_is_the_tuning_procedure_output() {
    let d = ControlParams::default();
    if std::env::var("RAILMILL_WRITE_PRESET").is_ok() {
        let text = format!(
            "# railmill controller parameters: the `paper` preset.\n# Gains come from the pole-placement procedure of crates/control/src/tuning.rs\n# (not hand-tuned). Print it with `railmill control show`.\n\n{}",
            d.to_toml_string()
        );
        std::fs::write(
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../presets/controller/paper.toml"
            ),
            text,
        )
        .unwrap();
    }
    let p = ControlParams::preset("paper").unwrap();
    assert_eq!(p, d);
    let t = tuning::tune(&p.tuning, &p.loop_, &p.conditioning, &p.motion);
    assert_eq!(t.normal, p.normal);
    assert_eq!(t.impedance, p.impedance);
    assert_eq!(t.pi_admittance, p.pi_admittance);
    assert_eq!(t.fdafc_paper, p.fdafc_paper);
}
