//! Digital filters shared by the rooms that read signals: the 20 Hz contact-force filter of
//! the rail statistics (run causally, on the fly) and the 5 Hz filter of the friction
//! estimate (run forward and backward over a record, zero phase), and the lag between the two.

/// One biquad section `y = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2) x`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    pub b0: f64,
    pub b1: f64,
    pub b2: f64,
    pub a1: f64,
    pub a2: f64,
}

/// 4th-order Butterworth low-pass at `fc` for sampling rate `fs`, as two sections (bilinear
/// transform with pre-warping).
pub fn butterworth4(fc: f64, fs: f64) -> [Biquad; 2] {
    let k = (std::f64::consts::PI * fc / fs).tan();
    let section = |q: f64| {
        let norm = 1.0 / (1.0 + k / q + k * k);
        let b0 = k * k * norm;
        Biquad { b0, b1: 2.0 * b0, b2: b0, a1: 2.0 * (k * k - 1.0) * norm, a2: (1.0 - k / q + k * k) * norm }
    };
    let q1 = 1.0 / (2.0 * (std::f64::consts::PI / 8.0).cos());
    let q2 = 1.0 / (2.0 * (3.0 * std::f64::consts::PI / 8.0).cos());
    [section(q1), section(q2)]
}

/// Magnitude response of the cascade at `f`.
pub fn gain(sections: &[Biquad; 2], f: f64, fs: f64) -> f64 {
    let w = 2.0 * std::f64::consts::PI * f / fs;
    let z1 = num_complex::Complex64::from_polar(1.0, -w);
    let z2 = z1 * z1;
    sections.iter().map(|s| ((s.b0 + s.b1 * z1 + s.b2 * z2) / (1.0 + s.a1 * z1 + s.a2 * z2)).norm()).product()
}

/// The cascade run causally over `x`, starting from rest at `x[0]` (so a constant record
/// passes unchanged).
pub fn filter(sections: &[Biquad; 2], x: &[f64]) -> Vec<f64> {
    let Some(&x0) = x.first() else { return Vec::new() };
    let mut y: Vec<f64> = x.iter().map(|v| v - x0).collect();
    for s in sections {
        let (mut z0, mut z1) = (0.0, 0.0);
        for v in y.iter_mut() {
            let out = s.b0 * *v + z0;
            z0 = s.b1 * *v - s.a1 * out + z1;
            z1 = s.b2 * *v - s.a2 * out;
            *v = out;
        }
    }
    y.iter().map(|v| v + x0).collect()
}

/// Zero-phase filtering: the cascade forward, then backward (magnitude squared, no delay).
pub fn filtfilt(sections: &[Biquad; 2], x: &[f64]) -> Vec<f64> {
    let mut y = filter(sections, x);
    y.reverse();
    let mut y = filter(sections, &y);
    y.reverse();
    y
}

/// How many samples `late` trails `early` (0..=`max_shift`): the shift that best lines the two
/// up, by least squares over the samples both cover. How far a causal filter's output lags
/// the zero-phase one of the same signal.
pub fn lag_samples(early: &[f64], late: &[f64], max_shift: usize) -> usize {
    let n = early.len().min(late.len());
    let cost = |k: usize| -> f64 {
        let m = n - k;
        (0..m).map(|i| (late[i + k] - early[i]).powi(2)).sum::<f64>() / m.max(1) as f64
    };
    (0..=max_shift.min(n.saturating_sub(2))).min_by(|&a, &b| cost(a).total_cmp(&cost(b))).unwrap_or(0)
}

/// One-sided amplitude spectrum of `x` sampled every `dt` s: mean removed, Hann window,
/// amplitude-corrected (a sine of amplitude A reads A at its bin). Bins `1..n/2` as
/// `(frequency Hz, amplitude)`.
pub fn amplitude_spectrum(x: &[f64], dt: f64) -> Vec<(f64, f64)> {
    use rustfft::{num_complex::Complex, FftPlanner};
    let n = x.len();
    if n < 4 {
        return Vec::new();
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let hann = |i: usize| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (n - 1) as f64).cos();
    let gain: f64 = (0..n).map(hann).sum::<f64>() / n as f64;
    let mut buf: Vec<Complex<f64>> =
        x.iter().enumerate().map(|(i, v)| Complex::new((v - mean) * hann(i), 0.0)).collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let df = 1.0 / (n as f64 * dt);
    (1..n / 2).map(|k| (k as f64 * df, 2.0 * buf[k].norm() / (n as f64 * gain))).collect()
}
