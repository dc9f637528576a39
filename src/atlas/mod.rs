//! Design-space atlases: every cell of a sweep grid analysed linearly (least-stable mode) and,
//! optionally, integrated in time on a backend; streamed in chunks, sharded for clusters, merged
//! back, written as a tidy CSV and rendered as heatmaps.

pub mod plots;
pub mod rail;
pub mod spec;

use std::fmt::Write as _;
use std::io::IsTerminal;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use serde::Serialize;

use crate::backend::Backend;
use crate::io::{Cell, Csv};
use crate::sim::{classify, Batch, Class, Outcome, RunConfig, OUTCOME_COLUMNS};
pub use spec::{Axis, Spacing, Sweep};

/// Cells analysed per chunk: bounds the working set (models, systems, batches); the per-cell
/// results themselves (about 150 bytes a cell) are kept for the CSV and the figures.
pub const CHUNK: usize = 8192;

/// One slice of a grid for a cluster job: shard `index` of `count` (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parse `i/n`.
    pub fn parse(s: &str) -> Result<Shard, String> {
        let (i, n) = s.split_once('/').ok_or_else(|| format!("--shard {s}: expected i/n, e.g. 0/4"))?;
        let (i, n): (usize, usize) = (
            i.trim().parse().map_err(|_| format!("--shard {s}: `{i}` is not a shard index"))?,
            n.trim().parse().map_err(|_| format!("--shard {s}: `{n}` is not a shard count"))?,
        );
        if n == 0 || i >= n {
            return Err(format!("--shard {s}: expected 0 <= i < n"));
        }
        Ok(Shard { index: i, count: n })
    }

    /// The contiguous cell range of this shard.
    pub fn range(&self, cells: usize) -> std::ops::Range<usize> {
        (self.index * cells / self.count)..((self.index + 1) * cells / self.count)
    }
}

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
}

impl CellResult {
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
    h.push("error".to_string());
    h
}

pub fn parse_class(s: &str) -> Option<Class> {
    [Class::Decays, Class::Grows, Class::CollisionalLimitCycle, Class::NonFinite].into_iter().find(|c| c.key() == s)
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
        row.push(Cell::S(c.error.clone().unwrap_or_default()));
        csv.row(&row);
    }
    let text = csv.as_str();
    text[text.find('\n').map_or(0, |i| i + 1)..].to_string()
}

/// Timings of an atlas run (s).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Timings {
    pub linear_s: f64,
    pub nonlinear_s: f64,
}

/// Analyse the cells of `shard`. `progress(done, total)` is called after every chunk.
pub fn run(
    sweep: &Sweep,
    backend: Option<&dyn Backend>,
    shard: Shard,
    mut progress: impl FnMut(usize, usize),
) -> Result<(Vec<CellResult>, Timings)> {
    let range = shard.range(sweep.cells());
    let total = range.len();
    let cfg = RunConfig::new(sweep.run.t_s, sweep.run.dt_s);
    let mut out = Vec::with_capacity(total);
    let mut timings = Timings::default();
    let cells: Vec<usize> = range.collect();
    for chunk in cells.chunks(CHUNK) {
        let t = Instant::now();
        let analysed: Vec<(CellResult, Option<crate::model::System>)> = chunk
            .par_iter()
            .map(|&cell| {
                let fail = |e: String| {
                    (
                        CellResult {
                            cell,
                            linear_re: f64::NAN,
                            linear_freq: f64::NAN,
                            linear_zeta: f64::NAN,
                            outcome: None,
                            error: Some(e),
                        },
                        None,
                    )
                };
                let model = match sweep.model(cell) {
                    Ok(m) => m,
                    Err(e) => return fail(e),
                };
                let sys = match model.system() {
                    Ok(s) => s,
                    Err(e) => return fail(e.to_string()),
                };
                match crate::linear::modes(&sys) {
                    Ok(m) => {
                        let least = m.least_stable();
                        (
                            CellResult {
                                cell,
                                linear_re: least.lambda.re,
                                linear_freq: least.frequency_hz(),
                                linear_zeta: least.damping_ratio(),
                                outcome: None,
                                error: None,
                            },
                            Some(sys),
                        )
                    }
                    Err(e) => fail(e.to_string()),
                }
            })
            .collect();
        timings.linear_s += t.elapsed().as_secs_f64();
        let (mut results, systems): (Vec<CellResult>, Vec<Option<crate::model::System>>) = analysed.into_iter().unzip();
        if let (Some(b), true) = (backend, sweep.run.nonlinear) {
            let t = Instant::now();
            let ok: Vec<usize> = (0..results.len()).filter(|&i| systems[i].is_some()).collect();
            let sys: Vec<crate::model::System> = ok.iter().map(|&i| systems[i].clone().expect("filtered")).collect();
            if !sys.is_empty() {
                let batch = Batch::from_systems(&sys, &cfg)?;
                let acc = b.run(&batch, &cfg)?;
                for (&i, a) in ok.iter().zip(&acc) {
                    results[i].outcome = Some(classify(a, &cfg));
                }
            }
            timings.nonlinear_s += t.elapsed().as_secs_f64();
        }
        out.extend(results);
        progress(out.len(), total);
    }
    Ok((out, timings))
}

/// A progress reporter: a bar on a terminal, plain lines otherwise, nothing when quiet.
pub fn progress_reporter(quiet: bool, label: String) -> impl FnMut(usize, usize) {
    let tty = std::io::stderr().is_terminal();
    let start = Instant::now();
    move |done, total| {
        if quiet {
            return;
        }
        let pct = 100.0 * done as f64 / total.max(1) as f64;
        let el = start.elapsed().as_secs_f64();
        if tty {
            let bar: String = (0..30).map(|i| if (i as f64) < pct * 0.3 { '#' } else { '.' }).collect();
            eprint!("\r{label} [{bar}] {pct:5.1} % ({done}/{total} cells, {el:.1} s)");
            if done == total {
                eprintln!();
            }
        } else {
            eprintln!("{label}: {done}/{total} cells ({pct:.1} %, {el:.1} s)");
        }
    }
}

/// Parse atlas CSV rows back into cell results (for merge and rendering).
pub fn parse_csv(sweep: &Sweep, text: &str) -> Result<Vec<CellResult>> {
    let header = csv_header(sweep).join(",");
    let mut lines = text.lines();
    let first = lines.next().context("empty atlas CSV")?;
    if first != header {
        bail!("atlas CSV header does not match the sweep: expected `{header}`, found `{first}`");
    }
    let na = sweep.axes.len();
    let f = |s: &str| -> f64 {
        if s.is_empty() {
            f64::NAN
        } else {
            s.parse().unwrap_or(f64::NAN)
        }
    };
    lines
        .enumerate()
        .map(|(k, line)| {
            // The error column may hold quoted commas: split the fixed columns off the front.
            let cols: Vec<&str> = line.splitn(na + 13, ',').collect();
            if cols.len() != na + 13 {
                bail!("atlas CSV line {}: expected {} columns", k + 2, na + 13);
            }
            let cell: usize =
                cols[0].parse().with_context(|| format!("atlas CSV line {}: bad cell `{}`", k + 2, cols[0]))?;
            let c = &cols[na + 1..];
            let error = if c[11].is_empty() { None } else { Some(unquote(c[11])) };
            let outcome = parse_class(c[4]).map(|class| Outcome {
                class,
                growth_rate_per_s: f(c[5]),
                contact_loss_fraction: f(c[6]),
                frequency_hz: f(c[7]),
                peak_contact_force_n: f(c[8]),
                largest_gap_m: f(c[9]),
                mu_estimate: f(c[10]),
                first_contact_loss_s: f64::NAN,
                events: 0,
            });
            Ok(CellResult { cell, linear_re: f(c[0]), linear_freq: f(c[1]), linear_zeta: f(c[2]), outcome, error })
        })
        .collect()
}

/// Join shard CSV texts into the whole atlas CSV; every cell must appear exactly once.
pub fn merge_csv(sweep: &Sweep, shards: &[String]) -> Result<String> {
    merge_rows(&csv_header(sweep).join(","), sweep.cells(), shards)
}

/// Join shard CSVs (same header, rows led by their cell index) into one covering cells
/// `0..n` exactly once, in cell order.
pub fn merge_rows(header: &str, n: usize, shards: &[String]) -> Result<String> {
    let header = header.to_string();
    let mut rows: Vec<(usize, &str)> = Vec::new();
    for (k, text) in shards.iter().enumerate() {
        let mut lines = text.lines();
        if lines.next() != Some(header.as_str()) {
            bail!("shard {k}: its CSV header does not match the sweep");
        }
        for line in lines {
            let cell: usize = line
                .split(',')
                .next()
                .and_then(|c| c.parse().ok())
                .with_context(|| format!("shard {k}: bad row `{line}`"))?;
            rows.push((cell, line));
        }
    }
    rows.sort_by_key(|r| r.0);
    for (i, (cell, _)) in rows.iter().enumerate() {
        if *cell != i {
            bail!("the shards do not cover the grid exactly once: expected cell {i}, found {cell} ({} rows for {n} cells)", rows.len());
        }
    }
    if rows.len() != n {
        bail!("the shards do not cover the grid exactly once: they hold {} of its {n} cells", rows.len());
    }
    let mut out = header;
    out.push('\n');
    for (_, line) in rows {
        let _ = writeln!(out, "{line}");
    }
    Ok(out)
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
