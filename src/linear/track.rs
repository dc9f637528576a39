//! Mode tracking along a parameter path by the modal assurance criterion (MAC).
//!
//! Sorting eigenvalues by frequency at each step swaps modes wherever two frequencies cross or
//! veer; matching each step's modes to the previous step's by shape keeps a mode's identity,
//! which is what a plot like the seed's Fig. 24 needs to show which two modes couple.

use num_complex::Complex64;
use serde::Serialize;

use super::modes::{mac, modes, Mode};
use super::LinearError;
use crate::model::Model;

#[derive(Debug, Clone, Copy, Serialize)]
pub struct TrackPoint {
    pub step: usize,
    pub param: f64,
    pub re: f64,
    pub im: f64,
    /// MAC with the same track's previous point (1 at its first point).
    pub mac: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Track {
    pub id: usize,
    pub points: Vec<TrackPoint>,
}

impl Track {
    pub fn max_re(&self) -> f64 {
        self.points.iter().map(|p| p.re).fold(f64::NEG_INFINITY, f64::max)
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Tracking {
    pub param: String,
    pub values: Vec<f64>,
    pub tracks: Vec<Track>,
    /// The track that reaches the largest Re(lambda) and the track it couples with (closest in
    /// frequency where the first is least stable): the flutter pair.
    pub coupling_pair: Option<(usize, usize)>,
}

/// Whether a path from `from` to `to` is sampled (and drawn) geometrically: a positive
/// parameter over a decade or more (k_s from 2e5 to 1e7 N/m), where equal steps would leave the
/// lower decade with a handful of points.
pub fn geometric(from: f64, to: f64) -> bool {
    from > 0.0 && to > 0.0 && (to / from).max(from / to) >= 10.0
}

/// Track all modes of `model` while `param` goes from `from` to `to` in `steps` intervals.
pub fn track(model: &Model, param: &str, from: f64, to: f64, steps: usize) -> Result<Tracking, LinearError> {
    let steps = steps.max(1);
    let values: Vec<f64> = (0..=steps)
        .map(|i| {
            let u = i as f64 / steps as f64;
            if geometric(from, to) {
                from * (to / from).powf(u)
            } else {
                from + (to - from) * u
            }
        })
        .collect();
    let mut tracks: Vec<Track> = Vec::new();
    // Active tracks: (track index, last mode).
    let mut active: Vec<(usize, Mode)> = Vec::new();
    for (step, &v) in values.iter().enumerate() {
        let m = model.with(param, v).map_err(LinearError::Param)?;
        let sys = m.system().map_err(|e| LinearError::Model(e.to_string()))?;
        let current = modes(&sys)?.modes;
        // Score every (active, new) pair: shape similarity, penalised by eigenvalue distance.
        let mut pairs: Vec<(f64, f64, usize, usize)> = Vec::new();
        for (a, (_, prev)) in active.iter().enumerate() {
            for (b, cur) in current.iter().enumerate() {
                let mac_ab = mac(&prev.shape, &cur.shape);
                let dist = (prev.lambda - cur.lambda).norm() / (prev.lambda.norm() + cur.lambda.norm() + 1.0);
                pairs.push((mac_ab - dist, mac_ab, a, b));
            }
        }
        pairs.sort_by(|x, y| y.0.total_cmp(&x.0));
        let mut used_a = vec![false; active.len()];
        let mut used_b = vec![false; current.len()];
        let mut next: Vec<(usize, Mode)> = Vec::new();
        for (_, mac_ab, a, b) in pairs {
            if used_a[a] || used_b[b] {
                continue;
            }
            used_a[a] = true;
            used_b[b] = true;
            let id = active[a].0;
            push(&mut tracks[id], step, v, current[b].lambda, mac_ab);
            next.push((id, current[b].clone()));
        }
        for (b, cur) in current.iter().enumerate() {
            if !used_b[b] {
                let id = tracks.len();
                tracks.push(Track { id, points: Vec::new() });
                push(&mut tracks[id], step, v, cur.lambda, 1.0);
                next.push((id, cur.clone()));
            }
        }
        active = next;
    }
    let coupling_pair = coupling_pair(&tracks);
    Ok(Tracking { param: param.to_string(), values, tracks, coupling_pair })
}

fn push(track: &mut Track, step: usize, param: f64, lambda: Complex64, mac: f64) {
    track.points.push(TrackPoint { step, param, re: lambda.re, im: lambda.im, mac });
}

fn coupling_pair(tracks: &[Track]) -> Option<(usize, usize)> {
    let a = tracks
        .iter()
        .filter(|t| t.points.iter().any(|p| p.im > 0.0))
        .max_by(|x, y| x.max_re().total_cmp(&y.max_re()))?;
    let peak = a.points.iter().max_by(|x, y| x.re.total_cmp(&y.re))?;
    let b = tracks
        .iter()
        .filter(|t| t.id != a.id)
        .filter_map(|t| t.points.iter().find(|p| p.step == peak.step).map(|p| (t.id, (p.im - peak.im).abs())))
        .min_by(|x, y| x.1.total_cmp(&y.1))?;
    Some((a.id, b.0))
}
