//! `forward_dynamics_with_armature`: (M + diag(a)) q̈ = τ − b, checked against the mass
//! matrix (CRBA) and bias (RNEA) solved densely by nalgebra's LU, bit for bit against the
//! calls one by one with nalgebra's Cholesky, against `forward_dynamics` for a = 0, and by
//! inversion through RNEA. (Allocation-free: `tests/it/alloc.rs`; its AVX2 and portable copies
//! bit-identical: `tests/it/simd.rs`.)
use crate::common;
use common::*;
use nalgebra::Vector3;
use railmill_robot::*;
use rand::Rng;

fn random_wrench(r: &mut rand_chacha::ChaCha8Rng) -> Wrench {
    let mut v = |s: f64| r.random_range(-s..s);
    Wrench::new(
        Vector3::new(v(300.0), v(300.0), v(300.0)),
        Vector3::new(v(20.0), v(20.0), v(20.0)),
    )
}

/// A random state, torque and armature (from 10⁻³ to well above the links' own diagonal, as
/// a stiff servo's h²K_p is), and a tool wrench on every other `k`.
#[allow(clippy::type_complexity)]
fn random_case(
    m: &Robot7,
    r: &mut rand_chacha::ChaCha8Rng,
    k: usize,
) -> (
    JointVec<7>,
    JointVec<7>,
    JointVec<7>,
    JointVec<7>,
    Option<Wrench>,
) {
    let q = random_q(m, r);
    let qd = random_vec(r, 2.0);
    let tau = random_vec(r, 200.0);
    let a = JointVec::<7>::from_fn(|_, _| 10f64.powf(r.random_range(-3.0..2.0)));
    let w = (k % 2 == 0).then(|| random_wrench(r));
    (q, qd, tau, a, w)
}

#[test]
fn armature_adds_to_the_mass_matrix_diagonal() {
    let m = paper();
    let mut ws = RobotWorkspace::new(&m);
    let mut r = rng(51);
    let mut worst: f64 = 0.0;
    for k in 0..300 {
        let (q, qd, tau, a, w) = random_case(&m, &mut r, k);
        let got = forward_dynamics_with_armature(&m, &mut ws, &q, &qd, &tau, w.as_ref(), &a);
        // reference: CRBA + RNEA bias, (M + diag a) solved by nalgebra's LU
        let bias = rnea(&m, &mut ws, &q, &qd, &JointVec::zeros(), w.as_ref());
        let mm = crba(&m, &mut ws, &q) + nalgebra::SMatrix::<f64, 7, 7>::from_diagonal(&a);
        let want = mm
            .lu()
            .solve(&(tau - bias))
            .expect("M + diag(a) is regular");
        let err = (got - want).amax() / (1.0 + want.amax());
        worst = worst.max(err);
        // and the defining equation itself: (M + diag a) q̈ + b = τ
        let resid = (mm * got + bias - tau).amax() / (1.0 + tau.amax());
        assert!(resid < 1e-10, "k = {k}: residual {resid:e}");
    }
    assert!(
        worst < 1e-10,
        "worst relative difference to the dense solve {worst:e}"
    );
}

#[test]
fn it_is_crba_rnea_and_cholesky_one_by_one_bit_for_bit() {
    // the separate calls this function stands for: rnea (bias), crba, + armature, Cholesky
    let m = paper();
    let mut ws = RobotWorkspace::new(&m);
    let mut r = rng(53);
    for k in 0..200 {
        let (q, qd, tau, a, w) = random_case(&m, &mut r, k);
        let got = forward_dynamics_with_armature(&m, &mut ws, &q, &qd, &tau, w.as_ref(), &a);
        let bias = rnea(&m, &mut ws, &q, &qd, &JointVec::zeros(), w.as_ref());
        let mut mm = crba(&m, &mut ws, &q);
        for i in 0..7 {
            mm[(i, i)] += a[i];
        }
        let want = mm.cholesky().expect("SPD").solve(&(tau - bias));
        assert_eq!(got, want, "k = {k}");
    }
}

#[test]
fn zero_armature_is_forward_dynamics_and_inverts_rnea() {
    let m = paper();
    let mut ws = RobotWorkspace::new(&m);
    let mut r = rng(52);
    for k in 0..200 {
        let q = random_q(&m, &mut r);
        let qd = random_vec(&mut r, 2.0);
        let qdd = random_vec(&mut r, 5.0);
        let w = (k % 2 == 1).then(|| random_wrench(&mut r));
        let tau = rnea(&m, &mut ws, &q, &qd, &qdd, w.as_ref());
        let z = JointVec::zeros();
        let a = forward_dynamics_with_armature(&m, &mut ws, &q, &qd, &tau, w.as_ref(), &z);
        let b = forward_dynamics(&m, &mut ws, &q, &qd, &tau, w.as_ref());
        // (forward_dynamics solves by LDLᵀ: the same system, other rounding)
        assert!(
            (a - b).amax() < 1e-10 * (1.0 + b.amax()),
            "k = {k}: {a} vs {b}"
        );
        assert!((a - qdd).amax() < 1e-8 * (1.0 + qdd.amax()), "{a} vs {qdd}");
        // with an armature a, τ + a∘q̈ is what produces q̈
        let arm = JointVec::<7>::from_fn(|i, _| 0.1 + 0.5 * i as f64);
        let back = forward_dynamics_with_armature(
            &m,
            &mut ws,
            &q,
            &qd,
            &(tau + arm.component_mul(&qdd)),
            w.as_ref(),
            &arm,
        );
        assert!(
            (back - qdd).amax() < 1e-8 * (1.0 + qdd.amax()),
            "{back} vs {qdd}"
        );
    }
}

#[test]
fn a_negative_armature_that_breaks_definiteness_gives_nan_not_a_panic() {
    let m = paper();
    let mut ws = RobotWorkspace::new(&m);
    let q = m.home();
    let mm = crba(&m, &mut ws, &q);
    let a = JointVec::<7>::from_fn(|i, _| if i == 3 { -2.0 * mm[(3, 3)] } else { 0.0 });
    let z = JointVec::zeros();
    let qdd = forward_dynamics_with_armature(&m, &mut ws, &q, &z, &z, None, &a);
    assert!(qdd.iter().all(|x| x.is_nan()), "{qdd}");
}
