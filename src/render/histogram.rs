//! The histogram of a volume's normalised scalars (SPEC 1), what the
//! automatic transfer function ([`auto_tf_of`]) chooses from: counted here,
//! where volumes and normalisation are known, so that the TFs know
//! neither.

use super::Normalise;
use crate::tf::{auto_tf_of, TfError, TransferFunction, AUTO_BINS};
use crate::volume::Volume;
use std::ops::Range;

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
pub fn normalised_histogram(vol: &Volume, norm: &Normalise, planes: Option<(usize, Range<usize>)>) -> [u64; AUTO_BINS] {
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

/// The TF for `vol` under normalisation `norm` (positions in `s`).
pub fn auto_tf(vol: &Volume, norm: &Normalise) -> Result<TransferFunction, TfError> {
    auto_tf_of(&normalised_histogram(vol, norm, None), vol.dims())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::Voxels;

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
            let whole = normalised_histogram(&vol, &norm, None);
            assert_eq!(whole.iter().sum::<u64>(), n as u64);
            for axis in 0..3 {
                let cut = dims[axis] / 3;
                let mut sum = [0u64; AUTO_BINS];
                for part in [0..cut, cut..dims[axis]] {
                    let h = normalised_histogram(&vol, &norm, Some((axis, part)));
                    sum.iter_mut().zip(h).for_each(|(s, c)| *s += c);
                }
                assert_eq!(sum, whole, "axis {axis}");
                assert_eq!(auto_tf_of(&sum, dims).unwrap(), auto_tf(&vol, &norm).unwrap());
            }
        }
    }
}
