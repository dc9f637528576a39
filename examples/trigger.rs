//! Beyond the linear boundary for the reference pantograph: a slow mu ramp through its
//! knuckle-backward boundary and back (is the onset soft, hard or subcritical?), and the same
//! for a very soft flexible plate. Run: `cargo run --release --example trigger`.

use pantoscope::trigger::criticality::{ramp, RampOptions};
use pantoscope::{boundary, load_design, Side};

fn main() -> anyhow::Result<()> {
    let opts = RampOptions { width: 0.15, steps: 21, segment_s: 3.0, ..Default::default() };
    for design in ["frame-flutter", "frame-flutter:gamma=0.2"] {
        let m = load_design(design)?;
        let Some(mu_b) = boundary(&m, Side::Kb, Default::default())?.mu() else { continue };
        let c = ramp(&m, mu_b, &opts)?;
        println!(
            "{design:<24} mu_b {mu_b:.3}: {} onset, cycle seen from mu {:?} up, down to mu {:?}",
            c.onset.key(),
            c.onset_mu.map(|v| (v * 1000.0).round() / 1000.0),
            c.extinction_mu.map(|v| (v * 1000.0).round() / 1000.0)
        );
    }
    Ok(())
}
