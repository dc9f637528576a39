//! The integrator, written once over a block of `L` lanes (variants) in precision `T`.
//!
//! Lanes are the innermost array dimension (`[T; L]`), so every loop over lanes is a straight
//! SIMD loop: the CPU backend runs blocks of 8 (f32) or 4 (f64) variants, the history recorder
//! and the scalar baseline run blocks of 1. `shaders/integrate.wgsl` is the same algorithm for
//! one lane per invocation; `tests/gpu_cpu.rs` holds the two together.
//!
//! The state integrated is the deviation from the static sliding state (`q = q_s + e`), and
//! contact and friction forces enter as deviations from their static values: in f32 the
//! motion is then rounded relative to its own size, not to the static offsets, which are up
//! to 10^4 times larger (seen here: crossing times drifting by 5 % once the envelope had decayed
//! to 1 %, when q itself was integrated).
//!
//! Step: an RK4 trial of `dt` for every lane in the contact state it starts in; a lane whose
//! trial ends in the other state is redone alone with the switch instant bisected. Inside
//! contact the damping term is `beta max(y', 0)`, continuous in the state, so only the contact
//! switches themselves (where the force jumps on impact) need locating.

// Lane loops index several parallel arrays at once (`acc[l] = a[i][l] * q[i][l]`): that is the
// shape LLVM vectorises, and iterator chains over four arrays would hide it.
#![allow(clippy::needless_range_loop)]

use num_traits::Float;

use super::batch::{SysData, VarData, MAX_DOF};
use super::{Accum, RunConfig};

/// Floating-point type of a run.
pub trait Real: Float + Default + Send + Sync + std::fmt::Debug + 'static {
    fn c(x: f64) -> Self;
    fn f64(self) -> f64;
}

impl Real for f32 {
    #[inline(always)]
    fn c(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn f64(self) -> f64 {
        self as f64
    }
}

impl Real for f64 {
    #[inline(always)]
    fn c(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn f64(self) -> f64 {
        self
    }
}

type V<T, const L: usize> = [T; L];
type Vn<T, const L: usize> = [[T; L]; MAX_DOF];

/// Contact states. The right-hand side is continuous inside each; it jumps between them
/// (an impact starts with `f_c = beta y' > 0`).
pub const SEPARATED: u8 = 0;
pub const CONTACT: u8 = 1;

/// Most contact switches located inside one step; later ones in the same step are taken at
/// the step's end.
pub const MAX_EVENTS_PER_STEP: u32 = 4;

#[inline(always)]
pub fn mode_of<T: Real>(y: T) -> u8 {
    if y > T::zero() {
        CONTACT
    } else {
        SEPARATED
    }
}

/// A block's systems, lane-interleaved.
#[derive(Clone)]
pub struct BlockSys<T, const L: usize> {
    pub n: usize,
    ak: [Vn<T, L>; MAX_DOF],
    ac: [Vn<T, L>; MAX_DOF],
    mg: Vn<T, L>,
    mh: Vn<T, L>,
    g: Vn<T, L>,
    h: Vn<T, L>,
    jxk: Vn<T, L>,
    jxc: Vn<T, L>,
    jzk: Vn<T, L>,
    jzc: Vn<T, L>,
    jx_mg: V<T, L>,
    jx_mh: V<T, L>,
    jz_mg: V<T, L>,
    jz_mh: V<T, L>,
}

/// A block's per-variant scalars, lane-interleaved.
#[derive(Clone)]
pub struct BlockVar<T, const L: usize> {
    alpha: V<T, L>,
    beta: V<T, L>,
    /// Static penetration y_s, static contact force f_cs = alpha y_s and static friction
    /// factor S0 = mu_k(V) sgn(v_base): the state the deviations are measured from.
    y_s: V<T, L>,
    f_cs: V<T, L>,
    s0: V<T, L>,
    v_base: V<T, L>,
    mu_abs: V<T, L>,
    eps2: V<T, L>,
    str_a: V<T, L>,
    inv_vs: V<T, L>,
    /// exp(-V / v_s): makes mu_k(V) = |mu| exactly.
    e_v: V<T, L>,
    wire_amp: V<T, L>,
    /// Wire phase rate k V (rad/s).
    wire_w: V<T, L>,
    probe: Vn<T, L>,
    /// Any lane with Stribeck friction / a wire profile: skips exp and sin where none has.
    any_stribeck: bool,
    any_wire: bool,
}

/// Positions and velocities of a block.
#[derive(Clone, Copy)]
pub struct State<T, const L: usize> {
    pub q: Vn<T, L>,
    pub qd: Vn<T, L>,
}

/// Contact and friction quantities of one evaluation of the right-hand side: totals, and
/// deviations from the static state (what drives the deviation state).
#[derive(Clone, Copy)]
pub struct Forces<T, const L: usize> {
    pub y: V<T, L>,
    pub yd: V<T, L>,
    pub fc: V<T, L>,
    pub fx: V<T, L>,
    pub dfc: V<T, L>,
    pub dfx: V<T, L>,
}

fn zero<T: Real, const L: usize>() -> V<T, L> {
    [T::zero(); L]
}

fn zero_n<T: Real, const L: usize>() -> Vn<T, L> {
    [[T::zero(); L]; MAX_DOF]
}

impl<T: Real, const L: usize> BlockSys<T, L> {
    pub fn gather(systems: &[&SysData; L]) -> Self {
        let mut b = BlockSys {
            n: systems.iter().map(|s| s.n).max().unwrap_or(1),
            ak: [zero_n(); MAX_DOF],
            ac: [zero_n(); MAX_DOF],
            mg: zero_n(),
            mh: zero_n(),
            g: zero_n(),
            h: zero_n(),
            jxk: zero_n(),
            jxc: zero_n(),
            jzk: zero_n(),
            jzc: zero_n(),
            jx_mg: zero(),
            jx_mh: zero(),
            jz_mg: zero(),
            jz_mh: zero(),
        };
        for (l, s) in systems.iter().enumerate() {
            for i in 0..MAX_DOF {
                for j in 0..MAX_DOF {
                    b.ak[i][j][l] = T::c(s.ak[i][j]);
                    b.ac[i][j][l] = T::c(s.ac[i][j]);
                }
                b.mg[i][l] = T::c(s.mg[i]);
                b.mh[i][l] = T::c(s.mh[i]);
                b.g[i][l] = T::c(s.g[i]);
                b.h[i][l] = T::c(s.h[i]);
                b.jxk[i][l] = T::c(s.jxk[i]);
                b.jxc[i][l] = T::c(s.jxc[i]);
                b.jzk[i][l] = T::c(s.jzk[i]);
                b.jzc[i][l] = T::c(s.jzc[i]);
            }
            b.jx_mg[l] = T::c(s.jx_mg);
            b.jx_mh[l] = T::c(s.jx_mh);
            b.jz_mg[l] = T::c(s.jz_mg);
            b.jz_mh[l] = T::c(s.jz_mh);
        }
        b
    }
}

impl<T: Real, const L: usize> BlockVar<T, L> {
    pub fn gather(vars: &[&VarData; L]) -> Self {
        let f = |g: &dyn Fn(&VarData) -> f64| {
            let mut o = [T::zero(); L];
            for (l, v) in vars.iter().enumerate() {
                o[l] = T::c(g(v));
            }
            o
        };
        BlockVar {
            alpha: f(&|v| v.alpha),
            beta: f(&|v| v.beta),
            y_s: f(&|v| v.y_static),
            f_cs: f(&VarData::f_cs),
            s0: f(&VarData::s0),
            v_base: f(&|v| v.v_base),
            mu_abs: f(&|v| v.mu_abs),
            eps2: f(&|v| v.v_eps * v.v_eps),
            str_a: f(&|v| v.stribeck_a),
            inv_vs: f(&|v| 1.0 / v.stribeck_v),
            e_v: f(&VarData::e_v),
            wire_amp: f(&|v| v.wire_amp),
            wire_w: f(&VarData::wire_w),
            probe: {
                let mut p = zero_n();
                for (l, v) in vars.iter().enumerate() {
                    for i in 0..MAX_DOF {
                        p[i][l] = T::c(v.probe[i]);
                    }
                }
                p
            },
            any_stribeck: vars.iter().any(|v| v.stribeck_a != 0.0),
            any_wire: vars.iter().any(|v| v.wire_amp != 0.0),
        }
    }
}

impl<T: Real, const L: usize> State<T, L> {
    pub fn gather(vars: &[&VarData; L]) -> Self {
        let mut s = State { q: zero_n(), qd: zero_n() };
        for (l, v) in vars.iter().enumerate() {
            for i in 0..MAX_DOF {
                s.q[i][l] = T::c(v.q0[i]);
                s.qd[i][l] = T::c(v.qd0[i]);
            }
        }
        s
    }

    pub fn lane(&self, l: usize) -> State<T, 1> {
        let mut s = State { q: [[T::zero(); 1]; MAX_DOF], qd: [[T::zero(); 1]; MAX_DOF] };
        for i in 0..MAX_DOF {
            s.q[i][0] = self.q[i][l];
            s.qd[i][0] = self.qd[i][l];
        }
        s
    }

    pub fn set_lane(&mut self, l: usize, s: &State<T, 1>) {
        for i in 0..MAX_DOF {
            self.q[i][l] = s.q[i][0];
            self.qd[i][l] = s.qd[i][0];
        }
    }
}

/// Penetration, contact force and friction of a state, for the per-lane contact factor `on`
/// (1 in contact, 0 separated).
#[inline(always)]
pub fn forces<T: Real, const L: usize>(
    s: &BlockSys<T, L>,
    v: &BlockVar<T, L>,
    t: T,
    x: &State<T, L>,
    on: &V<T, L>,
) -> Forces<T, L> {
    let n = s.n;
    let mut dev = zero::<T, L>();
    let mut yd = zero::<T, L>();
    let mut hv = v.v_base;
    for i in 0..n {
        for l in 0..L {
            dev[l] = s.g[i][l].mul_add(x.q[i][l], dev[l]);
            yd[l] = s.g[i][l].mul_add(x.qd[i][l], yd[l]);
            hv[l] = s.h[i][l].mul_add(x.qd[i][l], hv[l]);
        }
    }
    if v.any_wire {
        for l in 0..L {
            let ph = v.wire_w[l] * t;
            dev[l] = dev[l] - v.wire_amp[l] * ph.sin();
            yd[l] = yd[l] - v.wire_amp[l] * v.wire_w[l] * ph.cos();
        }
    }
    let mut f = Forces { y: zero(), yd, fc: zero(), fx: zero(), dfc: zero(), dfx: zero() };
    for l in 0..L {
        f.y[l] = v.y_s[l] + dev[l];
        // f_c - f_cs: alpha (y - y_s) + beta max(y', 0) in contact, -f_cs when separated.
        f.dfc[l] = on[l] * (v.alpha[l] * dev[l] + v.beta[l] * yd[l].max(T::zero())) + (on[l] - T::one()) * v.f_cs[l];
        f.fc[l] = v.f_cs[l] + f.dfc[l];
    }
    let mut sf = zero::<T, L>();
    for l in 0..L {
        sf[l] = v.mu_abs[l] * hv[l] / (hv[l] * hv[l] + v.eps2[l]).sqrt();
    }
    if v.any_stribeck {
        for l in 0..L {
            let st = v.str_a[l] * ((-hv[l].abs() * v.inv_vs[l]).exp() - v.e_v[l]);
            sf[l] = sf[l] * (T::one() + st);
        }
    }
    for l in 0..L {
        // f_X = -S f_c, S = mu_k(|v|) sgn(v); its deviation -(S df_c + (S - S0) f_cs).
        f.fx[l] = -sf[l] * f.fc[l];
        f.dfx[l] = -(sf[l] * f.dfc[l] + (sf[l] - v.s0[l]) * v.f_cs[l]);
    }
    f
}

/// Deviation-state derivative: (e', e'') = (e', -A_k e - A_c e' - (f_c - f_cs) m_g + (f_X - f_Xs) m_h).
#[inline(always)]
fn rhs<T: Real, const L: usize>(
    s: &BlockSys<T, L>,
    v: &BlockVar<T, L>,
    t: T,
    x: &State<T, L>,
    on: &V<T, L>,
) -> State<T, L> {
    let n = s.n;
    let f = forces(s, v, t, x, on);
    let mut d = State { q: x.qd, qd: zero_n() };
    for i in 0..n {
        for l in 0..L {
            d.qd[i][l] = f.dfx[l] * s.mh[i][l] - f.dfc[l] * s.mg[i][l];
        }
    }
    // Column order: for each j the n rows accumulate independently, so the multiply-adds
    // pipeline instead of waiting on one row's chain (latency-bound otherwise, measured 2x).
    for j in 0..n {
        for i in 0..n {
            for l in 0..L {
                d.qd[i][l] = (-s.ak[i][j][l]).mul_add(x.q[j][l], d.qd[i][l]);
            }
        }
    }
    for j in 0..n {
        for i in 0..n {
            for l in 0..L {
                d.qd[i][l] = (-s.ac[i][j][l]).mul_add(x.qd[j][l], d.qd[i][l]);
            }
        }
    }
    d
}

/// Accelerations q'' of every lane of a state in the given contact states (for histories).
pub fn accelerations<T: Real, const L: usize>(
    s: &BlockSys<T, L>,
    v: &BlockVar<T, L>,
    t: T,
    x: &State<T, L>,
    modes: &[u8; L],
) -> Vn<T, L> {
    rhs(s, v, t, x, &contact_factor(modes)).qd
}

#[inline(always)]
fn axpy<T: Real, const L: usize>(n: usize, x: &State<T, L>, h: T, d: &State<T, L>) -> State<T, L> {
    let mut o = *x;
    for i in 0..n {
        for l in 0..L {
            o.q[i][l] = h.mul_add(d.q[i][l], x.q[i][l]);
            o.qd[i][l] = h.mul_add(d.qd[i][l], x.qd[i][l]);
        }
    }
    o
}

/// One classical RK4 step of length `h` with contact modes held fixed.
#[inline(always)]
pub fn rk4<T: Real, const L: usize>(
    s: &BlockSys<T, L>,
    v: &BlockVar<T, L>,
    t: T,
    h: T,
    x: &State<T, L>,
    modes: &[u8; L],
) -> State<T, L> {
    let n = s.n;
    let on = contact_factor(modes);
    let half = T::c(0.5) * h;
    let k1 = rhs(s, v, t, x, &on);
    let k2 = rhs(s, v, t + half, &axpy(n, x, half, &k1), &on);
    let k3 = rhs(s, v, t + half, &axpy(n, x, half, &k2), &on);
    let k4 = rhs(s, v, t + h, &axpy(n, x, h, &k3), &on);
    let sixth = h / T::c(6.0);
    let two = T::c(2.0);
    let mut o = *x;
    for i in 0..n {
        for l in 0..L {
            o.q[i][l] = sixth.mul_add(two.mul_add(k2.q[i][l] + k3.q[i][l], k1.q[i][l] + k4.q[i][l]), x.q[i][l]);
            o.qd[i][l] = sixth.mul_add(two.mul_add(k2.qd[i][l] + k3.qd[i][l], k1.qd[i][l] + k4.qd[i][l]), x.qd[i][l]);
        }
    }
    o
}

#[inline(always)]
fn contact_factor<T: Real, const L: usize>(modes: &[u8; L]) -> V<T, L> {
    let mut on = zero::<T, L>();
    for l in 0..L {
        on[l] = if modes[l] == CONTACT { T::one() } else { T::zero() };
    }
    on
}

/// Contact state of every lane of a state (the penetration's sign; no forces needed).
#[inline(always)]
pub fn modes_of<T: Real, const L: usize>(s: &BlockSys<T, L>, v: &BlockVar<T, L>, t: T, x: &State<T, L>) -> [u8; L] {
    // Rounded as in `forces` (deviation first, then y_s + dev), so both agree on the sign.
    let mut dev = zero::<T, L>();
    for i in 0..s.n {
        for l in 0..L {
            dev[l] = s.g[i][l].mul_add(x.q[i][l], dev[l]);
        }
    }
    if v.any_wire {
        for l in 0..L {
            dev[l] = dev[l] - v.wire_amp[l] * (v.wire_w[l] * t).sin();
        }
    }
    let mut m = [SEPARATED; L];
    for l in 0..L {
        m[l] = mode_of(v.y_s[l] + dev[l]);
    }
    m
}

/// What one lane's step did besides moving the state.
#[derive(Clone, Copy, Default)]
pub struct StepReport<T> {
    /// Time spent separated in this step.
    pub separated: T,
    pub events: u32,
    /// Time of the first switch into separation within the step, if any.
    pub first_separation: Option<T>,
}

/// Root in [0, 1] of the cubic Hermite interpolant of the penetration y over a step of length
/// `h` from `a` to `b`, whose ends have opposite contact states (a guess for the switch).
fn hermite_root<T: Real>(s: &BlockSys<T, 1>, v: &BlockVar<T, 1>, t: T, h: T, a: &State<T, 1>, b: &State<T, 1>) -> T {
    let fa = forces(s, v, t, a, &[T::zero()]);
    let fb = forces(s, v, t + h, b, &[T::zero()]);
    let (y0, m0, y1, m1) = (fa.y[0], fa.yd[0] * h, fb.y[0], fb.yd[0] * h);
    let p = |u: T| {
        let (u2, u3) = (u * u, u * u * u);
        let two = T::c(2.0);
        let three = T::c(3.0);
        (two * u3 - three * u2 + T::one()) * y0
            + (u3 - two * u2 + u) * m0
            + (three * u2 - two * u3) * y1
            + (u3 - u2) * m1
    };
    let (mut lo, mut hi) = (T::zero(), T::one());
    let positive_at_lo = y0 > T::zero();
    for _ in 0..24 {
        let mid = T::c(0.5) * (lo + hi);
        if (p(mid) > T::zero()) == positive_at_lo {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    T::c(0.5) * (lo + hi)
}

/// One lane, one step of `dt` from `t0`, locating contact switches to `dt / 2^bisect_iters`.
pub fn step_events<T: Real>(
    s: &BlockSys<T, 1>,
    v: &BlockVar<T, 1>,
    t0: T,
    dt: T,
    x: &mut State<T, 1>,
    mode: &mut u8,
    bisect_iters: u32,
) -> StepReport<T> {
    let mut rep = StepReport { separated: T::zero(), events: 0, first_separation: None };
    // Time inside the step is an offset from t0: in f32, absolute times near 6 s have an ulp of
    // 5e-7 s, coarser than the dt/4096 the switch is located to.
    let mut off = T::zero();
    for _ in 0..MAX_EVENTS_PER_STEP {
        let h = dt - off;
        let t = t0 + off;
        let trial = rk4(s, v, t, h, x, &[*mode]);
        if modes_of(s, v, t + h, &trial)[0] == *mode {
            if *mode == SEPARATED {
                rep.separated = rep.separated + h;
            }
            *x = trial;
            return rep;
        }
        // Bracket the switch, then halve it down to h / 2^bisect_iters. A cubic Hermite
        // interpolant of y through both ends of the trial guesses the root first; two RK4 checks
        // around the guess shrink the bracket to 2^-7 of the step when they confirm it (the usual
        // case), and the halving proceeds from whatever bracket the checks left.
        let (mut lo, mut hi) = (T::zero(), h);
        let mut x_hi = trial;
        let guess = hermite_root(s, v, t, h, x, &trial);
        let delta = T::c(1.0 / 256.0);
        let probe_hi = ((guess + delta) * h).min(h);
        if probe_hi < h {
            let xm = rk4(s, v, t, probe_hi, x, &[*mode]);
            if modes_of(s, v, t + probe_hi, &xm)[0] != *mode {
                hi = probe_hi;
                x_hi = xm;
            } else {
                lo = probe_hi;
            }
        }
        let probe_lo = ((guess - delta) * h).max(T::zero());
        if probe_lo > lo && probe_lo < hi {
            let xm = rk4(s, v, t, probe_lo, x, &[*mode]);
            if modes_of(s, v, t + probe_lo, &xm)[0] == *mode {
                lo = probe_lo;
            } else {
                hi = probe_lo;
                x_hi = xm;
            }
        }
        let resolution = h / T::c(2f64.powi(bisect_iters as i32));
        for _ in 0..bisect_iters {
            if hi - lo <= resolution {
                break;
            }
            let mid = T::c(0.5) * (lo + hi);
            let xm = rk4(s, v, t, mid, x, &[*mode]);
            if modes_of(s, v, t + mid, &xm)[0] == *mode {
                lo = mid;
            } else {
                hi = mid;
                x_hi = xm;
            }
        }
        if *mode == SEPARATED {
            rep.separated = rep.separated + hi;
        }
        off = off + hi;
        *x = x_hi;
        *mode = modes_of(s, v, t0 + off, x)[0];
        rep.events += 1;
        if *mode == SEPARATED && rep.first_separation.is_none() {
            rep.first_separation = Some(t0 + off);
        }
    }
    // Switch budget spent: finish the step in the current mode.
    let h = dt - off;
    *x = rk4(s, v, t0 + off, h, x, &[*mode]);
    if *mode == SEPARATED {
        rep.separated = rep.separated + h;
    }
    *mode = modes_of(s, v, t0 + dt, x)[0];
    rep
}

/// A sample at a step's end, for history recording.
#[derive(Clone, Copy, Debug)]
pub struct Sample<T> {
    pub t: T,
    pub y: T,
    pub fc: T,
    pub f_friction: T,
    /// Joint forces from the pan-head section (seed's transducers).
    pub f_x: T,
    pub f_z: T,
    pub mode: u8,
}

/// Per-lane accumulators in the run's precision.
#[derive(Clone, Copy)]
struct Acc<T, const L: usize> {
    status: [u32; L],
    first_loss: V<T, L>,
    events: [u32; L],
    win_max: V<T, L>,
    win_pos: V<T, L>,
    win_neg: V<T, L>,
    prev_win_max: V<T, L>,
    prev_pos: V<T, L>,
    prev_neg: V<T, L>,
    reg: [V<T, L>; 5],
    first_win_max: V<T, L>,
    loss_time: V<T, L>,
    peak_fc: V<T, L>,
    max_gap: V<T, L>,
    sum_fx: V<T, L>,
    sum_fz: V<T, L>,
    samples: [u32; L],
    armed: [bool; L],
    d_prev: V<T, L>,
    /// Time of the latest upward zero crossing of the probe (interpolated).
    t_zero: V<T, L>,
    /// Upward crossings over the evaluation window [0] and over the whole live run [1].
    crossings: [[u32; L]; 2],
    t_first: [V<T, L>; 2],
    t_last: [V<T, L>; 2],
}

/// Envelope below this fraction of the first fitted window counts as died out: no longer
/// fitted nor used for frequency, so f32 rounding noise never reads as vibration.
pub const ENVELOPE_FLOOR: f64 = 1e-2;

/// Integrate one block of lanes through the whole run, with the widest SIMD the CPU offers
/// (AVX2 + FMA where detected at run time, else the baseline, where `mul_add` is a library
/// call: correct, several times slower). `observe` sees every step's end
/// (lane 0) — used to record histories; pass a no-op for batches.
pub fn run_block<T: Real, const L: usize>(
    systems: &[&SysData; L],
    vars: &[&VarData; L],
    cfg: &RunConfig,
    observe: impl FnMut(u32, &BlockSys<T, L>, &BlockVar<T, L>, &State<T, L>, &Sample<T>),
) -> [Accum; L] {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports AVX2 and FMA, checked just above.
            return unsafe { run_block_avx2(systems, vars, cfg, observe) };
        }
    }
    run_block_generic(systems, vars, cfg, observe)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn run_block_avx2<T: Real, const L: usize>(
    systems: &[&SysData; L],
    vars: &[&VarData; L],
    cfg: &RunConfig,
    observe: impl FnMut(u32, &BlockSys<T, L>, &BlockVar<T, L>, &State<T, L>, &Sample<T>),
) -> [Accum; L] {
    run_block_generic(systems, vars, cfg, observe)
}

/// The run itself; inlined into each SIMD-level entry so it is compiled for that level.
#[inline(always)]
fn run_block_generic<T: Real, const L: usize>(
    systems: &[&SysData; L],
    vars: &[&VarData; L],
    cfg: &RunConfig,
    mut observe: impl FnMut(u32, &BlockSys<T, L>, &BlockVar<T, L>, &State<T, L>, &Sample<T>),
) -> [Accum; L] {
    let s = BlockSys::<T, L>::gather(systems);
    let v = BlockVar::<T, L>::gather(vars);
    let mut x = State::<T, L>::gather(vars);
    let dt = T::c(cfg.dt);
    let n = s.n;
    let mut modes = modes_of(&s, &v, T::zero(), &x);
    let mut acc = Acc::<T, L> {
        status: [0; L],
        first_loss: [T::c(-1.0); L],
        events: [0; L],
        win_max: zero(),
        win_pos: zero(),
        win_neg: zero(),
        prev_win_max: zero(),
        prev_pos: zero(),
        prev_neg: zero(),
        reg: [zero(); 5],
        first_win_max: zero(),
        loss_time: zero(),
        peak_fc: zero(),
        max_gap: [T::c(f64::NEG_INFINITY); L],
        sum_fx: zero(),
        sum_fz: zero(),
        samples: [0; L],
        armed: [false; L],
        d_prev: zero(),
        t_zero: zero(),
        crossings: [[0; L]; 2],
        t_first: [zero(); 2],
        t_last: [zero(); 2],
    };
    let floor = T::c(ENVELOPE_FLOOR);
    // Each lane as a block of one, for the rare steps that need switch location.
    let lanes: Vec<(BlockSys<T, 1>, BlockVar<T, 1>)> =
        (0..L).map(|l| (BlockSys::gather(&[systems[l]]), BlockVar::gather(&[vars[l]]))).collect();
    let win_len = T::c(cfg.window_steps as f64 * cfg.dt);
    for k in 0..cfg.steps {
        let t = T::c(k as f64 * cfg.dt);
        let t1 = T::c((k + 1) as f64 * cfg.dt);
        let in_eval = k >= cfg.eval_begin_step;
        let trial = rk4(&s, &v, t, dt, &x, &modes);
        let new_modes = modes_of(&s, &v, t1, &trial);
        let mut switched = false;
        for l in 0..L {
            switched |= new_modes[l] != modes[l];
        }
        let prev = x;
        x = trial;
        if in_eval {
            for l in 0..L {
                let sep = if modes[l] == SEPARATED && new_modes[l] == SEPARATED { dt } else { T::zero() };
                acc.loss_time[l] = acc.loss_time[l] + sep;
            }
        }
        // Rare: lanes whose contact state changed within the step are redone alone.
        if switched {
            for l in 0..L {
                if new_modes[l] == modes[l] || acc.status[l] != 0 {
                    continue;
                }
                let (ls, lv) = &lanes[l];
                let mut xl = prev.lane(l);
                let mut m = modes[l];
                let rep = step_events(ls, lv, t, dt, &mut xl, &mut m, cfg.bisect_iters);
                x.set_lane(l, &xl);
                modes[l] = m;
                acc.events[l] += rep.events;
                if in_eval {
                    acc.loss_time[l] = acc.loss_time[l] + rep.separated;
                }
                if let Some(ts) = rep.first_separation {
                    if acc.first_loss[l] < T::zero() {
                        acc.first_loss[l] = ts;
                    }
                }
            }
            for l in 0..L {
                // A frozen (blown-up) lane keeps integrating its non-finite state, harmlessly,
                // but never pays for switch location.
                if acc.status[l] != 0 {
                    modes[l] = new_modes[l];
                }
            }
        }
        // Step-end quantities: contact force and friction in the mode each lane is now in.
        let f = forces(&s, &v, t1, &x, &contact_factor(&modes));
        // Joint forces: f_x = f_X + joint_x . q'', with q'' expanded (see SysData).
        let mut fxj = zero::<T, L>();
        let mut fzj = zero::<T, L>();
        let mut sig = zero::<T, L>();
        for l in 0..L {
            fxj[l] = f.fx[l] - f.dfc[l] * s.jx_mg[l] + f.dfx[l] * s.jx_mh[l];
            fzj[l] = -f.fc[l] - f.dfc[l] * s.jz_mg[l] + f.dfx[l] * s.jz_mh[l];
        }
        for i in 0..n {
            for l in 0..L {
                fxj[l] = fxj[l] - s.jxk[i][l] * x.q[i][l] - s.jxc[i][l] * x.qd[i][l];
                fzj[l] = fzj[l] - s.jzk[i][l] * x.q[i][l] - s.jzc[i][l] * x.qd[i][l];
                sig[l] = v.probe[i][l].mul_add(x.qd[i][l], sig[l]);
            }
        }
        let window_end = (k + 1) % cfg.window_steps == 0;
        // Index of the window this step ends in.
        let w = k / cfg.window_steps;
        // Branch-free per-lane bookkeeping (vectorises); the branchy parts below run rarely.
        for l in 0..L {
            let (y, yd) = (f.y[l], f.yd[l]);
            let bad = !(y.abs() <= T::one() && yd.abs() <= T::c(1e3));
            acc.status[l] |= bad as u32;
            let d = sig[l];
            acc.win_max[l] = acc.win_max[l].max(d.abs());
            acc.win_pos[l] = acc.win_pos[l].max(d);
            acc.win_neg[l] = acc.win_neg[l].max(-d);
        }
        if in_eval {
            for l in 0..L {
                acc.peak_fc[l] = acc.peak_fc[l].max(f.fc[l]);
                acc.max_gap[l] = acc.max_gap[l].max(-f.y[l]);
                acc.sum_fx[l] = acc.sum_fx[l] + fxj[l];
                acc.sum_fz[l] = acc.sum_fz[l] + fzj[l];
                acc.samples[l] += 1;
            }
        }
        if w >= cfg.skip_windows {
            // Upward crossings of the probe, counted with hysteresis of a quarter of the last
            // window's excursions while the vibration is alive, timed at the zero crossing.
            let mut fire = [false; L];
            let mut any = false;
            for l in 0..L {
                let d = sig[l];
                // Zero crossings are evenly spaced even while the amplitude changes; the
                // hysteresis only decides which of them count.
                let up = (acc.d_prev[l] < T::zero()) & (d >= T::zero());
                let tz = t + dt * (-acc.d_prev[l]) / (d - acc.d_prev[l]);
                acc.t_zero[l] = if up { tz } else { acc.t_zero[l] };
                let fitted = acc.reg[0][l] > T::zero();
                let alive = !fitted | (acc.prev_win_max[l] >= floor * acc.first_win_max[l]);
                let (lo, hi) = (T::c(0.25) * acc.prev_neg[l], T::c(0.25) * acc.prev_pos[l]);
                acc.armed[l] |= alive & (d < -lo);
                // Armed means it came from below -lo, so rising past +hi is one crossing even
                // when a window end lowered hi under the previous sample.
                fire[l] = alive & acc.armed[l] & (d >= hi);
                any |= fire[l];
            }
            if any {
                for l in 0..L {
                    if !fire[l] {
                        continue;
                    }
                    let tc = acc.t_zero[l];
                    for c in [0, 1] {
                        if c == 0 && !in_eval {
                            continue;
                        }
                        if acc.crossings[c][l] == 0 {
                            acc.t_first[c][l] = tc;
                        }
                        acc.t_last[c][l] = tc;
                        acc.crossings[c][l] += 1;
                    }
                    acc.armed[l] = false;
                }
            }
        }
        acc.d_prev = sig;
        if window_end {
            for l in 0..L {
                let fitted = acc.reg[0][l] > T::zero();
                let wm = acc.win_max[l];
                let above_floor = !fitted || wm >= floor * acc.first_win_max[l];
                if w >= cfg.skip_windows && acc.first_loss[l] < T::zero() && wm > T::zero() && above_floor {
                    let tc = (T::c(w as f64) + T::c(0.5)) * win_len;
                    let ly = wm.ln();
                    if !fitted {
                        acc.first_win_max[l] = wm;
                    }
                    acc.reg[0][l] = acc.reg[0][l] + T::one();
                    acc.reg[1][l] = acc.reg[1][l] + tc;
                    acc.reg[2][l] = acc.reg[2][l] + tc * tc;
                    acc.reg[3][l] = acc.reg[3][l] + ly;
                    acc.reg[4][l] = acc.reg[4][l] + tc * ly;
                }
                acc.prev_win_max[l] = wm;
                acc.prev_pos[l] = acc.win_pos[l];
                acc.prev_neg[l] = acc.win_neg[l];
                acc.win_max[l] = T::zero();
                acc.win_pos[l] = T::zero();
                acc.win_neg[l] = T::zero();
            }
        }
        observe(
            k,
            &s,
            &v,
            &x,
            &Sample { t: t1, y: f.y[0], fc: f.fc[0], f_friction: f.fx[0], f_x: fxj[0], f_z: fzj[0], mode: modes[0] },
        );
    }
    std::array::from_fn(|l| Accum {
        status: acc.status[l],
        first_loss_t: acc.first_loss[l].f64(),
        events: acc.events[l],
        reg: std::array::from_fn(|i| acc.reg[i][l].f64()),
        first_win_max: acc.first_win_max[l].f64(),
        last_win_max: acc.prev_win_max[l].f64(),
        loss_time: acc.loss_time[l].f64(),
        peak_fc: acc.peak_fc[l].f64(),
        max_gap: acc.max_gap[l].f64(),
        sum_fx: acc.sum_fx[l].f64(),
        sum_fz: acc.sum_fz[l].f64(),
        samples: acc.samples[l],
        crossings: [acc.crossings[0][l], acc.crossings[1][l]],
        t_first_cross: [acc.t_first[0][l].f64(), acc.t_first[1][l].f64()],
        t_last_cross: [acc.t_last[0][l].f64(), acc.t_last[1][l].f64()],
    })
}
