//! Criticality of the flutter onset at a boundary point: is there a band inside the linearly
//! stable side where a finite disturbance keeps a persistent cycle (subcritical onset,
//! hysteresis), and does the limit cycle grow from zero past the boundary (soft) or jump to a
//! finite collisional cycle (hard)?
//!
//! Evidence is a staircase ramp of mu through the boundary and back: `steps` values from
//! `mu_b (1 - width)` to `mu_b (1 + width)` and down again, each held for `segment_s`, the state
//! carried from one hold to the next (re-expressed about the new sliding state). Each hold
//! re-adds the protocol's 1 mm/s least-stable-mode disturbance (a rig's ever-present small
//! disturbances), so the way up is not delayed by a state decayed to rounding level; on a cycle
//! it is negligible. A hold is *in the cycle* when its last third has contact loss (the
//! classifier's collisional limit cycle). Onset: the first hold in the cycle on the way up;
//! extinction: the last one on the way down. A hold in the cycle on the linearly stable side is
//! checked by holding it `verify_s` longer: only a cycle that persists there counts as
//! subcritical, not a slowly decaying transient, and only where the linear decay over that check
//! would be at least e^-3 (growth <= -3 / verify_s); closer to mu_b no run can tell the two.
//!
//! The ramp lags: near the boundary the growth (and decay) is slow, so the onset is seen later
//! than mu_b by about the mu at which the growth over one hold reaches contact loss; the report
//! gives the linear growth rate at onset and extinction so the lag can be judged.

use anyhow::Result;
use serde::Serialize;

use super::lifetime::{survival_scan, LifetimeOptions, SurvivalScan};
use crate::bifurcation::{hopf_point, HopfKind, HopfPoint};
use crate::model::Model;
use crate::progress::Progress;
use crate::sim::kernel::run_block;
use crate::sim::{classify, Batch, Class, Outcome, RunConfig, MAX_DOF};

#[derive(Debug, Clone, Copy, Serialize)]
pub struct RampOptions {
    /// Half-width of the ramp as a fraction of |mu_b|.
    pub width: f64,
    /// Holds on the way up (the same on the way down).
    pub steps: usize,
    /// Length of each hold (s) and the step (s).
    pub segment_s: f64,
    pub dt_s: f64,
    /// Length of the check of a hold in the cycle on the stable side (s).
    pub verify_s: f64,
    /// Widen the ramp along [`WIDTH_LADDER`] and keep the widest hysteresis band found: a
    /// collisional branch that appears only far past mu_b is reached only by a wide ramp (issue
    /// 31: gamma = 0.3 is hysteretic at width 0.3-0.8, soft at 0.15).
    pub adapt: bool,
    /// Also hold `N` starts on the attractor at each mu of the way down, at the step and half
    /// of it (`lifetime`): the sustained limit of the collisional cycle and how robust it is.
    pub lifetimes: Option<LifetimeOptions>,
}

impl Default for RampOptions {
    fn default() -> Self {
        RampOptions { width: 0.15, steps: 31, segment_s: 3.0, dt_s: 2e-4, verify_s: 20.0, adapt: true, lifetimes: None }
    }
}

/// The ramp half-widths an adaptive ramp tries past its own (fractions of |mu_b|).
pub const WIDTH_LADDER: [f64; 3] = [0.3, 0.5, 0.8];

/// Narrowest ramp (a fraction of the boundary's mu): the boundary itself moves by more than 1 %
/// with the step (issue 31's -2.318 / -2.292 at dt = 2e-4 / 1e-4), so a narrower ramp shows
/// the step, not the onset; 1e-300 ran 31 holds at one mu.
pub const MIN_RAMP_WIDTH: f64 = 0.01;

impl RampOptions {
    pub fn check(&self) -> Result<(), String> {
        if !(self.width >= MIN_RAMP_WIDTH && self.width < 1.0 && (3..=400).contains(&self.steps)) {
            return Err(format!(
                "ramp width {} and {} steps: expected {MIN_RAMP_WIDTH} <= width < 1 and 3..=400 steps",
                crate::io::num(self.width),
                self.steps
            ));
        }
        crate::sim::check_run(self.segment_s, self.dt_s).map_err(|e| format!("ramp hold: {e}"))?;
        crate::sim::check_run(self.verify_s, self.dt_s).map_err(|e| format!("ramp check: {e}"))?;
        if let Some(l) = &self.lifetimes {
            if !(1..=64).contains(&l.starts) {
                return Err(format!("--starts {}: expected 1 to 64 starts on the attractor", l.starts));
            }
            crate::sim::check_run(l.hold_s, 0.5 * self.dt_s).map_err(|e| format!("lifetime hold: {e}"))?;
            if l.hold_s < 2.0 * super::lifetime::ALIVE_WITHIN_S {
                return Err(format!(
                    "--lifetime-s {}: expected at least {} s (a start counts as alive when it loses contact within its last {} s)",
                    crate::io::num(l.hold_s),
                    2.0 * super::lifetime::ALIVE_WITHIN_S,
                    super::lifetime::ALIVE_WITHIN_S
                ));
            }
        }
        Ok(())
    }
}

/// One hold of the ramp.
#[derive(Debug, Clone, Serialize)]
pub struct Hold {
    pub up: bool,
    pub mu: f64,
    /// Linear growth rate at this mu (1/s).
    pub linear_re: f64,
    pub class: Class,
    pub contact_loss_fraction: f64,
    pub largest_gap_m: f64,
    pub peak_contact_force_n: f64,
}

/// What the ramp shows at one boundary point. The kind is read from the way down, where the
/// state follows the attracting cycle (the way up lags: growth near mu_b is too slow to reach
/// contact loss within a hold).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Onset {
    /// A persistent cycle on the linearly stable side: subcritical, with hysteresis.
    Subcritical,
    /// The cycle keeps a finite size down to the boundary and vanishes there at once.
    Hard,
    /// The cycle shrinks to zero size (largest gap and contact loss) at the boundary.
    Soft,
    /// No cycle within the ramp.
    NoCycle,
}

impl Onset {
    pub fn key(self) -> &'static str {
        match self {
            Onset::Subcritical => "subcritical",
            Onset::Hard => "hard",
            Onset::Soft => "soft",
            Onset::NoCycle => "no_cycle",
        }
    }
}

/// A cycle whose largest gap at extinction is below this share of the ramp's largest gap has
/// shrunk to zero at the boundary (soft).
pub const SOFT_GAP_SHARE: f64 = 0.1;

#[derive(Debug, Clone, Serialize)]
pub struct Criticality {
    pub mu_b: f64,
    pub onset: Onset,
    pub onset_mu: Option<f64>,
    pub extinction_mu: Option<f64>,
    /// Extinction verified by a long hold (the cycle persists there).
    pub extinction_verified: bool,
    pub loss_at_onset: f64,
    /// The cycle at extinction (way down): contact-loss fraction and largest gap (m), and the
    /// largest gap of the whole ramp.
    pub loss_at_extinction: f64,
    pub gap_at_extinction_m: f64,
    pub largest_gap_m: f64,
    pub growth_at_onset: f64,
    pub growth_at_extinction: f64,
    pub holds: Vec<Hold>,
    /// The Hopf point's normal form at `mu_b` (first Lyapunov coefficient of the smooth
    /// sliding field), or why it has none.
    pub hopf: Option<HopfPoint>,
    pub hopf_error: Option<String>,
    /// Spacing of the ramp's holds in mu.
    pub step_mu: f64,
    /// The ramp's half-width, and every width an adaptive ramp tried with what it found.
    pub width: f64,
    pub widths_tried: Vec<WidthTried>,
    /// The extinction is the ramp's last hold on the stable side: the band reaches beyond the
    /// widest ramp tried.
    pub beyond_ramp: bool,
    /// The survival scans of the way down (at the step and half of it), where asked for.
    pub band: Option<Band>,
    /// The state at the top of the ramp (absolute q, q'): on the attractor there.
    #[serde(skip)]
    pub top_state: Option<(Vec8, Vec8)>,
}

#[derive(Debug, Clone, Serialize)]
pub struct WidthTried {
    pub width: f64,
    pub onset: Onset,
    pub extinction_mu: Option<f64>,
}

/// Where the collisional cycle is sustained on the way down, from lifetime statistics at the
/// ramp's step and at half of it.
#[derive(Debug, Clone, Serialize)]
pub struct Band {
    pub scans: Vec<(f64, SurvivalScan)>,
    /// The sustained limit at the finer step, and its change from the coarser (halving dt).
    pub sustained_limit: Option<f64>,
    pub dt_change: Option<f64>,
    /// The scans' step in mu (the ramp's).
    pub step_mu: f64,
}

impl Band {
    pub fn text(&self) -> String {
        let o = &self.scans[0].1.options;
        let lim = |v: Option<f64>| v.map_or("none".to_string(), |m| format!("{m:.4}"));
        let mut t = format!(
            "sustained (all {} starts live {} s) down to mu = {} at dt = {} s",
            o.starts,
            o.hold_s,
            lim(self.sustained_limit),
            self.scans.last().map_or(0.0, |s| s.0)
        );
        if let Some(d) = self.dt_change {
            t += &format!(
                ", {} at dt = {} s (halving dt moves it by {:.4}; the scan's step is {:.4})",
                lim(self.scans[0].1.sustained_limit),
                self.scans[0].0,
                d,
                self.step_mu
            );
        }
        // The first mu past the limit: how the cycle dies there.
        if let Some(p) = self.scans.last().and_then(|s| s.1.points.iter().find(|p| !p.sustained())) {
            t += &format!(
                "; at mu = {:.4} {} of {} survive, median lifetime {:.1} s",
                p.mu,
                p.survived,
                p.lifetimes_s.len(),
                p.median_s
            );
        }
        t
    }
}

/// What the adaptive ramp tried and kept, and whether the band reaches past it.
pub fn width_lines(c: &Criticality) -> Vec<String> {
    let mut out = Vec::new();
    if c.widths_tried.len() > 1 {
        let tried: Vec<String> = c
            .widths_tried
            .iter()
            .map(|w| {
                format!(
                    "{} {}{}",
                    w.width,
                    w.onset.key(),
                    w.extinction_mu.map_or(String::new(), |e| format!(" (to mu {e:.4})"))
                )
            })
            .collect();
        out.push(format!("ramp widths tried: {}; kept {}", tried.join(", "), c.width));
    }
    if c.beyond_ramp {
        out.push(format!(
            "the cycle persists to the ramp's stable end (mu {:.4}): the band reaches beyond the widest ramp tried",
            c.mu_b * (1.0 - c.width)
        ));
    }
    if let Some(b) = &c.band {
        out.push(format!("lifetimes: {}", b.text()));
    }
    out
}

/// How the Hopf point's l1 and the ramp's verdict compare at one boundary point: a key for
/// tables (`agree`, `disagree`, `no_cycle`, `degenerate`, `forced`, `none`) and the reading in words.
pub fn hopf_reading(c: &Criticality) -> (&'static str, String) {
    let Some(h) = &c.hopf else {
        return ("none", format!("no normal form: {}", c.hopf_error.as_deref().unwrap_or("-")));
    };
    let band = format!(
        "its cycle opens the contact within |mu - mu_b| < {} ({} of the ramp's {}-wide steps)",
        crate::io::num_short(h.smooth_band_mu),
        crate::io::num_short(h.smooth_band_mu / c.step_mu),
        crate::io::num_short(c.step_mu)
    );
    let l1 = format!("l1 = {} ({})", crate::io::num_short(h.l1), h.kind.key());
    if h.wire_amplitude_m != 0.0 {
        return (
            "forced",
            format!(
                "{l1} is of the unforced field: the {} mm wire profile forces the sliding state, which is then a \
                 periodic response, not an equilibrium with a Hopf point",
                crate::io::num_short(h.wire_amplitude_m * 1e3)
            ),
        );
    }
    match (c.onset, h.kind) {
        (Onset::NoCycle, _) => ("no_cycle", format!("{l1}; no cycle in the ramp to compare it with")),
        (_, HopfKind::Degenerate) => ("degenerate", format!("{l1}: the cubic term does not decide the onset")),
        (Onset::Soft, HopfKind::Supercritical) => {
            ("agree", format!("{l1} and the ramp's soft onset agree: a cycle grows from zero at mu_b; {band}"))
        }
        (Onset::Subcritical | Onset::Hard, HopfKind::Subcritical) => {
            ("agree", format!("{l1} and the ramp's jump agree: the onset is not from a small cycle; {band}"))
        }
        (Onset::Subcritical, HopfKind::Supercritical) => (
            "disagree",
            format!(
                "{l1}: the Hopf point itself is soft, but {band}; the cycle that persists on the stable side \
                 is a separate collisional branch the ramp jumps to, not the Hopf cycle"
            ),
        ),
        (Onset::Hard, HopfKind::Supercritical) => (
            "disagree",
            format!("{l1}: the Hopf point itself is soft, but {band}; the finite cycle at mu_b is the collisional one"),
        ),
        (Onset::Soft, HopfKind::Subcritical) => (
            "disagree",
            format!("{l1} implies a jump, but {band}: past that the contact loss bounds the cycle, softly"),
        ),
    }
}

type Vec8 = [f64; MAX_DOF];

/// One hold at `mu` from an absolute state (or the protocol start); the outcome and the final
/// absolute state.
fn hold(model: &Model, mu: f64, from: Option<(Vec8, Vec8)>, cfg: &RunConfig) -> Result<(Outcome, f64, (Vec8, Vec8))> {
    let m = model.with("mu", mu)?;
    let sys = m.system()?;
    let linear_re = crate::linear::modes::max_growth_rate(&sys)?;
    let batch = Batch::from_systems(std::slice::from_ref(&sys), cfg)?;
    let mut v = batch.variants[0].clone();
    if let Some((q_abs, qd)) = from {
        for i in 0..MAX_DOF {
            v.q0[i] += q_abs[i] - v.q_static[i];
            v.qd0[i] += qd[i];
        }
    }
    let mut last = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
    let acc = run_block::<f64, 1>(&[&batch.systems[0]], &[&v], cfg, |_, _, _, x, _| {
        for i in 0..MAX_DOF {
            last.0[i] = x.q[i][0];
            last.1[i] = x.qd[i][0];
        }
    });
    for i in 0..MAX_DOF {
        last.0[i] += v.q_static[i];
    }
    Ok((classify(&acc[0], cfg), linear_re, last))
}

/// Ramp mu through the boundary `mu_b` of `model` and back: at `opts.width`, and where
/// `opts.adapt`, at the wider widths of [`WIDTH_LADDER`] too (the same step in mu), keeping
/// the ramp with the widest hysteresis band (else the first); with `opts.lifetimes`, the
/// survival scans of the way down.
pub fn ramp(model: &Model, mu_b: f64, opts: &RampOptions) -> Result<Criticality> {
    ramp_adaptive(model, mu_b, opts, &crate::progress::Silent)
}

fn ramp_adaptive(model: &Model, mu_b: f64, opts: &RampOptions, progress: &dyn Progress) -> Result<Criticality> {
    let mut widths = vec![opts.width];
    if opts.adapt {
        widths.extend(WIDTH_LADDER.iter().copied().filter(|&w| w > opts.width));
    }
    let mut best: Option<Criticality> = None;
    let mut tried = Vec::new();
    for &w in &widths {
        // The same step in mu as the first ramp.
        let steps = ((opts.steps - 1) as f64 * w / opts.width).round() as usize + 1;
        let o = RampOptions { width: w, steps: steps.min(400), ..*opts };
        let c = ramp_told(model, mu_b, &o, progress)?;
        tried.push(WidthTried { width: w, onset: c.onset, extinction_mu: c.extinction_mu });
        let band = |c: &Criticality| match (c.onset, c.extinction_mu) {
            (Onset::Subcritical, Some(e)) => (e - c.mu_b).abs(),
            _ => 0.0,
        };
        if best.as_ref().is_none_or(|b| band(&c) > band(b)) {
            best = Some(c);
        }
    }
    let mut c = best.expect("one width at least");
    c.widths_tried = tried;
    if let Some(lo) = &opts.lifetimes {
        c.band = band_of(model, &c, opts, lo, progress)?;
    }
    Ok(c)
}

/// The survival scans of `c`'s way down at `opts.dt_s` and half of it, from the state at the
/// top of the ramp, where the ramp found a cycle on the way down.
fn band_of(
    model: &Model,
    c: &Criticality,
    opts: &RampOptions,
    lo: &LifetimeOptions,
    progress: &dyn Progress,
) -> Result<Option<Band>> {
    let (Some(top), Some(_)) = (c.top_state, c.extinction_mu) else { return Ok(None) };
    let mu_top = c.mu_b * (1.0 + c.width);
    let mu_bottom = c.mu_b * (1.0 - c.width);
    let steps = ((mu_top - mu_bottom).abs() / c.step_mu).round() as usize;
    let mut scans = Vec::new();
    for dt in [opts.dt_s, 0.5 * opts.dt_s] {
        progress
            .begin(&format!("lifetimes of {} starts, {} s holds, dt = {dt} s, down the ramp", lo.starts, lo.hold_s), 0);
        let o = LifetimeOptions { dt_s: dt, ..*lo };
        scans.push((dt, survival_scan(model, top, mu_top, mu_bottom, steps, &o)?));
    }
    let coarse = scans[0].1.sustained_limit;
    let fine = scans[1].1.sustained_limit;
    let dt_change = match (coarse, fine) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    Ok(Some(Band { scans, sustained_limit: fine, dt_change, step_mu: c.step_mu }))
}

/// [`ramp`], telling `progress` of every hold (the way up and down, then the verification).
fn ramp_told(model: &Model, mu_b: f64, opts: &RampOptions, progress: &dyn Progress) -> Result<Criticality> {
    opts.check().map_err(crate::InputError)?;
    let cfg = RunConfig::new(opts.segment_s, opts.dt_s);
    let n = opts.steps;
    let (hopf, hopf_error) = match hopf_point(model, mu_b) {
        Ok(h) => (Some(h), None),
        Err(e) => (None, Some(e.to_string())),
    };
    let up: Vec<f64> =
        (0..n).map(|i| mu_b * (1.0 - opts.width + 2.0 * opts.width * i as f64 / (n - 1) as f64)).collect();
    let path: Vec<(bool, f64)> =
        up.iter().map(|&m| (true, m)).chain(up.iter().rev().skip(1).map(|&m| (false, m))).collect();
    let mut state = None;
    let mut holds = Vec::with_capacity(path.len());
    let mut starts = Vec::with_capacity(path.len());
    progress.begin(&format!("holds of {} s up and down the ramp", opts.segment_s), path.len() as u64);
    for &(is_up, mu) in &path {
        starts.push(state);
        let (o, linear_re, end) = hold(model, mu, state, &cfg)?;
        progress.advance(1);
        if o.class == Class::NonFinite {
            anyhow::bail!("the ramp blew up at mu = {mu}");
        }
        holds.push(Hold {
            up: is_up,
            mu,
            linear_re,
            class: o.class,
            contact_loss_fraction: o.contact_loss_fraction,
            largest_gap_m: o.largest_gap_m,
            peak_contact_force_n: o.peak_contact_force_n,
        });
        state = Some(end);
    }
    let in_cycle = |h: &Hold| h.class == Class::CollisionalLimitCycle;
    let onset = holds.iter().position(|h| h.up && in_cycle(h));
    // Extinction: the last hold in the cycle on the way down, before the first one out of it.
    let down_from = n - 1;
    let mut extinction = None;
    for (k, h) in holds.iter().enumerate().skip(down_from) {
        if in_cycle(h) {
            extinction = Some(k);
        } else if extinction.is_some() {
            break;
        }
    }
    // On the stable side, keep only an extinction whose cycle persists through a long hold. A
    // hold counts as stable only where a linear transient would decay by e^-3 over the check:
    // nearer mu_b no run can tell a persistent cycle from a slowly decaying one.
    let stable_re = -3.0 / opts.verify_s;
    let mut verified = false;
    let long = RunConfig::new(opts.verify_s, opts.dt_s);
    progress.begin(&format!("verifying the cycle on the stable side ({} s holds)", opts.verify_s), 0);
    while let Some(k) = extinction {
        if holds[k].linear_re > stable_re {
            break;
        }
        let (o, _, _) = hold(model, holds[k].mu, starts[k], &long)?;
        if o.class == Class::CollisionalLimitCycle {
            verified = true;
            break;
        }
        // A decaying transient: step back toward the boundary.
        extinction = if k > down_from && in_cycle(&holds[k - 1]) { Some(k - 1) } else { None };
    }
    let loss_at_onset = onset.map_or(f64::NAN, |k| holds[k].contact_loss_fraction);
    let largest_gap_m = holds.iter().map(|h| h.largest_gap_m).fold(0.0, f64::max);
    let gap_at_extinction_m = extinction.map_or(f64::NAN, |k| holds[k].largest_gap_m);
    let beyond_ramp = extinction == Some(holds.len() - 1);
    // The kind is read from the way down (the way up may lag and never reach the cycle).
    let kind = match extinction {
        None => Onset::NoCycle,
        Some(k) if holds[k].linear_re <= stable_re && verified => Onset::Subcritical,
        Some(_) if gap_at_extinction_m < SOFT_GAP_SHARE * largest_gap_m => Onset::Soft,
        Some(_) => Onset::Hard,
    };
    Ok(Criticality {
        mu_b,
        onset: kind,
        onset_mu: onset.map(|k| holds[k].mu),
        extinction_mu: extinction.map(|k| holds[k].mu),
        extinction_verified: verified,
        loss_at_onset,
        loss_at_extinction: extinction.map_or(f64::NAN, |k| holds[k].contact_loss_fraction),
        gap_at_extinction_m,
        largest_gap_m,
        growth_at_onset: onset.map_or(f64::NAN, |k| holds[k].linear_re),
        growth_at_extinction: extinction.map_or(f64::NAN, |k| holds[k].linear_re),
        holds,
        hopf,
        hopf_error,
        step_mu: 2.0 * opts.width * mu_b.abs() / (n - 1) as f64,
        width: opts.width,
        widths_tried: Vec::new(),
        beyond_ramp,
        band: None,
        top_state: starts.get(n).copied().flatten(),
    })
}

/// What a criticality run wrote and found.
#[derive(Debug)]
pub struct CriticalityRun {
    pub files: Vec<String>,
    pub summary: Vec<String>,
    pub meta: serde_json::Value,
}

fn ramp_rows(t: &mut crate::io::Csv, point: usize, c: &Criticality) {
    use crate::io::Cell;
    for h in &c.holds {
        t.row(&[
            Cell::I(point as i64),
            Cell::S(if h.up { "up" } else { "down" }.into()),
            Cell::F(h.mu),
            Cell::F(h.linear_re),
            Cell::S(h.class.key().into()),
            Cell::F(h.contact_loss_fraction),
            Cell::F(h.largest_gap_m * 1e3),
            Cell::F(h.peak_contact_force_n),
        ]);
    }
}

const RAMP_HEADER: [&str; 8] = [
    "point",
    "direction",
    "mu",
    "linear_re_max_per_s",
    "class",
    "contact_loss_fraction",
    "largest_gap_mm",
    "peak_contact_force_n",
];

fn describe(c: &Criticality) -> String {
    let f = |v: Option<f64>| v.map_or("-".to_string(), |m| format!("{m:.4}"));
    format!(
        "mu_b {:.4}: {} onset; up: cycle from mu {} (loss {:.2}, growth {:.2} 1/s); down: to mu {} (growth {:.2} 1/s, loss {:.3}, largest gap {:.4} of {:.4} mm{})",
        c.mu_b,
        c.onset.key(),
        f(c.onset_mu),
        c.loss_at_onset,
        c.growth_at_onset,
        f(c.extinction_mu),
        c.growth_at_extinction,
        c.loss_at_extinction,
        c.gap_at_extinction_m * 1e3,
        c.largest_gap_m * 1e3,
        if c.extinction_verified { ", persists in a long hold" } else { "" }
    )
}

/// The ramp of one design across its boundary on `side`; `criticality.csv`, `ramp.csv`,
/// `criticality.png`, `criticality.json` in `out`.
pub fn write_design(
    model: &Model,
    label: &str,
    side: crate::linear::Side,
    opts: &RampOptions,
    out: &std::path::Path,
    progress: &dyn Progress,
) -> Result<CriticalityRun> {
    use crate::io::{write_atomic, write_json, Csv, OutputSet};
    use crate::render::{render_png, Figure, Panel, Series, BLUE, GREY, RED};
    opts.check().map_err(crate::InputError)?;
    let t0 = std::time::Instant::now();
    let b =
        crate::linear::boundary(model, side, crate::linear::BoundaryOptions { tolerance: 1e-8, ..Default::default() })?;
    let Some(mu_b) = b.mu() else {
        return Err(crate::InputError(format!(
            "{label}: no {} boundary to ramp across (within |mu| <= 3)",
            side.label()
        ))
        .into());
    };
    let c = ramp_adaptive(model, mu_b, opts, progress)?;
    progress.begin("writing", 0);
    let set = OutputSet::begin(out)?;
    let dir = set.dir();
    let mut t = Csv::new(&RAMP_HEADER);
    ramp_rows(&mut t, 0, &c);
    t.write(&dir.join("ramp.csv"))?;
    // What the verdict is read from: the largest gap of each hold (soft: it shrinks to under
    // SOFT_GAP_SHARE of the ramp's largest at the extinction), a marker at every hold, both ways.
    let pts = |up: bool| -> Vec<(f64, f64)> {
        c.holds.iter().filter(|h| h.up == up).map(|h| (h.mu, h.largest_gap_m * 1e3)).collect()
    };
    let top = c.holds.iter().map(|h| h.largest_gap_m * 1e3).fold(0.01, f64::max) * 1.15;
    let soft_line = SOFT_GAP_SHARE * c.largest_gap_m * 1e3;
    let (lo_mu, hi_mu) =
        c.holds.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), h| (a.min(h.mu), b.max(h.mu)));
    let fig = Figure {
        title: format!("{label} — largest contact gap through a slow μ ramp ({} s holds)", opts.segment_s),
        width: 900,
        height: 520,
        panels: vec![Panel {
            title: describe(&c),
            x_label: "μ [-]".into(),
            y_label: "largest gap [mm] (last third of each hold)".into(),
            series: vec![
                // Up wide under down narrow, discs inside rings: where the ways coincide (no
                // hysteresis) both stay visible.
                Series { label: Some("ramp up".into()), points: pts(true), color: RED, width: 5 },
                Series {
                    label: Some("ramp down (the verdict's way)".into()),
                    points: pts(false),
                    color: BLUE,
                    width: 2,
                },
                Series {
                    label: Some("linear boundary μ_b".into()),
                    points: vec![(mu_b, 0.0), (mu_b, top)],
                    color: GREY,
                    width: 2,
                },
                Series {
                    label: Some(format!("soft below {:.0} % of the largest gap", 100.0 * SOFT_GAP_SHARE)),
                    points: vec![(lo_mu, soft_line), (hi_mu, soft_line)],
                    color: crate::render::PALETTE[7],
                    width: 1,
                },
            ],
            dots: vec![
                crate::render::Dots {
                    label: None,
                    points: pts(true),
                    color: RED,
                    style: crate::render::DotStyle::Filled,
                },
                crate::render::Dots {
                    label: None,
                    points: pts(false),
                    color: BLUE,
                    style: crate::render::DotStyle::Ring,
                },
            ],
            y_range: Some((0.0, top)),
            ..Default::default()
        }],
    };
    write_atomic(&dir.join("criticality.png"), &render_png(&fig)?)?;
    let mut files =
        vec!["ramp.csv".to_string(), "criticality.png".into(), "criticality.json".into(), "index.html".into()];
    if c.band.is_some() {
        files.push("lifetimes.csv".into());
    }
    let meta = serde_json::json!({
        "pantoscope_version": crate::VERSION,
        "design": label,
        "provenance": crate::io::Provenance::new("criticality", model),
        "side": side.label(),
        "ramp": opts,
        "result": { "mu_b": c.mu_b, "onset": c.onset, "onset_mu": c.onset_mu, "extinction_mu": c.extinction_mu,
                    "extinction_verified": c.extinction_verified, "loss_at_onset": c.loss_at_onset,
                    "loss_at_extinction": c.loss_at_extinction, "gap_at_extinction_mm": c.gap_at_extinction_m * 1e3,
                    "largest_gap_mm": c.largest_gap_m * 1e3,
                    "growth_at_onset_per_s": c.growth_at_onset, "growth_at_extinction_per_s": c.growth_at_extinction,
                    "hopf": c.hopf, "hopf_error": c.hopf_error, "hopf_vs_ramp": hopf_reading(&c).0,
                    "hopf_reading": hopf_reading(&c).1, "width": c.width, "widths_tried": c.widths_tried,
                    "beyond_ramp": c.beyond_ramp, "band": c.band },
        "seconds": t0.elapsed().as_secs_f64(),
        "files": files,
    });
    write_json(&dir.join("criticality.json"), &meta)?;
    let mut summary = vec![format!("{label}: {}", describe(&c)), format!("Hopf point: {}", hopf_reading(&c).1)];
    summary.extend(width_lines(&c));
    if let Some(b) = &c.band {
        let mut t = Csv::new(&["dt_s", "mu", "start", "lifetime_s", "hold_s"]);
        for (dt, scan) in &b.scans {
            for p in &scan.points {
                for (k, l) in p.lifetimes_s.iter().enumerate() {
                    use crate::io::Cell;
                    t.row(&[Cell::F(*dt), Cell::F(p.mu), Cell::I(k as i64), Cell::F(*l), Cell::F(scan.options.hold_s)]);
                }
            }
        }
        t.write(&dir.join("lifetimes.csv"))?;
    }
    crate::render::viewer::write_folder_page(dir, &format!("criticality of {label}"), summary.clone())?;
    set.commit()?;
    progress.end();
    Ok(CriticalityRun { files, summary, meta })
}

/// Ramps at up to `points` points of every linear boundary polyline of a 2-axis sweep whose
/// first axis is mu; `boundary.csv` (the atlas' columns plus the onset at ramped points),
/// `ramp.csv`, `criticality.png`, `criticality.json`.
pub fn write_sweep(
    sweep: &crate::atlas::Sweep,
    points: usize,
    opts: &RampOptions,
    out: &std::path::Path,
    progress: &dyn Progress,
) -> Result<CriticalityRun> {
    use crate::io::{write_atomic, write_json, Cell, Csv, OutputSet};
    use crate::render::{render_png, Figure, Panel, Series, BLUE, PALETTE, RED};
    use rayon::prelude::*;
    opts.check().map_err(crate::InputError)?;
    if sweep.axes.len() != 2 || sweep.axes[0].param != "mu" || points == 0 {
        return Err(crate::InputError(format!(
            "{}: criticality ramps mu: a 2-axis sweep with mu as its first axis, and --points >= 1",
            sweep.origin
        ))
        .into());
    }
    let t0 = std::time::Instant::now();
    let mut lin = sweep.clone();
    lin.run.nonlinear = false;
    lin.run.refine = None;
    progress.begin("linear analysis of the sweep", lin.cells() as u64);
    let mut seen = 0;
    let (cells, _) = crate::atlas::friction::run(&lin, None, crate::atlas::Shard::WHOLE, |done, _| {
        progress.advance(done.saturating_sub(seen) as u64);
        seen = done;
    })?;
    let curves: Vec<_> =
        crate::atlas::boundary::curves(&lin, &cells).into_iter().filter(|c| c.kind == "linear").collect();
    // Evenly spread points of each polyline.
    let mut jobs = Vec::new();
    for (ci, c) in curves.iter().enumerate() {
        let n = c.points.len();
        let pick: Vec<usize> = if n <= points {
            (0..n).collect()
        } else {
            (0..points).map(|i| i * (n - 1) / (points - 1).max(1)).collect()
        };
        for j in pick {
            jobs.push((ci, j));
        }
    }
    let y_key = sweep.axes[1].param.clone();
    progress.begin("ramps at points of the linear boundary", jobs.len() as u64);
    let results: Vec<Result<Criticality>> = jobs
        .par_iter()
        .map(|&(ci, j)| {
            let (mu_b, y) = curves[ci].points[j];
            let m = sweep.base.with(&y_key, y)?;
            let r = ramp(&m, mu_b, opts);
            progress.advance(1);
            r
        })
        .collect();
    progress.begin("writing", 0);
    // A point whose ramp fails (blows up) is reported with its error; the others stand.
    let mut found = std::collections::HashMap::new();
    let mut failed = Vec::new();
    for (job, r) in jobs.iter().zip(results) {
        match r {
            Ok(c) => {
                found.insert(*job, c);
            }
            Err(e) => failed.push((*job, format!("{e:#}"))),
        }
    }
    let set = OutputSet::begin(out)?;
    let dir = set.dir();
    let mut header: Vec<String> = ["kind", "branch", "polyline", "point"].map(String::from).to_vec();
    header.extend(sweep.axes.iter().map(|a| a.param.clone()));
    header.extend(
        [
            "frequency_hz",
            "onset",
            "onset_mu",
            "extinction_mu",
            "extinction_verified",
            "loss_at_extinction",
            "gap_at_extinction_mm",
            "l1",
            "hopf_kind",
            "smooth_band_mu",
            "hopf_vs_ramp",
            "ramp_width",
            "beyond_ramp",
            "sustained_limit_mu",
        ]
        .map(String::from),
    );
    let mut b = Csv::new(&header.iter().map(String::as_str).collect::<Vec<_>>());
    let mut ramps = Csv::new(&RAMP_HEADER);
    let mut k = 0usize;
    let opt = |v: Option<f64>| Cell::F(v.unwrap_or(f64::NAN));
    for (ci, c) in curves.iter().enumerate() {
        for (j, (p, f)) in c.points.iter().zip(&c.frequency_hz).enumerate() {
            let mut row = vec![Cell::S(c.kind.into()), Cell::S(c.branch.into()), Cell::I(ci as i64), Cell::I(j as i64)];
            row.extend([Cell::F(p.0), Cell::F(p.1), Cell::F(*f)]);
            match found.get(&(ci, j)) {
                Some(r) => {
                    row.extend([
                        Cell::S(r.onset.key().into()),
                        opt(r.onset_mu),
                        opt(r.extinction_mu),
                        Cell::S(r.extinction_verified.to_string()),
                        Cell::F(r.loss_at_extinction),
                        Cell::F(r.gap_at_extinction_m * 1e3),
                        Cell::F(r.hopf.as_ref().map_or(f64::NAN, |h| h.l1)),
                        Cell::S(r.hopf.as_ref().map_or("", |h| h.kind.key()).into()),
                        Cell::F(r.hopf.as_ref().map_or(f64::NAN, |h| h.smooth_band_mu)),
                        Cell::S(hopf_reading(r).0.into()),
                        Cell::F(r.width),
                        Cell::S(r.beyond_ramp.to_string()),
                        Cell::F(r.band.as_ref().and_then(|b| b.sustained_limit).unwrap_or(f64::NAN)),
                    ]);
                    ramp_rows(&mut ramps, k, r);
                    k += 1;
                }
                None => row.extend([
                    Cell::S(
                        failed
                            .iter()
                            .find(|(at, _)| *at == (ci, j))
                            .map_or(String::new(), |(_, e)| format!("failed: {e}")),
                    ),
                    Cell::F(f64::NAN),
                    Cell::F(f64::NAN),
                    Cell::S(String::new()),
                    Cell::F(f64::NAN),
                    Cell::F(f64::NAN),
                    Cell::F(f64::NAN),
                    Cell::S(String::new()),
                    Cell::F(f64::NAN),
                    Cell::S(String::new()),
                    Cell::F(f64::NAN),
                    Cell::S(String::new()),
                    Cell::F(f64::NAN),
                ]),
            }
            b.row(&row);
        }
    }
    b.write(&dir.join("boundary.csv"))?;
    ramps.write(&dir.join("ramp.csv"))?;
    // The second axis against mu (mu on x, as in every other figure): the linear boundary, the
    // onset and the extinction, and the hysteresis band where a cycle outlives the linear
    // boundary (subcritical: from the extinction to mu_b) shaded at each ramped point.
    let mut series = Vec::new();
    let mut band_named = false;
    for (ci, c) in curves.iter().enumerate() {
        let first = ci == 0;
        for j in 0..c.points.len() {
            let Some(r) = found.get(&(ci, j)).filter(|r| r.onset == Onset::Subcritical) else { continue };
            let Some(ext) = r.extinction_mu else { continue };
            series.insert(
                0,
                Series {
                    label: (!band_named).then(|| "hysteresis band (cycle persists past μ_b)".into()),
                    points: vec![(ext, c.points[j].1), (r.mu_b, c.points[j].1)],
                    color: plotters::style::RGBColor(250, 190, 190),
                    width: 9,
                },
            );
            band_named = true;
        }
        series.push(Series {
            label: first.then(|| "linear boundary".into()),
            points: c.points.iter().map(|p| (p.0, p.1)).collect(),
            color: PALETTE[7],
            width: 2,
        });
        let ramped: Vec<&Criticality> = (0..c.points.len()).filter_map(|j| found.get(&(ci, j))).collect();
        let at = |f: &dyn Fn(&Criticality) -> Option<f64>| -> Vec<(f64, f64)> {
            (0..c.points.len())
                .filter_map(|j| found.get(&(ci, j)).and_then(|r| f(r).map(|m| (m, c.points[j].1))))
                .collect()
        };
        if !ramped.is_empty() {
            series.push(Series {
                label: first.then(|| "onset (ramp up)".into()),
                points: at(&|r| r.onset_mu),
                color: RED,
                width: 2,
            });
            series.push(Series {
                label: first.then(|| "extinction (ramp down)".into()),
                points: at(&|r| r.extinction_mu),
                color: BLUE,
                width: 2,
            });
        }
    }
    let counts = |o: Onset| found.values().filter(|r| r.onset == o).count();
    let tally = format!(
        "{} points ramped{}: {} subcritical, {} hard, {} soft, {} without a cycle",
        found.len() + failed.len(),
        if failed.is_empty() { String::new() } else { format!(" ({} failed)", failed.len()) },
        counts(Onset::Subcritical),
        counts(Onset::Hard),
        counts(Onset::Soft),
        counts(Onset::NoCycle)
    );
    let fig = Figure {
        title: format!(
            "{} — onset and extinction of flutter along the boundary ({} s holds)",
            sweep.base.name, opts.segment_s
        ),
        width: 900,
        height: 560,
        panels: vec![Panel {
            title: tally.clone(),
            x_label: sweep.axes[0].label(),
            y_label: sweep.axes[1].label(),
            y_log: sweep.axes[1].spacing == crate::atlas::spec::Spacing::Log,
            series,
            ..Default::default()
        }],
    };
    write_atomic(&dir.join("criticality.png"), &render_png(&fig)?)?;
    // The linear heatmap with the boundary drawn by onset kind: each polyline point takes the
    // kind of the nearest ramped point along its polyline; dashed where subcritical.
    let mut styled = Vec::new();
    for (ci, c) in curves.iter().enumerate() {
        let ramped: Vec<usize> = (0..c.points.len()).filter(|j| found.contains_key(&(ci, *j))).collect();
        if ramped.is_empty() || c.points.len() < 2 {
            continue;
        }
        let subcritical = |j: usize| {
            let r = ramped.iter().min_by_key(|&&k| k.abs_diff(j)).expect("non-empty");
            found[&(ci, *r)].onset == Onset::Subcritical
        };
        let mut seg = vec![c.points[0]];
        let mut dashed = subcritical(0);
        for j in 1..c.points.len() {
            seg.push(c.points[j]);
            let d = subcritical(j);
            if d != dashed || j + 1 == c.points.len() {
                styled.push((std::mem::replace(&mut seg, vec![c.points[j]]), dashed));
                dashed = d;
            }
        }
    }
    let (ax, ay) = (&sweep.axes[0], &sweep.axes[1]);
    let ny = ay.values.len();
    let panel = crate::render::heatmap::Heatmap {
        title: tally.clone(),
        x: ax.values.clone(),
        y: ay.values.clone(),
        x_log: ax.spacing == crate::atlas::spec::Spacing::Log,
        y_log: ay.spacing == crate::atlas::spec::Spacing::Log,
        x_label: ax.label(),
        y_label: ay.label(),
        values: (0..ny).map(|iy| (0..ax.values.len()).map(|ix| cells[ix * ny + iy].linear_re).collect()).collect(),
        labels: Vec::new(),
        notes: Vec::new(),
        vlines: Vec::new(),
        points: Vec::new(),
        curves: styled,
    };
    let png = crate::render::heatmap::render_heatmaps_with(
        &format!("{} — linear Re(λ)max, boundary by onset kind", sweep.base.name),
        &[panel],
        1,
        &crate::render::heatmap::Scale::two_sided(cells.iter().map(|c| c.linear_re), 20.0, "Re(λ)max [1/s]"),
        (820, 640),
        ("onset soft or hard", "onset subcritical"),
    )?;
    write_atomic(&dir.join("onset.png"), &png)?;
    let files = vec![
        "boundary.csv".to_string(),
        "ramp.csv".into(),
        "criticality.png".into(),
        "onset.png".into(),
        "criticality.json".into(),
        "index.html".into(),
    ];
    let meta = serde_json::json!({
        "pantoscope_version": crate::VERSION,
        "sweep": { "name": sweep.name, "origin": sweep.origin, "spec": sweep.to_toml() },
        "provenance": crate::io::Provenance::new("criticality", &sweep.base),
        "ramp": opts,
        "points_ramped": found.len() + failed.len(),
        "points_failed": failed.iter().map(|((c, j), e)| serde_json::json!({"polyline": c, "point": j, "error": e})).collect::<Vec<_>>(),
        "onsets": { "subcritical": counts(Onset::Subcritical), "hard": counts(Onset::Hard), "soft": counts(Onset::Soft), "no_cycle": counts(Onset::NoCycle) },
        "seconds": t0.elapsed().as_secs_f64(),
        "files": files,
    });
    write_json(&dir.join("criticality.json"), &meta)?;
    crate::render::viewer::write_folder_page(
        dir,
        &format!("criticality along the boundaries of {}", sweep.name),
        vec![tally.clone()],
    )?;
    set.commit()?;
    progress.end();
    Ok(CriticalityRun { files, summary: vec![tally], meta })
}

/// What `ramps` ramps of `model` under `opts` will take, `parallel` of them at a time (the
/// sweep form ramps its points in parallel): integration steps and the expected time at the
/// serial f64 rate of this model's own hold, measured now.
pub fn plan(model: &Model, opts: &RampOptions, ramps: usize, parallel: usize) -> Result<crate::resources::Plan> {
    use crate::resources::{Estimate, Plan};
    // Every width tried, at the same step in mu; the lifetime scans down the widest ramp at
    // the step and half of it (at most every hold of the way down).
    let widths: Vec<f64> = std::iter::once(opts.width)
        .chain(WIDTH_LADDER.iter().copied().filter(|&w| opts.adapt && w > opts.width))
        .collect();
    let holds_of = |w: f64| 2.0 * ((opts.steps - 1) as f64 * w / opts.width + 1.0).min(400.0);
    let mut per_ramp: f64 = widths.iter().map(|&w| (holds_of(w) * opts.segment_s + opts.verify_s) / opts.dt_s).sum();
    if let Some(l) = &opts.lifetimes {
        let widest = widths.iter().copied().fold(0.0, f64::max);
        per_ramp += holds_of(widest) * l.starts as f64 * l.hold_s * 3.0 / opts.dt_s;
    }
    let mu = model.params.get("mu");
    let steps_per_s = crate::atlas::measure_rate(1 << 20, |steps| {
        let cfg = RunConfig::new(steps as f64 * opts.dt_s, opts.dt_s);
        hold(model, mu, None, &cfg)?;
        Ok(cfg.steps as usize)
    })?;
    let lanes = parallel.clamp(1, rayon::current_num_threads()) as f64;
    let total = per_ramp * ramps as f64;
    Ok(Plan {
        estimate: Estimate {
            what: format!("criticality, {ramps} ramp(s) of {} holds each way at {} width(s)", opts.steps, widths.len()),
            bytes: ramps as f64 * (2 * opts.steps) as f64 * 4096.0,
            variant_steps: total,
        },
        seconds: total / (steps_per_s * lanes),
        basis: format!(
            "{} steps a ramp at {} steps/s (f64, one core), {lanes} at a time, measured on this design just now",
            crate::io::sig4(per_ramp),
            crate::io::sig4(steps_per_s)
        ),
    })
}
