//! Eigen-decomposition of the CMA-ES covariance (symmetric, n ≤ a few dozen in tuning) with
//! nalgebra's symmetric eigen-solver: plain sequential f64 code, so the same matrix gives the
//! same bits on every run and at any thread count.

use nalgebra::{DMatrix, SymmetricEigen};

/// Eigenvalues and eigenvectors of the symmetric `n × n` row-major matrix `a`:
/// `(values, vectors)` with `vectors[i * n + k]` the i-th component of eigenvector k.
pub fn symmetric_eigen(a: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    let eigen = SymmetricEigen::new(DMatrix::from_row_slice(n, n, a));
    let vectors = &eigen.eigenvectors;
    let row_major = (0..n * n).map(|ik| vectors[(ik / n, ik % n)]).collect();
    (eigen.eigenvalues.iter().copied().collect(), row_major)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reconstructs_a_symmetric_matrix() {
        let a = [4.0, 1.0, 0.5, 1.0, 3.0, -0.2, 0.5, -0.2, 1.0];
        let (d, v) = symmetric_eigen(&a, 3);
        for i in 0..3 {
            for j in 0..3 {
                let r: f64 = (0..3).map(|k| v[i * 3 + k] * d[k] * v[j * 3 + k]).sum();
                assert!((r - a[i * 3 + j]).abs() < 1e-12, "{i},{j}: {r}");
            }
        }
        // Orthonormal eigenvectors (columns).
        for k in 0..3 {
            for l in 0..3 {
                let dot: f64 = (0..3).map(|i| v[i * 3 + k] * v[i * 3 + l]).sum();
                let want = if k == l { 1.0 } else { 0.0 };
                assert!((dot - want).abs() < 1e-12, "{k},{l}: {dot}");
            }
        }
    }

    #[test]
    fn same_matrix_same_bits() {
        let a = [2.0, -0.3, 0.1, -0.3, 1.5, 0.4, 0.1, 0.4, 0.7];
        let bits = |(d, v): (Vec<f64>, Vec<f64>)| {
            d.iter().chain(&v).map(|x| x.to_bits()).collect::<Vec<_>>()
        };
        assert_eq!(bits(symmetric_eigen(&a, 3)), bits(symmetric_eigen(&a, 3)));
    }
}
