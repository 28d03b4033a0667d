//! The Vulkan backend (ash + gpu-allocator), headless compute only.
//!
//! One concept a file: `instance` (loader, validation, messenger), `device`
//! (selection with reasons, logical device, allocator), `memory` (buffers),
//! `command` (one-shot submission), `query` (timestamps), `pipeline`
//! (compute pipelines, descriptor sets), `cache` (the pipeline cache and its file), `shaders`
//! (SPIR-V from build.rs), `frame` (per-frame parameter blocks), `tf_grid` (the TF segment grid), `backend`
//! (the backend's state and its choice of pipeline), `fused` (the
//! resident-volume fast path) and `slices` (the streaming slice pipeline). Every Vulkan object is owned by a
//! type that releases it in `Drop`; `unsafe` lives only in this module.

mod backend;
pub mod cache;
mod command;
mod device;
mod frame;
mod fused;
mod gradients;
mod instance;
mod memory;
mod pipeline;
mod query;
pub mod shaders;
mod slices;
mod tables;
mod tf_grid;

pub use backend::{GpuMode, PipelineCacheFile, PlannedRay, VulkanBackend};
pub use device::{describe_devices, DeviceInfo};
pub use tf_grid::{segment_by_search, TfGrid};

/// A Vulkan failure or refusal, with what was being done.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No usable Vulkan (loader missing, no device).
    #[error("vulkan: {0}")]
    Unavailable(String),
    /// A device was refused: names the missing feature or limit.
    #[error("vulkan device '{device}': {reason}")]
    Refused {
        /// Device name.
        device: String,
        /// What it lacks.
        reason: String,
    },
    /// A Vulkan call failed.
    #[error("vulkan: {what}: {result}")]
    Call {
        /// What was being done.
        what: &'static str,
        /// The result code.
        result: ash::vk::Result,
    },
    /// The validation layer reported warnings or errors.
    #[error("vulkan validation: {0}")]
    Validation(String),
    /// Anything else (allocation, parameters the device cannot do).
    #[error("vulkan: {0}")]
    Other(String),
}

/// Maps a Vulkan result to a [`GpuError::Call`] naming the call.
pub(crate) fn vkr(what: &'static str) -> impl FnOnce(ash::vk::Result) -> GpuError {
    move |result| GpuError::Call { what, result }
}

/// How to pick a device.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum DeviceChoice {
    /// Discrete, then integrated, then virtual, then CPU (lavapipe).
    #[default]
    Best,
    /// By index in `ocray devices`.
    Index(usize),
    /// The first device whose name contains this (case-insensitive).
    Name(String),
}

impl DeviceChoice {
    /// Parses `--device NAME|INDEX`.
    pub fn parse(text: &str) -> DeviceChoice {
        match text.parse::<usize>() {
            Ok(i) => DeviceChoice::Index(i),
            Err(_) => DeviceChoice::Name(text.to_string()),
        }
    }
}

impl crate::render::BackendFault for GpuError {
    fn is_user_fixable(&self) -> bool {
        GpuError::is_user_fixable(self)
    }

    fn backend(&self) -> &'static str {
        "vulkan"
    }
}

/// A Vulkan failure reaches the backend trait as its own kind of fault.
impl From<GpuError> for crate::render::RenderError {
    fn from(e: GpuError) -> Self {
        crate::render::RenderError::Backend(Box::new(e))
    }
}

impl GpuError {
    /// True for what the machine's set-up lacks (no driver, a refused
    /// device): the user's to fix (exit 2); a failed call, a validation
    /// message or an allocation failure is a fault (exit 1).
    pub fn is_user_fixable(&self) -> bool {
        matches!(self, GpuError::Unavailable(_) | GpuError::Refused { .. })
    }
}
