//! Boundary curves of an atlas, per 2-D slice (axes 0 and 1; one slice per combination of the
//! other axes' values):
//!
//! - the linear boundary, exact: wherever Re(lambda)max changes sign between neighbouring
//!   cells, the crossing on that edge is found by the Illinois method on the model itself (as
//!   `boundary` refines its bracket), with the flutter frequency there; the crossings of a
//!   slice are joined into polylines by marching squares;
//! - the nonlinear boundary at the grid's resolution (the refined atlas' finest level): the
//!   contour between stable and unstable classes, through the midpoints of the edges between
//!   them.
//!
//! `boundary.csv` holds every polyline point; the heatmaps draw both curves.

use std::collections::HashMap;

use rayon::prelude::*;

use super::friction::CellResult;
use super::spec::{Spacing, Sweep};
use crate::io::{Cell, Csv};

/// One polyline of a boundary in one slice: points (axis 0, axis 1) with the frequency there.
#[derive(Debug, Clone)]
pub struct Curve {
    /// `linear` or `nonlinear`.
    pub kind: &'static str,
    /// `KB` or `KF` on a mu axis (by the sign of mu), else `boundary`.
    pub branch: &'static str,
    /// Index of the slice (combination of the axes beyond the first two).
    pub slice: usize,
    pub points: Vec<(f64, f64)>,
    /// Flutter frequency (Hz) at each point (linear curves; NaN for nonlinear ones).
    pub frequency_hz: Vec<f64>,
}

/// Illinois iterations on an edge: the bracket shrinks below 1e-10 of the edge well before.
const ILLINOIS_ITERATIONS: usize = 40;

/// Where along the edge from cell `a` to cell `b` (neighbours along axis `k`) the growth rate
/// crosses zero: (parameter value, frequency). `ga`, `gb` are the cells' growth rates, of
/// opposite sign.
fn crossing(sweep: &Sweep, a: usize, k: usize, va: f64, vb: f64, ga: f64, gb: f64) -> Option<(f64, f64)> {
    let log = sweep.axes[k].spacing == Spacing::Log;
    let at = |t: f64| if log { va * (vb / va).powf(t) } else { va + (vb - va) * t };
    let base = sweep.model(a).ok()?;
    let key = sweep.axes[k].param.as_str();
    let growth = |t: f64| -> Option<(f64, f64)> {
        let m = base.with(key, at(t)).ok()?;
        let modes = crate::linear::modes(&m.system().ok()?).ok()?;
        let least = modes.least_stable();
        Some((least.lambda.re, least.frequency_hz()))
    };
    let (mut t0, mut t1, mut g0, mut g1): (f64, f64, f64, f64) = (0.0, 1.0, ga, gb);
    let mut kept = 0i8;
    let mut freq = f64::NAN;
    for _ in 0..ILLINOIS_ITERATIONS {
        if (t1 - t0).abs() < 1e-10 || g0 == g1 {
            break;
        }
        let t = (t0 * g1 - t1 * g0) / (g1 - g0);
        let (g, f) = growth(t)?;
        freq = f;
        if (g > 0.0) == (g1 > 0.0) {
            t1 = t;
            g1 = g;
            if kept == 1 {
                g0 *= 0.5;
            }
            kept = 1;
        } else {
            t0 = t;
            g0 = g;
            if kept == -1 {
                g1 *= 0.5;
            }
            kept = -1;
        }
        if g == 0.0 {
            break;
        }
    }
    let t = (t0 * g1 - t1 * g0) / (g1 - g0);
    Some((at(t.clamp(0.0, 1.0)), freq))
}

/// The cells of each 2-D slice: `slices[s][iy * nx + ix]` is the cell index.
fn slices(sweep: &Sweep) -> Vec<Vec<usize>> {
    let dims: Vec<usize> = sweep.axes.iter().map(|a| a.values.len()).collect();
    let (nx, ny) = (dims[0], dims[1]);
    let strides: Vec<usize> = (0..dims.len()).map(|k| dims[k + 1..].iter().product()).collect();
    let rest: usize = dims[2..].iter().product();
    (0..rest)
        .map(|r| {
            // r enumerates the extra axes row-major; its offset is the same as the cell's.
            let off: usize = {
                let mut o = 0;
                let mut q = r;
                for k in (2..dims.len()).rev() {
                    o += (q % dims[k]) * strides[k];
                    q /= dims[k];
                }
                o
            };
            let (s0, s1) = (strides[0], strides[1]);
            (0..ny).flat_map(|iy| (0..nx).map(move |ix| off + ix * s0 + iy * s1)).collect()
        })
        .collect()
}

/// An edge of the grid of a slice: the lower-left node and the direction (0 along x, 1 along y).
type Edge = (usize, usize, u8);

/// Join marching-squares segments (pairs of edges) into polylines of edge ids.
fn chain(segments: &[(Edge, Edge)]) -> Vec<Vec<Edge>> {
    let mut by_edge: HashMap<Edge, Vec<usize>> = HashMap::new();
    for (i, (a, b)) in segments.iter().enumerate() {
        by_edge.entry(*a).or_default().push(i);
        by_edge.entry(*b).or_default().push(i);
    }
    let mut used = vec![false; segments.len()];
    let mut lines = Vec::new();
    // Start at ends (edges touching one segment) first, then close the loops left.
    let mut starts: Vec<usize> = (0..segments.len()).collect();
    starts.sort_by_key(|&i| {
        let (a, b) = segments[i];
        std::cmp::Reverse((by_edge[&a].len() == 1) as u8 + (by_edge[&b].len() == 1) as u8)
    });
    for s in starts {
        if used[s] {
            continue;
        }
        used[s] = true;
        let (a, b) = segments[s];
        let (mut line, mut end) =
            if by_edge[&b].len() == 1 && by_edge[&a].len() != 1 { (vec![b, a], a) } else { (vec![a, b], b) };
        while let Some(&n) = by_edge[&end].iter().find(|&&i| !used[i]) {
            used[n] = true;
            let (p, q) = segments[n];
            end = if p == end { q } else { p };
            line.push(end);
        }
        lines.push(line);
    }
    lines
}

/// Marching squares over a slice for a node predicate (`None`: no value): the segments joining
/// the sign-changing edges of each square.
fn segments(nx: usize, ny: usize, side: &dyn Fn(usize, usize) -> Option<bool>) -> Vec<(Edge, Edge)> {
    let mut out = Vec::new();
    for iy in 0..ny.saturating_sub(1) {
        for ix in 0..nx.saturating_sub(1) {
            let c = [side(ix, iy), side(ix + 1, iy), side(ix + 1, iy + 1), side(ix, iy + 1)];
            if c.iter().any(|v| v.is_none()) {
                continue;
            }
            let c: Vec<bool> = c.iter().map(|v| v.expect("checked")).collect();
            // Edges of the square in order: bottom, right, top, left.
            let edges = [(ix, iy, 0u8), (ix + 1, iy, 1u8), (ix, iy + 1, 0u8), (ix, iy, 1u8)];
            let crossed: Vec<Edge> = (0..4).filter(|&e| c[e] != c[(e + 1) % 4]).map(|e| edges[e]).collect();
            match crossed.len() {
                2 => out.push((crossed[0], crossed[1])),
                // A saddle: pair each crossing with its neighbour around the square.
                4 => {
                    out.push((crossed[0], crossed[1]));
                    out.push((crossed[2], crossed[3]));
                }
                _ => {}
            }
        }
    }
    // A one-row or one-column grid has no squares: its sign changes are isolated points.
    if ny == 1 || nx == 1 {
        let (n, along_x) = if ny == 1 { (nx, true) } else { (ny, false) };
        for i in 0..n.saturating_sub(1) {
            let (a, b) = if along_x { (side(i, 0), side(i + 1, 0)) } else { (side(0, i), side(0, i + 1)) };
            if let (Some(a), Some(b)) = (a, b) {
                if a != b {
                    let e = if along_x { (i, 0, 0) } else { (0, i, 1) };
                    out.push((e, e));
                }
            }
        }
    }
    out
}

fn branch(sweep: &Sweep, x: f64) -> &'static str {
    match (sweep.axes[0].param.as_str(), x < 0.0) {
        ("mu", true) => "KB",
        ("mu", false) => "KF",
        _ => "boundary",
    }
}

/// The boundary curves of a whole (or merged) atlas in cell order (2+ axes).
pub fn curves(sweep: &Sweep, cells: &[CellResult]) -> Vec<Curve> {
    if sweep.axes.len() < 2 || cells.len() != sweep.cells() {
        return Vec::new();
    }
    let (ax, ay) = (&sweep.axes[0], &sweep.axes[1]);
    let (nx, ny) = (ax.values.len(), ay.values.len());
    let mut out = Vec::new();
    for (s, slice) in slices(sweep).iter().enumerate() {
        let node = |ix: usize, iy: usize| &cells[slice[iy * nx + ix]];
        // Linear: exact crossings on every sign-changing edge, in parallel.
        let lin_side = |ix: usize, iy: usize| {
            let c = node(ix, iy);
            c.linear_re.is_finite().then_some(c.linear_re > 0.0)
        };
        let segs = segments(nx, ny, &lin_side);
        let mut edges: Vec<Edge> = segs.iter().flat_map(|(a, b)| [*a, *b]).collect();
        edges.sort_unstable();
        edges.dedup();
        let found: HashMap<Edge, (f64, f64, f64)> = edges
            .par_iter()
            .filter_map(|&(ix, iy, d)| {
                let (jx, jy) = if d == 0 { (ix + 1, iy) } else { (ix, iy + 1) };
                let (a, b) = (node(ix, iy), node(jx, jy));
                let k = d as usize;
                let (va, vb) = if d == 0 { (ax.values[ix], ax.values[jx]) } else { (ay.values[iy], ay.values[jy]) };
                let (v, f) = crossing(sweep, a.cell, k, va, vb, a.linear_re, b.linear_re)?;
                let p = if d == 0 { (v, ay.values[iy], f) } else { (ax.values[ix], v, f) };
                Some(((ix, iy, d), p))
            })
            .collect();
        for line in chain(&segs) {
            let pts: Vec<(f64, f64, f64)> = line.iter().filter_map(|e| found.get(e).copied()).collect();
            if pts.is_empty() {
                continue;
            }
            let mut dedup: Vec<(f64, f64, f64)> = Vec::new();
            for p in pts {
                if dedup.last().is_none_or(|q| (q.0, q.1) != (p.0, p.1)) {
                    dedup.push(p);
                }
            }
            out.push(Curve {
                kind: "linear",
                branch: branch(sweep, dedup[0].0),
                slice: s,
                points: dedup.iter().map(|p| (p.0, p.1)).collect(),
                frequency_hz: dedup.iter().map(|p| p.2).collect(),
            });
        }
        // Nonlinear: class contour through edge midpoints (in the axes' own spacing).
        let nl_side = |ix: usize, iy: usize| {
            let c = node(ix, iy);
            if c.failed() {
                return None;
            }
            c.outcome
                .filter(|o| o.class != crate::sim::Class::Undecided && o.class != crate::sim::Class::NonFinite)
                .map(|o| o.class.is_unstable())
        };
        let mid = |a: f64, b: f64, log: bool| if log { (a * b).abs().sqrt() * a.signum() } else { 0.5 * (a + b) };
        let (xl, yl) = (ax.spacing == Spacing::Log, ay.spacing == Spacing::Log);
        for line in chain(&segments(nx, ny, &nl_side)) {
            let points: Vec<(f64, f64)> = line
                .iter()
                .map(|&(ix, iy, d)| {
                    if d == 0 {
                        (mid(ax.values[ix], ax.values[(ix + 1).min(nx - 1)], xl), ay.values[iy])
                    } else {
                        (ax.values[ix], mid(ay.values[iy], ay.values[(iy + 1).min(ny - 1)], yl))
                    }
                })
                .collect();
            out.push(Curve {
                kind: "nonlinear",
                branch: branch(sweep, points[0].0),
                slice: s,
                frequency_hz: vec![f64::NAN; points.len()],
                points,
            });
        }
    }
    out
}

/// Contours of a cell quantity at `level`, per slice: marching squares over `value(cell)`
/// (NaN: no value), each crossing interpolated linearly along its edge in the axes' own
/// spacing (log axes in log). Curves of kind `contour` (P(unstable) = 5 / 50 / 95 %, say).
pub fn contours(sweep: &Sweep, value: &dyn Fn(usize) -> f64, level: f64) -> Vec<Curve> {
    if sweep.axes.len() < 2 {
        return Vec::new();
    }
    let (ax, ay) = (&sweep.axes[0], &sweep.axes[1]);
    let (nx, ny) = (ax.values.len(), ay.values.len());
    let (xl, yl) = (ax.spacing == Spacing::Log, ay.spacing == Spacing::Log);
    let lerp = |a: f64, b: f64, t: f64, log: bool| {
        if log && a > 0.0 && b > 0.0 {
            (a.ln() + t * (b.ln() - a.ln())).exp()
        } else {
            a + t * (b - a)
        }
    };
    let mut out = Vec::new();
    for (s, slice) in slices(sweep).iter().enumerate() {
        let v = |ix: usize, iy: usize| value(slice[iy * nx + ix]);
        let side = |ix: usize, iy: usize| {
            let x = v(ix, iy);
            x.is_finite().then_some(x >= level)
        };
        for line in chain(&segments(nx, ny, &side)) {
            let points: Vec<(f64, f64)> = line
                .iter()
                .map(|&(ix, iy, d)| {
                    let (jx, jy) = if d == 0 { ((ix + 1).min(nx - 1), iy) } else { (ix, (iy + 1).min(ny - 1)) };
                    let (va, vb) = (v(ix, iy), v(jx, jy));
                    let t = if vb != va { ((level - va) / (vb - va)).clamp(0.0, 1.0) } else { 0.5 };
                    if d == 0 {
                        (lerp(ax.values[ix], ax.values[jx], t, xl), ay.values[iy])
                    } else {
                        (ax.values[ix], lerp(ay.values[iy], ay.values[jy], t, yl))
                    }
                })
                .collect();
            out.push(Curve {
                kind: "contour",
                branch: branch(sweep, points[0].0),
                slice: s,
                frequency_hz: vec![f64::NAN; points.len()],
                points,
            });
        }
    }
    out
}

/// `boundary.csv`: one row a polyline point.
pub fn csv(sweep: &Sweep, curves: &[Curve]) -> String {
    let mut header = vec!["kind".to_string(), "branch".into(), "polyline".into(), "point".into()];
    header.extend(sweep.axes.iter().map(|a| a.param.clone()));
    header.push("frequency_hz".into());
    let refs: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
    let mut t = Csv::new(&refs);
    let dims: Vec<usize> = sweep.axes.iter().map(|a| a.values.len()).collect();
    for (i, c) in curves.iter().enumerate() {
        // The slice's values of the extra axes.
        let mut extra = Vec::new();
        let mut q = c.slice;
        for k in (2..dims.len()).rev() {
            extra.push(sweep.axes[k].values[q % dims[k]]);
            q /= dims[k];
        }
        extra.reverse();
        for (j, (p, f)) in c.points.iter().zip(&c.frequency_hz).enumerate() {
            let mut row = vec![Cell::S(c.kind.into()), Cell::S(c.branch.into()), Cell::I(i as i64), Cell::I(j as i64)];
            row.push(Cell::F(p.0));
            row.push(Cell::F(p.1));
            row.extend(extra.iter().map(|v| Cell::F(*v)));
            row.push(Cell::F(*f));
            t.row(&row);
        }
    }
    t.as_str().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_chain_into_one_line_across_a_grid() {
        // A straight boundary x = 2.5 on a 6 x 4 grid: one polyline of 4 edge crossings.
        let segs = segments(6, 4, &|ix, _| Some(ix >= 3));
        let lines = chain(&segs);
        assert_eq!(lines.len(), 1, "{lines:?}");
        assert_eq!(lines[0].len(), 4);
        assert!(lines[0].iter().all(|e| e.0 == 2 && e.2 == 0));
    }

    #[test]
    fn a_closed_island_is_one_loop() {
        let segs = segments(7, 7, &|ix, iy| Some((ix as f64 - 3.0).hypot(iy as f64 - 3.0) < 1.6));
        let lines = chain(&segs);
        assert_eq!(lines.len(), 1, "{lines:?}");
        assert_eq!(lines[0].first(), lines[0].last(), "a loop closes on itself");
    }
}
