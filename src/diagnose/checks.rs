//! What a chosen model must pass before the diagnosis calls it a cause, beyond its AICc gain:
//!
//! 1. each effect number moved off the point its fit started from, and its 3-sigma chi2
//!    profile interval excludes "no effect" (the baseline's own value of the parameter, a
//!    stated factor of 1 or offset of 0, the rigid end of a switched-off stiffness): a fit
//!    that stalled, or whose interval spans "no effect", shows no effect;
//! 2. it predicts what it was not fitted to: each experiment left out in turn, the extension
//!    and its reference (the calibrated baseline; for a second effect, the first alone) are
//!    refitted to the others (one Gauss-Newton step from their optima) and the left-out
//!    experiment's chi2 compared. Summed over the experiments that can test it (the others
//!    carry [`CROSS_CHECK_INFORMATION`](super::fitting::CROSS_CHECK_INFORMATION) of what is known of each effect number), the extension
//!    must predict better, which is the leave-one-out form of the AIC argument (Stone 1977):
//!    an extension that only describes the data it saw is no cause;
//! 3. each fitted strength lies within reach of what real pantographs have (the catalogue's
//!    plausible range, [`crate::diagnose::effects::Effect::far_outside`]): a frame four times
//!    softer than one validated against measured FRFs is an effect outside the catalogue
//!    that a softer frame mimics, not a finding about the frame.
//!
//! A cause that fails any is reported as weak evidence with the failures named.

use serde::Serialize;

use rayon::prelude::*;

use super::diagnosis::{Candidate, Form, MIN_GAIN_AICC};
use super::effects;
use super::fitting::{Fitted, FittedParam, LeftOut, Problem};
use super::objective::{Objective, StatedForm};
use crate::io::sig4;
use crate::model::Model;

/// One effect number of the chosen model against "no effect" and its plausible range.
#[derive(Debug, Clone, Serialize)]
pub struct NumberCheck {
    pub label: String,
    pub value: f64,
    pub moved: bool,
    /// The value that means the effect is absent.
    pub no_effect: f64,
    pub interval_3sigma: Option<(f64, f64)>,
    /// The 3-sigma interval lies clear of `no_effect`.
    pub excludes_no_effect: bool,
    /// The catalogue's plausible range (value forms only).
    pub plausible: Option<(f64, f64)>,
    pub far_outside_plausible: bool,
}

/// An extension's predictions of left-out experiments against its reference's.
#[derive(Debug, Clone, Serialize)]
pub struct CrossCheck {
    pub extension: String,
    pub reference: String,
    pub experiments: Vec<LeftOut>,
    /// Sum over the experiments that test it of (reference - extension) left-out chi2.
    pub gain: f64,
    /// How many experiments test it (see [`LeftOut::determines_alone`]).
    pub counted: usize,
}

impl CrossCheck {
    /// Fails where at least one experiment tests it and the extension does not predict better.
    pub fn fails(&self) -> bool {
        self.counted > 0 && self.gain <= 0.0
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct CauseChecks {
    pub numbers: Vec<NumberCheck>,
    pub cross_checks: Vec<CrossCheck>,
    /// Why the chosen model is not established as a cause (empty: it passes).
    pub doubts: Vec<String>,
}

/// Whether the baseline already has effect `e` (switch on, or its number off "absent"):
/// then a candidate for it is a mis-stated value, not a missing effect.
fn present(baseline: &Model, e: &effects::Effect) -> bool {
    baseline.params.index(e.param).is_some()
        && match e.switch {
            Some(sw) => baseline.params.effect(sw),
            None => baseline.params.get(e.param) != e.off,
        }
}

/// An effect not named that the data cannot exclude at a typical strength: its own fit's
/// 3-sigma profile interval reaches the catalogue's typical strength.
#[derive(Debug, Clone, Serialize)]
pub struct NotExcluded {
    pub effect: &'static str,
    pub param: &'static str,
    pub fitted: f64,
    pub interval_3sigma: (f64, f64),
    /// The strength farthest from "no effect" that the 3-sigma interval allows.
    pub up_to: f64,
    pub typical: f64,
}

/// The effects absent from the baseline and not in `own` whose candidates gain less than the
/// evidence bar, and whose 3-sigma profile interval (about their own optimum) still reaches a
/// typical strength. A number the data do not determine allows its whole fit range.
pub(super) fn not_excluded(
    obj: &Objective,
    baseline: &Model,
    candidates: &[Candidate],
    own: &[&str],
) -> Vec<NotExcluded> {
    candidates
        .par_iter()
        .filter(|c| c.with.is_none() && c.form == Form::Value && c.gain_aicc < MIN_GAIN_AICC)
        .filter(|c| !own.contains(&c.effect))
        .filter_map(|c| {
            let e = effects::find(c.effect)?;
            if present(baseline, e) {
                return None;
            }
            let (base, frees) = c.setup()?;
            let f = Problem::new(obj, base, frees).with_profiles(c.fitted.clone()?);
            let p = f.params.iter().find(|p| p.key == e.param && p.stated.is_none())?;
            let typical = if e.fit.0 < 0.0 && p.value < 0.0 { -e.typical } else { e.typical };
            let none = no_effect(baseline, e.param, None);
            let (lo, hi) = if p.determined { p.interval_3sigma.unwrap_or(p.bounds) } else { p.bounds };
            (lo..=hi).contains(&typical).then_some(NotExcluded {
                effect: e.name,
                param: e.param,
                fitted: p.value,
                interval_3sigma: (lo, hi),
                up_to: if typical > none { hi } else { lo },
                typical,
            })
        })
        .collect()
}

/// The value of `param` that means its effect is absent, in the form it is fitted in.
fn no_effect(baseline: &Model, param: &str, stated: Option<StatedForm>) -> f64 {
    match stated {
        Some(StatedForm::Factor) => 1.0,
        Some(StatedForm::Offset) => 0.0,
        None => {
            let Some(e) = effects::CATALOGUE.iter().find(|e| e.param == param) else { return f64::NAN };
            let present =
                baseline.params.index(param).is_some() && e.switch.is_none_or(|sw| baseline.params.effect(sw));
            if present {
                baseline.params.get(param)
            } else if e.switch.is_some() {
                // A switched stiffness (shaft support, frame) is absent where it is rigid.
                e.fit.1
            } else {
                e.off
            }
        }
    }
}

/// One effect number against "no effect" and its plausible range; failures go to `doubts`.
fn number_check(baseline: &Model, p: &FittedParam, doubts: &mut Vec<String>) -> NumberCheck {
    let none = no_effect(baseline, p.key, p.stated);
    let excludes = match p.interval_3sigma {
        Some((lo, hi)) => !(lo..=hi).contains(&none),
        None => p.std.is_finite() && (p.value - none).abs() > 3.0 * p.std,
    };
    let e = effects::CATALOGUE.iter().find(|e| e.param == p.key).filter(|_| p.stated.is_none());
    let far = e.is_some_and(|e| e.far_outside(p.value));
    let label = p.label();
    if !p.moved {
        doubts.push(format!("the fit of {label} never moved off its start ({})", sig4(p.value)));
    } else if !excludes {
        let (lo, hi) = p.interval_3sigma.unwrap_or((f64::NAN, f64::NAN));
        doubts.push(format!(
            "{label} = {}, whose 3-sigma interval [{}, {}] includes no effect ({})",
            sig4(p.value),
            sig4(lo),
            sig4(hi),
            sig4(none)
        ));
    }
    if let Some(e) = e.filter(|_| far) {
        doubts.push(format!(
            "{label} = {} lies far outside what real pantographs have ({} to {}: {})",
            sig4(p.value),
            sig4(e.plausible.0),
            sig4(e.plausible.1),
            e.name
        ));
    }
    NumberCheck {
        label,
        value: p.value,
        moved: p.moved,
        no_effect: none,
        interval_3sigma: p.interval_3sigma,
        excludes_no_effect: excludes,
        plausible: e.map(|e| e.plausible),
        far_outside_plausible: far,
    }
}

/// The checks of the chosen candidate `c` with its final fit `f` (profiled); `reference` the
/// calibrated baseline's problem and fit, `first` the first effect alone where `c` is a pair.
pub(super) fn cause_checks(
    obj: &Objective,
    baseline: &Model,
    c: &Candidate,
    f: &Fitted,
    reference: (&Problem, &Fitted),
    first: Option<&Candidate>,
) -> CauseChecks {
    let mut doubts = Vec::new();
    let numbers: Vec<NumberCheck> = f
        .params
        .iter()
        .filter(|p| p.prior.is_none() && p.determined)
        .map(|p| number_check(baseline, p, &mut doubts))
        .collect();
    let mut cross_checks = Vec::new();
    let check = |ext: (&Candidate, &Fitted), refr: (&str, &Problem, &Fitted)| -> Option<CrossCheck> {
        let (base, frees) = ext.0.setup()?;
        let p = Problem::new(obj, base, frees);
        let experiments = p.cross_check(ext.1, (refr.1, refr.2))?;
        let counted: Vec<&LeftOut> = experiments.iter().filter(|e| !e.determines_alone).collect();
        Some(CrossCheck {
            extension: ext.0.label(),
            reference: refr.0.to_string(),
            gain: counted.iter().map(|e| e.chi2_reference - e.chi2_extended).sum(),
            counted: counted.len(),
            experiments,
        })
    };
    match first.and_then(|a| Some((a, a.fitted.as_ref()?, a.setup()?))) {
        Some((a, af, (abase, afrees))) => {
            let ap = Problem::new(obj, abase, afrees);
            cross_checks.extend(check((a, af), ("the calibrated baseline", reference.0, reference.1)));
            cross_checks.extend(check((c, f), (&format!("{} alone", a.label()), &ap, af)));
        }
        None => cross_checks.extend(check((c, f), ("the calibrated baseline", reference.0, reference.1))),
    }
    for x in &cross_checks {
        if x.fails() {
            doubts.push(format!(
                "refitted without each experiment in turn, {} predicts the left-out ones no better than {} (left-out \
                 chi2 {:+.1} summed over {} experiments)",
                x.extension, x.reference, -x.gain, x.counted
            ));
        }
    }
    CauseChecks { numbers, cross_checks, doubts }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::preset;

    fn param(key: &'static str, value: f64, interval: (f64, f64), moved: bool) -> FittedParam {
        FittedParam {
            key,
            stated: None,
            value,
            std: 9.0,
            bounds: (0.0, 5000.0),
            at_bound: false,
            determined: true,
            prior: None,
            prior_sigmas: None,
            interval_68: Some(interval),
            interval_3sigma: Some(interval),
            moved,
        }
    }

    #[test]
    fn a_stalled_fit_or_an_interval_over_no_effect_is_doubted() {
        // The failure seen on independent data: contact damping 2499.9 +- 9 (the scan's middle
        // point), its 3-sigma profile the whole range, the preset's 1500 inside it.
        let ff = preset::load("frame-flutter").unwrap();
        let mut doubts = Vec::new();
        let n = number_check(&ff, &param("beta_n_s_per_m", 2499.9, (0.0, 5000.0), true), &mut doubts);
        assert_eq!(n.no_effect, 1500.0);
        assert!(
            !n.excludes_no_effect && doubts.len() == 1 && doubts[0].contains("includes no effect (1500"),
            "{doubts:?}"
        );
        let mut doubts = Vec::new();
        number_check(&ff, &param("beta_n_s_per_m", 2499.9, (2480.0, 2520.0), false), &mut doubts);
        assert!(doubts.len() == 1 && doubts[0].contains("never moved off its start"), "{doubts:?}");
        let mut doubts = Vec::new();
        let n = number_check(&ff, &param("beta_n_s_per_m", 2600.0, (2100.0, 3100.0), true), &mut doubts);
        assert!(n.excludes_no_effect && doubts.is_empty(), "{doubts:?}");
        // A switched-off frame is absent at its rigid end; a fitted frame far too soft is doubted.
        let mut rigid = ff.clone();
        rigid.params.set_effect("frame_elastic", false).unwrap();
        let mut doubts = Vec::new();
        let n = number_check(&rigid, &param("kw_n_per_m", 2.1e4, (2.0e4, 2.2e4), true), &mut doubts);
        assert_eq!(n.no_effect, 1e7);
        assert!(n.far_outside_plausible && doubts.iter().any(|d| d.contains("far outside")), "{doubts:?}");
    }
}
