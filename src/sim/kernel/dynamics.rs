//! The right-hand side of a block: contact and friction forces of a state, the deviation-state
//! derivative, the RK4 step in fixed contact states and each lane's contact state.

// Lane loops index several parallel arrays at once (`acc[l] = a[i][l] * q[i][l]`): that is the
// shape LLVM vectorises, and iterator chains over four arrays would hide it.
#![allow(clippy::needless_range_loop)]

use super::lanes::{zero, zero_n, BlockSys, BlockVar, State, Vn, V};
use crate::model::laws;
use crate::precision::Real;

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
            let (z, zd) = laws::wire_profile(v.wire_amp[l], v.wire_w[l], v.wire_w[l] * t);
            dev[l] = dev[l] - z;
            yd[l] = yd[l] - zd;
        }
    }
    if v.any_dip {
        for l in 0..L {
            let (z, zd) = laws::wire_dip(v.dip_depth[l], v.dip_w[l], t - v.dip_t0[l]);
            dev[l] = dev[l] - z;
            yd[l] = yd[l] - zd;
        }
    }
    let mut f = Forces { y: zero(), yd, fc: zero(), fx: zero(), dfc: zero(), dfx: zero() };
    for l in 0..L {
        f.y[l] = v.y_s[l] + dev[l];
        f.dfc[l] = laws::contact_force_deviation(on[l], v.alpha[l], v.beta[l], dev[l], yd[l], v.f_cs[l]);
        f.fc[l] = v.f_cs[l] + f.dfc[l];
    }
    // laws::friction_factor, split so the lane loops stay branch-free: the Stribeck factor is
    // exactly 1 where A = 0, so it is skipped only when no lane of the block has it.
    let mut sf = zero::<T, L>();
    for l in 0..L {
        sf[l] = laws::coulomb_factor(v.mu_abs[l], hv[l], v.eps2[l]);
    }
    if v.any_stribeck {
        for l in 0..L {
            sf[l] = sf[l] * laws::stribeck_factor(v.str_a[l], hv[l].abs(), v.inv_vs[l], v.e_v[l]);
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
///
/// Called from a recording closure, which is compiled for the baseline target even inside a
/// SIMD entry of the kernel: there `mul_add` is a library call, and a rig diagnosis spent 12 %
/// of its time in it. So this dispatches to an FMA build of its own (same arithmetic, same
/// correctly rounded `mul_add`, same bits).
pub fn accelerations<T: Real, const L: usize>(
    s: &BlockSys<T, L>,
    v: &BlockVar<T, L>,
    t: T,
    x: &State<T, L>,
    modes: &[u8; L],
) -> Vn<T, L> {
    #[cfg(target_arch = "x86_64")]
    if super::SimdLevel::detect() != super::SimdLevel::Baseline {
        // SAFETY: the CPU supports AVX2 and FMA (SimdLevel::detect).
        return unsafe { accelerations_fma(s, v, t, x, modes) };
    }
    rhs(s, v, t, x, &contact_factor(modes)).qd
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn accelerations_fma<T: Real, const L: usize>(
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
pub(super) fn contact_factor<T: Real, const L: usize>(modes: &[u8; L]) -> V<T, L> {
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
            dev[l] = dev[l] - laws::wire_profile(v.wire_amp[l], v.wire_w[l], v.wire_w[l] * t).0;
        }
    }
    if v.any_dip {
        for l in 0..L {
            dev[l] = dev[l] - laws::wire_dip(v.dip_depth[l], v.dip_w[l], t - v.dip_t0[l]).0;
        }
    }
    let mut m = [SEPARATED; L];
    for l in 0..L {
        m[l] = mode_of(v.y_s[l] + dev[l]);
    }
    m
}

/// Joint forces between pan-head and frame at a step's end: `f_x = f_X + joint_x . q''`,
/// `f_z = -f_c + joint_z . q''`, with q'' expanded (see [`crate::sim::SysData`]).
#[inline(always)]
pub(super) fn joint_forces<T: Real, const L: usize>(
    s: &BlockSys<T, L>,
    f: &Forces<T, L>,
    x: &State<T, L>,
) -> (V<T, L>, V<T, L>) {
    let mut fxj = zero::<T, L>();
    let mut fzj = zero::<T, L>();
    for l in 0..L {
        fxj[l] = f.fx[l] - f.dfc[l] * s.jx_mg[l] + f.dfx[l] * s.jx_mh[l];
        fzj[l] = -f.fc[l] - f.dfc[l] * s.jz_mg[l] + f.dfx[l] * s.jz_mh[l];
    }
    for i in 0..s.n {
        for l in 0..L {
            fxj[l] = fxj[l] - s.jxk[i][l] * x.q[i][l] - s.jxc[i][l] * x.qd[i][l];
            fzj[l] = fzj[l] - s.jzk[i][l] * x.q[i][l] - s.jzc[i][l] * x.qd[i][l];
        }
    }
    (fxj, fzj)
}

/// The envelope probe's velocity `probe . q'`.
#[inline(always)]
pub(super) fn probe_velocity<T: Real, const L: usize>(
    s: &BlockSys<T, L>,
    v: &BlockVar<T, L>,
    x: &State<T, L>,
) -> V<T, L> {
    let mut sig = zero::<T, L>();
    for i in 0..s.n {
        for l in 0..L {
            sig[l] = v.probe[i][l].mul_add(x.qd[i][l], sig[l]);
        }
    }
    sig
}
