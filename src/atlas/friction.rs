//! Friction atlases: every cell of a sweep over a pantograph preset analysed linearly
//! (least-stable mode) and, optionally, integrated in time on a backend; streamed in chunks of
//! the backend's size, the host preparing the next while the backend integrates one;
//! the tidy CSV, its parser, the summary (stable fractions, KB boundary) and the comparison of
//! designs (countermeasures) on one scale.

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Result};

use crate::error::InputError;
use plotters::style::RGBColor;
use rayon::prelude::*;
use serde::Serialize;
use serde_json::json;

use super::spec::{Spacing, Sweep};
use super::{merge_rows, plots, Shard, SweepKind};
use crate::backend::pipeline::{pipelined, ChunkTiming};
use crate::backend::{Backend, CPU_CHUNK};
use crate::io::{write_atomic, Cell, Csv};
use crate::render::heatmap::{render_heatmaps, Heatmap, Scale};
use crate::sim::{classify, Batch, BatchBuilder, Class, Outcome, RunConfig, OUTCOME_COLUMNS};

/// Cells analysed per chunk without a backend (linear only): bounds the working set (models,
/// systems); the per-cell results themselves (about 150 bytes a cell) are kept for the CSV and
/// the figures. With a backend a chunk is the backend's [`Backend::chunk_hint`].
pub const CHUNK: usize = 8192;

/// What an atlas cell holds.
#[derive(Debug, Clone, Serialize)]
pub struct CellResult {
    pub cell: usize,
    /// Re(lambda)max (1/s), frequency (Hz) and damping ratio of the least-stable mode.
    pub linear_re: f64,
    pub linear_freq: f64,
    pub linear_zeta: f64,
    pub outcome: Option<Outcome>,
    /// Why the cell could not be analysed (never shown as stable).
    pub error: Option<String>,
    /// In a refined atlas: integrated, or inferred, and at which level.
    pub resolution: Option<super::refine::Resolution>,
}

impl CellResult {
    /// A cell known only by its Re(λ)max (a tolerance map's nominal designs, a trigger map's
    /// cells): enough for the exact linear boundary.
    pub fn linear(cell: usize, linear_re: f64, error: Option<String>) -> CellResult {
        CellResult {
            cell,
            linear_re,
            linear_freq: f64::NAN,
            linear_zeta: f64::NAN,
            outcome: None,
            error,
            resolution: None,
        }
    }

    pub fn failed(&self) -> bool {
        self.error.is_some()
    }
}

/// CSV header of an atlas (axis columns first).
pub fn csv_header(sweep: &Sweep) -> Vec<String> {
    let mut h = vec!["cell".to_string()];
    h.extend(sweep.axes.iter().map(|a| a.param.clone()));
    let linear = ["linear_re_max_per_s", "linear_frequency_hz", "linear_damping_ratio", "linear_stable", "class"];
    h.extend(linear.iter().chain(OUTCOME_COLUMNS.iter()).map(|c| c.to_string()));
    if sweep.run.refine.is_some() {
        h.push("inferred".to_string());
        h.push("level".to_string());
    }
    h.push("error".to_string());
    h
}

pub fn parse_class(s: &str) -> Option<Class> {
    [Class::Decays, Class::Grows, Class::CollisionalLimitCycle, Class::NonFinite, Class::Undecided]
        .into_iter()
        .find(|c| c.key() == s)
}

/// Undo the CSV quoting of a field.
fn unquote(s: &str) -> String {
    match s.strip_prefix('"').and_then(|x| x.strip_suffix('"')) {
        Some(inner) => inner.replace("\"\"", "\""),
        None => s.to_string(),
    }
}

/// The CSV rows of some cells (no header), in the given order.
pub fn csv_rows(sweep: &Sweep, cells: &[CellResult]) -> String {
    let header = csv_header(sweep);
    let refs: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
    let mut csv = Csv::new(&refs);
    for c in cells {
        let idx = sweep.index(c.cell);
        let mut row = vec![Cell::I(c.cell as i64)];
        row.extend(sweep.axes.iter().zip(&idx).map(|(a, &i)| Cell::F(a.values[i])));
        row.push(Cell::F(c.linear_re));
        row.push(Cell::F(c.linear_freq));
        row.push(Cell::F(c.linear_zeta));
        row.push(Cell::S(if c.failed() { String::new() } else { (c.linear_re <= 0.0).to_string() }));
        match (&c.outcome, c.failed()) {
            (Some(o), false) => {
                row.push(Cell::S(o.class.key().into()));
                row.extend(o.values().map(Cell::F));
            }
            (_, failed) => {
                row.push(Cell::S(if failed { "failed".into() } else { String::new() }));
                row.extend(OUTCOME_COLUMNS.map(|_| Cell::S(String::new())));
            }
        }
        if sweep.run.refine.is_some() {
            match c.resolution {
                Some(r) => {
                    row.push(Cell::S(r.inferred().to_string()));
                    row.push(Cell::I(r.level() as i64));
                }
                None => row.extend([Cell::S(String::new()), Cell::S(String::new())]),
            }
        }
        row.push(Cell::S(c.error.clone().unwrap_or_default()));
        csv.row(&row);
    }
    let text = csv.as_str();
    text[text.find('\n').map_or(0, |i| i + 1)..].to_string()
}

/// Timings of an atlas run (s). With a backend the host's preparation of a chunk overlaps the
/// integration of the one before ([`crate::backend::pipeline`]), so the parts add up to more
/// than the wall time.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timings {
    /// Host: the linear analysis of every cell and the assembly of the batches.
    pub linear_s: f64,
    /// The backend's integration (wall), summed over chunks.
    pub nonlinear_s: f64,
    /// Time the backend waited for the host to prepare its next chunk.
    pub stall_s: f64,
    /// The device's own integration time, where it measures it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device_s: Option<f64>,
    pub wall_s: f64,
    /// Every integrated chunk's timings, in order.
    pub chunks: Vec<ChunkTiming>,
}

impl Timings {
    fn record(&mut self, c: ChunkTiming) {
        self.linear_s += c.prepare_s;
        self.nonlinear_s += c.integrate_s;
        self.stall_s += c.stall_s;
        if let Some(d) = c.device_s {
            *self.device_s.get_or_insert(0.0) += d;
        }
        self.chunks.push(c);
    }
}

/// One cell's linear analysis, and its system where it can be integrated (a cell whose model
/// fails, or that the integrator cannot take at this step, carries its error).
fn linear_cell(sweep: &Sweep, cell: usize) -> (CellResult, Option<crate::model::System>) {
    let fail = |e: String| {
        (
            CellResult {
                cell,
                linear_re: f64::NAN,
                linear_freq: f64::NAN,
                linear_zeta: f64::NAN,
                outcome: None,
                error: Some(e),
                resolution: None,
            },
            None,
        )
    };
    let model = match sweep.model(cell) {
        Ok(m) => m,
        Err(e) => return fail(e.to_string()),
    };
    let sys = match model.system() {
        Ok(s) => s,
        Err(e) => return fail(e.to_string()),
    };
    match crate::linear::modes(&sys) {
        Ok(m) => {
            let least = m.least_stable();
            // A cell the integrator cannot take at this step is not integrated:
            // failed, with its linear result kept.
            let inadmissible =
                sweep.run.nonlinear.then(|| crate::sim::admissible::check(&sys, &m, sweep.run.dt_s).err()).flatten();
            (
                CellResult {
                    cell,
                    linear_re: least.lambda.re,
                    linear_freq: least.frequency_hz(),
                    linear_zeta: least.damping_ratio(),
                    outcome: None,
                    error: inadmissible.as_ref().map(|e| format!("not integrated: {e}")),
                    resolution: None,
                },
                inadmissible.is_none().then_some(sys),
            )
        }
        Err(e) => fail(e.to_string()),
    }
}

/// A chunk ready for the backend: its cells' linear results, the batch of the cells that can
/// be integrated and their positions in the chunk.
struct Prepared {
    results: Vec<CellResult>,
    batch: Batch,
    runnable: Vec<usize>,
}

/// Analyse `cells` linearly and, with `integrate`, assemble the batch of those that can be
/// integrated, in pieces of [`CPU_CHUNK`] so that only one piece's systems are alive at a time.
fn prepare(sweep: &Sweep, cells: &[usize], integrate: bool, cfg: &RunConfig) -> Result<Prepared> {
    let mut results = Vec::with_capacity(cells.len());
    let mut runnable = Vec::new();
    let mut batch = BatchBuilder::default();
    for piece in cells.chunks(CPU_CHUNK) {
        let analysed: Vec<_> = piece.par_iter().map(|&c| linear_cell(sweep, c)).collect();
        let (mut systems, mut at) = (Vec::new(), Vec::new());
        for (r, s) in analysed {
            if let (true, Some(s)) = (integrate, s) {
                runnable.push(results.len());
                systems.push(s);
                at.push(r.cell);
            }
            results.push(r);
        }
        batch.append(batch_of(&systems, &at, cfg)?);
    }
    Ok(Prepared { results, batch: batch.finish(), runnable })
}

/// The batch of `systems`, the systems of the atlas cells `at`; an error names the cell.
fn batch_of(systems: &[crate::model::System], at: &[usize], cfg: &RunConfig) -> Result<Batch> {
    Batch::from_systems(systems, cfg).map_err(|e| {
        let cell = at[e.index()];
        anyhow::Error::from(e).context(format!("atlas cell {cell}"))
    })
}

/// Integrate a prepared batch, with the chunk's timings.
fn integrate(
    backend: &dyn Backend,
    batch: &Batch,
    cfg: &RunConfig,
    cells: usize,
    prepare_s: f64,
    stall_s: f64,
) -> Result<(Vec<crate::sim::Accum>, ChunkTiming)> {
    let t = Instant::now();
    let (acc, device_s) = if batch.is_empty() { (Vec::new(), None) } else { backend.run_timed(batch, cfg)? };
    let timing = ChunkTiming {
        cells,
        variants: batch.len(),
        prepare_s,
        stall_s,
        integrate_s: t.elapsed().as_secs_f64(),
        device_s,
    };
    Ok((acc, timing))
}

/// Analyse the cells of `shard`. `progress(done, total)` is called after every chunk. With a
/// backend, chunks are the backend's size ([`Backend::chunk_hint`]) and the host prepares the
/// next while the backend integrates this one.
pub fn run(
    sweep: &Sweep,
    backend: Option<&dyn Backend>,
    shard: Shard,
    mut progress: impl FnMut(usize, usize),
) -> Result<(Vec<CellResult>, Timings)> {
    let wall = Instant::now();
    let backend = backend.filter(|_| sweep.run.nonlinear);
    if let (Some(levels), Some(b)) = (sweep.run.refine, backend) {
        let (cells, mut timings) = run_refined(sweep, b, shard, levels, &mut progress)?;
        timings.wall_s = wall.elapsed().as_secs_f64();
        return Ok((cells, timings));
    }
    let range = shard.range(sweep.cells());
    let total = range.len();
    let cfg = RunConfig::new(sweep.run.t_s, sweep.run.dt_s);
    let mut out = Vec::with_capacity(total);
    let mut timings = Timings::default();
    let cells: Vec<usize> = range.collect();
    progress(0, total);
    let chunk = backend.map_or(CHUNK, |b| b.chunk_hint().max(1));
    let chunks: Vec<&[usize]> = cells.chunks(chunk).collect();
    let integrating = backend.is_some();
    pipelined(
        chunks,
        |c| prepare(sweep, c, integrating, &cfg),
        |p, prepare_s, stall_s| {
            match backend {
                Some(b) => {
                    let (acc, timing) = integrate(b, &p.batch, &cfg, p.results.len(), prepare_s, stall_s)?;
                    timings.record(timing);
                    let mut results = p.results;
                    for (&i, a) in p.runnable.iter().zip(&acc) {
                        results[i].outcome = Some(classify(a, &cfg));
                    }
                    out.extend(results);
                }
                None => {
                    timings.linear_s += prepare_s;
                    out.extend(p.results);
                }
            }
            progress(out.len(), total);
            Ok(())
        },
    )?;
    timings.wall_s = wall.elapsed().as_secs_f64();
    Ok((out, timings))
}

/// The refinement's key of an integrated (or failed) cell.
fn nl_key(o: Option<&Outcome>) -> super::refine::NlKey {
    use super::refine::{NlKey, UNDECIDED_BAND_PER_S};
    match o {
        // Nothing to infer from: a box with such a corner is always refined.
        None => NlKey { key: u8::MAX, undecided: true },
        Some(o) => NlKey {
            key: o.class as u8,
            undecided: o.class == Class::Undecided || o.growth_rate_per_s.abs() < UNDECIDED_BAND_PER_S,
        },
    }
}

struct LinearSigns<'a>(&'a std::collections::HashMap<usize, CellResult>);

impl super::refine::CellKeys for LinearSigns<'_> {
    fn linear_sign(&self, cell: usize) -> Option<bool> {
        self.0.get(&cell).filter(|c| c.linear_re.is_finite()).map(|c| c.linear_re > 0.0)
    }
}

/// The atlas with its integration refined adaptively ([`super::refine`]): the linear analysis
/// in every cell the shard's cells depend on, the integration level by level where the
/// coarser level cannot tell, every other cell inferred.
fn run_refined(
    sweep: &Sweep,
    backend: &dyn Backend,
    shard: Shard,
    levels: u32,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(Vec<CellResult>, Timings)> {
    use super::refine;
    let dims: Vec<usize> = sweep.axes.iter().map(|a| a.values.len()).collect();
    let levels = refine::levels_for(&dims, levels);
    let range = shard.range(sweep.cells());
    let need = if shard == Shard::WHOLE {
        (0..sweep.cells()).collect()
    } else {
        refine::closure(&dims, levels, range.clone())
    };
    let cfg = RunConfig::new(sweep.run.t_s, sweep.run.dt_s);
    let mut timings = Timings::default();
    let t = Instant::now();
    let linear: std::collections::HashMap<usize, CellResult> = need
        .par_chunks(CHUNK)
        .flat_map_iter(|chunk| chunk.iter().map(|&c| (c, linear_cell(sweep, c).0)).collect::<Vec<_>>())
        .collect();
    timings.linear_s += t.elapsed().as_secs_f64();
    let mut outcomes: std::collections::HashMap<usize, Outcome> = std::collections::HashMap::new();
    let total = need.len();
    progress(0, total);
    let mut resolved = 0usize;
    let done = refine::refine(&dims, levels, &need, &LinearSigns(&linear), |_, cells| {
        // Integrate the cells that can be; the others keep their error, never a class.
        let runnable: Vec<usize> = cells.iter().copied().filter(|c| linear[c].error.is_none()).collect();
        let chunks: Vec<&[usize]> = runnable.chunks(backend.chunk_hint().max(1)).collect();
        pipelined(
            chunks,
            |chunk| {
                // The systems again (the linear pass kept only its results), piece by piece.
                let mut batch = BatchBuilder::default();
                for piece in chunk.chunks(CPU_CHUNK) {
                    let systems = piece
                        .par_iter()
                        .map(|&c| Ok(sweep.model(c)?.system()?))
                        .collect::<Result<Vec<crate::model::System>>>()?;
                    batch.append(batch_of(&systems, piece, &cfg)?);
                }
                Ok((chunk, batch.finish()))
            },
            |(chunk, batch), prepare_s, stall_s| {
                let (acc, timing) = integrate(backend, &batch, &cfg, chunk.len(), prepare_s, stall_s)?;
                timings.record(timing);
                for (&c, a) in chunk.iter().zip(&acc) {
                    outcomes.insert(c, classify(a, &cfg));
                }
                Ok(())
            },
        )?;
        resolved += cells.len();
        progress(resolved.min(total), total);
        Ok(cells.iter().map(|c| nl_key(outcomes.get(c))).collect())
    })?;
    let out = range
        .map(|c| {
            let (res, _) = done[&c];
            let mut r = linear[&c].clone();
            let source = match res {
                refine::Resolution::Integrated(_) => c,
                refine::Resolution::Inferred { source, .. } => source,
            };
            // An inferred cell takes its source's outcome; a cell that cannot be integrated
            // keeps its error (and none).
            if r.error.is_none() {
                r.outcome = outcomes.get(&source).copied();
                r.resolution = Some(res);
            }
            r
        })
        .collect();
    progress(total, total);
    Ok((out, timings))
}

/// Parse atlas CSV rows back into cell results (for merge and rendering).
pub fn parse_csv(sweep: &Sweep, text: &str) -> Result<Vec<CellResult>> {
    let refined = sweep.run.refine.is_some();
    parse_rows("atlas", &csv_header(sweep), &sweep.axes, text, |row| {
        let (cell, c) = (row.cell, &row.fields);
        let resolution = if refined && !c[11].is_empty() {
            let level: u8 = c[12].parse().map_err(|_| format!("level = `{}` is not a level", c[12]))?;
            Some(match c[11] {
                "false" => super::refine::Resolution::Integrated(level),
                // The source cell is not in the CSV; the figures need only the flag.
                "true" => super::refine::Resolution::Inferred { level, source: cell },
                v => return Err(format!("inferred = `{v}`: expected true or false")),
            })
        } else {
            None
        };
        let outcome = match c[4] {
            "" | "failed" => None,
            key => {
                let class = parse_class(key).ok_or_else(|| format!("class = `{key}` is not a class"))?;
                Some(Outcome {
                    class,
                    growth_rate_per_s: row.num(5)?,
                    contact_loss_fraction: row.num(6)?,
                    frequency_hz: row.num(7)?,
                    peak_contact_force_n: row.num(8)?,
                    largest_gap_m: row.num(9)?,
                    mu_estimate: row.num(10)?,
                    first_contact_loss_s: f64::NAN,
                    events: 0,
                })
            }
        };
        if !matches!(c[3], "" | "true" | "false") {
            return Err(format!("linear_stable = `{}`: expected true, false or empty", c[3]));
        }
        let r = CellResult {
            cell,
            linear_re: row.num(0)?,
            linear_freq: row.num(1)?,
            linear_zeta: row.num(2)?,
            outcome,
            error: row.error(),
            resolution,
        };
        row_consistent(&r, c[3], c[4]).map_err(|m| format!("cell {cell}: {m}"))?;
        Ok(r)
    })
}

/// One row of a map's CSV (an atlas, a trigger or a tolerance map), split into its header's
/// columns, its cell index and axis values already checked against the grid.
pub(crate) struct Row<'a> {
    pub cell: usize,
    /// The fields after the cell index and the axis values, the error last.
    pub fields: Vec<&'a str>,
    /// Their column names.
    names: &'a [String],
}

impl Row<'_> {
    /// Field `i` as a number (empty: NaN), or a message naming its column.
    pub fn num(&self, i: usize) -> std::result::Result<f64, String> {
        number(self.fields[i]).map_err(|v| format!("{} = `{v}` is not a number", self.names[i]))
    }

    /// Field `i` as a count, or a message naming its column.
    pub fn count(&self, i: usize) -> std::result::Result<u64, String> {
        self.fields[i].parse().map_err(|_| format!("{} = `{}` is not a count", self.names[i], self.fields[i]))
    }

    /// The name of field `i`'s column.
    pub fn name(&self, i: usize) -> &str {
        &self.names[i]
    }

    /// The last field, the error: None where empty, unquoted.
    pub fn error(&self) -> Option<String> {
        self.fields.last().filter(|e| !e.is_empty()).map(|e| unquote(e))
    }
}

/// Parse the rows of a `what` CSV (`atlas`, `trigger`, ...) whose header must be `header`:
/// each row split into the header's columns (the last, the error, may hold quoted commas: the
/// fixed columns are split off the front), its cell index and axis values checked against the
/// grid of `axes`, and then made a cell by `cell`, whose message is prefixed with the line.
pub(crate) fn parse_rows<T>(
    what: &str,
    header: &[String],
    axes: &[super::Axis],
    text: &str,
    cell: impl Fn(&Row) -> std::result::Result<T, String>,
) -> Result<Vec<T>> {
    let joined = header.join(",");
    let mut lines = text.lines();
    let first = lines.next().ok_or_else(|| InputError(format!("empty {what} CSV")))?;
    if first != joined {
        bail!(InputError(format!("{what} CSV header does not match the sweep: expected `{joined}`, found `{first}`")));
    }
    let (na, nc) = (axes.len(), header.len());
    lines
        .enumerate()
        .map(|(k, line)| {
            let bad = |m: String| InputError(format!("{what} CSV line {}: {m}", k + 2));
            let cols: Vec<&str> = line.splitn(nc, ',').collect();
            if cols.len() != nc {
                bail!(bad(format!("expected {nc} columns")));
            }
            let index: usize = cols[0].parse().map_err(|_| bad(format!("bad cell `{}`", cols[0])))?;
            check_axes(axes, index, &cols[1..=na]).map_err(bad)?;
            let row = Row { cell: index, fields: cols[na + 1..].to_vec(), names: &header[na + 1..] };
            Ok(cell(&row).map_err(bad)?)
        })
        .collect()
}

/// What the columns of one row imply of each other, as [`csv_rows`] writes them: a row that
/// breaks it was edited or damaged (a merge must not take it). `stable` and `class` are the
/// row's `linear_stable` and `class` fields.
fn row_consistent(r: &CellResult, stable: &str, class: &str) -> std::result::Result<(), String> {
    let failed = class == "failed";
    if failed != r.error.is_some() {
        return Err(format!("class = `{class}` but error = `{}`", r.error.as_deref().unwrap_or("")));
    }
    if failed {
        return if stable.is_empty() { Ok(()) } else { Err(format!("a failed cell with linear_stable = {stable}")) };
    }
    let (re, zeta, f) = (r.linear_re, r.linear_zeta, r.linear_freq);
    if !re.is_finite() {
        return Err(format!("linear_re_max_per_s = {re} on a cell that did not fail"));
    }
    if stable != (re <= 0.0).to_string() {
        return Err(format!("linear_stable = `{stable}` but linear_re_max_per_s = {re}"));
    }
    // zeta = -Re(lambda)/|lambda| of the same eigenvalue: within [-1, 1], opposite in sign.
    if zeta.is_finite() && (zeta.abs() > 1.0 + 1e-9 || (re != 0.0 && zeta != 0.0 && (zeta > 0.0) == (re > 0.0))) {
        return Err(format!("linear_damping_ratio = {zeta} cannot belong to linear_re_max_per_s = {re}"));
    }
    if f.is_finite() && f < 0.0 {
        return Err(format!("linear_frequency_hz = {f} is negative"));
    }
    // The class follows from the outcome's own numbers (sim::classify), except where it was
    // inferred from a neighbour by refinement (then the neighbour's numbers are not written).
    let Some(o) = r.outcome.filter(|_| !r.resolution.is_some_and(|x| x.inferred())) else { return Ok(()) };
    let loss = o.contact_loss_fraction;
    if o.class == Class::NonFinite {
        return if loss.is_nan() && o.growth_rate_per_s.is_nan() {
            Ok(())
        } else {
            Err("class = non_finite with finite outcome numbers".into())
        };
    }
    // A sum of f32 steps over the window can round a little past a whole window.
    if !(-1e-9..=1.0 + 1e-3).contains(&loss) {
        return Err(format!("contact_loss_fraction = {loss}: expected 0 to 1"));
    }
    let cycle = loss > crate::sim::LOSS_FRACTION_THRESHOLD;
    if cycle != (o.class == Class::CollisionalLimitCycle) {
        return Err(format!("class = {} but contact_loss_fraction = {loss}", o.class.key()));
    }
    let g = o.growth_rate_per_s;
    if g.is_finite() && ((o.class == Class::Grows && g <= 0.0) || (o.class == Class::Decays && g > 0.0)) {
        return Err(format!("class = {} but growth_rate_per_s = {g}", o.class.key()));
    }
    Ok(())
}

/// A CSV number: empty is NaN (no value), anything else must parse.
pub(crate) fn number(s: &str) -> std::result::Result<f64, String> {
    if s.is_empty() {
        Ok(f64::NAN)
    } else {
        s.parse().map_err(|_| s.to_string())
    }
}

/// A row's axis values must be the grid's at its cell, as the CSV writes them.
pub(crate) fn check_axes(axes: &[super::Axis], cell: usize, values: &[&str]) -> std::result::Result<(), String> {
    let cells: usize = axes.iter().map(|a| a.values.len()).product();
    if cell >= cells {
        return Err(format!("cell {cell} is outside the grid of {cells} cells"));
    }
    let idx = super::spec::cell_index(axes, cell);
    for ((a, &i), v) in axes.iter().zip(&idx).zip(values) {
        if *v != format!("{:?}", a.values[i]) {
            return Err(format!("cell {cell}: {} = `{v}`, but the grid has {:?} there", a.param, a.values[i]));
        }
    }
    Ok(())
}

/// The sweep as its shards ran it: where the first shard's record says it was written with
/// `atlas --linear-only` (no time integration), the sweep without integration, and with the
/// refinement levels its record gives (`atlas --refine N`), so such shards merge against the
/// spec they were run from; otherwise the sweep itself (a shard that differs otherwise is
/// refused by the merge, naming what differs).
pub fn as_sharded(sweep: &Sweep, first_shard: &Path) -> Sweep {
    let recorded = std::fs::read_to_string(first_shard.join("atlas.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
    let mut s = sweep.clone();
    let Some(run) = recorded.as_ref().map(|m| &m["sweep"]["run"]) else { return s };
    if run["nonlinear"] == json!(false) && s.run.nonlinear {
        // As `atlas --linear-only` does: the rest of the run (refine included) as the spec says.
        s.run.nonlinear = false;
    } else if s.run.nonlinear {
        // `atlas --refine N` (or `--refine 0`) over the spec's [run] refine.
        s.run.refine = run["refine"].as_u64().and_then(|n| u32::try_from(n).ok());
    }
    s
}

/// Join shard CSV texts into the whole atlas CSV; every cell must appear exactly once.
pub fn merge_csv(sweep: &Sweep, shards: &[String]) -> Result<String> {
    merge_rows(&csv_header(sweep).join(","), sweep.cells(), shards)
}

/// Along a mu axis (axis 0) of a 2-D atlas: for every value of axis 1, the linear KB boundary,
/// the zero of Re(lambda)max interpolated between the last stable and the first unstable cell
/// going from mu = 0 towards negative mu. None where no crossing lies on the grid. `cells` is a
/// whole (or merged) atlas in cell order.
pub fn kb_boundaries(sweep: &Sweep, cells: &[CellResult]) -> Vec<(f64, Option<f64>)> {
    if sweep.axes.len() != 2 || sweep.axes[0].param != "mu" {
        return Vec::new();
    }
    let (mu, other) = (&sweep.axes[0].values, &sweep.axes[1].values);
    let n1 = other.len();
    let re =
        |i: usize, j: usize| cells.get(i * n1 + j).filter(|c| c.cell == i * n1 + j).map_or(f64::NAN, |c| c.linear_re);
    let mut order: Vec<usize> = (0..mu.len()).filter(|&i| mu[i] <= 0.0).collect();
    order.sort_by(|&a, &b| mu[b].total_cmp(&mu[a]));
    (0..n1)
        .map(|j| {
            let crossing = order.windows(2).find_map(|w| {
                let (a, b) = (re(w[0], j), re(w[1], j));
                (a <= 0.0 && b > 0.0).then(|| mu[w[0]] + (mu[w[1]] - mu[w[0]]) * (0.0 - a) / (b - a))
            });
            (other[j], crossing)
        })
        .collect()
}

/// The stable fractions of a whole (or merged) atlas: of the cells that ran, the linearly
/// stable share and, where cells were integrated, the share that stayed stable in time.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StableFractions {
    pub cells_ok: usize,
    pub linear: f64,
    /// Share of integrated cells whose class is neither unstable nor non-finite; None without integration.
    pub nonlinear: Option<f64>,
}

pub fn stable_fractions(cells: &[CellResult]) -> StableFractions {
    let ok: Vec<_> = cells.iter().filter(|c| !c.failed()).collect();
    // No cell that ran: no fraction (NaN), never a 0 % or 100 % that reads as a result.
    let linear = if ok.is_empty() {
        f64::NAN
    } else {
        ok.iter().filter(|c| c.linear_re <= 0.0).count() as f64 / ok.len() as f64
    };
    let with: Vec<Outcome> = ok.iter().filter_map(|c| c.outcome).collect();
    let nonlinear =
        (!with.is_empty()).then(|| with.iter().filter(|o| o.class == Class::Decays).count() as f64 / with.len() as f64);
    StableFractions { cells_ok: ok.len(), linear, nonlinear }
}

/// The KB boundary (linear, interpolated between cells) of a design with the contact offset
/// at 0 where the kind has one: the single number a countermeasure table compares.
pub fn kb_boundary_at_zero_offset(model: &crate::model::Model) -> Result<f64> {
    let mut at0 = model.clone();
    if at0.params.index("a_mm").is_some() {
        at0.params.set("a_mm", 0.0).map_err(anyhow::Error::msg)?;
    }
    Ok(crate::linear::boundary(&at0, crate::linear::Side::Kb, Default::default())?.mu().unwrap_or(f64::NAN))
}

/// The summary lines of a whole atlas: stable fractions and the KB boundary along mu.
pub fn summary(sweep: &Sweep, cells: &[CellResult]) -> Vec<String> {
    let mut lines = Vec::new();
    let f = stable_fractions(cells);
    if f.cells_ok == 0 {
        return lines;
    }
    let mut l = format!("linearly stable: {:.1} % of cells", 100.0 * f.linear);
    if let Some(nl) = f.nonlinear {
        l += &format!("; stable in time integration: {:.1} %", 100.0 * nl);
    }
    lines.push(l);
    let kb = kb_boundaries(sweep, cells);
    if !kb.is_empty() {
        let found: Vec<f64> = kb.iter().filter_map(|k| k.1).collect();
        if found.is_empty() {
            lines.push("no KB boundary on the grid".into());
        } else {
            let lo = found.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = found.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            // Axis values come from log spacing: print them to 6 decimals, trailing zeros cut.
            let short = |v: f64| {
                let t = format!("{v:.6}");
                t.trim_end_matches('0').trim_end_matches('.').to_string()
            };
            lines.push(format!(
                "linear KB boundary over {} = {}..{}: mu from {lo:.4} to {hi:.4} ({} of {} rows cross)",
                sweep.axes[1].param,
                short(kb[0].0),
                short(kb[kb.len() - 1].0),
                found.len(),
                kb.len()
            ));
        }
    }
    lines
}

impl SweepKind for Sweep {
    type Cell = CellResult;

    fn kind(&self) -> &'static str {
        "atlas"
    }

    fn name(&self) -> &str {
        &self.name
    }

    fn axes(&self) -> &[super::Axis] {
        &self.axes
    }

    fn needs_backend(&self) -> bool {
        self.run.nonlinear
    }

    fn run_cells(
        &self,
        backend: Option<&dyn Backend>,
        shard: Shard,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<(Vec<CellResult>, serde_json::Value)> {
        let (cells, t) = run(self, backend, shard, progress)?;
        Ok((cells, json!(t)))
    }

    fn csv(&self, cells: &[CellResult]) -> String {
        format!("{}\n{}", csv_header(self).join(","), csv_rows(self, cells))
    }

    fn csv_header(&self) -> String {
        csv_header(self).join(",")
    }

    fn parse_csv(&self, text: &str) -> Result<Vec<CellResult>> {
        parse_csv(self, text)
    }

    fn describe(&self) -> serde_json::Value {
        json!({
            "name": self.name,
            "spec": self.origin,
            "preset": self.base.origin,
            "model": self.base.name,
            "kind": self.base.kind.key(),
            "fixed": self.fixed,
            "parameters": self.base.params.iter().collect::<Vec<_>>(),
            "effects": self.base.params.effects_iter().collect::<Vec<_>>(),
            "axes": self.axes,
            "cells": self.cells(),
            "run": self.run,
        })
    }

    fn fingerprint_keys(&self) -> &'static [&'static str] {
        &["name", "model", "kind", "fixed", "parameters", "effects", "axes", "cells", "run"]
    }

    fn counts(&self, cells: &[CellResult]) -> serde_json::Value {
        let mut v = json!({ "failed_cells": cells.iter().filter(|c| c.failed()).count() });
        if let Some(levels) = self.run.refine {
            let res: Vec<_> = cells.iter().filter_map(|c| c.resolution).collect();
            let per_level = |inferred: bool| {
                let top = res.iter().map(|r| r.level()).max().unwrap_or(0);
                (0..=top)
                    .map(|l| res.iter().filter(|r| r.level() == l && r.inferred() == inferred).count())
                    .collect::<Vec<_>>()
            };
            v["refinement"] = json!({
                "levels": levels,
                "integrated_cells": res.iter().filter(|r| !r.inferred()).count(),
                "inferred_cells": res.iter().filter(|r| r.inferred()).count(),
                "integrated_per_level": per_level(false),
                "inferred_per_level": per_level(true),
                "undecided_band_per_s": super::refine::UNDECIDED_BAND_PER_S,
            });
        }
        v
    }

    fn precision_label(&self, backend: Option<&dyn Backend>) -> &'static str {
        backend.map_or("f64 (linear)", |b| b.precision().label())
    }

    fn render(&self, cells: &[CellResult], measured: &[(f64, f64, bool)], out: &Path) -> Result<Vec<String>> {
        plots::render(self, cells, &super::subtitle(String::new(), &self.fixed), measured, out)
    }

    fn summary(&self, cells: &[CellResult]) -> Vec<String> {
        summary(self, cells)
    }

    fn view_panel(&self, title: &str, cells: &[CellResult]) -> crate::render::viewer::MapPanel {
        super::view::friction_panel(self, title, cells)
    }

    fn view_quantities(&self, panels: &[crate::render::viewer::MapPanel]) -> Vec<crate::render::viewer::Quantity> {
        super::view::friction_quantities(panels)
    }

    fn timing_line(&self, cells: &[CellResult], timings: &serde_json::Value) -> String {
        let t = |k: &str| timings[k].as_f64();
        let (l, n) = (t("linear_s").unwrap_or(0.0), t("nonlinear_s").unwrap_or(0.0));
        let failed = cells.iter().filter(|c| c.failed()).count();
        let wall = t("wall_s").unwrap_or(l + n);
        if n == 0.0 {
            return format!("{} cells in {wall:.1} s (linear {l:.1} s); {failed} failed", cells.len());
        }
        let device = t("device_s").map(|d| format!(", device {d:.1} s")).unwrap_or_default();
        format!(
            "{} cells in {wall:.1} s (host linear and batches {l:.1} s, integration {n:.1} s{device}, \
             overlapped; integration waited {:.1} s for the host); {failed} failed",
            cells.len(),
            t("stall_s").unwrap_or(0.0)
        )
    }

    fn rate(&self, backend: Option<&dyn Backend>, shard: Shard) -> Result<crate::resources::Rate> {
        let cells = super::probe_cells(shard.range(self.cells()));
        let backend = backend.filter(|_| self.run.nonlinear);
        let dt = self.run.dt_s;
        let full = RunConfig::new(self.run.t_s, dt);
        let t = Instant::now();
        let p = prepare(self, &cells, backend.is_some(), &full)?;
        let host_s_per_cell = t.elapsed().as_secs_f64() / cells.len().max(1) as f64;
        let mut variant_steps_per_s = 0.0;
        if let (Some(b), false) = (backend, p.batch.is_empty()) {
            let mut batch = p.batch;
            let in_run = shard.range(self.cells()).len();
            let variants = b.chunk_hint().min(in_run).clamp(1, super::PROBE_VARIANTS);
            let pattern = batch.variants.clone();
            batch.variants = pattern.iter().cycle().take(variants).cloned().collect();
            variant_steps_per_s = super::measure_rate(full.steps as usize, |steps| {
                let cfg = RunConfig::new(steps as f64 * dt, dt);
                b.run(&batch, &cfg)?;
                Ok(variants * cfg.steps as usize)
            })?;
        }
        Ok(crate::resources::Rate { host_s_per_cell, variant_steps_per_s })
    }

    fn estimate(&self, shard: Shard) -> crate::resources::Estimate {
        use crate::resources::{Estimate, ATLAS_CELL_BYTES, VARIANT_BYTES};
        let cells = shard.range(self.cells()).len() as f64;
        let steps = if self.run.nonlinear { (self.run.t_s / self.run.dt_s).round() } else { 0.0 };
        Estimate {
            what: format!("atlas {}, {} cells", self.name, cells),
            // Two chunks in flight (one prepared, one integrated), of a GPU's size at most.
            bytes: cells * ATLAS_CELL_BYTES + cells.min(2.0 * crate::backend::GPU_CHUNK as f64) * VARIANT_BYTES,
            variant_steps: cells * steps,
        }
    }

    fn with_design(&self, design: &str) -> Result<Sweep> {
        let mut sw = self.clone();
        sw.base = crate::model::preset::load_design(design)?;
        for ax in &self.axes {
            if sw.base.params.index(&ax.param).is_none() {
                bail!(crate::error::InputError(format!(
                    "{design}: has no parameter `{}` for the sweep's axis",
                    ax.param
                )));
            }
        }
        // The spec's [fixed] overrides hold for every design, as for the atlas itself.
        let fixed: Vec<String> = self.fixed.iter().map(|(k, v)| format!("{k}={v}")).collect();
        crate::model::preset::apply_overrides(&mut sw.base, &fixed)
            .map_err(|e| crate::error::InputError(format!("{design}: [fixed]: {e}")))?;
        Ok(sw)
    }

    fn compare(
        &self,
        labels: &[String],
        results: &[(Sweep, Vec<CellResult>)],
        out: &Path,
    ) -> Result<super::Comparison> {
        // Table.
        let mut csv =
            Csv::new(&["design", "linear_stable_fraction", "nonlinear_stable_fraction", "kb_boundary_mu_at_a0"]);
        let mut rows = Vec::new();
        for (l, (sw, cells)) in labels.iter().zip(results) {
            let f = stable_fractions(cells);
            let (lin, nls) = (f.linear, f.nonlinear.unwrap_or(f64::NAN));
            let kb = kb_boundary_at_zero_offset(&sw.base)?;
            csv.row(&[Cell::S(l.clone()), Cell::F(lin), Cell::F(nls), Cell::F(kb)]);
            rows.push((l.clone(), lin, nls, kb));
        }
        csv.write(&out.join("compare.csv"))?;
        // Side-by-side maps on one scale.
        let (ax, ay) = (&self.axes[0], &self.axes[1]);
        let grid = |cells: &[CellResult], f: &dyn Fn(&CellResult) -> f64| -> Vec<Vec<f64>> {
            (0..ay.values.len())
                .map(|iy| (0..ax.values.len()).map(|ix| f(&cells[ix * ay.values.len() + iy])).collect())
                .collect()
        };
        let panel = |title: String, values: Vec<Vec<f64>>, curves: Vec<(Vec<(f64, f64)>, bool)>| Heatmap {
            title,
            x: ax.values.clone(),
            y: ay.values.clone(),
            x_log: ax.spacing == Spacing::Log,
            y_log: ay.spacing == Spacing::Log,
            x_label: ax.label(),
            y_label: ay.label(),
            values,
            labels: Vec::new(),
            notes: Vec::new(),
            vlines: if ax.param == "mu" { vec![0.0] } else { Vec::new() },
            points: Vec::new(),
            curves,
        };
        let scale =
            Scale::two_sided(results.iter().flat_map(|(_, c)| c.iter().map(|x| x.linear_re)), 20.0, "Re(λ)max [1/s]");
        let lin_panels: Vec<Heatmap> = labels
            .iter()
            .zip(results)
            .map(|(l, (sw, c))| {
                // Each design's exact boundaries: linear solid, nonlinear (if integrated) dashed.
                let curves =
                    super::boundary::curves(sw, c).into_iter().map(|b| (b.points, b.kind == "nonlinear")).collect();
                panel(l.clone(), grid(c, &|x| x.linear_re), curves)
            })
            .collect();
        let n = lin_panels.len();
        let png = render_heatmaps(
            "countermeasures: linear Re(λ)max on one scale, stability boundary in black",
            &lin_panels,
            n.min(3),
            &scale,
            (460, 380),
        )?;
        write_atomic(&out.join("compare_linear.png"), &png)?;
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
                panel(format!("{l} vs {}", labels[0]), values, Vec::new())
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
        write_atomic(&out.join("compare_difference.png"), &png)?;
        Ok(super::Comparison {
            table: rows
                .iter()
                .map(|r| json!({"design": r.0, "linear_stable_fraction": r.1, "nonlinear_stable_fraction": r.2, "kb_boundary_mu_at_a0": r.3}))
                .collect(),
            lines: std::iter::once(format!("{:<40} {:>14} {:>17} {:>14}", "design", "linear stable", "nonlinear stable", "KB mu at a=0"))
                .chain(rows.iter().map(|(l, lin, nls, kb)| {
                    if lin.is_nan() {
                        format!("{l:<40} no cell ran: no statistic")
                    } else {
                        format!("{:<40} {:>13.1}% {:>16.1}% {:>14.4}", l, 100.0 * lin, 100.0 * nls, kb)
                    }
                }))
                .collect(),
            files: vec!["compare.csv".into(), "compare_linear.png".into(), "compare_difference.png".into()],
        })
    }
}
