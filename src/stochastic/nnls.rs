//! Non-negative least squares: min ‖y − Ax‖ subject to x ≥ 0, by Lawson & Hanson's
//! active-set algorithm, optionally warm-started from a guess of the free set. Used for the
//! GMWM's amplitudes (variable projection) and the AVLR fit of the Allan variance.

use nalgebra::{DMatrix, DVector};

use crate::stochastic::linalg::svd;

/// [`nnls`], trying the free set `hint` first: if the least-squares solution on it is
/// positive and satisfies the optimality conditions (no bound coefficient would decrease the
/// residual), it is the solution; otherwise the full algorithm runs.
pub(crate) fn nnls_from(
    a: &DMatrix<f64>,
    y: &DVector<f64>,
    hint: Option<&[bool]>,
) -> (DVector<f64>, Vec<bool>) {
    let n = a.ncols();
    if let Some(free) = hint.filter(|h| h.len() == n && h.iter().any(|&f| f)) {
        let cols: Vec<usize> = (0..n).filter(|&j| free[j]).collect();
        let norms: Vec<f64> = (0..n).map(|j| a.column(j).norm()).collect();
        if cols.iter().all(|&j| norms[j] > 0.0) {
            let mut sub = DMatrix::zeros(a.nrows(), cols.len());
            for (k, &j) in cols.iter().enumerate() {
                sub.set_column(k, &(a.column(j) / norms[j]));
            }
            if let Some(sol) = svd(sub).and_then(|d| d.solve(y, 1e-14).ok())
                && sol.iter().all(|&v| v > 0.0)
            {
                let mut x = DVector::zeros(n);
                for (k, &j) in cols.iter().enumerate() {
                    x[j] = sol[k] / norms[j];
                }
                let residual = y - a * &x;
                let tol = 1e-13 * (1.0 + y.norm()) * (n.max(1) as f64);
                let optimal = (0..n).all(|j| {
                    free[j] || norms[j] == 0.0 || a.column(j).dot(&residual) / norms[j] <= tol
                });
                if optimal {
                    return (x, free.to_vec());
                }
            }
        }
    }
    nnls(a, y)
}

/// Non-negative least squares min ‖y − Ax‖ subject to x ≥ 0 (Lawson & Hanson's active-set
/// algorithm on the column-normalised A; least-squares sub-problems by SVD). Returns x and
/// which entries are free (in the passive set).
fn nnls(a: &DMatrix<f64>, y: &DVector<f64>) -> (DVector<f64>, Vec<bool>) {
    let n = a.ncols();
    let norms: Vec<f64> = (0..n).map(|j| a.column(j).norm()).collect();
    let mut an = a.clone();
    for (j, &nj) in norms.iter().enumerate() {
        if nj > 0.0 {
            an.column_mut(j).unscale_mut(nj);
        }
    }
    let mut x = DVector::zeros(n);
    let mut passive = vec![false; n];
    let tol = 1e-13 * (1.0 + y.norm()) * (n.max(1) as f64);
    let sub_solve = |passive: &[bool]| -> DVector<f64> {
        let cols: Vec<usize> = (0..n).filter(|&j| passive[j]).collect();
        let mut sub = DMatrix::zeros(an.nrows(), cols.len());
        for (k, &j) in cols.iter().enumerate() {
            sub.set_column(k, &an.column(j));
        }
        let sol = svd(sub)
            .and_then(|d| d.solve(y, 1e-14).ok())
            .unwrap_or_else(|| DVector::zeros(cols.len()));
        let mut s = DVector::zeros(n);
        for (k, &j) in cols.iter().enumerate() {
            s[j] = sol[k];
        }
        s
    };
    let mut outer = 0;
    loop {
        let w = an.transpose() * (y - &an * &x);
        let pick = (0..n)
            .filter(|&j| !passive[j] && norms[j] > 0.0 && w[j] > tol)
            .max_by(|&i, &j| w[i].total_cmp(&w[j]).then(j.cmp(&i)));
        let Some(t) = pick else { break };
        outer += 1;
        if outer > 3 * n + 3 {
            break;
        }
        passive[t] = true;
        let mut inner = 0;
        loop {
            let s = sub_solve(&passive);
            if (0..n).all(|j| !passive[j] || s[j] > 0.0) {
                x = s;
                break;
            }
            inner += 1;
            // Step from x towards s until the first passive entry reaches 0; it leaves the
            // passive set (with any other that reached 0).
            let mut alpha = f64::INFINITY;
            let mut leaving = usize::MAX;
            for j in 0..n {
                if passive[j] && s[j] <= 0.0 {
                    let denom = x[j] - s[j];
                    let ratio = if denom > 0.0 { x[j] / denom } else { 0.0 };
                    if ratio < alpha {
                        alpha = ratio;
                        leaving = j;
                    }
                }
            }
            for j in 0..n {
                x[j] += alpha * (s[j] - x[j]);
            }
            x[leaving] = 0.0;
            for j in 0..n {
                if passive[j] && x[j] <= 0.0 {
                    passive[j] = false;
                    x[j] = 0.0;
                }
            }
            if inner > 3 * n + 3 {
                break;
            }
        }
    }
    for (j, &nj) in norms.iter().enumerate() {
        if nj > 0.0 {
            x[j] /= nj;
        }
        if !passive[j] {
            x[j] = 0.0;
        }
    }
    (x, passive)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nnls_solves_constrained_least_squares() {
        // y = A·(1, 0, 2) + a residual pushing the second coefficient negative.
        let a = DMatrix::from_row_slice(
            4,
            3,
            &[
                1.0, 0.5, 0.0, //
                0.0, 1.0, 1.0, //
                1.0, 0.0, 1.0, //
                0.5, 1.0, 0.0,
            ],
        );
        let y = &a * DVector::from_column_slice(&[1.0, 0.0, 2.0])
            - DVector::from_column_slice(&[0.1, 0.3, 0.0, 0.4]);
        let (x, free) = nnls(&a, &y);
        assert!(x.iter().all(|&v| v >= 0.0));
        assert_eq!(free, vec![true, false, true]);
        // KKT: the gradient Aᵀ(y − Ax) is 0 on the free set and ≤ 0 on the bound one.
        let w = a.transpose() * (&y - &a * &x);
        assert!(
            w[0].abs() < 1e-12 && w[2].abs() < 1e-12 && w[1] < 0.0,
            "{w}"
        );
        // Unconstrained case: the ordinary least-squares solution.
        let y = &a * DVector::from_column_slice(&[1.0, 2.0, 3.0]);
        let (x, free) = nnls(&a, &y);
        assert!(free.iter().all(|&f| f));
        assert!((x - DVector::from_column_slice(&[1.0, 2.0, 3.0])).amax() < 1e-12);
    }
}
