//! Every conformance case of `../shared/conformance/` (axis, oblique
//! and views) on the CPU backend and the f64 reference.

mod common;

use ocray::cpu::CpuBackend;

#[test]
fn all_conformance_cases_pass_on_cpu() {
    common::assert_conformance(&mut CpuBackend::new());
}

#[test]
fn all_oblique_conformance_cases_pass_on_cpu() {
    common::assert_oblique_conformance(&mut CpuBackend::new());
}

#[test]
fn all_oblique_conformance_cases_pass_on_the_f64_reference() {
    common::assert_oblique_conformance(&mut ocray::reference::ReferenceBackend);
}

#[test]
fn all_views_conformance_cases_pass_on_cpu() {
    common::assert_views_conformance(&mut CpuBackend::new());
}

#[test]
fn all_views_conformance_cases_pass_on_the_f64_reference() {
    common::assert_views_conformance(&mut ocray::reference::ReferenceBackend);
}
