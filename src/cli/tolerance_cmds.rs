//! Beyond the linear boundary: `trigger` (how large a dip starts flutter), `tolerance` and
//! `sensitivity` (manufacturing tolerances of a design or over a sweep).

use anyhow::Result;
use pantoscope::atlas::Shard;
use pantoscope::tolerance::{self, spec::Nominal};

use super::progress::{note, Reporter};
use super::{
    wrote, ContinuationArgs, CriticalityArgs, InputError, SensitivityArgs, SideArg, ToleranceArgs, TriggerArgs,
};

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
    if matches!(tol.nominal, Nominal::Design { .. }) && shard != Shard::WHOLE {
        return Err(InputError("--shard splits a sweep's cells; this spec names one design".into()).into());
    }
    if a.tail {
        if a.shard.is_some() || a.samples.is_some() {
            return Err(InputError("--tail samples around the design point: no --shard or --samples".into()).into());
        }
        let opts = tolerance::tail::TailOptions {
            max_samples: a.tail_samples,
            rel_half_width: a.tail_precision,
            seed: tol.seed as u64,
        };
        opts.check().map_err(InputError)?;
        let run = tolerance::tail::write_tail(&tol, &opts, &a.out)?;
        return report(a.json, &run.meta, &run.summary, &a.out);
    }
    let backend = if tol.nonlinear { Some(a.backend.select()?) } else { None };
    let plan = tolerance::run::plan(&tol, shard, backend.as_deref())?;
    plan.check(a.allow_large)?;
    note(plan.describe());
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
    opts.check(sweep.run.t_s, sweep.run.dt_s).map_err(InputError)?;
    let backend = a.backend.select()?;
    let plan = pantoscope::trigger::plan(&sweep, &opts, shard, backend.as_ref())?;
    plan.check(a.allow_large)?;
    note(plan.describe());
    let reporter = Reporter::new("trigger");
    let run = pantoscope::trigger::write_trigger(&sweep, backend.as_ref(), &opts, shard, &a.out, &reporter)?;
    report(a.json, &run.meta, &run.summary, &a.out)
}

pub(super) fn criticality(a: CriticalityArgs) -> Result<()> {
    use pantoscope::trigger::criticality::{self, RampOptions};
    let lifetimes = a.lifetimes.then(|| pantoscope::trigger::lifetime::LifetimeOptions {
        starts: a.starts,
        hold_s: a.lifetime_s,
        dt_s: a.dt,
        ..Default::default()
    });
    let opts = RampOptions {
        width: a.width.unwrap_or(RampOptions::default().width),
        steps: a.steps,
        segment_s: a.hold_s,
        dt_s: a.dt,
        verify_s: a.verify_s,
        adapt: a.width.is_none(),
        lifetimes,
    };
    opts.check().map_err(InputError)?;
    let run = match (&a.design, &a.sweep) {
        (Some(d), None) => {
            let side = match a.side {
                SideArg::Kb => pantoscope::Side::Kb,
                SideArg::Kf => pantoscope::Side::Kf,
                SideArg::Both => return Err(InputError("--side: ramp one side, kb or kf".into()).into()),
            };
            let model = pantoscope::load_design(d)?;
            let plan = criticality::plan(&model, &opts, 1, 1)?;
            plan.check(a.allow_large)?;
            note(plan.describe());
            criticality::write_design(&model, d, side, &opts, &a.out, &Reporter::new("criticality"))?
        }
        (None, Some(p)) => match pantoscope::atlas::spec::load_any(p)? {
            pantoscope::atlas::spec::AnySweep::Friction(s) => {
                // The polylines are known once the boundary is found: the estimate is per one.
                let mut plan = criticality::plan(&s.base, &opts, a.points, a.points)?;
                plan.estimate.what += " a boundary polyline";
                plan.check(a.allow_large)?;
                note(plan.describe());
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

pub(super) fn continuation(a: ContinuationArgs) -> Result<()> {
    use pantoscope::trigger::orbit::{write_branch, OrbitOptions};
    let model = pantoscope::load_design(&a.design)?;
    let opts = OrbitOptions { dt_s: a.dt, ..Default::default() };
    let run = write_branch(&model, &a.design, a.from, a.to, a.steps, &opts, &a.out)?;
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
