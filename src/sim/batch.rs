//! Batches: many variants, each pointing at one of a few distinct systems.
//!
//! A variant's equations are `q'' = -A_k q - A_c q' + (F0 - f_c) m_g + f_X m_h` with
//! `A_k = M^-1 K_s`, `A_c = M^-1 C_s`, `m_g = M^-1 G^T`, `m_h = M^-1 H^T`. Matrices live in
//! [`SysData`], shared by every variant with the same structure (an atlas over mu shares one);
//! per-variant scalars and the initial state live in [`VarData`]. DOFs are padded to
//! [`MAX_DOF`] with zero rows, which stay exactly at rest.

use std::collections::HashMap;

use nalgebra::DVector;
use rayon::prelude::*;
use thiserror::Error;

use super::RunConfig;
use crate::linear::{modes, LinearError};
use crate::model::System;

pub const MAX_DOF: usize = 8;

pub type Vec8 = [f64; MAX_DOF];
pub type Mat8 = [[f64; MAX_DOF]; MAX_DOF];

/// The matrices of one system, padded to [`MAX_DOF`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SysData {
    pub n: usize,
    pub ak: Mat8,
    pub ac: Mat8,
    pub mg: Vec8,
    pub mh: Vec8,
    pub g: Vec8,
    pub h: Vec8,
    /// Joint forces without assembling q'': `joint . q'' = -jk . q - jc . q' + (F0 - f_c) j_mg + f_X j_mh`.
    pub jxk: Vec8,
    pub jxc: Vec8,
    pub jzk: Vec8,
    pub jzc: Vec8,
    pub jx_mg: f64,
    pub jx_mh: f64,
    pub jz_mg: f64,
    pub jz_mh: f64,
}

/// Per-variant scalars and initial state.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct VarData {
    pub sys: u32,
    pub alpha: f64,
    pub beta: f64,
    pub f0: f64,
    /// F0 / alpha: the penetration that carries F0.
    pub y0: f64,
    /// sign(mu) V: sliding velocity of the strip at rest.
    pub v_base: f64,
    pub mu_abs: f64,
    pub v_eps: f64,
    pub stribeck_a: f64,
    pub stribeck_v: f64,
    pub speed: f64,
    /// Wire profile amplitude (m) and wavenumber 2 pi / lambda (1/m).
    pub wire_amp: f64,
    pub wire_k: f64,
    /// A wire dip (an excitation; 0 = none): depth (m), start time (s) and angular rate
    /// 2 pi / duration (rad/s), see [`crate::model::laws::wire_dip`].
    pub dip_depth: f64,
    pub dip_t0: f64,
    pub dip_w: f64,
    /// Static penetration at the sliding equilibrium (m).
    pub y_static: f64,
    /// The static sliding state q_s the integrated deviations are measured from.
    pub q_static: Vec8,
    /// Initial deviation from q_s and initial velocity.
    pub q0: Vec8,
    pub qd0: Vec8,
    /// Envelope probe: the velocity `probe . q'` whose envelope and zero crossings give the
    /// growth rate and frequency. One-hot on the DOF that carries most kinetic energy in the
    /// least-stable mode, so it is a plain state component, resolved in f32 as well as in f64
    /// (the penetration itself is a difference 10^4 times smaller than the motion).
    pub probe: Vec8,
}

/// Quantities derived from a variant's data, computed here once for both backends.
impl VarData {
    /// Static contact force alpha y_s (N).
    pub fn f_cs(&self) -> f64 {
        self.alpha * self.y_static
    }

    /// Static friction factor mu_k(V) sgn_eps(v_base): f_Xs = -S0 f_cs.
    pub fn s0(&self) -> f64 {
        crate::model::laws::coulomb_factor(self.mu_abs, self.v_base, self.v_eps * self.v_eps)
    }

    /// exp(-V / v_s), which makes the Stribeck law give |mu| at the train speed.
    pub fn e_v(&self) -> f64 {
        (-self.speed / self.stribeck_v).exp()
    }

    /// Phase rate of the wire profile under the moving strip, k V (rad/s).
    pub fn wire_w(&self) -> f64 {
        self.wire_k * self.speed
    }
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Batch {
    /// Largest DOF count over the systems.
    pub n_dof: usize,
    pub systems: Vec<SysData>,
    pub variants: Vec<VarData>,
}

#[derive(Debug, Error)]
pub enum BatchError {
    #[error("variant {index}: {source}")]
    Linear { index: usize, source: LinearError },
    #[error("variant {index}: {n} DOFs exceed the integrator's limit of {MAX_DOF}")]
    TooManyDofs { index: usize, n: usize },
    #[error("variant {index}: {source}")]
    Inadmissible { index: usize, source: super::admissible::Inadmissible },
}

/// Why one variant of a batch cannot start.
#[derive(Debug, Clone, Error)]
enum VariantError {
    #[error(transparent)]
    Linear(#[from] LinearError),
    #[error(transparent)]
    Inadmissible(#[from] super::admissible::Inadmissible),
}

impl BatchError {
    /// The variant at fault (its index in the systems given).
    pub fn index(&self) -> usize {
        match self {
            BatchError::Linear { index, .. }
            | BatchError::TooManyDofs { index, .. }
            | BatchError::Inadmissible { index, .. } => *index,
        }
    }

    /// Whether the variant's model itself is at fault (no sliding state, too many DOFs).
    pub fn is_input(&self) -> bool {
        match self {
            BatchError::Linear { source, .. } => source.is_input(),
            BatchError::TooManyDofs { .. } | BatchError::Inadmissible { .. } => true,
        }
    }
}

pub fn pad(v: &DVector<f64>) -> Vec8 {
    let mut out = [0.0; MAX_DOF];
    out[..v.len()].copy_from_slice(v.as_slice());
    out
}

/// Matrices of a system (the envelope probe is per variant, see `initial_state`).
fn sys_data(s: &System) -> SysData {
    let n = s.ndof();
    let chol = s.mass.clone().cholesky().expect("assembled mass matrices are positive definite");
    let ak_m = chol.solve(&s.stiffness);
    let ac_m = chol.solve(&s.damping);
    let mg_v = chol.solve(&s.g);
    let mh_v = chol.solve(&s.h);
    let mut ak = [[0.0; MAX_DOF]; MAX_DOF];
    let mut ac = [[0.0; MAX_DOF]; MAX_DOF];
    for i in 0..n {
        for j in 0..n {
            ak[i][j] = ak_m[(i, j)];
            ac[i][j] = ac_m[(i, j)];
        }
    }
    SysData {
        n,
        ak,
        ac,
        mg: pad(&mg_v),
        mh: pad(&mh_v),
        g: pad(&s.g),
        h: pad(&s.h),
        jxk: pad(&(ak_m.transpose() * &s.joint_x)),
        jxc: pad(&(ac_m.transpose() * &s.joint_x)),
        jzk: pad(&(ak_m.transpose() * &s.joint_z)),
        jzc: pad(&(ac_m.transpose() * &s.joint_z)),
        jx_mg: s.joint_x.dot(&mg_v),
        jx_mh: s.joint_x.dot(&mh_v),
        jz_mg: s.joint_z.dot(&mg_v),
        jz_mh: s.joint_z.dot(&mh_v),
    }
}

/// The initial state: the static sliding state plus the least-stable mode alone,
/// `x(0) = Re(a psi)` with `psi = (phi, lambda phi)`, which in the linear regime is exactly the
/// motion `Re(a psi e^(lambda t))`. Scaled so the mode's largest DOF velocity is `kick`.
/// Returns (deviation q0 - q_s, qd0, probe).
fn initial_state(s: &System, modal: &crate::linear::ModalAnalysis, kick: f64) -> (Vec8, Vec8, Vec8) {
    let least = modal.least_stable();
    let lambda = least.lambda;
    let a = kick / lambda.norm().max(1e-12);
    let q0 = least.shape.map(|p| p.re * a);
    let qd0 = least.shape.map(|p| (lambda * p).re * a);
    let e = |i: usize| s.mass[(i, i)] * least.shape[i].norm_sqr();
    let dof = (0..s.ndof()).max_by(|&x, &y| e(x).total_cmp(&e(y))).unwrap_or(0);
    let mut probe = [0.0; MAX_DOF];
    probe[dof] = 1.0;
    (pad(&q0), pad(&qd0), probe)
}

fn key(d: &SysData) -> Vec<u64> {
    let mut k = vec![d.n as u64];
    for row in d.ak.iter().chain(d.ac.iter()) {
        k.extend(row.iter().map(|x| x.to_bits()));
    }
    for v in [&d.mg, &d.mh, &d.g, &d.h, &d.jxk, &d.jxc, &d.jzk, &d.jzc] {
        k.extend(v.iter().map(|x| x.to_bits()));
    }
    k.extend([d.jx_mg, d.jx_mh, d.jz_mg, d.jz_mh].map(f64::to_bits));
    k
}

impl Batch {
    /// A batch of `variants` (whose `sys` index this batch's systems) holding only the systems
    /// they use, re-indexed: a chunk of a large batch without a copy of every system.
    pub fn select(&self, variants: &[VarData]) -> Batch {
        let mut remap = vec![u32::MAX; self.systems.len()];
        let mut systems = Vec::new();
        let variants = variants
            .iter()
            .map(|v| {
                let s = &mut remap[v.sys as usize];
                if *s == u32::MAX {
                    *s = systems.len() as u32;
                    systems.push(self.systems[v.sys as usize].clone());
                }
                VarData { sys: *s, ..v.clone() }
            })
            .collect();
        Batch { n_dof: self.n_dof, systems, variants }
    }

    /// Build a batch from assembled systems, each starting at its static sliding state plus a
    /// kick along its least-stable mode.
    pub fn from_systems(systems: &[System], cfg: &RunConfig) -> Result<Batch, BatchError> {
        let mut index: HashMap<Vec<u64>, u32> = HashMap::new();
        let mut sys_out = Vec::new();
        let mut variants = Vec::with_capacity(systems.len());
        if let Some((index, s)) = systems.iter().enumerate().find(|(_, s)| s.ndof() > MAX_DOF) {
            return Err(BatchError::TooManyDofs { index, n: s.ndof() });
        }
        let mut n_dof = 1;
        // Static states and modal kicks: one eigen-decomposition per variant, in parallel.
        let starts: Vec<_> = systems
            .par_iter()
            .map(|s| {
                let modal = modes(s)?;
                super::admissible::check(s, &modal, cfg.dt)?;
                let (q0, qd0, probe) = initial_state(s, &modal, cfg.kick_m_per_s);
                Ok((modal.linearised, q0, qd0, probe))
            })
            .collect::<Vec<Result<_, VariantError>>>();
        for (i, s) in systems.iter().enumerate() {
            n_dof = n_dof.max(s.ndof());
            let d = sys_data(s);
            let next = sys_out.len() as u32;
            let id = *index.entry(key(&d)).or_insert_with(|| {
                sys_out.push(d);
                next
            });
            let (lin, q0, qd0, probe) = starts[i].clone().map_err(|e| match e {
                VariantError::Linear(source) => BatchError::Linear { index: i, source },
                VariantError::Inadmissible(source) => BatchError::Inadmissible { index: i, source },
            })?;
            let c = &s.contact;
            let f = &s.friction;
            variants.push(VarData {
                sys: id,
                alpha: c.alpha,
                beta: c.beta,
                f0: c.f0,
                y0: c.f0 / c.alpha,
                v_base: f.base_sliding_velocity(),
                mu_abs: f.mu.abs(),
                v_eps: f.v_eps,
                stribeck_a: f.stribeck_a,
                stribeck_v: f.stribeck_v,
                speed: f.speed,
                wire_amp: s.wire.amplitude_m,
                wire_k: std::f64::consts::TAU / s.wire.wavelength_m,
                dip_depth: 0.0,
                dip_t0: 0.0,
                dip_w: 0.0,
                y_static: lin.contact_force_n / c.alpha,
                q_static: pad(&lin.q_static),
                q0,
                qd0,
                probe,
            });
        }
        Ok(Batch { n_dof, systems: sys_out, variants })
    }

    pub fn len(&self) -> usize {
        self.variants.len()
    }

    pub fn is_empty(&self) -> bool {
        self.variants.is_empty()
    }
}

/// A batch assembled from pieces, each a [`Batch::from_systems`] over some of the variants,
/// with the systems they share deduplicated across pieces: the same batch as one
/// `from_systems` over all of them, with only one piece's [`System`]s alive at a time.
#[derive(Debug)]
pub struct BatchBuilder {
    batch: Batch,
    index: HashMap<Vec<u64>, u32>,
}

impl Default for BatchBuilder {
    fn default() -> Self {
        BatchBuilder { batch: Batch { n_dof: 1, systems: Vec::new(), variants: Vec::new() }, index: HashMap::new() }
    }
}

impl BatchBuilder {
    /// Append a piece's variants (after those appended before).
    pub fn append(&mut self, piece: Batch) {
        let out = &mut self.batch;
        out.n_dof = out.n_dof.max(piece.n_dof);
        let remap: Vec<u32> = piece
            .systems
            .into_iter()
            .map(|d| {
                let next = out.systems.len() as u32;
                *self.index.entry(key(&d)).or_insert_with(|| {
                    out.systems.push(d);
                    next
                })
            })
            .collect();
        out.variants.extend(piece.variants.into_iter().map(|mut v| {
            v.sys = remap[v.sys as usize];
            v
        }));
    }

    pub fn len(&self) -> usize {
        self.batch.len()
    }

    pub fn is_empty(&self) -> bool {
        self.batch.is_empty()
    }

    pub fn finish(self) -> Batch {
        self.batch
    }
}
