//! Per-lane outcome accumulators, updated on the fly at every step's end: blow-up flag, the
//! envelope per window and its growth-rate regression, probe zero crossings, and the
//! evaluation window's contact loss, peak force, gap and joint-force sums. What
//! [`crate::sim::classify`] turns into an outcome.

// Lane loops index several parallel arrays at once (`acc[l] = a[i][l] * q[i][l]`): that is the
// shape LLVM vectorises, and iterator chains over four arrays would hide it.
#![allow(clippy::needless_range_loop)]

use super::dynamics::Forces;
use super::lanes::{zero, V};
use crate::precision::Real;
use crate::sim::limits::{BLOWUP_PENETRATION_M, BLOWUP_PENETRATION_RATE_M_PER_S};
use crate::sim::Accum;

/// Envelope below this fraction of the first fitted window counts as died out: no longer
/// fitted nor used for frequency, so f32 rounding noise never reads as vibration.
pub const ENVELOPE_FLOOR: f64 = 1e-2;

/// Per-lane accumulators in the run's precision.
#[derive(Clone, Copy)]
pub(super) struct Acc<T, const L: usize> {
    pub(super) status: [u32; L],
    pub(super) first_loss: V<T, L>,
    pub(super) events: [u32; L],
    pub(super) win_max: V<T, L>,
    pub(super) win_pos: V<T, L>,
    pub(super) win_neg: V<T, L>,
    pub(super) prev_win_max: V<T, L>,
    pub(super) prev_pos: V<T, L>,
    pub(super) prev_neg: V<T, L>,
    pub(super) reg: [V<T, L>; 5],
    pub(super) first_win_max: V<T, L>,
    pub(super) loss_time: V<T, L>,
    pub(super) peak_fc: V<T, L>,
    pub(super) max_gap: V<T, L>,
    pub(super) sum_fx: V<T, L>,
    pub(super) sum_fz: V<T, L>,
    pub(super) samples: [u32; L],
    pub(super) armed: [bool; L],
    pub(super) d_prev: V<T, L>,
    /// Time of the latest upward zero crossing of the probe (interpolated).
    pub(super) t_zero: V<T, L>,
    /// Upward crossings over the evaluation window `[0]` and over the whole live run `[1]`.
    pub(super) crossings: [[u32; L]; 2],
    pub(super) t_first: [V<T, L>; 2],
    pub(super) t_last: [V<T, L>; 2],
}

impl<T: Real, const L: usize> Acc<T, L> {
    pub(super) fn new() -> Self {
        Acc {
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
        }
    }

    /// A step's end: the blow-up test, the window's envelope and the evaluation-window sums.
    /// `sig` is the probe velocity, `fxj`/`fzj` the joint forces.
    #[inline(always)]
    pub(super) fn record(&mut self, f: &Forces<T, L>, sig: &V<T, L>, fxj: &V<T, L>, fzj: &V<T, L>, in_eval: bool) {
        // Branch-free per-lane bookkeeping (vectorises); the branchy parts run rarely.
        for l in 0..L {
            let (y, yd) = (f.y[l], f.yd[l]);
            let bad = !(y.abs() <= T::c(BLOWUP_PENETRATION_M) && yd.abs() <= T::c(BLOWUP_PENETRATION_RATE_M_PER_S));
            self.status[l] |= bad as u32;
            let d = sig[l];
            self.win_max[l] = self.win_max[l].max(d.abs());
            self.win_pos[l] = self.win_pos[l].max(d);
            self.win_neg[l] = self.win_neg[l].max(-d);
        }
        if in_eval {
            for l in 0..L {
                self.peak_fc[l] = self.peak_fc[l].max(f.fc[l]);
                self.max_gap[l] = self.max_gap[l].max(-f.y[l]);
                self.sum_fx[l] = self.sum_fx[l] + fxj[l];
                self.sum_fz[l] = self.sum_fz[l] + fzj[l];
                self.samples[l] += 1;
            }
        }
    }

    /// Upward crossings of the probe, counted with hysteresis of a quarter of the last
    /// window's excursions while the vibration is alive, timed at the zero crossing. Only
    /// from window `skip_windows` on; `t` is the step's start.
    #[inline(always)]
    pub(super) fn count_crossings(&mut self, sig: &V<T, L>, t: T, dt: T, in_eval: bool, floor: T) {
        let mut fire = [false; L];
        let mut any = false;
        for l in 0..L {
            let d = sig[l];
            // Zero crossings are evenly spaced even while the amplitude changes; the
            // hysteresis only decides which of them count.
            let up = (self.d_prev[l] < T::zero()) & (d >= T::zero());
            let tz = t + dt * (-self.d_prev[l]) / (d - self.d_prev[l]);
            self.t_zero[l] = if up { tz } else { self.t_zero[l] };
            let fitted = self.reg[0][l] > T::zero();
            let alive = !fitted | (self.prev_win_max[l] >= floor * self.first_win_max[l]);
            let (lo, hi) = (T::c(0.25) * self.prev_neg[l], T::c(0.25) * self.prev_pos[l]);
            self.armed[l] |= alive & (d < -lo);
            // Armed means it came from below -lo, so rising past +hi is one crossing even
            // when a window end lowered hi under the previous sample.
            fire[l] = alive & self.armed[l] & (d >= hi);
            any |= fire[l];
        }
        if any {
            for l in 0..L {
                if !fire[l] {
                    continue;
                }
                let tc = self.t_zero[l];
                for c in [0, 1] {
                    if c == 0 && !in_eval {
                        continue;
                    }
                    if self.crossings[c][l] == 0 {
                        self.t_first[c][l] = tc;
                    }
                    self.t_last[c][l] = tc;
                    self.crossings[c][l] += 1;
                }
                self.armed[l] = false;
            }
        }
    }

    /// The end of envelope window `w` (of length `win_len`): its maximum enters the growth-rate
    /// regression (before the first contact loss, above the floor), then the window restarts.
    #[inline(always)]
    pub(super) fn close_window(&mut self, w: u32, win_len: T, skip_windows: u32, floor: T) {
        for l in 0..L {
            let fitted = self.reg[0][l] > T::zero();
            let wm = self.win_max[l];
            let above_floor = !fitted || wm >= floor * self.first_win_max[l];
            if w >= skip_windows && self.first_loss[l] < T::zero() && wm > T::zero() && above_floor {
                let tc = (T::c(w as f64) + T::c(0.5)) * win_len;
                let ly = wm.ln();
                if !fitted {
                    self.first_win_max[l] = wm;
                }
                self.reg[0][l] = self.reg[0][l] + T::one();
                self.reg[1][l] = self.reg[1][l] + tc;
                self.reg[2][l] = self.reg[2][l] + tc * tc;
                self.reg[3][l] = self.reg[3][l] + ly;
                self.reg[4][l] = self.reg[4][l] + tc * ly;
            }
            self.prev_win_max[l] = wm;
            self.prev_pos[l] = self.win_pos[l];
            self.prev_neg[l] = self.win_neg[l];
            self.win_max[l] = T::zero();
            self.win_pos[l] = T::zero();
            self.win_neg[l] = T::zero();
        }
    }

    /// The host's f64 accumulators, one per lane.
    pub(super) fn finish(&self) -> [Accum; L] {
        std::array::from_fn(|l| Accum {
            status: self.status[l],
            first_loss_t: self.first_loss[l].f64(),
            events: self.events[l],
            reg: std::array::from_fn(|i| self.reg[i][l].f64()),
            first_win_max: self.first_win_max[l].f64(),
            last_win_max: self.prev_win_max[l].f64(),
            loss_time: self.loss_time[l].f64(),
            peak_fc: self.peak_fc[l].f64(),
            max_gap: self.max_gap[l].f64(),
            sum_fx: self.sum_fx[l].f64(),
            sum_fz: self.sum_fz[l].f64(),
            samples: self.samples[l],
            crossings: [self.crossings[0][l], self.crossings[1][l]],
            t_first_cross: [self.t_first[0][l].f64(), self.t_first[1][l].f64()],
            t_last_cross: [self.t_last[0][l].f64(), self.t_last[1][l].f64()],
        })
    }
}
