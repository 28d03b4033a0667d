//! DICOM files: a single `.dcm` file (the parser a series folder uses per
//! slice).
//! Any input may fail; none may panic, hang or abort.
#![no_main]

#[path = "common.rs"]
mod common;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    common::load("v.dcm", data);
});
