//! NIfTI-1 files, plain or gzip-compressed (the first byte picks which).
//! Any input may fail; none may panic, hang or abort.
#![no_main]

#[path = "common.rs"]
mod common;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&pick, rest)) = data.split_first() else {
        return;
    };
    common::load(if pick & 1 == 0 { "v.nii" } else { "v.nii.gz" }, rest);
});
