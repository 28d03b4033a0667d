//! The slice pipeline's recorded stages: one dispatch per stage of a cell
//! (gradients, intermediates, composite; the oblique and per-ray
//! resample), each between GPU timestamps, for axis, oblique and per-ray
//! views alike (a per-ray view adds its plans and a projection mode's
//! resolve, once a frame).

use crate::gpu::backend::{STORAGE, UNIFORM};
use crate::gpu::pipeline::{Compute, Shader};
use crate::gpu::query::Timestamps;
use crate::gpu::{frame, shaders};
use crate::render::{Oblique, RenderParams, ViewGeometry};
use crate::volume::Volume;
use ash::vk;

use super::plan::{gather, Sweep};

/// Push-constant bytes (two ivec4).
const PUSH: u32 = 32;

/// Push-constant bytes of the exact-table composite (three ivec4: the
/// ring, the batch's cells, the tables' range).
const PUSH_TABLES: u32 = 48;

/// `glsl/gradient.comp`: parameters, ring, gradient slots.
pub(super) const GRADIENT: Shader =
    Shader { name: "gradient", spirv: shaders::GRADIENT, kinds: &[UNIFORM, STORAGE, STORAGE], push: PUSH };

/// `glsl/interpolate.comp`: parameters, ring, intermediates.
pub(super) const INTERPOLATE: Shader =
    Shader { name: "interpolate", spirv: shaders::INTERPOLATE, kinds: &[UNIFORM, STORAGE, STORAGE], push: PUSH };

/// `glsl/composite.comp`: parameters, ring, intermediates, gradients,
/// accumulation, TF.
pub(super) const COMPOSITE: Shader = Shader {
    name: "composite",
    spirv: shaders::COMPOSITE,
    kinds: &[UNIFORM, STORAGE, STORAGE, STORAGE, STORAGE, STORAGE],
    push: PUSH,
};

/// `glsl/composite_tables.comp`: parameters, ring, accumulation, q-table,
/// transparent runs, CTF pair factors, pre-composited cells.
pub(super) const COMPOSITE_TABLES: Shader = Shader {
    name: "composite_tables",
    spirv: shaders::COMPOSITE_TABLES,
    kinds: &[UNIFORM, STORAGE, STORAGE, STORAGE, STORAGE, STORAGE, STORAGE],
    push: PUSH_TABLES,
};

/// `glsl/oblique_gradient.comp`: parameters, ring, lattice gradients.
pub(super) const OBLIQUE_GRADIENT: Shader = Shader {
    name: "oblique_gradient",
    spirv: shaders::OBLIQUE_GRADIENT,
    kinds: &[UNIFORM, STORAGE, STORAGE],
    push: PUSH,
};

/// `glsl/oblique_resample.comp`: parameters, ring, lattice gradients,
/// per-slice bases, resampled slices.
pub(super) const OBLIQUE_RESAMPLE: Shader = Shader {
    name: "oblique_resample",
    spirv: shaders::OBLIQUE_RESAMPLE,
    kinds: &[UNIFORM, STORAGE, STORAGE, STORAGE, STORAGE],
    push: PUSH,
};

/// `glsl/oblique_interpolate.comp`: parameters, resampled slices,
/// intermediates.
pub(super) const OBLIQUE_INTERPOLATE: Shader = Shader {
    name: "oblique_interpolate",
    spirv: shaders::OBLIQUE_INTERPOLATE,
    kinds: &[UNIFORM, STORAGE, STORAGE],
    push: PUSH,
};

/// `glsl/oblique_composite.comp`: parameters, resampled slices,
/// intermediates, accumulation, TF.
pub(super) const OBLIQUE_COMPOSITE: Shader = Shader {
    name: "oblique_composite",
    spirv: shaders::OBLIQUE_COMPOSITE,
    kinds: &[UNIFORM, STORAGE, STORAGE, STORAGE, STORAGE],
    push: PUSH,
};

/// `glsl/rays_plan.comp`: parameters, ray set-up, plans.
pub(super) const RAYS_PLAN: Shader =
    Shader { name: "rays_plan", spirv: shaders::RAYS_PLAN, kinds: &[UNIFORM, UNIFORM, STORAGE], push: 0 };

/// `glsl/rays_resample.comp`: parameters, ring, lattice gradients, plans,
/// resampled slices.
pub(super) const RAYS_RESAMPLE: Shader = Shader {
    name: "rays_resample",
    spirv: shaders::RAYS_RESAMPLE,
    kinds: &[UNIFORM, STORAGE, STORAGE, STORAGE, STORAGE],
    push: PUSH,
};

/// `glsl/rays_composite.comp`: parameters, resampled slices,
/// intermediates, accumulation, TF, plans.
pub(super) const RAYS_COMPOSITE: Shader = Shader {
    name: "rays_composite",
    spirv: shaders::RAYS_COMPOSITE,
    kinds: &[UNIFORM, STORAGE, STORAGE, STORAGE, STORAGE, STORAGE],
    push: PUSH,
};

/// `glsl/rays_resolve.comp`: parameters, accumulation, TF.
pub(super) const RAYS_RESOLVE: Shader =
    Shader { name: "rays_resolve", spirv: shaders::RAYS_RESOLVE, kinds: &[UNIFORM, STORAGE, STORAGE], push: 0 };

/// Push constants: ring slots (k - 1, k, k + 1, -) and (index, out slot, gradient slot of k, -).
pub(super) fn push(slots: [i32; 4], cell: [i32; 4]) -> Vec<u8> {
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

/// Stage names and their cell (or slice) index, in timestamp order.
pub(super) type Marks = Vec<(&'static str, Option<usize>)>;

pub(super) const BOTTOM: vk::PipelineStageFlags = vk::PipelineStageFlags::BOTTOM_OF_PIPE;

/// Records stages into one compute command buffer, each between two
/// timestamps and followed by a barrier.
pub(super) struct Recorder<'a> {
    pub(super) dev: &'a ash::Device,
    pub(super) cmd: vk::CommandBuffer,
    pub(super) ts: &'a Timestamps,
    pub(super) q: u32,
    pub(super) marks: &'a mut Marks,
}

impl Recorder<'_> {
    /// Records `f` as stage `stage` of cell (or slice) `cell`.
    pub(super) fn stage(&mut self, stage: &'static str, cell: Option<usize>, f: impl FnOnce(vk::CommandBuffer)) {
        self.ts.write(self.cmd, self.q, BOTTOM);
        f(self.cmd);
        self.ts.write(self.cmd, self.q + 1, BOTTOM);
        self.q += 2;
        self.marks.push((stage, cell));
        step_barrier(self.dev, self.cmd);
    }
}

/// What an axis and an oblique frame do differently in the slice
/// pipeline: which voxels a slice holds and what is dispatched.
pub(super) trait Steps {
    /// Writes view-order slice `k` into `out` (one ring slot's bytes).
    fn gather(&self, vol: &Volume, k: usize, out: &mut [u8]);
    /// Records what precedes the first cell, `c0` (after the clear).
    fn prologue(&self, rec: &mut Recorder<'_>, c0: usize, slot: &dyn Fn(usize) -> i32);
    /// Records cell `k`.
    fn cell(&self, rec: &mut Recorder<'_>, k: usize, slot: &dyn Fn(usize) -> i32);
    /// Records the cells `[first, last)` of a batch (whose slices the ring
    /// holds): by default one cell after another.
    fn cells(&self, rec: &mut Recorder<'_>, cells: (usize, usize), slot: &dyn Fn(usize) -> i32) {
        cell_by_cell(self, rec, cells, slot);
    }
    /// Records what precedes every sweep (the frame's first batch, after
    /// the clear).
    fn start(&self, _rec: &mut Recorder<'_>) {}
    /// Records what follows the last cell of every sweep (before the
    /// read-back).
    fn finish(&self, _rec: &mut Recorder<'_>) {}
}

/// The cells `[first, last)` one after another.
fn cell_by_cell<S: Steps + ?Sized>(
    steps: &S,
    rec: &mut Recorder<'_>,
    (first, last): (usize, usize),
    slot: &dyn Fn(usize) -> i32,
) {
    for k in first..last {
        steps.cell(rec, k, slot);
    }
}

/// How an axis view's cells are composited.
pub(super) enum AxisCells<'a> {
    /// The paper's three dispatches a cell: the next slice's gradients,
    /// the intermediate slices, the composite (`glsl/composite.comp`).
    PerCell { gradient: &'a Compute, interpolate: &'a Compute },
    /// One dispatch a batch with the exact tables
    /// (`glsl/composite_tables.comp`): their push constants (lowest value,
    /// span) and the ring's slots.
    Batched { tables: [i32; 4], ring: usize },
}

/// SPEC 3: slices are image planes.
pub(super) struct AxisSteps<'a> {
    pub(super) geo: ViewGeometry,
    pub(super) p: &'a RenderParams,
    pub(super) groups: [u32; 3],
    pub(super) cells: AxisCells<'a>,
    pub(super) composite: &'a Compute,
}

impl Steps for AxisSteps<'_> {
    fn gather(&self, vol: &Volume, k: usize, out: &mut [u8]) {
        let (w, h, geo) = (self.geo.col.len, self.geo.row.len, &self.geo);
        gather(vol, (0..h).flat_map(|r| (0..w).map(move |c| geo.voxel(c, r, k))), out);
    }

    fn prologue(&self, rec: &mut Recorder<'_>, c0: usize, slot: &dyn Fn(usize) -> i32) {
        // The batched composite takes its own entry gradients.
        let AxisCells::PerCell { gradient, .. } = self.cells else { return };
        if self.p.shading && self.geo.depth.len > 1 {
            // A slab's first face has a slice before it (its ghost).
            let prev = if c0 > 0 { slot(c0 - 1) } else { -1 };
            let s = push([prev, slot(c0), slot(c0 + 1), 0], [c0 as i32, (c0 % 2) as i32, 0, 0]);
            rec.stage("gradient", Some(c0), |cmd| gradient.dispatch_push(cmd, self.groups, &s));
        }
    }

    fn cell(&self, rec: &mut Recorder<'_>, k: usize, slot: &dyn Fn(usize) -> i32) {
        let AxisCells::PerCell { gradient, interpolate } = self.cells else {
            return self.cells(rec, (k, k + 1), slot);
        };
        let (p, depth) = (self.p, self.geo.depth.len);
        let intermediates = p.oversample > 1;
        if p.shading || intermediates {
            rec.stage("interpolate", Some(k), |cmd| {
                if p.shading {
                    let next = if k + 2 < depth { slot(k + 2) } else { -1 };
                    let s = push([slot(k), slot(k + 1), next, 0], [(k + 1) as i32, ((k + 1) % 2) as i32, 0, 0]);
                    gradient.dispatch_push(cmd, self.groups, &s);
                }
                if intermediates {
                    let s = push([-1, slot(k), slot(k + 1), 0], [k as i32, 0, 0, 0]);
                    interpolate.dispatch_push(cmd, self.groups, &s);
                }
            });
        }
        let s = push([-1, slot(k), slot(k + 1), 0], [k as i32, 0, (k % 2) as i32, 0]);
        rec.stage("composite", Some(k), |cmd| self.composite.dispatch_push(cmd, self.groups, &s));
    }

    fn cells(&self, rec: &mut Recorder<'_>, (first, last): (usize, usize), slot: &dyn Fn(usize) -> i32) {
        let AxisCells::Batched { tables, ring } = self.cells else {
            return cell_by_cell(self, rec, (first, last), slot);
        };
        if first == last {
            return;
        }
        let mut s = push([slot(first), ring as i32, 0, 0], [first as i32, last as i32, 0, 0]);
        s.extend(frame::words_i32(&[tables]));
        rec.stage("composite", Some(first), |cmd| self.composite.dispatch_push(cmd, self.groups, &s));
    }
}

/// SPEC 7 (and SPEC 10–12): slices are lattice planes, resampled onto the
/// rays.
pub(super) struct ObliqueSteps<'a> {
    pub(super) o: &'a Oblique,
    pub(super) p: &'a RenderParams,
    /// The lattice plane that is the volume's first (a slab's; else 0).
    pub(super) plane0: usize,
    /// The order the planes stream in (the view's; a per-ray sweep's),
    /// pushed to the shaders as the sweep's plane step (cell.w, ±1).
    pub(super) sweep: Sweep,
    /// Work groups over the region's rays and over a lattice plane.
    pub(super) groups: [u32; 3],
    pub(super) plane_groups: [u32; 3],
    pub(super) gradient: &'a Compute,
    pub(super) resample: &'a Compute,
    pub(super) interpolate: &'a Compute,
    pub(super) composite: &'a Compute,
    /// A per-ray view's frame stages.
    pub(super) rays: Option<RayStages<'a>>,
}

/// A per-ray view's stages outside the cells: the plans of the region's
/// rays before the first sweep, a projection mode's resolve after the
/// last.
pub(super) struct RayStages<'a> {
    pub(super) plan: &'a Compute,
    pub(super) resolve: Option<&'a Compute>,
}

impl ObliqueSteps<'_> {
    /// The sweep's plane step, +1 or -1.
    fn step(&self) -> i32 {
        if self.sweep.positive {
            1
        } else {
            -1
        }
    }

    /// Records the lattice gradients (where shading) and the resampling
    /// of view-order slice `k`.
    pub(super) fn slice(&self, rec: &mut Recorder<'_>, k: usize, slot: &dyn Fn(usize) -> i32) {
        let n = self.o.slices();
        if self.p.shading {
            // The lattice neighbours m - 1 and m + 1 of plane m, by view
            // order (the map is its own inverse).
            let m = self.sweep.plane(k, n);
            let view = |mm: usize| self.sweep.plane(mm, n);
            let prev = if m > 0 { slot(view(m - 1)) } else { -1 };
            let next = if m + 1 < n { slot(view(m + 1)) } else { -1 };
            let s = push([prev, slot(k), next, 0], [k as i32, 0, 0, 0]);
            rec.stage("gradient", Some(k), |cmd| self.gradient.dispatch_push(cmd, self.plane_groups, &s));
        }
        let s = push([-1, slot(k), -1, 0], [k as i32, (k % 2) as i32, 0, self.step()]);
        rec.stage("resample", Some(k), |cmd| self.resample.dispatch_push(cmd, self.groups, &s));
    }
}

impl Steps for ObliqueSteps<'_> {
    fn gather(&self, vol: &Volume, k: usize, out: &mut [u8]) {
        let o = self.o;
        // The volume's strides and plane (a slab's own).
        let [x, y, _] = vol.dims();
        let strides = [1, x, x * y];
        let (nu, nv) = o.plane_dims();
        let (su, sv) = (strides[o.plane_axes.0], strides[o.plane_axes.1]);
        let base = (self.sweep.plane(k, o.slices()) - self.plane0) * strides[o.axis];
        gather(vol, (0..nv).flat_map(|v| (0..nu).map(move |u| base + u * su + v * sv)), out);
    }

    fn prologue(&self, rec: &mut Recorder<'_>, c0: usize, slot: &dyn Fn(usize) -> i32) {
        if self.o.slices() > 1 {
            self.slice(rec, c0, slot);
        }
    }

    fn cell(&self, rec: &mut Recorder<'_>, k: usize, slot: &dyn Fn(usize) -> i32) {
        self.slice(rec, k + 1, slot);
        // Resampled slot of slice k, of slice k + 1.
        let s = push([-1, -1, -1, 0], [k as i32, (k % 2) as i32, ((k + 1) % 2) as i32, self.step()]);
        if self.p.oversample > 1 {
            rec.stage("interpolate", Some(k), |cmd| self.interpolate.dispatch_push(cmd, self.groups, &s));
        }
        rec.stage("composite", Some(k), |cmd| self.composite.dispatch_push(cmd, self.groups, &s));
    }

    fn start(&self, rec: &mut Recorder<'_>) {
        if let Some(r) = &self.rays {
            rec.stage("plan", None, |cmd| r.plan.dispatch(cmd, self.groups));
        }
    }

    fn finish(&self, rec: &mut Recorder<'_>) {
        if let Some(resolve) = self.rays.as_ref().and_then(|r| r.resolve) {
            rec.stage("resolve", None, |cmd| resolve.dispatch(cmd, self.groups));
        }
    }
}
