//! Small dense symmetric positive-definite solves for the hot loops: an LDLᵀ factorisation of
//! a K×K matrix (K = 6 for the DLS system, K = N for the mass matrix) on plain arrays, fully
//! unrolled by the compiler for a constant K, with no square roots (one reciprocal per column).

// Index loops mirror the textbook triangular recurrences (row i, column k) one to one.
#![allow(clippy::needless_range_loop)]

use nalgebra::{SMatrix, SVector};

use crate::lanes::Lanes;

/// A K×K symmetric positive-definite matrix factorised as L D Lᵀ (L unit lower triangular).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Ldlt<const K: usize> {
    /// Row-major; the strict lower triangle holds L, the diagonal D.
    l: [[f64; K]; K],
    /// 1 / D_kk.
    d_inv: [f64; K],
}

impl<const K: usize> Ldlt<K> {
    /// Factorise in place the symmetric matrix whose lower triangle is `l` (row-major; the
    /// upper triangle is not read). `None` unless every pivot is positive and finite.
    #[inline(always)]
    pub(crate) fn factor(mut l: [[f64; K]; K]) -> Option<Self> {
        let mut d_inv = [0.0; K];
        // Right-looking: after step j, rows/columns > j hold the Schur complement.
        for j in 0..K {
            let djj = l[j][j];
            // `!(x > 0)` also rejects NaN.
            if !(djj > 0.0 && djj.is_finite()) {
                return None;
            }
            let inv = 1.0 / djj;
            d_inv[j] = inv;
            for i in j + 1..K {
                let t = l[i][j]; // L_ij D_j
                let lij = t * inv;
                l[i][j] = lij;
                // A_ik −= L_ij D_j L_kj for j < k ≤ i; L_kj D_j is l[k][j]·D_j for k < i (row k
                // is already scaled) and t for k = i.
                for k in j + 1..=i {
                    l[i][k] -= lij * if k < i { l[k][j] * djj } else { t };
                }
            }
        }
        Some(Self { l, d_inv })
    }

    /// Factorise a symmetric nalgebra matrix (its lower triangle is read).
    #[inline(always)]
    pub(crate) fn from_matrix(a: &SMatrix<f64, K, K>) -> Option<Self> {
        Self::shifted(a, 0.0)
    }

    /// Factorise A + σ I for a symmetric nalgebra matrix A (its lower triangle is read).
    #[inline(always)]
    pub(crate) fn shifted(a: &SMatrix<f64, K, K>, sigma: f64) -> Option<Self> {
        let mut rows = [[0.0; K]; K];
        for (i, row) in rows.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate().take(i + 1) {
                *x = a[(i, j)];
            }
            row[i] += sigma;
        }
        Self::factor(rows)
    }

    /// A⁻¹ b.
    #[inline]
    pub(crate) fn solve(&self, b: &SVector<f64, K>) -> SVector<f64, K> {
        let mut x = [0.0; K];
        // L z = b.
        for i in 0..K {
            let mut s = b[i];
            for k in 0..i {
                s -= self.l[i][k] * x[k];
            }
            x[i] = s;
        }
        // D y = z.
        for i in 0..K {
            x[i] *= self.d_inv[i];
        }
        // Lᵀ x = y.
        for i in (0..K).rev() {
            let mut s = x[i];
            for k in i + 1..K {
                s -= self.l[k][i] * x[k];
            }
            x[i] = s;
        }
        SVector::<f64, K>::from(x)
    }
}

/// A column of 6 values: rows 0–3 in a 4-lane group, rows 4–5 in a 2-lane group
/// ([`Lanes`]).
pub(crate) struct Col<L: Lanes> {
    pub(crate) lo: L::V4,
    pub(crate) hi: L::V2,
}

impl<L: Lanes> Clone for Col<L> {
    #[inline(always)]
    fn clone(&self) -> Self {
        *self
    }
}
impl<L: Lanes> Copy for Col<L> {}

impl<L: Lanes> Col<L> {
    #[inline(always)]
    pub(crate) fn new(l: L, a: [f64; 6]) -> Self {
        Self {
            lo: l.v4([a[0], a[1], a[2], a[3]]),
            hi: l.v2([a[4], a[5]]),
        }
    }
    /// Entry `i`.
    #[inline(always)]
    pub(crate) fn get(self, l: L, i: usize) -> f64 {
        if i < 4 {
            l.a4(self.lo)[i]
        } else {
            l.a2(self.hi)[i - 4]
        }
    }
    /// Entry `i` set to `x`.
    #[inline(always)]
    fn set(&mut self, l: L, i: usize, x: f64) {
        if i < 4 {
            let mut a = l.a4(self.lo);
            a[i] = x;
            self.lo = l.v4(a);
        } else {
            let mut a = l.a2(self.hi);
            a[i - 4] = x;
            self.hi = l.v2(a);
        }
    }
    /// `self · s`.
    #[inline(always)]
    pub(crate) fn scale(self, l: L, s: f64) -> Self {
        Self {
            lo: l.mul4(self.lo, l.splat4(s)),
            hi: l.mul2(self.hi, l.splat2(s)),
        }
    }
    /// `self − a · s` (a product, then a difference).
    #[inline(always)]
    pub(crate) fn sub_scaled(self, l: L, a: Self, s: f64) -> Self {
        Self {
            lo: l.sub4(self.lo, l.mul4(a.lo, l.splat4(s))),
            hi: l.sub2(self.hi, l.mul2(a.hi, l.splat2(s))),
        }
    }
    /// Σ self_i b_i, summed in the fixed order ((p0 + p2) + p4) + ((p1 + p3) + p5).
    #[inline(always)]
    pub(crate) fn dot(self, l: L, b: Self) -> f64 {
        let p = l.a4(l.mul4(self.lo, b.lo));
        let q = l.a2(l.mul2(self.hi, b.hi));
        ((p[0] + p[2]) + q[0]) + ((p[1] + p[3]) + q[1])
    }
}

/// A 6×6 symmetric positive-definite system `[A | b]` held by columns (`c[k]` = column k of A
/// for k < 6, `c[6]` = b), solved by fraction-free (Bareiss) **Gauss–Jordan** elimination
/// without pivoting, written for a short chain of dependent operations (this solve is
/// latency-bound).
///
/// Step j replaces every later column k (b included), in every row i ≠ j, by
///   c_k,i ← (Δ_{j+1} c_k,i − c_j,i c_k,j) / Δ_j,
/// and leaves row j as it is, where Δ_{j+1} = c_j,j is the j-th pivot, which is the leading
/// (j+1)×(j+1) principal minor of A (Δ_0 = 1). With M the ordinary (divided) Gauss–Jordan
/// values after step j, the entries are Δ_{j+1} M (rows below j: Δ_{j+1} times the Schur
/// complement, as in Bareiss's Gaussian elimination; rows above: Δ_{j+1} times A₀₀⁻¹ A₀ₖ), so
/// after the last step b holds Δ_6 x and x = b / Δ_6: no back substitution. The division is
/// by the pivot of the step before, whose reciprocal is ready a step ahead, so each step's
/// chain is a multiply, a subtract and a multiply. A is positive definite iff every Δ_k > 0
/// (Sylvester), and det A = Δ_6 comes out of the last step.
pub(crate) struct Spd6System<L: Lanes> {
    l: L,
    /// Columns of `[A | b]`, eliminated in place by [`Spd6System::eliminate`] (the columns
    /// k ≤ j are not kept meaningful after step j: they are never read again).
    pub(crate) c: [Col<L>; 7],
    /// 1 / Δ_{k+1} (the reciprocal of pivot k) after elimination.
    inv: [f64; 6],
}

impl<L: Lanes> Clone for Spd6System<L> {
    #[inline(always)]
    fn clone(&self) -> Self {
        *self
    }
}
impl<L: Lanes> Copy for Spd6System<L> {}

impl<L: Lanes> Spd6System<L> {
    #[inline(always)]
    pub(crate) fn new(l: L, c: [Col<L>; 7]) -> Self {
        Self {
            l,
            c,
            inv: [0.0; 6],
        }
    }

    /// A += σ I.
    #[inline(always)]
    pub(crate) fn add_diagonal(&mut self, sigma: f64) {
        let l = self.l;
        for k in 0..6 {
            let x = self.c[k].get(l, k) + sigma;
            self.c[k].set(l, k, x);
        }
    }

    /// Elimination step `J` with pivot `p` = Δ_{J+1} and `inv_prev` = 1/Δ_J. Returns the next
    /// pivot Δ_{J+2} (computed in scalars from the same formula, for a short chain; for J = 5
    /// unused). The pivots are checked together after the last step ([`Spd6System::eliminate`]):
    /// a step after a zero, negative or non-finite pivot computes garbage (IEEE arithmetic does
    /// not trap), which is then discarded.
    #[inline(always)]
    fn step<const J: usize>(&mut self, p: f64, inv_prev: f64) -> f64 {
        let l = self.l;
        // The reciprocal for the next step's scaling (off this step's chain).
        self.inv[J] = 1.0 / p;
        let cj = self.c[J];
        let next = if J < 5 {
            let d = self.c[J + 1].get(l, J + 1);
            let x = cj.get(l, J + 1) * self.c[J + 1].get(l, J);
            let t = p * d - x;
            if J == 0 { t } else { t * inv_prev }
        } else {
            0.0
        };
        for k in J + 1..7 {
            let a = self.c[k].get(l, J);
            let ck = &mut self.c[k];
            let t = l.sub4(l.mul4(ck.lo, l.splat4(p)), l.mul4(cj.lo, l.splat4(a)));
            ck.lo = if J == 0 {
                t
            } else {
                l.mul4(t, l.splat4(inv_prev))
            };
            let t = l.sub2(l.mul2(ck.hi, l.splat2(p)), l.mul2(cj.hi, l.splat2(a)));
            ck.hi = if J == 0 {
                t
            } else {
                l.mul2(t, l.splat2(inv_prev))
            };
            // Row J (the pivot row) stays as it was (the formula would give 0 there).
            ck.set(l, J, a);
        }
        next
    }

    /// Eliminate in place; `Some(det A)` (= Δ_6), `None` unless A is positive definite (every
    /// leading principal minor positive and finite, Sylvester's criterion; checked once, after
    /// the last step, so that no test sits between the steps).
    #[inline(always)]
    pub(crate) fn eliminate(&mut self) -> Option<f64> {
        let p0 = self.c[0].get(self.l, 0);
        let p1 = self.step::<0>(p0, 1.0);
        let p2 = self.step::<1>(p1, self.inv[0]);
        let p3 = self.step::<2>(p2, self.inv[1]);
        let p4 = self.step::<3>(p3, self.inv[2]);
        let p5 = self.step::<4>(p4, self.inv[3]);
        self.step::<5>(p5, self.inv[4]);
        // x is positive and finite (subnormals included) iff its bit pattern minus one, as an
        // unsigned integer, is below that of f64::MAX: +0 wraps round to u64::MAX, negatives
        // have the sign bit set, +∞ and NaN lie above f64::MAX. One test for the six pivots (the
        // compiler turns `x > 0 && x.is_finite()` into a longer integer classification each).
        let key = |x: f64| x.to_bits().wrapping_sub(1);
        let worst = key(p0)
            .max(key(p1))
            .max(key(p2))
            .max(key(p3))
            .max(key(p4))
            .max(key(p5));
        if worst < f64::MAX.to_bits() {
            Some(p5)
        } else {
            None
        }
    }

    /// A⁻¹ b, after a successful [`Spd6System::eliminate`]: the eliminated b (= Δ_6 x) times
    /// 1/Δ_6.
    #[inline(always)]
    pub(crate) fn solution(&self) -> Col<L> {
        self.c[6].scale(self.l, self.inv[5])
    }
}

#[cfg(test)]
mod tests {
    use super::{Col, Ldlt, Spd6System};
    #[cfg(target_arch = "x86_64")]
    use crate::lanes::Avx2;
    use crate::lanes::{Lanes, Portable};
    use nalgebra::{SMatrix, SVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn solves_like_nalgebra_cholesky() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..200 {
            let g = SMatrix::<f64, 7, 7>::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let a = g * g.transpose() + SMatrix::<f64, 7, 7>::identity() * 0.05;
            let b = SVector::<f64, 7>::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let f = Ldlt::from_matrix(&a).expect("positive definite");
            let x = f.solve(&b);
            let x0 = a.cholesky().unwrap().solve(&b);
            let tol = 1e-10 * (1.0 + x0.amax());
            assert!((x - x0).amax() < tol, "{x} vs {x0}");
            assert!((a * x - b).amax() < 1e-10);
        }
    }

    #[test]
    fn rejects_matrices_that_are_not_positive_definite() {
        let mut a = SMatrix::<f64, 6, 6>::identity();
        a[(3, 3)] = -1.0;
        assert!(Ldlt::from_matrix(&a).is_none());
        a[(3, 3)] = 0.0;
        assert!(Ldlt::from_matrix(&a).is_none());
        a[(3, 3)] = f64::NAN;
        assert!(Ldlt::from_matrix(&a).is_none());
        // Semidefinite: rank 1.
        let v = SVector::<f64, 6>::from_fn(|i, _| i as f64 + 1.0);
        assert!(Ldlt::from_matrix(&(v * v.transpose())).is_none());
    }

    /// A random symmetric positive-definite 6×6 matrix, rows and columns scaled by up to
    /// 10^±2 (the DLS system's scales differ by the joint weights).
    fn random_spd6(rng: &mut ChaCha8Rng) -> SMatrix<f64, 6, 6> {
        let g = SMatrix::<f64, 6, 6>::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let d = SMatrix::<f64, 6, 6>::from_diagonal(&SVector::<f64, 6>::from_fn(|_, _| {
            10f64.powf(rng.random_range(-2.0..2.0))
        }));
        d * (g * g.transpose() + SMatrix::<f64, 6, 6>::identity() * 0.05) * d
    }

    fn system<L: Lanes>(l: L, a: &SMatrix<f64, 6, 6>, b: &SVector<f64, 6>) -> Spd6System<L> {
        let mut cols = [Col::new(l, [0.0; 6]); 7];
        for (k, c) in cols.iter_mut().take(6).enumerate() {
            *c = Col::new(l, a.column(k).into_owned().into());
        }
        cols[6] = Col::new(l, (*b).into());
        Spd6System::new(l, cols)
    }

    fn solve<L: Lanes>(
        l: L,
        a: &SMatrix<f64, 6, 6>,
        b: &SVector<f64, 6>,
    ) -> Option<(f64, [f64; 6])> {
        let mut s = system(l, a, b);
        let det = s.eliminate()?;
        let x = s.solution();
        Some((det, std::array::from_fn(|i| x.get(l, i))))
    }

    #[test]
    fn spd6_system_solves_like_nalgebra_cholesky_and_gives_the_determinant() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..500 {
            let a = random_spd6(&mut rng);
            let b = SVector::<f64, 6>::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let (det, x) = solve(Portable::new(), &a, &b).expect("positive definite");
            let x = SVector::<f64, 6>::from(x);
            let x0 = a.cholesky().unwrap().solve(&b);
            assert!((x - x0).amax() < 1e-9 * x0.amax(), "{x} vs {x0}");
            let det0 = a.determinant();
            assert!((det - det0).abs() < 1e-10 * det0, "{det} vs {det0}");
            // The plain-array lanes (other targets) give the same bits.
            let (det1, x1) = solve(crate::lanes::scalar::Scalar, &a, &b).unwrap();
            assert_eq!(det1.to_bits(), det.to_bits());
            for i in 0..6 {
                assert_eq!(x1[i].to_bits(), x[i].to_bits());
            }
            // The AVX2 lanes give the same bits.
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: AVX2 has just been detected, the contract of `new_unchecked`.
                let avx = unsafe { Avx2::new_unchecked() };
                let (det2, x2) = solve(avx, &a, &b).unwrap();
                assert_eq!(det2.to_bits(), det.to_bits());
                for i in 0..6 {
                    assert_eq!(x2[i].to_bits(), x[i].to_bits());
                }
            }
        }
    }

    #[test]
    fn spd6_system_rejects_matrices_that_are_not_positive_definite() {
        let b = SVector::<f64, 6>::from_element(1.0);
        for (i, bad) in [
            (0, -1.0),
            (3, 0.0),
            (5, -1e-3),
            (2, f64::NAN),
            (4, f64::INFINITY),
        ] {
            let mut a = SMatrix::<f64, 6, 6>::identity();
            a[(i, i)] = bad;
            assert!(
                solve(Portable::new(), &a, &b).is_none(),
                "a[{i}][{i}] = {bad}"
            );
        }
        // Semidefinite: rank 1.
        let v = SVector::<f64, 6>::from_fn(|i, _| i as f64 + 1.0);
        assert!(solve(Portable::new(), &(v * v.transpose()), &b).is_none());
        // Indefinite with a positive diagonal.
        let mut a = SMatrix::<f64, 6, 6>::identity();
        a[(1, 4)] = 2.0;
        a[(4, 1)] = 2.0;
        assert!(solve(Portable::new(), &a, &b).is_none());
    }
}
