//! Shards of a trigger map (`trigger --shard i/n`) joined into the whole map: exactly what the
//! unsharded run writes (the same `trigger.csv`, figure and page, its `trigger.json` with the
//! shards' seconds summed and where they came from).
//!
//! A shard is taken only when it is of this map: its files as its run wrote them, this
//! version, the same sweep and model, the same dip ladder, one backend kind and precision
//! ([`crate::atlas::shards`]), and every row what a run can write: its axis values the grid's,
//! its numbers numbers, and its columns in agreement with each other ([`parse_csv`]).

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};

use super::{csv_header, write_set, TriggerCell, TriggerOptions, TriggerRun};
use crate::atlas::friction::{parse_class, parse_rows};
use crate::atlas::shards::{same_sweep, MapKind, Shards};
use crate::atlas::spec::Sweep;
use crate::error::InputError;
use crate::sim::{Class, Outcome, RunConfig};

/// Join the trigger shard folders `shards` of `sweep` into the whole map in `out`.
pub fn merge(sweep: &Sweep, shards: &[PathBuf], out: &Path) -> Result<TriggerRun> {
    let read = Shards::read(MapKind::Trigger, shards, out, |d, m| same_sweep(d, m, sweep))?;
    let opts = ladder(sweep, &read)?;
    let header = csv_header(sweep).join(",");
    let (_, cells) = read.cells(&header, sweep.cells(), |text| parse_csv(sweep, &opts, text))?;
    write_set(sweep, &opts, &cells, &read.origin(), out)
}

/// The dip ladder every shard ran (`excitation` in its `trigger.json`): one for all, or the
/// shard of another ladder is refused naming the field that differs.
fn ladder(sweep: &Sweep, read: &Shards) -> Result<TriggerOptions> {
    let (first, d0) = (&read.records[0]["excitation"], &read.dirs[0]);
    for (d, m) in read.dirs.iter().zip(&read.records).skip(1) {
        let theirs = &m["excitation"];
        let mut keys = first.as_object().into_iter().chain(theirs.as_object()).flat_map(|o| o.keys());
        if let Some(k) = keys.find(|k| first[k.as_str()] != theirs[k.as_str()]) {
            bail!(InputError(format!(
                "{}: computed with another dip ladder than {} (its excitation {k} = {}, {}'s {}): merge shards of one \
                 ladder",
                d.display(),
                d0.display(),
                theirs[k.as_str()],
                d0.display(),
                first[k.as_str()]
            )));
        }
    }
    let opts: TriggerOptions = serde_json::from_value(first.clone())
        .map_err(|e| InputError(format!("{}/trigger.json: excitation: {e}", d0.display())))?;
    opts.check(sweep.run.t_s, sweep.run.dt_s)
        .map_err(|e| InputError(format!("{}/trigger.json: excitation: {e}", d0.display())))?;
    Ok(opts)
}

/// Parse `trigger.csv` rows of `sweep` under the ladder `opts` back into cells, each row
/// checked against the grid and against itself. The undisturbed run's outcome
/// comes back as its class alone ([`Outcome::class_only`]): the CSV records no more.
pub fn parse_csv(sweep: &Sweep, opts: &TriggerOptions, text: &str) -> Result<Vec<TriggerCell>> {
    let cfg = RunConfig::new(sweep.run.t_s, sweep.run.dt_s);
    parse_rows("trigger", &csv_header(sweep), &sweep.axes, text, |row| {
        let f = &row.fields;
        let outcome = match f[3] {
            "" => None,
            key => Some(Outcome::class_only(
                parse_class(key).ok_or_else(|| format!("class_no_dip = `{key}` is not a class"))?,
            )),
        };
        let slow_transient = match f[6] {
            "true" => true,
            "false" => false,
            v => return Err(format!("slow_transient = `{v}`: expected true or false")),
        };
        let t = TriggerCell {
            cell: row.cell,
            linear_re: row.num(0)?,
            linear_freq: row.num(1)?,
            outcome,
            trigger_mm: row.num(4)?,
            trigger_lo_mm: row.num(5)?,
            slow_transient,
            error: row.error(),
        };
        consistent(&t, f[2], opts, &cfg).map_err(|m| format!("cell {}: {m}", t.cell))?;
        Ok(t)
    })
}

/// What the columns of one row imply of each other, as [`super::run`] fills them: a row that
/// breaks it was edited or damaged, and a merge must not take it. `stable` is the row's
/// `linear_stable` field.
fn consistent(t: &TriggerCell, stable: &str, opts: &TriggerOptions, cfg: &RunConfig) -> Result<(), String> {
    let (re, freq, dip, lo) = (t.linear_re, t.linear_freq, t.trigger_mm, t.trigger_lo_mm);
    let expected = if re.is_finite() { (re <= 0.0).to_string() } else { String::new() };
    if stable != expected {
        return Err(format!("linear_stable = `{stable}` but linear_re_max_per_s = {re}"));
    }
    if freq < 0.0 {
        return Err(format!("linear_frequency_hz = {freq} is negative"));
    }
    if t.slow_transient != opts.slow_transient(re, cfg) {
        return Err(format!(
            "slow_transient = {} but 3 / |linear_re_max_per_s| = {} s against the {} s the run has after the dip",
            t.slow_transient,
            3.0 / re.abs(),
            cfg.t_end() - opts.dip_at_s - opts.dip_s
        ));
    }
    // A cell that failed has no trigger; every other one ran undisturbed, and has one.
    if let Some(e) = &t.error {
        return if dip.is_nan() && lo.is_nan() {
            Ok(())
        } else {
            Err(format!("trigger_mm = {dip}, trigger_lo_mm = {lo} on a failed cell (error = `{e}`): expected NaN"))
        };
    }
    let Some(class) = t.outcome.map(|o| o.class) else {
        return Err(
            "class_no_dip is empty on a cell with no error: every cell that ran has its undisturbed class".into()
        );
    };
    if class == Class::NonFinite {
        return Err("class_no_dip = non_finite on a cell with no error".into());
    }
    if dip.is_nan() {
        return Err("trigger_mm = NaN on a cell with no error".into());
    }
    // No dip is needed exactly where the undisturbed run already ends in the cycle.
    let cycle = class == Class::CollisionalLimitCycle;
    if cycle != (dip == 0.0) {
        return Err(format!("class_no_dip = {} but trigger_mm = {dip}", class.key()));
    }
    let fits = if dip == 0.0 {
        lo == 0.0
    } else if dip.is_infinite() {
        // No rung started it: the top rung is the largest dip known not to.
        lo == opts.to_mm
    } else {
        // A rung or a bisection point, above the largest dip known not to start the cycle (the
        // top rung, exp(ln(to / from)) times from, may round a little past to_mm).
        dip >= opts.from_mm && dip <= opts.to_mm * (1.0 + 1e-12) && lo >= 0.0 && lo < dip
    };
    if !fits {
        return Err(format!(
            "trigger_mm = {dip}, trigger_lo_mm = {lo}: expected 0 <= trigger_lo_mm < trigger_mm within the ladder's {} to \
             {} mm (both 0 where no dip is needed; trigger_lo_mm = to_mm where none up to it starts the cycle)",
            opts.from_mm, opts.to_mm
        ));
    }
    Ok(())
}
