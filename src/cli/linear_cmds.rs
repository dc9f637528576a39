//! `modes`, `boundary`, `frf` and `track`: the linear-analysis commands.

use anyhow::Result;
use serde::Serialize;
use serde_json::json;

use super::{wrote, BoundaryArgs, FrfArgs, InputError, ModesArgs, SideArg, TrackArgs};
use pantoscope::bifurcation::{self, HopfPoint};
use pantoscope::io::Provenance;
use pantoscope::linear::{self, outputs, Boundary, BoundaryOptions, Side};

pub(super) fn modes(a: ModesArgs) -> Result<()> {
    let model = a.model.load()?;
    let sys = model.system()?;
    let ma = linear::modes(&sys)?;
    let summaries: Vec<_> = ma.modes.iter().map(|m| ma.summarize(&sys, m)).collect();
    if a.json {
        let out = json!({
            "provenance": Provenance::new("modes", &model),
            "static_contact_force_n": ma.linearised.contact_force_n,
            "max_growth_rate_per_s": ma.max_growth_rate(),
            "stable": ma.max_growth_rate() <= 0.0,
            "modes": summaries,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "{} ({}), mu = {}, static contact force {:.2} N",
        model.name,
        model.origin,
        model.params.get("mu"),
        ma.linearised.contact_force_n
    );
    for line in outputs::modes_table(&ma, &summaries) {
        println!("{line}");
    }
    println!(
        "{}: Re(lambda)max = {:.4} 1/s",
        if ma.max_growth_rate() > 0.0 { "UNSTABLE" } else { "stable" },
        ma.max_growth_rate()
    );
    Ok(())
}

pub(super) fn boundary(a: BoundaryArgs) -> Result<()> {
    let model = a.model.load()?;
    if !(a.mu_max > 0.0 && a.mu_max <= 5.0) {
        return Err(
            InputError(format!("--mu-max {}: expected a number in (0, 5]", pantoscope::io::num(a.mu_max))).into()
        );
    }
    if !(a.tol >= linear::boundary::MIN_TOLERANCE && a.tol < a.mu_max) {
        return Err(InputError(format!(
            "--tol {}: expected a number in [{:e}, mu-max) (finer than that the bisection cannot resolve mu)",
            pantoscope::io::num(a.tol),
            linear::boundary::MIN_TOLERANCE
        ))
        .into());
    }
    let sides: &[Side] = match a.side {
        SideArg::Kb => &[Side::Kb],
        SideArg::Kf => &[Side::Kf],
        SideArg::Both => &[Side::Kb, Side::Kf],
    };
    let opts = BoundaryOptions { mu_max: a.mu_max, tolerance: a.tol, ..Default::default() };
    #[derive(Serialize)]
    struct Row {
        side: Side,
        #[serde(flatten)]
        result: Boundary,
        /// The normal form of the Hopf point there, or why there is none.
        hopf: Option<HopfPoint>,
        hopf_error: Option<String>,
    }
    let rows: Vec<Row> = sides
        .iter()
        .map(|&side| {
            let result = linear::boundary(&model, side, opts)?;
            let (hopf, hopf_error) = match &result {
                Boundary::Boundary { .. } => match bifurcation::hopf_on_side(&model, side) {
                    Ok(h) => (h, None),
                    Err(e) => (None, Some(e.to_string())),
                },
                _ => (None, None),
            };
            Ok(Row { side, result, hopf, hopf_error })
        })
        .collect::<Result<_>>()?;
    let bautin = match &a.bautin {
        Some(spec) => Some(bautin_search(&model, sides, spec)?),
        None => None,
    };
    if a.json {
        let out = json!({ "provenance": Provenance::new("boundary", &model), "tolerance": a.tol, "sides": rows,
                          "bautin": bautin });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "{} ({}), stability boundary along mu (tolerance {})",
        model.name,
        model.origin,
        pantoscope::io::num(a.tol)
    );
    for r in &rows {
        let text = match &r.result {
            Boundary::Boundary { mu, frequency_hz, .. } => {
                format!("unstable beyond mu = {mu:.4} (flutter at {frequency_hz:.2} Hz)")
            }
            Boundary::StableTo { mu_max, max_growth_rate_per_s } => {
                format!("stable up to mu = {mu_max} (Re(lambda)max at most {max_growth_rate_per_s:.3} 1/s)")
            }
            Boundary::UnstableAtZero { growth_rate_per_s } => {
                format!("unstable already at mu = 0 (Re(lambda)max = {growth_rate_per_s:.3} 1/s)")
            }
        };
        println!("  {:<32} {}", r.side.label(), text);
        if let Some(h) = &r.hopf {
            println!("  {:<32} {}", "", hopf_text(h));
        } else if let Some(e) = &r.hopf_error {
            println!("  {:<32} no Hopf normal form: {e}", "");
        }
    }
    if let Some(found) = &bautin {
        for (side, b) in found {
            match b {
                Some(b) => println!(
                    "  {:<32} Bautin point at {} = {} (mu = {:.6}, {:.2} Hz): l1 from {} to {}, l2 = {}",
                    side.label(),
                    b.key,
                    pantoscope::io::num_short(b.value),
                    b.mu,
                    b.frequency_hz,
                    pantoscope::io::num_short(b.l1_from),
                    pantoscope::io::num_short(b.l1_to),
                    pantoscope::io::num_short(b.l2)
                ),
                None => println!("  {:<32} no Bautin point: l1 keeps its sign along the range", side.label()),
            }
        }
    }
    Ok(())
}

/// The Hopf point in one line: l1, the kind, and the band where the smooth normal form holds.
fn hopf_text(h: &HopfPoint) -> String {
    format!(
        "Hopf point: l1 = {} ({}); its cycle opens the contact within |mu - mu_b| < {}{}{}",
        pantoscope::io::num_short(h.l1),
        h.kind.key(),
        pantoscope::io::num_short(h.smooth_band_mu),
        if h.wire_amplitude_m != 0.0 {
            "; of the unforced field: the wire profile makes the sliding state a forced response"
        } else {
            ""
        },
        if h.one_sided_damping {
            " (l1 is of the smooth field with contact damping on both signs of y', as the linear analysis takes it)"
        } else {
            ""
        }
    )
}

/// `--bautin KEY:FROM:TO` on every side with a boundary.
fn bautin_search(
    model: &pantoscope::model::Model,
    sides: &[Side],
    spec: &str,
) -> Result<Vec<(Side, Option<bifurcation::BautinPoint>)>> {
    let parts: Vec<&str> = spec.split(':').collect();
    let bad = || InputError(format!("--bautin {spec}: expected KEY:FROM:TO, e.g. stribeck_a:0:0.3"));
    let [key, from, to] = parts.as_slice() else { return Err(bad().into()) };
    let (from, to): (f64, f64) = (from.trim().parse().map_err(|_| bad())?, to.trim().parse().map_err(|_| bad())?);
    if !(from.is_finite() && to.is_finite()) || from == to || *key == "mu" {
        return Err(InputError(format!(
            "--bautin {spec}: expected a parameter other than mu and two different finite values"
        ))
        .into());
    }
    // Both ends must be valid values of the parameter (the model's own checks, with its message).
    model.with(key, from)?;
    model.with(key, to)?;
    sides.iter().map(|&side| Ok((side, bifurcation::bautin_between(model, side, key, from, to)?))).collect()
}

/// The frequency range `frf` accepts, Hz.
const FRF_MIN_HZ: f64 = 1e-3;
const FRF_MAX_HZ: f64 = 1e5;

pub(super) fn frf(a: FrfArgs) -> Result<()> {
    let model = a.model.load()?;
    // A pantograph's dynamics lie far inside 1 mHz..100 kHz; a range beyond it only finds the
    // numerical floor's peaks (1e-300..1e300 "found" one at 3.3e9 Hz).
    if !(a.fmin >= FRF_MIN_HZ && a.fmax > a.fmin && a.fmax <= FRF_MAX_HZ) {
        return Err(InputError(format!(
            "--fmin {} --fmax {}: expected {FRF_MIN_HZ} <= fmin < fmax <= {FRF_MAX_HZ} Hz",
            pantoscope::io::num(a.fmin),
            pantoscope::io::num(a.fmax)
        ))
        .into());
    }
    if a.points < 16 {
        return Err(InputError(format!("--points {}: expected at least 16", a.points)).into());
    }
    pantoscope::resources::Estimate {
        what: format!("frf, {} frequencies", a.points),
        bytes: a.points as f64 * pantoscope::resources::FRF_POINT_BYTES,
        variant_steps: 0.0,
    }
    .check(a.allow_large)?;
    let r = outputs::write_frf(&model, a.fmin, a.fmax, a.points, &a.out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r.meta)?);
    } else {
        let list =
            |p: &[linear::Peak]| p.iter().map(|p| format!("{:.2}", p.frequency_hz)).collect::<Vec<_>>().join(", ");
        println!("{}: FRF peaks [Hz]", model.name);
        println!("  free:       {}", list(&r.free_peaks));
        println!("  in contact: {}", list(&r.contact_peaks));
        println!("{}", wrote(&a.out));
    }
    Ok(())
}

pub(super) fn track(a: TrackArgs) -> Result<()> {
    let model = a.model.load()?;
    let pi = a.path.resolve(&model)?;
    let key = model.params.spec(pi).key;
    if a.steps == 0 || a.steps > 100_000 {
        return Err(InputError(format!("--steps {}: expected 1..=100000", a.steps)).into());
    }
    // Below 0.1 Hz the plot would hold none of a pantograph's modes (the lowest is near 1 Hz).
    if !(a.plot_fmax.is_finite() && a.plot_fmax >= 0.1 && a.plot_fmax <= FRF_MAX_HZ) {
        return Err(InputError(format!(
            "--plot-fmax {}: expected a frequency in [0.1, {FRF_MAX_HZ}] Hz",
            pantoscope::io::num(a.plot_fmax)
        ))
        .into());
    }
    let r = outputs::write_track(&model, key, (a.path.from, a.path.to), a.steps, a.plot_fmax, &a.out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r.meta)?);
    } else {
        let tr = &r.tracking;
        println!(
            "{}: {} modes tracked along {key} from {} to {} ({} steps)",
            model.name,
            tr.tracks.len(),
            a.path.from,
            a.path.to,
            a.steps
        );
        if let Some((x, y)) = tr.coupling_pair {
            println!("  coupling pair: mode {x} (max Re {:.3} 1/s) with mode {y}", tr.tracks[x].max_re());
        }
        println!("{}", wrote(&a.out));
    }
    Ok(())
}
