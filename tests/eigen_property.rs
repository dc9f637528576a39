//! Property test: the eigen-decomposition rebuilds the state matrix for random parameters.

use num_complex::Complex64;
use pantoscope::linear;
use pantoscope::model::preset;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
    #[test]
    fn residuals_are_small(
        mu in -2.5f64..2.5,
        ks in 1e5f64..1e7,
        gamma in 0.2f64..2.0,
        a in -20.0f64..20.0,
        kw in 3e4f64..3e5,
        beta in 0.0f64..3e3,
        stribeck in 0.0f64..2.0,
        frame in any::<bool>(),
        shaft in any::<bool>(),
    ) {
        let mut m = preset::load("frame-flutter").unwrap();
        for (k, v) in [("mu", mu), ("ks_n_per_m", ks), ("gamma", gamma), ("a_mm", a), ("kw_n_per_m", kw), ("beta_n_s_per_m", beta), ("stribeck_a", stribeck)] {
            m.params.set(k, v).unwrap();
        }
        m.params.set_effect("frame_elastic", frame).unwrap();
        m.params.set_effect("shaft_compliant", shaft).unwrap();
        let sys = m.system().unwrap();
        let ma = linear::modes(&sys).unwrap();
        let a_c = ma.state_matrix.map(|x| Complex64::new(x, 0.0));
        let norm_a = ma.state_matrix.norm();
        for (j, l) in ma.eigenvalues.iter().enumerate() {
            let v = ma.eigenvectors.column(j);
            let r = (&a_c * v - v * *l).norm();
            prop_assert!(r <= 1e-9 * norm_a * v.norm(), "residual {r} for lambda {l}");
        }
        // Trace of A equals the sum of its eigenvalues.
        let sum: Complex64 = ma.eigenvalues.iter().sum();
        prop_assert!((sum.re - ma.state_matrix.trace()).abs() <= 1e-9 * norm_a * 14.0);
        prop_assert!(sum.im.abs() <= 1e-9 * norm_a * 14.0);
        // The fast path agrees with the full decomposition.
        let fast = linear::max_growth_rate(&sys).unwrap();
        prop_assert!((fast - ma.max_growth_rate()).abs() <= 1e-9 * norm_a);
    }
}
