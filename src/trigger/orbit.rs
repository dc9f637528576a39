//! Periodic orbits of the nonlinear model (contact loss and all) by shooting, and their
//! Floquet multipliers.
//!
//! The unknowns are a state `x0` on the orbit and its period `T`; the equations are
//! `phi_T(x0) = x0` and the phase condition `f(x_ref) . (x0 - x_ref) = 0` (the orbit may slide
//! along itself). Newton's Jacobian is the monodromy matrix `M = d phi_T / d x0`, from the
//! batched integrator itself: the run from `x0` and two runs per state component (perturbed up
//! and down, central differences) go through the kernel together, in blocks of lanes, at the step `T / N`. At convergence the
//! eigenvalues of `M` are the Floquet multipliers: one is 1 (the flow along the orbit), the
//! orbit is stable when all others lie inside the unit circle.
//!
//! Accuracy: the kernel locates each contact switch by 12 bisections of its step, so the flow
//! map is exact only to about `v dt / 4096` per switch; the perturbations are sized well above
//! that (a thousandth of each component's swing) and the residual is read against it. Where
//! Newton does not converge the attractor is not a periodic orbit here (a chaotic transient
//! near the extinction of the collisional branch): `lifetime` is the tool there.

use anyhow::Result;
use nalgebra::{DMatrix, DVector};
use num_complex::Complex64 as C64;
use serde::Serialize;

use super::lifetime::run_from;
use crate::model::Model;
use crate::sim::{Batch, RunConfig, MAX_DOF};

type Vec8 = [f64; MAX_DOF];

#[derive(Debug, Clone, Copy, Serialize)]
pub struct OrbitOptions {
    /// Largest step (s): the step is `T / N` with the smallest `N` that keeps it below this.
    pub dt_s: f64,
    /// Settling run from the protocol's start before the first guess (s).
    pub settle_s: f64,
    /// Convergence: the scaled residual `|phi_T(x0) - x0|` below this and the Newton step below
    /// its square root (the switch location limits the residual to about 1e-6 of the swing).
    pub tolerance: f64,
    pub max_iterations: usize,
    /// Perturbation of each component, a share of its swing along the orbit.
    pub perturbation: f64,
}

impl Default for OrbitOptions {
    fn default() -> Self {
        OrbitOptions { dt_s: 1e-4, settle_s: 6.0, tolerance: 2e-6, max_iterations: 30, perturbation: 1e-3 }
    }
}

/// A converged periodic orbit.
#[derive(Debug, Clone, Serialize)]
pub struct Orbit {
    pub mu: f64,
    pub period_s: f64,
    pub frequency_hz: f64,
    /// A state on it (absolute q, q'), the orbit's start.
    #[serde(skip)]
    pub state: (Vec8, Vec8),
    /// Floquet multipliers, largest modulus first, as (re, im); and the trivial one (nearest
    /// 1) apart.
    pub multipliers: Vec<(f64, f64)>,
    pub trivial_multiplier: (f64, f64),
    /// Largest modulus of the non-trivial multipliers: below 1, stable.
    pub largest_multiplier: f64,
    pub stable: bool,
    pub iterations: usize,
    /// Scaled residual at convergence.
    pub residual: f64,
    /// Over one period: the share of time out of contact and the largest gap (m).
    pub contact_loss_fraction: f64,
    pub largest_gap_m: f64,
}

/// Flow of each start over `steps` steps of `dt`: the end states (`steps` and the states one
/// step before and after for the first start, for the field there).
struct Flow {
    ends: Vec<DVector<f64>>,
    before: DVector<f64>,
    after: DVector<f64>,
    loss_steps: usize,
    gap: f64,
}

fn pack(q: &Vec8, qd: &Vec8, n: usize) -> DVector<f64> {
    DVector::from_iterator(2 * n, q[..n].iter().chain(&qd[..n]).copied())
}

fn unpack(x: &DVector<f64>, n: usize) -> (Vec8, Vec8) {
    let mut q = [0.0; MAX_DOF];
    let mut qd = [0.0; MAX_DOF];
    for i in 0..n {
        q[i] = x[i];
        qd[i] = x[n + i];
    }
    (q, qd)
}

fn flow(model: &Model, mu: f64, starts: &[DVector<f64>], n: usize, steps: usize, dt: f64) -> Result<Flow> {
    let mut cfg = RunConfig::new((steps + 1) as f64 * dt, dt);
    cfg.kick_m_per_s = 0.0;
    let s: Vec<(Vec8, Vec8)> = starts.iter().map(|x| unpack(x, n)).collect();
    let mut ends = vec![DVector::zeros(2 * n); starts.len()];
    let mut before = DVector::zeros(2 * n);
    let mut after = DVector::zeros(2 * n);
    let (mut loss_steps, mut gap) = (0usize, 0.0f64);
    let mut k = vec![0usize; starts.len()];
    run_from(model, mu, &s, &cfg, |i, _, y, q, qd| {
        k[i] += 1;
        let step = k[i];
        if step == steps {
            ends[i] = pack(q, qd, n);
        }
        if i == 0 {
            if step == steps - 1 {
                before = pack(q, qd, n);
            } else if step == steps + 1 {
                after = pack(q, qd, n);
            }
            if step <= steps && y <= 0.0 {
                loss_steps += 1;
                gap = gap.max(-y);
            }
        }
    })?;
    Ok(Flow { ends, before, after, loss_steps, gap })
}

/// The periodic orbit of `model` at `mu` reached from the protocol's start (or from `guess`: a
/// state and a period), by Newton shooting. From the protocol's start it tries the period the
/// settling run shows (period-1 orbits only).
pub fn periodic_orbit(
    model: &Model,
    mu: f64,
    guess: Option<((Vec8, Vec8), f64)>,
    opts: &OrbitOptions,
) -> Result<Orbit> {
    shoot(model, mu, guess, 1, opts).map_err(|e| {
        anyhow::anyhow!(
            "{e:#}; the attractor is not a periodic orbit here (a chaotic transient?): see criticality --lifetimes"
        )
    })
}

/// How far from 1 the trivial Floquet multiplier may come out before the monodromy is taken
/// as unresolved.
pub const TRIVIAL_MULTIPLIER_TOLERANCE: f64 = 0.05;

/// Periods tried from the protocol's start: the oscillation's and its multiples up to this.
/// One for now: a two-turn shot of the reference cycle converged to the period-1 orbit
/// traversed twice and its reduction to one turn did not converge, so period-k orbits are not
/// sought yet.
pub const MAX_PERIOD_MULTIPLE: usize = 1;

fn shoot(
    model: &Model,
    mu: f64,
    guess: Option<((Vec8, Vec8), f64)>,
    multiple: usize,
    opts: &OrbitOptions,
) -> Result<Orbit> {
    let sys = model.with("mu", mu)?.system()?;
    let n = sys.ndof();
    // The swing of each component over the last second of a settling run: the scale of the
    // unknowns and of their perturbations, and the first guess.
    let (mut x0, mut period, scale) = {
        let cfg = RunConfig::new(opts.settle_s, opts.dt_s);
        let b = Batch::from_systems(std::slice::from_ref(&sys), &cfg)?;
        let v = &b.variants[0];
        let probe = v.probe;
        let from: (Vec8, Vec8) = match guess {
            Some((s, _)) => s,
            None => (std::array::from_fn(|i| v.q_static[i] + v.q0[i]), v.qd0),
        };
        let mut lo = vec![f64::INFINITY; 2 * n];
        let mut hi = vec![f64::NEG_INFINITY; 2 * n];
        let mut track: Vec<(f64, DVector<f64>)> = Vec::new();
        let tail = opts.settle_s - 1.0_f64.min(0.5 * opts.settle_s);
        let mut cfg0 = cfg;
        cfg0.kick_m_per_s = 0.0;
        run_from(model, mu, &[from], &cfg0, |_, t, _, q, qd| {
            if t >= tail {
                let x = pack(q, qd, n);
                for i in 0..2 * n {
                    lo[i] = lo[i].min(x[i]);
                    hi[i] = hi[i].max(x[i]);
                }
                track.push((t, x));
            }
        })?;
        let scale: Vec<f64> = (0..2 * n).map(|i| (hi[i] - lo[i]).max(1e-12)).collect();
        // The batch's envelope probe (the DOF with most kinetic energy in the least-stable
        // mode): the downward crossings of its displacement's midline mark the period (the
        // displacement, not the velocity, whose impacts ring at the strip's high modes), armed
        // again only once it is back above the midline by a quarter of its swing.
        let k = (0..n).max_by(|&a, &b| probe[a].abs().total_cmp(&probe[b].abs())).unwrap();
        let mid = 0.5 * (hi[k] + lo[k]);
        let arm = mid + 0.25 * (hi[k] - lo[k]);
        let mut armed = false;
        let mut crossings: Vec<(usize, f64)> = Vec::new();
        for (i, w) in track.windows(2).enumerate() {
            if w[0].1[k] > arm {
                armed = true;
            }
            if armed && w[0].1[k] > mid && w[1].1[k] <= mid {
                let f = (w[0].1[k] - mid) / (w[0].1[k] - w[1].1[k]);
                crossings.push((i, w[0].0 + f * (w[1].0 - w[0].0)));
                armed = false;
            }
        }
        anyhow::ensure!(
            crossings.len() >= 2 || guess.is_some(),
            "no oscillation to follow at mu = {mu}: the run settles to sliding (no cycle here)"
        );
        let period = match guess {
            Some((_, t)) => t,
            None => {
                let m = crossings.len();
                anyhow::ensure!(
                    m > multiple,
                    "fewer than {} oscillations in the settling run's last second",
                    multiple + 1
                );
                crossings[m - 1].1 - crossings[m - 1 - multiple].1
            }
        };
        let x0 = match guess {
            Some((s, _)) => pack(&s.0, &s.1, n),
            None => track[crossings[crossings.len() - 1].0].1.clone(),
        };
        (x0, period, DVector::from_vec(scale))
    };
    let mut residual = f64::INFINITY;
    for it in 1..=opts.max_iterations {
        let steps = (period / opts.dt_s).ceil().max(16.0) as usize;
        let dt = period / steps as f64;
        let eps: Vec<f64> = scale.iter().map(|s| opts.perturbation * s).collect();
        // Central differences: the run from x0, then x0 + eps_i e_i and x0 - eps_i e_i.
        let mut starts = vec![x0.clone()];
        for sign in [1.0, -1.0] {
            for (i, e) in eps.iter().enumerate() {
                let mut x = x0.clone();
                x[i] += sign * e;
                starts.push(x);
            }
        }
        let Ok(fl) = flow(model, mu, &starts, n, steps, dt) else {
            anyhow::bail!(
                "Newton shooting left the attractor at mu = {mu} (iteration {it}, scaled residual {residual:.2e}): \
                 no periodic orbit near the guess"
            );
        };
        let end = &fl.ends[0];
        anyhow::ensure!(end.iter().all(|v| v.is_finite()), "the orbit's run blew up at mu = {mu}");
        let mut m = DMatrix::zeros(2 * n, 2 * n);
        for (i, e) in eps.iter().enumerate() {
            let col = (&fl.ends[i + 1] - &fl.ends[2 * n + i + 1]) / (2.0 * e);
            m.set_column(i, &col);
        }
        let f_end = (&fl.after - &fl.before) / (2.0 * dt);
        let r = end - &x0;
        // Scaled: u = x / s.
        let rs = r.component_div(&scale);
        residual = rs.amax();
        // Newton: [[M - I, f_end], [f_ref^T, 0]] [dx; dT] = [-r; 0], with f_ref = f_end (the
        // field at the orbit's start, to the residual).
        let mut a = DMatrix::zeros(2 * n + 1, 2 * n + 1);
        for i in 0..2 * n {
            for j in 0..2 * n {
                a[(i, j)] = (m[(i, j)] - if i == j { 1.0 } else { 0.0 }) * scale[j] / scale[i];
            }
            a[(i, 2 * n)] = f_end[i] / scale[i];
            a[(2 * n, i)] = f_end[i] * scale[i];
        }
        let mut b = DVector::zeros(2 * n + 1);
        for i in 0..2 * n {
            b[i] = -rs[i];
        }
        let sol = a.lu().solve(&b).ok_or_else(|| anyhow::anyhow!("singular shooting system at mu = {mu}"))?;
        let du = sol.rows(0, 2 * n).into_owned();
        let dt_period = sol[2 * n];
        if residual < opts.tolerance && du.amax() < opts.tolerance.sqrt() {
            return finish(mu, period, &x0, n, &m, it, residual, (fl.loss_steps as f64 / steps as f64, fl.gap));
        }
        // Damped where the step would change the period by more than a tenth or any component
        // by more than a third of its swing.
        let mut damp: f64 = if dt_period.abs() > 0.1 * period { 0.1 * period / dt_period.abs() } else { 1.0 };
        if du.amax() * damp > 0.3 {
            damp = 0.3 / du.amax();
        }
        x0 += du.component_mul(&scale) * damp;
        period += dt_period * damp;
        anyhow::ensure!(period > 0.0 && period.is_finite(), "the period collapsed at mu = {mu}");
    }
    anyhow::bail!(
        "Newton shooting did not converge at mu = {mu} in {} iterations (scaled residual {residual:.2e})",
        opts.max_iterations
    )
}

#[allow(clippy::too_many_arguments)]
fn finish(
    mu: f64,
    period: f64,
    x0: &DVector<f64>,
    n: usize,
    m: &DMatrix<f64>,
    iterations: usize,
    residual: f64,
    (loss, gap): (f64, f64),
) -> Result<Orbit> {
    let mut ev: Vec<C64> = m.complex_eigenvalues().iter().copied().collect();
    ev.sort_by(|a, b| b.norm().total_cmp(&a.norm()));
    let trivial =
        ev.iter().enumerate().min_by(|a, b| (a.1 - 1.0).norm().total_cmp(&(b.1 - 1.0).norm())).map(|(i, _)| i).unwrap();
    // The flow along the orbit is a multiplier of exactly 1: where the finite-difference
    // monodromy has none near 1 it does not resolve the orbit, and no stability is read from it.
    let off = (ev[trivial] - 1.0).norm();
    anyhow::ensure!(
        off <= TRIVIAL_MULTIPLIER_TOLERANCE,
        "the monodromy at mu = {mu} does not resolve the orbit: its multiplier nearest 1 is {:.4}{:+.4}i",
        ev[trivial].re,
        ev[trivial].im
    );
    let largest = ev.iter().enumerate().filter(|(i, _)| *i != trivial).map(|(_, v)| v.norm()).fold(0.0, f64::max);
    Ok(Orbit {
        mu,
        period_s: period,
        frequency_hz: 1.0 / period,
        state: unpack(x0, n),
        multipliers: ev.iter().map(|v| (v.re, v.im)).collect(),
        trivial_multiplier: (ev[trivial].re, ev[trivial].im),
        largest_multiplier: largest,
        stable: largest < 1.0,
        iterations,
        residual,
        contact_loss_fraction: loss,
        largest_gap_m: gap,
    })
}

/// What changed between two consecutive points of a branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BranchEvent {
    /// A real multiplier crossed the unit circle at +1 (a fold of cycles, or a branch point).
    Fold,
    /// A real multiplier crossed at -1 (period doubling).
    PeriodDoubling,
    /// A complex pair crossed (a torus, Neimark-Sacker).
    Torus,
    /// The orbit stopped (or started) losing contact: grazing, where the branch changes from
    /// smooth to collisional.
    Grazing,
}

/// A branch of periodic orbits followed in mu (natural-parameter continuation: each orbit is
/// the guess for the next), with the events between its points and why it ended.
#[derive(Debug, Clone, Serialize)]
pub struct Branch {
    pub orbits: Vec<Orbit>,
    /// (index of the point after the event, event).
    pub events: Vec<(usize, BranchEvent)>,
    /// Why the branch ends before the last mu asked for, if it does.
    pub ended: Option<String>,
}

fn crossing(a: &Orbit, b: &Orbit) -> Option<BranchEvent> {
    // The non-trivial multiplier of largest modulus on each side.
    let lead = |o: &Orbit| {
        let t = o.trivial_multiplier;
        o.multipliers.iter().copied().filter(|m| *m != t).max_by(|x, y| x.0.hypot(x.1).total_cmp(&y.0.hypot(y.1)))
    };
    let (la, lb) = (lead(a)?, lead(b)?);
    let (ma, mb) = (la.0.hypot(la.1), lb.0.hypot(lb.1));
    if (ma < 1.0) == (mb < 1.0) {
        return None;
    }
    let m = if ma >= 1.0 { la } else { lb };
    Some(if m.1.abs() > 1e-9 {
        BranchEvent::Torus
    } else if m.0 < 0.0 {
        BranchEvent::PeriodDoubling
    } else {
        BranchEvent::Fold
    })
}

/// Follow the orbit found at `mu_from` (from the protocol's start) to `mu_to` in `steps` equal
/// steps. A point where Newton fails ends the branch, with the reason.
pub fn continue_branch(model: &Model, mu_from: f64, mu_to: f64, steps: usize, opts: &OrbitOptions) -> Result<Branch> {
    let first = periodic_orbit(model, mu_from, None, opts)?;
    let mut orbits = vec![first];
    let mut events = Vec::new();
    let mut ended = None;
    for k in 1..=steps {
        let mu = mu_from + (mu_to - mu_from) * k as f64 / steps as f64;
        let prev = orbits.last().unwrap();
        match periodic_orbit(model, mu, Some((prev.state, prev.period_s)), opts) {
            Ok(o) => {
                if let Some(e) = crossing(prev, &o) {
                    events.push((orbits.len(), e));
                }
                if (prev.contact_loss_fraction > 0.0) != (o.contact_loss_fraction > 0.0) {
                    events.push((orbits.len(), BranchEvent::Grazing));
                }
                orbits.push(o);
            }
            Err(e) => {
                ended = Some(format!("at mu = {mu:.6}: {e:#}"));
                break;
            }
        }
    }
    Ok(Branch { orbits, events, ended })
}

/// What a continuation run wrote and found.
pub struct BranchRun {
    pub summary: Vec<String>,
    pub meta: serde_json::Value,
}

/// `continuation`: the branch of `model` from `mu_from` to `mu_to`; `branch.csv`,
/// `branch.png` (largest gap against mu, stable orbits filled, unstable open, the linear
/// boundary), `branch.json`, `index.html` in `out`.
pub fn write_branch(
    model: &Model,
    label: &str,
    mu_from: f64,
    mu_to: f64,
    steps: usize,
    opts: &OrbitOptions,
    out: &std::path::Path,
) -> Result<BranchRun> {
    use crate::io::{write_atomic, write_json, Cell, Csv, OutputSet};
    use crate::render::{render_png, DotStyle, Dots, Figure, Panel, Series, BLUE, GREY, RED};
    if !(mu_from.is_finite() && mu_to.is_finite() && mu_from != mu_to && mu_from.abs() <= 5.0 && mu_to.abs() <= 5.0) {
        return Err(crate::InputError(format!(
            "--from {} --to {}: expected two different mu in [-5, 5]",
            crate::io::num(mu_from),
            crate::io::num(mu_to)
        ))
        .into());
    }
    if !(1..=1000).contains(&steps) {
        return Err(crate::InputError(format!("--steps {steps}: expected 1 to 1000")).into());
    }
    crate::sim::check_run(opts.settle_s, opts.dt_s).map_err(|e| crate::InputError(format!("--dt: {e}")))?;
    let t0 = std::time::Instant::now();
    let b = continue_branch(model, mu_from, mu_to, steps, opts)?;
    let set = OutputSet::begin(out)?;
    let dir = set.dir();
    let mut t = Csv::new(&[
        "mu",
        "frequency_hz",
        "period_s",
        "contact_loss_fraction",
        "largest_gap_mm",
        "largest_multiplier",
        "stable",
        "iterations",
        "residual",
        "event",
    ]);
    for (i, o) in b.orbits.iter().enumerate() {
        let ev: Vec<String> =
            b.events.iter().filter(|(k, _)| *k == i).map(|(_, e)| format!("{e:?}").to_lowercase()).collect();
        t.row(&[
            Cell::F(o.mu),
            Cell::F(o.frequency_hz),
            Cell::F(o.period_s),
            Cell::F(o.contact_loss_fraction),
            Cell::F(o.largest_gap_m * 1e3),
            Cell::F(o.largest_multiplier),
            Cell::S(o.stable.to_string()),
            Cell::I(o.iterations as i64),
            Cell::F(o.residual),
            Cell::S(ev.join(" ")),
        ]);
    }
    t.write(&dir.join("branch.csv"))?;
    let mu_b = crate::linear::boundary(
        model,
        if mu_from < 0.0 { crate::linear::Side::Kb } else { crate::linear::Side::Kf },
        Default::default(),
    )
    .ok()
    .and_then(|b| b.mu());
    let pts = |stable: bool| -> Vec<(f64, f64)> {
        b.orbits.iter().filter(|o| o.stable == stable).map(|o| (o.mu, o.largest_gap_m * 1e3)).collect()
    };
    let top = b.orbits.iter().map(|o| o.largest_gap_m * 1e3).fold(0.01, f64::max) * 1.15;
    let mut series = vec![Series {
        label: Some("periodic orbit".into()),
        points: b.orbits.iter().map(|o| (o.mu, o.largest_gap_m * 1e3)).collect(),
        color: BLUE,
        width: 2,
    }];
    if let Some(m) = mu_b {
        series.push(Series {
            label: Some("linear boundary μ_b".into()),
            points: vec![(m, 0.0), (m, top)],
            color: GREY,
            width: 2,
        });
    }
    let summary_line = format!(
        "{} orbits from mu {mu_from} toward {mu_to}: {} stable, {} unstable{}{}",
        b.orbits.len(),
        b.orbits.iter().filter(|o| o.stable).count(),
        b.orbits.iter().filter(|o| !o.stable).count(),
        if b.events.is_empty() {
            String::new()
        } else {
            format!(
                "; events: {}",
                b.events
                    .iter()
                    .map(|(k, e)| format!("{} before mu {:.4}", format!("{e:?}").to_lowercase(), b.orbits[*k].mu))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        },
        b.ended.as_ref().map_or(String::new(), |_| "; the branch ends early".into())
    );
    let fig = Figure {
        title: format!("{label} — periodic orbits by shooting, followed in μ"),
        width: 900,
        height: 520,
        panels: vec![Panel {
            title: summary_line.clone(),
            x_label: "μ [-]".into(),
            y_label: "largest gap over one period [mm]".into(),
            series,
            dots: vec![
                Dots {
                    label: Some("stable (Floquet multipliers inside the unit circle)".into()),
                    points: pts(true),
                    color: BLUE,
                    style: DotStyle::Filled,
                },
                Dots { label: Some("unstable".into()), points: pts(false), color: RED, style: DotStyle::Open },
            ],
            y_range: Some((0.0, top)),
            ..Default::default()
        }],
    };
    write_atomic(&dir.join("branch.png"), &render_png(&fig)?)?;
    let files = vec!["branch.csv".to_string(), "branch.png".into(), "branch.json".into(), "index.html".into()];
    let meta = serde_json::json!({
        "pantoscope_version": crate::VERSION,
        "design": label,
        "provenance": crate::io::Provenance::new("continuation", model),
        "options": opts,
        "from_mu": mu_from, "to_mu": mu_to, "steps": steps,
        "linear_boundary_mu": mu_b,
        "branch": b,
        "seconds": t0.elapsed().as_secs_f64(),
        "files": files,
    });
    write_json(&dir.join("branch.json"), &meta)?;
    let mut summary = vec![format!("{label}: {summary_line}")];
    if let Some(e) = &b.ended {
        summary.push(format!("the branch ends {e}"));
    }
    crate::render::viewer::write_folder_page(dir, &format!("continuation of {label}"), summary.clone())?;
    set.commit()?;
    Ok(BranchRun { summary, meta })
}
