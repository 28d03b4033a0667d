//! `slabs` (sort-last): the volume cut along the view's principal axis,
//! each rank rendering its own slab, and rank 0 compositing the partial
//! images front to back.

use super::{Cluster, Share};
use crate::image::Image;
use crate::render::{Blend, Region, RenderError, RenderParams, Setup, SlabPlacement};
use crate::tf::TransferFunction;
use crate::volume::Volume;
use mpi::traits::*;

/// One rank's slab along the principal axis, in lattice planes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Slab {
    /// Its cells lie between planes `cells.0` and `cells.1` (`cells.0 ==
    /// cells.1`: no cell, when there are more ranks than cells).
    pub cells: (usize, usize),
    /// The planes it must hold: its own and the one on each side that its
    /// gradients read, within the lattice.
    pub planes: (usize, usize),
    /// The planes `owned.0..owned.1` it counts as its own for the whole
    /// volume's statistics: neighbouring slabs share a plane (and hold
    /// each other's as ghosts), and each plane belongs to one rank alone.
    pub owned: (usize, usize),
}

/// Rank `r`'s slab of `p` along an axis of `len` lattice planes: the cells
/// shared out as evenly as whole cells allow.
pub fn slab_of(len: usize, r: usize, p: usize) -> Slab {
    let cells = len.saturating_sub(1);
    let (c0, c1) = (cells * r / p, cells * (r + 1) / p);
    // A slab owns its cells' front planes; the last rank the last plane too.
    let owned = (c0, if r + 1 == p { len } else { c1 });
    Slab { cells: (c0, c1), planes: (c0.saturating_sub(1), (c1 + 1).min(len.saturating_sub(1))), owned }
}

/// The views `slabs` renders.
pub const SLABS_VIEWS: &str =
    "--cluster slabs renders axis views (--view ±x|±y|±z) and cameras (--view-dir, --azimuth/--elevation, --eye) only";

/// A slab rank's part of a frame.
pub(super) struct SlabPart {
    /// The parameters it renders its slab with: its cells (and, on an
    /// oblique view, where its slab lies in the whole lattice).
    pub(super) params: RenderParams,
    /// False when it has no cell (more ranks than cells).
    has_cells: bool,
    /// True when the viewer looks along `+a`: rank 0's slab is in front.
    positive: bool,
}

impl Cluster {
    /// Slabs: this rank's part of the view of its slab `vol`. The cells are
    /// the slab's, in view order: of the slab volume on an axis view; of
    /// the whole lattice on an oblique one, whose set-up is the whole
    /// lattice's (the same pixel grid, principal axis, crossings and `L` as
    /// one process's), the slab placed at its first plane.
    pub(super) fn slab_part(&self, vol: &Volume, p: &RenderParams) -> Result<SlabPart, RenderError> {
        let lattice = self.lattice.ok_or_else(|| RenderError::Cluster("slabs without the lattice's dims".into()))?;
        let mut q = p.clone();
        let (rank, size) = (self.mpi.rank(), self.mpi.size());
        if p.per_ray() {
            // Rays need not share an order: the slab's lattice cells, each
            // pixel's partials combined in its own ray's order.
            let probe = RenderParams { slab: Some(SlabPlacement { lattice, plane0: 0 }), cells: None, ..p.clone() };
            let axis = match crate::render::prepare(vol, &probe)? {
                crate::render::Setup::Rays(r) => r.o.axis,
                _ => return Err(RenderError::Cluster("a per-ray view without its rays".into())),
            };
            let slab = slab_of(lattice[axis], rank, size);
            q.slab = Some(SlabPlacement { lattice, plane0: slab.planes.0 });
            let has_cells = slab.cells.1 > slab.cells.0;
            if has_cells {
                q.cells = Some(slab.cells);
            }
            q.partial = p.blend != crate::render::Blend::Composite;
            return Ok(SlabPart { params: q, has_cells, positive: true });
        }
        let (axis, positive) = match &p.view {
            crate::render::ViewSpec::Axis(v) => (v.axis(), v.positive()),
            crate::render::ViewSpec::Oblique(cam) => {
                let o = crate::render::camera::oblique(cam, lattice, vol.spacing())?;
                (o.axis, o.positive)
            }
            crate::render::ViewSpec::Anatomical(..) => return Err(RenderError::Params(SLABS_VIEWS.into())),
        };
        let slab = slab_of(lattice[axis], rank, size);
        // The slab's cells along the axis, from the first plane of the
        // volume they are counted in.
        let (len, first) = match p.view {
            crate::render::ViewSpec::Axis(_) => (vol.dims()[axis], slab.planes.0),
            _ => {
                q.slab = Some(SlabPlacement { lattice, plane0: slab.planes.0 });
                (lattice[axis], 0)
            }
        };
        let (a, b) = (slab.cells.0 - first, slab.cells.1 - first);
        let has_cells = b > a;
        if has_cells {
            q.cells = Some(if positive { (a, b) } else { (len - 1 - b, len - 1 - a) });
        }
        Ok(SlabPart { params: q, has_cells, positive })
    }

    /// Slabs: each rank renders its slab's cells of `vol` (the slab with
    /// its ghost planes) over the whole region; rank 0 gathers the partial
    /// images (direct send: the root must hold the image anyway, and for
    /// the rank counts of one machine or a small cluster one gather beats
    /// binary swap's log P rounds) and composites them in view order,
    /// `(I, T) = (I_front + T_front·I_back, T_front·T_back)`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn render_slabs(
        &mut self,
        vol: &Volume,
        tf: &TransferFunction,
        part: &SlabPart,
        setup: &Setup,
        region: Region,
        img: &mut Image,
        share: &mut Share,
    ) -> Result<(), RenderError> {
        let (rank, size) = (self.mpi.rank(), self.mpi.size());
        let px = region.width * region.height;
        let mut mine = vec![[0.0f32; 4]; px];
        if part.has_cells {
            mine = self.render_region(vol, tf, &part.params, region, share)?;
        }
        share.pixels = mine.into_flattened();
        let world = self.mpi.world();
        let root = world.process_at_rank(0);
        let t = self.mpi.wait_begin();
        share.report.bytes_sent = share.pixels.len() as u64 * 4;
        if rank == 0 {
            let mut all = vec![0f32; share.pixels.len() * size];
            root.gather_into_root(&share.pixels[..], &mut all[..]);
            share.report.comm_s += self.mpi.wait_end(t);
            let n = share.pixels.len();
            let rays = match setup {
                Setup::Rays(r) => Some(r),
                _ => None,
            };
            if let Some(r) = rays.filter(|r| r.blend != Blend::Composite) {
                combine_projections(r.blend, tf, &all, n, &mut img.pixels);
                return Ok(());
            }
            // Front to back: the viewer sees rank 0's slab first on a
            // positive view, the last rank's on a negative one; a per-ray
            // view's pixel in its own ray's order.
            let up: Vec<usize> = (0..size).collect();
            let down: Vec<usize> = (0..size).rev().collect();
            for (i, out) in img.pixels.iter_mut().enumerate() {
                let positive = match rays {
                    Some(r) => r.step(region.x + i % region.width.max(1), region.y + i / region.width.max(1)) > 0,
                    None => part.positive,
                };
                let (mut ir, mut ig, mut ib, mut t) = (0.0f32, 0.0f32, 0.0f32, 1.0f32);
                for &r in if positive { &up } else { &down } {
                    let c = &all[r * n + 4 * i..r * n + 4 * i + 4];
                    ir = t.mul_add(c[0], ir);
                    ig = t.mul_add(c[1], ig);
                    ib = t.mul_add(c[2], ib);
                    t *= 1.0 - c[3];
                }
                *out = [ir, ig, ib, 1.0 - t];
            }
        } else {
            root.gather_into(&share.pixels[..]);
            share.report.comm_s += self.mpi.wait_end(t);
        }
        Ok(())
    }
}

/// The pixels of a projection mode from every rank's raw partials
/// (`[s* or sum, count, 0, 0]`, `n` words a rank): the largest, the
/// smallest or the mean over the ranks that have a sample, classified as
/// one process classifies it (SPEC 12).
fn combine_projections(blend: Blend, tf: &TransferFunction, all: &[f32], n: usize, out: &mut [[f32; 4]]) {
    let seg = crate::cpu::TfSegments::new(tf);
    let ranks = all.len() / n.max(1);
    for (i, px) in out.iter_mut().enumerate() {
        let (mut best, mut sum, mut count) = (None::<f32>, 0.0f64, 0.0f64);
        for r in 0..ranks {
            let c = &all[r * n + 4 * i..r * n + 4 * i + 2];
            if c[1] == 0.0 {
                continue;
            }
            sum += c[0] as f64;
            count += c[1] as f64;
            best = Some(match (best, blend) {
                (None, _) => c[0],
                (Some(b), Blend::Minip) => b.min(c[0]),
                (Some(b), _) => b.max(c[0]),
            });
        }
        *px = match best {
            None => [0.0; 4],
            Some(b) => seg.projection_pixel(if blend == Blend::Average { (sum / count) as f32 } else { b }),
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every lattice plane is owned by exactly one rank, within the planes
    /// that rank holds, however many ranks (more than cells too).
    #[test]
    fn each_plane_is_owned_once() {
        for len in 1..12 {
            for p in 1..=14 {
                let mut next = 0;
                for r in 0..p {
                    let s = slab_of(len, r, p);
                    assert_eq!(s.owned.0, next, "len {len} p {p} r {r}");
                    assert!(s.owned.0 >= s.planes.0 && s.owned.1 <= s.planes.1 + 1, "len {len} p {p} r {r}");
                    next = s.owned.1;
                }
                assert_eq!(next, len, "len {len} p {p}");
            }
        }
    }
}
