//! Linear analysis about the sliding equilibrium: complex eigenvalues, modes, stability
//! boundaries along mu, mode tracking by MAC, and frequency response functions.
//!
//! Linearising the contact and Coulomb friction of [`crate::model::System`] about the static
//! sliding state gives (seed 000 Eq. 5, exact for the regularised law the time integrator uses)
//!
//! ```text
//! K = K_s + alpha (G + mu_e H)^T G                 mu_e = mu_k(V) sgn_eps(V)
//! C = C_s + beta (G + mu_e H)^T G - c_v H^T H      c_v  = -f_cs d(mu_k sgn_eps)/dv at v = +-V
//! ```
//!
//! The friction part `mu alpha H^T G` is the rank-one asymmetric stiffness that drives
//! flutter-type (mode-coupling) instability.

pub mod boundary;
pub mod frf;
pub mod modes;
pub mod outputs;
pub mod track;

use nalgebra::{DMatrix, DVector};
use thiserror::Error;

use crate::model::System;

pub use boundary::{boundary, Boundary, BoundaryOptions, Side};
pub use frf::{find_peaks, frf, FrfConfig, FrfPoint, Peak};
pub use modes::{free_modes, mac, max_growth_rate, modes, ModalAnalysis, Mode, ModeSummary};
pub use track::{track, Track, TrackPoint, Tracking};

#[derive(Debug, Error, Clone, PartialEq)]
pub enum LinearError {
    #[error("the static sliding state does not exist: the contact stiffness matrix is singular at mu = {mu}")]
    NoStaticState { mu: f64 },
    #[error("the pantograph leaves the wire at its static state (contact force {force_n:.3} N <= 0 at mu = {mu})")]
    NoContact { force_n: f64, mu: f64 },
    #[error("eigen-decomposition failed to converge ({0})")]
    Eigen(String),
    #[error("the mass matrix is singular")]
    SingularMass,
    #[error("{0}")]
    Model(String),
    #[error(transparent)]
    Param(#[from] crate::model::ParamError),
}

impl LinearError {
    /// Whether the error lies in the model given (no sliding state exists for these numbers),
    /// not in the numerics.
    pub fn is_input(&self) -> bool {
        matches!(
            self,
            LinearError::NoStaticState { .. }
                | LinearError::NoContact { .. }
                | LinearError::Model(_)
                | LinearError::Param(_)
        )
    }
}

/// The linearised system about the static sliding state.
#[derive(Debug, Clone)]
pub struct Linearised {
    /// Static displacement q_s (m, rad).
    pub q_static: DVector<f64>,
    /// Static contact force (N).
    pub contact_force_n: f64,
    /// Effective stiffness, asymmetric where mu != 0.
    pub stiffness: DMatrix<f64>,
    pub damping: DMatrix<f64>,
}

/// The rank-one contact + friction stiffness `alpha (G + mu H)^T G` (seed 000 Eq. 5).
pub fn contact_stiffness(g: &DVector<f64>, h: &DVector<f64>, alpha: f64, mu: f64) -> DMatrix<f64> {
    alpha * (g + mu * h) * g.transpose()
}

/// Linearise contact and friction about the static sliding state.
pub fn linearise(sys: &System) -> Result<Linearised, LinearError> {
    let fr = &sys.friction;
    let c = &sys.contact;
    let v0 = fr.base_sliding_velocity();
    // f_X = -mu_k(|v|) f_c sgn(v); at v = +-V this is -mu_e f_c with mu_e signed like mu.
    let mu_e = fr.mu_k(v0.abs()) * fr.sgn(v0);
    let k_contact = contact_stiffness(&sys.g, &sys.h, c.alpha, mu_e);
    let stiffness = &sys.stiffness + &k_contact;
    // Static state: (K_s + alpha (G + mu_e H)^T G) q_s = F0 G^T - alpha y0 (G + mu_e H)^T, y0 = F0 / alpha.
    let y0 = c.f0 / c.alpha;
    let rhs = c.f0 * &sys.g - c.alpha * y0 * (&sys.g + mu_e * &sys.h);
    let q_static = stiffness.clone().lu().solve(&rhs).ok_or(LinearError::NoStaticState { mu: fr.mu })?;
    let contact_force_n = c.alpha * (y0 + sys.g.dot(&q_static));
    if contact_force_n <= 0.0 {
        return Err(LinearError::NoContact { force_n: contact_force_n, mu: fr.mu });
    }
    // d f_X / d(H q') = -f_cs d(mu_k(|v|) sgn(v))/dv; the Stribeck slope enters through |v|' = sgn(v).
    let dmu_sgn = fr.mu_k_slope(v0.abs()) * v0.signum() * fr.sgn(v0) + fr.mu_k(v0.abs()) * fr.sgn_slope(v0);
    let c_v = -contact_force_n * dmu_sgn;
    let beta = if c.beta_in_linear { c.beta } else { 0.0 };
    let damping = &sys.damping + beta * (&sys.g + mu_e * &sys.h) * sys.g.transpose() - c_v * &sys.h * sys.h.transpose();
    Ok(Linearised { q_static, contact_force_n, stiffness, damping })
}

/// First-order state matrix `A = [[0, I], [-M^-1 K, -M^-1 C]]`.
pub fn state_matrix(mass: &DMatrix<f64>, k: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<DMatrix<f64>, LinearError> {
    let n = mass.nrows();
    let chol = mass.clone().cholesky().ok_or(LinearError::SingularMass)?;
    let mk = chol.solve(k);
    let mc = chol.solve(c);
    let mut a = DMatrix::zeros(2 * n, 2 * n);
    a.view_mut((0, n), (n, n)).fill_with_identity();
    a.view_mut((n, 0), (n, n)).copy_from(&(-mk));
    a.view_mut((n, n), (n, n)).copy_from(&(-mc));
    Ok(a)
}
