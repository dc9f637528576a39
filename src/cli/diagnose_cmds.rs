//! `diagnose` and `diagnose-bench`: what a model gets wrong against measured data, and which
//! missing physics explains it.

use std::collections::BTreeMap;
use std::time::Instant;

use anyhow::Result;
use serde_json::json;

use super::data_cmds::{replay_all, replay_json, write_replay, Replays};
use super::{DiagnoseArgs, DiagnoseBenchArgs, InputError};
use crate::diagnose::diagnosis::{self, Diagnosis, Fitted, Options};
use crate::diagnose::objective::Objective;
use crate::diagnose::{dataset, effects, trials};
use crate::io::{write_atomic, write_json};
use crate::model::{preset, Model};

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
    let mut md = "| parameter | preset | fitted | +- 1 sigma | bounds |\n|---|---|---|---|---|\n".to_string();
    for p in &f.params {
        let was = preset_model.params.index(p.key).map(|_| preset_model.params.get(p.key));
        md += &format!(
            "| {} | {} | {} | {} | [{}, {}]{} |\n",
            p.key,
            was.map_or("-".into(), sig),
            sig(p.value),
            if p.std.is_finite() { sig(p.std) } else { "unknown".into() },
            sig(p.bounds.0),
            sig(p.bounds.1),
            if p.at_bound { " at a bound" } else { "" }
        );
    }
    md
}

fn fit_line(f: &Fitted) -> String {
    format!(
        "chi2 {:.1} for {} residuals and {} parameters (AICc {:.1}, BIC {:.1}){}",
        f.chi2,
        f.n,
        f.k,
        f.aicc,
        f.bic,
        if f.consistent_with_noise { ", consistent with the noise" } else { ", beyond the noise" }
    )
}

fn report_md(ds: &dataset::Dataset, base: &Model, d: &Diagnosis, gain_rows: &[[String; 4]], ext_name: &str) -> String {
    let mut md = format!(
        "# Diagnosis of dataset `{}` against `{}` ({})\n\npantoscope {}; linear analysis on the CPU in f64; time histories on the CPU kernel in f64.\n\n",
        ds.name, base.name, base.origin, crate::VERSION
    );
    md += &format!("**{}**\n\n", d.summary);
    md += &format!("The extended model is `extended.toml` (preset `{ext_name}`); `atlas-extended.toml` maps it.\n\n");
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
    md += &format!("Calibration (each within +-{:.0} % of the preset):\n\n", 100.0 * diagnosis::CALIBRATION_BOUND);
    md += &param_table(&d.calibrated, base);
    md += &format!(
        "\n## Candidates\n\nAICc gain over the calibrated baseline; a cause needs at least {} and no rival within {}.\n\n| effect | parameter | fitted | +- 1 sigma | chi2 | k | AICc gain | consistent with noise | KB boundary error | note |\n|---|---|---|---|---|---|---|---|---|---|\n",
        diagnosis::MIN_GAIN_AICC,
        diagnosis::DISTINCT_AICC
    );
    let mut ranked: Vec<_> = d.candidates.iter().collect();
    ranked.sort_by(|a, b| b.gain_aicc.total_cmp(&a.gain_aicc));
    for c in ranked {
        match &c.fitted {
            Some(f) => {
                let p = f.params.iter().find(|p| p.key == c.param).expect("the effect's parameter is fitted");
                md += &format!(
                    "| {} | {} | {}{} | {} | {:.1} | {} | {:.1} | {} | {} | {} |\n",
                    c.effect,
                    c.param,
                    sig(p.value),
                    if p.at_bound { " (at a bound)" } else { "" },
                    if p.std.is_finite() { sig(p.std) } else { "unknown".into() },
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
                    c.effect,
                    c.param,
                    c.not_applicable.as_deref().unwrap_or("")
                )
            }
        }
    }
    md
}

/// A sweep spec over the extended preset: mu against the named effect's parameter.
fn atlas_spec(ext: &Model, d: &Diagnosis) -> String {
    let axis = d
        .named
        .first()
        .and_then(|n| effects::find(n))
        .filter(|e| ext.params.index(e.param).is_some())
        .map(|e| (e.param, e.fit.0, e.fit.1, e.log));
    let mut s = format!(
        "# Atlas of the extended model written by pantoscope diagnose: run `pantoscope atlas atlas-extended.toml --out DIR`.\n[atlas]\nname = {:?}\npreset = \"extended.toml\"\n\n[[axis]]\nparam = \"mu\"\nfrom = -1.5\nto = 1.5\ncount = 31\n",
        format!("{}-atlas", ext.name)
    );
    if let Some((p, lo, hi, log)) = axis {
        s += &format!(
            "\n[[axis]]\nparam = {p:?}\nfrom = {lo:?}\nto = {hi:?}\ncount = 9\n{}",
            if log { "spacing = \"log\"\n" } else { "" }
        );
    }
    s += "\n[run]\nnonlinear = false\n";
    s
}

pub(super) fn diagnose(a: DiagnoseArgs) -> Result<()> {
    let ds = dataset::load(&a.data)?;
    let mut base = match &a.preset {
        Some(p) => preset::load(p)?,
        None => ds.preset.clone(),
    };
    preset::apply_overrides(&mut base, &a.overrides)?;
    let t0 = Instant::now();
    let obj = Objective::new(&ds);
    let d =
        diagnosis::diagnose(&obj, &base, &Options { frame_template: a.frame_template.clone() }).map_err(InputError)?;
    let before = replay_all(&ds, &base)?;
    let after = replay_all(&ds, &d.final_model)?;
    std::fs::create_dir_all(&a.out)?;
    // A report.md from an earlier run must not sit beside this run's half-written outputs.
    let report = a.out.join("report.md");
    if report.exists() {
        std::fs::remove_file(&report)?;
    }
    let ext = diagnosis::extended_preset(&d, &base);
    let ext_path = a.out.join("extended.toml");
    write_atomic(&ext_path, preset::to_toml(&ext).as_bytes())?;
    // What we wrote must load as a preset: atlas and compare read it the same way.
    preset::load(&ext_path.to_string_lossy())
        .map_err(|e| anyhow::anyhow!("internal: the extended preset does not load back: {e}"))?;
    write_atomic(&a.out.join("atlas-extended.toml"), atlas_spec(&ext, &d).as_bytes())?;
    let (rows, gains_js) = gains(&before, &after);
    let mut md = report_md(&ds, &base, &d, &rows, &ext.name);
    md += &format!("\n# Replay with the baseline `{}`\n\nFigures `before-*.png`.\n\n", base.name);
    md += &write_replay(&base, &before, &a.out, "before-")?;
    md += &format!("\n# Replay with the extended model `{}`\n\nFigures `after-*.png`.\n\n", ext.name);
    md += &write_replay(&ext, &after, &a.out, "after-")?;
    let meta = json!({
        "pantoscope_version": crate::VERSION,
        "command": "diagnose",
        "dataset": ds.name,
        "data_dir": ds.dir,
        "preset": base.origin,
        "overrides": a.overrides,
        "frame_template": a.frame_template,
        "backend": "cpu",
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
        "gains": gains_js,
        "extended_preset": "extended.toml",
        "extended_parameters": ext.params.iter().collect::<Vec<_>>(),
        "replay_before": replay_json(&before),
        "replay_after": replay_json(&after),
    });
    write_json(&a.out.join("report.json"), &meta)?;
    // report.md last: a folder with it is a finished diagnosis.
    write_atomic(&report, md.as_bytes())?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&meta)?);
    } else {
        println!("{}", d.summary);
        for r in &rows {
            println!("  {:<48} {:<44} {:>12} -> {}", r[0], r[1], r[2], r[3]);
        }
        println!(
            "wrote {}/{{report.md, report.json, extended.toml, atlas-extended.toml, before-*.png, after-*.png}}",
            a.out.display()
        );
    }
    Ok(())
}

pub(super) fn bench(a: DiagnoseBenchArgs) -> Result<()> {
    let all = trials::scenarios();
    let chosen: Vec<&str> =
        if a.scenarios.is_empty() { all.clone() } else { a.scenarios.iter().map(|s| s.as_str()).collect() };
    for s in &chosen {
        if !all.contains(s) {
            return Err(InputError(format!("--scenario {s}: expected one of {}", all.join(", "))).into());
        }
    }
    let t0 = Instant::now();
    let mut rows = Vec::new();
    for s in &chosen {
        for seed in 1..=a.seeds {
            let t = Instant::now();
            let (trial, d) = trials::run(s, seed, a.noise)?;
            if !a.json {
                let mut ranked: Vec<_> = d.candidates.iter().filter(|c| c.fitted.is_some()).collect();
                ranked.sort_by(|x, y| y.gain_aicc.total_cmp(&x.gain_aicc));
                let top: Vec<String> =
                    ranked.iter().take(3).map(|c| format!("{} {:.1}", c.effect, c.gain_aicc)).collect();
                println!(
                    "{:<18} seed {:>3} hidden {:>11} fitted {:>24} -> {:<26} {} ({:.1} s) chi2 {:.0} -> {:.0} calibrated, n {} [{}]",
                    s,
                    seed,
                    trial.strength.map_or("-".into(), |v| format!("{v:.4e}")),
                    trial.fitted.map_or("-".into(), |(v, sd)| format!("{v:.4e} +- {sd:.1e}")),
                    trial.outcome,
                    if trial.correct { "ok" } else { "WRONG" },
                    t.elapsed().as_secs_f64(),
                    d.baseline.chi2,
                    d.calibrated.chi2,
                    d.calibrated.n,
                    top.join(", ")
                );
            }
            rows.push(trial);
        }
    }
    let mut matrix: BTreeMap<String, BTreeMap<String, usize>> = BTreeMap::new();
    for r in &rows {
        *matrix.entry(r.scenario.clone()).or_default().entry(r.outcome.clone()).or_default() += 1;
    }
    let correct = rows.iter().filter(|r| r.correct).count();
    let meta = json!({
        "pantoscope_version": crate::VERSION,
        "command": "diagnose-bench",
        "noise_level": a.noise,
        "seeds": a.seeds,
        "correct": correct,
        "trials": rows.len(),
        "wall_s": t0.elapsed().as_secs_f64(),
        "confusion": matrix,
        "rows": rows,
    });
    if a.json {
        println!("{}", serde_json::to_string_pretty(&meta)?);
        return Ok(());
    }
    let mut cols: Vec<String> = matrix.values().flat_map(|m| m.keys().cloned()).collect();
    cols.sort();
    cols.dedup();
    println!("\nconfusion matrix (rows: hidden scenario, expected outcome in brackets; columns: what diagnose named)");
    let labels: Vec<String> =
        chosen.iter().map(|s| format!("{s} [{}]", trials::expected(s).unwrap_or("no cause"))).collect();
    let w0 = labels.iter().map(|l| l.len()).max().unwrap_or(8).max(19);
    let widths: Vec<usize> = cols.iter().map(|c| c.len().max(3)).collect();
    print!("{:<w0$}", "scenario [expected]");
    for (c, w) in cols.iter().zip(&widths) {
        print!("  {c:>w$}");
    }
    println!();
    for (s, label) in chosen.iter().zip(&labels) {
        print!("{label:<w0$}");
        for (c, w) in cols.iter().zip(&widths) {
            print!("  {:>w$}", matrix.get(*s).and_then(|m| m.get(c)).copied().unwrap_or(0));
        }
        println!();
    }
    println!("\n{correct} of {} trials correct, {:.1} s wall", rows.len(), t0.elapsed().as_secs_f64());
    Ok(())
}
