//! Frequency response functions: vertical accelerance at the contact strip for a vertical
//! force there, `-w^2 G (K - w^2 M + i w C)^-1 G^T`, for the free pantograph (an excitation
//! test: no wire) and in contact (linearised contact and friction included).

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use serde::Serialize;

use super::{linearise, LinearError};
use crate::model::System;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FrfConfig {
    /// No wire: structure only (`K_s`, `C_s`), as in an excitation test.
    Free,
    /// Pressed against the wire and sliding: linearised contact and friction included.
    InContact,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct FrfPoint {
    pub frequency_hz: f64,
    /// Accelerance, (m/s^2)/N.
    #[serde(skip)]
    pub value: Complex64,
    pub magnitude: f64,
    pub phase_deg: f64,
}

/// Log-spaced frequencies from `f_lo` to `f_hi` Hz.
pub fn log_frequencies(f_lo: f64, f_hi: f64, count: usize) -> Vec<f64> {
    let (a, b) = (f_lo.ln(), f_hi.ln());
    (0..count).map(|i| (a + (b - a) * i as f64 / (count.max(2) - 1) as f64).exp()).collect()
}

/// Vertical accelerance at the contact point for a force at the contact point.
pub fn frf(sys: &System, config: FrfConfig, freqs: &[f64]) -> Result<Vec<FrfPoint>, LinearError> {
    frf_between(sys, config, &sys.g, &sys.g, freqs)
}

/// Accelerance of the displacement row `output` for a force along the row `input`.
pub fn frf_between(
    sys: &System,
    config: FrfConfig,
    input: &DVector<f64>,
    output: &DVector<f64>,
    freqs: &[f64],
) -> Result<Vec<FrfPoint>, LinearError> {
    let (k, c) = match config {
        FrfConfig::Free => (sys.stiffness.clone(), sys.damping.clone()),
        FrfConfig::InContact => {
            let lin = linearise(sys)?;
            (lin.stiffness, lin.damping)
        }
    };
    let cx = |m: &DMatrix<f64>| m.map(|x| Complex64::new(x, 0.0));
    let (m, k, c) = (cx(&sys.mass), cx(&k), cx(&c));
    let g: DVector<Complex64> = input.map(|x| Complex64::new(x, 0.0));
    let out: DVector<Complex64> = output.map(|x| Complex64::new(x, 0.0));
    freqs
        .iter()
        .map(|&f| {
            let w = 2.0 * std::f64::consts::PI * f;
            let iw = Complex64::new(0.0, w);
            let dyn_stiffness = &k + &c * iw + &m * Complex64::new(-w * w, 0.0);
            let x = dyn_stiffness.lu().solve(&g).ok_or(LinearError::SingularMass)?;
            let value = -w * w * out.dot(&x);
            Ok(FrfPoint { frequency_hz: f, value, magnitude: value.norm(), phase_deg: value.arg().to_degrees() })
        })
        .collect()
}

/// A resonance peak of |FRF|.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Peak {
    pub frequency_hz: f64,
    pub magnitude: f64,
    /// Ratio of the peak to the higher of the two minima around it, in dB.
    pub prominence_db: f64,
}

/// Local maxima of |FRF| that stand at least `min_prominence_db` above the minima either
/// side, each refined by a parabola through log|H| on log f.
pub fn find_peaks(points: &[FrfPoint], min_prominence_db: f64) -> Vec<Peak> {
    let n = points.len();
    let db: Vec<f64> = points.iter().map(|p| 20.0 * p.magnitude.log10()).collect();
    let mut peaks = Vec::new();
    for i in 1..n.saturating_sub(1) {
        if !(db[i] > db[i - 1] && db[i] >= db[i + 1]) {
            continue;
        }
        // Minimum between this peak and the next higher point on each side.
        let mut left_min = db[i];
        for j in (0..i).rev() {
            left_min = left_min.min(db[j]);
            if db[j] > db[i] {
                break;
            }
        }
        let mut right_min = db[i];
        for &d in &db[i + 1..] {
            right_min = right_min.min(d);
            if d > db[i] {
                break;
            }
        }
        let prominence = db[i] - left_min.max(right_min);
        if prominence < min_prominence_db {
            continue;
        }
        let (x0, x1, x2) =
            (points[i - 1].frequency_hz.ln(), points[i].frequency_hz.ln(), points[i + 1].frequency_hz.ln());
        let (y0, y1, y2) = (db[i - 1], db[i], db[i + 1]);
        let denom = (x0 - x1) * (x0 - x2) * (x1 - x2);
        let a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / denom;
        let b = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / denom;
        let x_peak = if a < 0.0 { (-b / (2.0 * a)).clamp(x0, x2) } else { x1 };
        peaks.push(Peak { frequency_hz: x_peak.exp(), magnitude: points[i].magnitude, prominence_db: prominence });
    }
    peaks
}
