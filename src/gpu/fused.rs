//! The Vulkan backend's fused fast path: the volume resident in a storage
//! buffer in its stored type, one dispatch marching every ray through all
//! cells with `glsl/fused.comp`, timestamps around every stage.

use super::command::{barrier, Commands};
use super::device::Device;
use super::frame::{self, words_i32};
use super::instance::Instance;
use super::memory::Buffer;
use super::pipeline::Compute;
use super::query::Timestamps;
use super::{shaders, DeviceChoice, GpuError};
use crate::correction::Correction;
use crate::profile::{Event, Profile};
use crate::render::{Backend, Frame, RenderError, RenderParams, Stats};
use crate::tf::TransferFunction;
use crate::volume::{Volume, Voxels};
use ash::vk;
use gpu_allocator::MemoryLocation;
use std::sync::Arc;
use std::time::Instant;

/// Largest N the shaders hold in registers (`MAX_N` in glsl/).
pub const MAX_N: usize = 64;

/// The Vulkan backend. Keeps the device, pipelines and the uploaded volume
/// between calls.
pub struct VulkanBackend {
    // Field order is drop order: everything before the device.
    pub(super) resident: Option<(u64, Buffer)>,
    pub(super) timestamps: Timestamps,
    pub(super) commands: Commands,
    pub(super) slices: super::slices::SlicePipelines,
    /// The fused pipeline per (N, correction, shading): specialization
    /// constants.
    fused: std::collections::HashMap<[u32; 3], Compute>,
    correction_test: Compute,
    validate: bool,
    pub(super) budget: Option<u64>,
    pub(super) mode: GpuMode,
    pub(super) device: Arc<Device>,
}

/// Which GPU pipeline renders.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GpuMode {
    /// Fused where the volume fits the memory budget and the device's
    /// buffer limit, else the slice pipeline.
    #[default]
    Auto,
    /// The resident-volume march (one dispatch).
    Fused,
    /// The paper's slice-by-slice pipeline (streams the volume).
    Slices,
}

const STORAGE: vk::DescriptorType = vk::DescriptorType::STORAGE_BUFFER;
const UNIFORM: vk::DescriptorType = vk::DescriptorType::UNIFORM_BUFFER;

fn storage_bytes(v: &Voxels) -> usize {
    v.len() * v.dtype().size()
}

/// Writes the stored voxels, little-endian, into `out`.
fn write_voxels(v: &Voxels, out: &mut [u8]) {
    match v {
        Voxels::U8(d) => out[..d.len()].copy_from_slice(d),
        Voxels::U16(d) => d.iter().zip(out.chunks_exact_mut(2)).for_each(|(x, o)| o.copy_from_slice(&x.to_le_bytes())),
        Voxels::I16(d) => d.iter().zip(out.chunks_exact_mut(2)).for_each(|(x, o)| o.copy_from_slice(&x.to_le_bytes())),
        Voxels::F32(d) => d.iter().zip(out.chunks_exact_mut(4)).for_each(|(x, o)| o.copy_from_slice(&x.to_le_bytes())),
    }
}

impl VulkanBackend {
    /// Opens the device `choice` picks; `validate` enables the validation
    /// layer and makes any warning or error fail the render.
    pub fn new(choice: &DeviceChoice, validate: bool) -> Result<VulkanBackend, GpuError> {
        let instance = Arc::new(Instance::new(validate)?);
        let device = Device::new(instance, choice)?;
        let fused = std::collections::HashMap::new();
        let correction_test = Compute::new(&device, shaders::CORRECTION_TEST, &[STORAGE, STORAGE])?;
        let commands = Commands::new(&device)?;
        let timestamps = Timestamps::new(&device, 8)?;
        let slices = super::slices::SlicePipelines::new(&device)?;
        let b = VulkanBackend {
            resident: None,
            timestamps,
            commands,
            slices,
            mode: GpuMode::Auto,
            fused,
            correction_test,
            validate,
            budget: None,
            device,
        };
        b.check_messages()?;
        Ok(b)
    }

    /// Chooses the pipeline (`--gpu-mode`).
    pub fn set_mode(&mut self, mode: GpuMode) {
        self.mode = mode;
    }

    /// Caps the device memory a frame may allocate (`--gpu-memory`).
    pub fn set_memory_budget(&mut self, bytes: Option<u64>) {
        self.budget = bytes;
    }

    /// The device's name.
    pub fn device_name(&self) -> &str {
        &self.device.info.name
    }

    /// Fails when the validation layer reported anything.
    pub(super) fn check_messages(&self) -> Result<(), GpuError> {
        if !self.validate {
            return Ok(());
        }
        let m = self.device.instance.messages.take();
        if m.is_empty() {
            Ok(())
        } else {
            Err(GpuError::Validation(format!("{} message(s): {}", m.len(), m.join(" | "))))
        }
    }

    /// Runs `glsl/lib/correction.glsl` on `cells` (each `n` opacities, entry
    /// sample first) and returns the corrected opacities: the GLSL side of
    /// the GLSL-vs-Rust correction test.
    pub fn correct_cells(&mut self, mode: Correction, n: usize, cells: &[f32]) -> Result<Vec<f32>, GpuError> {
        if n == 0 || n > MAX_N || !cells.len().is_multiple_of(n) {
            return Err(GpuError::Other(format!("cells must be groups of 1..={MAX_N} opacities")));
        }
        let count = cells.len() / n;
        let d = &self.device;
        let bytes: Vec<u8> = cells.iter().flat_map(|x| x.to_le_bytes()).collect();
        let usage = vk::BufferUsageFlags::STORAGE_BUFFER;
        let mut data = Buffer::new(d, "cells", bytes.len() as u64, usage, MemoryLocation::CpuToGpu)?;
        data.write(&bytes)?;
        let mode_id = Correction::ALL.iter().position(|m| *m == mode).unwrap_or(0) as i32;
        let meta_bytes: Vec<u8> = words_i32(&[[count as i32, n as i32, mode_id, 0]]).collect();
        let mut meta = Buffer::new(d, "meta", 16, usage, MemoryLocation::CpuToGpu)?;
        meta.write(&meta_bytes)?;
        self.correction_test.bind(&[&data, &meta]);
        self.commands.begin()?;
        let cmd = self.commands.cmd;
        self.correction_test.dispatch(cmd, [count.div_ceil(64) as u32, 1, 1]);
        barrier(
            d,
            cmd,
            (vk::PipelineStageFlags::COMPUTE_SHADER, vk::AccessFlags::SHADER_WRITE),
            (vk::PipelineStageFlags::HOST, vk::AccessFlags::HOST_READ),
        );
        self.commands.submit_and_wait()?;
        self.check_messages()?;
        let m = data.mapped()?;
        Ok(m[..cells.len() * 4].chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
    }

    fn render_gpu(&mut self, vol: &Volume, tf: &TransferFunction, p: &RenderParams) -> Result<Frame, RenderError> {
        let start = Instant::now();
        let (full_w, full_h) = p.validate(vol)?;
        if p.oversample > MAX_N {
            return Err(RenderError::Params(format!(
                "N = {} is above the Vulkan backend's limit of {MAX_N}",
                p.oversample
            )));
        }
        let region = p.region_or_full(vol);
        let geo = match p.setup(vol)? {
            crate::render::Setup::Axis(g) => g,
            crate::render::Setup::Oblique(_) => {
                return Err(RenderError::Params("oblique views are not on the Vulkan backend yet".into()))
            }
        };
        if vol.len() >= i32::MAX as usize {
            return Err(RenderError::Params(format!("{} voxels are too many for the fused path", vol.len())));
        }
        let gpu = |e: GpuError| RenderError::Backend(e.to_string());
        let d = self.device.clone();
        let bytes = storage_bytes(vol.voxels()) as u64;
        if bytes > d.info.max_storage_buffer_range && self.mode == GpuMode::Fused {
            return Err(gpu(GpuError::Refused {
                device: d.info.name.clone(),
                reason: format!(
                    "the volume's {bytes} bytes exceed maxStorageBufferRange ({}) for --gpu-mode fused; \
                     --gpu-mode slices streams it",
                    d.info.max_storage_buffer_range
                ),
            }));
        }

        let px = (region.width * region.height) as u64;
        let fused_need = bytes + 2 * px * 16 + frame::tf_bytes(tf) + 128;
        let fits = bytes <= d.info.max_storage_buffer_range && self.budget.is_none_or(|b| fused_need <= b);
        let use_slices = match self.mode {
            GpuMode::Slices => true,
            GpuMode::Auto => !fits,
            GpuMode::Fused => false,
        };
        if use_slices {
            return self.render_slices(vol, tf, p, start);
        }
        if let Some(budget) = self.budget {
            if fused_need > budget {
                return Err(RenderError::Params(format!(
                    "--gpu-memory {} MiB is too small for --gpu-mode fused: it needs {:.1} MiB (volume {:.1} MiB, image \
                     {:.1} MiB); --gpu-mode slices streams the volume",
                    budget >> 20,
                    fused_need as f64 / 1048576.0,
                    bytes as f64 / 1048576.0,
                    (2 * px * 16) as f64 / 1048576.0
                )));
            }
        }

        // Upload the volume unless this one is already resident.
        let mut staging = None;
        if self.resident.as_ref().map(|(id, _)| *id) != Some(vol.id()) {
            self.resident = None;
            let mut s =
                Buffer::new(&d, "volume staging", bytes, vk::BufferUsageFlags::TRANSFER_SRC, MemoryLocation::CpuToGpu)
                    .map_err(gpu)?;
            write_voxels(vol.voxels(), s.mapped().map_err(gpu)?);
            let dev = Buffer::new(
                &d,
                "volume",
                bytes,
                vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::TRANSFER_DST,
                MemoryLocation::GpuOnly,
            )
            .map_err(gpu)?;
            staging = Some(s);
            self.resident = Some((vol.id(), dev));
        }

        // The TF as (s, 0, 0, 0), (r, g, b, a) pairs; the parameters (std140).
        let tf_buf = frame::tf_buffer(&d, tf).map_err(gpu)?;
        let strides = [geo.col.stride as i32, geo.row.stride as i32, geo.depth.stride as i32, geo.origin as i32];
        let param_bytes = frame::params(vol, tf, p, &geo, region, strides);
        let mut params = Buffer::new(
            &d,
            "params",
            param_bytes.len() as u64,
            vk::BufferUsageFlags::UNIFORM_BUFFER,
            MemoryLocation::CpuToGpu,
        )
        .map_err(gpu)?;
        params.write(&param_bytes).map_err(gpu)?;
        let out = Buffer::new(
            &d,
            "image",
            px * 16,
            vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::TRANSFER_SRC,
            MemoryLocation::GpuOnly,
        )
        .map_err(gpu)?;
        let mut readback =
            Buffer::new(&d, "readback", px * 16, vk::BufferUsageFlags::TRANSFER_DST, MemoryLocation::GpuToCpu)
                .map_err(gpu)?;
        let volume = &self.resident.as_ref().ok_or_else(|| gpu(GpuError::Other("no resident volume".into())))?.1;
        let key = frame::spec_constants(p);
        let fused = match self.fused.entry(key) {
            std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::hash_map::Entry::Vacant(v) => v.insert(
                Compute::specialised(&d, shaders::FUSED, &[STORAGE, STORAGE, STORAGE, UNIFORM], 0, &key)
                    .map_err(gpu)?,
            ),
        };
        fused.bind(&[volume, &tf_buf, &out, &params]);

        // Record: [upload] → march → readback, a timestamp around each.
        self.commands.begin().map_err(gpu)?;
        let cmd = self.commands.cmd;
        let ts = &self.timestamps;
        let bottom = vk::PipelineStageFlags::BOTTOM_OF_PIPE;
        ts.reset(cmd);
        let mut marks: Vec<&'static str> = vec![];
        let mut q = 0u32;
        if let Some(s) = &staging {
            ts.write(cmd, q, bottom);
            let region = [vk::BufferCopy { src_offset: 0, dst_offset: 0, size: s.size.min(volume.size) }];
            // SAFETY: recording a copy between two live buffers of this device.
            unsafe { d.raw.cmd_copy_buffer(cmd, s.raw, volume.raw, &region) };
            ts.write(cmd, q + 1, bottom);
            marks.push("upload");
            q += 2;
            barrier(
                &d,
                cmd,
                (vk::PipelineStageFlags::TRANSFER, vk::AccessFlags::TRANSFER_WRITE),
                (vk::PipelineStageFlags::COMPUTE_SHADER, vk::AccessFlags::SHADER_READ),
            );
        }
        ts.write(cmd, q, bottom);
        fused.dispatch(cmd, [region.width.div_ceil(8) as u32, region.height.div_ceil(8) as u32, 1]);
        ts.write(cmd, q + 1, bottom);
        marks.push("march");
        q += 2;
        barrier(
            &d,
            cmd,
            (vk::PipelineStageFlags::COMPUTE_SHADER, vk::AccessFlags::SHADER_WRITE),
            (vk::PipelineStageFlags::TRANSFER, vk::AccessFlags::TRANSFER_READ),
        );
        ts.write(cmd, q, bottom);
        let copy = [vk::BufferCopy { src_offset: 0, dst_offset: 0, size: px * 16 }];
        // SAFETY: recording a copy between two live buffers of this device.
        unsafe { d.raw.cmd_copy_buffer(cmd, out.raw, readback.raw, &copy) };
        ts.write(cmd, q + 1, bottom);
        marks.push("readback");
        q += 2;
        barrier(
            &d,
            cmd,
            (vk::PipelineStageFlags::TRANSFER, vk::AccessFlags::TRANSFER_WRITE),
            (vk::PipelineStageFlags::HOST, vk::AccessFlags::HOST_READ),
        );
        self.commands.submit_and_wait().map_err(gpu)?;
        drop(staging);
        let times = self.timestamps.read_ns(q).map_err(gpu)?;
        self.check_messages().map_err(gpu)?;

        let image = frame::decode_pixels(readback.mapped().map_err(gpu)?, region.width, region.height);
        let t0 = times.first().copied().unwrap_or(0.0);
        let events = marks
            .iter()
            .enumerate()
            .map(|(i, s)| Event {
                stage: s.to_string(),
                cell: None,
                start_ns: times[2 * i] - t0,
                duration_ns: (times[2 * i + 1] - times[2 * i]).max(0.0),
            })
            .collect();
        let seconds = start.elapsed().as_secs_f64();
        let cells = geo.depth.len.saturating_sub(1) as u64;
        let stats = Stats { seconds, samples: cells * p.oversample as u64 * px, cells_skipped: 0 };
        let profile = Profile { device: d.info.name.clone(), wall_s: seconds, events };
        Ok(Frame { image, region, full_width: full_w, full_height: full_h, stats, profile: Some(profile) })
    }
}

impl Backend for VulkanBackend {
    fn name(&self) -> &str {
        "vulkan"
    }

    fn render(&mut self, vol: &Volume, tf: &TransferFunction, params: &RenderParams) -> Result<Frame, RenderError> {
        self.render_gpu(vol, tf, params)
    }
}
