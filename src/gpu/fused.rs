//! The Vulkan backend's fused fast path: the volume resident in a storage
//! buffer in its stored type, one dispatch marching every ray through all
//! cells with `glsl/fused.comp` (axis views), `glsl/fused_oblique.comp`
//! (SPEC 7) or `glsl/fused_rays.comp` (SPEC 10–12: perspective, cuts,
//! projection modes), timestamps around every stage.

use super::backend::{VulkanBackend, STORAGE, UNIFORM};
use super::command::barrier;
use super::frame;
use super::gradients::{component_bytes, GradientVolume, Key, GRADIENT_VOLUME};
use super::memory::Buffer;
use super::pipeline::Shader;
use super::tables::{table_bytes, GpuTables};
use super::{shaders, GpuError};
use crate::profile::{Event, Profile};
use crate::render::{Frame, LatticePart, Region, RenderError, RenderParams, Setup, Stats};
use crate::tf::TransferFunction;
use crate::volume::{Volume, Voxels};
use ash::vk;
use gpu_allocator::MemoryLocation;
use std::time::Instant;

/// `glsl/fused.comp`: volume, TF, image, parameters, the gradient
/// volume's three components.
const FUSED: Shader = Shader {
    name: "fused",
    spirv: shaders::FUSED,
    kinds: &[STORAGE, STORAGE, STORAGE, UNIFORM, STORAGE, STORAGE, STORAGE],
    push: 0,
};
/// `glsl/fused_tables.comp`: volume, TF, image, parameters, q-table,
/// transparent runs, CTF pair factors, pre-composited cells, the gradient
/// volume's three components; the range's lowest value and size as push
/// constants.
const FUSED_TABLES: Shader = Shader {
    name: "fused_tables",
    spirv: shaders::FUSED_TABLES,
    kinds: &[STORAGE, STORAGE, STORAGE, UNIFORM, STORAGE, STORAGE, STORAGE, STORAGE, STORAGE, STORAGE, STORAGE],
    push: 16,
};
/// `glsl/fused_rays.comp`: volume, TF, image, parameters, ray set-up, the
/// gradient volume's three components.
const FUSED_RAYS: Shader = Shader {
    name: "fused_rays",
    spirv: shaders::FUSED_RAYS,
    kinds: &[STORAGE, STORAGE, STORAGE, UNIFORM, UNIFORM, STORAGE, STORAGE, STORAGE],
    push: 0,
};
/// `glsl/fused_oblique.comp`: volume, TF, image, parameters, per-slice
/// bases, the gradient volume's three components.
const FUSED_OBLIQUE: Shader = Shader {
    name: "fused_oblique",
    spirv: shaders::FUSED_OBLIQUE,
    kinds: &[STORAGE, STORAGE, STORAGE, UNIFORM, STORAGE, STORAGE, STORAGE, STORAGE],
    push: 0,
};

fn storage_bytes(v: &Voxels) -> usize {
    v.len() * v.dtype().size()
}

/// The resident buffer's id while its upload has not completed (no
/// volume has it: ids count up from 1).
const UPLOAD_PENDING: u64 = u64::MAX;

/// Writes the stored voxels, little-endian, into `out`.
fn write_voxels(v: &Voxels, out: &mut [u8]) {
    match v {
        Voxels::U8(d) => out[..d.len()].copy_from_slice(d),
        Voxels::U16(d) => d.iter().zip(out.chunks_exact_mut(2)).for_each(|(x, o)| o.copy_from_slice(&x.to_le_bytes())),
        Voxels::I16(d) => d.iter().zip(out.chunks_exact_mut(2)).for_each(|(x, o)| o.copy_from_slice(&x.to_le_bytes())),
        Voxels::F32(d) => d.iter().zip(out.chunks_exact_mut(4)).for_each(|(x, o)| o.copy_from_slice(&x.to_le_bytes())),
    }
}

/// Device bytes of a fused frame: the volume, the image and its read-back,
/// the TF and the parameters (and an oblique view's per-slice bases, or an
/// axis view's exact tables: an upper bound).
fn fused_need(vol: &Volume, tf: &TransferFunction, setup: &Setup, region: Region, n: usize) -> u64 {
    let px = (region.width * region.height) as u64;
    let extra = match setup {
        Setup::Oblique(o) => 256 + o.slices() as u64 * 16,
        // The two parameter blocks (frame::oblique_params, frame::ray_params).
        Setup::Rays(_) => 1024,
        Setup::Axis(_) => 128 + table_bytes(vol, n),
    };
    storage_bytes(vol.voxels()) as u64 + 2 * px * 16 + frame::tf_bytes(tf) + extra
}

impl VulkanBackend {
    /// True when the fused path fits the device's buffer limit and the
    /// memory budget.
    pub(super) fn fused_fits(
        &self,
        vol: &Volume,
        tf: &TransferFunction,
        setup: &Setup,
        region: Region,
        n: usize,
    ) -> bool {
        let bytes = storage_bytes(vol.voxels()) as u64;
        bytes <= self.device.info.max_storage_buffer_range
            && vol.len() < i32::MAX as usize
            && self.budget.is_none_or(|b| fused_need(vol, tf, setup, region, n) <= b)
    }

    /// Whether this frame's march reads a gradient volume: a shaded view
    /// (an oblique or per-ray one of the whole lattice) with
    /// `set_gradient_volume` on, each component within the device's buffer
    /// range, all within a quarter of its largest device-local heap and
    /// within the memory budget (`need`: the frame's other bytes). Leaves
    /// `self.gradients` holding buffers for this volume and normalisation
    /// (computed or not) where it does; an allocation that fails means
    /// cell-by-cell gradients, not an error. Another volume's or
    /// normalisation's gradients, or ones that no longer fit, are freed; an
    /// unshaded frame of the same volume keeps them.
    fn gradient_volume(&mut self, vol: &Volume, setup: &Setup, p: &RenderParams, need: u64) -> bool {
        let bytes = component_bytes(vol);
        let fits = bytes <= self.device.info.max_storage_buffer_range
            // At most a quarter of the device's memory, so that it never
            // crowds out the frame's own buffers or another process's.
            && 3 * bytes <= self.device.info.device_local_bytes / 4
            && self.budget.is_none_or(|b| need + 3 * bytes <= b);
        let key = Key::new(vol, p);
        if !fits || self.gradients.as_ref().is_some_and(|g| g.key != key) {
            self.gradients = None;
        }
        // An axis view's volume is its lattice (a slab's own); an oblique
        // or per-ray view's gradients are one-sided at the whole lattice's
        // faces, so a slab volume takes them cell by cell.
        let wanted = self.use_gradients && p.shading && (matches!(setup, Setup::Axis(_)) || p.slab.is_none());
        if !(wanted && fits) {
            return false;
        }
        if self.gradients.is_none() {
            self.gradients = GradientVolume::new(&self.device, key, bytes).ok();
        }
        self.gradients.is_some()
    }

    /// Renders with the fused path.
    ///
    /// `part` is an oblique or per-ray view's part of the lattice
    /// ([`RenderParams::oblique_part`], [`RenderParams::rays_part`],
    /// checked by the caller); a per-ray
    /// view's `p` has shading and early termination off for the
    /// projection modes ([`super::backend::ray_effective`]).
    pub(super) fn render_fused(
        &mut self,
        vol: &Volume,
        tf: &TransferFunction,
        p: &RenderParams,
        (setup, part): (&Setup, Option<LatticePart>),
        region: Region,
        start: Instant,
    ) -> Result<Frame, RenderError> {
        let (full_w, full_h) = setup.image_size();
        let gpu = RenderError::from;
        let d = self.device.clone();
        let bytes = storage_bytes(vol.voxels()) as u64;
        // The user's choice of --gpu-mode fused on a volume it cannot hold:
        // bad input (exit 2), with the way out.
        if bytes > d.info.max_storage_buffer_range {
            return Err(RenderError::Params(format!(
                "the volume's {bytes} bytes exceed the device's maxStorageBufferRange ({}) for --gpu-mode fused; \
                 --gpu-mode slices streams it",
                d.info.max_storage_buffer_range
            )));
        }
        if vol.len() >= i32::MAX as usize {
            return Err(RenderError::Params(format!(
                "{} voxels are too many for --gpu-mode fused (32-bit indices); --gpu-mode slices streams them",
                vol.len()
            )));
        }

        let px = (region.width * region.height) as u64;
        let fused_need = fused_need(vol, tf, setup, region, p.oversample);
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
            // Not yet this volume's: it is once the upload has completed
            // (a failure in between must not leave later frames reading
            // an uninitialised buffer).
            self.resident = Some((UPLOAD_PENDING, dev));
        }

        // The TF as (s, 0, 0, 0), (r, g, b, a) pairs; the parameters (std140).
        let tf_buf = frame::tf_buffer(&d, tf).map_err(gpu)?;
        // A shaded view: the gradient volume, computed this frame unless
        // kept from one before.
        let gradients = self.gradient_volume(vol, setup, p, fused_need);
        let compute_gradients = gradients && self.gradients.as_ref().is_some_and(|g| !g.built);
        // An oblique view also gets its per-slice bases (float64); an axis
        // view of an integer volume the exact tables (unless turned off).
        let tables = matches!(setup, Setup::Axis(_))
            && self.use_tables
            && GpuTables::get(&mut self.exact, &d, vol, tf, p).map_err(gpu)?;
        // A per-ray view its ray set-up (a uniform block at binding 4).
        let mut key = frame::spec_constants(p).to_vec();
        let (shader, param_bytes, bases) = match setup {
            Setup::Axis(geo) => {
                let strides =
                    [geo.col.stride as i32, geo.row.stride as i32, geo.depth.stride as i32, geo.origin as i32];
                let shader = if tables { &FUSED_TABLES } else { &FUSED };
                (shader, frame::params(vol, tf, p, geo, region, strides), None)
            }
            Setup::Oblique(o) => {
                let part =
                    part.ok_or_else(|| RenderError::Params("an oblique view without its lattice part".into()))?;
                let bases = frame::storage_buffer(&d, "bases", &frame::oblique_bases(o)).map_err(gpu)?;
                (&FUSED_OBLIQUE, frame::oblique_params(vol, tf, p, o, part, region, 0), Some(bases))
            }
            Setup::Rays(r) => {
                let rays = frame::uniform_buffer(&d, "ray params", &frame::ray_params(r)).map_err(gpu)?;
                key = frame::ray_spec_constants(p, r).to_vec();
                let part = part.ok_or_else(|| RenderError::Params("a per-ray view without its lattice part".into()))?;
                (&FUSED_RAYS, frame::oblique_params(vol, tf, p, &r.o, part, region, 0), Some(rays))
            }
        };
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
        let exact = if tables { self.exact.as_ref() } else { None };
        if let Some(t) = exact {
            key.extend(t.flags);
        }
        // Axis views: the work-group shape chosen for the view; oblique: 8 × 8.
        let shape = match setup {
            Setup::Axis(_) => self.workgroup_for(setup, false),
            Setup::Oblique(_) | Setup::Rays(_) => [8, 8],
        };
        key.resize(6, 0);
        key.push(gradients as u32);
        if matches!(setup, Setup::Axis(_)) {
            key = frame::shaped(&key, shape);
        }
        self.pipelines.ensure(&d, shader, &key).map_err(gpu)?;
        let fused = self.pipelines.get(shader, &key).map_err(gpu)?;
        // Every march binds three gradient buffers (placeholders without
        // the gradient volume).
        let placeholder = frame::storage_buffer(&d, "no gradients", &[0u8; 16]).map_err(gpu)?;
        let grads: [&Buffer; 3] = match &self.gradients {
            Some(g) if gradients => [&g.x, &g.y, &g.z],
            _ => [&placeholder; 3],
        };
        match (&bases, exact) {
            (Some(b), _) => fused.bind(&[volume, &tf_buf, &out, &params, b, grads[0], grads[1], grads[2]]),
            (None, Some(t)) => fused.bind(&[
                volume, &tf_buf, &out, &params, &t.qtab, &t.runs, &t.pairs, &t.cells, grads[0], grads[1], grads[2],
            ]),
            (None, None) => fused.bind(&[volume, &tf_buf, &out, &params, grads[0], grads[1], grads[2]]),
        }
        // The gradient pass's own parameters (the lattice in its order).
        let mut pass_params = None;
        if let (true, Some(g)) = (compute_gradients, &self.gradients) {
            self.pipelines.ensure(&d, &GRADIENT_VOLUME, &[]).map_err(gpu)?;
            let (bytes, groups) = super::gradients::pass(vol, tf, p);
            let pb = frame::uniform_buffer(&d, "gradient params", &bytes).map_err(gpu)?;
            let pass = self.pipelines.get(&GRADIENT_VOLUME, &[]).map_err(gpu)?;
            pass.bind(&[volume, &tf_buf, &g.x, &pb, &g.y, &g.z]);
            pass_params = Some((pb, groups));
        }
        let fused = self.pipelines.get(shader, &key).map_err(gpu)?;
        let push: Vec<u8> = exact.map(|t| t.push.iter().flat_map(|x| x.to_le_bytes()).collect()).unwrap_or_default();

        // Record: [upload] → march → readback, a timestamp around each.
        self.commands.begin().map_err(gpu)?;
        let cmd = self.commands.cmd;
        let ts = &self.timestamps;
        let bottom = vk::PipelineStageFlags::BOTTOM_OF_PIPE;
        ts.reset(cmd);
        let mut marks: Vec<&'static str> = vec![];
        let mut q = 0u32;
        use vk::{AccessFlags as A, PipelineStageFlags as S};
        // Each stage between two timestamps, then a barrier to what reads
        // its writes.
        let mut stage = |name: &'static str, record: &dyn Fn(vk::CommandBuffer), src: (S, A), dst: (S, A)| {
            ts.write(cmd, q, bottom);
            record(cmd);
            ts.write(cmd, q + 1, bottom);
            marks.push(name);
            q += 2;
            barrier(&d, cmd, src, dst);
        };
        let (transfer_write, compute_write) = ((S::TRANSFER, A::TRANSFER_WRITE), (S::COMPUTE_SHADER, A::SHADER_WRITE));
        if let Some(s) = &staging {
            let region = [vk::BufferCopy { src_offset: 0, dst_offset: 0, size: s.size.min(volume.size) }];
            // SAFETY: recording a copy between two live buffers of this device.
            let upload = |cmd| unsafe { d.raw.cmd_copy_buffer(cmd, s.raw, volume.raw, &region) };
            stage("upload", &upload, transfer_write, (S::COMPUTE_SHADER, A::SHADER_READ));
        }
        if let Some((_, groups)) = &pass_params {
            let pass = self.pipelines.get(&GRADIENT_VOLUME, &[]).map_err(gpu)?;
            stage("gradients", &|cmd| pass.dispatch(cmd, *groups), compute_write, (S::COMPUTE_SHADER, A::SHADER_READ));
        }
        let groups = frame::groups(region, shape);
        let march = |cmd| {
            if push.is_empty() {
                fused.dispatch(cmd, groups);
            } else {
                fused.dispatch_push(cmd, groups, &push);
            }
        };
        stage("march", &march, compute_write, (S::TRANSFER, A::TRANSFER_READ));
        let copy = [vk::BufferCopy { src_offset: 0, dst_offset: 0, size: px * 16 }];
        // SAFETY: recording a copy between two live buffers of this device.
        let read = |cmd| unsafe { d.raw.cmd_copy_buffer(cmd, out.raw, readback.raw, &copy) };
        stage("readback", &read, transfer_write, (S::HOST, A::HOST_READ));
        if let Err(e) = self.commands.submit_and_wait() {
            // Unknown contents from here on.
            self.gradients = None;
            return Err(gpu(e));
        }
        if let Some(r) = self.resident.as_mut() {
            r.0 = vol.id();
        }
        if let (Some(g), true) = (self.gradients.as_mut(), compute_gradients) {
            g.built = true;
        }
        drop(pass_params);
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
        let (c0, c1) = p.cell_range(setup.cells());
        let cells = (c1 - c0) as u64;
        let stats = Stats { seconds, samples: cells * p.oversample as u64 * px, cells_skipped: 0, setup_seconds: 0.0 };
        let profile = Profile { device: d.info.name.clone(), wall_s: seconds, events };
        Ok(Frame { image, region, full_width: full_w, full_height: full_h, stats, profile: Some(profile) })
    }
}
