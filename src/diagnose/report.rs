//! The replay and diagnosis output sets: markdown reports, JSON, before/after figures, the
//! extended preset and an atlas spec over it. `pantoscope replay` and `pantoscope diagnose`
//! call [`write_replay_report`] and [`write_diagnosis`].

use crate::render::file_name;
use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use serde_json::json;

use super::dataset::{self, Dataset};
use super::diagnosis::{self, Diagnosis, Fitted, FittedParam, Options};
use super::objective::Objective;
use super::{effects, replay};
use crate::io::{write_atomic, write_json};
use crate::model::{preset, Model};
use crate::render::{self, frf_panel, Figure, Panel, Series, BLUE, RED};

/// Every experiment of a dataset replayed with one model.
pub struct Replays {
    pub frfs: Vec<replay::FrfReplay>,
    pub camps: Vec<replay::CampaignReplay>,
    pub hists: Vec<replay::HistoryReplay>,
    /// The model's vibration at the observed-unstable campaign points.
    pub cycles: Option<super::cycles::CycleCheck>,
}

pub fn replay_all(ds: &dataset::Dataset, model: &crate::model::Model) -> Result<Replays> {
    let frfs = ds.frfs.iter().map(|f| replay::replay_frf(model, f, ds.noise.frf_db)).collect::<Result<Vec<_>, _>>()?;
    let camps = ds.campaigns.iter().map(|c| replay::replay_campaign(model, c)).collect::<Result<Vec<_>, _>>()?;
    let hists: Vec<replay::HistoryReplay> = ds
        .histories
        .iter()
        .map(|h| replay::replay_history(model, h, ds.noise.force_n))
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .flatten()
        .collect();
    let sigma_hz = super::objective::Sigmas::of(ds).frequency_hz;
    let cycles = super::cycles::check(ds, model, &[], sigma_hz)?;
    Ok(Replays { frfs, camps, hists, cycles })
}

/// Axis ranges the figures of several replays share (a diagnosis' before and after), so that
/// they read on one scale: per FRF, the magnitude and the residual panel's dB range.
#[derive(Debug, Clone, Default)]
pub struct ReplayScales {
    pub magnitude: Vec<Option<(f64, f64)>>,
    pub residual_db: Vec<Option<(f64, f64)>>,
}

/// Half-width of the band drawn around the measured FRF, in standard deviations of its noise.
pub const FRF_BAND_SIGMAS: f64 = 2.0;

impl ReplayScales {
    /// The ranges that hold every replay's curves and noise bands, 5 % clear of the frame.
    pub fn shared(sets: &[&Replays]) -> ReplayScales {
        let n = sets.iter().map(|r| r.frfs.len()).max().unwrap_or(0);
        let frfs = |i: usize| sets.iter().filter_map(move |r| r.frfs.get(i));
        let band = |f: &replay::FrfReplay| 10f64.powf(FRF_BAND_SIGMAS * f.noise_db.unwrap_or(0.0) / 20.0);
        let residual_db = (0..n)
            .map(|i| {
                let m = frfs(i)
                    .flat_map(|f| {
                        let b = FRF_BAND_SIGMAS * f.noise_db.unwrap_or(0.0);
                        f.points.iter().map(move |p| p.3.abs().max(b))
                    })
                    .fold(0.0, f64::max);
                (m > 0.0).then_some((-1.08 * m, 1.08 * m))
            })
            .collect();
        let magnitude = (0..n)
            .map(|i| {
                let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                for f in frfs(i) {
                    for p in &f.points {
                        for v in [p.1 / band(f), p.1 * band(f), p.2] {
                            if v > 0.0 && v.is_finite() {
                                lo = lo.min(v.log10());
                                hi = hi.max(v.log10());
                            }
                        }
                    }
                }
                let pad = 0.05 * (hi - lo).max(0.1);
                (hi > lo).then(|| (10f64.powf(lo - pad), 10f64.powf(hi + pad)))
            })
            .collect();
        ReplayScales { magnitude, residual_db }
    }
}

pub fn replay_json(r: &Replays) -> serde_json::Value {
    json!({
        "frf": r.frfs,
        "campaigns": r.camps,
        "vibration_frequency": r.cycles,
        "histories": r.hists.iter().map(|h| json!({"file": h.file, "mu": h.mu, "mu_source": h.mu_source, "measured": h.measured, "model": h.model})).collect::<Vec<_>>(),
    })
}

/// `pantoscope replay`: every experiment of `ds` replayed with `model`; `report.md`,
/// `replay.json` and the figures in `out`. Returns the markdown and the JSON.
pub fn write_replay_report(ds: &Dataset, model: &Model, out: &Path) -> Result<(String, serde_json::Value)> {
    let r = replay_all(ds, model)?;
    let set = crate::io::OutputSet::begin(out)?;
    let out = set.dir();
    let mut md = format!(
        "# Replay of dataset `{}` with `{}` ({})\n\npantoscope {}\n\n",
        ds.name,
        model.name,
        model.origin,
        crate::VERSION
    );
    md += &write_replay(model, &r, out, "", &ReplayScales::default())?;
    let mut meta = json!({
        "pantoscope_version": crate::VERSION,
        "command": "replay",
        "dataset": ds.name,
        "model": model.name,
        "preset": model.origin,
        "parameters": model.params.iter().collect::<Vec<_>>(),
    });
    if let (Some(m), serde_json::Value::Object(r)) = (meta.as_object_mut(), replay_json(&r)) {
        m.extend(r);
    }
    write_json(&out.join("replay.json"), &meta)?;
    write_atomic(&out.join("report.md"), md.as_bytes())?;
    let title = format!("replay of {} with {}", ds.name, model.name);
    crate::render::viewer::write_folder_page(out, &title, vec![format!("model {} ({})", model.name, model.origin)])?;
    set.commit()?;
    Ok((md, meta))
}

/// The replay's markdown sections and figures (`{prefix}frf-N.png`, `{prefix}campaign-N.png`,
/// `{prefix}history-N.png` in `out`).
/// `scales`: axis ranges shared with other replays' figures (empty: each figure its own).
pub fn write_replay(
    model: &crate::model::Model,
    r: &Replays,
    out: &std::path::Path,
    prefix: &str,
    scales: &ReplayScales,
) -> Result<String> {
    let (frfs, camps, hists) = (&r.frfs, &r.camps, &r.hists);
    let mut md = String::new();
    for (i, r) in hists.iter().enumerate() {
        let row = |name: &str, f: &replay::HistoryFeatures| {
            format!(
                "| {name} | {:.3} | {:.2} | {:.1} | {:.3} |\n",
                f.contact_loss_fraction, f.frequency_hz, f.force_std_n, f.first_loss_s
            )
        };
        md += &format!(
            "## Time history {} (`{}`)\n\nmodel run at mu = {:.4}, {}\n\n| | contact loss (last third) | frequency Hz | force std N | first loss s |\n|---|---|---|---|---|\n{}{}\n",
            i,
            r.file,
            r.mu,
            r.mu_source,
            row("measured", &r.measured),
            row(&model.name, &r.model)
        );
        let fig = Figure {
            title: format!(
                "{}: contact force, measured vs {} at mu = {:.3} (last second)",
                file_name(&r.file),
                model.name,
                r.mu
            ),
            width: 1000,
            height: 450,
            panels: vec![Panel {
                title: format!(
                    "contact loss {:.3} measured, {:.3} model",
                    r.measured.contact_loss_fraction, r.model.contact_loss_fraction
                ),
                x_label: "time [s]".into(),
                y_label: "contact force [N]".into(),
                series: vec![
                    Series {
                        label: Some("measured".into()),
                        points: r.overlay.iter().map(|p| (p.0, p.1)).collect(),
                        color: BLUE,
                        width: 1,
                    },
                    Series {
                        label: Some(model.name.clone()),
                        points: r.overlay.iter().map(|p| (p.0, p.2)).collect(),
                        color: RED,
                        width: 1,
                    },
                ],
                hline: Some(0.0),
                ..Default::default()
            }],
        };
        write_atomic(&out.join(format!("{prefix}history-{i}.png")), &render::render_png(&fig)?)?;
    }
    for (i, r) in frfs.iter().enumerate() {
        md += &format!("## FRF {} (`{}`)\n\nresidual {:.2} dB rms, {:.2} dB at worst\n\n| measured Hz | model Hz | verdict |\n|---|---|---|\n", i, r.file, r.rms_db, r.max_abs_db);
        for p in &r.peaks {
            let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.2}"));
            md += &format!("| {} | {} | {} |\n", f(p.measured_hz), f(p.model_hz), p.verdict);
        }
        md += "\n";
        // The measured data with the band their stated noise gives; where the dataset states
        // none, the figure says so rather than drawing one.
        let (bands, residual_band, notes) = match r.noise_db.filter(|s| *s > 0.0) {
            Some(sigma) => {
                let k = 10f64.powf(FRF_BAND_SIGMAS * sigma / 20.0);
                let half = FRF_BAND_SIGMAS * sigma;
                (
                    vec![render::Fill {
                        label: Some(format!(
                            "measured ± {FRF_BAND_SIGMAS:.0}σ (σ = {} dB, dataset noise)",
                            crate::io::sig4(sigma)
                        )),
                        points: r.points.iter().map(|p| (p.0, p.1 / k, p.1 * k)).collect(),
                        color: plotters::style::RGBColor(190, 208, 240),
                    }],
                    vec![render::Fill {
                        label: Some(format!("± {FRF_BAND_SIGMAS:.0}σ measurement noise")),
                        points: r.points.iter().map(|p| (p.0, -half, half)).collect(),
                        color: plotters::style::RGBColor(190, 208, 240),
                    }],
                    Vec::new(),
                )
            }
            None => (
                Vec::new(),
                Vec::new(),
                vec![
                    "measured: the dataset states no uncertainty ([noise] frf_db in dataset.toml), so no band is drawn"
                        .to_string(),
                ],
            ),
        };
        let mut magnitude = frf_panel(
            "magnitude".into(),
            r.quantity.axis_label(),
            vec![
                (Some(model.name.clone()), r.points.iter().map(|p| (p.0, p.2)).collect(), RED),
                (Some("measured".into()), r.points.iter().map(|p| (p.0, p.1)).collect(), BLUE),
            ],
            Vec::new(),
        );
        // The model wide and under, the measured narrow on top: where they agree the model
        // shows as a red edge around the measured line instead of hiding it (or being hidden).
        magnitude.series[0].width = 4;
        magnitude.fills = bands;
        magnitude.notes = notes;
        magnitude.y_range = scales.magnitude.get(i).copied().flatten();
        let fig = Figure {
            title: format!("{}: measured FRF vs {} (residual {:.2} dB rms)", file_name(&r.file), model.name, r.rms_db),
            width: 1000,
            height: 700,
            panels: vec![
                magnitude,
                Panel {
                    title: "residual: measured / model".into(),
                    x_label: "frequency [Hz]".into(),
                    y_label: "measured / model [dB]".into(),
                    x_log: true,
                    series: vec![Series {
                        label: None,
                        points: r.points.iter().map(|p| (p.0, p.3)).collect(),
                        color: BLUE,
                        width: 2,
                    }],
                    fills: residual_band,
                    y_range: scales.residual_db.get(i).copied().flatten(),
                    hline: Some(0.0),
                    ..Default::default()
                },
            ],
        };
        write_atomic(&out.join(format!("{prefix}frf-{i}.png")), &render::render_png(&fig)?)?;
    }
    for (i, c) in camps.iter().enumerate() {
        let f = |v: Option<f64>| v.map_or("none".to_string(), |x| format!("{x:.3}"));
        md += &format!(
            "## Stability campaign {} (`{}`)\n\n{} of {} points misclassified\n\n| conditions | KB onset observed | model KB boundary | offset (model - observed) |\n|---|---|---|---|\n",
            i, c.file, c.misclassified, c.points.len()
        );
        for g in &c.conditions {
            let cond = replay::conditions_label(&g.conditions);
            let cond = if cond.is_empty() { "as the preset".to_string() } else { cond };
            md +=
                &format!("| {cond} | {} | {} | {} |\n", f(g.observed_kb_onset), f(g.model_kb_boundary), f(g.kb_offset));
        }
        md += "\n";
        // The model's growth rate along mu, one curve per set of conditions, and the points on it
        // in the curve's colour: filled observed unstable, open observed stable, ringed where the
        // model disagrees. Conditions that leave the curve unchanged draw it once, named for all.
        let mut curves: Vec<Series> = Vec::new();
        let mut colour_of = Vec::new();
        for (j, g) in c.conditions.iter().enumerate() {
            let at = replay::with_conditions(model, &g.conditions)?;
            let points: Vec<(f64, f64)> = (0..=104)
                .map(|k| -1.3 + 2.6 * k as f64 / 104.0)
                .filter_map(|mu| Some((mu, crate::linear::boundary::growth_at(&at, mu).ok()?)))
                .collect();
            let cond: Vec<String> = g
                .conditions
                .iter()
                .map(|(k, v)| format!("{} = {}", crate::model::params::symbol(k), crate::io::sig4(*v)))
                .collect();
            let cond = if cond.is_empty() { "as the preset".to_string() } else { cond.join(", ") };
            // Coinciding: apart by less than a pixel's worth (0.2 % of the curve's span) everywhere.
            let span = points.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max)
                - points.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
            let same = curves.iter().position(|s| {
                s.points.len() == points.len()
                    && s.points.iter().zip(&points).all(|(a, b)| (a.1 - b.1).abs() <= 2e-3 * span.max(1e-12))
            });
            match same {
                Some(k) => {
                    let l = curves[k].label.take().unwrap_or_default();
                    curves[k].label = Some(format!("{l}; {cond} (same curve)"));
                    colour_of.push(curves[k].color);
                }
                None => {
                    let color = render::PALETTE[j % render::PALETTE.len()];
                    curves.push(Series { label: Some(format!("{}, {cond}", model.name)), points, color, width: 2 });
                    colour_of.push(color);
                }
            }
        }
        let dot = |keep: &dyn Fn(&replay::PointReplay) -> bool, style, label: &str| -> Vec<render::Dots> {
            (0..c.conditions.len())
                .map(|j| render::Dots {
                    label: Some(label.to_string()),
                    points: c
                        .points
                        .iter()
                        .filter(|p| p.condition == j && keep(p))
                        .map(|p| (p.mu, p.growth_rate_per_s))
                        .collect(),
                    color: colour_of[j],
                    style,
                })
                .filter(|d| !d.points.is_empty())
                .collect()
        };
        let mut dots = dot(&|p| p.observed_unstable, render::DotStyle::Filled, "observed unstable");
        dots.extend(dot(&|p| !p.observed_unstable, render::DotStyle::Open, "observed stable"));
        let wrong: Vec<(f64, f64)> = c
            .points
            .iter()
            .filter(|p| p.observed_unstable != p.predicted_unstable)
            .map(|p| (p.mu, p.growth_rate_per_s))
            .collect();
        if !wrong.is_empty() {
            dots.push(render::Dots {
                label: Some("misclassified by the model".into()),
                points: wrong,
                color: plotters::style::BLACK,
                style: render::DotStyle::Ring,
            });
        }
        // Only the first of a style carries the legend entry; its colour is the first condition's.
        let mut seen = Vec::new();
        for d in &mut dots {
            if let Some(l) = d.label.clone() {
                if seen.contains(&l) {
                    d.label = None;
                } else {
                    seen.push(l);
                }
            }
        }
        let fig = Figure {
            title: format!(
                "{}: campaign points on {}'s growth rate ({} misclassified)",
                file_name(&c.file),
                model.name,
                c.misclassified
            ),
            width: 1000,
            height: 500,
            panels: vec![Panel {
                title: "campaign points on the curve of their conditions".into(),
                x_label: "μ [-] (signed: KB < 0 < KF)".into(),
                y_label: "model Re(λ)max [1/s]".into(),
                series: curves,
                dots,
                hline: Some(0.0),
                ..Default::default()
            }],
        };
        write_atomic(&out.join(format!("{prefix}campaign-{i}.png")), &render::render_png(&fig)?)?;
    }
    if let Some(c) = &r.cycles {
        md += &format!(
            "## Vibration frequency at the unstable campaign points\n\n{} (frequency sigma {} Hz). The model is run \
             {} s from a kick of its least-stable mode at each point (just past its own boundary where it is \
             stable at the point's friction); a collisional cycle's frequency is its contact force's spectral peak \
             over the last third.\n\n| campaign | line | mu | model mu | observed Hz | onset Hz | developed cycle Hz \
             | contact loss |\n|---|---|---|---|---|---|---|---|\n",
            c.sentence(),
            c.sigma_hz,
            super::cycles::CYCLE_RUN_S
        );
        for p in &c.points {
            let cycle = if p.failed {
                "run failed".to_string()
            } else if p.cycle_hz.is_finite() {
                format!("{:.2}", p.cycle_hz)
            } else {
                "no vibration".to_string()
            };
            md += &format!(
                "| `{}` | {} | {:.3} | {:.3} | {:.2} | {:.2} | {cycle} | {:.3} |\n",
                file_name(&p.file),
                p.line,
                p.mu,
                p.model_mu,
                p.observed_hz,
                p.onset_hz,
                p.contact_loss_fraction
            );
        }
        md += "\n";
    }
    Ok(md)
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.filter(|x| x.is_finite()).map_or("-".into(), |x| format!("{x:.digits$}"))
}

/// A value to 5 significant digits, plain where that reads well.
fn sig(v: f64) -> String {
    if v == 0.0 || (1e-2..1e5).contains(&v.abs()) {
        let digits = (4 - v.abs().log10().floor().max(0.0) as i32).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.4e}")
    }
}

/// A data file's name as the report shows it (the folder is in the header).
fn short(file: &str) -> String {
    std::path::Path::new(file).file_name().map_or(file.to_string(), |n| n.to_string_lossy().into_owned())
}

fn peaks_of(r: &crate::diagnose::replay::FrfReplay, verdict: &str) -> usize {
    r.peaks.iter().filter(|p| p.verdict == verdict).count()
}

/// Gain per experiment: (experiment, measure, before, after) rows, and the same as JSON.
fn gains(before: &Replays, after: &Replays) -> (Vec<[String; 4]>, serde_json::Value) {
    let mut rows = Vec::new();
    let mut js = Vec::new();
    for (b, a) in before.frfs.iter().zip(&after.frfs) {
        let e = format!("FRF `{}`", short(&b.file));
        rows.push([e.clone(), "residual, dB rms".into(), format!("{:.2}", b.rms_db), format!("{:.2}", a.rms_db)]);
        rows.push([
            e.clone(),
            "peaks missing / extra / shifted".into(),
            format!("{} / {} / {}", peaks_of(b, "missing"), peaks_of(b, "extra"), peaks_of(b, "shifted")),
            format!("{} / {} / {}", peaks_of(a, "missing"), peaks_of(a, "extra"), peaks_of(a, "shifted")),
        ]);
        js.push(json!({"experiment": b.file, "kind": "frf", "rms_db": [b.rms_db, a.rms_db],
            "missing": [peaks_of(b, "missing"), peaks_of(a, "missing")], "extra": [peaks_of(b, "extra"), peaks_of(a, "extra")],
            "shifted": [peaks_of(b, "shifted"), peaks_of(a, "shifted")]}));
    }
    for (b, a) in before.camps.iter().zip(&after.camps) {
        let e = format!("campaign `{}`", short(&b.file));
        rows.push([
            e.clone(),
            format!("misclassified of {}", b.points.len()),
            b.misclassified.to_string(),
            a.misclassified.to_string(),
        ]);
        rows.push([
            e,
            "KB boundary error, mean over conditions".into(),
            b.mean_abs_kb_offset().map_or("no model boundary".into(), |v| format!("{v:.3}")),
            a.mean_abs_kb_offset().map_or("no model boundary".into(), |v| format!("{v:.3}")),
        ]);
        js.push(json!({"experiment": b.file, "kind": "campaign", "misclassified": [b.misclassified, a.misclassified],
            "kb_boundary_error": [b.mean_abs_kb_offset(), a.mean_abs_kb_offset()]}));
    }
    for (b, a) in before.hists.iter().zip(&after.hists) {
        let e = format!(
            "history `{}` (measured {:.3} loss, {} Hz)",
            short(&b.file),
            b.measured.contact_loss_fraction,
            opt(Some(b.measured.frequency_hz), 2)
        );
        rows.push([
            e.clone(),
            "contact-loss fraction, model".into(),
            format!("{:.3}", b.model.contact_loss_fraction),
            format!("{:.3}", a.model.contact_loss_fraction),
        ]);
        rows.push([
            e,
            "frequency Hz, model".into(),
            opt(Some(b.model.frequency_hz), 2),
            opt(Some(a.model.frequency_hz), 2),
        ]);
        js.push(json!({"experiment": b.file, "kind": "history", "measured": b.measured, "model": [b.model, a.model]}));
    }
    (rows, serde_json::Value::Array(js))
}

fn param_table(f: &Fitted, preset_model: &Model) -> String {
    let mut md =
        "| parameter | preset | fitted | +- 1 sigma | 68 % / 3-sigma interval (chi2 profile) | from the prior | \
                  bounds |\n|---|---|---|---|---|---|---|\n"
            .to_string();
    let interval = |p: &FittedParam| match (p.interval_68, p.interval_3sigma) {
        (Some((a, b)), Some((c, d))) => format!("[{}, {}] / [{}, {}]", sig(a), sig(b), sig(c), sig(d)),
        _ => "-".into(),
    };
    for p in &f.params {
        let was =
            preset_model.params.index(p.key).filter(|_| p.stated.is_none()).map(|_| preset_model.params.get(p.key));
        md += &format!(
            "| {} | {} | {} | {} | {} | {} | [{}, {}]{} |\n",
            p.label(),
            was.map_or("-".into(), sig),
            sig(p.value),
            p.sigma_text(sig),
            interval(p),
            p.prior_sigmas.map_or("-".into(), |z| format!("{z:+.1} sigma")),
            sig(p.bounds.0),
            sig(p.bounds.1),
            if p.at_bound { " at a bound" } else { "" }
        );
    }
    md
}

/// Each experiment's residual before (baseline as given, calibrated) and after, in units of
/// its noise: which measurement the final model still misses.
fn experiment_table(d: &Diagnosis) -> (String, serde_json::Value) {
    let mut md = "| experiment | residuals | baseline rms [sigma] | calibrated rms [sigma] | final rms [sigma] | final chi2 | within its noise |\n|---|---|---|---|---|---|---|\n".to_string();
    let mut js = Vec::new();
    for (i, e) in d.final_fit.experiments.iter().enumerate() {
        let b = d.baseline.experiments.get(i);
        let c = d.calibrated.experiments.get(i);
        md += &format!(
            "| {} | {} | {} | {} | {:.2} | {:.1} | {} |\n",
            short(&e.label),
            e.n,
            b.map_or("-".into(), |x| format!("{:.2}", x.rms)),
            c.map_or("-".into(), |x| format!("{:.2}", x.rms)),
            e.rms,
            e.chi2,
            if e.consistent { "yes" } else { "**no**" }
        );
        js.push(json!({"experiment": e.label, "kind": e.kind, "n": e.n,
            "rms_sigma": {"baseline": b.map(|x| x.rms), "calibrated": c.map(|x| x.rms), "final": e.rms},
            "chi2_final": e.chi2, "consistent_final": e.consistent}));
    }
    (md, serde_json::Value::Array(js))
}

/// The fitted time-history features: measured, and the baseline's and final model's ensemble.
fn feature_table(obj: &Objective, base: &Model, d: &Diagnosis) -> (String, serde_json::Value) {
    use crate::diagnose::runs;
    if obj.runs.is_empty() {
        return (String::new(), serde_json::Value::Array(Vec::new()));
    }
    let ext = d.final_model.clone();
    let vals = runs::evaluate(&obj.runs, &[base, &ext]);
    let mut md = format!(
        "\n## Time histories fitted\n\nEach run replayed from its steady sliding state with its stated excitation, as an \
         ensemble of {} runs over its friction's uncertainty (mean +- scatter); features over the last third, the \
         transient after the excitation.\n\n| run | friction (source) | feature | measured | baseline | extended |\n|---|---|---|---|---|---|\n",
        runs::MEMBERS.len()
    );
    let mut js = Vec::new();
    for (ti, t) in obj.runs.iter().enumerate() {
        for (fi, m) in t.measured.iter().enumerate() {
            let cell = |k: usize| -> (String, Option<runs::ModelValue>) {
                match vals[k].as_ref().map(|v| v[ti][fi]) {
                    Some(v) if v.mean.is_finite() => (format!("{} +- {}", sig(v.mean), sig(v.sd)), Some(v)),
                    Some(v) => ("none".into(), Some(v)),
                    None => ("run failed".into(), None),
                }
            };
            let (b, bv) = cell(0);
            let (a, av) = cell(1);
            md += &format!(
                "| {} | {:.3} +- {:.3} ({}) | {} | {} +- {} | {} | {} |\n",
                short(&t.file),
                t.mu,
                t.mu_sigma,
                t.mu_source,
                m.kind.label(),
                sig(m.value),
                sig(m.sigma),
                b,
                a
            );
            js.push(json!({"run": t.file, "mu": t.mu, "mu_sigma": t.mu_sigma, "mu_source": t.mu_source,
                "excitation": t.excitation, "feature": m.kind, "measured": m.value, "sigma": m.sigma,
                "span_s": m.span_s, "baseline": bv, "extended": av}));
        }
    }
    for (f, why) in &obj.runs_skipped {
        md += &format!("\nNot fitted: `{}`: {why}.\n", short(f));
    }
    (md, serde_json::Value::Array(js))
}

/// What the chosen model had to pass to be called a cause (`diagnose::checks`).
fn checks_md(c: &crate::diagnose::checks::CauseChecks) -> String {
    let yes = |b: bool| if b { "yes" } else { "**no**" };
    let mut md = "## What a cause must pass\n\n| number | fitted | moved off its start | no effect | 3-sigma interval | excludes no effect | plausible range | within reach of it |\n|---|---|---|---|---|---|---|---|\n".to_string();
    for n in &c.numbers {
        md += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
            n.label,
            sig(n.value),
            yes(n.moved),
            sig(n.no_effect),
            n.interval_3sigma.map_or("-".into(), |(a, b)| format!("[{}, {}]", sig(a), sig(b))),
            yes(n.excludes_no_effect),
            n.plausible.map_or("-".into(), |(a, b)| format!("[{}, {}]", sig(a), sig(b))),
            if n.plausible.is_some() { yes(!n.far_outside_plausible) } else { "-" }
        );
    }
    for x in &c.cross_checks {
        md += &format!(
            "\nLeft-out predictions, {} against {} (each experiment left out in turn, both refitted to the others; \
             left-out chi2, lower is better): gain {:+.1} over {} experiments that test it.\n\n| left out | {} | {} | tests it |\n|---|---|---|---|\n",
            x.extension, x.reference, x.gain, x.counted, x.reference, x.extension
        );
        for e in &x.experiments {
            md += &format!(
                "| {} | {:.1} | {:.1} | {} |\n",
                short(&e.label),
                e.chi2_reference,
                e.chi2_extended,
                if e.determines_alone { "no (it alone determines an effect number)" } else { "yes" }
            );
        }
    }
    if c.doubts.is_empty() {
        md += "\nEvery check passes.\n\n";
    } else {
        md += &format!("\nNot established as a cause: {}.\n\n", c.doubts.join("; "));
    }
    md
}

/// The final model against the calibrated baseline by AICc and by the Laplace evidence:
/// `(aicc gain, 2 ln B, whether both clear the evidence bar or both fall short)`.
fn evidence(d: &Diagnosis) -> Option<(f64, f64, bool)> {
    d.chosen.as_ref()?;
    let gain = d.calibrated.aicc - d.final_fit.aicc;
    let two_ln_b = 2.0 * (d.final_fit.log_evidence - d.calibrated.log_evidence);
    let bar = diagnosis::MIN_GAIN_AICC;
    two_ln_b.is_finite().then_some((gain, two_ln_b, (gain >= bar) == (two_ln_b >= bar)))
}

fn evidence_md(d: &Diagnosis) -> String {
    match evidence(d) {
        Some((gain, b, agree)) => format!(
            "Evidence beside AICc (Laplace approximation; calibration under its stated priors, effect numbers uniform \
             over their fit bounds): 2 ln B = {b:.1} for the final model against the calibrated baseline, AICc gain \
             {gain:.1}; {}.\n\n",
            if agree {
                "the two agree on the evidence bar of 10 (Kass and Raftery's 'very strong')".to_string()
            } else if b < gain {
                "they disagree: the evidence falls short where AICc clears the bar (the fit bounds are wide against what \
                 the data pin down: Lindley's penalty on a vague prior)"
                    .to_string()
            } else {
                "they disagree: the evidence clears the bar where AICc falls short".to_string()
            }
        ),
        None => String::new(),
    }
}

fn fit_line(f: &Fitted) -> String {
    format!(
        "chi2 {:.1} for {} residuals and {} parameters (AICc {:.1}, BIC {:.1}, log evidence {:.1}){}",
        f.chi2,
        f.n,
        f.k,
        f.aicc,
        f.bic,
        f.log_evidence,
        if f.consistent_with_noise { ", consistent with the noise" } else { ", beyond the noise" }
    )
}

fn report_md(ds: &dataset::Dataset, base: &Model, d: &Diagnosis, gain_rows: &[[String; 4]], ext_name: &str) -> String {
    let mut md = format!(
        "# Diagnosis of dataset `{}` against `{}` ({})\n\npantoscope {}; linear analysis on the CPU in f64; time histories on the CPU kernel in f64.\n\n",
        ds.name, base.name, base.origin, crate::VERSION
    );
    md += &format!("**{}**\n\n", d.summary);
    for r in &d.next_tests {
        md += &format!("- {}\n", r.text());
    }
    if !d.next_tests.is_empty() {
        md += "\n";
    }
    md += &format!("The extended model is `extended.toml` (preset `{ext_name}`); `atlas-extended.toml` maps it.\n\n");
    if let Some(c) = &d.checks {
        md += &checks_md(c);
    }
    md += "## Gain per experiment\n\n| experiment | measure | baseline | extended |\n|---|---|---|---|\n";
    for r in gain_rows {
        md += &format!("| {} | {} | {} | {} |\n", r[0], r[1], r[2], r[3]);
    }
    let kb = |v: Option<f64>| v.map_or("no model KB boundary".to_string(), |v| format!("KB boundary error {v:.3}"));
    md += &format!(
        "\n## Fits\n\n- baseline as given: {}; {}\n- calibrated baseline: {}; {}\n\n",
        fit_line(&d.baseline),
        kb(d.baseline_kb_error),
        fit_line(&d.calibrated),
        kb(d.calibrated_kb_error)
    );
    md += &evidence_md(d);
    md += &format!(
        "Calibration (priors log-normal about the preset's values, sigma {:.0} %, counted in the criteria; bounds a \
         factor {} either way):\n\n",
        100.0 * diagnosis::CALIBRATION_PRIOR,
        diagnosis::CALIBRATION_RANGE
    );
    md += &param_table(&d.calibrated, base);
    if let Some(c) = &d.chosen {
        md += &format!("\nFinal model `{c}`:\n\n");
        md += &param_table(&d.final_fit, base);
    }
    if !d.findings.is_empty() {
        md += "\nFindings:\n\n";
        for f in &d.findings {
            md += &format!("- {f}\n");
        }
    }
    if !d.undetermined.is_empty() {
        md += &format!(
            "\nNot determined by these data (no residual depends on them): {}; the extended preset keeps the preset's values.\n",
            d.undetermined.join(", ")
        );
    }
    md += &format!(
        "\n## Candidates\n\nAICc gain over the calibrated baseline; a cause needs at least {} and no rival within {}.\n\n| effect | parameter | fitted | +- 1 sigma | chi2 | k | AICc gain | consistent with noise | KB boundary error | note |\n|---|---|---|---|---|---|---|---|---|---|\n",
        diagnosis::MIN_GAIN_AICC,
        diagnosis::DISTINCT_AICC
    );
    let mut ranked: Vec<_> = d.candidates.iter().chain(&d.pairs).collect();
    ranked.sort_by(|a, b| b.gain_aicc.total_cmp(&a.gain_aicc));
    for c in ranked {
        match &c.fitted {
            Some(f) => {
                let p = c.value_of(c.param, c.form).expect("the effect's parameter is fitted");
                md += &format!(
                    "| {} | {} | {}{} | {} | {:.1} | {} | {:.1} | {} | {} | {} |\n",
                    c.label(),
                    p.label(),
                    sig(p.value),
                    if p.at_bound { " (at a bound)" } else { "" },
                    p.sigma_text(sig),
                    f.chi2,
                    f.k,
                    c.gain_aicc,
                    if f.consistent_with_noise { "yes" } else { "no" },
                    c.kb_boundary_error.map_or("-".into(), |v| format!("{v:.3}")),
                    c.promoted_to.map_or(String::new(), |k| format!("as an {k} model (frame from the template)"))
                );
            }
            None => {
                md += &format!(
                    "| {} | {} | - | - | - | - | - | - | - | not applicable: {} |\n",
                    c.label(),
                    c.param,
                    c.not_applicable.as_deref().unwrap_or("")
                )
            }
        }
    }
    md += "\nAkaike weights of the best models (support: strong for delta AICc <= 2, weak <= 7):\n\n| model | delta AICc | weight | support |\n|---|---|---|---|\n";
    for w in &d.weights {
        md += &format!("| {} | {:.1} | {:.3} | {} |\n", w.model, w.delta_aicc, w.weight, w.support);
    }
    md
}

/// A sweep spec over the extended preset: mu against the named effect's parameter.
fn atlas_spec(ext: &Model, d: &Diagnosis) -> String {
    use crate::atlas::spec::{AxisSpec, RunFile, SpecFile, SpecHeader};
    let mut axis = vec![AxisSpec { param: "mu".into(), from: -1.5, to: 1.5, count: 31, spacing: None }];
    if let Some(e) = d.named.first().and_then(|n| effects::find(n)).filter(|e| ext.params.index(e.param).is_some()) {
        axis.push(AxisSpec {
            param: e.param.into(),
            from: e.fit.0,
            to: e.fit.1,
            count: 9,
            spacing: e.log.then_some(crate::atlas::Spacing::Log),
        });
    }
    let spec = SpecFile {
        atlas: SpecHeader {
            name: format!("{}-atlas", ext.name),
            preset: "extended.toml".into(),
            description: format!(
                "the model extended by pantoscope diagnose: mu x {}",
                axis.last().map_or("", |a| a.param.as_str())
            ),
        },
        axis,
        fixed: Default::default(),
        run: Some(RunFile { nonlinear: Some(false), t_s: None, dt_s: None, refine: None }),
    };
    format!(
        "# Atlas of the extended model written by pantoscope diagnose: run `pantoscope atlas atlas-extended.toml --out DIR`.\n{}",
        spec.to_toml()
    )
}

/// A diagnosis written to disk.
pub struct DiagnosisRun {
    pub diagnosis: Diagnosis,
    /// Gain per experiment: (experiment, measure, before, after).
    pub gains: Vec<[String; 4]>,
    pub meta: serde_json::Value,
}

/// `pantoscope diagnose`: calibrate `base` against `ds`, fit every catalogue effect, select,
/// and write `report.md` (last), `report.json`, `extended.toml`, `atlas-extended.toml` and the
/// before/after figures into `out`. `overrides` are recorded as given.
pub fn write_diagnosis(
    ds: &Dataset,
    base: &Model,
    overrides: &[String],
    opts: &Options,
    out: &Path,
) -> Result<DiagnosisRun> {
    let t0 = Instant::now();
    let obj = Objective::new(ds);
    let d = diagnosis::diagnose(&obj, base, opts)?;
    let silent = crate::progress::Silent;
    let progress: &dyn crate::progress::Progress = opts.progress.as_deref().unwrap_or(&silent);
    progress.begin("replaying the dataset with the baseline and the final model", 2);
    let before = replay_all(ds, base)?;
    progress.advance(1);
    let after = replay_all(ds, &d.final_model)?;
    progress.begin("writing the report and figures", 0);
    let set = crate::io::OutputSet::begin(out)?;
    let out = set.dir();
    let ext = diagnosis::extended_preset(&d, base);
    let ext_path = out.join("extended.toml");
    write_atomic(&ext_path, preset::to_toml(&ext).as_bytes())?;
    // What we wrote must load as a preset: atlas and compare read it the same way.
    preset::load(&ext_path.to_string_lossy())
        .map_err(|e| anyhow::anyhow!("internal: the extended preset does not load back: {e}"))?;
    write_atomic(&out.join("atlas-extended.toml"), atlas_spec(&ext, &d).as_bytes())?;
    let (rows, gains_js) = gains(&before, &after);
    let mut md = report_md(ds, base, &d, &rows, &ext.name);
    let (exp_md, exp_js) = experiment_table(&d);
    md += &format!("\n## Residual per experiment, in units of its noise\n\n{exp_md}");
    let (feat_md, feat_js) = feature_table(&obj, base, &d);
    md += &feat_md;
    md += &format!("\n# Replay with the baseline `{}`\n\nFigures `before-*.png`.\n\n", base.name);
    // Before and after on one scale per figure kind, so the improvement reads off the axes.
    let scales = ReplayScales::shared(&[&before, &after]);
    md += &write_replay(base, &before, out, "before-", &scales)?;
    md += &format!("\n# Replay with the extended model `{}`\n\nFigures `after-*.png`.\n\n", ext.name);
    md += &write_replay(&ext, &after, out, "after-", &scales)?;
    let meta = json!({
        "pantoscope_version": crate::VERSION,
        "command": "diagnose",
        "dataset": ds.name,
        "data_dir": ds.dir,
        "preset": base.origin,
        "overrides": overrides,
        "frame_template": opts.frame_template,
        "backend": "cpu (linear analysis f64; time histories on the CPU SIMD kernel, f64)",
        "precision": "f64",
        "sigmas": obj.sigmas,
        "residual_counts": obj.counts,
        "wall_s": t0.elapsed().as_secs_f64(),
        "verdict": d.verdict,
        "named": d.named,
        "summary": d.summary,
        "explained_fraction": d.explained_fraction,
        "baseline": d.baseline,
        "calibrated": d.calibrated,
        "candidates": d.candidates,
        "pairs": d.pairs,
        "chosen": d.chosen,
        "final_fit": d.final_fit,
        "akaike_weights": d.weights,
        "findings": d.findings,
        "next_tests": d.next_tests,
        "cause_checks": d.checks,
        "evidence": evidence(&d).map(|(gain, b, agree)| json!({"aicc_gain": gain, "two_ln_bayes_factor": b, "agree": agree})),
        "not_excluded": d.not_excluded,
        "calibration_rivals": d.calibration_rivals,
        "experiments": exp_js,
        "history_features": feat_js,
        "histories_not_fitted": d.runs_skipped,
        "undetermined": d.undetermined,
        "gains": gains_js,
        "extended_preset": "extended.toml",
        "extended_parameters": ext.params.iter().collect::<Vec<_>>(),
        "replay_before": replay_json(&before),
        "replay_after": replay_json(&after),
    });
    write_json(&out.join("report.json"), &meta)?;
    write_atomic(&out.join("report.md"), md.as_bytes())?;
    let mut lines = vec![format!("verdict: {}", meta["verdict"].as_str().unwrap_or("?")), d.summary.clone()];
    lines.extend(d.next_tests.iter().map(|r| r.text()));
    lines.push(format!(
        "baseline {} ({}); extended preset extended.toml; figures before and after side by side",
        base.name, base.origin
    ));
    crate::render::viewer::write_folder_page(out, &format!("diagnosis of {}", ds.name), lines)?;
    set.commit()?;
    progress.end();
    Ok(DiagnosisRun { diagnosis: d, gains: rows, meta })
}
