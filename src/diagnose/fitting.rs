//! Fitting a model to a dataset: the numbers freed in a fit (calibration parameters under
//! priors, an effect's number, a stated-versus-actual relation) in bounded logistic
//! coordinates, Levenberg-Marquardt over the [`Objective`]'s residuals and the priors'
//! ([`crate::fit`]; time-history features differentiated by central secants over one batch),
//! each number's delta-method sigma and, where asked, its chi2 profile, the model-selection
//! criteria of a fit, and the leave-one-experiment-out cross-check of an extension.

use nalgebra::DMatrix;
use serde::Serialize;

use super::effects;
use super::objective::{Objective, Stated, StatedForm};
use crate::fit::{forward_jacobian, least_squares_with};
use crate::model::ParamError;
use crate::model::{Model, ModelKind};

/// 1-sigma of a calibration parameter's prior, relative (log-normal about the preset's value):
/// what a preset's head mass or suspension stiffness is usually known to.
pub const CALIBRATION_PRIOR: f64 = 0.10;
/// Hard bounds of calibration parameters, a factor either way of the preset's value: only to
/// keep a fit inside physical values; the prior does the constraining.
pub const CALIBRATION_RANGE: f64 = 2.5;
/// Step of the central secants that differentiate time-history features, in the fit's
/// logistic coordinate (about 6 % of a parameter's range at its centre).
pub const SECANT_STEP: f64 = 0.25;
/// A diagnosis fit ends when a step lowers chi2 by less than this share of it, or moves the
/// coordinates by less than this share of their norm. With chi2 near the residual count
/// (hundreds) that is a few hundredths: a hundredth of the smallest AICc difference a rule
/// reads (`DISTINCT_AICC` = 4). MINPACK's 1.5e-8 costs a third more time-history batches (a
/// rig dataset: 879 M against 618 M variant-steps, 76 s against 54 s; measured). Where a fit
/// crawls along a flat direction (saturating ensemble features: a full-layout Stribeck A =
/// 3.80, seed 103, stopped at 4.00 where MINPACK's tolerance walks on to 3.80) the reported
/// numbers are still right: the chosen model's profile finds the lower point and sends the
/// fit on from it (3.84, 3-sigma [3.49, 4.40]), and a rival's gain is short by about that
/// crawl, well below the AICc differences a rule reads.
pub const DECISION_TOL: f64 = 1e-4;
/// Residual of every point when a model cannot be assembled at a trial point.
const FAILED: f64 = 1e3;

/// Parameters calibrated before any effect is tried, by model kind.
pub fn calibration(kind: ModelKind) -> &'static [&'static str] {
    match kind {
        ModelKind::ArticulatedFrame => &["mh_kg", "kh_n_per_m", "kth_n_m_per_rad"],
        ModelKind::TwoMass => {
            &["m_head_kg", "k_head_n_per_m", "c_head_n_s_per_m", "m_frame_kg", "k_frame_n_per_m", "c_frame_n_s_per_m"]
        }
        ModelKind::SingleMass => &["m_kg", "k_n_per_m", "c_n_s_per_m"],
    }
}

/// What a fitted number sets: a model parameter, or how a stated condition relates to the actual.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Target {
    Param(&'static str),
    Stated(&'static str, StatedForm),
}

/// A fitted parameter's bounds, scale and prior; the fit runs on `u`, mapped into the bounds
/// by a logistic function, so bounds hold without a constrained solver.
#[derive(Debug, Clone, Copy)]
pub(super) struct Free {
    pub(super) target: Target,
    pub(super) lo: f64,
    pub(super) hi: f64,
    pub(super) log: bool,
    /// Calibration prior: the preset's value (log-normal, sigma [`CALIBRATION_PRIOR`]).
    pub(super) prior: Option<f64>,
}

impl Free {
    pub(super) fn calibration(key: &'static str, v: f64) -> Free {
        let (a, b) = (v / CALIBRATION_RANGE, v * CALIBRATION_RANGE);
        let (lo, hi) = (a.min(b), a.max(b));
        Free { target: Target::Param(key), lo, hi, log: lo > 0.0, prior: Some(v) }
    }

    pub(super) fn key(&self) -> &'static str {
        match self.target {
            Target::Param(k) | Target::Stated(k, _) => k,
        }
    }

    pub(super) fn t(&self, v: f64) -> f64 {
        let t =
            if self.log { (v / self.lo).ln() / (self.hi / self.lo).ln() } else { (v - self.lo) / (self.hi - self.lo) };
        t.clamp(1e-6, 1.0 - 1e-6)
    }

    pub(super) fn value_at_t(&self, t: f64) -> f64 {
        effects::scale(self.lo, self.hi, self.log, t)
    }

    pub(super) fn u_of(&self, v: f64) -> f64 {
        let t = self.t(v);
        (t / (1.0 - t)).ln()
    }

    pub(super) fn value(&self, u: f64) -> f64 {
        self.value_at_t(1.0 / (1.0 + (-u).exp()))
    }

    /// d value / d u.
    pub(super) fn slope(&self, u: f64) -> f64 {
        let t = 1.0 / (1.0 + (-u).exp());
        let dt = t * (1.0 - t);
        if self.log {
            self.value(u) * (self.hi / self.lo).ln() * dt
        } else {
            (self.hi - self.lo) * dt
        }
    }

    /// The prior's residual at `v` (signed sigmas from the preset's value).
    pub(super) fn prior_residual(&self, v: f64) -> Option<f64> {
        self.prior.map(|p| (v / p).abs().ln() / CALIBRATION_PRIOR)
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct FittedParam {
    pub key: &'static str,
    /// Set where the number is a stated-versus-actual relation of `key`, not its value.
    pub stated: Option<StatedForm>,
    pub value: f64,
    /// One-sigma uncertainty (delta method through the bound transform; NaN if unknown).
    pub std: f64,
    pub bounds: (f64, f64),
    /// Within 1 % of the bound range of a bound: the data push it further than allowed.
    pub at_bound: bool,
    /// Whether the data determine it (false: no data residual depends on it, e.g. every
    /// campaign row states it as a condition; its value is then arbitrary, or only its
    /// prior's).
    pub determined: bool,
    /// A calibration parameter's prior centre (the preset's value) and its distance from it
    /// in prior sigmas (signed).
    pub prior: Option<f64>,
    pub prior_sigmas: Option<f64>,
    /// An effect's number in the chosen model (None elsewhere: each profile is another batch
    /// of time histories): where chi2 rises by 1 (68 %) and by 9 (3 sigma) along it, the
    /// others following it by one Gauss-Newton step; a bound where it does not rise that far.
    /// Time-history features saturate, so the delta-method sigma can be far too small on one
    /// side (rig, seed 206: contact damping 1744 hidden, fitted 3162 +- 433, while the truth
    /// fits as well as the fit, chi2 1.3 higher).
    pub interval_68: Option<(f64, f64)>,
    pub interval_3sigma: Option<(f64, f64)>,
    /// Whether the fit moved it off its start (a fit that never moved reports the start's
    /// value with a sigma that describes nothing).
    pub moved: bool,
}

impl FittedParam {
    /// Whether `v` lies within 3 sigma of the fitted number: inside its profile interval
    /// where there is one, else within 3 delta-method sigmas.
    pub fn within_3sigma(&self, v: f64) -> bool {
        match self.interval_3sigma {
            Some((lo, hi)) => (lo..=hi).contains(&v),
            None => self.std.is_finite() && (self.value - v).abs() <= 3.0 * self.std,
        }
    }

    /// Its 1-sigma column in a report: the number, or why there is none.
    pub fn sigma_text(&self, sig: impl Fn(f64) -> String) -> String {
        if !self.determined {
            if self.prior.is_some() {
                "not determined by these data (held by its prior)".into()
            } else {
                "not determined by these data".into()
            }
        } else if self.std.is_finite() {
            sig(self.std)
        } else {
            "none (at a bound)".into()
        }
    }

    /// How a report names it: `ks_n_per_m`, or `ks_n_per_m (actual / stated)`.
    pub fn label(&self) -> String {
        match self.stated {
            None => self.key.to_string(),
            Some(StatedForm::Factor) => format!("{} (actual / stated)", self.key),
            Some(StatedForm::Offset) => format!("{} (actual - stated)", self.key),
        }
    }
}

/// How one measurement fares under a fitted model: its chi2 against its own noise.
#[derive(Debug, Clone, Serialize)]
pub struct ExperimentFit {
    pub label: String,
    pub kind: &'static str,
    pub n: usize,
    pub chi2: f64,
    /// RMS residual in units of the noise.
    pub rms: f64,
    /// chi2 within the 99.9 % point of chi2 with n degrees of freedom.
    pub consistent: bool,
}

/// A model fitted to the data and how well it does.
#[derive(Debug, Clone, Serialize)]
pub struct Fitted {
    #[serde(skip)]
    pub model: Model,
    pub params: Vec<FittedParam>,
    /// Stated-versus-actual relations the fit carries.
    pub stated: Vec<Stated>,
    /// Data chi2 plus the calibration priors' terms.
    pub chi2: f64,
    pub prior_chi2: f64,
    /// Data residuals plus prior terms.
    pub n: usize,
    pub k: usize,
    pub aicc: f64,
    pub bic: f64,
    /// Every experiment, and the whole, within their 99.9 % points.
    pub consistent_with_noise: bool,
    pub experiments: Vec<ExperimentFit>,
    pub evaluations: usize,
    /// Laplace approximation of the log evidence, ln p(data | model), up to a constant that
    /// is the same for every model of one dataset: the stated priors on the calibration
    /// numbers (log-normal, [`CALIBRATION_PRIOR`]), a prior uniform over its fit bounds
    /// (in the fit's scale) on every other number (`Problem::log_evidence`). An unfitted
    /// model has -chi2/2.
    pub log_evidence: f64,
    /// Where the fit ended (None for a scored, unfitted model).
    #[serde(skip)]
    pub optimum: Option<Optimum>,
}

impl Fitted {
    /// A fit of `params.len()` parameters with data residuals `r` and prior residuals `prior`.
    pub(super) fn new(
        obj: &Objective,
        model: Model,
        params: Vec<FittedParam>,
        stated: Vec<Stated>,
        r: &[f64],
        prior: &[f64],
        evaluations: usize,
    ) -> Fitted {
        let k = params.len();
        let data: f64 = r.iter().map(|x| x * x).sum();
        let prior_chi2: f64 = prior.iter().map(|x| x * x).sum();
        let n = r.len() + prior.len();
        let (aicc, bic, whole) = criteria(data + prior_chi2, n, k);
        let experiments: Vec<ExperimentFit> = obj
            .experiments
            .iter()
            .filter(|e| !e.indices.is_empty())
            .map(|e| {
                let chi2: f64 = e.indices.iter().map(|&i| r[i] * r[i]).sum();
                let n = e.indices.len();
                ExperimentFit {
                    label: e.label.clone(),
                    kind: e.kind,
                    n,
                    chi2,
                    rms: (chi2 / n as f64).sqrt(),
                    consistent: chi2 <= chi2_999(n as f64),
                }
            })
            .collect();
        let consistent_with_noise = whole && experiments.iter().all(|e| e.consistent);
        Fitted {
            model,
            params,
            stated,
            chi2: data + prior_chi2,
            prior_chi2,
            n,
            k,
            aicc,
            bic,
            consistent_with_noise,
            experiments,
            evaluations,
            log_evidence: -0.5 * (data + prior_chi2),
            optimum: None,
        }
    }

    /// The experiments still beyond their noise.
    pub fn misfits(&self) -> Vec<&ExperimentFit> {
        self.experiments.iter().filter(|e| !e.consistent).collect()
    }
}

/// The 99.9 % point of chi2 with `nu` degrees of freedom (Wilson-Hilferty: within 2 % of the
/// exact point from nu = 3, where the normal approximation is 35 % low).
pub fn chi2_999(nu: f64) -> f64 {
    let nu = nu.max(1.0);
    let a = 2.0 / (9.0 * nu);
    nu * (1.0 - a + 3.0902 * a.sqrt()).powi(3)
}

/// AICc, BIC and whether chi2 lies within its 99.9 % point, for `n` residuals and `k` parameters.
pub fn criteria(chi2: f64, n: usize, k: usize) -> (f64, f64, bool) {
    let (nf, kf) = (n as f64, k as f64);
    let aicc = chi2 + 2.0 * kf + if n > k + 1 { 2.0 * kf * (kf + 1.0) / (nf - kf - 1.0) } else { f64::INFINITY };
    let bic = chi2 + kf * nf.ln();
    (aicc, bic, chi2 <= chi2_999(nf - kf))
}

pub(super) fn set_all(base: &Model, frees: &[Free], values: &[f64]) -> Result<(Model, Vec<Stated>), ParamError> {
    let mut m = base.clone();
    let mut stated = Vec::new();
    for (f, v) in frees.iter().zip(values) {
        match f.target {
            Target::Param(k) => m.params.set(k, *v)?,
            Target::Stated(key, form) => stated.push(Stated { key, form, value: *v }),
        }
    }
    Ok((m, stated))
}

/// One fit's residual function: the objective's residuals and the calibration priors' at
/// logistic coordinates `u` of `frees` on `base`, laid out as linear experiments, time-history
/// features, priors. The Jacobian of the linear experiments and priors is taken by forward
/// differences, that of the time-history features by central secants of [`SECANT_STEP`] over
/// one batch of every shifted model.
pub(super) struct Problem<'o, 'd> {
    obj: &'o Objective<'d>,
    base: &'o Model,
    frees: &'o [Free],
    nl: usize,
    nh: usize,
    np: usize,
}

impl<'o, 'd> Problem<'o, 'd> {
    pub(super) fn new(obj: &'o Objective<'d>, base: &'o Model, frees: &'o [Free]) -> Self {
        let (nl, nh) = (obj.counts.linear(), obj.counts.history);
        let np = frees.iter().filter(|f| f.prior.is_some()).count();
        Problem { obj, base, frees, nl, nh, np }
    }

    fn values(&self, u: &[f64]) -> Vec<f64> {
        self.frees.iter().zip(u).map(|(f, u)| f.value(*u)).collect()
    }

    fn priors(&self, u: &[f64]) -> Vec<f64> {
        self.frees.iter().zip(self.values(u)).filter_map(|(f, v)| f.prior_residual(v)).collect()
    }

    /// Linear residuals then priors: what forward differences can take.
    fn lin_prior(&self, u: &[f64]) -> Vec<f64> {
        let mut r = match set_all(self.base, self.frees, &self.values(u)) {
            Ok((m, st)) => self.obj.linear_residuals(&m, &st).unwrap_or_else(|_| vec![FAILED; self.nl]),
            Err(_) => vec![FAILED; self.nl],
        };
        r.extend(self.priors(u));
        r
    }

    fn hist_many(&self, us: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let set: Vec<Option<(Model, Vec<Stated>)>> =
            us.iter().map(|u| set_all(self.base, self.frees, &self.values(u)).ok()).collect();
        let ok: Vec<(&Model, &[Stated])> = set.iter().flatten().map(|(m, s)| (m, s.as_slice())).collect();
        let mut h = self.obj.history_residuals_many(&ok).into_iter();
        set.iter().map(|s| if s.is_some() { h.next().expect("one per model") } else { vec![FAILED; self.nh] }).collect()
    }

    /// Every residual at many points, the time histories of all in one batch.
    fn full_many(&self, us: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let hs = if self.nh > 0 { self.hist_many(us) } else { vec![Vec::new(); us.len()] };
        us.iter()
            .zip(hs)
            .map(|(u, h)| {
                let lp = self.lin_prior(u);
                let mut r = lp[..self.nl].to_vec();
                r.extend(h);
                r.extend_from_slice(&lp[self.nl..]);
                r
            })
            .collect()
    }

    fn full(&self, u: &[f64]) -> Vec<f64> {
        self.full_many(&[u.to_vec()]).pop().expect("one")
    }

    fn jacobian(&self, u: &[f64], r: &[f64]) -> DMatrix<f64> {
        let (nl, nh, np) = (self.nl, self.nh, self.np);
        let r_lp: Vec<f64> = r[..nl].iter().chain(&r[nl + nh..]).copied().collect();
        let jl = forward_jacobian(|x| self.lin_prior(x), u, &r_lp);
        let mut j = DMatrix::zeros(r.len(), u.len());
        for i in 0..nl {
            j.set_row(i, &jl.row(i));
        }
        for i in 0..np {
            j.set_row(nl + nh + i, &jl.row(nl + i));
        }
        if nh > 0 {
            let shifted: Vec<Vec<f64>> = (0..u.len())
                .flat_map(|c| {
                    [1.0, -1.0].map(|s| {
                        let mut x = u.to_vec();
                        x[c] += s * SECANT_STEP;
                        x
                    })
                })
                .collect();
            let h = self.hist_many(&shifted);
            for c in 0..u.len() {
                for i in 0..nh {
                    j[(nl + i, c)] = (h[2 * c][i] - h[2 * c + 1][i]) / (2.0 * SECANT_STEP);
                }
            }
        }
        j
    }

    /// Fit from logistic coordinates `u0`; `start_u` is recorded as where the fit began (the
    /// scan's point, kept through a restart).
    fn fit_u(&self, u0: &[f64], start_u: Vec<f64>) -> Fitted {
        let fit = least_squares_with(|u| self.full(u), |u, r| self.jacobian(u, r), u0, DECISION_TOL);
        let vals = self.values(&fit.params);
        let (model, stated) = set_all(self.base, self.frees, &vals).unwrap_or_else(|_| (self.base.clone(), Vec::new()));
        let std_u = fit.std_errors();
        let (nl, nh) = (self.nl, self.nh);
        // The data determine a number when their rows of the Jacobian carry at least 1 % of the
        // information its prior row does (any information at all, without a prior).
        let mut prior_row = nl + nh;
        let data_determined: Vec<bool> = self
            .frees
            .iter()
            .enumerate()
            .map(|(c, f)| {
                let data: f64 = (0..nl + nh).map(|i| fit.jacobian[(i, c)].powi(2)).sum();
                let prior = if f.prior.is_some() {
                    prior_row += 1;
                    fit.jacobian[(prior_row - 1, c)].powi(2)
                } else {
                    0.0
                };
                data.is_finite() && data > (0.01 * prior).max(1e-300)
            })
            .collect();
        let params = self
            .frees
            .iter()
            .enumerate()
            .zip(&fit.params)
            .zip(&std_u)
            .zip(&data_determined)
            .map(|((((c, f), u), su), by_data)| {
                let v = f.value(*u);
                let t = f.t(v);
                let at_bound = !(0.01..=0.99).contains(&t);
                FittedParam {
                    interval_68: None,
                    interval_3sigma: None,
                    key: f.key(),
                    stated: match f.target {
                        Target::Stated(_, form) => Some(form),
                        Target::Param(_) => None,
                    },
                    value: v,
                    // At a bound the data push past it: no uncertainty describes that.
                    std: if at_bound { f64::NAN } else { su * f.slope(*u).abs() },
                    bounds: (f.lo, f.hi),
                    at_bound,
                    // At a bound the bound map's slope vanishes and so does the Jacobian column:
                    // that is the data pushing, not the data silent.
                    determined: (!su.is_nan() && *by_data) || at_bound,
                    prior: f.prior,
                    prior_sigmas: f.prior_residual(v),
                    moved: (u - start_u[c]).abs() > MOVED_U,
                }
            })
            .collect();
        let r = self.full(&fit.params);
        let (data, prior) = r.split_at(nl + nh);
        let mut fitted = Fitted::new(self.obj, model, params, stated, data, prior, fit.evaluations);
        fitted.log_evidence = self.log_evidence(&fit.params, fitted.chi2, &fit.jacobian);
        fitted.optimum = Some(Optimum { u: fit.params.clone(), start_u, std_u, jacobian: fit.jacobian, residuals: r });
        fitted
    }

    /// The Laplace approximation of the log evidence at optimum `u` (total chi2 `chi2`,
    /// Jacobian `jac` of every residual, priors' rows included), in the logistic coordinates:
    /// `-chi2/2 + ln p0(u) + (k/2) ln 2 pi - ln det(J^T J)/2`, where `p0` is what the priors'
    /// residual rows leave out: for a calibration number the log-normal's normalisation and
    /// the Jacobian of `ln v` in `u`, for an effect number the logistic density `t (1 - t)` of a
    /// prior uniform over its bounds. Burnham and Anderson's AICc and this evidence answer the
    /// same question with different penalties (AICc: 2 per number; the evidence: the prior's
    /// width against the data's), so the report gives both and says where they disagree.
    fn log_evidence(&self, u: &[f64], chi2: f64, jac: &DMatrix<f64>) -> f64 {
        let k = u.len();
        let mut ln_p0 = 0.0;
        for (f, &x) in self.frees.iter().zip(u) {
            let t = 1.0 / (1.0 + (-x).exp());
            let dt = t * (1.0 - t);
            match f.prior {
                Some(_) => {
                    // d ln v / d u for the log-scale map; a linear map's at the value.
                    let v = f.value(x);
                    let dlnv = (f.slope(x) / v).abs();
                    ln_p0 += dlnv.max(1e-300).ln() - (CALIBRATION_PRIOR * (2.0 * std::f64::consts::PI).sqrt()).ln();
                }
                None => ln_p0 += dt.max(1e-300).ln(),
            }
        }
        let info = jac.transpose() * jac;
        let det = info.determinant();
        if !(det.is_finite() && det > 0.0) {
            return f64::NAN;
        }
        -0.5 * chi2 + ln_p0 + 0.5 * k as f64 * (2.0 * std::f64::consts::PI).ln() - 0.5 * det.ln()
    }

    /// Fit from `start` (parameter units). A fit that did not move any number off its start
    /// stopped at its first step: the linearisation there predicted a descent that the
    /// residuals did not give (a kink at that very point, e.g. where the least-stable mode of
    /// a campaign's condition set changes; seen on a mis-set head suspension, chi2 2564 left
    /// where it was, while a start 3e-6 away in k_h fitted to 409). It is restarted from
    /// points [`RESTART_U`] either side of the start along every number, and the best kept.
    pub(super) fn fit(&self, start: &[f64]) -> Fitted {
        // Starts a little inside the bounds: at a bound the map has no gradient to leave it by.
        let u0: Vec<f64> = self.frees.iter().zip(start).map(|(f, v)| f.u_of(*v).clamp(-4.0, 4.0)).collect();
        let mut best = self.fit_u(&u0, u0.clone());
        if best.params.iter().any(|p| p.moved) || !promises_descent(&best) {
            return best;
        }
        for sign in [1.0, -1.0] {
            let shifted: Vec<f64> = u0.iter().map(|u| u + sign * RESTART_U).collect();
            let f = self.fit_u(&shifted, u0.clone());
            if f.chi2 < best.chi2 {
                best = f;
            }
        }
        best
    }

    /// The chi2 profiles of `fitted`'s effect numbers (those without a prior that the data
    /// determine), about its own optimum: its values and their intervals come from one optimum.
    /// A profile point lower than the optimum by [`PROFILE_RESTART_CHI2`] means the fit had
    /// stopped short: it is refitted from there (at most twice) and profiled again.
    pub(super) fn with_profiles(&self, mut fitted: Fitted) -> Fitted {
        for attempt in 0..3 {
            let Some(opt) = fitted.optimum.clone() else { return fitted };
            let mut lower: Option<(f64, Vec<f64>)> = None;
            let mut found: Vec<Option<[(f64, f64); 2]>> = vec![None; self.frees.len()];
            for (c, f) in self.frees.iter().enumerate() {
                let su = opt.std_u[c];
                if f.prior.is_some() || !fitted.params[c].determined || !su.is_finite() || su <= 0.0 {
                    continue;
                }
                let p = profile(&opt.u, &opt.jacobian, c, su, &|us: &[Vec<f64>]| self.full_many(us));
                if let Some((drop, u)) = p.lower {
                    if lower.as_ref().is_none_or(|l| drop > l.0) {
                        lower = Some((drop, u));
                    }
                }
                found[c] = Some(p.intervals);
            }
            if let Some((_, u)) = lower.filter(|_| attempt < 2) {
                let refit = self.fit_u(&u, opt.start_u.clone());
                if refit.chi2 < fitted.chi2 - 1e-9 {
                    fitted = refit;
                    continue;
                }
            }
            for (c, f) in self.frees.iter().enumerate() {
                if let Some([one, three]) = found[c] {
                    let p = &mut fitted.params[c];
                    p.interval_68 = Some((f.value(one.0), f.value(one.1)));
                    p.interval_3sigma = Some((f.value(three.0), f.value(three.1)));
                }
            }
            break;
        }
        fitted
    }

    /// Leave one experiment out: for each, this fit and `reference`'s (both with their
    /// optimum) refitted to the other experiments by one Gauss-Newton step from their
    /// optimum, and the left-out experiment's chi2 under each. Where the other experiments
    /// carry less than [`CROSS_CHECK_INFORMATION`] of what the whole dataset knows of one of
    /// this fit's effect numbers, the left-out experiment alone determines it: its prediction
    /// would only repeat the fit, so it is marked as not a check.
    pub(super) fn cross_check(&self, fitted: &Fitted, reference: (&Problem, &Fitted)) -> Option<Vec<LeftOut>> {
        let (rp, rf) = reference;
        let (opt, ropt) = (fitted.optimum.as_ref()?, rf.optimum.as_ref()?);
        let exps: Vec<&super::objective::Experiment> =
            self.obj.experiments.iter().filter(|e| !e.indices.is_empty()).collect();
        if exps.len() < 2 {
            return None;
        }
        let effect_cols: Vec<usize> = (0..self.frees.len()).filter(|&c| self.frees[c].prior.is_none()).collect();
        let step = |o: &Optimum, out: &[usize]| -> (Vec<f64>, Vec<f64>) {
            let keep: Vec<usize> = (0..o.residuals.len()).filter(|i| !out.contains(i)).collect();
            let j = o.jacobian.select_rows(&keep);
            let r = nalgebra::DVector::from_iterator(keep.len(), keep.iter().map(|&i| o.residuals[i]));
            let pinv = j.clone().pseudo_inverse(1e-12).unwrap_or_else(|_| DMatrix::zeros(j.ncols(), j.nrows()));
            let du = -(&pinv * r);
            let u: Vec<f64> =
                o.u.iter().zip(du.iter()).map(|(u, d)| (u + d).clamp(-LEFT_OUT_U_MAX, LEFT_OUT_U_MAX)).collect();
            (u, marginal_variances(&j))
        };
        let full_var = marginal_variances(&opt.jacobian);
        let mut ours = Vec::new();
        let mut theirs = Vec::new();
        let mut alone = Vec::new();
        for e in &exps {
            let (u, var) = step(opt, &e.indices);
            // Information of the others relative to the whole: var_whole / var_others.
            let by_it = effect_cols.iter().any(|&c| {
                let ratio = if var[c] > 0.0 && var[c].is_finite() { full_var[c] / var[c] } else { 0.0 };
                ratio.is_nan() || ratio < CROSS_CHECK_INFORMATION
            });
            alone.push(by_it);
            ours.push(u);
            theirs.push(step(ropt, &e.indices).0);
        }
        let (r_ours, r_theirs) = (self.full_many(&ours), rp.full_many(&theirs));
        Some(
            exps.iter()
                .enumerate()
                .map(|(i, e)| {
                    let chi2 = |r: &[f64]| e.indices.iter().map(|&k| r[k] * r[k]).sum::<f64>();
                    LeftOut {
                        label: e.label.clone(),
                        kind: e.kind,
                        chi2_reference: chi2(&r_theirs[i]),
                        chi2_extended: chi2(&r_ours[i]),
                        determines_alone: alone[i],
                    }
                })
                .collect(),
        )
    }
}

/// Whether a fit that stayed at its start had a descent to find there: the Gauss-Newton
/// model at the start predicts a chi2 drop of at least 1. A number the data do not see (a flat
/// direction) stays put rightly and is not restarted.
fn promises_descent(f: &Fitted) -> bool {
    let Some(o) = f.optimum.as_ref() else { return false };
    let r = nalgebra::DVector::from_column_slice(&o.residuals);
    let Ok(pinv) = o.jacobian.clone().pseudo_inverse(1e-12) else { return false };
    let explained = &o.jacobian * (pinv * &r);
    explained.norm_squared() >= 1.0
}

/// Each number's marginal variance under Jacobian `j` at unit noise ([`crate::fit::covariance_of`]:
/// NaN where `j` does not determine it).
fn marginal_variances(j: &DMatrix<f64>) -> Vec<f64> {
    match crate::fit::covariance_of(j, 1.0) {
        Some(cov) => (0..j.ncols()).map(|c| cov[(c, c)]).collect(),
        None => vec![f64::NAN; j.ncols()],
    }
}

/// Fit `frees` of `base` from `start` (parameter units): [`Problem::fit`].
pub(super) fn fit(obj: &Objective, base: &Model, frees: &[Free], start: &[f64]) -> Fitted {
    Problem::new(obj, base, frees).fit(start)
}

/// A fit whose number ends within this of its start (logistic coordinate) never moved: its
/// sigma describes the start, not an optimum.
const MOVED_U: f64 = 1e-6;
/// How far from a stalled start its restarts lie, in the logistic coordinate (for a
/// calibration number about 1 % of its value).
const RESTART_U: f64 = 0.02;
/// A chi2 profile point this much below the optimum sends the fit on from there.
const PROFILE_RESTART_CHI2: f64 = 0.5;
/// The share of the whole dataset's information (inverse marginal variance) on an effect
/// number that the other experiments must carry for a left-out experiment to test it: below
/// it, that experiment alone determines the number and its "prediction" repeats the fit.
pub const CROSS_CHECK_INFORMATION: f64 = 0.1;
/// Left-out refits stay within this logistic coordinate (t = 3e-4 .. 1 - 3e-4).
const LEFT_OUT_U_MAX: f64 = 8.0;

/// Where a fit ended, kept for its profiles and cross-checks (logistic coordinates).
#[derive(Debug, Clone)]
pub struct Optimum {
    pub u: Vec<f64>,
    /// Where the fit began.
    pub start_u: Vec<f64>,
    pub std_u: Vec<f64>,
    pub jacobian: DMatrix<f64>,
    /// Residuals at `u`: data then priors.
    pub residuals: Vec<f64>,
}

/// One experiment left out of a fit and predicted from the others.
#[derive(Debug, Clone, Serialize)]
pub struct LeftOut {
    pub label: String,
    pub kind: &'static str,
    /// Its chi2 under the reference model (the calibrated baseline, or the first effect
    /// alone) refitted without it.
    pub chi2_reference: f64,
    /// Its chi2 under the extended model refitted without it.
    pub chi2_extended: f64,
    /// The other experiments carry too little information on an effect number for this one
    /// to test it ([`CROSS_CHECK_INFORMATION`]): not counted.
    pub determines_alone: bool,
}

/// Fitted numbers' coordinate (logistic, [`Free::value`]) is scanned no further than this:
/// t = 0.0025..0.9975 of the bound range.
const PROFILE_U_MAX: f64 = 6.0;
/// Profile points, in delta-method sigmas from the optimum, either side.
const PROFILE_STEPS: [f64; 9] = [0.5, 1.0, 1.5, 2.0, 3.0, 4.5, 7.0, 11.0, 17.0];

/// A chi2 profile: where it rises by 1 and by 9 from the optimum, `[(lo, hi); 2]` in the
/// logistic coordinate (infinite where a side does not rise that far: the bound), and the
/// lowest point with the others following, where it lies [`PROFILE_RESTART_CHI2`] below the
/// optimum (its chi2 drop, the point).
struct Profile {
    intervals: [(f64, f64); 2],
    lower: Option<(f64, Vec<f64>)>,
}

/// The chi2 profile along fitted number `c` about the optimum `u` (logistic coordinates). The
/// other numbers follow by one Gauss-Newton step from the optimum's Jacobian (chi2 of the
/// residual projected off their columns), so the whole profile costs one batch of time
/// histories, not a fit per point. The rise is measured from the optimum's own point, so its
/// intervals always contain it.
fn profile(
    u: &[f64],
    jac: &DMatrix<f64>,
    c: usize,
    sigma_u: f64,
    residuals_many: &impl Fn(&[Vec<f64>]) -> Vec<Vec<f64>>,
) -> Profile {
    let others = jac.clone().remove_column(c);
    let pinv = if others.ncols() == 0 {
        DMatrix::zeros(0, others.nrows())
    } else {
        others.clone().pseudo_inverse(1e-12).unwrap_or_else(|_| DMatrix::zeros(others.ncols(), others.nrows()))
    };
    let follow = |r: &[f64]| -> (f64, nalgebra::DVector<f64>) {
        let r = nalgebra::DVector::from_column_slice(r);
        let step = &pinv * &r;
        let rest = &r - &others * &step;
        (rest.norm_squared(), -step)
    };
    let mut at: Vec<f64> = vec![u[c]];
    for k in PROFILE_STEPS {
        for sign in [-1.0, 1.0] {
            at.push((u[c] + sign * k * sigma_u).clamp(-PROFILE_U_MAX, PROFILE_U_MAX));
        }
    }
    at.sort_by(f64::total_cmp);
    at.dedup();
    let points: Vec<Vec<f64>> = at
        .iter()
        .map(|&x| {
            let mut p = u.to_vec();
            p[c] = x;
            p
        })
        .collect();
    let followed: Vec<(f64, nalgebra::DVector<f64>)> = residuals_many(&points).iter().map(|r| follow(r)).collect();
    let chi2: Vec<f64> = followed.iter().map(|f| f.0).collect();
    let centre = at.iter().position(|&x| x == u[c]).expect("the optimum is a point");
    let base = chi2[centre];
    let lowest = (0..chi2.len()).min_by(|a, b| chi2[*a].total_cmp(&chi2[*b])).expect("points");
    let lower = (chi2[lowest] < base - PROFILE_RESTART_CHI2).then(|| {
        let mut p = points[lowest].clone();
        let step = &followed[lowest].1;
        for (k, j) in (0..p.len()).filter(|&j| j != c).enumerate() {
            p[j] = (p[j] + step[k]).clamp(-LEFT_OUT_U_MAX, LEFT_OUT_U_MAX);
        }
        (base - chi2[lowest], p)
    });
    let intervals = [1.0, 9.0].map(|rise| {
        // Outward from the optimum to the first point beyond the rise, interpolated linearly.
        let crossing = |idx: &mut dyn Iterator<Item = usize>, edge: f64| -> f64 {
            let mut prev = centre;
            for i in idx {
                if chi2[i] - base > rise {
                    let (a, b) = ((chi2[prev] - base).max(0.0), chi2[i] - base);
                    let w = if b > a { ((rise - a) / (b - a)).clamp(0.0, 1.0) } else { 1.0 };
                    return at[prev] + w * (at[i] - at[prev]);
                }
                prev = i;
            }
            edge
        };
        let lo = crossing(&mut (0..centre).rev(), f64::NEG_INFINITY);
        let hi = crossing(&mut (centre + 1..at.len()), f64::INFINITY);
        (lo, hi)
    });
    Profile { intervals, lower }
}

/// The unfitted model scored like a fit (k = 0, no priors).
pub(super) fn score(obj: &Objective, model: &Model) -> Fitted {
    let r = obj.residuals(model, &[]);
    Fitted::new(obj, model.clone(), Vec::new(), Vec::new(), &r, &[], 1)
}

/// A parameter at zero has no relative bound to scale: it is left out (and stays zero).
pub(super) fn calibration_frees(model: &Model) -> Vec<Free> {
    calibration_keys(model).into_iter().map(|k| Free::calibration(k, model.params.get(k))).collect()
}

pub(super) fn calibration_keys(model: &Model) -> Vec<&'static str> {
    calibration(model.kind).iter().copied().filter(|k| model.params.get(k) != 0.0).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_of_a_linear_problem_is_the_marginal_sigma() {
        // r = A u - y with correlated columns: the profile with the other number following is
        // exact here, and rises by 1 at the marginal sigma (not the conditional one).
        let a = DMatrix::from_row_slice(4, 2, &[1.0, 0.5, 1.0, 1.0, 1.0, 2.0, 0.5, 1.5]);
        let y = [0.3, -0.2, 0.4, 0.1];
        let res = |u: &[f64]| -> Vec<f64> { (0..4).map(|i| a[(i, 0)] * u[0] + a[(i, 1)] * u[1] - y[i]).collect() };
        let cov = (a.transpose() * &a).try_inverse().unwrap();
        let ls = (&cov * a.transpose()) * nalgebra::DVector::from_column_slice(&y);
        let u = [ls[0], ls[1]];
        let sd = cov[(0, 0)].sqrt();
        let [one, three] = profile(&u, &a, 0, sd, &|us: &[Vec<f64>]| us.iter().map(|p| res(p)).collect()).intervals;
        for (got, want) in
            [(one.0, u[0] - sd), (one.1, u[0] + sd), (three.0, u[0] - 3.0 * sd), (three.1, u[0] + 3.0 * sd)]
        {
            assert!((got - want).abs() < 1e-6 * sd, "{got} against {want} (sigma {sd})");
        }
        // The conditional sigma (the other held) is smaller: the profile is not that.
        assert!(1.0 / (a.column(0).norm_squared()).sqrt() < 0.9 * sd);
    }

    #[test]
    fn profile_of_a_saturating_feature_is_asymmetric() {
        // r = (tanh u - tanh 1.5) / 0.05: chi2 rises by 1 where tanh u = tanh 1.5 -+ 0.05,
        // u = 1.275 and 1.887, where the delta method says 1.5 -+ 0.277.
        let res = |u: &[f64]| vec![(u[0].tanh() - 1.5f64.tanh()) / 0.05];
        let jac = DMatrix::from_element(1, 1, (1.0 / 1.5f64.cosh().powi(2)) / 0.05);
        let sd = 1.0 / jac[(0, 0)];
        let [one, _] = profile(&[1.5], &jac, 0, sd, &|us: &[Vec<f64>]| us.iter().map(|p| res(p)).collect()).intervals;
        let (lo, hi) = ((1.5f64.tanh() - 0.05).atanh(), (1.5f64.tanh() + 0.05).atanh());
        assert!((one.0 - lo).abs() < 0.02 && (one.1 - hi).abs() < 0.03, "{one:?} against [{lo}, {hi}]");
        assert!(one.1 - 1.5 > 1.3 * sd, "the upper side is wider than the delta method's {sd}");
    }

    #[test]
    fn a_profile_point_below_the_optimum_is_reported_and_the_intervals_contain_the_optimum() {
        // chi2 = (u - 2)^2 / 0.01 about a point u = 0 that is not its minimum: the profile
        // finds the lower point, and its intervals (rise measured from u = 0) contain 0.
        let res = |u: &[f64]| vec![(u[0] - 2.0) / 0.1];
        let jac = DMatrix::from_element(1, 1, 10.0);
        let p = profile(&[0.0], &jac, 0, 0.5, &|us: &[Vec<f64>]| us.iter().map(|x| res(x)).collect());
        let (drop, at) = p.lower.expect("a lower point");
        assert!(drop > 100.0 && at[0] > 0.0, "{drop} at {at:?}");
        for (lo, hi) in p.intervals {
            assert!(lo <= 0.0 && 0.0 <= hi, "[{lo}, {hi}]");
        }
    }
}
