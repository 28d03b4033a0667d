//! The paper's slice pipeline (Lee and Newman, section 3.1), for
//! `--gpu-mode slices` and for volumes that exceed the memory budget: the
//! volume is streamed slice by slice through a ring of four slice buffers
//! (three in use, one being filled), and per cell one dispatch writes the
//! gradients of the next lattice slice, one the N - 1 intermediate slices,
//! and one classifies, corrects, shades and composites into the
//! accumulation buffer. Cells are recorded in batches into two command
//! buffers, so the host fills the staging half of the next batch while the
//! GPU runs the current one. Timestamps surround every stage of every cell.

use super::command::Commands;
use super::fused::VulkanBackend;
use super::memory::Buffer;
use super::pipeline::Compute;
use super::query::Timestamps;
use super::{frame, shaders, GpuError};
use crate::profile::{Event, Profile};
use crate::render::{Frame, Region, RenderError, RenderParams, Stats, ViewGeometry};
use crate::tf::TransferFunction;
use crate::volume::{Volume, Voxels};
use ash::vk;
use gpu_allocator::MemoryLocation;
use std::sync::Arc;
use std::time::Instant;

/// Most cells recorded per command buffer.
const MAX_BATCH: usize = 32;
/// Slots in the slice ring.
const RING: usize = 4;
/// Timestamps per batch: 6 per cell and a few for the prologue / readback.
const QUERIES: u32 = (6 * MAX_BATCH + 16) as u32;
/// Push-constant bytes (two ivec4).
const PUSH: u32 = 32;

const STORAGE: vk::DescriptorType = vk::DescriptorType::STORAGE_BUFFER;
const UNIFORM: vk::DescriptorType = vk::DescriptorType::UNIFORM_BUFFER;

/// The slice pipeline's compute pipelines and its two command buffers.
pub struct SlicePipelines {
    commands: [Commands; 2],
    timestamps: [Timestamps; 2],
    gradient: Compute,
    interpolate: Compute,
    composite: Compute,
}

impl SlicePipelines {
    /// Builds the three pipelines.
    pub fn new(device: &Arc<super::device::Device>) -> Result<SlicePipelines, GpuError> {
        Ok(SlicePipelines {
            commands: [Commands::new(device)?, Commands::new(device)?],
            timestamps: [Timestamps::new(device, QUERIES)?, Timestamps::new(device, QUERIES)?],
            gradient: Compute::with_push(device, shaders::GRADIENT, &[UNIFORM, STORAGE, STORAGE], PUSH)?,
            interpolate: Compute::with_push(device, shaders::INTERPOLATE, &[UNIFORM, STORAGE, STORAGE], PUSH)?,
            composite: Compute::with_push(
                device,
                shaders::COMPOSITE,
                &[UNIFORM, STORAGE, STORAGE, STORAGE, STORAGE, STORAGE],
                PUSH,
            )?,
        })
    }
}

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
        RING as u64 * self.slot_bytes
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
        start: Instant,
    ) -> Result<Frame, RenderError> {
        let gpu = |e: GpuError| RenderError::Backend(e.to_string());
        let (full_w, full_h) = p.validate(vol)?;
        let region = p.region_or_full(vol);
        let geo = ViewGeometry::new(p.view, vol.dims(), vol.spacing());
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
                     (4 slices of {:.2} MiB, the image's buffers, staging)",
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
        let usage_dev = vk::BufferUsageFlags::STORAGE_BUFFER
            | vk::BufferUsageFlags::TRANSFER_DST
            | vk::BufferUsageFlags::TRANSFER_SRC;
        let params_bytes = frame::params(vol, tf, p, &geo, region, [(plan.slot_bytes / 4) as i32, 0, 0, 0]);
        let mut params = Buffer::new(&d, "params", 128, vk::BufferUsageFlags::UNIFORM_BUFFER, MemoryLocation::CpuToGpu)
            .map_err(gpu)?;
        params.write(&params_bytes).map_err(gpu)?;
        let tf_buf = frame::tf_buffer(&d, tf).map_err(gpu)?;
        let ring = Buffer::new(&d, "slice ring", RING as u64 * plan.slot_bytes, usage_dev, MemoryLocation::GpuOnly)
            .map_err(gpu)?;
        let inter =
            Buffer::new(&d, "intermediate slices", plan.inter, usage_dev, MemoryLocation::GpuOnly).map_err(gpu)?;
        let grad = Buffer::new(&d, "gradients", plan.grad, usage_dev, MemoryLocation::GpuOnly).map_err(gpu)?;
        let accum = Buffer::new(&d, "accumulation", px * 16, usage_dev, MemoryLocation::GpuOnly).map_err(gpu)?;
        let mut init =
            Buffer::new(&d, "accumulation init", px * 16, vk::BufferUsageFlags::TRANSFER_SRC, MemoryLocation::CpuToGpu)
                .map_err(gpu)?;
        let init_bytes: Vec<u8> =
            (0..px).flat_map(|_| frame::words_f32(&[[0.0, 0.0, 0.0, 1.0]]).collect::<Vec<_>>()).collect();
        init.write(&init_bytes).map_err(gpu)?;
        let mut readback =
            Buffer::new(&d, "readback", px * 16, vk::BufferUsageFlags::TRANSFER_DST, MemoryLocation::GpuToCpu)
                .map_err(gpu)?;
        let staging_bytes = (batch as u64 + 3) * plan.slot_bytes;
        let mut staging = [
            Buffer::new(&d, "staging 0", staging_bytes, vk::BufferUsageFlags::TRANSFER_SRC, MemoryLocation::CpuToGpu)
                .map_err(gpu)?,
            Buffer::new(&d, "staging 1", staging_bytes, vk::BufferUsageFlags::TRANSFER_SRC, MemoryLocation::CpuToGpu)
                .map_err(gpu)?,
        ];
        let sp = &mut self.slices;
        sp.gradient.bind(&[&params, &ring, &grad]);
        sp.interpolate.bind(&[&params, &ring, &inter]);
        sp.composite.bind(&[&params, &ring, &inter, &grad, &accum, &tf_buf]);
        let groups = [region.width.div_ceil(8) as u32, region.height.div_ceil(8) as u32, 1];
        let slot = |m: usize| (m % RING) as i32;

        let mut events: Vec<Event> = vec![];
        let mut marks: [Vec<(&'static str, Option<usize>)>; 2] = [vec![], vec![]];
        let mut t0: Option<f64> = None;
        let collect = |ts: &Timestamps,
                       marks: &mut Vec<(&'static str, Option<usize>)>,
                       events: &mut Vec<Event>,
                       t0: &mut Option<f64>|
         -> Result<(), GpuError> {
            if marks.is_empty() {
                return Ok(());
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
            sp.commands[h].wait().map_err(gpu)?;
            collect(&sp.timestamps[h], &mut marks[h], &mut events, &mut t0).map_err(gpu)?;
            let first = b * batch;
            let last = ((b + 1) * batch).min(cells);
            // Host side: the slices this batch uploads, into its staging half.
            let mut uploads: Vec<usize> = vec![];
            if b == 0 {
                uploads.extend(0..depth.min(3));
            }
            uploads.extend((first..last).map(|k| k + 3).filter(|&m| m < depth));
            {
                let st = staging[h].mapped().map_err(gpu)?;
                for (i, &m) in uploads.iter().enumerate() {
                    let off = i * plan.slot_bytes as usize;
                    gather_slice(vol, &geo, m, &mut st[off..off + plan.slot_bytes as usize]);
                }
            }
            let staged = |m: usize| uploads.iter().position(|&u| u == m).map(|i| i as u64 * plan.slot_bytes);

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
                for m in 0..depth.min(3) {
                    if let Some(off) = staged(m) {
                        copy(dev, cmd, &staging[h], off, &ring, slot(m) as u64 * plan.slot_bytes, plan.slot_bytes);
                    }
                }
                stamp(&mut q);
                marks[h].push(("upload", None));
                step_barrier(dev, cmd);
                if p.shading && cells > 0 {
                    stamp(&mut q);
                    let s = push([-1, slot(0), slot(1), 0], [0, 0, 0, 0]);
                    sp.gradient.dispatch_push(cmd, groups, &s);
                    stamp(&mut q);
                    marks[h].push(("gradient", Some(0)));
                    step_barrier(dev, cmd);
                }
            }
            for k in first..last {
                if let Some(off) = staged(k + 3) {
                    stamp(&mut q);
                    copy(dev, cmd, &staging[h], off, &ring, slot(k + 3) as u64 * plan.slot_bytes, plan.slot_bytes);
                    stamp(&mut q);
                    marks[h].push(("upload", Some(k)));
                    step_barrier(dev, cmd);
                }
                if p.shading || p.oversample > 1 {
                    stamp(&mut q);
                    if p.shading {
                        let next = if k + 2 < depth { slot(k + 2) } else { -1 };
                        let s = push([slot(k), slot(k + 1), next, 0], [(k + 1) as i32, ((k + 1) % 2) as i32, 0, 0]);
                        sp.gradient.dispatch_push(cmd, groups, &s);
                    }
                    if p.oversample > 1 {
                        let s = push([-1, slot(k), slot(k + 1), 0], [k as i32, 0, 0, 0]);
                        sp.interpolate.dispatch_push(cmd, groups, &s);
                    }
                    stamp(&mut q);
                    marks[h].push(("interpolate", Some(k)));
                    step_barrier(dev, cmd);
                }
                stamp(&mut q);
                let s = push([-1, slot(k), slot(k + 1), 0], [k as i32, 0, (k % 2) as i32, 0]);
                sp.composite.dispatch_push(cmd, groups, &s);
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
            sp.commands[h].submit().map_err(gpu)?;
        }
        for h in [batches % 2, (batches + 1) % 2] {
            sp.commands[h].wait().map_err(gpu)?;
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
