//! Every PNG kind the commands write keeps the figure rules: a title inside the image, legends
//! and data labels off the data, no overlapping texts, units on every axis
//! (`render::layout::Layout::violations`, read back from the layout record in each PNG); and
//! what the picture means, read off its pixels (`meaning`: text contrast, region labels on
//! their side of mu = 0).

use std::path::{Path, PathBuf};
use std::process::Command;

fn run(cwd: &Path, args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_pantoscope")).args(args).current_dir(cwd).output().unwrap();
    assert!(out.status.success(), "{args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
}

fn pngs(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            pngs(&p, out);
        } else if p.extension().is_some_and(|e| e == "png") {
            out.push(p);
        }
    }
}

/// Check every PNG under `dir` and that each expected file is among them.
fn check(dir: &Path, expected: &[&str]) {
    let mut files = Vec::new();
    pngs(dir, &mut files);
    let names: Vec<String> =
        files.iter().map(|f| f.strip_prefix(dir).unwrap().to_string_lossy().replace('\\', "/")).collect();
    for e in expected {
        assert!(names.iter().any(|n| n == e), "{e} was not written; got {names:?}");
    }
    let mut problems = Vec::new();
    for (f, n) in files.iter().zip(&names) {
        let bytes = std::fs::read(f).unwrap();
        let layout = pantoscope::render::read_layout(&bytes).unwrap_or_else(|| panic!("{n} carries no layout record"));
        problems.extend(layout.violations().into_iter().map(|v| format!("{n}: {v}")));
        problems.extend(meaning(&bytes, &layout).into_iter().map(|v| format!("{n}: {v}")));
    }
    assert!(problems.is_empty(), "{} figure rule(s) broken:\n{}", problems.len(), problems.join("\n"));
}

/// WCAG relative luminance of an sRGB pixel.
fn luminance(p: [u8; 3]) -> f64 {
    let lin = |c: u8| {
        let c = c as f64 / 255.0;
        if c <= 0.03928 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    0.2126 * lin(p[0]) + 0.7152 * lin(p[1]) + 0.0722 * lin(p[2])
}

/// Checks of what the picture means, read off the pixels and the plots' data extents rather
/// than the renderer's account of itself: every text's contrast against the pixels under it
/// (WCAG ratio >= 4.5, text = the darkest 5 % of its box, ground = the brightest 10 %), and
/// every KB / KF region label inside its half of the plane (the sign of mu under its box).
fn meaning(png: &[u8], layout: &pantoscope::render::Layout) -> Vec<String> {
    let img = image::load_from_memory(png).unwrap().to_rgb8();
    let mut v = Vec::new();
    for t in &layout.texts {
        let r = t.rect;
        let mut l: Vec<f64> = (r.y0.max(0)..r.y1.min(img.height() as i32))
            .flat_map(|y| (r.x0.max(0)..r.x1.min(img.width() as i32)).map(move |x| (x, y)))
            .map(|(x, y)| luminance(img.get_pixel(x as u32, y as u32).0))
            .collect();
        if l.len() < 20 {
            continue;
        }
        l.sort_by(|a, b| a.total_cmp(b));
        let (ink, ground) = (l[l.len() / 20], l[l.len() * 9 / 10]);
        let ratio = (ground + 0.05) / (ink + 0.05);
        if ratio < 4.5 {
            v.push(format!(
                "{:?} text {:?} at {:?} has contrast {ratio:.2} against its ground (< 4.5)",
                t.role, t.text, r
            ));
        }
    }
    for t in layout.texts.iter().filter(|t| t.role == pantoscope::render::TextRole::Label) {
        let side = if t.text.starts_with("KB") {
            -1.0
        } else if t.text.starts_with("KF") {
            1.0
        } else {
            continue;
        };
        let Some(e) = layout.extents.iter().find(|e| t.rect.inside(&e.rect)) else {
            v.push(format!("region label {:?} at {:?} lies in no plot", t.text, t.rect));
            continue;
        };
        let (a, b) = (e.x_at(t.rect.x0), e.x_at(t.rect.x1));
        let inside = if side < 0.0 { a.max(b) <= 0.0 } else { a.min(b) >= 0.0 };
        if !inside {
            v.push(format!("region label {:?} spans mu {a:.3}..{b:.3}: not inside its side of mu = 0", t.text));
        }
    }
    v
}

#[test]
fn line_figures_keep_the_layout_rules() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let root = env!("CARGO_MANIFEST_DIR");
    let preset = |n: &str| format!("{root}/presets/{n}.toml");
    run(p, &["frf", "--preset", &preset("double-mass"), "--out", "frf"]);
    run(
        p,
        &[
            "track",
            "--preset",
            &preset("frame-flutter"),
            "--param",
            "ks",
            "--from",
            "2e5",
            "--to",
            "1e7",
            "--out",
            "track",
        ],
    );
    run(p, &["simulate", "--preset", &preset("frame-flutter"), "--set", "mu=-0.9", "--t", "3", "--out", "sim"]);
    run(
        p,
        &[
            "scan",
            "--preset",
            &preset("frame-flutter"),
            "--from",
            "-1.2",
            "--to",
            "1.2",
            "--count",
            "25",
            "--out",
            "scan",
        ],
    );
    run(p, &["rail", "--preset", &preset("rail-thesis-1dof"), "--speed", "50", "--out", "rail"]);
    run(p, &["criticality", "--design", &preset("frame-flutter"), "--out", "crit"]);
    // A deep data path: titles name the file, not where it lies.
    let deep = "data/a/rather/deep/folder/of/rig/measurements/from/the/test/campaign/of/2026";
    run(
        p,
        &[
            "synth",
            "--preset",
            &preset("frame-flutter"),
            "--effect",
            "plate_stiffness=0.5",
            "--noise",
            "1",
            "--seed",
            "7",
            "--out",
            deep,
        ],
    );
    run(p, &["mu-estimate", "--data", deep, "--out", "mu"]);
    run(p, &["replay", "--data", deep, "--preset", &preset("double-mass"), "--out", "rp"]);
    run(p, &["diagnose", "--data", deep, "--preset", &preset("frame-flutter"), "--out", "dx"]);
    check(
        p,
        &[
            "frf/frf.png",
            "track/track.png",
            "sim/history.png",
            "scan/scan.png",
            "rail/rail.png",
            "rail/spectrum.png",
            "crit/criticality.png",
            "mu/mu-0.png",
            "rp/frf-0.png",
            "rp/campaign-0.png",
            "rp/history-0.png",
            "dx/before-frf-0.png",
            "dx/after-frf-0.png",
            "dx/before-campaign-0.png",
            "dx/after-campaign-0.png",
            "dx/before-history-0.png",
            "dx/after-history-0.png",
        ],
    );
    let t = std::fs::read(p.join("dx/before-campaign-0.png")).unwrap();
    let layout = pantoscope::render::read_layout(&t).unwrap();
    let title: String =
        layout.texts.iter().filter(|t| t.role == pantoscope::render::TextRole::Title).map(|t| t.text.clone()).collect();
    assert!(title.starts_with("campaign.csv:") && !title.contains("/"), "{title}");
}

#[test]
#[ignore = "slow tier: atlases, compare, trigger, tolerance and sensitivity maps (about a minute)"]
fn heatmap_figures_keep_the_layout_rules() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let root = env!("CARGO_MANIFEST_DIR");
    let spec = |n: &str| format!("{root}/presets/{n}.toml");
    let ff = spec("frame-flutter");
    run(p, &["atlas", &spec("atlas-mu-gamma"), "--out", "atlas"]);
    run(
        p,
        &[
            "compare",
            &ff,
            &format!("{ff}:ks=1e7"),
            &format!("{ff}:gamma=0.5"),
            "--sweep",
            &spec("atlas-mu-a"),
            "--out",
            "cm",
        ],
    );
    run(p, &["trigger", &spec("atlas-trigger-mu-ks"), "--out", "trigger"]);
    run(p, &["tolerance", &spec("tolerance-mu-gamma"), "--out", "tol"]);
    run(p, &["tolerance", &spec("tolerance-design"), "--out", "told"]);
    run(p, &["sensitivity", &spec("tolerance-design"), "--out", "sobol"]);
    run(p, &["atlas", &spec("atlas-rail-speed-span"), "--out", "railatlas"]);
    run(p, &["atlas", &spec("atlas-4d"), "--out", "4d"]);
    run(p, &["criticality", "--sweep", &spec("atlas-mu-gamma"), "--points", "4", "--out", "crit-sweep"]);
    check(
        p,
        &[
            "atlas/linear.png",
            "atlas/class.png",
            "atlas/contact_loss.png",
            "atlas/disagreement.png",
            "cm/compare_linear.png",
            "cm/compare_difference.png",
            "trigger/trigger.png",
            "tol/probability.png",
            "sobol/sensitivity.png",
            "railatlas/filtered_std.png",
            "4d/linear.png",
            "crit-sweep/criticality.png",
            "crit-sweep/onset.png",
        ],
    );
}
