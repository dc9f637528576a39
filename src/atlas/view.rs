//! What the `index.html` viewer of an atlas or a comparison shows of its cells: per-cell
//! columns (hover text and selectable quantities), the quantities' scales over every design of
//! a page, the boundary curves; and the page itself (`write_page`).

use std::path::Path;

use anyhow::Result;
use plotters::style::RGBColor;

use super::friction::CellResult;
use super::rail::{RailCell, FIGURES};
use super::spec::{Axis, RailSweep, Spacing, Sweep};
use super::SweepKind;
use crate::render::heatmap::Scale;
use crate::render::viewer::{
    folder_files, write_index, Column, MapPanel, MapSet, Page, Quantity, Values, ViewAxis, ViewCurve,
};
use crate::sim::Class;

pub(crate) fn axes(axes: &[Axis]) -> Vec<ViewAxis> {
    axes.iter()
        .map(|a| ViewAxis {
            name: a.param.clone(),
            unit: a.unit.clone(),
            values: a.values.clone(),
            log: a.spacing == Spacing::Log,
        })
        .collect()
}

/// Per-cell values indexed by cell number (cells absent from `cells` are NaN / empty).
fn by_cell<C>(n: usize, cells: &[C], index: impl Fn(&C) -> usize, f: impl Fn(&C) -> f64) -> Vec<f64> {
    let mut v = vec![f64::NAN; n];
    for c in cells {
        if let Some(x) = v.get_mut(index(c)) {
            *x = f(c);
        }
    }
    v
}

fn text_by_cell<C>(n: usize, cells: &[C], index: impl Fn(&C) -> usize, f: impl Fn(&C) -> String) -> Vec<String> {
    let mut v = vec![String::new(); n];
    for c in cells {
        if let Some(x) = v.get_mut(index(c)) {
            *x = f(c);
        }
    }
    v
}

fn num(key: &str, label: &str, values: Vec<f64>) -> Column {
    Column { key: key.into(), label: label.into(), values: Values::Num(values) }
}

fn finite_range(sets: &[&[f64]]) -> (f64, f64) {
    let it = || sets.iter().flat_map(|s| s.iter().copied()).filter(|v| v.is_finite());
    let (lo, hi) = (it().fold(f64::INFINITY, f64::min), it().fold(f64::NEG_INFINITY, f64::max));
    if lo.is_finite() && hi > lo {
        (lo, hi)
    } else if lo.is_finite() {
        (lo - 0.5, lo + 0.5)
    } else {
        (0.0, 1.0)
    }
}

/// Outcome class codes as the class heatmap draws them.
pub(crate) const CLASS_NAMES: [&str; 4] = ["decays", "grows", "collisional limit cycle", "undecided (run too short)"];
pub(crate) const CLASS_COLORS: [RGBColor; 4] =
    [RGBColor(116, 173, 209), RGBColor(253, 174, 97), RGBColor(215, 25, 28), RGBColor(190, 190, 190)];

fn class_code(c: &CellResult) -> f64 {
    match c.outcome.map(|o| o.class) {
        _ if c.failed() => f64::NAN,
        Some(Class::Decays) => 0.0,
        Some(Class::Grows) => 1.0,
        Some(Class::CollisionalLimitCycle) => 2.0,
        Some(Class::Undecided) => 3.0,
        _ => f64::NAN,
    }
}

/// The columns of a friction atlas' cells, and its boundary curves.
pub(crate) fn friction_panel(sweep: &Sweep, title: &str, cells: &[CellResult]) -> MapPanel {
    let n: usize = sweep.axes.iter().map(|a| a.values.len()).product();
    let idx = |c: &CellResult| c.cell;
    let mut columns = vec![
        num("linear_re", "Re(λ)max [1/s]", by_cell(n, cells, idx, |c| c.linear_re)),
        num("linear_freq", "frequency [Hz]", by_cell(n, cells, idx, |c| c.linear_freq)),
        num("linear_zeta", "damping ratio [-]", by_cell(n, cells, idx, |c| c.linear_zeta)),
    ];
    if cells.iter().any(|c| c.outcome.is_some()) {
        columns.push(num("class_code", "", by_cell(n, cells, idx, class_code)));
        columns.push(Column {
            key: "class".into(),
            label: "class".into(),
            values: Values::Text(text_by_cell(n, cells, idx, |c| {
                let code = class_code(c);
                if code.is_finite() {
                    CLASS_NAMES[code as usize].to_string()
                } else {
                    c.outcome.map_or(String::new(), |o| format!("{:?}", o.class))
                }
            })),
        });
        columns.push(num(
            "contact_loss",
            "contact-loss fraction [-]",
            by_cell(n, cells, idx, |c| c.outcome.map_or(f64::NAN, |o| o.contact_loss_fraction)),
        ));
        columns.push(num(
            "run_freq",
            "run frequency [Hz]",
            by_cell(n, cells, idx, |c| c.outcome.map_or(f64::NAN, |o| o.frequency_hz)),
        ));
    }
    if cells.iter().any(|c| c.resolution.is_some()) {
        columns.push(Column {
            key: "resolution".into(),
            label: "resolution".into(),
            values: Values::Text(text_by_cell(n, cells, idx, |c| {
                c.resolution.map_or(String::new(), |r| {
                    format!("{} at level {}", if r.inferred() { "inferred" } else { "integrated" }, r.level())
                })
            })),
        });
    }
    columns.push(Column {
        key: "error".into(),
        label: "error".into(),
        values: Values::Text(text_by_cell(n, cells, idx, |c| c.error.clone().unwrap_or_default())),
    });
    let curves = if sweep.axes.len() >= 2 {
        super::boundary::curves(sweep, cells)
            .into_iter()
            .map(|c| ViewCurve { kind: c.kind.to_string(), slice: c.slice, points: c.points })
            .collect()
    } else {
        Vec::new()
    };
    MapPanel { title: title.into(), columns, curves }
}

fn column<'a>(p: &'a MapPanel, key: &str) -> Option<&'a [f64]> {
    p.columns.iter().find(|c| c.key == key).and_then(|c| match &c.values {
        Values::Num(v) => Some(v.as_slice()),
        Values::Text(_) => None,
    })
}

/// The selectable quantities of friction panels, each on one scale over all of them.
pub(crate) fn friction_quantities(panels: &[MapPanel]) -> Vec<Quantity> {
    let all = |key: &str| panels.iter().filter_map(|p| column(p, key)).collect::<Vec<_>>();
    let mut q = vec![Quantity {
        key: "linear_re".into(),
        scale: Scale::two_sided(all("linear_re").into_iter().flatten().copied(), 20.0, "Re(λ)max [1/s]"),
    }];
    if !all("class_code").is_empty() {
        let classes = CLASS_NAMES.iter().zip(CLASS_COLORS).map(|(n, c)| (c, n.to_string())).collect();
        q.push(Quantity { key: "class_code".into(), scale: Scale::Categories(classes) });
        q.push(Quantity {
            key: "contact_loss".into(),
            scale: Scale::Sequential { lo: 0.0, hi: 1.0, label: "contact-loss fraction [-]".into() },
        });
    }
    let (lo, hi) = finite_range(&all("linear_freq"));
    q.push(Quantity { key: "linear_freq".into(), scale: Scale::Sequential { lo, hi, label: "frequency [Hz]".into() } });
    q.push(Quantity {
        key: "linear_zeta".into(),
        scale: Scale::two_sided(all("linear_zeta").into_iter().flatten().copied(), 1.0, "damping ratio [-]"),
    });
    q
}

/// The columns of a rail atlas' cells (every statistic of the figures).
pub(crate) fn rail_panel(sweep: &RailSweep, title: &str, cells: &[RailCell]) -> MapPanel {
    let n: usize = sweep.axes.iter().map(|a| a.values.len()).product();
    let idx = |c: &RailCell| c.cell;
    let mut columns: Vec<Column> = FIGURES
        .iter()
        .map(|(name, col, label)| {
            num(name, label, by_cell(n, cells, idx, |c| c.stats.as_ref().map_or(f64::NAN, |s| s.values()[*col])))
        })
        .collect();
    columns.push(Column {
        key: "error".into(),
        label: "error".into(),
        values: Values::Text(text_by_cell(n, cells, idx, |c| c.error.clone().unwrap_or_default())),
    });
    MapPanel { title: title.into(), columns, curves: Vec::new() }
}

pub(crate) fn rail_quantities(panels: &[MapPanel]) -> Vec<Quantity> {
    FIGURES
        .iter()
        .map(|(name, _, label)| {
            let (lo, hi) = finite_range(&panels.iter().filter_map(|p| column(p, name)).collect::<Vec<_>>());
            Quantity { key: name.to_string(), scale: Scale::Sequential { lo, hi, label: label.to_string() } }
        })
        .collect()
}

/// Write `index.html` of a whole atlas folder: its cells' map under the summary and `note`.
pub(crate) fn write_atlas_page<K: SweepKind>(sweep: &K, cells: &[K::Cell], note: &str, dir: &Path) -> Result<()> {
    let lines = sweep.summary(cells).into_iter().chain([note.to_string()]).collect();
    write_page(sweep, &format!("{} {}", sweep.kind(), sweep.name()), lines, vec![sweep.view_panel("", cells)], dir)
}

/// Write `index.html` of an atlas or comparison folder: the maps of `panels` (one a design,
/// side by side on one scale), every file in the folder, and `lines` of summary.
pub(crate) fn write_page<K: SweepKind>(
    sweep: &K,
    title: &str,
    lines: Vec<String>,
    panels: Vec<MapPanel>,
    dir: &Path,
) -> Result<()> {
    let quantities = sweep.view_quantities(&panels);
    let maps = if sweep.axes().is_empty() {
        Vec::new()
    } else {
        vec![MapSet { title: format!("{} cells", sweep.cells()), axes: axes(sweep.axes()), quantities, panels }]
    };
    write_index(dir, &Page { title: title.to_string(), lines, maps, files: folder_files(dir) })
}
