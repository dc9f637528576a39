//! End-to-end: the binary in a temporary directory, its outputs and its error texts.

use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pantoscope"))
}

/// Run the binary in `cwd` (the output is returned whatever the exit status).
fn run_in(cwd: &Path, args: &[&str]) -> std::process::Output {
    bin().args(args).current_dir(cwd).output().unwrap()
}

fn run_ok(args: &[&str], cwd: &Path) -> String {
    let out = bin().args(args).current_dir(cwd).output().unwrap();
    assert!(out.status.success(), "{args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn modes_json_reports_the_unstable_mode() {
    let dir = tempfile::tempdir().unwrap();
    let s = run_ok(&["modes", "--preset", "frame-flutter", "--set", "mu=-0.9", "--json"], dir.path());
    let v: serde_json::Value = serde_json::from_str(&s).unwrap();
    assert_eq!(v["stable"], false);
    let g = v["max_growth_rate_per_s"].as_f64().unwrap();
    assert!((g - 4.92).abs() < 0.02, "{g}");
    assert_eq!(v["provenance"]["preset"], "presets/frame-flutter.toml");
    assert_eq!(v["modes"].as_array().unwrap().len(), 7);
    let table = run_ok(&["modes", "--preset", "frame-flutter"], dir.path());
    assert!(table.contains("k_w (frame) 53%"), "{table}");
    assert!(table.contains("stable: Re(lambda)max = -4.0406 1/s"), "{table}");
}

#[test]
fn boundary_both_sides() {
    let dir = tempfile::tempdir().unwrap();
    let s = run_ok(&["boundary", "--preset", "frame-flutter", "--json"], dir.path());
    let v: serde_json::Value = serde_json::from_str(&s).unwrap();
    let sides = v["sides"].as_array().unwrap();
    assert_eq!(sides[0]["side"], "kb");
    assert_eq!(sides[0]["status"], "boundary");
    assert!((sides[0]["mu"].as_f64().unwrap() + 0.698).abs() < 0.01);
    assert_eq!(sides[1]["status"], "stable_to");
    let t = run_ok(&["boundary", "--preset", "frame-flutter", "--side", "kb", "--set", "gamma=0.5"], dir.path());
    assert!(t.contains("unstable beyond mu = -1.08"), "{t}");
}

#[test]
fn frf_and_track_write_their_files() {
    let dir = tempfile::tempdir().unwrap();
    let s = run_ok(&["frf", "--preset", "frame-flutter", "--out", "out/f"], dir.path());
    assert!(s.contains("free:       2.42, 11.07, 23.40, 27.82"), "{s}");
    let csv = std::fs::read_to_string(dir.path().join("out/f/frf.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4001);
    assert!(csv.starts_with("frequency_hz,free_accelerance_m_per_s2_per_n,"));
    let img = image::open(dir.path().join("out/f/frf.png")).unwrap();
    assert_eq!((img.width(), img.height()), (1000, 900));

    run_ok(
        &["track", "--preset", "frame-flutter", "--from", "-1.2", "--to", "1.2", "--steps", "120", "--out", "out/t"],
        dir.path(),
    );
    let csv = std::fs::read_to_string(dir.path().join("out/t/track.csv")).unwrap();
    assert!(csv.lines().count() > 121 * 7 - 1, "all modes at every step");
    assert!(csv.contains(",unstable") && csv.contains(",partner"));
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/t/track.json")).unwrap()).unwrap();
    assert!(meta["coupling_pair"].is_array());
    assert_eq!(meta["provenance"]["pantoscope_version"], env!("CARGO_PKG_VERSION"));
    // Pixel check: the destabilised track is drawn in red somewhere in the top panel.
    let img = image::open(dir.path().join("out/t/track.png")).unwrap().to_rgb8();
    let red = img.enumerate_pixels().filter(|(_, y, p)| *y < 450 && p.0 == [200, 30, 30]).count();
    assert!(red > 200, "red coupling track pixels: {red}");
    let deterministic = std::fs::read(dir.path().join("out/t/track.csv")).unwrap();
    run_ok(
        &["track", "--preset", "frame-flutter", "--from", "-1.2", "--to", "1.2", "--steps", "120", "--out", "out/t"],
        dir.path(),
    );
    assert_eq!(deterministic, std::fs::read(dir.path().join("out/t/track.csv")).unwrap(), "same inputs, same bytes");
}

#[test]
fn bad_input_exits_2_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("p.toml"),
        "[model]\nname = \"x\"\nkind = \"single-mass\"\n[parameters]\nm_kg = -1\n",
    )
    .unwrap();
    let out = run_in(dir.path(), &["modes", "--preset", "p.toml"]);
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        e.trim(),
        "error: p.toml:5: [parameters] m_kg = -1 is not valid: expected a finite number > 0 (kg; mass)"
    );
    let out = run_in(dir.path(), &["boundary", "--preset", "frame-flutter", "--set", "gamma=0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--set gamma=0: gamma = 0 is out of range"));
    let out = run_in(
        dir.path(),
        &["track", "--preset", "frame-flutter", "--param", "zeta", "--from", "0", "--to", "1", "--out", "o"],
    );
    assert_eq!(out.status.code(), Some(2));
    let out = run_in(
        dir.path(),
        &[
            "scan",
            "--preset",
            "frame-flutter",
            "--from",
            "-1",
            "--to",
            "0",
            "--count",
            "2",
            "--t",
            "600",
            "--dt",
            "1e-6",
            "--out",
            "o",
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("at most 16777216 steps"), "{e}");
    assert!(!dir.path().join("o").exists(), "a failed run leaves no output directory");
}

#[test]
fn simulate_writes_history_and_outcome() {
    let dir = tempfile::tempdir().unwrap();
    let s = run_ok(
        &["simulate", "--preset", "frame-flutter", "--set", "mu=-0.9", "--t", "6", "--out", "out/s"],
        dir.path(),
    );
    assert!(s.contains("class:                 collisional limit cycle"), "{s}");
    let csv = std::fs::read_to_string(dir.path().join("out/s/history.csv")).unwrap();
    assert_eq!(csv.lines().count(), 60001);
    assert!(csv.starts_with("t_s,contact_force_n,penetration_m,in_contact,"));
    assert!(csv.lines().skip(1).any(|l| l.split(',').nth(3) == Some("0")), "contact is lost somewhere");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/s/outcome.json")).unwrap()).unwrap();
    assert_eq!(meta["outcome"]["class"], "collisional_limit_cycle");
    let f = meta["outcome"]["frequency_hz"].as_f64().unwrap();
    assert!((9.5..10.5).contains(&f), "{f}");
    let img = image::open(dir.path().join("out/s/history.png")).unwrap();
    assert_eq!((img.width(), img.height()), (1200, 1200));
}

#[test]
fn scan_runs_on_the_cpu_backend_and_reports_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_in(
        dir.path(),
        &[
            "scan",
            "--preset",
            "frame-flutter",
            "--from",
            "-1.0",
            "--to",
            "0",
            "--count",
            "6",
            "--t",
            "3",
            "--backend",
            "cpu",
            "--json",
            "--out",
            "o",
        ],
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("integrating 6 variants on cpu"));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["provenance"]["precision"], "f32");
    let classes: Vec<&str> = v["outcomes"].as_array().unwrap().iter().map(|o| o["class"].as_str().unwrap()).collect();
    assert_eq!(classes.first(), Some(&"collisional_limit_cycle"));
    assert_eq!(classes.last(), Some(&"decays"));
    assert_eq!(std::fs::read_to_string(dir.path().join("o/scan.csv")).unwrap().lines().count(), 7);
}

#[test]
fn gpu_backend_without_a_hardware_adapter_fails_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args([
            "scan",
            "--preset",
            "frame-flutter",
            "--from",
            "-1",
            "--to",
            "0",
            "--count",
            "2",
            "--t",
            "0.5",
            "--backend",
            "gpu",
            "--out",
            "o",
        ])
        .env("XDG_RUNTIME_DIR", dir.path())
        .current_dir(dir.path())
        .output()
        .unwrap();
    if out.status.success() {
        // A hardware GPU is present: it must have been used and named.
        assert!(String::from_utf8_lossy(&out.stderr).contains("on gpu ("));
    } else {
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1));
        assert!(e.contains("no hardware GPU adapter found") || e.contains("no GPU adapter found"), "{e}");
        assert!(!dir.path().join("o/scan.csv").exists());
    }
    let out = run_in(
        dir.path(),
        &[
            "scan",
            "--preset",
            "frame-flutter",
            "--from",
            "-1",
            "--to",
            "0",
            "--count",
            "2",
            "--backend",
            "gpu",
            "--precision",
            "f64",
            "--out",
            "o",
        ],
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("the gpu backend computes in f32 only"));
}

#[test]
fn bench_measures_every_backend_in_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let s = run_ok(&["bench", "--variants", "16", "--steps", "200", "--json"], dir.path());
    let v: serde_json::Value = serde_json::from_str(&s).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert!(rows.len() >= 3, "scalar, cpu f32, cpu f64 at least: {rows:?}");
    assert_eq!(rows[0]["ratio_to_scalar_f64"].as_f64(), Some(1.0));
    assert!(rows.iter().all(|r| r["variant_steps_per_s"].as_f64().unwrap() > 0.0));
}

#[test]
fn rail_writes_its_run_and_statistics() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_ok(&["rail", "--preset", "rail-thesis-1dof", "--speed", "50", "--out", "r", "--json"], dir.path());
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let s = &v["statistics"];
    assert!(s["contact_loss_pct"].as_f64().unwrap() > 30.0);
    assert!(s["filtered"]["std_n"].as_f64().unwrap() > 50.0);
    assert_eq!(v["parameters"]["pantograph"]["parameters"]["speed_m_per_s"], 50.0);
    for f in ["rail.csv", "spectrum.csv", "rail.png", "spectrum.png", "rail.json"] {
        assert!(dir.path().join("r").join(f).exists(), "{f} missing");
    }
    let csv = std::fs::read_to_string(dir.path().join("r/rail.csv")).unwrap();
    assert!(csv.starts_with("t_s,x_m,contact_force_n,contact_force_20hz_n,"));
    let o = run_in(dir.path(), &["rail", "--preset", "rail-thesis-1dof", "--set", "span_m=-3", "--out", "bad"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--set span_m=-3: span_m = -3 is out of range: expected a number in [0.5, 100] (m)"), "{err}");
    assert!(!dir.path().join("bad").exists(), "no output on bad input");
}

#[test]
fn rail_atlas_and_compare_write_their_maps() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("s.toml"),
        "[atlas]\nname = \"s\"\npreset = \"rail-thesis-1dof\"\n\n[[axis]]\nparam = \"speed\"\nfrom = 10.0\nto = 40.0\ncount = 3\n\n[[axis]]\nparam = \"span_m\"\nfrom = 6.0\nto = 12.0\ncount = 2\n",
    )
    .unwrap();
    run_ok(&["atlas", "s.toml", "--out", "a", "--backend", "cpu", "--quiet"], dir.path());
    for f in
        ["atlas.csv", "atlas.json", "filtered_std.png", "contact_loss.png", "filtered_max.png", "uplift_at_support.png"]
    {
        assert!(dir.path().join("a").join(f).exists(), "{f} missing");
    }
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("a/atlas.json")).unwrap()).unwrap();
    assert_eq!(meta["sweep"]["kind"], "rigid-rail");
    assert!(meta["backend"].as_str().unwrap().starts_with("cpu"));
    let out = run_ok(
        &[
            "compare",
            "rail-thesis-1dof",
            "rail-winkler-1dof",
            "--sweep",
            "s.toml",
            "--out",
            "c",
            "--backend",
            "cpu",
            "--quiet",
        ],
        dir.path(),
    );
    assert!(out.contains("rail-winkler-1dof") && out.contains("contact lost in   0.0 % of cells"), "{out}");
    for f in ["compare.csv", "compare_std.png", "compare_difference.png", "compare.json"] {
        assert!(dir.path().join("c").join(f).exists(), "{f} missing");
    }
    // The same kind of atlas on the GPU backend (lavapipe here, with permission), short sections.
    std::fs::write(
        dir.path().join("g.toml"),
        "[atlas]\nname = \"g\"\npreset = \"rail-thesis-1dof\"\n\n[[axis]]\nparam = \"speed\"\nfrom = 30.0\nto = 40.0\ncount = 2\n\n[[axis]]\nparam = \"span_m\"\nfrom = 6.0\nto = 8.0\ncount = 2\n\n[fixed]\nn_spans = 3\nrun_in_spans = 1\nrun_out_spans = 1\nn_modes = 24\n",
    )
    .unwrap();
    let o = bin()
        .args(["atlas", "g.toml", "--out", "g", "--backend", "gpu", "--allow-software-gpu", "--quiet"])
        .env("XDG_RUNTIME_DIR", dir.path())
        .current_dir(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    if o.status.success() {
        let meta: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("g/atlas.json")).unwrap()).unwrap();
        assert!(meta["backend"].as_str().unwrap().starts_with("gpu"), "{meta}");
        assert_eq!(meta["non_finite_cells"], 0);
    } else {
        assert!(err.contains("no GPU adapter found"), "{err}");
    }
}
