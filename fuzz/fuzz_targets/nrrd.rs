//! NRRD headers and their attached (raw or gzip) data.
//! Any input may fail; none may panic, hang or abort.
#![no_main]

#[path = "common.rs"]
mod common;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    common::load("v.nrrd", data);
});
