//! Measured data against the model. This room holds the measured-data format and its loader
//! ([`dataset`], `docs/data-format.md`) and the friction estimate from joint forces ([`mu`]).
//! Replay, discrepancy metrics, the effect catalogue, fitting and reports (issue 5) are not
//! built yet.

pub mod dataset;
pub mod mu;
