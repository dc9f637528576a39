//! The rail's modal basis: sine modes of the section pinned at both ends, and why the
//! discrete supports cost almost nothing in it.
//!
//! Mass-normalised modes `phi_n(x) = phi_hat sin(n pi x / L)`, `phi_hat = sqrt(2 / (m L))`,
//! `n = 1..N`, bare frequencies `omega_n = (n pi / L)^2 sqrt(EI / m)`. A Winkler foundation
//! (`k_f`, `c_f` per metre) is diagonal in this basis: `omega_n^2 += k_f / m`, damping `+= c_f / m`.
//!
//! Discrete supports sit at `x_j = j s`, `j = 1..Ns-1` (`L = Ns s`). Because
//! `sin(n pi j / Ns) = sigma_n sin(r_n pi j / Ns)`, with `r_n` the residue of `n` folded into
//! `0..Ns` and `sigma_n` in {-1, 0, +1}, the support displacement of every mode of one residue
//! class is the same pattern, and the discrete orthogonality of that pattern over the supports
//! turns the dense coupling `sum_j k phi(x_j) phi(x_j)^T` into one rank-one term per class:
//!
//! ```text
//! generalised support force on mode n = -sigma_n (k Q_r + c Q'_r) / (m s),   Q_r = sum_{n in r} sigma_n q_n
//! ```
//!
//! (uniform supports). One right-hand side is then `O(N)` instead of `O(N Ns)`; the
//! static test against a two-span beam on a middle spring checks this algebra.

use nalgebra::{DMatrix, DVector};

use super::RailGeometry;

/// Residue class `r` in `1..Ns` and sign of mode `n` (class 0, sign 0: no support moves).
fn pattern_of(n: i64, ns: i64) -> (u32, f64) {
    let res = n.rem_euclid(2 * ns);
    if res == 0 || res == ns {
        (0, 0.0)
    } else if res < ns {
        (res as u32, 1.0)
    } else {
        ((2 * ns - res) as u32, -1.0)
    }
}

/// The modal rail: per-mode constants of the equations of motion, in SI.
#[derive(Debug, Clone)]
pub struct ModalBeam {
    pub geometry: RailGeometry,
    pub length_m: f64,
    pub phi_hat: f64,
    /// `pi / L`: the sine argument per metre.
    pub k_x: f64,
    /// Diagonal stiffness per unit modal mass: `omega_n^2 + k_f / m`.
    pub omega2: Vec<f64>,
    /// Diagonal damping: `2 zeta omega_n + c_f / m`.
    pub damp: Vec<f64>,
    /// `k / (m s)` and `c / (m s)` of the support classes.
    pub k_class: f64,
    pub c_class: f64,
}

impl ModalBeam {
    pub fn new(g: &RailGeometry) -> ModalBeam {
        let l = g.length_m();
        let m = g.mass_kg_per_m;
        let c_wave = (g.ei_n_m2 / m).sqrt();
        let mut b = ModalBeam {
            geometry: *g,
            length_m: l,
            phi_hat: (2.0 / (m * l)).sqrt(),
            k_x: std::f64::consts::PI / l,
            omega2: Vec::with_capacity(g.n_modes),
            damp: Vec::with_capacity(g.n_modes),
            k_class: g.k_support / (m * g.span_m),
            c_class: g.c_support / (m * g.span_m),
        };
        for n in 1..=g.n_modes {
            // Bare Euler-Bernoulli circular frequency, rad/s.
            let w = (n as f64 * b.k_x).powi(2) * c_wave;
            b.omega2.push(w * w + g.k_winkler / m);
            b.damp.push(2.0 * g.damping_ratio * w + g.c_winkler / m);
        }
        b
    }

    /// Class and sign of the modes `n = p + 1 (mod 2 Ns)`: the pattern the kernel folds.
    pub fn pattern(&self, p: usize) -> (u32, f64) {
        pattern_of(p as i64 + 1, self.geometry.n_spans as i64)
    }

    pub fn n_modes(&self) -> usize {
        self.omega2.len()
    }

    /// Mode shapes at `x`.
    pub fn shapes(&self, x: f64) -> Vec<f64> {
        (1..=self.n_modes()).map(|n| self.phi_hat * (n as f64 * self.k_x * x).sin()).collect()
    }

    /// Rail displacement at `x` for modal coordinates `q`.
    pub fn displacement(&self, q: &[f64], x: f64) -> f64 {
        self.shapes(x).iter().zip(q).map(|(p, q)| p * q).sum()
    }

    /// The undamped modal stiffness matrix (supports included), for eigen and static checks.
    pub fn stiffness_matrix(&self) -> DMatrix<f64> {
        let n = self.n_modes();
        DMatrix::from_fn(n, n, |i, j| {
            let ((ci, si), (cj, sj)) = (self.pattern(i), self.pattern(j));
            let sup = if ci == cj && ci != 0 { self.k_class * si * sj } else { 0.0 };
            sup + if i == j { self.omega2[i] } else { 0.0 }
        })
    }

    /// Static modal deflection under point loads `(x, P)` (upward positive).
    pub fn static_solution(&self, loads: &[(f64, f64)]) -> Vec<f64> {
        let mut f = DVector::zeros(self.n_modes());
        for &(x, p) in loads {
            f += DVector::from_vec(self.shapes(x)) * p;
        }
        let k = self.stiffness_matrix();
        k.cholesky().expect("modal stiffness is positive definite").solve(&f).as_slice().to_vec()
    }

    /// Natural frequencies (Hz) of the rail alone, supports included, ascending.
    pub fn natural_frequencies_hz(&self) -> Vec<f64> {
        let mut w: Vec<f64> = self
            .stiffness_matrix()
            .symmetric_eigen()
            .eigenvalues
            .iter()
            .map(|l| l.max(0.0).sqrt() / (2.0 * std::f64::consts::PI))
            .collect();
        w.sort_by(f64::total_cmp);
        w
    }

    /// Point stiffness of the rail at `x` (N/m): the static force per metre of deflection there.
    pub fn point_stiffness(&self, x: f64) -> f64 {
        let q = self.static_solution(&[(x, 1.0)]);
        1.0 / self.displacement(&q, x)
    }
}
