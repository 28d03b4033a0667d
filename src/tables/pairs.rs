//! The pair table: the CTF factor of every cell `(v0, v1)` of a narrow
//! integer range, solved once by the per-ray path's f32 maths.

use super::qtable::IntTable;
use crate::correction::{ctf_cell_factor_f32, ctf_p_f32_batch_steps, Correction, BATCH_SCRATCH};
use rayon::prelude::*;

/// Vectorised Newton steps of the pair table's solve: a table is built
/// once, so a few more steps than a frame's rays take (3) leave almost no
/// cell to the slow scalar fallback.
const PAIR_STEPS: usize = 6;

/// The CTF factor for every pair of stored values `(v0, v1)` of a small
/// integer range, by the per-ray path's f32 maths.
pub fn ctf_pair_table(t: &IntTable, smin: i32, smax: i32, n: usize, mode: Correction) -> Vec<f32> {
    let span = (smax - smin + 1) as usize;
    let mut out = vec![0.0f32; span * span];
    // A job per row: transparent entries make some rows free.
    out.par_chunks_mut(span).with_max_len(1).enumerate().for_each(|(a, row)| {
        let v0 = smin + a as i32;
        let alpha = |j: usize, b: usize| {
            let q = (n - j) as i32 * v0 + j as i32 * (smin + b as i32) - t.qmin;
            t.rgba[q as usize][3]
        };
        // α_1 = α(v0) = 0: CTF's factor is 0 for the whole row (already so).
        if alpha(0, 0) <= 0.0 {
            return;
        }
        if mode == Correction::Ctf {
            // A row's cells at once, as the per-ray path solves its rays
            // (`ctf_p_f32_batch`, sample-major): vectorised Newton steps.
            let mut sa = vec![0.0f32; n * span];
            for j in 0..n {
                for b in 0..span {
                    sa[j * span + b] = alpha(j, b);
                }
            }
            let mut scratch = vec![0.0f32; BATCH_SCRATCH * span];
            ctf_p_f32_batch_steps(&sa, n, 1.0, row, &mut scratch, PAIR_STEPS);
        } else {
            let mut cell = vec![0.0f32; n];
            for (b, slot) in row.iter_mut().enumerate() {
                for (j, c) in cell.iter_mut().enumerate() {
                    *c = alpha(j, b);
                }
                *slot = if cell[0] <= 0.0 { 0.0 } else { ctf_cell_factor_f32(mode, &cell) };
            }
        }
    });
    out
}
