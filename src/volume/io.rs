//! What every loader shares: the options, the error, and the bounded
//! voxel-stream decoding.
//!
//! Every format ends in the same place: a stream of `X·Y·Z` voxels of one
//! type and byte order, decoded here in bounded chunks so that a big file is
//! never held twice (once as bytes, once typed).

use super::{DType, Transform, Volume, Voxels};
use std::io::{self, Read};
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
    /// Only the planes `lo..=hi` along `axis` (`(axis, lo, hi)`), for a
    /// slab of sort-last rendering: a raw file reads only their bytes along
    /// z; every other case loads the whole volume and keeps the planes.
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
    Volume::new(dims, spacing, voxels).map_err(|e| LoadError::values(path, e))
}

/// Sets the file's index-to-RAS+ transform on a volume `finish` built,
/// rescaled to the user's `--spacing` where one was given (as
/// `Volume::set_spacing` does).
pub(super) fn with_transform(vol: Volume, transform: Option<Transform>, opts: &LoadOptions) -> Volume {
    let t = match opts.spacing {
        Some(s) => transform.map(|t| t.with_spacing(s)),
        None => transform,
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

/// Reads exactly `n` voxels of `dtype` in `endian` byte order from `r`,
/// streaming in chunks of at most `CHUNK` bytes.
pub(super) fn read_voxels(r: &mut impl Read, dtype: DType, n: usize, endian: Endian) -> Result<Voxels, StreamError> {
    // The claim checked against the memory left before a byte is read, so
    // a header claiming GiBs is an error, not an allocation abort.
    let bytes = (n as u64).saturating_mul(dtype.size() as u64);
    crate::input::check_memory(bytes, &format!("the volume ({n} voxels of {dtype})")).map_err(StreamError::Memory)?;
    Ok(match dtype {
        DType::U8 => Voxels::U8(read_u8(r, n)?),
        DType::U16 => Voxels::U16(read_typed(r, n, endian, u16::from_le_bytes, u16::from_be_bytes)?),
        DType::I16 => Voxels::I16(read_typed(r, n, endian, i16::from_le_bytes, i16::from_be_bytes)?),
        DType::F32 => Voxels::F32(read_typed(r, n, endian, f32::from_le_bytes, f32::from_be_bytes)?),
    })
}

/// Bytes are their own voxels: read straight into the final array.
fn read_u8(r: &mut impl Read, n: usize) -> Result<Vec<u8>, StreamError> {
    // The claim passed the memory check: reserve it exactly (growth by
    // doubling would ask for up to twice the volume); pages a short
    // stream never fills are never touched.
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|e| StreamError::Memory(format!("cannot reserve {n} bytes: {e}")))?;
    let mut done = 0;
    while done < n {
        let end = (done + CHUNK).min(n);
        v.resize(end, 0);
        let got = fill(r, &mut v[done..end]).map_err(StreamError::Io)?;
        done += got;
        if done < end {
            return Err(StreamError::Short(done as u64));
        }
    }
    Ok(v)
}

/// Multi-byte voxels: decode chunk by chunk into a pre-sized typed array.
fn read_typed<T, const S: usize>(
    r: &mut impl Read,
    n: usize,
    endian: Endian,
    le: fn([u8; S]) -> T,
    be: fn([u8; S]) -> T,
) -> Result<Vec<T>, StreamError> {
    let conv = match endian {
        Endian::Little => le,
        Endian::Big => be,
    };
    // As in read_u8.
    let mut out = Vec::new();
    out.try_reserve_exact(n).map_err(|e| StreamError::Memory(format!("cannot reserve {n} voxels: {e}")))?;
    let mut buf = vec![0u8; CHUNK.min(n.saturating_mul(S)).max(S)];
    let mut remaining = n.saturating_mul(S);
    while remaining > 0 {
        let want = remaining.min(buf.len());
        let got = fill(r, &mut buf[..want]).map_err(StreamError::Io)?;
        // A short read can end mid-voxel; only whole voxels are kept, and
        // the caller reports the byte count.
        out.extend(buf[..got - got % S].chunks_exact(S).map(|c| {
            let mut a = [0u8; S];
            a.copy_from_slice(c);
            conv(a)
        }));
        if got < want {
            return Err(StreamError::Short((n * S - remaining + got) as u64));
        }
        remaining -= want;
    }
    Ok(out)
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
