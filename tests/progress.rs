//! What a running command tells on stderr (issue 27, part 1): stage lines with their times when
//! stderr is not a terminal, nothing with `--quiet`, estimates in units that show the number
//! and times measured on the run's own backend, no driver noise, and a `wrote` list that names
//! every file of the output set.

use std::path::Path;
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pantoscope"))
}

fn run(cwd: &Path, args: &[&str]) -> Output {
    let out = bin().args(args).current_dir(cwd).output().unwrap();
    assert!(out.status.success(), "{args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

const SPEC: &str = r#"
[atlas]
name = "small"
preset = "frame-flutter"
[[axis]]
param = "mu"
from = -1.0
to = 0.0
count = 12
[[axis]]
param = "a_mm"
from = -10.0
to = 10.0
count = 3
[run]
t_s = 1.0
"#;

/// The `wrote DIR: a, b, c` line of `stdout`, as the set of names.
fn wrote(stdout: &str) -> Vec<String> {
    let line = stdout.lines().find(|l| l.contains("wrote ")).unwrap_or_else(|| panic!("no wrote line: {stdout}"));
    let list = line.rsplit_once(": ").map(|(_, l)| l).unwrap_or_else(|| panic!("{line}"));
    let mut v: Vec<String> = list.split(", ").map(|s| s.trim().to_string()).collect();
    v.sort();
    v
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.starts_with('.'))
        .collect();
    v.sort();
    v
}

#[test]
fn an_atlas_tells_its_stages_and_time_and_lists_every_file() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SPEC).unwrap();
    let out = run(dir.path(), &["atlas", "s.toml", "--backend", "cpu", "--out", "o"]);
    let (so, se) = (text(&out.stdout), text(&out.stderr));
    // Stage lines (stderr is a pipe here): the stage with its units as it begins and its time.
    assert!(se.contains("atlas: cells (36) ..."), "{se}");
    assert!(se.contains("atlas: cells (36) done in "), "{se}");
    // Memory in a unit that shows it; a time measured on this backend, not a constant.
    assert!(!se.contains("0.00 GiB"), "{se}");
    assert!(se.contains("KiB of memory") || se.contains("MiB of memory"), "{se}");
    assert!(se.contains("expected time about") && se.contains("on cpu ("), "{se}");
    assert!(se.contains("variant-steps/s"), "{se}");
    // The wrote list is the folder, index.html and atlas.json included.
    let listed = wrote(&so);
    assert_eq!(listed, files_in(&dir.path().join("o")), "{so}");
    assert!(listed.contains(&"index.html".to_string()) && listed.contains(&"atlas.json".to_string()), "{so}");
}

#[test]
fn quiet_silences_progress_and_notes() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SPEC).unwrap();
    let out = run(dir.path(), &["atlas", "s.toml", "--backend", "cpu", "--out", "o", "--quiet"]);
    let se = text(&out.stderr);
    assert!(!se.contains("atlas: cells"), "{se}");
    assert!(!se.contains("expected time") && !se.contains("of memory"), "{se}");
    // `--quiet` is global: it also stands before the command.
    let out = run(dir.path(), &["--quiet", "frf", "--preset", "double-mass", "--points", "64", "--out", "f"]);
    assert!(text(&out.stderr).trim().is_empty(), "{}", text(&out.stderr));
    assert_eq!(wrote(&text(&out.stdout)), files_in(&dir.path().join("f")));
}

#[test]
fn every_output_command_lists_what_it_wrote() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    let cases: [(&[&str], &str); 4] = [
        (&["simulate", "--preset", "frame-flutter", "--set", "mu=-0.9", "--t", "0.6", "--out", "sim"], "sim"),
        (&["track", "--preset", "frame-flutter", "--param", "ks", "--from", "2e5", "--to", "1e7", "--out", "tr"], "tr"),
        (&["rail", "--preset", "rail-thesis-1dof", "--out", "ra"], "ra"),
        (&["sensitivity", "presets/tolerance-design.toml", "--bootstrap", "20", "--out", "se"], "se"),
    ];
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::create_dir_all(p.join("presets")).unwrap();
    std::fs::copy(root.join("presets/tolerance-design.toml"), p.join("presets/tolerance-design.toml")).unwrap();
    for (args, folder) in cases {
        let out = run(p, args);
        assert_eq!(wrote(&text(&out.stdout)), files_in(&p.join(folder)), "{args:?}");
    }
}

#[test]
fn a_rail_atlas_estimates_each_cells_own_run() {
    // At creep speeds a cell runs for minutes: the estimate counts each cell's steps from its own
    // speed (it counted the preset's 20 m/s and said "about 0 s"). Only the estimate is read;
    // the run itself is not waited for.
    let dir = tempfile::tempdir().unwrap();
    let spec = r#"
[atlas]
name = "creep"
preset = "rail-thesis-1dof"
[[axis]]
param = "speed_m_per_s"
from = 0.01
to = 0.02
count = 2
[[axis]]
param = "span_m"
from = 6.0
to = 12.0
count = 2
[run]
dt_s = 2e-4
"#;
    std::fs::write(dir.path().join("r.toml"), spec).unwrap();
    let mut child = bin()
        .args(["atlas", "r.toml", "--backend", "cpu", "--out", "o"])
        .current_dir(dir.path())
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    use std::io::BufRead;
    let reader = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut lines = Vec::new();
    for l in reader.lines() {
        let l = l.unwrap();
        let done = l.contains("expected time");
        lines.push(l);
        if done {
            break;
        }
    }
    child.kill().ok();
    child.wait().ok();
    let all = lines.join("\n");
    // 4 cells of about 1.1e4 m / (0.01..0.02 m/s x 2e-4 s) steps: 1.5e8 variant-steps.
    let vs: f64 = all
        .split("of memory, ")
        .nth(1)
        .and_then(|t| t.split(" variant-steps").next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{all}"));
    assert!(vs > 1e8, "{vs}: {all}");
    let time = all.lines().find(|l| l.contains("expected time about")).unwrap();
    assert!(time.contains(" s on") || time.contains(" min on") || time.contains(" h on"), "{time}");
    assert!(!time.contains("about 0.0 s") && !time.contains("about 0 s"), "{time}");
}

#[test]
fn a_headless_backend_probe_prints_no_driver_noise() {
    // Mesa's device-select layer printed "error: XDG_RUNTIME_DIR is invalid" twice per probe on
    // every machine without a display.
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args(["scan", "--preset", "frame-flutter", "--from", "-1", "--to", "0", "--count", "2", "--t", "0.5"])
        .args(["--out", "o"])
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("NODEVICE_SELECT")
        .current_dir(dir.path())
        .output()
        .unwrap();
    let se = text(&out.stderr);
    assert!(out.status.success(), "{se}");
    assert!(!se.contains("XDG_RUNTIME_DIR"), "{se}");
}

#[test]
fn help_texts_carry_no_rustdoc_syntax() {
    // Doc comments become --help; a rustdoc link ("[`write_rig`]") read as noise there.
    let dir = tempfile::tempdir().unwrap();
    let top = text(&run(dir.path(), &["help"]).stdout);
    let commands: Vec<String> = top
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next().map(String::from))
        .filter(|c| c != "help")
        .collect();
    assert!(commands.len() >= 20, "{top}");
    for c in &commands {
        let h = text(&run(dir.path(), &["help", c]).stdout);
        for bad in ["[`", "`]", "](", "[`Self"] {
            assert!(!h.contains(bad), "`pantoscope help {c}` shows rustdoc syntax `{bad}`:\n{h}");
        }
    }
}
