//! The table of formats: which loader reads a path.

use super::io::{LoadError, LoadOptions};
use super::{Peek, Volume};
use std::path::{Path, PathBuf};

/// The file formats `load` knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Raw,
    Nrrd,
    Nifti,
    MetaImage,
}

/// Chooses the format from the file name (case-insensitive extension).
fn detect(path: &Path) -> Format {
    let name = path.file_name().map(|n| n.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    if name.ends_with(".nrrd") || name.ends_with(".nhdr") {
        Format::Nrrd
    } else if [".nii", ".nii.gz", ".hdr", ".hdr.gz"].iter().any(|e| name.ends_with(e))
        || super::nifti::is_pair_image(path)
    {
        Format::Nifti
    } else if name.ends_with(".mha") || name.ends_with(".mhd") {
        Format::MetaImage
    } else {
        Format::Raw
    }
}

/// Loads a volume, choosing the format from the file name: `.nrrd` /
/// `.nhdr` are NRRD; `.nii` / `.nii.gz` and `.hdr` / `.img` pairs NIfTI-1
/// or NIfTI-2 (a `.img` without a `.hdr` beside it is raw); `.mha` /
/// `.mhd` MetaImage; a folder a DICOM series (`opts.series` picks one of
/// several), a DICOM file (preamble, `DICM`, meta group or bare data set at
/// its start, or `.dcm`) one slice per frame; anything else raw.
/// `opts.spacing`, when set, replaces the file's spacing for every format.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    load_with_warnings(path, opts).map(|(vol, _)| vol)
}

/// [`load`], also returning the loader's warnings (one line each, naming
/// the file): what was assumed rather than read, e.g. a DICOM series'
/// uneven gaps loaded with `allow_uneven`, or a multi-frame file spaced by
/// SliceThickness for want of per-frame positions. The library never
/// prints them; the caller does.
pub fn load_with_warnings(path: &Path, opts: &LoadOptions) -> Result<(Volume, Vec<String>), LoadError> {
    let mut warnings = vec![];
    let vol = load_format(path, opts, &mut warnings)?;
    Ok((vol, warnings))
}

/// The lattice dims `load` gives `path` (the whole volume's, whatever
/// `opts.planes` says), from its header, name or options alone: no voxel
/// is read. For a slab rank to choose its planes before loading them.
pub fn lattice_dims(path: &Path, opts: &LoadOptions) -> Result<[usize; 3], LoadError> {
    match reader_of(path)? {
        Reader::DicomFolder | Reader::DicomFile => super::dicom::dims(path, opts),
        Reader::File(Format::Raw) => super::raw::dims_and_type(path, opts).map(|(d, _)| d),
        Reader::File(Format::Nrrd) => super::nrrd::dims(path),
        Reader::File(Format::Nifti) => super::nifti::dims(path),
        Reader::File(Format::MetaImage) => super::metaimage::dims(path),
    }
}

/// Every file `load` reads for `path`, from its header alone (no voxel
/// is read): the file itself (for a folder, the DICOM files in it), a
/// NRRD or MetaImage header's data files (one, a list or a pattern, all
/// of them, whichever planes a load keeps), both halves of a NIfTI
/// `.hdr` / `.img` pair, the files of the folder a DICOMDIR indexes.
/// For a caller that writes files, to check before loading that none is
/// an input. An error is one `load` gives as well (the same header read
/// the same way), before any voxel; a missing data file is listed, not
/// refused (the load names it).
pub fn sources(path: &Path) -> Result<Vec<PathBuf>, LoadError> {
    match reader_of(path)? {
        Reader::DicomFolder | Reader::DicomFile => super::dicom::sources(path),
        Reader::File(Format::Raw) => Ok(vec![path.to_path_buf()]),
        Reader::File(Format::Nrrd) => super::nrrd::sources(path),
        Reader::File(Format::Nifti) => super::nifti::sources(path),
        Reader::File(Format::MetaImage) => super::metaimage::sources(path),
    }
}

/// What `load` will find of `path`'s values ([`Peek`]), from its header,
/// name or options alone, for the formats that state them there (raw and
/// NIfTI); `None` for the others and for anything `load` would refuse
/// (which `load` then reports). A guess made ahead: a caller still takes
/// the loaded volume's own type and scaling.
pub fn peek(path: &Path, opts: &LoadOptions) -> Option<Peek> {
    // `reader_of` lets a path that is not there through, for the loader
    // to name.
    if !std::fs::metadata(path).ok()?.is_file() {
        return None;
    }
    match reader_of(path).ok()? {
        Reader::File(Format::Raw) => {
            super::raw::dims_and_type(path, opts).ok().map(|(_, dtype)| Peek { dtype, scaling: None })
        }
        Reader::File(Format::Nifti) => super::nifti::peek(path).ok(),
        _ => None,
    }
}

/// True when `load` reads `path` as a raw file (whose layout the options
/// give: `--dims`, `--dtype`, ...); every other format states its own.
pub fn is_raw(path: &Path) -> bool {
    matches!(format_of(path), Some(Format::Raw))
}

/// The format `load` reads `path` as, where it is a plain file.
fn format_of(path: &Path) -> Option<Format> {
    // A FIFO or device is never opened here (opening a FIFO blocks until a
    // writer comes); `load` refuses it by name.
    let openable = crate::input::not_regular(path).is_none();
    if path.is_dir() || (openable && is_dicom(path)) {
        return None;
    }
    Some(detect(path))
}

/// What reads a path.
enum Reader {
    /// A folder: a DICOM series.
    DicomFolder,
    /// A DICOM file (or DICOMDIR).
    DicomFile,
    /// A file of one of the other formats.
    File(Format),
}

/// Which reader `load` uses for `path`; an error for what is no file or
/// folder to read (a FIFO, a device).
fn reader_of(path: &Path) -> Result<Reader, LoadError> {
    if path.is_dir() {
        return Ok(Reader::DicomFolder);
    }
    if let Some(why) = crate::input::not_regular(path) {
        return Err(LoadError::new(path, why));
    }
    Ok(if is_dicom(path) { Reader::DicomFile } else { Reader::File(detect(path)) })
}

/// [`load`] by the format's loader (each keeps only `opts.planes`).
fn load_format(path: &Path, opts: &LoadOptions, warnings: &mut Vec<String>) -> Result<Volume, LoadError> {
    match reader_of(path)? {
        Reader::DicomFolder => super::dicom::load_series(path, opts, warnings),
        Reader::DicomFile => super::dicom::load_file(path, opts, warnings),
        Reader::File(Format::Raw) => super::raw::load(path, opts),
        Reader::File(Format::Nrrd) => super::nrrd::load(path, opts),
        Reader::File(Format::Nifti) => super::nifti::load(path, opts),
        Reader::File(Format::MetaImage) => super::metaimage::load(path, opts, warnings),
    }
}

/// True for a `.dcm` name or a DICOM file's start: the preamble's `DICM`
/// at byte 128, `DICM` at 0, or (in a file without a known extension) a
/// file meta group or bare data set at byte 0.
fn is_dicom(path: &Path) -> bool {
    use super::dicom::Layout;
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("dcm")) {
        return true;
    }
    match super::dicom::sniff(path) {
        Some(Layout::Preamble | Layout::Magic) => true,
        // Weaker signatures: not for a name that says another format.
        Some(_) => detect(path) == Format::Raw && !path.extension().is_some_and(|e| e.eq_ignore_ascii_case("raw")),
        None => false,
    }
}

/// How many volumes (frames) `path` holds: the fourth dimension of a 4-D
/// NIfTI file, 1 for every other file. `load` reads frame
/// `opts.frame.unwrap_or(0)`; a caller can warn when this is more than one
/// and no frame was chosen.
pub fn frame_count(path: &Path) -> Result<usize, LoadError> {
    match format_of(path) {
        Some(Format::Nifti) => super::nifti::frame_count(path),
        _ => Ok(1),
    }
}
