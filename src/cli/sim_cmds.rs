//! `simulate` and `bench`: the time-integration commands.

use anyhow::Result;
use serde_json::json;

use super::{BenchArgs, InputError, ScanArgs, SimulateArgs};
use crate::io::{write_atomic, write_json, Cell, Csv, Provenance};
use crate::render::{self, Figure, Panel, Series, BLUE, RED};
use crate::sim::kernel::{accelerations, run_block, CONTACT, SEPARATED};
use crate::sim::{classify, Batch, RunConfig};

pub(super) fn simulate(a: SimulateArgs) -> Result<()> {
    let model = a.model.load()?;
    crate::sim::check_run(a.t_end, a.dt).map_err(|e| InputError(format!("--t/--dt: {e}")))?;
    if !(a.kick > 0.0 && a.kick < 1.0) {
        return Err(InputError(format!("--kick {}: expected a velocity in (0, 1) m/s", a.kick)).into());
    }
    let sys = model.system()?;
    let mut cfg = RunConfig::new(a.t_end, a.dt);
    cfg.kick_m_per_s = a.kick;
    let batch = Batch::from_systems(std::slice::from_ref(&sys), &cfg)?;
    let (g, h) = (&batch.systems[0].g, &batch.systems[0].h);
    let mut csv = Csv::new(&[
        "t_s",
        "contact_force_n",
        "penetration_m",
        "in_contact",
        "friction_force_n",
        "strip_accel_z_m_per_s2",
        "strip_accel_x_m_per_s2",
        "joint_fx_n",
        "joint_fz_n",
    ]);
    let (mut fc, mut loss, mut az, mut ax, mut fx, mut fz) = (vec![], vec![], vec![], vec![], vec![], vec![]);
    let acc = run_block::<f64, 1>(&[&batch.systems[0]], &[&batch.variants[0]], &cfg, |_, s, v, x, smp| {
        let qdd = accelerations(s, v, smp.t, x, &[smp.mode]);
        let zz: f64 = (0..8).map(|i| g[i] * qdd[i][0]).sum();
        let xx: f64 = (0..8).map(|i| h[i] * qdd[i][0]).sum();
        csv.row(&[
            Cell::F(smp.t),
            Cell::F(smp.fc),
            Cell::F(smp.y),
            Cell::I((smp.mode == CONTACT) as i64),
            Cell::F(smp.f_friction),
            Cell::F(zz),
            Cell::F(xx),
            Cell::F(smp.f_x),
            Cell::F(smp.f_z),
        ]);
        fc.push((smp.t, smp.fc));
        loss.push((smp.t, if smp.mode == SEPARATED { 1.0 } else { 0.0 }));
        az.push((smp.t, zz));
        ax.push((smp.t, xx));
        fx.push((smp.t, smp.f_x));
        fz.push((smp.t, smp.f_z));
    });
    let outcome = classify(&acc[0], &cfg);
    std::fs::create_dir_all(&a.out)?;
    csv.write(&a.out.join("history.csv"))?;
    let peak = fc.iter().map(|p| p.1).fold(1.0, f64::max);
    let line =
        |pts: Vec<(f64, f64)>, label: &str, color| Series { label: Some(label.into()), points: pts, color, width: 1 };
    let fig = Figure {
        title: format!(
            "{}: mu = {}, V = {} m/s — {} ({:.2} Hz, contact loss {:.1} %)",
            model.name,
            model.params.get("mu"),
            model.params.get("speed_m_per_s"),
            outcome.class.label(),
            outcome.frequency_hz,
            100.0 * outcome.contact_loss_fraction
        ),
        width: 1200,
        height: 1200,
        panels: vec![
            Panel {
                title: "contact force; contact lost where the red band is up".into(),
                x_label: "time [s]".into(),
                y_label: "force [N]".into(),
                series: vec![
                    line(fc, "contact force", BLUE),
                    line(loss.iter().map(|p| (p.0, -0.1 * peak + 0.08 * peak * p.1)).collect(), "contact loss", RED),
                ],
                ..Default::default()
            },
            Panel {
                title: "strip accelerations at the contact point".into(),
                x_label: "time [s]".into(),
                y_label: "acceleration [m/s²]".into(),
                series: vec![line(az, "vertical", BLUE), line(ax, "horizontal (travel)", RED)],
                ..Default::default()
            },
            Panel {
                title: "joint forces between pan-head and frame (transducers)".into(),
                x_label: "time [s]".into(),
                y_label: "force [N]".into(),
                series: vec![line(fx, "f_x", RED), line(fz, "f_z", BLUE)],
                hline: Some(0.0),
                ..Default::default()
            },
        ],
    };
    write_atomic(&a.out.join("history.png"), &render::render_png(&fig)?)?;
    let meta = json!({
        "provenance": Provenance::new("simulate", &model),
        "backend": "cpu scalar (history recorder)",
        "run": cfg,
        "outcome": outcome,
        "files": ["history.csv", "history.png"],
    });
    write_json(&a.out.join("outcome.json"), &meta)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&meta)?);
        return Ok(());
    }
    let o = &outcome;
    println!("{} ({}), mu = {}, {} s at dt = {} s", model.name, model.origin, model.params.get("mu"), a.t_end, a.dt);
    println!("  class:                 {}", o.class.label());
    println!("  envelope growth rate:  {:.3} 1/s (before contact loss)", o.growth_rate_per_s);
    println!("  dominant frequency:    {:.3} Hz", o.frequency_hz);
    println!("  contact-loss fraction: {:.3} (last third of the run)", o.contact_loss_fraction);
    println!("  first contact loss:    {:.3} s", o.first_contact_loss_s);
    println!("  peak contact force:    {:.1} N", o.peak_contact_force_n);
    println!("  largest gap:           {:.3} mm", o.largest_gap_m * 1e3);
    println!("  mu from joint forces:  {:.4}", o.mu_estimate);
    println!("wrote {}/history.csv, history.png, outcome.json", a.out.display());
    Ok(())
}

pub(super) fn bench(a: BenchArgs) -> Result<()> {
    let model = crate::model::preset::load(&a.preset)?;
    if a.variants == 0 || a.steps < 100 {
        return Err(InputError("--variants must be > 0 and --steps >= 100".into()).into());
    }
    let report = crate::bench::run(&model, a.variants, a.steps, a.allow_software_gpu)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!(
        "bench: {} ({} DOF), {} variants x {} steps, {:.0} flops per variant-step",
        model.name,
        model.system()?.ndof(),
        a.variants,
        a.steps,
        report.flops_per_step
    );
    println!("{:<58} {:>12} {:>16} {:>9} {:>12}", "backend", "seconds", "variant-steps/s", "GFLOP/s", "vs scalar");
    for r in &report.rows {
        println!(
            "{:<58} {:>12.3} {:>16.3e} {:>9.2} {:>11.1}x",
            r.backend, r.seconds, r.variant_steps_per_s, r.gflops, r.ratio_to_scalar_f64
        );
    }
    for n in &report.notes {
        println!("note: {n}");
    }
    Ok(())
}

pub(super) fn scan(a: ScanArgs) -> Result<()> {
    let model = a.model.load()?;
    let pi = a.path.resolve(&model)?;
    let key = model.params.spec(pi).key;
    if !(2..=1_000_000).contains(&a.count) {
        return Err(InputError(format!("--count {}: expected 2..=1000000", a.count)).into());
    }
    crate::sim::check_run(a.t_end, a.dt).map_err(|e| InputError(format!("--t/--dt: {e}")))?;
    let (from, to) = (a.path.from, a.path.to);
    let values: Vec<f64> = (0..a.count).map(|i| from + (to - from) * i as f64 / (a.count - 1) as f64).collect();
    let models = values
        .iter()
        .map(|&v| model.with(key, v).map_err(|e| InputError(format!("--from/--to: {e}"))))
        .collect::<Result<Vec<_>, _>>()?;
    let systems = models.iter().map(|m| m.system()).collect::<Result<Vec<_>, _>>()?;
    let backend = a.backend.select()?;
    eprintln!("pantoscope: integrating {} variants on {}", systems.len(), backend.name());
    let cfg = RunConfig::new(a.t_end, a.dt);
    let batch = Batch::from_systems(&systems, &cfg)?;
    let t0 = std::time::Instant::now();
    let acc = backend.run(&batch, &cfg)?;
    let seconds = t0.elapsed().as_secs_f64();
    let mut header = vec![key, "linear_re_max_per_s", "linear_frequency_hz", "class"];
    header.extend(crate::sim::OUTCOME_COLUMNS);
    header.push("first_contact_loss_s");
    let mut csv = Csv::new(&header);
    let mut rows = Vec::new();
    let (mut lin_pts, mut nl_pts, mut loss_pts) = (vec![], vec![], vec![]);
    for ((v, s), acc) in values.iter().zip(&systems).zip(&acc) {
        let modal = crate::linear::modes(s)?;
        let least = modal.least_stable();
        let o = classify(acc, &cfg);
        let mut row =
            vec![Cell::F(*v), Cell::F(least.lambda.re), Cell::F(least.frequency_hz()), Cell::S(o.class.key().into())];
        row.extend(o.values().map(Cell::F));
        row.push(Cell::F(o.first_contact_loss_s));
        csv.row(&row);
        lin_pts.push((*v, least.lambda.re));
        nl_pts.push((*v, o.growth_rate_per_s));
        loss_pts.push((*v, o.contact_loss_fraction));
        rows.push((*v, least.lambda.re, o));
    }
    std::fs::create_dir_all(&a.out)?;
    csv.write(&a.out.join("scan.csv"))?;
    let unit = model.params.spec(pi).unit;
    let x_label = if unit == "-" { key.to_string() } else { format!("{key} [{unit}]") };
    let fig = Figure {
        title: format!("{}: linear vs nonlinear along {key} ({})", model.name, backend.name()),
        width: 1000,
        height: 800,
        panels: vec![
            Panel {
                title: "growth rate: linear Re(λ)max vs envelope growth before contact loss".into(),
                x_label: x_label.clone(),
                y_label: "growth rate [1/s]".into(),
                series: vec![
                    Series { label: Some("linear Re(λ)max".into()), points: lin_pts, color: BLUE, width: 2 },
                    Series { label: Some("time integration".into()), points: nl_pts, color: RED, width: 2 },
                ],
                hline: Some(0.0),
                ..Default::default()
            },
            Panel {
                title: "contact-loss fraction (last third of each run)".into(),
                x_label,
                y_label: "fraction of time without contact".into(),
                series: vec![Series { label: None, points: loss_pts, color: RED, width: 2 }],
                y_range: Some((0.0, 1.0)),
                ..Default::default()
            },
        ],
    };
    write_atomic(&a.out.join("scan.png"), &render::render_png(&fig)?)?;
    let mut prov = Provenance::new("scan", &model);
    prov.precision = backend.precision().label();
    let meta = json!({
        "provenance": prov,
        "backend": backend.name(),
        "param": key,
        "values": values,
        "run": cfg,
        "integration_seconds": seconds,
        "outcomes": rows.iter().map(|r| r.2).collect::<Vec<_>>(),
        "files": ["scan.csv", "scan.png"],
    });
    write_json(&a.out.join("scan.json"), &meta)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&meta)?);
        return Ok(());
    }
    println!("{:>12} {:>10} {:>24} {:>10} {:>8} {:>9}", key, "Re(λ)max", "class", "growth", "loss", "f [Hz]");
    for (v, re, o) in &rows {
        println!(
            "{:>12.5} {:>10.3} {:>24} {:>10.3} {:>8.3} {:>9.3}",
            v,
            re,
            o.class.label(),
            o.growth_rate_per_s,
            o.contact_loss_fraction,
            o.frequency_hz
        );
    }
    println!(
        "{} variants in {:.2} s on {}; wrote {}/scan.csv, scan.png, scan.json",
        rows.len(),
        seconds,
        backend.name(),
        a.out.display()
    );
    Ok(())
}
