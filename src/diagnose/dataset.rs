//! Measured datasets (`docs/data-format.md`): `dataset.toml` plus FRF, stability-campaign and
//! time-history CSVs, each checked with errors that name the file, line, column and value.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use crate::model::{preset, Model};

/// A bad dataset: where and what.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}{}: {message}", column.map(|c| format!(":{c}")).unwrap_or_default())]
pub struct DataError {
    pub file: String,
    pub line: usize,
    /// 1-based column of a CSV field.
    pub column: Option<usize>,
    pub message: String,
}

/// What an FRF measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Quantity {
    Accelerance,
    Mobility,
    Receptance,
}

impl Quantity {
    /// Axis label of its magnitude, with the unit.
    pub fn axis_label(self) -> &'static str {
        match self {
            Quantity::Accelerance => "|accelerance| [(m/s²)/N]",
            Quantity::Mobility => "|mobility| [(m/s)/N]",
            Quantity::Receptance => "|receptance| [m/N]",
        }
    }
}

/// Whether the strip was free or pressed against the wire at rest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Condition {
    Free,
    Contact,
}

/// Running direction of a time history.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
pub enum Direction {
    KB,
    KF,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Noise {
    pub frf_db: Option<f64>,
    /// FRF phase, standard deviation in degrees (recorded; the fit uses magnitudes only).
    pub frf_phase_deg: Option<f64>,
    pub mu: Option<f64>,
    /// Time histories: contact-force sensor noise, N.
    pub force_n: Option<f64>,
    /// Time histories: joint-force transducer noise, N (the force noise if unstated).
    pub joint_force_n: Option<f64>,
    /// Time histories: accelerometer noise, m/s^2.
    pub accel_m_per_s2: Option<f64>,
    /// Scatter of the observed flutter frequency of unstable campaign points, Hz.
    pub frequency_hz: Option<f64>,
}

/// Where an FRF's force is applied or its response measured: vertically on the strips, at the
/// contact point (`strip`) or at an X offset from the pan-head joint line (`strip@X`, X in mm,
/// positive in the knuckle-forward direction). Off the contact point the response sees the
/// pan-head's pitch; a vertical lumped model has none, so every point reads as the contact.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum Location {
    Contact,
    Strip { x_mm: f64 },
}

impl Location {
    pub fn parse(s: &str) -> Option<Location> {
        let s = s.trim();
        if s == "strip" {
            return Some(Location::Contact);
        }
        let x: f64 = s.strip_prefix("strip@")?.trim().trim_end_matches("mm").trim().parse().ok()?;
        (x.is_finite() && x.abs() <= 2000.0).then_some(Location::Strip { x_mm: x })
    }

    /// The location's vertical displacement row in `sys`.
    pub fn row(&self, sys: &crate::model::System) -> nalgebra::DVector<f64> {
        match self {
            Location::Contact => sys.g.clone(),
            Location::Strip { x_mm } => sys.strip_point(x_mm * 1e-3),
        }
    }
}

/// One excitation test: complex response per frequency.
#[derive(Debug, Clone)]
pub struct Frf {
    pub file: String,
    pub input: Location,
    pub output: Location,
    pub quantity: Quantity,
    pub condition: Condition,
    pub frequency_hz: Vec<f64>,
    pub response: Vec<num_complex::Complex64>,
}

/// One observed run of a stability campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignPoint {
    pub line: usize,
    pub mu: f64,
    pub unstable: bool,
    pub frequency_hz: Option<f64>,
    /// Model parameters varied in the campaign (key, value), as in the preset.
    pub conditions: Vec<(String, f64)>,
}

#[derive(Debug, Clone)]
pub struct Campaign {
    pub file: String,
    pub points: Vec<CampaignPoint>,
}

/// How a run was disturbed (`[history.excitation]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum Excitation {
    /// Nothing stated: the model runs the standard protocol (its least-stable mode kicked to
    /// 1 mm/s at t = 0, [`crate::sim`]).
    Standard,
    /// A wire dip (a local sag of the contact wire) passing the strip: `depth_mm` deep,
    /// starting `at_s` after the record's first sample, lasting `duration_s`
    /// ([`crate::model::laws::wire_dip`]); the run starts at rest in its steady sliding state.
    Dip { at_s: f64, depth_mm: f64, duration_s: f64 },
    /// Released at the record's start from the steady sliding state with the strip moving
    /// vertically at `velocity_mm_per_s` (a tap), no excitation after it.
    Release { velocity_mm_per_s: f64 },
}

impl Excitation {
    /// When the excitation is over (s after the record's start): where a transient starts.
    pub fn end_s(&self) -> f64 {
        match self {
            Excitation::Dip { at_s, duration_s, .. } => at_s + duration_s,
            Excitation::Standard | Excitation::Release { .. } => 0.0,
        }
    }
}

/// One run's signals, uniformly sampled.
#[derive(Debug, Clone)]
pub struct History {
    pub file: String,
    pub speed_m_per_s: Option<f64>,
    pub direction: Option<Direction>,
    /// The run's friction coefficient measured apart from its joint forces (signed), and its
    /// 1-sigma uncertainty, if the dataset states them.
    pub mu: Option<f64>,
    pub mu_sigma: Option<f64>,
    pub excitation: Excitation,
    pub t_s: Vec<f64>,
    pub contact_force_n: Option<Vec<f64>>,
    pub contact_loss: Option<Vec<f64>>,
    pub accel_z_m_per_s2: Option<Vec<f64>>,
    /// Horizontal (along the travel) acceleration of the strip.
    pub accel_x_m_per_s2: Option<Vec<f64>>,
    /// (f_x, f_z) of the joint force transducers.
    pub joint_forces_n: Option<(Vec<f64>, Vec<f64>)>,
    /// Where the accelerometers sit (`accelerometer` in dataset.toml; the strip by default).
    pub accelerometer: crate::model::Point,
}

impl History {
    pub fn dt(&self) -> f64 {
        if self.t_s.len() < 2 {
            return f64::NAN;
        }
        (self.t_s[self.t_s.len() - 1] - self.t_s[0]) / (self.t_s.len() - 1) as f64
    }

    /// The median of f_x / f_z over the samples that carry a normal force (|f_z| above 5 % of
    /// its median): the sign and rough size of the friction the joint forces show. None
    /// without joint forces or normal force.
    pub fn joint_force_ratio(&self) -> Option<f64> {
        let (fx, fz) = self.joint_forces_n.as_ref()?;
        let mut mag: Vec<f64> = fz.iter().map(|v| v.abs()).filter(|v| v.is_finite()).collect();
        mag.sort_by(f64::total_cmp);
        let floor = 0.05 * *mag.get(mag.len() / 2)?;
        let mut r: Vec<f64> =
            fx.iter().zip(fz).filter(|(x, z)| z.abs() > floor && x.is_finite()).map(|(x, z)| x / z).collect();
        r.sort_by(f64::total_cmp);
        (floor > 0.0).then(|| r.get(r.len() / 2).copied()).flatten()
    }
}

/// A loaded, checked dataset.
#[derive(Debug, Clone)]
pub struct Dataset {
    pub name: String,
    pub description: String,
    pub dir: PathBuf,
    pub preset: Model,
    pub noise: Noise,
    pub frfs: Vec<Frf>,
    pub campaigns: Vec<Campaign>,
    pub histories: Vec<History>,
}

impl Dataset {
    /// A file of the dataset named by its path inside the dataset's folder, so a report does not
    /// depend on where the dataset lies.
    pub fn relative(&self, file: &str) -> String {
        Path::new(file).strip_prefix(&self.dir).map_or(file.to_string(), |p| p.to_string_lossy().into_owned())
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDataset {
    dataset: RawHead,
    #[serde(default)]
    noise: Noise,
    #[serde(default)]
    frf: Vec<RawFrf>,
    #[serde(default)]
    campaign: Vec<RawFile>,
    #[serde(default)]
    history: Vec<RawHistory>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHead {
    name: String,
    preset: Spanned<String>,
    #[serde(default)]
    description: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFrf {
    file: Spanned<String>,
    input: Spanned<String>,
    output: Spanned<String>,
    quantity: Quantity,
    condition: Condition,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    file: Spanned<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHistory {
    file: Spanned<String>,
    speed_m_per_s: Option<f64>,
    direction: Option<Direction>,
    mu: Option<f64>,
    mu_sigma: Option<f64>,
    excitation: Option<RawExcitation>,
    accelerometer: Option<crate::model::Point>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "lowercase")]
enum RawExcitation {
    Standard,
    Dip { at_s: f64, depth_mm: f64, duration_s: Option<f64> },
    Release { velocity_mm_per_s: f64 },
}

/// Duration of a wire dip whose `duration_s` is not stated, s.
pub const DEFAULT_DIP_S: f64 = 0.05;

/// The line of `key = ...` inside table `[table]` of a TOML text (0 when not found).
fn key_line(text: &str, table: &str, key: &str) -> usize {
    let mut inside = false;
    for (i, l) in text.lines().enumerate() {
        let t = l.trim();
        if t.starts_with('[') {
            inside = t.trim_start_matches('[').trim_end_matches(']').trim() == table;
        } else if inside && t.split('=').next().is_some_and(|k| k.trim() == key) {
            return i + 1;
        }
    }
    0
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// FRF frequencies beyond this multiple of the model's highest natural frequency are refused.
pub const MAX_FRF_ABOVE_TOP_MODE: f64 = 10.0;

/// Load `DIR/dataset.toml` and every file it lists.
pub fn load(dir: &Path) -> Result<Dataset, DataError> {
    load_with(dir, None)
}

/// Load a dataset; with `model` given (a `--preset` replacing the dataset's), a preset the
/// dataset names but that does not load is no error: `model` stands for it.
pub fn load_with(dir: &Path, model: Option<&Model>) -> Result<Dataset, DataError> {
    let toml_path = dir.join("dataset.toml");
    let origin = toml_path.display().to_string();
    let err = |line: usize, message: String| DataError { file: origin.clone(), line, column: None, message };
    let text = crate::io::read_input(&toml_path, crate::io::TOML_INPUT_LIMIT)
        .map_err(|e| err(0, format!("cannot read the dataset: {e}")))?;
    let raw: RawDataset = toml::from_str(&text).map_err(|e| {
        let line = e.span().map_or(0, |s| line_of(&text, s.start));
        err(line, e.message().trim().to_string())
    })?;
    let at = |s: &Spanned<String>| line_of(&text, s.span().start);
    for (name, v) in [
        ("frf_db", raw.noise.frf_db),
        ("frf_phase_deg", raw.noise.frf_phase_deg),
        ("mu", raw.noise.mu),
        ("force_n", raw.noise.force_n),
        ("joint_force_n", raw.noise.joint_force_n),
        ("accel_m_per_s2", raw.noise.accel_m_per_s2),
        ("frequency_hz", raw.noise.frequency_hz),
    ] {
        if let Some(v) = v.filter(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(err(
                key_line(&text, "noise", name),
                format!("[noise] {name} = {v}: expected a standard deviation >= 0"),
            ));
        }
    }
    let preset_spec = raw.dataset.preset.get_ref();
    let preset_path = if preset::BUNDLED.iter().any(|(n, _)| n == preset_spec) {
        preset_spec.clone()
    } else {
        dir.join(preset_spec).to_string_lossy().into_owned()
    };
    let model = match (preset::load(&preset_path), model) {
        (Ok(m), _) => m,
        (Err(_), Some(m)) => m.clone(),
        (Err(e), None) => {
            return Err(err(at(&raw.dataset.preset), format!("preset \"{preset_spec}\" does not load: {e}")))
        }
    };
    let root = std::fs::canonicalize(dir).map_err(|e| err(0, format!("cannot resolve the dataset folder: {e}")))?;
    // Data files live in the dataset's folder: a path out of it (absolute, `..`, or a link
    // that resolves outside) is refused before anything is read, so no foreign content is
    // ever parsed or quoted in an error.
    let file = |s: &Spanned<String>| -> Result<(String, String), DataError> {
        let path = dir.join(s.get_ref());
        let name = path.display().to_string();
        let outside = || {
            err(
                at(s),
                format!(
                    "file = \"{}\" leaves the dataset folder: expected a file inside {}",
                    s.get_ref(),
                    dir.display()
                ),
            )
        };
        if Path::new(s.get_ref()).is_absolute() {
            return Err(outside());
        }
        let real =
            std::fs::canonicalize(&path).map_err(|e| err(at(s), format!("cannot read \"{}\": {e}", s.get_ref())))?;
        if !real.starts_with(&root) {
            return Err(outside());
        }
        crate::io::read_input(&real, crate::io::DATA_INPUT_LIMIT)
            .map(|t| (name, t))
            .map_err(|e| err(at(s), format!("cannot read \"{}\": {e}", s.get_ref())))
    };
    // Far above the model's highest mode its response holds no dynamics to compare with.
    let top_hz = model
        .system()
        .ok()
        .and_then(|s| crate::linear::modes(&s).ok())
        .map(|m| m.modes.iter().map(|x| x.natural_frequency_hz()).fold(0.0, f64::max));
    let mut frfs = Vec::new();
    for f in &raw.frf {
        let (name, t) = file(&f.file)?;
        let (freq, resp) = parse_frf(&name, &t)?;
        let f_max = freq.last().copied().unwrap_or(0.0);
        if let Some(top) = top_hz.filter(|top| f_max > MAX_FRF_ABOVE_TOP_MODE * top) {
            return Err(err(
                at(&f.file),
                format!(
                    "\"{}\" reaches {} Hz, {MAX_FRF_ABOVE_TOP_MODE} times above the model's highest mode ({} Hz): \
                     expected frequencies up to {} Hz, or a model with the modes that range needs",
                    f.file.get_ref(),
                    crate::io::sig4(f_max),
                    crate::io::sig4(top),
                    crate::io::sig4(MAX_FRF_ABOVE_TOP_MODE * top)
                ),
            ));
        }
        let location = |s: &Spanned<String>, what: &str| {
            Location::parse(s.get_ref()).ok_or_else(|| {
                err(
                    at(s),
                    format!(
                        "{what} = \"{}\": expected \"strip\" (the contact point) or \"strip@X\" (X in mm from the pan-head joint line, |X| <= 2000)",
                        s.get_ref()
                    ),
                )
            })
        };
        frfs.push(Frf {
            file: name,
            input: location(&f.input, "input")?,
            output: location(&f.output, "output")?,
            quantity: f.quantity,
            condition: f.condition,
            frequency_hz: freq,
            response: resp,
        });
    }
    let mut campaigns = Vec::new();
    for c in &raw.campaign {
        let (name, t) = file(&c.file)?;
        let points = parse_campaign(&name, &t, &model)?;
        campaigns.push(Campaign { file: name, points });
    }
    let mut histories = Vec::new();
    for h in &raw.history {
        let (name, t) = file(&h.file)?;
        if let Some(v) = h.speed_m_per_s.filter(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(err(at(&h.file), format!("speed_m_per_s = {v}: expected a speed >= 0 m/s")));
        }
        let mut hist = parse_history(&name, &t)?;
        hist.speed_m_per_s = h.speed_m_per_s;
        hist.direction = h.direction;
        let run_len = hist.t_s.last().copied().unwrap_or(0.0) - hist.t_s.first().copied().unwrap_or(0.0);
        if let Some(mu) = h.mu {
            if !(mu.is_finite() && mu != 0.0 && mu.abs() <= 5.0) {
                return Err(err(
                    at(&h.file),
                    format!("mu = {mu}: expected a signed friction coefficient, 0 < |mu| <= 5"),
                ));
            }
            if let Some(d) = h.direction.filter(|d| (*d == Direction::KB) != (mu < 0.0)) {
                return Err(err(
                    at(&h.file),
                    format!(
                        "direction = \"{d:?}\" with mu = {mu}: expected mu {} 0 for {} running (mu is signed: + \
                         knuckle-forward, - knuckle-backward)",
                        if d == Direction::KB { "<" } else { ">" },
                        if d == Direction::KB { "knuckle-backward" } else { "knuckle-forward" }
                    ),
                ));
            }
        }
        if let Some(s) = h.mu_sigma.filter(|s| !(s.is_finite() && *s >= 0.0 && *s <= 1.0)) {
            return Err(err(at(&h.file), format!("mu_sigma = {s}: expected a standard deviation in [0, 1]")));
        }
        if h.mu_sigma.is_some() && h.mu.is_none() {
            return Err(err(
                at(&h.file),
                "mu_sigma without mu: expected mu (the run's measured friction) with it".into(),
            ));
        }
        hist.mu = h.mu;
        hist.mu_sigma = h.mu_sigma;
        hist.accelerometer = h.accelerometer.unwrap_or_default();
        hist.excitation = match &h.excitation {
            None | Some(RawExcitation::Standard) => Excitation::Standard,
            Some(RawExcitation::Dip { at_s, depth_mm, duration_s }) => {
                let duration_s = duration_s.unwrap_or(DEFAULT_DIP_S);
                let ok = at_s.is_finite()
                    && *at_s >= 0.0
                    && depth_mm.is_finite()
                    && *depth_mm > 0.0
                    && *depth_mm <= 100.0
                    && duration_s.is_finite()
                    && duration_s > 0.0
                    && at_s + duration_s <= run_len;
                if !ok {
                    return Err(err(
                        key_line(&text, "history.excitation", "kind").max(at(&h.file)),
                        format!(
                            "excitation of \"{}\": dip at_s = {at_s}, depth_mm = {depth_mm}, duration_s = {duration_s}: \
                             expected at_s >= 0, 0 < depth_mm <= 100 and a positive duration that ends within the \
                             record ({} s)",
                            h.file.get_ref(),
                            crate::io::sig4(run_len)
                        ),
                    ));
                }
                Excitation::Dip { at_s: *at_s, depth_mm: *depth_mm, duration_s }
            }
            Some(RawExcitation::Release { velocity_mm_per_s: v }) => {
                if !(v.is_finite() && *v != 0.0 && v.abs() <= 1000.0) {
                    return Err(err(
                        at(&h.file),
                        format!(
                            "excitation of \"{}\": release velocity_mm_per_s = {v}: expected 0 < |v| <= 1000 mm/s",
                            h.file.get_ref()
                        ),
                    ));
                }
                Excitation::Release { velocity_mm_per_s: *v }
            }
        };
        if let (Some(d), Some(mu)) = (h.direction, hist.joint_force_ratio()) {
            // The joint forces show the sign of the friction, which the direction states too.
            if (d == Direction::KB && mu > 0.05) || (d == Direction::KF && mu < -0.05) {
                return Err(err(
                    at(&h.file),
                    format!(
                        "direction = \"{d:?}\", but the joint forces of \"{}\" give mu = f_x / f_z = {mu:.3}: expected \
                         mu {} 0 for {} running",
                        h.file.get_ref(),
                        if d == Direction::KB { "<" } else { ">" },
                        if d == Direction::KB { "knuckle-backward" } else { "knuckle-forward" }
                    ),
                ));
            }
        }
        histories.push(hist);
    }
    Ok(Dataset {
        name: raw.dataset.name,
        description: raw.dataset.description,
        dir: dir.to_path_buf(),
        preset: model,
        noise: raw.noise,
        frfs,
        campaigns,
        histories,
    })
}

/// A CSV table: header names and rows of raw fields with their line numbers.
struct Table<'a> {
    file: &'a str,
    header: Vec<String>,
    rows: Vec<(usize, Vec<&'a str>)>,
}

impl<'a> Table<'a> {
    fn parse(file: &'a str, text: &'a str) -> Result<Table<'a>, DataError> {
        // Spreadsheets write a UTF-8 byte-order mark first: it is not part of the header.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let Some((_, head)) = lines.next() else {
            return Err(DataError {
                file: file.into(),
                line: 1,
                column: None,
                message: "empty file: expected a header row".into(),
            });
        };
        let header: Vec<String> = head.split(',').map(|h| h.trim().to_string()).collect();
        if let Some((i, h)) = header.iter().enumerate().find(|(i, h)| header[..*i].contains(h)) {
            return Err(DataError {
                file: file.into(),
                line: 1,
                column: Some(i + 1),
                message: format!("column `{h}` appears twice: expected each column once"),
            });
        }
        let mut rows = Vec::new();
        for (i, l) in lines {
            let fields: Vec<&str> = l.split(',').map(str::trim).collect();
            if fields.len() != header.len() {
                return Err(DataError {
                    file: file.into(),
                    line: i + 1,
                    column: None,
                    message: format!("{} fields, expected {} ({})", fields.len(), header.len(), header.join(", ")),
                });
            }
            rows.push((i + 1, fields));
        }
        if rows.is_empty() {
            return Err(DataError { file: file.into(), line: 2, column: None, message: "no data rows".into() });
        }
        Ok(Table { file, header, rows })
    }

    fn col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    fn need(&self, name: &str, what: &str) -> Result<usize, DataError> {
        self.col(name).ok_or_else(|| DataError {
            file: self.file.into(),
            line: 1,
            column: None,
            message: format!("no `{name}` column: expected {what}"),
        })
    }

    fn number(
        &self,
        line: usize,
        col: usize,
        v: &str,
        expected: &str,
        ok: impl Fn(f64) -> bool,
    ) -> Result<f64, DataError> {
        match v.parse::<f64>() {
            Ok(x) if x.is_finite() && ok(x) => Ok(x),
            _ => Err(DataError {
                file: self.file.into(),
                line,
                column: Some(col + 1),
                message: format!("{} = `{v}`: expected {expected}", self.header[col]),
            }),
        }
    }

    fn numbers(&self, col: usize, expected: &str, ok: impl Fn(f64) -> bool + Copy) -> Result<Vec<f64>, DataError> {
        self.rows.iter().map(|(l, f)| self.number(*l, col, f[col], expected, ok)).collect()
    }

    fn refuse_unknown(&self, allowed: &dyn Fn(&str) -> bool, expected: &str) -> Result<(), DataError> {
        if let Some((i, h)) = self.header.iter().enumerate().find(|(_, h)| !allowed(h)) {
            return Err(DataError {
                file: self.file.into(),
                line: 1,
                column: Some(i + 1),
                message: format!("unknown column `{h}`: expected {expected}"),
            });
        }
        Ok(())
    }
}

fn increasing(t: &Table<'_>, col: usize, v: &[f64]) -> Result<(), DataError> {
    for k in 1..v.len() {
        if v[k] <= v[k - 1] {
            return Err(DataError {
                file: t.file.into(),
                line: t.rows[k].0,
                column: Some(col + 1),
                message: format!(
                    "{} = {} after {}: expected strictly increasing values",
                    t.header[col],
                    v[k],
                    v[k - 1]
                ),
            });
        }
    }
    Ok(())
}

/// The range of a measured response magnitude in SI units (receptance to dynamic stiffness).
pub const MIN_FRF_MAGNITUDE: f64 = 1e-15;
pub const MAX_FRF_MAGNITUDE: f64 = 1e12;

pub fn parse_frf(file: &str, text: &str) -> Result<(Vec<f64>, Vec<num_complex::Complex64>), DataError> {
    let t = Table::parse(file, text)?;
    let polar = t.col("magnitude").is_some() || t.col("phase_deg").is_some();
    let names: &[&str] =
        if polar { &["frequency_hz", "magnitude", "phase_deg"] } else { &["frequency_hz", "real", "imag"] };
    t.refuse_unknown(&|h| names.contains(&h), "frequency_hz with magnitude, phase_deg or with real, imag")?;
    let f_col = t.need("frequency_hz", "frequencies in Hz")?;
    let freq = t.numbers(f_col, "a frequency > 0 Hz", |x| x > 0.0)?;
    increasing(&t, f_col, &freq)?;
    let resp = if polar {
        let m = t.numbers(
            t.need("magnitude", "the magnitude (linear, > 0) with phase_deg")?,
            "a magnitude > 0 (linear, not dB)",
            |x| x > 0.0,
        )?;
        let p =
            t.numbers(t.need("phase_deg", "the phase in degrees with magnitude")?, "a phase in degrees", |_| true)?;
        m.iter().zip(&p).map(|(m, p)| num_complex::Complex64::from_polar(*m, p.to_radians())).collect()
    } else {
        let re =
            t.numbers(t.need("real", "real and imag parts (or magnitude and phase_deg)")?, "a number", |_| true)?;
        let im = t.numbers(t.need("imag", "real and imag parts")?, "a number", |_| true)?;
        re.iter().zip(&im).map(|(r, i)| num_complex::Complex64::new(*r, *i)).collect()
    };
    let resp: Vec<num_complex::Complex64> = resp;
    if let Some(k) = resp.iter().position(|h| h.norm() == 0.0) {
        return Err(DataError {
            file: file.into(),
            line: t.rows[k].0,
            column: None,
            message: "a zero response (real = imag = 0): expected a measured, non-zero response".into(),
        });
    }
    // Beyond these no transducer chain measures a pantograph (and a 1e308 magnitude made the
    // residual "inf dB").
    if let Some(k) = resp.iter().position(|h| !(MIN_FRF_MAGNITUDE..=MAX_FRF_MAGNITUDE).contains(&h.norm())) {
        let value = if polar {
            format!("magnitude = {}", crate::io::num(resp[k].norm()))
        } else {
            format!("real = {}, imag = {}", crate::io::num(resp[k].re), crate::io::num(resp[k].im))
        };
        return Err(DataError {
            file: file.into(),
            line: t.rows[k].0,
            column: None,
            message: format!(
                "{value}: expected a response magnitude of at least {MIN_FRF_MAGNITUDE:e} and at most \
                 {MAX_FRF_MAGNITUDE:e} (SI units)"
            ),
        });
    }
    Ok((freq, resp))
}

pub fn parse_campaign(file: &str, text: &str, model: &Model) -> Result<Vec<CampaignPoint>, DataError> {
    let t = Table::parse(file, text)?;
    let fixed = ["mu", "observed", "frequency_hz"];
    t.refuse_unknown(
        &|h| fixed.contains(&h) || model.params.index(h).is_some(),
        "mu, observed, frequency_hz or a parameter of the preset",
    )?;
    let mu_col = t.need("mu", "the measured friction coefficient, signed (+ KF, - KB)")?;
    let obs_col = t.need("observed", "stable or unstable")?;
    let f_col = t.col("frequency_hz");
    let extra: Vec<(usize, &'static crate::model::ParamSpec)> = t
        .header
        .iter()
        .enumerate()
        .filter(|(_, h)| !fixed.contains(&h.as_str()))
        .map(|(i, h)| (i, model.params.spec(model.params.index(h).expect("checked above"))))
        .collect();
    // Two names of one parameter (`a` and `a_mm`) would be two values for it.
    if let Some((i, spec)) =
        extra.iter().enumerate().find(|(k, (_, s))| extra[..*k].iter().any(|(_, o)| o.key == s.key))
    {
        return Err(DataError {
            file: file.into(),
            line: 1,
            column: Some(extra[i].0 + 1),
            message: format!(
                "column `{}` names `{}` again: expected each parameter once",
                t.header[extra[i].0], spec.1.key
            ),
        });
    }
    let mut points = Vec::new();
    for (line, f) in &t.rows {
        let mu =
            t.number(*line, mu_col, f[mu_col], "a friction coefficient in [-5, 5]", |x| (-5.0..=5.0).contains(&x))?;
        let unstable = match f[obs_col] {
            "stable" => false,
            "unstable" => true,
            other => {
                return Err(DataError {
                    file: file.into(),
                    line: *line,
                    column: Some(obs_col + 1),
                    message: format!("observed = `{other}`: expected stable or unstable"),
                })
            }
        };
        let frequency_hz = match f_col {
            Some(c) if !f[c].is_empty() => {
                if !unstable {
                    return Err(DataError {
                        file: file.into(),
                        line: *line,
                        column: Some(c + 1),
                        message: format!("frequency_hz = `{}` on a stable point: expected it empty", f[c]),
                    });
                }
                Some(t.number(*line, c, f[c], "a frequency > 0 Hz (or empty)", |x| x > 0.0)?)
            }
            _ => None,
        };
        let mut conditions = Vec::new();
        for (c, spec) in &extra {
            let v = t.number(*line, *c, f[*c], &format!("{} ({})", spec.constraint, spec.unit), |x| {
                spec.constraint.admits(x)
            })?;
            conditions.push((spec.key.to_string(), v));
        }
        points.push(CampaignPoint { line: *line, mu, unstable, frequency_hz, conditions });
    }
    Ok(points)
}

pub fn parse_history(file: &str, text: &str) -> Result<History, DataError> {
    let t = Table::parse(file, text)?;
    // `pantoscope simulate` writes more columns than a rig measures: those are read as absent.
    const SIMULATE_EXTRA: [&str; 5] =
        ["penetration_m", "in_contact", "friction_force_n", "strip_accel_x_m_per_s2", "strip_accel_z_m_per_s2"];
    const KNOWN: [&str; 7] =
        ["t_s", "contact_force_n", "contact_loss", "accel_z_m_per_s2", "accel_x_m_per_s2", "joint_fx_n", "joint_fz_n"];
    t.refuse_unknown(&|h| KNOWN.contains(&h) || SIMULATE_EXTRA.contains(&h), &KNOWN.join(", "))?;
    let tc = t.need("t_s", "the time in s")?;
    let ts = t.numbers(tc, "a time in s", |_| true)?;
    increasing(&t, tc, &ts)?;
    if ts.len() > 1 {
        let dt = ts[1] - ts[0];
        for k in 2..ts.len() {
            if ((ts[k] - ts[k - 1]) - dt).abs() > 0.01 * dt {
                return Err(DataError {
                    file: file.into(),
                    line: t.rows[k].0,
                    column: Some(tc + 1),
                    message: format!(
                        "t_s = {}: step {:.6} s, expected uniform sampling (first step {dt:.6} s)",
                        ts[k],
                        ts[k] - ts[k - 1]
                    ),
                });
            }
        }
    }
    let opt = |name: &str, expected: &str, ok: fn(f64) -> bool| -> Result<Option<Vec<f64>>, DataError> {
        t.col(name).map(|c| t.numbers(c, expected, ok)).transpose()
    };
    for (a, b) in [
        ("contact_loss", "in_contact"),
        ("accel_z_m_per_s2", "strip_accel_z_m_per_s2"),
        ("accel_x_m_per_s2", "strip_accel_x_m_per_s2"),
    ] {
        if let (Some(_), Some(c)) = (t.col(a), t.col(b)) {
            return Err(DataError {
                file: file.into(),
                line: 1,
                column: Some(c + 1),
                message: format!("`{b}` beside `{a}`: they give the same signal; expected one of them"),
            });
        }
    }
    let contact_force_n = opt("contact_force_n", "a force in N", |_| true)?;
    let mut contact_loss = opt("contact_loss", "0 or 1", |x| x == 0.0 || x == 1.0)?;
    if contact_loss.is_none() {
        // simulate's in_contact is the complement of contact_loss.
        contact_loss =
            opt("in_contact", "0 or 1", |x| x == 0.0 || x == 1.0)?.map(|v| v.iter().map(|x| 1.0 - x).collect());
    }
    let accel_z = match opt("accel_z_m_per_s2", "an acceleration in m/s^2", |_| true)? {
        Some(a) => Some(a),
        None => opt("strip_accel_z_m_per_s2", "an acceleration in m/s^2", |_| true)?,
    };
    let accel_x = match opt("accel_x_m_per_s2", "an acceleration in m/s^2", |_| true)? {
        Some(a) => Some(a),
        None => opt("strip_accel_x_m_per_s2", "an acceleration in m/s^2", |_| true)?,
    };
    let fx = opt("joint_fx_n", "a force in N", |_| true)?;
    let fz = opt("joint_fz_n", "a force in N", |_| true)?;
    let joint = match (fx, fz) {
        (Some(x), Some(z)) => Some((x, z)),
        (None, None) => None,
        _ => {
            return Err(DataError {
                file: file.into(),
                line: 1,
                column: None,
                message: "joint_fx_n and joint_fz_n come together: expected both columns or neither".into(),
            })
        }
    };
    if contact_force_n.is_none() && contact_loss.is_none() && accel_z.is_none() && accel_x.is_none() && joint.is_none()
    {
        return Err(DataError {
            file: file.into(),
            line: 1,
            column: None,
            message: format!("no signal column: expected at least one of {}", KNOWN[1..].join(", ")),
        });
    }
    Ok(History {
        file: file.into(),
        speed_m_per_s: None,
        direction: None,
        mu: None,
        mu_sigma: None,
        excitation: Excitation::Standard,
        t_s: ts,
        contact_force_n,
        contact_loss,
        accel_z_m_per_s2: accel_z,
        accel_x_m_per_s2: accel_x,
        joint_forces_n: joint,
        accelerometer: Default::default(),
    })
}
