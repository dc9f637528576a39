//! Tail probabilities: P(unstable) of a design that is stable at nominal, where it is 1e-3 to
//! 1e-6 (a fleet of a few thousand pantographs) and sampling the tolerance would need millions
//! of units to see a handful fail. Structural reliability's three steps, on the limit state
//! `g(u) = -Re(lambda)max` (unstable where `g < 0`) in independent standard-normal space `u`
//! (the spec's correlations by their Cholesky factor, `z = L u`, each parameter from its
//! `z` as the sampler maps it):
//!
//! - **FORM**: the most probable failure point `u*` (the point of `g = 0` nearest the
//!   origin), by the improved HL-RF iteration (Zhang & Der Kiureghian 1995: the HL-RF
//!   direction with an Armijo line search on the merit `|u|^2 / 2 + c |g|`), gradients by
//!   central differences whose error is checked against half the step; `beta = |u*|`,
//!   `P ~ Phi(-beta)`. Exact for a linear limit state.
//! - **SORM**: Breitung's correction `Phi(-beta) prod (1 + beta kappa_i)^(-1/2)` from the
//!   principal curvatures `kappa_i` of the limit surface at `u*` (the Hessian of `g` by
//!   central differences, rotated so that the last axis is the FORM direction).
//! - **Importance sampling** around the design point: `u ~ N(u*, I)`, weights
//!   `phi(u) / phi(u - u*) = exp(beta^2 / 2 - u . u*)`, an unbiased estimate whatever the
//!   curvature, with a normal 95 % interval from the weighted indicators' sample variance.
//!   Pseudo-random (ChaCha8, seeded) so that the interval is the iid one; batches of
//!   [`BATCH`] until the interval's half-width is within the asked fraction of P.
//!
//! The design point in physical units names the failure: each parameter's value there and
//! its distance from nominal in its own standard deviations (`z*`), with FORM's importance
//! factors `alpha_i^2` (the shares of `beta^2`, uncorrelated inputs).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::Serialize;

use super::sampling::{cholesky, correlate, phi};
use super::spec::{Nominal, Tolerance};
use crate::model::Model;

/// Importance-sampling units drawn at a time (the interval is checked between batches).
pub const BATCH: u32 = 1024;
/// Most importance-sampling units (about four minutes of eigenvalue analyses on 2 cores).
pub const MAX_TAIL_SAMPLES: u32 = 1 << 22;
/// Central-difference step of the gradient in u (standard deviations).
const GRAD_STEP: f64 = 1e-3;
/// Central-difference step of the Hessian in u.
const HESS_STEP: f64 = 0.05;
/// Most FORM iterations.
const MAX_ITER: usize = 100;

/// How far to sample.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TailOptions {
    /// Importance-sampling units: at least one batch, at most this many (signed, as typed:
    /// [`TailOptions::check`] says what fits).
    pub max_samples: i64,
    /// Stop once the 95 % interval's half-width is at most this fraction of P.
    pub rel_half_width: f64,
    pub seed: u64,
}

impl Default for TailOptions {
    fn default() -> Self {
        TailOptions { max_samples: 65536, rel_half_width: 0.1, seed: 1 }
    }
}

impl TailOptions {
    pub fn check(&self) -> Result<(), String> {
        if !(BATCH as i64..=MAX_TAIL_SAMPLES as i64).contains(&self.max_samples) {
            return Err(format!(
                "--tail-samples {}: expected {BATCH} to {MAX_TAIL_SAMPLES} importance-sampling units",
                self.max_samples
            ));
        }
        if !(self.rel_half_width > 0.0 && self.rel_half_width <= 1.0) {
            return Err(format!(
                "--tail-precision {}: expected a relative half-width of the 95 % interval in (0, 1]",
                crate::io::num(self.rel_half_width)
            ));
        }
        Ok(())
    }
}

/// One parameter at the design point.
#[derive(Debug, Clone, Serialize)]
pub struct PointParam {
    pub param: String,
    pub nominal: f64,
    /// Its value at the design point, in the parameter's unit.
    pub value: f64,
    /// Distance from nominal in its own standard deviations (the correlated normal z*).
    pub z: f64,
    /// FORM importance factor alpha_i^2 (share of beta^2; with correlations, of u_i).
    pub importance: f64,
}

/// FORM's result.
#[derive(Debug, Clone, Serialize)]
pub struct Form {
    pub beta: f64,
    pub p: f64,
    pub iterations: usize,
    pub converged: bool,
    /// |g(u*)| / g(0): how exactly the design point lies on the limit state.
    pub residual: f64,
    /// Largest relative change of a gradient component when the step is halved (a mode
    /// crossing or a kink shows here).
    pub gradient_check: f64,
    pub u: Vec<f64>,
    pub point: Vec<PointParam>,
}

/// SORM's correction (NaN where Breitung's formula does not apply: 1 + beta kappa <= 0).
#[derive(Debug, Clone, Serialize)]
pub struct Sorm {
    pub p: f64,
    pub curvatures: Vec<f64>,
}

/// The importance-sampling estimate.
#[derive(Debug, Clone, Serialize)]
pub struct Sampled {
    pub samples: u64,
    /// Units whose model was refused or whose eigenvalues failed: left out (counted).
    pub refused: u64,
    /// Units that were unstable (Re > 0).
    pub failures: u64,
    pub p: f64,
    pub sd: f64,
    pub p_lo: f64,
    pub p_hi: f64,
    /// Whether the interval reached the asked precision before the sample limit.
    pub precise: bool,
}

/// Everything a tail estimate found.
#[derive(Debug, Clone, Serialize)]
pub struct Tail {
    pub nominal_re_max: f64,
    pub form: Form,
    pub sorm: Sorm,
    pub sampled: Sampled,
    /// Limit-state evaluations (eigenvalue problems) by stage.
    pub evaluations: Evaluations,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Evaluations {
    pub form: u64,
    pub sorm: u64,
    pub sampling: u64,
}

/// Why no tail estimate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TailError {
    #[error("{0}")]
    Input(String),
    #[error("FORM found no design point: {0}")]
    NoDesignPoint(String),
}

/// The limit state of a design under a tolerance: `g(u) = -Re(lambda)max` at the unit with
/// independent standard normals `u`; None where the unit's model is refused.
pub struct LimitState<'a> {
    nominal: &'a Model,
    tol: &'a Tolerance,
    l: Vec<Vec<f64>>,
}

impl<'a> LimitState<'a> {
    pub fn new(nominal: &'a Model, tol: &'a Tolerance) -> LimitState<'a> {
        let l = cholesky(&tol.correlation).expect("validated when the spec was read");
        LimitState { nominal, tol, l }
    }

    /// The correlated normals of `u`.
    pub fn z(&self, u: &[f64]) -> Vec<f64> {
        correlate(&self.l, u)
    }

    /// The parameters' values at `u`.
    pub fn values(&self, u: &[f64]) -> Vec<f64> {
        let z = self.z(u);
        self.tol.params.iter().zip(&z).map(|(p, &z)| p.dist.value(self.nominal.params.get(&p.param), z)).collect()
    }

    pub fn g(&self, u: &[f64]) -> Option<f64> {
        let mut m = self.nominal.clone();
        for (p, v) in self.tol.params.iter().zip(self.values(u)) {
            m.params.set(&p.param, v).ok()?;
        }
        let re = crate::linear::modes::max_growth_rate(&m.system().ok()?).ok()?;
        re.is_finite().then_some(-re)
    }
}

/// A limit state counted: every evaluation of `g` adds one.
struct Counted<'a> {
    g: &'a (dyn Fn(&[f64]) -> Option<f64> + Sync),
    n: std::sync::atomic::AtomicU64,
}

impl Counted<'_> {
    fn eval(&self, u: &[f64]) -> Option<f64> {
        self.n.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        (self.g)(u)
    }
    fn take(&self) -> u64 {
        self.n.swap(0, std::sync::atomic::Ordering::Relaxed)
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// Central-difference gradient of `g` at `u` with step `h` (the 2k points in parallel).
fn gradient(g: &Counted<'_>, u: &[f64], h: f64) -> Option<Vec<f64>> {
    (0..u.len())
        .into_par_iter()
        .map(|i| {
            let mut a = u.to_vec();
            let mut b = u.to_vec();
            a[i] += h;
            b[i] -= h;
            Some((g.eval(&a)? - g.eval(&b)?) / (2.0 * h))
        })
        .collect()
}

/// The nearest root of `g` along the unit direction `d` within [`START_RADIUS`], by a scan
/// of half-sigma steps and bisection; None where the direction meets no failure (or a refused
/// model first).
fn root_along(g: &Counted<'_>, d: &[f64]) -> Option<(f64, Vec<f64>, f64)> {
    let at = |r: f64| d.iter().map(|x| r * x).collect::<Vec<f64>>();
    let (mut lo, mut hi, mut g_hi) = (0.0, f64::NAN, f64::NAN);
    let mut r = 0.5;
    while r <= START_RADIUS {
        let v = g.eval(&at(r))?;
        if v < 0.0 {
            (hi, g_hi) = (r, v);
            break;
        }
        lo = r;
        r += 0.5;
    }
    if hi.is_nan() {
        return None;
    }
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        match g.eval(&at(mid))? {
            v if v < 0.0 => (hi, g_hi) = (mid, v),
            _ => lo = mid,
        }
    }
    Some((hi, at(hi), g_hi))
}

/// Farthest a start point is searched for (sigma): failures beyond are below Phi(-8) ~ 6e-16.
const START_RADIUS: f64 = 8.0;
/// Longest FORM step (in u): Re(lambda)max is the largest of several modes' growth rates, so
/// its linearisation holds only near where one mode leads.
const MAX_STEP: f64 = 1.0;

/// FORM by improved HL-RF; `g0 = g(0) > 0`. Re(lambda)max is a maximum over modes: at the
/// nominal design the leading mode is often a well-damped one that no tolerance moves, and
/// its flat gradient points HL-RF far from any failure. The iteration starts instead from the
/// nearest root along each axis (both signs) and the nominal gradient's descent, where the
/// mode that fails leads.
/// Where FORM ended: the point, g and its gradient there (SORM's input), and how well.
struct FormEnd {
    u: Vec<f64>,
    g: f64,
    grad: Vec<f64>,
    iterations: usize,
    converged: bool,
    residual: f64,
    gradient_check: f64,
}

fn form(g: &Counted<'_>, k: usize, g0: f64) -> Result<FormEnd, TailError> {
    let fail = |m: &str| TailError::NoDesignPoint(m.to_string());
    let mut dirs: Vec<Vec<f64>> = Vec::with_capacity(2 * k + 1);
    for i in 0..k {
        for s in [1.0, -1.0] {
            let mut d = vec![0.0; k];
            d[i] = s;
            dirs.push(d);
        }
    }
    if let Some(g_0) = gradient(g, &vec![0.0; k], GRAD_STEP) {
        let n = norm(&g_0);
        if n > 0.0 {
            dirs.push(g_0.iter().map(|x| -x / n).collect());
        }
    }
    let starts: Vec<(f64, Vec<f64>, f64)> = dirs.par_iter().filter_map(|d| root_along(g, d)).collect();
    let (mut u, mut gu) = match starts.into_iter().min_by(|a, b| a.0.total_cmp(&b.0)) {
        Some((_, u, gu)) => (u, gu),
        None => {
            return Err(fail(&format!(
                "no unstable unit within {START_RADIUS} standard deviations along any toleranced parameter (P below \
                 ~Phi(-{START_RADIUS}) there)"
            )))
        }
    };
    let mut grad = gradient(g, &u, GRAD_STEP).ok_or_else(|| fail("the neighbours of the start point are refused"))?;
    let mut gradient_check = 0.0;
    for it in 1..=MAX_ITER {
        let gn = norm(&grad);
        if gn.is_nan() || gn <= 0.0 {
            return Err(fail("Re(lambda)max does not change with any toleranced parameter"));
        }
        // HL-RF: the point of the linearised limit state nearest the origin.
        let s = (dot(&grad, &u) - gu) / (gn * gn);
        let mut d: Vec<f64> = grad.iter().zip(&u).map(|(gi, ui)| s * gi - ui).collect();
        let dn = norm(&d);
        if dn > MAX_STEP {
            d.iter_mut().for_each(|x| *x *= MAX_STEP / dn);
        }
        // Merit |u|^2/2 + c|g| with c above |u|/|grad| (the descent condition).
        let c = 2.0 * (norm(&u) / gn).max(1.0 / gn) + 1.0;
        let merit = |x: &[f64], gx: f64| 0.5 * dot(x, x) + c * gx.abs();
        let m0 = merit(&u, gu);
        let mut t = 1.0;
        let (mut next, mut g_next) = (u.clone(), gu);
        for _ in 0..20 {
            let cand: Vec<f64> = u.iter().zip(&d).map(|(ui, di)| ui + t * di).collect();
            if let Some(gc) = g.eval(&cand) {
                if merit(&cand, gc) < m0 || t < 1e-3 {
                    (next, g_next) = (cand, gc);
                    break;
                }
            }
            t *= 0.5;
        }
        let step = norm(&next.iter().zip(&u).map(|(a, b)| a - b).collect::<Vec<_>>());
        u = next;
        gu = g_next;
        grad = gradient(g, &u, GRAD_STEP).ok_or_else(|| fail("a model on the way to the limit state is refused"))?;
        let residual = (gu / g0).abs();
        // At the design point u is anti-parallel to the gradient (u* = -beta grad/|grad|).
        let align = 1.0 + dot(&grad, &u) / (norm(&grad) * norm(&u)).max(f64::MIN_POSITIVE);
        if residual < 1e-5 && align.abs() < 1e-6 && step < 1e-4 * norm(&u).max(1.0) {
            let half =
                gradient(g, &u, GRAD_STEP / 2.0).ok_or_else(|| fail("a model at the design point is refused"))?;
            let scale = norm(&grad);
            for (a, b) in grad.iter().zip(&half) {
                gradient_check = f64::max(gradient_check, (a - b).abs() / scale);
            }
            return Ok(FormEnd { u, g: gu, grad, iterations: it, converged: true, residual, gradient_check });
        }
    }
    let residual = (gu / g0).abs();
    Ok(FormEnd { u, g: gu, grad, iterations: MAX_ITER, converged: false, residual, gradient_check: f64::NAN })
}

/// An orthonormal basis whose last row is `alpha` (Gram-Schmidt from the unit vectors).
fn rotation(alpha: &[f64]) -> Vec<Vec<f64>> {
    let k = alpha.len();
    let mut rows: Vec<Vec<f64>> = vec![alpha.to_vec()];
    for e in 0..k {
        if rows.len() == k {
            break;
        }
        let mut v = vec![0.0; k];
        v[e] = 1.0;
        for r in &rows {
            let p = dot(&v, r);
            v.iter_mut().zip(r).for_each(|(x, y)| *x -= p * y);
        }
        let n = norm(&v);
        if n > 1e-8 {
            rows.push(v.iter().map(|x| x / n).collect());
        }
    }
    rows.rotate_left(1);
    rows
}

/// Breitung's SORM at the design point `u` (beta = |u|, gradient `grad`).
fn sorm(g: &Counted<'_>, u: &[f64], grad: &[f64], g_star: f64) -> Sorm {
    let k = u.len();
    let beta = norm(u);
    let p_form = phi(-beta);
    if k < 2 {
        return Sorm { p: p_form, curvatures: Vec::new() };
    }
    let h = HESS_STEP;
    let at = |d: &[(usize, f64)]| {
        let mut x = u.to_vec();
        for (i, s) in d {
            x[*i] += s;
        }
        g.eval(&x)
    };
    let pairs: Vec<(usize, usize)> = (0..k).flat_map(|i| (i..k).map(move |j| (i, j))).collect();
    let entries: Option<Vec<f64>> = pairs
        .par_iter()
        .map(|&(i, j)| {
            if i == j {
                Some((at(&[(i, h)])? - 2.0 * g_star + at(&[(i, -h)])?) / (h * h))
            } else {
                let pp = at(&[(i, h), (j, h)])?;
                let pm = at(&[(i, h), (j, -h)])?;
                let mp = at(&[(i, -h), (j, h)])?;
                let mm = at(&[(i, -h), (j, -h)])?;
                Some((pp - pm - mp + mm) / (4.0 * h * h))
            }
        })
        .collect();
    let Some(entries) = entries else { return Sorm { p: f64::NAN, curvatures: Vec::new() } };
    let mut hess = nalgebra::DMatrix::zeros(k, k);
    for (&(i, j), v) in pairs.iter().zip(entries) {
        hess[(i, j)] = v;
        hess[(j, i)] = v;
    }
    let gn = norm(grad);
    let alpha: Vec<f64> = grad.iter().map(|x| -x / gn).collect();
    let r = rotation(&alpha);
    let rm = nalgebra::DMatrix::from_fn(k, k, |i, j| r[i][j]);
    // g ~ |grad| (beta - w) + v^T A v / 2 on the tangent plane: the surface w = beta + v^T A v
    // / (2 |grad|), whose curvatures are the eigenvalues of A / |grad|.
    let a = (&rm * hess * rm.transpose()).view((0, 0), (k - 1, k - 1)).into_owned() / gn;
    let mut curvatures: Vec<f64> = a.symmetric_eigen().eigenvalues.iter().copied().collect();
    curvatures.sort_by(f64::total_cmp);
    let factor: f64 = curvatures.iter().map(|c| 1.0 + beta * c).product();
    let p = if curvatures.iter().all(|c| 1.0 + beta * c > 0.0) { p_form / factor.sqrt() } else { f64::NAN };
    Sorm { p, curvatures }
}

/// Importance sampling around `u_star`: batches until the interval is within
/// `rel_half_width` of P, or `max_samples`.
fn sample(g: &Counted<'_>, u_star: &[f64], opts: &TailOptions) -> Sampled {
    let beta2 = dot(u_star, u_star);
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    // Sums over the valid units of w 1[fail] and its square: the estimator and its variance.
    let (mut n, mut refused, mut failures, mut s1, mut s2) = (0u64, 0u64, 0u64, 0.0f64, 0.0f64);
    let mut drawn = 0u32;
    let (mut p, mut sd) = (f64::NAN, f64::NAN);
    let mut precise = false;
    let max = opts.max_samples.clamp(0, MAX_TAIL_SAMPLES as i64) as u32;
    while drawn < max {
        let m = BATCH.min(max - drawn);
        let us: Vec<Vec<f64>> = (0..m)
            .map(|_| u_star.iter().map(|c| c + Distribution::<f64>::sample(&StandardNormal, &mut rng)).collect())
            .collect();
        drawn += m;
        let gs: Vec<Option<f64>> = us.par_iter().map(|u| g.eval(u)).collect();
        for (u, gv) in us.iter().zip(gs) {
            let Some(gv) = gv else {
                refused += 1;
                continue;
            };
            n += 1;
            if gv < 0.0 {
                failures += 1;
                let w = (0.5 * beta2 - dot(u, u_star)).exp();
                s1 += w;
                s2 += w * w;
            }
        }
        if n > 1 {
            p = s1 / n as f64;
            let var = (s2 / n as f64 - p * p).max(0.0) * n as f64 / (n - 1) as f64;
            sd = (var / n as f64).sqrt();
            if failures >= 10 && 1.96 * sd <= opts.rel_half_width * p {
                precise = true;
                break;
            }
        }
    }
    Sampled {
        samples: n + refused,
        refused,
        failures,
        p,
        sd,
        p_lo: (p - 1.96 * sd).max(0.0),
        p_hi: p + 1.96 * sd,
        precise,
    }
}

/// The tail estimate of the limit state `g` (in `k` independent standard normals, `g(0) > 0`).
pub fn estimate_limit_state(
    g: &(dyn Fn(&[f64]) -> Option<f64> + Sync),
    k: usize,
    opts: &TailOptions,
) -> Result<Tail, TailError> {
    let counted = Counted { g, n: std::sync::atomic::AtomicU64::new(0) };
    let g0 = counted
        .eval(&vec![0.0; k])
        .ok_or_else(|| TailError::Input("the nominal design is refused by the model".into()))?;
    if g0.is_nan() || g0 <= 0.0 {
        return Err(TailError::Input(format!(
            "the nominal design is not stable (Re(lambda)max = {} 1/s): a tail probability is of a design stable at \
             nominal; expected `tolerance` without --tail for its P(unstable)",
            crate::io::sig4(-g0)
        )));
    }
    let end = form(&counted, k, g0)?;
    let beta = norm(&end.u);
    let n_form = counted.take();
    let sorm = sorm(&counted, &end.u, &end.grad, end.g);
    let n_sorm = counted.take();
    let sampled = sample(&counted, &end.u, opts);
    let n_sampling = counted.take();
    let form = Form {
        beta,
        p: phi(-beta),
        iterations: end.iterations,
        converged: end.converged,
        residual: end.residual,
        gradient_check: end.gradient_check,
        u: end.u,
        point: Vec::new(),
    };
    Ok(Tail {
        nominal_re_max: -g0,
        form,
        sorm,
        sampled,
        evaluations: Evaluations { form: n_form, sorm: n_sorm, sampling: n_sampling },
    })
}

/// The tail estimate of a tolerance spec's design.
pub fn estimate(tol: &Tolerance, opts: &TailOptions) -> Result<Tail, TailError> {
    let Nominal::Design { model, .. } = &tol.nominal else {
        return Err(TailError::Input(
            "--tail estimates one design's tail; the spec names a sweep (expected `design = ...`)".into(),
        ));
    };
    opts.check().map_err(TailError::Input)?;
    let ls = LimitState::new(model, tol);
    let g = |u: &[f64]| ls.g(u);
    let mut tail = estimate_limit_state(&g, tol.params.len(), opts)?;
    let form = &mut tail.form;
    let z = ls.z(&form.u);
    let x = ls.values(&form.u);
    let beta2 = (form.beta * form.beta).max(f64::MIN_POSITIVE);
    form.point = tol
        .params
        .iter()
        .enumerate()
        .map(|(i, p)| PointParam {
            param: p.param.clone(),
            nominal: model.params.get(&p.param),
            value: x[i],
            z: z[i],
            importance: form.u[i] * form.u[i] / beta2,
        })
        .collect();
    // The most important first: what an engineer tightens.
    form.point.sort_by(|a, b| b.importance.total_cmp(&a.importance));
    Ok(tail)
}

/// What a tail run wrote and found.
#[derive(Debug)]
pub struct TailRun {
    pub tail: Tail,
    pub summary: Vec<String>,
    pub files: Vec<String>,
    pub meta: serde_json::Value,
}

use super::stats::p_number;

/// The lines a tail run prints.
pub fn summary(design: &str, t: &Tail, opts: &TailOptions) -> Vec<String> {
    let f = &t.form;
    let s = &t.sampled;
    let mut l = vec![format!("{design}: nominal Re(lambda)max {} 1/s (stable)", crate::io::sig4(t.nominal_re_max))];
    l.push(format!(
        "FORM: beta = {:.3}, P ~ Phi(-beta) = {} ({} iterations{})",
        f.beta,
        p_number(f.p),
        f.iterations,
        if f.converged { String::new() } else { ", NOT converged: the design point is uncertain".into() }
    ));
    let curv: Vec<String> = t.sorm.curvatures.iter().map(|c| format!("{c:.3}")).collect();
    l.push(if t.sorm.p.is_finite() {
        format!("SORM (Breitung; curvatures {}): P ~ {}", curv.join(", "), p_number(t.sorm.p))
    } else {
        format!("SORM: Breitung's formula does not apply (curvatures {}: 1 + beta kappa <= 0)", curv.join(", "))
    });
    l.push(format!(
        "importance sampling at the design point: P = {} [{}, {}] (95 %), from {} unstable of {} units{}",
        p_number(s.p),
        p_number(s.p_lo),
        p_number(s.p_hi),
        s.failures,
        s.samples,
        if s.refused > 0 { format!(" ({} refused by the model, left out)", s.refused) } else { String::new() }
    ));
    if !s.precise {
        l.push(format!(
            "  the interval did not reach +-{} % of P within {} units (--tail-samples)",
            100.0 * opts.rel_half_width,
            opts.max_samples
        ));
    }
    let top: Vec<String> = f
        .point
        .iter()
        .filter(|p| p.importance >= 0.05)
        .map(|p| {
            format!(
                "{} = {} (nominal {}, {:+.2} sigma, {:.0} % of beta^2)",
                p.param,
                crate::io::sig4(p.value),
                crate::io::sig4(p.nominal),
                p.z,
                100.0 * p.importance
            )
        })
        .collect();
    l.push(format!("most likely failure: {}", top.join("; ")));
    if f.gradient_check > 0.01 {
        l.push(format!(
            "  the gradient changes by {:.1} % with half the step at the design point (a mode crossing?): FORM and \
             SORM may be off there; the sampled P does not rest on them",
            100.0 * f.gradient_check
        ));
    }
    let e = &t.evaluations;
    l.push(format!(
        "cost: {} eigenvalue analyses (FORM {}, SORM {}, sampling {})",
        e.form + e.sorm + e.sampling,
        e.form,
        e.sorm,
        e.sampling
    ));
    l
}

/// Estimate the tail of a design's tolerance and write `tail.json`, `design_point.csv` and
/// `index.html` into `out`.
pub fn write_tail(tol: &Tolerance, opts: &TailOptions, out: &std::path::Path) -> anyhow::Result<TailRun> {
    let t0 = std::time::Instant::now();
    let tail = estimate(tol, opts).map_err(|e| crate::InputError(format!("{}: {e}", tol.origin)))?;
    let Nominal::Design { text, model } = &tol.nominal else { unreachable!("estimate refuses sweeps") };
    let mut summary = summary(text, &tail, opts);
    if tol.nonlinear {
        summary.push(
            "  the tail is of the linear limit state Re(lambda)max = 0: the spec's nonlinear = true is not integrated \
             here"
                .to_string(),
        );
    }
    let set = crate::io::OutputSet::begin(out)?;
    let dir = set.dir();
    let mut t = crate::io::Csv::new(&["param", "nominal", "design_point", "z_sigma", "importance"]);
    for p in &tail.form.point {
        use crate::io::Cell;
        t.row(&[Cell::S(p.param.clone()), Cell::F(p.nominal), Cell::F(p.value), Cell::F(p.z), Cell::F(p.importance)]);
    }
    t.write(&dir.join("design_point.csv"))?;
    let files = ["design_point.csv", "tail.json", "index.html"];
    let meta = serde_json::json!({
        "pantoscope_version": crate::VERSION,
        "tolerance": { "name": tol.name, "origin": tol.origin, "spec": tol.text, "params": tol.params,
                       "correlation": tol.correlation },
        "design": text,
        "provenance": crate::io::Provenance::new("tolerance --tail", model),
        "options": opts,
        "method": "FORM (improved HL-RF, central-difference gradients), SORM (Breitung), importance sampling N(u*, I) with a normal 95 % interval",
        "tail": tail,
        "seconds": t0.elapsed().as_secs_f64(),
        "files": files,
    });
    crate::io::write_json(&dir.join("tail.json"), &meta)?;
    crate::render::viewer::write_folder_page(dir, &format!("tail probability of {text}"), summary.clone())?;
    set.commit()?;
    Ok(TailRun { tail, summary, files: files.map(String::from).to_vec(), meta })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tolerance::sampling::phi;

    #[test]
    fn form_is_exact_and_sampling_unbiased_on_a_linear_limit_state() {
        // g(u) = beta0 - a.u / |a|: the design point is beta0 a/|a|, P = Phi(-beta0).
        let a = [0.3, -1.2, 0.5];
        let an = norm(&a);
        for beta0 in [1.3, 3.0, 4.5] {
            let g = move |u: &[f64]| Some(beta0 - dot(&a, u) / an);
            let opts = TailOptions { max_samples: 1 << 16, rel_half_width: 0.05, seed: 7 };
            let Tail { form: f, sorm: s, sampled: m, .. } = estimate_limit_state(&g, 3, &opts).unwrap();
            assert!(f.converged);
            assert!((f.beta - beta0).abs() < 1e-6, "beta {} for {beta0}", f.beta);
            let exact = phi(-beta0);
            assert!((f.p / exact - 1.0).abs() < 1e-5);
            // A plane has no curvature: SORM is FORM.
            assert!(s.curvatures.iter().all(|c| c.abs() < 1e-6), "{:?}", s.curvatures);
            assert!((s.p / exact - 1.0).abs() < 1e-5);
            assert!(m.precise && m.p_lo <= exact && exact <= m.p_hi, "{exact} not in [{}, {}]", m.p_lo, m.p_hi);
        }
    }

    #[test]
    fn sorm_reads_the_curvature_of_a_paraboloid() {
        // g = beta0 - u_2 + c (u_0^2 + u_1^2) / 2: the surface u_2 = beta0 + c |v|^2 / 2 has the
        // curvatures c, c; Breitung: Phi(-beta0) / (1 + beta0 c).
        let (beta0, c) = (3.0, 0.2);
        let g = move |u: &[f64]| Some(beta0 - u[2] + 0.5 * c * (u[0] * u[0] + u[1] * u[1]));
        let Tail { form: f, sorm: s, sampled: m, .. } = estimate_limit_state(&g, 3, &TailOptions::default()).unwrap();
        assert!((f.beta - beta0).abs() < 1e-6);
        for k in &s.curvatures {
            assert!((k - c).abs() < 1e-3, "{:?}", s.curvatures);
        }
        assert!((s.p / (phi(-beta0) / (1.0 + beta0 * c)) - 1.0).abs() < 1e-3);
        // The exact P: u_2 - beta0 >= c R^2 / 2 with R^2 ~ chi2(2), independent of u_2:
        // P = E[Phi(-(beta0 + c R^2 / 2))] with R^2 = -2 ln U; by quadrature over U.
        let n = 200_000;
        let exact: f64 = (0..n)
            .map(|i| {
                let uu = (i as f64 + 0.5) / n as f64;
                phi(-(beta0 + c * (-2.0 * uu.ln()) / 2.0))
            })
            .sum::<f64>()
            / n as f64;
        assert!(m.p_lo <= exact && exact <= m.p_hi, "{exact} not in [{}, {}]", m.p_lo, m.p_hi);
    }

    #[test]
    fn a_nominally_unstable_design_has_no_tail() {
        let g = |u: &[f64]| Some(-1.0 - u[0]);
        let e = estimate_limit_state(&g, 2, &TailOptions::default()).unwrap_err();
        assert!(e.to_string().contains("not stable"), "{e}");
    }
}
