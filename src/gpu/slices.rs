//! The paper's slice pipeline (Lee and Newman, section 3.1), for
//! `--gpu-mode slices` and for volumes that exceed the memory budget: the
//! volume is streamed slice by slice through a ring of slice buffers, and
//! per cell one dispatch writes the gradients of the next lattice slice,
//! one the N - 1 intermediate slices, and one classifies, corrects, shades
//! and composites into the accumulation buffer.
//!
//! Cells are recorded in batches of B (submission overhead would dominate
//! one submit per cell on a fast GPU). Each batch is two submissions: the
//! uploads of its new slices (on the transfer queue where the device has
//! one, else on the compute queue) and its cells (compute queue), ordered
//! by two timeline semaphores: the cells of batch b wait for "batch b
//! uploaded", and the uploads of batch b wait for "batch b - 2 computed",
//! the last reader of the ring slots they overwrite. The ring holds 2B + 3
//! slices (the paper's three in use plus one being filled, per cell of two
//! batches), so the uploads of the next batch overlap the current batch's
//! compute. Staging and command buffers are double-buffered, so the host
//! gathers batch b + 1's slices while the GPU runs batch b. Timestamps
//! surround every stage of every cell.

use super::backend::{Streams, VulkanBackend, STORAGE, UNIFORM};
use super::command::Timeline;
use super::memory::Buffer;
use super::pipeline::Shader;
use super::query::Timestamps;
use super::{frame, shaders, GpuError};
use crate::profile::{Event, Profile};
use crate::render::{Frame, Region, RenderError, RenderParams, Setup, Stats, ViewGeometry};
use crate::tf::TransferFunction;
use crate::volume::{Volume, Voxels};
use ash::vk;
use gpu_allocator::MemoryLocation;
use std::time::Instant;

/// Most cells recorded per command buffer.
const MAX_BATCH: usize = 32;
/// Slots in the slice ring for batches of `b` cells.
fn ring_slots(b: usize) -> usize {
    2 * b + 3
}
/// Timestamps per batch: 6 per cell and a few for the prologue / readback.
const QUERIES: u32 = (6 * MAX_BATCH + 16) as u32;
/// Push-constant bytes (two ivec4).
const PUSH: u32 = 32;

/// `glsl/gradient.comp`: parameters, ring, gradient slots.
const GRADIENT: Shader =
    Shader { name: "gradient", spirv: shaders::GRADIENT, kinds: &[UNIFORM, STORAGE, STORAGE], push: PUSH };
/// `glsl/interpolate.comp`: parameters, ring, intermediates.
const INTERPOLATE: Shader =
    Shader { name: "interpolate", spirv: shaders::INTERPOLATE, kinds: &[UNIFORM, STORAGE, STORAGE], push: PUSH };
/// `glsl/composite.comp`: parameters, ring, intermediates, gradients,
/// accumulation, TF.
const COMPOSITE: Shader = Shader {
    name: "composite",
    spirv: shaders::COMPOSITE,
    kinds: &[UNIFORM, STORAGE, STORAGE, STORAGE, STORAGE, STORAGE],
    push: PUSH,
};

/// Device memory of the slice pipeline for a frame, by batch size.
struct Plan {
    slot_bytes: u64,
    px: u64,
    inter: u64,
    grad: u64,
}

impl Plan {
    fn new(vol: &Volume, geo: &ViewGeometry, region: Region, p: &RenderParams) -> Plan {
        let plane = (geo.col.len * geo.row.len) as u64;
        let slot_bytes = (plane * vol.dtype().size() as u64).div_ceil(4) * 4;
        let px = (region.width * region.height) as u64;
        let inter = (p.oversample.max(2) as u64 - 1) * px * 4;
        let grad = if p.shading { 2 * px * 16 } else { 16 };
        Plan { slot_bytes, px, inter, grad }
    }

    /// Bytes for a batch of `b` cells: ring, intermediates, gradients,
    /// accumulation, its initial value and read-back, two staging halves.
    fn bytes(&self, b: usize, tf: &TransferFunction) -> u64 {
        ring_slots(b) as u64 * self.slot_bytes
            + self.inter
            + self.grad
            + 3 * self.px * 16
            + 2 * (b as u64 + 3) * self.slot_bytes
            + frame::tf_bytes(tf)
            + 128
    }
}

/// Writes slice `m` (view order) of the volume, image plane order, in the
/// stored type, into `out`.
fn gather_slice(vol: &Volume, geo: &ViewGeometry, m: usize, out: &mut [u8]) {
    let (w, h) = (geo.col.len, geo.row.len);
    let mut i = 0usize;
    for r in 0..h {
        for c in 0..w {
            let v = geo.voxel(c, r, m);
            match vol.voxels() {
                Voxels::U8(d) => {
                    out[i] = d[v];
                    i += 1;
                }
                Voxels::U16(d) => {
                    out[i..i + 2].copy_from_slice(&d[v].to_le_bytes());
                    i += 2;
                }
                Voxels::I16(d) => {
                    out[i..i + 2].copy_from_slice(&d[v].to_le_bytes());
                    i += 2;
                }
                Voxels::F32(d) => {
                    out[i..i + 4].copy_from_slice(&d[v].to_le_bytes());
                    i += 4;
                }
            }
        }
    }
}

/// Push constants: ring slots (k - 1, k, k + 1, -) and (index, out slot, gradient slot of k, -).
fn push(slots: [i32; 4], cell: [i32; 4]) -> Vec<u8> {
    frame::words_i32(&[slots, cell]).collect()
}

/// A barrier between any two of the pipeline's steps (compute and transfer,
/// reads and writes): the steps depend on each other in sequence.
fn step_barrier(d: &ash::Device, cmd: vk::CommandBuffer) {
    let stages = vk::PipelineStageFlags::COMPUTE_SHADER | vk::PipelineStageFlags::TRANSFER;
    let mb = [vk::MemoryBarrier::default()
        .src_access_mask(vk::AccessFlags::SHADER_WRITE | vk::AccessFlags::TRANSFER_WRITE)
        .dst_access_mask(
            vk::AccessFlags::SHADER_READ
                | vk::AccessFlags::SHADER_WRITE
                | vk::AccessFlags::TRANSFER_READ
                | vk::AccessFlags::TRANSFER_WRITE,
        )];
    // SAFETY: recording into a buffer in the recording state.
    unsafe { d.cmd_pipeline_barrier(cmd, stages, stages, vk::DependencyFlags::empty(), &mb, &[], &[]) };
}

/// Records a copy of `size` bytes.
fn copy(d: &ash::Device, cmd: vk::CommandBuffer, src: &Buffer, src_off: u64, dst: &Buffer, dst_off: u64, size: u64) {
    let region = [vk::BufferCopy { src_offset: src_off, dst_offset: dst_off, size }];
    // SAFETY: recording a copy between two live buffers, within their sizes.
    unsafe { d.cmd_copy_buffer(cmd, src.raw, dst.raw, &region) };
}

impl VulkanBackend {
    /// Renders with the slice pipeline (see the module docs).
    pub(super) fn render_slices(
        &mut self,
        vol: &Volume,
        tf: &TransferFunction,
        p: &RenderParams,
        setup: &Setup,
        region: Region,
        start: Instant,
    ) -> Result<Frame, RenderError> {
        let gpu = |e: GpuError| RenderError::Backend(e.to_string());
        let (full_w, full_h) = setup.image_size();
        let geo = match setup {
            Setup::Axis(g) => *g,
            Setup::Oblique(_) => {
                return Err(RenderError::Params("oblique views are not on the Vulkan backend yet".into()))
            }
        };
        let depth = geo.depth.len;
        let cells = depth.saturating_sub(1);
        let plan = Plan::new(vol, &geo, region, p);
        let mut batch = MAX_BATCH.min(cells.max(1));
        if let Some(budget) = self.budget {
            while batch > 1 && plan.bytes(batch, tf) > budget {
                batch /= 2;
            }
            let need = plan.bytes(batch, tf);
            if need > budget {
                return Err(RenderError::Params(format!(
                    "--gpu-memory {} MiB is too small even for the slice pipeline: it needs {:.2} MiB \
                     (5 ring slices of {:.2} MiB, the image's buffers, staging)",
                    budget >> 20,
                    need as f64 / 1048576.0,
                    plan.slot_bytes as f64 / 1048576.0
                )));
            }
        }
        // The slice path never needs the whole volume resident.
        self.resident = None;
        let d = self.device.clone();
        let dev = &d.raw;
        let px = plan.px;
        let ring_n = ring_slots(batch);
        let upload_family = d.transfer.map(|t| t.family).unwrap_or(d.family);
        let both = [d.family, upload_family];
        let usage_dev = vk::BufferUsageFlags::STORAGE_BUFFER
            | vk::BufferUsageFlags::TRANSFER_DST
            | vk::BufferUsageFlags::TRANSFER_SRC;
        let params_bytes = frame::params(vol, tf, p, &geo, region, [(plan.slot_bytes / 4) as i32, 0, 0, 0]);
        let mut params = Buffer::new(&d, "params", 128, vk::BufferUsageFlags::UNIFORM_BUFFER, MemoryLocation::CpuToGpu)
            .map_err(gpu)?;
        params.write(&params_bytes).map_err(gpu)?;
        let tf_buf = frame::tf_buffer(&d, tf).map_err(gpu)?;
        // Written by the upload queue, read by the compute queue.
        let ring = Buffer::shared(
            &d,
            "slice ring",
            ring_n as u64 * plan.slot_bytes,
            usage_dev,
            MemoryLocation::GpuOnly,
            &both,
        )
        .map_err(gpu)?;
        let inter =
            Buffer::new(&d, "intermediate slices", plan.inter, usage_dev, MemoryLocation::GpuOnly).map_err(gpu)?;
        let grad = Buffer::new(&d, "gradients", plan.grad, usage_dev, MemoryLocation::GpuOnly).map_err(gpu)?;
        let accum = Buffer::new(&d, "accumulation", px * 16, usage_dev, MemoryLocation::GpuOnly).map_err(gpu)?;
        let mut init =
            Buffer::new(&d, "accumulation init", px * 16, vk::BufferUsageFlags::TRANSFER_SRC, MemoryLocation::CpuToGpu)
                .map_err(gpu)?;
        let init_bytes: Vec<u8> = frame::words_f32(&vec![[0.0, 0.0, 0.0, 1.0]; px as usize]).collect();
        init.write(&init_bytes).map_err(gpu)?;
        let mut readback =
            Buffer::new(&d, "readback", px * 16, vk::BufferUsageFlags::TRANSFER_DST, MemoryLocation::GpuToCpu)
                .map_err(gpu)?;
        let staging_bytes = (batch as u64 + 3) * plan.slot_bytes;
        let staging_usage = vk::BufferUsageFlags::TRANSFER_SRC;
        let mut staging = [
            Buffer::shared(&d, "staging 0", staging_bytes, staging_usage, MemoryLocation::CpuToGpu, &both)
                .map_err(gpu)?,
            Buffer::shared(&d, "staging 1", staging_bytes, staging_usage, MemoryLocation::CpuToGpu, &both)
                .map_err(gpu)?,
        ];
        // Values: number of batches uploaded / computed.
        let uploaded = Timeline::new(&d).map_err(gpu)?;
        let computed = Timeline::new(&d).map_err(gpu)?;
        let key = frame::spec_constants(p);
        for (shader, spec) in [(&GRADIENT, &[][..]), (&INTERPOLATE, &[]), (&COMPOSITE, &key)] {
            self.pipelines.ensure(&d, shader, spec).map_err(gpu)?;
        }
        if self.streams.is_none() {
            self.streams = Some(Streams::new(&d, QUERIES).map_err(gpu)?);
        }
        let sp = self.streams.as_mut().ok_or_else(|| gpu(GpuError::Other("no command streams".into())))?;
        let gradient = self.pipelines.get(&GRADIENT, &[]).map_err(gpu)?;
        let interpolate = self.pipelines.get(&INTERPOLATE, &[]).map_err(gpu)?;
        let composite = self.pipelines.get(&COMPOSITE, &key).map_err(gpu)?;
        gradient.bind(&[&params, &ring, &grad]);
        interpolate.bind(&[&params, &ring, &inter]);
        composite.bind(&[&params, &ring, &inter, &grad, &accum, &tf_buf]);
        let groups = [region.width.div_ceil(8) as u32, region.height.div_ceil(8) as u32, 1];
        let slot = |m: usize| (m % ring_n) as i32;

        let mut events: Vec<Event> = vec![];
        type Marks = Vec<(&'static str, Option<usize>)>;
        let mut marks: [Marks; 2] = [vec![], vec![]];
        let mut upload_marks: [Marks; 2] = [vec![], vec![]];
        let mut t0: Option<f64> = None;
        let collect = |ts: &Timestamps, marks: &mut Marks, events: &mut Vec<Event>, t0: &mut Option<f64>| {
            if marks.is_empty() {
                return Ok::<(), GpuError>(());
            }
            let times = ts.read_ns(2 * marks.len() as u32)?;
            let base = *t0.get_or_insert(times[0]);
            for (i, (stage, cell)) in marks.drain(..).enumerate() {
                events.push(Event {
                    stage: stage.to_string(),
                    cell,
                    start_ns: times[2 * i] - base,
                    duration_ns: (times[2 * i + 1] - times[2 * i]).max(0.0),
                });
            }
            Ok(())
        };
        let bottom = vk::PipelineStageFlags::BOTTOM_OF_PIPE;
        let batches = cells.div_ceil(batch).max(1);
        for b in 0..batches {
            let h = b % 2;
            let first = b * batch;
            let last = ((b + 1) * batch).min(cells);
            // The slices this batch brings: the first three and one per cell.
            let lo = if b == 0 { 0 } else { first + 3 };
            let uploads: Vec<usize> = (lo..(last + 3).min(depth)).collect();

            // Uploads: staging half h is free once batch b - 2's uploads ran.
            sp.uploads[h].wait().map_err(gpu)?;
            if let Some(uts) = &sp.upload_timestamps {
                collect(&uts[h], &mut upload_marks[h], &mut events, &mut t0).map_err(gpu)?;
            }
            {
                let st = staging[h].mapped().map_err(gpu)?;
                for (i, &m) in uploads.iter().enumerate() {
                    let off = i * plan.slot_bytes as usize;
                    gather_slice(vol, &geo, m, &mut st[off..off + plan.slot_bytes as usize]);
                }
            }
            let up = &mut sp.uploads[h];
            up.begin().map_err(gpu)?;
            let ucmd = up.cmd;
            let uts = sp.upload_timestamps.as_ref().map(|u| &u[h]);
            if let Some(u) = uts {
                u.reset_host();
            }
            let mut uq = 0u32;
            for (i, &m) in uploads.iter().enumerate() {
                if let Some(u) = uts {
                    u.write(ucmd, uq, bottom);
                }
                copy(
                    dev,
                    ucmd,
                    &staging[h],
                    i as u64 * plan.slot_bytes,
                    &ring,
                    slot(m) as u64 * plan.slot_bytes,
                    plan.slot_bytes,
                );
                if let Some(u) = uts {
                    u.write(ucmd, uq + 1, bottom);
                    uq += 2;
                    upload_marks[h].push(("upload", Some(m)));
                }
            }
            // The slots these slices overwrite were last read by batch b - 2.
            let waits: Vec<_> =
                if b >= 2 { vec![(computed.raw, (b - 1) as u64, vk::PipelineStageFlags::TRANSFER)] } else { vec![] };
            up.submit_sync(&waits, &[(uploaded.raw, (b + 1) as u64)]).map_err(gpu)?;

            // Cells: compute command buffer h is free once batch b - 2 ran.
            sp.commands[h].wait().map_err(gpu)?;
            collect(&sp.timestamps[h], &mut marks[h], &mut events, &mut t0).map_err(gpu)?;
            let cmds = &mut sp.commands[h];
            cmds.begin().map_err(gpu)?;
            let cmd = cmds.cmd;
            let ts = &sp.timestamps[h];
            ts.reset(cmd);
            let mut q = 0u32;
            let stamp = |q: &mut u32| {
                ts.write(cmd, *q, bottom);
                *q += 1;
            };
            if b == 0 {
                stamp(&mut q);
                copy(dev, cmd, &init, 0, &accum, 0, px * 16);
                stamp(&mut q);
                marks[h].push(("clear", None));
                step_barrier(dev, cmd);
                if p.shading && cells > 0 {
                    stamp(&mut q);
                    let s = push([-1, slot(0), slot(1), 0], [0, 0, 0, 0]);
                    gradient.dispatch_push(cmd, groups, &s);
                    stamp(&mut q);
                    marks[h].push(("gradient", Some(0)));
                    step_barrier(dev, cmd);
                }
            }
            for k in first..last {
                if p.shading || p.oversample > 1 {
                    stamp(&mut q);
                    if p.shading {
                        let next = if k + 2 < depth { slot(k + 2) } else { -1 };
                        let s = push([slot(k), slot(k + 1), next, 0], [(k + 1) as i32, ((k + 1) % 2) as i32, 0, 0]);
                        gradient.dispatch_push(cmd, groups, &s);
                    }
                    if p.oversample > 1 {
                        let s = push([-1, slot(k), slot(k + 1), 0], [k as i32, 0, 0, 0]);
                        interpolate.dispatch_push(cmd, groups, &s);
                    }
                    stamp(&mut q);
                    marks[h].push(("interpolate", Some(k)));
                    step_barrier(dev, cmd);
                }
                stamp(&mut q);
                let s = push([-1, slot(k), slot(k + 1), 0], [k as i32, 0, (k % 2) as i32, 0]);
                composite.dispatch_push(cmd, groups, &s);
                stamp(&mut q);
                marks[h].push(("composite", Some(k)));
                step_barrier(dev, cmd);
            }
            if b + 1 == batches {
                stamp(&mut q);
                copy(dev, cmd, &accum, 0, &readback, 0, px * 16);
                stamp(&mut q);
                marks[h].push(("readback", None));
                let mb = [vk::MemoryBarrier::default()
                    .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
                    .dst_access_mask(vk::AccessFlags::HOST_READ)];
                // SAFETY: recording into a buffer in the recording state.
                unsafe {
                    dev.cmd_pipeline_barrier(
                        cmd,
                        vk::PipelineStageFlags::TRANSFER,
                        vk::PipelineStageFlags::HOST,
                        vk::DependencyFlags::empty(),
                        &mb,
                        &[],
                        &[],
                    )
                };
            }
            let wait_stage = vk::PipelineStageFlags::COMPUTE_SHADER | vk::PipelineStageFlags::TRANSFER;
            sp.commands[h]
                .submit_sync(&[(uploaded.raw, (b + 1) as u64, wait_stage)], &[(computed.raw, (b + 1) as u64)])
                .map_err(gpu)?;
        }
        for h in 0..2 {
            sp.uploads[h].wait().map_err(gpu)?;
            sp.commands[h].wait().map_err(gpu)?;
            if let Some(uts) = &sp.upload_timestamps {
                collect(&uts[h], &mut upload_marks[h], &mut events, &mut t0).map_err(gpu)?;
            }
            collect(&sp.timestamps[h], &mut marks[h], &mut events, &mut t0).map_err(gpu)?;
        }
        drop(staging);
        self.check_messages().map_err(gpu)?;
        events.sort_by(|a, b| a.start_ns.total_cmp(&b.start_ns));
        let image = frame::decode(readback.mapped().map_err(gpu)?, region.width, region.height, true);
        let seconds = start.elapsed().as_secs_f64();
        let stats = Stats { seconds, samples: cells as u64 * p.oversample as u64 * px, cells_skipped: 0 };
        let profile = Profile { device: d.info.name.clone(), wall_s: seconds, events };
        Ok(Frame { image, region, full_width: full_w, full_height: full_h, stats, profile: Some(profile) })
    }
}
