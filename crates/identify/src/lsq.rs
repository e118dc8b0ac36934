//! Least squares by Householder QR (nalgebra), with the statistics the report needs.

use nalgebra::{DMatrix, DVector};

/// Solution of min ‖A x − y‖ and its statistics.
#[derive(Debug, Clone)]
pub struct LeastSquares {
    /// Estimated parameters.
    pub x: Vec<f64>,
    /// Residual sum of squares.
    pub ss_res: f64,
    /// Total sum of squares of y about its mean.
    pub ss_tot: f64,
    /// Diagonal of (AᵀA)⁻¹ (multiply by σ² for variances).
    pub cov_diag: Vec<f64>,
    /// Condition number of A with its columns scaled to unit norm (units drop out).
    pub condition_number: f64,
    /// Column norms of A.
    pub column_norms: Vec<f64>,
    /// Right singular vector of the smallest singular value of the scaled A.
    pub weakest_direction: Vec<f64>,
    /// Rows.
    pub rows: usize,
}

impl LeastSquares {
    /// R² = 1 − SS_res/SS_tot.
    pub fn r_squared(&self) -> f64 {
        if self.ss_tot > 0.0 {
            1.0 - self.ss_res / self.ss_tot
        } else {
            f64::NAN
        }
    }
}

/// Solves by QR. Columns with zero norm get x = 0 and an infinite condition number.
pub fn solve(a: &DMatrix<f64>, y: &DVector<f64>) -> LeastSquares {
    let rows = a.nrows();
    let p = a.ncols();
    let norms: Vec<f64> = (0..p).map(|j| a.column(j).norm()).collect();
    let mut scaled = a.clone();
    for (j, &nj) in norms.iter().enumerate() {
        if nj > 0.0 {
            scaled.column_mut(j).scale_mut(1.0 / nj);
        }
    }
    let qr = scaled.clone().qr();
    let r = qr.r();
    let mut qty = y.clone();
    qr.q_tr_mul(&mut qty);
    let qty = qty.rows(0, p).into_owned();
    // Singular values of the scaled A are those of R (p×p, cheap).
    let svd = r.clone().svd(false, true);
    let sv = &svd.singular_values;
    let (mut imax, mut imin) = (0, 0);
    for i in 0..sv.len() {
        if sv[i] > sv[imax] {
            imax = i;
        }
        if sv[i] < sv[imin] {
            imin = i;
        }
    }
    let condition_number = if sv[imin] > 0.0 {
        sv[imax] / sv[imin]
    } else {
        f64::INFINITY
    };
    let weakest_direction = svd
        .v_t
        .as_ref()
        .map(|vt| vt.row(imin).iter().copied().collect())
        .unwrap_or_else(|| vec![0.0; p]);
    let (xs, inv_diag) = match r.solve_upper_triangular(&qty) {
        Some(xs) if condition_number.is_finite() => {
            // (RᵀR)⁻¹ diagonal = row norms² of R⁻¹.
            let rinv = r
                .solve_upper_triangular(&DMatrix::identity(p, p))
                .unwrap_or_else(|| DMatrix::from_element(p, p, f64::NAN));
            let d: Vec<f64> = (0..p).map(|i| rinv.row(i).norm_squared()).collect();
            (xs, d)
        }
        _ => (DVector::zeros(p), vec![f64::INFINITY; p]),
    };
    let x: Vec<f64> = (0..p)
        .map(|j| {
            if norms[j] > 0.0 {
                xs[j] / norms[j]
            } else {
                0.0
            }
        })
        .collect();
    let cov_diag: Vec<f64> = (0..p)
        .map(|j| {
            if norms[j] > 0.0 {
                inv_diag[j] / (norms[j] * norms[j])
            } else {
                f64::INFINITY
            }
        })
        .collect();
    let fit = a * DVector::from_vec(x.clone());
    let ss_res = (y - fit).norm_squared();
    let mean = y.mean();
    let ss_tot = y.iter().map(|v| (v - mean).powi(2)).sum();
    LeastSquares {
        x,
        ss_res,
        ss_tot,
        cov_diag,
        condition_number,
        column_norms: norms,
        weakest_direction,
        rows,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_exact_parameters_and_flags_zero_column() {
        let n = 50;
        let a = DMatrix::from_fn(n, 3, |i, j| ((i * (j + 2)) as f64 * 0.37).sin() + j as f64);
        let x = DVector::from_vec(vec![1.5, -2.0, 0.25]);
        let y = &a * &x;
        let ls = solve(&a, &y);
        for j in 0..3 {
            assert!((ls.x[j] - x[j]).abs() < 1e-10);
        }
        assert!(ls.r_squared() > 0.999_999_999);
        assert!(ls.condition_number.is_finite());
        let mut a2 = a.clone();
        a2.column_mut(1).fill(0.0);
        let ls2 = solve(&a2, &y);
        assert!(ls2.condition_number > 1e12, "{}", ls2.condition_number);
        assert_eq!(ls2.column_norms[1], 0.0);
    }
}
