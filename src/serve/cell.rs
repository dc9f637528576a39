//! One cell of a served atlas or comparison, computed on request: the cell's model rebuilt from
//! the folder's own record (`atlas.json`, or `compare.json`'s per-design sweeps: every
//! parameter and effect as the run used them, not the preset file as it is now), its modes
//! and a time history recorded the way `pantoscope simulate` records it (the f64 CPU
//! recorder, the atlas' `t_s` and `dt_s`, the default kick), so the page's numbers are the
//! command's.

use std::path::Path;

use serde::Serialize;
use serde_json::Value;

use crate::model::{Model, ModelKind};
use crate::sim::history::{record, History, Recording};
use crate::sim::{Outcome, RunConfig};

/// Longest history a request may ask for (steps); longer runs are for `simulate` itself.
pub const MAX_CELL_STEPS: usize = 1_000_000;
/// Points of the drawn contact-force envelope (min and max per bucket keep every peak).
pub const ENVELOPE_BUCKETS: usize = 1000;

/// Why a cell request is refused (the message says what was expected).
#[derive(Debug, thiserror::Error)]
pub enum CellError {
    /// The request names no cell of this folder (HTTP 400).
    #[error("{0}")]
    BadRequest(String),
    /// The folder holds no cells to run (HTTP 404).
    #[error("{0}")]
    NoCells(String),
    /// The cell's model or run failed (HTTP 500 with the reason).
    #[error("{0}")]
    Failed(String),
}

/// A swept axis as the record states it.
#[derive(Debug, Clone)]
struct RecordAxis {
    param: String,
    values: Vec<f64>,
}

/// The runnable record of one panel: the base model and the grid over it.
#[derive(Debug, Clone)]
pub struct PanelRecord {
    base: Model,
    axes: Vec<RecordAxis>,
    t_s: f64,
    dt_s: f64,
}

/// The panels of the folder `dir` whose cells can be run: an atlas has one, a comparison one
/// per design; rail atlases, trigger and tolerance maps have none (their cells are runs of
/// other commands).
pub fn panels(dir: &Path) -> Result<Vec<PanelRecord>, CellError> {
    let read = |name: &str| -> Option<Result<Value, CellError>> {
        let p = dir.join(name);
        p.is_file().then(|| {
            let text = crate::io::read_input(&p, crate::io::DATA_INPUT_LIMIT)
                .map_err(|e| CellError::Failed(format!("cannot read {name}: {e}")))?;
            serde_json::from_str(&text).map_err(|e| CellError::Failed(format!("{name} is not valid JSON: {e}")))
        })
    };
    if let Some(meta) = read("atlas.json") {
        let meta = meta?;
        return Ok(vec![panel(&meta["sweep"], "atlas.json")?]);
    }
    if let Some(meta) = read("compare.json") {
        let meta = meta?;
        let sweeps = meta["design_sweeps"].as_array().ok_or_else(|| {
            CellError::NoCells("compare.json records no design sweeps (written by an older pantoscope)".into())
        })?;
        return sweeps.iter().map(|s| panel(s, "compare.json")).collect();
    }
    Err(CellError::NoCells(format!(
        "{} holds no atlas.json or compare.json: only atlas and comparison cells can be run here",
        dir.display()
    )))
}

fn panel(sweep: &Value, origin: &str) -> Result<PanelRecord, CellError> {
    let bad = |what: &str| CellError::NoCells(format!("{origin}: {what}"));
    let kind = sweep["kind"].as_str().ok_or_else(|| bad("no model kind"))?;
    let kind = ModelKind::from_key(kind).ok_or_else(|| {
        bad(&format!("cells of a `{kind}` atlas are not runs of `simulate` (rail atlases: use `pantoscope rail`)"))
    })?;
    let mut params = kind.blank_params();
    for p in sweep["parameters"].as_array().ok_or_else(|| bad("no parameters"))? {
        let (k, v) = (p[0].as_str(), p[1].as_f64());
        let (Some(k), Some(v)) = (k, v) else { return Err(bad(&format!("parameter entry {p} is not [key, number]"))) };
        params.set(k, v).map_err(|e| bad(&e.to_string()))?;
    }
    for e in sweep["effects"].as_array().ok_or_else(|| bad("no effects"))? {
        let (k, v) = (e[0].as_str(), e[1].as_bool());
        let (Some(k), Some(v)) = (k, v) else { return Err(bad(&format!("effect entry {e} is not [key, bool]"))) };
        params.set_effect(k, v).map_err(|e| bad(&e.to_string()))?;
    }
    let axes = sweep["axes"]
        .as_array()
        .ok_or_else(|| bad("no axes"))?
        .iter()
        .map(|a| {
            let param = a["param"].as_str().ok_or_else(|| bad("an axis without a param"))?.to_string();
            let values: Option<Vec<f64>> =
                a["values"].as_array().and_then(|v| v.iter().map(|x| x.as_f64()).collect::<Option<Vec<f64>>>());
            Ok(RecordAxis { param, values: values.ok_or_else(|| bad("an axis without numeric values"))? })
        })
        .collect::<Result<Vec<_>, CellError>>()?;
    let run = &sweep["run"];
    let (t_s, dt_s) = (run["t_s"].as_f64(), run["dt_s"].as_f64());
    let (Some(t_s), Some(dt_s)) = (t_s, dt_s) else { return Err(bad("no run t_s / dt_s")) };
    let base = Model {
        name: sweep["model"].as_str().unwrap_or("model").to_string(),
        description: String::new(),
        kind,
        params,
        origin: sweep["preset"].as_str().unwrap_or(origin).to_string(),
    };
    Ok(PanelRecord { base, axes, t_s, dt_s })
}

impl PanelRecord {
    pub fn cells(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }

    /// The model of `cell` (row-major: the last axis fastest, as the atlas numbers cells) and
    /// the axis values set.
    pub fn model(&self, cell: usize) -> Result<(Model, Vec<(String, f64)>), CellError> {
        let n = self.cells();
        if cell >= n {
            return Err(CellError::BadRequest(format!(
                "cell {cell} is not a cell of this map: expected 0..={}",
                n.saturating_sub(1)
            )));
        }
        let mut m = self.base.clone();
        let mut rest = cell;
        let mut set = Vec::new();
        for a in self.axes.iter().rev() {
            let v = a.values[rest % a.values.len()];
            rest /= a.values.len();
            m.params.set(&a.param, v).map_err(|e| CellError::Failed(format!("cell {cell}: {e}")))?;
            set.push((a.param.clone(), v));
        }
        set.reverse();
        Ok((m, set))
    }

    /// The cell's modes and time history.
    pub fn run(&self, cell: usize) -> Result<CellReport, CellError> {
        let (model, set) = self.model(cell)?;
        crate::sim::check_run(self.t_s, self.dt_s).map_err(|e| CellError::Failed(format!("the atlas' run: {e}")))?;
        let cfg = RunConfig::new(self.t_s, self.dt_s);
        if cfg.steps as usize > MAX_CELL_STEPS {
            return Err(CellError::BadRequest(format!(
                "the atlas' run is {} steps (t_s {} s at dt_s {} s), more than the {MAX_CELL_STEPS} a page request may \
                 ask for: run the command shown instead",
                cfg.steps, self.t_s, self.dt_s
            )));
        }
        let sys = model.system().map_err(|e| CellError::Failed(format!("cell {cell}: {e}")))?;
        let ma = crate::linear::modes(&sys).map_err(|e| CellError::Failed(format!("cell {cell}: modes: {e}")))?;
        let least = ma.least_stable();
        let modes = ma
            .modes
            .iter()
            .map(|m| {
                let s = ma.summarize(&sys, m);
                ModeRow {
                    frequency_hz: s.frequency_hz,
                    damping_ratio: s.damping_ratio,
                    growth_rate_per_s: s.growth_rate_per_s,
                    dominant_dof: s.dominant_dofs.first().map(|d| d.0.clone()).unwrap_or_default(),
                    least_stable: std::ptr::eq(m, least),
                }
            })
            .collect();
        let shape = sys
            .dof_names
            .iter()
            .zip(least.shape.iter())
            .map(|(d, p)| ShapeEntry { dof: d.to_string(), magnitude: p.norm(), phase_deg: p.arg().to_degrees() })
            .collect();
        let h = record(&sys, &cfg, Recording::ALL).map_err(|e| CellError::Failed(format!("cell {cell}: {e}")))?;
        Ok(CellReport {
            cell,
            model: model.name.clone(),
            set: set.into_iter().map(|(k, v)| SetValue { param: k, value: v }).collect(),
            t_s: self.t_s,
            dt_s: self.dt_s,
            modes,
            least_stable_shape: shape,
            history: HistoryView::of(&h),
            outcome: h.outcome,
        })
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct SetValue {
    pub param: String,
    pub value: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct ModeRow {
    pub frequency_hz: f64,
    pub damping_ratio: f64,
    pub growth_rate_per_s: f64,
    /// The DOF with the largest kinetic-energy share.
    pub dominant_dof: String,
    pub least_stable: bool,
}

/// One DOF of the least-stable mode's shape (largest entry 1, phase against it).
#[derive(Debug, Clone, Serialize)]
pub struct ShapeEntry {
    pub dof: String,
    pub magnitude: f64,
    pub phase_deg: f64,
}

/// What the page draws of a history: the contact-force envelope over time buckets (min and
/// max of the samples in each, so no peak is lost), where contact was lost, and exact
/// statistics of every sample.
#[derive(Debug, Clone, Serialize)]
pub struct HistoryView {
    pub samples: usize,
    /// Start time of each bucket (s).
    pub t_s: Vec<f64>,
    pub force_min_n: Vec<f64>,
    pub force_max_n: Vec<f64>,
    /// Any sample of the bucket out of contact.
    pub lost: Vec<bool>,
    pub peak_contact_force_n: f64,
    pub min_contact_force_n: f64,
    pub final_contact_force_n: f64,
    pub final_t_s: f64,
}

impl HistoryView {
    pub fn of(h: &History) -> HistoryView {
        let n = h.samples.len();
        let buckets = n.clamp(1, ENVELOPE_BUCKETS);
        let mut v = HistoryView {
            samples: n,
            t_s: Vec::with_capacity(buckets),
            force_min_n: Vec::with_capacity(buckets),
            force_max_n: Vec::with_capacity(buckets),
            lost: Vec::with_capacity(buckets),
            peak_contact_force_n: h.samples.iter().map(|s| s.contact_force_n).fold(f64::NEG_INFINITY, f64::max),
            min_contact_force_n: h.samples.iter().map(|s| s.contact_force_n).fold(f64::INFINITY, f64::min),
            final_contact_force_n: h.samples.last().map_or(f64::NAN, |s| s.contact_force_n),
            final_t_s: h.samples.last().map_or(f64::NAN, |s| s.t_s),
        };
        for b in 0..buckets {
            let part = &h.samples[b * n / buckets..((b + 1) * n / buckets).max(b * n / buckets)];
            if part.is_empty() {
                continue;
            }
            v.t_s.push(part[0].t_s);
            v.force_min_n.push(part.iter().map(|s| s.contact_force_n).fold(f64::INFINITY, f64::min));
            v.force_max_n.push(part.iter().map(|s| s.contact_force_n).fold(f64::NEG_INFINITY, f64::max));
            v.lost.push(part.iter().any(|s| !s.in_contact));
        }
        v
    }
}

/// What `GET /api/cell` answers.
#[derive(Debug, Clone, Serialize)]
pub struct CellReport {
    pub cell: usize,
    pub model: String,
    /// The swept parameters' values of this cell.
    pub set: Vec<SetValue>,
    pub t_s: f64,
    pub dt_s: f64,
    /// Every mode, by frequency.
    pub modes: Vec<ModeRow>,
    pub least_stable_shape: Vec<ShapeEntry>,
    pub history: HistoryView,
    pub outcome: Outcome,
}
