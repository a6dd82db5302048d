use crate::common;
use common::*;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use railmill_robot::*;

const PRESET: &str = include_str!("../../../../presets/robot/paper-7dof.toml");

#[test]
fn ik_recovers_poses_from_nearby_seeds_within_limits() {
    let m = paper();
    let mut ws = RobotWorkspace::new(&m);
    let mut r = rng(41);
    let opts = IkOptions::default();
    for _ in 0..100 {
        // A reachable target: FK of a configuration near home; the seed is home.
        let q_true = m.home() + random_vec(&mut r, 0.3);
        let target = forward_kinematics(&m, &mut ws, &q_true);
        let q = inverse_kinematics(&m, &mut ws, &target, &m.home(), &opts).unwrap();
        assert!(m.within_limits(&q));
        let got = forward_kinematics(&m, &mut ws, &q);
        assert!((got.translation.vector - target.translation.vector).norm() < 1e-8);
        assert!(got.rotation.angle_to(&target.rotation) < 1e-8);
    }
    // Along the rail: a target 8 m down the rail is reached (the linear axis travels).
    let t = Isometry3::from_parts(
        Translation3::new(8.0, 0.05, 0.02),
        UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
    );
    let q = inverse_kinematics(&m, &mut ws, &t, &m.home(), &opts).unwrap();
    assert!(q[0] > 7.0, "{q}");
}

#[test]
fn ik_reports_unreachable_targets_and_bad_seeds() {
    let m = paper();
    let mut ws = RobotWorkspace::new(&m);
    let far = Isometry3::from_parts(Translation3::new(0.0, 3.0, 0.0), UnitQuaternion::identity());
    let e = inverse_kinematics(&m, &mut ws, &far, &m.home(), &IkOptions::default()).unwrap_err();
    assert!(matches!(e, RobotError::IkNoConvergence { .. }), "{e}");
    let mut bad = m.home();
    bad[3] = 10.0;
    let e = inverse_kinematics(&m, &mut ws, &far, &bad, &IkOptions::default()).unwrap_err();
    assert!(e.to_string().contains("outside the joint limits"), "{e}");
    bad[3] = f64::NAN;
    assert!(inverse_kinematics(&m, &mut ws, &far, &bad, &IkOptions::default()).is_err());
}

fn err_of(text: &str) -> String {
    Robot7::from_toml_str(text, "test.toml")
        .unwrap_err()
        .to_string()
}

#[test]
fn toml_errors_name_the_file_the_key_and_the_range() {
    // Unknown key.
    let e = err_of(&PRESET.replace("name = \"joint3\"", "name = \"joint3\"\nfoo = 1.0"));
    assert!(e.contains("test.toml") && e.contains("foo"), "{e}");
    // Negative mass.
    let e = err_of(&PRESET.replace("mass = 50.0", "mass = -50.0"));
    assert!(
        e.contains("joint[2].mass") && e.contains("-50") && e.contains("outside 0..=10000"),
        "{e}"
    );
    // q_max below q_min.
    let e = err_of(&PRESET.replace(
        "q_min = -130.0\nq_max = 80.0",
        "q_min = -130.0\nq_max = -140.0",
    ));
    assert!(e.contains("joint[2].q_max"), "{e}");
    // Zero velocity limit.
    let e = err_of(&PRESET.replace("qd_max = 160.0", "qd_max = 0.0"));
    assert!(
        e.contains("joint[2].qd_max") && e.contains("outside 0 < x ≤"),
        "{e}"
    );
    // Non-physical inertia (triangle inequality).
    let e = err_of(&PRESET.replace("inertia = [0.5, 2.8, 2.7,", "inertia = [0.05, 2.8, 0.7,"));
    assert!(e.contains("joint[2].inertia"), "{e}");
    // Home outside the limits.
    let e = err_of(&PRESET.replace("home = [0.0, 0.0, -31.607381", "home = [0.0, 0.0, -171.0"));
    assert!(e.contains("home[2]"), "{e}");
    // Home with the wrong length.
    let e = err_of(&PRESET.replace("home = [0.0, 0.0,", "home = [0.0,"));
    assert!(e.contains("home"), "{e}");
    // Missing key.
    let e = err_of(&PRESET.replace("tau_max = 60.0\n", ""));
    assert!(e.contains("tau_max"), "{e}");
    // Wrong type.
    let e = err_of(&PRESET.replace("type = \"prismatic\"", "type = \"spherical\""));
    assert!(e.contains("spherical"), "{e}");
    // Not finite.
    let e = err_of(&PRESET.replace("d = 0.490", "d = nan"));
    assert!(e.contains("joint[1].d"), "{e}");
    // Gravity out of range.
    let e = err_of(&PRESET.replace(
        "gravity = [0.0, 0.0, -9.81]",
        "gravity = [0.0, 0.0, -981.0]",
    ));
    assert!(e.contains("gravity[2]"), "{e}");
    // Not TOML at all.
    let e = err_of("this is = = not toml");
    assert!(e.contains("test.toml"), "{e}");
    // Joint count for the type.
    let e = RobotModel::<6>::from_toml_str(PRESET, "p.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("7 movable joints, expected 6"), "{e}");
    // Unknown preset and missing file.
    assert!(matches!(
        Robot7::load("no-such-robot"),
        Err(RobotError::UnknownPreset { .. })
    ));
    let e = Robot7::load("/nonexistent/robot.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/robot.toml"), "{e}");
}

#[test]
fn load_reads_toml_and_urdf_files() {
    let dir = std::env::temp_dir().join(format!("railmill-robot-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let t = dir.join("r.toml");
    let u = dir.join("r.urdf");
    std::fs::write(&t, PRESET).unwrap();
    std::fs::write(&u, PAPER_URDF).unwrap();
    let a = Robot7::load(t.to_str().unwrap()).unwrap();
    let b = Robot7::load(u.to_str().unwrap()).unwrap();
    let mut wa = RobotWorkspace::new(&a);
    let mut wb = RobotWorkspace::new(&b);
    let pa = forward_kinematics(&a, &mut wa, &a.home());
    let pb = forward_kinematics(&b, &mut wb, &b.home());
    assert!((pa.translation.vector - pb.translation.vector).norm() < 1e-12);
    assert!((pa.translation.vector - Vector3::zeros()).norm() < 1e-5);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn redundancy_params_are_checked() {
    let m = paper();
    let mut p = RedundancyParams::default();
    p.weights[2] = 0.0;
    let e = RedundancyResolver::new(&m, p).unwrap_err().to_string();
    assert!(e.contains("weights[2]"), "{e}");
    let p = RedundancyParams {
        joint_damping: vec![1.0; 3],
        ..Default::default()
    };
    let e = RedundancyResolver::new(&m, p).unwrap_err().to_string();
    assert!(
        e.contains("joint_damping") && e.contains("exactly 7"),
        "{e}"
    );
    let e: Result<RedundancyParams, _> = toml::from_str("bogus = 1");
    assert!(e.unwrap_err().to_string().contains("bogus"));
    let p: RedundancyParams = toml::from_str("gradient_gain = 3.0").unwrap();
    assert_eq!(p.gradient_gain, 3.0);
    assert_eq!(p.weights, RedundancyParams::default().weights);
}
