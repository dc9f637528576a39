//! Rail runs: one run with its history (for `pantoscope rail`), its contact-force spectrum,
//! and CPU ensembles (the CPU backend's rail runs; the GPU's are in `backend::gpu::rail`).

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
