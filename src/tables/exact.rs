//! The exact tables of one render as plain arrays, and the rules for which
//! of them a view gets: the CPU march and the backends that keep their own
//! copy (the Vulkan backend uploads them) decide alike.

use super::cells::{CellTable, MAX_CELL_SPAN};
use super::pairs::ctf_pair_table;
use super::qtable::IntTable;
use super::runs::zero_runs;
use crate::correction::Correction;
use crate::render::{Normalise, RenderParams};
use crate::tf::TransferFunction;
use crate::volume::Volume;

/// Whether the per-pair tables (CTF factors, composited cells) of a range
/// of `span` stored values at N = `n` pay for themselves in a view of
/// `ray_cells` ray-cells ([`crate::render::Setup::ray_cells`], the whole
/// image's, so that every region and tile of it decides alike): their
/// `span²·N` samples cost about what as many ray-cells' do, so they are
/// built where that is small in itself (2^24 samples, about a tenth of a
/// second) or no more than the view's ray-cells. (A 3×4×5 volume at
/// N = 4096 once built 2.7·10^8 of them for 12 rays: minutes.)
pub(crate) fn pairs_pay(span: usize, n: usize, ray_cells: u64) -> bool {
    let entries = (span * span) as u64;
    entries.saturating_mul(n as u64) <= 1 << 24 || entries <= ray_cells
}

/// Whether a range of `span` stored values gets the per-pair CTF factor
/// table at N = `n` (the one rule for the CPU march and [`ExactTables`]);
/// `pay`: [`pairs_pay`].
pub(crate) fn has_pairs(mode: Correction, n: usize, span: usize, pay: bool) -> bool {
    mode.is_ctf() && n > 1 && span <= MAX_CELL_SPAN && pay
}

/// Whether a range of `span` stored values gets the pre-composited cell
/// table (shading off: a shaded cell depends on more than its two values);
/// `pay`: [`pairs_pay`].
pub(crate) fn has_cells(shading: bool, span: usize, pay: bool) -> bool {
    !shading && span <= MAX_CELL_SPAN && pay
}

/// The tables of one (volume range, TF, normalisation, N, correction,
/// shading, skipping).
#[derive(Debug, Clone)]
pub struct ExactTables {
    /// The lowest stored value.
    pub smin: i32,
    /// Stored values in the range (`smax - smin + 1`).
    pub span: usize,
    /// Per sample numerator `q = (N - j)·(v0 - smin) + j·(v1 - smin)`: the
    /// sample's RGBA, the classic correction baked in for `classic`.
    pub qtab: Vec<[f32; 4]>,
    /// Per stored value `v`, the largest `h` with the TF transparent over
    /// `[v, h]` (skipping on, ranges up to [`MAX_RUNS_SPAN`]).
    pub runs: Option<Vec<i32>>,
    /// The CTF factor per cell `(v0, v1)` (CTF modes, N > 1, 8-bit ranges).
    pub pairs: Option<Vec<f32>>,
    /// The pre-composited cell per `(v0, v1)` (shading off, 8-bit ranges).
    pub cells: Option<Vec<[f32; 4]>>,
}

impl ExactTables {
    /// The tables for `vol` rendered with `tf` and `p`, or `None` where the
    /// volume is not integer or its range too wide for a q-table.
    pub fn build(vol: &Volume, tf: &TransferFunction, p: &RenderParams) -> Option<ExactTables> {
        let (smin, smax) = vol.integer_range()?;
        let (lo, hi) = p.lo_hi(vol);
        let norm = Normalise { lo, hi };
        let n = p.oversample;
        let q = IntTable::build(smin, smax, n, vol.scaling(), norm, tf, p.correction, 1.0)?;
        let span = (smax as i64 - smin as i64 + 1) as usize;
        let pay = pairs_pay(span, n, p.setup(vol).ok()?.ray_cells());
        let pairs = has_pairs(p.correction, n, span, pay).then(|| ctf_pair_table(&q, smin, smax, n, p.correction));
        let cells = if has_cells(p.shading, span, pay) {
            CellTable::build(smin, smax, n, vol.scaling(), norm, tf, p.correction, pairs.as_deref())
                .map(CellTable::pairs_layout)
        } else {
            None
        };
        let runs = if p.skipping {
            zero_runs(smin, smax, |a, b| {
                let s = |x: f32| norm.s_f64(vol.apply_scaling(x) as f64);
                tf.max_opacity(s(a), s(b)) == 0.0
            })
        } else {
            None
        };
        Some(ExactTables { smin, span, qtab: q.rgba, runs, pairs, cells })
    }
}

#[cfg(test)]
mod tests {
    use super::pairs_pay;

    #[test]
    fn pair_tables_are_built_where_they_pay() {
        // The engine at any N: 65536 pairs against 8.3 million ray-cells.
        assert!(pairs_pay(256, 4096, 256 * 256 * 127));
        // A tiny volume: always at a moderate N, never at a huge one.
        assert!(pairs_pay(256, 256, 12 * 4));
        assert!(!pairs_pay(256, 257, 12 * 4));
        assert!(!pairs_pay(256, 4096, 12 * 4));
        // A narrow range always pays.
        assert!(pairs_pay(16, 4096, 1));
    }
}
