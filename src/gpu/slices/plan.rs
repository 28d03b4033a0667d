//! What a slice-pipeline frame needs before it records anything: the
//! slices to stream, the ring and staging sizes and the device memory they
//! take (so that a batch size fits the budget), and the host-side gather of
//! one slice's voxels.

use crate::gpu::frame;
use crate::render::{Region, RenderParams, Setup};
use crate::tf::TransferFunction;
use crate::volume::{Volume, Voxels};

/// Slots in the slice ring for batches of `b` cells.
fn ring_slots(b: usize) -> usize {
    2 * b + 3
}

/// Device memory of the slice pipeline for a frame, by batch size.
pub(super) struct Plan {
    /// The view-order cells to composite (a slab's, or all).
    pub(super) cells: (usize, usize),
    /// The view-order slices `[s0, s1)` streamed: the cells' faces and,
    /// where shading, the slice beside each end that its gradient reads.
    pub(super) streamed: (usize, usize),
    pub(super) slot_bytes: u64,
    pub(super) px: u64,
    /// The view's own buffers (intermediates, gradients, resampled
    /// slices, bases).
    pub(super) view_bytes: u64,
}

impl Plan {
    /// `tables`: the exact tables' bytes where an axis view uses them (it
    /// then writes no intermediate slices).
    pub(super) fn new(vol: &Volume, setup: &Setup, region: Region, p: &RenderParams, tables: Option<u64>) -> Plan {
        let px = (region.width * region.height) as u64;
        let inter = match tables {
            Some(t) => 16 + t,
            None => (p.oversample.max(2) as u64 - 1) * px * 4,
        };
        let size = vol.dtype().size() as u64;
        let slices = match setup {
            Setup::Axis(geo) => geo.depth.len,
            Setup::Oblique(o) => o.slices(),
            Setup::Rays(r) => r.o.slices(),
        };
        let cells = p.cell_range(slices.saturating_sub(1));
        let streamed = if p.shading {
            (cells.0.saturating_sub(1), (cells.1 + 2).min(slices))
        } else {
            (cells.0, (cells.1 + 1).min(slices))
        };
        match setup {
            Setup::Axis(geo) => {
                let plane = (geo.col.len * geo.row.len) as u64;
                let grad = if p.shading { 2 * px * 16 } else { 16 };
                Plan { cells, streamed, slot_bytes: (plane * size).div_ceil(4) * 4, px, view_bytes: inter + grad }
            }
            Setup::Oblique(_) | Setup::Rays(_) => {
                let o = match setup {
                    Setup::Rays(r) => &r.o,
                    Setup::Oblique(o) => o,
                    Setup::Axis(_) => return Plan { cells, streamed, slot_bytes: 0, px, view_bytes: 0 },
                };
                let (nu, nv) = o.plane_dims();
                let plane = (nu * nv) as u64;
                let lattice_grad = if p.shading { plane * 16 } else { 16 };
                let resampled = 2 * px * 32;
                let bases = o.slices() as u64 * 16;
                Plan {
                    cells,
                    streamed,
                    slot_bytes: (plane * size).div_ceil(4) * 4,
                    px,
                    view_bytes: inter + lattice_grad + resampled + bases + 128,
                }
            }
        }
    }

    /// 1 where the first cell's entry gradient reads the slice before it
    /// (a slab's): batch 0 then brings B + 4 slices, and the ring holds one
    /// more so that batch 1's uploads leave that slice alone.
    pub(super) fn ghost(&self) -> usize {
        (self.streamed.0 < self.cells.0) as usize
    }

    /// Ring slots for batches of `b` cells.
    pub(super) fn ring(&self, b: usize) -> usize {
        ring_slots(b) + self.ghost()
    }

    /// Slices one staging half holds for batches of `b` cells.
    pub(super) fn staged(&self, b: usize) -> usize {
        b + 3 + self.ghost()
    }

    /// Bytes for a batch of `b` cells: ring, the view's buffers,
    /// accumulation, its initial value and read-back, two staging halves.
    pub(super) fn bytes(&self, b: usize, tf: &TransferFunction) -> u64 {
        self.ring(b) as u64 * self.slot_bytes
            + self.view_bytes
            + 3 * self.px * 16
            + 2 * self.staged(b) as u64 * self.slot_bytes
            + frame::tf_bytes(tf)
            + 256
    }
}

/// Writes the voxels at linear indices `idx`, in the stored type and
/// little-endian, into `out`.
pub(super) fn gather(vol: &Volume, idx: impl Iterator<Item = usize>, out: &mut [u8]) {
    match vol.voxels() {
        Voxels::U8(d) => out.iter_mut().zip(idx).for_each(|(o, i)| *o = d[i]),
        Voxels::U16(d) => out.chunks_exact_mut(2).zip(idx).for_each(|(o, i)| o.copy_from_slice(&d[i].to_le_bytes())),
        Voxels::I16(d) => out.chunks_exact_mut(2).zip(idx).for_each(|(o, i)| o.copy_from_slice(&d[i].to_le_bytes())),
        Voxels::F32(d) => out.chunks_exact_mut(4).zip(idx).for_each(|(o, i)| o.copy_from_slice(&d[i].to_le_bytes())),
    }
}
