//! The thesis' single-mass pantograph on its rigid conductor rail at three speeds, run as an
//! ensemble on the CPU backend: contact-force statistics per speed.
//! Run: `cargo run --release --example rail`.

use pantoscope::{load_rail, select_backend, BackendChoice, Precision, RailSetup};

fn main() -> anyhow::Result<()> {
    let model = load_rail("rail-thesis-1dof")?;
    let setups = [10.0, 20.0, 30.0]
        .iter()
        .map(|&v| Ok(RailSetup::new(&model.with("speed_m_per_s", v)?, 2e-4)?))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let backend = select_backend(BackendChoice::Cpu, Precision::F64, false)?.backend;
    for (v, s) in [10.0, 20.0, 30.0].iter().zip(backend.run_rail(&setups)?) {
        println!(
            "{v:>4} m/s: mean {:6.1} N, std (20 Hz) {:6.1} N, contact loss {:5.1} %",
            s.filtered.mean_n, s.filtered.std_n, s.contact_loss_pct
        );
    }
    Ok(())
}
