//! Adaptive refinement of atlases: the refined atlas' classes equal the fully integrated one's,
//! far fewer cells are integrated, and shards merge to exactly the unsharded refined atlas.

use std::path::Path;
use std::process::Command;

use pantoscope::atlas::{self, refine::UNDECIDED_BAND_PER_S, spec, CellResult, Shard};
use pantoscope::backend::cpu::CpuBackend;
use pantoscope::Precision;

fn scaled(spec_file: &str, counts: &[usize], t_s: Option<f64>) -> spec::Sweep {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets").join(spec_file);
    let mut text = std::fs::read_to_string(&path).unwrap();
    let mut k = 0;
    text = text
        .lines()
        .map(|l| {
            if l.starts_with("count = ") && k < counts.len() {
                k += 1;
                format!("count = {}", counts[k - 1])
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let mut s = spec::parse(&text, spec_file, path.parent()).unwrap();
    if let Some(t) = t_s {
        s.run.t_s = t;
    }
    s
}

/// Cells whose class differs between two atlases of one grid, and whether each lies within the
/// undecided band in the full one.
fn differences(full: &[CellResult], refined: &[CellResult]) -> Vec<(usize, bool)> {
    let class = |c: &CellResult| c.outcome.map(|o| o.class);
    full.iter()
        .zip(refined)
        .filter(|(a, b)| class(a) != class(b))
        .map(|(a, _)| (a.cell, a.outcome.is_some_and(|o| o.growth_rate_per_s.abs() < UNDECIDED_BAND_PER_S)))
        .collect()
}

fn compare(spec_file: &str, counts: &[usize], t_s: Option<f64>, levels: u32) -> (usize, usize) {
    let cpu = CpuBackend::new(Precision::F32);
    let mut sweep = scaled(spec_file, counts, t_s);
    let (full, _) = atlas::run(&sweep, Some(&cpu), Shard::WHOLE, |_, _| {}).unwrap();
    sweep.run.refine = Some(levels);
    let (refined, _) = atlas::run(&sweep, Some(&cpu), Shard::WHOLE, |_, _| {}).unwrap();
    let diff = differences(&full, &refined);
    let outside: Vec<_> = diff.iter().filter(|d| !d.1).collect();
    assert!(outside.is_empty(), "{spec_file}: cells differing outside the undecided band: {outside:?}");
    assert!(diff.len() * 1000 <= full.len(), "{spec_file}: {} cells differ", diff.len());
    let integrated = refined.iter().filter(|c| c.resolution.is_some_and(|r| !r.inferred())).count();
    // Linear results are computed everywhere and are the same.
    for (a, b) in full.iter().zip(&refined) {
        assert_eq!(a.linear_re.to_bits(), b.linear_re.to_bits());
    }
    (integrated, full.len())
}

#[test]
fn a_refined_atlas_has_the_classes_of_the_full_one() {
    let (integrated, cells) = compare("atlas-mu-a.toml", &[65, 17], Some(2.0), 3);
    assert!(integrated * 4 < cells, "{integrated} of {cells} cells integrated");
}

#[test]
#[ignore = "slow: every bundled atlas at 128 x 128 (and the 4-D one) in full and refined, ~2 min; cargo test --release -- --include-ignored"]
fn every_bundled_atlas_refined_at_128_has_the_full_atlas_classes() {
    for (spec_file, counts) in [
        ("atlas-mu-a.toml", vec![128, 128]),
        ("atlas-mu-ks.toml", vec![128, 128]),
        ("atlas-mu-gamma.toml", vec![128, 128]),
        ("atlas-4d.toml", vec![33, 17, 9, 5]),
    ] {
        let (integrated, cells) = compare(spec_file, &counts, None, 4);
        eprintln!("{spec_file} {counts:?}: {integrated} of {cells} cells integrated");
        assert!(integrated * 4 < cells, "{spec_file}: {integrated} of {cells} cells integrated");
    }
}

fn pantoscope(dir: &Path, args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_pantoscope")).args(args).current_dir(dir).output().unwrap();
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn refined_shards_merge_to_the_unsharded_refined_atlas() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    let spec_text = "[atlas]\nname = \"r\"\npreset = \"frame-flutter\"\n[[axis]]\nparam = \"mu\"\nfrom = -1.2\nto = 0.4\ncount = 41\n[[axis]]\nparam = \"gamma\"\nfrom = 0.5\nto = 1.5\ncount = 9\n[run]\nt_s = 1.0\ndt_s = 2e-4\nrefine = 3\n";
    std::fs::write(p.join("r.toml"), spec_text).unwrap();
    pantoscope(p, &["atlas", "r.toml", "--backend", "cpu", "--out", "whole", "--quiet"]);
    for i in 0..3 {
        pantoscope(
            p,
            &[
                "atlas",
                "r.toml",
                "--backend",
                "cpu",
                "--shard",
                &format!("{i}/3"),
                "--out",
                &format!("s{i}"),
                "--quiet",
            ],
        );
    }
    pantoscope(p, &["merge", "r.toml", "s0", "s1", "s2", "--out", "merged"]);
    let whole = std::fs::read(p.join("whole/atlas.csv")).unwrap();
    assert_eq!(whole, std::fs::read(p.join("merged/atlas.csv")).unwrap(), "merge equals the unsharded refined atlas");
    let csv = String::from_utf8(whole).unwrap();
    assert!(csv.lines().next().unwrap().ends_with(",inferred,level,error"));
    let inferred = csv.lines().skip(1).filter(|l| l.contains(",true,")).count();
    assert!(inferred > 100, "{inferred} cells inferred");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("whole/atlas.json")).unwrap()).unwrap();
    let r = &meta["refinement"];
    assert_eq!(r["integrated_cells"].as_u64().unwrap() + r["inferred_cells"].as_u64().unwrap(), 41 * 9);
    // The --refine option does what the spec's [run] refine does.
    std::fs::write(p.join("plain.toml"), spec_text.replace("refine = 3\n", "")).unwrap();
    pantoscope(p, &["atlas", "plain.toml", "--refine", "3", "--backend", "cpu", "--out", "opt", "--quiet"]);
    let opt = std::fs::read_to_string(p.join("opt/atlas.csv")).unwrap();
    assert_eq!(opt, csv);
}

#[test]
fn boundary_curves_are_exact_crossings_not_cell_edges() {
    use pantoscope::linear::boundary::{refined_abs_mu, BoundaryOptions};
    let text = "[atlas]\nname = \"b\"\npreset = \"frame-flutter\"\n[[axis]]\nparam = \"mu\"\nfrom = -1.2\nto = 1.2\ncount = 25\n[[axis]]\nparam = \"gamma\"\nfrom = 0.5\nto = 1.5\ncount = 5\n[run]\nnonlinear = false\n";
    let sweep = spec::parse(text, "b.toml", None).unwrap();
    let (cells, _) = atlas::run(&sweep, None, Shard::WHOLE, |_, _| {}).unwrap();
    let curves = pantoscope::atlas::boundary::curves(&sweep, &cells);
    let kb: Vec<_> = curves.iter().filter(|c| c.kind == "linear" && c.branch == "KB").collect();
    assert_eq!(kb.len(), 1, "one KB polyline: {curves:?}");
    let on_rows: Vec<_> = kb[0]
        .points
        .iter()
        .zip(&kb[0].frequency_hz)
        .filter(|(p, _)| [0.5, 0.75, 1.0, 1.25, 1.5].contains(&p.1))
        .collect();
    assert_eq!(on_rows.len(), 5, "one crossing along mu per gamma row: {:?}", kb[0].points);
    for (&(mu, gamma), &f) in on_rows {
        let m = pantoscope::load_preset("frame-flutter").unwrap().with("gamma", gamma).unwrap();
        let exact = refined_abs_mu(&m, pantoscope::Side::Kb, BoundaryOptions::default()).unwrap().unwrap();
        assert!((mu + exact).abs() < 1e-6, "gamma {gamma}: curve {mu}, boundary {}", -exact);
        assert!((5.0..15.0).contains(&f), "flutter frequency {f}");
        // Not a cell edge: the grid steps by 0.1 in mu.
        assert!(((mu + 1.2) / 0.1 - ((mu + 1.2) / 0.1).round()).abs() > 1e-3, "{mu}");
    }
    // Every point of the polyline, along mu or along gamma, lies on the boundary itself.
    for &(mu, gamma) in &kb[0].points {
        let sys = pantoscope::load_preset("frame-flutter")
            .unwrap()
            .with("gamma", gamma)
            .unwrap()
            .with("mu", mu)
            .unwrap()
            .system()
            .unwrap();
        let g = pantoscope::linear::max_growth_rate(&sys).unwrap();
        assert!(g.abs() < 1e-6, "growth {g} at mu {mu}, gamma {gamma}");
    }
    let csv = pantoscope::atlas::boundary::csv(&sweep, &curves);
    assert!(csv.starts_with("kind,branch,polyline,point,mu,gamma,frequency_hz\nlinear,KB,0,0,"), "{csv}");
}
