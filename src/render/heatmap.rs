//! Heatmaps of gridded results: cells as rectangles on linear or log axes, a colorbar or a
//! legend of categories, boundary curves, labelled regions, measured points.
//!
//! Colour scales are perceptually ordered: growth rates on ColorBrewer's diverging RdBu
//! centred on zero, magnitudes on viridis. Class maps stay readable in greyscale: each nominal
//! class has its own hatching pattern (also in its legend swatch) and cells of different class
//! are outlined. Cells with no value (NaN) are drawn in a hatched dark grey and listed in the
//! legend, so a failed or non-finite cell can never be read as a value of the colour scale. The
//! legend column is stacked top to bottom so no entry overlaps another; region labels are moved
//! off curves and points (checked through the layout record, see [`super::layout`]).

use anyhow::{anyhow, Result};
use plotters::coord::ReverseCoordTranslate;
use plotters::prelude::*;

use super::layout::{encode_png_with_layout, Layout, Rect, TextRole};
use super::{draw_caption, draw_title, ensure_font, first_free, fmt_tick, log_ticks, text_size, tick_count};

/// How cell values become colours.
#[derive(Debug, Clone)]
pub enum Scale {
    /// Blue at `lo` < 0 through white at zero to red at `hi` > 0, each side linear to its own
    /// end: with [`Scale::two_sided`] the ends are the data's, so a stable margin of -4 1/s
    /// shows as clearly as a growth of 20 1/s (a symmetric range painted it one flat blue).
    Diverging { lo: f64, hi: f64, label: String },
    /// Dark to bright over [lo, hi].
    Sequential { lo: f64, hi: f64, label: String },
    /// Nominal classes, integer codes 0.. with a colour and a legend name each; each class
    /// also gets a hatching pattern (greyscale readers tell them apart by it).
    Categories(Vec<(RGBColor, String)>),
    /// Ordered classes (bins of a quantity) on a ramp whose lightness already orders them: no
    /// hatching.
    Ordered(Vec<(RGBColor, String)>),
}

impl Scale {
    /// A diverging scale whose sides end at the most negative and most positive of `values`,
    /// each capped at `cap` in magnitude (a blown-up cell does not wash out the rest); the colour
    /// bar's label says so.
    pub fn two_sided(values: impl Iterator<Item = f64>, cap: f64, label: &str) -> Scale {
        let (mut lo, mut hi) = (0.0f64, 0.0f64);
        for v in values.filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        let tiny = 1e-3 * cap.min(1.0);
        Scale::Diverging {
            lo: lo.max(-cap).min(-tiny),
            hi: hi.min(cap).max(tiny),
            label: format!("{label}; each side to its extreme"),
        }
    }

    /// A diverging scale symmetric about zero (differences, where +x and -x must look alike).
    pub fn symmetric(limit: f64, label: &str) -> Scale {
        Scale::Diverging { lo: -limit, hi: limit, label: label.to_string() }
    }
}

/// ColorBrewer RdBu (11 classes), from positive (red) to negative (blue).
pub const RDBU: [(u8, u8, u8); 11] = [
    (103, 0, 31),
    (178, 24, 43),
    (214, 96, 77),
    (244, 165, 130),
    (253, 219, 199),
    (247, 247, 247),
    (209, 229, 240),
    (146, 197, 222),
    (67, 147, 195),
    (33, 102, 172),
    (5, 48, 97),
];

/// Viridis at 9 stops, dark (low) to bright (high).
pub const VIRIDIS: [(u8, u8, u8); 9] = [
    (68, 1, 84),
    (71, 45, 123),
    (59, 82, 139),
    (44, 114, 142),
    (33, 145, 140),
    (40, 174, 128),
    (94, 201, 98),
    (173, 220, 48),
    (253, 231, 37),
];

/// Piecewise-linear interpolation in a table of stops, `t` in [0, 1] (the viewer's JavaScript
/// interpolates the same tables the same way).
pub fn ramp(stops: &[(u8, u8, u8)], t: f64) -> RGBColor {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let x = t * (stops.len() - 1) as f64;
    let i = (x.floor() as usize).min(stops.len() - 2);
    let f = x - i as f64;
    let (a, b) = (stops[i], stops[i + 1]);
    let c = |p: u8, q: u8| (p as f64 + (q as f64 - p as f64) * f).round() as u8;
    RGBColor(c(a.0, b.0), c(a.1, b.1), c(a.2, b.2))
}

/// Whether pixel `(x, y)` of a cell of nominal class `code` is a hatching pixel: class 0 plain,
/// then diagonal, anti-diagonal, horizontal, cross, dots, vertical, checks.
pub fn pattern(code: usize, x: i32, y: i32) -> bool {
    let (x, y) = (x.rem_euclid(7), y.rem_euclid(7));
    match code % 8 {
        0 => false,
        1 => (x + y) % 7 == 0,
        2 => (x - y).rem_euclid(7) == 0,
        3 => y == 0,
        4 => (x + y) % 7 == 0 || (x - y).rem_euclid(7) == 0,
        5 => x % 4 == 1 && y % 4 == 1,
        6 => x == 0,
        _ => (x < 3) != (y < 3),
    }
}

/// The hatching colour on a fill colour: darker on light fills, lighter on dark ones.
fn hatch_color(c: RGBColor) -> RGBColor {
    let l = 0.2126 * c.0 as f64 + 0.7152 * c.1 as f64 + 0.0722 * c.2 as f64;
    let to = if l > 110.0 { 0.0 } else { 255.0 };
    let m = |v: u8| (v as f64 + (to - v as f64) * 0.55).round() as u8;
    RGBColor(m(c.0), m(c.1), m(c.2))
}

/// One heatmap panel.
#[derive(Debug, Clone)]
pub struct Heatmap {
    pub title: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub x_log: bool,
    pub y_log: bool,
    pub x_label: String,
    pub y_label: String,
    /// `values[iy][ix]`; NaN = missing (failed / non-finite).
    pub values: Vec<Vec<f64>>,
    /// Labels of regions of the plane (KB where mu < 0).
    pub labels: Vec<RegionLabel>,
    /// Short texts at data points (a contour's level), placed at the nearest free spot on a
    /// light box.
    pub notes: Vec<(f64, f64, String)>,
    /// Vertical lines at these x values.
    pub vlines: Vec<f64>,
    /// Measured points (x, y, observed unstable): filled black for unstable, hollow for stable.
    pub points: Vec<(f64, f64, bool)>,
    /// Boundary polylines in data coordinates: solid black (the exact linear boundary) or
    /// dashed (`true`: the nonlinear boundary at the grid's resolution).
    pub curves: Vec<(Vec<(f64, f64)>, bool)>,
}

/// A label naming a region of the plot, drawn inside it: the first of `texts` (longest first)
/// whose box fits between `x_within` (data; infinite for open) and is free, on a light box so it
/// reads on any colour of the scale; left out where none fits.
#[derive(Debug, Clone, PartialEq)]
pub struct RegionLabel {
    pub texts: Vec<String>,
    pub x_within: (f64, f64),
}

pub const MISSING: RGBColor = RGBColor(60, 60, 60);

/// The colour of a cell value on a scale ([`MISSING`] for NaN).
pub fn color_of(scale: &Scale, v: f64) -> RGBColor {
    if !v.is_finite() {
        return MISSING;
    }
    match scale {
        Scale::Diverging { lo, hi, .. } => {
            let end = if v >= 0.0 { *hi } else { -*lo };
            let u = if end > 0.0 { (v / end).clamp(-1.0, 1.0) } else { 0.0 };
            ramp(&RDBU, 0.5 * (1.0 - u))
        }
        Scale::Sequential { lo, hi, .. } => ramp(&VIRIDIS, if hi > lo { (v - lo) / (hi - lo) } else { 0.0 }),
        Scale::Categories(c) | Scale::Ordered(c) => c.get(v as usize).map_or(MISSING, |x| x.0),
    }
}

/// Cell edges (in plotted, possibly log10, space) around sample positions.
fn edges(v: &[f64], log: bool) -> Vec<f64> {
    let p: Vec<f64> = v.iter().map(|x| if log { x.abs().log10() } else { *x }).collect();
    let n = p.len();
    if n == 1 {
        return vec![p[0] - 0.5, p[0] + 0.5];
    }
    let mut e = Vec::with_capacity(n + 1);
    e.push(p[0] - 0.5 * (p[1] - p[0]));
    for i in 0..n - 1 {
        e.push(0.5 * (p[i] + p[i + 1]));
    }
    e.push(p[n - 1] + 0.5 * (p[n - 1] - p[n - 2]));
    e
}

fn tx(v: f64, log: bool) -> f64 {
    if log {
        v.abs().log10()
    } else {
        v
    }
}

/// Legend names of the solid and the dashed curves of an atlas figure.
pub const BOUNDARY_LABELS: (&str, &str) = ("linear boundary (exact)", "nonlinear boundary");

/// Render panels in a grid (`cols` wide) sharing one colour scale, with a colorbar or legend.
pub fn render_heatmaps(
    title: &str,
    panels: &[Heatmap],
    cols: usize,
    scale: &Scale,
    panel_px: (u32, u32),
) -> Result<Vec<u8>> {
    render_heatmaps_with(title, panels, cols, scale, panel_px, BOUNDARY_LABELS)
}

/// [`render_heatmaps`] with the legend names of the solid and the dashed curves.
pub fn render_heatmaps_with(
    title: &str,
    panels: &[Heatmap],
    cols: usize,
    scale: &Scale,
    panel_px: (u32, u32),
    curve_labels: (&str, &str),
) -> Result<Vec<u8>> {
    Ok(render_heatmaps_layout(title, panels, cols, scale, panel_px, curve_labels)?.0)
}

/// The entries of a heatmap legend column below the scale.
struct LegendEntries<'a> {
    measured: bool,
    curves: (bool, bool),
    labels: (&'a str, &'a str),
}

/// One entry of the legend column below the scale: its symbol and its name.
#[derive(Clone, Copy)]
enum Entry<'a> {
    Solid(&'a str),
    Dashed(&'a str),
    MeasuredUnstable,
    MeasuredStable,
    Failed,
}

impl Entry<'_> {
    fn name(&self) -> &str {
        match self {
            Entry::Solid(n) | Entry::Dashed(n) => n,
            Entry::MeasuredUnstable => "measured: unstable",
            Entry::MeasuredStable => "measured: stable",
            Entry::Failed => "failed / non-finite",
        }
    }
}

impl<'a> LegendEntries<'a> {
    fn list(&self) -> Vec<Entry<'a>> {
        let mut n = Vec::new();
        if self.curves.0 {
            n.push(Entry::Solid(self.labels.0));
        }
        if self.curves.1 {
            n.push(Entry::Dashed(self.labels.1));
        }
        if self.measured {
            n.extend([Entry::MeasuredUnstable, Entry::MeasuredStable]);
        }
        n.push(Entry::Failed);
        n
    }
}

const ENTRY_H: i32 = 24;
const BAR_MIN_H: i32 = 150;

/// [`render_heatmaps_with`] and the layout the figure ended up with.
pub fn render_heatmaps_layout(
    title: &str,
    panels: &[Heatmap],
    cols: usize,
    scale: &Scale,
    panel_px: (u32, u32),
    curve_labels: (&str, &str),
) -> Result<(Vec<u8>, Layout)> {
    render_heatmaps_headed(title, "", panels, cols, scale, panel_px, curve_labels)
}

/// [`render_heatmaps_layout`] with a headline under the title: the run's finding in a line
/// (empty: none).
pub fn render_heatmaps_headed(
    title: &str,
    headline: &str,
    panels: &[Heatmap],
    cols: usize,
    scale: &Scale,
    panel_px: (u32, u32),
    curve_labels: (&str, &str),
) -> Result<(Vec<u8>, Layout)> {
    ensure_font();
    let cols = cols.max(1);
    let rows = panels.len().div_ceil(cols).max(1);
    let entries = LegendEntries {
        measured: panels.iter().any(|p| !p.points.is_empty()),
        curves: (
            panels.iter().any(|p| p.curves.iter().any(|c| !c.1)),
            panels.iter().any(|p| p.curves.iter().any(|c| c.1)),
        ),
        labels: curve_labels,
    };
    // The legend column is as wide as its longest entry and as tall as its stack.
    let names = entries.list();
    let mut widest = names.iter().map(|n| text_size(n.name(), 13).0 as i32).max().unwrap_or(0) + 44;
    let scale_h = match scale {
        Scale::Categories(c) | Scale::Ordered(c) => {
            widest = widest.max(c.iter().map(|(_, n)| text_size(n, 13).0 as i32 + 44).max().unwrap_or(0));
            ENTRY_H * c.len() as i32
        }
        Scale::Diverging { .. } | Scale::Sequential { .. } => BAR_MIN_H + 30,
    };
    let legend_w = widest.clamp(190, 320) as u32;
    let stack_h = 10 + scale_h + 20 + ENTRY_H * names.len() as i32 + 10;
    let w = panel_px.0 * cols as u32 + legend_w;
    let title_h_est = if headline.is_empty() { 44 } else { 70 };
    let h = (panel_px.1 * rows as u32 + title_h_est).max(stack_h as u32 + title_h_est);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let mut layout = Layout::new(w, h);
    let mut hatches = Vec::new();
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let err = |e: &dyn std::fmt::Display| anyhow!("drawing failed: {e}");
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut title_h = draw_title(&root, title, (20, 12), &mut layout).map_err(|e| err(&e))?;
        if !headline.is_empty() {
            let (_, rest) = root.split_vertically(title_h);
            title_h += draw_caption(&rest, headline, (16, 11), &mut layout).map_err(|e| err(&e))?;
        }
        let (_, body) = root.split_vertically(title_h);
        let (grid, legend) = body.split_horizontally(w - legend_w);
        let grid = grid.margin(0, (h - title_h).saturating_sub(panel_px.1 * rows as u32), 0, 0);
        let areas = grid.split_evenly((rows, cols));
        for (p, area) in panels.iter().zip(areas.iter()) {
            if let Some(job) = draw_heatmap(p, area, scale, &mut layout).map_err(|e| err(&e))? {
                hatches.push(job);
            }
        }
        hatches.extend(draw_legend(&legend, scale, &entries, &mut layout).map_err(|e| err(&e))?);
        root.present().map_err(|e| err(&e))?;
    }
    for job in &hatches {
        job.apply(&mut buf, w);
    }
    let png = encode_png_with_layout(&buf, w, h, &layout)?;
    Ok((png, layout))
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// Hatching of the pixels of a rectangle by the nominal class of the cell under each pixel; a
/// pixel is changed only while it still has its cell's fill colour, so curves, points and text
/// drawn over the cells stay as drawn.
struct Hatch<'a> {
    rect: Rect,
    /// Cell column of each pixel column (`usize::MAX`: none), cell row of each pixel row.
    col: Vec<usize>,
    row: Vec<usize>,
    /// The panel's class codes (borrowed), or a legend swatch's one.
    codes: std::borrow::Cow<'a, [Vec<f64>]>,
    colors: Vec<RGBColor>,
}

impl Hatch<'_> {
    fn apply(&self, buf: &mut [u8], w: u32) {
        for (j, &iy) in self.row.iter().enumerate() {
            for (i, &ix) in self.col.iter().enumerate() {
                let Some(&v) = self.codes.get(iy).and_then(|r| r.get(ix)) else { continue };
                if !v.is_finite() || v < 0.0 {
                    continue;
                }
                let code = v as usize;
                let (x, y) = (self.rect.x0 + i as i32, self.rect.y0 + j as i32);
                let Some(&fill) = self.colors.get(code) else { continue };
                if !pattern(code, x, y) {
                    continue;
                }
                let k = ((y as u32 * w + x as u32) * 3) as usize;
                if buf[k..k + 3] == [fill.0, fill.1, fill.2] {
                    let c = hatch_color(fill);
                    buf[k..k + 3].copy_from_slice(&[c.0, c.1, c.2]);
                }
            }
        }
    }
}

/// Index of the cell whose edges bracket `v` (edges monotone, either direction).
fn cell_index(edges: &[f64], v: f64) -> usize {
    let n = edges.len() - 1;
    let asc = edges[n] >= edges[0];
    let k = if asc { edges.partition_point(|e| *e <= v) } else { edges.partition_point(|e| *e >= v) };
    if k == 0 || k > n {
        usize::MAX
    } else {
        k - 1
    }
}

fn draw_heatmap<'p>(
    p: &'p Heatmap,
    area: &Area<'_>,
    scale: &Scale,
    layout: &mut Layout,
) -> Result<Option<Hatch<'p>>, Box<dyn std::error::Error>> {
    let xe = edges(&p.x, p.x_log);
    let ye = edges(&p.y, p.y_log);
    let (x0, x1) = (xe[0].min(xe[xe.len() - 1]), xe[0].max(xe[xe.len() - 1]));
    let (y0, y1) = (ye[0].min(ye[ye.len() - 1]), ye[0].max(ye[ye.len() - 1]));
    let caption_h = draw_caption(area, &p.title, (15, 10), layout)?;
    let (_, below) = area.split_vertically(caption_h);
    let mut chart = ChartBuilder::on(&below)
        .margin(10)
        .margin_top(2)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    let (prx, pry) = chart.plotting_area().get_pixel_range();
    let plot = Rect::new(prx.start, pry.start, prx.end, pry.end);
    layout.plots.push(plot);
    let (xl, yl) = (p.x_log, p.y_log);
    layout.extents.push(crate::render::layout::Extent { rect: plot, x: (x0, x1), y: (y0, y1), x_log: xl, y_log: yl });
    let xf = |v: &f64| if xl { String::new() } else { fmt_tick(*v, false) };
    let yf = |v: &f64| if yl { String::new() } else { fmt_tick(*v, false) };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 14))
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .x_labels(if xl { 0 } else { tick_count(plot.width(), 75, 7) })
        .y_labels(if yl { 0 } else { tick_count(plot.height(), 34, 7) })
        .draw()?;
    layout.axis_labels.extend([p.x_label.clone(), p.y_label.clone()]);
    let base = below.get_base_pixel();
    let font = ("sans-serif", 12).into_font().color(&BLACK);
    let sparse = |ticks: Vec<f64>, px: i32, per: i32| -> Vec<f64> {
        let keep = tick_count(px, per, 12).max(2);
        let step = ticks.len().div_ceil(keep).max(1);
        ticks.into_iter().step_by(step).collect()
    };
    if xl {
        for v in sparse(log_ticks(x0, x1), plot.width(), 55) {
            let (px, py) = chart.backend_coord(&(v, y0));
            let s = fmt_tick(v, true);
            let (tw, _) = below.estimate_text_size(&s, &font)?;
            below.draw(&Text::new(s, (px - base.0 - tw as i32 / 2, py - base.1 + 6), font.clone()))?;
        }
    }
    if yl {
        for v in sparse(log_ticks(y0, y1), plot.height(), 24) {
            let (px, py) = chart.backend_coord(&(x0, v));
            let s = fmt_tick(v, true);
            let (tw, th) = below.estimate_text_size(&s, &font)?;
            below.draw(&Text::new(s, (px - base.0 - tw as i32 - 6, py - base.1 - th as i32 / 2), font.clone()))?;
        }
    }
    let mut rects = Vec::with_capacity(p.x.len() * p.y.len());
    for (iy, row) in p.values.iter().enumerate() {
        for (ix, &v) in row.iter().enumerate() {
            rects.push(Rectangle::new([(xe[ix], ye[iy]), (xe[ix + 1], ye[iy + 1])], color_of(scale, v).filled()));
        }
    }
    chart.draw_series(rects)?;
    // Hatch missing cells so they read as "no value", not as a colour of the scale.
    let mut hatch = Vec::new();
    for (iy, row) in p.values.iter().enumerate() {
        for (ix, &v) in row.iter().enumerate() {
            if !v.is_finite() {
                hatch.push(PathElement::new(vec![(xe[ix], ye[iy]), (xe[ix + 1], ye[iy + 1])], WHITE.stroke_width(1)));
            }
        }
    }
    chart.draw_series(hatch)?;
    let categorical = matches!(scale, Scale::Categories(_) | Scale::Ordered(_));
    if categorical {
        // Outlines between cells of different class: class regions read without colour.
        let edge = RGBColor(40, 40, 40).mix(0.55);
        let mut segs = Vec::new();
        let v = &p.values;
        for iy in 0..v.len() {
            for ix in 0..v[iy].len() {
                if ix + 1 < v[iy].len() && v[iy][ix].to_bits() != v[iy][ix + 1].to_bits() {
                    segs.push(PathElement::new(
                        vec![(xe[ix + 1], ye[iy]), (xe[ix + 1], ye[iy + 1])],
                        edge.stroke_width(1),
                    ));
                }
                if iy + 1 < v.len() && v[iy][ix].to_bits() != v[iy + 1][ix].to_bits() {
                    segs.push(PathElement::new(
                        vec![(xe[ix], ye[iy + 1]), (xe[ix + 1], ye[iy + 1])],
                        edge.stroke_width(1),
                    ));
                }
            }
        }
        chart.draw_series(segs)?;
    }
    for (pts, dashed) in &p.curves {
        let line: Vec<(f64, f64)> = pts.iter().map(|&(x, y)| (tx(x, xl), tx(y, yl))).collect();
        let px: Vec<(i32, i32)> = line.iter().map(|q| chart.backend_coord(q)).collect();
        for w in px.windows(2) {
            layout.marks.segment(w[0], w[1], &plot);
        }
        if line.len() == 1 {
            layout.marks.fill(&Rect::new(px[0].0 - 4, px[0].1 - 4, px[0].0 + 5, px[0].1 + 5));
            chart.draw_series(std::iter::once(Circle::new(line[0], 4, BLACK.filled())))?;
        } else if *dashed {
            // White under black dashes: readable on any colour of the scale.
            chart.draw_series(std::iter::once(PathElement::new(line.clone(), WHITE.stroke_width(3))))?;
            chart.draw_series(dashes(
                &line,
                chart.backend_coord(&(x0, y0)),
                chart.backend_coord(&(x1, y1)),
                (x1 - x0, y1 - y0),
            ))?;
        } else {
            chart.draw_series(std::iter::once(PathElement::new(line, BLACK.stroke_width(3))))?;
        }
    }
    for &v in &p.vlines {
        let x = tx(v, xl);
        layout.marks.segment(chart.backend_coord(&(x, y0)), chart.backend_coord(&(x, y1)), &plot);
        chart.draw_series(std::iter::once(PathElement::new(vec![(x, y0), (x, y1)], BLACK.mix(0.5).stroke_width(1))))?;
    }
    for &(x, y, unstable) in &p.points {
        let c = (tx(x, xl), tx(y, yl));
        // Points off the grid are left out rather than pinned to its border.
        if !(x0..=x1).contains(&c.0) || !(y0..=y1).contains(&c.1) {
            continue;
        }
        let q = chart.backend_coord(&c);
        layout.marks.fill(&Rect::new(q.0 - 5, q.1 - 5, q.0 + 6, q.1 + 6));
        if unstable {
            chart.draw_series(std::iter::once(Circle::new(c, 5, BLACK.filled())))?;
        } else {
            chart.draw_series(std::iter::once(Circle::new(c, 5, WHITE.filled())))?;
            chart.draw_series(std::iter::once(Circle::new(c, 5, BLACK.stroke_width(2))))?;
        }
    }
    for (x, y, text) in &p.notes {
        let at = chart.backend_coord(&(tx(*x, xl), tx(*y, yl)));
        let (tw, th) = text_size(text, 12);
        let size = (tw as i32 + 6, th as i32 + 4);
        let mut cands = vec![(at.0 + 4, at.1 - size.1 / 2)];
        cands.extend(crate::render::candidates_near(at, size, 120));
        if let Some(r) = first_free(layout, &cands, size, &plot) {
            let (bx, by) = (r.x0 - base.0, r.y0 - base.1);
            below.draw(&Rectangle::new([(bx, by), (bx + size.0, by + size.1)], WHITE.mix(0.85).filled()))?;
            below.draw(&Text::new(text.clone(), (bx + 3, by + 2), ("sans-serif", 12).into_font().color(&BLACK)))?;
            layout.text(TextRole::Label, text, r);
        }
    }
    // Region labels inside their region, top first, on a light box (contrast on dark red or
    // viridis' darkest purple as on white).
    let label_font = ("sans-serif", 14).into_font().color(&BLACK);
    for l in &p.labels {
        let lo = if l.x_within.0.is_finite() { tx(l.x_within.0, xl).max(x0) } else { x0 };
        let hi = if l.x_within.1.is_finite() { tx(l.x_within.1, xl).min(x1) } else { x1 };
        if lo >= hi {
            continue;
        }
        let (px_lo, px_hi) = (chart.backend_coord(&(lo, y0)).0, chart.backend_coord(&(hi, y0)).0);
        let within = Rect::new(px_lo.min(px_hi) + 3, plot.y0 + 3, px_lo.max(px_hi) - 3, plot.y1 - 3);
        for text in &l.texts {
            let (tw, th) = text_size(text, 14);
            let size = (tw as i32 + 8, th as i32 + 6);
            let cands: Vec<(i32, i32)> = (within.y0..=within.y1 - size.1)
                .step_by(6)
                .flat_map(|y| (within.x0..=within.x1 - size.0).step_by(6).map(move |x| (x, y)))
                .collect();
            if let Some(r) = first_free(layout, &cands, size, &within) {
                let (bx, by) = (r.x0 - base.0, r.y0 - base.1);
                below.draw(&Rectangle::new([(bx, by), (bx + size.0, by + size.1)], WHITE.mix(0.85).filled()))?;
                below.draw(&Rectangle::new(
                    [(bx, by), (bx + size.0, by + size.1)],
                    RGBColor(90, 90, 90).stroke_width(1),
                ))?;
                below.draw(&Text::new(text.clone(), (bx + 4, by + 3), label_font.clone()))?;
                layout.text(TextRole::Label, text, r);
                break;
            }
        }
    }
    let Scale::Categories(c) = scale else { return Ok(None) };
    let col = (plot.x0..plot.x1)
        .map(|px| chart.as_coord_spec().reverse_translate((px, plot.y0)).map_or(usize::MAX, |d| cell_index(&xe, d.0)))
        .collect();
    let row = (plot.y0..plot.y1)
        .map(|py| chart.as_coord_spec().reverse_translate((plot.x0, py)).map_or(usize::MAX, |d| cell_index(&ye, d.1)))
        .collect();
    Ok(Some(Hatch {
        rect: plot,
        col,
        row,
        codes: std::borrow::Cow::Borrowed(&p.values),
        colors: c.iter().map(|x| x.0).collect(),
    }))
}

/// Dashes along a polyline, about 8 pixels on and 6 off: the pixel box of the plot and its data
/// extent give the scale.
fn dashes(line: &[(f64, f64)], p0: (i32, i32), p1: (i32, i32), extent: (f64, f64)) -> Vec<PathElement<(f64, f64)>> {
    let sx = (p1.0 - p0.0).abs().max(1) as f64 / extent.0.abs().max(f64::MIN_POSITIVE);
    let sy = (p1.1 - p0.1).abs().max(1) as f64 / extent.1.abs().max(f64::MIN_POSITIVE);
    let mut out = Vec::new();
    let (on, period) = (8.0, 14.0);
    let mut phase = 0.0;
    for w in line.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = (((b.0 - a.0) * sx).powi(2) + ((b.1 - a.1) * sy).powi(2)).sqrt();
        let mut s = 0.0;
        while s < len {
            let in_period = (phase + s) % period;
            let step = if in_period < on { on - in_period } else { period - in_period };
            let e = (s + step).min(len);
            if in_period < on && len > 0.0 {
                let p = |u: f64| (a.0 + (b.0 - a.0) * u / len, a.1 + (b.1 - a.1) * u / len);
                out.push(PathElement::new(vec![p(s), p(e)], BLACK.stroke_width(2)));
            }
            s = e + 1e-9;
        }
        phase = (phase + len) % period;
    }
    out
}

/// Draw the legend column top to bottom (the scale, then the curve, measured and failed
/// entries); returns the hatching of the class swatches.
fn draw_legend(
    area: &Area<'_>,
    scale: &Scale,
    entries: &LegendEntries<'_>,
    layout: &mut Layout,
) -> Result<Vec<Hatch<'static>>, Box<dyn std::error::Error>> {
    let font = ("sans-serif", 13).into_font().color(&BLACK);
    let base = area.get_base_pixel();
    let (aw, ah) = area.dim_in_pixel();
    let names = entries.list();
    let below_h = 20 + ENTRY_H * names.len() as i32;
    let mut hatches = Vec::new();
    let mut y = 10;
    let text =
        |area: &Area<'_>, s: &str, x: i32, y: i32, layout: &mut Layout| -> Result<(), Box<dyn std::error::Error>> {
            let (tw, th) = text_size(s, 13);
            area.draw(&Text::new(s.to_string(), (x, y), font.clone()))?;
            layout.text(TextRole::Legend, s, Rect::at(base.0 + x, base.1 + y, tw, th));
            Ok(())
        };
    match scale {
        Scale::Categories(c) | Scale::Ordered(c) => {
            for (i, (color, name)) in c.iter().enumerate() {
                area.draw(&Rectangle::new([(10, y), (30, y + 18)], color.filled()))?;
                if matches!(scale, Scale::Categories(_)) {
                    hatches.push(Hatch {
                        rect: Rect::new(base.0 + 11, base.1 + y + 1, base.0 + 29, base.1 + y + 17),
                        col: vec![0; 18],
                        row: vec![0; 16],
                        codes: std::borrow::Cow::Owned(vec![vec![i as f64]]),
                        colors: c.iter().map(|x| x.0).collect(),
                    });
                }
                area.draw(&Rectangle::new([(10, y), (30, y + 18)], BLACK.stroke_width(1)))?;
                text(area, name, 36, y + 2, layout)?;
                y += ENTRY_H;
            }
        }
        Scale::Diverging { lo, hi, label } => y = colorbar(area, *lo, *hi, label, scale, ah as i32 - below_h, layout)?,
        Scale::Sequential { lo, hi, label } => y = colorbar(area, *lo, *hi, label, scale, ah as i32 - below_h, layout)?,
    }
    y += 20;
    for e in &names {
        match e {
            Entry::MeasuredUnstable => area.draw(&Circle::new((20, y + 9), 5, BLACK.filled()))?,
            Entry::MeasuredStable => area.draw(&Circle::new((20, y + 9), 5, BLACK.stroke_width(2)))?,
            Entry::Failed => {
                area.draw(&Rectangle::new([(10, y), (30, y + 18)], MISSING.filled()))?;
                area.draw(&PathElement::new(vec![(10, y), (30, y + 18)], WHITE.stroke_width(1)))?;
            }
            Entry::Dashed(_) => {
                area.draw(&PathElement::new(vec![(10, y + 9), (18, y + 9)], BLACK.stroke_width(2)))?;
                area.draw(&PathElement::new(vec![(22, y + 9), (30, y + 9)], BLACK.stroke_width(2)))?;
            }
            Entry::Solid(_) => area.draw(&PathElement::new(vec![(10, y + 9), (30, y + 9)], BLACK.stroke_width(3)))?,
        }
        text(area, e.name(), 36, y + 2, layout)?;
        y += ENTRY_H;
    }
    layout.legends.push(Rect::new(base.0 + 4, base.1 + 4, base.0 + aw as i32 - 2, base.1 + y));
    Ok(hatches)
}

/// "Nice" ticks (1, 2, 5 x 10^k steps) over [lo, hi], about `n` of them.
fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let span = hi - lo;
    if span.is_nan() || span <= 0.0 {
        return vec![lo];
    }
    let raw = span / n.max(2) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).map(|v| if v.abs() < step * 1e-9 { 0.0 } else { v }).collect()
}

/// A vertical colour bar with its label above and ticks beside; returns the y below it.
fn colorbar(
    area: &Area<'_>,
    lo: f64,
    hi: f64,
    label: &str,
    scale: &Scale,
    room: i32,
    layout: &mut Layout,
) -> Result<i32, Box<dyn std::error::Error>> {
    // A map with no finite value (every cell failed) has no scale of its own: draw 0..1 rather
    // than ask for infinitely many ticks.
    let (lo, hi) = if lo.is_finite() && hi.is_finite() && hi > lo { (lo, hi) } else { (0.0, 1.0) };
    let base = area.get_base_pixel();
    let (aw, _) = area.dim_in_pixel();
    let (lines, size, dims) = super::layout::fit_text(label, aw.saturating_sub(16), (14, 10));
    let mut y = 10;
    for (line, (lw, lh)) in lines.iter().zip(&dims) {
        area.draw(&Text::new(line.clone(), (10, y), ("sans-serif", size).into_font().color(&BLACK)))?;
        layout.text(TextRole::Legend, line, Rect::at(base.0 + 10, base.1 + y, *lw, *lh));
        y += (size as f64 * 1.25).ceil() as i32;
    }
    y += 8;
    let bar_h = (room - y - 10).clamp(BAR_MIN_H, 420);
    let (top, bottom) = (y, y + bar_h);
    let n = bar_h.max(1);
    for i in 0..n {
        let v = hi - (hi - lo) * (i as f64 + 0.5) / n as f64;
        area.draw(&Rectangle::new([(14, top + i), (34, top + i + 1)], color_of(scale, v).filled()))?;
    }
    area.draw(&Rectangle::new([(14, top), (34, bottom)], BLACK.stroke_width(1)))?;
    let font = ("sans-serif", 12).into_font().color(&BLACK);
    for v in nice_ticks(lo, hi, (bar_h / 28).max(3) as usize) {
        let py = bottom - ((v - lo) / (hi - lo) * bar_h as f64).round() as i32;
        area.draw(&PathElement::new(vec![(34, py), (39, py)], BLACK.stroke_width(1)))?;
        let s = fmt_tick(v, false);
        let (_, th) = text_size(&s, 12);
        area.draw(&Text::new(s, (42, py - th as i32 / 2), font.clone()))?;
    }
    Ok(bottom + 6)
}
