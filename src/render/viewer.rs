//! `index.html` of an output folder: one self-contained page (inline CSS and JavaScript, no
//! network, no framework) that shows the run's figures, tables and records (Markdown
//! rendered) and, for maps (atlases, comparisons, trigger and tolerance maps), heatmaps drawn
//! on a canvas from the cell data embedded in the page, to explore: zoom and pan, the two
//! mapped axes chosen (the others as sliders or small multiples), the colour range set against
//! a colour bar, boundaries, the mu = 0 line and measured points overlaid, a clicked cell's
//! slices across the map, a difference mode for comparisons, and the view exported as PNG and
//! its cells as CSV. A clicked cell's modes and time history come from `pantoscope serve`
//! ([`crate::serve`]) when the page is served; from `file://` the page shows the equivalent
//! `pantoscope simulate` command. Figures are the sibling PNGs, by relative path; nothing else
//! is loaded.
//!
//! The page's colour scales are the tables of [`super::heatmap`] (RdBu, viridis, the class
//! colours), interpolated the same way, so a cell has the same colour in the PNG and the page.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;
use serde::Serialize;
use serde_json::{json, Value};

use super::heatmap::{Scale, RDBU, VIRIDIS};

static SCRIPT: &str = include_str!("../../assets/viewer/viewer.js");
static STYLE: &str = include_str!("../../assets/viewer/viewer.css");

/// One axis of a map (values in the order of the cell index).
#[derive(Debug, Clone)]
pub struct ViewAxis {
    /// The parameter key (`mu`, `a_mm`): what a `--set` names.
    pub name: String,
    pub unit: String,
    pub values: Vec<f64>,
    pub log: bool,
}

impl ViewAxis {
    /// The engineering symbol the page shows (`a` for `a_mm`).
    pub fn symbol(&self) -> &str {
        crate::model::params::symbol(&self.name)
    }
}

/// Per-cell values of one panel, indexed by cell (axis 0 slowest).
#[derive(Debug, Clone)]
pub enum Values {
    Num(Vec<f64>),
    /// Text per cell (class, error); empty strings are "none".
    Text(Vec<String>),
}

#[derive(Debug, Clone)]
pub struct Column {
    pub key: String,
    /// What hover shows, with the unit.
    pub label: String,
    pub values: Values,
}

/// A quantity the selector offers: a numeric column on a scale.
#[derive(Debug, Clone)]
pub struct Quantity {
    pub key: String,
    /// What the selector and the colour bar say, with the unit.
    pub label: String,
    pub scale: Scale,
}

/// A boundary polyline of one slice (the combination of axes beyond the first two).
#[derive(Debug, Clone)]
pub struct ViewCurve {
    /// `linear` (solid) or `nonlinear` (dashed).
    pub kind: String,
    pub slice: usize,
    pub points: Vec<(f64, f64)>,
}

/// How one cell of a panel is integrated on its own: `pantoscope simulate --preset PRESET
/// --set SETS... --set AXIS=VALUE... --t T_S --dt DT_S` (the page composes the command; the
/// server runs the same model from the folder's own record).
#[derive(Debug, Clone, Serialize)]
pub struct CellSource {
    /// The `--preset` argument: a bundled name or an absolute path.
    pub preset: String,
    /// Overrides every cell shares (the design's, the spec's `[fixed]`), before the axes'.
    pub sets: Vec<String>,
    pub t_s: f64,
    pub dt_s: f64,
}

#[derive(Debug, Clone)]
pub struct MapPanel {
    pub title: String,
    pub columns: Vec<Column>,
    pub curves: Vec<ViewCurve>,
    /// Set where a cell of this panel can be run alone (friction atlases and comparisons).
    pub source: Option<CellSource>,
}

/// A measured point drawn on a map (the first two axes' values) with its observed class.
#[derive(Debug, Clone, Copy)]
pub struct ViewPoint {
    pub x: f64,
    pub y: f64,
    pub unstable: bool,
}

/// Maps over the same axes and on the same scales (an atlas: one panel; a comparison: one
/// panel per design, side by side).
#[derive(Debug, Clone)]
pub struct MapSet {
    pub title: String,
    pub axes: Vec<ViewAxis>,
    pub quantities: Vec<Quantity>,
    pub panels: Vec<MapPanel>,
    /// Measured points over axes 0 and 1 (filled: unstable, open: stable).
    pub points: Vec<ViewPoint>,
}

/// A page: its heading, interactive maps, and the folder's files to show (relative names:
/// PNGs as images, CSV as tables, JSON and Markdown as text).
#[derive(Debug, Clone, Default)]
pub struct Page {
    pub title: String,
    pub lines: Vec<String>,
    pub maps: Vec<MapSet>,
    pub files: Vec<String>,
}

/// Numbers to 6 significant digits (the page shows 4), NaN as null: a million cells stay a
/// few tens of megabytes.
fn num(v: f64) -> Value {
    if !v.is_finite() {
        return Value::Null;
    }
    let s = format!("{v:.5e}");
    json!(s.parse::<f64>().unwrap_or(v))
}

fn scale_json(s: &Scale) -> Value {
    let rgb = |c: &plotters::style::RGBColor| json!([c.0, c.1, c.2]);
    match s {
        Scale::Diverging { lo, hi, label } => json!({"kind": "diverging", "lo": lo, "hi": hi, "label": label}),
        Scale::Sequential { lo, hi, label } => json!({"kind": "sequential", "lo": lo, "hi": hi, "label": label}),
        Scale::Categories(c) | Scale::Ordered(c) => json!({
            "kind": "categories",
            "names": c.iter().map(|x| x.1.clone()).collect::<Vec<_>>(),
            "colors": c.iter().map(|x| rgb(&x.0)).collect::<Vec<_>>(),
        }),
    }
}

fn column_json(c: &Column) -> Value {
    match &c.values {
        Values::Num(v) => json!({"key": c.key, "label": c.label, "num": v.iter().map(|x| num(*x)).collect::<Vec<_>>()}),
        Values::Text(t) => {
            // A string table: a million cells with as many distinct errors stay linear.
            let mut index: std::collections::HashMap<&str, usize> = std::collections::HashMap::new();
            let mut strings: Vec<&str> = Vec::new();
            let codes: Vec<usize> = t
                .iter()
                .map(|s| {
                    *index.entry(s.as_str()).or_insert_with(|| {
                        strings.push(s.as_str());
                        strings.len() - 1
                    })
                })
                .collect();
            json!({"key": c.key, "label": c.label, "strings": strings, "codes": codes})
        }
    }
}

fn map_json(m: &MapSet) -> Value {
    json!({
        "title": m.title,
        // Axis values exact (they are few): a cell's command sets exactly the cell's value.
        "axes": m.axes.iter().map(|a| json!({"name": a.name, "symbol": a.symbol(), "unit": a.unit, "log": a.log,
            "values": a.values.iter().map(|v| if v.is_finite() { json!(v) } else { Value::Null }).collect::<Vec<_>>()})).collect::<Vec<_>>(),
        "quantities": m.quantities.iter().map(|q| json!({"key": q.key, "label": q.label, "scale": scale_json(&q.scale)})).collect::<Vec<_>>(),
        "panels": m.panels.iter().map(|p| json!({
            "title": p.title,
            "columns": p.columns.iter().map(column_json).collect::<Vec<_>>(),
            "curves": p.curves.iter().map(|c| json!({"kind": c.kind, "slice": c.slice,
                "points": c.points.iter().map(|q| json!([num(q.0), num(q.1)])).collect::<Vec<_>>()})).collect::<Vec<_>>(),
            "source": p.source,
        })).collect::<Vec<_>>(),
        "points": m.points.iter().map(|p| json!([num(p.x), num(p.y), p.unstable])).collect::<Vec<_>>(),
    })
}

pub(crate) fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Rows of a CSV shown in full; longer files show their head and a link.
const TABLE_ROWS: usize = 200;
/// Text files (JSON, Markdown) shown up to this many bytes.
const TEXT_BYTES: usize = 200_000;

/// A CSV as a table: its head read in full, the rest only counted (an atlas CSV can be
/// hundreds of megabytes).
fn csv_table(name: &str, path: &Path) -> Option<String> {
    use std::io::BufRead;
    let file = std::io::BufReader::new(std::fs::File::open(path).ok()?);
    let mut rows: Vec<String> = Vec::new();
    let mut count = 0usize;
    for line in file.lines() {
        let line = line.ok()?;
        if line.trim().is_empty() || line.starts_with('#') {
            continue;
        }
        count += 1;
        if rows.len() <= TABLE_ROWS {
            rows.push(line);
        }
    }
    let total = count.saturating_sub(1);
    let mut h = String::new();
    let shown = rows.len().saturating_sub(1);
    let _ = write!(h, "<details open><summary>{} ({total} rows", escape(name));
    if shown < total {
        let _ = write!(h, ", first {shown} shown");
    }
    let _ = write!(h, ") <a href=\"{}\">file</a></summary><div class=\"table\"><table>", escape(name));
    for (i, r) in rows.iter().take(shown + 1).enumerate() {
        let tag = if i == 0 { "th" } else { "td" };
        h += "<tr>";
        for c in r.split(',') {
            let c = c.trim();
            // Long numbers to 6 significant digits, the exact value on hover and in the file.
            match short_number(c).filter(|_| i > 0) {
                Some(s) => {
                    let _ = write!(h, "<{tag} title=\"{}\">{}</{tag}>", escape(c), escape(&s));
                }
                None => {
                    let _ = write!(h, "<{tag}>{}</{tag}>", escape(c));
                }
            }
        }
        h += "</tr>";
    }
    h += "</table></div></details>\n";
    Some(h)
}

/// A table cell's number shortened to 6 significant digits, where that changes it
/// (`0.20000000000000018` -> `0.2`); `None` for text and numbers already short.
pub fn short_number(cell: &str) -> Option<String> {
    let v: f64 = cell.parse().ok()?;
    if !v.is_finite() || cell.len() <= 8 {
        return None;
    }
    let a = v.abs();
    if a == 0.0 {
        return (cell != "0").then(|| "0".to_string());
    }
    let s = if !(1e-4..1e6).contains(&a) {
        let e = format!("{v:.5e}");
        let (m, x) = e.split_once('e')?;
        let m = if m.contains('.') { m.trim_end_matches('0').trim_end_matches('.') } else { m };
        format!("{m}e{x}")
    } else {
        let digits = (5 - a.log10().floor() as i32).clamp(0, 12) as usize;
        let f = format!("{v:.digits$}");
        let f = if f.contains('.') { f.trim_end_matches('0').trim_end_matches('.').to_string() } else { f };
        if f == "-0" {
            "0".to_string()
        } else {
            f
        }
    };
    (s != cell).then_some(s)
}

/// Markdown (a report) as HTML: CommonMark with tables; raw HTML in the text is shown as
/// text, never interpreted, so a report quoting user input cannot inject markup.
pub fn markdown_html(text: &str) -> String {
    use pulldown_cmark::{html, CowStr, Event, Options, Parser, Tag};
    // Links to the web, to mail, or within the folder; any other scheme (javascript:) is dropped.
    let safe = |url: &str| {
        let scheme = url.split_once(':').map(|(s, _)| s).filter(|s| !s.contains('/') && !s.contains('#'));
        scheme.is_none_or(|s| matches!(s.to_ascii_lowercase().as_str(), "http" | "https" | "mailto"))
    };
    let parser = Parser::new_ext(text, Options::ENABLE_TABLES | Options::ENABLE_STRIKETHROUGH).map(|e| match e {
        Event::Html(t) | Event::InlineHtml(t) => Event::Text(t),
        Event::Start(Tag::Link { link_type, dest_url, title, id }) if !safe(&dest_url) => {
            Event::Start(Tag::Link { link_type, dest_url: CowStr::from("#"), title, id })
        }
        Event::Start(Tag::Image { link_type, dest_url, title, id }) if !safe(&dest_url) => {
            Event::Start(Tag::Image { link_type, dest_url: CowStr::from("#"), title, id })
        }
        e => e,
    });
    let mut out = String::new();
    html::push_html(&mut out, parser);
    out
}

fn markdown_block(name: &str, text: &str) -> String {
    format!(
        "<details open class=\"markdown\"><summary>{} <a href=\"{}\">file</a></summary><div class=\"md\">{}</div></details>\n",
        escape(name),
        escape(name),
        markdown_html(text)
    )
}

fn text_block(name: &str, text: &str) -> String {
    let cut = if text.len() > TEXT_BYTES {
        let mut k = TEXT_BYTES;
        while !text.is_char_boundary(k) {
            k -= 1;
        }
        format!("{}\n… (first {} bytes of {}; see the file)", &text[..k], k, text.len())
    } else {
        text.to_string()
    };
    format!(
        "<details><summary>{} <a href=\"{}\">file</a></summary><pre>{}</pre></details>\n",
        escape(name),
        escape(name),
        escape(&cut)
    )
}

/// The page as HTML; `dir` holds the files it lists (read for tables and text).
/// JSON made safe inside a script element: `<`, `>` and `&` as JSON escapes (so neither `</`
/// nor `<!--`, which puts the HTML parser into its script-data-escaped state and lets a later
/// `<script` swallow the viewer's own script, can occur), and U+2028/2029 escaped for older
/// JavaScript parsers. The JSON's meaning is unchanged.
pub fn script_json(json: &str) -> String {
    let mut out = String::with_capacity(json.len());
    for c in json.chars() {
        match c {
            '<' => out.push_str("\\u003c"),
            '>' => out.push_str("\\u003e"),
            '&' => out.push_str("\\u0026"),
            '\u{2028}' => out.push_str("\\u2028"),
            '\u{2029}' => out.push_str("\\u2029"),
            c => out.push(c),
        }
    }
    out
}

pub fn html(page: &Page, dir: &Path) -> String {
    let data = json!({
        "maps": page.maps.iter().map(map_json).collect::<Vec<_>>(),
        "stops": {"rdbu": RDBU.iter().map(|c| [c.0, c.1, c.2]).collect::<Vec<_>>(),
                  "viridis": VIRIDIS.iter().map(|c| [c.0, c.1, c.2]).collect::<Vec<_>>()},
        "missing": [super::heatmap::MISSING.0, super::heatmap::MISSING.1, super::heatmap::MISSING.2],
    });
    let data = script_json(&serde_json::to_string(&data).expect("page data serialises"));
    let mut h = String::with_capacity(data.len() + 20_000);
    h += "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n";
    // Nothing but this file and its sibling images may load: no network, by the browser's rules.
    // `connect-src 'self'`: served by `pantoscope serve`, the page asks its own server for a
    // cell (from file:// there is no such origin); `img-src data:`/`blob:` for the exports.
    h += "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src file: 'self' data: blob:; connect-src 'self'; style-src 'unsafe-inline'; script-src 'unsafe-inline'\">\n";
    // Anything the policy blocks (any attempt to reach the network) is recorded on the page, so
    // a test sees it; registered first, before any element can try to load.
    h += "<script>window.__blocked=[];document.addEventListener('securitypolicyviolation',function(e){window.__blocked.push(e.blockedURI||e.violatedDirective);});</script>\n";
    // No favicon request (the page is the folder's only document).
    h += "<link rel=\"icon\" href=\"data:,\">\n";
    let _ = writeln!(h, "<title>{}</title>\n<style>{STYLE}</style></head><body>", escape(&page.title));
    let _ = writeln!(h, "<h1>{}</h1>", escape(&page.title));
    if !page.lines.is_empty() {
        let _ = writeln!(h, "<pre class=\"lines\">{}</pre>", escape(&page.lines.join("\n")));
    }
    if !page.maps.is_empty() {
        h += "<div id=\"maps\"></div><div id=\"hover\" class=\"hover\"></div>\n";
    }
    let pngs: Vec<&String> = page.files.iter().filter(|f| f.ends_with(".png")).collect();
    if !pngs.is_empty() {
        h += "<h2>Figures</h2><div class=\"figures\">\n";
        for f in pngs {
            let _ = writeln!(
                h,
                "<figure><a href=\"{0}\"><img src=\"{0}\" alt=\"{0}\"></a><figcaption>{0}</figcaption></figure>",
                escape(f)
            );
        }
        h += "</div>\n";
    }
    let others: Vec<&String> = page.files.iter().filter(|f| !f.ends_with(".png") && *f != "index.html").collect();
    if !others.is_empty() {
        h += "<h2>Tables and records</h2>\n";
        for f in others {
            if f.ends_with(".csv") {
                h += &csv_table(f, &dir.join(f)).unwrap_or_default();
            } else if f.ends_with(".md") {
                if let Ok(text) = std::fs::read_to_string(dir.join(f)) {
                    h += &markdown_block(f, &text);
                }
            } else if let Ok(text) = std::fs::read_to_string(dir.join(f)) {
                h += &text_block(f, &text);
            }
        }
    }
    let _ = writeln!(h, "<footer>pantoscope {}</footer>", crate::VERSION);
    let _ = writeln!(h, "<script type=\"application/json\" id=\"data\">{data}</script>");
    let _ = writeln!(h, "<script>{SCRIPT}</script></body></html>");
    h
}

/// Write `index.html` into `dir` (atomically).
pub fn write_index(dir: &Path, page: &Page) -> Result<()> {
    crate::io::write_atomic(&dir.join("index.html"), html(page, dir).as_bytes())
}

/// Write `index.html` of a folder without maps: its figures and tables, under a title and
/// summary lines.
pub fn write_folder_page(dir: &Path, title: &str, lines: Vec<String>) -> Result<()> {
    write_index(dir, &Page { title: title.to_string(), lines, maps: Vec::new(), files: folder_files(dir) })
}

/// The files of a folder as `index.html` lists them (without the page itself and hidden
/// files): sorted by name, except that `before-X` and `after-X` sit next to each other, so a
/// diagnosis shows each figure before and after side by side.
pub fn folder_files(dir: &Path) -> Vec<String> {
    let mut files: Vec<String> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
                .filter_map(|e| e.file_name().to_str().map(str::to_string))
                .filter(|n| !n.starts_with('.') && n != "index.html")
                .collect()
        })
        .unwrap_or_default();
    let key = |n: &String| match (n.strip_prefix("before-"), n.strip_prefix("after-")) {
        (Some(rest), _) => (rest.to_string(), 0),
        (_, Some(rest)) => (rest.to_string(), 1),
        _ => (n.clone(), 0),
    };
    files.sort_by_key(key);
    files
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn page_is_self_contained() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("t.csv"), "a,b\n1,</script>\n").unwrap();
        let page = Page {
            title: "t <x>".into(),
            files: vec!["t.csv".into(), "f.png".into()],
            maps: vec![MapSet {
                title: "m".into(),
                axes: vec![],
                quantities: vec![],
                panels: vec![MapPanel { title: "</script><b>".into(), columns: vec![], curves: vec![], source: None }],
                points: vec![],
            }],
            ..Default::default()
        };
        let h = html(&page, dir.path());
        assert!(!h.contains("http://") && !h.contains("https://"), "no network address");
        assert!(!h.contains("src=\"//"), "no protocol-relative address");
        assert_eq!(h.matches("</script>").count(), 3, "embedded text cannot end a script element");
        assert!(h.contains("<td>&lt;/script&gt;</td>"));
        assert!(h.contains("<img src=\"f.png\""));
    }
}

#[cfg(test)]
mod text_tests {
    use super::*;

    #[test]
    fn long_numbers_shorten_and_short_ones_stay() {
        assert_eq!(short_number("0.20000000000000018").as_deref(), Some("0.2"));
        assert_eq!(short_number("0.0006000000000000001").as_deref(), Some("0.0006"));
        assert_eq!(short_number("-0.19999999999999996").as_deref(), Some("-0.2"));
        assert_eq!(short_number("200000.00000000006").as_deref(), Some("200000"));
        assert_eq!(short_number("9.34221391022292").as_deref(), Some("9.34221"));
        assert_eq!(short_number("1.2345678e-7").as_deref(), Some("1.23457e-7"));
        assert_eq!(short_number("0.5"), None);
        assert_eq!(short_number("0.000000000").as_deref(), Some("0"));
        assert_eq!(short_number("-0.000000000").as_deref(), Some("0"));
        assert_eq!(short_number("collisional_limit_cycle"), None);
    }

    #[test]
    fn markdown_renders_and_raw_html_stays_text() {
        let h = markdown_html(
            "# Title\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n<script>x()</script>\n\nsee <img src=x onerror=y> *em*\n",
        );
        assert!(!h.contains("<img") && h.contains("&lt;img"), "{h}");
        let l = markdown_html("[a](javascript:alert(1)) [b](JavaScript:x) [c](https://x.org/) [d](report.md#x)");
        assert!(!l.to_lowercase().contains("javascript:"), "{l}");
        assert!(l.contains("href=\"https://x.org/\"") && l.contains("href=\"report.md#x\""), "{l}");
        assert!(h.contains("<h1>Title</h1>") && h.contains("<table>") && h.contains("<em>em</em>"), "{h}");
        assert!(!h.contains("<script>") && h.contains("&lt;script&gt;"), "{h}");
    }
}
