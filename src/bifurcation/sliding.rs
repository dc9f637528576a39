//! The smooth vector field of sliding in contact: the nonlinear model of [`crate::model::System`]
//! while the strip stays on the wire, written about its static sliding state, in first-order
//! form `x = (q - q_s, q')`:
//!
//! ```text
//! M q'' = -K_s x - C_s x' - (f_c - f_cs) G^T + (f_X - f_Xs) H^T
//! f_c = f_cs + alpha G x + beta_lin G x'          f_X = -S(v0 + H x') f_c
//! ```
//!
//! `S` is `model::laws::friction_factor` itself, evaluated on jets. `beta_lin` is the contact
//! damping as the linear analysis takes it (`beta` on both signs of `y'` where the model puts
//! beta in the linear model, else 0), so the Jacobian of this field *is* the linear analysis'
//! state matrix and its Hopf points are the boundaries' (`tests/bifurcation.rs` holds them
//! together). The time integrator's `beta max(y', 0)` and contact loss at `y = 0` are the two
//! non-smooth parts this field leaves out: [`SlidingField::opening_amplitude`] says how large an
//! oscillation may grow before the first of them matters.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64 as C64;

use super::normal_form::{jet_const, Jet, SmoothField};
use crate::linear::{linearise, LinearError};
use crate::model::{laws, System};

pub struct SlidingField {
    n: usize,
    minv: DMatrix<f64>,
    ks: DMatrix<f64>,
    cs: DMatrix<f64>,
    g: DVector<f64>,
    h: DVector<f64>,
    alpha: f64,
    beta_lin: f64,
    /// Static contact force (N) and the friction law's constants.
    pub f_cs: f64,
    v0: f64,
    mu_abs: f64,
    eps2: f64,
    str_a: f64,
    inv_vs: f64,
    e_v: f64,
    s0: f64,
}

impl SlidingField {
    pub fn new(sys: &System) -> Result<Self, LinearError> {
        let lin = linearise(sys)?;
        let minv = sys.mass.clone().try_inverse().ok_or(LinearError::SingularMass)?;
        let fr = &sys.friction;
        let c = &sys.contact;
        let v0 = fr.base_sliding_velocity();
        let eps2 = fr.v_eps * fr.v_eps;
        let inv_vs = 1.0 / fr.stribeck_v;
        let e_v = fr.e_v();
        let s0 = laws::friction_factor(fr.mu.abs(), v0, eps2, fr.stribeck_a, inv_vs, e_v);
        Ok(SlidingField {
            n: sys.ndof(),
            minv,
            ks: sys.stiffness.clone(),
            cs: sys.damping.clone(),
            g: sys.g.clone(),
            h: sys.h.clone(),
            alpha: c.alpha,
            beta_lin: if c.beta_in_linear { c.beta } else { 0.0 },
            f_cs: lin.contact_force_n,
            v0,
            mu_abs: fr.mu.abs(),
            eps2,
            str_a: fr.stribeck_a,
            inv_vs,
            e_v,
            s0,
        })
    }

    /// Static penetration `y_s = f_cs / alpha` (m): a vertical oscillation of the contact
    /// point larger than this opens the contact.
    pub fn static_penetration_m(&self) -> f64 {
        self.f_cs / self.alpha
    }

    /// The normal-form amplitude `|w|` at which the oscillation `x = 2 Re(w q)` opens the
    /// contact (`2 |G q| |w| = y_s`).
    pub fn opening_amplitude(&self, q: &DVector<C64>) -> f64 {
        let gq: C64 = (0..self.n).map(|i| q[i] * self.g[i]).sum();
        self.static_penetration_m() / (2.0 * gq.norm())
    }

    /// Whether the model's contact damping makes even the smallest oscillation non-smooth: the
    /// rate `y'` reverses in every cycle, and `beta max(y', 0)` differs from the `beta y'` of
    /// this field at any amplitude.
    pub fn damping_is_one_sided(&self) -> bool {
        self.beta_lin > 0.0
    }
}

fn dot(row: &DVector<f64>, x: &[Jet]) -> Jet {
    let mut s = jet_const(0.0);
    for (r, xi) in row.iter().zip(x) {
        if *r != 0.0 {
            s += *xi * *r;
        }
    }
    s
}

impl SmoothField for SlidingField {
    fn dim(&self) -> usize {
        2 * self.n
    }

    fn eval(&self, x: &[Jet]) -> Vec<Jet> {
        let n = self.n;
        let (q, v) = x.split_at(n);
        let s = dot(&self.g, q) * self.alpha + dot(&self.g, v) * self.beta_lin;
        let u = dot(&self.h, v);
        let f_c = s + self.f_cs;
        let lit = jet_const;
        let sf = laws::friction_factor(
            lit(self.mu_abs),
            u + self.v0,
            lit(self.eps2),
            lit(self.str_a),
            lit(self.inv_vs),
            lit(self.e_v),
        );
        // f_X - f_Xs = -S f_c + S0 f_cs
        let dfx = -(sf * f_c) + self.s0 * self.f_cs;
        let mut force = vec![jet_const(0.0); n];
        for (i, fi) in force.iter_mut().enumerate() {
            let mut acc = dfx * self.h[i] - s * self.g[i];
            for j in 0..n {
                if self.ks[(i, j)] != 0.0 {
                    acc -= q[j] * self.ks[(i, j)];
                }
                if self.cs[(i, j)] != 0.0 {
                    acc -= v[j] * self.cs[(i, j)];
                }
            }
            *fi = acc;
        }
        let mut out: Vec<Jet> = v.to_vec();
        for i in 0..n {
            let mut acc = jet_const(0.0);
            for (j, fj) in force.iter().enumerate() {
                acc += *fj * self.minv[(i, j)];
            }
            out.push(acc);
        }
        out
    }
}
