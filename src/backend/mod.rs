//! Executors of [`crate::sim`] over batches: `cpu` (all cores, SIMD blocks, f32 or f64) and
//! `gpu` (wgpu compute, WGSL in `shaders/`, f32). Both return the same per-variant
//! accumulators, classified by the one [`crate::sim::classify`].

pub mod cpu;
pub mod gpu;
pub mod pipeline;

pub use crate::precision::Precision;
use anyhow::Result;

use crate::rail::kernel::RailSetup;
use crate::rail::stats::ContactStats;
use crate::sim::{Accum, Batch, RunConfig};

/// Variants per batch on the CPU: bounds the working set (models, systems, batches).
pub const CPU_CHUNK: usize = 8192;

/// Variants per batch a GPU is given at most: 2^18, about what a modern device keeps resident
/// (an H100 holds ~270,000 threads), within the device's binding limits.
pub const GPU_CHUNK: usize = 1 << 18;

/// Something that integrates a batch.
pub trait Backend {
    /// Human-readable name, with the device where there is one.
    fn name(&self) -> String;
    fn precision(&self) -> Precision;
    /// Integrate every variant of `batch`; one accumulator per variant, in order.
    fn run(&self, batch: &Batch, cfg: &RunConfig) -> Result<Vec<Accum>>;
    /// As [`Backend::run`], with the time the device spent integrating (s), where the backend
    /// can measure it apart from the host (GPU timestamp queries).
    fn run_timed(&self, batch: &Batch, cfg: &RunConfig) -> Result<(Vec<Accum>, Option<f64>)> {
        Ok((self.run(batch, cfg)?, None))
    }
    /// Variants per batch that keep this backend busy: the CPU's working set stays small, a GPU
    /// wants as many invocations in flight as its limits allow.
    fn chunk_hint(&self) -> usize {
        CPU_CHUNK
    }
    /// Integrate rail runs (pantograph on a rigid conductor rail); statistics per run, in order.
    fn run_rail(&self, setups: &[RailSetup]) -> Result<Vec<ContactStats>>;
}

/// What `--backend` asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BackendChoice {
    /// A hardware GPU if there is one, else the CPU.
    Auto,
    Cpu,
    /// A GPU adapter; software adapters (lavapipe) only with --allow-software-gpu.
    Gpu,
}

/// A backend picked by [`select`], and what `auto` chose (for the caller to tell the user).
pub struct Selected {
    pub backend: Box<dyn Backend>,
    /// `auto` only: which backend it took and why.
    pub note: Option<String>,
}

/// Pick a backend. `auto` never takes a software adapter; `gpu` fails clearly without one.
pub fn select(choice: BackendChoice, precision: Precision, allow_software_gpu: bool) -> Result<Selected> {
    let plain = |backend: Box<dyn Backend>| Selected { backend, note: None };
    match choice {
        BackendChoice::Cpu => Ok(plain(Box::new(cpu::CpuBackend::new(precision)))),
        BackendChoice::Gpu => {
            if precision == Precision::F64 {
                return Err(gpu::GpuError::F64Unsupported.into());
            }
            Ok(plain(Box::new(gpu::GpuBackend::new(allow_software_gpu)?)))
        }
        BackendChoice::Auto => {
            if precision == Precision::F32 {
                if let Ok(g) = gpu::GpuBackend::new(allow_software_gpu) {
                    let note = format!("backend auto -> {}", g.name());
                    return Ok(Selected { backend: Box::new(g), note: Some(note) });
                }
            }
            let c = cpu::CpuBackend::new(precision);
            let note = format!("backend auto -> {} (no hardware GPU adapter)", c.name());
            Ok(Selected { backend: Box::new(c), note: Some(note) })
        }
    }
}
