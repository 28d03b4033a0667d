//! NRRD (`NRRD000x`): attached (`.nrrd`) or detached (`.nhdr`, or `.nrrd`
//! with a `data file` field: one file, a `LIST`, or a `name%03d.raw min
//! max step [subdim]` pattern) headers; `raw`, `gzip`, `bzip2` and `ascii`
//! encodings; 3-D scalar volumes of u8, u16, i16 or f32; the
//! index-to-RAS+ transform from `space`, `space directions` and
//! `space origin`.

use super::detached;
use super::io::{
    byte_count, count_rest, finish, read_voxels, skip, slab_dims, voxel_count, with_transform, Endian, LoadError,
    LoadOptions, Select, StreamError,
};
use super::{DType, Transform, Volume, Voxels};
use bzip2::read::MultiBzDecoder;
use flate2::read::MultiGzDecoder;
use glam::DVec3;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

/// Header lines longer than this mean the file is not a text header (or the
/// blank line ending it is missing and data follows).
const MAX_LINE: u64 = 64 * 1024;

/// How the payload is stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Encoding {
    Raw,
    Gzip,
    Bzip2,
    Ascii,
}

/// The anatomical frames of `space` ocray maps to RAS+ (the axes' signs
/// against RAS+).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Space([f64; 3]);

/// Where the voxels are, as the header says.
#[derive(Debug, Clone, PartialEq)]
enum DataFile {
    /// One file.
    One(String),
    /// Several, each holding a `subdim`-dimensional part (`None`: the
    /// default, dimension - 1).
    Many(Vec<String>, Option<usize>),
    /// `LIST [subdim]`: the names follow in the header.
    List(Option<usize>),
}

/// The header fields this loader uses.
#[derive(Debug, Default)]
struct Header {
    dtype: Option<DType>,
    dimension: Option<usize>,
    /// As written; checked against `dimension` once the header is read.
    sizes: Option<Vec<usize>>,
    endian: Option<Endian>,
    encoding: Option<Encoding>,
    spacing: Option<[f64; 3]>,
    space: Option<Space>,
    /// `space directions`: the index axes in space coordinates.
    directions: Option<[DVec3; 3]>,
    origin: Option<DVec3>,
    data_file: Option<DataFile>,
    byte_skip: u64,
    line_skip: u64,
    /// Byte offset just after the header's blank line (attached data).
    data_start: u64,
}

/// Parses the `type` field.
fn parse_type(v: &str) -> Result<DType, String> {
    let norm = v.split_whitespace().collect::<Vec<_>>().join(" ").to_ascii_lowercase();
    match norm.as_str() {
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => Ok(DType::U8),
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => Ok(DType::U16),
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => Ok(DType::I16),
        "float" => Ok(DType::F32),
        _ => Err(format!("unsupported NRRD type '{v}' (supported: uchar, ushort, short, float)")),
    }
}

fn parse_encoding(v: &str) -> Result<Encoding, String> {
    match v.to_ascii_lowercase().as_str() {
        "raw" => Ok(Encoding::Raw),
        "gzip" | "gz" => Ok(Encoding::Gzip),
        "bzip2" | "bz2" => Ok(Encoding::Bzip2),
        "ascii" | "text" | "txt" => Ok(Encoding::Ascii),
        _ => Err(format!("unsupported NRRD encoding '{v}' (supported: raw, gzip, bzip2, ascii)")),
    }
}

fn parse_endian(v: &str) -> Result<Endian, String> {
    match v.to_ascii_lowercase().as_str() {
        "little" => Ok(Endian::Little),
        "big" => Ok(Endian::Big),
        _ => Err(format!("bad NRRD endian '{v}' (expected little or big)")),
    }
}

/// Parses exactly three whitespace-separated values of one field.
fn three<T: std::str::FromStr>(field: &str, v: &str) -> Result<[T; 3], String> {
    let parts: Vec<&str> = v.split_whitespace().collect();
    let bad = || format!("bad NRRD '{field}: {v}' (expected 3 values for a 3-D volume)");
    if parts.len() != 3 {
        return Err(bad());
    }
    let mut vals = parts.into_iter().map(|p| p.parse::<T>().map_err(|_| bad()));
    Ok([vals.next().ok_or_else(bad)??, vals.next().ok_or_else(bad)??, vals.next().ok_or_else(bad)??])
}

/// A spacing the volume can use: unknown (`nan`) or unusable ones become 1.
fn usable(s: f64) -> f64 {
    if s.is_finite() && s > 0.0 {
        s
    } else {
        1.0
    }
}

/// One `(a,b,c)` vector of three components.
fn parse_vector(field: &str, v: &str, text: &str) -> Result<DVec3, String> {
    let bad = || format!("bad NRRD '{field}: {v}' (expected vectors like (1,0,0) of 3 components)");
    let inner = text.trim().strip_prefix('(').and_then(|t| t.strip_suffix(')')).ok_or_else(bad)?;
    let comps = inner.split(',').map(|c| c.trim().parse::<f64>().map_err(|_| bad())).collect::<Result<Vec<_>, _>>()?;
    match comps.as_slice() {
        [a, b, c] => Ok(DVec3::new(*a, *b, *c)),
        _ => Err(bad()),
    }
}

/// `space directions: (a,b,c) (d,e,f) (g,h,i)`: the index axes' steps.
fn parse_directions(v: &str) -> Result<[DVec3; 3], String> {
    let vectors: Vec<String> = v.split(')').map(str::trim).filter(|s| !s.is_empty()).map(|s| format!("{s})")).collect();
    match vectors.as_slice() {
        [a, b, c] => Ok([
            parse_vector("space directions", v, a)?,
            parse_vector("space directions", v, b)?,
            parse_vector("space directions", v, c)?,
        ]),
        _ => Err(format!("bad NRRD 'space directions: {v}' (expected three vectors like (1,0,0))")),
    }
}

/// `space`: the anatomical frames; other spaces (`3D-right-handed`, ...)
/// state no place in the patient.
fn parse_space(v: &str) -> Option<Space> {
    match v.to_ascii_lowercase().as_str() {
        "right-anterior-superior" | "ras" | "scanner-xyz" => Some(Space([1.0, 1.0, 1.0])),
        "left-anterior-superior" | "las" => Some(Space([-1.0, 1.0, 1.0])),
        "left-posterior-superior" | "lps" => Some(Space([-1.0, -1.0, 1.0])),
        _ => None,
    }
}

/// The optional `subdim` after a multi-file form.
fn parse_subdim(v: &str, w: Option<&str>) -> Result<Option<usize>, String> {
    w.map(|w| w.parse::<usize>().ok().filter(|&d| (1..=3).contains(&d)))
        .map(|d| d.ok_or_else(|| format!("bad NRRD 'data file: {v}' (subdim must be 1 to 3)")))
        .transpose()
}

/// `data file`: one name, `LIST [subdim]`, or `pattern min max step
/// [subdim]`.
fn parse_data_file(v: &str) -> Result<DataFile, String> {
    let words: Vec<&str> = v.split_whitespace().collect();
    match words.as_slice() {
        ["LIST", rest @ ..] if rest.len() <= 1 => Ok(DataFile::List(parse_subdim(v, rest.first().copied())?)),
        [pat, min, max, step, rest @ ..] if pat.contains('%') && rest.len() <= 1 => {
            let num = |s: &str| s.parse::<i64>().map_err(|_| format!("bad NRRD 'data file: {v}'"));
            let names = detached::expand_pattern(pat, num(min)?, num(max)?, num(step)?)?;
            Ok(DataFile::Many(names, parse_subdim(v, rest.first().copied())?))
        }
        _ if v.contains('%') || v.starts_with("LIST") => Err(format!("bad NRRD 'data file: {v}'")),
        _ => Ok(DataFile::One(v.to_string())),
    }
}

/// A non-negative integer field.
fn parse_skip(field: &str, v: &str) -> Result<u64, String> {
    match v.trim().parse::<i64>() {
        Ok(k) if k >= 0 => Ok(k as u64),
        Ok(k) => Err(format!("unsupported NRRD '{field}: {k}' (must be >= 0)")),
        Err(_) => Err(format!("bad NRRD '{field}: {v}' (expected an integer)")),
    }
}

impl Header {
    /// Applies one `field: value` line; unknown fields are ignored (NRRD
    /// has many that do not affect the voxels, e.g. `kinds`).
    fn set(&mut self, field: &str, v: &str) -> Result<(), String> {
        match field.to_ascii_lowercase().as_str() {
            "type" => self.dtype = Some(parse_type(v)?),
            "dimension" => {
                self.dimension = Some(v.parse().map_err(|_| format!("bad NRRD 'dimension: {v}'"))?);
            }
            "sizes" => {
                let parsed = v.split_whitespace().map(str::parse).collect::<Result<Vec<usize>, _>>();
                self.sizes = Some(parsed.map_err(|_| format!("bad NRRD 'sizes: {v}' (expected integers)"))?);
            }
            "endian" => self.endian = Some(parse_endian(v)?),
            "encoding" => self.encoding = Some(parse_encoding(v)?),
            "spacings" => self.spacing = Some(three::<f64>("spacings", v)?.map(usable)),
            "space" => self.space = parse_space(v),
            "space directions" => self.directions = Some(parse_directions(v)?),
            "space origin" => self.origin = Some(parse_vector("space origin", v, v)?),
            "datafile" | "data file" => self.data_file = Some(parse_data_file(v)?),
            "byte skip" | "byteskip" => self.byte_skip = parse_skip("byte skip", v)?,
            "line skip" | "lineskip" => self.line_skip = parse_skip("line skip", v)?,
            _ => {}
        }
        Ok(())
    }
}

/// Reads one header line (without the line ending); `None` at end of file.
fn read_line(r: &mut impl BufRead, pos: &mut u64) -> Result<Option<String>, String> {
    let mut buf = Vec::new();
    let n =
        r.by_ref().take(MAX_LINE).read_until(b'\n', &mut buf).map_err(|e| format!("cannot read the header: {e}"))?;
    if n == 0 {
        return Ok(None);
    }
    if buf.last() != Some(&b'\n') && n as u64 == MAX_LINE {
        return Err("NRRD header line too long (missing blank line before the data?)".into());
    }
    *pos += n as u64;
    let line = String::from_utf8_lossy(&buf);
    Ok(Some(line.trim_end_matches(['\n', '\r']).to_string()))
}

/// Parses the header: magic line, fields and comments up to the blank line
/// (or the end of a detached header).
fn parse_header(r: &mut impl BufRead) -> Result<Header, String> {
    let mut pos = 0;
    let magic = read_line(r, &mut pos)?.unwrap_or_default();
    let version = magic.strip_prefix("NRRD000").filter(|v| v.len() == 1 && v.chars().all(|c| c.is_ascii_digit()));
    if version.is_none() {
        let shown: String = magic.chars().take(16).collect();
        return Err(format!("not a NRRD file: first line is '{shown}', expected NRRD000x"));
    }
    let mut h = Header::default();
    while let Some(line) = read_line(r, &mut pos)? {
        if line.is_empty() {
            break;
        }
        if line.starts_with('#') {
            continue;
        }
        if let Some((field, value)) = line.split_once(": ") {
            h.set(field.trim(), value.trim())?;
            if let Some(DataFile::List(sub)) = h.data_file {
                // The rest of the header names the files, one a line.
                let mut names = Vec::new();
                while let Some(l) = read_line(r, &mut pos)? {
                    if l.trim().is_empty() {
                        break;
                    }
                    names.push(l.trim().to_string());
                }
                h.data_file = Some(DataFile::Many(names, sub));
                break;
            }
        } else if !line.contains(":=") {
            // `key:=value` lines are free-form key/value pairs; anything else
            // without ": " is malformed.
            return Err(format!("bad NRRD header line '{line}'"));
        }
    }
    h.data_start = pos;
    Ok(h)
}

/// The checked essentials of a header.
struct Layout {
    dims: [usize; 3],
    dtype: DType,
    endian: Endian,
    encoding: Encoding,
}

fn layout(h: &Header) -> Result<Layout, String> {
    let dtype = h.dtype.ok_or("missing required NRRD field 'type'")?;
    match h.dimension {
        None => return Err("missing required NRRD field 'dimension'".into()),
        Some(3) => {}
        Some(d) => return Err(format!("unsupported NRRD dimension {d} (only 3-D volumes)")),
    }
    let dims = match h.sizes.as_deref() {
        None => return Err("missing required NRRD field 'sizes'".into()),
        Some(&[x, y, z]) => [x, y, z],
        Some(other) => return Err(format!("bad NRRD 'sizes' {other:?} (expected 3 values for a 3-D volume)")),
    };
    let encoding = h.encoding.ok_or("missing required NRRD field 'encoding'")?;
    // NRRD requires `endian` only where the byte order matters.
    let endian = match (h.endian, dtype.size()) {
        (Some(e), _) => e,
        (None, 1) => Endian::Little,
        (None, _) if encoding == Encoding::Ascii => Endian::Little,
        (None, s) => return Err(format!("missing NRRD field 'endian' (required for the {s}-byte type {dtype})")),
    };
    Ok(Layout { dims, dtype, endian, encoding })
}

/// Where the payload lives: the header file itself (`None`) or detached
/// files (resolved against the header's folder), each holding the given
/// number of voxels.
fn data_files(header_path: &Path, h: &Header, l: &Layout) -> Result<Option<(Vec<PathBuf>, usize)>, String> {
    let n = voxel_count(Path::new(""), l.dims).map_err(|e| e.message())?;
    let resolve = |names: &[String]| names.iter().map(|n| detached::resolve(header_path, n)).collect::<Vec<_>>();
    match &h.data_file {
        None => Ok(None),
        Some(DataFile::One(name)) => Ok(Some((resolve(std::slice::from_ref(name)), n))),
        Some(DataFile::Many(names, sub)) => {
            // Each file holds the first `subdim` axes (default: a slice).
            let sub = sub.unwrap_or(2);
            let per: usize = l.dims[..sub].iter().product();
            detached::check_count(names, n / per).map_err(|m| format!("bad NRRD data file list: {m}"))?;
            Ok(Some((resolve(names), per)))
        }
        // parse_header turns a LIST into its names.
        Some(DataFile::List(_)) => Err("NRRD data file LIST without names".into()),
    }
}

/// Skips `line skip` lines of the data file.
fn skip_lines(r: &mut impl BufRead, lines: u64) -> Result<(), String> {
    for i in 0..lines {
        // Bounded, so data without newlines is an error, not a buffer that
        // grows until the allocation aborts.
        let mut sink = Vec::new();
        let n =
            r.by_ref().take(MAX_LINE).read_until(b'\n', &mut sink).map_err(|e| format!("cannot read the data: {e}"))?;
        if n == 0 {
            return Err(format!("truncated: data ended after {i} of {lines} skipped lines"));
        }
        if sink.last() != Some(&b'\n') {
            return Err(format!("line skip: skipped line {} is longer than {} KiB", i + 1, MAX_LINE >> 10));
        }
    }
    Ok(())
}

/// Most bytes one ASCII value may take (digits, sign, exponent, spaces).
const ASCII_BYTES_PER_VALUE: u64 = 64;

/// Parses `n` whitespace- (or comma-) separated values of `dtype`, keeping
/// those `sel` selects; integer types take integers in their range only.
/// The text is read whole first, slab or not.
fn read_ascii(r: &mut impl Read, dtype: DType, n: usize, sel: Select) -> Result<Voxels, String> {
    let limit = (n as u64).saturating_mul(ASCII_BYTES_PER_VALUE).saturating_add(MAX_LINE);
    crate::input::check_memory(limit.min((n as u64).saturating_mul(16)), "the ASCII voxel data")?;
    let mut text = String::new();
    r.take(limit).read_to_string(&mut text).map_err(|e| format!("cannot read the ASCII data: {e}"))?;
    let mut tokens = text.split(|c: char| c.is_ascii_whitespace() || c == ',').filter(|t| !t.is_empty());
    let mut next = |i: usize| -> Result<&str, String> {
        tokens.next().ok_or_else(|| format!("truncated: expected {n} ASCII values, found {i}"))
    };
    fn int<T: TryFrom<i64>>(t: &str, i: usize, dtype: DType) -> Result<T, String> {
        t.parse::<i64>()
            .ok()
            .and_then(|v| T::try_from(v).ok())
            .ok_or_else(|| format!("ASCII value {} '{t}' is not a {dtype} integer", i + 1))
    }
    let voxels = match dtype {
        DType::U8 => Voxels::U8(pick(n, sel, |i| int(next(i)?, i, dtype))?),
        DType::U16 => Voxels::U16(pick(n, sel, |i| int(next(i)?, i, dtype))?),
        DType::I16 => Voxels::I16(pick(n, sel, |i| int(next(i)?, i, dtype))?),
        DType::F32 => Voxels::F32(pick(n, sel, |i| {
            let t = next(i)?;
            t.parse::<f32>().map_err(|_| format!("ASCII value {} '{t}' is not a number", i + 1))
        })?),
    };
    if tokens.next().is_some() {
        return Err(format!("trailing data: more than the {n} ASCII values the sizes need"));
    }
    Ok(voxels)
}

/// Parses values `0..n` in order (every one, so a bad value anywhere is
/// an error), keeping those `sel` selects.
fn pick<T>(n: usize, sel: Select, mut parse: impl FnMut(usize) -> Result<T, String>) -> Result<Vec<T>, String> {
    let mut out = Vec::with_capacity(sel.count(n));
    for i in 0..n {
        let v = parse(i)?;
        if sel.keeps(i) {
            out.push(v);
        }
    }
    Ok(out)
}

/// Reads `n` voxels from `r` (positioned at the data, decoded), keeping
/// those `sel` selects: `byte skip`, the voxels, and a check that nothing
/// follows them.
fn read_payload(r: &mut impl Read, h: &Header, l: &Layout, n: usize, gz: bool, sel: Select) -> Result<Voxels, String> {
    let expected = byte_count(Path::new(""), n, l.dtype).map_err(|e| e.message())?;
    let io = |e: std::io::Error| {
        if gz {
            format!("corrupt {} data: {e}", if l.encoding == Encoding::Bzip2 { "bzip2" } else { "gzip" })
        } else {
            format!("cannot read the data: {e}")
        }
    };
    if !skip(r, h.byte_skip).map_err(io)? {
        return Err(format!("truncated: data ended within the {}-byte 'byte skip'", h.byte_skip));
    }
    if l.encoding == Encoding::Ascii {
        return read_ascii(r, l.dtype, n, sel);
    }
    let voxels = read_voxels(r, l.dtype, n, l.endian, sel).map_err(|e| match e {
        StreamError::Io(e) => io(e),
        StreamError::Memory(m) => m,
        StreamError::Short(m) => {
            let [x, y, z] = l.dims;
            if n == x * y * z {
                format!("truncated: expected {expected} bytes of {x}x{y}x{z} {} voxel data, found {m}", l.dtype)
            } else {
                format!("truncated: expected {expected} bytes of {} voxel data, found {m}", l.dtype)
            }
        }
    })?;
    let extra = count_rest(r).map_err(io)?;
    if extra > 0 {
        return Err(format!("trailing data: {extra} bytes after the {expected} bytes of voxel data"));
    }
    Ok(voxels)
}

/// Reads one data file (or the attached data, `skip_to` bytes into the
/// header file): `line skip`, the encoding, the payload of `n` voxels
/// (those `sel` selects kept).
fn read_file(file: &Path, skip_to: u64, h: &Header, l: &Layout, n: usize, sel: Select) -> Result<Voxels, String> {
    let mut r =
        BufReader::new(crate::input::open_regular(file).map_err(|e| format!("cannot read the data file: {e}"))?);
    skip(&mut r, skip_to).map_err(|e| format!("cannot read the data: {e}"))?;
    skip_lines(&mut r, h.line_skip)?;
    match l.encoding {
        Encoding::Raw | Encoding::Ascii => read_payload(&mut r, h, l, n, false, sel),
        Encoding::Gzip => read_payload(&mut MultiGzDecoder::new(r), h, l, n, true, sel),
        Encoding::Bzip2 => read_payload(&mut MultiBzDecoder::new(r), h, l, n, true, sel),
    }
}

/// Opens the payload (attached or detached), and decodes the voxels `sel`
/// selects.
fn read_data(path: &Path, h: &Header, l: &Layout, opts: &LoadOptions, sel: Select) -> Result<Voxels, LoadError> {
    match data_files(path, h, l).map_err(|m| LoadError::new(path, m))? {
        None => {
            let n = voxel_count(path, l.dims)?;
            read_file(path, h.data_start, h, l, n, sel).map_err(|m| LoadError::new(path, m))
        }
        Some((files, per)) => {
            for f in &files {
                detached::check_external(path, f, opts)?;
            }
            // Errors name the header (what the user gave) and the data
            // file the problem is in.
            detached::read_parts(&files, per, sel, |f, sel| read_file(f, 0, h, l, per, sel))
                .map_err(|m| LoadError::new(path, m))
        }
    }
}

/// The index-to-RAS+ transform: `space directions` and `space origin` in
/// an anatomical `space`; `None` without one.
fn transform(h: &Header) -> Option<Transform> {
    let (Space(sign), dirs) = (h.space?, h.directions?);
    let s = DVec3::from_array(sign);
    let t = Transform::from_columns(dirs.map(|d| d * s), h.origin.unwrap_or(DVec3::ZERO) * s);
    t.is_valid().then_some(t)
}

/// The header of `path` and the layout it gives (nothing of the data read).
fn read_layout(path: &Path) -> Result<(Header, Layout), LoadError> {
    let file = crate::input::open_regular(path).map_err(|e| LoadError::io(path, "cannot read the file", e))?;
    let header = parse_header(&mut BufReader::new(file)).map_err(|m| LoadError::new(path, m))?;
    let layout = layout(&header).map_err(|m| LoadError::new(path, m))?;
    Ok((header, layout))
}

/// The lattice dims the header states.
pub(super) fn dims(path: &Path) -> Result<[usize; 3], LoadError> {
    read_layout(path).map(|(_, l)| l.dims)
}

/// The files a load of `path` reads: the header and its detached data
/// files (every one the header names, whichever planes are loaded).
pub(super) fn sources(path: &Path) -> Result<Vec<PathBuf>, LoadError> {
    let (header, layout) = read_layout(path)?;
    let data = data_files(path, &header, &layout).map_err(|m| LoadError::new(path, m))?;
    Ok(std::iter::once(path.to_path_buf()).chain(data.into_iter().flat_map(|(files, _)| files)).collect())
}

/// Loads a NRRD volume; spacing from `spacings` or the lengths of the
/// `space directions` vectors (1 where absent).
pub(super) fn load(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let (header, layout) = read_layout(path)?;
    let (slab, sel) = slab_dims(path, layout.dims, opts)?;
    let voxels = read_data(path, &header, &layout, opts, sel)?;
    let spacing =
        header.spacing.or_else(|| header.directions.map(|d| d.map(|v| usable(v.length())))).unwrap_or([1.0; 3]);
    Ok(with_transform(finish(path, slab, spacing, voxels, opts)?, transform(&header), opts))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_give_norms() {
        let s = parse_directions("(2,0,0) (0,3,4) (0,0,1.5)").unwrap_or_default().map(|v| v.length());
        assert_eq!(s, [2.0, 5.0, 1.5]);
        assert!(parse_directions("none (1,0,0) (0,1,0)").is_err());
    }

    #[test]
    fn header_fields() {
        let text = b"NRRD0004\n# c\ntype: unsigned short\ndimension: 3\nsizes: 2 3 4\nendian: big\nencoding: gz\nspacings: 1 nan 2\nkey:=v\n\nDATA";
        let h = parse_header(&mut &text[..]).unwrap_or_default();
        assert_eq!(h.dtype, Some(DType::U16));
        assert_eq!(h.sizes, Some(vec![2, 3, 4]));
        assert_eq!(h.endian, Some(Endian::Big));
        assert_eq!(h.encoding, Some(Encoding::Gzip));
        assert_eq!(h.spacing, Some([1.0, 1.0, 2.0]));
        assert_eq!(h.data_start, text.len() as u64 - 4);
        assert!(parse_type("double").is_err());
        assert!(parse_encoding("ascii").is_ok());
        assert!(parse_encoding("hex").is_err());
    }
}
