//! Hidden-effect trials: synthesise a dataset from a known model, diagnose it against a
//! baseline and check what the diagnosis names. The tests and `pantoscope diagnose-bench` (the
//! confusion matrix) run the same trials.
//!
//! Scenarios, all on the reference model `frame-flutter`:
//! - one per catalogue effect: the baseline is the reference with the effect absent
//!   ([`effects::remove`]), the data come from the reference with the effect at a strength
//!   drawn from the effect's trial range ([`strengths`], log-uniform for log-scale effects), seeded;
//! - `double-mass`: the double-mass baseline against data from `frame-flutter` (the seed's
//!   story: it lacks the elastic frame);
//! - `null`: the reference against its own data;
//! - `mis-set`: the reference with its head suspension k_h mis-set by 10-20 % (either way)
//!   against the reference's data: calibration must absorb it;
//! - `outside`: data from the reference with a linkage slope kappa of +0.1 instead of -0.1 (a
//!   geometry error, in no catalogue entry), diagnosed against the reference.
//!
//! Those run on the `full` layout ([`synth::write`]). The `rig` layout ([`synth::write_rig`]:
//! a free FRF, one campaign over countermeasure settings, three dip-excited runs) has its own
//! list ([`RIG_SCENARIOS`]), built from atoms joined by `+`, optionally after a `KIND-only:`
//! prefix that keeps one kind of experiment (`frf-only`, `campaign-only`, `histories-only`):
//! - a catalogue effect by name (hidden at a strength drawn from its range), or `NAME@subtle`
//!   (at its `subtle` strength ([`strengths`]), near the layout's detection threshold: it may
//!   honestly stay undetermined). A contact offset is often invisible in this layout (every
//!   campaign row states a_mm, the FRF is at the contact point): +12.6 mm on seed 1001 fits to
//!   5.5 +- 4.8, -13.1 mm on seed 1002 shows in the free FRF (chi2 drop 28) and is named; the
//!   general visibility rule below tells the two apart;
//! - `stated-ks`, `stated-gamma`: the installed shaft supports / plates are a factor 0.6-0.85 /
//!   0.55-0.8 of every stated value (campaign rows and preset); `stated-a`: the actual contact
//!   offset is the stated one plus 8-20 mm (either sign);
//! - `null` (optionally `null@LEVEL`, another noise level), `outside` (kappa +0.1) and
//!   `outside-alpha` (the contact stiffness at 0.3 of the preset's, in no catalogue entry).
//!
//! A rig trial is right, as the goals read: a visible effect (or two) is *named* (a
//! confident cause or weak evidence for exactly the hidden effects, each fitted within 3 sigma
//! of its hidden strength); a subtle one is named so, or gets no confident cause while each
//! hidden effect is either fitted within 3 sigma (the data bound it, rightly small) or left
//! open with a next test that would show it; null data and effects outside the catalogue get
//! no confident cause. "Visible" is asked of the data, not of the strength: where the data's
//! own model (the truth, scored with one parameter per hidden effect) gains less than the
//! evidence bar over the calibrated baseline, no method could name the effect and the trial is
//! judged as subtle (`truth gains` on the bench line; histories only, contact damping 684,
//! seed 1001: -5.1, a calibration within its priors reproduces the three runs). The full layout keeps its stricter rule: a
//! confident cause.

use anyhow::Result;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::strengths;
use crate::diagnose::dataset;
use crate::diagnose::diagnosis::{criteria, diagnose, Diagnosis, FittedParam, Form, Options, Verdict, MIN_GAIN_AICC};
use crate::diagnose::effects::{self, CATALOGUE};
use crate::diagnose::objective::{Objective, Stated, StatedForm};
use crate::diagnose::synth::{self, Layout, RigParts};
use crate::model::{preset, Model};

/// Scenarios of the rig layout (see the module doc).
pub const RIG_SCENARIOS: &[&str] = &[
    "shaft_compliance",
    "elastic_frame",
    "stribeck",
    "contact_damping",
    "contact_offset",
    "plate_stiffness",
    "joint_damping",
    "shaft_compliance@subtle",
    "elastic_frame@subtle",
    "stribeck@subtle",
    "contact_damping@subtle",
    "contact_offset@subtle",
    "plate_stiffness@subtle",
    "joint_damping@subtle",
    "stated-ks",
    "stated-gamma",
    "stated-a",
    "contact_damping+stated-ks",
    "stribeck+joint_damping",
    "histories-only:contact_damping",
    "campaign-only:stated-ks",
    "frf-only:joint_damping",
    "null",
    "null@0.3",
    "null@3",
    "outside",
    "outside-alpha",
];

/// Scenario names: the catalogue's effects, then the special cases (full layout).
pub fn scenarios() -> Vec<&'static str> {
    CATALOGUE.iter().map(|e| e.name).chain(["double-mass", "null", "mis-set", "outside"]).collect()
}

/// Scenario names of a layout.
pub fn scenarios_of(layout: Layout) -> Vec<&'static str> {
    match layout {
        Layout::Full => scenarios(),
        Layout::Rig => RIG_SCENARIOS.to_vec(),
    }
}

/// A rig scenario set up: the baseline diagnosed, the data's model and stated-versus-actual
/// relations, the hidden strengths by effect name, the parts written, a noise level it
/// overrides, which effects it expects named, and whether they are subtle.
pub struct RigSetup {
    pub baseline: Model,
    pub truth: Model,
    pub actual: Vec<Stated>,
    pub strengths: Vec<(&'static str, Form, f64)>,
    pub parts: RigParts,
    pub noise: Option<f64>,
    pub expected: Vec<&'static str>,
    pub subtle: bool,
}

/// Set up a rig scenario at a seed.
pub fn setup_rig(scenario: &str, seed: u64) -> Result<RigSetup> {
    let reference = preset::load("frame-flutter")?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0719_5eed);
    let (parts, spec) = match scenario.split_once(':') {
        Some(("frf-only", s)) => (RigParts { frf: true, campaign: false, runs: 0, ..Default::default() }, s),
        Some(("campaign-only", s)) => (RigParts { frf: false, campaign: true, runs: 0, ..Default::default() }, s),
        Some(("histories-only", s)) => (RigParts { frf: false, campaign: false, runs: 3, ..Default::default() }, s),
        Some((k, _)) => anyhow::bail!("unknown experiment kind `{k}` in scenario `{scenario}`"),
        None => (RigParts::default(), scenario),
    };
    let mut r = RigSetup {
        baseline: reference.clone(),
        truth: reference.clone(),
        actual: Vec::new(),
        strengths: Vec::new(),
        parts,
        noise: None,
        expected: Vec::new(),
        subtle: false,
    };
    let msg = anyhow::Error::msg;
    for atom in spec.split('+') {
        let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
        match atom {
            "null" => {}
            a if a.starts_with("null@") => r.noise = Some(a[5..].parse()?),
            "outside" => r.truth = r.truth.with("kappa", 0.1).map_err(msg)?,
            "outside-alpha" => {
                let alpha = reference.params.get("alpha_n_per_m") * 0.3;
                r.truth = r.truth.with("alpha_n_per_m", alpha).map_err(msg)?;
            }
            "stated-ks" | "stated-gamma" | "stated-a" => {
                let (key, effect, form, v) = match atom {
                    "stated-ks" => ("ks_n_per_m", "shaft_compliance", StatedForm::Factor, rng.random_range(0.6..0.85)),
                    "stated-gamma" => ("gamma", "plate_stiffness", StatedForm::Factor, rng.random_range(0.55..0.8)),
                    _ => ("a_mm", "contact_offset", StatedForm::Offset, sign * rng.random_range(8.0..20.0)),
                };
                let name = effects::find(effect).expect("catalogue").name;
                r.actual.push(Stated { key, form, value: v });
                r.strengths.push((name, Form::Stated(form), v));
                r.expected.push(name);
            }
            name => {
                let (name, subtle) = match name.strip_suffix("@subtle") {
                    Some(n) => (n, true),
                    None => (name, false),
                };
                let e = effects::find(name).ok_or_else(|| anyhow::anyhow!("unknown scenario atom `{name}`"))?;
                let mut v =
                    if subtle { strengths::of(e).subtle } else { strengths::draw(e, rng.random_range(0.0..1.0)) };
                if e.fit.0 < 0.0 {
                    v *= sign;
                }
                r.subtle |= subtle;
                r.baseline = effects::remove(&r.baseline, e).map_err(anyhow::Error::msg)?;
                r.truth = effects::apply(&r.truth, e, v).map_err(anyhow::Error::msg)?;
                r.strengths.push((e.name, Form::Value, v));
                r.expected.push(e.name);
            }
        }
    }
    Ok(r)
}

/// Run one rig-layout trial.
pub fn run_rig(scenario: &str, seed: u64, noise: f64) -> Result<(Trial, Diagnosis)> {
    let s = setup_rig(scenario, seed)?;
    let dir = tempfile::tempdir()?;
    let reference = preset::load("frame-flutter")?;
    synth::write_rig(
        &s.truth,
        &reference,
        &s.actual,
        "frame-flutter",
        s.noise.unwrap_or(noise),
        seed,
        s.parts,
        dir.path(),
    )?;
    let ds = dataset::load(dir.path())?;
    let obj = Objective::new(&ds);
    let d = diagnose(&obj, &s.baseline, &Options::default()).map_err(anyhow::Error::msg)?;
    let mut named: Vec<&str> = d.named.clone();
    named.sort();
    let mut want = s.expected.clone();
    want.sort();
    let outcome = outcome_of(&d);
    // Each hidden effect's fitted strength, in the form it was hidden in: from the final fit,
    // else from its own candidate.
    let fitted_of = |name: &str, form: &Form| -> Option<&FittedParam> {
        let e = effects::find(name)?;
        let want = match form {
            Form::Value => None,
            Form::Stated(f) => Some(*f),
        };
        let from_final = d.final_fit.params.iter().find(|p| p.key == e.param && p.stated == want);
        from_final.or_else(|| {
            d.candidates.iter().find(|c| c.effect == e.name && c.form == *form).and_then(|c| c.value_of(e.param, *form))
        })
    };
    // Named: a confident cause or weak evidence for exactly the hidden effects, each fitted
    // within 3 sigma of its hidden strength (inside its chi2 profile's 3-sigma interval).
    let within = |(name, form, v): &(&str, Form, f64)| fitted_of(name, form).is_some_and(|p| p.within_3sigma(*v));
    let strengths_right = s.strengths.iter().all(within);
    // Ambiguous between the calibration's shift and exactly the hidden effects (each fitted,
    // without the calibration, within 3 sigma of its strength) is also right: with no
    // experiment that pins the calibration, the data cannot tell them apart.
    let rival_right = |(name, form, v): &(&str, Form, f64)| {
        d.calibration_rivals
            .iter()
            .any(|r| r.effect == *name && r.form == *form && r.std.is_finite() && (r.value - v).abs() <= 3.0 * r.std)
    };
    let ambiguous_with_calibration = d.verdict == Verdict::Ambiguous
        && !d.calibration_rivals.is_empty()
        && named == want
        && s.strengths.iter().all(rival_right);
    let named_right = (matches!(d.verdict, Verdict::Cause | Verdict::Weak) && named == want && strengths_right)
        || ambiguous_with_calibration;
    // Whether these data can show the hidden effects at all: the truth itself, scored like a
    // fit with one parameter per hidden effect on top of the calibration, against the
    // calibrated baseline. Below the evidence bar no method could name them: a calibration
    // inside its priors reproduces the data as well (histories only, contact damping 684,
    // seed 1001: head mass +0.5 and suspension -0.7 prior sigmas fit the three runs to chi2
    // 4.7 for 19). A poor calibration fit makes the truth look better, never worse, so this
    // cannot excuse a diagnosis that misses what it could have seen.
    let truth_gain = (!want.is_empty()).then(|| truth_gain(&obj, &s, &d)).transpose()?;
    let visible = truth_gain.is_none_or(|g| g >= MIN_GAIN_AICC);
    let correct = if want.is_empty() {
        d.verdict != Verdict::Cause
    } else if s.subtle || !visible {
        // Subtle or invisible: named, or honestly not a confident cause where each hidden
        // effect is either fitted within 3 sigma of its strength (the data bound it, rightly
        // small) or left open with a next test that would show it (its best proposal reaching
        // the evidence bar); never a confident wrong one.
        let shown_by_next_test = |name: &str| {
            d.next_tests.iter().any(|r| {
                r.rival.contains(name) && r.proposals.first().is_some_and(|p| p.expected_delta_chi2 >= MIN_GAIN_AICC)
            })
        };
        let pointed = s.strengths.iter().all(|h| within(h) || shown_by_next_test(h.0));
        named_right || (d.verdict != Verdict::Cause && pointed)
    } else {
        named_right
    };
    let first = s.strengths.first().and_then(|(name, form, _)| fitted_of(name, form));
    let fitted = first.map(|p| (p.value, p.std));
    let mut trial = Trial::of(scenario, seed, s.strengths.first().map(|x| x.2), fitted, &d, outcome, correct);
    trial.truth_gain = truth_gain;
    trial.interval_3sigma = first.and_then(|p| p.interval_3sigma);
    Ok((trial, d))
}

/// AICc gain of the data's own model (the truth, its calibration at the preset's values, one
/// parameter per hidden effect) over the calibrated baseline.
fn truth_gain(obj: &Objective, s: &RigSetup, d: &Diagnosis) -> Result<f64> {
    let r = obj.try_residuals(&s.truth, &s.actual).map_err(anyhow::Error::msg)?;
    let chi2: f64 = r.iter().map(|x| x * x).sum();
    // Its prior terms are zero (calibration at the preset's values) but count as residuals.
    let priors = d.calibrated.params.iter().filter(|p| p.prior.is_some()).count();
    let (aicc, _, _) = criteria(chi2, r.len() + priors, d.calibrated.k + s.strengths.len());
    Ok(d.calibrated.aicc - aicc)
}

fn outcome_of(d: &Diagnosis) -> String {
    match d.verdict {
        Verdict::Cause => d.named.join("+"),
        Verdict::Weak => format!("weak:{}", d.named.join("+")),
        Verdict::Partial => format!("partial:{}", d.named.join("+")),
        Verdict::Ambiguous => "ambiguous".into(),
        Verdict::NothingMissing => "nothing".into(),
        Verdict::Unexplained => "unexplained".into(),
    }
}

/// Run one trial of a layout.
pub fn run_on(layout: Layout, scenario: &str, seed: u64, noise: f64) -> Result<(Trial, Diagnosis)> {
    match layout {
        Layout::Full => run(scenario, seed, noise),
        Layout::Rig => run_rig(scenario, seed, noise),
    }
}

/// What a scenario's diagnosis should name: an effect, or nothing confident.
pub fn expected(scenario: &str) -> Option<&'static str> {
    match scenario {
        "double-mass" => Some("elastic_frame"),
        "null" | "mis-set" | "outside" => None,
        s => effects::find(s).map(|e| e.name),
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Trial {
    pub scenario: String,
    pub seed: u64,
    /// The hidden strength (effect scenarios), or the scenario's varied value.
    pub strength: Option<f64>,
    pub verdict: Verdict,
    pub named: Vec<&'static str>,
    /// The expected effect's fitted strength and its 1-sigma uncertainty (effect scenarios).
    pub fitted: Option<(f64, f64)>,
    /// The column of the confusion matrix: the effect named as cause, else the verdict.
    pub outcome: String,
    pub correct: bool,
    /// Rig trials: the AICc gain of the data's own model over the calibrated baseline, i.e.
    /// whether these data could show the hidden effects at all (below the evidence bar they
    /// are judged like a subtle strength).
    pub truth_gain: Option<f64>,
    /// Rig trials: the expected effect's 3-sigma interval from its chi2 profile.
    pub interval_3sigma: Option<(f64, f64)>,
}

impl Trial {
    fn of(
        scenario: &str,
        seed: u64,
        strength: Option<f64>,
        fitted: Option<(f64, f64)>,
        d: &Diagnosis,
        outcome: String,
        correct: bool,
    ) -> Trial {
        Trial {
            scenario: scenario.into(),
            seed,
            strength,
            fitted,
            verdict: d.verdict,
            named: d.named.clone(),
            outcome,
            correct,
            truth_gain: None,
            interval_3sigma: None,
        }
    }
}

/// The (baseline, data model, strength) of a scenario at a seed.
pub fn setup(scenario: &str, seed: u64) -> Result<(Model, Model, Option<f64>)> {
    let reference = preset::load("frame-flutter")?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_d1a6);
    Ok(match scenario {
        "double-mass" => (preset::load("double-mass")?, reference, None),
        "null" => (reference.clone(), reference, None),
        "mis-set" => {
            let factor = 1.0 + rng.random_range(0.1..0.2) * if rng.random::<bool>() { 1.0 } else { -1.0 };
            let kh = reference.params.get("kh_n_per_m") * factor;
            (reference.with("kh_n_per_m", kh).map_err(anyhow::Error::msg)?, reference, Some(factor))
        }
        "outside" => (reference.clone(), reference.with("kappa", 0.1).map_err(anyhow::Error::msg)?, Some(0.1)),
        name => {
            let e = effects::find(name).ok_or_else(|| anyhow::anyhow!("unknown scenario `{name}`"))?;
            let t: f64 = rng.random_range(0.0..1.0);
            let mut v = strengths::draw(e, t);
            if e.fit.0 < 0.0 && rng.random::<bool>() {
                v = -v;
            }
            let base = effects::remove(&reference, e).map_err(anyhow::Error::msg)?;
            (base, effects::apply(&reference, e, v).map_err(anyhow::Error::msg)?, Some(v))
        }
    })
}

/// Run one trial: synthesise into a scratch folder, load it back, diagnose.
pub fn run(scenario: &str, seed: u64, noise: f64) -> Result<(Trial, Diagnosis)> {
    let (baseline, truth, strength) = setup(scenario, seed)?;
    let dir = tempfile::tempdir()?;
    synth::write(&truth, "frame-flutter", noise, seed, dir.path())?;
    let ds = dataset::load(dir.path())?;
    let obj = Objective::new(&ds);
    let d = diagnose(&obj, &baseline, &Options::default()).map_err(anyhow::Error::msg)?;
    let outcome = outcome_of(&d);
    let correct = match expected(scenario) {
        Some(e) => d.verdict == Verdict::Cause && d.named[0] == e,
        None => d.verdict != Verdict::Cause,
    };
    let fitted = effects::find(scenario).and_then(|e| {
        let c = d.candidates.iter().find(|c| c.effect == e.name)?;
        let p = c.fitted.as_ref()?.params.iter().find(|p| p.key == e.param)?;
        Some((p.value, p.std))
    });
    Ok((Trial::of(scenario, seed, strength, fitted, &d, outcome, correct), d))
}

/// One line of `diagnose-bench` for a finished trial: hidden and fitted strength, outcome and
/// the three best candidates.
pub fn trial_line(trial: &Trial, d: &Diagnosis, seconds: f64) -> String {
    let mut ranked: Vec<_> = d.candidates.iter().filter(|c| c.fitted.is_some()).collect();
    ranked.sort_by(|x, y| y.gain_aicc.total_cmp(&x.gain_aicc));
    let top: Vec<String> = ranked.iter().take(3).map(|c| format!("{} {:.1}", c.effect, c.gain_aicc)).collect();
    // Which experiments the calibrated baseline leaves beyond their noise: whether the data
    // asked for an effect at all.
    let misfits: Vec<String> = d.calibrated.misfits().iter().map(|e| format!("{} {:.1}", e.kind, e.rms)).collect();
    // Where the final model's gain comes from: each experiment's chi2 drop.
    let drops: Vec<String> = d
        .calibrated
        .experiments
        .iter()
        .zip(&d.final_fit.experiments)
        .map(|(c, f)| format!("{} {:.1}", c.kind, c.chi2 - f.chi2))
        .collect();
    format!(
        "{:<18} seed {:>3} hidden {:>11} fitted {:>24} -> {:<26}{} {} ({:.1} s) chi2 {:.0} -> {:.0} calibrated, n {}, \
         misfit {{{}}}, drop {{{}}}{} [{}]",
        trial.scenario,
        trial.seed,
        trial.strength.map_or("-".into(), |v| format!("{v:.4e}")),
        trial.fitted.map_or("-".into(), |(v, sd)| format!("{v:.4e} +- {sd:.1e}")),
        trial.outcome,
        trial.interval_3sigma.map_or(String::new(), |(lo, hi)| format!(" 3-sigma [{lo:.3e}, {hi:.3e}]")),
        if trial.correct { "ok" } else { "WRONG" },
        seconds,
        d.baseline.chi2,
        d.calibrated.chi2,
        d.calibrated.n,
        misfits.join(", "),
        drops.join(", "),
        trial.truth_gain.map_or(String::new(), |g| format!(", truth gains {g:.1}")),
        top.join(", ")
    )
}

/// The trials of `diagnose-bench` and their confusion matrix.
#[derive(Debug, Clone, Serialize)]
pub struct Bench {
    pub layout: Layout,
    pub scenarios: Vec<String>,
    pub noise_level: f64,
    pub seeds: u64,
    pub rows: Vec<Trial>,
    /// scenario -> outcome -> count.
    pub confusion: std::collections::BTreeMap<String, std::collections::BTreeMap<String, usize>>,
    pub correct: usize,
    pub wall_s: f64,
}

/// Run every scenario at seeds `1..=seeds` and noise level `noise`; `on_trial` sees each
/// trial as it finishes (with its wall time in s). Unknown scenario names are input errors.
pub fn bench(
    layout: Layout,
    scenarios_wanted: &[String],
    seeds: std::ops::RangeInclusive<u64>,
    noise: f64,
    mut on_trial: impl FnMut(&Trial, &Diagnosis, f64),
) -> Result<Bench> {
    let all = scenarios_of(layout);
    let chosen: Vec<String> = if scenarios_wanted.is_empty() {
        all.iter().map(|s| s.to_string()).collect()
    } else {
        scenarios_wanted.to_vec()
    };
    for s in &chosen {
        if !all.contains(&s.as_str()) {
            anyhow::bail!(crate::error::InputError(format!("--scenario {s}: expected one of {}", all.join(", "))));
        }
    }
    let t0 = std::time::Instant::now();
    let mut rows = Vec::new();
    for s in &chosen {
        for seed in seeds.clone() {
            let t = std::time::Instant::now();
            let (trial, d) = run_on(layout, s, seed, noise)?;
            on_trial(&trial, &d, t.elapsed().as_secs_f64());
            rows.push(trial);
        }
    }
    let mut confusion: std::collections::BTreeMap<String, std::collections::BTreeMap<String, usize>> =
        Default::default();
    for r in &rows {
        *confusion.entry(r.scenario.clone()).or_default().entry(r.outcome.clone()).or_default() += 1;
    }
    let correct = rows.iter().filter(|r| r.correct).count();
    Ok(Bench {
        layout,
        scenarios: chosen,
        noise_level: noise,
        seeds: seeds.clone().count() as u64,
        rows,
        confusion,
        correct,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

impl Bench {
    /// The confusion matrix as text: rows the hidden scenarios (expected outcome in brackets),
    /// columns what the diagnosis named.
    pub fn confusion_table(&self) -> String {
        use std::fmt::Write as _;
        let mut cols: Vec<String> = self.confusion.values().flat_map(|m| m.keys().cloned()).collect();
        cols.sort();
        cols.dedup();
        let labels: Vec<String> = self
            .scenarios
            .iter()
            .map(|s| {
                let want = match self.layout {
                    Layout::Full => expected(s).map(str::to_string),
                    Layout::Rig => setup_rig(s, 1).ok().map(|r| r.expected.join("+")).filter(|e| !e.is_empty()),
                };
                format!("{s} [{}]", want.unwrap_or_else(|| "no cause".into()))
            })
            .collect();
        let w0 = labels.iter().map(|l| l.len()).max().unwrap_or(8).max(19);
        let widths: Vec<usize> = cols.iter().map(|c| c.len().max(3)).collect();
        let mut t = format!("{:<w0$}", "scenario [expected]");
        for (c, w) in cols.iter().zip(&widths) {
            let _ = write!(t, "  {c:>w$}");
        }
        t.push('\n');
        for (s, label) in self.scenarios.iter().zip(&labels) {
            let _ = write!(t, "{label:<w0$}");
            for (c, w) in cols.iter().zip(&widths) {
                let _ = write!(t, "  {:>w$}", self.confusion.get(s).and_then(|m| m.get(c)).copied().unwrap_or(0));
            }
            t.push('\n');
        }
        t
    }
}
