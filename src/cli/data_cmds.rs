//! `mu-estimate`: the measured-data commands.

use anyhow::Result;
use serde_json::json;

use super::{InputError, MuEstimateArgs, SynthArgs};
use crate::diagnose::dataset::{self, History};
use crate::diagnose::{effects, mu, synth};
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
        "wrote {}/{{dataset.toml, frf.csv, campaign.csv, run_kb.csv, truth.toml, synth.json}} ({} effects, noise level {}, seed {})",
        a.out.display(),
        applied.len(),
        a.noise,
        a.seed
    );
    Ok(())
}
