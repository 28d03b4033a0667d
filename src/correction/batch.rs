//! The exact CTF factor of many cells at once, f32: vectorised Newton
//! steps across the cells of a tile (or a pair-table row), the scalar
//! safeguarded solver only for the few that do not converge.

use super::fast::{classic_fast_from_log, ln_transmittance};
use super::solve::ctf_p_f32;

/// Newton steps the batched exact CTF solver takes from its start.
const BATCH_STEPS: usize = 3;

/// Scratch values [`ctf_p_f32_batch`] needs per cell.
pub const BATCH_SCRATCH: usize = 3;

/// The exact CTF factor (cell length `l` in units) of many cells at once,
/// f32: `alphas` holds the cells' opacities sample-major (`alphas[j·rays +
/// i]` is sample j of cell i), `out[i]` receives cell i's `p`. `p` solves
/// `1 - Π(1 - p·α_j) = A` with `A = 1 - (1 - α_1)^l` (the log form's
/// equation, [`ctf_p_f32`], exponentiated): Newton from the root the cell
/// would have if its opacities all equalled their mean (exact for a
/// homogeneous cell), a fixed number of steps across all cells so the
/// loops vectorise. The product and its slope come from one pass over the
/// samples, without a log or a division per sample; `1 - Π` is
/// accumulated as the over operator accumulates opacity, so that small
/// opacities keep their precision. A cell that has not converged to f32
/// resolution by then (or left its bracket) is solved again by the
/// safeguarded [`ctf_p_f32`]. A cell whose entry sample is transparent
/// gets `p = 0` (SPEC 4). `scratch` needs [`BATCH_SCRATCH`]`·rays` values.
#[inline(always)]
pub fn ctf_p_f32_batch(alphas: &[f32], n: usize, l: f32, out: &mut [f32], scratch: &mut [f32]) {
    ctf_p_f32_batch_steps(alphas, n, l, out, scratch, BATCH_STEPS);
}

/// Cells [`newton_step`] takes together (a batch of a multiple of it
/// runs no cell alone).
pub const NEWTON_LANES: usize = 16;

/// One Newton step of [`ctf_p_f32_batch_steps`] on the cells `range`
/// (a multiple of `W` long), `W` at a time: `out` holds their `p`, a NaN
/// where the step fails or (the `last` step) has not converged.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn newton_step<const W: usize>(
    a: &[f32],
    rays: usize,
    n: usize,
    range: std::ops::Range<usize>,
    out: &mut [f32],
    target: &[f32],
    upper: &[f32],
    last: bool,
) {
    let start = range.start;
    let (outs, _) = out[range.clone()].as_chunks_mut::<W>();
    let (targets, _) = target[range.clone()].as_chunks::<W>();
    let (uppers, _) = upper[range.clone()].as_chunks::<W>();
    for (k, ((p, target), upper)) in outs.iter_mut().zip(targets).zip(uppers).enumerate() {
        let (mut prod, mut slope, mut dev) = ([1f32; W], [0f32; W], [0f32; W]);
        let i = start + k * W;
        for j in 0..n {
            // One chunk: the slice is W long.
            let (aj, _) = a[j * rays + i..j * rays + i + W].as_chunks::<W>();
            let Some(aj) = aj.first() else {
                return;
            };
            for l in 0..W {
                let x = p[l] * aj[l];
                let g = 1.0 - x;
                // d/dp of Π(1 - p·α_j), then Π itself and 1 - Π.
                slope[l] = slope[l] * g - prod[l] * aj[l];
                prod[l] *= g;
                dev[l] += x * (1.0 - dev[l]);
            }
        }
        for l in 0..W {
            // p - (D - A) / D' with D = 1 - Π, D' = -slope; where the
            // target holds -T (A ≥ 1/2), D - A = T - Π.
            let residual = if target[l] >= 0.0 { dev[l] - target[l] } else { -target[l] - prod[l] };
            let next = p[l] + residual / slope[l];
            // The last step's size says whether the cell has converged:
            // mark the ones that have not with a NaN for the fallback.
            let ok = next.is_finite() && next > 0.0 && next <= upper[l];
            let converged = (next - p[l]).abs() <= 4e-7 * next;
            p[l] = if !ok || (last && !converged) { f32::NAN } else { next };
        }
    }
}

/// [`ctf_p_f32_batch`] with each cell's own length `ls[i]` (a perspective
/// view's rays each have their own `L`).
#[inline(always)]
pub fn ctf_p_f32_batch_each(alphas: &[f32], n: usize, ls: &[f32], out: &mut [f32], scratch: &mut [f32]) {
    batch(alphas, n, |i| ls[i], out, scratch, BATCH_STEPS);
}

/// [`ctf_p_f32_batch`] with `steps` vectorised Newton steps before the
/// scalar fallback (more steps leave fewer cells to it).
#[inline(always)]
pub fn ctf_p_f32_batch_steps(alphas: &[f32], n: usize, l: f32, out: &mut [f32], scratch: &mut [f32], steps: usize) {
    batch(alphas, n, |_| l, out, scratch, steps);
}

/// The batched solve with cell `i`'s length `len(i)`.
#[inline(always)]
fn batch(alphas: &[f32], n: usize, len: impl Fn(usize) -> f32, out: &mut [f32], scratch: &mut [f32], steps: usize) {
    let rays = out.len();
    let a = &alphas[..n * rays];
    // Per cell: the sum of its opacities, the residual's target, the
    // bracket's upper end.
    let (e1, rest) = scratch.split_at_mut(rays);
    let (target, upper) = rest.split_at_mut(rays);
    let upper = &mut upper[..rays];
    // Start: the homogeneous cell's root `(1 - (1 - α_1)^(l/N)) / mean α`;
    // bracket [0, 1/max α].
    {
        e1.fill(0.0);
        upper.fill(0.0);
        for j in 0..n {
            let aj = &a[j * rays..(j + 1) * rays];
            for i in 0..rays {
                e1[i] += aj[i];
                upper[i] = upper[i].max(aj[i]);
            }
        }
        let a1 = &a[..rays];
        let count = n as f32;
        for i in 0..rays {
            let l = len(i);
            let per_sample = l / count;
            upper[i] = 1.0 / upper[i];
            // A = 1 - (1 - α_1)^L (α_1 itself for L = 1, bit for bit) and
            // the transmittance T = (1 - α_1)^L (1 - α_1 is exact in f32
            // where α_1 ≥ 1/2).
            // One logarithm for both exponents.
            let ln_t = ln_transmittance(a1[i]);
            let (big_a, t) =
                if l == 1.0 { (a1[i], 1.0 - a1[i].clamp(0.0, 1.0)) } else { classic_fast_from_log(a1[i], ln_t, l) };
            // The residual D - A where A < 1/2; where it is larger, the
            // same residual as T - Π with T taken directly: A rounds to 1
            // once T < 3e-8, while T and Π keep their relative precision
            // there. (A T below f32's normals counts as the smallest one,
            // so that the sign still tells the two forms apart.)
            target[i] = if big_a < 0.5 { big_a } else { -t.max(f32::MIN_POSITIVE) };
            let q = classic_fast_from_log(a1[i], ln_t, per_sample).0 * count / e1[i];
            let first = (big_a / e1[i]).min(upper[i]);
            out[i] = if q > 0.0 && q < upper[i] { q } else { first };
        }
    }
    // Sixteen cells at a time with their products in registers across the
    // N samples (the passes over arrays per sample were loads and stores
    // for every sample); the last few one at a time, the same arithmetic.
    let whole = rays / NEWTON_LANES * NEWTON_LANES;
    for step in 0..steps {
        let last = step + 1 == steps;
        newton_step::<NEWTON_LANES>(a, rays, n, 0..whole, out, target, upper, last);
        newton_step::<1>(a, rays, n, whole..rays, out, target, upper, last);
    }
    // A transparent entry sample: p = 0 (a select, so the loop vectorises).
    // Then the cells opaque at entry or not converged, which are rare, go
    // to the safeguarded solver.
    let (a1, out) = (&a[..rays], &mut out[..rays]);
    for (p, &a0) in out.iter_mut().zip(a1) {
        *p = if a0 <= 0.0 { 0.0 } else { *p };
    }
    let retry = |a0: f32, p: f32| a0 >= 1.0 || p.is_nan();
    if a1.iter().zip(out.iter()).fold(false, |any, (&a0, &p)| any | retry(a0, p)) {
        let mut cell = vec![0.0f32; n];
        for i in 0..rays {
            if retry(a1[i], out[i]) {
                for j in 0..n {
                    cell[j] = a[j * rays + i];
                }
                out[i] = ctf_p_f32(&cell, len(i));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::correction::ctf_p_f64;
    use crate::correction::test_cells::{cells, lcg};

    #[test]
    fn batched_ctf_matches_the_f64_root() {
        for n in [2usize, 3, 5, 8, 16] {
            let mut cells: Vec<Vec<f64>> = cells(n, 400);
            // Nearly opaque cells, whose transmittance at long paths is
            // below what `1 - T` can hold in f32.
            let mut st = 7u64;
            cells.extend((0..100).map(|_| (0..n).map(|_| 0.9 + 0.0999 * lcg(&mut st)).collect::<Vec<f64>>()));
            let rays = cells.len();
            let mut a = vec![0.0f32; n * rays];
            for (i, c) in cells.iter().enumerate() {
                for j in 0..n {
                    a[j * rays + i] = c[j] as f32;
                }
            }
            // Axis cells (l = 1) and the path lengths of oblique ones.
            for l in [1.0f32, 0.45, 1.3, 1.73, 3.2, 5.0, 12.0] {
                let mut out = vec![0.0f32; rays];
                let mut scratch = vec![0.0f32; BATCH_SCRATCH * rays];
                ctf_p_f32_batch(&a, n, l, &mut out, &mut scratch);
                let mut each = vec![0.0f32; rays];
                ctf_p_f32_batch_each(&a, n, &vec![l; rays], &mut each, &mut scratch);
                assert!(each == out, "n={n} l={l}: per-cell lengths differ from one length");
                for (i, c) in cells.iter().enumerate() {
                    let c64: Vec<f64> = (0..n).map(|j| a[j * rays + i] as f64).collect();
                    let p64 = ctf_p_f64(&c64, l as f64);
                    let got = out[i] as f64;
                    assert!((got - p64).abs() <= 2e-6 * p64.max(1e-30) + 1e-12, "n={n} l={l} {c:?}: {got} vs {p64}");
                }
            }
        }
    }
}
