//! Named, unit-carrying model parameters and effect switches.
//!
//! Every model kind declares its parameters once, here, as a table of [`ParamSpec`]s. The table
//! drives everything that touches a parameter by name: preset validation, `--set` overrides,
//! sweep axes and the GPU batch layout. Keys carry their unit (`ks_n_per_m`, `a_mm`); values are
//! stored as typed (mm stays mm) and converted to SI only when a model is assembled.

use std::fmt;

/// A parameter value that cannot be set: an unknown key, a value outside its constraint, or
/// a value that makes the parameter set inconsistent (a check across parameters).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("unknown parameter `{key}`: expected one of {expected}")]
    Unknown { key: String, expected: String },
    #[error("{key} = {} is out of range: expected {expected}", crate::io::num(*value))]
    OutOfRange { key: &'static str, value: f64, expected: String },
    /// Values each admissible that together give no valid model.
    #[error("{message}")]
    Inconsistent { message: String },
}

/// What values a parameter accepts; checked on every load and every override.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Constraint {
    /// Strictly positive (masses, stiffnesses, speeds).
    Positive,
    /// Zero or positive (inertias that may vanish, damping).
    NonNegative,
    /// Any finite value (offsets, signed friction).
    Finite,
    /// A finite value in the closed interval.
    Range(f64, f64),
    /// A whole number in the closed interval (counts: spans, modes).
    Count(f64, f64),
}

/// Magnitudes the models compute with: beyond, products of parameters over- or underflow
/// (a 1e308 stiffness gives Re(lambda) of 1e296, a 1e-300 mass a mass matrix of zeros). Open
/// constraints (`Positive`, `NonNegative`, `Finite`) admit values up to [`MAX_MAGNITUDE`] in
/// size, and `Positive` ones down to [`MIN_POSITIVE`]; explicit ranges state their own bounds.
pub const MAX_MAGNITUDE: f64 = 1e12;
pub const MIN_POSITIVE: f64 = 1e-12;

impl Constraint {
    pub fn admits(self, v: f64) -> bool {
        self.refusal(v).is_none()
    }

    /// Why `v` is refused, as the expectation a message states; None if admitted.
    pub fn refusal(self, v: f64) -> Option<String> {
        let basic = v.is_finite()
            && match self {
                Constraint::Positive => v > 0.0,
                Constraint::NonNegative => v >= 0.0,
                Constraint::Finite => true,
                Constraint::Range(lo, hi) => (lo..=hi).contains(&v),
                Constraint::Count(lo, hi) => (lo..=hi).contains(&v) && v.fract() == 0.0,
            };
        if !basic {
            return Some(self.to_string());
        }
        let open = matches!(self, Constraint::Positive | Constraint::NonNegative | Constraint::Finite);
        if open && v.abs() > MAX_MAGNITUDE {
            return Some(format!("{self} of magnitude at most {MAX_MAGNITUDE:e}"));
        }
        if self == Constraint::Positive && v < MIN_POSITIVE {
            return Some(format!("{self} of at least {MIN_POSITIVE:e}"));
        }
        None
    }
}

impl fmt::Display for Constraint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Constraint::Positive => write!(f, "a finite number > 0"),
            Constraint::NonNegative => write!(f, "a finite number >= 0"),
            Constraint::Finite => write!(f, "a finite number"),
            Constraint::Range(lo, hi) => write!(f, "a number in [{lo}, {hi}]"),
            Constraint::Count(lo, hi) => write!(f, "a whole number in [{lo}, {hi}]"),
        }
    }
}

/// A unit as written in messages: "-" reads as "dimensionless".
pub fn unit_text(unit: &str) -> &str {
    if unit == "-" {
        "dimensionless"
    } else {
        unit
    }
}

/// Engineering symbols of the parameters, for figure axes and captions (a figure says
/// `k_s [N/m]`, not `ks_n_per_m [N/m]`); keys are canonical.
const SYMBOLS: &[(&str, &str)] = &[
    ("mu", "μ"),
    ("ks_n_per_m", "k_s"),
    ("kw_n_per_m", "k_w"),
    ("kh_n_per_m", "k_h"),
    ("kb_n_per_m", "k_b"),
    ("ku_n_per_m", "k_u"),
    ("kth_n_m_per_rad", "k_θ"),
    ("a_mm", "a"),
    ("gamma", "γ"),
    ("kappa", "κ"),
    ("alpha_n_per_m", "α"),
    ("beta_n_s_per_m", "β"),
    ("f0_n", "F_0"),
    ("speed_m_per_s", "V"),
    ("span_m", "span L"),
    ("mh_kg", "m_h"),
    ("mp_kg", "m_p"),
    ("m_kg", "m"),
    ("m0_kg", "m_0"),
    ("m1_kg", "m_1"),
    ("m2_kg", "m_2"),
    ("k_n_per_m", "k"),
    ("c_n_s_per_m", "c"),
    ("e_pa", "E"),
    ("i_m4", "I"),
    ("mass_kg_per_m", "ρA"),
    ("stribeck_v_m_per_s", "v_s"),
    ("k_support_n_per_m", "k_support"),
    ("c_support_n_s_per_m", "c_support"),
    ("wire_wavelength_m", "wire wavelength"),
];

/// The symbol a figure shows for parameter `key` (`k_s` for `ks_n_per_m`); a parameter
/// without one shows its key.
pub fn symbol(key: &str) -> &str {
    let key = canonical_key(key);
    SYMBOLS.iter().find(|(k, _)| *k == key).map_or(key, |(_, s)| s)
}

/// `symbol [unit]` for an axis.
pub fn axis_label(key: &str, unit: &str) -> String {
    format!("{} [{unit}]", symbol(key))
}

/// One numeric parameter of a model kind.
#[derive(Debug, Clone, Copy)]
pub struct ParamSpec {
    /// Key in the preset's `[parameters]` table; ends with its unit where it has one.
    pub key: &'static str,
    /// Unit as typed by the user (`"N/m"`, `"mm"`, `"-"`).
    pub unit: &'static str,
    pub constraint: Constraint,
    pub doc: &'static str,
}

/// One boolean effect switch of a model kind.
#[derive(Debug, Clone, Copy)]
pub struct EffectSpec {
    pub key: &'static str,
    pub doc: &'static str,
}

const fn p(key: &'static str, unit: &'static str, constraint: Constraint, doc: &'static str) -> ParamSpec {
    ParamSpec { key, unit, constraint, doc }
}

use Constraint::{Finite, NonNegative, Positive, Range};

/// Contact, friction and operating parameters shared by every model kind.
pub const COMMON_PARAMS: &[ParamSpec] = &[
    p("alpha_n_per_m", "N/m", Positive, "penalty contact stiffness alpha (seed 000 Eq. 4)"),
    p("beta_n_s_per_m", "N s/m", NonNegative, "penalty contact damping beta, active while the penetration grows"),
    p("f0_n", "N", Positive, "static uplift force F0"),
    p("speed_m_per_s", "m/s", NonNegative, "train speed V"),
    p("mu", "-", Range(-5.0, 5.0), "friction coefficient, signed: + knuckle-forward (KF), - knuckle-backward (KB)"),
    p("v_eps_m_per_s", "m/s", Positive, "regularisation speed of sign(v): sgn(v) = v / sqrt(v^2 + eps^2)"),
    p(
        "stribeck_a",
        "-",
        Range(0.0, 10.0),
        "Stribeck strength A: mu_k(|v|) = |mu| [1 + A (exp(-|v|/v_s) - exp(-V/v_s))]",
    ),
    p("stribeck_v_m_per_s", "m/s", Positive, "Stribeck speed v_s"),
    p(
        "wire_amplitude_mm",
        "mm",
        Range(0.0, 100.0),
        "wire-height profile amplitude: z_w = A sin(2 pi x / lambda), x = V t",
    ),
    p("wire_wavelength_m", "m", Positive, "wire-height profile wavelength lambda"),
];

/// The 7-DOF articulated-frame model (`reference-model.md`).
pub const ARTICULATED_FRAME_PARAMS: &[ParamSpec] = &[
    p("knuckle_x_m", "m", Finite, "knuckle K, horizontal position from the main shaft"),
    p("knuckle_z_m", "m", Positive, "knuckle K, height above the main shaft"),
    p("joint_x_m", "m", Finite, "pan-head joint J, horizontal position"),
    p("joint_z_m", "m", Positive, "pan-head joint J, height"),
    p("kappa", "-", Range(-1.0, 1.0), "slope dx_J/dz_J of the linkage path"),
    p("l_m", "m", NonNegative, "contact height above the joint"),
    p("hh_m", "m", NonNegative, "pan-head CG height above the joint"),
    p("a_mm", "mm", Range(-200.0, 200.0), "contact offset a along X (one-sided contact)"),
    p("m0_kg", "kg", Positive, "main-shaft mass"),
    p("m1_kg", "kg", Positive, "lower-arm mass (uniform bar O-K)"),
    p("m2_kg", "kg", Positive, "upper-arm mass (uniform bar K-J)"),
    p("mh_kg", "kg", Positive, "pan-head body mass"),
    p("ih_kg_m2", "kg m^2", NonNegative, "pan-head body pitch inertia about its CG"),
    p("mp_kg", "kg", Positive, "contact strips + flexible plate mass"),
    p("ip_kg_m2", "kg m^2", NonNegative, "contact strips pitch inertia"),
    p("ks_n_per_m", "N/m", Positive, "main-shaft support stiffness k_s, X and Z"),
    p("kw_n_per_m", "N/m", Positive, "frame horizontal stiffness at J (elastic articulated frame)"),
    p("ku_n_per_m", "N/m", NonNegative, "residual stiffness of the uplift mechanism"),
    p("kth_n_m_per_rad", "N m/rad", Positive, "pan-head pitch (stabiliser) stiffness"),
    p("kh_n_per_m", "N/m", Positive, "pan-head suspension stiffness"),
    p("kb_n_per_m", "N/m", Positive, "strip / flexible-plate bending stiffness at mid-span"),
    p("gamma", "-", Positive, "flexible-plate bending-stiffness ratio gamma"),
    p("rayleigh_a0_per_s", "1/s", NonNegative, "mass-proportional Rayleigh damping a0"),
    p("rayleigh_a1_s", "s", NonNegative, "stiffness-proportional Rayleigh damping a1"),
];

pub const ARTICULATED_FRAME_EFFECTS: &[EffectSpec] = &[
    EffectSpec { key: "shaft_compliant", doc: "main shaft on springs k_s (false: rigid pin, x_s = z_s = 0)" },
    EffectSpec { key: "frame_elastic", doc: "elastic articulated frame (false: rigid frame, w = 0)" },
    EffectSpec { key: "beta_in_linear", doc: "include contact damping beta in the linearised model" },
];

/// A vertical two-mass pantograph: head m1 on k1/c1 over frame m2 on k2/c2 to the car roof.
pub const TWO_MASS_PARAMS: &[ParamSpec] = &[
    p("m_head_kg", "kg", Positive, "head (contact) mass m1"),
    p("m_frame_kg", "kg", Positive, "frame mass m2"),
    p("k_head_n_per_m", "N/m", Positive, "head suspension stiffness k1 (head to frame)"),
    p("c_head_n_s_per_m", "N s/m", NonNegative, "head suspension damping c1"),
    p("k_frame_n_per_m", "N/m", NonNegative, "frame stiffness k2 (frame to roof)"),
    p("c_frame_n_s_per_m", "N s/m", NonNegative, "frame damping c2"),
];

/// A single vertical mass on a spring and damper to the car roof.
pub const SINGLE_MASS_PARAMS: &[ParamSpec] = &[
    p("m_kg", "kg", Positive, "mass"),
    p("k_n_per_m", "N/m", NonNegative, "stiffness to the roof"),
    p("c_n_s_per_m", "N s/m", NonNegative, "damping to the roof"),
];

pub const LUMPED_EFFECTS: &[EffectSpec] =
    &[EffectSpec { key: "beta_in_linear", doc: "include contact damping beta in the linearised model" }];

/// Short names users type on the command line and in sweep specs.
pub const ALIASES: &[(&str, &str)] = &[
    ("ks", "ks_n_per_m"),
    ("k_s", "ks_n_per_m"),
    ("a", "a_mm"),
    ("alpha", "alpha_n_per_m"),
    ("beta", "beta_n_s_per_m"),
    ("f0", "f0_n"),
    ("F0", "f0_n"),
    ("speed", "speed_m_per_s"),
    ("V", "speed_m_per_s"),
    ("kw", "kw_n_per_m"),
];

/// Resolve a user-typed name to the canonical key.
pub fn canonical_key(name: &str) -> &str {
    ALIASES.iter().find(|(alias, _)| *alias == name).map(|(_, key)| *key).unwrap_or(name)
}

/// Values of every parameter and effect of one model kind, in the order of its spec tables.
#[derive(Debug, Clone)]
pub struct Params {
    specs: &'static [&'static [ParamSpec]],
    effects: &'static [EffectSpec],
    values: Vec<f64>,
    switches: Vec<bool>,
}

impl Params {
    pub fn new(specs: &'static [&'static [ParamSpec]], effects: &'static [EffectSpec]) -> Self {
        let n = specs.iter().map(|s| s.len()).sum();
        Params { specs, effects, values: vec![f64::NAN; n], switches: vec![false; effects.len()] }
    }

    /// All parameter specs, in storage order.
    pub fn specs(&self) -> impl Iterator<Item = &'static ParamSpec> + '_ {
        self.specs.iter().flat_map(|s| s.iter())
    }

    pub fn effect_specs(&self) -> &'static [EffectSpec] {
        self.effects
    }

    /// Index of a parameter key (canonical or alias), if this kind has it.
    pub fn index(&self, key: &str) -> Option<usize> {
        let key = canonical_key(key);
        self.specs().position(|s| s.key == key)
    }

    pub fn spec(&self, index: usize) -> &'static ParamSpec {
        self.specs().nth(index).expect("parameter index in range")
    }

    pub fn effect_index(&self, key: &str) -> Option<usize> {
        self.effects.iter().position(|e| e.key == key)
    }

    /// Value of a parameter by key. Panics on a key the kind lacks: model code asks only for
    /// keys in its own table, which a unit test checks.
    pub fn get(&self, key: &str) -> f64 {
        let i = self.index(key).unwrap_or_else(|| panic!("model asked for unknown parameter `{key}`"));
        self.values[i]
    }

    pub fn effect(&self, key: &str) -> bool {
        let i = self.effect_index(key).unwrap_or_else(|| panic!("model asked for unknown effect `{key}`"));
        self.switches[i]
    }

    pub fn values(&self) -> &[f64] {
        &self.values
    }

    pub fn switches(&self) -> &[bool] {
        &self.switches
    }

    pub(crate) fn set_index(&mut self, i: usize, v: f64) {
        self.values[i] = v;
    }

    pub(crate) fn set_effect_index(&mut self, i: usize, v: bool) {
        self.switches[i] = v;
    }

    /// Set a parameter by key, checking its constraint; the error says what was expected.
    pub fn set(&mut self, key: &str, v: f64) -> Result<(), ParamError> {
        let i = self.index(key).ok_or_else(|| self.unknown(key))?;
        let spec = self.spec(i);
        if let Some(expected) = spec.constraint.refusal(v) {
            return Err(ParamError::OutOfRange {
                key: spec.key,
                value: v,
                expected: format!("{expected} ({})", unit_text(spec.unit)),
            });
        }
        self.values[i] = v;
        Ok(())
    }

    pub fn set_effect(&mut self, key: &str, v: bool) -> Result<(), ParamError> {
        let i = self.effect_index(key).ok_or_else(|| self.unknown(key))?;
        self.switches[i] = v;
        Ok(())
    }

    /// The index of parameter `key` (aliases accepted), or the error naming the known keys.
    pub fn require(&self, key: &str) -> Result<usize, ParamError> {
        self.index(key).ok_or_else(|| self.unknown(key))
    }

    fn unknown(&self, key: &str) -> ParamError {
        let keys: Vec<&str> = self.specs().map(|s| s.key).chain(self.effects.iter().map(|e| e.key)).collect();
        ParamError::Unknown { key: key.to_string(), expected: keys.join(", ") }
    }

    pub(crate) fn unknown_key_message(&self, key: &str) -> String {
        self.unknown(key).to_string()
    }

    /// (key, value) pairs in storage order, for metadata and reports.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, f64)> + '_ {
        self.specs().zip(self.values.iter().copied()).map(|(s, v)| (s.key, v))
    }

    pub fn effects_iter(&self) -> impl Iterator<Item = (&'static str, bool)> + '_ {
        self.effects.iter().zip(self.switches.iter().copied()).map(|(e, v)| (e.key, v))
    }
}
