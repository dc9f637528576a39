//! Errors that carry their meaning to the binary's exit code: bad input (exit 2) versus an
//! internal or environment failure (exit 1). Rooms keep their own typed errors
//! (`PresetError`, `SpecError`, `DataError`, ...); [`exit_code`] maps any chain to a code.

/// A well-formed but unusable input (an argument, a file's content): exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// Exit code for bad input: the user can fix it.
pub const EXIT_INPUT: i32 = 2;
/// Exit code for everything else: an internal failure, or a missing device or driver.
pub const EXIT_FAILURE: i32 = 1;

/// The exit code an error chain maps to: [`EXIT_INPUT`] when its first typed cause is an
/// input error (a preset, override, spec, dataset, parameter or option the user can fix),
/// [`EXIT_FAILURE`] otherwise (numerical or internal failures, GPU and I/O errors).
pub fn exit_code(err: &anyhow::Error) -> i32 {
    use crate::atlas::spec::SpecError;
    use crate::diagnose::dataset::DataError;
    use crate::diagnose::DiagnoseError;
    use crate::linear::LinearError;
    use crate::model::{ModelError, ParamError, PresetError};
    for e in err.chain() {
        if e.is::<InputError>()
            || e.is::<PresetError>()
            || e.is::<SpecError>()
            || e.is::<DataError>()
            || e.is::<ParamError>()
            || e.is::<ModelError>()
            || e.is::<crate::sim::RunError>()
            || e.is::<crate::rail::RailError>()
            || e.is::<crate::tolerance::spec::ToleranceError>()
        {
            return EXIT_INPUT;
        }
        if let Some(d) = e.downcast_ref::<DiagnoseError>() {
            return if d.is_input() { EXIT_INPUT } else { EXIT_FAILURE };
        }
        if let Some(l) = e.downcast_ref::<LinearError>() {
            return if l.is_input() { EXIT_INPUT } else { EXIT_FAILURE };
        }
        if let Some(b) = e.downcast_ref::<crate::sim::batch::BatchError>() {
            return if b.is_input() { EXIT_INPUT } else { EXIT_FAILURE };
        }
        if let Some(g) = e.downcast_ref::<crate::backend::gpu::GpuError>() {
            // Asking the GPU for f64 is an option to fix; the rest is the machine or driver.
            return if matches!(g, crate::backend::gpu::GpuError::F64Unsupported) { EXIT_INPUT } else { EXIT_FAILURE };
        }
    }
    EXIT_FAILURE
}
