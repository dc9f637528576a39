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
    assert_eq!(attrs(&dom, "data-overflow-x"), vec!["0".to_string()], "{folder}: the page is wider than the window");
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
    // Engineering symbols, units where there are any, no unlabelled drawing codes.
    assert!(hover.contains("μ = -1.2\n") && hover.contains("a = 20 mm"), "{hover}");
    assert!(!hover.lines().any(|l| l.starts_with(": ") || l.contains("class_code")), "{hover}");
    assert!(!hover.contains("000000"), "numbers to sensible digits: {hover}");
    let re_line = hover.lines().find(|l| l.starts_with("Re(λ)max [1/s]: ")).unwrap_or_else(|| panic!("{hover}"));
    let shown: f64 = re_line.trim_start_matches("Re(λ)max [1/s]: ").parse().unwrap();
    let re: f64 = row[col("linear_re_max_per_s")].parse().unwrap();
    assert!((shown - re).abs() <= 1e-3 * re.abs().max(1.0), "{shown} vs {re}");
    for key in ["frequency [Hz]: ", "damping ratio [-]: ", "contact-loss fraction [-]: ", "class: "] {
        assert!(hover.contains(key), "{key} missing in {hover}");
    }
    let class = &row[col("class")];
    assert!(hover.contains(&format!("class: {}", class.replace('_', " "))), "{hover} vs {class}");
    // The selector names quantities, never keys.
    let options: Vec<&str> =
        dom.split("<option ").skip(1).map(|o| &o[o.find('>').unwrap() + 1..o.find("</option>").unwrap()]).collect();
    assert!(options.iter().any(|o| o.starts_with("outcome class")), "{options:?}");
    assert!(!options.iter().any(|o| o.contains("class_code") || o.contains("linear_re")), "{options:?}");
}

/// The 13 x 3 mu x a atlas of the tests, written into `p/o`.
fn small_atlas(p: &Path) {
    std::fs::write(
        p.join("s.toml"),
        "[atlas]\nname = \"view\"\npreset = \"frame-flutter\"\n[[axis]]\nparam = \"mu\"\nfrom = -1.2\nto = 1.2\ncount = 13\n[[axis]]\nparam = \"a_mm\"\nfrom = -20\nto = 20\ncount = 3\n[run]\nt_s = 2.0\n",
    )
    .unwrap();
    run(p, &["atlas", "s.toml", "--out", "o", "--backend", "cpu", "--quiet"]);
}

/// The canvas pixel (CSS px of the canvas) of cell (ix, iy)'s centre in the full view.
fn cell_px(dom: &str, ix: usize, iy: usize) -> (i64, i64) {
    let plot = ints(&attrs(dom, "data-plot")[0]);
    let (nx, ny) = (attrs(dom, "data-nx")[0].parse::<f64>().unwrap(), attrs(dom, "data-ny")[0].parse::<f64>().unwrap());
    (
        plot[0] + ((ix as f64 + 0.5) * plot[2] as f64 / nx) as i64,
        plot[1] + plot[3] - ((iy as f64 + 0.5) * plot[3] as f64 / ny) as i64,
    )
}

#[test]
#[cfg_attr(
    pantoscope_no_browser,
    ignore = "no Chromium: apt install chromium (or set PANTOSCOPE_CHROMIUM); .ci/run installs it"
)]
fn atlas_page_zooms_swaps_axes_slices_and_exports() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    small_atlas(p);
    let (html, url, dom) = open_page(p, "o");
    let profile = p.join("profile");
    // A canvas sized to the data (whole pixels a cell), a colour bar on the quantity's scale.
    let plot = ints(&attrs(&dom, "data-plot")[0]);
    assert_eq!((plot[2] % 13, plot[3] % 3), (0, 0), "whole pixels a cell: {plot:?}");
    let data = page_data(&html);
    let scale = &data["maps"][0]["quantities"][0]["scale"];
    let bar_lo: f64 = attrs(&dom, "data-lo")[0].parse().unwrap();
    let bar_hi: f64 = attrs(&dom, "data-hi")[0].parse().unwrap();
    assert_eq!((bar_lo, bar_hi), (scale["lo"].as_f64().unwrap(), scale["hi"].as_f64().unwrap()));
    // Axes swapped: a along x, mu along y.
    let dom = browse(&format!("{url}?axes=0,1,0"), &["--dump-dom"], &profile);
    assert_eq!((attrs(&dom, "data-nx")[0].as_str(), attrs(&dom, "data-ny")[0].as_str()), ("3", "13"));
    // Zoom in around cell (3, 1) by a real wheel event, then export the view.
    let (cx, cy) = cell_px(&dom_of(p, &url), 3, 1);
    let dom = browse(&format!("{url}?wheel=0,0,{cx},{cy},-100&export=0"), &["--dump-dom"], &profile);
    let view: Vec<f64> = attrs(&dom, "data-view")[0].split(',').map(|v| v.parse().unwrap()).collect();
    assert!(view[1] - view[0] < 12.9 && view[3] - view[2] < 2.9, "the wheel zoomed in: {view:?}");
    assert!(view[0] <= 3.0 && view[1] >= 3.0 && view[2] <= 1.0 && view[3] >= 1.0, "around the cell: {view:?}");
    let csv = text_of(&dom, "export-0");
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    let want = (0..13).filter(|&i| i as f64 >= view[0] && i as f64 <= view[1]).count()
        * (0..3).filter(|&i| i as f64 >= view[2] && i as f64 <= view[3]).count();
    assert_eq!(rows.len(), want, "the cells whose centres are in view: {csv}");
    assert!(rows.len() < 39 && !rows.is_empty());
    assert_eq!(attrs(&dom, "data-csv-rows")[0], want.to_string());
    assert!(csv.starts_with("panel,cell,mu,a_mm,linear_re,"), "{csv}");
    let (head, atlas) = csv_rows(&p.join("o/atlas.csv"));
    let re_col = head.iter().position(|h| h == "linear_re_max_per_s").unwrap();
    for r in &rows {
        let cell: usize = r[1].parse().unwrap();
        let (ix, iy) = (cell / 3, cell % 3);
        assert!(ix as f64 >= view[0] && ix as f64 <= view[1] && iy as f64 >= view[2] && iy as f64 <= view[3]);
        let (got, want): (f64, f64) = (r[4].parse().unwrap(), atlas[cell][re_col].parse().unwrap());
        assert!((got - want).abs() <= 1e-5 * want.abs().max(1.0), "cell {cell}: {got} vs {want}");
    }
    let png: usize = attrs(&dom, "data-png-bytes")[0].parse().unwrap();
    assert!(png > 2000, "the view's PNG: {png} bytes");
    // Measured points on the map: filled where observed unstable, open where stable.
    std::fs::write(p.join("m.csv"), "mu,a_mm,observed\n-1.2,0,unstable\n1.2,-20,stable\n").unwrap();
    run(p, &["atlas", "s.toml", "--out", "om", "--backend", "cpu", "--quiet", "--measured", "m.csv"]);
    let (mhtml, murl, mdom) = open_page(p, "om");
    assert_eq!(page_data(&mhtml)["maps"][0]["points"], serde_json::json!([[-1.2, 0.0, true], [1.2, -20.0, false]]));
    let shot = p.join("points.png");
    browse(&murl, &[&format!("--screenshot={}", shot.display())], &profile);
    let img = image::open(&shot).unwrap().to_rgb8();
    let page = ints(&attrs(&mdom, "data-page")[0]);
    for ((ix, iy), want) in [((0, 1), [0u8, 0, 0]), ((12, 0), [255u8, 255, 255])] {
        let (x, y) = cell_px(&mdom, ix, iy);
        let got = img.get_pixel((page[0] + x) as u32, (page[1] + y) as u32).0;
        assert!(
            (0..3).all(|k| (got[k] as i32 - want[k] as i32).abs() <= 40),
            "point at cell ({ix}, {iy}): {got:?}, expected {want:?}"
        );
    }
    // A click on cell (0, 2) from file://: slices across the boundary, the command to run it.
    let dom0 = dom_of(p, &url);
    let (cx, cy) = cell_px(&dom0, 0, 2);
    let dom = browse(&format!("{url}?click=0,0,{cx},{cy}"), &["--dump-dom"], &profile);
    let cmd = attrs(&dom, "data-command").pop().expect("a command for the clicked cell");
    assert_eq!(
        cmd,
        "pantoscope simulate --preset frame-flutter --set mu=-1.2 --set a_mm=20 --t 2 --dt 0.0001 --out cell-2"
    );
    assert!(dom.contains("pantoscope serve"), "the page says how to see the run");
    let crossings = attrs(&dom, "data-crossings");
    let mu_axis = attrs(&dom, "data-axis").iter().position(|a| a == "mu").unwrap();
    let mu_b: f64 = crossings[mu_axis].parse().expect("the mu slice crosses the boundary");
    // The atlas' exact KB boundary at a = 20 mm is -0.7164..-0.7190; the slice interpolates
    // between cells 0.2 apart.
    assert!((-0.8..=-0.6).contains(&mu_b), "{mu_b}");
}

fn dom_of(p: &Path, url: &str) -> String {
    browse(url, &["--dump-dom"], &p.join("profile"))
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
    // Difference mode: ks = 1e7 minus the base, the delta in the hover.
    let url = format!("file://{}", p.join("c/index.html").display());
    let diff = browse(&format!("{url}?diff=0,1"), &["--dump-dom"], &p.join("profile"));
    let plot = ints(&attrs(&diff, "data-plot")[0]);
    let (ix, iy) = (2usize, 1usize);
    let cx = plot[0] + ((ix as f64 + 0.5) * plot[2] as f64 / 9.0) as i64;
    let cy = plot[1] + plot[3] - ((iy as f64 + 0.5) * plot[3] as f64 / 3.0) as i64;
    let ddom = browse(&format!("{url}?diff=0,1&probe=0,0,{cx},{cy}"), &["--dump-dom"], &p.join("profile"));
    assert_eq!(attrs(&ddom, "data-page").len(), 1, "one difference map");
    let hover = text_of(&ddom, "hover");
    let line = hover.lines().find(|l| l.starts_with("Δ Re(λ)max")).unwrap_or_else(|| panic!("{hover}"));
    let shown: f64 = line.rsplit(": ").next().unwrap().parse().unwrap();
    let cell = ix * 3 + iy;
    let re = |panel: usize| m["panels"][panel]["columns"][0]["num"][cell].as_f64().unwrap();
    assert!((shown - (re(1) - re(0))).abs() <= 2e-3 * (re(1) - re(0)).abs().max(1e-3), "{shown} vs {}", re(1) - re(0));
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

/// A raw HTTP/1.1 exchange with the server (no client library: the request is exactly what a
/// hostile client could send); the status and body.
fn raw_http(addr: &str, request: &str) -> (u16, String) {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(std::time::Duration::from_secs(20))).unwrap();
    s.write_all(request.as_bytes()).unwrap();
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    let text = String::from_utf8_lossy(&out).into_owned();
    let status = text.split(' ').nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    let body = text.split_once("\r\n\r\n").map_or(String::new(), |(_, b)| b.to_string());
    (status, body)
}

/// Kills the served child if a check fails, so no server outlives its test.
struct Served(std::process::Child);

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
#[cfg_attr(
    pantoscope_no_browser,
    ignore = "no Chromium: apt install chromium (or set PANTOSCOPE_CHROMIUM); .ci/run installs it"
)]
fn served_page_runs_a_clicked_cell_as_simulate_does() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    small_atlas(p);
    // The server's output goes to files: a pipe nobody reads would block it.
    let (out, err) = (p.join("serve.out"), p.join("serve.err"));
    let child = bin()
        .args(["serve", "o"])
        .current_dir(p)
        .stdout(std::fs::File::create(&out).unwrap())
        .stderr(std::fs::File::create(&err).unwrap())
        .spawn()
        .unwrap();
    let mut served = Served(child);
    let t0 = std::time::Instant::now();
    let url = loop {
        let text = std::fs::read_to_string(&out).unwrap_or_default();
        if let Some(i) = text.find("http://127.0.0.1:") {
            break text[i..].split_whitespace().next().unwrap().to_string();
        }
        assert!(
            t0.elapsed().as_secs() < 30,
            "serve printed no address: {text} {}",
            std::fs::read_to_string(&err).unwrap()
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    assert!(url.ends_with('/'), "{url}");
    let addr = url.trim_start_matches("http://").trim_end_matches('/').to_string();
    // Refusals, each with its reason.
    let get =
        |path: &str| raw_http(&addr, &format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"));
    // A foreign name for this address (DNS rebinding) is refused.
    assert_eq!(raw_http(&addr, "GET / HTTP/1.1\r\nHost: evil.example:80\r\nConnection: close\r\n\r\n").0, 421);
    let (s, body) = get("/../../etc/passwd");
    assert_eq!(s, 403, "{body}");
    assert!(!body.contains("root:"), "{body}");
    assert_eq!(get("/%2e%2e/%2e%2e/etc/passwd").0, 403);
    let (s, body) = get("/api/cell?cell=39");
    assert_eq!(s, 400);
    assert!(body.contains("expected 0..=38"), "{body}");
    assert_eq!(get("/api/cell?cell=1e3").0, 400);
    assert_eq!(get("/api/cell?panel=1&cell=0").0, 400);
    assert_eq!(get(&format!("/{}", "a".repeat(3000))).0, 414);
    let with_body = |m: &str, body: &str| {
        let rq = format!(
            "{m} / HTTP/1.1\r\nHost: {addr}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
            body.len()
        );
        raw_http(&addr, &rq).0
    };
    assert_eq!(with_body("POST", "hi"), 405);
    assert_eq!(with_body("GET", "hello"), 413);
    assert_eq!(get("/").0, 200);
    // The page over HTTP loads nothing but its own server's files.
    let profile = p.join("profile");
    let dom0 = browse(&url, &["--dump-dom"], &profile);
    assert_eq!(attrs(&dom0, "data-blocked"), vec![String::new()], "the page tried to load something");
    for r in attrs(&dom0, "data-resources").pop().unwrap_or_default().split_whitespace() {
        assert!(r.starts_with(&url), "the page loaded {r}");
    }
    // A real click on cell (0, 2) (mu = -1.2, a = 20 mm): the page asks the server, draws the run.
    let (cx, cy) = cell_px(&dom0, 0, 2);
    let dom = browse(&format!("{url}?click=0,0,{cx},{cy}"), &["--dump-dom"], &profile);
    assert_eq!(attrs(&dom, "data-cell-ready"), vec!["1".to_string()], "the cell request finished");
    assert!(dom.contains("id=\"run-0\""), "no run drawn: {}", std::fs::read_to_string(&err).unwrap());
    assert!(dom.contains("id=\"history-0\""), "no history canvas");
    let one = |name: &str| attrs(&dom, name).pop().unwrap_or_else(|| panic!("no {name}"));
    assert_eq!(one("data-cell"), "2");
    let samples: usize = one("data-samples").parse().unwrap();
    let peak: f64 = one("data-peak-contact-force-n").parse().unwrap();
    let last: f64 = one("data-final-contact-force-n").parse().unwrap();
    // The page's own command, run as a user would: the same numbers.
    let cmd = one("data-command");
    let words: Vec<&str> = cmd.split(' ').collect();
    assert_eq!(words[..2], ["pantoscope", "simulate"], "{cmd}");
    run(p, &words[1..]);
    let out_dir = p.join(words.last().unwrap());
    let (head, rows) = csv_rows(&out_dir.join("history.csv"));
    let f = head.iter().position(|h| h == "contact_force_n").unwrap();
    let forces: Vec<f64> = rows.iter().map(|r| r[f].parse().unwrap()).collect();
    assert_eq!(samples, forces.len(), "samples");
    let max = forces.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert!((peak - max).abs() <= 1e-12 * max.abs(), "peak {peak} vs simulate's {max}");
    let end = *forces.last().unwrap();
    assert!((last - end).abs() <= 1e-12 * end.abs().max(1.0), "final {last} vs simulate's {end}");
    let outcome: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("outcome.json")).unwrap()).unwrap();
    assert_eq!(one("data-cls"), outcome["outcome"]["class"].as_str().unwrap());
    let loss: f64 = one("data-contact-loss-fraction").parse().unwrap();
    assert!((loss - outcome["outcome"]["contact_loss_fraction"].as_f64().unwrap()).abs() < 1e-12);
    // Ctrl-C stops it cleanly.
    let pid = served.0.id().to_string();
    // The shell's own kill: no procps needed.
    assert!(Command::new("sh").args(["-c", &format!("kill -INT {pid}")]).status().unwrap().success());
    let t0 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = served.0.try_wait().unwrap() {
            break s;
        }
        assert!(t0.elapsed().as_secs() < 10, "serve did not stop on SIGINT");
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    assert!(status.success(), "{status:?}");
    assert!(std::fs::read_to_string(&err).unwrap().contains("serve: stopped after"));
}

#[test]
#[cfg_attr(
    pantoscope_no_browser,
    ignore = "no Chromium: apt install chromium (or set PANTOSCOPE_CHROMIUM); .ci/run installs it"
)]
fn trigger_tolerance_criticality_and_sensitivity_folders_have_pages() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    let spec = "[atlas]\nname = \"t\"\npreset = \"frame-flutter\"\n[[axis]]\nparam = \"mu\"\nfrom = -1.0\nto = -0.5\ncount = 4\n[[axis]]\nparam = \"ks\"\nfrom = 3e5\nto = 1e6\ncount = 2\n[run]\nt_s = 2.0\n";
    std::fs::write(p.join("s.toml"), spec).unwrap();
    std::fs::write(
        p.join("tol.toml"),
        "[tolerance]\nname = \"t\"\nsweep = \"s.toml\"\nsamples = 16\nseed = 1\n[[param]]\nparam = \"ks_n_per_m\"\ndist = \"normal\"\npercent = 5\n",
    )
    .unwrap();
    run(p, &["trigger", "s.toml", "--out", "tr", "--backend", "cpu", "--quiet"]);
    let (html, _, dom) = open_page(p, "tr");
    let data = page_data(&html);
    assert_eq!(data["maps"][0]["quantities"][0]["label"], "what starts the cycle");
    assert_eq!(attrs(&dom, "data-nx")[0], "4");
    assert!(html.contains("<img src=\"trigger.png\""));
    run(
        p,
        &[
            "criticality",
            "--design",
            "frame-flutter",
            "--steps",
            "4",
            "--hold-s",
            "1",
            "--verify-s",
            "2",
            "--out",
            "cr",
            "--quiet",
        ],
    );
    let (html, _, _) = open_page(p, "cr");
    assert!(html.contains("<img src=\"criticality.png\"") && html.contains("onset"), "criticality page");
    for (cmd, folder, png) in [("tolerance", "to", "probability.png"), ("sensitivity", "se", "sensitivity.png")] {
        let spec = if cmd == "tolerance" { "tol.toml" } else { "sens.toml" };
        if cmd == "sensitivity" {
            std::fs::write(
                p.join("sens.toml"),
                "[tolerance]\nname = \"d\"\ndesign = \"frame-flutter:mu=-0.6\"\nsamples = 64\nseed = 1\n[[param]]\nparam = \"ks_n_per_m\"\ndist = \"normal\"\npercent = 5\n[[param]]\nparam = \"mu\"\ndist = \"normal\"\nsigma = 0.05\n",
            )
            .unwrap();
        }
        run(p, &[cmd, spec, "--out", folder, "--quiet"]);
        let (html, _, _) = open_page(p, folder);
        assert!(html.contains(&format!("<img src=\"{png}\"")), "{cmd} page");
        if cmd == "tolerance" {
            assert_eq!(page_data(&html)["maps"][0]["quantities"][0]["label"], "P(unstable, linear) [-]");
        }
    }
}
