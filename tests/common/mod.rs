//! Helpers shared by the integration tests.

use ocray::conformance::{load_cases, run_case};
use ocray::render::Backend;
use std::path::Path;

/// Runs every axis conformance case on `backend`; panics listing the
/// failures.
#[allow(dead_code)]
pub fn assert_conformance(backend: &mut dyn Backend) {
    assert_suite(backend, "cases.json", 93);
}

/// Runs every oblique conformance case (SPEC 7) on `backend`.
#[allow(dead_code)]
pub fn assert_oblique_conformance(backend: &mut dyn Backend) {
    assert_suite(backend, "oblique/cases.json", 25);
}

/// Runs the suite `../shared/conformance/<suite>` (`count` cases).
fn assert_suite(backend: &mut dyn Backend, suite: &str, count: usize) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/conformance").join(suite);
    let (base, cases) = load_cases(&path).expect("the conformance suite in ../shared");
    assert_eq!(cases.len(), count);
    let mut failed = vec![];
    for case in &cases {
        let r = run_case(backend, &base, case);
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
