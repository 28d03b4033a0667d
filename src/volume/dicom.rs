//! DICOM through the dicom-rs crates (`dicom-object` parses, `dicom-pixeldata`
//! decodes the compressed syntaxes): one file (with or without the 128-byte
//! preamble), or a folder tree holding one series (or several, one picked by
//! `--series`), single-frame slices or multi-frame / Enhanced CT and MR
//! files whose frames become slices.
//!
//! Two passes keep memory bounded: every file's header is read first
//! (stopping before the pixel data) to group, order and check the slices;
//! then the files are opened one at a time and their frames decoded, one
//! frame at a time, straight into the final typed array.
//!
//! A folder with a DICOMDIR is scanned like any folder (recursively, the
//! DICOMDIR file itself skipped): its directory records only repeat what the
//! image headers say, and a scan also reads a folder whose DICOMDIR is stale.

use super::io::{finish, slab_dims, with_transform, LoadError, LoadOptions, Select};
use super::{Scaling, Transform, Volume, Voxels};
use dicom_core::value::{PrimitiveValue, Value as DicomValue};
use dicom_dictionary_std::tags;
use dicom_object::file::ReadPreamble;
use dicom_object::{DefaultDicomObject, InMemDicomObject, OpenFileOptions};
use dicom_pixeldata::PixelDecoder;
use glam::DVec3;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Deepest folder nesting scanned (DICOMDIR trees are a few levels deep).
const MAX_DEPTH: usize = 16;
/// Direction cosines closer than this are the same orientation.
const ORIENTATION_TOL: f64 = 1e-4;
/// Uneven spacing is refused beyond this fraction of the mean gap ...
const GAP_REL_TOL: f64 = 0.01;
/// ... or this many millimetres, whichever is larger.
const GAP_ABS_TOL: f64 = 0.01;

/// RLE Lossless.
const RLE: &str = "1.2.840.10008.1.2.5";
/// Uncompressed syntaxes whose pixel data ocray reads as stored.
const NATIVE: [&str; 3] = ["1.2.840.10008.1.2", "1.2.840.10008.1.2.1", "1.2.840.10008.1.2.1.99"];

/// A transfer syntax's usual name, for the errors.
fn syntax_name(uid: &str) -> &'static str {
    match uid {
        "1.2.840.10008.1.2" => "Implicit VR Little Endian",
        "1.2.840.10008.1.2.1" => "Explicit VR Little Endian",
        "1.2.840.10008.1.2.1.99" => "Deflated Explicit VR Little Endian",
        "1.2.840.10008.1.2.2" => "Explicit VR Big Endian",
        "1.2.840.10008.1.2.4.50" => "JPEG Baseline",
        "1.2.840.10008.1.2.4.51" => "JPEG Extended",
        "1.2.840.10008.1.2.4.57" | "1.2.840.10008.1.2.4.70" => "JPEG Lossless",
        "1.2.840.10008.1.2.4.80" | "1.2.840.10008.1.2.4.81" => "JPEG-LS",
        "1.2.840.10008.1.2.4.90" | "1.2.840.10008.1.2.4.91" => "JPEG 2000",
        "1.2.840.10008.1.2.4.201" | "1.2.840.10008.1.2.4.202" | "1.2.840.10008.1.2.4.203" => "HTJ2K",
        "1.2.840.10008.1.2.4.100"
        | "1.2.840.10008.1.2.4.101"
        | "1.2.840.10008.1.2.4.102"
        | "1.2.840.10008.1.2.4.103"
        | "1.2.840.10008.1.2.4.104"
        | "1.2.840.10008.1.2.4.105"
        | "1.2.840.10008.1.2.4.106"
        | "1.2.840.10008.1.2.4.107"
        | "1.2.840.10008.1.2.4.108" => "MPEG video",
        "1.2.840.10008.1.2.4.110" | "1.2.840.10008.1.2.4.111" | "1.2.840.10008.1.2.4.112" => "JPEG XL",
        "1.2.840.10008.1.2.5" => "RLE Lossless",
        _ => "compressed or unknown",
    }
}

/// Refuses a transfer syntax ocray cannot decode, by name.
fn check_syntax(path: &Path, uid: &str) -> Result<(), LoadError> {
    use dicom_encoding::transfer_syntax::TransferSyntaxIndex;
    let refuse = |why: &str| {
        Err(LoadError::new(path, format!("unsupported DICOM transfer syntax {uid} ({}): {why}", syntax_name(uid))))
    };
    match uid {
        // Retired, and read by no current writer.
        "1.2.840.10008.1.2.2" => refuse("big-endian files are not supported (convert to little endian)"),
        // dicom-rs' `charls` feature builds CharLS from its bundled C++
        // source with cmake (not Debian's libcharls-dev): not built in.
        "1.2.840.10008.1.2.4.80" | "1.2.840.10008.1.2.4.81" => refuse("no JPEG-LS decoder is built in"),
        _ if NATIVE.contains(&uid) => Ok(()),
        _ => match dicom_transfer_syntax_registry::TransferSyntaxRegistry.get(uid) {
            Some(ts) if ts.can_decode_all() => Ok(()),
            _ => refuse("no decoder for it is built in"),
        },
    }
}

/// One file's header: the fields ocray needs, per frame where the Enhanced
/// functional groups can vary them.
struct Header {
    path: PathBuf,
    syntax: String,
    rows: usize,
    cols: usize,
    bits: u16,
    stored: u16,
    signed: bool,
    photometric: String,
    frames: usize,
    series: String,
    description: String,
    instance: Option<i64>,
    between: Option<f64>,
    /// Per frame (one entry for a single-frame file).
    geometry: Vec<Geometry>,
}

/// Where one frame lies and how its values scale.
#[derive(Clone, Copy, Default)]
struct Geometry {
    position: Option<[f64; 3]>,
    /// ImageOrientationPatient: row then column direction cosines (LPS).
    orientation: Option<[f64; 6]>,
    /// PixelSpacing: row spacing (between rows), then column spacing.
    pixel_spacing: Option<[f64; 2]>,
    thickness: Option<f64>,
    slope: Option<f64>,
    inter: Option<f64>,
}

/// One slice of the volume: frame `frame` of header `file`.
#[derive(Clone, Copy)]
struct Slice {
    file: usize,
    frame: usize,
}

/// Loads a folder tree as one series.
pub(super) fn load_series(dir: &Path, opts: &LoadOptions, warnings: &mut Vec<String>) -> Result<Volume, LoadError> {
    assemble(dir, folder_series(dir, opts)?, opts, warnings)
}

/// Loads one DICOM file: one slice, or one per frame.
pub(super) fn load_file(path: &Path, opts: &LoadOptions, warnings: &mut Vec<String>) -> Result<Volume, LoadError> {
    let (path, headers) = file_series(path, opts)?;
    assemble(&path, headers, opts, warnings)
}

/// The headers of the series in a folder tree (`opts.series` picks one of
/// several).
fn folder_series(dir: &Path, opts: &LoadOptions) -> Result<Vec<Header>, LoadError> {
    let mut files = Vec::new();
    scan(dir, 0, &mut files)?;
    if files.is_empty() {
        return Err(LoadError::new(dir, "is a folder with no DICOM files (none has 'DICM' or a DICOM header)"));
    }
    files.sort();
    let headers = files.iter().map(|f| read_header(f)).collect::<Result<Vec<_>, _>>()?;
    pick_series(dir, headers, opts)
}

/// The header of one DICOM file, or for a DICOMDIR (which names no pixels
/// itself) those of the folder it indexes; and the path errors name.
fn file_series(path: &Path, opts: &LoadOptions) -> Result<(PathBuf, Vec<Header>), LoadError> {
    if path.file_name().is_some_and(|n| n.eq_ignore_ascii_case("DICOMDIR")) {
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        return Ok((dir.to_path_buf(), folder_series(dir, opts)?));
    }
    let header = read_header(path)?;
    Ok((path.to_path_buf(), pick_series(path, vec![header], opts)?))
}

/// The lattice dims of the series at `path` (a folder or a file), from the
/// headers alone: a slice per frame.
pub(super) fn dims(path: &Path, opts: &LoadOptions) -> Result<[usize; 3], LoadError> {
    let (path, headers) =
        if path.is_dir() { (path.to_path_buf(), folder_series(path, opts)?) } else { file_series(path, opts)? };
    let first = headers.first().ok_or_else(|| LoadError::new(&path, "holds no DICOM images"))?;
    Ok([first.cols, first.rows, headers.iter().map(|h| h.frames).sum()])
}

/// Collects the DICOM files under `dir` (symbolic links to folders are not
/// followed, so a cycle cannot loop).
fn scan(dir: &Path, depth: usize, files: &mut Vec<PathBuf>) -> Result<(), LoadError> {
    if depth > MAX_DEPTH {
        return Ok(());
    }
    let entries = std::fs::read_dir(dir).map_err(|e| LoadError::io(dir, "cannot read the folder", e))?;
    for entry in entries {
        let entry = entry.map_err(|e| LoadError::io(dir, "cannot read the folder", e))?;
        let path = entry.path();
        let is_dir = entry.file_type().map(|t| t.is_dir()).unwrap_or(false);
        if is_dir {
            scan(&path, depth + 1, files)?;
        } else if path.file_name().is_some_and(|n| n.eq_ignore_ascii_case("DICOMDIR")) {
            continue;
        } else if path.is_file() && sniff(&path).is_some() {
            files.push(path);
        }
    }
    Ok(())
}

/// How a DICOM file begins.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Layout {
    /// 128-byte preamble, `DICM`, file meta group (the standard).
    Preamble,
    /// `DICM` at byte 0.
    Magic,
    /// The file meta group (0002) at byte 0, no preamble nor `DICM`.
    Meta,
    /// A bare data set (group 0008 first), Implicit VR Little Endian.
    BareImplicit,
    /// A bare data set, Explicit VR Little Endian.
    BareExplicit,
}

/// The layout of a DICOM file, or `None` for any other file.
pub(super) fn sniff(path: &Path) -> Option<Layout> {
    let mut head = Vec::with_capacity(132);
    std::fs::File::open(path).ok()?.take(132).read_to_end(&mut head).ok()?;
    if head.len() >= 132 && &head[128..132] == b"DICM" {
        return Some(Layout::Preamble);
    }
    if head.starts_with(b"DICM") {
        return Some(Layout::Magic);
    }
    let [g0, g1, e0, e1, v0, v1, ..] = head[..] else { return None };
    let (group, elem) = (u16::from_le_bytes([g0, g1]), u16::from_le_bytes([e0, e1]));
    let vr = [v0, v1];
    // A meta group begins with (0002,0000) UL, (0002,0001) OB or, where
    // the writer left those out, (0002,0002) UI.
    if group == 0x0002 && elem <= 0x0002 && matches!(&vr, b"UL" | b"OB" | b"UI") {
        return Some(Layout::Meta);
    }
    // A bare data set begins with a low element of group 0008 (0008,0005
    // Specific Character Set, 0008,0008 Image Type, ...).
    if group == 0x0008 && elem <= 0x0020 {
        let explicit = vr.iter().all(u8::is_ascii_uppercase);
        return Some(if explicit { Layout::BareExplicit } else { Layout::BareImplicit });
    }
    None
}

/// An error's message and its causes on one line (dicom-rs' errors chain
/// their causes; some are multi-line, only the first line of each is kept).
fn chain(e: &dyn std::error::Error) -> String {
    let mut parts = vec![];
    let mut cur = Some(e);
    while let Some(err) = cur {
        let line = err.to_string().lines().next().unwrap_or("").trim().to_owned();
        if !line.is_empty() && !parts.iter().any(|p: &String| p.contains(&line)) {
            parts.push(line);
        }
        cur = err.source();
    }
    parts.join(": ")
}

/// Opens a DICOM file; `header_only` stops before the pixel data.
fn open(path: &Path, header_only: bool) -> Result<DefaultDicomObject, LoadError> {
    let bad = |e: &dyn std::error::Error| LoadError::new(path, format!("not a readable DICOM file: {}", chain(e)));
    let layout =
        sniff(path).ok_or_else(|| LoadError::new(path, "not a DICOM file ('DICM' or a DICOM header missing)"))?;
    let mut options = OpenFileOptions::new();
    if header_only {
        options = options.read_until(tags::PIXEL_DATA);
    }
    let file = || crate::input::open_regular(path).map_err(|e| LoadError::io(path, "cannot read", e));
    let meta_at = match layout {
        Layout::Preamble => 132,
        Layout::Magic => 4,
        Layout::Meta => 0,
        Layout::BareImplicit | Layout::BareExplicit => u64::MAX,
    };
    let meta = if meta_at == u64::MAX {
        MetaScan { syntax: None, missing_length: None, data_at: 0 }
    } else {
        scan_meta(path, meta_at)
    };
    // A syntax ocray refuses is named before dicom-object misreads the data
    // set in it.
    if let Some(ts) = &meta.syntax {
        check_syntax(path, ts)?;
    }
    // Deflated data sets are compressed: their lengths are dicom-rs' to check.
    let deflated = meta.syntax.as_deref() == Some(NATIVE[2]);
    if header_only && !deflated {
        let (at, explicit) = match layout {
            Layout::BareImplicit => (0, false),
            Layout::BareExplicit => (0, true),
            _ => (meta.data_at, meta.syntax.as_deref() != Some(NATIVE[0])),
        };
        check_lengths(path, at, explicit)?;
    }
    match layout {
        // The standard case: dicom-object reads the file itself.
        Layout::Preamble | Layout::Magic if meta.missing_length.is_none() => {
            let preamble = if layout == Layout::Preamble { ReadPreamble::Always } else { ReadPreamble::Never };
            options.read_preamble(preamble).open_file(path).map_err(|e| bad(&e))
        }
        // dicom-object wants `DICM` and then the group length (0002,0000)
        // first: supply what the file lacks.
        Layout::Preamble | Layout::Magic | Layout::Meta => {
            let mut prefix = b"DICM".to_vec();
            if let Some(len) = meta.missing_length {
                prefix.extend([0x02, 0x00, 0x00, 0x00, b'U', b'L', 4, 0]);
                prefix.extend(len.to_le_bytes());
            }
            let mut f = std::io::BufReader::new(file()?);
            std::io::copy(&mut (&mut f).take(meta_at), &mut std::io::sink())
                .map_err(|e| LoadError::io(path, "cannot read", e))?;
            options.read_preamble(ReadPreamble::Never).from_reader(prefix.as_slice().chain(f)).map_err(|e| bad(&e))
        }
        Layout::BareImplicit | Layout::BareExplicit => {
            let ts = if layout == Layout::BareImplicit { NATIVE[0] } else { NATIVE[1] };
            let registry = dicom_transfer_syntax_registry::TransferSyntaxRegistry;
            let syntax = dicom_encoding::transfer_syntax::TransferSyntaxIndex::get(&registry, ts)
                .ok_or_else(|| LoadError::new(path, format!("transfer syntax {ts} missing")))?;
            let obj = InMemDicomObject::read_dataset_with_ts(std::io::BufReader::new(file()?), syntax)
                .map_err(|e| bad(&e))?;
            // A file meta table so that the decoders know the syntax; the
            // SOP UIDs come from the data set where it has them.
            let meta = dicom_object::FileMetaTableBuilder::new()
                .transfer_syntax(ts)
                .media_storage_sop_class_uid("1.2.840.10008.5.1.4.1.1.7")
                .media_storage_sop_instance_uid("1.2.3");
            obj.with_meta(meta).map_err(|e| bad(&e))
        }
    }
}

/// What a file's meta group says, read from the elements' own headers:
/// its transfer syntax, and its byte length where it lacks the group length
/// (0002,0000) (some writers leave it out; dicom-object needs it).
struct MetaScan {
    syntax: Option<String>,
    missing_length: Option<u32>,
    /// Where the data set begins (past the meta group).
    data_at: u64,
}

fn scan_meta(path: &Path, at: u64) -> MetaScan {
    let mut scan = MetaScan { syntax: None, missing_length: None, data_at: at };
    let mut head = Vec::new();
    let Ok(mut f) = std::fs::File::open(path) else { return scan };
    if std::io::copy(&mut (&mut f).take(at), &mut std::io::sink()).is_err()
        || f.take(1 << 16).read_to_end(&mut head).is_err()
    {
        return scan;
    }
    let (mut pos, mut total, mut has_length) = (0usize, 0usize, false);
    while let Some(h) = head.get(pos..pos + 8) {
        let (group, elem) = (u16::from_le_bytes([h[0], h[1]]), u16::from_le_bytes([h[2], h[3]]));
        if group != 0x0002 {
            break;
        }
        has_length |= elem == 0x0000 && pos == 0;
        // Explicit VR Little Endian, always, in the meta group.
        let (header, len) = if matches!(&h[4..6], b"OB" | b"OW" | b"OF" | b"SQ" | b"UT" | b"UN") {
            let Some(l) = head.get(pos + 8..pos + 12) else { break };
            (12, u32::from_le_bytes([l[0], l[1], l[2], l[3]]) as usize)
        } else {
            (8, u16::from_le_bytes([h[6], h[7]]) as usize)
        };
        if elem == 0x0010 {
            if let Some(v) = head.get(pos + header..pos + header + len) {
                scan.syntax = Some(String::from_utf8_lossy(v).trim_matches(|c: char| c == ' ' || c == '\0').to_owned());
            }
        }
        pos = pos.saturating_add(header + len);
        total = total.saturating_add(header + len);
    }
    if !has_length && total > 0 {
        scan.missing_length = u32::try_from(total).ok();
    }
    scan.data_at = at.saturating_add(total as u64);
    scan
}

/// Checks every element length of a data set against the bytes left in
/// the file, up to the pixel data (its length included), streaming:
/// dicom-rs allocates (and zeroes) whatever length a corrupt header
/// claims before it finds the file too short.
struct LengthScan<R> {
    r: R,
    pos: u64,
    size: u64,
}

/// Deepest sequence nesting scanned (bounds the recursion on corrupt input).
const MAX_NESTING: usize = 64;
const UNDEFINED: u32 = 0xFFFF_FFFF;

impl<R: Read + std::io::Seek> LengthScan<R> {
    /// An element header: tag, VR (explicit syntax) and length; `None` at
    /// the end of the file or where it cannot be read (dicom-rs reports it).
    fn header(&mut self, explicit: bool) -> Option<(u16, u16, Option<[u8; 2]>, u32)> {
        let mut b = [0u8; 8];
        self.r.read_exact(&mut b).ok()?;
        self.pos += 8;
        let (group, elem) = (u16::from_le_bytes([b[0], b[1]]), u16::from_le_bytes([b[2], b[3]]));
        if group == 0xFFFE || !explicit {
            return Some((group, elem, None, u32::from_le_bytes([b[4], b[5], b[6], b[7]])));
        }
        let vr = [b[4], b[5]];
        if matches!(
            &vr,
            b"OB" | b"OW" | b"OF" | b"SQ" | b"UT" | b"UN" | b"UC" | b"UR" | b"OD" | b"OL" | b"OV" | b"SV" | b"UV"
        ) {
            let mut l = [0u8; 4];
            self.r.read_exact(&mut l).ok()?;
            self.pos += 4;
            Some((group, elem, Some(vr), u32::from_le_bytes(l)))
        } else {
            Some((group, elem, Some(vr), u16::from_le_bytes([b[6], b[7]]) as u32))
        }
    }

    /// Skips a defined length; `Err` naming the element when the file is
    /// shorter.
    fn skip(&mut self, group: u16, elem: u16, len: u32) -> Result<bool, String> {
        let left = self.size.saturating_sub(self.pos);
        if len as u64 > left {
            return Err(format!(
                "truncated or corrupt DICOM file: element ({group:04X},{elem:04X}) at byte {} claims {len} bytes, only {left} left",
                self.pos
            ));
        }
        self.pos += len as u64;
        Ok(self.r.seek_relative(len as i64).is_ok())
    }

    /// Scans the elements of a data set (or of an undefined-length item,
    /// `nested` > 0, up to its delimiter).
    fn elements(&mut self, explicit: bool, nested: usize) -> Result<(), String> {
        while let Some((group, elem, vr, len)) = self.header(explicit) {
            match (group, elem) {
                (0xFFFE, 0xE00D) if nested > 0 => return Ok(()),
                _ if len == UNDEFINED => self.items(explicit && vr != Some(*b"UN"), nested + 1)?,
                (0x7FE0, 0x0010) if nested == 0 => return self.skip(group, elem, len).map(|_| ()),
                _ => {
                    if !self.skip(group, elem, len)? {
                        return Ok(());
                    }
                }
            }
        }
        Ok(())
    }

    /// Scans the items of an undefined-length sequence up to its delimiter.
    fn items(&mut self, explicit: bool, nested: usize) -> Result<(), String> {
        if nested > MAX_NESTING {
            return Err(format!("corrupt DICOM file: sequences nested deeper than {MAX_NESTING} levels"));
        }
        while let Some((group, elem, _, len)) = self.header(explicit) {
            match (group, elem, len) {
                (0xFFFE, 0xE0DD, _) => return Ok(()),
                (0xFFFE, 0xE000, UNDEFINED) => self.elements(explicit, nested)?,
                (0xFFFE, 0xE000, _) => {
                    if !self.skip(group, elem, len)? {
                        return Ok(());
                    }
                }
                // Not an item: dicom-rs reports the corruption.
                _ => return Ok(()),
            }
        }
        Ok(())
    }
}

/// [`LengthScan`] over `path`'s data set from byte `at`.
fn check_lengths(path: &Path, at: u64, explicit: bool) -> Result<(), LoadError> {
    use std::io::Seek;
    let Ok(f) = std::fs::File::open(path) else { return Ok(()) };
    let size = f.metadata().map(|m| m.len()).unwrap_or(u64::MAX);
    let mut r = std::io::BufReader::new(f);
    if r.seek(std::io::SeekFrom::Start(at)).is_err() {
        return Ok(());
    }
    LengthScan { r, pos: at, size }.elements(explicit, 0).map_err(|m| LoadError::new(path, m))
}

/// A string value, trimmed; `None` when absent or empty.
fn text(obj: &InMemDicomObject, tag: dicom_core::Tag) -> Option<String> {
    let e = obj.element_opt(tag).ok()??;
    let s = e.to_str().ok()?.trim_matches(|c: char| c == ' ' || c == '\0').to_owned();
    (!s.is_empty()).then_some(s)
}

/// The numbers of a value (`None` when absent or empty); an error when they
/// are not numbers or fewer than `n`.
fn numbers(
    path: &Path,
    obj: &InMemDicomObject,
    tag: dicom_core::Tag,
    name: &str,
    n: usize,
) -> Result<Option<Vec<f64>>, LoadError> {
    let Some(e) = obj.element_opt(tag).ok().flatten() else { return Ok(None) };
    if text(obj, tag).is_none() {
        return Ok(None);
    }
    let v = e.to_multi_float64().ok().filter(|v| v.len() >= n && v.iter().all(|x| x.is_finite())).ok_or_else(|| {
        let shown = e.to_str().map(|s| s.into_owned()).unwrap_or_default();
        LoadError::new(path, format!("corrupt DICOM file: {name} is {shown:?}, not {n} number(s)"))
    })?;
    Ok(Some(v))
}

fn one(path: &Path, obj: &InMemDicomObject, tag: dicom_core::Tag, name: &str) -> Result<Option<f64>, LoadError> {
    Ok(numbers(path, obj, tag, name, 1)?.map(|v| v[0]))
}

fn uint(path: &Path, obj: &InMemDicomObject, tag: dicom_core::Tag, name: &str) -> Result<Option<u32>, LoadError> {
    match one(path, obj, tag, name)? {
        Some(v) if v >= 0.0 && v.fract() == 0.0 && v <= u32::MAX as f64 => Ok(Some(v as u32)),
        Some(v) => Err(LoadError::new(path, format!("corrupt DICOM file: {name} is {v}"))),
        None => Ok(None),
    }
}

/// The first item of a sequence.
fn item(obj: &InMemDicomObject, tag: dicom_core::Tag) -> Option<&InMemDicomObject> {
    obj.element_opt(tag).ok()??.items()?.first()
}

/// Reads the geometry fields from `obj` (a data set or a functional-group
/// item) over `base`: present fields replace base's.
fn geometry(path: &Path, obj: &InMemDicomObject, base: Geometry) -> Result<Geometry, LoadError> {
    let mut g = base;
    // In a functional-group item the fields sit in their macro's sequence;
    // in a classic data set at the top level.
    let at = |macro_tag| item(obj, macro_tag).unwrap_or(obj);
    if let Some(p) = numbers(
        path,
        at(tags::PLANE_POSITION_SEQUENCE),
        tags::IMAGE_POSITION_PATIENT,
        "ImagePositionPatient (0020,0032)",
        3,
    )? {
        g.position = Some([p[0], p[1], p[2]]);
    }
    if let Some(o) = numbers(
        path,
        at(tags::PLANE_ORIENTATION_SEQUENCE),
        tags::IMAGE_ORIENTATION_PATIENT,
        "ImageOrientationPatient (0020,0037)",
        6,
    )? {
        g.orientation = Some([o[0], o[1], o[2], o[3], o[4], o[5]]);
    }
    let measures = at(tags::PIXEL_MEASURES_SEQUENCE);
    if let Some(s) = numbers(path, measures, tags::PIXEL_SPACING, "PixelSpacing (0028,0030)", 2)? {
        g.pixel_spacing = Some([s[0], s[1]]);
    }
    if let Some(t) = one(path, measures, tags::SLICE_THICKNESS, "SliceThickness (0018,0050)")? {
        g.thickness = Some(t);
    }
    let values = at(tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE);
    if let Some(s) = one(path, values, tags::RESCALE_SLOPE, "RescaleSlope (0028,1053)")? {
        g.slope = Some(s);
    }
    if let Some(i) = one(path, values, tags::RESCALE_INTERCEPT, "RescaleIntercept (0028,1052)")? {
        g.inter = Some(i);
    }
    Ok(g)
}

/// Reads one file's header (not its pixel data).
fn read_header(path: &Path) -> Result<Header, LoadError> {
    let obj = open(path, true)?;
    let syntax = obj.meta().transfer_syntax().trim_matches(|c: char| c == ' ' || c == '\0').to_owned();
    let need = |v: Option<u32>, name: &str| v.ok_or_else(|| LoadError::new(path, format!("DICOM file without {name}")));
    let rows = need(uint(path, &obj, tags::ROWS, "Rows (0028,0010)")?, "Rows (0028,0010)")? as usize;
    let cols = need(uint(path, &obj, tags::COLUMNS, "Columns (0028,0011)")?, "Columns (0028,0011)")? as usize;
    let bits = need(uint(path, &obj, tags::BITS_ALLOCATED, "BitsAllocated (0028,0100)")?, "BitsAllocated (0028,0100)")?;
    let stored = uint(path, &obj, tags::BITS_STORED, "BitsStored (0028,0101)")?.unwrap_or(bits);
    let signed = uint(path, &obj, tags::PIXEL_REPRESENTATION, "PixelRepresentation (0028,0103)")?.unwrap_or(0) == 1;
    let samples = uint(path, &obj, tags::SAMPLES_PER_PIXEL, "SamplesPerPixel (0028,0002)")?.unwrap_or(1);
    let photometric = text(&obj, tags::PHOTOMETRIC_INTERPRETATION).unwrap_or_else(|| "MONOCHROME2".into());
    let frames = uint(path, &obj, tags::NUMBER_OF_FRAMES, "NumberOfFrames (0028,0008)")?.unwrap_or(1).max(1) as usize;
    let err = |msg: String| Err(LoadError::new(path, msg));
    match photometric.as_str() {
        "MONOCHROME1" | "MONOCHROME2" => {}
        "PALETTE COLOR" => {
            return err(
                "PhotometricInterpretation PALETTE COLOR (palette colour): ocray reads greyscale images only".into()
            )
        }
        p => return err(format!("PhotometricInterpretation {p} (colour): ocray reads greyscale images only")),
    }
    if samples != 1 {
        return err(format!("SamplesPerPixel {samples}: only single-channel (grey) images are supported"));
    }
    if rows == 0 || cols == 0 {
        return err(format!("image is {cols}x{rows}: Rows and Columns must be at least 1"));
    }
    if !matches!(bits, 8 | 16) || stored == 0 || stored > bits {
        return err(format!("BitsAllocated {bits} BitsStored {stored}: only 8- and 16-bit pixels are supported"));
    }
    check_syntax(path, &syntax)?;
    // The frame count bounds what is allocated per frame below: it must
    // fit the file (uncompressed frames whole, compressed ones at least an
    // item header each).
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(u64::MAX);
    let frame_size = if NATIVE.contains(&syntax.as_str()) { rows as u64 * cols as u64 * bits as u64 / 8 } else { 8 };
    if (frames as u64).saturating_mul(frame_size) > size {
        return err(format!(
            "truncated or corrupt DICOM file: the pixel data (7FE0,0010) of {frames} frame(s) of {cols}x{rows} pixels \
             needs {} bytes or more, the file holds {size}",
            (frames as u64).saturating_mul(frame_size)
        ));
    }
    let top = geometry(path, &obj, Geometry::default())?;
    let shared = match item(&obj, tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE) {
        Some(s) => geometry(path, s, top)?,
        None => top,
    };
    let per_frame = obj.element_opt(tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE).ok().flatten().and_then(|e| e.items());
    let geometry = match per_frame {
        Some(items) if frames > 1 || !items.is_empty() => {
            if items.len() != frames {
                return err(format!(
                    "PerFrameFunctionalGroupsSequence has {} items for NumberOfFrames {frames}",
                    items.len()
                ));
            }
            items.iter().map(|it| geometry(path, it, shared)).collect::<Result<Vec<_>, _>>()?
        }
        // A classic multi-frame: one position (the first frame's) at most.
        _ => {
            (0..frames).map(|f| Geometry { position: if f == 0 { shared.position } else { None }, ..shared }).collect()
        }
    };
    Ok(Header {
        path: path.to_path_buf(),
        syntax,
        rows,
        cols,
        bits: bits as u16,
        stored: stored as u16,
        signed,
        photometric,
        frames,
        series: text(&obj, tags::SERIES_INSTANCE_UID).unwrap_or_default(),
        description: text(&obj, tags::SERIES_DESCRIPTION).unwrap_or_default(),
        instance: one(path, &obj, tags::INSTANCE_NUMBER, "InstanceNumber (0020,0013)")?.map(|n| n as i64),
        between: one(path, &obj, tags::SPACING_BETWEEN_SLICES, "SpacingBetweenSlices (0018,0088)")?,
        geometry,
    })
}

/// Groups the headers by series and keeps the one asked for (or the only one).
fn pick_series(path: &Path, headers: Vec<Header>, opts: &LoadOptions) -> Result<Vec<Header>, LoadError> {
    let mut by_series: BTreeMap<String, Vec<Header>> = BTreeMap::new();
    for h in headers {
        by_series.entry(h.series.clone()).or_default().push(h);
    }
    let list = |m: &BTreeMap<String, Vec<Header>>| {
        m.iter()
            .map(|(uid, hs)| {
                let n: usize = hs.iter().map(|h| h.frames).sum();
                let uid = if uid.is_empty() { "(none)" } else { uid.as_str() };
                match hs[0].description.as_str() {
                    "" => format!("{uid} ({n} slices)"),
                    d => format!("{uid} ({d:?}, {n} slices)"),
                }
            })
            .collect::<Vec<_>>()
            .join("; ")
    };
    match &opts.series {
        Some(uid) => match by_series.remove(uid.trim()) {
            Some(hs) => Ok(hs),
            None => Err(LoadError::new(path, format!("has no series {uid}; it holds: {}", list(&by_series)))),
        },
        None if by_series.len() > 1 => Err(LoadError::new(
            path,
            format!("holds {} series; choose one with --series UID: {}", by_series.len(), list(&by_series)),
        )),
        None => Ok(by_series.into_values().next().unwrap_or_default()),
    }
}

fn name(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| path.display().to_string())
}

/// `a` and `b` are the same direction cosines.
fn same_orientation(a: &[f64; 6], b: &[f64; 6]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= ORIENTATION_TOL)
}

/// Orders, checks and stacks the series' frames into a volume; `path`
/// names it in errors.
fn assemble(
    path: &Path,
    headers: Vec<Header>,
    opts: &LoadOptions,
    warnings: &mut Vec<String>,
) -> Result<Volume, LoadError> {
    let Some(first) = headers.first() else {
        return Err(LoadError::new(path, "holds no DICOM images"));
    };
    // Every file alike in layout and type.
    for h in &headers[1..] {
        let what =
            if (h.rows, h.cols) != (first.rows, first.cols) {
                Some(format!(
                    "is {}x{} (columns x rows), but {} is {}x{}",
                    h.cols,
                    h.rows,
                    name(&first.path),
                    first.cols,
                    first.rows
                ))
            } else if (h.bits, h.stored, h.signed) != (first.bits, first.stored, first.signed) {
                Some(format!(
                "has BitsAllocated {} BitsStored {} PixelRepresentation {}, but {} has {} {} {} (mixed pixel types)",
                h.bits, h.stored, h.signed as u8, name(&first.path), first.bits, first.stored, first.signed as u8
            ))
            } else if h.photometric != first.photometric {
                Some(format!("is {}, but {} is {}", h.photometric, name(&first.path), first.photometric))
            } else {
                None
            };
        if let Some(msg) = what {
            return Err(LoadError::new(&h.path, msg));
        }
    }
    let mut slices: Vec<Slice> = headers
        .iter()
        .enumerate()
        .flat_map(|(file, h)| (0..h.frames).map(move |frame| Slice { file, frame }))
        .collect();
    let geo = |s: &Slice| headers[s.file].geometry[s.frame];
    let slice_name = |s: &Slice| {
        let h = &headers[s.file];
        if h.frames > 1 {
            format!("{} frame {}", name(&h.path), s.frame + 1)
        } else {
            name(&h.path)
        }
    };
    let slice_path = |s: &Slice| headers[s.file].path.clone();
    // One orientation, one pixel spacing, one scaling.
    let g0 = geo(&slices[0]);
    for s in &slices[1..] {
        let g = geo(s);
        let msg = match (g0.orientation, g.orientation) {
            (Some(a), Some(b)) if !same_orientation(&a, &b) => Some(format!(
                "has ImageOrientationPatient {b:?}, but {} has {a:?} (mixed orientations)",
                slice_name(&slices[0])
            )),
            (Some(_), None) | (None, Some(_)) => {
                Some(format!("mixed orientations: {} has ImageOrientationPatient, this slice has not", slice_name(&slices[0])))
            }
            _ => None,
        }
        .or_else(|| {
            (g.pixel_spacing != g0.pixel_spacing).then(|| {
                format!("has PixelSpacing {:?}, but {} has {:?} (mixed spacing)", g.pixel_spacing, slice_name(&slices[0]), g0.pixel_spacing)
            })
        })
        .or_else(|| {
            ((g.slope, g.inter) != (g0.slope, g0.inter)).then(|| {
                format!(
                    "has RescaleSlope/RescaleIntercept {}/{}, but {} has {}/{}: per-slice rescale is not supported (ocray applies one scaling per volume)",
                    g.slope.unwrap_or(1.0), g.inter.unwrap_or(0.0), slice_name(&slices[0]), g0.slope.unwrap_or(1.0), g0.inter.unwrap_or(0.0)
                )
            })
        });
        if let Some(msg) = msg {
            let who = if headers[s.file].frames > 1 { format!("frame {}: ", s.frame + 1) } else { String::new() };
            return Err(LoadError::new(&slice_path(s), format!("{who}{msg}")));
        }
    }
    let (x, y, z) = (first.cols, first.rows, slices.len());
    let positive = |v: Option<f64>| v.filter(|s| s.is_finite() && *s > 0.0);
    let [row_sp, col_sp] = g0.pixel_spacing.unwrap_or([1.0, 1.0]);
    let sx = positive(Some(col_sp)).unwrap_or(1.0);
    let sy = positive(Some(row_sp)).unwrap_or(1.0);
    // The acquisition order: InstanceNumber, then file name, then frame.
    let order = |s: &Slice| (headers[s.file].instance.unwrap_or(i64::MIN), s.file, s.frame);
    slices.sort_by_key(order);
    let positions: Option<Vec<DVec3>> = slices.iter().map(|s| geo(s).position.map(DVec3::from_array)).collect();
    // The slice normal; without an orientation, the direction from the
    // first slice (by InstanceNumber) to the last.
    let normal = match (g0.orientation, &positions) {
        (Some(o), _) => Some(DVec3::new(o[0], o[1], o[2]).cross(DVec3::new(o[3], o[4], o[5]))),
        (None, Some(p)) if z >= 2 => Some((p[z - 1] - p[0]).normalize_or_zero()),
        (None, _) => None,
    };
    let sz = match (z, positions, normal) {
        (2.., Some(_), Some(n)) if n.length() > 0.5 => {
            // Ordered along the slice normal; the direction kept is the
            // acquisition's (the first slice by InstanceNumber stays first).
            let d = |s: &Slice| geo(s).position.map_or(0.0, |p| DVec3::from_array(p).dot(n));
            let before = (d(&slices[0]), d(&slices[z - 1]));
            slices.sort_by(|a, b| d(a).total_cmp(&d(b)).then_with(|| order(a).cmp(&order(b))));
            if before.0 > before.1 {
                slices.reverse();
            }
            let ds: Vec<f64> = slices.iter().map(d).collect();
            let gaps: Vec<f64> = ds.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
            let mean = (ds[z - 1] - ds[0]).abs() / (z - 1) as f64;
            if let Some(i) = gaps.iter().position(|g| *g < GAP_ABS_TOL) {
                return Err(LoadError::new(
                    path,
                    format!(
                        "{} and {} lie at the same position (a repeated slice?)",
                        slice_name(&slices[i]),
                        slice_name(&slices[i + 1])
                    ),
                ));
            }
            let tol = (GAP_REL_TOL * mean).max(GAP_ABS_TOL);
            let (lo, hi) = gaps.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), g| (lo.min(*g), hi.max(*g)));
            if hi - mean > tol || mean - lo > tol {
                let what = format!(
                    "uneven slice spacing: gaps from {lo:.4} to {hi:.4} mm (mean {mean:.4}, tolerance {tol:.4})"
                );
                if !opts.allow_uneven {
                    return Err(LoadError::new(path, format!("{what}; --allow-uneven loads it with the mean gap")));
                }
                warnings.push(format!("{}: {what}; loaded with the mean gap (not resampled)", path.display()));
            }
            // The step from slice to slice, as the transform's k column.
            let p: Vec<DVec3> = slices.iter().filter_map(|s| geo(s).position.map(DVec3::from_array)).collect();
            let total: f64 = p.windows(2).map(|w| (w[1] - w[0]).length()).sum();
            positive(Some(total / (z - 1) as f64)).unwrap_or(1.0)
        }
        _ => {
            let between = positive(first.between);
            let thick = positive(g0.thickness);
            if z >= 2 {
                let (by, v) = match (between, thick) {
                    (Some(b), _) => ("SpacingBetweenSlices", b),
                    (None, Some(t)) => ("SliceThickness", t),
                    (None, None) => ("nothing (1 mm assumed)", 1.0),
                };
                warnings.push(format!(
                    "{}: no per-slice positions; slices ordered by InstanceNumber / frame and spaced by {by} ({v} mm)",
                    path.display()
                ));
            }
            between.or(thick).unwrap_or(1.0)
        }
    };
    if first.photometric == "MONOCHROME1" {
        warnings.push(format!("{}: MONOCHROME1: values kept as stored (low values display bright)", path.display()));
    }
    // The spacing and transform come from every slice; only the slab's
    // pixels are read.
    let (slab, sel) = slab_dims(path, [x, y, z], opts)?;
    let voxels = read_pixels(path, &headers, &slices, sel)?;
    let (slope, inter) = (g0.slope.unwrap_or(1.0), g0.inter.unwrap_or(0.0));
    let scaling = (slope != 1.0 || inter != 0.0).then_some(Scaling { slope: slope as f32, inter: inter as f32 });
    let vol = finish(path, slab, [sx, sy, sz], voxels, opts)?
        .try_with_scaling(scaling)
        .map_err(|e| LoadError::values(path, e))?;
    let geos: Vec<Geometry> = slices.iter().map(geo).collect();
    Ok(with_transform(vol, transform(&geos, [sx, sy, sz]), opts))
}

/// Index to patient (RAS+): ImageOrientationPatient's row direction is the
/// i axis (along a row, column index growing), its column direction the j
/// axis, both in LPS; the k axis steps from the first slice's
/// ImagePositionPatient to the last's (in ocray's slice order), or along
/// the normal by the z spacing without per-slice positions. `None` without
/// orientation and position.
fn transform(slices: &[Geometry], [sx, sy, sz]: [f64; 3]) -> Option<Transform> {
    let first = slices.first()?;
    let o = first.orientation?;
    let (row, col) = (DVec3::new(o[0], o[1], o[2]), DVec3::new(o[3], o[4], o[5]));
    let origin = DVec3::from_array(first.position?);
    let k = match slices {
        [.., last] if slices.len() > 1 && last.position.is_some() => {
            (DVec3::from_array(last.position?) - origin) / (slices.len() - 1) as f64
        }
        _ => row.cross(col).normalize_or_zero() * sz,
    };
    let t = Transform::from_lps_columns([row * sx, col * sy, k], origin);
    t.is_valid().then_some(t)
}

/// The typed output array.
enum Out {
    U8(Vec<u8>),
    U16(Vec<u16>),
    I16(Vec<i16>),
}

/// Decodes the voxels `sel` selects of the slices (in volume order) into
/// one typed array, file by file; a file holding none of them is not read.
fn read_pixels(path: &Path, headers: &[Header], slices: &[Slice], sel: Select) -> Result<Voxels, LoadError> {
    let h0 = &headers[0];
    let per = h0.rows * h0.cols;
    let n = per.checked_mul(slices.len()).ok_or_else(|| LoadError::new(path, "too many voxels"))?;
    let n = sel.count(n);
    let size = if h0.bits == 8 && !h0.signed { 1 } else { 2 };
    crate::input::check_memory((n as u64).saturating_mul(size), &format!("the volume ({n} voxels)"))
        .map_err(|m| LoadError::memory(path, m))?;
    let alloc = |what: &str| LoadError::memory(path, format!("cannot reserve {n} voxels ({what})"));
    let mut out = match (h0.bits, h0.signed) {
        (8, false) => Out::U8(try_zeroed(n).ok_or_else(|| alloc("u8"))?),
        // Signed 8-bit widens to i16 (ocray has no i8 voxels).
        (_, true) => Out::I16(try_zeroed(n).ok_or_else(|| alloc("i16"))?),
        _ => Out::U16(try_zeroed(n).ok_or_else(|| alloc("u16"))?),
    };
    // Where each file's frames go: the slice's part of the selection and
    // where its kept voxels start in the output.
    let mut slots: Vec<Vec<(usize, Select, usize)>> = vec![vec![]; headers.len()];
    for (k, s) in slices.iter().enumerate() {
        let part = sel.starting_at(k * per);
        if part.count(per) > 0 {
            slots[s.file].push((s.frame, part, sel.count(k * per)));
        }
    }
    for (h, frames) in headers.iter().zip(&slots) {
        if frames.is_empty() {
            continue;
        }
        let obj = open(&h.path, false).map_err(|e| {
            LoadError::new(
                &h.path,
                format!("truncated or corrupt DICOM file: cannot read the pixel data (7FE0,0010): {}", e.message()),
            )
        })?;
        let frame_bytes = per * h.bits as usize / 8;
        let sample = h.bits as usize / 8;
        for &(frame, part, mut at) in frames {
            let bytes = frame_data(&obj, h, frame, frame_bytes)?;
            for run in part.runs(0, per) {
                let len = run.len();
                convert(&bytes[run.start * sample..run.end * sample], h, &mut out, at..at + len);
                at += len;
            }
        }
    }
    Ok(match out {
        Out::U8(v) => Voxels::U8(v),
        Out::U16(v) => Voxels::U16(v),
        Out::I16(v) => Voxels::I16(v),
    })
}

fn try_zeroed<T: Clone + Default>(n: usize) -> Option<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).ok()?;
    v.resize(n, T::default());
    Some(v)
}

/// One frame's pixel bytes, little-endian (a copy only where the data set
/// holds 16-bit words or the frame was compressed).
fn frame_data<'a>(
    obj: &'a DefaultDicomObject,
    h: &Header,
    frame: usize,
    frame_bytes: usize,
) -> Result<Cow<'a, [u8]>, LoadError> {
    let err = |msg: String| LoadError::new(&h.path, msg);
    let elem = obj
        .element_opt(tags::PIXEL_DATA)
        .ok()
        .flatten()
        .ok_or_else(|| err("DICOM file without pixel data (7FE0,0010)".into()))?;
    let need = frame_bytes.saturating_mul(h.frames);
    let short = |have: usize| {
        err(format!(
            "truncated or corrupt DICOM file: pixel data (7FE0,0010) holds {have} bytes, but {} frame(s) of {}x{} pixels of {} bits need {need}",
            h.frames, h.cols, h.rows, h.bits
        ))
    };
    let (start, end) = (frame * frame_bytes, (frame + 1) * frame_bytes);
    if NATIVE.contains(&h.syntax.as_str()) {
        return match elem.value() {
            DicomValue::Primitive(PrimitiveValue::U8(b)) if b.len() >= need => Ok(Cow::Borrowed(&b[start..end])),
            DicomValue::Primitive(PrimitiveValue::U8(b)) => Err(short(b.len())),
            DicomValue::Primitive(PrimitiveValue::U16(w)) if w.len() * 2 >= need => {
                let bytes: Vec<u8> = w[start / 2..end.div_ceil(2)].iter().flat_map(|v| v.to_le_bytes()).collect();
                let off = start % 2;
                Ok(Cow::Owned(bytes[off..off + frame_bytes].to_vec()))
            }
            DicomValue::Primitive(PrimitiveValue::U16(w)) => Err(short(w.len() * 2)),
            DicomValue::Primitive(p) => {
                let b = p.to_bytes();
                if b.len() < need {
                    return Err(short(b.len()));
                }
                Ok(Cow::Owned(b[start..end].to_vec()))
            }
            _ => Err(err("pixel data (7FE0,0010) is encapsulated, but the transfer syntax is uncompressed".into())),
        };
    }
    let corrupt =
        |why: String| err(format!("corrupt {} pixel data, frame {}: {why}", syntax_name(&h.syntax), frame + 1));
    if h.syntax == RLE {
        // dicom-rs' RLE decoder indexes without bounds checks: check first.
        let fragment = match elem.value() {
            DicomValue::PixelSequence(seq) => seq.fragments().get(frame).map(|f| f.as_slice()),
            _ => None,
        };
        let fragment = fragment.ok_or_else(|| corrupt(format!("no fragment for it ({} frames)", h.frames)))?;
        check_rle(fragment, h.bits as usize / 8, h.rows * h.cols).map_err(corrupt)?;
    }
    // A decoder's panic on corrupt data (a bug there) becomes an error, not
    // a crash.
    let decoded = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| obj.decode_pixel_data_frame(frame as u32)))
        .map_err(|_| corrupt("the decoder failed".into()))?
        .map_err(|e| err(format!("cannot decode frame {} ({}): {}", frame + 1, syntax_name(&h.syntax), chain(&e))))?;
    if decoded.bits_allocated() != h.bits || decoded.samples_per_pixel() != 1 {
        return Err(err(format!(
            "the {} decoder gave {} bits x {} samples, the header says {} x 1",
            syntax_name(&h.syntax),
            decoded.bits_allocated(),
            decoded.samples_per_pixel(),
            h.bits
        )));
    }
    let data = decoded.data();
    if data.len() < frame_bytes {
        return Err(err(format!(
            "frame {} decodes to {} bytes, {}x{} pixels of {} bits need {frame_bytes}",
            frame + 1,
            data.len(),
            h.cols,
            h.rows,
            h.bits
        )));
    }
    Ok(Cow::Owned(data[..frame_bytes].to_vec()))
}

/// Checks an RLE Lossless fragment's header and that each of its
/// `segments` PackBits segments decodes to at least `pixels` bytes.
fn check_rle(fragment: &[u8], segments: usize, pixels: usize) -> Result<(), String> {
    let word = |i: usize| fragment.get(i * 4..i * 4 + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
    let n = word(0).ok_or("shorter than its 64-byte header")?;
    if fragment.len() < 64 {
        return Err("shorter than its 64-byte header".into());
    }
    if n != segments {
        return Err(format!("{n} segments, {segments} expected"));
    }
    let mut offsets: Vec<usize> = (1..=n).map(|i| word(i).unwrap_or(usize::MAX)).collect();
    offsets.push(fragment.len());
    for (i, w) in offsets.windows(2).enumerate() {
        let seg = fragment.get(w[0]..w[1]).ok_or_else(|| format!("segment {} lies outside the fragment", i + 1))?;
        // PackBits: n < 128 copies n + 1 bytes, n > 128 repeats one byte
        // 257 - n times, 128 is padding.
        let (mut at, mut out) = (0, 0);
        while at < seg.len() && out < pixels {
            let c = seg[at] as usize;
            at += match c {
                0..=127 => {
                    out += c + 1;
                    c + 2
                }
                128 => 1,
                _ => {
                    out += 257 - c;
                    2
                }
            };
        }
        if out < pixels || at > seg.len() {
            return Err(format!("segment {} is truncated", i + 1));
        }
    }
    Ok(())
}

/// Converts one frame's little-endian samples into `out[dst]`, keeping the
/// BitsStored low bits (sign-extended when signed): a 12-bit image in 16
/// may carry overlay bits above.
fn convert(bytes: &[u8], h: &Header, out: &mut Out, dst: std::ops::Range<usize>) {
    let shift = 32 - h.stored as u32;
    let signed = |raw: u32| (((raw << shift) as i32) >> shift) as i16;
    let unsigned = |raw: u32| ((raw << shift) >> shift) as u16;
    match (out, h.bits) {
        (Out::U8(v), _) => v[dst].iter_mut().zip(bytes).for_each(|(o, b)| *o = unsigned(*b as u32) as u8),
        (Out::I16(v), 8) => v[dst].iter_mut().zip(bytes).for_each(|(o, b)| *o = signed(*b as u32)),
        (Out::I16(v), _) => v[dst]
            .iter_mut()
            .zip(bytes.chunks_exact(2))
            .for_each(|(o, c)| *o = signed(u16::from_le_bytes([c[0], c[1]]) as u32)),
        (Out::U16(v), 8) => v[dst].iter_mut().zip(bytes).for_each(|(o, b)| *o = unsigned(*b as u32)),
        (Out::U16(v), _) => v[dst]
            .iter_mut()
            .zip(bytes.chunks_exact(2))
            .for_each(|(o, c)| *o = unsigned(u16::from_le_bytes([c[0], c[1]]) as u32)),
    }
}
