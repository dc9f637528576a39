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
//! - Time histories: each run's [`super::features`] (contact-loss fraction, force RMS,
//!   vibration frequency, transient rate after the stated excitation, mean joint-force ratio)
//!   against the model's ensemble replay ([`super::runs`]): (model mean - measured) over the
//!   measured value's blocked sigma and the ensemble's scatter together.
//!
//! Stated conditions need not be exact: a fit may carry [`Stated`] adjustments, `actual =
//! factor x stated` (or `stated + offset` for `a_mm`), applied to the model's own value and to
//! every campaign row that states the parameter.
//!
//! Residuals are laid out as FRF points (file by file), campaign points, observed frequencies,
//! history features (run by run); [`Objective::experiments`] says which belong to which
//! measurement, so each can be tested against its own noise.

use std::collections::BTreeMap;

use serde::Serialize;

use super::dataset::Dataset;
use super::replay::{model_frf, with_conditions};
use super::runs::{self, RunTerm};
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

impl Sigmas {
    /// The dataset's stated sigmas, the defaults where it states none, floored.
    pub fn of(ds: &Dataset) -> Sigmas {
        Sigmas {
            frf_db: ds.noise.frf_db.unwrap_or(0.5).max(MIN_SIGMA_DB),
            mu: ds.noise.mu.unwrap_or(0.03).max(MIN_SIGMA_MU),
            frequency_hz: ds.noise.frequency_hz.unwrap_or(0.2).max(MIN_SIGMA_HZ),
        }
    }
}

/// Residual counts by experiment kind.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Counts {
    pub frf: usize,
    pub campaign: usize,
    pub frequency: usize,
    /// Time-history features.
    pub history: usize,
}

impl Counts {
    pub fn total(&self) -> usize {
        self.frf + self.campaign + self.frequency + self.history
    }

    /// Residuals of the linear experiments (FRF, campaign, frequencies): those first.
    pub fn linear(&self) -> usize {
        self.frf + self.campaign + self.frequency
    }
}

/// How a stated condition relates to the actual one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StatedForm {
    /// actual = factor x stated.
    Factor,
    /// actual = stated + offset (in the parameter's unit).
    Offset,
}

impl StatedForm {
    /// How a stated condition on `param` relates to the actual one: an offset for the contact
    /// offset (mm, of either sign), a factor for a stiffness or a ratio.
    pub fn of(param: &str) -> StatedForm {
        if param == "a_mm" {
            StatedForm::Offset
        } else {
            StatedForm::Factor
        }
    }
}

/// A fitted relation between the stated and the actual value of a parameter, applied to the
/// model's value and to every campaign row that states it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stated {
    pub key: &'static str,
    pub form: StatedForm,
    pub value: f64,
}

impl Stated {
    pub fn apply(&self, stated: f64) -> f64 {
        match self.form {
            StatedForm::Factor => stated * self.value,
            StatedForm::Offset => stated + self.value,
        }
    }
}

/// A campaign row's conditions as actually run: each stated value through its adjustment.
pub fn actual_conditions(conditions: &[(String, f64)], stated: &[Stated]) -> Vec<(String, f64)> {
    conditions
        .iter()
        .map(|(k, v)| (k.clone(), stated.iter().find(|s| s.key == k).map_or(*v, |s| s.apply(*v))))
        .collect()
}

/// The model with stated adjustments applied to its own values.
pub fn adjusted(model: &Model, stated: &[Stated]) -> Result<Model, DiagnoseError> {
    let mut m = model.clone();
    for s in stated {
        if model.params.index(s.key).is_none() {
            return Err(DiagnoseError::Effect(format!(
                "a stated {} relation for `{}`, which a {} model does not have",
                if s.form == StatedForm::Factor { "factor" } else { "offset" },
                s.key,
                model.kind.key()
            )));
        }
        m.params.set(s.key, s.apply(model.params.get(s.key)))?;
    }
    Ok(m)
}

/// One measurement and the residuals that belong to it.
#[derive(Debug, Clone, Serialize)]
pub struct Experiment {
    /// The file, with what is fitted of it where one file gives two (campaign points and
    /// their frequencies).
    pub label: String,
    pub kind: &'static str,
    #[serde(skip)]
    pub indices: Vec<usize>,
}

/// One campaign point as fitted: signed mu, observed unstable, observed frequency (unstable
/// only), and the index of its campaign in the dataset.
type Point = (f64, bool, Option<f64>, usize);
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
    /// The time histories fitted, and those that are not with the reason.
    pub runs: Vec<RunTerm>,
    pub runs_skipped: Vec<(String, String)>,
    pub experiments: Vec<Experiment>,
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
        let sigmas = Sigmas::of(ds);
        let mut map: BTreeMap<String, Group> = BTreeMap::new();
        let mut mu_max: f64 = 0.0;
        let mut counts = Counts { frf: ds.frfs.iter().map(|f| f.frequency_hz.len()).sum(), ..Default::default() };
        for (ci, c) in ds.campaigns.iter().enumerate() {
            for p in &c.points {
                let key = format!("{:?}", p.conditions);
                let entry = map.entry(key).or_insert_with(|| (p.conditions.clone(), Vec::new()));
                let f = if p.unstable { p.frequency_hz } else { None };
                entry.1.push((p.mu, p.unstable, f, ci));
                mu_max = mu_max.max(p.mu.abs());
                counts.campaign += 1;
                counts.frequency += f.is_some() as usize;
            }
        }
        let groups: Vec<Group> = map.into_values().collect();
        let sensors = super::features::Sensors {
            force_n: ds.noise.force_n.unwrap_or(0.0),
            accel_m_per_s2: ds.noise.accel_m_per_s2,
            frequency_hz: sigmas.frequency_hz,
        };
        let (runs, runs_skipped) = runs::terms(ds, sensors, sigmas.mu);
        counts.history = runs.iter().map(|r| r.measured.len()).sum();
        // Which residual belongs to which measurement, in the layout of `try_residuals`; named
        // by their path inside the dataset, so a report does not depend on where it lies.
        let rel = |f: &str| ds.relative(f);
        let runs_skipped: Vec<(String, String)> = runs_skipped.into_iter().map(|(f, w)| (rel(&f), w)).collect();
        let mut experiments = Vec::new();
        let mut at = 0;
        for f in &ds.frfs {
            experiments.push(Experiment {
                label: rel(&f.file),
                kind: "frf",
                indices: (at..at + f.frequency_hz.len()).collect(),
            });
            at += f.frequency_hz.len();
        }
        let mut camp: Vec<Vec<usize>> = vec![Vec::new(); ds.campaigns.len()];
        let mut freq: Vec<Vec<usize>> = vec![Vec::new(); ds.campaigns.len()];
        let mut fi = counts.linear() - counts.frequency;
        for (_, points) in &groups {
            for p in points {
                camp[p.3].push(at);
                at += 1;
            }
            for p in points.iter().filter(|p| p.2.is_some()) {
                freq[p.3].push(fi);
                fi += 1;
            }
        }
        for (ci, c) in ds.campaigns.iter().enumerate() {
            experiments.push(Experiment { label: rel(&c.file), kind: "campaign", indices: camp[ci].clone() });
            if !freq[ci].is_empty() {
                experiments.push(Experiment {
                    label: format!("{} (flutter frequencies)", rel(&c.file)),
                    kind: "campaign_frequency",
                    indices: freq[ci].clone(),
                });
            }
        }
        let mut at = counts.linear();
        for r in &runs {
            experiments.push(Experiment {
                label: rel(&r.file),
                kind: "history",
                indices: (at..at + r.measured.len()).collect(),
            });
            at += r.measured.len();
        }
        Objective { ds, sigmas, groups, mu_max: mu_max + 0.5, counts, runs, runs_skipped, experiments }
    }

    /// Weighted residuals of `model` (with `stated` adjustments); a model that cannot be
    /// assembled or analysed gets a large residual everywhere, so a fit steps back from it.
    pub fn residuals(&self, model: &Model, stated: &[Stated]) -> Vec<f64> {
        self.residuals_many(&[(model, stated)]).pop().expect("one model in, one out")
    }

    /// Sum of squared weighted residuals.
    pub fn chi2(&self, model: &Model, stated: &[Stated]) -> f64 {
        self.residuals(model, stated).iter().map(|r| r * r).sum()
    }

    /// Residuals of several models at once: their time histories run as one batch.
    pub fn residuals_many(&self, models: &[(&Model, &[Stated])]) -> Vec<Vec<f64>> {
        let mut lin: Vec<Vec<f64>> = models
            .iter()
            .map(|(m, s)| self.linear_residuals(m, s).unwrap_or_else(|_| vec![FAILED_RESIDUAL; self.counts.linear()]))
            .collect();
        for (l, h) in lin.iter_mut().zip(self.history_residuals_many(models)) {
            l.extend(h);
        }
        lin
    }

    /// The time-history residuals of several models, one batch.
    pub fn history_residuals_many(&self, models: &[(&Model, &[Stated])]) -> Vec<Vec<f64>> {
        if self.runs.is_empty() {
            return vec![Vec::new(); models.len()];
        }
        let adjusted: Vec<Option<Model>> = models.iter().map(|(m, s)| adjusted(m, s).ok()).collect();
        let ok: Vec<&Model> = adjusted.iter().flatten().collect();
        let mut values = runs::evaluate(&self.runs, &ok).into_iter();
        adjusted
            .iter()
            .map(|a| match a.as_ref().and_then(|_| values.next().flatten()) {
                Some(v) => runs::residuals(&self.runs, &v),
                None => vec![FAILED_RESIDUAL; self.counts.history],
            })
            .collect()
    }

    /// Every residual, or why the model cannot be compared with the data.
    pub fn try_residuals(&self, model: &Model, stated: &[Stated]) -> Result<Vec<f64>, DiagnoseError> {
        let mut r = self.linear_residuals(model, stated)?;
        if !self.runs.is_empty() {
            let m = adjusted(model, stated)?;
            let v = runs::evaluate(&self.runs, &[&m]).pop().flatten().ok_or_else(|| {
                DiagnoseError::Incomparable(format!(
                    "`{}` cannot replay the time histories (no steady sliding state, or a mode too fast for the \
                     {} s step)",
                    model.name,
                    runs::MODEL_DT
                ))
            })?;
            r.extend(runs::residuals(&self.runs, &v));
        }
        Ok(r)
    }

    /// The FRF, campaign and frequency residuals.
    pub fn linear_residuals(&self, model: &Model, stated: &[Stated]) -> Result<Vec<f64>, DiagnoseError> {
        let model = &adjusted(model, stated)?;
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
            let at = with_conditions(model, &actual_conditions(conditions, stated))?;
            let mut b = [None, None];
            for (i, side) in [Side::Kb, Side::Kf].into_iter().enumerate() {
                if points.iter().any(|p| (p.0 < 0.0) == (side == Side::Kb)) {
                    // Stable to mu_max: the boundary is taken at mu_max, which keeps the residual
                    // continuous as a fit moves the boundary past it.
                    b[i] = Some(boundary::refined_abs_mu(&at, side, opts)?.unwrap_or(opts.mu_max));
                }
            }
            for &(mu, unstable, f_obs, _) in points {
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
