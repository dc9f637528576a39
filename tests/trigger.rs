//! Trigger-amplitude maps: properties that hold whatever the physics turns out to be (rung 0
//! is the atlas run; linearly unstable cells need no dip; along mu the trigger does not grow
//! toward the boundary; determinism across runs and shards), the wire dip itself, and the dip
//! on the GPU against the CPU.

mod common;

use pantoscope::atlas::spec::AnySweep;
use pantoscope::atlas::Shard;
use pantoscope::backend::cpu::CpuBackend;
use pantoscope::backend::{Backend, Precision};
use pantoscope::model::laws::wire_dip;
use pantoscope::sim::{classify, Batch, Class, RunConfig};
use pantoscope::trigger::{run, TriggerOptions};

const SWEEP: &str = r#"
[atlas]
name = "t"
preset = "frame-flutter"
[[axis]]
param = "mu"
from = -1.1
to = -0.3
count = 9
[[axis]]
param = "ks_n_per_m"
from = 5e5
to = 2e6
count = 2
[run]
t_s = 4.0
dt_s = 2e-4
"#;

fn sweep() -> pantoscope::atlas::Sweep {
    let AnySweep::Friction(s) = pantoscope::atlas::spec::parse_any(SWEEP, "t.toml", None).unwrap() else { panic!() };
    s
}

fn opts() -> TriggerOptions {
    TriggerOptions { from_mm: 0.05, to_mm: 10.0, rungs: 6, bisect: 2, dip_s: 0.1, dip_at_s: 0.5 }
}

#[test]
fn the_dip_is_a_smooth_raised_cosine() {
    let (d, w) = (2e-3, std::f64::consts::TAU / 0.1);
    assert_eq!(wire_dip(d, w, -1e-9), (0.0, 0.0));
    assert_eq!(wire_dip(d, w, 0.1 + 1e-9), (0.0, 0.0));
    let (z, _) = wire_dip(d, w, 0.05);
    assert!((z + d).abs() < 1e-15, "deepest at mid-dip: {z}");
    // The rate is the derivative of the height.
    for tau in [0.01, 0.03, 0.07, 0.095] {
        let h = 1e-7;
        let num = (wire_dip(d, w, tau + h).0 - wire_dip(d, w, tau - h).0) / (2.0 * h);
        assert!((num - wire_dip(d, w, tau).1).abs() < 1e-7, "{tau}");
    }
    // Zero depth is exactly no dip (so rung 0 is the atlas run, bit for bit).
    assert_eq!(wire_dip(0.0, w, 0.05), (0.0, 0.0));
}

#[test]
fn trigger_maps_hold_their_invariants() {
    let s = sweep();
    let cpu = CpuBackend::new(Precision::F32);
    let o = opts();
    let cells = run(&s, &cpu, &o, Shard::WHOLE, &pantoscope::progress::Silent).unwrap();
    // Rung 0 is the atlas' own run: the same class in every cell.
    let (atlas, _) = pantoscope::atlas::friction::run(&s, Some(&cpu as &dyn Backend), Shard::WHOLE, |_, _| {}).unwrap();
    for (t, a) in cells.iter().zip(&atlas) {
        assert_eq!(t.outcome.map(|x| x.class), a.outcome.map(|x| x.class), "cell {}", t.cell);
        assert_eq!(t.linear_re, a.linear_re);
    }
    let ladder = o.ladder_mm();
    let mut unstable = 0;
    for t in &cells {
        assert!(t.error.is_none(), "{t:?}");
        assert!(t.trigger_lo_mm <= t.trigger_mm, "{t:?}");
        // Linearly unstable and fast enough for the run to show it: no dip needed, or the
        // smallest rung (a dip may shift the phase of the modal start).
        if t.linear_re > 0.0 && !t.slow_transient {
            assert!(
                t.trigger_mm <= ladder[1],
                "unstable cell {} (Re {}) needs {} mm",
                t.cell,
                t.linear_re,
                t.trigger_mm
            );
            unstable += 1;
        }
        if t.outcome.unwrap().class == Class::CollisionalLimitCycle {
            assert_eq!(t.trigger_mm, 0.0);
        }
    }
    assert!(unstable >= 4, "the sweep reaches into the unstable region");
    // Along mu on the stable side, toward the boundary (mu increasing in |mu|), the trigger
    // does not increase.
    for ks in 0..2 {
        let line: Vec<&pantoscope::trigger::TriggerCell> =
            cells.iter().filter(|t| s.index(t.cell)[1] == ks && t.linear_re < 0.0 && !t.slow_transient).collect();
        // Cells ordered from mu = -1.1 upward: toward the boundary is toward lower index.
        for w in line.windows(2) {
            assert!(
                w[0].trigger_mm <= w[1].trigger_mm,
                "{} mm at {} vs {} mm farther out",
                w[0].trigger_mm,
                w[0].cell,
                w[1].trigger_mm
            );
        }
    }
    // Deterministic, and independent of the split.
    let again = run(&s, &cpu, &o, Shard::WHOLE, &pantoscope::progress::Silent).unwrap();
    let csv = |c: &[pantoscope::trigger::TriggerCell]| pantoscope::trigger::csv(&s, c).as_str().to_string();
    assert_eq!(csv(&cells), csv(&again));
    let mut joined = run(&s, &cpu, &o, Shard { index: 0, count: 2 }, &pantoscope::progress::Silent).unwrap();
    joined.extend(run(&s, &cpu, &o, Shard { index: 1, count: 2 }, &pantoscope::progress::Silent).unwrap());
    assert_eq!(csv(&cells), csv(&joined));
}

#[test]
fn bad_ladders_are_refused_with_what_fits() {
    let s = sweep();
    let cpu = CpuBackend::new(Precision::F32);
    for (o, what) in [
        (TriggerOptions { from_mm: 0.0, ..opts() }, "0.0001 <= from < to"),
        (TriggerOptions { from_mm: 1e-300, to_mm: 1e-299, ..opts() }, "1e-300 to 1e-299 mm"),
        (TriggerOptions { rungs: 1, ..opts() }, "2..=64 rungs"),
        (TriggerOptions { dip_at_s: 3.5, ..opts() }, "before the evaluation window"),
    ] {
        let e = run(&s, &cpu, &o, Shard::WHOLE, &pantoscope::progress::Silent).unwrap_err();
        assert!(e.to_string().contains(what), "{e}");
        assert_eq!(pantoscope::exit_code(&e), 2);
    }
}

#[test]
#[cfg_attr(
    pantoscope_no_gpu_driver,
    ignore = "no Vulkan driver on this machine: apt-get install mesa-vulkan-drivers libvulkan1 (bash .ci/run does), then cargo clean -p pantoscope"
)]
fn the_dip_runs_the_same_on_the_gpu() {
    let g = common::gpu();
    let cfg = RunConfig::new(3.0, 2e-4);
    let model = pantoscope::load_preset("frame-flutter").unwrap();
    let systems: Vec<_> =
        [-0.5, -0.6, -0.9].iter().map(|&mu| model.with("mu", mu).unwrap().system().unwrap()).collect();
    let base = Batch::from_systems(&systems, &cfg).unwrap();
    let mut variants = Vec::new();
    for v in &base.variants {
        for depth_mm in [0.0, 0.5, 3.0] {
            let mut d = v.clone();
            d.dip_depth = depth_mm * 1e-3;
            d.dip_t0 = 0.5;
            d.dip_w = std::f64::consts::TAU / 0.1;
            variants.push(d);
        }
    }
    let batch = Batch { n_dof: base.n_dof, systems: base.systems.clone(), variants };
    let on = |b: &dyn Backend| b.run(&batch, &cfg).unwrap().iter().map(|a| classify(a, &cfg)).collect::<Vec<_>>();
    let (gpu, cpu) = (on(&g), on(&CpuBackend::new(Precision::F32)));
    for (i, (a, b)) in gpu.iter().zip(&cpu).enumerate() {
        assert_eq!(a.class, b.class, "variant {i}");
        // The dip moves the run: a contact loss during the dip is seen on both backends alike.
        assert_eq!(a.first_contact_loss_s.is_nan(), b.first_contact_loss_s.is_nan(), "variant {i}");
        if a.first_contact_loss_s.is_finite() {
            assert!((a.first_contact_loss_s - b.first_contact_loss_s).abs() < 1e-3, "variant {i}: {a:?} vs {b:?}");
        }
    }
    // A 3 mm dip makes the stable design lose contact; no dip does not.
    assert!(cpu[0].first_contact_loss_s.is_nan() && cpu[2].first_contact_loss_s.is_finite(), "{cpu:?}");
}

#[test]
fn the_reference_onset_is_soft_and_a_soft_plate_has_a_subcritical_band() {
    use pantoscope::trigger::criticality::{ramp, Onset, RampOptions};
    let opts = RampOptions {
        width: 0.06,
        steps: 25,
        segment_s: 6.0,
        dt_s: 2e-4,
        verify_s: 20.0,
        adapt: false,
        lifetimes: None,
    };
    let step = |mu_b: f64| (2.0 * opts.width * mu_b / (opts.steps - 1) as f64).abs();
    let mu_b_of = |m: &pantoscope::Model| {
        pantoscope::boundary(
            m,
            pantoscope::Side::Kb,
            pantoscope::BoundaryOptions { tolerance: 1e-8, ..Default::default() },
        )
        .unwrap()
        .mu()
        .unwrap()
    };
    // The reference pantograph: on the way down the cycle shrinks to nothing at the boundary.
    let m = pantoscope::load_preset("frame-flutter").unwrap();
    let mu_b = mu_b_of(&m);
    let c = ramp(&m, mu_b, &opts).unwrap();
    assert_eq!(c.onset, Onset::Soft, "{c:?}");
    assert!((c.extinction_mu.unwrap() - mu_b).abs() <= step(mu_b) * 1.01, "{c:?}");
    assert!(c.gap_at_extinction_m < 0.1 * c.largest_gap_m);
    // The way up lags the boundary (slow growth), never leads it.
    assert!(c.onset_mu.unwrap() <= mu_b + 1e-12);
    // Deterministic.
    let again = ramp(&m, mu_b, &opts).unwrap();
    assert_eq!(again.extinction_mu, c.extinction_mu);
    assert_eq!(again.holds.len(), c.holds.len());
    // A very soft flexible plate (gamma = 0.2, boundary near mu = -2.6): the cycle persists on
    // the linearly stable side, checked by a 20 s hold.
    let soft = m.with("gamma", 0.2).unwrap();
    let mu_b = mu_b_of(&soft);
    let c = ramp(&soft, mu_b, &RampOptions { width: 0.15, steps: 31, segment_s: 3.0, ..opts }).unwrap();
    assert_eq!(c.onset, Onset::Subcritical, "{c:?}");
    assert!(c.extinction_verified && c.growth_at_extinction < -0.15, "{c:?}");
    assert!(c.extinction_mu.unwrap() > mu_b, "extinction {} on the stable side of {mu_b}", c.extinction_mu.unwrap());
}

#[test]
fn the_trigger_map_finds_the_soft_plates_subcritical_band() {
    // The ramp above finds a persistent cycle on the stable side at gamma = 0.2; a finite dip
    // must start it there too (and nowhere on the stable side at gamma = 1, the soft onset).
    let spec = r#"
[atlas]
name = "band"
preset = "frame-flutter"
[[axis]]
param = "mu"
from = -2.6
to = -2.4
count = 5
[[axis]]
param = "gamma"
from = 0.2
to = 0.2
count = 1
[run]
t_s = 6.0
dt_s = 2e-4
"#;
    let AnySweep::Friction(s) = pantoscope::atlas::spec::parse_any(spec, "band.toml", None).unwrap() else { panic!() };
    let cells = run(
        &s,
        &CpuBackend::new(Precision::F32),
        &TriggerOptions::default(),
        Shard::WHOLE,
        &pantoscope::progress::Silent,
    )
    .unwrap();
    let started: Vec<_> =
        cells.iter().filter(|c| c.linear_re < 0.0 && !c.slow_transient && c.trigger_mm.is_finite()).collect();
    assert!(!started.is_empty(), "{cells:?}");
    assert!(started.iter().all(|c| c.trigger_mm > 0.05), "a finite disturbance, not any: {started:?}");
}

#[test]
fn criticality_figures_plot_what_the_verdict_reads_with_mu_on_x() {
    // The verdict rests on the largest gap on the way down; the figure plotted the contact-loss
    // fraction, and the sweep form put mu on the y axis unlike every other figure.
    let dir = tempfile::tempdir().unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let run = |args: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_pantoscope"))
            .args(args)
            .arg("--quiet")
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    };
    run(&["criticality", "--design", "frame-flutter", "--out", "d"]);
    run(&["criticality", "--sweep", &format!("{root}/presets/atlas-mu-gamma.toml"), "--points", "3", "--out", "s"]);
    let layout = |f: &str| pantoscope::render::read_layout(&std::fs::read(dir.path().join(f)).unwrap()).unwrap();
    let d = layout("d/criticality.png");
    assert_eq!(d.axis_labels[0], "μ [-]", "{:?}", d.axis_labels);
    assert!(d.axis_labels[1].starts_with("largest gap [mm]"), "{:?}", d.axis_labels);
    let legend: Vec<&str> = d.texts.iter().map(|t| t.text.as_str()).collect();
    assert!(legend.iter().any(|t| t.starts_with("ramp up")) && legend.iter().any(|t| t.starts_with("ramp down")));
    assert!(legend.iter().any(|t| t.starts_with("soft below 10 %")), "{legend:?}");
    let s = layout("s/criticality.png");
    assert_eq!(s.axis_labels[0], "μ [-]", "{:?}", s.axis_labels);
    assert_eq!(s.axis_labels[1], "γ [-]", "{:?}", s.axis_labels);
}

fn kb_boundary(m: &pantoscope::Model) -> f64 {
    pantoscope::boundary(m, pantoscope::Side::Kb, pantoscope::BoundaryOptions { tolerance: 1e-8, ..Default::default() })
        .unwrap()
        .mu()
        .unwrap()
}

#[test]
fn the_adaptive_ramp_finds_the_band_a_narrow_ramp_misses() {
    use pantoscope::trigger::criticality::{ramp, Onset, RampOptions};
    // gamma = 0.3 (issue 31): soft with the +-15 % ramp, hysteretic once a wider ramp reaches
    // the collisional branch that appears far past mu_b.
    let m = pantoscope::load_preset("frame-flutter").unwrap().with("gamma", 0.3).unwrap();
    let mu_b = kb_boundary(&m);
    let narrow = ramp(&m, mu_b, &RampOptions { adapt: false, ..Default::default() }).unwrap();
    assert_eq!(narrow.onset, Onset::Soft, "{:?}", narrow.extinction_mu);
    let c = ramp(&m, mu_b, &RampOptions::default()).unwrap();
    assert_eq!(c.onset, Onset::Subcritical, "{:?}", c.widths_tried);
    assert!(c.width > 0.15 && c.widths_tried.len() == 4, "{:?}", c.widths_tried);
    let e = c.extinction_mu.unwrap();
    assert!(e > mu_b + 0.03 && e < -1.55, "extinction {e} against mu_b {mu_b}");
    assert!(!c.beyond_ramp);
    // The same step in mu at every width.
    assert!((c.step_mu - narrow.step_mu).abs() < 1e-12);
    // The reference stays soft however wide the ramp.
    let r = pantoscope::load_preset("frame-flutter").unwrap();
    let c = ramp(&r, kb_boundary(&r), &RampOptions::default()).unwrap();
    assert!(c.widths_tried.iter().all(|w| w.onset == Onset::Soft), "{:?}", c.widths_tried);
}

#[test]
fn lifetimes_give_a_sustained_limit_that_holds_when_the_step_is_halved() {
    use pantoscope::trigger::criticality::{ramp, RampOptions};
    use pantoscope::trigger::lifetime::LifetimeOptions;
    // gamma = 0.2: near its extinction the collisional cycle is a chaotic transient; 8 starts
    // on the attractor held 20 s at each mu of the way down give the limit where all survive.
    let m = pantoscope::load_preset("frame-flutter").unwrap().with("gamma", 0.2).unwrap();
    let mu_b = kb_boundary(&m);
    let lo = LifetimeOptions { starts: 8, hold_s: 20.0, ..Default::default() };
    let c = ramp(&m, mu_b, &RampOptions { adapt: false, lifetimes: Some(lo), ..Default::default() }).unwrap();
    let b = c.band.as_ref().expect("a band where the ramp found a cycle on the way down");
    assert_eq!(b.scans.len(), 2);
    assert_eq!(b.scans[1].0, 1e-4);
    let lim = b.sustained_limit.unwrap();
    assert!(lim > mu_b + 0.1 && lim < -2.3, "sustained limit {lim} against mu_b {mu_b}");
    assert!(b.dt_change.unwrap().abs() <= 2.0 * c.step_mu + 1e-12, "{:?}", b.dt_change);
    for (_, scan) in &b.scans {
        // Every mu from the top down to the limit sustains all starts; past it, some die.
        let past = scan.points.iter().find(|p| !p.sustained()).unwrap();
        assert!(past.survived < 8 && past.median_s <= 20.0);
        let curve: Vec<f64> = (0..=20).map(|t| past.surviving_at(t as f64)).collect();
        assert!(curve.windows(2).all(|w| w[1] <= w[0]), "a survival curve never rises: {curve:?}");
    }
}

#[test]
fn the_reference_collisional_branch_is_followed_by_shooting_down_to_the_boundary() {
    use pantoscope::trigger::orbit::{continue_branch, periodic_orbit, OrbitOptions, TRIVIAL_MULTIPLIER_TOLERANCE};
    // The reference model's collisional cycle near mu = -0.9 (checked there: periodic at 10.08
    // Hz, contact-loss fraction 0.446, largest gap 1.30 mm) as a periodic orbit, then followed to
    // the boundary: a soft branch, its gap shrinking to nothing at mu_b = -0.698.
    let m = pantoscope::load_preset("frame-flutter").unwrap();
    let opts = OrbitOptions::default();
    let o = periodic_orbit(&m, -0.85, None, &opts).unwrap();
    assert!((o.frequency_hz - 10.0).abs() < 0.15, "{o:?}");
    assert!(o.stable && o.largest_multiplier < 1.0, "{o:?}");
    let t = o.trivial_multiplier;
    assert!(((t.0 - 1.0).powi(2) + t.1 * t.1).sqrt() <= TRIVIAL_MULTIPLIER_TOLERANCE, "{t:?}");
    let b = continue_branch(&m, -0.85, -0.70, 15, &opts).unwrap();
    assert!(b.ended.is_none(), "{:?}", b.ended);
    assert_eq!(b.orbits.len(), 16);
    assert!(b.orbits.iter().all(|o| o.stable && (o.frequency_hz - 10.0).abs() < 0.2), "{:?}", b.orbits);
    let gaps: Vec<f64> = b.orbits.iter().map(|o| o.largest_gap_m).collect();
    assert!(gaps.windows(2).all(|w| w[1] < w[0]), "the gap shrinks toward mu_b: {gaps:?}");
    assert!(gaps[0] > 0.8e-3 && *gaps.last().unwrap() < 0.05e-3, "{gaps:?}");
}
