//! Heatmaps of gridded results: cells as rectangles on linear or log axes, a colorbar or a
//! legend of categories, an optional boundary drawn along cell edges, labelled regions.
//!
//! Cells with no value (NaN) are drawn in a hatched dark grey and listed in the legend, so a
//! failed or non-finite cell can never be read as a value of the colour scale.

use anyhow::{anyhow, Result};
use plotters::prelude::*;

use super::{encode_png, ensure_font, fmt_tick, log_ticks};

/// How cell values become colours.
#[derive(Debug, Clone)]
pub enum Scale {
    /// Blue through white (at zero) to red, symmetric about zero up to `limit`.
    Diverging { limit: f64, label: String },
    /// Dark to bright over [lo, hi].
    Sequential { lo: f64, hi: f64, label: String },
    /// Integer codes 0.. with a colour and a legend name each.
    Categories(Vec<(RGBColor, String)>),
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
    /// Optional boundary field: an edge is drawn between neighbours of opposite sign.
    pub boundary: Option<Vec<Vec<f64>>>,
    /// Text placed at data coordinates.
    pub labels: Vec<(f64, f64, String)>,
    /// Vertical lines at these x values.
    pub vlines: Vec<f64>,
    /// Measured points (x, y, observed unstable): filled black for unstable, hollow for stable.
    pub points: Vec<(f64, f64, bool)>,
    /// Boundary polylines in data coordinates: solid black (the exact linear boundary) or
    /// dashed (`true`: the nonlinear boundary at the grid's resolution).
    pub curves: Vec<(Vec<(f64, f64)>, bool)>,
}

pub const MISSING: RGBColor = RGBColor(60, 60, 60);

fn lerp(a: RGBColor, b: RGBColor, t: f64) -> RGBColor {
    let t = t.clamp(0.0, 1.0);
    let f = |x: u8, y: u8| (x as f64 + (y as f64 - x as f64) * t).round() as u8;
    RGBColor(f(a.0, b.0), f(a.1, b.1), f(a.2, b.2))
}

pub fn color_of(scale: &Scale, v: f64) -> RGBColor {
    if !v.is_finite() {
        return MISSING;
    }
    match scale {
        Scale::Diverging { limit, .. } => {
            let u = (v / limit).clamp(-1.0, 1.0);
            if u < 0.0 {
                lerp(RGBColor(255, 255, 255), RGBColor(33, 102, 172), -u)
            } else {
                lerp(RGBColor(255, 255, 255), RGBColor(178, 24, 43), u)
            }
        }
        Scale::Sequential { lo, hi, .. } => {
            let u = if hi > lo { (v - lo) / (hi - lo) } else { 0.0 };
            if u < 0.5 {
                lerp(RGBColor(255, 255, 229), RGBColor(254, 153, 41), u * 2.0)
            } else {
                lerp(RGBColor(254, 153, 41), RGBColor(102, 37, 6), u * 2.0 - 1.0)
            }
        }
        Scale::Categories(c) => c.get(v as usize).map_or(MISSING, |x| x.0),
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
    ensure_font();
    let cols = cols.max(1);
    let rows = panels.len().div_ceil(cols).max(1);
    let legend_w = 190;
    let (w, h) = (panel_px.0 * cols as u32 + legend_w, panel_px.1 * rows as u32 + 50);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let err = |e: &dyn std::fmt::Display| anyhow!("drawing failed: {e}");
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let root = root.titled(title, ("sans-serif", 20).into_font().color(&BLACK)).map_err(|e| err(&e))?;
        let (grid, legend) = root.split_horizontally(w - legend_w);
        let areas = grid.split_evenly((rows, cols));
        for (p, area) in panels.iter().zip(areas.iter()) {
            draw_heatmap(p, area, scale).map_err(|e| err(&e))?;
        }
        let measured = panels.iter().any(|p| !p.points.is_empty());
        let curves =
            (panels.iter().any(|p| p.curves.iter().any(|c| !c.1)), panels.iter().any(|p| p.curves.iter().any(|c| c.1)));
        draw_legend(&legend, scale, measured, curves, curve_labels).map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    encode_png(buf, w, h)
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

fn draw_heatmap(p: &Heatmap, area: &Area<'_>, scale: &Scale) -> Result<(), Box<dyn std::error::Error>> {
    let xe = edges(&p.x, p.x_log);
    let ye = edges(&p.y, p.y_log);
    let (x0, x1) = (xe[0].min(xe[xe.len() - 1]), xe[0].max(xe[xe.len() - 1]));
    let (y0, y1) = (ye[0].min(ye[ye.len() - 1]), ye[0].max(ye[ye.len() - 1]));
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .caption(&p.title, ("sans-serif", 15))
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    let (xl, yl) = (p.x_log, p.y_log);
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
        .x_labels(if xl { 0 } else { 7 })
        .y_labels(if yl { 0 } else { 7 })
        .draw()?;
    let base = area.get_base_pixel();
    let font = ("sans-serif", 12).into_font().color(&BLACK);
    if xl {
        for v in log_ticks(x0, x1) {
            let (px, py) = chart.backend_coord(&(v, y0));
            let s = fmt_tick(v, true);
            let (tw, _) = area.estimate_text_size(&s, &font)?;
            area.draw(&Text::new(s, (px - base.0 - tw as i32 / 2, py - base.1 + 6), font.clone()))?;
        }
    }
    if yl {
        for v in log_ticks(y0, y1) {
            let (px, py) = chart.backend_coord(&(x0, v));
            let s = fmt_tick(v, true);
            let (tw, th) = area.estimate_text_size(&s, &font)?;
            area.draw(&Text::new(s, (px - base.0 - tw as i32 - 6, py - base.1 - th as i32 / 2), font.clone()))?;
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
    if let Some(b) = &p.boundary {
        let mut segs = Vec::new();
        for iy in 0..b.len() {
            for ix in 0..b[iy].len() {
                let s = b[iy][ix];
                if ix + 1 < b[iy].len()
                    && (s > 0.0) != (b[iy][ix + 1] > 0.0)
                    && s.is_finite()
                    && b[iy][ix + 1].is_finite()
                {
                    segs.push(PathElement::new(
                        vec![(xe[ix + 1], ye[iy]), (xe[ix + 1], ye[iy + 1])],
                        BLACK.stroke_width(3),
                    ));
                }
                if iy + 1 < b.len() && (s > 0.0) != (b[iy + 1][ix] > 0.0) && s.is_finite() && b[iy + 1][ix].is_finite()
                {
                    segs.push(PathElement::new(
                        vec![(xe[ix], ye[iy + 1]), (xe[ix + 1], ye[iy + 1])],
                        BLACK.stroke_width(3),
                    ));
                }
            }
        }
        chart.draw_series(segs)?;
    }
    for (pts, dashed) in &p.curves {
        let line: Vec<(f64, f64)> = pts.iter().map(|&(x, y)| (tx(x, xl), tx(y, yl))).collect();
        if line.len() == 1 {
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
        chart.draw_series(std::iter::once(PathElement::new(vec![(x, y0), (x, y1)], BLACK.mix(0.5).stroke_width(1))))?;
    }
    for &(x, y, unstable) in &p.points {
        let c = (tx(x, xl), tx(y, yl));
        // Points off the grid are left out rather than pinned to its border.
        if !(x0..=x1).contains(&c.0) || !(y0..=y1).contains(&c.1) {
            continue;
        }
        if unstable {
            chart.draw_series(std::iter::once(Circle::new(c, 5, BLACK.filled())))?;
        } else {
            chart.draw_series(std::iter::once(Circle::new(c, 5, WHITE.filled())))?;
            chart.draw_series(std::iter::once(Circle::new(c, 5, BLACK.stroke_width(2))))?;
        }
    }
    for (x, y, text) in &p.labels {
        chart.draw_series(std::iter::once(Text::new(
            text.clone(),
            (tx(*x, xl), tx(*y, yl)),
            ("sans-serif", 14).into_font().color(&BLACK),
        )))?;
    }
    Ok(())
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

fn draw_legend(
    area: &Area<'_>,
    scale: &Scale,
    measured: bool,
    curves: (bool, bool),
    labels: (&str, &str),
) -> Result<(), Box<dyn std::error::Error>> {
    let font = ("sans-serif", 13).into_font().color(&BLACK);
    match scale {
        Scale::Categories(c) => {
            for (i, (color, name)) in c.iter().enumerate() {
                let y = 60 + 26 * i as i32;
                area.draw(&Rectangle::new([(10, y), (30, y + 18)], color.filled()))?;
                area.draw(&Rectangle::new([(10, y), (30, y + 18)], BLACK.stroke_width(1)))?;
                area.draw(&Text::new(name.clone(), (36, y + 2), font.clone()))?;
            }
        }
        Scale::Diverging { limit, label } => colorbar(area, -limit, *limit, label, scale)?,
        Scale::Sequential { lo, hi, label } => colorbar(area, *lo, *hi, label, scale)?,
    }
    let (_, h) = area.dim_in_pixel();
    let y = h as i32 - 60;
    let mut yc = y - if measured { 70 } else { 22 };
    if curves.1 {
        area.draw(&PathElement::new(vec![(10, yc + 8), (18, yc + 8)], BLACK.stroke_width(2)))?;
        area.draw(&PathElement::new(vec![(22, yc + 8), (30, yc + 8)], BLACK.stroke_width(2)))?;
        area.draw(&Text::new(labels.1.to_string(), (36, yc + 2), font.clone()))?;
        yc -= 22;
    }
    if curves.0 {
        area.draw(&PathElement::new(vec![(10, yc + 8), (30, yc + 8)], BLACK.stroke_width(3)))?;
        area.draw(&Text::new(labels.0.to_string(), (36, yc + 2), font.clone()))?;
    }
    if measured {
        area.draw(&Circle::new((20, y - 40), 5, BLACK.filled()))?;
        area.draw(&Text::new("measured: unstable", (36, y - 47), font.clone()))?;
        area.draw(&Circle::new((20, y - 20), 5, BLACK.stroke_width(2)))?;
        area.draw(&Text::new("measured: stable", (36, y - 27), font.clone()))?;
    }
    area.draw(&Rectangle::new([(10, y), (30, y + 18)], MISSING.filled()))?;
    area.draw(&PathElement::new(vec![(10, y), (30, y + 18)], WHITE.stroke_width(1)))?;
    area.draw(&Text::new("failed / non-finite", (36, y + 2), font))?;
    Ok(())
}

fn colorbar(area: &Area<'_>, lo: f64, hi: f64, label: &str, scale: &Scale) -> Result<(), Box<dyn std::error::Error>> {
    // A map with no finite value (every cell failed) has no scale of its own: draw 0..1 rather
    // than ask the tick generator for infinitely many ticks.
    let (lo, hi) = if lo.is_finite() && hi.is_finite() && hi > lo { (lo, hi) } else { (0.0, 1.0) };
    let (_, h) = area.dim_in_pixel();
    let bar = area.margin(50, 90, 10, 60);
    let mut chart = ChartBuilder::on(&bar).y_label_area_size(56).build_cartesian_2d(0.0..1.0, lo..hi)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(label)
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 13))
        .y_label_formatter(&|v| fmt_tick(*v, false))
        .y_labels(9)
        .draw()?;
    let n = 120;
    chart.draw_series((0..n).map(|i| {
        let a = lo + (hi - lo) * i as f64 / n as f64;
        let b = lo + (hi - lo) * (i + 1) as f64 / n as f64;
        Rectangle::new([(0.0, a), (1.0, b)], color_of(scale, 0.5 * (a + b)).filled())
    }))?;
    let _ = h;
    Ok(())
}
