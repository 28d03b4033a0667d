//! The unshaded integer march's sparse CTF cells: where few of a tile's
//! rays take anything from a cell (a CT under a bone TF: most rays of a
//! visible slice see air or soft tissue), only those are classified,
//! solved and composited, packed into dense arrays so the loops stay
//! vectorised. A ray left out would come out of the cell bit for bit as it
//! went in: it has stopped, or its entry sample is transparent, so its
//! factor is 0 (SPEC 4).

use super::cells::classify_soa;
use super::{Classifier, TileJob};
use crate::cpu::kernels::{composite, Accum};
use crate::cpu::scratch::CtfScratch;
use crate::render::ERT_THRESHOLD;

/// The packed rays' buffers: their index in the tile, values and
/// accumulators.
#[derive(Default)]
pub struct Packed {
    rays: Vec<u32>,
    v0: Vec<i32>,
    v1: Vec<i32>,
    acc: [Vec<f32>; 4],
}

/// The tile's buffers a packed cell works in (its samples, CTF factors and
/// accumulators).
pub(super) struct Work<'s> {
    pub samples: [&'s mut [f32]; 4],
    pub fidx: &'s mut [u32],
    pub p: &'s mut [f32],
    pub ctf: &'s mut CtfScratch,
    pub packed: &'s mut Packed,
    pub acc: Accum<'s>,
}

/// Above this share of live rays the tile's dense loops are cheaper than
/// packing them.
const DENSE_ABOVE: f32 = 0.75;

impl<'a> TileJob<'a> {
    /// Marches the cell between the slices `v0i` and `v1i` over its live
    /// rays only; false (nothing done) where the classifier has no integer
    /// table or most rays are live, for the dense path.
    pub(super) fn composite_packed(&self, v0i: &[i32], v1i: &[i32], rays: usize, w: Work) -> bool {
        let n = self.n;
        // Only CTF's cells: its solve is worth packing for; classic's
        // classification alone was not (the CT head at N = 5, 20-30 %
        // slower packed).
        let (Classifier::Table { table, .. }, true) = (&self.classifier, self.mode.is_ctf() && n > 1) else {
            return false;
        };
        let thr = if self.ert { ERT_THRESHOLD } else { 0.0 };
        let Work { samples: [sr, sg, sb, sa], fidx, p, ctf: ctf_scratch, packed: pk, acc } = w;
        let (v0i, v1i, tt) = (&v0i[..rays], &v1i[..rays], &acc.tt[..rays]);
        pk.rays.resize(rays, 0);
        // Branch-free: every ray's index is written, and kept where it is
        // live (which rays are is data: a branch on it mispredicts).
        let mut k = 0;
        let entry = |v0: i32| table.rgba[((n as i32 * v0 - table.qmin) as u32 as usize).min(table.rgba.len() - 1)][3];
        for i in 0..rays {
            let visible = !self.skipping || entry(v0i[i]) > 0.0;
            pk.rays[k] = i as u32;
            k += usize::from(visible & (tt[i] >= thr));
        }
        if k as f32 > DENSE_ABOVE * rays as f32 {
            return false;
        }
        if k == 0 {
            return true;
        }
        let idx = &pk.rays[..k];
        pk.v0.clear();
        pk.v0.extend(idx.iter().map(|&i| v0i[i as usize]));
        pk.v1.clear();
        pk.v1.extend(idx.iter().map(|&i| v1i[i as usize]));
        classify_soa(table, n, &pk.v0, &pk.v1, k, &[(0, k)], fidx, [&mut *sr, &mut *sg, &mut *sb, &mut *sa]);
        self.ctf(&pk.v0, &pk.v1, k, sa, p, ctf_scratch);
        let tile = [acc.ir, acc.ig, acc.ib, acc.tt];
        for (a, from) in pk.acc.iter_mut().zip(tile.iter()) {
            a.clear();
            a.extend(idx.iter().map(|&i| from[i as usize]));
        }
        let [ir, ig, ib, t] = &mut pk.acc;
        composite(n, k, self.ert, sr, sg, sb, sa, ir, ig, ib, t);
        for (a, to) in pk.acc.iter().zip(tile) {
            for (&i, &x) in idx.iter().zip(a) {
                to[i as usize] = x;
            }
        }
        true
    }
}
