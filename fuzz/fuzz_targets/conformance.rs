//! Conformance suites (`cases.json`): parsing and per-case parameters.
#![no_main]

#[path = "common.rs"]
mod common;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = common::scratch("cases.json", data);
    if let Ok((_base, cases)) = ocray::conformance::load_cases(&path) {
        for c in &cases {
            let _ = ocray::conformance::case_params(c);
        }
    }
});
