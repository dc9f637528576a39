//! Nonlinear least squares: a thin layer over the `levenberg-marquardt` crate that takes a
//! residual closure, differentiates it numerically and returns the fit with its covariance.
//!
//! Used to derive presets from reference responses (the double-mass model's FRF fit) and, later,
//! to calibrate models against measured data.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};

/// Relative tolerance on the sum of squares and on the step (MINPACK's default).
pub const FIT_TOL: f64 = 1.49012e-8;

/// The outcome of a fit.
#[derive(Debug, Clone)]
pub struct Fit {
    pub params: Vec<f64>,
    /// Sum of squared residuals at the optimum.
    pub cost: f64,
    /// Number of residuals.
    pub residuals: usize,
    /// Covariance estimate `s^2 (J^T J)^+`, `s^2 = cost / (m - n)`, with a NaN row and column
    /// for every parameter the data do not determine (see [`covariance_of`]); None without
    /// more residuals than parameters.
    pub covariance: Option<DMatrix<f64>>,
    pub evaluations: usize,
    pub converged: bool,
    /// The Jacobian at the optimum.
    pub jacobian: DMatrix<f64>,
}

impl Fit {
    /// One-sigma uncertainty of each parameter (NaN where unknown).
    pub fn std_errors(&self) -> Vec<f64> {
        match &self.covariance {
            Some(c) => (0..self.params.len())
                .map(|i| if c[(i, i)].is_nan() { f64::NAN } else { c[(i, i)].max(0.0).sqrt() })
                .collect(),
            None => vec![f64::NAN; self.params.len()],
        }
    }
}

struct Problem<F: Fn(&[f64]) -> Vec<f64>, J: Fn(&[f64], &[f64]) -> DMatrix<f64>> {
    f: F,
    jac: J,
    x: DVector<f64>,
    r: DVector<f64>,
}

/// The forward-difference Jacobian of `f` at `x` (residuals `r` there), step `1e-6 max(|x|, 1e-3)`.
pub fn forward_jacobian(f: impl Fn(&[f64]) -> Vec<f64>, x: &[f64], r: &[f64]) -> DMatrix<f64> {
    let mut jac = DMatrix::zeros(r.len(), x.len());
    for j in 0..x.len() {
        let h = 1e-6 * x[j].abs().max(1e-3);
        let mut xp = x.to_vec();
        xp[j] += h;
        let rp = f(&xp);
        for (i, (a, b)) in rp.iter().zip(r).enumerate() {
            jac[(i, j)] = (a - b) / h;
        }
    }
    jac
}

impl<F: Fn(&[f64]) -> Vec<f64>, J: Fn(&[f64], &[f64]) -> DMatrix<f64>> Problem<F, J> {
    fn eval(&self, x: &DVector<f64>) -> DVector<f64> {
        DVector::from_vec((self.f)(x.as_slice()))
    }

    fn jacobian_at(&self, x: &DVector<f64>, r: &DVector<f64>) -> DMatrix<f64> {
        (self.jac)(x.as_slice(), r.as_slice())
    }
}

impl<F: Fn(&[f64]) -> Vec<f64>, J: Fn(&[f64], &[f64]) -> DMatrix<f64>> LeastSquaresProblem<f64, Dyn, Dyn>
    for Problem<F, J>
{
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x = x.clone();
        self.r = self.eval(x);
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.r.iter().all(|v| v.is_finite()).then(|| self.r.clone())
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let j = self.jacobian_at(&self.x, &self.r);
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

/// `s2 (J^T J)^+` over the directions the data determine. An eigen-direction of `J^T J` whose
/// eigenvalue is below `1e-10` of the largest is undetermined; every parameter with a
/// component above 0.1 along one gets NaN variance (it is unknown, not certain), and the rest
/// keep the pseudo-inverse's values.
pub fn covariance_of(jac: &DMatrix<f64>, s2: f64) -> Option<DMatrix<f64>> {
    let n = jac.ncols();
    let eig = (jac.transpose() * jac).symmetric_eigen();
    let top = eig.eigenvalues.amax();
    if !(top.is_finite() && top > 0.0) {
        return None;
    }
    let mut cov = DMatrix::zeros(n, n);
    let mut unknown = vec![false; n];
    for (k, &l) in eig.eigenvalues.iter().enumerate() {
        let v = eig.eigenvectors.column(k);
        if l > 1e-10 * top {
            cov += (s2 / l) * v * v.transpose();
        } else {
            for (i, u) in unknown.iter_mut().enumerate() {
                *u |= v[i].abs() > 0.1;
            }
        }
    }
    for i in (0..n).filter(|&i| unknown[i]) {
        cov.row_mut(i).fill(f64::NAN);
        cov.column_mut(i).fill(f64::NAN);
    }
    Some(cov)
}

/// Minimise the sum of squares of `residuals(x)` from `x0` (Jacobian by forward differences).
pub fn least_squares(residuals: impl Fn(&[f64]) -> Vec<f64>, x0: &[f64]) -> Fit {
    least_squares_with(&residuals, |x, r| forward_jacobian(&residuals, x, r), x0, FIT_TOL)
}

/// As [`least_squares`], with the Jacobian `jacobian(x, r)` given (`r`: the residuals at `x`):
/// for residuals whose derivative a tiny step cannot take (ensemble features of collisional
/// runs, differentiated by secants over a batch). `tol`: the relative tolerance on the sum of
/// squares and on the step ([`FIT_TOL`] for MINPACK's), for a caller that knows how precisely
/// its decisions read the cost.
pub fn least_squares_with(
    residuals: impl Fn(&[f64]) -> Vec<f64>,
    jacobian: impl Fn(&[f64], &[f64]) -> DMatrix<f64>,
    x0: &[f64],
    tol: f64,
) -> Fit {
    let x = DVector::from_row_slice(x0);
    let mut problem = Problem { f: residuals, jac: jacobian, x: x.clone(), r: DVector::zeros(0) };
    problem.set_params(&x);
    // MINPACK's tolerances (sqrt of machine epsilon) rather than the crate's 30 epsilon: the
    // residuals of ensemble features are not smooth below that, and every step LM shrinks
    // towards 30 epsilon is another residual evaluation (a batch of time histories) that
    // changes no chi2 a decision reads.
    let (problem, report) =
        LevenbergMarquardt::new().with_ftol(tol).with_xtol(tol).with_patience(200).minimize(problem);
    let r = &problem.r;
    let m = r.len();
    let n = problem.x.len();
    let cost = r.norm_squared();
    let jac = problem.jacobian_at(&problem.x, r);
    let covariance = if m > n { covariance_of(&jac, cost / (m - n) as f64) } else { None };
    Fit {
        params: problem.x.as_slice().to_vec(),
        cost,
        residuals: m,
        covariance,
        evaluations: report.number_of_evaluations,
        converged: report.termination.was_successful(),
        jacobian: jac,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_an_exponential_decay() {
        // y = 3 exp(-0.7 t) sampled without noise: the fit must find (3, 0.7) and zero cost.
        let t: Vec<f64> = (0..40).map(|i| i as f64 * 0.1).collect();
        let y: Vec<f64> = t.iter().map(|t| 3.0 * (-0.7 * t).exp()).collect();
        let fit = least_squares(|p| t.iter().zip(&y).map(|(t, y)| p[0] * (-p[1] * t).exp() - y).collect(), &[1.0, 0.1]);
        assert!((fit.params[0] - 3.0).abs() < 1e-6 && (fit.params[1] - 0.7).abs() < 1e-6, "{:?}", fit.params);
        assert!(fit.cost < 1e-12, "cost {}", fit.cost);
    }

    #[test]
    fn an_undetermined_parameter_has_unknown_not_zero_uncertainty() {
        // y = (p0 + p1) t: only the sum is determined.
        let jac = DMatrix::from_fn(10, 3, |r, c| if c < 2 { r as f64 } else { (r * r) as f64 });
        let cov = covariance_of(&jac, 1.0).unwrap();
        assert!(cov[(0, 0)].is_nan() && cov[(1, 1)].is_nan());
        assert!(cov[(2, 2)].is_finite() && cov[(2, 2)] > 0.0);
    }
}
