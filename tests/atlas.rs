//! Atlases: the seed's maps from the bundled specs, sharding, PNG pixels, bad specs.

use std::path::Path;
use std::process::Command;

use pantoscope::atlas::{self, spec, Shard};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pantoscope"))
}

fn spec_text(axes: &str) -> String {
    format!("[atlas]\nname = \"t\"\npreset = \"frame-flutter\"\n\n{axes}\n[run]\nnonlinear = false\n")
}

fn err(axes: &str) -> String {
    spec::parse(&spec_text(axes), "bad.toml", None).unwrap_err().to_string()
}

#[test]
fn mu_a_atlas_shows_the_kb_boundary_at_minus_0_70_for_every_a() {
    let mut sweep = spec::load(Path::new("presets/atlas-mu-a.toml")).unwrap();
    sweep.run.nonlinear = false;
    let (cells, _) = atlas::run(&sweep, None, Shard::WHOLE, |_, _| {}).unwrap();
    let kb = atlas::kb_boundaries(&sweep, &cells);
    assert_eq!(kb.len(), 21);
    for (a, mu) in kb {
        let mu = mu.unwrap_or_else(|| panic!("no boundary at a = {a}"));
        assert!((mu + 0.70).abs() < 0.02, "KB boundary {mu} at a = {a} mm");
    }
    // KF half stable everywhere.
    let idx = |c: &atlas::CellResult| sweep.index(c.cell);
    assert!(cells.iter().filter(|c| sweep.axes[0].values[idx(c)[0]] > 0.0).all(|c| c.linear_re < 0.0));
}

#[test]
fn stiffer_shaft_moves_the_atlas_boundary_out() {
    let mut sweep = spec::load(Path::new("presets/atlas-mu-ks.toml")).unwrap();
    sweep.run.nonlinear = false;
    let (cells, _) = atlas::run(&sweep, None, Shard::WHOLE, |_, _| {}).unwrap();
    let kb = atlas::kb_boundaries(&sweep, &cells);
    let above: Vec<(f64, f64)> =
        kb.iter().filter(|k| k.0 > 5e5).map(|k| (k.0, k.1.expect("boundary on the grid"))).collect();
    assert!(above.len() >= 10);
    for w in above.windows(2) {
        assert!(w[1].1 < w[0].1, "boundary {} at k_s {} not beyond {} at {}", w[1].1, w[1].0, w[0].1, w[0].0);
    }
}

#[test]
fn sharded_and_merged_equals_unsharded() {
    let dir = tempfile::tempdir().unwrap();
    let spec_path = dir.path().join("s.toml");
    std::fs::write(
        &spec_path,
        "[atlas]\nname = \"small\"\npreset = \"frame-flutter\"\n[[axis]]\nparam = \"mu\"\nfrom = -1.0\nto = 0.2\ncount = 7\n[[axis]]\nparam = \"gamma\"\nfrom = 0.6\nto = 1.2\ncount = 3\n[run]\nt_s = 1.0\ndt_s = 2e-4\n",
    )
    .unwrap();
    let run = |args: &[&str]| {
        let out = bin().args(args).current_dir(dir.path()).output().unwrap();
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    };
    run(&["atlas", "s.toml", "--out", "whole", "--backend", "cpu", "--quiet"]);
    for i in 0..3 {
        run(&[
            "atlas",
            "s.toml",
            "--out",
            &format!("shard{i}"),
            "--backend",
            "cpu",
            "--shard",
            &format!("{i}/3"),
            "--quiet",
        ]);
    }
    run(&["merge", "s.toml", "shard2", "shard0", "shard1", "--out", "merged"]);
    let a = std::fs::read(dir.path().join("whole/atlas.csv")).unwrap();
    let b = std::fs::read(dir.path().join("merged/atlas.csv")).unwrap();
    assert_eq!(
        String::from_utf8_lossy(&a),
        String::from_utf8_lossy(&b),
        "merged shards equal the whole atlas, byte for byte"
    );
    // Same inputs, same bytes.
    run(&["atlas", "s.toml", "--out", "again", "--backend", "cpu", "--quiet"]);
    assert_eq!(a, std::fs::read(dir.path().join("again/atlas.csv")).unwrap());
    // A missing shard is an error, not a smaller atlas.
    let out =
        bin().args(["merge", "s.toml", "shard0", "shard1", "--out", "bad"]).current_dir(dir.path()).output().unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("do not cover the grid"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn heatmap_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let spec_path = dir.path().join("s.toml");
    std::fs::write(
        &spec_path,
        "[atlas]\nname = \"px\"\npreset = \"frame-flutter\"\n[[axis]]\nparam = \"mu\"\nfrom = -1.2\nto = 1.2\ncount = 25\n[[axis]]\nparam = \"a_mm\"\nfrom = -20\nto = 20\ncount = 5\n[run]\nnonlinear = false\n",
    )
    .unwrap();
    let out = bin().args(["atlas", "s.toml", "--out", "o", "--quiet"]).current_dir(dir.path()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let img = image::open(dir.path().join("o/linear.png")).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (1010, 684), "panel 820x640 + legend 190, + title 44");
    // Strongly unstable cells (mu = -1.2, growth 9 1/s) are deep red at the left of the map;
    // stable KF cells are blue on the right.
    let (y_mid, row) = (360, |x: u32| img.get_pixel(x, 360).0);
    let _ = y_mid;
    let left = (80..110).map(row).find(|p| p[0] > 150 && p[1] < 60 && p[2] < 70);
    assert!(left.is_some(), "no unstable red at the left edge: {:?}", (80..110).map(row).collect::<Vec<_>>());
    let right = row(700);
    // (each side of the scale ends at its own extreme: the most stable cells are the darkest blue)
    assert!(right[2] > right[0] + 40 && right[2] > 80, "stable cell colour {right:?}");
    // Axes drawn: a run of dark pixels along the bottom axis line, where the layout record
    // says the plot ends.
    let layout = pantoscope::render::read_layout(&std::fs::read(dir.path().join("o/linear.png")).unwrap()).unwrap();
    let plot = layout.plots[0];
    let dark = (plot.x0..plot.x1)
        .filter(|&x| (plot.y1 - 2..plot.y1 + 3).any(|y| img.get_pixel(x as u32, y as u32).0.iter().all(|c| *c < 60)))
        .count();
    assert!(dark as i32 > plot.width() * 9 / 10, "x axis line: {dark} dark columns of {}", plot.width());
}

#[test]
fn bad_sweep_specs() {
    let axis = |p: &str, from: &str, to: &str, count: &str, extra: &str| {
        format!("[[axis]]\nparam = \"{p}\"\nfrom = {from}\nto = {to}\ncount = {count}\n{extra}\n")
    };
    assert!(err(&axis("zeta", "0", "1", "3", ""))
        .starts_with("bad.toml:6: unknown axis `zeta`: unknown parameter `zeta`: expected one of"));
    assert_eq!(
        err(&axis("mu", "0.5", "0.5", "4", "")),
        "bad.toml:7: axis `mu`: empty range from = to = 0.5 with count = 4"
    );
    assert_eq!(err(&axis("mu", "-1", "0", "0", "")), "bad.toml:9: axis `mu`: count = 0: expected 1 to 1000000");
    assert_eq!(
        err(&axis("mu", "-1", "1", "5", "spacing = \"log\"")),
        "bad.toml:7: axis `mu`: a log axis from -1 to 1 passes through zero: expected both ends of one sign"
    );
    let five: String = ["mu", "a_mm", "gamma", "ks", "kw_n_per_m"]
        .iter()
        .map(|p| axis(p, "1", "2", "2", ""))
        .collect::<Vec<_>>()
        .join("\n");
    let e = err(&five);
    assert!(e.contains("a 5th axis (`kw_n_per_m`): at most 4 axes are allowed"), "{e}");
    assert!(err("").contains("no [[axis]]: expected 1 to 4 axes"));
    assert!(
        err(&axis("mu", "-9", "0", "3", "")).contains("axis `mu`: mu = -9 is out of range"),
        "values checked like presets"
    );
    let big = format!("{}{}", axis("mu", "-1", "0", "10000", ""), axis("a_mm", "-1", "1", "10000", ""));
    assert_eq!(
        err(&big),
        "bad.toml: the grid has 10000 x 10000 cells: at most 50000000 fit in one atlas (split the sweep)"
    );
    let e = err(&axis("mu", "-1", "0", "3", "stride = 2"));
    assert!(e.contains("unknown field `stride`"), "{e}");
    // Through the CLI: exit code 2 and the file named.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("b.toml"), spec_text(&axis("mu", "-1", "0", "0", ""))).unwrap();
    let out = bin().args(["atlas", "b.toml", "--out", "o"]).current_dir(dir.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr).trim(),
        "error: b.toml:9: axis `mu`: count = 0: expected 1 to 1000000"
    );
    assert!(!dir.path().join("o").exists());
}

#[test]
fn every_bundled_atlas_spec_parses() {
    for name in ["atlas-mu-a", "atlas-mu-ks", "atlas-mu-gamma", "atlas-4d"] {
        let s = spec::load(Path::new(&format!("presets/{name}.toml"))).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(s.cells() > 100, "{name}");
    }
    let s = spec::load(Path::new("presets/atlas-4d.toml")).unwrap();
    assert_eq!(s.axes.len(), 4);
    assert_eq!(s.axes[1].spacing, spec::Spacing::Log);
}

#[test]
fn compare_countermeasures() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("c.toml"),
        "[atlas]\nname = \"c\"\npreset = \"frame-flutter\"\n[[axis]]\nparam = \"mu\"\nfrom = -1.5\nto = 0.5\ncount = 21\n[[axis]]\nparam = \"a_mm\"\nfrom = -20\nto = 20\ncount = 3\n[run]\nnonlinear = false\n",
    )
    .unwrap();
    let out = bin()
        .args([
            "compare",
            "frame-flutter",
            "frame-flutter:ks=1e7",
            "frame-flutter:gamma=0.5",
            "--sweep",
            "c.toml",
            "--out",
            "o",
            "--quiet",
        ])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(dir.path().join("o/compare.csv")).unwrap();
    let rows: Vec<Vec<String>> = csv.lines().skip(1).map(|l| l.split(',').map(String::from).collect()).collect();
    let kb: Vec<f64> = rows.iter().map(|r| r[3].parse().unwrap()).collect();
    let stable: Vec<f64> = rows.iter().map(|r| r[1].parse().unwrap()).collect();
    assert!((kb[0] + 0.698).abs() < 0.002 && (kb[1] + 0.90).abs() < 0.01 && (kb[2] + 1.08).abs() < 0.01, "{kb:?}");
    assert!(stable[1] > stable[0] && stable[2] > stable[0], "countermeasures enlarge the stable region: {stable:?}");
    for f in ["compare_linear.png", "compare_difference.png", "compare.json"] {
        assert!(dir.path().join("o").join(f).exists(), "{f}");
    }
    let bad = bin()
        .args(["compare", "frame-flutter", "double-mass", "--sweep", "c.toml", "--out", "x"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("double-mass: has no parameter `a_mm`"),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
}

#[test]
fn measured_points_overlay_and_their_errors() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("s.toml"),
        "[atlas]\nname = \"m\"\npreset = \"frame-flutter\"\n[[axis]]\nparam = \"mu\"\nfrom = -1.5\nto = 0.5\ncount = 21\n[[axis]]\nparam = \"a_mm\"\nfrom = -20\nto = 20\ncount = 5\n[run]\nnonlinear = false\n",
    )
    .unwrap();
    std::fs::write(dir.path().join("p.csv"), "mu,a,observed\n-0.9,0,unstable\n-0.4,0,stable\n").unwrap();
    let out = bin()
        .args(["atlas", "s.toml", "--out", "o", "--measured", "p.csv", "--quiet"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let plain = bin().args(["atlas", "s.toml", "--out", "q", "--quiet"]).current_dir(dir.path()).output().unwrap();
    assert!(plain.status.success());
    let a = image::open(dir.path().join("o/linear.png")).unwrap().to_rgb8();
    let b = image::open(dir.path().join("q/linear.png")).unwrap().to_rgb8();
    let differing = a.pixels().zip(b.pixels()).filter(|(x, y)| x != y).count();
    assert!(differing > 100, "the overlay draws markers ({differing} pixels differ)");
    std::fs::write(dir.path().join("bad.csv"), "mu,a_mm,observed\n-0.9,0,maybe\n").unwrap();
    let out = bin()
        .args(["atlas", "s.toml", "--out", "r", "--measured", "bad.csv"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr).trim(),
        "error: bad.csv:2: column `observed` = `maybe`: expected stable or unstable"
    );
}

#[test]
fn every_bundled_spec_round_trips_through_to_toml() {
    let mut n = 0;
    for entry in std::fs::read_dir("presets").unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if !name.starts_with("atlas-") {
            continue;
        }
        let sweep = spec::load_any(&path).unwrap();
        let text = sweep.spec().to_toml();
        let back = spec::parse_any(&text, "written.toml", path.parent())
            .unwrap_or_else(|e| panic!("{name}: the written spec does not parse: {e}\n{text}"));
        assert_eq!(back.spec(), sweep.spec(), "{name}: spec after the round trip\n{text}");
        let values =
            |s: &spec::AnySweep| s.axes().iter().map(|a| (a.param.clone(), a.values.clone())).collect::<Vec<_>>();
        assert_eq!(values(&back), values(&sweep), "{name}: axes after the round trip");
        n += 1;
    }
    assert!(n >= 5, "bundled atlas specs found: {n}");
}

#[test]
fn level_contours_follow_an_analytic_field() {
    // value = mu + a_mm / 100 on a 9 x 5 grid: the 0.25 contour is the line mu = 0.25 - a/100,
    // interpolated exactly on every crossed edge.
    let text = "[atlas]\nname = \"c\"\npreset = \"frame-flutter\"\n[[axis]]\nparam = \"mu\"\nfrom = -1.0\nto = 1.0\ncount = 9\n[[axis]]\nparam = \"a_mm\"\nfrom = -20\nto = 20\ncount = 5\n[run]\nnonlinear = false\n";
    let sweep = pantoscope::atlas::spec::parse(text, "c.toml", None).unwrap();
    let value = |c: usize| {
        let i = sweep.index(c);
        sweep.axes[0].values[i[0]] + sweep.axes[1].values[i[1]] / 100.0
    };
    let cs = pantoscope::atlas::boundary::contours(&sweep, &value, 0.25);
    assert_eq!(cs.len(), 1, "{cs:?}");
    assert!(cs[0].points.len() >= 5, "{:?}", cs[0].points);
    for &(mu, a) in &cs[0].points {
        assert!((mu + a / 100.0 - 0.25).abs() < 1e-9, "({mu}, {a}) off the contour");
    }
    // No level inside the range: no contour.
    assert!(pantoscope::atlas::boundary::contours(&sweep, &value, 5.0).is_empty());
}

#[test]
fn a_datasets_campaign_csv_overlays_an_atlas_as_it_is() {
    // A rig campaign has condition columns (ks, gamma) and may lack the sweep's second axis: rows
    // at the sweep's conditions are drawn (a missing axis column is the sweep's own value), rows
    // measured elsewhere are left out and said so; it was refused for lacking a column.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    std::fs::write(
        p.join("s.toml"),
        "[atlas]\nname = \"m\"\npreset = \"frame-flutter\"\n[[axis]]\nparam = \"mu\"\nfrom = -1.2\nto = 0.4\ncount = 9\n[[axis]]\nparam = \"a_mm\"\nfrom = -20\nto = 20\ncount = 3\n[run]\nnonlinear = false\n",
    )
    .unwrap();
    std::fs::write(
        p.join("campaign.csv"),
        "mu,a_mm,ks_n_per_m,gamma,observed,frequency_hz\n-0.9,0,500000,1,unstable,10.0\n-0.4,15,500000,1,stable,\n-0.9,0,1500000,1,stable,\n-0.8,0,500000,0.5,stable,\n",
    )
    .unwrap();
    std::fs::write(p.join("mu-only.csv"), "mu,observed\n-0.9,unstable\n-0.3,stable\n").unwrap();
    let run = |csv: &str, out: &str| {
        let o = bin().args(["atlas", "s.toml", "--out", out, "--measured", csv]).current_dir(p).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p.join(out).join("atlas.json")).unwrap()).unwrap();
        (String::from_utf8_lossy(&o.stderr).into_owned(), json)
    };
    let (stderr, _) = run("campaign.csv", "c");
    assert!(stderr.contains("2 of 4 rows measured at other conditions than this sweep's: not drawn"), "{stderr}");
    let layout = pantoscope::render::read_layout(&std::fs::read(p.join("c/linear.png")).unwrap()).unwrap();
    let legend: Vec<&str> = layout.texts.iter().map(|t| t.text.as_str()).collect();
    assert!(legend.iter().any(|t| t.contains("unstable")) && legend.iter().any(|t| t.contains("stable")), "{legend:?}");
    let (stderr, _) = run("mu-only.csv", "m");
    assert!(!stderr.contains("not drawn"), "{stderr}");
}

/// The bundled example for `atlas --measured` (the README's line) loads on the mu x gamma
/// sweep it is written for: every row drawn (none left out as measured elsewhere), both
/// classes present, and the overlay on the figure.
#[test]
fn the_bundled_measured_example_overlays_the_mu_gamma_atlas() {
    let dir = tempfile::tempdir().unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let example = format!("{root}/presets/measured-example.csv");
    let text = std::fs::read_to_string(&example).unwrap();
    let rows: Vec<&str> = text.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()).skip(1).collect();
    assert!(rows.iter().any(|r| r.contains(",unstable")) && rows.iter().any(|r| r.contains(",stable")), "{rows:?}");
    let out = bin()
        .args(["atlas", &format!("{root}/presets/atlas-mu-gamma.toml"), "--linear-only", "--measured", &example])
        .args(["--out", "ex"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("other conditions"), "rows were left out: {stderr}");
    let plain = bin()
        .args(["atlas", &format!("{root}/presets/atlas-mu-gamma.toml"), "--linear-only", "--out", "plain", "--quiet"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(plain.status.success());
    let a = image::open(dir.path().join("ex/linear.png")).unwrap().to_rgb8();
    let b = image::open(dir.path().join("plain/linear.png")).unwrap().to_rgb8();
    let differing = a.pixels().zip(b.pixels()).filter(|(x, y)| x != y).count();
    assert!(differing > 30 * rows.len(), "{} points drawn: only {differing} pixels differ", rows.len());
    let readme = std::fs::read_to_string(format!("{root}/README.md")).unwrap();
    assert!(readme.contains("--measured presets/measured-example.csv"), "the README shows the example");
}
