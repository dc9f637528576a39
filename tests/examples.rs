//! Every example in `examples/` runs and succeeds: the library surface they show is the one
//! the crate offers. `cargo test` builds the examples; this runs each binary.

use std::path::PathBuf;
use std::process::Command;

fn examples_dir() -> PathBuf {
    // target/<profile>/deps/<this test> -> target/<profile>/examples
    std::env::current_exe().unwrap().parent().unwrap().parent().unwrap().join("examples")
}

#[test]
fn every_example_runs() {
    let mut names: Vec<String> = std::fs::read_dir("examples")
        .unwrap()
        .filter_map(|e| e.unwrap().path().file_stem().map(|s| s.to_string_lossy().into_owned()))
        .collect();
    names.sort();
    assert!(names.len() >= 7, "examples: {names:?}");
    for name in names {
        if name == "fit_double_mass" {
            // Re-derives presets/double-mass.toml (a minute-long fit): built, not run.
            continue;
        }
        let exe = examples_dir().join(&name);
        let out = Command::new(&exe)
            .env("XDG_RUNTIME_DIR", std::env::temp_dir())
            .output()
            .unwrap_or_else(|e| panic!("{}: {e}", exe.display()));
        assert!(
            out.status.success(),
            "example {name} failed:\n{}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(!out.stdout.is_empty(), "example {name} printed nothing");
    }
}
