//! Stability boundary along the friction coefficient, on either running direction.
//!
//! From mu = 0 outward, Re(lambda)max is scanned on a coarse grid until it turns positive, then
//! the crossing is bisected to the tolerance. The boundary is the edge of the stable interval
//! that contains mu = 0, i.e. the smallest |mu| at which the running becomes unstable.

use serde::Serialize;

use super::{max_growth_rate, modes, LinearError};
use crate::model::Model;

/// Running direction: knuckle-backward (mu < 0) or knuckle-forward (mu > 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Kb,
    Kf,
}

impl Side {
    pub fn sign(self) -> f64 {
        match self {
            Side::Kb => -1.0,
            Side::Kf => 1.0,
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Side::Kb => "KB (knuckle-backward, mu < 0)",
            Side::Kf => "KF (knuckle-forward, mu > 0)",
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub struct BoundaryOptions {
    /// Largest |mu| examined.
    pub mu_max: f64,
    /// Coarse scan step in |mu|.
    pub scan_step: f64,
    /// Bisection tolerance on mu.
    pub tolerance: f64,
}

/// Finest bisection tolerance on mu: below it the bracket's ends are a few ulps apart at |mu|
/// of order 1 and halving it would not shrink it (`boundary --tol 1e-17` never returned).
pub const MIN_TOLERANCE: f64 = 1e-12;

impl Default for BoundaryOptions {
    fn default() -> Self {
        BoundaryOptions { mu_max: 3.0, scan_step: 0.02, tolerance: 1e-4 }
    }
}

/// Result on one side.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Boundary {
    /// Stable from 0 to `mu_max` (signed); `max_growth_rate_per_s` is the largest Re(lambda)max seen.
    StableTo { mu_max: f64, max_growth_rate_per_s: f64 },
    /// Unstable beyond `mu` (signed), losing stability through a mode at `frequency_hz`.
    Boundary { mu: f64, frequency_hz: f64, bracket: (f64, f64) },
    /// Already unstable at mu = 0 (friction is not the cause).
    UnstableAtZero { growth_rate_per_s: f64 },
}

impl Boundary {
    pub fn mu(&self) -> Option<f64> {
        match self {
            Boundary::Boundary { mu, .. } => Some(*mu),
            _ => None,
        }
    }
}

/// Re(lambda)max of `model` with mu replaced.
pub fn growth_at(model: &Model, mu: f64) -> Result<f64, LinearError> {
    let m = model.with("mu", mu).map_err(LinearError::Param)?;
    let sys = m.system().map_err(|e| LinearError::Model(e.to_string()))?;
    max_growth_rate(&sys)
}

pub fn boundary(model: &Model, side: Side, opts: BoundaryOptions) -> Result<Boundary, LinearError> {
    let s = side.sign();
    let g0 = growth_at(model, 0.0)?;
    if g0 > 0.0 {
        return Ok(Boundary::UnstableAtZero { growth_rate_per_s: g0 });
    }
    let steps = (opts.mu_max / opts.scan_step).ceil() as usize;
    let mut lo = 0.0;
    let mut worst = g0;
    for i in 1..=steps {
        let m = (i as f64 * opts.scan_step).min(opts.mu_max);
        let g = growth_at(model, s * m)?;
        if g > 0.0 {
            let mut hi = m;
            let tol = opts.tolerance.max(MIN_TOLERANCE);
            // Bounded as well: 64 halvings take any bracket below an ulp.
            for _ in 0..64 {
                if hi - lo <= tol {
                    break;
                }
                let mid = 0.5 * (lo + hi);
                if growth_at(model, s * mid)? > 0.0 {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            let mu = s * 0.5 * (lo + hi);
            let at = model.with("mu", s * hi).map_err(LinearError::Param)?;
            let sys = at.system().map_err(|e| LinearError::Model(e.to_string()))?;
            let frequency_hz = modes(&sys)?.least_stable().frequency_hz();
            return Ok(Boundary::Boundary { mu, frequency_hz, bracket: (s * lo, s * hi) });
        }
        worst = worst.max(g);
        lo = m;
    }
    Ok(Boundary::StableTo { mu_max: s * opts.mu_max, max_growth_rate_per_s: worst })
}

/// The boundary's |mu| to near machine precision: the bisection's bracket refined by the
/// Illinois (modified regula falsi) method on the growth rate. Unlike the bisection midpoint it
/// is continuous in the model's parameters, which a fit that differentiates it numerically
/// needs. `None` where the side is stable up to `opts.mu_max`; `Some(0.0)` where the model is
/// already unstable at mu = 0.
pub fn refined_abs_mu(model: &Model, side: Side, opts: BoundaryOptions) -> Result<Option<f64>, LinearError> {
    let s = side.sign();
    let (mut a, mut b) = match boundary(model, side, opts)? {
        Boundary::StableTo { .. } => return Ok(None),
        Boundary::UnstableAtZero { .. } => return Ok(Some(0.0)),
        Boundary::Boundary { bracket, .. } => (bracket.0.abs(), bracket.1.abs()),
    };
    let (mut ga, mut gb) = (growth_at(model, s * a)?, growth_at(model, s * b)?);
    let mut side_kept = 0i8;
    for _ in 0..40 {
        if (b - a) <= 1e-13 * b.max(1.0) || ga == gb {
            break;
        }
        let c = b - gb * (b - a) / (gb - ga);
        let gc = growth_at(model, s * c)?;
        if gc > 0.0 {
            b = c;
            gb = gc;
            if side_kept == -1 {
                ga *= 0.5;
            }
            side_kept = -1;
        } else {
            a = c;
            ga = gc;
            if side_kept == 1 {
                gb *= 0.5;
            }
            side_kept = 1;
        }
        if gc == 0.0 {
            return Ok(Some(c));
        }
    }
    Ok(Some(if ga == gb { 0.5 * (a + b) } else { b - gb * (b - a) / (gb - ga) }))
}
