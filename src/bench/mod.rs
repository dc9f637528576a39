//! The integration benchmark: one batch on every available backend and on a plain scalar f64
//! loop, all measured in the same run, reported as variant-steps per second and ratios.
//!
//! The batch is the frame-flutter preset over mu in [-1.2, 1.2] (stable, flutter and collisional
//! variants, so contact events are paid for as in real sweeps).

pub mod peak;

use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result};
use serde::Serialize;

use crate::backend::cpu::{run_blocks, CpuBackend};
use crate::backend::gpu::GpuBackend;
use crate::backend::{Backend, Precision};
use crate::model::Model;
use crate::sim::{Batch, RunConfig};
use rayon::prelude::*;

/// Floating-point operations of one RK4 step of an n-DOF variant without events: four
/// right-hand sides (2 n^2 multiply-adds for A_k q + A_c q', 2n for the load terms, ~30 for
/// contact and friction), three stage updates (4n) and the final combination (10n), plus the
/// step-end bookkeeping (~12n + 40). A multiply-add counts as two.
pub fn flops_per_step(n: usize) -> f64 {
    let n = n as f64;
    let rhs = 2.0 * (2.0 * n * n) + 2.0 * (2.0 * n) + 30.0;
    4.0 * rhs + 3.0 * 4.0 * n + 10.0 * n + 12.0 * n + 40.0
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    pub backend: String,
    pub variants: usize,
    pub steps: u32,
    pub seconds: f64,
    pub variant_steps_per_s: f64,
    pub gflops: f64,
    pub ratio_to_scalar_f64: f64,
    /// Rate over the CPU backend's in f32 on the same batch, same run.
    pub ratio_to_cpu_f32: f64,
    /// Useful GFLOP/s over the measured FMA peak at the kernel's width and precision (CPU).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fraction_of_peak: Option<f64>,
    /// The device's own time (GPU timestamp queries), and its share of `seconds`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device_seconds: Option<f64>,
}

impl BenchRow {
    pub fn device_share(&self) -> Option<f64> {
        self.device_seconds.map(|d| d / self.seconds)
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub rows: Vec<BenchRow>,
    pub flops_per_step: f64,
    /// This machine's FMA peak, measured in the same run.
    pub peak: peak::Peak,
    pub notes: Vec<String>,
}

fn batch_for(model: &Model, variants: usize, cfg: &RunConfig) -> Result<Batch> {
    // In pieces: a million assembled systems would take gigabytes at once.
    let mut batch = crate::sim::BatchBuilder::default();
    let piece = crate::backend::CPU_CHUNK;
    for start in (0..variants).step_by(piece) {
        let systems = (start..(start + piece).min(variants))
            .into_par_iter()
            .map(|i| {
                let mu = -1.2 + 2.4 * i as f64 / (variants.max(2) - 1) as f64;
                Ok(model.with("mu", mu).map_err(anyhow::Error::msg)?.system()?)
            })
            .collect::<Result<Vec<_>>>()?;
        batch.append(Batch::from_systems(&systems, cfg)?);
    }
    Ok(batch.finish())
}

/// Run the benchmark. `scalar_variants` bounds the scalar baseline (it is slow); its rate is
/// per variant-step, so a subset measures it fairly.
pub fn run(
    model: &Model,
    variants: usize,
    steps: u32,
    include_software_gpu: bool,
    progress: &dyn crate::progress::Progress,
) -> Result<BenchReport> {
    let mut cfg = RunConfig::new(steps as f64 * 1e-4, 1e-4);
    cfg.steps = steps;
    cfg.eval_begin_step = steps - steps / 3;
    let batch = batch_for(model, variants, &cfg)?;
    let n = batch.n_dof;
    let fps = flops_per_step(n);
    let mut rows: Vec<BenchRow> = Vec::new();
    let mut notes = Vec::new();
    progress.begin("measuring the FMA peak", 0);
    let peak = peak::measure_peak();
    let mut record = |name: String, count: usize, secs: f64, peak_gflops: Option<f64>, device: Option<f64>| {
        let rate = count as f64 * steps as f64 / secs;
        rows.push(BenchRow {
            backend: name,
            variants: count,
            steps,
            seconds: secs,
            variant_steps_per_s: rate,
            gflops: rate * fps / 1e9,
            ratio_to_scalar_f64: f64::NAN,
            ratio_to_cpu_f32: f64::NAN,
            fraction_of_peak: peak_gflops.map(|p| rate * fps / 1e9 / p),
            device_seconds: device,
        });
    };

    // Scalar baseline: one variant at a time, f64, one thread.
    progress.begin("scalar f64 loop", 0);
    let scalar_n = variants.min(64);
    let sub =
        Batch { n_dof: batch.n_dof, systems: batch.systems.clone(), variants: batch.variants[..scalar_n].to_vec() };
    let t = Instant::now();
    let _ = run_blocks::<f64, 1>(&sub, &cfg, false);
    record("scalar f64 loop (1 thread)".into(), scalar_n, t.elapsed().as_secs_f64(), None, None);

    for p in [Precision::F32, Precision::F64] {
        let b = CpuBackend::new(p);
        progress.begin(&b.name(), 0);
        let t = Instant::now();
        b.run(&batch, &cfg)?;
        let at_width = peak.kernel_gflops(crate::backend::cpu::simd_bits(), p == Precision::F64);
        record(b.name(), variants, t.elapsed().as_secs_f64(), at_width, None);
    }
    match GpuBackend::new(include_software_gpu) {
        Ok(g) => {
            progress.begin(&g.name(), 0);
            // Warm-up run builds driver-side caches; time the second.
            let warm =
                Batch { n_dof: batch.n_dof, systems: batch.systems.clone(), variants: batch.variants[..1].to_vec() };
            let mut c = cfg;
            c.steps = 10;
            c.eval_begin_step = 5;
            g.run(&warm, &c)?;
            let t = Instant::now();
            let (_, device) = g.run_timed(&batch, &cfg)?;
            record(g.name(), variants, t.elapsed().as_secs_f64(), None, device);
        }
        Err(e) => notes.push(format!("gpu backend not measured: {e}")),
    }
    progress.begin("numpy baseline", 0);
    let numpy = numpy_rate(&batch, steps);
    progress.end();
    match numpy {
        Ok((count, numpy_steps, rate)) => {
            rows.push(BenchRow {
                backend: "numpy RK4, vectorised over variants (bench/numpy_rk4.py)".into(),
                variants: count,
                steps: numpy_steps,
                seconds: count as f64 * numpy_steps as f64 / rate,
                variant_steps_per_s: rate,
                gflops: rate * fps / 1e9,
                ratio_to_scalar_f64: f64::NAN,
                ratio_to_cpu_f32: f64::NAN,
                fraction_of_peak: None,
                device_seconds: None,
            });
        }
        Err(e) => notes.push(format!("numpy baseline not measured: {e}")),
    }
    let base = rows[0].variant_steps_per_s;
    let cpu_f32 = rows[1].variant_steps_per_s;
    for r in &mut rows {
        r.ratio_to_scalar_f64 = r.variant_steps_per_s / base;
        r.ratio_to_cpu_f32 = r.variant_steps_per_s / cpu_f32;
    }
    Ok(BenchReport { rows, flops_per_step: fps, peak, notes })
}

const NUMPY_SCRIPT: &str = include_str!("../../bench/numpy_rk4.py");

/// The numpy reference on (a subset of) the same batch, if python3 with numpy is installed.
fn numpy_rate(batch: &Batch, steps: u32) -> Result<(usize, u32, f64)> {
    let dir = tempfile::tempdir()?;
    let count = batch.len().min(4096);
    let sub = Batch { n_dof: batch.n_dof, systems: batch.systems.clone(), variants: batch.variants[..count].to_vec() };
    let data = dir.path().join("batch.json");
    let script = dir.path().join("numpy_rk4.py");
    std::fs::write(&data, serde_json::to_vec(&sub)?).with_context(|| format!("cannot write {}", data.display()))?;
    std::fs::write(&script, NUMPY_SCRIPT).with_context(|| format!("cannot write {}", script.display()))?;
    let numpy_steps = steps.min(2000);
    let out = Command::new("python3")
        .arg(&script)
        .arg(&data)
        .arg(numpy_steps.to_string())
        .arg("1e-4")
        .output()
        .map_err(|e| anyhow::anyhow!("cannot run python3: {e}"))?;
    if !out.status.success() {
        anyhow::bail!(
            "python3 with numpy failed: {}",
            String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or("")
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let rate = text
        .split_whitespace()
        .nth(1)
        .and_then(|v| v.parse::<f64>().ok())
        .ok_or_else(|| anyhow::anyhow!("unexpected numpy output: {text}"))?;
    Ok((count, numpy_steps, rate))
}

/// One rail benchmark row.
#[derive(Debug, Clone, Serialize)]
pub struct RailBenchRow {
    pub what: String,
    pub backend: String,
    /// Wall seconds per simulated second (one run), best and median of the repeats.
    pub compute_s_per_simulated_s_best: f64,
    pub compute_s_per_simulated_s_median: f64,
    /// Simulated variant-seconds per wall second (ensembles).
    pub variant_s_per_wall_s: f64,
}

/// Rail benchmark: one run (no history kept) repeated, then an ensemble over speed, on every
/// CPU precision, measured in the same process.
pub fn rail(
    model: &crate::rail::RailModel,
    dt: f64,
    variants: usize,
    repeats: usize,
    include_software_gpu: bool,
) -> Result<Vec<RailBenchRow>> {
    use crate::rail::kernel::{self, RailSetup};
    let setup = RailSetup::new(model, dt)?;
    let mut rows = Vec::new();
    for p in [Precision::F64, Precision::F32] {
        let mut t: Vec<f64> = (0..repeats.max(1))
            .map(|_| {
                let t0 = Instant::now();
                let s = match p {
                    Precision::F32 => kernel::run::<f32>(&setup, None),
                    Precision::F64 => kernel::run::<f64>(&setup, None),
                };
                std::hint::black_box(s);
                t0.elapsed().as_secs_f64() / setup.t_end()
            })
            .collect();
        t.sort_by(f64::total_cmp);
        rows.push(RailBenchRow {
            what: format!("one run, {:.2} s simulated", setup.t_end()),
            backend: format!("cpu 1 thread {}", p.label()),
            compute_s_per_simulated_s_best: t[0],
            compute_s_per_simulated_s_median: t[t.len() / 2],
            variant_s_per_wall_s: 1.0 / t[t.len() / 2],
        });
    }
    let v0 = model.speed();
    let setups: Vec<RailSetup> = (0..variants.max(1))
        .map(|i| {
            let v = v0 * (0.5 + i as f64 / variants.max(1) as f64);
            RailSetup::new(&model.with("speed_m_per_s", v).map_err(anyhow::Error::msg)?, dt).map_err(Into::into)
        })
        .collect::<Result<_>>()?;
    let simulated: f64 = setups.iter().map(|s| s.t_end()).sum();
    let mut backends: Vec<Box<dyn Backend>> =
        vec![Box::new(CpuBackend::new(Precision::F64)), Box::new(CpuBackend::new(Precision::F32))];
    match GpuBackend::new(include_software_gpu) {
        Ok(g) => backends.push(Box::new(g)),
        Err(e) => eprintln!("pantoscope: rail bench without a GPU row: {e}"),
    }
    for b in &backends {
        let t0 = Instant::now();
        std::hint::black_box(b.run_rail(&setups)?);
        let wall = t0.elapsed().as_secs_f64();
        rows.push(RailBenchRow {
            what: format!("ensemble of {} speeds ({:.1} variant-s)", setups.len(), simulated),
            backend: b.name(),
            compute_s_per_simulated_s_best: wall / simulated,
            compute_s_per_simulated_s_median: wall / simulated,
            variant_s_per_wall_s: simulated / wall,
        });
    }
    Ok(rows)
}

/// The adaptive-refinement benchmark: the seed's mu x a atlas (`presets/atlas-mu-a.toml`) at
/// `size` x `size` cells, integrated in every cell and refined, on one backend, in one run.
#[derive(Debug, Clone, Serialize)]
pub struct AtlasBench {
    pub cells: usize,
    pub backend: String,
    pub levels: u32,
    pub full_s: f64,
    pub refined_s: f64,
    pub integrated_refined: usize,
    /// Cells whose class differs between the two, and of those, the ones within the
    /// undecided band in the full atlas.
    pub differing_cells: usize,
    pub differing_in_band: usize,
    pub cell_ratio: f64,
    pub time_ratio: f64,
}

/// `progress(stage, done, total)` is told the cells of the full and then the refined atlas.
pub fn atlas_refinement(
    size: usize,
    levels: u32,
    backend: &dyn Backend,
    mut progress: impl FnMut(&str, usize, usize),
) -> Result<AtlasBench> {
    use crate::atlas::{self, spec, Shard};
    let text = include_str!("../../presets/atlas-mu-a.toml")
        .replace("count = 97", &format!("count = {size}"))
        .replace("count = 21", &format!("count = {size}"));
    let mut sweep = spec::parse(&text, "atlas-mu-a (bench)", None)?;
    let t = Instant::now();
    let (full, _) = atlas::run(&sweep, Some(backend), Shard::WHOLE, |d, n| progress("full atlas: cells", d, n))?;
    let full_s = t.elapsed().as_secs_f64();
    sweep.run.refine = Some(levels);
    let t = Instant::now();
    let (refined, _) =
        atlas::run(&sweep, Some(backend), Shard::WHOLE, |d, n| progress("refined atlas: cells integrated", d, n))?;
    let refined_s = t.elapsed().as_secs_f64();
    let integrated_refined = refined.iter().filter(|c| c.resolution.is_some_and(|r| !r.inferred())).count();
    let class = |c: &atlas::CellResult| c.outcome.map(|o| o.class);
    let differing: Vec<(&atlas::CellResult, &atlas::CellResult)> =
        full.iter().zip(&refined).filter(|(a, b)| class(a) != class(b)).collect();
    let in_band = differing
        .iter()
        .filter(|(a, _)| a.outcome.is_some_and(|o| o.growth_rate_per_s.abs() < atlas::refine::UNDECIDED_BAND_PER_S))
        .count();
    Ok(AtlasBench {
        cells: full.len(),
        backend: backend.name(),
        levels,
        full_s,
        refined_s,
        integrated_refined,
        differing_cells: differing.len(),
        differing_in_band: in_band,
        cell_ratio: full.len() as f64 / integrated_refined.max(1) as f64,
        time_ratio: full_s / refined_s,
    })
}
