//! Shared by the fuzz targets: each input is written to a file (the
//! loaders take paths, as users give them) in a per-process folder, on
//! tmpfs where there is one.

use std::path::{Path, PathBuf};

/// Writes `bytes` to `name` in this process's scratch folder, and caps the
/// memory the loaders may claim (so a header claiming GiBs is refused by
/// the memory check instead of reaching libFuzzer's RSS limit).
pub fn scratch(name: &str, bytes: &[u8]) -> PathBuf {
    std::env::set_var("OCRAY_MEMORY_MIB", "256");
    let shm = Path::new("/dev/shm");
    let root = if shm.is_dir() { shm.to_path_buf() } else { std::env::temp_dir() };
    let dir = root.join(format!("ocray-fuzz-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join(name);
    std::fs::write(&path, bytes).expect("write the fuzz input");
    path
}

/// Loads `bytes` as the volume file `name`; a loaded volume must be a
/// valid one (its value range and default window finite).
#[allow(dead_code)]
pub fn load(name: &str, bytes: &[u8]) {
    let path = scratch(name, bytes);
    if let Ok(vol) = ocray::volume::load(&path, &Default::default()) {
        let (lo, hi) = vol.default_lo_hi();
        assert!(lo.is_finite() && hi.is_finite());
        let (a, b) = vol.value_range();
        assert!(a.is_finite() && b.is_finite() && a <= b);
    }
}
