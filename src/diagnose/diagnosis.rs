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

use rayon::prelude::*;
use serde::Serialize;

use super::checks::{cause_checks, not_excluded, CauseChecks, NotExcluded};
use super::effects::{self, Effect, CATALOGUE};
pub use super::fitting::{
    calibration, chi2_999, criteria, ExperimentFit, Fitted, FittedParam, LeftOut, CALIBRATION_PRIOR, CALIBRATION_RANGE,
    CROSS_CHECK_INFORMATION, SECANT_STEP,
};
use super::fitting::{calibration_frees, fit, score, Problem};
use super::objective::{adjusted, Objective, StatedForm};
use super::search::{calibration_rivals, forms, implausibility, try_effect, try_pair};
pub use super::search::{promote, CalibrationRival, Candidate, Form, PAIR_CANDIDATES};
use super::selection::{akaike_weights, ranked};
pub use super::selection::{
    decide, Decision, Verdict, Weight, DISTINCT_AICC, MIN_GAIN_AICC, PRIOR_FINDING_SIGMAS, STRONG_GAIN_AICC,
};
use super::DiagnoseError;
use crate::model::{preset, Model, ModelKind};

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
    /// What the chosen model had to pass to be a cause: each effect number's interval against
    /// "no effect" and its plausible range, and the leave-one-experiment-out predictions.
    pub checks: Option<CauseChecks>,
    /// Effects not named that these data cannot exclude at a typical strength.
    pub not_excluded: Vec<NotExcluded>,
    /// Effects that explain the data without the calibration's shift, where the calibration
    /// itself gains the evidence bar over the preset's values.
    pub calibration_rivals: Vec<CalibrationRival>,
    /// The final model's vibration at the observed-unstable campaign points (its developed
    /// cycle where collisional) against their observed frequencies.
    pub cycles: Option<super::cycles::CycleCheck>,
    #[serde(skip)]
    pub final_model: Model,
    /// The final fit (the chosen candidate's, else the calibrated baseline's).
    #[serde(skip)]
    pub final_fit: Fitted,
}

/// Told each stage of a diagnosis as it begins, and each candidate fit as it ends.
pub type Progress = std::sync::Arc<dyn crate::progress::Progress>;

#[derive(Clone)]
pub struct Options {
    /// Preset of the frame an elastic-frame extension of a lumped model takes.
    pub frame_template: String,
    /// Try a second effect on top of the best single one.
    pub pairs: bool,
    /// Stage reports (calibration, candidates, pairs, profiles, checks, next tests).
    pub progress: Option<Progress>,
}

impl std::fmt::Debug for Options {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Options")
            .field("frame_template", &self.frame_template)
            .field("pairs", &self.pairs)
            .field("progress", &self.progress.is_some())
            .finish()
    }
}

impl Default for Options {
    fn default() -> Self {
        Options { frame_template: "frame-flutter".into(), pairs: true, progress: None }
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
    let silent = crate::progress::Silent;
    let progress: &dyn crate::progress::Progress = opts.progress.as_deref().unwrap_or(&silent);
    let stage = |what: &str, units: usize| progress.begin(what, units as u64);
    stage("calibrating the baseline", 0);
    let before = score(obj, baseline);
    let frees = calibration_frees(baseline);
    let start: Vec<f64> = frees.iter().map(|f| baseline.params.get(f.key())).collect();
    let calibrated = fit(obj, baseline, &frees, &start);
    let tried: Vec<(&'static Effect, Form)> =
        CATALOGUE.iter().flat_map(|e| forms(obj, e).into_iter().map(move |f| (e, f))).collect();
    stage("fitting every catalogue effect", tried.len());
    let mut candidates: Vec<Candidate> = tried
        .par_iter()
        .map(|(e, f)| {
            let c = try_effect(obj, baseline, &calibrated.model, &template, e, *f);
            progress.advance(1);
            c
        })
        .collect();
    for c in &mut candidates {
        if let Some(f) = &c.fitted {
            c.gain_aicc = calibrated.aicc - f.aicc;
            c.implausible = implausibility(c);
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
        stage("second effects on top of the best", others.len());
        pairs = others
            .par_iter()
            .filter_map(|(e, f, screened)| {
                let p = try_pair(obj, baseline, &template, first, e, *f, *screened);
                progress.advance(1);
                p
            })
            .collect();
        for p in &mut pairs {
            if let Some(f) = &p.fitted {
                p.gain_aicc = calibrated.aicc - f.aicc;
                p.implausible = implausibility(p);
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
    let (mut verdict, named, explained) = (decision.verdict, decision.named.clone(), decision.explained_fraction);
    let chosen_gain = chosen.map_or(f64::NAN, |c| c.gain_aicc);
    let chosen_label = chosen.map(|c| c.label());
    let mut final_fit = chosen.and_then(|c| c.fitted.clone()).unwrap_or_else(|| calibrated.clone());
    // The chosen model's effect numbers get their chi2 profiles about its own optimum (a
    // profile that finds a lower point sends the fit on from there first), so every value and
    // its intervals come from one optimum.
    stage("chi2 profiles of the chosen model", 0);
    if let Some((base, frees)) = chosen.and_then(|c| c.setup()) {
        final_fit = Problem::new(obj, base, frees).with_profiles(final_fit);
    }
    stage("checks of the chosen model (left-out experiments)", 0);
    let calibrated_problem = Problem::new(obj, baseline, &frees);
    let checks = chosen.map(|c| {
        let first = chosen_pair.and(single.best).map(|b| &candidates[b]);
        cause_checks(obj, baseline, c, &final_fit, (&calibrated_problem, &calibrated), first)
    });
    stage("effects the data cannot exclude", 0);
    let own: Vec<&'static str> = chosen.map(|c| c.effects()).unwrap_or_default();
    let not_excluded = not_excluded(obj, baseline, &candidates, &own);
    // A cause must pass its checks; one that fails any is weak evidence at most.
    let doubts: Vec<String> = checks.as_ref().map(|c| c.doubts.clone()).unwrap_or_default();
    let lowered = verdict == Verdict::Cause && !doubts.is_empty();
    if lowered {
        verdict = Verdict::Weak;
    }
    // Where no cause is named but the calibration itself gains the evidence bar over the
    // preset's values, its shift is an explanation as well (with no FRF to pin them, the
    // calibration's 10 % priors are cheap): rivals that explain the data without it.
    let calibration_gain = before.chi2 - calibrated.chi2;
    // Only where nothing is named as a cause: a named first effect (a pair with a weak second
    // one) already explains what the calibration moved for.
    let nothing_confident =
        verdict == Verdict::NothingMissing || (verdict == Verdict::Weak && named.len() == 1 && !lowered);
    let calibration_rivals = if nothing_confident && calibration_gain >= MIN_GAIN_AICC {
        stage("calibration rivals", 0);
        calibration_rivals(obj, baseline, &calibrated, &template, &tried)
    } else {
        Vec::new()
    };
    let mut named = named;
    if verdict == Verdict::NothingMissing && !calibration_rivals.is_empty() {
        verdict = Verdict::Ambiguous;
        named = calibration_rivals.iter().map(|r| r.effect).collect();
        named.dedup();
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
    let doubts_text =
        if doubts.is_empty() { String::new() } else { format!("; not established as a cause: {}", doubts.join("; ")) };
    let summary = match verdict {
        _ if lowered => format!(
            "weak evidence: {} (AICc gain {:.1} over the calibrated baseline) fits the data but fails what a cause must \
             pass: {}; an effect outside the catalogue that it partly mimics would look the same{}",
            named.join(" and "),
            chosen_gain,
            doubts.join("; "),
            chosen.map(stated_text).unwrap_or_default()
        ),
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
        ) + &doubts_text,
        Verdict::Weak => format!(
            "weak evidence: {} (AICc gain {:.1} over the calibrated baseline) improves the fit, but the calibrated \
             baseline already agrees with every experiment to its noise: the data favour it without requiring it (a \
             confident cause needs an AICc gain of {STRONG_GAIN_AICC} here); an effect outside the catalogue that it \
             mimics would look the same{}",
            named.join(" and "),
            chosen_gain,
            chosen.map(stated_text).unwrap_or_default()
        ) + &doubts_text,
        Verdict::Ambiguous if !calibration_rivals.is_empty() => {
            let shifts: Vec<String> = calibrated
                .params
                .iter()
                .filter_map(|p| {
                    let (z, c) = (p.prior_sigmas?, p.prior?);
                    (z.abs() >= 1.0).then(|| format!("{} {:+.0} % ({z:+.1} prior sigmas)", p.key, 100.0 * (p.value / c - 1.0)))
                })
                .collect();
            let rivals: Vec<String> = calibration_rivals
                .iter()
                .map(|r| format!("{} with {} = {} (AICc {:.1})", r.label, r.param, crate::io::sig4(r.value), r.aicc))
                .collect();
            format!(
                "ambiguous: the calibration's shift from the preset's values ({}; calibrated AICc {:.1}, a chi2 drop of \
                 {calibration_gain:.1}) or {} explain the data as well: with nothing to pin the calibration, a shift of it \
                 cannot be told from missing or mis-stated physics here",
                if shifts.is_empty() { "several small shifts".to_string() } else { shifts.join(", ") },
                calibrated.aicc,
                rivals.join(" or ")
            )
        }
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
        ) + &doubts_text,
        Verdict::NothingMissing => {
            "nothing missing: the calibrated baseline agrees with every experiment to its noise; no extension gains \
             enough"
                .into()
        }
        Verdict::Unexplained => format!(
            "unexplained: the calibrated baseline leaves chi2 {:.0} for {} residuals, and no catalogue effect gains \
             {MIN_GAIN_AICC} in AICc at a strength real pantographs have{}",
            calibrated.chi2,
            calibrated.n,
            misfit_text(&calibrated)
        ),
    };
    let summary = if verdict == Verdict::Weak && !calibration_rivals.is_empty() {
        let rivals: Vec<String> = calibration_rivals.iter().map(|r| r.label.clone()).collect();
        format!(
            "{summary}; the calibration's shift from the preset's values (a chi2 drop of {calibration_gain:.1}) or {} \
             explain the data as well",
            rivals.join(" or ")
        )
    } else {
        summary
    };
    let implausible: Vec<String> = candidates
        .iter()
        .filter(|c| c.gain_aicc >= MIN_GAIN_AICC)
        .filter_map(|c| Some(format!("{} (AICc gain {:.1}): {}", c.label(), c.gain_aicc, c.implausible.as_ref()?)))
        .collect();
    let summary = if implausible.is_empty() {
        summary
    } else {
        format!(
            "{summary}; fits that would explain more need strengths far outside what real pantographs have, so an effect \
             outside the catalogue is more likely: {}",
            implausible.join("; ")
        )
    };
    let summary = if not_excluded.is_empty() {
        summary
    } else {
        let list: Vec<String> = not_excluded
            .iter()
            .map(|n| {
                let how = if n.up_to < n.typical { "as low as" } else { "as high as" };
                format!("{} ({} {how} {} is consistent with them)", n.effect, n.param, crate::io::sig4(n.up_to))
            })
            .collect();
        format!("{summary}; not excluded by these data: {}", list.join(", "))
    };
    // A frequency miss is shown whatever the verdict: a fit of the onset frequency cannot say
    // whether the developed cycle, which is what a rig sees, runs elsewhere.
    stage("developed cycles at the unstable campaign points", 0);
    let cycles = super::cycles::check(obj.ds, &final_fit.model, &final_fit.stated, obj.sigmas.frequency_hz)?;
    let summary = match &cycles {
        Some(c) if c.misses() => {
            format!("{summary}; the final model's vibration frequency misses the campaign's: {}", c.sentence())
        }
        _ => summary,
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
    stage("next tests", 0);
    let mut next_tests = next_tests(obj, chosen, &all, &final_fit, &weak_refs, &not_excluded);
    for r in &calibration_rivals {
        let a = ("the calibrated baseline", &calibrated.model, calibrated.stated.as_slice());
        let label = format!("{} (calibration at the preset's values)", r.label);
        if let Some(rec) = super::next_test::recommend(obj, a, (&label, &r.fitted.model, &r.fitted.stated)) {
            next_tests.insert(0, rec);
        }
    }
    let baseline_kb_error = kb_boundary_error(obj, baseline);
    let calibrated_kb_error = kb_boundary_error(obj, &calibrated.model);
    progress.end();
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
        checks,
        not_excluded,
        calibration_rivals,
        cycles,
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
    not_excluded: &[NotExcluded],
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
    // Effects the data cannot exclude at a typical strength: the test that would show each,
    // as the final model with the effect added against the final model.
    for n in not_excluded {
        let Some(e) = effects::find(n.effect) else { continue };
        let Ok(m) = effects::apply(&final_fit.model, e, n.typical) else { continue };
        let label = format!(
            "{final_label} plus {} at {} = {} (not excluded by these data: {} {} at 3 sigma)",
            n.effect,
            n.param,
            crate::io::sig4(n.typical),
            if n.up_to < n.typical { "as low as" } else { "as high as" },
            crate::io::sig4(n.up_to)
        );
        let a = (final_label.as_str(), &final_fit.model, final_fit.stated.as_slice());
        if let Some(rec) = recommend(obj, a, (&label, &m, &final_fit.stated)) {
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
            log_evidence: -0.5 * chi2,
            optimum: None,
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
            implausible: None,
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
