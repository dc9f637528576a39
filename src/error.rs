//! Errors that carry their meaning to the binary's exit code: bad input (exit 2) versus an
//! internal or environment failure (exit 1). Rooms keep their own typed errors
//! (`PresetError`, `SpecError`, `DataError`, ...); [`exit_code`] maps any chain to a code.

/// A well-formed but unusable input (an argument, a file's content): exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);
