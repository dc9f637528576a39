//! Every PNG kind the commands write keeps the figure rules: a title inside the image, legends
//! and data labels off the data, no overlapping texts, units on every axis
//! (`render::layout::Layout::violations`, read back from the layout record in each PNG); and
//! what the picture means, read off its pixels (`meaning`: text contrast, region labels on
//! their side of mu = 0, every series of a line panel visible somewhere, no trace along the
//! plot's frame, indicator strips filled as much as their condition holds, solid and hatched
//! bars that read apart without colour).

use std::path::{Path, PathBuf};
use std::process::Command;

fn run(cwd: &Path, args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_pantoscope")).args(args).current_dir(cwd).output().unwrap();
    assert!(out.status.success(), "{args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn layout_of(path: &Path) -> (pantoscope::render::Layout, image::RgbImage) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let layout = pantoscope::render::read_layout(&bytes)
        .unwrap_or_else(|| panic!("{} carries no layout record", path.display()));
    (layout, image::load_from_memory(&bytes).unwrap().to_rgb8())
}

fn texts(layout: &pantoscope::render::Layout, role: pantoscope::render::TextRole) -> Vec<String> {
    layout.texts.iter().filter(|t| t.role == role).map(|t| t.text.clone()).collect()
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
    v.extend(drawn_meaning(&img, layout));
    v
}

/// How far a pixel's channels may stray from a drawn colour and still show it: a 1-pixel
/// diagonal line is smoothed into its neighbours (its core pixels stay within this), and
/// the grid's greys (189, 225, 235) stay outside it for the grey series (170).
const COLOUR_SLACK: u8 = 12;

/// Pixels of `color` (within [`COLOUR_SLACK`]) in `r` (clipped to the image), leaving out the boxes in `skip`.
fn count(
    img: &image::RgbImage,
    r: &pantoscope::render::Rect,
    color: [u8; 3],
    skip: &[pantoscope::render::Rect],
) -> usize {
    let mut n = 0;
    for y in r.y0.max(0)..r.y1.min(img.height() as i32) {
        for x in r.x0.max(0)..r.x1.min(img.width() as i32) {
            let c = img.get_pixel(x as u32, y as u32).0;
            let near = (0..3).all(|k| c[k].abs_diff(color[k]) <= COLOUR_SLACK);
            if near && !skip.iter().any(|s| s.x0 <= x && x < s.x1 && s.y0 <= y && y < s.y1) {
                n += 1;
            }
        }
    }
    n
}

/// What line panels drew, checked on the pixels: each line or band's colour visible in its
/// plot (no curve hidden under another: outside legends and texts, at least a tenth of the
/// pixels its lines would cover alone, and 8); no line along the plot's frame (on any side,
/// a run of its exact colour 2 px deep longer than 3 % of the side and 20 px: a curve
/// crossing the edge leaves a few pixels in a row, one lying on it a long run); an indicator strip filled over the share of its length where its condition holds (within
/// 5 points); a solid bar 90 % its colour, a hatched one 20-60 % its colour on white (the two
/// read apart in greyscale). Every line plot must carry the record.
fn drawn_meaning(img: &image::RgbImage, layout: &pantoscope::render::Layout) -> Vec<String> {
    use pantoscope::render::{DrawnKind, Rect};
    let mut v = Vec::new();
    if layout.extents.len() < layout.plots.len() {
        v.push(format!(
            "{} plots but {} data extents: the layout record does not say where the plots' data lie",
            layout.plots.len(),
            layout.extents.len()
        ));
    }
    let mut skip: Vec<Rect> = layout.legends.clone();
    skip.extend(layout.texts.iter().map(|t| t.rect));
    let mut seen = Vec::new();
    for d in &layout.drawn {
        let plot = layout.plots[d.plot];
        let name = d.label.clone().unwrap_or_else(|| format!("unlabelled {:?}", d.kind));
        match d.kind {
            DrawnKind::Line | DrawnKind::Band => {
                if seen.contains(&(d.plot, d.color)) {
                    continue;
                }
                seen.push((d.plot, d.color));
                let n = count(img, &plot, d.color, &skip);
                // Alone it would cover about its length times its width: a tenth of that at least.
                let alone: f64 = layout
                    .drawn
                    .iter()
                    .filter(|e| e.plot == d.plot && e.color == d.color)
                    .map(|e| e.length_px * e.width_px.max(1) as f64)
                    .sum();
                let need = (0.1 * alone).max(8.0);
                if (n as f64) < need {
                    v.push(format!(
                        "{:?} {name:?} (colour {:?}) is hidden: {n} pixels of its colour in its plot, {need:.0} at least",
                        d.kind, d.color
                    ));
                }
                if d.kind == DrawnKind::Line {
                    // The longest stretch along each side, 2 px deep, in the line's exact
                    // colour: a curve crossing the edge leaves a few pixels, one lying on it a
                    // long run.
                    let exact = |x: i32, y: i32| {
                        img.get_pixel(x as u32, y as u32).0 == d.color
                            && !layout.legends.iter().any(|s| s.x0 <= x && x < s.x1 && s.y0 <= y && y < s.y1)
                    };
                    let longest = |hits: &mut dyn Iterator<Item = bool>| {
                        let (mut best, mut cur) = (0, 0);
                        for h in hits {
                            cur = if h { cur + 1 } else { 0 };
                            best = best.max(cur);
                        }
                        best
                    };
                    let (w, h) = (plot.width(), plot.height());
                    let sides = [
                        (
                            "top",
                            longest(&mut (plot.x0..plot.x1).map(|x| exact(x, plot.y0) || exact(x, plot.y0 + 1))),
                            w,
                        ),
                        (
                            "bottom",
                            longest(&mut (plot.x0..plot.x1).map(|x| exact(x, plot.y1 - 1) || exact(x, plot.y1 - 2))),
                            w,
                        ),
                        (
                            "left",
                            longest(&mut (plot.y0..plot.y1).map(|y| exact(plot.x0, y) || exact(plot.x0 + 1, y))),
                            h,
                        ),
                        (
                            "right",
                            longest(&mut (plot.y0..plot.y1).map(|y| exact(plot.x1 - 1, y) || exact(plot.x1 - 2, y))),
                            h,
                        ),
                    ];
                    for (side, run, len) in sides {
                        if run as f64 > (0.03 * len as f64).max(20.0) {
                            v.push(format!(
                                "line {name:?} runs along the plot's {side} edge ({run} px in a row within 2 px of it)"
                            ));
                        }
                    }
                }
            }
            DrawnKind::Strip => {
                let r = d.rect.expect("a strip records its box");
                let inner = Rect::new(r.x0 + 1, r.y0 + 1, r.x1 - 1, r.y1 - 1);
                let filled = count(img, &inner, d.color, &[]) as f64 / (inner.width() * inner.height()).max(1) as f64;
                let want = d.fraction.unwrap_or(f64::NAN);
                if want.is_nan() || (filled - want).abs() > 0.05 {
                    v.push(format!(
                        "strip {name:?} is filled over {:.1} % of its length, its condition holds over {:.1} %",
                        100.0 * filled,
                        100.0 * want
                    ));
                }
            }
            DrawnKind::SolidBar | DrawnKind::HatchedBar => {
                let r = d.rect.expect("a bar records its box");
                let inner = Rect::new(r.x0 + 3, r.y0 + 3, r.x1 - 3, r.y1 - 3);
                if inner.width() < 4 || inner.height() < 4 {
                    continue;
                }
                let total = (inner.width() * inner.height()) as f64;
                let share = count(img, &inner, d.color, &[]) as f64 / total;
                let white = count(img, &inner, [255, 255, 255], &[]) as f64 / total;
                let ok = if d.kind == DrawnKind::SolidBar {
                    share >= 0.9
                } else {
                    (0.2..=0.6).contains(&share) && share + white >= 0.95
                };
                if !ok {
                    v.push(format!(
                        "{:?} {name:?} at {r:?}: {:.0} % its colour, {:.0} % white (solid: >= 90 % colour; hatched: 20-60 % colour on white)",
                        d.kind,
                        100.0 * share,
                        100.0 * white
                    ));
                }
            }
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
    // The measured FRF with the band its stated noise gives (synth states 0.5 dB).
    let (frf, _) = layout_of(&p.join("rp/frf-0.png"));
    let band = frf.drawn.iter().find(|d| d.kind == pantoscope::render::DrawnKind::Band && d.plot == 0);
    assert!(
        band.and_then(|b| b.label.clone()).is_some_and(|l| l.contains("± 2σ") && l.contains("0.5 dB")),
        "{:?}",
        frf.drawn
    );
    // A dataset that states no noise: no band, and the figure says why.
    let quiet = p.join("quiet");
    std::fs::create_dir_all(&quiet).unwrap();
    for e in std::fs::read_dir(p.join(deep)).unwrap() {
        let e = e.unwrap().path();
        let name = e.file_name().unwrap().to_owned();
        let text = std::fs::read_to_string(&e).unwrap();
        let text = if name == "dataset.toml" {
            let (head, tail) = text.split_once("[noise]").unwrap();
            format!("{head}{}", &tail[tail.find("\n[[").unwrap()..])
        } else {
            text
        };
        std::fs::write(quiet.join(name), text).unwrap();
    }
    run(p, &["replay", "--data", "quiet", "--preset", &preset("double-mass"), "--out", "rq"]);
    let (frf, _) = layout_of(&p.join("rq/frf-0.png"));
    assert!(!frf.drawn.iter().any(|d| d.kind == pantoscope::render::DrawnKind::Band), "{:?}", frf.drawn);
    let captions = texts(&frf, pantoscope::render::TextRole::Caption);
    assert!(captions.iter().any(|c| c.contains("states no uncertainty")), "{captions:?}");
    // Before and after residual panels on one scale (and the magnitudes).
    for i in 0..3 {
        let (b, _) = layout_of(&p.join(format!("dx/before-frf-{i}.png")));
        let (a, _) = layout_of(&p.join(format!("dx/after-frf-{i}.png")));
        assert_eq!(b.extents.len(), 2, "frf-{i}: {:?}", b.extents);
        for k in 0..2 {
            assert_eq!(b.extents[k].y, a.extents[k].y, "frf-{i} panel {k}: before and after on different y scales");
        }
    }
    // The contact-loss indicator is a strip of its own, filled as long as contact is lost in
    // the recorded history; the force panel draws the force alone.
    let (h, _) = layout_of(&p.join("sim/history.png"));
    let force: Vec<_> = h.drawn.iter().filter(|d| d.plot == 0).collect();
    assert!(force.iter().filter(|d| d.kind == pantoscope::render::DrawnKind::Line).count() == 1, "{force:?}");
    let strip = force.iter().find(|d| d.kind == pantoscope::render::DrawnKind::Strip).expect("a contact-loss strip");
    let csv = std::fs::read_to_string(p.join("sim/history.csv")).unwrap();
    let rows: Vec<(f64, bool)> = csv
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().unwrap(), f[3] == "0")
        })
        .collect();
    let lost_s: f64 = rows.windows(2).filter(|w| w[0].1).map(|w| w[1].0 - w[0].0).sum();
    let lost = lost_s / (rows.last().unwrap().0 - rows[0].0);
    assert!(lost > 0.2, "the run loses contact ({lost})");
    assert!((strip.fraction.unwrap() - lost).abs() < 0.01, "strip {:?} vs history.csv {lost}", strip.fraction);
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

/// rail.png: the zero-phase 20 Hz trace over the raw force and the causal one the statistics
/// use, read off the pixels (the tallest peak of each: the causal one trails by the lag the
/// run reports, about 1 m at 50 m/s; the zero-phase one does not); the statistics window
/// shaded from 20 m; a triangle at every support; the warning that the window is not
/// stationary (the bundled 50 m/s run's uplift grows span after span) on the figure, in
/// rail.json and on stderr, and none where the run is stationary (20 m/s).
#[test]
fn rail_figure_shows_both_filters_the_window_and_the_supports() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let preset = format!("{}/presets/rail-thesis-1dof.toml", env!("CARGO_MANIFEST_DIR"));
    let out = run(p, &["rail", "--preset", &preset, "--speed", "50", "--out", "rail"]);
    let (layout, img) = layout_of(&p.join("rail/rail.png"));
    let legend = texts(&layout, pantoscope::render::TextRole::Legend);
    for want in
        ["raw", "20 Hz causal (statistics)", "20 Hz zero-phase", "statistics window 20-110 m", "support (every 10 m)"]
    {
        assert!(legend.iter().any(|l| l.starts_with(want)), "no legend entry {want:?}: {legend:?}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("rail/rail.json")).unwrap()).unwrap();
    let lag = json["statistics_filter"]["lag_m"].as_f64().unwrap();
    assert!(
        (0.9..1.2).contains(&lag),
        "lag {lag} m: a 4th-order Butterworth at 20 Hz delays ~21 ms, ~1.04 m at 50 m/s"
    );
    let plot = layout.plots[0];
    let e = layout.extents[0];
    let line = |name: &str| {
        layout.drawn.iter().find(|d| d.plot == 0 && d.label.as_deref().is_some_and(|l| l.contains(name))).unwrap().color
    };
    // The x of the topmost pixel of a colour in the force plot.
    let peak_x = |c: [u8; 3]| {
        let mut best = (i32::MAX, 0);
        for y in plot.y0..plot.y1 {
            for x in plot.x0..plot.x1 {
                if img.get_pixel(x as u32, y as u32).0 == c && y < best.0 {
                    best = (y, x);
                }
            }
        }
        e.x_at(best.1)
    };
    let (zero, causal, raw) = (peak_x(line("zero-phase")), peak_x(line("causal")), peak_x(line("raw")));
    assert!((zero - raw).abs() < 0.3, "zero-phase peak at {zero:.2} m, raw at {raw:.2} m");
    assert!((causal - zero - lag).abs() < 0.4, "causal peak {causal:.2} m, zero-phase {zero:.2} m, lag {lag:.2} m");
    // The window's shade starts at 20 m.
    let shade = [226, 234, 246];
    let row = plot.y0 + 3;
    let first = (plot.x0..plot.x1).find(|&x| img.get_pixel(x as u32, row as u32).0 == shade).expect("a shaded window");
    assert!((e.x_at(first) - 20.0).abs() < 0.5, "window shade from {:.2} m", e.x_at(first));
    // One triangle per support, 0 to 120 m every 10 m: distinct runs of the tick colour on the
    // row just above the bottom edge.
    let tick = [60, 60, 60];
    let row = plot.y1 - 2;
    let runs = (plot.x0..plot.x1)
        .filter(|&x| img.get_pixel(x as u32, row as u32).0 == tick && img.get_pixel(x as u32 - 1, row as u32).0 != tick)
        .count();
    let drawn_x = (e.x.0.ceil() as i32..=e.x.1.floor() as i32).filter(|x| x % 10 == 0).count();
    assert_eq!(runs, drawn_x, "support triangles");
    // Not stationary: said on the figure, in rail.json and on stderr.
    let captions = texts(&layout, pantoscope::render::TextRole::Caption);
    assert!(
        captions.iter().any(|c| c.starts_with("warning: window not stationary") && c.contains("rail uplift")),
        "{captions:?}"
    );
    assert!(captions.iter().any(|c| c.starts_with("statistics: causal 20 Hz")), "{captions:?}");
    let uplift = &json["stationarity"]["quantities"][0];
    assert_eq!(uplift["stationary"], false, "{uplift}");
    let peaks: Vec<f64> = uplift["span_peaks"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(peaks.len(), 9, "{peaks:?}");
    assert!(peaks[0] < 7.0 && peaks[8] > 14.0 && peaks.windows(2).all(|w| w[1] > w[0]), "{peaks:?}");
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("pantoscope: warning: window not stationary"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!json["warnings"].as_array().unwrap().is_empty());
    let out = run(p, &["rail", "--preset", &preset, "--speed", "20", "--out", "rail20"]);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("rail20/rail.json")).unwrap()).unwrap();
    assert!(json["warnings"].as_array().unwrap().is_empty(), "{}", json["stationarity"]);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("not stationary"));
    let (layout, _) = layout_of(&p.join("rail20/rail.png"));
    assert!(!texts(&layout, pantoscope::render::TextRole::Caption).iter().any(|c| c.contains("not stationary")));
}

/// Is `v` a round bin edge: 1, 2 or 5 times a power of ten?
fn round_125(v: f64) -> bool {
    let d = 10f64.powf(v.log10().floor());
    [1.0, 2.0, 5.0, 10.0].iter().any(|m| (v / d - m).abs() < 1e-9)
}

/// trigger.png: the colour scale's bins have round edges (not the log-spaced rungs' 0.107,
/// 0.227), and the run's headline is on the figure, as trigger.json states it.
#[test]
fn trigger_map_has_round_bins_and_its_headline() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    run(p, &["trigger", &format!("{}/presets/atlas-trigger-mu-ks.toml", env!("CARGO_MANIFEST_DIR")), "--out", "t"]);
    let (layout, _) = layout_of(&p.join("t/trigger.png"));
    let legend = texts(&layout, pantoscope::render::TextRole::Legend);
    let bins: Vec<&String> = legend.iter().filter(|l| l.contains("< dip")).collect();
    assert!(bins.len() >= 5, "{legend:?}");
    for b in &bins {
        for num in b.split(|c: char| !(c.is_ascii_digit() || c == '.')).filter(|s| !s.is_empty()) {
            let v: f64 = num.parse().unwrap();
            assert!(v == 0.0 || round_125(v), "bin edge {v} in {b:?} is not 1-2-5 round");
        }
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("t/trigger.json")).unwrap()).unwrap();
    let headline = json["headline"].as_str().unwrap();
    assert!(headline.starts_with("no linearly stable cell") && headline.contains("up to 10 mm"), "{headline}");
    let captions = texts(&layout, pantoscope::render::TextRole::Caption);
    assert!(captions.iter().any(|c| c == headline), "{headline:?} not on the figure: {captions:?}");
}

/// sensitivity.png: first-order bars filled solid, total bars hatched, both in the legend; the
/// pixel rules (`drawn_meaning`) check the fills.
#[test]
fn sensitivity_bars_are_filled_and_read_apart_without_colour() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    run(p, &["sensitivity", &format!("{}/presets/tolerance-design.toml", env!("CARGO_MANIFEST_DIR")), "--out", "s"]);
    check(p, &["s/sensitivity.png"]);
    let (layout, _) = layout_of(&p.join("s/sensitivity.png"));
    use pantoscope::render::DrawnKind;
    let n = |k: DrawnKind| layout.drawn.iter().filter(|d| d.kind == k).count();
    assert!(n(DrawnKind::SolidBar) == 4 && n(DrawnKind::HatchedBar) == 4, "{:?}", layout.drawn);
    let legend = texts(&layout, pantoscope::render::TextRole::Legend);
    assert!(legend.iter().any(|l| l.contains("first order") && l.contains("solid")), "{legend:?}");
    assert!(legend.iter().any(|l| l.contains("total") && l.contains("hatched")), "{legend:?}");
}

/// The pixel rules can fail: two coinciding curves (one hidden), a trace painted along the
/// frame, a strip whose fill disagrees with its record.
#[test]
fn the_pixel_rules_catch_a_hidden_curve_and_a_trace_on_the_frame() {
    use pantoscope::render::{render_png_layout, Figure, Panel, Series, Strip, BLUE, RED};
    let pts: Vec<(f64, f64)> = (0..200).map(|i| (i as f64 * 0.01, (i as f64 * 0.05).sin())).collect();
    let fig = Figure {
        title: "two curves".into(),
        width: 600,
        height: 400,
        panels: vec![Panel {
            title: String::new(),
            x_label: "t [s]".into(),
            y_label: "y [m]".into(),
            series: vec![
                Series { label: Some("under".into()), points: pts.clone(), color: BLUE, width: 2 },
                Series { label: Some("over".into()), points: pts.clone(), color: RED, width: 2 },
            ],
            strips: vec![Strip { label: "lost".into(), spans: vec![(0.0, 1.0)], color: RED }],
            ..Default::default()
        }],
    };
    let (png, layout) = render_png_layout(&fig).unwrap();
    let v = meaning(&png, &layout);
    assert!(v.iter().any(|m| m.contains("\"under\"") && m.contains("hidden")), "{v:?}");
    assert!(!v.iter().any(|m| m.contains("\"over\"")), "{v:?}");
    let strip = layout.drawn.iter().find(|d| d.kind == pantoscope::render::DrawnKind::Strip).unwrap();
    assert!((strip.fraction.unwrap() - 0.5025).abs() < 0.01, "{strip:?}");
    // Paint the red curve along the top edge and empty the strip: both are caught.
    let mut img = image::load_from_memory(&png).unwrap().to_rgb8();
    let plot = layout.plots[0];
    for x in plot.x0..plot.x1 {
        img.put_pixel(x as u32, plot.y0 as u32, image::Rgb([200, 30, 30]));
    }
    let r = strip.rect.unwrap();
    for y in r.y0 + 1..r.y1 - 1 {
        for x in r.x0 + 1..r.x1 - 1 {
            img.put_pixel(x as u32, y as u32, image::Rgb([255, 255, 255]));
        }
    }
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png).unwrap();
    let v = meaning(&bytes, &layout);
    assert!(v.iter().any(|m| m.contains("\"over\" runs along the plot's top edge")), "{v:?}");
    assert!(v.iter().any(|m| m.contains("strip \"lost\" is filled over 0.0 %")), "{v:?}");
}
