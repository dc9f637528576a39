//! `atlas` and `merge`.

use anyhow::{Context, Result};
use serde_json::json;

use super::{AtlasArgs, CompareArgs, InputError, MergeArgs};
use crate::atlas::{self, plots, spec, Shard, Sweep};
use crate::io::{write_atomic, write_json};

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
    let mut sweep = match spec::load_any(&a.spec)? {
        spec::AnySweep::Friction(s) => s,
        spec::AnySweep::Rail(r) => return rail_atlas(a, r),
    };
    if a.linear_only {
        sweep.run.nonlinear = false;
    }
    let shard = match &a.shard {
        Some(s) => Shard::parse(s).map_err(InputError)?,
        None => Shard::WHOLE,
    };
    // Read the overlay before computing, so a bad file fails in seconds, not after the run.
    let measured = match &a.measured {
        Some(p) if sweep.axes.len() >= 2 => plots::read_measured(&sweep, p).map_err(|e| InputError(e.to_string()))?,
        Some(_) => return Err(InputError("--measured needs a sweep with at least two axes".into()).into()),
        None => Vec::new(),
    };
    let backend = if sweep.run.nonlinear { Some(a.backend.select()?) } else { None };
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
    let files = if shard == Shard::WHOLE {
        plots::render(&sweep, &cells, &subtitle(&sweep), &measured, &a.out)?
    } else {
        Vec::new()
    };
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
    write_json(&a.out.join("atlas.json"), &meta)?;
    if shard == Shard::WHOLE {
        summary(&sweep, &cells);
    }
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
            // Axis values come from log spacing: print them to 6 decimals, trailing zeros cut.
            let short = |v: f64| {
                let t = format!("{v:.6}");
                t.trim_end_matches('0').trim_end_matches('.').to_string()
            };
            println!(
                "linear KB boundary over {} = {}..{}: mu from {lo:.4} to {hi:.4} ({} of {} rows cross)",
                sweep.axes[1].param,
                short(kb[0].0),
                short(kb[kb.len() - 1].0),
                found.len(),
                kb.len()
            );
        }
    }
}

pub(super) fn merge(a: MergeArgs) -> Result<()> {
    let sweep = match spec::load_any(&a.spec)? {
        spec::AnySweep::Friction(s) => s,
        spec::AnySweep::Rail(r) => return rail_merge(a, r),
    };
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
    let files = plots::render(&sweep, &cells, &subtitle(&sweep), &[], &a.out)?;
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
    write_json(&a.out.join("atlas.json"), &meta)?;
    println!("merged {} shards, {} cells, into {}/atlas.csv", a.shards.len(), cells.len(), a.out.display());
    Ok(())
}

/// `preset` or `preset:key=value,key=value`.
fn design(spec: &str) -> Result<crate::model::Model> {
    let (name, sets) = match spec.split_once(':') {
        Some((n, s)) => (n, s.split(',').map(|x| x.trim().to_string()).filter(|x| !x.is_empty()).collect::<Vec<_>>()),
        None => (spec, Vec::new()),
    };
    let mut m = crate::model::preset::load(name)?;
    crate::model::preset::apply_overrides(&mut m, &sets)?;
    Ok(m)
}

pub(super) fn compare(a: CompareArgs) -> Result<()> {
    use crate::render::heatmap::{render_heatmaps, Heatmap, Scale};
    use plotters::style::RGBColor;

    let mut sweep = match spec::load_any(&a.sweep)? {
        spec::AnySweep::Friction(s) => s,
        spec::AnySweep::Rail(r) => return rail_compare(a, r),
    };
    if a.linear_only {
        sweep.run.nonlinear = false;
    }
    if sweep.axes.len() != 2 {
        return Err(InputError(format!(
            "{}: compare needs a 2-axis sweep, this one has {}",
            a.sweep.display(),
            sweep.axes.len()
        ))
        .into());
    }
    let labels: Vec<String> = std::iter::once(a.base.clone()).chain(a.variants.iter().cloned()).collect();
    let designs = labels.iter().map(|l| design(l)).collect::<Result<Vec<_>>>()?;
    // Every design must have the sweep's axes.
    for (l, d) in labels.iter().zip(&designs) {
        for ax in &sweep.axes {
            if d.params.index(&ax.param).is_none() {
                return Err(InputError(format!("{l}: has no parameter `{}` for the sweep's axis", ax.param)).into());
            }
        }
    }
    let backend = if sweep.run.nonlinear { Some(a.backend.select()?) } else { None };
    let mut results = Vec::new();
    let fixed: Vec<String> = sweep.fixed.iter().map(|(k, v)| format!("{k}={v}")).collect();
    for (l, d) in labels.iter().zip(&designs) {
        let mut sw = sweep.clone();
        sw.base = d.clone();
        // The spec's [fixed] overrides hold for every design, as for the atlas itself.
        crate::model::preset::apply_overrides(&mut sw.base, &fixed)
            .map_err(|e| InputError(format!("{l}: [fixed]: {e}")))?;
        let progress = atlas::progress_reporter(a.quiet, format!("compare {l}"));
        let (cells, _) = atlas::run(&sw, backend.as_deref(), Shard::WHOLE, progress)?;
        results.push((sw, cells));
    }
    std::fs::create_dir_all(&a.out)?;
    // Table.
    let mut csv =
        crate::io::Csv::new(&["design", "linear_stable_fraction", "nonlinear_stable_fraction", "kb_boundary_mu_at_a0"]);
    let mut rows = Vec::new();
    for (l, (sw, cells)) in labels.iter().zip(&results) {
        let ok: Vec<_> = cells.iter().filter(|c| !c.failed()).collect();
        let lin = ok.iter().filter(|c| c.linear_re <= 0.0).count() as f64 / ok.len().max(1) as f64;
        let nl: Vec<_> = ok.iter().filter_map(|c| c.outcome).collect();
        let nls = if nl.is_empty() {
            f64::NAN
        } else {
            nl.iter().filter(|o| o.class == crate::sim::Class::Decays).count() as f64 / nl.len() as f64
        };
        let mut at0 = sw.base.clone();
        if at0.params.index("a_mm").is_some() {
            at0.params.set("a_mm", 0.0).map_err(anyhow::Error::msg)?;
        }
        let kb = crate::linear::boundary(&at0, crate::linear::Side::Kb, Default::default())?.mu().unwrap_or(f64::NAN);
        csv.row(&[
            crate::io::Cell::S(l.clone()),
            crate::io::Cell::F(lin),
            crate::io::Cell::F(nls),
            crate::io::Cell::F(kb),
        ]);
        rows.push((l.clone(), lin, nls, kb));
    }
    csv.write(&a.out.join("compare.csv"))?;
    // Side-by-side maps on one scale.
    let (ax, ay) = (&sweep.axes[0], &sweep.axes[1]);
    let grid = |cells: &[atlas::CellResult], f: &dyn Fn(&atlas::CellResult) -> f64| -> Vec<Vec<f64>> {
        (0..ay.values.len())
            .map(|iy| (0..ax.values.len()).map(|ix| f(&cells[ix * ay.values.len() + iy])).collect())
            .collect()
    };
    let panel = |title: String, values: Vec<Vec<f64>>, boundary: Option<Vec<Vec<f64>>>| Heatmap {
        title,
        x: ax.values.clone(),
        y: ay.values.clone(),
        x_log: ax.spacing == spec::Spacing::Log,
        y_log: ay.spacing == spec::Spacing::Log,
        x_label: ax.label(),
        y_label: ay.label(),
        values,
        boundary,
        labels: Vec::new(),
        vlines: if ax.param == "mu" { vec![0.0] } else { Vec::new() },
        points: Vec::new(),
    };
    let limit = results
        .iter()
        .flat_map(|(_, c)| c.iter().map(|x| x.linear_re.abs()))
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
        .clamp(1e-3, 20.0);
    let lin_panels: Vec<Heatmap> = labels
        .iter()
        .zip(&results)
        .map(|(l, (_, c))| panel(l.clone(), grid(c, &|x| x.linear_re), Some(grid(c, &|x| x.linear_re))))
        .collect();
    let n = lin_panels.len();
    let png = render_heatmaps(
        "countermeasures: linear Re(λ)max on one scale, stability boundary in black",
        &lin_panels,
        n.min(3),
        &Scale::Diverging { limit, label: "Re(λ)max [1/s]".into() },
        (460, 380),
    )?;
    write_atomic(&a.out.join("compare_linear.png"), &png)?;
    // Difference maps against the base (linear stability).
    let base = &results[0].1;
    let diff_panels: Vec<Heatmap> = labels[1..]
        .iter()
        .zip(&results[1..])
        .map(|(l, (_, c))| {
            let code = |i: usize| {
                let (b, v) = (&base[i], &c[i]);
                if b.failed() || v.failed() {
                    return f64::NAN;
                }
                match (b.linear_re > 0.0, v.linear_re > 0.0) {
                    (false, false) => 0.0,
                    (true, true) => 1.0,
                    (true, false) => 2.0,
                    (false, true) => 3.0,
                }
            };
            let values = (0..ay.values.len())
                .map(|iy| (0..ax.values.len()).map(|ix| code(ix * ay.values.len() + iy)).collect())
                .collect();
            panel(format!("{l} vs {}", labels[0]), values, None)
        })
        .collect();
    let png = render_heatmaps(
        "countermeasures: change of linear stability against the base",
        &diff_panels,
        diff_panels.len().min(3),
        &Scale::Categories(vec![
            (RGBColor(235, 235, 235), "stable in both".into()),
            (RGBColor(150, 150, 150), "unstable in both".into()),
            (RGBColor(26, 152, 80), "stabilised".into()),
            (RGBColor(215, 48, 39), "destabilised".into()),
        ]),
        (460, 380),
    )?;
    write_atomic(&a.out.join("compare_difference.png"), &png)?;
    let meta = json!({
        "pantoscope_version": crate::VERSION,
        "sweep": describe(&sweep),
        "designs": labels,
        "backend": backend.as_ref().map(|b| b.name()),
        "table": rows.iter().map(|r| json!({"design": r.0, "linear_stable_fraction": r.1, "nonlinear_stable_fraction": r.2, "kb_boundary_mu_at_a0": r.3})).collect::<Vec<_>>(),
        "files": ["compare.csv", "compare_linear.png", "compare_difference.png"],
    });
    write_json(&a.out.join("compare.json"), &meta)?;
    println!("{:<40} {:>14} {:>17} {:>14}", "design", "linear stable", "nonlinear stable", "KB mu at a=0");
    for (l, lin, nls, kb) in &rows {
        println!("{:<40} {:>13.1}% {:>16.1}% {:>14.4}", l, 100.0 * lin, 100.0 * nls, kb);
    }
    println!("wrote {}/compare.csv, compare_linear.png, compare_difference.png, compare.json", a.out.display());
    Ok(())
}

/// `atlas` over a rail preset: contact-force statistics per cell.
fn rail_atlas(a: AtlasArgs, sweep: spec::RailSweep) -> Result<()> {
    if a.linear_only || a.measured.is_some() {
        return Err(InputError(
            "a rail atlas takes no --linear-only or --measured (those are for friction atlases)".into(),
        )
        .into());
    }
    let shard = match &a.shard {
        Some(s) => Shard::parse(s).map_err(InputError)?,
        None => Shard::WHOLE,
    };
    let backend = a.backend.select()?;
    if !a.quiet {
        eprintln!("pantoscope: rail atlas {} — {} cells on {}", sweep.name, sweep.cells(), backend.name());
    }
    let progress = atlas::progress_reporter(a.quiet, "rail atlas".into());
    let (cells, secs) = atlas::rail::run(&sweep, backend.as_ref(), shard, progress)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    write_atomic(&a.out.join("atlas.csv"), atlas::rail::csv(&sweep, &cells).as_bytes())?;
    let fixed: Vec<String> = sweep.fixed.iter().map(|(k, v)| format!("{k} = {v}")).collect();
    let subtitle = if fixed.is_empty() {
        sweep.base.origin.clone()
    } else {
        format!("{}, {}", sweep.base.origin, fixed.join(", "))
    };
    let files =
        if shard == Shard::WHOLE { atlas::rail::render(&sweep, &cells, &subtitle, &a.out)? } else { Vec::new() };
    let failed = cells.iter().filter(|c| c.error.is_some()).count();
    let non_finite = cells.iter().filter(|c| c.stats.is_some_and(|s| s.non_finite)).count();
    let meta = json!({
        "pantoscope_version": crate::VERSION,
        "sweep": {
            "name": sweep.name,
            "spec": sweep.origin,
            "preset": sweep.base.origin,
            "model": sweep.base.name,
            "kind": "rigid-rail",
            "parameters": sweep.base.params_json(),
            "fixed": sweep.fixed,
            "axes": sweep.axes,
            "cells": sweep.cells(),
            "dt_s": sweep.dt_s,
        },
        "shard": shard,
        "backend": backend.name(),
        "precision": backend.precision().label(),
        "timings_s": { "runs": secs },
        "failed_cells": failed,
        "non_finite_cells": non_finite,
        "files": std::iter::once("atlas.csv".to_string()).chain(files.iter().cloned()).collect::<Vec<_>>(),
    });
    write_json(&a.out.join("atlas.json"), &meta)?;
    let lossy = cells.iter().filter(|c| c.stats.is_some_and(|s| !s.non_finite && s.contact_loss_pct > 0.0)).count();
    println!(
        "{} cells in {:.1} s; contact lost in {lossy} cells; {failed} failed, {non_finite} non-finite; wrote {}/atlas.csv{}",
        cells.len(),
        secs,
        a.out.display(),
        files.iter().map(|f| format!(", {f}")).collect::<String>()
    );
    Ok(())
}

/// `compare` over a rail sweep: every design's statistics on the same axes and scale, and the
/// change of contact loss against the base.
fn rail_compare(a: CompareArgs, sweep: spec::RailSweep) -> Result<()> {
    use crate::render::heatmap::{render_heatmaps, Scale};
    if sweep.axes.len() != 2 {
        return Err(InputError(format!(
            "{}: compare needs a 2-axis sweep, this one has {}",
            a.sweep.display(),
            sweep.axes.len()
        ))
        .into());
    }
    let backend = a.backend.select()?;
    let labels: Vec<String> = std::iter::once(a.base.clone()).chain(a.variants.iter().cloned()).collect();
    let fixed: Vec<String> = sweep.fixed.iter().map(|(k, v)| format!("{k}={v}")).collect();
    let mut results = Vec::new();
    for l in &labels {
        let (name, sets) = match l.split_once(':') {
            Some((n, s)) => (n, s.split(',').map(|x| x.trim().to_string()).filter(|x| !x.is_empty()).collect()),
            None => (l.as_str(), Vec::new()),
        };
        let mut base = crate::rail::load(name)?;
        base.apply_overrides(&fixed).map_err(|e| InputError(format!("{l}: [fixed]: {e}")))?;
        base.apply_overrides(&sets)?;
        for ax in &sweep.axes {
            if base.param_spec(&ax.param).is_none() {
                return Err(InputError(format!("{l}: has no parameter `{}` for the sweep's axis", ax.param)).into());
            }
        }
        let sw = spec::RailSweep { base, ..sweep.clone() };
        let progress = atlas::progress_reporter(a.quiet, format!("compare {l}"));
        let (cells, _) = atlas::rail::run(&sw, backend.as_ref(), Shard::WHOLE, progress)?;
        results.push((sw, cells));
    }
    std::fs::create_dir_all(&a.out)?;
    let mut csv = crate::io::Csv::new(&[
        "design",
        "cells_with_contact_loss_fraction",
        "mean_contact_loss_pct",
        "mean_filtered_std_n",
        "max_filtered_max_n",
    ]);
    let mut table = Vec::new();
    for (l, (_, cells)) in labels.iter().zip(&results) {
        let ok: Vec<_> = cells.iter().filter_map(|c| c.stats).filter(|s| !s.non_finite).collect();
        let n = ok.len().max(1) as f64;
        let lossy = ok.iter().filter(|s| s.contact_loss_pct > 0.0).count() as f64 / n;
        let loss = ok.iter().map(|s| s.contact_loss_pct).sum::<f64>() / n;
        let std = ok.iter().map(|s| s.filtered.std_n).sum::<f64>() / n;
        let max = ok.iter().map(|s| s.filtered.max_n).fold(f64::NAN, f64::max);
        csv.row(&[
            crate::io::Cell::S(l.clone()),
            crate::io::Cell::F(lossy),
            crate::io::Cell::F(loss),
            crate::io::Cell::F(std),
            crate::io::Cell::F(max),
        ]);
        table.push(json!({"design": l, "cells_with_contact_loss_fraction": lossy, "mean_contact_loss_pct": loss,
            "mean_filtered_std_n": std, "max_filtered_max_n": max}));
        println!(
            "{l:<50} contact lost in {:>5.1} % of cells, mean loss {loss:>5.1} %, mean std (20 Hz) {std:>6.1} N",
            100.0 * lossy
        );
    }
    csv.write(&a.out.join("compare.csv"))?;
    let std_col = atlas::rail::FIGURES[0].1;
    let loss_col = atlas::rail::FIGURES[1].1;
    let mut std_panels = Vec::new();
    for (l, (sw, cells)) in labels.iter().zip(&results) {
        let mut p = atlas::rail::panels(sw, &atlas::rail::stat(cells, std_col)).remove(0);
        p.title = l.clone();
        std_panels.push(p);
    }
    let hi = std_panels
        .iter()
        .flat_map(|p| p.values.iter().flatten().copied())
        .filter(|v| v.is_finite())
        .fold(1.0, f64::max);
    let png = render_heatmaps(
        "countermeasures: std of the contact force (20 Hz) on one scale",
        &std_panels,
        std_panels.len().min(3),
        &Scale::Sequential { lo: 0.0, hi, label: "std of f_c, 20 Hz [N]".into() },
        (460, 380),
    )?;
    write_atomic(&a.out.join("compare_std.png"), &png)?;
    let base_cells = &results[0].1;
    let mut diff = Vec::new();
    for (l, (sw, cells)) in labels[1..].iter().zip(&results[1..]) {
        let (b, v) = (atlas::rail::stat(base_cells, loss_col), atlas::rail::stat(cells, loss_col));
        let mut p = atlas::rail::panels(sw, &|c| v(c) - b(c)).remove(0);
        p.title = format!("{l} minus {}", labels[0]);
        diff.push(p);
    }
    let limit = diff
        .iter()
        .flat_map(|p| p.values.iter().flatten().map(|v| v.abs()))
        .filter(|v| v.is_finite())
        .fold(1.0, f64::max);
    let png = render_heatmaps(
        "countermeasures: change of contact loss against the base (blue: less loss)",
        &diff,
        diff.len().min(3),
        &Scale::Diverging { limit, label: "contact loss change [% points]".into() },
        (460, 380),
    )?;
    write_atomic(&a.out.join("compare_difference.png"), &png)?;
    write_json(
        &a.out.join("compare.json"),
        &json!({
            "pantoscope_version": crate::VERSION,
            "sweep": sweep.origin,
            "kind": "rigid-rail",
            "designs": labels,
            "backend": backend.name(),
            "table": table,
        }),
    )?;
    println!("wrote {}/compare.csv, compare_std.png, compare_difference.png, compare.json", a.out.display());
    Ok(())
}

/// `merge` for rail atlases: the shards' rows in cell order, then the figures.
fn rail_merge(a: MergeArgs, sweep: spec::RailSweep) -> Result<()> {
    let mut texts = Vec::new();
    for d in &a.shards {
        texts.push(
            std::fs::read_to_string(d.join("atlas.csv"))
                .with_context(|| format!("cannot read {}/atlas.csv", d.display()))?,
        );
        let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("atlas.json"))?)
            .with_context(|| format!("{}/atlas.json is not valid JSON", d.display()))?;
        if m["sweep"]["axes"] != json!(sweep.axes)
            || m["sweep"]["parameters"] != sweep.base.params_json()
            || m["sweep"]["dt_s"] != json!(sweep.dt_s)
        {
            return Err(InputError(format!("{}: this shard was computed from a different sweep", d.display())).into());
        }
    }
    let csv = atlas::merge_rows(&atlas::rail::csv_header(&sweep), sweep.cells(), &texts)?;
    std::fs::create_dir_all(&a.out)?;
    write_atomic(&a.out.join("atlas.csv"), csv.as_bytes())?;
    let cells = atlas::rail::parse_csv(&sweep, &csv)?;
    let files = atlas::rail::render(&sweep, &cells, &sweep.base.origin, &a.out)?;
    write_json(
        &a.out.join("atlas.json"),
        &json!({
            "pantoscope_version": crate::VERSION,
            "sweep": { "name": sweep.name, "spec": sweep.origin, "kind": "rigid-rail", "axes": sweep.axes,
                       "parameters": sweep.base.params_json(), "cells": sweep.cells(), "dt_s": sweep.dt_s },
            "merged_from": a.shards.iter().map(|d| d.display().to_string()).collect::<Vec<_>>(),
            "files": std::iter::once("atlas.csv".to_string()).chain(files.iter().cloned()).collect::<Vec<_>>(),
        }),
    )?;
    println!("merged {} shards, {} cells, into {}/atlas.csv", a.shards.len(), cells.len(), a.out.display());
    Ok(())
}
