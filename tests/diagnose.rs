//! The diagnosis finds effects hidden in synthetic data (issue 5, deliverable 5): each
//! catalogue effect at a seeded random strength under typical rig noise, the double-mass model
//! against the articulated frame's data, the null case, a mis-set stiffness that calibration
//! must absorb, and an effect outside the catalogue that must not get a confident cause.
//!
//! CI runs one representative trial per class (each visible effect, a null, a mis-set and an
//! outside effect on the full layout; on the rig layout one stated and one pair), at seeds
//! below 1000.
//! The matrix over many seeds is `pantoscope diagnose-bench`, run for a change's note, not by
//! CI; the frozen held-out set and its matrix are `docs/held-out.md`.

use std::process::Command;

use pantoscope::diagnose::diagnosis::{Form, Verdict};
use pantoscope::diagnose::effects;
use pantoscope::validation::{strengths, trials};

/// Seeds differ per effect, so the strengths drawn spread over each range.
fn named_with_large_gain(effect: &str, seed: u64) {
    let (t, d) = trials::run(effect, seed, 1.0).unwrap();
    let best = d.candidates.iter().find(|c| c.effect == effect).unwrap();
    assert!(t.correct, "{effect} hidden at {:?} (seed {seed}): diagnosed {} ({})", t.strength, t.outcome, d.summary);
    assert!(best.gain_aicc > 30.0, "{effect}: AICc gain {}", best.gain_aicc);
    // The reported strength (the chosen model's, about the optimum its profile confirms) is the
    // hidden one: inside its own 3-sigma profile interval, and within 4 sigma (or 3 %).
    let e = effects::find(effect).unwrap();
    let fitted = &d.final_fit;
    assert!(d.calibrated.chi2 > fitted.chi2 + 30.0, "{effect}: chi2 {} -> {}", d.calibrated.chi2, fitted.chi2);
    let p = fitted.params.iter().find(|p| p.key == e.param && p.stated.is_none()).unwrap();
    let truth = t.strength.unwrap();
    let (lo, hi) = p.interval_3sigma.expect("the chosen effect's number has a profile");
    assert!(lo <= truth && truth <= hi, "{effect}: fitted {} with 3-sigma [{lo}, {hi}] for {truth}", p.value);
    let tol = (4.0 * p.std).max(0.03 * truth.abs());
    assert!((p.value - truth).abs() < tol, "{effect}: fitted {} +- {} for {truth}", p.value, p.std);
    assert!(fitted.consistent_with_noise, "{effect}: chi2 {} for {}", fitted.chi2, fitted.n);
}

#[test]
#[ignore = "slow hidden-effect trial (5-20 s): cargo test --release -- --include-ignored runs it, as .ci/run does"]
fn shaft_compliance_is_found() {
    named_with_large_gain("shaft_compliance", 101);
}

#[test]
#[ignore = "slow hidden-effect trial (5-20 s): cargo test --release -- --include-ignored runs it, as .ci/run does"]
fn elastic_frame_is_found() {
    named_with_large_gain("elastic_frame", 102);
}

#[test]
#[ignore = "slow hidden-effect trial (5-20 s): cargo test --release -- --include-ignored runs it, as .ci/run does"]
fn stribeck_friction_is_found() {
    named_with_large_gain("stribeck", 103);
}

#[test]
#[ignore = "slow hidden-effect trial (5-20 s): cargo test --release -- --include-ignored runs it, as .ci/run does"]
fn contact_damping_is_found() {
    named_with_large_gain("contact_damping", 104);
}

#[test]
#[ignore = "slow hidden-effect trial (5-20 s): cargo test --release -- --include-ignored runs it, as .ci/run does"]
fn plate_stiffness_is_found() {
    named_with_large_gain("plate_stiffness", 105);
}

#[test]
#[ignore = "slow hidden-effect trial (5-20 s): cargo test --release -- --include-ignored runs it, as .ci/run does"]
fn joint_damping_is_found() {
    named_with_large_gain("joint_damping", 106);
}

#[test]
#[ignore = "slow hidden-effect trial (5-20 s): cargo test --release -- --include-ignored runs it, as .ci/run does"]
fn contact_offset_is_found() {
    // Only the response off the joint line (frf_pitch.csv) sees it: the seed too finds the
    // stability boundary insensitive to a.
    named_with_large_gain("contact_offset", 107);
}

#[test]
fn double_mass_lacks_the_elastic_frame() {
    let (t, d) = trials::run("double-mass", 7, 1.0).unwrap();
    assert!(t.correct, "{}", d.summary);
    let c = d.candidates.iter().find(|c| c.effect == "elastic_frame").unwrap();
    assert_eq!(c.promoted_to, Some("articulated-frame"));
    // Effects a two-mass model has no parameter for are reported as not applicable.
    let na = d.candidates.iter().filter(|c| c.not_applicable.is_some()).count();
    assert_eq!(na, 4, "{:?}", d.candidates.iter().map(|c| (c.effect, &c.not_applicable)).collect::<Vec<_>>());
    // Calibration alone cannot make the double-mass model fit: what it lacks is physics.
    assert!(!d.calibrated.consistent_with_noise, "calibrated chi2 {}", d.calibrated.chi2);
}

#[test]
#[ignore = "slow hidden-effect trial (5-20 s): cargo test --release -- --include-ignored runs it, as .ci/run does"]
fn baseline_against_its_own_data_names_nothing() {
    let seed = 21;
    let (t, d) = trials::run("null", seed, 1.0).unwrap();
    // Same inputs, same diagnosis, to the bit (rayon over candidates, each fitted alone).
    let (_, again) = trials::run("null", seed, 1.0).unwrap();
    assert_eq!(serde_json::to_string(&d).unwrap(), serde_json::to_string(&again).unwrap());
    assert_eq!(d.verdict, Verdict::NothingMissing, "seed {seed}: {}", d.summary);
    assert!(t.correct);
    assert!(d.candidates.iter().all(|c| c.gain_aicc < 10.0));
}

#[test]
#[ignore = "slow hidden-effect trial (5-20 s): cargo test --release -- --include-ignored runs it, as .ci/run does"]
fn a_mis_set_stiffness_is_calibrated_not_blamed() {
    let (t, d) = trials::run("mis-set", 31, 1.0).unwrap();
    assert_eq!(d.verdict, Verdict::NothingMissing, "{}", d.summary);
    assert!(!d.baseline.consistent_with_noise, "the mis-set baseline should misfit: chi2 {}", d.baseline.chi2);
    // k_h comes back to the data's value.
    let kh = d.calibrated.params.iter().find(|p| p.key == "kh_n_per_m").unwrap();
    assert!((kh.value / 6.5e4 - 1.0).abs() < 0.02, "k_h {} (baseline factor {:?})", kh.value, t.strength);
}

#[test]
#[ignore = "slow hidden-effect trial (5-20 s): cargo test --release -- --include-ignored runs it, as .ci/run does"]
fn an_effect_outside_the_catalogue_gets_no_confident_cause() {
    let (t, d) = trials::run("outside", 41, 1.0).unwrap();
    assert!(t.correct && d.verdict != Verdict::Cause, "{}", d.summary);
    assert!(matches!(d.verdict, Verdict::Partial | Verdict::Unexplained | Verdict::Ambiguous), "{}", d.summary);
}

#[test]
fn diagnose_command_writes_report_and_an_extended_preset_atlas_and_compare_accept() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let out = dir.path().join("diag");
    let bin = env!("CARGO_BIN_EXE_pantoscope");
    let run_told = |args: &[&str]| {
        let o = Command::new(bin).args(args).output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let run = |args: &[&str]| run_told(args).0;
    let (data_s, out_s) = (data.to_str().unwrap(), out.to_str().unwrap());
    run(&["synth", "--preset", "frame-flutter", "--effect", "plate_stiffness=0.5", "--seed", "3", "--out", data_s]);
    let (stdout, stderr) = run_told(&["diagnose", "--preset", "frame-flutter", "--data", data_s, "--out", out_s]);
    assert!(stdout.starts_with("cause: plate_stiffness"), "{stdout}");
    for f in ["report.md", "report.json", "extended.toml", "atlas-extended.toml", "before-frf-0.png", "after-frf-0.png"]
    {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // Never silent for minutes: every stage as it begins (candidates with their count) and ends
    // with its time, in order; the wrote list names index.html.
    let stages =
        ["calibrating the baseline", "fitting every catalogue effect (", "chi2 profiles", "writing the report"];
    let at: Vec<usize> = stages
        .iter()
        .map(|s| stderr.find(&format!("diagnose: {s}")).unwrap_or_else(|| panic!("no stage `{s}`: {stderr}")))
        .collect();
    assert!(at.windows(2).all(|w| w[0] < w[1]), "{stderr}");
    assert!(stderr.contains("diagnose: calibrating the baseline done in "), "{stderr}");
    assert!(stdout.contains("index.html") && stdout.contains("report.md"), "{stdout}");
    let js: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(js["verdict"], "cause");
    assert_eq!(js["named"][0], "plate_stiffness");
    let campaign = js["gains"].as_array().unwrap().iter().find(|g| g["kind"] == "campaign").unwrap();
    let (before, after) =
        (campaign["misclassified"][0].as_u64().unwrap(), campaign["misclassified"][1].as_u64().unwrap());
    assert!(before >= 6 && after <= 1, "misclassified {before} -> {after}");
    let ext = pantoscope::model::preset::load(out.join("extended.toml").to_str().unwrap()).unwrap();
    assert!((ext.params.get("gamma") - 0.5).abs() < 0.05, "gamma {}", ext.params.get("gamma"));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("## Gain per experiment") && md.contains("| plate_stiffness | gamma |"), "{md}");
    // The extended preset is a preset like any other: atlas maps it, compare sets it against the base.
    run(&[
        "atlas",
        out.join("atlas-extended.toml").to_str().unwrap(),
        "--out",
        dir.path().join("atlas").to_str().unwrap(),
    ]);
    assert!(dir.path().join("atlas/atlas.csv").is_file());
    let spec = dir.path().join("sweep.toml");
    std::fs::write(
        &spec,
        "[atlas]\nname = \"c\"\npreset = \"frame-flutter\"\n\n[[axis]]\nparam = \"mu\"\nfrom = -1.2\nto = 0.0\ncount = 7\n\n[[axis]]\nparam = \"gamma\"\nfrom = 0.4\nto = 1.2\ncount = 3\n\n[run]\nnonlinear = false\n",
    )
    .unwrap();
    run(&[
        "compare",
        "frame-flutter",
        out.join("extended.toml").to_str().unwrap(),
        "--sweep",
        spec.to_str().unwrap(),
        "--linear-only",
        "--out",
        dir.path().join("cmp").to_str().unwrap(),
    ]);
}

/// `diagnose` over a dataset of one experiment file: its exit code and stderr, and no report.
fn refused(section: &str, file: &str, csv: &str, preset: &str) -> (Option<i32>, String) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("dataset.toml"),
        format!("[dataset]\nname = \"x\"\npreset = \"frame-flutter\"\n\n[[{section}]]\nfile = \"{file}\"\n"),
    )
    .unwrap();
    std::fs::write(dir.path().join(file), csv).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_pantoscope"))
        .args(["diagnose", "--preset", preset, "--data"])
        .arg(dir.path())
        .arg("--out")
        .arg(dir.path().join("o"))
        .output()
        .unwrap();
    assert!(!dir.path().join("o/report.md").exists());
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn a_dataset_with_nothing_to_fit_is_refused_clearly() {
    let (code, err) = refused("history", "h.csv", "t_s,contact_force_n\n0,70\n0.001,70\n0.002,70\n", "frame-flutter");
    assert_eq!(code, Some(2));
    assert!(err.contains("nothing to diagnose") && err.contains("too short"), "{err}");
}

#[test]
fn a_campaign_condition_the_baseline_lacks_is_an_input_error() {
    // The campaign varies the contact offset; a two-mass model has none.
    let csv = "mu,a_mm,observed,frequency_hz\n-0.9,10,unstable,10\n-0.5,10,stable,\n";
    let (code, err) = refused("campaign", "c.csv", csv, "double-mass");
    assert_eq!(code, Some(2));
    assert!(err.contains("`double-mass` cannot be compared with the data") && err.contains("a_mm"), "{err}");
}

#[test]
fn refined_boundary_agrees_with_bisection_and_is_differentiable() {
    use pantoscope::linear::boundary::{boundary, growth_at, refined_abs_mu, BoundaryOptions};
    use pantoscope::linear::Side;
    let ff = pantoscope::model::preset::load("frame-flutter").unwrap();
    let opts = BoundaryOptions::default();
    let bisected = boundary(&ff, Side::Kb, opts).unwrap().mu().unwrap();
    let r = refined_abs_mu(&ff, Side::Kb, opts).unwrap().unwrap();
    assert!((r + bisected).abs() < 1e-4, "refined {r}, bisected {bisected}");
    // The growth rate is known to about 1e-8 1/s (eigen-solver rounding), the refined boundary
    // to where it crosses zero within that.
    let g = growth_at(&ff, -r).unwrap();
    assert!(g.abs() < 1e-6, "growth at the refined boundary {g}");
    // A fit differentiates it numerically: forward differences at two steps must agree.
    let at = |g: f64| refined_abs_mu(&ff.with("gamma", g).unwrap(), Side::Kb, opts).unwrap().unwrap();
    let (d1, d2) = ((at(1.0 + 1e-6) - r) / 1e-6, (at(1.0 + 1e-4) - r) / 1e-4);
    assert!(d1 < 0.0 && (d1 - d2).abs() < 0.01 * d2.abs(), "d|mu_b|/dgamma {d1} vs {d2}");
    assert_eq!(refined_abs_mu(&ff, Side::Kf, opts).unwrap(), None);
}

/// A parameter that every campaign row states as a condition: no residual depends on its
/// fitted value, so the report says so and the extended preset keeps the preset's value.
#[test]
fn a_parameter_every_row_states_is_reported_not_determined() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    let bin = env!("CARGO_BIN_EXE_pantoscope");
    let st = Command::new(bin)
        .args(["synth", "--preset", "frame-flutter", "--noise", "1", "--seed", "3", "--out"])
        .arg(p.join("null"))
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let campaign = std::fs::read_to_string(p.join("null/campaign.csv")).unwrap();
    let mut lines = campaign.lines().filter(|l| !l.starts_with('#'));
    let mut csv = format!("{},kth_n_m_per_rad\n", lines.next().unwrap());
    for l in lines {
        csv += &format!("{l},20000\n");
    }
    std::fs::create_dir(p.join("stated")).unwrap();
    std::fs::write(p.join("stated/campaign.csv"), csv).unwrap();
    std::fs::write(
        p.join("stated/dataset.toml"),
        "[dataset]\nname = \"stated\"\npreset = \"frame-flutter\"\n[noise]\nmu = 0.03\nfrequency_hz = 0.1\n[[campaign]]\nfile = \"campaign.csv\"\n",
    )
    .unwrap();
    let st = Command::new(bin)
        .args(["diagnose", "--preset", "frame-flutter", "--data"])
        .arg(p.join("stated"))
        .arg("--out")
        .arg(p.join("dx"))
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("dx/report.json")).unwrap()).unwrap();
    assert_eq!(report["undetermined"], serde_json::json!(["kth_n_m_per_rad"]), "{}", report["calibrated"]);
    let kth =
        report["calibrated"]["params"].as_array().unwrap().iter().find(|q| q["key"] == "kth_n_m_per_rad").unwrap();
    assert_eq!(kth["determined"], false);
    let md = std::fs::read_to_string(p.join("dx/report.md")).unwrap();
    assert!(md.contains("| kth_n_m_per_rad | 20000 |") && md.contains("not determined by these data"), "{md}");
    assert!(!md.contains("unknown"), "no sigma printed as unknown: {md}");
    let ext = pantoscope::load_preset(p.join("dx/extended.toml").to_str().unwrap()).unwrap();
    assert_eq!(ext.params.get("kth_n_m_per_rad"), 20000.0, "the extended preset keeps the preset's value");
}

/// The next-test scorer: an FRF off the joint line separates a one-sided contact offset from
/// none (the pitch it excites), while a campaign at the same settings hardly can; a model
/// against itself is separated by nothing.
#[test]
fn the_next_test_is_the_one_that_sees_the_difference() {
    use pantoscope::diagnose::{dataset, next_test, objective::Objective, synth};
    let ff = pantoscope::model::preset::load("frame-flutter").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let parts = synth::RigParts { frf: true, campaign: false, runs: 0, ..Default::default() };
    synth::write_rig(&ff, &ff, &[], "frame-flutter", 1.0, 5, parts, dir.path()).unwrap();
    let ds = dataset::load(dir.path()).unwrap();
    let obj = Objective::new(&ds);
    let off = ff.with("a_mm", 20.0).unwrap();
    let r = next_test::recommend(&obj, ("offset", &off, &[]), ("no offset", &ff, &[])).unwrap();
    let best = &r.proposals[0];
    assert!(best.experiment.contains("strip@200") && best.expected_delta_chi2 > 50.0, "{:?}", r.proposals);
    assert!(
        r.text().starts_with("next test: a free FRF, force at the contact point, response at strip@200"),
        "{}",
        r.text()
    );
    let same = next_test::recommend(&obj, ("a", &ff, &[]), ("b", &ff, &[])).unwrap();
    assert!(same.proposals.iter().all(|p| p.expected_delta_chi2 < 1e-6), "{:?}", same.proposals);
}

/// Rig-layout trials (a free FRF, one campaign over countermeasure settings, three dip-excited
/// runs: `synth::write_rig`), seeds below 1000 (diagnose-bench measures from 1001).
fn rig_trial(scenario: &str, seed: u64) -> (trials::Trial, pantoscope::diagnose::diagnosis::Diagnosis) {
    let (t, d) = trials::run_rig(scenario, seed, 1.0).unwrap();
    assert!(t.correct, "{scenario} (seed {seed}): {} -- {}", t.outcome, d.summary);
    (t, d)
}

#[test]
#[ignore = "slow rig trial (1-3 min): cargo test --release -- --include-ignored runs it, as .ci/run does"]
fn rig_installed_shaft_supports_softer_than_stated_are_measured() {
    let (t, d) = rig_trial("stated-ks", 201);
    every_value_lies_inside_its_own_intervals(&d);
    let (v, sd) = t.fitted.unwrap();
    let truth = t.strength.unwrap();
    assert!((v - truth).abs() < 3.0 * sd.max(1e-3), "factor {v} +- {sd} for {truth}");
    assert!(d.summary.contains("the installed ks_n_per_m is"), "{}", d.summary);
}

#[test]
#[ignore = "slow rig trial (1-2 min): cargo test --release -- --include-ignored runs it, as .ci/run does"]
fn rig_a_strong_second_effect_is_bounded_by_its_chi2_profile() {
    // Installed shaft supports at 0.66 of the stated values and contact damping 1744 N s/m,
    // seen only in the run at mu -0.9: both named. The contact-loss fraction saturates with
    // damping, so the fit (3162 +- 433 by the delta method, 3.3 sigma from the truth) is as
    // good as the truth; the chi2 profile says so, and the truth lies inside its 3-sigma
    // interval.
    let (t, d) = rig_trial("contact_damping+stated-ks", 206);
    let mut named = d.named.clone();
    named.sort();
    assert_eq!(named, vec!["contact_damping", "shaft_compliance"], "{}", d.summary);
    let beta = d.final_fit.params.iter().find(|p| p.key == "beta_n_s_per_m").unwrap();
    let (lo, hi) = beta.interval_3sigma.unwrap();
    let truth = t.strength.unwrap();
    assert!(lo <= truth && truth <= hi, "{truth} outside [{lo}, {hi}]");
    assert!(lo < beta.value - 3.0 * beta.std, "the profile is wider than the delta method on the low side");
    let (a, b) = beta.interval_68.unwrap();
    assert!(lo < a && a < beta.value && beta.value < b && b <= hi, "68 % [{a}, {b}] inside [{lo}, {hi}]");
    every_value_lies_inside_its_own_intervals(&d);
    // Both effects passed what a cause must: moved, clear of "no effect", predictive.
    let checks = d.checks.as_ref().expect("checks of the chosen pair");
    assert!(checks.numbers.iter().all(|n| n.moved && n.excludes_no_effect), "{:?}", checks.numbers);
    assert!(!checks.cross_checks.is_empty(), "left-out predictions were made");
}

/// Values and their intervals come from one optimum: each reported value lies inside its own
/// 68 % and 3-sigma intervals, and the 68 % inside the 3-sigma.
fn every_value_lies_inside_its_own_intervals(d: &pantoscope::diagnose::diagnosis::Diagnosis) {
    for p in &d.final_fit.params {
        if let (Some((a, b)), Some((lo, hi))) = (p.interval_68, p.interval_3sigma) {
            assert!(
                lo <= a && a <= p.value && p.value <= b && b <= hi,
                "{}: {} with [{a}, {b}] / [{lo}, {hi}]",
                p.key,
                p.value
            );
        }
    }
}

/// The rig layout's uncalibrated chi2 excess of the baseline over the truth with `effect` at
/// `value` (seed 11, noise 1), from the residuals the hidden value moves: a campaign that
/// states the effect's parameter on every row runs at the stated values, so it is left out.
fn rig_visibility(effect: &effects::Effect, value: f64) -> f64 {
    use pantoscope::diagnose::{dataset, objective::Objective, synth};
    let reference = pantoscope::model::preset::load("frame-flutter").unwrap();
    let truth = effects::apply(&reference, effect, value).unwrap();
    let base = effects::remove(&reference, effect).unwrap();
    let dir = tempfile::tempdir().unwrap();
    synth::write_rig(&truth, &reference, &[], "frame-flutter", 1.0, 11, synth::RigParts::default(), dir.path())
        .unwrap();
    let ds = dataset::load(dir.path()).unwrap();
    let obj = Objective::new(&ds);
    let k = obj.counts;
    let stated = ["ks_n_per_m", "gamma", "a_mm"].contains(&effect.param);
    let chi2 = |r: Vec<f64>| {
        let sq = |s: &[f64]| s.iter().map(|x| x * x).sum::<f64>();
        let (frf, rest) = r.split_at(k.frf);
        let (campaign, history) = rest.split_at(k.campaign + k.frequency);
        sq(frf) + sq(history) + if stated { 0.0 } else { sq(campaign) }
    };
    chi2(obj.residuals(&base, &[])) - chi2(obj.residuals(&truth, &[]))
}

#[test]
#[ignore = "slow rig check (about 10 s): cargo test --release -- --include-ignored runs it, as .ci/run does"]
fn subtle_strengths_sit_near_the_rig_detection_threshold() {
    for e in effects::CATALOGUE {
        // The end of the range farthest from "absent": the strongest a trial draws.
        let s = strengths::of(e);
        let strong = if e.switch.is_some() || e.off > s.range.0 { s.range.0 } else { s.range.1 };
        let (subtle, visible) = (rig_visibility(e, s.subtle), rig_visibility(e, strong));
        assert!(subtle < 300.0, "{} at its subtle strength {}: chi2 excess {subtle}", e.name, s.subtle);
        assert!(visible > 2.0 * subtle + 10.0, "{}: chi2 excess {subtle} subtle, {visible} at {strong}", e.name);
    }
}

#[test]
fn synth_writes_the_rig_layout_with_installed_hardware_and_refuses_what_it_cannot_state() {
    use pantoscope::diagnose::dataset;
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("rig");
    let synth = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_pantoscope"))
            .args(["synth", "--preset", "frame-flutter", "--seed", "4", "--out"])
            .arg(&data)
            .args(extra)
            .output()
            .unwrap()
    };
    let o = synth(&["--layout", "rig", "--installed", "ks_n_per_m=0.8"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ds = dataset::load(&data).unwrap();
    assert_eq!((ds.frfs.len(), ds.campaigns.len(), ds.histories.len()), (1, 1, 3));
    assert!(ds.histories.iter().all(|h| h.accel_x_m_per_s2.is_some() && h.mu.is_some()));
    // The campaign states the nominal k_s; the truth runs at 0.8 of it.
    let truth = pantoscope::model::preset::load(data.join("truth.toml").to_str().unwrap()).unwrap();
    let nominal = pantoscope::model::preset::load("frame-flutter").unwrap();
    let ratio = truth.params.get("ks_n_per_m") / nominal.params.get("ks_n_per_m");
    assert!((ratio - 0.8).abs() < 1e-12, "{ratio}");
    // The replay in a report runs each history as the fit does: at its stated friction, with
    // its stated dip (a 0.5 mm dip at 0.2 s starts the KB run's flutter).
    let h = pantoscope::diagnose::replay::replay_history(&truth, &ds.histories[0], ds.noise.force_n).unwrap().unwrap();
    assert_eq!((h.mu, h.mu_source), (ds.histories[0].mu.unwrap(), "stated in dataset.toml"));
    assert!(h.model.contact_loss_fraction > 0.2 && h.measured.contact_loss_fraction > 0.2, "{h:?}");
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(data.join("synth.json")).unwrap()).unwrap();
    assert_eq!(json["layout"], "rig");
    assert_eq!(json["installed"][0]["value"], 0.8);
    for (extra, says) in [
        (&["--installed", "gamma=0.5"][..], "only the rig layout"),
        (&["--layout", "rig", "--installed", "mu=0.5"][..], "`mu` is not a campaign condition"),
        (&["--layout", "rig", "--installed", "gamma=40"][..], "expected a factor in [0.1, 10]"),
        (&["--layout", "rig", "--installed", "a_mm"][..], "expected KEY=VALUE"),
        (&["--layout", "rig", "--installed", "gamma=0.5", "--installed", "gamma=0.6"][..], "given twice"),
    ] {
        let o = synth(extra);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(says), "{extra:?}: {err}");
    }
}

/// Seed 000's own rig results as its text states them (Sect. 2, Fig. 14): KB unstable above
/// |mu| ~ 0.7 with a stable 7 Hz collisional vibration, KF stable up to mu ~ 1.0; 14 points,
/// mu scatter 0.05, frequency scatter 0.5 Hz. The reference model's boundary (-0.70) agrees;
/// its ~10 Hz does not. A frame soft enough to flutter at 7 Hz would contradict the FRFs the
/// seed's authors validated their frame against: no confident cause, and the miss is shown.
#[test]
fn seed_000s_campaign_gets_no_confident_cause_from_an_implausible_frame() {
    let dir = tempfile::tempdir().unwrap();
    let mut csv = String::from("mu,observed,frequency_hz\n");
    for mu in [-0.3, -0.4, -0.5, -0.6, -0.65] {
        csv += &format!("{mu},stable,\n");
    }
    for mu in [-0.75, -0.8, -0.85, -0.9, -1.0] {
        csv += &format!("{mu},unstable,7.0\n");
    }
    for mu in [0.3, 0.5, 0.8, 1.0] {
        csv += &format!("{mu},stable,\n");
    }
    std::fs::write(dir.path().join("campaign.csv"), csv).unwrap();
    std::fs::write(
        dir.path().join("dataset.toml"),
        "[dataset]\nname = \"seed-000-fig14\"\npreset = \"frame-flutter\"\n\n[noise]\nmu = 0.05\nfrequency_hz = 0.5\n\n[[campaign]]\nfile = \"campaign.csv\"\n",
    )
    .unwrap();
    let ds = pantoscope::diagnose::dataset::load(dir.path()).unwrap();
    let obj = pantoscope::diagnose::objective::Objective::new(&ds);
    let ff = pantoscope::model::preset::load("frame-flutter").unwrap();
    let d = pantoscope::diagnose::diagnosis::diagnose(&obj, &ff, &Default::default()).unwrap();
    assert_ne!(d.verdict, Verdict::Cause, "{}", d.summary);
    // The frequency miss is what the user must see: the calibrated baseline is beyond its noise
    // in the flutter frequencies, and nothing plausible in the catalogue explains it.
    assert!(!d.calibrated.consistent_with_noise, "{}", d.summary);
    assert_eq!(d.verdict, Verdict::Unexplained, "{}", d.summary);
    assert!(d.summary.contains("(flutter frequencies)"), "{}", d.summary);
    // The frame that would flutter at 7 Hz is reported with its implausibility, not named.
    let frame = d.candidates.iter().find(|c| c.effect == "elastic_frame" && c.form == Form::Value).unwrap();
    let kw = frame.value_of("kw_n_per_m", Form::Value).unwrap().value;
    assert!(kw < 3e4, "kw {kw}");
    assert!(frame.implausible.is_some() && d.summary.contains("kw_n_per_m = "), "{}", d.summary);
    assert!(d.named.is_empty(), "{:?}", d.named);
    // The rig saw a developed collisional cycle; the model's own developed cycle at those
    // points (not only its onset) is what the 7 Hz is held against, and it misses too.
    let c = d.cycles.as_ref().expect("five unstable points with frequencies");
    assert_eq!(c.points.len(), 5);
    assert_eq!(c.collisional_points, 5, "{c:?}");
    // The calibration pulls the onset down towards 7 Hz as far as its priors let it (~8.4 Hz);
    // the developed cycle runs within a few tenths of a hertz of that onset.
    assert!(c.points.iter().all(|p| !p.failed && p.cycle_hz > 7.8 && (p.cycle_hz - p.onset_hz).abs() < 0.5), "{c:?}");
    assert!(c.misses() && d.summary.contains("developed collisional cycle runs at"), "{}", d.summary);
}

/// A campaign-only dataset whose installed plates are 0.8 of the stated gamma: calibration
/// alone (the head suspension 15 % softer, 1.5 prior sigmas) explains the campaign as well as
/// the stated factor does, and nothing pins the calibration. That is reported as an ambiguity
/// with the test that tells the two apart, not as "nothing missing".
#[test]
fn a_calibration_shift_that_mimics_a_stated_factor_is_reported_as_a_rival() {
    let dir = tempfile::tempdir().unwrap();
    let rig = dir.path().join("rig");
    let o = Command::new(env!("CARGO_BIN_EXE_pantoscope"))
        .args([
            "synth",
            "--preset",
            "frame-flutter",
            "--layout",
            "rig",
            "--installed",
            "gamma=0.8",
            "--seed",
            "11",
            "--out",
        ])
        .arg(&rig)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let toml = std::fs::read_to_string(rig.join("dataset.toml")).unwrap();
    let head = &toml[..toml.find("[[frf]]").unwrap()];
    std::fs::write(rig.join("dataset.toml"), format!("{head}[[campaign]]\nfile = \"campaign.csv\"\n")).unwrap();
    let ds = pantoscope::diagnose::dataset::load(&rig).unwrap();
    let obj = pantoscope::diagnose::objective::Objective::new(&ds);
    let ff = pantoscope::model::preset::load("frame-flutter").unwrap();
    let d = pantoscope::diagnose::diagnosis::diagnose(&obj, &ff, &Default::default()).unwrap();
    assert_eq!(d.verdict, Verdict::Ambiguous, "{}", d.summary);
    let r = d.calibration_rivals.iter().find(|r| r.effect == "plate_stiffness").expect("the stated gamma as a rival");
    assert!(r.form != Form::Value && (r.value - 0.8).abs() < 3.0 * r.std.max(0.01), "{} +- {}", r.value, r.std);
    assert!(d.summary.contains("the calibration's shift") && d.summary.contains("kh_n_per_m"), "{}", d.summary);
    let first = d.next_tests.first().expect("a next test");
    assert!(first.rival.contains("calibration at the preset's values"), "{}", first.text());
    assert!(first.proposals[0].expected_delta_chi2 >= 10.0 && !first.proposals[0].already_held, "{}", first.text());
}

/// Runs measured with the accelerometers at the pan-head body's centre of gravity: the dataset
/// says so, the model reads its accelerations there, and the reference model then fits the
/// horizontal acceleration RMS; read at the strip instead, the same model misfits it.
#[test]
fn accelerometers_at_the_head_cg_are_modelled_there() {
    use pantoscope::diagnose::{dataset, objective::Objective};
    let dir = tempfile::tempdir().unwrap();
    let rig = dir.path().join("rig");
    let o = Command::new(env!("CARGO_BIN_EXE_pantoscope"))
        .args(["synth", "--preset", "frame-flutter", "--layout", "rig", "--accelerometer", "head-cg", "--seed", "12"])
        .arg("--out")
        .arg(&rig)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let toml = std::fs::read_to_string(rig.join("dataset.toml")).unwrap();
    assert_eq!(toml.matches("accelerometer = \"head_cg\"").count(), 3, "{toml}");
    let ff = pantoscope::model::preset::load("frame-flutter").unwrap();
    let history_chi2 = |dir: &std::path::Path| -> f64 {
        let ds = dataset::load(dir).unwrap();
        let obj = Objective::new(&ds);
        let r = obj.residuals(&ff, &[]);
        r[obj.counts.linear()..].iter().map(|x| x * x).sum()
    };
    let ds = dataset::load(&rig).unwrap();
    assert!(ds.histories.iter().all(|h| h.accelerometer == pantoscope::model::Point::HeadCg));
    let right = history_chi2(&rig);
    std::fs::write(rig.join("dataset.toml"), toml.replace("accelerometer = \"head_cg\"\n", "")).unwrap();
    let wrong = history_chi2(&rig);
    eprintln!("history chi2 {right:.1} read at the head's CG, {wrong:.1} read at the strip");
    assert!(wrong > right + 10.0, "history chi2 {right} at the head's CG, {wrong} read at the strip");
    // A bad location is an input error naming the key.
    std::fs::write(
        rig.join("dataset.toml"),
        toml.replacen("accelerometer = \"head_cg\"", "accelerometer = \"roof\"", 1),
    )
    .unwrap();
    let err = dataset::load(&rig).unwrap_err().to_string();
    assert!(err.contains("roof") && err.contains("dataset.toml"), "{err}");
}

/// A subtle Stribeck effect (A = 0.6, near the rig layout's detection threshold): named, or no
/// confident cause with the effect either bounded by its fit or reported as not excluded by
/// these data with the test that would show it; never "nothing missing" left at that.
#[test]
#[ignore = "slow rig trial (about 1 min): cargo test --release -- --include-ignored runs it, as .ci/run does"]
fn rig_a_subtle_stribeck_effect_is_named_bounded_or_not_excluded() {
    let (_, d) = rig_trial("stribeck@subtle", 211);
    every_value_lies_inside_its_own_intervals(&d);
    let said = d.named.contains(&"stribeck")
        || d.not_excluded.iter().any(|n| n.effect == "stribeck")
        || d.next_tests.iter().any(|r| r.rival.contains("stribeck"));
    assert!(said || d.verdict != Verdict::NothingMissing, "{}", d.summary);
}
