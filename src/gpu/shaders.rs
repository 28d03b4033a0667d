//! The SPIR-V that build.rs compiled from `glsl/`.

/// `glsl/fused.comp`: the resident-volume march.
pub const FUSED: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/fused.spv"));
/// `glsl/fused_tables.comp`: the resident-volume march with the CPU's exact tables.
pub const FUSED_TABLES: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/fused_tables.spv"));
/// `glsl/fused_oblique.comp`: the resident-volume march of an oblique view.
pub const FUSED_OBLIQUE: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/fused_oblique.spv"));
/// `glsl/fused_rays.comp`: the resident-volume march of a per-ray view (SPEC 10–12).
pub const FUSED_RAYS: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/fused_rays.spv"));
/// `glsl/ray_plan_test.comp`: `glsl/lib/rays.glsl`'s ray plans of a list of pixels.
pub const RAY_PLAN_TEST: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/ray_plan_test.spv"));
/// `glsl/tf_segment_test.comp`: `glsl/lib/tf.glsl`'s segment lookup on a table of values.
pub const TF_SEGMENT_TEST: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/tf_segment_test.spv"));
/// `glsl/correction_test.comp`: `glsl/lib/correction.glsl` on a table of cells.
pub const CORRECTION_TEST: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/correction_test.spv"));
/// `glsl/gradient_volume.comp`: the fused path's gradient volume (shaded axis views).
pub const GRADIENT_VOLUME: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/gradient_volume.spv"));
/// `glsl/gradient.comp`: slice pipeline, gradients of one lattice slice.
pub const GRADIENT: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/gradient.spv"));
/// `glsl/interpolate.comp`: slice pipeline, the N - 1 intermediate slices of a cell.
pub const INTERPOLATE: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/interpolate.spv"));
/// `glsl/composite.comp`: slice pipeline, classify, correct, shade and composite a cell.
pub const COMPOSITE: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/composite.spv"));
/// `glsl/composite_tables.comp`: slice pipeline, a cell by the CPU's exact tables.
pub const COMPOSITE_TABLES: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/composite_tables.spv"));
/// `glsl/oblique_gradient.comp`: oblique slice pipeline, lattice gradients of one plane.
pub const OBLIQUE_GRADIENT: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/oblique_gradient.spv"));
/// `glsl/oblique_resample.comp`: oblique slice pipeline, one slice resampled onto the rays.
pub const OBLIQUE_RESAMPLE: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/oblique_resample.spv"));
/// `glsl/oblique_interpolate.comp`: oblique slice pipeline, the N - 1 intermediates of a cell.
pub const OBLIQUE_INTERPOLATE: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/oblique_interpolate.spv"));
/// `glsl/oblique_composite.comp`: oblique slice pipeline, classify, correct, shade and composite a cell.
pub const OBLIQUE_COMPOSITE: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/oblique_composite.spv"));
/// `glsl/rays_plan.comp`: per-ray slice pipeline, the plans of a frame's rays.
pub const RAYS_PLAN: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/rays_plan.spv"));
/// `glsl/rays_resample.comp`: per-ray slice pipeline, one slice resampled through each ray's crossing.
pub const RAYS_RESAMPLE: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/rays_resample.spv"));
/// `glsl/rays_composite.comp`: per-ray slice pipeline, a cell of each ray composited or reduced.
pub const RAYS_COMPOSITE: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/rays_composite.spv"));
/// `glsl/rays_resolve.comp`: per-ray slice pipeline, a projection mode's reductions to pixels.
pub const RAYS_RESOLVE: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/rays_resolve.spv"));
