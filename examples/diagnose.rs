//! Measured data against a model: synthesise a dataset from the reference pantograph with a
//! softer flexible plate (gamma = 0.5), then diagnose it against the reference; the diagnosis
//! names the plate and fits gamma. Outputs in `out/example-diagnose`. Takes a few seconds.
//! Run: `cargo run --release --example diagnose`.

use pantoscope::diagnose::synth;
use pantoscope::{load_dataset, load_preset, write_diagnosis, DiagnoseOptions};

fn main() -> anyhow::Result<()> {
    let out = std::path::Path::new("out/example-diagnose");
    let reference = load_preset("frame-flutter")?;
    let data = out.join("data");
    let how = synth::Written {
        layout: synth::Layout::Full,
        installed: &[],
        level: 1.0,
        seed: 7,
        accelerometer: pantoscope::model::Point::Strip,
    };
    synth::write_with_effects(&reference, "frame-flutter", &[], &["plate_stiffness=0.5".into()], &how, None, &data)?;
    let ds = load_dataset(&data)?;
    let run = write_diagnosis(&ds, &reference, &[], &DiagnoseOptions::default(), &out.join("report"))?;
    println!("{}", run.diagnosis.summary);
    println!("report: {}", out.join("report/report.md").display());
    Ok(())
}
