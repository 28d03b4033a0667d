//! The pipeline cache (`VkPipelineCache`), kept on disk between runs so a
//! new process does not compile the same shaders again: one file per
//! device, named by its `pipelineCacheUUID`, under `$XDG_CACHE_HOME/ocray/`
//! (default `~/.cache/ocray/`). A file that cannot be read, or whose header
//! names another device, is ignored with a warning; the file is replaced
//! atomically (a temporary file renamed into place) when new pipelines
//! were built.

use super::device::Device;
use super::{vkr, GpuError};
use ash::vk;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Largest cache file read (a larger one is not ocray's).
const MAX_FILE: u64 = 256 << 20;

/// The default cache file of a device: `$XDG_CACHE_HOME/ocray/` or
/// `$HOME/.cache/ocray/`, `pipelines-<uuid>.bin`; `None` with neither set.
pub fn default_path(uuid: &[u8; 16]) -> Option<PathBuf> {
    let base = match std::env::var_os("XDG_CACHE_HOME").filter(|v| !v.is_empty()) {
        Some(x) => PathBuf::from(x),
        None => PathBuf::from(std::env::var_os("HOME").filter(|v| !v.is_empty())?).join(".cache"),
    };
    let hex: String = uuid.iter().map(|b| format!("{b:02x}")).collect();
    Some(base.join("ocray").join(format!("pipelines-{hex}.bin")))
}

/// Why `data` is not a pipeline cache of `device` (Vulkan's header, version
/// one: length, version, vendor, device, UUID), or `None` where it is.
pub fn header_problem(data: &[u8], vendor: u32, device: u32, uuid: &[u8; 16]) -> Option<String> {
    if data.len() < 32 {
        return Some(format!("{} bytes, shorter than its header", data.len()));
    }
    let word = |i: usize| u32::from_le_bytes([data[i], data[i + 1], data[i + 2], data[i + 3]]);
    if word(0) < 32 || word(4) != vk::PipelineCacheHeaderVersion::ONE.as_raw() as u32 {
        return Some("not a Vulkan pipeline cache (bad header)".into());
    }
    if word(8) != vendor || word(12) != device || data[16..32] != uuid[..] {
        return Some("made by another device or driver".into());
    }
    None
}

/// A pipeline cache, loaded from and saved to its file.
pub struct PipelineCache {
    device: Arc<Device>,
    /// The cache object pipelines are created through.
    pub raw: vk::PipelineCache,
    path: Option<PathBuf>,
}

impl PipelineCache {
    /// A cache seeded from `path` where it holds this device's data;
    /// returns the warning when the file was there but could not be used.
    /// `None`: an in-memory cache only.
    pub fn open(device: &Arc<Device>, path: Option<PathBuf>) -> Result<(PipelineCache, Option<String>), GpuError> {
        let info = &device.info;
        let mut warning = None;
        let data = match &path {
            Some(p) if p.exists() => match crate::input::read_capped(p, MAX_FILE) {
                Ok(d) => match header_problem(&d, info.vendor_id, info.device_id, &info.pipeline_cache_uuid) {
                    None => d,
                    Some(why) => {
                        warning = Some(format!("{}: pipeline cache ignored: {why}", p.display()));
                        vec![]
                    }
                },
                Err(e) => {
                    warning = Some(format!("{}: pipeline cache ignored: {e}", p.display()));
                    vec![]
                }
            },
            _ => vec![],
        };
        let create = vk::PipelineCacheCreateInfo::default().initial_data(&data);
        // SAFETY: creation on a live device; the initial data's header was
        // checked against this device (drivers check it again).
        let raw =
            unsafe { device.raw.create_pipeline_cache(&create, None) }.map_err(vkr("creating a pipeline cache"))?;
        Ok((PipelineCache { device: device.clone(), raw, path }, warning))
    }

    /// Writes the cache's data to its file (temporary file, then rename).
    pub fn save(&self) -> Result<(), String> {
        let Some(path) = &self.path else { return Ok(()) };
        // SAFETY: the cache is live and not used by another thread.
        let data = unsafe { self.device.raw.get_pipeline_cache_data(self.raw) }
            .map_err(|e| format!("{}: cannot read the pipeline cache: {e}", path.display()))?;
        write_atomic(path, &data).map_err(|e| format!("{}: cannot save the pipeline cache: {e}", path.display()))
    }
}

/// Writes `data` to a temporary file beside `path` and renames it into
/// place, making the folder where missing.
fn write_atomic(path: &Path, data: &[u8]) -> std::io::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let result = std::fs::write(&tmp, data).and_then(|_| std::fs::rename(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

impl Drop for PipelineCache {
    fn drop(&mut self) {
        // SAFETY: pipelines made through the cache do not need it to live;
        // no creation is in progress.
        unsafe { self.device.raw.destroy_pipeline_cache(self.raw, None) };
    }
}
