//! Replay of a dataset's linear experiments with a model: what the model gets wrong.
//!
//! - FRF: the model's response at the measured frequencies (the test's condition and quantity),
//!   the residual in dB (rms and per point), and the resonance peaks matched between the two:
//!   a measured peak with no model peak within [`PEAK_MATCH`] (relative) or inside either
//!   peak's 3 dB band is *missing*, a model peak with no measured one is *extra*, a matched pair
//!   more than [`PEAK_SHIFT`] apart, the model's outside the measured peak's 3 dB band, is
//!   *shifted*.
//! - Stability campaign: each point's predicted stability (the model's least-stable mode at the
//!   point's mu and conditions), misclassified points, and the KB boundary offset along mu: the
//!   model's boundary minus the observed onset (midway between the strongest stable and the
//!   weakest unstable KB point).
//! - Time history: the model run under the history's stated conditions, as the diagnosis fits
//!   it (its friction: stated, else estimated from its joint forces; its speed; its excitation),
//!   and both records' contact-loss fraction, frequency and force scatter over the last third,
//!   and first contact loss.

use num_complex::Complex64;
use serde::Serialize;

use super::dataset::{Campaign, Condition, Frf, Quantity};
use super::DiagnoseError;
use crate::linear::frf::{find_peaks, frf_between, FrfConfig, FrfPoint, Peak};
use crate::linear::{self, boundary, Side};
use crate::model::ParamError;
use crate::model::{Model, System};

/// Peaks further apart than this (relative) are different peaks.
pub const PEAK_MATCH: f64 = 0.15;
/// Matched peaks further apart than this (relative) are reported as shifted.
pub const PEAK_SHIFT: f64 = 0.03;
/// Smallest peak prominence, dB; with a known FRF noise sigma (dB) the threshold is
/// `max(PEAK_PROMINENCE_DB, 6 sigma)`, so noise wiggles are not read as resonances.
pub const PEAK_PROMINENCE_DB: f64 = 1.5;

#[derive(Debug, Clone, Serialize)]
pub struct PeakMatch {
    pub measured_hz: Option<f64>,
    pub model_hz: Option<f64>,
    /// "matched", "shifted", "missing" (in the model) or "extra" (in the model).
    pub verdict: &'static str,
}

#[derive(Debug, Clone, Serialize)]
pub struct FrfReplay {
    pub file: String,
    /// What the FRF measures (its unit).
    pub quantity: crate::diagnose::dataset::Quantity,
    pub rms_db: f64,
    pub max_abs_db: f64,
    /// (frequency Hz, measured |H|, model |H|, residual dB).
    pub points: Vec<(f64, f64, f64, f64)>,
    pub peaks: Vec<PeakMatch>,
    /// The measured magnitude's noise, standard deviation in dB, as the dataset states it
    /// (`[noise] frf_db`; `None`: not stated).
    pub noise_db: Option<f64>,
}

fn as_points(freq: &[f64], h: &[Complex64]) -> Vec<FrfPoint> {
    freq.iter()
        .zip(h)
        .map(|(&f, &v)| FrfPoint { frequency_hz: f, value: v, magnitude: v.norm(), phase_deg: v.arg().to_degrees() })
        .collect()
}

/// Accelerance converted to the test's quantity.
fn convert(q: Quantity, f: f64, acc: Complex64) -> Complex64 {
    let iw = Complex64::new(0.0, 2.0 * std::f64::consts::PI * f);
    match q {
        Quantity::Accelerance => acc,
        Quantity::Mobility => acc / iw,
        Quantity::Receptance => acc / (iw * iw),
    }
}

/// The system and FRF configuration of an excitation test. A contact test presses the strip
/// against a wire at rest: contact linearised, no sliding, so no friction (mu = 0 whatever the
/// preset says).
pub fn test_system(model: &Model, condition: Condition) -> Result<(System, FrfConfig), DiagnoseError> {
    let (sys, config) = match condition {
        Condition::Free => (model.system(), FrfConfig::Free),
        Condition::Contact => (model.with("mu", 0.0)?.system(), FrfConfig::InContact),
    };
    Ok((sys?, config))
}

/// The model's response at the test's frequencies, locations, condition and quantity.
pub fn model_frf(model: &Model, test: &Frf) -> Result<Vec<Complex64>, DiagnoseError> {
    let (sys, config) = test_system(model, test.condition)?;
    let acc = frf_between(&sys, config, &test.input.row(&sys), &test.output.row(&sys), &test.frequency_hz)?;
    Ok(acc.iter().map(|p| convert(test.quantity, p.frequency_hz, p.value)).collect())
}

pub fn replay_frf(model: &Model, test: &Frf, noise_db: Option<f64>) -> Result<FrfReplay, DiagnoseError> {
    let prominence = PEAK_PROMINENCE_DB.max(6.0 * noise_db.unwrap_or(0.0));
    let model_h = model_frf(model, test)?;
    let points: Vec<(f64, f64, f64, f64)> = test
        .frequency_hz
        .iter()
        .zip(&test.response)
        .zip(&model_h)
        .map(|((&f, m), h)| (f, m.norm(), h.norm(), 20.0 * (m.norm() / h.norm()).log10()))
        .collect();
    let n = points.len() as f64;
    let rms_db = (points.iter().map(|p| p.3 * p.3).sum::<f64>() / n).sqrt();
    let max_abs_db = points.iter().map(|p| p.3.abs()).fold(0.0, f64::max);
    // Peaks of the measured curve are found on its 5-point running mean in dB when noise is
    // stated: a broad resonance under 0.5 dB of noise otherwise peaks wherever the noise does.
    let smoothed: Vec<Complex64> = if noise_db.unwrap_or(0.0) > 0.0 {
        let db: Vec<f64> = test.response.iter().map(|h| h.norm().log10()).collect();
        (0..db.len())
            .map(|i| {
                let (a, b) = (i.saturating_sub(2), (i + 3).min(db.len()));
                Complex64::new(10f64.powf(db[a..b].iter().sum::<f64>() / (b - a) as f64), 0.0)
            })
            .collect()
    } else {
        test.response.clone()
    };
    let measured = find_peaks(&as_points(&test.frequency_hz, &smoothed), prominence);
    let modelled = find_peaks(&as_points(&test.frequency_hz, &model_h), prominence);
    let bands = |h: &[Complex64], peaks: &[Peak]| -> Vec<(f64, f64)> {
        peaks.iter().map(|p| band(&test.frequency_hz, h, p.frequency_hz)).collect()
    };
    let (mb, db) = (bands(&smoothed, &measured), bands(&model_h, &modelled));
    Ok(FrfReplay {
        file: test.file.clone(),
        quantity: test.quantity,
        rms_db,
        max_abs_db,
        points,
        peaks: match_peaks(&measured, &mb, &modelled, &db),
        noise_db,
    })
}

/// The frequency band around a peak where the curve stays within 3 dB of it: a broad, low-Q
/// resonance is located only that well, under noise.
fn band(freq: &[f64], h: &[Complex64], f_peak: f64) -> (f64, f64) {
    let i =
        freq.iter().enumerate().min_by(|a, b| (a.1 - f_peak).abs().total_cmp(&(b.1 - f_peak).abs())).map_or(0, |x| x.0);
    let top = 20.0 * h[i].norm().log10();
    let within = |k: usize| 20.0 * h[k].norm().log10() >= top - 3.0;
    let (mut lo, mut hi) = (i, i);
    while lo > 0 && within(lo - 1) {
        lo -= 1;
    }
    while hi + 1 < freq.len() && within(hi + 1) {
        hi += 1;
    }
    (freq[lo], freq[hi])
}

/// Greedy nearest matching in log frequency, each peak used once; two peaks match when they
/// are within [`PEAK_MATCH`] or either lies inside the other's 3 dB band.
fn match_peaks(measured: &[Peak], m_band: &[(f64, f64)], modelled: &[Peak], d_band: &[(f64, f64)]) -> Vec<PeakMatch> {
    let inside = |f: f64, b: (f64, f64)| f >= b.0 && f <= b.1;
    let mut used = vec![false; modelled.len()];
    let mut out = Vec::new();
    for (j, m) in measured.iter().enumerate() {
        let best = modelled
            .iter()
            .enumerate()
            .filter(|(i, _)| !used[*i])
            .map(|(i, p)| (i, (p.frequency_hz / m.frequency_hz).ln().abs()))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match best {
            Some((i, d))
                if d <= (1.0 + PEAK_MATCH).ln()
                    || inside(modelled[i].frequency_hz, m_band[j])
                    || inside(m.frequency_hz, d_band[i]) =>
            {
                used[i] = true;
                // A shift inside the measured peak's 3 dB band is below what the test resolves.
                let shifted = d > (1.0 + PEAK_SHIFT).ln() && !inside(modelled[i].frequency_hz, m_band[j]);
                let verdict = if shifted { "shifted" } else { "matched" };
                out.push(PeakMatch {
                    measured_hz: Some(m.frequency_hz),
                    model_hz: Some(modelled[i].frequency_hz),
                    verdict,
                });
            }
            _ => out.push(PeakMatch { measured_hz: Some(m.frequency_hz), model_hz: None, verdict: "missing" }),
        }
    }
    for (_, p) in modelled.iter().enumerate().filter(|(i, _)| !used[*i]) {
        out.push(PeakMatch { measured_hz: None, model_hz: Some(p.frequency_hz), verdict: "extra" });
    }
    out.sort_by(|a, b| {
        let f = |p: &PeakMatch| p.measured_hz.or(p.model_hz).unwrap_or(0.0);
        f(a).total_cmp(&f(b))
    });
    out
}

#[derive(Debug, Clone, Serialize)]
pub struct PointReplay {
    pub line: usize,
    /// Index of the point's set of conditions in [`CampaignReplay::conditions`].
    pub condition: usize,
    pub mu: f64,
    pub observed_unstable: bool,
    pub predicted_unstable: bool,
    pub growth_rate_per_s: f64,
    pub observed_hz: Option<f64>,
    pub predicted_hz: f64,
}

/// The KB boundary of one set of campaign conditions (the points sharing them).
#[derive(Debug, Clone, Serialize)]
pub struct ConditionReplay {
    /// The conditions (key, value); empty where the campaign varies only mu.
    pub conditions: Vec<(String, f64)>,
    /// Observed KB onset (midway between the strongest stable and weakest unstable KB point).
    pub observed_kb_onset: Option<f64>,
    /// The model's KB boundary at these conditions.
    pub model_kb_boundary: Option<f64>,
    /// model - observed, along mu.
    pub kb_offset: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct CampaignReplay {
    pub file: String,
    pub points: Vec<PointReplay>,
    pub misclassified: usize,
    /// One entry per distinct set of conditions, in order of first appearance.
    pub conditions: Vec<ConditionReplay>,
}

impl CampaignReplay {
    /// Mean |KB offset| over the condition sets where both boundaries exist.
    pub fn mean_abs_kb_offset(&self) -> Option<f64> {
        let v: Vec<f64> = self.conditions.iter().filter_map(|c| c.kb_offset).map(f64::abs).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    }
}

/// Midway between the strongest observed-stable and the weakest observed-unstable KB point.
fn observed_onset(kb: impl Iterator<Item = (f64, bool)> + Clone) -> Option<f64> {
    let strongest_stable = kb.clone().filter(|p| !p.1).map(|p| p.0).reduce(f64::min);
    let weakest_unstable = kb.filter(|p| p.1).map(|p| p.0).reduce(f64::max);
    match (strongest_stable, weakest_unstable) {
        (Some(s), Some(u)) => Some(0.5 * (s + u)),
        (None, Some(u)) => Some(u),
        _ => None,
    }
}

/// The model at a campaign's conditions (key, value), each checked like a preset value.
pub fn with_conditions(model: &Model, conditions: &[(String, f64)]) -> Result<Model, ParamError> {
    let mut m = model.clone();
    for (k, v) in conditions {
        m.params.set(k, *v)?;
    }
    Ok(m)
}

/// Conditions as a report shows them: `speed_m_per_s = 0.3, a_mm = 10`; empty when none.
pub fn conditions_label(conditions: &[(String, f64)]) -> String {
    conditions.iter().map(|(k, v)| format!("{k} = {v}")).collect::<Vec<_>>().join(", ")
}

pub fn replay_campaign(model: &Model, c: &Campaign) -> Result<CampaignReplay, DiagnoseError> {
    let mut sets: Vec<Vec<(String, f64)>> = Vec::new();
    for p in &c.points {
        if !sets.contains(&p.conditions) {
            sets.push(p.conditions.clone());
        }
    }
    let mut points = Vec::new();
    for p in &c.points {
        let m = with_conditions(&model.with("mu", p.mu)?, &p.conditions)?;
        let modes = linear::modes(&m.system()?)?;
        let least = modes.least_stable();
        points.push(PointReplay {
            line: p.line,
            condition: sets.iter().position(|s| *s == p.conditions).expect("every point's set is listed"),
            mu: p.mu,
            observed_unstable: p.unstable,
            predicted_unstable: least.lambda.re > 0.0,
            growth_rate_per_s: least.lambda.re,
            observed_hz: p.frequency_hz,
            predicted_hz: least.frequency_hz(),
        });
    }
    let misclassified = points.iter().filter(|p| p.observed_unstable != p.predicted_unstable).count();
    let mut conditions = Vec::new();
    for set in sets {
        let kb = c.points.iter().filter(|p| p.conditions == set && p.mu < 0.0).map(|p| (p.mu, p.unstable));
        let observed_kb_onset = observed_onset(kb);
        let at = with_conditions(model, &set)?;
        let model_kb_boundary = boundary(&at, Side::Kb, Default::default())?.mu();
        let kb_offset = match (model_kb_boundary, observed_kb_onset) {
            (Some(m), Some(o)) => Some(m - o),
            _ => None,
        };
        conditions.push(ConditionReplay { conditions: set, observed_kb_onset, model_kb_boundary, kb_offset });
    }
    Ok(CampaignReplay { file: c.file.clone(), points, misclassified, conditions })
}

/// What a time history shows over its last third (the protocol's evaluation window).
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct HistoryFeatures {
    pub contact_loss_fraction: f64,
    /// The largest spectral peak of the contact force between 1 and 40 Hz (Hann window, mean
    /// removed): impacts of collisional vibration make the force cross its mean several times
    /// a cycle, so crossings would count bounces, not cycles. NaN when the force does not vary
    /// beyond its sensor noise (std below 3 sigma of the stated force noise, or 0.01 N): the
    /// peak of pure noise is no vibration frequency.
    pub frequency_hz: f64,
    pub force_std_n: f64,
    /// First contact loss held 10 ms, s (NaN if none).
    pub first_loss_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct HistoryReplay {
    pub file: String,
    /// The friction the model ran at, and where it came from.
    pub mu: f64,
    pub mu_source: &'static str,
    pub measured: HistoryFeatures,
    pub model: HistoryFeatures,
    /// (t, measured force, model force) over the last second, for the overlay.
    pub overlay: Vec<(f64, f64, f64)>,
}

/// Features of a force record (`lost[k]`: contact lost at sample k) whose sensor noise has
/// standard deviation `noise_n`.
pub fn features(t: &[f64], force: &[f64], lost: &[bool], noise_n: f64) -> HistoryFeatures {
    let n = t.len();
    let a = 2 * n / 3;
    let (tw, fw) = (&t[a..], &force[a..]);
    let m = fw.iter().sum::<f64>() / fw.len() as f64;
    let sd = (fw.iter().map(|f| (f - m).powi(2)).sum::<f64>() / fw.len() as f64).sqrt();
    let loss = lost[a..].iter().filter(|l| **l).count() as f64 / (n - a) as f64;
    let frequency_hz =
        if sd >= (3.0 * noise_n).max(0.01) { super::features::dominant_frequency(tw, fw, 1.0, 40.0) } else { f64::NAN };
    let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
    let first = super::mu::onset(lost, dt).map_or(f64::NAN, |k| t[k]);
    HistoryFeatures { contact_loss_fraction: loss, frequency_hz, force_std_n: sd, first_loss_s: first }
}

/// Run the model under the history's stated conditions, as the diagnosis fits it (its friction
/// as [`super::runs::friction_of`] takes it, its speed, its excitation: a wire dip, a release,
/// else the standard protocol), sampled like the record (at most 1 ms apart, 1-30 s long), and
/// compare what both show. `force_noise_n`: the dataset's stated force-sensor noise (standard
/// deviation, N), if any.
pub fn replay_history(
    model: &Model,
    h: &super::dataset::History,
    force_noise_n: Option<f64>,
) -> Result<Option<HistoryReplay>, DiagnoseError> {
    let Some(force) = h.contact_force_n.as_ref() else { return Ok(None) };
    // A record too short to read compares NaN with the model's numbers: no replay of it.
    super::runs::readable(h).map_err(|why| DiagnoseError::Incomparable(format!("{}: {why}", h.file)))?;
    let lost: Vec<bool> = match &h.contact_loss {
        Some(l) => l.iter().map(|v| *v > 0.5).collect(),
        None => force.iter().map(|f| *f <= 0.0).collect(),
    };
    let (mu, _, mu_source) = super::runs::friction_of(h, model, 0.0);
    let length = (h.t_s[h.t_s.len() - 1] - h.t_s[0]).clamp(1.0, 30.0);
    let dt = h.dt();
    let sample_dt = if dt.is_finite() && dt > 0.0 { dt.min(1e-3) } else { 1e-3 };
    let samples = (length / sample_dt).round() as usize;
    let (tm, run) = super::runs::record_run(
        model,
        mu.clamp(-5.0, 5.0),
        h.speed_m_per_s,
        h.excitation,
        sample_dt,
        samples,
        h.accelerometer,
    )?;
    let fm = run.contact_force_n;
    let lm = run.lost;
    let measured = features(&h.t_s, force, &lost, force_noise_n.unwrap_or(0.0));
    let modelled = features(&tm, &fm, &lm, 0.0);
    let t_last = h.t_s[h.t_s.len() - 1];
    let overlay = h
        .t_s
        .iter()
        .zip(force)
        .filter(|(t, _)| **t >= t_last - 1.0)
        .map(|(t, f)| {
            // The model's sample j lies at (j + 1) sample_dt after the record's start.
            let k = (((t - h.t_s[0]) / sample_dt).round() as usize).saturating_sub(1);
            (*t, *f, fm.get(k.min(fm.len().saturating_sub(1))).copied().unwrap_or(f64::NAN))
        })
        .collect();
    Ok(Some(HistoryReplay { file: h.file.clone(), mu, mu_source, measured, model: modelled, overlay }))
}
