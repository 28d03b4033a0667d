//! Format detection and the shared loader options and errors.
//!
//! (Base version: raw only. The loader work replaces this with raw, NRRD and
//! NIfTI support; the public signatures stay.)

use super::{DType, Volume, Voxels};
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
}

/// A loading failure; the message names the file and the problem.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {msg}")]
pub struct LoadError {
    /// The file.
    pub path: PathBuf,
    /// The problem.
    pub msg: String,
}

impl LoadError {
    /// A new error for `path`.
    pub fn new(path: &Path, msg: impl Into<String>) -> LoadError {
        LoadError { path: path.to_path_buf(), msg: msg.into() }
    }
}

/// Loads a volume, choosing the format from the file name.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let dims = opts.dims.ok_or_else(|| LoadError::new(path, "raw file needs --dims"))?;
    let dtype = opts.dtype.ok_or_else(|| LoadError::new(path, "raw file needs --dtype"))?;
    let bytes = std::fs::read(path).map_err(|e| LoadError::new(path, e.to_string()))?;
    let n = dims[0] * dims[1] * dims[2];
    let bytes = &bytes[opts.header as usize..];
    if bytes.len() != n * dtype.size() {
        return Err(LoadError::new(path, "size does not match dims"));
    }
    let voxels = match dtype {
        DType::U8 => Voxels::U8(bytes.to_vec()),
        DType::U16 => Voxels::U16(bytes.chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]])).collect()),
        DType::I16 => Voxels::I16(bytes.chunks_exact(2).map(|c| i16::from_le_bytes([c[0], c[1]])).collect()),
        DType::F32 => Voxels::F32(
            bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect(),
        ),
    };
    Volume::new(dims, opts.spacing.unwrap_or([1.0; 3]), voxels).map_err(|e| LoadError::new(path, e.to_string()))
}
