//! The `frf` and `track` output sets: CSV, PNG and JSON of a model's FRFs (free and in
//! contact, with their peaks) and of its eigenvalues tracked along a parameter.

use std::path::Path;

use anyhow::Result;
use serde_json::json;

use super::frf::log_frequencies;
use super::{find_peaks, frf, track, FrfConfig, Peak, Track, Tracking};
use crate::io::{write_atomic, write_json, Cell, Csv, OutputSet, Provenance};
use crate::model::Model;
use crate::render::{self, frf_panel, Figure, Marker, Panel, Series, BLUE, GREY, RED};

/// Default prominence for listing FRF peaks: small enough for the shoulder peak near 28 Hz
/// of the reference model (0.09 dB), large enough to skip numerical ripple.
pub const PEAK_PROMINENCE_DB: f64 = 0.05;

/// The FRFs written.
pub struct FrfRun {
    pub free_peaks: Vec<Peak>,
    pub contact_peaks: Vec<Peak>,
    pub meta: serde_json::Value,
}

/// Vertical accelerance at the strip, free and in contact, at `points` log-spaced frequencies
/// from `fmin` to `fmax`: `frf.csv`, `frf.png` (peaks labelled), `frf.json` in `out`.
pub fn write_frf(model: &Model, fmin: f64, fmax: f64, points: usize, out: &Path) -> Result<FrfRun> {
    let sys = model.system()?;
    let freqs = log_frequencies(fmin, fmax, points);
    let free = frf(&sys, FrfConfig::Free, &freqs)?;
    let contact = frf(&sys, FrfConfig::InContact, &freqs)?;
    let free_peaks = find_peaks(&free, PEAK_PROMINENCE_DB);
    let contact_peaks = find_peaks(&contact, PEAK_PROMINENCE_DB);

    let set = OutputSet::begin(out)?;
    let out = set.dir();
    let mut csv = Csv::new(&[
        "frequency_hz",
        "free_accelerance_m_per_s2_per_n",
        "free_phase_deg",
        "contact_accelerance_m_per_s2_per_n",
        "contact_phase_deg",
    ]);
    for (f, c) in free.iter().zip(&contact) {
        csv.row(&[
            Cell::F(f.frequency_hz),
            Cell::F(f.magnitude),
            Cell::F(f.phase_deg),
            Cell::F(c.magnitude),
            Cell::F(c.phase_deg),
        ]);
    }
    csv.write(&out.join("frf.csv"))?;

    let curve = |pts: &[super::FrfPoint], label: &str, color| {
        vec![(Some(label.to_string()), pts.iter().map(|p| (p.frequency_hz, p.magnitude)).collect(), color)]
    };
    let markers = |peaks: &[Peak]| {
        peaks
            .iter()
            .map(|p| Marker { x: p.frequency_hz, y: p.magnitude, text: format!(" {:.2} Hz", p.frequency_hz) })
            .collect()
    };
    let y_label = "|accelerance| [(m/s²)/N]";
    let fig = Figure {
        title: format!("{}: vertical accelerance at the contact strip", model.name),
        width: 1000,
        height: 900,
        panels: vec![
            frf_panel(
                "free (no wire), excitation-test configuration".into(),
                y_label,
                curve(&free, "free", BLUE),
                markers(&free_peaks),
            ),
            frf_panel(
                format!("in contact and sliding (mu = {})", model.params.get("mu")),
                y_label,
                curve(&contact, "in contact", RED),
                markers(&contact_peaks),
            ),
        ],
    };
    write_atomic(&out.join("frf.png"), &render::render_png(&fig)?)?;
    let meta = json!({
        "provenance": Provenance::new("frf", model),
        "output": "vertical accelerance at the contact point for a vertical force there, (m/s^2)/N",
        "peak_prominence_db": PEAK_PROMINENCE_DB,
        "free_peaks": free_peaks,
        "contact_peaks": contact_peaks,
        "files": ["frf.csv", "frf.png", "frf.json", "index.html"],
    });
    write_json(&out.join("frf.json"), &meta)?;
    let line = format!("vertical accelerance at the strip, {fmin} to {fmax} Hz, free and in contact");
    crate::render::viewer::write_folder_page(out, &format!("FRF of {}", model.name), vec![line])?;
    set.commit()?;
    Ok(FrfRun { free_peaks, contact_peaks, meta })
}

/// The tracks written.
pub struct TrackRun {
    pub tracking: Tracking,
    pub meta: serde_json::Value,
}

/// Eigenvalues of `model` along parameter `key` from `from` to `to` in `steps` intervals,
/// tracked by MAC, the coupling pair highlighted (modes above `plot_fmax` Hz left out of the
/// plot): `track.csv`, `track.png`, `track.json` in `out`.
pub fn write_track(
    model: &Model,
    key: &str,
    (from, to): (f64, f64),
    steps: usize,
    plot_fmax: f64,
    out: &Path,
) -> Result<TrackRun> {
    let tr = track(model, key, from, to, steps)?;
    let set = OutputSet::begin(out)?;
    let out = set.dir();
    let (pa, pb) = tr.coupling_pair.map_or((None, None), |(x, y)| (Some(x), Some(y)));
    let mut csv = Csv::new(&[key, "track", "re_per_s", "im_rad_per_s", "frequency_hz", "mac_to_previous", "coupling"]);
    let mut rows: Vec<(usize, usize, &super::TrackPoint)> =
        tr.tracks.iter().flat_map(|t| t.points.iter().map(move |p| (p.step, t.id, p))).collect();
    rows.sort_by_key(|r| (r.0, r.1));
    for (_, id, p) in rows {
        let role = if Some(id) == pa {
            "unstable"
        } else if Some(id) == pb {
            "partner"
        } else {
            ""
        };
        csv.row(&[
            Cell::F(p.param),
            Cell::I(id as i64),
            Cell::F(p.re),
            Cell::F(p.im),
            Cell::F(p.im.abs() / std::f64::consts::TAU),
            Cell::F(p.mac),
            Cell::S(role.into()),
        ]);
    }
    csv.write(&out.join("track.csv"))?;

    let shown = |t: &Track| t.points.iter().any(|p| p.im / std::f64::consts::TAU <= plot_fmax);
    let mut re_series = Vec::new();
    let mut im_series = Vec::new();
    // Grey first, then the partner wide, then the least-stable mode narrow on top: where the
    // two coalesce (equal frequencies in flutter) both stay visible.
    let mut order: Vec<&Track> = tr.tracks.iter().filter(|t| shown(t)).collect();
    order.sort_by_key(|t| {
        (
            if Some(t.id) == pa {
                2
            } else if Some(t.id) == pb {
                1
            } else {
                0
            },
            t.id,
        )
    });
    for t in order {
        let (color, width, label) = if Some(t.id) == pa {
            // "Destabilised" only where it is: at mu = 0 the pair couples without going unstable.
            let max_re = t.max_re();
            let what = if max_re > 0.0 {
                format!("destabilised: Re(λ) up to {max_re:.2} 1/s")
            } else {
                format!("least stable of the pair, stable: Re(λ) <= {max_re:.2} 1/s")
            };
            (RED, 2, Some(format!("Mode {} ({what})", t.id)))
        } else if Some(t.id) == pb {
            (BLUE, 5, Some(format!("Mode {} (coupling partner)", t.id)))
        } else {
            (GREY, 1, None)
        };
        re_series.push(Series {
            label: label.clone(),
            points: t.points.iter().map(|p| (p.param, p.re)).collect(),
            color,
            width,
        });
        im_series.push(Series {
            label,
            points: t.points.iter().map(|p| (p.param, p.im / std::f64::consts::TAU)).collect(),
            color,
            width,
        });
    }
    let spec = model.params.spec(model.params.index(key).expect("track checked the parameter"));
    let x_label = crate::model::params::axis_label(key, spec.unit);
    let x_log = super::track::geometric(from, to);
    let fig = Figure {
        title: format!("{}: eigenvalues along {}", model.name, crate::model::params::symbol(key)),
        width: 1000,
        height: 900,
        panels: vec![
            Panel {
                title: "real part (growth rate)".into(),
                x_label: x_label.clone(),
                y_label: "Re(λ) [1/s]".into(),
                series: re_series,
                hline: Some(0.0),
                x_log,
                ..Default::default()
            },
            Panel {
                title: format!("imaginary part / 2π (modes up to {plot_fmax} Hz)"),
                x_label,
                y_label: "Im(λ)/2π [Hz]".into(),
                series: im_series,
                y_range: Some((0.0, plot_fmax)),
                x_log,
                ..Default::default()
            },
        ],
    };
    write_atomic(&out.join("track.png"), &render::render_png(&fig)?)?;
    let meta = json!({
        "provenance": Provenance::new("track", model),
        "param": key,
        "from": from,
        "to": to,
        "steps": steps,
        "tracks": tr.tracks.len(),
        "coupling_pair": tr.coupling_pair,
        "max_re_per_track": tr.tracks.iter().map(|t| (t.id, t.max_re())).collect::<Vec<_>>(),
        "files": ["track.csv", "track.png", "track.json", "index.html"],
    });
    write_json(&out.join("track.json"), &meta)?;
    let line = format!("{} modes tracked along {key} from {from} to {to} in {steps} steps", tr.tracks.len());
    crate::render::viewer::write_folder_page(out, &format!("mode tracking of {}", model.name), vec![line])?;
    set.commit()?;
    Ok(TrackRun { tracking: tr, meta })
}

fn top(shares: &[(String, f64)], n: usize) -> String {
    shares
        .iter()
        .take(n)
        .filter(|s| s.1 >= 0.05)
        .map(|(k, v)| format!("{k} {:.0}%", 100.0 * v))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The modes as a table: frequencies, damping, growth rate, the DOFs carrying the kinetic
/// energy and the springs holding the strain energy, the least-stable mode flagged.
pub fn modes_table(ma: &super::ModalAnalysis, summaries: &[super::ModeSummary]) -> Vec<String> {
    let least = ma.least_stable().lambda;
    let mut lines = vec![format!(
        "{:>3} {:>9} {:>9} {:>8} {:>11}  {:<44} strain energy",
        "#", "f_d [Hz]", "f_n [Hz]", "zeta", "Re [1/s]", "dominant DOFs (kinetic energy)"
    )];
    for (i, (m, s)) in ma.modes.iter().zip(summaries).enumerate() {
        let flag = if m.lambda == least {
            if m.is_unstable() {
                " <- unstable"
            } else {
                " <- least stable"
            }
        } else {
            ""
        };
        lines.push(format!(
            "{:>3} {:>9.3} {:>9.3} {:>8.4} {:>11.4}  {:<44} {}{}",
            i + 1,
            s.frequency_hz,
            s.natural_frequency_hz,
            s.damping_ratio,
            s.growth_rate_per_s,
            top(&s.dominant_dofs, 3),
            top(&s.strain_energy, 2),
            flag
        ));
    }
    lines
}
