//! Synthetic datasets: a model (with chosen effects switched on) measured as a rig would
//! measure it, with seeded noise, written in the format of `docs/data-format.md`. This is how
//! tests hide an effect in data.
//!
//! Experiments written:
//! - `frf.csv`: free accelerance at the strip, 120 log-spaced points 0.5-30 Hz; magnitude noise
//!   log-normal with `frf_db`, phase noise `6.6 frf_db` degrees (the phase error of a 1 dB
//!   magnitude error of a complex Gaussian);
//! - `frf_contact.csv`: accelerance pressed against a wire at rest (no friction), 150 log-spaced
//!   points 5-500 Hz, up to the contact resonance, same noise;
//! - `frf_pitch.csv`: free, force at the contact point, response at `strip@200` (200 mm ahead
//!   of the pan-head joint line), 150 log-spaced points 0.5-120 Hz, past the pitch mode;
//! - `campaign.csv`: signed mu from -1.2 to 1.2 in steps of 0.1 (0 left out) at the preset's
//!   speed and again at the creep speed [`CREEP_SPEED_M_PER_S`] (a `speed_m_per_s` column),
//!   observed stable or unstable from the model's least-stable mode, the reported mu scattered
//!   by `mu`, the frequency of unstable points by `frequency_hz`;
//! - `run_kb.csv`: a knuckle-backward run at mu = -0.9 (6 s, sampled at 1 kHz) with joint forces,
//!   contact force and contact loss, and the strip's acceleration, forces noisy by `force_n`.
//!
//! Noise at level L: frf_db = 0.5 L, mu = 0.03 L, force_n = 2 L, frequency_hz = 0.1 L, accel 0.5 L m/s^2.

use std::path::Path;

use anyhow::{Context, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::dataset::{Condition, Location};
use super::replay::test_system;
use crate::io::{write_atomic, Cell, Csv};
use crate::linear;
use crate::model::{preset, Model};
use crate::sim::history::{self, Recording};
use crate::sim::RunConfig;

/// Creep speed of the second stability campaign, m/s (about 1 km/h): where friction that rises
/// at low sliding speed (Stribeck) shows in the linear stability.
pub const CREEP_SPEED_M_PER_S: f64 = 0.3;

/// One synthetic excitation test, force at the contact point.
struct FrfTest {
    file: &'static str,
    output: &'static str,
    condition: Condition,
    f_lo_hz: f64,
    f_hi_hz: f64,
    count: usize,
}

const FRF_TESTS: &[FrfTest] = &[
    // The frame and suspension modes, free.
    FrfTest { file: "frf.csv", output: "strip", condition: Condition::Free, f_lo_hz: 0.5, f_hi_hz: 30.0, count: 120 },
    // Pressed against a wire at rest up to the contact resonance (a hammer test): the
    // contact's stiffness and damping.
    FrfTest {
        file: "frf_contact.csv",
        output: "strip",
        condition: Condition::Contact,
        f_lo_hz: 5.0,
        f_hi_hz: 500.0,
        count: 150,
    },
    // Response 200 mm ahead of the joint line, past the pitch mode: a force off the joint line
    // (a contact offset) excites the pitch, which a response at the contact alone hardly shows.
    FrfTest {
        file: "frf_pitch.csv",
        output: "strip@200",
        condition: Condition::Free,
        f_lo_hz: 0.5,
        f_hi_hz: 120.0,
        count: 150,
    },
];

/// Largest noise level `synth` writes: every sigma stays one a rig could report, and every
/// value one the dataset loader admits.
pub const MAX_NOISE_LEVEL: f64 = 10.0;

/// Noise of a synthetic dataset at level `level`.
pub fn noise_at(level: f64) -> super::dataset::Noise {
    super::dataset::Noise {
        frf_db: Some(0.5 * level),
        frf_phase_deg: Some(3.3 * level),
        mu: Some(0.03 * level),
        force_n: Some(2.0 * level),
        joint_force_n: Some(2.0 * level),
        accel_m_per_s2: Some(0.5 * level),
        frequency_hz: Some(0.1 * level),
    }
}

fn gauss(rng: &mut ChaCha8Rng, sd: f64) -> f64 {
    if sd > 0.0 {
        Normal::new(0.0, sd).expect("sd > 0").sample(rng)
    } else {
        0.0
    }
}

/// Write a dataset measured from `model` into `dir` (created); `preset_ref` is what its
/// dataset.toml names as the model to compare with.
pub fn write(model: &Model, preset_ref: &str, level: f64, seed: u64, dir: &Path) -> Result<()> {
    if !(0.0..=MAX_NOISE_LEVEL).contains(&level) {
        return Err(crate::error::InputError(format!(
            "--noise {}: expected a level in [0, {MAX_NOISE_LEVEL}] (1 = typical rig noise; beyond {MAX_NOISE_LEVEL} the \
             FRF noise alone is {} dB and the campaign's mu scatter {}, which no rig reports)",
            crate::io::num(level),
            0.5 * MAX_NOISE_LEVEL,
            0.03 * MAX_NOISE_LEVEL
        ))
        .into());
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = noise_at(level);
    let (sd_db, sd_mu, sd_f) = (noise.frf_db.unwrap_or(0.0), noise.mu.unwrap_or(0.0), noise.force_n.unwrap_or(0.0));
    let sd_hz = noise.frequency_hz.unwrap_or(0.0);
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;

    let mut frf_toml = String::new();
    for t in FRF_TESTS {
        let (sys, config) = test_system(model, t.condition).map_err(anyhow::Error::msg)?;
        let freqs = linear::frf::log_frequencies(t.f_lo_hz, t.f_hi_hz, t.count);
        let (input, output) = (Location::Contact, Location::parse(t.output).expect("bundled locations parse"));
        let pts = linear::frf::frf_between(&sys, config, &input.row(&sys), &output.row(&sys), &freqs)?;
        let mut frf = Csv::new(&["frequency_hz", "magnitude", "phase_deg"]);
        for p in &pts {
            let mag = p.magnitude * 10f64.powf(gauss(&mut rng, sd_db) / 20.0);
            frf.row(&[Cell::F(p.frequency_hz), Cell::F(mag), Cell::F(p.phase_deg + gauss(&mut rng, 6.6 * sd_db))]);
        }
        frf.write(&dir.join(t.file))?;
        frf_toml += &format!(
            "[[frf]]\nfile = {:?}\ninput = \"strip\"\noutput = {:?}\nquantity = \"accelerance\"\ncondition = {:?}\n\n",
            t.file,
            t.output,
            match t.condition {
                Condition::Free => "free",
                Condition::Contact => "contact",
            }
        );
    }

    let mut camp = Csv::new(&["mu", "speed_m_per_s", "observed", "frequency_hz"]);
    for (speed, k) in [model.params.get("speed_m_per_s"), CREEP_SPEED_M_PER_S]
        .into_iter()
        .flat_map(|v| (-12..=12).filter(|k| *k != 0).map(move |k| (v, k)))
    {
        let mu = k as f64 / 10.0;
        let m = model.with("mu", mu).and_then(|m| m.with("speed_m_per_s", speed)).map_err(anyhow::Error::msg)?;
        let modes = linear::modes(&m.system()?)?;
        let least = modes.least_stable();
        let unstable = least.lambda.re > 0.0;
        let f = if unstable { Cell::F(least.frequency_hz() + gauss(&mut rng, sd_hz)) } else { Cell::S(String::new()) };
        let observed = if unstable { "unstable" } else { "stable" };
        camp.row(&[Cell::F(mu + gauss(&mut rng, sd_mu)), Cell::F(speed), Cell::S(observed.into()), f]);
    }
    camp.write(&dir.join("campaign.csv"))?;

    let run = model.with("mu", -0.9).map_err(anyhow::Error::msg)?;
    let rsys = run.system()?;
    let cfg = RunConfig::new(6.0, 1e-4);
    let run_h = history::record(&rsys, &cfg, Recording { every: 10, accelerations: true })?;
    let mut hist =
        Csv::new(&["t_s", "contact_force_n", "contact_loss", "accel_z_m_per_s2", "joint_fx_n", "joint_fz_n"]);
    let rows = run_h
        .samples
        .iter()
        .map(|s| (s.t_s, s.contact_force_n, !s.in_contact, s.accel_z_m_per_s2, s.joint_fx_n, s.joint_fz_n));
    for (t, fc, lost, az, fx, fz) in rows {
        hist.row(&[
            Cell::F(t),
            Cell::F(fc + gauss(&mut rng, sd_f)),
            Cell::I(lost as i64),
            Cell::F(az + gauss(&mut rng, 0.5 * level)),
            Cell::F(fx + gauss(&mut rng, sd_f)),
            Cell::F(fz + gauss(&mut rng, sd_f)),
        ]);
    }
    hist.write(&dir.join("run_kb.csv"))?;

    // dataset.toml last: an interrupted synth leaves no folder that loads as a dataset.
    let toml = format!(
        "# Synthetic dataset written by pantoscope {} synth (seed {seed}, noise level {level}).\n\
         # The data come from {}; the effects switched on are listed in synth.json.\n\
         [dataset]\nname = \"synth-{seed}\"\npreset = {:?}\n\n\
         [noise]\nfrf_db = {sd_db:?}\nmu = {sd_mu:?}\nforce_n = {sd_f:?}\nfrequency_hz = {sd_hz:?}\n\n\
         {frf_toml}[[campaign]]\nfile = \"campaign.csv\"\n\n\
         [[history]]\nfile = \"run_kb.csv\"\nspeed_m_per_s = {:?}\ndirection = \"KB\"\n",
        crate::VERSION,
        model.origin,
        preset_ref,
        model.params.get("speed_m_per_s"),
    );
    write_atomic(&dir.join("dataset.toml"), toml.as_bytes())?;
    // The generating model, for the record (and for tests that check a diagnosis against it).
    write_atomic(&dir.join("truth.toml"), preset::to_toml(model).as_bytes())?;
    Ok(())
}

/// Layouts of synthetic datasets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Layout {
    /// Every experiment chosen to make each catalogue effect visible (see the module doc).
    Full,
    /// What a friction test rig usually measures: the free FRF at the strip, one campaign over
    /// five settings, three dip-excited runs (written by `write_rig`).
    Rig,
}

/// Noise of a rig-layout dataset at level `level`.
pub fn rig_noise_at(level: f64) -> super::dataset::Noise {
    super::dataset::Noise {
        frf_db: Some(0.25 * level),
        frf_phase_deg: Some(1.7 * level),
        mu: Some(0.04 * level),
        force_n: Some(2.0 * level),
        joint_force_n: Some(2.0 * level),
        accel_m_per_s2: Some(0.5 * level),
        frequency_hz: Some(0.1 * level),
    }
}

/// Settings of the rig campaign, as factors of the nominal k_s and gamma and a in mm: the
/// plain pantograph and the countermeasures under test.
pub const RIG_SETTINGS: [(f64, f64, f64); 5] =
    [(0.0, 1.0, 1.0), (0.0, 3.0, 1.0), (0.0, 1.0, 0.5), (15.0, 1.0, 1.0), (0.0, 0.5, 1.5)];

/// The rig's runs: (mu, sample rate Hz), 3 s each, a 0.5 mm wire dip at 0.2 s.
pub const RIG_RUNS: [(f64, f64); 3] = [(-0.9, 2000.0), (-0.5, 1000.0), (0.6, 1000.0)];

/// Which parts of a rig dataset to write (a rig may have only some).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RigParts {
    pub frf: bool,
    pub campaign: bool,
    pub runs: usize,
    /// Where the runs' accelerometers sit (stated in dataset.toml unless at the strip).
    pub accelerometer: crate::model::Point,
}

impl Default for RigParts {
    fn default() -> Self {
        RigParts { frf: true, campaign: true, runs: RIG_RUNS.len(), accelerometer: crate::model::Point::Strip }
    }
}

/// A rig-style dataset measured from `model`: what a friction test rig records, nothing chosen
/// to expose an effect.
/// - `frf.csv`: free accelerance at the strip centre, 300 log-spaced points 1-60 Hz, magnitude
///   noise log-normal (`frf_db` = 0.25 L dB, about 3 %);
/// - `campaign.csv`: 30 runs, six on each of the settings [`RIG_SETTINGS`] of
///   (`a_mm`, `ks_n_per_m`, `gamma`), stated on every row relative to `nominal`'s values; the
///   runs happen at the actual values (`actual`: stated-versus-actual relations of the
///   installed hardware, none for exact settings); mu from -0.4 to -1.3 (five KB runs) and one
///   KF run near +0.8, each reported with scatter `mu` = 0.04 L, frequencies of unstable runs;
/// - `run_1.csv` ... : the runs [`RIG_RUNS`], 3 s each, excited by a 0.5 mm wire dip at 0.2 s
///   (50 ms), with contact force, contact loss, joint forces and both strip accelerations,
///   noisy; `dataset.toml` states each run's friction as measured (scatter 0.02 L).
#[allow(clippy::too_many_arguments)]
pub fn write_rig(
    model: &Model,
    nominal: &Model,
    actual: &[super::objective::Stated],
    preset_ref: &str,
    level: f64,
    seed: u64,
    parts: RigParts,
    dir: &Path,
) -> Result<()> {
    use super::dataset::Excitation;
    use rand::Rng;
    if !(0.0..=MAX_NOISE_LEVEL).contains(&level) {
        anyhow::bail!(crate::error::InputError(format!("--noise {level}: expected a level in [0, {MAX_NOISE_LEVEL}]")));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0719_0001);
    let noise = rig_noise_at(level);
    let sd = |x: Option<f64>| x.unwrap_or(0.0);
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut toml = format!(
        "# Rig-style synthetic dataset written by pantoscope {} synth --layout rig (seed {seed}, noise level {level}).\n\
         [dataset]\nname = \"rig-{seed}\"\npreset = {preset_ref:?}\n\n\
         [noise]\nfrf_db = {:?}\nfrf_phase_deg = {:?}\nmu = {:?}\nforce_n = {:?}\njoint_force_n = {:?}\n\
         accel_m_per_s2 = {:?}\nfrequency_hz = {:?}\n\n",
        crate::VERSION,
        sd(noise.frf_db),
        sd(noise.frf_phase_deg),
        sd(noise.mu),
        sd(noise.force_n),
        sd(noise.joint_force_n),
        sd(noise.accel_m_per_s2),
        sd(noise.frequency_hz),
    );
    let actual_model = super::objective::adjusted(model, actual).map_err(anyhow::Error::msg)?;
    if parts.frf {
        let (sys, config) = test_system(&actual_model, Condition::Free).map_err(anyhow::Error::msg)?;
        let freqs = linear::frf::log_frequencies(1.0, 60.0, 300);
        let pts = linear::frf::frf_between(&sys, config, &sys.g, &sys.g, &freqs)?;
        let mut frf = Csv::new(&["frequency_hz", "magnitude", "phase_deg"]);
        for p in &pts {
            let mag = p.magnitude * 10f64.powf(gauss(&mut rng, sd(noise.frf_db)) / 20.0);
            frf.row(&[
                Cell::F(p.frequency_hz),
                Cell::F(mag),
                Cell::F(p.phase_deg + gauss(&mut rng, sd(noise.frf_phase_deg))),
            ]);
        }
        frf.write(&dir.join("frf.csv"))?;
        toml += "[[frf]]\nfile = \"frf.csv\"\ninput = \"strip\"\noutput = \"strip\"\nquantity = \"accelerance\"\ncondition = \"free\"\n\n";
    }
    if parts.campaign {
        let mut camp = Csv::new(&["mu", "a_mm", "ks_n_per_m", "gamma", "observed", "frequency_hz"]);
        let (ks0, g0) = (nominal.params.get("ks_n_per_m"), nominal.params.get("gamma"));
        for (a, ksf, gf) in RIG_SETTINGS {
            let stated = [("a_mm", a), ("ks_n_per_m", ks0 * ksf), ("gamma", g0 * gf)];
            let mut m = model.clone();
            for (k, v) in stated {
                let v = actual.iter().find(|s| s.key == k).map_or(v, |s| s.apply(v));
                m = m.with(k, v).map_err(anyhow::Error::msg)?;
            }
            let mut mus: Vec<f64> = (0..5).map(|j| -0.4 - 0.225 * j as f64 + rng.random_range(-0.05..0.05)).collect();
            mus.push(0.8 + rng.random_range(-0.05..0.05));
            for mu in mus {
                let modes = linear::modes(&m.with("mu", mu).map_err(anyhow::Error::msg)?.system()?)?;
                let least = modes.least_stable();
                let unstable = least.lambda.re > 0.0;
                let f = if unstable {
                    Cell::F(least.frequency_hz() + gauss(&mut rng, sd(noise.frequency_hz)))
                } else {
                    Cell::S(String::new())
                };
                camp.row(&[
                    Cell::F(mu + gauss(&mut rng, sd(noise.mu))),
                    Cell::F(stated[0].1),
                    Cell::F(stated[1].1),
                    Cell::F(stated[2].1),
                    Cell::S(if unstable { "unstable" } else { "stable" }.into()),
                    f,
                ]);
            }
        }
        camp.write(&dir.join("campaign.csv"))?;
        toml += "[[campaign]]\nfile = \"campaign.csv\"\n\n";
    }
    let dip = Excitation::Dip { at_s: 0.2, depth_mm: 0.5, duration_s: 0.05 };
    for (i, &(mu, rate)) in RIG_RUNS.iter().take(parts.runs).enumerate() {
        let dt = 1.0 / rate;
        let samples = (3.0 * rate).round() as usize;
        let (times, tr) = super::runs::record_run(&actual_model, mu, None, dip, dt, samples, parts.accelerometer)
            .map_err(anyhow::Error::msg)?;
        let mut hist = Csv::new(&[
            "t_s",
            "contact_force_n",
            "contact_loss",
            "accel_z_m_per_s2",
            "accel_x_m_per_s2",
            "joint_fx_n",
            "joint_fz_n",
        ]);
        let (sf, sa, sj) = (sd(noise.force_n), sd(noise.accel_m_per_s2), sd(noise.joint_force_n));
        for (k, t) in times.iter().enumerate() {
            hist.row(&[
                Cell::F(*t),
                Cell::F(tr.contact_force_n[k] + gauss(&mut rng, sf)),
                Cell::I(tr.lost[k] as i64),
                Cell::F(tr.accel_z_m_per_s2[k] + gauss(&mut rng, sa)),
                Cell::F(tr.accel_x_m_per_s2[k] + gauss(&mut rng, sa)),
                Cell::F(tr.joint_fx_n[k] + gauss(&mut rng, sj)),
                Cell::F(tr.joint_fz_n[k] + gauss(&mut rng, sj)),
            ]);
        }
        let file = format!("run_{}.csv", i + 1);
        hist.write(&dir.join(&file))?;
        let mu_sd = (0.02 * level).max(0.005);
        let stated_mu = mu + gauss(&mut rng, 0.02 * level);
        toml += &format!(
            "[[history]]\nfile = {file:?}\nspeed_m_per_s = {:?}\ndirection = {:?}\nmu = {stated_mu:.4}\nmu_sigma = {mu_sd:?}\n\
             excitation = {{ kind = \"dip\", at_s = 0.2, depth_mm = 0.5, duration_s = 0.05 }}\n{}\n",
            model.params.get("speed_m_per_s"),
            if mu < 0.0 { "KB" } else { "KF" },
            match parts.accelerometer {
                crate::model::Point::Strip => "",
                crate::model::Point::HeadCg => "accelerometer = \"head_cg\"\n",
                crate::model::Point::Joint => "accelerometer = \"joint\"\n",
            },
        );
    }
    write_atomic(&dir.join("dataset.toml"), toml.as_bytes())?;
    write_atomic(&dir.join("truth.toml"), preset::to_toml(&actual_model).as_bytes())?;
    Ok(())
}

/// How `synth` measures: the layout, the installed hardware that differs from the stated
/// (`KEY=VALUE` arguments, rig layout only), the noise level and the seed.
pub struct Written<'a> {
    pub layout: Layout,
    pub installed: &'a [String],
    pub level: f64,
    pub seed: u64,
    /// Rig layout: where the runs' accelerometers sit.
    pub accelerometer: crate::model::Point,
}

/// A `--installed KEY=VALUE` argument: actual = VALUE x stated for `ks_n_per_m` and `gamma`,
/// actual = stated + VALUE (mm) for `a_mm`.
pub fn parse_installed(arg: &str) -> Result<super::objective::Stated> {
    use super::objective::{Stated, StatedForm};
    use crate::error::InputError;
    let bad = |why: &str| anyhow::Error::new(InputError(format!("--installed {arg}: {why}")));
    let (k, v) = arg.split_once('=').ok_or_else(|| bad("expected KEY=VALUE, e.g. ks_n_per_m=0.8"))?;
    let value: f64 = v.trim().parse().map_err(|_| bad("the value is not a number"))?;
    let Some(key) = ["ks_n_per_m", "gamma", "a_mm"].into_iter().find(|c| *c == k.trim()) else {
        return Err(bad(&format!("`{}` is not a campaign condition (expected ks_n_per_m, gamma or a_mm)", k.trim())));
    };
    let form = StatedForm::of(key);
    let ok = match form {
        StatedForm::Factor => value.is_finite() && (0.1..=10.0).contains(&value),
        StatedForm::Offset => value.is_finite() && value.abs() <= 100.0,
    };
    if !ok {
        return Err(bad("expected a factor in [0.1, 10] (ks_n_per_m, gamma) or an offset within +-100 mm (a_mm)"));
    }
    Ok(Stated { key, form, value })
}

/// `pantoscope synth`: `model` with catalogue effects switched on (`name=value` each), measured
/// in the chosen layout ([`write()`] or [`write_rig`]) into `dir`, and `synth.json` recording
/// how. `preset` and `overrides` are how `model` was given; `compare_with` is the preset the
/// dataset names (default: `preset`), the nominal values a rig campaign states.
pub fn write_with_effects(
    model: &Model,
    preset_name: &str,
    overrides: &[String],
    effect_args: &[String],
    how: &Written,
    compare_with: Option<&str>,
    dir: &Path,
) -> Result<usize> {
    use crate::error::InputError;
    use serde_json::json;
    let (level, seed) = (how.level, how.seed);
    let installed = how.installed.iter().map(|a| parse_installed(a)).collect::<Result<Vec<_>>>()?;
    // Two relations for one key would compound silently (0.8 x 0.8).
    if let Some(d) = installed.iter().enumerate().find(|(i, s)| installed[..*i].iter().any(|p| p.key == s.key)) {
        anyhow::bail!(InputError(format!("--installed {}: given twice (one relation per condition)", d.1.key)));
    }
    if how.accelerometer != crate::model::Point::Strip && how.layout != Layout::Rig {
        anyhow::bail!(InputError(
            "--accelerometer: only the rig layout places the runs' accelerometers (add --layout rig)".into()
        ));
    }
    if !installed.is_empty() && how.layout != Layout::Rig {
        anyhow::bail!(InputError(
            "--installed: only the rig layout states campaign conditions (add --layout rig)".into()
        ));
    }
    let mut model = model.clone();
    let mut applied = Vec::new();
    for arg in effect_args {
        let (e, v) = super::effects::parse_arg(arg)?;
        model = super::effects::apply(&model, e, v).map_err(|m| InputError(format!("--effect {arg}: {m}")))?;
        applied.push(json!({"effect": e.name, "param": e.param, "value": v}));
    }
    let compare_with = compare_with.unwrap_or(preset_name).to_string();
    let nominal = preset::load(&compare_with)?;
    // The dataset names its preset as the loader resolves it: a bundled name, or a path
    // relative to the dataset's own folder (not to wherever synth ran).
    let preset_ref = if preset::BUNDLED.iter().any(|(n, _)| *n == compare_with) {
        compare_with.clone()
    } else {
        let target = std::fs::canonicalize(&compare_with).with_context(|| format!("cannot resolve {compare_with}"))?;
        let base = std::path::absolute(dir)?;
        relative_path(&base, &target).to_string_lossy().replace('\\', "/")
    };
    let set = crate::io::OutputSet::begin(dir)?;
    let dir = set.dir();
    match how.layout {
        Layout::Full => write(&model, &preset_ref, level, seed, dir)?,
        Layout::Rig => {
            let parts = RigParts { accelerometer: how.accelerometer, ..Default::default() };
            write_rig(&model, &nominal, &installed, &preset_ref, level, seed, parts, dir)?
        }
    }
    crate::io::write_json(
        &dir.join("synth.json"),
        &json!({
            "pantoscope_version": crate::VERSION,
            "command": "synth",
            "layout": how.layout,
            "preset": preset_name,
            "overrides": overrides,
            "effects": applied,
            "installed": installed,
            "noise_level": level,
            "noise": match how.layout { Layout::Full => noise_at(level), Layout::Rig => rig_noise_at(level) },
            "seed": seed,
            "compare_with": compare_with,
        }),
    )?;
    set.commit()?;
    Ok(applied.len())
}

/// `target` as a path relative to the folder `base` (both absolute).
fn relative_path(base: &Path, target: &Path) -> std::path::PathBuf {
    let b: Vec<_> = base.components().filter(|c| !matches!(c, std::path::Component::CurDir)).collect();
    let t: Vec<_> = target.components().collect();
    let common = b.iter().zip(&t).take_while(|(x, y)| x == y).count();
    let mut out = std::path::PathBuf::new();
    for _ in common..b.len() {
        out.push("..");
    }
    for c in &t[common..] {
        out.push(c);
    }
    out
}
