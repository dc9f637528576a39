//! Contact switches inside a step: one lane's step redone with each switch instant located
//! (a cubic-Hermite guess checked by RK4, then bisection).

use super::accumulators::Acc;
use super::dynamics::{forces, modes_of, rk4, MAX_EVENTS_PER_STEP, SEPARATED};
use super::lanes::{BlockSys, BlockVar, State};
use crate::precision::Real;
use crate::sim::limits::{HERMITE_HALVINGS, SWITCH_PROBE_OFFSET};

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
#[inline(always)]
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
    for _ in 0..HERMITE_HALVINGS {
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
/// Inlined into each SIMD-level entry of the kernel (`run_block`): compiled on its own it
/// would miss the entry's FMA and call `fma()` from the library for every multiply-add
/// (measured: a quarter of the CPU backend's time on the bench batch).
#[inline(always)]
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
        let delta = T::c(SWITCH_PROBE_OFFSET);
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

/// One step of every lane of a block from `t` to `t1` (`dt` apart): an RK4 trial in the contact
/// state each lane starts in; lanes whose trial ends in the other state are redone alone with
/// [`step_events`]. Updates the contact modes, and the events, separated time (in the
/// evaluation window) and first contact loss in `acc`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn advance<T: Real, const L: usize>(
    s: &BlockSys<T, L>,
    v: &BlockVar<T, L>,
    lanes: &[(BlockSys<T, 1>, BlockVar<T, 1>)],
    (t, t1, dt): (T, T, T),
    x: &mut State<T, L>,
    modes: &mut [u8; L],
    acc: &mut Acc<T, L>,
    in_eval: bool,
    bisect_iters: u32,
) {
    let trial = rk4(s, v, t, dt, x, modes);
    let new_modes = modes_of(s, v, t1, &trial);
    let mut switched = false;
    for l in 0..L {
        switched |= new_modes[l] != modes[l];
    }
    let prev = *x;
    *x = trial;
    if in_eval {
        for l in 0..L {
            let sep = if modes[l] == SEPARATED && new_modes[l] == SEPARATED { dt } else { T::zero() };
            acc.loss_time[l] = acc.loss_time[l] + sep;
        }
    }
    if !switched {
        return;
    }
    // Rare: lanes whose contact state changed within the step are redone alone.
    for l in 0..L {
        if new_modes[l] == modes[l] || acc.status[l] != 0 {
            continue;
        }
        let (ls, lv) = &lanes[l];
        let mut xl = prev.lane(l);
        let mut m = modes[l];
        let rep = step_events(ls, lv, t, dt, &mut xl, &mut m, bisect_iters);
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
