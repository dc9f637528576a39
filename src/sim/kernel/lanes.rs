//! A block of `L` lanes: each variant's system matrices, scalars and state, lane-interleaved
//! (`[[T; L]; MAX_DOF]`), gathered once from the batch's f64 data.

// Lane loops index several parallel arrays at once (`acc[l] = a[i][l] * q[i][l]`): that is the
// shape LLVM vectorises, and iterator chains over four arrays would hide it.
#![allow(clippy::needless_range_loop)]

use super::super::batch::{SysData, VarData, MAX_DOF};
use crate::precision::Real;

pub(super) type V<T, const L: usize> = [T; L];
pub(super) type Vn<T, const L: usize> = [[T; L]; MAX_DOF];

/// A block's systems, lane-interleaved.
#[derive(Clone)]
pub struct BlockSys<T, const L: usize> {
    pub n: usize,
    pub(super) ak: [Vn<T, L>; MAX_DOF],
    pub(super) ac: [Vn<T, L>; MAX_DOF],
    pub(super) mg: Vn<T, L>,
    pub(super) mh: Vn<T, L>,
    pub(super) g: Vn<T, L>,
    pub(super) h: Vn<T, L>,
    pub(super) jxk: Vn<T, L>,
    pub(super) jxc: Vn<T, L>,
    pub(super) jzk: Vn<T, L>,
    pub(super) jzc: Vn<T, L>,
    pub(super) jx_mg: V<T, L>,
    pub(super) jx_mh: V<T, L>,
    pub(super) jz_mg: V<T, L>,
    pub(super) jz_mh: V<T, L>,
}

/// A block's per-variant scalars, lane-interleaved.
#[derive(Clone)]
pub struct BlockVar<T, const L: usize> {
    pub(super) alpha: V<T, L>,
    pub(super) beta: V<T, L>,
    /// Static penetration y_s, static contact force f_cs = alpha y_s and static friction
    /// factor S0 = mu_k(V) sgn(v_base): the state the deviations are measured from.
    pub(super) y_s: V<T, L>,
    pub(super) f_cs: V<T, L>,
    pub(super) s0: V<T, L>,
    pub(super) v_base: V<T, L>,
    pub(super) mu_abs: V<T, L>,
    pub(super) eps2: V<T, L>,
    pub(super) str_a: V<T, L>,
    pub(super) inv_vs: V<T, L>,
    /// exp(-V / v_s): makes mu_k(V) = |mu| exactly.
    pub(super) e_v: V<T, L>,
    pub(super) wire_amp: V<T, L>,
    /// Wire phase rate k V (rad/s).
    pub(super) wire_w: V<T, L>,
    pub(super) probe: Vn<T, L>,
    /// Any lane with Stribeck friction / a wire profile: skips exp and sin where none has.
    pub(super) any_stribeck: bool,
    pub(super) any_wire: bool,
    /// Wire dip: depth, start, angular rate; `any_dip` skips it where no lane has one.
    pub(super) dip_depth: V<T, L>,
    pub(super) dip_t0: V<T, L>,
    pub(super) dip_w: V<T, L>,
    pub(super) any_dip: bool,
}

/// Positions and velocities of a block.
#[derive(Clone, Copy)]
pub struct State<T, const L: usize> {
    pub q: Vn<T, L>,
    pub qd: Vn<T, L>,
}

pub(super) fn zero<T: Real, const L: usize>() -> V<T, L> {
    [T::zero(); L]
}

pub(super) fn zero_n<T: Real, const L: usize>() -> Vn<T, L> {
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
            dip_depth: f(&|v| v.dip_depth),
            dip_t0: f(&|v| v.dip_t0),
            dip_w: f(&|v| v.dip_w),
            any_dip: vars.iter().any(|v| v.dip_depth != 0.0),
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
