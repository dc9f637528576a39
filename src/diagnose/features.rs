//! Time-history features a fit can use: smooth, noise-aware summaries of a run, computed by
//! the same code from a measured record and from a modelled one, so both sides are read the
//! same way.
//!
//! Over the evaluation window (the record's last third, as the run protocol's):
//! - `loss_fraction`: the share of samples without contact;
//! - `force_rms_n`: the contact force's standard deviation about its window mean, less the
//!   sensor noise (`sqrt(max(var - sigma_n^2, 0))`);
//! - `frequency_hz`: the contact force's dominant frequency (1-40 Hz), only where the force
//!   vibrates beyond its noise;
//! - `joint_ratio`: the mean joint-force ratio `sum f_x / sum f_z` (the friction the joint
//!   transducers see while the run vibrates, inertia included);
//! - `accel_x_rms` (where the accelerometer noise is stated): the strip's horizontal acceleration RMS less the accelerometer noise (the
//!   frame's flutter moves the head along the travel: a motion the contact force hardly shows);
//! - `accel_z_rms`: the vertical one, only where no contact force is recorded (with a force
//!   record it repeats the force's evidence through the head's mass, and would count it twice).
//!
//! After a stated excitation (a wire dip, a release), over 50 ms windows until the transient
//! sinks into the noise, the first contact loss, or one second:
//! - `transient_rate_per_s`: the slope of ln(RMS of the force deviation) (negative: decays).
//!   The modelled run is read over the measured run's windows.
//!
//! Uncertainties of the measured values are blocked: the window is cut into
//! [`BLOCKS`] blocks, the feature computed on each, and the standard error of their mean taken
//! (a vibrating record's samples are far from independent, so a binomial error on the
//! contact-loss count would be ten times too small), with floors that keep a noiseless record
//! from weighting a feature infinitely.

use serde::Serialize;

/// Blocks of the evaluation window for the blocked uncertainty.
pub const BLOCKS: usize = 6;
/// Window of the transient envelope, s.
pub const TRANSIENT_WINDOW_S: f64 = 0.05;
/// Longest stretch a transient rate is read over after the excitation, s.
pub const TRANSIENT_SPAN_S: f64 = 1.0;
/// Fewest envelope windows a transient rate is fitted over.
pub const MIN_TRANSIENT_WINDOWS: usize = 4;

/// Floors of the measured uncertainties.
/// A spectral peak read off a window of T s (bins 1/T apart, refined by a parabola) is good to
/// about this over T, Hz: the reading's own uncertainty, beside the sensor's.
pub const FREQUENCY_READING_HZ_S: f64 = 0.3;
const LOSS_SIGMA_FLOOR: f64 = 0.02;
const RMS_SIGMA_FLOOR_N: f64 = 0.1;
const RMS_SIGMA_REL: f64 = 0.03;
const RATIO_SIGMA_FLOOR: f64 = 0.005;
const RATE_SIGMA_FLOOR: f64 = 0.2;
const ACCEL_SIGMA_FLOOR_M_PER_S2: f64 = 0.01;

/// Which feature.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    LossFraction,
    ForceRms,
    Frequency,
    TransientRate,
    JointRatio,
    AccelXRms,
    AccelZRms,
}

impl Kind {
    pub fn label(self) -> &'static str {
        match self {
            Kind::LossFraction => "contact-loss fraction [-]",
            Kind::ForceRms => "contact-force RMS [N]",
            Kind::Frequency => "vibration frequency [Hz]",
            Kind::TransientRate => "transient growth rate [1/s]",
            Kind::JointRatio => "mean joint-force ratio f_x/f_z [-]",
            Kind::AccelXRms => "horizontal strip acceleration RMS [m/s²]",
            Kind::AccelZRms => "vertical strip acceleration RMS [m/s²]",
        }
    }
}

/// One run's record: times relative to its start (uniform), and the signals it has.
#[derive(Debug, Clone, Copy)]
pub struct Record<'a> {
    pub t_s: &'a [f64],
    pub force_n: Option<&'a [f64]>,
    pub lost: Option<&'a [bool]>,
    pub joint: Option<(&'a [f64], &'a [f64])>,
    /// Strip accelerations at the contact point, vertical and horizontal, m/s^2.
    pub accel_z: Option<&'a [f64]>,
    pub accel_x: Option<&'a [f64]>,
}

/// The sensor noise a record was measured with (1 sigma).
#[derive(Debug, Clone, Copy, Default)]
pub struct Sensors {
    pub force_n: f64,
    /// Accelerometer noise; the acceleration features are read only where it is stated (their
    /// RMS is taken less it, and a rig's accelerometers are far noisier than its load cells).
    pub accel_m_per_s2: Option<f64>,
    /// The stated scatter of a vibration frequency, Hz.
    pub frequency_hz: f64,
}

/// A measured feature: its value, 1-sigma uncertainty, and for a transient rate the stretch it
/// was read over (s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Measured {
    pub kind: Kind,
    pub value: f64,
    pub sigma: f64,
    pub span_s: Option<(f64, f64)>,
}

fn window_start(t: &[f64]) -> usize {
    2 * t.len() / 3
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len().max(1) as f64
}

fn var(x: &[f64]) -> f64 {
    let m = mean(x);
    x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / x.len().max(1) as f64
}

/// The blocked standard error of `f` over [`BLOCKS`] blocks of `range`.
fn blocked(range: std::ops::Range<usize>, f: impl Fn(std::ops::Range<usize>) -> f64) -> f64 {
    let n = range.len();
    let b = n / BLOCKS;
    if b < 2 {
        return f64::NAN;
    }
    let vals: Vec<f64> = (0..BLOCKS).map(|i| f(range.start + i * b..range.start + (i + 1) * b)).collect();
    (var(&vals) * BLOCKS as f64 / (BLOCKS - 1) as f64 / BLOCKS as f64).sqrt()
}

fn loss_fraction(lost: &[bool]) -> f64 {
    lost.iter().filter(|l| **l).count() as f64 / lost.len().max(1) as f64
}

/// The RMS of `x` about its mean, less a white sensor noise of `noise` (1 sigma).
fn rms_less_noise(x: &[f64], noise: f64) -> f64 {
    (var(x) - noise * noise).max(0.0).sqrt()
}

fn joint_ratio(fx: &[f64], fz: &[f64]) -> f64 {
    let z: f64 = fz.iter().sum();
    if z == 0.0 {
        f64::NAN
    } else {
        fx.iter().sum::<f64>() / z
    }
}

/// Whether a force record vibrates beyond its noise over the window: RMS above 3 noise sigmas
/// (and above 0.05 N, for a noiseless record).
fn vibrates(rms: f64, noise_n: f64) -> bool {
    rms > (3.0 * noise_n).max(0.05)
}

/// Frequency of the largest spectral bin of `x` in `[f_lo, f_hi]` (Hann window, mean removed),
/// refined by a parabola.
pub fn dominant_frequency(t: &[f64], x: &[f64], f_lo: f64, f_hi: f64) -> f64 {
    let n = x.len();
    if n < 16 {
        return f64::NAN;
    }
    let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
    let spec = crate::signal::amplitude_spectrum(x, dt);
    let inside: Vec<usize> =
        (1..spec.len().saturating_sub(1)).filter(|&k| (f_lo..=f_hi).contains(&spec[k].0)).collect();
    let Some(&k) = inside.iter().max_by(|a, b| spec[**a].1.total_cmp(&spec[**b].1)) else { return f64::NAN };
    let (y0, y1, y2) = (spec[k - 1].1, spec[k].1, spec[k + 1].1);
    let den = y0 - 2.0 * y1 + y2;
    let shift = if den.abs() > 0.0 { (0.5 * (y0 - y2) / den).clamp(-0.5, 0.5) } else { 0.0 };
    spec[k].0 + shift * (spec[1].0 - spec[0].0)
}

/// Envelope windows of the force deviation from `reference` between `from_s` and `to_s`:
/// (window centre s, noise-corrected RMS N).
fn envelope(t: &[f64], f: &[f64], reference: f64, noise_n: f64, from_s: f64, to_s: f64) -> Vec<(f64, f64)> {
    let dt = if t.len() > 1 { t[1] - t[0] } else { return Vec::new() };
    let per = ((TRANSIENT_WINDOW_S / dt).round() as usize).max(2);
    let start = t.partition_point(|x| *x < from_s);
    let mut out = Vec::new();
    let mut a = start;
    while a + per <= t.len() && t[a + per - 1] <= to_s + 0.5 * dt {
        let ms = f[a..a + per].iter().map(|v| (v - reference).powi(2)).sum::<f64>() / per as f64;
        out.push((0.5 * (t[a] + t[a + per - 1]), (ms - noise_n * noise_n).max(0.0).sqrt()));
        a += per;
    }
    out
}

/// Slope of ln(envelope) over time by least squares, with its standard error.
fn log_slope(env: &[(f64, f64)]) -> Option<(f64, f64)> {
    let pts: Vec<(f64, f64)> = env.iter().filter(|p| p.1 > 0.0).map(|p| (p.0, p.1.ln())).collect();
    if pts.len() < MIN_TRANSIENT_WINDOWS {
        return None;
    }
    let n = pts.len() as f64;
    let (mt, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let stt: f64 = pts.iter().map(|p| (p.0 - mt).powi(2)).sum();
    if stt <= 0.0 {
        return None;
    }
    let slope = pts.iter().map(|p| (p.0 - mt) * (p.1 - my)).sum::<f64>() / stt;
    let res: f64 = pts.iter().map(|p| (p.1 - my - slope * (p.0 - mt)).powi(2)).sum();
    let se = (res / (n - 2.0).max(1.0) / stt).sqrt();
    Some((slope, se))
}

/// An RMS feature of the window `a..` of `x` with its blocked uncertainty: the sampling error
/// of a variance of pure noise (`sigma^2 sqrt(2/n)`, seen through the square root) and
/// `floor` bound it below, plus a relative 3 %.
fn rms_feature(kind: Kind, x: &[f64], a: usize, noise: f64, floor: f64) -> Measured {
    let w = &x[a..];
    let rms = rms_less_noise(w, noise);
    let se = blocked(a..x.len(), |r| rms_less_noise(&x[r], noise));
    let floor = floor + noise * (2.0 / w.len() as f64).powf(0.25);
    Measured { kind, value: rms, sigma: se.max(floor).hypot(RMS_SIGMA_REL * rms), span_s: None }
}

/// The features of a measured record with their uncertainties. `excitation_end_s`: when the
/// stated excitation ended (None: no transient is read); `sensors`: the noise it was measured
/// with.
pub fn measure(rec: &Record, excitation_end_s: Option<f64>, sensors: Sensors) -> Vec<Measured> {
    let (noise_n, frequency_sigma_hz) = (sensors.force_n, sensors.frequency_hz);
    let t = rec.t_s;
    let n = t.len();
    let a = window_start(t);
    if n < 3 * 2 * BLOCKS {
        return Vec::new();
    }
    let t_win = t[n - 1] - t[a];
    let mut out = Vec::new();
    let lost = rec.lost;
    if let Some(l) = lost {
        let v = loss_fraction(&l[a..]);
        let se = blocked(a..n, |r| loss_fraction(&l[r]));
        out.push(Measured { kind: Kind::LossFraction, value: v, sigma: se.max(LOSS_SIGMA_FLOOR), span_s: None });
    }
    if let Some(f) = rec.force_n {
        let w = &f[a..];
        let rms = rms_less_noise(w, noise_n);
        out.push(rms_feature(Kind::ForceRms, f, a, noise_n, RMS_SIGMA_FLOOR_N));
        if vibrates(rms, noise_n) {
            let fr = dominant_frequency(&t[a..], w, 1.0, 40.0);
            if fr.is_finite() {
                out.push(Measured {
                    kind: Kind::Frequency,
                    value: fr,
                    sigma: (FREQUENCY_READING_HZ_S / t_win).hypot(frequency_sigma_hz),
                    span_s: None,
                });
            }
        }
        if let Some(t_x) = excitation_end_s {
            let first_loss = lost.and_then(|l| l.iter().position(|x| *x)).map_or(f64::INFINITY, |k| t[k]);
            let to = (t_x + TRANSIENT_SPAN_S).min(first_loss).min(t[a]);
            let reference = mean(w);
            let env = envelope(t, f, reference, noise_n, t_x, to);
            // The transient is read while it stands above the noise: windows up to the first
            // one below 3 noise sigmas of a window RMS (sigma sqrt(2 / samples) per window).
            let thresh = (3.0 * noise_n * (2.0 / (TRANSIENT_WINDOW_S / (t[1] - t[0]))).sqrt()).max(1e-3);
            let keep = env.iter().position(|p| p.1 <= thresh).unwrap_or(env.len());
            if let Some((slope, se)) = log_slope(&env[..keep]) {
                let span = (env[0].0 - 0.5 * TRANSIENT_WINDOW_S, env[keep - 1].0 + 0.5 * TRANSIENT_WINDOW_S);
                out.push(Measured {
                    kind: Kind::TransientRate,
                    value: slope,
                    sigma: se.max(RATE_SIGMA_FLOOR),
                    span_s: Some(span),
                });
            }
        }
    }
    if let Some((fx, fz)) = rec.joint {
        let v = joint_ratio(&fx[a..], &fz[a..]);
        if v.is_finite() {
            let se = blocked(a..n, |r| joint_ratio(&fx[r.clone()], &fz[r]));
            out.push(Measured { kind: Kind::JointRatio, value: v, sigma: se.max(RATIO_SIGMA_FLOOR), span_s: None });
        }
    }
    if let Some(noise) = sensors.accel_m_per_s2 {
        if let Some(x) = rec.accel_x {
            out.push(rms_feature(Kind::AccelXRms, x, a, noise, ACCEL_SIGMA_FLOOR_M_PER_S2));
        }
        if let (Some(z), None) = (rec.accel_z, rec.force_n) {
            out.push(rms_feature(Kind::AccelZRms, z, a, noise, ACCEL_SIGMA_FLOOR_M_PER_S2));
        }
    }
    out
}

/// Whether a feature is read from the strip accelerations (a modelled run records them only
/// where some feature needs them: one more right-hand side per sample).
pub fn needs_accelerations(kind: Kind) -> bool {
    matches!(kind, Kind::AccelXRms | Kind::AccelZRms)
}

/// The value of a measured feature read off a modelled record (noiseless) the same way: NaN
/// where the record cannot give it (no vibration to take a frequency of, a transient gone
/// before the measured span).
pub fn model_value(rec: &Record, m: &Measured) -> f64 {
    let t = rec.t_s;
    let n = t.len();
    let a = window_start(t);
    match m.kind {
        Kind::LossFraction => rec.lost.map_or(f64::NAN, |l| loss_fraction(&l[a..])),
        Kind::ForceRms => rec.force_n.map_or(f64::NAN, |f| rms_less_noise(&f[a..], 0.0)),
        Kind::Frequency => rec.force_n.map_or(f64::NAN, |f| {
            if vibrates(rms_less_noise(&f[a..], 0.0), 0.0) {
                dominant_frequency(&t[a..], &f[a..], 1.0, 40.0)
            } else {
                f64::NAN
            }
        }),
        Kind::TransientRate => match (rec.force_n, m.span_s) {
            (Some(f), Some((from, to))) => {
                let env = envelope(t, f, mean(&f[a..n]), 0.0, from, to);
                log_slope(&env).map_or(f64::NAN, |x| x.0)
            }
            _ => f64::NAN,
        },
        Kind::JointRatio => rec.joint.map_or(f64::NAN, |(fx, fz)| joint_ratio(&fx[a..], &fz[a..])),
        Kind::AccelXRms => rec.accel_x.map_or(f64::NAN, |x| rms_less_noise(&x[a..], 0.0)),
        Kind::AccelZRms => rec.accel_z.map_or(f64::NAN, |z| rms_less_noise(&z[a..], 0.0)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_decaying_sine_reads_its_rate_frequency_and_no_loss() {
        // 100 N static force, a 12 Hz transient decaying at 3 /s from 0.2 s, 2 N noise-free.
        let t: Vec<f64> = (0..3000).map(|i| i as f64 * 1e-3).collect();
        let f: Vec<f64> = t
            .iter()
            .map(|&t| {
                100.0
                    + if t >= 0.2 {
                        20.0 * (-3.0 * (t - 0.2)).exp() * (24.0 * std::f64::consts::PI * t).sin()
                    } else {
                        0.0
                    }
            })
            .collect();
        let lost = vec![false; t.len()];
        let rec = Record { t_s: &t, force_n: Some(&f), lost: Some(&lost), joint: None, accel_z: None, accel_x: None };
        let m = measure(&rec, Some(0.2), Sensors { frequency_hz: 0.1, ..Default::default() });
        let get = |k: Kind| m.iter().find(|x| x.kind == k).copied();
        let rate = get(Kind::TransientRate).expect("a transient rate");
        assert!((rate.value + 3.0).abs() < 0.3, "{rate:?}");
        assert_eq!(get(Kind::LossFraction).unwrap().value, 0.0);
        // The same record read as a model gives the same rate over the same span.
        assert!((model_value(&rec, &rate) - rate.value).abs() < 1e-12);
        // The last third has decayed to 20 e^-5.8 ~ 0.06 N: no vibration, no frequency.
        assert!(get(Kind::Frequency).is_none());
    }

    #[test]
    fn a_vibrating_window_gives_frequency_and_noise_corrected_rms() {
        let t: Vec<f64> = (0..6000).map(|i| i as f64 * 5e-4).collect();
        let mut rng = 12345u64;
        let mut noise = || {
            // A small LCG-driven Box-Muller: deterministic, no dependency.
            let mut u = || {
                rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((rng >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            };
            let (a, b) = (u(), u());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        };
        let f: Vec<f64> =
            t.iter().map(|&t| 80.0 + 10.0 * (std::f64::consts::TAU * 9.5 * t).sin() + 2.0 * noise()).collect();
        let rec = Record { t_s: &t, force_n: Some(&f), lost: None, joint: None, accel_z: None, accel_x: None };
        let m = measure(&rec, None, Sensors { force_n: 2.0, accel_m_per_s2: None, frequency_hz: 0.1 });
        let rms = m.iter().find(|x| x.kind == Kind::ForceRms).unwrap();
        assert!((rms.value - 10.0 / 2f64.sqrt()).abs() < 3.0 * rms.sigma, "{rms:?}");
        let fr = m.iter().find(|x| x.kind == Kind::Frequency).unwrap();
        assert!((fr.value - 9.5).abs() < 0.3, "{fr:?}");
    }

    #[test]
    fn accelerations_are_read_where_their_noise_is_stated_and_the_vertical_only_without_a_force() {
        let t: Vec<f64> = (0..6000).map(|i| i as f64 * 5e-4).collect();
        let ax: Vec<f64> = t.iter().map(|&t| 3.0 * (std::f64::consts::TAU * 10.0 * t).sin()).collect();
        let az: Vec<f64> = t.iter().map(|&t| 9.81 + 1.0 * (std::f64::consts::TAU * 10.0 * t).cos()).collect();
        let f = vec![100.0; t.len()];
        let with = |force: Option<&[f64]>, noise: Option<f64>| {
            let rec =
                Record { t_s: &t, force_n: force, lost: None, joint: None, accel_z: Some(&az), accel_x: Some(&ax) };
            let m = measure(&rec, None, Sensors { force_n: 0.0, accel_m_per_s2: noise, frequency_hz: 0.1 });
            let get = |k: Kind| m.iter().find(|x| x.kind == k).copied();
            (get(Kind::AccelXRms), get(Kind::AccelZRms))
        };
        let (x, z) = with(Some(&f), Some(0.0));
        let x = x.expect("horizontal RMS");
        assert!((x.value - 3.0 / 2f64.sqrt()).abs() < 1e-3, "{x:?}");
        assert!(z.is_none(), "the vertical acceleration repeats the force record");
        let (_, z) = with(None, Some(0.0));
        // The mean (gravity, a sensor offset) is not part of the RMS.
        assert!((z.expect("vertical RMS").value - 1.0 / 2f64.sqrt()).abs() < 1e-3);
        assert_eq!(with(None, None), (None, None), "no stated accelerometer noise: not read");
    }
}
