//! The oblique march's shading gradients: SPEC 5's lattice gradients of
//! each slice over the box of a tile's taps, computed where rays need
//! them, then interpolated bilinearly at the rays' crossings.

use crate::cpu::scalar::StoredUser;
use crate::shading::gradient_component;
use crate::volume::Voxel;
use glam::Vec3A;

use super::lanes::{fill, LANES};
use super::resample::{PlaneAt, Resampled};
use super::ObliqueJob;

/// `g[a][q]`: the gradient at the crossing of ray `dense[q]`, bilinear in
/// the lattice gradients `gc` (box `gbox`, computed wherever the ray takes
/// from the cell) of its four taps, 0 where it takes nothing (`on`);
/// `taps`: every ray's lower taps and weights along u and v, on a plane of
/// `nu × nv` points. A tap's gradient is one load, its components
/// interpolated together.
#[allow(clippy::type_complexity)]
fn bilinear_gradients(
    gc: &[Vec3A],
    (u0, v0, gw, gh): (usize, usize, usize, usize),
    (nu, nv): (usize, usize),
    (us, vs, fus, fvs): (&[u32], &[u32], &[f32], &[f32]),
    dense: &[u32],
    on: &[bool],
    g: &mut [Vec<f32>; 3],
) {
    let gc = &gc[..gw * gh];
    let last = gc.len() - 1;
    let [ox, oy, oz] = g;
    for (q, &r) in dense.iter().enumerate() {
        let r = r as usize;
        let (iu, iv) = (us[r] as usize, vs[r] as usize);
        let (iu1, iv1) = ((iu + 1).min(nu - 1), (iv + 1).min(nv - 1));
        // Clamped into the box for a ray that takes nothing: its taps may
        // lie outside the box.
        let c = |u: usize, v: usize| v.wrapping_sub(v0).wrapping_mul(gw).wrapping_add(u.wrapping_sub(u0)).min(last);
        let x = lerp_gradients(gc, [c(iu, iv), c(iu1, iv), c(iu, iv1), c(iu1, iv1)], fus[r], fvs[r], on[r]);
        (ox[q], oy[q], oz[q]) = (x.x, x.y, x.z);
    }
}

/// The gradient bilinear in the lattice gradients `gc[taps]` (lower,
/// along u, along v, both) with weights `fu, fv`: [`bilinear`]'s
/// operations on the three components at once; 0 where the ray takes
/// nothing (`live` false: it may have read points never computed).
#[inline(always)]
fn lerp_gradients(gc: &[Vec3A], taps: [usize; 4], fu: f32, fv: f32, live: bool) -> Vec3A {
    let [p00, p10, p01, p11] = taps.map(|c| gc[c]);
    let (fu, fv) = (Vec3A::splat(fu), Vec3A::splat(fv));
    let a = fu.mul_add(p10 - p00, p00);
    let b = fu.mul_add(p11 - p01, p01);
    let x = fv.mul_add(b - a, a);
    if live {
        x
    } else {
        Vec3A::ZERO
    }
}

/// [`bilinear_gradients`] where the dense lanes are whole groups, `live`
/// (lane `q` is ray `live[q / 8]·8 + q % 8`): a group's taps are
/// contiguous, so their indices are worked out eight at a time.
#[allow(clippy::type_complexity)]
fn bilinear_gradients_of_groups(
    gc: &[Vec3A],
    (u0, v0, gw, gh): (usize, usize, usize, usize),
    (nu, nv): (usize, usize),
    (us, vs, fus, fvs): (&[u32], &[u32], &[f32], &[f32]),
    live: &[u32],
    on: &[bool],
    g: &mut [Vec<f32>; 3],
) {
    let gc = &gc[..gw * gh];
    let last = gc.len() - 1;
    let [ox, oy, oz] = g;
    let (ox, oy, oz) = (&mut ox[..live.len() * LANES], &mut oy[..live.len() * LANES], &mut oz[..live.len() * LANES]);
    for (k, &gi) in live.iter().enumerate() {
        let lanes = gi as usize * LANES..(gi as usize + 1) * LANES;
        let (u, v, fu, fv, on) =
            (&us[lanes.clone()], &vs[lanes.clone()], &fus[lanes.clone()], &fvs[lanes.clone()], &on[lanes]);
        // The lower tap's index in the box and the steps to the upper ones
        // (0 at the plane's last point, as `tap` clamps), as wrapping
        // arithmetic: a ray that takes nothing may have taps outside it.
        let c00: [usize; LANES] = std::array::from_fn(|l| {
            (v[l] as usize).wrapping_sub(v0).wrapping_mul(gw).wrapping_add((u[l] as usize).wrapping_sub(u0))
        });
        let du: [usize; LANES] = std::array::from_fn(|l| usize::from((u[l] as usize) + 1 < nu));
        let dv: [usize; LANES] = std::array::from_fn(|l| if (v[l] as usize) + 1 < nv { gw } else { 0 });
        let (ox, oy, oz) = (
            &mut ox[k * LANES..(k + 1) * LANES],
            &mut oy[k * LANES..(k + 1) * LANES],
            &mut oz[k * LANES..(k + 1) * LANES],
        );
        for l in 0..LANES {
            let c = |d: usize| c00[l].wrapping_add(d).min(last);
            let x = lerp_gradients(gc, [c(0), c(du[l]), c(dv[l]), c(du[l] + dv[l])], fu[l], fv[l], on[l]);
            (ox[l], oy[l], oz[l]) = (x.x, x.y, x.z);
        }
    }
}

impl<'a> ObliqueJob<'a> {
    /// SPEC 5's gradient of `s` at the lattice point with linear index `i`
    /// and coordinates `p`. Inside the lattice, central differences with
    /// the reciprocal of `2h` (the last bit may differ from SPEC 5's
    /// division: far inside SPEC 9's tolerance); one-sided at the faces.
    #[inline]
    fn lattice_gradient<T: Voxel>(&self, data: &[T], i: usize, p: [usize; 3]) -> [f32; 3] {
        let dims = self.o.dims;
        let st = self.strides;
        if (0..3).all(|a| p[a] > 0 && p[a] + 1 < dims[a]) {
            return self.inner_gradient(data, i);
        }
        let here = self.s_at(data, i);
        std::array::from_fn(|a| {
            let prev = (p[a] > 0).then(|| self.s_at(data, i - st[a]));
            let next = (p[a] + 1 < dims[a]).then(|| self.s_at(data, i + st[a]));
            gradient_component(prev, here, next, self.o.spacing[a] as f32)
        })
    }

    /// [`ObliqueJob::lattice_gradient`] at a point inside the lattice:
    /// central differences, spelled out per axis (closures over the axis
    /// compiled to calls in the loops that run this per point), the table
    /// looked up once, not per tap.
    #[inline(always)]
    fn inner_gradient<T: Voxel>(&self, data: &[T], i: usize) -> [f32; 3] {
        let (st, inv) = (self.strides, self.inv_2h);
        match &self.tables.s_lut {
            Some((lo, lut)) => {
                let s = |j: usize| lut[(data[j].to_i32() - lo) as usize];
                [
                    (s(i + st[0]) - s(i - st[0])) * inv[0],
                    (s(i + st[1]) - s(i - st[1])) * inv[1],
                    (s(i + st[2]) - s(i - st[2])) * inv[2],
                ]
            }
            None => {
                let s = |j: usize| self.s_at(data, j);
                [
                    (s(i + st[0]) - s(i - st[0])) * inv[0],
                    (s(i + st[1]) - s(i - st[1])) * inv[1],
                    (s(i + st[2]) - s(i - st[2])) * inv[2],
                ]
            }
        }
    }

    /// The lattice gradients of slice `s.k` at box points `a..b` of box
    /// row `row`; `at` is the slice's [`PlaneAt`].
    pub(super) fn gradient_row<T: Voxel>(
        &self,
        data: &[T],
        s: &mut Resampled,
        at: &PlaneAt,
        row: usize,
        a: usize,
        b: usize,
    ) {
        let (u0, v0, _, _) = s.gbox;
        let v = v0 + row;
        // Where u runs along x, the row's inner points are consecutive
        // voxels and so are each of their six neighbours: runs of scalars.
        if at.su == 1 && at.interior && v > 0 && v + 1 < at.nv {
            let fa = a.max(usize::from(u0 == 0));
            let fb = b.min(at.nu - 1 - u0);
            if fa < fb {
                self.gradient_points(data, s, at, row, a, fa);
                self.gradient_run(data, s, at, row, fa, fb);
                self.gradient_points(data, s, at, row, fb, b);
                return;
            }
        }
        self.gradient_points(data, s, at, row, a, b);
    }

    /// [`ObliqueJob::gradient_row`] for points `a..b` whose lattice points
    /// lie inside the lattice along a u axis that is x: central
    /// differences of runs of scalars (the arithmetic of
    /// [`ObliqueJob::lattice_gradient`]: the scalar of a stored value is
    /// the table's entry, the differences and their scaling the same).
    fn gradient_run<T: Voxel>(&self, data: &[T], s: &mut Resampled, at: &PlaneAt, row: usize, a: usize, b: usize) {
        const W: usize = 8;
        let (u0, v0, gw, _) = s.gbox;
        let (st, inv) = (self.strides, self.inv_2h);
        // The box row's inner points, [lo, hi) (a..b lies within them).
        let (lo, hi) = (usize::from(u0 == 0), gw.min(at.nu - 1 - u0));
        // A box row of fewer inner points: point by point (the same
        // arithmetic, so the same values).
        if hi < lo + W {
            return self.gradient_points(data, s, at, row, a, b);
        }
        // Blocks of W inner points, the last moved back to end at `hi`:
        // spans are short, and the vectorised loops over a run of any
        // length spent most of their time in their remainders. The points
        // computed beyond a..b are inner ones too, given the same values
        // as by any other block.
        struct Blocks<'a, T> {
            data: &'a [T],
            gc: &'a mut [Vec3A],
            // Linear index of the box row's point 0; the end of its inner
            // points; the points asked for.
            i0: usize,
            hi: usize,
            a_b: (usize, usize),
            st: [usize; 3],
            inv: [f32; 3],
        }
        impl<T: Voxel> StoredUser<T> for Blocks<'_, T> {
            type Out = ();
            #[inline(always)]
            fn run(self, s_of: impl Fn(T) -> f32 + Copy) {
                let (hi, (a, b), st) = (self.hi, self.a_b, self.st);
                let mut x = a;
                while x < b {
                    let c0 = x.min(hi - W);
                    let i = self.i0 + c0;
                    let d: [[f32; W]; 3] = std::array::from_fn(|axis| {
                        let (p, m) =
                            (&self.data[i + st[axis]..i + st[axis] + W], &self.data[i - st[axis]..i - st[axis] + W]);
                        std::array::from_fn(|l| (s_of(p[l]) - s_of(m[l])) * self.inv[axis])
                    });
                    for (l, g) in self.gc[c0..c0 + W].iter_mut().enumerate() {
                        *g = Vec3A::new(d[0][l], d[1][l], d[2][l]);
                    }
                    x = c0 + W;
                }
            }
        }
        self.map.with_stored(Blocks {
            data,
            gc: &mut s.gcache[row * gw..(row + 1) * gw],
            i0: at.base + u0 + (v0 + row) * at.sv,
            hi,
            a_b: (a, b),
            st,
            inv,
        });
    }

    /// [`ObliqueJob::gradient_row`] point by point.
    fn gradient_points<T: Voxel>(&self, data: &[T], s: &mut Resampled, at: &PlaneAt, row: usize, a: usize, b: usize) {
        let (u0, v0, gw, _) = s.gbox;
        let v = v0 + row;
        let inner_row = at.interior && v > 0 && v + 1 < at.nv;
        for x in a..b {
            let u = u0 + x;
            let i = at.base + u * at.su + v * at.sv;
            let g = if inner_row && u > 0 && u + 1 < at.nu {
                self.inner_gradient(data, i)
            } else {
                // The whole lattice's point (for the faces).
                let o = self.o;
                let mut p = [0usize; 3];
                p[o.plane_axes.0] = u;
                p[o.plane_axes.1] = v;
                p[o.axis] = at.plane;
                self.lattice_gradient(data, i, p)
            };
            s.gcache[row * gw + x] = Vec3A::from_array(g);
        }
    }

    /// The gradients at slice `s.k`'s crossings of the rays `dense` (into
    /// `g`, 0 where the ray does not take from the cell; `live`: the groups
    /// with a ray that does): bilinear in the lattice gradients of the four
    /// taps. The lattice gradients the rays need are computed first, once
    /// per slice, as a span of whole box rows (a span per row grows to
    /// cover what each cell needs): the loops hold no test per point or
    /// ray that would mispredict.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn slice_gradients<T: Voxel>(
        &self,
        data: &[T],
        s: &mut Resampled,
        live: &[u32],
        dense: &[u32],
        on: &[bool],
        g: &mut [Vec<f32>; 3],
    ) {
        let at = self.plane_at(s);
        let (u0, v0, _, gh) = s.gbox;
        let (nu, nv) = (at.nu, at.nv);
        fill(&mut s.want, gh, (usize::MAX, 0));
        let want = &mut s.want[..gh];
        // Per live group, the box of its live rays' taps, as a span of
        // each box row it covers: a group's neighbouring rays share most
        // rows, so this computes few points more than their union, at a
        // few updates per group instead of two per ray.
        for &gi in live {
            let lanes = gi as usize * LANES..(gi as usize + 1) * LANES;
            let (us, vs, ons) = (&s.u[lanes.clone()], &s.v[lanes.clone()], &on[lanes]);
            // An idle lane (whose taps may lie outside the box) counts as
            // an empty box, without a branch.
            let (mut ulo, mut uhi, mut vlo, mut vhi) = (u32::MAX, 0, u32::MAX, 0);
            for l in 0..LANES {
                let idle = (!ons[l] as u32).wrapping_neg();
                (ulo, uhi) = (ulo.min(us[l] | idle), uhi.max(us[l] & !idle));
                (vlo, vhi) = (vlo.min(vs[l] | idle), vhi.max(vs[l] & !idle));
            }
            if ulo > uhi {
                continue;
            }
            // The live rays' taps lie in the box (it spans all the tile's).
            let (a, b) = (ulo as usize - u0, (uhi as usize + 1).min(nu - 1) + 1 - u0);
            let (r0, r1) = (vlo as usize - v0, (vhi as usize + 1).min(nv - 1) - v0);
            for w in &mut want[r0..=r1] {
                *w = (w.0.min(a), w.1.max(b));
            }
        }
        for row in 0..gh {
            let ((lo, hi), (dlo, dhi)) = (s.want[row], s.done[row]);
            if lo >= hi {
                continue;
            }
            if dlo >= dhi {
                self.gradient_row(data, s, &at, row, lo, hi);
                s.done[row] = (lo, hi);
                continue;
            }
            // Keep the row's computed points one span: fill any gap too.
            let (nlo, nhi) = (lo.min(dlo), hi.max(dhi));
            if nlo < dlo {
                self.gradient_row(data, s, &at, row, nlo, dlo);
            }
            if nhi > dhi {
                self.gradient_row(data, s, &at, row, dhi, nhi);
            }
            s.done[row] = (nlo, nhi);
        }
        let taps = (&s.u[..], &s.v[..], &s.fu[..], &s.fv[..]);
        // Whole groups (where every lane of the live groups is dense, the
        // dense lanes are those groups' in order, whatever the mode).
        if dense.len() == live.len() * LANES {
            bilinear_gradients_of_groups(&s.gcache, s.gbox, (nu, nv), taps, live, on, g);
        } else {
            bilinear_gradients(&s.gcache, s.gbox, (nu, nv), taps, dense, on, g);
        }
    }
}
