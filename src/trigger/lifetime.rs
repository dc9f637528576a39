//! How long a collisional cycle lives near its extinction, where one run cannot say.
//!
//! Near the edge of the hysteresis band the collisional cycle is a chaotic transient: started
//! on it, a run may fall back to sliding after 2 s or outlive a minute, so one `criticality`
//! check draws once from a broad lifetime distribution and its extinction moves with the step.
//! Here `N` starts taken on the attractor are held at one mu together (one block of lanes), each
//! lifetime is the time of its last contact loss, and a cycle counts as **sustained** at mu
//! when all `N` survive the hold `T` (the limit is stated with its `N` and `T`). Scanning mu
//! from inside the band outward gives the survival curve and the sustained limit; the scan at
//! half the step says how robust that limit is.

use anyhow::Result;
use serde::Serialize;

use crate::model::Model;
use crate::sim::kernel::run_block;
use crate::sim::{Batch, RunConfig, MAX_DOF};

type Vec8 = [f64; MAX_DOF];

/// A run whose last contact loss is at least this close to the hold's end is still in the
/// cycle: the cycles here lose contact every period (about 0.1 s).
pub const ALIVE_WITHIN_S: f64 = 0.5;

#[derive(Debug, Clone, Copy, Serialize)]
pub struct LifetimeOptions {
    /// Starts on the attractor (N).
    pub starts: usize,
    /// Hold (T, s) and step (s).
    pub hold_s: f64,
    pub dt_s: f64,
    /// Spacing of the starts along the source run (s): incommensurate with the cycle's period.
    pub spacing_s: f64,
}

impl Default for LifetimeOptions {
    fn default() -> Self {
        LifetimeOptions { starts: 8, hold_s: 60.0, dt_s: 2e-4, spacing_s: 0.173 }
    }
}

/// The lifetimes at one mu.
#[derive(Debug, Clone, Serialize)]
pub struct Lifetimes {
    pub mu: f64,
    /// Time of each start's last contact loss (s); `hold_s` where it was still in the cycle.
    pub lifetimes_s: Vec<f64>,
    pub survived: usize,
    /// Median lifetime (s); `hold_s` where at least half survived (a lower bound then).
    pub median_s: f64,
    /// Each start's state at the hold's end (absolute q, q').
    #[serde(skip)]
    pub end_states: Vec<(Vec8, Vec8)>,
}

impl Lifetimes {
    pub fn sustained(&self) -> bool {
        self.survived == self.lifetimes_s.len()
    }

    /// Share of the starts still in the cycle at `t` (s): the survival curve.
    pub fn surviving_at(&self, t: f64) -> f64 {
        self.lifetimes_s.iter().filter(|&&l| l >= t).count() as f64 / self.lifetimes_s.len() as f64
    }
}

/// Blocks of 8 lanes of `model` at `mu`, each from its absolute state (q, q'), for `cfg`;
/// `observe(start, t, y, q, q')` at every step's end, `start` indexing `starts`.
pub(super) fn run_from(
    model: &Model,
    mu: f64,
    starts: &[(Vec8, Vec8)],
    cfg: &RunConfig,
    mut observe: impl FnMut(usize, f64, f64, &Vec8, &Vec8),
) -> Result<()> {
    const L: usize = 8;
    let sys = model.with("mu", mu)?.system()?;
    let batch = Batch::from_systems(std::slice::from_ref(&sys), cfg)?;
    for (c, chunk) in starts.chunks(L).enumerate() {
        let vars: Vec<_> = (0..L)
            .map(|l| {
                let (q, qd) = chunk[l.min(chunk.len() - 1)];
                let mut v = batch.variants[0].clone();
                for i in 0..MAX_DOF {
                    v.q0[i] = q[i] - v.q_static[i];
                    v.qd0[i] = qd[i];
                }
                v
            })
            .collect();
        let refs: [&_; L] = std::array::from_fn(|l| &vars[l]);
        let q_static = batch.variants[0].q_static;
        let acc = run_block::<f64, L>(&[&batch.systems[0]; L], &refs, cfg, |step, _, _, x, s| {
            let t = (step + 1) as f64 * cfg.dt;
            for l in 0..chunk.len() {
                let q: Vec8 = std::array::from_fn(|i| x.q[i][l] + q_static[i]);
                let qd: Vec8 = std::array::from_fn(|i| x.qd[i][l]);
                observe(c * L + l, t, s.y[l], &q, &qd);
            }
        });
        if let Some(l) = (0..chunk.len()).find(|&l| acc[l].status != 0) {
            anyhow::bail!("a run at mu = {mu} blew up (start {})", c * L + l);
        }
    }
    Ok(())
}

/// `n` states on the attractor at `mu_source`, reached from `from` (absolute q, q'): the run
/// settles for `settle_s`, then a state is taken every `spacing_s`.
pub fn starts_on_cycle(
    model: &Model,
    mu_source: f64,
    from: (Vec8, Vec8),
    settle_s: f64,
    opts: &LifetimeOptions,
) -> Result<Vec<(Vec8, Vec8)>> {
    let mut cfg = RunConfig::new(settle_s + opts.spacing_s * opts.starts as f64, opts.dt_s);
    cfg.kick_m_per_s = 0.0;
    let every = (opts.spacing_s / opts.dt_s).round().max(1.0) as usize;
    let settle = (settle_s / opts.dt_s).round() as usize;
    let mut out = Vec::with_capacity(opts.starts);
    let mut k = 0usize;
    run_from(model, mu_source, &[from], &cfg, |_, _, _, q, qd| {
        k += 1;
        if k > settle && (k - settle).is_multiple_of(every) && out.len() < opts.starts {
            out.push((*q, *qd));
        }
    })?;
    anyhow::ensure!(out.len() == opts.starts, "the source run gave {} of {} starts", out.len(), opts.starts);
    Ok(out)
}

/// Hold every start at `mu` for `opts.hold_s`.
pub fn lifetimes(model: &Model, mu: f64, starts: &[(Vec8, Vec8)], opts: &LifetimeOptions) -> Result<Lifetimes> {
    anyhow::ensure!(!starts.is_empty(), "no starts");
    let mut cfg = RunConfig::new(opts.hold_s, opts.dt_s);
    cfg.kick_m_per_s = 0.0;
    let mut last = vec![0.0f64; starts.len()];
    let mut end_states = vec![([0.0; MAX_DOF], [0.0; MAX_DOF]); starts.len()];
    let mut bad = false;
    run_from(model, mu, starts, &cfg, |k, t, y, q, qd| {
        if y <= 0.0 {
            last[k] = t;
        }
        if !q[0].is_finite() {
            bad = true;
        }
        end_states[k] = (*q, *qd);
    })?;
    anyhow::ensure!(!bad, "a run at mu = {mu} blew up");
    let t_end = cfg.t_end();
    let lifetimes_s: Vec<f64> = last.iter().map(|&t| if t >= t_end - ALIVE_WITHIN_S { t_end } else { t }).collect();
    let survived = lifetimes_s.iter().filter(|&&t| t >= t_end).count();
    let mut sorted = lifetimes_s.clone();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    let median_s = if n % 2 == 1 { sorted[n / 2] } else { 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]) };
    Ok(Lifetimes { mu, lifetimes_s, survived, median_s, end_states })
}

/// The survival scan from `mu_in` (inside the band) toward `mu_out` in `steps` equal steps,
/// the way a slow ramp walks, with `N` walkers: the starts at each mu are taken on the cycle
/// the previous mu sustained (from a surviving start's end state), so each hold begins on the
/// attractor next door. The sustained limit is the last mu (from `mu_in`) at which all starts
/// survive, `None` where not even `mu_in` sustains them; the scan stops where none survive.
#[derive(Debug, Clone, Serialize)]
pub struct SurvivalScan {
    pub options: LifetimeOptions,
    pub points: Vec<Lifetimes>,
    pub sustained_limit: Option<f64>,
}

pub fn survival_scan(
    model: &Model,
    from: (Vec8, Vec8),
    mu_in: f64,
    mu_out: f64,
    steps: usize,
    opts: &LifetimeOptions,
) -> Result<SurvivalScan> {
    let mut points: Vec<Lifetimes> = Vec::with_capacity(steps + 1);
    let mut sustained_limit = None;
    let mut broken = false;
    let mut source = (mu_in, from, SETTLE_S);
    for k in 0..=steps {
        let mu = mu_in + (mu_out - mu_in) * k as f64 / steps.max(1) as f64;
        let starts = starts_on_cycle(model, source.0, source.1, source.2, opts)?;
        let l = lifetimes(model, mu, &starts, opts)?;
        if !broken && l.sustained() {
            sustained_limit = Some(mu);
        } else {
            broken = true;
        }
        let survivor = l.lifetimes_s.iter().position(|&t| t >= opts.hold_s - 1e-9).map(|i| l.end_states[i]);
        points.push(l);
        match survivor {
            Some(s) => source = (mu, s, 0.0),
            None => break,
        }
    }
    Ok(SurvivalScan { options: *opts, points, sustained_limit })
}

/// How long the first source run settles onto the attractor (s).
pub const SETTLE_S: f64 = 5.0;
