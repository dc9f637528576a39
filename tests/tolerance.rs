//! Tolerances: P(unstable) against what is known exactly (a zero tolerance is the nominal
//! map; a one-parameter normal scatter across a known boundary is the normal CDF), Sobol
//! sampling and correlation, determinism across runs and shards, and spec errors.

use std::path::Path;

use pantoscope::atlas::spec::AnySweep;
use pantoscope::atlas::Shard;
use pantoscope::backend::cpu::CpuBackend;
use pantoscope::backend::{Backend, Precision};
use pantoscope::linear::{boundary, BoundaryOptions, Side};
use pantoscope::progress::Silent;
use pantoscope::tolerance::run::{design, sweep_cells};
use pantoscope::tolerance::sampling::{normals, phi};
use pantoscope::tolerance::spec::{parse, Nominal};

fn presets() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/presets"))
}

const SWEEP: &str = r#"
[atlas]
name = "small"
preset = "frame-flutter"
[[axis]]
param = "mu"
from = -1.0
to = -0.4
count = 7
[[axis]]
param = "gamma"
from = 0.5
to = 1.0
count = 3
[run]
t_s = 3.0
dt_s = 2e-4
"#;

fn with_sweep(tol: &str, sweep: &str) -> (tempfile::TempDir, pantoscope::tolerance::Tolerance) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("sweep.toml"), sweep).unwrap();
    let t = parse(tol, "tol.toml", Some(dir.path())).unwrap();
    (dir, t)
}

#[test]
fn a_zero_tolerance_reproduces_the_nominal_classes_exactly() {
    let text = r#"
[tolerance]
name = "zero"
sweep = "sweep.toml"
samples = 4
nonlinear = true
[[param]]
param = "ks"
dist = "normal"
percent = 0
[[param]]
param = "mu"
dist = "uniform"
half_width = 0
"#;
    let (dir, tol) = with_sweep(text, SWEEP);
    let Nominal::Sweep(sweep) = &tol.nominal else { panic!() };
    let cpu = CpuBackend::new(Precision::F32);
    let cells = sweep_cells(sweep, &tol, Some(&cpu as &dyn Backend), Shard::WHOLE, &Silent).unwrap();
    // The atlas of the same sweep, on the same backend.
    let AnySweep::Friction(s) = pantoscope::load_sweep(&dir.path().join("sweep.toml")).unwrap() else { panic!() };
    let (atlas, _) = pantoscope::atlas::friction::run(&s, Some(&cpu as &dyn Backend), Shard::WHOLE, |_, _| {}).unwrap();
    let mut unstable_seen = (false, false);
    for (c, a) in cells.iter().zip(&atlas) {
        assert_eq!(c.cell, a.cell);
        let e = &c.estimate;
        assert_eq!(e.nominal_re_max, a.linear_re, "cell {}", c.cell);
        let lin_unstable = a.linear_re > 0.0;
        assert_eq!(e.linear.p, if lin_unstable { 1.0 } else { 0.0 }, "cell {}: {e:?}", c.cell);
        let class = a.outcome.unwrap().class;
        let n = e.nonlinear.unwrap();
        assert_eq!(n.p, if class.is_unstable() { 1.0 } else { 0.0 }, "cell {}: {class:?} vs {n:?}", c.cell);
        unstable_seen.0 |= lin_unstable;
        unstable_seen.1 |= !lin_unstable;
    }
    assert!(unstable_seen.0 && unstable_seen.1, "the sweep crosses the boundary");
}

#[test]
fn one_parameter_scatter_across_a_known_boundary_is_the_normal_cdf() {
    let model = pantoscope::load_preset("frame-flutter").unwrap();
    let mu_b =
        boundary(&model, Side::Kb, BoundaryOptions { tolerance: 1e-8, ..Default::default() }).unwrap().mu().unwrap();
    let (mu0, sigma) = (-0.62, 0.08);
    let text = format!(
        "[tolerance]\nname = \"one\"\ndesign = \"frame-flutter:mu={mu0}\"\nsamples = 4096\n[[param]]\nparam = \"mu\"\ndist = \"normal\"\nsigma = {sigma}\n"
    );
    let tol = parse(&text, "one.toml", None).unwrap();
    let Nominal::Design { model, .. } = &tol.nominal else { panic!() };
    let (_, e) = design(model, &tol, None).unwrap();
    // Knuckle-backward: unstable below mu_b (negative); the knuckle-forward side is stable
    // far beyond mu0 + 5 sigma.
    let expected = phi((mu_b - mu0) / sigma);
    assert!(e.linear.p_lo <= expected && expected <= e.linear.p_hi, "{expected} outside {e:?}");
    assert!((e.linear.p - expected).abs() < 0.005, "P = {} vs Phi = {expected} (mu_b = {mu_b})", e.linear.p);
    assert_eq!(e.linear.failed, 0);
}

#[test]
fn units_follow_the_stated_correlation_and_spreads() {
    let text = r#"
[tolerance]
name = "corr"
design = "frame-flutter"
samples = 4096
[[param]]
param = "ks"
dist = "normal"
percent = 10
[[param]]
param = "kw"
dist = "lognormal"
sigma_ln = 0.2
[[correlation]]
params = ["ks", "kw"]
rho = 0.6
"#;
    let tol = parse(text, "corr.toml", None).unwrap();
    let z = normals(&tol);
    let n = z.len() as f64;
    let mean = |k: usize| z.iter().map(|r| r[k]).sum::<f64>() / n;
    let (m0, m1) = (mean(0), mean(1));
    let cov = |a: usize, b: usize, ma: f64, mb: f64| z.iter().map(|r| (r[a] - ma) * (r[b] - mb)).sum::<f64>() / n;
    let rho = cov(0, 1, m0, m1) / (cov(0, 0, m0, m0) * cov(1, 1, m1, m1)).sqrt();
    assert!(m0.abs() < 0.01 && m1.abs() < 0.01, "{m0} {m1}");
    assert!((rho - 0.6).abs() < 0.02, "rho {rho}");
    assert!((cov(0, 0, m0, m0).sqrt() - 1.0).abs() < 0.02);
    // Spreads: ks has a 10 % sigma about 5e5; kw's median is its nominal 9e4.
    let Nominal::Design { model, .. } = &tol.nominal else { panic!() };
    let units = pantoscope::tolerance::run::unit_models(model, &tol, &z);
    let ks: Vec<f64> = units.iter().map(|u| u.0[0]).collect();
    let ks_sd = (ks.iter().map(|v| (v - 5e5).powi(2)).sum::<f64>() / n).sqrt();
    assert!((ks_sd / 5e4 - 1.0).abs() < 0.03, "{ks_sd}");
    let mut kw: Vec<f64> = units.iter().map(|u| u.0[1]).collect();
    kw.sort_by(f64::total_cmp);
    assert!((kw[kw.len() / 2] / 9e4 - 1.0).abs() < 0.01, "median {}", kw[kw.len() / 2]);
}

#[test]
fn maps_are_deterministic_across_runs_and_shards() {
    let text = r#"
[tolerance]
name = "shards"
sweep = "sweep.toml"
samples = 64
seed = 9
[[param]]
param = "ks"
dist = "normal"
percent = 5
[[param]]
param = "mu"
dist = "normal"
sigma = 0.05
"#;
    let (_dir, tol) = with_sweep(text, SWEEP);
    let Nominal::Sweep(sweep) = &tol.nominal else { panic!() };
    let whole = sweep_cells(sweep, &tol, None, Shard::WHOLE, &Silent).unwrap();
    let csv = |c: &[pantoscope::tolerance::run::CellEstimate]| pantoscope::tolerance::run::csv(sweep, c, false);
    let text_whole = csv(&whole).as_str().to_string();
    assert_eq!(text_whole, csv(&sweep_cells(sweep, &tol, None, Shard::WHOLE, &Silent).unwrap()).as_str());
    let mut joined = Vec::new();
    for i in 0..3 {
        joined.extend(sweep_cells(sweep, &tol, None, Shard { index: i, count: 3 }, &Silent).unwrap());
    }
    assert_eq!(text_whole, csv(&joined).as_str());
    // And P is a real estimate here: between 0 and 1 somewhere near the boundary.
    assert!(whole.iter().any(|c| c.estimate.linear.p > 0.05 && c.estimate.linear.p < 0.95));
}

#[test]
fn bundled_examples_parse_and_bad_specs_name_the_line() {
    for f in ["tolerance-mu-gamma.toml", "tolerance-design.toml"] {
        pantoscope::tolerance::load(&presets().join(f)).unwrap();
    }
    let bad = |body: &str| {
        parse(&format!("[tolerance]\nname = \"b\"\ndesign = \"frame-flutter\"\n{body}"), "bad.toml", None)
            .unwrap_err()
            .to_string()
    };
    let e = bad("[[param]]\nparam = \"spam\"\ndist = \"normal\"\nsigma = 1\n");
    assert!(e.contains("bad.toml:5") && e.contains("spam"), "{e}");
    let e = bad("[[param]]\nparam = \"ks\"\ndist = \"gauss\"\nsigma = 1\n");
    assert!(e.contains("bad.toml:6") && e.contains("gauss") && e.contains("normal"), "{e}");
    let e = bad("[[param]]\nparam = \"ks\"\ndist = \"normal\"\nsigma = 1\npercent = 2\n");
    assert!(e.contains("exactly one spread"), "{e}");
    let e = bad("[[param]]\nparam = \"ks\"\ndist = \"uniform\"\nsigma = 1\n");
    assert!(e.contains("half_width"), "{e}");
    let e = bad("[[param]]\nparam = \"ks\"\ndist = \"normal\"\nsigma = -1\n");
    assert!(e.contains("sigma = -1"), "{e}");
    let e = bad("[[param]]\nparam = \"mu\"\ndist = \"lognormal\"\nsigma_ln = 0.1\n");
    assert!(e.contains("positive nominal"), "{e}");
    let three = "[[param]]\nparam = \"ks\"\ndist = \"normal\"\npercent = 1\n[[param]]\nparam = \"kw\"\ndist = \"normal\"\npercent = 1\n[[param]]\nparam = \"gamma\"\ndist = \"normal\"\npercent = 1\n";
    let e = bad(&format!(
        "{three}[[correlation]]\nparams = [\"ks\", \"kw\"]\nrho = 0.9\n[[correlation]]\nparams = [\"ks\", \"gamma\"]\nrho = 0.9\n[[correlation]]\nparams = [\"kw\", \"gamma\"]\nrho = -0.9\n"
    ));
    assert!(e.contains("not positive definite"), "{e}");
    let e = bad(&format!("{three}[[correlation]]\nparams = [\"ks\", \"mu\"]\nrho = 0.5\n"));
    assert!(e.contains("\"mu\" is not a toleranced"), "{e}");
    let e =
        parse("[tolerance]\nname = \"b\"\n[[param]]\nparam = \"ks\"\ndist = \"normal\"\nsigma = 1\n", "x.toml", None)
            .unwrap_err()
            .to_string();
    assert!(e.contains("exactly one of `design`"), "{e}");
    // The scrambled Sobol sequence repeats its points beyond 2^16: more units are refused.
    let e = parse(
        "[tolerance]\nname = \"b\"\ndesign = \"frame-flutter\"\nsamples = 70000\n[[param]]\nparam = \"ks\"\ndist = \"normal\"\npercent = 1\n",
        "big.toml",
        None,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("big.toml:4") && e.contains("1..=65536"), "{e}");
}

#[test]
fn the_cli_writes_maps_rankings_and_compare_columns() {
    let bin = env!("CARGO_BIN_EXE_pantoscope");
    let dir = tempfile::tempdir().unwrap();
    let run =
        |args: &[&str]| std::process::Command::new(bin).args(args).env("XDG_RUNTIME_DIR", dir.path()).output().unwrap();
    let design = presets().join("tolerance-design.toml");
    let out = dir.path().join("cmp");
    let o = run(&[
        "compare",
        "frame-flutter",
        "frame-flutter:ks=1e7",
        "--sweep",
        presets().join("atlas-mu-a.toml").to_str().unwrap(),
        "--linear-only",
        "--tolerance",
        design.to_str().unwrap(),
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("compare.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines[0].ends_with(",p_unstable,p_unstable_lo,p_unstable_hi,unstable_units,valid_units"), "{}", lines[0]);
    let p = |l: &str| l.split(',').nth(4).unwrap().parse::<f64>().unwrap();
    // The stiffer main shaft moves the boundary away from mu = -0.62: fewer units flutter.
    assert!(p(lines[1]) > 0.05 && p(lines[2]) < p(lines[1]) / 10.0, "{csv}");

    let out = dir.path().join("sens");
    let o = run(&["sensitivity", design.to_str().unwrap(), "--bootstrap", "50", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = std::fs::read_to_string(out.join("sensitivity.csv")).unwrap();
    // At mu = -0.62 the friction scatter dominates the growth rate's variance.
    assert!(s.lines().nth(1).unwrap().starts_with("1,mu,"), "{s}");
    assert!(out.join("sensitivity.png").exists());

    // A bad spec is an input error (exit 2) that names the file and line, and leaves no output.
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[tolerance]\nname = \"b\"\ndesign = \"frame-flutter\"\n[[param]]\nparam = \"ks\"\ndist = \"normal\"\nsigma = -3\n").unwrap();
    let out = dir.path().join("bad-out");
    let o = run(&["tolerance", bad.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("bad.toml:7") && e.contains("sigma = -3"), "{e}");
    assert!(!out.exists());
}

#[test]
fn probability_maps_name_their_5_50_95_percent_contours() {
    // On a 0-1 colour scale 5 % reads as 0: the contours are drawn and named on the figure.
    let dir = tempfile::tempdir().unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_pantoscope"))
        .args(["tolerance", &format!("{root}/presets/tolerance-mu-gamma.toml"), "--out", "t", "--quiet"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let layout =
        pantoscope::render::read_layout(&std::fs::read(dir.path().join("t/probability.png")).unwrap()).unwrap();
    let texts: Vec<&str> = layout.texts.iter().map(|t| t.text.as_str()).collect();
    for want in ["P = 5 %", "P = 50 %", "P = 95 %", "P(unstable) = 5 / 50 / 95 % contours"] {
        assert!(texts.contains(&want), "{want} missing: {texts:?}");
    }
}

/// The bundled design's tolerances around `design` (a design string).
fn tail_spec(design: &str, samples: u32) -> pantoscope::tolerance::Tolerance {
    let text = std::fs::read_to_string(presets().join("tolerance-design.toml"))
        .unwrap()
        .replace("design = \"frame-flutter:mu=-0.62\"", &format!("design = \"{design}\""))
        .replace("samples = 1024", &format!("samples = {samples}"));
    parse(&text, "t.toml", Some(presets())).unwrap()
}

/// FORM, SORM and importance sampling against plain sampling where plain sampling reaches
/// (P ~ 0.1 with 16384 units, ~8e-3 with 65536), and the stiff-shaft design's tail (k_s = 1e7:
/// plain Latin-hypercube sampling of 1,048,576 units found 141 unstable, P = 1.345e-4
/// [1.140e-4, 1.586e-4]) within +-20 % from a few thousand analyses.
#[test]
fn tail_probabilities_agree_with_plain_sampling_and_reach_the_stiff_shaft_tail() {
    use pantoscope::tolerance::tail::{estimate, TailOptions};
    for (d, n) in [("frame-flutter:mu=-0.62", 16384), ("frame-flutter:mu=-0.55", 65536)] {
        let tol = tail_spec(d, n);
        let Nominal::Design { model, .. } = &tol.nominal else { unreachable!() };
        let (_, mc) = design(model, &tol, None).unwrap();
        let t = estimate(&tol, &TailOptions::default()).unwrap();
        let sd_mc = (mc.linear.p * (1.0 - mc.linear.p) / n as f64).sqrt();
        let s = &t.sampled;
        let gap = (s.p - mc.linear.p).abs();
        assert!(gap <= 1.96 * (s.sd * s.sd + sd_mc * sd_mc).sqrt(), "{d}: sampled {} vs plain {}", s.p, mc.linear.p);
        assert!((t.form.p / mc.linear.p - 1.0).abs() < 0.2, "{d}: FORM {} vs plain {}", t.form.p, mc.linear.p);
        assert!((t.sorm.p / mc.linear.p - 1.0).abs() < 0.2, "{d}: SORM {} vs plain {}", t.sorm.p, mc.linear.p);
        assert!(t.form.converged && t.form.residual < 1e-4);
    }
    let tol = tail_spec("frame-flutter:mu=-0.62,ks_n_per_m=1e7", 1024);
    let t = estimate(&tol, &TailOptions::default()).unwrap();
    let s = &t.sampled;
    let reference = 1.345e-4;
    assert!((s.p / reference - 1.0).abs() < 0.2, "P = {} against {reference}", s.p);
    assert!(s.precise && (s.p_hi - s.p_lo) / 2.0 <= 0.2 * s.p, "[{}, {}]", s.p_lo, s.p_hi);
    let e = t.evaluations;
    assert!(e.form + e.sorm + e.sampling <= 5000, "{e:?}");
    // The most likely failure: a soft wire-side support k_w with friction toward the boundary.
    let names: Vec<&str> = t.form.point.iter().take(2).map(|p| p.param.as_str()).collect();
    assert!(names.contains(&"kw_n_per_m") && names.contains(&"mu"), "{:?}", t.form.point);
    assert!(t.form.point.iter().take(2).all(|p| p.z < -1.5), "{:?}", t.form.point);
}

#[test]
fn tail_runs_write_their_set_and_refuse_what_they_cannot_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    let cmd = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_pantoscope")).args(args).current_dir(p).output().unwrap()
    };
    let design = presets().join("tolerance-design.toml");
    let design = design.to_str().unwrap();
    let o = cmd(&["tolerance", design, "--tail", "--out", "t"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    for needle in [
        "FORM: beta = ",
        "SORM (Breitung",
        "importance sampling at the design point: P = ",
        "most likely failure: mu = ",
    ] {
        assert!(out.contains(needle), "`{needle}` not in {out}");
    }
    for f in ["tail.json", "design_point.csv", "index.html"] {
        assert!(p.join("t").join(f).exists(), "{f}");
    }
    let unstable = p.join("u.toml");
    std::fs::write(&unstable, std::fs::read_to_string(design).unwrap().replace("mu=-0.62", "mu=-0.9")).unwrap();
    for (args, needle) in [
        (vec!["tolerance", unstable.to_str().unwrap(), "--tail", "--out", "x"], "is not stable"),
        (vec!["tolerance", design, "--tail", "--tail-samples", "5", "--out", "x"], "--tail-samples 5"),
        (vec!["tolerance", design, "--tail", "--tail-precision", "0", "--out", "x"], "--tail-precision 0"),
        (vec!["tolerance", design, "--tail", "--samples", "64", "--out", "x"], "no --shard or --samples"),
    ] {
        let o = cmd(&args);
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.contains(needle), "{args:?}: `{needle}` not in {e}");
        assert!(!p.join("x").exists());
    }
    let sweep = presets().join("tolerance-mu-gamma.toml");
    let o = cmd(&["tolerance", sweep.to_str().unwrap(), "--tail", "--out", "x"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("the spec names a sweep"));
}
