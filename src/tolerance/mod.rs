//! Manufacturing tolerances: how likely a design is to flutter once built, and which
//! tolerance matters.
//!
//! - [`spec`]: tolerance specs (distributions about the nominal, correlations, sample count);
//! - [`sampling`]: quasi-random units (Owen-scrambled Sobol or Latin hypercube) through a
//!   Gaussian copula;
//! - [`run`]: P(unstable) per design or sweep cell, linear and (on the backend) integrated,
//!   with Wilson intervals; `probability.csv`, `tolerance.json`;
//! - [`sensitivity`]: first-order and total Sobol indices (Saltelli design, Jansen total
//!   estimator, bootstrap intervals) and `sensitivity.csv`;
//! - [`tail`]: P(unstable) far in the tail (1e-3 to 1e-6): FORM, SORM and importance sampling
//!   around the design point, which names the most likely failure;
//! - [`stats`]: binomial intervals; [`plots`]: `probability.png`, `sensitivity.png`;
//! - [`merge`]: the shards of a map over a sweep joined into the whole map.

pub mod merge;
pub mod plots;
pub mod run;
pub mod sampling;
pub mod sensitivity;
pub mod spec;
pub mod stats;
pub mod tail;

use std::path::Path;

use anyhow::Result;
use serde_json::json;

use crate::io::{write_atomic, write_json, Cell, Csv, OutputSet};
pub use run::{write_tolerance, DesignEstimate, Estimate, ToleranceRun};
pub use spec::{load, Tolerance};

/// Re(lambda)max (1/s) of `model` with each toleranced parameter at the unit-cube coordinate
/// `u` of its distribution (independent inputs); None where the model is refused or its
/// eigenvalues fail. The quantity of [`write_sensitivity`].
pub fn growth_at(model: &crate::model::Model, tol: &Tolerance, u: &[f64]) -> Option<f64> {
    let mut m = model.clone();
    for (p, &x) in tol.params.iter().zip(u) {
        let v = p.dist.value(model.params.get(&p.param), sampling::phi_inv(x));
        m.params.set(&p.param, v).ok()?;
    }
    crate::linear::modes::max_growth_rate(&m.system().ok()?).ok()
}

/// Fewest Saltelli base points a sensitivity run takes: the estimators' scatter falls as
/// 1/sqrt(N), and below 64 points an index's bootstrap interval is wider than the index's own
/// range [0, 1] for typical spreads (2 points gave a first-order index of 1.64).
pub const MIN_SOBOL_BASE_POINTS: u32 = 64;

/// What a sensitivity run wrote and found.
#[derive(Debug)]
pub struct SensitivityRun {
    pub table: Vec<String>,
    pub files: Vec<String>,
    pub meta: serde_json::Value,
}

/// Sobol indices of the nominal design's Re(lambda)max with respect to each toleranced
/// parameter (independent inputs only), `samples` base points of a Sobol sequence (the spec's
/// `sampling` and `nonlinear` do not apply: the Saltelli design needs Sobol points, and the
/// quantity is the linear growth rate), `bootstrap` resamples.
pub fn write_sensitivity(tol: &Tolerance, bootstrap: usize, out: &Path) -> Result<SensitivityRun> {
    let spec::Nominal::Design { text, model } = &tol.nominal else {
        return Err(crate::InputError(format!(
            "{}: sensitivity is of one design: give `design = ...`, not `sweep`",
            tol.origin
        ))
        .into());
    };
    if tol.correlated() {
        return Err(crate::InputError(format!(
            "{}: [[correlation]]: Sobol indices need independent inputs (with correlation they do not split the variance)",
            tol.origin
        ))
        .into());
    }
    if tol.samples < MIN_SOBOL_BASE_POINTS {
        return Err(crate::InputError(format!(
            "{}: samples = {}: Sobol indices need at least {MIN_SOBOL_BASE_POINTS} base points (fewer give indices \
             whose scatter exceeds their range)",
            tol.origin, tol.samples
        ))
        .into());
    }
    if tol.params.iter().all(|p| p.dist.is_zero()) {
        return Err(crate::InputError(format!(
            "{}: every toleranced parameter has zero spread: the growth rate does not vary, and its Sobol indices \
             (a share of zero variance) are undefined",
            tol.origin
        ))
        .into());
    }
    let t0 = std::time::Instant::now();
    let k = tol.params.len();
    let idx = sensitivity::sobol_indices(k, tol.samples, tol.seed, bootstrap, |u| growth_at(model, tol, u));
    if idx.base_points as usize - idx.dropped < 2 {
        anyhow::bail!(
            "{}: {} of {} base points failed (a sampled model refused or its eigenvalues failed): no indices to estimate",
            tol.origin,
            idx.dropped,
            idx.base_points
        );
    }
    let names: Vec<String> = tol.params.iter().map(|p| p.param.clone()).collect();
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by(|&a, &b| idx.inputs[b].total.total_cmp(&idx.inputs[a].total).then(a.cmp(&b)));
    let set = OutputSet::begin(out)?;
    let dir = set.dir();
    let mut t = Csv::new(&["rank", "param", "first", "first_lo", "first_hi", "total", "total_lo", "total_hi"]);
    let mut table = vec![format!(
        "{text}: Sobol indices of Re(lambda)max (mean {:.3} 1/s, variance {:.4} 1/s^2), {} base points, {} evaluations, {} dropped",
        idx.mean, idx.variance, idx.base_points, idx.evaluations, idx.dropped
    )];
    table.push(format!("{:>4}  {:<16} {:>22} {:>22}", "rank", "parameter", "first order [95 %]", "total [95 %]"));
    for (rank, &i) in order.iter().enumerate() {
        let r = &idx.inputs[i];
        t.row(&[
            Cell::I(rank as i64 + 1),
            Cell::S(names[i].clone()),
            Cell::F(r.first),
            Cell::F(r.first_lo),
            Cell::F(r.first_hi),
            Cell::F(r.total),
            Cell::F(r.total_lo),
            Cell::F(r.total_hi),
        ]);
        table.push(format!(
            "{:>4}  {:<16} {:>6.3} [{:>6.3}, {:>6.3}] {:>6.3} [{:>6.3}, {:>6.3}]",
            rank + 1,
            names[i],
            r.first,
            r.first_lo,
            r.first_hi,
            r.total,
            r.total_lo,
            r.total_hi
        ));
    }
    t.write(&dir.join("sensitivity.csv"))?;
    let png = plots::sensitivity_png(
        &format!("{text} — Sobol indices of Re(λ)max — {} base points", idx.base_points),
        &names,
        &idx,
        &order,
    )?;
    write_atomic(&dir.join("sensitivity.png"), &png)?;
    let files =
        vec!["sensitivity.csv".to_string(), "sensitivity.png".into(), "sensitivity.json".into(), "index.html".into()];
    let meta = json!({
        "pantoscope_version": crate::VERSION,
        "design": text,
        "tolerance": { "origin": tol.origin, "spec": tol.text, "params": tol.params, "samples": tol.samples, "seed": tol.seed },
        "provenance": crate::io::Provenance::new("sensitivity", model),
        "quantity": "Re(lambda)max [1/s] of the linearised sliding state",
        "method": "Saltelli (2010) design on an Owen-scrambled Sobol sequence; first order: Saltelli 2010; total: Jansen 1999; percentile bootstrap",
        "bootstrap": bootstrap,
        "indices": idx,
        "params": names,
        "seconds": t0.elapsed().as_secs_f64(),
        "files": files,
    });
    write_json(&dir.join("sensitivity.json"), &meta)?;
    let mut lines = vec![format!("{text}: Sobol indices of Re(λ)max over {} base points, ranked", idx.base_points)];
    lines.push(format!("{:>4}  {:<16} {:>24} {:>24}", "rank", "parameter", "first order [95 %]", "total [95 %]"));
    lines.extend(table.iter().cloned());
    crate::render::viewer::write_folder_page(dir, &format!("sensitivity of {text}"), lines)?;
    set.commit()?;
    Ok(SensitivityRun { table, files, meta })
}
