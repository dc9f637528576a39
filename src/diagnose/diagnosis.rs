//! The diagnosis: calibrate the baseline, fit every catalogue effect on top of it, choose by
//! model selection and name the cause, or two, or say that none explains the data.
//!
//! 1. Calibration: the baseline's own well-known-but-not-exact parameters ([`calibration`]:
//!    head mass and suspension, pitch stiffness; for lumped models all masses, springs and
//!    dampers), fitted to the [`Objective`] under log-normal priors about the preset's values
//!    ([`CALIBRATION_PRIOR`], their terms part of chi2 and of n), within hard bounds a factor
//!    [`CALIBRATION_RANGE`] either way. A mis-set stiffness is then not mistaken for missing
//!    physics, and a calibration value that moves far to mimic an effect pays for it (and is
//!    reported as a finding beyond [`PRIOR_FINDING_SIGMAS`]).
//! 2. Candidates: each catalogue effect's parameter is freed (its switch turned on) within the
//!    catalogue's fit bounds, together with the calibration parameters; where a campaign states
//!    the parameter as a condition, the effect is tried a second time as "actual = factor x
//!    stated" (stated + offset for `a_mm`), applied to the model and every row. From two starts
//!    (the preset's and the calibrated values) a coarse scan of the effect's number picks the
//!    start, then Levenberg-Marquardt ([`crate::fit`]; time-history features differentiated by
//!    central secants over one batch); the lower chi2 is kept. An effect's number comes with a
//!    delta-method sigma and, in the chosen model, with its chi2 profile's 68 % and 3-sigma
//!    intervals ([`FittedParam::interval_68`]: time-history features saturate, so the two can
//!    differ widely). An effect whose parameter the model kind lacks is not applicable, except the
//!    elastic frame of a vertical lumped model: that extension is the articulated-frame kind,
//!    with the frame geometry, arm masses and shaft support of a template preset (the bundled
//!    `frame-flutter` unless stated) and the lumped model's contact, friction and operation.
//! 3. Forward selection: where the best single effect gains enough but still leaves an
//!    experiment beyond its noise, the [`PAIR_CANDIDATES`] next-best other effects are each
//!    fitted on top of it and the rest screened; where it agrees with every experiment, every
//!    other effect is screened. Screening is a scan on top of the first, and a screened effect
//!    is fitted only where the scan gains [`MIN_GAIN_AICC`].
//!    A pair is chosen only if it gains another [`MIN_GAIN_AICC`]; on top of a first effect
//!    that already agrees with every experiment, a second gaining less than
//!    [`STRONG_GAIN_AICC`] is weak evidence.
//! 4. Selection: AICc, `chi2 + 2k + 2k(k+1)/(n-k-1)` (the noise is known, so chi2 is -2 ln L up
//!    to a constant), against the calibrated baseline; Akaike weights of the best models are
//!    reported. A fit is consistent with the noise when every experiment's chi2 and the whole
//!    chi2 lie within their 99.9 % points ([`chi2_999`]): a few hundred FRF points that fit well
//!    do not hide a campaign or a run that does not.
//!    - `cause`: the best model gains at least [`MIN_GAIN_AICC`], is consistent with the
//!      noise, and no other comes within [`DISTINCT_AICC`] of it (one effect, or two);
//!    - `weak`: as `cause`, but the calibrated baseline already agrees with every experiment to
//!      its noise and the gain is below [`STRONG_GAIN_AICC`]: the data favour the effect
//!      (named, with its strength) without requiring it;
//!    - `ambiguous`: as `cause`, but another candidate comes that close: all are named;
//!    - `partial`: the best gains enough but leaves a residual beyond the noise;
//!    - `none`: no candidate gains enough; the calibrated baseline either agrees with the data
//!      to the noise or leaves a residual that nothing in the catalogue explains.

use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::Serialize;

use super::effects::{self, Effect, CATALOGUE};
use super::objective::{adjusted, Objective, Stated, StatedForm};
use super::DiagnoseError;
use crate::fit::{forward_jacobian, least_squares_with};
use crate::model::ParamError;
use crate::model::{params::COMMON_PARAMS, preset, Model, ModelKind};

/// Smallest AICc gain over the calibrated baseline that counts as evidence ("very strong" on
/// Burnham and Anderson's scale); a second effect must gain as much over the best single one.
pub const MIN_GAIN_AICC: f64 = 10.0;
/// Gain a cause needs where the calibrated baseline already agrees with every experiment to its
/// noise. The data then do not reject the baseline, and the whole case for an effect is the
/// AICc comparison, which an effect outside the catalogue inflates wherever a catalogue effect
/// can mimic it (rig layout, seed 1001: a contact stiffness at 0.3 of the preset's made contact
/// damping gain 14.9 on a baseline at chi2 353 for 363 residuals; a real Stribeck effect at
/// full strength gained 17.2 on one at 358 for 364, indistinguishable by any global number).
/// Below it, such an effect is reported as weak evidence, not as a cause.
pub const STRONG_GAIN_AICC: f64 = 20.0;
/// Candidates closer than this in AICc are not told apart (Akaike weight ratio below e^2).
pub const DISTINCT_AICC: f64 = 4.0;
/// 1-sigma of a calibration parameter's prior, relative (log-normal about the preset's value):
/// what a preset's head mass or suspension stiffness is usually known to.
pub const CALIBRATION_PRIOR: f64 = 0.10;
/// Hard bounds of calibration parameters, a factor either way of the preset's value: only to
/// keep a fit inside physical values; the prior does the constraining.
pub const CALIBRATION_RANGE: f64 = 2.5;
/// A calibration value further than this many prior sigmas from the preset's is reported as a
/// finding (the data push it: a mis-stated preset, or a missing effect it stands in for).
pub const PRIOR_FINDING_SIGMAS: f64 = 2.5;
/// Points of the coarse scan that starts each candidate's fit.
const SCAN_POINTS: usize = 9;
/// Points of the scan that screens a second effect on top of an adequate first one: every
/// other effect is screened, so fewer (a subtle effect's chi2 is broad in its number).
const SCREEN_POINTS: usize = 5;
/// Step of the central secants that differentiate time-history features, in the fit's
/// logistic coordinate (about 6 % of a parameter's range at its centre).
pub const SECANT_STEP: f64 = 0.25;
/// Second effects fitted on top of a best single one that leaves a misfit: the best-ranked
/// others (the rest are screened first).
pub const PAIR_CANDIDATES: usize = 4;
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
enum Target {
    Param(&'static str),
    Stated(&'static str, StatedForm),
}

/// A fitted parameter's bounds, scale and prior; the fit runs on `u`, mapped into the bounds
/// by a logistic function, so bounds hold without a constrained solver.
#[derive(Debug, Clone, Copy)]
struct Free {
    target: Target,
    lo: f64,
    hi: f64,
    log: bool,
    /// Calibration prior: the preset's value (log-normal, sigma [`CALIBRATION_PRIOR`]).
    prior: Option<f64>,
}

impl Free {
    fn calibration(key: &'static str, v: f64) -> Free {
        let (a, b) = (v / CALIBRATION_RANGE, v * CALIBRATION_RANGE);
        let (lo, hi) = (a.min(b), a.max(b));
        Free { target: Target::Param(key), lo, hi, log: lo > 0.0, prior: Some(v) }
    }

    fn key(&self) -> &'static str {
        match self.target {
            Target::Param(k) | Target::Stated(k, _) => k,
        }
    }

    fn t(&self, v: f64) -> f64 {
        let t =
            if self.log { (v / self.lo).ln() / (self.hi / self.lo).ln() } else { (v - self.lo) / (self.hi - self.lo) };
        t.clamp(1e-6, 1.0 - 1e-6)
    }

    fn value_at_t(&self, t: f64) -> f64 {
        effects::scale(self.lo, self.hi, self.log, t)
    }

    fn u_of(&self, v: f64) -> f64 {
        let t = self.t(v);
        (t / (1.0 - t)).ln()
    }

    fn value(&self, u: f64) -> f64 {
        self.value_at_t(1.0 / (1.0 + (-u).exp()))
    }

    /// d value / d u.
    fn slope(&self, u: f64) -> f64 {
        let t = 1.0 / (1.0 + (-u).exp());
        let dt = t * (1.0 - t);
        if self.log {
            self.value(u) * (self.hi / self.lo).ln() * dt
        } else {
            (self.hi - self.lo) * dt
        }
    }

    /// The prior's residual at `v` (signed sigmas from the preset's value).
    fn prior_residual(&self, v: f64) -> Option<f64> {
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
}

impl Fitted {
    /// A fit of `params.len()` parameters with data residuals `r` and prior residuals `prior`.
    fn new(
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

fn set_all(base: &Model, frees: &[Free], values: &[f64]) -> Result<(Model, Vec<Stated>), ParamError> {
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

/// Fit `frees` of `base` from `start` (parameter units). The residuals are the objective's
/// and the calibration priors'; the Jacobian of the linear experiments and priors is taken by
/// forward differences, that of the time-history features by central secants of
/// [`SECANT_STEP`] over one batch of every shifted model.
fn fit(obj: &Objective, base: &Model, frees: &[Free], start: &[f64]) -> Fitted {
    fit_with(obj, base, frees, start, false)
}

/// As [`fit`], with the chi2 profiles of the effect numbers ([`profile`]): each is another
/// batch of time histories, so only the chosen model gets them.
fn fit_with(obj: &Objective, base: &Model, frees: &[Free], start: &[f64], profiles: bool) -> Fitted {
    let (nl, nh) = (obj.counts.linear(), obj.counts.history);
    let np = frees.iter().filter(|f| f.prior.is_some()).count();
    // Starts a little inside the bounds: at a bound the map has no gradient to leave it by.
    let u0: Vec<f64> = frees.iter().zip(start).map(|(f, v)| f.u_of(*v).clamp(-4.0, 4.0)).collect();
    let values = |u: &[f64]| -> Vec<f64> { frees.iter().zip(u).map(|(f, u)| f.value(*u)).collect() };
    let priors =
        |u: &[f64]| -> Vec<f64> { frees.iter().zip(values(u)).filter_map(|(f, v)| f.prior_residual(v)).collect() };
    // Linear residuals then priors: what forward differences can take.
    let lin_prior = |u: &[f64]| -> Vec<f64> {
        let mut r = match set_all(base, frees, &values(u)) {
            Ok((m, st)) => obj.linear_residuals(&m, &st).unwrap_or_else(|_| vec![FAILED; nl]),
            Err(_) => vec![FAILED; nl],
        };
        r.extend(priors(u));
        r
    };
    let hist_many = |us: &[Vec<f64>]| -> Vec<Vec<f64>> {
        let set: Vec<Option<(Model, Vec<Stated>)>> = us.iter().map(|u| set_all(base, frees, &values(u)).ok()).collect();
        let ok: Vec<(&Model, &[Stated])> = set.iter().flatten().map(|(m, s)| (m, s.as_slice())).collect();
        let mut h = obj.history_residuals_many(&ok).into_iter();
        set.iter().map(|s| if s.is_some() { h.next().expect("one per model") } else { vec![FAILED; nh] }).collect()
    };
    let full = |u: &[f64]| -> Vec<f64> {
        let lp = lin_prior(u);
        let mut r = lp[..nl].to_vec();
        if nh > 0 {
            r.extend(hist_many(&[u.to_vec()]).pop().expect("one"));
        }
        r.extend_from_slice(&lp[nl..]);
        r
    };
    let jacobian = |u: &[f64], r: &[f64]| -> DMatrix<f64> {
        let r_lp: Vec<f64> = r[..nl].iter().chain(&r[nl + nh..]).copied().collect();
        let jl = forward_jacobian(lin_prior, u, &r_lp);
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
            let h = hist_many(&shifted);
            for c in 0..u.len() {
                for i in 0..nh {
                    j[(nl + i, c)] = (h[2 * c][i] - h[2 * c + 1][i]) / (2.0 * SECANT_STEP);
                }
            }
        }
        j
    };
    let fit = least_squares_with(full, jacobian, &u0);
    let vals = values(&fit.params);
    let (model, stated) = set_all(base, frees, &vals).unwrap_or_else(|_| (base.clone(), Vec::new()));
    let std_u = fit.std_errors();
    // Residuals at many points, in `full`'s order; the time histories in one batch.
    let full_many = |us: &[Vec<f64>]| -> Vec<Vec<f64>> {
        let hs = if nh > 0 { hist_many(us) } else { vec![Vec::new(); us.len()] };
        us.iter()
            .zip(hs)
            .map(|(u, h)| {
                let lp = lin_prior(u);
                let mut r = lp[..nl].to_vec();
                r.extend(h);
                r.extend_from_slice(&lp[nl..]);
                r
            })
            .collect()
    };
    // The data determine a number when their rows of the Jacobian carry at least 1 % of the
    // information its prior row does (any information at all, without a prior).
    let mut prior_row = nl + nh;
    let data_determined: Vec<bool> = frees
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
    let profiles: Vec<Option<[(f64, f64); 2]>> = frees
        .iter()
        .enumerate()
        .map(|(c, f)| {
            let ok = profiles && f.prior.is_none() && data_determined[c] && std_u[c].is_finite() && std_u[c] > 0.0;
            ok.then(|| profile(&fit.params, &fit.jacobian, c, std_u[c], &full_many))
        })
        .collect();
    let params = frees
        .iter()
        .enumerate()
        .zip(&fit.params)
        .zip(&std_u)
        .zip(&data_determined)
        .map(|((((c, f), u), su), by_data)| {
            let v = f.value(*u);
            let t = f.t(v);
            let at_bound = !(0.01..=0.99).contains(&t);
            let interval = |level: usize| {
                let (lo, hi) = profiles[c].as_ref()?[level];
                Some((f.value(lo), f.value(hi)))
            };
            FittedParam {
                interval_68: interval(0),
                interval_3sigma: interval(1),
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
            }
        })
        .collect();
    let r = full(&fit.params);
    let (data, prior) = r.split_at(nl + nh);
    Fitted::new(obj, model, params, stated, data, prior, fit.evaluations)
}

/// Fitted numbers' coordinate (logistic, [`Free::value`]) is scanned no further than this:
/// t = 0.0025..0.9975 of the bound range.
const PROFILE_U_MAX: f64 = 6.0;
/// Profile points, in delta-method sigmas from the optimum, either side.
const PROFILE_STEPS: [f64; 9] = [0.5, 1.0, 1.5, 2.0, 3.0, 4.5, 7.0, 11.0, 17.0];

/// The chi2 profile along fitted number `c` about the optimum `u` (logistic coordinates):
/// where it rises by 1 and by 9, as `[(lo, hi); 2]` in `u`. The other numbers follow by one
/// Gauss-Newton step from the optimum's Jacobian (chi2 of the residual projected off their
/// columns), so the whole profile costs one batch of time histories, not a fit per point. A
/// side that does not rise that far within [`PROFILE_U_MAX`] reaches the bound.
fn profile(
    u: &[f64],
    jac: &DMatrix<f64>,
    c: usize,
    sigma_u: f64,
    residuals_many: &impl Fn(&[Vec<f64>]) -> Vec<Vec<f64>>,
) -> [(f64, f64); 2] {
    let others = jac.clone().remove_column(c);
    let pinv = if others.ncols() == 0 {
        DMatrix::zeros(0, others.nrows())
    } else {
        others.clone().pseudo_inverse(1e-12).unwrap_or_else(|_| DMatrix::zeros(others.ncols(), others.nrows()))
    };
    let projected_chi2 = |r: &[f64]| -> f64 {
        let r = nalgebra::DVector::from_column_slice(r);
        let rest = &r - &others * (&pinv * &r);
        rest.norm_squared()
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
    let chi2: Vec<f64> = residuals_many(&points).iter().map(|r| projected_chi2(r)).collect();
    let centre = at.iter().position(|&x| x == u[c]).expect("the optimum is a point");
    let min = chi2.iter().copied().fold(f64::INFINITY, f64::min);
    [1.0, 9.0].map(|rise| {
        // Outward from the optimum to the first point beyond the rise, interpolated linearly.
        let crossing = |idx: &mut dyn Iterator<Item = usize>, edge: f64| -> f64 {
            let mut prev = centre;
            for i in idx {
                if chi2[i] - min > rise {
                    let (a, b) = (chi2[prev] - min, chi2[i] - min);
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
    })
}

/// The unfitted model scored like a fit (k = 0, no priors).
fn score(obj: &Objective, model: &Model) -> Fitted {
    let r = obj.residuals(model, &[]);
    Fitted::new(obj, model.clone(), Vec::new(), Vec::new(), &r, &[], 1)
}

/// A parameter at zero has no relative bound to scale: it is left out (and stays zero).
fn calibration_frees(model: &Model) -> Vec<Free> {
    calibration_keys(model).into_iter().map(|k| Free::calibration(k, model.params.get(k))).collect()
}

fn calibration_keys(model: &Model) -> Vec<&'static str> {
    calibration(model.kind).iter().copied().filter(|k| model.params.get(k) != 0.0).collect()
}

/// The articulated-frame model a vertical lumped model becomes with an elastic frame: the
/// template's frame, the lumped model's contact, friction and operation.
pub fn promote(lumped: &Model, template: &Model) -> Result<Model, ParamError> {
    let mut m = template.clone();
    for spec in COMMON_PARAMS {
        m.params.set(spec.key, lumped.params.get(spec.key))?;
    }
    m.params.set_effect("beta_in_linear", lumped.params.effect("beta_in_linear"))?;
    m.params.set_effect("frame_elastic", true)?;
    m.name = format!("{}+articulated-frame", lumped.name);
    Ok(m)
}

/// How a candidate expresses its effect.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Form {
    /// The effect's parameter fitted as a value (the model's; campaign rows that state it keep
    /// their stated values).
    Value,
    /// The stated values are off by a common factor (or offset, for `a_mm`): applied to the
    /// model's value and to every campaign row.
    Stated(StatedForm),
}

#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    pub effect: &'static str,
    pub doc: &'static str,
    pub param: &'static str,
    pub form: Form,
    /// A second effect fitted together with this one (forward selection), if any.
    pub with: Option<(&'static str, Form)>,
    /// Why it was not tried, if it was not.
    pub not_applicable: Option<String>,
    /// Promoted to another model kind to carry the effect (elastic frame of a lumped model).
    pub promoted_to: Option<&'static str>,
    pub fitted: Option<Fitted>,
    /// AICc of the calibrated baseline minus this candidate's (positive: better).
    pub gain_aicc: f64,
    /// Mean |model - observed| KB boundary of the fitted candidate over the campaigns'
    /// condition sets: how far it leaves the predicted boundary from the observed onset.
    pub kb_boundary_error: Option<f64>,
    /// The model and numbers it was fitted on, to refit the chosen one with its profiles.
    #[serde(skip)]
    setup: Option<(Model, Vec<Free>)>,
}

impl Candidate {
    fn new(e: &'static Effect, form: Form) -> Candidate {
        Candidate {
            effect: e.name,
            doc: e.doc,
            param: e.param,
            form,
            with: None,
            not_applicable: None,
            promoted_to: None,
            fitted: None,
            gain_aicc: f64::NEG_INFINITY,
            kb_boundary_error: None,
            setup: None,
        }
    }

    /// `shaft_compliance`, `shaft_compliance (stated x factor)`, `a + b`.
    pub fn label(&self) -> String {
        let one = |e: &str, f: Form| match f {
            Form::Value => e.to_string(),
            Form::Stated(StatedForm::Factor) => format!("{e} (stated x factor)"),
            Form::Stated(StatedForm::Offset) => format!("{e} (stated + offset)"),
        };
        match self.with {
            None => one(self.effect, self.form),
            Some((e2, f2)) => format!("{} + {}", one(self.effect, self.form), one(e2, f2)),
        }
    }

    /// The effect names it stands for.
    pub fn effects(&self) -> Vec<&'static str> {
        std::iter::once(self.effect).chain(self.with.map(|w| w.0)).collect()
    }

    /// The fitted value of `param` (the effect's own, or its stated relation), with its sigma.
    pub fn value_of(&self, param: &str, form: Form) -> Option<&FittedParam> {
        let want = match form {
            Form::Value => None,
            Form::Stated(s) => Some(s),
        };
        self.fitted.as_ref()?.params.iter().find(|p| p.key == param && p.stated == want)
    }
}

/// The free number of an effect in a form.
fn effect_free(e: &Effect, form: Form) -> Free {
    match form {
        Form::Value => Free { target: Target::Param(e.param), lo: e.fit.0, hi: e.fit.1, log: e.log, prior: None },
        Form::Stated(StatedForm::Factor) => {
            Free { target: Target::Stated(e.param, StatedForm::Factor), lo: 0.3, hi: 3.0, log: true, prior: None }
        }
        Form::Stated(StatedForm::Offset) => {
            Free { target: Target::Stated(e.param, StatedForm::Offset), lo: -60.0, hi: 60.0, log: false, prior: None }
        }
    }
}

/// The model that carries effect `e` (its switch on; a lumped model promoted for an elastic
/// frame), and the starts of its calibration; or why it cannot.
fn carrier(
    base: &Model,
    calibrated: &Model,
    template: &Model,
    e: &Effect,
) -> Result<(Model, Vec<Model>, Option<&'static str>), String> {
    let (mut m, mut starts, mut promoted) = (base.clone(), vec![base.clone(), calibrated.clone()], None);
    if m.params.index(e.param).is_none() {
        if e.name == "elastic_frame" && m.kind != ModelKind::ArticulatedFrame {
            m = promote(calibrated, template).map_err(|e| e.to_string())?;
            starts = vec![m.clone()];
            promoted = Some(ModelKind::ArticulatedFrame.key());
        } else {
            return Err(format!("a {} model has no `{}`", m.kind.key(), e.param));
        }
    }
    if let Some(sw) = e.switch {
        m.params.set_effect(sw, true).map_err(|_| format!("a {} model has no switch `{sw}`", m.kind.key()))?;
        for s in &mut starts {
            s.params.set_effect(sw, true).map_err(|e| e.to_string())?;
        }
    }
    Ok((m, starts, promoted))
}

/// Fit one candidate: the effect's number with the calibration parameters (priors about the
/// preset's values). Two starts, the preset's calibration values and the calibrated ones,
/// each with its own scan of the effect's number (one batch); the lower chi2 is kept.
fn try_effect(
    obj: &Objective,
    baseline: &Model,
    calibrated: &Model,
    template: &Model,
    e: &'static Effect,
    form: Form,
) -> Candidate {
    let mut c = Candidate::new(e, form);
    let (base, cal_starts, promoted) = match carrier(baseline, calibrated, template, e) {
        Ok(x) => x,
        Err(why) => {
            c.not_applicable = Some(why);
            return c;
        }
    };
    c.promoted_to = promoted;
    // The effect present in the baseline is a mis-stated value: its current value joins the scan.
    let present = e.switch.is_none_or(|sw| baseline.params.index(e.param).is_some() && baseline.params.effect(sw));
    let free = effect_free(e, form);
    let mut scan: Vec<f64> = (0..SCAN_POINTS).map(|i| free.value_at_t((i as f64 + 0.5) / SCAN_POINTS as f64)).collect();
    match form {
        Form::Value if present => scan.push(base.params.get(e.param).clamp(free.lo, free.hi)),
        Form::Stated(StatedForm::Factor) => scan.push(1.0),
        Form::Stated(StatedForm::Offset) => scan.push(0.0),
        Form::Value => {}
    }
    let mut frees = calibration_frees(&base);
    let keys = calibration_keys(&base);
    frees.push(free);
    c.setup = Some((base.clone(), frees.clone()));
    c.fitted = cal_starts
        .iter()
        .filter_map(|from| {
            let cal: Vec<f64> = keys.iter().map(|k| from.params.get(k)).collect();
            let (start, _) = best_of_scan(obj, &base, &frees, &cal, &scan)?;
            Some(fit(obj, &base, &frees, &start))
        })
        .min_by(|a, b| a.chi2.total_cmp(&b.chi2));
    c
}

/// The start `fixed ++ [v]` with the scan value `v` of the last free number that gives the
/// lowest data chi2, and that chi2 (every scan point's time histories in one batch; infinite
/// where a scan point's model cannot be assembled).
fn best_of_scan(obj: &Objective, base: &Model, frees: &[Free], fixed: &[f64], scan: &[f64]) -> Option<(Vec<f64>, f64)> {
    let starts: Vec<Vec<f64>> = scan.iter().map(|v| fixed.iter().copied().chain([*v]).collect()).collect();
    let set: Vec<(Model, Vec<Stated>)> = starts.iter().filter_map(|s| set_all(base, frees, s).ok()).collect();
    if set.len() != starts.len() {
        return starts.into_iter().next().map(|s| (s, f64::INFINITY));
    }
    let models: Vec<(&Model, &[Stated])> = set.iter().map(|(m, s)| (m, s.as_slice())).collect();
    let chi2: Vec<f64> = obj.residuals_many(&models).iter().map(|r| r.iter().map(|x| x * x).sum()).collect();
    let best = (0..starts.len()).min_by(|a, b| chi2[*a].total_cmp(&chi2[*b]))?;
    starts.into_iter().nth(best).map(|s| (s, chi2[best]))
}

/// A second effect fitted on top of a fitted first one: its number scanned with the first
/// one's fitted values held, then everything fitted together. With `screen`, only where the
/// scan's best point already lowers the first fit's data chi2 by [`MIN_GAIN_AICC`] (the full
/// fit, with the calibration free too, can only do better): a cheap look at every effect.
fn try_pair(
    obj: &Objective,
    baseline: &Model,
    template: &Model,
    first: &Candidate,
    e2: &'static Effect,
    form2: Form,
    screen: bool,
) -> Option<Candidate> {
    let f1 = first.fitted.as_ref()?;
    let e1 = effects::find(first.effect)?;
    let mut c = Candidate::new(e1, first.form);
    c.with = Some((e2, form2)).map(|(e, f)| (e.name, f));
    c.promoted_to = first.promoted_to;
    let (base, _, promoted) = carrier(&f1.model, &f1.model, template, e2).ok()?;
    if promoted.is_some() || (first.promoted_to.is_none() && base.kind != baseline.kind) {
        return None;
    }
    let mut frees = calibration_frees(&base);
    // The priors stay where the first fit had them (the preset's values), not at its result.
    for f in &mut frees {
        f.prior = f1.params.iter().find(|p| p.key == f.key() && p.stated.is_none()).and_then(|p| p.prior).or(f.prior);
    }
    frees.push(effect_free(e1, first.form));
    let held: Vec<f64> = f1.params.iter().map(|p| p.value).collect();
    let free2 = effect_free(e2, form2);
    let points = if screen { SCREEN_POINTS } else { SCAN_POINTS };
    let scan: Vec<f64> = (0..points).map(|i| free2.value_at_t((i as f64 + 0.5) / points as f64)).collect();
    frees.push(free2);
    if held.len() + 1 != frees.len() {
        return None;
    }
    let (start, chi2) = best_of_scan(obj, &base, &frees, &held, &scan)?;
    if screen && f1.chi2 - f1.prior_chi2 - chi2 < MIN_GAIN_AICC {
        return None;
    }
    c.fitted = Some(fit(obj, &base, &frees, &start));
    c.setup = Some((base, frees));
    Some(c)
}

/// What the diagnosis concludes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// One cause, or two (forward selection), that explain the data to the noise.
    Cause,
    /// A best effect the data favour (named, fitted) but do not require: the calibrated
    /// baseline (for a second effect, the first alone) already agrees with them to the noise,
    /// and the gain over it is below [`STRONG_GAIN_AICC`].
    Weak,
    Ambiguous,
    Partial,
    /// The calibrated baseline agrees with the data to the noise.
    NothingMissing,
    /// A residual beyond the noise that no catalogue effect explains.
    Unexplained,
}

/// A model's Akaike weight among all fitted, and the support it has.
#[derive(Debug, Clone, Serialize)]
pub struct Weight {
    pub model: String,
    pub delta_aicc: f64,
    pub weight: f64,
    /// "strong" (delta <= 2), "weak" (<= 7), "none".
    pub support: &'static str,
}

#[derive(Debug, Clone, Serialize)]
pub struct Diagnosis {
    pub baseline: Fitted,
    /// Mean |model - observed| KB boundary over the campaigns' condition sets (None without a
    /// campaign, or where the model has no KB boundary).
    pub baseline_kb_error: Option<f64>,
    pub calibrated_kb_error: Option<f64>,
    pub calibrated: Fitted,
    pub candidates: Vec<Candidate>,
    /// Second effects tried on top of the best single one.
    pub pairs: Vec<Candidate>,
    pub verdict: Verdict,
    /// The effects named (one or two for a cause or partial, the rivals when ambiguous).
    pub named: Vec<&'static str>,
    /// The chosen model's label (e.g. `shaft_compliance (stated x factor)`), if any.
    pub chosen: Option<String>,
    /// Share of the calibrated baseline's excess chi2 (over nu) that the chosen model removes.
    pub explained_fraction: f64,
    pub summary: String,
    /// Akaike weights of the best models (calibrated baseline, single effects, pairs).
    pub weights: Vec<Weight>,
    /// Calibration values that sit far from the preset's (beyond [`PRIOR_FINDING_SIGMAS`]) or
    /// at their bounds in the final model: findings in their own right.
    pub findings: Vec<String>,
    /// Parameters of the final model's fit that no residual depends on: reported as not
    /// determined and left at the preset's values in the extended model.
    pub undetermined: Vec<&'static str>,
    /// Time histories not fitted, and why.
    pub runs_skipped: Vec<(String, String)>,
    /// Which standard experiment would separate the final model from its top rival, and pin
    /// down the numbers the data leave undetermined.
    pub next_tests: Vec<super::next_test::Recommendation>,
    #[serde(skip)]
    pub final_model: Model,
    /// The final fit (the chosen candidate's, else the calibrated baseline's).
    #[serde(skip)]
    pub final_fit: Fitted,
}

#[derive(Debug, Clone)]
pub struct Options {
    /// Preset of the frame an elastic-frame extension of a lumped model takes.
    pub frame_template: String,
    /// Try a second effect on top of the best single one.
    pub pairs: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options { frame_template: "frame-flutter".into(), pairs: true }
    }
}

/// Mean |model - observed| KB boundary over every campaign's condition sets.
fn kb_boundary_error(obj: &Objective, model: &Model) -> Option<f64> {
    let errors: Vec<f64> = obj
        .ds
        .campaigns
        .iter()
        .filter_map(|c| super::replay::replay_campaign(model, c).ok()?.mean_abs_kb_offset())
        .collect();
    (!errors.is_empty()).then(|| errors.iter().sum::<f64>() / errors.len() as f64)
}

/// The selection rule of the module docs applied to fitted candidates.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    pub verdict: Verdict,
    pub named: Vec<&'static str>,
    pub explained_fraction: f64,
    /// Index of the best fitted candidate, if any was fitted.
    pub best: Option<usize>,
}

/// Ranked fitted candidates, best first.
fn ranked(candidates: &[Candidate]) -> Vec<usize> {
    let mut r: Vec<usize> = (0..candidates.len()).filter(|&i| candidates[i].fitted.is_some()).collect();
    r.sort_by(|&a, &b| candidates[b].gain_aicc.total_cmp(&candidates[a].gain_aicc));
    r
}

pub fn decide(calibrated: &Fitted, candidates: &[Candidate]) -> Decision {
    let ranked = ranked(candidates);
    let nu = (calibrated.n as f64 - calibrated.k as f64).max(1.0);
    let best = ranked.first().copied();
    match best.map(|i| &candidates[i]) {
        Some(c) if c.gain_aicc >= MIN_GAIN_AICC => {
            let f = c.fitted.as_ref().expect("ranked candidates are fitted");
            let mut close: Vec<&'static str> = Vec::new();
            for o in ranked.iter().map(|&i| &candidates[i]).filter(|o| o.gain_aicc >= c.gain_aicc - DISTINCT_AICC) {
                for e in o.effects() {
                    if !close.contains(&e) {
                        close.push(e);
                    }
                }
            }
            let explained_fraction = ((calibrated.chi2 - f.chi2) / (calibrated.chi2 - nu).max(1e-9)).clamp(0.0, 1.0);
            let own = c.effects();
            let verdict = if !f.consistent_with_noise {
                Verdict::Partial
            } else if close.len() > own.len() {
                Verdict::Ambiguous
            } else if calibrated.consistent_with_noise && c.gain_aicc < STRONG_GAIN_AICC {
                Verdict::Weak
            } else {
                Verdict::Cause
            };
            let named = if verdict == Verdict::Ambiguous { close } else { own };
            Decision { verdict, named, explained_fraction, best }
        }
        _ => Decision {
            verdict: if calibrated.consistent_with_noise { Verdict::NothingMissing } else { Verdict::Unexplained },
            named: Vec::new(),
            explained_fraction: 0.0,
            best,
        },
    }
}

/// Akaike weights over the calibrated baseline and every fitted candidate, best first.
fn akaike_weights(calibrated: &Fitted, all: &[&Candidate]) -> Vec<Weight> {
    let mut models: Vec<(String, f64)> = vec![("calibrated baseline".into(), calibrated.aicc)];
    models.extend(all.iter().filter_map(|c| Some((c.label(), c.fitted.as_ref()?.aicc))));
    let best = models.iter().map(|m| m.1).fold(f64::INFINITY, f64::min);
    let total: f64 = models.iter().map(|m| (-(m.1 - best) / 2.0).exp()).sum();
    let mut w: Vec<Weight> = models
        .into_iter()
        .map(|(model, aicc)| {
            let delta = aicc - best;
            Weight {
                model,
                delta_aicc: delta,
                weight: (-delta / 2.0).exp() / total,
                support: if delta <= 2.0 {
                    "strong"
                } else if delta <= 7.0 {
                    "weak"
                } else {
                    "none"
                },
            }
        })
        .collect();
    w.sort_by(|a, b| a.delta_aicc.total_cmp(&b.delta_aicc));
    w.truncate(6);
    w
}

/// The forms each catalogue effect is tried in: its value, and where a campaign states its
/// parameter as a condition, the stated-versus-actual relation.
fn forms(obj: &Objective, e: &Effect) -> Vec<Form> {
    let stated =
        obj.ds.campaigns.iter().any(|c| c.points.iter().any(|p| p.conditions.iter().any(|(k, _)| k == e.param)));
    let mut f = vec![Form::Value];
    if stated {
        f.push(Form::Stated(StatedForm::of(e.param)));
    }
    f
}

pub fn diagnose(obj: &Objective, baseline: &Model, opts: &Options) -> Result<Diagnosis, DiagnoseError> {
    if obj.counts.total() == 0 {
        let why = if obj.runs_skipped.is_empty() {
            String::new()
        } else {
            format!(
                " (time histories not fitted: {})",
                obj.runs_skipped.iter().map(|(f, w)| format!("{f}: {w}")).collect::<Vec<_>>().join("; ")
            )
        };
        return Err(DiagnoseError::Incomparable(format!(
            "the dataset has no FRF, stability campaign or time history to fit: nothing to diagnose{why}"
        )));
    }
    baseline.system()?;
    // A campaign condition the baseline lacks, or a model it cannot analyse, is an input error
    // here, not a silently huge misfit inside the fit.
    obj.try_residuals(baseline, &[]).map_err(|e| {
        DiagnoseError::Incomparable(format!("`{}` cannot be compared with the data: {e}", baseline.name))
    })?;
    let template =
        preset::load(&opts.frame_template).map_err(|e| DiagnoseError::Effect(format!("frame template: {e}")))?;
    if template.kind != ModelKind::ArticulatedFrame {
        return Err(DiagnoseError::Effect(format!(
            "frame template `{}` is a {} model: expected an articulated-frame preset",
            opts.frame_template,
            template.kind.key()
        )));
    }
    let before = score(obj, baseline);
    let frees = calibration_frees(baseline);
    let start: Vec<f64> = frees.iter().map(|f| baseline.params.get(f.key())).collect();
    let calibrated = fit(obj, baseline, &frees, &start);
    let tried: Vec<(&'static Effect, Form)> =
        CATALOGUE.iter().flat_map(|e| forms(obj, e).into_iter().map(move |f| (e, f))).collect();
    let mut candidates: Vec<Candidate> =
        tried.par_iter().map(|(e, f)| try_effect(obj, baseline, &calibrated.model, &template, e, *f)).collect();
    for c in &mut candidates {
        if let Some(f) = &c.fitted {
            c.gain_aicc = calibrated.aicc - f.aicc;
        }
    }
    // Forward selection: a second effect on top of the best single one.
    let order = ranked(&candidates);
    let mut pairs: Vec<Candidate> = Vec::new();
    // Where the best single effect still leaves an experiment beyond its noise, the
    // PAIR_CANDIDATES next-best others are fitted on top of it and the rest screened. Where it
    // explains every measurement, a second effect can still hide under the first one's large
    // gain (a weak Stribeck effect beside a strong joint damping gains nothing alone): every
    // other effect is screened. Screening is a scan on top of the first; only those the scan
    // shows gaining are fitted. Alone, an effect seen only in a time history ranks low beside
    // one the first effect already explains (rig, seed 1002: contact damping ranked 7th, gain
    // 21, under a mis-stated k_s that gains 2314 and leaves a run 65 chi2 beyond its noise).
    let consistent = |c: &Candidate| c.fitted.as_ref().is_some_and(|f| f.consistent_with_noise);
    if let Some(&b) = order.first().filter(|&&b| opts.pairs && candidates[b].gain_aicc >= MIN_GAIN_AICC) {
        let first = &candidates[b];
        let screen = consistent(first);
        let others: Vec<(&'static Effect, Form, bool)> = order[1..]
            .iter()
            .map(|&i| &candidates[i])
            .filter(|c| c.effect != first.effect)
            .filter_map(|c| Some((effects::find(c.effect)?, c.form)))
            .enumerate()
            .map(|(rank, (e, f))| (e, f, screen || rank >= PAIR_CANDIDATES))
            .collect();
        pairs = others
            .par_iter()
            .filter_map(|(e, f, screened)| try_pair(obj, baseline, &template, first, e, *f, *screened))
            .collect();
        for p in &mut pairs {
            if let Some(f) = &p.fitted {
                p.gain_aicc = calibrated.aicc - f.aicc;
            }
        }
    }
    for c in candidates.iter_mut().chain(pairs.iter_mut()) {
        c.kb_boundary_error =
            c.fitted.as_ref().and_then(|f| kb_boundary_error(obj, &adjusted(&f.model, &f.stated).ok()?));
    }
    let single = decide(&calibrated, &candidates);
    // A pair is chosen only where it gains MIN_GAIN_AICC over the best single candidate.
    let best_single_gain = single.best.map_or(f64::NEG_INFINITY, |i| candidates[i].gain_aicc);
    let pair_order = ranked(&pairs);
    let chosen_pair = pair_order.first().copied().filter(|&p| pairs[p].gain_aicc >= best_single_gain + MIN_GAIN_AICC);
    let (decision, chosen): (Decision, Option<&Candidate>) = match chosen_pair {
        Some(p) => {
            // Among pairs, rivals are the pairs within DISTINCT_AICC of the best.
            let mut d = decide(&calibrated, &pairs);
            let c = &pairs[p];
            // A second effect on top of a first that already agrees with every experiment is
            // held to the same rule as one effect on an adequate baseline.
            let first_adequate = single.best.is_some_and(|b| consistent(&candidates[b]));
            if d.verdict == Verdict::Cause && first_adequate && c.gain_aicc - best_single_gain < STRONG_GAIN_AICC {
                d.verdict = Verdict::Weak;
            }
            (d, Some(c))
        }
        None => {
            let c = single.best.filter(|_| {
                matches!(single.verdict, Verdict::Cause | Verdict::Weak | Verdict::Ambiguous | Verdict::Partial)
            });
            (single.clone(), c.map(|i| &candidates[i]))
        }
    };
    let (verdict, named, explained) = (decision.verdict, decision.named.clone(), decision.explained_fraction);
    let chosen_gain = chosen.map_or(f64::NAN, |c| c.gain_aicc);
    let chosen_label = chosen.map(|c| c.label());
    let mut final_fit = chosen.and_then(|c| c.fitted.clone()).unwrap_or_else(|| calibrated.clone());
    // The chosen model's effect numbers get their chi2 profiles, from a refit that starts at
    // its optimum (the fit itself is kept).
    if let Some((base, frees)) = chosen.and_then(|c| c.setup.as_ref()) {
        let at: Vec<f64> = final_fit.params.iter().map(|p| p.value).collect();
        let refit = fit_with(obj, base, frees, &at, true);
        for (p, q) in final_fit.params.iter_mut().zip(&refit.params) {
            (p.interval_68, p.interval_3sigma) = (q.interval_68, q.interval_3sigma);
        }
    }
    // A value no residual depends on is whatever the optimiser left: the preset's stays.
    let undetermined: Vec<&'static str> = final_fit.params.iter().filter(|p| !p.determined).map(|p| p.key).collect();
    let mut final_model = adjusted(&final_fit.model, &final_fit.stated)?;
    for key in &undetermined {
        if baseline.params.index(key).is_some() {
            final_model = final_model.with(key, baseline.params.get(key))?;
        }
    }
    let mut findings = Vec::new();
    for p in &final_fit.params {
        let Some(centre) = p.prior else { continue };
        if let Some(z) = p.prior_sigmas.filter(|z| z.abs() > PRIOR_FINDING_SIGMAS || p.at_bound) {
            findings.push(format!(
                "calibration: {} = {} sits {z:+.1} prior sigmas ({:+.0} %) from the preset's {}{}: the data push it (a \
                 mis-stated preset value, or an effect it stands in for)",
                p.key,
                crate::io::sig4(p.value),
                100.0 * (p.value / centre - 1.0),
                crate::io::sig4(centre),
                if p.at_bound { ", at its bound" } else { "" }
            ));
        }
    }
    let stated_text = |c: &Candidate| -> String {
        let f = c.fitted.as_ref().expect("chosen candidates are fitted");
        f.params
            .iter()
            .filter_map(|p| {
                let sd = if p.std.is_finite() { format!(" +- {}", crate::io::sig4(p.std)) } else { String::new() };
                match p.stated? {
                    StatedForm::Factor => Some(format!(
                        "; the installed {} is {}{sd} of the stated values",
                        p.key,
                        crate::io::sig4(p.value)
                    )),
                    StatedForm::Offset => {
                        Some(format!("; the actual {} is the stated value {:+}{sd}", p.key, crate::io::sig4(p.value)))
                    }
                }
            })
            .collect()
    };
    let misfit_text = |f: &Fitted| -> String {
        let m = f.misfits();
        if m.is_empty() {
            String::new()
        } else {
            format!(
                "; still beyond the noise: {}",
                m.iter().map(|e| format!("{} ({:.1} sigma rms)", e.label, e.rms)).collect::<Vec<_>>().join(", ")
            )
        }
    };
    let summary = match verdict {
        Verdict::Cause => format!(
            "{}: {} (AICc gain {:.1} over the calibrated baseline; the extended model agrees with every experiment to \
             its noise){}",
            if named.len() > 1 { "causes" } else { "cause" },
            named.join(" and "),
            chosen_gain,
            chosen.map(stated_text).unwrap_or_default()
        ),
        Verdict::Weak if named.len() > 1 => format!(
            "{}: {} (AICc gain {best_single_gain:.1} over the calibrated baseline), which alone agrees with every \
             experiment to its noise; weak evidence for {} on top of it (another {:.1}): the data favour it without \
             requiring it (a confident second cause needs {STRONG_GAIN_AICC} more here){}",
            if single.verdict == Verdict::Weak { "weak evidence" } else { "cause" },
            named[0],
            named[1..].join(" and "),
            chosen_gain - best_single_gain,
            chosen.map(stated_text).unwrap_or_default()
        ),
        Verdict::Weak => format!(
            "weak evidence: {} (AICc gain {:.1} over the calibrated baseline) improves the fit, but the calibrated \
             baseline already agrees with every experiment to its noise: the data favour it without requiring it (a \
             confident cause needs an AICc gain of {STRONG_GAIN_AICC} here); an effect outside the catalogue that it \
             mimics would look the same{}",
            named.join(" and "),
            chosen_gain,
            chosen.map(stated_text).unwrap_or_default()
        ),
        Verdict::Ambiguous => format!(
            "ambiguous: {} explain the data about equally well (AICc within {DISTINCT_AICC}); the data cannot tell them apart",
            named.join(" and ")
        ),
        Verdict::Partial => format!(
            "partial: {} explains {:.0} % of the residual beyond the noise (AICc gain {:.1}); something else is missing \
             too{}{}",
            named.join(" and "),
            100.0 * explained,
            chosen_gain,
            chosen.map(stated_text).unwrap_or_default(),
            misfit_text(&final_fit)
        ),
        Verdict::NothingMissing => {
            "nothing missing: the calibrated baseline agrees with every experiment to its noise; no extension gains \
             enough"
                .into()
        }
        Verdict::Unexplained => format!(
            "unexplained: the calibrated baseline leaves chi2 {:.0} for {} residuals, and no catalogue effect gains \
             {MIN_GAIN_AICC} in AICc{}",
            calibrated.chi2,
            calibrated.n,
            misfit_text(&calibrated)
        ),
    };
    let all: Vec<&Candidate> = candidates.iter().chain(&pairs).collect();
    let weights = akaike_weights(&calibrated, &all);
    // Weak evidence is confirmed or dropped by the test that best separates the final model
    // from the one without the weakly supported effect(s).
    let mut weak_refs: Vec<(String, &Fitted)> = Vec::new();
    if verdict == Verdict::Weak {
        let first = chosen_pair.and(single.best).map(|b| &candidates[b]);
        if let Some((c, f)) = first.and_then(|c| Some((c, c.fitted.as_ref()?))) {
            weak_refs
                .push((format!("{} alone (without the weakly supported {})", c.label(), named[1..].join(" and ")), f));
        }
        if first.is_none() || single.verdict == Verdict::Weak {
            weak_refs.push((format!("the calibrated baseline (without {})", named.join(" and ")), &calibrated));
        }
    }
    let next_tests = next_tests(obj, chosen, &all, &final_fit, &weak_refs);
    let baseline_kb_error = kb_boundary_error(obj, baseline);
    let calibrated_kb_error = kb_boundary_error(obj, &calibrated.model);
    Ok(Diagnosis {
        baseline: before,
        baseline_kb_error,
        calibrated_kb_error,
        calibrated,
        candidates,
        pairs,
        verdict,
        named,
        chosen: chosen_label,
        explained_fraction: explained,
        summary,
        weights,
        findings,
        undetermined,
        runs_skipped: obj.runs_skipped.clone(),
        next_tests,
        final_model,
        final_fit,
    })
}

/// The next tests: for weak evidence, the final model against the model without the weakly
/// supported effect(s) (`weak_refs`: label, fit); the final model (or the calibrated baseline)
/// against its best rival with other effects, against the effects the data cannot exclude at
/// a typical strength, and against itself with each undetermined effect number moved.
fn next_tests(
    obj: &Objective,
    chosen: Option<&Candidate>,
    all: &[&Candidate],
    final_fit: &Fitted,
    weak_refs: &[(String, &Fitted)],
) -> Vec<super::next_test::Recommendation> {
    use super::next_test::recommend;
    let final_label = chosen.map_or("the calibrated baseline".to_string(), |c| c.label());
    let mut out = Vec::new();
    for (label, f) in weak_refs {
        let a = (final_label.as_str(), &final_fit.model, final_fit.stated.as_slice());
        if let Some(rec) = recommend(obj, a, (label, &f.model, &f.stated)) {
            out.push(rec);
        }
    }
    let own: Vec<&str> = chosen.map(|c| c.effects()).unwrap_or_default();
    let mut rivals: Vec<&&Candidate> = all
        .iter()
        .filter(|c| c.fitted.is_some() && c.effects().iter().any(|e| !own.contains(e)) && c.gain_aicc.is_finite())
        .collect();
    rivals.sort_by(|a, b| b.gain_aicc.total_cmp(&a.gain_aicc));
    // A rival already far behind (2 MIN_GAIN_AICC in AICc) needs no test to be told apart.
    let final_aicc = final_fit.aicc;
    if let Some(r) =
        rivals.first().filter(|r| r.fitted.as_ref().is_some_and(|f| f.aicc - final_aicc < 2.0 * MIN_GAIN_AICC))
    {
        let rf = r.fitted.as_ref().expect("filtered");
        let a = (final_label.as_str(), &final_fit.model, final_fit.stated.as_slice());
        if let Some(rec) = recommend(obj, a, (&r.label(), &rf.model, &rf.stated)) {
            out.push(rec);
        }
    }
    // Effects the data cannot exclude: not chosen, no clear gain, and a number whose 2-sigma
    // interval spans a fifth of the catalogue's strength range or more (or is unknown). The
    // test that would show each at a typical strength (the middle of its range, on the side it
    // was fitted) is recommended for each, least constrained first.
    let mut open: Vec<(f64, &Candidate, &FittedParam, f64)> = Vec::new();
    for c in all.iter().filter(|c| c.with.is_none() && c.form == Form::Value && c.gain_aicc < MIN_GAIN_AICC) {
        if own.contains(&c.effect) {
            continue;
        }
        let (Some(e), Some(p)) = (effects::find(c.effect), c.value_of(c.param, c.form)) else { continue };
        let span = if e.log { (e.range.1 / e.range.0).ln() } else { e.range.1 - e.range.0 };
        let width = if !p.std.is_finite() {
            f64::INFINITY
        } else if e.log {
            4.0 * p.std / p.value.abs().max(1e-300)
        } else {
            4.0 * p.std
        };
        if width >= 0.2 * span {
            let mid = effects::scale(e.range.0, e.range.1, e.log, 0.5);
            let typical = if e.fit.0 < 0.0 && p.value < 0.0 { -mid } else { mid };
            open.push((width / span, c, p, typical));
        }
    }
    open.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (_, c, p, typical) in open {
        let Some(f) = c.fitted.as_ref() else { continue };
        let Ok(m) = f.model.with(c.param, typical) else { continue };
        let label = format!(
            "{} at {} = {} (not excluded by these data: fitted {} +- {})",
            c.effect,
            c.param,
            crate::io::sig4(typical),
            crate::io::sig4(p.value),
            if p.std.is_finite() { crate::io::sig4(p.std) } else { "?".into() }
        );
        let a = (final_label.as_str(), &final_fit.model, final_fit.stated.as_slice());
        if let Some(rec) = recommend(obj, a, (&label, &m, &f.stated)) {
            out.push(rec);
        }
    }
    for p in final_fit.params.iter().filter(|p| !p.determined && p.prior.is_none()) {
        let moved = if p.bounds.0 > 0.0 { p.value * 2.0 } else { p.value + 0.25 * (p.bounds.1 - p.bounds.0) };
        let moved = moved.clamp(p.bounds.0, p.bounds.1);
        let (mut m, mut stated) = (final_fit.model.clone(), final_fit.stated.clone());
        match p.stated {
            None => match m.with(p.key, moved) {
                Ok(x) => m = x,
                Err(_) => continue,
            },
            Some(_) => {
                if let Some(s) = stated.iter_mut().find(|s| s.key == p.key) {
                    s.value = moved;
                }
            }
        }
        let label = format!("{} with {} = {}", final_label, p.label(), crate::io::sig4(moved));
        let a = (final_label.as_str(), &final_fit.model, final_fit.stated.as_slice());
        if let Some(rec) = recommend(obj, a, (&label, &m, &stated)) {
            out.push(rec);
        }
    }
    out
}

/// The extended model written as a preset: its name says what was added.
pub fn extended_preset(d: &Diagnosis, base: &Model) -> Model {
    let mut m = d.final_model.clone();
    let added = if d.named.is_empty() { "calibrated".to_string() } else { d.named.join("+") };
    m.name = format!("{}+{}", base.name, added);
    m.description = format!("{} extended by pantoscope diagnose ({}): {}", base.name, crate::VERSION, d.summary);
    m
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
        let [one, three] = profile(&u, &a, 0, sd, &|us: &[Vec<f64>]| us.iter().map(|p| res(p)).collect());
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
        let [one, _] = profile(&[1.5], &jac, 0, sd, &|us: &[Vec<f64>]| us.iter().map(|p| res(p)).collect());
        let (lo, hi) = ((1.5f64.tanh() - 0.05).atanh(), (1.5f64.tanh() + 0.05).atanh());
        assert!((one.0 - lo).abs() < 0.02 && (one.1 - hi).abs() < 0.03, "{one:?} against [{lo}, {hi}]");
        assert!(one.1 - 1.5 > 1.3 * sd, "the upper side is wider than the delta method's {sd}");
    }

    fn fitted(chi2: f64, k: usize) -> Fitted {
        let n = 400;
        let (aicc, bic, consistent) = criteria(chi2, n, k);
        Fitted {
            model: preset::load("frame-flutter").unwrap(),
            params: Vec::new(),
            stated: Vec::new(),
            chi2,
            prior_chi2: 0.0,
            n,
            k,
            aicc,
            bic,
            consistent_with_noise: consistent,
            experiments: Vec::new(),
            evaluations: 0,
        }
    }

    fn candidate(effect: &'static str, calibrated: &Fitted, chi2: Option<f64>) -> Candidate {
        let fitted = chi2.map(|c| fitted(c, calibrated.k + 1));
        Candidate {
            effect,
            doc: "",
            param: "",
            form: Form::Value,
            with: None,
            not_applicable: chi2.is_none().then(|| "n/a".into()),
            promoted_to: None,
            gain_aicc: fitted.as_ref().map_or(f64::NEG_INFINITY, |f| calibrated.aicc - f.aicc),
            fitted,
            kb_boundary_error: None,
            setup: None,
        }
    }

    #[test]
    fn the_chi2_point_matches_tables() {
        // 99.9 % points: nu = 3: 16.27, 10: 29.59, 100: 149.45.
        for (nu, exact) in [(3.0, 16.27), (10.0, 29.59), (100.0, 149.45)] {
            assert!((chi2_999(nu) / exact - 1.0).abs() < 0.02, "nu {nu}: {} vs {exact}", chi2_999(nu));
        }
    }

    #[test]
    fn the_selection_rule_gives_each_verdict() {
        // nu = 397 for the calibrated fit (k = 3): its 99.9 % point is about 490.
        let noisy = fitted(395.0, 3);
        let bad = fitted(2000.0, 3);
        let verdict = |cal: &Fitted, chi2: &[Option<f64>]| {
            let names = ["a", "b", "c"];
            let cs: Vec<Candidate> = chi2.iter().zip(names).map(|(c, n)| candidate(n, cal, *c)).collect();
            decide(cal, &cs)
        };
        let d = verdict(&bad, &[Some(400.0), Some(1500.0), None]);
        assert_eq!((d.verdict, d.named.clone(), d.best), (Verdict::Cause, vec!["a"], Some(0)));
        assert!(d.explained_fraction > 0.99, "{}", d.explained_fraction);
        // Two candidates within 4 in AICc: ambiguous, both named.
        let d = verdict(&bad, &[Some(400.0), Some(402.0), None]);
        assert_eq!((d.verdict, d.named), (Verdict::Ambiguous, vec!["a", "b"]));
        // The best gains but leaves chi2 beyond the noise: partial, with the share explained.
        let d = verdict(&bad, &[Some(1200.0), Some(1500.0), None]);
        assert_eq!((d.verdict, d.named.clone()), (Verdict::Partial, vec!["a"]));
        assert!((d.explained_fraction - 800.0 / (2000.0 - 397.0)).abs() < 1e-9);
        // A baseline already at the noise: a gain of 15 is weak evidence, one of 23 a cause.
        let d = verdict(&noisy, &[Some(378.0), Some(395.0), None]);
        assert_eq!((d.verdict, d.named.clone()), (Verdict::Weak, vec!["a"]));
        assert_eq!(verdict(&noisy, &[Some(370.0), Some(395.0), None]).verdict, Verdict::Cause);
        // No gain of 10: nothing missing (baseline at the noise) or unexplained.
        assert_eq!(verdict(&noisy, &[Some(390.0), None, None]).verdict, Verdict::NothingMissing);
        assert_eq!(verdict(&bad, &[Some(1995.0), Some(1999.0), None]).verdict, Verdict::Unexplained);
        // Nothing applicable at all.
        assert_eq!(verdict(&noisy, &[None, None, None]).best, None);
    }
}
