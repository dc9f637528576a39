//! Rail atlases: contact-force statistics per cell of a sweep over a rail preset (speed x span
//! x support stiffness x a pantograph parameter, ...), on a backend, with the same spec
//! format, CSV/JSON layout and heatmaps as the friction atlases.

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Result};
use serde_json::json;

use super::spec::RailSweep;
use super::{Shard, SweepKind};
use crate::backend::Backend;
use crate::io::{write_atomic, Cell, Csv};
use crate::rail::kernel::RailSetup;
use crate::rail::stats::ContactStats;
use crate::render::heatmap::{render_heatmaps, Heatmap, Scale};

/// Cells integrated per backend call (bounds memory and gives progress).
const CHUNK: usize = 4096;

/// One cell's result: statistics, or why the cell could not run.
#[derive(Debug, Clone)]
pub struct RailCell {
    pub cell: usize,
    pub stats: Option<ContactStats>,
    pub error: Option<String>,
}

/// Run every cell; cells that cannot be built carry their error and are skipped.
pub fn run(
    sweep: &RailSweep,
    backend: &dyn Backend,
    shard: Shard,
    mut progress: impl FnMut(usize, usize),
) -> Result<(Vec<RailCell>, f64)> {
    let range = shard.range(sweep.cells());
    let total = range.len();
    let t = Instant::now();
    let mut out = Vec::with_capacity(total);
    let cells: Vec<usize> = range.collect();
    progress(0, total);
    for chunk in cells.chunks(CHUNK) {
        let built: Vec<Result<RailSetup, String>> = chunk
            .iter()
            .map(|&c| {
                sweep.model(c).map_err(|e| e.to_string()).and_then(|m| RailSetup::new(&m, sweep.dt_s).map_err(|e| e.0))
            })
            .collect();
        let ok: Vec<RailSetup> = built.iter().filter_map(|b| b.as_ref().ok().cloned()).collect();
        let mut stats = backend.run_rail(&ok)?.into_iter();
        for (&cell, b) in chunk.iter().zip(built) {
            out.push(match b {
                Ok(_) => RailCell { cell, stats: stats.next(), error: None },
                Err(e) => RailCell { cell, stats: None, error: Some(e) },
            });
        }
        progress(out.len(), total);
    }
    Ok((out, t.elapsed().as_secs_f64()))
}

/// The CSV header of a rail atlas.
pub fn csv_header(sweep: &RailSweep) -> String {
    let mut header: Vec<String> = vec!["cell".into()];
    header.extend(sweep.axes.iter().map(|a| a.param.clone()));
    header.extend(ContactStats::COLUMNS.iter().map(|s| s.to_string()));
    header.push("non_finite".into());
    header.push("error".into());
    header.join(",")
}

/// Read a rail atlas CSV back (merged shards), for the figures.
pub fn parse_csv(sweep: &RailSweep, text: &str) -> Result<Vec<RailCell>> {
    let mut lines = text.lines();
    let header = csv_header(sweep);
    if lines.next() != Some(header.as_str()) {
        bail!(crate::error::InputError("the rail atlas CSV header does not match the sweep".into()));
    }
    let names: Vec<&str> = header.split(',').collect();
    let na = sweep.axes.len();
    let nv = ContactStats::COLUMNS.len();
    lines
        .enumerate()
        .map(|(k, line)| {
            let f: Vec<&str> = line.split(',').collect();
            let bad = |m: String| crate::error::InputError(format!("rail atlas CSV line {}: {m}", k + 2));
            if f.len() != 1 + na + nv + 2 {
                bail!(bad(format!("expected {} columns", 1 + na + nv + 2)));
            }
            let cell: usize = f[0].parse().map_err(|_| bad(format!("bad cell `{}`", f[0])))?;
            super::friction::check_axes(&sweep.axes, cell, &f[1..=na]).map_err(bad)?;
            let error = (!f[na + nv + 2].is_empty()).then(|| f[na + nv + 2].to_string());
            if error.is_some() || f[na + nv + 1].is_empty() {
                return Ok(RailCell { cell, stats: None, error });
            }
            let non_finite = match f[na + nv + 1] {
                "true" => true,
                "false" => false,
                v => bail!(bad(format!("non_finite = `{v}`: expected true or false"))),
            };
            let v: Vec<f64> = f[1 + na..1 + na + nv]
                .iter()
                .enumerate()
                .map(|(i, x)| {
                    super::friction::number(x)
                        .map_err(|x| bad(format!("{} = `{x}` is not a number", names[1 + na + i])).into())
                })
                .collect::<Result<_>>()?;
            Ok(RailCell { cell, stats: Some(ContactStats::from_values(&v, non_finite)), error: None })
        })
        .collect()
}

/// The tidy CSV: axis values, the statistics (empty where a cell failed), non_finite, error.
pub fn csv(sweep: &RailSweep, cells: &[RailCell]) -> String {
    let mut s = csv_header(sweep) + "\n";
    for c in cells {
        let mut row = vec![c.cell.to_string()];
        for (a, i) in sweep.axes.iter().zip(sweep.index(c.cell)) {
            row.push(format!("{:?}", a.values[i]));
        }
        match &c.stats {
            Some(st) => {
                row.extend(st.values().iter().map(|v| if v.is_finite() { format!("{v:?}") } else { String::new() }));
                row.push(st.non_finite.to_string());
            }
            None => {
                row.extend(std::iter::repeat_n(String::new(), ContactStats::COLUMNS.len()));
                row.push(String::new());
            }
        }
        row.push(c.error.as_deref().unwrap_or("").replace([',', '\n'], ";"));
        s += &row.join(",");
        s.push('\n');
    }
    s
}

/// One statistic per figure: name, column index in [`ContactStats::values`], colour scale label.
pub const FIGURES: [(&str, usize, &str); 4] = [
    ("filtered_std", 7, "std of f_c, 20 Hz [N]"),
    ("contact_loss", 12, "contact loss [%]"),
    ("filtered_max", 10, "max of f_c, 20 Hz [N]"),
    ("uplift_at_support", 13, "uplift at supports [mm]"),
];

/// Heatmap panels of one statistic over the first two axes, small multiples over the rest.
pub fn panels(sweep: &RailSweep, value: &dyn Fn(usize) -> f64) -> Vec<Heatmap> {
    let (ax, ay) = (&sweep.axes[0], &sweep.axes[1]);
    let strides: Vec<usize> =
        (0..sweep.axes.len()).map(|k| sweep.axes[k + 1..].iter().map(|a| a.values.len()).product()).collect();
    let pick = |n: usize, k: usize| -> Vec<usize> {
        if n <= k {
            (0..n).collect()
        } else {
            (0..k).map(|i| i * (n - 1) / (k - 1)).collect()
        }
    };
    let combos: Vec<Vec<usize>> = match sweep.axes.len() {
        2 => vec![vec![]],
        3 => pick(sweep.axes[2].values.len(), 16).into_iter().map(|i| vec![i]).collect(),
        _ => {
            let a = pick(sweep.axes[2].values.len(), 4);
            let b = pick(sweep.axes[3].values.len(), 4);
            a.iter().flat_map(|&i| b.iter().map(move |&j| vec![i, j])).collect()
        }
    };
    combos
        .iter()
        .map(|e| {
            let cell = |ix: usize, iy: usize| {
                ix * strides[0]
                    + iy * strides[1]
                    + e.iter().enumerate().map(|(k, &i)| i * strides[2 + k]).sum::<usize>()
            };
            let title: Vec<String> = e
                .iter()
                .enumerate()
                .map(|(k, &i)| format!("{} = {}", sweep.axes[2 + k].param, sweep.axes[2 + k].values[i]))
                .collect();
            Heatmap {
                title: title.join(", "),
                x: ax.values.clone(),
                y: ay.values.clone(),
                x_log: ax.spacing == super::spec::Spacing::Log,
                y_log: ay.spacing == super::spec::Spacing::Log,
                x_label: ax.label(),
                y_label: ay.label(),
                values: (0..ay.values.len())
                    .map(|iy| (0..ax.values.len()).map(|ix| value(cell(ix, iy))).collect())
                    .collect(),
                labels: Vec::new(),
                notes: Vec::new(),
                vlines: Vec::new(),
                points: Vec::new(),
                curves: Vec::new(),
            }
        })
        .collect()
}

/// Value of statistic `col` of a cell (NaN for failed or non-finite cells: drawn hatched).
pub fn stat(cells: &[RailCell], col: usize) -> impl Fn(usize) -> f64 + '_ {
    move |c| {
        let r = cells.get(c).filter(|r| r.cell == c).or_else(|| cells.iter().find(|r| r.cell == c));
        r.and_then(|r| r.stats.as_ref()).map_or(f64::NAN, |s| s.values()[col])
    }
}

/// Write the rail atlas PNGs (2+ axes) into `dir`; returns the file names.
pub fn render(sweep: &RailSweep, cells: &[RailCell], subtitle: &str, dir: &Path) -> Result<Vec<String>> {
    if sweep.axes.len() < 2 {
        return Ok(Vec::new());
    }
    let mut files = Vec::new();
    for (name, col, label) in FIGURES {
        let ps = panels(sweep, &stat(cells, col));
        let vals: Vec<f64> =
            ps.iter().flat_map(|p| p.values.iter().flatten().copied()).filter(|v| v.is_finite()).collect();
        let lo = vals.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let (lo, hi) = match (lo.is_finite(), hi > lo) {
            (true, true) => (lo, hi),
            (true, false) => (0.0, lo.abs().max(1.0)),
            // No finite value: every cell failed or blew up; the map is all hatched.
            (false, _) => (0.0, 1.0),
        };
        let scale = Scale::Sequential { lo, hi, label: label.into() };
        let cols = if ps.len() == 1 { 1 } else { (ps.len() as f64).sqrt().ceil() as usize };
        let px = if ps.len() == 1 { (760, 560) } else { (380, 300) };
        let png = render_heatmaps(&format!("{}: {label} — {subtitle}", sweep.name), &ps, cols, &scale, px)?;
        let file = format!("{name}.png");
        write_atomic(&dir.join(&file), &png)?;
        files.push(file);
    }
    Ok(files)
}

impl SweepKind for RailSweep {
    type Cell = RailCell;

    fn kind(&self) -> &'static str {
        "rail atlas"
    }

    fn name(&self) -> &str {
        &self.name
    }

    fn axes(&self) -> &[super::Axis] {
        &self.axes
    }

    fn needs_backend(&self) -> bool {
        true
    }

    fn run_cells(
        &self,
        backend: Option<&dyn Backend>,
        shard: Shard,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<(Vec<RailCell>, serde_json::Value)> {
        let backend = backend.ok_or_else(|| anyhow::anyhow!("internal: a rail atlas runs on a backend"))?;
        let (cells, secs) = run(self, backend, shard, progress)?;
        Ok((cells, json!({ "runs": secs })))
    }

    fn csv(&self, cells: &[RailCell]) -> String {
        csv(self, cells)
    }

    fn csv_header(&self) -> String {
        csv_header(self)
    }

    fn parse_csv(&self, text: &str) -> Result<Vec<RailCell>> {
        parse_csv(self, text)
    }

    fn describe(&self) -> serde_json::Value {
        json!({
            "name": self.name,
            "spec": self.origin,
            "preset": self.base.origin,
            "model": self.base.name,
            "kind": "rigid-rail",
            "parameters": self.base.params_json(),
            "fixed": self.fixed,
            "axes": self.axes,
            "cells": self.cells(),
            "dt_s": self.dt_s,
        })
    }

    fn fingerprint_keys(&self) -> &'static [&'static str] {
        &["name", "model", "kind", "fixed", "parameters", "axes", "cells", "dt_s"]
    }

    fn counts(&self, cells: &[RailCell]) -> serde_json::Value {
        json!({
            "failed_cells": cells.iter().filter(|c| c.error.is_some()).count(),
            "non_finite_cells": cells.iter().filter(|c| c.stats.is_some_and(|s| s.non_finite)).count(),
        })
    }

    fn precision_label(&self, backend: Option<&dyn Backend>) -> &'static str {
        backend.map_or("-", |b| b.precision().label())
    }

    fn render(&self, cells: &[RailCell], measured: &[(f64, f64, bool)], out: &Path) -> Result<Vec<String>> {
        if !measured.is_empty() {
            bail!("internal: a rail atlas has no measured overlay");
        }
        render(self, cells, &super::subtitle(format!("model {}", self.base.name), &self.fixed), out)
    }

    fn summary(&self, cells: &[RailCell]) -> Vec<String> {
        let lossy = cells.iter().filter(|c| c.stats.is_some_and(|s| !s.non_finite && s.contact_loss_pct > 0.0)).count();
        vec![format!("contact lost in {lossy} of {} cells", cells.len())]
    }

    fn view_panel(&self, title: &str, cells: &[RailCell]) -> crate::render::viewer::MapPanel {
        super::view::rail_panel(self, title, cells)
    }

    fn view_quantities(&self, panels: &[crate::render::viewer::MapPanel]) -> Vec<crate::render::viewer::Quantity> {
        super::view::rail_quantities(panels)
    }

    fn timing_line(&self, cells: &[RailCell], timings: &serde_json::Value) -> String {
        let failed = cells.iter().filter(|c| c.error.is_some()).count();
        let non_finite = cells.iter().filter(|c| c.stats.is_some_and(|s| s.non_finite)).count();
        format!(
            "{} cells in {:.1} s; {failed} failed, {non_finite} non-finite",
            cells.len(),
            timings["runs"].as_f64().unwrap_or(0.0)
        )
    }

    fn rate(&self, backend: Option<&dyn Backend>, shard: Shard) -> Result<crate::resources::Rate> {
        let cells = super::probe_cells(shard.range(self.cells()));
        let t = Instant::now();
        let setups: Vec<RailSetup> =
            cells.iter().filter_map(|&c| RailSetup::new(&self.model(c).ok()?, self.dt_s).ok()).collect();
        let host_s_per_cell = t.elapsed().as_secs_f64() / cells.len().max(1) as f64;
        let mut variant_steps_per_s = 0.0;
        if let (Some(b), false) = (backend, setups.is_empty()) {
            // Shortened runs: a rail cell at creep speed is millions of steps.
            let longest = setups.iter().map(|s| s.steps).max().unwrap_or(1) as usize;
            variant_steps_per_s = super::measure_rate(longest, |steps| {
                let short: Vec<RailSetup> = setups
                    .iter()
                    .map(|s| {
                        let mut s = s.clone();
                        s.steps = s.steps.min(steps as u64);
                        s.window = (s.window.0.min(s.steps / 2), s.steps);
                        s
                    })
                    .collect();
                b.run_rail(&short)?;
                Ok(short.iter().map(|s| s.steps as usize).sum())
            })?;
        }
        Ok(crate::resources::Rate { host_s_per_cell, variant_steps_per_s })
    }

    fn estimate(&self, shard: Shard) -> crate::resources::Estimate {
        let cells = shard.range(self.cells()).len() as f64;
        // A run's state is 2 values per mode in 3 slots, per variant of a chunk.
        let modes = self.base.geometry().n_modes as f64;
        // Each cell's own run length: a speed axis changes it cell by cell.
        let steps: f64 = shard
            .range(self.cells())
            .map(|c| {
                self.model(c).map_or(0.0, |m| {
                    let (_, x_to) = m.window_m();
                    (x_to / (m.speed() * self.dt_s)).floor()
                })
            })
            .sum();
        crate::resources::Estimate {
            what: format!("rail atlas {}, {} cells", self.name, cells),
            bytes: cells * 400.0 + cells.min(CHUNK as f64) * (3.0 * 2.0 * 8.0 * modes + 2048.0),
            variant_steps: steps,
        }
    }

    fn with_design(&self, design: &str) -> Result<RailSweep> {
        let (name, sets) = crate::model::preset::split_design(design);
        let mut base = crate::rail::load(name)?;
        let fixed: Vec<String> = self.fixed.iter().map(|(k, v)| format!("{k}={v}")).collect();
        base.apply_overrides(&fixed).map_err(|e| crate::error::InputError(format!("{design}: [fixed]: {e}")))?;
        base.apply_overrides(&sets)?;
        for ax in &self.axes {
            if base.param_spec(&ax.param).is_none() {
                bail!(crate::error::InputError(format!(
                    "{design}: has no parameter `{}` for the sweep's axis",
                    ax.param
                )));
            }
        }
        Ok(RailSweep { base, ..self.clone() })
    }

    fn compare(
        &self,
        labels: &[String],
        results: &[(RailSweep, Vec<RailCell>)],
        out: &Path,
    ) -> Result<super::Comparison> {
        let mut lines = Vec::new();
        let mut csv = Csv::new(&[
            "design",
            "cells_with_contact_loss_fraction",
            "mean_contact_loss_pct",
            "mean_filtered_std_n",
            "max_filtered_max_n",
        ]);
        let mut table = Vec::new();
        for (l, (_, cells)) in labels.iter().zip(results) {
            let ok: Vec<_> = cells.iter().filter_map(|c| c.stats).filter(|s| !s.non_finite).collect();
            // A design none of whose cells ran has no statistic (NaN), not a perfect 0 % loss.
            let n = if ok.is_empty() { f64::NAN } else { ok.len() as f64 };
            let lossy = ok.iter().filter(|s| s.contact_loss_pct > 0.0).count() as f64 / n;
            let loss = ok.iter().map(|s| s.contact_loss_pct).sum::<f64>() / n;
            let std = ok.iter().map(|s| s.filtered.std_n).sum::<f64>() / n;
            let max = ok.iter().map(|s| s.filtered.max_n).fold(f64::NAN, f64::max);
            csv.row(&[Cell::S(l.clone()), Cell::F(lossy), Cell::F(loss), Cell::F(std), Cell::F(max)]);
            table.push(json!({"design": l, "cells_with_contact_loss_fraction": lossy, "mean_contact_loss_pct": loss,
                "mean_filtered_std_n": std, "max_filtered_max_n": max}));
            lines.push(if ok.is_empty() {
                format!("{l:<50} no cell ran ({} failed or non-finite): no statistic", cells.len())
            } else {
                format!(
                    "{l:<50} contact lost in {:>5.1} % of cells, mean loss {loss:>5.1} %, mean std (20 Hz) {std:>6.1} N",
                    100.0 * lossy
                )
            });
        }
        csv.write(&out.join("compare.csv"))?;
        let std_col = FIGURES[0].1;
        let loss_col = FIGURES[1].1;
        let mut std_panels = Vec::new();
        for (l, (sw, cells)) in labels.iter().zip(results) {
            let mut p = panels(sw, &stat(cells, std_col)).remove(0);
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
        write_atomic(&out.join("compare_std.png"), &png)?;
        let base_cells = &results[0].1;
        let mut diff = Vec::new();
        for (l, (sw, cells)) in labels[1..].iter().zip(&results[1..]) {
            let (b, v) = (stat(base_cells, loss_col), stat(cells, loss_col));
            let mut p = panels(sw, &|c| v(c) - b(c)).remove(0);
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
            &Scale::symmetric(limit, "contact loss change [% points]"),
            (460, 380),
        )?;
        write_atomic(&out.join("compare_difference.png"), &png)?;
        Ok(super::Comparison {
            table,
            lines,
            files: vec!["compare.csv".into(), "compare_std.png".into(), "compare_difference.png".into()],
        })
    }
}
