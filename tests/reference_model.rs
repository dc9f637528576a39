//! The reference model's checked values (`shared/design/reference-model.md`), which come from
//! the friction-flutter seed: the frame-flutter preset must reproduce every one of them.

use pantoscope::linear::{self, boundary, Boundary, BoundaryOptions, FrfConfig, Side};
use pantoscope::model::{preset, Model};

fn model() -> Model {
    preset::load("frame-flutter").expect("bundled preset loads")
}

fn with(sets: &[(&str, f64)]) -> Model {
    let mut m = model();
    for (k, v) in sets {
        m.params.set(k, *v).unwrap();
    }
    m
}

fn kb(m: &Model) -> f64 {
    match boundary(m, Side::Kb, BoundaryOptions::default()).unwrap() {
        Boundary::Boundary { mu, .. } => mu,
        other => panic!("expected a KB boundary, got {other:?}"),
    }
}

fn growth(m: &Model, mu: f64) -> f64 {
    linear::boundary::growth_at(m, mu).unwrap()
}

#[test]
fn mass_and_stiffness_matrices_match_the_reference() {
    let sys = model().system().unwrap();
    #[rustfmt::skip]
    let m_ref = [
        [34.0, 0.0, -5.675, 17.303, -1.05, 0.0, 0.0],
        [0.0, 31.0, 16.319, -6.215, 0.0, 0.0, 0.0],
        [-5.675, 16.319, 14.522, -6.509, 0.105, 0.0, 0.0],
        [17.303, -6.215, -6.509, 16.624, -1.05, 0.0, 0.0],
        [-1.05, 0.0, 0.105, -1.05, 0.298, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 3.0, 1.910],
        [0.0, 0.0, 0.0, 0.0, 0.0, 1.910, 1.5],
    ];
    for (i, row) in m_ref.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            assert!((sys.mass[(i, j)] - v).abs() < 1.5e-3, "M[{i}][{j}] = {} expected {v}", sys.mass[(i, j)]);
        }
    }
    let k = &sys.stiffness;
    let nonzero = [
        ((0, 0), 5e5),
        ((1, 1), 5.65e5),
        ((1, 2), 6.5e4),
        ((1, 5), -6.5e4),
        ((2, 2), 6.51e4),
        ((2, 5), -6.5e4),
        ((3, 3), 9e4),
        ((4, 4), 2e4),
        ((5, 5), 6.5e4),
        ((6, 6), 1.2e5),
    ];
    for ((i, j), v) in nonzero {
        assert!((k[(i, j)] - v).abs() < 1e-6 * v.abs(), "K[{i}][{j}] = {} expected {v}", k[(i, j)]);
        assert_eq!(k[(i, j)], k[(j, i)], "K_s symmetric");
    }
    let count = k.iter().filter(|x| **x != 0.0).count();
    assert_eq!(count, 13, "K_s has exactly the reference's nonzero pattern");
}

#[test]
fn kb_boundary_is_minus_0_698() {
    let mu = kb(&model());
    assert!((mu + 0.698).abs() < 0.01, "KB boundary {mu}");
    assert!((mu + 0.6981).abs() < 1e-3, "KB boundary {mu} (reference -0.6981 at a = 0)");
}

#[test]
fn kf_side_is_stable_to_3() {
    let m = model();
    match boundary(&m, Side::Kf, BoundaryOptions::default()).unwrap() {
        Boundary::StableTo { mu_max, .. } => assert_eq!(mu_max, 3.0),
        other => panic!("KF should be stable to mu = 3, got {other:?}"),
    }
    let worst = (0..=120).map(|i| growth(&m, i as f64 * 0.01)).fold(f64::NEG_INFINITY, f64::max);
    assert!(worst <= -3.9 && worst > -4.1, "Re(lambda)max over KF [0, 1.2] = {worst} (reference at most -3.96)");
}

#[test]
fn unstable_frequency_is_near_10_hz() {
    let m = model();
    for i in 0..=10 {
        let mu = -0.70 - 0.05 * i as f64;
        let sys = m.with("mu", mu).unwrap().system().unwrap();
        let ma = linear::modes(&sys).unwrap();
        let f = ma.least_stable().frequency_hz();
        assert!(ma.max_growth_rate() > 0.0, "unstable at mu = {mu}");
        assert!((9.5..=10.5).contains(&f), "unstable frequency {f} Hz at mu = {mu}");
        assert!((9.80..=10.0).contains(&f), "unstable frequency {f} Hz at mu = {mu} (reference 9.89-9.97)");
    }
}

#[test]
fn growth_rates_on_the_kb_side_match() {
    let m = model();
    for (mu, re) in [(-0.8, 2.92), (-0.9, 4.92), (-1.0, 6.55), (-1.2, 9.22)] {
        let g = growth(&m, mu);
        assert!((g - re).abs() < 0.02, "Re(lambda)max at mu = {mu}: {g}, reference {re}");
    }
}

#[test]
fn coupled_pair_is_symmetric_about_minus_4_2() {
    // The two modes near 10 Hz (Modes 1 and 2) keep a mean real part near -4.2 1/s (seed Fig. 24a).
    let m = model();
    for (mu, mean) in [(-0.3, -4.21), (-0.6, -4.20), (-0.8, -4.19), (-0.9, -4.18), (-1.2, -4.17)] {
        let sys = m.with("mu", mu).unwrap().system().unwrap();
        let ma = linear::modes(&sys).unwrap();
        let pair: Vec<_> = ma.modes.iter().filter(|x| (5.0..15.0).contains(&x.frequency_hz())).collect();
        assert_eq!(pair.len(), 2, "two modes between 5 and 15 Hz at mu = {mu}");
        let got = 0.5 * (pair[0].lambda.re + pair[1].lambda.re);
        assert!((got - mean).abs() < 0.015, "mean real part {got} at mu = {mu}, reference {mean}");
    }
}

#[test]
fn modes_in_contact_and_free() {
    let sys = model().system().unwrap();
    let ma = linear::modes(&sys).unwrap();
    let f: Vec<f64> = ma.modes.iter().map(|m| m.natural_frequency_hz()).collect();
    for (got, want) in f.iter().zip([7.81, 12.42, 27.4, 38.95, 48.86, 82.1, 457.0]) {
        assert!((got / want - 1.0).abs() < 0.003, "in-contact mode {got} Hz, reference {want}");
    }
    // Mode 1 of the seed (12.42 Hz) is the frame's elastic mode: 53 % of its strain energy in k_w.
    let s = ma.summarize(&sys, &ma.modes[1]);
    let (name, share) = &s.strain_energy[0];
    assert!(name.starts_with("k_w"), "dominant spring of the 12.4 Hz mode: {name}");
    assert!((share - 0.53).abs() < 0.01, "k_w share {share}");

    // The reference lists undamped natural frequencies; the 0.38 Hz root pair is overdamped.
    let mut undamped = sys.clone();
    undamped.damping.fill(0.0);
    let free = linear::free_modes(&undamped).unwrap();
    let f: Vec<f64> = free.modes.iter().map(|m| m.natural_frequency_hz()).collect();
    for (got, want) in f.iter().zip([0.38, 11.18, 23.35, 27.63, 38.96, 48.89, 114.8]) {
        assert!((got / want - 1.0).abs() < 0.01, "free mode {got} Hz, reference {want}; all {f:?}");
    }
}

#[test]
fn static_contact_force_shifts_with_friction() {
    let m = model();
    for (mu, fc) in [(-0.9, 64.2), (-0.3, 68.0), (0.9, 76.9)] {
        let sys = m.with("mu", mu).unwrap().system().unwrap();
        let lin = linear::linearise(&sys).unwrap();
        assert!(
            (lin.contact_force_n - fc).abs() < 0.1,
            "static contact force {} N at mu = {mu}, reference {fc}",
            lin.contact_force_n
        );
    }
}

#[test]
fn boundary_is_insensitive_to_contact_offset() {
    let reference = [(-20.0, -0.6974), (-10.0, -0.6975), (0.0, -0.6981), (10.0, -0.6990), (20.0, -0.7003)];
    let mut got = Vec::new();
    for (a, want) in reference {
        let mu = kb(&with(&[("a_mm", a)]));
        assert!((mu - want).abs() < 5e-4, "boundary {mu} at a = {a} mm, reference {want}");
        got.push(mu);
    }
    let spread =
        got.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - got.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(spread < 0.01, "boundary spread over a in [-20, 20] mm: {spread}");
}

#[test]
fn stiffer_main_shaft_support_moves_the_boundary_out() {
    let table = [(2e5, -0.51), (5e5, -0.70), (1e6, -0.80), (3e6, -0.87), (1e7, -0.90)];
    let mut last = f64::INFINITY;
    for (ks, want) in table {
        let mu = kb(&with(&[("ks_n_per_m", ks)]));
        assert!((mu - want).abs() < 0.01, "boundary {mu} at k_s = {ks}, reference {want}");
        if ks >= 5e5 {
            assert!(mu < last, "boundary must become more negative as k_s rises: {mu} at {ks} after {last}");
            last = mu;
        }
    }
    let mut rigid = model();
    rigid.params.set_effect("shaft_compliant", false).unwrap();
    let mu = kb(&rigid);
    assert!((mu + 0.912).abs() < 0.005, "rigid pin boundary {mu}, reference -0.912");
    assert!(mu < last, "rigid pin is the k_s -> infinity limit");
}

#[test]
fn softer_flexible_plate_moves_the_boundary_out() {
    let table = [(1.5, -0.60), (1.2, -0.647), (1.0, -0.698), (0.8, -0.782), (0.7, -0.848), (0.5, -1.08), (0.3, -1.71)];
    let mut last = f64::INFINITY;
    for (gamma, want) in table {
        let mu = kb(&with(&[("gamma", gamma)]));
        assert!((mu - want).abs() < 0.01, "boundary {mu} at gamma = {gamma}, reference {want}");
        assert!(mu < last, "boundary must become more negative as gamma falls: {mu} at {gamma}");
        last = mu;
    }
}

#[test]
fn rigid_frame_is_stable_and_has_no_frame_mode() {
    let mut m = model();
    m.params.set_effect("frame_elastic", false).unwrap();
    for side in [Side::Kb, Side::Kf] {
        match boundary(&m, side, BoundaryOptions::default()).unwrap() {
            Boundary::StableTo { .. } => {}
            other => panic!("rigid frame must be stable to |mu| = 3 on {side:?}: {other:?}"),
        }
    }
    let sys = m.system().unwrap();
    assert_eq!(sys.ndof(), 6, "w removed");
    let pts = linear::frf(&sys, FrfConfig::Free, &linear::frf::log_frequencies(0.5, 100.0, 6000)).unwrap();
    let peaks = linear::find_peaks(&pts, 0.05);
    assert!(
        peaks.iter().all(|p| !(2.5..18.7).contains(&p.frequency_hz)),
        "no FRF peak between 2.5 and 18.7 Hz without the elastic frame: {peaks:?}"
    );
}

#[test]
fn free_frf_peaks() {
    let sys = model().system().unwrap();
    let pts = linear::frf(&sys, FrfConfig::Free, &linear::frf::log_frequencies(0.5, 30.0, 8000)).unwrap();
    let peaks: Vec<f64> = linear::find_peaks(&pts, 0.05).iter().map(|p| p.frequency_hz).collect();
    assert_eq!(peaks.len(), 4, "four peaks below 30 Hz: {peaks:?}");
    for (got, want) in peaks.iter().zip([2.42, 11.07, 23.39, 27.82]) {
        assert!((got / want - 1.0).abs() < 0.005, "FRF peak {got} Hz, reference {want}");
    }
}

#[test]
fn contact_damping_does_not_move_the_linear_boundary() {
    let mu = kb(&with(&[("beta_n_s_per_m", 0.0)]));
    assert!((mu + 0.698).abs() < 0.002, "boundary {mu} with beta = 0");
}

#[test]
fn tracking_finds_the_coupling_pair() {
    let m = model();
    let tr = linear::track(&m, "mu", -1.2, 1.2, 240).unwrap();
    let (a, b) = tr.coupling_pair.expect("a coupling pair");
    let ta = &tr.tracks[a];
    assert!((ta.max_re() - 9.22).abs() < 0.02, "destabilised track peaks at {}", ta.max_re());
    // Both tracks of the pair are the ~8 Hz linkage mode and ~12 Hz frame mode at mu = 0.
    let f0 = |id: usize| {
        let p = tr.tracks[id].points.iter().find(|p| p.param.abs() < 1e-9).expect("point at mu = 0");
        p.im / std::f64::consts::TAU
    };
    let mut f = [f0(a), f0(b)];
    f.sort_by(f64::total_cmp);
    assert!((f[0] - 7.78).abs() < 0.05 && (f[1] - 12.40).abs() < 0.05, "pair at mu = 0: {f:?} Hz");
    // Every track is continuous: consecutive shapes stay similar.
    for t in &tr.tracks {
        let worst = t.points.iter().map(|p| p.mac).fold(1.0, f64::min);
        assert!(worst > 0.5, "track {} has a jump (MAC {worst})", t.id);
    }
}
