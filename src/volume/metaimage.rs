//! MetaImage (ITK's MetaIO): `.mha` (header and data in one file,
//! `ElementDataFile = LOCAL`) and `.mhd` (detached data: one file, `LIST`
//! of one file per slice, or a `name%03d.raw min max step` pattern).
//! Raw or zlib-compressed data; scalar u8, i8 (stored as i16, exact), u16,
//! i16 and f32 voxels; the index-to-patient transform from
//! `TransformMatrix`, `ElementSpacing` and `Offset` (LPS).

use super::detached;
use super::io::{byte_count, count_rest, finish, read_voxels, skip, slab_dims, voxel_count, with_transform};
use super::io::{Endian, LoadError, LoadOptions};
use super::io::{Select, StreamError};
use super::{DType, Transform, Volume, Voxels};
use flate2::read::{MultiGzDecoder, ZlibDecoder};
use glam::DVec3;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

/// A header is text of a few hundred bytes; more without
/// `ElementDataFile` means this is not a MetaImage header.
const MAX_HEADER: u64 = 1 << 20;

/// The element types, as MetaIO names them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Element {
    /// Stored directly.
    Stored(DType),
    /// `MET_CHAR`: read as bytes, widened to i16 (exact).
    I8,
}

/// Where the voxels are.
#[derive(Debug, PartialEq)]
enum Data {
    /// After the header, in the same file.
    Local,
    /// In these files (resolved against the header's folder), one after
    /// the other.
    Files(Vec<String>),
}

/// The header fields this loader uses.
#[derive(Debug)]
struct Header {
    dims: [usize; 3],
    element: Element,
    endian: Endian,
    compressed: bool,
    /// `CompressedDataSize`: the bytes of the zlib stream, as the header
    /// states them (only compared: the whole stream is read).
    compressed_size: Option<u64>,
    spacing: [f64; 3],
    /// Direction of index axis a: `direction[a]` (LPS, unit length).
    direction: [DVec3; 3],
    offset: DVec3,
    /// Bytes to skip in each data file; `None` for -1 (data at the end).
    header_size: Option<u64>,
    data: Data,
    /// Voxels each data file holds.
    per_file: usize,
}

/// Maps `ElementType` to how it is stored; wider types are refused by
/// name, as the NIfTI and NRRD loaders refuse theirs.
fn parse_element(v: &str) -> Result<Element, String> {
    Ok(match v {
        "MET_UCHAR" => Element::Stored(DType::U8),
        "MET_CHAR" => Element::I8,
        "MET_USHORT" => Element::Stored(DType::U16),
        "MET_SHORT" => Element::Stored(DType::I16),
        "MET_FLOAT" => Element::Stored(DType::F32),
        "MET_UINT" | "MET_INT" | "MET_LONG" | "MET_ULONG" | "MET_LONG_LONG" | "MET_ULONG_LONG" | "MET_DOUBLE" => {
            return Err(format!(
                "unsupported MetaImage ElementType {v}: ocray stores u8, u16, i16 or f32 \
                 (MET_UCHAR, MET_CHAR, MET_USHORT, MET_SHORT, MET_FLOAT)"
            ))
        }
        _ => return Err(format!("unknown MetaImage ElementType '{v}'")),
    })
}

fn parse_bool(key: &str, v: &str) -> Result<bool, String> {
    match v.to_ascii_lowercase().as_str() {
        "true" | "1" => Ok(true),
        "false" | "0" => Ok(false),
        _ => Err(format!("bad MetaImage '{key} = {v}' (expected True or False)")),
    }
}

fn numbers<T: std::str::FromStr>(key: &str, v: &str) -> Result<Vec<T>, String> {
    v.split_whitespace()
        .map(|s| s.parse::<T>().map_err(|_| format!("bad MetaImage '{key} = {v}' (expected numbers)")))
        .collect()
}

/// A value with exactly `n` numbers (`NDims` of them).
fn exactly<T: std::str::FromStr>(key: &str, v: &str, n: usize) -> Result<Vec<T>, String> {
    let vals = numbers::<T>(key, v)?;
    if vals.len() != n {
        return Err(format!("bad MetaImage '{key} = {v}' (expected {n} values)"));
    }
    Ok(vals)
}

/// The header's `Key = Value` pairs, in order.
type Fields = Vec<(String, String)>;

/// Reads the key = value lines up to and including `ElementDataFile`
/// (and, for `LIST`, the file names after it).
fn read_fields(r: &mut impl BufRead) -> Result<(Fields, Vec<String>), String> {
    let mut fields = Vec::new();
    let mut pos = 0u64;
    loop {
        let mut buf = Vec::new();
        let n = r
            .by_ref()
            .take(MAX_HEADER - pos.min(MAX_HEADER))
            .read_until(b'\n', &mut buf)
            .map_err(|e| format!("cannot read the header: {e}"))?;
        if n == 0 {
            return Err(if fields.is_empty() {
                "not a MetaImage header (empty)".into()
            } else {
                "MetaImage header without ElementDataFile".into()
            });
        }
        pos += n as u64;
        let line = String::from_utf8_lossy(&buf);
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let Some((k, v)) = line.split_once('=') else {
            // Binary data shown as text: control characters kept out of
            // the one-line message.
            let shown: String = line.chars().take(40).map(|c| if c.is_control() { '?' } else { c }).collect();
            return Err(format!("not a MetaImage header: line '{shown}' is not 'Key = Value'"));
        };
        let (k, v) = (k.trim().to_string(), v.trim().to_string());
        let last = k.eq_ignore_ascii_case("ElementDataFile");
        let list = last && v.split_whitespace().next().is_some_and(|w| w.eq_ignore_ascii_case("LIST"));
        fields.push((k, v));
        if list {
            // The rest of the header file is the list, one name a line.
            let mut names = Vec::new();
            for l in r.by_ref().take(MAX_HEADER).lines() {
                let l = l.map_err(|e| format!("cannot read the header's file list: {e}"))?;
                let t = l.trim();
                if !t.is_empty() {
                    names.push(t.to_string());
                }
            }
            return Ok((fields, names));
        }
        if last {
            return Ok((fields, Vec::new()));
        }
    }
}

/// Parses and checks the header.
fn parse_header(r: &mut impl BufRead) -> Result<Header, String> {
    let (fields, list) = read_fields(r)?;
    let get = |key: &str| fields.iter().find(|(k, _)| k.eq_ignore_ascii_case(key)).map(|(_, v)| v.as_str());
    let any = |keys: &[&'static str]| keys.iter().find_map(|k| get(k).map(|v| (*k, v)));
    if let Some(t) = get("ObjectType") {
        if !t.eq_ignore_ascii_case("Image") {
            return Err(format!("unsupported MetaImage ObjectType '{t}' (only Image)"));
        }
    }
    let ndims: usize = get("NDims")
        .ok_or("missing MetaImage field NDims")?
        .parse()
        .map_err(|_| format!("bad MetaImage NDims '{}'", get("NDims").unwrap_or_default()))?;
    let channels: usize = match get("ElementNumberOfChannels") {
        None => 1,
        Some(v) => v.parse().map_err(|_| format!("bad MetaImage ElementNumberOfChannels '{v}'"))?,
    };
    if channels != 1 {
        return Err(format!(
            "ElementNumberOfChannels {channels}: only single-channel (scalar) MetaImage volumes are supported"
        ));
    }
    if !(2..=16).contains(&ndims) {
        return Err(format!("unsupported MetaImage NDims {ndims} (2-D or 3-D images)"));
    }
    let sizes = exactly::<usize>("DimSize", get("DimSize").ok_or("missing MetaImage field DimSize")?, ndims)?;
    if ndims > 3 && sizes[3..].iter().any(|&s| s != 1) {
        return Err(format!("unsupported MetaImage DimSize {sizes:?}: NDims {ndims} with more than one volume"));
    }
    let pad3 = |v: &[f64], fill: f64| [v[0], v[1], v.get(2).copied().unwrap_or(fill)];
    let dims = [sizes[0], sizes[1], sizes.get(2).copied().unwrap_or(1)];
    let element = parse_element(get("ElementType").ok_or("missing MetaImage field ElementType")?)?;
    let endian = match any(&["ElementByteOrderMSB", "BinaryDataByteOrderMSB"]) {
        Some((k, v)) if parse_bool(k, v)? => Endian::Big,
        _ => Endian::Little,
    };
    if let Some(v) = get("BinaryData") {
        if !parse_bool("BinaryData", v)? {
            return Err("MetaImage BinaryData = False (ASCII voxels) is not supported".into());
        }
    }
    let compressed = match get("CompressedData") {
        Some(v) => parse_bool("CompressedData", v)?,
        None => false,
    };
    let compressed_size = match get("CompressedDataSize") {
        Some(v) => Some(v.parse::<u64>().map_err(|_| format!("bad MetaImage CompressedDataSize '{v}'"))?),
        None => None,
    };
    let spacing = match any(&["ElementSpacing", "ElementSize"]) {
        Some((k, v)) => pad3(&exactly::<f64>(k, v, ndims)?, 1.0),
        None => [1.0; 3],
    };
    let direction = match any(&["TransformMatrix", "Rotation", "Orientation"]) {
        Some((k, v)) => {
            // Row a of the row-major matrix is index axis a's direction
            // (how ITK's MetaImageIO writes its direction cosines).
            let m = exactly::<f64>(k, v, ndims * ndims)?;
            let row = |a: usize| {
                if a < ndims {
                    DVec3::from_array(pad3(&m[a * ndims..a * ndims + ndims.min(3)], 0.0))
                } else {
                    DVec3::Z
                }
            };
            [row(0), row(1), row(2)]
        }
        None => [DVec3::X, DVec3::Y, DVec3::Z],
    };
    let offset = match any(&["Offset", "Position", "Origin"]) {
        Some((k, v)) => DVec3::from_array(pad3(&exactly::<f64>(k, v, ndims)?, 0.0)),
        None => DVec3::ZERO,
    };
    let header_size = match get("HeaderSize") {
        None => Some(0),
        Some(v) => match v.parse::<i64>() {
            Ok(-1) => None,
            Ok(k) if k >= 0 => Some(k as u64),
            _ => return Err(format!("bad MetaImage HeaderSize '{v}' (expected -1 or a byte count)")),
        },
    };
    if header_size.is_none() && compressed {
        return Err("MetaImage HeaderSize = -1 with CompressedData = True is not supported".into());
    }
    let file = get("ElementDataFile").ok_or("MetaImage header without ElementDataFile")?;
    let words: Vec<&str> = file.split_whitespace().collect();
    let n = voxel_count(Path::new(""), dims).map_err(|e| e.message())?;
    // Files hold slices of `sub` dimensions: by default NDims-1 (one 2-D
    // slice each) for LIST and patterns.
    let sub_of = |w: Option<&&str>| -> Result<usize, String> {
        let s = match w {
            None => ndims - 1,
            Some(w) => w
                .trim_end_matches(['D', 'd'])
                .parse::<usize>()
                .ok()
                .filter(|s| (1..=ndims).contains(s))
                .ok_or_else(|| format!("bad MetaImage ElementDataFile '{file}': bad file dimension '{w}'"))?,
        };
        Ok(sizes[..s.min(3)].iter().product())
    };
    let (data, per_file) = match words.as_slice() {
        [w] if w.eq_ignore_ascii_case("LOCAL") => (Data::Local, n),
        [w, rest @ ..] if w.eq_ignore_ascii_case("LIST") => {
            let per = sub_of(rest.first())?;
            detached::check_count(&list, n / per).map_err(|m| format!("bad MetaImage LIST: {m}"))?;
            (Data::Files(list), per)
        }
        [pat, min, max, step, rest @ ..] if pat.contains('%') && rest.len() <= 1 => {
            let num = |s: &str| s.parse::<i64>().map_err(|_| format!("bad MetaImage ElementDataFile '{file}'"));
            let names = detached::expand_pattern(pat, num(min)?, num(max)?, num(step)?)?;
            let per = sub_of(rest.first())?;
            detached::check_count(&names, n / per).map_err(|m| format!("bad MetaImage ElementDataFile: {m}"))?;
            (Data::Files(names), per)
        }
        // One file; its name may hold spaces.
        _ if !file.is_empty() => (Data::Files(vec![file.to_string()]), n),
        _ => return Err("MetaImage ElementDataFile is empty".into()),
    };
    Ok(Header {
        dims,
        element,
        endian,
        compressed,
        compressed_size,
        spacing,
        direction,
        offset,
        header_size,
        data,
        per_file,
    })
}

impl Header {
    /// The type the voxels are read as.
    fn read_type(&self) -> DType {
        match self.element {
            Element::Stored(t) => t,
            Element::I8 => DType::U8,
        }
    }

    /// Index (i, j, k) to RAS+: the directions scaled by the spacing, from
    /// `Offset`, converted from LPS.
    fn transform(&self) -> Option<Transform> {
        let cols = [0, 1, 2].map(|a| self.direction[a] * self.spacing[a]);
        let t = Transform::from_lps_columns(cols, self.offset);
        t.is_valid().then_some(t)
    }
}

/// Reads one file's (or the local part's) `count` voxels from `r`, keeping
/// those `sel` selects: decompresses, then checks nothing follows them.
/// Also returns the bytes a zlib stream took (`None` for raw or gzip data).
fn read_part(r: impl BufRead, h: &Header, count: usize, sel: Select) -> Result<(Voxels, Option<u64>), String> {
    let dtype = h.read_type();
    let expected = byte_count(Path::new(""), count, dtype).map_err(|e| e.message())?;
    let decode = |mut r: &mut dyn Read, what: &str| -> Result<Voxels, String> {
        let io = |e: std::io::Error| format!("{what}{e}");
        let v = read_voxels(&mut r, dtype, count, h.endian, sel).map_err(|e| match e {
            StreamError::Io(e) => io(e),
            StreamError::Memory(m) => m,
            StreamError::Short(m) => format!("truncated: expected {expected} bytes of {dtype} voxel data, found {m}"),
        })?;
        let extra = count_rest(&mut r).map_err(io)?;
        if extra > 0 {
            return Err(format!("trailing data: {extra} bytes after the {expected} bytes of voxel data"));
        }
        Ok(v)
    };
    if h.compressed {
        let mut r = r;
        // MetaIO writes zlib streams; gzip ones (1f 8b) are read too.
        let gz = r.fill_buf().map_err(|e| format!("cannot read the data: {e}"))?.starts_with(&[0x1f, 0x8b]);
        if gz {
            Ok((decode(&mut MultiGzDecoder::new(r), "corrupt compressed data: ")?, None))
        } else {
            let mut z = ZlibDecoder::new(r);
            let v = decode(&mut z, "corrupt compressed data: ")?;
            Ok((v, Some(z.total_in())))
        }
    } else {
        Ok((decode(&mut { r }, "cannot read the data: ")?, None))
    }
}

/// Opens a detached data file and skips its `HeaderSize` bytes (for -1:
/// all but the voxels at its end).
fn open_data(path: &Path, h: &Header, count: usize) -> Result<BufReader<std::fs::File>, String> {
    let file = crate::input::open_regular(path).map_err(|e| format!("cannot read the data file: {e}"))?;
    let skip_bytes = match h.header_size {
        Some(k) => k,
        None => {
            let len = file.metadata().map_err(|e| format!("cannot read the data file: {e}"))?.len();
            let need = byte_count(path, count, h.read_type()).map_err(|e| e.message())?;
            len.checked_sub(need).ok_or_else(|| {
                format!("truncated: HeaderSize -1 needs {need} bytes of voxel data at the end, the file has {len}")
            })?
        }
    };
    let mut r = BufReader::new(file);
    if !skip(&mut r, skip_bytes).map_err(|e| format!("cannot read the data file: {e}"))? {
        return Err(format!("truncated: the file ends within its {skip_bytes}-byte HeaderSize"));
    }
    Ok(r)
}

/// The header of `path`, and the file standing just after it.
fn read_header(path: &Path) -> Result<(Header, BufReader<std::fs::File>), LoadError> {
    let file = crate::input::open_regular(path).map_err(|e| LoadError::io(path, "cannot read the file", e))?;
    let mut reader = BufReader::new(file);
    let h = parse_header(&mut reader).map_err(|m| LoadError::new(path, m))?;
    Ok((h, reader))
}

/// The lattice dims the header states.
pub(super) fn dims(path: &Path) -> Result<[usize; 3], LoadError> {
    read_header(path).map(|(h, _)| h.dims)
}

/// The files a load of `path` reads: the header and its
/// `ElementDataFile`s (every one it names, whichever planes are loaded).
pub(super) fn sources(path: &Path) -> Result<Vec<PathBuf>, LoadError> {
    let (h, _) = read_header(path)?;
    let mut files = vec![path.to_path_buf()];
    if let Data::Files(names) = &h.data {
        files.extend(names.iter().map(|n| detached::resolve(path, n)));
    }
    Ok(files)
}

/// Loads a MetaImage volume (`.mha` or `.mhd`); a `CompressedDataSize`
/// that disagrees with the zlib stream is a warning (VTK reads only that
/// many bytes and leaves zeros; the whole stream is read here).
pub(super) fn load(path: &Path, opts: &LoadOptions, warnings: &mut Vec<String>) -> Result<Volume, LoadError> {
    let (h, reader) = read_header(path)?;
    let (slab, sel) = slab_dims(path, h.dims, opts)?;
    // The bytes of the one zlib stream (a header's CompressedDataSize is
    // that stream's; several data files have one each).
    let mut took = None;
    let voxels = match &h.data {
        Data::Local => {
            // The reader stands just after the ElementDataFile line.
            let (v, t) = read_part(reader, &h, h.per_file, sel).map_err(|m| LoadError::new(path, m))?;
            took = t;
            v
        }
        Data::Files(names) => {
            let files: Vec<PathBuf> = names.iter().map(|n| detached::resolve(path, n)).collect();
            for f in &files {
                detached::check_external(path, f, opts)?;
            }
            detached::read_parts(&files, h.per_file, sel, |f, sel| {
                let (v, t) = read_part(open_data(f, &h, h.per_file)?, &h, h.per_file, sel)?;
                took = if files.len() == 1 { t } else { None };
                Ok(v)
            })
            .map_err(|m| LoadError::new(path, m))?
        }
    };
    if let (Some(said), Some(took)) = (h.compressed_size, took) {
        if said != took {
            warnings.push(format!(
                "{}: the header's CompressedDataSize is {said} bytes, the zlib stream {took}: read the whole stream",
                path.display()
            ));
        }
    }
    let voxels = match (h.element, voxels) {
        (Element::I8, Voxels::U8(v)) => Voxels::I16(v.into_iter().map(|b| b as i8 as i16).collect()),
        (_, v) => v,
    };
    // Unusable spacings become 1, as NRRD's and NIfTI's do.
    let spacing = h.spacing.map(|s| if s.is_finite() && s > 0.0 { s } else { 1.0 });
    Ok(with_transform(finish(path, slab, spacing, voxels, opts)?, h.transform(), opts))
}
