//! Hopf normal-form coefficients of a smooth vector field `x' = F(x)` at an equilibrium
//! (Kuznetsov, *Elements of Applied Bifurcation Theory*, 3rd ed., §8.7; Kuznetsov 1999, SIAM J.
//! Numer. Anal. 36:1104): the first Lyapunov coefficient `l1` and, where `l1` vanishes (a
//! Bautin point), the second `l2`, in the normal form
//!
//! ```text
//! w' = i omega w + c1 w |w|^2 + c2 w |w|^4,    x = 2 Re(w q) + ...,    l_k = Re(c_k) / omega
//! A q = i omega q,  A^T p = -i omega p,  <q, q> = 1,  <p, q> = 1,  <a, b> = conj(a)^T b
//! ```
//!
//! The derivatives are exact: the field is evaluated on [`Jet`]s, nested forward-mode dual
//! numbers (num-dual) that carry a value and its first five derivatives along one direction.
//! The symmetric multilinear forms `B, C, D, E` (orders 2..5) come from those directional
//! derivatives by polarisation, extended complex-multilinearly argument by argument.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64 as C64;
use num_dual::{Dual2, Dual3, DualNum};
use thiserror::Error;

use crate::precision::LawScalar;

/// A value and its first five derivatives along one direction `t`: third-order duals whose
/// parts are second-order duals in the same `t` (see [`jet_orders`]).
pub type Jet = Dual3<Dual2<f64>>;

/// The constant `x` as a jet.
pub fn jet_const(x: f64) -> Jet {
    Jet::from(x)
}

/// `x0 + t u` as a jet in `t`.
pub fn jet_line(x0: f64, u: f64) -> Jet {
    Dual3::new(Dual2::new(x0, u, 0.0), Dual2::new(u, 0.0, 0.0), Dual2::from(0.0), Dual2::from(0.0))
}

/// `d^k f / dt^k` at `t = 0`, k = 0..=5, of a jet computed from [`jet_line`] inputs. The outer
/// dual differentiates up to three times, the inner up to twice, both in the same `t`, so the
/// fourth and fifth derivatives are the inner parts of the outer third.
pub fn jet_orders(j: &Jet) -> [f64; 6] {
    [j.re.re, j.v1.re, j.v2.re, j.v3.re, j.v3.v1, j.v3.v2]
}

impl LawScalar for Jet {
    fn lit(x: f64) -> Self {
        jet_const(x)
    }
    fn law_sqrt(self) -> Self {
        DualNum::sqrt(&self)
    }
    fn law_exp(self) -> Self {
        DualNum::exp(&self)
    }
    fn law_abs(self) -> Self {
        // The laws take |v| of a sliding speed that never passes zero here (a Hopf point of
        // the sliding state), so the sign of the value decides it.
        if self.re.re < 0.0 {
            -self
        } else {
            self
        }
    }
}

/// A smooth vector field written about its equilibrium: `eval(x)` is `F(x_eq + x)`, with
/// `F(x_eq) = 0`, on jets.
pub trait SmoothField {
    fn dim(&self) -> usize;
    fn eval(&self, x: &[Jet]) -> Vec<Jet>;
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum NormalFormError {
    #[error(
        "no complex pair of eigenvalues: the equilibrium loses stability through a real eigenvalue, not a Hopf point"
    )]
    NoPair,
    #[error("not a Hopf point: the critical pair is {re:.3e} +- {im:.4} i 1/s, its real part not small against its frequency")]
    NotCritical { re: f64, im: f64 },
    #[error("another eigenvalue ({re:.3e} +- {im:.4} i 1/s) is unstable too: the centre manifold of the pair is not attracting")]
    OtherUnstable { re: f64, im: f64 },
    #[error("a linear solve of the normal form failed ({0}): a resonance (0, 2 i omega or 3 i omega an eigenvalue)")]
    Singular(&'static str),
}

/// The normal form at a Hopf point.
#[derive(Debug, Clone)]
pub struct HopfNormalForm {
    /// The critical pair `re_lambda +- i omega` (1/s); `re_lambda` is the residual of the
    /// boundary's root finding, the formulas take the pair as `+- i omega`.
    pub omega: f64,
    pub re_lambda: f64,
    pub c1: C64,
    /// First Lyapunov coefficient (negative: supercritical, a stable cycle grows from the
    /// point; positive: subcritical).
    pub l1: f64,
    /// `c2` and the second Lyapunov coefficient, where asked for (meaningful where `l1 = 0`).
    pub c2: Option<C64>,
    pub l2: Option<f64>,
    /// The critical eigenvector, `<q, q> = 1`: `x = 2 Re(w q)`.
    pub q: DVector<C64>,
}

/// Directional derivatives of `F` at the equilibrium along `u`, orders 0..=5.
fn directional(f: &dyn SmoothField, u: &[f64]) -> Vec<[f64; 6]> {
    let x: Vec<Jet> = u.iter().map(|&ui| jet_line(0.0, ui)).collect();
    f.eval(&x).iter().map(jet_orders).collect()
}

/// The Jacobian `dF/dx` at the equilibrium, column by column from the jets' first order.
pub fn jacobian(f: &dyn SmoothField) -> DMatrix<f64> {
    let n = f.dim();
    let mut a = DMatrix::zeros(n, n);
    let mut e = vec![0.0; n];
    for j in 0..n {
        e[j] = 1.0;
        for (i, d) in directional(f, &e).iter().enumerate() {
            a[(i, j)] = d[1];
        }
        e[j] = 0.0;
    }
    a
}

/// The real symmetric k-linear form `D^k F[c_1, ..., c_k]` by polarisation:
/// `1 / (2^(k-1) k!) sum_{eps, eps_1 = 1} (prod eps) D^k F[(sum eps_i c_i)^k]`.
fn real_form(f: &dyn SmoothField, args: &[Vec<f64>]) -> Vec<f64> {
    let k = args.len();
    let n = f.dim();
    let mut out = vec![0.0; n];
    let fact: f64 = (1..=k).map(|i| i as f64).product();
    let scale = 1.0 / (f64::powi(2.0, k as i32 - 1) * fact);
    for mask in 0..(1usize << (k - 1)) {
        let mut u = args[0].clone();
        let mut sign = 1.0;
        for (i, a) in args.iter().enumerate().skip(1) {
            let e = if mask >> (i - 1) & 1 == 1 { -1.0 } else { 1.0 };
            sign *= e;
            for (ui, ai) in u.iter_mut().zip(a) {
                *ui += e * ai;
            }
        }
        for (o, d) in out.iter_mut().zip(directional(f, &u)) {
            *o += sign * scale * d[k];
        }
    }
    out
}

/// The complex-multilinear extension of the k-th form (k = args.len(), 2..=5).
pub fn form(f: &dyn SmoothField, args: &[&DVector<C64>]) -> DVector<C64> {
    let k = args.len();
    assert!((2..=5).contains(&k), "forms of order 2 to 5");
    let n = f.dim();
    let mut out = DVector::from_element(n, C64::new(0.0, 0.0));
    // Each argument is re + i im: the form is the sum over the 2^k choices, times i^(#im).
    for choice in 0..(1usize << k) {
        let parts: Vec<Vec<f64>> = args
            .iter()
            .enumerate()
            .map(|(i, a)| a.iter().map(|z| if choice >> i & 1 == 1 { z.im } else { z.re }).collect())
            .collect();
        if parts.iter().any(|p| p.iter().all(|&v| v == 0.0)) {
            continue;
        }
        let ims = choice.count_ones();
        let unit = [C64::new(1.0, 0.0), C64::new(0.0, 1.0), C64::new(-1.0, 0.0), C64::new(0.0, -1.0)][ims as usize % 4];
        for (o, v) in out.iter_mut().zip(real_form(f, &parts)) {
            *o += unit * v;
        }
    }
    out
}

fn dot(a: &DVector<C64>, b: &DVector<C64>) -> C64 {
    a.iter().zip(b.iter()).map(|(x, y)| x.conj() * y).sum()
}

fn complexify(a: &DMatrix<f64>) -> DMatrix<C64> {
    a.map(|v| C64::new(v, 0.0))
}

/// `(z I - A)^-1 r`.
fn resolvent(a: &DMatrix<C64>, z: C64, r: &DVector<C64>, what: &'static str) -> Result<DVector<C64>, NormalFormError> {
    let n = a.nrows();
    let m = DMatrix::from_diagonal_element(n, n, z) - a;
    let x = m.lu().solve(r).ok_or(NormalFormError::Singular(what))?;
    if x.iter().all(|v| v.re.is_finite() && v.im.is_finite()) {
        Ok(x)
    } else {
        Err(NormalFormError::Singular(what))
    }
}

/// A null vector of `M - lambda I` by two steps of inverse iteration at the eigenvalue.
fn null_vector(m: &DMatrix<C64>, lambda: C64) -> Result<DVector<C64>, NormalFormError> {
    let n = m.nrows();
    // Shifted off the eigenvalue by a few ulps of its size, so the LU does not meet an exact
    // zero pivot; the solve's growth is the direction wanted.
    let shift = lambda + C64::new(1e-12, 1e-12) * lambda.norm().max(1.0);
    let lu = (m - DMatrix::from_diagonal_element(n, n, shift)).lu();
    let mut x = DVector::from_fn(n, |i, _| C64::new(1.0 + 0.1 * i as f64, 0.3 - 0.05 * i as f64));
    for _ in 0..3 {
        x = lu.solve(&x).ok_or(NormalFormError::Singular("eigenvector"))?;
        let norm = x.norm();
        if !norm.is_finite() || norm == 0.0 {
            return Err(NormalFormError::Singular("eigenvector"));
        }
        x /= C64::new(norm, 0.0);
    }
    Ok(x)
}

/// The normal form at the Hopf point of `f` (its least-stable complex pair taken as critical);
/// with `second`, also `c2` and `l2`.
pub fn hopf_normal_form(f: &dyn SmoothField, second: bool) -> Result<HopfNormalForm, NormalFormError> {
    let a_real = jacobian(f);
    let eig = a_real.complex_eigenvalues();
    let pair = eig
        .iter()
        .filter(|l| l.im > 0.0)
        .copied()
        .max_by(|x, y| x.re.total_cmp(&y.re))
        .ok_or(NormalFormError::NoPair)?;
    if pair.re.abs() > 1e-6 * pair.im.max(1.0) {
        return Err(NormalFormError::NotCritical { re: pair.re, im: pair.im });
    }
    if let Some(other) = eig.iter().find(|l| {
        l.re > 1e-6 * pair.im.max(1.0)
            && (**l - pair).norm() > 1e-9 * pair.norm()
            && (**l - pair.conj()).norm() > 1e-9 * pair.norm()
    }) {
        return Err(NormalFormError::OtherUnstable { re: other.re, im: other.im.abs() });
    }
    let omega = pair.im;
    let iw = C64::new(0.0, omega);
    let a = complexify(&a_real);
    let mut q = null_vector(&a, pair)?;
    q /= C64::new(dot(&q, &q).re.sqrt(), 0.0);
    let mut p = null_vector(&a.transpose(), pair.conj())?;
    let pq = dot(&p, &q);
    p /= pq.conj();
    let qb = q.conjugate();
    let zero = C64::new(0.0, 0.0);
    let b = |x: &DVector<C64>, y: &DVector<C64>| form(f, &[x, y]);
    let c = |x: &DVector<C64>, y: &DVector<C64>, z: &DVector<C64>| form(f, &[x, y, z]);

    let h20 = resolvent(&a, iw * 2.0, &b(&q, &q), "h20 at 2 i omega")?;
    let h11 = resolvent(&a, zero, &b(&q, &qb), "h11 at 0")?;
    let r21 = c(&q, &q, &qb) + b(&qb, &h20) + b(&q, &h11) * C64::new(2.0, 0.0);
    let g21 = dot(&p, &r21);
    let c1 = g21 / 2.0;
    let l1 = c1.re / omega;
    let (mut c2, mut l2) = (None, None);
    if second {
        let d = |w: &DVector<C64>, x: &DVector<C64>, y: &DVector<C64>, z: &DVector<C64>| form(f, &[w, x, y, z]);
        let k = |v: f64| C64::new(v, 0.0);
        let h30 = resolvent(&a, iw * 3.0, &(c(&q, &q, &q) + b(&q, &h20) * k(3.0)), "h30 at 3 i omega")?;
        // (i omega - A) h21 = r21 - g21 q with <p, h21> = 0: the bordered system.
        let n = a.nrows();
        let mut bord = DMatrix::from_element(n + 1, n + 1, zero);
        bord.view_mut((0, 0), (n, n)).copy_from(&(DMatrix::from_diagonal_element(n, n, iw) - &a));
        for i in 0..n {
            bord[(i, n)] = q[i];
            bord[(n, i)] = p[i].conj();
        }
        let mut rhs = DVector::from_element(n + 1, zero);
        rhs.rows_mut(0, n).copy_from(&(&r21 - &q * g21));
        let sol = bord.lu().solve(&rhs).ok_or(NormalFormError::Singular("h21 at i omega"))?;
        let h21: DVector<C64> = sol.rows(0, n).into_owned();
        let h20b = h20.conjugate();
        let h21b = h21.conjugate();
        let r31 = d(&q, &q, &q, &qb)
            + c(&q, &q, &h11) * k(3.0)
            + c(&q, &qb, &h20) * k(3.0)
            + b(&h20, &h11) * k(3.0)
            + b(&qb, &h30)
            + b(&q, &h21) * k(3.0)
            - &h20 * (g21 * 3.0);
        let h31 = resolvent(&a, iw * 2.0, &r31, "h31 at 2 i omega")?;
        let r22 = d(&q, &q, &qb, &qb)
            + c(&q, &qb, &h11) * k(4.0)
            + c(&qb, &qb, &h20)
            + c(&q, &q, &h20b)
            + b(&h11, &h11) * k(2.0)
            + b(&q, &h21b) * k(2.0)
            + b(&qb, &h21) * k(2.0)
            + b(&h20b, &h20)
            - &h11 * ((g21 + g21.conj()) * 2.0);
        let h22 = resolvent(&a, zero, &r22, "h22 at 0")?;
        let r32 = form(f, &[&q, &q, &q, &qb, &qb])
            + d(&q, &q, &q, &h20b)
            + d(&q, &qb, &qb, &h20) * k(3.0)
            + d(&q, &q, &qb, &h11) * k(6.0)
            + c(&qb, &qb, &h30)
            + c(&q, &q, &h21b) * k(3.0)
            + c(&q, &qb, &h21) * k(6.0)
            + c(&q, &h20b, &h20) * k(3.0)
            + c(&q, &h11, &h11) * k(6.0)
            + c(&qb, &h20, &h11) * k(6.0)
            + b(&qb, &h31) * k(2.0)
            + b(&q, &h22) * k(3.0)
            + b(&h20b, &h30)
            + b(&h21b, &h20) * k(3.0)
            + b(&h11, &h21) * k(6.0);
        let cc2 = dot(&p, &r32) / 12.0;
        c2 = Some(cc2);
        l2 = Some(cc2.re / omega);
    }
    Ok(HopfNormalForm { omega, re_lambda: pair.re, c1, l1, c2, l2, q })
}
