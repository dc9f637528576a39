//! Design-space atlases: every cell of a sweep grid analysed (linearly and in time for friction
//! atlases, contact-force statistics for rail atlases), streamed in chunks, sharded for
//! clusters, merged back, written as a tidy CSV with its provenance and rendered as heatmaps.
//!
//! Both sweep kinds go through one pipeline ([`write_atlas`], [`merge`], [`compare`]) over the
//! [`SweepKind`] trait: [`friction`] (over a pantograph preset) and [`rail`] (over a rail
//! preset) say only what a cell is, how it is computed, written, read back and drawn.

pub mod boundary;
pub mod friction;
pub mod plots;
pub mod rail;
pub mod refine;
pub mod scan;
pub mod shards;
pub mod spec;
pub mod view;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use std::time::Instant;

use anyhow::{bail, Result};
use serde::Serialize;
use serde_json::json;

use crate::backend::Backend;
use crate::error::InputError;
use crate::io::{write_atomic, write_json, OutputSet};
pub use friction::{
    csv_header, csv_rows, kb_boundaries, merge_csv, parse_class, parse_csv, run, CellResult, StableFractions, Timings,
    CHUNK,
};
pub use spec::{Axis, Spacing, Sweep};

/// One slice of a grid for a cluster job: shard `index` of `count` (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parse `i/n`.
    pub fn parse(s: &str) -> Result<Shard, InputError> {
        let bad = |m: String| InputError(format!("--shard {s}: {m}"));
        let (i, n) = s.split_once('/').ok_or_else(|| bad("expected i/n, e.g. 0/4".into()))?;
        let (i, n): (usize, usize) = (
            i.trim().parse().map_err(|_| bad(format!("`{i}` is not a shard index")))?,
            n.trim().parse().map_err(|_| bad(format!("`{n}` is not a shard count")))?,
        );
        if n == 0 || i >= n {
            return Err(bad("expected 0 <= i < n".into()));
        }
        Ok(Shard { index: i, count: n })
    }

    /// The contiguous cell range of this shard.
    pub fn range(&self, cells: usize) -> std::ops::Range<usize> {
        (self.index * cells / self.count)..((self.index + 1) * cells / self.count)
    }
}

/// A sweep kind the atlas pipeline runs: what a cell is and how it is computed, written, read
/// back, described and drawn.
pub trait SweepKind: Clone + Sized {
    type Cell: Clone;

    /// "atlas" or "rail atlas", for messages.
    fn kind(&self) -> &'static str;
    fn name(&self) -> &str;
    fn axes(&self) -> &[Axis];
    fn cells(&self) -> usize {
        self.axes().iter().map(|a| a.values.len()).product()
    }
    /// Whether the cells need a backend (a linear-only friction atlas does not).
    fn needs_backend(&self) -> bool;
    /// Compute the cells of `shard`, in cell order; timings as JSON for `atlas.json`.
    fn run_cells(
        &self,
        backend: Option<&dyn Backend>,
        shard: Shard,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<(Vec<Self::Cell>, serde_json::Value)>;
    /// The CSV of some cells, header first (one row a cell, led by its index).
    fn csv(&self, cells: &[Self::Cell]) -> String;
    fn csv_header(&self) -> String;
    fn parse_csv(&self, text: &str) -> Result<Vec<Self::Cell>>;
    /// Everything that determines the results, recorded in `atlas.json`.
    fn describe(&self) -> serde_json::Value;
    /// The keys of [`SweepKind::describe`] that shards must share to be merged.
    fn fingerprint_keys(&self) -> &'static [&'static str];
    /// Cell counts for `atlas.json` (failed, non-finite).
    fn counts(&self, cells: &[Self::Cell]) -> serde_json::Value;
    fn precision_label(&self, backend: Option<&dyn Backend>) -> &'static str;
    /// Write the heatmaps of a whole atlas into `out`; `measured` points overlay friction maps.
    fn render(&self, cells: &[Self::Cell], measured: &[(f64, f64, bool)], out: &Path) -> Result<Vec<String>>;
    /// What a whole atlas shows, as lines for the terminal.
    fn summary(&self, cells: &[Self::Cell]) -> Vec<String>;
    /// Cells, time and failures in one line.
    fn timing_line(&self, cells: &[Self::Cell], timings: &serde_json::Value) -> String;
    /// This sweep over another design, `preset` or `preset:key=value,...`, with the spec's
    /// `[fixed]` overrides applied to it.
    fn with_design(&self, design: &str) -> Result<Self>;
    /// What computing the cells of `shard` will take (memory, variant-steps).
    fn estimate(&self, shard: Shard) -> crate::resources::Estimate;
    /// Rates measured on up to [`PROBE_CELLS`] cells of `shard`, spread over it, on `backend`
    /// (a few hundred steps each after a warm-up): what [`Self::estimate`]'s time scales. A
    /// fraction of a second.
    fn rate(&self, backend: Option<&dyn Backend>, shard: Shard) -> Result<crate::resources::Rate>;
    /// The viewer's per-cell columns and boundary curves of one design's cells.
    fn view_panel(&self, title: &str, cells: &[Self::Cell]) -> crate::render::viewer::MapPanel;
    /// The viewer's selectable quantities, each on one scale over every panel of the page.
    fn view_quantities(&self, panels: &[crate::render::viewer::MapPanel]) -> Vec<crate::render::viewer::Quantity>;
    /// The comparison of designs run on this sweep's axes: table, figures, in `out`.
    fn compare(&self, labels: &[String], results: &[(Self, Vec<Self::Cell>)], out: &Path) -> Result<Comparison>;
}

/// A figure subtitle: the model the sweep is over (its name: a path is no title) and its
/// `[fixed]` overrides, by symbol.
pub(crate) fn subtitle(over: String, fixed: &[(String, String)]) -> String {
    let fixed: Vec<String> = fixed.iter().map(|(k, v)| format!("{} = {v}", crate::model::params::symbol(k))).collect();
    match (over.is_empty(), fixed.is_empty()) {
        (_, true) => over,
        (true, false) => fixed.join(", "),
        (false, false) => format!("{over}, {}", fixed.join(", ")),
    }
}

/// What [`compare`] produced.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// One JSON object a design.
    pub table: Vec<serde_json::Value>,
    /// The table as terminal lines.
    pub lines: Vec<String>,
    pub files: Vec<String>,
}

/// An atlas written to disk.
#[derive(Debug, Clone)]
pub struct AtlasRun {
    pub cells: usize,
    pub files: Vec<String>,
    /// Summary lines (whole atlases only) and the timing line.
    pub summary: Vec<String>,
    pub timing: String,
    pub meta: serde_json::Value,
}

/// Run the cells of `shard` and write `atlas.csv`, the heatmaps (whole atlases) and
/// `atlas.json` into `out`.
pub fn write_atlas<K: SweepKind>(
    sweep: &K,
    backend: Option<&dyn Backend>,
    shard: Shard,
    measured: &[(f64, f64, bool)],
    out: &Path,
    mut progress: impl FnMut(usize, usize),
) -> Result<AtlasRun> {
    let (cells, timings) = sweep.run_cells(backend, shard, &mut progress)?;
    let set = OutputSet::begin(out)?;
    let out = set.dir();
    write_atomic(&out.join("atlas.csv"), sweep.csv(&cells).as_bytes())?;
    let whole = shard == Shard::WHOLE;
    let files = if whole { sweep.render(&cells, measured, out)? } else { Vec::new() };
    let mut meta = json!({
        "pantoscope_version": crate::VERSION,
        "sweep": sweep.describe(),
        "shard": shard,
        "backend": backend.map(|b| b.name()),
        "precision": sweep.precision_label(backend),
        "timings_s": timings,
        "files": std::iter::once("atlas.csv".to_string())
            .chain(files.iter().cloned())
            .chain(whole.then(|| "index.html".to_string()))
            .collect::<Vec<_>>(),
    });
    extend(&mut meta, sweep.counts(&cells));
    write_json(&out.join("atlas.json"), &meta)?;
    let timing = sweep.timing_line(&cells, &timings);
    if whole {
        view::write_atlas_page(sweep, &cells, measured, &timing, out)?;
    }
    set.commit()?;
    Ok(AtlasRun {
        cells: cells.len(),
        summary: if whole { sweep.summary(&cells) } else { Vec::new() },
        timing,
        files,
        meta,
    })
}

fn extend(meta: &mut serde_json::Value, more: serde_json::Value) {
    if let (Some(m), serde_json::Value::Object(more)) = (meta.as_object_mut(), more) {
        m.extend(more);
    }
}

/// Join the shard folders of `sweep` (each with `atlas.csv` and `atlas.json`) into the whole
/// atlas in `out`: rows in cell order, figures, `atlas.json` with the shards' timings summed.
/// The shards are read and checked as every merge's are ([`shards::Shards::read`]); an atlas
/// shard must share the keys of the sweep's description that determine its cells.
pub fn merge<K: SweepKind>(sweep: &K, shards: &[PathBuf], out: &Path) -> Result<AtlasRun> {
    let here = sweep.describe();
    let read = shards::Shards::read(shards::MapKind::Atlas, shards, out, |d, m| {
        if let Some(k) = sweep.fingerprint_keys().iter().find(|k| m["sweep"][**k] != here[**k]) {
            bail!(InputError(format!(
                "{}: this shard was computed from a different sweep (its `{k}` differs from the spec's)",
                d.display()
            )));
        }
        Ok(())
    })?;
    let metas = &read.records;
    let (csv, cells) = read.cells(&sweep.csv_header(), sweep.cells(), |t| sweep.parse_csv(t))?;
    let set = OutputSet::begin(out)?;
    let out = set.dir();
    write_atomic(&out.join("atlas.csv"), csv.as_bytes())?;
    let files = sweep.render(&cells, &[], out)?;
    // Timings: every shard's summed, key by key.
    let mut timings = serde_json::Map::new();
    for m in metas {
        if let Some(t) = m["timings_s"].as_object() {
            // The numbers; a shard's per-chunk list stays in its own atlas.json.
            for (k, v) in t.iter().filter_map(|(k, v)| Some((k, v.as_f64()?))) {
                let sum = timings.get(k).and_then(|x| x.as_f64()).unwrap_or(0.0) + v;
                timings.insert(k.clone(), json!(sum));
            }
        }
    }
    let mut meta = json!({
        "pantoscope_version": crate::VERSION,
        "sweep": here,
        "merged_from": shards.iter().map(|d| d.display().to_string()).collect::<Vec<_>>(),
        "backend": metas.first().map(|m| m["backend"].clone()),
        "precision": metas.first().map(|m| m["precision"].clone()),
        "timings_s": timings,
        "files": std::iter::once("atlas.csv".to_string())
            .chain(files.iter().cloned())
            .chain(["index.html".to_string()])
            .collect::<Vec<_>>(),
    });
    extend(&mut meta, sweep.counts(&cells));
    write_json(&out.join("atlas.json"), &meta)?;
    view::write_atlas_page(sweep, &cells, &[], &format!("merged from {} shards", shards.len()), out)?;
    set.commit()?;
    let timings = meta["timings_s"].clone();
    Ok(AtlasRun {
        cells: cells.len(),
        summary: sweep.summary(&cells),
        timing: sweep.timing_line(&cells, &timings),
        files,
        meta,
    })
}

/// Countermeasures side by side: `designs[0]` is the base, every design runs on the axes of
/// the 2-axis `sweep` and the same scale; `compare.csv`, figures and `compare.json` in `out`.
/// `extra` columns (name, one value per design; e.g. P(unstable) under a tolerance) are
/// appended to the table, and `extra_lines` (what they say, read) to the summary the page and
/// the caller show.
pub fn compare<K: SweepKind>(
    sweep: &K,
    designs: &[String],
    backend: Option<&dyn Backend>,
    extra: &[(String, Vec<f64>)],
    extra_lines: &[String],
    out: &Path,
    mut progress: impl FnMut(&str, usize, usize),
) -> Result<Comparison> {
    if sweep.axes().len() != 2 {
        bail!(InputError(format!("compare needs a 2-axis sweep, this one has {}", sweep.axes().len())));
    }
    let sweeps = designs.iter().map(|d| sweep.with_design(d)).collect::<Result<Vec<_>>>()?;
    let mut results = Vec::new();
    for (l, sw) in designs.iter().zip(sweeps) {
        let (cells, _) = sw.run_cells(backend, Shard::WHOLE, &mut |d, t| progress(l, d, t))?;
        results.push((sw, cells));
    }
    let set = OutputSet::begin(out)?;
    let out = set.dir();
    let mut c = sweep.compare(designs, &results, out)?;
    if !extra.is_empty() {
        append_columns(&out.join("compare.csv"), extra)?;
        for (i, row) in c.table.iter_mut().enumerate() {
            for (name, values) in extra {
                row[name.as_str()] = json!(values[i]);
            }
        }
    }
    c.lines.extend(extra_lines.iter().cloned());
    let mut files = c.files.clone();
    files.push("compare.json".into());
    files.push("index.html".into());
    write_json(
        &out.join("compare.json"),
        &json!({
            "pantoscope_version": crate::VERSION,
            "sweep": sweep.describe(),
            "designs": designs,
            // Each design's own sweep (its model's numbers): what `serve` runs a cell of.
            "design_sweeps": results.iter().map(|(sw, _)| sw.describe()).collect::<Vec<_>>(),
            "backend": backend.map(|b| b.name()),
            "table": c.table,
            "files": files,
        }),
    )?;
    let panels = designs.iter().zip(&results).map(|(d, (sw, cells))| sw.view_panel(d, cells)).collect();
    view::write_page(
        sweep,
        &format!("comparison of {} designs on {}", designs.len(), sweep.name()),
        c.lines.clone(),
        panels,
        Vec::new(),
        out,
    )?;
    set.commit()?;
    Ok(Comparison { files, ..c })
}

/// Append per-row columns to a CSV already in the output set (header, then one row a design).
fn append_columns(path: &Path, extra: &[(String, Vec<f64>)]) -> Result<()> {
    let text = std::fs::read_to_string(path)?;
    let mut out = String::new();
    for (i, line) in text.lines().enumerate() {
        out.push_str(line);
        for (name, values) in extra {
            if i == 0 {
                out.push_str(&format!(",{name}"));
            } else {
                out.push_str(&format!(",{:?}", values[i - 1]));
            }
        }
        out.push('\n');
    }
    write_atomic(path, out.as_bytes())
}

/// Cells a rate probe analyses ([`SweepKind::rate`]).
pub const PROBE_CELLS: usize = 256;
/// Variants a friction rate probe integrates at most: enough to fill a GPU's chunk (its rate
/// depends on occupancy).
pub const PROBE_VARIANTS: usize = 16_384;
/// Wall seconds of the timed probe run: long enough to hide a dispatch, short beside a run.
pub const PROBE_S: f64 = 0.05;

/// Units per second of `run(steps)` (which returns the units it did), with steps growing
/// fourfold from 10 until a run lasts [`PROBE_S`] or reaches `max_steps`; the first, short
/// runs are the warm-up (pipeline creation, thread pool, caches).
pub(crate) fn measure_rate(max_steps: usize, mut run: impl FnMut(usize) -> Result<usize>) -> Result<f64> {
    let mut steps = 10usize.min(max_steps.max(1));
    loop {
        let t = Instant::now();
        let units = run(steps)?;
        let el = t.elapsed().as_secs_f64();
        if el >= PROBE_S || steps >= max_steps {
            return Ok(units as f64 / el.max(1e-9));
        }
        steps = (steps * 4).min(max_steps);
    }
}

/// `PROBE_CELLS` cells spread evenly over `range`.
pub(crate) fn probe_cells(range: std::ops::Range<usize>) -> Vec<usize> {
    let n = range.len().min(PROBE_CELLS);
    (0..n).map(|i| range.start + i * range.len() / n).collect()
}

/// Join shard CSVs (same header, rows led by their cell index) into one covering cells
/// `0..n` exactly once, in cell order.
pub fn merge_rows(header: &str, n: usize, shards: &[String]) -> Result<String> {
    let header = header.to_string();
    let mut rows: Vec<(usize, &str)> = Vec::new();
    for (k, text) in shards.iter().enumerate() {
        let mut lines = text.lines();
        if lines.next() != Some(header.as_str()) {
            bail!(InputError(format!("shard {k}: its CSV header does not match the sweep")));
        }
        for line in lines {
            let cell: usize = line
                .split(',')
                .next()
                .and_then(|c| c.parse().ok())
                .ok_or_else(|| InputError(format!("shard {k}: bad row `{line}`")))?;
            rows.push((cell, line));
        }
    }
    rows.sort_by_key(|r| r.0);
    for (i, (cell, _)) in rows.iter().enumerate() {
        if *cell != i {
            bail!(InputError(format!(
                "the shards do not cover the grid exactly once: expected cell {i}, found {cell} ({} rows for {n} cells)",
                rows.len()
            )));
        }
    }
    if rows.len() != n {
        bail!(InputError(format!(
            "the shards do not cover the grid exactly once: they hold {} of its {n} cells",
            rows.len()
        )));
    }
    let mut out = header;
    out.push('\n');
    for (_, line) in rows {
        let _ = writeln!(out, "{line}");
    }
    Ok(out)
}
