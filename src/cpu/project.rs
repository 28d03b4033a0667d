//! SPEC 12's projection modes along an axis (a MIP along +z, say), with
//! or without a crop box: the column march that reads each voxel once.
//!
//! Along an axis every crossing is a lattice point, so a cell's samples
//! are `fma(j/N, v1 - v0, v0)` of two voxels. Their scalars are monotone in
//! the value (SPEC 1's map rises, or falls for `hi < lo`, in float32 too),
//! and along a cell monotone in `j`: a cell's extreme scalars are at its
//! first and last sample, and a ray's largest and smallest scalar those of
//! its largest and smallest sample value. So `mip` and `minip` track two
//! values per ray and classify once; `average` sums every sample's scalar.
//! The result is the per-ray march's ([`super::rays`]) bit for bit for
//! `mip` and `minip` where that march's crossings are the lattice points
//! exactly (integer volumes: an ulp of a crossing's weight cannot move an
//! integer value), and within float32 rounding otherwise.
//!
//! A crop box cuts the same interval of each ray inside its rectangle of
//! pixels (rays outside keep nothing): whole cells inside it take the fast
//! loop, the one or two cells it cuts through their kept samples one by one.

use super::classify::TfSegments;
use super::scalar::ScalarMap;
use crate::render::rays::RaySetup;
use crate::render::{Blend, Region, ViewGeometry};
use crate::volume::Voxel;

/// What a crop box keeps of an axis view: a rectangle of rays, each
/// keeping the same samples.
#[derive(Clone, Debug, PartialEq)]
pub struct AxisCut {
    /// The kept rays: image columns `[c0, c1)`, rows `[r0, r1)`.
    pub rect: (usize, usize, usize, usize),
    /// The view-order cells kept whole, `[k0, k1)` (empty: `(0, 0)`).
    pub whole: (usize, usize),
    /// The cells the box cuts through: `(k, j0, j1)`, samples `[j0, j1)`
    /// kept, in view order.
    pub cut: Vec<(usize, usize, usize)>,
}

impl AxisCut {
    /// The cut of crop box `b` (index units, per axis `[lo, hi]`) on the
    /// axis view `geo` at N = `n`; a sample is kept where its cell
    /// coordinate `c = k + j/N` lies in the box's interval along the depth
    /// (as [`crate::render::RayPlan::keeps`] tests it).
    pub fn of(geo: &ViewGeometry, b: [[f64; 2]; 3], n: usize) -> AxisCut {
        let cells = geo.depth.len.saturating_sub(1);
        // A lattice coordinate's kept range on an axis of `len` points,
        // as image indices (reversed where the image runs backwards).
        let span = |axis: usize, len: usize, reverse: bool| -> (usize, usize) {
            let (lo, hi) = (b[axis][0].max(0.0).ceil(), b[axis][1].min((len - 1) as f64).floor());
            if lo > hi {
                return (0, 0);
            }
            let (lo, hi) = (lo as usize, hi as usize);
            if reverse {
                (len - 1 - hi, len - lo)
            } else {
                (lo, hi + 1)
            }
        };
        let (c0, c1) = span(geo.col.axis, geo.col.len, geo.col.stride < 0);
        let (r0, r1) = span(geo.row.axis, geo.row.len, false);
        let (d, last) = (geo.depth.axis, (geo.depth.len - 1) as f64);
        let (lo, hi) = if geo.depth.stride > 0 { (b[d][0], b[d][1]) } else { (last - b[d][1], last - b[d][0]) };
        let keeps = |k: usize, j: usize| {
            let c = k as f64 + j as f64 / n as f64;
            c >= lo && c <= hi
        };
        let (mut k0, mut k1, mut cut) = (cells, 0, vec![]);
        for k in 0..cells {
            let kept: Vec<usize> = (0..n).filter(|&j| keeps(k, j)).collect();
            match kept.len() {
                0 => {}
                m if m == n => {
                    k0 = k0.min(k);
                    k1 = k1.max(k + 1);
                }
                _ => cut.push((k, kept[0], kept[kept.len() - 1] + 1)),
            }
        }
        AxisCut { rect: (c0, c1, r0, r1), whole: if k0 < k1 { (k0, k1) } else { (0, 0) }, cut }
    }
}

/// Per-worker scratch: the tile row's running values.
#[derive(Default)]
pub struct ProjectScratch {
    hi: Vec<f32>,
    lo: Vec<f32>,
    sum: Vec<f64>,
}

/// A projection along an axis, shared by all workers.
pub struct ProjectJob {
    geo: ViewGeometry,
    seg: TfSegments,
    map: ScalarMap,
    n: usize,
    blend: Blend,
    /// The view-order cells every kept ray marches whole, `[k0, k1)`.
    whole: (usize, usize),
    /// The cells a crop cuts through, and their kept samples `[j0, j1)`.
    cut: Vec<(usize, usize, usize)>,
    /// The kept rays: columns `[c0, c1)`, rows `[r0, r1)`.
    rect: (usize, usize, usize, usize),
    /// Write `[s* or sum, count, 0, 0]` (sort-last partials).
    partial: bool,
}

impl ProjectJob {
    /// The job for `r` when it is a projection along an axis whose only
    /// cut is a crop box (`geo` its axis geometry); `None` otherwise.
    pub fn new(
        r: &RaySetup,
        geo: ViewGeometry,
        tf: &crate::tf::TransferFunction,
        map: ScalarMap,
        n: usize,
        partial: bool,
    ) -> Option<ProjectJob> {
        if r.blend == Blend::Composite || r.is_perspective() || !r.cuts.planes.is_empty() {
            return None;
        }
        let cells = geo.depth.len.saturating_sub(1);
        let (w, h) = geo.image_size();
        let mut job = ProjectJob {
            geo,
            seg: TfSegments::new(tf),
            map,
            n,
            blend: r.blend,
            whole: (0, cells),
            cut: vec![],
            rect: (0, w, 0, h),
            partial,
        };
        if let Some(b) = r.cuts.crop {
            let cut = AxisCut::of(&job.geo, b, n);
            (job.rect, job.whole, job.cut) = (cut.rect, cut.whole, cut.cut);
        }
        Some(job)
    }

    /// The scaled value of the voxel at linear index `i`.
    #[inline(always)]
    fn value<T: Voxel>(&self, data: &[T], i: usize) -> f32 {
        self.map.value(data[i].to_f32())
    }

    /// One tile row's columns `[x0, x1)` of row `row` into `sc`.
    #[inline(always)]
    fn row<T: Voxel>(&self, data: &[T], row: usize, (x0, x1): (usize, usize), sc: &mut ProjectScratch) {
        let g = &self.geo;
        let m = x1 - x0;
        let n = self.n;
        let w = (n - 1) as f32 / n as f32;
        let (cs, ds) = (g.col.stride, g.depth.stride);
        let at = |col: usize, k: usize| {
            (g.origin + col as isize * cs + row as isize * g.row.stride + k as isize * ds) as usize
        };
        let (hi, lo, sum) = (&mut sc.hi[..m], &mut sc.lo[..m], &mut sc.sum[..m]);
        let average = self.blend == Blend::Average;
        for k in self.whole.0..self.whole.1 {
            if average {
                for (q, s) in sum.iter_mut().enumerate() {
                    let (v0, v1) = (self.value(data, at(x0 + q, k)), self.value(data, at(x0 + q, k + 1)));
                    let mut cell = 0.0f32;
                    for j in 0..n {
                        let wj = j as f32 / n as f32;
                        cell += self.map.s(wj.mul_add(v1 - v0, v0));
                    }
                    *s += cell as f64;
                }
            } else if n == 1 && cs.abs() == 1 {
                // A row of the slice, contiguous (backwards for -z).
                let (a, b) = (at(x0, k), at(x1 - 1, k));
                let row = &data[a.min(b)..=a.max(b)];
                let mut fold = |q: usize, x: &T| {
                    let v = self.map.value(x.to_f32());
                    hi[q] = hi[q].max(v);
                    lo[q] = lo[q].min(v);
                };
                if cs > 0 {
                    row.iter().enumerate().for_each(|(q, x)| fold(q, x));
                } else {
                    row.iter().rev().enumerate().for_each(|(q, x)| fold(q, x));
                }
            } else if n == 1 {
                for q in 0..m {
                    let v = self.value(data, at(x0 + q, k));
                    hi[q] = hi[q].max(v);
                    lo[q] = lo[q].min(v);
                }
            } else if cs.abs() == 1 {
                let (a, b) = (at(x0, k), at(x1 - 1, k));
                let (r0, r1) = (&data[a.min(b)..=a.max(b)], &data[a.min(b) + ds as usize..=a.max(b) + ds as usize]);
                let mut fold = |q: usize, x0: &T, x1: &T| {
                    let (v0, v1) = (self.map.value(x0.to_f32()), self.map.value(x1.to_f32()));
                    let e = w.mul_add(v1 - v0, v0);
                    hi[q] = hi[q].max(v0.max(e));
                    lo[q] = lo[q].min(v0.min(e));
                };
                if cs > 0 {
                    r0.iter().zip(r1).enumerate().for_each(|(q, (a, b))| fold(q, a, b));
                } else {
                    r0.iter().rev().zip(r1.iter().rev()).enumerate().for_each(|(q, (a, b))| fold(q, a, b));
                }
            } else {
                for q in 0..m {
                    let (v0, v1) = (self.value(data, at(x0 + q, k)), self.value(data, at(x0 + q, k + 1)));
                    let e = w.mul_add(v1 - v0, v0);
                    hi[q] = hi[q].max(v0.max(e));
                    lo[q] = lo[q].min(v0.min(e));
                }
            }
        }
        for &(k, j0, j1) in &self.cut {
            for q in 0..m {
                let (v0, v1) = (self.value(data, at(x0 + q, k)), self.value(data, at(x0 + q, k + 1)));
                for j in j0..j1 {
                    let v = (j as f32 / n as f32).mul_add(v1 - v0, v0);
                    hi[q] = hi[q].max(v);
                    lo[q] = lo[q].min(v);
                    sum[q] += self.map.s(v) as f64;
                }
            }
        }
    }

    /// The pixel of a kept ray from its running values.
    #[inline]
    fn pixel(&self, hi: f32, lo: f32, sum: f64, count: usize) -> [f32; 4] {
        if count == 0 {
            return [0.0; 4];
        }
        let (a, b) = (self.map.s(hi), self.map.s(lo));
        let v = match self.blend {
            Blend::Minip => a.min(b),
            Blend::Average if self.partial => return [sum as f32, count as f32, 0.0, 0.0],
            Blend::Average => (sum / count as f64) as f32,
            _ => a.max(b),
        };
        if self.partial {
            return [v, count as f32, 0.0, 0.0];
        }
        self.seg.projection_pixel(v)
    }
}

impl super::March for ProjectJob {
    type Scratch = ProjectScratch;
    fn run<T: Voxel>(&self, data: &[T], t: Region, sc: &mut ProjectScratch, px: &mut Vec<[f32; 4]>) -> u64 {
        px.clear();
        let (c0, c1, r0, r1) = self.rect;
        let count = (self.whole.1 - self.whole.0) * self.n + self.cut.iter().map(|c| c.2 - c.1).sum::<usize>();
        for row in t.y..t.y + t.height {
            let (x0, x1) = (t.x.max(c0), (t.x + t.width).min(c1));
            let inside = (r0..r1).contains(&row) && x0 < x1;
            if inside {
                let m = x1 - x0;
                for (v, x) in [(&mut sc.hi, f32::NEG_INFINITY), (&mut sc.lo, f32::INFINITY)] {
                    v.clear();
                    v.resize(m, x);
                }
                sc.sum.clear();
                sc.sum.resize(m, 0.0);
                self.row(data, row, (x0, x1), sc);
            }
            for col in t.x..t.x + t.width {
                px.push(if inside && (x0..x1).contains(&col) {
                    let q = col - x0;
                    self.pixel(sc.hi[q], sc.lo[q], sc.sum[q], count)
                } else {
                    [0.0; 4]
                });
            }
        }
        0
    }
}
