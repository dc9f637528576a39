//! `atlas`, `merge` and `compare`: parse, run the atlas pipeline on the spec's sweep kind, print.

use anyhow::Result;

use super::progress::{note, Reporter};
use super::{wrote, AtlasArgs, CompareArgs, InputError, MergeArgs};
use pantoscope::atlas::{self, plots, spec, Shard, SweepKind};

pub(super) fn atlas(a: AtlasArgs) -> Result<()> {
    let shard = match &a.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::WHOLE,
    };
    match spec::load_any(&a.spec)? {
        spec::AnySweep::Friction(mut sweep) => {
            if a.linear_only {
                sweep.run.nonlinear = false;
            }
            refine_option(&mut sweep, a.refine)?;
            // Read the overlay before computing, so a bad file fails in seconds, not after the run.
            let measured = match &a.measured {
                Some(p) if sweep.axes.len() >= 2 => {
                    let (points, dropped) = plots::read_measured(&sweep, p).map_err(|e| InputError(e.to_string()))?;
                    if dropped > 0 {
                        super::progress::note(format!(
                            "{}: {dropped} of {} rows measured at other conditions than this sweep's: not drawn",
                            p.display(),
                            dropped + points.len()
                        ));
                    }
                    points
                }
                Some(_) => return Err(InputError("--measured needs a sweep with at least two axes".into()).into()),
                None => Vec::new(),
            };
            run_atlas(&sweep, &a, shard, &measured)
        }
        spec::AnySweep::Rail(sweep) => {
            if a.linear_only || a.measured.is_some() || a.refine.is_some() {
                return Err(InputError(
                    "a rail atlas takes no --linear-only, --measured or --refine (those are for friction atlases)"
                        .into(),
                )
                .into());
            }
            run_atlas(&sweep, &a, shard, &[])
        }
    }
}

/// `--refine LEVELS` over the spec's `[run] refine`.
fn refine_option(sweep: &mut pantoscope::atlas::Sweep, levels: Option<u32>) -> Result<()> {
    let max = pantoscope::atlas::spec::MAX_REFINE_LEVELS;
    match levels {
        None => {}
        Some(0) => sweep.run.refine = None,
        Some(n) if n > max => return Err(InputError(format!("--refine {n}: expected 0 (off) to {max} levels")).into()),
        Some(_) if !sweep.run.nonlinear => {
            return Err(InputError("--refine refines the time integration: not with --linear-only".into()).into())
        }
        Some(n) => sweep.run.refine = Some(n),
    }
    Ok(())
}

fn run_atlas<K: SweepKind>(sweep: &K, a: &AtlasArgs, shard: Shard, measured: &[(f64, f64, bool)]) -> Result<()> {
    let estimate = sweep.estimate(shard);
    estimate.check(a.allow_large)?;
    note(estimate.describe());
    let backend = if sweep.needs_backend() { Some(a.backend.select()?) } else { None };
    if !super::progress::quiet() {
        let rate = sweep.rate(backend.as_deref(), shard)?;
        let on = backend.as_ref().map_or("the host (linear only)".to_string(), |b| b.name());
        note(estimate.describe_time(shard.range(sweep.cells()).len() as f64, &rate, &on));
    }
    note(format!(
        "{} {} — {} of {} cells{}, {}",
        sweep.kind(),
        sweep.name(),
        shard.range(sweep.cells()).len(),
        sweep.cells(),
        if shard.count > 1 { format!(" (shard {}/{})", shard.index, shard.count) } else { String::new() },
        backend.as_ref().map_or("linear only".to_string(), |b| format!("on {}", b.name()))
    ));
    let reporter = Reporter::new(sweep.kind());
    let r = atlas::write_atlas(sweep, backend.as_deref(), shard, measured, &a.out, reporter.counter("cells"))?;
    drop(reporter);
    for l in &r.summary {
        println!("{l}");
    }
    println!("{}; {}", r.timing, wrote(&a.out));
    Ok(())
}

/// Merge shards of the kind their folders hold, each against its own spec: atlases and
/// trigger maps against the sweep spec they ran, tolerance maps against the tolerance spec.
pub(super) fn merge(a: MergeArgs) -> Result<()> {
    use pantoscope::atlas::shards::MapKind;
    let kind = MapKind::of_shards(&a.shards)?;
    // A spec of the wrong kind fails to load; the message says which spec the shards need.
    let against = |e: anyhow::Error, what: &str| {
        e.context(format!(
            "{}: {} shards merge against the {what} they were run from",
            a.spec.display(),
            kind.command()
        ))
    };
    let sweep = || spec::load_any(&a.spec).map_err(|e| against(e.into(), "sweep spec"));
    let (cells, summary) = match kind {
        MapKind::Atlas => match sweep()? {
            spec::AnySweep::Friction(s) => {
                let s = match a.shards.first() {
                    Some(first) => atlas::friction::as_sharded(&s, first),
                    None => s,
                };
                (atlas::merge(&s, &a.shards, &a.out)?.cells, Vec::new())
            }
            spec::AnySweep::Rail(s) => (atlas::merge(&s, &a.shards, &a.out)?.cells, Vec::new()),
        },
        MapKind::Trigger => {
            let spec::AnySweep::Friction(sweep) = sweep()? else {
                return Err(InputError(format!(
                    "{}: a rail sweep; trigger shards merge against the friction sweep spec they were run from",
                    a.spec.display()
                ))
                .into());
            };
            let r = pantoscope::trigger::merge::merge(&sweep, &a.shards, &a.out)?;
            (sweep.cells(), r.summary)
        }
        MapKind::Tolerance => {
            let tol = pantoscope::tolerance::load(&a.spec).map_err(|e| against(e.into(), "tolerance spec"))?;
            let r = pantoscope::tolerance::merge::merge(&tol, &a.shards, &a.out)?;
            (r.meta["cells"].as_u64().unwrap_or_default() as usize, r.summary)
        }
    };
    for l in &summary {
        println!("{l}");
    }
    println!("merged {} shards, {cells} cells; {}", a.shards.len(), wrote(&a.out));
    Ok(())
}

pub(super) fn compare(a: CompareArgs) -> Result<()> {
    let designs: Vec<String> = std::iter::once(a.base.clone()).chain(a.variants.iter().cloned()).collect();
    let c = match spec::load_any(&a.sweep)? {
        spec::AnySweep::Friction(mut s) => {
            if a.linear_only {
                s.run.nonlinear = false;
            }
            refine_option(&mut s, a.refine)?;
            compare_on(&s, &designs, &a)?
        }
        spec::AnySweep::Rail(s) => compare_on(&s, &designs, &a)?,
    };
    for l in &c.lines {
        println!("{l}");
    }
    println!("{}", wrote(&a.out));
    Ok(())
}

fn compare_on<K: SweepKind>(sweep: &K, designs: &[String], a: &CompareArgs) -> Result<atlas::Comparison> {
    let mut estimate = sweep.estimate(Shard::WHOLE);
    estimate.what = format!("compare, {} designs x {} cells", designs.len(), sweep.cells());
    estimate.bytes *= designs.len() as f64;
    estimate.variant_steps *= designs.len() as f64;
    estimate.check(a.allow_large)?;
    note(estimate.describe());
    let backend = if sweep.needs_backend() { Some(a.backend.select()?) } else { None };
    if !super::progress::quiet() {
        let rate = sweep.rate(backend.as_deref(), Shard::WHOLE)?;
        let on = backend.as_ref().map_or("the host (linear only)".to_string(), |b| b.name());
        let cells = (designs.len() * sweep.cells()) as f64;
        note(estimate.describe_time(cells, &rate, &on) + " (rates of the first design)");
    }
    let reporter = Reporter::new("compare");
    let (extra, lines) = match &a.tolerance {
        Some(p) => tolerance_columns(p, designs)?,
        None => (Vec::new(), Vec::new()),
    };
    atlas::compare(sweep, designs, backend.as_deref(), &extra, &lines, &a.out, |design, done, total| {
        reporter.set(&format!("{design}: cells"), done, total)
    })
    .map_err(|e| match e.downcast_ref::<InputError>() {
        Some(_) => e.context(format!("{}", a.sweep.display())),
        None => e,
    })
}

/// compare.csv's tolerance columns and the summary lines that read them.
type ToleranceColumns = (Vec<(String, Vec<f64>)>, Vec<String>);

/// P(unstable) of every design under a tolerance spec's scatter, at its operating point: the
/// compare.csv columns, and a line per design with the interval and counts.
fn tolerance_columns(path: &std::path::Path, designs: &[String]) -> Result<ToleranceColumns> {
    use pantoscope::tolerance::{self, spec::Nominal};
    let tol = tolerance::load(path)?;
    let Nominal::Design { text, .. } = &tol.nominal else {
        return Err(InputError(format!(
            "--tolerance {}: compare needs a spec with `design = \"preset:key=value\"` (its overrides are the operating point), not `sweep`",
            path.display()
        ))
        .into());
    };
    let (_, point) = pantoscope::model::preset::split_design(text);
    note(format!(
        "P(unstable) per design under tolerance {} ({} units, at {}), linear, 95 % Wilson interval",
        tol.name,
        tol.samples,
        if point.is_empty() { "each design's own parameters".to_string() } else { point.join(", ") }
    ));
    let mut cols: Vec<(String, Vec<f64>)> =
        ["p_unstable", "p_unstable_lo", "p_unstable_hi", "unstable_units", "valid_units"]
            .iter()
            .map(|n| (n.to_string(), Vec::new()))
            .collect();
    let mut lines = Vec::new();
    for d in designs {
        let mut m = pantoscope::load_design(d)?;
        if let Some(p) = tol.params.iter().find(|p| m.canonical(&p.param).is_none()) {
            return Err(InputError(format!(
                "--tolerance {}: design {d} ({} preset) has no parameter {}",
                path.display(),
                m.name,
                p.param
            ))
            .into());
        }
        pantoscope::model::preset::apply_overrides(&mut m, &point)?;
        let (_, e) = tolerance::run::design(&m, &tol, None)?;
        cols[0].1.push(e.linear.p);
        cols[1].1.push(e.linear.p_lo);
        cols[2].1.push(e.linear.p_hi);
        cols[3].1.push(e.linear.unstable as f64);
        cols[4].1.push((e.linear.units - e.linear.failed) as f64);
        lines.push(format!("P(unstable) of {d}: {}", e.linear.text()));
    }
    if cols[3].1.iter().any(|&k| k < 10.0) {
        lines.push(
            "  where fewer than 10 units are unstable the interval is what is known; `tolerance SPEC --tail` \
             estimates a design's tail (FORM, importance sampling)"
                .to_string(),
        );
    }
    Ok((cols, lines))
}
