//! `scan`: the nonlinear outcome and the linear prediction of variants along one parameter,
//! computed as a one-axis friction atlas and written as its own table (`scan.csv`), figure
//! (`scan.png`, growth rates and contact loss against the parameter) and `scan.json`.

use std::path::Path;

use anyhow::{bail, Result};
use serde_json::json;

use super::friction::{self, CellResult};
use super::spec::{Axis, AxisSpec, RunFile, RunSpec, Spacing, SpecFile, SpecHeader, Sweep};
use super::Shard;
use crate::backend::Backend;
use crate::error::InputError;
use crate::io::{write_atomic, write_json, Cell, Csv, Provenance};
use crate::model::Model;
use crate::render::{self, Figure, Panel, Series, BLUE, RED};
use crate::sim::{RunConfig, OUTCOME_COLUMNS};

/// A scan written to disk: the cells in order of the parameter, and the metadata.
pub struct ScanRun {
    pub key: &'static str,
    pub values: Vec<f64>,
    pub cells: Vec<CellResult>,
    pub integration_seconds: f64,
    pub meta: serde_json::Value,
}

/// `count` evenly spaced values of `key` from `from` to `to` (ends included), each integrated
/// for `t_s` at `dt_s` on `backend`; outputs in `out`.
#[allow(clippy::too_many_arguments)]
pub fn scan(
    model: &Model,
    key: &'static str,
    from: f64,
    to: f64,
    count: usize,
    (t_s, dt_s): (f64, f64),
    backend: &dyn Backend,
    out: &Path,
) -> Result<ScanRun> {
    let spec = model.params.spec(model.params.index(key).ok_or_else(|| InputError(format!("no parameter `{key}`")))?);
    let values: Vec<f64> = (0..count).map(|i| from + (to - from) * i as f64 / (count - 1) as f64).collect();
    let spec_file = SpecFile {
        atlas: SpecHeader { name: format!("scan-{key}"), preset: model.origin.clone(), description: String::new() },
        axis: vec![AxisSpec { param: key.to_string(), from, to, count: count as i64, spacing: None }],
        fixed: Default::default(),
        run: Some(RunFile { nonlinear: Some(true), t_s: Some(t_s), dt_s: Some(dt_s), refine: None }),
    };
    let sweep = Sweep {
        name: format!("scan-{key}"),
        origin: model.origin.clone(),
        spec: spec_file,
        base: model.clone(),
        fixed: Vec::new(),
        axes: vec![Axis { param: key.to_string(), unit: spec.unit.to_string(), spacing: Spacing::Linear, values }],
        run: RunSpec { nonlinear: true, t_s, dt_s, refine: None },
    };
    let (cells, timings) = friction::run(&sweep, Some(backend), Shard::WHOLE, |_, _| {})?;
    let values = sweep.axes[0].values.clone();
    if let Some((v, e)) = values.iter().zip(&cells).find_map(|(v, c)| c.error.as_ref().map(|e| (v, e))) {
        bail!(InputError(format!("{key} = {v}: {e}")));
    }
    let cfg = RunConfig::new(t_s, dt_s);
    let mut header = vec![key, "linear_re_max_per_s", "linear_frequency_hz", "class"];
    header.extend(OUTCOME_COLUMNS);
    header.push("first_contact_loss_s");
    let mut csv = Csv::new(&header);
    let (mut lin_pts, mut nl_pts, mut loss_pts) = (vec![], vec![], vec![]);
    for (v, c) in values.iter().zip(&cells) {
        let o = c.outcome.expect("every scan cell is integrated");
        let mut row = vec![Cell::F(*v), Cell::F(c.linear_re), Cell::F(c.linear_freq), Cell::S(o.class.key().into())];
        row.extend(o.values().map(Cell::F));
        row.push(Cell::F(o.first_contact_loss_s));
        csv.row(&row);
        lin_pts.push((*v, c.linear_re));
        nl_pts.push((*v, o.growth_rate_per_s));
        loss_pts.push((*v, o.contact_loss_fraction));
    }
    let set = crate::io::OutputSet::begin(out)?;
    let out = set.dir();
    csv.write(&out.join("scan.csv"))?;
    let x_label = sweep.axes[0].label();
    let fig = Figure {
        title: format!("{}: linear vs nonlinear along {}", model.name, crate::model::params::symbol(key)),
        width: 1000,
        height: 800,
        panels: vec![
            Panel {
                title: "growth rate: linear Re(λ)max vs envelope growth before contact loss".into(),
                x_label: x_label.clone(),
                y_label: "growth rate [1/s]".into(),
                // The runs as points on the linear curve: where they agree, a second line would
                // lie under the first and hide it.
                series: vec![Series { label: Some("linear Re(λ)max".into()), points: lin_pts, color: BLUE, width: 2 }],
                dots: vec![render::Dots {
                    label: Some("time integration (one run a point)".into()),
                    points: nl_pts,
                    color: RED,
                    style: render::DotStyle::Open,
                }],
                hline: Some(0.0),
                ..Default::default()
            },
            Panel {
                title: "contact-loss fraction (last third of each run)".into(),
                x_label,
                y_label: "fraction of time without contact [-]".into(),
                series: vec![Series { label: None, points: loss_pts, color: RED, width: 2 }],
                y_range: Some((0.0, 1.0)),
                ..Default::default()
            },
        ],
    };
    write_atomic(&out.join("scan.png"), &render::render_png(&fig)?)?;
    let mut prov = Provenance::new("scan", model);
    prov.precision = backend.precision().label();
    let meta = json!({
        "provenance": prov,
        "backend": backend.name(),
        "param": key,
        "values": values,
        "run": cfg,
        "integration_seconds": timings.nonlinear_s,
        "outcomes": cells.iter().map(|c| c.outcome).collect::<Vec<_>>(),
        "files": ["scan.csv", "scan.png", "scan.json", "index.html"],
    });
    write_json(&out.join("scan.json"), &meta)?;
    let line = format!("{} variants along {key} from {from} to {to} on {}", values.len(), backend.name());
    crate::render::viewer::write_folder_page(out, &format!("scan of {}", model.name), vec![line])?;
    set.commit()?;
    Ok(ScanRun { key, values, cells, integration_seconds: timings.nonlinear_s, meta })
}
