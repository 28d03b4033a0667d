//! The CPU renderer's oblique march (SPEC 7, the paper's shear-image
//! order): per tile of rays, each slice is resampled bilinearly at the
//! rays' crossings (values, and lattice gradients where shading), then each
//! cell's N samples are interpolated between the two resampled slices,
//! classified, corrected with the view's cell length `L`, shaded along the
//! view direction and composited.
//!
//! Skipping works at three levels, none of which changes a bit: a tile's
//! cell whose crossings miss the lattice or touch only transparent bricks
//! is not resampled at all; then only the rays whose cell is on both slices,
//! still live (early termination) and not proved transparent (by the
//! occupancy bits; without them, by the bricks and the exact test over its
//! eight taps) are gathered into dense arrays, so the per-sample loops
//! (structure of arrays, vectorised) run on those alone. Every ray's arithmetic is
//! independent of the tiling, so images are bit-identical for any thread
//! count.

mod gradients;
mod lanes;
mod perspective;
mod resample;
mod skip;

pub use perspective::marches_in_order;
use perspective::PerRay;

use lanes::{fill, grow, reaching, store_groups, Lanes, Samples, LANES};
use resample::Resampled;

use super::bricks::{Bricks, BRICK};
use super::classify::TfSegments;
use super::gather::{gather_rgba, scatter_rgba};
use super::kernels::{composite, shade_light, shade_lights};
use super::occupancy::Occupancy;
use super::scalar::ScalarMap;
use crate::correction::{
    classic_fast, ctf_p_f32_batch, ctf_p_f32_batch_each, ctf_quadratic_p_f32, Correction, BATCH_SCRATCH,
};
use crate::render::{LatticePart, Normalise, Oblique, Region, RenderParams, ERT_THRESHOLD};
use crate::shading::Phong;
use crate::tables::transparent_runs;
use crate::tf::TransferFunction;
use crate::volume::{Volume, Voxel, Voxels};
use std::sync::{Arc, OnceLock};

/// Per-worker scratch of the oblique march.
#[derive(Default)]
pub struct ObliqueScratch {
    slices: [Resampled; 2],
    bufs: Samples,
    /// A perspective tile's per-ray geometry.
    per_ray: PerRay,
}

// The live-group scan reads a group's lane bits as one u64.
const _: () = assert!(LANES == 8);

/// The tables an oblique frame looks things up in. They depend only on the
/// volume, the TF, the normalisation and whether shading and skipping are
/// on, so the backend keeps them between frames (a 16-bit volume's sweep
/// is 65536 exact TF evaluations).
#[derive(Debug, Default)]
pub struct ObliqueTables {
    /// Normalised scalar per stored integer value (from `.0`), for the
    /// gradients of integer volumes.
    s_lut: Option<(i32, Vec<f32>)>,
    /// Integer volumes: per stored value v (from `.0`), the largest h with
    /// the TF transparent over all of `[v, h]` (below v: not even at v).
    zero_upto: Option<(i32, Vec<i32>)>,
    /// Per brick: is the TF transparent over its range (skipping).
    flags: Option<Vec<bool>>,
    /// Per principal axis, built by the first frame that needs it: the
    /// per-ray occupancy bits (integer volumes, skipping; `None` where
    /// they and those of the other axes would take more than
    /// [`OCCUPANCY_MAX_BYTES`]: the march then tests bricks).
    occ: [OnceLock<Option<Occupancy>>; 3],
}

/// The most memory the occupancy bits of all axes together may take (a bit
/// per lattice point and axis: one axis of a 580³ volume, or all three of
/// a 400³), so that with the bricks the march stays within the volume, the
/// image and 64 MiB.
const OCCUPANCY_MAX_BYTES: usize = 24 << 20;

/// Everything a tile of an oblique frame needs, shared by all workers.
pub struct ObliqueJob<'a> {
    o: &'a Oblique,
    tf: &'a TransferFunction,
    seg: TfSegments,
    /// Stored value → normalised scalar.
    map: ScalarMap,
    n: usize,
    mode: Correction,
    l: f32,
    shading: bool,
    phong: Phong,
    light: [f32; 3],
    ert: bool,
    skipping: bool,
    /// The volume's strides of x, y, z (a slab's own, for a slab).
    strides: [usize; 3],
    /// The whole lattice's plane that is the volume's first along the
    /// principal axis (0 but for a slab): the set-up, the crossings and the
    /// gradients' faces are the whole lattice's, the data, bricks and
    /// occupancy bits the volume's, by local plane.
    plane0: usize,
    /// The view-order cells to march.
    cells: (usize, usize),
    /// The lookup tables of this volume, TF and normalisation (kept by the
    /// backend between frames).
    tables: Arc<ObliqueTables>,
    /// The volume's bricks (skipping).
    bricks: Option<&'a Bricks>,
    /// Strides of the brick index along x, y, z.
    brick_stride: [usize; 3],
    /// `1 / (2h)` per axis, for central differences.
    inv_2h: [f32; 3],
    /// Linear-index steps to the taps one along u and one along v (0 on
    /// an axis of one point).
    tap_steps: (usize, usize),
    /// A perspective view ([`marches_in_order`]): each ray's own
    /// crossings, `L` and light.
    rays: Option<&'a crate::render::RaySetup>,
}

impl<'a> ObliqueJob<'a> {
    /// Prepares a job for `o` on `vol`, the whole lattice's part `part`
    /// ([`RenderParams::oblique_part`]).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        vol: &Volume,
        tf: &'a TransferFunction,
        p: &RenderParams,
        o: &'a Oblique,
        part: LatticePart,
        norm: Normalise,
        bricks: Option<&'a Bricks>,
        cached: Option<Arc<ObliqueTables>>,
    ) -> ObliqueJob<'a> {
        let [x, y, _] = vol.dims();
        let mut job = ObliqueJob {
            o,
            tf,
            seg: TfSegments::new(tf),
            map: ScalarMap::new(norm, vol.scaling()),
            n: p.oversample,
            mode: p.correction,
            l: o.l as f32,
            shading: p.shading,
            phong: p.phong,
            light: o.dir.to_array().map(|c| c as f32),
            ert: p.ert,
            skipping: p.skipping,
            strides: [1, x, x * y],
            plane0: part.0,
            cells: part.1,
            tables: Arc::new(ObliqueTables::default()),
            bricks,
            brick_stride: bricks.map(|b| [1, b.count[0], b.count[0] * b.count[1]]).unwrap_or([0; 3]),
            inv_2h: o.spacing.map(|h| 1.0 / (2.0 * h as f32)),
            tap_steps: {
                let strides = [1, x, x * y];
                let (nu, nv) = o.plane_dims();
                (if nu > 1 { strides[o.plane_axes.0] } else { 0 }, if nv > 1 { strides[o.plane_axes.1] } else { 0 })
            },
            rays: None,
        };
        match cached {
            Some(t) => job.tables = t,
            None => job.build_tables(vol),
        }
        job.occupancy(vol);
        job
    }

    /// The job for per-ray view `r` ([`marches_in_order`]) on the
    /// whole of `vol`.
    #[allow(clippy::too_many_arguments)]
    pub fn per_ray(
        vol: &Volume,
        tf: &'a TransferFunction,
        p: &RenderParams,
        r: &'a crate::render::RaySetup,
        norm: Normalise,
        bricks: Option<&'a Bricks>,
        cached: Option<Arc<ObliqueTables>>,
    ) -> ObliqueJob<'a> {
        let cells = r.o.slices().saturating_sub(1);
        let mut job = ObliqueJob::new(vol, tf, p, &r.o, (0, (0, cells)), norm, bricks, cached);
        job.rays = Some(r);
        job
    }

    /// The volume's own plane of view-order slice `k`.
    #[inline(always)]
    fn local_plane(&self, k: usize) -> usize {
        self.o.plane(k) - self.plane0
    }

    /// This view's occupancy bits, where skipping and built.
    fn occupancy_bits(&self) -> Option<&Occupancy> {
        self.tables.occ[self.o.axis].get().and_then(|o| o.as_ref()).filter(|_| self.skipping)
    }

    /// Builds this view's axis's occupancy bits, once per tables.
    fn occupancy(&self, vol: &Volume) {
        let Some((zlo, runs)) = self.tables.zero_upto.as_ref().filter(|_| self.skipping) else {
            return;
        };
        let dims = vol.dims();
        let others: usize = self.tables.occ.iter().filter_map(|o| o.get()?.as_ref()).map(Occupancy::bytes).sum();
        self.tables.occ[self.o.axis].get_or_init(|| {
            if others + Occupancy::bytes_for(dims, self.o.axis) > OCCUPANCY_MAX_BYTES {
                return None;
            }
            // Stored values outside the runs table never occur (it spans
            // the volume's range).
            let empty = |lo: i32, hi: i32| runs.get((lo - zlo) as usize).is_some_and(|&h| h >= hi);
            // Every stored value is at least `zlo`, so a range that ends
            // within the run starting there is transparent.
            let clear_upto = runs.first().copied().filter(|&h| h >= *zlo).unwrap_or(i32::MIN);
            let axis = self.o.axis;
            Some(match vol.voxels() {
                Voxels::U8(v) => Occupancy::build(v, dims, axis, clear_upto, empty),
                Voxels::U16(v) => Occupancy::build(v, dims, axis, clear_upto, empty),
                Voxels::I16(v) => Occupancy::build(v, dims, axis, clear_upto, empty),
                Voxels::F32(v) => Occupancy::build(v, dims, axis, clear_upto, empty),
            })
        });
    }

    /// The tables this job looks things up in, for the next frame.
    pub fn tables(&self) -> Arc<ObliqueTables> {
        self.tables.clone()
    }

    /// Builds [`ObliqueTables`]: the runs first, as the brick flags use them.
    fn build_tables(&mut self, vol: &Volume) {
        let mut t = ObliqueTables::default();
        if let Some((lo, hi)) = vol.integer_range() {
            if self.shading && ((hi - lo) as usize) < 1 << 16 {
                t.s_lut = Some((lo, (lo..=hi).map(|v| self.s_of(self.value_f32(v as f32))).collect()));
            }
            if self.skipping && hi - lo <= 1 << 16 {
                t.zero_upto = Some((lo, transparent_runs(lo, hi, |a, b| self.empty_exact(a, b))));
            }
        }
        self.tables = Arc::new(t);
        if self.skipping {
            if let Some(b) = self.bricks {
                let flags = b.flags(|lo, hi| self.empty(lo, hi));
                if let Some(t) = Arc::get_mut(&mut self.tables) {
                    t.flags = Some(flags);
                }
            }
        }
    }

    #[inline]
    fn value_f32(&self, x: f32) -> f32 {
        self.map.value(x)
    }

    #[inline(always)]
    fn map_scaled(&self) -> bool {
        self.map.scaled()
    }

    #[inline]
    fn s_of(&self, v: f32) -> f32 {
        self.map.s(v)
    }

    /// Renders one tile; returns its pixels and the ray-cells skipped.
    ///
    /// The rays go in groups of [`LANES`] consecutive ones (the last group
    /// padded with rays that reach no slice): a cell's tests give each ray
    /// a lane bit, a group with none set costs nothing more, and the groups
    /// with some go whole through the per-sample passes, their other lanes
    /// with opacity 0 (which leaves I and T bit for bit). So those passes
    /// read and write whole vectors, with no per-ray compaction.
    #[inline(always)]
    fn run_tile<T: Voxel>(&self, data: &[T], t: Region, scratch: &mut ObliqueScratch, px: &mut Vec<[f32; 4]>) -> u64 {
        let rays = t.width * t.height;
        let padded = rays.div_ceil(LANES) * LANES;
        let n = self.n;
        for s in scratch.slices.iter_mut() {
            s.size(rays, padded);
        }
        let sc = &mut scratch.bufs;
        for v in [&mut sc.ir, &mut sc.ig, &mut sc.ib] {
            fill(v, padded, 0.0);
        }
        // Padding lanes count as terminated, for the early-termination test.
        fill(&mut sc.tt, padded, 0.0);
        sc.tt[..rays].fill(1.0);
        fill(&mut sc.on, padded, false);
        let thr = if self.ert { ERT_THRESHOLD } else { 0.0 };
        let one = n == 1;
        // Up to N = 2 whole groups go on (their idle lanes cost less than
        // gathering the rest apart); above, only the lanes that take from
        // the cell, as the per-sample work dominates, with their
        // accumulators in `acc`.
        let whole = n <= 2;
        if !whole {
            fill(&mut sc.acc, rays, [0.0, 0.0, 0.0, 1.0]);
        }
        let occ = self.occupancy_bits();
        let bricks_too = self.skipping && occ.is_none();
        // The exact test of a lane's taps where only the bricks stood in
        // for it. Behind the occupancy bits it cleared few lanes (the
        // engine along `1,0.6,2` at N = 1: 11 %) and cost more than they
        // do: a lane transparent over its taps takes opacity 0 and leaves
        // I and T bit for bit (N = 5: 10 % faster without it).
        let exact = bricks_too;
        let last_brick = self.bricks.map_or(0, |b| b.count[self.o.axis] - 1);
        if let Some(r) = self.pinhole() {
            scratch.per_ray.fill(r, t, padded);
        }
        let per = self.rays.map(|_| &scratch.per_ray);
        let mut skipped = 0u64;
        for k in self.cells.0..self.cells.1 {
            if self.ert && k % 4 == 0 && sc.tt.iter().all(|&x| x < ERT_THRESHOLD) {
                break;
            }
            if self.tile_cell_empty(t, k, per) {
                skipped += rays as u64;
                continue;
            }
            // Slice k lives in buffer k % 2, slice k + 1 in the other; each
            // is located once, when a cell first needs it.
            let [s0, s1] = &mut scratch.slices;
            let (front, back) = if k % 2 == 0 { (s0, s1) } else { (s1, s0) };
            if front.k != k {
                self.locate(t, k, front, per);
            }
            if back.k != k + 1 {
                self.locate(t, k + 1, back, per);
            }
            // Lane bits: on both slices, not terminated, and (skipping)
            // not proved transparent by the occupancy bits or the bricks.
            let plane_lo = if one { self.local_plane(k) } else { self.local_plane(k).min(self.local_plane(k + 1)) };
            // At N = 1 on a view along −a the entry plane can be the last
            // one, n − 1, which the last brick holds (brick b holds planes
            // 4b ..= 4b + 4), not a brick past it.
            let plane_part = (plane_lo / BRICK).min(last_brick) * self.brick_stride[self.o.axis];
            reaching(&front.inside, &back.inside, &sc.tt, thr, &mut sc.on);
            if let Some(per) = per.filter(|p| p.cut) {
                for (q, on) in sc.on[..rays].iter_mut().enumerate() {
                    *on &= per.may_keep(q, k);
                }
            }
            match occ {
                Some(occ) if one => occ.clear_one(self.local_plane(k), &front.u, &front.v, &mut sc.on),
                Some(occ) => occ.clear(plane_lo, [&front.u, &front.v, &back.u, &back.v], &mut sc.on),
                None if bricks_too => {
                    for r in 0..rays {
                        let clear =
                            self.brick_clear(front, r, plane_part) && (one || self.brick_clear(back, r, plane_part));
                        sc.on[r] &= !clear;
                    }
                }
                None => {}
            }
            // The groups with a lane left: their taps, then (without the
            // occupancy bits) the exact test over each lane's eight (four
            // at N = 1).
            let (groups, mut lanes) = (padded / LANES, 0);
            if exact {
                sc.live.clear();
                for g in 0..groups {
                    let on = &mut sc.on[g * LANES..(g + 1) * LANES];
                    if !on.iter().any(|&x| x) {
                        continue;
                    }
                    self.gather_group(data, front, g, exact);
                    if !one {
                        self.gather_group(data, back, g, exact);
                    }
                    for (l, on) in on.iter_mut().enumerate() {
                        let r = g * LANES + l;
                        let (lo, hi) = if one {
                            (front.lo[r], front.hi[r])
                        } else {
                            // Plain comparisons: voxels are never NaN.
                            let (lo0, lo1, hi0, hi1) = (front.lo[r], back.lo[r], front.hi[r], back.hi[r]);
                            (if lo0 < lo1 { lo0 } else { lo1 }, if hi0 > hi1 { hi0 } else { hi1 })
                        };
                        *on &= !(*on && self.empty(lo, hi));
                    }
                    let count = on.iter().filter(|&&x| x).count();
                    if count > 0 {
                        sc.live.push(g as u32);
                        lanes += count;
                    }
                }
            } else {
                // The live groups without a branch per group (live and dead
                // ones mix, which mispredicted): a group's eight lane bits
                // as one word, each lane a byte of 0 or 1.
                fill(&mut sc.live, groups, 0);
                let (bits, mut found): (&[u8], _) = (bytemuck::cast_slice(&sc.on[..padded]), 0);
                for (g, w) in bits.chunks_exact(LANES).enumerate() {
                    let w = u64::from_le_bytes(w.try_into().unwrap_or_default());
                    sc.live[found] = g as u32;
                    found += usize::from(w != 0);
                    lanes += w.count_ones() as usize;
                }
                sc.live.truncate(found);
                self.gather_groups(data, front, &sc.live);
                if !one {
                    self.gather_groups(data, back, &sc.live);
                }
            }
            skipped += (rays - lanes) as u64;
            if sc.live.is_empty() {
                continue;
            }
            if whole {
                sc.dense.clear();
                for &g in &sc.live {
                    sc.dense.extend(g * LANES as u32..(g + 1) * LANES as u32);
                }
            } else {
                // Compacted without a branch per lane (they mispredicted):
                // every lane is written, the count moves on where it is on.
                fill(&mut sc.dense, sc.live.len() * LANES, 0);
                let (dense, on, mut m) = (&mut sc.dense[..], &sc.on[..], 0);
                for &g in &sc.live {
                    let g = g as usize * LANES;
                    // The group's lanes as one slice: one bounds check for
                    // the eight.
                    for (r, &on) in (g..).zip(&on[g..g + LANES]) {
                        dense[m] = r as u32;
                        m += usize::from(on);
                    }
                }
                sc.dense.truncate(m);
            }
            let m = sc.dense.len();
            grow(&mut sc.b0, m);
            grow(&mut sc.b1, m);
            let lanes_of = Lanes::of(whole, &sc.live, &sc.dense);
            lanes_of.load(&front.val, &mut sc.b0);
            // At N = 1 the exit value has weight 0 (its taps are not
            // read): the entry value stands for it, bit for bit.
            if !one {
                lanes_of.load(&back.val, &mut sc.b1);
            }
            self.classify(m, sc);
            if let Some(per) = per {
                grow(&mut sc.lane_l, m);
                Lanes::of(whole, &sc.live, &sc.dense).load(&per.l, &mut sc.lane_l);
                if per.cut {
                    self.cut_samples(k, m, per, whole, sc);
                }
            }
            self.correct(m, sc);
            if whole {
                // Lanes that take nothing: opacity 0.
                grow(&mut sc.keep, m);
                for (k, &g) in sc.keep.chunks_exact_mut(LANES).zip(&sc.live) {
                    k.copy_from_slice(&sc.on[g as usize * LANES..(g as usize + 1) * LANES]);
                }
                for j in 0..n {
                    for (a, &k) in sc.sa[j * m..(j + 1) * m].iter_mut().zip(&sc.keep[..m]) {
                        *a = if k { *a } else { 0.0 };
                    }
                }
            }
            if self.shading {
                // Every dense lane's gradient is written.
                for g in sc.g0.iter_mut().chain(sc.g1.iter_mut()) {
                    grow(g, m);
                }
                self.slice_gradients(data, front, &sc.live, &sc.dense[..m], &sc.on, &mut sc.g0);
                if !one {
                    self.slice_gradients(data, back, &sc.live, &sc.dense[..m], &sc.on, &mut sc.g1);
                }
                // At N = 1 only the entry gradient is read (at weight 0 the
                // exit one is the entry one's, bit for bit).
                let g1 = if one { &sc.g0 } else { &sc.g1 };
                match per {
                    Some(per) => {
                        let lanes_of = Lanes::of(whole, &sc.live, &sc.dense);
                        for (c, lane) in sc.lane_light.iter_mut().enumerate() {
                            grow(lane, m);
                            lanes_of.load(&per.light[c], lane);
                        }
                        let [x, y, z] = &sc.lane_light;
                        let lights = [&x[..m], &y[..m], &z[..m]];
                        shade_lights(n, m, &sc.g0, g1, lights, &self.phong, &mut sc.sr, &mut sc.sg, &mut sc.sb);
                    }
                    None => shade_light(n, m, &sc.g0, g1, self.light, &self.phong, &mut sc.sr, &mut sc.sg, &mut sc.sb),
                }
            }
            for v in [&mut sc.dr, &mut sc.dg, &mut sc.db, &mut sc.dt] {
                grow(v, m);
            }
            if whole {
                let lanes_of = Lanes::Groups(&sc.live);
                for (acc, d) in [(&sc.ir, &mut sc.dr), (&sc.ig, &mut sc.dg), (&sc.ib, &mut sc.db), (&sc.tt, &mut sc.dt)]
                {
                    lanes_of.load(acc, d);
                }
            } else {
                gather_rgba(
                    &sc.acc,
                    &sc.dense[..m],
                    [&mut sc.dr[..m], &mut sc.dg[..m], &mut sc.db[..m], &mut sc.dt[..m]],
                );
            }
            composite(n, m, self.ert, &sc.sr, &sc.sg, &sc.sb, &sc.sa, &mut sc.dr, &mut sc.dg, &mut sc.db, &mut sc.dt);
            if whole {
                for (acc, d) in [(&mut sc.ir, &sc.dr), (&mut sc.ig, &sc.dg), (&mut sc.ib, &sc.db), (&mut sc.tt, &sc.dt)]
                {
                    store_groups(&sc.live, d, acc);
                }
            } else {
                scatter_rgba(&mut sc.acc, &sc.dense[..m], [&sc.dr, &sc.dg, &sc.db, &sc.dt]);
                for (&r, &t) in sc.dense[..m].iter().zip(&sc.dt) {
                    sc.tt[r as usize] = t;
                }
            }
        }
        px.clear();
        if whole {
            px.extend((0..rays).map(|i| [sc.ir[i], sc.ig[i], sc.ib[i], 1.0 - sc.tt[i]]));
        } else {
            px.extend(sc.acc[..rays].iter().map(|&[r, g, b, t]| [r, g, b, 1.0 - t]));
        }
        skipped
    }

    /// Classifies the N samples of the `m` live rays' cells.
    #[inline(always)]
    fn classify(&self, m: usize, sc: &mut Samples) {
        let n = self.n;
        for v in [&mut sc.sr, &mut sc.sg, &mut sc.sb, &mut sc.sa] {
            grow(v, n * m);
        }
        grow(&mut sc.s, m);
        grow(&mut sc.idx, m);
        self.seg.classify(
            &self.map,
            n,
            &sc.b0[..m],
            if n == 1 { &sc.b0[..m] } else { &sc.b1[..m] },
            &mut sc.s[..m],
            &mut sc.idx[..m],
            [&mut sc.sr, &mut sc.sg, &mut sc.sb, &mut sc.sa],
        );
    }

    /// SPEC 11: the samples of cell `k` outside each lane's kept interval
    /// made transparent, before the correction.
    #[inline(always)]
    fn cut_samples(&self, k: usize, m: usize, per: &PerRay, whole: bool, sc: &mut Samples) {
        let n = self.n;
        for (b, lane) in sc.lane_keep.iter_mut().enumerate() {
            grow(lane, m);
            Lanes::of(whole, &sc.live, &sc.dense).load(&per.keep[b], lane);
        }
        let [lo, hi] = &sc.lane_keep;
        for j in 0..n {
            // RayPlan::keeps' test.
            let c = k as f64 + j as f64 / n as f64;
            for ((a, &lo), &hi) in sc.sa[j * m..(j + 1) * m].iter_mut().zip(&lo[..m]).zip(&hi[..m]) {
                *a = if c >= lo && c <= hi { *a } else { 0.0 };
            }
        }
    }

    /// SPEC 4 with the view's `L` (a perspective view's: each lane's own,
    /// `sc.lane_l`) on every live ray's cell.
    #[inline(always)]
    fn correct(&self, m: usize, sc: &mut Samples) {
        let (n, l) = (self.n, self.l);
        let each = self.rays.is_some();
        if !each && n == 1 && l == 1.0 {
            return;
        }
        let ls = &sc.lane_l;
        match self.mode {
            Correction::None => {}
            Correction::Classic if each => {
                let count = n as f32;
                for j in 0..n {
                    for (a, &li) in sc.sa[j * m..(j + 1) * m].iter_mut().zip(&ls[..m]) {
                        *a = classic_fast(*a, li / count);
                    }
                }
            }
            Correction::Classic => {
                let e = l / n as f32;
                for a in sc.sa[..n * m].iter_mut() {
                    *a = classic_fast(*a, e);
                }
            }
            // One sample: every correction is 1 - (1 - α)^L.
            Correction::Ctf | Correction::CtfQuadratic if n == 1 => {
                for (i, a) in sc.sa[..m].iter_mut().enumerate() {
                    *a = classic_fast(*a, if each { ls[i] } else { l });
                }
            }
            Correction::Ctf | Correction::CtfQuadratic => {
                grow(&mut sc.p, m);
                if self.mode == Correction::Ctf {
                    grow(&mut sc.cell, BATCH_SCRATCH * m);
                    if each {
                        ctf_p_f32_batch_each(&sc.sa[..n * m], n, &ls[..m], &mut sc.p[..m], &mut sc.cell);
                    } else {
                        ctf_p_f32_batch(&sc.sa[..n * m], n, l, &mut sc.p[..m], &mut sc.cell);
                    }
                } else {
                    fill(&mut sc.cell, n, 0.0);
                    #[allow(clippy::needless_range_loop)] // i indexes sa sample-major too
                    for i in 0..m {
                        for j in 0..n {
                            sc.cell[j] = sc.sa[j * m + i];
                        }
                        sc.p[i] = ctf_quadratic_p_f32(&sc.cell, if each { ls[i] } else { l });
                    }
                    // A transparent entry sample: p = 0 (SPEC 4; the
                    // batched exact solve applies it itself). Branch-free,
                    // so the loop vectorises.
                    for (p, &a0) in sc.p[..m].iter_mut().zip(&sc.sa[..m]) {
                        *p = if a0 <= 0.0 { 0.0 } else { *p };
                    }
                }
                for j in 0..n {
                    let a = &mut sc.sa[j * m..(j + 1) * m];
                    for (x, p) in a.iter_mut().zip(&sc.p) {
                        *x = (p * *x).clamp(0.0, 1.0);
                    }
                }
            }
        }
    }
}

impl super::March for ObliqueJob<'_> {
    type Scratch = ObliqueScratch;
    #[inline(always)]
    fn run<T: Voxel>(&self, data: &[T], t: Region, sc: &mut ObliqueScratch, px: &mut Vec<[f32; 4]>) -> u64 {
        self.run_tile(data, t, sc, px)
    }
}
