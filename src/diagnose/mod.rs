//! Measured data against the model. This room holds the measured-data format and its loader
//! ([`dataset`], `docs/data-format.md`), the friction estimate from joint forces ([`mu`]), the
//! catalogue of candidate effects ([`effects`]) and synthetic datasets ([`synth`]). Replay,
//! discrepancy metrics, fitting and reports (issue 5) are not built yet.

pub mod dataset;
pub mod effects;
pub mod mu;
pub mod synth;
