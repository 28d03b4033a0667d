//! The axis march's shading gradients: central differences (SPEC 5) of
//! slabs of normalised scalars around each slice, with exact reciprocal
//! multiplies where the steps are powers of two.

use super::TileJob;
use crate::cpu::scratch::Slabs;
use crate::render::Region;
use crate::shading::gradient_component;
use crate::volume::Voxel;

/// Whether `x` is a power of two whose reciprocal is normal, so that
/// `y / x == y * (1 / x)` for every `y`.
fn power_of_two(x: f32) -> bool {
    x.is_normal() && (1.0 / x).is_normal() && x.to_bits() & 0x007f_ffff == 0
}

/// The operands `(a, b, k)` of one gradient component along an axis, so
/// that it is `(b - a) / k` ([`gradient_component`]'s cases, given whether
/// the neighbours before and after exist; `here - here = 0` where neither
/// does).
#[inline]
fn operands<'s>(
    has_a: bool,
    has_b: bool,
    a: &'s [f32],
    here: &'s [f32],
    b: &'s [f32],
    h: f32,
) -> (&'s [f32], &'s [f32], f32) {
    match (has_a, has_b) {
        (true, true) => (a, b, h + h),
        (false, true) => (here, b, h),
        (true, false) => (a, here, h),
        (false, false) => (here, here, h),
    }
}

/// `out[c][i] = (b[i] - a[i]) / k` for the three components' operands, by
/// exact reciprocal multiplies where `EXACT` (every `k` a power of two).
/// Every slice is its own argument: LLVM knows that references passed
/// directly do not alias (not those inside an array), and vectorises.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn row_differences<const EXACT: bool>(
    oc: &mut [f32],
    or: &mut [f32],
    od: &mut [f32],
    (ca, cb, kc): (&[f32], &[f32], f32),
    (ra, rb, kr): (&[f32], &[f32], f32),
    (da, db, kd): (&[f32], &[f32], f32),
) {
    let n = oc.len();
    let (ca, cb, ra, rb, da, db) = (&ca[..n], &cb[..n], &ra[..n], &rb[..n], &da[..n], &db[..n]);
    let (or, od) = (&mut or[..n], &mut od[..n]);
    if EXACT {
        let (ic, ir, id) = (1.0 / kc, 1.0 / kr, 1.0 / kd);
        for i in 0..n {
            oc[i] = (cb[i] - ca[i]) * ic;
            or[i] = (rb[i] - ra[i]) * ir;
            od[i] = (db[i] - da[i]) * id;
        }
    } else {
        for i in 0..n {
            oc[i] = (cb[i] - ca[i]) / kc;
            or[i] = (rb[i] - ra[i]) / kr;
            od[i] = (db[i] - da[i]) / kd;
        }
    }
}

impl<'a> TileJob<'a> {
    /// Normalised scalars of slice `k` over the tile plus a one-voxel
    /// border (`(w + 2) × (h + 2)`, 0 outside the lattice).
    fn fill_slab<T: Voxel>(&self, data: &[T], t: Region, k: usize, out: &mut [f32]) {
        let geo = &self.geo;
        let (w, h) = (geo.col.len, geo.row.len);
        let pw = t.width + 2;
        // Columns of the padded row that lie inside the image.
        let c0 = t.x.saturating_sub(1);
        let c1 = (t.x + t.width + 1).min(w);
        let skip = c0 + 1 - t.x; // 1 when the left border is outside
        let cs = geo.col.stride;
        for pr in 0..t.height + 2 {
            let line = &mut out[pr * pw..(pr + 1) * pw];
            let r = t.y as isize + pr as isize - 1;
            if r < 0 || r >= h as isize {
                line.fill(0.0);
                continue;
            }
            // Zeros only where the padded row leaves the image.
            line[..skip].fill(0.0);
            line[skip + (c1 - c0)..].fill(0.0);
            let base = geo.voxel(c0, r as usize, k) as isize;
            let dst = &mut line[skip..skip + (c1 - c0)];
            if cs == 1 {
                // A contiguous row: arithmetic (the lookup's own values)
                // vectorises where the lookup is a scalar gather.
                let b = base as usize;
                self.map.s_of_stored(&data[b..b + dst.len()], dst);
                continue;
            }
            match &self.luts.s_lut {
                Some((smin, lut)) => {
                    for (i, o) in dst.iter_mut().enumerate() {
                        let x = data[(base + i as isize * cs) as usize];
                        *o = lut[(x.to_i32() - smin) as usize];
                    }
                }
                None => {
                    for (i, o) in dst.iter_mut().enumerate() {
                        *o = self.s_of(self.value(data[(base + i as isize * cs) as usize]));
                    }
                }
            }
        }
    }

    /// Gradients (column, row, depth components) of the tile's rays at
    /// lattice slice `m`, from the slabs of slices `m - 1 … m + 1`.
    fn gradients<T: Voxel>(&self, data: &[T], t: Region, m: usize, slabs: &mut Slabs, g: &mut [Vec<f32>; 3]) {
        let geo = &self.geo;
        let (w, h, d) = (geo.col.len, geo.row.len, geo.depth.len);
        let (hc, hr, hd) = (geo.col.spacing as f32, geo.row.spacing as f32, geo.depth.spacing as f32);
        let lo = m.saturating_sub(1);
        let hi = (m + 1).min(d - 1);
        for k in lo..=hi {
            slabs.ensure(k, lo, |out| self.fill_slab(data, t, k, out));
        }
        let here_s = slabs.get(m);
        let prev_s = (m > 0).then(|| slabs.get(m - 1));
        let next_s = (m + 1 < d).then(|| slabs.get(m + 1));
        let pw = t.width + 2;
        let tw = t.width;
        let [gc, gr, gd] = g;
        // Divisions by a power-of-two step become exact multiplies.
        let exact = [hc, hr, hd].iter().all(|&h| power_of_two(h) && power_of_two(h + h));
        for row in 0..t.height {
            let r = t.y + row;
            let base = (row + 1) * pw + 1;
            let (here, up, down) =
                (&here_s[base..base + tw], &here_s[base - pw..base - pw + tw], &here_s[base + pw..base + pw + tw]);
            let (left, right) = (&here_s[base - 1..base - 1 + tw], &here_s[base + 1..base + 1 + tw]);
            let (prev, next) =
                (prev_s.map_or(here, |p| &p[base..base + tw]), next_s.map_or(here, |n| &n[base..base + tw]));
            let o = row * tw;
            let (oc, or, od) = (&mut gc[o..o + tw], &mut gr[o..o + tw], &mut gd[o..o + tw]);
            // One uniform case per row and slice, all three components in
            // one loop; the image's edge columns get the one-sided
            // differences after.
            let tc = (left, right, hc + hc);
            let tr = operands(r > 0, r + 1 < h, up, here, down, hr);
            let td = operands(prev_s.is_some(), next_s.is_some(), prev, here, next, hd);
            if exact {
                row_differences::<true>(oc, or, od, tc, tr, td);
            } else {
                row_differences::<false>(oc, or, od, tc, tr, td);
            }
            for (cc, c) in [(0usize, t.x), (tw - 1, t.x + tw - 1)] {
                gc[o + cc] =
                    gradient_component((c > 0).then(|| left[cc]), here[cc], (c + 1 < w).then(|| right[cc]), hc);
            }
        }
    }

    /// The gradients of cell m's two faces, in the pair `grad` (`cur`: the
    /// one holding slice m). Slice m's is reused from the cell before where
    /// `grad_slice` says it is there.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn face_gradients<'g, T: Voxel>(
        &self,
        data: &[T],
        t: Region,
        m: usize,
        slabs: &mut Slabs,
        grad: &'g mut [[Vec<f32>; 3]; 2],
        cur: usize,
        grad_slice: &mut Option<usize>,
    ) -> (&'g mut [Vec<f32>; 3], &'g mut [Vec<f32>; 3]) {
        let [ga, gb] = grad;
        let (g0, g1) = if cur == 0 { (ga, gb) } else { (gb, ga) };
        if *grad_slice != Some(m) {
            self.gradients(data, t, m, slabs, g0);
        }
        self.gradients(data, t, m + 1, slabs, g1);
        *grad_slice = Some(m + 1);
        (g0, g1)
    }
}
