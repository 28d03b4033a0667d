//! Every conformance case of `../shared/conformance/` on the CPU backend.

mod common;

use ocray::cpu::CpuBackend;

#[test]
fn all_conformance_cases_pass_on_cpu() {
    common::assert_conformance(&mut CpuBackend::new());
}
