//! One variant's time history: the CPU kernel in f64 with every step's end recorded (or every
//! `every`-th), as `simulate` writes it, `synth` measures it and the diagnosis replays it. The
//! recorder is [`record`]; [`History::write_csv`] and [`History::figure`] are its outputs.

use crate::io::Cell;
use crate::model::System;
use crate::render::{Figure, Panel, Series, Strip, BLUE, RED};
use crate::sim::batch::BatchError;
use crate::sim::kernel::{accelerations, run_block, CONTACT};
use crate::sim::{classify, Batch, Outcome, RunConfig};

/// What a step's end shows, as a rig's sensors would.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HistorySample {
    pub t_s: f64,
    pub contact_force_n: f64,
    pub penetration_m: f64,
    pub in_contact: bool,
    pub friction_force_n: f64,
    /// Strip accelerations at the contact point, vertical and along the travel (NaN unless
    /// recorded with accelerations).
    pub accel_z_m_per_s2: f64,
    pub accel_x_m_per_s2: f64,
    /// Joint forces between pan-head and frame (the seed's transducers).
    pub joint_fx_n: f64,
    pub joint_fz_n: f64,
}

/// What to record.
#[derive(Debug, Clone, Copy)]
pub struct Recording {
    /// Keep every `every`-th step's end (1: all).
    pub every: u32,
    /// Also evaluate the strip accelerations (one more right-hand side per kept sample).
    pub accelerations: bool,
}

impl Recording {
    pub const ALL: Recording = Recording { every: 1, accelerations: true };
}

/// A recorded run: the samples, the run's outcome and its protocol.
#[derive(Debug, Clone)]
pub struct History {
    pub samples: Vec<HistorySample>,
    pub outcome: Outcome,
    pub run: RunConfig,
}

/// What a rig records of one variant of a batch: contact force, contact state and joint forces
/// at the times of [`record_batch`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    pub contact_force_n: Vec<f64>,
    pub lost: Vec<bool>,
    pub joint_fx_n: Vec<f64>,
    pub joint_fz_n: Vec<f64>,
    /// Strip accelerations at the contact point, vertical and along the travel (empty unless
    /// asked for).
    pub accel_z_m_per_s2: Vec<f64>,
    pub accel_x_m_per_s2: Vec<f64>,
    /// The state turned non-finite or left the physical range (the record is meaningless).
    pub failed: bool,
}

/// Lanes of a block of [`record_batch`] (one 256-bit vector of f64).
const TRACE_LANES: usize = 4;

/// Where a recording reads its accelerations: per variant, the (horizontal, vertical)
/// displacement rows of the accelerometer's point, padded like the batch's systems
/// ([`crate::model::System::point_rows`], [`crate::sim::batch::pad`]).
pub type AccelRows = [crate::sim::batch::Vec8; 2];

/// The strip rows (the contact point's `h` and `g`) of every variant of `batch`.
pub fn strip_rows(batch: &Batch) -> Vec<AccelRows> {
    batch.variants.iter().map(|v| [batch.systems[v.sys as usize].h, batch.systems[v.sys as usize].g]).collect()
}

/// Record every variant of `batch`, keeping every `every`-th step's end: the batched form of
/// [`record`], on the CPU kernel in f64 (blocks of 4 SIMD lanes, spread over all cores), which
/// the diagnosis runs its time-history features on. Returns the sample times (s, shared by all
/// variants: `j * every * dt` for `j = 1..`) and one trace per variant, in order. A lane's
/// arithmetic does not depend on its block, so a trace does not depend on the batch it ran in.
/// With `accel`, one [`AccelRows`] per variant, the traces carry accelerations read there.
pub fn record_batch(batch: &Batch, cfg: &RunConfig, every: u32, accel: Option<&[AccelRows]>) -> (Vec<f64>, Vec<Trace>) {
    use rayon::prelude::*;
    let every = every.max(1);
    let kept = (cfg.steps / every) as usize;
    let times: Vec<f64> = (1..=kept).map(|j| (j as u64 * every as u64) as f64 * cfg.dt).collect();
    if let Some(rows) = accel {
        assert_eq!(rows.len(), batch.variants.len(), "one accelerometer row pair per variant");
    }
    let traces = batch
        .variants
        .par_chunks(TRACE_LANES)
        .enumerate()
        .flat_map_iter(|(ci, chunk)| {
            let vars: [&crate::sim::VarData; TRACE_LANES] = std::array::from_fn(|l| &chunk[l.min(chunk.len() - 1)]);
            let systems: [&crate::sim::SysData; TRACE_LANES] =
                std::array::from_fn(|l| &batch.systems[vars[l].sys as usize]);
            let mut out: Vec<Trace> = (0..TRACE_LANES)
                .map(|_| Trace {
                    contact_force_n: Vec::with_capacity(kept),
                    lost: Vec::with_capacity(kept),
                    joint_fx_n: Vec::with_capacity(kept),
                    joint_fz_n: Vec::with_capacity(kept),
                    accel_z_m_per_s2: Vec::new(),
                    accel_x_m_per_s2: Vec::new(),
                    failed: false,
                })
                .collect();
            let acc = run_block::<f64, TRACE_LANES>(&systems, &vars, cfg, |k, s, v, x, smp| {
                if (k + 1) % every != 0 {
                    return;
                }
                if let Some(rows) = accel {
                    let qdd = accelerations(s, v, smp.t, x, &smp.mode);
                    for (l, tr) in out.iter_mut().enumerate() {
                        let [h, g] = &rows[(ci * TRACE_LANES + l).min(batch.variants.len() - 1)];
                        tr.accel_z_m_per_s2.push((0..8).map(|i| g[i] * qdd[i][l]).sum());
                        tr.accel_x_m_per_s2.push((0..8).map(|i| h[i] * qdd[i][l]).sum());
                    }
                }
                for (l, tr) in out.iter_mut().enumerate() {
                    tr.contact_force_n.push(smp.fc[l]);
                    tr.lost.push(smp.mode[l] != CONTACT);
                    tr.joint_fx_n.push(smp.f_x[l]);
                    tr.joint_fz_n.push(smp.f_z[l]);
                }
            });
            for (tr, a) in out.iter_mut().zip(&acc) {
                tr.failed = a.status != 0;
            }
            out.truncate(chunk.len());
            out
        })
        .collect();
    (times, traces)
}

/// Integrate one system from its standard start (static sliding state plus the least-stable
/// mode, [`crate::sim`]) under `cfg`, recording samples as asked.
pub fn record(sys: &System, cfg: &RunConfig, rec: Recording) -> Result<History, BatchError> {
    let batch = Batch::from_systems(std::slice::from_ref(sys), cfg)?;
    let (g, h) = (&batch.systems[0].g, &batch.systems[0].h);
    let mut samples = Vec::with_capacity((cfg.steps / rec.every.max(1)) as usize + 1);
    let acc = run_block::<f64, 1>(&[&batch.systems[0]], &[&batch.variants[0]], cfg, |k, s, v, x, smp| {
        if k % rec.every.max(1) != 0 {
            return;
        }
        let (zz, xx) = if rec.accelerations {
            let qdd = accelerations(s, v, smp.t, x, &[smp.mode[0]]);
            ((0..8).map(|i| g[i] * qdd[i][0]).sum(), (0..8).map(|i| h[i] * qdd[i][0]).sum())
        } else {
            (f64::NAN, f64::NAN)
        };
        samples.push(HistorySample {
            t_s: smp.t,
            contact_force_n: smp.fc[0],
            penetration_m: smp.y[0],
            in_contact: smp.mode[0] == CONTACT,
            friction_force_n: smp.f_friction[0],
            accel_z_m_per_s2: zz,
            accel_x_m_per_s2: xx,
            joint_fx_n: smp.f_x[0],
            joint_fz_n: smp.f_z[0],
        });
    });
    Ok(History { samples, outcome: classify(&acc[0], cfg), run: *cfg })
}

/// CSV columns of [`History::write_csv`].
pub const HISTORY_COLUMNS: [&str; 9] = [
    "t_s",
    "contact_force_n",
    "penetration_m",
    "in_contact",
    "friction_force_n",
    "strip_accel_z_m_per_s2",
    "strip_accel_x_m_per_s2",
    "joint_fx_n",
    "joint_fz_n",
];

impl History {
    /// Write the samples as a CSV, row by row (the format `mu-estimate --history` and the
    /// dataset loader read).
    pub fn write_csv(&self, path: &std::path::Path) -> anyhow::Result<()> {
        let mut csv = crate::io::CsvFile::create(path, &HISTORY_COLUMNS)?;
        for s in &self.samples {
            csv.row(&[
                Cell::F(s.t_s),
                Cell::F(s.contact_force_n),
                Cell::F(s.penetration_m),
                Cell::I(s.in_contact as i64),
                Cell::F(s.friction_force_n),
                Cell::F(s.accel_z_m_per_s2),
                Cell::F(s.accel_x_m_per_s2),
                Cell::F(s.joint_fx_n),
                Cell::F(s.joint_fz_n),
            ])?;
        }
        csv.finish()
    }

    /// Contact force with the contact-loss strip above it (its own yes/no indicator, not a
    /// trace in newtons), strip accelerations and joint forces, like the seed's Figs. 5/11.
    pub fn figure(&self, title: String) -> Figure {
        let pts = |f: &dyn Fn(&HistorySample) -> f64| -> Vec<(f64, f64)> {
            self.samples.iter().map(|s| (s.t_s, f(s))).collect()
        };
        let line = |pts: Vec<(f64, f64)>, label: &str, color| Series {
            label: Some(label.into()),
            points: pts,
            color,
            width: 1,
        };
        Figure {
            title,
            width: 1200,
            height: 1200,
            panels: vec![
                Panel {
                    title: "contact force; the strip above is filled where contact is lost".into(),
                    x_label: "time [s]".into(),
                    y_label: "contact force f_c [N]".into(),
                    series: vec![line(pts(&|s| s.contact_force_n), "contact force", BLUE)],
                    strips: vec![Strip { label: "contact lost".into(), spans: self.lost_spans(), color: RED }],
                    ..Default::default()
                },
                Panel {
                    title: "strip accelerations at the contact point".into(),
                    x_label: "time [s]".into(),
                    y_label: "acceleration [m/s²]".into(),
                    series: vec![
                        line(pts(&|s| s.accel_z_m_per_s2), "vertical", BLUE),
                        line(pts(&|s| s.accel_x_m_per_s2), "horizontal (travel)", RED),
                    ],
                    ..Default::default()
                },
                Panel {
                    title: "joint forces between pan-head and frame (transducers)".into(),
                    x_label: "time [s]".into(),
                    y_label: "force [N]".into(),
                    series: vec![line(pts(&|s| s.joint_fx_n), "f_x", RED), line(pts(&|s| s.joint_fz_n), "f_z", BLUE)],
                    hline: Some(0.0),
                    ..Default::default()
                },
            ],
        }
    }

    /// The stretches of time `(from, to)` with contact lost: from the first separated sample to
    /// the next sample in contact (the run's end for a loss that lasts).
    pub fn lost_spans(&self) -> Vec<(f64, f64)> {
        let mut out: Vec<(f64, f64)> = Vec::new();
        let mut open: Option<f64> = None;
        for s in &self.samples {
            match (s.in_contact, open) {
                (false, None) => open = Some(s.t_s),
                (true, Some(t0)) => {
                    out.push((t0, s.t_s));
                    open = None;
                }
                _ => {}
            }
        }
        if let (Some(t0), Some(last)) = (open, self.samples.last()) {
            out.push((t0, last.t_s));
        }
        out
    }

    /// The samples' separated flags (true where contact is lost).
    pub fn lost(&self) -> Vec<bool> {
        self.samples.iter().map(|s| !s.in_contact).collect()
    }
}

/// `pantoscope simulate`: one variant of `model` recorded at every step, written to `out` as
/// `history.csv`, `history.png` and `outcome.json` (returned as well).
pub fn simulate(
    model: &crate::model::Model,
    cfg: &RunConfig,
    out: &std::path::Path,
) -> anyhow::Result<(History, serde_json::Value)> {
    let sys = model.system()?;
    let h = record(&sys, cfg, Recording::ALL)?;
    let set = crate::io::OutputSet::begin(out)?;
    let out = set.dir();
    h.write_csv(&out.join("history.csv"))?;
    let o = &h.outcome;
    let title = format!(
        "{}: mu = {}, V = {} m/s — {} ({:.2} Hz, contact loss {:.1} % of the last third)",
        model.name,
        model.params.get("mu"),
        model.params.get("speed_m_per_s"),
        o.class.label(),
        o.frequency_hz,
        100.0 * o.contact_loss_fraction
    );
    crate::io::write_atomic(&out.join("history.png"), &crate::render::render_png(&h.figure(title.clone()))?)?;
    let meta = serde_json::json!({
        "provenance": crate::io::Provenance::new("simulate", model),
        "backend": "cpu scalar (history recorder)",
        "run": cfg,
        "outcome": o,
        "files": ["history.csv", "history.png", "outcome.json", "index.html"],
    });
    crate::io::write_json(&out.join("outcome.json"), &meta)?;
    crate::render::viewer::write_folder_page(out, &format!("simulate: {}", model.name), vec![title])?;
    set.commit()?;
    Ok((h, meta))
}
