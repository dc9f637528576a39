//! The measured-data format (docs/data-format.md) and the friction estimate from joint forces.

use std::path::Path;
use std::process::Command;

use pantoscope::diagnose::dataset::{self, Direction, Quantity};
use pantoscope::diagnose::mu;

fn write(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join(name), text).unwrap();
}

const TOML: &str = r#"[dataset]
name = "rig"
preset = "frame-flutter"

[noise]
frf_db = 0.5
mu = 0.03

[[frf]]
file = "frf.csv"
input = "strip"
output = "strip"
quantity = "accelerance"
condition = "free"

[[campaign]]
file = "campaign.csv"

[[history]]
file = "run.csv"
speed_m_per_s = 1.389
direction = "KB"
"#;

fn good(dir: &Path) {
    write(dir, "dataset.toml", TOML);
    write(dir, "frf.csv", "frequency_hz,magnitude,phase_deg\n1.0,0.5,10\n2.0,0.7,-20\n3.0,0.4,-90\n");
    write(
        dir,
        "campaign.csv",
        "mu,a_mm,observed,frequency_hz\n-0.9,0,unstable,10.1\n-0.5,10,stable,\n0.9,-10,stable,\n",
    );
    let mut run = String::from("t_s,contact_force_n,joint_fx_n,joint_fz_n\n");
    for k in 0..2000 {
        run += &format!("{},70,{},-70\n", k as f64 * 1e-3, 0.5 * 70.0);
    }
    write(dir, "run.csv", &run);
}

#[test]
fn a_dataset_with_every_kind_of_experiment_loads() {
    let d = tempfile::tempdir().unwrap();
    good(d.path());
    let ds = dataset::load(d.path()).unwrap();
    assert_eq!(ds.preset.name, "frame-flutter");
    assert_eq!(ds.noise.frf_db, Some(0.5));
    assert_eq!(ds.frfs[0].quantity, Quantity::Accelerance);
    assert!((ds.frfs[0].response[1].norm() - 0.7).abs() < 1e-12);
    assert!((ds.frfs[0].response[2].arg().to_degrees() + 90.0).abs() < 1e-9);
    let c = &ds.campaigns[0].points;
    assert_eq!(c.len(), 3);
    assert!(c[0].unstable && c[0].frequency_hz == Some(10.1));
    assert_eq!(c[1].conditions, vec![("a_mm".to_string(), 10.0)]);
    let h = &ds.histories[0];
    assert_eq!(h.direction, Some(Direction::KB));
    assert!((h.dt() - 1e-3).abs() < 1e-12);
    let m = mu::estimate(h).unwrap().unwrap();
    assert!((m.representative + 0.5).abs() < 1e-9, "{}", m.representative);
    assert_eq!(m.onset_s, None);
    assert!(m.onset_checked);
}

fn error_of(edit: impl Fn(&Path)) -> String {
    let d = tempfile::tempdir().unwrap();
    good(d.path());
    edit(d.path());
    let Err(e) = dataset::load(d.path()) else { panic!("the dataset loaded: expected an error") };
    e.to_string().replace(&format!("{}/", d.path().display()), "")
}

#[test]
fn frf_locations_are_the_contact_or_a_strip_point() {
    use pantoscope::diagnose::dataset::Location;
    assert_eq!(Location::parse("strip"), Some(Location::Contact));
    assert_eq!(Location::parse("strip@200"), Some(Location::Strip { x_mm: 200.0 }));
    assert_eq!(Location::parse("strip@-150 mm"), Some(Location::Strip { x_mm: -150.0 }));
    assert_eq!(Location::parse("head"), None);
    assert_eq!(Location::parse("strip@5000"), None);
    let e = error_of(|d| write(d, "dataset.toml", &TOML.replace("output = \"strip\"", "output = \"strip@front\"")));
    assert!(
        e.starts_with(
            "dataset.toml:12: output = \"strip@front\": expected \"strip\" (the contact point) or \"strip@X\""
        ),
        "{e}"
    );
    // On the articulated frame, a point off the contact sees the pitch; at the contact it is g.
    let ff = pantoscope::model::preset::load("frame-flutter").unwrap().with("a_mm", 20.0).unwrap();
    let sys = ff.system().unwrap();
    assert_eq!(Location::Contact.row(&sys), sys.g);
    assert_eq!(Location::Strip { x_mm: 20.0 }.row(&sys), sys.g);
    let off = Location::Strip { x_mm: 220.0 }.row(&sys) - &sys.g;
    assert!((off[4] - 0.2).abs() < 1e-12 && off.iter().enumerate().all(|(i, v)| i == 4 || *v == 0.0), "{off}");
}

#[test]
fn bad_datasets_name_file_line_column_and_value() {
    let e = error_of(|d| write(d, "campaign.csv", "mu,observed,frequency_hz\n-0.9,unstable,10\n-0.5,stabel,\n"));
    assert_eq!(e, "campaign.csv:3:2: observed = `stabel`: expected stable or unstable");
    let e = error_of(|d| write(d, "campaign.csv", "mu,observed\n-0.9x,unstable\n"));
    assert_eq!(e, "campaign.csv:2:1: mu = `-0.9x`: expected a friction coefficient in [-5, 5]");
    let e = error_of(|d| write(d, "campaign.csv", "mu,observed,frequency_hz\n-0.5,stable,9.0\n"));
    assert_eq!(e, "campaign.csv:2:3: frequency_hz = `9.0` on a stable point: expected it empty");
    let e = error_of(|d| write(d, "campaign.csv", "mu,observed,kss\n-0.5,stable,1e5\n"));
    assert!(
        e.starts_with("campaign.csv:1:3: unknown column `kss`: expected mu, observed, frequency_hz or a parameter"),
        "{e}"
    );
    let e = error_of(|d| write(d, "campaign.csv", "mu,a_mm,observed\n-0.5,500,stable\n"));
    assert!(e.starts_with("campaign.csv:2:2: a_mm = `500`: expected a number in [-200, 200] (mm)"), "{e}");
    let e = error_of(|d| write(d, "frf.csv", "frequency_hz,magnitude,phase_deg\n1.0,0.5,10\n1.0,0.7,-20\n"));
    assert_eq!(e, "frf.csv:3:1: frequency_hz = 1 after 1: expected strictly increasing values");
    let e = error_of(|d| write(d, "frf.csv", "frequency_hz,magnitude,phase_deg\n1.0,-0.5,10\n"));
    assert_eq!(e, "frf.csv:2:2: magnitude = `-0.5`: expected a magnitude > 0 (linear, not dB)");
    let e = error_of(|d| write(d, "frf.csv", "frequency_hz,magnitude\n1.0,0.5,10\n"));
    assert_eq!(e, "frf.csv:2: 3 fields, expected 2 (frequency_hz, magnitude)");
    let e = error_of(|d| write(d, "run.csv", "t_s,joint_fx_n\n0,1\n0.001,1\n"));
    assert_eq!(e, "run.csv:1: joint_fx_n and joint_fz_n come together: expected both columns or neither");
    let e = error_of(|d| write(d, "run.csv", "t_s,contact_force_n\n0,1\n0.001,1\n0.003,1\n"));
    assert_eq!(e, "run.csv:4:1: t_s = 0.003: step 0.002000 s, expected uniform sampling (first step 0.001000 s)");
    let e = error_of(|d| write(d, "run.csv", "t_s,contact_forc_n\n0,1\n"));
    assert!(e.starts_with("run.csv:1:2: unknown column `contact_forc_n`"), "{e}");
    let e = error_of(|d| std::fs::remove_file(d.join("run.csv")).unwrap());
    assert!(e.starts_with("dataset.toml:20: cannot read \"run.csv\""), "{e}");
    let e = error_of(|d| write(d, "dataset.toml", &TOML.replace("condition = \"free\"", "condition = \"loose\"")));
    assert!(e.starts_with("dataset.toml:14: unknown variant `loose`, expected `free` or `contact`"), "{e}");
    let e = error_of(|d| write(d, "dataset.toml", &TOML.replace("frf_db = 0.5", "frf_db = 0.5\nfrf_dB = 1")));
    assert!(e.starts_with("dataset.toml:7: unknown field `frf_dB`"), "{e}");
    let e = error_of(|d| write(d, "dataset.toml", &TOML.replace("\"frame-flutter\"", "\"frame-fluter\"")));
    assert!(e.starts_with("dataset.toml:3: preset \"frame-fluter\" does not load"), "{e}");
}

/// A deterministic pseudo-random sequence (no RNG dependency for one test).
fn noise(seed: u64, n: usize) -> Vec<f64> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
        .collect()
}

#[test]
fn friction_is_averaged_per_trend_up_to_the_onset() {
    // 0.6 for 4 s, then 0.9; contact lost from 7 s on; 2 kHz with sensor noise of 3 N.
    let n = 18_000;
    let t: Vec<f64> = (0..n).map(|k| k as f64 / 2000.0).collect();
    let (e1, e2) = (noise(1, n), noise(2, n));
    let mu_true = |t: f64| if t < 4.0 { 0.6 } else { 0.9 };
    let fz: Vec<f64> = (0..n).map(|k| -70.0 + 3.0 * e1[k]).collect();
    let fx: Vec<f64> = (0..n).map(|k| mu_true(t[k]) * -70.0 + 3.0 * e2[k]).collect();
    let loss: Vec<f64> = t.iter().map(|&t| if t >= 7.0 { 1.0 } else { 0.0 }).collect();
    let m = mu::estimate_from(&t, &fx, &fz, Some(&loss), None).unwrap();
    assert_eq!(m.onset_s, Some(7.0));
    assert_eq!(m.trends.len(), 2, "{:?}", m.trends);
    assert!((m.trends[0].mean - 0.6).abs() < 0.01 && (m.trends[1].mean - 0.9).abs() < 0.01, "{:?}", m.trends);
    assert!((m.trends[0].t_end_s - 4.0).abs() < 0.2, "the trend changes at 4 s: {:?}", m.trends);
    assert!(m.trends[1].t_end_s <= 7.0 + 1e-9, "nothing after the onset is averaged");
    assert!((m.representative - 0.9).abs() < 0.01);
    // Averaging the whole record, as the seed warns against, gives neither trend.
    let whole = fx.iter().zip(&fz).take(14_000).map(|(x, z)| x / z).sum::<f64>() / 14_000.0;
    assert!((whole - 0.6).abs() > 0.1 && (whole - 0.9).abs() > 0.1);
}

#[test]
fn mu_estimate_reads_simulated_runs_back() {
    let dir = tempfile::tempdir().unwrap();
    let bin = env!("CARGO_BIN_EXE_pantoscope");
    // Knuckle-backward runs from -0.9 to -2.0 lose contact 0.95 s down to 0.33 s after the start:
    // the growth into the onset swings f_x / f_z far from mu and must be left out (it read
    // -0.875, -1.159, -1.429 and -1.945 when it was averaged with the rest).
    for (mu, tol) in [(-0.5, 0.005), (0.8, 0.005), (-0.9, 0.01), (-1.2, 0.012), (-1.5, 0.015), (-2.0, 0.02)] {
        let out = dir.path().join(format!("s{mu}"));
        let st = Command::new(bin)
            .args(["simulate", "--preset", "frame-flutter", "--set", &format!("mu={mu}"), "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(st.status.success());
        let o = Command::new(bin)
            .args(["mu-estimate", "--json", "--history"])
            .arg(out.join("history.csv"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let h = &v["histories"][0];
        let est = h["representative_mu"].as_f64().unwrap();
        assert!((est - mu).abs() < tol, "mu = {mu}: estimated {est}");
        if mu == -0.9 {
            // The collisional limit cycle starts at 0.947 s (tests/sim.rs): averaging stops
            // before, where the growth into it begins.
            assert!((h["onset_s"].as_f64().unwrap() - 0.947).abs() < 0.01, "{h}");
        }
        if mu < -0.6 {
            let (onset, used) = (h["onset_s"].as_f64().unwrap(), h["used_until_s"].as_f64().unwrap());
            assert!(onset < 1.0 && used < onset && used > 0.1, "mu = {mu}: {h}");
        } else {
            assert!(h["onset_s"].is_null());
            assert!((h["used_until_s"].as_f64().unwrap() - 6.0).abs() < 0.01, "a steady run is used whole: {h}");
        }
    }
    let o = Command::new(bin).args(["mu-estimate", "--history", "/nonexistent.csv"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
}

fn synth(args: &[&str], out: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_pantoscope")).arg("synth").args(args).arg("--out").arg(out).output().unwrap()
}

#[test]
fn synth_writes_a_loadable_seeded_dataset_with_the_effect_in_it() {
    let d = tempfile::tempdir().unwrap();
    let (a, b, c) = (d.path().join("a"), d.path().join("b"), d.path().join("c"));
    for (dir, seed) in [(&a, "3"), (&b, "3"), (&c, "4")] {
        let o = synth(&["--preset", "frame-flutter", "--effect", "plate_stiffness=0.5", "--seed", seed], dir);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for f in ["frf.csv", "campaign.csv", "run_kb.csv", "dataset.toml"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f}: same seed, same bytes");
    }
    assert_ne!(
        std::fs::read(a.join("frf.csv")).unwrap(),
        std::fs::read(c.join("frf.csv")).unwrap(),
        "another seed, other noise"
    );
    let ds = dataset::load(&a).unwrap();
    assert_eq!((ds.frfs.len(), ds.campaigns.len(), ds.histories.len()), (3, 1, 1));
    assert_eq!(ds.frfs[2].output, dataset::Location::Strip { x_mm: 200.0 });
    assert_eq!(ds.noise.mu, Some(0.03));
    let truth = std::fs::read_to_string(a.join("truth.toml")).unwrap();
    assert!(truth.contains("gamma = 0.5"), "{truth}");

    // Without noise the campaign is the model's own stability: KB boundary -0.698 for the
    // reference model, -1.08 with the softer plate (tests/reference_model.rs).
    for (effect, unstable) in [(None, 6), (Some("plate_stiffness=0.5"), 2)] {
        let dir = d.path().join(format!("n{unstable}"));
        let mut args = vec!["--preset", "frame-flutter", "--noise", "0", "--seed", "1"];
        if let Some(e) = effect {
            args.extend(["--effect", e]);
        }
        assert!(synth(&args, &dir).status.success());
        let ds = dataset::load(&dir).unwrap();
        // The rig-speed half of the campaign (the creep-speed half follows it).
        let pts: Vec<_> = ds.campaigns[0].points.iter().filter(|p| p.conditions[0].1 > 1.0).collect();
        assert_eq!(pts.len(), 24);
        let n = pts.iter().filter(|p| p.unstable).count();
        assert_eq!(
            n,
            unstable,
            "{effect:?}: {:?}",
            pts.iter().filter(|p| p.unstable).map(|p| p.mu).collect::<Vec<_>>()
        );
        assert!(pts.iter().filter(|p| p.unstable).all(|p| p.mu < 0.0 && p.frequency_hz.unwrap() > 9.0));
        // The noiseless FRF is the model's.
        let sys = ds.preset.system().unwrap();
        if effect.is_none() {
            let f = &ds.frfs[0];
            let model =
                pantoscope::linear::frf::frf(&sys, pantoscope::linear::frf::FrfConfig::Free, &f.frequency_hz).unwrap();
            for (m, r) in model.iter().zip(&f.response) {
                assert!((m.magnitude - r.norm()).abs() <= 1e-12 * m.magnitude);
            }
        }
    }
    let o = synth(&["--preset", "frame-flutter", "--effect", "friction_rise=1", "--seed", "1"], &d.path().join("x"));
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("unknown effect `friction_rise`: expected one of shaft_compliance")
    );
    let o = synth(&["--preset", "double-mass", "--effect", "elastic_frame=9e4", "--seed", "1"], &d.path().join("y"));
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("which a two-mass model does not have"));
    assert!(!d.path().join("y").exists(), "no dataset on bad input");
}

#[test]
fn replay_shows_what_a_model_gets_wrong() {
    use pantoscope::diagnose::replay;
    let d = tempfile::tempdir().unwrap();
    let (own, soft) = (d.path().join("own"), d.path().join("soft"));
    assert!(synth(&["--preset", "frame-flutter", "--noise", "1", "--seed", "5"], &own).status.success());
    assert!(synth(
        &["--preset", "frame-flutter", "--effect", "plate_stiffness=0.5", "--noise", "0", "--seed", "5"],
        &soft
    )
    .status
    .success());
    let ds = dataset::load(&own).unwrap();
    let ff = ds.preset.clone();
    let dm = pantoscope::model::preset::load("double-mass").unwrap();
    // The double-mass model lacks the 11 Hz frame mode and cannot flutter (seed 000).
    let r = replay::replay_frf(&dm, &ds.frfs[0], ds.noise.frf_db).unwrap();
    assert!(
        r.peaks.iter().any(|p| p.verdict == "missing" && (p.measured_hz.unwrap() - 11.1).abs() < 0.5),
        "{:?}",
        r.peaks
    );
    let c = replay::replay_campaign(&dm, &ds.campaigns[0]).unwrap();
    assert_eq!(c.conditions[0].model_kb_boundary, None);
    assert!(c.misclassified >= 5, "{}", c.misclassified);
    // The KB run at mu = -0.9 is a collisional limit cycle; the double-mass model, run at the
    // friction estimated from the joint forces, keeps contact.
    let h = replay::replay_history(&dm, &ds.histories[0], ds.noise.force_n).unwrap().unwrap();
    assert!(h.measured.contact_loss_fraction > 0.3 && h.model.contact_loss_fraction == 0.0, "{h:?}");
    assert!((h.mu + 0.9).abs() < 0.05, "mu used {}", h.mu);
    let h = replay::replay_history(&ff, &ds.histories[0], ds.noise.force_n).unwrap().unwrap();
    assert!((h.measured.contact_loss_fraction - h.model.contact_loss_fraction).abs() < 0.05, "{h:?}");
    assert!((h.measured.frequency_hz - 10.08).abs() < 0.3 && (h.model.frequency_hz - 10.08).abs() < 0.3, "{h:?}");
    // The generating model replays its own data to the noise.
    let r = replay::replay_frf(&ff, &ds.frfs[0], ds.noise.frf_db).unwrap();
    assert!(r.rms_db < 0.7 && r.peaks.iter().all(|p| p.verdict == "matched"), "{} {:?}", r.rms_db, r.peaks);
    // A softer plate in the data: the reference model misclassifies the KB points between its
    // boundary (-0.698) and the data's (-1.08), at both campaign speeds, and its boundary sits
    // 0.35 too close to zero.
    let ds = dataset::load(&soft).unwrap();
    let c = replay::replay_campaign(&ff, &ds.campaigns[0]).unwrap();
    assert_eq!(c.misclassified, 8);
    assert_eq!(c.conditions.len(), 2);
    let kb_offset = c.conditions[0].kb_offset;
    assert!((kb_offset.unwrap() - (-0.698 + 1.05)).abs() < 0.01, "{kb_offset:?}");
    let o = Command::new(env!("CARGO_BIN_EXE_pantoscope"))
        .args(["replay", "--data"])
        .arg(&soft)
        .arg("--out")
        .arg(d.path().join("r"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["replay.json", "report.md", "frf-0.png", "campaign-0.png", "history-0.png"] {
        assert!(d.path().join("r").join(f).exists(), "{f}");
    }
}

#[test]
fn mu_estimate_before_an_early_onset_with_sensor_noise() {
    // A knuckle-backward run at mu = -1.2 loses contact 0.54 s in; the rig's transducers add
    // noise of 2 N on forces of about 65 N.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let st = Command::new(env!("CARGO_BIN_EXE_pantoscope"))
        .args(["simulate", "--preset", "frame-flutter", "--set", "mu=-1.2", "--t", "2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(st.status.success());
    let text = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    let n = rows.len();
    let (e1, e2) = (noise(3, n), noise(4, n));
    let t: Vec<f64> = rows.iter().map(|r| r[col("t_s")]).collect();
    let fx: Vec<f64> = rows.iter().zip(&e1).map(|(r, e)| r[col("joint_fx_n")] + 2.0 * e).collect();
    let fz: Vec<f64> = rows.iter().zip(&e2).map(|(r, e)| r[col("joint_fz_n")] + 2.0 * e).collect();
    let fc: Vec<f64> = rows.iter().map(|r| r[col("contact_force_n")]).collect();
    let m = mu::estimate_from(&t, &fx, &fz, None, Some(&fc)).unwrap();
    let onset = m.onset_s.unwrap();
    assert!((onset - 0.54).abs() < 0.02, "{onset}");
    assert!((m.representative + 1.2).abs() < 0.015, "estimated {} for -1.2 ({:?})", m.representative, m.trends);
    assert!(m.used_until_s < onset);
}

/// A run's stated friction, excitation and horizontal acceleration load; a stated mu against
/// the stated direction, a dip outside the record or a sigma without mu are refused by line.
#[test]
fn a_run_states_its_friction_and_excitation() {
    use pantoscope::diagnose::dataset::Excitation;
    let d = tempfile::tempdir().unwrap();
    good(d.path());
    let toml = TOML.replace(
        "direction = \"KB\"\n",
        "direction = \"KB\"\nmu = -0.9\nmu_sigma = 0.02\nexcitation = { kind = \"dip\", at_s = 0.2, depth_mm = 0.5 }\n",
    );
    write(d.path(), "dataset.toml", &toml.replace("mu = 0.03", "mu = 0.03\naccel_m_per_s2 = 0.5\njoint_force_n = 1.5"));
    let mut run = String::from("t_s,contact_force_n,accel_x_m_per_s2,joint_fx_n,joint_fz_n\n");
    for k in 0..2000 {
        run += &format!("{},70,0.1,35,-70\n", k as f64 * 1e-3);
    }
    write(d.path(), "run.csv", &run);
    let ds = dataset::load(d.path()).unwrap();
    let h = &ds.histories[0];
    assert_eq!((h.mu, h.mu_sigma), (Some(-0.9), Some(0.02)));
    assert_eq!(h.excitation, Excitation::Dip { at_s: 0.2, depth_mm: 0.5, duration_s: dataset::DEFAULT_DIP_S });
    assert_eq!(h.accel_x_m_per_s2.as_ref().map(|a| a.len()), Some(2000));
    assert_eq!((ds.noise.accel_m_per_s2, ds.noise.joint_force_n), (Some(0.5), Some(1.5)));
    let e = error_of(|d| {
        write(d, "dataset.toml", &TOML.replace("direction = \"KB\"\n", "direction = \"KF\"\nmu = -0.9\n"))
    });
    assert!(e.starts_with("dataset.toml:20: direction = \"KF\" with mu = -0.9: expected mu > 0"), "{e}");
    let e = error_of(|d| {
        write(
            d,
            "dataset.toml",
            &TOML.replace(
                "direction = \"KB\"\n",
                "direction = \"KB\"\nexcitation = { kind = \"dip\", at_s = 5.0, depth_mm = 0.5 }\n",
            ),
        )
    });
    assert!(e.contains("dip at_s = 5, depth_mm = 0.5") && e.contains("ends within the record (1.999 s)"), "{e}");
    let e = error_of(|d| {
        write(d, "dataset.toml", &TOML.replace("direction = \"KB\"\n", "direction = \"KB\"\nmu_sigma = 0.02\n"))
    });
    assert!(e.contains("mu_sigma without mu"), "{e}");
    let e = error_of(|d| {
        write(
            d,
            "dataset.toml",
            &TOML.replace("direction = \"KB\"\n", "direction = \"KB\"\nexcitation = { kind = \"hammer\" }\n"),
        )
    });
    assert!(e.starts_with("dataset.toml:") && e.contains("unknown variant `hammer`"), "{e}");
    // The joint forces of this run give f_x / f_z = -0.5: a KF direction contradicts them.
    let e = error_of(|d| write(d, "dataset.toml", &TOML.replace("direction = \"KB\"", "direction = \"KF\"")));
    assert!(e.contains("direction = \"KF\", but the joint forces"), "{e}");
}

/// The batched recorder is the single-run recorder: one lane of a block of four gives the
/// samples `record` gives for the same system (same kernel, lane arithmetic independent).
#[test]
fn batched_traces_equal_the_single_run_recorder() {
    use pantoscope::sim::history::{record, record_batch, Recording};
    use pantoscope::sim::{Batch, RunConfig};
    let ff = pantoscope::model::preset::load("frame-flutter").unwrap();
    let systems: Vec<_> =
        [-0.9, -0.5, 0.6, -1.2, -0.3].iter().map(|mu| ff.with("mu", *mu).unwrap().system().unwrap()).collect();
    let cfg = RunConfig::new(1.0, 1e-4);
    let batch = Batch::from_systems(&systems, &cfg).unwrap();
    let (t, traces) = record_batch(&batch, &cfg, 10, None);
    assert_eq!(traces.len(), 5);
    for (k, sys) in systems.iter().enumerate() {
        let one = record(sys, &cfg, Recording { every: 1, accelerations: false }).unwrap();
        for (j, tj) in t.iter().enumerate() {
            let s = &one.samples[(j + 1) * 10 - 1];
            assert!((s.t_s - tj).abs() < 1e-12);
            assert_eq!(s.contact_force_n, traces[k].contact_force_n[j], "variant {k} sample {j}");
            assert_eq!(!s.in_contact, traces[k].lost[j]);
            assert_eq!(s.joint_fz_n, traces[k].joint_fz_n[j]);
        }
    }
}

#[test]
fn campaign_figures_tell_classes_without_colour_and_show_coinciding_curves() {
    // Two running speeds (well above the friction law's regularising speed) leave the linear
    // model's growth rate within 1e-4 of each other: their curves coincide and are
    // drawn once, named for both; observed classes are filled / open markers, misclassified
    // points ringed (the figure drew one red dot for every point, with tiny U/S/! letters).
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("ds");
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(
        d.join("dataset.toml"),
        "[dataset]\nname = \"speeds\"\npreset = \"frame-flutter\"\n\n[[campaign]]\nfile = \"campaign.csv\"\n",
    )
    .unwrap();
    let mut csv = String::from("mu,speed_m_per_s,observed\n");
    for (mu, v, obs) in [
        (-0.4, 1.0, "stable"),
        (-0.9, 1.0, "unstable"),
        (-0.5, 1.4, "stable"),
        (-1.0, 1.4, "unstable"),
        (-0.65, 1.4, "unstable"),
    ] {
        csv += &format!("{mu},{v},{obs}\n");
    }
    std::fs::write(d.join("campaign.csv"), csv).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_pantoscope"))
        .args(["replay", "--data", "ds", "--out", "r", "--quiet"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let png = std::fs::read(dir.path().join("r/campaign-0.png")).unwrap();
    let layout = pantoscope::render::read_layout(&png).unwrap();
    let legend: Vec<&str> = layout
        .texts
        .iter()
        .filter(|t| t.role == pantoscope::render::TextRole::Legend)
        .map(|t| t.text.as_str())
        .collect();
    for want in ["observed unstable", "observed stable", "misclassified by the model"] {
        assert!(legend.contains(&want), "{want}: {legend:?}");
    }
    let curves: Vec<&&str> = legend.iter().filter(|l| l.starts_with("frame-flutter")).collect();
    assert_eq!(curves.len(), 1, "one curve for both speeds: {legend:?}");
    assert!(
        curves[0].contains("V = 1;") && curves[0].contains("V = 1.4") && curves[0].contains("same curve"),
        "{curves:?}"
    );
}
