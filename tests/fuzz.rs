//! Property tests over every parser and the CLI's numeric options: whatever the input, no
//! panic; a refusal names the input (file, or option and value) and exits 2; a failed run
//! leaves no output set; equal inputs give equal outputs. Every text that reaches a page
//! (names, descriptions, paths, CSV fields) stays text: it never opens a script or a comment.
//!
//! The CI run takes 512 cases per parser property and 120 command lines (seconds). A longer run:
//! `PANTOSCOPE_FUZZ_CASES=5000 cargo test --release --test fuzz`.

use std::path::Path;
use std::process::Command;

use pantoscope::atlas::spec;
use pantoscope::diagnose::dataset;
use pantoscope::model::preset;
use pantoscope::render::viewer;
use proptest::prelude::*;

fn cases(default: u32) -> u32 {
    std::env::var("PANTOSCOPE_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// Values a user might type where a number belongs, the odd ones first.
fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("1e-300".to_string()),
        Just("0".to_string()),
        Just("-0".to_string()),
        Just("\"text\"".to_string()),
        Just("true".to_string()),
        Just("[1, 2]".to_string()),
        Just(String::new()),
        (-1e6f64..1e6).prop_map(|v| format!("{v}")),
        (-3.0f64..3.0).prop_map(|v| format!("{v}")),
        "[ -~]{0,12}",
    ]
}

/// A text with one line replaced, removed or duplicated, or a value swapped.
fn mutate(text: &'static str) -> impl Strategy<Value = String> {
    let n = text.lines().count();
    (0..n, 0..4usize, value(), "[ -~\\n]{0,16}").prop_map(move |(i, how, v, noise)| {
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        match how {
            0 => {
                if let Some((k, _)) = lines[i].split_once('=') {
                    lines[i] = format!("{k}= {v}");
                }
            }
            1 => {
                lines.remove(i);
            }
            2 => {
                let l = lines[i].clone();
                lines.insert(i, l);
            }
            _ => lines.insert(i, noise),
        }
        lines.join("\n") + "\n"
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(512), ..ProptestConfig::default() })]

    #[test]
    fn preset_parser_never_panics_and_names_the_file(text in mutate(preset::BUNDLED[0].1)) {
        match preset::parse(&text, "p.toml") {
            Ok(m) => {
                // Whatever loads assembles or says why, and does so the same way twice.
                let a = m.system().map(|s| format!("{:?}", s.mass)).map_err(|e| e.to_string());
                let b = preset::parse(&text, "p.toml").unwrap().system().map(|s| format!("{:?}", s.mass)).map_err(|e| e.to_string());
                prop_assert_eq!(a, b);
            }
            Err(e) => prop_assert!(e.to_string().starts_with("p.toml"), "{}", e),
        }
    }

    #[test]
    fn sweep_spec_parser_never_panics_and_names_the_file(
        text in mutate(include_str!("../presets/atlas-mu-a.toml")),
    ) {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets");
        if let Err(e) = spec::parse_any(&text, "s.toml", Some(&dir)) {
            prop_assert!(e.to_string().starts_with("s.toml"), "{}", e);
        }
    }

    #[test]
    fn rail_spec_parser_never_panics(text in mutate(include_str!("../presets/atlas-rail-speed-span.toml"))) {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets");
        if let Err(e) = spec::parse_any(&text, "r.toml", Some(&dir)) {
            prop_assert!(e.to_string().starts_with("r.toml"), "{}", e);
        }
    }

    #[test]
    fn trigger_spec_parser_never_panics(text in mutate(include_str!("../presets/atlas-trigger-mu-ks.toml"))) {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets");
        if let Err(e) = spec::parse_any(&text, "g.toml", Some(&dir)) {
            prop_assert!(e.to_string().starts_with("g.toml"), "{}", e);
        }
    }

    #[test]
    fn tolerance_spec_parsers_never_panic_and_name_the_file(
        design in mutate(include_str!("../presets/tolerance-design.toml")),
        sweep in mutate(include_str!("../presets/tolerance-mu-gamma.toml")),
    ) {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets");
        for text in [&design, &sweep] {
            if let Err(e) = pantoscope::tolerance::spec::parse(text, "t.toml", Some(&dir)) {
                prop_assert!(e.to_string().starts_with("t.toml"), "{}", e);
            }
        }
    }

    /// `compare`, `tolerance` and `criticality` name designs as `preset:key=value,...`.
    #[test]
    fn design_strings_never_panic_and_name_what_is_wrong(
        preset in prop_oneof![Just("frame-flutter"), Just("double-mass"), Just("spam"), Just("")],
        sets in prop::collection::vec((prop_oneof![Just("mu"), Just("ks"), Just("gamma"), Just("a_mm"), Just("spam"), Just("")], value()), 0..3),
        sep in prop_oneof![Just(":"), Just("::"), Just(",")],
    ) {
        let tail: Vec<String> = sets.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let design = format!("{preset}{sep}{}", tail.join(","));
        if let Err(e) = preset::load_design(&design) {
            // The message starts with what the user typed: the design, or its preset's name.
            let m = e.to_string();
            prop_assert!(m.starts_with(&format!("design `{design}`: ")) || m.starts_with(&format!("{}:", design.split(':').next().unwrap())), "{design}: {m}");
        }
    }

    #[test]
    fn data_file_parsers_never_panic_and_name_the_file(
        header in prop::collection::vec(
            prop_oneof![
                Just("frequency_hz"), Just("magnitude"), Just("phase_deg"), Just("real"), Just("imag"),
                Just("mu"), Just("observed"), Just("a_mm"), Just("a"), Just("t_s"), Just("contact_force_n"),
                Just("contact_loss"), Just("in_contact"), Just("joint_fx_n"), Just("joint_fz_n"), Just("spam"),
            ],
            1..5,
        ),
        rows in prop::collection::vec(prop::collection::vec(value(), 1..6), 0..6),
    ) {
        let mut text = header.join(",") + "\n";
        for r in &rows {
            text += &(r.join(",") + "\n");
        }
        let model = preset::load("frame-flutter").unwrap();
        let named = |e: &dataset::DataError| e.to_string().starts_with("x.csv");
        if let Err(e) = dataset::parse_frf("x.csv", &text) { prop_assert!(named(&e), "{}", e); }
        if let Err(e) = dataset::parse_campaign("x.csv", &text, &model) { prop_assert!(named(&e), "{}", e); }
        if let Err(e) = dataset::parse_history("x.csv", &text) { prop_assert!(named(&e), "{}", e); }
    }
}

/// Texts a user's names, descriptions, paths and CSV fields may hold, the hostile ones first.
fn page_text() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("</script><script>alert(1)</script>".to_string()),
        Just("<!--<script>".to_string()),
        Just("<script>".to_string()),
        Just("\u{2028}\u{2029}".to_string()),
        Just("\"'&amp;<b>".to_string()),
        Just("]]>--></x>".to_string()),
        Just("javascript:alert(1)".to_string()),
        "[ -~]{0,24}",
        ".{0,12}",
    ]
}

fn run(dir: &Path, args: &[String]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_pantoscope"))
        .args(args)
        .current_dir(dir)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap()
}

/// Option values as typed: odd ones, and ones in the ranges where the commands stay cheap.
fn number(cheap: std::ops::Range<f64>) -> impl Strategy<Value = String> {
    // Mostly admissible values, so that runs are exercised too, not only refusals.
    prop_oneof![
        1 => Just("nan".to_string()),
        1 => Just("-1e-4".to_string()),
        1 => Just("0".to_string()),
        1 => Just("1e308".to_string()),
        1 => Just("-5".to_string()),
        1 => Just("x".to_string()),
        14 => cheap.prop_map(|v| format!("{v}")),
    ]
}

/// A command line and what an admitted run writes (the `--out` folder, if any).
fn command_line() -> impl Strategy<Value = (Vec<String>, Option<&'static str>)> {
    let keys = prop_oneof![
        Just("mu"),
        Just("ks"),
        Just("gamma"),
        Just("a"),
        Just("alpha"),
        Just("beta_n_s_per_m"),
        Just("mh_kg"),
        Just("speed"),
        Just("stribeck_a"),
        Just("wire_amplitude_mm"),
        Just("rayleigh_a1_s"),
        Just("spam"),
    ];
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<String>>();
    prop_oneof![
        (keys.clone(), value()).prop_map(move |(k, v)| {
            (s(&["modes", "--preset", "frame-flutter", "--set", &format!("{k}={v}")]), None)
        }),
        (number(1e-9..0.1), number(0.1..3.0)).prop_map(move |(tol, mu_max)| {
            (s(&["boundary", "--preset", "frame-flutter", "--side", "kb", "--tol", &tol, "--mu-max", &mu_max]), None)
        }),
        (number(0.1..10.0), number(10.0..300.0), number(16.0..400.0)).prop_map(move |(a, b, n)| {
            let n = n.split('.').next().unwrap_or("").to_string();
            (
                s(&["frf", "--preset", "frame-flutter", "--fmin", &a, "--fmax", &b, "--points", &n, "--out", "o"]),
                Some("o"),
            )
        }),
        (number(0.5..1.0), number(2e-4..1e-3), number(1e-4..0.1), keys, value()).prop_map(
            move |(t, dt, kick, k, v)| {
                (
                    s(&[
                        "simulate",
                        "--preset",
                        "frame-flutter",
                        "--t",
                        &t,
                        "--dt",
                        &dt,
                        "--kick",
                        &kick,
                        "--set",
                        &format!("{k}={v}"),
                        "--out",
                        "o",
                    ]),
                    Some("o"),
                )
            }
        ),
        (number(1.0..60.0), number(1e-4..5e-4)).prop_map(move |(v, dt)| {
            (
                s(&[
                    "rail",
                    "--preset",
                    "rail-thesis-1dof",
                    "--speed",
                    &v,
                    "--dt",
                    &dt,
                    "--set",
                    "n_spans=4",
                    "--set",
                    "run_in_spans=1",
                    "--set",
                    "run_out_spans=1",
                    "--out",
                    "o",
                ]),
                Some("o"),
            )
        }),
        (number(0.0..3.0), number(0.0..100.0)).prop_map(move |(noise, seed)| {
            let seed = seed.split('.').next().unwrap_or("").to_string();
            (s(&["synth", "--preset", "frame-flutter", "--noise", &noise, "--seed", &seed, "--out", "o"]), Some("o"))
        }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(120), ..ProptestConfig::default() })]

    #[test]
    fn cli_options_are_refused_clearly_or_run(line in command_line()) {
        let (args, out) = line;
        let dir = tempfile::tempdir().unwrap();
        let o = run(dir.path(), &args);
        let err = String::from_utf8_lossy(&o.stderr);
        prop_assert!(!err.contains("panicked"), "{args:?}: {err}");
        match o.status.code() {
            Some(0) => {
                if let Some(out) = out {
                    prop_assert!(dir.path().join(out).join(".pantoscope-manifest.json").exists(), "{args:?}: no complete output set");
                }
            }
            Some(2) => {
                prop_assert!(err.starts_with("error:"), "{args:?}: {err}");
                if let Some(out) = out {
                    prop_assert!(!dir.path().join(out).exists(), "{args:?}: a refused run left {out}");
                }
                let leftovers = std::fs::read_dir(dir.path()).unwrap().count();
                prop_assert_eq!(leftovers, 0, "{:?}: a refused run left files", args);
            }
            c => prop_assert!(false, "{args:?}: exit {c:?}: {err}"),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(256), ..ProptestConfig::default() })]

    /// A page whose every text field is hostile: still exactly the page's own three scripts,
    /// no comment opened, and the data block parses back to the texts as given.
    #[test]
    fn texts_in_a_page_stay_text(
        title in page_text(),
        line in page_text(),
        axis in page_text(),
        label in page_text(),
        cell in page_text(),
        file in page_text(),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let page = viewer::Page {
            title: title.clone(),
            lines: vec![line],
            maps: vec![viewer::MapSet {
                title: title.clone(),
                axes: vec![viewer::ViewAxis { name: axis.clone(), unit: label.clone(), values: vec![0.0, 1.0], log: false }],
                quantities: vec![viewer::Quantity {
                    key: "q".into(),
                    label: label.clone(),
                    scale: pantoscope::render::heatmap::Scale::Sequential { lo: 0.0, hi: 1.0, label: label.clone() },
                }],
                panels: vec![viewer::MapPanel {
                    title: title.clone(),
                    columns: vec![
                        viewer::Column { key: "q".into(), label: label.clone(), values: viewer::Values::Num(vec![0.5, f64::NAN]) },
                        viewer::Column { key: "t".into(), label: label.clone(), values: viewer::Values::Text(vec![cell.clone(), String::new()]) },
                    ],
                    curves: Vec::new(),
                    source: None,
                }],
                points: Vec::new(),
            }],
            files: vec![format!("{file}.png"), format!("{file}.json")],
        };
        let h = viewer::html(&page, dir.path());
        let lower = h.to_ascii_lowercase();
        prop_assert_eq!(lower.matches("<script").count(), 3, "{}", h);
        prop_assert_eq!(lower.matches("</script").count(), 3);
        prop_assert!(!h.contains("<!--"));
        let start = h.find("<script type=\"application/json\" id=\"data\">").unwrap();
        let body = &h[start..];
        let body = &body[body.find('>').unwrap() + 1..body.find("</script>").unwrap()];
        let data: serde_json::Value = serde_json::from_str(body).unwrap();
        let map = &data["maps"][0];
        prop_assert_eq!(map["title"].as_str(), Some(title.as_str()));
        prop_assert_eq!(map["axes"][0]["name"].as_str(), Some(axis.as_str()));
        prop_assert_eq!(map["panels"][0]["columns"][0]["label"].as_str(), Some(label.as_str()));
        prop_assert_eq!(map["panels"][0]["columns"][1]["strings"][0].as_str(), Some(cell.as_str()));
    }
}

#[test]
fn equal_inputs_give_equal_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let args: Vec<String> = ["modes", "--preset", "frame-flutter", "--set", "mu=-0.85", "--set", "gamma=0.7", "--json"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let (a, b) = (run(dir.path(), &args), run(dir.path(), &args));
    assert!(a.status.success());
    assert_eq!(a.stdout, b.stdout);
}
