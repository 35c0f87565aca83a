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
pub(crate) fn nnls(a: &DMatrix<f64>, y: &DVector<f64>) -> (DVector<f64>, Vec<bool>) {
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

    /// a₁ = (1, 1, 0), a₂ = (0, 1, 1), y = (2, 1, −1). Unconstrained: AᵀA = [[2, 1], [1, 2]],
    /// Aᵀy = (3, 0), so x = (2, −1); with x ≥ 0, x₂ is bound at 0 and x₁ = a₁·y/‖a₁‖² = 3/2,
    /// residual r = (½, −½, −1), a₂·r = −3/2 < 0 (so x₂ may not enter).
    fn two_columns() -> (DMatrix<f64>, DVector<f64>) {
        let a = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 1.0, 1.0, 0.0, 1.0]);
        (a, DVector::from_column_slice(&[2.0, 1.0, -1.0]))
    }

    #[test]
    fn hand_solved_problem_with_one_bound_coefficient() {
        let (a, y) = two_columns();
        let (x, free) = nnls(&a, &y);
        assert_eq!(free, vec![true, false]);
        assert!((x[0] - 1.5).abs() < 1e-14 && x[1] == 0.0, "{x}");
        let w = a.transpose() * (&y - &a * &x);
        assert!(w[0].abs() < 1e-14 && (w[1] + 1.5).abs() < 1e-14, "{w}");
        // Columns scaled by 1e-6 and 1e6 (as the AVLR terms differ by many decades): the
        // solution scales inversely, the free set is the same.
        let mut scaled = a.clone();
        scaled.column_mut(0).scale_mut(1e-6);
        scaled.column_mut(1).scale_mut(1e6);
        let (xs, free_s) = nnls(&scaled, &y);
        assert_eq!(free_s, free);
        assert!((xs[0] / 1.5e6 - 1.0).abs() < 1e-14 && xs[1] == 0.0, "{xs}");
    }

    #[test]
    fn every_coefficient_is_bound_when_the_data_lie_in_the_negative_cone() {
        // Aᵀy = (−4, −5) ≤ 0, so ‖y − Ax‖² = ‖y‖² − 2xᵀAᵀy + ‖Ax‖² ≥ ‖y‖² for x ≥ 0: x = 0.
        let (a, _) = two_columns();
        let y = -(&a * DVector::from_column_slice(&[1.0, 2.0]));
        let (x, free) = nnls(&a, &y);
        assert_eq!(free, vec![false, false]);
        assert_eq!(x, DVector::zeros(2));
        // A zero column is never freed.
        let a = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        let (x, free) = nnls(&a, &DVector::from_column_slice(&[1.0, 3.0, 5.0]));
        assert_eq!(free, vec![true, false]);
        assert!((x[0] - 2.0).abs() < 1e-14 && x[1] == 0.0, "{x}");
    }

    #[test]
    fn interior_solution_is_the_unconstrained_least_squares_one() {
        // Columns 1, t, t², 1/t at t = τ/12, τ = 1…12, data from positive coefficients plus a
        // perturbation small enough to keep the unconstrained solution positive.
        let rows = 12;
        let a = DMatrix::from_fn(rows, 4, |i, j| {
            let t = (i + 1) as f64 / rows as f64;
            [1.0, t, t * t, 1.0 / t][j]
        });
        let truth = DVector::from_column_slice(&[2.0, 1.0, 0.5, 0.1]);
        let y = &a * &truth + DVector::from_fn(rows, |i, _| 1e-3 * ((i as f64) * 1.7).sin());
        // Independent reference: the normal equations by Cholesky.
        let unconstrained = (a.transpose() * &a)
            .cholesky()
            .unwrap()
            .solve(&(a.transpose() * &y));
        assert!(unconstrained.iter().all(|&v| v > 0.0), "{unconstrained}");
        let (x, free) = nnls(&a, &y);
        assert!(free.iter().all(|&f| f));
        for (got, want) in x.iter().zip(unconstrained.iter()) {
            assert!((got / want - 1.0).abs() < 1e-9, "{got} vs {want}");
        }
    }

    #[test]
    fn solutions_satisfy_the_optimality_conditions() {
        // NNLS is convex, so x is optimal iff x ≥ 0, w = Aᵀ(y − Ax) = 0 where x > 0 and w ≤ 0
        // where x = 0 (Karush–Kuhn–Tucker). 200 seeded problems, 10 × 5, entries uniform in
        // [0, 1), data uniform in [−1, 1): a mix of free sets.
        use rand::Rng;
        let mut rng = crate::sim::rng::stream(17, 0);
        let mut free_counts = [0usize; 6];
        for _ in 0..200 {
            let a = DMatrix::from_fn(10, 5, |_, _| rng.random::<f64>());
            let y = DVector::from_fn(10, |_, _| 2.0 * rng.random::<f64>() - 1.0);
            let (x, free) = nnls(&a, &y);
            let w = a.transpose() * (&y - &a * &x);
            for j in 0..5 {
                assert!(x[j] >= 0.0);
                if free[j] {
                    assert!(x[j] > 0.0 && w[j].abs() < 1e-12, "free {j}: {x} {w}");
                } else {
                    assert!(x[j] == 0.0 && w[j] < 1e-12, "bound {j}: {x} {w}");
                }
            }
            free_counts[free.iter().filter(|&&f| f).count()] += 1;
            // A warm start from the solution's free set, from all free and from none gives
            // the same solution.
            for hint in [free.clone(), vec![true; 5], vec![false; 5]] {
                let (xh, fh) = nnls_from(&a, &y, Some(&hint));
                assert_eq!(fh, free);
                assert!((&xh - &x).amax() <= 1e-12 * (1.0 + x.amax()), "{xh} vs {x}");
            }
        }
        // The problems exercise several sizes of the free set.
        assert!(
            free_counts.iter().filter(|&&c| c > 0).count() >= 3,
            "{free_counts:?}"
        );
    }
}
