//! What a variant must satisfy before it is integrated, checked before computing so that a
//! step too long for the model ends as a clear input error, not as a blow-up flagged
//! "non-finite" after the run (or, worse, as a plausible wrong result).
//!
//! - RK4's region of absolute stability reaches |lambda dt| = 2.78 on the negative real axis
//!   and 2.83 on the imaginary one: every eigenvalue of the linearised system (in contact, with
//!   the contact damping beta whether or not the linear analysis includes it) must satisfy
//!   |lambda| dt <= [`RK4_STABLE_LAMBDA_DT`].
//! - A wire profile must be sampled: at least [`MIN_STEPS_PER_WIRE_PERIOD`] steps per period
//!   of the profile passing the strip, or it aliases (a 4 mm wavelength at 20 m/s, 5 kHz, is
//!   sampled less than twice a period at dt = 1e-4 s and reads as a flat wire).

use crate::linear::ModalAnalysis;
use crate::model::System;

/// Largest |lambda| dt admitted: inside RK4's stability region with a margin for the coupling
/// of real and imaginary parts.
pub const RK4_STABLE_LAMBDA_DT: f64 = 2.5;
/// Fewest steps per period of the wire profile under the moving strip.
pub const MIN_STEPS_PER_WIRE_PERIOD: f64 = 10.0;

/// Why a variant cannot be integrated at a step.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Inadmissible {
    #[error(
        "dt = {} s is too long for the stiffest mode ({} Hz, |lambda| = {} 1/s, |lambda| dt = {}): RK4 needs \
         |lambda| dt <= {RK4_STABLE_LAMBDA_DT}; expected dt <= {} s (or softer contact, less damping)",
        crate::io::num(*dt),
        crate::io::sig4(*frequency_hz),
        crate::io::sig4(*lambda),
        crate::io::sig4(lambda * dt),
        crate::io::sig4(RK4_STABLE_LAMBDA_DT / lambda)
    )]
    StepTooLong { dt: f64, lambda: f64, frequency_hz: f64 },
    #[error(
        "the wire profile (wavelength {} m at {} m/s, {} Hz under the strip) gets {:.1} steps a period at dt = {} s: \
         expected at least {MIN_STEPS_PER_WIRE_PERIOD}; use dt <= {} s or a longer wavelength",
        crate::io::num(*wavelength_m),
        crate::io::num(*speed_m_per_s),
        crate::io::sig4(speed_m_per_s / wavelength_m),
        wavelength_m / (speed_m_per_s * dt),
        crate::io::num(*dt),
        crate::io::sig4(wavelength_m / (speed_m_per_s * MIN_STEPS_PER_WIRE_PERIOD))
    )]
    WireUnresolved { dt: f64, wavelength_m: f64, speed_m_per_s: f64 },
}

/// The stiffest rate of the system in contact: the largest |lambda| of its modal analysis,
/// plus the contact damping's rate `beta G M^-1 G^T` where the linearisation leaves beta out.
pub fn stiffest_rate(sys: &System, modal: &ModalAnalysis) -> f64 {
    let lambda = modal.eigenvalues.iter().map(|l| l.norm()).fold(0.0, f64::max);
    if sys.contact.beta_in_linear {
        return lambda;
    }
    let gmg = sys.mass.clone().cholesky().map_or(f64::INFINITY, |c| sys.g.dot(&c.solve(&sys.g)));
    lambda + sys.contact.beta * gmg
}

/// Check a variant against step `dt`.
pub fn check(sys: &System, modal: &ModalAnalysis, dt: f64) -> Result<(), Inadmissible> {
    let lambda = stiffest_rate(sys, modal);
    // NaN (a failed decomposition) is refused too.
    if lambda.is_nan() || lambda * dt > RK4_STABLE_LAMBDA_DT {
        let frequency_hz = modal
            .eigenvalues
            .iter()
            .max_by(|a, b| a.norm().total_cmp(&b.norm()))
            .map_or(f64::NAN, |l| l.im.abs() / std::f64::consts::TAU);
        return Err(Inadmissible::StepTooLong { dt, lambda, frequency_hz });
    }
    let (amp, wavelength_m, speed) = (sys.wire.amplitude_m, sys.wire.wavelength_m, sys.friction.speed);
    if amp != 0.0 && speed > 0.0 && wavelength_m < MIN_STEPS_PER_WIRE_PERIOD * speed * dt {
        return Err(Inadmissible::WireUnresolved { dt, wavelength_m, speed_m_per_s: speed });
    }
    Ok(())
}
