//! Empty-space skipping in the axis march: which cells the TF makes
//! transparent (by the transparent runs where the range allows, else by
//! the TF's exact maximum opacity), and the spans of rays still to march.

use super::{Classifier, TileJob};
use crate::render::ERT_THRESHOLD;
use crate::tables::zero_runs;
use crate::volume::Volume;
use std::sync::Arc;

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

    /// True when the TF is transparent over the stored range `[lo, hi]`:
    /// from the precomputed runs where there are, else evaluated.
    pub(super) fn empty(&self, lo: f32, hi: f32) -> bool {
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
}
