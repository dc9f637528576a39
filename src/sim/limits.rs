//! Limits of the pantograph integrator, named once. Those the WGSL kernel uses too are
//! mirrored in `shaders/laws.wgsl`; `tests/shaders.rs` checks that both sides agree.

/// A lane whose penetration leaves `|y| <= 1 m` has left any physical range: frozen and
/// flagged non-finite.
pub const BLOWUP_PENETRATION_M: f64 = 1.0;
/// Likewise for the penetration rate `|y'| <= 1000 m/s`.
pub const BLOWUP_PENETRATION_RATE_M_PER_S: f64 = 1e3;
