//! pantoscope: a parameter-space explorer for railway pantograph dynamics.
//!
//! A model is data (a TOML preset) plus one Rust definition of its equations. The library
//! analyses it linearly (complex modes about the sliding state, stability boundaries along the
//! friction coefficient, FRFs), integrates it in time — one variant with its history, or
//! thousands at once on the CPU (SIMD) or a GPU (WGSL) — maps design spaces (atlases),
//! compares it with measured data (replay, diagnosis) and runs it on a rigid conductor rail.
//!
//! The entry points, one example each in `examples/`:
//!
//! | to | call | example |
//! |---|---|---|
//! | load a preset (file or bundled name, `name:key=value` designs) | [`load_preset`], [`load_design`] | `modes` |
//! | analyse the modes / the boundary | [`modes()`], [`boundary()`] | `modes`, `boundary` |
//! | run a batch on a backend | [`select_backend`], [`Batch`], [`Backend::run`], [`classify`] | `batch` |
//! | record one variant's history | [`record_history`] | `history` |
//! | run an atlas from a sweep spec | [`load_sweep`], [`write_atlas`] | `atlas` |
//! | load a dataset and diagnose it | [`load_dataset`], [`write_diagnosis`] | `diagnose` |
//! | run the pantograph on a rigid rail | [`load_rail`], [`RailSetup`], [`Backend::run_rail`] | `rail` |
//! | map trigger amplitudes / ramp through the boundary | [`trigger::write_trigger`], [`trigger::criticality::ramp`] | `trigger` |
//! | P(unstable) under tolerances, Sobol indices | [`tolerance::load`], [`tolerance::write_tolerance`], [`tolerance::write_sensitivity`] | `tolerance` |
//! | check written figures against the layout rules | [`render::read_layout`], [`render::Layout::violations`] | `figure_check` |
//!
//! ```
//! let model = pantoscope::load_preset("frame-flutter").unwrap().with("mu", -0.9).unwrap();
//! let modes = pantoscope::modes(&model.system().unwrap()).unwrap();
//! assert!(modes.max_growth_rate() > 0.0, "knuckle-backward at mu = -0.9 flutters");
//! ```
//!
//! Rooms, from the physics up (see ARCHITECTURE.md):
//! - [`model`]: presets, parameters with units, the contact and friction laws, assembled
//!   equations of motion;
//! - [`linear`]: complex eigenvalue analysis, stability boundaries, mode tracking, FRFs;
//! - [`sim`]: the nonlinear integrator (one definition, generic over precision and SIMD
//!   lanes), batches, histories, the outcome classifier;
//! - [`backend`]: the CPU and GPU executors of batches and rail runs;
//! - [`atlas`]: sweep specs, the atlas pipeline over friction and rail sweeps, scans;
//! - [`rail`]: the rigid conductor rail with a moving pantograph, contact-force statistics;
//! - [`diagnose`]: measured datasets, replay, effect catalogue, fits, diagnosis reports;
//! - [`trigger`]: beyond the linear boundary: trigger-amplitude maps (wire-dip ladders as one
//!   ensemble) and the criticality of the onset (slow mu ramps, hysteresis);
//! - [`tolerance`]: manufacturing tolerances: P(unstable) per design or cell, Sobol indices;
//! - [`validation`]: how the diagnosis is judged (hidden-effect trials, their rules,
//!   confusion matrices), apart from the product;
//! - [`precision`], [`error`], [`resources`], [`fit`], [`signal`], [`io`], [`render`]: shared tools;
//! - [`mod@bench`]: the throughput benchmarks behind `pantoscope bench` and `rail-bench`.

pub mod atlas;
pub mod backend;
pub mod bench;
pub mod bifurcation;
pub mod diagnose;
pub mod error;
pub mod fit;
pub mod io;
pub mod linear;
pub mod model;
pub mod precision;
pub mod progress;
pub mod rail;
pub mod render;
pub mod resources;
pub mod serve;
pub mod signal;
pub mod sim;
pub mod tolerance;
pub mod trigger;
pub mod validation;

pub use atlas::spec::{load_any as load_sweep, AnySweep};
pub use atlas::{write_atlas, AtlasRun, Shard, SweepKind};
pub use backend::{select as select_backend, Backend, BackendChoice};
pub use diagnose::dataset::{load as load_dataset, Dataset};
pub use diagnose::diagnosis::Options as DiagnoseOptions;
pub use diagnose::report::{write_diagnosis, DiagnosisRun};
pub use error::{exit_code, InputError};
pub use linear::{boundary, modes, Boundary, BoundaryOptions, ModalAnalysis, Side};
pub use model::preset::{load as load_preset, load_design};
pub use model::{Model, ModelKind, System};
pub use precision::Precision;
pub use rail::kernel::RailSetup;
pub use rail::{load as load_rail, RailModel};
pub use sim::history::{record as record_history, History, Recording};
pub use sim::{classify, Batch, Class, Outcome, RunConfig};

/// Version recorded in every output.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
