//! Measured data against the model. This room holds the measured-data format and its loader
//! ([`dataset`], `docs/data-format.md`), the friction estimate from joint forces ([`mu`]), the
//! catalogue of candidate effects ([`effects`]), synthetic datasets ([`synth`]), the replay of
//! every experiment with a model ([`replay`]), the noise-weighted misfit a fit minimises
//! ([`objective`]), the diagnosis itself: calibration, the catalogue fitted, the cause named
//! ([`diagnosis`]), the replay and diagnosis output sets ([`report`]), and the hidden-effect
//! trials the tests and `diagnose-bench` run ([`trials`]).

pub mod dataset;
pub mod diagnosis;
pub mod effects;
pub mod mu;
pub mod objective;
pub mod replay;
pub mod report;
pub mod synth;
pub mod trials;
