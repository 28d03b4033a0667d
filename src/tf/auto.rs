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

/// Bins of the histogram of `s` that [`auto_tf_of`] reads (the caller
/// counts it: the renderer's `normalised_histogram`).
pub const AUTO_BINS: usize = 256;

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

/// The TF for a volume of `dims` whose histogram of normalised scalars
/// (`s` in [`AUTO_BINS`] bins, every voxel) is `h`: all it reads of the
/// volume, positions in `s`.
pub fn auto_tf_of(h: &[u64; AUTO_BINS], dims: [usize; 3]) -> Result<TransferFunction, super::TfError> {
    let t = otsu(h);
    let above: u64 = h[t..].iter().sum();
    let mut seen = 0u64;
    let mut top = AUTO_BINS;
    for (i, &c) in h.iter().enumerate().skip(t) {
        seen += c;
        if seen as f64 >= 0.995 * above as f64 {
            top = i + 1;
            break;
        }
    }
    let lo = t as f64 / AUTO_BINS as f64;
    let hi = (top as f64 / AUTO_BINS as f64).clamp((lo + 1.0 / AUTO_BINS as f64).min(1.0), 1.0);
    // Deep volumes get fainter samples: 0.4 per unit at 100 slices deep
    // (the geometric mean of the dims: a thin slab is crossed by few) for
    // the brightest material.
    let depth = (dims.iter().map(|&n| (n.max(2) as f64).ln()).sum::<f64>() / 3.0).exp();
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
