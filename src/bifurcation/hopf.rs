//! Hopf points of a model's stability boundary: the first Lyapunov coefficient of the smooth
//! sliding field there, the onset kind it implies, and the band of mu within which that smooth
//! normal form describes the cycle before contact loss takes over.

use serde::Serialize;
use thiserror::Error;

use super::normal_form::{hopf_normal_form, NormalFormError};
use super::sliding::SlidingField;
use crate::linear::boundary::{growth_at, refined_abs_mu};
use crate::linear::{BoundaryOptions, LinearError, Side};
use crate::model::Model;

/// The onset kind `l1` implies for the smooth field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HopfKind {
    /// `l1 < 0`: a stable cycle grows from zero on the unstable side.
    Supercritical,
    /// `l1 > 0`: an unstable cycle on the stable side, a jump at the boundary.
    Subcritical,
    /// `l1 = 0` to rounding: the cubic term does not decide (a Bautin point, or a field with no
    /// nonlinearity at third order).
    Degenerate,
}

impl HopfKind {
    pub fn key(self) -> &'static str {
        match self {
            HopfKind::Supercritical => "supercritical",
            HopfKind::Subcritical => "subcritical",
            HopfKind::Degenerate => "degenerate",
        }
    }
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum HopfError {
    #[error(transparent)]
    Linear(#[from] LinearError),
    #[error("at mu = {mu}: {source}")]
    NormalForm { mu: f64, source: NormalFormError },
    #[error("no boundary to follow at {key} = {value} (stable up to |mu| = 3 there)")]
    NoBoundary { key: String, value: f64 },
}

/// What the normal form says at one boundary point.
#[derive(Debug, Clone, Serialize)]
pub struct HopfPoint {
    pub mu: f64,
    pub frequency_hz: f64,
    /// First Lyapunov coefficient, Re(c1)/omega, in (normal-form amplitude)^-2 with
    /// `x = 2 Re(w q)`, `<q, q> = 1` over the SI state (m, rad, m/s, rad/s).
    pub l1: f64,
    pub kind: HopfKind,
    /// d Re(lambda)max / d|mu| at the point, toward the unstable side (1/s).
    pub growth_slope_per_s: f64,
    /// |w| at which the cycle opens the contact, and the static penetration (m).
    pub opening_amplitude: f64,
    pub static_penetration_m: f64,
    /// |mu - mu_b| within which the normal form's cycle (`|w|^2 = sigma / -Re c1`) stays in
    /// contact: beyond it contact loss, not the cubic term, sets the cycle.
    pub smooth_band_mu: f64,
    /// The model's contact damping acts only while the contact compresses (`beta max(y', 0)`):
    /// then even the smallest cycle is outside the smooth field the coefficient is of.
    pub one_sided_damping: bool,
    /// Amplitude of the model's wire profile (m): where it is not zero the sliding state is a
    /// forced periodic response, not an equilibrium, and l1 is of the unforced field.
    pub wire_amplitude_m: f64,
}

/// The kind of `l1`: degenerate where `|l1|` is below `tol` times the scale of the field's
/// cubic terms seen by this point (`|c1| / omega`, which includes the imaginary part).
fn kind_of(l1: f64, c1_norm_over_omega: f64) -> HopfKind {
    if l1 == 0.0 || l1.abs() <= 1e-9 * c1_norm_over_omega {
        HopfKind::Degenerate
    } else if l1 < 0.0 {
        HopfKind::Supercritical
    } else {
        HopfKind::Subcritical
    }
}

/// The normal form of `model` at the boundary point `mu` (a root of Re(lambda)max, as
/// `linear::boundary` or the atlas' exact curves give it).
pub fn hopf_point(model: &Model, mu: f64) -> Result<HopfPoint, HopfError> {
    let at = model.with("mu", mu).map_err(LinearError::Param)?;
    let sys = at.system().map_err(|e| LinearError::Model(e.to_string()))?;
    let field = SlidingField::new(&sys)?;
    let nf = hopf_normal_form(&field, false).map_err(|source| HopfError::NormalForm { mu, source })?;
    let step = 1e-6 * mu.abs().max(1.0);
    let s = mu.signum();
    let slope = (growth_at(model, mu + s * step)? - growth_at(model, mu - s * step)?) / (2.0 * step);
    let rho = field.opening_amplitude(&nf.q);
    let smooth_band_mu = if slope > 0.0 { nf.c1.re.abs() * rho * rho / slope } else { f64::INFINITY };
    Ok(HopfPoint {
        mu,
        frequency_hz: nf.omega / std::f64::consts::TAU,
        l1: nf.l1,
        kind: kind_of(nf.l1, nf.c1.norm() / nf.omega),
        growth_slope_per_s: slope,
        opening_amplitude: rho,
        static_penetration_m: field.static_penetration_m(),
        smooth_band_mu,
        one_sided_damping: field.damping_is_one_sided(),
        wire_amplitude_m: sys.wire.amplitude_m,
    })
}

/// The Hopf point of `model`'s boundary on `side`, at the boundary's |mu| refined to near
/// machine precision (the normal form needs the critical pair on the imaginary axis). `None`
/// where the side has no boundary.
pub fn hopf_on_side(model: &Model, side: Side) -> Result<Option<HopfPoint>, HopfError> {
    let opts = BoundaryOptions { tolerance: 1e-8, ..Default::default() };
    match refined_abs_mu(model, side, opts)? {
        Some(m) if m > 0.0 => Ok(Some(hopf_point(model, side.sign() * m)?)),
        _ => Ok(None),
    }
}

/// A Bautin (generalised Hopf) point: where l1 changes sign along the boundary.
#[derive(Debug, Clone, Serialize)]
pub struct BautinPoint {
    /// The parameter followed and its value there; the boundary's mu there.
    pub key: String,
    pub value: f64,
    pub mu: f64,
    pub frequency_hz: f64,
    /// l1 there (zero to the bisection's resolution) and the second Lyapunov coefficient:
    /// negative, the cycles born on either side of the point are stable where l1 < 0 and a
    /// stable large cycle coexists with the stable sliding state where l1 > 0 (a fold of
    /// cycles emanates from the point); positive, the reverse.
    pub l1: f64,
    pub l2: f64,
    /// l1 at the two ends of the search.
    pub l1_from: f64,
    pub l1_to: f64,
}

/// Follow `model`'s boundary on `side` while `key` moves from `from` to `to` and find where l1
/// changes sign (bisection on `key`, the boundary re-solved at each value). `None` where l1
/// keeps its sign at the two ends.
pub fn bautin_between(
    model: &Model,
    side: Side,
    key: &str,
    from: f64,
    to: f64,
) -> Result<Option<BautinPoint>, HopfError> {
    let at = |v: f64| -> Result<(Model, Option<HopfPoint>), HopfError> {
        let m = model.with(key, v).map_err(LinearError::Param)?;
        let h = hopf_on_side(&m, side)?;
        Ok((m, h))
    };
    let l1_of = |v: f64| -> Result<f64, HopfError> {
        at(v)?.1.map(|h| h.l1).ok_or(HopfError::NoBoundary { key: key.to_string(), value: v })
    };
    let (l1_from, l1_to) = (l1_of(from)?, l1_of(to)?);
    if l1_from.signum() == l1_to.signum() {
        return Ok(None);
    }
    let (mut a, mut b, mut la) = (from, to, l1_from);
    for _ in 0..60 {
        if (b - a).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300) {
            break;
        }
        let mid = 0.5 * (a + b);
        let lm = l1_of(mid)?;
        if lm.signum() == la.signum() {
            a = mid;
            la = lm;
        } else {
            b = mid;
        }
    }
    let value = 0.5 * (a + b);
    let (m, h) = at(value)?;
    let h = h.ok_or(HopfError::NoBoundary { key: key.to_string(), value })?;
    let sys =
        m.with("mu", h.mu).map_err(LinearError::Param)?.system().map_err(|e| LinearError::Model(e.to_string()))?;
    let field = SlidingField::new(&sys)?;
    let nf = hopf_normal_form(&field, true).map_err(|source| HopfError::NormalForm { mu: h.mu, source })?;
    Ok(Some(BautinPoint {
        key: key.to_string(),
        value,
        mu: h.mu,
        frequency_hz: h.frequency_hz,
        l1: nf.l1,
        l2: nf.l2.unwrap_or(f64::NAN),
        l1_from,
        l1_to,
    }))
}
