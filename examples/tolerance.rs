//! How likely the reference pantograph is to flutter once built, near its knuckle-backward
//! boundary: P(unstable) at mu = -0.62 with 5 % scatter on k_s, k_w, gamma and 0.05 on mu
//! (`presets/tolerance-design.toml`), for the base design and a stiffer main shaft, and which
//! tolerance drives the growth rate. Run: `cargo run --release --example tolerance`.

use pantoscope::tolerance::{self, run, sensitivity, spec};

fn main() -> anyhow::Result<()> {
    let tol = tolerance::load(concat!(env!("CARGO_MANIFEST_DIR"), "/presets/tolerance-design.toml").as_ref())?;
    for design in ["frame-flutter:mu=-0.62", "frame-flutter:mu=-0.62,ks=1e7"] {
        let (_, e) = run::design(&pantoscope::load_design(design)?, &tol, None)?;
        println!(
            "{design:<32} P(unstable) = {:.3} [{:.3}, {:.3}] over {} units",
            e.linear.p, e.linear.p_lo, e.linear.p_hi, e.linear.units
        );
    }
    let spec::Nominal::Design { model, .. } = &tol.nominal else { unreachable!("a design spec") };
    let idx = sensitivity::sobol_indices(tol.params.len(), 256, 1, 0, |u| tolerance::growth_at(model, &tol, u));
    for (p, i) in tol.params.iter().zip(&idx.inputs) {
        println!("{:<16} first-order {:.2}, total {:.2}", p.param, i.first, i.total);
    }
    Ok(())
}
