//! Empty-space skipping in the axis march: which cells the TF makes
//! transparent (by the transparent runs where the range allows, else by
//! the TF's exact maximum opacity), the runs of a tile's cells that lie in
//! transparent bricks (skipped before their slices are loaded), and the
//! spans of rays still to march.

use super::{Classifier, TileJob};
use crate::cpu::bricks::{Bricks, BRICK};
use crate::render::{AxisMap, Region, ERT_THRESHOLD};
use crate::tables::zero_runs;
use crate::volume::Volume;
use std::sync::Arc;

/// The volume's bricks and, for one TF and normalisation, a flag per
/// brick: whether the TF is transparent over its range.
#[derive(Clone)]
pub struct BrickFlags {
    /// The volume's bricks.
    pub bricks: Arc<Bricks>,
    /// [`Bricks::flags`] of [`TileJob::empty`].
    pub flags: Arc<Vec<bool>>,
}

/// The lattice points `lo..=hi` along `am`'s volume axis that the view
/// indices `v0..v1` cover.
fn points(am: &AxisMap, v0: usize, v1: usize) -> (usize, usize) {
    if am.stride > 0 {
        (v0, v1 - 1)
    } else {
        (am.len - v1, am.len - 1 - v0)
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

impl<'a> TileJob<'a> {
    /// Precomputes [`TileJob::zero_upto`] for integer ranges of up to 4097
    /// values. Transparency over `[v, h]` implies it over `[v + 1, h]`, so
    /// one pointer sweeps the range: O(range) exact evaluations.
    pub(super) fn with_zero_runs(mut self, vol: &Volume) -> TileJob<'a> {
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

    /// Whether cells can be found clear by one lookup each: skipping on and
    /// some stored value transparent, with the transparent runs (integer
    /// ranges of up to 4097 values). Then the march skips whole bricks, and
    /// groups of rays in shaded cells.
    pub fn has_clear_runs(&self) -> bool {
        self.skipping && self.luts.any_clear && self.luts.zero_upto.is_some()
    }

    /// Marches with `b`'s transparent bricks skipped.
    pub fn with_bricks(mut self, b: BrickFlags) -> TileJob<'a> {
        self.bricks = Some(b);
        self
    }

    /// Per brick along the depth axis (volume order), whether every brick
    /// that holds a lattice point of tile `t`'s rays there is transparent,
    /// into `out`; false when there are no bricks or none is.
    pub(super) fn clear_depth_bricks(&self, t: Region, out: &mut Vec<bool>) -> bool {
        out.clear();
        let Some(BrickFlags { bricks, flags }) = &self.bricks else {
            return false;
        };
        let c = bricks.count;
        let stride = [1, c[0], c[0] * c[1]];
        let geo = &self.geo;
        // The tile's bricks across the rays, per image axis.
        let across = |am: &AxisMap, v0: usize, len: usize| {
            let (lo, hi) = points(am, v0, v0 + len);
            let last = c[am.axis] - 1;
            ((lo / BRICK).min(last)..=(hi / BRICK).min(last), stride[am.axis])
        };
        let (cols, sc) = across(&geo.col, t.x, t.width);
        let (rows, sr) = across(&geo.row, t.y, t.height);
        let sd = stride[geo.depth.axis];
        let mut any = false;
        out.extend((0..c[geo.depth.axis]).map(|d| {
            let clear = rows.clone().all(|r| cols.clone().all(|k| flags[d * sd + r * sr + k * sc]));
            any |= clear;
            clear
        }));
        any
    }

    /// The first cell from `m` on (before `end`) that does not lie in a
    /// brick `clear` marks (`m` itself where it does not): the cells of
    /// brick `b` along the depth axis lie between its points `4b ..= 4b + 4`.
    #[inline]
    pub(super) fn past_clear_bricks(&self, mut m: usize, end: usize, clear: &[bool]) -> usize {
        let d = &self.geo.depth;
        while m < end {
            // The cell's lower lattice point along the volume axis.
            let lower = if d.stride > 0 { m } else { d.len - 2 - m };
            let b = lower / BRICK;
            if !clear[b] {
                break;
            }
            m = if d.stride > 0 { (b + 1) * BRICK } else { d.len - 1 - b * BRICK };
        }
        m.min(end)
    }

    /// True when the TF is transparent over the stored range `[lo, hi]`:
    /// from the precomputed runs where there are, else evaluated.
    pub(crate) fn empty(&self, lo: f32, hi: f32) -> bool {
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
    pub(super) fn live_spans(
        &self,
        v0i: &[i32],
        v1i: &[i32],
        tt: &[f32],
        rays: usize,
        spans: &mut Vec<(usize, usize)>,
    ) {
        spans.clear();
        let thr = if self.ert { ERT_THRESHOLD } else { 0.0 };
        // No cell is clear where no stored value is transparent.
        let runs = self.has_clear_runs();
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
}
