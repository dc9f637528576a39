//! How far a model is from a dataset, as one vector of noise-weighted residuals: what the
//! calibration and the fits of the catalogue minimise, and what their model-selection
//! criterion counts.
//!
//! - FRF: the magnitude residual in dB per point over the noise sigma (`[noise] frf_db`,
//!   0.5 dB if unstated). Phase is not fitted: under noise it wraps and adds little.
//! - Stability campaign: each point's deviance residual `sqrt(-2 ln P(observed))` with
//!   `P(unstable) = Phi((|mu| - |mu_b|) / sigma_mu)`, `mu_b` the model's boundary on the point's
//!   running side at the point's conditions and `sigma_mu` the scatter of the measured mu
//!   (`[noise] mu`, 0.03 if unstated). A point is a noisy threshold observation; the probit
//!   keeps the residual smooth in the parameters, where a count of misclassified points is not.
//! - Observed flutter frequencies: (observed - the model's least-stable mode at the point, or at
//!   the model's boundary if the point lies inside it) over `[noise] frequency_hz` (0.2 Hz if
//!   unstated).
//!
//! Time histories are not fitted: their features (contact loss, collisional frequency) are
//! outcomes of a nonlinear, partly chaotic run that no numerical Jacobian can differentiate.
//! The diagnosis replays them before and after instead.

use std::collections::BTreeMap;

use super::dataset::Dataset;
use super::replay::{model_frf, with_conditions};
use super::DiagnoseError;
use crate::linear::{self, boundary, Side};
use crate::model::Model;

/// Smallest sigmas used, so that noiseless data do not make the objective a step function.
const MIN_SIGMA_DB: f64 = 0.05;
const MIN_SIGMA_MU: f64 = 0.01;
const MIN_SIGMA_HZ: f64 = 0.05;
/// Residual of every point when a model cannot be assembled or analysed at a trial point.
const FAILED_RESIDUAL: f64 = 1e3;

/// The noise sigmas in use.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Sigmas {
    pub frf_db: f64,
    pub mu: f64,
    pub frequency_hz: f64,
}

/// Residual counts by experiment kind.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Counts {
    pub frf: usize,
    pub campaign: usize,
    pub frequency: usize,
}

impl Counts {
    pub fn total(&self) -> usize {
        self.frf + self.campaign + self.frequency
    }
}

/// One campaign point as fitted: signed mu, observed unstable, observed frequency (unstable only).
type Point = (f64, bool, Option<f64>);
/// Campaign points sharing one set of conditions (key, value).
type Group = (Vec<(String, f64)>, Vec<Point>);

/// A dataset's fitted experiments, grouped for fast evaluation.
pub struct Objective<'a> {
    pub ds: &'a Dataset,
    pub sigmas: Sigmas,
    /// Campaign points by their conditions (the boundary is computed once per group and side).
    groups: Vec<Group>,
    mu_max: f64,
    pub counts: Counts,
}

/// `ln Phi(x)` without underflow in the far lower tail.
fn ln_phi(x: f64) -> f64 {
    if x > -30.0 {
        (0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)).ln()
    } else {
        -0.5 * x * x - (-x).ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
    }
}

impl<'a> Objective<'a> {
    pub fn new(ds: &'a Dataset) -> Self {
        let sigmas = Sigmas {
            frf_db: ds.noise.frf_db.unwrap_or(0.5).max(MIN_SIGMA_DB),
            mu: ds.noise.mu.unwrap_or(0.03).max(MIN_SIGMA_MU),
            frequency_hz: ds.noise.frequency_hz.unwrap_or(0.2).max(MIN_SIGMA_HZ),
        };
        let mut map: BTreeMap<String, Group> = BTreeMap::new();
        let mut mu_max: f64 = 0.0;
        let mut counts = Counts { frf: ds.frfs.iter().map(|f| f.frequency_hz.len()).sum(), ..Default::default() };
        for c in &ds.campaigns {
            for p in &c.points {
                let key = format!("{:?}", p.conditions);
                let entry = map.entry(key).or_insert_with(|| (p.conditions.clone(), Vec::new()));
                let f = if p.unstable { p.frequency_hz } else { None };
                entry.1.push((p.mu, p.unstable, f));
                mu_max = mu_max.max(p.mu.abs());
                counts.campaign += 1;
                counts.frequency += f.is_some() as usize;
            }
        }
        Objective { ds, sigmas, groups: map.into_values().collect(), mu_max: mu_max + 0.5, counts }
    }

    /// Weighted residuals of `model`; a model that cannot be assembled or analysed gets a large
    /// residual everywhere, so a fit steps back from it.
    pub fn residuals(&self, model: &Model) -> Vec<f64> {
        self.try_residuals(model).unwrap_or_else(|_| vec![FAILED_RESIDUAL; self.counts.total()])
    }

    /// Sum of squared weighted residuals.
    pub fn chi2(&self, model: &Model) -> f64 {
        self.residuals(model).iter().map(|r| r * r).sum()
    }

    pub fn try_residuals(&self, model: &Model) -> Result<Vec<f64>, DiagnoseError> {
        let mut r = Vec::with_capacity(self.counts.total());
        for test in &self.ds.frfs {
            let h = model_frf(model, test)?;
            for (m, h) in test.response.iter().zip(&h) {
                let d = 20.0 * (m.norm() / h.norm()).log10() / self.sigmas.frf_db;
                r.push(if d.is_finite() { d } else { FAILED_RESIDUAL });
            }
        }
        let opts = boundary::BoundaryOptions { mu_max: self.mu_max, ..Default::default() };
        let mut freq = Vec::new();
        for (conditions, points) in &self.groups {
            let at = with_conditions(model, conditions)?;
            let mut b = [None, None];
            for (i, side) in [Side::Kb, Side::Kf].into_iter().enumerate() {
                if points.iter().any(|p| (p.0 < 0.0) == (side == Side::Kb)) {
                    // Stable to mu_max: the boundary is taken at mu_max, which keeps the residual
                    // continuous as a fit moves the boundary past it.
                    b[i] = Some(boundary::refined_abs_mu(&at, side, opts)?.unwrap_or(opts.mu_max));
                }
            }
            for &(mu, unstable, f_obs) in points {
                let mu_b = b[(mu >= 0.0) as usize].expect("boundary computed for every side with points");
                let margin = (mu.abs() - mu_b) / self.sigmas.mu;
                let p_obs = if unstable { ln_phi(margin) } else { ln_phi(-margin) };
                r.push((-2.0 * p_obs).max(0.0).sqrt());
                if let Some(f) = f_obs {
                    // An observed flutter is the model's flutter mode, which exists only beyond
                    // the model's boundary: below it, near coalescence, the least-stable mode
                    // is another branch, up to a hertz away, and the mu scatter of a point
                    // near the boundary would read as a frequency misfit.
                    let m = at.with("mu", mu.signum() * mu.abs().max(mu_b))?;
                    let modes = linear::modes(&m.system()?)?;
                    freq.push((f - modes.least_stable().frequency_hz()) / self.sigmas.frequency_hz);
                }
            }
        }
        r.extend(freq);
        Ok(r)
    }
}
