//! The viewer's request decoder (`POST /api/render` bodies and WebSocket
//! states): the JSON, the keys, their values' texts, then the parameters,
//! the TF (inline or a preset) and the camera of a small volume. Nothing
//! a client sends may panic the server.
#![no_main]

use libfuzzer_sys::fuzz_target;
use ocray::correction::Correction;
use ocray::view::request::{check_size, decode, MAX_N};

fuzz_target!(|data: &[u8]| {
    let Ok(req) = decode(data) else {
        return;
    };
    assert!(req.render.oversample.is_none_or(|n| n <= MAX_N));
    let vol = ocray::volume::phantom::figure1([8, 8, 8]);
    let Ok(params) = req.render.params(1, Correction::Ctf) else {
        return;
    };
    let _ = req.tf.resolve(params.lo_hi(&vol), "engine", |norm| ocray::render::auto_tf(&vol, norm));
    if let Ok(cam) = ocray::render::camera_json(&vol, &params) {
        let side = |i: usize| cam["size"][i].as_u64().unwrap_or(0) as usize;
        let _ = check_size(side(0), side(1));
    }
});
