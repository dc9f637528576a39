//! The strengths validation trials hide, per catalogue effect: a range to draw from (typical
//! rig-visible strengths) and a subtle strength near the rig layout's detection threshold.
//! They are test design, not physics: the diagnosis never reads them.

use crate::diagnose::effects::{self, Effect};

/// How trials hide one catalogue effect.
#[derive(Debug, Clone, Copy)]
pub struct TrialStrength {
    pub effect: &'static str,
    /// Range drawn from (log-uniform for log-scale effects), in the parameter's unit; an
    /// effect fitted over bounds of both signs (the contact offset) is drawn with a random sign.
    pub range: (f64, f64),
    /// A strength near the detection threshold of the rig layout (`synth::write_rig`): the
    /// uncalibrated baseline's chi2 excess over the truth's, from the residuals the hidden
    /// strength moves, is tens (measured at noise level 1: shaft 1e7 N/m ~50 from the FRF, the
    /// campaign sees the compliant shaft at its stated k_s anyway; frame 3e6 N/m ~80; gamma 0.97
    /// ~90; joint damping 4e-5 s ~60; Stribeck 0.6, contact damping 80 N s/m, offset 3.2 mm
    /// under 15). Nearer "absent" than the range: stiffnesses above it, gamma nearer 1.
    pub subtle: f64,
}

pub const TRIAL_STRENGTHS: &[TrialStrength] = &[
    TrialStrength { effect: "shaft_compliance", range: (2e5, 2e6), subtle: 1e7 },
    // Within reach of the plausible range (6e4 to 1e7): a frame softer than 3e4 N/m is one the
    // diagnosis deliberately names no cause for (its FRF peak would be 35 % off).
    TrialStrength { effect: "elastic_frame", range: (4e4, 4e5), subtle: 3e6 },
    TrialStrength { effect: "stribeck", range: (1.5, 4.0), subtle: 0.6 },
    TrialStrength { effect: "contact_damping", range: (200.0, 2000.0), subtle: 80.0 },
    TrialStrength { effect: "contact_offset", range: (8.0, 25.0), subtle: 3.2 },
    TrialStrength { effect: "plate_stiffness", range: (0.3, 1.5), subtle: 0.97 },
    TrialStrength { effect: "joint_damping", range: (1e-4, 1e-3), subtle: 4e-5 },
];

/// How trials hide `effect` (every catalogue effect has an entry: tested).
pub fn of(effect: &Effect) -> &'static TrialStrength {
    TRIAL_STRENGTHS.iter().find(|t| t.effect == effect.name).expect("every catalogue effect has trial strengths")
}

/// The strength a fraction `t` in [0, 1] of the way through the effect's trial range.
pub fn draw(effect: &Effect, t: f64) -> f64 {
    let s = of(effect);
    effects::scale(s.range.0, s.range.1, effect.log, t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnose::effects::CATALOGUE;

    #[test]
    fn every_strength_a_trial_hides_lies_inside_the_fit_bounds() {
        // A hidden strength the fit cannot reach is a wrong cause waiting to happen.
        assert_eq!(TRIAL_STRENGTHS.len(), CATALOGUE.len());
        for e in CATALOGUE {
            let s = of(e);
            for v in [s.range.0, s.range.1, s.subtle, -s.range.1] {
                if v < 0.0 && e.fit.0 >= 0.0 {
                    continue;
                }
                assert!(e.fit.0 < v && v < e.fit.1, "{}: {v} outside the fit bounds {:?}", e.name, e.fit);
            }
        }
    }
}
