//! The CPU renderer's per-ray march (SPEC 10–12): perspective views, crop
//! boxes and clip planes, and the projection modes, for any view.
//!
//! Each ray is marched on its own from its plan ([`RaySetup::plan`]): the
//! crossing of each plane in float64, the slice resampled bilinearly at it
//! (value, and the lattice gradient where shading), the cell's N samples
//! interpolated between two crossings in float32, the removed ones made
//! transparent before the correction with the ray's own `L`, shaded along
//! the ray and composited; or their scalars reduced to the largest, the
//! smallest or the mean. A ray's arithmetic depends on nothing but the
//! ray, so the image is bit-identical for any thread count.
//!
//! Skipping never changes a bit: cells outside the ray's kept interval
//! hold no kept sample; a composite cell whose taps span only transparent
//! values is passed over (its samples would all have opacity 0); a `mip`
//! cell whose taps cannot exceed the running maximum (by a margin that
//! covers float32 rounding) likewise, and a ray whose maximum reached 1
//! stops (`minip` the mirror image).

use super::classify::TfSegments;
use super::scalar::ScalarMap;
use crate::correction::{classic_fast, correct_cell_f32, Correction};
use crate::render::camera::{bilinear, inside, tap};
use crate::render::rays::{RayPlan, RaySetup};
use crate::render::{Blend, LatticePart, Normalise, Region, RenderParams, ERT_THRESHOLD};
use crate::shading::{gradient_component, shade_light, Phong};
use crate::tables::transparent_runs;
use crate::tf::TransferFunction;
use crate::volume::{Volume, Voxel};
use std::sync::Arc;

/// A margin on normalised scalars that covers float32 interpolation
/// overshooting its taps by an ulp or two (`mip` / `minip` skipping).
const SKIP_MARGIN: f32 = 1e-6;

/// Per-worker scratch: one cell's samples.
#[derive(Default)]
pub struct RaysScratch {
    alphas: Vec<f32>,
    cols: Vec<[f32; 3]>,
    /// The tile's rays.
    rays: Vec<RayState>,
}

/// A ray's crossing of one plane, resampled.
#[derive(Clone, Copy, Default)]
struct Crossing {
    inside: bool,
    /// Bilinear (scaled) value.
    value: f32,
    /// Smallest and largest of the four taps (stored values).
    lo: f32,
    hi: f32,
    /// Gradient (x, y, z), where shading.
    grad: [f32; 3],
}

/// Everything a tile of a per-ray frame needs, shared by all workers.
pub struct RaysJob<'a> {
    r: &'a RaySetup,
    tf: &'a TransferFunction,
    seg: TfSegments,
    map: ScalarMap,
    n: usize,
    mode: Correction,
    shading: bool,
    phong: Phong,
    ert: bool,
    skipping: bool,
    blend: Blend,
    /// The volume's strides of x, y, z (a slab's own, for a slab).
    strides: [usize; 3],
    /// The whole lattice's plane that is the volume's first along the
    /// principal axis (0 but for a slab): the rays, crossings and the
    /// gradients' faces are the lattice's, the data the volume's.
    plane0: usize,
    /// The lattice cells (between planes `c` and `c + 1`) to march.
    cells: (usize, usize),
    /// Write the raw reductions of the projection modes (sort-last).
    partial: bool,
    spacing: [f32; 3],
    /// Integer volumes (skipping): per stored value v (from `.0`), the
    /// largest h with the TF transparent over all of `[v, h]`.
    zero_upto: Option<Arc<Runs>>,
}

/// Per stored value v (from `.0`), the largest h with the TF transparent
/// over all of `[v, h]` ([`transparent_runs`]).
pub type Runs = (i32, Vec<i32>);

impl<'a> RaysJob<'a> {
    /// Prepares a job for `r` on `vol`, the lattice's part `part`
    /// ([`RenderParams::rays_part`]); `cached`: the runs table of an earlier
    /// frame of the same volume, TF and normalisation.
    pub fn new(
        vol: &Volume,
        tf: &'a TransferFunction,
        p: &RenderParams,
        r: &'a RaySetup,
        part: LatticePart,
        norm: Normalise,
        cached: Option<Arc<Runs>>,
    ) -> RaysJob<'a> {
        let [x, y, _] = vol.dims();
        let mut job = RaysJob {
            r,
            tf,
            seg: TfSegments::new(tf),
            map: ScalarMap::new(norm, vol.scaling()),
            n: p.oversample,
            mode: p.correction,
            shading: p.shading && r.blend == Blend::Composite,
            phong: p.phong,
            ert: p.ert && r.blend == Blend::Composite,
            skipping: p.skipping,
            blend: r.blend,
            strides: [1, x, x * y],
            plane0: part.0,
            cells: part.1,
            partial: p.partial,
            spacing: r.o.spacing.map(|h| h as f32),
            zero_upto: None,
        };
        if job.skipping && job.blend == Blend::Composite {
            if let Some((lo, hi)) = vol.integer_range().filter(|(lo, hi)| hi - lo <= 1 << 16) {
                job.zero_upto = cached
                    .filter(|c| c.0 == lo)
                    .or_else(|| Some(Arc::new((lo, transparent_runs(lo, hi, |a, b| job.empty_exact(a, b))))));
            }
        }
        job
    }

    /// The runs table this job built or was given, for the next frame.
    pub fn runs(&self) -> Option<Arc<Runs>> {
        self.zero_upto.clone()
    }

    /// True when the TF is transparent over the scaled values `[lo, hi]`,
    /// exactly (the arithmetic from value to scalar is monotone).
    fn empty_exact(&self, lo: f32, hi: f32) -> bool {
        let a = self.map.s(self.map.value(lo)) as f64;
        let b = self.map.s(self.map.value(hi)) as f64;
        self.tf.max_opacity(a.min(b), a.max(b)) == 0.0
    }

    /// [`RaysJob::empty_exact`] by the runs table where it has the range
    /// (stored values, unscaled).
    #[inline]
    fn empty(&self, lo: f32, hi: f32) -> bool {
        if let Some((zlo, runs)) = self.zero_upto.as_deref() {
            let i = lo as i32 - zlo;
            if i >= 0 && (i as usize) < runs.len() {
                return runs[i as usize] >= hi as i32;
            }
        }
        self.empty_exact(lo, hi)
    }

    /// Normalised scalar of the stored value at linear index `i`.
    #[inline]
    fn s_at<T: Voxel>(&self, data: &[T], i: usize) -> f32 {
        self.map.s(self.map.value(data[i].to_f32()))
    }

    /// SPEC 5's gradient at lattice point `q` (x, y, z).
    fn lattice_gradient<T: Voxel>(&self, data: &[T], q: [usize; 3]) -> [f32; 3] {
        let dims = self.r.o.dims;
        let mut local = q;
        local[self.r.o.axis] -= self.plane0;
        let i = local[0] * self.strides[0] + local[1] * self.strides[1] + local[2] * self.strides[2];
        let here = self.s_at(data, i);
        std::array::from_fn(|a| {
            let st = self.strides[a];
            let prev = (q[a] > 0).then(|| self.s_at(data, i - st));
            let next = (q[a] + 1 < dims[a]).then(|| self.s_at(data, i + st));
            gradient_component(prev, here, next, self.spacing[a])
        })
    }

    /// The ray's crossing of the entry plane of its cell `k`, resampled.
    #[inline]
    fn crossing<T: Voxel>(&self, data: &[T], plan: &RayPlan, k: usize) -> Crossing {
        let o = &self.r.o;
        let q = plan.crossing(k);
        let (au, av) = o.plane_axes;
        let (nu, nv) = o.plane_dims();
        let (u, v) = (q[au], q[av]);
        if !(inside(u, nu) && inside(v, nv)) {
            return Crossing::default();
        }
        let (iu, fu) = tap(u, nu);
        let (iv, fv) = tap(v, nv);
        let (iu, iv, m) = (iu as usize, iv as usize, plan.plane(k));
        let (su, sv) = (self.strides[au], self.strides[av]);
        let du = if nu > 1 { su } else { 0 };
        let dv = if nv > 1 { sv } else { 0 };
        let b = (m - self.plane0) * self.strides[o.axis] + iu * su + iv * sv;
        let raw = [data[b].to_f32(), data[b + du].to_f32(), data[b + dv].to_f32(), data[b + du + dv].to_f32()];
        let val = raw.map(|x| self.map.value(x));
        let (lo, hi) = min_max(raw);
        let mut c =
            Crossing { inside: true, value: bilinear(val[0], val[1], val[2], val[3], fu, fv), lo, hi, grad: [0.0; 3] };
        if self.shading {
            let at = |du: usize, dv: usize| {
                let mut p = [0usize; 3];
                p[o.axis] = m;
                p[au] = (iu + du).min(nu - 1);
                p[av] = (iv + dv).min(nv - 1);
                self.lattice_gradient(data, p)
            };
            let g = [at(0, 0), at(1, 0), at(0, 1), at(1, 1)];
            c.grad = std::array::from_fn(|x| bilinear(g[0][x], g[1][x], g[2][x], g[3][x], fu, fv));
        }
        c
    }

    /// The normalised scalars at the ends of the range of a cell's taps.
    #[inline]
    fn s_range(&self, c0: &Crossing, c1: &Crossing) -> (f32, f32) {
        let (lo, hi) = (c0.lo.min(c1.lo), c0.hi.max(c1.hi));
        let (a, b) = (self.map.s(self.map.value(lo)), self.map.s(self.map.value(hi)));
        (a.min(b), a.max(b))
    }

    /// The ray's cells `[k0, k1)` to march: those that can keep a sample,
    /// within the lattice cells of the part (a ray's cells between planes
    /// `c0` and `c1` are consecutive).
    fn march_cells(&self, plan: &RayPlan) -> (usize, usize) {
        let (k0, k1) = plan.kept_cells();
        let (c0, c1) = (self.cells.0 as isize, self.cells.1 as isize);
        let m0 = plan.m0 as isize;
        // Cell k's lower plane: m0 + k (step +1) or m0 - k - 1 (step -1).
        let (lo, hi) = if plan.step > 0 { (c0 - m0, c1 - m0) } else { (m0 - c1, m0 - c0) };
        let clamp = |x: isize| x.clamp(0, plan.cells as isize) as usize;
        let (a, b) = (k0.max(clamp(lo)), k1.min(clamp(hi)));
        (a, b.max(a))
    }

    /// A ray's state at its start.
    fn start(&self, i: usize, j: usize) -> RayState {
        let plan = self.r.plan(i, j);
        let (k0, k1) = self.march_cells(&plan);
        let l = plan.l as f32;
        RayState {
            plan,
            cells: (k0, k1),
            light: plan.light.to_array().map(|x| x as f32),
            l,
            exponent: l / self.n as f32,
            acc: [0.0; 3],
            t: 1.0,
            best: None,
            sum: 0.0,
            count: 0,
            next: None,
            done: k0 >= k1,
        }
    }

    /// Cell `k` of the ray `st` (within its cells, not done).
    #[inline]
    fn cell<T: Voxel>(&self, data: &[T], st: &mut RayState, k: usize, sc: &mut RaysScratch) {
        let n = self.n;
        let thr = if self.ert { ERT_THRESHOLD } else { 0.0 };
        if st.t < thr {
            st.done = true;
            return;
        }
        let plan = &st.plan;
        let c0 = match st.next {
            Some((kk, c)) if kk == k => c,
            _ => self.crossing(data, plan, k),
        };
        if !c0.inside {
            st.next = None;
            return;
        }
        let c1 = self.crossing(data, plan, k + 1);
        st.next = Some((k + 1, c1));
        if !c1.inside {
            return;
        }
        if self.skipping {
            let skip = match (self.blend, st.best) {
                (Blend::Composite, _) => self.empty(c0.lo.min(c1.lo), c0.hi.max(c1.hi)),
                (Blend::Mip, Some(b)) => self.s_range(&c0, &c1).1 + SKIP_MARGIN < b,
                (Blend::Minip, Some(b)) => self.s_range(&c0, &c1).0 - SKIP_MARGIN > b,
                _ => false,
            };
            if skip {
                return;
            }
        }
        let cut = !self.r.cuts.is_empty();
        let kept = |jj: usize| !cut || plan.keeps(k, jj, n);
        if self.blend != Blend::Composite {
            // Values are monotone along a cell (and so are their scalars,
            // in float32 too): the extremes are at its first and last
            // sample, where the cell keeps all of them.
            // (The count is of every kept sample, the ends standing for all.)
            let ends = [0, n - 1];
            let all = matches!(self.blend, Blend::Mip | Blend::Minip) && (!cut || (kept(0) && kept(n - 1)));
            let samples: &mut dyn Iterator<Item = usize> =
                if all { &mut ends[..n.min(2)].iter().copied() } else { &mut (0..n).filter(|&jj| kept(jj)) };
            if all {
                st.count += n;
            }
            for jj in samples {
                let w = jj as f32 / n as f32;
                let s = self.map.s(w.mul_add(c1.value - c0.value, c0.value));
                st.sum += s as f64;
                st.count += usize::from(!all);
                st.best = Some(match (st.best, self.blend) {
                    (None, _) => s,
                    (Some(b), Blend::Minip) => b.min(s),
                    (Some(b), _) => b.max(s),
                });
            }
            let done = match (self.blend, st.best) {
                (Blend::Mip, Some(b)) => b >= 1.0,
                (Blend::Minip, Some(b)) => b <= 0.0,
                _ => false,
            };
            st.done = done && self.skipping;
            return;
        }
        for jj in 0..n {
            let w = jj as f32 / n as f32;
            let s = self.map.s(w.mul_add(c1.value - c0.value, c0.value));
            let rgba = self.seg.eval(s);
            sc.alphas[jj] = if kept(jj) { rgba[3] } else { 0.0 };
            let rgb = [rgba[0], rgba[1], rgba[2]];
            sc.cols[jj] = if self.shading {
                let g = std::array::from_fn(|x| w.mul_add(c1.grad[x] - c0.grad[x], c0.grad[x]));
                shade_light(rgb, g, st.light, &self.phong)
            } else {
                rgb
            };
        }
        match self.mode {
            Correction::Classic if n > 1 || st.l != 1.0 => {
                for a in sc.alphas.iter_mut() {
                    *a = classic_fast(*a, st.exponent);
                }
            }
            _ => correct_cell_f32(self.mode, &mut sc.alphas, st.l),
        }
        for jj in 0..n {
            if st.t < thr {
                st.done = true;
                return;
            }
            let a = sc.alphas[jj];
            for (x, c) in st.acc.iter_mut().zip(sc.cols[jj]) {
                *x = (st.t * a).mul_add(c, *x);
            }
            st.t *= 1.0 - a;
        }
    }

    /// A finished ray's pixel.
    fn pixel(&self, st: &RayState) -> [f32; 4] {
        let (best, sum, count) = (st.best, st.sum, st.count);
        match self.blend {
            Blend::Composite => [st.acc[0], st.acc[1], st.acc[2], 1.0 - st.t],
            Blend::Average if self.partial => [sum as f32, count as f32, 0.0, 0.0],
            _ if self.partial => [best.unwrap_or(0.0), count as f32, 0.0, 0.0],
            _ if count == 0 => [0.0; 4],
            blend => {
                let v = if blend == Blend::Average { (sum / count as f64) as f32 } else { best.unwrap_or(0.0) };
                self.seg.projection_pixel(v)
            }
        }
    }
}

/// One ray of a tile, marched in step with the others.
struct RayState {
    plan: RayPlan,
    /// Its cells to march, `[k0, k1)`.
    cells: (usize, usize),
    light: [f32; 3],
    l: f32,
    /// `L / N` (the classic correction's exponent).
    exponent: f32,
    acc: [f32; 3],
    t: f32,
    best: Option<f32>,
    sum: f64,
    count: usize,
    /// The crossing of the next cell's entry plane, where resampled.
    next: Option<(usize, Crossing)>,
    /// Terminated (early termination, or a projection that cannot change).
    done: bool,
}

/// The smallest and largest of four values (never NaN).
#[inline]
fn min_max(v: [f32; 4]) -> (f32, f32) {
    (v[0].min(v[1]).min(v[2].min(v[3])), v[0].max(v[1]).max(v[2].max(v[3])))
}

impl super::March for RaysJob<'_> {
    type Scratch = RaysScratch;
    fn run<T: Voxel>(&self, data: &[T], t: Region, sc: &mut RaysScratch, px: &mut Vec<[f32; 4]>) -> u64 {
        // The tile's rays cell by cell, in step: each cell's slices are
        // read by all of them at once (one ray after the other went
        // through the whole depth between neighbours' reads, and waited on
        // memory). Each ray's arithmetic is its own, in its own order.
        let mut rays = std::mem::take(&mut sc.rays);
        rays.clear();
        rays.extend(
            (t.y..t.y + t.height)
                .flat_map(|j| (t.x..t.x + t.width).map(move |i| (i, j)))
                .map(|(i, j)| self.start(i, j)),
        );
        sc.alphas.resize(self.n, 0.0);
        sc.cols.resize(self.n, [0.0; 3]);
        let last = rays.iter().map(|r| r.cells.1).max().unwrap_or(0);
        let first = rays.iter().map(|r| r.cells.0).min().unwrap_or(0);
        for k in first..last {
            for st in rays.iter_mut().filter(|st| !st.done && (st.cells.0..st.cells.1).contains(&k)) {
                self.cell(data, st, k, sc);
            }
        }
        px.clear();
        px.extend(rays.iter().map(|st| self.pixel(st)));
        sc.rays = rays;
        0
    }
}
