//! Measured data against the model. This room holds the measured-data format and its loader
//! ([`dataset`], `docs/data-format.md`), the friction estimate from joint forces ([`mu`]), the
//! catalogue of candidate effects ([`effects`]), synthetic datasets ([`synth`]), the replay of
//! every experiment with a model ([`replay`]), time-history features ([`features`]) and the
//! ensemble replays that fit them ([`runs`]), the noise-weighted misfit a fit minimises
//! ([`objective`]), and the diagnosis by stage: fits with their profiles, cross-checks and
//! evidence ([`fitting`]), the catalogue searched and second effects tried ([`search`]), the
//! verdict chosen on an evidence scale ([`selection`]), what a cause must pass and what the data
//! cannot exclude ([`checks`]), the model's developed cycle at unstable campaign points
//! ([`cycles`]), the next test that would separate the rivals ([`next_test`]), all of it put
//! together in [`diagnosis`], and the replay and diagnosis output sets ([`report`]). How the
//! diagnosis is judged (hidden-effect trials, their scenarios and rules) lives apart, in
//! `crate::validation`.

pub mod checks;
pub mod cycles;
pub mod dataset;
pub mod diagnosis;
pub mod effects;
pub mod features;
pub mod fitting;
pub mod mu;
pub mod next_test;
pub mod objective;
pub mod replay;
pub mod report;
pub mod runs;
pub mod search;
pub mod selection;
pub mod synth;

use thiserror::Error;

use crate::linear::LinearError;
use crate::model::{ModelError, ParamError};
use crate::sim::batch::BatchError;

/// Why a dataset cannot be replayed or diagnosed with a model.
#[derive(Debug, Error)]
pub enum DiagnoseError {
    /// The data and the model cannot be compared (a campaign condition the model lacks,
    /// nothing to fit).
    #[error("{0}")]
    Incomparable(String),
    /// An effect that does not exist, is given badly, or does not apply to the model.
    #[error("{0}")]
    Effect(String),
    /// The histories do not allow a friction estimate.
    #[error("{0}")]
    Estimate(String),
    #[error(transparent)]
    Param(#[from] ParamError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Linear(#[from] LinearError),
    #[error(transparent)]
    Batch(#[from] BatchError),
}

impl DiagnoseError {
    /// Whether the error is in the input (dataset, model, options), not in pantoscope.
    pub fn is_input(&self) -> bool {
        match self {
            DiagnoseError::Linear(e) => e.is_input(),
            DiagnoseError::Batch(b) => b.is_input(),
            _ => true,
        }
    }
}
