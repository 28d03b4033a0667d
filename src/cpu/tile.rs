//! One tile of rays marched cell by cell (the inner loops of the CPU
//! renderer). Buffers are structure-of-arrays over the tile's rays.

use super::classify::TfSegments;
use super::gather::{gather_rgba, prefetch};
use super::kernels::{composite, shade_composite, Accum};
use super::scalar::ScalarMap;
pub use super::scratch::Scratch;
use super::scratch::Slabs;
use crate::correction::{classic_fast, ctf_cell_factor_f32, ctf_p_f32_batch, Correction};
use crate::render::{Normalise, Region, RenderParams, ViewGeometry, ERT_THRESHOLD};
use crate::shading::{gradient_component, Phong};
use crate::tables::{zero_runs, CellTable, IntTable};
use crate::tf::TransferFunction;
use crate::volume::{Volume, Voxel};
use std::sync::Arc;

/// How samples become RGBA.
pub enum Classifier {
    /// Integer volumes: the exact q-table, and for small value ranges the
    /// per-cell CTF factor table indexed by the cell's two stored values.
    Table {
        /// RGBA per sample numerator.
        table: Arc<IntTable>,
        /// CTF factor per `(v0 - smin)·(range) + (v1 - smin)`.
        pairs: Option<Arc<Vec<f32>>>,
    },
    /// Unshaded integer volumes of at most 256 stored values: whole cells
    /// pre-composited (one lookup per ray and cell).
    Cells {
        /// The cell table.
        cells: Arc<CellTable>,
        /// Smallest stored value.
        smin: i32,
        /// Per-sample RGBA, for the cell in which a ray terminates.
        table: Arc<IntTable>,
        /// CTF factors per value pair (CTF modes).
        pairs: Option<Arc<Vec<f32>>>,
    },
    /// Float volumes (or integer ranges too wide for a table).
    Float {
        /// The TF as f32 segments.
        seg: TfSegments,
    },
}

/// Everything a tile needs, shared read-only by all workers.
pub struct TileJob<'a> {
    tf: &'a TransferFunction,
    geo: ViewGeometry,
    norm: Normalise,
    /// f32 normalisation `s = (v - lo)·inv` (or the step where hi == lo).
    /// Stored value → normalised scalar.
    map: ScalarMap,
    n: usize,
    mode: Correction,
    shading: bool,
    phong: Phong,
    ert: bool,
    skipping: bool,
    /// The cells to composite, view order (all unless rendering a slab).
    cells: (usize, usize),
    classifier: Classifier,
    smin: i32,
    span: usize,
    /// The per-stored-value lookups.
    luts: Luts,
}

/// A job's lookups per stored integer value, which depend only on the TF,
/// the normalisation and the shading and skipping switches: kept by the
/// backend from frame to frame, as the tables are (a region of a few
/// tiles, a dynamic cluster worker's, would spend more on them than on
/// its rays).
#[derive(Clone, Default)]
pub struct Luts {
    /// Normalised scalar per stored integer value (from `.0`), for shading.
    s_lut: Option<(i32, Arc<Vec<f32>>)>,
    /// For integer volumes: per stored value v (from `.0`), the largest h
    /// such that the TF is transparent over all of `[v, h]` (below v: not
    /// even at v). The empty test per tile and cell is then one lookup.
    zero_upto: Option<(i32, Arc<Vec<i32>>)>,
    /// Whether any stored value is transparent (else no cell can be).
    any_clear: bool,
}

impl<'a> TileJob<'a> {
    /// Prepares a job; `luts`, where given, are [`TileJob::luts`] of an
    /// earlier job with the same TF, normalisation, classifier kind,
    /// shading and skipping.
    pub fn new(
        vol: &Volume,
        tf: &'a TransferFunction,
        p: &RenderParams,
        geo: ViewGeometry,
        norm: Normalise,
        classifier: Classifier,
        luts: Option<Luts>,
    ) -> TileJob<'a> {
        let (smin, span) = match &classifier {
            Classifier::Table { table, pairs } => {
                let smin = table.qmin / p.oversample as i32;
                let span = match pairs {
                    Some(v) => (v.len() as f64).sqrt().round() as usize,
                    None => 0,
                };
                (smin, span)
            }
            Classifier::Cells { cells, smin, .. } => (*smin, cells.span),
            Classifier::Float { .. } => (0, 0),
        };
        let job = TileJob {
            tf,
            geo,
            norm,
            map: ScalarMap::new(norm, vol.scaling()),
            n: p.oversample,
            mode: p.correction,
            shading: p.shading,
            phong: p.phong,
            ert: p.ert,
            skipping: p.skipping,
            cells: p.cell_range(geo.depth.len.saturating_sub(1)),
            classifier,
            smin,
            span,
            luts: luts.clone().unwrap_or_default(),
        };
        match luts {
            Some(_) => job,
            None => job.with_s_lut(vol).with_zero_runs(vol),
        }
    }

    /// The job's lookups, for the next job of the same settings.
    pub fn luts(&self) -> Luts {
        self.luts.clone()
    }

    /// Precomputes [`TileJob::zero_upto`] for integer ranges of up to 4097
    /// values. Transparency over `[v, h]` implies it over `[v + 1, h]`, so
    /// one pointer sweeps the range: O(range) exact evaluations.
    fn with_zero_runs(mut self, vol: &Volume) -> TileJob<'a> {
        if !self.skipping || matches!(self.classifier, Classifier::Float { .. }) {
            return self;
        }
        let Some((lo, hi)) = vol.integer_range() else {
            return self;
        };
        let runs = zero_runs(lo, hi, |a, b| self.empty_exact(a, b));
        self.luts.any_clear =
            runs.as_ref().is_some_and(|runs| runs.iter().enumerate().any(|(k, &h)| h >= lo + k as i32));
        self.luts.zero_upto = runs.map(|runs| (lo, Arc::new(runs)));
        self
    }

    /// The tile shape for this job: [`super::TILE`], or twice as wide
    /// where no stored value is transparent. Nothing can be skipped then,
    /// and wider rows halve the per-row work of the loads and gradients;
    /// where cells can be skipped, narrow tiles skip more. Shaded, the wide
    /// tile is kept to small N, where its per-sample buffers (16 bytes per
    /// ray and sample) stay within 16 KiB of L1. (Rays are independent:
    /// the shape never changes a pixel.)
    pub fn tile(&self) -> (usize, usize) {
        let (w, h) = super::TILE;
        let skips = self.skipping && (self.luts.any_clear || self.luts.zero_upto.is_none());
        let fits = !self.shading || 16 * self.n * 2 * w * h <= 16 << 10;
        if skips || !fits {
            (w, h)
        } else {
            (2 * w, h)
        }
    }

    /// Adds the scalar lookup for integer volumes of up to 65536 values.
    fn with_s_lut(mut self, vol: &Volume) -> TileJob<'a> {
        if !self.shading || matches!(self.classifier, Classifier::Float { .. }) {
            return self;
        }
        let Some((lo, hi)) = vol.integer_range() else {
            return self;
        };
        if (hi - lo) as usize >= 1 << 16 {
            return self;
        }
        let lut = (lo..=hi).map(|x| self.s_of(self.value_f32(x as f32))).collect();
        self.luts.s_lut = Some((lo, Arc::new(lut)));
        self
    }

    /// Scaled value of a stored voxel, f32.
    #[inline]
    fn value<T: Voxel>(&self, x: T) -> f32 {
        self.map.value(x.to_f32())
    }

    /// Normalised, clamped scalar of a value, f32.
    #[inline]
    fn s_of(&self, v: f32) -> f32 {
        self.map.s(v)
    }

    /// Loads slice `m` of the tile: stored integers (table path) or scaled
    /// floats, and returns the stored min and max.
    fn load<T: Voxel>(&self, data: &[T], t: Region, m: usize, vi: &mut [i32], vf: &mut [f32]) -> (f32, f32) {
        let table = !matches!(self.classifier, Classifier::Float { .. });
        let cs = self.geo.col.stride;
        let w = t.width;
        self.prefetch_ahead(data, t, m + PREFETCH_AHEAD);
        if table {
            for row in 0..t.height {
                let base = self.geo.voxel(t.x, t.y + row, m);
                let out = &mut vi[row * w..(row + 1) * w];
                // Rows along +x are contiguous: a plain slice loop vectorises.
                if cs == 1 {
                    for (o, x) in out.iter_mut().zip(&data[base..base + w]) {
                        *o = x.to_i32();
                    }
                } else {
                    for (c, o) in out.iter_mut().enumerate() {
                        *o = data[(base as isize + c as isize * cs) as usize].to_i32();
                    }
                }
            }
            // The range in one pass over the tile (one horizontal
            // reduction, not one per row).
            let (lo, hi) = vi[..w * t.height].iter().fold((i32::MAX, i32::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            return (lo as f32, hi as f32);
        }
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for row in 0..t.height {
            let base = self.geo.voxel(t.x, t.y + row, m) as isize;
            let out = &mut vf[row * w..(row + 1) * w];
            for (c, o) in out.iter_mut().enumerate() {
                let x = data[(base + c as isize * cs) as usize].to_f32();
                lo = lo.min(x);
                hi = hi.max(x);
                *o = self.value_f32(x);
            }
        }
        (lo, hi)
    }

    #[inline]
    fn value_f32(&self, x: f32) -> f32 {
        self.map.value(x)
    }

    /// True when the TF is transparent over the stored range `[lo, hi]`:
    /// from the precomputed runs where there are, else evaluated.
    fn empty(&self, lo: f32, hi: f32) -> bool {
        self.clear_by_runs(lo as i32, hi as i32).unwrap_or_else(|| self.empty_exact(lo, hi))
    }

    /// Whether the TF is transparent over the stored range `[lo, hi]`, from
    /// the precomputed runs (`None` where there are none for `lo`).
    #[inline]
    fn clear_by_runs(&self, lo: i32, hi: i32) -> Option<bool> {
        let (zlo, runs) = self.luts.zero_upto.as_ref()?;
        let k = usize::try_from(lo - zlo).ok()?;
        runs.get(k).map(|&h| h >= hi)
    }

    /// The spans of rays that take something from the cell between the
    /// slices `v0i` and `v1i`, in groups of eight: a group is left out
    /// when each of its rays has stopped, or (skipping on) sees a cell over
    /// which the TF is transparent. Those rays' I and T would come out of
    /// the cell unchanged, bit for bit.
    fn live_spans(&self, v0i: &[i32], v1i: &[i32], tt: &[f32], rays: usize, spans: &mut Vec<(usize, usize)>) {
        spans.clear();
        let thr = if self.ert { ERT_THRESHOLD } else { 0.0 };
        // No cell is clear where no stored value is transparent.
        let runs = self.skipping && self.luts.any_clear && self.luts.zero_upto.is_some();
        let (v0i, v1i, tt) = (&v0i[..rays], &v1i[..rays], &tt[..rays]);
        // The common case in one vectorised pass: no ray stopped and no
        // cell can be clear.
        // (A 32-bit count, not a float min: an integer sum vectorises, at
        // eight lanes where a usize count takes four.)
        if !runs && tt.iter().fold(0u32, |k, &t| k + u32::from(t < thr)) == 0 {
            spans.push((0, rays));
            return;
        }
        let groups = rays / 8;
        let one = self.n == 1;
        for c in 0..groups {
            let r = c * 8..c * 8 + 8;
            let stopped = tt[r.clone()].iter().all(|&t| t < thr);
            let clear = || {
                runs && r.clone().all(|i| {
                    let (lo, hi) = if one { (v0i[i], v0i[i]) } else { (v0i[i].min(v1i[i]), v0i[i].max(v1i[i])) };
                    self.clear_by_runs(lo, hi) == Some(true)
                })
            };
            if !(stopped || clear()) {
                push_span(spans, r.start, r.end);
            }
        }
        if groups * 8 < rays {
            push_span(spans, groups * 8, rays);
        }
    }

    /// [`TileJob::empty`] by the TF's exact maximum opacity.
    fn empty_exact(&self, lo: f32, hi: f32) -> bool {
        let a = self.norm.s_f64(self.value_f32(lo) as f64);
        let b = self.norm.s_f64(self.value_f32(hi) as f64);
        self.tf.max_opacity(a, b) == 0.0
    }

    /// Prefetches the tile's rows of slice `k` (with the one-voxel border
    /// that shading reads), which the march reaches a few cells later.
    /// Those rows lie a whole slice apart, which the hardware prefetchers
    /// do not follow; without this the march waits for each of them. Only
    /// rows along +x are contiguous enough to be worth it.
    fn prefetch_ahead<T: Voxel>(&self, data: &[T], t: Region, k: usize) {
        let geo = &self.geo;
        if geo.col.stride != 1 || k >= geo.depth.len {
            return;
        }
        let b = self.shading as usize;
        let (c0, c1) = (t.x.saturating_sub(b), (t.x + t.width + b).min(geo.col.len));
        let line = 64 / std::mem::size_of::<T>();
        for r in t.y.saturating_sub(b)..(t.y + t.height + b).min(geo.row.len) {
            let (mut a, last) = (geo.voxel(c0, r, k), geo.voxel(c1 - 1, r, k));
            while a < last {
                prefetch(&data[a]);
                a += line;
            }
            prefetch(&data[last]);
        }
    }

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
    fn face_gradients<'g, T: Voxel>(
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

    /// Renders one tile; returns its pixels (`[I_r, I_g, I_b, 1 - T]`) and
    /// the number of ray-cells skipped.
    #[inline(always)]
    fn run_tile<T: Voxel>(&self, data: &[T], t: Region, sc: &mut Scratch, px: &mut Vec<[f32; 4]>) -> u64 {
        let rays = t.width * t.height;
        let n = self.n;
        let depth = self.geo.depth.len;
        sc.prepare(t.width, t.height, n, self.shading);
        sc.slabs.reset();
        let mut skipped = 0u64;
        let mut slabs = std::mem::take(&mut sc.slabs);
        if depth >= 2 {
            let [vi0, vi1] = &mut sc.vi;
            let [vf0, vf1] = &mut sc.vf;
            let (c0, c1) = self.cells;
            let mut range0 = self.load(data, t, c0, vi0, vf0);
            let mut cur = 0usize; // which of the pair holds slice m
            let mut grad_slice: Option<usize> = None; // slice held by grad[cur]
            for m in c0..c1.min(depth - 1) {
                let nxt = 1 - cur;
                let range1 = {
                    let (vi, vf) = if nxt == 1 { (&mut *vi1, &mut *vf1) } else { (&mut *vi0, &mut *vf0) };
                    self.load(data, t, m + 1, vi, vf)
                };
                // Every few cells, stop a tile whose rays have all terminated
                // (they take no more samples either way).
                if self.ert && m % 4 == 0 && sc.tt.iter().all(|&x| x < ERT_THRESHOLD) {
                    break;
                }
                // At N = 1 a cell is its entry sample alone: only slice m's
                // values can make it visible.
                let (lo, hi) = if n == 1 { range0 } else { (range0.0.min(range1.0), range0.1.max(range1.1)) };
                if self.skipping && self.empty(lo, hi) {
                    skipped += rays as u64;
                } else {
                    let (v0i, v1i, v0f, v1f) = if cur == 0 {
                        (&vi0[..], &vi1[..], &vf0[..], &vf1[..])
                    } else {
                        (&vi1[..], &vi0[..], &vf1[..], &vf0[..])
                    };
                    if let Classifier::Cells { cells, .. } = &self.classifier {
                        let acc = Accum { ir: &mut sc.ir, ig: &mut sc.ig, ib: &mut sc.ib, tt: &mut sc.tt };
                        let gathered = [&mut sc.sr[..], &mut sc.sg[..], &mut sc.sb[..], &mut sc.sa[..]];
                        self.composite_cells(cells, v0i, v1i, acc, &mut sc.cross, &mut sc.fidx, gathered);
                        range0 = range1;
                        cur = nxt;
                        continue;
                    }
                    let ctf = self.mode.is_ctf() && n > 1;
                    // Shaded integer volumes classify only the rays that take
                    // something from the cell and leave the CTF factor to the
                    // fused kernel; every other path classifies and corrects
                    // all rays here.
                    let table = match &self.classifier {
                        Classifier::Table { table, .. } if self.shading => Some(table),
                        _ => None,
                    };
                    if table.is_none() {
                        self.classify(
                            v0i,
                            v1i,
                            v0f,
                            v1f,
                            rays,
                            &mut sc.sr,
                            &mut sc.sg,
                            &mut sc.sb,
                            &mut sc.sa,
                            &mut sc.fs,
                            &mut sc.fidx,
                        );
                        if ctf {
                            self.ctf(v0i, v1i, rays, &mut sc.sa, &mut sc.p, &mut sc.ctf_scratch);
                        }
                    }
                    if !self.shading {
                        composite(
                            n, rays, self.ert, &sc.sr, &sc.sg, &sc.sb, &sc.sa, &mut sc.ir, &mut sc.ig, &mut sc.ib,
                            &mut sc.tt,
                        );
                        range0 = range1;
                        cur = nxt;
                        continue;
                    }
                    let mut factors = false;
                    if let Some(table) = table {
                        self.live_spans(v0i, v1i, &sc.tt, rays, &mut sc.spans);
                        if sc.spans.is_empty() {
                            // Every ray has stopped or sees a transparent cell.
                            range0 = range1;
                            cur = nxt;
                            continue;
                        }
                        let ch = [&mut sc.sr[..], &mut sc.sg[..], &mut sc.sb[..], &mut sc.sa[..]];
                        classify_soa(table, n, v0i, v1i, rays, &sc.spans, &mut sc.fidx, ch);
                        if ctf {
                            self.ctf_factors(v0i, v1i, rays, &sc.spans, &sc.sa, &mut sc.p, &mut sc.ctf_scratch);
                            factors = true;
                        }
                    } else {
                        sc.spans.clear();
                        sc.spans.push((0, rays));
                    }
                    let (g0, g1) = self.face_gradients(data, t, m, &mut slabs, &mut sc.grad, cur, &mut grad_slice);
                    let acc = Accum { ir: &mut sc.ir, ig: &mut sc.ig, ib: &mut sc.ib, tt: &mut sc.tt };
                    let p = factors.then_some(&sc.p[..rays]);
                    let samples = [&sc.sr[..], &sc.sg[..], &sc.sb[..], &sc.sa[..]];
                    shade_composite(n, rays, &sc.spans, samples, p, g0, g1, &self.phong, self.ert, acc, &mut sc.dgrad);
                }
                range0 = range1;
                cur = nxt;
            }
        }
        sc.slabs = slabs;
        px.clear();
        px.extend((0..rays).map(|i| [sc.ir[i], sc.ig[i], sc.ib[i], 1.0 - sc.tt[i]]));
        skipped
    }

    /// Composites one pre-composited cell per ray. Where early ray
    /// termination falls inside the cell, that ray's cell is composited
    /// sample by sample instead, so termination is still checked before
    /// every sample (SPEC 6).
    #[allow(clippy::too_many_arguments)]
    fn composite_cells(
        &self,
        cells: &CellTable,
        v0i: &[i32],
        v1i: &[i32],
        acc: Accum,
        cross: &mut [bool],
        qi: &mut [u32],
        gathered: [&mut [f32]; 4],
    ) {
        let Accum { ir, ig, ib, tt } = acc;
        let thr = if self.ert { ERT_THRESHOLD } else { 0.0 };
        let table = &cells.rgba[..];
        let last = table.len().saturating_sub(1) as u32;
        let smin = self.smin;
        // The index's weights of (v0, v1): (span, 1), or (1, 0) at N = 1.
        let (ka, kb) = if cells.by_entry { (1, 0) } else { (self.span as i32, 1) };
        let rays = tt.len();
        let (v0i, v1i, ir, ig, ib) = (&v0i[..rays], &v1i[..rays], &mut ir[..rays], &mut ig[..rays], &mut ib[..rays]);
        let cross = &mut cross[..rays];
        // Gather first (the cells' entries into four channel arrays), then
        // composite branch-free so that loop vectorises; rays whose
        // termination falls inside this cell are marked and composited
        // sample by sample after.
        let qi = &mut qi[..rays];
        for ((q, &a), &b) in qi.iter_mut().zip(v0i).zip(v1i) {
            // `min` never changes k (values lie in the table's range).
            *q = (((a - smin) * ka + (b - smin) * kb) as u32).min(last);
        }
        let [cr, cg, cb, ca] = gathered;
        let (cr, cg, cb, ca) = (&mut cr[..rays], &mut cg[..rays], &mut cb[..rays], &mut ca[..rays]);
        gather_rgba(table, qi, [&mut *cr, &mut *cg, &mut *cb, &mut *ca]);
        let (cr, cg, cb, ca, tt) = (&cr[..rays], &cg[..rays], &cb[..rays], &ca[..rays], &mut tt[..rays]);
        let mut any_cross = false;
        for i in 0..rays {
            let t = tt[i];
            // T - T·a in one rounding: repeated (1 - a) roundings of equal
            // cells would otherwise bias T.
            let after = (-t).mul_add(ca[i], t);
            let live = t >= thr;
            let crosses = live & (after < thr);
            let update = live & !crosses;
            cross[i] = crosses;
            any_cross |= crosses;
            let w = if update { t } else { 0.0 };
            ir[i] = w.mul_add(cr[i], ir[i]);
            ig[i] = w.mul_add(cg[i], ig[i]);
            ib[i] = w.mul_add(cb[i], ib[i]);
            tt[i] = if update { after } else { t };
        }
        if any_cross {
            for i in (0..rays).filter(|&i| cross[i]) {
                let mut px = [ir[i], ig[i], ib[i], tt[i]];
                self.samples_of_cell(v0i[i], v1i[i], thr, &mut px);
                [ir[i], ig[i], ib[i], tt[i]] = px;
            }
        }
    }

    /// One ray's cell sample by sample (`px` = I and T), with termination
    /// checked before every sample.
    fn samples_of_cell(&self, v0: i32, v1: i32, thr: f32, px: &mut [f32; 4]) {
        let Classifier::Cells { table, pairs, .. } = &self.classifier else {
            return;
        };
        let n = self.n;
        let q = |j: usize| ((n - j) as i32 * v0 + j as i32 * v1 - table.qmin) as usize;
        let p = if self.mode.is_ctf() && n > 1 {
            match pairs {
                Some(tab) => tab[(v0 - self.smin) as usize * self.span + (v1 - self.smin) as usize],
                None => {
                    let cell: Vec<f32> = (0..n).map(|j| table.rgba[q(j)][3]).collect();
                    if cell[0] <= 0.0 {
                        0.0
                    } else {
                        ctf_cell_factor_f32(self.mode, &cell)
                    }
                }
            }
        } else {
            1.0
        };
        for j in 0..n {
            if px[3] < thr {
                break;
            }
            let c = table.rgba[q(j)];
            let a = if p == 1.0 { c[3] } else { (p * c[3]).clamp(0.0, 1.0) };
            let w = px[3] * a;
            px[0] = w.mul_add(c[0], px[0]);
            px[1] = w.mul_add(c[1], px[1]);
            px[2] = w.mul_add(c[2], px[2]);
            px[3] = (-px[3]).mul_add(a, px[3]);
        }
    }

    /// Classifies the N samples of every ray of the cell.
    #[allow(clippy::too_many_arguments)]
    fn classify(
        &self,
        v0i: &[i32],
        v1i: &[i32],
        v0f: &[f32],
        v1f: &[f32],
        rays: usize,
        sr: &mut [f32],
        sg: &mut [f32],
        sb: &mut [f32],
        sa: &mut [f32],
        fs: &mut [f32],
        fidx: &mut [u32],
    ) {
        let n = self.n;
        match &self.classifier {
            Classifier::Table { table, .. } => {
                classify_soa(table, n, v0i, v1i, rays, &[(0, rays)], fidx, [sr, sg, sb, sa])
            }
            Classifier::Cells { .. } => unreachable!("cells are composited whole"),
            Classifier::Float { seg } => {
                seg.classify(
                    &self.map,
                    n,
                    &v0f[..rays],
                    &v1f[..rays],
                    &mut fs[..rays],
                    &mut fidx[..rays],
                    [sr, sg, sb, sa],
                );
                if self.mode == Correction::Classic && n > 1 {
                    let e = 1.0 / n as f32;
                    for x in sa[..n * rays].iter_mut() {
                        *x = classic_fast(*x, e);
                    }
                }
            }
        }
    }

    /// Scales every ray's N opacities by its CTF factor.
    fn ctf(&self, v0i: &[i32], v1i: &[i32], rays: usize, sa: &mut [f32], p: &mut [f32], scratch: &mut [f32]) {
        self.ctf_factors(v0i, v1i, rays, &[(0, rays)], sa, p, scratch);
        let p = &p[..rays];
        for j in 0..self.n {
            let a = &mut sa[j * rays..(j + 1) * rays];
            for i in 0..rays {
                a[i] = (p[i] * a[i]).clamp(0.0, 1.0);
            }
        }
    }

    /// Every ray's CTF factor from its cell's N opacities `sa`
    /// (sample-major; only the entry samples' are read with a pair table).
    #[allow(clippy::too_many_arguments)]
    fn ctf_factors(
        &self,
        v0i: &[i32],
        v1i: &[i32],
        rays: usize,
        spans: &[(usize, usize)],
        sa: &[f32],
        p: &mut [f32],
        scratch: &mut [f32],
    ) {
        let n = self.n;
        let p = &mut p[..rays];
        match &self.classifier {
            Classifier::Table { pairs: Some(tab), .. } => {
                let tab = &tab[..];
                let last = tab.len().saturating_sub(1);
                let (smin, span) = (self.smin, self.span as i32);
                for &(a, b) in spans {
                    let (x0, x1, p) = (&v0i[a..b], &v1i[a..b], &mut p[a..b]);
                    for ((p, &x0), &x1) in p.iter_mut().zip(x0).zip(x1) {
                        // `min` never changes the index; it drops the check.
                        *p = tab[(((x0 - smin) * span + (x1 - smin)) as usize).min(last)];
                    }
                }
            }
            _ if self.mode == Correction::Ctf => ctf_p_f32_batch(&sa[..n * rays], n, 1.0, p, scratch),
            _ => {
                let mut cell = vec![0.0f32; n];
                for &(a, b) in spans {
                    for i in a..b {
                        for j in 0..n {
                            cell[j] = sa[j * rays + i];
                        }
                        p[i] = ctf_cell_factor_f32(self.mode, &cell);
                    }
                }
            }
        }
        for &(a, b) in spans {
            // A transparent entry sample: p = 0 (SPEC 4). Branch-free, so
            // the loop vectorises.
            for (p, &a0) in p[a..b].iter_mut().zip(&sa[a..b]) {
                *p = if a0 <= 0.0 { 0.0 } else { *p };
            }
        }
    }
}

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

/// Every ray's N samples classified through the table, sample-major into
/// the four channel arrays: the indices in a vectorised pass, then the
/// gather ([`gather_rgba`]) of the rays in `spans`. (`min` never changes
/// an index.)
#[allow(clippy::too_many_arguments)]
fn classify_soa(
    table: &IntTable,
    n: usize,
    v0i: &[i32],
    v1i: &[i32],
    rays: usize,
    spans: &[(usize, usize)],
    qi: &mut [u32],
    out: [&mut [f32]; 4],
) {
    let tab = &table.rgba[..];
    let last = tab.len().saturating_sub(1) as u32;
    let qi = &mut qi[..rays];
    let [sr, sg, sb, sa] = out;
    for j in 0..n {
        let (wa, wb) = ((n - j) as i32, j as i32);
        for ((q, &x0), &x1) in qi.iter_mut().zip(&v0i[..rays]).zip(&v1i[..rays]) {
            *q = ((wa * x0 + wb * x1 - table.qmin) as u32).min(last);
        }
        let o = j * rays;
        for &(a, b) in spans {
            let r = o + a..o + b;
            gather_rgba(tab, &qi[a..b], [&mut sr[r.clone()], &mut sg[r.clone()], &mut sb[r.clone()], &mut sa[r]]);
        }
    }
}

/// Appends rays `a..b` to `spans`, merged with the last span where they
/// follow it.
fn push_span(spans: &mut Vec<(usize, usize)>, a: usize, b: usize) {
    match spans.last_mut() {
        Some(last) if last.1 == a => last.1 = b,
        _ => spans.push((a, b)),
    }
}

/// How many slices ahead of the one it loads the march prefetches.
const PREFETCH_AHEAD: usize = 3;

impl super::March for TileJob<'_> {
    type Scratch = Scratch;
    #[inline(always)]
    fn run<T: Voxel>(&self, data: &[T], t: Region, sc: &mut Scratch, px: &mut Vec<[f32; 4]>) -> u64 {
        self.run_tile(data, t, sc, px)
    }
}
