//! Sweep specifications: which preset, which axes (up to four), which fixed overrides, how long
//! to integrate. TOML, validated with file/line errors like presets.
//!
//! ```toml
//! [atlas]
//! name = "mu-a"
//! preset = "frame-flutter"       # bundled name or a path (relative to this file)
//!
//! [[axis]]
//! param = "mu"                   # any preset parameter; aliases (ks, a) accepted
//! from = -1.2
//! to = 1.2
//! count = 97
//! spacing = "linear"             # or "log" (both ends of one sign)
//!
//! [fixed]                        # optional: preset overrides, like --set
//! gamma = 1.0
//!
//! [run]                          # optional
//! nonlinear = true               # also integrate every cell in time
//! t_s = 6.0
//! dt_s = 1e-4
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};
use thiserror::Error;
use toml::Spanned;

use crate::model::{preset, Model, ParamError, ParamSpec, PresetError};
use crate::rail::RailModel;

pub const MAX_AXES: usize = 4;
/// Largest grid: every cell keeps ~150 bytes of results for the figures.
pub const MAX_CELLS: usize = 50_000_000;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Spacing {
    Linear,
    Log,
}

/// One validated axis.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Axis {
    /// Canonical parameter key.
    pub param: String,
    pub unit: String,
    pub spacing: Spacing,
    pub values: Vec<f64>,
}

impl Axis {
    /// The axis as a figure labels it: engineering symbol and unit (`k_s [N/m]`).
    pub fn label(&self) -> String {
        crate::model::params::axis_label(&self.param, &self.unit)
    }
}

/// Most refinement levels (a level-0 spacing of 2^10 points).
pub const MAX_REFINE_LEVELS: u32 = 10;

/// Run settings of an atlas.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct RunSpec {
    pub nonlinear: bool,
    pub t_s: f64,
    pub dt_s: f64,
    /// Adaptive refinement of the integration: the levels (level-0 spacing 2^levels).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refine: Option<u32>,
}

/// A sweep spec as its file states it, before validation: what [`SpecFile::to_toml`] writes
/// and [`parse_any`] reads back (the round trip is tested). Validated sweeps keep theirs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecFile {
    pub atlas: SpecHeader,
    #[serde(default)]
    pub axis: Vec<AxisSpec>,
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    pub fixed: toml::Table,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<RunFile>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecHeader {
    pub name: String,
    /// A bundled preset name, or a path relative to the spec file.
    pub preset: String,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    pub param: String,
    pub from: f64,
    pub to: f64,
    pub count: i64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spacing: Option<Spacing>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nonlinear: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_s: Option<f64>,
    /// `true` (default levels) or a number of levels: adaptive refinement of the integration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refine: Option<toml::Value>,
}

impl SpecFile {
    /// The spec as TOML in the grammar [`parse_any`] reads.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a sweep spec always serialises")
    }
}

/// Axis indices of a cell of a grid over `axes` (row-major: the last axis varies fastest).
pub(crate) fn cell_index(axes: &[Axis], mut cell: usize) -> Vec<usize> {
    let mut idx = vec![0; axes.len()];
    for (k, a) in axes.iter().enumerate().rev() {
        idx[k] = cell % a.values.len();
        cell /= a.values.len();
    }
    idx
}

/// A validated sweep: the base model (preset + fixed overrides) and its axes.
#[derive(Debug, Clone)]
pub struct Sweep {
    pub name: String,
    pub origin: String,
    /// The spec as its file stated it.
    pub spec: SpecFile,
    pub base: Model,
    pub fixed: Vec<(String, String)>,
    pub axes: Vec<Axis>,
    pub run: RunSpec,
}

impl Sweep {
    /// The spec this sweep was read from, as TOML in the grammar the parser reads.
    pub fn to_toml(&self) -> String {
        self.spec.to_toml()
    }

    pub fn cells(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }

    /// Axis indices of a cell (row-major: the last axis varies fastest).
    pub fn index(&self, cell: usize) -> Vec<usize> {
        cell_index(&self.axes, cell)
    }

    /// The model of one cell.
    pub fn model(&self, cell: usize) -> Result<Model, ParamError> {
        let mut m = self.base.clone();
        for (a, i) in self.axes.iter().zip(self.index(cell)) {
            m.params.set(&a.param, a.values[i])?;
        }
        Ok(m)
    }
}

#[derive(Debug, Error)]
pub enum SpecError {
    #[error("{origin}: cannot read the sweep spec: {message}")]
    Io { origin: String, message: String },
    #[error("{origin}: {message}")]
    Toml { origin: String, message: String },
    #[error("{origin}:{line}: {message}")]
    Invalid { origin: String, line: usize, message: String },
    #[error("{origin}: {message}")]
    Spec { origin: String, message: String },
    #[error("{origin}: preset: {source}")]
    Preset { origin: String, source: PresetError },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpec {
    atlas: RawAtlas,
    #[serde(default)]
    axis: Vec<RawAxis>,
    #[serde(default)]
    fixed: toml::Table,
    run: Option<RawRun>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAtlas {
    name: String,
    preset: String,
    #[serde(default)]
    description: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAxis {
    param: Spanned<String>,
    from: Spanned<f64>,
    to: Spanned<f64>,
    count: Spanned<i64>,
    spacing: Option<Spacing>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRun {
    nonlinear: Option<bool>,
    t_s: Option<f64>,
    dt_s: Option<f64>,
    refine: Option<toml::Value>,
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// Read a sweep spec file.
pub fn load(path: &Path) -> Result<Sweep, SpecError> {
    let origin = path.display().to_string();
    let text = crate::io::read_input(path, crate::io::TOML_INPUT_LIMIT)
        .map_err(|e| SpecError::Io { origin: origin.clone(), message: e.to_string() })?;
    parse(&text, &origin, path.parent())
}

/// A sweep over a pantograph preset (friction atlas) or over a rail preset (rail atlas).
#[derive(Debug, Clone)]
pub enum AnySweep {
    Friction(Sweep),
    Rail(RailSweep),
}

impl AnySweep {
    /// The spec as its file stated it.
    pub fn spec(&self) -> &SpecFile {
        match self {
            AnySweep::Friction(s) => &s.spec,
            AnySweep::Rail(s) => &s.spec,
        }
    }

    pub fn axes(&self) -> &[Axis] {
        match self {
            AnySweep::Friction(s) => &s.axes,
            AnySweep::Rail(s) => &s.axes,
        }
    }
}

/// A validated sweep over a rail preset: the same axes, `[fixed]` and file format.
#[derive(Debug, Clone)]
pub struct RailSweep {
    pub name: String,
    pub origin: String,
    /// The spec as its file stated it.
    pub spec: SpecFile,
    pub base: RailModel,
    pub fixed: Vec<(String, String)>,
    pub axes: Vec<Axis>,
    pub dt_s: f64,
}

impl RailSweep {
    pub fn cells(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }

    /// Axis indices of a cell, as [`Sweep::index`].
    pub fn index(&self, cell: usize) -> Vec<usize> {
        cell_index(&self.axes, cell)
    }

    /// The model of one cell.
    pub fn model(&self, cell: usize) -> Result<RailModel, ParamError> {
        let idx = self.index(cell);
        // All axes first, then the cross-parameter check once: the axes' order must not matter.
        let mut m = self.base.clone();
        for (a, i) in self.axes.iter().zip(idx) {
            m.set_unchecked(&a.param, a.values[i])?;
        }
        m.check().map_err(|e| ParamError::Inconsistent { message: e.0 })?;
        Ok(m)
    }
}

/// Read a sweep spec of either kind.
pub fn load_any(path: &Path) -> Result<AnySweep, SpecError> {
    let origin = path.display().to_string();
    let text = crate::io::read_input(path, crate::io::TOML_INPUT_LIMIT)
        .map_err(|e| SpecError::Io { origin: origin.clone(), message: e.to_string() })?;
    parse_any(&text, &origin, path.parent())
}

/// Parse and validate a sweep spec over a pantograph preset; a rail preset is refused here
/// (see [`parse_any`]). A relative preset path is taken from `dir`.
pub fn parse(text: &str, origin: &str, dir: Option<&Path>) -> Result<Sweep, SpecError> {
    match parse_any(text, origin, dir)? {
        AnySweep::Friction(s) => Ok(s),
        AnySweep::Rail(_) => Err(SpecError::Spec {
            origin: origin.to_string(),
            message: "this spec sweeps a rail preset: run it with `pantoscope atlas`".into(),
        }),
    }
}

/// Parse and validate a sweep spec of either kind.
pub fn parse_any(text: &str, origin: &str, dir: Option<&Path>) -> Result<AnySweep, SpecError> {
    let raw: RawSpec = toml::from_str(text)
        .map_err(|e| SpecError::Toml { origin: origin.to_string(), message: crate::io::toml_message(text, &e) })?;
    let file = SpecFile {
        atlas: SpecHeader {
            name: raw.atlas.name.clone(),
            preset: raw.atlas.preset.clone(),
            description: raw.atlas.description.clone(),
        },
        axis: raw
            .axis
            .iter()
            .map(|a| AxisSpec {
                param: a.param.get_ref().clone(),
                from: *a.from.get_ref(),
                to: *a.to.get_ref(),
                count: *a.count.get_ref(),
                spacing: a.spacing,
            })
            .collect(),
        fixed: raw.fixed.clone(),
        run: raw.run.as_ref().map(|r| RunFile {
            nonlinear: r.nonlinear,
            t_s: r.t_s,
            dt_s: r.dt_s,
            refine: r.refine.clone(),
        }),
    };
    let spec_err = |message: String| SpecError::Spec { origin: origin.to_string(), message };
    let at = |offset: usize, message: String| SpecError::Invalid {
        origin: origin.to_string(),
        line: line_of(text, offset),
        message,
    };

    let bundled = preset::BUNDLED.iter().chain(crate::rail::BUNDLED).any(|(n, _)| *n == raw.atlas.preset);
    let preset_path = match dir {
        Some(d) if !bundled => d.join(&raw.atlas.preset).to_string_lossy().into_owned(),
        _ => raw.atlas.preset.clone(),
    };
    let mut fixed = Vec::new();
    for (k, v) in &raw.fixed {
        let value = match v {
            toml::Value::Float(f) => f.to_string(),
            toml::Value::Integer(i) => i.to_string(),
            toml::Value::Boolean(b) => b.to_string(),
            other => return Err(spec_err(format!("[fixed] {k} = {other}: expected a number or true/false"))),
        };
        fixed.push((k.clone(), value));
    }
    let overrides: Vec<String> = fixed.iter().map(|(k, v)| format!("{k}={v}")).collect();
    if raw.axis.len() > MAX_AXES {
        let fifth = &raw.axis[MAX_AXES];
        return Err(at(
            fifth.param.span().start,
            format!("a {}th axis (`{}`): at most {MAX_AXES} axes are allowed", raw.axis.len(), fifth.param.get_ref()),
        ));
    }
    if crate::rail::is_rail_preset(&preset_path) {
        let mut base = crate::rail::load(&preset_path)
            .map_err(|source| SpecError::Preset { origin: origin.to_string(), source })?;
        base.apply_overrides(&overrides)
            .map_err(|e| spec_err(format!("[fixed]: {}", e.to_string().trim_start_matches("--set "))))?;
        if raw.axis.is_empty() {
            return Err(spec_err("no [[axis]]: expected 1 to 4 axes".into()));
        }
        let axes = build_axes(&raw.axis, &base, &at)?;
        let mu = base.pantograph.params.get("mu");
        let slides = friction_works(base.pantograph.system().ok());
        check_fixed_and_axes(&fixed, &axes, &|k| base.param_spec(k).map(|s| s.key.to_string()), mu, slides)
            .map_err(spec_err)?;
        let r = raw.run.unwrap_or(RawRun { nonlinear: None, t_s: None, dt_s: None, refine: None });
        if r.t_s.is_some() || r.nonlinear.is_some() || r.refine.is_some() {
            return Err(spec_err(
                "[run]: a rail atlas takes only dt_s (a run lasts until the pantograph has crossed the section)".into(),
            ));
        }
        let dt_s = r.dt_s.unwrap_or(2e-4);
        crate::rail::kernel::RailSetup::new(&base, dt_s).map_err(|e| spec_err(format!("[run] dt_s = {dt_s}: {e}")))?;
        check_cells(&axes).map_err(spec_err)?;
        return Ok(AnySweep::Rail(RailSweep {
            name: raw.atlas.name,
            origin: origin.to_string(),
            spec: file,
            base,
            fixed,
            axes,
            dt_s,
        }));
    }
    let mut base =
        preset::load(&preset_path).map_err(|source| SpecError::Preset { origin: origin.to_string(), source })?;
    preset::apply_overrides(&mut base, &overrides)
        .map_err(|e| spec_err(format!("[fixed]: {}", e.to_string().trim_start_matches("--set "))))?;

    if raw.axis.is_empty() {
        return Err(spec_err("no [[axis]]: expected 1 to 4 axes".into()));
    }
    let axes = build_axes(&raw.axis, &base, &at)?;
    let slides = friction_works(base.system().ok());
    check_fixed_and_axes(&fixed, &axes, &|k| base.canonical(k), base.params.get("mu"), slides).map_err(spec_err)?;
    let r = raw.run.unwrap_or(RawRun { nonlinear: None, t_s: None, dt_s: None, refine: None });
    let refine = match &r.refine {
        None | Some(toml::Value::Boolean(false)) => None,
        Some(toml::Value::Boolean(true)) => Some(super::refine::DEFAULT_LEVELS),
        Some(toml::Value::Integer(n)) if (1..=MAX_REFINE_LEVELS as i64).contains(n) => Some(*n as u32),
        Some(v) => {
            return Err(spec_err(format!(
                "[run] refine = {v}: expected true, false or a number of levels in 1..={MAX_REFINE_LEVELS}"
            )))
        }
    };
    let run = RunSpec {
        nonlinear: r.nonlinear.unwrap_or(true),
        t_s: r.t_s.unwrap_or(6.0),
        dt_s: r.dt_s.unwrap_or(1e-4),
        refine,
    };
    if run.refine.is_some() && !run.nonlinear {
        return Err(spec_err("[run] refine: refinement is of the time integration, and nonlinear = false".into()));
    }
    crate::sim::check_run(run.t_s, run.dt_s).map_err(|e| spec_err(format!("[run]: {e}")))?;
    check_cells(&axes).map_err(spec_err)?;
    Ok(AnySweep::Friction(Sweep {
        name: raw.atlas.name,
        origin: origin.to_string(),
        spec: file,
        base,
        fixed,
        axes,
        run,
    }))
}

/// Whether sliding friction does work on the pantograph: its contact point moves along the
/// wire (a non-zero horizontal contact row `h`). Lumped models move only vertically, so mu and
/// the friction law change none of their cells. A model that does not assemble is left to the
/// cells' own errors.
fn friction_works(sys: Option<crate::model::System>) -> bool {
    sys.is_none_or(|s| s.h.iter().any(|x| *x != 0.0))
}

/// `[fixed]` and the axes must not name one parameter (the axis would silently win), an axis
/// over a friction-law parameter needs friction (mu not 0, or mu swept), and no friction axis
/// on a pantograph friction does no work on (`slides` false).
fn check_fixed_and_axes(
    fixed: &[(String, String)],
    axes: &[Axis],
    canonical: &dyn Fn(&str) -> Option<String>,
    mu: f64,
    slides: bool,
) -> Result<(), String> {
    for (k, v) in fixed {
        let key = canonical(k).unwrap_or_else(|| k.clone());
        if axes.iter().any(|a| a.param == key) {
            return Err(format!("[fixed] {k} = {v} and an [[axis]] both set `{key}`: expected one of them"));
        }
    }
    let friction_law = ["stribeck_a", "stribeck_v_m_per_s", "v_eps_m_per_s"];
    if !slides {
        if let Some(a) = axes.iter().find(|a| a.param == "mu" || friction_law.contains(&a.param.as_str())) {
            return Err(format!(
                "axis `{}`: the pantograph moves only vertically (its contact has no horizontal motion), so sliding \
                 friction does no work on it and every cell would be the same; expected an axis the model responds \
                 to, or a pantograph with a frame (e.g. frame-flutter)",
                a.param
            ));
        }
    }
    if mu == 0.0 && !axes.iter().any(|a| a.param == "mu") {
        if let Some(a) = axes.iter().find(|a| friction_law.contains(&a.param.as_str())) {
            return Err(format!(
                "axis `{}` shapes the friction law, but the model has mu = 0 and mu is not swept: every cell would be \
                 the same; expected mu != 0 in [fixed] or a mu axis",
                a.param
            ));
        }
    }
    Ok(())
}

/// The grid's size, checked without overflow against [`MAX_CELLS`].
fn check_cells(axes: &[Axis]) -> Result<usize, String> {
    let cells = axes.iter().try_fold(1usize, |acc, a| acc.checked_mul(a.values.len()));
    match cells {
        Some(c) if c <= MAX_CELLS => Ok(c),
        _ => {
            let dims: Vec<String> = axes.iter().map(|a| a.values.len().to_string()).collect();
            Err(format!(
                "the grid has {} cells: at most {MAX_CELLS} fit in one atlas (split the sweep)",
                dims.join(" x ")
            ))
        }
    }
}

/// What axes can sweep: a pantograph model or a rail model.
pub trait AxisTarget {
    fn spec_of(&self, key: &str) -> Option<&'static ParamSpec>;
    fn unknown(&self, key: &str) -> String;
    /// Whether `key = v` gives a valid model.
    fn try_value(&self, key: &str, v: f64) -> Result<(), ParamError>;
}

impl AxisTarget for Model {
    fn spec_of(&self, key: &str) -> Option<&'static ParamSpec> {
        self.params.index(key).map(|i| self.params.spec(i))
    }
    fn unknown(&self, key: &str) -> String {
        self.params.unknown_key_message(key)
    }
    fn try_value(&self, key: &str, v: f64) -> Result<(), ParamError> {
        self.with(key, v).map(|_| ())
    }
}

impl AxisTarget for RailModel {
    fn spec_of(&self, key: &str) -> Option<&'static ParamSpec> {
        self.param_spec(key)
    }
    fn unknown(&self, key: &str) -> String {
        self.unknown_key_message(key)
    }
    fn try_value(&self, key: &str, v: f64) -> Result<(), ParamError> {
        self.with(key, v).map(|_| ())
    }
}

fn build_axes(
    raw: &[RawAxis],
    target: &dyn AxisTarget,
    at: &dyn Fn(usize, String) -> SpecError,
) -> Result<Vec<Axis>, SpecError> {
    let mut axes: Vec<Axis> = Vec::new();
    for a in raw {
        let name = a.param.get_ref();
        let Some(spec) = target.spec_of(name) else {
            return Err(at(a.param.span().start, format!("unknown axis `{name}`: {}", target.unknown(name))));
        };
        if axes.iter().any(|x| x.param == spec.key) {
            return Err(at(a.param.span().start, format!("axis `{}` appears twice", spec.key)));
        }
        let count = *a.count.get_ref();
        if !(1..=1_000_000).contains(&count) {
            return Err(at(
                a.count.span().start,
                format!("axis `{}`: count = {count}: expected 1 to 1000000", spec.key),
            ));
        }
        let (from, to) = (*a.from.get_ref(), *a.to.get_ref());
        if count > 1 && from == to {
            return Err(at(
                a.from.span().start,
                format!("axis `{}`: empty range from = to = {from} with count = {count}", spec.key),
            ));
        }
        let spacing = a.spacing.unwrap_or(Spacing::Linear);
        if spacing == Spacing::Log && from * to <= 0.0 {
            return Err(at(
                a.from.span().start,
                format!(
                    "axis `{}`: a log axis from {from} to {to} passes through zero: expected both ends of one sign",
                    spec.key
                ),
            ));
        }
        let n = count as usize;
        let values: Vec<f64> = (0..n)
            .map(|k| {
                let u = if n == 1 { 0.0 } else { k as f64 / (n - 1) as f64 };
                match spacing {
                    Spacing::Linear => from + (to - from) * u,
                    Spacing::Log => from.signum() * (from.abs().ln() + (to.abs().ln() - from.abs().ln()) * u).exp(),
                }
            })
            .collect();
        if let crate::model::params::Constraint::Count(..) = spec.constraint {
            if let Some(v) = values.iter().find(|v| v.fract() != 0.0) {
                return Err(at(
                    a.count.span().start,
                    format!(
                        "axis `{}` counts whole numbers, but from {from} to {to} in {count} steps gives {v}",
                        spec.key
                    ),
                ));
            }
        }
        for v in [values[0], values[n - 1]] {
            target.try_value(spec.key, v).map_err(|e| at(a.from.span().start, format!("axis `{}`: {e}", spec.key)))?;
        }
        axes.push(Axis { param: spec.key.to_string(), unit: spec.unit.to_string(), spacing, values });
    }
    Ok(axes)
}
