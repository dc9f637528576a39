//! The dataset's time histories as the objective fits them: each measured run replayed by the
//! model under the run's own conditions, as a small ensemble on the batched integrator, and
//! read through the same [`features`] as the measurement.
//!
//! A run is replayed from its steady sliding state at its speed (`speed_m_per_s`, else the
//! model's) with the excitation it states ([`Excitation`]: a wire dip, a release, or the
//! standard protocol's modal kick when nothing is stated). Its friction is the one the dataset
//! states for it (`mu`, `mu_sigma`), else the one its joint forces give before any onset
//! ([`super::mu`], 1-sigma 0.5 % + 0.005), else the model's |mu| with the run's direction.
//!
//! Collisional vibration is not differentiable in the parameters (a contact-loss fraction is a
//! count of samples; the impact sequence is partly chaotic), so no feature is read off one
//! trajectory: every model is run as an ensemble of [`MEMBERS`] runs at the run's friction
//! plus fixed quantiles of its uncertainty (the same nodes for every parameter vector: common
//! random numbers), and a feature's model value is the ensemble mean, its scatter the
//! ensemble's standard deviation, which joins the measurement's in the residual (the measured
//! run is one draw from such an ensemble). All members of all runs of all models asked for at
//! once go into one batch ([`crate::sim::history::record_batch`], the CPU SIMD kernel in f64),
//! which is how a fit's Jacobian is evaluated too (central secants, `diagnosis`).

use serde::Serialize;

use super::dataset::{Dataset, Direction, Excitation, History};
use super::features::{self, Measured, Record, Sensors};
use super::DiagnoseError;
use crate::model::{Model, Point};
use crate::sim::batch::pad;
use crate::sim::history::{record_batch, AccelRows};
use crate::sim::{Batch, BatchBuilder, RunConfig};

/// Standard-normal quantiles of the ensemble members (the midpoints of five equal-probability
/// bins): the run's friction is `mu + z sigma_mu` for each.
pub const MEMBERS: [f64; 5] = [-1.2816, -0.5244, 0.0, 0.5244, 1.2816];
/// Largest integration step of a replay, s (the run protocol's).
pub const MODEL_DT: f64 = 1e-4;
/// Residual of a feature the model's runs cannot give at all (no vibration to read a frequency
/// of, a transient that died before the measured span): a clear miss, not an infinite one.
pub const MISSING_FEATURE_RESIDUAL: f64 = 3.0;

/// One measured run as fitted.
#[derive(Debug, Clone, Serialize)]
pub struct RunTerm {
    pub file: String,
    pub mu: f64,
    pub mu_sigma: f64,
    pub mu_source: &'static str,
    pub speed_m_per_s: Option<f64>,
    pub excitation: Excitation,
    /// Sampling interval of the record, s, and its sample count after the first.
    pub sample_dt: f64,
    pub samples: usize,
    pub measured: Vec<Measured>,
    /// Where the run's accelerometers sit (the strip unless the dataset says otherwise).
    pub accelerometer: Point,
}

impl RunTerm {
    /// Integration steps per record sample.
    fn substeps(&self) -> u32 {
        (self.sample_dt / MODEL_DT - 1e-9).ceil().max(1.0) as u32
    }

    fn config(&self) -> RunConfig {
        let m = self.substeps();
        let dt = self.sample_dt / m as f64;
        let mut cfg = RunConfig::new(self.samples as f64 * self.sample_dt, dt);
        cfg.steps = self.samples as u32 * m;
        cfg.eval_begin_step = cfg.steps - cfg.steps / 3;
        cfg.kick_m_per_s = if self.excitation == Excitation::Standard { cfg.kick_m_per_s } else { 0.0 };
        cfg
    }
}

/// A run's friction, its 1-sigma uncertainty and where it came from: stated in
/// `dataset.toml` (with `mu_sigma`, else `mu_noise`), else estimated from its joint forces,
/// else the model's |mu| with the run's direction.
pub fn friction_of(h: &History, model: &Model, mu_noise: f64) -> (f64, f64, &'static str) {
    let sign = match h.direction {
        Some(Direction::KB) => -1.0,
        Some(Direction::KF) => 1.0,
        None => model.params.get("mu").signum(),
    };
    if let Some(mu) = h.mu {
        return (mu, h.mu_sigma.unwrap_or(mu_noise), "stated in dataset.toml");
    }
    match super::mu::estimate(h) {
        Some(Ok(e)) if e.representative.is_finite() && e.representative != 0.0 => {
            (e.representative, 0.005 + 0.005 * e.representative.abs(), "estimated from the joint forces (mu-estimate)")
        }
        _ => (sign * model.params.get("mu").abs(), mu_noise, "the model's |mu| with the run's direction"),
    }
}

/// Whether a history is long and fine enough to read features from (the diagnosis skips it
/// otherwise, and says why; a replay refuses it).
pub fn readable(h: &History) -> Result<(), String> {
    let n = h.t_s.len();
    let dt = h.dt();
    if n < MIN_HISTORY_SAMPLES || dt.is_nan() || dt <= 0.0 {
        return Err(format!(
            "{n} samples: too short to read features from (expected at least {MIN_HISTORY_SAMPLES} samples over {} \
             to 60 s)",
            crate::sim::MIN_RUN_S
        ));
    }
    let length = (n - 1) as f64 * dt;
    if !(crate::sim::MIN_RUN_S..=60.0).contains(&length) {
        return Err(format!("{length:.2} s long: runs of {} to 60 s are fitted", crate::sim::MIN_RUN_S));
    }
    if dt > 0.01 {
        return Err(format!("sampled every {dt} s: expected at least 100 Hz to read a vibration"));
    }
    Ok(())
}

/// Fewest samples a history's features are read from.
pub const MIN_HISTORY_SAMPLES: usize = 64;

/// Why a history is not fitted (too short, no signal a feature reads), or its term.
pub fn term(h: &History, model: &Model, sensors: Sensors, mu_noise: f64) -> Result<RunTerm, String> {
    readable(h)?;
    let dt = h.dt();
    let t: Vec<f64> = h.t_s[1..].iter().map(|x| x - h.t_s[0]).collect();
    let lost: Option<Vec<bool>> = match (&h.contact_loss, &h.contact_force_n) {
        (Some(l), _) => Some(l[1..].iter().map(|v| *v > 0.5).collect()),
        (None, Some(f)) => Some(f[1..].iter().map(|v| *v <= 0.0).collect()),
        _ => None,
    };
    let joint = h.joint_forces_n.as_ref().map(|(x, z)| (&x[1..], &z[1..]));
    fn tail(x: &Option<Vec<f64>>) -> Option<&[f64]> {
        x.as_ref().map(|v| &v[1..])
    }
    let rec = Record {
        t_s: &t,
        force_n: tail(&h.contact_force_n),
        lost: lost.as_deref(),
        joint,
        accel_z: tail(&h.accel_z_m_per_s2),
        accel_x: tail(&h.accel_x_m_per_s2),
    };
    let excitation_end = (h.excitation != Excitation::Standard).then(|| h.excitation.end_s());
    let measured = features::measure(&rec, excitation_end, sensors);
    if measured.is_empty() {
        return Err(
            "no feature to read (expected a contact force, contact-loss, joint-force or acceleration signal)".into()
        );
    }
    let (mu, mu_sigma, mu_source) = friction_of(h, model, mu_noise);
    Ok(RunTerm {
        file: h.file.clone(),
        mu,
        mu_sigma,
        mu_source,
        speed_m_per_s: h.speed_m_per_s,
        excitation: h.excitation,
        sample_dt: dt,
        samples: h.t_s.len() - 1,
        measured,
        accelerometer: h.accelerometer,
    })
}

/// One run of `model` under stated conditions, recorded every `sample_dt` for `samples`
/// samples (after t = 0) the way a replay records it: what `synth` measures. Returns the
/// sample times and the trace (with accelerations).
#[allow(clippy::too_many_arguments)]
pub fn record_run(
    model: &Model,
    mu: f64,
    speed_m_per_s: Option<f64>,
    excitation: Excitation,
    sample_dt: f64,
    samples: usize,
    accelerometer: Point,
) -> Result<(Vec<f64>, crate::sim::history::Trace), DiagnoseError> {
    let t = RunTerm {
        file: String::new(),
        mu,
        mu_sigma: 0.0,
        mu_source: "",
        speed_m_per_s,
        excitation,
        sample_dt,
        samples,
        measured: Vec::new(),
        accelerometer,
    };
    let mut m = model.with("mu", mu)?;
    if let Some(v) = speed_m_per_s {
        m = m.with("speed_m_per_s", v)?;
    }
    let cfg = t.config();
    let sys = m.system()?;
    let rows = [point_rows(&sys, accelerometer)];
    let mut b = Batch::from_systems(&[sys], &cfg)?;
    excite(&mut b, &excitation);
    let (times, mut traces) = record_batch(&b, &cfg, t.substeps(), Some(&rows));
    Ok((times, traces.pop().expect("one variant")))
}

/// The terms of every history of `ds` that can be fitted, and why the others are not.
pub fn terms(ds: &Dataset, sensors: Sensors, mu_noise: f64) -> (Vec<RunTerm>, Vec<(String, String)>) {
    let (mut ok, mut skipped) = (Vec::new(), Vec::new());
    for h in &ds.histories {
        match term(h, &ds.preset, sensors, mu_noise) {
            Ok(t) => ok.push(t),
            Err(why) => skipped.push((h.file.clone(), why)),
        }
    }
    (ok, skipped)
}

/// A feature's model value: ensemble mean and standard deviation (NaN mean: no member gives it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ModelValue {
    pub mean: f64,
    pub sd: f64,
}

/// The padded (horizontal, vertical) rows of an accelerometer at `point` of `sys`.
fn point_rows(sys: &crate::model::System, point: Point) -> AccelRows {
    let (x, z) = sys.point_rows(point);
    [pad(x), pad(z)]
}

/// The member systems of one model for one term.
fn member_systems(model: &Model, t: &RunTerm) -> Result<Vec<crate::model::System>, DiagnoseError> {
    let mut m = model.clone();
    if let Some(v) = t.speed_m_per_s {
        m = m.with("speed_m_per_s", v)?;
    }
    MEMBERS
        .iter()
        .map(|z| {
            let mu = t.mu.signum() * (t.mu.abs() + z * t.mu_sigma * t.mu.signum()).max(0.01);
            Ok(m.with("mu", mu)?.system()?)
        })
        .collect()
}

/// The model values of every term's features for each of `models` (None for a model whose
/// runs cannot start: no sliding state, a step too large for its fastest mode). All members of
/// all terms and models sharing a run configuration run as one batch.
pub fn evaluate(terms: &[RunTerm], models: &[&Model]) -> Vec<Option<Vec<Vec<ModelValue>>>> {
    let mut out: Vec<Option<Vec<Vec<ModelValue>>>> = vec![Some(vec![Vec::new(); terms.len()]); models.len()];
    // Terms grouped by run configuration: (steps, dt bits) -> term indices.
    let mut groups: Vec<(RunConfig, u32, Vec<usize>)> = Vec::new();
    for (i, t) in terms.iter().enumerate() {
        let cfg = t.config();
        match groups
            .iter_mut()
            .find(|g| g.0.steps == cfg.steps && g.0.dt == cfg.dt && g.0.kick_m_per_s == cfg.kick_m_per_s)
        {
            Some(g) => {
                g.1 = gcd(g.1, t.substeps());
                g.2.push(i);
            }
            None => groups.push((cfg, t.substeps(), vec![i])),
        }
    }
    for (cfg, every, idx) in &groups {
        // (model, term) of each block of MEMBERS variants, in batch order.
        let mut order = Vec::new();
        let mut rows: Vec<AccelRows> = Vec::new();
        let mut builder = BatchBuilder::default();
        for (mi, model) in models.iter().enumerate() {
            if out[mi].is_none() {
                continue;
            }
            let mut pieces = Vec::new();
            let mut ok = true;
            for &ti in idx {
                let systems = member_systems(model, &terms[ti]).ok();
                let built = systems.and_then(|s| {
                    let r: Vec<AccelRows> = s.iter().map(|x| point_rows(x, terms[ti].accelerometer)).collect();
                    Some((Batch::from_systems(&s, cfg).ok()?, r))
                });
                match built {
                    Some((mut b, r)) => {
                        excite(&mut b, &terms[ti].excitation);
                        pieces.push((ti, b, r));
                    }
                    None => ok = false,
                }
            }
            if !ok {
                out[mi] = None;
                continue;
            }
            for (ti, b, r) in pieces {
                builder.append(b);
                rows.extend(r);
                order.push((mi, ti));
            }
        }
        if order.is_empty() {
            continue;
        }
        let batch = builder.finish();
        let accel = idx.iter().any(|&ti| terms[ti].measured.iter().any(|m| features::needs_accelerations(m.kind)));
        let (times, traces) = record_batch(&batch, cfg, *every, accel.then_some(&rows[..]));
        for (slot, &(mi, ti)) in order.iter().enumerate() {
            let t = &terms[ti];
            let stride = (t.substeps() / every) as usize;
            let mut values: Vec<Vec<f64>> = vec![Vec::new(); t.measured.len()];
            let mut failed = false;
            for k in 0..MEMBERS.len() {
                let tr = &traces[slot * MEMBERS.len() + k];
                failed |= tr.failed;
                let pick = |x: &[f64]| -> Vec<f64> { x.iter().skip(stride - 1).step_by(stride).copied().collect() };
                let ts = pick(&times);
                let fc = pick(&tr.contact_force_n);
                let lost: Vec<bool> = tr.lost.iter().skip(stride - 1).step_by(stride).copied().collect();
                let (fx, fz) = (pick(&tr.joint_fx_n), pick(&tr.joint_fz_n));
                let (az, ax) = (pick(&tr.accel_z_m_per_s2), pick(&tr.accel_x_m_per_s2));
                let rec = Record {
                    t_s: &ts,
                    force_n: Some(&fc),
                    lost: Some(&lost),
                    joint: Some((&fx, &fz)),
                    accel_z: accel.then_some(&az[..]),
                    accel_x: accel.then_some(&ax[..]),
                };
                for (v, m) in values.iter_mut().zip(&t.measured) {
                    v.push(features::model_value(&rec, m));
                }
            }
            if failed {
                out[mi] = None;
                continue;
            }
            if let Some(o) = out[mi].as_mut() {
                o[ti] = values
                    .iter()
                    .map(|v| {
                        let ok: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
                        let n = ok.len() as f64;
                        let mean = if ok.is_empty() { f64::NAN } else { ok.iter().sum::<f64>() / n };
                        let sd = if ok.len() > 1 {
                            (ok.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
                        } else {
                            0.0
                        };
                        ModelValue { mean, sd }
                    })
                    .collect();
            }
        }
    }
    out
}

/// Weighted residuals of the terms' features against `values` (from [`evaluate`]).
pub fn residuals(terms: &[RunTerm], values: &[Vec<ModelValue>]) -> Vec<f64> {
    let mut r = Vec::new();
    for (t, vals) in terms.iter().zip(values) {
        for (m, v) in t.measured.iter().zip(vals) {
            r.push(if v.mean.is_finite() {
                (v.mean - m.value) / m.sigma.hypot(v.sd)
            } else {
                MISSING_FEATURE_RESIDUAL
            });
        }
    }
    r
}

/// The stated excitation applied to every variant of a term's batch.
fn excite(b: &mut Batch, e: &Excitation) {
    match *e {
        Excitation::Standard => {}
        Excitation::Dip { at_s, depth_mm, duration_s } => {
            for v in &mut b.variants {
                v.dip_depth = depth_mm * 1e-3;
                v.dip_t0 = at_s;
                v.dip_w = std::f64::consts::TAU / duration_s;
            }
        }
        Excitation::Release { velocity_mm_per_s } => {
            // An impulse J at the contact point moves the DOFs by qd = J M^-1 G^T; it is sized
            // so the strip moves at the stated velocity (G qd = v).
            let systems = b.systems.clone();
            for v in &mut b.variants {
                let s = &systems[v.sys as usize];
                let gm: f64 = s.g.iter().zip(&s.mg).map(|(a, b)| a * b).sum();
                let j = velocity_mm_per_s * 1e-3 / gm;
                v.q0 = [0.0; crate::sim::MAX_DOF];
                v.qd0 = std::array::from_fn(|i| j * s.mg[i]);
            }
        }
    }
}

fn gcd(a: u32, b: u32) -> u32 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}
