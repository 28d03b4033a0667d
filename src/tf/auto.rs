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
use crate::volume::Volume;
use std::ops::Range;

/// Bins of the histogram of `s` that [`auto_tf_of`] reads.
pub const AUTO_BINS: usize = 256;

/// The bin of the normalised scalar of a value.
fn bin(norm: &Normalise, value: f64) -> usize {
    ((norm.s_f64(value) * AUTO_BINS as f64) as usize).min(AUTO_BINS - 1)
}

/// The voxel indices of planes `planes` along `axis` (0, 1 or 2) as
/// contiguous runs: x varies fastest, so a run is `planes` of one row (x),
/// of one z plane (y), or of the whole (z).
fn runs(dims: [usize; 3], axis: usize, planes: Range<usize>) -> impl Iterator<Item = Range<usize>> {
    let inner = [1, dims[0], dims[0] * dims[1]][axis];
    let block = inner * dims[axis];
    let count: usize = dims[axis + 1..].iter().product();
    let end = planes.end.min(dims[axis]);
    let start = planes.start.min(end);
    (0..count).map(move |k| k * block + start * inner..k * block + end * inner)
}

/// The histogram of the normalised scalars ([`AUTO_BINS`] bins) of the
/// voxels in planes `planes` along `axis` (every voxel when `None`): what
/// [`auto_tf_of`] chooses from. Histograms of disjoint planes add up to the
/// whole volume's, so slabs of a volume can be counted apart and summed.
/// Integer volumes count their stored values first and bin each distinct
/// one once (the per-voxel scaling and normalisation cost more than the
/// render).
pub fn auto_histogram(vol: &Volume, norm: &Normalise, planes: Option<(usize, Range<usize>)>) -> [u64; AUTO_BINS] {
    let (axis, planes) = planes.unwrap_or((2, 0..vol.dims()[2]));
    let runs = || runs(vol.dims(), axis.min(2), planes.clone());
    let mut h = [0u64; AUTO_BINS];
    if let Some((smin, counts)) = vol.stored_counts_over(runs()) {
        for (k, &c) in counts.iter().enumerate().filter(|(_, &c)| c > 0) {
            h[bin(norm, vol.apply_scaling((smin + k as i32) as f32) as f64)] += c;
        }
        return h;
    }
    for i in runs().flatten() {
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
    auto_tf_of(&auto_histogram(vol, norm, None), vol.dims())
}

/// The TF [`auto_tf`] chooses for a volume of `dims` whose histogram
/// ([`auto_histogram`] of every voxel) is `h`: all it reads of the volume.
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
    use crate::volume::Voxels;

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

    /// The histograms of disjoint planes sum to the whole volume's, along
    /// every axis and for integer and float voxels, and the TF of the sum
    /// is the whole volume's.
    #[test]
    fn histograms_of_planes_add_up_to_the_whole() {
        let dims = [7, 5, 6];
        let n = dims.iter().product::<usize>();
        let ints = Volume::new(dims, [1.0; 3], Voxels::U16((0..n).map(|i| (i * 37 % 1001) as u16).collect()));
        let floats = Volume::new(dims, [1.0; 3], Voxels::F32((0..n).map(|i| (i as f32 * 0.7).sin()).collect()));
        for (vol, norm) in [(ints, Normalise { lo: 0.0, hi: 1000.0 }), (floats, Normalise { lo: -1.0, hi: 1.0 })] {
            let vol = vol.unwrap();
            let whole = auto_histogram(&vol, &norm, None);
            assert_eq!(whole.iter().sum::<u64>(), n as u64);
            for axis in 0..3 {
                let cut = dims[axis] / 3;
                let mut sum = [0u64; AUTO_BINS];
                for part in [0..cut, cut..dims[axis]] {
                    let h = auto_histogram(&vol, &norm, Some((axis, part)));
                    sum.iter_mut().zip(h).for_each(|(s, c)| *s += c);
                }
                assert_eq!(sum, whole, "axis {axis}");
                assert_eq!(auto_tf_of(&sum, dims).unwrap(), auto_tf(&vol, &norm).unwrap());
            }
        }
    }
}
