//! Shard folders read back for a merge, whichever map they hold (an atlas, a trigger map, a
//! tolerance map): which kind a folder is, each of its files checked against the manifest its
//! run wrote, one pantoscope version, one backend kind and precision, and the rows joined in
//! cell order once every shard's own rows have been checked. What makes shards parts of one
//! map (the sweep, a trigger's ladder, a tolerance) is each kind's own check, handed in.
//!
//! [`Origin`] is the other half: what a map's record says of who computed its cells (one run
//! of a shard, or the merge of shards), written by the one function that writes each kind's set.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde_json::json;

use super::spec::Sweep;
use super::{merge_rows, Shard};
use crate::backend::Backend;
use crate::error::InputError;

/// What a shard folder holds, known by the record its run wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapKind {
    Atlas,
    Trigger,
    Tolerance,
}

impl MapKind {
    const ALL: [MapKind; 3] = [MapKind::Atlas, MapKind::Trigger, MapKind::Tolerance];

    /// The record (JSON) a run of this kind writes beside its rows.
    pub fn record(self) -> &'static str {
        match self {
            MapKind::Atlas => "atlas.json",
            MapKind::Trigger => "trigger.json",
            MapKind::Tolerance => "tolerance.json",
        }
    }

    /// The CSV of its rows, one a cell, led by the cell index.
    pub fn rows(self) -> &'static str {
        match self {
            MapKind::Atlas => "atlas.csv",
            MapKind::Trigger => "trigger.csv",
            MapKind::Tolerance => "probability.csv",
        }
    }

    /// The command whose `--shard` writes such folders.
    pub fn command(self) -> &'static str {
        match self {
            MapKind::Atlas => "atlas",
            MapKind::Trigger => "trigger",
            MapKind::Tolerance => "tolerance",
        }
    }

    fn label(self) -> &'static str {
        match self {
            MapKind::Atlas => "an atlas shard",
            MapKind::Trigger => "a trigger shard",
            MapKind::Tolerance => "a tolerance shard",
        }
    }

    /// The kind of the shard folder `dir`: the record its manifest lists, or, in a folder
    /// without a manifest, the record it holds (the merge then refuses it for want of the
    /// manifest's checksums, which is the clearer message).
    pub fn of(dir: &Path) -> Result<MapKind, InputError> {
        let listed = crate::io::manifest_files(dir);
        let has = |f: &str| if listed.is_empty() { dir.join(f).is_file() } else { listed.iter().any(|l| l == f) };
        let kinds: Vec<MapKind> = MapKind::ALL.into_iter().filter(|k| has(k.record())).collect();
        match kinds[..] {
            [k] => Ok(k),
            [] => Err(InputError(format!(
                "{}: holds no atlas.json, trigger.json or tolerance.json: expected a shard folder from atlas, trigger or \
                 tolerance --shard",
                dir.display()
            ))),
            _ => Err(InputError(format!(
                "{}: holds the records of {} and {} at once: expected one shard's folder",
                dir.display(),
                kinds[0].label(),
                kinds[1].label()
            ))),
        }
    }

    /// The one kind of all `shards`; shards of different kinds are refused, naming a folder of
    /// each (each kind merges against its own spec, and one map is of one kind).
    pub fn of_shards(shards: &[PathBuf]) -> Result<MapKind, InputError> {
        let Some(first) = shards.first() else {
            return Err(InputError("no shard folders to merge".into()));
        };
        let kind = MapKind::of(first)?;
        for d in &shards[1..] {
            let k = MapKind::of(d)?;
            if k != kind {
                return Err(InputError(format!(
                    "{} holds {} ({}) but {} {} ({}): merge shards of one map",
                    first.display(),
                    kind.label(),
                    kind.record(),
                    d.display(),
                    k.label(),
                    k.record()
                )));
            }
        }
        Ok(kind)
    }
}

/// The shard folders of one merge, read and checked.
#[derive(Debug)]
pub struct Shards {
    pub kind: MapKind,
    pub dirs: Vec<PathBuf>,
    /// Each shard's rows ([`MapKind::rows`]) as its run wrote them.
    pub texts: Vec<String>,
    /// Each shard's record ([`MapKind::record`]).
    pub records: Vec<serde_json::Value>,
}

impl Shards {
    /// Read the folders `shards` of `kind` for a merge into `out`. Refused: `out` being one of
    /// them (writing over an input would destroy it before it is read in full), a file whose
    /// SHA-256 is not the one its shard's manifest records, a record that is not JSON, another
    /// pantoscope version, and shards that ran on different kinds of backend or in different
    /// precisions. `same(dir, record)` is the kind's own check that a shard is of the map being
    /// merged (its sweep, ladder or tolerance); it runs on every shard in turn.
    pub fn read(
        kind: MapKind,
        shards: &[PathBuf],
        out: &Path,
        same: impl Fn(&Path, &serde_json::Value) -> Result<()>,
    ) -> Result<Shards> {
        if shards.is_empty() {
            bail!(InputError("no shard folder to merge: expected one or more".into()));
        }
        let out_abs = std::fs::canonicalize(out).ok();
        if let Some(d) = shards.iter().find(|d| out_abs.is_some() && std::fs::canonicalize(d).ok() == out_abs) {
            bail!(InputError(format!(
                "--out {} is the shard {}: expected a folder of its own",
                out.display(),
                d.display()
            )));
        }
        let (mut texts, mut records) = (Vec::new(), Vec::new());
        for d in shards {
            texts.push(checked(kind, d, kind.rows())?);
            let m: serde_json::Value = serde_json::from_str(&checked(kind, d, kind.record())?)
                .map_err(|e| InputError(format!("{}/{} is not valid JSON: {e}", d.display(), kind.record())))?;
            if m["pantoscope_version"] != json!(crate::VERSION) {
                bail!(InputError(format!(
                    "{}: computed by pantoscope {}, this is {}: merge shards of one version",
                    d.display(),
                    m["pantoscope_version"],
                    crate::VERSION
                )));
            }
            same(d, &m)?;
            records.push(m);
        }
        // Shards of one map ran on one kind of backend in one precision.
        let class = |m: &serde_json::Value| {
            (m["backend"].as_str().map(|b| b.split(' ').next().unwrap_or(b).to_string()), m["precision"].clone())
        };
        if let Some((d, m)) = shards.iter().zip(&records).find(|(_, m)| class(m) != class(&records[0])) {
            bail!(InputError(format!(
                "{}: computed on {} in {}, but {} on {} in {}: merge shards of one backend and precision",
                d.display(),
                m["backend"],
                m["precision"],
                shards[0].display(),
                records[0]["backend"],
                records[0]["precision"]
            )));
        }
        Ok(Shards { kind, dirs: shards.to_vec(), texts, records })
    }

    /// The cells of the whole map: every shard's rows parsed by `parse` first (which checks
    /// each row against the grid and against itself, so nothing is written from a bad row),
    /// then all of them joined into cells `0..n`, each exactly once, in cell order
    /// ([`merge_rows`]; `header` is the CSV's), and that whole CSV parsed: the CSV and its cells.
    pub fn cells<C>(&self, header: &str, n: usize, parse: impl Fn(&str) -> Result<Vec<C>>) -> Result<(String, Vec<C>)> {
        for (d, t) in self.dirs.iter().zip(&self.texts) {
            parse(t).with_context(|| format!("{}/{}", d.display(), self.kind.rows()))?;
        }
        let csv = merge_rows(header, n, &self.texts)?;
        let cells = parse(&csv)?;
        Ok((csv, cells))
    }

    /// Who computed the merged cells: the whole grid, the first shard's backend and precision
    /// (the same kind for all, [`Shards::read`]), the shards' seconds summed, and each shard
    /// folder with its shard id.
    pub fn origin(&self) -> Origin {
        let first = &self.records[0];
        Origin {
            shard: Shard::WHOLE,
            backend: first["backend"].as_str().map(String::from),
            precision: first["precision"].as_str().unwrap_or_default().to_string(),
            seconds: self.records.iter().filter_map(|m| m["seconds"].as_f64()).sum(),
            merged_from: Some(
                self.dirs
                    .iter()
                    .zip(&self.records)
                    .map(|(d, m)| json!({ "folder": d.display().to_string(), "shard": m["shard"] }))
                    .collect(),
            ),
        }
    }
}

/// The file `f` of the shard folder `d`, as the shard's run wrote it: its SHA-256 against the
/// shard's manifest. A folder that is not there, or not readable, is an input to fix.
fn checked(kind: MapKind, d: &Path, f: &str) -> Result<String> {
    let text = crate::io::read_input(&d.join(f), crate::io::DATA_INPUT_LIMIT).map_err(|e| {
        InputError(format!(
            "cannot read {}/{f}: {e} (expected a shard folder from {} --shard)",
            d.display(),
            kind.command()
        ))
    })?;
    match crate::io::manifest_sha256(d, f).map_err(InputError)? {
        Some(h) if h == crate::io::sha256_hex(text.as_bytes()) => Ok(text),
        Some(_) => bail!(InputError(format!(
            "{}/{f} was changed after the shard was written (its SHA-256 is not the one its manifest records): rerun \
             that shard",
            d.display()
        ))),
        None => bail!(InputError(format!(
            "{}: its manifest records no checksum of {f} (written by an older pantoscope?): rerun that shard",
            d.display()
        ))),
    }
}

/// A trigger or tolerance shard's record is of `sweep`: the spec it ran (`sweep.spec`, as
/// [`Sweep::to_toml`] writes it; the first line that differs is named) and the model its cells
/// are over (`provenance`: a preset file edited between two shards changes no spec text).
pub fn same_sweep(dir: &Path, record: &serde_json::Value, sweep: &Sweep) -> Result<()> {
    let differs = |what: &str, detail: String| {
        InputError(format!(
            "{}: this shard was computed from a different sweep (its `{what}` differs from the spec's{detail})",
            dir.display()
        ))
    };
    let spec = sweep.to_toml();
    let theirs = record["sweep"]["spec"].as_str().unwrap_or_default();
    if theirs != spec {
        let (a, b): (Vec<&str>, Vec<&str>) = (theirs.lines().collect(), spec.lines().collect());
        let detail = (0..a.len().max(b.len())).find(|&i| a.get(i) != b.get(i)).map_or(String::new(), |i| {
            let (x, y) = (a.get(i).copied().unwrap_or(""), b.get(i).copied().unwrap_or(""));
            format!(": its line {} is `{x}`, the spec's `{y}`", i + 1)
        });
        bail!(differs("sweep.spec", detail));
    }
    let model = json!(crate::io::Provenance::new("", &sweep.base));
    if let Some(k) =
        ["model", "kind", "parameters", "effects"].into_iter().find(|k| record["provenance"][k] != model[k])
    {
        bail!(differs(&format!("provenance.{k}"), " (the preset changed?)".into()));
    }
    Ok(())
}

/// Who computed the cells of an output set: one run (of its shard) or a merge of shards.
/// Written into the set's record by [`Origin::write_record`].
#[derive(Debug, Clone)]
pub struct Origin {
    pub shard: Shard,
    pub backend: Option<String>,
    pub precision: String,
    /// The computation's seconds; for a merge, the shards' summed.
    pub seconds: f64,
    /// For a merge: each shard folder with its shard id.
    pub merged_from: Option<serde_json::Value>,
}

impl Origin {
    /// One run of `shard` on `backend` (none: linear analysis only, in f64) that took `seconds`.
    pub fn run(shard: Shard, backend: Option<&dyn Backend>, seconds: f64) -> Origin {
        Origin {
            shard,
            backend: backend.map(|b| b.name()),
            precision: backend.map_or("f64 (linear)", |b| b.precision().label()).to_string(),
            seconds,
            merged_from: None,
        }
    }

    /// Whether the set covers the whole grid (figures and a page are drawn of whole maps only).
    pub fn whole(&self) -> bool {
        self.shard == Shard::WHOLE
    }

    /// Write the record `meta` to `path` with `shard`, `backend`, `precision`, `seconds` and,
    /// for a merge, `merged_from` added.
    pub fn write_record(&self, mut meta: serde_json::Value, path: &Path) -> Result<serde_json::Value> {
        meta["shard"] = json!(self.shard);
        meta["backend"] = json!(self.backend);
        meta["precision"] = json!(self.precision);
        meta["seconds"] = json!(self.seconds);
        if let Some(m) = &self.merged_from {
            meta["merged_from"] = m.clone();
        }
        crate::io::write_json(path, &meta)?;
        Ok(meta)
    }
}
