//! Friction coefficient from joint-force time histories, by seed 000's method: `mu = f_x / f_z`
//! per sample, low-pass filtered at 5 Hz (zero phase), averaged per trend rather than over the
//! whole record, and only up to the onset of collisional vibration.
//!
//! Trends are found by binary segmentation of the filtered estimate (decimated to 100 Hz): a
//! stretch is split where the split removes the most squared deviation, if both parts last at
//! least [`MIN_TREND_S`] and their means differ by more than [`TREND_STEP`]. The onset is the
//! first contact loss lasting [`ONSET_HOLD_S`] (from `contact_loss`, or `contact_force_n <= 0`).
//!
//! The vibration that grows into the onset is left out as well: while the strip oscillates
//! strongly, the joint forces carry inertia and f_x / f_z swings far from the friction
//! coefficient (on a run whose contact is lost 0.5 s in, the last cycles read anything from
//! -2 to +100). The stretch used ends where the oscillation of f_z about its 5 Hz mean last
//! stayed below [`QUIET_AMPLITUDE`] of that mean (RMS over [`QUIET_WINDOW_S`]), so both filter
//! passes start from a steady value and a short pre-onset record still reads its friction.

use serde::Serialize;

use super::dataset::History;
use super::DiagnoseError;
use crate::signal::{butterworth4, filtfilt};

pub const FILTER_HZ: f64 = 5.0;
pub const MIN_TREND_S: f64 = 1.0;
/// Smallest change of the mean that makes a new trend.
pub const TREND_STEP: f64 = 0.03;
pub const ONSET_HOLD_S: f64 = 0.01;
/// Relative RMS oscillation of f_z about its low-passed mean above which the record is taken
/// as the growth into the onset (sensor noise of a few percent stays well below).
pub const QUIET_AMPLITUDE: f64 = 0.1;
/// Window of that RMS (about one flutter cycle).
pub const QUIET_WINDOW_S: f64 = 0.1;

#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Trend {
    pub t_start_s: f64,
    pub t_end_s: f64,
    pub mean: f64,
    pub std: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MuEstimate {
    /// Trends up to the onset (or the end of the record), in time order.
    pub trends: Vec<Trend>,
    /// Onset of collisional vibration, s (none without a contact signal or without loss).
    pub onset_s: Option<f64>,
    /// End of the stretch averaged, s: the onset (or the record's end) less the growth into it.
    pub used_until_s: f64,
    /// Whether the record had a contact signal to find an onset in.
    pub onset_checked: bool,
    /// The trend that runs into the onset (or the last one): the friction that drove the run.
    pub representative: f64,
    /// (t, filtered mu) up to the onset, decimated to 100 Hz, for plots.
    pub filtered: Vec<(f64, f64)>,
}

/// Estimate from a history with joint forces; `None` when it has none.
pub fn estimate(h: &History) -> Option<Result<MuEstimate, DiagnoseError>> {
    let (fx, fz) = h.joint_forces_n.as_ref()?;
    Some(estimate_from(&h.t_s, fx, fz, h.contact_loss.as_deref(), h.contact_force_n.as_deref()))
}

pub fn estimate_from(
    t: &[f64],
    fx: &[f64],
    fz: &[f64],
    contact_loss: Option<&[f64]>,
    contact_force: Option<&[f64]>,
) -> Result<MuEstimate, DiagnoseError> {
    let n = t.len();
    if n < 16 {
        return Err(DiagnoseError::Estimate(format!("{n} samples: too short to estimate a friction coefficient")));
    }
    let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
    let fs = 1.0 / dt;
    if fs < 4.0 * FILTER_HZ {
        return Err(DiagnoseError::Estimate(format!(
            "sampled at {fs:.1} Hz: expected at least {} Hz for the {FILTER_HZ} Hz filter",
            4.0 * FILTER_HZ
        )));
    }
    // Onset: the first loss held for ONSET_HOLD_S.
    let lost: Option<Vec<bool>> = contact_loss
        .map(|l| l.iter().map(|v| *v > 0.5).collect())
        .or_else(|| contact_force.map(|f| f.iter().map(|v| *v <= 0.0).collect()));
    let onset_idx = lost.as_ref().and_then(|l| onset(l, dt));
    let end = onset_idx.unwrap_or(n);
    if end < 16 {
        return Err(DiagnoseError::Estimate(format!(
            "contact is lost {:.3} s into the record: too little before the onset",
            t[end.min(n - 1)] - t[0]
        )));
    }
    // mu per sample where the normal force carries it (|f_z| above 5 % of its median).
    let mut mag: Vec<f64> = fz[..end].iter().map(|v| v.abs()).collect();
    mag.sort_by(f64::total_cmp);
    let floor = 0.05 * mag[mag.len() / 2];
    // Samples that carry a normal force: without a majority of them the ratio is noise (or,
    // with f_z = 0 throughout, a silent 0).
    let carried =
        fz[..end].iter().zip(&fx[..end]).filter(|(z, x)| z.abs() > floor && z.is_finite() && x.is_finite()).count();
    if floor.is_nan() || floor <= 0.0 || carried * 2 < end {
        return Err(DiagnoseError::Estimate(format!(
            "joint_fz_n carries no normal force before the onset ({carried} of {end} samples above 5 % of the median \
             |f_z| = {:.3e} N): no friction coefficient can be formed from f_x / f_z",
            mag[mag.len() / 2]
        )));
    }
    let end = quiet_end(&fz[..end], fs);
    let mut mu: Vec<f64> = Vec::with_capacity(end);
    let mut last = 0.0;
    for k in 0..end {
        if fz[k].abs() > floor && fz[k].is_finite() && fx[k].is_finite() {
            last = fx[k] / fz[k];
        }
        mu.push(last);
    }
    let filtered = filtfilt(&butterworth4(FILTER_HZ, fs), &mu);
    let step = ((0.01 / dt).round() as usize).max(1);
    let dec: Vec<(f64, f64)> = (0..end).step_by(step).map(|k| (t[k], filtered[k])).collect();
    let min_len = ((MIN_TREND_S / (step as f64 * dt)).round() as usize).max(2);
    let mut cuts = vec![0, dec.len()];
    split(&dec, 0, dec.len(), min_len, &mut cuts);
    cuts.sort_unstable();
    let trends: Vec<Trend> = cuts
        .windows(2)
        .map(|w| {
            let seg = &dec[w[0]..w[1]];
            let m = seg.iter().map(|p| p.1).sum::<f64>() / seg.len() as f64;
            let sd = (seg.iter().map(|p| (p.1 - m).powi(2)).sum::<f64>() / seg.len() as f64).sqrt();
            Trend { t_start_s: seg[0].0, t_end_s: seg[seg.len() - 1].0 + step as f64 * dt, mean: m, std: sd }
        })
        .collect();
    let representative = trends.last().map_or(f64::NAN, |t| t.mean);
    Ok(MuEstimate {
        trends,
        onset_s: onset_idx.map(|i| t[i]),
        used_until_s: t[end - 1] + dt,
        onset_checked: lost.is_some(),
        representative,
        filtered: dec,
    })
}

/// The end of `fz` without the growth into its end: the last sample (+1) where the running
/// RMS of f_z about its low-passed mean is within [`QUIET_AMPLITUDE`] of that mean; the whole
/// record when it ends quiet, or when no stretch of at least 16 samples is quiet (nothing to
/// leave out then: the estimate is what the record gives).
fn quiet_end(fz: &[f64], fs: f64) -> usize {
    let n = fz.len();
    let mean = filtfilt(&butterworth4(FILTER_HZ, fs), fz);
    let rel: Vec<f64> =
        fz.iter().zip(&mean).map(|(z, m)| if m.abs() > 0.0 { ((z - m) / m).powi(2) } else { f64::INFINITY }).collect();
    let half = ((QUIET_WINDOW_S * fs / 2.0).round() as usize).max(1);
    let mut prefix = vec![0.0; n + 1];
    for k in 0..n {
        prefix[k + 1] = prefix[k] + if rel[k].is_finite() { rel[k] } else { 1e9 };
    }
    let rms = |k: usize| {
        let (a, b) = (k.saturating_sub(half), (k + half + 1).min(n));
        ((prefix[b] - prefix[a]) / (b - a) as f64).sqrt()
    };
    match (0..n).rev().find(|&k| rms(k) <= QUIET_AMPLITUDE) {
        Some(k) if k + 1 >= 16 => k + 1,
        _ => n,
    }
}

/// Index of the first contact loss held for [`ONSET_HOLD_S`] in a record sampled every `dt` s.
pub fn onset(lost: &[bool], dt: f64) -> Option<usize> {
    let hold = ((ONSET_HOLD_S / dt).ceil() as usize).max(1);
    let mut run = 0;
    for (i, &x) in lost.iter().enumerate() {
        run = if x { run + 1 } else { 0 };
        if run >= hold {
            return Some(i + 1 - hold);
        }
    }
    None
}

/// Binary segmentation of `x[a..b]` into stretches of steady mean.
fn split(x: &[(f64, f64)], a: usize, b: usize, min_len: usize, cuts: &mut Vec<usize>) {
    if b - a < 2 * min_len {
        return;
    }
    let (mut s, mut s2) = (0.0, 0.0);
    for p in &x[a..b] {
        s += p.1;
        s2 += p.1 * p.1;
    }
    let total = s2 - s * s / (b - a) as f64;
    let (mut best, mut at) = (f64::INFINITY, 0);
    let (mut ls, mut ls2) = (0.0, 0.0);
    for (k, p) in x.iter().enumerate().take(b - 1).skip(a) {
        ls += p.1;
        ls2 += p.1 * p.1;
        let (nl, nr) = ((k + 1 - a) as f64, (b - k - 1) as f64);
        if (k + 1 - a) < min_len || (b - k - 1) < min_len {
            continue;
        }
        let (rs, rs2) = (s - ls, s2 - ls2);
        let sse = (ls2 - ls * ls / nl) + (rs2 - rs * rs / nr);
        if sse < best {
            best = sse;
            at = k + 1;
        }
    }
    if at == 0 || best >= total {
        return;
    }
    let mean = |r: std::ops::Range<usize>| x[r.clone()].iter().map(|p| p.1).sum::<f64>() / r.len() as f64;
    if (mean(a..at) - mean(at..b)).abs() <= TREND_STEP {
        return;
    }
    cuts.push(at);
    split(x, a, at, min_len, cuts);
    split(x, at, b, min_len, cuts);
}

/// The friction estimates of some histories written out: `mu.json` and one `mu-N.png` per
/// history with joint forces (when `out` is given). Histories without joint forces are
/// skipped (named in `skipped`); none with them is an input error.
pub struct MuReport<'a> {
    pub results: Vec<(&'a History, MuEstimate)>,
    pub skipped: Vec<String>,
    pub meta: serde_json::Value,
}

pub fn write_estimates<'a>(histories: &'a [History], out: Option<&std::path::Path>) -> anyhow::Result<MuReport<'a>> {
    use crate::error::InputError;
    use crate::io::{write_atomic, write_json};
    use crate::render::{self, Figure, Panel, Series, BLUE, RED};
    use serde_json::json;
    let mut results = Vec::new();
    let mut skipped = Vec::new();
    for h in histories {
        match estimate(h) {
            None => skipped.push(h.file.clone()),
            Some(Err(e)) => return Err(InputError(format!("{}: {e}", h.file)).into()),
            Some(Ok(m)) => results.push((h, m)),
        }
    }
    if results.is_empty() {
        return Err(
            InputError("no time history with joint forces (joint_fx_n, joint_fz_n) to estimate from".into()).into()
        );
    }
    let report: Vec<serde_json::Value> = results
        .iter()
        .map(|(h, m)| {
            json!({
                "file": h.file,
                "direction": h.direction,
                "speed_m_per_s": h.speed_m_per_s,
                "representative_mu": m.representative,
                "onset_s": m.onset_s,
                "used_until_s": m.used_until_s,
                "onset_checked": m.onset_checked,
                "trends": m.trends,
            })
        })
        .collect();
    let meta = json!({
        "pantoscope_version": crate::VERSION,
        "command": "mu-estimate",
        "method": format!("mu = f_x / f_z, {} Hz zero-phase low-pass, per trend (>= {} s, steps > {}), up to the onset less the growth into it (f_z oscillating by more than {} of its mean)", FILTER_HZ, MIN_TREND_S, TREND_STEP, QUIET_AMPLITUDE),
        "histories": report,
    });
    if let Some(out) = out {
        let set = crate::io::OutputSet::begin(out)?;
        let out = set.dir();
        for (i, (h, m)) in results.iter().enumerate() {
            let trends: Vec<Series> = m
                .trends
                .iter()
                .map(|t| Series {
                    label: None,
                    points: vec![(t.t_start_s, t.mean), (t.t_end_s, t.mean)],
                    color: RED,
                    width: 3,
                })
                .collect();
            let mut series = vec![Series {
                label: Some(format!("f_x / f_z, {} Hz", FILTER_HZ)),
                points: m.filtered.clone(),
                color: BLUE,
                width: 1,
            }];
            series.extend(trends);
            let fig = Figure {
                title: format!(
                    "{}: friction coefficient per trend (representative {:.3})",
                    crate::render::file_name(&h.file),
                    m.representative
                ),
                width: 1000,
                height: 450,
                panels: vec![Panel {
                    title: match m.onset_s {
                        Some(t) => format!(
                            "up to {:.3} s: the onset of collisional vibration at {t:.3} s less the growth into it",
                            m.used_until_s
                        ),
                        None if m.onset_checked => "no contact loss: the whole record".into(),
                        None => "no contact signal: the whole record (onset not checked)".into(),
                    },
                    x_label: "time [s]".into(),
                    y_label: "mu = f_x/f_z [-]".into(),
                    series,
                    ..Default::default()
                }],
            };
            write_atomic(&out.join(format!("mu-{i}.png")), &render::render_png(&fig)?)?;
        }
        write_json(&out.join("mu.json"), &meta)?;
        set.commit()?;
    }
    Ok(MuReport { results, skipped, meta })
}
