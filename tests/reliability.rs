//! Every bad, edge or load input the outside check of issue 12 found accepted silently, wrong,
//! hanging, panicking or leaving partial outputs, as a test of the binary (or the library):
//! each must now end with a clear error (exit 2, the input named), or give the right result,
//! and leave no output set behind when it fails.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_pantoscope"));
    c.env("XDG_RUNTIME_DIR", std::env::temp_dir());
    c
}

fn run(cwd: &Path, args: &[&str]) -> Output {
    bin().args(args).current_dir(cwd).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit 2 with a message containing every `needle`, and no `out` folder left behind.
#[track_caller]
fn refused(cwd: &Path, args: &[&str], needles: &[&str]) -> String {
    let o = run(cwd, args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: expected exit 2, got {:?}: {e}", o.status.code());
    for n in needles {
        assert!(e.contains(n), "{args:?}: message lacks `{n}`: {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
    if let Some(i) = args.iter().position(|a| *a == "--out") {
        assert!(!cwd.join(args[i + 1]).exists(), "{args:?}: a failed run left {}", args[i + 1]);
    }
    assert!(no_partials(cwd), "a failed run left a partial folder in {}", cwd.display());
    e
}

/// Success; its stderr.
#[track_caller]
fn ok_stderr(cwd: &Path, args: &[&str]) -> String {
    let o = run(cwd, args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    stderr(&o)
}

#[track_caller]
fn ok(cwd: &Path, args: &[&str]) -> String {
    let o = run(cwd, args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn no_partials(dir: &Path) -> bool {
    std::fs::read_dir(dir).unwrap().flatten().all(|e| !e.file_name().to_string_lossy().contains(".partial-"))
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    if let Some(parent) = p.parent() {
        std::fs::create_dir_all(parent).unwrap();
    }
    std::fs::write(&p, text).unwrap();
    p
}

fn spec(axes: &str, run: &str) -> String {
    format!("[atlas]\nname = \"t\"\npreset = \"frame-flutter\"\n{axes}\n{run}\n")
}

const MU_A: &str = "[[axis]]\nparam = \"mu\"\nfrom = -1.0\nto = 0.2\ncount = 4\n[[axis]]\nparam = \"a_mm\"\nfrom = -10\nto = 10\ncount = 2\n";

// 1. A class only with evidence.

#[test]
fn runs_too_short_to_classify_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    refused(
        p,
        &["simulate", "--preset", "frame-flutter", "--set", "mu=-1.2", "--t", "0.3", "--out", "o"],
        &["0.5 s <= t"],
    );
    refused(
        p,
        &[
            "scan",
            "--preset",
            "frame-flutter",
            "--from",
            "-1",
            "--to",
            "0",
            "--count",
            "3",
            "--t",
            "0.2",
            "--backend",
            "cpu",
            "--out",
            "o",
        ],
        &["--t/--dt"],
    );
    write(p, "short.toml", &spec(MU_A, "[run]\nt_s = 0.3\ndt_s = 2e-4\n"));
    refused(p, &["atlas", "short.toml", "--backend", "cpu", "--out", "o"], &["short.toml", "[run]", "0.5 s"]);
    // The shortest admitted run classifies the KB flutter (Re 9.2 1/s) as unstable.
    let s = ok(p, &["simulate", "--preset", "frame-flutter", "--set", "mu=-1.2", "--t", "0.5", "--out", "o"]);
    assert!(s.contains("class:                 grows") || s.contains("collisional"), "{s}");
}

#[test]
fn a_run_too_short_to_judge_is_undecided_never_stable() {
    use pantoscope::sim::{classify, Batch, Class, RunConfig};
    let sys = pantoscope::load_preset("frame-flutter").unwrap().with("mu", -1.2).unwrap().system().unwrap();
    let cfg = RunConfig::new(0.3, 1e-4);
    let batch = Batch::from_systems(&[sys], &cfg).unwrap();
    use pantoscope::Backend;
    let acc = pantoscope::backend::cpu::CpuBackend::new(pantoscope::Precision::F64).run(&batch, &cfg).unwrap();
    assert_eq!(classify(&acc[0], &cfg).class, Class::Undecided);
}

#[test]
fn statistics_need_their_evidence() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    refused(p, &["rail", "--preset", "rail-thesis-1dof", "--speed", "400000", "--out", "o"], &["samples", "20 Hz"]);
    // mu-estimate with no normal force.
    ok(p, &["simulate", "--preset", "frame-flutter", "--set", "mu=-0.9", "--t", "1", "--out", "h"]);
    let text = std::fs::read_to_string(p.join("h/history.csv")).unwrap();
    let cols: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let fz = cols.iter().position(|c| *c == "joint_fz_n").unwrap();
    let zeroed: String = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let mut f: Vec<String> = l.split(',').map(String::from).collect();
            if i > 0 {
                f[fz] = "0".into();
            }
            f.join(",") + "\n"
        })
        .collect();
    write(p, "zero.csv", &zeroed);
    refused(p, &["mu-estimate", "--history", "zero.csv"], &["zero.csv", "no normal force"]);
}

#[test]
fn a_design_none_of_whose_cells_ran_has_no_statistic() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let s = ok(
        p,
        &[
            "compare",
            "rail-thesis-1dof",
            "rail-thesis-1dof:alpha_n_per_m=1e12",
            "--sweep",
            &format!("{}/presets/atlas-rail-speed-span.toml", env!("CARGO_MANIFEST_DIR")),
            "--backend",
            "cpu",
            "--out",
            "c",
            "--quiet",
        ],
    );
    assert!(s.contains("alpha_n_per_m=1e12") && s.contains("no cell ran"), "{s}");
}

// 2. Admissibility before computing.

#[test]
fn steps_too_long_for_the_model_are_refused_before_computing() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    refused(
        p,
        &["simulate", "--preset", "frame-flutter", "--set", "rayleigh_a1_s=1e6", "--out", "o"],
        &["too long for the stiffest mode", "expected dt <="],
    );
    refused(
        p,
        &["simulate", "--preset", "frame-flutter", "--set", "alpha=1e11", "--out", "o"],
        &["too long for the stiffest mode"],
    );
    refused(
        p,
        &[
            "simulate",
            "--preset",
            "single-mass-thesis",
            "--set",
            "wire_amplitude_mm=1",
            "--set",
            "wire_wavelength_m=0.004",
            "--out",
            "o",
        ],
        &["wire profile", "steps a period"],
    );
    // An atlas cell the integrator cannot take fails with its reason; the others run.
    write(
        p,
        "stiff.toml",
        &spec(
            "[[axis]]\nparam = \"alpha_n_per_m\"\nfrom = 1e7\nto = 1e11\ncount = 2\nspacing = \"log\"\n",
            "[run]\nt_s = 0.5\ndt_s = 1e-4\n",
        ),
    );
    ok(p, &["atlas", "stiff.toml", "--backend", "cpu", "--out", "a", "--quiet"]);
    let csv = std::fs::read_to_string(p.join("a/atlas.csv")).unwrap();
    assert!(csv.lines().nth(1).unwrap().contains("decays"), "{csv}");
    assert!(csv.lines().nth(2).unwrap().contains("not integrated: dt = 0.0001 s is too long"), "{csv}");
}

#[test]
fn non_physical_values_are_refused_with_their_name() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let e = refused(
        p,
        &["modes", "--preset", "frame-flutter", "--set", "kh_n_per_m=1e308"],
        &["kh_n_per_m = 1e308", "magnitude"],
    );
    assert!(e.len() < 400, "no 300-digit numbers: {e}");
    refused(p, &["modes", "--preset", "frame-flutter", "--set", "mh_kg=1e-300"], &["mh_kg = 1e-300"]);
    refused(p, &["modes", "--preset", "frame-flutter", "--set", "mh_kg=1e308"], &["mh_kg = 1e308"]);
    refused(p, &["modes", "--preset", "frame-flutter", "--set", "alpha=1e15"], &["alpha_n_per_m = 1e15"]);
    refused(p, &["modes", "--preset", "frame-flutter", "--set", "speed=0", "--set", "mu=-0.5"], &["sliding speed > 0"]);
    write(
        p,
        "bad.toml",
        &std::fs::read_to_string(format!("{}/presets/frame-flutter.toml", env!("CARGO_MANIFEST_DIR")))
            .unwrap()
            .replace("ks_n_per_m = 5.0e5", "ks_n_per_m = 1e308"),
    );
    refused(p, &["modes", "--preset", "bad.toml"], &["bad.toml:", "ks_n_per_m = 1e308", "magnitude"]);
}

#[test]
fn boundary_with_a_tolerance_below_resolution_returns() {
    let d = tempfile::tempdir().unwrap();
    let t = Instant::now();
    refused(d.path(), &["boundary", "--preset", "frame-flutter", "--tol", "1e-17"], &["--tol 1e-17"]);
    assert!(t.elapsed() < Duration::from_secs(30));
    // The library never loops either.
    let opts = pantoscope::linear::BoundaryOptions { tolerance: 1e-300, ..Default::default() };
    let b =
        pantoscope::boundary(&pantoscope::load_preset("frame-flutter").unwrap(), pantoscope::Side::Kb, opts).unwrap();
    assert!((b.mu().unwrap() + 0.698).abs() < 1e-3);
}

#[test]
fn synth_noise_is_bounded_to_what_its_loader_reads() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    for n in ["1e308", "1000", "-1", "nan"] {
        refused(p, &["synth", "--preset", "frame-flutter", "--noise", n, "--seed", "1", "--out", "s"], &["--noise"]);
    }
    ok(p, &["synth", "--preset", "frame-flutter", "--noise", "10", "--seed", "1", "--out", "s"]);
    ok(p, &["replay", "--data", "s", "--out", "r"]);
}

// 3. Resource estimates.

#[test]
fn runs_beyond_the_machine_are_refused_with_the_estimate() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let big = spec(
        "[[axis]]\nparam = \"mu\"\nfrom = -1\nto = 1\ncount = 1000\n[[axis]]\nparam = \"a_mm\"\nfrom = -10\nto = 10\ncount = 1000\n[[axis]]\nparam = \"gamma\"\nfrom = 0.5\nto = 1.5\ncount = 50\n",
        "",
    );
    write(p, "big.toml", &big);
    refused(p, &["atlas", "big.toml", "--out", "o"], &["50000000 cells", "GiB", "--allow-large", "--shard"]);
    refused(p, &["frf", "--preset", "frame-flutter", "--points", "100000000", "--out", "o"], &["GiB", "--allow-large"]);
    refused(p, &["bench", "--variants", "100000000"], &["GiB", "--allow-large"]);
    // An atlas that fits says what it will take before it starts.
    write(p, "small.toml", &spec(MU_A, "[run]\nt_s = 0.5\ndt_s = 2e-4\n"));
    let o = run(p, &["atlas", "small.toml", "--backend", "cpu", "--out", "a"]);
    assert!(o.status.success());
    assert!(stderr(&o).contains("variant-steps"), "{}", stderr(&o));
}

#[test]
fn streamed_csv_has_the_bytes_of_the_in_memory_one() {
    use pantoscope::io::{Cell, Csv, CsvFile};
    let d = tempfile::tempdir().unwrap();
    let rows = [[Cell::F(0.1), Cell::I(3), Cell::S("a,b".into())], [Cell::F(1e-300), Cell::I(-1), Cell::S("x".into())]];
    let mut mem = Csv::new(&["x", "n", "s"]);
    let mut file = CsvFile::create(&d.path().join("f.csv"), &["x", "n", "s"]).unwrap();
    for r in &rows {
        mem.row(r);
        file.row(r).unwrap();
    }
    file.finish().unwrap();
    assert_eq!(std::fs::read_to_string(d.path().join("f.csv")).unwrap(), mem.as_str());
}

// 4. Output sets atomic per run.

#[test]
fn a_new_run_replaces_the_whole_output_set() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    write(p, "s.toml", &spec(MU_A, "[run]\nt_s = 0.5\ndt_s = 2e-4\n"));
    ok(p, &["atlas", "s.toml", "--backend", "cpu", "--out", "o", "--quiet"]);
    assert!(p.join("o/class.png").exists());
    write(p, "o/notes.txt", "mine");
    write(p, "o/.atlas.csv.tmp-999999999", "left by a dead run");
    write(p, ".o.partial-999999999/atlas.csv", "left by a killed run");
    ok(p, &["atlas", "s.toml", "--linear-only", "--out", "o", "--quiet"]);
    assert!(!p.join("o/class.png").exists(), "the old class.png went with the old set");
    assert!(p.join("o/linear.png").exists() && p.join("o/atlas.json").exists());
    assert_eq!(std::fs::read_to_string(p.join("o/notes.txt")).unwrap(), "mine", "files of the user's are kept");
    assert!(!p.join("o/.atlas.csv.tmp-999999999").exists(), "stale temp files are cleaned");
    assert!(!p.join(".o.partial-999999999").exists(), "stale partial folders are cleaned");
    let manifest = std::fs::read_to_string(p.join("o/.pantoscope-manifest.json")).unwrap();
    assert!(manifest.contains("atlas.csv") && !manifest.contains("notes.txt"), "{manifest}");
}

#[test]
fn a_smaller_replay_leaves_no_old_figure() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    ok(p, &["synth", "--preset", "frame-flutter", "--seed", "1", "--out", "s"]);
    ok(p, &["replay", "--data", "s", "--out", "r"]);
    assert!(p.join("r/frf-2.png").exists());
    // The same dataset with one FRF only.
    let toml = std::fs::read_to_string(p.join("s/dataset.toml")).unwrap();
    let one: String = toml
        .split("[[frf]]")
        .enumerate()
        .filter(|(i, _)| *i != 2 && *i != 3)
        .map(|(_, s)| s)
        .collect::<Vec<_>>()
        .join("[[frf]]");
    write(p, "s/dataset.toml", &one);
    ok(p, &["replay", "--data", "s", "--out", "r"]);
    assert!(!p.join("r/frf-2.png").exists() && !p.join("r/frf-1.png").exists());
    assert!(p.join("r/frf-0.png").exists());
}

#[test]
fn a_failed_run_leaves_the_previous_set_whole() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("o");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("a.txt"), "old").unwrap();
    {
        let set = pantoscope::io::OutputSet::begin(&out).unwrap();
        std::fs::write(set.dir().join("a.txt"), "half").unwrap();
        // dropped without commit: the run failed
    }
    assert_eq!(std::fs::read_to_string(out.join("a.txt")).unwrap(), "old");
    assert!(no_partials(d.path()));
}

#[test]
fn merge_into_an_input_shard_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    write(p, "s.toml", &spec(MU_A, "[run]\nnonlinear = false\n"));
    ok(p, &["atlas", "s.toml", "--shard", "0/2", "--out", "s0", "--quiet"]);
    ok(p, &["atlas", "s.toml", "--shard", "1/2", "--out", "s1", "--quiet"]);
    let before = std::fs::read_to_string(p.join("s0/atlas.csv")).unwrap();
    let o = run(p, &["merge", "s.toml", "s0", "s1", "--out", "s0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is the shard"));
    assert_eq!(std::fs::read_to_string(p.join("s0/atlas.csv")).unwrap(), before, "the shard is intact");
}

// 5. merge checks provenance and content.

#[test]
fn merge_refuses_foreign_or_tampered_shards() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let nl = "[run]\nt_s = 0.5\ndt_s = 2e-4\n";
    write(p, "s.toml", &spec(MU_A, nl));
    write(p, "rigid.toml", &spec(&format!("[fixed]\nframe_elastic = false\n{MU_A}"), nl));
    ok(p, &["atlas", "s.toml", "--shard", "0/2", "--backend", "cpu", "--out", "s0", "--quiet"]);
    ok(p, &["atlas", "s.toml", "--shard", "1/2", "--backend", "cpu", "--out", "s1", "--quiet"]);
    ok(p, &["atlas", "rigid.toml", "--shard", "1/2", "--backend", "cpu", "--out", "r1", "--quiet"]);
    ok(p, &["atlas", "s.toml", "--shard", "1/2", "--backend", "cpu", "--precision", "f64", "--out", "d1", "--quiet"]);
    refused(p, &["merge", "s.toml", "s0", "r1", "--out", "m"], &["r1", "different sweep", "fixed"]);
    refused(p, &["merge", "s.toml", "s0", "d1", "--out", "m"], &["d1", "precision"]);
    let csv = std::fs::read_to_string(p.join("s1/atlas.csv")).unwrap();
    let row = |f: &dyn Fn(&mut Vec<String>)| -> String {
        let mut lines: Vec<String> = csv.lines().map(String::from).collect();
        let mut cols: Vec<String> = lines[1].split(',').map(String::from).collect();
        f(&mut cols);
        lines[1] = cols.join(",");
        lines.join("\n") + "\n"
    };
    // A copy of shard s1 with its atlas.csv replaced; `reseal` also rewrites the manifest's
    // checksum, as a forger (or a careless script) would.
    let tampered = |name: &str, text: &str, reseal: bool| {
        let dir = p.join(name);
        std::fs::create_dir_all(&dir).unwrap();
        for f in ["atlas.json", ".pantoscope-manifest.json"] {
            std::fs::copy(p.join("s1").join(f), dir.join(f)).unwrap();
        }
        write(p, &format!("{name}/atlas.csv"), text);
        if reseal {
            let mpath = dir.join(".pantoscope-manifest.json");
            let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&mpath).unwrap()).unwrap();
            m["sha256"]["atlas.csv"] = serde_json::json!(pantoscope::io::sha256_hex(text.as_bytes()));
            std::fs::write(&mpath, m.to_string()).unwrap();
        }
    };
    // Row 2 of s1 is a stable, decaying cell (mu = -0.2, a = -10 mm).
    assert!(csv.lines().nth(1).unwrap().contains(",true,decays,"), "{csv}");
    for (name, text, needle) in [
        ("t1", row(&|c| c[1] = "99.0".into()), "mu = `99.0`"),
        ("t2", row(&|c| c[3] = "abc".into()), "linear_re_max_per_s = `abc`"),
        ("t3", row(&|c| c[7] = "wobbles".into()), "class = `wobbles`"),
        // Numbers that contradict the row's own verdicts.
        ("t4", row(&|c| c[3] = "5.0".into()), "linear_stable = `true` but linear_re_max_per_s = 5"),
        ("t5", row(&|c| c[5] = "-0.5".into()), "linear_damping_ratio = -0.5 cannot belong"),
        ("t6", row(&|c| c[9] = "0.5".into()), "class = decays but contact_loss_fraction = 0.5"),
        ("t7", row(&|c| c[8] = "3.0".into()), "class = decays but growth_rate_per_s = 3"),
    ] {
        tampered(name, &text, true);
        refused(p, &["merge", "s.toml", "s0", name, "--out", "m"], &[&format!("{name}/atlas.csv"), "line 2", needle]);
    }
    // An edit the manifest does not know of: refused by its checksum, whatever the row says.
    tampered("t8", &row(&|c| c[4] = "9.9".into()), false);
    refused(
        p,
        &["merge", "s.toml", "s0", "t8", "--out", "m"],
        &["t8/atlas.csv was changed after the shard was written"],
    );
    // A folder without a manifest is no shard.
    std::fs::create_dir_all(p.join("t9")).unwrap();
    for f in ["atlas.json", "atlas.csv"] {
        std::fs::copy(p.join("s1").join(f), p.join("t9").join(f)).unwrap();
    }
    refused(p, &["merge", "s.toml", "s0", "t9", "--out", "m"], &["t9", "no manifest"]);
    ok(p, &["merge", "s.toml", "s0", "s1", "--out", "m"]);
}

#[test]
fn linear_only_shards_merge_into_the_linear_only_atlas() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    write(p, "s.toml", &spec(MU_A, "[run]\nt_s = 0.5\ndt_s = 2e-4\n"));
    ok(p, &["atlas", "s.toml", "--linear-only", "--out", "whole", "--quiet"]);
    for i in 0..3 {
        ok(
            p,
            &["atlas", "s.toml", "--linear-only", "--shard", &format!("{i}/3"), "--out", &format!("s{i}"), "--quiet"],
        );
    }
    ok(p, &["merge", "s.toml", "s0", "s1", "s2", "--out", "m", "--quiet"]);
    let read = |f: &str| std::fs::read_to_string(p.join(f)).unwrap();
    assert_eq!(read("m/atlas.csv"), read("whole/atlas.csv"), "the merged linear-only atlas is the unsharded one");
    // Shards of `atlas --refine N` over a spec without refinement merge into that atlas.
    ok(p, &["atlas", "s.toml", "--refine", "1", "--backend", "cpu", "--out", "rwhole", "--quiet"]);
    for i in 0..2 {
        let out = format!("r{i}");
        ok(
            p,
            &[
                "atlas",
                "s.toml",
                "--refine",
                "1",
                "--backend",
                "cpu",
                "--shard",
                &format!("{i}/2"),
                "--out",
                &out,
                "--quiet",
            ],
        );
    }
    ok(p, &["merge", "s.toml", "r0", "r1", "--out", "rm", "--quiet"]);
    assert_eq!(read("rm/atlas.csv"), read("rwhole/atlas.csv"), "the merged refined atlas is the unsharded one");
    // A linear-only shard does not mix with an integrated one.
    ok(p, &["atlas", "s.toml", "--shard", "2/3", "--backend", "cpu", "--out", "n2", "--quiet"]);
    refused(p, &["merge", "s.toml", "s0", "s1", "n2", "--out", "m2"], &["n2", "different sweep", "run"]);
}

// 6. Datasets stay in their folder.

#[test]
fn datasets_stay_in_their_folder() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    ok(p, &["synth", "--preset", "frame-flutter", "--seed", "1", "--out", "s"]);
    let toml = std::fs::read_to_string(p.join("s/dataset.toml")).unwrap();
    std::os::unix::fs::symlink("/etc/passwd", p.join("s/link.csv")).unwrap();
    for target in ["/etc/passwd", "../../../../etc/passwd", "link.csv"] {
        write(p, "s/dataset.toml", &toml.replace("file = \"campaign.csv\"", &format!("file = \"{target}\"")));
        let e = refused(p, &["replay", "--data", "s", "--out", "r"], &["leaves the dataset folder"]);
        assert!(!e.contains("root:"), "foreign content echoed: {e}");
    }
}

#[test]
fn a_dataset_from_a_preset_file_loads_back_and_preset_overrides_it() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    std::fs::copy(format!("{}/presets/frame-flutter.toml", env!("CARGO_MANIFEST_DIR")), p.join("x.toml")).unwrap();
    ok(p, &["synth", "--preset", "./x.toml", "--seed", "1", "--out", "data/s"]);
    ok(p, &["replay", "--data", "data/s", "--out", "r"]);
    // The named preset gone: --preset stands in for it.
    std::fs::remove_file(p.join("x.toml")).unwrap();
    refused(p, &["replay", "--data", "data/s", "--out", "r2"], &["does not load"]);
    ok(p, &["replay", "--data", "data/s", "--preset", "frame-flutter", "--out", "r2"]);
}

// 7. Inputs that contradict each other.

fn dataset_with(p: &Path, section: &str, file: &str, csv: &str, extra: &str) {
    write(
        p,
        "d/dataset.toml",
        &format!("[dataset]\nname = \"x\"\npreset = \"frame-flutter\"\n\n[[{section}]]\nfile = \"{file}\"\n{extra}"),
    );
    write(p, &format!("d/{file}"), csv);
}

#[test]
fn contradicting_data_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let cases: [(&str, &str, &str, &str, &str); 7] = [
        ("campaign", "c.csv", "mu,mu,observed\n-0.9,-0.9,unstable\n", "", "appears twice"),
        ("campaign", "c.csv", "mu,a,a_mm,observed\n-0.9,1,1,unstable\n", "", "names `a_mm` again"),
        ("history", "h.csv", "t_s,contact_loss,in_contact\n0,0,1\n0.001,0,1\n", "", "the same signal"),
        (
            "frf",
            "f.csv",
            "frequency_hz,real,imag\n1,0.1,0\n2,0,0\n",
            "input = \"strip\"\noutput = \"strip\"\nquantity = \"accelerance\"\ncondition = \"free\"\n",
            "zero response",
        ),
        (
            "frf",
            "f.csv",
            "frequency_hz,magnitude,phase_deg\n1,0.1,0\n50000,0.1,0\n",
            "input = \"strip\"\noutput = \"strip\"\nquantity = \"accelerance\"\ncondition = \"free\"\n",
            "above the model's highest mode",
        ),
        (
            "history",
            "h.csv",
            "t_s,joint_fx_n,joint_fz_n\n0,50,100\n0.001,50,100\n0.002,50,100\n",
            "direction = \"KB\"\n",
            "knuckle-backward",
        ),
        ("campaign", "c.csv", "\u{feff}mu,observed\n-0.9,unstable\n", "", ""),
    ];
    for (section, file, csv, extra, needle) in cases {
        dataset_with(p, section, file, csv, extra);
        if needle.is_empty() {
            // A byte-order mark is no column.
            ok(p, &["replay", "--data", "d", "--out", "r"]);
        } else {
            refused(p, &["replay", "--data", "d", "--out", "r"], &[needle]);
        }
    }
}

#[test]
fn contradicting_specs_and_overlays_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    write(p, "f.toml", &spec(&format!("[fixed]\na_mm = 5\n{MU_A}"), ""));
    refused(p, &["atlas", "f.toml", "--out", "o"], &["[fixed] a_mm", "both set"]);
    write(p, "s.toml", &spec("[[axis]]\nparam = \"stribeck_a\"\nfrom = 0\nto = 3\ncount = 3\n", ""));
    refused(p, &["atlas", "s.toml", "--out", "o"], &["stribeck_a", "mu = 0"]);
    write(p, "m.toml", &spec(MU_A, "[run]\nnonlinear = false\n"));
    write(p, "pts.csv", "mu,a_mm,observed\nNaN,0,stable\n");
    refused(p, &["atlas", "m.toml", "--measured", "pts.csv", "--out", "o"], &["pts.csv:2", "finite"]);
    write(p, "pts.csv", "mu,a,a_mm,observed\n-0.5,0,0,stable\n");
    refused(p, &["atlas", "m.toml", "--measured", "pts.csv", "--out", "o"], &["appears twice"]);
}

// 8. Messages.

#[test]
fn messages_name_what_is_wrong() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    refused(
        p,
        &["simulate", "--preset", "frame-flutter", "--dt", "-1e-4", "--out", "o"],
        &["dt = -0.0001 s", "0 < dt"],
    );
    refused(p, &["rail", "--preset", "rail-thesis-1dof", "--speed", "-10", "--out", "o"], &["speed_m_per_s = -10"]);
    refused(
        p,
        &["atlas", &format!("{}/presets/atlas-mu-a.toml", env!("CARGO_MANIFEST_DIR")), "--shard", "-1/2", "--out", "o"],
        &["--shard -1/2"],
    );
    write(p, "file", "not a folder");
    let o = run(p, &["frf", "--preset", "frame-flutter", "--out", "file"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--out file"), "{}", stderr(&o));
    write(
        p,
        "d/dataset.toml",
        "[dataset]\nname = \"x\"\npreset = \"frame-flutter\"\n\n[noise]\nfrf_db = 0.5\nmu = -1\n",
    );
    refused(p, &["replay", "--data", "d", "--out", "r"], &["dataset.toml:7", "[noise] mu = -1"]);
}

// 9. No hang on a map without a finite value.

#[test]
fn a_rail_atlas_with_no_finite_statistic_renders_and_finishes() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    write(
        p,
        "r.toml",
        "[atlas]\nname = \"rf\"\npreset = \"rail-thesis-1dof\"\n[[axis]]\nparam = \"speed_m_per_s\"\nfrom = 10\nto = 20\ncount = 3\n[[axis]]\nparam = \"k_support_n_per_m\"\nfrom = 1e11\nto = 2e11\ncount = 2\n",
    );
    let mut child = bin()
        .args(["atlas", "r.toml", "--backend", "cpu", "--out", "o", "--quiet"])
        .current_dir(p)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t.elapsed() > Duration::from_secs(60) {
            child.kill().unwrap();
            panic!("the rail atlas hung");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(p.join("o/filtered_std.png").exists());
}

/// The bad-input campaign of `scripts/bad-inputs.sh` (146 inputs over every command): each
/// refused clearly, none accepted, panicking, hanging or leaving outputs.
#[test]
fn the_bad_input_campaign_is_refused_in_full() {
    let o = Command::new("bash")
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/bad-inputs.sh"))
        .arg(env!("CARGO_BIN_EXE_pantoscope"))
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    let last = out.lines().last().unwrap_or("");
    let n: usize = last.split_whitespace().nth(1).and_then(|v| v.trim_end_matches(':').parse().ok()).unwrap_or(0);
    assert!(n >= 146, "{out}");
    assert!(last.contains(&format!("refused clearly {n},")), "{out}");
}

// ---- Issue 28: the second outside round's hangs, leaks and silent acceptances. ----

/// Run `args` in `cwd`, killed after `limit_s` (a hang guard, not a timing claim). Its output
/// goes to files, not pipes: a pipe nobody reads blocks a child that writes more than 64 KB.
#[track_caller]
fn finishes(cwd: &Path, args: &[&str], limit_s: u64) -> Output {
    let logs = tempfile::tempdir().unwrap();
    let (out, err) = (logs.path().join("stdout"), logs.path().join("stderr"));
    let mut child = bin()
        .args(args)
        .current_dir(cwd)
        .stdout(std::fs::File::create(&out).unwrap())
        .stderr(std::fs::File::create(&err).unwrap())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t.elapsed() > Duration::from_secs(limit_s) {
            child.kill().unwrap();
            panic!("{args:?} still running after {limit_s} s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    Output { status: child.wait().unwrap(), stdout: std::fs::read(&out).unwrap(), stderr: std::fs::read(&err).unwrap() }
}

fn preset_text() -> String {
    std::fs::read_to_string(format!("{}/presets/frame-flutter.toml", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

#[test]
fn a_100000_character_model_name_is_laid_out_at_once() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let name = "frame flutter ".repeat(7200);
    write(p, "long.toml", &preset_text().replace("name = \"frame-flutter\"", &format!("name = \"{name}\"")));
    let o = finishes(p, &["frf", "--preset", "long.toml", "--points", "64", "--out", "o"], 60);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(p.join("o").read_dir().unwrap().flatten().any(|e| e.path().extension().is_some_and(|x| x == "png")));
}

#[cfg(unix)]
#[test]
fn a_pipe_or_an_oversized_file_in_a_dataset_is_refused_before_it_is_read() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    ok(p, &["synth", "--preset", "frame-flutter", "--layout", "rig", "--seed", "3", "--out", "ds"]);
    let run = p.join("ds/run_1.csv");
    std::fs::remove_file(&run).unwrap();
    assert!(Command::new("mkfifo").arg(&run).status().unwrap().success());
    let o = finishes(p, &["diagnose", "--data", "ds", "--out", "o"], 30);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("run_1.csv") && stderr(&o).contains("not a regular file"), "{}", stderr(&o));
    // A sparse 2 GB CSV: refused by its size, not read whole.
    std::fs::remove_file(&run).unwrap();
    let f = std::fs::File::create(&run).unwrap();
    f.set_len(2 << 30).unwrap();
    let o = finishes(p, &["diagnose", "--data", "ds", "--out", "o"], 30);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("run_1.csv") && stderr(&o).contains("larger than"), "{}", stderr(&o));
    assert!(!p.join("o").exists());
    // The spec loaders refuse a pipe too.
    let fifo = p.join("spec.toml");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let o = finishes(p, &["atlas", "spec.toml", "--out", "o2"], 30);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("not a regular file"), "{}", stderr(&o));
}

#[test]
fn diagnose_bench_with_no_seeds_is_refused() {
    let d = tempfile::tempdir().unwrap();
    refused(d.path(), &["diagnose-bench", "--seeds", "0"], &["--seeds 0", "at least one seed"]);
}

#[test]
fn data_in_a_page_cannot_open_a_comment_or_a_script() {
    // `<!--<script` in JSON inside a script element puts the HTML parser in its escaped state,
    // where a later `</script>` no longer ends the block: the viewer's own script is swallowed.
    let json = serde_json::to_string(&serde_json::json!({"design": "/p/<!--<script>.toml & \u{2028}"})).unwrap();
    let safe = pantoscope::render::viewer::script_json(&json);
    for bad in ["<", ">", "&", "\u{2028}"] {
        assert!(!safe.contains(bad), "{safe}");
    }
    let back: serde_json::Value = serde_json::from_str(&safe).unwrap();
    assert_eq!(back["design"], "/p/<!--<script>.toml & \u{2028}");
}

#[test]
fn a_foreign_file_named_as_a_spec_is_not_quoted() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let secret = "root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1::/usr/sbin:/usr/sbin/nologin\n";
    write(p, "passwd", secret);
    let e = refused(p, &["atlas", "passwd", "--out", "o"], &["passwd", "line 1"]);
    assert!(!e.contains("root:x"), "{e}");
    write(p, "tol.toml", "[tolerance]\nname = \"t\"\nsweep = \"passwd\"\nsamples = 256\n");
    let e = run(p, &["tolerance", "tol.toml", "--out", "o"]);
    assert_eq!(e.status.code(), Some(2), "{}", stderr(&e));
    assert!(!stderr(&e).contains("root:x"), "{}", stderr(&e));
    write(p, "tol2.toml", "root:x:0:0\n");
    let e = run(p, &["tolerance", "tol2.toml", "--out", "o"]);
    assert_eq!(e.status.code(), Some(2), "{}", stderr(&e));
    assert!(!stderr(&e).contains("root:x") && stderr(&e).contains("line 1, column"), "{}", stderr(&e));
}

#[cfg(unix)]
#[test]
fn an_out_link_is_followed_and_a_users_file_stays_where_it_was() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    ok(p, &["frf", "--preset", "frame-flutter", "--points", "16", "--out", "real"]);
    write(p, "real/NOTES.txt", "mine\n");
    let lines = || std::fs::read_to_string(p.join("real/frf.csv")).unwrap().lines().count();
    let before = lines();
    std::os::unix::fs::symlink("real", p.join("link")).unwrap();
    ok(p, &["frf", "--preset", "frame-flutter", "--points", "32", "--out", "link"]);
    assert!(std::fs::symlink_metadata(p.join("link")).unwrap().file_type().is_symlink(), "the link was replaced");
    assert_eq!(std::fs::read_to_string(p.join("real/NOTES.txt")).unwrap(), "mine\n");
    assert!(lines() > before, "the new set (32 points, not 16) is in real/");
    assert!(std::fs::read_dir(p).unwrap().flatten().all(|e| !e.file_name().to_string_lossy().contains(".old-")));
    // A link that resolves nowhere is refused.
    std::os::unix::fs::symlink("nowhere", p.join("dangling")).unwrap();
    let o = run(p, &["frf", "--preset", "frame-flutter", "--points", "16", "--out", "dangling"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("does not resolve"), "{}", stderr(&o));
}

fn tolerance_spec(samples: u32, params: &str, extra: &str) -> String {
    format!("[tolerance]\nname = \"t\"\ndesign = \"frame-flutter:mu=-0.62\"\nsamples = {samples}\nseed = 1\n{params}{extra}")
}

const TWO_PARAMS: &str = "[[param]]\nparam = \"ks_n_per_m\"\ndist = \"normal\"\npercent = 5\n\n[[param]]\nparam = \"gamma\"\ndist = \"normal\"\npercent = 5\n";

#[test]
fn tolerance_and_sensitivity_refuse_what_they_cannot_estimate() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    // The same pair correlated twice: refused, not the last one taken.
    let twice = "[[correlation]]\nparams = [\"ks_n_per_m\", \"gamma\"]\nrho = 0.5\n\n[[correlation]]\nparams = [\"gamma\", \"ks_n_per_m\"]\nrho = -0.5\n";
    write(p, "twice.toml", &tolerance_spec(64, TWO_PARAMS, twice));
    refused(p, &["tolerance", "twice.toml", "--out", "o"], &["twice.toml:", "correlated twice", "line"]);
    // Too few base points for Sobol indices.
    for n in [1, 2, 16] {
        write(p, "few.toml", &tolerance_spec(n, TWO_PARAMS, ""));
        refused(p, &["sensitivity", "few.toml", "--out", "o"], &[&format!("samples = {n}"), "at least 64"]);
    }
    // Zero spreads everywhere: the indices are 0/0.
    write(p, "zero.toml", &tolerance_spec(64, &TWO_PARAMS.replace("percent = 5", "percent = 0"), ""));
    refused(p, &["sensitivity", "zero.toml", "--out", "o"], &["zero spread", "undefined"]);
    // A spread that fails every unit gives no probability (not P = NaN with exit 0).
    write(p, "huge.toml", &tolerance_spec(64, &TWO_PARAMS.replacen("percent = 5", "sigma = 1e300", 1), ""));
    refused(p, &["tolerance", "huge.toml", "--out", "o"], &["every one of the 64 units failed"]);
}

#[test]
fn frequency_ranges_beyond_any_pantograph_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    refused(
        p,
        &["frf", "--preset", "frame-flutter", "--fmin", "1e-300", "--fmax", "1e300", "--out", "o"],
        &["--fmin 1e-300"],
    );
    refused(p, &["frf", "--preset", "frame-flutter", "--fmax", "1e6", "--out", "o"], &["expected 0.001 <= fmin"]);
    for bad in ["-5", "nan", "inf"] {
        refused(
            p,
            &["track", "--preset", "frame-flutter", "--from=-1", "--to=0", &format!("--plot-fmax={bad}"), "--out", "o"],
            &["--plot-fmax"],
        );
    }
}

#[test]
fn a_trigger_ladder_below_any_wire_roughness_is_refused_in_plain_numbers() {
    let d = tempfile::tempdir().unwrap();
    let spec = format!("{}/presets/atlas-trigger-mu-ks.toml", env!("CARGO_MANIFEST_DIR"));
    let e =
        refused(d.path(), &["trigger", &spec, "--from-mm", "1e-300", "--to-mm", "1e-299", "--out", "o"], &["1e-300"]);
    assert!(!e.contains("0000000000"), "{e}");
}

// 3 (issue 28). Long runs are estimated, and refused beyond a day unless --allow-large.

#[test]
fn trigger_tolerance_and_criticality_estimate_their_time_and_refuse_beyond_a_day() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    // 4e6 cells of 60 s runs with the default ladder: ~3e13 variant-steps, days on any CPU.
    let big = "[[axis]]\nparam = \"mu\"\nfrom = -1.2\nto = -0.2\ncount = 2000\n[[axis]]\nparam = \"ks\"\nfrom = 2e5\nto = 1e7\ncount = 2000\n";
    write(p, "big.toml", &spec(big, "[run]\nt_s = 60.0\n"));
    let t0 = Instant::now();
    refused(
        p,
        &["trigger", "big.toml", "--backend", "cpu", "--out", "t"],
        &["trigger t, 4000000 cells", "expected to take about", "variant-steps/s", "--allow-large"],
    );
    // 1e6 cells x 2^20 units = 1e12 analyses.
    let grid = "[[axis]]\nparam = \"mu\"\nfrom = -1.2\nto = -0.2\ncount = 1000\n[[axis]]\nparam = \"ks\"\nfrom = 2e5\nto = 1e7\ncount = 1000\n";
    write(p, "grid.toml", &spec(grid, "[run]\nnonlinear = false\n"));
    write(
        p,
        "tol.toml",
        "[tolerance]\nname = \"huge\"\nsweep = \"grid.toml\"\nsamples = 1048576\nsampling = \"lhs\"\nseed = 1\n[[param]]\nparam = \"ks_n_per_m\"\ndist = \"normal\"\npercent = 5\n",
    );
    refused(
        p,
        &["tolerance", "tol.toml", "--out", "o"],
        &["1000000 design(s) x 1048576 units", "expected to take about", "analyses at"],
    );
    // Refusals come from measured rates in seconds, not after the run started.
    assert!(t0.elapsed() < Duration::from_secs(120), "the refusals took {:?}", t0.elapsed());
    // Runs within the limits say what they expect before they start.
    let small = "[[axis]]\nparam = \"mu\"\nfrom = -1.0\nto = -0.5\ncount = 3\n[[axis]]\nparam = \"ks\"\nfrom = 3e5\nto = 1e6\ncount = 2\n";
    write(p, "small.toml", &spec(small, "[run]\nt_s = 2.0\n"));
    let crit = "criticality --design frame-flutter --steps 4 --hold-s 1 --verify-s 2 --out c2";
    // A fine step: the rail probe runs faster only as far as a valid window allows.
    let e = ok_stderr(p, &["rail", "--preset", "rail-thesis-1dof", "--speed", "50", "--dt", "1e-5", "--out", "r"]);
    assert!(e.contains("expected time about") && e.contains("steps/s (f64)"), "{e}");
    for (args, needles) in [
        ("trigger small.toml --backend cpu --out t2", &["expected time about", "runs of 20000 steps"][..]),
        (crit, &["expected time about", "steps/s (f64, one core)", "1 ramp(s) of 4 holds each way"][..]),
    ] {
        let args: Vec<&str> = args.split(' ').collect();
        let o = run(p, &args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        let e = stderr(&o);
        for n in needles {
            assert!(e.contains(n), "{args:?}: `{n}` not in {e}");
        }
    }
}

// 10 (issue 28). What last round still accepted.

#[test]
fn an_axis_that_changes_no_cell_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    // Lumped pantographs move only vertically: sliding friction does no work on them.
    let mu = "[[axis]]\nparam = \"mu\"\nfrom = -1\nto = 0\ncount = 3\n";
    for preset in ["rail-thesis-1dof", "single-mass-thesis"] {
        write(p, "m.toml", &format!("[atlas]\nname = \"m\"\npreset = \"{preset}\"\n{mu}"));
        refused(p, &["atlas", "m.toml", "--out", "o"], &["axis `mu`", "does no work", "every cell would be the same"]);
    }
    // The articulated frame slides: its mu axis stays.
    write(p, "f.toml", &spec(mu, "[run]\nnonlinear = false\n"));
    ok(p, &["atlas", "f.toml", "--out", "f", "--quiet"]);
}

#[test]
fn a_measured_response_beyond_any_pantograph_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let mut frf = String::from("frequency_hz,magnitude,phase_deg\n");
    for (i, f) in [1.0, 2.0, 4.0, 8.0, 16.0].iter().enumerate() {
        let m = if i == 2 { "1e308".to_string() } else { "0.5".to_string() };
        frf.push_str(&format!("{f},{m},10\n"));
    }
    let extra = "input = \"strip\"\noutput = \"strip\"\nquantity = \"accelerance\"\ncondition = \"free\"\n";
    dataset_with(p, "frf", "frf.csv", &frf, extra);
    refused(p, &["replay", "--data", "d", "--out", "o"], &["d/frf.csv:4:", "magnitude = 1e308", "at most 1e12"]);
}

#[test]
fn a_history_too_short_to_read_is_refused_by_replay() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    for rows in [1, 10] {
        let mut h = String::from("t_s,contact_force_n\n");
        for k in 0..rows {
            h.push_str(&format!("{},{}\n", 0.001 * (k + 1) as f64, 60.0 + k as f64));
        }
        dataset_with(p, "history", "run.csv", &h, "speed_m_per_s = 1.389\ndirection = \"KB\"\n");
        refused(p, &["replay", "--data", "d", "--out", "o"], &["run.csv", &format!("{rows} samples"), "too short"]);
    }
}

#[test]
fn a_rail_irregularity_shorter_than_the_step_resolves_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let args = ["rail", "--preset", "rail-thesis-1dof", "--set", "wire_amplitude_mm=100", "--out", "o"];
    refused(
        p,
        &[&args[..5], &["--set", "wire_wavelength_m=0.001"], &args[5..]].concat(),
        &["wavelength 0.001 m", "steps a period", "expected at least 10"],
    );
    // Resolved, the same irregularity is run.
    ok(p, &[&args[..5], &["--set", "wire_wavelength_m=2"], &args[5..]].concat());
}

/// Every numeric option of every command, at +-1e300 and 1e-300: refused or run, and never a
/// message with a 300-digit number (Rust's `{}` prints 1e300 in full).
#[test]
fn no_message_prints_a_300_digit_number() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let presets = format!("{}/presets", env!("CARGO_MANIFEST_DIR"));
    write(p, "s.toml", &spec("[[axis]]\nparam = \"mu\"\nfrom = -1.0\nto = -0.5\ncount = 2\n", "[run]\nt_s = 1.5\n"));
    let tol = format!("{presets}/tolerance-design.toml");
    let base: &[(&str, &[&str])] = &[
        ("modes", &["--preset", "frame-flutter"]),
        ("boundary", &["--preset", "frame-flutter"]),
        ("frf", &["--preset", "frame-flutter", "--out", "o"]),
        ("track", &["--preset", "frame-flutter", "--from=-1", "--to=0", "--out", "o"]),
        ("simulate", &["--preset", "frame-flutter", "--t", "1", "--out", "o"]),
        ("scan", &["--preset", "frame-flutter", "--from=-1", "--to=0", "--count", "2", "--t", "1", "--out", "o"]),
        ("rail", &["--preset", "rail-thesis-1dof", "--out", "o"]),
        ("rail-bench", &[]),
        ("synth", &["--preset", "frame-flutter", "--seed", "1", "--out", "o"]),
        ("trigger", &["s.toml", "--rungs", "2", "--bisect", "0", "--out", "o"]),
        (
            "criticality",
            &["--design", "frame-flutter", "--steps", "3", "--hold-s", "0.5", "--verify-s", "0.5", "--out", "o"],
        ),
        ("tolerance", &[&tol, "--out", "o"]),
        ("sensitivity", &[&tol, "--out", "o"]),
        ("atlas", &["s.toml", "--out", "o"]),
    ];
    let mut checked = 0;
    for (cmd, args) in base {
        let help = ok(p, &[cmd, "--help"]);
        // Options with a value, minus those naming files, models or choices.
        let words =
            ["--out", "--preset", "--data", "--design", "--set", "--sweep", "--param", "--backend", "--precision"];
        let more = ["--effect", "--history", "--measured", "--shard", "--scenario", "--side", "--frame-template"];
        let flags: Vec<String> = help
            .lines()
            .filter_map(|l| {
                let l = l.trim_start();
                let l = l.strip_prefix("-").and_then(|r| r.split_once(", ")).map_or(l, |(_, r)| r);
                let (flag, rest) = l.split_once(' ')?;
                (flag.starts_with("--") && rest.starts_with('<')).then(|| flag.to_string())
            })
            .filter(|f| !words.contains(&f.as_str()) && !more.contains(&f.as_str()))
            .collect();
        assert!(
            !flags.is_empty() || *cmd == "rail-bench" || *cmd == "modes",
            "{cmd}: no numeric option found in {help}"
        );
        for f in &flags {
            for v in ["1e300", "-1e300", "1e-300"] {
                let opt = format!("{f}={v}");
                // The base's own value of this option gives way to the one under test.
                let mut all: Vec<&str> = vec![cmd];
                let mut k = 0;
                while k < args.len() {
                    if args[k] == f {
                        k += 2;
                        continue;
                    }
                    if !args[k].starts_with(&format!("{f}=")) {
                        all.push(args[k]);
                    }
                    k += 1;
                }
                all.push(&opt);
                let o = finishes(p, &all, 120);
                let e = stderr(&o);
                assert!(!e.contains("panicked"), "{all:?}: {e}");
                let longest = e.split(|c: char| !c.is_ascii_digit() && c != '.').map(str::len).max().unwrap_or(0);
                assert!(longest <= 24, "{all:?}: a {longest}-character number in {e}");
                let _ = std::fs::remove_dir_all(p.join("o"));
                checked += 1;
            }
        }
    }
    assert!(checked >= 120, "only {checked} option values checked");
}

/// A ramp of no width, a dip the step does not sample and a plot below every mode ran or drew
/// nothing, with exit 0.
#[test]
fn degenerate_ramps_dips_and_plot_ranges_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    write(p, "s.toml", &spec("[[axis]]\nparam = \"mu\"\nfrom = -1.0\nto = -0.5\ncount = 2\n", "[run]\nt_s = 1.5\n"));
    refused(
        p,
        &["criticality", "--design", "frame-flutter", "--width", "1e-300", "--out", "o"],
        &["ramp width 1e-300", "0.01 <= width"],
    );
    refused(p, &["trigger", "s.toml", "--dip-s", "1e-300", "--out", "o"], &["a dip of 1e-300 s", "at least 10 steps"]);
    refused(
        p,
        &["track", "--preset", "frame-flutter", "--from=-1", "--to=0", "--plot-fmax", "1e-300", "--out", "o"],
        &["--plot-fmax 1e-300", "[0.1,"],
    );
}

// 7 (issue 28). Trigger and tolerance maps merge like atlases.

/// A 3 x 2 trigger sweep across the KB boundary of a soft plate (gamma = 0.2): cells that
/// flutter undisturbed (trigger 0), one that a dip starts, ones that no dip up to 10 mm
/// starts, one slow transient; with `LADDER`, a fraction of a second in release.
const TRIGGER_AXES: &str = "[fixed]\ngamma = 0.2\n[[axis]]\nparam = \"mu\"\nfrom = -2.6\nto = -2.3\ncount = 3\n[[axis]]\nparam = \"ks\"\nfrom = 3e5\nto = 1e6\ncount = 2\n";
const LADDER: [&str; 6] = ["--rungs", "3", "--bisect", "1", "--backend", "cpu"];

/// A 4 x 2 sweep (mu x gamma) and a tolerance spec over it that integrates its 16 units too,
/// so both the linear and the nl_* columns are merged.
const TOLERANCE_SWEEP: &str = "[[axis]]\nparam = \"mu\"\nfrom = -1.0\nto = -0.4\ncount = 4\n[[axis]]\nparam = \"gamma\"\nfrom = 0.5\nto = 1.0\ncount = 2\n";
fn sweep_tolerance(seed: u32) -> String {
    format!("[tolerance]\nname = \"shards\"\nsweep = \"sw.toml\"\nsamples = 16\nseed = {seed}\nnonlinear = true\n[[param]]\nparam = \"ks\"\ndist = \"normal\"\npercent = 5\n[[param]]\nparam = \"mu\"\ndist = \"normal\"\nsigma = 0.05\n")
}

/// `trigger s.toml` (or `tolerance tol.toml`) whole into `whole` and as `n` shards `{prefix}{i}`.
fn whole_and_shards(p: &Path, cmd: &[&str], extra: &[&str], prefix: &str, n: usize) -> Vec<String> {
    let with = |more: &[&str]| -> Vec<String> {
        cmd.iter().chain(extra).chain(more).chain(&["--quiet"]).map(|s| s.to_string()).collect()
    };
    let args = with(&["--out", "whole"]);
    ok(p, &args.iter().map(String::as_str).collect::<Vec<_>>());
    (0..n)
        .map(|i| {
            let (shard, out) = (format!("{i}/{n}"), format!("{prefix}{i}"));
            let args = with(&["--shard", &shard, "--out", &out]);
            ok(p, &args.iter().map(String::as_str).collect::<Vec<_>>());
            out
        })
        .collect()
}

fn json_at(p: &Path, f: &str) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p.join(f)).unwrap()).unwrap()
}

/// The merged record holds the unsharded run's keys and values, but for its seconds (the
/// shards' summed) and `merged_from` (each shard folder with its shard id).
#[track_caller]
fn merged_record_is_the_whole_ones(p: &Path, record: &str, shards: &[String]) {
    let (whole, merged) = (json_at(p, &format!("whole/{record}")), json_at(p, &format!("m/{record}")));
    let keys = |v: &serde_json::Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    let mut want = keys(&whole);
    want.push("merged_from".into());
    want.sort();
    assert_eq!(keys(&merged), want);
    for k in keys(&whole).iter().filter(|k| *k != "seconds") {
        assert_eq!(merged[k], whole[k], "{record}: `{k}`");
    }
    let summed: f64 = shards.iter().map(|s| json_at(p, &format!("{s}/{record}"))["seconds"].as_f64().unwrap()).sum();
    assert!((merged["seconds"].as_f64().unwrap() - summed).abs() < 1e-9, "{merged}");
    for (i, s) in shards.iter().enumerate() {
        let from = &merged["merged_from"][i];
        assert_eq!((from["folder"].as_str(), from["shard"]["index"].as_u64()), (Some(s.as_str()), Some(i as u64)));
        assert_eq!(from["shard"]["count"].as_u64(), Some(shards.len() as u64));
    }
}

/// The merged `index.html` is the unsharded one but for the record it shows (HTML-escaped).
#[track_caller]
fn same_page_but_its_record(p: &Path, record: &str) {
    let read = |f: &str| std::fs::read_to_string(p.join(f)).unwrap();
    let esc = |s: String| s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;");
    let merged = esc(read(&format!("m/{record}")));
    let page = read("m/index.html");
    assert!(page.contains(&merged), "the merged page does not show its {record}");
    assert!(page.replace(&merged, &esc(read(&format!("whole/{record}")))) == read("whole/index.html"));
}

#[test]
fn trigger_shards_merge_into_the_unsharded_map() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    write(p, "s.toml", &spec(TRIGGER_AXES, "[run]\nt_s = 2.0\n"));
    let shards = whole_and_shards(p, &["trigger", "s.toml"], &LADDER, "t", 3);
    let read = |f: &str| std::fs::read(p.join(f)).unwrap();
    let csv = String::from_utf8(read("whole/trigger.csv")).unwrap();
    // The map holds every verdict the merge must carry: no dip needed, a dip found by bisection,
    // none up to the top rung, a slow transient.
    for needle in [",collisional_limit_cycle,0.0,0.0,false,", ",decays,inf,10.0,false,", ",true,\n"] {
        assert!(csv.contains(needle), "`{needle}` not in {csv}");
    }
    let mut args = vec!["merge", "s.toml"];
    args.extend(shards.iter().map(String::as_str));
    args.extend(["--out", "m", "--quiet"]);
    let s = ok(p, &args);
    assert!(s.contains("merged 3 shards, 6 cells"), "{s}");
    assert_eq!(String::from_utf8(read("m/trigger.csv")).unwrap(), csv, "the merged map is the unsharded one");
    assert!(read("m/trigger.png") == read("whole/trigger.png"), "trigger.png differs from the unsharded one");
    merged_record_is_the_whole_ones(p, "trigger.json", &shards);
    same_page_but_its_record(p, "trigger.json");
    // The shards in any order give the same map.
    ok(p, &["merge", "s.toml", "t2", "t0", "t1", "--out", "m2", "--quiet"]);
    assert_eq!(String::from_utf8(read("m2/trigger.csv")).unwrap(), csv);
}

/// `sw.toml` (the sweep) and `tol.toml` (the tolerance over it, seed 9) in `p`.
fn write_tolerance_map(p: &Path) {
    write(p, "sw.toml", &spec(TOLERANCE_SWEEP, "[run]\nt_s = 2.0\n"));
    write(p, "tol.toml", &sweep_tolerance(9));
}

#[test]
fn tolerance_shards_merge_into_the_unsharded_map() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    write_tolerance_map(p);
    let shards = whole_and_shards(p, &["tolerance", "tol.toml"], &["--backend", "cpu"], "p", 2);
    let read = |f: &str| std::fs::read(p.join(f)).unwrap();
    let csv = String::from_utf8(read("whole/probability.csv")).unwrap();
    // Probabilities strictly between 0 and 1 somewhere, linear and integrated: real estimates.
    assert!(csv.contains(",1,0.0625,") && csv.contains(",0,1,0.0625,"), "{csv}");
    ok(p, &["merge", "tol.toml", "p0", "p1", "--out", "m", "--quiet"]);
    assert_eq!(String::from_utf8(read("m/probability.csv")).unwrap(), csv, "the merged map is the unsharded one");
    for f in ["probability.png", "probability_nonlinear.png"] {
        assert!(read(&format!("m/{f}")) == read(&format!("whole/{f}")), "{f} differs from the unsharded one");
    }
    merged_record_is_the_whole_ones(p, "tolerance.json", &shards);
    same_page_but_its_record(p, "tolerance.json");
}

/// A copy of shard folder `from` as `name` with its `file` replaced by `text`; `reseal` also
/// rewrites the manifest's checksum of it, as a forger (or a careless script) would, so that
/// only the check of the rows themselves can find the edit.
fn forged(p: &Path, from: &str, name: &str, file: &str, text: &str, reseal: bool) {
    let dir = p.join(name);
    std::fs::create_dir_all(&dir).unwrap();
    for e in std::fs::read_dir(p.join(from)).unwrap().flatten() {
        std::fs::copy(e.path(), dir.join(e.file_name())).unwrap();
    }
    std::fs::write(dir.join(file), text).unwrap();
    if reseal {
        let mpath = dir.join(".pantoscope-manifest.json");
        let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&mpath).unwrap()).unwrap();
        m["sha256"][file] = serde_json::json!(pantoscope::io::sha256_hex(text.as_bytes()));
        std::fs::write(&mpath, m.to_string()).unwrap();
    }
}

/// `csv` with field `col` of line `line` (1: the first row) set to `value`.
fn with_field(csv: &str, line: usize, col: usize, value: &str) -> String {
    let mut lines: Vec<String> = csv.lines().map(String::from).collect();
    let mut cols: Vec<String> = lines[line].split(',').map(String::from).collect();
    cols[col] = value.into();
    lines[line] = cols.join(",");
    lines.join("\n") + "\n"
}

#[test]
fn merge_refuses_foreign_or_tampered_trigger_shards() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    write(p, "s.toml", &spec(TRIGGER_AXES, "[run]\nt_s = 2.0\n"));
    write(p, "other.toml", &spec(&TRIGGER_AXES.replace("gamma = 0.2", "gamma = 0.25"), "[run]\nt_s = 2.0\n"));
    let trigger = |spec: &str, shard: &str, out: &str, extra: &[&str]| {
        let mut args = vec!["trigger", spec, "--shard", shard, "--out", out, "--quiet"];
        args.extend(LADDER);
        args.extend(extra);
        ok(p, &args);
    };
    trigger("s.toml", "0/2", "t0", &[]);
    trigger("s.toml", "1/2", "t1", &[]);
    trigger("s.toml", "1/2", "l1", &["--to-mm", "5"]);
    trigger("other.toml", "1/2", "o1", &[]);
    ok(p, &["atlas", "s.toml", "--shard", "1/2", "--backend", "cpu", "--out", "a1", "--quiet"]);
    let before = std::fs::read_to_string(p.join("t0/trigger.csv")).unwrap();
    let o = run(p, &["merge", "s.toml", "t0", "t1", "--out", "t0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is the shard"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(p.join("t0/trigger.csv")).unwrap(), before, "the shard is intact");
    refused(p, &["merge", "s.toml", "t0", "--out", "m"], &["do not cover the grid exactly once"]);
    refused(p, &["merge", "s.toml", "t0", "t0", "t1", "--out", "m"], &["do not cover the grid exactly once"]);
    refused(p, &["merge", "s.toml", "t0", "l1", "--out", "m"], &["l1", "t0", "to_mm"]);
    refused(p, &["merge", "s.toml", "t0", "o1", "--out", "m"], &["o1", "different sweep", "gamma"]);
    refused(p, &["merge", "s.toml", "t0", "a1", "--out", "m"], &["t0", "a1", "trigger", "atlas"]);
    let csv = std::fs::read_to_string(p.join("t1/trigger.csv")).unwrap();
    // Line 2 of t1 is cell 3: stable, decays, no dip up to 10 mm starts it; line 3 cell 4: a
    // slow growth that a 0.19 mm dip (bisected from 0.05) tips into the cycle.
    assert!(csv.lines().nth(1).unwrap().contains(",true,decays,inf,10.0,false,"), "{csv}");
    assert!(csv.lines().nth(2).unwrap().contains(",false,grows,0.188"), "{csv}");
    forged(p, "t1", "x0", "trigger.csv", &with_field(&csv, 1, 3, "-3.5"), false);
    refused(
        p,
        &["merge", "s.toml", "t0", "x0", "--out", "m"],
        &["x0/trigger.csv was changed after the shard was written"],
    );
    for (name, line, col, value, needle) in [
        ("x1", 1, 1, "99.0", "mu = `99.0`"),
        ("x2", 1, 3, "abc", "linear_re_max_per_s = `abc` is not a number"),
        ("x3", 1, 3, "5.0", "linear_stable = `true` but linear_re_max_per_s = 5"),
        ("x4", 1, 6, "wobbles", "class_no_dip = `wobbles`"),
        ("x5", 1, 7, "NaN", "trigger_mm = NaN"),
        ("x6", 2, 8, "0.5", "trigger_lo_mm = 0.5"),
        ("x7", 1, 7, "0.0", "class_no_dip = decays but trigger_mm = 0"),
        ("x8", 1, 9, "maybe", "slow_transient = `maybe`"),
        ("x9", 2, 9, "false", "slow_transient = false"),
    ] {
        forged(p, "t1", name, "trigger.csv", &with_field(&csv, line, col, value), true);
        let file = format!("{name}/trigger.csv");
        refused(p, &["merge", "s.toml", "t0", name, "--out", "m"], &[&file, &format!("line {}", line + 1), needle]);
    }
    ok(p, &["merge", "s.toml", "t0", "t1", "--out", "m", "--quiet"]);
}

#[test]
fn merge_refuses_foreign_or_tampered_tolerance_shards() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    write_tolerance_map(p);
    write(p, "seed.toml", &sweep_tolerance(10));
    write(p, "design.toml", &tolerance_spec(16, TWO_PARAMS, ""));
    for (spec, shard, out) in [("tol.toml", "0/2", "p0"), ("tol.toml", "1/2", "p1"), ("seed.toml", "1/2", "q1")] {
        ok(p, &["tolerance", spec, "--backend", "cpu", "--shard", shard, "--out", out, "--quiet"]);
    }
    refused(p, &["merge", "tol.toml", "p0", "q1", "--out", "m"], &["q1", "seed"]);
    refused(p, &["merge", "tol.toml", "p0", "--out", "m"], &["do not cover the grid exactly once"]);
    refused(p, &["merge", "sw.toml", "p0", "p1", "--out", "m"], &["sw.toml", "tolerance spec"]);
    refused(p, &["merge", "design.toml", "p0", "p1", "--out", "m"], &["design.toml", "sweep"]);
    let csv = std::fs::read_to_string(p.join("p1/probability.csv")).unwrap();
    // Line 2 of p1 is cell 4: nominally stable, none of its 16 units unstable.
    assert!(csv.lines().nth(1).unwrap().contains(",true,16,0,0,0.0,0.0,0.19"), "{csv}");
    forged(p, "p1", "x0", "probability.csv", &with_field(&csv, 1, 8, "0.5"), false);
    refused(
        p,
        &["merge", "tol.toml", "p0", "x0", "--out", "m"],
        &["x0/probability.csv was changed after the shard was written"],
    );
    for (name, col, value, needle) in [
        ("x1", 2, "0.25", "gamma = `0.25`"),
        ("x2", 4, "false", "nominal_linear_stable = `false` but nominal_re_max_per_s = -4.0"),
        ("x3", 5, "15", "units = 15"),
        ("x4", 7, "20", "unstable = 20"),
        ("x5", 8, "0.5", "p_unstable = 0.5"),
        ("x6", 10, "0.5", "p_hi = 0.5"),
        ("x7", 13, "0.5", "nl_p_unstable = 0.5"),
        ("x8", 6, "x", "failed = `x` is not a count"),
    ] {
        forged(p, "p1", name, "probability.csv", &with_field(&csv, 1, col, value), true);
        let file = format!("{name}/probability.csv");
        refused(p, &["merge", "tol.toml", "p0", name, "--out", "m"], &[&file, "line 2", needle]);
    }
    ok(p, &["merge", "tol.toml", "p0", "p1", "--out", "m", "--quiet"]);
}

/// `pantoscope ... | head -1`: a reader that stops early ends the run the Unix way (SIGPIPE),
/// not with a panic and its backtrace ("failed printing to stdout: Broken pipe").
#[cfg(unix)]
#[test]
fn a_closed_stdout_ends_the_run_without_a_panic() {
    use std::os::unix::process::ExitStatusExt;
    let d = tempfile::tempdir().unwrap();
    let mut child = bin()
        .args(["modes", "--preset", "frame-flutter", "--json"])
        .current_dir(d.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The read end closes before the child has written a byte.
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let e = stderr(&o);
    assert!(!e.contains("panicked"), "{e}");
    assert!(o.status.success() || o.status.signal() == Some(13), "{:?}: {e}", o.status);
}
