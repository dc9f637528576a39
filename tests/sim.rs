//! Time integration against exact solutions, the reference model's time-domain facts, step-size
//! convergence, f32 vs f64, blow-up flagging and determinism (CPU backend).

mod common;

use common::{blow_up_batch, boundary_set, ff};
use pantoscope::backend::{cpu::CpuBackend, Backend, Precision};
use pantoscope::linear;
use pantoscope::model::{preset, Model};
use pantoscope::sim::kernel::run_block;
use pantoscope::sim::{classify, Batch, Class, Outcome, RunConfig};

fn outcomes(models: &[Model], cfg: &RunConfig, p: Precision) -> Vec<Outcome> {
    let systems: Vec<_> = models.iter().map(|m| m.system().unwrap()).collect();
    let batch = Batch::from_systems(&systems, cfg).unwrap();
    CpuBackend::new(p).run(&batch, cfg).unwrap().iter().map(|a| classify(a, cfg)).collect()
}

#[test]
fn damped_oscillator_matches_its_exact_solution() {
    // Single mass pressed on the wire: m z'' + c z' + (k + alpha) z = 0 about the static state,
    // started on its mode: z(t) - z_s = a exp(sigma t) cos(omega t).
    let m = preset::load("single-mass-thesis").unwrap();
    let (mass, k, c, alpha): (f64, f64, f64, f64) = (100.0, 4000.0, 1000.0, 5.0e4);
    let sigma = -c / (2.0 * mass);
    let omega = ((k + alpha) / mass - sigma * sigma).sqrt();
    let cfg = RunConfig::new(2.0, 1e-4);
    let batch = Batch::from_systems(&[m.system().unwrap()], &cfg).unwrap();
    let v = &batch.variants[0];
    let a = v.q0[0];
    let mut worst: f64 = 0.0;
    let mut count = 0;
    run_block::<f64, 1>(&[&batch.systems[0]], &[v], &cfg, |_, _, _, _, smp| {
        let exact = a * (sigma * smp.t).exp() * (omega * smp.t).cos();
        worst = worst.max((smp.y[0] - v.y_static - exact).abs());
        count += 1;
    });
    assert_eq!(count, 20000);
    assert!(a.abs() > 1e-7, "kick amplitude {a}");
    assert!(worst < 1e-9 * a.abs(), "largest error {worst:e} against amplitude {a:e}");
}

#[test]
fn reference_model_time_domain() {
    let cfg = RunConfig::default();
    let models: Vec<Model> = [-0.9, -0.3, 0.9].iter().map(|&mu| ff().with("mu", mu).unwrap()).collect();
    let o = outcomes(&models, &cfg, Precision::F64);
    let kb = &o[0];
    assert_eq!(kb.class, Class::CollisionalLimitCycle, "{kb:?}");
    assert!((9.5..10.5).contains(&kb.frequency_hz), "limit cycle at {} Hz", kb.frequency_hz);
    assert!((0.40..0.50).contains(&kb.contact_loss_fraction), "contact-loss fraction {}", kb.contact_loss_fraction);
    assert!((kb.peak_contact_force_n - 616.0).abs() < 30.0, "peak force {}", kb.peak_contact_force_n);
    assert!((kb.largest_gap_m - 1.30e-3).abs() < 0.1e-3, "largest gap {}", kb.largest_gap_m);
    assert!((kb.first_contact_loss_s - 0.99).abs() < 0.2, "first contact loss {}", kb.first_contact_loss_s);
    assert!((kb.mu_estimate + 0.9).abs() < 0.03, "mu from joint forces {}", kb.mu_estimate);
    for (mu, out, linear) in [(-0.3, &o[1], -4.08), (0.9, &o[2], -3.98)] {
        assert_eq!(out.class, Class::Decays, "mu = {mu}: {out:?}");
        assert_eq!(out.contact_loss_fraction, 0.0);
        assert!(
            (out.growth_rate_per_s / linear - 1.0).abs() < 0.05,
            "decay {} at mu = {mu}, linear {linear}",
            out.growth_rate_per_s
        );
        assert!((out.mu_estimate - mu).abs() < 1e-3, "mu estimate {}", out.mu_estimate);
    }
}

#[test]
fn small_amplitude_growth_matches_linear_growth() {
    let cfg = RunConfig::default();
    let mus: Vec<f64> = (0..25).map(|i| -1.2 + 0.1 * i as f64).collect();
    let models: Vec<Model> = mus.iter().map(|&mu| ff().with("mu", mu).unwrap()).collect();
    let o = outcomes(&models, &cfg, Precision::F64);
    let mut checked = 0;
    for (m, out) in models.iter().zip(&o) {
        let re = linear::max_growth_rate(&m.system().unwrap()).unwrap();
        if !out.growth_rate_per_s.is_finite() || re.abs() < 0.3 {
            continue;
        }
        assert!(
            (out.growth_rate_per_s - re).abs() <= 0.05 * re.abs(),
            "mu = {}: time-domain growth {} vs linear {re}",
            m.params.get("mu"),
            out.growth_rate_per_s
        );
        assert_eq!(out.class.is_unstable(), re > 0.0, "class {:?} vs linear {re}", out.class);
        checked += 1;
    }
    assert!(checked >= 20, "only {checked} variants compared");
}

#[test]
fn step_size_converges() {
    let m = ff().with("mu", -0.9).unwrap();
    let runs: Vec<Outcome> = [5e-5, 1e-4, 2e-4]
        .iter()
        .map(|&dt| outcomes(std::slice::from_ref(&m), &RunConfig::new(6.0, dt), Precision::F64)[0])
        .collect();
    let base = &runs[1];
    for (dt, r) in [5e-5, 1e-4, 2e-4].iter().zip(&runs) {
        assert_eq!(r.class, Class::CollisionalLimitCycle, "dt = {dt}");
        assert!(
            (r.frequency_hz / base.frequency_hz - 1.0).abs() < 0.005,
            "dt = {dt}: {} vs {} Hz",
            r.frequency_hz,
            base.frequency_hz
        );
        assert!(
            (r.contact_loss_fraction - base.contact_loss_fraction).abs() < 0.01,
            "dt = {dt}: loss {}",
            r.contact_loss_fraction
        );
        assert!(
            (r.peak_contact_force_n / base.peak_contact_force_n - 1.0).abs() < 0.03,
            "dt = {dt}: peak {}",
            r.peak_contact_force_n
        );
        assert!((r.largest_gap_m / base.largest_gap_m - 1.0).abs() < 0.02, "dt = {dt}: gap {}", r.largest_gap_m);
    }
    // Halving the step changes the result less than doubling it (convergence, not noise).
    let d_fine = (runs[0].peak_contact_force_n - base.peak_contact_force_n).abs();
    let d_coarse = (runs[2].peak_contact_force_n - base.peak_contact_force_n).abs();
    assert!(d_fine <= d_coarse, "peak force: |fine - base| {d_fine} > |coarse - base| {d_coarse}");
}

#[test]
fn f32_and_f64_agree() {
    let cfg = RunConfig::default();
    let models = boundary_set(60, 1.5);
    let a = outcomes(&models, &cfg, Precision::F64);
    let b = outcomes(&models, &cfg, Precision::F32);
    let mut disagree = 0;
    for ((m, x), y) in models.iter().zip(&a).zip(&b) {
        if x.class != y.class {
            let re = linear::max_growth_rate(&m.system().unwrap()).unwrap();
            assert!(
                re.abs() < 0.3,
                "f32/f64 classes differ away from the boundary: {:?} vs {:?}, Re {re}",
                x.class,
                y.class
            );
            disagree += 1;
        } else if x.frequency_hz.is_finite() {
            assert!(
                (x.frequency_hz / y.frequency_hz - 1.0).abs() < 0.01,
                "frequency {} vs {} ({:?}, mu {}, a {}, gamma {})",
                x.frequency_hz,
                y.frequency_hz,
                x,
                m.params.get("mu"),
                m.params.get("a_mm"),
                m.params.get("gamma")
            );
        }
    }
    assert!(disagree * 100 <= models.len(), "{disagree} of {} classes differ", models.len());
    let unstable = a.iter().filter(|o| o.class.is_unstable()).count();
    assert!(unstable > 40 && unstable < models.len() - 40, "the set spans the boundary ({unstable} unstable)");
}

#[test]
fn blow_up_is_flagged_and_isolated() {
    let cfg = RunConfig::new(1.0, 1e-4);
    let batch = blow_up_batch(&cfg);
    for p in [Precision::F32, Precision::F64] {
        let acc = CpuBackend::new(p).run(&batch, &cfg).unwrap();
        let o: Vec<Outcome> = acc.iter().map(|a| classify(a, &cfg)).collect();
        assert_eq!(o[0].class, Class::Decays, "{p:?}: the healthy variant is unaffected");
        assert_eq!(o[1].class, Class::NonFinite, "{p:?}: {:?}", o[1]);
        assert!(
            o[1].growth_rate_per_s.is_nan() && o[1].peak_contact_force_n.is_nan(),
            "no numbers from a failed variant"
        );
    }
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let cfg = RunConfig::new(2.0, 1e-4);
    let models: Vec<Model> = boundary_set(60, 1.5).into_iter().step_by(7).collect();
    let systems: Vec<_> = models.iter().map(|m| m.system().unwrap()).collect();
    let batch = Batch::from_systems(&systems, &cfg).unwrap();
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| CpuBackend::new(Precision::F32).run(&batch, &cfg).unwrap())
    };
    assert_eq!(run(1), run(2), "bitwise identical accumulators");
}
