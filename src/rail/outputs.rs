//! The `rail` output set: one run with its history (`rail.csv`), spectrum (`spectrum.csv`),
//! figures (`rail.png`, `spectrum.png`) and statistics (`rail.json`), and the statistics as a
//! printed table.

use std::path::Path;

use anyhow::Result;
use serde_json::json;

use super::kernel::RailSetup;
use super::stats::{ContactStats, SpanTrend, FILTER_HZ};
use super::{run, RailModel};
use crate::error::InputError;
use crate::io::{write_atomic, write_json, Cell, Csv};
use crate::precision::Precision;
use crate::render::{self, Figure, Panel, Series, Span, Ticks, BLUE, GREY, PALETTE, RED};

/// The statistics as the report prints them.
pub fn table(s: &ContactStats) -> String {
    if s.non_finite {
        return "  NON-FINITE: the run blew up (NaN/inf, f_c > 1e9 N or a displacement beyond 1 m); no statistic is valid\n".into();
    }
    let row = |name: &str, v: [f64; 2]| format!("  {name:<26} {:>10.2} {:>10.2}\n", v[0], v[1]);
    let (r, f) = (&s.raw, &s.filtered);
    let mut t = format!("  {:<26} {:>10} {:>10}\n", "contact force [N]", "raw", format!("{FILTER_HZ:.0} Hz"));
    t += &row("mean", [r.mean_n, f.mean_n]);
    t += &row("standard deviation", [r.std_n, f.std_n]);
    t += &row("statistical max (m+3s)", [r.stat_max_n, f.stat_max_n]);
    t += &row("statistical min (m-3s)", [r.stat_min_n, f.stat_min_n]);
    t += &row("actual max", [r.max_n, f.max_n]);
    t += &row("actual min", [r.min_n, f.min_n]);
    t += &format!("  {:<26} {:>10.2} %\n", "contact loss", s.contact_loss_pct);
    if s.uplift_at_support_m.is_finite() {
        t += &format!("  {:<26} {:>10.3} mm\n", "uplift at supports (max)", s.uplift_at_support_m * 1e3);
    } else {
        t += &format!("  {:<26} {:>10}\n", "uplift at supports (max)", "n/a (no support in the window)");
    }
    t += &format!("  {:<26} {:>10.3} mm\n", "rail uplift at contact", s.uplift_at_contact_m * 1e3);
    t
}

/// A rail run written to disk.
pub struct RailRun {
    pub stats: ContactStats,
    pub setup: RailSetup,
    pub wall_s: f64,
    pub meta: serde_json::Value,
    /// How far the causal 20 Hz force (the statistics') trails the zero-phase one, m.
    pub filter_lag_m: f64,
    /// Per-span peaks of the rail uplift at the contact and of the filtered force over the window.
    pub trends: Vec<SpanTrend>,
    /// What the statistics cannot be read without (a window that is not stationary), one line each.
    pub warnings: Vec<String>,
}

/// What the figure and the report say the statistics are computed on.
pub fn filter_note(lag_m: f64, speed: f64) -> String {
    format!(
        "statistics on the causal {FILTER_HZ:.0} Hz low-pass (4th-order Butterworth run with the integration, as a measuring chain's filter runs): it trails the force by {lag_m:.2} m at {speed:.1} m/s; the zero-phase trace (the same filter forward and backward) has no lag and is drawn for reading only"
    )
}

/// Run `model` once at step `dt` in `precision` on the CPU, recording every sample, and write
/// the output set into `out`.
pub fn write_run(model: &RailModel, dt: f64, precision: Precision, out: &Path) -> Result<RailRun> {
    let setup = RailSetup::new(model, dt).map_err(|e| InputError(format!("{}: {e}", model.origin)))?;
    let t0 = std::time::Instant::now();
    let (stats, samples) = run::with_history(&setup, precision);
    let wall = t0.elapsed().as_secs_f64();
    let spectrum = run::spectrum(&samples, setup.window, setup.dt, 100.0);

    let set = crate::io::OutputSet::begin(out)?;
    let out = set.dir();
    // Row by row to disk: a slow run over a long section has millions of samples.
    let mut csv = crate::io::CsvFile::create(
        &out.join("rail.csv"),
        &[
            "t_s",
            "x_m",
            "contact_force_n",
            "contact_force_20hz_n",
            "pantograph_displacement_mm",
            "rail_displacement_mm",
            "in_window",
        ],
    )?;
    for (k, s) in samples.iter().enumerate() {
        let inside = (setup.window.0..=setup.window.1).contains(&(k as u64));
        csv.row(&[
            Cell::F(s.t),
            Cell::F(s.x),
            Cell::F(s.f_c),
            Cell::F(s.f_filtered),
            Cell::F(s.z_panto * 1e3),
            Cell::F(s.w_rail * 1e3),
            Cell::I(inside as i64),
        ])?;
    }
    csv.finish()?;
    let mut spec_csv = Csv::new(&["frequency_hz", "amplitude_n"]);
    for (f, v) in &spectrum {
        spec_csv.row(&[Cell::F(*f), Cell::F(*v)]);
    }
    spec_csv.write(&out.join("spectrum.csv"))?;

    let (x0, x1) = model.window_m();
    let g = model.geometry();
    let xs: Vec<f64> = samples.iter().map(|s| s.x).collect();
    let raw: Vec<f64> = samples.iter().map(|s| s.f_c).collect();
    let causal: Vec<f64> = samples.iter().map(|s| s.f_filtered).collect();
    let zero_phase = crate::signal::filtfilt(&super::stats::butterworth4(FILTER_HZ, 1.0 / setup.dt), &raw);
    // The lag over the window: up to a fifth of a second (a 4th-order Butterworth at 20 Hz
    // delays by about 21 ms).
    let (wa, wb) = (setup.window.0 as usize, (setup.window.1 as usize).min(samples.len().saturating_sub(1)));
    let lag = if wb > wa {
        crate::signal::lag_samples(&zero_phase[wa..=wb], &causal[wa..=wb], (0.2 / setup.dt) as usize)
    } else {
        0
    };
    let filter_lag_m = lag as f64 * setup.dt * model.speed();
    let uplift: Vec<f64> = samples.iter().map(|s| s.w_rail * 1e3).collect();
    let force_name = format!("contact force ({FILTER_HZ:.0} Hz causal)");
    let trends: Vec<SpanTrend> = [
        SpanTrend::of(("rail uplift at the contact", "mm"), &xs, &uplift, (x0, x1), g.span_m),
        SpanTrend::of((&force_name, "N"), &xs, &causal, (x0, x1), g.span_m),
    ]
    .into_iter()
    .flatten()
    .collect();
    let warnings: Vec<String> = if stats.non_finite {
        Vec::new()
    } else {
        trends.iter().filter(|t| !t.stationary).map(|t| t.warning(g.span_m)).collect()
    };
    let pts = |v: &[f64]| -> Vec<(f64, f64)> { xs.iter().copied().zip(v.iter().copied()).collect() };
    let series = |label: &str, points, color, width| Series { label: Some(label.into()), points, color, width };
    let window_span = || Span {
        label: Some(format!("statistics window {x0:.0}-{x1:.0} m")),
        x: (x0, x1),
        color: plotters::style::RGBColor(226, 234, 246),
    };
    // Discrete supports sit at j s inside the section (both ends pinned); a Winkler rail's span marks.
    let ticks = || Ticks {
        label: match model.support {
            super::SupportKind::Discrete => format!("support (every {} m)", g.span_m),
            super::SupportKind::Winkler => format!("span mark (every {} m)", g.span_m),
        },
        x: (0..=g.n_spans).map(|j| j as f64 * g.span_m).collect(),
        color: plotters::style::RGBColor(60, 60, 60),
    };
    let title =
        format!("{} at {:.1} m/s ({} supports, span {} m)", model.name, model.speed(), model.support.key(), g.span_m);
    let mut notes = vec![format!(
        "statistics: causal {FILTER_HZ:.0} Hz low-pass (4th-order Butterworth, as a measuring chain runs it), {filter_lag_m:.2} m behind the force; zero-phase: the same filter forward and backward"
    )];
    let moving: Vec<String> = trends.iter().filter(|t| !t.stationary).map(SpanTrend::short).collect();
    if !moving.is_empty() && !stats.non_finite {
        notes.push(format!(
            "warning: window not stationary, per-span peaks first to last: {} (first vs last third)",
            moving.join(", ")
        ));
    }
    let fig = Figure {
        title,
        width: 1200,
        height: 900,
        panels: vec![
            Panel {
                title: format!(
                    "contact force: mean {:.1} N, std {:.1} N ({FILTER_HZ:.0} Hz: {:.1} N), loss {:.1} % over the window",
                    stats.raw.mean_n, stats.raw.std_n, stats.filtered.std_n, stats.contact_loss_pct
                ),
                notes,
                x_label: "position x [m]".into(),
                y_label: "contact force f_c [N]".into(),
                spans: vec![window_span()],
                ticks: Some(ticks()),
                series: vec![
                    series("raw", pts(&raw), GREY, 3),
                    series(&format!("{FILTER_HZ:.0} Hz causal (statistics), lags {filter_lag_m:.2} m"), pts(&causal), RED, 2),
                    series(&format!("{FILTER_HZ:.0} Hz zero-phase (no lag)"), pts(&zero_phase), PALETTE[0], 1),
                ],
                hline: Some(0.0),
                ..Default::default()
            },
            Panel {
                title: "displacements at the contact point (from the static state on the undeflected rail)".into(),
                x_label: "position x [m]".into(),
                y_label: "displacement [mm]".into(),
                spans: vec![window_span()],
                ticks: Some(ticks()),
                series: vec![
                    series("pantograph", samples.iter().map(|s| (s.x, s.z_panto * 1e3)).collect(), BLUE, 2),
                    series("rail", pts(&uplift), RED, 1),
                ],
                ..Default::default()
            },
        ],
    };
    write_atomic(&out.join("rail.png"), &render::render_png(&fig)?)?;
    let spec_fig = Figure {
        title: format!("{}: contact-force spectrum over the window ({:.1} m/s)", model.name, model.speed()),
        width: 1000,
        height: 500,
        panels: vec![Panel {
            title: format!("span passing frequency V/s = {:.2} Hz", model.speed() / g.span_m),
            x_label: "frequency [Hz]".into(),
            y_label: "amplitude [N]".into(),
            series: vec![series("|F(f)| (Hann window)", spectrum.clone(), BLUE, 2)],
            ..Default::default()
        }],
    };
    write_atomic(&out.join("spectrum.png"), &render::render_png(&spec_fig)?)?;

    let meta = json!({
        "pantoscope_version": crate::VERSION,
        "command": "rail",
        "preset": model.origin,
        "model": model.name,
        "parameters": model.params_json(),
        "backend": "cpu",
        "precision": precision.label(),
        "dt_s": setup.dt,
        "steps": setup.steps,
        "n_modes": setup.n_modes(),
        "highest_mode_hz": setup.beam.omega2.last().map_or(0.0, |w2| w2.sqrt()) / (2.0 * std::f64::consts::PI),
        "window_m": [x0, x1],
        "static_force_n": setup.f_static,
        "statistics": stats,
        "statistics_filter": {
            "kind": "causal 4th-order Butterworth low-pass, run with the integration",
            "cutoff_hz": FILTER_HZ,
            "lag_m": filter_lag_m,
            "figure_also_draws": "the same filter forward and backward (zero phase), for reading only",
        },
        "stationarity": {
            "test": format!("per-span peaks over the window's whole spans: mean of the first third against the last third; not stationary where they differ by more than {:.0} % of the larger and by more than {} standard errors (scatter within the thirds)", super::stats::TREND_CHANGE * 100.0, super::stats::TREND_SIGMAS),
            "quantities": trends,
        },
        "warnings": warnings,
        "wall_s": wall,
        "compute_ms_per_simulated_s": wall / setup.t_end() * 1e3,
    });
    write_json(&out.join("rail.json"), &meta)?;
    let lines = vec![
        format!(
            "preset {} ({}), {} modes, dt {:.2e} s, {} steps",
            model.origin,
            model.name,
            setup.n_modes(),
            setup.dt,
            setup.steps
        ),
        format!("computed in {wall:.2} s on the CPU in {}", precision.label()),
        filter_note(filter_lag_m, model.speed()),
    ];
    let lines: Vec<String> = lines.into_iter().chain(warnings.iter().map(|w| format!("warning: {w}"))).collect();
    crate::render::viewer::write_folder_page(out, &format!("rail run: {}", model.name), lines)?;
    set.commit()?;
    Ok(RailRun { stats, setup, wall_s: wall, meta, filter_lag_m, trends, warnings })
}

/// What one rail run of `model` will take: its samples in memory and the expected time, at
/// the rate per step of the same model measured now on a shorter run (the same section and
/// modes at a higher speed: a step costs the same at any speed).
pub fn plan(model: &RailModel, dt: f64, precision: Precision) -> Result<crate::resources::Plan> {
    use crate::resources::{Estimate, Plan, RAIL_SAMPLE_BYTES};
    let setup = RailSetup::new(model, dt).map_err(|e| InputError(format!("{}: {e}", model.origin)))?;
    let steps = setup.steps as f64;
    const PROBE_STEPS: f64 = 20_000.0;
    // As fast as keeps a valid statistics window (halving the speed-up until the setup takes
    // it); at worst the run itself.
    let mut factor = (steps / PROBE_STEPS).max(1.0);
    let probe_setup = loop {
        let mut probe = model.clone();
        let fast =
            factor > 1.0 && probe.apply_overrides(&[format!("speed_m_per_s={}", model.speed() * factor)]).is_ok();
        match RailSetup::new(if fast { &probe } else { model }, dt) {
            Ok(s) => break s,
            Err(_) if fast => factor /= 2.0,
            Err(e) => return Err(InputError(format!("{}: {e}", model.origin)).into()),
        }
    };
    let t0 = std::time::Instant::now();
    let _ = run::with_history(&probe_setup, precision);
    let steps_per_s = probe_setup.steps as f64 / t0.elapsed().as_secs_f64().max(1e-9);
    Ok(Plan {
        estimate: Estimate {
            what: format!("rail run, {steps} samples recorded"),
            bytes: steps * RAIL_SAMPLE_BYTES,
            variant_steps: steps,
        },
        seconds: steps / steps_per_s,
        basis: format!(
            "{} steps at {} steps/s ({}), measured on this model just now",
            crate::io::sig4(steps),
            crate::io::sig4(steps_per_s),
            precision.label()
        ),
    })
}
