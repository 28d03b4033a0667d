//! The oblique march's per-cell buffers and its dense lanes: the rays that
//! take from a cell, in whole groups of eight or one per lane, gathered
//! from and scattered back to the tile's per-ray arrays.

/// A cell's samples of the live rays (dense), and the tile's accumulators.
#[derive(Default)]
pub(super) struct Samples {
    /// The groups of [`LANES`] rays with a lane that takes from the cell.
    pub(super) live: Vec<u32>,
    /// Per ray: does it take from the cell.
    pub(super) on: Vec<bool>,
    /// The ray of each dense lane of the per-sample passes.
    pub(super) dense: Vec<u32>,
    /// Whole groups: does the dense lane's ray take from the cell.
    pub(super) keep: Vec<bool>,
    pub(super) b0: Vec<f32>,
    pub(super) b1: Vec<f32>,
    pub(super) g0: [Vec<f32>; 3],
    pub(super) g1: [Vec<f32>; 3],
    pub(super) sr: Vec<f32>,
    pub(super) sg: Vec<f32>,
    pub(super) sb: Vec<f32>,
    pub(super) sa: Vec<f32>,
    pub(super) s: Vec<f32>,
    pub(super) idx: Vec<u32>,
    pub(super) cell: Vec<f32>,
    pub(super) p: Vec<f32>,
    /// A per-ray view's per-lane cell length and light direction.
    pub(super) lane_l: Vec<f32>,
    pub(super) lane_light: [Vec<f32>; 3],
    /// A cut view's per-lane kept interval of `k + j/N`.
    pub(super) lane_keep: [Vec<f64>; 2],
    /// Dense I and T of the live rays.
    pub(super) dr: Vec<f32>,
    pub(super) dg: Vec<f32>,
    pub(super) db: Vec<f32>,
    pub(super) dt: Vec<f32>,
    /// The tile's I and T per ray.
    pub(super) ir: Vec<f32>,
    pub(super) ig: Vec<f32>,
    pub(super) ib: Vec<f32>,
    pub(super) tt: Vec<f32>,
    /// Per ray `[I_r, I_g, I_b, T]`, where only the live lanes go on (N >
    /// 2): a lane's accumulators are one load and one store there, `T`
    /// also kept in `tt` for the tests.
    pub(super) acc: Vec<[f32; 4]>,
}

/// Rays per group of the tile march's lanes.
pub(super) const LANES: usize = 8;

/// `on[r]`: ray `r`'s crossings lie on both slices of a cell and it has not
/// terminated.
pub(super) fn reaching(in0: &[bool], in1: &[bool], tt: &[f32], thr: f32, on: &mut [bool]) {
    for (r, on) in on.iter_mut().enumerate() {
        *on = in0[r] & in1[r] & (tt[r] >= thr);
    }
}

/// Which rays the dense lanes of the per-sample passes hold.
pub(super) enum Lanes<'a> {
    /// Whole groups of [`LANES`] rays, by group.
    Groups(&'a [u32]),
    /// One ray per lane.
    Rays(&'a [u32]),
}

impl<'a> Lanes<'a> {
    /// Whole `live` groups, or the rays of `dense`.
    pub(super) fn of(whole: bool, live: &'a [u32], dense: &'a [u32]) -> Lanes<'a> {
        if whole {
            Lanes::Groups(live)
        } else {
            Lanes::Rays(dense)
        }
    }

    /// `dense[q] = per_ray[ray of lane q]`.
    pub(super) fn load<T: Copy>(&self, per_ray: &[T], dense: &mut [T]) {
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
pub(super) fn store_groups(live: &[u32], dense: &[f32], per_ray: &mut [f32]) {
    for (d, &g) in dense.chunks_exact(LANES).zip(live) {
        per_ray[g as usize * LANES..(g as usize + 1) * LANES].copy_from_slice(d);
    }
}

pub(super) fn fill<T: Clone>(v: &mut Vec<T>, len: usize, x: T) {
    v.clear();
    v.resize(len, x);
}

/// Makes `v` at least `len` long, keeping what it holds: for buffers whose
/// first `len` values are written before they are read (a memset of them
/// every cell was 3 % of a frame).
pub(super) fn grow<T: Clone + Default>(v: &mut Vec<T>, len: usize) {
    if v.len() < len {
        v.resize(len, T::default());
    }
}
