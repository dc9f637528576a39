//! Linear analysis against closed forms: the seed's Eq. 5 friction stiffness, a 2-DOF
//! Hoffmann-type mode-coupling model's flutter threshold, a single mass on springs.

use nalgebra::{DMatrix, DVector};
use pantoscope::linear::{self, contact_stiffness, state_matrix};
use pantoscope::model::{preset, Contact, Friction, System, Wire};

#[test]
fn friction_stiffness_is_the_seeds_eq_5() {
    // Coordinates (x_j, theta_j, z_c): contact point x = x_j - l theta, z = z_c + a theta.
    for (a, l, mu, alpha) in [(0.02, 0.15, -0.9, 1e7), (-0.01, 0.2, 0.5, 3e6), (0.0, 0.15, -1.2, 1e7)] {
        let g = DVector::from_row_slice(&[0.0, a, 1.0]);
        let h = DVector::from_row_slice(&[1.0, -l, 0.0]);
        let k = contact_stiffness(&g, &h, alpha, mu);
        #[rustfmt::skip]
        let eq5 = DMatrix::from_row_slice(3, 3, &[
            0.0, mu * a * alpha, mu * alpha,
            0.0, a * (a - mu * l) * alpha, (a - mu * l) * alpha,
            0.0, a * alpha, alpha,
        ]);
        assert!((&k - &eq5).amax() < 1e-9 * alpha, "Eq. 5 mismatch at a={a} l={l} mu={mu}:\n{k}\n{eq5}");
    }
}

#[test]
fn full_model_linearisation_adds_exactly_the_eq_5_term() {
    let m = preset::load("frame-flutter").unwrap().with("mu", -0.9).unwrap().with("a_mm", 12.0).unwrap();
    let sys = m.system().unwrap();
    let lin = linear::linearise(&sys).unwrap();
    let fr = sys.friction;
    let mu_e = fr.mu_k(fr.speed) * fr.sgn(-fr.speed);
    assert!((mu_e + 0.9).abs() < 1e-4, "effective mu {mu_e}");
    let expected = &sys.stiffness + contact_stiffness(&sys.g, &sys.h, sys.contact.alpha, mu_e);
    assert!((&lin.stiffness - expected).amax() < 1e-6, "linearised K = K_s + alpha (G + mu H)^T G");
    assert!((&lin.stiffness - lin.stiffness.transpose()).amax() > 1e5, "friction makes K asymmetric");
}

/// A 2-DOF system with mass m in x and y, a symmetric coupling stiffness and a contact spring in y:
/// K = [[k11, k12 + mu alpha], [k12, k22 + alpha]]. Undamped, the pair coalesces (flutter) where
/// (k11 - k22 - alpha)^2 + 4 k12 (k12 + mu alpha) = 0.
fn hoffmann(mu: f64, c: f64) -> System {
    let (m, k11, k12, k22, alpha) = (1.0, 1.0e4, 2.0e3, 1.5e4, 5.0e3);
    let springs = vec![];
    let stiffness = DMatrix::from_row_slice(2, 2, &[k11, k12, k12, k22]);
    System {
        dof_names: vec!["x", "y"],
        dof_units: vec!["m", "m"],
        mass: DMatrix::identity(2, 2) * m,
        springs,
        stiffness,
        damping: DMatrix::identity(2, 2) * c,
        g: DVector::from_row_slice(&[0.0, 1.0]),
        h: DVector::from_row_slice(&[1.0, 0.0]),
        joint_x: DVector::zeros(2),
        joint_z: DVector::zeros(2),
        pitch: DVector::zeros(2),
        contact_offset_m: 0.0,
        head_cg: [DVector::zeros(2), DVector::zeros(2)],
        joint_point: [DVector::zeros(2), DVector::zeros(2)],
        contact: Contact { alpha, beta: 0.0, f0: 10.0, beta_in_linear: false },
        // v_eps tiny so the regularised sign is exactly +-1 here.
        friction: Friction { mu, speed: 1.0, v_eps: 1e-9, stribeck_a: 0.0, stribeck_v: 1.0 },
        wire: Wire { amplitude_m: 0.0, wavelength_m: 1.0 },
    }
}

#[test]
fn hoffmann_flutter_threshold_matches_closed_form() {
    let (k11, k12, k22, alpha): (f64, f64, f64, f64) = (1.0e4, 2.0e3, 1.5e4, 5.0e3);
    let mu_crit = -((k11 - k22 - alpha).powi(2) + 4.0 * k12 * k12) / (4.0 * k12 * alpha);
    // Undamped: purely imaginary roots before, a root with Re > 0 after.
    let re = |mu: f64| linear::max_growth_rate(&hoffmann(mu, 0.0)).unwrap();
    let scale = 1e-7 * (k22 + alpha).sqrt();
    assert!(re(mu_crit * 0.99) < scale, "stable just inside: {}", re(mu_crit * 0.99));
    assert!(re(mu_crit * 1.01) > 1.0, "flutter just outside: {}", re(mu_crit * 1.01));
    // Bisection on the growth rate finds the closed-form threshold.
    let (mut lo, mut hi) = (0.0, 2.0 * mu_crit);
    while (hi - lo).abs() > 1e-6 {
        let mid = 0.5 * (lo + hi);
        if re(mid) > 1e-3 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    assert!((lo - mu_crit).abs() < 1e-3, "bisected threshold {lo}, closed form {mu_crit}");
    // Coalescence: both frequencies equal omega^2 = (tr K)/2 at the threshold.
    let sys = hoffmann(mu_crit, 0.0);
    let ma = linear::modes(&sys).unwrap();
    let w = ((k11 + k22 + alpha) / 2.0).sqrt();
    for mode in &ma.modes {
        assert!((mode.lambda.im / w - 1.0).abs() < 1e-3, "coalesced frequency {} vs {w}", mode.lambda.im);
    }
}

#[test]
fn single_mass_in_contact_has_the_closed_form_root() {
    let m = preset::load("single-mass-thesis").unwrap();
    let sys = m.system().unwrap();
    let (mass, k, c, alpha): (f64, f64, f64, f64) = (100.0, 4000.0, 1000.0, 5.0e4);
    let ma = linear::modes(&sys).unwrap();
    assert_eq!(ma.modes.len(), 1);
    let l = ma.modes[0].lambda;
    let re = -c / (2.0 * mass);
    let im = ((k + alpha) / mass - re * re).sqrt();
    assert!((l.re - re).abs() < 1e-9 && (l.im - im).abs() < 1e-9, "lambda {l}, expected {re} + {im}i");
    let lin = linear::linearise(&sys).unwrap();
    assert!((lin.contact_force_n - 90.0).abs() < 1e-9, "a vertical model keeps F0 at the static state");
}

#[test]
fn state_matrix_is_first_order_form() {
    let sys = hoffmann(-0.5, 3.0);
    let lin = linear::linearise(&sys).unwrap();
    let a = state_matrix(&sys.mass, &lin.stiffness, &lin.damping).unwrap();
    assert_eq!(a.view((0, 2), (2, 2)), DMatrix::<f64>::identity(2, 2));
    assert!((a.view((2, 0), (2, 2)) + &lin.stiffness).amax() < 1e-12, "-M^-1 K with M = I");
    assert!((a.view((2, 2), (2, 2)) + &lin.damping).amax() < 1e-12, "-M^-1 C with M = I");
}
