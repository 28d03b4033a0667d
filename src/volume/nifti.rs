//! NIfTI-1 and NIfTI-2: single files (`.nii`, `.nii.gz`; magic `n+1` /
//! `n+2`) and header/image pairs (`.hdr` + `.img`, either gzipped; magic
//! `ni1` / `ni2`). The array `[i, j, k]` is taken as `v[x, y, z]` (SPEC 1);
//! the file's index-to-RAS+ transform is kept beside it by nibabel's rules:
//! the sform where `sform_code > 0`, else the qform where `qform_code > 0`,
//! else `pixdim` alone. A 4-D file holds frames; one is loaded
//! (`LoadOptions::frame`, default the first).
//!
//! ocray's own reader rather than the `nifti` crate: it streams into the
//! typed array with the shared bounded decoding (the crate reads the whole
//! image into an ndarray first), and the header is two fixed layouts.

use super::io::{
    byte_count, count_rest, finish, read_voxels, skip, slab_dims, voxel_count, with_transform, Endian, LoadError,
    LoadOptions, Select, StreamError,
};
use super::{DType, Scaling, Transform, Volume};
use flate2::read::MultiGzDecoder;
use glam::{DMat3, DVec3};
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

/// Size of the NIfTI-1 header (`sizeof_hdr`).
const HEADER1: usize = 348;
/// Size of the NIfTI-2 header.
const HEADER2: usize = 540;

/// The header fields this loader uses.
#[derive(Debug)]
struct Header {
    endian: Endian,
    dims: [usize; 3],
    frames: usize,
    dtype: DType,
    spacing: [f64; 3],
    vox_offset: u64,
    /// Header bytes (348 or 540): where a single file's data may start.
    len: usize,
    /// The image is in a separate `.img` (magic `ni1` / `ni2`).
    pair: bool,
    scaling: Option<Scaling>,
    transform: Option<Transform>,
}

/// Reads fixed-offset fields in the header's byte order.
struct Fields<'a> {
    b: &'a [u8],
    endian: Endian,
}

macro_rules! field {
    ($name:ident, $t:ty) => {
        fn $name(&self, at: usize) -> $t {
            const N: usize = std::mem::size_of::<$t>();
            let mut a = [0u8; N];
            a.copy_from_slice(&self.b[at..at + N]);
            match self.endian {
                Endian::Little => <$t>::from_le_bytes(a),
                Endian::Big => <$t>::from_be_bytes(a),
            }
        }
    };
}

impl Fields<'_> {
    field!(i16, i16);
    field!(i32, i32);
    field!(i64, i64);
    field!(f32, f32);
    field!(f64, f64);
}

/// Where the fields NIfTI-1 and NIfTI-2 share live, and how wide they are.
struct Layout {
    two: bool,
}

impl Layout {
    fn dim(&self, f: &Fields, i: usize) -> i64 {
        if self.two {
            f.i64(16 + 8 * i)
        } else {
            f.i16(40 + 2 * i) as i64
        }
    }
    fn datatype(&self, f: &Fields) -> i16 {
        f.i16(if self.two { 12 } else { 70 })
    }
    /// A float field: f64 in NIfTI-2, f32 in NIfTI-1 (widened exactly).
    fn float(&self, f: &Fields, at1: usize, at2: usize) -> f64 {
        if self.two {
            f.f64(at2)
        } else {
            f.f32(at1) as f64
        }
    }
    fn pixdim(&self, f: &Fields, i: usize) -> f64 {
        self.float(f, 76 + 4 * i, 104 + 8 * i)
    }
    fn code(&self, f: &Fields, sform: bool) -> i32 {
        match (self.two, sform) {
            (false, false) => f.i16(252) as i32,
            (false, true) => f.i16(254) as i32,
            (true, false) => f.i32(344),
            (true, true) => f.i32(348),
        }
    }
    /// quatern_b, c, d, qoffset_x, y, z (`i` = 0..6).
    fn quatern(&self, f: &Fields, i: usize) -> f64 {
        self.float(f, 256 + 4 * i, 352 + 8 * i)
    }
    /// srow_x, y, z (`r`) entry `c`.
    fn srow(&self, f: &Fields, r: usize, c: usize) -> f64 {
        self.float(f, 280 + 16 * r + 4 * c, 400 + 32 * r + 8 * c)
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

/// The byte order and header size, from `sizeof_hdr` (348 or 540 in the
/// file's own order).
fn detect(b: &[u8; 4]) -> Result<(Endian, usize), String> {
    for len in [HEADER1, HEADER2] {
        if i32::from_le_bytes(*b) == len as i32 {
            return Ok((Endian::Little, len));
        }
        if i32::from_be_bytes(*b) == len as i32 {
            return Ok((Endian::Big, len));
        }
    }
    Err(format!("not a NIfTI file: sizeof_hdr is {}, expected 348 or 540", i32::from_le_bytes(*b)))
}

/// The magic: single file or pair.
fn check_magic(b: &[u8], two: bool) -> Result<bool, String> {
    let (at, single, pair, name) =
        if two { (4, &b"n+2\0"[..], &b"ni2\0"[..], "n+2") } else { (344, &b"n+1\0"[..], &b"ni1\0"[..], "n+1") };
    let m = &b[at..at + 4];
    if m == single {
        Ok(false)
    } else if m == pair {
        Ok(true)
    } else if !two && m == [0; 4] {
        Err("Analyze 7.5 header (no NIfTI magic) is not supported".into())
    } else {
        let pair_name = if two { "ni2" } else { "ni1" };
        Err(format!("bad NIfTI magic {:?} (expected \"{name}\" or \"{pair_name}\")", String::from_utf8_lossy(m)))
    }
}

/// `dim[0..8]`: 2-D (one slice), 3-D, or 4-D (frames); more dimensions only
/// where they are 1. Returns the dims and the frame count.
fn parse_dims(f: &Fields, l: &Layout) -> Result<([usize; 3], usize), String> {
    let dim: Vec<i64> = (0..8).map(|i| l.dim(f, i)).collect();
    let nd = dim[0];
    if !(1..=7).contains(&nd) {
        return Err(format!("bad NIfTI dim[0] = {nd} (expected 1 to 7)"));
    }
    let used = &dim[1..=nd as usize];
    if used.iter().any(|&d| d < 1) {
        return Err(format!("bad NIfTI dims {used:?}: every dimension must be at least 1"));
    }
    if nd > 4 && used[4..].iter().any(|&d| d != 1) {
        return Err(format!("unsupported NIfTI dims {used:?} (dim[0] = {nd}): only 3-D volumes and 4-D frames"));
    }
    let get = |i: usize| if i <= nd as usize { dim[i] } else { 1 };
    let conv = |d: i64| usize::try_from(d).map_err(|_| format!("NIfTI dims {used:?} are too large"));
    Ok(([conv(get(1))?, conv(get(2))?, conv(get(3))?], conv(get(4))?))
}

fn parse_dtype(f: &Fields, l: &Layout) -> Result<DType, String> {
    match l.datatype(f) {
        2 => Ok(DType::U8),
        4 => Ok(DType::I16),
        512 => Ok(DType::U16),
        16 => Ok(DType::F32),
        c => Err(format!("unsupported NIfTI datatype {c} ({})", datatype_name(c))),
    }
}

/// `vox_offset`: a whole byte count; for a single file at or after the
/// header, for a pair where the image starts in the `.img`.
fn parse_offset(f: &Fields, l: &Layout, len: usize, pair: bool) -> Result<u64, String> {
    let min = if pair { 0 } else { len as u64 };
    if l.two {
        let v = f.i64(168);
        return u64::try_from(v)
            .ok()
            .filter(|&v| v >= min)
            .ok_or_else(|| format!("bad NIfTI vox_offset {v} (expected a byte count >= {min})"));
    }
    let v = f.f32(108);
    if !(v.is_finite() && v >= min as f32 && v.fract() == 0.0) {
        return Err(format!("bad NIfTI vox_offset {v} (expected a whole number >= {min})"));
    }
    Ok(v as u64)
}

/// `scl_slope`/`scl_inter`: a slope of 0 (or a non-finite pair) means
/// "no scaling"; `Volume::with_scaling` drops the identity.
fn parse_scaling(f: &Fields, l: &Layout) -> Option<Scaling> {
    let (slope, inter) = (l.float(f, 112, 176) as f32, l.float(f, 116, 184) as f32);
    (slope.is_finite() && inter.is_finite() && slope != 0.0).then_some(Scaling { slope, inter })
}

/// The qform: rotation from the quaternion (b, c, d; a ≥ 0 fills the unit
/// norm), times the pixdims with qfac = sign of pixdim[0] flipping k, plus
/// the qoffsets. The rotation as nibabel's `quat2mat` computes it.
fn qform(f: &Fields, l: &Layout) -> Transform {
    let (b, c, d) = (l.quatern(f, 0), l.quatern(f, 1), l.quatern(f, 2));
    let a = (1.0 - (b * b + c * c + d * d)).max(0.0).sqrt();
    let n = a * a + b * b + c * c + d * d;
    let s = 2.0 / n;
    let (x, y, z) = (b * s, c * s, d * s);
    let (wx, wy, wz) = (a * x, a * y, a * z);
    let (xx, xy, xz) = (b * x, b * y, b * z);
    let (yy, yz, zz) = (c * y, c * z, d * z);
    let r = DMat3::from_cols(
        DVec3::new(1.0 - (yy + zz), xy + wz, xz - wy),
        DVec3::new(xy - wz, 1.0 - (xx + zz), yz + wx),
        DVec3::new(xz + wy, yz - wx, 1.0 - (xx + yy)),
    );
    let qfac = if l.pixdim(f, 0) < 0.0 { -1.0 } else { 1.0 };
    let vox = [l.pixdim(f, 1), l.pixdim(f, 2), l.pixdim(f, 3) * qfac];
    let origin = DVec3::new(l.quatern(f, 3), l.quatern(f, 4), l.quatern(f, 5));
    Transform::from_columns([r.x_axis * vox[0], r.y_axis * vox[1], r.z_axis * vox[2]], origin)
}

/// The best transform the header states (nibabel's `get_best_affine`,
/// except that without codes it is NIfTI's "method 1", pixdim alone, where
/// nibabel would report an Analyze-style centred, x-flipped one); `None`
/// where the stated one is singular or not finite.
fn parse_transform(f: &Fields, l: &Layout, spacing: [f64; 3]) -> Option<Transform> {
    let t = if l.code(f, true) > 0 {
        Transform::from_rows([
            [l.srow(f, 0, 0), l.srow(f, 0, 1), l.srow(f, 0, 2), l.srow(f, 0, 3)],
            [l.srow(f, 1, 0), l.srow(f, 1, 1), l.srow(f, 1, 2), l.srow(f, 1, 3)],
            [l.srow(f, 2, 0), l.srow(f, 2, 1), l.srow(f, 2, 2), l.srow(f, 2, 3)],
            [0.0, 0.0, 0.0, 1.0],
        ])
    } else if l.code(f, false) > 0 {
        qform(f, l)
    } else {
        Transform::scaled(spacing)
    };
    t.is_valid().then_some(t)
}

fn parse_header(b: &[u8], endian: Endian, len: usize) -> Result<Header, String> {
    let l = Layout { two: len == HEADER2 };
    let pair = check_magic(b, l.two)?;
    let f = Fields { b, endian };
    let pix = |i: usize| {
        let s = l.pixdim(&f, i);
        // Unset or nonsense pixdim: fall back to unit spacing.
        if s.is_finite() && s > 0.0 {
            s
        } else {
            1.0
        }
    };
    let spacing = [pix(1), pix(2), pix(3)];
    let (dims, frames) = parse_dims(&f, &l)?;
    Ok(Header {
        endian,
        dims,
        frames,
        dtype: parse_dtype(&f, &l)?,
        spacing,
        vox_offset: parse_offset(&f, &l, len, pair)?,
        len,
        pair,
        scaling: parse_scaling(&f, &l),
        transform: parse_transform(&f, &l, spacing),
    })
}

/// Reads and parses the header at the start of `r` (348 or 540 bytes).
fn read_header(r: &mut impl Read, io: impl Fn(std::io::Error) -> String) -> Result<Header, String> {
    let mut b = vec![0u8; HEADER1];
    let got = read_up_to(r, &mut b).map_err(&io)?;
    if got < 4 {
        return Err(format!("truncated: NIfTI header needs 348 bytes, found {got}"));
    }
    let (endian, len) = detect(&[b[0], b[1], b[2], b[3]])?;
    if got < HEADER1 {
        return Err(format!("truncated: NIfTI header needs {len} bytes, found {got}"));
    }
    if len == HEADER2 {
        b.resize(HEADER2, 0);
        let more = read_up_to(r, &mut b[HEADER1..]).map_err(&io)?;
        if more < HEADER2 - HEADER1 {
            return Err(format!("truncated: NIfTI-2 header needs 540 bytes, found {}", HEADER1 + more));
        }
    }
    parse_header(&b, endian, len)
}

/// The frame to read, checked against the file's frames.
fn frame_of(h: &Header, opts: &LoadOptions) -> Result<usize, String> {
    let t = opts.frame.unwrap_or(0);
    if t >= h.frames {
        return Err(format!("frame {t} does not exist: the file has {} frame(s), numbered from 0", h.frames));
    }
    Ok(t)
}

/// Reads frame `t`'s voxels that `sel` selects from `r`, which stands `at`
/// bytes into the image file.
fn read_image(
    path: &Path,
    r: &mut impl Read,
    h: &Header,
    at: u64,
    t: usize,
    sel: Select,
    gz: bool,
) -> Result<super::Voxels, String> {
    let io = |e: std::io::Error| {
        if gz {
            format!("corrupt gzip data: {e}")
        } else {
            format!("cannot read the file: {e}")
        }
    };
    let n = voxel_count(path, h.dims).map_err(|e| e.message())?;
    let expected = byte_count(path, n, h.dtype).map_err(|e| e.message())?;
    // Frames lie one after another; those before `t` are skipped.
    let start = expected
        .checked_mul(t as u64)
        .and_then(|s| s.checked_add(h.vox_offset))
        .ok_or_else(|| format!("frame {t} lies beyond any file size"))?;
    if !skip(r, start - at).map_err(io)? {
        return Err(if t == 0 {
            format!("truncated: data ended before vox_offset {}", h.vox_offset)
        } else {
            format!("truncated: data ended before frame {t} (byte {start})")
        });
    }
    let voxels = read_voxels(r, h.dtype, n, h.endian, sel).map_err(|e| match e {
        StreamError::Io(e) => io(e),
        StreamError::Memory(m) => m,
        StreamError::Short(m) => {
            let [x, y, z] = h.dims;
            format!(
                "truncated: expected {expected} bytes of {x}x{y}x{z} {} voxel data after byte {start}, found {m}",
                h.dtype
            )
        }
    })?;
    if gz {
        // Drain the stream so a damaged gzip trailer (CRC, length) is
        // reported; bytes after the image are allowed, as elsewhere.
        count_rest(r).map_err(io)?;
    }
    Ok(voxels)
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

/// A file opened for streaming, decompressed where it is gzip (by content,
/// or by a `.gz` name).
fn open(path: &Path) -> Result<(Box<dyn Read>, bool), String> {
    let file = crate::input::open_regular(path).map_err(|e| format!("cannot read the file: {e}"))?;
    let mut reader = BufReader::new(file);
    let magic = reader.fill_buf().map_err(|e| format!("cannot read the file: {e}"))?;
    let gz = magic.starts_with(&[0x1f, 0x8b]) || lower_name(path).ends_with(".gz");
    Ok(if gz { (Box::new(MultiGzDecoder::new(reader)), true) } else { (Box::new(reader), false) })
}

fn lower_name(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().to_ascii_lowercase()).unwrap_or_default()
}

/// `path` with its `.hdr` / `.img` (and `.gz`) ending replaced by `to`'s,
/// keeping the case of the letters and the `.gz` where one is beside it.
fn sibling(path: &Path, to: &str) -> Option<PathBuf> {
    let name = path.file_name()?.to_string_lossy().into_owned();
    let lower = name.to_ascii_lowercase();
    let stem_len =
        [".hdr.gz", ".img.gz", ".hdr", ".img"].iter().find(|e| lower.ends_with(*e)).map(|e| name.len() - e.len())?;
    let stem = &name[..stem_len];
    let upper = name[stem_len + 1..].starts_with(|c: char| c.is_ascii_uppercase());
    let ext = if upper { to.to_ascii_uppercase() } else { to.to_string() };
    let plain = path.with_file_name(format!("{stem}.{ext}"));
    let gz = path.with_file_name(format!("{stem}.{ext}.gz"));
    [plain, gz].into_iter().find(|p| p.is_file())
}

/// True for a `.img` / `.img.gz` with a `.hdr` (or `.hdr.gz`) beside it:
/// the image half of a pair.
pub(super) fn is_pair_image(path: &Path) -> bool {
    let n = lower_name(path);
    (n.ends_with(".img") || n.ends_with(".img.gz")) && sibling(path, "hdr").is_some()
}

/// The header file and, for a pair, the image file of `path`.
fn files_of(path: &Path) -> Result<(PathBuf, Option<PathBuf>), String> {
    let n = lower_name(path);
    if n.ends_with(".img") || n.ends_with(".img.gz") {
        let hdr = sibling(path, "hdr").ok_or("no .hdr beside this .img (a NIfTI pair needs both)")?;
        return Ok((hdr, Some(path.to_path_buf())));
    }
    if n.ends_with(".hdr") || n.ends_with(".hdr.gz") {
        let img = sibling(path, "img").ok_or("no .img beside this .hdr (a NIfTI pair needs both)")?;
        return Ok((path.to_path_buf(), Some(img)));
    }
    Ok((path.to_path_buf(), None))
}

/// The files a load of `path` reads: the file itself, or both halves of
/// a `.hdr` / `.img` pair (given by either).
pub(super) fn sources(path: &Path) -> Result<Vec<PathBuf>, LoadError> {
    let (hdr, img) = files_of(path).map_err(|m| LoadError::new(path, m))?;
    Ok(std::iter::once(hdr).chain(img).collect())
}

/// Reads the header (from the `.hdr` of a pair) and the chosen frame's
/// voxels of `opts.planes`; also the dims of those planes.
fn read(path: &Path, opts: &LoadOptions) -> Result<(Header, [usize; 3], super::Voxels), String> {
    let (hdr_path, img_path) = files_of(path)?;
    let (mut r, gz) = open(&hdr_path)?;
    let io =
        |e: std::io::Error| if gz { format!("corrupt gzip data: {e}") } else { format!("cannot read the file: {e}") };
    let h = read_header(&mut r, io)?;
    let t = frame_of(&h, opts)?;
    let (slab, sel) = slab_dims(path, h.dims, opts).map_err(|e| e.message())?;
    match (&img_path, h.pair) {
        (None, false) => {
            let at = h.len as u64;
            let v = read_image(path, &mut r, &h, at, t, sel, gz)?;
            Ok((h, slab, v))
        }
        (Some(img), true) => {
            let (mut r, gz) = open(img)?;
            let v = read_image(path, &mut r, &h, 0, t, sel, gz)
                .map_err(|m| format!("image file {}: {m}", img.display()))?;
            Ok((h, slab, v))
        }
        (None, true) => Err("the header says a .hdr/.img pair (magic \"ni1\"/\"ni2\"): load its .hdr".into()),
        (Some(_), false) => Err("the .hdr says a single file (magic \"n+1\"/\"n+2\"), not a pair".into()),
    }
}

/// Loads a NIfTI volume: `.nii` / `.nii.gz`, or a `.hdr` / `.img` pair
/// (given by either half), NIfTI-1 or NIfTI-2; frame `opts.frame` of a
/// 4-D file.
pub(super) fn load(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let (h, slab, voxels) = read(path, opts).map_err(|m| LoadError::new(path, m))?;
    finish(path, slab, h.spacing, voxels, opts)?
        .try_with_scaling(h.scaling)
        .map_err(|e| LoadError::values(path, e))
        .map(|v| with_transform(v, h.transform, opts))
}

/// The header alone (from the `.hdr` of a pair).
fn header_of(path: &Path) -> Result<Header, LoadError> {
    let run = || -> Result<Header, String> {
        let (hdr_path, _) = files_of(path)?;
        let (mut r, gz) = open(&hdr_path)?;
        let io = |e: std::io::Error| {
            if gz {
                format!("corrupt gzip data: {e}")
            } else {
                format!("cannot read the file: {e}")
            }
        };
        read_header(&mut r, io)
    };
    run().map_err(|m| LoadError::new(path, m))
}

/// The number of frames (volumes along dim 4) of a NIfTI file.
pub(super) fn frame_count(path: &Path) -> Result<usize, LoadError> {
    header_of(path).map(|h| h.frames)
}

/// The type and scaling the header states.
pub(super) fn peek(path: &Path) -> Result<super::Peek, LoadError> {
    header_of(path).map(|h| super::Peek { dtype: h.dtype, scaling: Scaling::effective(h.scaling) })
}

/// The lattice dims of a frame, as the header states them.
pub(super) fn dims(path: &Path) -> Result<[usize; 3], LoadError> {
    header_of(path).map(|h| h.dims)
}
