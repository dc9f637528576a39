//! Presets: TOML files that hold a model's numbers, validated key by key.
//!
//! ```toml
//! [model]
//! name = "frame-flutter"
//! kind = "articulated-frame"     # which equations (see `ModelKind`)
//! description = "..."            # optional
//!
//! [parameters]                   # every parameter of the kind, each key with its unit
//! ks_n_per_m = 5.0e5
//!
//! [effects]                      # every effect switch of the kind
//! shaft_compliant = true
//! ```
//!
//! Errors name the file, the line, the key and the value, and say what was expected. The same
//! checks run on `--set key=value` overrides, so a sweep can never build a model a file could not.

use std::path::Path;

use thiserror::Error;
use toml::de::{DeTable, DeValue};
use toml::Spanned;

use super::params::unit_text;
use super::{Model, ModelError, ModelKind, Params};

/// The presets shipped with pantoscope, usable by name from any directory.
pub const BUNDLED: &[(&str, &str)] = &[
    ("frame-flutter", include_str!("../../presets/frame-flutter.toml")),
    ("double-mass", include_str!("../../presets/double-mass.toml")),
    ("single-mass-thesis", include_str!("../../presets/single-mass-thesis.toml")),
    ("two-mass-thesis", include_str!("../../presets/two-mass-thesis.toml")),
];

#[derive(Debug, Error, Clone, PartialEq)]
pub enum PresetError {
    #[error("{origin}: cannot read the preset: {message}")]
    Io { origin: String, message: String },
    #[error("{origin}:{line}:{column}: TOML syntax error: {message}")]
    Syntax { origin: String, line: usize, column: usize, message: String },
    #[error("{origin}:{line}: unknown key `{key}` in {table}: expected one of {expected}")]
    UnknownKey { origin: String, line: usize, table: String, key: String, expected: String },
    #[error("{origin}: missing key `{key}` in {table}: expected {expected}")]
    MissingKey { origin: String, table: String, key: String, expected: String },
    #[error("{origin}:{line}: {table} {key} = {value} has the wrong type: expected {expected}")]
    WrongType { origin: String, line: usize, table: String, key: String, value: String, expected: String },
    #[error("{origin}:{line}: {table} {key} = {value} is not valid: expected {expected}")]
    Invalid { origin: String, line: usize, table: String, key: String, value: String, expected: String },
    #[error("{origin}: {source}")]
    Model { origin: String, source: ModelError },
    #[error("{origin}: {message}")]
    Rail { origin: String, message: String },
    #[error("--set {arg}: {message}")]
    Override { arg: String, message: String },
    /// An override inside a design string (`preset:key=value,...`): named as the user typed it.
    #[error("design `{design}`: {arg}: {message}")]
    Design { design: String, arg: String, message: String },
}

/// Load a preset by path, or by bundled name (`frame-flutter`) when no such file exists.
pub fn load(spec: &str) -> Result<Model, PresetError> {
    let path = Path::new(spec);
    if path.exists() {
        let text = crate::io::read_input(path, crate::io::TOML_INPUT_LIMIT)
            .map_err(|e| PresetError::Io { origin: spec.to_string(), message: e.to_string() })?;
        return parse(&text, spec);
    }
    if let Some((name, text)) = BUNDLED.iter().find(|(name, _)| *name == spec) {
        return parse(text, &format!("presets/{name}.toml"));
    }
    let names: Vec<&str> = BUNDLED.iter().map(|(n, _)| *n).collect();
    Err(PresetError::Io {
        origin: spec.to_string(),
        message: format!("no such file, and not a bundled preset (bundled: {})", names.join(", ")),
    })
}

pub(crate) struct Doc<'a> {
    pub(crate) text: &'a str,
    pub(crate) origin: &'a str,
}

impl Doc<'_> {
    pub(crate) fn line_col(&self, offset: usize) -> (usize, usize) {
        let before = &self.text[..offset.min(self.text.len())];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |s| s.chars().count()) + 1;
        (line, column)
    }

    pub(crate) fn line(&self, offset: usize) -> usize {
        self.line_col(offset).0
    }

    pub(crate) fn snippet(&self, span: std::ops::Range<usize>) -> String {
        self.text.get(span).unwrap_or("?").trim().to_string()
    }

    /// Entries of a table ordered as they appear in the file, so the first error reported is
    /// the first one a reader meets.
    pub(crate) fn entries<'t, 'i>(
        &self,
        table: &'t DeTable<'i>,
    ) -> Vec<(&'t Spanned<std::borrow::Cow<'i, str>>, &'t Spanned<DeValue<'i>>)> {
        let mut v: Vec<_> = table.iter().collect();
        v.sort_by_key(|(k, _)| k.span().start);
        v
    }

    pub(crate) fn unknown(
        &self,
        key: &Spanned<std::borrow::Cow<'_, str>>,
        table: &str,
        expected: &[&str],
    ) -> PresetError {
        PresetError::UnknownKey {
            origin: self.origin.to_string(),
            line: self.line(key.span().start),
            table: table.to_string(),
            key: key.get_ref().to_string(),
            expected: expected.join(", "),
        }
    }

    pub(crate) fn wrong_type(
        &self,
        table: &str,
        key: &str,
        value: &Spanned<DeValue<'_>>,
        expected: &str,
    ) -> PresetError {
        PresetError::WrongType {
            origin: self.origin.to_string(),
            line: self.line(value.span().start),
            table: table.to_string(),
            key: key.to_string(),
            value: self.snippet(value.span()),
            expected: expected.to_string(),
        }
    }

    pub(crate) fn missing(&self, table: &str, key: &str, expected: &str) -> PresetError {
        PresetError::MissingKey {
            origin: self.origin.to_string(),
            table: table.to_string(),
            key: key.to_string(),
            expected: expected.to_string(),
        }
    }

    /// Refuse any key of `table` not in `keys`.
    pub(crate) fn only_keys(&self, table: &DeTable<'_>, table_name: &str, keys: &[&str]) -> Result<(), PresetError> {
        for (k, _) in self.entries(table) {
            if !keys.contains(&k.get_ref().as_ref()) {
                return Err(self.unknown(k, table_name, keys));
            }
        }
        Ok(())
    }

    /// A string value of `table` with its offset; `None` when optional and absent.
    pub(crate) fn string(
        &self,
        table: &DeTable<'_>,
        table_name: &str,
        key: &str,
        required: bool,
    ) -> Result<Option<(String, usize)>, PresetError> {
        match table.get(key) {
            None if required => Err(self.missing(table_name, key, "a string")),
            None => Ok(None),
            Some(v) => v
                .get_ref()
                .as_str()
                .map(|s| Some((s.to_string(), v.span().start)))
                .ok_or_else(|| self.wrong_type(table_name, key, v, "a string")),
        }
    }

    /// Read numeric parameters from `table` into `params`, each checked against its spec;
    /// with `require_all`, every parameter of `params` must appear.
    pub(crate) fn read_params(
        &self,
        table: &DeTable<'_>,
        table_name: &str,
        params: &mut Params,
        require_all: bool,
    ) -> Result<(), PresetError> {
        let param_keys: Vec<&str> = params.specs().map(|s| s.key).collect();
        let mut seen = vec![false; param_keys.len()];
        for (k, v) in self.entries(table) {
            let Some(i) = param_keys.iter().position(|p| *p == k.get_ref().as_ref()) else {
                return Err(self.unknown(k, table_name, &param_keys));
            };
            let spec = params.spec(i);
            let value = number(v.get_ref()).ok_or_else(|| {
                self.wrong_type(table_name, spec.key, v, &format!("a number ({})", unit_text(spec.unit)))
            })?;
            if let Some(expected) = spec.constraint.refusal(value) {
                return Err(PresetError::Invalid {
                    origin: self.origin.to_string(),
                    line: self.line(v.span().start),
                    table: table_name.into(),
                    key: spec.key.into(),
                    value: self.snippet(v.span()),
                    expected: format!("{expected} ({}; {})", unit_text(spec.unit), spec.doc),
                });
            }
            params.set_index(i, value);
            seen[i] = true;
        }
        if let Some(i) = seen.iter().position(|s| !s).filter(|_| require_all) {
            let spec = params.spec(i);
            return Err(self.missing(
                table_name,
                spec.key,
                &format!("{} ({}; {})", spec.constraint, unit_text(spec.unit), spec.doc),
            ));
        }
        Ok(())
    }

    pub(crate) fn sub_table<'t, 'i>(
        &self,
        root: &'t DeTable<'i>,
        name: &str,
        expected: &str,
    ) -> Result<&'t DeTable<'i>, PresetError> {
        let v = root.get(name).ok_or_else(|| self.missing("the file", &format!("[{name}]"), expected))?;
        v.get_ref().as_table().ok_or_else(|| self.wrong_type("the file", name, v, "a table"))
    }
}

/// Numeric value of a TOML integer or float; `None` for any other type.
pub(crate) fn number(v: &DeValue<'_>) -> Option<f64> {
    match v {
        DeValue::Float(f) => f.as_str().replace('_', "").parse().ok(),
        DeValue::Integer(i) => {
            let digits = i.as_str().replace('_', "");
            let (sign, body) = match digits.strip_prefix('-') {
                Some(rest) => (-1.0, rest.to_string()),
                None => (1.0, digits.trim_start_matches('+').to_string()),
            };
            let body = body.trim_start_matches("0x").trim_start_matches("0o").trim_start_matches("0b");
            i64::from_str_radix(body, i.radix()).ok().map(|x| sign * x as f64)
        }
        _ => None,
    }
}

/// Parse and validate a preset's text; `origin` names it in errors.
pub fn parse(text: &str, origin: &str) -> Result<Model, PresetError> {
    let doc = Doc { text, origin };
    let root = DeTable::parse(text).map_err(|e| {
        let (line, column) = e.span().map_or((1, 1), |s| doc.line_col(s.start));
        PresetError::Syntax { origin: origin.to_string(), line, column, message: e.message().trim().to_string() }
    })?;
    let root = root.get_ref();
    const TOP: [&str; 3] = ["model", "parameters", "effects"];
    for (k, _) in doc.entries(root) {
        if !TOP.contains(&k.get_ref().as_ref()) {
            return Err(doc.unknown(k, "the file", &["[model]", "[parameters]", "[effects]"]));
        }
    }

    // [model]
    let model_t = doc.sub_table(root, "model", "a [model] table with name and kind")?;
    doc.only_keys(model_t, "[model]", &["name", "kind", "description"])?;
    let string = |key: &str, required: bool| doc.string(model_t, "[model]", key, required);
    let (name, _) = string("name", true)?.expect("required");
    let (kind_key, kind_at) = string("kind", true)?.expect("required");
    let description = string("description", false)?.map(|(s, _)| s).unwrap_or_default();
    let kinds: Vec<&str> = ModelKind::ALL.iter().map(|k| k.key()).collect();
    let kind = ModelKind::from_key(&kind_key).ok_or_else(|| PresetError::Invalid {
        origin: origin.to_string(),
        line: doc.line(kind_at),
        table: "[model]".into(),
        key: "kind".into(),
        value: format!("\"{kind_key}\""),
        expected: format!("one of {}", kinds.join(", ")),
    })?;

    let mut params = kind.blank_params();

    // [parameters]
    let param_t = doc.sub_table(root, "parameters", "a [parameters] table")?;
    doc.read_params(param_t, "[parameters]", &mut params, true)?;

    // [effects]
    let effect_t = doc.sub_table(root, "effects", "an [effects] table")?;
    let effect_keys: Vec<&str> = params.effect_specs().iter().map(|e| e.key).collect();
    let mut seen = vec![false; effect_keys.len()];
    for (k, v) in doc.entries(effect_t) {
        let Some(i) = effect_keys.iter().position(|p| *p == k.get_ref().as_ref()) else {
            return Err(doc.unknown(k, "[effects]", &effect_keys));
        };
        let b = v.get_ref().as_bool().ok_or_else(|| doc.wrong_type("[effects]", effect_keys[i], v, "true or false"))?;
        params.set_effect_index(i, b);
        seen[i] = true;
    }
    if let Some(i) = seen.iter().position(|s| !s) {
        let e = params.effect_specs()[i];
        return Err(doc.missing("[effects]", e.key, &format!("true or false ({})", e.doc)));
    }

    let model = Model { name, description, kind, params, origin: origin.to_string() };
    model.system().map_err(|source| PresetError::Model { origin: origin.to_string(), source })?;
    Ok(model)
}

/// Apply `key=value` overrides (parameters take numbers, effects `true`/`false`), checked like the file.
pub fn apply_overrides(model: &mut Model, overrides: &[String]) -> Result<(), PresetError> {
    for arg in overrides {
        let err = |message: String| PresetError::Override { arg: arg.clone(), message };
        let (key, value) = arg.split_once('=').ok_or_else(|| err("expected key=value".into()))?;
        let (key, value) = (key.trim(), value.trim());
        if model.params.effect_index(key).is_some() {
            let b = match value {
                "true" => true,
                "false" => false,
                _ => return Err(err(format!("effect `{key}` takes true or false, not `{value}`"))),
            };
            model.params.set_effect(key, b).map_err(|e| err(e.to_string()))?;
        } else {
            let Some(i) = model.params.index(key) else {
                return Err(err(model.params.unknown_key_message(key)));
            };
            let spec = model.params.spec(i);
            let v: f64 = value.parse().map_err(|_| {
                err(format!("`{value}` is not a number: expected {} ({})", spec.constraint, unit_text(spec.unit)))
            })?;
            model.params.set(key, v).map_err(|e| err(e.to_string()))?;
        }
    }
    model.system().map_err(|source| PresetError::Model { origin: format!("{} with --set", model.origin), source })?;
    Ok(())
}

/// Split a design `preset` or `preset:key=value,key=value` into the preset and its overrides.
pub fn split_design(design: &str) -> (&str, Vec<String>) {
    match design.split_once(':') {
        Some((n, s)) => (n, s.split(',').map(|x| x.trim().to_string()).filter(|x| !x.is_empty()).collect()),
        None => (design, Vec::new()),
    }
}

/// A design: a preset (file or bundled name) with overrides, written `preset` or
/// `preset:key=value,key=value` (as `compare` takes them).
pub fn load_design(design: &str) -> Result<Model, PresetError> {
    let (name, sets) = split_design(design);
    let mut m = load(name)?;
    apply_overrides(&mut m, &sets).map_err(|e| match e {
        PresetError::Override { arg, message } => PresetError::Design { design: design.to_string(), arg, message },
        e => e,
    })?;
    Ok(m)
}

/// Write a model back as preset text (for derived models: fitted, extended).
pub fn to_toml(model: &Model) -> String {
    let mut s = String::new();
    s.push_str("[model]\n");
    s.push_str(&format!("name = {:?}\n", model.name));
    s.push_str(&format!("kind = {:?}\n", model.kind.key()));
    if !model.description.is_empty() {
        s.push_str(&format!("description = {:?}\n", model.description));
    }
    s.push_str("\n[parameters]\n");
    for (spec, v) in model.params.specs().zip(model.params.values()) {
        s.push_str(&format!("{} = {:?}  # {}, {}\n", spec.key, v, spec.unit, spec.doc));
    }
    s.push_str("\n[effects]\n");
    for (e, v) in model.params.effect_specs().iter().zip(model.params.switches()) {
        s.push_str(&format!("{} = {}  # {}\n", e.key, v, e.doc));
    }
    s
}
