//! Beyond the linear boundary: `trigger` (how large a dip starts flutter), `tolerance` and
//! `sensitivity` (manufacturing tolerances of a design or over a sweep).

use anyhow::Result;
use pantoscope::atlas::Shard;
use pantoscope::tolerance::{self, spec::Nominal};

use super::progress::{note, Reporter};
use super::{wrote, CriticalityArgs, InputError, SensitivityArgs, SideArg, ToleranceArgs, TriggerArgs};

pub(super) fn tolerance(a: ToleranceArgs) -> Result<()> {
    let shard = match &a.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::WHOLE,
    };
    let mut tol = tolerance::load(&a.spec)?;
    if let Some(n) = a.samples {
        let max = tol.sampling.max_samples();
        if !(1..=max as i64).contains(&n) {
            return Err(
                InputError(format!("--samples {n}: expected 1..={max} with {:?} sampling", tol.sampling)).into()
            );
        }
        tol.samples = n as u32;
    }
    let cells = match &tol.nominal {
        Nominal::Design { .. } => {
            if shard != Shard::WHOLE {
                return Err(InputError("--shard splits a sweep's cells; this spec names one design".into()).into());
            }
            1
        }
        Nominal::Sweep(s) => shard.range(s.cells()).len(),
    };
    let units = cells as u64 * tol.samples as u64;
    let steps = tolerance::run::run_config(&tol).steps as u64;
    let integrated = if tol.nonlinear {
        format!(" and {units} integrations of {steps} steps ({:.2e} variant-steps)", (units * steps) as f64)
    } else {
        String::new()
    };
    note(format!(
        "tolerance {}: {cells} design(s) x {} units = {units} linear analyses{integrated}",
        tol.name, tol.samples
    ));
    let backend = if tol.nonlinear { Some(a.backend.select()?) } else { None };
    let run = tolerance::write_tolerance(&tol, backend.as_deref(), shard, &a.out, &Reporter::new("tolerance"))?;
    report(a.json, &run.meta, &run.summary, &a.out)
}

pub(super) fn sensitivity(a: SensitivityArgs) -> Result<()> {
    if !(0..=100_000).contains(&a.bootstrap) {
        return Err(InputError(format!("--bootstrap {}: expected 0..=100000 resamples", a.bootstrap)).into());
    }
    let tol = tolerance::load(&a.spec)?;
    let run = tolerance::write_sensitivity(&tol, a.bootstrap as usize, &a.out)?;
    report(a.json, &run.meta, &run.table, &a.out)
}

pub(super) fn trigger(a: TriggerArgs) -> Result<()> {
    let shard = match &a.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::WHOLE,
    };
    let sweep = match pantoscope::atlas::spec::load_any(&a.spec)? {
        pantoscope::atlas::spec::AnySweep::Friction(s) => s,
        pantoscope::atlas::spec::AnySweep::Rail(_) => {
            return Err(
                InputError(format!("{}: a rail sweep; trigger maps are of friction sweeps", a.spec.display())).into()
            )
        }
    };
    let opts = pantoscope::trigger::TriggerOptions {
        from_mm: a.from_mm,
        to_mm: a.to_mm,
        rungs: a.rungs,
        bisect: a.bisect,
        dip_s: a.dip_s,
        dip_at_s: a.dip_at_s,
    };
    opts.check(sweep.run.t_s).map_err(InputError)?;
    let cells = shard.range(sweep.cells()).len();
    let cfg = pantoscope::RunConfig::new(sweep.run.t_s, sweep.run.dt_s);
    let v = cells * (opts.rungs + 1);
    note(format!(
        "trigger {}: {cells} cells x {} rungs = {v} variants of {} steps ({:.2e} variant-steps), then up to {} bisection passes",
        sweep.name,
        opts.rungs + 1,
        cfg.steps,
        v as f64 * cfg.steps as f64,
        opts.bisect
    ));
    let backend = a.backend.select()?;
    let reporter = Reporter::new("trigger");
    let run = pantoscope::trigger::write_trigger(&sweep, backend.as_ref(), &opts, shard, &a.out, &reporter)?;
    report(a.json, &run.meta, &run.summary, &a.out)
}

pub(super) fn criticality(a: CriticalityArgs) -> Result<()> {
    use pantoscope::trigger::criticality::{self, RampOptions};
    let opts = RampOptions { width: a.width, steps: a.steps, segment_s: a.hold_s, dt_s: a.dt, verify_s: a.verify_s };
    opts.check().map_err(InputError)?;
    let run = match (&a.design, &a.sweep) {
        (Some(d), None) => {
            let side = match a.side {
                SideArg::Kb => pantoscope::Side::Kb,
                SideArg::Kf => pantoscope::Side::Kf,
                SideArg::Both => return Err(InputError("--side: ramp one side, kb or kf".into()).into()),
            };
            let model = pantoscope::load_design(d)?;
            criticality::write_design(&model, d, side, &opts, &a.out, &Reporter::new("criticality"))?
        }
        (None, Some(p)) => match pantoscope::atlas::spec::load_any(p)? {
            pantoscope::atlas::spec::AnySweep::Friction(s) => {
                criticality::write_sweep(&s, a.points, &opts, &a.out, &Reporter::new("criticality"))?
            }
            pantoscope::atlas::spec::AnySweep::Rail(_) => {
                return Err(InputError(format!("{}: a rail sweep; criticality ramps friction", p.display())).into())
            }
        },
        _ => return Err(InputError("give --design DESIGN or --sweep SPEC".into()).into()),
    };
    report(a.json, &run.meta, &run.summary, &a.out)
}

/// Print a run: its metadata as JSON, or its summary lines and the files written.
fn report(json: bool, meta: &serde_json::Value, lines: &[String], out: &std::path::Path) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(meta)?);
    } else {
        for l in lines {
            println!("{l}");
        }
        println!("{}", wrote(out));
    }
    Ok(())
}
