//! Transfer functions: SPEC JSON and ParaView colour maps (parsed from
//! memory; the file layer is the volume target's).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok((tf, _warnings)) = ocray::tf::parse_str_with_warnings(text, 0.0, 255.0) {
        // A parsed TF evaluates to components in [0, 1].
        for s in [0.0, 0.25, 0.5, 1.0] {
            assert!(tf.eval(s).iter().all(|c| (0.0..=1.0).contains(c)));
        }
    }
});
