//! Reading one file's header (its pixel data left unread): the fields
//! ocray needs, checked, with the per-frame geometry of Enhanced files.

use super::open::open;
use super::syntax::{check_syntax, NATIVE};
use crate::volume::io::LoadError;
use dicom_dictionary_std::tags;
use dicom_object::InMemDicomObject;
use std::path::{Path, PathBuf};

/// One file's header: the fields ocray needs, per frame where the Enhanced
/// functional groups can vary them.
pub(super) struct Header {
    pub(super) path: PathBuf,
    pub(super) syntax: String,
    pub(super) rows: usize,
    pub(super) cols: usize,
    pub(super) bits: u16,
    pub(super) stored: u16,
    pub(super) signed: bool,
    pub(super) photometric: String,
    pub(super) frames: usize,
    pub(super) series: String,
    pub(super) description: String,
    pub(super) instance: Option<i64>,
    pub(super) between: Option<f64>,
    /// Per frame (one entry for a single-frame file).
    pub(super) geometry: Vec<Geometry>,
}

/// Where one frame lies and how its values scale.
#[derive(Clone, Copy, Default)]
pub(super) struct Geometry {
    pub(super) position: Option<[f64; 3]>,
    /// ImageOrientationPatient: row then column direction cosines (LPS).
    pub(super) orientation: Option<[f64; 6]>,
    /// PixelSpacing: row spacing (between rows), then column spacing.
    pub(super) pixel_spacing: Option<[f64; 2]>,
    pub(super) thickness: Option<f64>,
    pub(super) slope: Option<f64>,
    pub(super) inter: Option<f64>,
}

/// One slice of the volume: frame `frame` of header `file`.
#[derive(Clone, Copy)]
pub(super) struct Slice {
    pub(super) file: usize,
    pub(super) frame: usize,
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
pub(super) fn read_header(path: &Path) -> Result<Header, LoadError> {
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
