//! One variant's time history: the knuckle-backward limit cycle of the reference model, its
//! contact losses and the friction coefficient the joint forces show.
//! Run: `cargo run --release --example history`.

use pantoscope::{load_preset, record_history, Recording, RunConfig};

fn main() -> anyhow::Result<()> {
    let sys = load_preset("frame-flutter")?.with("mu", -0.9)?.system()?;
    let h = record_history(&sys, &RunConfig::new(3.0, 1e-4), Recording { every: 10, accelerations: false })?;
    let lost = h.samples.iter().filter(|s| !s.in_contact).count();
    println!("{} samples, contact lost in {lost}; outcome {:?}", h.samples.len(), h.outcome.class);
    println!("frequency {:.2} Hz, mu from joint forces {:.3}", h.outcome.frequency_hz, h.outcome.mu_estimate);
    Ok(())
}
