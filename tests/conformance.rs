//! Every conformance case of `../shared/conformance/` on the CPU backend.

use ocray::conformance::{load_cases, run_case};
use ocray::cpu::CpuBackend;
use std::path::Path;

#[test]
fn all_conformance_cases_pass_on_cpu() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/conformance/cases.json");
    let (base, cases) = load_cases(&path).expect("the conformance suite in ../shared");
    assert_eq!(cases.len(), 93);
    let mut be = CpuBackend::new();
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
