//! The selection (stage 4 of [`super::diagnosis`]): the evidence scale the verdicts read
//! (AICc differences on Burnham and Anderson's scale), the rule that turns fitted candidates
//! into a verdict, and the Akaike weights reported beside it.

use serde::Serialize;

use super::fitting::Fitted;
use super::search::Candidate;

/// Smallest AICc gain over the calibrated baseline that counts as evidence ("very strong" on
/// Burnham and Anderson's scale); a second effect must gain as much over the best single one.
pub const MIN_GAIN_AICC: f64 = 10.0;
/// Gain a cause needs where the calibrated baseline already agrees with every experiment to its
/// noise: twice [`MIN_GAIN_AICC`]. Burnham and Anderson's scale reads an AICc difference of 10
/// as "essentially no support" for the worse model *given that one of the models compared is
/// adequate*. Where the baseline itself already fits to the noise, that premise is the weak
/// point: an effect outside the catalogue that a catalogue effect partly mimics also gains,
/// and the data offer no misfit to tell a real effect from a mimic. The bar is doubled there
/// (a likelihood ratio of e^10 instead of e^5 at equal parameter counts), and the cause must also pass the cross-check of [`super::checks`].
pub const STRONG_GAIN_AICC: f64 = 20.0;
/// Candidates closer than this in AICc are not told apart (Akaike weight ratio below e^2).
pub const DISTINCT_AICC: f64 = 4.0;
/// A calibration value further than this many prior sigmas from the preset's is reported as a
/// finding (the data push it: a mis-stated preset, or a missing effect it stands in for).
pub const PRIOR_FINDING_SIGMAS: f64 = 2.5;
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
pub(super) fn ranked(candidates: &[Candidate]) -> Vec<usize> {
    let mut r: Vec<usize> = (0..candidates.len())
        .filter(|&i| candidates[i].fitted.is_some() && candidates[i].implausible.is_none())
        .collect();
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
pub(super) fn akaike_weights(calibrated: &Fitted, all: &[&Candidate]) -> Vec<Weight> {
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
