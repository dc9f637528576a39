//! Rail runs: one run with its history (for `pantoscope rail`), its contact-force spectrum,
//! and CPU ensembles (the CPU backend's rail runs; the GPU's are in `backend::gpu::rail`).

use rustfft::{num_complex::Complex, FftPlanner};

use crate::backend::Precision;

use super::kernel::{self, RailSetup, Sample};
use super::stats::ContactStats;

/// One run with every sample kept.
pub fn with_history(setup: &RailSetup, precision: Precision) -> (ContactStats, Vec<Sample>) {
    let mut samples = Vec::with_capacity(setup.steps as usize + 1);
    let mut rec = |s: Sample| samples.push(s);
    let stats = match precision {
        Precision::F32 => kernel::run::<f32>(setup, Some(&mut rec)),
        Precision::F64 => kernel::run::<f64>(setup, Some(&mut rec)),
    };
    (stats, samples)
}

/// One-sided amplitude spectrum of the contact force over the window (mean removed, Hann
/// window, amplitude-corrected): `(frequency Hz, amplitude N)` up to `f_max`.
pub fn spectrum(samples: &[Sample], window: (u64, u64), dt: f64, f_max: f64) -> Vec<(f64, f64)> {
    let (a, b) = (window.0 as usize, (window.1 as usize).min(samples.len().saturating_sub(1)));
    if b <= a + 4 {
        return Vec::new();
    }
    let x: Vec<f64> = samples[a..=b].iter().map(|s| s.f_c).collect();
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let hann = |i: usize| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (n - 1) as f64).cos();
    let gain: f64 = (0..n).map(hann).sum::<f64>() / n as f64;
    let mut buf: Vec<Complex<f64>> =
        x.iter().enumerate().map(|(i, v)| Complex::new((v - mean) * hann(i), 0.0)).collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let df = 1.0 / (n as f64 * dt);
    (1..n / 2)
        .map(|k| (k as f64 * df, 2.0 * buf[k].norm() / (n as f64 * gain)))
        .take_while(|(f, _)| *f <= f_max)
        .collect()
}

/// Run every setup on the CPU (one variant per task, all cores).
pub fn ensemble_cpu(setups: &[RailSetup], precision: Precision) -> Vec<ContactStats> {
    use rayon::prelude::*;
    setups
        .par_iter()
        .map(|s| match precision {
            Precision::F32 => kernel::run::<f32>(s, None),
            Precision::F64 => kernel::run::<f64>(s, None),
        })
        .collect()
}
