//! What every loader shares: the options, the error, and the bounded
//! voxel-stream decoding.
//!
//! Every format ends in the same place: a stream of `X·Y·Z` voxels of one
//! type and byte order, decoded here in bounded chunks so that a big file is
//! never held twice (once as bytes, once typed), keeping only the voxels of
//! the planes asked for ([`Select`]) so that a slab never holds the whole.

use super::{DType, Transform, Volume, VolumeError, Voxels};
use std::io::{self, Read};
use std::ops::Range;
use std::path::{Path, PathBuf};

/// Byte order of multi-byte raw voxels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Endian {
    /// Little-endian (the default).
    #[default]
    Little,
    /// Big-endian.
    Big,
}

/// What the user told the loader (raw files need dims and type unless the
/// file name carries them).
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// `--dims X Y Z`.
    pub dims: Option<[usize; 3]>,
    /// `--dtype`.
    pub dtype: Option<DType>,
    /// `--endian`.
    pub endian: Endian,
    /// `--header BYTES`: bytes to skip at the start of a raw file.
    pub header: u64,
    /// `--spacing SX SY SZ`: overrides the file's spacing.
    pub spacing: Option<[f64; 3]>,
    /// `--allow-external-data`: a detached header may name a data file
    /// outside its own folder (refused by default: a header from an
    /// untrusted upload must not pull in any file of the machine).
    pub allow_external_data: bool,
    /// Only the planes `lo..=hi` along `axis` (`(axis, lo, hi)`, axis 0, 1
    /// or 2 for x, y, z), for a slab of sort-last rendering: every format
    /// keeps only their voxels while reading, so the whole volume is never
    /// in memory. A raw file reads only the bytes from the slab's first
    /// voxel to its last; other streams (gzip too) are decoded through,
    /// keeping the slab; the files of a multi-file volume or DICOM series
    /// that hold none of it are not read. The volume is the one
    /// [`Volume::crop`] gives of the whole: dims, spacing, scaling, and
    /// the transform moved to the first plane. Planes outside the lattice
    /// are an error.
    pub planes: Option<(usize, usize, usize)>,
    /// `--frame T`: the 0-based volume of a 4-D file (NIfTI) to load;
    /// `None` loads the first. [`crate::volume::frame_count`] says how many
    /// a file holds, so a caller can warn when it has more than one.
    pub frame: Option<usize>,
    /// `--series UID`: the DICOM series to load from a folder of several
    /// (without it such a folder is an error listing them).
    pub series: Option<String>,
    /// `--allow-uneven`: a DICOM series whose slice gaps differ beyond the
    /// tolerance loads with the mean gap (not resampled; a warning says so)
    /// instead of being refused.
    pub allow_uneven: bool,
}

/// A loading failure: the file and what went wrong, by kind.
#[derive(Debug, thiserror::Error)]
#[error("{}: {kind}", path.display())]
pub struct LoadError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong.
    #[source]
    pub kind: LoadErrorKind,
}

/// What went wrong loading a file. Every kind is the user's to fix (exit
/// 2): a bad file, a bad option, too little memory.
#[derive(Debug, thiserror::Error)]
pub enum LoadErrorKind {
    /// The file's content or the options given for it are wrong.
    #[error("{0}")]
    Invalid(String),
    /// Reading failed.
    #[error("{what}: {source}")]
    Io {
        /// What was being read (`cannot read the file`).
        what: String,
        /// The system's error.
        #[source]
        source: io::Error,
    },
    /// The volume does not fit in the memory available.
    #[error("{0}")]
    Memory(String),
    /// The decoded values are refused (NaN, overflow after scaling).
    #[error(transparent)]
    Values(#[from] super::VolumeError),
}

impl LoadError {
    /// A new error for `path`: the file or the options are wrong.
    pub fn new(path: &Path, msg: impl Into<String>) -> LoadError {
        LoadError { path: path.to_path_buf(), kind: LoadErrorKind::Invalid(msg.into()) }
    }

    /// Reading `path` failed while doing `what`.
    pub fn io(path: &Path, what: impl Into<String>, source: io::Error) -> LoadError {
        LoadError { path: path.to_path_buf(), kind: LoadErrorKind::Io { what: what.into(), source } }
    }

    /// `path`'s volume does not fit in memory.
    pub fn memory(path: &Path, msg: impl Into<String>) -> LoadError {
        LoadError { path: path.to_path_buf(), kind: LoadErrorKind::Memory(msg.into()) }
    }

    /// `path`'s values are refused.
    pub fn values(path: &Path, e: super::VolumeError) -> LoadError {
        LoadError { path: path.to_path_buf(), kind: LoadErrorKind::Values(e) }
    }

    /// The problem without the file name.
    pub fn message(&self) -> String {
        self.kind.to_string()
    }
}

/// Builds the volume from decoded parts, applying the user's spacing
/// override and naming the file in any error (e.g. a NaN voxel).
pub(super) fn finish(
    path: &Path,
    dims: [usize; 3],
    file_spacing: [f64; 3],
    voxels: Voxels,
    opts: &LoadOptions,
) -> Result<Volume, LoadError> {
    let spacing = opts.spacing.unwrap_or(file_spacing);
    Volume::new(dims, spacing, voxels).map_err(|e| LoadError::values(path, in_lattice(e, opts)))
}

/// A voxel's place in an error, from the slab's indices back to the file's
/// (so the message names the same voxel whatever planes were read).
fn in_lattice(e: VolumeError, opts: &LoadOptions) -> VolumeError {
    match (e, opts.planes) {
        (VolumeError::NonFinite(x, y, z, v), Some((axis, lo, _))) => {
            let mut q = [x, y, z];
            q[axis] += lo;
            VolumeError::NonFinite(q[0], q[1], q[2], v)
        }
        (e, _) => e,
    }
}

/// Sets the file's index-to-RAS+ transform on a volume `finish` built,
/// rescaled to the user's `--spacing` where one was given (as
/// `Volume::set_spacing` does), and moved to the first of `opts.planes`
/// (as `Volume::crop` does): `transform` is the whole lattice's.
pub(super) fn with_transform(vol: Volume, transform: Option<Transform>, opts: &LoadOptions) -> Volume {
    let t = match opts.spacing {
        Some(s) => transform.map(|t| t.with_spacing(s)),
        None => transform,
    };
    let t = match opts.planes {
        Some((axis, lo, _)) => t.map(|t| t.shifted(axis, lo)),
        None => t,
    };
    vol.with_transform(t)
}

/// `X·Y·Z`, or an error when it overflows or a dim is zero.
pub(super) fn voxel_count(path: &Path, dims: [usize; 3]) -> Result<usize, LoadError> {
    let [x, y, z] = dims;
    if x == 0 || y == 0 || z == 0 {
        return Err(LoadError::new(path, format!("dims {x}x{y}x{z}: every dimension must be at least 1")));
    }
    x.checked_mul(y)
        .and_then(|v| v.checked_mul(z))
        .ok_or_else(|| LoadError::new(path, format!("dims {x}x{y}x{z} are too large")))
}

/// Byte count of `n` voxels of `dtype`, or an error when it overflows.
pub(super) fn byte_count(path: &Path, n: usize, dtype: DType) -> Result<u64, LoadError> {
    n.checked_mul(dtype.size())
        .map(|b| b as u64)
        .ok_or_else(|| LoadError::memory(path, format!("{n} voxels of {dtype} do not fit in memory")))
}

/// Why reading the voxel stream stopped early.
#[derive(Debug)]
pub(super) enum StreamError {
    /// The reader failed (for a gzip stream: corrupt data).
    Io(io::Error),
    /// The stream ended after this many bytes.
    Short(u64),
    /// The claimed voxels do not fit in the memory available.
    Memory(String),
}

/// Chunk size for decoding: bounded so the transient byte buffer stays small
/// next to the typed voxel array.
const CHUNK: usize = 1 << 20;

/// Reads until `buf` is full or the stream ends; returns the bytes read.
/// (Unlike `read_exact`, a short stream reports how much it held.)
fn fill(r: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(k) => got += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

/// The voxels of an `X·Y·Z` lattice (x fastest, then y, then z) that a
/// reader keeps: those whose linear index `i` has `i % period` in
/// `keep.0..keep.1`. The planes `lo..=hi` along any one axis are such a
/// pattern (columns of every row, rows of every z plane, or one run of
/// z planes), so one decoder serves every axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Select {
    period: usize,
    keep: (usize, usize),
    /// The lattice index of the stream's first voxel (a part of a
    /// multi-file volume, or a raw read that seeked past the voxels before
    /// the first it needs).
    first: usize,
}

impl Select {
    /// Every voxel.
    pub(super) const ALL: Select = Select { period: 1, keep: (0, 1), first: 0 };

    /// The planes `lo..=hi` along `axis` of a lattice of `dims` (checked by
    /// [`slab_dims`]).
    pub(super) fn planes(dims: [usize; 3], axis: usize, lo: usize, hi: usize) -> Select {
        let [x, y, z] = dims;
        // The voxels one plane step along `axis` moves, and one period.
        let (step, period) = match axis {
            0 => (1, x),
            1 => (x, x * y),
            _ => (x * y, x * y * z),
        };
        Select { period, keep: (lo * step, (hi + 1) * step), first: 0 }
    }

    /// The same selection for a stream that starts `first` voxels into
    /// this one's (a later part of the lattice).
    pub(super) fn starting_at(self, first: usize) -> Select {
        Select { first: self.first + first, ..self }
    }

    /// True when every voxel is kept.
    fn all(&self) -> bool {
        self.keep.1 - self.keep.0 == self.period
    }

    /// How many voxels of the lattice's first `g` are kept.
    fn kept_before(&self, g: usize) -> usize {
        let (a, b) = self.keep;
        (g / self.period) * (b - a) + (g % self.period).clamp(a, b) - a
    }

    /// How many of the stream's first `n` voxels are kept.
    pub(super) fn count(&self, n: usize) -> usize {
        self.kept_before(self.first + n) - self.kept_before(self.first)
    }

    /// Where the kept voxels of a stream of `n` lie: from the first kept
    /// to just after the last (empty when none is), so a seekable reader
    /// can skip what lies outside.
    pub(super) fn span(&self, n: usize) -> Range<usize> {
        match self.runs(0, n).next() {
            None => 0..0,
            Some(r) => r.start..self.kept_end(self.first + n) - self.first,
        }
    }

    /// Just after the last kept lattice voxel before index `g` (where one
    /// is).
    fn kept_end(&self, g: usize) -> usize {
        let (p, (a, b)) = (self.period, self.keep);
        let q = g / p;
        if g % p > a {
            (q * p + b).min(g)
        } else {
            // The previous period's run.
            (q * p).saturating_sub(p - b)
        }
    }

    /// True when the stream's voxel `i` is kept.
    pub(super) fn keeps(&self, i: usize) -> bool {
        (self.keep.0..self.keep.1).contains(&((self.first + i) % self.period))
    }

    /// The runs of kept voxels among the stream's voxels `v0..v1`, as
    /// stream indices, in order.
    pub(super) fn runs(&self, v0: usize, v1: usize) -> impl Iterator<Item = Range<usize>> {
        let (first, (g0, g1)) = (self.first, (self.first + v0, self.first + v1));
        // Every voxel kept: one period over the whole stream (a period of
        // one voxel would give a run per voxel).
        let (p, (a, b)) = if self.all() { (g1.max(1), (0, g1.max(1))) } else { (self.period, self.keep) };
        let mut q = g0 / p;
        std::iter::from_fn(move || loop {
            let (s, e) = ((q * p + a).max(g0), (q * p + b).min(g1));
            if s >= g1 {
                return None;
            }
            q += 1;
            if s < e {
                return Some(s - first..e - first);
            }
        })
    }
}

/// The dims of the planes `opts.planes` keeps of a lattice of `dims` (all
/// of it without), with the selection that reads them; a one-line error
/// when they are not within the lattice.
pub(super) fn slab_dims(path: &Path, dims: [usize; 3], opts: &LoadOptions) -> Result<([usize; 3], Select), LoadError> {
    let Some((axis, lo, hi)) = opts.planes else {
        return Ok((dims, Select::ALL));
    };
    if axis > 2 {
        return Err(LoadError::new(path, format!("planes along axis {axis}: the axis must be 0, 1 or 2 (x, y, z)")));
    }
    if lo > hi || hi >= dims[axis] {
        let name = ["x", "y", "z"][axis];
        return Err(LoadError::new(
            path,
            format!("planes {lo}..={hi} are not within its {} {name} planes", dims[axis]),
        ));
    }
    let mut slab = dims;
    slab[axis] = hi - lo + 1;
    Ok((slab, Select::planes(dims, axis, lo, hi)))
}

/// Reads exactly `n` voxels of `dtype` in `endian` byte order from `r`,
/// streaming in chunks of at most `CHUNK` bytes, and keeps those `sel`
/// selects (the rest are decoded past, never stored).
pub(super) fn read_voxels(
    r: &mut impl Read,
    dtype: DType,
    n: usize,
    endian: Endian,
    sel: Select,
) -> Result<Voxels, StreamError> {
    // The claim checked against the memory left before a byte is read, so
    // a header claiming GiBs is an error, not an allocation abort.
    let kept = sel.count(n);
    let bytes = (kept as u64).saturating_mul(dtype.size() as u64);
    crate::input::check_memory(bytes, &format!("the volume ({kept} voxels of {dtype})"))
        .map_err(StreamError::Memory)?;
    let mut stream = Stream { r, n, sel, kept };
    // One decode loop per type and byte order, each with its conversion
    // inlined (through a function pointer it was a call per voxel, most of
    // a raw volume's load time).
    let little = endian == Endian::Little;
    Ok(match dtype {
        // Every voxel kept: read straight into the volume's own bytes (a
        // chunk buffer and a copy out of it were a tenth of a u8 raw
        // file's load).
        DType::U8 if kept == n => Voxels::U8(stream.whole_bytes()?),
        DType::U8 => Voxels::U8(stream.decode(|[b]: [u8; 1]| b)?),
        DType::U16 if little => Voxels::U16(stream.decode(u16::from_le_bytes)?),
        DType::U16 => Voxels::U16(stream.decode(u16::from_be_bytes)?),
        DType::I16 if little => Voxels::I16(stream.decode(i16::from_le_bytes)?),
        DType::I16 => Voxels::I16(stream.decode(i16::from_be_bytes)?),
        DType::F32 if little => Voxels::F32(stream.decode(f32::from_le_bytes)?),
        DType::F32 => Voxels::F32(stream.decode(f32::from_be_bytes)?),
    })
}

/// A voxel stream being decoded: `n` voxels, of which `sel` keeps `kept`.
struct Stream<'a, R> {
    r: &'a mut R,
    n: usize,
    sel: Select,
    kept: usize,
}

impl<R: Read> Stream<'_, R> {
    /// All `n` bytes, read into the array itself. Its pages are the
    /// allocator's zeroed ones, which the read fills as it goes.
    fn whole_bytes(&mut self) -> Result<Vec<u8>, StreamError> {
        // Fallible: the claim passed the memory check, but an address-space
        // limit or overcommit can still refuse it, which is an error here,
        // not an abort.
        let mut out: Vec<u8> = bytemuck::allocation::try_zeroed_vec(self.n)
            .map_err(|()| StreamError::Memory(format!("not enough memory for the volume: {} MiB", self.n >> 20)))?;
        let got = fill(self.r, &mut out).map_err(StreamError::Io)?;
        if got < self.n {
            return Err(StreamError::Short(got as u64));
        }
        Ok(out)
    }

    /// Decodes chunk by chunk into a pre-sized typed array, keeping the
    /// selected runs of each chunk.
    fn decode<T, const S: usize>(&mut self, conv: impl Fn([u8; S]) -> T) -> Result<Vec<T>, StreamError> {
        let (n, kept) = (self.n, self.kept);
        // The claim passed the memory check: reserve it exactly (growth by
        // doubling would ask for up to twice the volume); pages a short
        // stream never fills are never touched.
        let mut out = Vec::new();
        out.try_reserve_exact(kept).map_err(|_| {
            StreamError::Memory(format!("not enough memory for the volume: {} MiB", kept.saturating_mul(S) >> 20))
        })?;
        let total = n.saturating_mul(S);
        // CHUNK is a multiple of every voxel size, so chunks hold whole voxels.
        let mut buf = vec![0u8; CHUNK.min(total).max(S)];
        let mut done = 0;
        while done < total {
            let want = (total - done).min(buf.len());
            let got = fill(self.r, &mut buf[..want]).map_err(StreamError::Io)?;
            // A short read can end mid-voxel; only whole voxels are kept,
            // and the caller reports the byte count.
            let v0 = done / S;
            for run in self.sel.runs(v0, v0 + got / S) {
                out.extend(buf[(run.start - v0) * S..(run.end - v0) * S].chunks_exact(S).map(|c| {
                    let mut a = [0u8; S];
                    a.copy_from_slice(c);
                    conv(a)
                }));
            }
            if got < want {
                return Err(StreamError::Short((done + got) as u64));
            }
            done += want;
        }
        Ok(out)
    }
}

/// Counts the bytes left in `r` (reading them; for gzip this also checks
/// the stream's trailer), for the "trailing data" check.
pub(super) fn count_rest(r: &mut impl Read) -> io::Result<u64> {
    io::copy(r, &mut io::sink())
}

/// Skips exactly `n` bytes of `r`; `Ok(false)` when the stream ends first.
pub(super) fn skip(r: &mut impl Read, n: u64) -> io::Result<bool> {
    Ok(io::copy(&mut r.take(n), &mut io::sink())? == n)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lattice indices `Select::planes` keeps, by brute force.
    fn kept(dims: [usize; 3], axis: usize, lo: usize, hi: usize) -> Vec<usize> {
        let [x, y, z] = dims;
        (0..x * y * z).filter(|i| (lo..=hi).contains(&[i % x, (i / x) % y, i / (x * y)][axis])).collect()
    }

    #[test]
    fn selection_runs_count_and_span_match_brute_force() {
        let dims = [5, 4, 3];
        let n = 60;
        for axis in 0..3 {
            for lo in 0..dims[axis] {
                for hi in lo..dims[axis] {
                    let want = kept(dims, axis, lo, hi);
                    let sel = Select::planes(dims, axis, lo, hi);
                    // Streams of every part size, as chunks or files give them.
                    for part in [1, 3, 7, 20, 60] {
                        let mut got = vec![];
                        for start in (0..n).step_by(part) {
                            let len = part.min(n - start);
                            let s = sel.starting_at(start);
                            let runs: Vec<usize> = s.runs(0, len).flatten().map(|i| i + start).collect();
                            assert_eq!(runs.len(), s.count(len), "axis {axis} {lo}..={hi} part {part}");
                            assert!((0..len).filter(|&i| s.keeps(i)).map(|i| i + start).eq(runs.iter().copied()));
                            got.extend(runs);
                        }
                        assert_eq!(got, want, "axis {axis} {lo}..={hi} part {part}");
                    }
                    let span = sel.span(n);
                    assert_eq!((span.start, span.end - 1), (want[0], want[want.len() - 1]), "axis {axis} {lo}..={hi}");
                }
            }
        }
        assert!(Select::ALL.runs(3, 9).eq(std::iter::once(3..9)));
        assert_eq!(Select::ALL.span(9), 0..9);
        assert_eq!(Select::ALL.count(9), 9);
    }

    #[test]
    fn read_voxels_keeps_the_selected_voxels_of_every_type() {
        let dims = [3, 2, 2];
        let bytes: Vec<u8> = (0..48u8).collect();
        let sel = Select::planes(dims, 1, 1, 1);
        let want: Vec<usize> = kept(dims, 1, 1, 1);
        let v = read_voxels(&mut &bytes[..], DType::U16, 12, Endian::Big, sel).ok();
        let w: Vec<u16> = want.iter().map(|&i| u16::from_be_bytes([bytes[2 * i], bytes[2 * i + 1]])).collect();
        assert!(matches!(v, Some(Voxels::U16(ref a)) if *a == w), "{v:?}");
        let v = read_voxels(&mut &bytes[..12], DType::U8, 12, Endian::Little, Select::planes(dims, 0, 2, 2)).ok();
        assert!(matches!(v, Some(Voxels::U8(ref a)) if *a == [2, 5, 8, 11]), "{v:?}");
        // A short stream is still short by its bytes, whatever is kept.
        let e = read_voxels(&mut &bytes[..47], DType::F32, 12, Endian::Little, sel);
        assert!(matches!(e, Err(StreamError::Short(47))), "{e:?}");
        // Every u8 voxel kept: read into the array itself, short or not.
        let all = Select::planes(dims, 0, 0, 2);
        let v = read_voxels(&mut &bytes[..12], DType::U8, 12, Endian::Little, all).ok();
        assert!(matches!(v, Some(Voxels::U8(ref a)) if *a == bytes[..12]), "{v:?}");
        let e = read_voxels(&mut &bytes[..11], DType::U8, 12, Endian::Little, all);
        assert!(matches!(e, Err(StreamError::Short(11))), "{e:?}");
    }
}
