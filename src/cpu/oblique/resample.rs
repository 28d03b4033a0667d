//! The oblique march's resampled slices: where each ray crosses a slice
//! (taps and bilinear weights), and the taps' values gathered there for
//! the rays that need them.

use crate::cpu::bricks::BRICK;
use crate::render::camera::{bilinear, inside, tap};
use crate::render::Region;
use crate::volume::Voxel;
use glam::Vec3A;

use super::lanes::{fill, grow, LANES};
use super::perspective::PerRay;
use super::ObliqueJob;

/// One resampled slice of a tile.
#[derive(Default)]
pub(super) struct Resampled {
    /// View-order slice index held (`usize::MAX`: none).
    pub(super) k: usize,
    /// Bilinear value per ray (scaled, not normalised).
    pub(super) val: Vec<f32>,
    /// True where the crossing lies on the slice.
    pub(super) inside: Vec<bool>,
    /// Smallest and largest stored value of the four taps per ray.
    pub(super) lo: Vec<f32>,
    pub(super) hi: Vec<f32>,
    /// Linear index of the lower tap, and the weights along u and v.
    pub(super) base: Vec<usize>,
    pub(super) fu: Vec<f32>,
    pub(super) fv: Vec<f32>,
    /// Lower tap indices along u and v.
    pub(super) u: Vec<u32>,
    pub(super) v: Vec<u32>,
    /// True where `val`, `lo` and `hi` hold the ray's taps.
    pub(super) have: Vec<bool>,
    /// The (u, v) part of the linear index of the brick holding the taps.
    pub(super) brick: Vec<u32>,
    /// Lattice gradients of the slice over the box of the tile's taps
    /// (corner `gbox.0, gbox.1`, size `gbox.2 × gbox.3`, row-major),
    /// computed when rays first need them: neighbouring rays share taps.
    /// A SIMD vector each, so that a ray reads a tap's gradient in one load
    /// and interpolates its components together.
    pub(super) gcache: Vec<Vec3A>,
    pub(super) gbox: (usize, usize, usize, usize),
    /// Per box row, the span of points `[lo, hi)` computed in `gcache`
    /// (empty where `lo >= hi`).
    pub(super) done: Vec<(usize, usize)>,
    /// Per box row, the span a cell's rays need.
    pub(super) want: Vec<(usize, usize)>,
}

impl Resampled {
    /// Sizes the buffers for `rays` rays padded to `padded`; the padding
    /// rays lie on no slice, with taps at the lattice's first point.
    pub(super) fn size(&mut self, rays: usize, padded: usize) {
        self.k = usize::MAX;
        self.val.resize(padded, 0.0);
        self.inside.resize(padded, false);
        self.lo.resize(padded, 0.0);
        self.hi.resize(padded, 0.0);
        self.base.resize(padded, 0);
        self.fu.resize(padded, 0.0);
        self.fv.resize(padded, 0.0);
        self.u.resize(padded, 0);
        self.v.resize(padded, 0);
        self.have.resize(padded / LANES, false);
        self.brick.resize(padded, 0);
        self.inside[rays..].fill(false);
        self.base[rays..].fill(0);
        self.u[rays..].fill(0);
        self.v[rays..].fill(0);
        self.fu[rays..].fill(0.0);
        self.fv[rays..].fill(0.0);
        self.brick[rays..].fill(0);
    }
}

/// Where one slice's lattice points lie in the volume and the lattice.
pub(super) struct PlaneAt {
    /// Linear index of the slice's first point (the volume's own plane).
    pub(super) base: usize,
    /// Linear-index steps along the plane's u and v axes.
    pub(super) su: usize,
    pub(super) sv: usize,
    /// Points along u and v.
    pub(super) nu: usize,
    pub(super) nv: usize,
    /// The whole lattice's plane.
    pub(super) plane: usize,
    /// The plane is neither face of the lattice along the principal axis.
    pub(super) interior: bool,
}

/// An integer-valued f32 of magnitude below 2^22 as i32, by its bits
/// after adding 1.5·2^23 (whose ulp is 1): `x as i32` saturates, which
/// costs a NaN and range check per value in the hot loop. Used only for
/// the stored values of integer volumes (at most 16 bits).
#[inline(always)]
pub(super) fn small_int(x: f32) -> i32 {
    const ROUND: f32 = 12_582_912.0;
    (x + ROUND).to_bits() as i32 - ROUND.to_bits() as i32
}

/// A non-negative integer-valued f64 below 2^31 as u32, by its bits after
/// adding 1.5·2^52 (whose ulp is 1), so the loop that locates taps
/// vectorises (`as u32` saturates, a check per value).
#[inline(always)]
fn index_of(x: f64) -> u32 {
    const ROUND: f64 = 6_755_399_441_055_744.0;
    (x + ROUND).to_bits() as u32
}

/// A non-negative integer-valued f64 below 2^52 as usize, by its bits
/// after adding 2^52 (whose ulp is 1).
#[inline(always)]
fn big_index_of(x: f64) -> usize {
    const TWO52: f64 = 4_503_599_627_370_496.0;
    ((x + TWO52).to_bits() & ((1u64 << 52) - 1)) as usize
}

/// One row's outputs of [`ObliqueJob::locate`].
struct RowOut<'r> {
    us: &'r mut [u32],
    vs: &'r mut [u32],
    ins: &'r mut [bool],
    fus: &'r mut [f32],
    fvs: &'r mut [f32],
    bases: &'r mut [usize],
}

/// The inside flags, taps and weights of one row's crossings `crossing(c)`
/// on a slice of `nu × nv` points whose strides (as f64) and plane offset
/// are `(su, sv, plane)`.
#[inline(always)]
fn locate_row(
    out: RowOut,
    (nu, nv): (usize, usize),
    (suf, svf, planef): (f64, f64, f64),
    crossing: impl Fn(usize) -> (f64, f64),
) {
    let RowOut { us, vs, ins, fus, fvs, bases } = out;
    let w = us.len();
    let (vs, ins, fus, fvs, bases) = (&mut vs[..w], &mut ins[..w], &mut fus[..w], &mut fvs[..w], &mut bases[..w]);
    for c in 0..w {
        let (u, v) = crossing(c);
        ins[c] = inside(u, nu) & inside(v, nv);
        let (iu, fu) = tap(u, nu);
        let (iv, fv) = tap(v, nv);
        fus[c] = fu;
        fvs[c] = fv;
        us[c] = index_of(iu);
        vs[c] = index_of(iv);
        // The linear index in f64 (exact: integers below 2^53), so this
        // loop has no integer multiply by lane.
        bases[c] = big_index_of(iu.mul_add(suf, iv.mul_add(svf, planef)));
    }
}

impl<'a> ObliqueJob<'a> {
    /// Normalised scalar of the voxel at linear index `i`.
    #[inline]
    pub(super) fn s_at<T: Voxel>(&self, data: &[T], i: usize) -> f32 {
        match &self.tables.s_lut {
            Some((lo, lut)) => lut[(data[i].to_i32() - lo) as usize],
            None => self.s_of(self.value_f32(data[i].to_f32())),
        }
    }

    /// Locates the crossings of the tile's rays with view-order slice `k`:
    /// inside flags, taps and weights (the taps are gathered on demand, by
    /// [`ObliqueJob::gather`]).
    #[inline(always)]
    pub(super) fn locate(&self, t: Region, k: usize, out: &mut Resampled, per: Option<&PerRay>) {
        let o = self.o;
        let (nu, nv) = o.plane_dims();
        let (au, av) = o.plane_axes;
        let (su, sv) = (self.strides[au], self.strides[av]);
        let plane = self.local_plane(k) * self.strides[o.axis];
        out.k = k;
        let w = t.width;
        let (mut umin, mut umax, mut vmin, mut vmax) = (usize::MAX, 0, usize::MAX, 0);
        let (base, sc, sr) = (o.base[k], o.step_col, o.step_row);
        let (planef, suf, svf) = (plane as f64, su as f64, sv as f64);
        for row in 0..t.height {
            let o0 = row * w;
            let j = (t.y + row) as f64;
            // Crossings (float64, the shared formula of `Oblique::crossing`)
            // and taps, in loops without gathers so that they vectorise.
            let (us, vs) = (&mut out.u[o0..o0 + w], &mut out.v[o0..o0 + w]);
            let (ins, fus, fvs) = (&mut out.inside[o0..o0 + w], &mut out.fu[o0..o0 + w], &mut out.fv[o0..o0 + w]);
            let bases = &mut out.base[o0..o0 + w];
            let row_out = RowOut { us, vs, ins, fus, fvs, bases };
            // One loop per kind of crossing: a match inside kept the loop
            // from vectorising (the orthographic rows ran scalar f64).
            match per {
                // Each ray's own crossing (perspective).
                Some(p) => locate_row(row_out, (nu, nv), (suf, svf, planef), |c| p.crossing(o0 + c, k)),
                None => locate_row(row_out, (nu, nv), (suf, svf, planef), |c| {
                    let i = (t.x + c) as f64;
                    (i.mul_add(sc[0], j.mul_add(sr[0], base[0])), i.mul_add(sc[1], j.mul_add(sr[1], base[1])))
                }),
            }
        }
        // The bricks of the taps, where the occupancy bits do not stand in.
        if self.skipping && self.occupancy_bits().is_none() {
            let (bsu, bsv) = (self.brick_stride[au] as u32, self.brick_stride[av] as u32);
            let rays = t.width * t.height;
            let (us, vs, bricks) = (&out.u[..rays], &out.v[..rays], &mut out.brick[..rays]);
            for r in 0..rays {
                bricks[r] = us[r] / BRICK as u32 * bsu + vs[r] / BRICK as u32 * bsv;
            }
        }
        if self.shading {
            for r in 0..t.width * t.height {
                let (iu, iv) = (out.u[r] as usize, out.v[r] as usize);
                (umin, umax, vmin, vmax) = (umin.min(iu), umax.max(iu), vmin.min(iv), vmax.max(iv));
            }
        }
        out.have.fill(false);
        if self.shading {
            let (gw, gh) = ((umax + 2).min(nu) - umin, (vmax + 2).min(nv) - vmin);
            out.gbox = (umin, vmin, gw, gh);
            fill(&mut out.done, gh, (0, 0));
            grow(&mut out.gcache, gw * gh);
        }
    }

    /// Gathers the four taps in slice `out.k` of group `g`'s rays: their
    /// values and, where `ranges` (the exact test's), their ranges (once per
    /// slice).
    #[inline(always)]
    pub(super) fn gather_group<T: Voxel>(&self, data: &[T], out: &mut Resampled, g: usize, ranges: bool) {
        if out.have[g] {
            return;
        }
        // The choice made once per group, not per lane.
        if ranges {
            self.gather_lanes::<T, true>(data, out, g);
        } else {
            self.gather_lanes::<T, false>(data, out, g);
        }
        out.have[g] = true;
    }

    /// [`ObliqueJob::gather_group`] without ranges for each of the groups
    /// `live`. A function of its own: the loop is scalar, and inlined into
    /// the march it ran short of registers (reloads from the stack on
    /// every lane).
    #[inline(never)]
    pub(super) fn gather_groups<T: Voxel>(&self, data: &[T], out: &mut Resampled, live: &[u32]) {
        for &g in live {
            self.gather_group(data, out, g as usize, false);
        }
    }

    /// [`ObliqueJob::gather_group`]'s taps, with their ranges if `RANGES`.
    #[inline(always)]
    fn gather_lanes<T: Voxel, const RANGES: bool>(&self, data: &[T], out: &mut Resampled, g: usize) {
        let (du, dv) = self.tap_steps;
        let lanes = g * LANES..(g + 1) * LANES;
        let (base, fu, fv) = (&out.base[lanes.clone()], &out.fu[lanes.clone()], &out.fv[lanes.clone()]);
        let (val, lo, hi) = (&mut out.val[lanes.clone()], &mut out.lo[lanes.clone()], &mut out.hi[lanes]);
        for l in 0..LANES {
            let b = base[l];
            let (x00, x10, x01, x11) =
                (data[b].to_f32(), data[b + du].to_f32(), data[b + dv].to_f32(), data[b + du + dv].to_f32());
            // Plain comparisons: voxels are never NaN (SPEC 1).
            let min = |a: f32, b: f32| if a < b { a } else { b };
            let max = |a: f32, b: f32| if a > b { a } else { b };
            if RANGES {
                lo[l] = min(min(x00, x10), min(x01, x11));
                hi[l] = max(max(x00, x10), max(x01, x11));
            }
            let (v00, v10, v01, v11) = if self.map_scaled() {
                (self.value_f32(x00), self.value_f32(x10), self.value_f32(x01), self.value_f32(x11))
            } else {
                (x00, x10, x01, x11)
            };
            val[l] = bilinear(v00, v10, v01, v11, fu[l], fv[l]);
        }
    }

    /// Where slice `s.k`'s lattice points lie, for [`ObliqueJob::gradient_row`].
    pub(super) fn plane_at(&self, s: &Resampled) -> PlaneAt {
        let o = self.o;
        let (nu, nv) = o.plane_dims();
        let plane = o.plane(s.k);
        PlaneAt {
            base: self.local_plane(s.k) * self.strides[o.axis],
            su: self.strides[o.plane_axes.0],
            sv: self.strides[o.plane_axes.1],
            nu,
            nv,
            plane,
            interior: plane > 0 && plane + 1 < o.dims[o.axis],
        }
    }
}
