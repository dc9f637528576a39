//! PNG figures from result data: line plots with linear or log axes, stacked panels, labelled
//! markers. Rendering never computes physics: it takes finished series and draws them.
//!
//! Text uses the bundled DejaVu Sans through ab_glyph, so figures render identically on a
//! headless server with no system fonts.

pub mod heatmap;
pub mod layout;
pub mod viewer;

use std::sync::Once;

use anyhow::{anyhow, Result};
use plotters::prelude::*;

pub use layout::{read_layout, Drawn, DrawnKind, Extent, Layout, Rect, TextRole};

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

pub(crate) fn ensure_font() {
    REGISTER.call_once(|| {
        // The font is compiled in: failure here is a build defect, not a user error.
        if plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
            panic!("the bundled DejaVu Sans font does not parse");
        }
    });
}

/// Distinct, colour-blind-safe-ish palette (Okabe-Ito).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(240, 228, 66),
    RGBColor(0, 0, 0),
];
pub const GREY: RGBColor = RGBColor(170, 170, 170);
pub const RED: RGBColor = RGBColor(200, 30, 30);
pub const BLUE: RGBColor = RGBColor(30, 60, 200);

#[derive(Debug, Clone)]
pub struct Series {
    pub label: Option<String>,
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
    pub width: u32,
}

/// How a point of a [`Dots`] series is drawn: classes told apart without colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DotStyle {
    /// A filled disc (an unstable / positive observation).
    Filled,
    /// A hollow circle (a stable / negative one).
    Open,
    /// A wide black ring around the point (a misclassified one), drawn over the others.
    Ring,
}

/// Points without a line: one marker each.
#[derive(Debug, Clone)]
pub struct Dots {
    pub label: Option<String>,
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
    pub style: DotStyle,
}

/// A band between two curves (an uncertainty band), drawn under the lines in one flat colour.
#[derive(Debug, Clone)]
pub struct Fill {
    pub label: Option<String>,
    /// `(x, lower, upper)`.
    pub points: Vec<(f64, f64, f64)>,
    pub color: RGBColor,
}

/// A stretch of x shaded over the plot's full height (a statistics window), drawn under the grid.
#[derive(Debug, Clone)]
pub struct Span {
    pub label: Option<String>,
    pub x: (f64, f64),
    pub color: RGBColor,
}

/// An indicator strip above the plot on the plot's x axis, filled where a condition holds
/// (contact lost): a yes/no quantity kept off the plot's own axis and units.
#[derive(Debug, Clone)]
pub struct Strip {
    /// Written left of the strip.
    pub label: String,
    /// x stretches where the condition holds.
    pub spans: Vec<(f64, f64)>,
    pub color: RGBColor,
}

/// Positions marked by small upward triangles on the plot's bottom edge (supports).
#[derive(Debug, Clone)]
pub struct Ticks {
    pub label: String,
    pub x: Vec<f64>,
    pub color: RGBColor,
}

/// A bar from 0 to `value` across `x`: filled solid, or hatched (diagonal lines on white), so
/// two kinds of bar read apart without colour.
#[derive(Debug, Clone)]
pub struct Bar {
    pub label: Option<String>,
    pub x: (f64, f64),
    pub value: f64,
    pub color: RGBColor,
    pub hatched: bool,
}

/// Whether the pixel `(x, y)` of a hatched area carries the hatch colour: diagonal lines 2 px
/// wide every 6 px.
pub fn hatch(x: i32, y: i32) -> bool {
    (x + y).rem_euclid(6) < 2
}

#[derive(Debug, Clone)]
pub struct Marker {
    pub x: f64,
    pub y: f64,
    pub text: String,
}

#[derive(Debug, Clone, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_log: bool,
    pub y_log: bool,
    pub series: Vec<Series>,
    /// Point series, drawn over the lines.
    pub dots: Vec<Dots>,
    pub markers: Vec<Marker>,
    /// Horizontal reference line (e.g. Re = 0).
    pub hline: Option<f64>,
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    /// Named x positions (a categorical axis): drawn instead of numeric tick labels.
    pub x_names: Vec<(f64, String)>,
    /// Bands between curves, drawn under the lines.
    pub fills: Vec<Fill>,
    /// Shaded x stretches over the full height, under everything.
    pub spans: Vec<Span>,
    /// Indicator strips above the plot, top to bottom.
    pub strips: Vec<Strip>,
    /// Marked positions on the bottom edge.
    pub ticks: Option<Ticks>,
    pub bars: Vec<Bar>,
    /// Lines of text under the caption (what a statistic is computed on, a warning).
    pub notes: Vec<String>,
}

#[derive(Debug, Clone)]
pub struct Figure {
    pub title: String,
    pub width: u32,
    pub height: u32,
    /// Stacked top to bottom.
    pub panels: Vec<Panel>,
}

/// One curve of a line panel: label (None: not in the legend), points, colour.
pub type Curve = (Option<String>, Vec<(f64, f64)>, RGBColor);

/// A frequency-response magnitude panel: log-log, frequency in Hz, one line a curve
/// (`(label, points, colour)`), optional labelled peaks. The one FRF panel of the project:
/// `frf`, the FRF replay and the diagnosis draw with it.
pub fn frf_panel(title: String, y_label: &str, curves: Vec<Curve>, markers: Vec<Marker>) -> Panel {
    Panel {
        title,
        x_label: "frequency [Hz]".into(),
        y_label: y_label.into(),
        x_log: true,
        y_log: true,
        series: curves.into_iter().map(|(label, points, color)| Series { label, points, color, width: 2 }).collect(),
        markers,
        ..Default::default()
    }
}

/// 1-2-5 ticks per decade in log10 space covering [lo, hi] (log10 values).
pub(crate) fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let mut t = Vec::new();
    for d in (lo.floor() as i32)..=(hi.ceil() as i32) {
        let steps: &[f64] = if hi - lo > 4.0 { &[1.0] } else { &[1.0, 2.0, 5.0] };
        for m in steps {
            let v = (m * 10f64.powi(d)).log10();
            if v >= lo - 1e-9 && v <= hi + 1e-9 {
                t.push(v);
            }
        }
    }
    t
}

pub(crate) fn fmt_tick(v: f64, log: bool) -> String {
    let x = if log { 10f64.powf(v) } else { v };
    let a = x.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{x:.0e}")
    } else if a >= 100.0 || (log && (a - a.round()).abs() < 1e-9 && a >= 1.0) {
        format!("{x:.0}")
    } else if a >= 1.0 {
        format!("{x:.1}")
    } else {
        let s = format!("{x:.3}");
        s.trim_end_matches('0').to_string()
    }
}

fn range_of(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 * (1.0 + lo.abs()) {
        return (lo - 0.5 - lo.abs() * 0.05, hi + 0.5 + hi.abs() * 0.05);
    }
    (lo, hi)
}

fn tx(v: f64, log: bool) -> f64 {
    if log {
        if v > 0.0 {
            v.log10()
        } else {
            f64::NAN
        }
    } else {
        v
    }
}

/// Render a figure to PNG bytes (with its layout record embedded, see [`layout`]).
pub fn render_png(fig: &Figure) -> Result<Vec<u8>> {
    Ok(render_png_layout(fig)?.0)
}

/// [`render_png`] and the layout the figure ended up with.
pub fn render_png_layout(fig: &Figure) -> Result<(Vec<u8>, Layout)> {
    let thinned;
    let fig = if fig.panels.iter().any(|p| p.series.iter().any(|s| s.points.len() > MAX_SERIES_POINTS)) {
        thinned = Figure {
            panels: fig
                .panels
                .iter()
                .map(|p| Panel {
                    series: p.series.iter().map(|s| Series { points: min_max_thin(&s.points), ..s.clone() }).collect(),
                    ..p.clone()
                })
                .collect(),
            ..fig.clone()
        };
        &thinned
    } else {
        fig
    };
    ensure_font();
    let (w, h) = (fig.width, fig.height);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let mut layout = Layout::new(w, h);
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let err = |e: &dyn std::fmt::Display| anyhow!("drawing failed: {e}");
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let title_h = draw_title(&root, &fig.title, (22, 13), &mut layout).map_err(|e| err(&e))?;
        let (_, body) = root.split_vertically(title_h);
        let areas = body.split_evenly((fig.panels.len().max(1), 1));
        for (panel, area) in fig.panels.iter().zip(areas.iter()) {
            // A legend goes inside the plot where no mark is; where there is no such place the
            // panel is drawn again with the legend beside the plot.
            let mut trial = layout.clone();
            let placed = draw_panel(panel, area, false, &mut trial).map_err(|e| err(&e))?;
            if !placed {
                area.fill(&WHITE).map_err(|e| err(&e))?;
                trial = layout.clone();
                draw_panel(panel, area, true, &mut trial).map_err(|e| err(&e))?;
            }
            layout = trial;
        }
        root.present().map_err(|e| err(&e))?;
    }
    let png = layout::encode_png_with_layout(&buf, w, h, &layout)?;
    Ok((png, layout))
}

/// The file name of a path as given (titles name the file, not where it lies).
pub fn file_name(path: &str) -> &str {
    std::path::Path::new(path).file_name().and_then(|n| n.to_str()).unwrap_or(path)
}

/// Pixel size of a text in the bundled font.
pub(crate) fn text_size(text: &str, size: u32) -> (u32, u32) {
    ensure_font();
    ("sans-serif", size).into_font().box_size(text).unwrap_or((text.chars().count() as u32 * size / 2, size))
}

/// Draw a title fitted to the area's width (shrunk, wrapped or shortened, see
/// [`layout::fit_text`]), centred at the top; returns the height it takes.
pub(crate) fn draw_title<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    text: &str,
    sizes: (u32, u32),
    layout: &mut Layout,
) -> Result<u32, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    draw_heading(area, text, sizes, TextRole::Title, (6, 6, 20, 1.25), layout)
}

/// Draw a panel caption fitted to the area's width; returns the height it takes.
pub(crate) fn draw_caption<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    text: &str,
    sizes: (u32, u32),
    layout: &mut Layout,
) -> Result<u32, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    if text.is_empty() {
        return Ok(8);
    }
    draw_heading(area, text, sizes, TextRole::Caption, (8, 2, 24, 1.2), layout)
}

/// Centred fitted lines at the top of an area, recorded with `role`; `(space above, space
/// below, side margins in total, line spacing)`.
fn draw_heading<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    text: &str,
    sizes: (u32, u32),
    role: TextRole,
    (top, bottom, margins, spacing): (i32, i32, u32, f64),
    layout: &mut Layout,
) -> Result<u32, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let (w, _) = area.dim_in_pixel();
    let base = area.get_base_pixel();
    let (lines, size, dims) = layout::fit_text(text, w.saturating_sub(margins).max(20), sizes);
    let mut y = top;
    let line_h = (size as f64 * spacing).ceil() as i32;
    for (line, (lw, lh)) in lines.iter().zip(&dims) {
        let x = (w as i32 - *lw as i32) / 2;
        area.draw(&Text::new(line.clone(), (x, y), ("sans-serif", size).into_font().color(&BLACK)))?;
        layout.text(role, line, Rect::at(base.0 + x, base.1 + y, *lw, *lh));
        y += line_h;
    }
    Ok((y + bottom) as u32)
}

/// Tick-label count for an axis of `px` pixels: no crowding in small multiples.
pub(crate) fn tick_count(px: i32, per_label: i32, max: usize) -> usize {
    ((px / per_label.max(1)).max(2) as usize).min(max)
}

/// The first box of size `(w, h)` among candidate top-left corners that is free (inside
/// `within`, over no mark and no placed text).
pub(crate) fn first_free(layout: &Layout, cands: &[(i32, i32)], size: (i32, i32), within: &Rect) -> Option<Rect> {
    cands.iter().map(|&(x, y)| Rect::new(x, y, x + size.0, y + size.1)).find(|r| layout.free(r, within))
}

/// Candidate top-left corners for a box of `size` near the point `p`, nearest first, out to
/// `radius` pixels: right/left/above/below first, then rings.
pub(crate) fn candidates_near(p: (i32, i32), size: (i32, i32), radius: i32) -> Vec<(i32, i32)> {
    let (w, h) = size;
    let mut c = vec![
        (p.0 + 7, p.1 - h - 4),
        (p.0 - w - 7, p.1 - h - 4),
        (p.0 - w / 2, p.1 - h - 8),
        (p.0 + 8, p.1 - h / 2),
        (p.0 - w - 8, p.1 - h / 2),
        (p.0 + 7, p.1 + 5),
        (p.0 - w - 7, p.1 + 5),
        (p.0 - w / 2, p.1 + 8),
    ];
    let mut r = 14;
    while r <= radius {
        let n = (r / 3).max(8);
        for k in 0..n {
            let a = std::f64::consts::TAU * k as f64 / n as f64 - std::f64::consts::FRAC_PI_2;
            let (cx, cy) = (p.0 as f64 + r as f64 * a.cos(), p.1 as f64 + r as f64 * a.sin());
            c.push(((cx - w as f64 / 2.0).round() as i32, (cy - h as f64 / 2.0).round() as i32));
        }
        r += 8;
    }
    c
}

/// Lines longer than this are thinned before drawing (a 600 s history has 6 million samples,
/// a figure a thousand pixels).
pub const MAX_SERIES_POINTS: usize = 200_000;

/// Keep, per bucket of consecutive points, the first and the points of least and greatest y:
/// the drawn envelope (every peak and trough) is the full series'.
fn min_max_thin(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    if pts.len() <= MAX_SERIES_POINTS {
        return pts.to_vec();
    }
    let bucket = pts.len().div_ceil(MAX_SERIES_POINTS / 3);
    let mut out = Vec::with_capacity(MAX_SERIES_POINTS);
    for b in pts.chunks(bucket) {
        let lo = b.iter().min_by(|x, y| x.1.total_cmp(&y.1)).expect("non-empty bucket");
        let hi = b.iter().max_by(|x, y| x.1.total_cmp(&y.1)).expect("non-empty bucket");
        let mut keep = [b[0], *lo, *hi];
        keep.sort_by(|x, y| x.0.total_cmp(&y.0));
        out.extend(keep);
    }
    out
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// Height of one legend entry.
const LEGEND_ROW: i32 = 19;

/// Vertical room one indicator strip takes above the plot, and the strip's own height.
const STRIP_ROW: i32 = 20;
const STRIP_H: i32 = 11;

/// Share of an axis' range the data keep clear of the frame on each side, y and x: no trace
/// runs along the plot's edge, whatever range was asked for.
const FRAME_CLEAR: (f64, f64) = (0.03, 0.015);

/// How a legend entry shows its element.
#[derive(Clone, Copy)]
enum Glyph {
    Line,
    Dot(DotStyle),
    Swatch,
    Hatch,
    Triangle,
}

/// `(lo, hi)` widened so the data extremes `(dlo, dhi)` lie at least `share` of the range inside
/// it (a bound far from the data, an axis cut on purpose, is left as it is).
fn clear_of_frame((lo, hi): (f64, f64), (dlo, dhi): (f64, f64), share: f64) -> (f64, f64) {
    if !(dlo.is_finite() && dhi.is_finite()) || hi <= lo {
        return (lo, hi);
    }
    let m = share * (hi - lo);
    let lo = if (dlo - lo).abs() < m { dlo - m } else { lo };
    let hi = if (hi - dhi).abs() < m { dhi + m } else { hi };
    (lo, hi)
}

/// A polyline cut to the box `[x0, x1] x [y0, y1]`: the pieces inside, each ending where it
/// crosses the edge (plotters would otherwise draw a point outside on the frame, so a curve
/// above an axis cut on purpose ran along the top edge).
fn clip_polyline(pts: &[(f64, f64)], (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let inside = |q: &(f64, f64)| (x0..=x1).contains(&q.0) && (y0..=y1).contains(&q.1);
    if pts.iter().all(inside) {
        return vec![pts.to_vec()];
    }
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    if pts.len() == 1 && inside(&pts[0]) {
        return vec![pts.to_vec()];
    }
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        // Liang-Barsky: the part t0..t1 of a -> b inside the box.
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let mut keep = true;
        for (p, q) in [(-dx, a.0 - x0), (dx, x1 - a.0), (-dy, a.1 - y0), (dy, y1 - a.1)] {
            if p == 0.0 {
                if q < 0.0 {
                    keep = false;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
        if !keep || t0 > t1 {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            continue;
        }
        let (s, e) = ((a.0 + t0 * dx, a.1 + t0 * dy), (a.0 + t1 * dx, a.1 + t1 * dy));
        if cur.last() != Some(&s) {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            cur.push(s);
        }
        cur.push(e);
        if t1 < 1.0 {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Draw one panel; `legend_beside`: the legend gets its own column right of the plot. Returns
/// false when the legend was to go inside and no place there is free of marks (nothing is
/// recorded then; the caller draws the panel again with the legend beside).
fn draw_panel(
    p: &Panel,
    area: &Area<'_>,
    legend_beside: bool,
    layout: &mut Layout,
) -> Result<bool, Box<dyn std::error::Error>> {
    let (xl, yl) = (p.x_log, p.y_log);
    let xs: Vec<f64> = p
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|q| q.0))
        .chain(p.dots.iter().flat_map(|s| s.points.iter().map(|q| q.0)))
        .chain(p.fills.iter().flat_map(|f| f.points.iter().map(|q| q.0)))
        .chain(p.bars.iter().flat_map(|b| [b.x.0, b.x.1]))
        .map(|v| tx(v, xl))
        .collect();
    let ys: Vec<f64> = p
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|q| q.1))
        .chain(p.dots.iter().flat_map(|s| s.points.iter().map(|q| q.1)))
        .chain(p.fills.iter().flat_map(|f| f.points.iter().flat_map(|q| [q.1, q.2])))
        .chain(p.bars.iter().flat_map(|b| [0.0, b.value]))
        .map(|v| tx(v, yl))
        .collect();
    let (dx0, dx1) = range_of(xs.iter().copied());
    let (dy0, dy1) = range_of(ys.iter().copied());
    let has_data = xs.iter().any(|v| v.is_finite());
    let (mut x0, mut x1) = p.x_range.map(|(a, b)| (tx(a, xl), tx(b, xl))).unwrap_or((dx0, dx1));
    let (mut y0, mut y1) = p.y_range.map(|(a, b)| (tx(a, yl), tx(b, yl))).unwrap_or((dy0, dy1));
    if p.y_range.is_none() {
        let pad = 0.05 * (y1 - y0);
        y0 -= pad;
        y1 += pad;
    }
    if has_data {
        (x0, x1) = clear_of_frame((x0, x1), (dx0, dx1), FRAME_CLEAR.1);
        (y0, y1) = clear_of_frame((y0, y1), (dy0, dy1), FRAME_CLEAR.0);
    }
    let mut entries: Vec<(&str, RGBColor, Glyph)> = Vec::new();
    entries.extend(p.spans.iter().filter_map(|s| s.label.as_deref().map(|l| (l, s.color, Glyph::Swatch))));
    entries.extend(p.fills.iter().filter_map(|f| f.label.as_deref().map(|l| (l, f.color, Glyph::Swatch))));
    entries.extend(p.series.iter().filter_map(|s| s.label.as_deref().map(|l| (l, s.color, Glyph::Line))));
    entries.extend(p.bars.iter().filter_map(|b| {
        b.label.as_deref().map(|l| (l, b.color, if b.hatched { Glyph::Hatch } else { Glyph::Swatch }))
    }));
    entries.extend(p.dots.iter().filter_map(|d| d.label.as_deref().map(|l| (l, d.color, Glyph::Dot(d.style)))));
    entries.extend(p.ticks.iter().map(|t| (t.label.as_str(), t.color, Glyph::Triangle)));
    let legend_size = (
        30 + entries.iter().map(|(l, _, _)| text_size(l, 13).0 as i32).max().unwrap_or(0) + 8,
        LEGEND_ROW * entries.len() as i32 + 8,
    );
    let mut caption_h = draw_caption(area, &p.title, (17, 11), layout)?;
    for note in &p.notes {
        let (_, rest) = area.split_vertically(caption_h);
        caption_h += draw_heading(&rest, note, (13, 10), TextRole::Caption, (0, 3, 24, 1.2), layout)?;
    }
    let (_, below) = area.split_vertically(caption_h);
    let (chart_area, legend_area) = if legend_beside && !entries.is_empty() {
        let (aw, _) = below.dim_in_pixel();
        let (a, b) = below.split_horizontally(aw.saturating_sub(legend_size.0 as u32 + 16));
        (a, Some(b))
    } else {
        (below, None)
    };
    let x_keys = if xl { log_ticks(x0, x1) } else { Vec::new() };
    let y_keys = if yl { log_ticks(y0, y1) } else { Vec::new() };
    let mut builder = ChartBuilder::on(&chart_area);
    builder
        .margin(12)
        .margin_top(4 + STRIP_ROW * p.strips.len() as i32 + if p.strips.is_empty() { 0 } else { 6 })
        .x_label_area_size(42)
        .y_label_area_size(70);
    // Log axes are drawn in log10 space; their 1-2-5 ticks and grid are placed by hand below.
    let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1)?;
    let (prx, pry) = chart.plotting_area().get_pixel_range();
    let plot = Rect::new(prx.start, pry.start, prx.end, pry.end);
    let plot_index = layout.plots.len();
    layout.plots.push(plot);
    layout.extents.push(Extent { rect: plot, x: (x0, x1), y: (y0, y1), x_log: xl, y_log: yl });
    // Every mark and every placement first, so a panel whose legend finds no free place inside
    // is given up before anything but its caption is drawn.
    let tf = |q: &(f64, f64)| (tx(q.0, xl), tx(q.1, yl));
    let hline = p.hline.map(|hl| tx(hl, yl));
    if let Some(y) = hline {
        layout.marks.segment(chart.backend_coord(&(x0, y)), chart.backend_coord(&(x1, y)), &plot);
    }
    let lines: Vec<Vec<Vec<(f64, f64)>>> = p
        .series
        .iter()
        .map(|s| {
            let pts: Vec<(f64, f64)> = s.points.iter().map(tf).filter(|q| q.0.is_finite() && q.1.is_finite()).collect();
            clip_polyline(&pts, (x0, x1), (y0, y1))
        })
        .collect();
    let mark_line = |layout: &mut Layout, pts: &[(f64, f64)]| {
        let px: Vec<(i32, i32)> = pts.iter().map(|q| chart.backend_coord(q)).collect();
        if px.len() == 1 {
            layout.marks.mark(px[0].0, px[0].1);
        }
        for w in px.windows(2) {
            layout.marks.segment(w[0], w[1], &plot);
        }
    };
    for pts in lines.iter().flatten() {
        mark_line(layout, pts);
    }
    let bands: Vec<Vec<(f64, f64, f64)>> = p
        .fills
        .iter()
        .map(|f| {
            f.points
                .iter()
                .map(|q| (tx(q.0, xl), tx(q.1, yl), tx(q.2, yl)))
                .filter(|q| q.0.is_finite() && q.1.is_finite() && q.2.is_finite())
                .collect()
        })
        .collect();
    for b in &bands {
        mark_line(layout, &b.iter().map(|q| (q.0, q.1)).collect::<Vec<_>>());
        mark_line(layout, &b.iter().map(|q| (q.0, q.2)).collect::<Vec<_>>());
    }
    let bar_px: Vec<Rect> = p
        .bars
        .iter()
        .map(|b| {
            let (a, c) = (
                chart.backend_coord(&(tx(b.x.0, xl), tx(0.0, yl))),
                chart.backend_coord(&(tx(b.x.1, xl), tx(b.value, yl))),
            );
            Rect::new(a.0.min(c.0), a.1.min(c.1), a.0.max(c.0) + 1, a.1.max(c.1) + 1)
        })
        .collect();
    for r in &bar_px {
        layout.marks.fill(r);
    }
    let tick_px: Vec<i32> = p
        .ticks
        .iter()
        .flat_map(|t| t.x.iter())
        .map(|&x| tx(x, xl))
        .filter(|x| (x0..=x1).contains(x))
        .map(|x| chart.backend_coord(&(x, y0)).0)
        .collect();
    for &c in &tick_px {
        layout.marks.fill(&Rect::new(c - 5, plot.y1 - 10, c + 6, plot.y1));
    }
    let strip_x = (chart.backend_coord(&(dx0.max(x0), y0)).0, chart.backend_coord(&(dx1.min(x1), y0)).0);
    let strip_rects: Vec<Rect> = (0..p.strips.len() as i32)
        .map(|i| {
            let bottom = plot.y0 - 10 - STRIP_ROW * (p.strips.len() as i32 - 1 - i);
            Rect::new(strip_x.0, bottom - STRIP_H, strip_x.1.max(strip_x.0 + 1), bottom)
        })
        .collect();
    for r in &strip_rects {
        layout.marks.fill(r);
    }
    let markers: Vec<((f64, f64), &str)> = p
        .markers
        .iter()
        .map(|m| (tf(&(m.x, m.y)), m.text.as_str()))
        .filter(|(q, _)| q.0.is_finite() && q.1.is_finite())
        .collect();
    for (q, _) in &markers {
        let c = chart.backend_coord(q);
        layout.marks.fill(&Rect::new(c.0 - 4, c.1 - 4, c.0 + 5, c.1 + 5));
    }
    let dots: Vec<(&Dots, Vec<(f64, f64)>)> = p
        .dots
        .iter()
        .map(|d| (d, d.points.iter().map(tf).filter(|q| q.0.is_finite() && q.1.is_finite()).collect()))
        .collect();
    for (d, pts) in &dots {
        let r = if d.style == DotStyle::Ring { 9 } else { 5 };
        for q in pts {
            let c = chart.backend_coord(q);
            layout.marks.fill(&Rect::new(c.0 - r, c.1 - r, c.0 + r + 1, c.1 + r + 1));
        }
    }
    // Labels after every mark is known, so none lands on a later curve or marker.
    let mut labels = Vec::new();
    for (q, text) in &markers {
        let c = chart.backend_coord(q);
        let (tw, th) = text_size(text, 13);
        let size = (tw as i32 + 2, th as i32 + 2);
        if let Some(r) = first_free(layout, &candidates_near(c, size, 90), size, &plot) {
            layout.text(TextRole::Label, text, r);
            labels.push((c, *text, r));
        }
    }
    let legend = if entries.is_empty() {
        None
    } else if let Some(la) = &legend_area {
        let b = la.get_base_pixel();
        Some(Rect::new(b.0 + 8, plot.y0, b.0 + 8 + legend_size.0, plot.y0 + legend_size.1))
    } else {
        let (w, h) = legend_size;
        let (l, r, t, b) = (plot.x0 + 8, plot.x1 - 8 - w, plot.y0 + 8, plot.y1 - 8 - h);
        let (cx, cy) = ((plot.x0 + plot.x1 - w) / 2, (plot.y0 + plot.y1 - h) / 2);
        let cands = [(l, t), (r, t), (r, b), (l, b), (cx, t), (cx, b), (l, cy), (r, cy)];
        match first_free(layout, &cands, legend_size, &plot) {
            Some(r) => Some(r),
            None => return Ok(false),
        }
    };

    let base = chart_area.get_base_pixel();
    let to_chart = |x: i32, y: i32| (x - base.0, y - base.1);
    // Shaded stretches first: the grid and everything else are drawn over them.
    for s in &p.spans {
        let (a, b) = (tx(s.x.0, xl).clamp(x0, x1), tx(s.x.1, xl).clamp(x0, x1));
        if b > a {
            chart.draw_series(std::iter::once(Rectangle::new([(a, y0), (b, y1)], s.color.filled())))?;
        }
    }
    let x_fmt = |v: &f64| if xl { String::new() } else { fmt_tick(*v, false) };
    let y_fmt = |v: &f64| if yl { String::new() } else { fmt_tick(*v, false) };
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .light_line_style(RGBColor(235, 235, 235))
        .x_labels(if xl || !p.x_names.is_empty() { 0 } else { tick_count(plot.width(), 80, 8) })
        .y_labels(if yl { 0 } else { tick_count(plot.height(), 36, 8) });
    if xl {
        mesh.disable_x_mesh();
    }
    if yl {
        mesh.disable_y_mesh();
    }
    mesh.draw()?;
    // A categorical x axis (named positions) has no unit to carry.
    if p.x_names.is_empty() {
        layout.axis_labels.push(p.x_label.clone());
    }
    layout.axis_labels.push(p.y_label.clone());
    let tick_font = ("sans-serif", 13).into_font().color(&BLACK);
    for (v, name) in &p.x_names {
        let (px, py) = chart.backend_coord(&(*v, y0));
        let (tw, _) = chart_area.estimate_text_size(name, &tick_font)?;
        chart_area.draw(&Text::new(name.clone(), (px - base.0 - tw as i32 / 2, py - base.1 + 6), tick_font.clone()))?;
    }
    let grid = RGBColor(225, 225, 225);
    for &v in &x_keys {
        chart.draw_series(LineSeries::new([(v, y0), (v, y1)], grid.stroke_width(1)))?;
        let (px, py) = chart.backend_coord(&(v, y0));
        let label = fmt_tick(v, true);
        let (tw, _) = chart_area.estimate_text_size(&label, &tick_font)?;
        chart_area.draw(&Text::new(label, (px - base.0 - tw as i32 / 2, py - base.1 + 6), tick_font.clone()))?;
    }
    for &v in &y_keys {
        chart.draw_series(LineSeries::new([(x0, v), (x1, v)], grid.stroke_width(1)))?;
        let (px, py) = chart.backend_coord(&(x0, v));
        let label = fmt_tick(v, true);
        let (tw, th) = chart_area.estimate_text_size(&label, &tick_font)?;
        chart_area.draw(&Text::new(
            label,
            (px - base.0 - tw as i32 - 6, py - base.1 - th as i32 / 2),
            tick_font.clone(),
        ))?;
    }
    let rgb = |c: RGBColor| [c.0, c.1, c.2];
    for (f, b) in p.fills.iter().zip(&bands) {
        if b.len() < 2 {
            continue;
        }
        let outline: Vec<(f64, f64)> = b.iter().map(|q| (q.0, q.2)).chain(b.iter().rev().map(|q| (q.0, q.1))).collect();
        chart.draw_series(std::iter::once(Polygon::new(outline, f.color.filled())))?;
        layout.drawn.push(Drawn {
            plot: plot_index,
            kind: DrawnKind::Band,
            label: f.label.clone(),
            color: rgb(f.color),
            rect: None,
            fraction: None,
            length_px: 0.0,
            width_px: 0,
        });
    }
    for (b, r) in p.bars.iter().zip(&bar_px) {
        let (a, c) = (to_chart(r.x0, r.y0), to_chart(r.x1 - 1, r.y1 - 1));
        if b.hatched {
            chart_area.draw(&Rectangle::new([a, c], WHITE.filled()))?;
            for y in r.y0..r.y1 {
                for x in r.x0..r.x1 {
                    if hatch(x, y) {
                        chart_area.draw_pixel(to_chart(x, y), &b.color)?;
                    }
                }
            }
            chart_area.draw(&Rectangle::new([a, c], b.color.stroke_width(2)))?;
        } else {
            chart_area.draw(&Rectangle::new([a, c], b.color.filled()))?;
        }
        layout.drawn.push(Drawn {
            plot: plot_index,
            kind: if b.hatched { DrawnKind::HatchedBar } else { DrawnKind::SolidBar },
            label: b.label.clone(),
            color: rgb(b.color),
            rect: Some(*r),
            fraction: None,
            length_px: 0.0,
            width_px: 0,
        });
    }
    if let Some(y) = hline {
        chart.draw_series(LineSeries::new([(x0, y), (x1, y)], BLACK.mix(0.6).stroke_width(1)))?;
    }
    for (s, pieces) in p.series.iter().zip(lines) {
        if pieces.is_empty() {
            continue;
        }
        let mut length_px = 0.0;
        for pts in pieces {
            let px: Vec<(i32, i32)> = pts.iter().map(|q| chart.backend_coord(q)).collect();
            length_px +=
                px.windows(2).map(|w| f64::from(w[1].0 - w[0].0).hypot(f64::from(w[1].1 - w[0].1))).sum::<f64>();
            chart.draw_series(LineSeries::new(pts, s.color.stroke_width(s.width)))?;
        }
        layout.drawn.push(Drawn {
            plot: plot_index,
            kind: DrawnKind::Line,
            label: s.label.clone(),
            color: rgb(s.color),
            rect: None,
            fraction: None,
            length_px,
            width_px: s.width,
        });
    }
    if let Some(t) = &p.ticks {
        for &c in &tick_px {
            let tri = vec![to_chart(c - 5, plot.y1 - 1), to_chart(c + 5, plot.y1 - 1), to_chart(c, plot.y1 - 10)];
            chart_area.draw(&Polygon::new(tri, t.color.filled()))?;
        }
    }
    let strip_font = ("sans-serif", 13).into_font().color(&BLACK);
    for (s, r) in p.strips.iter().zip(&strip_rects) {
        let span = (dx1.min(x1) - dx0.max(x0)).max(f64::MIN_POSITIVE);
        let mut covered = 0.0;
        for &(a, b) in &s.spans {
            let (a, b) = (tx(a, xl).max(dx0.max(x0)), tx(b, xl).min(dx1.min(x1)));
            if b <= a {
                continue;
            }
            covered += b - a;
            let (pa, pb) = (chart.backend_coord(&(a, y0)).0, chart.backend_coord(&(b, y0)).0);
            chart_area.draw(&Rectangle::new([to_chart(pa, r.y0), to_chart(pb.max(pa + 1), r.y1)], s.color.filled()))?;
        }
        chart_area
            .draw(&Rectangle::new([to_chart(r.x0, r.y0), to_chart(r.x1, r.y1)], BLACK.mix(0.5).stroke_width(1)))?;
        let (tw, th) = text_size(&s.label, 13);
        let (lx, ly) = (r.x0 - 8 - tw as i32, (r.y0 + r.y1) / 2 - th as i32 / 2);
        chart_area.draw(&Text::new(s.label.clone(), to_chart(lx, ly), strip_font.clone()))?;
        layout.text(TextRole::Legend, &s.label, Rect::at(lx, ly, tw, th));
        layout.drawn.push(Drawn {
            plot: plot_index,
            kind: DrawnKind::Strip,
            label: Some(s.label.clone()),
            color: rgb(s.color),
            rect: Some(*r),
            fraction: Some(covered / span),
            length_px: 0.0,
            width_px: 0,
        });
    }
    for (q, _) in &markers {
        chart.draw_series(std::iter::once(Circle::new(*q, 4, RED.filled())))?;
    }
    // Rings last, over the discs they mark.
    let mut order: Vec<&(&Dots, Vec<(f64, f64)>)> = dots.iter().collect();
    order.sort_by_key(|(d, _)| d.style == DotStyle::Ring);
    for (d, pts) in order {
        for q in pts {
            match d.style {
                DotStyle::Filled => {
                    chart.draw_series(std::iter::once(Circle::new(*q, 5, d.color.filled())))?;
                }
                DotStyle::Open => {
                    chart.draw_series(std::iter::once(Circle::new(*q, 5, WHITE.filled())))?;
                    chart.draw_series(std::iter::once(Circle::new(*q, 5, d.color.stroke_width(2))))?;
                }
                DotStyle::Ring => {
                    chart.draw_series(std::iter::once(Circle::new(*q, 9, d.color.stroke_width(2))))?;
                }
            }
        }
    }
    let label_font = ("sans-serif", 13).into_font().color(&BLACK);
    for (c, text, r) in labels {
        if ((r.x0 + r.x1) / 2 - c.0).abs() + ((r.y0 + r.y1) / 2 - c.1).abs() > 40 {
            // Far from its marker: a leader line to the nearest edge of the label.
            let to = (c.0.clamp(r.x0, r.x1), if c.1 < r.y0 { r.y0 } else { r.y1 });
            chart_area.draw(&PathElement::new(
                vec![(c.0 - base.0, c.1 - base.1), (to.0 - base.0, to.1 - base.1)],
                GREY.stroke_width(1),
            ))?;
        }
        chart_area.draw(&Text::new(text.to_string(), (r.x0 + 1 - base.0, r.y0 + 1 - base.1), label_font.clone()))?;
    }
    let Some(legend) = legend else { return Ok(true) };
    let root = area.get_base_pixel();
    let to_area = |x: i32, y: i32| (x - root.0, y - root.1);
    area.draw(&Rectangle::new([to_area(legend.x0, legend.y0), to_area(legend.x1, legend.y1)], WHITE.filled()))?;
    area.draw(&Rectangle::new(
        [to_area(legend.x0, legend.y0), to_area(legend.x1, legend.y1)],
        BLACK.mix(0.4).stroke_width(1),
    ))?;
    for (i, (name, color, glyph)) in entries.iter().enumerate() {
        let y = legend.y0 + 4 + LEGEND_ROW * i as i32;
        let (lx, ly) = to_area(legend.x0 + 6, y + LEGEND_ROW / 2);
        match glyph {
            Glyph::Line => area.draw(&PathElement::new(vec![(lx, ly), (lx + 18, ly)], color.stroke_width(3)))?,
            Glyph::Dot(DotStyle::Filled) => area.draw(&Circle::new((lx + 9, ly), 5, color.filled()))?,
            Glyph::Dot(DotStyle::Open) => area.draw(&Circle::new((lx + 9, ly), 5, color.stroke_width(2)))?,
            Glyph::Dot(DotStyle::Ring) => area.draw(&Circle::new((lx + 9, ly), 7, color.stroke_width(2)))?,
            Glyph::Swatch => area.draw(&Rectangle::new([(lx, ly - 6), (lx + 18, ly + 6)], color.filled()))?,
            Glyph::Hatch => {
                for yy in ly - 6..=ly + 6 {
                    for xx in lx..=lx + 18 {
                        if hatch(xx + root.0, yy + root.1) {
                            area.draw_pixel((xx, yy), color)?;
                        }
                    }
                }
                area.draw(&Rectangle::new([(lx, ly - 6), (lx + 18, ly + 6)], color.stroke_width(2)))?
            }
            Glyph::Triangle => {
                area.draw(&Polygon::new(vec![(lx + 4, ly + 5), (lx + 14, ly + 5), (lx + 9, ly - 5)], color.filled()))?
            }
        }
        let (tw, th) = text_size(name, 13);
        let (tx0, ty0) = (legend.x0 + 30, y + (LEGEND_ROW - th as i32) / 2);
        area.draw(&Text::new(name.to_string(), to_area(tx0, ty0), ("sans-serif", 13).into_font().color(&BLACK)))?;
        layout.text(TextRole::Legend, name, Rect::at(tx0, ty0, tw, th));
    }
    layout.legends.push(legend);
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::heatmap::{color_of, pattern, render_heatmaps_layout, Heatmap, Scale, BOUNDARY_LABELS};
    use super::*;

    fn luminance(c: RGBColor) -> f64 {
        0.2126 * c.0 as f64 + 0.7152 * c.1 as f64 + 0.0722 * c.2 as f64
    }

    /// Lines through every corner and the middle: no free place inside for the legend.
    fn crowded() -> Figure {
        let zig: Vec<(f64, f64)> = (0..=400).map(|i| (i as f64 / 400.0, if i % 2 == 0 { 0.0 } else { 1.0 })).collect();
        Figure {
            title: "a title far too long to fit on one line of a figure this narrow: /some/deep/directory/tree/with/a/data/file.csv and more".into(),
            width: 500,
            height: 360,
            panels: vec![Panel {
                title: "every corner is taken".into(),
                x_label: "x [m]".into(),
                y_label: "y [m]".into(),
                series: vec![Series { label: Some("zigzag".into()), points: zig, color: BLUE, width: 1 }],
                ..Default::default()
            }],
        }
    }

    #[test]
    fn legend_goes_beside_when_the_plot_is_full_and_titles_fit() {
        let (png, layout) = render_png_layout(&crowded()).unwrap();
        assert_eq!(read_layout(&png).as_ref(), Some(&layout));
        assert!(layout.violations().is_empty(), "{:#?}", layout.violations());
        assert_eq!(layout.legends.len(), 1);
        assert!(!layout.legends[0].intersects(&layout.plots[0]), "{:?} {:?}", layout.legends, layout.plots);
        let titles: Vec<_> = layout.texts.iter().filter(|t| t.role == TextRole::Title).collect();
        assert!(!titles.is_empty() && titles.iter().all(|t| t.rect.inside(&layout.image())));
    }

    #[test]
    fn legend_stays_inside_where_a_corner_is_free() {
        let mut fig = crowded();
        fig.panels[0].series[0].points = (0..=100).map(|i| (i as f64, (i as f64 / 10.0).sin())).collect();
        fig.panels[0].y_range = Some((-1.0, 3.0));
        let (_, layout) = render_png_layout(&fig).unwrap();
        assert!(layout.violations().is_empty(), "{:#?}", layout.violations());
        assert!(layout.legends[0].inside(&layout.plots[0]));
    }

    #[test]
    fn the_rules_catch_a_legend_over_data_and_a_unitless_axis() {
        let (_, mut layout) = render_png_layout(&crowded()).unwrap();
        layout.legends.push(layout.plots[0]);
        layout.axis_labels.push("friction".into());
        let v = layout.violations();
        assert!(v.iter().any(|m| m.contains("legend") && m.contains("covers a data mark")), "{v:?}");
        assert!(v.iter().any(|m| m.contains("names no unit")), "{v:?}");
    }

    #[test]
    fn region_labels_stay_inside_their_region_and_off_curves() {
        let n = 20;
        let x: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let values = vec![vec![1.0; n]; n];
        let curve: Vec<(f64, f64)> = (0..n).map(|i| (10.0, i as f64)).collect();
        let hm = Heatmap {
            title: "labels".into(),
            x: x.clone(),
            y: x,
            x_log: false,
            y_log: false,
            x_label: "x [m]".into(),
            y_label: "y [m]".into(),
            values,
            labels: vec![super::heatmap::RegionLabel {
                texts: vec!["RIGHT OF THE CURVE".into()],
                x_within: (10.0, f64::INFINITY),
            }],
            notes: vec![],
            vlines: vec![],
            points: vec![(12.0, 10.0, true)],
            curves: vec![(curve, false)],
        };
        let scale = Scale::symmetric(2.0, "v [1/s]");
        let (_, layout) = render_heatmaps_layout("t", &[hm], 1, &scale, (400, 400), BOUNDARY_LABELS).unwrap();
        assert!(layout.violations().is_empty(), "{:#?}", layout.violations());
        let l = layout.texts.iter().find(|t| t.role == TextRole::Label).expect("the label is drawn");
        let e = layout.extents[0];
        assert!(e.x_at(l.rect.x0) > 10.0, "{l:?} starts left of x = 10 ({})", e.x_at(l.rect.x0));
    }

    #[test]
    fn colour_scales_are_ordered_and_centred() {
        let d = Scale::symmetric(1.0, "");
        assert_eq!(color_of(&d, 0.0), RGBColor(247, 247, 247));
        let mut last = (f64::INFINITY, f64::INFINITY);
        for i in 1..=20 {
            let u = i as f64 / 20.0;
            let (p, n) = (luminance(color_of(&d, u)), luminance(color_of(&d, -u)));
            // Darker with |value| on both sides: greyscale still orders magnitude.
            assert!(p < last.0 && n < last.1, "{u}: {p} {n}");
            last = (p, n);
        }
        let s = Scale::Sequential { lo: 0.0, hi: 1.0, label: String::new() };
        let l: Vec<f64> = (0..=20).map(|i| luminance(color_of(&s, i as f64 / 20.0))).collect();
        assert!(l.windows(2).all(|w| w[1] > w[0]), "{l:?}");
        assert_eq!(color_of(&s, f64::NAN), super::heatmap::MISSING);
    }

    #[test]
    fn a_two_sided_scale_shows_the_stable_margin() {
        // Re from -4 to 20 1/s: symmetric limits made -4 and -2 nearly the same pale blue.
        let s = Scale::two_sided([-4.0, 0.5, 20.0].into_iter(), 20.0, "Re [1/s]");
        let Scale::Diverging { lo, hi, ref label } = s else { panic!("diverging") };
        assert_eq!((lo, hi), (-4.0, 20.0));
        assert!(label.contains("each side to its extreme"), "{label}");
        assert_eq!(color_of(&s, -4.0), color_of(&s, -100.0), "the stable end is the scale's end");
        let (l4, l2, l0) = (luminance(color_of(&s, -4.0)), luminance(color_of(&s, -2.0)), luminance(color_of(&s, 0.0)));
        assert!(l0 - l2 > 0.2 && l2 - l4 > 0.1, "margin shades: {l4} {l2} {l0}");
        let sym = Scale::symmetric(20.0, "");
        let d_sym = luminance(color_of(&sym, -2.0)) - luminance(color_of(&sym, -4.0));
        assert!(l2 - l4 > 3.0 * d_sym, "two-sided {} vs symmetric {d_sym}", l2 - l4);
    }

    #[test]
    fn polylines_are_cut_at_the_box() {
        let pts = [(0.0, 0.0), (1.0, 2.0), (2.0, 0.0), (3.0, 0.5)];
        let pieces = clip_polyline(&pts, (0.0, 3.0), (0.0, 1.0));
        assert_eq!(pieces, vec![vec![(0.0, 0.0), (0.5, 1.0)], vec![(1.5, 1.0), (2.0, 0.0), (3.0, 0.5)]]);
        assert_eq!(clip_polyline(&pts[..1], (0.0, 3.0), (0.0, 1.0)), vec![vec![(0.0, 0.0)]]);
        assert!(clip_polyline(&[(0.0, 5.0), (1.0, 6.0)], (0.0, 3.0), (0.0, 1.0)).is_empty());
    }

    #[test]
    fn class_patterns_differ() {
        let tile = |c: usize| (0..49).map(|k| pattern(c, k % 7, k / 7)).collect::<Vec<_>>();
        for a in 0..8 {
            for b in a + 1..8 {
                assert_ne!(tile(a), tile(b), "classes {a} and {b} hatch alike");
            }
        }
    }
}
