//! `probability.png`: P(unstable) over the sweep's first two axes (small multiples over the
//! others), with the nominal design's exact linear boundary drawn over it, so the band where
//! nominally stable designs flutter once built is seen beside the line; one-axis sweeps get a
//! line with its interval. `sensitivity.png`: Sobol indices as bars with their intervals.

use std::path::Path;

use anyhow::Result;

use super::run::CellEstimate;
use super::sensitivity::Indices;
use super::spec::Tolerance;

/// The P(unstable) levels drawn as contours on a probability map.
pub const P_CONTOURS: [f64; 3] = [0.05, 0.5, 0.95];
use crate::atlas::friction::CellResult;
use crate::atlas::plots::{panel_slices, slice_panels};
use crate::atlas::spec::{Spacing, Sweep};
use crate::io::write_atomic;
use crate::render::heatmap::{render_heatmaps_with, Heatmap, Scale};
use crate::render::{render_png, Bar, Figure, Panel, Series, BLUE, GREY, RED};
use plotters::style::RGBColor;

fn spread_text(tol: &Tolerance) -> String {
    let parts: Vec<String> = tol
        .params
        .iter()
        .map(|p| (crate::model::params::symbol(&p.param), p))
        .map(|(name, p)| match p.dist {
            super::spec::Dist::Normal { sigma, relative: true } => format!("{} ±{}% (1σ)", name, sigma * 100.0),
            super::spec::Dist::Normal { sigma, relative: false } => format!("{} σ {sigma}", name),
            super::spec::Dist::Uniform { half_width, relative: true } => {
                format!("{} ±{}% uniform", name, half_width * 100.0)
            }
            super::spec::Dist::Uniform { half_width, relative: false } => format!("{} ±{half_width} uniform", name),
            super::spec::Dist::Lognormal { sigma_ln } => format!("{} lognormal σln {sigma_ln}", name),
        })
        .collect();
    parts.join(", ")
}

/// Write the figures of a whole tolerance map; returns the file names.
pub fn render(
    sweep: &Sweep,
    cells: &[CellEstimate],
    tol: &Tolerance,
    nonlinear: bool,
    dir: &Path,
) -> Result<Vec<String>> {
    let title = |what: &str| format!("{} — {what} — {}, {} units", sweep.base.name, tol.name, tol.samples);
    let mut files = Vec::new();
    if sweep.axes.len() == 1 {
        let a = &sweep.axes[0];
        let pts = |f: &dyn Fn(&CellEstimate) -> f64| -> Vec<(f64, f64)> {
            cells.iter().map(|c| (a.values[sweep.index(c.cell)[0]], f(c))).filter(|p| p.1.is_finite()).collect()
        };
        let mut series = vec![
            Series {
                label: Some("P(unstable), linear".into()),
                points: pts(&|c| c.estimate.linear.p),
                color: RED,
                width: 2,
            },
            Series {
                label: Some("95 % interval".into()),
                points: pts(&|c| c.estimate.linear.p_lo),
                color: GREY,
                width: 1,
            },
            Series { label: None, points: pts(&|c| c.estimate.linear.p_hi), color: GREY, width: 1 },
        ];
        if nonlinear {
            series.push(Series {
                label: Some("P(unstable), integrated".into()),
                points: pts(&|c| c.estimate.nonlinear.map_or(f64::NAN, |n| n.p)),
                color: BLUE,
                width: 2,
            });
        }
        let fig = Figure {
            title: title("P(unstable)"),
            width: 900,
            height: 520,
            panels: vec![Panel {
                title: spread_text(tol),
                x_label: a.label(),
                y_label: "P(unstable) [-]".into(),
                x_log: a.spacing == Spacing::Log,
                series,
                y_range: Some((0.0, 1.0)),
                ..Default::default()
            }],
        };
        write_atomic(&dir.join("probability.png"), &render_png(&fig)?)?;
        files.push("probability.png".into());
        return Ok(files);
    }
    let (per, cols) = panel_slices(sweep);
    // The nominal designs' exact linear boundary (the atlas' Illinois crossings).
    let nominal: Vec<CellResult> =
        cells.iter().map(|c| CellResult::linear(c.cell, c.estimate.nominal_re_max, c.error.clone())).collect();
    let curves = crate::atlas::boundary::curves(sweep, &nominal);
    let lookup = |c: usize| cells.get(c).filter(|r| r.cell == c).or_else(|| cells.iter().find(|r| r.cell == c));
    let spreads = spread_text(tol);
    let panels = |f: &dyn Fn(&CellEstimate) -> f64| -> Vec<Heatmap> {
        slice_panels(
            sweep,
            &per,
            &|c| lookup(c).map_or(f64::NAN, f),
            &curves,
            &|c| (c.kind == "linear").then_some(false),
            &spreads,
        )
    };
    let px = if per.len() == 1 { (820, 640) } else { (420, 340) };
    let scale = Scale::Sequential { lo: 0.0, hi: 1.0, label: "P(unstable) [-]".into() };
    // On a 0-1 colour scale 5 % looks like 0: the 5 / 50 / 95 % contours are drawn dashed and
    // named where they run.
    let with_contours = |mut hs: Vec<Heatmap>, f: &dyn Fn(&CellEstimate) -> f64| -> Vec<Heatmap> {
        let value = |c: usize| lookup(c).map_or(f64::NAN, f);
        let slice_ids = crate::atlas::plots::slice_ids(sweep, &per);
        for level in P_CONTOURS {
            for c in crate::atlas::boundary::contours(sweep, &value, level) {
                let Some(k) = slice_ids.iter().position(|&s| s == c.slice) else { continue };
                // Each level named at its own point along its curve (5 % at three quarters, 95 %
                // at one quarter), so neighbouring contours' names do not crowd one place.
                let mid = c.points[((1.0 - level) * (c.points.len() - 1) as f64).round() as usize];
                hs[k].notes.push((mid.0, mid.1, format!("P = {:.0} %", 100.0 * level)));
                hs[k].curves.push((c.points, true));
            }
        }
        hs
    };
    let labels = ("nominal linear boundary", "P(unstable) = 5 / 50 / 95 % contours");
    let png = render_heatmaps_with(
        &title("P(unstable), linear; nominal boundary black"),
        &with_contours(panels(&|c| c.estimate.linear.p), &|c| c.estimate.linear.p),
        cols,
        &scale,
        px,
        labels,
    )?;
    write_atomic(&dir.join("probability.png"), &png)?;
    files.push("probability.png".into());
    if nonlinear {
        let p = |c: &CellEstimate| c.estimate.nonlinear.map_or(f64::NAN, |n| n.p);
        let png = render_heatmaps_with(
            &title("P(unstable), integrated; nominal linear boundary black"),
            &with_contours(panels(&p), &p),
            cols,
            &scale,
            px,
            labels,
        )?;
        write_atomic(&dir.join("probability_nonlinear.png"), &png)?;
        files.push("probability_nonlinear.png".into());
    }
    Ok(files)
}

/// Bars of first-order and total indices per input (ranked by total), whiskers at the
/// bootstrap interval: first order filled solid, total hatched, so the two read apart in
/// greyscale as in colour.
pub fn sensitivity_png(title: &str, names: &[String], idx: &Indices, order: &[usize]) -> Result<Vec<u8>> {
    let whisker = RGBColor(80, 80, 80);
    let mut series = Vec::new();
    let mut bars = Vec::new();
    for (rank, &i) in order.iter().enumerate() {
        let x = rank as f64;
        let x_first = x - 0.15;
        let x_total = x + 0.15;
        let r = &idx.inputs[i];
        bars.push(Bar {
            label: (rank == 0).then(|| "first order S_i (solid)".into()),
            x: (x_first - 0.12, x_first + 0.12),
            value: r.first.max(0.0),
            color: BLUE,
            hatched: false,
        });
        bars.push(Bar {
            label: (rank == 0).then(|| "total S_Ti (hatched)".into()),
            x: (x_total - 0.12, x_total + 0.12),
            value: r.total.max(0.0),
            color: RED,
            hatched: true,
        });
        series.push(Series {
            label: (rank == 0).then(|| "95 % bootstrap".into()),
            points: vec![(x_first, r.first_lo), (x_first, r.first_hi)],
            color: whisker,
            width: 2,
        });
        series.push(Series {
            label: None,
            points: vec![(x_total, r.total_lo), (x_total, r.total_hi)],
            color: whisker,
            width: 2,
        });
    }
    // Headroom above the tallest whisker keeps the legend (upper left) clear of the bars.
    let hi = |r: &super::sensitivity::Index| r.total_hi.max(r.first_hi).max(r.total).max(r.first);
    let top = idx.inputs.iter().map(hi).fold(0.1, f64::max).min(1.5) * 1.5;
    let fig = Figure {
        title: title.to_string(),
        width: 900,
        height: 520,
        panels: vec![Panel {
            title: String::new(),
            x_label: "toleranced parameter, ranked by total index".into(),
            x_names: order.iter().enumerate().map(|(rank, &i)| (rank as f64, names[i].clone())).collect(),
            y_label: "Sobol index [-]".into(),
            series,
            bars,
            x_range: Some((-0.6, order.len() as f64 - 0.4)),
            y_range: Some((-0.05, top)),
            ..Default::default()
        }],
    };
    render_png(&fig)
}
