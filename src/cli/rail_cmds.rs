//! `rail`: one pantograph run along a rigid conductor rail, with its contact-force statistics.

use anyhow::Result;

use super::{wrote, InputError, RailArgs, RailBenchArgs};
use pantoscope::rail::{self, RailModel};

/// Load a rail preset with `--speed` and `--set` applied.
pub(super) fn load_rail(preset: &str, speed: Option<f64>, overrides: &[String]) -> Result<RailModel> {
    let mut model = rail::load(preset)?;
    let mut all: Vec<String> = overrides.to_vec();
    if let Some(v) = speed {
        all.push(format!("speed_m_per_s={}", pantoscope::io::num(v)));
    }
    model.apply_overrides(&all)?;
    Ok(model)
}

pub(super) fn rail(a: RailArgs) -> Result<()> {
    let model = load_rail(&a.preset, a.speed, &a.overrides)?;
    let precision = a.precision;
    // Memory first (a creep-speed run can hold more samples than fit), then the time probe.
    let steps = pantoscope::rail::kernel::RailSetup::new(&model, a.dt)
        .map_err(|e| InputError(format!("{}: {e}", model.origin)))?
        .steps as f64;
    pantoscope::resources::Estimate {
        what: format!("rail run, {steps} samples recorded"),
        bytes: steps * pantoscope::resources::RAIL_SAMPLE_BYTES,
        variant_steps: steps,
    }
    .check(a.allow_large)?;
    let plan = pantoscope::rail::outputs::plan(&model, a.dt, precision)?;
    plan.check(a.allow_large)?;
    super::progress::note(plan.describe());
    let r = pantoscope::rail::outputs::write_run(&model, a.dt, precision, &a.out)?;
    let (setup, meta, wall) = (&r.setup, &r.meta, r.wall_s);
    let (x0, x1) = model.window_m();
    for w in &r.warnings {
        // A warning, not a note: it prints under --quiet too.
        eprintln!("pantoscope: warning: {w}");
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(meta)?);
    } else {
        println!(
            "{} ({}), {} supports, {:.1} m/s, {} modes (to {:.0} Hz), dt {} s, window {x0:.0}-{x1:.0} m",
            model.name,
            model.origin,
            model.support.key(),
            model.speed(),
            setup.n_modes(),
            meta["highest_mode_hz"].as_f64().unwrap_or(0.0),
            setup.dt
        );
        print!("{}", pantoscope::rail::outputs::table(&r.stats));
        println!("  {}", pantoscope::rail::outputs::filter_note(r.filter_lag_m, model.speed()));
        for w in &r.warnings {
            println!("  warning: {w}");
        }
        println!(
            "  computed {:.2} s simulated in {:.1} ms ({:.1} ms per simulated second, cpu {})",
            setup.t_end(),
            wall * 1e3,
            wall / setup.t_end() * 1e3,
            precision.label()
        );
        println!("  {}", wrote(&a.out));
    }
    Ok(())
}

pub(super) fn rail_bench(a: RailBenchArgs) -> Result<()> {
    let model = rail::load(&a.preset)?;
    if a.variants == 0 || a.repeats == 0 {
        return Err(InputError("--variants and --repeats must be > 0".into()).into());
    }
    let rows = pantoscope::bench::rail(&model, a.dt, a.variants, a.repeats, a.allow_software_gpu)
        .map_err(|e| InputError(format!("{}: {e}", model.origin)))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    let g = model.geometry();
    println!(
        "rail bench: {} ({} modes, {} spans of {} m), {:.1} m/s, dt {} s",
        model.name,
        g.n_modes,
        g.n_spans,
        g.span_m,
        model.speed(),
        a.dt
    );
    println!("{:<40} {:<44} {:>14} {:>14} {:>14}", "run", "backend", "ms/sim-s best", "ms/sim-s med", "var-s/wall-s");
    for r in &rows {
        println!(
            "{:<40} {:<44} {:>14.2} {:>14.2} {:>14.1}",
            r.what,
            r.backend,
            r.compute_s_per_simulated_s_best * 1e3,
            r.compute_s_per_simulated_s_median * 1e3,
            r.variant_s_per_wall_s
        );
    }
    Ok(())
}
