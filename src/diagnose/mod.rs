//! Measured data against the model. This room holds the measured-data format and its loader
//! ([`dataset`], `docs/data-format.md`), the friction estimate from joint forces ([`mu`]), the
//! catalogue of candidate effects ([`effects`]), synthetic datasets ([`synth`]) and the replay
//! of every experiment with a model ([`replay`]). Calibration, fitting the catalogue and naming
//! a cause (issue 5) are not built yet.

pub mod dataset;
pub mod diagnosis;
pub mod effects;
pub mod mu;
pub mod objective;
pub mod replay;
pub mod synth;
pub mod trials;
