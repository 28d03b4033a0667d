//! The cell table: whole cells of an unshaded integer volume of a narrow
//! range pre-composited per pair of stored values, in f64.

use super::qtable::sample_value;
use crate::correction::Correction;
use crate::render::Normalise;
use crate::tf::TransferFunction;
use crate::volume::Scaling;

/// Whole cells pre-composited, for unshaded integer volumes whose stored
/// range spans at most 256 values: the N samples of a cell depend only on
/// its two stored values, so a table indexed by the pair holds the cell's
/// colour `I` and transparency `T`, composited and corrected in f64. A ray
/// then does one lookup and one composite per cell instead of N. At N = 1
/// a cell is its entry sample alone, so the table has one entry per `v0`.
#[derive(Debug)]
pub struct CellTable {
    /// Number of stored values (`smax - smin + 1`); the index of a cell is
    /// `(v0 - smin)·span + (v1 - smin)`, or `v0 - smin` where
    /// [`CellTable::by_entry`].
    pub span: usize,
    /// N = 1: one entry per entry value (every `v1` gives the same cell).
    pub by_entry: bool,
    /// Composited colour and opacity `1 - T` of each cell, together so a
    /// lookup touches one cache line. Opacity rather than `T` so that
    /// `T - T·a` rounds once.
    pub rgba: Vec<[f32; 4]>,
}

/// Largest stored range (values) the cell table covers.
pub const MAX_CELL_SPAN: usize = 256;

/// Most memory a cell table's build may take: its decimated copies of the
/// samples hold about `32·N·((span - 1)·N + 1)` bytes, N² in all (a 256-value
/// range at N = 4096 would be 137 GB). Up to N = 181 fits at any span; above
/// it the march classifies sample by sample (the per-sample tables).
pub const MAX_CELL_BUILD_BYTES: u64 = 256 << 20;

/// The bytes [`CellTable::build`] allocates for a range of `span` values at
/// N = `n` (the samples, their channels and the decimated copies).
pub fn cell_build_bytes(span: usize, n: usize) -> u64 {
    let len = (span.max(1) as u64 - 1).saturating_mul(n as u64).saturating_add(1);
    // samples (32 B) + channels (32 B) + decimated copies (about 32·(n-1) B) per sample.
    len.saturating_mul(32).saturating_mul(n as u64 + 1)
}

impl CellTable {
    /// Builds the table, or `None` for ranges wider than [`MAX_CELL_SPAN`]
    /// or where the build would take more than [`MAX_CELL_BUILD_BYTES`].
    /// `pairs`, where given, is [`super::ctf_pair_table`] of the same
    /// range: the CTF modes take their per-cell factor from it.
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        smin: i32,
        smax: i32,
        n: usize,
        scaling: Option<Scaling>,
        norm: Normalise,
        tf: &TransferFunction,
        mode: Correction,
        pairs: Option<&[f32]>,
    ) -> Option<CellTable> {
        use rayon::prelude::*;
        let span = (smax as i64 - smin as i64 + 1) as usize;
        if span > MAX_CELL_SPAN || cell_build_bytes(span, n) > MAX_CELL_BUILD_BYTES {
            return None;
        }
        let value = |stored: f64| sample_value(scaling, stored);
        // Sample j of the cell (v0, v1) lies at the numerator
        // q = (n - j)·(v0 - smin) + j·(v1 - smin), value smin + q / n (the
        // q-table's samples): classify each q once, with the per-sample
        // classic correction baked in, instead of once per pair and sample.
        let len = (span - 1) * n + 1;
        let bake_classic = mode == Correction::Classic && n > 1;
        let samples: Vec<[f64; 4]> = (0..len)
            .into_par_iter()
            .map(|q| {
                let c = tf.eval(norm.s_f64(value(smin as f64 + q as f64 / n as f64)));
                let a = if bake_classic { crate::correction::classic_f64(c[3], 1.0 / n as f64) } else { c[3] };
                [c[0], c[1], c[2], a]
            })
            .collect();
        // Channel-major, so a row's cells load their samples as strided
        // vectors.
        let channel = |k: usize| samples.iter().map(|c| c[k]).collect::<Vec<f64>>();
        let (sr, sg, sb, sa) = (channel(0), channel(1), channel(2), channel(3));
        // decimated[j][r][c][k] = channel c of sample r + j·k (j ≥ 1,
        // r < j): n²·span values in all, so that each (row, sample) reads
        // its cells' samples contiguously.
        let decimated: Vec<Vec<[Vec<f64>; 4]>> = (0..n)
            .map(|j| {
                (0..j)
                    .map(|r| {
                        let take = |c: &Vec<f64>| c.iter().skip(r).step_by(j).copied().collect::<Vec<f64>>();
                        [take(&sr), take(&sg), take(&sb), take(&sa)]
                    })
                    .collect()
            })
            .collect();
        let per_cell = mode.is_ctf() && n > 1;
        let ones = vec![1.0f32; span];
        // At N = 1 sample 0 alone (q = v0 - smin) makes the cell: one
        // column, b = 0, stands for every v1.
        let (by_entry, cols) = (n == 1, if n == 1 { 1 } else { span });
        let mut rgba = vec![[0.0f32; 4]; span * cols];
        // A job per row: rows differ widely in cost (CTF's transparent
        // entries cost nothing), which rayon's default runs leave uneven.
        rgba.par_chunks_mut(cols).with_max_len(1).enumerate().for_each(|(a, row)| {
            let span = cols;
            // The per-pair CTF factor the per-sample path uses (one
            // root per pair for both tables); 1 where nothing corrects
            // per cell (multiplying by it changes no bit).
            // CTF with a transparent entry sample corrects the whole cell
            // to 0: the row stays as made, all zero.
            if per_cell && sa[n * a] <= 0.0 {
                return;
            }
            let factor = match pairs {
                Some(p) if per_cell => &p[a * span..(a + 1) * span],
                None if per_cell => {
                    row.copy_from_slice(&cell_row_solved(&samples, a, span, n, mode));
                    return;
                }
                _ => &ones[..],
            };
            let (mut ir, mut ig, mut ib, mut t) =
                (vec![0.0f64; span], vec![0.0; span], vec![0.0; span], vec![1.0; span]);
            let factor = &factor[..span];
            for j in 0..n {
                let base = (n - j) * a;
                if j == 0 {
                    // Every cell of the row enters at the same sample.
                    let (cr, cg, cb, ca) = (sr[base], sg[base], sb[base], sa[base]);
                    for b in 0..span {
                        let alpha = (f64::from(factor[b]) * ca).clamp(0.0, 1.0);
                        let w = t[b] * alpha;
                        ir[b] += w * cr;
                        ig[b] += w * cg;
                        ib[b] += w * cb;
                        t[b] *= 1.0 - alpha;
                    }
                    continue;
                }
                // Sample j of cell b is q = base + j·b: the decimated
                // channels of stride j and residue base mod j hold the
                // row's samples contiguously, so this loop vectorises.
                let d = &decimated[j][base % j];
                let k0 = base / j;
                let (cr, cg, cb, ca) =
                    (&d[0][k0..k0 + span], &d[1][k0..k0 + span], &d[2][k0..k0 + span], &d[3][k0..k0 + span]);
                composite_row(factor, [cr, cg, cb, ca], &mut ir, &mut ig, &mut ib, &mut t);
            }
            for (b, out) in row.iter_mut().enumerate() {
                *out = [ir[b] as f32, ig[b] as f32, ib[b] as f32, (1.0 - t[b]) as f32];
            }
        });
        let out = CellTable { span, by_entry, rgba };
        Some(out)
    }
}

impl CellTable {
    /// The table as `span × span` cells indexed `(v0 - smin)·span + (v1 -
    /// smin)` (what the GPU's shaders index at every N).
    pub fn pairs_layout(self) -> Vec<[f32; 4]> {
        if !self.by_entry {
            return self.rgba;
        }
        let span = self.span;
        (0..span * span).map(|i| self.rgba[i / span]).collect()
    }
}

/// Composites one sample of every cell of a cell-table row (sample `b` of
/// `samples` for cell `b`, its opacity scaled by `factor[b]`), in f64. Its
/// own function, so that the accumulators are arguments LLVM knows apart
/// from the samples and the loop vectorises.
#[inline]
fn composite_row(factor: &[f32], samples: [&[f64]; 4], ir: &mut [f64], ig: &mut [f64], ib: &mut [f64], t: &mut [f64]) {
    let [cr, cg, cb, ca] = samples;
    let span = factor.len();
    let (cr, cg, cb, ca) = (&cr[..span], &cg[..span], &cb[..span], &ca[..span]);
    let (ir, ig, ib, t) = (&mut ir[..span], &mut ig[..span], &mut ib[..span], &mut t[..span]);
    for b in 0..span {
        let alpha = (f64::from(factor[b]) * ca[b]).clamp(0.0, 1.0);
        let w = t[b] * alpha;
        ir[b] += w * cr[b];
        ig[b] += w * cg[b];
        ib[b] += w * cb[b];
        t[b] *= 1.0 - alpha;
    }
}

/// One row (`v0 = smin + a`) of the cell table, each cell's correction
/// solved in f64 (where no pair table gives the CTF factor).
fn cell_row_solved(samples: &[[f64; 4]], a: usize, span: usize, n: usize, mode: Correction) -> Vec<[f32; 4]> {
    let mut alphas = vec![0.0f64; n];
    (0..span)
        .map(|b| {
            for (j, alpha) in alphas.iter_mut().enumerate() {
                *alpha = samples[(n - j) * a + j * b][3];
            }
            crate::correction::correct_cell_f64(mode, &mut alphas, 1.0);
            let (mut i, mut t) = ([0.0f64; 3], 1.0f64);
            for (j, alpha) in alphas.iter().enumerate() {
                let c = &samples[(n - j) * a + j * b];
                for k in 0..3 {
                    i[k] += t * alpha * c[k];
                }
                t *= 1.0 - alpha;
            }
            [i[0] as f32, i[1] as f32, i[2] as f32, (1.0 - t) as f32]
        })
        .collect()
}
