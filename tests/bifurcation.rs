//! Hopf points and their normal forms: Kuznetsov's coefficients on fields with known answers
//! (the Hopf and Bautin normal forms, the Rayleigh oscillator), against an independent
//! numerical return map, and on the pantograph's sliding field (its Jacobian is the linear
//! analysis' state matrix; the sign of l1 at the bundled boundaries; a Bautin point in the
//! Stribeck strength).

use pantoscope::bifurcation::normal_form::{hopf_normal_form, jacobian, jet_const, Jet, SmoothField};
use pantoscope::bifurcation::{hopf_point, HopfKind, SlidingField};
use pantoscope::linear::{boundary, state_matrix, BoundaryOptions, Side};

/// A field given as a closure over jets.
struct Closure<F: Fn(&[Jet]) -> Vec<Jet>>(usize, F);

impl<F: Fn(&[Jet]) -> Vec<Jet>> SmoothField for Closure<F> {
    fn dim(&self) -> usize {
        self.0
    }
    fn eval(&self, x: &[Jet]) -> Vec<Jet> {
        (self.1)(x)
    }
}

/// `z' = i w z + a z|z|^2 + b z|z|^4` in Cartesian coordinates, `z = x + i y`.
fn bautin_normal_form(w: f64, a: (f64, f64), b: (f64, f64)) -> impl SmoothField {
    Closure(2, move |v: &[Jet]| {
        let (x, y) = (v[0], v[1]);
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        // (a_re + i a_im)(x + i y) r^2 + (b_re + i b_im)(x + i y) r^4
        let re = (x * a.0 - y * a.1) * r2 + (x * b.0 - y * b.1) * r4;
        let im = (x * a.1 + y * a.0) * r2 + (x * b.1 + y * b.0) * r4;
        vec![-y * w + re, x * w + im]
    })
}

#[test]
fn the_hopf_normal_form_gives_its_own_coefficient() {
    // z = sqrt(2) w for <q, q> = 1, so c1 = 2 a and l1 = 2 Re(a) / omega.
    for (w, a) in [(2.0, (-0.3, 0.7)), (0.5, (0.8, -0.1)), (7.0, (-1.5, 0.0))] {
        let nf = hopf_normal_form(&bautin_normal_form(w, a, (0.0, 0.0)), false).unwrap();
        assert!((nf.omega - w).abs() < 1e-12, "{nf:?}");
        assert!((nf.l1 - 2.0 * a.0 / w).abs() < 1e-12, "l1 {} against {}", nf.l1, 2.0 * a.0 / w);
        assert!((nf.c1.im - 2.0 * a.1).abs() < 1e-12);
    }
}

#[test]
fn the_bautin_normal_form_gives_its_second_coefficient() {
    // |z|^4 = 4 |w|^4: c2 = 4 b, l2 = 4 Re(b) / omega; l1 = 0 at the Bautin point.
    for (w, a_im, b) in [(2.0, 0.4, (-0.25, 0.1)), (3.0, -1.0, (0.6, -0.3))] {
        let nf = hopf_normal_form(&bautin_normal_form(w, (0.0, a_im), b), true).unwrap();
        assert!(nf.l1.abs() < 1e-13, "{nf:?}");
        let l2 = nf.l2.unwrap();
        assert!((l2 - 4.0 * b.0 / w).abs() < 1e-11, "l2 {l2} against {}", 4.0 * b.0 / w);
    }
}

#[test]
fn the_rayleigh_oscillator_is_supercritical_with_l1_of_minus_a_quarter() {
    // Rayleigh's maintained vibration (1883), x'' + x = mu x' - x'^3 / 3, at mu = 0: averaging
    // gives a' = -a^3 / 8 for x = a cos t, and x = sqrt(2) Re w for <q, q> = 1, so l1 = -1/4.
    let f = Closure(2, |v: &[Jet]| vec![v[1], -v[0] - v[1] * v[1] * v[1] * (1.0 / 3.0)]);
    let nf = hopf_normal_form(&f, true).unwrap();
    assert!((nf.l1 + 0.25).abs() < 1e-13, "{}", nf.l1);
    assert!((nf.omega - 1.0).abs() < 1e-13);
}

/// A planar field with quadratic to fifth-order terms (so every h-vector and form enters):
/// `x' = -w y + p(x, y)`, `y' = w x + r(x, y)`, with the cubic coefficient `k` free.
fn planar(w: f64, k: f64) -> impl SmoothField + Clone {
    #[derive(Clone)]
    struct P(f64, f64);
    impl SmoothField for P {
        fn dim(&self) -> usize {
            2
        }
        fn eval(&self, v: &[Jet]) -> Vec<Jet> {
            let (w, k) = (self.0, self.1);
            let (x, y) = (v[0], v[1]);
            let p = x * x * 0.7 - x * y * 0.4 + y * y * 0.3 + x * x * x * k - x * y * y * 0.2 + x * x * y * y * 0.5
                - y * y * y * y * x * 0.8;
            let r = x * x * (-0.5)
                + x * y * 0.9
                + y * y * y * 0.6 * (1.0 + k)
                + x * x * x * x * 0.3
                + x * x * x * y * y * (-0.4);
            vec![-y * w + p, x * w + r]
        }
    }
    P(w, k)
}

/// Poincare return of a planar field on the half-line y = 0, x > 0: RK4 at step `dt`, the
/// crossing located by bisecting the last step.
fn return_map(f: &dyn SmoothField, x0: f64, dt: f64) -> f64 {
    let rhs = |s: [f64; 2]| -> [f64; 2] {
        let o = f.eval(&[jet_const(s[0]), jet_const(s[1])]);
        [o[0].re.re, o[1].re.re]
    };
    let step = |s: [f64; 2], h: f64| -> [f64; 2] {
        let k1 = rhs(s);
        let k2 = rhs([s[0] + 0.5 * h * k1[0], s[1] + 0.5 * h * k1[1]]);
        let k3 = rhs([s[0] + 0.5 * h * k2[0], s[1] + 0.5 * h * k2[1]]);
        let k4 = rhs([s[0] + h * k3[0], s[1] + h * k3[1]]);
        [
            s[0] + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            s[1] + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        ]
    };
    let mut s = [x0, 0.0];
    let mut t = 0.0;
    loop {
        let n = step(s, dt);
        t += dt;
        if t > 1.0 && s[1] < 0.0 && n[1] >= 0.0 && n[0] > 0.0 {
            let (mut lo, mut hi) = (0.0, dt);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if step(s, mid)[1] < 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            return step(s, 0.5 * (lo + hi))[0];
        }
        s = n;
    }
}

/// The leading coefficient `d(r) ~ a r^p` of the return map's displacement, extrapolated to
/// r = 0 from a straight-line fit of d / r^p against r.
fn displacement_coefficient(f: &dyn SmoothField, p: i32) -> f64 {
    let rs = [0.01, 0.015, 0.02, 0.025, 0.03];
    let pts: Vec<(f64, f64)> = rs.iter().map(|&r| (r, (return_map(f, r, 2e-3) - r) / r.powi(p))).collect();
    let n = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let sxy: f64 = pts.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = pts.iter().map(|(x, _)| (x - mx) * (x - mx)).sum();
    my - sxy / sxx * mx
}

#[test]
fn l1_and_l2_agree_with_the_numerical_return_map() {
    // In the normal form r = x on the section is 2 |q_x| |w| to leading order, and one turn
    // changes |w| by 2 pi l1 |w|^3 (l2 |w|^5 where l1 = 0): d(r) = 2 pi l1 r^3 / (2|q_x|)^2.
    let w = 1.3;
    let f = planar(w, 0.25);
    let nf = hopf_normal_form(&f, false).unwrap();
    let s = 2.0 * nf.q[0].norm();
    let numeric = displacement_coefficient(&f, 3) * s * s / std::f64::consts::TAU;
    assert!((numeric - nf.l1).abs() < 2e-3 * nf.l1.abs().max(0.1), "return map {numeric}, formula {}", nf.l1);

    // l1 is affine in the cubic coefficient k: the Bautin point is where it vanishes.
    let (l_0, l_1) =
        (hopf_normal_form(&planar(w, 0.0), false).unwrap().l1, hopf_normal_form(&planar(w, 1.0), false).unwrap().l1);
    let k = -l_0 / (l_1 - l_0);
    let f = planar(w, k);
    let nf = hopf_normal_form(&f, true).unwrap();
    assert!(nf.l1.abs() < 1e-12, "l1 at the Bautin point {}", nf.l1);
    let l2 = nf.l2.unwrap();
    let s = 2.0 * nf.q[0].norm();
    let numeric = displacement_coefficient(&f, 5) * s.powi(4) / std::f64::consts::TAU;
    assert!((numeric - l2).abs() < 0.02 * l2.abs(), "return map {numeric}, formula {l2}");
    assert!(l2.abs() > 1e-3, "a test that exercises l2 needs l2 away from zero: {l2}");
}

fn bound(m: &pantoscope::model::Model) -> f64 {
    boundary(m, Side::Kb, BoundaryOptions { tolerance: 1e-10, ..Default::default() }).unwrap().mu().unwrap()
}

#[test]
fn the_sliding_field_linearises_to_the_linear_analysis() {
    let m = pantoscope::model::preset::load("frame-flutter").unwrap();
    for (k, v) in [("gamma", 1.0), ("gamma", 0.2), ("stribeck_a", 0.4), ("a_mm", 20.0)] {
        let mm = m.with(k, v).unwrap().with("mu", -0.9).unwrap();
        let sys = mm.system().unwrap();
        let lin = pantoscope::linear::linearise(&sys).unwrap();
        let a = state_matrix(&sys.mass, &lin.stiffness, &lin.damping).unwrap();
        let j = jacobian(&SlidingField::new(&sys).unwrap());
        let scale = a.abs().max();
        assert!((&a - &j).abs().max() < 1e-11 * scale, "{k} = {v}: |A - J| = {:e} of {scale:e}", (&a - &j).abs().max());
    }
}

#[test]
fn the_bundled_boundaries_are_supercritical_hopf_points_and_stribeck_friction_makes_them_subcritical() {
    let m = pantoscope::model::preset::load("frame-flutter").unwrap();
    for g in [1.0, 0.3, 0.2] {
        let mm = m.with("gamma", g).unwrap();
        let h = hopf_point(&mm, bound(&mm)).unwrap();
        // The regularised sign alone bends the friction force: l1 < 0, but the cycle it
        // describes opens the contact within 1e-6 of mu_b.
        assert_eq!(h.kind, HopfKind::Supercritical, "gamma {g}: {h:?}");
        assert!(h.smooth_band_mu < 1e-6, "gamma {g}: {h:?}");
        assert!((h.frequency_hz - 9.0).abs() < 1.5, "{h:?}");
        let st = mm.with("stribeck_a", 0.3).unwrap();
        let h = hopf_point(&st, bound(&st)).unwrap();
        // Friction falling with sliding speed: the cubic term destabilises.
        assert_eq!(h.kind, HopfKind::Subcritical, "gamma {g}, Stribeck 0.3: {h:?}");
        assert!(h.smooth_band_mu > 1e-5 && h.smooth_band_mu < 1e-2, "{h:?}");
    }
}

#[test]
fn the_sliding_field_is_the_models_force_law_away_from_the_equilibrium() {
    // Order 0 of the jets at a finite state: the same accelerations as the model's own
    // friction law and contact force (beta on both signs, as the field takes it).
    let m = pantoscope::model::preset::load("frame-flutter").unwrap().with("stribeck_a", 0.4).unwrap();
    let sys = m.with("mu", -0.9).unwrap().system().unwrap();
    let lin = pantoscope::linear::linearise(&sys).unwrap();
    let field = SlidingField::new(&sys).unwrap();
    let n = sys.ndof();
    let x: Vec<f64> = (0..2 * n).map(|i| 1e-4 * ((i as f64) * 0.7).sin()).collect();
    let jets: Vec<Jet> = x.iter().map(|&v| jet_const(v)).collect();
    let got: Vec<f64> = field.eval(&jets).iter().map(|j| j.re.re).collect();
    let q = nalgebra::DVector::from_column_slice(&x[..n]);
    let v = nalgebra::DVector::from_column_slice(&x[n..]);
    let c = sys.contact;
    let f_cs = lin.contact_force_n;
    let f_c = f_cs + c.alpha * sys.g.dot(&q) + c.beta * sys.g.dot(&v);
    let v0 = sys.friction.base_sliding_velocity();
    let dfx = sys.friction.force(v0 + sys.h.dot(&v), f_c) - sys.friction.force(v0, f_cs);
    let force = -&sys.stiffness * &q - &sys.damping * &v - (f_c - f_cs) * &sys.g + dfx * &sys.h;
    let acc = sys.mass.clone().lu().solve(&force).unwrap();
    for i in 0..n {
        assert!((got[i] - v[i]).abs() <= 1e-15 * v[i].abs());
        assert!((got[n + i] - acc[i]).abs() < 1e-9 * acc.abs().max(), "dof {i}: {} against {}", got[n + i], acc[i]);
    }
}

#[test]
fn a_bautin_point_lies_where_stribeck_friction_turns_the_hopf_point_subcritical() {
    let m = pantoscope::model::preset::load("frame-flutter").unwrap();
    let b = pantoscope::bifurcation::bautin_between(&m, Side::Kb, "stribeck_a", 0.0, 0.3).unwrap().unwrap();
    assert!(b.l1_from < 0.0 && b.l1_to > 0.0, "{b:?}");
    assert!(b.l1.abs() < 1e-6 * b.l1_to.abs(), "{b:?}");
    // The regularised sign's curvature is all that stands against the Stribeck fall: a tiny
    // strength tips it.
    assert!(b.value > 0.0 && b.value < 0.01, "{b:?}");
    assert!(b.l2.is_finite() && b.l2 != 0.0, "{b:?}");
    assert!((b.mu - bound(&m.with("stribeck_a", b.value).unwrap())).abs() < 1e-7);
    // Softening the plate moves the boundary far but keeps l1 < 0: no Bautin point.
    assert!(pantoscope::bifurcation::bautin_between(&m, Side::Kb, "gamma", 1.0, 0.2).unwrap().is_none());
}

#[test]
fn criticality_reports_l1_beside_the_ramp_and_explains_where_they_differ() {
    use pantoscope::trigger::criticality::{hopf_reading, ramp, Onset, RampOptions};
    let m = pantoscope::model::preset::load("frame-flutter").unwrap();
    // The reference: a soft onset, and l1 < 0 says the same.
    let c = ramp(&m, bound(&m), &RampOptions::default()).unwrap();
    assert_eq!(c.onset, Onset::Soft);
    assert_eq!(c.hopf.as_ref().unwrap().kind, HopfKind::Supercritical);
    assert_eq!(hopf_reading(&c).0, "agree");
    // gamma = 0.2 (issue 31's independent check): the Hopf point is supercritical, yet a
    // collisional cycle persists on the stable side. The reading names the jump to a separate
    // branch and how narrow the smooth cycle's band is against the ramp's steps.
    let soft = m.with("gamma", 0.2).unwrap();
    let c = ramp(&soft, bound(&soft), &RampOptions::default()).unwrap();
    assert_eq!(c.onset, Onset::Subcritical);
    let h = c.hopf.as_ref().unwrap();
    assert_eq!(h.kind, HopfKind::Supercritical);
    assert!(h.smooth_band_mu < 1e-3 * c.step_mu, "{h:?}");
    let (key, text) = hopf_reading(&c);
    assert_eq!(key, "disagree");
    assert!(text.contains("separate collisional branch"), "{text}");
    // A wavy wire forces the sliding state: no equilibrium, so l1 is not compared at all.
    let wavy = m.with("wire_amplitude_mm", 0.5).unwrap();
    let c = ramp(&wavy, bound(&wavy), &RampOptions { adapt: false, ..Default::default() }).unwrap();
    assert_eq!(hopf_reading(&c).0, "forced", "{}", hopf_reading(&c).1);
}
