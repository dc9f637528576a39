//! The diagnosis: calibrate the baseline, fit every catalogue effect on top of it, choose by
//! model selection and name the cause (or say that none explains the data).
//!
//! 1. Calibration: the baseline's own well-known-but-not-exact parameters ([`calibration`]:
//!    head mass and suspension, pitch stiffness; for lumped models all masses, springs and
//!    dampers), each within +-25 % of the preset, fitted to the [`Objective`]. A mis-set
//!    stiffness is then not mistaken for missing physics.
//! 2. Candidates: each catalogue effect's parameter is freed (its switch turned on) within the
//!    catalogue's fit bounds, together with the calibration parameters (bounds still around the
//!    preset): from two starts (the preset's and the calibrated values) a coarse scan of the
//!    effect's parameter picks the start, then Levenberg-Marquardt ([`crate::fit`]); the lower
//!    chi2 is kept. An effect
//!    whose parameter the model kind lacks is not applicable, except the elastic frame of a
//!    vertical lumped model: that extension is the articulated-frame kind, with the frame
//!    geometry, arm masses and shaft support of a template preset (the bundled
//!    `frame-flutter` unless stated) and the lumped model's contact, friction and operation.
//! 3. Selection: AICc, `chi2 + 2k + 2k(k+1)/(n-k-1)` (the noise is known, so chi2 is -2 ln L up to
//!    a constant), against the calibrated baseline. A fit is consistent with the noise when
//!    `chi2 <= nu + 3.09 sqrt(2 nu)` (the 99.9 % point of chi2 with nu = n - k degrees of freedom,
//!    normal approximation).
//!    - `cause`: the best candidate gains at least [`MIN_GAIN_AICC`], is consistent with the
//!      noise, and no other candidate comes within [`DISTINCT_AICC`] of it;
//!    - `ambiguous`: as `cause`, but another candidate comes that close: both are named;
//!    - `partial`: the best gains enough but leaves a residual beyond the noise;
//!    - `none`: no candidate gains enough; the calibrated baseline either agrees with the data
//!      to the noise or leaves a residual that nothing in the catalogue explains.

use rayon::prelude::*;
use serde::Serialize;

use super::effects::{self, Effect, CATALOGUE};
use super::objective::Objective;
use super::DiagnoseError;
use crate::fit::least_squares;
use crate::model::ParamError;
use crate::model::{params::COMMON_PARAMS, preset, Model, ModelKind};

/// Smallest AICc gain over the calibrated baseline that counts as evidence ("very strong" on
/// Burnham and Anderson's scale).
pub const MIN_GAIN_AICC: f64 = 10.0;
/// Candidates closer than this in AICc are not told apart (Akaike weight ratio below e^2).
pub const DISTINCT_AICC: f64 = 4.0;
/// Relative bound of calibration parameters around the preset's value.
pub const CALIBRATION_BOUND: f64 = 0.25;
/// Points of the coarse scan that starts each candidate's fit.
const SCAN_POINTS: usize = 9;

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

/// A fitted parameter's bounds and scale; the fit runs on `u`, mapped into the bounds by a
/// logistic function, so bounds hold without a constrained solver.
#[derive(Debug, Clone, Copy)]
struct Free {
    key: &'static str,
    lo: f64,
    hi: f64,
    log: bool,
}

impl Free {
    fn around(key: &'static str, v: f64) -> Free {
        let (a, b) = (v * (1.0 - CALIBRATION_BOUND), v * (1.0 + CALIBRATION_BOUND));
        let (lo, hi) = (a.min(b), a.max(b));
        Free { key, lo, hi, log: lo > 0.0 }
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
}

#[derive(Debug, Clone, Serialize)]
pub struct FittedParam {
    pub key: &'static str,
    pub value: f64,
    /// One-sigma uncertainty (delta method through the bound transform; NaN if unknown).
    pub std: f64,
    pub bounds: (f64, f64),
    /// Within 1 % of the bound range of a bound: the data push it further than allowed.
    pub at_bound: bool,
    /// Whether any residual depends on it (false: the covariance has no finite entry for it,
    /// e.g. every campaign row states it as a condition): its value is then arbitrary.
    pub determined: bool,
}

impl FittedParam {
    /// Its 1-sigma column in a report: the number, or why there is none.
    pub fn sigma_text(&self, sig: impl Fn(f64) -> String) -> String {
        if !self.determined {
            "not determined by these data".into()
        } else if self.std.is_finite() {
            sig(self.std)
        } else {
            "none (at a bound)".into()
        }
    }
}

/// A model fitted to the data and how well it does.
#[derive(Debug, Clone, Serialize)]
pub struct Fitted {
    #[serde(skip)]
    pub model: Model,
    pub params: Vec<FittedParam>,
    pub chi2: f64,
    pub n: usize,
    pub k: usize,
    pub aicc: f64,
    pub bic: f64,
    /// chi2 within the 99.9 % point for n - k degrees of freedom.
    pub consistent_with_noise: bool,
    pub evaluations: usize,
}

impl Fitted {
    /// A fit of `params.len()` parameters with `chi2` over `n` residuals, scored.
    fn new(model: Model, params: Vec<FittedParam>, chi2: f64, n: usize, evaluations: usize) -> Fitted {
        let k = params.len();
        let (aicc, bic, consistent_with_noise) = criteria(chi2, n, k);
        Fitted { model, params, chi2, n, k, aicc, bic, consistent_with_noise, evaluations }
    }
}

fn criteria(chi2: f64, n: usize, k: usize) -> (f64, f64, bool) {
    let (nf, kf) = (n as f64, k as f64);
    let aicc = chi2 + 2.0 * kf + if n > k + 1 { 2.0 * kf * (kf + 1.0) / (nf - kf - 1.0) } else { f64::INFINITY };
    let bic = chi2 + kf * nf.ln();
    let nu = (nf - kf).max(1.0);
    (aicc, bic, chi2 <= nu + 3.09 * (2.0 * nu).sqrt())
}

fn set_all(base: &Model, frees: &[Free], values: &[f64]) -> Result<Model, ParamError> {
    let mut m = base.clone();
    for (f, v) in frees.iter().zip(values) {
        m.params.set(f.key, *v)?;
    }
    Ok(m)
}

/// Fit `frees` of `base` from `start` (parameter units).
fn fit(obj: &Objective, base: &Model, frees: &[Free], start: &[f64]) -> Fitted {
    let n = obj.counts.total();
    // Starts a little inside the bounds: at a bound the map has no gradient to leave it by.
    let u0: Vec<f64> = frees.iter().zip(start).map(|(f, v)| f.u_of(*v).clamp(-4.0, 4.0)).collect();
    let values = |u: &[f64]| -> Vec<f64> { frees.iter().zip(u).map(|(f, u)| f.value(*u)).collect() };
    let fit = least_squares(
        |u| match set_all(base, frees, &values(u)) {
            Ok(m) => obj.residuals(&m),
            Err(_) => vec![1e3; n],
        },
        &u0,
    );
    let vals = values(&fit.params);
    let model = set_all(base, frees, &vals).unwrap_or_else(|_| base.clone());
    let std_u = fit.std_errors();
    let params = frees
        .iter()
        .zip(&fit.params)
        .zip(&std_u)
        .map(|((f, u), su)| {
            let t = f.t(f.value(*u));
            let at_bound = !(0.01..=0.99).contains(&t);
            FittedParam {
                key: f.key,
                value: f.value(*u),
                // At a bound the data push past it: no uncertainty describes that.
                std: if at_bound { f64::NAN } else { su * f.slope(*u).abs() },
                bounds: (f.lo, f.hi),
                at_bound,
                // At a bound the bound map's slope vanishes and so does the Jacobian column:
                // that is the data pushing, not the data silent.
                determined: !su.is_nan() || at_bound,
            }
        })
        .collect();
    // LM's cost is the chi2 of exactly these residuals at the optimum.
    Fitted::new(model, params, fit.cost, n, fit.evaluations)
}

/// The unfitted model scored like a fit (k = 0).
fn score(obj: &Objective, model: &Model) -> Fitted {
    Fitted::new(model.clone(), Vec::new(), obj.chi2(model), obj.counts.total(), 1)
}

/// A parameter at zero has no relative bound to scale: it is left out (and stays zero).
fn calibration_frees(model: &Model) -> Vec<Free> {
    calibration_keys(model).into_iter().map(|k| Free::around(k, model.params.get(k))).collect()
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

#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    pub effect: &'static str,
    pub doc: &'static str,
    pub param: &'static str,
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
}

/// Fit one candidate: the effect's parameter with the calibration parameters, which keep their
/// bounds around the preset's values. Two starts, the preset's calibration values and the
/// calibrated ones, each with its own scan of the effect's parameter; the lower chi2 is kept.
/// (From the calibrated values alone a fit can stay where calibration went to mimic the
/// effect: a calibration parameter pushed to its bound has almost no gradient through the
/// bound map.)
fn try_effect(
    obj: &Objective,
    baseline: &Model,
    calibrated: &Model,
    template: &Model,
    e: &'static Effect,
) -> Candidate {
    let mut c = Candidate {
        effect: e.name,
        doc: e.doc,
        param: e.param,
        not_applicable: None,
        promoted_to: None,
        fitted: None,
        gain_aicc: f64::NEG_INFINITY,
        kb_boundary_error: None,
    };
    let (mut base, mut cal_starts) = (baseline.clone(), vec![baseline.clone(), calibrated.clone()]);
    if base.params.index(e.param).is_none() {
        if e.name == "elastic_frame" && base.kind != ModelKind::ArticulatedFrame {
            match promote(calibrated, template) {
                Ok(m) => {
                    base = m.clone();
                    cal_starts = vec![m];
                    c.promoted_to = Some(ModelKind::ArticulatedFrame.key());
                }
                Err(msg) => {
                    c.not_applicable = Some(msg.to_string());
                    return c;
                }
            }
        } else {
            c.not_applicable = Some(format!("a {} model has no `{}`", base.kind.key(), e.param));
            return c;
        }
    }
    // The effect present in the baseline is a mis-stated value: its current value joins the scan.
    let present = e.switch.is_none_or(|sw| base.params.effect(sw));
    if let Some(sw) = e.switch {
        if base.params.set_effect(sw, true).is_err() {
            c.not_applicable = Some(format!("a {} model has no switch `{sw}`", base.kind.key()));
            return c;
        }
    }
    let free = Free { key: e.param, lo: e.fit.0, hi: e.fit.1, log: e.log };
    let mut scan: Vec<f64> = (0..SCAN_POINTS).map(|i| free.value_at_t((i as f64 + 0.5) / SCAN_POINTS as f64)).collect();
    if present {
        scan.push(base.params.get(e.param).clamp(free.lo, free.hi));
    }
    let mut frees = calibration_frees(&base);
    frees.push(free);
    let keys = calibration_keys(&base);
    c.fitted = cal_starts
        .iter()
        .filter_map(|from| {
            let cal: Vec<f64> = keys.iter().map(|k| from.params.get(k)).collect();
            let at = set_all(&base, &frees[..keys.len()], &cal).ok()?;
            let best = scan
                .iter()
                .map(|&v| (v, at.with(e.param, v).map_or(f64::INFINITY, |m| obj.chi2(&m))))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map_or(scan[0], |x| x.0);
            let start: Vec<f64> = cal.into_iter().chain([best]).collect();
            Some(fit(obj, &base, &frees, &start))
        })
        .min_by(|a, b| a.chi2.total_cmp(&b.chi2));
    c
}

/// What the diagnosis concludes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Cause,
    Ambiguous,
    Partial,
    /// The calibrated baseline agrees with the data to the noise.
    NothingMissing,
    /// A residual beyond the noise that no catalogue effect explains.
    Unexplained,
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
    pub verdict: Verdict,
    /// The effects named (one for a cause or partial, two or more when ambiguous).
    pub named: Vec<&'static str>,
    /// Share of the calibrated baseline's excess chi2 (over nu) that the best candidate removes.
    pub explained_fraction: f64,
    pub summary: String,
    /// Parameters of the final model's fit that no residual depends on: reported as not
    /// determined and left at the preset's values in the extended model.
    pub undetermined: Vec<&'static str>,
    #[serde(skip)]
    pub final_model: Model,
}

#[derive(Debug, Clone)]
pub struct Options {
    /// Preset of the frame an elastic-frame extension of a lumped model takes.
    pub frame_template: String,
}

impl Default for Options {
    fn default() -> Self {
        Options { frame_template: "frame-flutter".into() }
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

pub fn decide(calibrated: &Fitted, candidates: &[Candidate]) -> Decision {
    let mut ranked: Vec<usize> = (0..candidates.len()).filter(|&i| candidates[i].fitted.is_some()).collect();
    ranked.sort_by(|&a, &b| candidates[b].gain_aicc.total_cmp(&candidates[a].gain_aicc));
    let nu = (calibrated.n as f64 - calibrated.k as f64).max(1.0);
    let best = ranked.first().copied();
    match best.map(|i| &candidates[i]) {
        Some(c) if c.gain_aicc >= MIN_GAIN_AICC => {
            let f = c.fitted.as_ref().expect("ranked candidates are fitted");
            let close: Vec<&'static str> = ranked
                .iter()
                .map(|&i| &candidates[i])
                .filter(|o| o.gain_aicc >= c.gain_aicc - DISTINCT_AICC)
                .map(|o| o.effect)
                .collect();
            let explained_fraction = ((calibrated.chi2 - f.chi2) / (calibrated.chi2 - nu).max(1e-9)).clamp(0.0, 1.0);
            let verdict = if !f.consistent_with_noise {
                Verdict::Partial
            } else if close.len() > 1 {
                Verdict::Ambiguous
            } else {
                Verdict::Cause
            };
            let named = if verdict == Verdict::Ambiguous { close } else { vec![c.effect] };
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

pub fn diagnose(obj: &Objective, baseline: &Model, opts: &Options) -> Result<Diagnosis, DiagnoseError> {
    if obj.counts.total() == 0 {
        return Err(DiagnoseError::Incomparable(
            "the dataset has no FRF and no stability campaign to fit: nothing to diagnose".into(),
        ));
    }
    baseline.system()?;
    // A campaign condition the baseline lacks, or a model it cannot analyse, is an input error
    // here, not a silently huge misfit inside the fit.
    obj.try_residuals(baseline).map_err(|e| {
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
    let start: Vec<f64> = frees.iter().map(|f| baseline.params.get(f.key)).collect();
    let calibrated = fit(obj, baseline, &frees, &start);
    let mut candidates: Vec<Candidate> =
        CATALOGUE.par_iter().map(|e| try_effect(obj, baseline, &calibrated.model, &template, e)).collect();
    for c in &mut candidates {
        if let Some(f) = &c.fitted {
            c.gain_aicc = calibrated.aicc - f.aicc;
        }
    }
    for c in &mut candidates {
        c.kb_boundary_error = c.fitted.as_ref().and_then(|f| kb_boundary_error(obj, &f.model));
    }
    let decision = decide(&calibrated, &candidates);
    let (verdict, named, explained) = (decision.verdict, decision.named, decision.explained_fraction);
    let best_gain = decision.best.map_or(f64::NAN, |i| candidates[i].gain_aicc);
    let final_fit = match decision.best {
        Some(i) if verdict != Verdict::NothingMissing && verdict != Verdict::Unexplained => {
            candidates[i].fitted.as_ref().expect("the best candidate is fitted")
        }
        _ => &calibrated,
    };
    // A value no residual depends on is whatever the optimiser left: the preset's stays.
    let undetermined: Vec<&'static str> = final_fit.params.iter().filter(|p| !p.determined).map(|p| p.key).collect();
    let mut final_model = final_fit.model.clone();
    for key in &undetermined {
        if baseline.params.index(key).is_some() {
            final_model = final_model.with(key, baseline.params.get(key))?;
        }
    }
    let summary = match verdict {
        Verdict::Cause => format!(
            "cause: {} (AICc gain {:.1} over the calibrated baseline; the extended model agrees with the data to the noise)",
            named[0],
            best_gain
        ),
        Verdict::Ambiguous => format!(
            "ambiguous: {} explain the data about equally well (AICc within {DISTINCT_AICC}); the data cannot tell them apart",
            named.join(" and ")
        ),
        Verdict::Partial => format!(
            "partial: {} explains {:.0} % of the residual beyond the noise (AICc gain {:.1}); something else is missing too",
            named[0],
            100.0 * explained,
            best_gain
        ),
        Verdict::NothingMissing => {
            "nothing missing: the calibrated baseline agrees with the data to the noise; no extension gains enough".into()
        }
        Verdict::Unexplained => format!(
            "unexplained: the calibrated baseline leaves chi2 {:.0} for {} residuals, and no catalogue effect gains {MIN_GAIN_AICC} in AICc",
            calibrated.chi2, calibrated.n
        ),
    };
    let baseline_kb_error = kb_boundary_error(obj, baseline);
    let calibrated_kb_error = kb_boundary_error(obj, &calibrated.model);
    Ok(Diagnosis {
        baseline: before,
        baseline_kb_error,
        calibrated_kb_error,
        calibrated,
        candidates,
        verdict,
        named,
        explained_fraction: explained,
        summary,
        undetermined,
        final_model,
    })
}

/// The extended model written as a preset: its name says what was added.
pub fn extended_preset(d: &Diagnosis, base: &Model) -> Model {
    let mut m = d.final_model.clone();
    let added = if d.named.is_empty() { "calibrated".to_string() } else { d.named[0].to_string() };
    m.name = format!("{}+{}", base.name, added);
    m.description = format!("{} extended by pantoscope diagnose ({}): {}", base.name, crate::VERSION, d.summary);
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fitted(chi2: f64, k: usize) -> Fitted {
        let n = 400;
        let (aicc, bic, consistent) = criteria(chi2, n, k);
        Fitted {
            model: preset::load("frame-flutter").unwrap(),
            params: Vec::new(),
            chi2,
            n,
            k,
            aicc,
            bic,
            consistent_with_noise: consistent,
            evaluations: 0,
        }
    }

    fn candidate(effect: &'static str, calibrated: &Fitted, chi2: Option<f64>) -> Candidate {
        let fitted = chi2.map(|c| fitted(c, calibrated.k + 1));
        Candidate {
            effect,
            doc: "",
            param: "",
            not_applicable: chi2.is_none().then(|| "n/a".into()),
            promoted_to: None,
            gain_aicc: fitted.as_ref().map_or(f64::NEG_INFINITY, |f| calibrated.aicc - f.aicc),
            fitted,
            kb_boundary_error: None,
        }
    }

    #[test]
    fn the_selection_rule_gives_each_verdict() {
        // nu = 397 for the calibrated fit (k = 3): its 99.9 % point is about 484.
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
        // No gain of 10: nothing missing (baseline at the noise) or unexplained.
        assert_eq!(verdict(&noisy, &[Some(390.0), None, None]).verdict, Verdict::NothingMissing);
        assert_eq!(verdict(&bad, &[Some(1995.0), Some(1999.0), None]).verdict, Verdict::Unexplained);
        // Nothing applicable at all.
        assert_eq!(verdict(&noisy, &[None, None, None]).best, None);
    }
}
