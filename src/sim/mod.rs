//! Nonlinear time integration: the one definition of the right-hand side, the event-located
//! RK4 step, the on-the-fly outcome accumulators and the classifier.
//!
//! ## The model integrated
//! ```text
//! M q'' + C_s q' + K_s q = F0 G^T - f_c G^T + f_X H^T
//! y   = F0/alpha + G q - z_w(t)                      penetration (z_w: wire height: sinusoidal profile + dip)
//! f_c = alpha y + beta y' [y' > 0]   if y > 0,   0 otherwise          (seed 000 Eq. 4)
//! v   = sign(mu) V + H q'                            sliding velocity of the strip on the wire
//! f_X = -mu_k(|v|) f_c v / sqrt(v^2 + eps^2)        Coulomb (optionally Stribeck) friction
//! ```
//! Inside contact the right-hand side is continuous (beta acts through max(y', 0)); it jumps at a
//! contact switch. A step is a fixed-step RK4 trial in the contact state at its start; if the
//! trial ends in the other state, the switch instant is located to dt/4096 (a cubic-Hermite
//! guess checked by RK4, then bisection, as the seed bisects) and the step is finished from there
//! in the new state. Output times stay on the fixed grid.
//!
//! ## Run protocol (documented defaults, see [`RunConfig`])
//! Each variant starts at its static sliding state plus its least-stable linear mode alone
//! (`x0 = Re(a psi)`, exactly a single-mode motion while the system is linear), scaled so the
//! mode's largest DOF velocity is 1 mm/s. A growing mode is thus seen growing from the first
//! window, a decaying one decays at its own rate, unmixed with faster ones. The run lasts 6 s (60,000 steps of 0.1 ms);
//! the last third is the evaluation window for contact loss, frequency, peak force, gap and mu.
//! The envelope growth rate is the slope of ln max|v_p| over 0.1 s windows, v_p the velocity of
//! the DOF carrying most kinetic energy in the least-stable linear mode, from 0.2 s (the start,
//! where the one-sided contact damping reshapes the modal start, is skipped) to the first
//! contact loss, or until the envelope has fallen
//! to 1 % of its first fitted window (below that f32 rounding would be fitted). The frequency
//! is the rate of upward crossings of v_p (with hysteresis).
//!
//! A variant whose state turns non-finite or leaves any physical range (|y| > 1 m) is frozen
//! and flagged [`Class::NonFinite`]; it never stops the batch and is never reported stable.

pub mod admissible;
pub mod batch;
pub mod history;
pub mod kernel;
pub mod limits;

use serde::Serialize;

pub use batch::{Batch, BatchBuilder, SysData, VarData, MAX_DOF};

/// How long and how finely to integrate, and where to measure.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RunConfig {
    /// Time step (s).
    pub dt: f64,
    /// Number of steps (run length = steps * dt).
    pub steps: u32,
    /// Largest DOF velocity of the initial least-stable-mode disturbance (m/s).
    pub kick_m_per_s: f64,
    /// Envelope window length in steps.
    pub window_steps: u32,
    /// Windows skipped before the growth-rate fit.
    pub skip_windows: u32,
    /// First step of the evaluation window.
    pub eval_begin_step: u32,
    /// Bisection iterations when locating a contact switch (resolution dt / 2^n).
    pub bisect_iters: u32,
}

/// Most steps in one run: beyond 2^24 an f32 step counter no longer counts every step.
pub const MAX_STEPS: f64 = 16_777_216.0;

/// Envelope windows the growth-rate fit needs after the skipped ones: fewer leave the class to
/// a guess.
pub const MIN_FIT_WINDOWS: u32 = 3;

/// The shortest run the classifier can judge (s): the skipped windows and [`MIN_FIT_WINDOWS`]
/// fitted ones, at the protocol's 0.1 s windows.
pub const MIN_RUN_S: f64 = 0.5;

/// Check a run length and step (s) before building a [`RunConfig`]; the message says what fits.
pub fn check_run(t_end: f64, dt: f64) -> Result<(), RunError> {
    if !(dt > 0.0 && dt <= 1e-3 && (MIN_RUN_S..=600.0).contains(&t_end) && t_end / dt <= MAX_STEPS) {
        return Err(RunError { t_end, dt });
    }
    Ok(())
}

/// A run length or step the integrator cannot take, or a run too short to classify.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "run of {} s at dt = {} s: expected 0 < dt <= 1e-3 s, {MIN_RUN_S} s <= t <= 600 s (the classifier fits the \
     envelope over 0.1 s windows after skipping 0.2 s, and needs {MIN_FIT_WINDOWS} of them) and at most {MAX_STEPS} steps",
    crate::io::num(*t_end),
    crate::io::num(*dt)
)]
pub struct RunError {
    pub t_end: f64,
    pub dt: f64,
}

impl RunConfig {
    /// The documented protocol for a run of `t_end` seconds at step `dt`.
    pub fn new(t_end: f64, dt: f64) -> Self {
        let steps = (t_end / dt).round().max(1.0) as u32;
        let window_steps = ((0.1 / dt).round() as u32).max(1);
        RunConfig {
            dt,
            steps,
            kick_m_per_s: 1e-3,
            window_steps,
            skip_windows: 2,
            eval_begin_step: steps - steps / 3,
            bisect_iters: 12,
        }
    }

    pub fn t_end(&self) -> f64 {
        self.steps as f64 * self.dt
    }

    pub fn eval_time(&self) -> f64 {
        (self.steps - self.eval_begin_step) as f64 * self.dt
    }
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig::new(6.0, 1e-4)
    }
}

/// What a run accumulates per variant (backend-independent; f64 on the host).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Accum {
    /// 0: finite throughout; 1: blew up or turned non-finite.
    pub status: u32,
    /// Time of the first contact loss (s), or -1.
    pub first_loss_t: f64,
    /// Contact switches located by bisection.
    pub events: u32,
    /// Growth-rate regression over windows: n, sum t, sum t^2, sum ln A, sum t ln A.
    pub reg: [f64; 5],
    /// Envelope (max |v_p|) of the first fitted window and of the last complete window (m/s or rad/s).
    pub first_win_max: f64,
    pub last_win_max: f64,
    /// Evaluation window: time separated (s), peak contact force (N), largest gap (m).
    pub loss_time: f64,
    pub peak_fc: f64,
    pub max_gap: f64,
    /// Evaluation window: sums of the joint forces, number of samples.
    pub sum_fx: f64,
    pub sum_fz: f64,
    pub samples: u32,
    /// Upward crossings of v_p (with hysteresis) and their first and last times: `[0]` in the
    /// evaluation window, `[1]` over the whole run while the vibration is alive.
    pub crossings: [u32; 2],
    pub t_first_cross: [f64; 2],
    pub t_last_cross: [f64; 2],
}

/// The outcome class of a variant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Class {
    /// Vibration envelope shrinks, no contact loss at the end.
    Decays,
    /// Envelope grows without (yet) losing contact in the evaluation window.
    Grows,
    /// Periodic collisional vibration with contact loss (the seed's definition of instability).
    CollisionalLimitCycle,
    /// The state blew up or turned non-finite: a failed variant, never stable.
    NonFinite,
    /// The run gave too little evidence to tell (too few envelope windows and no contact
    /// loss): never reported stable.
    Undecided,
}

impl Class {
    /// Key used in CSV and JSON outputs.
    pub fn key(self) -> &'static str {
        match self {
            Class::Decays => "decays",
            Class::Grows => "grows",
            Class::CollisionalLimitCycle => "collisional_limit_cycle",
            Class::NonFinite => "non_finite",
            Class::Undecided => "undecided",
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Class::Decays => "decays",
            Class::Grows => "grows",
            Class::CollisionalLimitCycle => "collisional limit cycle",
            Class::NonFinite => "non-finite (blow-up)",
            Class::Undecided => "undecided (run too short to tell)",
        }
    }

    /// Unstable in the seed's sense or on the way there.
    pub fn is_unstable(self) -> bool {
        matches!(self, Class::Grows | Class::CollisionalLimitCycle)
    }
}

/// Per-variant summary, derived from [`Accum`] by [`classify`].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Outcome {
    pub class: Class,
    /// Envelope growth rate (1/s), before the first contact loss; NaN when too few windows.
    pub growth_rate_per_s: f64,
    /// Fraction of the evaluation window without contact.
    pub contact_loss_fraction: f64,
    /// Dominant frequency (Hz): evaluation window if the vibration lives there, else the live part of the run.
    pub frequency_hz: f64,
    pub peak_contact_force_n: f64,
    pub largest_gap_m: f64,
    /// Friction estimate from joint forces, mean f_x / mean f_z over the evaluation window.
    pub mu_estimate: f64,
    /// First contact loss (s), NaN if contact never lost.
    pub first_contact_loss_s: f64,
    pub events: u32,
}

/// CSV columns of an outcome after its class, in the order of [`Outcome::values`].
pub const OUTCOME_COLUMNS: [&str; 6] = [
    "growth_rate_per_s",
    "contact_loss_fraction",
    "frequency_hz",
    "peak_contact_force_n",
    "largest_gap_m",
    "mu_estimate",
];

impl Outcome {
    /// An outcome known by its class alone, every number NaN (no events): what a CSV that
    /// records only the class (a trigger map's undisturbed run) gives back when read.
    pub fn class_only(class: Class) -> Outcome {
        Outcome {
            class,
            growth_rate_per_s: f64::NAN,
            contact_loss_fraction: f64::NAN,
            frequency_hz: f64::NAN,
            peak_contact_force_n: f64::NAN,
            largest_gap_m: f64::NAN,
            mu_estimate: f64::NAN,
            first_contact_loss_s: f64::NAN,
            events: 0,
        }
    }

    /// The numbers of [`OUTCOME_COLUMNS`].
    pub fn values(&self) -> [f64; 6] {
        [
            self.growth_rate_per_s,
            self.contact_loss_fraction,
            self.frequency_hz,
            self.peak_contact_force_n,
            self.largest_gap_m,
            self.mu_estimate,
        ]
    }
}

/// Contact-loss fraction above which a run counts as collisional vibration.
pub const LOSS_FRACTION_THRESHOLD: f64 = 1e-3;

pub fn classify(a: &Accum, cfg: &RunConfig) -> Outcome {
    let [n, st, stt, sy, sty] = a.reg;
    let growth = if n >= 3.0 {
        let den = n * stt - st * st;
        (n * sty - st * sy) / den
    } else {
        f64::NAN
    };
    let loss = a.loss_time / cfg.eval_time();
    // Frequency from the evaluation window where the vibration lives there, else from the
    // whole run before it died out.
    let freq_of = |c: usize| {
        (a.crossings[c] >= 3 && a.t_last_cross[c] > a.t_first_cross[c])
            .then(|| (a.crossings[c] - 1) as f64 / (a.t_last_cross[c] - a.t_first_cross[c]))
    };
    let freq = freq_of(0).or_else(|| freq_of(1)).unwrap_or(f64::NAN);
    // A run shorter than the skipped plus MIN_FIT_WINDOWS envelope windows has no fit to judge
    // by (check_run refuses such runs; the library may still be handed one).
    let too_short = cfg.steps < (cfg.skip_windows + MIN_FIT_WINDOWS) * cfg.window_steps;
    let class = if a.status != 0 {
        Class::NonFinite
    } else if loss > LOSS_FRACTION_THRESHOLD {
        Class::CollisionalLimitCycle
    } else if too_short {
        Class::Undecided
    } else if growth.is_finite() {
        if growth > 0.0 {
            Class::Grows
        } else {
            Class::Decays
        }
    } else if a.last_win_max > a.first_win_max {
        Class::Grows
    } else {
        Class::Decays
    };
    let nan_if = |bad: bool, v: f64| if bad { f64::NAN } else { v };
    Outcome {
        class,
        growth_rate_per_s: nan_if(a.status != 0, growth),
        contact_loss_fraction: nan_if(a.status != 0, loss),
        frequency_hz: nan_if(a.status != 0, freq),
        peak_contact_force_n: nan_if(a.status != 0, a.peak_fc),
        largest_gap_m: nan_if(a.status != 0, a.max_gap),
        mu_estimate: nan_if(a.status != 0 || a.sum_fz == 0.0, a.sum_fx / a.sum_fz),
        first_contact_loss_s: if a.first_loss_t >= 0.0 { a.first_loss_t } else { f64::NAN },
        events: a.events,
    }
}
