//! Presets: every bundled one loads; each kind of bad input gets its exact error text.

use pantoscope::linear;
use pantoscope::model::preset::{self, BUNDLED};

fn base() -> &'static str {
    BUNDLED.iter().find(|(n, _)| *n == "frame-flutter").unwrap().1
}

fn err(text: &str) -> String {
    preset::parse(text, "presets/bad.toml").unwrap_err().to_string()
}

fn replaced(from: &str, to: &str) -> String {
    assert!(base().contains(from), "test fixture: `{from}` not in the preset");
    base().replace(from, to)
}

#[test]
fn every_bundled_preset_loads_and_is_stable_without_friction() {
    for (name, _) in BUNDLED {
        let m = preset::load(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(&m.name, name);
        let sys = m.system().unwrap();
        let g = linear::max_growth_rate(&sys).unwrap();
        assert!(g < 0.0, "{name} must be stable at mu = 0 (Re max {g})");
    }
}

#[test]
fn files_on_disk_equal_the_bundled_copies() {
    for (name, text) in BUNDLED {
        let on_disk = std::fs::read_to_string(format!("presets/{name}.toml")).unwrap();
        assert_eq!(&on_disk, text, "{name}");
    }
}

#[test]
fn round_trip_through_to_toml() {
    for (name, _) in BUNDLED {
        let m = preset::load(name).unwrap();
        let back = preset::parse(&preset::to_toml(&m), "roundtrip.toml").unwrap();
        assert_eq!(m.params.values(), back.params.values(), "{name}");
        assert_eq!(m.params.switches(), back.params.switches(), "{name}");
    }
}

#[test]
fn unknown_key() {
    let e = err(&replaced("gamma = 1.0 ", "gamma = 1.0\ngamma_typo = 2.0 "));
    assert!(
        e.starts_with(
            "presets/bad.toml:38: unknown key `gamma_typo` in [parameters]: expected one of knuckle_x_m, knuckle_z_m,"
        ),
        "{e}"
    );
    assert!(e.ends_with("stribeck_a, stribeck_v_m_per_s, wire_amplitude_mm, wire_wavelength_m"), "{e}");
}

#[test]
fn unknown_table() {
    let e = err(&format!("{}\n[extra]\nx = 1\n", base()));
    assert_eq!(
        e,
        "presets/bad.toml:59: unknown key `extra` in the file: expected one of [model], [parameters], [effects]"
    );
}

#[test]
fn missing_key() {
    let e = err(&replaced("kw_n_per_m = 9.0e4       # frame horizontal stiffness at J\n", ""));
    assert_eq!(
        e,
        "presets/bad.toml: missing key `kw_n_per_m` in [parameters]: expected a finite number > 0 (N/m; frame horizontal stiffness at J (elastic articulated frame))"
    );
    let e = err(&replaced("frame_elastic = true\n", ""));
    assert_eq!(
        e,
        "presets/bad.toml: missing key `frame_elastic` in [effects]: expected true or false (elastic articulated frame (false: rigid frame, w = 0))"
    );
}

#[test]
fn wrong_type() {
    assert_eq!(
        err(&replaced("m1_kg = 12.0", "m1_kg = \"twelve\"")),
        "presets/bad.toml:24: [parameters] m1_kg = \"twelve\" has the wrong type: expected a number (kg)"
    );
    assert_eq!(
        err(&replaced("frame_elastic = true", "frame_elastic = 1")),
        "presets/bad.toml:56: [effects] frame_elastic = 1 has the wrong type: expected true or false"
    );
}

#[test]
fn negative_mass() {
    assert_eq!(
        err(&replaced("m1_kg = 12.0", "m1_kg = -12.0")),
        "presets/bad.toml:24: [parameters] m1_kg = -12.0 is not valid: expected a finite number > 0 (kg; lower-arm mass (uniform bar O-K))"
    );
}

#[test]
fn non_positive_stiffness() {
    assert_eq!(
        err(&replaced("kh_n_per_m = 6.5e4", "kh_n_per_m = 0")),
        "presets/bad.toml:35: [parameters] kh_n_per_m = 0 is not valid: expected a finite number > 0 (N/m; pan-head suspension stiffness)"
    );
}

#[test]
fn not_a_number() {
    assert_eq!(
        err(&replaced("m0_kg = 5.0", "m0_kg = nan")),
        "presets/bad.toml:23: [parameters] m0_kg = nan is not valid: expected a finite number > 0 (kg; main-shaft mass)"
    );
}

#[test]
fn singular_mass_matrix() {
    let text = replaced("ih_kg_m2 = 0.15", "ih_kg_m2 = 0.0")
        .replace("ip_kg_m2 = 0.02", "ip_kg_m2 = 0.0")
        .replace("l_m = 0.15", "l_m = 0.0")
        .replace("hh_m = 0.10", "hh_m = 0.0");
    assert_eq!(
        err(&text),
        "presets/bad.toml: the mass matrix is not positive definite (smallest eigenvalue 0.000e0, DOF `theta` has no inertia): expected every DOF to carry mass; check the masses and inertias"
    );
}

#[test]
fn unknown_kind_and_syntax() {
    assert_eq!(
        err(&replaced("kind = \"articulated-frame\"", "kind = \"tripod\"")),
        "presets/bad.toml:9: [model] kind = \"tripod\" is not valid: expected one of articulated-frame, two-mass, single-mass"
    );
    assert_eq!(
        err(&replaced("m0_kg = 5.0", "m0_kg = = 5.0")),
        "presets/bad.toml:23:9: TOML syntax error: extra `=`, expected nothing"
    );
}

#[test]
fn overrides_are_validated_like_the_file() {
    let mut m = preset::load("frame-flutter").unwrap();
    let e = |o: &str, m: &mut pantoscope::model::Model| {
        preset::apply_overrides(m, &[o.to_string()]).unwrap_err().to_string()
    };
    assert_eq!(
        e("mu=abc", &mut m),
        "--set mu=abc: `abc` is not a number: expected a number in [-5, 5] (dimensionless)"
    );
    assert_eq!(e("mu=9", &mut m), "--set mu=9: mu = 9 is out of range: expected a number in [-5, 5] (dimensionless)");
    assert_eq!(e("ks", &mut m), "--set ks: expected key=value");
    assert_eq!(
        e("frame_elastic=yes", &mut m),
        "--set frame_elastic=yes: effect `frame_elastic` takes true or false, not `yes`"
    );
    assert_eq!(e("ks=-1", &mut m), "--set ks=-1: ks_n_per_m = -1 is out of range: expected a finite number > 0 (N/m)");
    assert!(e("nope=1", &mut m).starts_with("--set nope=1: unknown parameter `nope`: expected one of knuckle_x_m,"));
    // Aliases and effects apply.
    preset::apply_overrides(&mut m, &["ks=1e6".into(), "a=5".into(), "frame_elastic=false".into()]).unwrap();
    assert_eq!(m.params.get("ks_n_per_m"), 1e6);
    assert_eq!(m.params.get("a_mm"), 5.0);
    assert!(!m.params.effect("frame_elastic"));
}

#[test]
fn unknown_preset_name() {
    assert_eq!(
        preset::load("nonexistent").unwrap_err().to_string(),
        "nonexistent: cannot read the preset: no such file, and not a bundled preset (bundled: frame-flutter, double-mass, single-mass-thesis, two-mass-thesis)"
    );
}

#[test]
fn every_kind_asks_only_for_its_own_keys() {
    // Assembly reads parameters by key; a typo there would panic. Assemble every kind from its
    // bundled preset with every effect combination.
    for (name, _) in BUNDLED {
        let m = preset::load(name).unwrap();
        let n = m.params.effect_specs().len();
        for bits in 0..(1u32 << n) {
            let mut v = m.clone();
            for i in 0..n {
                let key = v.params.effect_specs()[i].key;
                v.params.set_effect(key, bits & (1 << i) != 0).unwrap();
            }
            v.system().unwrap();
        }
    }
}
