//! The catalogue of physics a pantograph model may lack or mis-state: each entry is one
//! parameter (and, where the model can switch the physics off, its effect switch), with the
//! value that means "absent", the bounds a diagnosis fits it within and the strength range that
//! synthetic tests draw from. `synth` switches entries on to hide them in data; the diagnosis
//! fits them one by one.

use super::DiagnoseError;
use crate::model::Model;

#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Effect {
    pub name: &'static str,
    pub doc: &'static str,
    /// The parameter that sets the effect's strength.
    pub param: &'static str,
    /// The effect switch turned on with it, if the model has one.
    pub switch: Option<&'static str>,
    /// Strength range of synthetic tests, in the parameter's unit; an effect fitted over
    /// bounds of both signs (the contact offset) is drawn with a random sign.
    pub range: (f64, f64),
    /// A strength near the detection threshold of the rig layout (`synth::write_rig`): the
    /// uncalibrated baseline's chi2 excess over the truth's, from the residuals the hidden
    /// strength moves, is tens (measured at noise level 1: shaft 1e7 N/m ~50 from the FRF, the
    /// campaign sees the compliant shaft at its stated k_s anyway; frame 3e6 N/m ~80; gamma 0.97
    /// ~90; joint damping 4e-5 s ~60; Stribeck 0.6, contact damping 80 N s/m, offset 3.2 mm
    /// under 15). Nearer "absent" than the range: stiffnesses above it, gamma nearer 1.
    pub subtle: f64,
    /// The parameter's value when the effect is absent (ignored where a switch turns it off).
    pub off: f64,
    /// Bounds of the fit, in the parameter's unit, and whether it is fitted in log scale.
    pub fit: (f64, f64),
    pub log: bool,
}

pub const CATALOGUE: &[Effect] = &[
    Effect {
        name: "shaft_compliance",
        doc: "main shaft on springs k_s instead of a rigid pin",
        param: "ks_n_per_m",
        switch: Some("shaft_compliant"),
        range: (2e5, 2e6),
        subtle: 1e7,
        off: 5e5,
        fit: (5e4, 2e7),
        log: true,
    },
    Effect {
        name: "elastic_frame",
        doc: "elastic articulated frame (horizontal stiffness at the head joint): what a double-mass model lacks",
        param: "kw_n_per_m",
        switch: Some("frame_elastic"),
        range: (3e4, 3e5),
        subtle: 3e6,
        off: 9e4,
        // Up to 1e7: the subtle strength (a frame nearly rigid along the travel) must be
        // reachable, else a fit names the next-nearest effect instead (the shaft did, gain 38).
        fit: (1e4, 1e7),
        log: true,
    },
    Effect {
        name: "stribeck",
        doc: "friction rising at low sliding speed (Stribeck strength A)",
        param: "stribeck_a",
        switch: None,
        range: (1.5, 4.0),
        subtle: 0.6,
        off: 0.0,
        fit: (0.0, 8.0),
        log: false,
    },
    Effect {
        name: "contact_damping",
        doc: "contact damping beta",
        param: "beta_n_s_per_m",
        switch: None,
        range: (200.0, 2000.0),
        subtle: 80.0,
        off: 0.0,
        fit: (0.0, 5000.0),
        log: false,
    },
    Effect {
        name: "contact_offset",
        doc: "one-sided contact offset a",
        param: "a_mm",
        switch: None,
        range: (8.0, 25.0),
        subtle: 3.2,
        off: 0.0,
        fit: (-60.0, 60.0),
        log: false,
    },
    Effect {
        name: "plate_stiffness",
        doc: "flexible-plate stiffness ratio gamma",
        param: "gamma",
        switch: None,
        range: (0.3, 1.5),
        subtle: 0.97,
        off: 1.0,
        fit: (0.1, 3.0),
        log: true,
    },
    Effect {
        name: "joint_damping",
        doc: "structural damping of the frame's joints and bearings (stiffness-proportional), the least known \
              number on a real rig",
        param: "rayleigh_a1_s",
        switch: None,
        range: (1e-4, 1e-3),
        subtle: 4e-5,
        off: 0.0,
        fit: (0.0, 3e-3),
        log: false,
    },
];

pub fn find(name: &str) -> Option<&'static Effect> {
    CATALOGUE.iter().find(|e| e.name == name)
}

/// The model with `effect` at `value`: its parameter set (checked), its switch on.
pub fn apply(model: &Model, effect: &Effect, value: f64) -> Result<Model, DiagnoseError> {
    let mut m = model.clone();
    if m.params.index(effect.param).is_none() {
        return Err(DiagnoseError::Effect(format!(
            "effect `{}` sets `{}`, which a {} model does not have",
            effect.name,
            effect.param,
            model.kind.key()
        )));
    }
    m.params.set(effect.param, value)?;
    if let Some(sw) = effect.switch {
        m.params.set_effect(sw, true)?;
    }
    m.system()?;
    Ok(m)
}

/// `NAME=VALUE` as typed on the command line.
pub fn parse_arg(arg: &str) -> Result<(&'static Effect, f64), DiagnoseError> {
    let names: Vec<&str> = CATALOGUE.iter().map(|e| e.name).collect();
    let bad = |m: String| DiagnoseError::Effect(format!("--effect {arg}: {m}"));
    let (name, value) = arg.split_once('=').ok_or_else(|| bad("expected NAME=VALUE".into()))?;
    let e = find(name.trim())
        .ok_or_else(|| bad(format!("unknown effect `{name}`: expected one of {}", names.join(", "))))?;
    let v: f64 = value.trim().parse().map_err(|_| bad(format!("`{value}` is not a number")))?;
    Ok((e, v))
}

/// The value a fraction `t` in [0, 1] of the way from `lo` to `hi`, in log scale if `log`:
/// how fits map their bounds and synthetic tests draw strengths.
pub fn scale(lo: f64, hi: f64, log: bool, t: f64) -> f64 {
    if log {
        lo * (hi / lo).powf(t)
    } else {
        lo + (hi - lo) * t
    }
}

/// The model with `effect` absent: its switch off, or its parameter at the `off` value. A model
/// kind without the parameter lacks the effect already and is returned as it is.
pub fn remove(model: &Model, effect: &Effect) -> Result<Model, DiagnoseError> {
    let mut m = model.clone();
    if m.params.index(effect.param).is_none() {
        return Ok(m);
    }
    match effect.switch {
        Some(sw) => m.params.set_effect(sw, false)?,
        None => m.params.set(effect.param, effect.off)?,
    }
    m.system()?;
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_strength_a_trial_hides_lies_inside_the_fit_bounds() {
        // A hidden strength the fit cannot reach is a wrong cause waiting to happen.
        for e in CATALOGUE {
            for v in [e.range.0, e.range.1, e.subtle, -e.range.1] {
                if v < 0.0 && e.fit.0 >= 0.0 {
                    continue;
                }
                assert!(e.fit.0 < v && v < e.fit.1, "{}: {v} outside the fit bounds {:?}", e.name, e.fit);
            }
            if e.log {
                // Log-scale fits need a positive lower bound.
                assert!(e.fit.0 > 0.0, "{}", e.name);
            }
        }
    }
}
