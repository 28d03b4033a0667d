//! Helpers shared by the integration tests.

use ocray::conformance::{load_cases, run_case};
use ocray::render::Backend;
use std::path::Path;

/// Runs every conformance case on `backend`; panics listing the failures.
pub fn assert_conformance(backend: &mut dyn Backend) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/conformance/cases.json");
    let (base, cases) = load_cases(&path).expect("the conformance suite in ../shared");
    assert_eq!(cases.len(), 93);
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
