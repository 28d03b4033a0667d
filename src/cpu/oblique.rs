//! The CPU renderer's oblique march (SPEC 7, the paper's shear-image
//! order): per tile of rays, each slice is resampled bilinearly at the
//! rays' crossings (values, and lattice gradients where shading), then each
//! cell's N samples are interpolated between the two resampled slices,
//! classified, corrected with the view's cell length `L`, shaded along the
//! view direction and composited. Structure of arrays over the tile's rays,
//! as the axis march; every ray's arithmetic is independent of the tiling,
//! so images are bit-identical for any thread count.

use super::classify::TfSegments;
use super::kernels::{composite, shade_light};
use crate::correction::{classic_fast, ctf_p_f32, ctf_quadratic_p_f32, Correction};
use crate::render::camera::{bilinear, inside, tap};
use crate::render::{Normalise, Oblique, Region, RenderParams, ERT_THRESHOLD};
use crate::shading::{gradient_component, Phong};
use crate::tf::TransferFunction;
use crate::volume::{Scaling, Volume, Voxel};

/// One resampled slice of a tile.
#[derive(Default)]
struct Resampled {
    /// View-order slice index held (`usize::MAX`: none).
    k: usize,
    /// Bilinear value per ray (scaled, not normalised).
    val: Vec<f32>,
    /// True where the crossing lies on the slice.
    inside: Vec<bool>,
    /// Smallest and largest of the four taps' values per ray.
    lo: Vec<f32>,
    hi: Vec<f32>,
    /// Lattice index of the lower tap along u and v, and the weights.
    tap: Vec<(u32, u32, f32, f32)>,
    /// Gradient (x, y, z) per ray, valid when `grad_k == k`.
    grad: [Vec<f32>; 3],
    grad_k: usize,
}

impl Resampled {
    fn size(&mut self, rays: usize) {
        self.k = usize::MAX;
        self.grad_k = usize::MAX;
        self.val.resize(rays, 0.0);
        self.inside.resize(rays, false);
        self.lo.resize(rays, 0.0);
        self.hi.resize(rays, 0.0);
        self.tap.resize(rays, (0, 0, 0.0, 0.0));
        for g in self.grad.iter_mut() {
            g.resize(rays, 0.0);
        }
    }
}

/// Per-worker scratch of the oblique march.
#[derive(Default)]
pub struct ObliqueScratch {
    slices: [Resampled; 2],
    bufs: Samples,
}

/// The samples of a cell and the accumulators, structure of arrays.
#[derive(Default)]
struct Samples {
    sr: Vec<f32>,
    sg: Vec<f32>,
    sb: Vec<f32>,
    sa: Vec<f32>,
    live: Vec<bool>,
    s: Vec<f32>,
    idx: Vec<u32>,
    cell: Vec<f32>,
    ir: Vec<f32>,
    ig: Vec<f32>,
    ib: Vec<f32>,
    tt: Vec<f32>,
}

/// Everything a tile of an oblique frame needs, shared by all workers.
pub struct ObliqueJob<'a> {
    o: &'a Oblique,
    tf: &'a TransferFunction,
    seg: TfSegments,
    norm: Normalise,
    lo32: f32,
    inv32: f32,
    step: bool,
    scaling: Option<Scaling>,
    n: usize,
    mode: Correction,
    l: f32,
    shading: bool,
    phong: Phong,
    light: [f32; 3],
    ert: bool,
    skipping: bool,
    /// Lattice strides of x, y, z.
    strides: [usize; 3],
    /// Normalised scalar per stored integer value (from `.0`), for the
    /// gradients of integer volumes.
    s_lut: Option<(i32, Vec<f32>)>,
}

impl<'a> ObliqueJob<'a> {
    /// Prepares a job for `o`.
    pub fn new(
        vol: &Volume,
        tf: &'a TransferFunction,
        p: &RenderParams,
        o: &'a Oblique,
        norm: Normalise,
    ) -> ObliqueJob<'a> {
        let [x, y, _] = vol.dims();
        let mut job = ObliqueJob {
            o,
            tf,
            seg: TfSegments::new(tf),
            norm,
            lo32: norm.lo as f32,
            inv32: if norm.hi != norm.lo { (1.0 / (norm.hi - norm.lo)) as f32 } else { 0.0 },
            step: norm.hi == norm.lo,
            scaling: vol.scaling(),
            n: p.oversample,
            mode: p.correction,
            l: o.l as f32,
            shading: p.shading,
            phong: p.phong,
            light: o.dir.to_array().map(|c| c as f32),
            ert: p.ert,
            skipping: p.skipping,
            strides: [1, x, x * y],
            s_lut: None,
        };
        if job.shading {
            if let Some((lo, hi)) = vol.integer_range() {
                if ((hi - lo) as usize) < 1 << 16 {
                    let lut = (lo..=hi).map(|v| job.s_of(job.value_f32(v as f32))).collect();
                    job.s_lut = Some((lo, lut));
                }
            }
        }
        job
    }

    #[inline]
    fn value_f32(&self, x: f32) -> f32 {
        match self.scaling {
            Some(s) => s.slope * x + s.inter,
            None => x,
        }
    }

    #[inline]
    fn s_of(&self, v: f32) -> f32 {
        if self.step {
            if v > self.lo32 {
                1.0
            } else {
                0.0
            }
        } else {
            ((v - self.lo32) * self.inv32).clamp(0.0, 1.0)
        }
    }

    /// Normalised scalar of the voxel at linear index `i`.
    #[inline]
    fn s_at<T: Voxel>(&self, data: &[T], i: usize) -> f32 {
        match &self.s_lut {
            Some((lo, lut)) => lut[(data[i].to_i32() - lo) as usize],
            None => self.s_of(self.value_f32(data[i].to_f32())),
        }
    }

    /// SPEC 5's gradient of `s` at lattice point `p` (x, y, z).
    fn lattice_gradient<T: Voxel>(&self, data: &[T], p: [usize; 3]) -> [f32; 3] {
        let dims = self.o.dims;
        let i = p[0] * self.strides[0] + p[1] * self.strides[1] + p[2] * self.strides[2];
        let here = self.s_at(data, i);
        std::array::from_fn(|a| {
            let st = self.strides[a];
            let prev = (p[a] > 0).then(|| self.s_at(data, i - st));
            let next = (p[a] + 1 < dims[a]).then(|| self.s_at(data, i + st));
            gradient_component(prev, here, next, self.o.spacing[a] as f32)
        })
    }

    /// Resamples view-order slice `k` at the crossings of the tile's rays.
    fn resample<T: Voxel>(&self, data: &[T], t: Region, k: usize, out: &mut Resampled) {
        let o = self.o;
        let (nu, nv) = o.plane_dims();
        let (au, av) = o.plane_axes;
        let (su, sv) = (self.strides[au], self.strides[av]);
        let plane = o.plane(k) * self.strides[o.axis];
        out.k = k;
        for row in 0..t.height {
            for c in 0..t.width {
                let r = row * t.width + c;
                let (u, v) = o.crossing(k, t.x + c, t.y + row);
                let ins = inside(u, nu) && inside(v, nv);
                out.inside[r] = ins;
                if !ins {
                    out.val[r] = 0.0;
                    continue;
                }
                let (iu, fu) = tap(u, nu);
                let (iv, fv) = tap(v, nv);
                let du = if nu > 1 { su } else { 0 };
                let dv = if nv > 1 { sv } else { 0 };
                let b = plane + iu * su + iv * sv;
                let q = |i: usize| self.value_f32(data[i].to_f32());
                let (v00, v10, v01, v11) = (q(b), q(b + du), q(b + dv), q(b + du + dv));
                out.val[r] = bilinear(v00, v10, v01, v11, fu, fv);
                out.lo[r] = v00.min(v10).min(v01.min(v11));
                out.hi[r] = v00.max(v10).max(v01.max(v11));
                out.tap[r] = (iu as u32, iv as u32, fu, fv);
            }
        }
    }

    /// The gradients at the crossings of slice `out.k` (bilinear in the
    /// lattice gradients), once per slice.
    fn gradients<T: Voxel>(&self, data: &[T], out: &mut Resampled) {
        if out.grad_k == out.k {
            return;
        }
        let o = self.o;
        let (nu, nv) = o.plane_dims();
        let (au, av) = o.plane_axes;
        let m = o.plane(out.k);
        let [gx, gy, gz] = &mut out.grad;
        for r in 0..out.val.len() {
            if !out.inside[r] {
                (gx[r], gy[r], gz[r]) = (0.0, 0.0, 0.0);
                continue;
            }
            let (iu, iv, fu, fv) = out.tap[r];
            let (iu, iv) = (iu as usize, iv as usize);
            let (iu1, iv1) = ((iu + 1).min(nu - 1), (iv + 1).min(nv - 1));
            let at = |u: usize, v: usize| {
                let mut p = [0usize; 3];
                p[o.axis] = m;
                p[au] = u;
                p[av] = v;
                self.lattice_gradient(data, p)
            };
            let (g00, g10, g01, g11) = (at(iu, iv), at(iu1, iv), at(iu, iv1), at(iu1, iv1));
            let g = |a: usize| bilinear(g00[a], g10[a], g01[a], g11[a], fu, fv);
            (gx[r], gy[r], gz[r]) = (g(0), g(1), g(2));
        }
        out.grad_k = out.k;
    }

    /// True when the TF is transparent over the values `[lo, hi]`.
    fn empty(&self, lo: f32, hi: f32) -> bool {
        let a = self.norm.s_f64(lo as f64);
        let b = self.norm.s_f64(hi as f64);
        self.tf.max_opacity(a.min(b), a.max(b)) == 0.0
    }

    /// Renders one tile; returns its pixels and the ray-cells skipped.
    pub fn run<T: Voxel>(&self, data: &[T], t: Region, scratch: &mut ObliqueScratch) -> (Vec<[f32; 4]>, u64) {
        let rays = t.width * t.height;
        let n = self.n;
        for s in scratch.slices.iter_mut() {
            s.size(rays);
        }
        let sc = &mut scratch.bufs;
        for v in [&mut sc.sr, &mut sc.sg, &mut sc.sb, &mut sc.sa] {
            v.clear();
            v.resize(rays * n, 0.0);
        }
        for v in [&mut sc.ir, &mut sc.ig, &mut sc.ib, &mut sc.s] {
            v.clear();
            v.resize(rays, 0.0);
        }
        sc.tt.clear();
        sc.tt.resize(rays, 1.0);
        sc.live.resize(rays, false);
        sc.idx.resize(rays, 0);
        sc.cell.resize(n, 0.0);
        let slices = self.o.slices();
        let mut skipped = 0u64;
        if slices >= 2 {
            self.resample(data, t, 0, &mut scratch.slices[0]);
        }
        for k in 0..slices.saturating_sub(1) {
            if self.ert && k % 4 == 0 && sc.tt.iter().all(|&x| x < ERT_THRESHOLD) {
                break;
            }
            // Slice k is in one buffer; slice k + 1 goes into the other.
            let [s0, s1] = &mut scratch.slices;
            let (front, back) = if k % 2 == 0 { (s0, s1) } else { (s1, s0) };
            self.resample(data, t, k + 1, back);
            // Rays whose cell lies on both slices, and their value range.
            let (mut lo, mut hi, mut any) = (f32::INFINITY, f32::NEG_INFINITY, false);
            for r in 0..rays {
                let live = front.inside[r] && back.inside[r];
                sc.live[r] = live;
                if live {
                    any = true;
                    lo = lo.min(front.lo[r]).min(back.lo[r]);
                    hi = hi.max(front.hi[r]).max(back.hi[r]);
                }
            }
            if !any || (self.skipping && self.empty(lo, hi)) {
                skipped += rays as u64;
                continue;
            }
            self.classify(&front.val, &back.val, rays, sc);
            self.correct(rays, sc);
            if self.shading {
                self.gradients(data, front);
                self.gradients(data, back);
                shade_light(
                    n,
                    rays,
                    &front.grad,
                    &back.grad,
                    self.light,
                    &self.phong,
                    &mut sc.sr,
                    &mut sc.sg,
                    &mut sc.sb,
                );
            }
            composite(
                n, rays, self.ert, &sc.sr, &sc.sg, &sc.sb, &sc.sa, &mut sc.ir, &mut sc.ig, &mut sc.ib, &mut sc.tt,
            );
        }
        let px = (0..rays).map(|i| [sc.ir[i], sc.ig[i], sc.ib[i], 1.0 - sc.tt[i]]).collect();
        (px, skipped)
    }

    /// Classifies the N samples of every ray's cell; rays off the lattice
    /// get α = 0 (which composites to nothing, bit for bit).
    fn classify(&self, v0: &[f32], v1: &[f32], rays: usize, sc: &mut Samples) {
        let n = self.n;
        let seg = &self.seg;
        let last = seg.base.len() - 1;
        let (s, idx) = (&mut sc.s[..rays], &mut sc.idx[..rays]);
        for j in 0..n {
            let w = j as f32 / n as f32;
            let o = j * rays;
            for i in 0..rays {
                s[i] = self.s_of(w.mul_add(v1[i] - v0[i], v0[i]));
            }
            idx.fill(0);
            for &b in &seg.breaks {
                for i in 0..rays {
                    idx[i] += (s[i] >= b) as u32;
                }
            }
            let (r, g, b, a) =
                (&mut sc.sr[o..o + rays], &mut sc.sg[o..o + rays], &mut sc.sb[o..o + rays], &mut sc.sa[o..o + rays]);
            for i in 0..rays {
                let k = (idx[i] as usize).min(last);
                let (base, sl) = (seg.base[k], seg.slope[k]);
                let d = s[i] - seg.start[k];
                r[i] = sl[0].mul_add(d, base[0]);
                g[i] = sl[1].mul_add(d, base[1]);
                b[i] = sl[2].mul_add(d, base[2]);
                a[i] = if sc.live[i] { sl[3].mul_add(d, base[3]) } else { 0.0 };
            }
        }
    }

    /// SPEC 4 with the view's `L` on every ray's cell.
    fn correct(&self, rays: usize, sc: &mut Samples) {
        let (n, l) = (self.n, self.l);
        if n == 1 && l == 1.0 {
            return;
        }
        match self.mode {
            Correction::None => {}
            Correction::Classic => {
                let e = l / n as f32;
                for a in sc.sa[..n * rays].iter_mut() {
                    *a = classic_fast(*a, e);
                }
            }
            Correction::Ctf | Correction::CtfQuadratic => {
                for i in 0..rays {
                    if !sc.live[i] || sc.sa[i] <= 0.0 {
                        // A transparent entry sample: p = 0 (SPEC 4).
                        for j in 0..n {
                            sc.sa[j * rays + i] = 0.0;
                        }
                        continue;
                    }
                    for j in 0..n {
                        sc.cell[j] = sc.sa[j * rays + i];
                    }
                    let p = if self.mode == Correction::Ctf {
                        ctf_p_f32(&sc.cell, l)
                    } else {
                        ctf_quadratic_p_f32(&sc.cell, l)
                    };
                    for j in 0..n {
                        let a = &mut sc.sa[j * rays + i];
                        *a = (p * *a).clamp(0.0, 1.0);
                    }
                }
            }
        }
    }
}
