//! Shared by the fuzz targets: each input is written to a file (the
//! loaders take paths, as users give them) in a per-process folder.

use std::path::PathBuf;

/// Writes `bytes` to `name` in this process's scratch folder, and caps the
/// memory the loaders may claim (so a header claiming GiBs is refused by
/// the memory check instead of reaching libFuzzer's RSS limit).
pub fn scratch(name: &str, bytes: &[u8]) -> PathBuf {
    std::env::set_var("OCRAY_MEMORY_MIB", "256");
    let dir = std::env::temp_dir().join(format!("ocray-fuzz-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join(name);
    std::fs::write(&path, bytes).expect("write the fuzz input");
    path
}
