//! Empty-space skipping in the oblique march: the exact transparency test
//! over a range of stored values, and the brick and tile tests built on it.

use crate::render::camera::SLICE_EPS;
use crate::render::Region;

use super::perspective::PerRay;
use super::resample::{small_int, Resampled};
use super::ObliqueJob;

impl<'a> ObliqueJob<'a> {
    /// True when the TF is transparent over the stored values `[lo, hi]`.
    #[inline]
    pub(super) fn empty(&self, lo: f32, hi: f32) -> bool {
        if let Some((zlo, runs)) = &self.tables.zero_upto {
            let i = small_int(lo) - zlo;
            if i >= 0 && (i as usize) < runs.len() {
                return runs[i as usize] >= small_int(hi);
            }
        }
        self.empty_exact(lo, hi)
    }

    /// [`ObliqueJob::empty`] by the TF's exact maximum opacity, over the
    /// float32 scalars of the ends (every f32 sample between them has its
    /// scalar between those: the arithmetic is monotone).
    pub(super) fn empty_exact(&self, lo: f32, hi: f32) -> bool {
        let a = self.s_of(self.value_f32(lo)) as f64;
        let b = self.s_of(self.value_f32(hi)) as f64;
        self.tf.max_opacity(a.min(b), a.max(b)) == 0.0
    }

    /// True when the brick holding ray `r`'s taps in slice `s` is
    /// transparent; `plane_part` is the brick index's part along the
    /// principal axis (of the cell's lower plane). Taps `i0, i0 + 1` both
    /// lie in brick `i0 / 8` (and `i0 ≤ n - 2` keeps it in range).
    #[inline(always)]
    pub(super) fn brick_clear(&self, s: &Resampled, r: usize, plane_part: usize) -> bool {
        match &self.tables.flags {
            Some(flags) => flags[s.brick[r] as usize + plane_part],
            None => false,
        }
    }

    /// True when no ray of tile `t` can take a sample of cell `k`: its
    /// crossings miss a slice, or every brick their taps can touch is
    /// transparent. The crossings are affine in the pixel, so the tile's
    /// four corners bound them.
    #[inline(always)]
    pub(super) fn tile_cell_empty(&self, t: Region, k: usize, per: Option<&PerRay>) -> bool {
        let o = self.o;
        let (nu, nv) = o.plane_dims();
        let (mut umin, mut umax, mut vmin, mut vmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        let (x1, y1) = (t.x + t.width - 1, t.y + t.height - 1);
        // At N = 1 a cell's one sample is its entry face's value: only
        // slice k's taps matter (slice k + 1 need only be reached).
        let used: &[usize] = if self.n == 1 { &[k] } else { &[k, k + 1] };
        // A perspective tile's crossings of a plane are a projective image
        // of its pixels (the rays' components along the axis keep their
        // sign): its corners bound them too.
        let w = t.width;
        let corners =
            [(t.x, t.y, 0), (x1, t.y, w - 1), (t.x, y1, (t.height - 1) * w), (x1, y1, (t.height - 1) * w + w - 1)];
        for &kk in used {
            for (i, j, q) in corners {
                let (u, v) = match per {
                    Some(p) => p.crossing(q, kk),
                    None => o.crossing(kk, i, j),
                };
                umin = umin.min(u);
                umax = umax.max(u);
                vmin = vmin.min(v);
                vmax = vmax.max(v);
            }
        }
        // A margin of 1e-6 index units covers the rounding of a ray's own
        // crossing against the corners'.
        let m = 1e-6 + SLICE_EPS;
        if umax < -m || vmax < -m || umin > (nu - 1) as f64 + m || vmin > (nv - 1) as f64 + m {
            return true;
        }
        let (Some(bricks), Some(flags)) = (self.bricks, &self.tables.flags) else {
            return false;
        };
        let span = |lo: f64, hi: f64, n: usize| {
            let top = (n - 1) as f64;
            let a = (lo - 1e-6).clamp(0.0, top).floor() as usize;
            let b = ((hi + 1e-6).clamp(0.0, top).floor() as usize + 1).min(n - 1);
            (a, b)
        };
        let (mut lo, mut hi) = ([0usize; 3], [0usize; 3]);
        let (au, av) = o.plane_axes;
        (lo[au], hi[au]) = span(umin, umax, nu);
        (lo[av], hi[av]) = span(vmin, vmax, nv);
        let (m0, m1) = (self.local_plane(k), if self.n == 1 { self.local_plane(k) } else { self.local_plane(k + 1) });
        (lo[o.axis], hi[o.axis]) = (m0.min(m1), m0.max(m1));
        bricks.all_flagged(flags, lo, hi)
    }
}
