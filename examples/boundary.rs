//! The knuckle-backward stability boundary along mu for the reference model and for two
//! countermeasures of seed 000 (a stiffer main-shaft support, a softer flexible plate), given
//! as designs `preset:key=value`. Run: `cargo run --release --example boundary`.

use pantoscope::{boundary, load_design, Side};

fn main() -> anyhow::Result<()> {
    for design in ["frame-flutter", "frame-flutter:ks=1e7", "frame-flutter:gamma=0.5"] {
        let b = boundary(&load_design(design)?, Side::Kb, Default::default())?;
        match b.mu() {
            Some(mu) => println!("{design:<28} KB boundary at mu = {mu:.4}"),
            None => println!("{design:<28} {b:?}"),
        }
    }
    Ok(())
}
