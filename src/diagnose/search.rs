//! The search: each catalogue effect fitted on top of the calibration (stage 2 of
//! [`super::diagnosis`]), second effects on top of the best single one (stage 3), and each
//! effect fitted with the calibration held at the preset's values (the calibration's rivals).
//! Every fit starts from a coarse scan of the effect's number (nine points; a screened
//! second effect, five); what the fits mean is [`super::selection`]'s business.

use rayon::prelude::*;
use serde::Serialize;

use super::effects::{self, Effect, CATALOGUE};
use super::fitting::{calibration_frees, calibration_keys, criteria, fit, set_all, Fitted, FittedParam, Free, Target};
use super::objective::{Objective, Stated, StatedForm};
use super::selection::{DISTINCT_AICC, MIN_GAIN_AICC};
use crate::model::ParamError;
use crate::model::{params::COMMON_PARAMS, Model, ModelKind};

/// Points of the coarse scan that starts each candidate's fit.
const SCAN_POINTS: usize = 9;
/// Points of the scan that screens a second effect on top of an adequate first one: every
/// other effect is screened, so fewer (a subtle effect's chi2 is broad in its number).
const SCREEN_POINTS: usize = 5;
/// Second effects fitted on top of a best single one that leaves a misfit: the best-ranked
/// others (the rest are screened first).
pub const PAIR_CANDIDATES: usize = 4;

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
    /// Why its fitted strength is implausible (far outside the catalogue's plausible range,
    /// [`Effect::far_outside`]), if it is: such a candidate is reported, never chosen.
    pub implausible: Option<String>,
    /// The model and numbers it was fitted on, to refit the chosen one with its profiles.
    #[serde(skip)]
    pub(super) setup: Option<(Model, Vec<Free>)>,
}

impl Candidate {
    pub(super) fn new(e: &'static Effect, form: Form) -> Candidate {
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
            implausible: None,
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

    /// The model and numbers it was fitted on.
    pub(super) fn setup(&self) -> Option<(&Model, &[Free])> {
        self.setup.as_ref().map(|(m, f)| (m, f.as_slice()))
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

/// Why a fitted candidate's strengths are implausible: each effect number in value form far
/// outside its plausible range.
pub(super) fn implausibility(c: &Candidate) -> Option<String> {
    let f = c.fitted.as_ref()?;
    let far: Vec<String> = f
        .params
        .iter()
        .filter(|p| p.prior.is_none() && p.stated.is_none())
        .filter_map(|p| {
            let e = CATALOGUE.iter().find(|e| e.param == p.key)?;
            e.far_outside(p.value).then(|| {
                format!(
                    "{} = {} lies far outside what real pantographs have ({} to {})",
                    p.key,
                    crate::io::sig4(p.value),
                    crate::io::sig4(e.plausible.0),
                    crate::io::sig4(e.plausible.1)
                )
            })
        })
        .collect();
    (!far.is_empty()).then(|| far.join(", "))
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
pub(super) fn try_effect(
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
    // Both starts are fitted, each from its own scan: the start whose scan looks worse can
    // still fit better once the calibration moves (pruning starts by their scans, or keeping
    // one where the calibration barely moved, lost a full-strength Stribeck effect, 4.00 for
    // 3.80, 12 sigma off: measured, reverted).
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

/// A catalogue effect that explains the data without the calibration's shift: where the
/// calibration itself gains the evidence bar over the preset's values, its shift is an
/// explanation too, and one that another experiment could check.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationRival {
    /// The candidate's label, e.g. `plate_stiffness (stated x factor)`.
    pub label: String,
    pub effect: &'static str,
    pub form: Form,
    /// Its number, fitted with the calibration held at the preset's values.
    pub param: &'static str,
    pub value: f64,
    pub std: f64,
    /// Its AICc and the calibrated baseline's (same residuals, the priors' counted for both).
    pub aicc: f64,
    pub calibrated_aicc: f64,
    #[serde(skip)]
    pub(super) fitted: Fitted,
}

/// Each catalogue effect fitted alone with the calibration at the preset's values, kept where
/// it agrees with every experiment and comes within [`DISTINCT_AICC`] of the calibrated
/// baseline (or beats it).
pub(super) fn calibration_rivals(
    obj: &Objective,
    baseline: &Model,
    calibrated: &Fitted,
    template: &Model,
    tried: &[(&'static Effect, Form)],
) -> Vec<CalibrationRival> {
    let priors = calibrated.params.iter().filter(|p| p.prior.is_some()).count();
    let mut rivals: Vec<CalibrationRival> = tried
        .par_iter()
        .filter_map(|&(e, form)| {
            let (base, _, promoted) = carrier(baseline, baseline, template, e).ok()?;
            if promoted.is_some() {
                return None;
            }
            let frees = vec![effect_free(e, form)];
            let f0 = frees[0];
            let scan: Vec<f64> =
                (0..SCAN_POINTS).map(|i| f0.value_at_t((i as f64 + 0.5) / SCAN_POINTS as f64)).collect();
            let (start, _) = best_of_scan(obj, &base, &frees, &[], &scan)?;
            let f = fit(obj, &base, &frees, &start);
            let p = f.params.first()?;
            let (aicc, _, _) = criteria(f.chi2, f.n + priors, f.k);
            (f.consistent_with_noise && aicc <= calibrated.aicc + DISTINCT_AICC).then(|| CalibrationRival {
                label: Candidate::new(e, form).label(),
                effect: e.name,
                form,
                param: e.param,
                value: p.value,
                std: p.std,
                aicc,
                calibrated_aicc: calibrated.aicc,
                fitted: f.clone(),
            })
        })
        .collect();
    rivals.sort_by(|a, b| a.aicc.total_cmp(&b.aicc));
    rivals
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
pub(super) fn try_pair(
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

/// The forms each catalogue effect is tried in: its value, and where a campaign states its
/// parameter as a condition, the stated-versus-actual relation.
pub(super) fn forms(obj: &Objective, e: &Effect) -> Vec<Form> {
    let stated =
        obj.ds.campaigns.iter().any(|c| c.points.iter().any(|p| p.conditions.iter().any(|(k, _)| k == e.param)));
    let mut f = vec![Form::Value];
    if stated {
        f.push(Form::Stated(StatedForm::of(e.param)));
    }
    f
}
