//! Rail runs: one run with its history (for `pantoscope rail`) and its contact-force spectrum.
//! Ensembles run on a backend (`Backend::run_rail`).

use crate::precision::Precision;

use super::kernel::{self, RailSetup, Sample};
use super::stats::ContactStats;

/// One run with every sample kept.
pub fn with_history(setup: &RailSetup, precision: Precision) -> (ContactStats, Vec<Sample>) {
    let mut samples = Vec::with_capacity(setup.steps as usize + 1);
    let mut rec = |s: Sample| samples.push(s);
    let stats = crate::with_real!(precision, T => kernel::run::<T>(setup, Some(&mut rec)));
    (stats, samples)
}

/// Amplitude spectrum of the contact force over the window ([`crate::signal::amplitude_spectrum`]):
/// `(frequency Hz, amplitude N)` up to `f_max`.
pub fn spectrum(samples: &[Sample], window: (u64, u64), dt: f64, f_max: f64) -> Vec<(f64, f64)> {
    let (a, b) = (window.0 as usize, (window.1 as usize).min(samples.len().saturating_sub(1)));
    if b <= a + 4 {
        return Vec::new();
    }
    let x: Vec<f64> = samples[a..=b].iter().map(|s| s.f_c).collect();
    crate::signal::amplitude_spectrum(&x, dt).into_iter().take_while(|(f, _)| *f <= f_max).collect()
}
