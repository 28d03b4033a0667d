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
/// memory in the stored type, with plain comparisons so that it vectorises:
/// voxels are never NaN, SPEC 1), then each brick's five columns of it.
fn ranges<T: Voxel + PartialOrd>(data: &[T], dims: [usize; 3], count: [usize; 3]) -> Vec<(f32, f32)> {
    let [nx, ny, nz] = dims;
    let lines = || (Vec::with_capacity(nx), Vec::with_capacity(nx));
    (0..count[2] * count[1])
        .into_par_iter()
        .map_init(lines, |(lo, hi): &mut (Vec<T>, Vec<T>), zy| {
            let (bz, by) = (zy / count[1], zy % count[1]);
            let line = |z: usize, y: usize| &data[(z * ny + y) * nx..(z * ny + y + 1) * nx];
            let (z0, y0) = (bz * BRICK, by * BRICK);
            lo.clear();
            lo.extend_from_slice(line(z0, y0));
            hi.clear();
            hi.extend_from_slice(line(z0, y0));
            for z in z0..=(z0 + BRICK).min(nz - 1) {
                for y in y0..=(y0 + BRICK).min(ny - 1) {
                    for ((l, h), &v) in lo.iter_mut().zip(hi.iter_mut()).zip(line(z, y)) {
                        *l = if v < *l { v } else { *l };
                        *h = if v > *h { v } else { *h };
                    }
                }
            }
            (0..count[0])
                .map(|bx| {
                    let (x0, x1) = (bx * BRICK, (bx * BRICK + BRICK).min(nx - 1));
                    let l = lo[x0..=x1].iter().fold(lo[x0], |a, &b| if b < a { b } else { a });
                    let h = hi[x0..=x1].iter().fold(hi[x0], |a, &b| if b > a { b } else { a });
                    (l.to_f32(), h.to_f32())
                })
                .collect::<Vec<_>>()
        })
        .flat_map_iter(|row| row)
        .collect()
}
