//! Adaptive refinement of an atlas' time integration.
//!
//! The linear analysis is cheap and runs in every cell; the integration is what costs. It runs
//! on nested grids: at level 0 on every `2^L`-th point of each axis (plus each axis' last
//! point), and at each finer level only where the coarser level cannot tell. A point new at
//! level `l + 1` lies in a box of level-`l` points (its corners; an axis where the point is
//! already on the level-`l` grid contributes one coordinate). The point is integrated when the
//! box is not uniform:
//!
//! - its corners' nonlinear keys differ (class, or failed), or a corner's growth rate lies in
//!   the classifier's undecided band, or
//! - the linear sign changes anywhere inside the box (the linear field is known in every
//!   cell, so every linear boundary and every linearly unstable island is found, however small).
//!
//! Otherwise it is inferred: the outcome of its lowest-index corner, marked `inferred` with the
//! level at which its box was found uniform. A nonlinear-only feature (a subcritical pocket)
//! smaller than the level-0 spacing and touching no level-0 point can hide: the level-0 spacing
//! is the minimum resolution everywhere, chosen by the user (`refine = L`).
//!
//! Every decision depends only on points inside the level-0 box around the point, so a shard
//! that computes the boxes around its own cells reaches the same values as the whole atlas:
//! shards merge to exactly the unsharded refined atlas.

use std::collections::HashMap;

/// Levels of refinement when a spec says `refine = true`: a level-0 spacing of 16 points.
pub const DEFAULT_LEVELS: u32 = 4;

/// Growth rates (1/s) this close to zero leave the class to the details of the run: a box with
/// such a corner is refined.
pub const UNDECIDED_BAND_PER_S: f64 = 0.2;

/// What the refinement needs of a cell: its linear sign (None where the linear analysis
/// failed) and, once integrated, its nonlinear key and whether it lies in the undecided band.
pub trait CellKeys {
    fn linear_sign(&self, cell: usize) -> Option<bool>;
}

/// A cell's nonlinear result as the refinement compares it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct NlKey {
    /// The class (or a distinct value for failed / not integrated cells).
    pub key: u8,
    /// The growth rate is within [`UNDECIDED_BAND_PER_S`] of zero.
    pub undecided: bool,
}

/// How a cell got its outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Resolution {
    /// Integrated at this level.
    Integrated(u8),
    /// Copied from `source` (a cell integrated or inferred before) at this level.
    Inferred { level: u8, source: usize },
}

impl Resolution {
    pub fn level(self) -> u8 {
        match self {
            Resolution::Integrated(l) | Resolution::Inferred { level: l, .. } => l,
        }
    }

    pub fn inferred(self) -> bool {
        matches!(self, Resolution::Inferred { .. })
    }
}

/// Strides and grids of one refinement.
struct Grid {
    dims: Vec<usize>,
    strides: Vec<usize>,
    levels: u32,
}

impl Grid {
    fn cells(&self) -> usize {
        self.dims.iter().product()
    }

    fn index(&self, mut cell: usize) -> Vec<usize> {
        let mut idx = vec![0; self.dims.len()];
        for k in (0..self.dims.len()).rev() {
            idx[k] = cell % self.dims[k];
            cell /= self.dims[k];
        }
        idx
    }

    /// Spacing of level `l` along every axis.
    fn spacing(&self, l: u32) -> usize {
        1 << (self.levels - l)
    }

    /// Whether coordinate `i` of an axis of `n` points is on the level-`l` grid.
    fn on(&self, i: usize, n: usize, l: u32) -> bool {
        i.is_multiple_of(self.spacing(l)) || i + 1 == n
    }

    /// The first level whose grid holds the point.
    fn level_of(&self, idx: &[usize]) -> u32 {
        (0..=self.levels).find(|&l| idx.iter().zip(&self.dims).all(|(&i, &n)| self.on(i, n, l))).unwrap_or(self.levels)
    }

    /// The level-`l` box around coordinate `i`: (lo, hi), equal where `i` is on that grid.
    fn bracket(&self, i: usize, n: usize, l: u32) -> (usize, usize) {
        if self.on(i, n, l) {
            return (i, i);
        }
        let s = self.spacing(l);
        let lo = i / s * s;
        (lo, (lo + s).min(n - 1))
    }

    fn boxes(&self, idx: &[usize], l: u32) -> Vec<(usize, usize)> {
        idx.iter().zip(&self.dims).map(|(&i, &n)| self.bracket(i, n, l)).collect()
    }

    /// Every cell of a box (inclusive bounds).
    fn cells_in(&self, b: &[(usize, usize)]) -> Vec<usize> {
        let mut out = vec![0usize];
        for (k, &(lo, hi)) in b.iter().enumerate() {
            out = out.iter().flat_map(|&c| (lo..=hi).map(move |i| c + i * self.strides[k])).collect();
        }
        out
    }

    /// The corners of a box, lowest index first.
    fn corners(&self, b: &[(usize, usize)]) -> Vec<usize> {
        let mut out = vec![0usize];
        for (k, &(lo, hi)) in b.iter().enumerate() {
            let ends: Vec<usize> = if lo == hi { vec![lo] } else { vec![lo, hi] };
            out = out.iter().flat_map(|&c| ends.iter().map(move |i| c + i * self.strides[k])).collect();
        }
        out.sort_unstable();
        out
    }
}

/// The cells whose values the cells of `owned` depend on: every level-0 box around them.
pub fn closure(dims: &[usize], levels: u32, owned: std::ops::Range<usize>) -> Vec<usize> {
    let g = grid(dims, levels);
    let mut need = vec![false; g.cells()];
    let mut seen: HashMap<Vec<(usize, usize)>, ()> = HashMap::new();
    for cell in owned {
        let b = g.boxes(&g.index(cell), 0);
        if seen.insert(b.clone(), ()).is_none() {
            for c in g.cells_in(&b) {
                need[c] = true;
            }
        }
    }
    (0..g.cells()).filter(|&c| need[c]).collect()
}

fn grid(dims: &[usize], levels: u32) -> Grid {
    let mut strides = vec![1; dims.len()];
    for k in (0..dims.len().saturating_sub(1)).rev() {
        strides[k] = strides[k + 1] * dims[k + 1];
    }
    Grid { dims: dims.to_vec(), strides, levels }
}

/// Levels needed so that level 0 is one point per `spacing` (and the finest level every point).
pub fn levels_for(dims: &[usize], levels: u32) -> u32 {
    let most = dims.iter().copied().max().unwrap_or(1).max(2);
    levels.min(usize::BITS - (most - 1).leading_zeros())
}

/// Refine over the cells `need` (a closure from [`closure`]): `linear` gives each cell's linear
/// sign, `integrate` integrates a batch of cells and returns their keys in order (it is
/// called once per level, with the cells to integrate at that level). Returns each needed
/// cell's resolution, keyed by cell.
pub fn refine(
    dims: &[usize],
    levels: u32,
    need: &[usize],
    linear: &dyn CellKeys,
    mut integrate: impl FnMut(u32, &[usize]) -> anyhow::Result<Vec<NlKey>>,
) -> anyhow::Result<HashMap<usize, (Resolution, NlKey)>> {
    let g = grid(dims, levels);
    let mut by_level: Vec<Vec<usize>> = vec![Vec::new(); levels as usize + 1];
    for &c in need {
        by_level[g.level_of(&g.index(c)) as usize].push(c);
    }
    let mut done: HashMap<usize, (Resolution, NlKey)> = HashMap::with_capacity(need.len());
    // Linear uniformity of a box, memoised (boxes repeat for the points that share them).
    let mut uniform_linear: HashMap<Vec<(usize, usize)>, bool> = HashMap::new();
    for (l, cells) in by_level.iter().enumerate() {
        let l = l as u32;
        let mut todo = Vec::new();
        let mut inferred = Vec::new();
        if l == 0 {
            todo = cells.clone();
        } else {
            for &c in cells {
                let b = g.boxes(&g.index(c), l - 1);
                let corners = g.corners(&b);
                let keys: Vec<NlKey> = corners.iter().map(|k| done[k].1).collect();
                let nl_uniform = keys.iter().all(|k| k.key == keys[0].key && !k.undecided);
                let lin_uniform = nl_uniform
                    && *uniform_linear.entry(b.clone()).or_insert_with(|| {
                        let mut signs = g.cells_in(&b).into_iter().map(|x| linear.linear_sign(x));
                        let first = signs.next().flatten();
                        first.is_some() && signs.all(|s| s == first)
                    });
                if nl_uniform && lin_uniform {
                    inferred.push((c, corners[0], keys[0]));
                } else {
                    todo.push(c);
                }
            }
        }
        let keys = if todo.is_empty() { Vec::new() } else { integrate(l, &todo)? };
        for (&c, k) in todo.iter().zip(keys) {
            done.insert(c, (Resolution::Integrated(l as u8), k));
        }
        for (c, source, k) in inferred {
            // The source's own source, so every inferred cell points at an integrated one.
            let root = match done[&source].0 {
                Resolution::Inferred { source: s, .. } => s,
                Resolution::Integrated(_) => source,
            };
            done.insert(c, (Resolution::Inferred { level: (l - 1) as u8, source: root }, k));
        }
    }
    Ok(done)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic 2-D field: unstable inside a small disc (linear and nonlinear alike), so a
    /// refined run must find an island smaller than the level-0 spacing.
    struct Island {
        n: usize,
        centre: (f64, f64),
        radius: f64,
    }

    impl Island {
        fn unstable(&self, cell: usize) -> bool {
            let (i, j) = ((cell / self.n) as f64, (cell % self.n) as f64);
            (i - self.centre.0).hypot(j - self.centre.1) < self.radius
        }
    }

    impl CellKeys for Island {
        fn linear_sign(&self, cell: usize) -> Option<bool> {
            Some(self.unstable(cell))
        }
    }

    #[test]
    fn a_small_island_between_the_coarse_points_is_found_exactly() {
        let n = 129;
        // 3 points across, centred between level-0 points (spacing 16).
        let f = Island { n, centre: (40.0, 87.0), radius: 1.6 };
        let dims = [n, n];
        let need: Vec<usize> = (0..n * n).collect();
        let mut integrated = 0;
        let done = refine(&dims, 4, &need, &f, |_, cells| {
            integrated += cells.len();
            Ok(cells.iter().map(|&c| NlKey { key: f.unstable(c) as u8, undecided: false }).collect())
        })
        .unwrap();
        let wrong = (0..n * n).filter(|&c| (done[&c].1.key == 1) != f.unstable(c)).count();
        assert_eq!(wrong, 0);
        assert!((1..=13).contains(&(0..n * n).filter(|&c| f.unstable(c)).count()), "a small island");
        assert!(integrated < n * n / 10, "{integrated} of {} integrated", n * n);
    }

    #[test]
    fn shards_reach_the_values_of_the_whole() {
        let n = 70;
        let f = Island { n, centre: (33.0, 20.0), radius: 9.0 };
        let dims = [n, n];
        let key = |c: usize| NlKey { key: f.unstable(c) as u8, undecided: false };
        let whole =
            refine(&dims, 3, &(0..n * n).collect::<Vec<_>>(), &f, |_, cs| Ok(cs.iter().map(|&c| key(c)).collect()))
                .unwrap();
        for (a, b) in [(0, 1000), (1000, 2345), (2345, n * n)] {
            let need = closure(&dims, 3, a..b);
            let part = refine(&dims, 3, &need, &f, |_, cs| Ok(cs.iter().map(|&c| key(c)).collect())).unwrap();
            for c in a..b {
                assert_eq!(part[&c], whole[&c], "cell {c}");
            }
        }
    }

    #[test]
    fn levels_follow_the_largest_axis() {
        assert_eq!(levels_for(&[128, 128], 4), 4);
        assert_eq!(levels_for(&[5, 3], 4), 3);
        assert_eq!(levels_for(&[2], 4), 1);
    }
}
