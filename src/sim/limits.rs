//! Limits of the pantograph integrator, named once. Those the WGSL kernel uses too are
//! mirrored in `shaders/laws.wgsl`; `tests/shaders.rs` checks that both sides agree.

/// A lane whose penetration leaves `|y| <= 1 m` has left any physical range: frozen and
/// flagged non-finite.
pub const BLOWUP_PENETRATION_M: f64 = 1.0;
/// Likewise for the penetration rate `|y'| <= 1000 m/s`.
pub const BLOWUP_PENETRATION_RATE_M_PER_S: f64 = 1e3;

/// Halvings of the cubic-Hermite root search that guesses a contact switch inside a step.
pub const HERMITE_HALVINGS: u32 = 24;
/// Offset (a fraction of the step) of the two RK4 checks placed either side of that guess:
/// when both confirm it, the bracket is 2^-7 of the step before bisection starts.
pub const SWITCH_PROBE_OFFSET: f64 = 1.0 / 256.0;
