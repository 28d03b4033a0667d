//! Coarse empty-space skipping for the oblique march: the volume cut into
//! bricks of [`BRICK`]³ cells with the min and max of their lattice values,
//! and per frame a flag per brick saying whether the TF is transparent over
//! its range. A tile's cell is skipped, without resampling a ray, when
//! every brick its crossings' taps can touch is transparent: the samples
//! of a cell are convex combinations of those taps, so that never changes
//! the image.

use crate::volume::{Volume, Voxel, Voxels};
use rayon::prelude::*;

/// Cells per brick along each axis.
pub const BRICK: usize = 4;

/// Per-brick value ranges of one volume.
#[derive(Debug)]
pub struct Bricks {
    /// Bricks along x, y, z.
    pub count: [usize; 3],
    /// Smallest and largest stored value of each brick's lattice points
    /// (brick `b` along an axis holds points `8b ..= 8b + 8`).
    pub range: Vec<(f32, f32)>,
}

fn bricks_along(n: usize) -> usize {
    (n.saturating_sub(1)).div_ceil(BRICK).max(1)
}

impl Bricks {
    /// The bricks of `vol` (stored values).
    pub fn build(vol: &Volume) -> Bricks {
        let dims = vol.dims();
        let count = dims.map(bricks_along);
        let range = match vol.voxels() {
            Voxels::U8(v) => ranges(v, dims, count),
            Voxels::U16(v) => ranges(v, dims, count),
            Voxels::I16(v) => ranges(v, dims, count),
            Voxels::F32(v) => ranges(v, dims, count),
        };
        Bricks { count, range }
    }

    /// One flag per brick: `empty(lo, hi)` over its range.
    pub fn flags(&self, empty: impl Fn(f32, f32) -> bool + Sync) -> Vec<bool> {
        self.range.par_iter().map(|&(lo, hi)| empty(lo, hi)).collect()
    }

    /// True when every brick that holds a lattice point of the box
    /// `lo[a] ..= hi[a]` (per axis) is flagged.
    pub fn all_flagged(&self, flags: &[bool], lo: [usize; 3], hi: [usize; 3]) -> bool {
        let c = self.count;
        // Point p lies in brick p / 8 (the last brick also holds the last
        // point when that is a multiple of 8).
        let span = |a: usize| (lo[a] / BRICK).min(c[a] - 1)..=(hi[a] / BRICK).min(c[a] - 1);
        for z in span(2) {
            for y in span(1) {
                let row = (z * c[1] + y) * c[0];
                if span(0).any(|x| !flags[row + x]) {
                    return false;
                }
            }
        }
        true
    }
}

/// Min and max stored value per brick (bricks share their face points):
/// per row of bricks, the lines' elementwise range first (a loop along
/// memory that vectorises), then each brick's five columns of it.
fn ranges<T: Voxel>(data: &[T], dims: [usize; 3], count: [usize; 3]) -> Vec<(f32, f32)> {
    let [nx, ny, nz] = dims;
    let lines = || (vec![0.0f32; nx], vec![0.0f32; nx]);
    (0..count[2] * count[1])
        .into_par_iter()
        .map_init(lines, |(lo, hi), zy| {
            let (bz, by) = (zy / count[1], zy % count[1]);
            lo.fill(f32::INFINITY);
            hi.fill(f32::NEG_INFINITY);
            for z in bz * BRICK..=(bz * BRICK + BRICK).min(nz - 1) {
                for y in by * BRICK..=(by * BRICK + BRICK).min(ny - 1) {
                    let line = &data[(z * ny + y) * nx..(z * ny + y + 1) * nx];
                    for ((l, h), v) in lo.iter_mut().zip(hi.iter_mut()).zip(line) {
                        let v = v.to_f32();
                        *l = l.min(v);
                        *h = h.max(v);
                    }
                }
            }
            (0..count[0])
                .map(|bx| {
                    let (x0, x1) = (bx * BRICK, (bx * BRICK + BRICK).min(nx - 1));
                    let l = lo[x0..=x1].iter().fold(f32::INFINITY, |a, &b| a.min(b));
                    let h = hi[x0..=x1].iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b));
                    (l, h)
                })
                .collect::<Vec<_>>()
        })
        .flat_map_iter(|row| row)
        .collect()
}
