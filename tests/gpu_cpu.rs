//! The WGSL kernel against the CPU backend, on a real wgpu adapter (Mesa's lavapipe in CI).
//!
//! These tests never pass silently: on a machine without a Vulkan driver they are ignored, with
//! the reason (build.rs); with a driver, a missing adapter fails them.

mod common;

use common::{blow_up_batch, boundary_set, ff, gpu};
use pantoscope::backend::gpu::GpuBackend;
use pantoscope::backend::{cpu::CpuBackend, Backend, Precision};
use pantoscope::linear;
use pantoscope::sim::{classify, Batch, Class, Outcome, RunConfig};

fn classified(b: &dyn Backend, batch: &Batch, cfg: &RunConfig) -> Vec<Outcome> {
    b.run(batch, cfg).unwrap().iter().map(|a| classify(a, cfg)).collect()
}

#[test]
#[cfg_attr(
    pantoscope_no_gpu_driver,
    ignore = "no Vulkan driver on this machine: apt-get install mesa-vulkan-drivers libvulkan1 (bash .ci/run does), then cargo clean -p pantoscope"
)]
fn gpu_and_cpu_agree_across_the_boundary() {
    let g = gpu();
    let cfg = RunConfig::default();
    let models = boundary_set(75, 1.6);
    let systems: Vec<_> = models.iter().map(|m| m.system().unwrap()).collect();
    let batch = Batch::from_systems(&systems, &cfg).unwrap();
    let on_gpu = classified(&g, &batch, &cfg);
    let on_cpu = classified(&CpuBackend::new(Precision::F32), &batch, &cfg);
    let mut disagree = 0;
    let mut freq_checked = 0;
    for ((m, a), b) in models.iter().zip(&on_gpu).zip(&on_cpu) {
        let re = linear::max_growth_rate(&m.system().unwrap()).unwrap();
        if a.class != b.class {
            assert!(re.abs() < 0.3, "GPU {:?} vs CPU {:?} away from the boundary (Re {re})", a.class, b.class);
            disagree += 1;
            continue;
        }
        if a.frequency_hz.is_finite() || b.frequency_hz.is_finite() {
            assert!(
                (a.frequency_hz / b.frequency_hz - 1.0).abs() < 0.01,
                "frequency GPU {} vs CPU {}",
                a.frequency_hz,
                b.frequency_hz
            );
            freq_checked += 1;
        }
        if a.class == Class::CollisionalLimitCycle {
            assert!((a.contact_loss_fraction - b.contact_loss_fraction).abs() < 0.02);
        }
    }
    assert!(disagree * 100 <= models.len(), "{disagree} of {} classes differ", models.len());
    assert!(freq_checked > 250, "frequencies compared: {freq_checked}");
    let unstable = on_cpu.iter().filter(|o| o.class.is_unstable()).count();
    assert!(unstable > 50 && unstable < models.len() - 50, "the set spans the boundary ({unstable} unstable)");
}

#[test]
#[cfg_attr(
    pantoscope_no_gpu_driver,
    ignore = "no Vulkan driver on this machine: apt-get install mesa-vulkan-drivers libvulkan1 (bash .ci/run does), then cargo clean -p pantoscope"
)]
fn reference_limit_cycle_on_the_gpu() {
    let g = gpu();
    let cfg = RunConfig::default();
    let systems: Vec<_> = [-0.9, -0.3, 0.9].iter().map(|&mu| ff().with("mu", mu).unwrap().system().unwrap()).collect();
    let o = classified(&g, &Batch::from_systems(&systems, &cfg).unwrap(), &cfg);
    assert_eq!(o[0].class, Class::CollisionalLimitCycle);
    assert!((9.5..10.5).contains(&o[0].frequency_hz), "{}", o[0].frequency_hz);
    assert!((0.40..0.50).contains(&o[0].contact_loss_fraction), "{}", o[0].contact_loss_fraction);
    assert_eq!(o[1].class, Class::Decays);
    assert_eq!(o[2].class, Class::Decays);
}

#[test]
#[cfg_attr(
    pantoscope_no_gpu_driver,
    ignore = "no Vulkan driver on this machine: apt-get install mesa-vulkan-drivers libvulkan1 (bash .ci/run does), then cargo clean -p pantoscope"
)]
fn chunked_batches_equal_one_chunk() {
    let mut g = gpu();
    let cfg = RunConfig::new(1.0, 1e-4);
    let systems: Vec<_> = (0..23).map(|i| ff().with("mu", -1.2 + 0.1 * i as f64).unwrap().system().unwrap()).collect();
    let batch = Batch::from_systems(&systems, &cfg).unwrap();
    let whole = g.run_lanes(&batch, &cfg).unwrap();
    g.max_lanes_per_chunk = 5;
    let chunked = g.run_lanes(&batch, &cfg).unwrap();
    assert_eq!(whole.len(), 23);
    assert_eq!(
        bytemuck::cast_slice::<_, u8>(&whole),
        bytemuck::cast_slice::<_, u8>(&chunked),
        "chunking changes nothing"
    );
    assert!(whole.iter().all(|l| l.steps_done == cfg.steps), "every lane ran every step");
}

#[test]
#[cfg_attr(
    pantoscope_no_gpu_driver,
    ignore = "no Vulkan driver on this machine: apt-get install mesa-vulkan-drivers libvulkan1 (bash .ci/run does), then cargo clean -p pantoscope"
)]
fn blow_up_is_flagged_on_the_gpu() {
    let g = gpu();
    let cfg = RunConfig::new(1.0, 1e-4);
    let batch = blow_up_batch(&cfg);
    let o = classified(&g, &batch, &cfg);
    assert_eq!(o[0].class, Class::Decays);
    assert_eq!(o[1].class, Class::NonFinite);
}

#[test]
fn software_adapters_only_when_asked() {
    // `auto` and `gpu` must never pick lavapipe silently: without permission the only
    // acceptable outcomes are a hardware adapter or a clear refusal.
    match GpuBackend::new(false) {
        Ok(g) => assert_ne!(g.adapter_info().device_type, wgpu::DeviceType::Cpu, "{}", g.name()),
        Err(e) => {
            let m = e.to_string();
            assert!(m.contains("no hardware GPU adapter found") || m.contains("no GPU adapter found"), "{m}");
            assert!(m.contains("--backend cpu"), "the refusal says what to do: {m}");
        }
    }
}
