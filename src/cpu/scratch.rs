//! Per-worker scratch buffers of the tile march, and the ring of padded
//! scalar slabs the gradients are taken from.

/// Per-tile scratch buffers, reused from tile to tile by a worker (so a
/// frame allocates per worker, not per tile).
#[derive(Default)]
pub struct Scratch {
    pub(super) slabs: Slabs,
    pub(super) vi: [Vec<i32>; 2],
    pub(super) vf: [Vec<f32>; 2],
    pub(super) sr: Vec<f32>,
    pub(super) sg: Vec<f32>,
    pub(super) sb: Vec<f32>,
    pub(super) sa: Vec<f32>,
    pub(super) grad: [[Vec<f32>; 3]; 2],
    /// The gradient's step between a cell's faces.
    pub(super) dgrad: [Vec<f32>; 3],
    pub(super) ir: Vec<f32>,
    pub(super) ig: Vec<f32>,
    pub(super) ib: Vec<f32>,
    pub(super) tt: Vec<f32>,
    pub(super) cross: Vec<bool>,
    pub(super) p: Vec<f32>,
    pub(super) ctf_scratch: CtfScratch,
    pub(super) fs: Vec<f32>,
    pub(super) fidx: Vec<u32>,
    /// The live rays of a sparse unshaded cell, packed.
    pub(super) packed: super::tile::Packed,
    /// Rays of the cell that take something from it (shaded table path).
    pub(super) spans: Vec<(usize, usize)>,
    /// Per brick along the depth axis, whether the tile's rays cross only
    /// transparent bricks there.
    pub(super) clear_bricks: Vec<bool>,
}

/// The batched CTF solve's buffers: its own scratch, and the opacities,
/// indices and factors of the cells it solves, packed.
#[derive(Default)]
pub struct CtfScratch {
    pub(super) solve: Vec<f32>,
    pub(super) alphas: Vec<f32>,
    pub(super) cells: Vec<u32>,
    pub(super) p: Vec<f32>,
}

impl CtfScratch {
    /// Sizes the buffers for `rays` cells of N = `n`, with room for a
    /// packed batch padded to whole groups of lanes.
    fn prepare(&mut self, rays: usize, n: usize) {
        let padded = rays + crate::correction::NEWTON_LANES;
        reset(&mut self.solve, crate::correction::BATCH_SCRATCH * padded, 0.0);
        reset(&mut self.alphas, n * padded, 0.0);
        reset(&mut self.p, padded, 0.0);
        self.cells.clear();
    }
}

/// Sets `v` to `len` copies of `value`, reusing its allocation.
fn reset<T: Clone>(v: &mut Vec<T>, len: usize, value: T) {
    v.clear();
    v.resize(len, value);
}

impl Scratch {
    /// Sizes every buffer for a `width × height` tile and N = `n`, with the
    /// accumulators at I = 0, T = 1.
    pub(super) fn prepare(&mut self, width: usize, height: usize, n: usize, shading: bool) {
        let rays = width * height;
        for v in self.vi.iter_mut() {
            reset(v, rays, 0);
        }
        for v in self.vf.iter_mut() {
            reset(v, rays, 0.0);
        }
        for v in [&mut self.sr, &mut self.sg, &mut self.sb, &mut self.sa] {
            reset(v, rays * n, 0.0);
        }
        for g in self.grad.iter_mut().flatten().chain(self.dgrad.iter_mut()) {
            reset(g, rays, 0.0);
        }
        for v in [&mut self.ir, &mut self.ig, &mut self.ib, &mut self.p, &mut self.fs] {
            reset(v, rays, 0.0);
        }
        reset(&mut self.tt, rays, 1.0);
        reset(&mut self.cross, rays, false);
        self.ctf_scratch.prepare(rays, n);
        reset(&mut self.fidx, rays, 0);
        self.slabs.size(if shading { (width + 2) * (height + 2) } else { 0 });
    }
}

/// A ring of the last few border-padded scalar slabs of a tile, so each
/// lattice slice is normalised once for all the gradients that need it.
#[derive(Default)]
pub struct Slabs {
    tags: [Option<usize>; 4],
    data: [Vec<f32>; 4],
}

impl Slabs {
    /// Sizes the ring's slabs to at least `len` values each.
    fn size(&mut self, len: usize) {
        for d in self.data.iter_mut() {
            if d.len() < len {
                d.resize(len, 0.0);
            }
        }
    }

    /// Forgets which slices are held (a new tile).
    pub(super) fn reset(&mut self) {
        self.tags = [None; 4];
    }

    /// Makes sure slice `k` is held, evicting a slice below `keep_from`.
    pub(super) fn ensure(&mut self, k: usize, keep_from: usize, fill: impl FnOnce(&mut [f32])) {
        if self.tags.contains(&Some(k)) {
            return;
        }
        let slot = (0..4)
            .find(|&i| self.tags[i].is_none_or(|t| t < keep_from))
            .expect("a ring of 4 holds the 3 slices a gradient needs");
        fill(&mut self.data[slot]);
        self.tags[slot] = Some(k);
    }

    /// The slab of slice `k` (must be held).
    pub(super) fn get(&self, k: usize) -> &[f32] {
        let i = self.tags.iter().position(|&t| t == Some(k)).expect("slab was ensured");
        &self.data[i]
    }
}
