//! The rail shader (`shaders/rail.wgsl`) against the CPU kernel, on a real wgpu adapter
//! (Mesa's lavapipe in CI). Like tests/gpu_cpu.rs, these are ignored (with the reason) on a
//! machine without a Vulkan driver, and fail where a driver gives no adapter.

use pantoscope::backend::gpu::GpuBackend;
use pantoscope::backend::{cpu::CpuBackend, Backend, Precision};
use pantoscope::rail::kernel::RailSetup;
use pantoscope::rail::{self, RailModel};

fn gpu() -> GpuBackend {
    GpuBackend::new(true)
        .unwrap_or_else(|e| panic!("no wgpu adapter: {e}. Install Mesa's lavapipe (mesa-vulkan-drivers)"))
}

fn model(name: &str, sets: &[(&str, f64)]) -> RailModel {
    let mut m = rail::load(name).unwrap();
    for (k, v) in sets {
        let r = if m.rail.index(k).is_some() { m.rail.set(k, *v) } else { m.pantograph.params.set(k, *v) };
        r.unwrap();
    }
    m.check().unwrap();
    m
}

#[test]
#[cfg_attr(
    pantoscope_no_gpu_driver,
    ignore = "no Vulkan driver on this machine: apt-get install mesa-vulkan-drivers libvulkan1 (bash .ci/run does), then cargo clean -p pantoscope"
)]
fn gpu_and_cpu_rail_statistics_agree() {
    let g = gpu();
    // Short sections keep lavapipe fast; every kind of case: contact loss, held contact,
    // irregularity, contact damping, a 2-DOF and the 7-DOF frame with friction, two mode counts.
    let short = [("n_spans", 5.0), ("run_in_spans", 1.0), ("run_out_spans", 1.0)];
    let mut models = Vec::new();
    for v in [15.0, 40.0] {
        models.push(model("rail-thesis-1dof", &[short.as_slice(), &[("speed_m_per_s", v)]].concat()));
        models
            .push(model("rail-thesis-2dof", &[short.as_slice(), &[("speed_m_per_s", v), ("n_modes", 40.0)]].concat()));
        models.push(model(
            "rail-winkler-1dof",
            &[short.as_slice(), &[("speed_m_per_s", v), ("wire_amplitude_mm", 0.1), ("beta_n_s_per_m", 50.0)]].concat(),
        ));
    }
    models.push(model("rail-frame-flutter", &[short.as_slice(), &[("speed_m_per_s", 30.0), ("mu", 0.3)]].concat()));
    let setups: Vec<RailSetup> = models.iter().map(|m| RailSetup::new(m, 2e-4).unwrap()).collect();
    let cpu = CpuBackend::new(Precision::F64).run_rail(&setups).unwrap();
    let gpu = g.run_rail(&setups).unwrap();
    for (i, (c, q)) in cpu.iter().zip(&gpu).enumerate() {
        assert!(!c.non_finite && !q.non_finite, "run {i}");
        assert_eq!(c.samples, q.samples, "run {i}: samples");
        for ((x, y), name) in c.values().iter().zip(q.values()).zip(pantoscope::rail::stats::ContactStats::COLUMNS) {
            let tol = if name.contains("loss") {
                0.5
            } else if name.contains("mm") {
                2e-3 * x.abs() + 1e-4
            } else {
                5e-3 * x.abs().max(5.0)
            };
            assert!((x - y).abs() <= tol, "run {i} ({}): {name} cpu {x} gpu {y}", models[i].name);
        }
    }
}

#[test]
#[cfg_attr(
    pantoscope_no_gpu_driver,
    ignore = "no Vulkan driver on this machine: apt-get install mesa-vulkan-drivers libvulkan1 (bash .ci/run does), then cargo clean -p pantoscope"
)]
fn gpu_flags_a_diverging_rail_run() {
    let g = gpu();
    let m = model(
        "rail-thesis-1dof",
        &[("n_spans", 3.0), ("run_in_spans", 1.0), ("run_out_spans", 1.0), ("n_modes", 24.0)],
    );
    // Forced past RailSetup's stability check (see tests/rail.rs): the run diverges.
    let mut s0 = RailSetup::new(&m, 2e-4).unwrap();
    s0.alpha = 1e12;
    let setup = [s0];
    let s = g.run_rail(&setup).unwrap();
    assert!(s[0].non_finite, "{:?}", s[0]);
    assert!(CpuBackend::new(Precision::F32).run_rail(&setup).unwrap()[0].non_finite, "the CPU flags it too");
    assert!(s[0].values().iter().all(|v| v.is_nan()));
}
