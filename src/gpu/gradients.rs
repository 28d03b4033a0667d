//! The fused path's gradient volume: SPEC 5's lattice gradients of s,
//! computed once per (volume, normalisation) on the device by
//! `glsl/gradient_volume.comp` and kept between frames, so that a shaded
//! axis-view cell reads its exit face's gradient in three loads instead of
//! fetching five voxels and taking the differences (`view_gradient` in
//! `glsl/lib/axis_march.glsl` maps the lattice components to the view's,
//! bit for bit), and an oblique or per-ray crossing its four taps' in
//! twelve instead of 28 fetches (`glsl/lib/resident_slices.glsl`). One f32 buffer per component (12 bytes a voxel in all),
//! so that each stays within `maxStorageBufferRange` for four times the
//! voxels a single vec4 buffer would hold.

use super::backend::{STORAGE, UNIFORM};
use super::memory::Buffer;
use super::pipeline::Shader;
use super::{frame, shaders};
use crate::render::{AxisMap, Region, RenderParams, ViewGeometry};
use crate::tf::TransferFunction;
use crate::volume::Volume;
use ash::vk;

/// `glsl/gradient_volume.comp`: volume, TF (unused), x components,
/// parameters, y components, z components.
pub(super) const GRADIENT_VOLUME: Shader = Shader {
    name: "gradient_volume",
    spirv: shaders::GRADIENT_VOLUME,
    kinds: &[STORAGE, STORAGE, STORAGE, UNIFORM, STORAGE, STORAGE],
    push: 0,
};

/// What the gradients depend on: the voxels, spacing and scaling (the
/// volume's id) and the normalisation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Key {
    volume: u64,
    lo: u64,
    hi: u64,
}

impl Key {
    pub(super) fn new(vol: &Volume, p: &RenderParams) -> Key {
        let (lo, hi) = p.lo_hi(vol);
        Key { volume: vol.id(), lo: lo.to_bits(), hi: hi.to_bits() }
    }
}

/// The three component buffers and whether they hold the gradients of
/// `key` yet (they do once the frame that computes them has completed).
pub(super) struct GradientVolume {
    pub(super) key: Key,
    pub(super) built: bool,
    pub(super) x: Buffer,
    pub(super) y: Buffer,
    pub(super) z: Buffer,
}

/// Bytes of one component buffer of `vol`.
pub(super) fn component_bytes(vol: &Volume) -> u64 {
    vol.len() as u64 * 4
}

impl GradientVolume {
    /// Allocates (uncomputed) component buffers for `key`.
    pub(super) fn new(
        device: &std::sync::Arc<super::device::Device>,
        key: Key,
        bytes: u64,
    ) -> Result<Self, super::GpuError> {
        let usage = vk::BufferUsageFlags::STORAGE_BUFFER;
        let loc = gpu_allocator::MemoryLocation::GpuOnly;
        Ok(GradientVolume {
            key,
            built: false,
            x: Buffer::new(device, "gradients x", bytes, usage, loc)?,
            y: Buffer::new(device, "gradients y", bytes, usage, loc)?,
            z: Buffer::new(device, "gradients z", bytes, usage, loc)?,
        })
    }
}

/// The lattice in its own order as a view geometry (columns x, rows y,
/// depth z, origin 0): the gradient pass's `Params`.
fn lattice(vol: &Volume) -> ViewGeometry {
    let [x, y, z] = vol.dims();
    let s = vol.spacing();
    let strides = [1, x as isize, (x * y) as isize];
    let map = |axis: usize, len: usize| AxisMap { axis, len, stride: strides[axis], spacing: s[axis] };
    ViewGeometry { col: map(0, x), row: map(1, y), depth: map(2, z), origin: 0 }
}

/// The gradient pass's parameter block and work groups (64 columns of z
/// along x a group, one row).
pub(super) fn pass(vol: &Volume, tf: &TransferFunction, p: &RenderParams) -> (Vec<u8>, [u32; 3]) {
    let geo = lattice(vol);
    let [x, y, _] = vol.dims();
    let region = Region { x: 0, y: 0, width: x, height: y };
    let strides = [1, x as i32, (x * y) as i32, 0];
    (frame::params(vol, tf, p, &geo, region, strides), [x.div_ceil(64) as u32, y as u32, 1])
}

/// `span_cells.z` of a view's `Params`: per view component k (column,
/// row, depth) its lattice axis in bits 2k, 2k + 1 and in bit 6 + k
/// whether the view runs against the axis.
pub(super) fn view_map(geo: &ViewGeometry) -> i32 {
    [geo.col, geo.row, geo.depth]
        .iter()
        .enumerate()
        .map(|(k, a)| ((a.axis as i32) << (2 * k)) | (((a.stride < 0) as i32) << (6 + k)))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::View;

    #[test]
    fn view_maps_name_each_components_axis_and_direction() {
        let g = ViewGeometry::new(View::PosZ, [4, 5, 6], [1.0; 3]);
        let m = view_map(&g);
        for (k, a) in [g.col, g.row, g.depth].iter().enumerate() {
            assert_eq!((m >> (2 * k)) & 3, a.axis as i32);
            assert_eq!((m >> (6 + k)) & 1, (a.stride < 0) as i32);
        }
        let back = ViewGeometry::new(View::NegZ, [4, 5, 6], [1.0; 3]);
        assert_eq!((view_map(&back) >> 8) & 1, 1, "-z runs against z");
    }
}
