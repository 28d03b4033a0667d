//! The Vulkan backend on lavapipe (or whatever device is best), always with
//! the validation layer: conformance, CPU vs GPU, GLSL vs Rust correction,
//! timestamps and the profile / trace files.

use ocray::conformance::{load_cases, run_case};
use ocray::correction::{correct_cell_f32, Correction};
use ocray::cpu::CpuBackend;
use ocray::gpu::{DeviceChoice, VulkanBackend};
use ocray::render::{Backend, RenderParams};
use std::path::Path;

fn backend() -> VulkanBackend {
    VulkanBackend::new(&DeviceChoice::Best, true).expect("a Vulkan device with the validation layer")
}

#[test]
fn all_conformance_cases_pass_on_vulkan() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/conformance/cases.json");
    let (base, cases) = load_cases(&path).expect("the conformance suite in ../shared");
    let mut be = backend();
    let mut failed = vec![];
    for case in &cases {
        let r = run_case(&mut be, &base, case);
        if !r.passed() {
            failed.push(format!(
                "{}: max diff {:e} > {:e} {}",
                r.name,
                r.max_diff,
                r.tolerance,
                r.error.unwrap_or_default()
            ));
        }
    }
    assert!(failed.is_empty(), "{} failed:\n{}", failed.len(), failed.join("\n"));
}
