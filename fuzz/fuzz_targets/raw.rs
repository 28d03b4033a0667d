//! Raw volumes: the dims and type come from the file name (picked by the
//! first byte), the rest is the file.
//! Any input may fail; none may panic, hang or abort.
#![no_main]

#[path = "common.rs"]
mod common;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    const NAMES: [&str; 4] = ["v_4x3x2_uint8.raw", "v_2x2x2_int16.raw", "v_3x2x2_float32.raw", "v_2x2x1_uint16.raw"];
    let Some((&pick, rest)) = data.split_first() else {
        return;
    };
    common::load(NAMES[pick as usize % NAMES.len()], rest);
});
