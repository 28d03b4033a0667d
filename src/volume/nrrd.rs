//! NRRD (`NRRD000x`): attached (`.nrrd`) or detached (`.nhdr`, or `.nrrd`
//! with a `data file` field) headers; `raw` and `gzip` encodings; 3-D
//! scalar volumes of u8, u16, i16 or f32.

use super::io::{
    byte_count, count_rest, finish, read_voxels, skip, voxel_count, Endian, LoadError, LoadOptions, StreamError,
};
use super::{DType, Volume};
use flate2::read::MultiGzDecoder;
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
    data_file: Option<String>,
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
        _ => Err(format!("unsupported NRRD encoding '{v}' (supported: raw, gzip)")),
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

/// `space directions: (a,b,c) (d,e,f) (g,h,i)`: each axis's spacing is the
/// length of its direction vector.
fn parse_directions(v: &str) -> Result<[f64; 3], String> {
    let bad = || format!("bad NRRD 'space directions: {v}' (expected three vectors like (1,0,0))");
    let vectors: Vec<&str> = v.split(')').map(str::trim).filter(|s| !s.is_empty()).collect();
    if vectors.len() != 3 {
        return Err(bad());
    }
    let mut out = [1.0; 3];
    for (o, vec) in out.iter_mut().zip(vectors) {
        let inner = vec.strip_prefix('(').ok_or_else(bad)?;
        let comps =
            inner.split(',').map(|c| c.trim().parse::<f64>().map_err(|_| bad())).collect::<Result<Vec<_>, _>>()?;
        if comps.is_empty() {
            return Err(bad());
        }
        *o = usable(comps.iter().map(|c| c * c).sum::<f64>().sqrt());
    }
    Ok(out)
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
    /// has many that do not affect the voxels, e.g. `kinds`, `space origin`).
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
            // `spacings` is the explicit field; directions only fill a gap.
            "space directions" if self.spacing.is_none() => self.spacing = Some(parse_directions(v)?),
            "datafile" | "data file" => self.data_file = Some(v.to_string()),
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
        (None, s) => return Err(format!("missing NRRD field 'endian' (required for the {s}-byte type {dtype})")),
    };
    Ok(Layout { dims, dtype, endian, encoding })
}

/// Where the payload lives: the header file itself or a detached file
/// (relative to the header's folder).
fn data_path(header_path: &Path, h: &Header) -> Result<Option<PathBuf>, String> {
    let Some(name) = &h.data_file else {
        return Ok(None);
    };
    if name.starts_with("LIST") || name.split_whitespace().count() > 1 {
        return Err(format!("unsupported NRRD data file '{name}' (only a single file)"));
    }
    let p = Path::new(name);
    let dir = header_path.parent().unwrap_or(Path::new(""));
    Ok(Some(if p.is_absolute() { p.to_path_buf() } else { dir.join(p) }))
}

/// True when `data` (resolved, links followed) lies in the folder of
/// `header` or below it.
fn inside_folder_of(header: &Path, data: &Path) -> bool {
    let dir = header.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    match (dir.canonicalize(), data.canonicalize()) {
        (Ok(d), Ok(f)) => f.starts_with(d),
        // A missing data file is reported when it is opened.
        (Ok(_), Err(_)) => true,
        _ => false,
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

/// Reads the payload from `r` (positioned at the data): `byte skip`, the
/// voxels, and a check that nothing follows them.
fn read_payload(r: &mut impl Read, h: &Header, l: &Layout, gz: bool) -> Result<super::Voxels, String> {
    let n = voxel_count(Path::new(""), l.dims).map_err(|e| e.message())?;
    let expected = byte_count(Path::new(""), n, l.dtype).map_err(|e| e.message())?;
    let io = |e: std::io::Error| {
        if gz {
            format!("corrupt gzip data: {e}")
        } else {
            format!("cannot read the data: {e}")
        }
    };
    if !skip(r, h.byte_skip).map_err(io)? {
        return Err(format!("truncated: data ended within the {}-byte 'byte skip'", h.byte_skip));
    }
    let voxels = read_voxels(r, l.dtype, n, l.endian).map_err(|e| match e {
        StreamError::Io(e) => io(e),
        StreamError::Memory(m) => m,
        StreamError::Short(m) => {
            let [x, y, z] = l.dims;
            format!("truncated: expected {expected} bytes of {x}x{y}x{z} {} voxel data, found {m}", l.dtype)
        }
    })?;
    let extra = count_rest(r).map_err(io)?;
    if extra > 0 {
        return Err(format!("trailing data: {extra} bytes after the {expected} bytes of voxel data"));
    }
    Ok(voxels)
}

/// Opens the payload (attached or detached), applies `line skip` and the
/// encoding, and decodes it.
fn read_data(path: &Path, h: &Header, l: &Layout, opts: &LoadOptions) -> Result<super::Voxels, LoadError> {
    let detached = data_path(path, h).map_err(|m| LoadError::new(path, m))?;
    if let Some(d) = &detached {
        if !opts.allow_external_data && !inside_folder_of(path, d) {
            return Err(LoadError::new(
                path,
                format!(
                    "data file {} lies outside the header's folder; --allow-external-data reads it anyway",
                    d.display()
                ),
            ));
        }
    }
    let data_file = detached.as_deref().unwrap_or(path);
    // Errors name the header (what the user gave) and, for a detached
    // header, the data file the problem is in.
    let err = |m: String| match &detached {
        Some(d) => LoadError::new(path, format!("data file {}: {m}", d.display())),
        None => LoadError::new(path, m),
    };
    let mut file = BufReader::new(
        crate::input::open_regular(data_file).map_err(|e| err(format!("cannot read the data file: {e}")))?,
    );
    if detached.is_none() {
        skip(&mut file, h.data_start).map_err(|e| err(format!("cannot read the data: {e}")))?;
    }
    skip_lines(&mut file, h.line_skip).map_err(err)?;
    match l.encoding {
        Encoding::Raw => read_payload(&mut file, h, l, false),
        Encoding::Gzip => read_payload(&mut MultiGzDecoder::new(file), h, l, true),
    }
    .map_err(err)
}

/// Loads a NRRD volume; spacing from `spacings` or the lengths of the
/// `space directions` vectors (1 where absent).
pub(super) fn load(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let file = crate::input::open_regular(path).map_err(|e| LoadError::io(path, "cannot read the file", e))?;
    let header = parse_header(&mut BufReader::new(file)).map_err(|m| LoadError::new(path, m))?;
    let layout = layout(&header).map_err(|m| LoadError::new(path, m))?;
    let voxels = read_data(path, &header, &layout, opts)?;
    finish(path, layout.dims, header.spacing.unwrap_or([1.0; 3]), voxels, opts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_give_norms() {
        let s = parse_directions("(2,0,0) (0,3,4) (0,0,1.5)").unwrap_or_default();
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
        assert!(parse_encoding("ascii").is_err());
    }
}
