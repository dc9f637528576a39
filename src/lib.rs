//! pantoscope: a parameter-space explorer for railway pantograph dynamics.
//!
//! Rooms, from the physics up (see ARCHITECTURE.md):
//! - [`model`]: presets, parameters with units, assembled equations of motion;
//! - [`linear`]: complex eigenvalue analysis, stability boundaries, mode tracking, FRFs;
//! - [`rail`]: the rigid conductor rail with a moving pantograph, contact-force statistics;
//! - [`diagnose`]: measured datasets (format, loading), friction estimation from joint forces;
//! - [`signal`]: digital filters;
//! - [`render`]: PNG plots from result types;
//! - [`io`]: atomic output files, CSV;
//! - [`cli`]: the command-line front end.

pub mod atlas;
pub mod backend;
pub mod bench;
pub mod cli;
pub mod diagnose;
pub mod error;
pub mod fit;
pub mod io;
pub mod linear;
pub mod model;
pub mod precision;
pub mod rail;
pub mod render;
pub mod signal;
pub mod sim;

/// Version recorded in every output.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
