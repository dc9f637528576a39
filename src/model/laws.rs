//! The contact and friction laws, written once and generic over precision: the model (static
//! state, friction force), the linearisation (their slopes), both CPU kernels (`sim::kernel`,
//! `rail::kernel`) call these functions, and `shaders/shared.wgsl` is their WGSL twin,
//! function for function (`tests/parity.rs` holds the kernels together).
//!
//! ```text
//! f_c = alpha y + beta max(y', 0)    while y > 0, else 0        unilateral penalty (seed 000 Eq. 4)
//! f_X = -S(v) f_c                    S(v) = mu_k(|v|) sgn_eps(v)
//! sgn_eps(v) = v / sqrt(v^2 + eps^2)                            regularised sign
//! mu_k(|v|)  = |mu| [1 + A (exp(-|v|/v_s) - exp(-V/v_s))]        Stribeck rise, = |mu| at |v| = V
//! ```
//!
//! The Stribeck factor is exactly 1 for `A = 0`, so the kernels may skip it wherever no lane
//! has Stribeck friction without changing a bit. The friction factor and its parts are generic
//! over [`LawScalar`], so `bifurcation` differentiates this law itself (dual numbers) for the
//! Lyapunov coefficients of a Hopf point.

use crate::precision::{LawScalar, Real};

/// Penalty contact force of penetration `y` and its rate `yd` (N): zero when separated.
#[inline(always)]
pub fn contact_force<T: Real>(alpha: T, beta: T, y: T, yd: T) -> T {
    if y > T::zero() {
        alpha * y + beta * yd.max(T::zero())
    } else {
        T::zero()
    }
}

/// The same law as a deviation from the static force `f_cs = alpha y_s`, in a known contact
/// state (`on` = 1 in contact, 0 separated), with `dev = y - y_s`: what the pantograph
/// integrator uses, so that f32 rounds the force change, not the static force.
#[inline(always)]
pub fn contact_force_deviation<T: Real>(on: T, alpha: T, beta: T, dev: T, yd: T, f_cs: T) -> T {
    on * (alpha * dev + beta * yd.max(T::zero())) + (on - T::one()) * f_cs
}

/// Regularised sign `v / sqrt(v^2 + eps^2)` (`eps2 = eps^2`).
#[inline(always)]
pub fn regularised_sign<T: Real>(v: T, eps2: T) -> T {
    v / (v * v + eps2).sqrt()
}

/// d sgn_eps / dv.
#[inline(always)]
pub fn regularised_sign_slope<T: Real>(v: T, eps2: T) -> T {
    eps2 / (v * v + eps2).powf(T::c(1.5))
}

/// Coulomb friction factor `|mu| sgn_eps(v)`: S(v) without the Stribeck rise.
#[inline(always)]
pub fn coulomb_factor<T: LawScalar>(mu_abs: T, v: T, eps2: T) -> T {
    mu_abs * v / (v * v + eps2).law_sqrt()
}

/// The Stribeck rise `1 + A (exp(-|v|/v_s) - exp(-V/v_s))`, with `inv_vs = 1/v_s` and
/// `e_v = exp(-V/v_s)` computed once per variant.
#[inline(always)]
pub fn stribeck_factor<T: LawScalar>(a: T, v_abs: T, inv_vs: T, e_v: T) -> T {
    T::lit(1.0) + a * ((-v_abs * inv_vs).law_exp() - e_v)
}

/// d mu_k / d|v| for kinetic friction `mu_abs * stribeck_factor`.
#[inline(always)]
pub fn stribeck_slope<T: Real>(mu_abs: T, a: T, v_abs: T, inv_vs: T) -> T {
    -mu_abs * a * (-v_abs * inv_vs).exp() * inv_vs
}

/// The friction factor S(v) = mu_k(|v|) sgn_eps(v): friction force `f_X = -S f_c`.
#[inline(always)]
pub fn friction_factor<T: LawScalar>(mu_abs: T, v: T, eps2: T, a: T, inv_vs: T, e_v: T) -> T {
    let s = coulomb_factor(mu_abs, v, eps2);
    if a != T::lit(0.0) {
        s * stribeck_factor(a, v.law_abs(), inv_vs, e_v)
    } else {
        s
    }
}

/// A wire dip (a local sag of the contact wire passing the strip): height
/// `-d (1 - cos(w tau)) / 2` and its rate for `0 <= w tau <= 2 pi`, zero outside, where `tau` is
/// the time since the dip began and `w = 2 pi / duration`. Smooth in height and rate, so the
/// integrator needs no event at its ends.
#[inline(always)]
pub fn wire_dip<T: Real>(depth: T, w: T, tau: T) -> (T, T) {
    let phase = w * tau;
    let half = T::c(0.5) * depth;
    if phase >= T::zero() && phase <= T::c(std::f64::consts::TAU) {
        (-half * (T::one() - phase.cos()), -half * w * phase.sin())
    } else {
        (T::zero(), T::zero())
    }
}

/// Height of a sinusoidal wire profile `A sin(phase)` and its rate `A w cos(phase)` for the
/// phase rate `w` (rad/s).
#[inline(always)]
pub fn wire_profile<T: Real>(amp: T, w: T, phase: T) -> (T, T) {
    (amp * phase.sin(), amp * w * phase.cos())
}
