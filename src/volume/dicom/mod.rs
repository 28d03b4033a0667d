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
//!
//! One file per step: `series` finds a series' files (the folder walk,
//! DICOMDIR, `--series`); `open` recognises a file's layout and opens it;
//! `lengths` walks every element header (file meta group, data set,
//! sequences and items, pixel data fragments) and checks each length
//! before dicom-rs allocates it; `syntax` names and refuses transfer
//! syntaxes; `header`
//! reads and checks one file's header; `assemble` checks, orders and
//! spaces the slices into a volume; `pixels` decodes the pixel data into it.

mod assemble;
mod header;
mod lengths;
mod open;
mod pixels;
mod series;
mod syntax;

pub(super) use open::{sniff, Layout};

use super::io::{LoadError, LoadOptions};
use super::Volume;
use assemble::assemble;
use series::{dicomdir_folder, file_series, folder_files, folder_series};
use std::path::{Path, PathBuf};

/// Loads a folder tree as one series.
pub(super) fn load_series(dir: &Path, opts: &LoadOptions, warnings: &mut Vec<String>) -> Result<Volume, LoadError> {
    assemble(dir, folder_series(dir, opts)?, opts, warnings)
}

/// Loads one DICOM file: one slice, or one per frame.
pub(super) fn load_file(path: &Path, opts: &LoadOptions, warnings: &mut Vec<String>) -> Result<Volume, LoadError> {
    let (path, headers) = file_series(path, opts)?;
    assemble(&path, headers, opts, warnings)
}

/// The lattice dims of the series at `path` (a folder or a file), from the
/// headers alone: a slice per frame.
pub(super) fn dims(path: &Path, opts: &LoadOptions) -> Result<[usize; 3], LoadError> {
    let (path, headers) =
        if path.is_dir() { (path.to_path_buf(), folder_series(path, opts)?) } else { file_series(path, opts)? };
    let first = headers.first().ok_or_else(|| LoadError::new(&path, "holds no DICOM images"))?;
    Ok([first.cols, first.rows, headers.iter().map(|h| h.frames).sum()])
}

/// The files a load of `path` reads: a file alone; for a folder, or a
/// DICOMDIR and the folder it indexes, every DICOM file in the tree (each
/// has its header read, whichever series is loaded).
pub(super) fn sources(path: &Path) -> Result<Vec<PathBuf>, LoadError> {
    if path.is_dir() {
        return folder_files(path);
    }
    let mut files = vec![path.to_path_buf()];
    if let Some(dir) = dicomdir_folder(path) {
        files.extend(folder_files(dir)?);
    }
    Ok(files)
}
