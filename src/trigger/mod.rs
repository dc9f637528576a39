//! Trigger-amplitude maps: how large a wire dip starts flutter where the sliding state is
//! linearly stable.
//!
//! Every cell of a sweep is run from the atlas protocol's start (the static sliding state plus
//! its least-stable mode at 1 mm/s, so rung 0 *is* the atlas run) with a raised-cosine wire dip
//! ([`crate::model::laws::wire_dip`]) of each amplitude on a ladder (rung 0: none; then
//! log-spaced from `from_mm` to `to_mm`). A rung *triggers* when the run ends in a persistent
//! collisional limit cycle: contact loss over the last third of the run (the classifier's
//! `collisional_limit_cycle`). Rung 0 runs first for every cell; the ladder runs only where it
//! does not already end in the cycle. The trigger amplitude is the smallest triggering rung, refined
//! by geometric bisection against the rung below; 0 where the undisturbed run already ends in
//! the cycle, infinite ("none up to `to_mm`") where no rung does. Every amplitude of every cell
//! is one variant of a batch, so each ladder and each bisection pass is one ensemble run on the
//! backend.
//!
//! [`criticality`]: ramps of mu through the boundary and back, for the onset kind (subcritical,
//! hard, soft) per boundary point. [`merge`]: shards of a trigger map joined into the whole map.
//!
//! The run length bounds what a map can show near the boundary, on both sides: where
//! 3 / |Re(lambda)| exceeds the time left after the dip ("slow transient"), a decaying
//! transient may still lose contact in the last third (a trigger that is not persistent), and a
//! slowly growing mode may not reach contact loss from a small dip (a linearly unstable cell
//! with a finite trigger). Such cells are flagged in the CSV and counted apart.

pub mod criticality;
pub mod lifetime;
pub mod merge;
pub mod orbit;

use std::path::Path;

use anyhow::Result;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::atlas::friction::CellResult;
use crate::atlas::shards::Origin;
use crate::atlas::spec::Sweep;
use crate::atlas::Shard;
use crate::backend::Backend;
use crate::io::{write_atomic, Cell, Csv, OutputSet};
use crate::render::heatmap::{render_heatmaps_headed, Scale};
use crate::sim::{classify, Batch, Class, Outcome, RunConfig, VarData};

/// The excitation ladder (recorded in `trigger.json` as `excitation`, and read back from there
/// by a merge).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TriggerOptions {
    /// Smallest and largest dip depth (mm).
    pub from_mm: f64,
    pub to_mm: f64,
    /// Log-spaced rungs between them (ends included), after the undisturbed rung 0.
    pub rungs: usize,
    /// Geometric bisection passes between the first triggering rung and the one below.
    pub bisect: usize,
    /// Dip duration (s) and start (s).
    pub dip_s: f64,
    pub dip_at_s: f64,
}

impl Default for TriggerOptions {
    fn default() -> Self {
        TriggerOptions { from_mm: 0.05, to_mm: 10.0, rungs: 8, bisect: 3, dip_s: 0.1, dip_at_s: 0.5 }
    }
}

/// Fewest integration steps across one dip.
pub const MIN_STEPS_PER_DIP: f64 = 10.0;

/// Smallest dip amplitude a trigger ladder may start at, mm (0.1 um).
pub const MIN_DIP_MM: f64 = 1e-4;

impl TriggerOptions {
    /// Check against a run of `t_s` seconds at step `dt_s`; the message says what fits.
    pub fn check(&self, t_s: f64, dt_s: f64) -> Result<(), String> {
        // Below 0.1 um a dip is far beneath any contact wire's surface roughness: no trigger
        // amplitude lives there, and 1e-300 mm only printed 300-digit numbers.
        if !(self.from_mm >= MIN_DIP_MM && self.to_mm > self.from_mm && self.to_mm <= 1000.0) {
            return Err(format!(
                "dip amplitudes {} to {} mm: expected {MIN_DIP_MM} <= from < to <= 1000 mm",
                crate::io::num(self.from_mm),
                crate::io::num(self.to_mm)
            ));
        }
        if !(2..=64).contains(&self.rungs) || self.bisect > 20 {
            return Err(format!(
                "{} rungs, {} bisections: expected 2..=64 rungs and <= 20 bisections",
                self.rungs, self.bisect
            ));
        }
        let end = self.dip_at_s + self.dip_s;
        if !(self.dip_at_s >= 0.0 && end <= t_s * 2.0 / 3.0) {
            return Err(format!(
                "dip at {} s for {} s: expected a dip that ends before the evaluation window (the last third of the \
                 {} s run)",
                crate::io::num(self.dip_at_s),
                crate::io::num(self.dip_s),
                crate::io::num(t_s)
            ));
        }
        // A dip the step does not sample is no dip (1e-300 s ran the ladder on a flat wire).
        let shortest = MIN_STEPS_PER_DIP * dt_s;
        if self.dip_s.is_nan() || self.dip_s < shortest {
            return Err(format!(
                "a dip of {} s at dt = {} s: expected at least {MIN_STEPS_PER_DIP} steps, --dip-s >= {} s",
                crate::io::num(self.dip_s),
                crate::io::num(dt_s),
                crate::io::num(shortest)
            ));
        }
        Ok(())
    }

    /// Whether a cell whose least-stable mode grows at `re` (1/s) has a transient that
    /// outlasts what a run of `cfg` shows after the dip (see the module doc): 3 / |re| beyond
    /// the time left. False where `re` is not known (NaN).
    pub fn slow_transient(&self, re: f64, cfg: &RunConfig) -> bool {
        let left = cfg.t_end() - self.dip_at_s - self.dip_s;
        3.0 / re.abs() > left
    }

    /// Dip depths (mm) of rungs 1..=rungs.
    pub fn ladder_mm(&self) -> Vec<f64> {
        let r = (self.to_mm / self.from_mm).ln();
        (0..self.rungs).map(|i| self.from_mm * (r * i as f64 / (self.rungs - 1) as f64).exp()).collect()
    }
}

/// One cell's result.
#[derive(Debug, Clone, Serialize)]
pub struct TriggerCell {
    pub cell: usize,
    pub linear_re: f64,
    pub linear_freq: f64,
    /// The undisturbed run (rung 0): the atlas' own outcome.
    pub outcome: Option<Outcome>,
    /// Smallest dip (mm) found to start the cycle: 0 = no dip needed, inf = none up to `to_mm`,
    /// NaN = failed.
    pub trigger_mm: f64,
    /// Largest amplitude known not to trigger below it (mm); 0 where rung 1 already triggers.
    pub trigger_lo_mm: f64,
    /// The transient outlasts what the run can show (see the module doc).
    pub slow_transient: bool,
    pub error: Option<String>,
}

/// A variant of `v` with a dip of `depth_mm`.
fn with_dip(v: &VarData, depth_mm: f64, o: &TriggerOptions) -> VarData {
    let mut d = v.clone();
    d.dip_depth = depth_mm * 1e-3;
    d.dip_t0 = o.dip_at_s;
    d.dip_w = std::f64::consts::TAU / o.dip_s;
    d
}

/// Run `variants` (over the systems of `base`) on the backend in its chunks; classes in order.
fn classes(backend: &dyn Backend, base: &Batch, variants: Vec<VarData>, cfg: &RunConfig) -> Result<Vec<Outcome>> {
    let mut out = Vec::with_capacity(variants.len());
    for chunk in variants.chunks(backend.chunk_hint().max(1)) {
        out.extend(backend.run(&base.select(chunk), cfg)?.iter().map(|a| classify(a, cfg)));
    }
    Ok(out)
}

fn triggers(o: &Outcome) -> Option<bool> {
    match o.class {
        Class::NonFinite => None,
        c => Some(c == Class::CollisionalLimitCycle),
    }
}

/// The trigger map of the cells of `shard`.
pub fn run(
    sweep: &Sweep,
    backend: &dyn Backend,
    opts: &TriggerOptions,
    shard: Shard,
    progress: &dyn crate::progress::Progress,
) -> Result<Vec<TriggerCell>> {
    opts.check(sweep.run.t_s, sweep.run.dt_s).map_err(crate::InputError)?;
    let cfg = RunConfig::new(sweep.run.t_s, sweep.run.dt_s);
    let cells: Vec<usize> = shard.range(sweep.cells()).collect();
    progress.begin("linear analysis of the cells", cells.len() as u64);
    // Linear analysis of every cell, in parallel (as the atlas does).
    let analysed: Vec<(TriggerCell, Option<crate::model::System>)> = cells
        .par_iter()
        .map(|&c| {
            let mut t = TriggerCell {
                cell: c,
                linear_re: f64::NAN,
                linear_freq: f64::NAN,
                outcome: None,
                trigger_mm: f64::NAN,
                trigger_lo_mm: f64::NAN,
                slow_transient: false,
                error: None,
            };
            let sys = sweep.model(c).map_err(|e| e.to_string()).and_then(|m| m.system().map_err(|e| e.to_string()));
            let sys = match sys {
                Ok(s) => s,
                Err(e) => {
                    t.error = Some(e);
                    return (t, None);
                }
            };
            match crate::linear::modes(&sys) {
                Ok(m) => {
                    let least = m.least_stable();
                    t.linear_re = least.lambda.re;
                    t.linear_freq = least.frequency_hz();
                    t.slow_transient = opts.slow_transient(t.linear_re, &cfg);
                    match crate::sim::admissible::check(&sys, &m, cfg.dt) {
                        Ok(()) => (t, Some(sys)),
                        Err(e) => {
                            t.error = Some(format!("not integrated: {e}"));
                            (t, None)
                        }
                    }
                }
                Err(e) => {
                    t.error = Some(e.to_string());
                    (t, None)
                }
            }
        })
        .inspect(|_| progress.advance(1))
        .collect();
    let mut out: Vec<TriggerCell> = Vec::with_capacity(analysed.len());
    let mut systems = Vec::new();
    let mut runnable = Vec::new();
    for (t, s) in analysed {
        if let Some(s) = s {
            runnable.push(out.len());
            systems.push(s);
        }
        out.push(t);
    }
    if systems.is_empty() {
        return Ok(out);
    }
    let base = Batch::from_systems(&systems, &cfg).map_err(anyhow::Error::from)?;
    let ladder = opts.ladder_mm();
    // Pass 0: the undisturbed run of every cell (the atlas run). A cell already in the cycle
    // has trigger 0 and needs no ladder: on an atlas crossing the boundary that is about half of
    // the work saved.
    progress.begin(&format!("undisturbed runs of {} cells", base.variants.len()), 0);
    let res0 = classes(backend, &base, base.variants.clone(), &cfg)?;
    let mut laddered = Vec::new();
    for (k, &i) in runnable.iter().enumerate() {
        let t = &mut out[i];
        t.outcome = Some(res0[k]);
        match triggers(&res0[k]) {
            None => t.error = Some("the undisturbed run blew up or turned non-finite".into()),
            Some(true) => (t.trigger_mm, t.trigger_lo_mm) = (0.0, 0.0),
            Some(false) => laddered.push(k),
        }
    }
    // Pass 1: the ladder for the others, in one ensemble.
    let per = ladder.len();
    let variants: Vec<VarData> = laddered
        .iter()
        .flat_map(|&k| ladder.iter().map(move |&a| (k, a)))
        .map(|(k, a)| with_dip(&base.variants[k], a, opts))
        .collect();
    progress.begin(&format!("dip ladder: {} runs ({} cells x {per} rungs)", variants.len(), laddered.len()), 0);
    let res = classes(backend, &base, variants, &cfg)?;
    // Per runnable cell: bracket (lo, hi) of the trigger, or a final value.
    let mut brackets: Vec<Option<(f64, f64)>> = vec![None; runnable.len()];
    for (n, &k) in laddered.iter().enumerate() {
        let r = &res[n * per..(n + 1) * per];
        let t = &mut out[runnable[k]];
        // Only the rungs up to the first that triggers decide; a larger dip that blows up does
        // not make the cell fail.
        let first = r.iter().position(|o| triggers(o) == Some(true));
        if r[..first.map_or(per, |j| j + 1)].iter().any(|o| triggers(o).is_none()) {
            t.error = Some("a rung blew up or turned non-finite".into());
            continue;
        }
        match first {
            Some(0) => (t.trigger_mm, t.trigger_lo_mm) = (ladder[0], 0.0),
            Some(j) => {
                (t.trigger_mm, t.trigger_lo_mm) = (ladder[j], ladder[j - 1]);
                brackets[k] = Some((ladder[j - 1], ladder[j]));
            }
            None => (t.trigger_mm, t.trigger_lo_mm) = (f64::INFINITY, opts.to_mm),
        }
    }
    // Bisection passes: all open brackets in one batch each.
    for pass in 0..opts.bisect {
        let open: Vec<usize> = (0..runnable.len()).filter(|&k| brackets[k].is_some()).collect();
        if open.is_empty() {
            break;
        }
        progress.begin(&format!("bisection pass {} of at most {}: {} runs", pass + 1, opts.bisect, open.len()), 0);
        let mids: Vec<f64> = open.iter().map(|&k| brackets[k].map(|(lo, hi)| (lo * hi).sqrt()).unwrap()).collect();
        let variants: Vec<VarData> =
            open.iter().zip(&mids).map(|(&k, &m)| with_dip(&base.variants[k], m, opts)).collect();
        let res = classes(backend, &base, variants, &cfg)?;
        for ((&k, &m), o) in open.iter().zip(&mids).zip(&res) {
            let (lo, hi) = brackets[k].unwrap();
            let t = &mut out[runnable[k]];
            match triggers(o) {
                None => {
                    t.error = Some("a bisection run blew up or turned non-finite".into());
                    brackets[k] = None;
                    continue;
                }
                Some(true) => brackets[k] = Some((lo, m)),
                Some(false) => brackets[k] = Some((m, hi)),
            }
            let (lo, hi) = brackets[k].unwrap();
            (t.trigger_mm, t.trigger_lo_mm) = (hi, lo);
        }
    }
    for t in &mut out {
        if t.error.is_some() {
            t.trigger_mm = f64::NAN;
            t.trigger_lo_mm = f64::NAN;
        }
    }
    Ok(out)
}

/// The header of `trigger.csv` (axis columns after the cell).
pub fn csv_header(sweep: &Sweep) -> Vec<String> {
    let mut header: Vec<String> = vec!["cell".into()];
    header.extend(sweep.axes.iter().map(|a| a.param.clone()));
    header.extend(
        [
            "linear_re_max_per_s",
            "linear_frequency_hz",
            "linear_stable",
            "class_no_dip",
            "trigger_mm",
            "trigger_lo_mm",
            "slow_transient",
            "error",
        ]
        .map(String::from),
    );
    header
}

/// `trigger.csv`. It records the undisturbed run's class, not its numbers: a map read back
/// ([`merge::parse_csv`]) has outcomes of their class alone, all that the figure, the page and
/// the counts use.
pub fn csv(sweep: &Sweep, cells: &[TriggerCell]) -> Csv {
    let header = csv_header(sweep);
    let mut t = Csv::new(&header.iter().map(String::as_str).collect::<Vec<_>>());
    for c in cells {
        let mut row = vec![Cell::I(c.cell as i64)];
        for (a, i) in sweep.axes.iter().zip(sweep.index(c.cell)) {
            row.push(Cell::F(a.values[i]));
        }
        row.extend([
            Cell::F(c.linear_re),
            Cell::F(c.linear_freq),
            Cell::S(if c.linear_re.is_finite() { (c.linear_re <= 0.0).to_string() } else { String::new() }),
            Cell::S(c.outcome.map(|o| o.class.key().to_string()).unwrap_or_default()),
            Cell::F(c.trigger_mm),
            Cell::F(c.trigger_lo_mm),
            Cell::S(c.slow_transient.to_string()),
            Cell::S(c.error.clone().unwrap_or_default()),
        ]);
        t.row(&row);
    }
    t
}

/// Bin edges of the trigger map's colour scale, mm: the ladder's ends and the round values
/// (1, 2, 5 per decade) between them, so a bin reads "0.1 < dip <= 0.2 mm", not the
/// log-spaced rungs' 0.107 and 0.227. The first bin is `(0, from]`: a cell whose first rung
/// already starts the cycle.
pub fn colour_edges(from_mm: f64, to_mm: f64) -> Vec<f64> {
    let mut e = vec![from_mm];
    let (lo, hi) = (from_mm.log10().floor() as i32, to_mm.log10().ceil() as i32);
    for d in lo..=hi {
        for m in [1.0, 2.0, 5.0] {
            let v = m * 10f64.powi(d);
            // Within 1 % of an end, the end stands for it.
            if v > from_mm * 1.01 && v < to_mm / 1.01 {
                e.push(v);
            }
        }
    }
    e.push(to_mm);
    e
}

/// Colour code of a cell for `trigger.png`: 0 self-excited, 1..=edges the bin of `edges`
/// ([`colour_edges`]) the smallest triggering dip falls in, edges + 1 none up to the top rung;
/// NaN failed.
fn code(c: &TriggerCell, edges: &[f64]) -> f64 {
    let t = c.trigger_mm;
    if t.is_nan() {
        f64::NAN
    } else if t == 0.0 {
        0.0
    } else if t.is_infinite() {
        edges.len() as f64 + 1.0
    } else {
        (edges.iter().position(|&a| t <= a * (1.0 + 1e-12)).unwrap_or(edges.len() - 1) + 1) as f64
    }
}

/// The trigger run's finding in a line: how many linearly stable cells a dip started.
fn headline(stable: usize, started: usize, slow: usize, to_mm: f64) -> String {
    let slow = if slow > 0 { format!(" ({slow} more where the transient may outlast the run)") } else { String::new() };
    match started {
        0 => format!("no linearly stable cell (of {stable}) started by a dip up to {} mm{slow}", short(to_mm)),
        n => format!(
            "{n} of {stable} linearly stable cells started by a dip up to {} mm: subcritical{slow}",
            short(to_mm)
        ),
    }
}

/// Three significant digits, for legend labels.
fn short(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v >= 100.0 {
        format!("{v:.0}")
    } else {
        let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
        let s = format!("{v:.digits$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    }
}

fn render(
    sweep: &Sweep,
    cells: &[TriggerCell],
    opts: &TriggerOptions,
    headline: &str,
    dir: &Path,
) -> Result<Vec<String>> {
    if sweep.axes.len() < 2 {
        return Ok(Vec::new());
    }
    let edges = colour_edges(opts.from_mm, opts.to_mm);
    let (per, cols) = crate::atlas::plots::panel_slices(sweep);
    let as_atlas: Vec<CellResult> = cells
        .iter()
        .map(|c| CellResult {
            cell: c.cell,
            linear_re: c.linear_re,
            linear_freq: c.linear_freq,
            linear_zeta: f64::NAN,
            outcome: c.outcome,
            error: c.error.clone(),
            resolution: None,
        })
        .collect();
    let curves = crate::atlas::boundary::curves(sweep, &as_atlas);
    let lookup = |c: usize| cells.get(c).filter(|r| r.cell == c).or_else(|| cells.iter().find(|r| r.cell == c));
    let panels = crate::atlas::plots::slice_panels(
        sweep,
        &per,
        &|c| lookup(c).map_or(f64::NAN, |c| code(c, &edges)),
        &curves,
        &|c| Some(c.kind == "nonlinear"),
        "",
    );
    // Dark red (no dip needed) through orange to pale yellow (large dips), blue-grey for none.
    let mut cats = vec![(plotters::style::RGBColor(103, 0, 13), "0: unstable without a dip".to_string())];
    let n = edges.len();
    for (i, a) in edges.iter().enumerate() {
        let u = i as f64 / (n - 1).max(1) as f64;
        let lerp = |x: f64, y: f64| (x + (y - x) * u).round() as u8;
        let color = plotters::style::RGBColor(lerp(203.0, 255.0), lerp(24.0, 245.0), lerp(29.0, 200.0));
        let lo = if i == 0 { 0.0 } else { edges[i - 1] };
        cats.push((color, format!("{} < dip ≤ {} mm", short(lo), short(*a))));
    }
    cats.push((plotters::style::RGBColor(158, 188, 218), format!("none up to {} mm", short(opts.to_mm))));
    let px = if per.len() == 1 { (820, 640) } else { (420, 340) };
    let (png, _) = render_heatmaps_headed(
        &format!(
            "{} — smallest wire dip that starts flutter ({} s dip at {} s)",
            sweep.base.name, opts.dip_s, opts.dip_at_s
        ),
        headline,
        &panels,
        cols,
        &Scale::Ordered(cats),
        px,
        crate::render::heatmap::BOUNDARY_LABELS,
    )?;
    write_atomic(&dir.join("trigger.png"), &png)?;
    Ok(vec!["trigger.png".into()])
}

/// What a trigger run wrote and found.
#[derive(Debug)]
pub struct TriggerRun {
    pub files: Vec<String>,
    pub summary: Vec<String>,
    pub meta: serde_json::Value,
}

/// Run the trigger map of `sweep` and write `trigger.csv`, `trigger.json`, `trigger.png`.
pub fn write_trigger(
    sweep: &Sweep,
    backend: &dyn Backend,
    opts: &TriggerOptions,
    shard: Shard,
    out: &Path,
    progress: &dyn crate::progress::Progress,
) -> Result<TriggerRun> {
    let t0 = std::time::Instant::now();
    let cells = run(sweep, backend, opts, shard, progress)?;
    progress.begin("writing", 0);
    let r = write_set(sweep, opts, &cells, &Origin::run(shard, Some(backend), t0.elapsed().as_secs_f64()), out)?;
    progress.end();
    Ok(r)
}

/// Write the output set of the trigger map `cells` of `sweep` under the ladder `opts` into
/// `out`: `trigger.csv`, `trigger.json` and, where the cells are the whole grid, `trigger.png`
/// and `index.html`. What a trigger set holds, for a run ([`write_trigger`]) and a merge of
/// shards ([`merge::merge`]) alike.
pub(crate) fn write_set(
    sweep: &Sweep,
    opts: &TriggerOptions,
    cells: &[TriggerCell],
    origin: &Origin,
    out: &Path,
) -> Result<TriggerRun> {
    let whole = origin.whole();
    let set = OutputSet::begin(out)?;
    let dir = set.dir();
    csv(sweep, cells).write(&dir.join("trigger.csv"))?;
    let mut files = vec!["trigger.csv".to_string()];
    let stable: Vec<&TriggerCell> = cells.iter().filter(|c| c.linear_re <= 0.0 && c.error.is_none()).collect();
    let started = |c: &&&TriggerCell| c.trigger_mm.is_finite() && c.trigger_mm > 0.0;
    let subcritical = stable.iter().filter(|c| started(c) && !c.slow_transient).count();
    let slow = stable.iter().filter(|c| started(c) && c.slow_transient).count();
    let head = headline(stable.len(), subcritical, slow, opts.to_mm);
    if whole {
        files.extend(render(sweep, cells, opts, &head, dir)?);
    }
    files.push("trigger.json".into());
    if whole {
        files.push("index.html".into());
    }
    let failed = cells.iter().filter(|c| c.error.is_some()).count();
    // Undisturbed runs and ladders (bisection passes come on top: at most one run per open
    // bracket and pass).
    let ran = cells.iter().filter(|c| c.outcome.is_some()).count();
    let laddered = cells
        .iter()
        .filter(|c| c.outcome.is_some_and(|o| !matches!(o.class, Class::CollisionalLimitCycle | Class::NonFinite)))
        .count();
    let variants = ran + opts.rungs * laddered;
    let record = json!({
        "pantoscope_version": crate::VERSION,
        "sweep": { "name": sweep.name, "origin": sweep.origin, "spec": sweep.to_toml() },
        "provenance": crate::io::Provenance::new("trigger", &sweep.base),
        "excitation": opts,
        "ladder_mm": opts.ladder_mm(),
        "definition": "smallest raised-cosine wire dip after which the run ends in a collisional limit cycle (contact loss in its last third); 0: the undisturbed atlas run already does; inf: no rung up to to_mm",
        "cells": cells.len(),
        "ladder_variants": variants,
        "ladder_note": "every runnable cell's undisturbed run, then the ladder only where that run neither ends in the cycle nor fails; bisection runs not counted",
        "headline": head,
        "colour_edges_mm": colour_edges(opts.from_mm, opts.to_mm),
        "linearly_stable_cells_triggered": subcritical,
        "linearly_stable_cells_triggered_slow_transient": slow,
        "failed_cells": failed,
        "files": files,
    });
    let meta = origin.write_record(record, &dir.join("trigger.json"))?;
    let summary = vec![format!(
        "{} cells, {} linearly stable: {} started by a dip up to {} mm ({} more where the transient may outlast the run), {} failed",
        cells.len(),
        stable.len(),
        subcritical,
        opts.to_mm,
        slow,
        failed
    )];
    if whole {
        let lines = vec![head.clone(), summary[0].clone()];
        crate::atlas::view::write_trigger_page(sweep, cells, opts.to_mm, lines, dir)?;
    }
    set.commit()?;
    Ok(TriggerRun { files, summary, meta })
}

/// What a trigger map of `shard` will take: memory, integration work (at most: every cell's
/// undisturbed run and ladder, and one run per cell and bisection pass) and the expected time
/// at the rates of this sweep's own cells on `backend`, measured now.
pub fn plan(
    sweep: &Sweep,
    opts: &TriggerOptions,
    shard: Shard,
    backend: &dyn Backend,
) -> Result<crate::resources::Plan> {
    use crate::atlas::SweepKind;
    use crate::resources::{Estimate, Plan, ATLAS_CELL_BYTES, VARIANT_BYTES};
    let cells = shard.range(sweep.cells()).len() as f64;
    let steps = (sweep.run.t_s / sweep.run.dt_s).round();
    let runs = cells * (opts.rungs + 1 + opts.bisect) as f64;
    let in_flight = (cells * (opts.rungs + 1) as f64).min(2.0 * crate::backend::GPU_CHUNK as f64);
    let estimate = Estimate {
        what: format!("trigger {}, {cells} cells", sweep.name),
        bytes: cells * ATLAS_CELL_BYTES + in_flight * VARIANT_BYTES,
        variant_steps: runs * steps,
    };
    let mut probe = sweep.clone();
    probe.run.nonlinear = true;
    let rate = probe.rate(Some(backend), shard)?;
    Ok(Plan {
        seconds: rate.seconds(cells, estimate.variant_steps),
        basis: format!(
            "at most {} runs of {steps} steps at {} variant-steps/s on {}, measured on this sweep's cells just now",
            crate::io::sig4(runs),
            crate::io::sig4(rate.variant_steps_per_s),
            backend.name()
        ),
        estimate,
    })
}
