//! The model's developed cycle at the campaign's unstable points: what an observed vibration
//! frequency is compared with where the run is collisional.
//!
//! A campaign's frequency column is the vibration seen once the pantograph is unstable (seed
//! 000's rig: a stable 7 Hz collisional vibration, Sect. 2). The objective fits it against the
//! model's flutter mode (the linear onset, [`super::objective`]), which is right for a small
//! cycle near a soft onset; a developed collisional cycle, with contact lost part of each
//! period, need not run at the onset's frequency. This module integrates the model at each
//! observed-unstable point until its cycle has developed and reads the cycle's frequency the
//! way a history's is read ([`super::replay::features`]), so a report can show the observed
//! frequency beside both and say which one the miss is in.
//!
//! Each point runs once (the model is deterministic at a given mu), [`CYCLE_RUN_S`] long from
//! the standard start with a [`CYCLE_KICK_M_PER_S`] kick of the least-stable mode, all points
//! in one batch on the CPU kernel; the cycle is read over the last third.

use serde::Serialize;

use super::dataset::Dataset;
use super::features::FREQUENCY_READING_HZ_S;
use super::objective::{actual_conditions, adjusted, Stated};
use super::replay::{features, with_conditions};
use super::DiagnoseError;
use crate::linear::{self, boundary, Side};
use crate::model::Model;
use crate::sim::history::record_batch;
use crate::sim::{Batch, RunConfig};

/// Length of each cycle run, s: from a 50 mm/s kick the reference model's cycle has its
/// final contact-loss fraction within 2 s at every mu from -0.72 to -1.0 (measured), so the
/// last third (4-6 s) is the developed cycle.
pub const CYCLE_RUN_S: f64 = 6.0;
/// The least-stable mode's kick (largest DOF velocity), m/s: large enough that a cycle does not
/// spend the run growing from noise.
pub const CYCLE_KICK_M_PER_S: f64 = 0.05;
/// Integration step, s (the run protocol's).
const CYCLE_DT: f64 = 1e-4;
/// A cycle is collisional where the contact is lost for more than this fraction of the last third.
pub const COLLISIONAL_LOSS: f64 = 0.01;
/// Where the observed and the model's frequencies differ by more than this many sigmas of the
/// difference of their means, the report says so: 3 sigma, the conventional bar for a
/// discrepancy rather than scatter. The sigma joins the observed mean's (the dataset's
/// frequency scatter over sqrt(n)) and, where a developed cycle is read, that reading's own
/// ([`super::features::FREQUENCY_READING_HZ_S`] over the evaluated window).
pub const FREQUENCY_MISS_SIGMAS: f64 = 3.0;

/// One observed-unstable campaign point with a frequency, and the model's vibration there.
#[derive(Debug, Clone, Serialize)]
pub struct PointCycle {
    pub file: String,
    pub line: usize,
    /// The point's signed friction, and the friction the model ran at (pushed just past the
    /// model's boundary where the model is stable at the point's own).
    pub mu: f64,
    pub model_mu: f64,
    pub observed_hz: f64,
    /// The model's flutter mode (the linear onset's frequency) at `model_mu`.
    pub onset_hz: f64,
    /// The developed cycle's dominant contact-force frequency (NaN: no vibration left).
    pub cycle_hz: f64,
    pub contact_loss_fraction: f64,
    pub collisional: bool,
    /// The run blew up or left the physical range: no cycle read, flagged, the onset shown.
    pub failed: bool,
}

/// The model's vibration against the observed frequencies of one dataset.
#[derive(Debug, Clone, Serialize)]
pub struct CycleCheck {
    pub points: Vec<PointCycle>,
    /// The dataset's frequency scatter, Hz.
    pub sigma_hz: f64,
    /// Means over the points: observed, onset, and the frequency the model shows where it is
    /// run (the cycle's where collisional, else the onset's).
    pub observed_mean_hz: f64,
    pub onset_mean_hz: f64,
    pub model_mean_hz: f64,
    /// (model mean - observed mean) over the difference's sigma ([`FREQUENCY_MISS_SIGMAS`]).
    pub z: f64,
    /// The same for the onset's frequency alone (what the fit's frequency residuals compare).
    pub onset_z: f64,
    pub collisional_points: usize,
}

impl CycleCheck {
    /// Whether the model's frequency misses the observed one beyond [`FREQUENCY_MISS_SIGMAS`].
    pub fn misses(&self) -> bool {
        self.z.abs() > FREQUENCY_MISS_SIGMAS
    }

    /// One sentence for a report.
    pub fn sentence(&self) -> String {
        let n = self.points.len();
        let what = if self.collisional_points == n {
            format!(
                "its developed collisional cycle runs at {:.1} Hz (onset {:.1} Hz)",
                self.model_mean_hz, self.onset_mean_hz
            )
        } else if self.collisional_points == 0 {
            format!("its flutter runs at {:.1} Hz (no contact loss at these points)", self.model_mean_hz)
        } else {
            format!(
                "it vibrates at {:.1} Hz ({} of {n} points collisional, read off the developed cycle; onset {:.1} Hz)",
                self.model_mean_hz, self.collisional_points, self.onset_mean_hz
            )
        };
        let verdict = if self.misses() {
            format!("a miss of {:.1} sigma of the mean, beyond the frequency scatter", self.z.abs())
        } else if self.onset_z.abs() > FREQUENCY_MISS_SIGMAS {
            format!(
                "within the frequency scatter ({:.1} sigma of the mean), where the onset alone misses by {:.1}: the fit's \
                 frequency residuals, taken at the onset, overstate the misfit",
                self.z.abs(),
                self.onset_z.abs()
            )
        } else {
            format!("within the frequency scatter ({:.1} sigma of the mean)", self.z.abs())
        };
        format!(
            "observed vibration {:.1} Hz at {n} unstable campaign point{}; {what}: {verdict}",
            self.observed_mean_hz,
            if n == 1 { "" } else { "s" }
        )
    }
}

/// The vibration of `model` (with `stated` adjustments) at every observed-unstable campaign
/// point of `ds` that gives a frequency; None where no point does.
pub fn check(
    ds: &Dataset,
    model: &Model,
    stated: &[Stated],
    sigma_hz: f64,
) -> Result<Option<CycleCheck>, DiagnoseError> {
    let model = adjusted(model, stated)?;
    let mut points = Vec::new();
    let mut systems = Vec::new();
    for c in &ds.campaigns {
        for p in c.points.iter().filter(|p| p.unstable) {
            let Some(observed_hz) = p.frequency_hz else { continue };
            let at = with_conditions(&model, &actual_conditions(&p.conditions, stated))?;
            let side = if p.mu < 0.0 { Side::Kb } else { Side::Kf };
            // Where the model is stable at the point's friction, it is run just past its own
            // boundary (as the objective takes the flutter mode there); a model stable to 5 has
            // no cycle to show.
            let mu_b = boundary::refined_abs_mu(&at, side, Default::default())?;
            let Some(mu_b) = mu_b else { continue };
            let model_mu = p.mu.signum() * p.mu.abs().max(mu_b + 0.02);
            let m = at.with("mu", model_mu)?;
            let sys = m.system()?;
            let onset_hz = linear::modes(&sys)?.least_stable().frequency_hz();
            systems.push(sys);
            points.push(PointCycle {
                file: ds.relative(&c.file),
                line: p.line,
                mu: p.mu,
                model_mu,
                observed_hz,
                onset_hz,
                cycle_hz: f64::NAN,
                contact_loss_fraction: f64::NAN,
                collisional: false,
                failed: false,
            });
        }
    }
    if points.is_empty() {
        return Ok(None);
    }
    let mut cfg = RunConfig::new(CYCLE_RUN_S, CYCLE_DT);
    cfg.kick_m_per_s = CYCLE_KICK_M_PER_S;
    let batch = Batch::from_systems(&systems, &cfg)?;
    // Samples 1 ms apart: the histories' rate, enough for a 1-40 Hz spectral peak.
    let every = 10;
    let (t, traces) = record_batch(&batch, &cfg, every, None);
    for (p, tr) in points.iter_mut().zip(&traces) {
        if tr.failed {
            p.failed = true;
            continue;
        }
        let f = features(&t, &tr.contact_force_n, &tr.lost, 0.0);
        p.contact_loss_fraction = f.contact_loss_fraction;
        p.collisional = f.contact_loss_fraction > COLLISIONAL_LOSS;
        p.cycle_hz = f.frequency_hz;
    }
    let n = points.len() as f64;
    let mean = |f: &dyn Fn(&PointCycle) -> f64| points.iter().map(f).sum::<f64>() / n;
    let read = |p: &PointCycle| p.collisional && p.cycle_hz.is_finite();
    let shown = |p: &PointCycle| if read(p) { p.cycle_hz } else { p.onset_hz };
    let observed_mean_hz = mean(&|p| p.observed_hz);
    let (model_mean_hz, onset_mean_hz) = (mean(&shown), mean(&|p| p.onset_hz));
    let observed_sigma = sigma_hz / n.sqrt();
    // The share of points whose value is a reading, each good to the reading's resolution.
    let reading = FREQUENCY_READING_HZ_S / (cfg.eval_time()) * points.iter().filter(|p| read(p)).count() as f64 / n;
    Ok(Some(CycleCheck {
        sigma_hz,
        observed_mean_hz,
        onset_mean_hz,
        model_mean_hz,
        z: (model_mean_hz - observed_mean_hz) / observed_sigma.hypot(reading),
        onset_z: (onset_mean_hz - observed_mean_hz) / observed_sigma,
        collisional_points: points.iter().filter(|p| p.collisional).count(),
        points,
    }))
}
