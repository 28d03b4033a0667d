//! NIfTI-1 single files (`.nii`, `.nii.gz`). The array `[i, j, k]` is taken
//! as `v[x, y, z]`; the affine is ignored (SPEC 1).

use super::io::{
    byte_count, count_rest, finish, read_voxels, skip, voxel_count, Endian, LoadError, LoadOptions, StreamError,
};
use super::{DType, Scaling, Volume};
use flate2::read::MultiGzDecoder;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

/// Size of the NIfTI-1 header (`sizeof_hdr`).
const HEADER_LEN: usize = 348;

/// The header fields this loader uses.
#[derive(Debug)]
struct Header {
    endian: Endian,
    dims: [usize; 3],
    dtype: DType,
    spacing: [f64; 3],
    vox_offset: u64,
    scaling: Option<Scaling>,
}

/// Reads fixed-offset fields in the header's byte order.
struct Fields<'a> {
    b: &'a [u8; HEADER_LEN],
    endian: Endian,
}

impl Fields<'_> {
    fn bytes<const N: usize>(&self, at: usize) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&self.b[at..at + N]);
        a
    }
    fn i16(&self, at: usize) -> i16 {
        match self.endian {
            Endian::Little => i16::from_le_bytes(self.bytes(at)),
            Endian::Big => i16::from_be_bytes(self.bytes(at)),
        }
    }
    fn f32(&self, at: usize) -> f32 {
        match self.endian {
            Endian::Little => f32::from_le_bytes(self.bytes(at)),
            Endian::Big => f32::from_be_bytes(self.bytes(at)),
        }
    }
}

/// The name of a NIfTI datatype code, for error messages.
fn datatype_name(code: i16) -> &'static str {
    match code {
        1 => "binary",
        2 => "uint8",
        4 => "int16",
        8 => "int32",
        16 => "float32",
        32 => "complex64",
        64 => "float64",
        128 => "rgb24",
        256 => "int8",
        512 => "uint16",
        768 => "uint32",
        1024 => "int64",
        1280 => "uint64",
        1536 => "float128",
        1792 => "complex128",
        2048 => "complex256",
        2304 => "rgba32",
        _ => "unknown",
    }
}

/// The byte order, from `sizeof_hdr` (348 in the file's own order).
fn detect_endian(b: &[u8; HEADER_LEN]) -> Result<Endian, String> {
    let raw = [b[0], b[1], b[2], b[3]];
    if i32::from_le_bytes(raw) == HEADER_LEN as i32 {
        Ok(Endian::Little)
    } else if i32::from_be_bytes(raw) == HEADER_LEN as i32 {
        Ok(Endian::Big)
    } else if i32::from_le_bytes(raw) == 540 || i32::from_be_bytes(raw) == 540 {
        Err("NIfTI-2 files are not supported (sizeof_hdr 540)".into())
    } else {
        Err(format!("not a NIfTI-1 file: sizeof_hdr is {}, expected 348", i32::from_le_bytes(raw)))
    }
}

/// Only single files (`n+1`) hold their voxels after the header.
fn check_magic(b: &[u8; HEADER_LEN]) -> Result<(), String> {
    match &b[344..348] {
        b"n+1\0" => Ok(()),
        b"ni1\0" => Err("NIfTI header/image pair (magic \"ni1\") is not supported: use a single .nii file".into()),
        m => Err(format!("bad NIfTI magic {:?} (expected \"n+1\")", String::from_utf8_lossy(m))),
    }
}

/// `dim[0..8]`: 3-D, or 4-D with a single volume.
fn parse_dims(f: &Fields) -> Result<[usize; 3], String> {
    let dim: Vec<i16> = (0..8).map(|i| f.i16(40 + 2 * i)).collect();
    let ok = match dim[0] {
        3 => true,
        4 => dim[4] == 1,
        _ => false,
    };
    if !ok {
        let used = &dim[1..=(dim[0].clamp(0, 7) as usize)];
        return Err(format!("unsupported NIfTI dims {used:?} (dim[0] = {}): only 3-D volumes", dim[0]));
    }
    let mut out = [0usize; 3];
    for (o, &d) in out.iter_mut().zip(&dim[1..4]) {
        if d < 1 {
            return Err(format!("bad NIfTI dims {:?}: every dimension must be at least 1", &dim[1..4]));
        }
        *o = d as usize;
    }
    Ok(out)
}

fn parse_dtype(f: &Fields) -> Result<DType, String> {
    match f.i16(70) {
        2 => Ok(DType::U8),
        4 => Ok(DType::I16),
        512 => Ok(DType::U16),
        16 => Ok(DType::F32),
        c => Err(format!("unsupported NIfTI datatype {c} ({})", datatype_name(c))),
    }
}

/// `vox_offset` is a float in the header; it must be a whole byte count at
/// or after the header.
fn parse_offset(f: &Fields) -> Result<u64, String> {
    let v = f.f32(108);
    if !(v.is_finite() && v >= HEADER_LEN as f32 && v.fract() == 0.0) {
        return Err(format!("bad NIfTI vox_offset {v} (expected a whole number >= 348)"));
    }
    Ok(v as u64)
}

/// `scl_slope`/`scl_inter`: a slope of 0 (or a non-finite pair) means
/// "no scaling"; `Volume::with_scaling` drops the identity.
fn parse_scaling(f: &Fields) -> Option<Scaling> {
    let (slope, inter) = (f.f32(112), f.f32(116));
    (slope.is_finite() && inter.is_finite() && slope != 0.0).then_some(Scaling { slope, inter })
}

fn parse_header(b: &[u8; HEADER_LEN]) -> Result<Header, String> {
    let endian = detect_endian(b)?;
    check_magic(b)?;
    let f = Fields { b, endian };
    let pix = |i: usize| {
        let s = f.f32(76 + 4 * i) as f64;
        // Unset or nonsense pixdim: fall back to unit spacing.
        if s.is_finite() && s > 0.0 {
            s
        } else {
            1.0
        }
    };
    Ok(Header {
        endian,
        dims: parse_dims(&f)?,
        dtype: parse_dtype(&f)?,
        spacing: [pix(1), pix(2), pix(3)],
        vox_offset: parse_offset(&f)?,
        scaling: parse_scaling(&f),
    })
}

/// Reads the header and voxels from the (decompressed) stream.
fn read_stream(path: &Path, r: &mut impl Read, gz: bool) -> Result<(Header, super::Voxels), String> {
    let io = |e: std::io::Error| {
        if gz {
            format!("corrupt gzip data: {e}")
        } else {
            format!("cannot read the file: {e}")
        }
    };
    let mut b = [0u8; HEADER_LEN];
    let got = read_up_to(r, &mut b).map_err(io)?;
    if got < HEADER_LEN {
        return Err(format!("truncated: NIfTI header needs 348 bytes, found {got}"));
    }
    let h = parse_header(&b)?;
    if !skip(r, h.vox_offset - HEADER_LEN as u64).map_err(io)? {
        return Err(format!("truncated: data ended before vox_offset {}", h.vox_offset));
    }
    let n = voxel_count(path, h.dims).map_err(|e| e.message())?;
    let expected = byte_count(path, n, h.dtype).map_err(|e| e.message())?;
    let voxels = read_voxels(r, h.dtype, n, h.endian).map_err(|e| match e {
        StreamError::Io(e) => io(e),
        StreamError::Memory(m) => m,
        StreamError::Short(m) => {
            let [x, y, z] = h.dims;
            format!(
                "truncated: expected {expected} bytes of {x}x{y}x{z} {} voxel data after byte {}, found {m}",
                h.dtype, h.vox_offset
            )
        }
    })?;
    if gz {
        // Drain the stream so a damaged gzip trailer (CRC, length) is
        // reported; bytes after the image are allowed, as elsewhere.
        count_rest(r).map_err(io)?;
    }
    Ok((h, voxels))
}

/// Like `read_exact`, but reports how much a short stream held.
fn read_up_to(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..])? {
            0 => break,
            k => got += k,
        }
    }
    Ok(got)
}

/// Loads a NIfTI-1 volume (`.nii`, or gzip-compressed `.nii.gz`, decoded
/// as a stream).
pub(super) fn load(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let file = crate::input::open_regular(path).map_err(|e| LoadError::io(path, "cannot read the file", e))?;
    let mut reader = BufReader::new(file);
    // Trust the content as well as the name: a gzip stream starts 1f 8b.
    let magic = reader.fill_buf().map_err(|e| LoadError::io(path, "cannot read the file", e))?;
    let gz = magic.starts_with(&[0x1f, 0x8b]) || path.to_string_lossy().to_ascii_lowercase().ends_with(".gz");
    let (h, voxels) = if gz {
        read_stream(path, &mut MultiGzDecoder::new(reader), true)
    } else {
        read_stream(path, &mut { reader }, false)
    }
    .map_err(|m| LoadError::new(path, m))?;
    finish(path, h.dims, h.spacing, voxels, opts)?.try_with_scaling(h.scaling).map_err(|e| LoadError::values(path, e))
}

/// The number of frames (volumes along dim 4) of a NIfTI file.
pub(super) fn frame_count(_path: &Path) -> Result<usize, LoadError> {
    Ok(1)
}
