//! The rigid-rail model against analytic beam results, its own convergence, force balance
//! and the thesis' four cases (seed 001, Table 5.1).

use pantoscope::backend::Precision;
use pantoscope::rail::beam::ModalBeam;
use pantoscope::rail::kernel::RailSetup;
use pantoscope::rail::stats::{butterworth4, gain};
use pantoscope::rail::{self, run, RailModel};

const EI: f64 = 69.0e9 * 1.58e-6;
const M: f64 = 6.1;

fn rail(name: &str, sets: &[(&str, f64)]) -> RailModel {
    let mut m = rail::load(name).unwrap();
    for (k, v) in sets {
        let r = if m.rail.index(k).is_some() { m.rail.set(k, *v) } else { m.pantograph.params.set(k, *v) };
        r.unwrap_or_else(|e| panic!("{k} = {v}: {e}"));
    }
    m.check().unwrap();
    m
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn static_point_load_on_a_two_span_beam_over_a_middle_spring() {
    // Two spans of 10 m pinned at the ends, one spring k in the middle, load P at the spring:
    // the spring and the simply supported beam's midspan stiffness 48 EI / L^3 act in parallel.
    for k in [2e4, 2e5, 2e6] {
        let m = rail(
            "rail-thesis-1dof",
            &[
                ("n_spans", 2.0),
                ("run_in_spans", 0.0),
                ("run_out_spans", 1.0),
                ("n_modes", 400.0),
                ("k_support_n_per_m", k),
            ],
        );
        let b = ModalBeam::new(&m.geometry());
        let l: f64 = 20.0;
        let expected = 1.0 / (k + 48.0 * EI / l.powi(3));
        let w = 1.0 / b.point_stiffness(10.0);
        assert!(rel(w, expected) < 1e-3, "k = {k}: w = {w:.6e} m/N, analytic {expected:.6e}");
    }
}

#[test]
fn static_point_load_on_a_winkler_foundation_matches_the_infinite_beam() {
    // w(0) = P beta / (2 k_f), beta = (k_f / 4 EI)^(1/4); a 120 m beam loaded at its middle is
    // infinite for beta = 0.39 1/m (the deflection decays by e^-23 before the ends).
    for kf in [1e4, 1e5] {
        let m = rail("rail-winkler-1dof", &[("n_modes", 600.0), ("k_winkler_n_per_m2", kf)]);
        let b = ModalBeam::new(&m.geometry());
        let beta = (kf / (4.0 * EI)).powf(0.25);
        let expected = beta / (2.0 * kf);
        let w = 1.0 / b.point_stiffness(60.0);
        assert!(rel(w, expected) < 2e-3, "k_f = {kf}: w = {w:.6e} m/N, analytic {expected:.6e}");
    }
}

#[test]
fn natural_frequencies_match_euler_bernoulli() {
    // Bare pinned-pinned beam: f_n = (n pi / L)^2 sqrt(EI / m) / 2 pi.
    let m = rail("rail-thesis-1dof", &[("k_support_n_per_m", 0.0), ("c_support_n_s_per_m", 0.0)]);
    let b = ModalBeam::new(&m.geometry());
    let f = b.natural_frequencies_hz();
    for (n, fnum) in f.iter().take(10).enumerate() {
        let fa =
            ((n + 1) as f64 * std::f64::consts::PI / 120.0).powi(2) * (EI / M).sqrt() / (2.0 * std::f64::consts::PI);
        assert!(rel(*fnum, fa) < 1e-9, "mode {}: {fnum} Hz vs {fa} Hz", n + 1);
    }
    // Two spans over a near-rigid middle support: the antisymmetric mode is the single span's
    // simply supported mode, the symmetric one (which loads the support, so this exercises the
    // support classes) the clamped-pinned span mode, lambda = 3.9266 (lambda^2 / s^2 sqrt(EI/m)).
    let two = |k: f64| {
        let m = rail(
            "rail-thesis-1dof",
            &[
                ("n_spans", 2.0),
                ("run_in_spans", 0.0),
                ("run_out_spans", 0.0),
                ("k_support_n_per_m", k),
                ("n_modes", 1024.0),
            ],
        );
        ModalBeam::new(&m.geometry()).natural_frequencies_hz()
    };
    let f = two(1e10);
    let span_mode = |lambda: f64| (lambda / 10.0).powi(2) * (EI / M).sqrt() / (2.0 * std::f64::consts::PI);
    assert!(rel(f[0], span_mode(std::f64::consts::PI)) < 1e-3, "pinned-pinned span: {} Hz", f[0]);
    assert!(rel(f[1], span_mode(3.9266)) < 0.01, "clamped-pinned span: {} Hz vs {}", f[1], span_mode(3.9266));
    // The thesis' 2e5 N/m support gives way: the symmetric mode drops well below that.
    let f = two(2e5);
    assert!(f[0] < 0.9 * span_mode(3.9266), "elastic support: {:?}", &f[..2]);
}

/// Frýba's moving constant force on a simply supported beam, undamped, from rest:
/// `w(x,t) = sum 2P / (m L) sin(n pi x / L) / (w_n^2 - W_n^2) [sin W_n t - W_n / w_n sin w_n t]`.
fn fryba(p: f64, l: f64, v: f64, x: f64, t: f64) -> f64 {
    (1..=400)
        .map(|n| {
            let nn = n as f64 * std::f64::consts::PI / l;
            let w = nn * nn * (EI / M).sqrt();
            let om = nn * v;
            2.0 * p / (M * l) * (nn * x).sin() / (w * w - om * om) * ((om * t).sin() - om / w * (w * t).sin())
        })
        .sum()
}

#[test]
fn moving_constant_load_matches_fryba() {
    // A constant moving force: a contact spring so soft (1e-3 N/m, preloaded to F0) that the
    // force stays F0 to 1e-5 N while the beam deflects by millimetres.
    for v in [10.0, 40.0] {
        let m = rail(
            "rail-thesis-1dof",
            &[
                ("n_spans", 2.0),
                ("run_in_spans", 0.0),
                ("run_out_spans", 0.0),
                ("k_support_n_per_m", 0.0),
                ("c_support_n_s_per_m", 0.0),
                ("n_modes", 64.0),
                ("alpha_n_per_m", 1e-3),
                ("speed_m_per_s", v),
            ],
        );
        assert!(
            matches!(m.with("run_in_spans", 2.0), Err(pantoscope::model::ParamError::Inconsistent { .. })),
            "run-in + run-out must leave a span"
        );
        let setup = RailSetup::new(&m, 5e-5).unwrap();
        let (_, h) = run::with_history(&setup, Precision::F64);
        let peak = h.iter().map(|s| fryba(90.0, 20.0, v, s.x, s.t).abs()).fold(0.0, f64::max);
        let mut worst: f64 = 0.0;
        for s in h.iter().step_by(7) {
            worst = worst.max((s.w_rail - fryba(90.0, 20.0, v, s.x, s.t)).abs());
        }
        assert!(worst < 0.01 * peak, "v = {v}: worst |w - Fryba| = {worst:.3e} m, peak {peak:.3e} m");
        assert!(h.iter().all(|s| (s.f_c - 90.0).abs() < 1e-3), "the force stays constant");
    }
}

fn stats(m: &RailModel, dt: f64, p: Precision) -> pantoscope::rail::stats::ContactStats {
    run::with_history(&RailSetup::new(m, dt).unwrap(), p).0
}

#[test]
fn statistics_converge_in_modes_and_time_step() {
    let base = rail("rail-thesis-1dof", &[("speed_m_per_s", 50.0)]);
    let reference = stats(&base.with("n_modes", 384.0).unwrap(), 5e-5, Precision::F64);
    let at = |n: f64, dt: f64| stats(&base.with("n_modes", n).unwrap(), dt, Precision::F64);
    let coarse = at(32.0, 2e-4);
    let preset = at(96.0, 2e-4);
    let e = |s: &pantoscope::rail::stats::ContactStats| {
        (
            rel(s.raw.std_n, reference.raw.std_n),
            rel(s.filtered.std_n, reference.filtered.std_n),
            (s.contact_loss_pct - reference.contact_loss_pct).abs(),
        )
    };
    let (ec, ep) = (e(&coarse), e(&preset));
    assert!(ep.0 < 0.005 && ep.1 < 0.005 && ep.2 < 0.3, "96 modes at dt 2e-4 vs 384 at 5e-5: {ep:?}");
    assert!(ec.0 > ep.0, "fewer modes must be further off: 32 modes {ec:?}, 96 modes {ep:?}");
    let fine_dt = at(96.0, 5e-5);
    assert!(rel(preset.raw.std_n, fine_dt.raw.std_n) < 0.002, "dt 2e-4 vs 5e-5");
}

#[test]
fn mean_contact_force_obeys_the_pantograph_force_balance() {
    // 1-DOF: m z'' + c z' + k z = F_s - f_c (deviations from the static state), so over the
    // window mean(f_c) = F_s - k mean(z) - (c dz + m dz') / T. The kinematic terms are bounded by
    // the run; the rest is the identity an integrator with a wrong force sign or scale breaks.
    let m = rail("rail-thesis-1dof", &[]);
    let setup = RailSetup::new(&m, 2e-4).unwrap();
    let (st, h) = run::with_history(&setup, Precision::F64);
    let w = &h[setup.window.0 as usize..=setup.window.1 as usize];
    let mean_z = w.iter().map(|s| s.z_panto).sum::<f64>() / w.len() as f64;
    let t = w.last().unwrap().t - w[0].t;
    let dz = w.last().unwrap().z_panto - w[0].z_panto;
    let predicted = 90.0 - 4000.0 * mean_z - 1000.0 * dz / t;
    assert!((st.raw.mean_n - predicted).abs() < 1.5, "mean {:.2} N, balance {:.2} N", st.raw.mean_n, predicted);
}

#[test]
fn thesis_cases_lose_contact_on_discrete_supports_and_keep_it_on_a_winkler_foundation() {
    // The thesis (Figs. 5.5-5.9) reports means above 100 N with the force positive throughout.
    // This model, with its Table 4.1 supports and Table 5.1 pantographs, says otherwise: the rail
    // deflects ~8 mm at mid-span under 90 N (point stiffness 1.1e4 N/m there, 2.1e5 N/m at a
    // support) and the 1 Hz pantographs cannot follow at 2-5 Hz span passing: contact is lost
    // for a third to a half of the run; the mean stays below F0 because the suspension spring
    // k carries part of the uplift while the head rides up on the deflected rail.
    for (name, v, loss) in [
        ("rail-thesis-1dof", 20.0, (20.0, 40.0)),
        ("rail-thesis-1dof", 50.0, (40.0, 60.0)),
        ("rail-thesis-2dof", 20.0, (40.0, 60.0)),
        ("rail-thesis-2dof", 50.0, (45.0, 65.0)),
    ] {
        let s = stats(&rail(name, &[("speed_m_per_s", v)]), 2e-4, Precision::F64);
        assert!(!s.non_finite);
        assert!((loss.0..loss.1).contains(&s.contact_loss_pct), "{name} {v} m/s: loss {:.1} %", s.contact_loss_pct);
        assert!((60.0..100.0).contains(&s.raw.mean_n), "{name} {v} m/s: mean {:.1} N", s.raw.mean_n);
        assert!(s.raw.std_n > 50.0, "{name} {v} m/s: std {:.1} N", s.raw.std_n);
        assert_eq!(s.raw.min_n, 0.0);
    }
    for v in [20.0, 50.0] {
        let s = stats(&rail("rail-winkler-1dof", &[("speed_m_per_s", v)]), 2e-4, Precision::F64);
        assert_eq!(s.contact_loss_pct, 0.0, "Winkler {v} m/s keeps contact");
        assert!((80.0..90.0).contains(&s.raw.mean_n), "Winkler {v} m/s: mean {:.1} N", s.raw.mean_n);
        assert!(s.raw.std_n < 5.0);
    }
}

#[test]
fn f32_and_f64_runs_agree() {
    let m = rail("rail-thesis-2dof", &[("speed_m_per_s", 50.0)]);
    let (a, b) = (stats(&m, 2e-4, Precision::F64), stats(&m, 2e-4, Precision::F32));
    for (x, y) in a.values().iter().zip(b.values()) {
        assert!((x - y).abs() <= 2e-3 * x.abs().max(1.0), "f64 {x} vs f32 {y}");
    }
}

#[test]
fn filter_is_a_20_hz_butterworth() {
    let fs = 5000.0;
    let b = butterworth4(20.0, fs);
    assert!((gain(&b, 20.0, fs) - 0.5f64.sqrt()).abs() < 1e-6, "-3 dB at the cut-off");
    assert!((gain(&b, 2.0, fs) - 1.0).abs() < 1e-4);
    assert!((gain(&b, 80.0, fs) - 1.0 / (1.0 + 4f64.powi(8)).sqrt()).abs() < 1e-4, "-48 dB two octaves up");
}

#[test]
fn rail_preset_errors_name_the_line_and_the_expectation() {
    let base = rail::BUNDLED[0].1;
    let bad = base.replace("support = \"discrete\"", "support = \"springs\"");
    let e = rail::parse(&bad, "r.toml", None).unwrap_err().to_string();
    assert!(e.starts_with("r.toml:8: [rail] support = \"springs\" is not valid: expected \"discrete\""), "{e}");
    let bad = base.replace("n_spans = 12 ", "n_spans = 12.5 ");
    let e = rail::parse(&bad, "r.toml", None).unwrap_err().to_string();
    assert!(
        e.contains("r.toml:12: [parameters] n_spans = 12.5 is not valid: expected a whole number in [2, 64]"),
        "{e}"
    );
    let bad = base.replace("run_in_spans = 2", "run_in_spans = 11");
    let e = rail::parse(&bad, "r.toml", None).unwrap_err().to_string();
    assert!(e.contains("leave no span of the 12 to evaluate"), "{e}");
    let bad = base.replace("k_support_n_per_m", "k_winkler_n_per_m2");
    let e = rail::parse(&bad, "r.toml", None).unwrap_err().to_string();
    assert!(e.contains("unknown key `k_winkler_n_per_m2` in [parameters]"), "{e}");
    let bad = base.replace("[pantograph]\nspeed_m_per_s = 20.0", "[pantograph]\nspeed_m_per_s = -1");
    let e = rail::parse(&bad, "r.toml", None).unwrap_err().to_string();
    assert!(e.contains("[pantograph] speed_m_per_s = -1 is not valid"), "{e}");
    let m = rail("rail-thesis-1dof", &[]);
    let e = RailSetup::new(&m.with("n_modes", 1024.0).unwrap(), 1e-3).unwrap_err().to_string();
    assert!(e.contains("dt = 0.001 s is too coarse for the rail's damping"), "{e}");
    let e = RailSetup::new(&m.with("speed_m_per_s", 2e5).unwrap(), 1e-3).unwrap_err().to_string();
    assert!(e.contains("holds no sample"), "{e}");
}

#[test]
fn rail_atlas_cells_equal_single_runs_and_specs_are_checked() {
    use pantoscope::atlas::{self, spec};
    use pantoscope::backend::cpu::CpuBackend;
    let text = r#"
[atlas]
name = "t"
preset = "rail-thesis-1dof"

[[axis]]
param = "speed_m_per_s"
from = 10.0
to = 40.0
count = 3

[[axis]]
param = "span_m"
from = 6.0
to = 12.0
count = 2

[fixed]
k_support_n_per_m = 1.0e5
"#;
    let spec::AnySweep::Rail(sw) = spec::parse_any(text, "t.toml", None).unwrap() else { panic!("a rail sweep") };
    assert_eq!(sw.cells(), 6);
    let cpu = CpuBackend::new(Precision::F64);
    let (cells, _) = atlas::rail::run(&sw, &cpu, atlas::Shard::WHOLE, |_, _| {}).unwrap();
    // Cell 5 = speed 40, span 12 (the last axis varies fastest), with the [fixed] override.
    let direct = stats(
        &rail("rail-thesis-1dof", &[("speed_m_per_s", 40.0), ("span_m", 12.0), ("k_support_n_per_m", 1e5)]),
        2e-4,
        Precision::F64,
    );
    assert_eq!(cells[5].stats.unwrap(), direct);
    let csv = atlas::rail::csv(&sw, &cells);
    assert!(csv.starts_with("cell,speed_m_per_s,span_m,mean_n,std_n,"), "{csv}");
    assert_eq!(csv.lines().count(), 7);
    // Shards merge into exactly the whole atlas, and the CSV reads back to the same statistics.
    let parts: Vec<String> = (0..3)
        .map(|i| {
            atlas::rail::csv(
                &sw,
                &atlas::rail::run(&sw, &cpu, atlas::Shard { index: i, count: 3 }, |_, _| {}).unwrap().0,
            )
        })
        .collect();
    let merged = atlas::merge_rows(&atlas::rail::csv_header(&sw), sw.cells(), &parts).unwrap();
    assert_eq!(merged, csv);
    assert!(
        atlas::merge_rows(&atlas::rail::csv_header(&sw), sw.cells(), &parts[..2]).is_err(),
        "a missing shard is refused"
    );
    let back = atlas::rail::parse_csv(&sw, &csv).unwrap();
    for (a, b) in back.iter().zip(&cells) {
        for (x, y) in a.stats.unwrap().values().iter().zip(b.stats.unwrap().values()) {
            assert!(x == &y || (x - y).abs() <= 1e-12 * y.abs(), "{x} vs {y}");
        }
    }
    let e = spec::parse_any(&text.replace("span_m\"", "spam_m\""), "t.toml", None).unwrap_err().to_string();
    assert!(e.starts_with("t.toml:13: unknown axis `spam_m`"), "{e}");
    let e = spec::parse_any(&format!("{text}\n[run]\nt_s = 3.0\n"), "t.toml", None).unwrap_err().to_string();
    assert!(e.contains("a rail atlas takes only dt_s"), "{e}");
    let e = spec::parse_any(&format!("{text}\n[run]\ndt_s = 5e-3\n"), "t.toml", None).unwrap_err().to_string();
    assert!(e.contains("[run] dt_s = 0.005: dt = 0.005 s: expected 0 < dt <= 1e-3 s"), "{e}");
    let counted = text.replace(
        "param = \"span_m\"\nfrom = 6.0\nto = 12.0\ncount = 2",
        "param = \"n_spans\"\nfrom = 4.0\nto = 12.0\ncount = 4",
    );
    let e = spec::parse_any(&counted, "t.toml", None).unwrap_err().to_string();
    assert!(e.contains("axis `n_spans` counts whole numbers, but from 4 to 12 in 4 steps gives 6.66"), "{e}");
    let e = spec::parse_any(&text.replace("to = 12.0", "to = 120.0"), "t.toml", None).unwrap_err().to_string();
    assert!(e.contains("axis `span_m`: span_m = 120 is out of range"), "{e}");
}

#[test]
fn a_run_that_blows_up_is_flagged_not_reported() {
    // RailSetup refuses a contact stiffness of 1e12 N/m at dt = 2e-4 s (beyond RK4's stability
    // limit); forced past that check, the run diverges and must be flagged, not reported.
    let m = rail("rail-thesis-1dof", &[]);
    let e = RailSetup::new(&m.with("alpha_n_per_m", 1e12).unwrap(), 2e-4).unwrap_err().to_string();
    assert!(e.contains("too coarse for the highest rail mode with supports and contact"), "{e}");
    let mut setup = RailSetup::new(&m, 2e-4).unwrap();
    setup.alpha = 1e12;
    let s = run::with_history(&setup, Precision::F64).0;
    assert!(s.non_finite, "diverging run must be flagged: {s:?}");
    assert!(s.values().iter().all(|v| v.is_nan()), "no statistic of a diverged run is reported");
    let ok = stats(&m, 2e-4, Precision::F64);
    assert!(!ok.non_finite && ok.values().iter().all(|v| v.is_finite()));
}

#[test]
fn a_slow_load_deflects_the_rail_as_the_static_solution() {
    // A constant 90 N (contact spring 1e-3 N/m) crawling at 0.5 m/s over a heavily damped rail:
    // the time integration (support classes folded in the right-hand side, uplift sampled at
    // the supports) must settle on the static solution of the assembled stiffness matrix.
    let m = rail(
        "rail-thesis-1dof",
        &[
            ("n_spans", 4.0),
            ("run_in_spans", 1.0),
            ("run_out_spans", 1.0),
            ("n_modes", 48.0),
            ("beam_damping_ratio", 0.3),
            ("alpha_n_per_m", 1e-3),
            ("speed_m_per_s", 0.5),
        ],
    );
    let setup = RailSetup::new(&m, 2e-4).unwrap();
    let (s, h) = run::with_history(&setup, Precision::F64);
    let b = ModalBeam::new(&m.geometry());
    let w = &h[setup.window.0 as usize..=setup.window.1 as usize];
    let (at_support, mid) = (20.0, 15.0);
    let near = |x: f64| w.iter().min_by(|a, c| (a.x - x).abs().total_cmp(&(c.x - x).abs())).unwrap();
    for x in [at_support, mid, 25.0] {
        let static_w = 90.0 / b.point_stiffness(x);
        assert!(
            rel(near(x).w_rail, static_w) < 0.02,
            "x = {x}: dynamic {:.4e} m, static {static_w:.4e} m",
            near(x).w_rail
        );
    }
    let support_static = 90.0 / b.point_stiffness(at_support);
    assert!(
        rel(s.uplift_at_support_m, support_static) < 0.02,
        "uplift at supports {} vs {support_static}",
        s.uplift_at_support_m
    );
    assert!((s.raw.mean_n - 90.0).abs() < 1e-3);
}
