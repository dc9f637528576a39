//! The next test to run: which standard experiment would best separate the final model from
//! its top rival (or pin down a number the data leave undetermined), scored by the expected
//! chi2 difference at the dataset's noise if the final model is the true one.
//!
//! Standard experiments: free FRFs at the contact point and 200 mm off the joint
//! line, an FRF pressed against the wire, stability campaigns at the model's speed and at creep
//! speed, and dip-excited runs at mu -0.9 and -0.5. Expected chi2 difference:
//! - FRF: the sum of the squared dB difference over the noise sigma (Gaussian: the mean of the
//!   chi2 difference is the squared mean shift);
//! - campaign: `2 KL(P_A || P_B)` summed over the planned points, `P = Phi((|mu| - mu_b) /
//!   sigma_mu)` the probit each model gives;
//! - run: both models' ensembles read through the features of model A's central member (its
//!   sigmas as a measurement at the dataset's force noise would have): the chi2 of B minus A's.

use serde::Serialize;

use super::dataset::{Condition, Excitation, Frf, Location, Quantity};
use super::diagnosis::MIN_GAIN_AICC;
use super::features::{self, Record};
use super::objective::{adjusted, Objective, Stated};
use super::replay::model_frf;
use super::runs::{self, RunTerm};
use crate::linear::{boundary, frf::log_frequencies, Side};
use crate::model::Model;

/// One planned experiment and how much it would tell the two models apart.
#[derive(Debug, Clone, Serialize)]
pub struct Proposal {
    pub experiment: String,
    pub expected_delta_chi2: f64,
    /// The dataset already holds this experiment: what it adds is another of it, and the
    /// advice is how many more.
    pub already_held: bool,
}

/// The recommendation for one pair of models.
#[derive(Debug, Clone, Serialize)]
pub struct Recommendation {
    /// What is to be separated: the final model and its rival (labels).
    pub final_model: String,
    pub rival: String,
    /// Every planned experiment, most telling first.
    pub proposals: Vec<Proposal>,
}

impl Recommendation {
    /// How many independent repeats of the best experiment reach an expected chi2 difference
    /// of [`MIN_GAIN_AICC`] (noise independent between repeats, so the expectation adds), where one falls
    /// short; None where one suffices, none tells anything, or it would take more than 20.
    pub fn repeats(&self) -> Option<u32> {
        let d = self.proposals.first()?.expected_delta_chi2;
        let n = (MIN_GAIN_AICC / d).ceil();
        (d > 0.0 && d < MIN_GAIN_AICC && n <= 20.0).then_some(n as u32)
    }

    pub fn text(&self) -> String {
        match self.proposals.first() {
            // The data in hand already hold it and did not separate the two: only more of it can.
            Some(p) if p.already_held => {
                let n = (MIN_GAIN_AICC / p.expected_delta_chi2.max(1e-300)).ceil().max(1.0);
                if p.expected_delta_chi2 > 0.0 && n <= 20.0 {
                    format!(
                        "next test: {} more of {} (the dataset holds one already) would separate {} from {} by an \
                         expected chi2 difference of {:.0} at this noise",
                        n as u32,
                        p.experiment,
                        self.final_model,
                        self.rival,
                        n * p.expected_delta_chi2
                    )
                } else {
                    format!(
                        "no standard test separates {} from {}: the best, {}, is one the dataset holds already (expected \
                         chi2 difference {:.1} per repeat)",
                        self.final_model, self.rival, p.experiment, p.expected_delta_chi2
                    )
                }
            }
            Some(p) if p.expected_delta_chi2 >= MIN_GAIN_AICC => format!(
                "next test: {} would separate {} from {} by an expected chi2 difference of {:.0} at this noise",
                p.experiment, self.final_model, self.rival, p.expected_delta_chi2
            ),
            Some(p) => format!(
                "no standard test separates {} from {} well: the best, {}, gives an expected chi2 difference of {:.1}{}",
                self.final_model,
                self.rival,
                p.experiment,
                p.expected_delta_chi2,
                self.repeats().map_or(String::new(), |n| format!(" ({n} repeats of it would reach {MIN_GAIN_AICC})"))
            ),
            None => format!("no standard test could be evaluated for {} against {}", self.final_model, self.rival),
        }
    }
}

enum Planned {
    Frf { label: &'static str, output: &'static str, condition: Condition, lo: f64, hi: f64, n: usize },
    Campaign { label: &'static str, creep: bool },
    Run { label: &'static str, mu: f64 },
}

fn menu() -> Vec<Planned> {
    vec![
        Planned::Frf {
            label: "a free FRF at the contact point, 1-60 Hz (300 points)",
            output: "strip",
            condition: Condition::Free,
            lo: 1.0,
            hi: 60.0,
            n: 300,
        },
        Planned::Frf {
            label:
                "a free FRF, force at the contact point, response at strip@200 (200 mm off the joint line), 0.5-120 Hz",
            output: "strip@200",
            condition: Condition::Free,
            lo: 0.5,
            hi: 120.0,
            n: 150,
        },
        Planned::Frf {
            label: "an FRF pressed against the wire at rest (in contact), 5-500 Hz",
            output: "strip",
            condition: Condition::Contact,
            lo: 5.0,
            hi: 500.0,
            n: 150,
        },
        Planned::Campaign {
            label: "a stability campaign at the preset's speed, mu -1.2..1.2 in steps of 0.1",
            creep: false,
        },
        Planned::Campaign {
            label: "a stability campaign at creep speed (0.3 m/s), mu -1.2..1.2 in steps of 0.1",
            creep: true,
        },
        Planned::Run { label: "a 3 s run at mu -0.9 with a 0.5 mm wire dip at 0.2 s (2 kHz)", mu: -0.9 },
        Planned::Run { label: "a 3 s run at mu -0.5 with a 0.5 mm wire dip at 0.2 s (2 kHz)", mu: -0.5 },
    ]
}

/// Standard normal CDF.
fn phi(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

fn kl_bernoulli(p: f64, q: f64) -> f64 {
    let (p, q) = (p.clamp(1e-9, 1.0 - 1e-9), q.clamp(1e-9, 1.0 - 1e-9));
    p * (p / q).ln() + (1.0 - p) * ((1.0 - p) / (1.0 - q)).ln()
}

fn score(obj: &Objective, a: &Model, b: &Model, plan: &Planned) -> Option<f64> {
    match *plan {
        Planned::Frf { output, condition, lo, hi, n, .. } => {
            let test = Frf {
                file: String::new(),
                input: Location::Contact,
                output: Location::parse(output)?,
                quantity: Quantity::Accelerance,
                condition,
                frequency_hz: log_frequencies(lo, hi, n),
                response: Vec::new(),
            };
            let (ha, hb) = (model_frf(a, &test).ok()?, model_frf(b, &test).ok()?);
            let s = obj.sigmas.frf_db;
            Some(ha.iter().zip(&hb).map(|(x, y)| (20.0 * (x.norm() / y.norm()).log10() / s).powi(2)).sum())
        }
        Planned::Campaign { creep, .. } => {
            let speed = |m: &Model| if creep { m.with("speed_m_per_s", 0.3).ok() } else { Some(m.clone()) };
            let (a, b) = (speed(a)?, speed(b)?);
            let opts = boundary::BoundaryOptions { mu_max: 1.7, ..Default::default() };
            let mut total = 0.0;
            for side in [Side::Kb, Side::Kf] {
                let ba = boundary::refined_abs_mu(&a, side, opts).ok()?.unwrap_or(opts.mu_max);
                let bb = boundary::refined_abs_mu(&b, side, opts).ok()?.unwrap_or(opts.mu_max);
                for k in 1..=12 {
                    let mu = k as f64 / 10.0;
                    let (pa, pb) = (phi((mu - ba) / obj.sigmas.mu), phi((mu - bb) / obj.sigmas.mu));
                    total += 2.0 * kl_bernoulli(pa, pb);
                }
            }
            Some(total)
        }
        Planned::Run { mu, .. } => {
            let dip = Excitation::Dip { at_s: 0.2, depth_mm: 0.5, duration_s: 0.05 };
            let (dt, samples) = (5e-4, 6000);
            let (t, tr) = runs::record_run(a, mu, None, dip, dt, samples, crate::model::Point::Strip).ok()?;
            let rec = Record {
                t_s: &t,
                force_n: Some(&tr.contact_force_n),
                lost: Some(&tr.lost),
                joint: Some((&tr.joint_fx_n, &tr.joint_fz_n)),
                accel_z: Some(&tr.accel_z_m_per_s2),
                accel_x: Some(&tr.accel_x_m_per_s2),
            };
            let sensors = features::Sensors {
                force_n: obj.ds.noise.force_n.unwrap_or(2.0),
                accel_m_per_s2: obj.ds.noise.accel_m_per_s2,
                frequency_hz: obj.sigmas.frequency_hz,
            };
            let measured = features::measure(&rec, Some(dip.end_s()), sensors);
            let term = RunTerm {
                file: String::new(),
                mu,
                mu_sigma: 0.02,
                mu_source: "planned",
                speed_m_per_s: None,
                excitation: dip,
                sample_dt: dt,
                samples,
                measured,
                accelerometer: crate::model::Point::Strip,
            };
            let terms = [term];
            let v = runs::evaluate(&terms, &[a, b]);
            let chi =
                |i: usize| -> Option<f64> { Some(runs::residuals(&terms, v[i].as_ref()?).iter().map(|r| r * r).sum()) };
            Some((chi(1)? - chi(0)?).max(0.0))
        }
    }
}

/// Whether the dataset already holds a planned experiment: an FRF with the same response
/// point and condition, a campaign (at the preset's speed: the dataset's campaigns are run at
/// it unless a row states another), a dip-excited run within 0.1 of the planned friction.
fn held(obj: &Objective, plan: &Planned) -> bool {
    let ds = obj.ds;
    match *plan {
        Planned::Frf { output, condition, .. } => {
            let out = Location::parse(output);
            ds.frfs.iter().any(|f| Some(f.output) == out && f.condition == condition)
        }
        Planned::Campaign { creep, .. } => {
            !creep
                && ds
                    .campaigns
                    .iter()
                    .any(|c| c.points.iter().all(|p| p.conditions.iter().all(|(k, _)| k != "speed_m_per_s")))
        }
        Planned::Run { mu, .. } => ds
            .histories
            .iter()
            .any(|h| matches!(h.excitation, Excitation::Dip { .. }) && h.mu.is_some_and(|m| (m - mu).abs() <= 0.1)),
    }
}

/// Score every standard experiment for separating model `a` (taken as true) from `b`.
pub fn recommend(
    obj: &Objective,
    a: (&str, &Model, &[Stated]),
    b: (&str, &Model, &[Stated]),
) -> Option<Recommendation> {
    let (ma, mb) = (adjusted(a.1, a.2).ok()?, adjusted(b.1, b.2).ok()?);
    let mut proposals: Vec<Proposal> = menu()
        .iter()
        .filter_map(|p| {
            let label = match p {
                Planned::Frf { label, .. } | Planned::Campaign { label, .. } | Planned::Run { label, .. } => *label,
            };
            let s = score(obj, &ma, &mb, p)?;
            let already_held = held(obj, p);
            s.is_finite().then(|| Proposal { experiment: label.to_string(), expected_delta_chi2: s, already_held })
        })
        .collect();
    proposals.sort_by(|x, y| y.expected_delta_chi2.total_cmp(&x.expected_delta_chi2));
    Some(Recommendation { final_model: a.0.to_string(), rival: b.0.to_string(), proposals })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(d: f64) -> Recommendation {
        Recommendation {
            final_model: "a".into(),
            rival: "b".into(),
            proposals: vec![Proposal { experiment: "x".into(), expected_delta_chi2: d, already_held: false }],
        }
    }

    #[test]
    fn repeats_reach_the_evidence_bar_or_are_not_offered() {
        assert_eq!(rec(8.3).repeats(), Some(2));
        assert_eq!(rec(0.6).repeats(), Some(17));
        assert_eq!(rec(12.0).repeats(), None);
        assert_eq!(rec(0.2).repeats(), None);
        assert_eq!(rec(0.0).repeats(), None);
        assert!(rec(8.3).text().contains("2 repeats of it would reach 10"));
        assert!(!rec(12.0).text().contains("repeats"));
    }

    #[test]
    fn an_experiment_the_dataset_holds_is_advised_as_more_of_it() {
        let mut r = rec(3.0);
        r.proposals[0].already_held = true;
        assert!(r.text().starts_with("next test: 4 more of x (the dataset holds one already)"), "{}", r.text());
        r.proposals[0].expected_delta_chi2 = 0.1;
        assert!(
            r.text().starts_with("no standard test separates a from b: the best, x, is one the dataset holds"),
            "{}",
            r.text()
        );
    }
}
