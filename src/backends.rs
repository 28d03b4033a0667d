//! Backends by name: the one place the CLI, the benchmark and the tests
//! turn `--backend` and the Vulkan options into a [`Backend`].

use crate::gpu::{DeviceChoice, GpuError, GpuMode, PipelineCacheFile, VulkanBackend};
use crate::render::Backend;

/// How to open a Vulkan backend.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct GpuOptions {
    /// Device by name (substring) or index; `None`: the best.
    pub device: Option<String>,
    /// `fused`, `slices`, or `None` for automatic.
    pub mode: Option<String>,
    /// Device memory cap per frame, MiB.
    pub memory_mib: Option<u64>,
    /// The Khronos validation layer on; any message fails the render.
    pub validate: bool,
    /// Keep compiled pipelines in memory only (`--no-pipeline-cache`);
    /// else in the per-device file under `$XDG_CACHE_HOME/ocray/`.
    pub no_pipeline_cache: bool,
    /// Evaluate the TF and the correction per sample on the GPU (the
    /// paper's pipeline, `--gpu-tables off`) instead of the exact tables.
    pub no_tables: bool,
    /// The axis-view shaders' work-group shape, `WxH` (`--gpu-workgroup`);
    /// `None`: chosen per view.
    pub workgroup: Option<String>,
}

/// Parses `--gpu-workgroup WxH`: each side 1..=128, at most 128
/// invocations (every Vulkan device's least limits).
pub fn parse_workgroup(text: &str) -> Result<[u32; 2], BackendError> {
    let bad = || BackendError::Input(format!("bad --gpu-workgroup '{text}': use WxH, each 1..=128, W·H at most 128"));
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (w.trim().parse().map_err(|_| bad())?, h.trim().parse().map_err(|_| bad())?);
    if w == 0 || h == 0 || w * h > 128 {
        return Err(bad());
    }
    Ok([w, h])
}

/// Why no backend could be made.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// A bad name or option (the user's input).
    #[error("{0}")]
    Input(String),
    /// The Vulkan device could not be opened or refused.
    #[error("{0}")]
    Gpu(#[from] GpuError),
}

/// The largest `--gpu-memory` in MiB (shifting more would wrap).
pub const MAX_GPU_MEMORY_MIB: u64 = u64::MAX >> 20;

/// Every backend name `--backend` takes.
pub const BACKENDS: [&str; 3] = ["cpu", "vulkan", "reference"];

/// The Vulkan mode and memory budget (bytes) the options ask for.
fn gpu_settings(gpu: &GpuOptions) -> Result<(GpuMode, Option<u64>), BackendError> {
    let mode = match gpu.mode.as_deref() {
        None => GpuMode::Auto,
        Some("fused") => GpuMode::Fused,
        Some("slices") => GpuMode::Slices,
        Some(other) => return Err(BackendError::Input(format!("unknown --gpu-mode '{other}': use fused or slices"))),
    };
    let budget = match gpu.memory_mib {
        Some(0) => return Err(BackendError::Input("--gpu-memory must be at least 1 MiB".into())),
        Some(m) if m > MAX_GPU_MEMORY_MIB => {
            return Err(BackendError::Input(format!(
                "--gpu-memory {m} MiB is too large (at most {MAX_GPU_MEMORY_MIB})"
            )))
        }
        Some(m) => Some(m << 20),
        None => None,
    };
    Ok((mode, budget))
}

/// The CPU march's instruction set as `$OCRAY_ISA` asks: `avx2` (or
/// `baseline`) the build's baseline copy on any CPU, so that a bench on an
/// AVX-512 machine can time what an AVX2-only one runs; `avx512` (or
/// `best`) or unset, the widest this CPU has. The images are the same.
pub fn cpu_isa() -> Result<crate::cpu::Isa, BackendError> {
    match std::env::var("OCRAY_ISA").ok().as_deref() {
        None | Some("") | Some("best") | Some("avx512") => Ok(crate::cpu::Isa::Best),
        Some("avx2") | Some("baseline") => Ok(crate::cpu::Isa::Baseline),
        Some(other) => Err(BackendError::Input(format!("OCRAY_ISA '{}': use avx2 or avx512", crate::one_line(other)))),
    }
}

/// Checks a backend name and its options without opening any device (a
/// batch checks every job so before it renders).
pub fn check_backend(name: &str, gpu: &GpuOptions) -> Result<(), BackendError> {
    if !BACKENDS.contains(&name) {
        return Err(BackendError::Input(format!("unknown backend '{name}': use cpu, vulkan or reference")));
    }
    if name == "cpu" {
        cpu_isa()?;
    }
    gpu_settings(gpu)?;
    gpu.workgroup.as_deref().map(parse_workgroup).transpose().map(|_| ())
}

/// The backend called `name`: `cpu`, `vulkan` or `reference` (the f64
/// evaluation, slow).
pub fn make_backend(name: &str, gpu: &GpuOptions) -> Result<Box<dyn Backend>, BackendError> {
    check_backend(name, gpu)?;
    match name {
        "cpu" => Ok(Box::new(crate::cpu::CpuBackend::with_isa(cpu_isa()?))),
        "reference" => Ok(Box::new(crate::reference::ReferenceBackend)),
        _ => {
            let (mode, budget) = gpu_settings(gpu)?;
            let choice = gpu.device.as_deref().map(DeviceChoice::parse).unwrap_or_default();
            let cache = if gpu.no_pipeline_cache { PipelineCacheFile::None } else { PipelineCacheFile::Default };
            let mut b = VulkanBackend::with_cache(&choice, gpu.validate, cache)?;
            b.set_mode(mode);
            b.set_memory_budget(budget);
            b.set_tables(!gpu.no_tables);
            b.set_workgroup(gpu.workgroup.as_deref().map(parse_workgroup).transpose()?)?;
            Ok(Box::new(b))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn work_group_shapes_parse_within_every_devices_limits() {
        assert_eq!(parse_workgroup("64x1").unwrap(), [64, 1]);
        assert_eq!(parse_workgroup("8X8").unwrap(), [8, 8]);
        for bad in ["", "64", "0x4", "4x0", "128x2", "ax8", "8x-1"] {
            assert!(parse_workgroup(bad).is_err(), "{bad}");
        }
        let gpu = GpuOptions { workgroup: Some("9x9x".into()), ..GpuOptions::default() };
        assert!(matches!(check_backend("vulkan", &gpu), Err(BackendError::Input(_))));
    }
}
