//! Every volume format's parser: the first byte picks the file name (raw
//! with dims and type in the name, NRRD, NIfTI, gzip NIfTI, DICOM), the
//! rest is the file. Any input may fail; none may panic, hang or abort.
#![no_main]

#[path = "common.rs"]
mod common;

use libfuzzer_sys::fuzz_target;

const NAMES: [&str; 6] = ["v_4x3x2_uint8.raw", "v_2x2x2_int16.raw", "v.nrrd", "v.nii", "v.nii.gz", "v.dcm"];

fuzz_target!(|data: &[u8]| {
    let Some((&pick, rest)) = data.split_first() else {
        return;
    };
    let path = common::scratch(NAMES[pick as usize % NAMES.len()], rest);
    if let Ok(vol) = ocray::volume::load(&path, &Default::default()) {
        // A loaded volume is a valid one: its range and defaults are finite.
        let (lo, hi) = vol.default_lo_hi();
        assert!(lo.is_finite() && hi.is_finite());
    }
});
