//! `atlas` and `merge`.

use anyhow::{Context, Result};
use serde_json::json;

use super::{AtlasArgs, InputError, MergeArgs};
use crate::atlas::{self, plots, spec, Shard, Sweep};
use crate::io::write_atomic;

fn describe(sweep: &Sweep) -> serde_json::Value {
    json!({
        "name": sweep.name,
        "spec": sweep.origin,
        "preset": sweep.base.origin,
        "model": sweep.base.name,
        "kind": sweep.base.kind.key(),
        "fixed": sweep.fixed,
        "parameters": sweep.base.params.iter().collect::<Vec<_>>(),
        "effects": sweep.base.params.effects_iter().collect::<Vec<_>>(),
        "axes": sweep.axes,
        "cells": sweep.cells(),
        "run": sweep.run,
    })
}

fn subtitle(sweep: &Sweep) -> String {
    let fixed: Vec<String> = sweep.fixed.iter().map(|(k, v)| format!("{k} = {v}")).collect();
    if fixed.is_empty() {
        format!("preset {}", sweep.base.origin)
    } else {
        format!("preset {}, {}", sweep.base.origin, fixed.join(", "))
    }
}

pub(super) fn atlas(a: AtlasArgs) -> Result<()> {
    let mut sweep = spec::load(&a.spec)?;
    if a.linear_only {
        sweep.run.nonlinear = false;
    }
    let shard = match &a.shard {
        Some(s) => Shard::parse(s).map_err(InputError)?,
        None => Shard::WHOLE,
    };
    let backend = if sweep.run.nonlinear {
        Some(crate::backend::select(a.backend, a.precision.into(), a.allow_software_gpu)?)
    } else {
        None
    };
    let range = shard.range(sweep.cells());
    if !a.quiet {
        eprintln!(
            "pantoscope: atlas {} — {} of {} cells{}, {}",
            sweep.name,
            range.len(),
            sweep.cells(),
            if shard.count > 1 { format!(" (shard {}/{})", shard.index, shard.count) } else { String::new() },
            backend.as_ref().map_or("linear only".to_string(), |b| format!("nonlinear on {}", b.name()))
        );
    }
    let progress = atlas::progress_reporter(a.quiet, "atlas".into());
    let (cells, timings) = atlas::run(&sweep, backend.as_deref(), shard, progress)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let csv = format!("{}\n{}", atlas::csv_header(&sweep).join(","), atlas::csv_rows(&sweep, &cells));
    write_atomic(&a.out.join("atlas.csv"), csv.as_bytes())?;
    let files =
        if shard == Shard::WHOLE { plots::render(&sweep, &cells, &subtitle(&sweep), &a.out)? } else { Vec::new() };
    let failed = cells.iter().filter(|c| c.failed()).count();
    let meta = json!({
        "pantoscope_version": crate::VERSION,
        "sweep": describe(&sweep),
        "shard": shard,
        "backend": backend.as_ref().map(|b| b.name()),
        "precision": backend.as_ref().map_or("f64 (linear)", |b| b.precision().label()),
        "timings_s": timings,
        "failed_cells": failed,
        "files": std::iter::once("atlas.csv".to_string()).chain(files.iter().cloned()).collect::<Vec<_>>(),
    });
    write_atomic(&a.out.join("atlas.json"), serde_json::to_string_pretty(&meta)?.as_bytes())?;
    summary(&sweep, &cells);
    println!(
        "{} cells in {:.1} s (linear {:.1} s, nonlinear {:.1} s); {} failed; wrote {}/atlas.csv{}",
        cells.len(),
        timings.linear_s + timings.nonlinear_s,
        timings.linear_s,
        timings.nonlinear_s,
        failed,
        a.out.display(),
        files.iter().map(|f| format!(", {f}")).collect::<String>()
    );
    Ok(())
}

/// The stable fractions and, along mu, the KB boundary per row of the other axis.
fn summary(sweep: &Sweep, cells: &[atlas::CellResult]) {
    let ok: Vec<_> = cells.iter().filter(|c| !c.failed()).collect();
    if ok.is_empty() {
        return;
    }
    let lin = ok.iter().filter(|c| c.linear_re <= 0.0).count() as f64 / ok.len() as f64;
    print!("linearly stable: {:.1} % of cells", 100.0 * lin);
    let with = ok.iter().filter_map(|c| c.outcome).collect::<Vec<_>>();
    if !with.is_empty() {
        let st =
            with.iter().filter(|o| !o.class.is_unstable() && o.class != crate::sim::Class::NonFinite).count() as f64;
        print!("; stable in time integration: {:.1} %", 100.0 * st / with.len() as f64);
    }
    println!();
    let kb = atlas::kb_boundaries(sweep, cells);
    if !kb.is_empty() {
        let found: Vec<f64> = kb.iter().filter_map(|k| k.1).collect();
        if found.is_empty() {
            println!("no KB boundary on the grid");
        } else {
            let lo = found.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = found.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            println!(
                "linear KB boundary over {} = {}..{}: mu from {lo:.4} to {hi:.4} ({} of {} rows cross)",
                sweep.axes[1].param,
                kb[0].0,
                kb[kb.len() - 1].0,
                found.len(),
                kb.len()
            );
        }
    }
}

pub(super) fn merge(a: MergeArgs) -> Result<()> {
    let sweep = spec::load(&a.spec)?;
    let texts = a
        .shards
        .iter()
        .map(|d| {
            std::fs::read_to_string(d.join("atlas.csv"))
                .with_context(|| format!("cannot read {}/atlas.csv", d.display()))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut metas = Vec::new();
    for d in &a.shards {
        let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("atlas.json"))?)
            .with_context(|| format!("{}/atlas.json is not valid JSON", d.display()))?;
        metas.push(m);
    }
    let here = describe(&sweep);
    for (d, m) in a.shards.iter().zip(&metas) {
        if m["sweep"]["axes"] != here["axes"]
            || m["sweep"]["parameters"] != here["parameters"]
            || m["sweep"]["run"] != here["run"]
        {
            return Err(InputError(format!("{}: this shard was computed from a different sweep", d.display())).into());
        }
    }
    let csv = atlas::merge_csv(&sweep, &texts)?;
    std::fs::create_dir_all(&a.out)?;
    write_atomic(&a.out.join("atlas.csv"), csv.as_bytes())?;
    let cells = atlas::parse_csv(&sweep, &csv)?;
    let files = plots::render(&sweep, &cells, &subtitle(&sweep), &a.out)?;
    let sum = |k: &str| metas.iter().map(|m| m["timings_s"][k].as_f64().unwrap_or(0.0)).sum::<f64>();
    let meta = json!({
        "pantoscope_version": crate::VERSION,
        "sweep": here,
        "merged_from": a.shards.iter().map(|d| d.display().to_string()).collect::<Vec<_>>(),
        "backend": metas.first().map(|m| m["backend"].clone()),
        "precision": metas.first().map(|m| m["precision"].clone()),
        "timings_s": { "linear_s": sum("linear_s"), "nonlinear_s": sum("nonlinear_s") },
        "failed_cells": cells.iter().filter(|c| c.failed()).count(),
        "files": std::iter::once("atlas.csv".to_string()).chain(files.iter().cloned()).collect::<Vec<_>>(),
    });
    write_atomic(&a.out.join("atlas.json"), serde_json::to_string_pretty(&meta)?.as_bytes())?;
    println!("merged {} shards, {} cells, into {}/atlas.csv", a.shards.len(), cells.len(), a.out.display());
    Ok(())
}
