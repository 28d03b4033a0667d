//! Volumes: typed voxel storage (held once, in the stored type), dims,
//! spacing, value range, and the loaders for raw, NRRD, NIfTI, MetaImage
//! and DICOM.

mod detached;
mod dicom;
mod io;
mod load;
mod metaimage;
mod nifti;
mod nrrd;
mod orientation;
pub mod phantom;
mod raw;

pub use io::{Endian, LoadError, LoadErrorKind, LoadOptions};
pub use load::{frame_count, is_raw, lattice_dims, load, load_with_warnings, peek, sources};
pub use orientation::Transform;

use std::ops::Range;
use std::sync::OnceLock;

/// A stored voxel type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DType {
    /// Unsigned 8-bit.
    U8,
    /// Unsigned 16-bit.
    U16,
    /// Signed 16-bit.
    I16,
    /// IEEE float32.
    F32,
}

impl DType {
    /// Parses `u8|u16|i16|f32` and the long forms `uint8|uint16|int16|float32`.
    pub fn parse(name: &str) -> Option<DType> {
        match name.to_ascii_lowercase().as_str() {
            "u8" | "uint8" | "uchar" | "uint8_t" => Some(DType::U8),
            "u16" | "uint16" | "ushort" | "uint16_t" => Some(DType::U16),
            "i16" | "int16" | "short" | "int16_t" => Some(DType::I16),
            "f32" | "float32" | "float" => Some(DType::F32),
            _ => None,
        }
    }

    /// Bytes per voxel.
    pub fn size(self) -> usize {
        match self {
            DType::U8 => 1,
            DType::U16 | DType::I16 => 2,
            DType::F32 => 4,
        }
    }

    /// The short name (`u8`, `u16`, `i16`, `f32`).
    pub fn name(self) -> &'static str {
        match self {
            DType::U8 => "u8",
            DType::U16 => "u16",
            DType::I16 => "i16",
            DType::F32 => "f32",
        }
    }
}

impl std::fmt::Display for DType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The voxel array in its stored type, x fastest, then y, then z.
#[derive(Clone, Debug)]
pub enum Voxels {
    /// Unsigned 8-bit voxels.
    U8(Vec<u8>),
    /// Unsigned 16-bit voxels.
    U16(Vec<u16>),
    /// Signed 16-bit voxels.
    I16(Vec<i16>),
    /// Float voxels (always finite).
    F32(Vec<f32>),
}

impl Voxels {
    /// Number of voxels.
    pub fn len(&self) -> usize {
        match self {
            Voxels::U8(v) => v.len(),
            Voxels::U16(v) => v.len(),
            Voxels::I16(v) => v.len(),
            Voxels::F32(v) => v.len(),
        }
    }

    /// True when there are no voxels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The stored type.
    pub fn dtype(&self) -> DType {
        match self {
            Voxels::U8(_) => DType::U8,
            Voxels::U16(_) => DType::U16,
            Voxels::I16(_) => DType::I16,
            Voxels::F32(_) => DType::F32,
        }
    }

    /// Stored values of type `dtype` from little-endian bytes (the inverse
    /// of [`Voxels::to_le_bytes`]); `None` when the length is not a whole
    /// number of values.
    pub fn from_le_bytes(dtype: DType, bytes: &[u8]) -> Option<Voxels> {
        if !bytes.len().is_multiple_of(dtype.size()) {
            return None;
        }
        Some(match dtype {
            DType::U8 => Voxels::U8(bytes.to_vec()),
            DType::U16 => Voxels::U16(bytes.chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]])).collect()),
            DType::I16 => Voxels::I16(bytes.chunks_exact(2).map(|c| i16::from_le_bytes([c[0], c[1]])).collect()),
            DType::F32 => {
                Voxels::F32(bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
            }
        })
    }

    /// The stored values as little-endian bytes (for checksums).
    pub fn to_le_bytes(&self) -> Vec<u8> {
        match self {
            Voxels::U8(v) => v.clone(),
            Voxels::U16(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Voxels::I16(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Voxels::F32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }
}

/// A linear map `value = slope·stored + inter`, applied in f32 (NIfTI's
/// `scl_slope` / `scl_inter`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scaling {
    /// Multiplier.
    pub slope: f32,
    /// Offset.
    pub inter: f32,
}

impl Scaling {
    /// The scaling a volume keeps of `s`: none for the identity or a zero
    /// slope (NIfTI's "no scaling").
    pub fn effective(s: Option<Scaling>) -> Option<Scaling> {
        s.filter(|s| !(s.slope == 1.0 && s.inter == 0.0) && s.slope != 0.0)
    }

    /// `slope·stored + inter` in f32 (a multiply and an add: no fused
    /// multiply-add, so every backend rounds the same way).
    #[inline(always)]
    pub fn apply(self, stored: f32) -> f32 {
        self.slope * stored + self.inter
    }
}

/// A scalar voxel type the renderers can read.
pub trait Voxel: Copy + Send + Sync + 'static {
    /// The stored value as f32 (exact for u8, u16, i16, f32).
    fn to_f32(self) -> f32;
    /// The stored value as i32 (exact for the integer types; truncates f32).
    fn to_i32(self) -> i32;
}

/// Adds to `counts[x - smin]` one for every value `x` of `values` (all in
/// `smin ..`, within `counts`). Consecutive voxels mostly share a value
/// (air), and one counter per value made every increment wait for the one
/// before (16 ms for the 8.7 million voxels of the MNI head): up to 4096
/// values, a group of eight equal voxels is one increment, tested without
/// a branch per voxel (with one, the engine's 8.4 million u8 took 7 ms),
/// and the others go to eight interleaved sub-histograms, so that no voxel
/// waits for the increment before it.
fn count_stored<T: Voxel>(values: &[T], smin: i32, counts: &mut [u64]) {
    count_with(values, smin, counts, |g| {
        let first = g[0].to_i32();
        g.iter().fold(true, |same, x| same & (x.to_i32() == first))
    })
}

/// [`count_stored`] of u8 voxels, whose groups are tested as one word each.
fn count_u8(values: &[u8], counts: &mut [u64]) {
    count_with(values, 0, counts, |g| u64::from_le_bytes(*g) == u64::from(g[0]) * 0x0101_0101_0101_0101)
}

/// [`count_stored`] with `same(g)` telling whether the eight values of `g`
/// are equal.
#[inline(always)]
fn count_with<T: Voxel>(values: &[T], smin: i32, counts: &mut [u64], same: impl Fn(&[T; 8]) -> bool) {
    let span = counts.len();
    let at = |x: &T| (x.to_i32() - smin) as usize;
    if span > 4096 {
        for x in values {
            counts[at(x)] += 1;
        }
        return;
    }
    let mut sub = vec![0u32; 8 * span];
    // No sub-counter sees more than a chunk's values: no u32 overflow.
    for chunk in values.chunks(1 << 30) {
        let (groups, rest) = chunk.as_chunks::<8>();
        for g in groups {
            if same(g) {
                sub[at(&g[0])] += 8;
            } else {
                for (k, x) in g.iter().enumerate() {
                    sub[k * span + at(x)] += 1;
                }
            }
        }
        for x in rest {
            sub[at(x)] += 1;
        }
        for part in sub.chunks_mut(span) {
            for (c, p) in counts.iter_mut().zip(part.iter_mut()) {
                *c += u64::from(*p);
                *p = 0;
            }
        }
    }
}

/// The integer voxel types convert exactly both ways.
macro_rules! integer_voxel {
    ($($t:ty),*) => {$(
        impl Voxel for $t {
            #[inline(always)]
            fn to_f32(self) -> f32 {
                self as f32
            }
            #[inline(always)]
            fn to_i32(self) -> i32 {
                self as i32
            }
        }
    )*};
}
integer_voxel!(u8, u16, i16);

impl Voxel for f32 {
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self
    }
    #[inline(always)]
    fn to_i32(self) -> i32 {
        self as i32
    }
}

/// Errors building a volume from parts.
#[derive(Debug, thiserror::Error)]
pub enum VolumeError {
    /// The voxel count does not match the dims.
    #[error("dims {0}x{1}x{2} need {3} voxels, got {4}")]
    CountMismatch(usize, usize, usize, usize, usize),
    /// A dimension is zero.
    #[error("dims {0}x{1}x{2}: every dimension must be at least 1")]
    ZeroDim(usize, usize, usize),
    /// A spacing is not positive and finite.
    #[error("spacing {0} {1} {2}: every spacing must be positive and finite")]
    BadSpacing(f64, f64, f64),
    /// A float voxel is NaN or infinite.
    #[error("voxel ({0}, {1}, {2}) is {3}: float volumes must be finite")]
    NonFinite(usize, usize, usize, f32),
    /// A value scaling is not finite, or makes a stored value overflow.
    #[error("value scaling slope {slope} inter {inter} gives {scaled} for stored value {stored}: scaled values must be finite")]
    ScaledNonFinite {
        /// The slope.
        slope: f32,
        /// The intercept.
        inter: f32,
        /// The stored value.
        stored: f32,
        /// What it scales to.
        scaled: f32,
    },
}

/// A rectilinear volume.
#[derive(Debug)]
pub struct Volume {
    dims: [usize; 3],
    spacing: [f64; 3],
    voxels: Voxels,
    scaling: Option<Scaling>,
    transform: Option<Transform>,
    range: OnceLock<(f64, f64)>,
    stored: OnceLock<(f32, f32)>,
    id: u64,
}

/// Source of [`Volume::id`].
static NEXT_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

impl Volume {
    /// Builds a volume, checking the voxel count, spacing and (for f32)
    /// finiteness.
    pub fn new(dims: [usize; 3], spacing: [f64; 3], voxels: Voxels) -> Result<Volume, VolumeError> {
        let [x, y, z] = dims;
        if x == 0 || y == 0 || z == 0 {
            return Err(VolumeError::ZeroDim(x, y, z));
        }
        let n = x.checked_mul(y).and_then(|v| v.checked_mul(z)).ok_or(VolumeError::CountMismatch(
            x,
            y,
            z,
            usize::MAX,
            voxels.len(),
        ))?;
        if voxels.len() != n {
            return Err(VolumeError::CountMismatch(x, y, z, n, voxels.len()));
        }
        if spacing.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(VolumeError::BadSpacing(spacing[0], spacing[1], spacing[2]));
        }
        if let Voxels::F32(v) = &voxels {
            if let Some(i) = v.iter().position(|f| !f.is_finite()) {
                return Err(VolumeError::NonFinite(i % x, (i / x) % y, i / (x * y), v[i]));
            }
        }
        let id = NEXT_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        Ok(Volume {
            dims,
            spacing,
            voxels,
            scaling: None,
            transform: None,
            range: OnceLock::new(),
            stored: OnceLock::new(),
            id,
        })
    }

    /// Sets a value scaling (NIfTI `scl_slope` / `scl_inter`); values become
    /// `slope·stored + inter` in f32.
    pub fn with_scaling(mut self, scaling: Option<Scaling>) -> Volume {
        self.scaling = Scaling::effective(scaling);
        self.range = OnceLock::new();
        self
    }

    /// [`Volume::with_scaling`], refusing a scaling under which a stored
    /// value is not finite (SPEC 1: values must be finite). The scaling is
    /// affine and monotone, so the ends of the stored range decide.
    pub fn try_with_scaling(self, scaling: Option<Scaling>) -> Result<Volume, VolumeError> {
        if let Some(sc) = scaling {
            if !(sc.slope.is_finite() && sc.inter.is_finite()) {
                return Err(VolumeError::ScaledNonFinite {
                    slope: sc.slope,
                    inter: sc.inter,
                    stored: 0.0,
                    scaled: sc.slope * 0.0 + sc.inter,
                });
            }
        }
        let vol = self.with_scaling(scaling);
        if let Some(sc) = vol.scaling {
            let (lo, hi) = vol.stored_range();
            for stored in [lo, hi] {
                let scaled = vol.apply_scaling(stored);
                if !scaled.is_finite() {
                    return Err(VolumeError::ScaledNonFinite { slope: sc.slope, inter: sc.inter, stored, scaled });
                }
            }
        }
        Ok(vol)
    }

    /// Sets the index-to-RAS+ transform the file states (its orientation
    /// in the patient). The renderer's physical space stays `index ·
    /// spacing`; the transform only maps anatomical views into it.
    pub fn with_transform(mut self, transform: Option<Transform>) -> Volume {
        self.transform = transform;
        self
    }

    /// The index-to-RAS+ transform, where the file states one.
    pub fn transform(&self) -> Option<Transform> {
        self.transform
    }

    /// A number unique to this volume's voxels in this process, so a
    /// backend can keep an uploaded copy between calls.
    pub fn id(&self) -> u64 {
        self.id
    }

    /// `[X, Y, Z]`.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Physical spacing `[sx, sy, sz]`.
    pub fn spacing(&self) -> [f64; 3] {
        self.spacing
    }

    /// The planes `lo..=hi` along `axis` as a volume of their own (same
    /// spacing, type and scaling; the transform moved to plane `lo`): a
    /// slab for sort-last rendering. ([`LoadOptions::planes`] reads the
    /// same slab from a file without loading the whole.)
    pub fn crop(&self, axis: usize, lo: usize, hi: usize) -> Result<Volume, VolumeError> {
        let d = self.dims;
        if axis > 2 || lo > hi || hi >= d[axis] {
            return Err(VolumeError::CountMismatch(d[0], d[1], d[2], lo, hi));
        }
        let mut nd = d;
        nd[axis] = hi - lo + 1;
        let keep = |i: usize| {
            let q = [i % d[0], (i / d[0]) % d[1], i / (d[0] * d[1])];
            (lo..=hi).contains(&q[axis])
        };
        fn pick<T: Copy>(v: &[T], keep: impl Fn(usize) -> bool) -> Vec<T> {
            v.iter().enumerate().filter(|(i, _)| keep(*i)).map(|(_, x)| *x).collect()
        }
        let voxels = match &self.voxels {
            Voxels::U8(v) => Voxels::U8(pick(v, keep)),
            Voxels::U16(v) => Voxels::U16(pick(v, keep)),
            Voxels::I16(v) => Voxels::I16(pick(v, keep)),
            Voxels::F32(v) => Voxels::F32(pick(v, keep)),
        };
        Ok(Volume::new(nd, self.spacing, voxels)?
            .with_scaling(self.scaling)
            .with_transform(self.transform.map(|t| t.shifted(axis, lo))))
    }

    /// Replaces the spacing (user override).
    pub fn set_spacing(&mut self, spacing: [f64; 3]) -> Result<(), VolumeError> {
        if spacing.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(VolumeError::BadSpacing(spacing[0], spacing[1], spacing[2]));
        }
        self.spacing = spacing;
        self.transform = self.transform.map(|t| t.with_spacing(spacing));
        Ok(())
    }

    /// The stored voxels.
    pub fn voxels(&self) -> &Voxels {
        &self.voxels
    }

    /// The value scaling, if any.
    pub fn scaling(&self) -> Option<Scaling> {
        self.scaling
    }

    /// The stored type.
    pub fn dtype(&self) -> DType {
        self.voxels.dtype()
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        self.voxels.len()
    }

    /// Always false: a volume has at least one voxel.
    pub fn is_empty(&self) -> bool {
        self.voxels.is_empty()
    }

    /// Linear index of `(x, y, z)`.
    #[inline]
    pub fn index(&self, x: usize, y: usize, z: usize) -> usize {
        x + self.dims[0] * (y + self.dims[1] * z)
    }

    /// The value at a linear index (scaling applied), as f64.
    pub fn value_at(&self, i: usize) -> f64 {
        let stored = match &self.voxels {
            Voxels::U8(v) => v[i] as f32,
            Voxels::U16(v) => v[i] as f32,
            Voxels::I16(v) => v[i] as f32,
            Voxels::F32(v) => v[i],
        };
        self.apply_scaling(stored) as f64
    }

    /// Applies the scaling (if any) to a stored value, in f32.
    #[inline]
    pub fn apply_scaling(&self, stored: f32) -> f32 {
        match self.scaling {
            Some(s) => s.apply(stored),
            None => stored,
        }
    }

    /// Minimum and maximum stored value (before scaling), computed once.
    pub fn stored_range(&self) -> (f32, f32) {
        *self.stored.get_or_init(|| {
            // 32 partial minima and maxima in the stored type, so that
            // the loop vectorises (one running pair made each voxel wait
            // for the last; through f32 the engine's 8.4 million u8 took
            // 1.9 ms). `(top, bottom)` start the lanes. Plain comparisons
            // skip a NaN as `f32::min` does.
            fn mm<T: Voxel + PartialOrd>(v: &[T], (top, bottom): (T, T)) -> (f32, f32) {
                let (groups, rest) = v.as_chunks::<32>();
                let (mut lo, mut hi) = ([top; 32], [bottom; 32]);
                for g in groups {
                    for k in 0..32 {
                        lo[k] = if g[k] < lo[k] { g[k] } else { lo[k] };
                        hi[k] = if g[k] > hi[k] { g[k] } else { hi[k] };
                    }
                }
                let (lo, hi) = lo
                    .iter()
                    .chain(rest)
                    .zip(hi.iter().chain(rest))
                    .fold((top, bottom), |(a, b), (&l, &h)| (if l < a { l } else { a }, if h > b { h } else { b }));
                if v.is_empty() {
                    (f32::INFINITY, f32::NEG_INFINITY)
                } else {
                    (lo.to_f32(), hi.to_f32())
                }
            }
            match &self.voxels {
                Voxels::U8(v) => mm(v, (u8::MAX, u8::MIN)),
                Voxels::U16(v) => mm(v, (u16::MAX, u16::MIN)),
                Voxels::I16(v) => mm(v, (i16::MAX, i16::MIN)),
                Voxels::F32(v) => mm(v, (f32::INFINITY, f32::NEG_INFINITY)),
            }
        })
    }

    /// For integer volumes whose stored values span at most 65536, the
    /// lowest stored value `smin` and how many voxels hold each value
    /// (`counts[x - smin]`): a histogram at any resolution from one pass.
    pub fn stored_counts(&self) -> Option<(i32, Vec<u64>)> {
        self.stored_counts_over(std::iter::once(0..self.len()))
    }

    /// [`Volume::stored_counts`] over the voxels of the linear index
    /// ranges `runs` alone.
    pub fn stored_counts_over(&self, runs: impl Iterator<Item = Range<usize>>) -> Option<(i32, Vec<u64>)> {
        let (smin, smax) = self.integer_range().filter(|(a, b)| b - a < 1 << 16)?;
        let mut counts = vec![0u64; (smax - smin + 1) as usize];
        for r in runs {
            match &self.voxels {
                // u8's integer range starts at 0.
                Voxels::U8(v) => count_u8(&v[r], &mut counts),
                Voxels::U16(v) => count_stored(&v[r], smin, &mut counts),
                Voxels::I16(v) => count_stored(&v[r], smin, &mut counts),
                Voxels::F32(_) => return None,
            }
        }
        Some((smin, counts))
    }

    /// For integer types, the stored range as integers (u8: always
    /// `0..=255`, the range its tables cover); `None` for f32.
    pub fn integer_range(&self) -> Option<(i32, i32)> {
        match self.dtype() {
            DType::U8 => Peek::U8_RANGE,
            DType::U16 | DType::I16 => {
                let (lo, hi) = self.stored_range();
                Some((lo as i32, hi as i32))
            }
            DType::F32 => None,
        }
    }

    /// Minimum and maximum value (scaling applied), computed once.
    pub fn value_range(&self) -> (f64, f64) {
        *self.range.get_or_init(|| {
            let (lo, hi) = self.stored_range();
            let (a, b) = (self.apply_scaling(lo) as f64, self.apply_scaling(hi) as f64);
            (a.min(b), a.max(b))
        })
    }

    /// SPEC 1's default normalisation: `0, 255` for unscaled u8, else the
    /// data's own minimum and maximum.
    pub fn default_lo_hi(&self) -> (f64, f64) {
        Peek { dtype: self.dtype(), scaling: self.scaling }.default_lo_hi().unwrap_or_else(|| self.value_range())
    }
}

/// What a volume file's header or name says of its values before a voxel
/// is read ([`peek`]): enough for a caller to prepare a render while the
/// voxels load.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Peek {
    /// The stored type.
    pub dtype: DType,
    /// The scaling the volume will keep ([`Scaling::effective`]).
    pub scaling: Option<Scaling>,
}

impl Peek {
    /// A u8 volume's integer range: its tables cover every stored value.
    const U8_RANGE: Option<(i32, i32)> = Some((0, 255));

    /// [`Volume::integer_range`] where the type alone decides it (u8);
    /// `None` where it takes the voxels (16 bits: their stored range) or
    /// there is none (f32).
    pub fn integer_range(&self) -> Option<(i32, i32)> {
        if self.dtype == DType::U8 {
            Peek::U8_RANGE
        } else {
            None
        }
    }

    /// [`Volume::default_lo_hi`] where it needs no voxel (unscaled u8:
    /// `0, 255`); `None` where it is the data's own range.
    pub fn default_lo_hi(&self) -> Option<(f64, f64)> {
        (self.dtype == DType::U8 && self.scaling.is_none()).then_some((0.0, 255.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_interleaved_counts_equal_one_count_per_value() {
        // Short and long runs of equal values (groups of eight that are
        // and are not equal), odd lengths (a rest after the groups),
        // narrow and wide spans.
        let cases = [
            (0usize, 0i32, 1usize, 5usize),
            (7, -3, 5, 5),
            (1001, 100, 300, 5),
            (1001, 100, 300, 37),
            (4099, -1000, 5000, 37),
        ];
        for (len, smin, span, run) in cases {
            let v: Vec<i16> = (0..len).map(|i| (smin + ((i / run * 7919) % span) as i32) as i16).collect();
            let mut want = vec![0u64; span];
            for &x in &v {
                want[(x as i32 - smin) as usize] += 1;
            }
            let mut got = vec![0u64; span];
            count_stored(&v, smin, &mut got);
            assert_eq!(got, want, "{len} values over {span}");
            // Counts add up across calls, as over a volume's runs.
            count_stored(&v, smin, &mut got);
            assert_eq!(got, want.iter().map(|c| 2 * c).collect::<Vec<_>>());
        }
    }

    #[test]
    fn the_u8_counts_equal_one_count_per_value() {
        // Runs of equal bytes (words that are and are not uniform), odd
        // lengths (a rest after the words), every value.
        for (len, run) in [(0usize, 1usize), (7, 3), (1001, 1), (1001, 8), (4099, 37), (70000, 5)] {
            let v: Vec<u8> = (0..len).map(|i| ((i / run * 7919) % 256) as u8).collect();
            let mut want = vec![0u64; 256];
            for &x in &v {
                want[x as usize] += 1;
            }
            let mut got = vec![0u64; 256];
            count_u8(&v, &mut got);
            assert_eq!(got, want, "{len} values, runs of {run}");
            count_u8(&v, &mut got);
            assert_eq!(got, want.iter().map(|c| 2 * c).collect::<Vec<_>>());
        }
    }

    #[test]
    fn stored_counts_and_the_range_see_every_voxel() {
        let v: Vec<u16> = (0..61u16).map(|i| 300 + (i * 37) % 50).collect();
        let vol = Volume::new([61, 1, 1], [1.0; 3], Voxels::U16(v.clone())).unwrap();
        let (smin, counts) = vol.stored_counts().unwrap();
        assert_eq!(smin, 300);
        assert_eq!(counts.len(), 50);
        assert_eq!(counts.iter().sum::<u64>(), 61);
        assert!(v.iter().all(|&x| counts[(x - 300) as usize] > 0));
        assert_eq!(vol.stored_range(), (300.0, 349.0));
        // u8 in lanes of bytes: extremes in the whole groups and in the rest.
        for (len, at_lo, at_hi) in [(1usize, 0usize, 0usize), (70, 3, 66), (70, 68, 5), (64, 63, 0)] {
            let mut b: Vec<u8> = (0..len).map(|i| 100 + (i % 50) as u8).collect();
            b[at_lo] = 7;
            b[at_hi] = if at_hi == at_lo { 7 } else { 240 };
            let want = (7.0, if at_hi == at_lo { 7.0 } else { 240.0 });
            let vol = Volume::new([len, 1, 1], [1.0; 3], Voxels::U8(b)).unwrap();
            assert_eq!(vol.stored_range(), want, "{len} {at_lo} {at_hi}");
        }
        // f32 volumes have no counts; their range skips nothing.
        let f = Volume::new([17, 1, 1], [1.0; 3], Voxels::F32((0..17).map(|i| (i as f32 - 8.0).powi(2)).collect()));
        let f = f.unwrap();
        assert!(f.stored_counts().is_none());
        assert_eq!(f.stored_range(), (0.0, 64.0));
    }
}
