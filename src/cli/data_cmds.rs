//! `mu-estimate`: the measured-data commands.

use anyhow::Result;

use super::{wrote, InputError, MuEstimateArgs, ReplayArgs, SynthArgs};
use pantoscope::diagnose::dataset::{self, History};
use pantoscope::diagnose::{mu, report, synth};

pub(super) fn mu_estimate(a: MuEstimateArgs) -> Result<()> {
    let histories: Vec<History> = match (&a.source.data, &a.source.history) {
        (Some(dir), _) => dataset::load(dir)?.histories,
        (_, Some(path)) => {
            let name = path.display().to_string();
            let text = pantoscope::io::read_input(path, pantoscope::io::DATA_INPUT_LIMIT)
                .map_err(|e| InputError(format!("{name}: cannot read: {e}")))?;
            vec![dataset::parse_history(&name, &text)?]
        }
        _ => unreachable!("clap requires one source"),
    };
    let r = mu::write_estimates(&histories, a.out.as_deref())?;
    for f in &r.skipped {
        eprintln!("pantoscope: {f}: no joint forces (joint_fx_n, joint_fz_n): skipped");
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r.meta)?);
        return Ok(());
    }
    for (h, m) in &r.results {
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
    if let Some(out) = &a.out {
        println!("{}", wrote(out));
    }
    Ok(())
}

pub(super) fn synth(a: SynthArgs) -> Result<()> {
    let model = a.model.load()?;
    let n = synth::write_with_effects(
        &model,
        &a.model.preset,
        &a.model.overrides,
        &a.effects,
        &synth::Written {
            layout: a.layout,
            installed: &a.installed,
            level: a.noise,
            seed: a.seed,
            accelerometer: a.accelerometer.into(),
        },
        a.compare_with.as_deref(),
        &a.out,
    )?;
    println!("{} ({} effects, noise level {}, seed {})", wrote(&a.out), n, a.noise, a.seed);
    Ok(())
}

pub(super) fn replay(a: ReplayArgs) -> Result<()> {
    let (ds, mut model) = match &a.preset {
        // The given preset replaces the dataset's, which is then not loaded.
        Some(p) => {
            let m = pantoscope::model::preset::load(p)?;
            (dataset::load_with(&a.data, Some(&m))?, m)
        }
        None => {
            let ds = dataset::load(&a.data)?;
            let m = ds.preset.clone();
            (ds, m)
        }
    };
    pantoscope::model::preset::apply_overrides(&mut model, &a.overrides)?;
    let (md, meta) = report::write_replay_report(&ds, &model, &a.out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&meta)?);
    } else {
        print!("{md}");
        println!("{}", wrote(&a.out));
    }
    Ok(())
}
