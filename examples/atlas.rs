//! A design-space atlas from a sweep spec, linear only (a second or two): the KB boundary over
//! friction and main-shaft stiffness, written to `out/example-atlas`.
//! Run: `cargo run --release --example atlas`.

use pantoscope::{load_sweep, write_atlas, AnySweep, Shard, SweepKind};

fn main() -> anyhow::Result<()> {
    let AnySweep::Friction(mut sweep) = load_sweep("presets/atlas-mu-ks.toml".as_ref())? else {
        anyhow::bail!("expected a friction sweep");
    };
    sweep.run.nonlinear = false;
    let out = std::path::Path::new("out/example-atlas");
    let run = write_atlas(&sweep, None, Shard::WHOLE, &[], out, |_, _| {})?;
    println!("{} cells of {}", run.cells, sweep.name());
    for line in run.summary {
        println!("{line}");
    }
    println!("files in {}: atlas.csv, atlas.json, {}", out.display(), run.files.join(", "));
    Ok(())
}
