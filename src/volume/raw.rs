//! Headerless raw volumes: dims and type from the options or from a file
//! name of the form `name_XxYxZ_type.raw`.

use super::io::{byte_count, finish, read_voxels, slab_dims, voxel_count, LoadError, LoadOptions, StreamError};
use super::{DType, Volume};
use std::io::{BufReader, Seek, SeekFrom};
use std::path::Path;

/// What a file name says about its volume: `name_XxYxZ_type.raw`.
#[derive(Debug, Default, PartialEq)]
struct NameInfo {
    dims: Option<[usize; 3]>,
    /// The type token as written (it may be unknown).
    dtype: Option<String>,
}

/// Parses `XxYxZ` (all three positive integers).
fn parse_dims(token: &str) -> Option<[usize; 3]> {
    let mut it = token.split(['x', 'X']).map(|s| s.parse::<usize>().ok());
    let dims = [it.next()??, it.next()??, it.next()??];
    it.next().is_none().then_some(dims)
}

/// Reads `_XxYxZ_type` from the end of the file stem. The type token is kept
/// only when dims precede it, so `brain_scan.raw` says nothing.
fn parse_name(path: &Path) -> NameInfo {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let parts: Vec<&str> = stem.split('_').collect();
    match parts.as_slice() {
        [.., dims, ty] if parse_dims(dims).is_some() => {
            NameInfo { dims: parse_dims(dims), dtype: Some(ty.to_string()) }
        }
        [.., dims] if parse_dims(dims).is_some() => NameInfo { dims: parse_dims(dims), dtype: None },
        _ => NameInfo::default(),
    }
}

/// Dims and type of a raw file from its name or the options.
pub(super) fn dims_and_type(path: &Path, opts: &LoadOptions) -> Result<([usize; 3], DType), LoadError> {
    resolve(path, opts)
}

/// Dims and type: explicit options win over the name.
fn resolve(path: &Path, opts: &LoadOptions) -> Result<([usize; 3], DType), LoadError> {
    let name = parse_name(path);
    let dims = opts
        .dims
        .or(name.dims)
        .ok_or_else(|| LoadError::new(path, "raw file needs --dims X Y Z (or a file name like name_XxYxZ_type.raw)"))?;
    let dtype = match (opts.dtype, &name.dtype) {
        (Some(t), _) => t,
        (None, Some(token)) => DType::parse(token).ok_or_else(|| {
            LoadError::new(
                path,
                format!(
                    "unknown dtype '{token}' in the file name (expected uint8|uint16|int16|float32 or u8|u16|i16|f32)"
                ),
            )
        })?,
        (None, None) => {
            return Err(LoadError::new(path, "raw file needs --dtype (or a file name like name_XxYxZ_type.raw)"))
        }
    };
    Ok((dims, dtype))
}

/// Loads a raw volume (see the module docs); `opts.header` bytes are
/// skipped and the rest must hold exactly the voxels.
pub(super) fn load(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    // A missing file is the first thing to say, before any missing option.
    if let Err(e) = std::fs::metadata(path) {
        return Err(LoadError::io(path, "cannot read the file", e));
    }
    let (dims, dtype) = resolve(path, opts)?;
    let n = voxel_count(path, dims)?;
    let expected = byte_count(path, n, dtype)?;
    let io_err = |e: std::io::Error| LoadError::io(path, "cannot read the file", e);
    let mut file = crate::input::open_regular(path).map_err(io_err)?;
    let len = file.metadata().map_err(io_err)?.len();
    let header = opts.header;
    if header > len {
        return Err(LoadError::new(path, format!("header of {header} bytes is beyond the end of the {len}-byte file")));
    }
    let found = len - header;
    let what = format!("{}x{}x{} {dtype}", dims[0], dims[1], dims[2]);
    if found < expected {
        return Err(LoadError::new(
            path,
            format!("truncated: expected {expected} bytes after a {header}-byte header ({what}), found {found}"),
        ));
    }
    if found > expected {
        return Err(LoadError::new(
            path,
            format!("oversized: expected {expected} bytes after a {header}-byte header ({what}), found {found}"),
        ));
    }
    // Only the bytes from the slab's first voxel to its last are read (a
    // slab along z is exactly those); the rest of each row or plane is
    // streamed past.
    let (slab, sel) = slab_dims(path, dims, opts)?;
    let span = sel.span(n);
    file.seek(SeekFrom::Start(header + (span.start * dtype.size()) as u64)).map_err(io_err)?;
    let mut r = BufReader::new(file);
    let voxels =
        read_voxels(&mut r, dtype, span.len(), opts.endian, sel.starting_at(span.start)).map_err(|e| match e {
            StreamError::Io(e) => io_err(e),
            StreamError::Memory(m) => LoadError::memory(path, m),
            // The size was checked, so only a file shrinking under us gets here.
            StreamError::Short(m) => LoadError::new(path, format!("truncated: expected {expected} bytes, read {m}")),
        })?;
    finish(path, slab, [1.0; 3], voxels, opts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn name_with_dims_and_type() {
        let info = parse_name(Path::new("data/engine_256x256x128_uint8.raw"));
        assert_eq!(info.dims, Some([256, 256, 128]));
        assert_eq!(info.dtype.as_deref(), Some("uint8"));
        let info = parse_name(Path::new("hydrogen_atom-zfplossy_128x128x128_uint8.raw"));
        assert_eq!(info.dims, Some([128, 128, 128]));
    }

    #[test]
    fn name_without_dims() {
        assert_eq!(parse_name(Path::new("nucleon.raw")), NameInfo::default());
        assert_eq!(parse_name(Path::new("a_b_c.raw")), NameInfo::default());
        assert_eq!(parse_dims("4x4"), None);
        assert_eq!(parse_dims("4x4x4x4"), None);
    }
}
