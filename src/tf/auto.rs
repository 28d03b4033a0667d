//! A first-look transfer function chosen from the volume's histogram, for
//! `ocray render VOLUME` without a TF: the background (air, the dark
//! outside of a head) transparent, the object a warm ramp whose opacity
//! rises to its bright parts.
//!
//! The split between background and object is Otsu's threshold on the
//! histogram of `s`; the ramp runs from it to the 99.5th percentile of the
//! voxels above it (robust against a few hot voxels), and the largest
//! opacity is scaled by the volume's depth, so that a ray crossing the
//! whole object in a large volume is not a wall.

use super::{ControlPoint, TransferFunction};
use crate::render::Normalise;
use crate::volume::{Volume, Voxels};

/// Bins of the histogram of `s`.
const BINS: usize = 256;

/// The bin of the normalised scalar of a value.
fn bin(norm: &Normalise, value: f64) -> usize {
    ((norm.s_f64(value) * BINS as f64) as usize).min(BINS - 1)
}

/// The histogram of the normalised scalars of every voxel. Integer volumes
/// count their stored values first and bin each distinct one once (the
/// per-voxel scaling and normalisation cost more than the render).
fn histogram(vol: &Volume, norm: &Normalise) -> Vec<u64> {
    let mut h = vec![0u64; BINS];
    if let Some((smin, smax)) = vol.integer_range().filter(|(a, b)| b - a < 1 << 16) {
        let mut counts = vec![0u64; (smax - smin + 1) as usize];
        let mut count = |x: i32| counts[(x - smin) as usize] += 1;
        match vol.voxels() {
            Voxels::U8(v) => v.iter().for_each(|&x| count(x as i32)),
            Voxels::U16(v) => v.iter().for_each(|&x| count(x as i32)),
            Voxels::I16(v) => v.iter().for_each(|&x| count(x as i32)),
            // Not integer: integer_range is None.
            Voxels::F32(_) => {}
        }
        for (k, &c) in counts.iter().enumerate().filter(|(_, &c)| c > 0) {
            h[bin(norm, vol.apply_scaling((smin + k as i32) as f32) as f64)] += c;
        }
        return h;
    }
    for i in 0..vol.len() {
        h[bin(norm, vol.value_at(i))] += 1;
    }
    h
}

/// Otsu's threshold: the bin boundary that maximises the between-class
/// variance.
fn otsu(h: &[u64]) -> usize {
    let total: f64 = h.iter().sum::<u64>() as f64;
    let sum_all: f64 = h.iter().enumerate().map(|(i, &c)| i as f64 * c as f64).sum();
    let (mut w0, mut sum0, mut best, mut at) = (0.0, 0.0, -1.0, 1);
    for (t, &c) in h.iter().enumerate().take(h.len() - 1) {
        w0 += c as f64;
        sum0 += t as f64 * c as f64;
        let w1 = total - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let (m0, m1) = (sum0 / w0, (sum_all - sum0) / w1);
        let between = w0 * w1 * (m0 - m1) * (m0 - m1);
        if between > best {
            best = between;
            at = t + 1;
        }
    }
    at
}

/// The TF for `vol` under normalisation `norm` (positions in `s`).
pub fn auto_tf(vol: &Volume, norm: &Normalise) -> Result<TransferFunction, super::TfError> {
    let h = histogram(vol, norm);
    let t = otsu(&h);
    let above: u64 = h[t..].iter().sum();
    let mut seen = 0u64;
    let mut top = BINS;
    for (i, &c) in h.iter().enumerate().skip(t) {
        seen += c;
        if seen as f64 >= 0.995 * above as f64 {
            top = i + 1;
            break;
        }
    }
    let lo = t as f64 / BINS as f64;
    let hi = (top as f64 / BINS as f64).clamp((lo + 1.0 / BINS as f64).min(1.0), 1.0);
    // Deep volumes get fainter samples: 0.4 per unit at 100 slices deep
    // (the geometric mean of the dims: a thin slab is crossed by few) for
    // the brightest material.
    let depth = (vol.dims().iter().map(|&n| (n.max(2) as f64).ln()).sum::<f64>() / 3.0).exp();
    let peak = (40.0 / depth).clamp(0.05, 0.6);
    let mid = lo + 0.5 * (hi - lo);
    let mut pts = vec![ControlPoint { s: 0.0, rgba: [0.0; 4] }];
    if lo > 0.0 {
        pts.push(ControlPoint { s: lo, rgba: [0.0; 4] });
    }
    pts.push(ControlPoint { s: mid, rgba: [0.85, 0.45, 0.3, 0.12 * peak] });
    pts.push(ControlPoint { s: hi, rgba: [1.0, 0.95, 0.85, peak] });
    if hi < 1.0 {
        pts.push(ControlPoint { s: 1.0, rgba: [1.0, 0.95, 0.85, peak] });
    }
    // Sorted and in [0, 1] (lo < mid < hi ≤ 1), so valid.
    TransferFunction::from_points(pts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn otsu_splits_two_peaks() {
        let mut h = vec![0u64; 256];
        h[10] = 1000;
        h[11] = 500;
        h[200] = 300;
        h[201] = 300;
        let t = otsu(&h);
        assert!((12..=200).contains(&t), "{t}");
    }
}
