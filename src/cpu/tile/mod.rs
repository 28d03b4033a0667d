//! One tile of rays marched cell by cell (the inner loops of the CPU
//! renderer). Buffers are structure-of-arrays over the tile's rays.

mod cells;
mod gradients;
mod packed;
mod skip;

use cells::classify_soa;
pub use packed::Packed;
pub use skip::BrickFlags;

use super::classify::TfSegments;
use super::gather::prefetch;
use super::kernels::{composite, shade_composite, Accum};
use super::scalar::ScalarMap;
pub use super::scratch::Scratch;
use crate::correction::Correction;
use crate::render::{Normalise, Region, RenderParams, ViewGeometry, ERT_THRESHOLD};
use crate::shading::Phong;
use crate::tables::{CellTable, IntTable};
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
    /// Transparent bricks, skipped without loading their slices.
    bricks: Option<BrickFlags>,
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
            bricks: None,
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
            let end = c1.min(depth - 1);
            // Runs of cells in transparent bricks are passed over before
            // their slices are loaded (the loop's first step does that from
            // c0 too).
            let bricks = self.clear_depth_bricks(t, &mut sc.clear_bricks);
            let mut m = c0;
            let mut range0 = self.load(data, t, m, vi0, vf0);
            let mut cur = 0usize; // which of the pair holds slice m
            let mut grad_slice: Option<usize> = None; // slice held by grad[cur]
            while m < end {
                if bricks {
                    let next = self.past_clear_bricks(m, end, &sc.clear_bricks);
                    if next > m {
                        skipped += (rays * (next - m)) as u64;
                        m = next;
                        if m == end {
                            break;
                        }
                        let (vi, vf) = if cur == 1 { (&mut *vi1, &mut *vf1) } else { (&mut *vi0, &mut *vf0) };
                        range0 = self.load(data, t, m, vi, vf);
                        grad_slice = None;
                    }
                }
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
                'cell: {
                    if self.skipping && self.empty(lo, hi) {
                        skipped += rays as u64;
                        break 'cell;
                    }
                    let (v0i, v1i, v0f, v1f) = if cur == 0 {
                        (&vi0[..], &vi1[..], &vf0[..], &vf1[..])
                    } else {
                        (&vi1[..], &vi0[..], &vf1[..], &vf0[..])
                    };
                    if let Classifier::Cells { cells, .. } = &self.classifier {
                        let acc = Accum { ir: &mut sc.ir, ig: &mut sc.ig, ib: &mut sc.ib, tt: &mut sc.tt };
                        let gathered = [&mut sc.sr[..], &mut sc.sg[..], &mut sc.sb[..], &mut sc.sa[..]];
                        self.composite_cells(cells, v0i, v1i, acc, &mut sc.cross, &mut sc.fidx, gathered);
                        break 'cell;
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
                    if !self.shading {
                        let w = packed::Work {
                            samples: [&mut sc.sr[..], &mut sc.sg[..], &mut sc.sb[..], &mut sc.sa[..]],
                            fidx: &mut sc.fidx,
                            p: &mut sc.p,
                            ctf: &mut sc.ctf_scratch,
                            packed: &mut sc.packed,
                            acc: Accum { ir: &mut sc.ir, ig: &mut sc.ig, ib: &mut sc.ib, tt: &mut sc.tt },
                        };
                        if self.composite_packed(v0i, v1i, rays, w) {
                            break 'cell;
                        }
                    }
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
                        break 'cell;
                    }
                    let mut factors = false;
                    if let Some(table) = table {
                        self.live_spans(v0i, v1i, &sc.tt, rays, &mut sc.spans);
                        if sc.spans.is_empty() {
                            // Every ray has stopped or sees a transparent cell.
                            break 'cell;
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
                m += 1;
            }
        }
        sc.slabs = slabs;
        px.clear();
        px.extend((0..rays).map(|i| [sc.ir[i], sc.ig[i], sc.ib[i], 1.0 - sc.tt[i]]));
        skipped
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
