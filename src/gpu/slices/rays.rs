//! The slice pipeline for SPEC 10–12's per-ray views (perspective, crop
//! box and clip planes, projection modes): the lattice planes stream
//! through the ring as for an oblique view, but each slice is resampled
//! through every ray's own crossing.
//!
//! A perspective ray's crossings are affine in its cell index (a straight
//! line), not in the pixel, so the per-slice affine map of SPEC 7 becomes
//! a per-ray one: once a frame `glsl/rays_plan.comp` writes every ray's
//! plan (`RaySetup::plan` in float64: first plane, step, cells, first
//! crossing and step between crossings, kept interval, `L`, light) into a
//! buffer, and per slice `glsl/rays_resample.comp` maps the slice's
//! lattice plane to each ray's cell index by that plan. A ray crosses the
//! planes in the order of the sign of its own `r_a`; where a wide field of
//! view gives some rays of the region the other sign than the central
//! direction, a second sweep streams the planes in the other order for
//! those rays only (each ray belongs to one sweep; [`super::plan::ray_sweeps`]).
//! With the eye inside the volume a sweep starts at the first plane in
//! front of the eye. `glsl/rays_composite.comp` composites a cell of each
//! ray (removed samples transparent before the correction with the ray's
//! own `L`, shaded along the ray) or reduces its kept samples into the
//! ray's running maximum, minimum or sum and count; after the last sweep
//! `glsl/rays_resolve.comp` turns a projection mode's reductions into
//! pixels.

use super::plan::Plan;
use super::steps::{
    ObliqueSteps, RayStages, Steps, OBLIQUE_GRADIENT, OBLIQUE_INTERPOLATE, RAYS_COMPOSITE, RAYS_PLAN, RAYS_RESAMPLE,
    RAYS_RESOLVE,
};
use crate::gpu::device::Device;
use crate::gpu::memory::Buffer;
use crate::gpu::pipeline::{Pipelines, Shader};
use crate::gpu::{frame, GpuError};
use crate::render::{Blend, RaySetup, Region, RenderParams};
use ash::vk;
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

/// The pipelines a per-ray frame dispatches, each with its specialization
/// constants.
pub(super) fn ray_shaders(r: &RaySetup, p: &RenderParams) -> Vec<(&'static Shader, Vec<u32>)> {
    let key = frame::ray_spec_constants(p, r);
    let mut out = vec![
        (&RAYS_PLAN, vec![]),
        (&OBLIQUE_GRADIENT, vec![]),
        (&RAYS_RESAMPLE, vec![]),
        (&OBLIQUE_INTERPOLATE, vec![]),
        (&RAYS_COMPOSITE, key.to_vec()),
    ];
    if r.blend != Blend::Composite {
        out.push((&RAYS_RESOLVE, key.to_vec()));
    }
    out
}

/// The buffers every stage of a slice-pipeline frame shares.
pub(super) struct Shared<'b> {
    pub(super) params: &'b Buffer,
    pub(super) ring: &'b Buffer,
    pub(super) inter: &'b Buffer,
    pub(super) accum: &'b Buffer,
    pub(super) tf: &'b Buffer,
}

/// The steps of each sweep of `plan` (the pipelines of [`ray_shaders`]
/// built; `plane0`: the lattice plane that is the volume's first, a
/// slab's or 0); the frame's own buffers (lattice gradients, resampled slices,
/// plans, the ray set-up) go to `keep`, which must outlive the frame's
/// work.
pub(super) fn ray_steps<'a>(
    d: &Arc<Device>,
    pl: &'a Pipelines,
    (r, p, plane0): (&'a RaySetup, &'a RenderParams, usize),
    plan: &Plan,
    region: Region,
    shared: Shared<'_>,
    keep: &mut Vec<Buffer>,
) -> Result<Vec<Box<dyn Steps + 'a>>, GpuError> {
    let o = &r.o;
    let usage = vk::BufferUsageFlags::STORAGE_BUFFER;
    let px = plan.px;
    let (nu, nv) = o.plane_dims();
    let lgrad_bytes = if p.shading { (nu * nv) as u64 * 16 } else { 16 };
    let lgrad = Buffer::new(d, "lattice gradients", lgrad_bytes, usage, MemoryLocation::GpuOnly)?;
    let resampled = Buffer::new(d, "resampled slices", 2 * px * 32, usage, MemoryLocation::GpuOnly)?;
    let plans = Buffer::new(d, "ray plans", px * 96, usage, MemoryLocation::GpuOnly)?;
    let rays = frame::uniform_buffer(d, "ray params", &frame::ray_params(r))?;
    let key = &frame::ray_spec_constants(p, r);
    let get = |s: &Shader, k: &[u32]| pl.get(s, k);
    let plan_pipe = get(&RAYS_PLAN, &[])?;
    let gradient = get(&OBLIQUE_GRADIENT, &[])?;
    let resample = get(&RAYS_RESAMPLE, &[])?;
    let interpolate = get(&OBLIQUE_INTERPOLATE, &[])?;
    let composite = get(&RAYS_COMPOSITE, key)?;
    let resolve = if r.blend == Blend::Composite { None } else { Some(get(&RAYS_RESOLVE, key)?) };
    let Shared { params, ring, inter, accum, tf } = shared;
    plan_pipe.bind(&[params, &rays, &plans]);
    gradient.bind(&[params, ring, &lgrad]);
    resample.bind(&[params, ring, &lgrad, &plans, &resampled]);
    interpolate.bind(&[params, &resampled, inter]);
    composite.bind(&[params, &resampled, inter, accum, tf, &plans]);
    if let Some(res) = resolve {
        res.bind(&[params, accum, tf]);
    }
    keep.extend([lgrad, resampled, plans, rays]);
    let groups = [region.width.div_ceil(8) as u32, region.height.div_ceil(8) as u32, 1];
    Ok(plan
        .sweeps
        .iter()
        .map(|&sweep| {
            Box::new(ObliqueSteps {
                o,
                p,
                plane0,
                sweep,
                groups,
                plane_groups: [nu.div_ceil(8) as u32, nv.div_ceil(8) as u32, 1],
                gradient,
                resample,
                interpolate,
                composite,
                rays: Some(RayStages { plan: plan_pipe, resolve }),
            }) as Box<dyn Steps + 'a>
        })
        .collect())
}
