//! Digital filters shared by the rooms that read signals: the 20 Hz contact-force filter of
//! the rail statistics (run causally, on the fly) and the 5 Hz filter of the friction
//! estimate (run forward and backward over a record, zero phase).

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
