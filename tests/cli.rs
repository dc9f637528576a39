//! End-to-end: the binary in a temporary directory, its outputs and its error texts.

use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pantoscope"))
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
    let out = bin().args(["modes", "--preset", "p.toml"]).current_dir(dir.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        e.trim(),
        "error: p.toml:5: [parameters] m_kg = -1 is not valid: expected a finite number > 0 (kg; mass)"
    );
    let out = bin()
        .args(["boundary", "--preset", "frame-flutter", "--set", "gamma=0"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--set gamma=0: gamma = 0 is out of range"));
    let out = bin()
        .args(["track", "--preset", "frame-flutter", "--param", "zeta", "--from", "0", "--to", "1", "--out", "o"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(!dir.path().join("o").exists(), "a failed run leaves no output directory");
}
