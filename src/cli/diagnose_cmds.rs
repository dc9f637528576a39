//! `diagnose` and `diagnose-bench`: what a model gets wrong against measured data, and which
//! missing physics explains it.

use anyhow::Result;
use serde_json::json;

use super::progress::Reporter;
use super::{wrote, DiagnoseArgs, DiagnoseBenchArgs};
use pantoscope::diagnose::diagnosis::Options;
use pantoscope::diagnose::{dataset, report};
use pantoscope::model::preset;
use pantoscope::validation::trials;

pub(super) fn diagnose(a: DiagnoseArgs) -> Result<()> {
    let (ds, mut base) = match &a.preset {
        // The given preset replaces the dataset's, which is then not loaded.
        Some(p) => {
            let m = preset::load(p)?;
            (dataset::load_with(&a.data, Some(&m))?, m)
        }
        None => {
            let ds = dataset::load(&a.data)?;
            let m = ds.preset.clone();
            (ds, m)
        }
    };
    preset::apply_overrides(&mut base, &a.overrides)?;
    // A bar per stage on a terminal, stage lines otherwise (a rig dataset takes a minute or more).
    let progress: pantoscope::diagnose::diagnosis::Progress = std::sync::Arc::new(Reporter::new("diagnose"));
    let opts = Options { frame_template: a.frame_template.clone(), progress: Some(progress), ..Default::default() };
    let r = report::write_diagnosis(&ds, &base, &a.overrides, &opts, &a.out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r.meta)?);
    } else {
        println!("{}", r.diagnosis.summary);
        for t in &r.diagnosis.next_tests {
            println!("{}", t.text());
        }
        for g in &r.gains {
            println!("  {:<48} {:<44} {:>12} -> {}", g[0], g[1], g[2], g[3]);
        }
        println!("{}", wrote(&a.out));
    }
    Ok(())
}

pub(super) fn bench(a: DiagnoseBenchArgs) -> Result<()> {
    if a.seeds == 0 {
        return Err(pantoscope::InputError("--seeds 0: expected at least one seed per scenario".into()).into());
    }
    let quiet = a.json;
    let b = trials::bench(
        a.layout,
        &a.scenarios,
        a.first_seed..=a.first_seed + a.seeds.saturating_sub(1),
        a.noise,
        |t, d, secs| {
            // Progress goes to stderr under --json, so a long bench shows each trial as it ends.
            if quiet {
                eprintln!("{}", trials::trial_line(t, d, secs));
            } else {
                println!("{}", trials::trial_line(t, d, secs));
            }
        },
    )?;
    if a.json {
        let meta = json!({
            "pantoscope_version": pantoscope::VERSION,
            "command": "diagnose-bench",
            "layout": b.layout,
            "noise_level": b.noise_level,
            "seeds": b.seeds,
            "scenarios": b.scenarios,
            "correct": b.correct,
            "trials": b.rows.len(),
            "wall_s": b.wall_s,
            "confusion": b.confusion,
            "rows": b.rows,
        });
        println!("{}", serde_json::to_string_pretty(&meta)?);
        return Ok(());
    }
    println!("\nconfusion matrix (rows: hidden scenario, expected outcome in brackets; columns: what diagnose named)");
    print!("{}", b.confusion_table());
    println!("\n{} of {} trials correct, {:.1} s wall", b.correct, b.rows.len(), b.wall_s);
    Ok(())
}
