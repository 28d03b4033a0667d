//! The Vulkan backend's state and entry points: the device, the pipeline
//! cache, the command buffers both pipelines record into, and the choice
//! between the fused path (`fused.rs`) and the slice pipeline
//! (`slices/`). Those two add `impl VulkanBackend` blocks and import from
//! here, never from each other.

use super::cache::PipelineCache;
use super::command::{barrier, Commands};
use super::device::Device;
use super::frame::words_i32;
use super::instance::Instance;
use super::memory::Buffer;
use super::pipeline::{Compute, Pipelines, Shader};
use super::query::Timestamps;
use super::{shaders, DeviceChoice, GpuError};
use crate::correction::Correction;
use crate::render::{Backend, Blend, Frame, RayPlan, RaySetup, Region, RenderError, RenderParams, Setup};
use crate::tf::TransferFunction;
use crate::volume::Volume;
use ash::vk;
use glam::DVec3;
use gpu_allocator::MemoryLocation;
use std::sync::Arc;
use std::time::Instant;

/// Largest N the shaders hold in registers (`MAX_N` in glsl/).
pub const MAX_N: usize = 64;

pub(super) const STORAGE: vk::DescriptorType = vk::DescriptorType::STORAGE_BUFFER;
pub(super) const UNIFORM: vk::DescriptorType = vk::DescriptorType::UNIFORM_BUFFER;

/// The Vulkan backend. Keeps the device, pipelines and the uploaded volume
/// between calls.
pub struct VulkanBackend {
    // Field order is drop order: everything before the device.
    pub(super) resident: Option<(u64, Buffer)>,
    /// The gradient volume of the resident volume (shaded fused axis views).
    pub(super) gradients: Option<super::gradients::GradientVolume>,
    /// Whether shaded fused axis views use a gradient volume where it fits.
    pub(super) use_gradients: bool,
    /// The exact tables of the last axis frame of an integer volume.
    pub(super) exact: Option<super::tables::GpuTables>,
    /// Whether axis views of integer volumes use the exact tables.
    pub(super) use_tables: bool,
    /// A work-group shape forced on the axis-view shaders (else chosen per view).
    pub(super) workgroup: Option<[u32; 2]>,
    pub(super) timestamps: Timestamps,
    pub(super) commands: Commands,
    /// The slice pipeline's double-buffered submissions (first use).
    pub(super) streams: Option<Streams>,
    /// Every march pipeline, built on first use.
    pub(super) pipelines: Pipelines,
    /// The pipeline cache the pipelines are made through (its file, if any).
    cache: PipelineCache,
    /// Warnings for the caller (an unusable cache file), not yet taken.
    warnings: Vec<String>,
    correction_test: Compute,
    tf_segment_test: Compute,
    validate: bool,
    pub(super) budget: Option<u64>,
    pub(super) mode: GpuMode,
    pub(super) device: Arc<Device>,
}

/// Where the pipeline cache lives between runs.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum PipelineCacheFile {
    /// In memory only (`--no-pipeline-cache`).
    #[default]
    None,
    /// `$XDG_CACHE_HOME/ocray/pipelines-<pipelineCacheUUID>.bin`.
    Default,
    /// This file.
    At(std::path::PathBuf),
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

/// Double-buffered submission for the slice pipeline: per half a compute
/// and an upload command buffer with their timestamps, so the host records
/// batch b + 1 while the GPU runs batch b.
pub(super) struct Streams {
    pub commands: [Commands; 2],
    pub timestamps: [Timestamps; 2],
    pub uploads: [Commands; 2],
    /// Upload timestamps, where the upload queue has them.
    pub upload_timestamps: Option<[Timestamps; 2]>,
}

impl Streams {
    /// Command buffers on the compute queue and on the upload queue (the
    /// transfer queue where the device has one), `queries` timestamps each.
    pub fn new(device: &Arc<Device>, queries: u32) -> Result<Streams, GpuError> {
        let (family, queue, bits) = match device.transfer {
            Some(t) => (t.family, t.queue, t.timestamp_bits),
            None => (device.family, device.queue, device.info.timestamp_bits),
        };
        let upload_timestamps = if bits > 0 {
            Some([Timestamps::with_bits(device, queries, bits)?, Timestamps::with_bits(device, queries, bits)?])
        } else {
            None
        };
        Ok(Streams {
            commands: [Commands::new(device)?, Commands::new(device)?],
            timestamps: [Timestamps::new(device, queries)?, Timestamps::new(device, queries)?],
            uploads: [Commands::on(device, family, queue)?, Commands::on(device, family, queue)?],
            upload_timestamps,
        })
    }
}

impl VulkanBackend {
    /// Opens the device `choice` picks; `validate` enables the validation
    /// layer and makes any warning or error fail the render. Pipelines are
    /// cached in memory only.
    pub fn new(choice: &DeviceChoice, validate: bool) -> Result<VulkanBackend, GpuError> {
        VulkanBackend::with_cache(choice, validate, PipelineCacheFile::None)
    }

    /// As [`VulkanBackend::new`], with the pipeline cache kept in `file`.
    pub fn with_cache(
        choice: &DeviceChoice,
        validate: bool,
        file: PipelineCacheFile,
    ) -> Result<VulkanBackend, GpuError> {
        let instance = Arc::new(Instance::new(validate)?);
        let device = Device::new(instance, choice)?;
        let path = match file {
            PipelineCacheFile::None => None,
            PipelineCacheFile::Default => super::cache::default_path(&device.info.pipeline_cache_uuid),
            PipelineCacheFile::At(p) => Some(p),
        };
        let (cache, warning) = PipelineCache::open(&device, path)?;
        let correction_test = Compute::new(&device, shaders::CORRECTION_TEST, &[STORAGE, STORAGE])?;
        let tf_segment_test = Compute::new(&device, shaders::TF_SEGMENT_TEST, &[STORAGE, STORAGE, STORAGE, STORAGE])?;
        let commands = Commands::new(&device)?;
        let timestamps = Timestamps::new(&device, 8)?;
        let mut pipelines = Pipelines::default();
        pipelines.cache = cache.raw;
        let b = VulkanBackend {
            resident: None,
            gradients: None,
            use_gradients: true,
            exact: None,
            use_tables: true,
            workgroup: None,
            timestamps,
            commands,
            streams: None,
            pipelines,
            cache,
            warnings: warning.into_iter().collect(),
            mode: GpuMode::Auto,
            correction_test,
            tf_segment_test,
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

    /// Whether an integer volume's axis view uses the CPU's exact tables
    /// (`--gpu-tables`, on by default; both pipelines) or evaluates the TF
    /// and the correction per sample, as the paper does.
    pub fn set_tables(&mut self, on: bool) {
        self.use_tables = on;
    }

    /// Whether a shaded axis view on the fused path computes the volume's
    /// gradients once into a gradient volume (12 bytes a voxel, kept
    /// between frames; on by default, used where it fits
    /// `maxStorageBufferRange` and the memory budget) or takes the central
    /// differences cell by cell. The images are the same bit for bit.
    pub fn set_gradient_volume(&mut self, on: bool) {
        self.use_gradients = on;
        if !on {
            self.gradients = None;
        }
    }

    /// Forces the work-group shape (columns × rows of invocations) of the
    /// axis-view shaders; `None` (the default) chooses it per view (see
    /// [`VulkanBackend::workgroup_for`]). The image is the same either way.
    pub fn set_workgroup(&mut self, shape: Option<[u32; 2]>) -> Result<(), GpuError> {
        if let Some([x, y]) = shape {
            let most = self.device.info.max_workgroup_invocations.min(1024);
            // 128 × 128 × 64 is every device's least maxComputeWorkGroupSize.
            if x == 0 || y == 0 || x > 128 || y > 128 || x as u64 * y as u64 > most as u64 {
                return Err(GpuError::Other(format!(
                    "work group {x}x{y}: each side must be 1..=128 and the product at most {most}"
                )));
            }
        }
        self.workgroup = shape;
        Ok(())
    }

    /// The work-group shape of an axis view's march (`slices`: of the slice
    /// pipeline), so that neighbouring invocations (numbered along x first)
    /// read neighbouring voxels: 64 × 1 where the image's columns run along
    /// the volume's x axis, and for every slice-pipeline dispatch (its ring
    /// holds image planes in row order); 1 × 64 where the rows do; 8 × 8
    /// where x is the depth axis (no shape makes neighbours adjacent).
    pub(super) fn workgroup_for(&self, setup: &Setup, slices: bool) -> [u32; 2] {
        if let Some(s) = self.workgroup {
            return s;
        }
        match setup {
            Setup::Axis(_) if slices => [64, 1],
            Setup::Axis(geo) if geo.col.stride == 1 => [64, 1],
            Setup::Axis(geo) if geo.row.stride == 1 => [1, 64],
            _ => [8, 8],
        }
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

    /// Runs one of the cross-language test shaders (bound already) over
    /// `count` items in groups of 64 and waits, its writes made visible to
    /// the host: the TF segment test where `segments`, else the correction
    /// test.
    fn run_test_shader(&mut self, segments: bool, count: usize) -> Result<(), GpuError> {
        self.commands.begin()?;
        let cmd = self.commands.cmd;
        let pipe = if segments { &self.tf_segment_test } else { &self.correction_test };
        pipe.dispatch(cmd, [count.div_ceil(64) as u32, 1, 1]);
        barrier(
            &self.device,
            cmd,
            (vk::PipelineStageFlags::COMPUTE_SHADER, vk::AccessFlags::SHADER_WRITE),
            (vk::PipelineStageFlags::HOST, vk::AccessFlags::HOST_READ),
        );
        self.commands.submit_and_wait()?;
        self.check_messages()
    }

    /// Runs `glsl/lib/correction.glsl` on `cells` (each `n` opacities, entry
    /// sample first) with cell length `l` and returns the corrected
    /// opacities: the GLSL side of the GLSL-vs-Rust correction test.
    pub fn correct_cells(&mut self, mode: Correction, n: usize, l: f32, cells: &[f32]) -> Result<Vec<f32>, GpuError> {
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
        let meta_bytes: Vec<u8> = words_i32(&[[count as i32, n as i32, mode_id, l.to_bits() as i32]]).collect();
        let mut meta = Buffer::new(d, "meta", 16, usage, MemoryLocation::CpuToGpu)?;
        meta.write(&meta_bytes)?;
        self.correction_test.bind(&[&data, &meta]);
        self.run_test_shader(false, count)?;
        let m = data.mapped()?;
        Ok(m[..cells.len() * 4].chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
    }

    /// Runs `glsl/lib/tf.glsl`'s segment lookup (the grid of
    /// [`super::TfGrid`] and its steps) on `values` with the TF buffer the
    /// renders upload: the GLSL side of the GLSL-vs-Rust segment test.
    pub fn tf_segments(&mut self, tf: &TransferFunction, values: &[f32]) -> Result<Vec<i32>, GpuError> {
        if values.is_empty() {
            return Ok(vec![]);
        }
        let d = &self.device;
        let usage = vk::BufferUsageFlags::STORAGE_BUFFER;
        let tf_buf = super::frame::tf_buffer(d, tf)?;
        let meta_bytes: Vec<u8> =
            super::frame::words_f32(&[[values.len() as f32, 0.0, 0.0, tf.points().len() as f32]]).collect();
        let mut meta = Buffer::new(d, "meta", 16, usage, MemoryLocation::CpuToGpu)?;
        meta.write(&meta_bytes)?;
        let bytes: Vec<u8> = values.iter().flat_map(|x| x.to_le_bytes()).collect();
        let mut input = Buffer::new(d, "values", bytes.len() as u64, usage, MemoryLocation::CpuToGpu)?;
        input.write(&bytes)?;
        let mut out = Buffer::new(d, "segments", bytes.len() as u64, usage, MemoryLocation::GpuToCpu)?;
        self.tf_segment_test.bind(&[&tf_buf, &meta, &input, &out]);
        self.run_test_shader(true, values.len())?;
        let m = out.mapped()?;
        Ok(m[..values.len() * 4].chunks_exact(4).map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
    }

    /// Runs `glsl/lib/rays.glsl`'s `ray_plan` (`glsl/ray_plan_test.comp`)
    /// on `pixels` of `r`: per pixel the plan, all of it float64, and its
    /// kept cells; the GLSL side of the GLSL-vs-Rust plan test. Built on
    /// first use (it needs shaderFloat64).
    pub fn ray_plans(&mut self, r: &RaySetup, pixels: &[(usize, usize)]) -> Result<Vec<PlannedRay>, GpuError> {
        if pixels.is_empty() {
            return Ok(vec![]);
        }
        if !self.device.info.shader_float64 {
            return Err(GpuError::Other("ray plans need shaderFloat64".into()));
        }
        let d = self.device.clone();
        let rays = super::frame::uniform_buffer(&d, "ray params", &super::frame::ray_params(r))?;
        let mut words: Vec<i32> = vec![pixels.len() as i32, 0, 0, 0];
        words.extend(pixels.iter().flat_map(|&(i, j)| [i as i32, j as i32]));
        let bytes: Vec<u8> = words.iter().flat_map(|x| x.to_le_bytes()).collect();
        let input = super::frame::storage_buffer(&d, "pixels", &bytes)?;
        let usage = vk::BufferUsageFlags::STORAGE_BUFFER;
        let mut out = Buffer::new(&d, "plans", pixels.len() as u64 * 128, usage, MemoryLocation::GpuToCpu)?;
        self.pipelines.ensure(&d, &RAY_PLAN_TEST, &[])?;
        let pipe = self.pipelines.get(&RAY_PLAN_TEST, &[])?;
        pipe.bind(&[&rays, &input, &out]);
        self.commands.begin()?;
        let cmd = self.commands.cmd;
        pipe.dispatch(cmd, [pixels.len().div_ceil(64) as u32, 1, 1]);
        barrier(
            &d,
            cmd,
            (vk::PipelineStageFlags::COMPUTE_SHADER, vk::AccessFlags::SHADER_WRITE),
            (vk::PipelineStageFlags::HOST, vk::AccessFlags::HOST_READ),
        );
        self.commands.submit_and_wait()?;
        self.check_messages()?;
        let m = out.mapped()?;
        Ok(m[..pixels.len() * 128].chunks_exact(128).map(decode_plan).collect())
    }

    /// Checks the frame, then renders it with the pipeline the mode (and,
    /// for `Auto`, the memory budget) picks.
    fn render_gpu(&mut self, vol: &Volume, tf: &TransferFunction, p: &RenderParams) -> Result<Frame, RenderError> {
        let start = Instant::now();
        let setup = p.setup(vol)?;
        if p.oversample > MAX_N {
            return Err(RenderError::Params(format!(
                "N = {} is above the Vulkan backend's limit of {MAX_N}",
                p.oversample
            )));
        }
        if matches!(setup, Setup::Oblique(_) | Setup::Rays(_)) && !self.device.info.shader_float64 {
            return Err(RenderError::Params(format!(
                "oblique, perspective and cut views and the projection modes need the shaderFloat64 feature \
                 (float64 slice crossings), which the Vulkan device '{}' lacks; use --backend cpu or an axis view",
                self.device.info.name
            )));
        }
        let region = p.region_in(&setup);
        let bands = self.bands(region, p.oversample, matches!(setup, Setup::Rays(_)));
        if bands.len() == 1 {
            return self.render_region(vol, tf, p, &setup, region, start);
        }
        // A region larger than one dispatch or one binding may hold is
        // rendered band by band (each band a region of its own: the same
        // rays, so the same pixels) and stitched.
        let mut image = crate::image::Image::new(region.width, region.height);
        let mut stats = crate::render::Stats::default();
        let mut profile: Option<crate::profile::Profile> = None;
        let mut full = (0, 0);
        for band in bands {
            let mut q = p.clone();
            q.region = Some(band);
            let f = self.render_region(vol, tf, &q, &setup, band, Instant::now())?;
            for row in 0..band.height {
                let dst = (band.y - region.y + row) * region.width + (band.x - region.x);
                image.pixels[dst..dst + band.width]
                    .copy_from_slice(&f.image.pixels[row * band.width..(row + 1) * band.width]);
            }
            stats.samples += f.stats.samples;
            stats.cells_skipped += f.stats.cells_skipped;
            full = (f.full_width, f.full_height);
            if let Some(fp) = f.profile {
                let pr = profile
                    .get_or_insert_with(|| crate::profile::Profile { device: fp.device.clone(), ..Default::default() });
                // Each band's events start at its own first timestamp: put
                // them after the previous band's.
                let offset = pr.events.iter().map(|e| e.start_ns + e.duration_ns).fold(0.0, f64::max);
                pr.events.extend(fp.events.into_iter().map(|mut e| {
                    e.start_ns += offset;
                    e
                }));
            }
        }
        stats.seconds = start.elapsed().as_secs_f64();
        if let Some(pr) = &mut profile {
            pr.wall_s = stats.seconds;
        }
        Ok(Frame { image, region, full_width: full.0, full_height: full.1, stats, profile })
    }

    /// One region within the device's limits, by the chosen pipeline.
    fn render_region(
        &mut self,
        vol: &Volume,
        tf: &TransferFunction,
        p: &RenderParams,
        setup: &Setup,
        region: Region,
        start: Instant,
    ) -> Result<Frame, RenderError> {
        // An oblique or per-ray view's volume must be the part of the
        // lattice its cells need (a slab's planes and their gradients'
        // neighbours): checked before anything is uploaded, and handed to
        // the pipeline that indexes the buffer by it (and, per ray, marches
        // only the slab's lattice cells).
        let part = match setup {
            Setup::Oblique(o) => Some(p.oblique_part(vol, o)?),
            Setup::Rays(r) => Some(p.rays_part(vol, r)?),
            Setup::Axis(_) => None,
        };
        let effective;
        let p = match setup {
            Setup::Rays(r) => {
                effective = ray_effective(p, r);
                &effective
            }
            _ => p,
        };
        let use_slices = match self.mode {
            GpuMode::Slices => true,
            GpuMode::Auto => !self.fused_fits(vol, tf, setup, region, p.oversample),
            GpuMode::Fused => false,
        };
        if use_slices {
            self.render_slices(vol, tf, p, (setup, part), region, start)
        } else {
            self.render_fused(vol, tf, p, (setup, part), region, start)
        }
    }

    /// `region` cut into bands that one dispatch (work groups of at least
    /// one invocation a side, or the forced shape; at most
    /// `maxComputeWorkGroupCount` groups) and one binding
    /// (`maxStorageBufferRange`; the largest per-pixel buffer is the slice
    /// pipeline's N − 1 intermediates, or its two gradient slots) can hold.
    /// `rays`: a per-ray view, whose slice pipeline keeps 96 bytes of plan
    /// a ray in one binding.
    fn bands(&self, region: Region, n: usize, rays: bool) -> Vec<Region> {
        let info = &self.device.info;
        let per_px = (16u64).max(4 * (n.max(2) as u64 - 1)).max(if rays { 96 } else { 32 });
        let max_px = (info.max_storage_buffer_range / per_px).max(1);
        // The oblique shaders' 8 × 8, the axis views' chosen shapes: at least 1.
        let [sx, sy] = self.workgroup.map(|[x, y]| [x.min(8), y.min(8)]).unwrap_or([1, 1]);
        let max_w = (info.max_workgroup_count[0] as u64 * sx as u64).max(8);
        let max_h = (info.max_workgroup_count[1] as u64 * sy as u64).max(8);
        let bw = (region.width as u64).min(max_w).min(max_px).max(1) as usize;
        let bh = (region.height as u64).min(max_h).min((max_px / bw as u64).max(1)) as usize;
        let mut out = vec![];
        let mut y = region.y;
        while y < region.y + region.height {
            let h = bh.min(region.y + region.height - y);
            let mut x = region.x;
            while x < region.x + region.width {
                let w = bw.min(region.x + region.width - x);
                out.push(Region { x, y, width: w, height: h });
                x += w;
            }
            y += h;
        }
        out
    }
}

impl Backend for VulkanBackend {
    fn name(&self) -> &str {
        "vulkan"
    }

    /// Pipeline creation (on a frame's first use) is not part of the
    /// render time; new pipelines are saved to the cache file afterwards.
    fn render(&mut self, vol: &Volume, tf: &TransferFunction, params: &RenderParams) -> Result<Frame, RenderError> {
        let built = self.pipelines.build_seconds;
        let mut frame = self.render_gpu(vol, tf, params)?;
        let build = self.pipelines.build_seconds - built;
        frame.stats.seconds = (frame.stats.seconds - build).max(0.0);
        if let Some(p) = &mut frame.profile {
            p.wall_s = frame.stats.seconds;
        }
        if self.pipelines.unsaved > 0 {
            self.pipelines.unsaved = 0;
            if let Err(e) = self.cache.save() {
                self.warnings.push(e);
            }
        }
        Ok(frame)
    }

    fn take_warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.warnings)
    }
}

/// A ray's plan as `glsl/ray_plan_test.comp` computes it, and its kept
/// cells.
pub type PlannedRay = (RayPlan, (usize, usize));

/// `glsl/ray_plan_test.comp`: ray set-up, pixels, plans.
const RAY_PLAN_TEST: Shader =
    Shader { name: "ray_plan_test", spirv: shaders::RAY_PLAN_TEST, kinds: &[UNIFORM, STORAGE, STORAGE], push: 0 };

/// One plan of `glsl/ray_plan_test.comp` (128 bytes: q0 and the kept
/// interval's lower end, dq and its upper end, the light and L, as
/// float64; m0, step, cells; the kept cells).
fn decode_plan(b: &[u8]) -> PlannedRay {
    let f = |i: usize| f64::from_le_bytes(b[8 * i..8 * i + 8].try_into().unwrap_or_default());
    let n = |i: usize| i32::from_le_bytes(b[96 + 4 * i..100 + 4 * i].try_into().unwrap_or_default());
    let plan = RayPlan {
        m0: n(0) as usize,
        step: n(1) as isize,
        cells: n(2) as usize,
        q0: DVec3::new(f(0), f(1), f(2)),
        dq: DVec3::new(f(4), f(5), f(6)),
        l: f(11),
        light: DVec3::new(f(8), f(9), f(10)),
        keep: (f(3), f(7)),
    };
    (plan, (n(4) as usize, n(5) as usize))
}

/// A per-ray view's parameters as its shaders take them: shading and
/// early ray termination only for `composite` (SPEC 12: the projection
/// modes have neither), so no gradient is taken for a projection mode.
pub(super) fn ray_effective(p: &RenderParams, r: &RaySetup) -> RenderParams {
    let composite = r.blend == Blend::Composite;
    RenderParams { shading: p.shading && composite, ert: p.ert && composite, ..p.clone() }
}
