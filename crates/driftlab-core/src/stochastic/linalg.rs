//! Small dense linear-algebra helpers shared by the numerics: a bounded SVD, the square root
//! and pseudo-inverse of symmetric matrices, Jacobi scaling.

use nalgebra::{DMatrix, DVector, SymmetricEigen};

/// Thin SVD with an iteration limit; `None` for non-finite input or no convergence (which
/// nalgebra's unbounded `svd` would turn into an endless loop).
pub(crate) fn svd(m: DMatrix<f64>) -> Option<nalgebra::SVD<f64, nalgebra::Dyn, nalgebra::Dyn>> {
    if m.iter().any(|x| !x.is_finite()) {
        return None;
    }
    m.try_svd(true, true, f64::EPSILON, 10_000)
}

/// W^{1/2} of a symmetric positive semi-definite W (eigenvalues below 1e-14 of the largest
/// set to 0).
pub(crate) fn symmetric_sqrt(w: &DMatrix<f64>) -> DMatrix<f64> {
    let sym = (w + w.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym);
    let max = eig.eigenvalues.iter().fold(0.0f64, |a, &x| a.max(x));
    let root = eig
        .eigenvalues
        .map(|x| if x > 1e-14 * max { x.sqrt() } else { 0.0 });
    &eig.eigenvectors * DMatrix::from_diagonal(&root) * eig.eigenvectors.transpose()
}

/// Pseudo-inverse of a square matrix by SVD (singular values below 1e-12 of the largest
/// treated as 0).
pub(crate) fn pseudo_inverse(m: &DMatrix<f64>) -> DMatrix<f64> {
    let Some(svd) = svd(m.clone()) else {
        return DMatrix::from_element(m.ncols(), m.nrows(), f64::NAN);
    };
    let max = svd.singular_values.iter().fold(0.0f64, |a, &x| a.max(x));
    let inv = svd
        .singular_values
        .map(|x| if x > 1e-12 * max { 1.0 / x } else { 0.0 });
    svd.v_t.expect("v_t").transpose() * DMatrix::from_diagonal(&inv) * svd.u.expect("u").transpose()
}

/// Jacobi scaling S = diag(1/√M_kk) (1 where M_kk is 0 or not finite).
pub(crate) fn jacobi_scaling(m: &DMatrix<f64>) -> DVector<f64> {
    DVector::from_iterator(
        m.nrows(),
        (0..m.nrows()).map(|k| {
            let d = m[(k, k)].abs();
            if d > 0.0 && d.is_finite() {
                1.0 / d.sqrt()
            } else {
                1.0
            }
        }),
    )
}
