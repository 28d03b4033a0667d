//! What both GPU pipelines upload per frame: the parameter block (std140,
//! `Params` in glsl/), the TF as point pairs, and the decoding of the
//! read-back image.

use super::device::Device;
use super::memory::Buffer;
use super::tf_grid::TfGrid;
use super::GpuError;
use crate::correction::Correction;
use crate::image::Image;
use crate::render::rays::{RaySetup, MAX_PLANES};
use crate::render::{LatticePart, Normalise, Oblique, Region, RenderParams, ViewGeometry};
use crate::tf::TransferFunction;
use crate::volume::{Volume, Voxels};
use ash::vk;
use glam::DVec3;
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

/// Little-endian bytes of ivec4s.
pub fn words_i32(v: &[[i32; 4]]) -> impl Iterator<Item = u8> + '_ {
    v.iter().flatten().flat_map(|x| x.to_le_bytes())
}

/// Little-endian bytes of vec4s.
pub fn words_f32(v: &[[f32; 4]]) -> impl Iterator<Item = u8> + '_ {
    v.iter().flatten().flat_map(|x| x.to_le_bytes())
}

/// The shaders' dtype code.
pub fn dtype_code(v: &Voxels) -> i32 {
    match v {
        Voxels::U8(_) => 0,
        Voxels::U16(_) => 1,
        Voxels::I16(_) => 2,
        Voxels::F32(_) => 3,
    }
}

/// The march shaders' specialization constants: N, the correction mode,
/// shading on (1) or off (0). Constant loop bounds and folded branches let
/// the compiler keep a cell's samples in registers.
pub fn spec_constants(p: &RenderParams) -> [u32; 3] {
    let mode = Correction::ALL.iter().position(|m| *m == p.correction).unwrap_or(0) as u32;
    [p.oversample as u32, mode, p.shading as u32]
}

/// The per-ray shaders' specialization constants: [`spec_constants`], the
/// projection mode (`Blend::code`) and whether to write sort-last partials.
pub fn ray_spec_constants(p: &RenderParams, r: &RaySetup) -> [u32; 5] {
    let [n, mode, shading] = spec_constants(p);
    [n, mode, shading, r.blend.code() as u32, p.partial as u32]
}

/// `key` (a pipeline's specialization constants 0..) with the work-group
/// shape as constants 8 and 9 (`local_size_x_id = 8, local_size_y_id = 9`
/// in glsl/); the constants between are unused (zero).
pub fn shaped(key: &[u32], shape: [u32; 2]) -> Vec<u32> {
    let mut k = key.to_vec();
    k.resize(8, 0);
    k.extend(shape);
    k
}

/// Work groups of `shape` covering `region`.
pub fn groups(region: Region, shape: [u32; 2]) -> [u32; 3] {
    [region.width.div_ceil(shape[0] as usize) as u32, region.height.div_ceil(shape[1] as usize) as u32, 1]
}

/// The rows both `Params` blocks share: normalisation (`lo`, `1/(hi-lo)`,
/// the `hi == lo` step, TF point count), scaling (slope, intercept, on,
/// skipping) and the Phong coefficients.
fn shared_floats(vol: &Volume, tf: &TransferFunction, p: &RenderParams) -> [[f32; 4]; 3] {
    let (lo, hi) = p.lo_hi(vol);
    let norm = Normalise { lo, hi };
    let scaling = vol.scaling();
    [
        [norm.lo_f32(), norm.inv_f32(), (hi == lo) as i32 as f32, tf.points().len() as f32],
        [
            scaling.map(|s| s.slope).unwrap_or(1.0),
            scaling.map(|s| s.inter).unwrap_or(0.0),
            scaling.is_some() as i32 as f32,
            p.skipping as i32 as f32,
        ],
        [p.phong.ka, p.phong.kd, p.phong.ks, p.phong.shininess],
    ]
}

/// The `Params` block; `strides` is pipeline-specific (volume strides and
/// origin for the fused path, words per ring slot for the slice path).
pub fn params(
    vol: &Volume,
    tf: &TransferFunction,
    p: &RenderParams,
    geo: &ViewGeometry,
    region: Region,
    strides: [i32; 4],
) -> Vec<u8> {
    let mode_id = Correction::ALL.iter().position(|m| *m == p.correction).unwrap_or(0) as i32;
    let ints = [
        [geo.col.len as i32, geo.row.len as i32, geo.depth.len as i32, dtype_code(vol.voxels())],
        strides,
        [region.x as i32, region.y as i32, region.width as i32, region.height as i32],
        [p.oversample as i32, mode_id, p.shading as i32, p.ert as i32],
    ];
    let [n0, n1, n2] = shared_floats(vol, tf, p);
    let floats = [n0, n1, n2, [geo.col.spacing as f32, geo.row.spacing as f32, geo.depth.spacing as f32, 0.0]];
    // The cells to composite, view order (a slab's, or all), and how the
    // gradient volume's components map to the view's.
    let (c0, c1) = p.cell_range(geo.depth.len.saturating_sub(1));
    let cells = [[c0 as i32, c1 as i32, super::gradients::view_map(geo), 0]];
    words_i32(&ints).chain(words_f32(&floats)).chain(words_i32(&cells)).collect()
}

/// The oblique shaders' `Params` block (`glsl/lib/oblique_params.glsl`);
/// `part` is the part of `o`'s lattice that `vol` holds
/// ([`RenderParams::oblique_part`]: its first plane and the view-order
/// cells to march; a per-ray view's [`RenderParams::rays_part`], whose
/// cells are lattice cells); `words` is the ring slot size of the slice pipeline (0
/// for the fused path).
pub fn oblique_params(
    vol: &Volume,
    tf: &TransferFunction,
    p: &RenderParams,
    o: &Oblique,
    part: LatticePart,
    region: Region,
    words: i32,
) -> Vec<u8> {
    let mode_id = Correction::ALL.iter().position(|m| *m == p.correction).unwrap_or(0) as i32;
    let [x, y, z] = o.dims.map(|d| d as i32);
    let ints = [
        [x, y, z, dtype_code(vol.voxels())],
        [o.axis as i32, o.plane_axes.0 as i32, o.plane_axes.1 as i32, o.slices() as i32],
        [region.x as i32, region.y as i32, region.width as i32, region.height as i32],
        [p.oversample as i32, mode_id, p.shading as i32, p.ert as i32],
    ];
    let d = o.dir.to_array().map(|c| c as f32);
    let [n0, n1, n2] = shared_floats(vol, tf, p);
    let floats = [
        n0,
        n1,
        n2,
        [o.spacing[0] as f32, o.spacing[1] as f32, o.spacing[2] as f32, o.l as f32],
        [d[0], d[1], d[2], 0.0],
    ];
    let layout = [[words, o.positive as i32, 0, 0]];
    let steps = [o.step_col[0], o.step_col[1], o.step_row[0], o.step_row[1]];
    let (plane0, (k0, k1)) = part;
    let held = [[k0 as i32, k1 as i32, plane0 as i32, vol.dims()[o.axis] as i32]];
    words_i32(&ints)
        .chain(words_f32(&floats))
        .chain(words_i32(&layout))
        .chain(steps.iter().flat_map(|v| v.to_le_bytes()))
        .chain(words_i32(&held))
        .collect()
}

/// The per-ray shaders' `RayParams` block (`glsl/lib/rays.glsl`, std140:
/// the float64 rows first): SPEC 10's camera, SPEC 11's cuts in index
/// space, everything `RaySetup::plan` reads, so the shaders plan each ray
/// as the CPU does.
pub fn ray_params(r: &RaySetup) -> Vec<u8> {
    let o = &r.o;
    let (eye, tau) = r.pinhole.map_or((DVec3::ZERO, 0.0), |p| (p.eye, p.tau));
    let v = |a: DVec3, w: f64| [a.x, a.y, a.z, w];
    let mut rows: Vec<[f64; 4]> = vec![
        v(o.dir, tau),
        v(o.col, o.unit),
        v(o.down, 0.0),
        v(eye, 0.0),
        [o.spacing[0], o.spacing[1], o.spacing[2], o.l],
        [o.origin.0, o.origin.1, o.pixel.0, o.pixel.1],
    ];
    let crop = r.cuts.crop.unwrap_or_default();
    rows.extend(crop.iter().map(|b| [b[0], b[1], 0.0, 0.0]));
    rows.extend((0..MAX_PLANES).map(|i| r.cuts.planes.get(i).map_or([0.0; 4], |(n, off)| [n[0], n[1], n[2], *off])));
    let [x, y, z] = o.dims.map(|d| d as i32);
    let ints = [
        [x, y, z, o.axis as i32],
        [o.width as i32, o.height as i32, r.is_perspective() as i32, o.positive as i32],
        [r.cuts.crop.is_some() as i32, r.cuts.planes.len().min(MAX_PLANES) as i32, 0, 0],
    ];
    rows.iter().flatten().flat_map(|x| x.to_le_bytes()).chain(words_i32(&ints)).collect()
}

/// Bytes of an oblique view's per-slice bases (`dvec2` per view-order
/// slice, std430).
pub fn oblique_bases(o: &Oblique) -> Vec<u8> {
    o.base.iter().flatten().flat_map(|v| v.to_le_bytes()).collect()
}

/// A host-visible storage buffer holding `bytes`.
pub fn storage_buffer(device: &Arc<Device>, name: &str, bytes: &[u8]) -> Result<Buffer, GpuError> {
    host_buffer(device, name, bytes, vk::BufferUsageFlags::STORAGE_BUFFER)
}

/// A host-visible uniform buffer holding `bytes`.
pub fn uniform_buffer(device: &Arc<Device>, name: &str, bytes: &[u8]) -> Result<Buffer, GpuError> {
    host_buffer(device, name, bytes, vk::BufferUsageFlags::UNIFORM_BUFFER)
}

fn host_buffer(
    device: &Arc<Device>,
    name: &str,
    bytes: &[u8],
    usage: vk::BufferUsageFlags,
) -> Result<Buffer, GpuError> {
    let mut b = Buffer::new(device, name, bytes.len() as u64, usage, MemoryLocation::CpuToGpu)?;
    b.write(bytes)?;
    Ok(b)
}

/// The TF buffer's bytes: the points as `(s, 0, 0, 0), (r, g, b, a)`
/// pairs, then the segment grid ([`TfGrid`]): `(G, 0, 0, 0)` and the `G`
/// first candidates, four a vec4, as floats (exact): `glsl/lib/tf_buffer.glsl`.
pub fn tf_words(tf: &TransferFunction) -> Vec<u8> {
    let mut words: Vec<[f32; 4]> =
        tf.points().iter().flat_map(|c| [[c.s as f32, 0.0, 0.0, 0.0], c.rgba.map(|x| x as f32)]).collect();
    let positions: Vec<f32> = tf.points().iter().map(|c| c.s as f32).collect();
    let grid = TfGrid::new(&positions);
    words.push([grid.start.len() as f32, 0.0, 0.0, 0.0]);
    words.extend(grid.start.chunks(4).map(|c| std::array::from_fn(|i| c.get(i).copied().unwrap_or(-1) as f32)));
    words_f32(&words).collect()
}

/// The TF buffer ([`tf_words`]) in a storage buffer.
pub fn tf_buffer(device: &Arc<Device>, tf: &TransferFunction) -> Result<Buffer, GpuError> {
    let bytes = tf_words(tf);
    let mut b =
        Buffer::new(device, "tf", bytes.len() as u64, vk::BufferUsageFlags::STORAGE_BUFFER, MemoryLocation::CpuToGpu)?;
    b.write(&bytes)?;
    Ok(b)
}

/// Bytes of the TF buffer.
pub fn tf_bytes(tf: &TransferFunction) -> u64 {
    tf.points().len() as u64 * 32 + 16 + TfGrid::cells_for(tf.points().len()) as u64 * 4
}

/// The read-back `vec4` pixels as an image; `transparency` says whether
/// the fourth channel holds `T` (slice path) rather than `1 - T`.
pub fn decode(bytes: &[u8], width: usize, height: usize, transparency: bool) -> Image {
    let mut image = Image::new(width, height);
    for (pixel, chunk) in image.pixels.iter_mut().zip(bytes.chunks_exact(16)) {
        for (c, v) in pixel.iter_mut().zip(chunk.chunks_exact(4)) {
            *c = f32::from_le_bytes([v[0], v[1], v[2], v[3]]);
        }
        if transparency {
            pixel[3] = 1.0 - pixel[3];
        }
    }
    image
}

/// [`decode`] for the fused path (alpha already `1 - T`).
pub fn decode_pixels(bytes: &[u8], width: usize, height: usize) -> Image {
    decode(bytes, width, height, false)
}
