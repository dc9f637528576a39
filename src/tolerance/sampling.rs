//! Units drawn from a tolerance: quasi-random points in the unit cube (Owen-scrambled Sobol,
//! or a Latin hypercube), mapped to standard normals, correlated by a Cholesky factor (a
//! Gaussian copula) and transformed to each parameter's distribution. The units depend only on
//! (seed, sample count) — a Sobol unit `i` only on (seed, i) — never on the cell or shard they
//! are used in: every cell sees the same units (common random numbers, so maps are smooth) and
//! results do not depend on how work is split.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use statrs::distribution::{ContinuousCDF, Normal};

use super::spec::{Sampling, Tolerance};

fn std_normal() -> Normal {
    Normal::standard()
}

/// Standard normal CDF.
pub fn phi(z: f64) -> f64 {
    std_normal().cdf(z)
}

/// Standard normal quantile.
pub fn phi_inv(u: f64) -> f64 {
    std_normal().inverse_cdf(u)
}

/// Lower Cholesky factor of a symmetric matrix, or None if it is not positive definite.
pub fn cholesky(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = a.len();
    let m = nalgebra::DMatrix::from_fn(n, n, |i, j| a[i][j]);
    let l = m.cholesky()?.l();
    Some((0..n).map(|i| (0..n).map(|j| l[(i, j)]).collect()).collect())
}

/// Keeps a quasi-random coordinate off 0 and 1, where the normal quantile is infinite.
const U_EDGE: f64 = 1.0 / (1u64 << 26) as f64;

/// `n` points of the unit cube in `dims` dimensions (row per point), by `sampling`.
pub fn unit_cube(sampling: Sampling, n: u32, dims: usize, seed: u32) -> Vec<Vec<f64>> {
    match sampling {
        Sampling::Sobol => (0..n)
            .map(|i| {
                (0..dims)
                    .map(|d| (sobol_burley::sample(i, d as u32, seed) as f64).clamp(U_EDGE, 1.0 - U_EDGE))
                    .collect()
            })
            .collect(),
        Sampling::Lhs => {
            let mut rng = ChaCha8Rng::seed_from_u64(seed as u64);
            let mut cols: Vec<Vec<f64>> = Vec::with_capacity(dims);
            for _ in 0..dims {
                let mut strata: Vec<u32> = (0..n).collect();
                strata.shuffle(&mut rng);
                cols.push(
                    strata
                        .iter()
                        .map(|&s| ((s as f64 + rng.random::<f64>()) / n as f64).clamp(U_EDGE, 1.0 - U_EDGE))
                        .collect(),
                );
            }
            (0..n as usize).map(|i| cols.iter().map(|c| c[i]).collect()).collect()
        }
    }
}

/// Independent standard normals `z` correlated by the lower Cholesky factor `l`: `l z`.
pub fn correlate(l: &[Vec<f64>], z: &[f64]) -> Vec<f64> {
    (0..z.len()).map(|i| (0..=i).map(|j| l[i][j] * z[j]).sum()).collect()
}

/// Correlated standard normals of every unit (`samples` rows, one column a parameter).
pub fn normals(tol: &Tolerance) -> Vec<Vec<f64>> {
    let k = tol.params.len();
    let l = cholesky(&tol.correlation).expect("validated when the spec was read");
    unit_cube(tol.sampling, tol.samples, k, tol.seed)
        .into_iter()
        .map(|u| {
            let z: Vec<f64> = u.iter().map(|&x| phi_inv(x)).collect();
            correlate(&l, &z)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sobol_points_are_stratified_and_deterministic() {
        let a = unit_cube(Sampling::Sobol, 256, 3, 7);
        assert_eq!(a, unit_cube(Sampling::Sobol, 256, 3, 7));
        assert_ne!(a, unit_cube(Sampling::Sobol, 256, 3, 8));
        // Each of 16 strata of every coordinate holds exactly 16 of 256 points (a (0,m,s)-net).
        for d in 0..3 {
            let mut count = [0; 16];
            for p in &a {
                count[(p[d] * 16.0) as usize] += 1;
            }
            assert!(count.iter().all(|&c| c == 16), "{count:?}");
        }
    }

    #[test]
    fn latin_hypercube_has_one_point_per_stratum() {
        let a = unit_cube(Sampling::Lhs, 100, 2, 3);
        for d in 0..2 {
            let mut seen = [false; 100];
            for p in &a {
                seen[(p[d] * 100.0) as usize] = true;
            }
            assert!(seen.iter().all(|&s| s));
        }
    }

    #[test]
    fn quantile_inverts_cdf_and_cholesky_refuses_indefinite() {
        for u in [1e-6, 0.1, 0.5, 0.975] {
            let back = phi(phi_inv(u));
            assert!((back - u).abs() < 1e-9 * u.max(1e-3), "{u} -> {back}");
        }
        assert!((phi_inv(0.975) - 1.959964).abs() < 1e-5);
        assert!(cholesky(&[vec![1.0, 0.5], vec![0.5, 1.0]]).is_some());
        assert!(cholesky(&[vec![1.0, 0.9, 0.9], vec![0.9, 1.0, -0.9], vec![0.9, -0.9, 1.0]]).is_none());
    }
}
