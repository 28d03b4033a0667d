//! The paper's slice pipeline (Lee and Newman, section 3.1), for
//! `--gpu-mode slices` and for volumes that exceed the memory budget: the
//! volume is streamed slice by slice through a ring of slice buffers.
//!
//! Axis views (SPEC 3): slices are image planes; per cell one dispatch
//! writes the gradients of the next lattice slice, one the N - 1
//! intermediate slices, and one classifies, corrects, shades and
//! composites into the accumulation buffer. With the exact tables (an
//! integer volume, `--gpu-tables on`) one dispatch composites a whole
//! batch of cells (`glsl/composite_tables.comp`), reading the same device
//! tables as the fused path: each sample is classified from the cell's two
//! stored face values, so there are no intermediate slices, and the face
//! gradients come from the ring's slices for the shaded cells only.
//!
//! Oblique views (SPEC 7, the shear-image order): slices are the lattice
//! planes `a = m` in their own (u, v) order, uploaded in view order; per
//! slice one dispatch writes the lattice gradients of the plane (where
//! shading) and one resamples the plane onto the rays of the region (the
//! bilinear value at each ray's float64 crossing, whether the crossing lies
//! on the slice, the taps' value range, the bilinear gradient); per cell
//! one dispatch interpolates the N - 1 intermediates between two resampled
//! slices and one classifies, corrects with the view's `L`, shades along
//! the view direction and composites.
//!
//! Per-ray views (SPEC 10–12: perspective, cuts, projection modes): as
//! oblique views, but each slice is resampled through every ray's own
//! crossing from its plan (computed once a frame on the device), in one
//! sweep of the planes per direction the region's rays cross them in
//! (`rays.rs`).
//!
//! A cell range (a slab of sort-last rendering: `RenderParams::cells`)
//! streams only its cells' slices and, where shading, the slice beside
//! each end that the end faces' gradients read; an oblique slab's volume
//! holds only those planes of the lattice (`RenderParams::slab`), gathered
//! by local plane.
//!
//! Cells are recorded in batches of B (submission overhead would dominate
//! one submit per cell on a fast GPU). Each batch is two submissions: the
//! uploads of its new slices (on the transfer queue where the device has
//! one, else on the compute queue) and its cells (compute queue), ordered
//! by two timeline semaphores: the cells of batch b wait for "batch b
//! uploaded", and the uploads of batch b wait for "batch b - 2 computed",
//! the last reader of the ring slots they overwrite. The ring holds 2B + 3
//! slices (the paper's three in use plus one being filled, per cell of two
//! batches; one more where a batch reads the slice before its first cell),
//! so the uploads of the next batch overlap the current batch's
//! compute. Staging and command buffers are double-buffered, so the host
//! gathers batch b + 1's slices while the GPU runs batch b. Timestamps
//! surround every stage of every cell (of every batch, for the batched
//! composite).

mod plan;
mod rays;
mod steps;

use plan::Plan;
use steps::{
    AxisCells, AxisSteps, Marks, ObliqueSteps, Recorder, Steps, BOTTOM, COMPOSITE, COMPOSITE_TABLES, GRADIENT,
    INTERPOLATE, OBLIQUE_COMPOSITE, OBLIQUE_GRADIENT, OBLIQUE_INTERPOLATE, OBLIQUE_RESAMPLE,
};

use super::backend::{Streams, VulkanBackend};
use super::command::Timeline;
use super::device::IdleOnDrop;
use super::memory::Buffer;
use super::pipeline::Shader;
use super::query::Timestamps;
use super::tables::{table_bytes, GpuTables};
use super::{frame, GpuError};
use crate::profile::{Event, Profile};
use crate::render::{Frame, LatticePart, Region, RenderError, RenderParams, Setup, Stats};
use crate::tf::TransferFunction;
use crate::volume::Volume;
use ash::vk;
use gpu_allocator::MemoryLocation;
use std::time::Instant;

/// Most cells recorded per command buffer.
const MAX_BATCH: usize = 32;
/// Timestamps per batch: up to 8 per cell (four stages) and a few for the
/// clear, a per-ray view's plans, the prologue, a projection mode's
/// resolve and the readback.
const QUERIES: u32 = (8 * MAX_BATCH + 16) as u32;

/// Records a copy of `size` bytes.
fn copy(d: &ash::Device, cmd: vk::CommandBuffer, src: &Buffer, src_off: u64, dst: &Buffer, dst_off: u64, size: u64) {
    let region = [vk::BufferCopy { src_offset: src_off, dst_offset: dst_off, size }];
    // SAFETY: recording a copy between two live buffers, within their sizes.
    unsafe { d.cmd_copy_buffer(cmd, src.raw, dst.raw, &region) };
}

impl VulkanBackend {
    /// Renders with the slice pipeline (see the module docs).
    ///
    /// `part` is an oblique or per-ray view's part of the lattice
    /// ([`RenderParams::oblique_part`], [`RenderParams::rays_part`],
    /// checked by the caller); a per-ray
    /// view's `p` has shading and early termination off for the
    /// projection modes ([`super::backend::ray_effective`]).
    pub(super) fn render_slices(
        &mut self,
        vol: &Volume,
        tf: &TransferFunction,
        p: &RenderParams,
        (setup, part): (&Setup, Option<LatticePart>),
        region: Region,
        start: Instant,
    ) -> Result<Frame, RenderError> {
        let gpu = RenderError::from;
        let oblique_part =
            || part.ok_or_else(|| RenderError::Params("an oblique or per-ray view without its lattice part".into()));
        let (full_w, full_h) = setup.image_size();
        // An axis view of an integer volume: the exact tables (unless
        // turned off, or a memory budget leaves no room for them even at
        // one cell a batch), built once and kept on the device as for fused.
        let mut tables = matches!(setup, Setup::Axis(_)) && self.use_tables && vol.integer_range().is_some();
        if let (true, Some(budget)) = (tables, self.budget) {
            let with = Plan::new(vol, setup, region, p, Some(table_bytes(vol, p.oversample)));
            if with.bytes(1, tf) > budget {
                tables = false;
                self.exact = None;
            }
        }
        let tables = tables && GpuTables::get(&mut self.exact, &self.device, vol, tf, p).map_err(gpu)?;
        let plan = Plan::new(vol, setup, region, p, tables.then(|| table_bytes(vol, p.oversample)));
        let mut batch = MAX_BATCH.min(plan.most_cells().max(1));
        if let Some(budget) = self.budget {
            while batch > 1 && plan.bytes(batch, tf) > budget {
                batch /= 2;
            }
            let need = plan.bytes(batch, tf);
            if need > budget {
                return Err(RenderError::Params(format!(
                    "--gpu-memory {} MiB is too small even for the slice pipeline: it needs {:.2} MiB \
                     ({} ring slices of {:.2} MiB, the image's buffers, staging)",
                    budget >> 20,
                    need as f64 / 1048576.0,
                    plan.ring(batch),
                    plan.slot_bytes as f64 / 1048576.0
                )));
            }
        }
        // The slice path never needs the whole volume resident.
        self.resident = None;
        self.gradients = None;
        let d = self.device.clone();
        let dev = &d.raw;
        let px = plan.px;
        let ring_n = plan.ring(batch);
        let upload_family = d.transfer.map(|t| t.family).unwrap_or(d.family);
        let both = [d.family, upload_family];
        let usage_dev = vk::BufferUsageFlags::STORAGE_BUFFER
            | vk::BufferUsageFlags::TRANSFER_DST
            | vk::BufferUsageFlags::TRANSFER_SRC;
        let words = (plan.slot_bytes / 4) as i32;
        let params_bytes = match setup {
            Setup::Axis(geo) => frame::params(vol, tf, p, geo, region, [words, 0, 0, 0]),
            Setup::Oblique(o) => frame::oblique_params(vol, tf, p, o, oblique_part()?, region, words),
            Setup::Rays(r) => frame::oblique_params(vol, tf, p, &r.o, oblique_part()?, region, words),
        };
        // A projection mode's accumulation holds its reduction (all zero to
        // begin with) and then its pixels, alpha a; composite: (I, T).
        let reduces = matches!(setup, Setup::Rays(r) if r.blend != crate::render::Blend::Composite);
        let mut params = Buffer::new(
            &d,
            "params",
            params_bytes.len() as u64,
            vk::BufferUsageFlags::UNIFORM_BUFFER,
            MemoryLocation::CpuToGpu,
        )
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
        let inter_bytes = if tables { 16 } else { (p.oversample.max(2) as u64 - 1) * px * 4 };
        let inter =
            Buffer::new(&d, "intermediate slices", inter_bytes, usage_dev, MemoryLocation::GpuOnly).map_err(gpu)?;
        let accum = Buffer::new(&d, "accumulation", px * 16, usage_dev, MemoryLocation::GpuOnly).map_err(gpu)?;
        let mut init =
            Buffer::new(&d, "accumulation init", px * 16, vk::BufferUsageFlags::TRANSFER_SRC, MemoryLocation::CpuToGpu)
                .map_err(gpu)?;
        let first = if reduces { [0.0; 4] } else { [0.0, 0.0, 0.0, 1.0] };
        let init_bytes: Vec<u8> = frame::words_f32(&vec![first; px as usize]).collect();
        init.write(&init_bytes).map_err(gpu)?;
        let mut readback =
            Buffer::new(&d, "readback", px * 16, vk::BufferUsageFlags::TRANSFER_DST, MemoryLocation::GpuToCpu)
                .map_err(gpu)?;
        let staging_bytes = plan.staged(batch) as u64 * plan.slot_bytes;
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
        // Axis views: every dispatch in the work-group shape chosen for the
        // view (specialization constants 8 and 9); oblique: 8 × 8.
        let shape = self.workgroup_for(setup, true);
        let exact = if tables { self.exact.as_ref() } else { None };
        let plain = frame::shaped(&[], shape);
        let (composite, composite_key) = match exact {
            Some(t) => (&COMPOSITE_TABLES, frame::shaped(&[key.as_slice(), &t.flags].concat(), shape)),
            None => (&COMPOSITE, frame::shaped(&key, shape)),
        };
        let shaders: Vec<(&Shader, Vec<u32>)> = match setup {
            // The batched composite needs no per-cell stages.
            Setup::Axis(_) if exact.is_some() => vec![(composite, composite_key.clone())],
            Setup::Axis(_) => {
                vec![(&GRADIENT, plain.clone()), (&INTERPOLATE, plain.clone()), (composite, composite_key.clone())]
            }
            Setup::Rays(r) => rays::ray_shaders(r, p),
            Setup::Oblique(_) => vec![
                (&OBLIQUE_GRADIENT, vec![]),
                (&OBLIQUE_RESAMPLE, vec![]),
                (&OBLIQUE_INTERPOLATE, vec![]),
                (&OBLIQUE_COMPOSITE, key.to_vec()),
            ],
        };
        for (shader, spec) in shaders {
            self.pipelines.ensure(&d, shader, &spec).map_err(gpu)?;
        }
        if self.streams.is_none() {
            self.streams = Some(Streams::new(&d, QUERIES).map_err(gpu)?);
        }
        let sp = self.streams.as_mut().ok_or_else(|| gpu(GpuError::Other("no command streams".into())))?;
        let pl = &self.pipelines;
        let groups = [region.width.div_ceil(8) as u32, region.height.div_ceil(8) as u32, 1];
        let axis_groups = frame::groups(region, shape);
        // The view's own buffers; they live until the frame is read back.
        let mut view_buffers: Vec<Buffer> = vec![];
        // One set of steps per sweep (one but for a per-ray view whose
        // rays cross the planes both ways).
        let sweeps: Vec<Box<dyn Steps + '_>> = match setup {
            Setup::Axis(geo) => {
                let grad_bytes = if p.shading && exact.is_none() { 2 * px * 16 } else { 16 };
                let grad = Buffer::new(&d, "gradients", grad_bytes, usage_dev, MemoryLocation::GpuOnly).map_err(gpu)?;
                let composite = pl.get(composite, &composite_key).map_err(gpu)?;
                let cells = match exact {
                    Some(t) => {
                        composite.bind(&[&params, &ring, &accum, &t.qtab, &t.runs, &t.pairs, &t.cells]);
                        AxisCells::Batched { tables: t.push, ring: ring_n }
                    }
                    None => {
                        let gradient = pl.get(&GRADIENT, &plain).map_err(gpu)?;
                        let interpolate = pl.get(&INTERPOLATE, &plain).map_err(gpu)?;
                        gradient.bind(&[&params, &ring, &grad]);
                        interpolate.bind(&[&params, &ring, &inter]);
                        composite.bind(&[&params, &ring, &inter, &grad, &accum, &tf_buf]);
                        AxisCells::PerCell { gradient, interpolate }
                    }
                };
                let s = AxisSteps { geo: *geo, p, groups: axis_groups, cells, composite };
                view_buffers.push(grad);
                vec![Box::new(s)]
            }
            Setup::Rays(r) => {
                let shared = rays::Shared { params: &params, ring: &ring, inter: &inter, accum: &accum, tf: &tf_buf };
                let plane0 = oblique_part()?.0;
                rays::ray_steps(&d, pl, (r, p, plane0), &plan, region, shared, &mut view_buffers).map_err(gpu)?
            }
            Setup::Oblique(o) => {
                let (nu, nv) = o.plane_dims();
                let lgrad_bytes = if p.shading { (nu * nv) as u64 * 16 } else { 16 };
                let lgrad = Buffer::new(&d, "lattice gradients", lgrad_bytes, usage_dev, MemoryLocation::GpuOnly)
                    .map_err(gpu)?;
                let resampled = Buffer::new(&d, "resampled slices", 2 * px * 32, usage_dev, MemoryLocation::GpuOnly)
                    .map_err(gpu)?;
                let bases = frame::storage_buffer(&d, "bases", &frame::oblique_bases(o)).map_err(gpu)?;
                let s = ObliqueSteps {
                    o,
                    p,
                    plane0: oblique_part()?.0,
                    sweep: plan.sweeps[0],
                    groups,
                    plane_groups: [nu.div_ceil(8) as u32, nv.div_ceil(8) as u32, 1],
                    gradient: pl.get(&OBLIQUE_GRADIENT, &[]).map_err(gpu)?,
                    resample: pl.get(&OBLIQUE_RESAMPLE, &[]).map_err(gpu)?,
                    interpolate: pl.get(&OBLIQUE_INTERPOLATE, &[]).map_err(gpu)?,
                    composite: pl.get(&OBLIQUE_COMPOSITE, &key).map_err(gpu)?,
                    rays: None,
                };
                s.gradient.bind(&[&params, &ring, &lgrad]);
                s.resample.bind(&[&params, &ring, &lgrad, &bases, &resampled]);
                s.interpolate.bind(&[&params, &resampled, &inter]);
                s.composite.bind(&[&params, &resampled, &inter, &accum, &tf_buf]);
                view_buffers.extend([lgrad, resampled, bases]);
                vec![Box::new(s)]
            }
        };
        // From here on an early return (a `?` in the batch loop) must not
        // free the frame's buffers and semaphores while submitted work may
        // still use them: this guard, declared last, drops first and waits
        // for the device to go idle.
        let _idle = IdleOnDrop(&d);

        let mut events: Vec<Event> = vec![];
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
        // Every batch: its sweep and its cells [first, last); a frame with
        // no cell at all still has one (the clear and the readback).
        let mut list: Vec<(usize, usize, usize)> = vec![];
        for (si, sw) in plan.sweeps.iter().enumerate() {
            let mut first = sw.cells.0;
            while first < sw.cells.1 {
                let last = (first + batch).min(sw.cells.1);
                list.push((si, first, last));
                first = last;
            }
        }
        if list.is_empty() {
            list.push((0, plan.sweeps[0].cells.0, plan.sweeps[0].cells.0));
        }
        let batches = list.len();
        for (b, &(si, first, last)) in list.iter().enumerate() {
            let h = b % 2;
            let (steps, sw) = (&sweeps[si], plan.sweeps[si]);
            let ((c0, c1), (s0, s1)) = (sw.cells, sw.streamed);
            // A sweep's first batch: the ring starts afresh.
            let opens = b == 0 || list[b - 1].0 != si;
            // Slices by their place in the sweep's streamed range.
            let slot = |m: usize| ((m - s0) % ring_n) as i32;
            // The slices this batch brings: the first three (and a slab's
            // ghost before them) and one per cell.
            let lo = if opens { s0 } else { first + 3 };
            let uploads: Vec<usize> = (lo..(last + 3).min(s1)).collect();

            // Uploads: staging half h is free once batch b - 2's uploads ran.
            sp.uploads[h].wait().map_err(gpu)?;
            if let Some(uts) = &sp.upload_timestamps {
                collect(&uts[h], &mut upload_marks[h], &mut events, &mut t0).map_err(gpu)?;
            }
            {
                let st = staging[h].mapped().map_err(gpu)?;
                for (i, &m) in uploads.iter().enumerate() {
                    let off = i * plan.slot_bytes as usize;
                    steps.gather(vol, m, &mut st[off..off + plan.slot_bytes as usize]);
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
                    u.write(ucmd, uq, BOTTOM);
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
                    u.write(ucmd, uq + 1, BOTTOM);
                    uq += 2;
                    upload_marks[h].push(("upload", Some(m)));
                }
            }
            // The slots these slices overwrite were last read by batch b - 2;
            // a sweep's first batch overwrites any, so it waits for all
            // batches before it (timeline value: batches computed).
            let done = if opens { b } else { b.saturating_sub(1) };
            let waits: Vec<_> =
                if done > 0 { vec![(computed.raw, done as u64, vk::PipelineStageFlags::TRANSFER)] } else { vec![] };
            up.submit_sync(&waits, &[(uploaded.raw, (b + 1) as u64)]).map_err(gpu)?;

            // Cells: compute command buffer h is free once batch b - 2 ran.
            sp.commands[h].wait().map_err(gpu)?;
            collect(&sp.timestamps[h], &mut marks[h], &mut events, &mut t0).map_err(gpu)?;
            let cmds = &mut sp.commands[h];
            cmds.begin().map_err(gpu)?;
            let cmd = cmds.cmd;
            let ts = &sp.timestamps[h];
            ts.reset(cmd);
            let mut rec = Recorder { dev, cmd, ts, q: 0, marks: &mut marks[h] };
            if b == 0 {
                rec.stage("clear", None, |cmd| copy(dev, cmd, &init, 0, &accum, 0, px * 16));
                steps.start(&mut rec);
            }
            if opens && c0 < c1 {
                steps.prologue(&mut rec, c0, &slot);
            }
            steps.cells(&mut rec, (first, last), &slot);
            if b + 1 == batches {
                steps.finish(&mut rec);
                rec.ts.write(cmd, rec.q, BOTTOM);
                copy(dev, cmd, &accum, 0, &readback, 0, px * 16);
                rec.ts.write(cmd, rec.q + 1, BOTTOM);
                rec.marks.push(("readback", None));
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
        drop(view_buffers);
        self.check_messages().map_err(gpu)?;
        events.sort_by(|a, b| a.start_ns.total_cmp(&b.start_ns));
        let image = frame::decode(readback.mapped().map_err(gpu)?, region.width, region.height, !reduces);
        let seconds = start.elapsed().as_secs_f64();
        let (c0, c1) = p.cell_range(setup.cells());
        let samples = (c1 - c0) as u64 * p.oversample as u64 * px;
        let stats = Stats { seconds, samples, cells_skipped: 0, setup_seconds: 0.0 };
        let profile = Profile { device: d.info.name.clone(), wall_s: seconds, events };
        Ok(Frame { image, region, full_width: full_w, full_height: full_h, stats, profile: Some(profile) })
    }
}
