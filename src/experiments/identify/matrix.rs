//! The Jacobian as argmin's Gauss–Newton solver needs it: a dense matrix (nalgebra's) with
//! the argmin-math operations GN uses — transpose, product, inverse, matrix × vector. The
//! `vec` backend of argmin-math has no inverse, and its nalgebra backend is built for another
//! nalgebra than ours.
//!
//! Must not: know what the rows and columns mean.

use argmin_math::{ArgminDot, ArgminInv, ArgminTranspose};
use nalgebra::{DMatrix, DVector};

/// A dense real matrix (rows × columns).
#[derive(Debug, Clone, PartialEq)]
pub struct Matrix(pub DMatrix<f64>);

impl Matrix {
    /// A matrix from its columns (each of the same length).
    pub fn from_columns(columns: &[Vec<f64>]) -> Self {
        let rows = columns.first().map_or(0, Vec::len);
        Self(DMatrix::from_fn(rows, columns.len(), |i, j| columns[j][i]))
    }

    /// JᵀJ.
    pub fn gram(&self) -> DMatrix<f64> {
        self.0.transpose() * &self.0
    }
}

impl ArgminTranspose<Matrix> for Matrix {
    fn t(self) -> Matrix {
        Matrix(self.0.transpose())
    }
}

impl ArgminDot<Matrix, Matrix> for Matrix {
    fn dot(&self, other: &Matrix) -> Matrix {
        Matrix(&self.0 * &other.0)
    }
}

impl ArgminDot<Vec<f64>, Vec<f64>> for Matrix {
    fn dot(&self, other: &Vec<f64>) -> Vec<f64> {
        let v = DVector::from_column_slice(other);
        (&self.0 * v).iter().copied().collect()
    }
}

impl ArgminInv<Matrix> for Matrix {
    fn inv(&self) -> Result<Matrix, argmin_math::Error> {
        self.0
            .clone()
            .try_inverse()
            .filter(|m| m.iter().all(|v| v.is_finite()))
            .map(Matrix)
            .ok_or_else(|| argmin_math::Error::msg("JᵀJ is singular"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_transpose_and_inverse_agree_with_hand_values() {
        let a = Matrix::from_columns(&[vec![1.0, 0.0, 2.0], vec![0.0, 3.0, 1.0]]);
        assert_eq!(a.0.nrows(), 3);
        let g = a.clone().t().dot(&a);
        assert_eq!(g.0, DMatrix::from_row_slice(2, 2, &[5.0, 2.0, 2.0, 10.0]));
        assert_eq!(a.gram(), g.0);
        let gi = g.inv().expect("invertible");
        let id = g.dot(&gi);
        assert!((id.0 - DMatrix::identity(2, 2)).abs().max() < 1e-15);
        assert_eq!(a.dot(&vec![1.0, 1.0]), vec![1.0, 3.0, 3.0]);
        let singular = Matrix(DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0]));
        assert!(singular.inv().is_err());
    }
}
