//! Integrate many variants at once on a backend (the CPU here; `BackendChoice::Auto` takes a
//! hardware GPU when there is one) and classify each run.
//! Run: `cargo run --release --example batch`.

use pantoscope::{classify, load_preset, select_backend, BackendChoice, Batch, Precision, RunConfig};

fn main() -> anyhow::Result<()> {
    let base = load_preset("frame-flutter")?;
    let mus: Vec<f64> = (0..13).map(|i| -1.2 + 0.2 * i as f64).collect();
    let systems = mus.iter().map(|&mu| Ok(base.with("mu", mu)?.system()?)).collect::<anyhow::Result<Vec<_>>>()?;
    let cfg = RunConfig::new(4.0, 1e-4);
    let batch = Batch::from_systems(&systems, &cfg)?;
    let backend = select_backend(BackendChoice::Cpu, Precision::F32, false)?.backend;
    let acc = backend.run(&batch, &cfg)?;
    println!("{} variants on {}", batch.len(), backend.name());
    for (mu, a) in mus.iter().zip(&acc) {
        let o = classify(a, &cfg);
        println!("mu {mu:+.1}: {:<24} contact loss {:.3}", o.class.label(), o.contact_loss_fraction);
    }
    Ok(())
}
