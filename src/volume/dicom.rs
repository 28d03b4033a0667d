//! DICOM: a folder holding one series of single-frame slices, or one file
//! (one slice). Uncompressed little-endian transfer syntaxes only (Explicit
//! and Implicit VR); the parser is hand-written and bounds-checked, so a
//! truncated or corrupt file gives an error naming it, never a panic.

use super::io::{finish, with_transform, LoadError, LoadOptions};
use super::{Scaling, Transform, Volume, Voxels};
use glam::DVec3;
use std::path::{Path, PathBuf};

const EXPLICIT_LE: &str = "1.2.840.10008.1.2.1";
const IMPLICIT_LE: &str = "1.2.840.10008.1.2";
const UNDEFINED: u32 = 0xFFFF_FFFF;
/// Deepest sequence nesting accepted (bounds the recursion on corrupt input).
const MAX_DEPTH: usize = 64;

/// One parsed slice: the header fields ocray needs and its pixel bytes.
struct Slice {
    path: PathBuf,
    rows: usize,
    cols: usize,
    bits: u16,
    signed: bool,
    /// The header fields as read (spacing, position, order, rescale, series).
    meta: Fields,
    pixels: Vec<u8>,
}

/// Loads every DICOM file (`DICM` at byte 128) in `dir` as one series,
/// slices ordered by InstanceNumber (ties by file name).
pub(super) fn load_series(dir: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let entries = std::fs::read_dir(dir).map_err(|e| LoadError::io(dir, "cannot read the folder", e))?;
    let mut files = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| LoadError::io(dir, "cannot read the folder", e))?;
        let path = entry.path();
        if path.is_file() && has_magic(&path) {
            files.push(path);
        }
    }
    if files.is_empty() {
        return Err(LoadError::new(dir, "is a folder with no DICOM files (none has 'DICM' at byte 128)"));
    }
    files.sort();
    let mut slices = files.iter().map(|f| parse_file(f)).collect::<Result<Vec<_>, _>>()?;
    slices.sort_by(|a, b| {
        a.meta.instance.cmp(&b.meta.instance).then_with(|| a.path.file_name().cmp(&b.path.file_name()))
    });
    assemble(dir, slices, opts)
}

/// Loads one DICOM file as a volume one slice deep.
pub(super) fn load_file(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let slice = parse_file(path)?;
    assemble(path, vec![slice], opts)
}

/// True when `path` has the `DICM` tag at byte 128.
fn has_magic(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 132];
    std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut head)).is_ok() && &head[128..] == b"DICM"
}

/// Stacks the (sorted) slices into a volume; `path` names it in errors.
fn assemble(path: &Path, slices: Vec<Slice>, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let first = &slices[0];
    for s in &slices[1..] {
        let what = if (s.rows, s.cols) != (first.rows, first.cols) {
            Some(format!(
                "is {}x{} (columns x rows), but {} is {}x{}",
                s.cols,
                s.rows,
                name(&first.path),
                first.cols,
                first.rows
            ))
        } else if (s.bits, s.signed) != (first.bits, first.signed) {
            Some(format!(
                "has BitsAllocated {} PixelRepresentation {}, but {} has {} {}",
                s.bits,
                s.signed as u8,
                name(&first.path),
                first.bits,
                first.signed as u8
            ))
        } else if s.meta.series.is_some() && first.meta.series.is_some() && s.meta.series != first.meta.series {
            Some(format!("belongs to another series than {} (SeriesInstanceUID differs)", name(&first.path)))
        } else if (s.meta.slope, s.meta.inter) != (first.meta.slope, first.meta.inter) {
            Some(format!("has another RescaleSlope/RescaleIntercept than {} (not supported)", name(&first.path)))
        } else {
            None
        };
        if let Some(msg) = what {
            return Err(LoadError::new(&s.path, msg));
        }
    }
    let (x, y, z) = (first.cols, first.rows, slices.len());
    let positive = |v: Option<f64>| v.filter(|s| s.is_finite() && *s > 0.0);
    let [row_sp, col_sp] = first.meta.pixel_spacing.unwrap_or([1.0, 1.0]);
    let sx = positive(Some(col_sp)).unwrap_or(1.0);
    let sy = positive(Some(row_sp)).unwrap_or(1.0);
    let from_positions = if z >= 2 {
        slices.iter().map(|s| s.meta.position).collect::<Option<Vec<_>>>().and_then(|p| {
            let total: f64 =
                p.windows(2).map(|w| (0..3).map(|i| (w[1][i] - w[0][i]).powi(2)).sum::<f64>().sqrt()).sum();
            positive(Some(total / (z - 1) as f64))
        })
    } else {
        None
    };
    let sz = from_positions.or(positive(first.meta.between)).or(positive(first.meta.thickness)).unwrap_or(1.0);
    let (slope, inter) = (first.meta.slope.unwrap_or(1.0), first.meta.inter.unwrap_or(0.0));
    let per_slice = x * y;
    let voxels = match (first.bits, first.signed) {
        (8, false) => Voxels::U8(slices.iter().flat_map(|s| s.pixels[..per_slice].iter().copied()).collect()),
        (16, false) => Voxels::U16(
            slices
                .iter()
                .flat_map(|s| s.pixels[..per_slice * 2].chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]])))
                .collect(),
        ),
        (16, true) => Voxels::I16(
            slices
                .iter()
                .flat_map(|s| s.pixels[..per_slice * 2].chunks_exact(2).map(|c| i16::from_le_bytes([c[0], c[1]])))
                .collect(),
        ),
        // parse_file admits only the three cases above.
        (bits, signed) => {
            return Err(LoadError::new(&first.path, format!("BitsAllocated {bits} signed {signed} is not supported")))
        }
    };
    let scaling = (slope != 1.0 || inter != 0.0).then_some(Scaling { slope: slope as f32, inter: inter as f32 });
    let vol = finish(path, [x, y, z], [sx, sy, sz], voxels, opts)?
        .try_with_scaling(scaling)
        .map_err(|e| LoadError::values(path, e))?;
    Ok(with_transform(vol, transform(&slices, [sx, sy, sz]), opts))
}

/// Index to patient (RAS+): ImageOrientationPatient's row direction is the
/// i axis (along a row, column index growing), its column direction the j
/// axis, both in LPS; the k axis steps from the first slice's
/// ImagePositionPatient to the last's (in ocray's slice order), or along
/// the normal by the z spacing for one slice. `None` without orientation
/// and position.
fn transform(slices: &[Slice], [sx, sy, sz]: [f64; 3]) -> Option<Transform> {
    let first = &slices[0].meta;
    let o = first.orientation?;
    let (row, col) = (DVec3::new(o[0], o[1], o[2]), DVec3::new(o[3], o[4], o[5]));
    let origin = DVec3::from_array(first.position?);
    let k = match slices {
        [_] => row.cross(col).normalize_or_zero() * sz,
        [.., last] => (DVec3::from_array(last.meta.position?) - origin) / (slices.len() - 1) as f64,
        [] => return None,
    };
    let t = Transform::from_lps_columns([row * sx, col * sy, k], origin);
    t.is_valid().then_some(t)
}

fn name(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| path.display().to_string())
}

/// A bounds-checked cursor over a file's bytes.
struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    path: &'a Path,
}

/// An element header: tag, VR (explicit syntax only) and value length.
struct Header {
    group: u16,
    elem: u16,
    vr: Option<[u8; 2]>,
    len: u32,
}

impl<'a> Reader<'a> {
    fn err(&self, msg: impl Into<String>) -> LoadError {
        LoadError::new(self.path, msg)
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], LoadError> {
        match self.pos.checked_add(n).filter(|&end| end <= self.buf.len()) {
            Some(end) => {
                let s = &self.buf[self.pos..end];
                self.pos = end;
                Ok(s)
            }
            None => Err(self.err(format!(
                "truncated or corrupt DICOM file: {what} at byte {} needs {n} bytes, only {} left",
                self.pos,
                self.buf.len() - self.pos
            ))),
        }
    }

    fn u16(&mut self, what: &str) -> Result<u16, LoadError> {
        let b = self.take(2, what)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }

    fn u32(&mut self, what: &str) -> Result<u32, LoadError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn peek_group(&self) -> Option<u16> {
        self.buf.get(self.pos..self.pos + 2).map(|b| u16::from_le_bytes([b[0], b[1]]))
    }

    fn header(&mut self, explicit: bool) -> Result<Header, LoadError> {
        let at = self.pos;
        let group = self.u16("element tag")?;
        let elem = self.u16("element tag")?;
        if group == 0xFFFE || !explicit {
            let len = self.u32("element length")?;
            return Ok(Header { group, elem, vr: None, len });
        }
        let v = self.take(2, "element VR")?;
        let vr = [v[0], v[1]];
        if !vr.iter().all(u8::is_ascii_uppercase) {
            return Err(self.err(format!(
                "corrupt DICOM file: element ({group:04X},{elem:04X}) at byte {at} has an invalid VR {:?}",
                String::from_utf8_lossy(&vr)
            )));
        }
        let long = matches!(
            &vr,
            b"OB" | b"OW" | b"OF" | b"SQ" | b"UT" | b"UN" | b"UC" | b"UR" | b"OD" | b"OL" | b"OV" | b"SV" | b"UV"
        );
        let len = if long {
            self.take(2, "reserved bytes")?;
            self.u32("element length")?
        } else {
            self.u16("element length")? as u32
        };
        Ok(Header { group, elem, vr: Some(vr), len })
    }

    /// The value of a defined-length element, checked against the file end.
    fn value(&mut self, h: &Header) -> Result<&'a [u8], LoadError> {
        let at = self.pos;
        let rest = self.buf.len() - self.pos;
        if h.len as usize > rest {
            return Err(self.err(format!(
                "truncated or corrupt DICOM file: element ({:04X},{:04X}) at byte {at} claims {} bytes, only {rest} left",
                h.group, h.elem, h.len
            )));
        }
        self.take(h.len as usize, "element value")
    }

    /// Skips an undefined-length sequence (or encapsulated data) up to and
    /// including its delimiter (FFFE,E0DD).
    fn skip_sequence(&mut self, explicit: bool, depth: usize) -> Result<(), LoadError> {
        if depth > MAX_DEPTH {
            return Err(self.err(format!("corrupt DICOM file: sequences nested deeper than {MAX_DEPTH} levels")));
        }
        loop {
            let at = self.pos;
            let h = self.header(explicit)?;
            match (h.group, h.elem) {
                (0xFFFE, 0xE0DD) => return Ok(()),
                (0xFFFE, 0xE000) if h.len == UNDEFINED => self.skip_item(explicit, depth)?,
                (0xFFFE, 0xE000) => {
                    self.value(&h)?;
                }
                (g, e) => {
                    return Err(self.err(format!(
                        "corrupt DICOM file: element ({g:04X},{e:04X}) at byte {at} inside a sequence, where an item was expected"
                    )))
                }
            }
        }
    }

    /// Skips the elements of an undefined-length item up to and including
    /// its delimiter (FFFE,E00D).
    fn skip_item(&mut self, explicit: bool, depth: usize) -> Result<(), LoadError> {
        loop {
            let h = self.header(explicit)?;
            if (h.group, h.elem) == (0xFFFE, 0xE00D) {
                return Ok(());
            }
            self.skip_value(&h, explicit, depth + 1)?;
        }
    }

    /// Skips an element's value, descending into undefined-length ones.
    fn skip_value(&mut self, h: &Header, explicit: bool, depth: usize) -> Result<(), LoadError> {
        if h.len == UNDEFINED {
            // An explicit UN of undefined length holds an implicit-VR sequence.
            let child_explicit = explicit && h.vr != Some(*b"UN");
            self.skip_sequence(child_explicit, depth)
        } else {
            self.value(h).map(|_| ())
        }
    }
}

/// A transfer syntax's usual name, for the error on unsupported ones.
fn syntax_name(uid: &str) -> &'static str {
    match uid {
        "1.2.840.10008.1.2.2" => "Explicit VR Big Endian",
        "1.2.840.10008.1.2.1.99" => "Deflated Explicit VR Little Endian",
        "1.2.840.10008.1.2.4.50" => "JPEG Baseline",
        "1.2.840.10008.1.2.4.51" => "JPEG Extended",
        "1.2.840.10008.1.2.4.57" | "1.2.840.10008.1.2.4.70" => "JPEG Lossless",
        "1.2.840.10008.1.2.4.80" | "1.2.840.10008.1.2.4.81" => "JPEG-LS",
        "1.2.840.10008.1.2.4.90" | "1.2.840.10008.1.2.4.91" => "JPEG 2000",
        "1.2.840.10008.1.2.4.201" | "1.2.840.10008.1.2.4.202" | "1.2.840.10008.1.2.4.203" => "HTJ2K",
        "1.2.840.10008.1.2.5" => "RLE Lossless",
        _ => "compressed or unknown",
    }
}

/// A text value with DICOM's space / NUL padding removed.
fn text(v: &[u8]) -> String {
    String::from_utf8_lossy(v).trim_matches(|c: char| c == ' ' || c == '\0').to_owned()
}

/// Reads one file's header fields and pixel bytes.
fn parse_file(path: &Path) -> Result<Slice, LoadError> {
    let buf = crate::input::open_regular(path)
        .and_then(|mut f| {
            let mut v = Vec::new();
            std::io::Read::read_to_end(&mut f, &mut v).map(|_| v)
        })
        .map_err(|e| LoadError::io(path, "cannot read", e))?;
    if buf.len() < 132 || &buf[128..132] != b"DICM" {
        return Err(LoadError::new(path, "not a DICOM file with a preamble ('DICM' missing at byte 128)"));
    }
    let mut r = Reader { buf: &buf, pos: 132, path };
    // File meta information (group 0002): always Explicit VR Little Endian.
    let mut syntax = None;
    while r.peek_group() == Some(0x0002) {
        let h = r.header(true)?;
        if h.len == UNDEFINED {
            r.skip_sequence(true, 0)?;
            continue;
        }
        let v = r.value(&h)?;
        if h.elem == 0x0010 {
            syntax = Some(text(v));
        }
    }
    let syntax = syntax.ok_or_else(|| r.err("DICOM file without a transfer syntax (0002,0010)"))?;
    let explicit = match syntax.as_str() {
        EXPLICIT_LE => true,
        IMPLICIT_LE => false,
        other => {
            return Err(r.err(format!(
                "unsupported DICOM transfer syntax {other} ({}): ocray reads uncompressed Explicit or Implicit VR \
                 Little Endian only (convert to NIfTI or NRRD)",
                syntax_name(other)
            )))
        }
    };
    let mut f = Fields::default();
    let pixels = loop {
        if r.pos == r.buf.len() {
            return Err(r.err("DICOM file without pixel data (7FE0,0010)"));
        }
        let h = r.header(explicit)?;
        let tag = ((h.group as u32) << 16) | h.elem as u32;
        if h.len == UNDEFINED {
            if tag == 0x7FE0_0010 {
                return Err(r.err("encapsulated (compressed) pixel data is not supported"));
            }
            r.skip_sequence(explicit && h.vr != Some(*b"UN"), 1)?;
            continue;
        }
        let v = r.value(&h)?;
        if tag == 0x7FE0_0010 {
            break v;
        }
        f.set(&r, tag, v)?;
    };
    let need = |what: Option<u16>, name: &str| what.ok_or_else(|| r.err(format!("DICOM file without {name}")));
    let rows = need(f.rows, "Rows (0028,0010)")? as usize;
    let cols = need(f.cols, "Columns (0028,0011)")? as usize;
    let bits = need(f.bits, "BitsAllocated (0028,0100)")?;
    let signed = f.pixel_rep.unwrap_or(0) == 1;
    let samples = f.samples.unwrap_or(1);
    if samples != 1 {
        return Err(r.err(format!("SamplesPerPixel {samples}: only single-channel (grey) images are supported")));
    }
    if rows == 0 || cols == 0 {
        return Err(r.err(format!("image is {cols}x{rows}: Rows and Columns must be at least 1")));
    }
    match (bits, signed) {
        (8, false) | (16, _) => {}
        _ => {
            return Err(r.err(format!(
                "BitsAllocated {bits} PixelRepresentation {}: only unsigned 8-bit and 16-bit pixels are supported",
                signed as u8
            )))
        }
    }
    let bytes = rows.checked_mul(cols).and_then(|n| n.checked_mul(bits as usize / 8));
    match bytes {
        Some(n) if n <= pixels.len() => {}
        _ => {
            return Err(r.err(format!(
                "pixel data holds {} bytes, but {cols}x{rows} pixels of {bits} bits need {}",
                pixels.len(),
                bytes.map_or_else(|| "more".to_owned(), |n| n.to_string())
            )))
        }
    }
    Ok(Slice { path: path.to_path_buf(), rows, cols, bits, signed, meta: f, pixels: pixels.to_vec() })
}

/// The top-level data set elements ocray reads.
#[derive(Default)]
struct Fields {
    rows: Option<u16>,
    cols: Option<u16>,
    bits: Option<u16>,
    pixel_rep: Option<u16>,
    samples: Option<u16>,
    pixel_spacing: Option<[f64; 2]>,
    thickness: Option<f64>,
    between: Option<f64>,
    instance: Option<i64>,
    position: Option<[f64; 3]>,
    /// ImageOrientationPatient: row then column direction cosines (LPS).
    orientation: Option<[f64; 6]>,
    slope: Option<f64>,
    inter: Option<f64>,
    series: Option<String>,
}

impl Fields {
    fn set(&mut self, r: &Reader<'_>, tag: u32, v: &[u8]) -> Result<(), LoadError> {
        let us = |name: &str| -> Result<Option<u16>, LoadError> {
            match v {
                [a, b, ..] => Ok(Some(u16::from_le_bytes([*a, *b]))),
                _ => Err(r.err(format!("corrupt DICOM file: {name} has {} bytes, not 2", v.len()))),
            }
        };
        let numbers = |name: &str| -> Result<Vec<f64>, LoadError> {
            let t = text(v);
            t.split('\\')
                .map(|s| s.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
                .collect::<Option<Vec<_>>>()
                .ok_or_else(|| r.err(format!("corrupt DICOM file: {name} is {t:?}, not a number list")))
        };
        let one = |name: &str| -> Result<Option<f64>, LoadError> {
            if text(v).is_empty() {
                return Ok(None);
            }
            numbers(name).map(|n| n.first().copied())
        };
        match tag {
            0x0028_0010 => self.rows = us("Rows (0028,0010)")?,
            0x0028_0011 => self.cols = us("Columns (0028,0011)")?,
            0x0028_0100 => self.bits = us("BitsAllocated (0028,0100)")?,
            0x0028_0103 => self.pixel_rep = us("PixelRepresentation (0028,0103)")?,
            0x0028_0002 => self.samples = us("SamplesPerPixel (0028,0002)")?,
            0x0028_0030 if !text(v).is_empty() => match numbers("PixelSpacing (0028,0030)")?.as_slice() {
                [row, col, ..] => self.pixel_spacing = Some([*row, *col]),
                _ => return Err(r.err("corrupt DICOM file: PixelSpacing (0028,0030) needs two values")),
            },
            0x0018_0050 => self.thickness = one("SliceThickness (0018,0050)")?,
            0x0018_0088 => self.between = one("SpacingBetweenSlices (0018,0088)")?,
            0x0020_0013 => self.instance = one("InstanceNumber (0020,0013)")?.map(|n| n as i64),
            0x0020_0032 if !text(v).is_empty() => match numbers("ImagePositionPatient (0020,0032)")?.as_slice() {
                [a, b, c, ..] => self.position = Some([*a, *b, *c]),
                _ => return Err(r.err("corrupt DICOM file: ImagePositionPatient (0020,0032) needs three values")),
            },
            0x0020_0037 if !text(v).is_empty() => match numbers("ImageOrientationPatient (0020,0037)")?.as_slice() {
                [a, b, c, d, e, f, ..] => self.orientation = Some([*a, *b, *c, *d, *e, *f]),
                _ => return Err(r.err("corrupt DICOM file: ImageOrientationPatient (0020,0037) needs six values")),
            },
            0x0028_1053 => self.slope = one("RescaleSlope (0028,1053)")?,
            0x0028_1052 => self.inter = one("RescaleIntercept (0028,1052)")?,
            0x0020_000E => self.series = Some(text(v)),
            _ => {}
        }
        Ok(())
    }
}
