//! CPU backend: blocks of variants, one SIMD vector wide (16 f32 / 8 f64 lanes with AVX-512,
//! 8 / 4 with AVX2), spread over all cores with rayon. Each block integrates its whole run with its data in L1; every
//! lane's arithmetic is sequential and independent of the others, so results do not depend on
//! the thread count.

use anyhow::Result;
use rayon::prelude::*;

use super::{Backend, Precision};
use crate::rail::kernel::{self as rail_kernel, RailSetup};
use crate::rail::stats::ContactStats;
use crate::sim::kernel::{run_block, Real, SimdLevel};
use crate::sim::{Accum, Batch, RunConfig, SysData, VarData};

/// Vector width the kernel is compiled for at run time (see `sim::kernel::run_block`).
pub fn simd_bits() -> u32 {
    SimdLevel::detect().bits()
}

/// Lanes per block: one 512-bit vector of f32 or f64 with AVX-512, else one 256-bit vector.
pub const F32_LANES_AVX512: usize = 16;
pub const F64_LANES_AVX512: usize = 8;
pub const F32_LANES: usize = 8;
pub const F64_LANES: usize = 4;

pub struct CpuBackend {
    precision: Precision,
}

impl CpuBackend {
    pub fn new(precision: Precision) -> Self {
        CpuBackend { precision }
    }
}

/// Integrate variants in blocks of `L`; the last block is padded with copies of its last lane.
pub fn run_blocks<T: Real, const L: usize>(batch: &Batch, cfg: &RunConfig, parallel: bool) -> Vec<Accum> {
    let one = |chunk: &[VarData]| -> Vec<Accum> {
        let vars: [&VarData; L] = std::array::from_fn(|l| &chunk[l.min(chunk.len() - 1)]);
        let systems: [&SysData; L] = std::array::from_fn(|l| &batch.systems[vars[l].sys as usize]);
        let acc = run_block::<T, L>(&systems, &vars, cfg, |_, _, _, _, _| {});
        acc[..chunk.len()].to_vec()
    };
    if parallel {
        batch.variants.par_chunks(L).flat_map_iter(one).collect()
    } else {
        batch.variants.chunks(L).flat_map(one).collect()
    }
}

impl Backend for CpuBackend {
    fn name(&self) -> String {
        format!("cpu ({} threads, {}-bit SIMD, {})", rayon::current_num_threads(), simd_bits(), self.precision.label())
    }

    fn precision(&self) -> Precision {
        self.precision
    }

    fn run(&self, batch: &Batch, cfg: &RunConfig) -> Result<Vec<Accum>> {
        // Blocks of one vector. Measured on Zen 5 (bench, 8192 variants x 20000 steps): 512-bit
        // blocks give f64 +50 % and f32 +10 % over 256-bit ones. Two vectors per block spill
        // registers (measured slower with AVX2).
        let wide = SimdLevel::detect() == SimdLevel::Avx512;
        Ok(match (self.precision, wide) {
            (Precision::F32, true) => run_blocks::<f32, F32_LANES_AVX512>(batch, cfg, true),
            (Precision::F64, true) => run_blocks::<f64, F64_LANES_AVX512>(batch, cfg, true),
            (Precision::F32, false) => run_blocks::<f32, F32_LANES>(batch, cfg, true),
            (Precision::F64, false) => run_blocks::<f64, F64_LANES>(batch, cfg, true),
        })
    }

    fn run_rail(&self, setups: &[RailSetup]) -> Result<Vec<ContactStats>> {
        // One run per task: a rail run's state (hundreds of modes) is too large for SIMD lanes.
        Ok(setups.par_iter().map(|s| crate::with_real!(self.precision, T => rail_kernel::run::<T>(s, None))).collect())
    }
}
