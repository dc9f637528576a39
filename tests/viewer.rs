//! The `index.html` viewer in a real browser (headless Chromium): the heatmap's pixels against
//! the CSV, the hover text of a known cell through a real mouse event, designs side by side,
//! and no network request. Without Chromium the tests are ignored with the reason (build.rs);
//! `.ci/run` installs it and sets PANTOSCOPE_REQUIRE_BROWSER=1, so there they always run.

use std::path::{Path, PathBuf};
use std::process::Command;

use pantoscope::render::heatmap::{color_of, Scale};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pantoscope"))
}

fn run(cwd: &Path, args: &[&str]) {
    let out = bin().args(args).current_dir(cwd).output().unwrap();
    assert!(out.status.success(), "{args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
}

fn chromium() -> PathBuf {
    if let Some(p) = std::env::var_os("PANTOSCOPE_CHROMIUM") {
        return PathBuf::from(p);
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        if let Some(d) = std::env::split_paths(&path).find(|d| d.join(name).is_file()) {
            return d.join(name);
        }
    }
    panic!("no Chromium on PATH (apt install chromium, or set PANTOSCOPE_CHROMIUM)");
}

/// Run headless Chromium on `url` with extra arguments; its stdout.
fn browse(url: &str, extra: &[&str], profile: &Path) -> String {
    let out = Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--force-device-scale-factor=1",
            "--hide-scrollbars",
            "--window-size=1400,1200",
            "--virtual-time-budget=10000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(extra)
        .arg(url)
        .output()
        .expect("chromium starts");
    assert!(out.status.success(), "chromium failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The value of attribute `name` of every element that has it, in document order.
fn attrs(dom: &str, name: &str) -> Vec<String> {
    let pat = format!(" {name}=\"");
    dom.match_indices(&pat)
        .map(|(i, _)| {
            let rest = &dom[i + pat.len()..];
            rest[..rest.find('"').unwrap()].replace("&amp;", "&")
        })
        .collect()
}

/// The text of the element with `id`.
fn text_of(dom: &str, id: &str) -> String {
    let i = dom.find(&format!("id=\"{id}\"")).unwrap_or_else(|| panic!("no #{id} in the DOM"));
    let start = i + dom[i..].find('>').unwrap() + 1;
    let end = start + dom[start..].find("</").unwrap();
    dom[start..end].replace("&amp;", "&").replace("&lt;", "<").replace("&gt;", ">")
}

fn ints(s: &str) -> Vec<i64> {
    s.split(',').map(|v| v.trim().parse().unwrap()).collect()
}

/// The page's embedded data.
fn page_data(html: &str) -> serde_json::Value {
    let tag = "<script type=\"application/json\" id=\"data\">";
    let i = html.find(tag).unwrap() + tag.len();
    let j = i + html[i..].find("</script>").unwrap();
    serde_json::from_str(&html[i..j].replace("<\\/", "</")).unwrap()
}

fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#') && !l.is_empty());
    let head: Vec<String> = lines.next().unwrap().split(',').map(str::to_string).collect();
    (head, lines.map(|l| l.split(',').map(str::to_string).collect()).collect())
}

fn no_network(html: &str, dom: &str) {
    assert!(!html.contains("http://") && !html.contains("https://"), "the page names a network address");
    assert!(html.contains("Content-Security-Policy") && html.contains("default-src 'none'"));
    let body = attrs(dom, "data-ready");
    assert_eq!(body, vec!["1".to_string()], "the page finished loading");
    // The page's policy blocks every load but its own images; an attempt would be recorded.
    let blocked = attrs(dom, "data-blocked");
    assert_eq!(blocked, vec![String::new()], "the page tried to load: {blocked:?}");
    let resources = attrs(dom, "data-resources").pop().unwrap_or_default();
    for r in resources.split_whitespace() {
        assert!(r.starts_with("file://"), "the page loaded {r}");
    }
    let images = attrs(dom, "data-images").pop().unwrap();
    let (loaded, total) = images.split_once('/').unwrap();
    assert_eq!(loaded, total, "every figure of the page loads");
}

/// Open `folder/index.html` under `p`: its HTML, its URL and the DOM after load (checked for
/// network use).
fn open_page(p: &Path, folder: &str) -> (String, String, String) {
    let html = std::fs::read_to_string(p.join(folder).join("index.html")).unwrap();
    let url = format!("file://{}", p.join(folder).join("index.html").display());
    let dom = browse(&url, &["--dump-dom"], &p.join("profile"));
    no_network(&html, &dom);
    (html, url, dom)
}

#[test]
#[cfg_attr(
    pantoscope_no_browser,
    ignore = "no Chromium: apt install chromium (or set PANTOSCOPE_CHROMIUM); .ci/run installs it"
)]
fn atlas_page_draws_the_cells_and_hovers_in_a_real_browser() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    std::fs::write(
        p.join("s.toml"),
        "[atlas]\nname = \"view\"\npreset = \"frame-flutter\"\n[[axis]]\nparam = \"mu\"\nfrom = -1.2\nto = 1.2\ncount = 13\n[[axis]]\nparam = \"a_mm\"\nfrom = -20\nto = 20\ncount = 3\n[run]\nt_s = 2.0\n",
    )
    .unwrap();
    run(p, &["atlas", "s.toml", "--out", "o", "--backend", "cpu", "--quiet"]);
    let (html, url, dom) = open_page(p, "o");
    let profile = p.join("profile");
    let plot = ints(&attrs(&dom, "data-plot")[0]);
    let page = ints(&attrs(&dom, "data-page")[0]);
    let (nx, ny) =
        (attrs(&dom, "data-nx")[0].parse::<usize>().unwrap(), attrs(&dom, "data-ny")[0].parse::<usize>().unwrap());
    assert_eq!((nx, ny), (13, 3));
    // Known cells from the CSV: the strongly unstable corner (mu -1.2, a +20) and a stable one.
    let (head, rows) = csv_rows(&p.join("o/atlas.csv"));
    let col = |n: &str| head.iter().position(|h| h == n).unwrap();
    let data = page_data(&html);
    let scale = &data["maps"][0]["quantities"][0]["scale"];
    assert_eq!(scale["kind"], "diverging");
    let (lo, hi) = (scale["lo"].as_f64().unwrap(), scale["hi"].as_f64().unwrap());
    // Each side to its own extreme: the stable margin is not washed out by the growth.
    assert!(lo < 0.0 && hi > 0.0 && lo != -hi, "{lo} {hi}");
    let shot = p.join("shot.png");
    browse(&url, &[&format!("--screenshot={}", shot.display())], &profile);
    let img = image::open(&shot).unwrap().to_rgb8();
    for (ix, iy) in [(0usize, 2usize), (10, 1), (5, 0)] {
        let cell = ix * ny + iy;
        let row = &rows[cell];
        assert_eq!(row[col("cell")].parse::<usize>().unwrap(), cell);
        let re: f64 = row[col("linear_re_max_per_s")].parse().unwrap();
        let want = color_of(&Scale::Diverging { lo, hi, label: String::new() }, re);
        let x = page[0] + plot[0] + ((ix as f64 + 0.5) * plot[2] as f64 / nx as f64) as i64;
        let y = page[1] + plot[1] + plot[3] - ((iy as f64 + 0.5) * plot[3] as f64 / ny as f64) as i64;
        let got = img.get_pixel(x as u32, y as u32).0;
        let close = (0..3).all(|k| (got[k] as i32 - [want.0, want.1, want.2][k] as i32).abs() <= 2);
        assert!(close, "cell ({ix}, {iy}) Re {re}: screenshot pixel {got:?} at ({x}, {y}), expected {want:?}");
    }
    // Hover over cell (0, 2) through a real mousemove on the canvas.
    let (ix, iy) = (0usize, 2usize);
    let cell = ix * ny + iy;
    let cx = plot[0] + ((ix as f64 + 0.5) * plot[2] as f64 / nx as f64) as i64;
    let cy = plot[1] + plot[3] - ((iy as f64 + 0.5) * plot[3] as f64 / ny as f64) as i64;
    let dom = browse(&format!("{url}?probe=0,0,{cx},{cy}"), &["--dump-dom"], &profile);
    let hover = text_of(&dom, "hover");
    let row = &rows[cell];
    assert!(hover.contains(&format!("cell {cell}")), "{hover}");
    assert!(hover.contains("mu = -1.2 -") && hover.contains("a_mm = 20 mm"), "{hover}");
    let re_line = hover.lines().find(|l| l.starts_with("Re(λ)max [1/s]: ")).unwrap_or_else(|| panic!("{hover}"));
    let shown: f64 = re_line.trim_start_matches("Re(λ)max [1/s]: ").parse().unwrap();
    let re: f64 = row[col("linear_re_max_per_s")].parse().unwrap();
    assert!((shown - re).abs() <= 1e-3 * re.abs().max(1.0), "{shown} vs {re}");
    for key in ["frequency [Hz]: ", "damping ratio [-]: ", "contact-loss fraction [-]: ", "class: "] {
        assert!(hover.contains(key), "{key} missing in {hover}");
    }
    let class = &row[col("class")];
    assert!(hover.contains(&format!("class: {}", class.replace('_', " "))), "{hover} vs {class}");
}

#[test]
#[cfg_attr(
    pantoscope_no_browser,
    ignore = "no Chromium: apt install chromium (or set PANTOSCOPE_CHROMIUM); .ci/run installs it"
)]
fn compare_page_shows_designs_side_by_side_on_one_scale() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    std::fs::write(
        p.join("s.toml"),
        "[atlas]\nname = \"cmp\"\npreset = \"frame-flutter\"\n[[axis]]\nparam = \"mu\"\nfrom = -1.2\nto = 1.2\ncount = 9\n[[axis]]\nparam = \"a_mm\"\nfrom = -20\nto = 20\ncount = 3\n[run]\nnonlinear = false\n",
    )
    .unwrap();
    run(
        p,
        &[
            "compare",
            "frame-flutter",
            "frame-flutter:ks=1e7",
            "frame-flutter:gamma=0.5",
            "--sweep",
            "s.toml",
            "--out",
            "c",
            "--quiet",
        ],
    );
    let (html, _, dom) = open_page(p, "c");
    let pages: Vec<Vec<i64>> = attrs(&dom, "data-page").iter().map(|s| ints(s)).collect();
    assert_eq!(pages.len(), 3, "one canvas a design");
    assert!(pages[0][1] == pages[1][1] && pages[1][1] == pages[2][1], "side by side: {pages:?}");
    assert!(pages[0][0] < pages[1][0] && pages[1][0] < pages[2][0]);
    let data = page_data(&html);
    let m = &data["maps"][0];
    assert_eq!(m["panels"].as_array().unwrap().len(), 3);
    // One scale for all: its ends are the most negative and most positive Re of every design.
    let scale = &m["quantities"][0]["scale"];
    let (lo, hi) = (scale["lo"].as_f64().unwrap(), scale["hi"].as_f64().unwrap());
    let all: Vec<f64> = m["panels"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|p| p["columns"][0]["num"].as_array().unwrap().iter().filter_map(|v| v.as_f64()))
        .collect();
    let (min, max) = all.iter().fold((0.0f64, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
    assert!((hi - max.min(20.0)).abs() < 1e-3 * max.abs().max(1.0), "{hi} vs {max}");
    assert!((lo - min.max(-20.0)).abs() < 1e-3 * min.abs().max(1.0), "{lo} vs {min}");
}

#[test]
#[cfg_attr(
    pantoscope_no_browser,
    ignore = "no Chromium: apt install chromium (or set PANTOSCOPE_CHROMIUM); .ci/run installs it"
)]
fn folder_pages_show_their_figures() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    run(p, &["rail", "--preset", "rail-thesis-1dof", "--speed", "50", "--out", "r"]);
    let (html, _, dom) = open_page(p, "r");
    assert!(html.contains("<img src=\"rail.png\"") && html.contains("<img src=\"spectrum.png\""));
    assert_eq!(attrs(&dom, "data-images").pop().unwrap(), "2/2", "rail.png and spectrum.png load");
}
