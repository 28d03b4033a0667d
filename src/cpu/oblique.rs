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

use super::bricks::{Bricks, BRICK};
use super::classify::TfSegments;
use super::gather::{gather_rgba, scatter_rgba};
use super::kernels::{composite, shade_light};
use super::occupancy::Occupancy;
use super::scalar::{ScalarMap, StoredUser};
use crate::correction::{classic_fast, ctf_p_f32_batch, ctf_quadratic_p_f32, Correction, BATCH_SCRATCH};
use crate::render::camera::{bilinear, inside, tap, SLICE_EPS};
use crate::render::{LatticePart, Normalise, Oblique, Region, RenderParams, ERT_THRESHOLD};
use crate::shading::{gradient_component, Phong};
use crate::tables::transparent_runs;
use crate::tf::TransferFunction;
use crate::volume::{Volume, Voxel, Voxels};
use glam::Vec3A;
use std::sync::{Arc, OnceLock};

/// One resampled slice of a tile.
#[derive(Default)]
struct Resampled {
    /// View-order slice index held (`usize::MAX`: none).
    k: usize,
    /// Bilinear value per ray (scaled, not normalised).
    val: Vec<f32>,
    /// True where the crossing lies on the slice.
    inside: Vec<bool>,
    /// Smallest and largest stored value of the four taps per ray.
    lo: Vec<f32>,
    hi: Vec<f32>,
    /// Linear index of the lower tap, and the weights along u and v.
    base: Vec<usize>,
    fu: Vec<f32>,
    fv: Vec<f32>,
    /// Lower tap indices along u and v.
    u: Vec<u32>,
    v: Vec<u32>,
    /// True where `val`, `lo` and `hi` hold the ray's taps.
    have: Vec<bool>,
    /// The (u, v) part of the linear index of the brick holding the taps.
    brick: Vec<u32>,
    /// Lattice gradients of the slice over the box of the tile's taps
    /// (corner `gbox.0, gbox.1`, size `gbox.2 × gbox.3`, row-major),
    /// computed when rays first need them: neighbouring rays share taps.
    /// A SIMD vector each, so that a ray reads a tap's gradient in one load
    /// and interpolates its components together.
    gcache: Vec<Vec3A>,
    gbox: (usize, usize, usize, usize),
    /// Per box row, the span of points `[lo, hi)` computed in `gcache`
    /// (empty where `lo >= hi`).
    done: Vec<(usize, usize)>,
    /// Per box row, the span a cell's rays need.
    want: Vec<(usize, usize)>,
}

impl Resampled {
    /// Sizes the buffers for `rays` rays padded to `padded`; the padding
    /// rays lie on no slice, with taps at the lattice's first point.
    fn size(&mut self, rays: usize, padded: usize) {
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

/// Per-worker scratch of the oblique march.
#[derive(Default)]
pub struct ObliqueScratch {
    slices: [Resampled; 2],
    bufs: Samples,
}

/// A cell's samples of the live rays (dense), and the tile's accumulators.
#[derive(Default)]
struct Samples {
    /// The groups of [`LANES`] rays with a lane that takes from the cell.
    live: Vec<u32>,
    /// Per ray: does it take from the cell.
    on: Vec<bool>,
    /// The ray of each dense lane of the per-sample passes.
    dense: Vec<u32>,
    /// Whole groups: does the dense lane's ray take from the cell.
    keep: Vec<bool>,
    b0: Vec<f32>,
    b1: Vec<f32>,
    g0: [Vec<f32>; 3],
    g1: [Vec<f32>; 3],
    sr: Vec<f32>,
    sg: Vec<f32>,
    sb: Vec<f32>,
    sa: Vec<f32>,
    s: Vec<f32>,
    idx: Vec<u32>,
    cell: Vec<f32>,
    p: Vec<f32>,
    /// Dense I and T of the live rays.
    dr: Vec<f32>,
    dg: Vec<f32>,
    db: Vec<f32>,
    dt: Vec<f32>,
    /// The tile's I and T per ray.
    ir: Vec<f32>,
    ig: Vec<f32>,
    ib: Vec<f32>,
    tt: Vec<f32>,
    /// Per ray `[I_r, I_g, I_b, T]`, where only the live lanes go on (N >
    /// 2): a lane's accumulators are one load and one store there, `T`
    /// also kept in `tt` for the tests.
    acc: Vec<[f32; 4]>,
}

/// Where one slice's lattice points lie in the volume and the lattice.
struct PlaneAt {
    /// Linear index of the slice's first point (the volume's own plane).
    base: usize,
    /// Linear-index steps along the plane's u and v axes.
    su: usize,
    sv: usize,
    /// Points along u and v.
    nu: usize,
    nv: usize,
    /// The whole lattice's plane.
    plane: usize,
    /// The plane is neither face of the lattice along the principal axis.
    interior: bool,
}

/// Rays per group of the tile march's lanes.
const LANES: usize = 8;
// The live-group scan reads a group's lane bits as one u64.
const _: () = assert!(LANES == 8);

/// `on[r]`: ray `r`'s crossings lie on both slices of a cell and it has not
/// terminated.
fn reaching(in0: &[bool], in1: &[bool], tt: &[f32], thr: f32, on: &mut [bool]) {
    for (r, on) in on.iter_mut().enumerate() {
        *on = in0[r] & in1[r] & (tt[r] >= thr);
    }
}

/// Which rays the dense lanes of the per-sample passes hold.
enum Lanes<'a> {
    /// Whole groups of [`LANES`] rays, by group.
    Groups(&'a [u32]),
    /// One ray per lane.
    Rays(&'a [u32]),
}

impl<'a> Lanes<'a> {
    /// Whole `live` groups, or the rays of `dense`.
    fn of(whole: bool, live: &'a [u32], dense: &'a [u32]) -> Lanes<'a> {
        if whole {
            Lanes::Groups(live)
        } else {
            Lanes::Rays(dense)
        }
    }

    /// `dense[q] = per_ray[ray of lane q]`.
    fn load(&self, per_ray: &[f32], dense: &mut [f32]) {
        match self {
            Lanes::Groups(gs) => {
                for (d, &g) in dense.chunks_exact_mut(LANES).zip(gs.iter()) {
                    d.copy_from_slice(&per_ray[g as usize * LANES..(g as usize + 1) * LANES]);
                }
            }
            Lanes::Rays(rs) => {
                for (d, &r) in dense.iter_mut().zip(rs.iter()) {
                    *d = per_ray[r as usize];
                }
            }
        }
    }
}

/// `per_ray[ray of lane q] = dense[q]` for whole groups `live` (lane `q`
/// is ray `live[q / 8]·8 + q % 8`): the other mode keeps its lanes'
/// accumulators in [`Samples::acc`].
fn store_groups(live: &[u32], dense: &[f32], per_ray: &mut [f32]) {
    for (d, &g) in dense.chunks_exact(LANES).zip(live) {
        per_ray[g as usize * LANES..(g as usize + 1) * LANES].copy_from_slice(d);
    }
}

fn fill<T: Clone>(v: &mut Vec<T>, len: usize, x: T) {
    v.clear();
    v.resize(len, x);
}

/// Makes `v` at least `len` long, keeping what it holds: for buffers whose
/// first `len` values are written before they are read (a memset of them
/// every cell was 3 % of a frame).
fn grow<T: Clone + Default>(v: &mut Vec<T>, len: usize) {
    if v.len() < len {
        v.resize(len, T::default());
    }
}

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

/// An integer-valued f32 of magnitude below 2^22 as i32, by its bits
/// after adding 1.5·2^23 (whose ulp is 1): `x as i32` saturates, which
/// costs a NaN and range check per value in the hot loop. Used only for
/// the stored values of integer volumes (at most 16 bits).
#[inline(always)]
fn small_int(x: f32) -> i32 {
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
        };
        match cached {
            Some(t) => job.tables = t,
            None => job.build_tables(vol),
        }
        job.occupancy(vol);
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

    /// True when the TF is transparent over the stored values `[lo, hi]`.
    #[inline]
    fn empty(&self, lo: f32, hi: f32) -> bool {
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
    fn empty_exact(&self, lo: f32, hi: f32) -> bool {
        let a = self.s_of(self.value_f32(lo)) as f64;
        let b = self.s_of(self.value_f32(hi)) as f64;
        self.tf.max_opacity(a.min(b), a.max(b)) == 0.0
    }

    /// Normalised scalar of the voxel at linear index `i`.
    #[inline]
    fn s_at<T: Voxel>(&self, data: &[T], i: usize) -> f32 {
        match &self.tables.s_lut {
            Some((lo, lut)) => lut[(data[i].to_i32() - lo) as usize],
            None => self.s_of(self.value_f32(data[i].to_f32())),
        }
    }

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

    /// Locates the crossings of the tile's rays with view-order slice `k`:
    /// inside flags, taps and weights (the taps are gathered on demand, by
    /// [`ObliqueJob::gather`]).
    #[inline(always)]
    fn locate(&self, t: Region, k: usize, out: &mut Resampled) {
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
            for c in 0..w {
                let i = (t.x + c) as f64;
                let u = i.mul_add(sc[0], j.mul_add(sr[0], base[0]));
                let v = i.mul_add(sc[1], j.mul_add(sr[1], base[1]));
                ins[c] = inside(u, nu) & inside(v, nv);
                let (iu, fu) = tap(u, nu);
                let (iv, fv) = tap(v, nv);
                fus[c] = fu;
                fvs[c] = fv;
                us[c] = index_of(iu);
                vs[c] = index_of(iv);
                // The linear index in f64 (exact: integers below 2^53), so
                // this loop has no integer multiply by lane.
                bases[c] = big_index_of(iu.mul_add(suf, iv.mul_add(svf, planef)));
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
    fn gather_group<T: Voxel>(&self, data: &[T], out: &mut Resampled, g: usize, ranges: bool) {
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
    fn gather_groups<T: Voxel>(&self, data: &[T], out: &mut Resampled, live: &[u32]) {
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

    /// True when the brick holding ray `r`'s taps in slice `s` is
    /// transparent; `plane_part` is the brick index's part along the
    /// principal axis (of the cell's lower plane). Taps `i0, i0 + 1` both
    /// lie in brick `i0 / 8` (and `i0 ≤ n - 2` keeps it in range).
    #[inline(always)]
    fn brick_clear(&self, s: &Resampled, r: usize, plane_part: usize) -> bool {
        match &self.tables.flags {
            Some(flags) => flags[s.brick[r] as usize + plane_part],
            None => false,
        }
    }

    /// The lattice gradients of slice `s.k` at box points `a..b` of box
    /// row `row`; `at` is the slice's [`PlaneAt`].
    fn gradient_row<T: Voxel>(&self, data: &[T], s: &mut Resampled, at: &PlaneAt, row: usize, a: usize, b: usize) {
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
    fn slice_gradients<T: Voxel>(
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

    /// Where slice `s.k`'s lattice points lie, for [`ObliqueJob::gradient_row`].
    fn plane_at(&self, s: &Resampled) -> PlaneAt {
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

    /// True when no ray of tile `t` can take a sample of cell `k`: its
    /// crossings miss a slice, or every brick their taps can touch is
    /// transparent. The crossings are affine in the pixel, so the tile's
    /// four corners bound them.
    #[inline(always)]
    fn tile_cell_empty(&self, t: Region, k: usize) -> bool {
        let o = self.o;
        let (nu, nv) = o.plane_dims();
        let (mut umin, mut umax, mut vmin, mut vmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        let (x1, y1) = (t.x + t.width - 1, t.y + t.height - 1);
        // At N = 1 a cell's one sample is its entry face's value: only
        // slice k's taps matter (slice k + 1 need only be reached).
        let used: &[usize] = if self.n == 1 { &[k] } else { &[k, k + 1] };
        for &kk in used {
            for (i, j) in [(t.x, t.y), (x1, t.y), (t.x, y1), (x1, y1)] {
                let (u, v) = o.crossing(kk, i, j);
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
        let mut skipped = 0u64;
        for k in self.cells.0..self.cells.1 {
            if self.ert && k % 4 == 0 && sc.tt.iter().all(|&x| x < ERT_THRESHOLD) {
                break;
            }
            if self.tile_cell_empty(t, k) {
                skipped += rays as u64;
                continue;
            }
            // Slice k lives in buffer k % 2, slice k + 1 in the other; each
            // is located once, when a cell first needs it.
            let [s0, s1] = &mut scratch.slices;
            let (front, back) = if k % 2 == 0 { (s0, s1) } else { (s1, s0) };
            if front.k != k {
                self.locate(t, k, front);
            }
            if back.k != k + 1 {
                self.locate(t, k + 1, back);
            }
            // Lane bits: on both slices, not terminated, and (skipping)
            // not proved transparent by the occupancy bits or the bricks.
            let plane_lo = if one { self.local_plane(k) } else { self.local_plane(k).min(self.local_plane(k + 1)) };
            // At N = 1 on a view along −a the entry plane can be the last
            // one, n − 1, which the last brick holds (brick b holds planes
            // 4b ..= 4b + 4), not a brick past it.
            let plane_part = (plane_lo / BRICK).min(last_brick) * self.brick_stride[self.o.axis];
            reaching(&front.inside, &back.inside, &sc.tt, thr, &mut sc.on);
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
                shade_light(n, m, &sc.g0, g1, self.light, &self.phong, &mut sc.sr, &mut sc.sg, &mut sc.sb);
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

    /// SPEC 4 with the view's `L` on every live ray's cell.
    #[inline(always)]
    fn correct(&self, m: usize, sc: &mut Samples) {
        let (n, l) = (self.n, self.l);
        if n == 1 && l == 1.0 {
            return;
        }
        match self.mode {
            Correction::None => {}
            Correction::Classic => {
                let e = l / n as f32;
                for a in sc.sa[..n * m].iter_mut() {
                    *a = classic_fast(*a, e);
                }
            }
            // One sample: every correction is 1 - (1 - α)^L.
            Correction::Ctf | Correction::CtfQuadratic if n == 1 => {
                for a in sc.sa[..m].iter_mut() {
                    *a = classic_fast(*a, l);
                }
            }
            Correction::Ctf | Correction::CtfQuadratic => {
                grow(&mut sc.p, m);
                if self.mode == Correction::Ctf {
                    grow(&mut sc.cell, BATCH_SCRATCH * m);
                    ctf_p_f32_batch(&sc.sa[..n * m], n, l, &mut sc.p[..m], &mut sc.cell);
                } else {
                    fill(&mut sc.cell, n, 0.0);
                    for i in 0..m {
                        for j in 0..n {
                            sc.cell[j] = sc.sa[j * m + i];
                        }
                        sc.p[i] = ctf_quadratic_p_f32(&sc.cell, l);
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
