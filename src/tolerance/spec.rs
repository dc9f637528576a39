//! Tolerance specs: which parameters scatter from unit to unit, how (normal, uniform,
//! lognormal about the nominal value, optionally correlated), how many units are sampled and
//! how. A spec names either one design (`design = "preset:key=value"`) or a sweep spec
//! (`sweep = "atlas-....toml"`, relative to the tolerance file), whose cells are the nominal
//! designs.
//!
//! ```toml
//! [tolerance]
//! name = "mu-gamma-5pct"
//! sweep = "atlas-mu-gamma-tol.toml"   # or: design = "frame-flutter:mu=-0.6"
//! samples = 256                       # units per design / cell (a power of 2 suits Sobol)
//! seed = 1
//! sampling = "sobol"                  # sobol (Owen-scrambled) | lhs (Latin hypercube)
//! nonlinear = false                   # also integrate every unit (on the backend)
//!
//! [[param]]
//! param = "ks"
//! dist = "normal"                     # normal | uniform | lognormal
//! percent = 5                         # or sigma (normal), half_width (uniform), sigma_ln (lognormal)
//!
//! [[correlation]]
//! params = ["ks", "kw"]
//! rho = 0.5
//! ```
//! Spreads are in the parameter's own unit (the unit its key carries) or in percent of the
//! nominal value. Lognormal scatter keeps the nominal as the median; it needs a positive
//! nominal (checked for a design; a sweep cell with a non-positive nominal gives units its
//! parameter refuses, counted as failed).

use std::path::Path;

use serde::Deserialize;
use thiserror::Error;
use toml::Spanned;

use crate::atlas::spec::{AnySweep, Sweep};
use crate::model::{preset, Model};

/// Most toleranced parameters (the Sobol sequence's dimensions: twice this for sensitivity).
pub const MAX_PARAMS: usize = 32;
/// Most units per design or cell: 2^16 with Sobol points (the scrambled sequence repeats its
/// points beyond that index), 2^20 with a Latin hypercube.
pub const MAX_SAMPLES: u32 = 1 << 20;
pub const MAX_SOBOL_SAMPLES: u32 = 1 << 16;

impl Sampling {
    /// Most units this sampling can draw without repeating points.
    pub fn max_samples(self) -> u32 {
        match self {
            Sampling::Sobol => MAX_SOBOL_SAMPLES,
            Sampling::Lhs => MAX_SAMPLES,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Sampling {
    Sobol,
    Lhs,
}

/// How one parameter scatters about its nominal value `x0`, from a standard normal `z`
/// (every kind goes through the normal, so that correlations are one Gaussian copula).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "dist", rename_all = "lowercase")]
pub enum Dist {
    /// x0 + sigma z; `relative`: sigma is a fraction of |x0|.
    Normal { sigma: f64, relative: bool },
    /// x0 + h (2 Phi(z) - 1); `relative`: h is a fraction of |x0|.
    Uniform { half_width: f64, relative: bool },
    /// x0 exp(s z): the nominal is the median; needs x0 > 0.
    Lognormal { sigma_ln: f64 },
}

impl Dist {
    /// The unit's value for nominal `x0` and standard normal `z`.
    pub fn value(&self, x0: f64, z: f64) -> f64 {
        match *self {
            Dist::Normal { sigma, relative } => x0 + if relative { sigma * x0.abs() } else { sigma } * z,
            Dist::Uniform { half_width, relative } => {
                let h = if relative { half_width * x0.abs() } else { half_width };
                x0 + h * (2.0 * super::sampling::phi(z) - 1.0)
            }
            Dist::Lognormal { sigma_ln } => x0 * (sigma_ln * z).exp(),
        }
    }

    /// True where every unit equals the nominal (a tolerance of zero).
    pub fn is_zero(&self) -> bool {
        match *self {
            Dist::Normal { sigma, .. } => sigma == 0.0,
            Dist::Uniform { half_width, .. } => half_width == 0.0,
            Dist::Lognormal { sigma_ln } => sigma_ln == 0.0,
        }
    }
}

/// One toleranced parameter (canonical key).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Toleranced {
    pub param: String,
    #[serde(flatten)]
    pub dist: Dist,
}

/// What the units are drawn around: one design, or every cell of a sweep.
#[derive(Debug, Clone)]
pub enum Nominal {
    Design { text: String, model: Model },
    Sweep(Box<Sweep>),
}

/// A validated tolerance spec.
#[derive(Debug, Clone)]
pub struct Tolerance {
    pub name: String,
    pub origin: String,
    pub text: String,
    pub nominal: Nominal,
    pub params: Vec<Toleranced>,
    /// Correlation matrix of the underlying normals (identity when none is given).
    pub correlation: Vec<Vec<f64>>,
    pub samples: u32,
    pub seed: u32,
    pub sampling: Sampling,
    pub nonlinear: bool,
}

impl Tolerance {
    /// A model the tolerance applies to: the design, or cell 0 of the sweep.
    pub fn any_model(&self) -> Model {
        match &self.nominal {
            Nominal::Design { model, .. } => model.clone(),
            Nominal::Sweep(s) => s.base.clone(),
        }
    }

    pub fn correlated(&self) -> bool {
        self.correlation.iter().enumerate().any(|(i, r)| r.iter().enumerate().any(|(j, &v)| i != j && v != 0.0))
    }
}

#[derive(Debug, Error)]
pub enum ToleranceError {
    #[error("{origin}: cannot read the tolerance spec: {message}")]
    Io { origin: String, message: String },
    #[error("{origin}: {message}")]
    Toml { origin: String, message: String },
    #[error("{origin}:{line}: {message}")]
    Invalid { origin: String, line: usize, message: String },
    #[error("{origin}: {message}")]
    Spec { origin: String, message: String },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    tolerance: RawHeader,
    #[serde(default)]
    param: Vec<RawParam>,
    #[serde(default)]
    correlation: Vec<RawCorrelation>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHeader {
    name: String,
    design: Option<Spanned<String>>,
    sweep: Option<Spanned<String>>,
    samples: Option<Spanned<i64>>,
    seed: Option<Spanned<i64>>,
    sampling: Option<Sampling>,
    nonlinear: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParam {
    param: Spanned<String>,
    dist: Spanned<String>,
    sigma: Option<Spanned<f64>>,
    half_width: Option<Spanned<f64>>,
    sigma_ln: Option<Spanned<f64>>,
    percent: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCorrelation {
    params: Spanned<Vec<String>>,
    rho: Spanned<f64>,
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// Read a tolerance spec file.
pub fn load(path: &Path) -> Result<Tolerance, ToleranceError> {
    let origin = path.display().to_string();
    let text = crate::io::read_input(path, crate::io::TOML_INPUT_LIMIT)
        .map_err(|e| ToleranceError::Io { origin: origin.clone(), message: e.to_string() })?;
    parse(&text, &origin, path.parent())
}

/// Parse and validate a tolerance spec; `dir` resolves a relative `sweep` path.
pub fn parse(text: &str, origin: &str, dir: Option<&Path>) -> Result<Tolerance, ToleranceError> {
    let raw: Raw = toml::from_str(text)
        .map_err(|e| ToleranceError::Toml { origin: origin.to_string(), message: crate::io::toml_message(text, &e) })?;
    let at = |offset: usize, message: String| ToleranceError::Invalid {
        origin: origin.to_string(),
        line: line_of(text, offset),
        message,
    };
    let spec_err = |message: String| ToleranceError::Spec { origin: origin.to_string(), message };
    let h = raw.tolerance;
    let nominal = match (&h.design, &h.sweep) {
        (Some(d), None) => {
            let model = preset::load_design(d.get_ref()).map_err(|e| at(d.span().start, format!("design: {e}")))?;
            Nominal::Design { text: d.get_ref().clone(), model }
        }
        (None, Some(s)) => {
            let path = match dir {
                Some(d) => d.join(s.get_ref()),
                None => s.get_ref().into(),
            };
            match crate::atlas::spec::load_any(&path).map_err(|e| at(s.span().start, format!("sweep: {e}")))? {
                AnySweep::Friction(sw) => Nominal::Sweep(Box::new(sw)),
                AnySweep::Rail(_) => {
                    return Err(at(s.span().start, "sweep: a rail sweep; tolerances apply to friction sweeps".into()))
                }
            }
        }
        _ => {
            return Err(spec_err(
                "[tolerance]: expected exactly one of `design` (one design) or `sweep` (per cell)".into(),
            ))
        }
    };
    let model = match &nominal {
        Nominal::Design { model, .. } => model.clone(),
        Nominal::Sweep(s) => s.base.clone(),
    };
    let sampling = h.sampling.unwrap_or(Sampling::Sobol);
    let max = sampling.max_samples();
    let samples = match &h.samples {
        None => 256,
        Some(n) if (1..=max as i64).contains(n.get_ref()) => *n.get_ref() as u32,
        Some(n) => {
            return Err(at(
                n.span().start,
                format!("samples = {}: expected 1..={max} with {sampling:?} sampling", n.get_ref()),
            ))
        }
    };
    let seed = match &h.seed {
        None => 1,
        Some(s) if (0..=u32::MAX as i64).contains(s.get_ref()) => *s.get_ref() as u32,
        Some(s) => return Err(at(s.span().start, format!("seed = {}: expected 0..={}", s.get_ref(), u32::MAX))),
    };
    if raw.param.is_empty() {
        return Err(spec_err("no [[param]]: expected at least one toleranced parameter".into()));
    }
    if raw.param.len() > MAX_PARAMS {
        return Err(spec_err(format!("{} [[param]] tables: at most {MAX_PARAMS}", raw.param.len())));
    }
    let mut params: Vec<Toleranced> = Vec::new();
    for p in &raw.param {
        let name = p.param.get_ref();
        let key = model.canonical(name).ok_or_else(|| {
            at(p.param.span().start, format!("param = {name:?}: not a parameter of the {} preset", model.name))
        })?;
        if params.iter().any(|q| q.param == key) {
            return Err(at(p.param.span().start, format!("param = {name:?}: toleranced twice")));
        }
        let spreads: Vec<(&str, &Spanned<f64>)> =
            [("sigma", &p.sigma), ("half_width", &p.half_width), ("sigma_ln", &p.sigma_ln), ("percent", &p.percent)]
                .into_iter()
                .filter_map(|(k, v)| v.as_ref().map(|v| (k, v)))
                .collect();
        let dist_name = p.dist.get_ref().as_str();
        let own = match dist_name {
            "normal" => "sigma",
            "uniform" => "half_width",
            "lognormal" => "sigma_ln",
            other => {
                return Err(at(
                    p.dist.span().start,
                    format!("dist = {other:?}: expected \"normal\", \"uniform\" or \"lognormal\""),
                ))
            }
        };
        let [(k, v)] = spreads.as_slice() else {
            return Err(at(
                p.param.span().start,
                format!("param {name:?} ({dist_name}): expected exactly one spread, `{own}` or `percent`"),
            ));
        };
        let value = *v.get_ref();
        if *k != own && *k != "percent" {
            return Err(at(v.span().start, format!("{k} = {value}: a {dist_name} spread is `{own}` or `percent`")));
        }
        if !(value.is_finite() && value >= 0.0) || (*k == "percent" && value > 1000.0) {
            return Err(at(v.span().start, format!("{k} = {value}: expected a finite spread >= 0 (percent <= 1000)")));
        }
        let relative = *k == "percent";
        let s = if relative { value / 100.0 } else { value };
        let dist = match dist_name {
            "normal" => Dist::Normal { sigma: s, relative },
            "uniform" => Dist::Uniform { half_width: s, relative },
            _ => Dist::Lognormal { sigma_ln: s },
        };
        if matches!(dist, Dist::Lognormal { .. }) && model.params.get(&key) <= 0.0 {
            if let Nominal::Design { .. } = nominal {
                return Err(at(
                    p.param.span().start,
                    format!(
                        "param {name:?}: lognormal scatter needs a positive nominal, not {}",
                        model.params.get(&key)
                    ),
                ));
            }
        }
        params.push(Toleranced { param: key, dist });
    }
    let k = params.len();
    let mut correlation: Vec<Vec<f64>> =
        (0..k).map(|i| (0..k).map(|j| if i == j { 1.0 } else { 0.0 }).collect()).collect();
    let mut seen: Vec<((usize, usize), usize)> = Vec::new();
    for c in &raw.correlation {
        let names = c.params.get_ref();
        let idx: Vec<usize> = names
            .iter()
            .map(|n| {
                let key = model.canonical(n).unwrap_or_else(|| n.clone());
                params.iter().position(|p| p.param == key).ok_or_else(|| {
                    at(c.params.span().start, format!("correlation: {n:?} is not a toleranced [[param]]"))
                })
            })
            .collect::<Result<_, _>>()?;
        let rho = *c.rho.get_ref();
        if idx.len() != 2 || idx[0] == idx[1] {
            return Err(at(
                c.params.span().start,
                "correlation: params = [a, b] names two different parameters".into(),
            ));
        }
        if !(rho.is_finite() && rho.abs() < 1.0) {
            return Err(at(c.rho.span().start, format!("rho = {rho}: expected -1 < rho < 1")));
        }
        if let Some(line) = seen.iter().find(|(pair, _)| *pair == (idx[0].min(idx[1]), idx[0].max(idx[1]))).map(|s| s.1)
        {
            return Err(at(
                c.params.span().start,
                format!(
                    "correlation: {} and {} are correlated twice (first at line {line}): expected one rho per pair",
                    names[0], names[1]
                ),
            ));
        }
        seen.push(((idx[0].min(idx[1]), idx[0].max(idx[1])), line_of(text, c.params.span().start)));
        correlation[idx[0]][idx[1]] = rho;
        correlation[idx[1]][idx[0]] = rho;
    }
    if super::sampling::cholesky(&correlation).is_none() {
        return Err(spec_err(
            "[[correlation]]: the correlation matrix is not positive definite (the stated rhos cannot hold at once)"
                .into(),
        ));
    }
    Ok(Tolerance {
        name: h.name.clone(),
        origin: origin.to_string(),
        text: text.to_string(),
        nominal,
        params,
        correlation,
        samples,
        seed,
        sampling,
        nonlinear: h.nonlinear.unwrap_or(false),
    })
}
