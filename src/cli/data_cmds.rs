//! `mu-estimate`: the measured-data commands.

use anyhow::Result;
use serde_json::json;

use super::{InputError, MuEstimateArgs, ReplayArgs, SynthArgs};
use crate::diagnose::dataset::{self, History};
use crate::diagnose::{effects, mu, replay, synth};
use crate::io::{write_atomic, write_json};
use crate::render::{self, Figure, Panel, Series, BLUE, RED};

pub(super) fn mu_estimate(a: MuEstimateArgs) -> Result<()> {
    let histories: Vec<History> = match (&a.source.data, &a.source.history) {
        (Some(dir), _) => dataset::load(dir)?.histories,
        (_, Some(path)) => {
            let name = path.display().to_string();
            let text = std::fs::read_to_string(path).map_err(|e| InputError(format!("{name}: cannot read: {e}")))?;
            vec![dataset::parse_history(&name, &text)?]
        }
        _ => unreachable!("clap requires one source"),
    };
    let mut results = Vec::new();
    for h in &histories {
        match mu::estimate(h) {
            None => eprintln!("pantoscope: {}: no joint forces (joint_fx_n, joint_fz_n): skipped", h.file),
            Some(Err(e)) => return Err(InputError(format!("{}: {e}", h.file)).into()),
            Some(Ok(m)) => results.push((h, m)),
        }
    }
    if results.is_empty() {
        return Err(
            InputError("no time history with joint forces (joint_fx_n, joint_fz_n) to estimate from".into()).into()
        );
    }
    let report: Vec<serde_json::Value> = results
        .iter()
        .map(|(h, m)| {
            json!({
                "file": h.file,
                "direction": h.direction,
                "speed_m_per_s": h.speed_m_per_s,
                "representative_mu": m.representative,
                "onset_s": m.onset_s,
                "onset_checked": m.onset_checked,
                "trends": m.trends,
            })
        })
        .collect();
    let meta = json!({
        "pantoscope_version": crate::VERSION,
        "command": "mu-estimate",
        "method": format!("mu = f_x / f_z, {} Hz zero-phase low-pass, per trend (>= {} s, steps > {}), up to the onset", mu::FILTER_HZ, mu::MIN_TREND_S, mu::TREND_STEP),
        "histories": report,
    });
    if let Some(out) = &a.out {
        std::fs::create_dir_all(out)?;
        for (i, (h, m)) in results.iter().enumerate() {
            let trends: Vec<Series> = m
                .trends
                .iter()
                .map(|t| Series {
                    label: None,
                    points: vec![(t.t_start_s, t.mean), (t.t_end_s, t.mean)],
                    color: RED,
                    width: 3,
                })
                .collect();
            let mut series = vec![Series {
                label: Some(format!("f_x / f_z, {} Hz", mu::FILTER_HZ)),
                points: m.filtered.clone(),
                color: BLUE,
                width: 1,
            }];
            series.extend(trends);
            let fig = Figure {
                title: format!("{}: friction coefficient per trend (representative {:.3})", h.file, m.representative),
                width: 1000,
                height: 450,
                panels: vec![Panel {
                    title: match m.onset_s {
                        Some(t) => format!("up to the onset of collisional vibration at {t:.3} s"),
                        None if m.onset_checked => "no contact loss: the whole record".into(),
                        None => "no contact signal: the whole record (onset not checked)".into(),
                    },
                    x_label: "time [s]".into(),
                    y_label: "mu".into(),
                    series,
                    ..Default::default()
                }],
            };
            write_atomic(&out.join(format!("mu-{i}.png")), &render::render_png(&fig)?)?;
        }
        write_json(&out.join("mu.json"), &meta)?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&meta)?);
        return Ok(());
    }
    for (h, m) in &results {
        println!("{}: representative mu {:.4}", h.file, m.representative);
        match m.onset_s {
            Some(t) => println!("  onset of collisional vibration at {t:.3} s; trends before it:"),
            None if m.onset_checked => println!("  no contact loss; trends:"),
            None => println!("  no contact signal (onset not checked); trends:"),
        }
        for t in &m.trends {
            println!("  {:>7.2} - {:>7.2} s   mu {:>8.4} (sd {:.4})", t.t_start_s, t.t_end_s, t.mean, t.std);
        }
    }
    Ok(())
}

pub(super) fn synth(a: SynthArgs) -> Result<()> {
    let mut model = a.model.load()?;
    let mut applied = Vec::new();
    for arg in &a.effects {
        let (e, v) = effects::parse_arg(arg).map_err(InputError)?;
        model = effects::apply(&model, e, v).map_err(|m| InputError(format!("--effect {arg}: {m}")))?;
        applied.push(json!({"effect": e.name, "param": e.param, "value": v}));
    }
    let compare_with = a.compare_with.clone().unwrap_or_else(|| a.model.preset.clone());
    crate::model::preset::load(&compare_with)?;
    synth::write(&model, &compare_with, a.noise, a.seed, &a.out).map_err(|e| InputError(e.to_string()))?;
    write_json(
        &a.out.join("synth.json"),
        &json!({
            "pantoscope_version": crate::VERSION,
            "command": "synth",
            "preset": a.model.preset,
            "overrides": a.model.overrides,
            "effects": applied,
            "noise_level": a.noise,
            "noise": synth::noise_at(a.noise),
            "seed": a.seed,
            "compare_with": compare_with,
        }),
    )?;
    println!(
        "wrote {}/{{dataset.toml, frf.csv, frf_contact.csv, frf_pitch.csv, campaign.csv, run_kb.csv, truth.toml, synth.json}} ({} effects, noise level {}, seed {})",
        a.out.display(),
        applied.len(),
        a.noise,
        a.seed
    );
    Ok(())
}

/// Every experiment of a dataset replayed with one model.
pub(super) struct Replays {
    pub frfs: Vec<replay::FrfReplay>,
    pub camps: Vec<replay::CampaignReplay>,
    pub hists: Vec<replay::HistoryReplay>,
}

pub(super) fn replay_all(ds: &dataset::Dataset, model: &crate::model::Model) -> Result<Replays> {
    let frfs = ds
        .frfs
        .iter()
        .map(|f| replay::replay_frf(model, f, ds.noise.frf_db))
        .collect::<Result<Vec<_>, _>>()
        .map_err(InputError)?;
    let camps = ds
        .campaigns
        .iter()
        .map(|c| replay::replay_campaign(model, c))
        .collect::<Result<Vec<_>, _>>()
        .map_err(InputError)?;
    let hists: Vec<replay::HistoryReplay> = ds
        .histories
        .iter()
        .map(|h| replay::replay_history(model, h, ds.noise.force_n))
        .collect::<Result<Vec<_>, _>>()
        .map_err(InputError)?
        .into_iter()
        .flatten()
        .collect();
    Ok(Replays { frfs, camps, hists })
}

pub(super) fn replay_json(r: &Replays) -> serde_json::Value {
    json!({
        "frf": r.frfs,
        "campaigns": r.camps,
        "histories": r.hists.iter().map(|h| json!({"file": h.file, "mu": h.mu, "mu_source": h.mu_source, "measured": h.measured, "model": h.model})).collect::<Vec<_>>(),
    })
}

pub(super) fn replay(a: ReplayArgs) -> Result<()> {
    let ds = dataset::load(&a.data)?;
    let mut model = match &a.preset {
        Some(p) => crate::model::preset::load(p)?,
        None => ds.preset.clone(),
    };
    crate::model::preset::apply_overrides(&mut model, &a.overrides)?;
    let r = replay_all(&ds, &model)?;
    std::fs::create_dir_all(&a.out)?;
    let mut md = format!(
        "# Replay of dataset `{}` with `{}` ({})\n\npantoscope {}\n\n",
        ds.name,
        model.name,
        model.origin,
        crate::VERSION
    );
    md += &write_replay(&model, &r, &a.out, "")?;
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
    write_json(&a.out.join("replay.json"), &meta)?;
    write_atomic(&a.out.join("report.md"), md.as_bytes())?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&meta)?);
    } else {
        print!("{md}");
    }
    Ok(())
}

/// The replay's markdown sections and figures (`{prefix}frf-N.png`, `{prefix}campaign-N.png`,
/// `{prefix}history-N.png` in `out`).
pub(super) fn write_replay(
    model: &crate::model::Model,
    r: &Replays,
    out: &std::path::Path,
    prefix: &str,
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
            title: format!("{}: contact force, measured vs {} at mu = {:.3} (last second)", r.file, model.name, r.mu),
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
        let fig = Figure {
            title: format!("{}: measured FRF vs {} (residual {:.2} dB rms)", r.file, model.name, r.rms_db),
            width: 1000,
            height: 700,
            panels: vec![
                Panel {
                    title: "magnitude".into(),
                    x_label: "frequency [Hz]".into(),
                    y_label: "|H|".into(),
                    x_log: true,
                    y_log: true,
                    series: vec![
                        Series {
                            label: Some("measured".into()),
                            points: r.points.iter().map(|p| (p.0, p.1)).collect(),
                            color: BLUE,
                            width: 2,
                        },
                        Series {
                            label: Some(model.name.clone()),
                            points: r.points.iter().map(|p| (p.0, p.2)).collect(),
                            color: RED,
                            width: 2,
                        },
                    ],
                    ..Default::default()
                },
                Panel {
                    title: "residual: measured / model".into(),
                    x_label: "frequency [Hz]".into(),
                    y_label: "dB".into(),
                    x_log: true,
                    series: vec![Series {
                        label: None,
                        points: r.points.iter().map(|p| (p.0, p.3)).collect(),
                        color: BLUE,
                        width: 2,
                    }],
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
        // The model's growth rate along mu at the campaign's first conditions, and the points on it.
        // The model's growth rate along mu, one curve per set of conditions, and the points on it.
        let mut curves = Vec::new();
        for (j, g) in c.conditions.iter().enumerate() {
            let at = replay::with_conditions(model, &g.conditions).map_err(InputError)?;
            let points: Vec<(f64, f64)> = (0..=104)
                .map(|k| -1.3 + 2.6 * k as f64 / 104.0)
                .filter_map(|mu| Some((mu, crate::linear::boundary::growth_at(&at, mu).ok()?)))
                .collect();
            let cond = replay::conditions_label(&g.conditions);
            let label = if cond.is_empty() { model.name.clone() } else { format!("{}, {cond}", model.name) };
            curves.push(Series {
                label: Some(label),
                points,
                color: render::PALETTE[j % render::PALETTE.len()],
                width: 2,
            });
        }
        let markers = c
            .points
            .iter()
            .map(|p| crate::render::Marker {
                x: p.mu,
                y: p.growth_rate_per_s,
                text: format!(
                    "{}{}",
                    if p.observed_unstable { "U" } else { "S" },
                    if p.observed_unstable != p.predicted_unstable { "!" } else { "" }
                ),
            })
            .collect();
        let fig = Figure {
            title: format!(
                "{}: campaign points on {}'s growth rate ({} misclassified)",
                c.file, model.name, c.misclassified
            ),
            width: 1000,
            height: 500,
            panels: vec![Panel {
                title: "points: U observed unstable, S observed stable, ! misclassified by the model".into(),
                x_label: "mu (signed: KB < 0 < KF)".into(),
                y_label: "model Re(lambda)max [1/s]".into(),
                series: curves,
                markers,
                hline: Some(0.0),
                ..Default::default()
            }],
        };
        write_atomic(&out.join(format!("{prefix}campaign-{i}.png")), &render::render_png(&fig)?)?;
    }
    Ok(md)
}
