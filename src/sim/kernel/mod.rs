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

//!
//! Rooms: `lanes` (a block's data, lane-interleaved), `dynamics` (forces, right-hand side,
//! RK4), `events` (a step with its contact switches located), `accumulators` (the outcome
//! measures updated at every step's end). This file runs a block through a whole run.

mod accumulators;
mod dynamics;
mod events;
mod lanes;

pub use accumulators::ENVELOPE_FLOOR;
pub use dynamics::{accelerations, forces, mode_of, modes_of, rk4, Forces, CONTACT, MAX_EVENTS_PER_STEP, SEPARATED};
pub use events::{step_events, StepReport};
pub use lanes::{BlockSys, BlockVar, State};

pub use crate::precision::Real;

use super::batch::{SysData, VarData};
use super::{Accum, RunConfig};
use accumulators::Acc;
use dynamics::{contact_factor, joint_forces, probe_velocity};

/// Every lane's state at a step's end, for history recording (one lane: the recorder of
/// `simulate`; a block: the batched recorder of the diagnosis' time-history features).
#[derive(Clone, Copy, Debug)]
pub struct Sample<T, const L: usize> {
    pub t: T,
    pub y: [T; L],
    pub fc: [T; L],
    pub f_friction: [T; L],
    /// Joint forces from the pan-head section (seed's transducers).
    pub f_x: [T; L],
    pub f_z: [T; L],
    pub mode: [u8; L],
}

/// The widest vector instruction set the kernel is compiled for on this CPU, detected at run
/// time (one binary runs everywhere).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimdLevel {
    /// No AVX2 + FMA: `mul_add` is a library call (correct, several times slower).
    Baseline,
    /// AVX2 + FMA: 256-bit vectors.
    Avx2,
    /// AVX-512F (+VL): 512-bit vectors.
    Avx512,
}

impl SimdLevel {
    pub fn detect() -> SimdLevel {
        #[cfg(target_arch = "x86_64")]
        {
            let avx2 = std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma");
            if avx2 && std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512vl")
            {
                return SimdLevel::Avx512;
            }
            if avx2 {
                return SimdLevel::Avx2;
            }
        }
        SimdLevel::Baseline
    }

    pub fn bits(self) -> u32 {
        match self {
            SimdLevel::Baseline => 128,
            SimdLevel::Avx2 => 256,
            SimdLevel::Avx512 => 512,
        }
    }
}

/// Integrate one block of lanes through the whole run, compiled for the widest SIMD the CPU
/// offers (`SimdLevel::detect`); a block of `L` lanes that fills a 512-bit vector takes the
/// AVX-512 entry, narrower blocks the AVX2 one. Every lane's arithmetic is the same in each
/// entry (explicit `mul_add`, no reassociation), so results do not depend on the entry taken.
/// `observe` sees every step's end (every lane) — used to record histories; pass a no-op for
/// batches.
pub fn run_block<T: Real, const L: usize>(
    systems: &[&SysData; L],
    vars: &[&VarData; L],
    cfg: &RunConfig,
    observe: impl FnMut(u32, &BlockSys<T, L>, &BlockVar<T, L>, &State<T, L>, &Sample<T, L>),
) -> [Accum; L] {
    #[cfg(target_arch = "x86_64")]
    {
        let level = SimdLevel::detect();
        if level == SimdLevel::Avx512 && L * std::mem::size_of::<T>() >= 64 {
            // SAFETY: the CPU supports AVX-512F/VL, AVX2 and FMA (SimdLevel::detect).
            return unsafe { run_block_avx512(systems, vars, cfg, observe) };
        }
        if level != SimdLevel::Baseline {
            // SAFETY: the CPU supports AVX2 and FMA (SimdLevel::detect).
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
    observe: impl FnMut(u32, &BlockSys<T, L>, &BlockVar<T, L>, &State<T, L>, &Sample<T, L>),
) -> [Accum; L] {
    run_block_generic(systems, vars, cfg, observe)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
unsafe fn run_block_avx512<T: Real, const L: usize>(
    systems: &[&SysData; L],
    vars: &[&VarData; L],
    cfg: &RunConfig,
    observe: impl FnMut(u32, &BlockSys<T, L>, &BlockVar<T, L>, &State<T, L>, &Sample<T, L>),
) -> [Accum; L] {
    run_block_generic(systems, vars, cfg, observe)
}

/// The run itself; inlined into each SIMD-level entry so it is compiled for that level.
#[inline(always)]
fn run_block_generic<T: Real, const L: usize>(
    systems: &[&SysData; L],
    vars: &[&VarData; L],
    cfg: &RunConfig,
    mut observe: impl FnMut(u32, &BlockSys<T, L>, &BlockVar<T, L>, &State<T, L>, &Sample<T, L>),
) -> [Accum; L] {
    let s = BlockSys::<T, L>::gather(systems);
    let v = BlockVar::<T, L>::gather(vars);
    let mut x = State::<T, L>::gather(vars);
    let dt = T::c(cfg.dt);
    let mut modes = modes_of(&s, &v, T::zero(), &x);
    let mut acc = Acc::<T, L>::new();
    let floor = T::c(ENVELOPE_FLOOR);
    // Each lane as a block of one, for the rare steps that need switch location.
    let lanes: Vec<(BlockSys<T, 1>, BlockVar<T, 1>)> =
        (0..L).map(|l| (BlockSys::gather(&[systems[l]]), BlockVar::gather(&[vars[l]]))).collect();
    let win_len = T::c(cfg.window_steps as f64 * cfg.dt);
    for k in 0..cfg.steps {
        let t = T::c(k as f64 * cfg.dt);
        let t1 = T::c((k + 1) as f64 * cfg.dt);
        let in_eval = k >= cfg.eval_begin_step;
        events::advance(&s, &v, &lanes, (t, t1, dt), &mut x, &mut modes, &mut acc, in_eval, cfg.bisect_iters);
        // Step-end quantities: contact force and friction in the mode each lane is now in.
        let f = forces(&s, &v, t1, &x, &contact_factor(&modes));
        let (fxj, fzj) = joint_forces(&s, &f, &x);
        let sig = probe_velocity(&s, &v, &x);
        acc.record(&f, &sig, &fxj, &fzj, in_eval);
        // Index of the window this step ends in.
        let w = k / cfg.window_steps;
        if w >= cfg.skip_windows {
            acc.count_crossings(&sig, t, dt, in_eval, floor);
        }
        acc.d_prev = sig;
        if (k + 1) % cfg.window_steps == 0 {
            acc.close_window(w, win_len, cfg.skip_windows, floor);
        }
        observe(k, &s, &v, &x, &Sample { t: t1, y: f.y, fc: f.fc, f_friction: f.fx, f_x: fxj, f_z: fzj, mode: modes });
    }
    acc.finish()
}
