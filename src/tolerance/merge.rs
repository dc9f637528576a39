//! Shards of a tolerance map (`tolerance SPEC --shard i/n` over a spec with `sweep`) joined
//! into the whole map: exactly what the unsharded run writes (the same `probability.csv`,
//! figures and page, its `tolerance.json` with the shards' seconds summed and where they came
//! from).
//!
//! A shard is taken only when it is of this map: its files as its run wrote them, this
//! version, the same sweep and model, the same tolerance (spec text, parameters, correlation,
//! samples, seed, sampling, integration), one backend kind and precision
//! ([`crate::atlas::shards`]), and every row what a run can write: its axis values the grid's,
//! its counts counts, and its probabilities the ones its counts give ([`parse_csv`]).

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};

use super::run::{csv_header, describe, write_map_set, CellEstimate, DesignEstimate, Estimate, ToleranceRun};
use super::spec::{Nominal, Tolerance};
use super::stats::wilson;
use crate::atlas::friction::{parse_rows, Row};
use crate::atlas::shards::{same_sweep, MapKind, Shards};
use crate::atlas::spec::Sweep;
use crate::error::InputError;

/// The keys of `tolerance` in `tolerance.json` that shards of one map share, the most telling
/// first (a spec with another seed differs in its text too; the seed is the one to name).
const SAME: [&str; 8] = ["samples", "seed", "sampling", "nonlinear", "params", "correlation", "name", "spec"];

/// Join the tolerance shard folders `shards` of the sweep spec `tol` into the whole map in `out`.
pub fn merge(tol: &Tolerance, shards: &[PathBuf], out: &Path) -> Result<ToleranceRun> {
    let Nominal::Sweep(sweep) = &tol.nominal else {
        bail!(InputError(format!(
            "{}: names one design (`design = ...`): only a spec over a `sweep` is run in shards to merge",
            tol.origin
        )));
    };
    let tol = as_sharded(tol, shards);
    let here = describe(&tol);
    let read = Shards::read(MapKind::Tolerance, shards, out, |d, m| {
        same_sweep(d, m, sweep)?;
        if let Some(k) = SAME.iter().find(|k| m["tolerance"][**k] != here[**k]) {
            // Short values are named (a seed, a count); a spec's text or its parameters are not.
            let (theirs, ours) = (m["tolerance"][*k].to_string(), here[*k].to_string());
            let values =
                if theirs.len() + ours.len() <= 80 { format!(": {theirs} against {ours}") } else { String::new() };
            // The units per cell are the first shard's (`as_sharded`): the one to name.
            let (whose, note) = match *k {
                "samples" => (shards[0].display().to_string(), "; tolerance --samples overrides the spec's"),
                _ => (tol.origin.clone(), ""),
            };
            bail!(InputError(format!(
                "{}: this shard was computed under a different tolerance (its `{k}` differs from {whose}'s{values}{note}): \
                 merge the shards of one tolerance spec",
                d.display()
            )));
        }
        Ok(())
    })?;
    let header = csv_header(sweep, tol.nonlinear).join(",");
    let (_, cells) = read.cells(&header, sweep.cells(), |text| parse_csv(sweep, &tol, text))?;
    write_map_set(&tol, sweep, &cells, &read.origin(), out)
}

/// The tolerance as its shards ran it: `tolerance --samples N` overrides the spec's units per
/// cell, so where the first shard records another valid count, the spec with that count (a
/// shard that differs from the first is then refused by the merge, naming what differs).
fn as_sharded(tol: &Tolerance, shards: &[PathBuf]) -> Tolerance {
    let mut t = tol.clone();
    let recorded = shards
        .first()
        .and_then(|d| std::fs::read_to_string(d.join("tolerance.json")).ok())
        .and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok())
        .and_then(|m| m["tolerance"]["samples"].as_u64());
    if let Some(n) =
        recorded.and_then(|n| u32::try_from(n).ok()).filter(|n| (1..=tol.sampling.max_samples()).contains(n))
    {
        t.samples = n;
    }
    t
}

/// Parse `probability.csv` rows of `sweep` under `tol` back into cells, each row checked against
/// the grid and against itself: the nominal verdict follows its growth rate, a cell has the
/// spec's units (none where its nominal model failed), and each estimate's P and interval are
/// the ones its counts give.
pub fn parse_csv(sweep: &Sweep, tol: &Tolerance, text: &str) -> Result<Vec<CellEstimate>> {
    parse_rows("tolerance", &csv_header(sweep, tol.nonlinear), &sweep.axes, text, |row| {
        let f = &row.fields;
        let (re, error) = (row.num(0)?, row.error());
        let expected = if re.is_finite() { (re <= 0.0).to_string() } else { String::new() };
        let cell = |m: String| format!("cell {}: {m}", row.cell);
        if f[1] != expected {
            return Err(cell(format!("nominal_linear_stable = `{}` but nominal_re_max_per_s = {re}", f[1])));
        }
        let units = row.count(2)?;
        // A cell whose nominal model fails has no units (and no growth rate); every other one the
        // spec's.
        let (want, why) = match &error {
            Some(_) => (0, "a cell whose nominal model failed has none".to_string()),
            None => (u64::from(tol.samples), format!("the spec samples {} a cell", tol.samples)),
        };
        if units != want {
            return Err(cell(format!("units = {units} but {why}")));
        }
        if error.is_some() && !re.is_nan() {
            return Err(cell(format!("nominal_re_max_per_s = {re} on a cell whose nominal model failed")));
        }
        let linear = estimate(row, units, 3).map_err(cell)?;
        let nonlinear = if tol.nonlinear {
            let n = estimate(row, units, 8).map_err(cell)?;
            // A unit whose linear analysis failed is never integrated.
            if n.failed < linear.failed {
                return Err(cell(format!("nl_failed = {} below failed = {}", n.failed, linear.failed)));
            }
            error.is_none().then_some(n)
        } else {
            None
        };
        Ok(CellEstimate { cell: row.cell, estimate: DesignEstimate { nominal_re_max: re, linear, nonlinear }, error })
    })
}

/// The estimate in the five fields from `at` (failed, unstable, P, its interval from, to) of
/// `units` units, as [`Estimate::of`] makes it: failed <= units, unstable <= units - failed,
/// P = unstable / (units - failed) (NaN with no valid unit) and the Wilson interval, to rounding.
/// The numbers are kept as written (the merged CSV is the unsharded one, byte for byte).
fn estimate(row: &Row, units: u64, at: usize) -> Result<Estimate, String> {
    let name = |i: usize| row.name(at + i).to_string();
    let (failed, unstable) = (row.count(at)?, row.count(at + 1)?);
    let (p, p_lo, p_hi) = (row.num(at + 2)?, row.num(at + 3)?, row.num(at + 4)?);
    if failed > units {
        return Err(format!("{} = {failed} exceeds units = {units}", name(0)));
    }
    let n = units - failed;
    if unstable > n {
        return Err(format!("{} = {unstable} exceeds units - {} = {n}", name(1), name(0)));
    }
    let close = |a: f64, b: f64| (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-12;
    let want = if n > 0 { unstable as f64 / n as f64 } else { f64::NAN };
    if !close(p, want) {
        return Err(format!("{} = {p} but {} / (units - {}) = {unstable} / {n}", name(2), name(1), name(0)));
    }
    let (lo, hi) = wilson(unstable, n);
    if !close(p_lo, lo) || !close(p_hi, hi) {
        return Err(format!(
            "{} = {p_lo}, {} = {p_hi} but the 95 % Wilson interval of {unstable} in {n} is {lo} to {hi}",
            name(3),
            name(4)
        ));
    }
    Ok(Estimate { units, failed, unstable, p, p_lo, p_hi })
}
