//! PNG figures from result data: line plots with linear or log axes, stacked panels, labelled
//! markers. Rendering never computes physics: it takes finished series and draws them.
//!
//! Text uses the bundled DejaVu Sans through ab_glyph, so figures render identically on a
//! headless server with no system fonts.

pub mod heatmap;

use std::sync::Once;

use anyhow::{anyhow, Result};
use plotters::prelude::*;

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
    pub markers: Vec<Marker>,
    /// Horizontal reference line (e.g. Re = 0).
    pub hline: Option<f64>,
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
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

/// Render a figure to PNG bytes.
pub fn render_png(fig: &Figure) -> Result<Vec<u8>> {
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
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("drawing failed: {e}"))?;
        let root = root
            .titled(&fig.title, ("sans-serif", 22).into_font().color(&BLACK))
            .map_err(|e| anyhow!("drawing failed: {e}"))?;
        let areas = root.split_evenly((fig.panels.len().max(1), 1));
        for (panel, area) in fig.panels.iter().zip(areas.iter()) {
            draw_panel(panel, area).map_err(|e| anyhow!("drawing failed: {e}"))?;
        }
        root.present().map_err(|e| anyhow!("drawing failed: {e}"))?;
    }
    encode_png(buf, w, h)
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

pub(crate) fn encode_png(buf: Vec<u8>, w: u32, h: u32) -> Result<Vec<u8>> {
    let img = image::RgbImage::from_raw(w, h, buf).ok_or_else(|| anyhow!("image buffer size mismatch"))?;
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)?;
    Ok(out.into_inner())
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

fn draw_panel(p: &Panel, area: &Area<'_>) -> Result<(), Box<dyn std::error::Error>> {
    let xs = p.series.iter().flat_map(|s| s.points.iter().map(|q| tx(q.0, p.x_log)));
    let ys = p.series.iter().flat_map(|s| s.points.iter().map(|q| tx(q.1, p.y_log)));
    let (x0, x1) = p.x_range.map(|(a, b)| (tx(a, p.x_log), tx(b, p.x_log))).unwrap_or_else(|| range_of(xs));
    let (mut y0, mut y1) = p.y_range.map(|(a, b)| (tx(a, p.y_log), tx(b, p.y_log))).unwrap_or_else(|| range_of(ys));
    if p.y_range.is_none() {
        let pad = 0.05 * (y1 - y0);
        y0 -= pad;
        y1 += pad;
    }
    let x_keys = if p.x_log { log_ticks(x0, x1) } else { Vec::new() };
    let y_keys = if p.y_log { log_ticks(y0, y1) } else { Vec::new() };
    let mut builder = ChartBuilder::on(area);
    builder.margin(12).x_label_area_size(42).y_label_area_size(70).caption(&p.title, ("sans-serif", 17));
    // Log axes are drawn in log10 space; their 1-2-5 ticks and grid are placed by hand below.
    let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1)?;
    let (xl, yl) = (p.x_log, p.y_log);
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
        .x_labels(if xl { 0 } else { 8 })
        .y_labels(if yl { 0 } else { 8 });
    if xl {
        mesh.disable_x_mesh();
    }
    if yl {
        mesh.disable_y_mesh();
    }
    mesh.draw()?;
    let base = area.get_base_pixel();
    let tick_font = ("sans-serif", 13).into_font().color(&BLACK);
    let grid = RGBColor(225, 225, 225);
    for &v in &x_keys {
        chart.draw_series(LineSeries::new([(v, y0), (v, y1)], grid.stroke_width(1)))?;
        let (px, py) = chart.backend_coord(&(v, y0));
        let label = fmt_tick(v, true);
        let (tw, _) = area.estimate_text_size(&label, &tick_font)?;
        area.draw(&Text::new(label, (px - base.0 - tw as i32 / 2, py - base.1 + 6), tick_font.clone()))?;
    }
    for &v in &y_keys {
        chart.draw_series(LineSeries::new([(x0, v), (x1, v)], grid.stroke_width(1)))?;
        let (px, py) = chart.backend_coord(&(x0, v));
        let label = fmt_tick(v, true);
        let (tw, th) = area.estimate_text_size(&label, &tick_font)?;
        area.draw(&Text::new(label, (px - base.0 - tw as i32 - 6, py - base.1 - th as i32 / 2), tick_font.clone()))?;
    }
    if let Some(hl) = p.hline {
        let y = tx(hl, p.y_log);
        chart.draw_series(LineSeries::new([(x0, y), (x1, y)], BLACK.mix(0.6).stroke_width(1)))?;
    }
    let mut has_legend = false;
    for s in &p.series {
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .map(|q| (tx(q.0, p.x_log), tx(q.1, p.y_log)))
            .filter(|q| q.0.is_finite() && q.1.is_finite())
            .collect();
        let color = s.color;
        let style = color.stroke_width(s.width);
        let ann = chart.draw_series(LineSeries::new(pts, style))?;
        if let Some(label) = &s.label {
            has_legend = true;
            ann.label(label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(3)));
        }
    }
    for m in &p.markers {
        let (x, y) = (tx(m.x, p.x_log), tx(m.y, p.y_log));
        if !(x.is_finite() && y.is_finite()) {
            continue;
        }
        chart.draw_series(std::iter::once(Circle::new((x, y), 4, RED.filled())))?;
        chart.draw_series(std::iter::once(Text::new(
            m.text.clone(),
            (x, y),
            ("sans-serif", 13).into_font().color(&BLACK),
        )))?;
    }
    if has_legend {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font(("sans-serif", 13))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()?;
    }
    Ok(())
}
