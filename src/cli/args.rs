//! The options of every command (clap derive), with the checks that need only the options.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, ValueEnum};

use super::InputError;
use pantoscope::model::{preset, Model, PresetError};

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct DiagnoseArgs {
    /// The baseline model (default: the preset the dataset names).
    #[arg(long)]
    pub preset: Option<String>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Dataset folder (docs/data-format.md).
    #[arg(long)]
    pub data: PathBuf,
    /// Articulated-frame preset whose frame an elastic-frame extension of a lumped model takes.
    #[arg(long, default_value = "frame-flutter")]
    pub frame_template: String,
    /// Output directory (created): report.md, report.json, extended.toml, before-*.png, after-*.png.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct DiagnoseBenchArgs {
    /// Seeds per scenario (FIRST..FIRST+N-1).
    #[arg(long, allow_hyphen_values = true, default_value_t = 5)]
    pub seeds: u64,
    /// First seed (the tests use seeds below 1000; the bench's goals are measured from 1001).
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Dataset layout: `full` (experiments chosen to expose every effect) or `rig` (what a
    /// friction test rig measures).
    #[arg(long, value_enum, default_value_t = pantoscope::diagnose::synth::Layout::Full)]
    pub layout: pantoscope::diagnose::synth::Layout,
    /// Noise level of the synthetic data (1 = typical rig noise).
    #[arg(long, allow_hyphen_values = true, default_value_t = 1.0)]
    pub noise: f64,
    /// Scenarios to run (default: all of the layout's; `--layout rig` lists its own, e.g.
    /// `stated-ks`, `contact_damping+stated-ks`, `histories-only:contact_damping`).
    #[arg(long = "scenario")]
    pub scenarios: Vec<String>,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct ReplayArgs {
    /// Dataset folder (docs/data-format.md).
    #[arg(long)]
    pub data: PathBuf,
    /// Model to replay with (default: the preset the dataset names).
    #[arg(long)]
    pub preset: Option<String>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Output directory (created): replay.json, report.md, frf-N.png, campaign-N.png, history-N.png.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct SynthArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Switch on a catalogue effect at a strength: shaft_compliance=8e5, elastic_frame=9e4, stribeck=0.5,
    /// contact_damping=800, contact_offset=10, plate_stiffness=0.5, joint_damping=5e-4.
    #[arg(long = "effect", value_name = "NAME=VALUE")]
    pub effects: Vec<String>,
    /// Noise level: 1 = typical rig noise (0.5 dB FRF, 0.03 in mu, 2 N on forces); 0 = none.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1.0)]
    pub noise: f64,
    #[arg(long, allow_hyphen_values = true)]
    pub seed: u64,
    /// The preset the dataset names for comparison (default: --preset).
    #[arg(long)]
    pub compare_with: Option<String>,
    /// Dataset layout: `full` (experiments chosen to expose every effect) or `rig` (only what
    /// a friction test rig measures: free FRF at the strip, one campaign over five settings,
    /// three dip-excited runs; docs/data-format.md).
    #[arg(long, value_enum, default_value_t = pantoscope::diagnose::synth::Layout::Full)]
    pub layout: pantoscope::diagnose::synth::Layout,
    /// Rig layout: installed hardware that differs from what the campaign states on every row:
    /// ks_n_per_m=0.8 or gamma=0.6 (actual = factor x stated), a_mm=12 (actual = stated + 12 mm).
    #[arg(long = "installed", value_name = "KEY=VALUE", allow_hyphen_values = true)]
    pub installed: Vec<String>,
    /// Rig layout: where the runs' accelerometers sit (`strip`, `head-cg`: the pan-head body's
    /// centre of gravity, `joint`: the pan-head joint); stated in dataset.toml.
    #[arg(long, value_enum, default_value_t = AccelAt::Strip)]
    pub accelerometer: AccelAt,
    /// Output dataset folder (created).
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
#[group(required = true, multiple = false, id = "source")]
pub struct MuSource {
    /// A dataset folder (docs/data-format.md): every time history in it with joint forces.
    #[arg(long, group = "source")]
    pub data: Option<PathBuf>,
    /// One time-history CSV (the format of docs/data-format.md, or `simulate`'s history.csv).
    #[arg(long, group = "source")]
    pub history: Option<PathBuf>,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct MuEstimateArgs {
    #[command(flatten)]
    pub source: MuSource,
    /// Output directory (created): mu.json and one mu-N.png per history.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct RailBenchArgs {
    #[arg(long, default_value = "rail-thesis-1dof")]
    pub preset: String,
    #[arg(long, allow_hyphen_values = true, default_value_t = 2e-4)]
    pub dt: f64,
    /// Ensemble size (speeds from 0.5 to 1.5 times the preset's).
    #[arg(long, allow_hyphen_values = true, default_value_t = 64)]
    pub variants: usize,
    /// Repeats of the single run (best and median are reported).
    #[arg(long, allow_hyphen_values = true, default_value_t = 7)]
    pub repeats: usize,
    /// Also measure a software GPU adapter (lavapipe) when no hardware one exists.
    #[arg(long)]
    pub allow_software_gpu: bool,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct RailArgs {
    /// Rail preset file, or a bundled one (rail-thesis-1dof, rail-thesis-2dof, rail-winkler-1dof, rail-frame-flutter).
    #[arg(long)]
    pub preset: String,
    /// Train speed (m/s); overrides the pantograph's speed_m_per_s.
    #[arg(long, allow_hyphen_values = true)]
    pub speed: Option<f64>,
    /// Override a rail or pantograph parameter: --set span_m=12 --set f0_n=100.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Time step (s); the statistics are converged at 2e-4 for the bundled presets (tests/rail.rs).
    #[arg(long, allow_hyphen_values = true, default_value_t = 2e-4)]
    pub dt: f64,
    #[arg(long, value_enum, default_value_t = pantoscope::precision::Precision::F64)]
    pub precision: pantoscope::precision::Precision,
    /// Output directory (created): rail.csv, rail.png, spectrum.png, rail.json.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
    /// Run even where the memory estimate exceeds what this machine can give.
    #[arg(long)]
    pub allow_large: bool,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct CompareArgs {
    /// The base design: a preset (file or bundled name), optionally with overrides,
    /// e.g. `frame-flutter` or `frame-flutter:ks=1e7,gamma=0.5`.
    pub base: String,
    /// Variants, written like the base.
    #[arg(required = true)]
    pub variants: Vec<String>,
    /// Sweep spec giving the axes and run settings (its preset is replaced by each design).
    #[arg(long)]
    pub sweep: PathBuf,
    /// Tolerance spec naming one `design`: each design gets P(unstable) (linear, with its 95 %
    /// interval) at that design's overrides (the operating point, e.g. mu) under its tolerances.
    #[arg(long)]
    pub tolerance: Option<PathBuf>,
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub backend: BackendArgs,
    #[arg(long)]
    pub linear_only: bool,
    /// Run even where the memory estimate exceeds what this machine can give.
    #[arg(long)]
    pub allow_large: bool,
    /// Refine the time integration adaptively with this many levels (overrides the spec's
    /// `[run] refine`): level 0 integrates every 2^LEVELS-th point, finer levels only where
    /// neighbours disagree; the other cells are inferred (marked in the CSV).
    #[arg(long, value_name = "LEVELS")]
    pub refine: Option<u32>,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct AtlasArgs {
    /// Sweep spec (TOML), e.g. presets/atlas-mu-a.toml.
    pub spec: PathBuf,
    /// Output directory (created): atlas.csv, atlas.json, PNG heatmaps.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub backend: BackendArgs,
    /// Compute one slice of the grid: shard i of n (0-based), for cluster job arrays.
    #[arg(long, allow_hyphen_values = true)]
    pub shard: Option<String>,
    /// Linear analysis only (overrides the spec's [run] nonlinear).
    #[arg(long)]
    pub linear_only: bool,
    /// Overlay measured stability points: CSV with the axis columns and observed = stable|unstable, or a
    /// dataset's campaign.csv as it is (a missing second axis is the sweep's value; rows at other
    /// conditions are left out, and said so).
    #[arg(long)]
    pub measured: Option<PathBuf>,
    /// Run even where the memory estimate exceeds what this machine can give.
    #[arg(long)]
    pub allow_large: bool,
    /// Refine the time integration adaptively with this many levels (overrides the spec's
    /// `[run] refine`): level 0 integrates every 2^LEVELS-th point, finer levels only where
    /// neighbours disagree; the other cells are inferred (marked in the CSV).
    #[arg(long, value_name = "LEVELS")]
    pub refine: Option<u32>,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct MergeArgs {
    /// The spec the shards were computed from: the sweep spec for atlas and trigger shards,
    /// the tolerance spec for tolerance shards.
    pub spec: PathBuf,
    /// Shard output directories, all of one kind, read from their files: atlas (atlas.csv,
    /// atlas.json), trigger (trigger.csv, trigger.json) or tolerance (probability.csv,
    /// tolerance.json) shards.
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// Output directory (created): the whole map as the unsharded run writes it, figures and
    /// index.html included.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct ScanArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    #[command(flatten)]
    pub path: PathArgs,
    /// Number of variants (evenly spaced, ends included).
    #[arg(long, allow_hyphen_values = true, default_value_t = 49)]
    pub count: usize,
    /// Simulated time per variant (s).
    #[arg(long = "t", allow_hyphen_values = true, default_value_t = 6.0)]
    pub t_end: f64,
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-4)]
    pub dt: f64,
    #[command(flatten)]
    pub backend: BackendArgs,
    /// Output directory (created): scan.csv, scan.png, scan.json.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
    /// Run even where the memory estimate exceeds what this machine can give.
    #[arg(long)]
    pub allow_large: bool,
}

/// Which backend integrates, in which precision.
#[derive(Debug, Args, Clone, Copy)]
pub struct BackendArgs {
    /// auto: a hardware GPU if there is one, else the CPU (said on stderr).
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: pantoscope::backend::BackendChoice,
    #[arg(long, value_enum, default_value = "f32")]
    pub precision: pantoscope::precision::Precision,
    /// Let `gpu`/`auto` use a software adapter (Mesa's lavapipe).
    #[arg(long)]
    pub allow_software_gpu: bool,
}

impl BackendArgs {
    pub fn select(&self) -> Result<Box<dyn pantoscope::backend::Backend>> {
        let s = pantoscope::backend::select(self.backend, self.precision, self.allow_software_gpu)?;
        if let Some(note) = s.note {
            eprintln!("pantoscope: {note}");
        }
        Ok(s.backend)
    }
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Simulated time (s).
    #[arg(long = "t", allow_hyphen_values = true, default_value_t = 6.0)]
    pub t_end: f64,
    /// Time step (s).
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-4)]
    pub dt: f64,
    /// Largest DOF velocity of the initial least-stable-mode disturbance (m/s).
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-3)]
    pub kick: f64,
    /// Output directory (created): history.csv, history.png, outcome.json.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
    /// Run even where the memory estimate exceeds what this machine can give.
    #[arg(long)]
    pub allow_large: bool,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct BenchArgs {
    /// Preset whose variants (mu from -1.2 to 1.2) are integrated.
    #[arg(long, default_value = "frame-flutter")]
    pub preset: String,
    #[arg(long, allow_hyphen_values = true, default_value_t = 4096)]
    pub variants: usize,
    #[arg(long, allow_hyphen_values = true, default_value_t = 20000)]
    pub steps: u32,
    /// Also measure a software GPU adapter (lavapipe) when no hardware one exists.
    #[arg(long)]
    pub allow_software_gpu: bool,
    #[arg(long)]
    pub json: bool,
    /// Run even where the memory estimate exceeds what this machine can give.
    #[arg(long)]
    pub allow_large: bool,
    /// Instead: the mu x a atlas at --size x --size cells, integrated in full and refined
    /// (--refine levels), on the CPU in f32; cells integrated, wall times and their ratios.
    #[arg(long)]
    pub atlas: bool,
    #[arg(long, allow_hyphen_values = true, default_value_t = 256)]
    pub size: usize,
    #[arg(long, allow_hyphen_values = true, default_value_t = 4)]
    pub refine: u32,
}

/// Which preset, with which overrides.
#[derive(Debug, Args, Clone)]
pub struct ModelArgs {
    /// Preset file, or the name of a bundled preset (frame-flutter, double-mass, single-mass-thesis, two-mass-thesis).
    #[arg(long)]
    pub preset: String,
    /// Override a preset parameter or effect, validated like the file: --set mu=-0.9 --set frame_elastic=false.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
}

/// A straight path through one parameter.
#[derive(Debug, Args, Clone)]
pub struct PathArgs {
    /// Parameter to vary (any preset parameter; aliases such as ks, a accepted).
    #[arg(long, default_value = "mu")]
    pub param: String,
    #[arg(long, allow_hyphen_values = true)]
    pub from: f64,
    #[arg(long, allow_hyphen_values = true)]
    pub to: f64,
}

impl PathArgs {
    /// The parameter's index in `model`, with both ends checked like a preset value.
    pub fn resolve(&self, model: &Model) -> Result<usize, InputError> {
        let i = model.params.require(&self.param).map_err(|e| InputError(format!("--param {}: {e}", self.param)))?;
        let key = model.params.spec(i).key;
        for v in [self.from, self.to] {
            model.with(key, v).map_err(|e| InputError(format!("--from/--to: {e}")))?;
        }
        Ok(i)
    }
}

impl ModelArgs {
    pub fn load(&self) -> Result<Model, PresetError> {
        let mut model = preset::load(&self.preset)?;
        preset::apply_overrides(&mut model, &self.overrides)?;
        Ok(model)
    }
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct ModesArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SideArg {
    Kb,
    Kf,
    Both,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct BoundaryArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    #[arg(long, value_enum, default_value = "both")]
    pub side: SideArg,
    /// Largest |mu| examined.
    #[arg(long, allow_hyphen_values = true, default_value_t = 3.0)]
    pub mu_max: f64,
    /// Bisection tolerance on mu.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-4)]
    pub tol: f64,
    /// Follow the boundary while a parameter moves, KEY:FROM:TO (e.g. stribeck_a:0:0.3), and
    /// find the Bautin point where the first Lyapunov coefficient changes sign, with the second.
    #[arg(long, value_name = "KEY:FROM:TO")]
    pub bautin: Option<String>,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct FrfArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Output directory (created): frf.csv, frf.png, frf.json.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.5)]
    pub fmin: f64,
    #[arg(long, allow_hyphen_values = true, default_value_t = 200.0)]
    pub fmax: f64,
    /// Number of log-spaced frequencies.
    #[arg(long, allow_hyphen_values = true, default_value_t = 4000)]
    pub points: usize,
    #[arg(long)]
    pub json: bool,
    /// Run even where the memory estimate exceeds what this machine can give.
    #[arg(long)]
    pub allow_large: bool,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct TrackArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    #[command(flatten)]
    pub path: PathArgs,
    /// Number of intervals along the path.
    #[arg(long, allow_hyphen_values = true, default_value_t = 240)]
    pub steps: usize,
    /// Hide modes above this frequency in the plot (Hz); the CSV has them all.
    #[arg(long, allow_hyphen_values = true, default_value_t = 60.0)]
    pub plot_fmax: f64,
    /// Output directory (created): track.csv, track.png, track.json.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct ToleranceArgs {
    /// Tolerance spec (TOML), e.g. presets/tolerance-mu-gamma.toml.
    pub spec: PathBuf,
    /// Output directory (created): probability.csv or units.csv, tolerance.json, probability.png.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub backend: BackendArgs,
    /// Compute one slice of the sweep's cells: shard i of n (0-based); rows carry their cell.
    #[arg(long, allow_hyphen_values = true)]
    pub shard: Option<String>,
    /// Units per design or cell (overrides the spec's `samples`).
    #[arg(long, allow_hyphen_values = true)]
    pub samples: Option<i64>,
    /// A design stable at nominal, P far in the tail (1e-3 to 1e-6): FORM, SORM and
    /// importance sampling around the design point instead of sampling the tolerance;
    /// writes tail.json and design_point.csv (the most likely failure).
    #[arg(long)]
    pub tail: bool,
    /// With --tail: most importance-sampling units.
    #[arg(long, allow_hyphen_values = true, default_value_t = 65536)]
    pub tail_samples: i64,
    /// With --tail: sample until the 95 % interval's half-width is this fraction of P.
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.1)]
    pub tail_precision: f64,
    #[arg(long)]
    pub json: bool,
    /// Run even where the memory or time estimate exceeds what this machine can give (a day).
    #[arg(long)]
    pub allow_large: bool,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct SensitivityArgs {
    /// Tolerance spec (TOML) naming one `design`; its `samples` are the Saltelli base points.
    pub spec: PathBuf,
    /// Output directory (created): sensitivity.csv, sensitivity.png, sensitivity.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Bootstrap resamples for the intervals.
    #[arg(long, allow_hyphen_values = true, default_value_t = 500)]
    pub bootstrap: i64,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct TriggerArgs {
    /// Sweep spec (TOML) whose cells are mapped, e.g. presets/atlas-trigger-mu-ks.toml.
    pub spec: PathBuf,
    /// Output directory (created): trigger.csv, trigger.json, trigger.png.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub backend: BackendArgs,
    /// Compute one slice of the grid: shard i of n (0-based).
    #[arg(long, allow_hyphen_values = true)]
    pub shard: Option<String>,
    /// Smallest dip depth on the ladder (mm).
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.05)]
    pub from_mm: f64,
    /// Largest dip depth on the ladder (mm).
    #[arg(long, allow_hyphen_values = true, default_value_t = 10.0)]
    pub to_mm: f64,
    /// Log-spaced rungs from --from-mm to --to-mm (after the undisturbed rung).
    #[arg(long, allow_hyphen_values = true, default_value_t = 8)]
    pub rungs: usize,
    /// Geometric bisection passes below the first triggering rung.
    #[arg(long, allow_hyphen_values = true, default_value_t = 3)]
    pub bisect: usize,
    /// Dip duration (s): a raised cosine, -d (1 - cos(2 pi t / T)) / 2.
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.1)]
    pub dip_s: f64,
    /// Time the dip starts (s).
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.5)]
    pub dip_at_s: f64,
    #[arg(long)]
    pub json: bool,
    /// Run even where the memory or time estimate exceeds what this machine can give (a day).
    #[arg(long)]
    pub allow_large: bool,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct CriticalityArgs {
    /// One design (`preset` or `preset:key=value,...`): ramp mu across its boundary on --side.
    #[arg(long, conflicts_with = "sweep")]
    pub design: Option<String>,
    /// Or a 2-axis sweep spec with mu first: ramp at --points points of each boundary polyline.
    #[arg(long)]
    pub sweep: Option<PathBuf>,
    /// Points ramped per boundary polyline (sweep form).
    #[arg(long, allow_hyphen_values = true, default_value_t = 6)]
    pub points: usize,
    /// Running direction whose boundary is ramped (design form).
    #[arg(long, value_enum, default_value = "kb")]
    pub side: SideArg,
    /// Ramp half-width, a fraction of |mu_b|. Without it the ramp starts at 0.15 and widens to
    /// 0.3, 0.5 and 0.8 (the same step in mu), keeping the widest hysteresis band found; with
    /// it, that one width only.
    #[arg(long, allow_hyphen_values = true)]
    pub width: Option<f64>,
    /// Holds on the way up (and down), at the first width.
    #[arg(long, allow_hyphen_values = true, default_value_t = 31)]
    pub steps: usize,
    /// Also hold --starts states on the attractor at each mu of the way down, at --dt and half
    /// of it: the collisional cycle's sustained limit (all starts live --lifetime-s) and how
    /// much it moves with the step.
    #[arg(long)]
    pub lifetimes: bool,
    /// Starts on the attractor per mu (N of the sustained limit).
    #[arg(long, allow_hyphen_values = true, default_value_t = 8)]
    pub starts: usize,
    /// How long each start is held (s; T of the sustained limit).
    #[arg(long, allow_hyphen_values = true, default_value_t = 60.0)]
    pub lifetime_s: f64,
    /// Length of each hold (s).
    #[arg(long, allow_hyphen_values = true, default_value_t = 3.0)]
    pub hold_s: f64,
    /// Step (s).
    #[arg(long, allow_hyphen_values = true, default_value_t = 2e-4)]
    pub dt: f64,
    /// Length of the check that a cycle on the stable side persists (s).
    #[arg(long, allow_hyphen_values = true, default_value_t = 20.0)]
    pub verify_s: f64,
    /// Output directory (created): ramp.csv, criticality.png, criticality.json (+ boundary.csv for a sweep).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
    /// Run even where the memory or time estimate exceeds what this machine can give (a day).
    #[arg(long)]
    pub allow_large: bool,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct ContinuationArgs {
    /// The design (`preset` or `preset:key=value,...`).
    #[arg(long)]
    pub design: String,
    /// First mu: the orbit there is reached from the protocol's start.
    #[arg(long, allow_hyphen_values = true)]
    pub from: f64,
    /// Last mu; the branch is followed toward it in --steps equal steps.
    #[arg(long, allow_hyphen_values = true)]
    pub to: f64,
    #[arg(long, allow_hyphen_values = true, default_value_t = 20)]
    pub steps: usize,
    /// Largest step (s); each orbit is integrated at its period / N.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-4)]
    pub dt: f64,
    /// Output directory (created): branch.csv, branch.png, branch.json.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

/// Where an accelerometer sits, as typed on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AccelAt {
    Strip,
    HeadCg,
    Joint,
}

impl From<AccelAt> for pantoscope::model::Point {
    fn from(a: AccelAt) -> Self {
        match a {
            AccelAt::Strip => pantoscope::model::Point::Strip,
            AccelAt::HeadCg => pantoscope::model::Point::HeadCg,
            AccelAt::Joint => pantoscope::model::Point::Joint,
        }
    }
}

#[derive(Debug, Args)]
pub struct ServeArgs {
    /// An output folder with an index.html (atlas, comparison, or any other): its page, and for
    /// atlases and comparisons a clicked cell's modes and time history.
    pub dir: std::path::PathBuf,
    /// Port on 127.0.0.1 (0: a free one, printed).
    #[arg(long, default_value_t = 0)]
    pub port: u16,
}
