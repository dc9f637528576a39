//! Command-line front end: clap options turned into validated models, then handed to the
//! library. Every command prints a readable table, or JSON with `--json`.

mod args;
mod atlas_cmds;
mod data_cmds;
mod diagnose_cmds;
mod linear_cmds;
mod progress;
mod rail_cmds;
mod serve_cmd;
mod sim_cmds;
mod tolerance_cmds;

use anyhow::Result;
use clap::{Parser, Subcommand};

pub use args::*;

#[derive(Debug, Parser)]
#[command(name = "pantoscope", version, about = "Parameter-space explorer for railway pantograph dynamics")]
pub struct Cli {
    /// No progress bars, stage lines or notes on stderr (errors and warnings still print).
    #[arg(long, global = true)]
    pub quiet: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Complex modes at the static sliding state: frequency, damping ratio, growth rate, dominant DOFs.
    Modes(ModesArgs),
    /// Friction stability boundary along mu, by bisection, on either running direction.
    Boundary(BoundaryArgs),
    /// Vertical accelerance at the strip, free and in contact: CSV, PNG with labelled peaks.
    Frf(FrfArgs),
    /// Eigenvalues along a parameter path, modes tracked by MAC, the coupling pair highlighted.
    Track(TrackArgs),
    /// Nonlinear time history of one variant: CSV, PNG (contact force, contact loss, accelerations, joint forces), outcome.
    Simulate(SimulateArgs),
    /// Nonlinear outcomes (and the linear prediction) of many variants along one parameter, on a backend.
    Scan(ScanArgs),
    /// Integrate one batch on every available backend and a scalar f64 loop; print rates and ratios.
    Bench(BenchArgs),
    /// Design-space atlas of a sweep spec: linear and nonlinear stability per cell, CSV, JSON, heatmaps.
    Atlas(AtlasArgs),
    /// Join the shards of an atlas, trigger or tolerance map (from `--shard i/n`) into exactly the unsharded map.
    Merge(MergeArgs),
    /// Countermeasures side by side: atlases of a base and variants on the same axes and scale.
    Compare(CompareArgs),
    /// Pantograph on a rigid conductor rail: one run, contact-force statistics (raw and 20 Hz), CSV, PNGs.
    Rail(RailArgs),
    /// Rail benchmark: computing seconds per simulated second of one run, ensemble variant-seconds per wall second.
    RailBench(RailBenchArgs),
    /// Friction coefficient from joint-force histories (seed 000's method: f_x/f_z, 5 Hz, per trend, up to the onset).
    MuEstimate(MuEstimateArgs),
    /// Synthetic dataset (docs/data-format.md) from a model with chosen effects and seeded measurement noise.
    Synth(SynthArgs),
    /// Replay a dataset with a model: FRF residuals and peaks, misclassified campaign points, time-history features.
    Replay(ReplayArgs),
    /// Diagnose a dataset: replay, calibrate the baseline, fit every catalogue effect, name the cause, write the extended preset.
    Diagnose(DiagnoseArgs),
    /// Hidden-effect trials over many seeds: the diagnosis' confusion matrix.
    DiagnoseBench(DiagnoseBenchArgs),
    /// Probability of instability under manufacturing tolerances: P(unstable) with its interval, per design or sweep cell.
    Tolerance(ToleranceArgs),
    /// Trigger-amplitude map: the smallest wire dip that starts the collisional limit cycle, per sweep cell.
    Trigger(TriggerArgs),
    /// Criticality of the flutter onset: a slow mu ramp through the boundary and back (subcritical, hard or soft onset).
    Criticality(CriticalityArgs),
    /// Periodic orbits by Newton shooting (Floquet multipliers from the batched integrator),
    /// followed in mu: largest gap, contact loss, stability and events (fold, period doubling,
    /// torus, grazing) against mu.
    Continuation(ContinuationArgs),
    /// Which tolerance matters: first-order and total Sobol indices of the growth rate, ranked, with bootstrap intervals.
    Sensitivity(SensitivityArgs),
    /// Serve an output folder on 127.0.0.1: its page, and a clicked atlas cell's modes and time history.
    Serve(ServeArgs),
}

/// Run a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    progress::set_quiet(cli.quiet);
    match cli.command {
        Command::Modes(a) => linear_cmds::modes(a),
        Command::Boundary(a) => linear_cmds::boundary(a),
        Command::Frf(a) => linear_cmds::frf(a),
        Command::Track(a) => linear_cmds::track(a),
        Command::Simulate(a) => sim_cmds::simulate(a),
        Command::Scan(a) => sim_cmds::scan(a),
        Command::Bench(a) => sim_cmds::bench(a),
        Command::Atlas(a) => atlas_cmds::atlas(a),
        Command::Merge(a) => atlas_cmds::merge(a),
        Command::Compare(a) => atlas_cmds::compare(a),
        Command::Rail(a) => rail_cmds::rail(a),
        Command::RailBench(a) => rail_cmds::rail_bench(a),
        Command::MuEstimate(a) => data_cmds::mu_estimate(a),
        Command::Synth(a) => data_cmds::synth(a),
        Command::Replay(a) => data_cmds::replay(a),
        Command::Diagnose(a) => diagnose_cmds::diagnose(a),
        Command::DiagnoseBench(a) => diagnose_cmds::bench(a),
        Command::Tolerance(a) => tolerance_cmds::tolerance(a),
        Command::Sensitivity(a) => tolerance_cmds::sensitivity(a),
        Command::Trigger(a) => tolerance_cmds::trigger(a),
        Command::Criticality(a) => tolerance_cmds::criticality(a),
        Command::Continuation(a) => tolerance_cmds::continuation(a),
        Command::Serve(a) => serve_cmd::serve(a),
    }
}

pub use pantoscope::error::InputError;

/// `wrote DIR: a, b, c`: every file of a finished output set, from the manifest its commit
/// wrote (a list kept by hand forgets files, as it forgot index.html).
fn wrote(out: &std::path::Path) -> String {
    let mut names = pantoscope::io::manifest_files(out);
    names.sort();
    format!("wrote {}: {}", out.display(), names.join(", "))
}
