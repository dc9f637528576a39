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
    folder_files, write_index, CellSource, Column, MapPanel, MapSet, Page, Quantity, Values, ViewAxis, ViewCurve,
    ViewPoint,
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

/// The `--preset` argument that loads the preset a model was read from, from any folder: the
/// file's absolute path, or the bundled name (whose origin reads `presets/NAME.toml`).
pub(crate) fn preset_argument(origin: &str) -> String {
    let p = Path::new(origin);
    if p.is_file() {
        // A file that is a bundled preset word for word loads the same by its name, anywhere.
        let text = std::fs::read_to_string(p).unwrap_or_default();
        if let Some((name, _)) = crate::model::preset::BUNDLED.iter().find(|(_, t)| *t == text) {
            return name.to_string();
        }
        return std::fs::canonicalize(p).map_or(origin.to_string(), |c| c.display().to_string());
    }
    origin
        .strip_prefix("presets/")
        .and_then(|r| r.strip_suffix(".toml"))
        .filter(|n| crate::model::preset::BUNDLED.iter().any(|(b, _)| b == n))
        .map_or(origin.to_string(), str::to_string)
}

/// How a cell of `sweep` runs alone; `design` is the comparison's design string (its own
/// overrides come first), empty for an atlas.
pub(crate) fn cell_source(sweep: &Sweep, design: &str) -> CellSource {
    let (_, design_sets) = crate::model::preset::split_design(design);
    CellSource {
        preset: preset_argument(&sweep.base.origin),
        sets: design_sets.into_iter().chain(sweep.fixed.iter().map(|(k, v)| format!("{k}={v}"))).collect(),
        t_s: sweep.run.t_s,
        dt_s: sweep.run.dt_s,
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
        // The class as a colour code: drawn, not shown in hover (the `class` text is).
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
    MapPanel { title: title.into(), columns, curves, source: Some(cell_source(sweep, title)) }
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
    let re = Scale::two_sided(all("linear_re").into_iter().flatten().copied(), 20.0, "Re(λ)max [1/s]");
    let mut q = vec![quantity("linear_re", re)];
    if !all("class_code").is_empty() {
        let classes = CLASS_NAMES.iter().zip(CLASS_COLORS).map(|(n, c)| (c, n.to_string())).collect();
        q.push(Quantity {
            key: "class_code".into(),
            label: "outcome class (time integration)".into(),
            scale: Scale::Categories(classes),
        });
        q.push(quantity(
            "contact_loss",
            Scale::Sequential { lo: 0.0, hi: 1.0, label: "contact-loss fraction [-]".into() },
        ));
    }
    let (lo, hi) = finite_range(&all("linear_freq"));
    q.push(quantity("linear_freq", Scale::Sequential { lo, hi, label: "frequency [Hz]".into() }));
    q.push(quantity(
        "linear_zeta",
        Scale::two_sided(all("linear_zeta").into_iter().flatten().copied(), 1.0, "damping ratio [-]"),
    ));
    q
}

/// A quantity named as its scale is, without the scale's own note (`; each side to its
/// extreme`), which the colour bar shows.
pub(crate) fn quantity(key: &str, scale: Scale) -> Quantity {
    let label = match &scale {
        Scale::Diverging { label, .. } | Scale::Sequential { label, .. } => {
            label.split("; ").next().unwrap_or(label).to_string()
        }
        Scale::Categories(_) | Scale::Ordered(_) => key.to_string(),
    };
    Quantity { key: key.into(), label, scale }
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
    MapPanel { title: title.into(), columns, curves: Vec::new(), source: None }
}

pub(crate) fn rail_quantities(panels: &[MapPanel]) -> Vec<Quantity> {
    FIGURES
        .iter()
        .map(|(name, _, label)| {
            let (lo, hi) = finite_range(&panels.iter().filter_map(|p| column(p, name)).collect::<Vec<_>>());
            quantity(name, Scale::Sequential { lo, hi, label: label.to_string() })
        })
        .collect()
}

/// Write `index.html` of a whole atlas folder: its cells' map under the summary and `note`,
/// with the `measured` points (axis 0, axis 1, unstable) on it.
pub(crate) fn write_atlas_page<K: SweepKind>(
    sweep: &K,
    cells: &[K::Cell],
    measured: &[(f64, f64, bool)],
    note: &str,
    dir: &Path,
) -> Result<()> {
    let lines = sweep.summary(cells).into_iter().chain([note.to_string()]).collect();
    let points = measured.iter().map(|&(x, y, unstable)| ViewPoint { x, y, unstable }).collect();
    write_page(
        sweep,
        &format!("{} {}", sweep.kind(), sweep.name()),
        lines,
        vec![sweep.view_panel("", cells)],
        points,
        dir,
    )
}

/// Write `index.html` of an atlas or comparison folder: the maps of `panels` (one a design,
/// side by side on one scale), every file in the folder, and `lines` of summary.
pub(crate) fn write_page<K: SweepKind>(
    sweep: &K,
    title: &str,
    lines: Vec<String>,
    panels: Vec<MapPanel>,
    points: Vec<ViewPoint>,
    dir: &Path,
) -> Result<()> {
    let quantities = sweep.view_quantities(&panels);
    let maps = if sweep.axes().is_empty() {
        Vec::new()
    } else {
        vec![MapSet { title: format!("{} cells", sweep.cells()), axes: axes(sweep.axes()), quantities, panels, points }]
    };
    write_index(dir, &Page { title: title.to_string(), lines, maps, files: folder_files(dir) })
}

/// The exact linear boundary curves of a 2-axis (or more) sweep from each cell's Re(λ)max.
fn linear_curves(sweep: &Sweep, re: impl Iterator<Item = (usize, f64)>) -> Vec<ViewCurve> {
    if sweep.axes.len() < 2 {
        return Vec::new();
    }
    let cells: Vec<CellResult> = re.map(|(cell, re)| CellResult::linear(cell, re, None)).collect();
    super::boundary::curves(sweep, &cells)
        .into_iter()
        .filter(|c| c.kind == "linear")
        .map(|c| ViewCurve { kind: c.kind.to_string(), slice: c.slice, points: c.points })
        .collect()
}

/// Write `index.html` of a map over `sweep` that is not an atlas (trigger, tolerance): one
/// panel, its quantities, the folder's files.
fn write_map_page(
    sweep: &Sweep,
    title: &str,
    lines: Vec<String>,
    panel: MapPanel,
    quantities: Vec<Quantity>,
    dir: &Path,
) -> Result<()> {
    let maps = vec![MapSet {
        title: format!("{} cells", sweep.cells()),
        axes: axes(&sweep.axes),
        quantities,
        panels: vec![panel],
        points: Vec::new(),
    }];
    write_index(dir, &Page { title: title.to_string(), lines, maps, files: folder_files(dir) })
}

/// `index.html` of a trigger map: the outcome of the dip ladder per cell (no dip needed,
/// started by a dip, none up to the ladder's top), the smallest dip itself, Re(λ)max.
pub(crate) fn write_trigger_page(
    sweep: &Sweep,
    cells: &[crate::trigger::TriggerCell],
    to_mm: f64,
    lines: Vec<String>,
    dir: &Path,
) -> Result<()> {
    use crate::trigger::TriggerCell;
    let n = sweep.cells();
    let idx = |c: &TriggerCell| c.cell;
    let verdict = |c: &TriggerCell| match c.trigger_mm {
        t if t.is_nan() || c.error.is_some() => f64::NAN,
        0.0 => 0.0,
        t if t.is_infinite() => 2.0,
        _ => 1.0,
    };
    let finite_dip =
        |c: &TriggerCell| if c.trigger_mm.is_finite() && c.trigger_mm > 0.0 { c.trigger_mm } else { f64::NAN };
    let columns = vec![
        num("verdict", "", by_cell(n, cells, idx, verdict)),
        Column {
            key: "verdict_text".into(),
            label: "dip ladder".into(),
            values: Values::Text(text_by_cell(n, cells, idx, |c| match verdict(c) {
                0.0 => "unstable without a dip".to_string(),
                1.0 => format!("started by a dip of {} mm", c.trigger_mm),
                2.0 => format!("no dip up to {to_mm} mm starts it"),
                _ => String::new(),
            })),
        },
        num("trigger_mm", "smallest dip that starts the cycle [mm]", by_cell(n, cells, idx, finite_dip)),
        num("trigger_lo_mm", "largest dip known not to [mm]", by_cell(n, cells, idx, |c| c.trigger_lo_mm)),
        num("linear_re", "Re(λ)max [1/s]", by_cell(n, cells, idx, |c| c.linear_re)),
        num("linear_freq", "frequency [Hz]", by_cell(n, cells, idx, |c| c.linear_freq)),
        Column {
            key: "class".into(),
            label: "undisturbed run".into(),
            values: Values::Text(text_by_cell(n, cells, idx, |c| {
                c.outcome.map_or(String::new(), |o| o.class.label().to_string())
            })),
        },
        Column {
            key: "slow".into(),
            label: "note".into(),
            values: Values::Text(text_by_cell(n, cells, idx, |c| {
                if c.slow_transient {
                    "transient may outlast the run".into()
                } else {
                    String::new()
                }
            })),
        },
        Column {
            key: "error".into(),
            label: "error".into(),
            values: Values::Text(text_by_cell(n, cells, idx, |c| c.error.clone().unwrap_or_default())),
        },
    ];
    let dips: Vec<f64> = cells.iter().map(finite_dip).collect();
    let res: Vec<f64> = cells.iter().map(|c| c.linear_re).collect();
    let (lo, hi) = finite_range(&[&dips]);
    let quantities = vec![
        Quantity {
            key: "verdict".into(),
            label: "what starts the cycle".into(),
            scale: Scale::Categories(vec![
                (RGBColor(103, 0, 13), "unstable without a dip".into()),
                (RGBColor(244, 109, 67), "started by a dip".into()),
                (RGBColor(158, 188, 218), format!("no dip up to {to_mm} mm starts it")),
            ]),
        },
        quantity("trigger_mm", Scale::Sequential { lo, hi, label: "smallest dip that starts the cycle [mm]".into() }),
        quantity("linear_re", Scale::two_sided(res.iter().copied(), 20.0, "Re(λ)max [1/s]")),
    ];
    let curves = linear_curves(sweep, cells.iter().map(|c| (c.cell, c.linear_re)));
    let panel = MapPanel { title: String::new(), columns, curves, source: None };
    write_map_page(sweep, &format!("trigger map {}", sweep.name), lines, panel, quantities, dir)
}

/// `index.html` of a tolerance map: P(unstable) per cell with its interval, the nominal
/// design's Re(λ)max and its exact boundary.
pub(crate) fn write_tolerance_page(
    sweep: &Sweep,
    cells: &[crate::tolerance::run::CellEstimate],
    lines: Vec<String>,
    dir: &Path,
) -> Result<()> {
    use crate::tolerance::run::CellEstimate;
    let n = sweep.cells();
    let idx = |c: &CellEstimate| c.cell;
    let mut columns = vec![
        num("p", "P(unstable, linear) [-]", by_cell(n, cells, idx, |c| c.estimate.linear.p)),
        num("p_lo", "95 % interval from [-]", by_cell(n, cells, idx, |c| c.estimate.linear.p_lo)),
        num("p_hi", "95 % interval to [-]", by_cell(n, cells, idx, |c| c.estimate.linear.p_hi)),
        num("nominal_re", "nominal Re(λ)max [1/s]", by_cell(n, cells, idx, |c| c.estimate.nominal_re_max)),
        num("failed", "failed units", by_cell(n, cells, idx, |c| c.estimate.linear.failed as f64)),
    ];
    let integrated = cells.iter().any(|c| c.estimate.nonlinear.is_some());
    if integrated {
        columns.push(num(
            "p_nonlinear",
            "P(unstable, integrated) [-]",
            by_cell(n, cells, idx, |c| c.estimate.nonlinear.map_or(f64::NAN, |e| e.p)),
        ));
    }
    columns.push(Column {
        key: "error".into(),
        label: "error".into(),
        values: Values::Text(text_by_cell(n, cells, idx, |c| c.error.clone().unwrap_or_default())),
    });
    let p_scale = |label: &str| Scale::Sequential { lo: 0.0, hi: 1.0, label: label.into() };
    let res: Vec<f64> = cells.iter().map(|c| c.estimate.nominal_re_max).collect();
    let mut quantities = vec![quantity("p", p_scale("P(unstable, linear) [-]"))];
    if integrated {
        quantities.push(quantity("p_nonlinear", p_scale("P(unstable, integrated) [-]")));
    }
    quantities.push(quantity("nominal_re", Scale::two_sided(res.iter().copied(), 20.0, "nominal Re(λ)max [1/s]")));
    let curves = linear_curves(sweep, cells.iter().map(|c| (c.cell, c.estimate.nominal_re_max)));
    let panel = MapPanel { title: String::new(), columns, curves, source: None };
    write_map_page(sweep, &format!("P(unstable) over {}", sweep.name), lines, panel, quantities, dir)
}
