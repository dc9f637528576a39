//! Atlas figures: per 2-D slice a heatmap of the linear growth rate with the stability
//! boundary, the nonlinear class, the contact-loss fraction and where the two analyses
//! disagree; small multiples over a third and fourth axis.

use std::path::Path;

use anyhow::Result;
use plotters::style::RGBColor;

use super::{CellResult, Sweep};
use crate::io::write_atomic;
use crate::render::heatmap::{render_heatmaps, Heatmap, RegionLabel, Scale};
use crate::sim::Class;

/// At most this many small multiples per figure (extra-axis values are subsampled evenly).
const MAX_PANELS: usize = 16;

fn class_code(c: &CellResult) -> f64 {
    match (&c.outcome, c.failed()) {
        (_, true) => f64::NAN,
        (Some(o), _) => match o.class {
            Class::Decays => 0.0,
            Class::Grows => 1.0,
            Class::CollisionalLimitCycle => 2.0,
            Class::Undecided => 3.0,
            Class::NonFinite => f64::NAN,
        },
        (None, _) => f64::NAN,
    }
}

/// 0 both stable, 1 both unstable, 2 linear stable but nonlinear unstable (subcritical),
/// 3 linear unstable but the run decays (slow growth or saturation before the run ends).
fn disagreement_code(c: &CellResult) -> f64 {
    let Some(o) = &c.outcome else { return f64::NAN };
    if c.failed() || matches!(o.class, Class::NonFinite | Class::Undecided) {
        return f64::NAN;
    }
    match (c.linear_re > 0.0, o.class.is_unstable()) {
        (false, false) => 0.0,
        (true, true) => 1.0,
        (false, true) => 2.0,
        (true, false) => 3.0,
    }
}

fn sample(n: usize, k: usize) -> Vec<usize> {
    if n <= k {
        (0..n).collect()
    } else {
        (0..k).map(|i| i * (n - 1) / (k - 1)).collect()
    }
}

/// The panels of a figure over axes 0 and 1: one per combination of sampled indices of the
/// extra axes (up to 16), and the columns of their grid.
pub(crate) fn panel_slices(sweep: &Sweep) -> (Vec<Vec<usize>>, usize) {
    let extra = sweep.axes.len().saturating_sub(2);
    let per = match extra {
        0 => vec![vec![]],
        1 => sample(sweep.axes[2].values.len(), MAX_PANELS).into_iter().map(|i| vec![i]).collect(),
        _ => {
            let a = sample(sweep.axes[2].values.len(), 4);
            let b = sample(sweep.axes[3].values.len(), 4);
            a.iter().flat_map(|&i| b.iter().map(move |&j| vec![i, j])).collect()
        }
    };
    let cols = if per.len() == 1 { 1 } else { (per.len() as f64).sqrt().ceil() as usize };
    (per, cols)
}

/// The slice number ([`super::boundary::Curve::slice`]) of each panel of `per`.
pub(crate) fn slice_ids(sweep: &Sweep, per: &[Vec<usize>]) -> Vec<usize> {
    let dims: Vec<usize> = sweep.axes.iter().map(|a| a.values.len()).collect();
    per.iter().map(|e| e.iter().enumerate().fold(0, |s, (k, &i)| s * dims[2 + k] + i)).collect()
}

/// The cell at indices (ix, iy) of axes 0 and 1 and `e` of the extra axes.
pub(crate) fn cell_at(sweep: &Sweep, ix: usize, iy: usize, e: &[usize]) -> usize {
    let strides: Vec<usize> =
        (0..sweep.axes.len()).map(|k| sweep.axes[k + 1..].iter().map(|a| a.values.len()).product()).collect();
    let mut c = ix * strides[0] + iy * strides[1];
    for (k, &i) in e.iter().enumerate() {
        c += i * strides[2 + k];
    }
    c
}

/// Title of the panel of one slice: the extra axes' values, or `single` without extra axes.
pub(crate) fn slice_title(sweep: &Sweep, e: &[usize], single: &str) -> String {
    if e.is_empty() {
        return single.to_string();
    }
    e.iter()
        .enumerate()
        .map(|(k, &i)| {
            let ax = &sweep.axes[2 + k];
            format!("{} = {}", crate::model::params::symbol(&ax.param), crate::io::sig4(ax.values[i]))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// One heatmap panel per slice `per` (see [`panel_slices`]) over axes 0 and 1: `value(cell)`
/// is a cell's value (NaN: missing), and each boundary curve of the slice is drawn solid
/// (`style` Some(false)), dashed (Some(true)) or not at all (None).
pub(crate) fn slice_panels(
    sweep: &Sweep,
    per: &[Vec<usize>],
    value: &dyn Fn(usize) -> f64,
    curves: &[super::boundary::Curve],
    style: &dyn Fn(&super::boundary::Curve) -> Option<bool>,
    single_title: &str,
) -> Vec<Heatmap> {
    let (ax, ay) = (&sweep.axes[0], &sweep.axes[1]);
    let ids = slice_ids(sweep, per);
    per.iter()
        .zip(ids)
        .map(|(e, id)| Heatmap {
            title: slice_title(sweep, e, single_title),
            x: ax.values.clone(),
            y: ay.values.clone(),
            x_log: ax.spacing == super::Spacing::Log,
            y_log: ay.spacing == super::Spacing::Log,
            x_label: ax.label(),
            y_label: ay.label(),
            values: (0..ay.values.len())
                .map(|iy| (0..ax.values.len()).map(|ix| value(cell_at(sweep, ix, iy, e))).collect())
                .collect(),
            labels: Vec::new(),
            notes: Vec::new(),
            vlines: Vec::new(),
            points: Vec::new(),
            curves: curves
                .iter()
                .filter(|c| c.slice == id)
                .filter_map(|c| style(c).map(|d| (c.points.clone(), d)))
                .collect(),
        })
        .collect()
}

/// Write the atlas PNGs into `dir`; returns the file names.
pub fn render(
    sweep: &Sweep,
    cells: &[CellResult],
    subtitle: &str,
    measured: &[(f64, f64, bool)],
    dir: &Path,
) -> Result<Vec<String>> {
    if sweep.axes.len() < 2 {
        return Ok(Vec::new());
    }
    let (ax, _) = (&sweep.axes[0], &sweep.axes[1]);
    let (per, cols) = panel_slices(sweep);
    let by_cell = |c: usize| cells.iter().find(|r| r.cell == c);
    // Cells arrive sorted by index for whole or merged atlases: index directly when possible.
    let lookup = |c: usize| if cells.get(c).is_some_and(|r| r.cell == c) { cells.get(c) } else { by_cell(c) };
    let mu_axis = ax.param == "mu";
    let (mn, mx) = (
        ax.values.iter().cloned().fold(f64::INFINITY, f64::min),
        ax.values.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
    );
    let mut labels = Vec::new();
    let mut vlines = Vec::new();
    if mu_axis {
        // Each running direction's name inside its half of the plane, the short one where the
        // long does not fit (a narrow KF strip, small multiples).
        let named = |long: &str, short: &str, x_within| RegionLabel {
            texts: vec![long.to_string(), short.to_string()],
            x_within,
        };
        if mn < 0.0 {
            labels.push(named("KB (knuckle-backward)", "KB", (f64::NEG_INFINITY, 0.0)));
        }
        if mx > 0.0 {
            labels.push(named("KF (knuckle-forward)", "KF", (0.0, f64::INFINITY)));
        }
        if mn < 0.0 && mx > 0.0 {
            vlines.push(0.0);
        }
    }
    // The exact linear boundary and the nonlinear one, per slice of the extra axes.
    let curves = super::boundary::curves(sweep, cells);
    let panels = |f: &dyn Fn(&CellResult) -> f64, with_boundary: bool| -> Vec<Heatmap> {
        let style = |c: &super::boundary::Curve| with_boundary.then_some(c.kind == "nonlinear");
        let value = |c: usize| lookup(c).map_or(f64::NAN, f);
        let mut p = slice_panels(sweep, &per, &value, &curves, &style, "");
        for h in &mut p {
            h.labels = labels.clone();
            h.vlines = vlines.clone();
            h.points = measured.to_vec();
        }
        p
    };
    let px = if per.len() == 1 { (820, 640) } else { (420, 340) };
    let mut files = Vec::new();
    // The model leads the title; the subtitle adds the fixed overrides, where there are any.
    let head = |what: &str| {
        if subtitle.is_empty() {
            format!("{} — {what}", sweep.base.name)
        } else {
            format!("{} — {what} — {subtitle}", sweep.base.name)
        }
    };

    write_atomic(&dir.join("boundary.csv"), super::boundary::csv(sweep, &curves).as_bytes())?;
    files.push("boundary.csv".to_string());
    let lin = panels(&|c| c.linear_re, true);
    let png = render_heatmaps(
        &head("linear Re(λ)max, stability boundary in black"),
        &lin,
        cols,
        &Scale::two_sided(cells.iter().map(|c| c.linear_re), 20.0, "Re(λ)max [1/s]"),
        px,
    )?;
    write_atomic(&dir.join("linear.png"), &png)?;
    files.push("linear.png".to_string());

    if cells.iter().any(|c| c.outcome.is_some()) {
        let mut categories = vec![
            (RGBColor(116, 173, 209), "decays".into()),
            (RGBColor(253, 174, 97), "grows".into()),
            (RGBColor(215, 25, 28), "collisional limit cycle".into()),
        ];
        if cells.iter().any(|c| c.outcome.is_some_and(|o| o.class == Class::Undecided)) {
            categories.push((RGBColor(190, 190, 190), "undecided (run too short)".into()));
        }
        let classes = Scale::Categories(categories);
        let png =
            render_heatmaps(&head("time integration: outcome class"), &panels(&class_code, true), cols, &classes, px)?;
        write_atomic(&dir.join("class.png"), &png)?;
        files.push("class.png".to_string());

        let loss = Scale::Sequential { lo: 0.0, hi: 1.0, label: "contact-loss fraction [-]".into() };
        let f = |c: &CellResult| c.outcome.map_or(f64::NAN, |o| o.contact_loss_fraction);
        let png =
            render_heatmaps(&head("time integration: contact-loss fraction"), &panels(&f, true), cols, &loss, px)?;
        write_atomic(&dir.join("contact_loss.png"), &png)?;
        files.push("contact_loss.png".to_string());

        let dis = Scale::Categories(vec![
            (RGBColor(230, 230, 230), "both stable".into()),
            (RGBColor(120, 120, 120), "both unstable".into()),
            (RGBColor(118, 42, 131), "nonlinear only (subcritical)".into()),
            (RGBColor(254, 224, 139), "linear only (slow growth)".into()),
        ]);
        let png = render_heatmaps(&head("linear vs nonlinear"), &panels(&disagreement_code, true), cols, &dis, px)?;
        write_atomic(&dir.join("disagreement.png"), &png)?;
        files.push("disagreement.png".to_string());
    }
    Ok(files)
}

/// Read measured stability points for an overlay: a CSV with a column per sweep axis (named as
/// the axis parameter) and `observed` = `stable` or `unstable`. Errors name line and column.
/// A measured stability point: (axis 0, axis 1, observed unstable).
pub type MeasuredPoint = (f64, f64, bool);

/// Measured stability points for the overlay, read from a CSV with the two axis columns and
/// `observed`, or a dataset's `campaign.csv` as it is: a missing second-axis column means the
/// sweep's own value of it (the base design's, with `[fixed]` applied), and a row whose other
/// parameter columns (conditions) differ from the sweep's values was measured elsewhere and is
/// left out. Returns the points and how many rows were left out.
pub fn read_measured(sweep: &Sweep, path: &Path) -> Result<(Vec<MeasuredPoint>, usize)> {
    let text = crate::io::read_input(path, crate::io::DATA_INPUT_LIMIT)
        .map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", path.display()))?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let (hline, header) = lines.next().ok_or_else(|| anyhow::anyhow!("{}: empty file", path.display()))?;
    let cols: Vec<&str> = header.split(',').map(|c| c.trim()).collect();
    let keys: Vec<&str> = cols.iter().map(|c| crate::model::params::canonical_key(c)).collect();
    if let Some((i, _)) = keys.iter().enumerate().find(|(i, k)| keys[..*i].contains(k)) {
        anyhow::bail!(
            "{}:{}: column `{}` appears twice (or under two names): expected each once",
            path.display(),
            hline + 1,
            cols[i]
        );
    }
    let find = |name: &str| {
        cols.iter().position(|c| crate::model::params::canonical_key(c) == name).ok_or_else(|| {
            anyhow::anyhow!(
                "{}:{}: no column `{name}`: expected the columns {}, {}, observed",
                path.display(),
                hline + 1,
                sweep.axes[0].param,
                sweep.axes[1].param
            )
        })
    };
    let (ix, io) = (find(&sweep.axes[0].param)?, find("observed")?);
    let iy = find(&sweep.axes[1].param).ok();
    let fixed_y = sweep.base.params.get(&sweep.axes[1].param);
    // Other columns naming parameters of the model: conditions the row was measured at.
    let conditions: Vec<(usize, f64)> = keys
        .iter()
        .enumerate()
        .filter(|(i, k)| Some(*i) != iy && *i != ix && sweep.base.params.index(k).is_some())
        .map(|(i, k)| (i, sweep.base.params.get(k)))
        .collect();
    let rows: Vec<Option<MeasuredPoint>> = lines
        .map(|(n, l)| {
            let f: Vec<&str> = l.split(',').map(|c| c.trim()).collect();
            let num = |i: usize| -> Result<f64> {
                let v = f.get(i).copied().unwrap_or("");
                v.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| {
                    anyhow::anyhow!(
                        "{}:{}: column `{}` = `{v}`: expected a finite number",
                        path.display(),
                        n + 1,
                        cols[i]
                    )
                })
            };
            let unstable = match f.get(io).copied().unwrap_or("") {
                "unstable" => true,
                "stable" => false,
                v => anyhow::bail!(
                    "{}:{}: column `observed` = `{v}`: expected stable or unstable",
                    path.display(),
                    n + 1
                ),
            };
            for &(i, want) in &conditions {
                let v = num(i)?;
                if (v - want).abs() > 1e-9 * want.abs().max(1e-12) {
                    return Ok(None);
                }
            }
            Ok(Some((num(ix)?, iy.map_or(Ok(fixed_y), num)?, unstable)))
        })
        .collect::<Result<_>>()?;
    let dropped = rows.iter().filter(|r| r.is_none()).count();
    Ok((rows.into_iter().flatten().collect(), dropped))
}
