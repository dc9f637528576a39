//! Reduced pantograph models: parameters, DOFs and the assembled equations of motion.
//!
//! Every model kind reduces to one shape, [`System`]:
//!
//! ```text
//! M q'' + C_s q' + K_s q = F0 G^T - f_c G^T + f_X H^T
//! ```
//!
//! with `G q` the contact point's vertical displacement (penetration grows with it), `H q` its
//! horizontal displacement along the direction of travel, `f_c` the unilateral penalty contact
//! force and `f_X` Coulomb friction on the strip. Linear analysis, time integration (CPU and GPU)
//! and every sweep work from this shape, so a model is defined once: its kind (which DOFs, how
//! `M`, `K_s`, `C_s`, `G`, `H` follow from the parameters) plus a preset holding the numbers.

mod articulated_frame;
pub mod laws;
mod lumped;
pub mod params;
pub mod preset;

use nalgebra::{DMatrix, DVector};
use thiserror::Error;

pub use params::{Constraint, EffectSpec, ParamError, ParamSpec, Params};
pub use preset::PresetError;

/// Which equations a preset's numbers feed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelKind {
    /// The 7-DOF articulated-frame model of `reference-model.md` (frame flutter).
    ArticulatedFrame,
    /// A vertical two-mass pantograph (head over frame); also the classic double-mass model.
    TwoMass,
    /// A single vertical mass.
    SingleMass,
}

impl ModelKind {
    pub const ALL: [ModelKind; 3] = [ModelKind::ArticulatedFrame, ModelKind::TwoMass, ModelKind::SingleMass];

    pub fn key(self) -> &'static str {
        match self {
            ModelKind::ArticulatedFrame => "articulated-frame",
            ModelKind::TwoMass => "two-mass",
            ModelKind::SingleMass => "single-mass",
        }
    }

    pub fn from_key(key: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.key() == key)
    }

    /// A parameter set of this kind with every value unset (NaN) and every effect off.
    pub fn blank_params(self) -> Params {
        use params::*;
        match self {
            ModelKind::ArticulatedFrame => {
                Params::new(&[ARTICULATED_FRAME_PARAMS, COMMON_PARAMS], ARTICULATED_FRAME_EFFECTS)
            }
            ModelKind::TwoMass => Params::new(&[TWO_MASS_PARAMS, COMMON_PARAMS], LUMPED_EFFECTS),
            ModelKind::SingleMass => Params::new(&[SINGLE_MASS_PARAMS, COMMON_PARAMS], LUMPED_EFFECTS),
        }
    }

    /// Assemble the equations of motion. Fails on parameter sets that give no valid model
    /// (a mass matrix that is not positive definite, a degenerate frame geometry).
    pub fn assemble(self, p: &Params) -> Result<System, ModelError> {
        let sys = match self {
            ModelKind::ArticulatedFrame => articulated_frame::assemble(p)?,
            ModelKind::TwoMass => lumped::assemble_two_mass(p),
            ModelKind::SingleMass => lumped::assemble_single_mass(p),
        };
        sys.check_mass()?;
        if sys.friction.mu != 0.0 && (sys.friction.speed.is_nan() || sys.friction.speed <= 0.0) {
            return Err(ModelError::NoSliding { mu: sys.friction.mu });
        }
        Ok(sys)
    }
}

/// Failures of model assembly from otherwise well-typed parameters.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    #[error(
        "the mass matrix is not positive definite (smallest eigenvalue {min_eigenvalue:.3e}, DOF `{dof}` has no inertia): \
         expected every DOF to carry mass; check the masses and inertias"
    )]
    MassNotPositiveDefinite { min_eigenvalue: f64, dof: &'static str },
    #[error("degenerate frame geometry: {0}")]
    Geometry(String),
    #[error(
        "mu = {mu} with speed_m_per_s = 0: sliding friction needs a sliding speed > 0 (set speed_m_per_s, or mu = 0 \
         for a pantograph at rest)"
    )]
    NoSliding { mu: f64 },
}

/// One linear spring: potential energy `k (b . q)^2 / 2`.
///
/// Keeping the springs (instead of only their sum `K_s`) lets the modal analysis report how a
/// mode's strain energy splits between them, the seed's way of naming a mode.
#[derive(Debug, Clone)]
pub struct Spring {
    pub name: &'static str,
    pub k: f64,
    pub b: DVector<f64>,
}

/// Normal contact law (seed 000 Eq. 4): `f_c = alpha y + beta y'` while `y > 0`.
#[derive(Debug, Clone, Copy)]
pub struct Contact {
    pub alpha: f64,
    pub beta: f64,
    pub f0: f64,
    /// Include `beta` in the linearised damping.
    pub beta_in_linear: bool,
}

/// Coulomb friction on the strip, with the optional Stribeck rise at low sliding speed.
#[derive(Debug, Clone, Copy)]
pub struct Friction {
    /// Signed: + knuckle-forward, - knuckle-backward.
    pub mu: f64,
    pub speed: f64,
    pub v_eps: f64,
    pub stribeck_a: f64,
    pub stribeck_v: f64,
}

impl Friction {
    fn inv_vs(&self) -> f64 {
        1.0 / self.stribeck_v
    }

    /// exp(-V / v_s): makes mu_k(V) = |mu| exactly.
    pub fn e_v(&self) -> f64 {
        (-self.speed / self.stribeck_v).exp()
    }

    /// Kinetic friction magnitude at sliding speed `|v|`; equals `|mu|` at the train speed.
    pub fn mu_k(&self, v_abs: f64) -> f64 {
        self.mu.abs() * laws::stribeck_factor(self.stribeck_a, v_abs, self.inv_vs(), self.e_v())
    }

    /// d mu_k / d|v|.
    pub fn mu_k_slope(&self, v_abs: f64) -> f64 {
        laws::stribeck_slope(self.mu.abs(), self.stribeck_a, v_abs, self.inv_vs())
    }

    /// Regularised sign, `v / sqrt(v^2 + eps^2)`.
    pub fn sgn(&self, v: f64) -> f64 {
        laws::regularised_sign(v, self.v_eps * self.v_eps)
    }

    /// d sgn / dv.
    pub fn sgn_slope(&self, v: f64) -> f64 {
        laws::regularised_sign_slope(v, self.v_eps * self.v_eps)
    }

    /// Sliding velocity of the strip relative to the wire at rest (`H q' = 0`).
    pub fn base_sliding_velocity(&self) -> f64 {
        if self.mu < 0.0 {
            -self.speed
        } else {
            self.speed
        }
    }

    /// Friction force along X on the strip for sliding velocity `v` and contact force `f_c`.
    pub fn force(&self, v: f64, f_c: f64) -> f64 {
        let eps2 = self.v_eps * self.v_eps;
        -laws::friction_factor(self.mu.abs(), v, eps2, self.stribeck_a, self.inv_vs(), self.e_v()) * f_c
    }
}

/// Wire-height profile seen by the strip: `z_w = A sin(2 pi x / lambda)`, `x = V t`.
#[derive(Debug, Clone, Copy)]
pub struct Wire {
    pub amplitude_m: f64,
    pub wavelength_m: f64,
}

/// An assembled model: everything downstream needs, in SI units.
#[derive(Debug, Clone)]
pub struct System {
    pub dof_names: Vec<&'static str>,
    pub dof_units: Vec<&'static str>,
    pub mass: DMatrix<f64>,
    pub springs: Vec<Spring>,
    /// `K_s = sum k b b^T`.
    pub stiffness: DMatrix<f64>,
    pub damping: DMatrix<f64>,
    /// Contact-point vertical displacement row.
    pub g: DVector<f64>,
    /// Contact-point horizontal (travel-direction) displacement row.
    pub h: DVector<f64>,
    /// Joint forces on the frame from the pan-head section, as the seed's force transducers
    /// measure them: `f_x = f_X + joint_x . q''`, `f_z = -f_c + joint_z . q''` (minus the
    /// head's inertia forces), so that `mu_est = f_x / f_z`.
    pub joint_x: DVector<f64>,
    pub joint_z: DVector<f64>,
    /// Vertical displacement of a strip point per metre of its X offset (the pan-head pitch);
    /// zero for vertical models, which have no pitch.
    pub pitch: DVector<f64>,
    /// X offset of the contact point from the pan-head joint line, m (the `a` in `g`).
    pub contact_offset_m: f64,
    /// Horizontal and vertical displacement rows of the pan-head body's centre of gravity and
    /// of the pan-head joint: where else than the strip an accelerometer may sit.
    pub head_cg: [DVector<f64>; 2],
    pub joint_point: [DVector<f64>; 2],
    pub contact: Contact,
    pub friction: Friction,
    pub wire: Wire,
}

/// Where an accelerometer sits on the pan-head.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Point {
    /// At the contact point on the strips (vertical: the strip; horizontal: rigid with the head).
    #[default]
    Strip,
    /// At the pan-head body's centre of gravity (h_h above the joint).
    HeadCg,
    /// At the pan-head joint J.
    Joint,
}

impl System {
    pub fn ndof(&self) -> usize {
        self.dof_names.len()
    }

    /// The (horizontal, vertical) displacement rows of `point`: an accelerometer there reads
    /// `row . q''`.
    pub fn point_rows(&self, point: Point) -> (&DVector<f64>, &DVector<f64>) {
        match point {
            Point::Strip => (&self.h, &self.g),
            Point::HeadCg => (&self.head_cg[0], &self.head_cg[1]),
            Point::Joint => (&self.joint_point[0], &self.joint_point[1]),
        }
    }

    /// Vertical displacement row of the strip point `x_m` along X from the pan-head joint line
    /// (the contact point is at `contact_offset_m`).
    pub fn strip_point(&self, x_m: f64) -> DVector<f64> {
        &self.g + (x_m - self.contact_offset_m) * &self.pitch
    }

    pub(crate) fn stiffness_of(n: usize, springs: &[Spring]) -> DMatrix<f64> {
        let mut k = DMatrix::zeros(n, n);
        for s in springs {
            k += s.k * &s.b * s.b.transpose();
        }
        k
    }

    /// Keep only the DOFs whose mask entry is true (rigid pin, rigid frame, ...).
    pub(crate) fn reduce(mut self, keep: &[bool]) -> System {
        let idx: Vec<usize> = keep.iter().enumerate().filter(|(_, k)| **k).map(|(i, _)| i).collect();
        if idx.len() == self.ndof() {
            return self;
        }
        let pick_v = |v: &DVector<f64>| DVector::from_iterator(idx.len(), idx.iter().map(|&i| v[i]));
        let pick_m = |m: &DMatrix<f64>| DMatrix::from_fn(idx.len(), idx.len(), |r, c| m[(idx[r], idx[c])]);
        self.mass = pick_m(&self.mass);
        self.damping = pick_m(&self.damping);
        self.springs = self
            .springs
            .into_iter()
            .map(|s| Spring { b: pick_v(&s.b), ..s })
            .filter(|s| s.b.iter().any(|x| *x != 0.0))
            .collect();
        self.stiffness = Self::stiffness_of(idx.len(), &self.springs);
        self.g = pick_v(&self.g);
        self.h = pick_v(&self.h);
        self.joint_x = pick_v(&self.joint_x);
        self.joint_z = pick_v(&self.joint_z);
        self.pitch = pick_v(&self.pitch);
        self.head_cg = [pick_v(&self.head_cg[0]), pick_v(&self.head_cg[1])];
        self.joint_point = [pick_v(&self.joint_point[0]), pick_v(&self.joint_point[1])];
        self.dof_names = idx.iter().map(|&i| self.dof_names[i]).collect();
        self.dof_units = idx.iter().map(|&i| self.dof_units[i]).collect();
        self
    }

    fn check_mass(&self) -> Result<(), ModelError> {
        let eig = self.mass.clone().symmetric_eigen();
        let (imin, min) =
            eig.eigenvalues.iter().copied().enumerate().min_by(|a, b| a.1.total_cmp(&b.1)).expect("at least one DOF");
        let scale = eig.eigenvalues.amax().max(f64::MIN_POSITIVE);
        if min.is_nan() || min <= 1e-12 * scale {
            let v = eig.eigenvectors.column(imin);
            let dof = self.dof_names[v.iamax()];
            return Err(ModelError::MassNotPositiveDefinite { min_eigenvalue: min, dof });
        }
        Ok(())
    }
}

/// A named model: its kind, its numbers and where they came from.
#[derive(Debug, Clone)]
pub struct Model {
    pub name: String,
    pub description: String,
    pub kind: ModelKind,
    pub params: Params,
    /// The preset file (or `bundled:NAME`) the numbers were read from.
    pub origin: String,
}

impl Model {
    pub fn system(&self) -> Result<System, ModelError> {
        self.kind.assemble(&self.params)
    }

    /// The canonical key of a parameter name or alias, if the model has it.
    pub fn canonical(&self, key: &str) -> Option<String> {
        self.params.index(key).map(|i| self.params.spec(i).key.to_string())
    }

    /// A copy with one parameter changed (constraint-checked); for sweeps and tracks.
    pub fn with(&self, key: &str, value: f64) -> Result<Model, ParamError> {
        let mut m = self.clone();
        m.params.set(key, value)?;
        Ok(m)
    }
}

/// Contact, friction and wire parameters common to every kind, in SI.
pub(crate) fn contact_and_friction(p: &Params) -> (Contact, Friction, Wire) {
    (
        Contact {
            alpha: p.get("alpha_n_per_m"),
            beta: p.get("beta_n_s_per_m"),
            f0: p.get("f0_n"),
            beta_in_linear: p.effect("beta_in_linear"),
        },
        Friction {
            mu: p.get("mu"),
            speed: p.get("speed_m_per_s"),
            v_eps: p.get("v_eps_m_per_s"),
            stribeck_a: p.get("stribeck_a"),
            stribeck_v: p.get("stribeck_v_m_per_s"),
        },
        Wire { amplitude_m: p.get("wire_amplitude_mm") * 1e-3, wavelength_m: p.get("wire_wavelength_m") },
    )
}
