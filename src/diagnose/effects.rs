//! The catalogue of physics a pantograph model may lack or mis-state: each entry is one
//! parameter (and, where the model can switch the physics off, its effect switch), with the
//! value that means "absent", the bounds a diagnosis fits it within, and the range of values a
//! real pantograph plausibly has (a prior on designs, not a fit bound: a fit far outside it is
//! reported as implausible, not as a confident cause). `synth` switches entries on to hide
//! them in data; the diagnosis fits them one by one. The strengths that validation trials hide
//! are not here: they belong to the validation room (`crate::validation`), which the diagnosis
//! does not see.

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
    /// Values a real pantograph plausibly has, in the parameter's unit (each entry's comment
    /// says where the range comes from). A fitted strength beyond [`Effect::far_outside`] of it
    /// contradicts what is known of pantographs: the diagnosis then names no confident cause.
    pub plausible: (f64, f64),
    /// A typical strength where the effect is present (the preset's value, or the middle of
    /// what the seeds report): what a next test aims to show for an effect the data cannot
    /// exclude. Of either sign where the fit bounds are (the offset): the side it was fitted on.
    pub typical: f64,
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
        // Seed 000, Fig. 27b: the supports studied run from 2e5 N/m to 1e7 N/m (and the rigid
        // pin); below about 1.4e5 the boundary's trend reverses, and a support of 1e5 already
        // sags 3 mm under the frame's 30 kg.
        plausible: (2e5, 1e7),
        typical: 5e5,
        off: 5e5,
        fit: (5e4, 2e7),
        log: true,
    },
    Effect {
        name: "elastic_frame",
        doc: "elastic articulated frame (horizontal stiffness at the head joint): what a double-mass model lacks",
        param: "kw_n_per_m",
        switch: Some("frame_elastic"),
        // The seed's authors validated their frame against measured FRFs below 30 Hz: at
        // 6e4 N/m the free FRF's frame peak (11.07 Hz at the preset's 9e4) sits at 9.51 Hz,
        // 14 % off, about what such a validation tolerates; at 3e4 (far outside) it is near 7 Hz.
        // Stiffer, up to nearly rigid, is what a stiffening countermeasure does.
        plausible: (6e4, 1e7),
        typical: 9e4,
        off: 9e4,
        // Up to 1e7: a frame nearly rigid along the travel must be reachable, else a fit names
        // the next-nearest effect instead (the shaft did, gain 38, for a hidden 3e6).
        fit: (1e4, 1e7),
        log: true,
    },
    Effect {
        name: "stribeck",
        doc: "friction rising at low sliding speed (Stribeck strength A)",
        param: "stribeck_a",
        switch: None,
        // Carbon strips on copper: the static-to-kinetic friction rise reported for sliding
        // contacts is up to a few times the kinetic value at the low speeds of seed 000's rig.
        plausible: (0.0, 4.0),
        typical: 2.0,
        off: 0.0,
        fit: (0.0, 8.0),
        log: false,
    },
    Effect {
        name: "contact_damping",
        doc: "contact damping beta",
        param: "beta_n_s_per_m",
        switch: None,
        // The reference model's 1500 N s/m (penalty contact of seed 000) and up to twice that.
        plausible: (0.0, 3000.0),
        typical: 1000.0,
        off: 0.0,
        fit: (0.0, 5000.0),
        log: false,
    },
    Effect {
        name: "contact_offset",
        doc: "one-sided contact offset a",
        param: "a_mm",
        switch: None,
        // Seed 000 sweeps a over +-20 mm: a contact within the strips' width about the joint line.
        plausible: (-30.0, 30.0),
        typical: 15.0,
        off: 0.0,
        fit: (-60.0, 60.0),
        log: false,
    },
    Effect {
        name: "plate_stiffness",
        doc: "flexible-plate stiffness ratio gamma",
        param: "gamma",
        switch: None,
        // Seed 000, Fig. 30: flexible plates from gamma 0.2 (the softest studied) to 1.5.
        plausible: (0.2, 1.5),
        typical: 0.6,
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
        // Stiffness-proportional damping of 1e-3 s is a 3 % damping ratio at 10 Hz, past what
        // bolted joints and bearings give a frame (the reference's a1 is 2e-4 s).
        plausible: (0.0, 1e-3),
        typical: 4e-4,
        off: 0.0,
        fit: (0.0, 3e-3),
        log: false,
    },
];

impl Effect {
    /// Whether `v` lies far outside the plausible range: beyond a factor 2 past either end
    /// for a log-scale effect, beyond half the range's width past either end otherwise. The
    /// plausible range is read as a 2-sigma range of designs, so "far" is well past 3 sigma.
    pub fn far_outside(&self, v: f64) -> bool {
        let (lo, hi) = self.plausible;
        if self.log {
            v < lo / 2.0 || v > hi * 2.0
        } else {
            let w = 0.5 * (hi - lo);
            v < lo - w || v > hi + w
        }
    }
}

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
    fn plausible_ranges_and_typical_strengths_lie_inside_the_fit_bounds() {
        for e in CATALOGUE {
            let (lo, hi) = e.plausible;
            assert!(e.fit.0 <= lo && lo < hi && hi <= e.fit.1, "{}: {:?} against {:?}", e.name, e.plausible, e.fit);
            assert!(lo <= e.typical && e.typical <= hi && !e.far_outside(e.typical), "{}", e.name);
            if e.log {
                // Log-scale fits need a positive lower bound.
                assert!(e.fit.0 > 0.0, "{}", e.name);
            }
        }
        // A frame four times softer than the reference's is far outside; twice as soft is not.
        let frame = find("elastic_frame").unwrap();
        assert!(frame.far_outside(9e4 / 4.0) && !frame.far_outside(9e4 / 2.0));
        let shaft = find("shaft_compliance").unwrap();
        assert!(shaft.far_outside(6.7e4) && !shaft.far_outside(1.5e5));
    }
}
