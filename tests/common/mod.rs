//! Fixtures shared by the integration tests.

// Each test binary uses its own subset of these.
#![allow(dead_code)]

use pantoscope::model::{preset, Model};
use pantoscope::sim::{Batch, RunConfig};

pub fn ff() -> Model {
    preset::load("frame-flutter").unwrap()
}

/// `n_mu` values of mu from -1.3 upward by `span`, each with four (a, gamma) pairs: a set of
/// variants across the KB flutter boundary.
pub fn boundary_set(n_mu: usize, span: f64) -> Vec<Model> {
    let mut v = Vec::new();
    for i in 0..n_mu {
        let mu = -1.3 + span * i as f64 / (n_mu - 1) as f64;
        for (a, gamma) in [(0.0, 1.0), (15.0, 1.0), (0.0, 0.8), (-10.0, 1.2)] {
            v.push(ff().with("mu", mu).unwrap().with("a_mm", a).unwrap().with("gamma", gamma).unwrap());
        }
    }
    v
}

/// Two single-mass variants; the second on a copy of the system with strongly negative damping,
/// so its state runs away while the first decays.
pub fn blow_up_batch(cfg: &RunConfig) -> Batch {
    let m = preset::load("single-mass-thesis").unwrap();
    let mut batch = Batch::from_systems(&[m.system().unwrap(), m.system().unwrap()], cfg).unwrap();
    let mut bad = batch.systems[0].clone();
    bad.ac[0][0] = -200.0;
    batch.systems.push(bad);
    batch.variants[1].sys = 1;
    batch
}

/// The GPU backend on any adapter (lavapipe included). Tests that call it are marked
/// `#[cfg_attr(pantoscope_no_gpu_driver, ignore = ...)]` (see build.rs): where a driver is
/// installed they run, and a missing adapter fails them.
pub fn gpu() -> pantoscope::backend::gpu::GpuBackend {
    use pantoscope::backend::Backend;
    match pantoscope::backend::gpu::GpuBackend::new(true) {
        Ok(g) => {
            eprintln!("gpu tests on {}", g.name());
            g
        }
        Err(e) => panic!("no wgpu adapter: {e}. Install Mesa's lavapipe (mesa-vulkan-drivers)"),
    }
}
