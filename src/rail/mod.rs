//! Rigid overhead conductor rail with a moving pantograph (seed 001): the rail as an
//! Euler-Bernoulli beam on discrete spring-damper supports (or a continuous Winkler
//! foundation), the pantograph as any of the reduced models of [`crate::model`], coupled by a
//! unilateral penalty contact at the moving point `x = V t`; contact-force statistics the way
//! the field reports them.
//!
//! Rooms: [`beam`] (the modal basis and its support coupling), [`kernel`] (the one definition
//! of the coupled equations and their RK4 step, generic over f32/f64; `shaders/rail.wgsl` is
//! the same algorithm), [`stats`] (20 Hz Butterworth, statistics), [`run`] (single runs with a
//! recorded history, ensembles on the CPU and GPU backends, rail atlases).
//!
//! A rail preset names a pantograph preset and holds the rail's numbers:
//!
//! ```toml
//! [rail]
//! name = "rail-thesis-1dof"
//! pantograph = "single-mass-thesis"  # bundled name or a path (relative to this file)
//! support = "discrete"               # "discrete" supports or a continuous "winkler" foundation
//!
//! [parameters]                       # every key of the support model, with units
//! span_m = 10.0
//!
//! [pantograph]                       # optional overrides of the pantograph's parameters
//! speed_m_per_s = 50.0
//! ```
//!
//! Scope: the modelled section is `n_spans` spans pinned at both ends (the anchors at the
//! ends of an overlap section); interior supports are elastic. Overlaps and transitions
//! themselves (curved-up ends, a second rail) are out of scope: statistics are taken over a
//! window that leaves out `run_in_spans` spans at the start and `run_out_spans` at the end.

pub mod beam;
pub mod kernel;
pub mod outputs;
pub mod run;
pub mod stats;

use std::path::Path;

use toml::de::DeTable;

use crate::model::params::{Constraint, ParamSpec};
use crate::model::preset::{self, Doc, PresetError};
use crate::model::{Model, ParamError, Params};

use Constraint::{Count, NonNegative, Positive, Range};

const fn p(key: &'static str, unit: &'static str, constraint: Constraint, doc: &'static str) -> ParamSpec {
    ParamSpec { key, unit, constraint, doc }
}

/// Largest modal basis (the GPU kernel keeps per-class sums in a fixed array).
pub const MAX_MODES: usize = 1024;
/// Most spans in one section.
pub const MAX_SPANS: usize = 64;

/// The beam, the section and the operating conditions: every rail preset has these.
pub const RAIL_PARAMS: &[ParamSpec] = &[
    p("span_m", "m", Range(0.5, 100.0), "support spacing (span)"),
    p("n_spans", "-", Count(2.0, MAX_SPANS as f64), "spans in the modelled section, pinned at both ends"),
    p("e_pa", "Pa", Positive, "Young's modulus E of the conductor profile"),
    p("i_m4", "m^4", Positive, "second moment of area I for vertical bending"),
    p("mass_kg_per_m", "kg/m", Positive, "mass per unit length (profile + contact wire)"),
    p("beam_damping_ratio", "-", Range(0.0, 0.5), "modal damping ratio of the bare beam"),
    p("n_modes", "-", Count(4.0, MAX_MODES as f64), "sine modes kept in the modal expansion"),
    p("aero_uplift_n_s2_per_m2", "N s^2/m^2", NonNegative, "aerodynamic uplift c_a: F_aero = c_a V^2"),
    p("run_in_spans", "-", Count(0.0, MAX_SPANS as f64), "spans left out of the statistics at the start"),
    p("run_out_spans", "-", Count(0.0, MAX_SPANS as f64), "spans left out of the statistics at the end"),
];

/// Discrete spring-damper supports at every interior span end (seed 001 Table 4.1).
pub const DISCRETE_SUPPORT_PARAMS: &[ParamSpec] = &[
    p("k_support_n_per_m", "N/m", NonNegative, "stiffness of each discrete support"),
    p("c_support_n_s_per_m", "N s/m", NonNegative, "damping of each discrete support"),
];

/// A continuous (Winkler) foundation: the thesis' elastic-foundation model of chapter 3.
pub const WINKLER_SUPPORT_PARAMS: &[ParamSpec] = &[
    p("k_winkler_n_per_m2", "N/m^2", NonNegative, "foundation stiffness per unit length"),
    p("c_winkler_n_s_per_m2", "N s/m^2", NonNegative, "foundation damping per unit length"),
];

const DISCRETE_TABLES: &[&[ParamSpec]] = &[RAIL_PARAMS, DISCRETE_SUPPORT_PARAMS];
const WINKLER_TABLES: &[&[ParamSpec]] = &[RAIL_PARAMS, WINKLER_SUPPORT_PARAMS];

/// How the rail is held up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SupportKind {
    Discrete,
    Winkler,
}

impl SupportKind {
    pub fn key(self) -> &'static str {
        match self {
            SupportKind::Discrete => "discrete",
            SupportKind::Winkler => "winkler",
        }
    }

    fn blank_params(self) -> Params {
        match self {
            SupportKind::Discrete => Params::new(DISCRETE_TABLES, &[]),
            SupportKind::Winkler => Params::new(WINKLER_TABLES, &[]),
        }
    }
}

/// A rail with its pantograph: what `pantoscope rail` runs and rail atlases sweep.
#[derive(Debug, Clone)]
pub struct RailModel {
    pub name: String,
    pub description: String,
    pub origin: String,
    pub support: SupportKind,
    pub rail: Params,
    pub pantograph: Model,
}

/// The rail's numbers in SI, read once from the parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RailGeometry {
    pub span_m: f64,
    pub n_spans: usize,
    pub ei_n_m2: f64,
    pub mass_kg_per_m: f64,
    pub damping_ratio: f64,
    pub n_modes: usize,
    pub k_support: f64,
    pub c_support: f64,
    pub k_winkler: f64,
    pub c_winkler: f64,
}

impl RailGeometry {
    pub fn length_m(&self) -> f64 {
        self.span_m * self.n_spans as f64
    }
}

impl RailModel {
    pub fn geometry(&self) -> RailGeometry {
        let r = &self.rail;
        let (ks, cs, kw, cw) = match self.support {
            SupportKind::Discrete => (r.get("k_support_n_per_m"), r.get("c_support_n_s_per_m"), 0.0, 0.0),
            SupportKind::Winkler => (0.0, 0.0, r.get("k_winkler_n_per_m2"), r.get("c_winkler_n_s_per_m2")),
        };
        RailGeometry {
            span_m: r.get("span_m"),
            n_spans: r.get("n_spans") as usize,
            ei_n_m2: r.get("e_pa") * r.get("i_m4"),
            mass_kg_per_m: r.get("mass_kg_per_m"),
            damping_ratio: r.get("beam_damping_ratio"),
            n_modes: r.get("n_modes") as usize,
            k_support: ks,
            c_support: cs,
            k_winkler: kw,
            c_winkler: cw,
        }
    }

    pub fn speed(&self) -> f64 {
        self.pantograph.params.get("speed_m_per_s")
    }

    /// Static contact force on the undeflected rail: the uplift plus the aerodynamic uplift.
    pub fn static_force_n(&self) -> f64 {
        self.pantograph.params.get("f0_n") + self.rail.get("aero_uplift_n_s2_per_m2") * self.speed().powi(2)
    }

    /// Statistics window along the rail, metres from the first anchor.
    pub fn window_m(&self) -> (f64, f64) {
        let g = self.geometry();
        let from = self.rail.get("run_in_spans") * g.span_m;
        let to = g.length_m() - self.rail.get("run_out_spans") * g.span_m;
        (from, to)
    }

    /// Keys of every sweepable parameter: the rail's, then the pantograph's.
    pub fn param_spec(&self, key: &str) -> Option<&'static ParamSpec> {
        self.rail
            .index(key)
            .map(|i| self.rail.spec(i))
            .or_else(|| self.pantograph.params.index(key).map(|i| self.pantograph.params.spec(i)))
    }

    /// A copy with one parameter (rail or pantograph) changed and checked.
    pub fn with(&self, key: &str, value: f64) -> Result<RailModel, ParamError> {
        let mut m = self.clone();
        m.set(key, value)?;
        Ok(m)
    }

    pub fn set(&mut self, key: &str, value: f64) -> Result<(), ParamError> {
        self.set_unchecked(key, value)?;
        self.check()
            .map_err(|e| ParamError::Inconsistent { message: format!("{key} = {}: {}", crate::io::num(value), e.0) })
    }

    /// Set one value against its own constraint only; the cross-parameter [`Self::check`] is
    /// left to the caller (overrides are checked once, after all of them, so their order
    /// does not matter).
    pub(crate) fn set_unchecked(&mut self, key: &str, value: f64) -> Result<(), ParamError> {
        if self.rail.index(key).is_some() {
            self.rail.set(key, value)
        } else if self.pantograph.params.index(key).is_some() {
            self.pantograph.params.set(key, value)
        } else {
            Err(self.unknown(key))
        }
    }

    fn unknown(&self, key: &str) -> ParamError {
        let keys: Vec<&str> = self.rail.specs().chain(self.pantograph.params.specs()).map(|s| s.key).collect();
        ParamError::Unknown { key: key.to_string(), expected: keys.join(", ") }
    }

    pub fn unknown_key_message(&self, key: &str) -> String {
        self.unknown(key).to_string()
    }

    /// Checks across parameters that no single constraint can express.
    pub fn check(&self) -> Result<(), RailError> {
        let g = self.geometry();
        let (run_in, run_out) = (self.rail.get("run_in_spans"), self.rail.get("run_out_spans"));
        if run_in + run_out >= g.n_spans as f64 {
            return Err(RailError(format!(
                "run_in_spans = {run_in} and run_out_spans = {run_out} leave no span of the {} to evaluate: \
                 expected run_in_spans + run_out_spans < n_spans",
                g.n_spans
            )));
        }
        if self.speed() <= 0.0 {
            return Err(RailError(format!(
                "pantograph speed_m_per_s = {}: a moving contact needs a speed > 0",
                self.speed()
            )));
        }
        self.pantograph.system().map_err(|e| RailError(e.to_string()))?;
        Ok(())
    }

    /// Apply `key=value` overrides (rail or pantograph parameters), checked like the file.
    pub fn apply_overrides(&mut self, overrides: &[String]) -> Result<(), PresetError> {
        for arg in overrides {
            let err = |message: String| PresetError::Override { arg: arg.clone(), message };
            let (key, value) = arg.split_once('=').ok_or_else(|| err("expected key=value".into()))?;
            let (key, value) = (key.trim(), value.trim());
            let Some(spec) = self.param_spec(key) else {
                return Err(err(self.unknown_key_message(key)));
            };
            let v: f64 = value
                .parse()
                .map_err(|_| err(format!("`{value}` is not a number: expected {} ({})", spec.constraint, spec.unit)))?;
            self.set_unchecked(key, v).map_err(|e| err(e.to_string()))?;
        }
        self.check()
            .map_err(|e| PresetError::Rail { origin: format!("{} with the overrides", self.origin), message: e.0 })
    }

    /// All parameter values (rail, then pantograph) for metadata.
    pub fn params_json(&self) -> serde_json::Value {
        let rail: serde_json::Map<String, serde_json::Value> =
            self.rail.iter().map(|(k, v)| (k.to_string(), serde_json::json!(v))).collect();
        let panto: serde_json::Map<String, serde_json::Value> =
            self.pantograph.params.iter().map(|(k, v)| (k.to_string(), serde_json::json!(v))).collect();
        serde_json::json!({
            "support": self.support.key(),
            "rail": rail,
            "pantograph": { "preset": self.pantograph.name, "origin": self.pantograph.origin, "parameters": panto },
        })
    }
}

/// A rail parameter set that cannot be run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct RailError(pub String);

/// Rail presets shipped with pantoscope.
pub const BUNDLED: &[(&str, &str)] = &[
    ("rail-thesis-1dof", include_str!("../../presets/rail-thesis-1dof.toml")),
    ("rail-thesis-2dof", include_str!("../../presets/rail-thesis-2dof.toml")),
    ("rail-winkler-1dof", include_str!("../../presets/rail-winkler-1dof.toml")),
    ("rail-frame-flutter", include_str!("../../presets/rail-frame-flutter.toml")),
];

/// Whether a preset name or file is a rail preset (its first table is `[rail]`).
pub fn is_rail_preset(spec: &str) -> bool {
    if BUNDLED.iter().any(|(n, _)| *n == spec) {
        return true;
    }
    crate::io::read_input(Path::new(spec), crate::io::TOML_INPUT_LIMIT)
        .ok()
        .and_then(|t| DeTable::parse(&t).ok().map(|r| r.get_ref().contains_key("rail")))
        .unwrap_or(false)
}

/// Load a rail preset by path, or by bundled name.
pub fn load(spec: &str) -> Result<RailModel, PresetError> {
    let path = Path::new(spec);
    if path.exists() {
        let text = crate::io::read_input(path, crate::io::TOML_INPUT_LIMIT)
            .map_err(|e| PresetError::Io { origin: spec.to_string(), message: e.to_string() })?;
        return parse(&text, spec, path.parent());
    }
    if let Some((name, text)) = BUNDLED.iter().find(|(name, _)| *name == spec) {
        return parse(text, &format!("presets/{name}.toml"), None);
    }
    let names: Vec<&str> = BUNDLED.iter().map(|(n, _)| *n).collect();
    Err(PresetError::Io {
        origin: spec.to_string(),
        message: format!("no such file, and not a bundled rail preset (bundled: {})", names.join(", ")),
    })
}

/// Parse and validate a rail preset; a relative pantograph path is taken from `dir`.
pub fn parse(text: &str, origin: &str, dir: Option<&Path>) -> Result<RailModel, PresetError> {
    let doc = Doc { text, origin };
    let root = DeTable::parse(text).map_err(|e| {
        let (line, column) = e.span().map_or((1, 1), |s| doc.line_col(s.start));
        PresetError::Syntax { origin: origin.to_string(), line, column, message: e.message().trim().to_string() }
    })?;
    let root = root.get_ref();
    for (k, _) in doc.entries(root) {
        if !["rail", "parameters", "pantograph"].contains(&k.get_ref().as_ref()) {
            return Err(doc.unknown(k, "the file", &["[rail]", "[parameters]", "[pantograph]"]));
        }
    }
    let rail_t = doc.sub_table(root, "rail", "a [rail] table with name, pantograph and support")?;
    doc.only_keys(rail_t, "[rail]", &["name", "description", "pantograph", "support"])?;
    let string = |key: &str, required: bool| doc.string(rail_t, "[rail]", key, required);
    let (name, _) = string("name", true)?.expect("required");
    let description = string("description", false)?.map(|(s, _)| s).unwrap_or_default();
    let (support_key, support_at) = string("support", true)?.expect("required");
    let support = match support_key.as_str() {
        "discrete" => SupportKind::Discrete,
        "winkler" => SupportKind::Winkler,
        _ => {
            return Err(PresetError::Invalid {
                origin: origin.to_string(),
                line: doc.line(support_at),
                table: "[rail]".into(),
                key: "support".into(),
                value: format!("\"{support_key}\""),
                expected: "\"discrete\" (spring-damper supports at every span end) or \"winkler\" (continuous \
                           foundation)"
                    .into(),
            })
        }
    };
    let (panto_spec, panto_at) = string("pantograph", true)?.expect("required");
    let panto_path = match dir {
        Some(d) if !preset::BUNDLED.iter().any(|(n, _)| *n == panto_spec) => {
            d.join(&panto_spec).to_string_lossy().into_owned()
        }
        _ => panto_spec.clone(),
    };
    let mut pantograph = preset::load(&panto_path).map_err(|e| PresetError::Invalid {
        origin: origin.to_string(),
        line: doc.line(panto_at),
        table: "[rail]".into(),
        key: "pantograph".into(),
        value: format!("\"{panto_spec}\""),
        expected: format!("a pantograph preset that loads ({e})"),
    })?;

    let mut rail = support.blank_params();
    let param_t = doc.sub_table(root, "parameters", "a [parameters] table")?;
    doc.read_params(param_t, "[parameters]", &mut rail, true)?;
    if let Some(v) = root.get("pantograph") {
        let t = v.get_ref().as_table().ok_or_else(|| doc.wrong_type("the file", "pantograph", v, "a table"))?;
        doc.read_params(t, "[pantograph]", &mut pantograph.params, false)?;
    }
    let model = RailModel { name, description, origin: origin.to_string(), support, rail, pantograph };
    model.check().map_err(|e| PresetError::Rail { origin: origin.to_string(), message: e.0 })?;
    Ok(model)
}
