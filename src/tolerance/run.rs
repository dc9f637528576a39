//! Probability of instability under a tolerance: every unit of a design (or of each sweep
//! cell) analysed linearly and, where asked, integrated on the backend; counts, P(unstable)
//! with 95 % Wilson intervals, and the output sets (`probability.csv` / `units.csv`,
//! `tolerance.json`, `probability.png`).
//!
//! The intervals are binomial: with quasi-random units the error of P is usually smaller, so
//! they are conservative. A unit whose model is refused (a sampled value outside its
//! parameter's constraints) or whose run fails is counted as failed and left out of P, never
//! counted as stable.

use std::path::Path;

use anyhow::{Context, Result};
use rayon::prelude::*;
use serde::Serialize;
use serde_json::json;

use super::sampling::normals;
use super::spec::{Nominal, Tolerance};
use super::stats::wilson;
use crate::atlas::shards::Origin;
use crate::atlas::spec::Sweep;
use crate::atlas::Shard;
use crate::backend::Backend;
use crate::io::{write_json, Cell, Csv, OutputSet};
use crate::model::Model;
use crate::sim::{classify, Batch, Class, RunConfig};

/// One unit's linear result (and class where integrated).
#[derive(Debug, Clone, Serialize)]
pub struct Unit {
    pub values: Vec<f64>,
    /// Re(lambda)max (1/s); NaN where the unit's model failed.
    pub re_max: f64,
    pub class: Option<Class>,
    pub error: Option<String>,
}

/// Counts over the units of one design or cell.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Estimate {
    pub units: u64,
    pub failed: u64,
    pub unstable: u64,
    pub p: f64,
    pub p_lo: f64,
    pub p_hi: f64,
}

impl Estimate {
    /// P with its interval and counts, as summaries print it.
    pub fn text(&self) -> String {
        super::stats::p_text(self.p, self.p_lo, self.p_hi, self.unstable, self.units - self.failed)
    }

    /// The counts of `flags` (per unit: None failed, else unstable or not), P and its interval.
    pub(crate) fn of(flags: impl Iterator<Item = Option<bool>>) -> Estimate {
        let mut e = Estimate::default();
        for f in flags {
            e.units += 1;
            match f {
                None => e.failed += 1,
                Some(true) => e.unstable += 1,
                Some(false) => {}
            }
        }
        let n = e.units - e.failed;
        e.p = if n > 0 { e.unstable as f64 / n as f64 } else { f64::NAN };
        (e.p_lo, e.p_hi) = wilson(e.unstable, n);
        e
    }
}

/// The linear estimate and, when integrated, the nonlinear one, of one design or cell.
#[derive(Debug, Clone, Serialize)]
pub struct DesignEstimate {
    /// The nominal design's Re(lambda)max (1/s) and linear verdict.
    pub nominal_re_max: f64,
    pub linear: Estimate,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nonlinear: Option<Estimate>,
}

/// The units' models around a nominal one.
pub fn unit_models(nominal: &Model, tol: &Tolerance, z: &[Vec<f64>]) -> Vec<(Vec<f64>, Result<Model, String>)> {
    z.iter()
        .map(|zi| {
            let values: Vec<f64> =
                tol.params.iter().zip(zi).map(|(p, &z)| p.dist.value(nominal.params.get(&p.param), z)).collect();
            let mut m = nominal.clone();
            let r = tol
                .params
                .iter()
                .zip(&values)
                .try_for_each(|(p, &v)| m.params.set(&p.param, v))
                .map_err(|e| e.to_string())
                .map(|_| m);
            (values, r)
        })
        .collect()
}

fn linear_re(m: &Model) -> Result<f64, String> {
    let sys = m.system().map_err(|e| e.to_string())?;
    crate::linear::modes::max_growth_rate(&sys).map_err(|e| e.to_string())
}

/// Analyse the units of one nominal design: linear always, integrated with `backend`.
pub fn units_of(
    nominal: &Model,
    tol: &Tolerance,
    z: &[Vec<f64>],
    backend: Option<&dyn Backend>,
    cfg: &RunConfig,
) -> Result<Vec<Unit>> {
    let models = unit_models(nominal, tol, z);
    let mut units: Vec<Unit> = models
        .iter()
        .map(|(values, m)| {
            let (re_max, error) = match m.as_ref().map_err(|e| e.clone()).and_then(linear_re) {
                Ok(re) => (re, None),
                Err(e) => (f64::NAN, Some(e)),
            };
            Unit { values: values.clone(), re_max, class: None, error }
        })
        .collect();
    if let Some(b) = backend {
        let mut systems = Vec::new();
        let mut at = Vec::new();
        for (i, (_, m)) in models.iter().enumerate() {
            if units[i].error.is_some() {
                continue;
            }
            let m = m.as_ref().expect("no error");
            let sys = m.system().expect("analysed above");
            let modes = match crate::linear::modes(&sys) {
                Ok(m) => m,
                Err(e) => {
                    units[i].error = Some(e.to_string());
                    continue;
                }
            };
            match crate::sim::admissible::check(&sys, &modes, cfg.dt) {
                Ok(()) => {
                    systems.push(sys);
                    at.push(i);
                }
                Err(e) => units[i].error = Some(format!("not integrated: {e}")),
            }
        }
        if !systems.is_empty() {
            let batch = Batch::from_systems(&systems, cfg).map_err(anyhow::Error::from)?;
            let acc = b.run(&batch, cfg)?;
            for (&i, a) in at.iter().zip(&acc) {
                units[i].class = Some(classify(a, cfg).class);
            }
        }
    }
    Ok(units)
}

/// Linear verdict of a unit: None where it failed.
fn linear_flag(u: &Unit) -> Option<bool> {
    u.re_max.is_finite().then_some(u.re_max > 0.0)
}

/// Nonlinear verdict of a unit: None where it failed, was not integrated or is undecided.
fn nonlinear_flag(u: &Unit) -> Option<bool> {
    match u.class? {
        Class::NonFinite | Class::Undecided => None,
        c => Some(c.is_unstable()),
    }
}

pub fn estimate(nominal: &Model, units: &[Unit], integrated: bool) -> DesignEstimate {
    DesignEstimate {
        nominal_re_max: linear_re(nominal).unwrap_or(f64::NAN),
        linear: Estimate::of(units.iter().map(linear_flag)),
        nonlinear: integrated.then(|| Estimate::of(units.iter().map(nonlinear_flag))),
    }
}

/// The run config of integrated units: the sweep's, else the documented protocol.
pub fn run_config(tol: &Tolerance) -> RunConfig {
    match &tol.nominal {
        Nominal::Sweep(s) => RunConfig::new(s.run.t_s, s.run.dt_s),
        Nominal::Design { .. } => RunConfig::default(),
    }
}

/// P(unstable) of one design under the tolerance (for `compare` and the design form).
pub fn design(nominal: &Model, tol: &Tolerance, backend: Option<&dyn Backend>) -> Result<(Vec<Unit>, DesignEstimate)> {
    let z = normals(tol);
    let units = units_of(nominal, tol, &z, backend.filter(|_| tol.nonlinear), &run_config(tol))?;
    let e = estimate(nominal, &units, tol.nonlinear && backend.is_some());
    Ok((units, e))
}

/// One cell of a tolerance map.
#[derive(Debug, Clone, Serialize)]
pub struct CellEstimate {
    pub cell: usize,
    pub estimate: DesignEstimate,
    /// Why the nominal cell has no model (its estimate is empty then).
    pub error: Option<String>,
}

/// P(unstable) in every cell of `shard`; cells in parallel, units in order within a cell, so
/// the result is independent of threads and shards.
pub fn sweep_cells(
    sweep: &Sweep,
    tol: &Tolerance,
    backend: Option<&dyn Backend>,
    shard: Shard,
    progress: &dyn crate::progress::Progress,
) -> Result<Vec<CellEstimate>> {
    let z = normals(tol);
    let cfg = RunConfig::new(sweep.run.t_s, sweep.run.dt_s);
    let backend = backend.filter(|_| tol.nonlinear);
    let cells: Vec<usize> = shard.range(sweep.cells()).collect();
    let empty = DesignEstimate { nominal_re_max: f64::NAN, linear: Estimate::of(std::iter::empty()), nonlinear: None };
    let one = |c: usize, b: Option<&dyn Backend>| -> Result<CellEstimate> {
        Ok(match sweep.model(c) {
            Ok(m) => {
                let units = units_of(&m, tol, &z, b, &cfg).with_context(|| format!("cell {c}"))?;
                CellEstimate { cell: c, estimate: estimate(&m, &units, b.is_some()), error: None }
            }
            Err(e) => CellEstimate { cell: c, estimate: empty.clone(), error: Some(e.to_string()) },
        })
    };
    progress.begin(&format!("cells of {} units each", tol.samples), cells.len() as u64);
    let one = |c: usize, b: Option<&dyn Backend>| {
        let r = one(c, b);
        progress.advance(1);
        r
    };
    match backend {
        // Integrated units: one backend batch per cell (the backend parallelises inside).
        Some(b) => cells.iter().map(|&c| one(c, Some(b))).collect(),
        None => cells.par_iter().map(|&c| one(c, None)).collect(),
    }
}

/// Header of `probability.csv`.
pub fn csv_header(sweep: &Sweep, nonlinear: bool) -> Vec<String> {
    let mut h = vec!["cell".to_string()];
    h.extend(sweep.axes.iter().map(|a| a.param.clone()));
    h.extend(
        ["nominal_re_max_per_s", "nominal_linear_stable", "units", "failed", "unstable", "p_unstable", "p_lo", "p_hi"]
            .map(String::from),
    );
    if nonlinear {
        h.extend(["nl_failed", "nl_unstable", "nl_p_unstable", "nl_p_lo", "nl_p_hi"].map(String::from));
    }
    h.push("error".into());
    h
}

pub fn csv(sweep: &Sweep, cells: &[CellEstimate], nonlinear: bool) -> Csv {
    let header = csv_header(sweep, nonlinear);
    let mut t = Csv::new(&header.iter().map(String::as_str).collect::<Vec<_>>());
    for c in cells {
        let mut row = vec![Cell::I(c.cell as i64)];
        for (a, i) in sweep.axes.iter().zip(sweep.index(c.cell)) {
            row.push(Cell::F(a.values[i]));
        }
        let e = &c.estimate;
        let stable = if e.nominal_re_max.is_finite() { (e.nominal_re_max <= 0.0).to_string() } else { String::new() };
        row.extend([
            Cell::F(e.nominal_re_max),
            Cell::S(stable),
            Cell::I(e.linear.units as i64),
            Cell::I(e.linear.failed as i64),
            Cell::I(e.linear.unstable as i64),
            Cell::F(e.linear.p),
            Cell::F(e.linear.p_lo),
            Cell::F(e.linear.p_hi),
        ]);
        if nonlinear {
            // A cell without a nominal model has no integrated estimate: written as its linear
            // one is (no unit, P NaN, interval 0 to 1), never as P = 0.
            let n = e.nonlinear.unwrap_or_else(|| Estimate::of(std::iter::empty()));
            row.extend([
                Cell::I(n.failed as i64),
                Cell::I(n.unstable as i64),
                Cell::F(n.p),
                Cell::F(n.p_lo),
                Cell::F(n.p_hi),
            ]);
        }
        row.push(Cell::S(c.error.clone().unwrap_or_default()));
        t.row(&row);
    }
    t
}

/// What a tolerance run wrote and found.
#[derive(Debug)]
pub struct ToleranceRun {
    pub files: Vec<String>,
    pub summary: Vec<String>,
    pub meta: serde_json::Value,
}

/// What determines a tolerance run's units, recorded in `tolerance.json` as `tolerance`.
pub(crate) fn describe(tol: &Tolerance) -> serde_json::Value {
    json!({
        "name": tol.name,
        "origin": tol.origin,
        "spec": tol.text,
        "params": tol.params,
        "correlation": tol.correlation,
        "samples": tol.samples,
        "seed": tol.seed,
        "sampling": tol.sampling,
        "nonlinear": tol.nonlinear,
        "interval": "Wilson 95 % (binomial; conservative for quasi-random units)",
    })
}

/// Run a tolerance spec and write its output set into `out`.
pub fn write_tolerance(
    tol: &Tolerance,
    backend: Option<&dyn Backend>,
    shard: Shard,
    out: &Path,
    progress: &dyn crate::progress::Progress,
) -> Result<ToleranceRun> {
    let t0 = std::time::Instant::now();
    let integrated = tol.nonlinear && backend.is_some();
    if tol.nonlinear && backend.is_none() {
        return Err(crate::InputError(format!(
            "{}: nonlinear = true needs a backend to integrate the units",
            tol.origin
        ))
        .into());
    }
    match &tol.nominal {
        Nominal::Design { text, model } => {
            progress.begin(&format!("{} units of the design", tol.samples), 0);
            let (units, e) = design(model, tol, backend)?;
            progress.begin("writing", 0);
            if e.linear.failed == e.linear.units {
                // No valid unit: there is no probability to report, and NaN is not one.
                let first = units.iter().find_map(|u| u.error.clone()).unwrap_or_default();
                return Err(crate::InputError(format!(
                    "{}: every one of the {} units failed (the first: {first}): no probability to estimate; expected \
                     tolerances the model accepts",
                    tol.origin, e.linear.units
                ))
                .into());
            }
            let set = OutputSet::begin(out)?;
            let dir = set.dir();
            let mut header: Vec<String> = vec!["unit".into()];
            header.extend(tol.params.iter().map(|p| p.param.clone()));
            header.extend(["re_max_per_s", "class", "error"].map(String::from));
            let mut t = Csv::new(&header.iter().map(String::as_str).collect::<Vec<_>>());
            for (i, u) in units.iter().enumerate() {
                let mut row = vec![Cell::I(i as i64)];
                row.extend(u.values.iter().map(|&v| Cell::F(v)));
                row.push(Cell::F(u.re_max));
                row.push(Cell::S(u.class.map(|c| c.key().to_string()).unwrap_or_default()));
                row.push(Cell::S(u.error.clone().unwrap_or_default()));
                t.row(&row);
            }
            t.write(&dir.join("units.csv"))?;
            let files = ["units.csv", "tolerance.json", "index.html"];
            let meta = json!({
                "pantoscope_version": crate::VERSION,
                "tolerance": describe(tol),
                "design": text,
                "provenance": crate::io::Provenance::new("tolerance", model),
                "backend": backend.filter(|_| integrated).map(|b| b.name()),
                "estimate": e,
                "seconds": t0.elapsed().as_secs_f64(),
                "files": files,
            });
            write_json(&dir.join("tolerance.json"), &meta)?;
            let mut summary = vec![format!(
                "{text}: nominal Re(lambda)max {:.3} 1/s; P(unstable, linear) = {} ({} failed)",
                e.nominal_re_max,
                e.linear.text(),
                e.linear.failed
            )];
            if let Some(n) = e.nonlinear {
                summary.push(format!("P(unstable, integrated) = {} ({} failed or undecided)", n.text(), n.failed));
            }
            crate::render::viewer::write_folder_page(dir, &format!("P(unstable) of {text}"), summary.clone())?;
            set.commit()?;
            progress.end();
            Ok(ToleranceRun { files: files.map(String::from).to_vec(), summary, meta })
        }
        Nominal::Sweep(sweep) => {
            let cells = sweep_cells(sweep, tol, backend, shard, progress)?;
            progress.begin("writing", 0);
            let origin = Origin::run(shard, backend.filter(|_| integrated), t0.elapsed().as_secs_f64());
            let r = write_map_set(tol, sweep, &cells, &origin, out)?;
            progress.end();
            Ok(r)
        }
    }
}

/// Write the output set of the tolerance map `cells` of `sweep` under `tol` into `out`:
/// `probability.csv`, `tolerance.json` and, where the cells are the whole grid, the figures and
/// `index.html`. What a tolerance map's set holds, for a run ([`write_tolerance`]) and a merge
/// of shards ([`super::merge::merge`]) alike. The map is integrated where `tol` asks for it (a
/// run without a backend is refused before).
pub(crate) fn write_map_set(
    tol: &Tolerance,
    sweep: &Sweep,
    cells: &[CellEstimate],
    origin: &Origin,
    out: &Path,
) -> Result<ToleranceRun> {
    let integrated = tol.nonlinear;
    let whole = origin.whole();
    let set = OutputSet::begin(out)?;
    let dir = set.dir();
    csv(sweep, cells, integrated).write(&dir.join("probability.csv"))?;
    let mut files = vec!["probability.csv".to_string()];
    if whole {
        files.extend(super::plots::render(sweep, cells, tol, integrated, dir)?);
    }
    files.push("tolerance.json".into());
    if whole {
        files.push("index.html".into());
    }
    let max_p = cells.iter().map(|c| c.estimate.linear.p).filter(|p| p.is_finite()).fold(0.0, f64::max);
    let risky = cells.iter().filter(|c| c.estimate.nominal_re_max <= 0.0 && c.estimate.linear.p >= 0.05).count();
    let record = json!({
        "pantoscope_version": crate::VERSION,
        "tolerance": describe(tol),
        "sweep": { "name": sweep.name, "origin": sweep.origin, "spec": sweep.to_toml() },
        "provenance": crate::io::Provenance::new("tolerance", &sweep.base),
        "cells": cells.len(),
        "unit_analyses": cells.len() as u64 * tol.samples as u64,
        "nominally_stable_cells_with_p_at_least_5pct": risky,
        "files": files,
    });
    let meta = origin.write_record(record, &dir.join("tolerance.json"))?;
    let summary = vec![format!(
        "{} cells x {} units: largest P(unstable) {:.3}; {} nominally stable cells have P(unstable) >= 5 %",
        cells.len(),
        tol.samples,
        max_p,
        risky
    )];
    if whole {
        crate::atlas::view::write_tolerance_page(sweep, cells, summary.clone(), dir)?;
    }
    set.commit()?;
    Ok(ToleranceRun { files, summary, meta })
}

/// What a tolerance run of `shard` will take: its unit analyses (and integrations where the
/// spec asks for them) and the expected time at rates measured now on the nominal design (the
/// sweep's base): a linear analysis on the host, all cores busy, and `backend`'s integration.
pub fn plan(tol: &Tolerance, shard: Shard, backend: Option<&dyn Backend>) -> Result<crate::resources::Plan> {
    use crate::resources::{Estimate, Plan, ATLAS_CELL_BYTES, VARIANT_BYTES};
    let (cells, model) = match &tol.nominal {
        Nominal::Design { model, .. } => (1usize, model),
        Nominal::Sweep(s) => (shard.range(s.cells()).len(), &s.base),
    };
    let units = cells as f64 * tol.samples as f64;
    // Cells run in parallel, the units of one cell in order (the design form: one cell).
    let threads = rayon::current_num_threads().min(cells).max(1) as f64;
    let sys = model.system()?;
    let analyses_per_s = crate::atlas::measure_rate(1 << 12, |n| {
        for _ in 0..n {
            crate::linear::max_growth_rate(&model.system()?)?;
        }
        Ok(n)
    })? * threads;
    let cfg = run_config(tol);
    let integrate = tol.nonlinear && backend.is_some();
    let variant_steps = if integrate { units * cfg.steps as f64 } else { 0.0 };
    let mut basis =
        format!("{} analyses at {}/s on {} threads", crate::io::sig4(units), crate::io::sig4(analyses_per_s), threads);
    let mut seconds = units / analyses_per_s;
    if let (true, Some(b)) = (integrate, backend) {
        let n = b.chunk_hint().clamp(1, crate::atlas::PROBE_VARIANTS).min(tol.samples as usize);
        let batch = Batch::from_systems(&vec![sys.clone(); n], &cfg)?;
        let rate = crate::atlas::measure_rate(cfg.steps as usize, |steps| {
            let c = RunConfig::new(steps as f64 * cfg.dt, cfg.dt);
            b.run(&batch, &c)?;
            Ok(n * c.steps as usize)
        })?;
        seconds += variant_steps / rate;
        basis += &format!(", then {} variant-steps/s on {}", crate::io::sig4(rate), b.name());
    }
    Ok(Plan {
        estimate: Estimate {
            what: format!("tolerance {}, {cells} design(s) x {} units", tol.name, tol.samples),
            bytes: cells as f64 * ATLAS_CELL_BYTES + threads * tol.samples as f64 * VARIANT_BYTES,
            variant_steps,
        },
        seconds,
        basis: basis + ", measured on the nominal design just now",
    })
}
