//! `modes`, `boundary`, `frf` and `track`: the linear-analysis commands.

use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;
use serde_json::json;

use super::{BoundaryArgs, FrfArgs, InputError, ModesArgs, SideArg, TrackArgs};
use crate::io::{write_atomic, write_json, Cell, Csv, Provenance};
use crate::linear::frf::log_frequencies;
use crate::linear::{self, Boundary, BoundaryOptions, FrfConfig, Side};
use crate::render::{self, Figure, Marker, Panel, Series, BLUE, GREY, RED};

/// Default prominence for listing FRF peaks: small enough for the shoulder peak near 28 Hz
/// of the reference model (0.09 dB), large enough to skip numerical ripple.
const PEAK_PROMINENCE_DB: f64 = 0.05;

fn top(shares: &[(String, f64)], n: usize) -> String {
    shares
        .iter()
        .take(n)
        .filter(|s| s.1 >= 0.05)
        .map(|(k, v)| format!("{k} {:.0}%", 100.0 * v))
        .collect::<Vec<_>>()
        .join(", ")
}

pub(super) fn modes(a: ModesArgs) -> Result<()> {
    let model = a.model.load()?;
    let sys = model.system()?;
    let ma = linear::modes(&sys)?;
    let least = ma.least_stable().lambda;
    let summaries: Vec<_> = ma.modes.iter().map(|m| ma.summarize(&sys, m)).collect();
    if a.json {
        let out = json!({
            "provenance": Provenance::new("modes", &model),
            "static_contact_force_n": ma.linearised.contact_force_n,
            "max_growth_rate_per_s": ma.max_growth_rate(),
            "stable": ma.max_growth_rate() <= 0.0,
            "modes": summaries,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "{} ({}), mu = {}, static contact force {:.2} N",
        model.name,
        model.origin,
        model.params.get("mu"),
        ma.linearised.contact_force_n
    );
    println!(
        "{:>3} {:>9} {:>9} {:>8} {:>11}  {:<44} strain energy",
        "#", "f_d [Hz]", "f_n [Hz]", "zeta", "Re [1/s]", "dominant DOFs (kinetic energy)"
    );
    for (i, (m, s)) in ma.modes.iter().zip(&summaries).enumerate() {
        let flag = if m.lambda == least {
            if m.is_unstable() {
                " <- unstable"
            } else {
                " <- least stable"
            }
        } else {
            ""
        };
        println!(
            "{:>3} {:>9.3} {:>9.3} {:>8.4} {:>11.4}  {:<44} {}{}",
            i + 1,
            s.frequency_hz,
            s.natural_frequency_hz,
            s.damping_ratio,
            s.growth_rate_per_s,
            top(&s.dominant_dofs, 3),
            top(&s.strain_energy, 2),
            flag
        );
    }
    println!(
        "{}: Re(lambda)max = {:.4} 1/s",
        if ma.max_growth_rate() > 0.0 { "UNSTABLE" } else { "stable" },
        ma.max_growth_rate()
    );
    Ok(())
}

pub(super) fn boundary(a: BoundaryArgs) -> Result<()> {
    let model = a.model.load()?;
    if !(a.mu_max > 0.0 && a.mu_max <= 5.0) {
        return Err(InputError(format!("--mu-max {}: expected a number in (0, 5]", a.mu_max)).into());
    }
    if !(a.tol > 0.0 && a.tol < a.mu_max) {
        return Err(InputError(format!("--tol {}: expected a number in (0, mu-max)", a.tol)).into());
    }
    let sides: &[Side] = match a.side {
        SideArg::Kb => &[Side::Kb],
        SideArg::Kf => &[Side::Kf],
        SideArg::Both => &[Side::Kb, Side::Kf],
    };
    let opts = BoundaryOptions { mu_max: a.mu_max, tolerance: a.tol, ..Default::default() };
    #[derive(Serialize)]
    struct Row {
        side: Side,
        #[serde(flatten)]
        result: Boundary,
    }
    let rows: Vec<Row> = sides
        .iter()
        .map(|&side| Ok(Row { side, result: linear::boundary(&model, side, opts)? }))
        .collect::<Result<_>>()?;
    if a.json {
        let out = json!({ "provenance": Provenance::new("boundary", &model), "tolerance": a.tol, "sides": rows });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!("{} ({}), stability boundary along mu (tolerance {})", model.name, model.origin, a.tol);
    for r in &rows {
        let text = match &r.result {
            Boundary::Boundary { mu, frequency_hz, .. } => {
                format!("unstable beyond mu = {mu:.4} (flutter at {frequency_hz:.2} Hz)")
            }
            Boundary::StableTo { mu_max, max_growth_rate_per_s } => {
                format!("stable up to mu = {mu_max} (Re(lambda)max at most {max_growth_rate_per_s:.3} 1/s)")
            }
            Boundary::UnstableAtZero { growth_rate_per_s } => {
                format!("unstable already at mu = 0 (Re(lambda)max = {growth_rate_per_s:.3} 1/s)")
            }
        };
        println!("  {:<32} {}", r.side.label(), text);
    }
    Ok(())
}

fn out_dir(p: &Path) -> Result<()> {
    std::fs::create_dir_all(p).with_context(|| format!("cannot create output directory {}", p.display()))
}

pub(super) fn frf(a: FrfArgs) -> Result<()> {
    let model = a.model.load()?;
    if !(a.fmin > 0.0 && a.fmax > a.fmin) {
        return Err(InputError(format!("--fmin {} --fmax {}: expected 0 < fmin < fmax", a.fmin, a.fmax)).into());
    }
    if a.points < 16 {
        return Err(InputError(format!("--points {}: expected at least 16", a.points)).into());
    }
    let sys = model.system()?;
    let freqs = log_frequencies(a.fmin, a.fmax, a.points);
    let free = linear::frf(&sys, FrfConfig::Free, &freqs)?;
    let contact = linear::frf(&sys, FrfConfig::InContact, &freqs)?;
    let free_peaks = linear::find_peaks(&free, PEAK_PROMINENCE_DB);
    let contact_peaks = linear::find_peaks(&contact, PEAK_PROMINENCE_DB);

    out_dir(&a.out)?;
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
    csv.write(&a.out.join("frf.csv"))?;

    let series = |pts: &[linear::FrfPoint], label: &str, color| Series {
        label: Some(label.to_string()),
        points: pts.iter().map(|p| (p.frequency_hz, p.magnitude)).collect(),
        color,
        width: 2,
    };
    let markers = |peaks: &[linear::Peak]| {
        peaks
            .iter()
            .map(|p| Marker { x: p.frequency_hz, y: p.magnitude, text: format!(" {:.2} Hz", p.frequency_hz) })
            .collect()
    };
    let fig = Figure {
        title: format!("{}: vertical accelerance at the contact strip", model.name),
        width: 1000,
        height: 900,
        panels: vec![
            Panel {
                title: "free (no wire), excitation-test configuration".into(),
                x_label: "frequency [Hz]".into(),
                y_label: "|accelerance| [(m/s²)/N]".into(),
                x_log: true,
                y_log: true,
                series: vec![series(&free, "free", BLUE)],
                markers: markers(&free_peaks),
                ..Default::default()
            },
            Panel {
                title: format!("in contact and sliding (mu = {})", model.params.get("mu")),
                x_label: "frequency [Hz]".into(),
                y_label: "|accelerance| [(m/s²)/N]".into(),
                x_log: true,
                y_log: true,
                series: vec![series(&contact, "in contact", RED)],
                markers: markers(&contact_peaks),
                ..Default::default()
            },
        ],
    };
    write_atomic(&a.out.join("frf.png"), &render::render_png(&fig)?)?;
    let meta = json!({
        "provenance": Provenance::new("frf", &model),
        "output": "vertical accelerance at the contact point for a vertical force there, (m/s^2)/N",
        "peak_prominence_db": PEAK_PROMINENCE_DB,
        "free_peaks": free_peaks,
        "contact_peaks": contact_peaks,
        "files": ["frf.csv", "frf.png"],
    });
    write_json(&a.out.join("frf.json"), &meta)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&meta)?);
    } else {
        let list =
            |p: &[linear::Peak]| p.iter().map(|p| format!("{:.2}", p.frequency_hz)).collect::<Vec<_>>().join(", ");
        println!("{}: FRF peaks [Hz]", model.name);
        println!("  free:       {}", list(&free_peaks));
        println!("  in contact: {}", list(&contact_peaks));
        println!("wrote {}/frf.csv, frf.png, frf.json", a.out.display());
    }
    Ok(())
}

pub(super) fn track(a: TrackArgs) -> Result<()> {
    let model = a.model.load()?;
    let pi = a.path.resolve(&model)?;
    let key = model.params.spec(pi).key;
    if a.steps == 0 || a.steps > 100_000 {
        return Err(InputError(format!("--steps {}: expected 1..=100000", a.steps)).into());
    }
    let tr = linear::track(&model, key, a.path.from, a.path.to, a.steps)?;
    out_dir(&a.out)?;
    let (pa, pb) = tr.coupling_pair.map_or((None, None), |(x, y)| (Some(x), Some(y)));
    let mut csv = Csv::new(&[key, "track", "re_per_s", "im_rad_per_s", "frequency_hz", "mac_to_previous", "coupling"]);
    let mut rows: Vec<(usize, usize, &linear::TrackPoint)> =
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
    csv.write(&a.out.join("track.csv"))?;

    let shown = |t: &linear::Track| t.points.iter().any(|p| p.im / std::f64::consts::TAU <= a.plot_fmax);
    let mut re_series = Vec::new();
    let mut im_series = Vec::new();
    // Grey first, the pair last so it draws on top.
    let mut order: Vec<&linear::Track> = tr.tracks.iter().filter(|t| shown(t)).collect();
    order.sort_by_key(|t| (Some(t.id) == pa || Some(t.id) == pb, t.id));
    for t in order {
        let (color, width, label) = if Some(t.id) == pa {
            (RED, 3, Some(format!("Mode {} (destabilised)", t.id)))
        } else if Some(t.id) == pb {
            (BLUE, 3, Some(format!("Mode {} (coupling partner)", t.id)))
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
    let unit = model.params.spec(pi).unit;
    let x_label = if unit == "-" { key.to_string() } else { format!("{key} [{unit}]") };
    let fig = Figure {
        title: format!("{}: eigenvalues along {key}", model.name),
        width: 1000,
        height: 900,
        panels: vec![
            Panel {
                title: "real part (growth rate)".into(),
                x_label: x_label.clone(),
                y_label: "Re(λ) [1/s]".into(),
                series: re_series,
                hline: Some(0.0),
                ..Default::default()
            },
            Panel {
                title: format!("imaginary part / 2π (modes up to {} Hz)", a.plot_fmax),
                x_label,
                y_label: "Im(λ)/2π [Hz]".into(),
                series: im_series,
                y_range: Some((0.0, a.plot_fmax)),
                ..Default::default()
            },
        ],
    };
    write_atomic(&a.out.join("track.png"), &render::render_png(&fig)?)?;
    let meta = json!({
        "provenance": Provenance::new("track", &model),
        "param": key,
        "from": a.path.from,
        "to": a.path.to,
        "steps": a.steps,
        "tracks": tr.tracks.len(),
        "coupling_pair": tr.coupling_pair,
        "max_re_per_track": tr.tracks.iter().map(|t| (t.id, t.max_re())).collect::<Vec<_>>(),
        "files": ["track.csv", "track.png"],
    });
    write_json(&a.out.join("track.json"), &meta)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&meta)?);
    } else {
        println!(
            "{}: {} modes tracked along {key} from {} to {} ({} steps)",
            model.name,
            tr.tracks.len(),
            a.path.from,
            a.path.to,
            a.steps
        );
        if let Some((x, y)) = tr.coupling_pair {
            let tx = &tr.tracks[x];
            println!("  coupling pair: mode {x} (max Re {:.3} 1/s) with mode {y}", tx.max_re());
        }
        println!("wrote {}/track.csv, track.png, track.json", a.out.display());
    }
    Ok(())
}
