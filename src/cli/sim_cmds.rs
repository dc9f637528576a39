//! `simulate` and `bench`: the time-integration commands.

use anyhow::Result;

use super::{wrote, BenchArgs, InputError, ScanArgs, SimulateArgs};
use pantoscope::sim::RunConfig;

pub(super) fn simulate(a: SimulateArgs) -> Result<()> {
    let model = a.model.load()?;
    pantoscope::sim::check_run(a.t_end, a.dt).map_err(|e| InputError(format!("--t/--dt: {e}")))?;
    if !(a.kick > 0.0 && a.kick < 1.0) {
        return Err(
            InputError(format!("--kick {}: expected a velocity in (0, 1) m/s", pantoscope::io::num(a.kick))).into()
        );
    }
    let mut cfg = RunConfig::new(a.t_end, a.dt);
    cfg.kick_m_per_s = a.kick;
    pantoscope::resources::Estimate {
        what: format!("simulate, {} steps recorded", cfg.steps),
        bytes: cfg.steps as f64 * pantoscope::resources::HISTORY_SAMPLE_BYTES,
        variant_steps: cfg.steps as f64,
    }
    .check(a.allow_large)?;
    let (h, meta) = pantoscope::sim::history::simulate(&model, &cfg, &a.out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&meta)?);
        return Ok(());
    }
    let o = &h.outcome;
    println!("{} ({}), mu = {}, {} s at dt = {} s", model.name, model.origin, model.params.get("mu"), a.t_end, a.dt);
    println!("  class:                 {}", o.class.label());
    println!("  envelope growth rate:  {:.3} 1/s (before contact loss)", o.growth_rate_per_s);
    println!("  dominant frequency:    {:.3} Hz", o.frequency_hz);
    println!("  contact-loss fraction: {:.3} (last third of the run)", o.contact_loss_fraction);
    println!("  first contact loss:    {:.3} s", o.first_contact_loss_s);
    println!("  peak contact force:    {:.1} N", o.peak_contact_force_n);
    println!("  largest gap:           {:.3} mm", o.largest_gap_m * 1e3);
    println!("  mu from joint forces:  {:.4}", o.mu_estimate);
    println!("{}", wrote(&a.out));
    Ok(())
}

pub(super) fn bench(a: BenchArgs) -> Result<()> {
    if a.atlas {
        return atlas_bench(&a);
    }
    let model = pantoscope::model::preset::load(&a.preset)?;
    if a.variants == 0 || a.steps < 100 {
        return Err(InputError("--variants must be > 0 and --steps >= 100".into()).into());
    }
    use pantoscope::resources::{Estimate, VARIANT_BYTES};
    // Every backend holds the batch once (the GPU a copy of it too).
    Estimate {
        what: format!("bench, {} variants", a.variants),
        bytes: 2.0 * a.variants as f64 * VARIANT_BYTES,
        variant_steps: 3.0 * a.variants as f64 * a.steps as f64,
    }
    .check(a.allow_large)?;
    let report = pantoscope::bench::run(
        &model,
        a.variants,
        a.steps,
        a.allow_software_gpu,
        &super::progress::Reporter::new("bench"),
    )?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!(
        "bench: {} ({} DOF), {} variants x {} steps, {:.0} flops per variant-step",
        model.name,
        model.system()?.ndof(),
        a.variants,
        a.steps,
        report.flops_per_step
    );
    let pk = &report.peak;
    let gf = |g: Option<f64>| g.map_or("not available".to_string(), |g| format!("{g:.1} GFLOP/s"));
    println!(
        "measured FMA peak, f32, {} threads: 256-bit {}, 512-bit {}",
        pk.threads,
        gf(pk.avx2_f32_gflops),
        gf(pk.avx512_f32_gflops)
    );
    println!(
        "{:<58} {:>9} {:>15} {:>8} {:>9} {:>8} {:>8} {:>8}",
        "backend", "seconds", "variant-steps/s", "GFLOP/s", "vs scalar", "vs cpu32", "of peak", "device"
    );
    let pct = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{:.0} %", 100.0 * x));
    for r in &report.rows {
        println!(
            "{:<58} {:>9.3} {:>15.3e} {:>8.2} {:>8.1}x {:>7.2}x {:>8} {:>8}",
            r.backend,
            r.seconds,
            r.variant_steps_per_s,
            r.gflops,
            r.ratio_to_scalar_f64,
            r.ratio_to_cpu_f32,
            pct(r.fraction_of_peak),
            pct(r.device_share())
        );
    }
    println!(
        "(of peak: useful FLOP over the measured peak at the kernel's vector width, f64 against half the f32 peak; device: share of the \
         GPU row's wall time the device spent integrating, from timestamp queries)"
    );
    for n in &report.notes {
        println!("note: {n}");
    }
    Ok(())
}

pub(super) fn scan(a: ScanArgs) -> Result<()> {
    let model = a.model.load()?;
    let pi = a.path.resolve(&model)?;
    let key = model.params.spec(pi).key;
    if !(2..=1_000_000).contains(&a.count) {
        return Err(InputError(format!("--count {}: expected 2..=1000000", a.count)).into());
    }
    pantoscope::sim::check_run(a.t_end, a.dt).map_err(|e| InputError(format!("--t/--dt: {e}")))?;
    use pantoscope::resources::{Estimate, ATLAS_CELL_BYTES, VARIANT_BYTES};
    let estimate = Estimate {
        what: format!("scan, {} variants", a.count),
        bytes: a.count as f64 * (ATLAS_CELL_BYTES + VARIANT_BYTES),
        variant_steps: a.count as f64 * (a.t_end / a.dt).round(),
    };
    estimate.check(a.allow_large)?;
    super::progress::note(estimate.describe());
    let backend = a.backend.select()?;
    eprintln!("pantoscope: integrating {} variants on {}", a.count, backend.name());
    let r = pantoscope::atlas::scan::scan(
        &model,
        key,
        a.path.from,
        a.path.to,
        a.count,
        (a.t_end, a.dt),
        backend.as_ref(),
        &a.out,
    )?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r.meta)?);
        return Ok(());
    }
    println!("{:>12} {:>10} {:>24} {:>10} {:>8} {:>9}", key, "Re(λ)max", "class", "growth", "loss", "f [Hz]");
    for (v, c) in r.values.iter().zip(&r.cells) {
        let o = c.outcome.expect("every scan cell is integrated");
        println!(
            "{:>12.5} {:>10.3} {:>24} {:>10.3} {:>8.3} {:>9.3}",
            v,
            c.linear_re,
            o.class.label(),
            o.growth_rate_per_s,
            o.contact_loss_fraction,
            o.frequency_hz
        );
    }
    println!("{} variants in {:.2} s on {}; {}", r.cells.len(), r.integration_seconds, backend.name(), wrote(&a.out));
    Ok(())
}

fn atlas_bench(a: &BenchArgs) -> Result<()> {
    if !(8..=2048).contains(&a.size) || !(1..=pantoscope::atlas::spec::MAX_REFINE_LEVELS).contains(&a.refine) {
        return Err(InputError(format!(
            "--size {} --refine {}: expected a size in 8..=2048 and 1..={} levels",
            a.size,
            a.refine,
            pantoscope::atlas::spec::MAX_REFINE_LEVELS
        ))
        .into());
    }
    let backend = pantoscope::backend::cpu::CpuBackend::new(pantoscope::Precision::F32);
    let reporter = super::progress::Reporter::new("bench");
    let r = pantoscope::bench::atlas_refinement(a.size, a.refine, &backend, |s, d, n| reporter.set(s, d, n))?;
    drop(reporter);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    println!("atlas bench: mu x a, {} cells, 6 s at 2e-4 s per cell, on {}", r.cells, r.backend);
    println!("  full:    {:>8} cells integrated in {:>8.1} s", r.cells, r.full_s);
    println!("  refined: {:>8} cells integrated in {:>8.1} s ({} levels)", r.integrated_refined, r.refined_s, r.levels);
    println!("  ratio:   {:>8.1}x fewer cells, {:.1}x less wall time", r.cell_ratio, r.time_ratio);
    println!(
        "  classes differing: {} cells ({} of them within the undecided band of {} 1/s)",
        r.differing_cells,
        r.differing_in_band,
        pantoscope::atlas::refine::UNDECIDED_BAND_PER_S
    );
    Ok(())
}
