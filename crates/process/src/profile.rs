//! Deterministic profiles along the pass: piecewise-linear knots `[s_mm, value]`, held beyond
//! the ends. Used for the rail's registration / straightness error along n (`edge_error.knots_mm`)
//! and the thin edge's stiffness factor along s (`contact.k_edge_factor`).

use railmill_core::spec::Checker;

use crate::error::ProcessError;

/// A piecewise-linear profile in SI arc length (m) → value (the caller's unit).
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    s: Vec<f64>,
    v: Vec<f64>,
    empty_value: f64,
}

impl Profile {
    /// From knots `[s_mm, value]` (value scaled by `scale`); `empty_value` where there are no knots.
    pub fn from_knots_mm(knots: &[[f64; 2]], scale: f64, empty_value: f64) -> Self {
        Self {
            s: knots.iter().map(|k| k[0] * 1e-3).collect(),
            v: knots.iter().map(|k| k[1] * scale).collect(),
            empty_value,
        }
    }

    /// Whether the profile has no knots (constant `empty_value`).
    pub fn is_empty(&self) -> bool {
        self.s.is_empty()
    }

    /// Value at s (m); allocation-free.
    #[inline]
    pub fn at(&self, s: f64) -> f64 {
        let n = self.s.len();
        if n == 0 {
            return self.empty_value;
        }
        if s.is_nan() || s <= self.s[0] {
            return self.v[0];
        }
        if s >= self.s[n - 1] {
            return self.v[n - 1];
        }
        // the first knot beyond s (s[0] < s < s[n−1], so 1 ≤ i ≤ n−1): the knots are sorted, so
        // it is the number of knots at or before s, which a short profile (the presets have
        // 6) counts without the binary search's branches
        let i = if n <= 16 {
            self.s.iter().filter(|&&x| x <= s).count()
        } else {
            self.s.partition_point(|&x| x <= s)
        };
        let (s0, s1) = (self.s[i - 1], self.s[i]);
        let (v0, v1) = (self.v[i - 1], self.v[i]);
        v0 + (v1 - v0) * (s - s0) / (s1 - s0)
    }
}

/// Check knots `[s_mm, value]`: finite, s strictly increasing, values within `lo ..= hi`.
pub(crate) fn check_knots(
    origin: &str,
    key: &str,
    knots: &[[f64; 2]],
    lo: f64,
    hi: f64,
) -> Result<(), ProcessError> {
    let chk = Checker::new(origin);
    for (i, k) in knots.iter().enumerate() {
        chk.range(&format!("{key}[{i}][0] (s_mm)"), k[0], -1.0e3, 4.1e4)?;
        chk.range(&format!("{key}[{i}][1]"), k[1], lo, hi)?;
        if i > 0 && k[0] <= knots[i - 1][0] {
            return Err(ProcessError::Invalid {
                origin: origin.to_string(),
                message: format!(
                    "`{key}`: knot {i} at s = {} mm does not follow knot {} at s = {} mm (s must increase)",
                    k[0],
                    i - 1,
                    knots[i - 1][0]
                ),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn knots_interpolate_and_hold() {
        let p = Profile::from_knots_mm(&[[0.0, 1.0], [100.0, 3.0], [200.0, 2.0]], 1e-3, 0.0);
        assert_eq!(p.at(-1.0), 1e-3);
        assert!((p.at(0.05) - 2e-3).abs() < 1e-15);
        assert!((p.at(0.15) - 2.5e-3).abs() < 1e-15);
        assert_eq!(p.at(5.0), 2e-3);
        assert_eq!(p.at(f64::INFINITY), 2e-3);
        let e = Profile::from_knots_mm(&[], 1.0, 1.0);
        assert!(e.is_empty());
        assert_eq!(e.at(0.3), 1.0);
        assert!(check_knots("t", "k", &[[0.0, 1.0], [0.0, 2.0]], 0.0, 5.0).is_err());
        assert!(check_knots("t", "k", &[[0.0, 1.0], [1.0, 9.0]], 0.0, 5.0).is_err());
        assert!(check_knots("t", "k", &[[0.0, 1.0], [1.0, 2.0]], 0.0, 5.0).is_ok());
    }

    #[test]
    fn the_knot_count_and_the_binary_search_give_the_same_values() {
        use rand::{Rng, SeedableRng};
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for n in [1usize, 2, 3, 6, 15, 16, 17, 40] {
            let mut s_mm = 0.0;
            let knots: Vec<[f64; 2]> = (0..n)
                .map(|_| {
                    s_mm += r.random_range(0.5..50.0);
                    [s_mm, r.random_range(-3.0..3.0)]
                })
                .collect();
            let p = Profile::from_knots_mm(&knots, 1e-3, 0.0);
            let by_search = |s: f64| {
                if s.is_nan() || s <= p.s[0] {
                    return p.v[0];
                }
                if s >= p.s[n - 1] {
                    return p.v[n - 1];
                }
                let i = p.s.partition_point(|&x| x <= s);
                let (s0, s1) = (p.s[i - 1], p.s[i]);
                let (v0, v1) = (p.v[i - 1], p.v[i]);
                v0 + (v1 - v0) * (s - s0) / (s1 - s0)
            };
            let mut xs: Vec<f64> =
                p.s.iter()
                    .flat_map(|&x| [x, x.next_down(), x.next_up()])
                    .collect();
            xs.extend((0..200).map(|_| r.random_range(-0.01..s_mm * 1e-3 + 0.01)));
            for s in xs {
                assert_eq!(p.at(s), by_search(s), "n = {n}, s = {s}");
            }
        }
    }
}
