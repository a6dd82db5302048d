//! Small dense symmetric positive-definite solves for the hot loops: an LDLᵀ factorisation of
//! a K×K matrix (K = 6 for the DLS system, K = N for the mass matrix) on plain arrays, fully
//! unrolled by the compiler for a constant K, with no square roots (one reciprocal per column).

// Index loops mirror the textbook triangular recurrences (row i, column k) one to one.
#![allow(clippy::needless_range_loop)]

use nalgebra::{SMatrix, SVector};

/// A K×K symmetric positive-definite matrix factorised as L D Lᵀ (L unit lower triangular).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Ldlt<const K: usize> {
    /// Row-major; the strict lower triangle holds L, the diagonal D.
    l: [[f64; K]; K],
    /// 1 / D_kk.
    d_inv: [f64; K],
    /// Π D_kk = det(A).
    det: f64,
}

impl<const K: usize> Ldlt<K> {
    /// Factorise in place the symmetric matrix whose lower triangle is `l` (row-major; the
    /// upper triangle is not read). `None` unless every pivot is positive and finite.
    #[inline(always)]
    pub(crate) fn factor(mut l: [[f64; K]; K]) -> Option<Self> {
        let mut d_inv = [0.0; K];
        let mut det = 1.0;
        // Right-looking: after step j, rows/columns > j hold the Schur complement.
        for j in 0..K {
            let djj = l[j][j];
            // `!(x > 0)` also rejects NaN.
            if !(djj > 0.0 && djj.is_finite()) {
                return None;
            }
            let inv = 1.0 / djj;
            d_inv[j] = inv;
            det *= djj;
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
        Some(Self { l, d_inv, det })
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

    /// det(A) = Π D_kk.
    #[inline(always)]
    pub(crate) fn det(&self) -> f64 {
        self.det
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

#[cfg(test)]
mod tests {
    use super::Ldlt;
    use nalgebra::{SMatrix, SVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn solves_like_nalgebra_cholesky_and_gives_the_determinant() {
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
            let det0 = a.determinant();
            assert!(
                (f.det() - det0).abs() < 1e-10 * det0.abs(),
                "{} vs {det0}",
                f.det()
            );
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
}
