//! The one definition of the rail / pantograph equations and their step, generic over the
//! precision; `shaders/rail.wgsl` is the same algorithm for one variant per invocation and
//! `tests/rail_gpu.rs` holds the two together.
//!
//! State: rail modal coordinates `q_n`, `q'_n` (see [`super::beam`]) and the pantograph's
//! deviation `d`, `d'` from its static state on the undeflected rail, where the contact force is
//! `F_s = F0 + c_a V^2`. With `x = V t` the contact point, the penetration beyond the static one is
//!
//! ```text
//! delta = G d - w(x, t) - z_r(x),      y = F_s / alpha + delta    (penetration)
//! f_c   = alpha y + beta max(y', 0)  while y > 0, else 0           (unilateral penalty)
//! q_n'' = phi_n(x) f_c - omega_n^2 q_n - c_n q_n' - sigma_n (k Q_r + c Q_r') / (m s)
//! M d'' + C d' + K d = -(f_c - F_s) G^T + (f_X - f_Xs) H^T
//! ```
//!
//! with `z_r(x)` the rail irregularity (the pantograph preset's wire profile), `y'` including
//! the convected slope `V w_x`, and `f_X` the pantograph's own friction law (zero work for the
//! vertical lumped models). Fixed-step RK4: the penalty force is continuous in the state, only
//! its slope jumps at a contact switch, so no switch location is needed here (the time-step
//! convergence test bounds what that costs).
//!
//! Every step samples the force at the step's start (stage 1), feeds the 20 Hz filter and, inside
//! the window, the statistics.

#![allow(clippy::needless_range_loop)]

use crate::model::laws;
use crate::model::System;
use crate::precision::Real;

use super::beam::ModalBeam;
use super::stats::{butterworth4, Biquad, ContactStats, SignalStats, FILTER_HZ};
use super::{RailError, RailModel, MAX_SPANS};

/// A run whose contact force exceeds this, or whose rail or pantograph moves further than
/// [`DIVERGED_DISPLACEMENT_M`] from its static state, has blown up (the model describes
/// millimetres): it is flagged `non_finite`, never reported. `shaders/rail.wgsl` uses the same.
pub const DIVERGED_FORCE_N: f64 = 1e9;
/// The statistics window must hold at least this many samples and last this long (five
/// periods of the 20 Hz filter), or its mean and standard deviation say nothing.
pub const MIN_WINDOW_SAMPLES: u64 = 100;
pub const MIN_WINDOW_S: f64 = 5.0 / FILTER_HZ;

/// Start value of running extrema (min at +this, max at -this) on both backends; a maximum
/// still below -this/10 at the end saw no sample (reported NaN).
pub const EXTREMUM_SENTINEL: f64 = 1e30;

/// A running maximum that saw a sample, else NaN.
pub fn seen_max(v: f64) -> f64 {
    if v > -0.1 * EXTREMUM_SENTINEL {
        v
    } else {
        f64::NAN
    }
}
pub const DIVERGED_DISPLACEMENT_M: f64 = 1.0;

/// Most pantograph DOFs a rail run carries.
pub const MAX_PANTO_DOF: usize = 8;

/// A run's constants in f64: what both backends are built from.
#[derive(Debug, Clone)]
pub struct RailSetup {
    pub beam: ModalBeam,
    pub speed: f64,
    pub dt: f64,
    /// Steps integrated; samples are taken at steps `0..=steps`.
    pub steps: u64,
    /// Samples `window.0..=window.1` enter the statistics.
    pub window: (u64, u64),
    pub f_static: f64,
    pub alpha: f64,
    pub beta: f64,
    pub np: usize,
    /// `M^-1 K`, `M^-1 C` (row-major `np x np`), `M^-1 G^T`, `M^-1 H^T`, `G`, `H`.
    pub a_k: Vec<f64>,
    pub a_c: Vec<f64>,
    pub m_g: Vec<f64>,
    pub m_h: Vec<f64>,
    pub g: Vec<f64>,
    pub h: Vec<f64>,
    /// Friction: |mu|, Stribeck A, v_s, eps, the base sliding velocity, static friction force.
    pub mu_abs: f64,
    pub stribeck_a: f64,
    pub stribeck_v: f64,
    pub v_eps: f64,
    pub v_base: f64,
    pub f_x_static: f64,
    /// Irregularity amplitude (m) and wavenumber (rad/m).
    pub irr_amp: f64,
    pub irr_k: f64,
    pub filter: [Biquad; 2],
}

/// The highest `omega dt` accepted: RK4's stability limit on the imaginary axis is 2.83.
pub const MAX_OMEGA_DT: f64 = 2.0;
/// The highest `c dt` accepted for the damping rates: RK4's limit on the real axis is 2.79.
pub const MAX_DAMP_DT: f64 = 2.0;

impl RailSetup {
    pub fn new(model: &RailModel, dt: f64) -> Result<RailSetup, RailError> {
        model.check()?;
        if !(dt.is_finite() && dt > 0.0 && dt <= 1e-3) {
            return Err(RailError(format!("dt = {} s: expected 0 < dt <= 1e-3 s", crate::io::num(dt))));
        }
        let sys: System = model.pantograph.system().map_err(|e| RailError(e.to_string()))?;
        let np = sys.ndof();
        if np > MAX_PANTO_DOF {
            return Err(RailError(format!("the pantograph has {np} DOFs: at most {MAX_PANTO_DOF} ride on a rail")));
        }
        let beam = ModalBeam::new(&model.geometry());
        // Bounds of the largest stiffness and damping eigenvalues (per unit modal mass): the
        // diagonal, one rank-one support term per residue class (at most ceil(N / Ns) modes
        // each), and the contact spring and damper on the rail (phi_hat^2 N) and on the
        // pantograph (G M^-1 G^T).
        let (n, ns) = (beam.n_modes() as f64, beam.geometry.n_spans as f64);
        let per_class = (n / ns).ceil();
        let minv = sys.mass.clone().try_inverse().ok_or_else(|| RailError("singular pantograph mass matrix".into()))?;
        let minv_g = (sys.g.transpose() * &minv * &sys.g)[(0, 0)];
        let contact = beam.phi_hat * beam.phi_hat * n + minv_g;
        let w2 =
            beam.omega2.iter().cloned().fold(0.0, f64::max) + beam.k_class * per_class + sys.contact.alpha * contact;
        let w_max = w2.sqrt();
        let c_max =
            beam.damp.iter().cloned().fold(0.0, f64::max) + beam.c_class * per_class + sys.contact.beta * contact;
        if c_max * dt > MAX_DAMP_DT {
            return Err(RailError(format!(
                "dt = {dt} s is too coarse for the rail's damping (largest rate {c_max:.3e} 1/s, c dt = {:.2}): \
                 expected c dt <= {MAX_DAMP_DT} (dt <= {:.2e} s)",
                c_max * dt,
                MAX_DAMP_DT / c_max
            )));
        }
        if w_max * dt > MAX_OMEGA_DT {
            return Err(RailError(format!(
                "dt = {dt} s is too coarse for the highest rail mode with supports and contact ({:.0} Hz, omega dt \
                 = {:.2}): expected omega dt <= {MAX_OMEGA_DT} (dt <= {:.2e} s), or fewer modes",
                w_max / (2.0 * std::f64::consts::PI),
                w_max * dt,
                MAX_OMEGA_DT / w_max
            )));
        }
        let speed = model.speed();
        // The irregularity passes the contact at V / wavelength: unsampled, it reads as a flat rail.
        let (amp, wavelength_m) = (sys.wire.amplitude_m, sys.wire.wavelength_m);
        if amp != 0.0 && wavelength_m < crate::sim::admissible::MIN_STEPS_PER_WIRE_PERIOD * speed * dt {
            let e = crate::sim::admissible::Inadmissible::WireUnresolved { dt, wavelength_m, speed_m_per_s: speed };
            return Err(RailError(e.to_string()));
        }
        let (x_from, x_to) = model.window_m();
        let steps_f = (x_to / (speed * dt)).floor();
        if steps_f > (1u64 << 26) as f64 {
            return Err(RailError(format!(
                "{} steps ({} s at dt = {} s): expected at most 2^26; use a larger dt or a shorter section",
                crate::io::sig4(steps_f),
                crate::io::sig4(x_to / speed),
                crate::io::num(dt)
            )));
        }
        let steps = steps_f as u64;
        let window = ((x_from / (speed * dt)).ceil() as u64, steps);
        if window.0 > window.1 {
            return Err(RailError(format!(
                "the statistics window {x_from} m to {x_to} m holds no sample at {speed} m/s and dt = {dt} s: expected \
                 a longer window or a smaller dt"
            )));
        }
        let samples = window.1 - window.0 + 1;
        if samples < MIN_WINDOW_SAMPLES || samples as f64 * dt < MIN_WINDOW_S {
            return Err(RailError(format!(
                "the statistics window {x_from} m to {x_to} m is crossed in {:.3e} s ({samples} samples at {speed} m/s and \
                 dt = {dt} s): the {FILTER_HZ} Hz statistics need at least {MIN_WINDOW_S} s and {MIN_WINDOW_SAMPLES} \
                 samples; expected a lower speed or a longer section",
                samples as f64 * dt
            )));
        }
        let flat = |m: nalgebra::DMatrix<f64>| -> Vec<f64> {
            (0..np).flat_map(|r| (0..np).map(move |c| (r, c))).map(|(r, c)| m[(r, c)]).collect()
        };
        let f_static = model.static_force_n();
        let fr = sys.friction;
        let v_base = fr.base_sliding_velocity();
        Ok(RailSetup {
            speed,
            dt,
            steps,
            window,
            f_static,
            alpha: sys.contact.alpha,
            beta: sys.contact.beta,
            np,
            a_k: flat(&minv * &sys.stiffness),
            a_c: flat(&minv * &sys.damping),
            m_g: (&minv * &sys.g).as_slice().to_vec(),
            m_h: (&minv * &sys.h).as_slice().to_vec(),
            g: sys.g.as_slice().to_vec(),
            h: sys.h.as_slice().to_vec(),
            mu_abs: fr.mu.abs(),
            stribeck_a: fr.stribeck_a,
            stribeck_v: fr.stribeck_v,
            v_eps: fr.v_eps,
            v_base,
            f_x_static: fr.force(v_base, f_static),
            irr_amp: sys.wire.amplitude_m,
            irr_k: 2.0 * std::f64::consts::PI / sys.wire.wavelength_m,
            filter: butterworth4(FILTER_HZ, 1.0 / dt),
            beam,
        })
    }

    pub fn n_modes(&self) -> usize {
        self.beam.n_modes()
    }

    pub fn t_end(&self) -> f64 {
        self.steps as f64 * self.dt
    }
}

/// One sample of a run, for histories.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub t: f64,
    pub x: f64,
    pub f_c: f64,
    pub f_filtered: f64,
    /// Pantograph contact-point displacement from its static position, m.
    pub z_panto: f64,
    /// Rail displacement at the contact point, m.
    pub w_rail: f64,
}

/// The setup in the run's precision.
struct Consts<T> {
    n: usize,
    np: usize,
    ns: usize,
    phi_hat: T,
    k_x: T,
    speed: T,
    omega2: Vec<T>,
    damp: Vec<T>,
    /// Class and sign of pattern slot `p` (mode `n = p + 1` mod `2 Ns`).
    pat_class: Vec<usize>,
    pat_sign: Vec<T>,
    mode_n: Vec<T>,
    k_class: T,
    c_class: T,
    y_static: T,
    f_static: T,
    alpha: T,
    beta: T,
    a_k: Vec<T>,
    a_c: Vec<T>,
    m_g: Vec<T>,
    m_h: Vec<T>,
    g: Vec<T>,
    h: Vec<T>,
    mu_abs: T,
    str_a: T,
    inv_vs: T,
    eps2: T,
    v_base: T,
    f_x_static: T,
    e_v: T,
    irr_amp: T,
    irr_k: T,
}

impl<T: Real> Consts<T> {
    fn new(s: &RailSetup) -> Self {
        let c = T::c;
        let v = |x: &[f64]| x.iter().map(|&a| c(a)).collect::<Vec<T>>();
        let b = &s.beam;
        Consts {
            n: b.n_modes(),
            np: s.np,
            ns: b.geometry.n_spans,
            phi_hat: c(b.phi_hat),
            k_x: c(b.k_x),
            speed: c(s.speed),
            omega2: v(&b.omega2),
            damp: v(&b.damp),
            pat_class: (0..2 * b.geometry.n_spans).map(|p| b.pattern(p).0 as usize).collect(),
            pat_sign: (0..2 * b.geometry.n_spans).map(|p| c(b.pattern(p).1)).collect(),
            mode_n: (1..=b.n_modes()).map(|n| c(n as f64)).collect(),
            k_class: c(b.k_class),
            c_class: c(b.c_class),
            y_static: c(s.f_static / s.alpha),
            f_static: c(s.f_static),
            alpha: c(s.alpha),
            beta: c(s.beta),
            a_k: v(&s.a_k),
            a_c: v(&s.a_c),
            m_g: v(&s.m_g),
            m_h: v(&s.m_h),
            g: v(&s.g),
            h: v(&s.h),
            mu_abs: c(s.mu_abs),
            str_a: c(s.stribeck_a),
            inv_vs: c(1.0 / s.stribeck_v),
            eps2: c(s.v_eps * s.v_eps),
            v_base: c(s.v_base),
            f_x_static: c(s.f_x_static),
            e_v: c((-s.speed / s.stribeck_v).exp()),
            irr_amp: c(s.irr_amp),
            irr_k: c(s.irr_k),
        }
    }
}

/// What stage 1 of a step reports about the state at the step's start.
#[derive(Clone, Copy)]
struct Contact<T> {
    f_c: T,
    w_c: T,
    z_p: T,
}

/// Independent accumulators of the modal sums: a fixed, deterministic summation order that
/// still lets the sums vectorise (a single float accumulator is a serial dependency chain).
const W: usize = 8;

/// `sin(n theta)`, `n cos(n theta)` for `n = 1..N`, by `W` interleaved rotation chains (each
/// advancing by `W theta`) so the recurrence vectorises instead of chaining `N` dependent steps.
#[inline(always)]
fn trig<T: Real>(c: &Consts<T>, t: T, sines: &mut [T], ncos: &mut [T]) {
    let th = c.k_x * c.speed * t;
    let (s1, c1) = th.sin_cos();
    let mut s = [T::zero(); W];
    let mut co = [T::zero(); W];
    let (mut a, mut b) = (s1, c1);
    for l in 0..W {
        s[l] = a;
        co[l] = b;
        let an = a * c1 + b * s1;
        b = b * c1 - a * s1;
        a = an;
    }
    // After W rotations (a, b) = (sin, cos) of (W + 1) theta; one step back gives W theta.
    let (sw, cw) = (a * c1 - b * s1, b * c1 + a * s1);
    for ((sb, cb), nb) in sines.chunks_mut(W).zip(ncos.chunks_mut(W)).zip(c.mode_n.chunks(W)) {
        for l in 0..sb.len() {
            sb[l] = s[l];
            cb[l] = co[l] * nb[l];
        }
        for l in 0..W {
            let sn = s[l] * cw + co[l] * sw;
            co[l] = co[l] * cw - s[l] * sw;
            s[l] = sn;
        }
    }
}

/// Right-hand side `dx = f(t, x)` given the trigonometric tables of `t` (see [`trig`]).
/// `pat_q`, `pat_v` are scratch of `2 Ns`: the per-residue sums of the support classes.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn rhs<T: Real>(
    c: &Consts<T>,
    t: T,
    x: &[T],
    dx: &mut [T],
    sines: &[T],
    ncos: &[T],
    pat_q: &mut [T],
    pat_v: &mut [T],
) -> Contact<T> {
    let (n, np) = (c.n, c.np);
    let (q, rest) = x.split_at(n);
    let (qd, rest) = rest.split_at(n);
    let (d, dd) = rest.split_at(np);
    let xc = c.speed * t;
    let p2 = 2 * c.ns;
    let (mut a0, mut a1, mut a2) = ([T::zero(); W], [T::zero(); W], [T::zero(); W]);
    for ((sb, cb), (qb, vb)) in sines.chunks(W).zip(ncos.chunks(W)).zip(q.chunks(W).zip(qd.chunks(W))) {
        for l in 0..sb.len() {
            a0[l] = a0[l] + sb[l] * qb[l];
            a1[l] = a1[l] + sb[l] * vb[l];
            a2[l] = a2[l] + cb[l] * qb[l];
        }
    }
    let sum = |a: [T; W]| a.iter().fold(T::zero(), |s, &v| s + v);
    let wc = sum(a0) * c.phi_hat;
    let wcd = sum(a1) * c.phi_hat;
    let wx = sum(a2) * c.phi_hat * c.k_x;
    // Support classes: the (class, sign) pattern repeats every 2 Ns modes, so the class sums are
    // sums of whole periods (element-wise, vectorisable), folded once: Q_r = P_r - P_(2Ns-r).
    pat_q[..p2].fill(T::zero());
    pat_v[..p2].fill(T::zero());
    for (qb, vb) in q.chunks(p2).zip(qd.chunks(p2)) {
        for p in 0..qb.len() {
            pat_q[p] = pat_q[p] + qb[p];
            pat_v[p] = pat_v[p] + vb[p];
        }
    }
    // pat index p holds mode n = p + 1 (mod 2 Ns); fold into the support force per pattern slot.
    let mut fsup = [T::zero(); 2 * MAX_SPANS];
    for p in 0..p2 {
        let k = c.pat_class[p];
        if k != 0 {
            let (pp, pm) = (k - 1, p2 - k - 1);
            let qr = pat_q[pp] - pat_q[pm];
            let vr = pat_v[pp] - pat_v[pm];
            fsup[p] = c.pat_sign[p] * (c.k_class * qr + c.c_class * vr);
        }
    }

    // Uniform branches (the same for a whole run): skip transcendental calls that are unused.
    let (zs, zc) = if c.irr_amp != T::zero() { (c.irr_k * xc).sin_cos() } else { (T::zero(), T::zero()) };
    let (mut gd, mut gdd, mut hdd) = (T::zero(), T::zero(), T::zero());
    for i in 0..np {
        gd = gd + c.g[i] * d[i];
        gdd = gdd + c.g[i] * dd[i];
        hdd = hdd + c.h[i] * dd[i];
    }
    let y = c.y_static + gd - wc - c.irr_amp * zs;
    let yd = gdd - wcd - c.speed * (wx + c.irr_amp * c.irr_k * zc);
    let f_c = laws::contact_force(c.alpha, c.beta, y, yd);
    let vs = c.v_base + hdd;
    // Uniform for the run: no friction work at all where mu = 0.
    let f_x = if c.mu_abs != T::zero() {
        -laws::friction_factor(c.mu_abs, vs, c.eps2, c.str_a, c.inv_vs, c.e_v) * f_c
    } else {
        T::zero()
    };
    let (fz, fx) = (f_c - c.f_static, f_x - c.f_x_static);

    let (dq, rest) = dx.split_at_mut(n);
    let (dqd, rest) = rest.split_at_mut(n);
    let (dd_out, ddd) = rest.split_at_mut(np);
    dq.copy_from_slice(qd);
    let fphi = f_c * c.phi_hat;
    for ((ob, sb), ((qb, vb), (kb, cb))) in dqd
        .chunks_mut(p2)
        .zip(sines.chunks(p2))
        .zip(q.chunks(p2).zip(qd.chunks(p2)).zip(c.omega2.chunks(p2).zip(c.damp.chunks(p2))))
    {
        for p in 0..ob.len() {
            ob[p] = fphi * sb[p] - kb[p] * qb[p] - cb[p] * vb[p] - fsup[p];
        }
    }
    dd_out.copy_from_slice(dd);
    for r in 0..np {
        let mut a = -fz * c.m_g[r] + fx * c.m_h[r];
        for k in 0..np {
            a = a - c.a_k[r * np + k] * d[k] - c.a_c[r * np + k] * dd[k];
        }
        ddd[r] = a;
    }
    Contact { f_c, w_c: wc, z_p: gd }
}

/// A compensated (Kahan) sum: f32 sums of 10^7 squared forces would otherwise drop terms.
#[derive(Clone, Copy)]
struct Kahan<T> {
    s: T,
    c: T,
}

impl<T: Real> Kahan<T> {
    fn zero() -> Self {
        Kahan { s: T::zero(), c: T::zero() }
    }

    #[inline(always)]
    fn add(&mut self, x: T) {
        let y = x - self.c;
        let t = self.s + y;
        self.c = (t - self.s) - y;
        self.s = t;
    }
}

/// Statistics accumulated in the run's precision (shifted by `F_s` against cancellation,
/// compensated sums; `shaders/rail.wgsl` does the same).
struct Acc<T> {
    n: u64,
    sum: Kahan<T>,
    sum2: Kahan<T>,
    min: T,
    max: T,
    fsum: Kahan<T>,
    fsum2: Kahan<T>,
    fmin: T,
    fmax: T,
    loss: u64,
    uplift_support: T,
    uplift_contact: T,
}

/// A 2-section filter state (transposed direct form II).
struct Filter<T> {
    b: [[T; 5]; 2],
    z: [[T; 2]; 2],
}

impl<T: Real> Filter<T> {
    fn new(sections: &[Biquad; 2]) -> Self {
        let c = T::c;
        let b = sections.map(|s| [c(s.b0), c(s.b1), c(s.b2), c(s.a1), c(s.a2)]);
        Filter { b, z: [[T::zero(); 2]; 2] }
    }

    fn push(&mut self, mut x: T) -> T {
        for k in 0..2 {
            let [b0, b1, b2, a1, a2] = self.b[k];
            let y = b0 * x + self.z[k][0];
            self.z[k][0] = b1 * x - a1 * y + self.z[k][1];
            self.z[k][1] = b2 * x - a2 * y;
            x = y;
        }
        x
    }
}

/// Rail displacement at support `j` from the pattern sums of stage 1:
/// `phi_hat sum_r sin(pi r j / Ns) Q_r`, `Q_r = P_(r-1) - P_(2Ns-r-1)`.
fn support_displacement<T: Real>(c: &Consts<T>, pat_q: &[T], j: usize) -> T {
    let th = T::c(std::f64::consts::PI * j as f64 / c.ns as f64);
    let (s1, c1) = th.sin_cos();
    let (mut s, mut co) = (s1, c1);
    let mut w = T::zero();
    for r in 1..c.ns {
        w = w + s * (pat_q[r - 1] - pat_q[2 * c.ns - r - 1]);
        let s_next = s * c1 + co * s1;
        co = co * c1 - s * s1;
        s = s_next;
    }
    w * c.phi_hat
}

/// Integrate one run; `record` sees every sample (history runs), `None` for ensembles.
/// Compiled twice: for AVX2 + FMA (taken when the CPU has them, checked at run time) and for
/// the baseline target, like `sim::kernel::run_block`.
pub fn run<T: Real>(setup: &RailSetup, record: Option<&mut dyn FnMut(Sample)>) -> ContactStats {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports AVX2 and FMA, checked just above.
            return unsafe { run_avx2::<T>(setup, record) };
        }
    }
    run_generic::<T>(setup, record)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn run_avx2<T: Real>(setup: &RailSetup, record: Option<&mut dyn FnMut(Sample)>) -> ContactStats {
    run_generic::<T>(setup, record)
}

#[inline(always)]
fn run_generic<T: Real>(setup: &RailSetup, mut record: Option<&mut dyn FnMut(Sample)>) -> ContactStats {
    let c = Consts::<T>::new(setup);
    // The integrated state: rail q, q', then pantograph d, d', in one vector.
    let len = 2 * c.n + 2 * c.np;
    let mut x = vec![T::zero(); len];
    let (mut k1, mut k2, mut k3, mut k4, mut tmp) =
        (vec![T::zero(); len], vec![T::zero(); len], vec![T::zero(); len], vec![T::zero(); len], vec![T::zero(); len]);
    // Trig tables at the step's start, middle and end: stages 2 and 3 share the middle, and the
    // end is the next step's start.
    let (mut s0, mut c0) = (vec![T::zero(); c.n], vec![T::zero(); c.n]);
    let (mut sh, mut ch) = (vec![T::zero(); c.n], vec![T::zero(); c.n]);
    let (mut s1, mut c1) = (vec![T::zero(); c.n], vec![T::zero(); c.n]);
    trig(&c, T::zero(), &mut s0, &mut c0);
    let (mut pat_q, mut pat_v) = ([T::zero(); 2 * MAX_SPANS], [T::zero(); 2 * MAX_SPANS]);
    let mut filt = Filter::new(&setup.filter);
    let big = T::c(EXTREMUM_SENTINEL);
    let mut acc = Acc {
        n: 0,
        sum: Kahan::zero(),
        sum2: Kahan::zero(),
        min: big,
        max: -big,
        fsum: Kahan::zero(),
        fsum2: Kahan::zero(),
        fmin: big,
        fmax: -big,
        loss: 0,
        uplift_support: -big,
        uplift_contact: -big,
    };
    let dt = T::c(setup.dt);
    let half = T::c(0.5) * dt;
    let sixth = dt / T::c(6.0);
    let span = setup.beam.geometry.span_m;
    let mut non_finite = false;
    for k in 0..=setup.steps {
        let t = T::c(k as f64 * setup.dt);
        let ct = rhs(&c, t, &x, &mut k1, &s0, &c0, &mut pat_q, &mut pat_v);
        let bounded = ct.f_c <= T::c(DIVERGED_FORCE_N)
            && ct.w_c.abs() <= T::c(DIVERGED_DISPLACEMENT_M)
            && ct.z_p.abs() <= T::c(DIVERGED_DISPLACEMENT_M);
        if !(ct.f_c.is_finite() && ct.w_c.is_finite() && ct.z_p.is_finite() && bounded) {
            non_finite = true;
            break;
        }
        let fdev = ct.f_c - c.f_static;
        let ff = filt.push(fdev);
        if k >= setup.window.0 && k <= setup.window.1 {
            acc.n += 1;
            acc.sum.add(fdev);
            acc.sum2.add(fdev * fdev);
            acc.min = acc.min.min(ct.f_c);
            acc.max = acc.max.max(ct.f_c);
            acc.fsum.add(ff);
            acc.fsum2.add(ff * ff);
            acc.fmin = acc.fmin.min(ff + c.f_static);
            acc.fmax = acc.fmax.max(ff + c.f_static);
            if ct.f_c <= T::zero() {
                acc.loss += 1;
            }
            acc.uplift_contact = acc.uplift_contact.max(ct.w_c);
            // Nearest support, as floor(x / s + 1/2) (WGSL's round() rounds halves to even).
            let xs = (c.speed * t).f64();
            let j = (xs / span + 0.5).floor() as usize;
            if (1..c.ns).contains(&j) {
                acc.uplift_support = acc.uplift_support.max(support_displacement(&c, &pat_q, j));
            }
        }
        if let Some(rec) = record.as_mut() {
            rec(Sample {
                t: t.f64(),
                x: (c.speed * t).f64(),
                f_c: ct.f_c.f64(),
                f_filtered: (ff + c.f_static).f64(),
                z_panto: ct.z_p.f64(),
                w_rail: ct.w_c.f64(),
            });
        }
        if k == setup.steps {
            break;
        }
        let (th, t1) = (t + half, T::c((k + 1) as f64 * setup.dt));
        trig(&c, th, &mut sh, &mut ch);
        trig(&c, t1, &mut s1, &mut c1);
        for i in 0..len {
            tmp[i] = x[i] + half * k1[i];
        }
        rhs(&c, th, &tmp, &mut k2, &sh, &ch, &mut pat_q, &mut pat_v);
        for i in 0..len {
            tmp[i] = x[i] + half * k2[i];
        }
        rhs(&c, th, &tmp, &mut k3, &sh, &ch, &mut pat_q, &mut pat_v);
        for i in 0..len {
            tmp[i] = x[i] + dt * k3[i];
        }
        rhs(&c, t1, &tmp, &mut k4, &s1, &c1, &mut pat_q, &mut pat_v);
        std::mem::swap(&mut s0, &mut s1);
        std::mem::swap(&mut c0, &mut c1);
        for i in 0..len {
            x[i] = x[i] + sixth * (k1[i] + T::c(2.0) * (k2[i] + k3[i]) + k4[i]);
        }
    }
    finish(&acc, setup.f_static, non_finite)
}

fn finish<T: Real>(a: &Acc<T>, shift: f64, non_finite: bool) -> ContactStats {
    let n = a.n.max(1) as f64;
    // A window that passes no support (or no sample) leaves the sentinel: report NaN.
    let seen = |v: T| seen_max(v.f64());
    ContactStats {
        raw: SignalStats::from_sums(n, shift, a.sum.s.f64(), a.sum2.s.f64(), a.min.f64(), a.max.f64()),
        filtered: SignalStats::from_sums(n, shift, a.fsum.s.f64(), a.fsum2.s.f64(), a.fmin.f64(), a.fmax.f64()),
        contact_loss_pct: 100.0 * a.loss as f64 / n,
        uplift_at_support_m: seen(a.uplift_support),
        uplift_at_contact_m: seen(a.uplift_contact),
        samples: a.n,
        non_finite,
    }
}
