//! What a slice-pipeline frame needs before it records anything: the
//! slices to stream, the ring and staging sizes and the device memory they
//! take (so that a batch size fits the budget), and the host-side gather of
//! one slice's voxels.

use crate::gpu::frame;
use crate::render::{RaySetup, Region, RenderParams, Setup};
use crate::tf::TransferFunction;
use crate::volume::{Volume, Voxels};

/// Slots in the slice ring for batches of `b` cells.
fn ring_slots(b: usize) -> usize {
    2 * b + 3
}

/// One pass of the slices through the ring: view-order slice `k` is
/// lattice plane `k` where `positive`, else `n_a - 1 - k`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Sweep {
    /// The order the planes stream in (an axis view's: `true`).
    pub(super) positive: bool,
    /// The view-order cells to composite (a slab's, or all; a per-ray
    /// sweep's: those of its rays).
    pub(super) cells: (usize, usize),
    /// The view-order slices `[s0, s1)` streamed: the cells' faces and,
    /// where shading, the slice beside each end that its gradient reads.
    pub(super) streamed: (usize, usize),
}

impl Sweep {
    /// The sweep of `cells` of `slices` in the order `positive`.
    fn of(positive: bool, cells: (usize, usize), slices: usize, shading: bool) -> Sweep {
        let streamed = if shading {
            (cells.0.saturating_sub(1), (cells.1 + 2).min(slices))
        } else {
            (cells.0, (cells.1 + 1).min(slices))
        };
        Sweep { positive, cells, streamed }
    }

    /// Lattice plane of view-order slice `k` of `slices`.
    pub(super) fn plane(&self, k: usize, slices: usize) -> usize {
        if self.positive {
            k
        } else {
            slices - 1 - k
        }
    }
}

/// The sweeps of a per-ray view's `region`. Every ray of one sign of
/// `r_a` has the same first plane and cell count (its plan depends on the
/// eye and that sign only), so a sweep per sign in its rays' order, over
/// their planes, serves them all: the central direction's sign first, the
/// other only where some ray of the region crosses the planes the other
/// way (a wide field of view; `r_a` is affine in the pixel before it is
/// normalised, so the region's corners say). A sign whose corner rays are
/// all too near the slices to be planned sweeps the whole lattice (each
/// ray then finds its own cells). Each sweep keeps only the cells within
/// the lattice cells `[c0, c1)` (a sort-last slab's, or all), so it
/// streams only the slab's planes (and, where shading, the ghost beside
/// each end); a sweep left with none is dropped. At least one sweep (maybe
/// of no cells), so a frame always has one.
pub(super) fn ray_sweeps(r: &RaySetup, region: Region, (c0, c1): (usize, usize), shading: bool) -> Vec<Sweep> {
    let o = &r.o;
    let (a, n) = (o.axis, o.slices());
    let (x1, y1) = (region.x + region.width.max(1) - 1, region.y + region.height.max(1) - 1);
    let corners = [(region.x, region.y), (x1, region.y), (region.x, y1), (x1, y1)];
    let mut out = vec![];
    for positive in [o.positive, !o.positive] {
        let of_sign: Vec<(usize, usize)> = corners
            .into_iter()
            .filter(|&(i, j)| {
                let ra = r.direction(i, j)[a];
                if positive {
                    ra > 0.0
                } else {
                    ra < 0.0
                }
            })
            .collect();
        if of_sign.is_empty() {
            continue;
        }
        let planned = of_sign.iter().map(|&(i, j)| r.plan(i, j)).find(|p| p.cells > 0);
        let (m0, cells) = match planned {
            Some(p) => (p.m0, p.cells),
            // A corner ray well off the slices with no cells: no ray of
            // this sign has any (the eye is past the lattice that way).
            None if of_sign.iter().any(|&(i, j)| r.direction(i, j)[a].abs() >= 1e-6) => continue,
            None => (if positive { 0 } else { n - 1 }, n.saturating_sub(1)),
        };
        let k0 = if positive { m0 } else { n - 1 - m0 };
        // Lattice cell c is view cell c (positive) or n - 2 - c.
        let (v0, v1) = if positive { (c0, c1) } else { ((n - 1).saturating_sub(c1), (n - 1).saturating_sub(c0)) };
        let (a, b) = (k0.max(v0), (k0 + cells).min(v1));
        if a >= b {
            continue;
        }
        out.push(Sweep::of(positive, (a, b), n, shading));
    }
    if out.is_empty() {
        out.push(Sweep { positive: o.positive, cells: (0, 0), streamed: (0, 0) });
    }
    out
}

/// Device memory of the slice pipeline for a frame, by batch size.
pub(super) struct Plan {
    /// The passes of the slices through the ring: one, or for a per-ray
    /// view one per direction its rays cross the planes in.
    pub(super) sweeps: Vec<Sweep>,
    pub(super) slot_bytes: u64,
    pub(super) px: u64,
    /// The view's own buffers (intermediates, gradients, resampled
    /// slices, bases, ray plans).
    pub(super) view_bytes: u64,
    /// An axis view with the exact tables: one dispatch composites a
    /// batch, and any of its cells' entry gradients may read the slice
    /// before it (the batch's first cell's: the batch before's last).
    pub(super) batched: bool,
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
        let (o, positive) = match setup {
            Setup::Axis(geo) => {
                let cells = p.cell_range(geo.depth.len.saturating_sub(1));
                let plane = (geo.col.len * geo.row.len) as u64;
                // The batched composite takes its gradients from the ring.
                let grad = if p.shading && tables.is_none() { 2 * px * 16 } else { 16 };
                return Plan {
                    sweeps: vec![Sweep::of(true, cells, geo.depth.len, p.shading)],
                    slot_bytes: (plane * size).div_ceil(4) * 4,
                    px,
                    view_bytes: inter + grad,
                    batched: tables.is_some(),
                };
            }
            Setup::Oblique(o) => (o, o.positive),
            Setup::Rays(r) => (&r.o, r.o.positive),
        };
        let sweeps = match setup {
            Setup::Rays(r) => ray_sweeps(r, region, p.cell_range(o.slices().saturating_sub(1)), p.shading),
            _ => vec![Sweep::of(positive, p.cell_range(o.slices().saturating_sub(1)), o.slices(), p.shading)],
        };
        let (nu, nv) = o.plane_dims();
        let plane = (nu * nv) as u64;
        let lattice_grad = if p.shading { plane * 16 } else { 16 };
        let resampled = 2 * px * 32;
        // Oblique: the per-slice bases; per-ray: the plans and the set-up.
        let view = match setup {
            Setup::Rays(_) => px * 96 + 1024,
            _ => o.slices() as u64 * 16,
        };
        Plan {
            sweeps,
            slot_bytes: (plane * size).div_ceil(4) * 4,
            px,
            view_bytes: inter + lattice_grad + resampled + view + 128,
            batched: false,
        }
    }

    /// The most cells of one sweep.
    pub(super) fn most_cells(&self) -> usize {
        self.sweeps.iter().map(|s| s.cells.1 - s.cells.0).max().unwrap_or(0)
    }

    /// 1 where a sweep's first cell's entry gradient reads the slice before
    /// it (a slab's, or a per-ray sweep's that starts at the eye): its
    /// first batch then brings B + 4 slices, and the ring holds one more so
    /// that the next batch's uploads leave that slice alone.
    pub(super) fn ghost(&self) -> usize {
        self.sweeps.iter().any(|s| s.streamed.0 < s.cells.0) as usize
    }

    /// Ring slots for batches of `b` cells: one more where a batch may read
    /// the slice before its first cell (a sweep's first batch with a ghost,
    /// or every batch of the batched composite), so that the next batch's
    /// uploads, which may overlap its compute, leave that slice alone.
    pub(super) fn ring(&self, b: usize) -> usize {
        ring_slots(b) + (self.ghost() == 1 || self.batched) as usize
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
