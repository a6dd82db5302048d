#![allow(dead_code)]
use railmill_robot::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn paper() -> Robot7 {
    Robot7::preset("paper-7dof").expect("preset")
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A random configuration inside the limits (revolute joints limited to ±π around zero for
/// the long-range ones, so the samples stay in a useful region).
pub fn random_q(m: &Robot7, r: &mut ChaCha8Rng) -> JointVec<7> {
    JointVec::from_fn(|i, _| r.random_range(m.q_min()[i]..m.q_max()[i]))
}

pub fn random_vec(r: &mut ChaCha8Rng, scale: f64) -> JointVec<7> {
    JointVec::from_fn(|_, _| r.random_range(-scale..scale))
}
