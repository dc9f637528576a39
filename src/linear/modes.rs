//! Complex eigenvalue analysis: eigenvalues and right eigenvectors of the first-order system.
//!
//! nalgebra has complex eigenvalues of general real matrices but no non-symmetric
//! eigenvectors, so the decomposition is faer's (`Mat::eigen`, a Hessenberg-QR with
//! back-substituted eigenvectors): one well-tested routine instead of hand-written inverse
//! iteration, which struggles exactly where we need it, at coalescing flutter pairs.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use serde::Serialize;

use super::{linearise, state_matrix, LinearError, Linearised};
use crate::model::System;

/// One mode of the linearised system (one eigenvalue of each conjugate pair, Im >= 0).
#[derive(Debug, Clone)]
pub struct Mode {
    pub lambda: Complex64,
    /// Displacement part of the right eigenvector, scaled so its largest entry is 1 (real).
    pub shape: DVector<Complex64>,
}

/// Serializable summary of a mode: what tables and JSON show.
#[derive(Debug, Clone, Serialize)]
pub struct ModeSummary {
    pub frequency_hz: f64,
    pub natural_frequency_hz: f64,
    pub damping_ratio: f64,
    pub growth_rate_per_s: f64,
    pub eigenvalue_re: f64,
    pub eigenvalue_im: f64,
    /// DOFs by kinetic-energy share (diagonal mass terms), largest first, shares summing to 1.
    pub dominant_dofs: Vec<(String, f64)>,
    /// Springs (contact included) by strain-energy share, largest first.
    pub strain_energy: Vec<(String, f64)>,
}

impl Mode {
    /// Damped frequency |Im(lambda)| / 2 pi.
    pub fn frequency_hz(&self) -> f64 {
        self.lambda.im.abs() / (2.0 * std::f64::consts::PI)
    }

    /// Undamped natural frequency |lambda| / 2 pi.
    pub fn natural_frequency_hz(&self) -> f64 {
        self.lambda.norm() / (2.0 * std::f64::consts::PI)
    }

    /// zeta = -Re(lambda) / |lambda|; 1 for an overdamped (real, decaying) root.
    pub fn damping_ratio(&self) -> f64 {
        let m = self.lambda.norm();
        if m == 0.0 {
            0.0
        } else {
            -self.lambda.re / m
        }
    }

    pub fn growth_rate(&self) -> f64 {
        self.lambda.re
    }

    pub fn is_unstable(&self) -> bool {
        self.lambda.re > 0.0
    }
}

/// All modes of a system at its static sliding state.
#[derive(Debug, Clone)]
pub struct ModalAnalysis {
    pub linearised: Linearised,
    /// Sorted by frequency, then by eigenvalue real part.
    pub modes: Vec<Mode>,
    /// Every eigenvalue of the first-order system (2n), as computed.
    pub eigenvalues: Vec<Complex64>,
    /// The first-order state matrix the eigenvalues belong to.
    pub state_matrix: DMatrix<f64>,
    /// Right eigenvectors of the state matrix (columns), matching `eigenvalues`.
    pub eigenvectors: DMatrix<Complex64>,
}

impl ModalAnalysis {
    /// The mode with the largest real part.
    pub fn least_stable(&self) -> &Mode {
        self.modes.iter().max_by(|a, b| a.lambda.re.total_cmp(&b.lambda.re)).expect("at least one mode")
    }

    pub fn max_growth_rate(&self) -> f64 {
        self.least_stable().lambda.re
    }

    /// Kinetic-energy share of each DOF (`M_ii |phi_i|^2`) and strain-energy share of each
    /// spring (`k |b . phi|^2`, contact spring included), for naming a mode.
    pub fn summarize(&self, sys: &System, mode: &Mode) -> ModeSummary {
        let phi = &mode.shape;
        let ke: Vec<f64> = (0..sys.ndof()).map(|i| sys.mass[(i, i)] * phi[i].norm_sqr()).collect();
        let mut springs: Vec<(String, f64)> =
            sys.springs.iter().map(|s| (s.name.to_string(), s.k * dot_real(&s.b, phi).norm_sqr())).collect();
        springs.push(("contact alpha".to_string(), sys.contact.alpha * dot_real(&sys.g, phi).norm_sqr()));
        ModeSummary {
            frequency_hz: mode.frequency_hz(),
            natural_frequency_hz: mode.natural_frequency_hz(),
            damping_ratio: mode.damping_ratio(),
            growth_rate_per_s: mode.growth_rate(),
            eigenvalue_re: mode.lambda.re,
            eigenvalue_im: mode.lambda.im,
            dominant_dofs: shares(sys.dof_names.iter().map(|s| s.to_string()).zip(ke).collect()),
            strain_energy: shares(springs),
        }
    }
}

fn dot_real(b: &DVector<f64>, phi: &DVector<Complex64>) -> Complex64 {
    b.iter().zip(phi.iter()).map(|(x, p)| p * *x).sum()
}

fn shares(mut v: Vec<(String, f64)>) -> Vec<(String, f64)> {
    let total: f64 = v.iter().map(|x| x.1).sum();
    if total > 0.0 {
        v.iter_mut().for_each(|x| x.1 /= total);
    }
    v.sort_by(|a, b| b.1.total_cmp(&a.1));
    v
}

fn to_faer(a: &DMatrix<f64>) -> faer::Mat<f64> {
    faer::Mat::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)])
}

/// Eigenvalues only: the fast path for bisection and sweeps.
pub fn max_growth_rate(sys: &System) -> Result<f64, LinearError> {
    let lin = linearise(sys)?;
    let a = state_matrix(&sys.mass, &lin.stiffness, &lin.damping)?;
    let ev = to_faer(&a).eigenvalues().map_err(|e| LinearError::Eigen(format!("{e:?}")))?;
    Ok(ev.iter().map(|l| l.re).fold(f64::NEG_INFINITY, f64::max))
}

/// Full modal analysis with right eigenvectors, in contact at the static sliding state.
pub fn modes(sys: &System) -> Result<ModalAnalysis, LinearError> {
    let lin = linearise(sys)?;
    decompose(sys, lin)
}

/// Modes of the free pantograph (no wire: structure only, `K_s` and `C_s`), as an excitation
/// test sees them.
pub fn free_modes(sys: &System) -> Result<ModalAnalysis, LinearError> {
    let lin = Linearised {
        q_static: DVector::zeros(sys.ndof()),
        contact_force_n: 0.0,
        stiffness: sys.stiffness.clone(),
        damping: sys.damping.clone(),
    };
    decompose(sys, lin)
}

fn decompose(sys: &System, lin: Linearised) -> Result<ModalAnalysis, LinearError> {
    let a = state_matrix(&sys.mass, &lin.stiffness, &lin.damping)?;
    let evd = to_faer(&a).eigen().map_err(|e| LinearError::Eigen(format!("{e:?}")))?;
    let n2 = a.nrows();
    let n = n2 / 2;
    let s = evd.S();
    let u = evd.U();
    let eigenvalues: Vec<Complex64> = (0..n2).map(|i| s[i]).collect();
    let eigenvectors = DMatrix::from_fn(n2, n2, |i, j| u[(i, j)]);

    // Keep one of each conjugate pair (Im > 0) and every real root (overdamped roots come
    // in real pairs, each listed on its own).
    let scale = eigenvalues.iter().map(|l| l.norm()).fold(0.0, f64::max).max(1.0);
    let is_real = |l: Complex64| l.im.abs() <= 1e-9 * scale;
    let mut modes: Vec<Mode> = (0..n2)
        .filter(|&i| eigenvalues[i].im > 0.0 || is_real(eigenvalues[i]))
        .map(|i| {
            let l = eigenvalues[i];
            let lambda = if is_real(l) { Complex64::new(l.re, 0.0) } else { l };
            let v = DVector::from_fn(n, |r, _| eigenvectors[(r, i)]);
            Mode { lambda, shape: normalise_shape(v) }
        })
        .collect();
    modes.sort_by(|a, b| a.frequency_hz().total_cmp(&b.frequency_hz()).then(a.lambda.re.total_cmp(&b.lambda.re)));
    Ok(ModalAnalysis { linearised: lin, modes, eigenvalues, state_matrix: a, eigenvectors })
}

/// Scale so the entry of largest modulus is exactly 1 (removes the arbitrary complex phase).
pub fn normalise_shape(v: DVector<Complex64>) -> DVector<Complex64> {
    let imax = (0..v.len()).max_by(|&a, &b| v[a].norm().total_cmp(&v[b].norm())).unwrap_or(0);
    let pivot = v[imax];
    if pivot.norm() == 0.0 {
        return v;
    }
    v.map(|x| x / pivot)
}

/// Modal assurance criterion |a^H b|^2 / (|a|^2 |b|^2), in [0, 1].
pub fn mac(a: &DVector<Complex64>, b: &DVector<Complex64>) -> f64 {
    let ab: Complex64 = a.iter().zip(b.iter()).map(|(x, y)| x.conj() * y).sum();
    let na: f64 = a.iter().map(|x| x.norm_sqr()).sum();
    let nb: f64 = b.iter().map(|x| x.norm_sqr()).sum();
    if na == 0.0 || nb == 0.0 {
        0.0
    } else {
        ab.norm_sqr() / (na * nb)
    }
}
