//! Per-ray empty-space skipping for the oblique march: one bit per lattice
//! point of a view's principal axis, set where the TF is *not* transparent
//! over the stored values of the 3 × 3 × 2 points that start there (two
//! planes along the axis, three points along each slice axis, clipped to
//! the lattice).
//!
//! A ray's cell between planes `m` and `m + 1` takes its eight taps from
//! the quads at its two crossings; the in-plane step per plane is at most
//! one index along either slice axis (that is what makes the axis
//! principal), so the taps lie in the block at `(m, min u, min v)` and a
//! clear bit there proves every sample of the cell transparent (they are
//! convex combinations of the taps): one bit read instead of eight voxel
//! loads and an exact test. The march checks the spread and falls back to
//! the taps where it is larger (a tie of SPEC 7's principal axis).

use crate::volume::Voxel;
use rayon::prelude::*;

/// The occupancy bits of one volume, TF and principal axis.
#[derive(Debug)]
pub struct Occupancy {
    /// Points per slice along the slice axes `(u, v)`.
    nu: usize,
    /// Bits per plane (a whole number of words, so planes build apart).
    plane_bits: usize,
    words: Vec<u64>,
}

impl Occupancy {
    /// The bits of `data` (lattice `dims`, x fastest) for principal axis
    /// `axis`; `empty(lo, hi)` says whether the TF is transparent over the
    /// stored values `lo ..= hi`, and every range with `hi <= clear_upto`
    /// must be (`i32::MIN`: none is known to be).
    pub fn build<T: Voxel>(
        data: &[T],
        dims: [usize; 3],
        axis: usize,
        clear_upto: i32,
        empty: impl Fn(i32, i32) -> bool + Sync,
    ) -> Occupancy {
        let (au, av) = slice_axes(axis);
        let strides = [1, dims[0], dims[0] * dims[1]];
        let (nu, nv, na) = (dims[au], dims[av], dims[axis]);
        let (su, sv, sa) = (strides[au], strides[av], strides[axis]);
        let plane_bits = (nu * nv).div_ceil(64) * 64;
        let mut words = vec![0u64; plane_bits / 64 * na];
        // Each worker's two range planes serve all its planes.
        let planes = || (vec![0i32; nu * nv], vec![0i32; nu * nv]);
        words.par_chunks_mut(plane_bits / 64).enumerate().for_each_init(planes, |(lo, hi), (m, plane)| {
            let next = (m + 1).min(na - 1);
            // Per point, the range over the two planes; then over three
            // points along u; then along v. Rows as slices, so that the
            // loops vectorise (along z the rows are contiguous).
            for v in 0..nv {
                let (a, b) = (m * sa + v * sv, next * sa + v * sv);
                let (ra, rb) = (&data[a..=a + (nu - 1) * su], &data[b..=b + (nu - 1) * su]);
                let (lr, hr) = (&mut lo[v * nu..(v + 1) * nu], &mut hi[v * nu..(v + 1) * nu]);
                if su == 1 {
                    for (((l, h), x), y) in lr.iter_mut().zip(hr.iter_mut()).zip(ra).zip(rb) {
                        let (x, y) = (x.to_i32(), y.to_i32());
                        (*l, *h) = (x.min(y), x.max(y));
                    }
                } else {
                    for (((l, h), x), y) in
                        lr.iter_mut().zip(hr.iter_mut()).zip(ra.iter().step_by(su)).zip(rb.iter().step_by(su))
                    {
                        let (x, y) = (x.to_i32(), y.to_i32());
                        (*l, *h) = (x.min(y), x.max(y));
                    }
                }
                window3(lr, i32::min);
                window3(hr, i32::max);
            }
            // Along v row by row, so the loop runs along memory.
            for v in 0..nv {
                rows3(lo, nu, v, i32::min);
                rows3(hi, nu, v, i32::max);
            }
            // 64 points to a word. A range up to `clear_upto` is
            // transparent without a look-up: a vectorised test settles most
            // of a volume (its air), and `empty` runs on the rest alone.
            for (w, (l, h)) in plane.iter_mut().zip(lo.chunks(64).zip(hi.chunks(64))) {
                let mut open = h.iter().enumerate().fold(0u64, |acc, (b, &h)| acc | u64::from(h > clear_upto) << b);
                let mut bits = 0u64;
                while open != 0 {
                    let b = open.trailing_zeros() as usize;
                    open &= open - 1;
                    bits |= u64::from(!empty(l[b], h[b])) << b;
                }
                *w = bits;
            }
        });
        Occupancy { nu, plane_bits, words }
    }

    /// The bytes [`Occupancy::build`] takes for `dims` and `axis`.
    pub fn bytes_for(dims: [usize; 3], axis: usize) -> usize {
        let (au, av) = slice_axes(axis);
        (dims[au] * dims[av]).div_ceil(64) * 8 * dims[axis]
    }

    /// The bytes held.
    pub fn bytes(&self) -> usize {
        self.words.len() * 8
    }

    /// Clears `on[r]` where ray `r`'s cell has a clear block bit (`plane`
    /// the cell's lower plane, `[u0, v0, u1, v1]` every ray's lower taps in
    /// the two slices), unless its taps spread further than one block
    /// covers. Branch-free: most tiles mix both kinds.
    #[inline(always)]
    pub fn clear(&self, plane: usize, taps: [&[u32]; 4], on: &mut [bool]) {
        let rays = on.len();
        let [u0, v0, u1, v1] = taps.map(|t| &t[..rays]);
        let off = plane * self.plane_bits;
        let halves: &[u32] = bytemuck::cast_slice(&self.words);
        for r in 0..rays {
            let (lu, hu) = (u0[r].min(u1[r]), u0[r].max(u1[r]));
            let (lv, hv) = (v0[r].min(v1[r]), v0[r].max(v1[r]));
            let far = (hu - lu > 1) | (hv - lv > 1);
            on[r] &= Self::bit(halves, off + lv as usize * self.nu + lu as usize) | far;
        }
    }

    /// Bit `p` (of a point in the lattice), from the words as 32-bit
    /// halves (the bits' order is the same on a little-endian CPU, and a
    /// big-endian one takes the halves the other way round). A word past the end reads as 0 rather
    /// than panicking, so that the loops over rays carry no bounds check
    /// and vectorise (masked 32-bit gathers); a point of the lattice is
    /// always in range.
    #[inline(always)]
    fn bit(halves: &[u32], p: usize) -> bool {
        let i = p / 32;
        let i = if cfg!(target_endian = "little") { i } else { i ^ 1 };
        let w = halves.get(i).copied().unwrap_or(0);
        w >> (p % 32) & 1 != 0
    }

    /// [`Occupancy::clear`] for N = 1, whose one sample is the entry
    /// slice's: the block at that slice's taps `(u, v)`.
    #[inline(always)]
    pub fn clear_one(&self, plane: usize, u: &[u32], v: &[u32], on: &mut [bool]) {
        let rays = on.len();
        let (u, v) = (&u[..rays], &v[..rays]);
        let off = plane * self.plane_bits;
        let halves: &[u32] = bytemuck::cast_slice(&self.words);
        for r in 0..rays {
            on[r] &= Self::bit(halves, off + v[r] as usize * self.nu + u[r] as usize);
        }
    }
}

/// Row `v` of `x` (rows of `nu` points) becomes `f` of itself and the next
/// two rows, clipped at the last: the rows apart, so the loop vectorises.
fn rows3(x: &mut [i32], nu: usize, v: usize, f: impl Fn(i32, i32) -> i32) {
    let (head, rest) = x.split_at_mut((v + 1) * nu);
    let row = &mut head[v * nu..];
    // The last row has none after it (and f of a value with itself is the
    // value); the one before it reads the last row twice.
    let rows = rest.len() / nu.max(1);
    if rows == 0 {
        return;
    }
    let (b, c) = (&rest[..nu], &rest[(rows.min(2) - 1) * nu..rows.min(2) * nu]);
    for ((x, &p), &q) in row.iter_mut().zip(b).zip(c) {
        *x = f(f(*x, p), q);
    }
}

/// The two lattice axes of a slice across `axis`, the faster first.
fn slice_axes(axis: usize) -> (usize, usize) {
    match axis {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    }
}

/// `x[i] = f(x[i], x[i + 1], x[i + 2])`, clipped at the end, in place
/// (each step reads only later, unchanged values).
fn window3(x: &mut [i32], f: impl Fn(i32, i32) -> i32) {
    let n = x.len();
    // The interior without clipping (a loop that vectorises), then the
    // last two points.
    for i in 0..n.saturating_sub(2) {
        x[i] = f(f(x[i], x[i + 1]), x[i + 2]);
    }
    for i in n.saturating_sub(2)..n {
        let (b, c) = (x[(i + 1).min(n - 1)], x[(i + 2).min(n - 1)]);
        x[i] = f(f(x[i], b), c);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    impl Occupancy {
        /// The bit of point `(u, v)` of plane `m`, read as the march reads it.
        fn bit_at(&self, m: usize, u: usize, v: usize) -> bool {
            Occupancy::bit(bytemuck::cast_slice(&self.words), m * self.plane_bits + v * self.nu + u)
        }
    }

    /// Every bit equals the test over its block, done point by point.
    #[test]
    fn bits_are_the_block_test() {
        for dims in [[7, 5, 6], [37, 4, 3], [3, 1, 2]] {
            bits_of(dims);
        }
    }

    fn bits_of(dims: [usize; 3]) {
        let n = dims.iter().product::<usize>();
        let data: Vec<u8> = (0..n).map(|i| ((i * 37 + i / 11) % 23) as u8).collect();
        // Transparent below 19.
        let empty = |_lo: i32, hi: i32| hi < 19;
        for axis in 0..3 {
            let occ = Occupancy::build(&data, dims, axis, i32::MIN, empty);
            assert_eq!(occ.bytes(), Occupancy::bytes_for(dims, axis));
            // The shortcut (ranges up to 18 are transparent) sets the same
            // bits, and a false one would show: with 20, points whose
            // largest value is 19 or 20 would turn clear.
            assert_eq!(Occupancy::build(&data, dims, axis, 18, empty).words, occ.words);
            assert_ne!(Occupancy::build(&data, dims, axis, 20, empty).words, occ.words);
            let (au, av) = [(1, 2), (0, 2), (0, 1)][axis];
            for m in 0..dims[axis] {
                for v in 0..dims[av] {
                    for u in 0..dims[au] {
                        let mut hi = 0;
                        for dm in 0..2 {
                            for dv in 0..3 {
                                for du in 0..3 {
                                    let mut p = [0usize; 3];
                                    p[axis] = (m + dm).min(dims[axis] - 1);
                                    p[au] = (u + du).min(dims[au] - 1);
                                    p[av] = (v + dv).min(dims[av] - 1);
                                    hi = hi.max(data[p[0] + dims[0] * (p[1] + dims[1] * p[2])] as i32);
                                }
                            }
                        }
                        assert_eq!(occ.bit_at(m, u, v), hi >= 19, "axis {axis} m {m} u {u} v {v}");
                    }
                }
            }
        }
    }
}
