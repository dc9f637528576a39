//! Build-time facts for the test suite: whether this machine has a Vulkan driver and a Slurm
//! installation and a Chromium. Tests that need one are then marked ignored, with the reason and
//! the fix, instead of passing without having run. `PANTOSCOPE_REQUIRE_GPU=1`,
//! `PANTOSCOPE_REQUIRE_SLURM=1` and `PANTOSCOPE_REQUIRE_BROWSER=1` (set by `.ci/run`) never ignore
//! them: there a missing driver or browser fails the test.

use std::path::Path;

fn on_path(program: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(program).is_file()))
}

fn required(var: &str) -> bool {
    std::env::var(var).as_deref() == Ok("1")
}

fn main() {
    println!("cargo::rustc-check-cfg=cfg(pantoscope_no_gpu_driver)");
    println!("cargo::rustc-check-cfg=cfg(pantoscope_no_slurm)");
    println!("cargo::rustc-check-cfg=cfg(pantoscope_no_browser)");
    println!("cargo::rerun-if-changed=build.rs");
    for v in [
        "PANTOSCOPE_REQUIRE_GPU",
        "PANTOSCOPE_REQUIRE_SLURM",
        "PANTOSCOPE_REQUIRE_BROWSER",
        "PANTOSCOPE_CHROMIUM",
        "VK_ICD_FILENAMES",
        "VK_DRIVER_FILES",
    ] {
        println!("cargo::rerun-if-env-changed={v}");
    }
    // Vulkan loaders find drivers through ICD manifests; only Linux needs the check (Metal and
    // DX12 come with their systems).
    let icd_dirs = ["/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d"];
    for d in icd_dirs.iter().filter(|d| Path::new(d).exists()) {
        println!("cargo::rerun-if-changed={d}");
    }
    let linux = std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux");
    let has_icd = icd_dirs.iter().any(|d| std::fs::read_dir(d).is_ok_and(|mut r| r.next().is_some()))
        || std::env::var_os("VK_ICD_FILENAMES").is_some()
        || std::env::var_os("VK_DRIVER_FILES").is_some();
    if linux && !has_icd && !required("PANTOSCOPE_REQUIRE_GPU") {
        println!("cargo::rustc-cfg=pantoscope_no_gpu_driver");
    }
    let has_slurm = ["slurmctld", "slurmd", "sbatch"].iter().all(|p| on_path(p));
    if !has_slurm && !required("PANTOSCOPE_REQUIRE_SLURM") {
        println!("cargo::rustc-cfg=pantoscope_no_slurm");
    }
    // The viewer's browser test: Debian's chromium (or the one PANTOSCOPE_CHROMIUM names).
    let has_browser = std::env::var_os("PANTOSCOPE_CHROMIUM").is_some_and(|p| Path::new(&p).is_file())
        || ["chromium", "chromium-browser", "google-chrome"].iter().any(|p| on_path(p));
    if !has_browser && !required("PANTOSCOPE_REQUIRE_BROWSER") {
        println!("cargo::rustc-cfg=pantoscope_no_browser");
    }
}
