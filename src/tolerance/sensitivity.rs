//! Variance-based sensitivity: first-order and total Sobol indices by the Saltelli (2010)
//! design — two independent quasi-random matrices A, B of N points and, per input i, A with
//! column i from B — with Saltelli's first-order estimator and Jansen's total-effect
//! estimator, and percentile bootstrap intervals (seeded). Inputs must be independent: for
//! correlated inputs the indices do not decompose the variance and are refused by the caller.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use super::spec::Sampling;

/// One input's indices with 95 % bootstrap intervals.
#[derive(Debug, Clone, Serialize)]
pub struct Index {
    pub first: f64,
    pub first_lo: f64,
    pub first_hi: f64,
    pub total: f64,
    pub total_lo: f64,
    pub total_hi: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Indices {
    pub inputs: Vec<Index>,
    /// Base points N and model evaluations N (k + 2).
    pub base_points: u32,
    pub evaluations: usize,
    /// Base points dropped because an evaluation failed (their rows of A, B and every A_B^i).
    pub dropped: usize,
    pub mean: f64,
    pub variance: f64,
}

/// First-order and total indices of every input, from one (re)sample.
type Estimates = (Vec<f64>, Vec<f64>);

/// The estimators on the rows `rows` of the evaluations.
fn estimate(fa: &[f64], fb: &[f64], fab: &[Vec<f64>], rows: &[usize]) -> Estimates {
    let n = rows.len() as f64;
    let all: Vec<f64> = rows.iter().flat_map(|&j| [fa[j], fb[j]]).collect();
    let mean = all.iter().sum::<f64>() / all.len() as f64;
    let var = all.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (all.len() as f64 - 1.0);
    let k = fab.len();
    let mut s = vec![0.0; k];
    let mut st = vec![0.0; k];
    for i in 0..k {
        let (mut a, mut b) = (0.0, 0.0);
        for &j in rows {
            a += fb[j] * (fab[i][j] - fa[j]);
            b += (fa[j] - fab[i][j]).powi(2);
        }
        s[i] = if var > 0.0 { a / n / var } else { 0.0 };
        st[i] = if var > 0.0 { b / (2.0 * n) / var } else { 0.0 };
    }
    (s, st)
}

fn percentile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let i = ((v.len() - 1) as f64 * q).round() as usize;
    v[i]
}

/// Sobol indices of `f` over `k` independent inputs given as unit-cube coordinates (the caller
/// maps them to its distributions); `f` returns None for a failed evaluation.
pub fn sobol_indices(
    k: usize,
    n: u32,
    seed: u32,
    bootstrap: usize,
    f: impl Fn(&[f64]) -> Option<f64> + Sync,
) -> Indices {
    // One 2k-dimensional sequence: A from its first k coordinates, B from the next k.
    let u = super::sampling::unit_cube(Sampling::Sobol, n, 2 * k, seed);
    let a: Vec<&[f64]> = u.iter().map(|r| &r[..k]).collect();
    let b: Vec<&[f64]> = u.iter().map(|r| &r[k..]).collect();
    let eval = |pts: Vec<Vec<f64>>| -> Vec<Option<f64>> { pts.par_iter().map(|p| f(p)).collect() };
    let fa = eval(a.iter().map(|r| r.to_vec()).collect());
    let fb = eval(b.iter().map(|r| r.to_vec()).collect());
    let fab: Vec<Vec<Option<f64>>> = (0..k)
        .map(|i| {
            eval(
                (0..n as usize)
                    .map(|j| {
                        let mut p = a[j].to_vec();
                        p[i] = b[j][i];
                        p
                    })
                    .collect(),
            )
        })
        .collect();
    let finite = |x: &Option<f64>| x.is_some_and(f64::is_finite);
    let ok: Vec<usize> =
        (0..n as usize).filter(|&j| finite(&fa[j]) && finite(&fb[j]) && fab.iter().all(|c| finite(&c[j]))).collect();
    let un = |v: &[Option<f64>]| v.iter().map(|x| x.unwrap_or(f64::NAN)).collect::<Vec<f64>>();
    let (fa, fb) = (un(&fa), un(&fb));
    let fab: Vec<Vec<f64>> = fab.iter().map(|c| un(c)).collect();
    let (s, st) = estimate(&fa, &fb, &fab, &ok);
    let mut rng = ChaCha8Rng::seed_from_u64(seed as u64 ^ 0x5eed_b007);
    let draws: Vec<Vec<usize>> =
        (0..bootstrap).map(|_| (0..ok.len()).map(|_| ok[rng.random_range(0..ok.len())]).collect()).collect();
    let boot: Vec<Estimates> = draws.par_iter().map(|rows| estimate(&fa, &fb, &fab, rows)).collect();
    let all: Vec<f64> = ok.iter().flat_map(|&j| [fa[j], fb[j]]).collect();
    let mean = all.iter().sum::<f64>() / all.len().max(1) as f64;
    let variance = all.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (all.len() as f64 - 1.0).max(1.0);
    let interval = |pick: &dyn Fn(&Estimates) -> f64, point: f64| -> (f64, f64) {
        if boot.is_empty() {
            return (point, point);
        }
        let v: Vec<f64> = boot.iter().map(pick).collect();
        (percentile(v.clone(), 0.025), percentile(v, 0.975))
    };
    let inputs = (0..k)
        .map(|i| {
            let (first_lo, first_hi) = interval(&|b| b.0[i], s[i]);
            let (total_lo, total_hi) = interval(&|b| b.1[i], st[i]);
            Index { first: s[i], first_lo, first_hi, total: st[i], total_lo, total_hi }
        })
        .collect();
    Indices {
        inputs,
        base_points: n,
        evaluations: n as usize * (k + 2),
        dropped: n as usize - ok.len(),
        mean,
        variance,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Ishigami function, inputs uniform on [-pi, pi]: a = 7, b = 0.1.
    fn ishigami(u: &[f64]) -> Option<f64> {
        let x: Vec<f64> = u.iter().map(|v| -PI + 2.0 * PI * v).collect();
        Some(x[0].sin() + 7.0 * x[1].sin().powi(2) + 0.1 * x[2].powi(4) * x[0].sin())
    }

    #[test]
    fn ishigami_indices_match_the_analytic_values() {
        // Analytic (Ishigami & Homma 1990; Saltelli et al. 2010): V = 13.845.
        let first = [0.3139, 0.4424, 0.0];
        let total = [0.5576, 0.4424, 0.2437];
        let r = sobol_indices(3, 1 << 13, 11, 200, ishigami);
        assert_eq!(r.dropped, 0);
        assert!((r.variance - 13.845).abs() < 0.2, "variance {}", r.variance);
        for i in 0..3 {
            let x = &r.inputs[i];
            assert!((x.first - first[i]).abs() < 0.02, "S{} = {} (analytic {})", i + 1, x.first, first[i]);
            assert!((x.total - total[i]).abs() < 0.02, "ST{} = {} (analytic {})", i + 1, x.total, total[i]);
            assert!(x.first_lo <= x.first && x.first <= x.first_hi && x.total_lo <= x.total && x.total <= x.total_hi);
            // The intervals are honest: they hold the analytic value (with a little slack).
            assert!(x.first_lo - 0.01 <= first[i] && first[i] <= x.first_hi + 0.01, "{x:?}");
            assert!(x.total_lo - 0.01 <= total[i] && total[i] <= x.total_hi + 0.01, "{x:?}");
        }
        // Deterministic.
        let again = sobol_indices(3, 1 << 13, 11, 200, ishigami);
        assert_eq!(again.inputs[0].first, r.inputs[0].first);
    }

    #[test]
    fn failed_evaluations_drop_their_base_point() {
        let r = sobol_indices(2, 64, 1, 0, |u| (u[0] < 0.9).then_some(u[0] + u[1]));
        assert!(r.dropped > 0 && r.dropped < 64);
        // Additive, equal-variance inputs: S1 ~ S2 ~ 0.5 up to the dropped-row bias.
        assert!(r.inputs.iter().all(|x| x.first > 0.2 && x.total < 0.8), "{:?}", r.inputs);
    }
}
