//! One problem table run on every backend (CPU f64, CPU f32, GPU f32), diffsol-style: each
//! problem states the model, the run and what must come out, and every backend must agree with
//! the CPU f64 reference on the raw accumulators (contact events, separated time, probe
//! crossings, envelope), not only on the class. The table reaches every branch of both kernels'
//! right-hand side: Stribeck friction at two strengths, a wire profile, single- and two-mass
//! pantographs, and the exact damped oscillator.

mod common;

use pantoscope::backend::{cpu::CpuBackend, Backend, Precision};
use pantoscope::model::{preset, Model};
use pantoscope::sim::kernel::{run_block, Real};
use pantoscope::sim::{classify, Accum, Batch, Class, RunConfig};

/// What a problem must produce on every backend.
#[derive(Clone, Copy)]
enum Expect {
    /// Single mass started on its mode, never leaving contact: `e(t) = a exp(sigma t) cos(omega t)`
    /// with `sigma = -c / 2m`, `omega^2 = (k + alpha) / m - sigma^2`.
    DampedOscillator,
    /// The outcome class (and, for a limit cycle, a frequency band in Hz).
    Class(Class, Option<(f64, f64)>),
}

struct Problem {
    name: &'static str,
    preset: &'static str,
    set: &'static [(&'static str, f64)],
    t_s: f64,
    expect: Expect,
    /// Contact switches must happen (the event-location branch runs).
    events: bool,
}

const TABLE: &[Problem] = &[
    Problem {
        name: "damped oscillator (single mass, exact solution)",
        preset: "single-mass-thesis",
        set: &[],
        t_s: 0.5,
        expect: Expect::DampedOscillator,
        events: false,
    },
    Problem {
        name: "reference KB limit cycle",
        preset: "frame-flutter",
        set: &[("mu", -0.9)],
        t_s: 4.0,
        expect: Expect::Class(Class::CollisionalLimitCycle, Some((9.5, 10.5))),
        events: true,
    },
    Problem {
        name: "Stribeck A = 1 at creep speed",
        preset: "frame-flutter",
        set: &[("mu", -0.9), ("stribeck_a", 1.0), ("speed_m_per_s", 0.3)],
        t_s: 4.0,
        expect: Expect::Class(Class::CollisionalLimitCycle, None),
        events: true,
    },
    Problem {
        name: "Stribeck A = 3 at creep speed, knuckle-forward",
        preset: "frame-flutter",
        set: &[("mu", 1.2), ("stribeck_a", 3.0), ("speed_m_per_s", 0.3)],
        t_s: 3.0,
        // Linearly unstable (seed 000 never sees KF flutter; the falling friction slope does it).
        expect: Expect::Class(Class::Grows, None),
        events: false,
    },
    Problem {
        name: "wire profile on the stable side (forced, keeps contact)",
        preset: "frame-flutter",
        set: &[("mu", -0.3), ("wire_amplitude_mm", 0.2), ("wire_wavelength_m", 0.2)],
        t_s: 2.0,
        expect: Expect::Class(Class::Decays, None),
        events: false,
    },
    Problem {
        name: "single mass bouncing on a wavy wire",
        preset: "single-mass-thesis",
        set: &[("wire_amplitude_mm", 3.0), ("wire_wavelength_m", 2.0)],
        t_s: 2.0,
        expect: Expect::Class(Class::CollisionalLimitCycle, None),
        events: true,
    },
    Problem {
        name: "two-mass pantograph on a wavy wire with friction",
        preset: "two-mass-thesis",
        set: &[("mu", 0.3), ("wire_amplitude_mm", 2.0), ("wire_wavelength_m", 4.0)],
        t_s: 2.0,
        expect: Expect::Class(Class::CollisionalLimitCycle, None),
        events: true,
    },
    Problem {
        name: "double-mass pantograph, friction and a wire profile",
        preset: "double-mass",
        set: &[("mu", -0.9), ("wire_amplitude_mm", 0.3), ("wire_wavelength_m", 1.0)],
        t_s: 2.0,
        expect: Expect::Class(Class::Decays, None),
        events: false,
    },
];

fn model(p: &Problem) -> Model {
    let mut m = preset::load(p.preset).unwrap();
    for (k, v) in p.set {
        m.params.set(k, *v).unwrap_or_else(|e| panic!("{}: {e}", p.name));
    }
    m
}

fn batch(p: &Problem, cfg: &RunConfig) -> Batch {
    Batch::from_systems(&[model(p).system().unwrap()], cfg).unwrap()
}

/// Accumulators and final deviation state of one problem on one backend.
struct Run {
    backend: String,
    acc: Accum,
    q_end: [f64; 8],
}

fn on_cpu<T: Real>(p: &Problem, cfg: &RunConfig, precision: Precision) -> Run {
    let b = batch(p, cfg);
    let mut q_end = [0.0; 8];
    let acc = run_block::<T, 1>(&[&b.systems[0]], &[&b.variants[0]], cfg, |k, _, _, x, _| {
        if k + 1 == cfg.steps {
            q_end = std::array::from_fn(|i| x.q[i][0].f64());
        }
    })[0];
    // The backend's own blocks (8 or 4 lanes) give the same accumulators as a block of one.
    let via_backend = CpuBackend::new(precision).run(&b, cfg).unwrap()[0];
    assert_eq!(acc, via_backend, "{}: cpu {precision:?} block of one vs the backend's blocks", p.name);
    Run { backend: format!("cpu {}", precision.label()), acc, q_end }
}

fn on_gpu(g: &pantoscope::backend::gpu::GpuBackend, p: &Problem, cfg: &RunConfig) -> Run {
    let lane = g.run_lanes(&batch(p, cfg), cfg).unwrap()[0];
    let acc = g.run(&batch(p, cfg), cfg).unwrap()[0];
    Run { backend: "gpu f32".into(), acc, q_end: lane.q.map(|x| x as f64) }
}

fn check_expectation(p: &Problem, r: &Run, cfg: &RunConfig, b: &Batch) {
    let o = classify(&r.acc, cfg);
    let who = format!("{} on {}", p.name, r.backend);
    match p.expect {
        Expect::DampedOscillator => {
            let m = model(p);
            let (mass, k, c, alpha) = (
                m.params.get("m_kg"),
                m.params.get("k_n_per_m"),
                m.params.get("c_n_s_per_m"),
                m.params.get("alpha_n_per_m"),
            );
            let sigma = -c / (2.0 * mass);
            let omega = ((k + alpha) / mass - sigma * sigma).sqrt();
            let a = b.variants[0].q0[0];
            let t = cfg.t_end();
            let exact = a * (sigma * t).exp() * (omega * t).cos();
            let tol = if r.backend == "cpu f64" { 1e-9 } else { 1e-4 };
            assert!(
                (r.q_end[0] - exact).abs() < tol * a.abs(),
                "{who}: e(t_end) = {:e}, exact {exact:e} (amplitude {a:e})",
                r.q_end[0]
            );
            assert_eq!(o.class, Class::Decays, "{who}");
        }
        Expect::Class(class, band) => {
            assert_eq!(o.class, class, "{who}: {o:?}");
            if let Some((lo, hi)) = band {
                assert!((lo..hi).contains(&o.frequency_hz), "{who}: frequency {}", o.frequency_hz);
            }
        }
    }
    if p.events {
        assert!(r.acc.events > 0, "{who}: no contact switch located");
    } else {
        assert_eq!(r.acc.events, 0, "{who}: contact switches where contact should hold");
    }
}

/// Agreement of a backend's raw accumulators with the CPU f64 reference.
fn check_agreement(p: &Problem, reference: &Accum, r: &Run, cfg: &RunConfig) {
    let (a, b) = (reference, &r.acc);
    let who = format!("{} on {} vs cpu f64", p.name, r.backend);
    let eval = cfg.eval_time();
    assert_eq!(a.status, b.status, "{who}: status");
    // Collisional runs are sensitive (impacts amplify rounding), so counts are compared with
    // a tolerance: within 10 % (or 3) of the reference.
    let close = |x: u32, y: u32| (x as f64 - y as f64).abs() <= (0.1 * x as f64).max(3.0);
    assert!(close(a.events, b.events), "{who}: events {} vs {}", a.events, b.events);
    assert!(
        (a.loss_time - b.loss_time).abs() <= 0.03 * eval,
        "{who}: separated time {} vs {} s",
        a.loss_time,
        b.loss_time
    );
    for c in 0..2 {
        assert!(
            close(a.crossings[c], b.crossings[c]),
            "{who}: crossings[{c}] {} vs {}",
            a.crossings[c],
            b.crossings[c]
        );
    }
    assert!((a.samples as i64 - b.samples as i64).abs() == 0, "{who}: samples {} vs {}", a.samples, b.samples);
    if a.peak_fc > 0.0 {
        assert!((a.peak_fc / b.peak_fc - 1.0).abs() < 0.05, "{who}: peak force {} vs {}", a.peak_fc, b.peak_fc);
    }
    if !p.events {
        // No impacts: the run is smooth in its data, so f32 must follow f64 closely.
        let rel = |x: f64, y: f64| (x - y).abs() / x.abs().max(1e-30);
        for (what, x, y, tol) in [
            ("peak force", a.peak_fc, b.peak_fc, 1e-4),
            ("mean f_z", a.sum_fz, b.sum_fz, 1e-4),
            ("last envelope", a.last_win_max, b.last_win_max, 2e-2),
            ("first envelope", a.first_win_max, b.first_win_max, 1e-3),
        ] {
            assert!(rel(x, y) < tol, "{who}: {what} {x} vs {y}");
        }
    }
    let (oa, ob) = (classify(a, cfg), classify(b, cfg));
    if oa.frequency_hz.is_finite() {
        assert!(
            (oa.frequency_hz / ob.frequency_hz - 1.0).abs() < 0.01,
            "{who}: frequency {} vs {}",
            oa.frequency_hz,
            ob.frequency_hz
        );
    }
    if oa.growth_rate_per_s.is_finite() && oa.growth_rate_per_s.abs() > 0.3 {
        assert!(
            (oa.growth_rate_per_s / ob.growth_rate_per_s - 1.0).abs() < 0.05,
            "{who}: growth {} vs {}",
            oa.growth_rate_per_s,
            ob.growth_rate_per_s
        );
    }
}

/// Every problem on the CPU f64 reference and on `other`.
fn solve_table(other: impl Fn(&Problem, &RunConfig) -> Run) {
    for p in TABLE {
        let cfg = RunConfig::new(p.t_s, 1e-4);
        let b = batch(p, &cfg);
        let reference = on_cpu::<f64>(p, &cfg, Precision::F64);
        let r = other(p, &cfg);
        for r in [&reference, &r] {
            check_expectation(p, r, &cfg, &b);
            check_agreement(p, &reference.acc, r, &cfg);
        }
    }
}

#[test]
fn cpu_f32_solves_the_problem_table() {
    solve_table(|p, cfg| on_cpu::<f32>(p, cfg, Precision::F32));
}

#[test]
#[cfg_attr(
    pantoscope_no_gpu_driver,
    ignore = "no Vulkan driver on this machine: apt-get install mesa-vulkan-drivers libvulkan1 (bash .ci/run does), then cargo clean -p pantoscope"
)]
fn gpu_solves_the_problem_table() {
    let g = common::gpu();
    solve_table(|p, cfg| on_gpu(&g, p, cfg));
}

#[test]
fn the_table_reaches_every_branch() {
    // Stribeck at two strengths, a wire profile, 1-, 2- and 7-DOF pantographs, located switches.
    let strengths: Vec<f64> =
        TABLE.iter().flat_map(|p| p.set.iter().filter(|(k, _)| *k == "stribeck_a").map(|(_, v)| *v)).collect();
    assert!(strengths.len() >= 2 && strengths.iter().all(|&a| a > 0.0), "{strengths:?}");
    assert!(TABLE.iter().any(|p| p.set.iter().any(|(k, v)| *k == "wire_amplitude_mm" && *v > 0.0)));
    for dofs in [1, 2, 7] {
        assert!(
            TABLE.iter().any(|p| model(p).system().unwrap().ndof() == dofs),
            "no {dofs}-DOF pantograph in the table"
        );
    }
    assert!(TABLE.iter().any(|p| p.events) && TABLE.iter().any(|p| !p.events));
}
