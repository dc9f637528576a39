//! Hidden-effect trials: synthesise a dataset from a known model, diagnose it against a
//! baseline and check what the diagnosis names. The tests and `pantoscope diagnose-bench` (the
//! confusion matrix) run the same trials.
//!
//! Scenarios, all on the reference model `frame-flutter`:
//! - one per catalogue effect: the baseline is the reference with the effect absent
//!   ([`effects::remove`]), the data come from the reference with the effect at a strength
//!   drawn from the effect's range (log-uniform for log-scale effects), seeded;
//! - `double-mass`: the double-mass baseline against data from `frame-flutter` (the seed's
//!   story: it lacks the elastic frame);
//! - `null`: the reference against its own data;
//! - `mis-set`: the reference with its head suspension k_h mis-set by 10-20 % (either way)
//!   against the reference's data: calibration must absorb it;
//! - `outside`: data from the reference with a linkage slope kappa of +0.1 instead of -0.1 (a
//!   geometry error, in no catalogue entry), diagnosed against the reference.

use anyhow::Result;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::dataset;
use super::diagnosis::{diagnose, Diagnosis, Options, Verdict};
use super::effects::{self, CATALOGUE};
use super::objective::Objective;
use super::synth;
use crate::model::{preset, Model};

/// Scenario names: the catalogue's effects, then the special cases.
pub fn scenarios() -> Vec<&'static str> {
    CATALOGUE.iter().map(|e| e.name).chain(["double-mass", "null", "mis-set", "outside"]).collect()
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
            let mut v = effects::scale(e.range.0, e.range.1, e.log, t);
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
    let outcome = match d.verdict {
        Verdict::Cause => d.named[0].to_string(),
        Verdict::Partial => format!("partial:{}", d.named[0]),
        Verdict::Ambiguous => "ambiguous".into(),
        Verdict::NothingMissing => "nothing".into(),
        Verdict::Unexplained => "unexplained".into(),
    };
    let correct = match expected(scenario) {
        Some(e) => d.verdict == Verdict::Cause && d.named[0] == e,
        None => d.verdict != Verdict::Cause,
    };
    let fitted = effects::find(scenario).and_then(|e| {
        let c = d.candidates.iter().find(|c| c.effect == e.name)?;
        let p = c.fitted.as_ref()?.params.iter().find(|p| p.key == e.param)?;
        Some((p.value, p.std))
    });
    let trial = Trial {
        scenario: scenario.into(),
        seed,
        strength,
        fitted,
        verdict: d.verdict,
        named: d.named.clone(),
        outcome,
        correct,
    };
    Ok((trial, d))
}

/// One line of `diagnose-bench` for a finished trial: hidden and fitted strength, outcome and
/// the three best candidates.
pub fn trial_line(trial: &Trial, d: &Diagnosis, seconds: f64) -> String {
    let mut ranked: Vec<_> = d.candidates.iter().filter(|c| c.fitted.is_some()).collect();
    ranked.sort_by(|x, y| y.gain_aicc.total_cmp(&x.gain_aicc));
    let top: Vec<String> = ranked.iter().take(3).map(|c| format!("{} {:.1}", c.effect, c.gain_aicc)).collect();
    format!(
        "{:<18} seed {:>3} hidden {:>11} fitted {:>24} -> {:<26} {} ({:.1} s) chi2 {:.0} -> {:.0} calibrated, n {} [{}]",
        trial.scenario,
        trial.seed,
        trial.strength.map_or("-".into(), |v| format!("{v:.4e}")),
        trial.fitted.map_or("-".into(), |(v, sd)| format!("{v:.4e} +- {sd:.1e}")),
        trial.outcome,
        if trial.correct { "ok" } else { "WRONG" },
        seconds,
        d.baseline.chi2,
        d.calibrated.chi2,
        d.calibrated.n,
        top.join(", ")
    )
}

/// The trials of `diagnose-bench` and their confusion matrix.
#[derive(Debug, Clone, Serialize)]
pub struct Bench {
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
    scenarios_wanted: &[String],
    seeds: u64,
    noise: f64,
    mut on_trial: impl FnMut(&Trial, &Diagnosis, f64),
) -> Result<Bench> {
    let all = scenarios();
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
        for seed in 1..=seeds {
            let t = std::time::Instant::now();
            let (trial, d) = run(s, seed, noise)?;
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
        scenarios: chosen,
        noise_level: noise,
        seeds,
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
        let labels: Vec<String> =
            self.scenarios.iter().map(|s| format!("{s} [{}]", expected(s).unwrap_or("no cause"))).collect();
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
