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
    /// (brick `b` along an axis holds points `4b ..= 4b + 4`), in the
    /// volume's own type: 1/32 of the volume's size whatever the type.
    range: Ranges,
}

/// Per-brick ranges in the stored type.
#[derive(Debug)]
enum Ranges {
    U8(Vec<(u8, u8)>),
    U16(Vec<(u16, u16)>),
    I16(Vec<(i16, i16)>),
    F32(Vec<(f32, f32)>),
}

/// [`Bricks::flags`] over one type's ranges.
fn flags_of<T: Voxel>(range: &[(T, T)], empty: impl Fn(f32, f32) -> bool + Sync) -> Vec<bool> {
    range.par_iter().map(|&(lo, hi)| empty(lo.to_f32(), hi.to_f32())).collect()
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
            Voxels::U8(v) => Ranges::U8(ranges(v, dims, count)),
            Voxels::U16(v) => Ranges::U16(ranges(v, dims, count)),
            Voxels::I16(v) => Ranges::I16(ranges(v, dims, count)),
            Voxels::F32(v) => Ranges::F32(ranges(v, dims, count)),
        };
        Bricks { count, range }
    }

    /// One flag per brick: `empty(lo, hi)` over its range.
    pub fn flags(&self, empty: impl Fn(f32, f32) -> bool + Sync) -> Vec<bool> {
        match &self.range {
            Ranges::U8(r) => flags_of(r, empty),
            Ranges::U16(r) => flags_of(r, empty),
            Ranges::I16(r) => flags_of(r, empty),
            Ranges::F32(r) => flags_of(r, empty),
        }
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

/// Min and max stored value per brick (bricks share their face points).
/// One task per slab of bricks along z walks its five planes' lines in
/// memory order (each plane one long stream, which the prefetchers
/// follow; a brick row's 25 short lines at a time ran at a third of the
/// speed): each line's elementwise range over the planes, folded into the
/// brick row it belongs to (a row on a brick boundary into both), each
/// finished brick row then reduced per brick. Plain comparisons, so that
/// the loops vectorise (voxels are never NaN, SPEC 1).
fn ranges<T: Voxel + PartialOrd>(data: &[T], dims: [usize; 3], count: [usize; 3]) -> Vec<(T, T)> {
    let [nx, ny, nz] = dims;
    let fold = |lo: &mut [T], hi: &mut [T], l: &[T], h: &[T]| {
        for (((a, b), &x), &y) in lo.iter_mut().zip(hi.iter_mut()).zip(l).zip(h) {
            *a = if x < *a { x } else { *a };
            *b = if y > *b { y } else { *b };
        }
    };
    let finish = |lo: &[T], hi: &[T], out: &mut Vec<(T, T)>| {
        out.extend((0..count[0]).map(|bx| {
            let (x0, x1) = (bx * BRICK, (bx * BRICK + BRICK).min(nx - 1));
            let l = lo[x0..=x1].iter().fold(lo[x0], |a, &b| if b < a { b } else { a });
            let h = hi[x0..=x1].iter().fold(hi[x0], |a, &b| if b > a { b } else { a });
            (l, h)
        }));
    };
    (0..count[2])
        .into_par_iter()
        .map_init(
            || (Vec::new(), Vec::new()),
            |(zl, zh): &mut (Vec<T>, Vec<T>), bz| {
                let (z0, z1) = (bz * BRICK, (bz * BRICK + BRICK).min(nz - 1));
                let plane = |z: usize| &data[z * ny * nx..(z + 1) * ny * nx];
                let mut out = Vec::with_capacity(count[1] * count[0]);
                // The planes' elementwise range, one long stream per plane
                // (into buffers kept by the worker: fresh ones were page
                // faults for every slab).
                zl.clear();
                zl.extend_from_slice(plane(z0));
                zh.clear();
                zh.extend_from_slice(plane(z0));
                for z in z0 + 1..=z1 {
                    fold(zl, zh, plane(z), plane(z));
                }
                let (mut rl, mut rh) = (Vec::with_capacity(nx), Vec::with_capacity(nx));
                for by in 0..count[1] {
                    let (y0, y1) = (by * BRICK, (by * BRICK + BRICK).min(ny - 1));
                    rl.clear();
                    rl.extend_from_slice(&zl[y0 * nx..(y0 + 1) * nx]);
                    rh.clear();
                    rh.extend_from_slice(&zh[y0 * nx..(y0 + 1) * nx]);
                    for y in y0 + 1..=y1 {
                        fold(&mut rl, &mut rh, &zl[y * nx..(y + 1) * nx], &zh[y * nx..(y + 1) * nx]);
                    }
                    finish(&rl, &rh, &mut out);
                }
                out
            },
        )
        .flat_map_iter(|rows| rows)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each brick's range by brute force over its points.
    fn brute(data: &[i16], dims: [usize; 3], count: [usize; 3]) -> Vec<(i16, i16)> {
        let mut out = vec![];
        let pts = |b: usize, n: usize| b * BRICK..=(b * BRICK + BRICK).min(n - 1);
        for bz in 0..count[2] {
            for by in 0..count[1] {
                for bx in 0..count[0] {
                    let (mut lo, mut hi) = (i16::MAX, i16::MIN);
                    for z in pts(bz, dims[2]) {
                        for y in pts(by, dims[1]) {
                            for x in pts(bx, dims[0]) {
                                let v = data[(z * dims[1] + y) * dims[0] + x];
                                lo = lo.min(v);
                                hi = hi.max(v);
                            }
                        }
                    }
                    out.push((lo, hi));
                }
            }
        }
        out
    }

    #[test]
    fn ranges_match_brute_force_for_every_remainder() {
        let mut seed = 7u32;
        for dims in [[1, 1, 1], [1, 6, 2], [5, 5, 5], [9, 4, 13], [6, 9, 8], [17, 12, 3], [2, 21, 6]] {
            let data: Vec<i16> = (0..dims.iter().product())
                .map(|_| {
                    seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    (seed >> 16) as i16
                })
                .collect();
            let count = dims.map(bricks_along);
            assert_eq!(ranges(&data, dims, count), brute(&data, dims, count), "dims {dims:?}");
        }
    }
}
