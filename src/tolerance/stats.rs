//! Binomial confidence intervals for a probability estimated from unit counts.

use statrs::distribution::{Beta, ContinuousCDF};

/// Two-sided 95 % normal quantile.
pub const Z95: f64 = 1.959_963_984_540_054;

/// A probability as printed: 4 significant digits (scientific below 1 %), never bare: its
/// 95 % interval and the counts it rests on ("1.345e-4 [1.140e-4, 1.586e-4] (95 %), 141
/// unstable of 1048576 units"). With few unstable units the interval is what is known.
pub fn p_text(p: f64, lo: f64, hi: f64, unstable: u64, valid: u64) -> String {
    format!("{} [{}, {}] (95 %), {unstable} unstable of {valid} units", p_number(p), p_number(lo), p_number(hi))
}

/// A probability's number: 4 significant digits, scientific below 1 %.
pub fn p_number(p: f64) -> String {
    if p.is_finite() && p != 0.0 && p < 0.01 {
        format!("{p:.3e}")
    } else {
        crate::io::sig4(p)
    }
}

/// Wilson score interval (95 %) for `k` successes in `n` trials; (0, 1) for n = 0.
pub fn wilson(k: u64, n: u64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = Z95 * Z95;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = Z95 / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Clopper-Pearson (exact) interval (95 %): never narrower than the binomial truth.
pub fn clopper_pearson(k: u64, n: u64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let lo =
        if k == 0 { 0.0 } else { Beta::new(k as f64, (n - k + 1) as f64).expect("positive shapes").inverse_cdf(0.025) };
    let hi = if k == n {
        1.0
    } else {
        Beta::new((k + 1) as f64, (n - k) as f64).expect("positive shapes").inverse_cdf(0.975)
    };
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intervals_match_published_values() {
        // Newcombe (1998), Table I: 81/263 -> Wilson 0.2553-0.3662; Clopper-Pearson 0.2527-0.3676.
        let (lo, hi) = wilson(81, 263);
        assert!((lo - 0.2553).abs() < 5e-4 && (hi - 0.3662).abs() < 5e-4, "{lo} {hi}");
        let (lo, hi) = clopper_pearson(81, 263);
        assert!((lo - 0.2527).abs() < 5e-4 && (hi - 0.3676).abs() < 5e-4, "{lo} {hi}");
        let (lo, hi) = wilson(0, 20);
        assert!(lo == 0.0 && (hi - 0.1611).abs() < 5e-4, "{hi}");
        assert_eq!(clopper_pearson(20, 20).1, 1.0);
    }
}
