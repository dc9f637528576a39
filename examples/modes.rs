//! Load a bundled preset, change a parameter, and list its complex modes about the sliding
//! state: the seed's knuckle-backward flutter mode near 10 Hz grows at mu = -0.9.
//! Run: `cargo run --release --example modes`.

fn main() -> anyhow::Result<()> {
    let model = pantoscope::load_preset("frame-flutter")?.with("mu", -0.9)?;
    let sys = model.system()?;
    let modes = pantoscope::modes(&sys)?;
    for m in &modes.modes {
        println!("{:8.3} Hz  zeta {:+.4}  Re {:+8.3} 1/s", m.frequency_hz(), m.damping_ratio(), m.lambda.re);
    }
    let least = modes.least_stable();
    println!("least stable: {:.2} Hz, growth {:.2} 1/s", least.frequency_hz(), least.lambda.re);
    Ok(())
}
